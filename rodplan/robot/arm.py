"""An arm carrying the moving gripper: the URDF, forward and inverse kinematics (Pinocchio),
the arm's collision shapes (FCL).

The problem file's ``robot`` mapping::

    robot:
      model: ur5                      # or panda; or urdf: path/to/arm.urdf (relative to the file)
      base_pose: {position: [0, 0, 0], quaternion: [0, 0, 0, 1]}   # world <- arm base
      tool_link: tool0                # the URDF frame the gripper is mounted on
      tool_offset: {position: [0, 0, 0.05], quaternion: [0, 0, 0, 1]}  # tool_link <- gripper

The moving gripper's pose in the world is then ``base_pose FK(q) tool_offset``; the base
gripper stays where the problem's own ``base_pose`` puts it. ``model: ur5`` is
example-robot-data's ``robots/ur_description/urdf/ur5_robot.urdf`` (tool link ``tool0``),
``model: panda`` its ``panda_description/urdf/panda.urdf`` (tool link ``panda_hand_tcp``);
both are found through the installed package's file list, with their meshes.

Joints: the arm's joints are those on the chain from the URDF's root to the tool link; every
other joint (the Panda's fingers) is locked at its neutral value. Only revolute and prismatic
joints are supported (a continuous joint has no limits to keep).

Inverse kinematics (:meth:`Arm.ik`): Levenberg-Marquardt steps on the tool's pose error
e = log6(FK(q)^-1 T) in the tool frame, dq = J^T (J J^T + lambda I)^-1 e, each step clipped
to the joint limits; a step that does not reduce |e| is rejected and lambda grows tenfold, an
accepted one shrinks it tenfold (down to ``IK_DAMPING``). A pose is reachable from a seed
when |e| < ``IK_TOL`` within ``IK_ITERATIONS`` steps (the iteration stops early after
``IK_STALL`` steps without a 1 % improvement).
"""

from __future__ import annotations

import math
import os
from functools import cached_property

import numpy as np

from .. import checks
from ..errors import ProblemError

#: the models by name: (path inside example-robot-data's share folder, default tool link)
MODELS = {
    "ur5": ("robots/ur_description/urdf/ur5_robot.urdf", "tool0"),
    "panda": ("robots/panda_description/urdf/panda.urdf", "panda_hand_tcp"),
}
ROBOT_KEYS = ("model", "urdf", "base_pose", "tool_link", "tool_offset")
#: the IK's pose error bound |log6| (rad and m): FK of a solution reproduces the pose to this
IK_TOL = 1e-9
IK_ITERATIONS = 60
#: Levenberg-Marquardt damping: the least (on the squared error scale of J J^T), and the
#: iterations without a 1 % improvement after which the iteration gives up
IK_DAMPING = 1e-10
IK_STALL = 8
#: seeds tried for the first solution (at the start): the neutral posture, the middle of the
#: limits, then this many uniform ones (a fixed generator: the same problem, the same joints)
IK_RANDOM_SEEDS = 48


def _share_dir() -> str:
    """example-robot-data's share folder, from the installed distribution's file list."""
    import importlib.metadata as md

    try:
        dist = md.distribution("example-robot-data")
    except md.PackageNotFoundError:
        raise ProblemError("robot.model: the package example-robot-data is not installed "
                           "(pip install example-robot-data)") from None
    marker = MODELS["ur5"][0]
    for f in dist.files or ():
        if str(f).replace("\\", "/").endswith(marker):
            path = os.path.abspath(str(f.locate()))
            return path[: -len(marker)].rstrip("/")
    raise ProblemError("robot.model: example-robot-data is installed without its URDF files")


def model_urdf(name: str) -> tuple[str, str, str]:
    """(URDF path, default tool link, package directory) of a model name."""
    if name not in MODELS:
        raise ProblemError(f"robot.model: unknown model {name!r}; valid models: "
                           f"{', '.join(MODELS)} (or robot.urdf: a file)")
    share = _share_dir()
    rel, tool = MODELS[name]
    # package://example-robot-data/... resolves in the folder that holds example-robot-data
    return os.path.join(share, rel), tool, os.path.dirname(share)


class Arm:
    """A serial arm from a URDF, carrying the moving gripper.

    Args:
        urdf: the URDF file; package_dirs: where ``package://`` mesh paths resolve.
        base_pose: (4, 4) world <- arm base; tool_link: a frame of the URDF;
        tool_offset: (4, 4) tool_link <- gripper; where: the key named in errors.
    """

    def __init__(self, urdf: str, base_pose: np.ndarray, tool_link: str,
                 tool_offset: np.ndarray, package_dirs=(), where: str = "robot.urdf"):
        from ._pin import pin

        self.urdf = urdf
        self.base_pose = np.asarray(base_pose, dtype=float)
        self.tool_offset = np.asarray(tool_offset, dtype=float)
        self.tool_link = tool_link
        self.package_dirs = [os.fspath(d) for d in package_dirs] or [os.path.dirname(urdf)]
        if not os.path.isfile(urdf):
            raise ProblemError(f"{where}: no such file {urdf!r}")
        try:
            full = pin.buildModelFromUrdf(urdf)
        except (RuntimeError, ValueError) as e:
            msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ProblemError(f"{where}: cannot read the URDF {urdf!r} ({msg})") from None
        if not full.existFrame(tool_link):
            names = [f.name for f in full.frames if f.type == pin.FrameType.BODY]
            raise ProblemError(f"robot.tool_link: no frame {tool_link!r} in {urdf!r}; its "
                               f"links: {', '.join(names)}")
        chain = set()
        j = full.frames[full.getFrameId(tool_link)].parentJoint
        while j > 0:
            chain.add(j)
            j = full.parents[j]
        lock = [j for j in range(1, full.njoints) if j not in chain]
        q0 = pin.neutral(full)
        geom_full = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.COLLISION,
                                          package_dirs=self.package_dirs)
        if lock:
            self.model, self.geom = pin.buildReducedModel(full, geom_full, lock, q0)
        else:
            self.model, self.geom = full, geom_full
        m = self.model
        for jid in range(1, m.njoints):
            if m.joints[jid].nq != 1:
                raise ProblemError(f"{where}: joint {m.names[jid]!r} of {urdf!r} is not "
                                   "revolute or prismatic (not supported)")
        if m.nq == 0:
            raise ProblemError(f"robot.tool_link: {tool_link!r} is not moved by any joint")
        fid = m.getFrameId(tool_link)
        f = m.frames[fid]
        placement = f.placement * pin.SE3(self.tool_offset[:3, :3], self.tool_offset[:3, 3])
        self.frame = m.addFrame(pin.Frame("rodplan_gripper", f.parentJoint, fid, placement,
                                          pin.FrameType.OP_FRAME))
        self.data = m.createData()
        self.lower = np.array(m.lowerPositionLimit, dtype=float)
        self.upper = np.array(m.upperPositionLimit, dtype=float)
        self.joint_names = [m.names[j] for j in range(1, m.njoints)]
        self._base_inv = np.linalg.inv(self.base_pose)
        self._pin = pin

    @classmethod
    def from_spec(cls, spec, base_dir: str | None = None) -> Arm:
        """From the problem file's ``robot`` mapping (module docstring); ProblemError naming
        the key."""
        from ..collision import pose_from_spec

        if not isinstance(spec, dict):
            raise ProblemError(f"robot: must be a mapping, got {spec!r}")
        checks.keys(spec, "robot", ROBOT_KEYS, error=ProblemError)
        if ("model" in spec) == ("urdf" in spec):
            given = sorted(k for k in spec if k in ("model", "urdf"))
            raise ProblemError("robot: give exactly one of robot.model (ur5, panda) and "
                               f"robot.urdf, got {given}")
        if "model" in spec:
            if not isinstance(spec["model"], str):
                raise ProblemError(f"robot.model: must be a model name, got {spec['model']!r}")
            urdf, tool, pkg = model_urdf(spec["model"])
            where, package_dirs = "robot.model", [pkg]
        else:
            if not isinstance(spec["urdf"], str):
                raise ProblemError(f"robot.urdf: must be a file path, got {spec['urdf']!r}")
            urdf = os.path.join(base_dir or ".", spec["urdf"])
            tool, where = None, "robot.urdf"
            package_dirs = [os.path.dirname(os.path.abspath(urdf))]
        tool = spec.get("tool_link", tool)
        if not isinstance(tool, str):
            raise ProblemError(f"robot.tool_link: must be a frame name of the URDF, got {tool!r}")

        def pose(key):
            d = spec.get(key)
            if d is None:
                return np.eye(4)
            if not isinstance(d, dict) or any(k not in ("position", "quaternion") for k in d):
                raise ProblemError(f"robot.{key}: must be a mapping with position and "
                                   f"quaternion, got {d!r}")
            return pose_from_spec(d, f"robot.{key}", position_required=False)

        return cls(urdf, pose("base_pose"), tool, pose("tool_offset"), package_dirs, where)

    @property
    def nq(self) -> int:
        return self.model.nq

    # ---- kinematics ----
    def fk(self, q) -> np.ndarray:
        """(4, 4) world <- moving gripper for joint values q (nq,)."""
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.base_pose @ self.data.oMf[self.frame].homogeneous

    def ik(self, target: np.ndarray, seed, iterations: int = IK_ITERATIONS):
        """Joint values q within the limits with fk(q) = target (world frame), from ``seed``;
        None if the damped Newton iteration (module docstring) does not converge."""
        pin, m, d = self._pin, self.model, self.data
        T = self._base_inv @ np.asarray(target, dtype=float)
        goal = pin.SE3(T[:3, :3], T[:3, 3])
        q = np.clip(np.asarray(seed, dtype=float), self.lower, self.upper)

        def error(q):
            pin.framesForwardKinematics(m, d, q)
            return pin.log6(d.oMf[self.frame].actInv(goal)).vector

        e = error(q)
        err = float(np.linalg.norm(e))
        damp = IK_DAMPING
        best_at = 0
        for it in range(iterations):
            if err < IK_TOL:
                return q
            J = pin.computeFrameJacobian(m, d, q, self.frame, pin.ReferenceFrame.LOCAL)
            q_new = np.clip(q + J.T @ np.linalg.solve(J @ J.T + damp * np.eye(6), e),
                            self.lower, self.upper)
            e_new = error(q_new)
            err_new = float(np.linalg.norm(e_new))
            if err_new < err:  # accept; trust the linear model more
                if err_new < 0.99 * err:
                    best_at = it
                q, e, err = q_new, e_new, err_new
                damp = max(damp * 0.1, IK_DAMPING)
            else:  # reject; damp more
                pin.framesForwardKinematics(m, d, q)
                damp *= 10.0
            if it - best_at > IK_STALL:
                break
        return q if err < IK_TOL else None

    @cached_property
    def seeds(self) -> np.ndarray:
        """Seeds for a first solution (module constant ``IK_RANDOM_SEEDS``)."""
        lo = np.maximum(self.lower, -math.pi)
        hi = np.minimum(self.upper, math.pi)
        rng = np.random.default_rng(0)
        return np.vstack([np.clip(self._pin.neutral(self.model), self.lower, self.upper),
                          0.5 * (lo + hi), rng.uniform(lo, hi, size=(IK_RANDOM_SEEDS, self.nq))])

    # ---- collision shapes ----
    @cached_property
    def collision_objects(self) -> list:
        """[(geometry index, fcl.CollisionObject, bounding sphere centre (3,) in the shape's
        frame, its radius)] of the URDF's collision shapes (meshes loaded with trimesh,
        scaled as the URDF says; primitives as FCL primitives)."""
        import fcl
        import trimesh

        out = []
        for i, g in enumerate(self.geom.geometryObjects):
            path = getattr(g, "meshPath", "")
            if path and os.path.isfile(path):
                mesh = trimesh.load(path, force="mesh")
                v = np.asarray(mesh.vertices, dtype=float) * np.asarray(g.meshScale)
                bvh = fcl.BVHModel()
                bvh.beginModel(len(v), len(mesh.faces))
                bvh.addSubModel(v, np.asarray(mesh.faces, dtype=np.int64))
                bvh.endModel()
                shape = bvh
                c = 0.5 * (v.min(axis=0) + v.max(axis=0))
                r = float(np.max(np.linalg.norm(v - c, axis=1)))
            else:
                shape = _fcl_primitive(g.geometry)
                if shape is None:
                    continue
                c, r = np.zeros(3), _primitive_radius(g.geometry)
            out.append((i, fcl.CollisionObject(shape, fcl.Transform()), c, r))
        return out

    def link_poses(self, q) -> list[tuple[str, np.ndarray]]:
        """[(link name, (4, 4) world <- link)] of every link of the arm at q."""
        pin, m, d = self._pin, self.model, self.data
        pin.framesForwardKinematics(m, d, np.asarray(q, dtype=float))
        return [(f.name, self.base_pose @ d.oMf[i].homogeneous)
                for i, f in enumerate(m.frames) if f.type == pin.FrameType.BODY]

    def skeleton(self, q) -> np.ndarray:
        """(m, 3) world points of a link-frame skeleton at q: the arm's base, each joint's
        origin in chain order, the moving gripper."""
        pin, m, d = self._pin, self.model, self.data
        pin.framesForwardKinematics(m, d, np.asarray(q, dtype=float))
        P = [np.zeros(3)] + [d.oMi[j].translation for j in range(1, m.njoints)]
        P.append(d.oMf[self.frame].translation)
        return np.asarray(P) @ self.base_pose[:3, :3].T + self.base_pose[:3, 3]

    def geometry_poses(self, q) -> list[np.ndarray]:
        """(4, 4) world <- collision shape, for each of ``geom.geometryObjects``."""
        pin, m, d = self._pin, self.model, self.data
        gd = self._geom_data
        pin.forwardKinematics(m, d, np.asarray(q, dtype=float))
        pin.updateGeometryPlacements(m, d, self.geom, gd)
        return [self.base_pose @ M.homogeneous for M in gd.oMg]

    @cached_property
    def _geom_data(self):
        return self._pin.GeometryData(self.geom)

    def geometry_links(self) -> list[str]:
        """The name of the link (body frame) each collision shape is attached to."""
        return [self.model.frames[g.parentFrame].name for g in self.geom.geometryObjects]


def _fcl_primitive(shape):
    """An FCL primitive for a Coal/hpp-fcl primitive shape, or None if not a primitive."""
    import fcl

    kind = type(shape).__name__
    if kind == "Box":
        return fcl.Box(*(2.0 * np.asarray(shape.halfSide)))
    if kind == "Sphere":
        return fcl.Sphere(float(shape.radius))
    if kind == "Cylinder":
        return fcl.Cylinder(float(shape.radius), 2.0 * float(shape.halfLength))
    if kind == "Capsule":
        return fcl.Capsule(float(shape.radius), 2.0 * float(shape.halfLength))
    return None


def _primitive_radius(shape) -> float:
    """Radius of a ball around a primitive centred at its origin."""
    kind = type(shape).__name__
    if kind == "Box":
        return float(np.linalg.norm(shape.halfSide))
    if kind == "Sphere":
        return float(shape.radius)
    return float(shape.radius + shape.halfLength)
