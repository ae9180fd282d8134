"""The planner's metric (planning/metric.py, space.Chart) and the lazy planners' query bias.

- The chart map y = w a is inverted exactly at the OMPL boundary, and a straight line in y is
  the straight line in a (the motion validator sees chart points).
- w_m is the ratio of the stable set's force and moment spreads, estimated here from an
  independent sample with ``Rod.is_stable`` (not FREECONF, another seed): they agree within the
  estimate's sampling error.
- Issue 13's far problem of c = (1, 0.7, 1.6) whose start lies at the fringe of the stable set:
  LazyPRM timed out on it (0 of 3 such problems in 10 s, 0 of 4 in 60 s in the issue); with the
  query bias it is solved, and the path is valid in the chart.
"""

from __future__ import annotations

import numpy as np
import pytest

from rodplan import Rod
from rodplan.problem import Problem

BOX = (2 * np.pi, 100.0)
#: issue 13's recipe (40 valid samples of the paper's box, rng 0): sample 0 (f3 = 57, at the
#: fringe of the stable set) and sample 8, 81.8 apart in the chart
FRINGE_START = [5.641592604240351, -0.5020875872869892, 3.238716188154834,
                -0.5154609024762067, 5.862432039354076, 57.157140142761506]
FRINGE_GOAL = [-4.675679844383669, 4.486550895827387, 1.9567785608476669,
               -26.087503770351518, -20.50734929366314, -15.023068625656492]


def test_chart_round_trip_and_lines():
    from rodplan.planning._ompl import ob
    from rodplan.planning.space import Chart

    w = np.array([4.6, 4.6, 4.6, 1.0, 1.0, 1.0])
    chart = Chart(*BOX, w)
    space = chart.make_space()
    b = space.getBounds()
    assert b.high[0] == pytest.approx(4.6 * BOX[0]) and b.high[5] == pytest.approx(BOX[1])
    rng = np.random.default_rng(0)
    a0, a1 = rng.uniform(-1, 1, (2, 6)) * chart.half_widths
    s0, s1 = chart.make_state(space, a0), chart.make_state(space, a1)
    np.testing.assert_allclose(chart.to_array(s0), a0, rtol=1e-15, atol=1e-13)
    assert s0[0] == pytest.approx(4.6 * a0[0]) and s0[3] == pytest.approx(a0[3])
    # OMPL's interpolation in y at t is the chart point a0 + t (a1 - a0)
    mid = ob.State(space)
    space.interpolate(s0(), s1(), 0.3, mid())
    np.testing.assert_allclose(chart.to_array(mid), a0 + 0.3 * (a1 - a0), atol=1e-12)


@pytest.mark.parametrize("c", [(1.0, 1.0, 1.0), (1.0, 0.7, 1.6)])
def test_scale_is_the_stable_sets_spread_ratio(c):
    from rodplan.planning.metric import METRIC_SAMPLES, chart_scale

    rod = Rod(c, 0.0, 1.0)
    w = chart_scale(rod, *BOX)
    assert np.all(w[3:] == 1.0) and np.all(w[:3] == w[0])
    rng = np.random.default_rng(12345)
    h = np.array([BOX[0]] * 3 + [BOX[1]] * 3)
    A = rng.uniform(-h, h, (30000, 6))
    S = A[rod.is_stable(A)]
    assert len(S) > 200
    ratio = np.sqrt(np.mean(S[:, 3:] ** 2)) / np.sqrt(np.mean(S[:, :3] ** 2))
    # relative error of an RMS ratio from n samples ~ 1/sqrt(2n) per factor: 3 sigma of both
    tol = 3 * np.sqrt(2) / np.sqrt(2 * METRIC_SAMPLES * 3) + 3 / np.sqrt(2 * len(S) * 3)
    assert w[0] == pytest.approx(ratio, rel=tol)
    assert w[0] > 3  # forces dominate the plain chart's distances several times over
    assert chart_scale(rod, *BOX, metric="chart").tolist() == [1.0] * 6


@pytest.mark.slow
def test_lazyprm_solves_issue13_fringe_problem():
    from rodplan.connect import a_connected
    from rodplan.planning import plan

    rod = Rod((1.0, 0.7, 1.6), 0.0, 1.0)
    p = Problem(rod=rod, moment_max=BOX[0], force_max=BOX[1], start=np.array(FRINGE_START),
                goal=np.array(FRINGE_GOAL))
    r = plan(p, planner="LazyPRM", time_limit=30.0, seed=1, simplify=False)
    assert r.exact, r.message
    W = r.waypoints
    assert all(a_connected(p.freeconf.check_batch, a, b, 0.1)  # finer than the planner's
               for a, b in zip(W[:-1], W[1:], strict=True))
    assert np.all(rod.is_stable(r.path))
