"""The arm in ``rodplan show``: a link-frame skeleton (base, joint origins, gripper) per row."""

from __future__ import annotations

import os

import numpy as np


def arm_skeletons(arm, out_dir: str, rows: int) -> np.ndarray | None:
    """(rows, m, 3) skeletons from ``out_dir/joints.csv``, or None if it is missing or does
    not match the arm and the rows (the plot then shows the rod only)."""
    path = os.path.join(out_dir, "joints.csv")
    if not os.path.isfile(path):
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
        Q = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError):
        return None
    if header[1:] != list(arm.joint_names) or Q.shape != (rows, len(header)):
        return None
    return np.array([arm.skeleton(q) for q in Q[:, 1:]])


def draw_arm(ax, P: np.ndarray) -> None:
    """The skeleton P (m, 3) as a thick grey polyline with its joints marked."""
    ax.plot(P[:, 0], P[:, 1], P[:, 2], color="0.45", lw=4.0, solid_capstyle="round", zorder=1)
    ax.scatter(P[1:-1, 0], P[1:-1, 1], P[1:-1, 2], color="0.2", s=10, depthshade=False)
