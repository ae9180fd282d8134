"""plan(problem) -> PlanResult: an OMPL planner in the chart A, the path as a gripper trajectory.

Pipeline (paper section 6.1):

1. Seeds: OMPL's RNG (``ou.RNG.setSeed``, before any OMPL object of the run exists) and the
   numpy Generator of the valid-state sampler. OMPL ignores seed 0, so it is given seed + 1.
2. The space (6-D box), FREECONF as the state validity checker, the motion validator of the
   problem's ``local_connection`` (``rodplan.motion.LOCAL_CONNECTIONS``: A, the straight line
   in the chart, or B, the straight line in B), the batched valid-state sampler.
3. One planning query per leg (start -> via[0] -> ... -> goal); the time limit is shared: each
   leg gets the time left divided by the legs left. A leg that is not solved exactly ends the
   plan there.
4. Optional simplification with OMPL's PathSimplifier (reduceVertices, partialShortcutPath,
   collapseCloseVertices, until none of them shortens the path), which keeps the path a chain
   of straight lines in A, each checked by the motion validator. With B-connection only
   reduceVertices and collapseCloseVertices (vertex to vertex; a partial shortcut puts new
   vertices on the straight line in A, which is not the edge's path).
5. Dense interpolation at the motion-check resolution: the points of every segment are exactly
   those the motion validator tested (A: the straight line; B: alpha(s) of the continuation,
   refined to the same resolution), then refined until consecutive tips are close in the
   gripper's space too (:mod:`rodplan.gripper_refine`). Every output state is validated again
   with FREECONF; if one fails after simplification the unsimplified path is used, and if
   that fails too the result is not solved (and says which state failed).
6. The gripper trajectory beta(s) = base_pose tip(alpha(s)) (tips at the accurate tolerance of
   ``Rod.tip``; with B-connection it follows the straight lines in B between the vertices), and
   the rod's centre line at every output state, in the world frame.

An exception raised inside an OMPL callback stops the planner and is re-raised unchanged.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import checks
from ..checks import SEED_MAX
from ..errors import InvalidInputError, PlanningError, RodplanError
from ..gripper_refine import refine
from ..motion import LOCAL_CONNECTIONS, Checker, densify
from ..problem import Problem
from ..taskspace import goal_regions
from ..tolerances import RECHECK_RTOL
from . import bgrowth, bridge, prm_filter
from ._ompl import ob, og, ou
from .bconnection import b_range, set_b_planner
from .bgrowth import GROWTH_PLANNERS, Growth
from .bridge import BRIDGE_PLANNERS, CHECKED_PLANNERS, Bridge
from .clock import CpuWatch, Stopwatch, check_clock, ompl_limit
from .escape import ESCAPE_SHARE, Escape, escape_rng
from .goal import PoseGoalRegion
from .metric import chart_scale, set_tree_range, stable_proposal, tree_range
from .prm_filter import FILTERED_PLANNERS, join_new_components
from .registry import VALID_BOUNCES, VALID_MILESTONES, make_planner, set_params
from .space import Chart
from .validity import (
    BatchValidStateSampler,
    LocalMotion,
    StateValidity,
    ValidUniformStateSampler,
    default_resolution,
)

__all__ = ["PlanResult", "arclength", "densify", "plan", "recheck", "seed_rngs"]

#: nodes of the centre lines written out (at least; more if FREECONF used more)
SHAPE_NODES = 51
#: the longest time handed to an OMPL termination condition [s] (about 31.7 years): OMPL
#: adds the limit to std::chrono's clock in int64 nanoseconds, which overflows from about
#: 9.2e9 s, and an overflowed deadline lies in the past (the planner stops at once). A longer
#: time_limit is the same as this one.
OMPL_MAX_SECONDS = 1e9
#: the most points a motion check may test on one straight line across the sampling box:
#: the finest resolution is the box's diagonal over this (a segment's points are checked as
#: one array, 100,000 of them already take about 2 s and 50 MB for their centre lines)
MAX_SEGMENT_POINTS = 100_000


def ompl_seconds(seconds: float) -> float:
    """A duration as OMPL's termination conditions can hold it (``OMPL_MAX_SECONDS``)."""
    return min(float(seconds), OMPL_MAX_SECONDS)


def finest_resolution(problem: Problem) -> float:
    """The finest motion-check resolution: the sampling box's diagonal over
    MAX_SEGMENT_POINTS."""
    return float(np.linalg.norm(2.0 * problem.half_widths)) / MAX_SEGMENT_POINTS


def check_resolution(problem: Problem, value, key: str = "`resolution`") -> float:
    """The motion-check resolution for ``problem``: ``default_resolution(rod)`` if value is
    None, else a number in [diagonal / MAX_SEGMENT_POINTS, default_resolution(rod)].

    The upper bound is the coarsest resolution whose checks scripts/bench_resolution.py found
    to miss no invalid stretch of a straight line (validity module docstring: 0 misses at
    0.5 for the paper's rod, 1 % at 1.0, 13 % at 4.0); a coarser check passes lines that are
    not valid, and a plan along them would be marked solved. The lower bound keeps a
    segment's points in memory (``MAX_SEGMENT_POINTS``).
    """
    trusted = default_resolution(problem.rod)
    if value is None:
        return trusted
    try:
        res = float(value)
    except (TypeError, ValueError, OverflowError):
        res = math.nan
    finest = finest_resolution(problem)
    if isinstance(value, bool) or not (finest <= res <= trusted):
        raise InvalidInputError(
            f"{key}: must be a number in [{finest:.3g}, {trusted:.3g}] (coarser checks miss "
            f"invalid stretches of straight lines; finer ones test more than "
            f"{MAX_SEGMENT_POINTS} points per segment), got {value!r}")
    return res


@dataclass
class PlanResult:
    """What plan() found. Arrays are empty when no path was found.

    Attributes:
        solved: a path was found (OMPL's sense: exact or approximate); exact: it ends at the
            goal (within OMPL's goal threshold, here the goal state itself).
        status: OMPL's status string of the last leg; message: why not solved, or "".
        planner, seed, time_s: planner name, the seed used, planning time [s] (all legs) on
            the run's ``clock`` ('wall' or 'cpu', :mod:`.clock`); wall_s, cpu_s: the same
            planning time on the wall clock and in this process's CPU time.
        simplify_s, output_s: time [s] spent simplifying and producing the outputs.
        waypoints: (w, 6) the path's vertices (after simplification).
        path: (k, 6) the dense path; is_waypoint: (k,) bool; s: (k,) in [0, 1] by chart length.
        tips: (k, 4, 4) tip poses in the base frame; gripper: (k, 4, 4) in the world frame.
        positions: (k, n, 3) the rod's centre line at each state, world frame.
        path_length_a: the path's length in the chart.
        resolution: the motion-check resolution (chart units).
        checks, check_s, motions: FREECONF evaluations during planning and simplification,
            the time they took [s], motion checks.
        goal_distance: distance in the chart from the path's end to the goal.
        local_connection: 'A' or 'B' (paper section 5.5), the motion validator used.
        load_s: seconds spent loading a stored roadmap (reading it, re-checking it for PRM on
            another problem, making the planner from it).
        joints: (k, nq) the arm's joints at each state (with a robot; else empty).
        recheck_failed: the last attempt's path failed the output re-check (so none is given);
            retries: how often plan() planned again at half the resolution after that (the
            times and counts above are the sums over all attempts, ``resolution`` the last).
        escapes: the figures of each cornered start or goal of the last attempt (:mod:`.escape`):
            {end, used, openness, exit_openness, vertices, distance, seconds}.
        bridges: the roadmap planners' component bridges in the last attempt (:mod:`.bridge`):
            {looks, lines, valid}, or None where there are none (other planners, B).
        connection_filter: PRM's connection filter in the last attempt (:mod:`.prm_filter`):
            {tried, skipped}, the neighbour pairs whose motion was checked and those skipped
            as already in one component; None for other planners.
        growth: the PRM family's grown milestones with local connection B
            (:mod:`.bgrowth`): {tried, grown, edges_reused}, the extensions tried, the
            milestones grown and the motions to them answered from the record; None for
            other planners and A.
    """

    solved: bool
    exact: bool
    status: str
    planner: str
    seed: int
    time_s: float
    resolution: float
    message: str = ""
    simplified: bool = False
    simplify_s: float = 0.0
    output_s: float = 0.0
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    is_waypoint: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tips: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    gripper: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, SHAPE_NODES, 3)))
    path_length_a: float = 0.0
    checks: int = 0
    check_s: float = 0.0
    motions: int = 0
    goal_distance: float = math.inf
    local_connection: str = "A"
    load_s: float = 0.0
    joints: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    clock: str = "wall"
    wall_s: float = 0.0
    cpu_s: float = 0.0
    recheck_failed: bool = False
    retries: int = 0
    escapes: list = field(default_factory=list)
    bridges: dict | None = None
    connection_filter: dict | None = None
    growth: dict | None = None

    @property
    def checks_per_second(self) -> float:
        """FREECONF evaluations per second of planning (time_s + simplify_s)."""
        t = self.time_s + self.simplify_s
        return self.checks / t if t > 0 else 0.0


def seed_rngs(seed: int) -> np.random.Generator:
    """Seed OMPL's RNG (with seed + 1: OMPL ignores 0) and return a numpy Generator."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # "random number generation already started"
    try:
        ou.RNG.setSeed(int(seed) + 1)
    finally:
        ou.setLogLevel(level)
    return np.random.default_rng(int(seed))


class _Run:
    """One plan(): the OMPL objects, kept alive together, and the termination logic."""

    def __init__(self, problem: Problem, resolution: float, rng: np.random.Generator,
                 progress: Callable[[str], None] | None, stride: int | None,
                 first_solution: bool, planner_name: str, metric: str = "stable",
                 escape: bool = True, escape_seed: int = 0):
        self.problem = problem
        self.first_solution = first_solution
        self.progress = progress
        kw = {} if stride is None else {"stride": stride}
        self.checker = Checker(problem.freeconf, resolution, extra=problem.robot_check, **kw)
        # the planar rod's chart is planned in plain coordinates (metric.py is for 6-D charts)
        scale = (chart_scale(problem.rod, problem.moment_max, problem.force_max, metric)
                 if problem.dim == 6 else None)
        self.chart = Chart(problem.moment_max, problem.force_max, scale,
                           half_widths=problem.half_widths)
        self.space = self.chart.make_space()
        #: the tree planners' range in y (metric.tree_range), with the stable metric
        self.tree_range = (tree_range(problem.rod, problem.moment_max, problem.force_max,
                                      self.chart.w)
                           if problem.dim == 6 and metric == "stable" else None)
        #: the milestone sampler's proposal (metric.stable_proposal), with the stable metric
        self.proposal = (stable_proposal(problem.rod, problem.moment_max, problem.force_max,
                                         self.chart.w)
                         if problem.dim == 6 and metric == "stable" else None)
        self.si = ob.SpaceInformation(self.space)
        self.validity = StateValidity(self.si, self.checker, self.chart)
        self.local_connection = problem.local_connection
        self.strategy = LOCAL_CONNECTIONS[problem.local_connection]
        self.motion = LocalMotion(self.si, self.checker, self.strategy, problem.rod, self.chart)
        #: the ends' escape trees (escape.py), or None
        self.escape = (Escape(self.checker, self.strategy, problem.rod, self.chart,
                              escape_rng(escape_seed)) if escape else None)
        #: the figures of each escape tried, in order
        self.escapes: list[dict] = []
        #: PRM's connection filter of the current query (prm_filter.py), and the figures of
        #: all queries so far ({tried, skipped})
        self.prm_filter = None
        self.filter_figures: dict = {}
        self.samplers = []
        #: the stored roadmap's PlannerData, and the planner made from it when it was loaded
        #: (plan(roadmap=...)); every leg is a query on that planner
        self.roadmap_data = None
        self.roadmap_planner = None
        #: chart points of the current query (start, goal): the valid samplers' query bias
        self.query: list[np.ndarray] = []
        self._goals = []

        #: the roadmap planners' component bridges (bridge.py), with local connection A
        self.bridge = (Bridge(self.checker, self.chart, self.si, rng, self.query)
                       if planner_name in BRIDGE_PLANNERS and self.local_connection == "A"
                       and problem.dim == 6 and bridge.BRIDGE_PAIRS > 0 else None)
        #: the PRM family's milestones grown from the query's components (bgrowth.py),
        #: with B
        reach = b_range(self.checker, self.chart) if self.local_connection == "B" else None
        self.growth = (Growth(self.checker, self.strategy, problem.rod, self.chart, reach,
                              problem.half_widths, self.query)
                       if planner_name in GROWTH_PLANNERS and reach is not None
                       and problem.dim == 6 and bgrowth.GROWTH_SHARE > 0 else None)
        if self.growth is not None:
            self.motion.known.append(self.growth.edges)

        def alloc(si):
            s = BatchValidStateSampler(si, self.checker, problem.half_widths, rng, self.chart,
                                       self.proposal)
            s.near = self.query
            s.bridge = self.bridge
            s.growth = self.growth
            self.samplers.append(s)  # OMPL holds it; keep the Python side alive too
            return s

        self._alloc = ob.ValidStateSamplerAllocator(alloc)
        self.si.setStateValidityChecker(self.validity)
        self.si.setMotionValidator(self.motion)
        self.si.setValidStateSamplerAllocator(self._alloc)
        # OMPL's own subdivision (our motion validators do not use it); it wants a fraction
        # of the extent in (0, 1)
        self.si.setStateValidityCheckingResolution(
            # in y: a step of `resolution` in the chart is at least min(w) * resolution long
            min(0.5, resolution * float(self.chart.w.min()) / self.space.getMaximumExtent())
        )
        self.si.setup()
        if planner_name in VALID_MILESTONES | VALID_BOUNCES:  # after setup: its sanity
            # checks sample 100 states

            def alloc_uniform(space):
                valid = alloc(self.si)
                if planner_name in VALID_BOUNCES:  # bounce targets: PRM's milestones are
                    valid.bridge = None  # its valid sampler's, and so are the bridges
                    valid.growth = None  # and the grown milestones
                s = ValidUniformStateSampler(space, valid)
                self.samplers.append(s)
                return s

            self._alloc_uniform = ob.StateSamplerAllocator(alloc_uniform)
            self.space.setStateSamplerAllocator(self._alloc_uniform)
        self.t_start = time.perf_counter()
        self._next_report = 1.0
        self.phase = "planning"
        #: the checker's hook between legs (a leg with the CPU clock wraps it in a CpuWatch)
        self._on_batch = self._report if progress is not None else None
        self.checker.on_batch = self._on_batch

    def _report(self) -> None:
        """Progress about once a second (called after every FREECONF batch)."""
        el = time.perf_counter() - self.t_start
        if el >= self._next_report:
            self._next_report = math.floor(el) + 1.0
            c = self.checker
            self.progress(f"{self.phase}: {el:.0f} s, {c.checks} state checks "
                          f"({c.checks / el:.0f}/s), {c.motions} motion checks")

    def planner_start(self, planner, planner_name: str) -> None:
        """The run's hooks into ``planner`` for one query, before it runs: its component bridges
        (bridge.py), if this run has bridges (PRM's and PRMstar's components from the motions
        found valid, so not on a stored roadmap, whose edges the motion validator never saw),
        and PRM's connection filter (prm_filter.py)."""
        self.prm_filter = None
        if planner_name in FILTERED_PLANNERS and prm_filter.ENABLED:
            self.prm_filter = join_new_components(planner)
        if self.growth is not None and self.roadmap_planner is None:
            self.motion.on_valid = self.growth.start().add
        checked = planner_name in CHECKED_PLANNERS
        if self.bridge is None or (checked and self.roadmap_planner is not None):
            return
        self.bridge.start(planner, checked)
        self.motion.on_valid = self.bridge.checked.add if checked else None

    def planner_stop(self) -> None:
        """After the query: the hooks of :meth:`planner_start` let go (the filter's figures
        kept in ``filter_figures``)."""
        if self.bridge is not None:
            self.bridge.stop()
        if self.growth is not None:
            self.growth.stop()
        self.motion.on_valid = None
        if self.prm_filter is not None:
            for k, v in self.prm_filter.items():
                self.filter_figures[k] = self.filter_figures.get(k, 0) + v
            self.prm_filter = None

    def set_query(self, a0, a1) -> None:
        """The query's start and goal, for the milestone samplers' query bias."""
        self.query[:] = [np.asarray(a0, dtype=float), np.asarray(a1, dtype=float)]

    def ptc(self, seconds: float, clock: str = "wall", wall_s: float | None = None):
        """A timed termination condition, set at once if a callback raises; with the CPU
        clock its wall time is a safety cap and a :class:`.clock.CpuWatch` on the checker's
        batches sets it once ``seconds`` of CPU time are spent.

        No Python function goes into it: OMPL evaluates termination conditions in other
        threads too (PRM's solution checker, periodic conditions), and a thread waiting for
        the GIL while the main thread joins it would deadlock.
        """
        cap = ompl_limit(clock, seconds) if wall_s is None else wall_s  # the wall time
        ptc = ob.timedPlannerTerminationCondition(ompl_seconds(cap))
        self.checker.on_error = ptc.terminate
        if self.checker.error is not None:
            ptc.terminate()
        if clock == "cpu":
            self.checker.on_batch = CpuWatch(seconds, ptc.terminate, self._on_batch)
        return ptc

    def reraise(self) -> None:
        if self.checker.error is not None:
            raise self.checker.error

    def solve_leg(self, a0, a1, planner_name: str, params: dict, seconds: float,
                  region=None, clock: str = "wall"):
        """(status string, exact, path (k, 6) or None, goal distance). With ``region`` (a
        ``rodplan.taskspace.Resolved`` gripper pose) the goal is its PoseGoalRegion, and the
        goal distance is the pose distance of the path's end."""
        now = time.process_time if clock == "cpu" else time.perf_counter
        t_leg, t_wall = now(), time.perf_counter()
        cap = ompl_limit(clock, seconds)  # the leg's wall time, the escapes' included
        ends = [a0, a1] if region is None else [a0]
        branches = [None, None]
        if self.escape is not None:
            for i, a in enumerate(ends):
                left = seconds - (now() - t_leg)
                branches[i], info = self.escape(a, ESCAPE_SHARE * left, now)
                self.reraise()
                if info["cornered"]:
                    info.update(end="start" if i == 0 else "goal", used=branches[i] is not None)
                    self.escapes.append(info)
                    if self.progress is not None:
                        self.progress(describe_escape(info))
        seconds = max(seconds - (now() - t_leg), 1e-3)
        q0 = a0 if branches[0] is None else branches[0][-1]
        q1 = a1 if branches[1] is None else branches[1][-1]
        text, exact, P, gdist, path = self._solve_query(
            q0, q1, planner_name, params, seconds, region, clock,
            max(cap - (time.perf_counter() - t_wall), 1e-3))
        if P is None:
            return text, exact, P, gdist, path
        if branches[0] is not None:  # the path from a0: the start's branch, then the query's
            P = np.vstack([branches[0][:-1], P])
            self._add_states(path, branches[0][:-1], front=True)
        if branches[1] is not None and exact:
            P = np.vstack([P, branches[1][::-1][1:]])
            self._add_states(path, branches[1][::-1][1:], front=False)
            gdist = 0.0
        elif branches[1] is not None:
            gdist = float(np.linalg.norm(P[-1] - a1))
        P[0] = a0
        if exact and region is None:
            P[-1] = a1
        return text, exact, P, gdist, path

    def _add_states(self, path, A: np.ndarray, front: bool) -> None:
        """Put the chart points A (in order) before or after the states of the OMPL path."""
        for a in (A[::-1] if front else A):
            st = self.chart.make_state(self.space, a)  # held: the path copies st()
            if front:
                path.prepend(st())
            else:
                path.append(st())

    def _solve_query(self, a0, a1, planner_name: str, params: dict, seconds: float,
                     region=None, clock: str = "wall", wall_s: float | None = None):
        """:meth:`solve_leg` between the points the query is planned from."""
        pdef = ob.ProblemDefinition(self.si)
        if region is None:
            pdef.setStartAndGoalStates(self.chart.make_state(self.space, a0),
                                       self.chart.make_state(self.space, a1))
        else:
            pdef.addStartState(self.chart.make_state(self.space, a0))
            goal = PoseGoalRegion(self.si, self.problem.rod, region.tip, region.equilibria,
                                  self.chart)
            self._goals.append(goal)  # OMPL holds it; keep the Python side alive too
            pdef.setGoal(goal)
        if self.first_solution:
            # optimizing planners stop once the objective is satisfied: any path satisfies it
            objective = ob.PathLengthOptimizationObjective(self.si)
            objective.setCostThreshold(ob.Cost(math.inf))
            pdef.setOptimizationObjective(objective)
        self.set_query(a0, a1)
        if self.roadmap_planner is not None:
            planner = self.roadmap_planner
            set_params(planner, planner_name, dict(params))
        else:
            planner = make_planner(planner_name, self.si, params)
        set_b_planner(planner, planner_name, params, self)
        set_tree_range(planner, planner_name, params, self)
        planner.setProblemDefinition(pdef)
        ptc = self.ptc(seconds, clock, wall_s)
        level = ou.getLogLevel()  # a callback's error silences OMPL (validity._guarded)
        try:
            planner.setup()
            self.planner_start(planner, planner_name)
            status = planner.solve(ptc)
        except RodplanError:
            raise
        except RuntimeError as e:  # an ompl::Exception thrown in OMPL's own code
            raise PlanningError(f"planner {planner_name}: OMPL failed: {e}") from None
        finally:
            self.planner_stop()
            self.checker.on_batch = self._on_batch
            ou.setLogLevel(level)
        self.checker.on_error = None
        self.reraise()
        text = status.asString() if hasattr(status, "asString") else str(status)
        exact = bool(pdef.hasExactSolution())
        path = pdef.getSolutionPath() if (exact or pdef.hasApproximateSolution()) else None
        if path is None or path.getStateCount() == 0:
            return text, False, None, math.inf, None
        P = self.chart.path_to_array(path)
        # the path's ends are OMPL's copies of the start (and, if exact, goal) state: their
        # chart points are a0 and a1 up to the rounding of y = w a and back
        P[0] = a0
        if region is not None:
            return text, exact, P, pdef.getGoal().distanceGoal(path.getState(
                path.getStateCount() - 1)), path
        if exact:
            P[-1] = a1
        return text, exact, P, float(np.linalg.norm(P[-1] - a1)), path

    def simplify(self, path, seconds: float) -> np.ndarray:
        """PathSimplifier passes until none shortens the path (or time runs out); with
        B-connection no partial shortcuts (module docstring)."""
        ps = og.PathSimplifier(self.si)
        t_end = time.perf_counter() + seconds
        while time.perf_counter() < t_end:
            changed = ps.reduceVertices(path)
            self.reraise()
            if self.strategy.interpolating_shortcuts:
                changed |= ps.partialShortcutPath(path)
                self.reraise()
            changed |= ps.collapseCloseVertices(path)
            self.reraise()
            if not changed:
                break
        return self.chart.path_to_array(path)


def describe_escape(info: dict) -> str:
    """One line on an end's escape (:meth:`_Run.solve_leg`'s figures)."""
    end, used = info["end"], info["used"]
    head = (f"the {end} is in a thin part of the free set ({info['openness']:.0%} of the states "
            f"probed around it are valid)")
    if not used:
        return f"{head}: no more open state found by its escape tree in {info['seconds']:.2f} s"
    return (f"{head}: planning from a state {info['distance']:.3g} from it along its escape "
            f"tree ({info['exit_openness']:.0%} valid around it, {info['vertices']} vertices, "
            f"{info['seconds']:.2f} s)")


def arclength(P: np.ndarray) -> tuple[np.ndarray, float]:
    """s in [0, 1] by chart length along P (k, 6), and the length."""
    d = np.linalg.norm(np.diff(P, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(d)])
    total = float(cum[-1])
    return (cum / total if total > 0 else np.zeros(len(P))), total


def plan(problem: Problem, planner: str | None = None, time_limit: float | None = None,
         seed: int | None = None, simplify: bool = True, resolution: float | None = None,
         progress: Callable[[str], None] | None = None, simplify_time: float | None = None,
         stride: int | None = None, first_solution: bool = False,
         metric: str = "stable", roadmap=None, clock: str = "wall",
         escape: bool = True) -> PlanResult:
    """Plan a path for ``problem`` with an OMPL geometric planner (module docstring).

    Args:
        problem: a validated Problem (``rodplan.load_problem``).
        planner, time_limit, seed: override the problem's (planner params of the problem are
            used only with the problem's own planner).
        simplify: run OMPL's PathSimplifier on the path.
        resolution: motion-check resolution in chart units (default
            ``validity.default_resolution(rod)``).
        progress: called with a one-line message about every second during long runs.
        simplify_time: seconds allowed for simplification (default: half the time limit,
            at least 1 s).
        stride: the motion validator's first-batch stride (validity.DEFAULT_STRIDE).
        first_solution: stop optimizing planners (RRTstar, PRMstar, BITstar, ...) at their
            first exact solution instead of using the whole time limit to improve it.
        metric: the planner's metric, "stable" (moments weighted by the stable set's spread,
            the tree planners' range and the milestones' proposal learned from it,
            :mod:`.metric`) or "chart" (the plain chart, OMPL's range, uniform milestones);
            outputs are in chart units either way.
        roadmap: a stored roadmap (``roadmap.load``) PRM or LazyPRM start from; reading it,
            (for PRM on another problem) checking it again, and making the planner's graph
            from it are timed apart, in ``load_s``.
        clock: what ``time_limit`` and ``time_s`` count: "wall" (elapsed time) or "cpu" (this
            process's CPU time, all threads; with a wall-time cap of ``clock.WALL_CAP`` times
            the limit), :mod:`.clock`.
        escape: probe the start and goal of each query and, where one is cornered in a thin
            part of the free set, plan from the end of its escape tree (:mod:`.escape`).

    Returns:
        PlanResult. Raises InvalidInputError for bad arguments, PlanningError when OMPL's own
        code fails (an ``ompl::Exception`` in the planner's setup or solve), and re-raises any
        exception raised inside an OMPL callback.
    """
    name = problem.planner if planner is None else planner
    params = problem.planner_params if name == problem.planner else {}
    limit = (problem.time_limit if time_limit is None
             else checks.time_limit(time_limit, "`time_limit`"))
    if seed is None:
        seed = problem.seed
    if seed is None:
        seed = int(np.random.default_rng().integers(0, SEED_MAX + 1))
    seed = checks.seed(seed, "`seed`")
    res = check_resolution(problem, resolution)
    clock = check_clock(clock)

    result = _plan(problem, name, params, limit, seed, simplify, res, progress, simplify_time,
                   stride, first_solution, metric, roadmap, clock, escape)
    while (result.recheck_failed and roadmap is None and res / 2 >= finest_resolution(problem)
           and limit - result.time_s >= RETRY_MIN_S):
        # the motion checks passed a stretch the output's denser points do not: plan again,
        # checking motions at half the resolution, in the time that is left
        res /= 2
        why = result.message
        again = _plan(problem, name, params, limit - result.time_s, seed, simplify, res,
                      progress, simplify_time, stride, first_solution, metric, roadmap, clock,
                      escape)
        for f in ("time_s", "wall_s", "cpu_s", "simplify_s", "output_s", "checks", "check_s",
                  "motions"):
            setattr(again, f, getattr(result, f) + getattr(again, f))
        again.retries = result.retries + 1
        note = f"at resolution {2 * res:.4g}: {why}; planned again at {res:.4g}"
        again.message = f"{note}; {again.message}" if again.message else note
        result = again
    return result


#: plan() plans again at half the resolution, in the time left, when the output re-check
#: refuses a path whose motion checks passed (while at least this much time is left)
RETRY_MIN_S = 0.05


def _plan(problem, name, params, limit, seed, simplify, res, progress, simplify_time, stride,
          first_solution, metric, roadmap, clock, escape=True) -> PlanResult:
    """One plan() at motion-check resolution ``res`` (arguments checked by plan())."""
    rng = seed_rngs(seed)  # before any OMPL object of this run
    run = _Run(problem, res, rng, progress, stride, first_solution, name, metric, escape, seed)
    load_s = 0.0
    if roadmap is not None:
        from .roadmap import read_for, roadmap_planner

        t0 = time.perf_counter()
        run.roadmap_data = read_for(roadmap, name, run)
        run.reraise()
        run.roadmap_planner = roadmap_planner(name, run.roadmap_data)  # its graph: loading
        load_s = time.perf_counter() - t0
    result = PlanResult(solved=False, exact=False, status="", planner=name, seed=seed,
                        time_s=0.0, resolution=res, local_connection=problem.local_connection,
                        load_s=load_s, clock=clock)

    legs = [problem.start, *problem.goals]
    regions = goal_regions(problem)  # a leg ending at a gripper pose: any of its equilibria
    n_legs = len(legs) - 1
    raw, simp, paths = [], [], []
    exact_legs = 0
    for k in range(n_legs):
        left = limit - result.time_s
        n_escapes = len(run.escapes)
        watch = Stopwatch()
        status, exact, P, gdist, path = run.solve_leg(
            legs[k], legs[k + 1], name, params, max(left / (n_legs - k), 1e-3), regions[k],
            clock)
        if P is not None and regions[k] is not None:
            legs[k + 1] = P[-1]  # the equilibrium reached; the next leg starts there
        result.wall_s += watch.wall_s
        result.cpu_s += watch.cpu_s
        result.time_s = result.cpu_s if clock == "cpu" else result.wall_s
        result.status, result.goal_distance = status, gdist
        if P is None:
            result.message = f"no path found for leg {k + 1} of {n_legs} ({status})"
            hints = [describe_escape(e) for e in run.escapes[n_escapes:]]
            if hints:
                result.message += "; " + "; ".join(hints)
            break
        raw.append(P)
        paths.append(path)
        exact_legs += exact
        if not exact:
            result.message = (f"leg {k + 1} of {n_legs} only approximately solved: its end is "
                              f"{gdist:.4g} from the goal in the chart ({status})")
            break
    if simplify and raw:
        t0 = time.perf_counter()
        run.phase = "simplifying"
        budget = simplify_time if simplify_time is not None else max(1.0, 0.5 * limit)
        simp = [run.simplify(path, budget / len(paths)) for path in paths]
        for S, P in zip(simp, raw, strict=True):  # the same ends (solve_leg)
            S[0], S[-1] = P[0], P[-1]
        run.phase = "planning"
        result.simplify_s = time.perf_counter() - t0
    result.checks, result.check_s = run.checker.checks, run.checker.seconds
    result.motions = run.checker.motions
    result.escapes = run.escapes
    if run.bridge is not None:
        result.bridges = run.bridge.figures()
    if run.growth is not None:
        result.growth = run.growth.figures()
    if run.filter_figures:
        result.connection_filter = dict(run.filter_figures)
    if not raw:
        return result

    t0 = time.perf_counter()
    if progress is not None and t0 - run.t_start > 1.0:
        progress("checking and writing the path")
    candidates = ([(simp, True)] if simplify else []) + [(raw, False)]
    failures = []
    n_nodes = max(SHAPE_NODES, problem.freeconf.n_nodes)
    for legs_W, simplified in candidates:
        W = _join(legs_W)
        label = "simplified" if simplified else "raw"
        A, flags, why = run.strategy.densify(run.checker, problem.rod, W)
        run.reraise()
        if why:
            failures.append(f"the {label} path: {why}")
            continue
        A, flags, tips = refine(problem.pose_rod, A, flags)  # dense in the gripper's space too
        bad, why, pos = recheck(problem, A, n_nodes)
        if bad < 0 and problem.robot_check is not None:  # the arm along the output path
            joints, bad, why = track_output(problem, tips, pos)
        if bad < 0:
            break
        failures.append(f"state {bad} of {len(A)} of the {'simplified' if simplified else 'raw'}"
                        f" path failed the re-check ({why}; a = {A[bad].tolist()})")
    else:
        result.message = "; ".join([m for m in [result.message, *failures] if m])
        result.output_s = time.perf_counter() - t0
        result.recheck_failed = True
        return result
    result.solved = True
    result.exact = exact_legs == n_legs
    result.simplified = simplified
    result.waypoints = W
    result.path, result.is_waypoint = A, flags
    result.s, result.path_length_a = arclength(A)
    result.tips = tips
    if problem.robot_check is not None:
        result.joints = joints
    result.gripper = problem.base_pose[None, :, :] @ result.tips
    R, t = problem.base_pose[:3, :3], problem.base_pose[:3, 3]
    result.positions = pos @ R.T + t
    if failures:  # the simplified path failed, the raw one is used
        note = failures[0] + "; the unsimplified path is used"
        result.message = f"{result.message}; {note}" if result.message else note
    result.output_s = time.perf_counter() - t0
    return result


def recheck(problem: Problem, A: np.ndarray, n_nodes: int) -> tuple[int, str, np.ndarray]:
    """Validate output states again: FREECONF, and Theorem 7 at the tighter ``RECHECK_RTOL``.

    Returns (index of the first failing state or -1, its reason, centre lines (k, n, 3) in
    the base frame at RECHECK_RTOL).
    """
    ok, _ = problem.freeconf.check_batch(A)
    stable, s_first, _, pos = problem.rod.shapes(A, n_nodes, rtol=RECHECK_RTOL)
    if np.all(ok & stable):
        return -1, "", pos
    bad = int(np.argmax(~(ok & stable)))
    if not ok[bad]:
        return bad, problem.freeconf.check(A[bad]).reason, pos
    t = s_first[bad] / problem.rod.length
    return bad, (f"unstable at t = {t:.4g} at rtol {RECHECK_RTOL:g} (a conjugate point "
                 "FREECONF's faster verdict missed)"), pos


def track_output(problem: Problem, tips: np.ndarray, pos: np.ndarray):
    """The arm's joints along the output path from the start's (``RobotCheck.track``):
    (joints, index of the first failing state or -1, why)."""
    R, t = problem.base_pose[:3, :3], problem.base_pose[:3, 3]
    check = problem.robot_check
    joints, bad, why = check.track(problem.base_pose @ tips, pos @ R.T + t, check.q_ref)
    return joints, bad, (f"the arm along the path: {why}" if bad >= 0 else "")


def _join(legs_W: list[np.ndarray]) -> np.ndarray:
    """Concatenate the legs' vertex lists, dropping each joint's repeated vertex."""
    out = [legs_W[0]]
    for W in legs_W[1:]:
        out.append(W[1:] if np.array_equal(W[0], out[-1][-1]) else W)
    return np.vstack(out)
