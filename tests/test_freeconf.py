"""FREECONF (paper Fig. 6): chart, stability, self-collision, obstacles, with the reason."""

from __future__ import annotations

import math

import numpy as np
import pytest
from collision_cases import box_samples, random_obstacles, stable_box_samples

import rodplan
from rodplan.collision import RodCollision, curvature_bound
from rodplan.freeconf import FreeConf

C3 = 2.0
RADIUS = 0.02
K_CLOSE = 2 * math.pi * C3  # a pure moment this large bends the rod into a full circle


def _rod():
    return rodplan.Rod((1.0, C3, C3), RADIUS, 1.0)  # c2 = c3: the arcs below are stable


def _arc_point(k, s):
    """Point s of the arc of a pure moment k: the circle of radius c3 / k tangent to x."""
    R = C3 / k
    return np.array([R * math.sin(s / R), R * (1 - math.cos(s / R)), 0.0])


def _freeconf(obstacles=(), base_pose=None):
    rod = _rod()
    return FreeConf(rod, RodCollision.from_spec(rod, list(obstacles), base_pose=base_pose))


def _unstable_point(rod):
    A = box_samples(np.random.default_rng(0), 200)
    stable, s_first = rod.stability(A)
    k = int(np.flatnonzero(~stable & rod.in_chart(A))[0])
    return A[k], s_first[k]


def test_each_failure_has_its_reason():
    k_valid = 0.3 * K_CLOSE
    sphere_at = _arc_point(k_valid, 0.5) + [0, 0, 0.05 + RADIUS - 0.005]
    fc = _freeconf([{"type": "sphere", "radius": 0.05, "position": sphere_at.tolist()}])
    rod = fc.rod

    r = fc.check([1.0, 0, 0, 5.0, 0, 0])  # (a2, a3, a5, a6) = 0: abnormal
    assert not r.ok and r.tip is None and r.reason.startswith("outside the chart")

    a_unstable, s_first = _unstable_point(rod)
    r = fc.check(a_unstable)
    assert not r.ok and r.tip is None
    assert r.reason.startswith(f"unstable at t = {s_first / rod.length:.4g} ")

    r = fc.check([0, 0, 0.97 * K_CLOSE, 0, 0, 0])  # the ends of the arc 0.04 r apart
    assert not r.ok and r.tip is not None
    assert r.reason.startswith("self-collision between s = 0 and s = 1")

    r = fc.check([0, 0, k_valid, 0, 0, 0])
    assert not r.ok and r.tip is not None
    assert r.reason.startswith("hits obstacle 0 (sphere) at s = ")
    assert float(r.reason.split("s = ")[1]) == pytest.approx(0.5, abs=0.05)

    r = _freeconf().check([0, 0, k_valid, 0, 0, 0])
    assert r.ok and r.reason == "valid"
    np.testing.assert_allclose(r.tip, rod.tip([0, 0, k_valid, 0, 0, 0]), atol=1e-4)


def test_obstacles_are_placed_in_the_world_by_base_pose():
    k = 0.3 * K_CLOSE
    base = np.eye(4)
    base[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # base turned by 90 deg about z
    base[:3, 3] = [0.2, -0.1, 0.3]
    in_base = _arc_point(k, 0.5)
    in_world = base[:3, :3] @ in_base + base[:3, 3]
    hit = _freeconf([{"type": "sphere", "radius": 0.05, "position": in_world.tolist()}], base)
    miss = _freeconf([{"type": "sphere", "radius": 0.05, "position": in_base.tolist()}], base)
    assert hit.check([0, 0, k, 0, 0, 0]).reason.startswith("hits obstacle 0 (sphere)")
    assert miss.check([0, 0, k, 0, 0, 0]).ok


def test_batch_single_and_is_valid_agree():
    rod = rodplan.Rod((1, 1, 1), 0.03, 1.0)
    rng = np.random.default_rng(1)
    obs = random_obstacles(rng, 10)
    fc = FreeConf(rod, RodCollision(rod.radius, rod.length, obs))
    A = np.concatenate([stable_box_samples(rod, rng, 30), box_samples(rng, 20),
                        [[0, 0, 0.99 * 2 * math.pi, 0, 0, 0], [1.0, 0, 0, 2.0, 0, 0]]])
    ok, tips = fc.check_batch(A)
    singles = [fc.check(a) for a in A]
    np.testing.assert_array_equal(ok, [r.ok for r in singles])
    np.testing.assert_array_equal(ok, [fc.is_valid(a) for a in A])
    for r, t, good in zip(singles, tips, ok, strict=True):
        if good:
            np.testing.assert_allclose(t, r.tip, atol=1e-9)
    reasons = {r.reason.split()[0] for r in singles}
    assert {"valid", "unstable", "hits", "self-collision", "outside"} <= reasons
    assert ok.sum() >= 5 and (~ok).sum() >= 20


def test_self_collision_inside_the_shapes_kernel_is_the_same_test():
    """FREECONF's batch runs the self-collision test inside the shapes kernel
    (RodCollision.self_rows): the same shapes, and the same flags as the test run on the
    centre lines afterwards and as the numpy method's own code (which is not fused)."""
    rod = rodplan.Rod((1, 1, 1), 0.05, 1.0)  # thick: many stable shapes touch themselves
    rng = np.random.default_rng(4)
    A = np.concatenate([stable_box_samples(rod, rng, 60), box_samples(rng, 60),
                        [[0, 0, k * 2 * math.pi, 0, 0, 0] for k in np.linspace(0.9, 1.0, 9)]])
    col = RodCollision(rod.radius, rod.length)
    n = 65
    s1, f1, t1, p1 = rod.shapes(A, n, screen=False)
    s2, f2, t2, p2, hit = rod.shapes(A, n, screen=False, line_test=col.self_rows(n))
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(hit[s1], col.collides_batch(p1[s1]))
    assert not hit[~s1].any()
    assert 5 <= hit.sum() <= s1.sum() - 5
    fused = FreeConf(rod, col).check_batch(A)[0]
    apart = FreeConf(rod, RodCollision(rod.radius, rod.length, self_method="numpy"))
    assert apart.collision.self_rows(n) is None
    np.testing.assert_array_equal(fused, apart.check_batch(A)[0])
    np.testing.assert_array_equal(fused, s1 & ~hit)


@pytest.mark.parametrize("c", [(1.0, 1.0, 1.0), (2.0, 1.0, 1.0)])
def test_verdict_without_screening_is_the_same(c):
    """The motion validator skips the verdict's screening pass (Rod.shapes(screen=False)):
    the full count alone must give the same verdicts, and the same shapes where stable."""
    rod = rodplan.Rod(c, 0.01, 1.0)
    rng = np.random.default_rng(3)
    A = np.concatenate([box_samples(rng, 1500), stable_box_samples(rod, rng, 40)])
    s1, f1, t1, p1 = rod.shapes(A, 9, screen=True)
    s2, f2, t2, p2 = rod.shapes(A, 9, screen=False)
    np.testing.assert_array_equal(s1, s2)
    assert s1.sum() >= 40
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(np.isinf(f1), np.isinf(f2))


def test_without_a_checker_freeconf_is_stability():
    rod = rodplan.Rod((1, 1, 1), 0.0, 1.0)
    A = box_samples(np.random.default_rng(2), 300)
    ok, _ = FreeConf(rod).check_batch(A)
    np.testing.assert_array_equal(ok, rod.is_stable(A))


def test_node_count_follows_the_curvature_bound():
    fc = _freeconf()
    low = np.array([[0, 0, 1.0, 0, 0, 0]])
    high = np.array([[6.0, 6.0, 6.0, 100.0, 100.0, 100.0]])
    n_low, n_high = fc.nodes_for(low), fc.nodes_for(high)
    assert n_low == fc.n_nodes < n_high
    kappa = float(curvature_bound(fc.rod.stiffness, high)[0])
    assert n_high == fc.collision.nodes_for(kappa)
    ds = 1.0 / (n_high - 1)
    assert kappa * ds**2 / 8 <= fc.collision.delta * (1 + 1e-12)  # the sagitta rule
    assert fc.nodes_for(np.concatenate([low, high])) == n_high  # a batch takes the largest


def test_clearance_to_obstacle_and_self():
    k = 0.8 * K_CLOSE
    gap = 0.04
    centre = _arc_point(k, 0.5) + [0, 0, 0.05 + RADIUS + gap]
    fc = _freeconf([{"type": "sphere", "radius": 0.05, "position": centre.tolist()}])
    c = fc.clearance([0, 0, k, 0, 0, 0])
    assert c.obstacle_index == 0
    # the arc passes under the sphere's centre at s = 0.5, the nearest point
    assert c.obstacle == pytest.approx(gap, abs=fc.collision.delta + 5e-5)
    ends = 2 * (C3 / k) * abs(math.sin(k / (2 * C3)))  # the ends of the arc face each other
    assert c.self_ == pytest.approx(ends - 2 * RADIUS, abs=1e-4)  # shapes: rtol 1e-4
    assert c.value == min(c.obstacle, c.self_)
    a_unstable, _ = _unstable_point(fc.rod)
    assert fc.clearance(a_unstable) is None
    assert fc.clearance([1.0, 0, 0, 5.0, 0, 0]) is None
