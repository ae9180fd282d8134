"""``rodplan benchmark PROBLEM.yaml [--planners P1,P2,...] [--runs N] [--out DIR]`` (CONTRACT
section 6): several planners on one problem, many runs each, with OMPL's Benchmark.

Writes, all or none: ``DIR/benchmark.log`` (OMPL's benchmark log: ``ompl_benchmark_statistics.py``
and Planner Arena read it), ``DIR/summary.csv`` (per planner statistics,
:mod:`rodplan.benchmarks`) and ``DIR/benchmark.png`` (time and success per planner). Exit
status 0 when the benchmark ran (whatever the planners solved), 1 on a failure while running, 2
on bad input.
"""

from __future__ import annotations

import argparse
import os

from ..cli import EXIT_OK, _positive_float, _Progress, _seed, register
from ..errors import InvalidInputError

DEFAULT_PLANNERS = ("PRM", "LazyPRM", "RRTConnect")
DEFAULT_RUNS = 10
FILES = ("benchmark.log", "summary.csv", "benchmark.png")


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", metavar="PROBLEM.yaml", help="problem file (CONTRACT section 4)")
    p.add_argument("--planners", metavar="P1,P2,...", default=",".join(DEFAULT_PLANNERS),
                   help="OMPL geometric planners, comma-separated (default: %(default)s); the "
                        "file's planner.params apply to the file's planner.name")
    p.add_argument("--runs", metavar="N", default=str(DEFAULT_RUNS),
                   help="runs per planner (default: %(default)s)")
    p.add_argument("--time", metavar="SECONDS", type=_positive_float,
                   help="time limit per run (default: the file's planner.time_limit)")
    p.add_argument("--seed", metavar="N", type=_seed,
                   help="random seed of every planner's runs (default: the file's seed, else 0)")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default: out/<problem file name>-benchmark)")
    p.add_argument("--no-simplify", action="store_true",
                   help="do not let OMPL simplify the solutions (never simplified with "
                        "local_connection: B)")
    p.add_argument("--resolution", metavar="DA", type=_positive_float,
                   help="motion-check resolution in chart units (default: "
                        "rodplan.planning.validity.default_resolution)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")


def parse_planners(text: str) -> list[str]:
    """``P1,P2,...`` -> names, checked (InvalidInputError naming --planners)."""
    from ..planning.benchmark import check_planners

    names = [n.strip() for n in str(text).split(",")]
    if any(not n for n in names):
        raise InvalidInputError(f"--planners: expected names separated by commas, got {text!r}")
    try:
        return check_planners(names)
    except InvalidInputError as e:
        raise InvalidInputError(f"--planners: {e}") from None


def parse_runs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = None
    if n is None or n < 1:
        raise InvalidInputError(f"--runs: must be an integer >= 1, got {text!r}")
    return n


def _run(args: argparse.Namespace) -> int:
    from .. import benchmarks
    from ..atomic import check_output_dir, write_set
    from ..export import _write_text
    from ..planning.benchmark import benchmark
    from ..planning.solve import check_resolution
    from ..problem import load_problem

    planners = parse_planners(args.planners)
    runs = parse_runs(args.runs)
    problem = load_problem(args.problem)
    if len(problem.via):
        raise InvalidInputError(f"{args.problem}: via: benchmarks of problems with via points "
                                "are not supported")
    stem = os.path.splitext(os.path.basename(args.problem))[0]
    out = args.out or os.path.join("out", f"{stem}-benchmark")
    check_output_dir(out)
    check_resolution(problem, args.resolution, "--resolution")
    progress = _Progress(args.quiet)
    result = benchmark(problem, planners, runs, time_limit=args.time, seed=args.seed,
                       simplify=not args.no_simplify, resolution=args.resolution,
                       progress=progress)
    rows = benchmarks.summarize(result)
    title = (f"{stem}: {runs} runs per planner, {result.time_limit:g} s each, local "
             f"connection {result.local_connection}")
    written = write_set(out, {
        "benchmark.log": _write_text(result.log),
        "summary.csv": _write_text(benchmarks.summary_csv(rows)),
        "benchmark.png": lambda path: benchmarks.plot(result, rows, path, title),
    })
    print(benchmarks.summary_table(rows))
    print(f"{len(planners)} planners x {runs} runs in {result.wall_s:.1f} s (seed "
          f"{result.seed}); wrote {', '.join(written)}")
    return EXIT_OK


register("benchmark", "run several planners many times on a problem (OMPL's benchmark log)",
         _args, _run)
