"""B-connection (paper section 5.5) as OMPL's motion validator, and the dense B path of an edge.

a and a' are B-connected when the rod, following the gripper along the straight line in B from
tip(a) to tip(a'), stays valid and arrives at a' (:func:`rodplan.connect.b_connect`:
beta(s) = b [exp(s w^ theta), s v; 0, 1], alpha by predictor-corrector continuation, Newton on
tip(alpha) = beta(s), connected when alpha(1) = a' within ``B_GOAL_TOL``). Here validity is
held to the same resolution as an A-connection:

1. a' itself must be valid (FREECONF), as OMPL's DiscreteMotionValidator asks of s2 (tested
   first, or last when the last valid point is asked for);
2. ``b_connect`` tests FREECONF at every continuation point it accepts, as it goes;
3. its points can lie several chart units apart, so points of alpha are inserted between them
   (:func:`refine`: the same Euler predictor with J(1) and Newton corrector, from the left
   point of each gap) until consecutive points are at most ``resolution`` apart in the chart,
   and the inserted points are tested with FREECONF in one batch.

The edge's points (:class:`BEdge`) are the dense path of the edge: every one of them was tested,
and tip(alpha(s)) = beta(s) holds at each to Newton's tolerance (1e-10), so the gripper poses of
the output follow beta. With a ``lastValid`` pair, ``first`` gets the last valid point of alpha
before the first failure (the continuation's end when it stopped or reached another equilibrium
with the tip of a') and ``second`` its s; the motion from s1 to that point is B-connected (the
straight line in B from tip(a) to beta(s) is beta on [0, s], and alpha is its continuation).

Only vertex-to-vertex operations of OMPL's PathSimplifier keep a path a chain of B-edges
(reduceVertices, collapseCloseVertices); shortcuts that place new vertices by interpolating
along a segment assume the segment is the straight line in A and are not used with B.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..connect import b_connect, b_line, newton_tip
from ..errors import InvalidInputError
from ..mechanics import Rod
from ._ompl import ob
from .space import PLAIN, Chart
from .validity import Checker, _guarded

#: smallest continuation step of the refinement (in s) before it gives up
REFINE_DS_MIN = 1e-7
#: most points the refinement inserts into one edge
REFINE_MAX_POINTS = 100_000


@dataclass(frozen=True)
class BEdge:
    """A B-connection attempt with its dense points.

    connected: B-connected (every point valid, alpha(1) = a1). s (m,): the continuation
    parameter of each point, from 0; alpha (m, 6): the points, alpha[0] = a0, and
    alpha[-1] = a1 exactly when connected; when not connected the points end at the last valid
    one. reason: "connected" or why not.
    """

    connected: bool
    s: np.ndarray
    alpha: np.ndarray
    reason: str


def refine(rod: Rod, beta, xi, s: np.ndarray, alpha: np.ndarray, resolution: float):
    """Insert points of alpha until consecutive points are at most ``resolution`` apart.

    beta, xi: the straight line in B and its body velocity (``connect.b_line``); s, alpha: the
    continuation's points (stable, tip(alpha[k]) = beta(s[k])).

    Between two of the continuation's points it steps from the left one with the Euler
    predictor and Newton's corrector (accepted as ``b_connect`` accepts a step), a step of 1/n
    of the interval left, n = ceil(gap / resolution), shortened while the point reached is
    farther than ``resolution`` from the last.

    Returns (s (n,), alpha (n, 6), inserted (n,) bool, error): error is "" or why the
    refinement stopped; the points then end at the last one reached.
    """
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
        inserted.append(False)
    return done()


def b_edge(checker: Checker, rod: Rod, a0, a1, need_last: bool = False) -> BEdge:
    """Try to B-connect a0 (valid) to a1 with every point tested (module docstring).

    need_last: the last valid point is wanted even when a1 is invalid (OMPL's lastValid), so
    a1 is tested at the end instead of first (an invalid a1 then costs a continuation).
    """
    a0 = np.asarray(a0, dtype=float)
    a1 = np.asarray(a1, dtype=float)
    s0, A0 = np.zeros(1), a0[None, :].copy()

    def valid(a) -> bool:
        return bool(checker.check(np.asarray(a)[None, :])[0])

    if not need_last and not valid(a1):
        return BEdge(False, s0, A0, "the end point is not valid")

    try:
        r = b_connect(rod, a0, a1, valid=valid)
    except InvalidInputError as e:  # an end point FREECONF accepts is unstable at rtol 1e-9
        return BEdge(False, s0, A0, str(e))
    _, T, _ = rod.tip_and_jacobian(np.stack([a0, a1]))
    _, _, _, beta, xi = b_line(T[0], T[1])
    s, A, fresh, error = refine(rod, beta, xi, r.s, r.alpha, checker.resolution)
    idx = np.flatnonzero(fresh)
    if len(idx):
        ok = checker.check(A[idx])
        if not ok.all():
            j = int(idx[np.argmax(~ok)])
            return BEdge(False, s[:j], A[:j], f"invalid at s = {s[j]:.4g} (between the "
                                               "continuation's points)")
    if error:
        return BEdge(False, s, A, error)
    if r.connected and need_last and not valid(a1):  # alpha(1) was valid, a1 itself is not
        return BEdge(False, s[:-1], A[:-1], "the end point is not valid")
    return BEdge(r.connected, s, A, r.reason)


class BConnectionMotion(ob.MotionValidator):
    """OMPL motion validator: B-connection (paper section 5.5), both checkMotion overloads.

    Args:
        si: the space information.
        checker: the problem's Checker (FREECONF, counts; its resolution bounds the spacing).
        rod: the rod.
        chart: the planning coordinates of OMPL's states.
    """

    def __init__(self, si, checker: Checker, rod: Rod, chart: Chart = PLAIN):
        super().__init__(si)
        self.checker = checker
        self.rod = rod
        self.chart = chart

    def _check(self, s1, s2, last_valid) -> bool:
        self.checker.motions += 1
        e = b_edge(self.checker, self.rod, self.chart.to_array(s1), self.chart.to_array(s2),
                   need_last=last_valid is not None)
        self.checker.valid_motions += e.connected
        if not e.connected and last_valid is not None:
            if last_valid.first is not None:
                self.chart.set_state(last_valid.first, e.alpha[-1])
            last_valid.second = float(e.s[-1])
        return e.connected

    def checkMotion(self, s1, s2, lastValid=None):  # noqa: N802, N803 - OMPL's names
        return _guarded(self.checker, self._check, s1, s2, lastValid)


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
