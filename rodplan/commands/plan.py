"""``rodplan plan PROBLEM.yaml``: plan a path and write the outputs (rodplan.export)."""

from __future__ import annotations

import argparse
import os

from .. import checks
from ..errors import InvalidInputError
from .common import (
    EXIT_NOT_SOLVED,
    EXIT_OK,
    Progress,
    add_planning_options,
    add_problem_argument,
    load_problem,
    option,
    say,
)

HELP = "plan a path from a problem file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_problem_argument(p)
    p.add_argument("--planner", metavar="NAME",
                   help="OMPL geometric planner class name (overrides planner.name; the "
                        "file's planner.params are then not used)")
    add_planning_options(
        p, time="time limit for planning (overrides planner.time_limit)",
        seed="random seed (overrides seed)",
        out="output directory (default: out/<problem file name without .yaml>)",
        no_simplify="keep the planner's path as it is (no PathSimplifier)")
    p.add_argument("--roadmap", metavar="DIR",
                   help="plan on the roadmap stored in DIR by `rodplan roadmap build` (PRM or "
                        "LazyPRM; default LazyPRM, which re-checks edges lazily)")
    p.add_argument("--show", action="store_true",
                   help="also write the storyboard DIR/storyboard.png (as `rodplan show DIR`)")


def run(args: argparse.Namespace) -> int:
    time_limit = option(args.time, "--time", checks.time_limit)
    seed = option(args.seed, "--seed", checks.seed, int)
    resolution = option(args.resolution, "--resolution", checks.number)
    from ..atomic import check_output_dir
    from ..export import write_result
    from ..planning import plan
    from ..planning.registry import planner_class
    from ..planning.solve import check_resolution

    if args.planner is not None:
        try:
            planner_class(args.planner)
        except InvalidInputError as e:
            raise InvalidInputError(f"--planner: {e}") from None
    problem = load_problem(args.problem, args.quiet)
    if problem.execution is not None:
        from ..timing import quasi_static_warning

        warning = quasi_static_warning(problem.rod, problem.execution)
        if warning:
            say(warning)
    if args.planner is not None and args.planner != problem.planner and problem.planner_params:
        say(f"note: planner.params of the file are for {problem.planner}; not used with "
            f"--planner {args.planner}")
    out = args.out or os.path.join("out", os.path.splitext(os.path.basename(args.problem))[0])
    check_output_dir(out)  # before planning, not after
    check_resolution(problem, resolution, "--resolution")
    progress = Progress(args.quiet)
    planner, roadmap = args.planner, None
    if args.roadmap is not None:
        from ..planning.roadmap import ROADMAP_PLANNERS, load

        roadmap = load(args.roadmap, problem, resolution)
        if planner is None and problem.planner not in ROADMAP_PLANNERS:
            planner = "LazyPRM"
    result = plan(problem, planner=planner, time_limit=time_limit, seed=seed,
                  simplify=not args.no_simplify, resolution=resolution, progress=progress,
                  roadmap=roadmap)
    written = write_result(out, result, problem)
    if roadmap is not None:
        print(f"roadmap {args.roadmap}: {roadmap.side['milestones']} milestones, read in "
              f"{result.load_s:.3f} s")
    if result.exact:
        print(f"solved exactly with {result.planner} in {result.time_s:.2f} s (seed "
              f"{result.seed}): {len(result.waypoints)} waypoints, {len(result.path)} states, "
              f"path length {result.path_length_a:.4g} in A")
    elif result.solved:
        print(f"only approximately solved with {result.planner} in {result.time_s:.2f} s "
              f"(seed {result.seed}): {result.message}")
    else:
        print(f"not solved with {result.planner} in {result.time_s:.2f} s (seed "
              f"{result.seed}): {result.message}")
    if args.show and result.solved:
        from .. import plots

        written.append(plots.storyboard(plots.load_plan_output(out),
                                        os.path.join(out, "storyboard.png")))
    print(f"wrote {', '.join(written)}")
    return EXIT_OK if result.exact else EXIT_NOT_SOLVED
