"""How densely to sample the centre line, how far to skip neighbours, how much to inflate.

The rod's tube (radius r around the centre line) is approximated by capsules around the chords
between n nodes evenly spaced in s (spacing ds = L / (n - 1)).

Sagitta. Between two nodes a curve whose curvature is at most kappa stays within
kappa ds^2 / 8 of its chord (the sagitta of a circular arc, the extreme case). Choosing n so
that this is at most ``delta`` and giving the capsules the radius ``r + delta`` makes the chain
of capsules contain the tube: a collision of the tube is always found (none is missed that a
finer sampling finds); a reported collision is at most ``delta`` from a real one. delta is
``SAGITTA_REL`` r (5 % of the radius), or ``SAGITTA_ABS`` L when r = 0 (obstacles only).

Curvature bound. |f| and h = 1/2 sum m_i^2 / c_i + f1 are conserved along the rod, and
sum_i c_i u_i^2 = sum_i m_i^2 / c_i = 2 (h - f1) <= 2 (h + |f|); so the bending curvature
kappa = |(u2, u3)| <= sqrt(2 (h + |f|) / min(c2, c3)) everywhere on the rod, from a alone.

Skipped neighbours. Pieces of the tube close along s are close in space whatever the shape:
neighbouring capsules always overlap, and on a straight rod two points dt apart in s are dt
apart in space, so any pair closer than 2 r in s "touches". How far to skip: with curvature
kappa <= 1 / r, Schur's comparison theorem gives |p(s) - p(s')| >= 2 sin(kappa dt / 2) / kappa
for dt = |s - s'| <= pi / kappa. That is > 2 r for every dt in (dt_1, pi / kappa] with
dt_1 = 2 arcsin(kappa r) / kappa <= pi r. So pairs with dt in [pi r, pi / kappa] cannot touch;
pairs with dt < dt_1 always do (they are the geometry, not a collision); real contacts have
dt > pi / kappa >= pi r. The skip distance is therefore ``S_SKIP = pi r``: segments i < j are
tested when every pair of their points is at least pi r apart in s, i.e. j - i >= gap with
gap = ceil(pi r / ds) + 1. Untested pairs are then all closer than pi r + 3 ds in s, and
the node count keeps pi r + 3 ds <= pi / kappa so that none of them can be a contact.

Curvature above 1 / r is the tube folding over itself on the inside of the bend; the checker
reports it as self-collision (it measures the turning angle between chords).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

SAGITTA_REL = 0.05
SAGITTA_ABS = 1e-3
#: the fewest segments a centre line is cut into, and the step in which counts grow
MIN_SEGMENTS = 16
SEGMENT_STEP = 16
#: the most nodes the rule gives (curvature beyond what an elastic rod of radius r can bear)
MAX_NODES = 4097


def sagitta_tolerance(radius: float, length: float) -> float:
    """delta: how far the capsule chain may be from the tube (module docstring)."""
    return SAGITTA_REL * radius if radius > 0 else SAGITTA_ABS * length


def curvature_bound(stiffness, A) -> np.ndarray:
    """Upper bound on the bending curvature along the rod for chart points A (k, 6) (physical
    units, 1 / length), from the conserved h and |f| (module docstring)."""
    c = np.asarray(stiffness, dtype=float)
    A = np.ascontiguousarray(np.atleast_2d(np.asarray(A, dtype=float)))
    out = np.empty(len(A))
    _curvature_rows(A, float(c[0]), float(c[1]), float(c[2]), out)
    return out


@nb.njit(cache=True, nogil=True)
def curvature_of(m1, m2, m3, f1, f2, f3, c1, c2, c3):
    """curvature_bound of one chart point, from plain floats (the planner's one-point checks):
    sqrt(2 (h + |f|) / min(c2, c3)), 0 where negative."""
    h = 0.5 * (m1 * m1 / c1 + m2 * m2 / c2 + m3 * m3 / c3) + f1
    two_e = 2.0 * (h + math.sqrt(f1 * f1 + f2 * f2 + f3 * f3))
    return math.sqrt(max(two_e, 0.0) / min(c2, c3))


@nb.njit(cache=True, nogil=True)
def _curvature_rows(A, c1, c2, c3, out):
    for i in range(A.shape[0]):
        out[i] = curvature_of(A[i, 0], A[i, 1], A[i, 2], A[i, 3], A[i, 4], A[i, 5], c1, c2, c3)


def skip_gap(radius: float, length: float, n: int) -> int:
    """Segments i < j are tested for self-collision when j - i >= skip_gap (module docstring)."""
    ds = length / (n - 1)
    return int(math.ceil(math.pi * radius / ds - 1e-9)) + 1


def nodes_for(kappa: float, radius: float, length: float, delta: float | None = None) -> int:
    """Nodes needed for curvature up to kappa: sagitta <= delta (default sagitta_tolerance)
    and pi r + 3 ds <= pi / kappa.

    Rounded up to 1 + a multiple of SEGMENT_STEP (at least MIN_SEGMENTS segments), at most
    MAX_NODES.
    """
    if delta is None:
        delta = sagitta_tolerance(radius, length)
    return int(_nodes(float(kappa), float(radius), float(length), float(delta)))


def nodes_rows(kappa: np.ndarray, radius: float, length: float, delta: float | None = None,
               fewest: int = 0) -> np.ndarray:
    """:func:`nodes_for` of each of the curvatures kappa (k,), at least ``fewest``, in one
    compiled call (FREECONF's batches give each row its own count)."""
    if delta is None:
        delta = sagitta_tolerance(radius, length)
    k = np.ascontiguousarray(kappa, dtype=float)
    out = np.empty(len(k), dtype=np.int64)
    _nodes_rows(k, float(radius), float(length), float(delta), int(fewest), out)
    return out


@nb.njit(cache=True, nogil=True)
def _nodes(kappa, radius, length, delta):
    """The rule of :func:`nodes_for` (delta given)."""
    ds = length / MIN_SEGMENTS
    if kappa > 0:
        if delta <= 0:
            return MAX_NODES
        ds = min(ds, math.sqrt(8.0 * delta / kappa))
        if radius > 0 and kappa * radius < 1.0:
            ds = min(ds, (math.pi / kappa - math.pi * radius) / 3.0)
    segments = max(MIN_SEGMENTS, math.ceil(length / ds - 1e-9))
    segments = SEGMENT_STEP * math.ceil(segments / SEGMENT_STEP)
    return min(segments + 1, MAX_NODES)


@nb.njit(cache=True, nogil=True)
def _nodes_rows(kappa, radius, length, delta, fewest, out):
    for i in range(kappa.shape[0]):
        out[i] = max(fewest, _nodes(kappa[i], radius, length, delta))
