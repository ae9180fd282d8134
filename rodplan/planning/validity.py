"""FREECONF inside OMPL: the state validity checker, the motion validator and a valid-state
sampler, all calling :class:`rodplan.freeconf.FreeConf` through one
:class:`rodplan.motion.Checker`.

* State validity: FREECONF(a) (paper Fig. 6): in the chart, stable (Theorem 7), free of
  self-collision and obstacles.
* Motion validity: the problem's local connection (:data:`rodplan.motion.LOCAL_CONNECTIONS`,
  A or B of paper section 5.5), both of OMPL's ``checkMotion`` overloads
  (:class:`LocalMotion`); with a ``lastValid`` pair (KPIECE1, SBL, LazyRRT, TRRT, EST and
  others) ``lastValid.first`` gets the last valid state and ``lastValid.second`` its
  parameter, as OMPL's DiscreteMotionValidator reports them. The segment logic, the
  screening of motion points and the default resolution are in :mod:`rodplan.motion`.
* Valid-state sampling (PRM's roadmap growth, SBL): samples of the box, half of them
  uniform and half drawn near valid states (``metric.Proposal``), are checked a batch at a
  time and handed out one by one; ``sampleNear`` tries growing batches in
  the cube of half width ``distance`` around the given state, clipped to the box (as OMPL's
  RealVectorStateSampler does).

Errors. OMPL calls these methods from C++; an exception raised in them (an integration
failure, a bug, Ctrl-C) is caught, recorded in ``Checker.error``, the planner's termination
condition is set (``Checker.on_error``), every later call returns False at once, and
:func:`rodplan.planning.solve.plan` re-raises the exception when ``solve`` returns.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..mechanics import Rod
from ..motion import (
    DEFAULT_RESOLUTION,
    DEFAULT_STRIDE,
    LOCAL_CONNECTIONS,
    MOTION_EMA,
    MOTION_SCREEN_BELOW,
    Checker,
    default_resolution,
)
from ._ompl import ob, ou
from .metric import PROPOSAL_SHARE
from .space import PLAIN, Chart

__all__ = ["DEFAULT_RESOLUTION", "DEFAULT_STRIDE", "MOTION_EMA", "MOTION_SCREEN_BELOW",
           "BatchValidStateSampler", "Checker", "LocalMotion", "StateValidity",
           "StraightLineMotion", "ValidUniformStateSampler", "default_resolution"]

#: OMPL's test of a partly valid motion (lastValid.second > epsilon: its valid part is used)
EPSILON = float(np.finfo(float).eps)
#: uniform samples checked per batch by the valid-state sampler
SAMPLE_BATCH = 128
#: batches tried before ``sample`` gives up (OMPL's UniformValidStateSampler tries 100 states)
SAMPLE_MAX_BATCHES = 50
#: every QUERY_SHARE-th valid sample (PRM's and PRMstar's milestones, the lazy planners'
#: through ValidUniformStateSampler) is drawn near a query state, within QUERY_REACH times
#: the space's extent (BatchValidStateSampler.sample; 0: no query bias)
QUERY_SHARE = 3
QUERY_REACH = 0.05


def _guarded(checker: Checker, fn, *args) -> bool:
    """Run an OMPL callback: an exception becomes ``checker.error`` and a False."""
    if checker.error is not None:
        return False
    try:
        return fn(*args)
    except BaseException as e:  # noqa: BLE001 - plan() re-raises it after solve returns
        checker.fail(e)
        # what OMPL logs next is about the False given for this error (plan() restores the
        # level after the planner returns)
        ou.setLogLevel(ou.LogLevel.LOG_NONE)
        return False


class StateValidity(ob.StateValidityChecker):
    """OMPL state validity checker: FREECONF of one state."""

    def __init__(self, si, checker: Checker, chart: Chart = PLAIN):
        super().__init__(si)
        self.checker = checker
        self.chart = chart
        #: None, or the milestones known valid for this problem (``roadmap.Known``)
        self.known = None

    def _is_valid(self, state) -> bool:
        a = self.chart.to_array(state)
        if self.known is not None and self.known.state(a):
            return True
        return bool(self.checker.check(a[None, :])[0])

    def isValid(self, state):  # noqa: N802 - OMPL's name
        return _guarded(self.checker, self._is_valid, state)


class LocalMotion(ob.MotionValidator):
    """OMPL motion validator: a local connection of :data:`rodplan.motion.LOCAL_CONNECTIONS`
    (its ``check_motion``), both checkMotion overloads.

    Args:
        si: the space information.
        checker: the problem's Checker (FREECONF, counts; its resolution bounds the spacing).
        strategy: the local connection (``LOCAL_CONNECTIONS["A"]`` or ``["B"]``).
        rod: the rod (needed by B).
        chart: the planning coordinates of OMPL's states (``space.Chart``).
    """

    def __init__(self, si, checker: Checker, strategy, rod: Rod | None = None,
                 chart: Chart = PLAIN):
        super().__init__(si)
        self.checker = checker
        self.strategy = strategy
        self.rod = rod
        self.chart = chart
        #: the stores of motions known valid for this problem, each with ``motion(a1, a2)``:
        #: a stored roadmap's edges (``roadmap.Known``), the milestone growth's
        #: (``bgrowth.GrownEdges``)
        self.known: list = []
        #: None, or called with the ends (a1, a2) of every valid motion, and of the valid part
        #: of a motion whose last valid state OMPL asked for (``bridge.CheckedGraph``)
        self.on_valid = None

    def _check(self, s1, s2, last_valid) -> bool:
        a1, a2 = self.chart.to_array(s1), self.chart.to_array(s2)
        if any(k.motion(a1, a2) for k in self.known):
            ok = True
        else:
            ok, last, t = self.strategy.check_motion(self.checker, self.rod, a1, a2,
                                                     last_valid is not None)
        if ok:
            if self.on_valid is not None:
                self.on_valid(a1, a2)
        elif last_valid is not None:
            if last_valid.first is not None:
                self.chart.set_state(last_valid.first, last)
                if self.on_valid is not None and t > EPSILON:
                    # PRM keeps the valid part as an edge (its roadmap expansion's bounces,
                    # OMPL's randomBounceMotion): to the state as OMPL now holds it
                    self.on_valid(a1, self.chart.to_array(last_valid.first))
            last_valid.second = t
        return ok

    def checkMotion(self, s1, s2, lastValid=None):  # noqa: N802, N803 - OMPL's names
        return _guarded(self.checker, self._check, s1, s2, lastValid)


class StraightLineMotion(LocalMotion):
    """OMPL motion validator of the straight line in the chart (A-connection)."""

    def __init__(self, si, checker: Checker, chart: Chart = PLAIN):
        super().__init__(si, checker, LOCAL_CONNECTIONS["A"], chart=chart)


class BatchValidStateSampler(ob.ValidStateSampler):
    """OMPL valid-state sampler that checks uniform samples of the box a batch at a time.

    Args:
        si: the space information.
        checker: the problem's Checker.
        half_widths: (6,) the box.
        rng: numpy Generator (seeded by plan()).
        chart: the planning coordinates (``sampleNear``'s distance is in them).
        proposal: None, or the free set's kernel density estimate (``metric.Proposal``): a
            ``metric.PROPOSAL_SHARE`` of each batch is drawn from it, the rest uniformly; the
            valid uniform ones and the query bias's samples become its centres (in this
            sampler's copy), its own draws do not.
    """

    def __init__(self, si, checker: Checker, half_widths: np.ndarray, rng: np.random.Generator,
                 chart: Chart = PLAIN, proposal=None):
        super().__init__(si)
        self.checker = checker
        self.chart = chart
        self.h = np.asarray(half_widths, dtype=float)
        self.rng = rng
        self.proposal = None if proposal is None else proposal.copy()
        self.queue: deque[np.ndarray] = deque()
        #: chart points of the current query (plan() sets them): the query bias
        self.near: list[np.ndarray] = []
        self.reach = QUERY_REACH * si.getStateSpace().getMaximumExtent()
        #: None, or the roadmap planners' component bridges (``bridge.Bridge``)
        self.bridge = None
        #: None, or the PRM family's grown milestones with B (``bgrowth.Growth``)
        self.growth = None
        self._count = 0
        self._work = ob.State(si.getStateSpace())

    def _sample(self, state) -> bool:
        self._count += 1
        if self.bridge is not None:
            P = self.bridge.points()
            if P is not None:  # handed out next, in order, before the checked batch's rest
                self.queue.extendleft(P[::-1])
        if self.growth is not None and self.growth.due(self._count):
            t = self._valid()
            if t is None:
                return False
            grown = self.growth.grow(t)
            if grown is not None:  # else the target itself is the milestone
                m, t = grown
            self.chart.set_state(state, t)
            if grown is not None:
                self.growth.record(m, self.chart.to_array(state))
            return True
        if self.near and QUERY_SHARE and self._count % QUERY_SHARE == 0:
            a = self.near[(self._count // QUERY_SHARE) % len(self.near)]
            self.chart.set_state(self._work, a)
            # log-uniform in (reach / 16, reach]: milestones at every scale around the query
            # state, so a chain of them can lead out of a thin part of the stable set
            reach = self.reach * 2.0 ** (-4.0 * self.rng.random())
            if self._sample_near(state, self._work, reach):
                if self.proposal is not None:
                    # a centre too: the proposal's draws around it lead farther out
                    self.proposal.add(self.chart.to_array(state)[None, :])
                return True
        a = self._valid()
        if a is None:
            return False
        self.chart.set_state(state, a)
        return True

    def _valid(self) -> np.ndarray | None:
        """The next valid state of the checked batches (a new batch when none is left), or
        None after SAMPLE_MAX_BATCHES batches without one."""
        for _ in range(SAMPLE_MAX_BATCHES):
            if self.queue:
                break
            A, uniform = self._draw(SAMPLE_BATCH)
            ok = self.checker.check(A)
            self.queue.extend(A[ok])
            if self.proposal is not None:
                self.proposal.add(A[ok & uniform])
        return self.queue.popleft() if self.queue else None

    def _draw(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """k candidates and which of them are uniform: uniform in the box, a share of them
        (at random places) replaced by the proposal's draws."""
        A = self.rng.uniform(-self.h, self.h, size=(k, len(self.h)))
        uniform = np.ones(k, dtype=bool)
        if self.proposal is not None:
            G = self.proposal.draw(self.rng, int(round(PROPOSAL_SHARE * k)))
            idx = self.rng.choice(k, len(G), replace=False)
            A[idx] = G
            uniform[idx] = False
        return A, uniform

    def _sample_near(self, state, near, distance) -> bool:
        # a planner's state can lie outside the box (with B the last valid state of an edge
        # is an equilibrium along the gripper's path): the cube is then around the box's
        # nearest point, clipped to the box (as OMPL's RealVectorStateSampler clips)
        c = np.clip(self.chart.to_array(near), -self.h, self.h)
        d = distance / self.chart.w  # the cube in y, in chart units
        lo = np.maximum(c - d, -self.h)
        hi = np.minimum(c + d, self.h)
        k = 4
        for _ in range(4):  # 4, 16, 64, 256 candidates
            A = self.rng.uniform(lo, hi, size=(k, len(self.h)))
            ok = self.checker.check(A)
            if np.any(ok):
                self.chart.set_state(state, A[int(np.argmax(ok))])
                return True
            k *= 4
        return False

    def sample(self, state):
        return _guarded(self.checker, self._sample, state)

    def sampleNear(self, state, near, distance):  # noqa: N802 - OMPL's name
        return _guarded(self.checker, self._sample_near, state, near, distance)


class ValidUniformStateSampler(ob.StateSampler):
    """OMPL state sampler whose uniform samples are valid states (from the batched sampler);
    ``sampleUniformNear`` and ``sampleGaussian`` are the space's own (unchecked).

    For the lazy roadmap planners (``registry.VALID_MILESTONES``), which take their milestones
    from the plain state sampler and check them only when a path through them is tried, and
    for the targets of PRM's and PRMstar's random bounces (``registry.VALID_BOUNCES``).

    The query bias is the valid sampler's (``BatchValidStateSampler``: every
    ``QUERY_SHARE``-th sample near the query's start or goal). LazyPRM joins a new milestone
    to its few nearest milestones only, so a start or goal at the fringe of the stable set,
    where milestones are sparse, is rarely anyone's nearest neighbour: once its first edges
    fail their checks it stays alone, and the planner runs to its time limit sampling
    milestones elsewhere (:mod:`.metric` has the measurements). PRM's milestones come from
    the valid sampler directly, with the same bias.
    """

    def __init__(self, space, valid: BatchValidStateSampler):
        super().__init__(space)
        self.valid = valid
        self.plain = space.allocDefaultStateSampler()

    def sampleUniform(self, state):  # noqa: N802 - OMPL's name
        if not self.valid.sample(state):
            self.plain.sampleUniform(state)

    def sampleUniformNear(self, state, near, distance):  # noqa: N802 - OMPL's name
        self.plain.sampleUniformNear(state, near, distance)

    def sampleGaussian(self, state, mean, stdDev):  # noqa: N802, N803 - OMPL's names
        self.plain.sampleGaussian(state, mean, stdDev)
