"""A- and B-connection (paper section 5.5) against their definitions and Lemma 6."""

import numpy as np
import pytest

import rodplan
from rodplan.connect import a_connected, b_connect, b_line, distance_b, newton_tip
from rodplan.freeconf import FreeConf
from rodplan.lie import body_residual, se3_inverse, vee6

A0 = np.array([0.5, 1.0, -0.8, 8.0, 3.0, -2.0])
HOP = np.array([0.2, -0.1, 0.1, 1.0, -0.5, 0.3])


@pytest.fixture(scope="module")
def rod():
    return rodplan.Rod()


def test_body_velocity_of_beta_is_not_constant():
    """beta^-1 beta' = (w theta, exp(-s w^ theta) v), checked by central differences."""
    rng = np.random.default_rng(3)
    from rodplan.lie import pose_from_position_quaternion

    q0, q1 = rng.normal(size=4), rng.normal(size=4)
    b0 = pose_from_position_quaternion(rng.normal(size=3), q0 / np.linalg.norm(q0))
    b1 = pose_from_position_quaternion(rng.normal(size=3), q1 / np.linalg.norm(q1))
    w, theta, v, beta, xi = b_line(b0, b1)
    assert np.allclose(beta(0.0), b0) and np.allclose(beta(1.0), b1, atol=1e-12)
    h = 1e-6
    for s in (0.0, 0.3, 0.8):
        num = vee6(se3_inverse(beta(s)) @ (beta(s + h) - beta(s - h)) / (2 * h))
        assert np.allclose(num, xi(s), atol=1e-7)
    # and it differs from the constant (w theta, v) of eq. (37) as written
    assert np.linalg.norm(xi(0.8) - np.concatenate([w * theta, v])) > 1e-3


def test_short_hop_is_a_and_b_connected(rod):
    a1 = A0 + HOP
    assert rod.is_stable(A0) and rod.is_stable(a1)
    r = b_connect(rod, A0, a1)
    assert r.connected, r.reason
    assert r.s[0] == 0.0 and r.s[-1] == pytest.approx(1.0)
    # tip(alpha(s)) = beta(s) along the way, and beta is the straight line in B
    _, _, _, beta, _ = b_line(rod.tip(A0), rod.tip(a1))
    T = rod.tip(r.alpha)
    for k, s in enumerate(r.s):
        assert np.abs(T[k] - r.beta[k]).max() < 1e-8
        assert np.abs(r.beta[k] - beta(s)).max() < 1e-8
    assert a_connected(FreeConf(rod).check_batch, A0, a1, 0.05)


def test_two_equilibria_with_one_tip_are_not_b_connected(rod):
    """Lemma 6: B-connected and distinct implies different tips; here the tips are equal."""
    b = rod.tip(A0)
    rng = np.random.default_rng(0)
    other = None
    for _ in range(300):
        a = A0 + rng.normal(scale=[3, 3, 3, 30, 30, 30])
        for _ in range(30):  # Newton through unstable iterates too (global search)
            eq = rod.equilibrium(a, n=2)
            r = body_residual(b, eq.tip)
            if np.linalg.norm(r) < 1e-11:
                break
            step = np.linalg.lstsq(eq.jacobian, r, rcond=None)[0]
            a = a - step * min(1.0, 20.0 / np.linalg.norm(step))  # damped
            if np.abs(a).max() > 500:
                break
        if (np.linalg.norm(r) < 1e-11 and rod.is_stable(a) and np.linalg.norm(a - A0) > 1e-3):
            a, conv, stable, _, _ = newton_tip(rod, a, b)
            assert conv and stable
            other = a
            break
    assert other is not None, "no second equilibrium with the same tip found"
    assert np.abs(rod.tip(other) - b).max() < 1e-8
    r = b_connect(rod, A0, other)
    assert not r.connected
    # the straight line in B is the constant beta: alpha never moves
    assert np.abs(r.alpha - A0).max() < 1e-8
    assert distance_b(rod.tip(A0), rod.tip(other)) < 1e-8


def test_b_connect_rejects_unstable_endpoints(rod):
    with pytest.raises(rodplan.InvalidInputError, match="a_goal"):
        b_connect(rod, A0, np.array([0, 0, 0, -60, 1, 0.0]))


def test_tipmap_matches_tip_and_jacobian():
    from rodplan.connect import TipMap

    rod = rodplan.Rod((1.0, 1.3, 0.8), length=0.7)  # the physical scaling too
    a = np.array([0.5, 1.0, -0.8, 8.0, 3.0, -2.0])
    stable, T, J = rod.tip_and_jacobian(a[None, :], rtol=1e-11)
    assert stable[0]
    Tm, Jm = TipMap(rod, 1e-9)(a)
    assert np.abs(Tm - T[0]).max() < 1e-8
    assert np.abs(Jm - J[0]).max() < 1e-7 * np.abs(J[0]).max()
    assert TipMap(rod, 1e-9)(np.array([1.0, 0, 0, 5.0, 0, 0])) is None  # abnormal: no chart


@pytest.fixture(scope="module")
def pairs(rod):
    from rodplan.experiments import Box, sample_valid

    return sample_valid(FreeConf(rod), Box(), 60, np.random.default_rng(2)).reshape(-1, 2, 6)


def test_experiment_options_give_the_default_verdicts(rod, pairs):
    """The connection experiment's looser continuation (B_OPTIONS) decides as the defaults."""
    from rodplan.experiments import B_OPTIONS

    full = [b_connect(rod, a, b) for a, b in pairs]
    fast = [b_connect(rod, a, b, **B_OPTIONS) for a, b in pairs]
    assert [r.connected for r in full] == [r.connected for r in fast]
    assert 0 < sum(r.connected for r in full) < len(pairs)  # both outcomes occur


def test_dense_check_between_the_continuation_points(rod):
    """A chart region the path crosses between two continuation points: the accepted points
    alone miss it, the dense test at the resolution does not."""
    a1 = A0 + 4 * HOP
    free = b_connect(rod, A0, a1, **{"tol": 1e-6, "rtol": 1e-7})
    assert free.connected
    gaps = np.linalg.norm(np.diff(free.alpha, axis=0), axis=1)
    k = int(np.argmax(gaps))
    assert gaps[k] > 0.2
    _, _, _, beta, _ = b_line(rod.tip(A0), rod.tip(a1))
    centre, conv, _, _, _ = newton_tip(rod, 0.5 * (free.alpha[k] + free.alpha[k + 1]),
                                       beta(0.5 * (free.s[k] + free.s[k + 1])))
    assert conv  # a point of alpha halfway through the gap
    radius = 0.1 * gaps[k]  # far from both points of the gap

    def outside(A):
        return np.linalg.norm(np.atleast_2d(A) - centre, axis=1) > radius, None

    assert np.all(outside(free.alpha)[0])
    hit = b_connect(rod, A0, a1, tol=1e-6, rtol=1e-7, check_batch=outside, resolution=0.01)
    assert not hit.connected and "invalid between" in hit.reason
    assert len(hit.s) <= k + 1  # the points end before the failing gap
    ok = b_connect(rod, A0, a1, tol=1e-6, rtol=1e-7, check_batch=lambda A: (
        np.ones(len(np.atleast_2d(A)), bool), None), resolution=0.01)
    assert ok.connected


def test_newton_tip_refuses_an_iterate_whose_integration_fails(rod, monkeypatch):
    """A Newton step to a point whose integration fails (the verdict raises IntegrationError)
    ends the iteration as an unstable iterate does: not converged, not stable, NaN tip and
    J(1), no error. From a start one step away from the target's equilibrium (J(1) there moves
    it) the first iterate is made to fail."""
    b = rod.tip(A0)
    start = A0 + np.array([0.05, -0.03, 0.02, 0.4, -0.2, 0.3])
    real = rod.tip_and_jacobian
    calls = []

    def failing_second(A, *args, **kw):
        calls.append(np.array(A))
        if len(calls) == 2:
            raise rodplan.IntegrationError(f"integration failed for a = {A[0].tolist()}")
        return real(A, *args, **kw)

    monkeypatch.setattr(rod, "tip_and_jacobian", failing_second)
    a, conv, stable, T, J = newton_tip(rod, start, b)
    assert len(calls) == 2 and not conv and not stable
    assert np.all(np.isnan(T)) and np.all(np.isnan(J))
    np.testing.assert_array_equal(a, calls[1][0])  # the refused iterate, as for an unstable one
    monkeypatch.setattr(rod, "tip_and_jacobian", real)
    a, conv, stable, _, _ = newton_tip(rod, start, b)  # without the failure: converges
    assert conv and stable and np.abs(a - A0).max() < 1e-6
