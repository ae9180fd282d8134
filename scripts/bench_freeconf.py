#!/usr/bin/env python
"""Cost of FREECONF, split into its parts, for 0, 1, 5 and 20 obstacles.

Every figure is microseconds per call from Python, one chart point at a time (as a planner's
validity checker calls it), on stable points of the paper's box (|m_i| <= 2 pi, |f_i| <= 100;
only stable points reach the collision tests). The parts:

- chart: the abnormal-set test (``rod.abnormal_distance``);
- stability: the Theorem 7 verdict alone (``rod.stability``), the reference every ratio uses;
- stability+shape: verdict, tip and centre line in one pass (``rod.shapes``), what FREECONF runs;
- self: self-collision of the centre line (``RodCollision.self_collision``; also the numpy and
  FCL-manager methods, for comparison);
- obstacles: the obstacle test (``RodCollision.obstacle_collision``: numba pre-filter, FCL
  narrow phase);
- freeconf: ``FreeConf.check`` end to end, and ``check_batch`` per point on a batch of box
  samples (mostly unstable: the screening pass settles them).

Obstacles are random boxes, spheres, cylinders, capsules and meshes (a 12-triangle cube and an
8-triangle octahedron) in the rod's reach; the fraction of points that collide is printed. The
last row has 20 obstacles three times larger, a cluttered scene where the narrow phase works.

The last table times ``check_batch`` on the points of motions (34 points along a short
segment from each stable point, batches of 9 and 25 as the motion validator's two batches,
without the screening pass) with the self-collision test run inside the shapes kernel
(``RodCollision.self_rows``, the default) and after it in a second kernel call, alternately
batch by batch on 1 and on 2 kernel threads, so both see the same machine. Run from the
repository root (about 30 s)::

    python scripts/bench_freeconf.py [--stable 300] [--radius 0.01] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation

import rodplan
from rodplan.collision import Obstacle, RodCollision, curvature_bound
from rodplan.freeconf import FreeConf
from rodplan.threads import set_threads

CUBE_V = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
CUBE_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                   [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
OCTA_V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
OCTA_F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5],
                   [0, 3, 5]])


def box_samples(rng, count):
    return np.concatenate([rng.uniform(-2 * np.pi, 2 * np.pi, (count, 3)),
                           rng.uniform(-100, 100, (count, 3))], axis=1)


def obstacles(rng, count, scale=1.0):
    """count random obstacles in the rod's reach; scale multiplies their sizes."""
    out = []
    for k in range(count):
        T = np.eye(4)
        T[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        T[:3, 3] = rng.uniform([-0.5, -0.8, -0.8], [1.1, 0.8, 0.8])
        kind = k % 6
        if kind == 0:
            out.append(Obstacle.box(scale * rng.uniform(0.03, 0.15, 3), T))
        elif kind == 1:
            out.append(Obstacle.sphere(scale * rng.uniform(0.02, 0.08), T))
        elif kind == 2:
            out.append(Obstacle.cylinder(scale * rng.uniform(0.01, 0.05),
                                       scale * rng.uniform(0.05, 0.2), T))
        elif kind == 3:
            out.append(Obstacle.capsule(scale * rng.uniform(0.01, 0.05),
                                      scale * rng.uniform(0.05, 0.2), T))
        elif kind == 4:
            out.append(Obstacle.mesh(CUBE_V * scale * rng.uniform(0.03, 0.15, 3), CUBE_F, T))
        else:
            out.append(Obstacle.mesh(OCTA_V * scale * rng.uniform(0.03, 0.08), OCTA_F, T))
    return out


def per_call_us(fn, items, repeat=3):
    """Best of ``repeat`` passes over items: microseconds per call."""
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for x in items:
            fn(x)
        best = min(best, time.perf_counter() - t)
    return best / len(items) * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stable", type=int, default=300, help="stable points to time")
    ap.add_argument("--radius", type=float, default=0.01)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rod = rodplan.Rod((1.0, 1.0, 1.0), args.radius, 1.0)

    S = []
    while sum(len(x) for x in S) < args.stable:
        A = box_samples(rng, 5000)
        S.append(A[rod.stability(A)[0]])
    S = np.concatenate(S)[: args.stable]
    mixed = box_samples(rng, 2000)
    base = RodCollision(rod.radius, rod.length)
    n = base.nodes_for(float(curvature_bound(rod.stiffness, S).max()))
    _, _, _, P = rod.shapes(S, n)
    one = [a[None, :] for a in S]
    fc0 = FreeConf(rod, base)
    fc0.check(S[0])  # compile and warm up everything once
    for m in ("numpy", "fcl"):
        RodCollision(rod.radius, rod.length, self_method=m).self_collision(P[0])

    t_chart = per_call_us(rod.abnormal_distance, S)
    t_stab = per_call_us(rod.stability, one)
    t_shape = per_call_us(lambda a: rod.shapes(a, n), one)
    t_self = per_call_us(base.self_collision, P)
    t_self_np = per_call_us(RodCollision(rod.radius, 1.0, self_method="numpy").self_collision,
                            P[:100], repeat=1)
    t_self_fcl = per_call_us(RodCollision(rod.radius, 1.0, self_method="fcl").self_collision,
                             P[:30], repeat=1)
    print(f"rod: stiffness (1, 1, 1), radius {rod.radius:g}, length 1; {len(S)} stable points "
          f"of the paper's box; {n} nodes (delta = {base.delta:.2g}, "
          f"skip gap {base.skip_gap(n)} segments)")
    print(f"chart            {t_chart:8.1f} us")
    print(f"stability        {t_stab:8.1f} us   (the reference: 1.00)")
    print(f"stability+shape  {t_shape:8.1f} us   ({t_shape / t_stab:.2f} x stability)")
    print(f"self-collision   {t_self:8.1f} us   ({t_self / t_stab:.3f} x stability; "
          f"numpy {t_self_np:.0f} us, FCL manager {t_self_fcl:.0f} us)")
    print()
    print("obstacles  collide  obstacle-test  self+obst/stab  check() us  check/stab  "
          "check_batch us/pt (box samples)")
    for count, scale in ((0, 1), (1, 1), (5, 1), (20, 1), (20, 3)):
        col = RodCollision(rod.radius, rod.length, obstacles(rng, count, scale))
        fc = FreeConf(rod, col)
        col.obstacle_collision(P[0])
        t_obs = per_call_us(col.obstacle_collision, P)
        t_check = per_call_us(fc.check, S)
        hit = np.mean([col.explain(p) is not None for p in P])
        t0 = time.perf_counter()
        fc.check_batch(mixed)
        t_batch = (time.perf_counter() - t0) / len(mixed) * 1e6
        label = f"{count}" if scale == 1 else f"{count} (x{scale:g})"
        print(f"{label:>9}  {hit:7.0%}  {t_obs:10.1f} us  {(t_self + t_obs) / t_stab:14.3f}  "
              f"{t_check:10.1f}  {t_check / t_stab:10.2f}  {t_batch:10.1f}")
    motion_batches(rod, S, rng)


def motion_batches(rod, S, rng, repeat=3):
    """check_batch on motion points: the self-collision test inside the shapes kernel
    against after it, alternately (module docstring)."""
    fused = FreeConf(rod, RodCollision(rod.radius, rod.length))
    apart_col = RodCollision(rod.radius, rod.length)
    apart_col.self_rows = lambda n: None  # the second kernel call (collides_batch)
    apart = FreeConf(rod, apart_col)
    segs = []
    for a in S:
        d = rng.normal(size=6)
        d /= np.linalg.norm(d)
        segs.append(a + np.linspace(0.05, 1.5, 34)[:, None] * d * np.r_[0.3, 0.3, 0.3, 3, 3, 3])
    print()
    print("motion points (no screening): us per point, self-collision test inside the shapes "
          "kernel / in a second call")
    for threads in (1, 2):
        set_threads(threads)
        for size in (9, 25):
            t = {"fused": np.inf, "apart": np.inf}
            for _ in range(repeat):
                acc = {"fused": 0.0, "apart": 0.0}
                for P in segs:
                    for name, fc in (("fused", fused), ("apart", apart)):
                        t0 = time.perf_counter()
                        ok = fc.check_batch(P[:size], screen=False)[0]
                        acc[name] += time.perf_counter() - t0
                    if ok.any():
                        assert np.array_equal(ok, apart.check_batch(P[:size], screen=False)[0])
                for name in t:
                    t[name] = min(t[name], acc[name])
            per = {k: v / (size * len(segs)) * 1e6 for k, v in t.items()}
            print(f"  {threads} thread{'s' if threads > 1 else ' '}, batches of {size:2d}: "
                  f"{per['fused']:6.1f} / {per['apart']:6.1f} us  "
                  f"({t['apart'] / t['fused']:.2f}x)")
    set_threads(None)


if __name__ == "__main__":
    main()
