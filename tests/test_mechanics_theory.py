"""rodplan's mechanics against identities of the paper (sections 3.4, 5.1-5.4) and closed forms,
with tests/reference.py where an independent computation is needed."""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref

import rodplan
from rodplan.tolerances import paper_box

STIFFNESSES = [(1.0, 1.0, 1.0), (1.0, 2.0, 0.5), (0.7, 1.0, 1.5), (2.0, 1.0, 1.0)]
BOX = paper_box()


def samples(seed: int, k: int, force_scale: float = 1.0) -> np.ndarray:
    A = np.random.default_rng(seed).uniform(-1.0, 1.0, (k, 6)) * BOX
    A[:, 3:] *= force_scale
    return A


# ---- first integrals of eq. (24) ------------------------------------------------------------
@pytest.mark.parametrize("c", STIFFNESSES)
def test_conserved_quantities(c):
    """|f|, m.f and h = 1/2 sum m_i^2 / c_i + f1 (the Hamiltonian h(mu) of Theorem 7) are
    constant along the rod."""
    c_arr = np.array(c)
    rod = rodplan.Rod(c)
    for a in samples(1, 4):
        mu = rod.equilibrium(a, n=201).mu
        m, f = mu[:, :3], mu[:, 3:]
        nf = np.linalg.norm(f, axis=1)
        mf = np.sum(m * f, axis=1)
        h = 0.5 * np.sum(m**2 / c_arr, axis=1) + f[:, 0]
        assert np.ptp(nf) <= 1e-8 * nf[0]
        assert np.ptp(mf) <= 1e-8 * np.max(np.linalg.norm(m, axis=1)) * nf[0]
        assert np.ptp(h) <= 1e-8 * (np.max(0.5 * np.sum(m**2 / c_arr, axis=1)) + nf[0])


# ---- closed forms -----------------------------------------------------------------------------
@pytest.mark.parametrize("c", STIFFNESSES)
@pytest.mark.parametrize("k", [0.5, 2.0, 4.0])
def test_pure_bending_moment_gives_circular_arc(c, k):
    """a = (0, 0, k, 0, 0, 0): a planar circular arc of curvature kappa = k / c3."""
    rod = rodplan.Rod(c)
    eq = rod.equilibrium((0, 0, k, 0, 0, 0), n=101)
    kap = k / c[2]
    s = eq.s
    expected = np.stack([np.sin(kap * s) / kap, (1 - np.cos(kap * s)) / kap, 0 * s], axis=1)
    assert np.abs(eq.positions - expected).max() <= 1e-8
    th = kap * s
    Rz = np.zeros((len(s), 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1] = np.cos(th), -np.sin(th), np.sin(th), \
        np.cos(th)
    Rz[:, 2, 2] = 1.0
    assert np.abs(eq.frames[:, :3, :3] - Rz).max() <= 1e-8
    assert np.abs(eq.strain - [0.0, 0.0, kap]).max() <= 1e-8
    assert np.allclose(eq.tip, eq.frames[-1], atol=1e-9)
    assert eq.energy == pytest.approx(0.5 * c[2] * kap**2, rel=1e-9)


@pytest.mark.parametrize("c", STIFFNESSES)
def test_small_circular_arcs_are_stable(c):
    rod = rodplan.Rod(c)
    A = np.array([(0, 0, k, 0, 0, 0) for k in (0.5, 1.0, 2.0)], float)
    assert np.all(rod.is_stable(A))
    assert all(v.stable for v in ref.stability(A, c))


#: second derivative, 6th-order central differences
_D2 = np.array([1 / 90, -3 / 20, 3 / 2, -49 / 18, 3 / 2, -3 / 20, 1 / 90])


@pytest.mark.parametrize("c", STIFFNESSES)
def test_planar_shapes_satisfy_elastica_equation_9(c):
    """a = (0, 0, a3, a4, a5, 0) stays in the plane z = 0 and its curvature kappa = u3 satisfies
    eq. (9), 2 kappa'' + kappa^3 = lambda kappa, with lambda = mu3(0)^2 + 2 mu1(0) in the
    paper's planar notation (moment a3, tangential force a4) for c3 = 1; for general c3 the
    same derivation (kappa'' = f1 kappa / c3 and h = c3 kappa^2 / 2 + f1 constant) gives
    lambda = (a3 / c3)^2 + 2 a4 / c3."""
    rod = rodplan.Rod(c)
    rng = np.random.default_rng(2)
    for _ in range(4):
        a3, a4, a5 = rng.uniform(-1, 1, 3) * BOX[2:5]
        a = (0.0, 0.0, a3, a4, a5, 0.0)
        eq = rod.equilibrium(a, n=401)
        assert np.abs(eq.positions[:, 2]).max() <= 1e-10
        assert np.abs(eq.frames[:, :3, 2] - [0, 0, 1]).max() <= 1e-10
        assert np.abs(eq.strain[:, :2]).max() <= 1e-10
        kap = eq.strain[:, 2]
        hs = eq.s[1] - eq.s[0]
        d2 = np.convolve(kap, _D2[::-1], mode="valid") / hs**2
        k = kap[3:-3]
        lam = (a3 / c[2]) ** 2 + 2 * a4 / c[2]
        resid = 2 * d2 + k**3 - lam * k
        scale = np.abs(2 * d2).max() + np.abs(k**3).max() + np.abs(lam * k).max()
        assert np.abs(resid).max() <= 1e-6 * scale


# ---- Lemma 3: a from u(0), u'(0), u''(0) ------------------------------------------------------
def recover_a(c, u0, u1, u2) -> np.ndarray:
    """Eqs. (29)-(32): a from the strain and its first two derivatives at the base.

    (29) a_i = c_i u_i(0); (30) a5, a6 from mu2', mu3' of eq. (24); a4 from mu2'' or mu3''
    (differentiating eq. (24) once more, the form of eq. (32) with a2 or a3 != 0):
        u2 a4 = mu2'' + u1 a5 - (1/c1 - 1/c3) (mu1 mu3)',
        u3 a4 = mu3'' + u1 a6 - (1/c2 - 1/c1) (mu1 mu2)'.
    """
    c1, c2, c3 = c
    a1, a2, a3 = c1 * u0[0], c2 * u0[1], c3 * u0[2]
    a5 = -c3 * u1[2] + a1 * a2 * (1 / c2 - 1 / c1)
    a6 = c2 * u1[1] - a1 * a3 * (1 / c1 - 1 / c3)
    d1, d2, d3 = c1 * u1[0], c2 * u1[1], c3 * u1[2]  # mu1'(0), mu2'(0), mu3'(0)
    if abs(a2 / c2) >= abs(a3 / c3):
        a4 = (c2 * u2[1] + a1 / c1 * a5 - (1 / c1 - 1 / c3) * (d1 * a3 + a1 * d3)) / (a2 / c2)
    else:
        a4 = (c3 * u2[2] + a1 / c1 * a6 - (1 / c2 - 1 / c1) * (d1 * a2 + a1 * d2)) / (a3 / c3)
    return np.array([a1, a2, a3, a4, a5, a6])


@pytest.mark.parametrize("c", STIFFNESSES)
def test_lemma3_recovers_a_from_strain_at_base(c):
    """Derivatives at s = 0 from a degree-10 least-squares polynomial through the strain at the
    nodes on [0, 0.05] (51 nodes; the Taylor remainder there is ~1e-8 for |a| in the box)."""
    rod = rodplan.Rod(c)
    for a in samples(3, 4):
        eq = rod.equilibrium(a, n=1001)
        w = 0.05
        nw = 51
        coef = np.polynomial.polynomial.polyfit(eq.s[:nw] / w, eq.strain[:nw], 10)
        u0, u1, u2 = coef[0], coef[1] / w, 2 * coef[2] / w**2
        rec = recover_a(c, u0, u1, u2)
        assert np.abs(rec - a).max() <= 1e-5 * np.abs(a).max()


# ---- energy -----------------------------------------------------------------------------------
@pytest.mark.parametrize("c", STIFFNESSES)
def test_energy_is_quadrature_of_strain(c):
    rod = rodplan.Rod(c)
    for a in samples(4, 3):
        eq = rod.equilibrium(a, n=2001)
        E = ref.energy_from_strain(eq.s, eq.strain, c)
        assert eq.energy == pytest.approx(E, rel=1e-8)


# ---- the rod's length: the unit rod scaled exactly -------------------------------------------
def physical_cases(c, L: float) -> np.ndarray:
    """Chart points of the physical rod of length L: compression at 0.8 and 1.3 times Euler's
    clamped-clamped load 4 pi^2 c3 / L^2 of the weak plane (c3 < c2), and random ones with
    moments ~ 2 pi / L and forces ~ 30 / L^2.

    The compressed rods are bent slightly in the stiff plane (a2, a6). A nearly straight rod is
    close to the abnormal set, where fixing the tip adds the first-order constraint that a
    variation not change the end-to-end distance, which can remove one negative direction of
    the second variation; a bend in the other plane than the buckling mode keeps that mode
    admissible, so Euler's load decides (and both rodplan and the reference agree with it).
    """
    euler = 4 * np.pi**2 * c[2] / L**2
    rng = np.random.default_rng(5)
    R = rng.uniform(-1, 1, (4, 6)) * np.array([2 * np.pi / L] * 3 + [30 / L**2] * 3)
    fixed = np.array([[0.05 / L, 0.1 / L, 0.0, -0.8 * euler, 0.0, 0.05 / L**2],
                      [0.05 / L, 0.1 / L, 0.0, -1.3 * euler, 0.0, 0.05 / L**2]])
    return np.concatenate([fixed, R])


@pytest.mark.parametrize("L", [0.5, 2.3])
def test_length_scaling_matches_physical_rod(L):
    """Rod(c, length=L) against the physical equations integrated in s on [0, L] (the paper's
    eqs. (24)-(26), (25), (33) with s for t; tests/reference.py), which never use the
    scaling of rod.py: positions, tip, Jacobian, energy, verdict, conjugate points."""
    c = (1.0, 2.0, 0.5)  # c3 < c2: physical_cases needs it
    c_arr = np.array(c)
    rod = rodplan.Rod(c, length=L)
    A = physical_cases(c, L)
    sol = ref.solve(A, c, length=L)
    verdicts = ref.stability(A, c, length=L)
    s_fine = np.linspace(0.0, L, 2001)
    mu_fine = sol.mu(s_fine)  # (2001, k, 6)
    stable = rod.is_stable(A)
    # Euler's load scales as 1 / L^2, the buckling length as L
    assert verdicts[0].stable and verdicts[1].count == 1
    assert 0.8 * L < verdicts[1].points[0] < 0.95 * L
    for j, a in enumerate(A):
        eq = rod.equilibrium(a, n=51)
        assert np.allclose(eq.s, np.linspace(0, L, 51))
        frames_ref = sol.frames(eq.s)[:, j]
        assert np.abs(eq.positions - frames_ref[:, :3, 3]).max() <= 1e-6 * L
        assert np.abs(eq.frames[:, :3, :3] - frames_ref[:, :3, :3]).max() <= 1e-6
        assert np.abs(eq.tip - sol.tip()[j]).max() <= 1e-6 * max(1.0, L)
        assert np.linalg.norm(eq.jacobian - sol.jacobian()[j]) <= 1e-6 * np.linalg.norm(
            eq.jacobian)
        assert np.abs(eq.mu - sol.mu(eq.s)[:, j]).max() <= 1e-7 * np.abs(a).max()
        E_ref = ref.energy_from_strain(s_fine, mu_fine[:, j, :3] / c_arr, c)
        assert eq.energy == pytest.approx(E_ref, rel=1e-8)
        assert eq.stable == verdicts[j].stable == bool(stable[j])
        assert len(eq.conjugate_points) == verdicts[j].count
        if verdicts[j].points:
            assert abs(eq.conjugate_points[0] - verdicts[j].points[0]) <= 1e-4 * L


# ---- the paper's traps --------------------------------------------------------------------------
def test_morse_index_two_without_sign_change_of_det_j():
    """c = (1, 1, 1), a = (0, 0, 0, -60, 1, 0): past Euler's clamped-clamped load in both
    bending planes, so two conjugate points near s = 2 pi / sqrt(60) = 0.8112, and sampled
    det J(t) shows no sign change on (0, 1]. (The reference puts them 2.8e-5 apart, at 0.81109
    and 0.81111, with det J < 0 between: a sign test would need that resolution.)"""
    c = (1.0, 1.0, 1.0)
    a = (0.0, 0.0, 0.0, -60.0, 1.0, 0.0)
    rod = rodplan.Rod(c)
    v = ref.stability(a, c)[0]
    assert v.count == 2 and not v.stable
    assert np.allclose(v.points, 2 * np.pi / np.sqrt(60), atol=1e-3)
    # det J(t) > 0 sampled on [t0, 1] (before t0 the reference's bound rules conjugate points
    # out, and det J ~ t^k is below the round-off of its entries for small t)
    assert v.detJ_sign_changes == 0
    t = np.linspace(v.t0, 1.0, 1000)
    det = ref.det_j_on_grid(a, c, t)[:, 0]
    assert np.all(det > 0)
    assert ref.det_j_on_grid(a, c, [np.mean(v.points)])[0, 0] < 0
    assert rod.is_stable(a) is False
    eq = rod.equilibrium(a)
    assert eq.stable is False
    assert len(eq.conjugate_points) == 2
    assert np.allclose(eq.conjugate_points, v.points, atol=1e-4)
    stable, s_first = rod.stability(a)
    assert not stable[0] and v.points[0] - 1e-6 <= s_first[0] <= 0.9


def test_compression_below_euler_load_is_stable():
    c = (1.0, 1.0, 1.0)
    a = (0.0, 0.0, 0.0, -30.0, 1.0, 0.0)
    rod = rodplan.Rod(c)
    assert ref.stability(a, c)[0].stable
    assert rod.is_stable(a) is True
    assert rod.equilibrium(a).stable is True


def planar_isotropic_sweep(seed: int, k: int) -> np.ndarray:
    """a = (0, 0, a3, a4, a5, 0): half nearly straight under compression (in-plane and
    out-of-plane conjugate points nearly coincide), half general planar shapes."""
    rng = np.random.default_rng(seed)
    A = np.zeros((k, 6))
    h = k // 2
    A[:h, 2] = rng.uniform(-1, 1, h)
    A[:h, 3] = rng.uniform(-100, -10, h)
    A[:h, 4] = rng.uniform(-2, 2, h)
    A[h:, 2] = rng.uniform(-2 * np.pi, 2 * np.pi, k - h)
    A[h:, 3:5] = rng.uniform(-100, 100, (k - h, 2))
    return A


def _planar_compare(c, A):
    """Rod.is_stable, Equilibrium.stable and the Morse index against the reference."""
    rod = rodplan.Rod(c)
    verdicts = ref.stability(A, c)
    stable = rod.is_stable(A)
    bad = []
    for a, v, s in zip(A, verdicts, stable, strict=True):
        eq = rod.equilibrium(a)
        got = (bool(s), eq.stable, len(eq.conjugate_points))
        if got != (v.stable, v.stable, v.count):
            bad.append(f"a = {a.tolist()}: (is_stable, eq.stable, Morse index) = {got}, "
                       f"reference ({v.stable}, {v.stable}, {v.count})")
    assert not bad, f"c = {c}: " + "; ".join(bad)


@pytest.mark.parametrize("c", [(1.0, 1.0, 1.0), (2.0, 1.0, 1.0), (0.5, 1.3, 1.3)])
def test_planar_shapes_with_equal_bending_stiffness(c):
    _planar_compare(c, planar_isotropic_sweep(6, 10))


@pytest.mark.slow
@pytest.mark.parametrize("c", [(1.0, 1.0, 1.0), (2.0, 1.0, 1.0), (0.5, 1.3, 1.3)])
def test_planar_shapes_with_equal_bending_stiffness_sweep(c):
    _planar_compare(c, planar_isotropic_sweep(7, 80))


EARLY = [((1.0, 1.0, 1.0), (0.3, 0.5, -0.4, -2000.0, 5.0, 3.0)),
         ((0.7, 1.0, 1.5), (0.0, 1.0, 0.0, 0.0, 2000.0, 0.0)),
         ((0.7, 1.0, 1.5), (0.5, -1.0, 1.0, 800.0, -1200.0, 900.0))]


@pytest.mark.parametrize(("c", "a"), EARLY[:2])
def test_early_conjugate_point_under_large_force(c, a):
    _check_early(c, a)


@pytest.mark.slow
@pytest.mark.parametrize(("c", "a"), EARLY[2:])
def test_early_conjugate_point_under_large_force_more(c, a):
    _check_early(c, a)


def _check_early(c, a):
    """Large forces (outside the sampling box): the first conjugate point comes before
    t = 0.15; rodplan finds it (Equilibrium.conjugate_points to 1e-5, and all the others),
    and Rod.stability's s_first (the end of the integration step in which it was detected)
    lies just after it."""
    v = ref.stability(a, c)[0]
    assert v.points[0] < 0.15
    rod = rodplan.Rod(c)
    eq = rod.equilibrium(a)
    assert len(eq.conjugate_points) == v.count
    assert abs(eq.conjugate_points[0] - v.points[0]) <= 1e-5
    stable, s_first = rod.stability(a)
    assert not stable[0]
    assert v.points[0] - 1e-6 <= s_first[0] <= v.points[0] + 0.02


# A conjugate point at t = 0.9958 (c = (2, 1, 1), from the paper's box) that the full count
# at rtol 1e-4 once passed over: the last step's end-point turn bound called it far from the
# vertical though det J had changed sign in it (kernel docstring, _plane_turn).
LATE = ((2.0, 1.0, 1.0), (5.342756555821545, -3.19253546328471, 1.585995202133442,
                          -3.5009025282458026, -13.577431652297918, 57.659599268051835))


def test_late_conjugate_point_found_by_the_count_alone():
    c, a = LATE
    v = ref.stability(a, c)[0]
    assert not v.stable and v.count == 1 and 0.99 < v.points[0] < 1.0
    rod = rodplan.Rod(c)
    for screen in (True, False):  # with and without the screening pass
        stable, s_first, _, _ = rod.shapes(np.array([a]), 2, screen=screen)
        assert not stable[0]
        assert v.points[0] - 1e-6 <= s_first[0] <= 1.0
    eq = rod.equilibrium(a)
    assert len(eq.conjugate_points) == 1
    assert abs(eq.conjugate_points[0] - v.points[0]) <= 1e-5


# ---- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("kwargs", "name"), [
    ({"stiffness": (0.0, 1.0, 1.0)}, "stiffness"),
    ({"stiffness": (1.0, -2.0, 1.0)}, "stiffness"),
    ({"stiffness": (1.0, np.inf, 1.0)}, "stiffness"),
    ({"stiffness": (1.0, np.nan, 1.0)}, "stiffness"),
    ({"stiffness": (1.0, 1.0)}, "stiffness"),
    ({"stiffness": "stiff"}, "stiffness"),
    ({"radius": -0.01}, "radius"),
    ({"radius": np.nan}, "radius"),
    ({"length": 0.0}, "length"),
    ({"length": -1.0}, "length"),
    ({"length": np.inf}, "length"),
])
def test_bad_rod_arguments(kwargs, name):
    with pytest.raises(rodplan.InvalidInputError, match=f"`{name}`") as info:
        rodplan.Rod(**kwargs)
    assert isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("a", [
    [1.0, 2.0, 3.0, 4.0, 5.0],
    [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
    np.zeros((2, 3, 6)),
    [0.0, 1.0, np.nan, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, np.inf, 0.0, 0.0],
    ["x", 1, 2, 3, 4, 5],
])
@pytest.mark.parametrize("method", ["equilibrium", "is_stable", "tip", "stability", "in_chart",
                                    "abnormal_distance"])
def test_bad_chart_points(a, method):
    rod = rodplan.Rod()
    with pytest.raises(rodplan.InvalidInputError, match="`a`") as info:
        getattr(rod, method)(a)
    assert isinstance(info.value, ValueError)


def test_equilibrium_takes_one_point():
    rod = rodplan.Rod()
    with pytest.raises(rodplan.InvalidInputError, match="`a`"):
        rod.equilibrium(np.ones((2, 6)))
    with pytest.raises(rodplan.InvalidInputError, match="`n`"):
        rod.equilibrium(np.ones(6), n=1)
