"""Timed outputs of ``rodplan plan``: ``trajectory.csv``, ``joints.csv``, ``trajectory.mcap``.

- ``trajectory.csv`` (with ``execution`` or ``robot``): header ``t,s,tx,ty,tz,qx,qy,qz,qw``,
  one row per row of path.csv: the time [s] (TOPP-RA under the execution limits,
  :mod:`rodplan.timing`), s, and the moving gripper's pose in the world (quaternion
  scalar-last, signs continuous).
- ``joints.csv`` (with ``robot``): header ``t,`` then the URDF's joint names, the arm's joint
  values [rad or m] at the same rows (``rodplan.robot.check.RobotCheck.track``).
- ``trajectory.mcap`` (with ``robot``): a ROS 2 bag in one MCAP file written with
  ``rosbags`` (message definitions of ROS 2 Humble), one message on each topic at time 0:
  ``/joint_trajectory`` trajectory_msgs/msg/JointTrajectory (positions and time_from_start
  per row), ``/gripper_trajectory`` trajectory_msgs/msg/MultiDOFJointTrajectory (joint
  ``moving_gripper``, one transform per row), ``/gripper_path`` nav_msgs/msg/Path (one pose
  per row). Frame ``world``. ``ros2 bag play trajectory.mcap`` and Foxglove read it.

Without ``execution`` a robot's motion is timed with ``DEFAULT_EXECUTION``.
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile

import numpy as np

from .timing import Execution, time_path

#: limits used when a problem has a robot but no ``execution`` (SI units)
DEFAULT_EXECUTION = Execution(max_speed=0.05, max_angular_speed=0.5, max_acceleration=0.2,
                              max_angular_acceleration=2.0)
TRAJECTORY_HEADER = "t,s,tx,ty,tz,qx,qy,qz,qw"
FRAME_ID = "world"
GRIPPER_JOINT = "moving_gripper"
TIMED_FILES = ("trajectory.csv", "joints.csv", "trajectory.mcap")


def _num(x) -> str:
    return repr(float(x))


def trajectory_csv(t: np.ndarray, s: np.ndarray, poses: np.ndarray) -> str:
    from .export import continuous_quaternions

    q = continuous_quaternions(poses[:, :3, :3])
    out = io.StringIO()
    out.write(TRAJECTORY_HEADER + "\n")
    for row in zip(t, s, poses[:, :3, 3], q, strict=True):
        out.write(",".join(map(_num, [row[0], row[1], *row[2], *row[3]])) + "\n")
    return out.getvalue()


def joints_csv(t: np.ndarray, names: list[str], Q: np.ndarray) -> str:
    out = io.StringIO()
    out.write(",".join(["t", *names]) + "\n")
    for ti, q in zip(t, Q, strict=True):
        out.write(",".join(map(_num, [ti, *q])) + "\n")
    return out.getvalue()


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _duration(ts, t: float):
    sec = int(np.floor(t))
    return ts.types["builtin_interfaces/msg/Duration"](sec=sec, nanosec=int(round((t - sec) * 1e9))
                                                       if t - sec < 1 - 5e-10 else 0)


def write_mcap(path: str, t: np.ndarray, poses: np.ndarray, names: list[str],
               Q: np.ndarray) -> None:
    """The ROS 2 bag (module docstring) as one MCAP file at ``path``."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from .export import continuous_quaternions

    ts = _typestore()
    T = ts.types
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                      frame_id=FRAME_ID)
    quats = continuous_quaternions(poses[:, :3, :3])
    empty = np.zeros(0, dtype=np.float64)
    joint_points = [T["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.asarray(q, dtype=np.float64), velocities=empty, accelerations=empty,
        effort=empty, time_from_start=_duration(ts, ti)) for ti, q in zip(t, Q, strict=True)]
    joint_msg = T["trajectory_msgs/msg/JointTrajectory"](header=header, joint_names=list(names),
                                                         points=joint_points)
    V3, Qt = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    P3, Pose = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Pose"]
    multi_points, stamped = [], []
    for ti, Ti, qi in zip(t, poses, quats, strict=True):
        x, y, z = (float(v) for v in Ti[:3, 3])
        rot = Qt(x=float(qi[0]), y=float(qi[1]), z=float(qi[2]), w=float(qi[3]))
        multi_points.append(T["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
            transforms=[T["geometry_msgs/msg/Transform"](translation=V3(x=x, y=y, z=z),
                                                         rotation=rot)],
            velocities=[], accelerations=[], time_from_start=_duration(ts, ti)))
        stamp = _duration(ts, ti)
        stamped.append(T["geometry_msgs/msg/PoseStamped"](
            header=T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=stamp.sec, nanosec=stamp.nanosec),
                frame_id=FRAME_ID),
            pose=Pose(position=P3(x=x, y=y, z=z), orientation=rot)))
    multi_msg = T["trajectory_msgs/msg/MultiDOFJointTrajectory"](
        header=header, joint_names=[GRIPPER_JOINT], points=multi_points)
    path_msg = T["nav_msgs/msg/Path"](header=header, poses=stamped)
    tmp = tempfile.mkdtemp(prefix=".bag.", dir=os.path.dirname(os.path.abspath(path)))
    try:
        bag = os.path.join(tmp, "bag")
        with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as w:
            for topic, msg in (("/joint_trajectory", joint_msg),
                               ("/gripper_trajectory", multi_msg), ("/gripper_path", path_msg)):
                conn = w.add_connection(topic, msg.__msgtype__, typestore=ts)
                w.write(conn, 0, ts.serialize_cdr(msg, msg.__msgtype__))
        os.replace(os.path.join(bag, "bag.mcap"), path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def read_mcap(path: str) -> dict:
    """{topic: message} of a trajectory.mcap (rosbags), for checks and tools."""
    from rosbags.rosbag2 import Reader

    ts = _typestore()
    out = {}
    with Reader(path) as r:
        for conn, _, raw in r.messages():
            out[conn.topic] = ts.deserialize_cdr(raw, conn.msgtype)
    return out


def timed_writers(result, problem) -> dict:
    """{file name: writer(path)} of the timed outputs of a solved plan (module docstring);
    empty without execution and robot."""
    if problem is None or (problem.execution is None and problem.robot is None):
        return {}
    from .export import _write_text

    limits = problem.execution or DEFAULT_EXECUTION
    t = time_path(result.gripper, limits)
    writers = {"trajectory.csv": _write_text(trajectory_csv(t, result.s, result.gripper))}
    if problem.robot is not None:
        names, Q = problem.robot.joint_names, result.joints
        writers["joints.csv"] = _write_text(joints_csv(t, names, Q))
        writers["trajectory.mcap"] = lambda p: write_mcap(p, t, result.gripper, names, Q)
    return writers
