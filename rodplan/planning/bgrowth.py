"""The milestones of PRM, LazyPRM and their star variants grown out of the start's and goal's
components, with local connection B.

Why. With B-connection a roadmap edge is a continuation along the straight line in the
gripper's space (paper section 5.5); a B motion check costs about a hundred times an A one
(0.02-0.16 s of CPU), and two stable states more than a few tens of chart units apart are
seldom B-connected (the paper's Fig. 7). PRM's milestones are independent samples of the
stable set, each joined to its nearest milestones by checked B-edges: on the far problems of
``c1,0.7,1.6-far-free-r0-B`` a run of 10 s of CPU tried 100-250 B-edges and solved 5 of 20,
where RRTConnect, whose trees grow from the start and the goal by edges it has just checked,
needs 24-320 B-edges.

What. Some of PRM's milestones (:data:`GROWTH_SHARE`) are grown, in turn from the start's and
from the goal's component of the roadmap (:class:`bridge.CheckedGraph`, the components of the
motions the motion validator found valid): a valid state t is drawn as any milestone is, the
component's milestone m nearest to it (in the planner's coordinates y = w a) is taken, and the
B motion check runs from m toward the point at most GROWTH_STEP times the B-edges' range
(:func:`bconnection.b_range`) from m on the segment to t (RRT's extension step, Kuffner and
LaValle 2000). The end of the valid part of
that motion (the whole motion, or OMPL's last valid state) is the milestone handed to PRM, and
the motion from m to it is recorded as checked (:class:`GrownEdges`): PRM then checks the
milestone's motions to its nearest neighbours as always (its connection filter skips those in
a component it has joined), and the one to m is answered from the record, without a second
continuation. A B-edge is the same curve read from either end (the branch of tip(a) = beta(s)
through a stable state is unique, J(1) being invertible there), so the record answers both
directions. Nothing else is trusted: the path's edges are made again in full and re-checked
by plan().

The join (:data:`CONNECT`, :data:`REPEAT`; RRT-Connect's CONNECT step, Kuffner and LaValle
2000): when an extension toward a drawn state grows a milestone a, the other component's next
extension aims at a instead of at a drawn state (from its milestone nearest to a, at most the
same step), and again while each such extension is valid all the way and a is still farther
than the step; PRM then checks the new milestones' motions to their nearest neighbours, a
among them once it is near enough. The side that aimed extends next toward a drawn state, so
the two components take turns. Problems 0-19 of six far B classes (c = (1, 2, 0.6): clutter
r 0.02, free r 0, mesh r 0 and r 0.02, sphere r 0.02; c = (1, 0.7, 1.6): sphere r 0), PRM,
10 s of CPU, two rounds each: 206 of 240 solved with the join going on, 201 with one aimed
extension, 188 without; planning CPU in all 998, 1,094 and 1,274 s. LazyPRM (one round):
104, 104 and 103 of 120.

LazyPRM (the same sampler) grows its milestones the same way: it joins each to its nearest
milestones without checking, and the motion to the one it grew from is answered from the
record when a candidate path uses it. On the 96 B classes x problems 0-2 (10 s of CPU each)
LazyPRM solved 281 of 288 with the growth and 272 without (11 only with, 2 only without),
383 against 495 s of planning CPU in all.

PRMstar and LazyPRMstar (the same sampler; k-nearest neighbours growing with the roadmap)
grow theirs the same way. Problem 0 of each of the 96 B classes, 10 s of CPU: PRMstar solved 79
with the growth and 58 without (24 only with, 3 only without), median CPU 1.29 against
6.46 s; LazyPRMstar 96 against 84 (12 only with, none only without), 0.37 against 1.30 s.

Only these four (``GROWTH_PLANNERS``), with local connection B, planning a fresh roadmap (not
a stored one).
"""

from __future__ import annotations

import numpy as np

from ..mechanics import Rod
from ..motion import Checker
from .bridge import CheckedGraph
from .space import Chart
from .validity import EPSILON

#: the planners whose milestones are grown with local connection B
GROWTH_PLANNERS = frozenset({"PRM", "PRMstar", "LazyPRM", "LazyPRMstar"})
#: of every GROWTH_EVERY milestones the sampler hands out, GROWTH_SHARE are grown (0: none,
#: ``scripts/bench_classes.py --no-growth``); the others are the query bias's
#: (``validity.QUERY_SHARE``, the same count) and uniform ones
GROWTH_EVERY = 3
GROWTH_SHARE = 2
#: the longest extension, as a share of the B-edges' range (``bconnection.b_range``): on
#: problems 0-19 of ``c1,0.7,1.6-far-free-r0-B`` and ``-near-`` (PRM, 10 s of CPU) 1 solved
#: 18 and 18, 0.5 20 and 20 in each of two runs, 1/3 20 and 20, 0.25 18 and 20 (README,
#: "PRM's milestones grown with B")
GROWTH_STEP = 0.5
#: the other component's next extension aims at the milestone just grown instead of at a
#: drawn state (RRT-Connect's greedy join of its two trees, Kuffner and LaValle 2000); False:
#: every extension aims at a drawn state
CONNECT = True
#: the join goes on toward its aim while its extensions are valid all the way (RRT-Connect's
#: CONNECT, until reached or trapped); False: one aimed extension
REPEAT = True


class GrownEdges:
    """The motions the growth checked valid, as the motion validator reads OMPL's states: a
    set of unordered pairs of chart points (their bytes). ``hits`` counts the answers given."""

    def __init__(self):
        self.pairs: set[bytes] = set()
        self.hits = 0

    @staticmethod
    def _key(a0: np.ndarray, a1: np.ndarray) -> bytes:
        k0, k1 = a0.tobytes(), a1.tobytes()
        return k0 + k1 if k0 <= k1 else k1 + k0

    def add(self, a0: np.ndarray, a1: np.ndarray) -> None:
        self.pairs.add(self._key(a0, a1))

    def motion(self, a0: np.ndarray, a1: np.ndarray) -> bool:
        if self._key(a0, a1) in self.pairs:
            self.hits += 1
            return True
        return False


class Growth:
    """Grown milestones for one planner (:meth:`start` before each query, :meth:`stop` after);
    the milestone sampler calls :meth:`due` for each milestone and, when due, :meth:`grow`.

    Args:
        checker: the problem's Checker.
        strategy: the local connection (B's ``check_motion``).
        rod: the rod.
        chart: the planning coordinates.
        reach: the B-edges' range in y (``bconnection.b_range``); the longest extension is
            GROWTH_STEP times it.
        half_widths: the sampling box (a grown milestone outside it is not handed out).
        query: the query's start and goal (chart points; the run's list, kept up to date).
    """

    def __init__(self, checker: Checker, strategy, rod: Rod, chart: Chart, reach: float,
                 half_widths: np.ndarray, query: list):
        self.checker = checker
        self.strategy = strategy
        self.rod = rod
        self.chart = chart
        self.step = GROWTH_STEP * float(reach)
        self.h = np.asarray(half_widths, dtype=float)
        self.query = query
        self.edges = GrownEdges()
        #: the valid motions of the current query (fed by the motion validator), or None
        self.graph: CheckedGraph | None = None
        self._side = 0
        #: the next extension's aim instead of a drawn state (the join), or None
        self._aim: np.ndarray | None = None
        #: the last extension was aimed: its side extends next (no turn)
        self._stay = False
        #: figures: extensions tried, milestones grown
        self.tried = 0
        self.grown = 0

    def start(self) -> CheckedGraph:
        self.graph = CheckedGraph()
        return self.graph

    def stop(self) -> None:
        self.graph = None

    def figures(self) -> dict:
        return {"tried": self.tried, "grown": self.grown, "edges_reused": self.edges.hits}

    def due(self, count: int) -> bool:
        """Whether the sampler's ``count``-th milestone is to be grown: GROWTH_SHARE of every
        GROWTH_EVERY, the last ones of each GROWTH_EVERY left (where the query bias's
        multiples of ``validity.QUERY_SHARE`` fall when the two are equal)."""
        if self.graph is None or len(self.query) != 2:
            return False
        return (count - 1) % GROWTH_EVERY < GROWTH_SHARE

    def grow(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(m, a): the milestone m of the start's or the goal's component (in turn; a join's
        side while it goes on) nearest to the valid state ``target`` (or to the join's aim,
        module docstring) and the end a of the valid part of the B motion from m toward it
        (at most ``step`` in y), or None (start and goal joined, nothing valid, or a outside
        the box)."""
        G, w = self.graph, self.chart.w
        s, g = G.ends(self.query, w)
        n = len(G.parent)  # PRM's other threads may add motions meanwhile
        lab = G.labels(n)
        if lab[s] == lab[g]:
            return None
        aim, self._aim = self._aim, None
        if not self._stay:
            self._side ^= 1
        self._stay = aim is not None
        target = target if aim is None else aim
        members = np.flatnonzero(lab == lab[(s, g)[self._side]])
        P = np.array([G.points[i] for i in members])
        d = np.linalg.norm((P - target) * w, axis=1)
        i = int(np.argmin(d))
        m = P[i]
        end = m + (target - m) * min(1.0, self.step / d[i]) if d[i] > 0 else target
        self.tried += 1
        ok, last, t = self.strategy.check_motion(self.checker, self.rod, m, end, True)
        a = end if ok else last
        if a is None or t <= EPSILON or np.any(np.abs(a) > self.h):
            return None
        self.grown += 1
        a = np.asarray(a, dtype=float)
        if CONNECT and aim is None:
            self._aim = a  # the other side aims at it next
        elif CONNECT and REPEAT and ok and d[i] > self.step:
            self._aim = aim  # valid all the way, not there yet: the same side again
        return m, a

    def record(self, m: np.ndarray, a: np.ndarray) -> None:
        """The motion from m to a (as OMPL holds a) was checked valid."""
        self.edges.add(m, a)
        if self.graph is not None:
            self.graph.add(m, a)
