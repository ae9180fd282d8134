"""Roadmaps built once and reused: valid milestones and checked straight-line edges, stored as
OMPL PlannerData, and queries on them with PRM or LazyPRM.

Build (:func:`build`):

1. Milestones: uniform samples of the box checked with the problem's FREECONF in batches;
   chunk k of :data:`CHUNK` milestones is drawn from
   ``numpy.random.default_rng([seed, k])``, so the roadmap depends on the seed, not on the
   number of processes.
2. Edges: each milestone to its ``neighbors`` nearest in the planner's coordinates y = w a
   (:mod:`.metric`; the metric OMPL's PRM uses), each pair once; an edge is the straight line
   in the chart, checked by FREECONF at the points t = j / n, n = ceil(|a' - a| / resolution)
   (the motion validator's points, :class:`.validity.Checker`), the points of many edges in one
   batch (sorted by their curvature bound, which sets the centre line's node count). Only
   valid edges are kept, weighted by their length in y
   (OMPL's path-length cost).
3. Storage: ``DIR/roadmap.ompl`` (``ompl.base.PlannerDataStorage``; states in y, each edge
   once) and ``DIR/roadmap.json`` (:func:`sidecar`): the rod, the box, the resolution, the
   metric's w, the obstacles, a hash of them (``key_hash``), the file's SHA-256, the counts
   and the build's figures. Both files are written to temporary names and renamed
   (``atomic.write_set``); a build that is interrupted leaves no roadmap, and a pair of
   files that do not belong together is refused (the SHA-256).

Steps 1 and 2 are each a :class:`rodplan.jobs.Job` (:func:`milestone_chunk`,
:func:`edge_chunk`) run by :func:`rodplan.jobs.run_job`: in this process, on local processes
or on a Dask cluster, with the same results; an interrupted build keeps its finished chunks in
``DIR/roadmap-milestones.chunks`` and ``DIR/roadmap-edges.chunks`` (``resume`` finishes it;
they are removed with the roadmap written).

Query (``plan(problem, roadmap=load(DIR, problem))``): the roadmap must be of the same rod,
box, resolution and metric (else :class:`~rodplan.errors.InvalidInputError`); the obstacles may
differ.

* Another problem (new obstacles, another base pose or strain limit, a robot's checks): the
  edges are never trusted. LazyPRM (the default) starts from the PlannerData with every
  vertex and edge of unknown validity and checks those of each candidate path against the
  problem's FREECONF (OMPL's lazy collision checking); PRM gets a PlannerData of the vertices
  and edges that pass FREECONF again when the roadmap is loaded (all of them, in batches:
  slower to load, the query then runs on checked edges).
* The very problem it was built for (the hash of rod, box, resolution, metric, obstacles,
  base pose and strain limit matches, the file's SHA-256 matches the sidecar, no robot): its
  milestones and edges were checked by this FREECONF at these points, so checking them again
  could only repeat the verdicts. PRM starts from the PlannerData as stored, and the state and
  motion validators of both planners answer "valid" for the stored milestones and edges
  (:class:`Known`) and check everything else (the start, the goal, their edges, new
  milestones) as usual.

Start and goal are added by the planner and joined to their nearest milestones; it keeps
sampling if they do not connect.

A build checks FREECONF only (the rod, its self-collision and the obstacles); a robot's
checks of a problem (its joints, its own collisions) are made by the query, lazily (LazyPRM)
or when the roadmap is read (PRM), with the planner's own motion check.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from .. import jobs
from ..atomic import file_sha256
from ..collision.sampling import curvature_bound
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
#: the build's two jobs (their chunk directories OUT/<name>.chunks exist while unfinished)
MILESTONE_JOB = "roadmap-milestones"
EDGE_JOB = "roadmap-edges"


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
    of_rod = {"stiffness": [float(x) for x in rod.stiffness], "radius": float(rod.radius),
              "length": float(rod.length)}
    weight = float(getattr(rod, "weight", 0.0) or 0.0)
    if weight != 0.0:  # a heavy rod's mechanics depend on its weight and gravity's direction
        of_rod["weight"] = weight
        gravity = getattr(rod, "gravity", None)
        if gravity is not None:
            of_rod["gravity"] = np.asarray(gravity, float).round(12).tolist()
    return {
        "rod": of_rod,
        "sampling": {"moment_max": float(problem.moment_max),
                     "force_max": float(problem.force_max)},
        "resolution": float(resolution),
        "scale": [float(x) for x in w],
        "local_connection": "A",
    }


def obstacles_of(problem: Problem) -> dict:
    """The obstacles, base pose and strain limit a roadmap's edges were checked against."""
    out = {"obstacles": [_obstacle_digest(o) for o in problem.obstacles],
           "base_pose": np.asarray(problem.base_pose, float).round(12).tolist()}
    limit = problem.strain_limit
    if limit is not None:
        out["strain_limit"] = float(limit.limit)
    return out


def key_hash(key: dict, obstacles: dict) -> str:
    """SHA-256 of the roadmap's key and obstacles (canonical JSON)."""
    text = json.dumps({"key": key, "obstacles": obstacles}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


# ---- the build's chunks (rodplan.jobs: this process, local processes or a Dask cluster) ----
def milestone_chunk(shared, chunk) -> list:
    """Chunk k of the milestones: ``count`` valid uniform samples of the box drawn from
    ``numpy.random.default_rng([seed, k])`` (a list of rows, JSON-exact)."""
    problem = shared[0]
    seed, k, count = chunk
    fc, h = problem.freeconf, problem.half_widths
    rng = np.random.default_rng([int(seed), int(k)])
    out, have = [], 0
    while have < count:
        A = rng.uniform(-h, h, (SAMPLE_BATCH, len(h)))
        ok, _ = fc.check_batch(A)
        out.append(A[ok])
        have += int(ok.sum())
    return np.vstack(out)[:count].tolist()


def edge_chunk(shared, chunk) -> dict:
    """Valid flags of the straight lines between the rows of A0 and A1 (their ends are
    milestones), and the points checked."""
    problem, resolution = shared
    A0, A1 = (np.array(x, dtype=float).reshape(-1, 6) for x in chunk)
    valid, points = check_edges(Checker(problem.freeconf, resolution), A0, A1)
    return {"valid": valid.tolist(), "points": points}


def edge_points(A0: np.ndarray, A1: np.ndarray, resolution: float):
    """The interior tested points of the straight lines A0[i] -> A1[i] (rows of (m, 6)):
    a0 + t (a1 - a0), t = j / n, j = 1..n-1, n = max(1, ceil(|a1 - a0| / resolution)) (the
    motion validator's points, ``connect.line_points``, without the two ends, which are
    milestones checked already), for all lines at once: (P (p, 6), owner (p,) line index)."""
    D = A1 - A0
    n = np.maximum(1, np.ceil(np.linalg.norm(D, axis=1) / resolution)).astype(np.int64)
    inner = n - 1
    owner = np.repeat(np.arange(len(A0)), inner)
    first = np.cumsum(inner) - inner  # index in P of each line's j = 1
    j = np.arange(len(owner)) - first[owner] + 1
    t = (j * (1.0 / n[owner]))[:, None]  # as np.linspace(0, 1, n + 1) spaces them
    return A0[owner] * (1 - t) + A1[owner] * t, owner


def check_points(freeconf, P: np.ndarray, batch: int = POINT_BATCH) -> np.ndarray:
    """FREECONF of many points expected to be valid (no screening pass), in batches of
    similar curvature bound: the centre line's node count follows the largest bound of a
    batch (``FreeConf.nodes_for``), so sorting by it makes the batches' counts fit their
    points."""
    ok = np.empty(len(P), bool)
    if not len(P):
        return ok
    order = np.argsort(curvature_bound(freeconf.rod.stiffness, P), kind="stable")
    for i in range(0, len(P), batch):
        sel = order[i:i + batch]
        ok[sel] = freeconf.check_batch(P[sel], screen=False)[0]
    return ok


def check_edges(checker: Checker, A0: np.ndarray, A1: np.ndarray) -> tuple[np.ndarray, int]:
    """(valid (m,), points checked) of the straight lines between rows of A0 and A1 (their
    ends are milestones, valid)."""
    P, owner = edge_points(A0, A1, checker.resolution)
    ok = check_points(checker.freeconf, P)
    bad = np.zeros(len(A0), bool)
    bad[owner[~ok]] = True
    return ~bad, len(P)


# ---- building ----
def _cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (the local workers,
    once their pool is shut down; a cluster's workers are not counted)."""
    import resource

    t = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        r = resource.getrusage(who)
        t += r.ru_utime + r.ru_stime
    return t


@dataclass
class BuildResult:
    """What :func:`build` made: milestones (n, 6) chart points, edges (e, 2) indices (i < j),
    weights (e,) lengths in y, figures (``cpu_s``: :func:`_cpu_s` over the build, which does
    not depend on the machine's load as the wall times do)."""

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
    where: str = "this process"
    cpu_s: float = 0.0


def build_graph(problem: Problem, milestones: int, neighbors: int, processes: int | None = 1,
                seed: int = 0, resolution: float | None = None, progress=None,
                out_dir: str | None = None, cluster: str | None = None,
                resume: bool = False) -> BuildResult:
    """Milestones and checked edges (module docstring, steps 1 and 2), each step a
    :class:`rodplan.jobs.Job` run by :func:`rodplan.jobs.run_job` on ``processes`` local
    processes or the Dask cluster at ``cluster``, chunk files in ``out_dir`` (``resume``:
    keep those of an interrupted build)."""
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
    where = {"processes": processes, "cluster": cluster, "resume": resume,
             "progress": progress is not None}
    params = {"hash": key_hash(key_of(problem, res, w), obstacles_of(problem)),
              "milestones": n, "seed": int(seed), "chunk": CHUNK}
    t0, c0 = time.perf_counter(), _cpu_s()
    chunks = [(int(seed), c, min(CHUNK, n - c * CHUNK)) for c in range(math.ceil(n / CHUNK))]
    job = jobs.Job(MILESTONE_JOB, milestone_chunk, (problem,), chunks, params,
                   sizes=[c[2] for c in chunks], unit="milestone")
    done = jobs.run_job(job, out_dir, **where)
    M = np.array([row for r in done.results for row in r], dtype=float).reshape(-1, 6)
    t1 = time.perf_counter()
    Y = M * w
    kk = min(k + 1, n)
    _, idx = cKDTree(Y).query(Y, kk)
    pairs = {(min(i, int(j)), max(i, int(j))) for i in range(n) for j in idx[i, 1:] if j != i}
    E = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
    tasks = [(M[E[i:i + EDGE_TASK, 0]].tolist(), M[E[i:i + EDGE_TASK, 1]].tolist())
             for i in range(0, len(E), EDGE_TASK)]
    job = jobs.Job(EDGE_JOB, edge_chunk, (problem, res), tasks,
                   {**params, "neighbors": k, "resolution": res, "edge_task": EDGE_TASK},
                   sizes=[len(t[0]) for t in tasks], unit="edge")
    done = jobs.run_job(job, out_dir, **where)
    res_edges = done.results
    valid = (np.concatenate([np.array(r["valid"], bool) for r in res_edges]) if res_edges
             else np.zeros(0, bool))
    points = int(sum(r["points"] for r in res_edges))
    t2 = time.perf_counter()
    cpu = _cpu_s() - c0
    E = E[valid]
    weights = np.linalg.norm(Y[E[:, 0]] - Y[E[:, 1]], axis=1)
    return BuildResult(M, E, weights, len(valid), points, t1 - t0, t2 - t1, t2 - t0, w, res,
                       done.where, cpu)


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
          neighbors: int = DEFAULT_NEIGHBORS, processes: int | None = 1, seed: int = 0,
          resolution: float | None = None, progress=None, cluster: str | None = None,
          resume: bool = False) -> dict:
    """Build, store (all or nothing) and return the sidecar's content (module docstring);
    where the chunks run: :func:`build_graph`."""
    from ..atomic import check_output_dir, write_set

    check_output_dir(out_dir)
    g = build_graph(problem, milestones, neighbors, processes, seed, resolution, progress,
                    out_dir, cluster, resume)
    chart, space, si = _space_information(problem, g.w)
    pd = planner_data(si, chart, space, g.milestones, g.edges, g.weights)
    key, obstacles = key_of(problem, g.resolution, g.w), obstacles_of(problem)
    side = {"format": FORMAT, **key, **obstacles, "hash": key_hash(key, obstacles),
            "milestones": len(g.milestones), "edges": len(g.edges),
            "neighbors": int(neighbors), "candidate_edges": g.candidate_edges,
            "points_checked": g.points_checked,
            "where": g.where,
            "seed": int(seed), "sample_s": round(g.sample_s, 3), "edge_s": round(g.edge_s, 3),
            "build_s": round(g.build_s, 3), "cpu_s": round(g.cpu_s, 3)}

    def write_ompl(path):
        ob.PlannerDataStorage().store(pd, path)
        side["file_sha256"] = file_sha256(path)
        side["file_bytes"] = os.path.getsize(path)

    def write_json(path):
        with open(path, "w") as f:
            json.dump(side, f, indent=1)
            f.write("\n")

    with jobs.deferred_interrupts():
        write_set(out_dir, {FILE: write_ompl, SIDECAR: write_json})
        for name in (MILESTONE_JOB, EDGE_JOB):
            jobs.clear(out_dir, name)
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


class Known:
    """The milestones and edges of a roadmap built for this very problem (module docstring):
    :meth:`state` and :meth:`motion` say whether a chart point is a stored milestone and a
    pair of them a stored edge (of ``pd``, the PlannerData read), by the exact numbers OMPL
    hands back (the stored states, read through the same Chart). ``hits`` counts the answers
    given without a check."""

    def __init__(self, pd, chart: Chart):
        self.pd = pd
        n = pd.numVertices()
        self.index = {tuple(chart.to_array(pd.getVertex(i).getState()).tolist()): i
                      for i in range(n)}
        self.hits = 0

    def state(self, a: np.ndarray) -> bool:
        if tuple(a.tolist()) in self.index:
            self.hits += 1
            return True
        return False

    def motion(self, a0: np.ndarray, a1: np.ndarray) -> bool:
        i = self.index.get(tuple(a0.tolist()))
        j = self.index.get(tuple(a1.tolist())) if i is not None else None
        if j is not None and (self.pd.edgeExists(i, j) or self.pd.edgeExists(j, i)):
            self.hits += 1
            return True
        return False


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
        keep[i:i + EDGE_TASK] = check_edges(checker, V[seg[:, 0]], V[seg[:, 1]])[0]
    # invalid vertices stay (isolated): the indices of the stored roadmap are kept
    return planner_data(si, chart, space, V, E[keep], W[keep])


def read_for(roadmap: Roadmap, name: str, run):
    """The PlannerData ``name`` starts from in ``run``: as stored (LazyPRM checks it lazily),
    or checked again now (PRM); for the very problem it was built for, as stored with its
    milestones and edges known valid to ``run``'s validators (module docstring)."""
    if name not in ROADMAP_PLANNERS:
        raise InvalidInputError(f"--planner: {name} cannot start from a roadmap; use "
                                f"{' or '.join(ROADMAP_PLANNERS)}")
    pd = roadmap.read(run.si)
    if roadmap.same_obstacles and run.checker.extra is None:
        run.validity.known = Known(pd, run.chart)
        run.motion.known.append(run.validity.known)
    elif name == "PRM":
        pd = checked_planner_data(pd, run.si, run.chart, run.space, run.checker)
    return pd


def roadmap_planner(name: str, pd):
    """A new PRM or LazyPRM starting from the PlannerData ``pd``."""
    return og.LazyPRM(pd) if name == "LazyPRM" else og.PRM(pd)
