"""Roadmaps built once and reused: valid milestones and checked straight-line edges, stored as
OMPL PlannerData, and queries on them with PRM or LazyPRM.

Build (:func:`build`):

1. Milestones: uniform samples of the box checked with the problem's FREECONF in batches, in
   ``processes`` worker processes; chunk k of :data:`CHUNK` milestones is drawn from
   ``numpy.random.default_rng([seed, k])``, so the roadmap depends on the seed, not on the
   number of processes.
2. Edges: each milestone to its ``neighbors`` nearest in the planner's coordinates y = w a
   (:mod:`.metric`; the metric OMPL's PRM uses), each pair once; an edge is the straight line
   in the chart, checked by FREECONF at the points t = j / n, n = ceil(|a' - a| / resolution)
   (the motion validator's points, :class:`.validity.Checker`), the points of many edges in one
   batch, in the worker processes. Only valid edges are kept, weighted by their length in y
   (OMPL's path-length cost).
3. Storage: ``DIR/roadmap.ompl`` (``ompl.base.PlannerDataStorage``; states in y, each edge
   once) and ``DIR/roadmap.json`` (:func:`sidecar`): the rod, the box, the resolution, the
   metric's w, the obstacles, a hash of them (``key_hash``), the file's SHA-256, the counts
   and the build's figures. Both files are written to temporary names and renamed
   (``atomic.write_set``); a build that is interrupted leaves no roadmap, and a pair of
   files that do not belong together is refused (the SHA-256).

Query (``plan(problem, roadmap=load(DIR, problem))``): the roadmap must be of the same rod,
box, resolution and metric (else :class:`~rodplan.errors.InvalidInputError`); the obstacles may
differ. Its edges are never trusted: LazyPRM (the default) starts from the PlannerData with
every vertex and edge of unknown validity and checks those of each candidate path against the
problem's FREECONF (OMPL's lazy collision checking); PRM gets a PlannerData of the vertices and
edges that pass FREECONF again when the roadmap is loaded (all of them, in batches: slower to
load, the query then runs on checked edges). Start and goal are added by the planner and
joined to their nearest milestones; it keeps sampling if they do not connect.

A build checks FREECONF only (the rod, its self-collision and the obstacles); a robot's
checks of a problem (its joints, its own collisions) are made by the query, lazily (LazyPRM)
or when the roadmap is read (PRM), with the planner's own motion check.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing as mp
import os
import time
from dataclasses import dataclass

import numpy as np

from ..atomic import file_sha256
from ..errors import InvalidInputError
from ..problem import Problem
from ._ompl import ob, og
from .metric import chart_scale
from .space import Chart
from .validity import Checker, default_resolution

FILE = "roadmap.ompl"
SIDECAR = "roadmap.json"
FORMAT = 1
#: milestones per sampling chunk (one task of a worker; seeded by [seed, chunk])
CHUNK = 256
#: uniform samples per FREECONF batch while sampling milestones
SAMPLE_BATCH = 1024
#: edges per edge-checking task, and points per FREECONF batch within it
EDGE_TASK = 256
POINT_BATCH = 4096
#: planners that can start from a stored roadmap
ROADMAP_PLANNERS = ("LazyPRM", "PRM")
DEFAULT_MILESTONES = 1000
DEFAULT_NEIGHBORS = 10


# ---- what a roadmap is of ----
def _obstacle_digest(o) -> dict:
    d = {"type": o.kind, "pose": np.asarray(o.pose, float).round(12).tolist()}
    for key in ("size", "radius", "length"):
        v = getattr(o, key, None)
        if v is not None:
            d[key] = np.asarray(v, float).round(12).tolist()
    if o.kind == "mesh":
        h = hashlib.sha256(np.ascontiguousarray(o.vertices, float).tobytes())
        h.update(np.ascontiguousarray(o.faces, np.int64).tobytes())
        d["mesh_sha256"] = h.hexdigest()
    return d


def key_of(problem: Problem, resolution: float, w: np.ndarray) -> dict:
    """What a roadmap must match to be used for ``problem`` (rod, box, resolution, metric)."""
    rod = problem.rod
    return {
        "rod": {"stiffness": [float(x) for x in rod.stiffness], "radius": float(rod.radius),
                "length": float(rod.length),
                # a rod with weight: its load in the base frame (absent without, as before)
                **({} if rod.weightless else {"load": rod.load.round(12).tolist()})},
        "sampling": {"moment_max": float(problem.moment_max),
                     "force_max": float(problem.force_max)},
        "resolution": float(resolution),
        "scale": [float(x) for x in w],
        "local_connection": "A",
    }


def obstacles_of(problem: Problem) -> dict:
    """The obstacles and base pose a roadmap's edges were checked against."""
    return {"obstacles": [_obstacle_digest(o) for o in problem.obstacles],
            "base_pose": np.asarray(problem.base_pose, float).round(12).tolist()}


def key_hash(key: dict, obstacles: dict) -> str:
    """SHA-256 of the roadmap's key and obstacles (canonical JSON)."""
    text = json.dumps({"key": key, "obstacles": obstacles}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


# ---- worker processes (fork: they inherit _WORK) ----
_WORK: dict = {}


def _sample_chunk(args) -> np.ndarray:
    seed, chunk, count = args
    fc, h = _WORK["freeconf"], _WORK["h"]
    rng = np.random.default_rng([int(seed), int(chunk)])
    out, have = [], 0
    while have < count:
        A = rng.uniform(-h, h, (SAMPLE_BATCH, 6))
        ok, _ = fc.check_batch(A)
        out.append(A[ok])
        have += int(ok.sum())
    return np.vstack(out)[:count]


def _check_edges(args) -> tuple[np.ndarray, int]:
    """(valid (m,), points checked) of the straight lines between rows of A0 and A1."""
    A0, A1 = args
    checker = _WORK["checker"]
    segs = [checker.segment(a0, a1) for a0, a1 in zip(A0, A1, strict=True)]
    owner = np.repeat(np.arange(len(segs)), [len(s) for s in segs])
    P = np.vstack(segs)
    ok = np.empty(len(P), bool)
    for i in range(0, len(P), POINT_BATCH):
        ok[i:i + POINT_BATCH] = checker.freeconf.check_batch(P[i:i + POINT_BATCH],
                                                             screen=False)[0]
    bad = np.zeros(len(segs), bool)
    np.logical_or.at(bad, owner, ~ok)
    return ~bad, len(P)


def _pool_map(fn, tasks, processes: int, progress, what: str):
    out = []
    t0 = time.perf_counter()
    if processes <= 1:
        it = map(fn, tasks)
        pool = None
    else:
        pool = mp.get_context("fork").Pool(processes)
        it = pool.imap(fn, tasks)
    try:
        for k, r in enumerate(it, 1):
            out.append(r)
            if progress is not None:
                progress(f"{what}: {k} of {len(tasks)} tasks, {time.perf_counter() - t0:.0f} s")
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
    return out


# ---- building ----
@dataclass
class BuildResult:
    """What :func:`build` made: milestones (n, 6) chart points, edges (e, 2) indices (i < j),
    weights (e,) lengths in y, figures."""

    milestones: np.ndarray
    edges: np.ndarray
    weights: np.ndarray
    candidate_edges: int
    points_checked: int
    sample_s: float
    edge_s: float
    build_s: float
    w: np.ndarray
    resolution: float


def build_graph(problem: Problem, milestones: int, neighbors: int, processes: int = 1,
                seed: int = 0, resolution: float | None = None, progress=None) -> BuildResult:
    """Milestones and checked edges (module docstring, steps 1 and 2)."""
    from scipy.spatial import cKDTree

    if problem.local_connection != "A":
        raise InvalidInputError("local_connection: roadmaps are built of straight lines in the "
                                f"chart (A), got {problem.local_connection!r}")
    n, k = int(milestones), int(neighbors)
    if n < 2:
        raise InvalidInputError(f"--milestones: must be an integer >= 2, got {milestones!r}")
    if k < 1:
        raise InvalidInputError(f"--neighbors: must be an integer >= 1, got {neighbors!r}")
    res = default_resolution(problem.rod) if resolution is None else float(resolution)
    w = chart_scale(problem.rod, problem.moment_max, problem.force_max)
    _WORK.update(freeconf=problem.freeconf, h=problem.half_widths,
                 checker=Checker(problem.freeconf, res))
    t0 = time.perf_counter()
    chunks = [(seed, c, min(CHUNK, n - c * CHUNK)) for c in range(math.ceil(n / CHUNK))]
    M = np.vstack(_pool_map(_sample_chunk, chunks, processes, progress, "milestones"))
    t1 = time.perf_counter()
    Y = M * w
    kk = min(k + 1, n)
    _, idx = cKDTree(Y).query(Y, kk)
    pairs = {(min(i, int(j)), max(i, int(j))) for i in range(n) for j in idx[i, 1:] if j != i}
    E = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
    tasks = [(M[E[i:i + EDGE_TASK, 0]], M[E[i:i + EDGE_TASK, 1]])
             for i in range(0, len(E), EDGE_TASK)]
    res_edges = _pool_map(_check_edges, tasks, processes, progress, "edges")
    valid = np.concatenate([r[0] for r in res_edges]) if res_edges else np.zeros(0, bool)
    points = int(sum(r[1] for r in res_edges))
    t2 = time.perf_counter()
    E = E[valid]
    weights = np.linalg.norm(Y[E[:, 0]] - Y[E[:, 1]], axis=1)
    return BuildResult(M, E, weights, len(valid), points, t1 - t0, t2 - t1, t2 - t0, w, res)


def _space_information(problem: Problem, w: np.ndarray):
    chart = Chart(problem.moment_max, problem.force_max, w)
    space = chart.make_space()
    si = ob.SpaceInformation(space)
    return chart, space, si


def planner_data(si, chart: Chart, space, M: np.ndarray, E: np.ndarray,
                 weights: np.ndarray):
    """An ob.PlannerData of milestones M (chart points; stored in y) and edges E (each once)."""
    pd = ob.PlannerData(si)
    states = []
    for a in M:
        st = chart.make_state(space, a)
        states.append(st)
        pd.addVertex(ob.PlannerDataVertex(st()))
    for (i, j), c in zip(E.tolist(), weights.tolist(), strict=True):
        pd.addEdge(i, j, ob.PlannerDataEdge(), ob.Cost(c))
    pd.decoupleFromPlanner()  # the PlannerData owns copies of the states
    return pd


def build(problem: Problem, out_dir: str, milestones: int = DEFAULT_MILESTONES,
          neighbors: int = DEFAULT_NEIGHBORS, processes: int = 1, seed: int = 0,
          resolution: float | None = None, progress=None) -> dict:
    """Build, store (all or nothing) and return the sidecar's content (module docstring)."""
    from ..atomic import write_set

    g = build_graph(problem, milestones, neighbors, processes, seed, resolution, progress)
    chart, space, si = _space_information(problem, g.w)
    pd = planner_data(si, chart, space, g.milestones, g.edges, g.weights)
    key, obstacles = key_of(problem, g.resolution, g.w), obstacles_of(problem)
    side = {"format": FORMAT, **key, **obstacles, "hash": key_hash(key, obstacles),
            "milestones": len(g.milestones), "edges": len(g.edges),
            "neighbors": int(neighbors), "candidate_edges": g.candidate_edges,
            "points_checked": g.points_checked, "processes": int(processes),
            "seed": int(seed), "sample_s": round(g.sample_s, 3), "edge_s": round(g.edge_s, 3),
            "build_s": round(g.build_s, 3)}

    def write_ompl(path):
        ob.PlannerDataStorage().store(pd, path)
        side["file_sha256"] = file_sha256(path)
        side["file_bytes"] = os.path.getsize(path)

    def write_json(path):
        with open(path, "w") as f:
            json.dump(side, f, indent=1)
            f.write("\n")

    write_set(out_dir, {FILE: write_ompl, SIDECAR: write_json})
    return side


# ---- loading ----
@dataclass
class Roadmap:
    """A stored roadmap checked against a problem (:func:`load`); the PlannerData itself is
    read by :meth:`planner_data` into the planning run's SpaceInformation."""

    path: str
    side: dict
    same_obstacles: bool

    def read(self, si):
        """The stored PlannerData, read into ``si`` (InvalidInputError if it cannot be)."""
        pd = ob.PlannerData(si)
        try:
            ob.PlannerDataStorage().load(os.path.join(self.path, FILE), pd)
        except Exception as e:  # noqa: BLE001 - OMPL's own error, reported in one line
            raise InvalidInputError(f"--roadmap {self.path}: {FILE} cannot be read ({e})") \
                from None
        if pd.numVertices() != self.side["milestones"]:
            raise InvalidInputError(
                f"--roadmap {self.path}: {FILE} holds {pd.numVertices()} vertices, "
                f"{SIDECAR} says {self.side['milestones']}")
        return pd


def load(path: str, problem: Problem, resolution: float | None = None) -> Roadmap:
    """Check ``path``'s sidecar against ``problem`` (InvalidInputError naming the mismatch)."""
    where = f"--roadmap {path}"
    side_path, file_path = os.path.join(path, SIDECAR), os.path.join(path, FILE)
    for p in (side_path, file_path):
        if not os.path.isfile(p):
            raise InvalidInputError(f"{where}: no {os.path.basename(p)} (not a roadmap directory)")
    try:
        with open(side_path) as f:
            side = json.load(f)
        if not isinstance(side, dict):
            raise ValueError("not a mapping")
    except (OSError, ValueError) as e:
        raise InvalidInputError(f"{where}: {SIDECAR} is not a roadmap sidecar ({e})") from None
    need = ("format", "rod", "sampling", "resolution", "scale", "milestones", "file_sha256")
    missing = [k for k in need if k not in side]
    if missing:
        raise InvalidInputError(f"{where}: {SIDECAR} lacks {', '.join(missing)}")
    if side["format"] != FORMAT:
        raise InvalidInputError(f"{where}: format {side['format']!r}, expected {FORMAT}")
    if file_sha256(file_path) != side["file_sha256"]:
        raise InvalidInputError(f"{where}: {FILE} does not match its sidecar (SHA-256 differs: "
                                "corrupt or from another build)")
    res = default_resolution(problem.rod) if resolution is None else float(resolution)
    w = chart_scale(problem.rod, problem.moment_max, problem.force_max)
    want = key_of(problem, res, w)
    for k in ("rod", "sampling", "resolution", "scale", "local_connection"):
        got = side.get(k)
        if k == "local_connection" and problem.local_connection != "A":
            raise InvalidInputError(f"{where}: roadmaps have straight-line edges (A); the "
                                    f"problem has local_connection {problem.local_connection!r}")
        if not _close(got, want[k]):
            raise InvalidInputError(f"{where}: the roadmap is of another {k} ({got!r}; the "
                                    f"problem's: {want[k]!r})")
    same = side.get("hash") == key_hash(want, obstacles_of(problem))
    return Roadmap(path, side, same)


def _close(a, b) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def graph_of(pd, chart: Chart) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (n, 6) chart points, edges (e, 2) as stored, weights (e,)) of a PlannerData."""
    from ._ompl import ou

    n = pd.numVertices()
    V = np.array([chart.to_array(pd.getVertex(i).getState()) for i in range(n)]).reshape(-1, 6)
    E, W = [], []
    lst = ou.vectorUint()
    c = ob.Cost()
    for i in range(n):
        pd.getEdges(i, lst)
        for j in list(lst):
            pd.getEdgeWeight(i, j, c)
            E.append((i, int(j)))
            W.append(c.value())
    return V, np.array(E, dtype=np.int64).reshape(-1, 2), np.array(W, float)


def checked_planner_data(pd, si, chart: Chart, space, checker: Checker):
    """A PlannerData of the vertices and edges of ``pd`` that pass FREECONF now (for PRM)."""
    V, E, W = graph_of(pd, chart)
    okv = checker.check(V, screen=False) if len(V) else np.zeros(0, bool)
    E, W = E[okv[E[:, 0]] & okv[E[:, 1]]], W[okv[E[:, 0]] & okv[E[:, 1]]]
    keep = np.ones(len(E), bool)
    if checker.extra is not None:  # a robot: its own motion check, edge by edge
        keep = np.array([checker.motion(V[i], V[j], False)[0] for i, j in E.tolist()], bool)
    for i in range(0, len(E) if checker.extra is None else 0, EDGE_TASK):
        seg = E[i:i + EDGE_TASK]
        _WORK["checker"] = checker
        keep[i:i + EDGE_TASK] = _check_edges((V[seg[:, 0]], V[seg[:, 1]]))[0]
    # invalid vertices stay (isolated): the indices of the stored roadmap are kept
    return planner_data(si, chart, space, V, E[keep], W[keep])


def read_for(roadmap: Roadmap, name: str, run):
    """The PlannerData ``name`` starts from in ``run``: as stored (LazyPRM checks it lazily),
    or checked again now (PRM)."""
    if name not in ROADMAP_PLANNERS:
        raise InvalidInputError(f"--planner: {name} cannot start from a roadmap; use "
                                f"{' or '.join(ROADMAP_PLANNERS)}")
    pd = roadmap.read(run.si)
    if name == "PRM":
        pd = checked_planner_data(pd, run.si, run.chart, run.space, run.checker)
    return pd


def roadmap_planner(name: str, pd):
    """A new PRM or LazyPRM starting from the PlannerData ``pd``."""
    return og.LazyPRM(pd) if name == "LazyPRM" else og.PRM(pd)
