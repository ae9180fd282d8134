"""Success within the time limit and median time per planner and class, on the problem files
of scripts/make_planning_classes.py.

    python scripts/bench_classes.py DIR/<class> [DIR/<class> ...] --time 10 --csv runs.csv
    python scripts/bench_classes.py DIR/*-A --planners required --processes 2 --csv runs.csv
    python scripts/bench_classes.py --table runs.csv      # the markdown table of a CSV

One ``plan()`` per (problem, planner), the file's seed, no simplification, the time limit on
``--clock``: ``cpu`` (the default) counts the CPU time of the process running the plan, so a
run buys the same work however loaded the machine is; ``wall`` counts elapsed time. Each row
is appended to ``--csv`` (and flushed) as its run finishes; a rerun of the same command skips
the (class, problem, planner) already in the CSV, so an interrupted run (Ctrl-C, SIGTERM)
resumes where it stopped and loses at most the runs in progress. ``--processes N`` runs N
plans at once in worker processes. Runs go round-robin over the classes (problem 0 of every
class, then problem 1, ...; ``--order class`` for one class after another), so a run stopped
early still covers every class. ``--planners required`` means the 12 planners of
``rodplan.planning.registry.REQUIRED``. ``--metric chart --no-query-bias`` plans as rodplan did
before the scaled chart and the lazy planners' query bias (the "before" of the README's table);
``--no-escape`` plans without the escape tree of cornered ends, ``--no-bridge`` without the
roadmap planners' component bridges (rodplan/planning/bridge.py), ``--no-filter`` without PRM's
connection filter (rodplan/planning/prm_filter.py), ``--no-growth`` without PRM's grown
milestones with local connection B (rodplan/planning/bgrowth.py), ``--no-connect`` with them but
every extension toward a drawn state (``bgrowth.CONNECT``). ``--misses OLD.csv`` runs
only the runs OLD.csv left unsolved (of the classes, problems and planners asked for).
"""

from __future__ import annotations

import argparse
import csv
import functools
import glob
import os
import signal
import sys
import time

from rodplan import problem_classes as pc


def _fail(message: str) -> None:
    print(f"rodplan: {message}", file=sys.stderr)
    raise SystemExit(2)


def read_rows(path: str) -> list[dict]:
    """The whole rows of a CSV of this script (a last line cut off by a kill is left out)."""
    with open(path, newline="") as f:
        return [r for r in csv.DictReader(f) if None not in r.values() and None not in r]


def _exists(path: str) -> bool:
    """The CSV exists and is not empty; one of other columns is refused."""
    if not (os.path.exists(path) and os.path.getsize(path) > 0):
        return False
    with open(path, newline="") as f:
        header = next(csv.reader(f), [])
    if tuple(header) != pc.ROW:
        _fail(f"--csv {path}: its columns {','.join(header)} are not this script's "
              f"({','.join(pc.ROW)}); give another file")
    return True


def open_csv(path: str):
    """The CSV opened for appending, with its header (written if new) and a line cut off by
    a kill removed."""
    if _exists(path):
        with open(path, "rb+") as f:  # drop a last line without its newline (a kill mid-write)
            data = f.read()
            if not data.endswith(b"\n"):
                f.truncate(data.rfind(b"\n") + 1)
        f = open(path, "a", newline="")  # noqa: SIM115 - closed by the caller
        return f, csv.DictWriter(f, pc.ROW)
    f = open(path, "w", newline="")  # noqa: SIM115 - closed by the caller
    w = csv.DictWriter(f, pc.ROW)
    w.writeheader()
    f.flush()
    return f, w


def tasks(dirs: list[str], planners: list[str], problems: int | None, order: str,
          done: set, only: set | None = None) -> list[tuple[str, str]]:
    """(problem file, planner) of every run not in ``done`` (a set of (class, problem,
    planner)), in the order of ``order``; with ``only`` (a set of the same), only those."""
    per_class = []
    for d in dirs:
        paths = sorted(glob.glob(os.path.join(d, "*.yaml")))[:problems]
        if not paths:
            _fail(f"{d}: no problem files (*.yaml) in the directory")
        per_class.append(paths)
    if order == "class":
        paths = [p for ps in per_class for p in ps]
    else:
        paths = [ps[k] for k in range(max(map(len, per_class))) for ps in per_class
                 if k < len(ps)]
    out = []
    for path in paths:
        cls = os.path.basename(os.path.dirname(os.path.abspath(path)))
        for name in planners:
            key = (cls, os.path.basename(path), name)
            if key not in done and (only is None or key in only):
                out.append((path, name))
    return out


def misses(path: str) -> set:
    """The (class, problem, planner) of the unsolved runs of a CSV of this script."""
    if not _exists(path):
        _fail(f"--misses {path}: no such CSV (or an empty one)")
    return {(r["class"], r["problem"], r["planner"]) for r in read_rows(path)
            if r["solved"] != "True"}


@functools.lru_cache(maxsize=4)
def _problem(path: str):
    from rodplan.problem import load_problem

    return load_problem(path)


def _setup(no_query_bias: bool, worker: bool, no_bridge: bool = False,
           no_filter: bool = False, no_growth: bool = False, no_connect: bool = False) -> None:
    if worker:  # the parent decides: Ctrl-C stops it, and it terminates the workers
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if no_bridge:
        from rodplan.planning import bridge

        bridge.BRIDGE_PAIRS = 0
    if no_filter:
        from rodplan.planning import prm_filter

        prm_filter.ENABLED = False
    if no_growth or no_connect:
        from rodplan.planning import bgrowth

        bgrowth.GROWTH_SHARE = 0 if no_growth else bgrowth.GROWTH_SHARE
        bgrowth.CONNECT = bgrowth.CONNECT and not no_connect
    if no_query_bias:
        from rodplan.planning import validity

        validity.QUERY_SHARE = 0


def run_task(task, time_limit: float, clock: str, metric: str, escape: bool = True) -> dict:
    """One run's row; an error raised by the run goes into the row (``error``, unsolved)."""
    path, name = task
    try:
        return pc.run_one(path, name, time_limit, _problem(path), clock=clock, metric=metric,
                          escape=escape)
    except Exception as e:  # noqa: BLE001 - recorded in the row, the benchmark goes on
        return {"class": os.path.basename(os.path.dirname(os.path.abspath(path))),
                "problem": os.path.basename(path), "planner": name, "solved": False,
                "time_s": float("nan"), "cpu_s": float("nan"), "wall_s": float("nan"),
                "clock": clock, "checks": 0, "motions": 0,
                "error": f"{type(e).__name__}: {e}".replace("\n", " ")}


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def run(args, planners: list[str]) -> int:
    done = set()
    if _exists(args.csv):
        done = {(r["class"], r["problem"], r["planner"]) for r in read_rows(args.csv)}
    only = misses(args.misses) if args.misses else None
    todo = tasks(args.dirs, planners, args.problems, args.order, done, only)
    print(f"{len(todo)} runs to do ({len(done)} already in {args.csv}), {args.time:g} s "
          f"{args.clock} time each, {args.processes} process(es)", file=sys.stderr, flush=True)
    f, w = open_csv(args.csv)
    sigterm = signal.signal(signal.SIGTERM, _on_sigterm)
    run1 = functools.partial(run_task, time_limit=args.time, clock=args.clock,
                             metric=args.metric, escape=not args.no_escape)
    pool = None
    n, t0 = 0, time.perf_counter()
    try:
        if args.processes == 1:
            _setup(args.no_query_bias, False, args.no_bridge, args.no_filter, args.no_growth,
                   args.no_connect)
            rows = map(run1, todo)
        else:
            import multiprocessing as mp

            pool = mp.get_context("spawn").Pool(args.processes, _setup,
                                                (args.no_query_bias, True, args.no_bridge,
                                                 args.no_filter, args.no_growth,
                                                 args.no_connect))
            rows = pool.imap_unordered(run1, todo, chunksize=1)
        for r in rows:
            w.writerow(r)
            f.flush()
            n += 1
            el = time.perf_counter() - t0
            print(f"[{n}/{len(todo)}, {el:.0f} s, about {el / n * (len(todo) - n):.0f} s "
                  f"left] {pc.describe(r)}", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        print(f"interrupted: {n} runs written to {args.csv}; the same command resumes",
              file=sys.stderr, flush=True)
        return 130
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
        f.close()
        signal.signal(signal.SIGTERM, sigterm)
    return 0


def table(args) -> int:
    rows = []
    for r in read_rows(args.table):
        rows.append(dict(r, solved=r["solved"] == "True", time_s=float(r["time_s"])))
    summary = pc.summarize(rows, args.time)
    print(pc.table(summary))
    errors = [r for r in rows if r.get("error")]
    clocks = sorted({r.get("clock", "wall") for r in rows})
    print(f"\n{len(rows)} runs, {args.time:g} s limit on the {'/'.join(clocks)} clock"
          + (f"; {len(errors)} raised an error (counted unsolved)" if errors else ""))
    if args.goals:
        print("\n" + "\n".join(f"- {line}" for line in pc.shortfalls(summary)))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="*")
    ap.add_argument("--planners", default="PRM,LazyPRM,RRTConnect",
                    help="comma-separated, or 'required' (the registry's 12)")
    ap.add_argument("--time", type=float, default=10.0)
    ap.add_argument("--clock", default="cpu", choices=("cpu", "wall"))
    ap.add_argument("--problems", type=int, default=None,
                    help="the first N problem files of each class (default: all)")
    ap.add_argument("--processes", type=int, default=1)
    ap.add_argument("--order", default="problem", choices=("problem", "class"))
    ap.add_argument("--csv", default="classes.csv")
    ap.add_argument("--metric", default="stable", choices=("stable", "chart"))
    ap.add_argument("--no-query-bias", action="store_true")
    ap.add_argument("--no-bridge", action="store_true",
                    help="no component bridges for the roadmap planners "
                         "(rodplan/planning/bridge.py)")
    ap.add_argument("--no-filter", action="store_true",
                    help="no connection filter for PRM (rodplan/planning/prm_filter.py)")
    ap.add_argument("--no-growth", action="store_true",
                    help="no grown milestones for PRM with local connection B "
                         "(rodplan/planning/bgrowth.py)")
    ap.add_argument("--no-connect", action="store_true",
                    help="grown milestones without the join: every extension toward a "
                         "drawn state (rodplan/planning/bgrowth.py CONNECT)")
    ap.add_argument("--no-escape", action="store_true",
                    help="no escape tree for cornered ends (rodplan/planning/escape.py)")
    ap.add_argument("--goals", action="store_true",
                    help="with --table: each planner's overall success, then every class "
                         "below issue 13's goals (95 %%, PRM 99 %%, 20x the best)")
    ap.add_argument("--table", metavar="CSV", help="print the table of a CSV and exit")
    ap.add_argument("--misses", metavar="CSV",
                    help="run only the (class, problem, planner) left unsolved in this CSV")
    args = ap.parse_args(argv)
    if args.table:
        return table(args)
    if not args.dirs:
        _fail("give class directories (or --table CSV)")
    if args.processes < 1:
        _fail(f"--processes: must be an integer >= 1, got {args.processes}")
    if not (args.time > 0 and args.time < float("inf")):
        _fail(f"--time: must be a finite number > 0, got {args.time}")
    from rodplan.planning import registry

    planners = (list(registry.REQUIRED) if args.planners == "required"
                else args.planners.split(","))
    for name in planners:
        registry.planner_class(name)  # an unknown name: the registry's one-line error
    return run(args, planners)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception as e:  # noqa: BLE001 - rodplan's bad-input errors as one line
        from rodplan.errors import RodplanError

        if not isinstance(e, RodplanError):
            raise
        print(f"rodplan: {e}", file=sys.stderr)
        sys.exit(2)
