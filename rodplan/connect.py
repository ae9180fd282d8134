"""Local paths between two stable chart points (paper section 5.5).

* A-connection: the straight line a_start + s (a_goal - a_start), s in [0, 1], stays valid.
* B-connection: the gripper moves along the straight line in B,

      beta(s) = b_start [exp(s w^ theta), s v; 0, 1],
      b_start^-1 b_goal = [exp(w^ theta), v; 0, 1],

  and the rod follows: alpha(s) with tip(alpha(s)) = beta(s), alpha(0) = a_start. The body
  velocity of this beta is beta^-1 beta' = (w theta, exp(-s w^ theta) v), not the constant
  (w theta, v) that the paper's equation (37) writes (the two agree only when w theta and v are
  parallel or theta = 0); here alpha' = J_alpha(1)^-1 (w theta, exp(-s w^ theta) v), so alpha
  is consistent with the beta reported. The ODE is followed by predictor-corrector continuation:
  an Euler predictor with J(1), then Newton's method on tip(alpha) = beta(s) (by default to
  1e-10, so tip(alpha(s)) = beta(s) holds at every reported s to that accuracy). The iterates
  need only tip and J(1) (:class:`TipMap`, no verdict); stability is decided at the accepted
  points, and a step over which det J(1) changes sign is rejected: the boundary of the stable
  set is where a conjugate point reaches t = 1, det J(1) = 0, where alpha' blows up (a fold), so
  a continuous path in the stable set keeps the sign. a_start and a_goal are
  B-connected when alpha stays stable (and valid, if a validity test is given) and alpha(1)
  equals a_goal within ``B_GOAL_TOL`` (relative to max(1, |a_goal|)): other equilibria with the
  tip b_goal are isolated (Theorem 8), so a continuation that ends on another one misses a_goal
  by far more than that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import IntegrationError, InvalidInputError
from .lie import body_residual, hat3, line_coordinates, se3_inverse
from .mechanics import Rod
from .tolerances import (
    B_GOAL_TOL,
    B_POLISH_WITHIN,
    B_SCREEN_RTOL,
    B_SCREEN_TOL,
    NEWTON_COARSE_RTOL,
    NEWTON_COARSE_UNTIL,
    NEWTON_TOL,
    TIP_JACOBIAN_RTOL,
    VERDICT_RTOL,
)

#: Largest chart distance between tested points of an A-connection, for the paper's unit rod
#: with c = (1, 1, 1); chosen by scripts/bench_resolution.py (no missed unstable stretch at
#: 0.5 among 400 segments of the paper's box; 0.8 % missed at 1.0). See default_resolution.
A_RESOLUTION = 0.5


def default_resolution(rod: Rod) -> float:
    """A_RESOLUTION scaled to the rod: force coordinates dominate chart distances and
    f_unit = L^2 f with strain f / c, so the scale is min(c) / length^2."""
    return A_RESOLUTION * float(np.min(rod.stiffness)) / rod.length**2


@dataclass(frozen=True)
class BConnection:
    """Result of a B-connection attempt.

    connected: alpha stayed valid and alpha(1) = a_goal (within B_GOAL_TOL).
    s: (m,) the continuation's parameters reached, from 0; alpha: (m, 6); beta: (m, 4, 4)
    gripper poses in the base frame; reason: why not connected ("connected" otherwise).
    failed: None, or (s, a) of the point of alpha found invalid or unstable just after the
    points (:func:`b_polish`).
    """

    connected: bool
    s: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    reason: str
    failed: tuple | None = None


def b_line(b_start: np.ndarray, b_goal: np.ndarray):
    """The straight line in B of section 5.5: (w, theta, v) and a function s -> beta(s)."""
    w, theta, v = line_coordinates(se3_inverse(b_start) @ b_goal)
    W = hat3(w)
    W2 = W @ W

    def rot(s: float) -> np.ndarray:  # exp(s theta w^), Rodrigues' formula (|w| = 1 or 0)
        return np.eye(3) + np.sin(s * theta) * W + (1.0 - np.cos(s * theta)) * W2

    def beta(s: float) -> np.ndarray:
        G = np.eye(4)
        G[:3, :3] = rot(s)
        G[:3, 3] = s * v
        return b_start @ G

    def body_velocity(s: float) -> np.ndarray:
        return np.concatenate([w * theta, rot(s).T @ v])

    return w, theta, v, beta, body_velocity


def distance_b(b_start: np.ndarray, b_goal: np.ndarray) -> float:
    """Distance in B used by the paper's Fig. 7: sqrt(theta^2 + v . v)."""
    _, theta, v, _, _ = b_line(b_start, b_goal)
    return float(np.sqrt(theta * theta + v @ v))


def newton_tip(rod: Rod, a0, target: np.ndarray, max_iter: int = 8, tol: float = NEWTON_TOL):
    """Newton's method on tip(a) = target from a0 with J(1).

    Returns (a, converged, stable, tip, J) with the tip and J(1) at the returned a (NaN if it
    is unstable). Stops at the first unstable iterate (an iterate whose integration fails, a
    Newton step's leap to forces far outside the box, counts as unstable); converged means
    the body residual norm fell below ``tol``.
    """
    a = np.array(a0, dtype=float)
    for it in range(max_iter + 1):
        try:
            stable, T, J = rod.tip_and_jacobian(a[None, :])
        except IntegrationError:
            nan = np.full((4, 4), np.nan)
            return a, False, False, nan, np.full((6, 6), np.nan)
        if not stable[0]:
            return a, False, False, T[0], J[0]
        r = body_residual(target, T[0])
        if np.linalg.norm(r) < tol:
            return a, True, True, T[0], J[0]
        if it == max_iter:
            break
        try:
            a = a - np.linalg.solve(J[0], r)
        except np.linalg.LinAlgError:
            break
    return a, False, True, T[0], J[0]


class TipMap:
    """a -> (tip b, J(1)) of a chart point, integrated at ``rtol`` without the verdict.

    The continuation's iterates need only the tip and J(1): the stability verdict (the
    conjugate-point count, most of the cost of ``Rod.tip_and_jacobian``) is decided only at
    the points it accepts. ``Rod.tip_and_jacobian(a, rtol, verdict=False)`` for one point;
    returns None outside the chart or if the integration fails.
    """

    def __init__(self, rod: Rod, rtol: float):
        self.rod = rod
        self.rtol = float(rtol)

    def __call__(self, a: np.ndarray):
        ok, T, J = self.rod.tip_and_jacobian(a, self.rtol, verdict=False)
        return (T[0], J[0]) if ok[0] else None


def _correct(tipmap: TipMap, a: np.ndarray, target: np.ndarray, tol: float, max_iter: int = 8):
    """Newton's corrector on tip(a) = target from a, without the verdict: the body residual
    (translation in units of the rod's length) must at least halve at every iteration and
    fall below ``tol``. Returns (a, tip, J) or None."""
    L = tipmap.rod.length
    prev = np.inf
    for _ in range(max_iter + 1):
        ev = tipmap(a)
        if ev is None:
            return None
        T, J = ev
        r = body_residual(target, T)
        nr = float(np.sqrt(r[:3] @ r[:3] + (r[3:] @ r[3:]) / (L * L)))
        if nr < tol:
            return a, T, J
        if nr > 0.5 * prev:
            return None
        prev = nr
        try:
            a = a - np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            return None
    return None


def _hermite(a0, d0, a1, d1, h: float, tau: np.ndarray) -> np.ndarray:
    """Cubic Hermite points between (a0, a0' = d0) and (a1, d1) over a step h in s."""
    t = tau[:, None]
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * a0 + (t3 - 2 * t2 + t) * h * d0
            + (-2 * t3 + 3 * t2) * a1 + (t3 - t2) * h * d1)


def _stable(rod: Rod, a: np.ndarray, rtol: float | None, track_rtol: float) -> bool:
    """Theorem 7 at an accepted point: at ``rtol``, or (None) by ``Rod.tip_and_jacobian`` at
    the continuation's own tolerance, so its J(1) is finite wherever b_connect reports alpha."""
    if rtol is None:
        return bool(rod.tip_and_jacobian(a[None, :], rtol=track_rtol)[0][0])
    if rtol == VERDICT_RTOL:
        return bool(rod.is_stable(a))  # the single-point fast path
    return bool(rod.stability(a[None, :], rtol=rtol)[0][0])


def _step(tipmap, rod, alpha, pred, target, xi_new, tol, sign0, valid, verdict_rtol,
          verdict: bool = True):
    """One predictor-corrector step of b_connect: (a, tip, J, slope) if accepted, else why
    not (a string). verdict False (the screen): the fold tests alone, no stability verdict
    and no ``valid``."""
    out = _correct(tipmap, pred, target, tol)
    if out is None:
        return "fold (the corrector fails)"
    a_new, T_new, J_new = out
    step = np.linalg.norm(pred - alpha)
    if np.linalg.norm(a_new - pred) > 0.5 * step + 1e-9 * (1 + np.linalg.norm(alpha)):
        return "fold (the corrector jumps)"
    if np.sign(np.linalg.det(J_new)) != sign0:
        return "fold (det J(1) changes sign)"
    try:
        d_new = np.linalg.solve(J_new, xi_new)
    except np.linalg.LinAlgError:
        return "fold (J(1) singular)"
    if not verdict:
        return a_new, T_new, J_new, d_new
    # FREECONF first: it costs a tenth of the verdict at the continuation's tolerance, and a
    # point either rejects is rejected (the order changes no step taken)
    if valid is not None and not valid(a_new):
        return "invalid"
    if not _stable(rod, a_new, verdict_rtol, tipmap.rtol):
        return "unstable"
    return a_new, T_new, J_new, d_new


def _dense_check(tipmap, beta, s, alpha, slopes, check_batch, resolution, tol) -> int:
    """Test alpha at points no farther apart than ``resolution`` (b_connect's check_batch).

    Between the continuation's points k and k + 1, points of the cubic Hermite interpolant
    (slopes alpha' at both ends) are tested in one batch with the end point k + 1; a Hermite
    point that fails is moved onto alpha (Newton's corrector on tip = beta(s) from it) and
    tested again, so a failure is always one of alpha itself. Returns the index k + 1 of the
    first gap with a failure, or -1.
    """
    for k in range(len(s) - 1):
        h = s[k + 1] - s[k]
        chord = max(np.linalg.norm(alpha[k + 1] - alpha[k]), h * np.linalg.norm(slopes[k]),
                    h * np.linalg.norm(slopes[k + 1]))
        n_in = max(0, int(np.ceil(chord / resolution)) - 1)
        tau = np.arange(1, n_in + 1) / (n_in + 1)
        pts = np.vstack([_hermite(alpha[k], slopes[k], alpha[k + 1], slopes[k + 1], h, tau),
                         alpha[k + 1][None, :]])
        ok = np.asarray(check_batch(pts)[0], dtype=bool)
        for i in np.flatnonzero(~ok):
            if i == n_in:  # the continuation's own point
                return k + 1
            out = _correct(tipmap, pts[i], beta(s[k] + tau[i] * h), tol)
            if out is None or not bool(np.asarray(check_batch(out[0][None, :])[0])[0]):
                return k + 1
    return -1


def _correct_batch(rod: Rod, rtol: float, P: np.ndarray, targets, tol: float,
                   max_iter: int = 8, coarse_first: bool = True):
    """:func:`_correct` for k points at once (one kernel call per iteration for the points not
    yet done): Newton's corrector on tip(a_i) = targets[i] from P[i], without the verdict,
    the body residual halving at every iteration; while a point's residual is above
    ``NEWTON_COARSE_UNTIL`` its tip and J(1) are integrated at ``NEWTON_COARSE_RTOL`` (if
    looser than ``rtol``; ``coarse_first`` False: at ``rtol`` from the start, for points known
    to be close). Returns (A (k, 6), converged (k,), J (k, 6, 6) at A at ``rtol``, NaN where
    not converged)."""
    L = rod.length
    A = np.array(P, dtype=float)
    k = len(A)
    Tg = np.asarray(targets, dtype=float).reshape(k, 4, 4)
    prev = np.full(k, np.inf)
    active = np.ones(k, bool)
    done = np.zeros(k, bool)
    coarse = np.full(k, coarse_first and NEWTON_COARSE_RTOL > rtol)
    J_out = np.full((k, 6, 6), np.nan)
    for it in range(max_iter + 1):
        idx = np.flatnonzero(active)
        if not len(idx):
            break
        ok = np.zeros(len(idx), bool)
        T = np.empty((len(idx), 4, 4))
        J = np.empty((len(idx), 6, 6))
        for c, rt in ((True, NEWTON_COARSE_RTOL), (False, rtol)):
            m = coarse[idx] == c
            if m.any():
                ok[m], T[m], J[m] = rod.tip_and_jacobian(A[idx[m]], rt, verdict=False)
        active[idx[~ok]] = False
        idx, T, J = idx[ok], T[ok], J[ok]
        R = body_residual(Tg[idx], T)
        nr = np.sqrt(np.einsum("ij,ij->i", R[:, :3], R[:, :3])
                     + np.einsum("ij,ij->i", R[:, 3:], R[:, 3:]) / (L * L))
        # a coarse point below NEWTON_COARSE_UNTIL: this step, then the rest at rtol (whose
        # residuals halve from the next one)
        switch = coarse[idx] & (nr < NEWTON_COARSE_UNTIL)
        coarse[idx[switch]] = False
        nr[switch] = np.inf
        fine = ~switch
        conv = fine & (nr < tol)
        done[idx[conv]], active[idx[conv]], J_out[idx[conv]] = True, False, J[conv]
        stop = fine & ~conv & ((nr > 0.5 * prev[idx]) | (it == max_iter))
        active[idx[stop]] = False
        step = ~conv & ~stop
        prev[idx[step]] = nr[step]
        if step.any():
            Js, Rs = J[step], R[step]
            good = np.abs(np.linalg.det(Js)) > 0
            sel = idx[step]
            active[sel[~good]] = False
            try:
                A[sel[good]] -= np.linalg.solve(Js[good], Rs[good][:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:  # numerically singular: these points stop here
                active[sel] = False
    return A, done, J_out


#: rounds of :func:`fill_alpha` before the gaps left are handed back; a gap in which points
#: were rejected FILL_MAX_FAILS times is handed back at once (doubling its points again and
#: again cost one B-edge 13 s of CPU; the stepping of ``motion.refine`` takes it)
FILL_ROUNDS = 6
FILL_MAX_FAILS = 2


def fill_alpha(rod: Rod, beta, xi, s, alpha, resolution: float, *,
               rtol: float = TIP_JACOBIAN_RTOL, tol: float = NEWTON_TOL):
    """Points of alpha inserted between the continuation's points, in batches, until
    consecutive points are at most ``resolution`` apart (where it can).

    beta, xi: the straight line in B and its body velocity (:func:`b_line`); s, alpha: the
    continuation's points (stable, tip(alpha[k]) = beta(s[k]), one sign of det J(1)).

    Each round, in every gap longer than ``resolution`` (chord or slope times step, as
    :func:`_dense_check` measures it, at most twice the chord), n - 1 points evenly spaced in
    s, n = ceil(that length / resolution) (doubled for a gap each time one of its points was
    rejected, at most FILL_MAX_FAILS times), are predicted by the cubic Hermite interpolant
    of the gap's ends and their slopes alpha' = J(1)^-1 xi(s), and corrected together onto
    tip(a) = beta(s) (:func:`_correct_batch`, no verdict). A point is
    accepted as ``b_connect`` accepts a step: converged, moved by the corrector at most half
    its distance to the nearer end of its gap, det J(1) of the same sign as at the
    continuation's points (a point across a fold is another branch). Stability is not decided
    here: the caller tests every inserted point with FREECONF.

    Returns (s (n,), alpha (n, 6), inserted (n,) bool, J (n, 6, 6) at the points, or None if
    J(1) could not be evaluated at the continuation's points); gaps still longer than
    ``resolution`` after ``FILL_ROUNDS`` rounds are left to the caller.
    """
    S = np.asarray(s, dtype=float).copy()
    A = np.asarray(alpha, dtype=float).copy()
    ok, _, J = rod.tip_and_jacobian(A, rtol, verdict=False)
    if not ok.all():
        return S, A, np.zeros(len(S), bool), None
    sign0 = np.sign(np.linalg.det(J[0]))
    ins = np.zeros(len(S), bool)
    try:
        D = np.stack([np.linalg.solve(J[k], xi(S[k])) for k in range(len(S))])
    except np.linalg.LinAlgError:
        return S, A, ins, J
    fails: dict[float, int] = {}
    for _ in range(FILL_ROUNDS):
        gaps = [k for k in np.flatnonzero(np.linalg.norm(np.diff(A, axis=0), axis=1)
                                          > resolution)
                if fails.get(float(S[k]), 0) < FILL_MAX_FAILS]
        if not gaps:
            break
        preds, targets, s_new, owner = [], [], [], []
        for k in gaps:
            h = S[k + 1] - S[k]
            chord = np.linalg.norm(A[k + 1] - A[k])
            # the slopes' length, at most twice the chord (a slope blown up near a fold
            # once asked for 527 points in a gap of 20 chart units; later rounds add more)
            est = min(max(chord, h * np.linalg.norm(D[k]), h * np.linalg.norm(D[k + 1])),
                      2.0 * chord)
            n = math.ceil(est / resolution) * 2 ** fails.get(float(S[k]), 0)
            tau = np.arange(1, n) / n
            preds.append(_hermite(A[k], D[k], A[k + 1], D[k + 1], h, tau))
            s_new.append(S[k] + tau * h)
            owner.append(np.full(n - 1, k))
        P, s_new, owner = np.vstack(preds), np.concatenate(s_new), np.concatenate(owner)
        targets = [beta(x) for x in s_new]
        C, conv, Jc = _correct_batch(rod, rtol, P, targets, tol)
        near = np.minimum(np.linalg.norm(P - A[owner], axis=1),
                          np.linalg.norm(P - A[owner + 1], axis=1))
        good = conv & (np.linalg.norm(C - P, axis=1) <= 0.5 * near + 1e-9 * (
            1 + np.linalg.norm(P, axis=1)))
        for i in np.flatnonzero(good):
            good[i] = np.sign(np.linalg.det(Jc[i])) == sign0
        for k in np.unique(owner[~good]):
            fails[float(S[k])] = fails.get(float(S[k]), 0) + 1
        if not good.any():
            continue
        try:
            Dn = np.stack([np.linalg.solve(Jc[i], xi(s_new[i])) for i in np.flatnonzero(good)])
        except np.linalg.LinAlgError:
            break
        S = np.concatenate([S, s_new[good]])
        order = np.argsort(S, kind="stable")
        S = S[order]
        A = np.vstack([A, C[good]])[order]
        J = np.concatenate([J, Jc[good]])[order]
        D = np.vstack([D, Dn])[order]
        ins = np.concatenate([ins, np.ones(int(good.sum()), bool)])[order]
    return S, A, ins, J


def b_connect(rod: Rod, a_start, a_goal, valid=None, ds0: float = 0.05,
              ds_min: float = 1e-4, *, tol: float = NEWTON_TOL, rtol: float = TIP_JACOBIAN_RTOL,
              verdict_rtol: float | None = None, check_batch=None,
              resolution: float | None = None, screen: bool = False) -> BConnection:
    """Try to B-connect two stable chart points (paper section 5.5); see the module docstring.

    Continuation: an Euler predictor with J(1) for the first step, then the cubic through the
    last two points and their slopes, extrapolated; Newton's corrector on tip(alpha) = beta(s)
    to a body residual below ``tol``, the tips and J(1) integrated at ``rtol`` without the
    verdict (:class:`TipMap`). A step is rejected (and halved) when the corrector does not
    converge (the residual must halve at every iteration), moves farther than half the
    predictor step, or the sign of det J(1) changes (a path in the stable set keeps
    det J(1) != 0, so a change means the step jumped over a fold), or when the point it
    reaches is unstable (Theorem 7 at ``verdict_rtol``, default ``rtol``) or fails ``valid``;
    the continuation fails when the step falls below ``ds_min``. Between accepted points
    stability needs no test: the continuation cannot leave the stable set except through a
    fold, where it stops. At s = 1 a point within ``B_POLISH_WITHIN`` (1e-3, relative) of
    a_goal is polished by :func:`newton_tip` before the comparison with ``B_GOAL_TOL``.

    valid: optional callable (6,) -> bool, e.g. ``FreeConf.is_valid``, tested at every
        accepted point as the continuation goes.
    check_batch, resolution: optional (k, 6) -> (ok (k,), ...), e.g. ``FreeConf.check_batch``
        or a collision test alone, and a chart distance: once alpha has reached a_goal, it is
        tested at points no farther apart than ``resolution``, as an A-connection is
        (:func:`_dense_check`); a pair that fails no other way is then not connected if any
        point fails, and the points returned end before the failure. (Tested only after
        arrival, as most pairs fail for other reasons first.)
    tol, rtol: corrector tolerance and integration tolerance (defaults: tip(alpha(s)) =
        beta(s) to 1e-10 at every reported s; the connection experiment uses looser ones).
    verdict_rtol: integration tolerance of the stability verdict at accepted points (default:
        ``Rod.tip_and_jacobian``'s verdict at ``rtol``, so J(1) is finite at every point
        returned; ``VERDICT_RTOL`` is FREECONF's, and uses ``Rod.is_stable``'s fast path).
    screen: the cheap screen of :func:`b_screen` (no verdict, no ``valid``, no polish):
        connected then means only that the continuation arrived within ``B_POLISH_WITHIN``
        of a_goal.
    """
    a_start = np.asarray(a_start, dtype=float)
    a_goal = np.asarray(a_goal, dtype=float)
    if a_start.shape != (6,) or a_goal.shape != (6,):
        raise InvalidInputError("`a_start` and `a_goal` must be 6 numbers each")
    if check_batch is not None and (resolution is None or not resolution > 0):
        raise InvalidInputError("`resolution` must be a number > 0 with `check_batch`")
    if screen and (valid is not None or check_batch is not None):
        raise InvalidInputError("the screen takes neither `valid` nor `check_batch`")
    st, T, _ = rod.tip_and_jacobian(np.stack([a_start, a_goal]), rtol, verdict=not screen)
    if not st[0] or not st[1]:
        which = "a_start" if not st[0] else "a_goal"
        raise InvalidInputError(f"`{which}` must be a stable chart point")
    _, _, _, beta, xi = b_line(T[0], T[1])
    tipmap = TipMap(rod, rtol)
    verdict_rtol = None if verdict_rtol is None else float(verdict_rtol)
    ev = tipmap(a_start)
    if ev is None:
        raise InvalidInputError("`a_start` must be a stable chart point")
    tip_cur, J_cur = ev
    sign0 = np.sign(np.linalg.det(J_cur))
    s, alpha = 0.0, a_start.copy()
    ss, aa, bb = [0.0], [alpha.copy()], [tip_cur]
    slopes = []
    ds = ds0
    prev = None

    def result(ok: bool, why: str, m: int | None = None) -> BConnection:
        m = len(ss) if m is None else m
        return BConnection(ok, np.array(ss[:m]), np.array(aa[:m]), np.array(bb[:m]), why)

    try:
        d_cur = np.linalg.solve(J_cur, xi(0.0))
    except np.linalg.LinAlgError:
        return result(False, "J(1) singular at s = 0")
    slopes.append(d_cur)
    while s < 1.0:
        ds = min(ds, 1.0 - s)
        s_new = s + ds
        if prev is None:
            pred = alpha + ds * d_cur
        else:  # the cubic through the last two points and their slopes, extrapolated
            s_p, a_p, d_p = prev
            h = s - s_p
            pred = _hermite(a_p, d_p, alpha, d_cur, h, np.array([1.0 + ds / h]))[0]
        out = _step(tipmap, rod, alpha, pred, beta(s_new), xi(s_new), tol, sign0, valid,
                    verdict_rtol, verdict=not screen)
        if isinstance(out, str):
            if ds <= ds_min:
                return result(False, f"{out} at s = {s_new:.4g}")
            ds *= 0.5
            continue
        a_new, T_new, J_new, d_new = out
        prev = (s, alpha, d_cur)
        s, alpha, J_cur, d_cur = s_new, a_new, J_new, d_new
        ss.append(s)
        aa.append(alpha.copy())
        bb.append(T_new)
        slopes.append(d_cur)
        ds *= 1.5
    scale = max(1.0, np.linalg.norm(a_goal))
    miss = np.linalg.norm(alpha - a_goal) / scale
    if screen:
        return result(bool(miss <= B_POLISH_WITHIN), "arrived (screen)" if miss <= (
            B_POLISH_WITHIN) else f"the screen arrived elsewhere ({miss:.3g} relative)")
    if B_GOAL_TOL < miss <= B_POLISH_WITHIN:  # polish at the accurate tolerance before comparing
        a_pol, conv, stable, _, _ = newton_tip(rod, alpha, T[1])
        if conv and stable:
            miss = np.linalg.norm(a_pol - a_goal) / scale
    if miss > B_GOAL_TOL:
        return result(False, f"reached another equilibrium with the goal's tip (|alpha(1) - "
                             f"a_goal| = {miss:.3g} relative)")
    aa[-1] = a_goal.copy()
    if check_batch is not None:
        bad = _dense_check(tipmap, beta, np.array(ss), np.array(aa), np.array(slopes),
                           check_batch, float(resolution), tol)
        if bad >= 0:
            return result(False, f"invalid between s = {ss[bad - 1]:.4g} and {ss[bad]:.4g}",
                          bad)
    return result(True, "connected")


def b_screen(rod: Rod, a_start, a_goal, tol: float = B_SCREEN_TOL,
             rtol: float = B_SCREEN_RTOL) -> BConnection:
    """The cheap screen of a B-connection: :func:`b_connect`'s continuation at loose
    tolerances (corrector ``tol``, integrations at ``rtol``) with its fold tests (corrector
    failing or jumping, det J(1) changing sign) but no stability verdict and no validity
    test at the accepted points. connected: alpha arrived within ``B_POLISH_WITHIN`` of a_goal.
    A pair the screen does not connect is taken to be not B-connected; one it connects must
    still be tried by b_connect at the accurate tolerances (the screen accepts points the
    accurate run rejects). scripts/bench_b_edges.py --screen measures how often the screen
    refuses a pair the accurate run connects."""
    return b_connect(rod, a_start, a_goal, tol=tol, rtol=rtol, screen=True)


def b_polish(rod: Rod, screen: BConnection, a_start, a_goal, check_batch=None, tips=None):
    """The accurate B-connection along the screen's points (:func:`b_screen` arrived): every
    point of the screen but the first corrected together onto tip(a) = beta(s) at
    b_connect's tolerances (:func:`_correct_batch`, tips and J(1) at TIP_JACOBIAN_RTOL, body
    residual below NEWTON_TOL), each accepted as b_connect accepts a step with the screen's
    point as its predictor (converged, moved at most half the way from the point before,
    det J(1) of the start's sign), the last one equal to a_goal within B_GOAL_TOL, and then
    tested: valid (``check_batch``: (k, 6) -> ok (k,), e.g. ``Checker.check``) and stable
    (Theorem 7 at TIP_JACOBIAN_RTOL, as b_connect's default). This is b_connect's
    continuation with the screen's steps, each converging in one or two Newton steps instead
    of b_connect's three to four from its extrapolated predictor.

    tips: optional (2, 4, 4), the tips of a_start and a_goal by ``Rod.tip_and_jacobian`` with
    its verdict at TIP_JACOBIAN_RTOL, both stable (the caller's, computed once).

    A screen that did not arrive (a planner asking for the last valid point of a motion): its
    points are polished and tested all the same, and the result is not connected, with the
    points up to the last one accepted.

    Returns the BConnection; not connected when one of the points, a point of alpha itself,
    is unstable or invalid (the pair is then not B-connected, whichever steps b_connect would
    take; the points end before it, and ``failed`` holds it); None if a point is not
    accepted as a step (the caller then runs :func:`b_connect`, whose verdict and reason
    stand).
    """
    a_start = np.asarray(a_start, dtype=float)
    a_goal = np.asarray(a_goal, dtype=float)
    if tips is None:
        st, T, _ = rod.tip_and_jacobian(np.stack([a_start, a_goal]))
        if not st[0] or not st[1]:
            return None
    else:
        T = np.asarray(tips, dtype=float)
    arrived = bool(screen.connected)
    if len(screen.s) < 2:
        return None
    ev = TipMap(rod, TIP_JACOBIAN_RTOL)(a_start)
    if ev is None:
        return None
    _, _, _, beta, xi = b_line(T[0], T[1])
    S = np.asarray(screen.s, dtype=float)
    P = np.asarray(screen.alpha, dtype=float)[1:]
    targets = [beta(x) for x in S[1:]]
    C, conv, Jc = _correct_batch(rod, TIP_JACOBIAN_RTOL, P, targets, NEWTON_TOL,
                                 coarse_first=False)
    if not conv.all():
        return None
    prev = np.vstack([a_start[None, :], C[:-1]])
    step = np.linalg.norm(P - prev, axis=1)
    moved = np.linalg.norm(C - P, axis=1)
    if np.any(moved > 0.5 * step + 1e-9 * (1 + np.linalg.norm(prev, axis=1))):
        return None
    sign0 = np.sign(np.linalg.det(ev[1]))  # as b_connect's, from TipMap at a_start
    if np.any(np.sign(np.linalg.det(Jc)) != sign0):
        return None
    if arrived:
        scale = max(1.0, np.linalg.norm(a_goal))
        if np.linalg.norm(C[-1] - a_goal) / scale > B_GOAL_TOL:
            return None
        C[-1] = a_goal
        targets[-1] = T[1]
    A = np.vstack([a_start[None, :], C])
    B = np.stack([T[0], *targets])
    inner = C[:-1] if arrived else C  # inner[i] is alpha(S[i + 1]); the caller tests a_goal
    bad, why = len(inner), ""
    if check_batch is not None and len(inner):
        ok = np.asarray(check_batch(inner), dtype=bool)
        if not ok.all():
            bad, why = int(np.argmax(~ok)), "invalid"
    if bad:
        stable = rod.tip_and_jacobian(inner[:bad])[0]
        if not stable.all():
            bad, why = int(np.argmax(~stable)), "unstable"
    if bad < len(inner):
        return BConnection(False, S[:bad + 1], A[:bad + 1], B[:bad + 1],
                           f"{why} at s = {S[bad + 1]:.4g} (a point of alpha)",
                           (float(S[bad + 1]), A[bad + 1].copy()))
    if not arrived:
        return BConnection(False, S.copy(), A, B, f"screen: {screen.reason}")
    return BConnection(True, S.copy(), A, B, "connected")


def a_line(a_start, a_goal, n: int) -> np.ndarray:
    """n points of the straight line in the chart from a_start to a_goal, both included."""
    s = np.linspace(0.0, 1.0, int(n))[:, None]
    return np.asarray(a_start, float)[None, :] * (1 - s) + np.asarray(a_goal, float)[None, :] * s


def line_points(a_start, a_goal, resolution: float) -> np.ndarray:
    """The tested points of the straight line in the chart (the A-connection): a_start +
    (j / n) (a_goal - a_start), j = 0..n, n = max(1, ceil(|a_goal - a_start| / resolution)),
    so consecutive points are at most ``resolution`` apart; (n + 1, 6), both ends included.
    Every test of a straight line in A (the planner's motion validator, the experiment, the
    configs) tests these points."""
    a_start = np.asarray(a_start, float)
    a_goal = np.asarray(a_goal, float)
    n = max(1, math.ceil(float(np.linalg.norm(a_goal - a_start)) / resolution))
    return a_line(a_start, a_goal, n + 1)


def line_valid(check, a_start, a_goal, resolution: float, *, ends: bool = True,
               chunk: int | None = None) -> bool:
    """Is the straight line from a_start to a_goal valid (A-connected) at the points of
    :func:`line_points`?

    check: (k, 6) -> ok (k,). ends False leaves out the two end points (known to be valid).
    chunk: test the points in order, ``chunk`` at a time, stopping at the first invalid one
    (None: all in one batch).
    """
    P = line_points(a_start, a_goal, resolution)
    if not ends:
        P = P[1:-1]
    if chunk is None:
        return bool(np.all(check(P)))
    for i in range(0, len(P), chunk):
        if not np.all(check(P[i:i + chunk])):
            return False
    return True


def a_connected(check_batch, a_start, a_goal, resolution: float) -> bool:
    """Is the straight line valid at points no farther apart than ``resolution`` in the chart
    (:func:`line_valid`, both ends included)?

    check_batch: (k, 6) -> (ok (k,), tips), e.g. ``FreeConf.check_batch``.
    """
    return line_valid(lambda P: check_batch(P)[0], a_start, a_goal, resolution)
