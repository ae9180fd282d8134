"""B-connection (paper section 5.5) as OMPL's motion validator (:class:`BConnectionMotion`).

The edge logic (``b_edge``, ``refine``, ``densify_b``: every point of alpha tested, at the
motion check's resolution) is :class:`rodplan.motion.StraightLineInB`'s, outside OMPL; see
:mod:`rodplan.motion`. Only vertex-to-vertex operations of OMPL's PathSimplifier keep a path
a chain of B-edges (reduceVertices, collapseCloseVertices); shortcuts that place new vertices
by interpolating along a segment assume the segment is the straight line in A and are not
used with B.
"""

from __future__ import annotations

import weakref

from .. import motion
from ..mechanics import Rod
from ..motion import (
    LOCAL_CONNECTIONS,
    REFINE_DS_MIN,
    REFINE_MAX_POINTS,
    BEdge,
    Checker,
    b_edge,
    densify_b,
    refine,
)
from ._ompl import og
from .space import PLAIN, Chart
from .validity import LocalMotion

__all__ = ["REFINE_DS_MIN", "REFINE_MAX_POINTS", "BConnectionMotion", "BEdge", "b_edge",
           "b_range", "densify_b", "join_new_components", "refine", "set_b_planner",
           "set_b_range"]

#: planners that get :func:`join_new_components` with local connection B
NEW_COMPONENTS_ONLY = frozenset({"PRM"})


def b_range(checker: Checker, chart: Chart) -> float | None:
    """The planner's range for B-edges, in its coordinates y = w a: ``motion.B_MAX_EDGE``
    resolutions times min(w), so that an edge of that length in y is at most
    ``B_MAX_EDGE`` resolutions long in the chart (the longest the B motion check tries)."""
    if motion.B_MAX_EDGE is None:
        return None
    return float(motion.B_MAX_EDGE * checker.resolution * chart.w.min())


def set_b_range(planner, name: str, params: dict, run) -> None:
    """With local connection B (``run``: the plan's ``solve._Run``): a planner with a
    ``range`` parameter the user did not set gets :func:`b_range` (OMPL's default, a fifth of
    the space's extent, proposes edges the B motion check does not try)."""
    from .registry import param_names, set_params

    if run.local_connection != "B":
        return
    r = b_range(run.checker, run.chart)
    if r is not None and "range" not in params and "range" in param_names(planner):
        set_params(planner, name, {"range": r})


def join_new_components(planner) -> None:
    """PRM tries a new milestone's edges only to neighbours in components it has not joined
    yet: OMPL's connection filter ``not sameComponent(n, m)``, as the PRM of Kavraki et al.
    (1996) connects a new node to its neighbours "if not in the same connected component".
    Neighbours are still the K nearest in the planner's metric, nearest first, and every edge
    added is checked by the motion validator; what is skipped is an edge that would only close
    a cycle (its endpoints are joined already). The roadmap grown this way is a forest (OMPL's
    expansion step adds its own edges unfiltered)."""
    ref = weakref.ref(planner)  # the planner holds the filter: no reference cycle through C++

    def new_component(n, m) -> bool:
        p = ref()
        return p is not None and not p.sameComponent(n, m)

    f = og.ConnectionFilter(new_component)
    planner.setConnectionFilter(f)
    planner._rodplan_connection_filter = f  # OMPL holds it; keep the Python side alive too


def set_b_planner(planner, name: str, params: dict, run) -> None:
    """With local connection B (``run``: the plan's ``solve._Run``): :func:`set_b_range`, and
    :func:`join_new_components` for PRM (``NEW_COMPONENTS_ONLY``). A B-edge costs about a
    hundred times an A-edge (0.02-0.16 s of CPU); on the anisotropic B classes a fifth to
    two thirds of PRM's edges joined milestones already in one component
    (README, "Planning on every kind of problem")."""
    if run.local_connection != "B":
        return
    set_b_range(planner, name, params, run)
    if name in NEW_COMPONENTS_ONLY:
        join_new_components(planner)


class BConnectionMotion(LocalMotion):
    """OMPL motion validator: B-connection (paper section 5.5), both checkMotion overloads.

    Args:
        si: the space information.
        checker: the problem's Checker (FREECONF, counts; its resolution bounds the spacing).
        rod: the rod.
        chart: the planning coordinates of OMPL's states.
    """

    def __init__(self, si, checker: Checker, rod: Rod, chart: Chart = PLAIN):
        super().__init__(si, checker, LOCAL_CONNECTIONS["B"], rod, chart)
