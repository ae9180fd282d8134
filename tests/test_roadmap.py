"""Roadmaps (rodplan.planning.roadmap): store/load round trip, queries on a loaded roadmap,
reuse with a new obstacle, bad roadmap directories; the benchmark classes' seeds.

The paths are checked independently of the planner: every vertex and every point of every edge
at the motion-check resolution is stable by ``Rod.equilibrium`` (Theorem 7 with the full count
at the accurate tolerance) and clear of the obstacles by the brute-force distances of
``tests/collision_reference.py`` on a finer centre line.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess

import collision_reference as reference
import numpy as np
import pytest
import yaml

from rodplan.collision import Obstacle

ROOT = os.path.join(os.path.dirname(__file__), "..")
FAR = os.path.join(ROOT, "configs", "far.yaml")
NODES = 61
MILESTONES, NEIGHBORS = 60, 6


def rodplan(*args):
    """``rodplan ARGS`` in this process: (exit status, stderr) as a CompletedProcess."""
    import contextlib
    import io

    from rodplan.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main([str(a) for a in args])
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def _free_problem():
    """configs/far.yaml with a rod of radius 0 (stability only: fast FREECONF)."""
    with open(FAR) as f:
        d = yaml.safe_load(f)
    d["rod"]["radius"] = 0.0
    return d


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    from rodplan.planning import roadmap as rm
    from rodplan.problem import problem_from_dict

    d = _free_problem()
    tmp = tmp_path_factory.mktemp("roadmap")
    with open(tmp / "far0.yaml", "w") as f:
        yaml.safe_dump(d, f)
    problem = problem_from_dict(d)
    g = rm.build_graph(problem, MILESTONES, NEIGHBORS, processes=1, seed=3)
    side = rm.build(problem, str(tmp / "rm"), MILESTONES, NEIGHBORS, processes=2, seed=3)
    return problem, g, side, tmp


def _valid(problem, a) -> bool:
    eq = problem.rod.equilibrium(a, n=NODES)
    if not eq.stable:
        return False
    r = problem.rod.radius
    return all(reference.obstacle_segment_distances(eq.positions, ob, problem.base_pose).min()
               > r for ob in problem.obstacles)


def _edge_points(a0, a1, resolution):
    n = max(1, math.ceil(float(np.linalg.norm(a1 - a0)) / resolution))
    t = np.arange(n + 1)[:, None] / n
    return a0 + t * (a1 - a0)


def _path_valid(problem, W, resolution) -> bool:
    return all(_valid(problem, a) for a0, a1 in zip(W[:-1], W[1:], strict=True)
               for a in _edge_points(a0, a1, resolution))


def test_build_is_independent_of_processes_and_round_trips(built):
    """The stored graph is the one built (1 process and 2 give the same), read back from
    PlannerDataStorage: same vertices (chart points), edges and weights (lengths in y)."""
    from rodplan.planning import roadmap as rm
    from rodplan.planning.solve import _Run, seed_rngs

    problem, g, side, tmp = built
    assert side["milestones"] == MILESTONES and side["edges"] == len(g.edges) > MILESTONES
    run = _Run(problem, g.resolution, seed_rngs(0), None, None, False, "LazyPRM")
    R = rm.load(str(tmp / "rm"), problem)
    assert R.same_obstacles
    V, E, W = rm.graph_of(R.read(run.si), run.chart)
    np.testing.assert_allclose(V, g.milestones, rtol=0, atol=1e-12)
    stored = {tuple(sorted(e)): w for e, w in zip(E.tolist(), W.tolist(), strict=True)}
    assert len(stored) == len(E) == len(g.edges)
    for (i, j), w in zip(g.edges.tolist(), g.weights.tolist(), strict=True):
        assert stored[(i, j)] == pytest.approx(w, rel=1e-12)
        # the weight is the length in y = w a, computed here from the chart points
        assert w == pytest.approx(float(np.linalg.norm((V[i] - V[j]) * g.w)), rel=1e-12)
    # every stored vertex stable; a sample of edges valid at the resolution, independently
    assert all(problem.rod.equilibrium(a, n=2).stable for a in V)
    for i, j in g.edges[:: max(1, len(g.edges) // 8)].tolist():
        assert _path_valid(problem, V[[i, j]], g.resolution)


@pytest.mark.parametrize("planner", ["LazyPRM",
                                     pytest.param("PRM", marks=pytest.mark.slow)])
def test_query_on_loaded_roadmap(built, planner):
    from rodplan.planning import plan
    from rodplan.planning import roadmap as rm

    problem, g, _, tmp = built
    R = rm.load(str(tmp / "rm"), problem)
    r = plan(problem, planner=planner, roadmap=R, seed=1, time_limit=30, simplify=False)
    assert r.exact and r.load_s > 0
    np.testing.assert_allclose(r.waypoints[0], problem.start, atol=1e-9)
    np.testing.assert_allclose(r.waypoints[-1], problem.goal, atol=1e-9)
    assert _path_valid(problem, r.waypoints, r.resolution)
    # the planner started from the stored milestones: some inner vertex is one of them
    inner = r.waypoints[1:-1]
    assert any(np.min(np.linalg.norm(g.milestones - a, axis=1)) < 1e-9 for a in inner)


def test_edge_points_are_the_motion_validators():
    """The build's points of many edges at once are the motion validator's points of each
    (``Checker.segment``), without the end milestone; an edge shorter than the resolution
    has none."""
    from rodplan.motion import Checker
    from rodplan.planning import roadmap as rm
    from rodplan.problem import problem_from_dict

    problem = problem_from_dict(_free_problem())
    checker = Checker(problem.freeconf, 0.5)
    rng = np.random.default_rng(4)
    A0 = rng.uniform(-1, 1, (7, 6)) * problem.half_widths
    A1 = A0 + rng.normal(0, 1, (7, 6)) * [1, 1, 1, 5, 5, 5]
    A1[3] = A0[3] + 0.1  # |a1 - a0| = 0.245 < 0.5: no inner point
    P, owner = rm.edge_points(A0, A1, 0.5)
    for i in range(7):
        want = checker.segment(A0[i], A1[i])[:-1]
        np.testing.assert_array_equal(P[owner == i], want)
    assert not np.any(owner == 3)


def test_same_problem_trusts_stored_edges_only(built):
    """For the problem it was built for, the validators know the stored milestones and edges
    (no FREECONF call for them; PRM's roadmap is not checked again when read), and nothing
    else; with an obstacle added nothing is known."""
    from rodplan.planning import roadmap as rm
    from rodplan.planning.solve import _Run, seed_rngs

    problem, g, _, tmp = built
    R = rm.load(str(tmp / "rm"), problem)
    run = _Run(problem, g.resolution, seed_rngs(0), None, None, False, "PRM")
    pd = rm.read_for(R, "PRM", run)
    assert run.checker.checks == 0 and pd.numEdges() == len(g.edges)
    known = run.validity.known
    assert known is not None and run.motion.known == [known]
    V, E, _ = rm.graph_of(pd, run.chart)
    stored = {tuple(sorted(e)) for e in E.tolist()}
    i, j = g.edges[0]
    assert known.motion(V[i], V[j]) and known.motion(V[j], V[i]) and known.state(V[i])
    non = next((a, b) for a in range(len(V)) for b in range(a + 1, len(V))
               if (a, b) not in stored)
    assert not known.motion(V[non[0]], V[non[1]])
    assert not known.state(V[i] + 1e-9) and not known.motion(V[i] + 1e-9, V[j])
    # a new obstacle: the same roadmap, nothing known
    T = np.eye(4)
    T[:3, 3] = [0.3, 0.0, 0.0]
    blocked = problem.replace(obstacles=(Obstacle.sphere(0.05, T),))
    run2 = _Run(blocked, g.resolution, seed_rngs(0), None, None, False, "LazyPRM")
    rm.read_for(rm.load(str(tmp / "rm"), blocked), "LazyPRM", run2)
    assert run2.motion.known == [] and run2.validity.known is None


@pytest.mark.slow
def test_reuse_with_a_new_obstacle_avoids_it(built):
    """A sphere put on the rod's shape at a point of the path found without it: the path
    found on the same roadmap with the sphere never touches it."""
    from rodplan.planning import plan
    from rodplan.planning import roadmap as rm

    problem, g, _, tmp = built
    R = rm.load(str(tmp / "rm"), problem)
    r0 = plan(problem, planner="LazyPRM", roadmap=R, seed=1, time_limit=30, simplify=False)
    assert r0.exact
    starts = problem.rod.equilibrium(problem.start, n=NODES).positions
    goals = problem.rod.equilibrium(problem.goal, n=NODES).positions
    sphere = None
    for a in r0.path[len(r0.path) // 4: 3 * len(r0.path) // 4]:
        P = problem.rod.equilibrium(a, n=NODES).positions
        for c in P[20:50:5]:
            clear = min(np.linalg.norm(starts - c, axis=1).min(),
                        np.linalg.norm(goals - c, axis=1).min())
            if clear > 0.12:
                T = np.eye(4)
                T[:3, 3] = c
                sphere = Obstacle.sphere(0.05, T)
                break
        if sphere is not None:
            break
    assert sphere is not None
    blocked = problem.replace(obstacles=(sphere,))
    assert not _path_valid(blocked, r0.waypoints, r0.resolution)  # the old path hits it
    R2 = rm.load(str(tmp / "rm"), blocked)
    assert not R2.same_obstacles
    r1 = plan(blocked, planner="LazyPRM", roadmap=R2, seed=1, time_limit=30, simplify=False)
    assert r1.exact
    assert _path_valid(blocked, r1.waypoints, r1.resolution)


def _one_line_exit_2(res, *words):
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2, res.stderr
    assert len(lines) == 1 and lines[0].startswith("rodplan: ") and "Traceback" not in res.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_corrupt_or_mismatched_roadmap_is_bad_input(built, tmp_path):
    problem, _, _, tmp = built
    src = tmp / "rm"
    yaml_path = tmp / "far0.yaml"
    # another rod (the radius of configs/far.yaml, 0.01)
    other = FAR
    _one_line_exit_2(rodplan("plan", other, "--roadmap", src, "--out", tmp_path / "o1",
                             "--quiet"), "--roadmap", "rod")
    # another resolution
    _one_line_exit_2(rodplan("plan", yaml_path, "--roadmap", src, "--resolution", "0.2",
                             "--out", tmp_path / "o2", "--quiet"), "resolution")
    # a corrupt roadmap.ompl
    bad = tmp_path / "bad"
    shutil.copytree(src, bad)
    with open(bad / "roadmap.ompl", "r+b") as f:
        f.seek(100)
        f.write(b"\x00garbage\x00")
    _one_line_exit_2(rodplan("plan", yaml_path, "--roadmap", bad, "--out", tmp_path / "o3",
                             "--quiet"), "roadmap.ompl")
    # a sidecar that is not JSON, and a directory that is no roadmap
    with open(bad / "roadmap.json", "w") as f:
        f.write("{not json")
    _one_line_exit_2(rodplan("plan", yaml_path, "--roadmap", bad, "--out", tmp_path / "o4",
                             "--quiet"), "roadmap.json")
    _one_line_exit_2(rodplan("plan", yaml_path, "--roadmap", tmp_path, "--out",
                             tmp_path / "o5", "--quiet"), "not a roadmap")
    # a sidecar whose counts disagree with the file (the hash recomputed to match)
    mixed = tmp_path / "mixed"
    shutil.copytree(src, mixed)
    with open(mixed / "roadmap.json") as f:
        side = json.load(f)
    side["milestones"] += 1
    with open(mixed / "roadmap.json", "w") as f:
        json.dump(side, f)
    _one_line_exit_2(rodplan("plan", yaml_path, "--roadmap", mixed, "--out", tmp_path / "o6",
                             "--quiet"), "vertices")


def test_roadmap_build_cli_writes_both_files_or_refuses(tmp_path):
    d = _free_problem()
    path = tmp_path / "p.yaml"
    with open(path, "w") as f:
        yaml.safe_dump(d, f)
    _one_line_exit_2(rodplan("roadmap", "build", path, "--milestones", "1", "--out",
                             tmp_path / "x", "--quiet"), "--milestones")
    assert not os.path.exists(tmp_path / "x" / "roadmap.ompl")
    res = rodplan("roadmap", "build", path, "--milestones", "12", "--neighbors", "3",
                  "--processes", "1", "--out", tmp_path / "r", "--quiet")
    assert res.returncode == 0, res.stderr
    # the two files and the manifest of what rodplan wrote (atomic.write_set)
    assert sorted(os.listdir(tmp_path / "r")) == [".rodplan.json", "roadmap.json",
                                                  "roadmap.ompl"]
    with open(tmp_path / "r" / "roadmap.json") as f:
        side = json.load(f)
    assert side["milestones"] == 12 and side["rod"]["stiffness"] == [1.0, 1.0, 1.0]
    assert side["file_bytes"] == os.path.getsize(tmp_path / "r" / "roadmap.ompl")


def test_benchmark_classes_reproducible_from_seed():
    from rodplan.problem_classes import class_name, make_problem

    name = class_name((1.0, 0.7, 1.6), "near", "clutter", 0.02, "A")
    a, b = make_problem(name, 5, 1), make_problem(name, 5, 1)
    assert a == b
    c = make_problem(name, 6, 1)
    assert c["start"] != a["start"]
    assert 10 <= len(a["obstacles"]) <= 20
    assert np.linalg.norm(np.subtract(a["goal"], a["start"])) <= 30.0
    # the problem is valid as written (load_problem checks start and goal with FREECONF)
    from rodplan.problem import problem_from_dict

    problem_from_dict(a)


@pytest.mark.slow
def test_build_on_a_local_dask_cluster_is_the_build_here(tmp_path, monkeypatch):
    """``build(cluster=...)`` (``rodplan roadmap build --cluster``) on a LocalCluster of two
    worker processes, small chunks so that both get several: the same milestones, edges and
    weights as in this process; the chunk directories are gone once the roadmap is written."""
    distributed = pytest.importorskip("distributed")
    from rodplan.planning import roadmap as rm
    from rodplan.problem import problem_from_dict

    monkeypatch.setattr(rm, "CHUNK", 16)
    monkeypatch.setattr(rm, "EDGE_TASK", 40)
    problem = problem_from_dict(_free_problem())
    here = rm.build_graph(problem, 64, 5, processes=1, seed=5)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        side = rm.build(problem, str(tmp_path / "rm"), 64, 5, seed=5,
                        cluster=cluster.scheduler_address)
    assert "Dask cluster" in side["where"]
    assert side["edges"] == len(here.edges) and side["candidate_edges"] > 2 * rm.EDGE_TASK
    from rodplan.planning.solve import _Run, seed_rngs

    run = _Run(problem, here.resolution, seed_rngs(0), None, None, False, "LazyPRM")
    V, E, W = rm.graph_of(rm.load(str(tmp_path / "rm"), problem).read(run.si), run.chart)
    np.testing.assert_allclose(V, here.milestones, rtol=0, atol=1e-12)
    assert {tuple(sorted(e)) for e in E.tolist()} == set(map(tuple, here.edges.tolist()))
    assert sorted(os.listdir(tmp_path / "rm")) == [".rodplan.json", "roadmap.json",
                                                  "roadmap.ompl"]


@pytest.mark.slow
def test_interrupted_build_leaves_no_roadmap_and_resumes_to_the_same(tmp_path, monkeypatch):
    """A build interrupted in its edge step leaves no roadmap files, only its finished chunks;
    ``resume=True`` computes only the missing chunks (no milestone chunk again) and writes the
    roadmap of an uninterrupted build."""
    from rodplan import jobs
    from rodplan.planning import roadmap as rm
    from rodplan.problem import problem_from_dict

    monkeypatch.setattr(rm, "CHUNK", 16)
    monkeypatch.setattr(rm, "EDGE_TASK", 40)
    problem = problem_from_dict(_free_problem())
    whole = rm.build(problem, str(tmp_path / "whole"), 48, 4, processes=1, seed=2)
    calls = {"m": 0, "e": 0}
    real_m, real_e = rm.milestone_chunk, rm.edge_chunk

    def milestones(shared, chunk):
        calls["m"] += 1
        return real_m(shared, chunk)

    def edges(shared, chunk):
        calls["e"] += 1
        if calls["e"] == 3:
            raise KeyboardInterrupt
        return real_e(shared, chunk)

    monkeypatch.setattr(rm, "milestone_chunk", milestones)
    monkeypatch.setattr(rm, "edge_chunk", edges)
    out = tmp_path / "cut"
    with pytest.raises(jobs.Interrupted, match="--resume"):
        rm.build(problem, str(out), 48, 4, processes=1, seed=2)
    assert not os.path.exists(out / "roadmap.ompl") and not os.path.exists(out / "roadmap.json")
    assert calls == {"m": 3, "e": 3}
    monkeypatch.setattr(rm, "edge_chunk", real_e)
    side = rm.build(problem, str(out), 48, 4, processes=1, seed=2, resume=True)
    assert calls["m"] == 3  # the milestones came from their chunk files
    assert side["file_sha256"] == whole["file_sha256"] and side["edges"] == whole["edges"]
    assert sorted(os.listdir(out)) == [".rodplan.json", "roadmap.json", "roadmap.ompl"]
