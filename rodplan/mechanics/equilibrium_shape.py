"""The equilibrium shape of the rod for one chart point a: the Equilibrium record."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EquilibriumBase:
    """The fields the 3-D and the planar rod's equilibria share, in this order (each class
    documents them in its own coordinates); subclasses add theirs, ending with ``energy`` and
    ``conjugate_points``."""

    a: np.ndarray
    stable: bool
    tip: np.ndarray
    jacobian: np.ndarray
    s: np.ndarray
    positions: np.ndarray

    @property
    def first_conjugate_point(self) -> float | None:
        """Arclength of the first conjugate point, None if there is none in (0, length]."""
        return self.conjugate_points[0] if self.conjugate_points else None


@dataclass(frozen=True)
class Equilibrium(EquilibriumBase):
    """Everything the chart point ``a`` determines, in the rod's own units.

    Attributes:
        a: (6,) base moment and force (m1, m2, m3, f1, f2, f3) in the base frame.
        stable: Theorem 7 only (no collision): det J(t) != 0 on (0, 1].
        tip: (4, 4) b = q(L), the tip pose in the base frame.
        jacobian: (6, 6) J(1): column j = vee(b^-1 db/da_j), rows (rot x, y, z, trans x, y, z).
        s: (n,) arclength of the nodes, 0 to length.
        positions: (n, 3) centre line at the nodes.
        frames: (n, 4, 4) q(s) at the nodes.
        mu: (n, 6) moment and force at the cuts, in the local frames.
        strain: (n, 3) u = (u1, u2, u3), twist and bending strains [1 / length].
        energy: 1/2 integral of c . u^2 ds (the elastic energy).
        conjugate_points: arclengths s in (0, length] of the conjugate points, counted with
            their multiplicity (a point of multiplicity 2 appears twice), each located to
            about 1e-7 of the length; points closer together than one integration step are
            all reported at the first one's place (the paper's trap (0, 0, 0, -60, 1, 0):
            0.8110853 and 0.8111135, reported as 0.8110853 twice). Empty outside the chart
            (there J(t) is singular for every t and Theorem 7 does not apply; stable is False).
        potential: the weight's potential energy -integral of w . x(s) ds (w the load per unit
            length, x(s) the centre line in the base frame: zero at the base's height); 0 for
            a weightless rod. The total energy is ``energy + potential``.
    """

    frames: np.ndarray
    mu: np.ndarray
    strain: np.ndarray
    energy: float
    conjugate_points: tuple[float, ...]
    potential: float = 0.0
