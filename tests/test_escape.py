"""The escape tree of a cornered start or goal (rodplan/planning/escape.py).

On a free set whose shape is known exactly (a thin straight tube opening into a ball) the
openness of the probes and the escape's branch are checked against the geometry; on a problem
of the class table whose goal is cornered, plan() finds a path that FREECONF accepts state by
state.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from rodplan import load_problem, plan
from rodplan.planning.escape import ESCAPE_OPEN, ESCAPE_PROBES, Escape, escape_rng
from rodplan.planning.space import Chart

HERE = os.path.dirname(__file__)

# the free set in the box [-1, 1]^6: a tube of radius DELTA about the segment from P0 to P1 on
# the first axis, and a ball of radius BALL_R about BALL_C, which the tube enters
P0, P1 = np.array([-0.5, 0, 0, 0, 0, 0.0]), np.array([0.3, 0, 0, 0, 0, 0.0])
DELTA = 0.004
BALL_C, BALL_R = np.array([0.6, 0, 0, 0, 0, 0.0]), 0.3
RES = 0.001


def free(A: np.ndarray) -> np.ndarray:
    A = np.atleast_2d(A)
    t = np.clip((A - P0) @ (P1 - P0) / ((P1 - P0) @ (P1 - P0)), 0.0, 1.0)
    tube = np.linalg.norm(A - (P0 + t[:, None] * (P1 - P0)), axis=1) < DELTA
    return tube | (np.linalg.norm(A - BALL_C, axis=1) < BALL_R)


class TubeChecker:
    """The parts of rodplan.motion.Checker the escape uses, on the free set above."""

    def __init__(self):
        self.checks = 0

    def check(self, A):
        self.checks += len(A)
        return free(A)


class Straight:
    """A straight-line motion check at resolution RES, as local connection A makes it."""

    def check_motion(self, checker, rod, a0, a1, need_last):
        n = max(1, int(np.ceil(np.linalg.norm(a1 - a0) / RES)))
        ok = checker.check(a0 + np.arange(1, n + 1)[:, None] / n * (a1 - a0))
        return bool(ok.all()), None, 1.0


def escape(seed=0):
    checker = TubeChecker()
    chart = Chart(1.0, 1.0)  # the box [-1, 1]^6, y = a
    return Escape(checker, Straight(), None, chart, escape_rng(seed)), checker


def test_an_open_end_is_left_alone():
    """Inside the ball, farther than the probe radius from its boundary, every probe is valid:
    nothing but the probes is checked and no branch is returned."""
    esc, checker = escape()
    assert esc.radius == pytest.approx(0.01 * 2 * np.sqrt(6))
    branch, info = esc(BALL_C, 10.0, time.perf_counter)
    assert branch is None and not info["cornered"] and info["openness"] == 1.0
    assert checker.checks == ESCAPE_PROBES


def test_the_tube_end_escapes_into_the_ball():
    """At the tube's far end a probe at distance r is valid only within the angle DELTA / r
    of the tube's axis (about 1e-6 of the directions in 6-D): the end is cornered. The branch
    found runs from it through the tube, every state and edge free, to a vertex in the ball
    at least as open as ESCAPE_OPEN."""
    esc, checker = escape()
    branch, info = esc(P0, 30.0, time.perf_counter)
    assert info["cornered"] and info["openness"] == 0.0
    assert branch is not None, info
    np.testing.assert_array_equal(branch[0], P0)
    assert free(branch).all()
    for a0, a1 in zip(branch[:-1], branch[1:], strict=True):
        assert Straight().check_motion(checker, None, a0, a1, False)[0]
    end = branch[-1]
    # through the whole tube: a probe at distance r from a point of the tube can be valid
    # only if the point is within r of the ball (or r DELTA-close to the axis's direction)
    assert np.linalg.norm(end - BALL_C) < BALL_R + esc.radius
    assert end[0] > P1[0] - esc.radius
    assert info["exit_openness"] >= ESCAPE_OPEN
    # the exit is the farthest vertex when it was probed (w = 1: y = a)
    assert info["distance"] == pytest.approx(np.linalg.norm(end - P0), rel=1e-12)


def test_the_escape_keeps_to_its_time():
    """With no time the tree does not grow: the end's probes only, and no branch."""
    esc, checker = escape()
    branch, info = esc(P0, 0.0, time.perf_counter)
    assert branch is None and info["cornered"] and info["vertices"] == 1
    assert checker.checks == ESCAPE_PROBES


def test_plan_from_a_cornered_goal():
    """A far problem of the class table (c = (1, 2, 0.6), an icosahedron near the rod) whose
    goal is cornered: none of 200 states at distance 1 around it (in the planner's
    coordinates) is stable, and PRM, LazyPRM and RRTConnect timed out on it at 10 s before the
    escape. With it RRTConnect solves it, and FREECONF accepts every state of the output."""
    problem = load_problem(os.path.join(HERE, "data", "escape_cornered_goal.yaml"))
    r = plan(problem, planner="RRTConnect", time_limit=20.0, simplify=False, clock="cpu",
             first_solution=True)
    assert r.solved and r.exact, r.message
    goal = [e for e in r.escapes if e["end"] == "goal"]
    assert goal and goal[0]["used"] and goal[0]["openness"] < ESCAPE_OPEN
    ok, _ = problem.freeconf.check_batch(r.path)
    assert ok.all()
    np.testing.assert_allclose(r.path[0], problem.start, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.path[-1], problem.goal, rtol=0, atol=1e-12)


def test_bench_escape_counts_the_cornered_end(capsys):
    """scripts/bench_escape.py on that problem: its goal is the one cornered end of two."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "bench_escape", os.path.join(HERE, "..", "scripts", "bench_escape.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main([os.path.join(HERE, "data", "escape_cornered_goal.yaml"), "--time", "0.2",
                     "--seeds", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("data/escape_cornered_goal.yaml goal: 0% open;"), out
    assert "cornered ends: 1 of 2" in out
