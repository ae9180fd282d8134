"""Equilibria with a given tip pose: solve tip(a) = b for a, from many starts.

The map a -> b = tip(a) is a local diffeomorphism on the stable set (paper Theorem 8), and a
given b has several stable preimages (paper Figs. 1 and 8). They are found by
Levenberg-Marquardt on the body residual

    r(a) = vee(log(b^-1 tip(a))) = (rotation vector of R_E, translation p_E),  E = b^-1 tip(a),

whose derivative is dr = diag(Jr^-1, R_E) J(1) da, J(1) being the body Jacobian of the tip
(column j = vee(tip^-1 d tip / d a_j)); with J(1) from ``Rod.tip_and_jacobian`` (the same J
as ``Rod.equilibrium(a).jacobian``, batched) the iteration uses G = diag(I, R_E) J(1), exact
at the solution, so the last steps converge quadratically. Steps are damped (Marquardt's
scaling by diag(G^T G)) and accepted only if the residual falls and the new point is stable,
so every iterate stays in the stable set. Starts are stable points drawn uniformly from a box;
solutions closer than ``MERGE_TOL`` (relative) are merged; each returned a has a tip error
|r(a)| <= ``TIP_TOL`` measured with ``Rod.tip``, and is stable by Theorem 7.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError
from ..lie import body_residual
from ..tolerances import ACCURATE_RTOL, MERGE_TOL, TIP_TOL, paper_box

__all__ = ["MERGE_TOL", "TIP_TOL", "body_residual", "default_box", "equilibria_at", "rigid_pose"]
#: starts drawn per round, and the most rounds tried
STARTS_PER_ROUND = 48
MAX_ROUNDS = 4
MAX_ITER = 60


def default_box(rod) -> np.ndarray:
    """(6,) half widths of the start box: the paper's |m| <= 2 pi, |f| <= 100 for the unit rod
    of stiffness 1, scaled to the rod (m ~ c / L, f ~ c / L^2)."""
    return paper_box(float(np.max(rod.stiffness)), rod.length)


def rigid_pose(tip) -> np.ndarray:
    """The tip pose as a float (4, 4) array; InvalidInputError unless it is a finite rigid
    transform (rotation block orthonormal to 1e-8, last row (0, 0, 0, 1))."""
    b = np.asarray(tip, dtype=float)
    if b.shape != (4, 4) or not np.all(np.isfinite(b)):
        raise InvalidInputError(f"`tip` must be a finite (4, 4) pose, got shape {b.shape}")
    R = b[:3, :3]
    if not (np.allclose(R.T @ R, np.eye(3), atol=1e-8) and np.linalg.det(R) > 0
            and np.allclose(b[3], [0, 0, 0, 1])):
        raise InvalidInputError("`tip` must be a rigid transform (rotation block orthonormal)")
    return b


def _stable_starts(rod, box, rng, n, max_draws=200_000) -> np.ndarray:
    out, drawn = [], 0
    while sum(len(x) for x in out) < n and drawn < max_draws:
        A = rng.uniform(-box, box, size=(4096, 6))
        drawn += len(A)
        out.append(A[rod.is_stable(A)])
    S = np.vstack(out) if out else np.zeros((0, 6))
    return S[:n]


def _levenberg_marquardt(rod, target, A0):
    """Run LM from each row of A0 (stable points); returns (a (k, 6), |r| (k,))."""
    A = A0.copy()
    stable, T, J = rod.tip_and_jacobian(A, rtol=ACCURATE_RTOL)
    # tip_and_jacobian's verdict may disagree with the starts' (other tolerance): those rows
    # have NaN tips and stay inactive
    r = np.full((len(A), 6), np.inf)
    if np.any(stable):
        r[stable] = body_residual(target, T[stable])
    err = np.linalg.norm(r, axis=1)
    lam = np.full(len(A), 1e-3)
    active = stable & (err > TIP_TOL * 1e-2)
    for _ in range(MAX_ITER):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        RE = np.einsum("ij,kjl->kil", target[:3, :3].T, T[idx, :3, :3])
        G = J[idx].copy()
        G[:, 3:, :] = np.einsum("kij,kjl->kil", RE, J[idx, 3:, :])
        H = np.einsum("kji,kjl->kil", G, G)
        g = np.einsum("kji,kj->ki", G, r[idx])
        D = np.einsum("kii->ki", H)
        step = np.empty((len(idx), 6))
        for m in range(len(idx)):
            try:
                step[m] = -np.linalg.solve(H[m] + lam[idx[m]] * np.diag(D[m]), g[m])
            except np.linalg.LinAlgError:
                step[m] = 0.0
        trial = A[idx] + step
        st, Tn, Jn = rod.tip_and_jacobian(trial, rtol=ACCURATE_RTOL)
        rn = np.full((len(idx), 6), np.inf)
        if np.any(st):
            rn[st] = body_residual(target, Tn[st])
        en = np.linalg.norm(rn, axis=1)
        better = st & (en < err[idx])
        good, bad = idx[better], idx[~better]
        A[good], T[good], J[good], r[good], err[good] = (
            trial[better], Tn[better], Jn[better], rn[better], en[better])
        lam[good] = np.maximum(lam[good] / 5.0, 1e-12)
        lam[bad] *= 8.0
        active = (err > TIP_TOL * 1e-2) & (lam < 1e8) & stable
    return A, err


def equilibria_at(rod, tip, count: int = 8, rng=None, box=None) -> np.ndarray:
    """Distinct stable equilibria of ``rod`` whose tip pose is ``tip`` (module docstring).

    Args:
        rod: the rod.
        tip: (4, 4) tip pose b in the base frame.
        count: how many to look for (>= 1); fewer may be returned.
        rng: numpy Generator for the starts (None: a fresh, unseeded one).
        box: (6,) half widths of the start box (default :func:`default_box`).

    Returns:
        (k, 6) chart points, k <= count, sorted by their elastic energy.
    """
    b = rigid_pose(tip)
    count = int(count)
    if count < 1:
        raise InvalidInputError(f"`count` must be >= 1, got {count}")
    rng = np.random.default_rng() if rng is None else rng
    box = default_box(rod) if box is None else np.asarray(box, dtype=float)
    found: list[np.ndarray] = []
    for _ in range(MAX_ROUNDS):
        starts = _stable_starts(rod, box, rng, STARTS_PER_ROUND)
        if len(starts) == 0:
            break
        A, err = _levenberg_marquardt(rod, b, starts)
        for a in A[err <= TIP_TOL * 1e-1]:
            if not any(np.linalg.norm(a - f) <= MERGE_TOL * max(1.0, np.linalg.norm(f))
                       for f in found):
                found.append(a)
        if len(found) >= count:
            break
    if not found:
        return np.zeros((0, 6))
    F = np.array(found)
    # the final word: Theorem 7 (full count, accurate tolerance) and the tip error by Rod.tip
    keep = np.array([rod.equilibrium(a, n=2).stable for a in F])
    F = F[keep]
    if len(F) == 0:
        return np.zeros((0, 6))
    F = F[np.linalg.norm(body_residual(b, rod.tip(F).reshape(-1, 4, 4)), axis=1) <= TIP_TOL]
    energy = np.array([rod.equilibrium(a, n=2).energy for a in F])
    return F[np.argsort(energy)][:count]
