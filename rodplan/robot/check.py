"""The arm as part of validity: reachable states, joint paths without jumps, no collisions.

:class:`RobotCheck` is the extra state and motion check handed to the planner's checker
(``rodplan.planning.validity.Checker(extra=...)``) and the last check of the output path.

* A state a (a chart point valid for the rod) is valid for the arm when its moving gripper
  pose base_pose tip(a) has an inverse kinematics solution within the joint limits, found by
  :meth:`Arm.ik` seeded with the joints of the already solved state whose gripper is
  nearest, else with the start's joints ``q_ref`` (at the start itself the seeds of
  ``Arm.seeds`` are tried and the first collision-free solution is q_ref), and the arm there
  touches neither an obstacle nor the rod. That solution is the state's *canonical* q(a),
  fixed for the run once found (the same seed, the same checks, the same joints).
* A motion a0 -> a1 (the tested points of the straight chart segment) is valid for the arm
  when the IK tracked along it stays continuous: the segment's points are refined until
  consecutive tips are ``gripper_refine`` steps apart (0.01 rod lengths, 2 degrees), and at
  each the IK is seeded with the previous point's joints. A **jump** (a branch change or a
  near-singular stretch) is a step in which the IK does not converge from the previous
  joints, or some joint moves by more than ``MAX_JOINT_STEP`` (0.2 rad or 0.2 m): for a
  gripper step of 5 mm and 2 degrees a regular posture of a UR5 moves its joints by about
  0.01-0.04 rad, and two IK branches of a 6-joint arm are apart by far more than 0.2 rad
  except near the singular configurations where they meet. For an arm with 6 joints the
  tracked joints at a1 must also be a1's canonical solution (within ``SAME_SOLUTION``), so
  that the joints of consecutive motions join. The arm is checked for collisions at every
  tracked point.
* Collisions: the URDF's collision shapes (meshes as FCL BVH models) against the obstacles
  and against the rod's tube (capsules of the rod's radius around the chords of its centre
  line), except the part of the rod within ``GRIP_RADIUS`` (the tool offset's length plus
  0.05 rod lengths) of the moving gripper, which the gripper and the last links hold.

With a 7-joint arm (Panda) the self-motion is not planned: each motion is tracked from the
canonical solution at its first state, and the output path is tracked from the start as a
whole; if that fails, the plan reports which row.
"""

from __future__ import annotations

import threading

import numpy as np

from ..gripper_refine import refine
from .arm import Arm

MAX_JOINT_STEP = 0.2
SAME_SOLUTION = 1e-4
#: the part of the rod not checked against the arm: within the tool offset's length plus
#: this many rod lengths of the moving gripper
GRIP_MARGIN = 0.05


class RobotCheck:
    """The arm's part of validity for a problem (module docstring).

    Args:
        arm: the Arm; rod: the Rod; base_pose: (4, 4) world <- base gripper (the rod's);
        obstacles: the problem's obstacles (world frame); n_nodes: callable A -> number of
            centre-line nodes (the rod's FREECONF rule).
    """

    def __init__(self, arm: Arm, rod, base_pose: np.ndarray, obstacles=(), n_nodes=None):
        import fcl

        self.arm = arm
        self.rod = rod
        self.base_pose = np.asarray(base_pose, dtype=float)
        self.obstacles = list(obstacles)
        self.n_nodes = n_nodes or (lambda A: 51)
        self.grip_radius = float(np.linalg.norm(arm.tool_offset[:3, 3])) + GRIP_MARGIN * rod.length
        self.rod_radius = max(float(rod.radius), 1e-6 * rod.length)
        self._obs = []
        for o in self.obstacles:
            T = o.pose
            self._obs.append(fcl.CollisionObject(o.fcl_geometry(), fcl.Transform(T[:3, :3],
                                                                                 T[:3, 3])))
        self._links = arm.geometry_links()
        self.q_ref: np.ndarray | None = None
        self.start_reason = "no start given"
        self._cache: dict[bytes, np.ndarray | None] = {}
        self._known_p: list[np.ndarray] = []
        self._known_q: list[np.ndarray] = []
        self.reasons: dict[bytes, str] = {}
        #: Pinocchio's Data is shared: one check at a time (OMPL may call from its threads)
        self.lock = threading.RLock()
        self.motions = 0

    # ---- collisions ----
    def _arm_objects(self, q) -> list:
        import fcl

        poses = self.arm.geometry_poses(q)
        out = []
        for gi, obj, c, r in self.arm.collision_objects:
            T = poses[gi]
            obj.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
            out.append((gi, obj, T[:3, :3] @ c + T[:3, 3], r))
        return out

    def collision(self, q, positions: np.ndarray | None) -> str | None:
        """Why the arm at q collides (with an obstacle, or with the rod whose centre line in
        the world is ``positions`` (n, 3)), or None."""
        import fcl

        req, arm = fcl.CollisionRequest(), self._arm_objects(q)
        for gi, obj, _, _ in arm:
            for k, o in enumerate(self._obs):
                if fcl.collide(obj, o, req, fcl.CollisionResult()):
                    return (f"arm link {self._links[gi]} hits obstacle {k} "
                            f"({self.obstacles[k].kind})")
        if positions is None:
            return None
        P = np.asarray(positions, dtype=float)
        keep = np.linalg.norm(P - P[-1], axis=1) > self.grip_radius
        seg = np.flatnonzero(keep[:-1] & keep[1:])  # segments i -> i + 1 checked
        if not len(seg):
            return None
        s = np.linspace(0.0, self.rod.length, len(P))
        p0, d = P[seg], P[seg + 1] - P[seg]
        dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
        for gi, obj, c, r in arm:
            # bounding-ball pre-filter: segments farther from the shape's ball than r + rod
            t = np.clip(np.einsum("ij,ij->i", c - p0, d) / dd, 0.0, 1.0)
            near = np.linalg.norm(p0 + t[:, None] * d - c, axis=1) <= r + self.rod_radius
            for i in seg[near]:
                cap = _capsule(P[i], P[i + 1], self.rod_radius)
                if fcl.collide(obj, cap, req, fcl.CollisionResult()):
                    return (f"arm link {self._links[gi]} touches the rod at s = "
                            f"{0.5 * (s[i] + s[i + 1]):.4g}")
        return None

    # ---- states ----
    def _world(self, tips: np.ndarray) -> np.ndarray:
        return self.base_pose @ tips

    def start_joints(self, a) -> tuple[np.ndarray | None, str]:
        """The start's joints (q_ref) for chart point a, or (None, why not)."""
        tip, pos = self._shape(np.asarray(a, dtype=float)[None, :])
        T = self._world(tip)[0]
        why = "the arm cannot reach the moving gripper's pose (inverse kinematics within " \
              "the joint limits did not converge)"
        for seed in self.arm.seeds:
            q = self.arm.ik(T, seed)
            if q is None:
                continue
            hit = self.collision(q, pos[0])
            if hit is None:
                return q, ""
            why = hit
        return None, why

    def set_start(self, a) -> str:
        """Fix q_ref from the start state; '' or why the start is invalid for the arm."""
        q, why = self.start_joints(a)
        self.q_ref, self.start_reason = q, why
        self._cache.clear()
        self._known_p, self._known_q = [], []
        if q is not None:
            self._cache[np.asarray(a, dtype=float).tobytes()] = q
            self._known_p.append(self.arm.fk(q)[:3, 3])
            self._known_q.append(q)
        return why

    def _shape(self, A: np.ndarray):
        """Accurate tips (k, 4, 4) in the base frame and centre lines (k, n, 3) in the world."""
        _, _, _, pos = self.rod.shapes(A, self.n_nodes(A))
        R, t = self.base_pose[:3, :3], self.base_pose[:3, 3]
        return self.rod.tip(A), pos @ R.T + t

    def canonical(self, a, tip=None, positions=None) -> np.ndarray | None:
        """q(a), fixed once found (cached for the run): IK seeded with the joints of the
        solved state whose gripper is nearest, then with q_ref; None if unreachable or in
        collision (``self.reasons`` says which)."""
        a = np.asarray(a, dtype=float)
        key = a.tobytes()
        if key in self._cache:
            return self._cache[key]
        if tip is None:
            tip, positions = (x[0] for x in self._shape(a[None, :]))
        T = self._world(tip)
        q = None
        for seed in self._seeds_near(T):
            q = self.arm.ik(T, seed)
            if q is not None:
                break
        if q is None:
            self.reasons[key] = ("the arm cannot reach the moving gripper's pose (inverse "
                                 "kinematics within the joint limits did not converge from "
                                 "the joints of the start or of the nearest reached state)")
        else:
            hit = self.collision(q, positions)
            if hit is not None:
                q, self.reasons[key] = None, hit
        self._cache[key] = q
        if q is not None:
            self._known_p.append(T[:3, 3])
            self._known_q.append(q)
        return q

    def _seeds_near(self, T: np.ndarray) -> list:
        """Seeds for a state's IK: the joints of the solved state whose gripper is nearest,
        then the start's."""
        if len(self._known_p) <= 1:
            return [self.q_ref]
        i = int(np.argmin(np.linalg.norm(np.asarray(self._known_p) - T[:3, 3], axis=1)))
        return [self._known_q[i], self.q_ref]

    def verdict(self, a) -> tuple[bool, str]:
        """(valid, reason) of one chart point for the arm (invalid if the start is)."""
        if self.q_ref is None:
            return False, f"the start is not valid for the arm: {self.start_reason}"
        a = np.asarray(a, dtype=float)
        if self.canonical(a) is None:
            return False, self.reasons[a.tobytes()]
        return True, "valid"

    def states(self, A: np.ndarray) -> np.ndarray:
        """Valid flags (k,) of chart points (valid for the rod) for the arm."""
        A = np.asarray(A, dtype=float)
        tips, pos = self._shape(A)
        with self.lock:
            return np.array([self.canonical(a, t, p) is not None
                             for a, t, p in zip(A, tips, pos, strict=True)], dtype=bool)

    # ---- motions ----
    def track(self, poses: np.ndarray, positions: np.ndarray | None, q0: np.ndarray
              ) -> tuple[np.ndarray, int, str]:
        """IK along world gripper poses (k, 4, 4) from joints q0 at row 0.

        Returns (joints (k, nq) as far as tracked, index of the first failing row or -1,
        why). Rows must be close (``gripper_refine`` steps); see the module docstring.
        """
        Q = [np.asarray(q0, dtype=float)]
        for i in range(1, len(poses)):
            q = self.arm.ik(poses[i], Q[-1])
            if q is None:
                return np.array(Q), i, "the arm cannot follow the gripper here (no inverse " \
                                       "kinematics solution near the previous joints)"
            step = float(np.max(np.abs(q - Q[-1])))
            if step > MAX_JOINT_STEP:
                return np.array(Q), i, (f"the arm's joints would jump by {step:.3g} "
                                        f"(> {MAX_JOINT_STEP:g}) between rows")
            if positions is not None:
                hit = self.collision(q, positions[i])
                if hit:
                    return np.array(Q), i, hit
            Q.append(q)
        return np.array(Q), -1, ""

    def motion(self, a0: np.ndarray, P: np.ndarray) -> bool:
        """Is the motion from a0 through the tested points P (n, 6) (last = a1) valid for
        the arm?"""
        self.motions += 1
        with self.lock:
            q0 = self.canonical(a0)
        if q0 is None:
            return False
        A = np.vstack([a0[None, :], P])
        A, _, tips = refine(self.rod, A, np.zeros(len(A), bool))
        _, _, _, pos = self.rod.shapes(A, self.n_nodes(A))
        R, t = self.base_pose[:3, :3], self.base_pose[:3, 3]
        with self.lock:
            Q, bad, _ = self.track(self._world(tips), pos @ R.T + t, q0)
        if bad >= 0:
            return False
        if self.arm.nq <= 6:
            with self.lock:
                q1 = self.canonical(P[-1])
            if q1 is None or float(np.max(np.abs(Q[-1] - q1))) > SAME_SOLUTION:
                return False
        return True


def _capsule(p0: np.ndarray, p1: np.ndarray, r: float):
    """An FCL capsule of radius r around the segment p0 p1 (axis z in its frame)."""
    import fcl

    d = p1 - p0
    L = float(np.linalg.norm(d))
    z = d / L if L > 0 else np.array([0.0, 0.0, 1.0])
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return fcl.CollisionObject(fcl.Capsule(r, max(L, 1e-12)),
                               fcl.Transform(R, 0.5 * (p0 + p1)))

