"""Bridges between the components of a lazy roadmap: milestones along a valid straight line
that joins the start's or goal's component to another.

Why. LazyPRM joins each new milestone to its 5 nearest milestones (within its range), without
checking the edges. Where milestones crowd (the proposal of :mod:`.metric` puts many in the
wide parts of the free set), those 5 are all close by, and two parts of the roadmap separated
by a stretch where the free set is thin never get an edge between them: a stretch a few
milestones wide is crossed only by a milestone that lands in it and has neighbours on both
sides. Measured on ``c1,2,0.6-far-free-r0.02-A`` p18 (LazyPRM, 10 s of CPU): 3,786 milestones
in two components, the start's (3,038) and the goal's (748), their nearest milestones 0.2-0.6
chart units apart; the closest pairs across were 10.9-18.7 apart, and the straight line of 10
of the 30 closest pairs was valid, so the free set is connected there, but the planner made 11
motion checks in 10 s: it never had a candidate path to check.

What. The lazy planners' milestone sampler (``validity.BatchValidStateSampler``) asks a
:class:`Bridge` now and then (after BRIDGE_FIRST milestones, then whenever their number has
grown by BRIDGE_GROWTH, so the looks cost about as much as reading the final graph twice). A
look reads the planner's graph (``getPlannerData``: every milestone with an edge, and the
query's ends), and if the start and the goal are in different components it takes, for each
of the two, the BRIDGE_PAIRS closest pairs (in the planner's coordinates y = w a) between it
and the milestones outside it that no earlier look tried, and checks their straight lines with
the planner's own motion check (FREECONF at the motion-check resolution). The tested points of
each valid line become the next milestones, in order: each lies within the resolution of the
one before, so the planner's nearest neighbours join them into a chain across the gap (the
edges it then checks are pieces of a line already found valid). Nothing is trusted: the
planner checks every milestone and edge of a candidate path as always, and the path's output
is re-checked by plan().

Only with local connection A (a B-edge is not a straight line) and for the planners that read
their milestones from this sampler in the thread that runs them (LazyPRM, LazyPRMstar; PRM's
graph is read and written by two threads of its own, and its ``getPlannerData`` does not
lock).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..motion import Checker
from ._ompl import ob, ou
from .space import Chart

#: the planners bridged, and those whose components come from their valid motions
BRIDGE_PLANNERS = frozenset({"LazyPRM", "LazyPRMstar", "PRM", "PRMstar"})
CHECKED_PLANNERS = frozenset({"PRM", "PRMstar"})
#: milestones handed out before the first look: the lazy planners, and PRM and PRMstar (whose
#: milestones cost 10 checked edges each: on the hard classes 30-300 of them in 10 s, most
#: from their roadmap expansion, a few dozen from the sampler)
BRIDGE_FIRST = 256
BRIDGE_FIRST_CHECKED = 8
#: a look once the milestones handed out have grown by this factor since the last
BRIDGE_GROWTH = 1.5
#: closest pairs tried per look from each of the start's and the goal's components
BRIDGE_PAIRS = 8
#: after a look that finds the start and the goal in one component, the next look waits for
#: this factor more milestones: an optimizing planner (LazyPRMstar, PRMstar) goes on growing
#: its roadmap, and reading it (``getPlannerData``) at every BRIDGE_GROWTH took 17 % of a
#: sustained LazyPRMstar run; a lazy planner can still split the two (it removes the edges it
#: finds invalid), so the looks go on
BRIDGE_JOINED_GROWTH = BRIDGE_GROWTH**4


def components(pd) -> tuple[np.ndarray, int, int]:
    """(component label of each vertex, the start's vertex, the goal's vertex) of a
    PlannerData (its first start and goal vertex)."""
    n = pd.numVertices()
    rows, cols = [], []
    lst = ou.vectorUint()
    for i in range(n):
        if pd.getEdges(i, lst):
            js = list(lst)
            rows.extend([i] * len(js))
            cols.extend(js)
    G = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, lab = connected_components(G, directed=False)
    return lab, pd.getStartIndex(0), pd.getGoalIndex(0)


class CheckedGraph:
    """The graph of the motions a planner found valid, as the motion validator saw them
    (union-find over their end states): the components of PRM's and PRMstar's roadmaps, whose
    every edge is a motion checked valid when it was added, without reading the planner."""

    def __init__(self):
        self.index: dict[bytes, int] = {}
        self.points: list[np.ndarray] = []
        self.parent: list[int] = []

    def vertex(self, a: np.ndarray) -> int:
        key = a.tobytes()
        i = self.index.get(key)
        if i is None:
            i = self.index[key] = len(self.parent)
            self.parent.append(i)
            self.points.append(np.array(a, dtype=float))
        return i

    def find(self, i: int) -> int:
        p = self.parent
        while p[i] != i:
            p[i] = p[p[i]]
            i = p[i]
        return i

    def add(self, a0: np.ndarray, a1: np.ndarray) -> None:
        """A valid motion from a0 to a1."""
        i, j = self.find(self.vertex(a0)), self.find(self.vertex(a1))
        if i != j:
            self.parent[max(i, j)] = min(i, j)

    def ends(self, query: list, w: np.ndarray) -> tuple[int, int]:
        """The vertices of the query's start and goal (chart points), as the motion validator
        reads them from OMPL's states (y = w a and back)."""
        s, g = (self.vertex(np.asarray(a, dtype=float) * w / w) for a in query)
        return s, g

    def labels(self, n: int | None = None) -> np.ndarray:
        """The component (its least vertex) of vertices 0 .. n - 1 (default: all)."""
        n = len(self.parent) if n is None else n
        return np.array([self.find(i) for i in range(n)], dtype=np.int64)


class Bridge:
    """Bridges for one planner (:meth:`start` before it runs, :meth:`stop` after); its
    milestone sampler calls :meth:`points` before each milestone it hands out.

    The planner's components come from its graph (``getPlannerData``; the lazy planners) or,
    with ``checked`` (PRM, PRMstar), from the motions the motion validator found valid
    (:class:`CheckedGraph`, fed by ``validity.LocalMotion``)."""

    def __init__(self, checker: Checker, chart: Chart, si, rng: np.random.Generator,
                 query: list):
        self.checker = checker
        self.rng = rng
        self.chart = chart
        self.si = si
        #: the query's start and goal (chart points; the run's list, kept up to date)
        self.query = query
        #: the planner whose graph is read (None: no looks)
        self.planner = None
        #: the valid motions of the current query (PRM, PRMstar), or None
        self.checked: CheckedGraph | None = None
        self._n = 0
        self._next = BRIDGE_FIRST
        self._tried: set[bytes] = set()
        #: figures: looks at the graph, lines checked, lines found valid (bridges made)
        self.looks = 0
        self.lines = 0
        self.bridges = 0

    def start(self, planner, checked: bool = False) -> None:
        """Bridge for ``planner`` from now on (a new query: the counts start again);
        ``checked``: its components from its valid motions (:class:`CheckedGraph`)."""
        self.planner = planner
        self.checked = CheckedGraph() if checked else None
        self._n = 0
        self._next = BRIDGE_FIRST_CHECKED if checked else BRIDGE_FIRST

    def stop(self) -> None:
        self.planner = None
        self.checked = None

    def figures(self) -> dict:
        """{looks, lines, valid}: looks at the planner's graph, lines checked, valid lines
        handed out as milestones (over all queries so far)."""
        return {"looks": self.looks, "lines": self.lines, "valid": self.bridges}

    def points(self) -> np.ndarray | None:
        """Milestones to hand out next (k, 6), in order, or None."""
        if self.planner is None:
            return None
        self._n += 1
        if self._n < self._next:
            return None
        self._next = int(self._n * BRIDGE_GROWTH)
        graph = self._checked_graph() if self.checked is not None else self._planner_graph()
        if graph is None:
            return None
        self.looks += 1
        vertices, lab, s, g = graph
        if lab[s] == lab[g]:
            self._next = int(self._n * BRIDGE_JOINED_GROWTH)
            return None
        A = vertices()  # read only when there is a gap to bridge
        Y = A * self.chart.w
        out = []
        for end in (s, g):
            inside = lab == lab[end]
            out.extend(self._bridges(A, Y, np.flatnonzero(inside), np.flatnonzero(~inside)))
        if not out:
            return None
        # as far apart as the milestones are (median distance to the nearest, in y): a chain
        # the planner's nearest neighbours join, no denser than needed
        spacing = float(np.median(cKDTree(Y).query(Y, k=2)[0][:, 1])) if len(Y) > 2 else 0.0
        return np.vstack([self._thin(P, spacing) for P in out])

    def _thin(self, P: np.ndarray, spacing: float) -> np.ndarray:
        """Every m-th of a line's tested points P (k, 6; the line's end is the k+1-th), m the
        most that keeps consecutive ones (and the last and the end) at most ``spacing`` apart
        in y, at least 1; the last point is always kept."""
        step = float(np.linalg.norm((P[1] - P[0]) * self.chart.w)) if len(P) > 1 else 0.0
        m = max(1, int(spacing / step)) if step > 0 else 1
        keep = np.arange(len(P) - 1, -1, -m)[::-1]  # from the end, so the end's gap is one step
        return P[keep]

    def _planner_graph(self):
        """(a function giving the vertices (n, 6), component labels, start, goal) of the
        planner's graph, or None."""
        pd = ob.PlannerData(self.si)
        self.planner.getPlannerData(pd)
        if pd.numStartVertices() == 0 or pd.numGoalVertices() == 0:
            return None
        lab, s, g = components(pd)
        n = pd.numVertices()
        return (lambda: np.array([self.chart.to_array(pd.getVertex(i).getState())
                                  for i in range(n)])), lab, s, g

    def _checked_graph(self):
        """The same from the valid motions seen (the query's ends as vertices)."""
        if len(self.query) != 2:
            return None
        G = self.checked
        s, g = G.ends(self.query, self.chart.w)
        # the first n vertices: PRM's solution thread may add a goal milestone (and motions)
        # meanwhile; a union always points to the lesser vertex, so their roots are below n
        n = len(G.parent)
        return (lambda: np.array(G.points[:n])), G.labels(n), s, g

    def _bridges(self, A, Y, inside, outside) -> list[np.ndarray]:
        """The points of the valid lines among BRIDGE_PAIRS closest untried pairs (inside,
        outside) and BRIDGE_PAIRS pairs of a random inside milestone and its nearest outside
        (the closest pairs may all meet one wall)."""
        if not len(inside) or not len(outside):
            return []
        k = min(len(outside), 4)
        d, j = cKDTree(Y[outside]).query(Y[inside], k=k)
        d, j = d.reshape(len(inside), k), j.reshape(len(inside), k)
        closest = (divmod(int(f), k) for f in np.argsort(d, axis=None))
        spread = ((int(i), 0) for i in self.rng.permutation(len(inside)))
        found = []
        for order in (closest, spread):
            tried = 0
            for i, c in order:
                if tried >= BRIDGE_PAIRS:
                    break
                a0, a1 = A[inside[i]], A[outside[j[i, c]]]
                key = np.concatenate([a0, a1]).tobytes()
                if key in self._tried:
                    continue
                self._tried.add(key)
                tried += 1
                self.lines += 1
                if self.checker.motion(a0, a1, need_first=False)[0]:
                    self.bridges += 1
                    found.append(self.checker.segment(a0, a1)[:-1])  # a1 is a milestone
        return [P for P in found if len(P)]
