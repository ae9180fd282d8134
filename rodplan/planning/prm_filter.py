"""PRM's connection filter: a new milestone is joined only to neighbours in components it has
not joined yet (the connected-components strategy of Kavraki, Svestka, Latombe and Overmars
1996: a new node is connected to its neighbours "if not in the same connected component").

Why. OMPL's PRM checks the motion from each new milestone to each of its 10 nearest
milestones (``PRM::addMilestone``), also once the milestone is joined to their component. An
A motion between two valid states costs about 35 FREECONF evaluations of stable points (each a
full Theorem 7 count with the shape), a B-edge about a hundred times an A-edge; on the hard
classes a milestone cost 5-10 checked motions and 10 s of CPU bought 100-300 milestones: on
``c1,0.7,1.6-far-clutter-r0-A`` p12 (``scripts/diagnose_plan.py``, A, without the filter) 177
vertices and 1,314 edges, 7.4 edges per vertex, nearly all of them inside one of the two
components, and no path; with B a fifth to two thirds of PRM's CPU went into such edges. An
edge inside a component adds no way from the start to the goal: PRM needs the edges between
components, and the milestones that make them.

What. :class:`ComponentFilter` is the planner's connection filter
(``PRM::setConnectionFilter``): the pair (n, m) of a neighbour n and the new milestone m is
skipped when PRM's own disjoint sets have them in one component (``PRM::sameComponent``;
``addMilestone`` calls the filter holding the graph's mutex, so the sets are not changing
under it). The neighbours are still the 10 nearest in the planner's metric, nearest first;
every edge added is checked by the motion validator, and the roadmap's milestone edges form a
forest (OMPL's expansion step adds its own bounce edges). Nothing is trusted: the output is
re-checked as always.

Only PRM, with local connection A and B: PRMstar's asymptotic optimality needs the edges
inside a component too, and its answer is the best path of the roadmap. PRM's answer is the
first path of its roadmap, which ``plan()`` simplifies as any other planner's.
"""

from __future__ import annotations

import weakref

from ._ompl import og

#: the planners that get the filter
FILTERED_PLANNERS = frozenset({"PRM"})
#: False: no filter (``scripts/bench_classes.py --no-filter``)
ENABLED = True


def join_new_components(planner) -> dict:
    """Install the filter (module docstring) on ``planner``, a PRM; returns its figures,
    updated as it runs: ``tried`` (pairs let through, their motion then checked) and
    ``skipped`` (pairs already in one component)."""
    counts = {"tried": 0, "skipped": 0}
    ref = weakref.ref(planner)  # the planner holds the filter: no reference cycle through C++

    def new_component(n, m) -> bool:
        p = ref()
        if p is None or p.sameComponent(n, m):
            counts["skipped"] += 1
            return False
        counts["tried"] += 1
        return True

    f = og.ConnectionFilter(new_component)
    planner.setConnectionFilter(f)
    planner._rodplan_connection_filter = f  # OMPL holds it; keep the Python side alive too
    return counts
