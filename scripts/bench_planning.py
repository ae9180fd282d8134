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

``--against REV --rounds N`` compares this checkout with the git revision REV (exported with
``git archive``, as scripts/compare_versions.py does): in each of N rounds the whole benchmark
runs once in a fresh process on each version (PYTHONPATH set to its tree), one after the
other, so the two see the same machine; a first round on each warms the numba caches and is
not counted. It prints, per round, the mean checks/s up to the first solution and each
sustained planner's checks/s of both versions with their ratio, and the medians::

    python scripts/bench_planning.py --against 22ba6bd --rounds 6 --planners PRM,LazyPRM \
        --configs configs/figure1.yaml,configs/obstacles.yaml,configs/far.yaml --seeds 3 \
        --sustained 10 --sustained-planners PRMstar
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

from rodplan.errors import Terminated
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


#: the options a version's process gets from an --against run (all but --against, --rounds)
FORWARDED = ("configs", "planners", "seeds", "time", "stride", "resolution", "sustained",
             "sustained_planners")


def _run_version(tree: str, args, out: str, env: dict, warm_up: bool = False) -> dict:
    """This script's benchmark in a fresh process on the rodplan of ``tree``; its results."""
    cmd = [sys.executable, os.path.abspath(__file__), "--json", out]
    if warm_up:
        cmd += ["--planners", "RRTConnect", "--seeds", "1", "--sustained", "0",
                "--configs", args.configs.split(",")[0]]
    else:
        for name in FORWARDED:
            value = getattr(args, name)
            if value is not None:
                cmd += ["--" + name.replace("_", "-"), str(value)]
    done = subprocess.run(cmd, cwd=tree, env=dict(env, PYTHONPATH=tree),
                          stdout=subprocess.DEVNULL)
    if done.returncode != 0:  # its own error is on stderr above
        raise SystemExit(f"bench_planning: the run on {tree} failed (exit status "
                         f"{done.returncode})")
    with open(out) as f:
        res = json.load(f)
    if os.path.realpath(res["rodplan"]) != os.path.realpath(os.path.join(tree, "rodplan")):
        raise SystemExit(f"bench_planning: the run for {tree} imported rodplan from "
                         f"{res['rodplan']}")
    return res


def against(args) -> None:
    """--against REV: this checkout and REV, one process each per round (module docstring).
    Ctrl-C or SIGTERM stops the version's process and removes the exported tree."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from compare_versions import export

    # here, not at the top: the versions' processes run this script on older rodplans
    from rodplan.errors import raise_terminated

    known = subprocess.run(["git", "-C", ROOT, "rev-parse", "--verify", "--quiet",
                            f"{args.against}^{{commit}}"], capture_output=True)
    if known.returncode != 0:
        print(f"bench_planning: --against: no git revision {args.against!r} in "
              f"{os.path.abspath(ROOT)}", file=sys.stderr)
        sys.exit(2)

    signal.signal(signal.SIGTERM, raise_terminated)
    with tempfile.TemporaryDirectory(prefix="bench-planning-") as tmp:
        trees = {"then": export(args.against, os.path.join(tmp, "then")),
                 "now": os.path.abspath(ROOT)}
        envs = {"then": dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "numba")),
                "now": dict(os.environ)}
        out = os.path.join(tmp, "run.json")
        for v in trees:
            _run_version(trees[v], args, out, envs[v], warm_up=True)
        sustained = args.sustained_planners.split(",") if args.sustained > 0 else []
        print(f"{args.against} (then) against this checkout (now), {args.rounds} rounds; "
              "checks per second")
        head = ["round", "first solution: then", "now", "ratio"]
        for name in sustained:
            head += [f"{name} sustained: then", "now", "ratio"]
        print("| " + " | ".join(head) + " |")
        print("|---" * len(head) + "|")
        cols = []
        for k in range(1, args.rounds + 1):
            res = {v: _run_version(trees[v], args, out, envs[v]) for v in trees}
            row = [res["then"]["mean"], res["now"]["mean"]]
            for name in sustained:
                row += [res["then"]["sustained"][name], res["now"]["sustained"][name]]
            cols.append(row)
            cells = [str(k)]
            for j in range(0, len(row), 2):
                cells += [f"{row[j]:.0f}", f"{row[j + 1]:.0f}", f"{row[j + 1] / row[j]:.2f}"]
            print("| " + " | ".join(cells) + " |", flush=True)
        med = np.median(np.array(cols), axis=0)
        ratios = np.median([[r[j + 1] / r[j] for j in range(0, len(r), 2)] for r in cols],
                           axis=0)
        cells = ["median"]
        for j in range(0, len(med), 2):
            cells += [f"{med[j]:.0f}", f"{med[j + 1]:.0f}", f"{ratios[j // 2]:.2f}"]
        print("| " + " | ".join(cells) + " |")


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
    ap.add_argument("--against", default=None, metavar="REV",
                    help="compare with this git revision, one process per version and round")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of --against")
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)  # --against's runs
    args = ap.parse_args(argv)
    if args.against is not None:
        if args.threads:
            ap.error("--against runs each version with the default threads; leave out --threads")
        if args.rounds < 1:
            ap.error("--rounds must be at least 1")
        against(args)
        return
    settings = [int(t) for t in args.threads.split(",")] if args.threads else [None]
    found = {"rodplan": os.path.dirname(os.path.abspath(rodplan_file())), "sustained": {}}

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
        found.setdefault("mean", float(np.mean(mine)))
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
                found["sustained"].setdefault(name, rate)
                print(_rate_line(f"{name} on {cname}, {n or threads()} threads", r)
                      + f", ratio {rate / base:.2f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(found, f)


def rodplan_file() -> str:
    """The file of the rodplan package this process imported."""
    import rodplan

    return rodplan.__file__


if __name__ == "__main__":
    t0 = time.perf_counter()
    try:
        main()
    except (KeyboardInterrupt, Terminated) as e:  # the rounds printed so far are the result
        signum = signal.SIGINT if isinstance(e, KeyboardInterrupt) else signal.SIGTERM
        print(f"bench_planning: stopped by {signal.Signals(signum).name}", file=sys.stderr)
        sys.exit(128 + signum)
    print(f"({time.perf_counter() - t0:.0f} s)")
