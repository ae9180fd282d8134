"""Success within the time limit and median time per planner and class, on the problem files
of scripts/make_planning_classes.py.

    python scripts/bench_classes.py DIR/<class> [DIR/<class> ...] --time 10 --csv runs.csv
    python scripts/bench_classes.py --table runs.csv      # the markdown table of a CSV

One ``plan()`` per (problem, planner), the file's seed, no simplification. Rows are appended
to ``--csv`` as they finish. ``--metric chart --no-query-bias`` plans as rodplan did before the
scaled chart and the lazy planners' query bias (the "before" of the README's table).
"""

from __future__ import annotations

import argparse
import csv
import glob
import os
import sys

from rodplan import problem_classes as pc


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="*")
    ap.add_argument("--planners", default="PRM,LazyPRM,RRTConnect")
    ap.add_argument("--time", type=float, default=10.0)
    ap.add_argument("--problems", type=int, default=None,
                    help="the first N problem files of each class (default: all)")
    ap.add_argument("--csv", default="classes.csv")
    ap.add_argument("--metric", default="stable", choices=("stable", "chart"))
    ap.add_argument("--no-query-bias", action="store_true")
    ap.add_argument("--table", metavar="CSV", help="print the table of a CSV and exit")
    args = ap.parse_args(argv)
    if args.table:
        with open(args.table) as f:
            rows = [dict(r, solved=r["solved"] == "True", time_s=float(r["time_s"]))
                    for r in csv.DictReader(f)]
        print(pc.table(pc.summarize(rows, args.time)))
        return
    if args.no_query_bias:
        from rodplan.planning import validity

        validity.QUERY_SHARE = 0
    planners = args.planners.split(",")
    new = not os.path.exists(args.csv)
    with open(args.csv, "a", newline="") as f:
        w = csv.DictWriter(f, ["class", "problem", "planner", "solved", "time_s", "checks",
                               "motions"])
        if new:
            w.writeheader()
        for d in args.dirs:
            paths = sorted(glob.glob(os.path.join(d, "*.yaml")))[:args.problems]
            for r in pc.run_problems(paths, planners, args.time, metric=args.metric,
                                     progress=lambda m: print(m, file=sys.stderr, flush=True)):
                w.writerow(r)
                f.flush()


if __name__ == "__main__":
    main()
