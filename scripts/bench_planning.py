"""Planning speed: per planner, the median planning time over several seeds on problem files,
and the state checks (FREECONF evaluations) per second sustained inside OMPL planning.

Each (problem, planner, seed) is one ``rodplan.planning.plan`` call in this process, without
simplification and with ``first_solution=True`` (optimizing planners such as RRTstar, PRMstar
and BITstar stop at their first exact solution instead of improving it until the time limit);
"time" is OMPL's solve time.
"checks/s" is the number of FREECONF evaluations divided by the solve time, over all runs of
the planner; "in FREECONF" is the share of the solve time spent inside FREECONF. The
"sustained" lines run optimizing planners for the whole ``--sustained`` time (no early stop),
which measures the rate of state checks inside OMPL planning over a long run.

    python scripts/bench_planning.py --seeds 5 --time 10    # the 12 planners of DEFAULT_PLANNERS
    python scripts/bench_planning.py --planners PRM,LazyPRM --threads 1,2   # 1 against 2 threads

``--threads 1,2`` repeats every run with the batched kernels on 1 and on 2 threads
(rodplan/threads.py), interleaved so both see the same load, and gives each setting's
checks/s as a ratio to the first's.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from rodplan.planning import plan
from rodplan.problem import load_problem
from rodplan.threads import set_threads, threads

ROOT = os.path.join(os.path.dirname(__file__), "..")
DEFAULT_PLANNERS = ("PRM,LazyPRM,RRTConnect,PRMstar,LazyPRMstar,RRT,RRTstar,BITstar,KPIECE1,"
                    "SBL,EST,BiEST")


def _rate_line(label, r) -> str:
    """One sustained run's line: checks and checks/s."""
    return (f"sustained: {label} for {r.time_s:.1f} s: {r.checks} state checks, "
            f"{r.checks / r.time_s:.0f}/s ({100 * r.check_s / r.time_s:.0f} % of the time in "
            f"FREECONF), {r.motions} motion checks")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configs", default="configs/figure1.yaml,configs/far.yaml")
    ap.add_argument("--planners", default=DEFAULT_PLANNERS)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--time", type=float, default=10.0, help="time limit per run [s]")
    ap.add_argument("--stride", type=int, default=None, help="motion validator stride")
    ap.add_argument("--resolution", type=float, default=None)
    ap.add_argument("--sustained", type=float, default=10.0,
                    help="seconds of the sustained-rate runs (0: none)")
    ap.add_argument("--sustained-planners", default="PRMstar,RRTstar,BITstar")
    ap.add_argument("--threads", default=None,
                    help="kernel thread counts to compare in this run, e.g. 1,2: every run "
                         "is repeated under each, interleaved, and the checks/s are given "
                         "as ratios to the first (default: RODPLAN_THREADS or all cores)")
    args = ap.parse_args(argv)
    settings = [int(t) for t in args.threads.split(",")] if args.threads else [None]

    def use(n):
        if n is not None:
            set_threads(n)

    problems = [(c, load_problem(os.path.join(ROOT, c))) for c in args.configs.split(",")]
    # compile / warm up once, outside the figures
    for n in settings:
        use(n)
        plan(problems[0][1], planner="RRTConnect", time_limit=1.0, seed=0)
    rows = []
    print(f"time limit {args.time:g} s, seeds 0..{args.seeds - 1}, stride "
          f"{args.stride or 'default'}, resolution {args.resolution or 'default'}, kernel "
          f"threads {args.threads or threads()}")
    print(f"{'problem':24s} {'planner':12s} {'threads':>7s} {'solved':>7s} {'median s':>9s} "
          f"{'max s':>7s} {'checks/s':>9s} {'ratio':>6s} {'in FREECONF':>11s} "
          f"{'waypoints':>9s}")
    for cname, problem in problems:
        for name in args.planners.split(","):
            runs = {n: [] for n in settings}
            for seed in range(args.seeds):
                for n in settings:  # interleaved: each setting sees the same load
                    use(n)
                    runs[n].append(plan(problem, planner=name, time_limit=args.time, seed=seed,
                                        simplify=False, stride=args.stride,
                                        resolution=args.resolution, first_solution=True))
            base = None
            for n in settings:
                rs = runs[n]
                times = [r.time_s for r in rs]
                T = float(np.sum(times))
                rate = sum(r.checks for r in rs) / T
                base = rate if base is None else base
                row = (cname, name, str(n or threads()), f"{sum(r.exact for r in rs)}"
                       f"/{args.seeds}", float(np.median(times)), float(np.max(times)), rate,
                       rate / base, sum(r.check_s for r in rs) / T,
                       float(np.median([len(r.waypoints) for r in rs])))
                rows.append(row)
                print(f"{row[0]:24s} {row[1]:12s} {row[2]:>7s} {row[3]:>7s} {row[4]:9.3f} "
                      f"{row[5]:7.2f} {row[6]:9.0f} {row[7]:6.2f} {100 * row[8]:10.0f}% "
                      f"{row[9]:9.0f}", flush=True)
    for n in settings:
        mine = [r[6] for r in rows if r[2] == str(n or threads())]
        print(f"mean checks/s over planners and problems, {n or threads()} threads: "
              f"{np.mean(mine):.0f}")
    if args.sustained > 0:
        # optimizing planners keep planning (and checking) for the whole time limit
        cname, problem = problems[-1]
        for name in args.sustained_planners.split(","):
            base = None
            for n in settings:
                use(n)
                r = plan(problem, planner=name, time_limit=args.sustained, seed=0,
                         simplify=False, stride=args.stride, resolution=args.resolution)
                rate = r.checks / r.time_s
                base = rate if base is None else base
                print(_rate_line(f"{name} on {cname}, {n or threads()} threads", r)
                      + f", ratio {rate / base:.2f}", flush=True)


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"({time.perf_counter() - t0:.0f} s)")
