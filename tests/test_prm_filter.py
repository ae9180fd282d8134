"""PRM's connection filter (rodplan/planning/prm_filter.py)."""

from __future__ import annotations

import os

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from rodplan import load_problem
from rodplan.planning import plan, prm_filter, solve
from rodplan.planning._ompl import ob
from rodplan.planning.prm_filter import ComponentFilter
from rodplan.planning.solve import _Run, check_resolution, seed_rngs

HERE = os.path.dirname(__file__)


def _labels(n, edges):
    """Components of n vertices and edges by scipy (the reference for the union-find)."""
    e = np.array(edges, dtype=np.int64).reshape(-1, 2)
    G = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return connected_components(G, directed=False)[1]


def test_filter_components_are_those_of_the_valid_pairs():
    """Pairs offered in random order with random verdicts: a pair is skipped exactly when the
    valid pairs before it join its ends (scipy's components of those edges), and a pair let
    through then found invalid joins nothing."""
    rng = np.random.default_rng(2)
    f = ComponentFilter()
    valid = []
    skipped = 0
    for _ in range(400):
        n, m = (int(x) for x in rng.integers(80, size=2))
        lab = _labels(80, valid) if valid else np.arange(80)
        let = f(n, m)
        assert let == (lab[n] != lab[m])
        if let:
            ok = bool(rng.random() < 0.3)
            f.checked(ok)
            if ok:
                valid.append((n, m))
        else:
            skipped += 1
    assert skipped > 20 and len(valid) > 20
    assert f.figures() == {"tried": 400 - skipped, "skipped": skipped}
    f.checked(True)  # a verdict without a pair let through before it: nothing joins
    assert f(0, 79) == (_labels(80, valid)[0] != _labels(80, valid)[79])


class _Recording(ComponentFilter):
    """The filter, and the chart points of the pairs it let through (from the motion check
    that follows each) and the pairs it skipped."""

    motion = None

    def __init__(self):
        super().__init__()
        self.points = {}
        self.skips = []

    def __call__(self, n, m):
        let = super().__call__(n, m)
        if not let:
            self.skips.append((int(n), int(m)))
        return let

    def checked(self, ok):
        import threading

        pair = self._pending.get(threading.get_ident())
        if pair is not None:
            a1, a2 = self.motion.last
            self.points[pair[0]], self.points[pair[1]] = a1.tobytes(), a2.tobytes()
        super().checked(ok)


def test_filter_skips_only_pairs_in_one_of_prms_own_components(monkeypatch):
    """PRM for 1 s of CPU on a problem whose roadmap stays in several components: every pair the
    filter skipped is in one component of PRM's own disjoint sets (the PlannerData's vertex
    tags: OMPL's code, not ours), and the filter's components refine PRM's; it skipped pairs."""
    problem = load_problem(os.path.join(HERE, "data", "bridge_prm_components.yaml"))
    made, filters = [], []
    real = solve.make_planner
    monkeypatch.setattr(solve, "make_planner", lambda *a, **k: made.append(real(*a, **k))
                        or made[-1])
    monkeypatch.setattr(solve, "ComponentFilter", lambda: filters.append(_Recording())
                        or filters[-1])
    run = _Run(problem, check_resolution(problem, None), seed_rngs(4), None, None, False,
               "PRM", escape=False)
    strategy = run.motion.strategy

    class Spy:  # the motion check's ends, for the recording filter
        last = None

        def check_motion(self, checker, rod, a1, a2, want_last):
            Spy.last = (a1.copy(), a2.copy())
            return strategy.check_motion(checker, rod, a1, a2, want_last)

    run.motion.strategy = Spy()
    _Recording.motion = Spy
    run.solve_leg(problem.start, problem.goal, "PRM", {}, 1.0, clock="cpu")
    f = filters[-1]
    pd = ob.PlannerData(run.si)
    made[-1].getPlannerData(pd)
    tags = {}
    for i in range(pd.numVertices()):
        v = pd.getVertex(i)
        tags[run.chart.to_array(v.getState()).tobytes()] = v.getTag()
    assert len(f.skips) >= 10 and len(set(tags.values())) >= 2
    for n, m in f.skips:
        assert tags[f.points[n]] == tags[f.points[m]]
    theirs = {}
    for i, key in f.points.items():
        if key in tags:  # a vertex with an edge (PRM's PlannerData has no lone vertices)
            theirs.setdefault(f.find(i), set()).add(tags[key])
    assert theirs and all(len(t) == 1 for t in theirs.values())
    assert run.filter_figures == f.figures()


def test_prm_off_and_on_the_filter_plan_valid_paths(monkeypatch):
    """plan() with PRM reports the filter's figures, and without it (ENABLED False) none; both
    paths are re-checked valid by plan() (its output check), so only the figures differ."""
    problem = load_problem(os.path.join(HERE, "..", "configs", "far.yaml"))
    on = plan(problem, planner="PRM", time_limit=10.0, seed=1, clock="cpu")
    assert on.exact and on.connection_filter["tried"] > 0
    monkeypatch.setattr(prm_filter, "ENABLED", False)
    off = plan(problem, planner="PRM", time_limit=10.0, seed=1, clock="cpu")
    assert off.exact and off.connection_filter is None
    other = plan(problem, planner="PRMstar", time_limit=10.0, seed=1, clock="cpu",
                 first_solution=True)
    assert other.connection_filter is None
