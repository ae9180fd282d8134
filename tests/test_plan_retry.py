"""plan() plans again at half the motion-check resolution when the output re-check refuses a
path whose motion checks passed (rodplan/planning/solve.py, RETRY_MIN_S)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from rodplan.planning import plan, solve
from rodplan.problem import load_problem

HERE = os.path.dirname(__file__)
CONFIGS = os.path.join(HERE, "..", "configs")


def test_a_refused_path_is_planned_again_at_half_the_resolution(monkeypatch):
    """The re-check refuses the first path (patched to, once): the second attempt plans at half
    the resolution, its path passes the real re-check (every state FREECONF-valid and stable
    at the tighter tolerance, checked here again), and times and counts are the sums."""
    problem = load_problem(os.path.join(CONFIGS, "figure1.yaml"))
    real, calls = solve.recheck, []

    def refuse_once(problem, A, n_nodes):
        calls.append(len(A))
        bad, why, pos = real(problem, A, n_nodes)
        return (len(A) // 2, "refused by the test", pos) if len(calls) == 1 else (bad, why, pos)

    monkeypatch.setattr(solve, "recheck", refuse_once)
    attempts, times = [], []
    inner = solve._plan

    def attempt(*a):
        attempts.append(a)
        out = inner(*a)
        times.append(out.time_s)  # before plan() adds the earlier attempts' times
        return out

    monkeypatch.setattr(solve, "_plan", attempt)
    r = plan(problem, planner="RRTConnect", time_limit=20, simplify=False, seed=3)
    res0 = solve.check_resolution(problem, None)
    assert r.solved and r.exact and r.retries == 1
    assert r.resolution == pytest.approx(res0 / 2)
    assert "refused by the test" in r.message and "planned again" in r.message
    assert [a[6] for a in attempts] == [res0, res0 / 2]  # the resolution of each attempt
    assert attempts[1][3] == pytest.approx(20 - times[0])  # the time that was left
    assert r.time_s == pytest.approx(times[0] + times[1])
    ok, _ = problem.freeconf.check_batch(r.path)
    stable, _, _, _ = problem.rod.shapes(r.path, 16, rtol=solve.RECHECK_RTOL)
    assert np.all(ok) and np.all(stable)


def test_no_retry_when_no_time_is_left(monkeypatch):
    """With less than RETRY_MIN_S left, a refused path stays refused: unsolved, no path."""
    problem = load_problem(os.path.join(CONFIGS, "figure1.yaml"))
    monkeypatch.setattr(solve, "RETRY_MIN_S", 1e9)
    monkeypatch.setattr(solve, "recheck",
                        lambda problem, A, n: (0, "refused by the test", np.zeros((len(A), 2, 3))))
    r = plan(problem, planner="RRTConnect", time_limit=5, simplify=False, seed=3)
    assert not r.solved and r.recheck_failed and r.retries == 0 and len(r.path) == 0
    assert "refused by the test" in r.message


@pytest.mark.slow
def test_a_real_missed_stretch_is_planned_around():
    """A problem of `c1,1,1-pose-free-r0.02-A` (make_planning_classes.py --seed 0, p06) where
    RRTConnect's path at the default resolution 0.5 passed its motion checks but a denser
    output state is unstable (a conjugate point): planned again at 0.25, solved."""
    problem = load_problem(os.path.join(HERE, "data", "retry_pose_free_r002.yaml"))
    r = plan(problem, planner="RRTConnect", time_limit=10, simplify=False, clock="cpu",
             first_solution=True)
    assert r.exact and r.retries >= 1 and "unstable" in r.message
