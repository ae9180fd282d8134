"""The planar rod's problem files and FREECONF (paper section 3).

Problem file (the keys of a 3-D problem file, with these differences)::

    rod: {planar: true, stiffness: 1.0, radius: 0.01, length: 1.0}   # one bending stiffness c
    sampling: {moment_max: 6.283185307, force_max: 100.0}   # |m| <= moment_max, |f1|, |f2| <=
    start: [m, f1, f2]          # force_max; the moment about the plane's normal and the force in
    goal:  [m, f1, f2]          # the plane at the base, in the base frame (the 3-D chart's
    via:   [[m, f1, f2], ...]   # (a3, a4, a5); the paper's p(0) is (f1, f2, m))
    obstacles: [{type: circle, radius: 0.1, position: [x, y]},
                {type: box, size: [w, h], position: [x, y], angle: 0.0},
                {type: polygon, vertices: [[x, y], ...]}]

``planner``, ``seed`` are as for the 3-D rod; ``local_connection`` is A only; there is no
``base_pose`` (the base frame is the world's plane). A planar file with 3-D keys (three
stiffnesses, six-number chart points, 3-D obstacle types, base_pose) is bad input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import checks
from .checks import show as _show
from .collision.planar import PlanarCollision, planar_obstacles_from_spec
from .collision.sampling import curvature_bound
from .errors import InvalidInputError, ProblemError
from .freeconf import FreeConfResult, ValidityTest, collision_result, without_collisions
from .mechanics.planar import PlanarRod, as_planar_points
from .mechanics.rod import CHART_TOL
from .problem import Problem, _fail, _number, _vector, problem_from_dict, validate

_TOP_KEYS = ("rod", "sampling", "start", "goal", "via", "planner", "local_connection",
             "obstacles", "seed")
_ROD_KEYS = ("planar", "stiffness", "radius", "length")


def is_planar(data) -> bool:
    """Does the problem file's mapping describe a planar rod (``rod: {planar: ...}``)?"""
    return (isinstance(data, dict) and isinstance(data.get("rod"), dict)
            and "planar" in data["rod"])


def embed(A: np.ndarray) -> np.ndarray:
    """Planar chart points (k, 3) -> the 3-D chart's (k, 6) = (0, 0, m, f1, f2, 0)."""
    A = np.atleast_2d(A)
    out = np.zeros((len(A), 6))
    out[:, 2:5] = A
    return out


class PlanarFreeConf(ValidityTest):
    """FREECONF of the planar rod: in the chart (not straight), stable (no conjugate point of
    the planar Jacobi system), free of self-collision and 2-D obstacles. The same interface
    and reasons as :class:`rodplan.freeconf.FreeConf`."""

    dim = 3

    def __init__(self, rod: PlanarRod, collision: PlanarCollision | None = None,
                 n_nodes: int | None = None):
        self.rod = rod
        self.collision = collision
        if n_nodes is None:
            n_nodes = collision.n_nodes if collision is not None else 2
        self.n_nodes = int(n_nodes)
        self._c3 = (rod.stiffness,) * 3

    def nodes_for(self, A: np.ndarray) -> int:
        """Nodes for the curvature bound of the points (the 3-D bound on the embedded points:
        h = m^2 / 2c + f1 and |f| are conserved)."""
        if self.collision is None:
            return self.n_nodes
        kappa = float(np.max(curvature_bound(self._c3, embed(A)), initial=0.0))
        return max(self.n_nodes, self.collision.nodes_for(kappa))

    def _shape(self, A):
        return self.rod.shapes(A, self.nodes_for(A))

    def check(self, a) -> FreeConfResult:
        A, single = as_planar_points(a)
        if not single:
            raise InvalidInputError("`a` must be one chart point (3,); use check_batch")
        nu = self.rod.abnormal_distance(A[0])
        if nu <= CHART_TOL:
            return FreeConfResult(False, None, f"outside the chart: |(u, u')(0)| = {nu:.3g} <= "
                                  f"{CHART_TOL:g} (a nearly straight rod, the abnormal set)")
        stable, s_first, tips, pos = self._shape(A)
        if not stable[0]:
            t = s_first[0] / self.rod.length
            return FreeConfResult(False, None, f"unstable at t = {t:.4g} (conjugate point of "
                                  "the planar Jacobi system)")
        return collision_result(self.collision, pos[0], tips[0])

    def check_batch(self, A, screen: bool = True) -> tuple[np.ndarray, np.ndarray]:
        A, _ = as_planar_points(A)
        ok, _, tips, pos = self._shape(A)
        return without_collisions(self.collision, ok, pos), tips

    def clearance(self, a):
        A, _ = as_planar_points(a)
        if self.collision is None or not self.rod.in_chart(A[0]):
            return None
        stable, _, _, pos = self._shape(A[:1])
        return self.collision.clearance(pos[0]) if stable[0] else None


@dataclass(frozen=True, eq=False)
class PlanarProblem(Problem):
    """A planning problem for the planar rod: the fields of :class:`Problem` with (3,) chart
    points and :class:`~rodplan.collision.planar.PlanarObstacle` obstacles."""

    via: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    dim = 3
    n_moments = 1

    @cached_property
    def collision(self):
        if self.rod.radius == 0.0 and not self.obstacles:
            return None
        return PlanarCollision(self.rod.radius, self.rod.length, list(self.obstacles))

    @cached_property
    def freeconf(self) -> PlanarFreeConf:
        return PlanarFreeConf(self.rod, self.collision)

    @property
    def half_widths(self) -> np.ndarray:
        return np.array([self.moment_max, self.force_max, self.force_max])

    @property
    def goals(self) -> np.ndarray:
        return np.vstack([self.via.reshape(-1, 3), self.goal[None, :]])

    @property
    def pose_rod(self):
        return _PoseTips(self.rod)


class _PoseTips:
    """The planar rod's tips as (k, 4, 4) poses in the plane z = 0 (for code that works with
    gripper poses: ``.tip(A)``, ``.length``)."""

    def __init__(self, rod: PlanarRod):
        self.length = rod.length
        self._rod = rod

    def tip(self, A) -> np.ndarray:
        return self._rod.tip_pose(A)


def _point(value, key: str) -> np.ndarray:
    if not (isinstance(value, (list, tuple)) and len(value) == 3):
        raise _fail(key, "a planar rod's chart point must be 3 numbers [m, f1, f2]", value)
    return _vector(value, key, 3)


def planar_problem_from_dict(top: dict, base_dir: str | None = None, *,
                             check_states: bool = True) -> PlanarProblem:
    """A validated PlanarProblem from a problem file's mapping (module docstring)."""
    checks.keys(top, "", _TOP_KEYS, required=("sampling", "start", "goal"),
                context=" for a planar rod", error=ProblemError)
    rod_d = top["rod"]
    checks.keys(rod_d, "rod", _ROD_KEYS, context=" for a planar rod", error=ProblemError)
    if rod_d["planar"] is not True:
        raise _fail("rod.planar", "must be true (leave it out for a 3-D rod)", rod_d["planar"])
    for k in ("stiffness", "radius"):
        if k not in rod_d:
            raise ProblemError(f"rod.{k}: missing (required)")
    c = rod_d["stiffness"]
    if isinstance(c, (list, tuple)):
        raise ProblemError(f"rod.stiffness: a planar rod has one bending stiffness (a number "
                           f"> 0), got {_show(c)}")
    rod = PlanarRod(_number(c, "rod.stiffness"), _number(rod_d["radius"], "rod.radius",
                                                         strict=False),
                    _number(rod_d.get("length", 1.0), "rod.length"))
    if top.get("local_connection", "A") != "A":
        raise _fail("local_connection", "must be A for a planar rod", top["local_connection"])
    # the keys a planar file shares with a 3-D one: parsed and checked by the 3-D loader
    shared = problem_from_dict(
        {"rod": {"stiffness": [1.0, 1.0, 1.0], "radius": 0.0}, "sampling": top["sampling"],
         "start": [0.0] * 6, "goal": [0.0] * 6,
         **{k: top[k] for k in ("planner", "seed") if k in top}},
        base_dir, check_states=False)
    via_d = top.get("via") or []
    if not isinstance(via_d, list):
        raise _fail("via", "must be a list of chart points [[m, f1, f2], ...]", via_d)
    problem = PlanarProblem(
        rod=rod, moment_max=shared.moment_max, force_max=shared.force_max,
        start=_point(top["start"], "start"), goal=_point(top["goal"], "goal"),
        via=np.array([_point(v, f"via[{i}]") for i, v in enumerate(via_d)]).reshape(-1, 3),
        planner=shared.planner, planner_params=shared.planner_params,
        time_limit=shared.time_limit, local_connection="A",
        obstacles=tuple(planar_obstacles_from_spec(top.get("obstacles"))), seed=shared.seed)
    return validate(problem, check_states=check_states)

