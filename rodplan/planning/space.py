"""The planning space: the chart A as a RealVectorStateSpace bounded by the sampling box.

A chart point is a = (m1, m2, m3, f1, f2, f3) in the rod's own units; the box is
|a1|, |a2|, |a3| <= moment_max and |a4|, |a5|, |a6| <= force_max (paper section 6.1).

OMPL plans in scaled coordinates y = w * a (:class:`Chart`, w > 0 per coordinate, from
:mod:`.metric`); OMPL's Euclidean distance in y is the planner's metric (nearest neighbours,
ranges, sampling near a state). A straight line in y is the same straight line in a, so which
states and edges are valid does not change, and every state crossing the boundary between OMPL
and rodplan goes through :meth:`Chart.to_array` / :meth:`Chart.set_state`: FREECONF, the motion
checks (their resolution in a), the paths and every output are in the user's chart units.
With w = 1 the distance is the paper's distance in A (section 6.2). The planar rod's chart
(m, f1, f2) is a Chart of dimension 3 (``half_widths`` given); the functions below take the
dimension from the chart, the space or the array.
"""

from __future__ import annotations

import numpy as np

from ..tolerances import box_half_widths as box_half_widths
from ._ompl import ob

DIM = 6


def make_space(moment_max: float, force_max: float) -> ob.RealVectorStateSpace:
    """A 6-D RealVectorStateSpace with bounds [-h, h] per coordinate (the plain chart)."""
    return Chart(moment_max, force_max).make_space()


def to_array(state, dim: int = DIM) -> np.ndarray:
    """OMPL RealVector state (or a ``State`` wrapper's content) -> (dim,) array."""
    if dim == DIM:
        return np.array([state[0], state[1], state[2], state[3], state[4], state[5]])
    return np.array([state[i] for i in range(dim)])


def set_state(state, a) -> None:
    """Write the numbers of ``a`` into an OMPL RealVector state."""
    for i in range(len(a)):
        state[i] = float(a[i])


def make_state(space, a) -> ob.State:
    """A new ``ob.State`` of ``space`` holding ``a``."""
    st = ob.State(space)
    set_state(st, a)
    return st


def path_to_array(path) -> np.ndarray:
    """og.PathGeometric -> (k, dim) array of its states."""
    dim = path.getSpaceInformation().getStateDimension()
    return np.array([to_array(path.getState(i), dim) for i in range(path.getStateCount())])


class Chart:
    """The planning coordinates y = w * a of the sampling box (module docstring).

    Args:
        moment_max, force_max: the box.
        scale: (dim,) w > 0, or None for w = 1 (plain chart).
        half_widths: the box's half widths when it is not the 6-D one (the planar rod's
            (moment_max, force_max, force_max)).
    """

    def __init__(self, moment_max: float, force_max: float, scale=None, half_widths=None):
        self.half_widths = (box_half_widths(moment_max, force_max) if half_widths is None
                            else np.asarray(half_widths, dtype=float))
        self.dim = len(self.half_widths)
        w = (np.ones(self.dim) if scale is None
             else np.asarray(scale, dtype=float).reshape(self.dim))
        if not np.all(np.isfinite(w) & (w > 0)):
            raise ValueError(f"chart scale must be {self.dim} finite numbers > 0, got {scale!r}")
        self.w = w

    @property
    def extent(self) -> float:
        """The box's diagonal in y (OMPL's ``getMaximumExtent`` of :meth:`make_space`)."""
        return float(np.linalg.norm(2.0 * self.w * self.half_widths))

    def make_space(self) -> ob.RealVectorStateSpace:
        """The OMPL space: the box in y."""
        h = self.w * self.half_widths
        space = ob.RealVectorStateSpace(self.dim)
        bounds = ob.RealVectorBounds(self.dim)
        for i in range(self.dim):
            bounds.setLow(i, -float(h[i]))
            bounds.setHigh(i, float(h[i]))
        space.setBounds(bounds)
        return space

    def to_array(self, state) -> np.ndarray:
        """OMPL state (y) -> (dim,) chart point a."""
        return to_array(state, self.dim) / self.w

    def set_state(self, state, a) -> None:
        """Write the chart point ``a`` into an OMPL state (as y = w a)."""
        set_state(state, np.asarray(a, dtype=float) * self.w)

    def make_state(self, space, a) -> ob.State:
        """A new ``ob.State`` of ``space`` holding the chart point ``a``."""
        st = ob.State(space)
        self.set_state(st, a)
        return st

    def path_to_array(self, path) -> np.ndarray:
        """og.PathGeometric -> (k, dim) chart points of its states."""
        return path_to_array(path) / self.w


#: w = 1: OMPL states are chart points (the wrappers' default)
PLAIN = Chart(1.0, 1.0)
