"""The escape tree of cornered ends (rodplan/planning/escape.py): how often it gets out, and how
fast, with the learned metric against the round one (the baseline, same run).

    python scripts/bench_escape.py PROBLEM.yaml|CLASS_DIR ... [--time 2.5] [--seeds 3]

Every start and goal is probed as plan() probes it; for each cornered one the tree is grown
``--seeds`` times with each metric, for at most ``--time`` seconds of CPU (the escape's share of
a 10 s limit by default). Prints one line per cornered end and, per metric, the share of trees
that reached an open vertex and their median CPU time; and how many ends were cornered.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time

import numpy as np

from rodplan.motion import LOCAL_CONNECTIONS, Checker
from rodplan.planning.escape import ESCAPE_OPEN, ESCAPE_SHARE, Escape, escape_rng
from rodplan.planning.metric import chart_scale
from rodplan.planning.solve import check_resolution
from rodplan.planning.space import Chart
from rodplan.problem import load_problem

METRICS = {"learned": True, "round": False}


def files_of(paths: list[str]) -> list[str]:
    out = []
    for p in paths:
        out += sorted(glob.glob(os.path.join(p, "p*.yaml"))) if os.path.isdir(p) else [p]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("paths", nargs="+", help="problem files or class directories")
    ap.add_argument("--time", type=float, default=ESCAPE_SHARE * 10.0,
                    help="CPU seconds per tree (default: the escape's share of 10 s)")
    ap.add_argument("--seeds", type=int, default=3, help="trees per end and metric")
    args = ap.parse_args(argv)
    files = files_of(args.paths)
    if not files:
        print("bench_escape: no problem files found", file=sys.stderr)
        return 2
    ends = cornered = 0
    figures = {m: [] for m in METRICS}  # (reached, seconds)
    for path in files:
        problem = load_problem(path)
        checker = Checker(problem.freeconf, check_resolution(problem, None))
        strategy = LOCAL_CONNECTIONS[problem.local_connection]
        chart = Chart(problem.moment_max, problem.force_max,
                      chart_scale(problem.rod, problem.moment_max, problem.force_max))
        probe = Escape(checker, strategy, problem.rod, chart, escape_rng(0))
        for end in ("start", "goal"):
            a = np.asarray(getattr(problem, end), dtype=float)
            ends += 1
            o = probe.openness(a)
            if o >= ESCAPE_OPEN:
                continue
            cornered += 1
            cells = []
            for metric, learned in METRICS.items():
                for seed in range(args.seeds):
                    esc = Escape(checker, strategy, problem.rod, chart, escape_rng(seed),
                                 learned=learned)
                    _, info = esc(a, args.time, time.process_time)
                    reached = info["exit_openness"] >= ESCAPE_OPEN
                    figures[metric].append((reached, info["seconds"]))
                    cells.append(f"{metric} {'out' if reached else 'in'} {info['seconds']:.2f} s "
                                 f"{info['distance']:.3g}")
            name = os.path.join(os.path.basename(os.path.dirname(path)), os.path.basename(path))
            print(f"{name} {end}: {o:.0%} open; " + "; ".join(cells), flush=True)
    print(f"cornered ends: {cornered} of {ends}")
    for metric, rows in figures.items():
        if rows:
            got = [s for r, s in rows if r]
            med = f"{np.median(got):.2f} s" if got else "-"
            print(f"{metric}: {len(got)} of {len(rows)} trees reached an open vertex "
                  f"(median CPU time of those {med})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
