#!/usr/bin/env python
"""How the error of a fitted from a seen centre line grows with the noise in the points.

For stable points a of the paper's box (c = (1, 1, 1), L = 1): ``--points`` centre-line points
at random arclengths (the base among them), Gaussian noise of standard deviation sigma (in
units of the rod's length) added to every point but the base, fitted by ``Rod.fit_shape``.
Reported per sigma: the median and largest relative error |a_fit - a| / |a|, the largest error
of the fitted tip position, and the median RMS residual. Run from the repository root::

    python scripts/bench_shapefit.py [--states 4] [--trials 2] [--points 15] [--json out.json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rodplan import Rod
from rodplan.shapefit import ShapeFitError


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=4)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--points", type=int, default=15)
    ap.add_argument("--sigmas", default="0,1e-5,1e-4,1e-3")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    rod = Rod()
    rng = np.random.default_rng(args.seed)
    box = np.array([2 * np.pi] * 3 + [100.0] * 3)
    S = np.zeros((0, 6))
    while len(S) < args.states:
        X = rng.uniform(-box, box, (8192, 6))
        S = np.vstack([S, X[rod.is_stable(X)]])
    S = S[: args.states]
    out = []
    for sigma in [float(x) for x in args.sigmas.split(",")]:
        rel, tip, rms, refused = [], [], [], 0
        for a in S:
            eq = rod.equilibrium(a, n=301)
            for _ in range(args.trials):
                idx = np.sort(np.concatenate(
                    [[0], rng.choice(np.arange(1, 301), args.points - 1, replace=False)]))
                P = eq.positions[idx] + sigma * rng.standard_normal((args.points, 3))
                P[0] = 0.0
                try:
                    fit = rod.fit_shape(P, max_rms=max(10 * sigma, 1e-6))
                except ShapeFitError:
                    refused += 1
                    continue
                rel.append(np.linalg.norm(fit.a - a) / np.linalg.norm(a))
                tip.append(np.linalg.norm(rod.tip(fit.a)[:3, 3] - eq.tip[:3, 3]))
                rms.append(fit.rms)
        row = {"sigma": sigma, "fits": len(rel), "refused": refused,
               "rel_error_median": float(np.median(rel)) if rel else None,
               "rel_error_max": float(np.max(rel)) if rel else None,
               "tip_error_max": float(np.max(tip)) if tip else None,
               "rms_median": float(np.median(rms)) if rms else None}
        out.append(row)
        print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
