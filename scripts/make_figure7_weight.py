#!/usr/bin/env python
"""The paper's Fig. 7 with weight: P(A-connection) and P(B-connection) against the distance
in A, B and U for rods with w L^3 / c = 0, 0.5, 1, 2 (base horizontal, gravity -z), from the
runs of ``rodplan experiment connection --weight W --out DIR`` (their connection.csv), and a
table of the rates and of the claim's bins (rodplan.experiments.claim_bins / claim_check).

    python scripts/make_figure7_weight.py out/fig7_w0 out/fig7_w0.5 out/fig7_w1 out/fig7_w2 \
        --weights 0,0.5,1,2 --out docs/connection_weight.png
"""

from __future__ import annotations

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rodplan.experiments import (  # noqa: E402
    DISTANCES,
    claim_bins,
    claim_check,
    read_csv,
    success_by_distance,
)

LABELS = {"A": "distance in A: |a' - a|", "B": "distance in B", "U": "distance in U"}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", nargs="+")
    p.add_argument("--weights", required=True)
    p.add_argument("--out", default="docs/connection_weight.png")
    p.add_argument("--bins", type=int, default=10)
    args = p.parse_args()
    weights = [float(x) for x in args.weights.split(",")]
    runs = [read_csv(os.path.join(d, "connection.csv")) for d in args.dirs]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(runs)))
    print("| w L^3 / c | pairs | A-connected | B-connected | bins where B beats A |")
    print("|---|---|---|---|---|")
    for rows, w, col in zip(runs, weights, colors, strict=True):
        for ax, (c, name) in zip(axes, DISTANCES, strict=True):
            d = rows[:, c]
            bins = np.linspace(0.0, float(np.quantile(d, 0.99)), args.bins + 1)
            keep = d <= bins[-1]
            x, fa, n = success_by_distance(d[keep], rows[keep, 15] > 0.5, bins)
            _, fb, _ = success_by_distance(d[keep], rows[keep, 16] > 0.5, bins)
            ok = n >= 5
            ax.plot(x[ok], fa[ok], "o-", color=col, label=f"A, w L^3/c = {w:g}")
            ax.plot(x[ok], fb[ok], "^--", color=col, label=f"B, w L^3/c = {w:g}")
            ax.set_xlabel(LABELS[name])
            ax.set_ylim(-0.02, 1.02)
        nb, fails = len(claim_bins(rows)), claim_check(rows)
        print(f"| {w:g} | {len(rows)} | {100 * rows[:, 15].mean():.1f} % | "
              f"{100 * rows[:, 16].mean():.1f} % | {len(fails)} of {nb} |")
    axes[0].set_ylabel("probability of connection")
    axes[0].legend(fontsize=7, ncol=2, loc="center right")  # the empty band between A and B
    fig.suptitle("Fig. 7 with weight: A-connection (solid) and B-connection (dashed), "
                 f"{', '.join(str(len(r)) for r in runs)} pairs; base horizontal, gravity -z",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
