"""``rodplan equilibria PROBLEM.yaml --gripper X Y Z QX QY QZ QW [--count N] [--out DIR]``.

Every stable, collision-free equilibrium found with the moving gripper at that pose (world
frame, the problem's ``base_pose`` applied), inside the problem's sampling box and strain limit,
lowest energy first: one line each (index, energy, a); ``DIR/equilibria.csv`` (header
``index,energy,a1,...,a6``) and ``DIR/equilibria.png`` (the shapes side by side, as the paper's
Fig. 3), both or neither. The index is what ``equilibrium: INDEX`` of a gripper-pose start, via
point or goal refers to. Exit status 0 if at least one was found, 1 if none.
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile

import numpy as np

from .. import checks
from ..errors import InvalidInputError
from .common import EXIT_NOT_SOLVED, EXIT_OK, add_problem_argument, load_problem, option

HELP = "list the stable, collision-free equilibria with a gripper pose"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_problem_argument(p)
    p.add_argument("--gripper", metavar="V", nargs=7, required=True,
                   help="the moving gripper's pose in the world: X Y Z QX QY QZ QW")
    p.add_argument("--count", metavar="N", default="16",
                   help="how many equilibria to look for (default 16)")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default: out/<problem file name>_equilibria)")


def _pose(values: list[str]) -> np.ndarray:
    from ..collision import pose_from_spec

    try:
        v = [float(x) for x in values]
    except ValueError:
        raise InvalidInputError(f"--gripper: expected 7 numbers X Y Z QX QY QZ QW, got "
                                f"{' '.join(values)!r}") from None
    if not np.all(np.isfinite(v)):
        raise InvalidInputError(f"--gripper: expected 7 finite numbers, got {' '.join(values)!r}")
    return pose_from_spec({"position": v[:3], "quaternion": v[3:]}, "--gripper")


def run(args: argparse.Namespace) -> int:
    from .. import plots
    from ..taskspace import pose_equilibria

    count = option(args.count, "--count", checks.integer, int, low=1)
    world = _pose(args.gripper)
    problem = load_problem(args.problem, False, check_states=False)
    tip, E, energies = pose_equilibria(problem, world, count=count)
    name = os.path.splitext(os.path.basename(args.problem))[0]
    out = args.out or os.path.join("out", f"{name}_equilibria")
    if len(E) == 0:
        print("no stable, collision-free equilibrium inside the sampling box found with that "
              "gripper pose")
        return EXIT_NOT_SOLVED
    for i, (e, a) in enumerate(zip(energies, E, strict=True)):
        print(f"{i} {e:.10g} " + " ".join(f"{x:.17g}" for x in a))
    os.makedirs(out, exist_ok=True)
    csv_path = os.path.join(out, "equilibria.csv")
    png_path = os.path.join(out, "equilibria.png")
    fd, tmp = tempfile.mkstemp(dir=out, suffix=".csv.part")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["index", "energy", "a1", "a2", "a3", "a4", "a5", "a6"])
            for i, (e, a) in enumerate(zip(energies, E, strict=True)):
                w.writerow([i, repr(float(e)), *[repr(float(x)) for x in a]])
        plots.equilibria_figure(problem, world, E, energies, png_path, title=name)
        os.replace(tmp, csv_path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    print(f"wrote {csv_path}, {png_path}")
    return EXIT_OK

