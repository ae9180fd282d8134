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
    # the motion check's last valid point (b_edge verdict_only: its inserted points corrected
    # loosely, the last valid one polished) is on alpha and valid, and within two resolutions
    # of the accurate edge's
    q = b_edge(Checker(fence, 0.25), figure1.rod, a0, a1, need_last=True, verdict_only=True)
    assert 0.0 < pair.second < 1.0 and pair.second == q.s[-1]
    assert np.array_equal(to_array(last()), q.alpha[-1])
    assert fence.check_batch(q.alpha)[0].all()
    e = b_edge(Checker(fence, 0.25), figure1.rod, a0, a1, need_last=True)
    assert not e.connected
    assert np.linalg.norm(q.alpha[-1] - e.alpha[-1]) <= 0.5
    _, _, _, beta, _ = b_line(figure1.rod.tip(a0), figure1.rod.tip(a1))
    Tq = figure1.rod.tip(q.alpha)
    assert max(np.abs(Tq[k] - beta(s)).max() for k, s in enumerate(q.s)) < 1e-8
    # every point up to the last valid one passes the fence; they are alpha(s) of the line
    assert fence.check_batch(e.alpha)[0].all()
    assert np.linalg.norm(np.diff(e.alpha, axis=0), axis=1).max() <= 0.25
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
    # alpha is a curve through the vertices: at least as long as their chords; OMPL's length
    # of the chords is in y = w a (planning/metric.py), at most max(w) times their length in A
    from rodplan.planning.metric import chart_scale

    w = chart_scale(hop.rod, hop.moment_max, hop.force_max)
    chords = float(run["solution length REAL"])
    assert float(run["path length in A REAL"]) >= chords / w.max() * (1 - 1e-5)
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


def test_fill_alpha_points_lie_on_alpha_at_the_resolution(figure1):
    """The batched insertion (coarse-then-fine Newton): every inserted point has tip =
    beta(s) to 1e-8 by Rod.tip at the accurate tolerance (an integration independent of the
    corrector's), spacing at most the resolution, s increasing, det J(1) of one sign."""
    from rodplan.connect import fill_alpha

    rod = figure1.rod
    a0, a1 = figure1.start, figure1.start + 1.7 * HOP
    r = b_connect_points(rod, a0, a1)
    _, _, _, beta, xi = b_line(rod.tip(a0), rod.tip(a1))
    s, A, ins, J = fill_alpha(rod, beta, xi, r.s, r.alpha, 0.1)
    assert ins.sum() >= 10 and not ins[0] and not ins[-1]
    assert np.all(np.diff(s) > 0) and np.array_equal(A[~ins], r.alpha)
    assert np.linalg.norm(np.diff(A, axis=0), axis=1).max() <= 0.1
    T = rod.tip(A[ins])
    assert max(np.abs(T[k] - beta(x)).max() for k, x in enumerate(s[ins])) < 1e-8
    assert len(set(np.sign(np.linalg.det(J)))) == 1


def b_connect_points(rod, a0, a1):
    from rodplan.connect import b_connect

    r = b_connect(rod, a0, a1)
    assert r.connected, r.reason
    return r


def test_b_edges_longer_than_the_bound_are_not_tried(figure1):
    from rodplan.motion import B_MAX_EDGE

    res = default_resolution(figure1.rod)
    checker = Checker(figure1.freeconf, res)
    space, mv = _motion_validator(figure1, checker)
    a0 = figure1.start
    d = HOP / np.linalg.norm(HOP)
    s1, s2 = _states(space, a0, a0 + 1.01 * B_MAX_EDGE * res * d)
    assert mv.checkMotion(s1(), s2()) is False
    assert checker.checks == 0 and checker.motions == 1  # no state of it was checked


def test_b_planners_range_is_the_b_bound(hop):
    """With B, RRTConnect's default range is B_MAX_EDGE resolutions times min(w) (an edge of
    that length in y is at most B_MAX_EDGE resolutions long in the chart); a range the user
    gives is kept; with A the range is left to OMPL (0 until setup)."""
    from rodplan.motion import B_MAX_EDGE
    from rodplan.planning import solve
    from rodplan.planning.bconnection import set_b_range
    from rodplan.planning.registry import make_planner

    def range_of(problem, params):
        run = solve._Run(problem, default_resolution(problem.rod), np.random.default_rng(0),
                         None, None, True, "RRTConnect")
        planner = make_planner("RRTConnect", run.si, params)
        set_b_range(planner, "RRTConnect", params, run)
        return float(planner.params()["range"].getValue()), run

    r, run = range_of(hop, {})
    assert r == pytest.approx(B_MAX_EDGE * run.checker.resolution * run.chart.w.min())
    assert range_of(hop, {"range": 3.5})[0] == 3.5
    assert range_of(hop.replace(local_connection="A"), {})[0] == 0.0  # OMPL's, at setup


class _Band(_Fence):
    """FREECONF with a band of invalid axial forces: a4 in (lo, hi)."""

    def __init__(self, freeconf, lo, hi):
        super().__init__(freeconf, np.inf)
        self.lo, self.hi = lo, hi

    def check_batch(self, A, screen=True):
        ok, tips = self.fc.check_batch(A)
        a4 = np.asarray(A)[:, 3]
        return ok & ~((a4 > self.lo) & (a4 < self.hi)), tips


def test_unconnected_b_edge_is_not_refined(figure1):
    """An edge through a band of invalid states (its ends valid) that the continuation itself
    meets: without need_last its points are the continuation's own, farther apart than the
    resolution (nothing inserted: no caller uses them); with need_last they are refined to the
    resolution and end before the band."""
    a0 = figure1.start
    a1 = a0 + 1.7 * HOP  # a4 grows by about 5 along alpha, in steps of about 0.1
    band = _Band(figure1.freeconf, a0[3] + 1.0, a0[3] + 2.0)
    fast = b_edge(Checker(band, 0.1), figure1.rod, a0, a1)
    full = b_edge(Checker(band, 0.1), figure1.rod, a0, a1, need_last=True)
    assert not fast.connected and not full.connected
    assert fast.reason.startswith("invalid at s") and len(fast.alpha) >= 2
    assert np.linalg.norm(np.diff(fast.alpha, axis=0), axis=1).max() > 0.1
    assert np.linalg.norm(np.diff(full.alpha, axis=0), axis=1).max() <= 0.1
    assert band.check_batch(full.alpha)[0].all() and full.alpha[-1][3] <= a0[3] + 1.0
