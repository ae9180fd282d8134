"""PRM's milestones grown from its start's and goal's components with local connection B
(``rodplan/planning/bgrowth.py``): a grown milestone is joined to the component's milestone it
grew from by a motion the growth checked, and the record answers PRM's check of that motion in
either direction. The record is held to the accurate continuation (``b_edge`` in full:
``b_connect`` at 1e-10, every point tested), run from each end independently.
"""

from __future__ import annotations

import numpy as np
import pytest

from rodplan.motion import LOCAL_CONNECTIONS, Checker, b_edge
from rodplan.planning import plan
from rodplan.planning.bconnection import b_range
from rodplan.planning.bgrowth import GrownEdges, Growth
from rodplan.planning.metric import chart_scale
from rodplan.planning.space import Chart
from rodplan.problem import problem_from_dict
from rodplan.problem_classes import class_name, make_problem


@pytest.fixture(scope="module")
def far_b():
    """Problem 0 of the class of far pairs of c = (1, 0.7, 1.6), B, seed 0."""
    name = class_name((1.0, 0.7, 1.6), "far", "free", 0.0, "B")
    return problem_from_dict(make_problem(name, 0, 0))


def test_grown_edges_are_unordered_pairs():
    E = GrownEdges()
    a, b, c = np.arange(6.0), np.arange(6.0) + 1.0, np.arange(6.0) + 2.0
    E.add(a, b)
    assert E.motion(a, b) and E.motion(b, a)
    assert not E.motion(a, c) and not E.motion(b, c)
    assert E.hits == 2


def test_grown_milestones_are_b_connected_both_ways(far_b):
    """Milestones grown from the start's and the goal's components, in turn: each lies in the
    box and in the component of the milestone it grew from, and the accurate continuation
    B-connects the two from either end (a grown milestone that ends a partly valid motion is
    where alpha took it, not on the segment in the chart)."""
    p = far_b
    checker = Checker(p.freeconf, 0.5)
    w = chart_scale(p.rod, p.moment_max, p.force_max, "stable")
    chart = Chart(p.moment_max, p.force_max, w, half_widths=p.half_widths)
    growth = Growth(checker, LOCAL_CONNECTIONS["B"], p.rod, chart, b_range(checker, chart),
                    p.half_widths, [p.start, p.goal])
    G = growth.start()
    assert growth.due(1) and growth.due(2) and not growth.due(3)  # 2 of every 3
    rng = np.random.default_rng(3)
    A = rng.uniform(-p.half_widths, p.half_widths, size=(4000, 6))
    targets = A[p.freeconf.check_batch(A)[0]][:8]
    assert len(targets) == 8
    grown = []
    for t in targets:
        r = growth.grow(t)
        if r is None:
            continue
        m, a = r
        assert np.all(np.abs(a) <= p.half_widths)
        growth.record(m, a)
        grown.append((m, a))
    assert len(grown) >= 4, growth.figures()
    ends = [G.find(G.vertex(p.start)), G.find(G.vertex(p.goal))]
    sides = set()
    for m, a in grown:
        root = G.find(G.vertex(m))
        assert root in ends and G.find(G.vertex(a)) == root
        sides.add(root)
        assert growth.edges.motion(m, a) and growth.edges.motion(a, m)
        for a0, a1 in ((m, a), (a, m)):
            e = b_edge(checker, p.rod, a0, a1)
            assert e.connected, e.reason
    assert sides == set(ends)  # both components grew


def test_the_other_component_aims_at_the_milestone_just_grown(far_b):
    """RRT-Connect's join (``bgrowth.CONNECT``, ``REPEAT``): an extension toward a drawn state
    that grows a milestone a is followed by one from the other component, from its milestone
    nearest to a, toward a (at most the step, in y), again and again while each is valid all
    the way and a is farther than the step; the next extension is then that side's, toward a
    drawn state; after a drawn extension that grew nothing the sides alternate."""
    p = far_b
    checker = Checker(p.freeconf, 0.5)
    w = chart_scale(p.rod, p.moment_max, p.force_max, "stable")
    chart = Chart(p.moment_max, p.force_max, w, half_widths=p.half_widths)
    strategy = LOCAL_CONNECTIONS["B"]
    calls = []

    class Spy:
        def check_motion(self, checker, rod, a0, a1, need_last):
            calls.append((np.array(a0), np.array(a1)))
            return strategy.check_motion(checker, rod, a0, a1, need_last)

    growth = Growth(checker, Spy(), p.rod, chart, b_range(checker, chart), p.half_widths,
                    [p.start, p.goal])
    G = growth.start()
    rng = np.random.default_rng(5)
    A = rng.uniform(-p.half_widths, p.half_widths, size=(4000, 6))
    log = []  # (side, members of its component, extension (m, end), grown (m, a) or None)
    for t in A[p.freeconf.check_batch(A)[0]][:16]:
        s, g = G.ends([p.start, p.goal], w)
        lab = G.labels(len(G.parent))
        n = len(calls)
        r = growth.grow(t)
        if len(calls) == n:
            break  # start and goal joined
        m, end = calls[-1]
        side = 0 if lab[G.vertex(m)] == lab[s] else 1
        assert lab[G.vertex(m)] == lab[(s, g)[side]]
        members = np.array([G.points[i] for i in np.flatnonzero(lab == lab[(s, g)[side]])])
        log.append((side, members, (m, end), r))
        if r is not None:
            growth.record(*r)
    aims = [None]  # the aim of each extension (None: a drawn state)
    for k in range(1, len(log)):
        _, _, (m0, end0), r0 = log[k - 1]
        if aims[k - 1] is None:
            aims.append(None if r0 is None else r0[1])
        else:  # again while valid all the way (the grown milestone is the end) and not there
            d0 = float(np.linalg.norm((aims[k - 1] - m0) * w))
            again = r0 is not None and np.array_equal(r0[1], end0) and d0 > growth.step
            aims.append(aims[k - 1] if again else None)
    aimed = [x is not None for x in aims]
    assert sum(aimed) >= 2 and len(log) - sum(aimed) >= 2, [x[3] is None for x in log]
    for k in range(1, len(log)):
        side, members, (m, end), _ = log[k]
        if aimed[k]:
            a = aims[k]
            assert (side == log[k - 1][0]) == aimed[k - 1]  # a join goes on from its side
            d = np.linalg.norm((members - a) * w, axis=1)
            assert np.array_equal(m, members[int(np.argmin(d))])
            dm = float(np.linalg.norm((a - m) * w))
            assert np.allclose(end, m + (a - m) * min(1.0, growth.step / dm), rtol=0, atol=1e-12)
        else:
            assert (side == log[k - 1][0]) == aimed[k - 1]
    assert any(aimed[k - 1] and aimed[k] for k in range(1, len(log))), aimed  # a join went on


@pytest.mark.parametrize("planner", ["PRM", "LazyPRM", "PRMstar", "LazyPRMstar"])
def test_b_plan_with_grown_milestones(far_b, planner):
    """PRM, LazyPRM and their star variants on the far B problem: their motions to grown
    milestones are answered from the record (``growth`` figures), and every edge of the path
    is B-connected by the accurate continuation."""
    r = plan(far_b, planner=planner, time_limit=30.0, seed=1, simplify=False, clock="cpu",
             first_solution=True)
    assert r.exact, r.message
    assert r.growth["grown"] >= 1 and r.growth["edges_reused"] >= 1, r.growth
    checker = Checker(far_b.freeconf, r.resolution)
    for a0, a1 in zip(r.waypoints[:-1], r.waypoints[1:], strict=True):
        e = b_edge(checker, far_b.rod, a0, a1)
        assert e.connected, e.reason
    assert far_b.freeconf.check_batch(r.path)[0].all()


def test_no_growth_without_its_share_or_for_other_planners(far_b, monkeypatch):
    from rodplan.planning import bgrowth

    assert plan(far_b, planner="RRTConnect", time_limit=0.3, seed=1, clock="cpu").growth is None
    monkeypatch.setattr(bgrowth, "GROWTH_SHARE", 0)
    assert plan(far_b, planner="PRM", time_limit=0.3, seed=1, clock="cpu").growth is None
