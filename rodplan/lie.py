"""SO(3) and SE(3): hat, vee, logarithms, the body residual, poses from quaternions
(scalar-last x, y, z, w). The one module of these helpers in rodplan.

Twists are ordered (rotation x, y, z, translation x, y, z), as the chart a and the body
Jacobian J(1) are. Functions accept leading batch axes where noted.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import InvalidInputError


def hat3(w: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) skew matrix with hat3(w) @ v = cross(w, v)."""
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def vee3(W: np.ndarray) -> np.ndarray:
    """Inverse of hat3 on the skew part: (..., 3, 3) -> (..., 3)."""
    W = np.asarray(W, dtype=float)
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def vee6(X: np.ndarray) -> np.ndarray:
    """(..., 4, 4) element of se(3) -> (..., 6) twist (w, v)."""
    X = np.asarray(X, dtype=float)
    return np.concatenate([vee3(X[..., :3, :3]), X[..., :3, 3]], axis=-1)


def so3_log(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation -> (..., 3) rotation vector w*theta with theta in [0, pi]: the
    closed form of :func:`so3_log_one` on every row at once (scipy's ``Rotation`` costs ~8 ms
    per call of a few rows, most of a Newton step), scipy only near theta = pi."""
    R = np.asarray(R, dtype=float)
    F = R.reshape(-1, 3, 3)
    c = 0.5 * (F[:, 0, 0] + F[:, 1, 1] + F[:, 2, 2] - 1.0)
    v = 0.5 * np.stack([F[:, 2, 1] - F[:, 1, 2], F[:, 0, 2] - F[:, 2, 0],
                        F[:, 1, 0] - F[:, 0, 1]], axis=1)
    small = c > 1.0 - 1e-8
    far = c < -0.99
    mid = ~small & ~far
    out = np.empty_like(v)
    out[small] = v[small] * (1.0 + np.sum(v[small] ** 2, axis=1) / 6.0)[:, None]
    theta = np.arccos(c[mid])
    out[mid] = v[mid] * (theta / np.sin(theta))[:, None]
    if np.any(far):
        out[far] = Rotation.from_matrix(F[far]).as_rotvec()
    return out.reshape(R.shape[:-2] + (3,))


def so3_log_one(R: np.ndarray) -> np.ndarray:
    """Rotation vector of one (3, 3) rotation (Newton's inner loops): :func:`so3_log`'s closed
    form, w theta = theta / (2 sin theta) vee(R - R^T), with its series near theta = 0 and
    scipy near theta = pi (where the closed form loses accuracy), in scalar arithmetic (a
    tenth of the cost of so3_log's masks on one row)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    if c < -0.99:
        return so3_log(R)
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if c > 1.0 - 1e-8:
        return v * (1.0 + (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / 6.0)
    theta = math.acos(c)
    return v * (theta / math.sin(theta))


def body_residual(target: np.ndarray, T: np.ndarray) -> np.ndarray:
    """r = (rotation vector of R_E, p_E) with E = target^-1 T: (6,) for one pose T (4, 4),
    (k, 6) for poses (k, 4, 4) (and one target (4, 4) or one per pose, (k, 4, 4)).

    Zero iff T = target; for T = tip(a) its derivative is dr = diag(Jr^-1, R_E) J(1) da, J(1)
    the body Jacobian (column j = vee(tip^-1 d tip / d a_j)), so exactly J(1) da at the
    solution: Newton's step is da = -J(1)^-1 r. One pose uses :func:`so3_log_one`.
    """
    if target.ndim == 3:  # one target per pose
        Rt = np.swapaxes(target[:, :3, :3], 1, 2)
        RE = Rt @ T[:, :3, :3]
        pE = np.einsum("kij,kj->ki", Rt, T[:, :3, 3] - target[:, :3, 3])
        return np.concatenate([so3_log(RE), pE], axis=1)
    Rt = target[:3, :3].T
    if T.ndim == 2:
        return np.concatenate([so3_log_one(Rt @ T[:3, :3]), Rt @ (T[:3, 3] - target[:3, 3])])
    RE = np.einsum("ij,kjl->kil", Rt, T[:, :3, :3])
    pE = np.einsum("ij,kj->ki", Rt, T[:, :3, 3] - target[:3, 3])
    return np.concatenate([so3_log(RE), pE], axis=1)


def se3_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of (..., 4, 4) homogeneous transforms."""
    T = np.asarray(T, dtype=float)
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def se3_from_rotation_translation(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Stack (..., 3, 3) and (..., 3) into (..., 4, 4)."""
    R = np.asarray(R, dtype=float)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def pose_from_quaternion(position, quaternion_xyzw) -> np.ndarray:
    """(3,), (4,) scalar-last quaternion -> (4, 4), without checks (scipy normalises q)."""
    return se3_from_rotation_translation(Rotation.from_quat(quaternion_xyzw).as_matrix(),
                                         position)


def pose_from_position_quaternion(position, quaternion_xyzw) -> np.ndarray:
    """(3,), (4,) scalar-last quaternion -> (4, 4). The quaternion must have unit norm (1e-6)."""
    q = np.asarray(quaternion_xyzw, dtype=float)
    p = np.asarray(position, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise InvalidInputError(
            f"quaternion must be 4 finite numbers (x, y, z, w), got {q.tolist()}"
        )
    if abs(np.linalg.norm(q) - 1.0) > 1e-6:
        raise InvalidInputError(f"quaternion must have unit norm, got norm {np.linalg.norm(q):.6g}")
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InvalidInputError(f"position must be 3 finite numbers, got {p.tolist()}")
    return pose_from_quaternion(p, q)


def quaternion_xyzw_from_rotation(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 4) scalar-last unit quaternions with w >= 0."""
    R = np.asarray(R, dtype=float)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    return q.reshape(R.shape[:-2] + (4,))


def line_coordinates(T: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """The straight line in B of paper section 5.5: T = [exp(w^ theta), v; 0, 1].

    Returns (w, theta, v) with |w| = 1 (w = 0 when R = I) and theta in [0, pi]. v is the
    translation itself, as in the paper's beta(s) = b [exp(s w^ theta), s v; 0, 1] (not the
    translational part of the SE(3) logarithm).
    """
    T = np.asarray(T, dtype=float)
    rv = so3_log(T[:3, :3])
    theta = float(np.linalg.norm(rv))
    w = rv / theta if theta > 0.0 else np.zeros(3)
    return w, theta, T[:3, 3].copy()
