"""rodplan's mechanics against the independent reference of tests/reference.py (paper 5.1-5.4).

Samples come from the paper's sampling box |a1..a3| <= 2 pi, |a4..a6| <= 100: half uniform in
it (where about 1 rod in 40 is stable) and half with |a4..a6| <= 30 (still in the box, where
about half are stable), so that both verdicts are well represented.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref

import rodplan
from rodplan.tolerances import paper_box

STIFFNESSES = [(1.0, 1.0, 1.0), (1.0, 2.0, 0.5), (0.7, 1.0, 1.5), (2.0, 1.0, 1.0)]
BOX = paper_box()
AGREEMENT = 0.995
TIP_TOL = 1e-6
JAC_TOL = 1e-5


def box_samples(rng: np.random.Generator, k: int) -> np.ndarray:
    A = rng.uniform(-1.0, 1.0, (k, 6)) * BOX
    A[k // 2:, 3:] *= 0.3
    return A


def tip_errors(T: np.ndarray, T_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rotation error, position error) per sample: max |R - R_ref| entry, |p - p_ref|."""
    rot = np.abs(T[:, :3, :3] - T_ref[:, :3, :3]).max(axis=(1, 2))
    pos = np.linalg.norm(T[:, :3, 3] - T_ref[:, :3, 3], axis=1)
    return rot, pos


def compare(c, A):
    """rodplan and the reference on the chart points A: a dict of per-sample arrays."""
    A = np.asarray(A, float)
    rod = rodplan.Rod(c)
    verdicts = ref.stability(A, c)
    T_ref = ref.tips(A, c)
    rot, pos = tip_errors(rod.tip(A), T_ref)
    eqs = [rod.equilibrium(a) for a in A]
    return {
        "a": A,
        "c": np.tile(c, (len(A), 1)),
        "ref_stable": np.array([v.stable for v in verdicts]),
        "ref_count": np.array([v.count for v in verdicts]),
        "ref_first": np.array([v.points[0] if v.points else np.inf for v in verdicts]),
        "backward": np.array([v.backward for v in verdicts]),
        "stable": rod.is_stable(A),
        "eq_stable": np.array([e.stable for e in eqs]),
        "eq_count": np.array([len(e.conjugate_points) for e in eqs]),
        "eq_first": np.array([e.conjugate_points[0] if e.conjugate_points else np.inf
                              for e in eqs]),
        "rot_err": rot,
        "pos_err": pos,
    }


def merged(results):
    return {key: np.concatenate([r[key] for r in results]) for key in results[0]}


@pytest.fixture(scope="module")
def default_comparison():
    """38 samples for each of the 4 stiffness triples (152 in all)."""
    rng = np.random.default_rng(20140101)
    return merged([compare(c, box_samples(rng, 38)) for c in STIFFNESSES])


def _disagreements(res, key):
    bad = np.nonzero(res[key] != res["ref_stable"])[0]
    return "; ".join(f"c = {tuple(res['c'][i])}, a = {res['a'][i].tolist()}: got {res[key][i]}, "
                     f"reference {res['ref_stable'][i]}" for i in bad[:10])


def _check_agreement(res):
    n = len(res["stable"])
    assert np.all(res["backward"] == 0)  # the reference's own sanity (module doc there)
    agree = np.mean(res["stable"] == res["ref_stable"])
    assert agree >= AGREEMENT, (
        f"Rod.is_stable agrees with the reference on {agree:.4f} of {n} samples: "
        + _disagreements(res, "stable"))
    agree_eq = np.mean(res["eq_stable"] == res["ref_stable"])
    assert agree_eq >= AGREEMENT, (
        f"Equilibrium.stable agrees with the reference on {agree_eq:.4f} of {n} samples: "
        + _disagreements(res, "eq_stable"))
    # both verdicts must be represented, or the agreement says little
    assert 0.1 < np.mean(res["ref_stable"]) < 0.9


def test_verdict_matches_reference(default_comparison):
    _check_agreement(default_comparison)


def test_conjugate_points_match_reference(default_comparison):
    """Equilibrium.conjugate_points: the Morse index (count with multiplicity) and the first
    conjugate point's location (to 1e-4) agree with the reference."""
    res = default_comparison
    same_count = res["eq_count"] == res["ref_count"]
    assert np.mean(same_count) >= AGREEMENT, (
        f"Morse index differs on {np.sum(~same_count)} of {len(same_count)} samples")
    both = np.isfinite(res["eq_first"]) & np.isfinite(res["ref_first"])
    err = np.abs(res["eq_first"][both] - res["ref_first"][both])
    assert np.mean(err <= 1e-4) >= AGREEMENT, f"first conjugate point off by up to {err.max()}"


def test_tip_matches_reference(default_comparison):
    res = default_comparison
    assert res["rot_err"].max() <= TIP_TOL
    assert res["pos_err"].max() <= TIP_TOL


@pytest.mark.slow
def test_verdict_and_tips_match_reference_1000_samples():
    rng = np.random.default_rng(7)
    res = merged([compare(c, box_samples(rng, 250)) for c in STIFFNESSES])
    _check_agreement(res)
    assert np.mean(res["eq_count"] == res["ref_count"]) >= AGREEMENT
    assert res["rot_err"].max() <= TIP_TOL
    assert res["pos_err"].max() <= TIP_TOL


# ---- the Jacobian J(1) ----------------------------------------------------------------------
#: Central-difference steps (with one Richardson extrapolation): moments, forces.
FD_STEPS = np.array([3e-3] * 3 + [3e-2] * 3)


def _jacobian_errors(c, A):
    rod = rodplan.Rod(c)
    out = []
    for a in A:
        J = rod.equilibrium(a).jacobian
        J_fd = ref.body_fd_jacobian(rod.tip, a, FD_STEPS)
        scale = np.maximum(np.linalg.norm(J, axis=0), 1e-3 * np.linalg.norm(J))
        out.append(np.max(np.linalg.norm(J - J_fd, axis=0) / scale))
    return np.array(out)


@pytest.mark.parametrize("c", STIFFNESSES)
def test_jacobian_is_finite_difference_of_tip(c):
    rng = np.random.default_rng(11)
    err = _jacobian_errors(c, box_samples(rng, 6))
    assert err.max() <= JAC_TOL


@pytest.mark.slow
def test_jacobian_is_finite_difference_of_tip_many():
    rng = np.random.default_rng(12)
    err = np.concatenate([_jacobian_errors(c, box_samples(rng, 50)) for c in STIFFNESSES])
    assert err.max() <= JAC_TOL


def test_jacobian_matches_reference():
    rng = np.random.default_rng(13)
    for c in STIFFNESSES:
        A = box_samples(rng, 4)
        J_ref = ref.solve(A, c).jacobian()
        rod = rodplan.Rod(c)
        for a, Jr in zip(A, J_ref, strict=True):
            J = rod.equilibrium(a).jacobian
            assert np.linalg.norm(J - Jr) <= 1e-6 * np.linalg.norm(Jr)


# ---- the reference checks itself (independently of rodplan) ---------------------------------
def test_reference_jacobian_is_finite_difference_of_reference_tip():
    """The F, G, H typed in from Theorem 7 give the body Jacobian of the reference's own tip,
    and M(1) = d mu(1) / da; the plane of (J, P) is Lagrangian (J^T P symmetric)."""
    rng = np.random.default_rng(14)
    for c in [(1.0, 2.0, 0.5), (0.7, 1.0, 1.5)]:
        a = box_samples(rng, 2)[1]
        sol = ref.solve(a, c)
        J = sol.jacobian()[0]
        J_fd = ref.body_fd_jacobian(lambda A, c=c: ref.tips(A, c, chunk=32), a, FD_STEPS)
        assert np.linalg.norm(J - J_fd, axis=0).max() <= JAC_TOL * np.linalg.norm(J)
        # M(1) against central differences of mu(1)
        Y = sol.state(1.0)[0]
        M = Y[6:42].reshape(6, 6)
        h = FD_STEPS
        pts = np.array([a + s * h[j] * np.eye(6)[j] for j in range(6) for s in (1, -1)])
        mu1 = ref.solve(pts, c).mu(1.0)
        M_fd = np.stack([(mu1[2 * j] - mu1[2 * j + 1]) / (2 * h[j]) for j in range(6)], axis=1)
        assert np.linalg.norm(M - M_fd) <= 1e-4 * np.linalg.norm(M)
        # Lagrangian: J^T P symmetric along the rod
        for t in (0.3, 0.7, 1.0):
            Yt = sol.state(t)[0]
            Mt, Jt = Yt[6:42].reshape(6, 6), Yt[42:78].reshape(6, 6)
            P = Mt + ref.K_matrix(Yt[None, :6])[0] @ Jt / 2
            S = Jt.T @ P
            assert np.abs(S - S.T).max() <= 1e-8 * np.linalg.norm(Jt) * np.linalg.norm(P)


def test_reference_generator_is_hamiltonian():
    rng = np.random.default_rng(15)
    Jsym = np.block([[np.zeros((6, 6)), np.eye(6)], [-np.eye(6), np.zeros((6, 6))]])
    for c in STIFFNESSES:
        A = ref.canonical_generator(box_samples(rng, 5), np.array(c))
        S = Jsym @ A
        assert np.abs(S - np.swapaxes(S, 1, 2)).max() <= 1e-12 * np.abs(A).max()


def test_reference_count_parity_matches_sign_of_det_j():
    """sign det J(1) = (-1)^(Morse index) wherever J(1) is not nearly singular."""
    rng = np.random.default_rng(16)
    c = (1.0, 2.0, 0.5)
    A = box_samples(rng, 12)
    verdicts = ref.stability(A, c)
    d = np.linalg.det(ref.solve(A, c).jacobian())
    for v, dj in zip(verdicts, d, strict=True):
        if v.margin_end > 1e-8:
            assert np.sign(dj) == (-1) ** v.count


def test_verdict_with_conjugate_point_just_past_the_tip():
    """A planar shape whose first conjugate point lies just beyond s = 1 (det J(1) ~ 6e-14 > 0,
    falling to zero right after): stable. Found by the planar sweep of
    test_mechanics_theory.py; Rod.is_stable must not call it unstable."""
    c = (2.0, 1.0, 1.0)
    a = np.array([0.0, 0.0, 3.5840666181721037, 25.493586740614774, -75.54352023780723, 0.0])
    v = ref.stability(a, c)[0]
    assert v.stable and v.count == 0 and v.margin_end > 1e-3
    assert np.linalg.det(ref.solve(a, c).jacobian()[0]) > 0
    assert ref.stability(a, c, length=1.01)[0].count == 1  # the conjugate point past the tip
    rod = rodplan.Rod(c)
    assert rod.equilibrium(a).stable is True
    stable, s_first = rod.stability(a)
    assert (bool(stable[0]), s_first[0]) == (True, np.inf)
    assert rod.is_stable(a) is True


# ---- batches and single calls ---------------------------------------------------------------
@pytest.mark.parametrize("c", [(1.0, 1.0, 1.0), (1.0, 2.0, 0.5)])
def test_batch_equals_single_calls(c):
    rng = np.random.default_rng(17)
    A = box_samples(rng, 40)
    rod = rodplan.Rod(c)
    stable = rod.is_stable(A)
    tips = rod.tip(A)
    assert stable.shape == (40,) and stable.dtype == bool
    assert tips.shape == (40, 4, 4)
    assert 0 < stable.sum() < 40
    for a, s, T in zip(A, stable, tips, strict=True):
        assert rod.is_stable(a) is bool(s)
        assert np.array_equal(rod.tip(a), T)
        s1, f1 = rod.stability(a)
        assert s1.shape == (1,) and bool(s1[0]) == bool(s)
        assert np.isinf(f1[0]) == bool(s)
    st, first = rod.stability(A)
    assert np.array_equal(st, stable)
    assert np.all(np.isinf(first) == stable)
