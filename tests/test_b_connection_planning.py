"""Planning with ``local_connection: B`` (paper section 5.5): the B motion validator, the dense
B path and the outputs.

The straight line in B is checked against ``connect.b_line`` independently of the planner: for
every output row between two waypoints the gripper pose must be beta(sigma) of the line from the
first waypoint's tip to the second's, with sigma recovered from the pose itself and growing from
0 to 1. Lemma 6 (two different equilibria with one gripper pose are not B-connected) is checked on
the paper's Fig. 1 problem, whose start and goal share the gripper pose.
"""

from __future__ import annotations

import json
import os
import types

import numpy as np
import pytest
import yaml
from conftest import read_path_csv

from rodplan.cli import main
from rodplan.connect import b_line, distance_b
from rodplan.lie import se3_inverse
from rodplan.planning import plan
from rodplan.planning._ompl import ob
from rodplan.planning.bconnection import BConnectionMotion, b_edge
from rodplan.planning.space import make_space, set_state, to_array
from rodplan.planning.validity import Checker, StraightLineMotion, default_resolution
from rodplan.problem import load_problem

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
FIGURE1 = os.path.join(CONFIGS, "figure1.yaml")
#: a short hop in the chart from the Fig. 1 start: B-connected in one edge (|HOP| = 3.9)
HOP = np.array([0.3, -0.2, 0.2, 3.0, -2.0, 1.5])


@pytest.fixture(scope="module")
def figure1():
    return load_problem(FIGURE1)


@pytest.fixture(scope="module")
def hop(figure1):
    return figure1.replace(goal=figure1.start + HOP, local_connection="B")


def _sigma_on_line(b0, b1, T):
    """sigma with T = beta(sigma) on the straight line in B from b0 to b1, from T's translation
    (b0^-1 T = [exp(sigma w^ theta), sigma v]), and |T - beta(sigma)|."""
    _, _, v, beta, _ = b_line(b0, b1)
    rel = se3_inverse(b0) @ T
    sigma = float(rel[:3, 3] @ v / (v @ v))
    return sigma, float(np.abs(beta(sigma) - T).max())


def _edges(r):
    idx = np.flatnonzero(r.is_waypoint)
    return list(zip(idx[:-1], idx[1:], strict=True))


@pytest.mark.parametrize("planner", ["LazyPRM", "RRT"])
def test_short_hop_gripper_moves_on_straight_lines_in_b(hop, planner):
    r = plan(hop, planner=planner, time_limit=10.0, seed=1)
    assert r.exact and r.local_connection == "B", r.message
    assert np.array_equal(r.path[0], hop.start) and np.array_equal(r.path[-1], hop.goal)
    steps = np.linalg.norm(np.diff(r.path, axis=0), axis=1)
    assert steps.max() <= r.resolution * (1 + 1e-12)
    assert r.s[0] == 0.0 and r.s[-1] == pytest.approx(1.0)
    assert r.path_length_a == pytest.approx(steps.sum())
    # every output state valid: FREECONF and Theorem 7 at the accurate tolerance
    assert hop.freeconf.check_batch(r.path)[0].all()
    assert all(hop.rod.equilibrium(a, n=2).stable for a in r.path)
    tips = hop.rod.tip(r.path)
    assert np.allclose(r.gripper, tips, atol=1e-12)  # base_pose is the identity here
    deviation = 0.0
    for i, j in _edges(r):
        sig = []
        for k in range(i, j + 1):
            sigma, err = _sigma_on_line(tips[i], tips[j], tips[k])
            assert err < 1e-8, (k, sigma, err)
            sig.append(sigma)
        assert sig[0] == pytest.approx(0.0, abs=1e-9) and sig[-1] == pytest.approx(1.0)
        assert np.all(np.diff(sig) > 0)
        # and the rows are not the straight line in A between the waypoints
        a0, a1 = r.path[i], r.path[j]
        d = a1 - a0
        t = (r.path[i:j + 1] - a0) @ d / (d @ d)
        deviation = max(deviation, float(np.linalg.norm(
            r.path[i:j + 1] - (a0 + t[:, None] * d), axis=1).max()))
    assert deviation > 0.05


def test_b_edge_points_are_refined_to_the_resolution(figure1):
    rod, fc = figure1.rod, figure1.freeconf
    a0 = figure1.start
    a1 = a0 + 1.7 * HOP  # b_connect's own points lie up to ~1.3 apart in the chart here
    checker = Checker(fc, 0.25)
    e = b_edge(checker, rod, a0, a1)
    assert e.connected, e.reason
    assert np.array_equal(e.alpha[0], a0) and np.array_equal(e.alpha[-1], a1)
    assert np.linalg.norm(np.diff(e.alpha, axis=0), axis=1).max() <= 0.25
    assert e.s[0] == 0.0 and e.s[-1] == 1.0 and np.all(np.diff(e.s) > 0)
    _, _, _, beta, _ = b_line(rod.tip(a0), rod.tip(a1))
    T = rod.tip(e.alpha)
    assert max(np.abs(T[k] - beta(s)).max() for k, s in enumerate(e.s)) < 1e-8
    assert fc.check_batch(e.alpha)[0].all()


class _Fence:
    """FREECONF with an extra wall: a is invalid when a4 (the axial force) exceeds ``a4_max``."""

    def __init__(self, freeconf, a4_max):
        self.fc, self.a4_max = freeconf, a4_max
        self.n_nodes = freeconf.n_nodes

    def check_batch(self, A, screen=True):
        ok, tips = self.fc.check_batch(A)
        return ok & (np.asarray(A)[:, 3] <= self.a4_max), tips


def _motion_validator(problem, checker):
    space = make_space(problem.moment_max, problem.force_max)
    si = ob.SpaceInformation(space)
    return space, BConnectionMotion(si, checker, problem.rod)


def _states(space, *points):
    out = []
    for a in points:
        st = ob.State(space)
        set_state(st, a)
        out.append(st)
    return out


def test_last_valid_is_the_last_valid_point_of_alpha(figure1):
    a0 = figure1.start
    a1 = a0 + 1.7 * HOP  # a4 grows from -26.2 to -21.1 along alpha
    fence = _Fence(figure1.freeconf, a0[3] + 0.5 * 1.7 * HOP[3])  # a1 is behind the fence
    checker = Checker(fence, 0.25)
    space, mv = _motion_validator(figure1, checker)
    s1, s2, last = _states(space, a0, a1, a0)
    pair = types.SimpleNamespace(first=last(), second=-1.0)
    assert mv.checkMotion(s1(), s2(), pair) is False
    e = b_edge(Checker(fence, 0.25), figure1.rod, a0, a1, need_last=True)
    assert not e.connected
    assert 0.0 < pair.second < 1.0 and pair.second == e.s[-1]
    assert np.array_equal(to_array(last()), e.alpha[-1])
    # every point up to the last valid one passes the fence; they are alpha(s) of the line
    assert fence.check_batch(e.alpha)[0].all()
    assert np.linalg.norm(np.diff(e.alpha, axis=0), axis=1).max() <= 0.25
    _, _, _, beta, _ = b_line(figure1.rod.tip(a0), figure1.rod.tip(a1))
    T = figure1.rod.tip(e.alpha)
    assert max(np.abs(T[k] - beta(s)).max() for k, s in enumerate(e.s)) < 1e-8
    # the whole edge without the fence crosses it after the last valid s
    full = b_edge(Checker(figure1.freeconf, 0.25), figure1.rod, a0, a1)
    assert full.connected
    beyond = full.s > pair.second
    assert not fence.check_batch(full.alpha[beyond])[0].all()
    assert mv.checkMotion(s1(), s2()) is False  # the overload without lastValid
    assert b_edge(checker, figure1.rod, a0, a1).alpha.shape == (1, 6)  # a1 tested first


def test_lemma6_same_gripper_pose_is_not_one_b_edge(figure1):
    """Fig. 1: start and goal share the gripper pose; the straight line in B is the constant
    pose, the rod does not move, and the goal is not reached (Lemma 6). The straight line in A
    joins them (the paper's point)."""
    rod = figure1.rod
    assert distance_b(rod.tip(figure1.start), rod.tip(figure1.goal)) < 1e-8
    res = default_resolution(rod)
    checker = Checker(figure1.freeconf, res)
    space, mv = _motion_validator(figure1, checker)
    s1, s2, last = _states(space, figure1.start, figure1.goal, figure1.goal)
    pair = types.SimpleNamespace(first=last(), second=-1.0)
    assert mv.checkMotion(s1(), s2(), pair) is False
    assert pair.second == 1.0  # the continuation ran to s = 1 ...
    assert np.abs(to_array(last()) - figure1.start).max() < 1e-8  # ... without moving
    assert mv.checkMotion(s1(), s2()) is False
    a_mv = StraightLineMotion(ob.SpaceInformation(space), Checker(figure1.freeconf, res))
    assert a_mv.checkMotion(s1(), s2()) is True


def _read(out):
    header, data = read_path_csv(out)
    tum = np.loadtxt(os.path.join(out, "gripper.tum"), comments="#", ndmin=2)
    with np.load(os.path.join(out, "shapes.npz")) as z:
        pos = np.array(z["positions"])
    return header, data, tum, pos, json.load(open(os.path.join(out, "summary.json")))


def test_rodplan_plan_with_b_writes_the_b_path(tmp_path, hop):
    from scipy.spatial.transform import Rotation

    d = yaml.safe_load(open(FIGURE1))
    d.update(goal=hop.goal.tolist(), local_connection="B")
    d["base_pose"] = {"position": [0.2, -0.1, 0.5], "quaternion": [0.0, 0.0, 0.6, 0.8]}
    d["planner"] = {"name": "LazyPRM", "time_limit": 10}
    f = tmp_path / "hop.yaml"
    f.write_text(yaml.safe_dump(d))
    out = tmp_path / "o"
    assert main(["plan", str(f), "--out", str(out), "--quiet"]) == 0
    header, data, tum, pos, summary = _read(out)
    assert header == ["s", "waypoint", "a1", "a2", "a3", "a4", "a5", "a6"]
    assert summary["local_connection"] == "B" and summary["exact"] is True
    A = data[:, 2:]
    assert np.array_equal(A[0], hop.start) and np.array_equal(A[-1], hop.goal)
    assert data[0, 1] == 1 and data[-1, 1] == 1
    assert np.linalg.norm(np.diff(A, axis=0), axis=1).max() <= summary["resolution_a"]
    assert np.allclose(tum[:, 0], data[:, 0]) and len(tum) == len(data) == len(pos)
    problem = load_problem(str(f))
    G = problem.base_pose @ problem.rod.tip(A)
    assert np.allclose(tum[:, 1:4], G[:, :3, 3], atol=1e-12)
    R = Rotation.from_quat(tum[:, 4:8]).as_matrix()
    assert np.allclose(R, G[:, :3, :3], atol=1e-12)
    assert np.allclose(pos[:, 0], [0.2, -0.1, 0.5], atol=1e-12)
    assert np.allclose(pos[:, -1], G[:, :3, 3], atol=1e-4)
    # in the base frame the gripper moves on straight lines in B between the waypoints
    tips = problem.rod.tip(A)
    w = np.flatnonzero(data[:, 1] == 1)
    for i, j in zip(w[:-1], w[1:], strict=True):
        assert max(_sigma_on_line(tips[i], tips[j], tips[k])[1] for k in range(i, j + 1)) < 1e-8


def test_benchmark_with_b_reports_the_length_of_alpha(hop):
    from rodplan.planning.ompl_benchmark import benchmark

    r = benchmark(hop, ["LazyPRM"], runs=1, time_limit=10.0, seed=1)
    (run,) = r.runs
    assert run["solved BOOLEAN"] == "1" and not r.simplify
    assert "simplified solution length REAL" not in run  # no OMPL simplification with B
    # alpha is a curve through the vertices: at least as long as their chords, OMPL's length
    chords = float(run["solution length REAL"])
    assert float(run["path length in A REAL"]) >= chords * (1 - 1e-5)
    assert float(run["path length in A REAL"]) >= np.linalg.norm(hop.goal - hop.start)


@pytest.mark.slow
def test_figure1_with_b_needs_at_least_three_edges(figure1):
    """Lemma 7: two equilibria with one gripper pose need at least three straight lines in B."""
    p = figure1.replace(local_connection="B")
    r = plan(p, planner="LazyPRM", time_limit=120.0, seed=1)
    if r.exact:
        assert len(r.waypoints) >= 4
    else:
        assert r.message
