"""``rodplan benchmark PROBLEM.yaml [--planners P1,P2,...] [--runs N] [--out DIR]``: several
planners on one problem, many runs each, with OMPL's Benchmark.

Writes, all or none: ``DIR/benchmark.log`` (OMPL's benchmark log: ``ompl_benchmark_statistics.py``
and Planner Arena read it), ``DIR/summary.csv`` (per planner statistics,
:mod:`rodplan.benchmark_stats`) and ``DIR/benchmark.png`` (time and success per planner). Exit
status 0 when the benchmark ran (whatever the planners solved), 1 on a failure while running, 2
on bad input.
"""

from __future__ import annotations

import argparse
import os

from .. import checks
from ..errors import InvalidInputError
from . import common, jobopts
from .common import option

HELP = "run several planners many times on a problem (OMPL's benchmark log)"

DEFAULT_PLANNERS = ("PRM", "LazyPRM", "RRTConnect")
DEFAULT_RUNS = 10
FILES = ("benchmark.log", "summary.csv", "benchmark.png")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", metavar="PROBLEM.yaml",
                   help="problem file (YAML; see the README's section Problem files), or a "
                        "directory of problem files (a class of "
                        "scripts/make_planning_classes.py): then one run per planner and "
                        "problem, with the file's seed, and the success, median time and state "
                        "checks per planner (DIR/runs.csv)")
    p.add_argument("--planners", metavar="P1,P2,...", default=",".join(DEFAULT_PLANNERS),
                   help="OMPL geometric planners, comma-separated (default: %(default)s); the "
                        "file's planner.params apply to the file's planner.name")
    p.add_argument("--runs", metavar="N", default=None,
                   help=f"runs per planner (default: {DEFAULT_RUNS}; not with a directory)")
    common.add_planning_options(
        p, time="time limit per run (default: the file's planner.time_limit)",
        seed="random seed of every planner's runs (default: the file's seed, else 0)",
        out="output directory (default: out/<problem file name>-benchmark)",
        no_simplify="do not let OMPL simplify the solutions (never simplified with "
                    "local_connection: B)")
    jobopts.add_arguments(p, None, "run the planners on P local processes, one planner each "
                          "(default: one after another in this process, the timing "
                          "undisturbed)", "planner")


def parse_planners(text: str) -> list[str]:
    """``P1,P2,...`` -> names, checked (InvalidInputError naming --planners)."""
    from ..planning.ompl_benchmark import check_planners

    names = [n.strip() for n in str(text).split(",")]
    if any(not n for n in names):
        raise InvalidInputError(f"--planners: expected names separated by commas, got {text!r}")
    try:
        return check_planners(names)
    except InvalidInputError as e:
        raise InvalidInputError(f"--planners: {e}") from None


def run(args: argparse.Namespace) -> int:
    from .. import benchmark_stats, jobs
    from ..atomic import check_output_dir, write_set
    from ..export import _write_text
    from ..planning.ompl_benchmark import benchmark
    from ..planning.solve import check_resolution

    planners = parse_planners(args.planners)
    if os.path.isdir(args.problem):
        return run_class(args, planners)
    runs = option(args.runs or str(DEFAULT_RUNS), "--runs", checks.integer, int, low=1)
    time_limit = option(args.time, "--time", checks.time_limit)
    seed = option(args.seed, "--seed", checks.seed, int)
    resolution = option(args.resolution, "--resolution", checks.number)
    problem = common.load_problem(args.problem, args.quiet)
    stem = os.path.splitext(os.path.basename(args.problem))[0]
    out = args.out or os.path.join("out", f"{stem}-benchmark")
    check_output_dir(out)
    check_resolution(problem, resolution, "--resolution")
    processes = jobopts.processes(args) or 1
    progress = common.Progress(args.quiet)
    result = benchmark(problem, planners, runs, time_limit=time_limit, seed=seed,
                       simplify=not args.no_simplify, resolution=resolution,
                       progress=progress, out_dir=out, processes=processes,
                       cluster=args.cluster, resume=args.resume, progress_bar=not args.quiet)
    rows = benchmark_stats.summarize(result)
    title = (f"{stem}: {runs} runs per planner, {result.time_limit:g} s each, local "
             f"connection {result.local_connection}")
    with jobs.deferred_interrupts():
        written = write_set(out, {
            "benchmark.log": _write_text(result.log),
            "summary.csv": _write_text(benchmark_stats.summary_csv(rows)),
            "benchmark.png": lambda path: benchmark_stats.plot(result, rows, path, title),
        })
        jobs.clear(out, "benchmark")
    print(benchmark_stats.summary_table(rows))
    found, _ = result.chunks
    again = f", {found} planners kept from the interrupted run" if found else ""
    print(f"{len(planners)} planners x {runs} runs in {result.wall_s:.1f} s on {result.where} "
          f"(seed {result.seed}{again}); wrote {', '.join(written)}")
    return common.EXIT_OK



#: options of one problem's benchmark that a directory's (one run per problem) has no use for
NOT_WITH_A_DIRECTORY = (("runs", "--runs"), ("processes", "--processes"),
                        ("cluster", "--cluster"), ("resume", "--resume"),
                        ("no_simplify", "--no-simplify"))


def run_class(args: argparse.Namespace, planners: list[str]) -> int:
    """A directory of problem files (a class of scripts/make_planning_classes.py): one run per
    planner and problem (the file's seed unless --seed; never simplified), success within the
    time limit (--time, else the first file's planner.time_limit) and median time per
    planner."""
    import csv
    import glob
    import io

    from .. import problem_classes as pc
    from ..atomic import check_output_dir, write_set
    from ..export import _write_text
    from ..planning.solve import check_resolution

    for key, flag in NOT_WITH_A_DIRECTORY:
        if getattr(args, key, None):
            raise InvalidInputError(f"{flag}: not used with a directory of problem files "
                                    f"({args.problem}: one run per planner and problem)")
    paths = sorted(glob.glob(os.path.join(args.problem, "*.yaml")))
    if not paths:
        raise InvalidInputError(f"{args.problem}: no problem files (*.yaml) in the directory")
    first = common.load_problem(paths[0], True)
    limit = option(args.time, "--time", checks.time_limit)
    if limit is None:
        limit = first.time_limit
    seed = option(args.seed, "--seed", checks.seed, int)
    resolution = option(args.resolution, "--resolution", checks.number)
    check_resolution(first, resolution, "--resolution")
    name = os.path.basename(os.path.normpath(args.problem))
    out = args.out or os.path.join("out", f"{name}-benchmark")
    check_output_dir(out)
    kw = {k: v for k, v in (("seed", seed), ("resolution", resolution)) if v is not None}
    rows = list(pc.run_problems(paths, planners, limit, progress=common.Progress(args.quiet),
                                **kw))
    buf = io.StringIO()
    w = csv.DictWriter(buf, list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    written = write_set(out, {"runs.csv": _write_text(buf.getvalue())})
    print(pc.table(pc.summarize(rows, limit)))
    print(f"{len(paths)} problems x {len(planners)} planners, {limit:g} s each; wrote "
          f"{', '.join(written)}")
    return common.EXIT_OK
