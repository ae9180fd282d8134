"""RodCollision: does a centre line touch itself or an obstacle, and how far is it from both.

Centre lines come in the rod's base frame (what ``Rod.shapes`` returns); obstacles are given
in the world and are mapped into the base frame once, with ``base_pose`` (world <- base).
The tube of radius r is the chain of capsules of radius r + delta around the chords
(:mod:`rodplan.collision.sampling`).

Order of the tests (cheapest first, early exit): a numba pre-filter of segments against the
obstacles' bounding boxes (and exact distances for spheres and capsules), the numba
self-collision test, then FCL's narrow phase on the surviving (segment, obstacle) pairs, and
for closed meshes an inside test.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from ..errors import InvalidInputError
from ..threads import run_rows
from . import geometry as _g
from .meshes import inside_closed_mesh
from .obstacles import Obstacle, obstacles_from_spec
from .sampling import MIN_SEGMENTS, nodes_for, nodes_rows, sagitta_tolerance, skip_gap
from .selfcollision import self_collision_method


@dataclass(frozen=True)
class SelfHit:
    """Segments i < j touch; s_i, s_j: arclength of their closest points."""

    i: int
    j: int
    s_i: float
    s_j: float
    kind: str = "pair"  # or "fold": curvature above 1 / r at node i

    def reason(self) -> str:
        if self.kind == "fold":
            return (f"self-collision: bent tighter than the radius allows (curvature > 1/r) "
                    f"at s = {self.s_i:.4g}")
        return f"self-collision between s = {self.s_i:.4g} and s = {self.s_j:.4g}"


@dataclass(frozen=True)
class ObstacleHit:
    index: int
    kind: str
    s: float
    inside: bool = False  # wholly inside (a closed mesh, or a primitive too large for FCL)

    def reason(self) -> str:
        where = "inside" if self.inside else f"at s = {self.s:.4g}"
        return f"hits obstacle {self.index} ({self.kind}) {where}"


@dataclass(frozen=True)
class Clearance:
    """obstacle: distance from the tube (radius r) to the nearest obstacle (inf if none;
    <= 0 in collision), with its index and the s where it is attained; self_: the tube's
    distance to itself (distance of far-apart pieces minus 2 r; inf if self-collision is off)."""

    obstacle: float
    obstacle_index: int
    obstacle_s: float
    self_: float
    self_s: tuple[float, float]

    @property
    def value(self) -> float:
        return min(self.obstacle, self.self_)


class RodCollision:
    """Collision checker for the rod's centre line (the ``collision`` of :class:`FreeConf`).

    Args:
        rod_radius: r >= 0 [length]; 0 turns self-collision off (the rod is still a thin
            capsule chain of radius delta against obstacles).
        length: L > 0, the rod's length [length].
        obstacles: :class:`Obstacle` objects in the world frame.
        base_pose: (4, 4) world <- base; identity by default.
        n_nodes: the fewest nodes FREECONF hands over (it asks ``nodes_for`` for more when
            the curvature needs them); default MIN_SEGMENTS + 1.
        self_method: 'numba' (default), 'numpy' or 'fcl' (see selfcollision).
        delta: the capsules' inflation over r [length]; default sampling.sagitta_tolerance
            (the node rule keeps the sagitta below it).
    """

    def __init__(self, rod_radius: float, length: float = 1.0, obstacles=(), base_pose=None,
                 n_nodes: int | None = None, self_method: str = "numba",
                 delta: float | None = None):
        r = float(rod_radius)
        L = float(length)
        if not np.isfinite(r) or r < 0:
            raise InvalidInputError(
                f"`rod_radius` must be a finite number >= 0, got {rod_radius!r}")
        if not np.isfinite(L) or L <= 0:
            raise InvalidInputError(f"`length` must be a finite number > 0, got {length!r}")
        self.radius = r
        self.length = L
        self.delta = sagitta_tolerance(r, L) if delta is None else float(delta)
        if not np.isfinite(self.delta) or self.delta < 0:
            raise InvalidInputError(f"`delta` must be a finite number >= 0, got {delta!r}")
        self.r_eff = r + self.delta
        self.self_collision_on = r > 0
        self.n_nodes = int(n_nodes) if n_nodes is not None else MIN_SEGMENTS + 1
        if self.n_nodes < 2:
            raise InvalidInputError(f"`n_nodes` must be >= 2, got {n_nodes!r}")
        T = np.eye(4) if base_pose is None else np.asarray(base_pose, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError(f"`base_pose` must be a finite 4x4 matrix, got shape {T.shape}")
        self.base_pose = T
        self.obstacles = list(obstacles)
        for k, o in enumerate(self.obstacles):
            if not isinstance(o, Obstacle):
                raise InvalidInputError(f"`obstacles[{k}]` must be an Obstacle, got {o!r}")
        self._self = self_collision_method(self_method)
        self._setup_obstacles()

    @classmethod
    def from_spec(cls, rod, obstacles_spec, base_dir=None, base_pose=None, **kw):
        """From a Rod and the problem file's ``obstacles:`` list (ProblemError on bad input)."""
        return cls(rod.radius, rod.length, obstacles_from_spec(obstacles_spec, base_dir),
                   base_pose, **kw)

    def __repr__(self) -> str:
        return (f"RodCollision(radius={self.radius:g}, length={self.length:g}, "
                f"obstacles={len(self.obstacles)}, delta={self.delta:.3g})")

    # ---- set-up ----
    def _setup_obstacles(self):
        N = len(self.obstacles)
        T_base_world = np.linalg.inv(self.base_pose)
        self._T_base_obs = np.array([T_base_world @ o.pose for o in self.obstacles])
        self._T_base_obs = self._T_base_obs.reshape(N, 4, 4)
        T_local = np.linalg.inv(self._T_base_obs) if N else np.zeros((0, 4, 4))
        self._T_local = np.ascontiguousarray(T_local[:, :3, :])
        lo = np.zeros((N, 3))
        hi = np.zeros((N, 3))
        blo = np.zeros((N, 3))
        bhi = np.zeros((N, 3))
        kind = np.zeros(N, np.int64)
        prm = np.zeros((N, 2))
        corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
        self._fcl_objs = []
        for k, o in enumerate(self.obstacles):
            lo[k], hi[k] = o.local_bounds()
            c = lo[k] + corners * (hi[k] - lo[k])
            cb = c @ self._T_base_obs[k, :3, :3].T + self._T_base_obs[k, :3, 3]
            blo[k], bhi[k] = cb.min(axis=0), cb.max(axis=0)
            kind[k], prm[k, 0], prm[k, 1] = o.kernel_code()
            self._fcl_objs.append(fcl.CollisionObject(
                o.fcl_geometry(),
                fcl.Transform(self._T_base_obs[k, :3, :3], self._T_base_obs[k, :3, 3])))
        self._lo, self._hi, self._blo, self._bhi = lo, hi, blo, bhi
        self._kind, self._prm = kind, prm
        self._capsule = fcl.Capsule(self.r_eff, 1.0)
        self._capsule_obj = fcl.CollisionObject(self._capsule, fcl.Transform())
        self._request = fcl.CollisionRequest()
        self._drequest = fcl.DistanceRequest(enable_signed_distance=True)

    # ---- sampling ----
    def nodes_for(self, kappa: float) -> int:
        """Nodes a centre line of curvature <= kappa needs (sampling.nodes_for), >= n_nodes."""
        return max(self.n_nodes, nodes_for(kappa, self.radius, self.length, self.delta))

    def nodes_rows(self, kappa) -> np.ndarray:
        """:meth:`nodes_for` of each curvature of kappa (k,), in one compiled call."""
        return nodes_rows(kappa, self.radius, self.length, self.delta, self.n_nodes)

    def skip_gap(self, n: int) -> int:
        """Segments closer than this in index are not tested against each other."""
        return skip_gap(self.radius, self.length, n)

    def _ds(self, n: int) -> float:
        return self.length / (n - 1)

    @staticmethod
    def _as_lines(positions, batch: bool) -> np.ndarray:
        P = np.asarray(positions, dtype=float)
        want = 3 if batch else 2
        if P.ndim != want or P.shape[-1] != 3 or P.shape[-2] < 2:
            shape = "(k, n, 3)" if batch else "(n, 3)"
            raise InvalidInputError(f"`positions` must have shape {shape}, n >= 2, got {P.shape}")
        return np.ascontiguousarray(P)

    # ---- self-collision ----
    def self_collision(self, positions) -> SelfHit | None:
        """The first self-contact of a centre line (n, 3), or None."""
        P = self._as_lines(positions, batch=False)
        if not self.self_collision_on:
            return None
        n = len(P)
        ds = self._ds(n)
        gap, thr, fold_lim = self._fold_self_args(n)
        theta, at = _g.max_turning(P)
        if theta > fold_lim:  # turning angle ~ kappa ds
            return SelfHit(at, at, at * ds, at * ds, kind="fold")
        found, i, j, s, t = self._self.first(P, gap, thr)
        if not found:
            return None
        return SelfHit(int(i), int(j), (i + s) * ds, (j + t) * ds)

    def _fold_self_args(self, n: int) -> tuple:
        """The arguments (gap, threshold, fold limit) of geometry.fold_or_self for lines of n
        nodes."""
        return self.skip_gap(n), 2.0 * self.r_eff, self._ds(n) / self.radius

    def self_rows(self, n: int):
        """The self-collision test of centre lines of n nodes to run inside the rod's shapes
        kernel (``Rod.shapes(..., line_test=)``): (geometry.shapes_fold_self_rows, its
        arguments), or None where there is none to fuse (self-collision off, or a method
        other than numba's); then :meth:`collides_batch` tests the lines itself."""
        if not self.self_collision_on or self._self.name != "numba":
            return None
        return _g.shapes_fold_self_rows, self._fold_self_args(n)

    def _self_batch(self, P) -> np.ndarray:
        if not self.self_collision_on:
            return np.zeros(len(P), dtype=bool)
        gap, thr, fold_lim = self._fold_self_args(P.shape[1])
        if self._self.name == "numba":  # the fast path: both tests in one kernel call
            out = np.empty(len(P), dtype=np.bool_)
            run_rows(_g.fold_or_self_rows, len(P), P, gap, thr, fold_lim, out)
            return out
        fold = np.array([_g.max_turning(p)[0] > fold_lim for p in P], dtype=bool)
        hit = self._self.batch(P, gap, thr)
        return hit | fold

    # ---- obstacles ----
    def _candidates(self, P3) -> np.ndarray:
        out = np.zeros((P3.shape[0], len(self.obstacles), P3.shape[1] - 1), dtype=np.bool_)
        if self.obstacles:
            _g.obstacle_candidates(P3, self._T_local, self._lo, self._hi, self._kind, self._prm,
                                   self._blo, self._bhi, self.r_eff, out)
        return out

    def _narrow(self, P, cand) -> ObstacleHit | None:
        """FCL on the candidate (obstacle, segment) pairs of one centre line, in order."""
        obs, segs = np.nonzero(cand)
        if len(obs) == 0:
            return None
        mids = np.empty((len(obs), 3))
        rots = np.empty((len(obs), 3, 3))
        lens = np.empty(len(obs))
        _g.capsule_poses(P[None], np.zeros(len(obs), np.int64), segs.astype(np.int64),
                         mids, rots, lens)
        g, obj = self._capsule, self._capsule_obj
        ds = self._ds(len(P))
        last = -1
        for c in range(len(obs)):
            o = int(obs[c])
            if o != last and last >= 0:
                hit = self._inside(P, last, segs[c - 1])
                if hit is not None:
                    return hit
            last = o
            g.lz = lens[c]
            obj.setRotation(rots[c])
            obj.setTranslation(mids[c])
            if fcl.collide(obj, self._fcl_objs[o], self._request, fcl.CollisionResult()) > 0:
                return ObstacleHit(o, self.obstacles[o].kind, (segs[c] + 0.5) * ds)
        return self._inside(P, last, segs[-1])

    def _inside(self, P, o, seg) -> ObstacleHit | None:
        """A centre line that reaches an obstacle's box but not its surface: inside it or not
        (closed meshes; primitives too large for FCL, Obstacle.contains_local)."""
        ob = self.obstacles[o]
        x = self._T_local[o, :, :3] @ P[seg] + self._T_local[o, :, 3]
        if ob.contains_local(x):
            return ObstacleHit(o, ob.kind, seg * self._ds(len(P)), inside=True)
        return None

    def obstacle_collision(self, positions) -> ObstacleHit | None:
        """The first obstacle (lowest index) a centre line (n, 3) hits, or None."""
        P = self._as_lines(positions, batch=False)
        if not self.obstacles:
            return None
        return self._narrow(P, self._candidates(P[None])[0])

    # ---- FREECONF's interface ----
    def explain(self, positions) -> str | None:
        """Why a centre line (n, 3) in the base frame is in collision, or None if it is free."""
        P = self._as_lines(positions, batch=False)
        cand = self._candidates(P[None])[0] if self.obstacles else None
        hit = self.self_collision(P)
        if hit is not None:
            return hit.reason()
        if cand is not None:
            ob = self._narrow(P, cand)
            if ob is not None:
                return ob.reason()
        return None

    def collides_batch(self, positions, self_hit=None) -> np.ndarray:
        """Collision flags (k,) for centre lines (k, n, 3) in the base frame.

        ``self_hit``: None, or the lines' self-collision flags (k,) already computed (by the
        test of :meth:`self_rows` in the shapes kernel); then only the obstacles are tested.
        """
        out = None if self_hit is None else np.array(self_hit, dtype=bool)
        if out is not None and not self.obstacles:
            return out
        P = self._as_lines(positions, batch=True)
        if out is None:
            out = self._self_batch(P)
        if self.obstacles:
            cand = self._candidates(P)
            todo = np.flatnonzero(~out & cand.any(axis=(1, 2)))
            for k in todo:
                out[k] = self._narrow(P[k], cand[k]) is not None
        return out

    def collides(self, positions) -> bool:
        return self.explain(positions) is not None

    # ---- clearance ----
    def self_clearance(self, positions) -> tuple[float, tuple[float, float]]:
        """(distance of the tube to itself, (s, s') where attained): the closest approach of
        pieces at least pi r apart in s (geometry.self_approach: a local minimum of the
        distance, not the edge of the skipped stretch), less 2 r. inf when off or when the
        line never comes back towards itself."""
        P = self._as_lines(positions, batch=False)
        if not self.self_collision_on:
            return np.inf, (np.nan, np.nan)
        n = len(P)
        d, i, j, s, t = _g.self_approach(P, max(self.skip_gap(n) - 1, 1))
        if i < 0:
            return np.inf, (np.nan, np.nan)
        ds = self._ds(n)
        return float(d - 2.0 * self.radius), ((i + s) * ds, (j + t) * ds)

    def obstacle_clearance(self, positions) -> tuple[float, int, float]:
        """(distance of the tube to the nearest obstacle, its index, s where attained).

        Distance of the chord chain (signed: negative in penetration) less r: within delta of
        the tube's. Spheres and capsules in closed form; boxes, cylinders and meshes by FCL,
        whose GJK distances run up to about 1e-4 above the exact ones (measured; see
        tests/test_collision.py). (inf, -1, nan) without obstacles. Branch and bound:
        segments are visited by a lower bound (distance to the obstacle's box) until it
        exceeds the best.
        """
        P = self._as_lines(positions, batch=False)
        N = len(self.obstacles)
        if N == 0:
            return np.inf, -1, np.nan
        lb = np.empty((N, len(P) - 1))
        _g.segment_lower_bounds(P, self._T_local, self._lo, self._hi, lb)
        order = np.argsort(lb, axis=None)
        best, best_o, best_i = np.inf, -1, -1
        mids, rots, lens = np.empty((1, 3)), np.empty((1, 3, 3)), np.empty(1)
        # distances with the r_eff capsule: GJK on a bare segment (radius 0) is less accurate
        # (errors to 4e-4 for cylinders, against ~1e-5 with a radius; tests/test_collision.py)
        g, obj = self._capsule, self._capsule_obj
        nseg = len(P) - 1
        for flat in order:
            o, i = divmod(int(flat), nseg)
            if lb[o, i] >= best:
                break
            kind = self._kind[o]
            if kind == _g.K_SPHERE or kind == _g.K_CAPSULE:
                d = _g.primitive_distance(P, i, self._T_local[o], kind, self._prm[o, 0],
                                          self._prm[o, 1])
            else:
                _g.capsule_poses(P[None], np.zeros(1, np.int64), np.array([i], np.int64),
                                 mids, rots, lens)
                g.lz = lens[0]
                obj.setRotation(rots[0])
                obj.setTranslation(mids[0])
                d = fcl.distance(obj, self._fcl_objs[o], self._drequest,
                                 fcl.DistanceResult()) + self.r_eff
            if d < best:
                best, best_o, best_i = d, o, i
        ob = self.obstacles[best_o]
        if best > 0 and ob.kind == "mesh" and ob.closed:
            x = self._T_local[best_o, :, :3] @ P[best_i] + self._T_local[best_o, :, 3]
            if inside_closed_mesh(ob.vertices, ob.faces, x[None])[0]:
                best = -best
        return float(best - self.radius), best_o, (best_i + 0.5) * self._ds(len(P))

    def clearance(self, positions) -> Clearance:
        d_obs, k, s = self.obstacle_clearance(positions)
        d_self, ss = self.self_clearance(positions)
        return Clearance(d_obs, k, s, d_self, ss)
