"""Starts from a seen shape (rodplan.shapefit): the fit recovers a, the round trip
wrench -> a -> shape -> fitted a, and bad shapes are refused with one line."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from rodplan import Rod
from rodplan.cli import main
from rodplan.shapefit import ShapeFitError

A0 = np.array([1.5960645023902928, 3.3671668695455814, 2.17381882080064, -4.251260078407431,
               -6.4559634682944775, -7.63471083814729])


def _points(rod, a, count, rng):
    """``count`` centre-line points of a at random arclengths (the base among them)."""
    eq = rod.equilibrium(a, n=301)
    idx = np.sort(np.concatenate([[0], rng.choice(np.arange(1, 301), count - 1, replace=False)]))
    return eq.positions[idx]


def test_wrench_to_shape_to_fit_round_trip():
    rod = Rod()
    # a base sensor 2 cm along the base z axis, turned 30 degrees about x, reads this wrench
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("x", 30, degrees=True).as_matrix()
    T[:3, 3] = [0.0, 0.0, 0.02]
    R, p = T[:3, :3], T[:3, 3]
    f_s = R.T @ A0[3:]
    m_s = R.T @ (A0[:3] - np.cross(p, A0[3:]))
    a = rod.from_wrench(m_s, f_s, T)
    assert np.allclose(a, A0, atol=1e-12 * np.abs(A0).max())
    P = _points(rod, a, 15, np.random.default_rng(0))  # unequally spaced, exact
    fit = rod.fit_shape(P)
    assert fit.rms <= 1e-8
    assert np.abs(fit.a - A0).max() <= 1e-6  # the fit recovers a from exact points


@pytest.mark.slow
def test_noisy_points_within_the_measured_bound():
    # scripts/bench_shapefit.py: noise 1e-4 of the length on 15 points gave |da| / |a| of at
    # most 0.21 % over 4 fits (and 0.2-1.9 % in 3 more trials on this state); here 5 %
    rod = Rod()
    rng = np.random.default_rng(3)
    P = _points(rod, A0, 15, rng)
    Pn = P + 1e-4 * rng.standard_normal(P.shape)
    Pn[0] = 0.0
    fit = rod.fit_shape(Pn)
    assert np.linalg.norm(fit.a - A0) / np.linalg.norm(A0) <= 0.05
    assert fit.rms <= 2e-4


def test_bad_shapes():
    rod = Rod()
    with pytest.raises(ShapeFitError, match="at least 3 points"):
        rod.fit_shape([[0, 0, 0], [0.5, 0, 0]])
    with pytest.raises(ShapeFitError, match="first point must be at the base"):
        rod.fit_shape([[0.2, 0, 0], [0.5, 0, 0], [0.8, 0, 0]])


@pytest.mark.parametrize("shape, match", [
    ({"points": [[0, 0, 0], [0.5, 0, 0]]}, "start.shape.points: needs at least 3 points"),
    ({"points": [[0.3, 0, 0], [0.5, 0, 0], [0.7, 0.1, 0]]},
     "start.shape: the first point must be at the base"),
    ({"points": [[0, 0, 0], [0.5, 0, 0], [0.7, 0.1, 0]], "max_rms": -1},
     "start.shape.max_rms: must be"),
    ({"file": "missing.csv"}, "start.shape.file: cannot read"),
])
def test_bad_shape_in_a_problem_is_one_line_exit_2(tmp_path, shape, match):
    data = {"rod": {"stiffness": [1.0, 1.0, 1.0], "radius": 0.01},
            "sampling": {"moment_max": 6.283185307179586, "force_max": 100},
            "start": {"shape": shape}, "goal": A0.tolist()}
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    with contextlib.redirect_stderr(io.StringIO()) as err:
        assert main(["check", str(path)]) == 2
    line = err.getvalue().strip()
    assert "\n" not in line and line.startswith(f"rodplan: {match}"), line
