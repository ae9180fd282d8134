"""``rodplan roadmap build PROBLEM.yaml [--milestones N] [--neighbors K] [--processes P |
--cluster ADDRESS] [--resume] [--out DIR]``: a roadmap of the problem's rod, box and
obstacles, built once and reused by ``rodplan plan PROBLEM.yaml --roadmap DIR``
(:mod:`rodplan.planning.roadmap`).

Writes, both or neither: ``DIR/roadmap.ompl`` (OMPL PlannerDataStorage) and
``DIR/roadmap.json`` (what the roadmap is of, a hash of it, the counts and the build's
figures). Exit status 0 when built, 1 on a failure while running, 2 on bad input.
"""

from __future__ import annotations

import argparse
import os

from .. import checks
from . import common, jobopts
from .common import option

HELP = "build a roadmap once, to reuse with `rodplan plan --roadmap DIR`"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..planning.roadmap import DEFAULT_MILESTONES, DEFAULT_NEIGHBORS

    sub = p.add_subparsers(dest="roadmap_command", metavar="ACTION", required=True)
    b = sub.add_parser("build", help="build a roadmap and store it",
                       description="build a roadmap of the problem's rod, box and obstacles")
    common.add_problem_argument(b)
    b.add_argument("--milestones", metavar="N", default=str(DEFAULT_MILESTONES),
                   help="valid milestones (default: %(default)s)")
    b.add_argument("--neighbors", metavar="K", default=str(DEFAULT_NEIGHBORS),
                   help="nearest neighbours each milestone is joined to (default: "
                        "%(default)s)")
    jobopts.add_arguments(b, None, "worker processes (default: the cores, at most 2)",
                          "milestone or edge chunk")
    b.add_argument("--seed", metavar="N", default="0",
                   help="random seed of the milestones (default: 0)")
    b.add_argument("--out", metavar="DIR",
                   help="output directory (default: out/<problem file name>-roadmap)")
    common.add_resolution_and_quiet(b)


def run(args: argparse.Namespace) -> int:
    milestones = option(args.milestones, "--milestones", checks.integer, int, low=2)
    neighbors = option(args.neighbors, "--neighbors", checks.integer, int, low=1)
    processes = jobopts.processes(args)
    seed = option(args.seed, "--seed", checks.seed, int)
    resolution = option(args.resolution, "--resolution", checks.number)
    from ..planning.roadmap import FILE, SIDECAR, build

    problem = common.load_problem(args.problem, args.quiet, check_states=False)
    stem = os.path.splitext(os.path.basename(args.problem))[0]
    out = args.out or os.path.join("out", f"{stem}-roadmap")
    side = build(problem, out, milestones=milestones, neighbors=neighbors, processes=processes,
                 seed=seed, resolution=resolution, progress=common.Progress(args.quiet),
                 cluster=args.cluster, resume=args.resume)
    print(f"roadmap of {side['milestones']} milestones and {side['edges']} edges (of "
          f"{side['candidate_edges']} tried, {side['points_checked']} points checked) in "
          f"{side['build_s']:.1f} s on {side['where']}; {side['file_bytes']} bytes")
    print(f"wrote {os.path.join(out, FILE)}, {os.path.join(out, SIDECAR)}")
    return common.EXIT_OK
