"""The rod: stiffness, radius and length, and the maps a -> equilibrium, verdict, tip pose.

A physical rod of length L is the paper's unit rod, scaled exactly: with s = L t,

    m_unit = L m,   f_unit = L^2 f,   positions = L p_unit,   rotations unchanged,

which leaves equations (24)-(26) unchanged (the stiffness c keeps its value). So a chart point
a = (m, f) of the physical rod is a_unit = (L m, L^2 f) of the unit rod, the body Jacobian is
J = diag(1, 1, 1, L, L, L) J_unit diag(L, L, L, L^2, L^2, L^2), and the energy is E_unit / L.
A weight w per unit length (``weight`` along ``gravity``, expressed in the base frame through
``base_pose``: ``Rod.load``) is the unit rod's w L^3 (df_unit/dt = L^3 df/ds), so shapes depend
on the load only through w L^3 / c (the kernel's docstring, "A rod with weight").

The chart (paper eq. (27)): a is in A iff (a2, a3, a5, a6) != 0. Numerically the test is
``nu(a) > CHART_TOL`` with

    nu(a) = |(u2, u3, u2', u3')(0)| of the unit rod = |(a2 / c2, a3 / c3, a6 / c2, -a5 / c3)|

(u' at the base from eq. (24), the a1 terms dropped): how far the base's curvature and its
derivative are from those of a straight rod, in units of 1 / length. Near the abnormal set one
eigenvalue of W = J P^-1 is of order nu^2 for every t (the axial compliance of a nearly straight
rod); Theorem 7 decides by its sign, which the computation resolves while nu^2 is far above
round-off times the growth of J (about 1e-13 here). CHART_TOL = 1e-5 keeps nu^2 >= 1e-10, a
thousandfold margin; tests/test_abnormal.py shows the verdict does not change as nu falls
from 1e-1 to that tolerance.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import checks
from ..errors import IntegrationError, InvalidInputError
from ..threads import run_rows
from ..tolerances import (
    ACCURATE_ATOL,
    ACCURATE_RTOL,
    CHART_TOL,
    SCREEN_RTOL,
    STRAIN_RTOL,
    TIP_JACOBIAN_RTOL,
    VERDICT_ATOL,
    VERDICT_RTOL,
    pose_atol,
    verdict_atol,
)
from . import _kernel as _k
from .equilibrium_shape import Equilibrium

#: nodes of the quadrature of the weight's potential (Rod._mean_position)
MEAN_NODES = 257

__all__ = ["ACCURATE_ATOL", "ACCURATE_RTOL", "CHART_TOL", "SCREEN_RTOL", "VERDICT_ATOL",
           "VERDICT_RTOL", "Rod"]


def as_chart_points(a, name: str = "a") -> tuple[np.ndarray, bool]:
    """(6,) or (k, 6) array-like -> ((k, 6) float array, was_single). Raises on bad input."""
    return checks.chart_points(a, 6, name)


def points_fast(A, name: str = "a") -> np.ndarray:
    """(6,) or (k, 6) -> (k, 6) float array with the shape checked (finiteness is checked by
    the kernel call that follows; as_chart_points gives the full error message)."""
    arr = A if type(A) is np.ndarray and A.dtype == np.float64 else None
    if arr is None:
        try:
            arr = np.asarray(A, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"`{name}` must be an array of 6 numbers, got {A!r}") from None
    if arr.ndim == 1 and arr.shape[0] == 6:
        return arr.reshape(1, 6)
    if arr.ndim == 2 and arr.shape[1] == 6:
        return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)
    return as_chart_points(A, name)[0]  # raises with the shape


class Rod:
    """A Kirchhoff elastic rod held at both ends (Bretl & McCarthy 2014, section 5).

    Args:
        stiffness: (c1, c2, c3) > 0, torsional and the two bending stiffnesses
            [force * length^2].
        radius: >= 0, the rod's radius [length]; used for self-collision (0 turns it off).
        length: > 0, the rod's length [length].
        weight: >= 0, the rod's weight per unit length [force / length]; 0 (the default) is
            the paper's weightless rod, exactly.
        gravity: the direction of gravity in the world frame (normalised here).
        base_pose: (4, 4) world <- base gripper (None: the identity). With weight the
            verdict and the shapes depend on its rotation; tips, J(1), frames and positions
            stay in the base frame.
    """

    def __init__(self, stiffness: Sequence[float] = (1.0, 1.0, 1.0), radius: float = 0.0,
                 length: float = 1.0, weight: float = 0.0, gravity: Sequence[float] = (0, 0, -1),
                 base_pose=None):
        self.stiffness = checks.stiffness(stiffness, "`stiffness`")
        self.radius = checks.number(radius, "`radius`", strict=False)
        self.length = checks.number(length, "`length`")
        self.weight = checks.number(weight, "`weight`", strict=False)
        self.gravity = checks.direction(gravity, "`gravity`")
        self.base_pose = checks.pose(base_pose, "`base_pose`")
        #: the weight per unit length in the base frame [force / length] (zero if weightless)
        self.load = self.weight * (self.base_pose[:3, :3].T @ self.gravity)
        L = self.length
        # the kernel's parameters: (1/c), and with weight the unit rod's load w L^3 (rod.py's
        # module docstring); a weightless rod passes (1/c) alone, so its path is today's
        self._ci = 1.0 / self.stiffness
        if self.weight > 0.0:
            self._ci = np.concatenate([self._ci, self.load * L**3])
        self._to_unit = np.array([L, L, L, L * L, L * L, L * L])
        self._nodes: dict[int, np.ndarray] = {}

    def __repr__(self) -> str:
        c = ", ".join(f"{x:g}" for x in self.stiffness)
        w = ""
        if self.weight > 0.0:
            g = ", ".join(f"{x:g}" for x in self.gravity)
            w = f", weight={self.weight:g}, gravity=({g})"
            if not np.array_equal(self.base_pose, np.eye(4)):
                w += ", base_pose=..."
        return f"Rod(stiffness=({c}), radius={self.radius:g}, length={self.length:g}{w})"

    @property
    def weightless(self) -> bool:
        return self.weight == 0.0

    @property
    def load_number(self) -> float:
        """w L^3 / max(c): the weight's bending number (0.77 for the 0.5 m steel wire of the
        README); shapes depend on the load only through w L^3 / c."""
        return self.weight * self.length**3 / float(np.max(self.stiffness))

    def weight_wrench(self) -> np.ndarray:
        """(6,) the chart point of the free-hanging rod to first order in the weight: the base
        carries its whole weight, a = (L^2 / 2 e1 x w, L w) with w = ``load`` (base frame),
        the moment and force of the weight of the straight rod about the base (module
        docstring). Zero for a weightless rod."""
        L = self.length
        w = self.load
        return np.concatenate([0.5 * L * L * np.cross([1.0, 0.0, 0.0], w), L * w])

    # ---- the chart ----
    def to_unit(self, A: np.ndarray) -> np.ndarray:
        """Physical chart points (k, 6) -> the unit rod's."""
        return A * self._to_unit

    def from_unit(self, A: np.ndarray) -> np.ndarray:
        return A / self._to_unit

    def _nu2(self, a) -> tuple[np.ndarray, bool]:
        """(nu(a)^2 (k,), was_single), by the kernel's chart test (the only one)."""
        A, single = as_chart_points(a)
        nu2 = np.empty(len(A))
        _k.chart_nu2_batch(self.to_unit(A), self._ci, nu2)
        return nu2, single

    def abnormal_distance(self, a) -> np.ndarray | float:
        """nu(a): distance of a from the abnormal set in unit-rod strain units (module doc)."""
        nu2, single = self._nu2(a)
        nu = np.sqrt(nu2)
        return float(nu[0]) if single else nu

    def in_chart(self, a) -> np.ndarray | bool:
        """Is a in the chart A (eq. (27)), i.e. abnormal_distance(a) > CHART_TOL?"""
        nu2, single = self._nu2(a)
        inside = nu2 > CHART_TOL * CHART_TOL
        return bool(inside[0]) if single else inside

    # ---- verdicts and tips (batched) ----
    def stability(self, A, rtol: float = VERDICT_RTOL) -> tuple[np.ndarray, np.ndarray]:
        """For (k, 6) chart points: (stable bool (k,), first conjugate point s (k,), inf if none).

        Points outside the chart are not stable (their first conjugate point is reported 0).
        The first conjugate point is the end of the integration step it was found in (within
        about 0.02 of the length).
        """
        A = points_fast(A)
        rtol = checks.rtol(rtol, "`rtol`")
        k = len(A)
        status = np.empty(k, np.int64)
        stable = np.empty(k, dtype=bool)
        s_first = np.empty(k)
        run_rows(_k.stability_rows, k, A, self._to_unit, self.length, self._ci, CHART_TOL, rtol,
                 verdict_atol(rtol), SCREEN_RTOL, status, stable, s_first)
        self._raise_for(A, status)
        return stable, s_first

    def _raise_for(self, A: np.ndarray, status: np.ndarray) -> None:
        """Raise for a batch's first row at fault (NOT_FINITE or FAILED, _kernel.first_fault),
        if any."""
        st, row = _k.first_fault(status)
        if st == _k.NOT_FINITE:
            as_chart_points(A)  # raises, naming the non-finite entry
        if st == _k.FAILED:
            raise IntegrationError(f"integration failed for a = {A[row].tolist()}")

    def is_stable(self, A) -> np.ndarray | bool:
        """Theorem 7 for a (6,) point (bool) or (k, 6) points (bool array); no collision test.

        False outside the chart A.
        """
        if isinstance(A, (list, tuple, np.ndarray)) and len(A) == 6 and np.ndim(A) == 1:
            # one point: validated and decided inside the kernel (Python overhead ~2 us)
            try:
                arr = np.asarray(A, dtype=float)
            except (TypeError, ValueError):
                raise InvalidInputError(f"`a` must be an array of 6 numbers, got {A!r}") from None
            r = _k.is_stable_one(arr, self._ci, self._to_unit, CHART_TOL, VERDICT_RTOL,
                                 VERDICT_ATOL, SCREEN_RTOL)
            if r == _k.STABLE or r == _k.UNSTABLE:
                return r == _k.STABLE
            if r == _k.NOT_FINITE:
                as_chart_points(arr)  # raises with the offending entry
            raise IntegrationError(f"integration failed for a = {arr.tolist()}")
        stable, _ = self.stability(A)
        return stable

    def tip(self, A) -> np.ndarray:
        """b = q(L): (4, 4) for a (6,) point, (k, 4, 4) for (k, 6) points (accurate tolerance)."""
        A, single = as_chart_points(A)
        U = self.to_unit(A)
        k = len(A)
        R = np.empty((k, 3, 3))
        p = np.empty((k, 3))
        st = np.empty(k, np.int64)
        run_rows(_k.tip_rows, k, U, self._ci, ACCURATE_RTOL, ACCURATE_ATOL, R, p, st)
        if np.any(st == _k.FAILED):
            i = int(np.argmax(st == _k.FAILED))
            raise IntegrationError(f"integration failed for a = {A[i].tolist()}")
        T = np.zeros((k, 4, 4))
        T[:, :3, :3] = _orthonormalize(R)
        T[:, :3, 3] = p * self.length
        T[:, 3, 3] = 1.0
        return T[0] if single else T

    # ---- the whole equilibrium ----
    def equilibrium(self, a, n: int = 101, rtol: float = ACCURATE_RTOL) -> Equilibrium:
        """The equilibrium for chart point a, with ``n`` nodes evenly spaced in s."""
        rtol = checks.rtol(rtol, "`rtol`")
        A, single = as_chart_points(a)
        if not single:
            raise InvalidInputError(f"`a` must have shape (6,), got shape {np.shape(a)}")
        n = self._node_count(n)
        a_phys = A[0].copy()
        u0 = self.to_unit(A)[0]
        t_nodes = np.linspace(0.0, 1.0, n)
        y_out = np.empty((n, _k.NY))
        y_end = np.empty(_k.NY)
        info = np.zeros(4)
        conj = np.empty(64)
        in_chart = self.in_chart(a_phys)
        # on the abnormal set J(t) is singular for every t: the shape, but no verdict
        opts = _k.OPT_POSE | (_k.OPT_VERDICT | _k.OPT_FULL | _k.OPT_LOCATE if in_chart else 0)
        st = _k.integrate(u0, self._ci, rtol, pose_atol(rtol), opts, t_nodes, 0, _k.NY, y_end,
                          y_out, info, conj)
        if st == _k.FAILED:
            raise IntegrationError(f"integration failed for a = {a_phys.tolist()}")
        L = self.length
        n_conj = int(info[3])
        conj_s = tuple(float(x) * L for x in conj[: min(n_conj, len(conj))])
        stable = bool(st == _k.STABLE and in_chart)
        frames = np.zeros((n, 4, 4))
        frames[:, :3, :3] = _orthonormalize(y_out[:, _k.I_R:_k.I_R + 9].reshape(n, 3, 3))
        frames[:, :3, 3] = y_out[:, _k.I_P:_k.I_P + 3] * L
        frames[:, 3, 3] = 1.0
        tip = np.eye(4)
        tip[:3, :3] = _orthonormalize(y_end[_k.I_R:_k.I_R + 9].reshape(1, 3, 3))[0]
        tip[:3, 3] = y_end[_k.I_P:_k.I_P + 3] * L
        mu_unit = y_out[:, :6]
        mu = mu_unit / self._to_unit
        ci = self._ci[:3]
        strain = mu_unit[:, :3] * ci / L
        J = np.empty((6, 6))
        _k.jacobian_to_physical(y_end, L, J)
        # energy: 1/2 int c.u^2 dt = h - int f1 dt, and int f1 dt = f_world . p(1) because
        # the force in the world frame is constant (eq. (24)) and p' = R e1 (eq. (25)).
        h = 0.5 * np.sum(u0[:3] ** 2 * ci) + u0[3]
        p1 = y_end[_k.I_P:_k.I_P + 3]
        potential = 0.0
        if self.weightless:
            energy = (h - float(u0[3:] @ p1)) / L
        else:
            # with the load w (unit rod, base frame): F' = -w and h(mu) + w.p is constant
            # (_kernel's docstring), so 1/2 int c.u^2 dt = h(0) - F(1).p(1) - 2 int w.p dt with
            # F(1) = f(0) - w; the weight's potential is -int w.p dt (base at height 0).
            w = self._ci[3:]
            wp = float(w @ self._mean_position(u0, rtol))
            energy = (h - float((u0[3:] - w) @ p1) - 2.0 * wp) / L
            potential = -wp / L
        return Equilibrium(
            a=a_phys, stable=stable, tip=tip, jacobian=J, s=t_nodes * L, positions=frames[:, :3, 3],
            frames=frames, mu=mu, strain=strain, energy=float(energy), conjugate_points=conj_s,
            potential=float(potential),
        )

    def _mean_position(self, u0: np.ndarray, rtol: float) -> np.ndarray:
        """int_0^1 p dt of the unit rod for unit chart point u0: Simpson's rule on the dense
        output at MEAN_NODES nodes (error ~ 1e-12 for the shapes of the paper's box)."""
        from scipy.integrate import simpson

        t = np.linspace(0.0, 1.0, MEAN_NODES)
        out = np.empty((MEAN_NODES, 3))
        y_end, info = np.empty(_k.NY), np.zeros(4)
        _k.integrate(u0, self._ci, rtol, pose_atol(rtol), _k.OPT_POSE, t, _k.I_P, _k.I_P + 3,
                     y_end, out, info, np.empty(0))
        return simpson(out, x=t, axis=0)

    def tip_and_jacobian(self, A, rtol: float = TIP_JACOBIAN_RTOL, verdict: bool = True):
        """Verdict, tip b and body Jacobian J(1) for (k, 6) points in one pass (no nodes).

        Returns (ok (k,), tips (k, 4, 4), J (k, 6, 6)); tips and J are NaN where not ok.
        For Newton's method on tip(a) = b and the B-connection of paper section 5.5.

        verdict True: ok means stable (Theorem 7 at ``rtol``, after the screening pass); an
        integration failure or a non-finite point raises. verdict False: no stability verdict
        (the conjugate-point count is most of the cost; for the continuation's iterates, which
        decide stability only where they stop): ok means in the chart and integrated, False
        also where the integration failed or a is not finite (no error), and the tips'
        rotation blocks are as integrated (orthonormal to about ``rtol``), not projected onto
        SO(3).
        """
        A = as_chart_points(A)[0] if verdict else points_fast(A)
        rtol = checks.rtol(rtol, "`rtol`")
        k = len(A)
        T = np.empty((k, 4, 4))
        J = np.empty((k, 6, 6))
        st = np.empty(k, np.int64)
        run_rows(_k.tip_jacobian_rows, k, A, self._to_unit, self.length, self._ci, CHART_TOL,
                 rtol, pose_atol(rtol), SCREEN_RTOL, verdict, T, J, st)
        ok = st == _k.STABLE
        if verdict:
            if np.any(st == _k.FAILED):
                i = int(np.argmax(st == _k.FAILED))
                raise IntegrationError(f"integration failed for a = {A[i].tolist()}")
            if np.any(ok):
                T[ok, :3, :3] = _orthonormalize(T[ok, :3, :3])
        return ok, T, J

    def strains(self, A, n: int, rtol: float = STRAIN_RTOL) -> np.ndarray:
        """Strains u = (m1/c1, m2/c2, m3/c3) at n nodes evenly spaced on [0, L]: (n, 3) for a
        (6,) point, (k, n, 3) for (k, 6) points.

        Eq. (24) for mu alone (no pose, no verdict), the dense output at the nodes: the
        strains of ``Rod.equilibrium(a, n).strain``, several times faster.
        """
        m, single = self._at_nodes(A, n, rtol, pose_atol(rtol), 0, 0)
        out = m / self.stiffness / self.length
        return out[0] if single else out

    def centre_lines(self, A, n: int, rtol: float = VERDICT_RTOL) -> np.ndarray:
        """(k, n, 3) centre lines of chart points A (k, 6) at n nodes evenly spaced in s, in the
        base frame: eq. (25) without the verdict (``Rod.shapes`` gives them with it, at the
        same default rtol).
        """
        p, _ = self._at_nodes(A, n, rtol, verdict_atol(rtol), _k.OPT_POSE, _k.I_P)
        return p * self.length

    def _at_nodes(self, A, n, rtol: float, atol: float, opts: int, lo: int):
        """State components lo..lo+2 of the unit rod at n nodes evenly spaced in t, for chart
        points A, without the verdict: ((k, n, 3), was_single)."""
        A, single = as_chart_points(A)
        n = self._node_count(n)
        t = np.linspace(0.0, 1.0, n)
        out = np.empty((len(A), n, 3))
        y_end, info, conj = np.empty(_k.NY), np.zeros(4), np.empty(0)
        for i, u in enumerate(self.to_unit(A)):
            if _k.integrate(u, self._ci, rtol, atol, opts, t, lo, lo + 3, y_end, out[i], info,
                            conj) == _k.FAILED:
                raise IntegrationError(f"integration failed for a = {A[i].tolist()}")
        return out, single

    @staticmethod
    def _node_count(n) -> int:
        n = int(n)
        if n < 2:
            raise InvalidInputError(f"`n` must be >= 2, got {n}")
        return n

    def equilibria_at(self, tip, count: int = 8, rng=None) -> np.ndarray:
        """Distinct stable equilibria whose tip pose is ``tip`` (4, 4): a (k, 6) array, k <= count,
        sorted by elastic energy. Newton's method on tip(a) = b with J(1) from the map of the
        tip map's fibres (:mod:`rodplan.tipmap`); with ``rng`` also from random starts. A tip
        out of reach raises ``rodplan.tipmap.UnreachableError`` (an InvalidInputError)."""
        from ..tipmap import equilibria_at

        return equilibria_at(self, tip, count=count, rng=rng)

    def from_wrench(self, torque, force, sensor_pose=None) -> np.ndarray:
        """The chart point a (6,) from what a force/torque sensor at the base gripper reads:
        the moment (about the sensor's origin) and force the rod exerts on the gripper, in the
        sensor's frame, the sensor at ``sensor_pose`` (4, 4) in the base frame (None: the base
        frame): a = (R m_S + p x (R f_S), R f_S) (``rodplan.taskspace.wrench_to_chart``)."""
        from ..taskspace import wrench_to_chart

        return wrench_to_chart(torque, force, sensor_pose)

    def fit_shape(self, points, max_rms: float | None = None):
        """Fit a chart point to centre-line points (k, 3) in the base frame, from the base to
        the tip (``rodplan.shapefit.fit_shape``): an object with ``.a`` and ``.rms``."""
        from ..shapefit import fit_shape

        return fit_shape(self, points, max_rms=max_rms)

    def shapes(self, A, n: int, rtol: float = VERDICT_RTOL, screen: bool = True,
               line_test=None):
        """FREECONF's mechanics in one pass for (k, 6) points: verdict, tips, centre lines.

        ``screen=False`` skips the loose screening pass of the verdict (module _kernel): the
        verdicts are the same, decided by the full count alone, which is faster where most
        points are stable (along a motion between two valid states) and slower where most are
        not (uniform samples of the box).

        Returns (stable (k,), s_first (k,), tips (k, 4, 4), positions (k, n, 3)); tips and
        positions are filled only for stable points (identity and zeros elsewhere); s_first is
        0 outside the chart.

        ``line_test``: None, or ``(rows, args)``: a compiled rows function that takes
        ``_kernel.shapes_rows``' arguments, then ``args``, then a bool array (k,) it fills
        with a test of the stable rows' centre lines (``RodCollision.self_rows``: the
        self-collision test), so that the batch goes to the threads once; its flags are then
        returned as a fifth value.
        """
        A = points_fast(A)
        rtol = checks.rtol(rtol, "`rtol`")
        n = int(n)
        t_nodes = self._nodes.get(n)
        if t_nodes is None:
            t_nodes = self._nodes.setdefault(n, np.linspace(0.0, 1.0, n))
        k = len(A)
        status = np.empty(k, np.int64)
        stable = np.empty(k, dtype=bool)
        s_first = np.empty(k)
        tips = np.empty((k, 4, 4))
        pos = np.zeros((k, n, 3))
        args = (A, self._to_unit, self.length, self._ci, CHART_TOL, rtol, verdict_atol(rtol),
                SCREEN_RTOL if screen else 0.0, t_nodes, status, stable, s_first, tips, pos)
        if line_test is None:
            run_rows(_k.shapes_rows, k, *args)
        else:
            rows, extra = line_test
            hit = np.zeros(k, dtype=bool)
            run_rows(rows, k, *args, *extra, hit)
        self._raise_for(A, status)
        if line_test is None:
            return stable, s_first, tips, pos
        return stable, s_first, tips, pos, hit


def _orthonormalize(R: np.ndarray) -> np.ndarray:
    """Nearest rotations (polar decomposition) to (k, 3, 3) matrices integrated in R^9."""
    U, _, Vt = np.linalg.svd(R)
    out = U @ Vt
    neg = np.linalg.det(out) < 0
    if np.any(neg):
        U[neg, :, -1] *= -1
        out = U @ Vt
    return out
