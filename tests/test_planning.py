"""The OMPL plug-in: registry, motion validator, plan() end to end, seeds, callback errors."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import types

import numpy as np
import pytest

from rodplan import InvalidInputError, Rod
from rodplan.freeconf import FreeConf
from rodplan.gripper_refine import refine
from rodplan.planning import plan, registry
from rodplan.planning._ompl import ob
from rodplan.planning.solve import densify
from rodplan.planning.space import make_space, set_state, to_array
from rodplan.planning.validity import Checker, StraightLineMotion, default_resolution
from rodplan.problem import load_problem

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
REQUIRED = ["PRM", "LazyPRM", "RRTConnect", "PRMstar", "LazyPRMstar", "RRT", "RRTstar",
            "BITstar", "KPIECE1", "SBL", "EST", "BiEST"]


@pytest.fixture(scope="module")
def figure1():
    return load_problem(os.path.join(CONFIGS, "figure1.yaml"))


@pytest.fixture(scope="module")
def far():
    return load_problem(os.path.join(CONFIGS, "far.yaml"))


# ---- registry ----
def test_registry_has_the_planners():
    assert registry.REQUIRED == tuple(REQUIRED)  # the contract's twelve
    names = registry.planners()
    for n in REQUIRED:
        assert n in names and issubclass(names[n], ob.Planner)
    assert "STRRTstar" not in names and "SPARS" not in names


def test_registry_errors_list_valid_choices():
    with pytest.raises(InvalidInputError) as e:
        registry.planner_class("NoSuchPlanner")
    assert all(n in str(e.value) for n in REQUIRED)
    with pytest.raises(InvalidInputError, match="space-time"):
        registry.planner_class("STRRTstar")
    with pytest.raises(InvalidInputError) as e:
        registry.check_params("RRTConnect", {"rnage": 1.0})
    assert "valid parameters: intermediate_states, range" in str(e.value)


def test_params_are_set(figure1):
    space = make_space(figure1.moment_max, figure1.force_max)
    si = ob.SpaceInformation(space)
    p = registry.make_planner("RRTConnect", si, {"range": 2.5})
    assert float(p.params()["range"].getValue()) == 2.5
    p = registry.make_planner("PRM", si, {"max_nearest_neighbors": 3})
    assert int(p.params()["max_nearest_neighbors"].getValue()) == 3


# ---- the motion validator ----
class _TableFreeConf:
    """A FREECONF whose verdict is a function of the first coordinate (for exact answers)."""

    def __init__(self, valid):
        self.valid = valid
        self.n_nodes = 2

    def check_batch(self, A, screen=True):
        A = np.asarray(A)
        return self.valid(A[:, 0]), np.zeros((len(A), 4, 4))


@pytest.mark.parametrize("stride", [1, 2, 4, 7])
def test_first_invalid_matches_brute_force(stride):
    rng = np.random.default_rng(stride)
    for _ in range(200):
        n = int(rng.integers(1, 40))
        bad = rng.random(n) < rng.uniform(0, 0.3)
        fc = _TableFreeConf(lambda x, bad=bad: ~bad[x.astype(int)])
        c = Checker(fc, 1.0, stride=stride)
        P = np.zeros((n, 6))
        P[:, 0] = np.arange(n)
        expect = int(np.argmax(bad)) if bad.any() else -1
        assert c.first_invalid(P, need_first=True) == expect
        j = c.first_invalid(P, need_first=False)
        assert (j < 0) == (expect < 0) and (j < 0 or bad[j])


def test_motion_points_screen_only_while_mostly_invalid():
    """Motion points skip the verdict's screening pass while most recent ones were valid
    (validity.MOTION_SCREEN_BELOW, a moving average of weight MOTION_EMA per batch)."""
    from rodplan.planning.validity import MOTION_EMA, MOTION_SCREEN_BELOW

    seen = []

    class Recorder(_TableFreeConf):
        def check_batch(self, A, screen=True):
            seen.append(screen)
            return super().check_batch(A)

    c = Checker(Recorder(lambda x: x < 0.5), 1.0, stride=1)
    good, bad = np.zeros((4, 6)), np.ones((4, 6))
    c.first_invalid(good, need_first=True)
    assert seen == [False]  # a fresh checker expects valid motions
    share, k = 1.0, 0
    while share >= MOTION_SCREEN_BELOW:  # all-invalid batches pull the average down
        c.first_invalid(bad, need_first=True)
        share -= MOTION_EMA * share
        k += 1
    assert seen[1:] == [False] * k and c.motion_valid_share == pytest.approx(share)
    c.first_invalid(bad, need_first=True)
    assert seen[-1] is True
    c.check(good)  # a state check (not a motion) always screens and leaves the average alone
    assert seen[-1] is True and c.motion_valid_share == pytest.approx(share * (1 - MOTION_EMA))


def test_segment_spacing_and_last_valid():
    # valid iff x < 3.3: the segment from x = 0 to x = 10 at resolution 0.5 has points
    # t = j / 20, x = j / 2; the first invalid is x = 3.5 (j = 7), the last valid t = 6 / 20
    c = Checker(_TableFreeConf(lambda x: x < 3.3), 0.5)
    a0, a1 = np.zeros(6), np.zeros(6)
    a1[0] = 10.0
    P = c.segment(a0, a1)
    assert len(P) == 20 and np.allclose(np.diff(P[:, 0]), 0.5) and np.array_equal(P[-1], a1)
    assert c.motion(a0, a1, need_first=True) == (False, 6 / 20)
    assert c.motion(a0, a1 * 0.3, need_first=True) == (True, 1.0)

    space = make_space(20.0, 20.0)
    si = ob.SpaceInformation(space)
    mv = StraightLineMotion(si, c)
    s1, s2, last = ob.State(space), ob.State(space), ob.State(space)
    set_state(s1, a0)
    set_state(s2, a1)
    pair = types.SimpleNamespace(first=last(), second=-1.0)
    assert mv.checkMotion(s1(), s2(), pair) is False
    assert pair.second == pytest.approx(0.3)
    assert to_array(last())[0] == pytest.approx(3.0)
    assert mv.checkMotion(s1(), s2()) is False
    pair = types.SimpleNamespace(first=None, second=-1.0)  # OMPL may pass no state
    assert mv.checkMotion(s1(), s2(), pair) is False and pair.second == pytest.approx(0.3)


def test_default_resolution_scales_with_the_rod():
    assert default_resolution(Rod((1, 1, 1))) == 0.5
    assert default_resolution(Rod((2, 3, 4), length=2.0)) == pytest.approx(0.5 * 2 / 4)


# ---- plan() ----
def _assert_path(problem, r):
    assert r.solved and r.exact, r.message
    assert np.array_equal(r.path[0], problem.start) and np.array_equal(r.path[-1], problem.goal)
    assert r.is_waypoint[0] and r.is_waypoint[-1] and r.is_waypoint.sum() == len(r.waypoints)
    steps = np.linalg.norm(np.diff(r.path, axis=0), axis=1)
    assert steps.max() <= r.resolution * (1 + 1e-12)
    assert r.s[0] == 0.0 and r.s[-1] == pytest.approx(1.0) and np.all(np.diff(r.s) >= 0)
    assert r.path_length_a == pytest.approx(steps.sum())
    ok, _ = problem.freeconf.check_batch(r.path)
    assert ok.all()
    assert np.allclose(r.gripper, problem.base_pose @ problem.rod.tip(r.path), atol=1e-12)


@pytest.mark.parametrize("name", REQUIRED)
def test_required_planners_solve_figure1(figure1, name):
    # figure1's start and goal are one straight line apart: every required planner solves it
    # in well under 0.5 s; the limit is CPU time, so a loaded machine (PRM once tried a single
    # motion in 5 s of wall time beside a benchmark of two processes) gets the same work
    r = plan(figure1, planner=name, time_limit=5.0, seed=3, clock="cpu")
    _assert_path(figure1, r)
    assert r.planner == name and r.checks > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", list(registry.planners()))
def test_every_planner_on_far(far, name):
    r = plan(far, planner=name, time_limit=5.0, seed=1)
    if r.exact:
        _assert_path(far, r)
    else:  # some planners (FMT, SST, ...) may need longer; then the result says so
        assert r.message


def test_far_problem_prm_and_lazyprm(far):
    for name in ("PRM", "LazyPRM"):
        for seed in range(3):
            r = plan(far, planner=name, time_limit=10.0, seed=seed)
            _assert_path(far, r)
            assert len(r.waypoints) >= 3  # no straight line joins start and goal


def test_same_seed_same_path(far):
    r1 = plan(far, planner="RRTConnect", time_limit=5.0, seed=7, simplify=False)
    r2 = plan(far, planner="RRTConnect", time_limit=5.0, seed=7, simplify=False)
    assert r1.exact and r2.exact and r1.seed == r2.seed == 7
    assert np.array_equal(r1.waypoints, r2.waypoints)
    r3 = plan(far, planner="RRTConnect", time_limit=5.0, seed=8, simplify=False)
    assert not np.array_equal(r1.waypoints, r3.waypoints)


def test_simplification_keeps_straight_lines(far):
    # RRTConnect: one thread and the seed make its raw path the same in both runs (PRM grows
    # its roadmap in time slices, so two runs of one seed can find different paths)
    r = plan(far, planner="RRTConnect", time_limit=5.0, seed=2, simplify=True)
    raw = plan(far, planner="RRTConnect", time_limit=5.0, seed=2, simplify=False)
    _assert_path(far, r)
    assert r.simplified
    assert r.path_length_a <= raw.path_length_a * (1 + 1e-9)
    # the dense path is the vertices joined by the motion checker's points, refined until
    # dense in the gripper's space too
    A, flags = densify(Checker(far.freeconf, r.resolution), r.waypoints)
    A, flags, _ = refine(far.rod, A, flags)
    assert np.array_equal(A, r.path) and np.array_equal(flags, r.is_waypoint)


def test_via_points_are_visited(figure1):
    mid = figure1.start + 0.5 * (figure1.goal - figure1.start)
    p = figure1.replace(via=mid[None, :], time_limit=2.0)
    r = plan(p, planner="RRTConnect", seed=1)
    _assert_path(p, r)
    hits = np.flatnonzero(np.all(r.path == mid, axis=1))
    assert len(hits) == 1 and r.is_waypoint[hits[0]]


def test_base_pose_moves_gripper_and_shapes(figure1):
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    T[:3, 3] = [0.3, -0.2, 1.0]
    p = figure1.replace(base_pose=T)
    r = plan(p, planner="RRTConnect", time_limit=2.0, seed=1)
    _assert_path(p, r)
    # the centre line starts at the base gripper and ends at the moving one
    assert np.allclose(r.positions[:, 0], T[:3, 3], atol=1e-12)
    assert np.allclose(r.positions[:, -1], r.gripper[:, :3, 3], atol=1e-4)


def test_no_time_no_solution(far):
    r = plan(far, planner="PRM", time_limit=1e-9, seed=1)
    assert not r.solved and not r.exact and r.message and len(r.path) == 0


class _Boom(RuntimeError):
    pass


def test_exception_in_callback_is_raised_unchanged(figure1, monkeypatch):
    calls = {"n": 0}
    original = FreeConf.check_batch

    def flaky(self, A, screen=True):
        calls["n"] += 1
        if calls["n"] > 3:
            raise _Boom("raised inside a validity callback")
        return original(self, A, screen)

    monkeypatch.setattr(FreeConf, "check_batch", flaky)
    for name in ("PRM", "RRTConnect", "KPIECE1"):
        calls["n"] = 0
        with pytest.raises(_Boom, match="inside a validity callback"):
            plan(figure1, planner=name, time_limit=20.0, seed=1)


def test_fresh_process_exits_cleanly():
    code = (
        "import rodplan, os\n"
        "from rodplan.problem import load_problem\n"
        "from rodplan.planning import plan\n"
        f"p = load_problem({os.path.join(CONFIGS, 'figure1.yaml')!r})\n"
        "r = plan(p, planner='RRTConnect', time_limit=2.0, seed=1)\n"
        "assert r.exact\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "ok"


def test_time_limit_and_seed_checked(figure1):
    with pytest.raises(InvalidInputError):
        plan(figure1, time_limit=-1.0)
    with pytest.raises(InvalidInputError):
        plan(figure1, time_limit=math.inf)
    with pytest.raises(InvalidInputError):
        plan(figure1, seed=-3)


def test_a_failure_inside_ompl_is_a_planning_error(figure1, monkeypatch, capsys, tmp_path):
    """An ompl::Exception (a RuntimeError in Python) thrown by the planner's own code is a
    PlanningError naming the planner: exit status 1 and one line, not a traceback."""
    import rodplan
    from rodplan.cli import main
    from rodplan.planning import solve

    class Failing:
        def setProblemDefinition(self, pdef):
            pass

        def setup(self):
            raise RuntimeError("injected ompl::Exception")

    monkeypatch.setattr(solve, "make_planner", lambda *args, **kw: Failing())
    with pytest.raises(rodplan.PlanningError,
                       match=r"^planner PRM: OMPL failed: injected ompl::Exception$"):
        plan(figure1, time_limit=1.0, seed=0)
    out = tmp_path / "o"
    assert main(["plan", figure1.source, "--out", str(out), "--quiet"]) == 1
    assert capsys.readouterr().err == (
        "rodplan: planner PRM: OMPL failed: injected ompl::Exception\n")
    assert not out.exists()
