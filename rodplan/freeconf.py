"""FREECONF (paper Fig. 6): is the chart point a a valid configuration?

a is valid when it is in the chart A, stable (Theorem 7), and the rod touches neither itself
nor any obstacle. The tests run cheapest first and stop at the first failure:

1. the chart (a few flops),
2. stability and the shape, in one integration pass (``Rod.shapes``),
3. with a strain limit (``rodplan.taskspace.StrainLimit``), the surface strain at the nodes,
4. the collision checker on the centre line (``rodplan.collision.RodCollision``: obstacle
   pre-filter, self-collision, FCL narrow phase).

The reason says which test failed, for diagnostics and ``rodplan check``:
``outside the chart: ...``, ``unstable at t = ...``, ``bending strain ...``, ``self-collision
between s = ... and s = ...``, ``hits obstacle k (type) at s = ...``.

The number of nodes handed to the checker follows the curvature: |f| and
h = 1/2 sum m_i^2 / c_i + f1 are conserved, which bounds the curvature along the rod by a alone
(``collision.curvature_bound``); the checker says how many nodes that curvature needs
(``collision.nodes_for``, see ``rodplan.collision.sampling``). Each point gets its own
count, also in a batch, so its verdict does not depend on the points checked with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .collision.sampling import curvature_bound, curvature_of
from .errors import InvalidInputError
from .mechanics import Rod
from .mechanics.rod import as_chart_points, points_fast
from .tolerances import CHART_TOL


@dataclass(frozen=True)
class FreeConfResult:
    """ok: valid or not; tip: b = q(L) in the base frame (None unless stable); reason: why not."""

    ok: bool
    tip: np.ndarray | None
    reason: str


def collision_result(collision, pos: np.ndarray, tip: np.ndarray) -> FreeConfResult:
    """FREECONF's last test for one stable point with centre line ``pos`` and tip ``tip``: the
    collision checker's reason, or valid (no checker: valid)."""
    if collision is not None:
        why = collision.explain(pos)
        if why is not None:
            return FreeConfResult(False, tip, why)
    return FreeConfResult(True, tip, "valid")


def without_collisions(collision, ok: np.ndarray, pos: np.ndarray,
                       self_hit: np.ndarray | None = None) -> np.ndarray:
    """ok with the rows whose centre line ``pos`` collides turned False (in place; the checker
    runs on the rows still ok only; no checker: ok unchanged). FREECONF's last test, for the
    3-D and the planar rod. ``self_hit``: the rows' self-collision flags if the shapes kernel
    computed them (``RodCollision.self_rows``); then only obstacles are tested here."""
    if collision is not None and ok.any():
        idx = np.flatnonzero(ok)
        if self_hit is None:
            ok[idx] = ~collision.collides_batch(pos[idx])
        else:
            ok[idx] = ~collision.collides_batch(pos[idx], self_hit=self_hit[idx])
    return ok


class ValidityTest:
    """What FREECONF's classes share: ``is_valid(a)`` from ``check_batch``."""

    def is_valid(self, a) -> bool:
        ok, _ = self.check_batch(np.asarray(a, dtype=float)[None, :])
        return bool(ok[0])


class FreeConf(ValidityTest):
    """The validity test of a chart point, with the rod's collision geometry.

    Args:
        rod: the rod.
        collision: a collision checker for centre lines (``rodplan.collision.RodCollision``),
            or None for none (stability only).
        n_nodes: the fewest nodes along the centre line handed to the collision checker; None
            takes the checker's ``n_nodes``. If the checker has ``nodes_for(kappa)``, more are
            used where the curvature bound of the points asks for them.
        strain: a ``rodplan.taskspace.StrainLimit`` or None (then at least its STRAIN_NODES).
    """

    def __init__(self, rod: Rod, collision=None, n_nodes: int | None = None, strain=None):
        self.rod = rod
        self.collision = collision
        self.strain = strain
        if n_nodes is None:
            n_nodes = collision.n_nodes if collision is not None else 2
        if strain is not None:  # rodplan.taskspace.StrainLimit: checked at the nodes
            from .taskspace import STRAIN_NODES

            n_nodes = max(n_nodes, STRAIN_NODES)
        self.n_nodes = int(n_nodes)
        self._c = tuple(float(x) for x in rod.stiffness)

    def nodes_for(self, A: np.ndarray) -> int:
        """Nodes for the chart points A (k, 6): enough for the largest curvature bound
        (``check_batch`` takes each row's own, :meth:`nodes_rows`)."""
        if self.collision is None or not hasattr(self.collision, "nodes_for"):
            return self.n_nodes
        if len(A) == 1:  # the planner's case: plain floats are several times faster here
            kappa = curvature_of(*A[0].tolist(), *self._c)
        else:
            kappa = float(np.max(curvature_bound(self.rod.stiffness, A), initial=0.0))
        return max(self.n_nodes, self.collision.nodes_for(kappa))

    def _shape(self, A, screen: bool = True):
        return self.rod.shapes(A, self.nodes_for(A), screen=screen)

    def check(self, a) -> FreeConfResult:
        """FREECONF(a) -> (ok, tip, reason) for one chart point."""
        A, single = as_chart_points(a)
        if not single:
            raise InvalidInputError("`a` must be one chart point (6,); use check_batch for several")
        if not self.rod.in_chart(A[0]):
            nu = self.rod.abnormal_distance(A[0])
            return FreeConfResult(
                False, None,
                f"outside the chart: |(u2, u3, u2', u3')(0)| = {nu:.3g} <= {CHART_TOL:g} "
                "(a nearly straight rod, abnormal set of eq. (27))",
            )
        stable, s_first, tips, pos = self._shape(A)
        if not stable[0]:
            t = s_first[0] / self.rod.length
            return FreeConfResult(
                False, None, f"unstable at t = {t:.4g} (conjugate point, Theorem 7)"
            )
        if self.strain is not None:
            why = self.strain.explain(A[0], pos[0], self.rod.length)
            if why is not None:
                return FreeConfResult(False, tips[0], why)
        return collision_result(self.collision, pos[0], tips[0])

    def check_batch(self, A, screen: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Valid flags (k,) and tips (k, 4, 4) (zeros where unstable) for (k, 6) points.

        ``screen=False`` for points that are expected to be valid (a motion between valid
        states): the verdict skips its screening pass (``Rod.shapes``).
        """
        A = points_fast(A)  # the shape here, finiteness in the kernel call (named there)
        n = self.nodes_rows(A)
        if len(A) < 2 or np.all(n == n[0]):
            return self._check_rows(A, int(n[0]) if len(A) else self.n_nodes, screen)
        # each row with its own node count, so that a verdict does not depend on the rows
        # checked with it (a state within the sagitta tolerance of a contact can be valid
        # with 33 nodes and not with 49)
        ok = np.zeros(len(A), dtype=bool)
        tips = np.zeros((len(A), 4, 4))
        for nodes in np.unique(n):
            idx = np.flatnonzero(n == nodes)
            ok[idx], tips[idx] = self._check_rows(A[idx], int(nodes), screen)
        return ok, tips

    def nodes_rows(self, A: np.ndarray) -> np.ndarray:
        """Nodes for each of the chart points A (k, 6): :meth:`nodes_for` row by row."""
        if self.collision is None or not hasattr(self.collision, "nodes_for") or len(A) < 2:
            return np.full(len(A), self.nodes_for(A))
        kappa = curvature_bound(self.rod.stiffness, A)
        if hasattr(self.collision, "nodes_rows"):  # RodCollision: one compiled call
            return np.maximum(self.collision.nodes_rows(kappa), self.n_nodes)
        return np.array([max(self.n_nodes, self.collision.nodes_for(k)) for k in kappa.tolist()])

    def _check_rows(self, A: np.ndarray, nodes: int, screen: bool):
        # the chart test, then the verdict (the cheapest tests first) and, where the checker
        # has one to fuse, the self-collision test of the stable rows, in one kernel call
        fused = getattr(self.collision, "self_rows", None)
        line_test = fused(nodes) if fused is not None else None
        self_hit = None
        if line_test is None:
            ok, _, tips, pos = self.rod.shapes(A, nodes, screen=screen)
        else:
            ok, _, tips, pos, self_hit = self.rod.shapes(A, nodes, screen=screen,
                                                         line_test=line_test)
        if self.strain is not None and ok.any():
            idx = np.flatnonzero(ok)
            ok[idx] = ~self.strain.exceeds(A[idx], pos[idx])
        return without_collisions(self.collision, ok, pos, self_hit), tips

    def clearance(self, a):
        """The rod's clearance at a stable chart point (``rodplan.collision.Clearance``: to the
        nearest obstacle and to itself), or None if a is outside the chart or unstable, or
        there is no collision checker."""
        A, single = as_chart_points(a)
        if not single:
            raise InvalidInputError("`a` must be one chart point (6,)")
        if self.collision is None or not self.rod.in_chart(A[0]):
            return None
        stable, _, _, pos = self._shape(A)
        if not stable[0]:
            return None
        return self.collision.clearance(pos[0])
