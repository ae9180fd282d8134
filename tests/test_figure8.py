"""configs/figure8.yaml, the paper's Fig. 8: a zoo of distinct stable equilibria that share one
gripper pose, visited in order (start, via points, goal), planned end to end.

The configurations are checked independently of the planner (``Rod.equilibrium``: Theorem 7
with the full count at the accurate tolerance, and its tip), and the planned path is read back
from the files ``rodplan plan`` writes.
"""

from __future__ import annotations

import contextlib
import io
import os

import numpy as np
import pytest
from conftest import read_path_csv

from rodplan.cli import main
from rodplan.problem import load_problem

FIGURE8 = os.path.join(os.path.dirname(__file__), "..", "configs", "figure8.yaml")


@pytest.fixture(scope="module")
def problem():
    return load_problem(FIGURE8)


def test_the_zoo_shares_the_start_gripper_pose(problem):
    """Six distinct equilibria (the paper's frames a, e, i, m, q, u), each stable by Theorem 7
    (full count, accurate tolerance) with the start's gripper pose to 1e-8 in every entry."""
    rod = problem.rod
    zoo = [problem.start, *problem.via, problem.goal]
    assert len(zoo) >= 6
    b = rod.equilibrium(problem.start, n=2).tip
    for a in zoo:
        eq = rod.equilibrium(a, n=2)
        assert eq.stable
        assert np.abs(eq.tip - b).max() <= 1e-8
    Z = np.array(zoo)
    D = np.linalg.norm(Z[:, None] - Z[None], axis=2) + np.eye(len(Z)) * 1e9
    assert D.min() > 1e-3 * np.abs(Z).max()  # distinct equilibria, not one found twice


def test_each_consecutive_pair_is_one_straight_line_in_a(problem):
    """Each consecutive pair is A-connected: the straight line is valid (FREECONF: stability,
    self-collision) at the planner's resolution and at a ten times finer one."""
    from rodplan.connect import a_connected, default_resolution
    from rodplan.motion import Checker

    zoo = [problem.start, *problem.via, problem.goal]
    res = default_resolution(problem.rod)
    checker = Checker(problem.freeconf, res)
    for a0, a1 in zip(zoo, zoo[1:], strict=False):
        assert checker.motion(a0, a1, need_first=True) == (True, 1.0)
        assert a_connected(problem.freeconf.check_batch, a0, a1, res / 10)


def test_plan_visits_every_via_point_in_order(problem, tmp_path):
    out = tmp_path / "figure8"
    with contextlib.redirect_stdout(io.StringIO()) as so:
        status = main(["plan", FIGURE8, "--time", "10", "--seed", "1", "--out", str(out),
                       "--quiet"])
    assert status == 0, so.getvalue()
    header, data = read_path_csv(out)
    assert header[:2] == ["s", "waypoint"]
    A, is_wp = data[:, 2:8], data[:, 1] > 0.5
    assert np.array_equal(A[0], problem.start) and np.array_equal(A[-1], problem.goal)
    last = 0
    for v in problem.via:
        hits = np.flatnonzero(np.all(A == v, axis=1) & is_wp)
        hits = hits[hits > last]
        assert len(hits), f"via point {v.tolist()} not on the path after row {last}"
        last = int(hits[0])
    assert last < len(A) - 1
    # the gripper is at the start's pose at every via point
    tum = np.array([line.split() for line in open(out / "gripper.tum")
                    if not line.startswith("#")], dtype=float)
    assert len(tum) == len(A)
    from scipy.spatial.transform import Rotation

    def pose(row):
        return Rotation.from_quat(row[4:8]).as_matrix(), row[1:4]

    R0, p0 = pose(tum[0])
    for v in problem.via:
        k = int(np.flatnonzero(np.all(A == v, axis=1))[0])
        R, p = pose(tum[k])
        assert np.abs(R - R0).max() < 1e-7 and np.abs(p - p0).max() < 1e-7
