"""Write configs/figure3.yaml: the paper's Fig. 3 for the planar rod.

Both grippers begin and end in the same pose and the rod moves between two different stable
equilibria: the tip pose b = (x, 0, 0) (the grippers facing each other, x < 1) has the two
mirror-image buckled shapes a = (m, f1, 0) and (-m, f1, 0) (the mirror y -> -y maps
(m, f1, f2) to (-m, f1, -f2)); they are found with ``PlanarRod.equilibria_at`` and the lowest-
energy pair inside the sampling box is written as start and goal.

    python scripts/make_figure3.py [--x 0.8] [--out configs/figure3.yaml]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from rodplan.mechanics.planar import PlanarRod

HEADER = """\
# The paper's Fig. 3 (planar rod, section 3): both grippers begin and end in the same pose
# (tip at ({x:g}, 0) facing the base), and the rod moves between two different stable
# equilibria, buckled to one side and to the other. Written by scripts/make_figure3.py.
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--x", type=float, default=0.8, help="tip position along x (default 0.8)")
    ap.add_argument("--out", default="configs/figure3.yaml")
    args = ap.parse_args()
    rod = PlanarRod(stiffness=1.0, radius=0.01)
    moment_max, force_max = 2 * math.pi, 100.0
    E = rod.equilibria_at((args.x, 0.0, 0.0), count=8, rng=0)
    E = E[(np.abs(E[:, 0]) <= moment_max) & (np.abs(E[:, 1:]) <= force_max).all(axis=1)]
    energies = np.array([rod.equilibrium(a).energy for a in E])
    best = None
    for i in np.argsort(energies):
        a = E[i]
        mirror = np.array([-a[0], a[1], -a[2]])
        j = np.argmin(np.linalg.norm(E - mirror, axis=1))
        if np.linalg.norm(E[j] - mirror) < 1e-6 and a[0] > 0:
            best = (a, E[j])
            break
    if best is None:
        raise SystemExit("no mirror pair of stable equilibria in the box; try another --x")
    # by the mirror symmetry about the x axis (and the shape's about its middle) f2 = 0
    start, goal = (f"[{v[0]:.10f}, {v[1]:.10f}, 0.0]" for v in best)
    text = HEADER.format(x=args.x) + f"""\
rod: {{planar: true, stiffness: 1.0, radius: 0.01, length: 1.0}}
sampling: {{moment_max: {moment_max:.9f}, force_max: {force_max:g}}}
start: {start}
goal: {goal}
planner: {{name: RRTConnect, time_limit: 20.0}}
seed: 1
"""
    with open(args.out, "w", encoding="utf-8") as fh:
        fh.write(text)
    print(f"wrote {args.out}: start {start}, goal {goal}")


if __name__ == "__main__":
    main()
