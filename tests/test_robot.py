"""From a gripper path to robot motion: timing, the arm's joints, the ROS 2 bag.

Independent references: forward kinematics by a few lines of URDF parsing here (joint origins
and axes multiplied out with scipy, no Pinocchio); speeds and accelerations by finite
differences of trajectory.csv; the bag read back with rosbags' own Reader; penetration of the
table by the lowest vertex of every collision mesh (a convex half-space test, no FCL).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from rodplan.cli import main
from rodplan.problem import load_problem
from rodplan.robot.check import MAX_JOINT_STEP

ROOT = os.path.join(os.path.dirname(__file__), "..")
UR5 = os.path.join(ROOT, "configs", "ur5.yaml")
TOL_FK = 1e-6


@pytest.fixture(scope="module")
def ur5_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("ur5")
    assert main(["plan", UR5, "--out", str(out), "--quiet"]) == 0
    problem = load_problem(UR5)
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    with open(out / "joints.csv") as fh:
        header = fh.readline().strip().split(",")
    joints = np.loadtxt(out / "joints.csv", delimiter=",", skiprows=1)
    return problem, out, traj, header, joints


def _urdf_fk(urdf: str, tip_link: str):
    """q -> (4, 4) base_link-root <- tip_link from the URDF's joints (revolute only)."""
    root = ET.parse(urdf).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    chain = []
    link = tip_link
    while link in by_child:
        j = by_child[link]
        chain.append(j)
        link = j.find("parent").get("link")
    chain.reverse()

    def origin(j):
        o = j.find("origin")
        T = np.eye(4)
        if o is not None:
            T[:3, :3] = Rotation.from_euler("xyz", [float(x) for x in
                                                    o.get("rpy", "0 0 0").split()]).as_matrix()
            T[:3, 3] = [float(x) for x in o.get("xyz", "0 0 0").split()]
        return T

    def fk(q: dict) -> np.ndarray:
        T = np.eye(4)
        for j in chain:
            T = T @ origin(j)
            if j.get("type") == "revolute":
                axis = np.array([float(x) for x in j.find("axis").get("xyz").split()])
                R = np.eye(4)
                R[:3, :3] = Rotation.from_rotvec(axis * q[j.get("name")]).as_matrix()
                T = T @ R
        return T

    return fk


def _poses(traj: np.ndarray) -> np.ndarray:
    T = np.tile(np.eye(4), (len(traj), 1, 1))
    T[:, :3, :3] = Rotation.from_quat(traj[:, 5:9]).as_matrix()
    T[:, :3, 3] = traj[:, 2:5]
    return T


def test_trajectory_rows_are_the_gripper_path(ur5_plan):
    problem, out, traj, _, _ = ur5_plan
    tum = np.loadtxt(out / "gripper.tum")
    assert len(traj) == len(tum)
    assert np.allclose(traj[:, 1], tum[:, 0]) and np.allclose(traj[:, 2:], tum[:, 1:])
    assert traj[0, 0] == 0.0 and np.all(np.diff(traj[:, 0]) > 0)


def test_fk_of_every_joint_row_is_the_gripper_pose(ur5_plan):
    problem, _, traj, header, joints = ur5_plan
    arm = problem.robot
    assert header == ["t", *arm.joint_names]
    assert np.array_equal(joints[:, 0], traj[:, 0])
    fk = _urdf_fk(arm.urdf, arm.tool_link)
    T_grip = _poses(traj)
    worst = 0.0
    for row, T in zip(joints, T_grip, strict=True):
        q = dict(zip(arm.joint_names, row[1:], strict=True))
        T_fk = arm.base_pose @ fk(q) @ arm.tool_offset
        worst = max(worst, float(np.abs(T_fk - T).max()))
    assert worst < TOL_FK


def test_joints_within_limits_and_continuous(ur5_plan):
    problem, _, _, _, joints = ur5_plan
    arm, Q = problem.robot, joints[:, 1:]
    assert np.all(Q >= arm.lower) and np.all(Q <= arm.upper)
    assert np.abs(np.diff(Q, axis=0)).max() <= MAX_JOINT_STEP
    # the first row is the start's joints
    assert np.allclose(Q[0], problem.robot_check.q_ref)


def test_speed_and_acceleration_limits_by_finite_differences(ur5_plan):
    problem, _, traj, _, _ = ur5_plan
    lim = problem.execution
    t, T = traj[:, 0], _poses(traj)
    dt = np.diff(t)
    v = np.diff(T[:, :3, 3], axis=0) / dt[:, None]
    rel = Rotation.from_matrix(np.einsum("kji,kjl->kil", T[:-1, :3, :3], T[1:, :3, :3]))
    w = np.einsum("kij,kj->ki", T[:-1, :3, :3], rel.as_rotvec()) / dt[:, None]  # world
    tm = 0.5 * (t[1:] + t[:-1])
    a = np.diff(v, axis=0) / np.diff(tm)[:, None]
    al = np.diff(w, axis=0) / np.diff(tm)[:, None]
    ratios = [np.linalg.norm(v, axis=1).max() / lim.max_speed,
              np.linalg.norm(w, axis=1).max() / lim.max_angular_speed,
              np.linalg.norm(a, axis=1).max() / lim.max_acceleration,
              np.linalg.norm(al, axis=1).max() / lim.max_angular_acceleration]
    assert max(ratios[:2]) <= 1.0 + 1e-6, ratios
    assert max(ratios[2:]) <= 1.0, ratios
    # time-optimal: some limit is nearly reached (bang-bang along the path)
    assert max(ratios) > 0.9, ratios


def test_bag_reads_back_the_same_trajectory(ur5_plan):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    problem, out, traj, header, joints = ur5_plan
    ts = get_typestore(Stores.ROS2_HUMBLE)
    msgs = {}
    with Reader(out / "trajectory.mcap") as r:
        for conn, _, raw in r.messages():
            msgs[conn.topic] = (conn.msgtype, ts.deserialize_cdr(raw, conn.msgtype))
    assert {k: v[0] for k, v in msgs.items()} == {
        "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
        "/gripper_trajectory": "trajectory_msgs/msg/MultiDOFJointTrajectory",
        "/gripper_path": "nav_msgs/msg/Path"}
    jt = msgs["/joint_trajectory"][1]
    assert list(jt.joint_names) == header[1:]
    assert np.array_equal(np.array([p.positions for p in jt.points]), joints[:, 1:])
    tj = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in jt.points])
    assert np.abs(tj - traj[:, 0]).max() < 1e-9
    md = msgs["/gripper_trajectory"][1]
    pos = np.array([[p.transforms[0].translation.x, p.transforms[0].translation.y,
                     p.transforms[0].translation.z] for p in md.points])
    quat = np.array([[p.transforms[0].rotation.x, p.transforms[0].rotation.y,
                      p.transforms[0].rotation.z, p.transforms[0].rotation.w] for p in md.points])
    assert np.array_equal(pos, traj[:, 2:5]) and np.array_equal(quat, traj[:, 5:9])
    path = msgs["/gripper_path"][1]
    assert len(path.poses) == len(traj) and path.header.frame_id == "world"
    assert path.poses[-1].pose.position.x == traj[-1, 2]


def test_arm_never_enters_the_table(ur5_plan):
    import trimesh

    problem, _, _, _, joints = ur5_plan
    arm = problem.robot
    table = problem.obstacles[0]
    top = table.pose[2, 3] + 0.5 * table.size[2]
    verts = {}
    for g in arm.geom.geometryObjects:
        if os.path.isfile(g.meshPath):
            v = np.asarray(trimesh.load(g.meshPath, force="mesh").vertices) * g.meshScale
        else:  # a box primitive (UR5's ee_link): its corners
            h = np.asarray(g.geometry.halfSide)
            v = np.array(np.meshgrid(*[[-x, x] for x in h])).reshape(3, -1).T
        verts[g.name] = v
    lowest = math.inf
    for q in joints[:, 1:]:
        for g, T in zip(arm.geom.geometryObjects, arm.geometry_poses(q), strict=True):
            lowest = min(lowest, float((verts[g.name] @ T[:3, :3].T + T[:3, 3])[:, 2].min()))
    assert lowest > top


def _write(tmp_path, data) -> str:
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(data))
    return str(f)


@pytest.mark.parametrize("change, expect", [
    ({"model": "ur10"}, "robot.model: unknown model 'ur10'"),
    ({"model": None, "urdf": "nowhere/arm.urdf"}, "robot.urdf: no such file"),
    ({"tool_link": "hand"}, "robot.tool_link: no frame 'hand'"),
    ({"base_pose": {"position": [5.0, 0.0, 0.0]}}, "start: not a valid configuration: the "
                                                   "start is not valid for the arm: the arm "
                                                   "cannot reach"),
    ({"colour": "red"}, "robot.colour: unknown key"),
])
def test_bad_robot_input_one_line_exit_2(tmp_path, capsys, change, expect):
    data = yaml.safe_load(open(UR5))
    data["robot"].update(change)
    data["robot"] = {k: v for k, v in data["robot"].items() if v is not None}
    assert main(["plan", _write(tmp_path, data), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rodplan: ") and expect in err, err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_bad_execution_input_one_line_exit_2(tmp_path, capsys):
    data = yaml.safe_load(open(UR5))
    data["execution"]["max_speed"] = -1
    assert main(["plan", _write(tmp_path, data)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "rodplan: execution.max_speed: must be a finite number > 0, got -1"


def _straight_line_joints(problem):
    from rodplan.gripper_refine import refine
    from rodplan.planning.validity import Checker, default_resolution

    check = problem.robot_check
    P = Checker(problem.freeconf, default_resolution(problem.rod)).segment(problem.start,
                                                                            problem.goal)
    A, _, tips = refine(problem.rod, np.vstack([problem.start, P]), np.zeros(len(P) + 1, bool))
    Q, bad, _ = check.track(problem.base_pose @ tips, None, check.q_ref)
    return P, Q, bad


@pytest.mark.slow
def test_plans_around_poses_out_of_reach(tmp_path):
    """The UR5 with its elbow limited to 1.76 rad (a copy of its URDF): start (elbow 1.71)
    and goal (1.67) stay reachable, but the straight line's gripper poses need up to 1.81 on
    this branch, so the straight line is out of reach and the planner goes around."""
    from rodplan.robot.arm import model_urdf

    data = yaml.safe_load(open(UR5))
    problem = load_problem(UR5)
    P, Q, bad = _straight_line_joints(problem)
    elbow = problem.robot.joint_names.index("elbow_joint")
    limit = 1.76
    assert bad < 0 and max(Q[0, elbow], Q[-1, elbow]) < limit - 0.03
    assert Q[:, elbow].max() > limit + 0.03
    urdf, _, pkg = model_urdf("ur5")
    text = open(urdf).read().replace("package://", pkg + "/")
    root = ET.fromstring(text)
    for j in root.findall("joint"):
        if j.get("name") == "elbow_joint":
            j.find("limit").set("upper", repr(limit))
    (tmp_path / "ur5_short.urdf").write_bytes(ET.tostring(root))
    data["robot"] = {**{k: v for k, v in data["robot"].items() if k != "model"},
                     "urdf": "ur5_short.urdf"}
    data["planner"] = {"name": "PRM", "time_limit": 30}
    f = _write(tmp_path, data)
    short = load_problem(f)
    assert short.robot.upper[elbow] == limit
    assert not short.robot_check.motion(short.start, P)  # the straight line is out of reach
    assert main(["plan", f, "--out", str(tmp_path / "o"), "--quiet"]) == 0
    joints = np.loadtxt(tmp_path / "o" / "joints.csv", delimiter=",", skiprows=1)[:, 1:]
    path = np.loadtxt(tmp_path / "o" / "path.csv", delimiter=",", skiprows=1)
    assert joints[:, elbow].max() <= limit
    assert np.abs(np.diff(joints, axis=0)).max() <= MAX_JOINT_STEP
    assert path[:, 1].sum() > 2  # not the straight line: at least one vertex between


def _arm_points(arm, q) -> np.ndarray:
    """Vertices of the arm's collision meshes in the world at joints q."""
    import trimesh

    if not hasattr(arm, "_test_vertices"):
        arm._test_vertices = [
            np.asarray(trimesh.load(g.meshPath, force="mesh").vertices) * g.meshScale
            if os.path.isfile(g.meshPath) else np.zeros((0, 3)) for g in arm.geom.geometryObjects]
    return np.vstack([v @ T[:3, :3].T + T[:3, 3]
                      for v, T in zip(arm._test_vertices, arm.geometry_poses(q), strict=True)])


def _sphere_on_the_arm(problem, Q):
    """A sphere on the arm's surface at the middle of the joint path Q, centred at the
    vertex farthest from the arm at both ends, radius 0.4 of that distance (at most 5 cm)."""
    mid = _arm_points(problem.robot, Q[len(Q) // 2])
    ends = np.vstack([_arm_points(problem.robot, Q[0]), _arm_points(problem.robot, Q[-1])])
    d = np.array([np.linalg.norm(ends - p, axis=1).min() for p in mid[::7]])
    k = int(np.argmax(d))
    return {"type": "sphere", "radius": float(min(0.4 * d[k], 0.05)),
            "position": [float(x) for x in mid[::7][k]]}


@pytest.mark.slow
def test_arm_links_never_pass_through_an_obstacle(tmp_path):
    """A sphere where the forearm passes on the straight line: the motion check rejects the
    straight line, and on the planned path no collision mesh comes within the sphere
    (the exact distance from the centre to each mesh's triangles, no FCL)."""
    import trimesh

    data = yaml.safe_load(open(UR5))
    problem = load_problem(UR5)
    P, Q, _ = _straight_line_joints(problem)
    sphere = _sphere_on_the_arm(problem, Q)
    data["obstacles"].append(sphere)
    data["planner"] = {"name": "PRM", "time_limit": 30}
    f = _write(tmp_path, data)
    blocked = load_problem(f)
    assert not blocked.robot_check.motion(blocked.start, P)
    assert main(["plan", f, "--out", str(tmp_path / "o"), "--quiet"]) == 0
    joints = np.loadtxt(tmp_path / "o" / "joints.csv", delimiter=",", skiprows=1)[:, 1:]
    arm = blocked.robot
    meshes = [trimesh.load(g.meshPath, force="mesh") if os.path.isfile(g.meshPath) else None
              for g in arm.geom.geometryObjects]
    c = np.array(sphere["position"])
    nearest = math.inf
    for q in joints:
        for g, m, T in zip(arm.geom.geometryObjects, meshes, arm.geometry_poses(q), strict=True):
            if m is None:
                continue
            tri = (np.asarray(m.vertices) * g.meshScale)[np.asarray(m.faces)]
            nearest = min(nearest, _point_mesh_distance(np.linalg.solve(T, np.r_[c, 1.0])[:3],
                                                        tri))
    assert nearest > sphere["radius"]


def _segment_distance(p, a, b):
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(np.einsum("ij,ij->i", d, d),
                                                            1e-300), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * d - p, axis=1)


def _point_mesh_distance(p: np.ndarray, tri: np.ndarray) -> float:
    """Exact distance from a point to a triangle soup (k, 3, 3): the foot of the
    perpendicular where it falls inside a triangle, else the nearest edge."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.maximum(np.einsum("ij,ij->i", n, n), 1e-300)
    h = np.einsum("ij,ij->i", p - a, n) / nn
    f = p - h[:, None] * n  # foot on each plane
    inside = np.ones(len(tri), bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(v - u, f - u), n) >= 0
    d_plane = np.where(inside, np.abs(h) * np.sqrt(nn), np.inf)
    d_edge = np.minimum.reduce([_segment_distance(p, a, b), _segment_distance(p, b, c),
                                _segment_distance(p, c, a)])
    return float(np.min(np.minimum(d_plane, d_edge)))


def test_straight_line_through_an_arm_link_is_rejected():
    problem = load_problem(UR5)
    P, Q, bad = _straight_line_joints(problem)
    assert bad < 0 and problem.robot_check.motion(problem.start, P)
    sphere = _sphere_on_the_arm(problem, Q)
    from rodplan.collision import obstacles_from_spec

    check = type(problem.robot_check)(problem.robot, problem.rod, problem.base_pose,
                                      [*problem.obstacles, *obstacles_from_spec([sphere])],
                                      problem.freeconf.nodes_for)
    check.set_start(problem.start)
    assert check.q_ref is not None and not check.motion(problem.start, P)


def _line(D: float, angle: float, n: int = 301) -> np.ndarray:
    T = np.tile(np.eye(4), (n, 1, 1))
    x = np.linspace(0.0, 1.0, n)
    T[:, 0, 3] = D * x
    T[:, :3, :3] = Rotation.from_rotvec(np.outer(x * angle, [0.0, 0.0, 1.0])).as_matrix()
    return T


@pytest.mark.parametrize("D, angle, n, expect", [
    (0.3, 0.0, 301, 0.3 / 0.05 + 0.05 / 0.2),   # translation: cruise at v, ramps of v / a
    (0.0, 1.0, 301, 1.0 / 0.5 + 0.5 / 2.0),     # rotation about z: the same with omega, alpha
    (0.004, 0.0, 301, 2 * math.sqrt(0.004 / 0.2)),  # too short for v: bang-bang, 2 sqrt(D / a)
    (0.004, 0.0, 2, 2 * math.sqrt(0.004 / 0.2)),    # the same in one row step
])
def test_topp_ra_matches_the_analytic_time_optimal_profile(D, angle, n, expect):
    """Rest to rest along a line: the minimum time of a trapezoidal (or triangular) profile.
    The polytope bound on the acceleration's norm gives away at most 3.7 %."""
    from rodplan.timing import Execution, time_path

    lim = Execution(0.05, 0.5, 0.2, 2.0)
    t = time_path(_line(D, angle, n), lim)
    slack = 1 / math.sqrt(0.963)  # the ramps' time with 3.7 % less acceleration
    assert expect * 0.999 <= t[-1] <= expect * slack * 1.01
    # rows that repeat a pose share its time; a gripper that never moves takes no time
    T = _line(D, angle, n)
    t2 = time_path(np.concatenate([T[:1], T]), lim)
    assert t2[0] == t2[1] == 0.0 and t2[-1] == pytest.approx(t[-1], rel=1e-6)
    assert np.array_equal(time_path(np.tile(np.eye(4), (3, 1, 1)), lim), np.zeros(3))


def test_lowest_frequency_and_quasi_static_warning():
    import types

    from rodplan import Rod
    from rodplan.timing import Execution, lowest_frequency, quasi_static_warning

    rod = Rod((1.0, 1.0, 1.0), 0.01, 1.0)
    # the paper's rod as a steel wire: EI = E pi r^4 / 4 = 1 N m^2 with E = 200 GPa
    r = (4.0 / (math.pi * 200e9)) ** 0.25
    mu = 7850.0 * math.pi * r * r
    w1 = 22.3732854 * math.sqrt(1.0 / mu)  # (beta_1 L)^2 of the clamped-clamped beam
    assert lowest_frequency(rod)[0] == pytest.approx(w1, rel=1e-6)
    assert quasi_static_warning(rod, Execution(0.05, 0.5, 0.2, 2.0)) is None
    slow_limit = 0.01 * w1 ** 2  # a / w1^2 = 0.01 L
    assert quasi_static_warning(rod, Execution(0.05, 0.5, 0.9 * slow_limit, 0.1)) is None
    msg = quasi_static_warning(rod, Execution(0.05, 0.5, 1.1 * slow_limit, 0.1))
    assert msg.startswith("warning: ") and "\n" not in msg
    heavy = types.SimpleNamespace(stiffness=rod.stiffness, length=1.0, weight=9.80665)
    assert lowest_frequency(heavy)[0] == pytest.approx(22.3732854, rel=1e-6)  # mu = 1 kg/m


def test_show_draws_the_arm(ur5_plan, tmp_path):
    from rodplan import plots

    problem, out, traj, _, joints = ur5_plan
    shown = plots.load_plan_output(str(out))
    assert shown.arm is not None and shown.arm.shape[0] == len(traj)
    # the skeleton starts at the arm's base and ends at the moving gripper
    assert np.allclose(shown.arm[:, 0], problem.robot.base_pose[:3, 3])
    assert np.abs(shown.arm[:, -1] - traj[:, 2:5]).max() < TOL_FK
    png = plots.storyboard(shown, str(tmp_path / "sb.png"), rows=1, cols=2)
    assert os.path.getsize(png) > 10_000


def test_quasi_static_warning_is_one_line_on_stderr(tmp_path, capsys):
    data = yaml.safe_load(open(os.path.join(ROOT, "configs", "figure1.yaml")))
    data["execution"] = {"max_speed": 0.05, "max_angular_speed": 0.5,
                         "max_acceleration": 500.0, "max_angular_acceleration": 2.0}
    main(["plan", _write(tmp_path, data), "--out", str(tmp_path / "o"), "--time", "0.01",
          "--quiet"])
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("rodplan: warning: execution limits too fast for the "
                             "quasi-static model")
    assert "no rod.weight: assumed a steel wire" in err[0]


@pytest.mark.parametrize("model, n", [("ur5", 6), ("panda", 7)])
def test_models_fk_against_the_urdf_and_ik_round_trip(model, n):
    from rodplan.robot import Arm

    offset = {"position": [0.01, 0.0, 0.05], "quaternion": [0, 0.7071067811865476, 0,
                                                            0.7071067811865476]}
    arm = Arm.from_spec({"model": model, "tool_offset": offset,
                         "base_pose": {"position": [0.1, -0.2, 0.3],
                                       "quaternion": [0, 0, 0.3826834323650898,
                                                      0.9238795325112867]}})
    assert arm.nq == n and len(arm.joint_names) == n
    fk = _urdf_fk(arm.urdf, arm.tool_link)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(np.maximum(arm.lower, -3), np.minimum(arm.upper, 3))
        T = arm.fk(q)
        ref = arm.base_pose @ fk(dict(zip(arm.joint_names, q, strict=True))) @ arm.tool_offset
        assert np.abs(T - ref).max() < 1e-12
        q_ik = arm.ik(T, np.clip(q + 0.05, arm.lower, arm.upper))
        assert q_ik is not None and np.abs(arm.fk(q_ik) - T).max() < TOL_FK
        assert np.all(q_ik >= arm.lower) and np.all(q_ik <= arm.upper)
