"""Starts, via points and goals as a user states them (rodplan.taskspace, planning.goal):
sensed wrenches, gripper poses, goal regions; and the sign convention of the wrench."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from rodplan import ProblemError, Rod
from rodplan.cli import main
from rodplan.problem import problem_from_dict
from rodplan.tipmap import TIP_TOL, body_residual

#: configs/figure8.yaml's start: a stable state whose tip has several valid equilibria
A0 = [1.5960645023902928, 3.3671668695455814, 2.17381882080064, -4.251260078407431,
      -6.4559634682944775, -7.63471083814729]
BOX = {"moment_max": 6.283185307179586, "force_max": 100}


def _pose_spec(T):
    return {"position": T[:3, 3].tolist(), "quaternion": Rotation.from_matrix(
        T[:3, :3]).as_quat().tolist()}


def test_energy_gradient_is_the_tip_wrench_through_J():
    # dE/da = J(1)^T mu(1) (finite differences): mu(1) is the wrench the moving gripper applies
    rod = Rod((1.0, 1.3, 0.8), 0.0, 0.7)
    a = rod.from_unit(np.array([[2.0, 3.0, -1.0, -20.0, 12.0, 8.0]]))[0]
    eq = rod.equilibrium(a, n=2)
    grad = eq.jacobian.T @ eq.mu[-1]
    h = 1e-6 * np.maximum(1.0, np.abs(a))
    fd = np.array([(rod.equilibrium(a + h[j] * e, n=2).energy
                    - rod.equilibrium(a - h[j] * e, n=2).energy) / (2 * h[j])
                   for j, e in enumerate(np.eye(6))])
    assert np.allclose(fd, grad, rtol=1e-6, atol=1e-6 * np.abs(grad).max())


def test_wrench_at_any_section_moved_to_the_base_is_a():
    # the balance of eq. (34): the wrench mu(s) at the section s, moved from the frame q(s) to
    # the base, is a = mu(0); a "sensor" at q(s) reading mu(s) gives a back
    rod = Rod((1.0, 1.3, 0.8), 0.0, 0.7)
    a = rod.from_unit(np.array([[2.0, 3.0, -1.0, -20.0, 12.0, 8.0]]))[0]
    eq = rod.equilibrium(a, n=11)
    assert np.array_equal(rod.from_wrench(a[:3], a[3:]), a)
    for k in (3, 7, 10):
        got = rod.from_wrench(eq.mu[k, :3], eq.mu[k, 3:], eq.frames[k])
        assert np.allclose(got, a, rtol=0, atol=1e-8 * np.abs(a).max())


def test_wrench_by_hand():
    # sensor 0.1 along base z, turned 90 degrees about z: R e1 = e2
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    T[:3, 3] = [0.0, 0.0, 0.1]
    a = Rod().from_wrench([1.0, 0.0, 0.0], [2.0, 0.0, 0.0], T)
    # R f = (0, 2, 0); p x R f = (0, 0, 0.1) x (0, 2, 0) = (-0.2, 0, 0); R m = (0, 1, 0)
    assert np.allclose(a, [-0.2, 1.0, 0.0, 0.0, 2.0, 0.0], atol=1e-15)


def _problem(start, goal, **extra):
    return {"rod": {"stiffness": [1.0, 1.0, 1.0], "radius": 0.01}, "sampling": BOX,
            "start": start, "goal": goal, **extra}


def test_wrench_start_in_a_problem():
    rod = Rod()
    eq = rod.equilibrium(np.array(A0), n=11)
    spec = {"wrench": {"torque": eq.mu[5, :3].tolist(), "force": eq.mu[5, 3:].tolist(),
                       "sensor_pose": _pose_spec(eq.frames[5])}}
    p = problem_from_dict(_problem(spec, A0))
    assert np.allclose(p.start, A0, atol=1e-8 * np.abs(A0).max())
    assert p.resolved[0].note.startswith("from the wrench: a = ")
    with pytest.raises(ProblemError, match=r"^start.wrench.force: missing"):
        problem_from_dict(_problem({"wrench": {"torque": [0, 0, 0]}}, A0))


@pytest.fixture(scope="module")
def pose_problem():
    b = Rod().tip(np.array(A0))
    return problem_from_dict(_problem(A0, {"gripper": _pose_spec(b)})), b


def test_gripper_goal_equilibria_have_the_pose_and_are_stable(pose_problem):
    p, b = pose_problem
    goal = p.resolved[-1]
    assert goal.is_region and len(goal.equilibria) >= 2
    for a in goal.equilibria:  # each, independently: full integration, accurate tolerance
        eq = p.rod.equilibrium(a, n=2)
        assert eq.stable
        assert np.linalg.norm(body_residual(b, eq.tip[None])[0]) <= TIP_TOL
        assert np.abs(eq.tip - b).max() <= 1e-8
    assert np.all(np.diff(goal.energies) >= 0)
    # `any`: the representative goal is the nearest to the start -- here the start itself
    assert np.allclose(p.goal, A0, atol=1e-6)


def test_goal_region_samples(pose_problem):
    from rodplan.planning._ompl import ob
    from rodplan.planning.goal import PoseGoalRegion
    from rodplan.planning.metric import chart_scale
    from rodplan.planning.space import Chart

    p, b = pose_problem
    goal = p.resolved[-1]
    # the planner's scaled coordinates y = w a: the region must convert both ways
    chart = Chart(p.moment_max, p.force_max, chart_scale(p.rod, p.moment_max, p.force_max))
    assert chart.w[0] > 1.0
    si = ob.SpaceInformation(chart.make_space())
    region = PoseGoalRegion(si, p.rod, goal.tip, goal.equilibria, chart)
    to_array = chart.to_array
    assert region.maxSampleCount() == len(goal.equilibria)
    st = ob.State(si.getStateSpace())
    seen = []
    for _ in range(len(goal.equilibria)):
        region.sampleGoal(st())
        a = to_array(st())
        seen.append(a)
        assert region.distanceGoal(st()) <= 1e-8 and region.isSatisfied(st())
        assert p.freeconf.check(a).ok
    assert len({tuple(x) for x in seen}) == len(goal.equilibria)
    st()[3] += chart.w[3]  # off the fibre by 1 in a4
    assert region.distanceGoal(st()) > 1e-3


@pytest.mark.parametrize("choice", ["lowest_energy", 1])
def test_pose_start_picks_one(pose_problem, choice):
    p, b = pose_problem
    spec = {"gripper": _pose_spec(b), "equilibrium": choice}
    q = problem_from_dict(_problem(spec, A0))
    E = p.resolved[-1].equilibria
    assert np.array_equal(q.start, E[0 if choice == "lowest_energy" else 1])


@pytest.mark.parametrize("start, key, match", [
    ({"gripper": {"position": [0.5, 0.2, 0.1]}}, "start.equilibrium", "ambiguous"),
    ({"gripper": {"position": [0.5, 0.2, 0.1]}, "equilibrium": "nearest"}, "start.equilibrium",
     "ambiguous"),
    ({"gripper": {"position": [0.9, 0.5, 0.0]}, "equilibrium": "lowest_energy"},
     "start.gripper", "unreachable pose"),
    ({"gripper": {"position": [0.5, 0.2, 0.1]}, "equilibrium": "lowest"}, "start.equilibrium",
     "must be any, lowest_energy"),
    ({"wrench": {"torque": [0, 0, 0], "force": [1, 2]}}, "start.wrench.force", "3 finite"),
    ({"gripper": {"position": [0.5, 0.2, 0.1]}, "wrench": {}}, "start", "one of gripper"),
])
def test_bad_forms_one_line_exit_2(tmp_path, start, key, match):
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(_problem(start, A0)))
    with contextlib.redirect_stderr(io.StringIO()) as err:
        status = main(["check", str(path)])
    line = err.getvalue().strip()
    assert status == 2 and "\n" not in line
    assert line.startswith(f"rodplan: {key}:") and match in line


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["PRM", "RRTConnect"])
def test_plan_pose_to_pose(tmp_path, pose_problem, planner):
    """From one gripper pose (lowest energy) to another whose pose has several equilibria;
    the planner may end at any; summary.json says which, and its tip is the pose."""
    p, b = pose_problem
    rod = Rod()
    b0 = rod.tip(np.array(A0))
    start = {"gripper": _pose_spec(b0), "equilibrium": 1}
    data = _problem(start, {"gripper": _pose_spec(b)}, seed=1)
    data["start"] = start
    # a second pose: the tip of a nearby valid state
    a1 = np.array(A0) + np.array([0.3, -0.2, 0.1, 1.0, -1.0, 0.5])
    b1 = rod.tip(a1)
    data["goal"] = {"gripper": _pose_spec(b1)}
    assert len(problem_from_dict(data).resolved[-1].equilibria) >= 2  # several to end at
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / planner
    with contextlib.redirect_stdout(io.StringIO()) as so:
        status = main(["plan", str(path), "--planner", planner, "--time", "20", "--seed", "1",
                       "--out", str(out), "--quiet"])
    assert status == 0, so.getvalue()
    s = json.loads((out / "summary.json").read_text())
    ge = s["goal_equilibrium"]
    assert ge["tip_error"] <= TIP_TOL and ge["index"] is not None
    eq = rod.equilibrium(np.array(ge["a"]), n=2)
    assert eq.stable and np.abs(eq.tip - b1).max() <= 1e-8
    assert s["goal_a"] == ge["a"]
    assert np.allclose(s["start_a"], problem_from_dict(data).start)


def test_equilibria_command(tmp_path, pose_problem):
    import csv

    p, b = pose_problem
    q = Rotation.from_matrix(b[:3, :3]).as_quat()
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(_problem(A0, A0)))
    out = tmp_path / "eq"
    argv = ["equilibria", str(path), "--gripper", *[repr(float(x)) for x in (*b[:3, 3], *q)],
            "--out", str(out)]
    with contextlib.redirect_stdout(io.StringIO()) as so:
        assert main(argv) == 0
    lines = [x.split() for x in so.getvalue().splitlines() if not x.startswith("wrote")]
    rows = list(csv.reader(open(out / "equilibria.csv")))
    assert rows[0] == ["index", "energy", "a1", "a2", "a3", "a4", "a5", "a6"]
    assert len(rows) - 1 == len(lines) == len(p.resolved[-1].equilibria)
    assert (out / "equilibria.png").stat().st_size > 0
    for line, row in zip(lines, rows[1:], strict=True):
        a = np.array(row[2:], dtype=float)
        assert np.allclose(np.array(line[2:], dtype=float), a, rtol=1e-15)
        eq = p.rod.equilibrium(a, n=2)
        assert eq.stable and np.abs(eq.tip - b).max() <= 1e-8
        assert float(row[1]) == pytest.approx(eq.energy, rel=1e-12)
    for bad, key in ((["--gripper", "0.9", "0.5", "0", "0", "0", "0", "1"], "--gripper"),
                     (["--gripper", "0.1", "0", "0", "0", "0", "0", "2"], "--gripper.quaternion"),
                     (["--gripper", "0.1", "0", "0", "0", "0", "0", "1", "--count", "0"],
                      "--count")):
        with contextlib.redirect_stderr(io.StringIO()) as err:
            assert main(["equilibria", str(path), *bad]) == 2
        assert err.getvalue().startswith(f"rodplan: {key}:"), err.getvalue()
