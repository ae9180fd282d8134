"""Obstacles in the world: box, sphere, cylinder, capsule and triangle mesh, each with a pose.

Problem-file form (the README's Problem files), one dict per obstacle::

    {type: box, size: [sx, sy, sz], position: [x, y, z], quaternion: [x, y, z, w]}
    {type: sphere, radius: R, position: ...}
    {type: cylinder, radius: R, length: L, position: ...}   # axis = local z, centred
    {type: capsule, radius: R, length: L, position: ...}    # axis = local z; L is the
                                                            # cylindrical part (FCL's lz),
                                                            # the caps add R at each end
    {type: mesh, file: part.stl, position: ...}             # or vertices: [[x, y, z], ...]
                                                            # and faces: [[i, j, k], ...]

``size`` holds full side lengths. ``position`` is required (an obstacle left at the origin by
omission is more often a slip than meant); ``quaternion`` (scalar-last) is optional, identity
by default, and must have unit norm to 1e-3 (it is then normalised). Mesh files are read
relative to the problem file's directory. A closed, consistently oriented mesh is a solid
(a rod wholly inside it collides); any other mesh is a surface.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import fcl
import numpy as np

from ..errors import InvalidInputError, ProblemError
from ..lie import pose_from_quaternion
from ..problem_file import finite_float, number_hint, short_repr
from . import geometry as _g
from .meshes import check_mesh, inside_closed_mesh, is_closed, load_mesh_file

QUATERNION_TOL = 1e-3


@dataclass(frozen=True, eq=False)
class Obstacle:
    """One obstacle. ``pose`` (4, 4) maps its local frame to the world.

    kind: 'box' (``size`` full side lengths), 'sphere' (``radius``), 'cylinder' and 'capsule'
    (``radius``, ``length``, axis local z), 'mesh' (``vertices``, ``faces``, ``closed``).
    """

    kind: str
    pose: np.ndarray
    size: np.ndarray | None = None
    radius: float = 0.0
    length: float = 0.0
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    closed: bool = False
    _fcl: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        if self.kind not in OBSTACLE_TYPES:
            raise InvalidInputError(
                f"unknown obstacle kind {self.kind!r}; valid kinds: {', '.join(OBSTACLE_TYPES)}"
            )
        T = np.asarray(self.pose, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError(f"obstacle `pose` must be a finite 4x4 matrix, got {T.shape}")
        object.__setattr__(self, "pose", T)
        if self.kind == "box":
            size = np.asarray(self.size, dtype=float)
            if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
                raise InvalidInputError(f"box `size` must be 3 numbers > 0, got {self.size!r}")
            object.__setattr__(self, "size", size)
        elif self.kind == "mesh":
            if self.vertices is None or self.faces is None:
                raise InvalidInputError("a mesh obstacle needs `vertices` and `faces`")
        else:
            dims = {"radius": self.radius} if self.kind == "sphere" else {
                "radius": self.radius, "length": self.length}
            for name, v in dims.items():
                if not np.isfinite(v) or v <= 0:
                    raise InvalidInputError(f"{self.kind} `{name}` must be a number > 0, got {v!r}")

    # ---- constructors ----
    @classmethod
    def box(cls, size, pose=None):
        return cls("box", _pose(pose), size=size)

    @classmethod
    def sphere(cls, radius, pose=None):
        return cls("sphere", _pose(pose), radius=float(radius))

    @classmethod
    def cylinder(cls, radius, length, pose=None):
        return cls("cylinder", _pose(pose), radius=float(radius), length=float(length))

    @classmethod
    def capsule(cls, radius, length, pose=None):
        return cls("capsule", _pose(pose), radius=float(radius), length=float(length))

    @classmethod
    def mesh(cls, vertices, faces, pose=None):
        V, F = check_mesh(vertices, faces, "mesh")
        return cls("mesh", _pose(pose), vertices=V, faces=F, closed=is_closed(F))

    # ---- geometry ----
    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box (lo, hi) in the obstacle's local frame (tight for the primitives)."""
        if self.kind == "box":
            h = 0.5 * self.size
        elif self.kind == "sphere":
            h = np.full(3, self.radius)
        elif self.kind == "cylinder":
            h = np.array([self.radius, self.radius, 0.5 * self.length])
        elif self.kind == "capsule":
            h = np.array([self.radius, self.radius, 0.5 * self.length + self.radius])
        else:
            return self.vertices.min(axis=0), self.vertices.max(axis=0)
        return -h, h

    def contains_local(self, x: np.ndarray) -> bool:
        """Whether a point x (3,) in the obstacle's local frame lies inside it (closed meshes:
        winding number; open meshes have no inside).

        The exact test behind the narrow phase: FCL's GJK finds a capsule deep inside a box or
        capsule of size 1e80 or more to be free (its arithmetic overflows there), so a rod
        inside a huge obstacle is found here instead. No squares of the obstacle's size are
        formed for boxes, and for the round kinds a square that overflows is inf, which is
        still the right comparison.
        """
        x = np.asarray(x, dtype=float)
        if self.kind == "box":
            return bool(np.all(np.abs(x) <= 0.5 * self.size))
        if self.kind == "sphere":
            return bool(x @ x <= self.radius * self.radius)
        h = 0.5 * self.length
        if self.kind == "cylinder":
            return bool(x[0] * x[0] + x[1] * x[1] <= self.radius * self.radius
                        and abs(x[2]) <= h)
        if self.kind == "capsule":
            z = min(max(x[2], -h), h)
            d = x - np.array([0.0, 0.0, z])
            return bool(d @ d <= self.radius * self.radius)
        return self.closed and bool(inside_closed_mesh(self.vertices, self.faces, x[None])[0])

    def kernel_code(self) -> tuple[int, float, float]:
        """(kind code, R, half length) for :func:`geometry.obstacle_candidates`."""
        return {
            "box": (_g.K_BOX, 0.0, 0.0),
            "sphere": (_g.K_SPHERE, self.radius, 0.0),
            "cylinder": (_g.K_CYLINDER, self.radius, 0.5 * self.length),
            "capsule": (_g.K_CAPSULE, self.radius, 0.5 * self.length),
            "mesh": (_g.K_MESH, 0.0, 0.0),
        }[self.kind]

    def fcl_geometry(self):
        """The FCL geometry (built once)."""
        if not self._fcl:
            if self.kind == "box":
                g = fcl.Box(*self.size)
            elif self.kind == "sphere":
                g = fcl.Sphere(self.radius)
            elif self.kind == "cylinder":
                g = fcl.Cylinder(self.radius, self.length)
            elif self.kind == "capsule":
                g = fcl.Capsule(self.radius, self.length)
            else:
                g = fcl.BVHModel()
                g.beginModel(len(self.vertices), len(self.faces))
                g.addSubModel(self.vertices, self.faces)
                g.endModel()
            self._fcl.append(g)
        return self._fcl[0]


def _pose(pose) -> np.ndarray:
    return np.eye(4) if pose is None else pose


# ---- the problem-file form ----
def _number(spec, key, where, *, positive=True):
    if key not in spec:
        raise ProblemError(f"{where}.{key}: missing (a number > 0)")
    v = spec[key]
    x = finite_float(v)
    if x is None or (positive and x <= 0):
        raise ProblemError(f"{where}.{key}: must be a finite number > 0, got {short_repr(v)}"
                           f"{number_hint(v)}")
    return x


def _vector(spec, key, where, n, *, positive=False, required=True, default=None):
    if key not in spec:
        if required:
            raise ProblemError(f"{where}.{key}: missing ({n} numbers)")
        return default
    v = spec[key]
    ok = (isinstance(v, (list, tuple)) and len(v) == n
          and all(finite_float(x) is not None for x in v))
    if not ok:
        raise ProblemError(f"{where}.{key}: must be {n} finite numbers, got {short_repr(v)}"
                           f"{number_hint(v)}")
    arr = np.array([float(x) for x in v])
    if positive and np.any(arr <= 0):
        raise ProblemError(f"{where}.{key}: must be {n} numbers > 0, got {short_repr(v)}")
    return arr


def pose_from_spec(spec: dict, where: str, *, position_required: bool = True) -> np.ndarray:
    """(4, 4) from ``position`` and optional ``quaternion`` (x, y, z, w) of a spec dict.

    Also usable for ``base_pose`` (``where='base_pose'``, position optional there).
    """
    p = _vector(spec, "position", where, 3, required=position_required, default=np.zeros(3))
    q = _vector(spec, "quaternion", where, 4, required=False, default=np.array([0, 0, 0, 1.0]))
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_TOL:
        raise ProblemError(
            f"{where}.quaternion: must have unit norm (x, y, z, w), got {q.tolist()} "
            f"with norm {norm:.6g}"
        )
    return pose_from_quaternion(p, q / norm)


def _box(spec, where, base_dir):
    return dict(size=_vector(spec, "size", where, 3, positive=True)), ("size",)


def _sphere(spec, where, base_dir):
    return dict(radius=_number(spec, "radius", where)), ("radius",)


def _cyl(spec, where, base_dir):
    return (dict(radius=_number(spec, "radius", where), length=_number(spec, "length", where)),
            ("radius", "length"))


def _mesh(spec, where, base_dir):
    has_file = "file" in spec
    has_inline = "vertices" in spec or "faces" in spec
    if has_file == has_inline:
        raise ProblemError(
            f"{where}.file: give either `file` or both `vertices` and `faces`"
            + (" (got both)" if has_file else "")
        )
    if has_file:
        f = spec["file"]
        if not isinstance(f, str) or not f:
            raise ProblemError(f"{where}.file: must be a file name, got {short_repr(f)}")
        path = f if os.path.isabs(f) else os.path.join(base_dir or ".", f)
        V, F = load_mesh_file(path, f"{where}.file")
        return dict(vertices=V, faces=F, closed=is_closed(F)), ("file",)
    for key in ("vertices", "faces"):
        if key not in spec:
            raise ProblemError(f"{where}.{key}: missing (mesh given inline)")
    V, F = check_mesh(spec["vertices"], spec["faces"], where)
    return dict(vertices=V, faces=F, closed=is_closed(F)), ("vertices", "faces")


#: obstacle type -> parser of its fields (returns the Obstacle fields and the keys it used)
OBSTACLE_TYPES = {"box": _box, "sphere": _sphere, "cylinder": _cyl, "capsule": _cyl,
                  "mesh": _mesh}


def obstacle_from_spec(spec, index: int, base_dir: str | None = None) -> Obstacle:
    """One obstacle from its problem-file dict; ProblemError naming obstacles[index].field."""
    where = f"obstacles[{index}]"
    if not isinstance(spec, dict):
        raise ProblemError(f"{where}: must be a mapping with `type`, got {short_repr(spec)}")
    kind = spec.get("type")
    if not isinstance(kind, str) or kind not in OBSTACLE_TYPES:
        raise ProblemError(
            f"{where}.type: unknown obstacle type {short_repr(kind)}; valid types: "
            f"{', '.join(OBSTACLE_TYPES)}"
        )
    fields, used = OBSTACLE_TYPES[kind](spec, where, base_dir)
    allowed = {"type", "position", "quaternion", *used}
    if kind == "mesh":
        allowed |= {"file", "vertices", "faces"}
    extra = sorted(set(spec) - allowed, key=str)
    if extra:
        raise ProblemError(
            f"{where}.{extra[0]}: unknown key for a {kind}; "
            f"valid keys: {', '.join(sorted(allowed))}"
        )
    pose = pose_from_spec(spec, where)
    return Obstacle(kind, pose, **fields)


def obstacles_from_spec(specs, base_dir: str | None = None) -> list[Obstacle]:
    """The problem file's ``obstacles:`` list -> obstacles (ProblemError on bad input).

    base_dir: the problem file's directory (mesh files are relative to it).
    """
    if specs is None:
        return []
    if not isinstance(specs, (list, tuple)):
        raise ProblemError(f"obstacles: must be a list, got {short_repr(specs)}")
    return [obstacle_from_spec(s, i, base_dir) for i, s in enumerate(specs)]
