"""Equilibria with a given gripper pose, fast: a map of the tip map's fibres, then Newton.

The tip map a -> b = tip(a) is a local diffeomorphism on the stable set (paper Theorem 8), and a
pose b has several stable preimages (paper Figs. 1, 3 and 8). The search here has two parts:

1. **The map** (:func:`tip_map`, built once per rod and box, cached in memory): stable points
   drawn uniformly from the box with their tips. It samples every sheet of the tip map over the
   box, so for any pose b the samples whose tips are nearest to b (by :func:`pose_distance`)
   lie near b's preimages, on every sheet that reaches b.
2. **Newton on the tip** from those samples, nearest first: Levenberg-Marquardt on the body
   residual r(a) = vee(log(b^-1 tip(a))) = (rotation vector of R_E, p_E), E = b^-1 tip(a),
   with dr = diag(Jr^-1, R_E) J(1) da, J(1) the body Jacobian of the tip (Theorem 8; column
   j = vee(tip^-1 d tip / d a_j)). The iteration uses G = diag(I, R_E) J(1), exact at the
   solution, so the last steps converge quadratically; steps are damped (Marquardt's scaling)
   and accepted only if the residual falls and det J(1) > 0 at the new point (true at every
   stable point: Theorem 7's det J(t) keeps its sign near t = 0 on (0, 1]), so a run does not
   leave its start's sheet of the stable set across the boundary det J(1) = 0. The iterates
   get no stability verdict (its conjugate-point count is two thirds of an evaluation's
   cost); the converged, distinct answers get the full one. Far from the solution J and the
   tip come from a looser integration (``COARSE_RTOL``), the last steps from the accurate one.
   The starts are the map's samples with their tips and J(1), run side by side; runs that
   head for an answer already found, or for the same point as another run, are dropped.

Each answer is checked by the kernel's verdict (Theorem 7, full count at ``FINE_RTOL``) and
then by ``Rod.equilibrium`` (at the accurate tolerance, on the caller's rod) and ``Rod.tip``
(|r| <= ``TIP_TOL``). A tip farther from the base than the rod's length (or exactly as far:
only the straight rod, outside the chart) is refused at once.

Only the public methods of :class:`rodplan.Rod` are used.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError
from .lie import body_residual
from .mechanics.equilibria_at_tip import rigid_pose
from .tolerances import MERGE_TOL, TIP_TOL

__all__ = ["MERGE_TOL", "TIP_TOL", "TipMap", "UnreachableError", "body_residual", "check_pose",
           "default_box", "equilibria_at", "iter_equilibria", "pose_distance", "tip_map"]
#: stable samples in the map
MAP_SIZE = 3000
#: Newton runs per query (starts taken from the map, nearest tips first)
MAX_STARTS = 96
#: map samples nearest to the pose that are ordered by their first Newton step
CANDIDATES = 300
MAX_ITER = 30
#: runs side by side at most, and how close (in the chart, in units of the box's half widths)
#: two runs, or a run and an answer, are taken to head for the same answer
MAX_WIDTH = 32
PRUNE_RADIUS = 1e-3
#: a run is given up when after ``age`` steps its residual is still above ``ratio`` times
#: the one it started with
STALLED = ((6, 0.5), (12, 0.05))
#: integration tolerance of J(1) and the tip far from the solution, and where to switch
COARSE_RTOL = 1e-6
FINE_RTOL = 1e-10
SWITCH_RESIDUAL = 1e-4
#: the seed of the map's samples (the map is a cache: the same for every caller)
MAP_SEED = 20140101
#: changes when the map's contents would change (so an old cached map is not used)
MAP_VERSION = 2

_MAPS: dict[tuple, TipMap] = {}
_UNIT_RODS: dict[tuple, object] = {}


class UnreachableError(InvalidInputError):
    """The asked tip pose cannot be the tip of the rod (farther than its length)."""


@dataclass(frozen=True)
class TipMap:
    """Stable chart points ``A`` (n, 6) of a box, their tips ``tips`` (n, 4, 4) and body
    Jacobians ``jacobians`` J(1) (n, 6, 6)."""

    A: np.ndarray
    tips: np.ndarray
    jacobians: np.ndarray
    box: np.ndarray
    drawn: int
    build_s: float


def default_box(rod) -> np.ndarray:
    """(6,) half widths of the paper's box |m| <= 2 pi, |f| <= 100 (unit rod, unit stiffness)
    in the rod's own units: the maps c -> k c with a -> k a, and L -> lambda L with (m, f) ->
    (m / lambda, f / lambda^2), are exact (the same shapes, scaled), so with k = max(c) the box
    is moment_max = 2 pi k / L, force_max = 100 k / L^2 (exact for c = k (1, 1, 1); for other
    ratios the largest, bending, stiffness sets the scale). Problems that leave ``sampling``
    out sample this box."""
    from .mechanics.equilibria_at_tip import default_box as _box

    return _box(rod)


def normalised_rod(rod):
    """The rod of stiffness c / max(c), radius 0 and length 1 (the maps are built for it); a
    rod with weight keeps its load scaled alike, w L^3 / max(c), in its base frame."""
    from .mechanics import Rod

    key = tuple((rod.stiffness / np.max(rod.stiffness)).tolist())
    load = rod.load * rod.length**3 / float(np.max(rod.stiffness))
    w = float(np.linalg.norm(load))
    if w > 0.0:
        key = (key, tuple(load.tolist()))
    r = _UNIT_RODS.get(key)
    if r is None:
        r = _UNIT_RODS[key] = (Rod(key, 0.0, 1.0) if w == 0.0
                               else Rod(key[0], 0.0, 1.0, weight=w, gravity=load / w))
    return r


def _map_key(rod, box) -> tuple:
    key = (tuple(rod.stiffness.tolist()), float(rod.length), tuple(np.round(box, 12).tolist()))
    return key if rod.weightless else (*key, tuple(rod.load.tolist()))


def tip_map(rod, box=None, size: int = MAP_SIZE) -> TipMap:
    """The map of ``size`` stable samples of ``box`` (default :func:`default_box`), built once
    and kept in memory, and on disk in :func:`cache_dir` (a cache: deleting it costs only
    the time to build the map again)."""
    box = default_box(rod) if box is None else np.asarray(box, dtype=float)
    key = (*_map_key(rod, box), int(size), MAP_SEED, MAP_VERSION)
    m = _MAPS.get(key)
    if m is not None:
        return m
    digest = hashlib.sha256(repr(key).encode()).hexdigest()[:20]
    folder = cache_dir()
    path = os.path.join(folder, f"tipmap-{digest}.npz") if folder else None
    if path and os.path.exists(path):
        try:
            with np.load(path) as z:
                m = TipMap(A=z["A"], tips=z["tips"], jacobians=z["J"], box=box,
                           drawn=int(z["drawn"]), build_s=float(z["build_s"]))
        except (OSError, KeyError, ValueError):
            m = None
    if m is None:
        m = build_map(rod, box, size, np.random.default_rng(MAP_SEED))
        if path:
            try:
                os.makedirs(folder, exist_ok=True)
                fd, tmp = tempfile.mkstemp(dir=folder, suffix=".npz")
                with os.fdopen(fd, "wb") as fh:
                    np.savez(fh, A=m.A, tips=m.tips, J=m.jacobians, drawn=m.drawn,
                             build_s=m.build_s)
                os.replace(tmp, path)
            except OSError:
                pass
    _MAPS[key] = m
    return m


def cache_dir() -> str | None:
    """Where maps are kept: $RODPLAN_CACHE, else $XDG_CACHE_HOME/rodplan or ~/.cache/rodplan;
    RODPLAN_CACHE set to the empty string keeps them in memory only."""
    env = os.environ.get("RODPLAN_CACHE")
    if env is not None:
        return env or None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "rodplan")


def _uniform_stable(rod, box, rng, n: int) -> tuple[np.ndarray, int]:
    """n stable points drawn uniformly from the box by rejection, and how many were drawn."""
    found, k, drawn = [], 0, 0
    while k < n:
        A = rng.uniform(-box, box, size=(8192, 6))
        drawn += len(A)
        S = A[rod.is_stable(A)]
        found.append(S)
        k += len(S)
        if drawn >= 400_000 and k == 0:
            raise InvalidInputError(f"no stable point among {drawn} samples of the box "
                                    f"{box.tolist()}: the box does not fit the rod")
    return np.vstack(found)[:n], drawn


def build_map(rod, box, size: int, rng: np.random.Generator) -> TipMap:
    """``size`` stable points drawn uniformly from ``box`` (rejection), their tips and J(1).

    (Random walks from uniform seeds cost fewer verdicts per sample, but their correlated
    samples found fewer equilibria: 10 of the 11 that a 100x longer search found on four
    poses, against all of them from the independent samples.)
    """
    t0 = time.perf_counter()
    A, drawn = _uniform_stable(rod, box, rng, size)
    stable, T, J = rod.tip_and_jacobian(A, rtol=COARSE_RTOL)
    return TipMap(A=A[stable], tips=T[stable], jacobians=J[stable], box=box, drawn=drawn,
                  build_s=time.perf_counter() - t0)


def pose_distance(b1, b2, length: float = 1.0) -> np.ndarray | float:
    """Distance between gripper poses: sqrt(|p1 - p2|^2 / length^2 + theta^2), theta the angle
    of R1^T R2 [rad]. Broadcasts over leading axes of (..., 4, 4) poses."""
    b1, b2 = np.asarray(b1, dtype=float), np.asarray(b2, dtype=float)
    dp = np.linalg.norm(b1[..., :3, 3] - b2[..., :3, 3], axis=-1) / length
    Rr = np.swapaxes(b1[..., :3, :3], -1, -2) @ b2[..., :3, :3]
    # theta = atan2(sin, cos), both from R1^T R2: exact near 0 (arccos of the trace is not)
    s = 0.5 * np.linalg.norm(np.stack([Rr[..., 2, 1] - Rr[..., 1, 2], Rr[..., 0, 2]
                                       - Rr[..., 2, 0], Rr[..., 1, 0] - Rr[..., 0, 1]],
                                      axis=-1), axis=-1)
    c = 0.5 * (np.trace(Rr, axis1=-2, axis2=-1) - 1.0)
    theta = np.arctan2(s, c)
    d = np.sqrt(dp**2 + theta**2)
    return float(d) if np.ndim(d) == 0 else d


def check_pose(rod, tip) -> np.ndarray:
    """The (4, 4) pose as a float array; InvalidInputError if it is not a rigid transform,
    UnreachableError if its position is not nearer to the base than the rod is long."""
    b = rigid_pose(tip)
    d = float(np.linalg.norm(b[:3, 3]))
    if d >= rod.length:
        raise UnreachableError(
            f"the gripper position is {d:.6g} from the base gripper, not less than the rod's "
            f"length {rod.length:g}: no equilibrium reaches it")
    return b


def newton_steps(target: np.ndarray, A, tips, jacobians) -> np.ndarray:
    """(k, 6) Gauss-Newton steps da = -G^-1 r at points A with the given tips and J(1)."""
    r = body_residual(target, tips)
    RE = np.einsum("ij,kjl->kil", target[:3, :3].T, tips[:, :3, :3])
    G = jacobians.copy()
    G[:, 3:, :] = np.einsum("kij,kjl->kil", RE, jacobians[:, 3:, :])
    return -np.linalg.solve(G, r[:, :, None])[:, :, 0]


def start_order(m: TipMap, target: np.ndarray, length: float) -> np.ndarray:
    """Indices of the map's samples in the order they are tried: the ``CANDIDATES`` nearest
    to the pose (:func:`pose_distance`) by the length of their first Newton step (in units of
    the box's half widths), then the rest by pose distance."""
    order = np.argsort(pose_distance(m.tips, target[None], length))
    near = order[:CANDIDATES]
    step = newton_steps(target, m.A[near], m.tips[near], m.jacobians[near])
    return np.concatenate([near[np.argsort(np.linalg.norm(step / m.box, axis=1))],
                           order[CANDIDATES:]])


def _is_new(a, found, tol=MERGE_TOL) -> bool:
    return not any(np.linalg.norm(a - f) <= tol * max(1.0, float(np.linalg.norm(f)))
                   for f in found)


class _Runs:
    """Levenberg-Marquardt runs on r(a) = 0 side by side (module docstring), as parallel arrays;
    runs are added with :meth:`add`, advanced together by :meth:`step`."""

    def __init__(self, rod, target: np.ndarray):
        self.rod, self.target = rod, target
        self.A = np.zeros((0, 6))
        self.T = np.zeros((0, 4, 4))
        self.J = np.zeros((0, 6, 6))
        self.r = np.zeros((0, 6))
        self.err = np.zeros(0)
        self.lam = np.zeros(0)
        self.fine = np.zeros(0, bool)
        self.age = np.zeros(0, int)
        self.err0 = np.zeros(0)
        self.src = np.zeros(0, int)
        self.evaluations = 0
        self.fine_evaluations = 0
        self.verdicts = 0

    def __len__(self) -> int:
        return len(self.A)

    def _eval(self, A: np.ndarray, fine: np.ndarray):
        """Tips and J(1) without the stability verdict (its conjugate-point count is most of
        the cost); ok where integrated, in the chart and det J(1) > 0. Every stable point has
        det J(1) > 0 (Theorem 7: det J(t) keeps the sign it has near t = 0 on (0, 1]; 3000 of
        3000 map samples), about half of the unstable ones do not; a run that stays there
        stays on its sheet unless it crosses the stable set's boundary twice in one step. The
        answers get the full verdict (:meth:`verified`)."""
        k = len(A)
        st = np.zeros(k, bool)
        T = np.full((k, 4, 4), np.nan)
        J = np.full((k, 6, 6), np.nan)
        for flag in (False, True):
            sel = fine == flag
            if np.any(sel):
                s_, T_, J_ = self.rod.tip_and_jacobian(A[sel], rtol=FINE_RTOL if flag
                                                       else COARSE_RTOL, verdict=False)
                st[sel], T[sel], J[sel] = s_, T_, J_
        if np.any(st):
            st[st] = np.linalg.det(J[st]) > 0.0
        self.evaluations += k
        self.fine_evaluations += int(np.sum(fine))
        r = np.full((k, 6), np.inf)
        if np.any(st):
            r[st] = body_residual(self.target, T[st])
        return st, T, J, r, np.linalg.norm(r, axis=1)

    def _keep(self, keep: np.ndarray) -> None:
        for name in ("A", "T", "J", "r", "err", "lam", "fine", "age", "err0", "src"):
            setattr(self, name, getattr(self, name)[keep])

    def _append(self, A, T, J, r, err, fine, src) -> None:
        k = len(A)
        self.src = np.concatenate([self.src, src])
        self.A = np.vstack([self.A, A])
        self.T = np.concatenate([self.T, T])
        self.J = np.concatenate([self.J, J])
        self.r = np.vstack([self.r, r])
        self.err = np.concatenate([self.err, err])
        self.lam = np.concatenate([self.lam, np.full(k, 1e-3)])
        self.fine = np.concatenate([self.fine, fine])
        self.age = np.concatenate([self.age, np.zeros(k, int)])
        self.err0 = np.concatenate([self.err0, err])

    def add(self, A0: np.ndarray, src: np.ndarray, T=None, J=None) -> None:
        """Start runs from the rows of A0 (numbered ``src``; those not stable are dropped),
        with their tips T and J(1) at ``COARSE_RTOL`` if known (the map's)."""
        A0 = np.asarray(A0, dtype=float).reshape(-1, 6)
        fine = np.zeros(len(A0), bool)
        if T is None:
            st, T, J, r, err = self._eval(A0, fine)
        else:
            st = np.ones(len(A0), bool)
            r = body_residual(self.target, T)
            err = np.linalg.norm(r, axis=1)
        self._append(A0[st], T[st], J[st], r[st], err[st], fine[st], src[st])

    def step(self) -> None:
        """One damped Gauss-Newton step of every run not yet converged; runs close enough
        move to the accurate integration first (their residual evaluated again)."""
        switch = ~self.fine & (self.err < SWITCH_RESIDUAL)
        if np.any(switch):
            idx = np.flatnonzero(switch)
            st, T, J, r, err = self._eval(self.A[idx], np.ones(len(idx), bool))
            self.fine[idx] = True
            self.T[idx], self.J[idx], self.r[idx], self.err[idx] = T, J, r, err
            self.lam[idx] = np.minimum(self.lam[idx], 1e-6)
        idx = np.flatnonzero(~self.converged & np.isfinite(self.err))
        if len(idx) == 0:
            return
        self.age[idx] += 1
        RE = np.einsum("ij,kjl->kil", self.target[:3, :3].T, self.T[idx, :3, :3])
        G = self.J[idx].copy()
        G[:, 3:, :] = np.einsum("kij,kjl->kil", RE, self.J[idx, 3:, :])
        H = np.einsum("kji,kjl->kil", G, G)
        g = np.einsum("kji,kj->ki", G, self.r[idx])
        D = np.einsum("kii->ki", H)
        M = H + (self.lam[idx, None] * D)[:, :, None] * np.eye(6)[None]
        step = np.zeros((len(idx), 6))
        ok = np.isfinite(M).all(axis=(1, 2)) & (np.abs(np.linalg.det(M)) > 0)
        if np.any(ok):
            step[ok] = -np.linalg.solve(M[ok], g[ok, :, None])[:, :, 0]
        trial = self.A[idx] + step
        st, T, J, r, err = self._eval(trial, self.fine[idx])
        better = ok & st & (err < self.err[idx])
        good, bad = idx[better], idx[~better]
        self.A[good], self.T[good], self.J[good] = trial[better], T[better], J[better]
        self.r[good], self.err[good] = r[better], err[better]
        self.lam[good] = np.maximum(self.lam[good] / 5.0, 1e-12)
        self.lam[bad] *= 8.0

    @property
    def converged(self) -> np.ndarray:
        return self.fine & (self.err <= TIP_TOL * 1e-2)

    def prune(self, found: list[np.ndarray], scale: np.ndarray) -> None:
        """Drop runs that failed (damping too large, too old) and runs heading for an answer
        already found or for the same point as a run with a smaller residual (closer than
        ``PRUNE_RADIUS`` in the chart scaled by ``scale``)."""
        keep = np.isfinite(self.err) & (self.lam < 1e8) & (self.age <= MAX_ITER)
        for age, ratio in STALLED:
            keep &= ~((self.age >= age) & (self.err > ratio * self.err0))
        keep |= self.converged
        X = self.A / scale
        if found:
            F = np.array(found) / scale
            near = (np.linalg.norm(X[:, None] - F[None], axis=2) < PRUNE_RADIUS).any(axis=1)
            keep &= ~near | self.converged
        close = np.sum((X[:, None] - X[None]) ** 2, axis=2) < PRUNE_RADIUS**2
        np.fill_diagonal(close, False)
        if close.any():  # (seldom: then the run with the smaller residual goes on)
            conv = self.converged
            kept = np.zeros(len(X), bool)
            for i in np.argsort(self.err):
                if keep[i] and not conv[i] and (close[i] & kept).any():
                    keep[i] = False
                kept[i] = keep[i]
        if not keep.all():
            self._keep(keep)

    def pop_converged(self) -> tuple[np.ndarray, np.ndarray]:
        """The converged runs' points and start numbers, taken out."""
        c = self.converged
        out, src = self.A[c].copy(), self.src[c].copy()
        self._keep(~c)
        return out, src

    def verified(self, A: np.ndarray) -> np.ndarray:
        """(k,) bool: the rows of A (k, 6) that are stable (Theorem 7 at ``FINE_RTOL``, the
        kernel's verdict with the full count) with |r| <= TIP_TOL at that tolerance."""
        st, T, _ = self.rod.tip_and_jacobian(A, rtol=FINE_RTOL)
        self.verdicts += len(A)
        if np.any(st):
            st[st] = np.linalg.norm(body_residual(self.target, T[st]), axis=1) <= TIP_TOL
        return st


def iter_equilibria(rod, tip, *, box=None, starts: int = MAX_STARTS, random_starts: int = 0,
                    rng=None, time_limit=None, map_size: int = MAP_SIZE,
                    stats: dict | None = None) -> Iterator[np.ndarray]:
    """Yield distinct stable equilibria (a (6,)) with tip pose ``tip`` as they are found.

    Starts: the ``starts`` map samples nearest to the pose (:func:`start_order`), then
    ``random_starts`` stable points drawn uniformly from the box with ``rng``. Runs go side by
    side, their number growing from 1 (so that the first answer comes soon) to ``MAX_WIDTH``.
    Stops when every start has been run, or after ``time_limit`` seconds. Each answer is
    stable (Theorem 7 at the accurate tolerance, the kernel's verdict) and has |r| <= TIP_TOL
    at that tolerance.
    """
    b = check_pose(rod, tip)
    t_end = None if time_limit is None else time.perf_counter() + float(time_limit)
    # the search runs on the normalised rod (stiffness c / max(c), length 1), whose chart
    # points are a_n = to_unit(a) / max(c) and whose tips are b's with positions / length
    # (exact scalings, rod.py's module docstring): one map serves every length and scale
    k = float(np.max(rod.stiffness))
    unit = normalised_rod(rod)
    box = default_box(rod) if box is None else np.asarray(box, dtype=float)
    box_n = rod.to_unit(box[None])[0] / k
    b_n = b.copy()
    b_n[:3, 3] /= rod.length
    m = tip_map(unit, box_n, map_size)
    order = start_order(m, b_n, 1.0)[:starts]
    # the starts: map samples (with their tips and J(1)), then random stable points
    S, ST, SJ = m.A[order], m.tips[order], m.jacobians[order]
    if random_starts > 0 and rng is None:
        rng = np.random.default_rng()
    runs = _Runs(unit, b_n)
    found: list[np.ndarray] = []
    found_from: list[int] = []  # the number of the start each answer came from
    rejected: list[np.ndarray] = []  # converged, but unstable (or off the tip) by the verdict
    i, it, drawn = 0, 0, 0
    try:
        while True:
            if t_end is not None and time.perf_counter() >= t_end:
                return
            width = MAX_WIDTH if found else min(MAX_WIDTH, 2 ** (it // 3))
            if i >= len(S) and drawn < random_starts and len(runs) < width:
                X = rng.uniform(-m.box, m.box, size=(4096, 6))
                X = X[unit.is_stable(X)][: random_starts - drawn]
                drawn += len(X)  # (stable points drawn: the random starts)
                S, ST, SJ = np.vstack([S, X]), None, None
                continue
            if len(runs) < width and i < len(S):
                n = min(width - len(runs), len(S) - i)
                runs.add(S[i:i + n], np.arange(i, i + n),
                         *((ST[i:i + n], SJ[i:i + n]) if ST is not None and i + n <= len(ST)
                           else (None, None)))
                i += n
            if not len(runs):
                return
            runs.step()
            it += 1
            C, src = runs.pop_converged()
            new = [j for j in range(len(C)) if _is_new(C[j], found + rejected)]
            if new:
                ok = runs.verified(C[new])
                for j, o in zip(new, ok, strict=True):
                    if not o:
                        rejected.append(C[j])
                    elif _is_new(C[j], found):
                        found.append(C[j])
                        found_from.append(int(src[j]))
                        yield rod.from_unit(C[j][None] * k)[0]
            runs.prune(found + rejected, m.box)
    finally:
        if stats is not None:
            stats.update(evaluations=runs.evaluations, fine_evaluations=runs.fine_evaluations,
                         verdicts=runs.verdicts, iterations=it, random_starts=drawn,
                         found_from=found_from)


def equilibria_at(rod, tip, count: int = 8, rng=None, box=None, *, starts: int = MAX_STARTS,
                  random_starts: int | None = None, time_limit=None,
                  map_size: int = MAP_SIZE) -> np.ndarray:
    """Distinct stable equilibria of ``rod`` whose tip pose is ``tip`` (4, 4): (k, 6), k <= count,
    sorted by elastic energy, each confirmed by ``Rod.equilibrium`` (Theorem 7, full count at
    the accurate tolerance) and ``Rod.tip`` (|r| <= TIP_TOL). Arguments as
    :func:`iter_equilibria`; with ``rng`` and no ``random_starts``, ``starts`` random starts
    are added to the map's."""
    count = int(count)
    if count < 1:
        raise InvalidInputError(f"`count` must be >= 1, got {count}")
    b = check_pose(rod, tip)
    if random_starts is None:
        random_starts = starts if rng is not None else 0
    F, E = [], []
    for a in iter_equilibria(rod, b, box=box, starts=starts, random_starts=random_starts,
                             rng=rng, time_limit=time_limit, map_size=map_size):
        eq = rod.equilibrium(a, n=2)  # the final word
        if eq.stable and np.linalg.norm(body_residual(b, eq.tip[None])[0]) <= TIP_TOL:
            F.append(a)
            E.append(eq.energy)
    if not F:
        return np.zeros((0, 6))
    return np.array(F)[np.argsort(E, kind="stable")][:count]
