"""The planar elastic rod of the paper's section 3: the chart R^3, equilibria, the verdict.

A chart point a = (m, f1, f2) is the moment about the plane's normal and the force in the
plane that act at the base, in the base frame (the 3-D chart's (a3, a4, a5); the paper's
co-state p(0) is (f1, f2, m)). The shape q = (x, y, theta) follows from eqs. (1), (6), (8)
(:mod:`rodplan.mechanics.planar_kernel`).

Length: a rod of length L is the unit rod scaled exactly, as the 3-D rod
(:mod:`rodplan.mechanics.rod`): m_unit = L m, f_unit = L^2 f, positions L p_unit, angles
unchanged, energy E_unit / L.

The chart: the abnormal set is the straight rod (u = 0 for all t iff p2(0) = p3(0) = 0, i.e.
m = f2 = 0; the paper's section 3.3). The test is the 3-D one restricted to the plane,
nu(a) = |(u, u')(0)| of the unit rod = |(a1, a3)| L / c (with the length scaling) > CHART_TOL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import checks
from ..errors import IntegrationError, InvalidInputError
from . import planar_kernel as _pk
from .equilibrium_shape import EquilibriumBase
from .rod import ACCURATE_ATOL, ACCURATE_RTOL, CHART_TOL, VERDICT_ATOL, VERDICT_RTOL

DIM = 3
#: names of the chart's coordinates (path.csv columns a1, a2, a3)
COORDS = ("m", "f1", "f2")


def as_planar_points(a, name: str = "a") -> tuple[np.ndarray, bool]:
    """(3,) or (k, 3) array-like -> ((k, 3) float array, was_single). Raises on bad input."""
    return checks.chart_points(a, DIM, name, " (m, f1, f2)")


def pose_matrix(q: np.ndarray) -> np.ndarray:
    """(k, 3) planar poses (x, y, theta) -> (k, 4, 4) homogeneous matrices (rotation about z)."""
    q = np.atleast_2d(q)
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    T = np.zeros((len(q), 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    T[:, 2, 2] = T[:, 3, 3] = 1.0
    T[:, 0, 3], T[:, 1, 3] = q[:, 0], q[:, 1]
    return T


@dataclass(frozen=True)
class PlanarEquilibrium(EquilibriumBase):
    """Everything the chart point ``a`` determines, in the rod's own units.

    Attributes:
        a: (3,) (m, f1, f2) at the base, base frame.
        stable: no conjugate point on (0, length] (planar Jacobi system; no collision test).
        tip: (3,) q(L) = (x, y, theta).
        jacobian: (3, 3) d tip / d a (rows x, y, theta; columns m, f1, f2).
        s: (n,) arclength of the nodes; positions: (n, 2); angles: (n,) tangent angle theta.
        mu: (n, 3) (m, f1, f2) at the cuts, in the local frames.
        curvature: (n,) signed curvature kappa = u = m / c [1 / length].
        energy: 1/2 integral of c kappa^2 ds.
        conjugate_points: arclengths of the conjugate points in (0, length], repeated by
            multiplicity (empty outside the chart, where J is singular for every t).
    """

    angles: np.ndarray
    mu: np.ndarray
    curvature: np.ndarray
    energy: float
    conjugate_points: tuple[float, ...]


class PlanarRod:
    """A planar elastic rod (paper section 3) held at both ends.

    Args:
        stiffness: c > 0, the bending stiffness [force * length^2].
        radius: >= 0 [length]; used for self-collision (0 turns it off).
        length: > 0 [length].
    """

    planar = True
    dim = DIM

    def __init__(self, stiffness: float = 1.0, radius: float = 0.0, length: float = 1.0):
        self.stiffness = checks.number(stiffness, "`stiffness`")
        self.radius = checks.number(radius, "`radius`", strict=False)
        self.length = checks.number(length, "`length`")
        L = self.length
        self._k = 1.0 / self.stiffness
        self._to_unit = np.array([L, L * L, L * L])
        self._nodes: dict[int, np.ndarray] = {}

    def __repr__(self) -> str:
        return (f"PlanarRod(stiffness={self.stiffness:g}, radius={self.radius:g}, "
                f"length={self.length:g})")

    # ---- the chart ----
    def to_unit(self, A: np.ndarray) -> np.ndarray:
        return A * self._to_unit

    def from_unit(self, A: np.ndarray) -> np.ndarray:
        return A / self._to_unit

    def abnormal_distance(self, a):
        """nu(a) = |(u, u')(0)| of the unit rod (module docstring)."""
        A, single = as_planar_points(a)
        U = self.to_unit(A)
        nu = np.hypot(U[:, 0], U[:, 2]) * self._k
        return float(nu[0]) if single else nu

    def in_chart(self, a):
        nu = self.abnormal_distance(a)
        return bool(nu > CHART_TOL) if np.ndim(nu) == 0 else nu > CHART_TOL

    # ---- verdicts ----
    def _run(self, A, rtol, n_nodes: int = 0):
        A, _ = as_planar_points(A)
        k = len(A)
        stable = np.empty(k, dtype=bool)
        s_first = np.empty(k)
        t = self._node_times(max(n_nodes, 1))
        states = np.zeros((k if n_nodes else 0, len(t), _pk.NY))
        st, row = _pk.verdict_batch(A, self._to_unit, self._k, CHART_TOL, rtol, rtol * VERDICT_ATOL
                                    / VERDICT_RTOL, t, stable, s_first, states)
        if st == _pk.NOT_FINITE:
            as_planar_points(A)  # raises, naming the non-finite entry
        if st != _pk.STABLE:
            raise IntegrationError(f"integration failed for a = {A[row].tolist()}")
        s_first *= self.length
        return stable, s_first, states

    def _node_times(self, n: int) -> np.ndarray:
        t = self._nodes.get(n)
        if t is None:
            t = self._nodes.setdefault(n, np.linspace(0.0, 1.0, n))
        return t

    def stability(self, A, rtol: float = VERDICT_RTOL):
        """For (k, 3) points: (stable (k,), first conjugate point s (k,), inf if none)."""
        stable, s_first, _ = self._run(A, rtol)
        return stable, s_first

    def is_stable(self, A):
        """The verdict for a (3,) point (bool) or (k, 3) points (bool array); False outside
        the chart."""
        A_, single = as_planar_points(A)
        stable, _ = self.stability(A_)
        return bool(stable[0]) if single else stable

    # ---- tips ----
    def _accurate(self, a_unit, t_nodes, opts):
        yo = np.empty((len(t_nodes), _pk.NY))
        y_end = np.empty(_pk.NY)
        info = np.zeros(4)
        conj = np.empty(64)
        st = _pk.integrate(a_unit, self._k, ACCURATE_RTOL, ACCURATE_ATOL, opts, t_nodes, yo,
                           y_end, info, conj)
        return st, yo, y_end, info, conj

    def tip(self, A) -> np.ndarray:
        """q(L) = (x, y, theta): (3,) for a (3,) point, (k, 3) for (k, 3) points."""
        A_, single = as_planar_points(A)
        U = self.to_unit(A_)
        out = np.empty((len(A_), 3))
        none = np.empty(0)
        for i, a in enumerate(U):
            st, _, y_end, _, _ = self._accurate(a, none, 0)
            if st == _pk.FAILED:
                raise IntegrationError(f"integration failed for a = {A_[i].tolist()}")
            out[i, :2] = y_end[_pk.I_Q:_pk.I_Q + 2] * self.length
            out[i, 2] = y_end[_pk.I_Q + 2]
        return out[0] if single else out

    def tip_pose(self, A) -> np.ndarray:
        """The tips as (4, 4) / (k, 4, 4) homogeneous matrices in the plane z = 0."""
        q = self.tip(A)
        T = pose_matrix(q)
        return T[0] if q.ndim == 1 else T

    def tip_jacobian(self, A) -> tuple[np.ndarray, np.ndarray]:
        """(tips (k, 3), d tip / d a (k, 3, 3)) at the accurate tolerance."""
        A_, _ = as_planar_points(A)
        tips = np.empty((len(A_), 3))
        D = np.empty((len(A_), 3, 3))
        for i, a in enumerate(A_):
            tips[i], D[i] = self._tip_and_jacobian(a)
        return tips, D

    def _tip_and_jacobian(self, a):
        st, _, y_end, _, _ = self._accurate(self.to_unit(a[None])[0], np.empty(0), 0)
        if st == _pk.FAILED:
            raise IntegrationError(f"integration failed for a = {a.tolist()}")
        return self._tip_from_state(y_end), self._jacobian_from_state(y_end)

    def _tip_from_state(self, y):
        L = self.length
        return np.array([y[_pk.I_Q] * L, y[_pk.I_Q + 1] * L, y[_pk.I_Q + 2]])

    def _jacobian_from_state(self, y):
        """d(x, y, theta)/da from the body Jacobian J (rotation, x, y) of the unit rod."""
        L = self.length
        Jb = y[_pk.I_J:_pk.I_J + 9].reshape(3, 3)
        th = y[_pk.I_Q + 2]
        c, s = np.cos(th), np.sin(th)
        D = np.empty((3, 3))
        D[0] = (c * Jb[1] - s * Jb[2]) * L
        D[1] = (s * Jb[1] + c * Jb[2]) * L
        D[2] = Jb[0]
        return D * self._to_unit[None, :]

    # ---- the whole equilibrium ----
    def equilibrium(self, a, n: int = 101) -> PlanarEquilibrium:
        """The equilibrium for chart point a (3,), with n nodes evenly spaced in s."""
        A, single = as_planar_points(a)
        if not single:
            raise InvalidInputError(f"`a` must have shape (3,), got shape {np.shape(a)}")
        n = int(n)
        if n < 2:
            raise InvalidInputError(f"`n` must be >= 2, got {n}")
        a_phys = A[0].copy()
        u0 = self.to_unit(A)[0]
        in_chart = self.in_chart(a_phys)
        opts = (_pk.OPT_VERDICT | _pk.OPT_FULL | _pk.OPT_LOCATE) if in_chart else 0
        t_nodes = np.linspace(0.0, 1.0, n)
        st, yo, y_end, info, conj = self._accurate(u0, t_nodes, opts)
        if st == _pk.FAILED:
            raise IntegrationError(f"integration failed for a = {a_phys.tolist()}")
        L = self.length
        n_conj = int(info[3])
        mu = yo[:, :3] / self._to_unit
        # energy: 1/2 int c u^2 dt = h - int f1 dt (h = m^2 / 2c + f1 conserved), and
        # int f1 dt = p . (x, y)(1) (the world-frame force is constant); / L for the length
        h = 0.5 * u0[0] ** 2 * self._k + u0[1]
        energy = (h - float(u0[1] * y_end[_pk.I_Q] + u0[2] * y_end[_pk.I_Q + 1])) / L
        return PlanarEquilibrium(
            a=a_phys, stable=bool(st == _pk.STABLE and in_chart), tip=self._tip_from_state(y_end),
            jacobian=self._jacobian_from_state(y_end), s=t_nodes * L,
            positions=yo[:, _pk.I_Q:_pk.I_Q + 2] * L, angles=yo[:, _pk.I_Q + 2].copy(), mu=mu,
            curvature=mu[:, 0] / self.stiffness, energy=float(energy),
            conjugate_points=tuple(float(x) * L for x in conj[: min(n_conj, len(conj))]),
        )

    def equilibria_at(self, tip, count: int = 8, rng=None) -> np.ndarray:
        """Distinct stable equilibria with tip pose ``tip`` = (x, y, theta): (k, 3), k <= count
        (:func:`planar_equilibria_at`)."""
        return planar_equilibria_at(self, tip, count=count, rng=rng)

    def shapes(self, A, n: int, rtol: float = VERDICT_RTOL, screen: bool = True):
        """FREECONF's mechanics for (k, 3) points, in the 3-D rod's format: (stable (k,),
        s_first (k,), tips (k, 4, 4), positions (k, n, 3) in the plane z = 0); tips and
        positions only where stable (identity and zeros elsewhere). ``screen`` is accepted
        for the 3-D rod's interface; the planar verdict has no screening pass."""
        stable, s_first, states = self._run(A, rtol, int(n))
        L = self.length
        k = len(stable)
        pos = np.zeros((k, int(n), 3))
        pos[:, :, :2] = states[:, :, _pk.I_Q:_pk.I_Q + 2] * L
        q = np.zeros((k, 3))
        q[:, :2] = pos[:, -1, :2]
        q[:, 2] = states[:, -1, _pk.I_Q + 2]
        tips = pose_matrix(q)
        return stable, s_first, tips, pos


def _tip_residual(q: np.ndarray, target: np.ndarray) -> np.ndarray:
    r = q - target
    r[..., 2] = np.angle(np.exp(1j * r[..., 2]))  # the angle's difference, wrapped
    return r


def _stable_iterate(rod: PlanarRod, a: np.ndarray) -> bool:
    """Is a Newton iterate usable: stable, and integrable at all (a damped step can leap to
    forces of 1e6 and more, where the integration fails; such a step is refused as an
    unstable one is)."""
    try:
        return bool(rod.is_stable(a))
    except IntegrationError:
        return False


def planar_equilibria_at(rod: PlanarRod, tip, count: int = 8, rng=None, starts: int = 200,
                         max_iter: int = 60, tip_tol: float = 1e-9) -> np.ndarray:
    """Distinct stable equilibria whose tip is ``tip`` = (x, y, theta): a (k, 3) array.

    Damped Newton steps on tip(a) = b with d tip / d a, from stable starts drawn in the box
    |m| <= 2 pi c / L, |f| <= 100 c / L^2; a step is accepted only if the residual falls and
    the new point is stable (a point whose integration fails counts as not stable), so every
    iterate stays in the stable set (as for the 3-D rod's ``equilibria_at``). Solutions closer
    than 1e-6 (relative) are merged.
    """
    target = np.asarray(tip, float).reshape(3)
    rng = np.random.default_rng(rng)
    c, L = rod.stiffness, rod.length
    box = np.array([2 * np.pi * c / L, 100 * c / L**2, 100 * c / L**2])
    A = rng.uniform(-box, box, size=(starts, 3))
    A = A[rod.is_stable(A)]
    found: list[np.ndarray] = []
    for a in A:
        q, D = rod._tip_and_jacobian(a)
        r = _tip_residual(q, target)
        lam = 1e-3
        for _ in range(max_iter):
            if np.linalg.norm(r) < tip_tol:
                break
            H = D.T @ D
            step = -np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), D.T @ r)
            a_new = a + step
            if _stable_iterate(rod, a_new):
                q_new, D_new = rod._tip_and_jacobian(a_new)
                r_new = _tip_residual(q_new, target)
                if np.linalg.norm(r_new) < np.linalg.norm(r):
                    a, q, D, r = a_new, q_new, D_new, r_new
                    lam = max(lam / 10, 1e-12)
                    continue
            lam *= 10
            if lam > 1e8:
                break
        if np.linalg.norm(r) < tip_tol and not any(
                np.linalg.norm(a - b) <= 1e-6 * (1 + np.linalg.norm(b)) for b in found):
            found.append(a)
            if len(found) >= count:
                break
    return np.array(found).reshape(-1, 3)
