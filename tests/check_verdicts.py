"""Theorem 7 verdicts of rodplan against the tests' independent reference, at a size the test
suite does not run.

Samples are drawn uniformly from the paper's box |a1..a3| <= 2 pi, |a4..a6| <= 100
(``--mode box``), or only those rodplan calls stable (``--mode stable``: the hard cases, since
97 % of the box is unstable and most of it far from the boundary). Each is decided by

* ``rod.is_stable`` (screening pass, then the full count),
* ``rod.shapes(..., screen=False)`` (the full count alone, as the motion validator runs it),
* ``tests/reference.py``: scipy DOP853 at rtol 1e-10, a Maslov index counted as eigen-angles
  of the unitary (J + iP)(J - iP)^-1 passing through pi (its own method, not the kernel's),

and every disagreement is printed with the reference's conjugate points.

    python tests/check_verdicts.py --mode box --samples 3000 --seed 11
    python tests/check_verdicts.py --mode stable --samples 1200 --seed 12

It lives in tests/ next to the reference it uses (Python puts a script's own folder first on
sys.path); pytest does not collect it (not a test_*.py file).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import reference as ref  # tests/reference.py: this script sits next to it, in sys.path[0]

import rodplan


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", choices=("box", "stable"), default="box")
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stiffness", default="1,1,1", help="c1,c2,c3")
    args = ap.parse_args(argv)

    c = tuple(float(x) for x in args.stiffness.split(","))
    rod = rodplan.Rod(c)
    rng = np.random.default_rng(args.seed)

    def box(k: int) -> np.ndarray:
        return np.c_[rng.uniform(-2 * np.pi, 2 * np.pi, (k, 3)), rng.uniform(-100, 100, (k, 3))]

    t0 = time.perf_counter()
    if args.mode == "box":
        A = box(args.samples)
    else:
        found: list[np.ndarray] = []
        while sum(len(f) for f in found) < args.samples:
            B = box(20_000)
            found.append(B[rod.is_stable(B)])
        A = np.concatenate(found)[:args.samples]
    ours = rod.is_stable(A)
    count_only = rod.shapes(A, 2, screen=False)[0]
    verdicts = ref.stability(A, c)
    theirs = np.array([v.stable for v in verdicts])
    bad = np.flatnonzero(theirs != ours)
    print(f"{args.mode}: {len(A)} samples, c = {c}, seed {args.seed}: rodplan stable "
          f"{int(ours.sum())}, reference stable {int(theirs.sum())}, disagreements {len(bad)}; "
          f"full count alone differs from is_stable on {int((count_only != ours).sum())} "
          f"({time.perf_counter() - t0:.0f} s)")
    for i in bad:
        pts = ", ".join(f"{p:.6f}" for p in verdicts[i].points)
        print(f"  a = {A[i].tolist()}: rodplan {bool(ours[i])}, reference {bool(theirs[i])} "
              f"(conjugate points {pts or 'none'})")


if __name__ == "__main__":
    main()
