"""The planning space: the chart A as a RealVectorStateSpace bounded by the sampling box.

A state is a chart point a = (m1, m2, m3, f1, f2, f3) in the rod's own units; the box is
|a1|, |a2|, |a3| <= moment_max and |a4|, |a5|, |a6| <= force_max (paper section 6.1). The
distance is OMPL's Euclidean one, the paper's distance in A (section 6.2). The planar rod's
chart (m, f1, f2) is a 3-D space of the same kind (``make_box_space`` with its half widths);
the functions below take the dimension from the space or the array.
"""

from __future__ import annotations

import numpy as np

from ._ompl import ob

DIM = 6


def box_half_widths(moment_max: float, force_max: float) -> np.ndarray:
    """(6,) half widths of the sampling box."""
    return np.array([moment_max] * 3 + [force_max] * 3, dtype=float)


def make_space(moment_max: float, force_max: float) -> ob.RealVectorStateSpace:
    """A 6-D RealVectorStateSpace with bounds [-h, h] per coordinate."""
    return make_box_space(box_half_widths(moment_max, force_max))


def make_box_space(h) -> ob.RealVectorStateSpace:
    """A RealVectorStateSpace of dimension len(h) with bounds [-h_i, h_i]."""
    h = np.asarray(h, dtype=float)
    space = ob.RealVectorStateSpace(len(h))
    bounds = ob.RealVectorBounds(len(h))
    for i in range(len(h)):
        bounds.setLow(i, -float(h[i]))
        bounds.setHigh(i, float(h[i]))
    space.setBounds(bounds)
    return space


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
