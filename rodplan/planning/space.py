"""The planning space: the chart A as a 6-D RealVectorStateSpace bounded by the sampling box.

A state is a chart point a = (m1, m2, m3, f1, f2, f3) in the rod's own units; the box is
|a1|, |a2|, |a3| <= moment_max and |a4|, |a5|, |a6| <= force_max (paper section 6.1). The
distance is OMPL's Euclidean one, the paper's distance in A (section 6.2).
"""

from __future__ import annotations

import numpy as np

from ..tolerances import box_half_widths as box_half_widths
from ._ompl import ob

DIM = 6


def make_space(moment_max: float, force_max: float) -> ob.RealVectorStateSpace:
    """A 6-D RealVectorStateSpace with bounds [-h, h] per coordinate."""
    h = box_half_widths(moment_max, force_max)
    space = ob.RealVectorStateSpace(DIM)
    bounds = ob.RealVectorBounds(DIM)
    for i in range(DIM):
        bounds.setLow(i, -float(h[i]))
        bounds.setHigh(i, float(h[i]))
    space.setBounds(bounds)
    return space


def to_array(state) -> np.ndarray:
    """OMPL RealVector state (or a ``State`` wrapper's content) -> (6,) array."""
    return np.array([state[0], state[1], state[2], state[3], state[4], state[5]])


def set_state(state, a) -> None:
    """Write the 6 numbers of ``a`` into an OMPL RealVector state."""
    for i in range(DIM):
        state[i] = float(a[i])


def make_state(space, a) -> ob.State:
    """A new ``ob.State`` of ``space`` holding ``a``."""
    st = ob.State(space)
    set_state(st, a)
    return st


def path_to_array(path) -> np.ndarray:
    """og.PathGeometric -> (k, 6) array of its states."""
    return np.array([to_array(path.getState(i)) for i in range(path.getStateCount())])
