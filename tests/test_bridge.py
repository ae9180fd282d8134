"""Component bridges of the roadmap planners (rodplan/planning/bridge.py)."""

from __future__ import annotations

import os

import numpy as np

from rodplan import load_problem
from rodplan.planning import plan
from rodplan.planning._ompl import ob
from rodplan.planning.bridge import BRIDGE_PAIRS, Bridge, CheckedGraph, components
from rodplan.planning.solve import _Run, check_resolution, seed_rngs
from rodplan.planning.space import Chart

HERE = os.path.dirname(__file__)
CONFIGS = os.path.join(HERE, "..", "configs")


def _bfs_labels(n, edges):
    """Components by breadth-first search (the reference for the union-find)."""
    adj = [[] for _ in range(n)]
    for i, j in edges:
        adj[i].append(j)
        adj[j].append(i)
    lab = [-1] * n
    for s in range(n):
        if lab[s] < 0:
            lab[s], todo = s, [s]
            while todo:
                for j in adj[todo.pop()]:
                    if lab[j] < 0:
                        lab[j] = s
                        todo.append(j)
    return np.array(lab)


def _same_partition(a, b) -> bool:
    """Two labelings define the same partition (a label of one is a label of the other)."""
    pairs = set(zip(a.tolist(), b.tolist(), strict=True))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


def test_checked_graph_components_are_the_breadth_first_ones():
    rng = np.random.default_rng(5)
    P = rng.normal(size=(60, 6))
    edges = [tuple(e) for e in rng.integers(60, size=(45, 2))]
    G = CheckedGraph()
    for i in range(60):  # every vertex known, edges or not
        G.vertex(P[i])
    for i, j in edges:
        G.add(P[i].copy(), P[j].copy())  # by value, as the motion validator hands them
    assert len(G.points) == 60
    assert _same_partition(G.labels(), _bfs_labels(60, edges))


def test_planner_data_components():
    """Two chains and a lone vertex in a PlannerData: three components, start and goal in the
    two chains."""
    chart = Chart(2 * np.pi, 100.0)
    space = chart.make_space()
    si = ob.SpaceInformation(space)
    pd = ob.PlannerData(si)
    states = [chart.make_state(space, np.full(6, 0.1 * k)) for k in range(7)]
    for k, st in enumerate(states):
        v = ob.PlannerDataVertex(st())
        if k == 0:
            pd.addStartVertex(v)
        elif k == 4:
            pd.addGoalVertex(v)
        else:
            pd.addVertex(v)
    for i, j in ((0, 1), (1, 2), (3, 4), (4, 5)):
        pd.addEdge(i, j)
        pd.addEdge(j, i)
    lab, s, g = components(pd)
    assert (s, g) == (0, 4)
    assert _same_partition(lab, np.array([0, 0, 0, 1, 1, 1, 2]))


def test_a_valid_line_becomes_milestones_in_order():
    """Two stable states whose straight line is valid, one alone in each component: the
    bridge hands out the motion check's tested points from the first to the second, each
    valid, consecutive ones at most a resolution apart; a pair tried once is not tried again."""
    problem = load_problem(os.path.join(CONFIGS, "far.yaml"))
    run = _Run(problem, check_resolution(problem, None), seed_rngs(0), None, None, False,
               "PRM")
    a0 = problem.start
    rng = np.random.default_rng(1)
    for _ in range(200):  # a stable state a few resolutions away along a valid line
        a1 = a0 + rng.normal(size=6) * np.r_[0.3, 0.3, 0.3, 1.5, 1.5, 1.5]
        if run.checker.motion(a0, a1, need_first=False)[0]:
            break
    else:
        raise AssertionError("no valid line found")
    bridge = Bridge(run.checker, run.chart, run.si, np.random.default_rng(0), [])
    A = np.array([a0, a1])
    Y = A * run.chart.w
    P = np.vstack(bridge._bridges(A, Y, np.array([0]), np.array([1])))
    assert bridge.lines == 1 and bridge.bridges == 1
    ok, _ = problem.freeconf.check_batch(P)
    assert ok.all()
    steps = np.linalg.norm(np.diff(np.vstack([a0, P, a1]), axis=0), axis=1)
    assert np.all(steps <= run.checker.resolution * (1 + 1e-9))
    np.testing.assert_allclose(steps.sum(), np.linalg.norm(a1 - a0), rtol=1e-9)
    assert bridge._bridges(A, Y, np.array([0]), np.array([1])) == []
    assert bridge.lines == 1


def _prm_tags(run, planner):
    """PRM's own components (its disjoint sets, the PlannerData's vertex tags) by chart point."""
    pd = ob.PlannerData(run.si)
    planner.getPlannerData(pd)
    out = {}
    for i in range(pd.numVertices()):
        v = pd.getVertex(i)
        out[run.chart.to_array(v.getState()).tobytes()] = v.getTag()
    return out


def _prmstar_components(monkeypatch, problem, cpu: float):
    """(CheckedGraph's labels, PRMstar's own component tags, vertices) of the valid motions
    after a PRMstar run of ``cpu`` seconds of CPU."""
    from rodplan.planning import solve

    made = []
    real = solve.make_planner

    def capture(*a, **k):
        made.append(real(*a, **k))
        return made[-1]

    run = _Run(problem, check_resolution(problem, None), seed_rngs(3), None, None, False,
               "PRMstar", escape=False)
    seen = []
    stop = run.bridge.stop

    def keep():  # the graph before the run lets go of it
        seen.append(run.bridge.checked)
        stop()

    run.bridge.stop = keep
    with monkeypatch.context() as m:  # restored after each run
        m.setattr(solve, "make_planner", capture)
        run.solve_leg(problem.start, problem.goal, "PRMstar", {}, cpu, clock="cpu")
    G = seen[0]
    run.bridge.checked = G
    run.bridge._checked_graph()  # the query's ends are vertices too (a look adds them)
    tags = _prm_tags(run, made[-1])
    keys = [p.tobytes() for p in G.points]
    assert all(k in tags for k in keys)
    return G.labels(), np.array([tags[k] for k in keys]), keys


def test_prm_components_from_its_valid_motions_are_its_own(monkeypatch):
    """The components the bridge reads from PRM's valid motions (CheckedGraph) are those of
    PRM's own disjoint sets, on every vertex of its roadmap with an edge (PRMstar, which
    goes on growing the roadmap after its first path). Runs of 0.05 to 0.6 s of CPU, each
    compared: how far the roadmap has grown in a given CPU time depends on the machine and
    its load (idle, 0.1 s gave 7-8 vertices in 2 components, 0.2 s 10 in 2, 0.3 s 15-19 in 1;
    loaded, 0.1 s 11 in 2, 0.2 s 16 in 2), so at least one of them must have caught it in
    several components (at least 6 vertices)."""
    problem = load_problem(os.path.join(HERE, "data", "bridge_prm_components.yaml"))
    split = []
    for cpu in (0.05, 0.075, 0.1, 0.15, 0.2, 0.25, 0.3, 0.45, 0.6):
        mine, theirs, keys = _prmstar_components(monkeypatch, problem, cpu)
        assert _same_partition(mine, theirs)
        if len(keys) >= 6 and len(set(theirs.tolist())) >= 2:
            split.append(cpu)
    assert split


def test_lazy_prm_with_bridges_solves_a_split_roadmap():
    """c1,2,0.6-far-free-r0.02-A p18: without the bridges LazyPRM's 5-nearest graph stayed in
    two components (3,038 and 748 milestones) for 10 s of CPU; with them it is solved, across
    at least one bridge, and FREECONF accepts every state of the path."""
    problem = load_problem(os.path.join(HERE, "data", "bridge_split_roadmap.yaml"))
    from rodplan.planning import bridge as mod

    made = []
    real = mod.Bridge.start

    def start(self, planner, checked=False):
        made.append(self)
        real(self, planner, checked)

    mod.Bridge.start = start
    try:
        r = plan(problem, time_limit=10.0, simplify=False, clock="cpu", first_solution=True)
    finally:
        mod.Bridge.start = real
    assert r.solved and r.exact, r.message
    assert made and made[0].bridges >= 1 and BRIDGE_PAIRS > 0
    ok, _ = problem.freeconf.check_batch(r.path)
    assert ok.all()


def test_thinned_chain_keeps_the_spacing_and_the_last_point():
    """A line's points thinned to the milestones' spacing: a subset in order, the last point
    kept, consecutive ones (and the line's end) at most the spacing apart in y (or one step
    of the line, where the spacing is finer), and about as few as that allows."""
    chart = Chart(2 * np.pi, 100.0, scale=np.array([5.0, 5.0, 5.0, 1.0, 1.0, 1.0]))
    bridge = Bridge(None, chart, None, np.random.default_rng(0), [])
    a0, a1 = np.zeros(6), np.array([1.0, -2.0, 0.5, 10.0, 3.0, -4.0])
    n = 97
    t = np.arange(1, n + 1)[:, None] / n
    line = a0 + t * (a1 - a0)
    P = line[:-1]  # the tested points without the end, as _bridges hands them
    step = np.linalg.norm((P[1] - P[0]) * chart.w)
    for spacing in (0.0, 0.5 * step, 3.3 * step, 10 * step, 1e9):
        Q = bridge._thin(P, spacing)
        idx = [int(np.flatnonzero(np.all(P == q, axis=1))[0]) for q in Q]
        assert idx == sorted(idx) and idx[-1] == len(P) - 1
        gaps = np.linalg.norm(np.diff(np.vstack([a0, Q, a1]) * chart.w, axis=0), axis=1)
        assert np.all(gaps <= max(spacing, step) * (1 + 1e-9))
        # at most twice the fewest that keep the gaps (a whole number of steps apart)
        assert len(Q) <= 2 * np.ceil(len(P) * step / max(spacing, step)) + 1


def test_benchmark_runs_bridge_as_plan_does(monkeypatch):
    """``rodplan benchmark`` (OMPL's Benchmark) starts the bridges in every run as plan()
    does: on the split-roadmap problem its LazyPRM run looks at the graph, finds a valid line
    and solves within the time plan() is given above."""
    from rodplan.planning import bridge as mod
    from rodplan.planning.ompl_benchmark import benchmark

    made = []
    real = mod.Bridge.start

    def start(self, planner, checked=False):
        made.append(self)
        real(self, planner, checked)

    monkeypatch.setattr(mod.Bridge, "start", start)
    problem = load_problem(os.path.join(HERE, "data", "bridge_split_roadmap.yaml"))
    out = benchmark(problem, ["LazyPRM"], runs=1, time_limit=10.0, simplify=False)
    assert made and made[0].bridges >= 1
    assert [r.get("solved BOOLEAN") for r in out.runs] == ["1"]


def test_looks_wait_longer_once_start_and_goal_are_joined(monkeypatch):
    """The schedule of the looks: the first after BRIDGE_FIRST milestones, then at every
    BRIDGE_GROWTH times more while start and goal are apart, and BRIDGE_JOINED_GROWTH times
    more after a look that finds them joined (a stand-in graph, joined from the 3rd look)."""
    from rodplan.planning import bridge as B

    b = Bridge(None, Chart(2 * np.pi, 100.0), None, np.random.default_rng(0), [])
    b.planner = object()
    b._next = B.BRIDGE_FIRST
    at = []

    def graph():
        at.append(b._n)
        joined = len(at) >= 3
        lab = np.array([0, 0 if joined else 1])
        return (lambda: np.zeros((2, 6))), lab, 0, 1

    monkeypatch.setattr(b, "_planner_graph", graph)
    monkeypatch.setattr(b, "_bridges", lambda *a: [])
    for _ in range(20_000):
        b.points()
    want = [B.BRIDGE_FIRST]
    while True:
        grow = B.BRIDGE_GROWTH if len(want) < 3 else B.BRIDGE_JOINED_GROWTH
        nxt = int(want[-1] * grow)
        if nxt > 20_000:
            break
        want.append(nxt)
    assert at == want and len(want) >= 5
