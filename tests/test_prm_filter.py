"""PRM's connection filter (rodplan/planning/prm_filter.py): a new milestone is joined only to
neighbours in components it has not joined yet.

Independent numbers: a roadmap whose every edge joins two components is a forest, so its
edges number its vertices minus its components (components counted by scipy from OMPL's
PlannerData); PRMstar's roadmap, without the filter, has cycles.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from rodplan import load_problem
from rodplan.planning import plan, prm_filter
from rodplan.planning._ompl import ob, og, ou
from rodplan.planning.prm_filter import FILTERED_PLANNERS, join_new_components

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")


def _free_prm(cls, filtered: bool):
    """A PRM-type planner on the unit square, every state and motion valid."""
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(ob.AllValidStateValidityChecker(si))
    si.setup()
    planner = cls(si)
    counts = join_new_components(planner) if filtered else None
    planner.setProblemDefinition(ob.ProblemDefinition(si))
    planner.setup()
    return si, planner, counts


def _graph(si, planner):
    """(vertices, edges, components by scipy) of the planner's PlannerData."""
    pd = ob.PlannerData(si)
    planner.getPlannerData(pd)
    n = pd.numVertices()
    rows, cols = [], []
    for i in range(n):
        out = ou.vectorUint()
        pd.getEdges(i, out)
        for j in out:
            if i < j:
                rows.append(i)
                cols.append(j)
    G = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    return n, len(rows), connected_components(G, directed=False)[0]


def test_prm_with_the_filter_grows_a_forest():
    """Growing the roadmap (no expansion step) with the filter: every edge joins two
    components, so edges = vertices - components, and in a space where every motion is valid
    that is one tree; the filter skipped most of the 10 nearest of each milestone. Without it,
    PRM's roadmap has cycles."""
    assert FILTERED_PLANNERS == {"PRM"}
    si, planner, counts = _free_prm(og.PRM, True)
    planner.growRoadmap(0.05)
    n, e, c = _graph(si, planner)
    assert n >= 20
    assert e == n - c and c == 1
    assert planner.edgeCount() == e
    assert counts["tried"] == e  # every pair let through was checked, and every motion is valid
    assert counts["skipped"] > counts["tried"]
    si, planner, _ = _free_prm(og.PRM, False)
    planner.growRoadmap(0.05)
    n, e, c = _graph(si, planner)
    assert n >= 20 and e > n - c  # cycles


@pytest.mark.parametrize("local_connection", ["A", "B"])
def test_plan_filters_prm_only(monkeypatch, local_connection):
    """plan() puts the filter on PRM with A and with B (its figures in the result), not on
    PRMstar, and not with ENABLED False; every path is re-checked valid by plan()."""
    from rodplan.planning import solve

    p = load_problem(os.path.join(CONFIGS, "figure1.yaml"))
    if local_connection == "B":  # a goal one B-edge away (tests/test_b_connection_planning.py)
        p = p.replace(goal=p.start + np.array([0.3, -0.2, 0.2, 3.0, -2.0, 1.5]),
                      local_connection="B")
    made = []
    real = solve.join_new_components
    monkeypatch.setattr(solve, "join_new_components",
                        lambda planner: made.append(type(planner).__name__) or real(planner))
    on = plan(p, planner="PRM", time_limit=30.0, seed=1, clock="cpu")
    assert on.exact and made == ["PRM"]
    assert on.connection_filter["tried"] > 0
    other = plan(p, planner="PRMstar", time_limit=30.0, seed=1, clock="cpu",
                 first_solution=True)
    assert other.exact and other.connection_filter is None and made == ["PRM"]
    monkeypatch.setattr(prm_filter, "ENABLED", False)
    off = plan(p, planner="PRM", time_limit=30.0, seed=1, clock="cpu")
    assert off.exact and off.connection_filter is None and made == ["PRM"]
