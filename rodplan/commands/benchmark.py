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
from . import common
from .common import option

HELP = "run several planners many times on a problem (OMPL's benchmark log)"

DEFAULT_PLANNERS = ("PRM", "LazyPRM", "RRTConnect")
DEFAULT_RUNS = 10
FILES = ("benchmark.log", "summary.csv", "benchmark.png")


def add_arguments(p: argparse.ArgumentParser) -> None:
    common.add_problem_argument(p)
    p.add_argument("--planners", metavar="P1,P2,...", default=",".join(DEFAULT_PLANNERS),
                   help="OMPL geometric planners, comma-separated (default: %(default)s); the "
                        "file's planner.params apply to the file's planner.name")
    p.add_argument("--runs", metavar="N", default=str(DEFAULT_RUNS),
                   help="runs per planner (default: %(default)s)")
    common.add_planning_options(
        p, time="time limit per run (default: the file's planner.time_limit)",
        seed="random seed of every planner's runs (default: the file's seed, else 0)",
        out="output directory (default: out/<problem file name>-benchmark)",
        no_simplify="do not let OMPL simplify the solutions (never simplified with "
                    "local_connection: B)")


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
    from .. import benchmark_stats
    from ..atomic import check_output_dir, write_set
    from ..export import _write_text
    from ..planning.ompl_benchmark import benchmark
    from ..planning.solve import check_resolution

    planners = parse_planners(args.planners)
    runs = option(args.runs, "--runs", checks.integer, int, low=1)
    time_limit = option(args.time, "--time", checks.time_limit)
    seed = option(args.seed, "--seed", checks.seed, int)
    resolution = option(args.resolution, "--resolution", checks.number)
    problem = common.load_problem(args.problem, args.quiet)
    stem = os.path.splitext(os.path.basename(args.problem))[0]
    out = args.out or os.path.join("out", f"{stem}-benchmark")
    check_output_dir(out)
    check_resolution(problem, resolution, "--resolution")
    progress = common.Progress(args.quiet)
    result = benchmark(problem, planners, runs, time_limit=time_limit, seed=seed,
                       simplify=not args.no_simplify, resolution=resolution,
                       progress=progress)
    rows = benchmark_stats.summarize(result)
    title = (f"{stem}: {runs} runs per planner, {result.time_limit:g} s each, local "
             f"connection {result.local_connection}")
    written = write_set(out, {
        "benchmark.log": _write_text(result.log),
        "summary.csv": _write_text(benchmark_stats.summary_csv(rows)),
        "benchmark.png": lambda path: benchmark_stats.plot(result, rows, path, title),
    })
    print(benchmark_stats.summary_table(rows))
    print(f"{len(planners)} planners x {runs} runs in {result.wall_s:.1f} s (seed "
          f"{result.seed}); wrote {', '.join(written)}")
    return common.EXIT_OK

