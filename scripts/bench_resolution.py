"""How coarse may the motion check be? Miss rates of coarse straight-line checks in the chart.

Pairs of valid samples (stable, and free of self-collision when the radius is > 0) are drawn
uniformly from the paper's box, and each straight segment between them is checked with
FREECONF at a fine reference resolution. A check at a coarser resolution r looks at every
k-th reference point (k = floor(r / spacing), the end point always included), so its points
are at most r apart; it "misses" a segment when it passes and the reference does not. Also
reported: the chart length of the invalid stretches the reference finds (the shortest decide
the resolution needed). Feeds ``rodplan.planning.validity.DEFAULT_RESOLUTION``.

    python scripts/bench_resolution.py --pairs 400 --radius 0.01 --seed 0
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from rodplan import Rod
from rodplan.freeconf import FreeConf
from rodplan.tolerances import paper_box


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=400)
    ap.add_argument("--radius", type=float, default=0.01)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-length", type=float, default=60.0,
                    help="longest segment (chart units); RRTConnect's default range is ~69")
    ap.add_argument("--reference", type=float, default=0.05, help="reference resolution")
    ap.add_argument("--coarse", default="0.1,0.25,0.5,1,2,4")
    args = ap.parse_args(argv)

    rod = Rod((1, 1, 1), args.radius, 1.0)
    collision = None
    if args.radius > 0:
        from rodplan.collision import RodCollision

        collision = RodCollision(args.radius, 1.0)
    fc = FreeConf(rod, collision)
    rng = np.random.default_rng(args.seed)
    h = paper_box()
    pool = np.zeros((0, 6))
    while len(pool) < 4 * args.pairs:
        A = rng.uniform(-h, h, (20000, 6))
        pool = np.vstack([pool, A[fc.check_batch(A)[0]]])
    coarse = [float(x) for x in args.coarse.split(",")]
    rejected = 0
    missed = dict.fromkeys(coarse, 0)
    stretches: list[float] = []
    n_pairs = 0
    t0 = time.perf_counter()
    checks = 0
    i = 0
    while n_pairs < args.pairs and i + 1 < len(pool):
        a0 = pool[i]
        # a partner at a distance up to max_length: a point of the pool, pulled in if too far
        a1 = pool[i + 1]
        i += 2
        d = float(np.linalg.norm(a1 - a0))
        want = rng.uniform(0.0, args.max_length)
        if d > want:
            a1 = a0 + (a1 - a0) * (want / d)
            if not fc.is_valid(a1):
                continue
            d = want
        n = max(1, math.ceil(d / args.reference))
        t = np.arange(0, n + 1) / n
        ok, _ = fc.check_batch(a0 + t[:, None] * (a1 - a0))
        checks += n + 1
        n_pairs += 1
        if ok.all():
            continue
        rejected += 1
        bad = ~ok
        edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(int), 0]))
        for s, e in zip(edges[::2], edges[1::2], strict=True):
            stretches.append((e - s) * d / n)
        for r in coarse:
            k = max(1, int(r / (d / n)))
            idx = np.unique(np.r_[np.arange(0, n + 1, k), n])
            if ok[idx].all():
                missed[r] += 1
    dt = time.perf_counter() - t0
    print(f"{n_pairs} segments (lengths uniform in [0, {args.max_length:g}]), radius "
          f"{args.radius:g}, seed {args.seed}: {rejected} rejected at the reference "
          f"resolution {args.reference:g} ({checks} checks, {checks / dt:.0f}/s)")
    for r in coarse:
        print(f"  resolution {r:>5g}: misses {missed[r]:4d} of {rejected} rejected segments "
              f"({100 * missed[r] / max(rejected, 1):.1f} %)")
    if stretches:
        s = np.array(stretches)
        print(f"  invalid stretches: {len(s)}, chart length min {s.min():.3g}, 5 % "
              f"{np.percentile(s, 5):.3g}, median {np.median(s):.3g}")


if __name__ == "__main__":
    main()
