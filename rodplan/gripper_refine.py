"""Dense in the gripper's space: refine a dense chart path until consecutive tips are close.

The planner's dense path (``path.csv``) has its rows at most the motion-check resolution apart
in the chart, but the tip map a -> b(a) can stretch a short chart step into a long gripper
step (on the paper's Figure 1 plan up to 0.24 rod lengths and 41 degrees). A robot follows
the gripper's poses row by row, so :func:`refine` inserts chart points on the straight line
between two consecutive rows (the segment the motion validator tested) until consecutive tips
are at most ``max_step`` apart in position and ``max_angle`` in rotation. Every inserted tip
is computed by the kernel (``Rod.tip``), never interpolated.

Defaults. ``MAX_STEP = 0.01`` rod lengths (5 mm on a 0.5 m wire, 1 cm on a 1 m rod) and
``MAX_ANGLE`` = 2 degrees: an industrial arm's controller interpolates linearly between such
points with an error far below its repeatability when the rod's true path between them bends
by no more than a chord of a few millimetres (the sagitta of a 5 mm chord on a curve of radius
L / 4 = 0.125 m is 25 um), and 2 degrees keeps the slerp between rows within 0.1 mm at a tool
offset of 0.1 m (sagitta of the rotation: 0.1 m * (1 - cos 1 deg)).
"""

from __future__ import annotations

import math

import numpy as np

#: largest position step between consecutive output rows, in rod lengths
MAX_STEP = 0.01
#: largest rotation between consecutive output rows [rad]
MAX_ANGLE = math.radians(2.0)
#: refinement rounds before giving up (each round splits every gap that is too long into as
#: many pieces as its ratio to the bound asks for; two or three rounds are usual)
MAX_ROUNDS = 12


def pose_gaps(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, 4, 4) poses -> position gaps (k - 1,) and rotation angles (k - 1,) between rows."""
    dp = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1)
    R0, R1 = T[:-1, :3, :3], T[1:, :3, :3]
    tr = np.einsum("kij,kij->k", R0, R1)  # trace(R0^T R1)
    ang = np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))
    return dp, ang


def refine(rod, A: np.ndarray, is_waypoint: np.ndarray, tips: np.ndarray | None = None,
           max_step: float | None = None, max_angle: float = MAX_ANGLE
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Insert chart points between rows of A until consecutive tips are close.

    Args:
        rod: the Rod (``rod.tip``).
        A: (k, 6) the dense chart path; is_waypoint: (k,) flags.
        tips: (k, 4, 4) tips of A (computed if None).
        max_step: largest tip position step [length] (default ``MAX_STEP * rod.length``).
        max_angle: largest tip rotation step [rad].

    Returns:
        (A', is_waypoint', tips'): A' holds A's rows in order with points of the straight
        chart segments between them inserted (flag 0), tips' their tips.

    Raises:
        RuntimeError if the gaps do not close within ``MAX_ROUNDS`` rounds (the tip map is
        continuous, so this means a kernel failure).
    """
    if max_step is None:
        max_step = MAX_STEP * rod.length
    A = np.asarray(A, dtype=float)
    flags = np.asarray(is_waypoint, dtype=bool)
    T = rod.tip(A) if tips is None else np.asarray(tips, dtype=float)
    if len(A) < 2:
        return A, flags, T
    for _ in range(MAX_ROUNDS):
        dp, ang = pose_gaps(T)
        pieces = np.maximum(np.ceil(dp / max_step), np.ceil(ang / max_angle)).astype(int)
        pieces = np.maximum(pieces, 1)
        if np.all(pieces == 1):
            return A, flags, T
        new_A, owner = [], []
        for i in np.flatnonzero(pieces > 1):
            n = int(pieces[i])
            t = np.arange(1, n)[:, None] / n
            new_A.append(A[i] + t * (A[i + 1] - A[i]))
            owner.append(np.full(n - 1, i))
        P = np.vstack(new_A)
        TP = rod.tip(P)
        # merge: inserted points go after row `owner` (stable order keeps them sorted)
        key = np.concatenate([np.arange(len(A), dtype=float),
                              np.concatenate(owner) + 0.5])
        order = np.argsort(key, kind="stable")
        A = np.vstack([A, P])[order]
        flags = np.concatenate([flags, np.zeros(len(P), bool)])[order]
        T = np.concatenate([T, TP])[order]
    dp, ang = pose_gaps(T)
    raise RuntimeError(f"gripper-space refinement did not converge in {MAX_ROUNDS} rounds: "
                       f"largest gap {dp.max():.3g} (bound {max_step:.3g}), "
                       f"{math.degrees(ang.max()):.3g} deg")
