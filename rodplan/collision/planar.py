"""Collision in the plane for the planar rod: self-collision and 2-D obstacles.

Obstacles (problem-file form, in the base frame = the world's plane)::

    {type: circle, radius: R, position: [x, y]}
    {type: box, size: [w, h], position: [x, y], angle: 0.0}   # full side lengths; angle [rad]
    {type: polygon, vertices: [[x, y], ...]}                  # a simple polygon (>= 3 vertices,
                                                              # convex or not), a solid region

The rod is the chain of capsules of radius r + delta around the chords of its centre line
(:mod:`rodplan.collision.sampling`, as for the 3-D rod: the same node rule, the same
self-collision test, which is exact in the plane z = 0). A capsule touches an obstacle iff
its chord comes within r + delta of it: for a circle the distance from the centre to the
chord is at most R + r + delta; for a box or polygon the chord meets the region (an endpoint
inside, even-odd rule) or comes within r + delta of one of its edges. All of it is exact
segment geometry in numba (geometry.seg_seg and _point_seg2 with z = 0), no approximation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import checks
from ..errors import InvalidInputError, ProblemError
from . import geometry as _g
from .checker import Clearance, ObstacleHit, RodCollision

PLANAR_OBSTACLE_TYPES = ("circle", "box", "polygon")
_KEYS = {"circle": ("type", "radius", "position"), "box": ("type", "size", "position", "angle"),
         "polygon": ("type", "vertices")}
K_CIRCLE, K_POLYGON = 0, 1


@dataclass(frozen=True, eq=False)
class PlanarObstacle:
    """A circle (``centre``, ``radius``) or a polygon (``vertices`` (m, 2), a box's four
    corners for kind 'box'), in the plane."""

    kind: str
    vertices: np.ndarray  # (m, 2); a circle: its centre (1, 2)
    radius: float = 0.0

    @classmethod
    def circle(cls, radius: float, position) -> PlanarObstacle:
        return cls("circle", np.asarray(position, float).reshape(1, 2), float(radius))

    @classmethod
    def box(cls, size, position, angle: float = 0.0) -> PlanarObstacle:
        w, h = 0.5 * np.asarray(size, float)
        c, s = math.cos(angle), math.sin(angle)
        local = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
        R = np.array([[c, -s], [s, c]])
        return cls("box", local @ R.T + np.asarray(position, float))

    @classmethod
    def polygon(cls, vertices) -> PlanarObstacle:
        return cls("polygon", np.asarray(vertices, float).reshape(-1, 2))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = self.vertices.min(axis=0) - self.radius
        hi = self.vertices.max(axis=0) + self.radius
        return lo, hi


def _real(x) -> bool:
    return checks.is_real(x) and math.isfinite(x)


def _pair(v, key: str) -> np.ndarray:
    if not (isinstance(v, (list, tuple)) and len(v) == 2 and all(_real(x) for x in v)):
        raise ProblemError(f"{key}: must be a list of 2 finite numbers [x, y], got {v!r}")
    return np.array(v, float)


def planar_obstacle_from_spec(spec, i: int) -> PlanarObstacle:
    key = f"obstacles[{i}]"
    if not isinstance(spec, dict):
        raise ProblemError(f"{key}: must be a mapping, got {spec!r}")
    kind = spec.get("type")
    if kind not in PLANAR_OBSTACLE_TYPES:
        raise ProblemError(f"{key}.type: must be one of {', '.join(PLANAR_OBSTACLE_TYPES)} for "
                           f"a planar rod, got {kind!r}")
    for k in spec:
        if k not in _KEYS[kind]:
            raise ProblemError(f"{key}.{k}: unknown key {k!r} for a planar {kind}; valid keys: "
                               f"{', '.join(_KEYS[kind])}")
    for k in _KEYS[kind]:
        if k not in spec and k != "angle":
            raise ProblemError(f"{key}.{k}: missing (required for a planar {kind})")
    if kind == "circle":
        r = spec["radius"]
        if not _real(r) or r <= 0:
            raise ProblemError(f"{key}.radius: must be a finite number > 0, got {r!r}")
        return PlanarObstacle.circle(r, _pair(spec["position"], f"{key}.position"))
    if kind == "box":
        size = _pair(spec["size"], f"{key}.size")
        if np.any(size <= 0):
            raise ProblemError(f"{key}.size: must be two numbers > 0, got {spec['size']!r}")
        angle = spec.get("angle", 0.0)
        if not _real(angle):
            raise ProblemError(f"{key}.angle: must be a finite number (radians), got {angle!r}")
        return PlanarObstacle.box(size, _pair(spec["position"], f"{key}.position"), angle)
    V = spec["vertices"]
    if not isinstance(V, (list, tuple)) or len(V) < 3:
        raise ProblemError(f"{key}.vertices: must be a list of >= 3 points [x, y], got {V!r}")
    pts = np.array([_pair(v, f"{key}.vertices[{j}]") for j, v in enumerate(V)])
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    if abs(area) <= 1e-12:
        raise ProblemError(f"{key}.vertices: the polygon has no area, got {V!r}")
    return PlanarObstacle.polygon(pts)


def planar_obstacles_from_spec(specs) -> list[PlanarObstacle]:
    """The problem file's ``obstacles:`` list for a planar rod (ProblemError on bad input)."""
    if specs is None:
        return []
    if not isinstance(specs, (list, tuple)):
        raise ProblemError(f"obstacles: must be a list, got {specs!r}")
    return [planar_obstacle_from_spec(s, i) for i, s in enumerate(specs)]


# ---- kernels ----
_jit = _g._jit


@_jit
def _inside(x, y, V, lo, hi):
    """Even-odd rule: is (x, y) inside the polygon V[lo:hi]?"""
    inside = False
    m = hi - lo
    for e in range(m):
        ax, ay = V[lo + e, 0], V[lo + e, 1]
        bx, by = V[lo + (e + 1) % m, 0], V[lo + (e + 1) % m, 1]
        if (ay > y) != (by > y):
            xc = ax + (y - ay) * (bx - ax) / (by - ay)
            if x < xc:
                inside = not inside
    return inside


@_jit
def _seg_obstacle_dist(P, i, kind, V, lo, hi, R):
    """Distance from chord i of P (n, 3) to obstacle o: a circle (centre V[lo], radius R;
    negative inside) or the polygon V[lo:hi] (0 if the chord meets it)."""
    p0 = P[i]
    p1 = P[i + 1]
    q0 = np.zeros(3)
    q1 = np.zeros(3)
    if kind == K_CIRCLE:
        q0[0], q0[1] = V[lo, 0], V[lo, 1]
        return math.sqrt(_g._point_seg2(q0, p0, p1)) - R
    if _inside(p0[0], p0[1], V, lo, hi) or _inside(p1[0], p1[1], V, lo, hi):
        return 0.0
    best = 1e300
    m = hi - lo
    for e in range(m):
        q0[0], q0[1] = V[lo + e, 0], V[lo + e, 1]
        q1[0], q1[1] = V[lo + (e + 1) % m, 0], V[lo + (e + 1) % m, 1]
        d2, _, _ = _g.seg_seg(p0, p1, q0, q1)
        if d2 < best:
            best = d2
    return math.sqrt(best)


@_jit
def first_hit(P, kind, V, start, R, blo, bhi, r):
    """(obstacle, chord) of the first chord (lowest obstacle index, then lowest chord) within
    r of an obstacle, or (-1, -1). P: (n, 3) centre line in the plane z = 0."""
    n = P.shape[0]
    for o in range(kind.shape[0]):
        for i in range(n - 1):
            x0, x1 = min(P[i, 0], P[i + 1, 0]), max(P[i, 0], P[i + 1, 0])
            y0, y1 = min(P[i, 1], P[i + 1, 1]), max(P[i, 1], P[i + 1, 1])
            if x1 < blo[o, 0] - r or x0 > bhi[o, 0] + r or y1 < blo[o, 1] - r \
                    or y0 > bhi[o, 1] + r:
                continue
            if _seg_obstacle_dist(P, i, kind[o], V, start[o], start[o + 1], R[o]) < r:
                return o, i
    return -1, -1


@_jit
def hits_batch(P, kind, V, start, R, blo, bhi, r, out):
    for k in range(P.shape[0]):
        o, _ = first_hit(P[k], kind, V, start, R, blo, bhi, r)
        out[k] = o >= 0


@_jit
def nearest(P, kind, V, start, R):
    """(distance of the chord chain to the nearest obstacle, its index, chord)."""
    best = 1e300
    bo = -1
    bi = -1
    for o in range(kind.shape[0]):
        for i in range(P.shape[0] - 1):
            d = _seg_obstacle_dist(P, i, kind[o], V, start[o], start[o + 1], R[o])
            if d < best:
                best = d
                bo = o
                bi = i
    return best, bo, bi


class PlanarCollision(RodCollision):
    """The collision checker of the planar rod: RodCollision's self-collision (exact for
    centre lines in the plane z = 0) and 2-D obstacles (module docstring).

    Args:
        rod_radius, length, n_nodes, delta: as for RodCollision.
        obstacles: :class:`PlanarObstacle` objects in the base frame.
    """

    def __init__(self, rod_radius: float, length: float = 1.0, obstacles=(),
                 n_nodes: int | None = None, delta: float | None = None):
        super().__init__(rod_radius, length, (), None, n_nodes=n_nodes, delta=delta)
        self.planar_obstacles = list(obstacles)
        for k, o in enumerate(self.planar_obstacles):
            if not isinstance(o, PlanarObstacle):
                raise InvalidInputError(f"`obstacles[{k}]` must be a PlanarObstacle, got {o!r}")
        N = len(self.planar_obstacles)
        self._pkind = np.array([K_CIRCLE if o.kind == "circle" else K_POLYGON
                                for o in self.planar_obstacles], np.int64)
        counts = [len(o.vertices) for o in self.planar_obstacles]
        self._pstart = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._pV = (np.vstack([o.vertices for o in self.planar_obstacles]) if N
                    else np.zeros((0, 2)))
        self._pR = np.array([o.radius for o in self.planar_obstacles], float)
        b = [o.bounds() for o in self.planar_obstacles]
        self._pblo = np.array([x[0] for x in b]).reshape(N, 2)
        self._pbhi = np.array([x[1] for x in b]).reshape(N, 2)

    def __repr__(self) -> str:
        return (f"PlanarCollision(radius={self.radius:g}, length={self.length:g}, "
                f"obstacles={len(self.planar_obstacles)}, delta={self.delta:.3g})")

    def _args(self):
        return self._pkind, self._pV, self._pstart, self._pR, self._pblo, self._pbhi

    def obstacle_collision(self, positions) -> ObstacleHit | None:
        P = self._as_lines(positions, batch=False)
        if not self.planar_obstacles:
            return None
        o, i = first_hit(P, *self._args(), self.r_eff)
        if o < 0:
            return None
        return ObstacleHit(int(o), self.planar_obstacles[o].kind, (i + 0.5) * self._ds(len(P)))

    def explain(self, positions) -> str | None:
        hit = self.self_collision(positions)
        if hit is not None:
            return hit.reason()
        ob = self.obstacle_collision(positions)
        return None if ob is None else ob.reason()

    def collides_batch(self, positions) -> np.ndarray:
        P = self._as_lines(positions, batch=True)
        out = self._self_batch(P)
        if self.planar_obstacles and not out.all():
            idx = np.flatnonzero(~out)
            hit = np.zeros(len(idx), np.bool_)
            hits_batch(np.ascontiguousarray(P[idx]), *self._args(), self.r_eff, hit)
            out[idx] = hit
        return out

    def obstacle_clearance(self, positions) -> tuple[float, int, float]:
        """(distance of the tube to the nearest obstacle (<= 0 touching; a chord crossing a
        polygon counts 0), its index, s there); (inf, -1, nan) without obstacles."""
        P = self._as_lines(positions, batch=False)
        if not self.planar_obstacles:
            return np.inf, -1, np.nan
        d, o, i = nearest(P, self._pkind, self._pV, self._pstart, self._pR)
        return float(d - self.radius), int(o), (i + 0.5) * self._ds(len(P))

    def clearance(self, positions) -> Clearance:
        d_obs, k, s = self.obstacle_clearance(positions)
        d_self, ss = self.self_clearance(positions)
        return Clearance(d_obs, k, s, d_self, ss)
