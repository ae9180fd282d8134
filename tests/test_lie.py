"""rodplan.lie against scipy's rotations (a library that does not share our code), finite
differences and the group identities."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rodplan import InvalidInputError
from rodplan.lie import (
    body_residual,
    hat3,
    line_coordinates,
    pose_from_position_quaternion,
    pose_from_quaternion,
    quaternion_xyzw_from_rotation,
    se3_from_rotation_translation,
    se3_inverse,
    so3_log,
    so3_log_one,
    vee3,
    vee6,
)

#: rotation angles from near the identity to near pi, where each branch of so3_log_one lives
ANGLES = (0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1.4e-4, 1e-3, 0.3, 1.0, 2.0, 3.0, 3.1, np.pi - 1e-6)


def _rotvecs(rng, angles):
    w = rng.normal(size=(len(angles), 3))
    return w / np.linalg.norm(w, axis=1, keepdims=True) * np.asarray(angles)[:, None]


def _poses(rng, k):
    return se3_from_rotation_translation(Rotation.random(k, random_state=rng).as_matrix(),
                                         rng.normal(size=(k, 3)))


def test_hat_vee_are_inverse_and_hat_is_the_cross_product():
    rng = np.random.default_rng(0)
    w, v = rng.normal(size=(2, 5, 3))
    W = hat3(w)
    assert W.shape == (5, 3, 3)
    assert np.array_equal(np.swapaxes(W, 1, 2), -W)
    assert np.abs(np.einsum("kij,kj->ki", W, v) - np.cross(w, v)).max() < 1e-15
    assert np.array_equal(vee3(W), w)
    X = np.zeros((5, 4, 4))
    X[:, :3, :3], X[:, :3, 3] = W, v
    assert np.array_equal(vee6(X), np.concatenate([w, v], axis=1))


@pytest.mark.parametrize("log", [so3_log, so3_log_one])
def test_exp_log_round_trip_from_identity_to_pi(log):
    rng = np.random.default_rng(1)
    for w in _rotvecs(rng, ANGLES):
        R = Rotation.from_rotvec(w).as_matrix()
        assert np.abs(log(R) - w).max() <= 1e-12 * max(1.0, np.linalg.norm(w))
        # and back: exp(log(R)) = R (the closed form's error grows as eps / sin(theta) up to
        # theta ~ 3, where so3_log_one hands over to scipy: about 7 eps / |R| there)
        assert np.abs(Rotation.from_rotvec(log(R)).as_matrix() - R).max() < 1e-13


def test_so3_log_near_identity_is_accurate_to_the_last_digits():
    """Near the identity the closed form's series must keep the relative accuracy."""
    rng = np.random.default_rng(2)
    for w in _rotvecs(rng, (1e-12, 1e-10, 1e-8, 1e-6, 1e-5)):
        R = Rotation.from_rotvec(w).as_matrix()
        theta = np.linalg.norm(w)
        assert np.linalg.norm(so3_log_one(R) - w) <= 1e-9 * theta


def test_so3_log_batch_shapes():
    rng = np.random.default_rng(3)
    w = _rotvecs(rng, [0.5] * 6).reshape(2, 3, 3)
    R = Rotation.from_rotvec(w.reshape(-1, 3)).as_matrix().reshape(2, 3, 3, 3)
    out = so3_log(R)
    assert out.shape == (2, 3, 3)
    assert np.abs(out - w).max() < 1e-14
    assert so3_log(R[0, 0]).shape == (3,)


def test_se3_inverse_and_poses():
    rng = np.random.default_rng(4)
    T = _poses(rng, 7)
    Ti = se3_inverse(T)
    assert Ti.shape == (7, 4, 4)
    assert np.abs(T @ Ti - np.eye(4)).max() < 1e-14
    assert np.abs(se3_inverse(T[0]) - Ti[0]).max() == 0.0
    q = quaternion_xyzw_from_rotation(T[:, :3, :3])
    assert q.shape == (7, 4) and np.all(q[:, 3] >= 0)
    for k in range(7):
        P = pose_from_position_quaternion(T[k, :3, 3], q[k])
        assert np.abs(P - T[k]).max() < 1e-14
        assert np.array_equal(pose_from_quaternion(T[k, :3, 3], q[k]), P)
    with pytest.raises(InvalidInputError, match="unit norm"):
        pose_from_position_quaternion(np.zeros(3), 2 * q[0])


def test_body_residual_is_zero_at_the_target_and_single_matches_batch():
    rng = np.random.default_rng(5)
    target = _poses(rng, 1)[0]
    T = _poses(rng, 6)
    assert np.array_equal(body_residual(target, target), np.zeros(6))
    batch = body_residual(target, T)
    assert batch.shape == (6, 6)
    for k in range(6):
        assert np.abs(body_residual(target, T[k]) - batch[k]).max() < 1e-12


def test_body_residual_derivative_is_the_body_twist_at_the_target():
    """r(target exp(eps xi^)) = eps xi + O(eps^2): central differences at eps = 0 give xi
    (the identity ``dr = J(1) da at the solution`` that Newton's method relies on)."""
    rng = np.random.default_rng(6)
    target = _poses(rng, 1)[0]
    h = 1e-6
    for _ in range(5):
        xi = rng.normal(size=6)

        def moved(eps, xi=xi):
            G = np.eye(4)
            # [exp(eps w^), eps v; 0, 1] agrees with exp(eps xi^) to first order, all that
            # the central difference sees
            G[:3, :3] = Rotation.from_rotvec(eps * xi[:3]).as_matrix()
            G[:3, 3] = eps * xi[3:]
            return target @ G

        d = (body_residual(target, moved(h)) - body_residual(target, moved(-h))) / (2 * h)
        assert np.abs(d - xi).max() < 1e-8


def test_body_residual_derivative_away_from_the_target():
    """dr = diag(Jr^-1, R_E) (T^-1 dT) away from the target: checked by finite differences
    against the right Jacobian inverse of SO(3) in closed form."""
    rng = np.random.default_rng(7)
    target, T0 = _poses(rng, 2)
    r0 = body_residual(target, T0)
    phi = r0[:3]
    th = np.linalg.norm(phi)
    P = hat3(phi)
    jr_inv = (np.eye(3) + 0.5 * P
              + (1 / th**2 - (1 + np.cos(th)) / (2 * th * np.sin(th))) * P @ P)
    RE = (target[:3, :3].T @ T0[:3, :3])
    h = 1e-6
    for j in range(6):
        xi = np.zeros(6)
        xi[j] = 1.0
        G = np.eye(4)
        Gm = np.eye(4)
        G[:3, :3] = Rotation.from_rotvec(h * xi[:3]).as_matrix()
        Gm[:3, :3] = Rotation.from_rotvec(-h * xi[:3]).as_matrix()
        G[:3, 3], Gm[:3, 3] = h * xi[3:], -h * xi[3:]
        d = (body_residual(target, T0 @ G) - body_residual(target, T0 @ Gm)) / (2 * h)
        expect = np.concatenate([jr_inv @ xi[:3], RE @ xi[3:]])
        assert np.abs(d - expect).max() < 1e-7


def test_line_coordinates_rebuild_the_pose():
    """T = [exp(w^ theta), v; 0, 1] with |w| = 1 and theta in [0, pi]; w = 0 at R = I."""
    rng = np.random.default_rng(8)
    for T in _poses(rng, 5):
        w, theta, v = line_coordinates(T)
        assert abs(np.linalg.norm(w) - 1.0) < 1e-14 and 0.0 <= theta <= np.pi
        R = Rotation.from_rotvec(w * theta).as_matrix()
        assert np.abs(R - T[:3, :3]).max() < 1e-13 and np.array_equal(v, T[:3, 3])
    w, theta, v = line_coordinates(np.eye(4))
    assert theta == 0.0 and np.array_equal(w, np.zeros(3))
