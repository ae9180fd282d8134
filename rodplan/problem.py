"""Problem files (the README's Problem files): YAML -> a validated :class:`Problem`.

Strict: unknown keys, unknown planners or planner parameters, malformed values, non-positive
stiffness, and a start, goal or via point that is outside the sampling box or the chart A,
unstable or in collision all raise :class:`~rodplan.errors.ProblemError` with one line that
names the key and the value found, e.g.::

    rod.stiffness: must be three finite numbers > 0, got [1.0, -1.0, 1.0]
    goal: not a valid configuration: unstable at t = 0.6311 (conjugate point, Theorem 7); got [...]
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

import numpy as np

from . import checks
from .checks import SEED_MAX as SEED_MAX
from .errors import InvalidInputError, ProblemError
from .freeconf import FreeConf
from .mechanics import Rod
from .motion import LOCAL_CONNECTIONS as _STRATEGIES
from .problem_file import finite_float, load_yaml
from .tolerances import RECHECK_RTOL, box_half_widths

#: local connection strategies (paper section 5.5): straight lines in the chart A, or in B
LOCAL_CONNECTIONS = tuple(_STRATEGIES)
DEFAULT_PLANNER = "PRM"
DEFAULT_TIME_LIMIT = 10.0
#: RECHECK_RTOL (rodplan.tolerances): the stricter stability check of start, goal, via points
#: and every output state
#: largest half width of the sampling box: OMPL's distances are square roots of sums of
#: squared coordinate differences, which overflow to inf from about 2.7e153 (six coordinates,
#: differences up to twice the bound); 1e100 keeps them finite with room to spare. Chart points
#: that large are never stable (the rod would wind about 1e99 times), so no box worth planning
#: in is refused.
SAMPLING_MAX = 1e100

_KEYS = {
    "": ("rod", "sampling", "start", "goal", "via", "planner", "local_connection", "obstacles",
         "base_pose", "seed", "execution", "robot", "gravity"),
    "rod": ("stiffness", "material", "radius", "length", "weight", "density"),
    "sampling": ("moment_max", "force_max"),
    "planner": ("name", "params", "time_limit"),
    "base_pose": ("position", "quaternion"),
}
_REQUIRED = {
    "": ("rod", "start", "goal"),
    "sampling": ("moment_max", "force_max"),
}


def _fail(key: str, what: str, value) -> ProblemError:
    return checks.fail(key, what, value, ProblemError)


def _number(value, key: str, *, strict: bool = True) -> float:
    return checks.number(value, key, strict=strict, error=ProblemError)


def _vector(value, key: str, n: int) -> np.ndarray:
    if not (isinstance(value, (list, tuple)) and len(value) == n
            and all(finite_float(x) is not None for x in value)):
        raise _fail(key, f"must be a list of {n} finite numbers", value)
    return np.array([float(x) for x in value])


def _box_bound(value, key: str) -> float:
    x = _number(value, key)
    if x > SAMPLING_MAX:
        raise _fail(key, f"must be a finite number > 0 and <= {SAMPLING_MAX:g}", value)
    return x


def _mapping(value, key: str) -> dict:
    if not isinstance(value, dict):
        raise _fail(key, "must be a mapping", value)
    return checks.keys(value, key, _KEYS[key], required=_REQUIRED.get(key, ()),
                       error=ProblemError)


@dataclass(frozen=True, eq=False)
class Problem:
    """A planning problem: the rod, the box, start, goal and via points, the planner, obstacles.

    Attributes:
        rod: the rod.
        moment_max, force_max: the sampling box, |a1..3| <= moment_max, |a4..6| <= force_max.
        start, goal: (6,) chart points; via: (k, 6) intermediate goals, visited in order.
        planner: OMPL geometric planner class name; planner_params: its ``params()``.
        time_limit: seconds for the whole plan (split over the legs when there are via points).
        local_connection: 'A' (straight lines in the chart) or 'B' (straight lines in B, the
            rod following by continuation), paper section 5.5.
        obstacles: ``rodplan.collision.Obstacle`` objects in the world frame.
        base_pose: (4, 4) world <- base gripper.
        strain_limit: a ``rodplan.taskspace.StrainLimit`` (``rod.material.yield_strain``) or
            None.
        resolved: ``rodplan.taskspace.Resolved`` for each start, via point or goal given as a
            gripper pose or a wrench (what it was and the chart point it became).
        seed: None or an int in [0, SEED_MAX].
        source: the problem file, if loaded from one.
    """

    rod: Rod
    moment_max: float
    force_max: float
    start: np.ndarray
    goal: np.ndarray
    via: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    planner: str = DEFAULT_PLANNER
    planner_params: dict = field(default_factory=dict)
    time_limit: float = DEFAULT_TIME_LIMIT
    local_connection: str = "A"
    obstacles: tuple = ()
    base_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    seed: int | None = None
    source: str | None = None
    strain_limit: object = None
    resolved: tuple = ()
    execution: object = None  # rodplan.timing.Execution or None
    robot: object = None  # rodplan.robot.Arm or None
    #: coordinates of a chart point, of which the first n_moments are moments
    dim: ClassVar[int] = 6
    n_moments: ClassVar[int] = 3

    @cached_property
    def robot_check(self):
        """The arm's part of validity (``rodplan.robot.check.RobotCheck``, its start joints
        set from the start), or None without a robot."""
        if self.robot is None:
            return None
        from .robot.check import RobotCheck

        check = RobotCheck(self.robot, self.rod, self.base_pose, self.obstacles,
                           self.freeconf.nodes_for)
        check.set_start(self.start)
        return check

    @cached_property
    def collision(self):
        """The collision checker (None when the rod has radius 0 and there are no obstacles)."""
        if self.rod.radius == 0.0 and not self.obstacles:
            return None
        from .collision import RodCollision

        return RodCollision(self.rod.radius, self.rod.length, list(self.obstacles),
                            self.base_pose)

    @cached_property
    def freeconf(self) -> FreeConf:
        """FREECONF of this problem (stability, self-collision, obstacles)."""
        return FreeConf(self.rod, self.collision, strain=self.strain_limit)

    @property
    def half_widths(self) -> np.ndarray:
        """(6,) half widths of the sampling box."""
        return box_half_widths(self.moment_max, self.force_max)

    @property
    def goals(self) -> np.ndarray:
        """(k + 1, 6): the via points, then the goal."""
        return np.vstack([self.via.reshape(-1, 6), self.goal[None, :]])

    @property
    def pose_rod(self):
        """The rod as far as tip poses go: ``.tip(A)`` -> (k, 4, 4) in the base frame and
        ``.length`` (the planar rod's tips are (x, y, theta); PlanarProblem adapts them)."""
        return self.rod

    def replace(self, **changes) -> Problem:
        """A copy with some fields changed (validated again)."""
        return validate(dataclasses.replace(self, **changes))

    def points(self) -> list[tuple[str, np.ndarray]]:
        """[(key, a)] for the start, each via point and the goal."""
        return [("start", self.start), *[(f"via[{i}]", a) for i, a in enumerate(self.via)],
                ("goal", self.goal)]


def validate(problem: Problem, *, check_states: bool = True) -> Problem:
    """Check a Problem's fields (ProblemError naming the field); returns the problem.

    check_states: also require the start, via points and goal to lie in the box and to be
    valid configurations (FREECONF).

    Loads OMPL (the planner and its parameters are checked by OMPL's registry).
    """
    p = problem
    _box_bound(p.moment_max, "sampling.moment_max")
    _box_bound(p.force_max, "sampling.force_max")
    # The planner's name and params are checked against the installed OMPL's own planners,
    # so validating (and loading) a problem loads OMPL here, once per process (about 1 s).
    from .planning.registry import check_params

    if not isinstance(p.planner, str):
        raise _fail("planner.name", "must be a planner name", p.planner)
    try:
        check_params(p.planner, p.planner_params)
    except InvalidInputError as e:
        key = "planner.name" if str(e).startswith("unknown planner") else "planner.params"
        raise ProblemError(f"{key}: {e}") from None
    checks.time_limit(p.time_limit, "planner.time_limit", error=ProblemError)
    if p.local_connection not in LOCAL_CONNECTIONS:
        raise _fail("local_connection", f"must be one of {', '.join(LOCAL_CONNECTIONS)}",
                    p.local_connection)
    if p.seed is not None:
        checks.seed(p.seed, "seed", error=ProblemError)
    if check_states:
        for key, a in p.points():
            _check_state(p, key, a)
    return p


def state_verdict(p: Problem, a) -> tuple[bool, str]:
    """(valid, reason) for a chart point of problem p: inside the sampling box, then FREECONF
    (chart, stability, collision), then Theorem 7 again at ``RECHECK_RTOL``."""
    a = np.asarray(a, dtype=float)
    outside = np.flatnonzero(np.abs(a) > p.half_widths)
    if len(outside):
        i = int(outside[0])
        key, bound = (("sampling.moment_max", p.moment_max) if i < p.n_moments
                      else ("sampling.force_max", p.force_max))
        return False, f"a{i + 1} = {a[i]:g} lies outside the sampling box ({key} = {bound:g})"
    res = p.freeconf.check(a)
    if not res.ok:
        return False, res.reason
    stable, s_first, _, _ = p.rod.shapes(a[None, :], 2, rtol=RECHECK_RTOL)
    if not stable[0]:
        return False, (f"unstable at t = {s_first[0] / p.rod.length:.4g} (conjugate point, "
                       f"Theorem 7, found at rtol {RECHECK_RTOL:g})")
    if p.robot_check is not None:
        return p.robot_check.verdict(a)
    return True, "valid"


def _check_state(p: Problem, key: str, a: np.ndarray) -> None:
    a = np.asarray(a, dtype=float)
    if a.shape != (p.dim,) or not np.all(np.isfinite(a)):
        raise _fail(key, f"must be {p.dim} finite numbers", a)
    ok, why = state_verdict(p, a)
    if not ok:
        raise _fail(key, f"not a valid configuration: {why}", a)


def problem_from_dict(data, base_dir: str | None = None, *, check_states: bool = True) -> Problem:
    """A validated Problem from the problem file's mapping."""
    from .planar_problem import is_planar, planar_problem_from_dict

    if is_planar(data):  # the planar rod of paper section 3 (rodplan.planar_problem)
        return planar_problem_from_dict(data, base_dir, check_states=check_states)
    top = _mapping(data, "")
    from . import taskspace
    from .collision import obstacles_from_spec, pose_from_spec
    from .weight import weight_from_spec

    rod_d = _mapping(top["rod"], "rod")
    stiffness, radius, length, strain_limit = taskspace.rod_from_spec(rod_d, _number, _vector)
    base_d = top.get("base_pose")
    if base_d is None:
        base_pose = np.eye(4)
    else:
        _mapping(base_d, "base_pose")
        base_pose = pose_from_spec(base_d, "base_pose", position_required=False)
    weight, gravity = weight_from_spec(rod_d, top, radius)  # rodplan.weight
    rod = Rod(stiffness, radius, length, weight=weight, gravity=gravity, base_pose=base_pose)
    if strain_limit is not None and weight:  # the strains of a rod with weight (its load)
        strain_limit = dataclasses.replace(strain_limit, load=tuple(rod.load.tolist()),
                                           length=rod.length)

    if "sampling" in top:
        box = _mapping(top["sampling"], "sampling")
        moment_max = _box_bound(box["moment_max"], "sampling.moment_max")
        force_max = _box_bound(box["force_max"], "sampling.force_max")
    else:  # the paper's box in the rod's own units
        from .tipmap import default_box

        moment_max, force_max = default_box(rod)[[0, 3]].tolist()

    via_d = top.get("via") or []
    if not isinstance(via_d, list):
        raise _fail("via", "must be a list of chart points [[a1, ..., a6], ...]", via_d)
    # chart points, or a gripper pose / a wrench (rodplan.taskspace), resolved below
    specs = [taskspace.parse_point(top["start"], "start", _vector, base_dir),
             *[taskspace.parse_point(v, f"via[{i}]", _vector, base_dir)
               for i, v in enumerate(via_d)],
             taskspace.parse_point(top["goal"], "goal", _vector, base_dir)]
    start = goal = np.zeros(6)
    via = np.zeros((len(via_d), 6))

    planner_d = _mapping(top.get("planner") or {}, "planner")
    name = planner_d.get("name", DEFAULT_PLANNER)
    if not isinstance(name, str):
        raise _fail("planner.name", "must be a planner name", name)
    params = planner_d.get("params") or {}
    if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
        raise _fail("planner.params", "must be a mapping of parameter names to values", params)
    for k, v in params.items():
        if not isinstance(v, (bool, int, float, str)):
            raise _fail(f"planner.params.{k}", "must be a number, a bool or a string", v)
    time_limit = checks.time_limit(planner_d.get("time_limit", DEFAULT_TIME_LIMIT),
                                   "planner.time_limit", error=ProblemError)

    local_connection = top.get("local_connection", "A")

    obstacles = tuple(obstacles_from_spec(top.get("obstacles"), base_dir))

    execution = robot = None
    if top.get("execution") is not None:
        from .timing import Execution

        execution = Execution.from_spec(top["execution"])
    if top.get("robot") is not None:
        from .robot import Arm

        robot = Arm.from_spec(top["robot"], base_dir)
    problem = Problem(
        rod=rod, moment_max=moment_max, force_max=force_max, start=start, goal=goal, via=via,
        planner=name, planner_params=dict(params), time_limit=time_limit,
        local_connection=local_connection, obstacles=obstacles, base_pose=base_pose,
        seed=top.get("seed"), strain_limit=strain_limit, execution=execution, robot=robot,
    )
    validate(problem, check_states=False)
    problem = taskspace.resolve_points(problem, specs)
    return validate(problem, check_states=check_states)


def load_problem(path, *, check_states: bool = True) -> Problem:
    """Read and validate a problem file; ProblemError (one line) on any bad input.

    check_states: False skips the FREECONF test of start, via points and goal (``rodplan
    check`` reports on them itself).
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as e:
        raise ProblemError(f"{path}: cannot read the problem file ({e.strerror})") from None
    except UnicodeDecodeError as e:
        line = e.object[: e.start].count(b"\n") + 1
        raise ProblemError(f"{path}: not a text file in UTF-8 (byte 0x{e.object[e.start]:02x} "
                           f"at line {line}, offset {e.start})") from None
    data = load_yaml(text, path)  # bounded and strict (rodplan.problem_file)
    if data is None:
        raise ProblemError(f"{path}: the problem file is empty")
    problem = problem_from_dict(data, os.path.dirname(os.path.abspath(path)),
                                check_states=check_states)
    return dataclasses.replace(problem, source=path)
