"""PRM's connection filter: a new milestone is not joined to a neighbour already in its
component (the connected-components strategy of Kavraki, Svestka, Latombe and Overmars 1996).

Why. OMPL's PRM checks the motion from each new milestone to each of its 10 nearest
milestones (``PRM::addMilestone``), also once the milestone is joined to their component. A
motion check between two valid states costs about 35 FREECONF evaluations of stable points
(each a full Theorem 7 count with the shape), so on the hard classes a milestone cost 5-10
checked motions and 10 s of CPU bought 100-300 milestones: on ``c1,0.7,1.6-far-clutter-r0-A``
p12 (``scripts/diagnose_plan.py``, the code before this filter) 177 vertices and 1,314 edges,
7.4 edges per vertex, nearly all of them inside one of the two components, and no path. An
edge inside a component adds no way from the start to the goal: PRM needs the edges between
components, and the milestones that make them.

What. :class:`ComponentFilter` is the planner's connection filter
(``PRM::setConnectionFilter``): the pair (n, m) of a neighbour n and the new milestone m is
skipped when they are in one component of the edges made so far. The components are a
union-find over OMPL's vertex ids, fed by the motion validator: a pair let through is pending
until the motion check that follows it in ``addMilestone`` reports its verdict
(:meth:`checked`), and a valid one unites the two. Edges OMPL makes without the filter (the
bounce chains of its roadmap expansion) are not seen: their ends stay apart here, so the filter
lets more pairs through than needed and never skips a pair between two components.

Only PRM: PRMstar's asymptotic optimality needs the edges inside a component too, and its
answer is the best path of the roadmap. PRM's answer is the first path of its roadmap, which
``plan()`` simplifies as any other planner's.
"""

from __future__ import annotations

import threading

from ._ompl import og

#: the planners that get the filter
FILTERED_PLANNERS = frozenset({"PRM"})
#: False: no filter (``scripts/bench_classes.py --no-filter``)
ENABLED = True


class ComponentFilter:
    """PRM's connection filter over the components of its checked edges (module docstring).

    ``attach(planner)`` installs it; the motion validator calls :meth:`checked` with the
    verdict of every motion it checks between two states (no last valid state asked)."""

    def __init__(self):
        self.parent: dict[int, int] = {}
        self._pending: dict[int, tuple[int, int]] = {}
        self._lock = threading.Lock()
        #: figures: pairs let through (checked), pairs skipped
        self.tried = 0
        self.skipped = 0
        self._fn = og.ConnectionFilter(self.__call__)

    def attach(self, planner) -> None:
        planner.setConnectionFilter(self._fn)

    def find(self, i: int) -> int:
        p = self.parent
        root = i
        while p.get(root, root) != root:
            root = p[root]
        while i != root:  # path compression
            p[i], i = root, p[i]
        return root

    def __call__(self, n, m) -> bool:
        n, m = int(n), int(m)
        with self._lock:
            if self.find(n) == self.find(m):
                self.skipped += 1
                return False
            self._pending[threading.get_ident()] = (n, m)
            self.tried += 1
            return True

    def checked(self, ok: bool) -> None:
        """The verdict of the motion check that follows a pair let through (in its thread)."""
        with self._lock:
            pair = self._pending.pop(threading.get_ident(), None)
            if ok and pair is not None:
                i, j = self.find(pair[0]), self.find(pair[1])
                if i != j:
                    self.parent[max(i, j)] = min(i, j)

    def figures(self) -> dict:
        return {"tried": self.tried, "skipped": self.skipped}
