"""The stable set of the planar rod's chart over the sampling box, drawn in 3-D, with a plan.

The chart of the planar rod (paper section 3) is R^3 = (m, f1, f2), so its stable set (no
conjugate point on (0, 1]) can be drawn whole: the verdict of ``PlanarRod.is_stable`` on a grid
of the box |m| <= 2 pi, |f1|, |f2| <= 100 (c = 1, length 1), shown as slices of constant m
stacked in 3-D (filled: stable), and slice by slice in 2-D. The plan of configs/figure3.yaml
(the paper's Fig. 3: same gripper pose at both ends, two different equilibria) is drawn as a
curve in the chart; every one of its states lies in the stable set.

    python scripts/planar_stable_set.py [--n 101] [--slices 13] [--out docs/planar_stable_set.png]
"""

from __future__ import annotations

import argparse
import os
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rodplan.mechanics.planar import PlanarRod  # noqa: E402
from rodplan.planning import plan  # noqa: E402
from rodplan.problem import load_problem  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")


def stable_grid(rod: PlanarRod, ms, fs) -> np.ndarray:
    """(len(ms), len(fs), len(fs)) verdicts, [i, j, k] at (ms[i], fs[j] = f1, fs[k] = f2)."""
    F1, F2 = np.meshgrid(fs, fs, indexing="ij")
    out = np.empty((len(ms), len(fs), len(fs)), bool)
    for i, m in enumerate(ms):
        A = np.column_stack([np.full(F1.size, m), F1.ravel(), F2.ravel()])
        out[i] = rod.is_stable(A).reshape(F1.shape)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=101, help="grid points per force axis")
    ap.add_argument("--slices", type=int, default=13, help="slices of constant m")
    ap.add_argument("--problem", default=os.path.join(ROOT, "configs", "figure3.yaml"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "planar_stable_set.png"))
    args = ap.parse_args()
    problem = load_problem(args.problem)
    rod = problem.rod
    mm, fm = problem.moment_max, problem.force_max
    ms = np.linspace(-mm, mm, args.slices)
    fs = np.linspace(-fm, fm, args.n)
    t0 = time.perf_counter()
    S = stable_grid(rod, ms, fs)
    t_grid = time.perf_counter() - t0
    result = plan(problem, seed=problem.seed, progress=None)
    if not result.solved:
        raise SystemExit(f"the plan of {args.problem} was not solved: {result.message}")
    P = result.path
    on_path = rod.is_stable(P)
    print(f"grid {S.size} points in {t_grid:.1f} s: stable share {S.mean():.3f}; plan "
          f"{len(P)} states, all stable: {bool(on_path.all())}")

    fig = plt.figure(figsize=(15, 7.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    F1, F2 = np.meshgrid(fs, fs, indexing="ij")
    cmap = matplotlib.colors.ListedColormap([(1, 1, 1, 0), (0.2, 0.45, 0.8, 1.0)])
    for i, m in enumerate(ms):
        ax.contourf(F1, F2, S[i].astype(float), levels=[-0.5, 0.5, 1.5], zdir="z", offset=m,
                    cmap=cmap, alpha=0.28)
    ax.plot(P[:, 1], P[:, 2], P[:, 0], color="tab:red", lw=2.0, label="plan (configs/figure3)")
    W = result.waypoints
    ax.scatter(W[:, 1], W[:, 2], W[:, 0], color="tab:red", s=18)
    ax.scatter(*P[0, [1, 2, 0]], color="k", s=40, marker="o", label="start")
    ax.scatter(*P[-1, [1, 2, 0]], color="k", s=60, marker="*", label="goal")
    ax.set_xlim(-fm, fm)
    ax.set_ylim(-fm, fm)
    ax.set_zlim(-mm, mm)
    ax.set_xlabel("f1 (a2)")
    ax.set_ylabel("f2 (a3)")
    ax.set_zlabel("m (a1)")
    ax.view_init(elev=18, azim=-58)
    ax.legend(loc="upper left", fontsize=9)
    ax.set_title(f"stable set of the planar chart (blue), {args.slices} slices of constant m;\n"
                 f"{S.mean() * 100:.1f} % of the box |m| <= 2 pi, |f| <= 100 (c = 1, L = 1)",
                 fontsize=10)
    # slices in 2-D, with the plan's states near each slice
    picks = np.linspace(0, len(ms) - 1, 6).round().astype(int)
    dm = ms[1] - ms[0] if len(ms) > 1 else mm
    for p, i in enumerate(picks):
        a2 = fig.add_subplot(2, 6, 4 + p + (3 if p >= 3 else 0))
        a2.imshow(S[i].T, origin="lower", extent=(-fm, fm, -fm, fm), cmap=cmap,
                  interpolation="nearest")
        near = np.abs(P[:, 0] - ms[i]) <= dm / 2
        a2.plot(P[near, 1], P[near, 2], ".", color="tab:red", ms=3)
        a2.set_title(f"m = {ms[i]:.2f}", fontsize=9)
        a2.tick_params(labelsize=6)
        if p % 3 == 0:
            a2.set_ylabel("f2", fontsize=8)
        if p >= 3:
            a2.set_xlabel("f1", fontsize=8)
    fig.suptitle("Planar rod (paper section 3): the whole stable set of the chart (m, f1, f2) "
                 "with a quasi-static plan in it (red; near-slice states on the right)",
                 fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
