"""Equilibria with a given tip pose: Rod.equilibria_at."""

from __future__ import annotations

import os

import numpy as np
import pytest

from rodplan import InvalidInputError, Rod
from rodplan.mechanics.equilibria import TIP_TOL, _levenberg_marquardt, body_residual
from rodplan.problem import load_problem

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")


@pytest.fixture(scope="module")
def figure1():
    return load_problem(os.path.join(CONFIGS, "figure1.yaml"))


def test_residual_derivative_is_the_body_jacobian(figure1):
    # at a solution (tip(a) = target) dr/da = J(1), column j = vee(b^-1 db/da_j)
    rod, a = figure1.rod, figure1.start
    eq = rod.equilibrium(a, n=2)
    target = eq.tip
    assert np.abs(body_residual(target, target[None])).max() == 0.0
    h = 1e-6 * np.maximum(1.0, np.abs(a))
    fd = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h[j]
        rp = body_residual(target, rod.tip(a + e)[None])[0]
        rm = body_residual(target, rod.tip(a - e)[None])[0]
        fd[:, j] = (rp - rm) / (2 * h[j])
    assert np.allclose(fd, eq.jacobian, rtol=1e-5, atol=1e-5 * np.abs(eq.jacobian).max())


def test_lm_converges_to_a_nearby_solution(figure1):
    rod, a0 = figure1.rod, figure1.start
    target = rod.tip(a0)
    rng = np.random.default_rng(0)
    starts = a0 + 0.02 * np.abs(a0) * rng.standard_normal((4, 6))
    A, err = _levenberg_marquardt(rod, target, starts)
    assert np.all(err <= TIP_TOL)
    assert np.allclose(A, a0, rtol=1e-6, atol=1e-7)


def test_equilibria_at_the_figure1_pose(figure1):
    rod = figure1.rod
    target = rod.tip(figure1.start)
    E = rod.equilibria_at(target, count=3, rng=np.random.default_rng(1))
    assert 2 <= len(E) <= 3
    for a in E:  # independent: the full integration at the accurate tolerance
        eq = rod.equilibrium(a)
        assert eq.stable
        assert np.linalg.norm(body_residual(target, eq.tip[None])) <= TIP_TOL
    D = np.linalg.norm(E[:, None] - E[None], axis=2) + np.eye(len(E))
    assert D.min() > 1e-3  # distinct
    energy = [rod.equilibrium(a, n=2).energy for a in E]
    assert energy == sorted(energy)


def test_same_rng_same_answer():
    rod = Rod((1.0, 1.2, 0.8))
    a = np.array([1.0, 2.0, -1.5, 3.0, 4.0, -2.0])
    assert rod.is_stable(a)
    target = rod.tip(a)
    E1 = rod.equilibria_at(target, count=2, rng=np.random.default_rng(5))
    E2 = rod.equilibria_at(target, count=2, rng=np.random.default_rng(5))
    assert len(E1) >= 1 and np.array_equal(E1, E2)


def test_bad_arguments():
    rod = Rod()
    with pytest.raises(InvalidInputError, match="tip"):
        rod.equilibria_at(np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(InvalidInputError, match="rigid"):
        rod.equilibria_at(bad)
    with pytest.raises(InvalidInputError, match="count"):
        rod.equilibria_at(np.eye(4), count=0)


@pytest.mark.parametrize("stiffness, length", [((1.0, 1.0, 1.0), 1.0), ((1.0, 1.3, 0.8), 0.7)])
def test_every_equilibrium_has_the_asked_tip_and_is_stable(stiffness, length):
    """Each row of equilibria_at: tip(a) = b to 1e-8 in every entry and stable, both by the
    full integration at the accurate tolerance (Rod.equilibrium), also for a rod of length
    != 1 (physical scaling); the asked pose's own preimage is among them."""
    rod = Rod(stiffness, 0.0, length)
    a0 = rod.from_unit(np.array([[2.0, 3.0, -1.0, -20.0, 12.0, 8.0]]))[0]
    assert rod.equilibrium(a0, n=2).stable
    target = rod.equilibrium(a0, n=2).tip
    E = rod.equilibria_at(target, count=6, rng=np.random.default_rng(7))
    assert len(E) >= 2
    for a in E:
        eq = rod.equilibrium(a, n=2)
        assert eq.stable
        assert np.abs(eq.tip - target).max() <= 1e-8
    assert np.min(np.linalg.norm(E - a0, axis=1)) <= 1e-6 * np.linalg.norm(a0)
