"""Motions between chart points as the planner checks them: FREECONF with the books kept
(:class:`Checker`), and the two local connections of paper section 5.5 as one table of
strategies (:data:`LOCAL_CONNECTIONS`, each with the same methods). Nothing here touches
OMPL; :mod:`rodplan.planning` wraps these in OMPL's classes.

* A (:class:`StraightLineInA`): a and a' are A-connected when the straight line
  a + t (a' - a), t in [0, 1], stays valid; it is tested at the points t = j / n, j = 1..n,
  n = ceil(|a' - a| / resolution) (``connect.line_points``), so consecutive tested points are
  at most ``resolution`` apart in the chart (a itself is assumed valid, as OMPL does). The
  points of a segment go to FREECONF in batches: first every ``stride``-th point (and a'),
  then the rest, so that a segment that fails somewhere usually fails on the first, cheaper
  batch. Motion points skip the verdict's screening pass while recent motions were mostly
  valid (``MOTION_SCREEN_BELOW``): the verdicts are the same, only the cost differs. With a
  last valid point asked for, the first invalid point t_j is found and the motion reports
  t = (j - 1) / n and the state there, as OMPL's DiscreteMotionValidator does.
* B (:class:`StraightLineInB`): a and a' are B-connected when the rod, following the gripper
  along the straight line in B from tip(a) to tip(a'), stays valid and arrives at a'
  (:func:`rodplan.connect.b_connect`), held to the same resolution as an A-connection
  (:func:`b_edge`): a' itself must be valid (tested first, or last when the last valid point
  is asked for); ``b_connect`` tests FREECONF at every continuation point it accepts; points
  of alpha are inserted between its points (:func:`refine`: in batches by
  ``connect.fill_alpha``, Hermite predictors corrected together onto tip = beta(s); in a gap
  they leave, the Euler predictor with J(1) and Newton's corrector from its left point) until
  consecutive points are at most ``resolution`` apart, and the inserted points are tested in
  one batch (an edge that does not connect is not refined unless its last valid point is
  asked for). Edges longer than ``B_MAX_EDGE`` resolutions are not tried. The edge's
  points are the dense path of the edge: every one of them was tested, and
  tip(alpha(s)) = beta(s) holds at each to Newton's tolerance (1e-10). The last valid point is
  the last valid point of alpha before the first failure, with its s; the motion from a to it
  is B-connected. Only vertex-to-vertex simplifications keep a path a chain of B-edges
  (``interpolating_shortcuts`` False). The planner's motion check asks only for the verdict
  (and the last valid point): it screens the pair with a loose continuation first, polishes
  the screen's points, and corrects the inserted points loosely (``b_edge``'s verdict_only);
  the edges of the path returned are made again in full.

Default resolution. ``DEFAULT_RESOLUTION`` (``rodplan.connect.A_RESOLUTION``, shared with the
A-connection experiment; in chart units of the paper's rod, c = (1, 1, 1), length 1) was
chosen with scripts/bench_resolution.py: segments between valid samples of the paper's box
(|m| <= 2 pi, |f| <= 100, radius 0.01 with self-collision) were checked at a reference
resolution of 0.05 and, on subsets of those points, at coarser ones; a coarser check
"misses" when it passes a segment on which the reference finds an invalid point. Two runs
(seed 0: 400 segments of lengths up to 60; seed 1: 1500 up to 80) gave 101 rejected
segments; checks at 0.1, 0.25 and 0.5 missed none of them, at 1.0 one (1 %), at 2.0 four
(4 %), at 4.0 thirteen (13 %). The shortest invalid stretch found was 0.65 chart units long
(5th percentile 1.1 to 1.3, median 6 to 10), so 0.5 is the coarsest of these resolutions that
missed nothing; a stretch shorter than 0.5 can still be missed, rarely.
For other rods the default is scaled by the unit conversion of the force coordinates,
``min(c) / length**2`` (rod.py: f_unit = L^2 f, and the strain is f / c), since the force
coordinates dominate distances in the chart.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import checks
from .connect import (
    A_RESOLUTION,
    b_connect,
    b_line,
    b_polish,
    b_screen,
    fill_alpha,
    line_points,
    newton_tip,
)
from .connect import default_resolution as default_resolution
from .errors import InvalidInputError
from .freeconf import FreeConf
from .mechanics import Rod
from .tolerances import B_SCREEN_RTOL, B_SCREEN_TOL, NEWTON_TOL, TIP_JACOBIAN_RTOL

#: the motion-check resolution of the paper's rod (module docstring)
DEFAULT_RESOLUTION = A_RESOLUTION
#: The verdict's screening pass (Rod.shapes) settles an unstable point of the paper's box in
#: about a quarter of the time of the full count alone (21 vs 79 us) and costs a stable point
#: about 30 % more (81 vs 62 us), so it pays below a valid share of about 0.75. The points of a
#: motion skip it while the valid share of recent motion points (a moving average, weight
#: MOTION_EMA per batch) is at least MOTION_SCREEN_BELOW: motions between valid states (PRM's
#: roadmap edges) are mostly valid, motions towards unchecked samples (RRT's) mostly not.
MOTION_SCREEN_BELOW = 0.75
MOTION_EMA = 0.1
#: every stride-th point of a segment is checked in the first batch
DEFAULT_STRIDE = 4


class Checker:
    """FreeConf with the books kept: counts, time spent, and the first exception raised.

    Args:
        freeconf: the FREECONF of the problem.
        resolution: largest chart distance between tested points of a segment (> 0).
        stride: the first batch of a segment holds every stride-th point (>= 1; 1 checks the
            whole segment in one batch).
        extra: None, or a further check of states and motions valid for FREECONF, with
            ``states(A) -> ok (k,)`` and ``motion(a0, P) -> bool`` (P the tested points);
            the arm's, ``rodplan.robot.check.RobotCheck``.
    """

    def __init__(self, freeconf: FreeConf, resolution: float, stride: int = DEFAULT_STRIDE,
                 extra=None):
        self.freeconf = freeconf
        self.resolution = checks.number(resolution, "`resolution`")
        self.stride = max(1, int(stride))
        self.extra = extra
        self.checks = 0
        self.batches = 0
        self.motions = 0
        self.valid_motions = 0
        self.seconds = 0.0
        #: moving average of the valid share of motion points (decides their screening)
        self.motion_valid_share = 1.0
        self.error: BaseException | None = None
        #: called once when a callback raises (plan() passes the termination condition's
        #: ``terminate``, so the planner stops without any Python in its termination test)
        self.on_error: Callable[[], None] | None = None
        #: called after every FREECONF batch (plan() reports progress from it)
        self.on_batch: Callable[[], None] | None = None

    def check(self, A: np.ndarray, screen: bool = True, extra: bool = True) -> np.ndarray:
        """FREECONF of (k, 6) points -> ok (k,), counted and timed (``screen``: see
        ``FreeConf.check_batch``; False for the points of a motion), then the extra check
        (``extra``: False for the points of a motion, which :meth:`motion` checks)."""
        t0 = time.perf_counter()
        ok, _ = self.freeconf.check_batch(A, screen=screen)
        if extra and self.extra is not None and ok.any():
            ok[ok] = self.extra.states(A[ok])
        self.seconds += time.perf_counter() - t0
        self.checks += len(A)
        self.batches += 1
        if self.on_batch is not None:
            self.on_batch()
        return ok

    def _check_motion_points(self, P: np.ndarray) -> np.ndarray:
        """FREECONF of points of a motion, screening or not by the recent valid share."""
        ok = self.check(P, screen=self.motion_valid_share < MOTION_SCREEN_BELOW, extra=False)
        if len(ok):
            self.motion_valid_share += MOTION_EMA * (float(ok.mean()) - self.motion_valid_share)
        return ok

    def fail(self, error: BaseException) -> None:
        """Record the first exception raised in a callback and tell the planner to stop."""
        if self.error is None:
            self.error = error
            if self.on_error is not None:
                self.on_error()

    def segment(self, a0: np.ndarray, a1: np.ndarray) -> np.ndarray:
        """The tested points a0 + t (a1 - a0), t = j / n, j = 1..n (a0 excluded): (n, 6)
        (``connect.line_points``)."""
        return line_points(a0, a1, self.resolution)[1:]

    def first_invalid(self, P: np.ndarray, need_first: bool) -> int:
        """Index of the first invalid row of P, or -1 if all are valid.

        need_first False: any invalid index (the first batch's, if it has one) will do.
        """
        n = len(P)
        if self.stride == 1 or n <= self.stride:
            ok = self._check_motion_points(P)
            bad = np.flatnonzero(~ok)
            return int(bad[0]) if len(bad) else -1
        in_coarse = np.zeros(n, dtype=bool)
        in_coarse[self.stride - 1::self.stride] = True
        in_coarse[n - 1] = True
        coarse = np.flatnonzero(in_coarse)
        ok = self._check_motion_points(P[coarse])
        bad = np.flatnonzero(~ok)
        if len(bad) and not need_first:
            return int(coarse[bad[0]])
        end = int(coarse[bad[0]]) if len(bad) else n  # rows >= end need no check
        rest = np.flatnonzero(~in_coarse[:end])
        if len(rest):
            ok_rest = self._check_motion_points(P[rest])
            bad_rest = np.flatnonzero(~ok_rest)
            if len(bad_rest):
                return int(rest[bad_rest[0]])
        return end if end < n else -1

    def motion(self, a0: np.ndarray, a1: np.ndarray, need_first: bool) -> tuple[bool, float]:
        """(valid, t_last): t_last is the parameter of the last valid tested point before the
        first invalid one (1.0 when the motion is valid)."""
        self.motions += 1
        P = self.segment(a0, a1)
        j = self.first_invalid(P, need_first)
        if j < 0 and self.extra is not None and not self.extra.motion(a0, P):
            return False, 0.0
        if j < 0:
            self.valid_motions += 1
            return True, 1.0
        return False, j / len(P)


def densify(checker: Checker, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (w, 6) -> (dense path (k, 6), is_waypoint (k,)) with the motion check's points."""
    rows = [W[:1]]
    flags = [np.ones(1, bool)]
    for a0, a1 in zip(W[:-1], W[1:], strict=True):
        P = checker.segment(a0, a1)
        P[-1] = a1  # exactly the vertex
        rows.append(P)
        f = np.zeros(len(P), bool)
        f[-1] = True
        flags.append(f)
    return np.vstack(rows), np.concatenate(flags)


#: smallest continuation step of the refinement (in s) before it gives up: a step is never
#: shorter, accepted or not (where the continuation stepped from one branch of alpha to
#: another, alpha from a gap's left point ends away from its right point, and steps of
#: 1/n of the s left would approach the right end forever: one B-edge of c = (1, 0.7, 1.6)
#: inserted 100,000 such points in 190 s of CPU before this bound)
REFINE_DS_MIN = 1e-7
#: most points the refinement inserts into one edge
REFINE_MAX_POINTS = 100_000


@dataclass(frozen=True)
class BEdge:
    """A B-connection attempt with its dense points.

    connected: B-connected (every point valid, alpha(1) = a1). s (m,): the continuation
    parameter of each point, from 0; alpha (m, 6): the points, alpha[0] = a0, and
    alpha[-1] = a1 exactly when connected; when not connected the points end at the last valid
    one (refined to the resolution only when the last valid point was asked for,
    ``need_last``; else the continuation's own points). reason: "connected" or why not.
    """

    connected: bool
    s: np.ndarray
    alpha: np.ndarray
    reason: str


def refine(rod: Rod, beta, xi, s: np.ndarray, alpha: np.ndarray, resolution: float, *,
           rtol: float = TIP_JACOBIAN_RTOL, tol: float = NEWTON_TOL):
    """Insert points of alpha until consecutive points are at most ``resolution`` apart.

    beta, xi: the straight line in B and its body velocity (``connect.b_line``); s, alpha: the
    continuation's points (stable, tip(alpha[k]) = beta(s[k])).

    First in batches (``connect.fill_alpha``: Hermite predictors corrected together, no
    verdict; the caller tests the inserted points with FREECONF). In a gap still longer than
    ``resolution`` after that, it steps from the left point with the Euler predictor and
    Newton's corrector (accepted as ``b_connect`` accepts a step), a step of 1/n of the
    interval left, n = ceil(gap / resolution), shortened while the point reached is farther
    than ``resolution`` from the last.

    rtol, tol: the batches' integration and corrector tolerances (``fill_alpha``; the default
    puts every point on alpha to Newton's tolerance, 1e-10); the stepping is at the default.

    Returns (s (n,), alpha (n, 6), inserted (n,) bool, error): error is "" or why the
    refinement stopped; the points then end at the last one reached.
    """
    s, alpha, fresh, J = fill_alpha(rod, beta, xi, s, alpha, resolution, rtol=rtol, tol=tol)
    if J is None:
        _, _, J = rod.tip_and_jacobian(alpha)
    out_s, out_a, inserted = [float(s[0])], [alpha[0].copy()], [False]
    budget = REFINE_MAX_POINTS

    def done(error: str = ""):
        return np.array(out_s), np.array(out_a), np.array(inserted), error

    for k in range(len(s) - 1):
        sl, al, Jl = float(s[k]), alpha[k], J[k]
        sr, ar = float(s[k + 1]), alpha[k + 1]
        while np.linalg.norm(ar - al) > resolution:
            budget -= 1
            if budget < 0:
                return done(f"more than {REFINE_MAX_POINTS} points needed near s = {sl:.4g}")
            n = math.ceil(float(np.linalg.norm(ar - al)) / resolution)  # >= 2
            ds = (sr - sl) / n
            if ds < REFINE_DS_MIN:  # alpha from the left point does not lead to the right one
                return done(f"refinement stalled at s = {sl:.4g}: alpha from s = {s[k]:.4g} "
                            f"ends {float(np.linalg.norm(ar - al)):.3g} from the point at "
                            f"s = {sr:.4g}")
            while True:
                try:
                    pred = al + ds * np.linalg.solve(Jl, xi(sl))
                except np.linalg.LinAlgError:
                    return done(f"J(1) singular at s = {sl:.4g}")
                am, conv, stable, _, Jm = newton_tip(rod, pred, beta(sl + ds))
                step = np.linalg.norm(pred - al)
                gap = float(np.linalg.norm(am - al))
                if conv and stable and (
                    np.linalg.norm(am - pred) <= 0.5 * step + 1e-9 * (1 + np.linalg.norm(al))
                ):
                    if gap <= resolution:
                        break
                    ds *= max(0.1, 0.9 * resolution / gap)  # alpha sped up: a shorter step
                else:
                    ds *= 0.5
                if ds < REFINE_DS_MIN:
                    return done(f"refinement stalled at s = {sl:.4g}")
            sl, al, Jl = sl + ds, am, Jm
            out_s.append(sl)
            out_a.append(al.copy())
            inserted.append(True)
        out_s.append(sr)
        out_a.append(ar.copy())
        inserted.append(bool(fresh[k + 1]))
    return done()


def b_edge(checker: Checker, rod: Rod, a0, a1, need_last: bool = False,
           verdict_only: bool = False) -> BEdge:
    """Try to B-connect a0 (valid) to a1 with every point tested (module docstring).

    need_last: the last valid point is wanted even when a1 is invalid (OMPL's lastValid), so
    a1 is tested at the end instead of first (an invalid a1 then costs a continuation).
    verdict_only (a planner's motion check): only ``connected`` is wanted, and with
    need_last the last valid point. The pair is screened first (``connect.b_screen``: the
    continuation at loose tolerances without verdicts; a pair it does not bring to a1 is not
    connected, and with need_last its points are polished, tested and refined as below, the
    last valid one of them reported); the screen's points
    are then corrected together to b_connect's tolerances and tested (``connect.b_polish``:
    one that is invalid or unstable is a point of alpha, and the pair is not connected), and
    where one of them is not accepted as a step ``b_connect`` decides as always; the points
    inserted between the continuation's are corrected only to ``B_SCREEN_TOL`` (integrations
    at ``B_SCREEN_RTOL``) before FREECONF tests them, and the points returned are the
    continuation's alone (each on alpha to 1e-10; with need_last they end at the last one
    before the first failure, followed by the last valid tested point, polished to 1e-10 and
    tested again). A path's edges are densified again in full (:func:`densify_b`).
    """
    a0 = np.asarray(a0, dtype=float)
    a1 = np.asarray(a1, dtype=float)
    s0, A0 = np.zeros(1), a0[None, :].copy()

    def valid(a) -> bool:
        return bool(checker.check(np.asarray(a)[None, :])[0])

    if not need_last and not valid(a1):
        return BEdge(False, s0, A0, "the end point is not valid")
    r = T = None
    if verdict_only:
        try:
            scr = b_screen(rod, a0, a1)
        except InvalidInputError as e:
            return BEdge(False, s0, A0, str(e))
        if not scr.connected and not need_last:
            return BEdge(False, s0, A0, f"screen: {scr.reason}")
        st, T, _ = rod.tip_and_jacobian(np.stack([a0, a1]))
        if st.all():  # else b_connect refuses them
            r = b_polish(rod, scr, a0, a1, checker.check, tips=T)
    try:
        if r is None:
            r = b_connect(rod, a0, a1, valid=valid)
    except InvalidInputError as e:  # an end point FREECONF accepts is unstable at rtol 1e-9
        return BEdge(False, s0, A0, str(e))
    if not r.connected and not need_last:  # nobody asks for its points
        return BEdge(False, r.s, r.alpha, r.reason)
    if T is None:
        _, T, _ = rod.tip_and_jacobian(np.stack([a0, a1]))
    _, _, _, beta, xi = b_line(T[0], T[1])
    tols = {"rtol": B_SCREEN_RTOL, "tol": B_SCREEN_TOL} if verdict_only else {}
    s_in, a_in = r.s, r.alpha
    if r.failed is not None:  # b_polish's failing point: the gap before it is refined too
        s_in, a_in = np.append(r.s, r.failed[0]), np.vstack([r.alpha, r.failed[1]])
    s, A, fresh, error = refine(rod, beta, xi, s_in, a_in, checker.resolution, **tols)

    def edge(ok: bool, m: int, why: str) -> BEdge:
        """The edge with the dense points s[:m], A[:m]; with verdict_only the inserted points
        are on alpha only to B_SCREEN_TOL, and the continuation's points up to s[m - 1]
        stand for them (each on alpha to 1e-10), and with need_last the last valid point
        s[m - 1], if inserted, polished to 1e-10 (``newton_tip``) and tested again."""
        if not verdict_only:
            return BEdge(ok, s[:m], A[:m], why)
        keep = r.s <= s[m - 1]
        s_out, a_out = r.s[keep], r.alpha[keep]
        if need_last and not ok and fresh[m - 1]:
            a, conv, stable, _, _ = newton_tip(rod, A[m - 1], beta(s[m - 1]))
            if conv and stable and checker.check(a[None, :])[0]:
                s_out, a_out = np.append(s_out, s[m - 1]), np.vstack([a_out, a])
        return BEdge(ok, s_out, a_out, why)

    idx = np.flatnonzero(fresh)
    if len(idx):
        ok = checker._check_motion_points(A[idx])
        if not ok.all():
            j = int(idx[np.argmax(~ok)])
            return edge(False, j, f"invalid at s = {s[j]:.4g} (between the continuation's "
                                  "points)")
    if error:
        return edge(False, len(s), error)
    if r.failed is not None:  # the first failure is the gap's end
        return edge(False, len(s) - 1, r.reason)
    if r.connected and need_last and not valid(a1):  # alpha(1) was valid, a1 itself is not
        return edge(False, len(s) - 1, "the end point is not valid")
    return edge(r.connected, len(s), r.reason)


def densify_b(checker: Checker, rod: Rod, W: np.ndarray):
    """Vertices (w, 6) -> (dense path (k, 6), is_waypoint (k,), message): each edge's points
    from :func:`b_edge`; message is "" or why an edge is not B-connected (then the arrays hold
    the path up to that edge)."""
    rows = [W[:1]]
    flags = [np.ones(1, bool)]
    for i, (a0, a1) in enumerate(zip(W[:-1], W[1:], strict=True)):
        e = b_edge(checker, rod, a0, a1)
        if not e.connected:
            return (np.vstack(rows), np.concatenate(flags),
                    f"edge {i + 1} of {len(W) - 1} is not B-connected ({e.reason})")
        rows.append(e.alpha[1:])
        f = np.zeros(len(e.alpha) - 1, bool)
        f[-1] = True
        flags.append(f)
    return np.vstack(rows), np.concatenate(flags), ""


class StraightLineInA:
    """Local connection A: the straight line in the chart (module docstring)."""

    name = "A"
    #: OMPL's shortcuts that place new vertices on a segment keep the path valid
    interpolating_shortcuts = True

    def check_motion(self, checker: Checker, rod: Rod, a0, a1, need_last: bool):
        """(valid, last valid state or None, its parameter t in [0, 1])."""
        ok, t = checker.motion(a0, a1, need_first=need_last)
        return ok, (None if ok else a0 + t * (a1 - a0)), t

    def densify(self, checker: Checker, rod: Rod, W: np.ndarray):
        """Vertices (w, 6) -> (dense path, is_waypoint, "") with the motion check's points."""
        A, flags = densify(checker, W)
        return A, flags, ""

    def path_length_a(self, checker: Checker, rod: Rod, W: np.ndarray) -> float:
        """Length in the chart of the path through the vertices W."""
        return float(np.linalg.norm(np.diff(W, axis=0), axis=1).sum())


#: the planner's B-edges are at most this many resolutions long in the chart (longer ones are
#: not tried: a B-connection's success falls and its cost grows with its length; measured in
#: scripts/bench_b_edges.py); planners with a ``range`` get it as their default range
B_MAX_EDGE: float | None = 60.0


class StraightLineInB:
    """Local connection B: the straight line in B, the rod following (module docstring)."""

    name = "B"
    interpolating_shortcuts = False

    def check_motion(self, checker: Checker, rod: Rod, a0, a1, need_last: bool):
        checker.motions += 1
        if B_MAX_EDGE is not None and np.linalg.norm(a1 - a0) > B_MAX_EDGE * checker.resolution:
            return False, a0, 0.0  # not tried (B_MAX_EDGE)
        e = b_edge(checker, rod, a0, a1, need_last=need_last, verdict_only=True)
        checker.valid_motions += e.connected
        return e.connected, (None if e.connected else e.alpha[-1]), float(e.s[-1])

    def densify(self, checker: Checker, rod: Rod, W: np.ndarray):
        return densify_b(checker, rod, W)

    def path_length_a(self, checker: Checker, rod: Rod, W: np.ndarray) -> float:
        """Length in the chart of the dense path of B-edges (NaN if an edge does not connect)."""
        A, _, why = densify_b(checker, rod, W)
        return math.nan if why else float(np.linalg.norm(np.diff(A, axis=0), axis=1).sum())


#: the local connections of paper section 5.5 by name (a problem's ``local_connection``)
LOCAL_CONNECTIONS = {s.name: s for s in (StraightLineInA(), StraightLineInB())}
