"""B-connection (paper section 5.5) as OMPL's motion validator (:class:`BConnectionMotion`).

The edge logic (``b_edge``, ``refine``, ``densify_b``: every point of alpha tested, at the
motion check's resolution) is :class:`rodplan.motion.StraightLineInB`'s, outside OMPL; see
:mod:`rodplan.motion`. Only vertex-to-vertex operations of OMPL's PathSimplifier keep a path
a chain of B-edges (reduceVertices, collapseCloseVertices); shortcuts that place new vertices
by interpolating along a segment assume the segment is the straight line in A and are not
used with B.
"""

from __future__ import annotations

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
from .space import PLAIN, Chart
from .validity import LocalMotion

__all__ = ["REFINE_DS_MIN", "REFINE_MAX_POINTS", "BConnectionMotion", "BEdge", "b_edge",
           "b_range", "densify_b", "refine", "set_b_planner", "set_b_range"]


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


def set_b_planner(planner, name: str, params: dict, run) -> None:
    """With local connection B (``run``: the plan's ``solve._Run``): :func:`set_b_range`. (PRM's
    edges only between components, which B had first, are ``prm_filter``'s, for A and B.)"""
    if run.local_connection != "B":
        return
    set_b_range(planner, name, params, run)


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
