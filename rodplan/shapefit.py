"""A chart point from a seen centre line: least squares of the rod's shape onto points.

Points p_1 .. p_k (k >= 3, base frame, ordered from the base to the tip, not necessarily equally
spaced, possibly noisy) are matched to the centre line c(s; a) of the equilibrium a: each
point's foot s_i on the curve (the nearest point, on a piecewise quadratic through the
integrated nodes, exact to O(ds^3)), and the residual r_i = p_i - c(s_i; a). Gauss-Newton with
Levenberg-Marquardt damping on a, the feet re-found after every step; since each residual is
normal to the curve at its foot, dr_i/da = -dc/da(s_i) with s_i held (the feet move only to
second order). The sensitivities dc/da come from the kernel's centre lines (``Rod.shapes`` at
the accurate tolerance, central differences, one batched call per step). Several starts: the
map's stable samples (:mod:`rodplan.tipmap`) whose shapes lie nearest to the points. The answer
is the stable fit with the least RMS residual; :func:`fit_shape` says if another distinct
stable fit is as good (within the tolerance), so the points do not tell them apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError

#: nodes of the model centre line
NODES = 1001
#: the first point must be this close to the base gripper's origin (times the length)
BASE_TOL = 0.05
#: default largest RMS residual accepted (times the length)
DEFAULT_MAX_RMS = 0.01
#: map samples whose tips are nearest to the last point, their shapes compared, the best run
CANDIDATES = 128
STARTS = 4
MAX_ITER = 40
FIT_RTOL = 1e-10


class ShapeFitError(InvalidInputError):
    """The points cannot be fitted, or not uniquely, or not within the tolerance."""


@dataclass(frozen=True)
class ShapeFit:
    """a: the fitted chart point; rms: RMS distance of the points from its centre line;
    others: other distinct stable fits found, (m, 6), with their RMS residuals ``others_rms``."""

    a: np.ndarray
    rms: float
    others: np.ndarray
    others_rms: np.ndarray


def check_points(rod, points, key: str = "points") -> np.ndarray:
    """(k, 3) float array; ShapeFitError if fewer than 3, not finite, or not starting at the
    base (the first point within BASE_TOL * length of the base frame's origin)."""
    try:
        P = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ShapeFitError(f"{key}: must be a list of [x, y, z] points") from None
    if P.ndim != 2 or P.shape[1] != 3:
        raise ShapeFitError(f"{key}: must be a list of [x, y, z] points, got shape {P.shape}")
    if len(P) < 3:
        raise ShapeFitError(f"{key}: needs at least 3 points, got {len(P)}")
    if not np.all(np.isfinite(P)):
        raise ShapeFitError(f"{key}: points must be finite")
    d0 = float(np.linalg.norm(P[0]))
    if d0 > BASE_TOL * rod.length:
        raise ShapeFitError(f"{key}: the first point must be at the base gripper (within "
                            f"{BASE_TOL * rod.length:g}), it is {d0:.4g} from it")
    return P


def _feet(P: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points P (k, 3) and curve nodes C (n, 3): (node index j (k,), local t (k,)) of the
    nearest point of the quadratic through C[j-1], C[j], C[j+1] at parameter t in [-1, 1]."""
    n = len(C)
    j = np.argmin(np.linalg.norm(P[:, None] - C[None], axis=2), axis=1).clip(1, n - 2)
    t = np.zeros(len(P))
    for _ in range(8):  # Newton on d/dt |P - q(t)|^2 = 0
        q, dq, ddq = _quad(C, j, t)
        e = q - P
        g = np.sum(e * dq, axis=1)
        h = np.sum(dq * dq, axis=1) + np.sum(e * ddq, axis=1)
        t = np.clip(t - g / np.where(h > 0, h, 1.0), -1.0, 1.0)
    return j, t


def _quad(C, j, t):
    """The quadratic through C[j-1], C[j], C[j+1] at t (value, first and second derivative)."""
    a, b, c = C[j - 1], C[j], C[j + 1]
    d1 = 0.5 * (c - a)
    d2 = c - 2 * b + a
    tt = t[:, None]
    return b + tt * d1 + 0.5 * tt * tt * d2, d1 + tt * d2, d2


def _curves(rod, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    stable, _, _, pos = rod.shapes(A, NODES, rtol=FIT_RTOL)
    return stable, pos


def _gauss_newton(rod, P: np.ndarray, a0: np.ndarray) -> tuple[np.ndarray, float] | None:
    a = a0.copy()
    st, pos = _curves(rod, a[None])
    if not st[0]:
        return None
    C = pos[0]
    j, t = _feet(P, C)
    r = P - _quad(C, j, t)[0]
    cost = float(np.sum(r * r))
    lam = 1e-3
    scale = np.maximum(np.abs(a), 1e-3 * np.max(np.abs(a)) + 1e-12)
    for _ in range(MAX_ITER):
        h = 1e-6 * scale
        A = np.vstack([a + np.diag(h), a - np.diag(h)])
        st, pos = _curves(rod, A)
        if not np.all(st):
            h = h * 0.1
            A = np.vstack([a + np.diag(h), a - np.diag(h)])
            st, pos = _curves(rod, A)
            if not np.all(st):
                break
        G = np.stack([(_quad(pos[m], j, t)[0] - _quad(pos[m + 6], j, t)[0]) / (2 * h[m])
                      for m in range(6)], axis=2)  # dc/da at the feet, (k, 3, 6)
        # the feet slide along the curve: only the normal part of dc/da moves the residual
        tan = _quad(C, j, t)[1]
        tan /= np.linalg.norm(tan, axis=1, keepdims=True)
        G = (G - tan[:, :, None] * np.einsum("ki,kij->kj", tan, G)[:, None, :]).reshape(-1, 6)
        rv = r.reshape(-1)
        H = G.T @ G
        g = G.T @ rv
        improved = False
        while lam < 1e10:
            try:
                step = np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-30), g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            trial = a + step
            st, pos = _curves(rod, trial[None])
            if st[0]:
                Ct = pos[0]
                jt, tt = _feet(P, Ct)
                rt = P - _quad(Ct, jt, tt)[0]
                ct = float(np.sum(rt * rt))
                if ct < cost:
                    small = np.linalg.norm(step) <= 1e-12 * max(1.0, np.linalg.norm(a))
                    a, C, j, t, r = trial, Ct, jt, tt, rt
                    done = small or cost - ct <= 1e-14 * cost
                    cost = ct
                    lam = max(lam / 5, 1e-12)
                    improved = True
                    break
            lam *= 8
        if not improved or done:
            break
    return a, float(np.sqrt(cost / len(P)))


def _starts(rod, P: np.ndarray, box) -> np.ndarray:
    """Map samples (physical chart points) whose centre lines lie nearest to the points."""
    from .tipmap import default_box, normalised_rod, tip_map

    k = float(np.max(rod.stiffness))
    box = default_box(rod) if box is None else np.asarray(box, dtype=float)
    m = tip_map(normalised_rod(rod), rod.to_unit(box[None])[0] / k)
    d = np.linalg.norm(m.tips[:, :3, 3] * rod.length - P[-1], axis=1)
    idx = np.argsort(d)[:CANDIDATES]
    A = rod.from_unit(m.A[idx] * k)
    stable, _, _, pos = rod.shapes(A, 51)
    rms = np.full(len(A), np.inf)
    for i in np.flatnonzero(stable):
        jj, tt = _feet(P, pos[i])
        rms[i] = np.sqrt(np.mean(np.sum((P - _quad(pos[i], jj, tt)[0]) ** 2, axis=1)))
    return A[np.argsort(rms)[:STARTS]]


def fit_shape(rod, points, *, max_rms: float | None = None, box=None, starts=None,
              key: str = "points") -> ShapeFit:
    """Fit a to the centre-line points (module docstring), base frame.

    Raises ShapeFitError (one line, naming ``key``) when the points are bad, when no stable
    fit has an RMS residual <= max_rms (default DEFAULT_MAX_RMS * length), or when another
    distinct stable fit has one too (the answer is not unique).
    """
    P = check_points(rod, points, key)
    tol = DEFAULT_MAX_RMS * rod.length if max_rms is None else float(max_rms)
    S = _starts(rod, P, box) if starts is None else np.asarray(starts, dtype=float).reshape(-1, 6)
    fits: list[tuple[np.ndarray, float]] = []
    for a0 in S:
        res = _gauss_newton(rod, P, a0)
        if res is None or not rod.equilibrium(res[0], n=2).stable:
            continue
        a, rms = res
        if all(np.linalg.norm(a - b) > 1e-4 * max(1.0, np.linalg.norm(b)) for b, _ in fits):
            fits.append((a, rms))
    if not fits:
        raise ShapeFitError(f"{key}: no stable equilibrium fits the points")
    fits.sort(key=lambda x: x[1])
    a, rms = fits[0]
    if rms > tol:
        raise ShapeFitError(f"{key}: the best fit leaves an RMS residual of {rms:.4g}, above "
                            f"max_rms = {tol:g}")
    others = [(b, r) for b, r in fits[1:] if r <= tol]
    if others:
        raise ShapeFitError(f"{key}: not unique: {len(others) + 1} distinct stable equilibria "
                            f"fit the points within max_rms = {tol:g} (RMS {rms:.3g} and "
                            f"{others[0][1]:.3g})")
    rest = fits[1:]
    return ShapeFit(a=a, rms=rms, others=np.array([b for b, _ in rest]).reshape(-1, 6),
                    others_rms=np.array([r for _, r in rest]))
