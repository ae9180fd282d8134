"""Theorem 7 (rodplan's verdict) against an independent second-order test that never uses J:
the constrained energy Hessian of a discretised rod clamped at both ends (tests/discrete_rod.py).

What is compared, and the margins:

* The verdict: ``Rod.is_stable(a)`` against "the reduced Hessian is positive definite". Not
  compared when rodplan's first conjugate point lies in [0.97, 1.03] * length: there the
  smallest eigenvalue is near zero in both models and the answer is a matter of discretisation
  and tolerance. Conjugate points just past the end are seen by integrating the same chart
  point on a rod 3% longer (the physical a fixes the ODE in s, so the longer rod's conjugate
  points on [0, L] are the same). 3% is wide against both error sources: rodplan's fast verdict
  uses rtol 1e-4, and the discrete model, at the N it ends with (below), has its eigenvalues
  next to zero converged to better than a third of their size.
* The Morse index: the number of negative eigenvalues against the number of rodplan's conjugate
  points in (0, L) with multiplicity (Morse index theorem), where no conjugate point at all is
  in the band and rodplan's full count succeeds.
* Convergence in N. The discrete error of eigenvalue / h grows like (|f| h)^2 / c, so at the
  box's forces (|f| ~ 100) N = 128 is not always enough. Each configuration is solved at N/2 and
  N, doubling N (to 512) until each eigenvalue that decides the answer is farther from zero than
  twice its change from N/2 to N (its error is about a third of that change, second order); a
  configuration that never gets there is not compared (and counted). Newton failing at some N
  means the discrete problem has a fold nearby (a conjugate point near the end); it counts as
  not converged.
"""

from __future__ import annotations

import numpy as np
import pytest
from discrete_rod import (
    DiscreteRod,
    DiscreteRodError,
    continuous_frames,
    djr_inv,
    exp_so3,
    hat,
    joint_derivatives,
    jr_inv,
    log_so3,
    reduced_eigenvalues,
)

import rodplan
from rodplan.errors import IntegrationError
from rodplan.tolerances import paper_box

MARGIN = 0.03
N_SEGMENTS = 128
C_ISO = (1.0, 1.0, 1.0)
C_ANISO = (0.5, 1.0, 2.0)
A_FULL_COUNT_REGRESSION = (-4.446688677250359, 1.271778288135559, 5.44183768269389,
                            96.82629319755209, 16.16093835849212, -12.77368257186447)
BOX = paper_box()  # the paper's sampling box (section 6.1)


# ---------------------------------------------------------------- the discrete model itself
def _fd_point():
    rng = np.random.default_rng(7)
    A = exp_so3(rng.normal(size=3))
    return rng, A


@pytest.mark.parametrize("angle", [0.3, 1.0e-3, 0.1 + 1e-9, 2.5])
def test_joint_derivatives_match_finite_differences(angle):
    rng, A = _fd_point()
    d = rng.normal(size=3)
    B = A @ exp_so3(angle * d / np.linalg.norm(d))
    w0, Dw, D2 = joint_derivatives(A[None], B[None])

    def w(x):
        return log_so3((A @ exp_so3(x[:3])).T @ B @ exp_so3(x[3:]))

    e = 1e-4
    I6 = np.eye(6) * e
    J_fd = np.array([(w(I6[i]) - w(-I6[i])) / (2 * e) for i in range(6)]).T
    H_fd = np.array([[(w(I6[i] + I6[j]) - w(I6[i] - I6[j]) - w(I6[j] - I6[i]) + w(-I6[i] - I6[j]))
                      / (4 * e * e) for j in range(6)] for i in range(6)]).transpose(2, 0, 1)
    assert np.allclose(w0[0], log_so3(A.T @ B), atol=1e-14)
    assert np.abs(Dw[0] - J_fd).max() < 1e-8
    assert np.abs(D2[0] - H_fd).max() < 1e-6


def test_jr_inv_and_its_derivative_match_finite_differences():
    rng = np.random.default_rng(3)
    for t in (1e-3, 0.099, 0.101, 1.0, 3.0):
        w = rng.normal(size=3)
        w *= t / np.linalg.norm(w)
        b = rng.normal(size=3)
        v = rng.normal(size=3)
        e = 1e-6
        Rw = exp_so3(w)
        fd = (log_so3(Rw @ exp_so3(e * b)) - log_so3(Rw @ exp_so3(-e * b))) / (2 * e)
        assert np.allclose(jr_inv(w) @ b, fd, atol=1e-8)
        fd_T = (jr_inv(w + e * v) - jr_inv(w - e * v)) / (2 * e)
        assert np.allclose(np.einsum("ipq,p->iq", djr_inv(w), v), fd_T, atol=1e-8)
    assert np.allclose(hat(np.array([1.0, 2.0, 3.0])) @ np.array([-1.0, 0.5, 2.0]),
                       np.cross([1.0, 2.0, 3.0], [-1.0, 0.5, 2.0]))


@pytest.mark.parametrize("shift", [12.0, 0.0])
def test_reduced_eigenvalues_match_an_explicit_null_space_basis(shift):
    """shift 12: a few negative eigenvalues (the k-subset path); 0: half negative (all of them)."""
    rng = np.random.default_rng(5)
    n = 60
    A = rng.normal(size=(n, n))
    H = A + A.T + shift * np.eye(n)
    G = rng.normal(size=(3, n))
    Q, _ = np.linalg.qr(G.T, mode="complete")
    Z = Q[:, 3:]
    full = np.linalg.eigvalsh(Z.T @ H @ Z)
    got = reduced_eigenvalues(H, G, k=10)
    assert np.sum(full < 0) == np.sum(got < 0)
    assert np.allclose(got, full[: len(got)], atol=1e-11)
    assert len(got) == (10 if shift else n - 3)


def test_energy_gradient_and_lagrangian_hessian_match_finite_differences():
    """Whole-rod derivatives in theta (R_k exp(theta_k^)) at a random, non-equilibrium state."""
    rng = np.random.default_rng(11)
    dr = DiscreteRod(C_ANISO, length=1.3, n_segments=5)
    frames = exp_so3(0.6 * rng.normal(size=(5, 3)))
    R_tip = exp_so3(rng.normal(size=3))
    lam = rng.normal(size=3) * 5
    E, grad, H, G = dr.derivatives(frames, R_tip, lam)

    def lagr(x):
        F = frames @ exp_so3(x.reshape(5, 3))
        return dr.energy(F, R_tip) - lam @ dr.tip_position(F)

    def tip(x):
        return dr.tip_position(frames @ exp_so3(x.reshape(5, 3)))

    e = 1e-4
    I = np.eye(15) * e
    g_fd = np.array([(lagr(I[i]) - lagr(-I[i])) / (2 * e) for i in range(15)])
    G_fd = np.array([(tip(I[i]) - tip(-I[i])) / (2 * e) for i in range(15)]).T
    H_fd = np.array([[(lagr(I[i] + I[j]) - lagr(I[i] - I[j]) - lagr(I[j] - I[i])
                       + lagr(-I[i] - I[j])) / (4 * e * e) for j in range(15)] for i in range(15)])
    assert E == pytest.approx(dr.energy(frames, R_tip), rel=1e-13)
    assert np.abs(G - G_fd).max() < 1e-9
    assert np.abs(grad - G.T @ lam - g_fd).max() < 1e-7 * np.abs(g_fd).max()
    assert np.abs(H - H_fd).max() < 1e-5 * np.abs(H_fd).max()


def test_scipy_guess_matches_rodplan_equilibrium():
    """The fallback guess (own integration of eqs. (24)-(25)) is the same curve as rodplan's."""
    a = np.array([1.0, 2.0, -1.0, 10.0, -5.0, 3.0])
    for c, L in ((C_ISO, 1.0), (C_ANISO, 1.7)):
        dr = DiscreteRod(c, L, 32)
        R_rp, tip_rp, source = dr.guess(a)
        R_sp, tip_sp = continuous_frames(a, c, L, dr.midpoints())
        assert source == "rodplan"
        assert np.abs(R_rp - R_sp).max() < 1e-8
        assert np.abs(tip_rp - tip_sp).max() < 1e-8


def test_guess_falls_back_to_scipy_where_rodplan_raises(monkeypatch):
    a = np.array([1.0, 2.0, -1.0, 10.0, -5.0, 3.0])
    dr = DiscreteRod(C_ANISO, 1.0, 48)
    ref = dr.solve(a)

    def fail(self, a, n=101, rtol=None):
        raise IntegrationError(f"integration failed for a = {list(a)}")

    monkeypatch.setattr(rodplan.Rod, "equilibrium", fail)
    d = dr.solve(a)
    assert ref.guess_source == "rodplan" and d.guess_source == "scipy"
    assert d.n_negative == ref.n_negative
    assert np.allclose(d.eigenvalues, ref.eigenvalues, rtol=1e-9, atol=1e-12)
    assert np.allclose(d.force, ref.force, atol=1e-9)


# ---------------------------------------------------------------- the comparison
def rodplan_reference(c, a, length=1.0, weight_kw=None):
    """rodplan's verdict and conjugate points, including those just past the end.

    Returns a dict: stable (``Rod.is_stable``), conj (conjugate points in (0, (1 + MARGIN) L],
    None if rodplan's full count failed), s_first (first conjugate point on the extended rod,
    inf if none), near_first (s_first within the margin of L: the verdict is not compared),
    near_any (some conjugate point within it: the Morse index is not compared).
    ``weight_kw``: Rod's weight, gravity and base_pose (a rod with weight; the weight per unit
    length fixes the ODE in s as a does, so the longer rod's first conjugate point is still
    the same).
    """
    kw = weight_kw or {}
    rod = rodplan.Rod(c, 0.0, length, **kw)
    ext = rodplan.Rod(c, 0.0, (1.0 + MARGIN) * length, **kw)
    stable = bool(rod.is_stable(a))
    lo, hi = (1.0 - MARGIN) * length, (1.0 + MARGIN) * length
    try:
        conj = ext.equilibrium(a, n=2).conjugate_points
    except IntegrationError:
        conj = None
    s_first = float(ext.stability(np.asarray(a, dtype=float)[None])[1][0])
    near_first = lo <= s_first <= hi
    near_any = conj is None or any(lo <= s <= hi for s in conj)
    return dict(stable=stable, conj=conj, s_first=s_first, near_first=near_first,
                near_any=near_any)


def resolved(coarse, fine, morse: bool) -> bool:
    """Is the fine model's answer converged in N? The eigenvalues concerned must each be farther
    from zero than twice their change from N/2 to N (the error at N is about a third of that
    change: second order). For the verdict that is the smallest eigenvalue; for the Morse index
    the two next to zero, with the same count at N/2 and N."""
    if coarse is None or fine is None:
        return False

    def clear(j):
        lam_f, lam_c = fine.normalised[j], coarse.normalised[j]
        return abs(lam_f) > 2.0 * abs(lam_f - lam_c)

    if not morse:
        return clear(0)
    k = fine.n_negative
    return coarse.n_negative == k and all(clear(j) for j in (k - 1, k) if j >= 0)


def discrete_solution(c, a, length=1.0, n_segments=N_SEGMENTS, morse=True,
                      n_max=4 * N_SEGMENTS, load=(0.0, 0.0, 0.0)):
    """Solve at N/2 and N, doubling N up to n_max until the answer is resolved in N.

    Returns (fine, coarse, verdict_resolved, morse_resolved). Strongly loaded rods need the
    larger N: the error of eigenvalue / h grows like (|f| h)^2 / c, which at |f| ~ 100 and
    N = 128 is of order 1 in the same units, while eigenvalues next to zero can be that small.
    """

    def solve(n):
        try:
            return DiscreteRod(c, length, n, load).solve(a)
        except DiscreteRodError:  # no discrete equilibrium nearby: a discrete fold
            return None

    coarse = solve(n_segments // 2)
    n = n_segments
    while True:
        fine = solve(n)
        ok_verdict = resolved(coarse, fine, morse=False)
        ok_morse = morse and resolved(coarse, fine, morse=True)
        if (ok_verdict and (ok_morse or not morse)) or 2 * n > n_max:
            return fine, coarse, ok_verdict, ok_morse
        coarse = fine
        n *= 2


def compare(c, a, length=1.0, n_segments=N_SEGMENTS, weight_kw=None):
    """One configuration: rodplan's verdict vs. the discrete Hessian; a record dict.
    ``weight_kw``: a rod with weight (rodplan_reference); the discrete rod gets the load in
    the base frame (``Rod.load``)."""
    a = np.asarray(a, dtype=float)
    ref = rodplan_reference(c, a, length, weight_kw)
    load = rodplan.Rod(c, 0.0, length, **(weight_kw or {})).load
    rec = dict(c=tuple(c), a=a, length=length, rodplan_stable=ref["stable"],
               conjugate_points=ref["conj"], s_first=ref["s_first"], excluded="", morse=False)
    if ref["near_first"]:
        rec["excluded"] = "first conjugate point near the end"
        return rec
    d, coarse, ok_verdict, ok_morse = discrete_solution(c, a, length, n_segments,
                                                        morse=not ref["near_any"],
                                                        load=load)
    if not ok_verdict:
        rec["excluded"] = "discrete verdict not converged in N"
        return rec
    rec.update(discrete=d, coarse=coarse, discrete_stable=d.stable, n_negative=d.n_negative,
               N=d.n_segments, lam_min=float(d.normalised[0]), morse=ok_morse,
               morse_expected=(sum(1 for s in ref["conj"] if s < length) if ok_morse else None),
               # the tip cut's force F(L) = f(0) - w L (F' = -w; a[3:] without weight)
               force_error=float(np.linalg.norm(d.force - (a[3:] - load * length))),
               guess_distance=d.guess_distance, guess_source=d.guess_source)
    return rec


def check_records(records):
    """Assert agreement on every compared record; a readable list of the failures."""
    bad = []
    for r in records:
        if r["excluded"]:
            continue
        msg = (f"c={r['c']} L={r['length']} a={np.round(r['a'], 6).tolist()} rodplan "
               f"stable={r['rodplan_stable']} conj={r['conjugate_points']} discrete N={r['N']} "
               f"eig/h={np.round(r['discrete'].normalised[:4], 5).tolist()} "
               f"(N/2: {np.round(r['coarse'].normalised[:4], 5).tolist()}) n_neg={r['n_negative']}")
        if r["discrete_stable"] != r["rodplan_stable"]:
            bad.append("verdict: " + msg)
        if r["morse"] and r["n_negative"] != r["morse_expected"]:
            bad.append("Morse index: " + msg)
        # the discrete equilibrium is the continuous one (same branch, a jump would be O(1)),
        # and its multiplier is the continuous force R(s) f(s) = (a4, a5, a6); both are O(h^2)
        # away (the constants grow with the load; see the convergence test)
        if r["guess_distance"] > 0.05:
            bad.append(f"discrete equilibrium {r['guess_distance']:.3g} rad from the guess: " + msg)
        if r["force_error"] > 0.05 * (1.0 + np.linalg.norm(r["a"][3:])):
            bad.append(f"force error {r['force_error']:.3g}: " + msg)
    assert not bad, "\n".join(bad)


def sample_configurations(c, rng, k_uniform, k_small, k_tensile, k_near, length=1.0,
                          weight_kw=None, pool_size=20000):
    """(family, a) pairs: the paper's box (~2% stable), small forces, tensile forces (f1 > 0;
    f1 < 0 compresses, cf. the traps), and perturbations of stable points of the box."""
    out = []
    out += [("uniform", a) for a in rng.uniform(-1, 1, (k_uniform, 6)) * BOX]
    small = rng.uniform(-1, 1, (k_small, 6)) * np.r_[BOX[:3], 10.0, 10.0, 10.0]
    out += [("small force", a) for a in small]
    tens = rng.uniform(-1, 1, (k_tensile, 6)) * np.r_[BOX[:3], 100.0, 30.0, 30.0]
    tens[:, 3] = np.abs(tens[:, 3])
    out += [("tensile", a) for a in tens]
    if k_near:
        rod = rodplan.Rod(c, 0.0, length, **(weight_kw or {}))
        pool = rng.uniform(-1, 1, (pool_size, 6)) * BOX
        pool = pool[rod.is_stable(pool)]
        base = pool[rng.choice(len(pool), k_near, replace=False)]
        near = base + rng.normal(size=base.shape) * 0.05 * BOX
        out += [("near stable", a) for a in near]
    return out


def summarise(records):
    used = [r for r in records if not r["excluded"]]
    return dict(
        candidates=len(records),
        compared=len(used),
        excluded_near_end=sum(r["excluded"] == "first conjugate point near the end"
                              for r in records),
        excluded_unresolved=sum(r["excluded"] == "discrete verdict not converged in N"
                                for r in records),
        n_segments=sorted({r["N"] for r in used}),
        stable=sum(r["rodplan_stable"] for r in used),
        unstable=sum(not r["rodplan_stable"] for r in used),
        verdict_agree=sum(r["rodplan_stable"] == r["discrete_stable"] for r in used),
        morse_checked=sum(r["morse"] for r in used),
        morse_agree=sum(r["morse_expected"] == r["n_negative"] for r in used if r["morse"]),
        scipy_guess=sum(r["guess_source"] == "scipy" for r in used),
        max_force_error_rel=max(r["force_error"] / (1 + np.linalg.norm(r["a"][3:]))
                                for r in used),
        max_guess_distance=max(r["guess_distance"] for r in used),
    )


# ---------------------------------------------------------------- the paper's traps
@pytest.mark.parametrize("f1, index", [(-60.0, 2), (-30.0, 0)])
def test_paper_traps_have_the_right_morse_index(f1, index):
    """c = (1, 1, 1): a = (0, 0, 0, -60, 1, 0) has a double conjugate point at s = 2 pi/sqrt(60)
    (planar in-plane and out-of-plane buckling together), so Morse index 2; at -30 the first
    one, 2 pi / sqrt(30) = 1.147, lies beyond the end."""
    a = np.array([0.0, 0.0, 0.0, f1, 1.0, 0.0])
    d = DiscreteRod(C_ISO, 1.0, N_SEGMENTS).solve(a)
    assert d.n_negative == index
    assert rodplan.Rod(C_ISO).is_stable(a) == (index == 0)
    eq = rodplan.Rod(C_ISO).equilibrium(a)
    assert len(eq.conjugate_points) == index
    assert np.allclose(eq.conjugate_points, 2 * np.pi / np.sqrt(-f1), rtol=1e-3)
    # the negative eigenvalues are well separated from zero at the normalised scale
    assert abs(d.normalised[index]) > 1.0 and (index == 0 or d.normalised[index - 1] < -1.0)


# ---------------------------------------------------------------- convergence in N
@pytest.mark.parametrize("c, a", [
    (C_ISO, (0.0, 0.0, 0.0, -30.0, 1.0, 0.0)),
    (C_ISO, (0.0, 0.0, 0.0, -60.0, 1.0, 0.0)),
    (C_ANISO, (1.0, 2.0, -1.0, 10.0, -5.0, 3.0)),
])
def test_discrete_model_converges_at_second_order(c, a):
    """eigenvalue / h, the tip force and the energy converge like h^2 as N doubles (successive
    differences shrink ~4x), so the discrete verdict is the continuum's for N this large."""
    Ns = (32, 64, 128)
    ds = [DiscreteRod(c, 1.0, n).solve(a) for n in Ns]
    eq = rodplan.Rod(c).equilibrium(a)
    lam = np.array([d.normalised[0] for d in ds])
    lam2 = np.array([d.normalised[1] for d in ds])
    ferr = np.array([np.linalg.norm(d.force - np.asarray(a[3:])) for d in ds])
    eerr = np.array([abs(d.energy - eq.energy) for d in ds])
    for x in (lam, lam2):
        ratio = abs(x[1] - x[0]) / abs(x[2] - x[1])
        assert 3.0 < ratio < 5.0, (x, ratio)
    for err in (ferr, eerr):
        assert 3.0 < err[0] / err[1] < 5.0 and 3.0 < err[1] / err[2] < 5.0, err
    assert len({d.n_negative for d in ds}) == 1


# ---------------------------------------------------------------- the sweeps
def test_default_subset_agrees():
    """~30 configurations over both stiffnesses, the four families and a longer rod, from N = 64
    (doubled where needed)."""
    rng = np.random.default_rng(2024)
    records = []
    for c in (C_ISO, C_ANISO):
        for _, a in sample_configurations(c, rng, 3, 3, 3, 4):
            records.append(compare(c, a, n_segments=64))
    # a rod of length 1.7: the physical chart (rodplan's exact scaling) against the discrete rod
    # built in physical units; near stable points of a box scaled to that length
    L = 1.7
    rod = rodplan.Rod(C_ANISO, 0.0, L)
    pool = rng.uniform(-1, 1, (4000, 6)) * BOX / np.r_[L, L, L, L * L, L * L, L * L]
    pool = pool[rod.is_stable(pool)]
    for a in pool[:2]:
        records.append(compare(C_ANISO, a, length=L, n_segments=64))
        records.append(compare(C_ANISO, a * np.r_[1, 1, 1, 3, 3, 3], length=L, n_segments=64))
    # a strongly loaded point on which Rod.equilibrium raised IntegrationError before the
    # kernel's column renormalisation (commit fcdf336: its full count hit the step limit near
    # s = 0.98); should it raise again, the guess comes from the scipy integration and only
    # the verdict is compared
    records.append(compare(C_ANISO, A_FULL_COUNT_REGRESSION, n_segments=64))
    check_records(records)
    s = summarise(records)
    assert s["compared"] >= 20 and s["stable"] >= 5 and s["unstable"] >= 5, s


@pytest.mark.slow
def test_sweep_agrees():
    """>= 200 compared configurations: 2 stiffnesses x (60 uniform, 30 small-force, 30 tensile,
    40 near-stable) candidates; N = 128 (checked against N = 64), doubled up to 512 where the
    verdict is not yet converged in N."""
    rng = np.random.default_rng(7)
    records = [compare(c, a)
               for c in (C_ISO, C_ANISO)
               for _, a in sample_configurations(c, rng, 60, 30, 30, 40)]
    check_records(records)
    s = summarise(records)
    assert s["compared"] >= 200 and s["stable"] >= 60 and s["unstable"] >= 60, s
