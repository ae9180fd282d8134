"""B-connection (paper section 5.5) as OMPL's motion validator (:class:`BConnectionMotion`).

The edge logic (``b_edge``, ``refine``, ``densify_b``: every point of alpha tested, at the
motion check's resolution) is :class:`rodplan.motion.StraightLineInB`'s, outside OMPL; see
:mod:`rodplan.motion`. Only vertex-to-vertex operations of OMPL's PathSimplifier keep a path
a chain of B-edges (reduceVertices, collapseCloseVertices); shortcuts that place new vertices
by interpolating along a segment assume the segment is the straight line in A and are not
used with B.
"""

from __future__ import annotations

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
           "densify_b", "refine"]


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
