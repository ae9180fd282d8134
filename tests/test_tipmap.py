"""The map search for equilibria with a tip pose (rodplan.tipmap): refusals, the pose
distance, the scaling to other lengths and stiffnesses, and the answers' tips."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rodplan import InvalidInputError, Rod
from rodplan import tipmap as tm


def test_unreachable_tip_refused_at_once():
    rod = Rod((1.0, 1.0, 1.0), 0.0, 0.5)
    b = np.eye(4)
    b[:3, 3] = [0.3, 0.4, 0.0]  # 0.5 from the base: only the straight rod, outside the chart
    t = time.perf_counter()
    with pytest.raises(tm.UnreachableError, match="not less than the rod's length 0.5"):
        rod.equilibria_at(b)
    assert time.perf_counter() - t < 0.5  # before any map or integration
    assert issubclass(tm.UnreachableError, InvalidInputError)


def test_pose_distance_by_hand():
    b1, b2 = np.eye(4), np.eye(4)
    b2[:3, :3] = Rotation.from_rotvec([0.0, 0.0, 0.3]).as_matrix()
    b2[:3, 3] = [0.0, 0.8, 0.0]
    assert tm.pose_distance(b1, b2, 2.0) == pytest.approx(np.hypot(0.4, 0.3), rel=1e-12)
    assert tm.pose_distance(b2, b2) == 0.0


def test_newton_steps_solve_the_linearised_tip_equation():
    # at a point a with tip T and J(1), the step da = -G^-1 r makes the first-order residual
    # vanish: check it against the residual at a + t da for small t (finite differences)
    rod = Rod()
    a = np.array([2.0, 3.0, -1.0, -20.0, 12.0, 8.0])
    target = rod.tip(a + np.array([0.01, -0.02, 0.01, 0.1, 0.05, -0.1]))
    st, T, J = rod.tip_and_jacobian(a[None], rtol=1e-11)
    da = tm.newton_steps(target, a[None], T, J)[0]
    r0 = tm.body_residual(target, T)[0]
    t = 1e-4
    r1 = tm.body_residual(target, rod.tip(a + t * da)[None])[0]
    assert np.allclose((r1 - r0) / t, -r0, rtol=1e-3, atol=1e-4 * np.abs(r0).max())


def test_scaled_rod_gives_the_scaled_equilibria():
    # c -> k c and L -> lambda L map a -> k (m / lambda, f / lambda^2): the same search on the
    # normalised rod, so the answers scale exactly
    a_unit = np.array([2.0, 3.0, -1.0, -20.0, 12.0, 8.0])
    rod1 = Rod((1.0, 1.0, 1.0), 0.0, 1.0)
    rod2 = Rod((3.0, 3.0, 3.0), 0.0, 0.5)
    a2 = rod2.from_unit(3.0 * a_unit[None])[0]
    E1 = rod1.equilibria_at(rod1.tip(a_unit), count=16)
    E2 = rod2.equilibria_at(rod2.tip(a2), count=16)
    assert len(E1) == len(E2) >= 2
    assert np.allclose(rod2.from_unit(3.0 * E1), E2, rtol=1e-6, atol=1e-8)


def test_det_of_the_tip_jacobian_is_positive_at_every_stable_point():
    """The sign test the Newton iterates use instead of the verdict: det J(t) does not vanish
    on (0, 1] at a stable point (Theorem 7), so det J(1) has the one sign it has near t = 0,
    positive; unstable points (an odd number of conjugate points) have the other sign."""
    rod = Rod((1.0, 0.7, 1.6), 0.0, 1.0)  # unequal stiffness: the claim is not about symmetry
    rng = np.random.default_rng(3)
    box = tm.default_box(rod)
    A = rng.uniform(-box, box, (20000, 6))
    stable = rod.is_stable(A)
    S, U = A[stable], A[~stable][:1000]
    assert len(S) >= 20
    for X, sign in ((S, 1), (U, -1)):
        ok, _, J = rod.tip_and_jacobian(X, rtol=1e-8, verdict=False)
        d = np.linalg.det(J[ok])
        if sign > 0:
            assert ok.all() and np.all(d > 0)
        else:
            assert np.mean(d < 0) > 0.2
