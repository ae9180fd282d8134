"""FREECONF inside OMPL: the state validity checker, the motion validator and a valid-state
sampler, all calling :class:`rodplan.freeconf.FreeConf` through one :class:`Checker`.

* State validity: FREECONF(a) (paper Fig. 6): in the chart, stable (Theorem 7), free of
  self-collision and obstacles.
* Motion validity: a and a' are A-connected (paper section 5.5) when the straight line
  a + t (a' - a), t in [0, 1], stays valid; it is tested at the points t = j / n,
  j = 1..n, n = ceil(|a' - a| / resolution), so consecutive tested points are at most
  ``resolution`` apart in the chart (a itself is assumed valid, as OMPL does). The points of a
  segment go to FREECONF in batches: first every ``stride``-th point (and a'), then the rest,
  so that a segment that fails somewhere usually fails on the first, cheaper batch. Motion
  points skip the verdict's screening pass while recent motions were mostly valid
  (``MOTION_SCREEN_BELOW``): the verdicts are the same, only the cost differs.
  With a ``lastValid`` pair (KPIECE1, SBL, LazyRRT, TRRT, EST and others) the first invalid
  point t_j is found, and ``lastValid.second = (j - 1) / n`` with the state there in
  ``lastValid.first``, as OMPL's DiscreteMotionValidator reports it.
* Valid-state sampling (PRM's roadmap growth, SBL): uniform samples in the box are
  checked a batch at a time and handed out one by one; ``sampleNear`` tries growing batches in
  the cube of half width ``distance`` around the given state, clipped to the box (as OMPL's
  RealVectorStateSampler does).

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

Errors. OMPL calls these methods from C++; an exception raised in them (an integration
failure, a bug, Ctrl-C) is caught, recorded in ``Checker.error``, the planner's termination
condition is set (``Checker.on_error``), every later call returns False at once, and
:func:`rodplan.planning.solve.plan` re-raises the exception when ``solve`` returns.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from .. import checks
from ..connect import A_RESOLUTION, a_line
from ..connect import default_resolution as default_resolution
from ..freeconf import FreeConf
from ._ompl import ob
from .space import set_state, to_array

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
#: uniform samples checked per batch by the valid-state sampler
SAMPLE_BATCH = 128
#: batches tried before ``sample`` gives up (OMPL's UniformValidStateSampler tries 100 states)
SAMPLE_MAX_BATCHES = 50


class Checker:
    """FreeConf with the books kept: counts, time spent, and the first exception raised.

    Args:
        freeconf: the FREECONF of the problem.
        resolution: largest chart distance between tested points of a segment (> 0).
        stride: the first batch of a segment holds every stride-th point (>= 1; 1 checks the
            whole segment in one batch).
    """

    def __init__(self, freeconf: FreeConf, resolution: float, stride: int = DEFAULT_STRIDE):
        self.freeconf = freeconf
        self.resolution = checks.number(resolution, "`resolution`")
        self.stride = max(1, int(stride))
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

    def check(self, A: np.ndarray, screen: bool = True) -> np.ndarray:
        """FREECONF of (k, 6) points -> ok (k,), counted and timed (``screen``: see
        ``FreeConf.check_batch``; False for the points of a motion)."""
        t0 = time.perf_counter()
        ok, _ = self.freeconf.check_batch(A, screen=screen)
        self.seconds += time.perf_counter() - t0
        self.checks += len(A)
        self.batches += 1
        if self.on_batch is not None:
            self.on_batch()
        return ok

    def _check_motion_points(self, P: np.ndarray) -> np.ndarray:
        """FREECONF of points of a motion, screening or not by the recent valid share."""
        ok = self.check(P, screen=self.motion_valid_share < MOTION_SCREEN_BELOW)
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
        """The tested points a0 + t (a1 - a0), t = j / n, j = 1..n (a0 excluded): (n, 6)."""
        n = max(1, math.ceil(float(np.linalg.norm(a1 - a0)) / self.resolution))
        return a_line(a0, a1, n + 1)[1:]

    def first_invalid(self, P: np.ndarray, need_first: bool) -> int:
        """Index of the first invalid row of P, or -1 if all are valid.

        need_first False: any invalid index (the first batch's, if it has one) will do.
        """
        n = len(P)
        if self.stride == 1 or n <= self.stride:
            ok = self._check_motion_points(P)
            bad = np.flatnonzero(~ok)
            return int(bad[0]) if len(bad) else -1
        coarse = np.unique(np.r_[np.arange(self.stride - 1, n, self.stride), n - 1])
        ok = self._check_motion_points(P[coarse])
        bad = np.flatnonzero(~ok)
        if len(bad) and not need_first:
            return int(coarse[bad[0]])
        end = int(coarse[bad[0]]) if len(bad) else n  # rows >= end need no check
        rest = np.setdiff1d(np.arange(end), coarse, assume_unique=True)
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
        if j < 0:
            self.valid_motions += 1
            return True, 1.0
        return False, j / len(P)


def _guarded(checker: Checker, fn, *args) -> bool:
    """Run an OMPL callback: an exception becomes ``checker.error`` and a False."""
    if checker.error is not None:
        return False
    try:
        return fn(*args)
    except BaseException as e:  # noqa: BLE001 - plan() re-raises it after solve returns
        checker.fail(e)
        return False


class StateValidity(ob.StateValidityChecker):
    """OMPL state validity checker: FREECONF of one state."""

    def __init__(self, si, checker: Checker):
        super().__init__(si)
        self.checker = checker

    def _is_valid(self, state) -> bool:
        return bool(self.checker.check(to_array(state)[None, :])[0])

    def isValid(self, state):  # noqa: N802 - OMPL's name
        return _guarded(self.checker, self._is_valid, state)


class StraightLineMotion(ob.MotionValidator):
    """OMPL motion validator: the straight line in the chart (A-connection), both overloads."""

    def __init__(self, si, checker: Checker):
        super().__init__(si)
        self.checker = checker

    def _check(self, s1, s2, last_valid) -> bool:
        a0, a1 = to_array(s1), to_array(s2)
        ok, t = self.checker.motion(a0, a1, need_first=last_valid is not None)
        if not ok and last_valid is not None:
            if last_valid.first is not None:
                set_state(last_valid.first, a0 + t * (a1 - a0))
            last_valid.second = t
        return ok

    def checkMotion(self, s1, s2, lastValid=None):  # noqa: N802, N803 - OMPL's names
        return _guarded(self.checker, self._check, s1, s2, lastValid)


class BatchValidStateSampler(ob.ValidStateSampler):
    """OMPL valid-state sampler that checks uniform samples of the box a batch at a time.

    Args:
        si: the space information.
        checker: the problem's Checker.
        half_widths: (6,) the box.
        rng: numpy Generator (seeded by plan()).
    """

    def __init__(self, si, checker: Checker, half_widths: np.ndarray, rng: np.random.Generator):
        super().__init__(si)
        self.checker = checker
        self.h = np.asarray(half_widths, dtype=float)
        self.rng = rng
        self.queue: deque[np.ndarray] = deque()

    def _sample(self, state) -> bool:
        for _ in range(SAMPLE_MAX_BATCHES):
            if self.queue:
                break
            A = self.rng.uniform(-self.h, self.h, size=(SAMPLE_BATCH, 6))
            self.queue.extend(A[self.checker.check(A)])
        if not self.queue:
            return False
        set_state(state, self.queue.popleft())
        return True

    def _sample_near(self, state, near, distance) -> bool:
        c = to_array(near)
        lo = np.maximum(c - distance, -self.h)
        hi = np.minimum(c + distance, self.h)
        k = 4
        for _ in range(4):  # 4, 16, 64, 256 candidates
            A = self.rng.uniform(lo, hi, size=(k, 6))
            ok = self.checker.check(A)
            if np.any(ok):
                set_state(state, A[int(np.argmax(ok))])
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
    from the plain state sampler and check them only when a path through them is tried.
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
