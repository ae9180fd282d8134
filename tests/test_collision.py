"""The rod's collision geometry: capsule sampling, self-collision, obstacles, clearance.

Fast paths (numba kernels, FCL) are held to analytic geometry and to the brute-force
reference of tests/collision_reference.py (golden-section minimisation of convex distances).
"""

from __future__ import annotations

import math

import collision_reference as ref
import numpy as np
import pytest
from collision_cases import (
    BOX_FACES,
    BOX_VERTICES,
    OCTAHEDRON_FACES,
    OCTAHEDRON_VERTICES,
    helix,
    random_obstacles,
    random_pose,
    stable_box_samples,
    straight_line,
)
from scipy.optimize import brentq

import rodplan
from rodplan import ProblemError
from rodplan.collision import (
    SELF_COLLISION_METHODS,
    Obstacle,
    RodCollision,
    curvature_bound,
    nodes_for,
    obstacles_from_spec,
    skip_gap,
)
from rodplan.collision import geometry as g
from rodplan.collision.meshes import inside_closed_mesh, is_closed
from rodplan.collision.sampling import sagitta_tolerance
from rodplan.collision.selfcollision import seg_seg_numpy

# FCL's GJK distances (libccd) for boxes, cylinders and meshes exceed the exact ones by up to
# about 1.3e-4 (measured over random chains near each primitive, capsule radii 0.001-0.05);
# spheres and capsules are in closed form. Contact decisions agree to MARGIN.
FCL_DISTANCE_TOL = 2e-4
MARGIN = 1e-5  # configurations closer than this to touching are not compared


# ---------------------------------------------------------------- segment distances
def test_segment_distance_closed_forms_match_golden_section():
    rng = np.random.default_rng(0)
    k = 400
    p0, p1, q0, q1 = (rng.normal(size=(k, 3)) for _ in range(4))
    p1[:50] = p0[:50] + 2.0 * (q1[:50] - q0[:50])  # parallel pairs
    p1[50:60] = p0[50:60]  # degenerate first segment
    q1[60:70] = q0[60:70]  # degenerate second segment
    p0[70:80] = q0[70:80] + 0.5 * (q1[70:80] - q0[70:80])  # touching
    want, _ = ref.golden_min(lambda t: ref.point_segment_distance(p0 + t[:, None] * (p1 - p0),
                                                                   q0, q1), k)
    d2_np, s_np, t_np = seg_seg_numpy(p0, p1, q0, q1)
    d_nb = np.array([math.sqrt(g.seg_seg(*x)[0]) for x in zip(p0, p1, q0, q1, strict=True)])
    np.testing.assert_allclose(np.sqrt(d2_np), want, atol=1e-9)
    np.testing.assert_allclose(d_nb, want, atol=1e-9)
    # the returned parameters give points that far apart
    w = p0 + s_np[:, None] * (p1 - p0) - q0 - t_np[:, None] * (q1 - q0)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), want, atol=1e-9)


# ---------------------------------------------------------------- sampling rules
@pytest.mark.parametrize("radius", [0.0, 0.005, 0.01, 0.05])
@pytest.mark.parametrize("kappa", [0.5, 6.0, 25.0])
def test_node_rule_bounds_sagitta_and_leaves_no_contact_unchecked(radius, kappa):
    if kappa * radius >= 0.9:
        pytest.skip("curvature beyond what the tube can bend to")
    n = nodes_for(kappa, radius, 1.0)
    ds = 1.0 / (n - 1)
    assert kappa * ds**2 / 8 <= sagitta_tolerance(radius, 1.0) * (1 + 1e-12)
    if radius > 0:
        gap = skip_gap(radius, 1.0, n)
        # tested segment pairs are pi r apart or more in s, and just that
        assert (gap - 1) * ds >= math.pi * radius - 1e-12
        assert (gap - 2) * ds < math.pi * radius
        # untested point pairs are closer than pi r + 3 ds <= pi / kappa: no contact possible
        assert math.pi * radius + 3 * ds <= math.pi / kappa + 1e-12


@pytest.mark.parametrize("radius", [0.0, 0.004, 0.02])
def test_node_counts_of_a_batch_are_the_least_that_satisfy_the_rule(radius):
    """nodes_rows (one compiled call for a batch) gives each curvature the least count of the
    rule's grid (1 + a multiple of SEGMENT_STEP, at least MIN_SEGMENTS segments) whose spacing
    meets the sagitta bound and pi r + 3 ds <= pi / kappa, found here by trying them in order,
    and the same as nodes_for one at a time; MAX_NODES past the grid."""
    from rodplan.collision.sampling import MAX_NODES, MIN_SEGMENTS, SEGMENT_STEP, nodes_rows

    rng = np.random.default_rng(3)
    kappa = np.concatenate([[0.0, 1e-9], 10.0 ** rng.uniform(-2, 3.5, 300)])
    delta = sagitta_tolerance(radius, 1.0)

    def least(k):
        for n in range(MIN_SEGMENTS + 1, MAX_NODES, SEGMENT_STEP):
            ds = 1.0 / (n - 1)
            ok = k * ds * ds / 8 <= delta
            if radius > 0 and 0 < k and k * radius < 1.0:
                ok = ok and math.pi * radius + 3 * ds <= math.pi / k
            if ok:
                return n
        return MAX_NODES

    got = nodes_rows(kappa, radius, 1.0, fewest=0)
    assert got.tolist() == [least(k) for k in kappa.tolist()]
    assert got.tolist() == [nodes_for(k, radius, 1.0) for k in kappa]
    assert len(set(got.tolist())) >= 5
    assert nodes_rows(kappa, radius, 1.0, fewest=65).min() == 65


def test_arc_deviation_from_chord_is_the_sagitta():
    """A circular arc of curvature kappa leaves its chord by (1 - cos(kappa ds / 2)) / kappa,
    which the rule's kappa ds^2 / 8 bounds."""
    kappa, r = 20.0, 0.01
    n = nodes_for(kappa, r, 1.0)
    ds = 1.0 / (n - 1)
    s = np.linspace(0, ds, 2001)
    arc = np.stack([np.sin(kappa * s), 1 - np.cos(kappa * s)], axis=1) / kappa
    chord = arc[-1] / np.linalg.norm(arc[-1])
    dev = np.abs(arc[:, 0] * chord[1] - arc[:, 1] * chord[0]).max()
    assert dev == pytest.approx((1 - math.cos(kappa * ds / 2)) / kappa, rel=1e-6)
    assert dev <= sagitta_tolerance(r, 1.0)


def test_curvature_bound_holds_along_equilibria():
    rod = rodplan.Rod((1.0, 0.7, 1.4), 0.01, 1.0)
    A = stable_box_samples(rod, np.random.default_rng(1), 12)
    bound = curvature_bound(rod.stiffness, A)
    for a, kb in zip(A, bound, strict=True):
        eq = rod.equilibrium(a, 201)
        kappa = np.linalg.norm(eq.strain[:, 1:], axis=1).max()
        assert kappa <= kb * (1 + 1e-8)
        # the conserved quantity behind it: h = 1/2 sum m^2 / c + f1 along the rod
        h = 0.5 * np.sum(eq.mu[:, :3] ** 2 / rod.stiffness, axis=1) + eq.mu[:, 3]
        np.testing.assert_allclose(h, h[0], rtol=1e-7, atol=1e-7)


def test_chosen_nodes_miss_no_collision_a_finer_sampling_finds():
    """At the rule's n (capsules r + delta) every collision of a 8x finer chain with the
    bare radius (its own sagitta as inflation) is found; a coarse-only hit is a near miss."""
    rod = rodplan.Rod((1, 1, 1), 0.02, 1.0)
    rng = np.random.default_rng(2)
    A = stable_box_samples(rod, rng, 40)
    obs = random_obstacles(rng, 8)
    kappa = float(curvature_bound(rod.stiffness, A).max())
    coarse = RodCollision(rod.radius, 1.0, obs)
    n = coarse.nodes_for(kappa)
    n_fine = 8 * (n - 1) + 1
    fine = RodCollision(rod.radius, 1.0, obs, delta=kappa * (1.0 / (n_fine - 1)) ** 2 / 8)
    _, _, _, Pc = rod.shapes(A, n)
    _, _, _, Pf = rod.shapes(A, n_fine)
    hit_c = coarse.collides_batch(Pc)
    hit_f = fine.collides_batch(Pf)
    assert np.all(hit_c[hit_f])
    assert hit_f.sum() >= 5  # the case is not empty
    for k in np.flatnonzero(hit_c & ~hit_f):  # within 2 delta of touching
        c = fine.clearance(Pf[k])
        assert c.value < 2 * coarse.delta + 1e-4


# ---------------------------------------------------------------- self-collision
C3 = 2.0


def _arc_rod(radius):
    return rodplan.Rod((1.0, 1.0, C3), radius, 1.0)


def _end_gap(k):
    """Distance between the two ends of the arc of a pure moment k (radius c3 / k)."""
    return 2 * (C3 / k) * abs(math.sin(k / (2 * C3)))


@pytest.mark.parametrize("radius", [0.01, 0.03])
def test_pure_moment_arc_closes_on_itself(radius):
    rod = _arc_rod(radius)
    col = RodCollision(radius, 1.0)
    k_close = 2 * math.pi * C3
    k_star = brentq(lambda k: _end_gap(k) - 2 * radius, 0.5 * k_close, k_close)  # ends touch
    for k, expect in [(0.3 * k_close, False), (0.9 * k_star, False),
                      (0.5 * (k_star + k_close), True), (1.05 * k_close, True),
                      (1.4 * k_close, True)]:
        eq = rod.equilibrium([0, 0, k, 0, 0, 0], col.nodes_for(k / C3))
        # the shape is the circle of radius c3 / k through the base, tangent to x
        R = C3 / k
        s = eq.s
        circle = np.stack([R * np.sin(s / R), R * (1 - np.cos(s / R)), 0 * s], axis=1)
        np.testing.assert_allclose(eq.positions, circle, atol=1e-8)
        why = col.explain(eq.positions)
        assert (why is not None) == expect, (k, why)
        ok, _, _, _ = ref.reference_verdict(col, eq.positions)
        assert ok == expect
        if expect:
            assert why.startswith("self-collision between s = ")
        if k < k_star:
            d_self, (s1, s2) = col.self_clearance(eq.positions)
            if k > 0.5 * k_close:  # the ends come back towards each other
                assert d_self == pytest.approx(_end_gap(k) - 2 * radius, abs=1e-7)
                assert (s1, s2) == (pytest.approx(0), pytest.approx(1))
            else:
                assert d_self == np.inf


def test_pure_moment_arc_past_closing_needs_a_radius():
    eq = _arc_rod(0.0).equilibrium([0, 0, 1.2 * 2 * math.pi * C3, 0, 0, 0], 257)
    assert RodCollision(0.0, 1.0).explain(eq.positions) is None  # radius 0: self-collision off
    assert RodCollision(1e-3, 1.0).explain(eq.positions) is not None


def test_helix_with_pitch_under_twice_the_radius_collides():
    pitch, rho = 0.03, 0.1
    P = helix(pitch, rho, n=257)
    d_turns, _, _ = ref.self_distance(P, skip_gap(0.02, 1.0, len(P)))
    assert d_turns == pytest.approx(pitch, rel=2e-3)  # neighbouring turns, a pitch apart
    for radius, expect in [(0.6 * pitch, True), (0.51 * pitch, True), (0.45 * pitch, False),
                           (0.2 * pitch, False)]:
        for method in SELF_COLLISION_METHODS:
            col = RodCollision(radius, 1.0, self_method=method)
            hit = col.self_collision(P)
            assert (hit is not None) == expect, (radius, method)
        d_self, _ = RodCollision(radius, 1.0).self_clearance(P)
        assert d_self == pytest.approx(d_turns - 2 * radius, abs=1e-6)


def test_bending_tighter_than_the_radius_is_self_collision():
    kappa = 40.0
    s = np.linspace(0, 0.1, 65)
    P = np.stack([np.sin(kappa * s), 1 - np.cos(kappa * s), 0 * s], axis=1) / kappa
    assert RodCollision(0.02, 0.1).self_collision(P) is None  # kappa r = 0.8
    hit = RodCollision(0.03, 0.1).self_collision(P)  # kappa r = 1.2
    assert hit is not None and hit.kind == "fold"
    assert "bent tighter" in hit.reason()


# ---------------------------------------------------------------- obstacles
def test_rod_through_a_box():
    r = 0.01
    col = RodCollision(r, 1.0, obstacles_from_spec(
        [{"type": "box", "size": [0.2, 0.2, 0.2], "position": [0.5, 0.0, 0.0]}]))
    why = col.explain(straight_line())
    assert why.startswith("hits obstacle 0 (box) at s = ")
    s = float(why.split("s = ")[1])
    assert 0.4 - r - 1 / 32 <= s <= 0.6 + r + 1 / 32
    eps = 1e-4
    assert col.explain(straight_line(offset=(0, 0, 0.1 + r - eps))) is not None
    assert col.explain(straight_line(offset=(0, 0, 0.1 + r + col.delta + eps))) is None
    assert col.explain(straight_line(offset=(0, 0.1 + r + col.delta + eps, 0))) is None
    # past the end of the rod: the rod is 1 long, the box starts at 1 + r + delta + eps
    col2 = RodCollision(r, 1.0, [Obstacle.box([0.2, 0.2, 0.2],
                                              _translation(1.1 + r + col.delta + eps, 0, 0))])
    assert col2.explain(straight_line()) is None


def _translation(x, y, z):
    T = np.eye(4)
    T[:3, 3] = x, y, z
    return T


@pytest.mark.parametrize("clearance", [-0.003, 0.0002, 0.0008, 0.05])
def test_rod_past_a_sphere_at_a_known_clearance(clearance):
    r, R = 0.01, 0.1
    z = R + r + clearance
    col = RodCollision(r, 1.0, [Obstacle.sphere(R, _translation(0.37, 0.0, z))])
    P = straight_line(n=65)
    d, k, s = col.obstacle_clearance(P)
    assert k == 0 and s == pytest.approx(0.37, abs=1 / 64)
    assert d == pytest.approx(clearance, abs=FCL_DISTANCE_TOL)
    hit = col.obstacle_collision(P)
    assert (hit is not None) == (clearance < col.delta)  # delta = 5e-4: the inflation


def test_base_pose_places_the_rod_in_the_world():
    rng = np.random.default_rng(3)
    base = random_pose(rng)
    obs_world = random_obstacles(rng, 12)
    inv = np.linalg.inv(base)
    obs_base = [Obstacle(o.kind, inv @ o.pose, o.size, o.radius, o.length, o.vertices, o.faces,
                         o.closed) for o in obs_world]
    in_world = RodCollision(0.02, 1.0, obs_world, base_pose=base)
    in_base = RodCollision(0.02, 1.0, obs_base)
    hits = 0
    for _ in range(60):
        P = np.cumsum(rng.normal(scale=0.06, size=(33, 3)), axis=0)
        P -= P[0]
        w1, w2 = in_world.obstacle_collision(P), in_base.obstacle_collision(P)
        assert w1 == w2
        assert in_world.explain(P) == in_base.explain(P)
        hits += w1 is not None
        assert in_world.obstacle_clearance(P)[0] == pytest.approx(
            in_base.obstacle_clearance(P)[0], abs=FCL_DISTANCE_TOL)
    assert 5 <= hits <= 55


def test_box_as_a_mesh_collides_exactly_where_the_box_does():
    rng = np.random.default_rng(4)
    size = np.array([0.3, 0.2, 0.4])
    T = random_pose(rng, lo=(0, 0, 0), hi=(0, 0, 0))
    r = 0.01
    box = RodCollision(r, 1.0, [Obstacle.box(size, T)])
    mesh = RodCollision(r, 1.0, [Obstacle.mesh(BOX_VERTICES * size, BOX_FACES, T)])
    assert mesh.obstacles[0].closed
    counts = {"hit": 0, "inside": 0, "free": 0}
    for trial in range(300):
        # short random chains around and inside the box
        P = rng.uniform(-0.35, 0.35, 3) + np.cumsum(rng.normal(scale=0.03, size=(9, 3)), axis=0)
        if trial % 10 == 0:
            P = 0.05 * (P - P.mean(axis=0)) / np.abs(P - P.mean(axis=0)).max()  # wholly inside
        d = ref.obstacle_segment_distances(P, box.obstacles[0]).min()
        if abs(d - box.r_eff) < MARGIN:
            continue
        hb = box.obstacle_collision(P)
        hm = mesh.obstacle_collision(P)
        assert (hb is not None) == (hm is not None) == (d < box.r_eff)
        if hm is not None:
            counts["inside" if hm.inside else "hit"] += 1
            assert hm.index == 0 and hm.kind == "mesh"
        else:
            counts["free"] += 1
            assert mesh.obstacle_clearance(P)[0] == pytest.approx(
                box.obstacle_clearance(P)[0], abs=FCL_DISTANCE_TOL)
    assert min(counts.values()) >= 10, counts


def test_mesh_orientation_and_inside():
    for V, F in [(BOX_VERTICES, BOX_FACES), (OCTAHEDRON_VERTICES, OCTAHEDRON_FACES)]:
        assert is_closed(F)
        vol = np.einsum("fi,fi->f", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6
        assert vol > 0  # outward normals
        assert inside_closed_mesh(V, F, [[0.01, 0.02, -0.03]])[0]
        assert not inside_closed_mesh(V, F, [[0.9, 0.9, 0.9]])[0]
    assert not is_closed(BOX_FACES[:-1])  # a box with a missing triangle is a surface


def test_open_mesh_is_a_surface_only():
    r = 0.01
    open_box = RodCollision(r, 1.0, [Obstacle.mesh(BOX_VERTICES, BOX_FACES[2:])])
    assert not open_box.obstacles[0].closed
    inside = straight_line(n=5, length=0.2, offset=(-0.1, 0, 0))
    assert open_box.explain(inside) is None
    crossing = straight_line(n=5, length=1.0, offset=(-0.2, 0.1, 0.1))
    assert open_box.explain(crossing) == "hits obstacle 0 (mesh) at s = 0.625"


@pytest.mark.parametrize("suffix", [".stl", ".obj"])
def test_mesh_files_read_like_inline_meshes(tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    V = BOX_VERTICES * [0.3, 0.2, 0.4]
    trimesh.Trimesh(V, BOX_FACES, process=False).export(tmp_path / f"part{suffix}")
    spec_file = [{"type": "mesh", "file": f"part{suffix}", "position": [0.5, 0.0, 0.0],
                  "quaternion": [0.0, 0.0, math.sin(0.3), math.cos(0.3)]}]
    spec_inline = [{"type": "mesh", "vertices": V.tolist(), "faces": BOX_FACES.tolist(),
                    "position": [0.5, 0.0, 0.0],
                    "quaternion": [0.0, 0.0, math.sin(0.3), math.cos(0.3)]}]
    (ob_f,) = obstacles_from_spec(spec_file, str(tmp_path))
    (ob_i,) = obstacles_from_spec(spec_inline, str(tmp_path))
    assert ob_f.closed and len(ob_f.faces) == 12
    np.testing.assert_allclose(np.sort(ob_f.vertices, axis=0), np.sort(V, axis=0), atol=1e-6)
    cf, ci = RodCollision(0.01, 1.0, [ob_f]), RodCollision(0.01, 1.0, [ob_i])
    rng = np.random.default_rng(5)
    for _ in range(40):
        P = straight_line(n=9, length=0.4) + rng.uniform([-0.5, -0.3, -0.3], [1, 0.3, 0.3])
        assert (cf.explain(P) is None) == (ci.explain(P) is None)


# ---------------------------------------------------------------- agreement with the reference
def _agreement(count, radius, n_obstacles, seed, fcl_every=10):
    rod = rodplan.Rod((1, 1, 1), radius, 1.0)
    rng = np.random.default_rng(seed)
    A = stable_box_samples(rod, rng, count)
    obs = random_obstacles(rng, n_obstacles)
    col = RodCollision(radius, 1.0, obs)
    others = {m: RodCollision(radius, 1.0, obs, self_method=m) for m in ("numpy", "fcl")}
    n = col.nodes_for(float(curvature_bound(rod.stiffness, A).max()))
    _, _, _, P = rod.shapes(A, n)
    batch = col.collides_batch(P)
    np.testing.assert_array_equal(others["numpy"].collides_batch(P), batch)
    counts = {"self": 0, "obstacle": 0, "free": 0, "skipped": 0}
    for k in range(len(P)):
        self_hit, first, d_self, d_obs = ref.reference_verdict(col, P[k])
        margins = [abs(d_self - 2 * col.r_eff), abs(d_obs - col.r_eff)]
        if min(margins) < MARGIN:
            counts["skipped"] += 1
            continue
        why = col.explain(P[k])
        assert batch[k] == (why is not None) == (self_hit or first >= 0), k
        if self_hit:
            counts["self"] += 1
            assert why.startswith("self-collision")
        elif first >= 0:
            counts["obstacle"] += 1
            assert why.startswith(f"hits obstacle {first} ({obs[first].kind})")
        else:
            counts["free"] += 1
            c = col.clearance(P[k])
            if obs:
                assert c.obstacle == pytest.approx(d_obs - radius, abs=FCL_DISTANCE_TOL)
            assert c.self_ >= d_self - 2 * radius - 1e-9  # an approach, never below the min
        if k % fcl_every == 0:  # FCL may find another colliding pair first
            other = others["fcl"].explain(P[k])
            assert (other is None) == (why is None)
            assert other is None or other.split(" s = ")[0] == why.split(" s = ")[0]
    return counts


@pytest.mark.parametrize("radius,n_obstacles", [(0.01, 0), (0.05, 0), (0.02, 12)])
def test_fast_paths_agree_with_reference_on_stable_box_samples(radius, n_obstacles):
    counts = _agreement(24, radius, n_obstacles, seed=10)
    assert counts["free"] >= 5
    if n_obstacles:
        assert counts["obstacle"] >= 3


@pytest.mark.slow
@pytest.mark.parametrize("radius,n_obstacles", [(0.01, 0), (0.05, 0), (0.01, 12), (0.05, 6)])
def test_fast_paths_agree_with_reference_on_500_stable_box_samples(radius, n_obstacles):
    counts = _agreement(520, radius, n_obstacles, seed=11)
    assert counts["skipped"] <= 5
    if radius >= 0.05:
        assert counts["self"] >= 5
    if n_obstacles:
        assert counts["obstacle"] >= 25


# ---------------------------------------------------------------- bad input
GOOD_MESH = {"vertices": BOX_VERTICES.tolist(), "faces": BOX_FACES.tolist()}


@pytest.mark.parametrize("spec,where", [
    ({"type": "cone", "radius": 1, "position": [0, 0, 0]}, "obstacles[1].type"),
    ({"type": "box", "position": [0, 0, 0]}, "obstacles[1].size"),
    ({"type": "box", "size": [0.1, -0.2, 0.1], "position": [0, 0, 0]}, "obstacles[1].size"),
    ({"type": "box", "size": [0.1, 0.2], "position": [0, 0, 0]}, "obstacles[1].size"),
    ({"type": "sphere", "radius": -1, "position": [0, 0, 0]}, "obstacles[1].radius"),
    ({"type": "sphere", "radius": "big", "position": [0, 0, 0]}, "obstacles[1].radius"),
    ({"type": "cylinder", "radius": 0.1, "position": [0, 0, 0]}, "obstacles[1].length"),
    ({"type": "capsule", "radius": 0.1, "length": 0, "position": [0, 0, 0]},
     "obstacles[1].length"),
    ({"type": "sphere", "radius": 1}, "obstacles[1].position"),
    ({"type": "sphere", "radius": 1, "position": [0, 0, 0], "quaternion": [0, 0, 0, 2]},
     "obstacles[1].quaternion"),
    ({"type": "sphere", "radius": 1, "position": [0, 0, 0], "quaternion": [0, 0, 1]},
     "obstacles[1].quaternion"),
    ({"type": "sphere", "radius": 1, "position": [0, 0, 0], "colour": "red"},
     "obstacles[1].colour"),
    ({"type": "mesh", "file": "missing.stl", "position": [0, 0, 0]}, "obstacles[1].file"),
    ({"type": "mesh", "file": "garbage.stl", "position": [0, 0, 0]}, "obstacles[1].file"),
    ({"type": "mesh", "file": "part.step", "position": [0, 0, 0]}, "obstacles[1].file"),
    ({"type": "mesh", "position": [0, 0, 0]}, "obstacles[1].file"),
    ({"type": "mesh", "vertices": GOOD_MESH["vertices"], "position": [0, 0, 0]},
     "obstacles[1].faces"),
    ({"type": "mesh", "vertices": [[0, 0, 0], [1, 0, 0]], "faces": [[0, 1, 2]],
      "position": [0, 0, 0]}, "obstacles[1].vertices"),
    ({"type": "mesh", "vertices": GOOD_MESH["vertices"], "faces": [[0, 1, 8]],
      "position": [0, 0, 0]}, "obstacles[1].faces"),
    ("sphere", "obstacles[1]"),
])
def test_bad_obstacles_give_one_line_errors_naming_index_and_field(tmp_path, spec, where):
    (tmp_path / "garbage.stl").write_bytes(b"solid x\nthis is not an stl file\n" * 3)
    good = {"type": "sphere", "radius": 0.1, "position": [0, 0, 0]}
    with pytest.raises(ProblemError) as exc:
        obstacles_from_spec([good, spec], str(tmp_path))
    msg = str(exc.value)
    assert msg.startswith(where + ":") or msg.startswith(where + " "), msg
    assert "\n" not in msg


def test_quaternions_are_normalised_and_scalar_last():
    (ob,) = obstacles_from_spec([{"type": "box", "size": [1, 1, 1], "position": [1, 2, 3],
                                  "quaternion": [0, 0, 0.7071, 0.7071]}])
    np.testing.assert_allclose(ob.pose[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-9)
    np.testing.assert_allclose(ob.pose[:3, 3], [1, 2, 3])
