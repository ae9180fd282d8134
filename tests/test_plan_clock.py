"""plan(clock="cpu"): a time limit of this process's CPU time, whatever the machine's load;
clock="wall" as before; the wall-time safety cap of the CPU clock."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import yaml

from rodplan import InvalidInputError
from rodplan.planning import clock, plan
from rodplan.problem import load_problem, problem_from_dict

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")


@pytest.fixture(scope="module")
def stuck():
    """configs/far.yaml (97.5 apart in the chart) with RRT of range 1e-3: steps of a
    thousandth across a box about 370 wide, so no path within seconds; the planner runs to its
    limit. (Not RRTConnect: its connect loop does not test the termination condition, and with
    such a range it runs on for minutes.)"""
    with open(os.path.join(CONFIGS, "far.yaml")) as f:
        d = yaml.safe_load(f)
    d["planner"] = {"name": "RRT", "params": {"range": 1e-3}, "time_limit": 10}
    return problem_from_dict(d)


@pytest.fixture
def one_busy_core():
    """This process (all its threads: the kernel's lane threads an earlier test started, and
    the planner threads it starts) and a busy process on one core, so the planner gets about
    half of it: wall time about twice the CPU time."""
    core = min(os.sched_getaffinity(0))
    before = os.sched_getaffinity(0)
    busy = subprocess.Popen([sys.executable, "-c", f"import os\nos.sched_setaffinity(0, {{{core}}})"
                             "\nwhile True: pass"])
    _pin_threads({core})
    try:
        yield
    finally:
        _pin_threads(before)
        busy.kill()
        busy.wait()


def _pin_threads(cores) -> None:
    """sched_setaffinity acts on one thread: set it for every thread of this process."""
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), cores)
        except OSError:  # the thread ended meanwhile
            pass


def test_cpu_limit_is_cpu_time_beside_a_busy_process(stuck, one_busy_core):
    figure1 = load_problem(os.path.join(CONFIGS, "figure1.yaml"))
    # RRT never reaches the goal; PRMstar (solution thread, roadmap) optimizes to the limit
    # (no cost threshold)
    for problem, name, exact in ((stuck, "RRT", False), (figure1, "PRMstar", True)):
        r = plan(problem, planner=name, time_limit=0.5, seed=2, simplify=False, clock="cpu")
        assert r.clock == "cpu" and r.exact is exact, r.message
        assert r.time_s == r.cpu_s
        # the limit, plus the work in progress when it passes (a batch of checks, a poll of
        # 10 ms of wall time; PRMstar ended at 0.63 s once in a fresh clone, so not 0.6): far
        # below the 10 s the stuck planner would run on, far above the ~0.25 s of CPU a
        # wall-clock limit would have bought here
        assert 0.5 <= r.cpu_s <= 0.8, (name, r.cpu_s, r.wall_s)
        assert r.wall_s > 1.3 * r.cpu_s, (name, r.cpu_s, r.wall_s)  # the busy process's share
    # the wall clock as before: the limit is elapsed time, of which the planner got part
    r = plan(stuck, time_limit=0.5, seed=2, simplify=False)
    assert r.clock == "wall" and not r.exact and r.time_s == r.wall_s
    assert 0.5 <= r.wall_s <= 0.7, r.wall_s
    assert r.cpu_s < 0.8 * r.wall_s, (r.cpu_s, r.wall_s)


def test_cpu_clock_wall_cap(stuck, monkeypatch):
    """A process that never gets its CPU time (here: the CPU clock is never read) still
    stops, at WALL_CAP times the limit of wall time."""
    monkeypatch.setattr(clock, "WALL_CAP", 2.0)
    monkeypatch.setattr(clock, "POLL_S", float("inf"))
    r = plan(stuck, time_limit=0.4, seed=2, simplify=False, clock="cpu")
    assert not r.exact and 0.8 <= r.wall_s <= 1.2, r.wall_s


def test_bad_clock():
    figure1 = load_problem(os.path.join(CONFIGS, "figure1.yaml"))
    with pytest.raises(InvalidInputError, match=r"`clock`: must be one of wall, cpu.*'gpu'"):
        plan(figure1, time_limit=1.0, clock="gpu")
