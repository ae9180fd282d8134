"""The tree planners' range learned from the stable set (rodplan/planning/metric.py)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from rodplan import load_problem
from rodplan.freeconf import FreeConf
from rodplan.mechanics import Rod
from rodplan.planning.metric import RANGE_PLANNERS, chart_scale, set_tree_range, tree_range
from rodplan.planning.registry import make_planner
from rodplan.planning.solve import _Run, check_resolution, seed_rngs

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
H = np.array([2 * np.pi] * 3 + [100.0] * 3)


def stable_share(fc, S, r, w, rng):
    D = rng.normal(size=S.shape)
    D /= np.linalg.norm(D, axis=1)[:, None]
    P = S + r * D / w
    inside = np.all(np.abs(P) <= H, axis=1)
    ok = np.zeros(len(P), dtype=bool)
    ok[inside] = fc.check_batch(P[inside])[0]
    return ok.mean()


@pytest.mark.parametrize("c", [(1, 1, 1), (1, 2, 0.6)])
def test_range_is_where_half_the_nearby_states_are_stable(c):
    """On the ladder extent / 2^k; on 400 fresh stable samples (another seed) about half or
    more of the states at the range are stable, and at 4 times the range few are."""
    rod = Rod(c, 0.0, 1.0)
    fc = FreeConf(rod)
    w = chart_scale(rod, 2 * np.pi, 100.0)
    r = tree_range(rod, 2 * np.pi, 100.0, w)
    extent = np.linalg.norm(2 * H * w)
    k = np.log2(extent / r)
    assert k == pytest.approx(round(k), abs=1e-9) and 1 <= round(k) <= 10
    rng = np.random.default_rng(7)
    S = []
    while sum(len(x) for x in S) < 400:
        A = rng.uniform(-H, H, (4096, 6))
        S.append(A[fc.check_batch(A)[0]])
    S = np.vstack(S)[:400]
    assert stable_share(fc, S, r, w, rng) > 0.4  # 64 samples decided >= 0.5
    assert stable_share(fc, S, 4 * r, w, rng) < 0.4


def _planner_range(problem, name, params):
    run = _Run(problem, check_resolution(problem, None), seed_rngs(0), None, None, False, name)
    planner = make_planner(name, run.si, params)
    set_tree_range(planner, name, params, run)
    return float(planner.params()["range"].getValue()), run


def test_tree_planners_get_it_and_the_user_wins():
    problem = load_problem(os.path.join(CONFIGS, "far.yaml"))
    r, run = _planner_range(problem, "RRTConnect", {})
    # OMPL keeps 6 digits of a parameter
    assert run.tree_range is not None and r == pytest.approx(run.tree_range, rel=1e-5)
    r_user, _ = _planner_range(problem, "RRTConnect", {"range": 30.0})
    assert r_user == 30.0
    assert "LazyPRM" not in RANGE_PLANNERS
    r_lazy, run = _planner_range(problem, "LazyPRM", {})  # left as OMPL made it
    fresh = make_planner("LazyPRM", run.si, {})  # held while its parameter is read
    assert r_lazy == float(fresh.params()["range"].getValue())
    assert r_lazy != pytest.approx(run.tree_range)
