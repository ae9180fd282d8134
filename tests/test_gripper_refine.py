"""Gripper-space refinement of the dense path (rodplan.gripper_refine)."""

from __future__ import annotations

import math
import os

import numpy as np

from rodplan.gripper_refine import MAX_ANGLE, MAX_STEP, pose_gaps, refine
from rodplan.problem import load_problem

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")


def test_refine_closes_gripper_gaps_with_kernel_tips():
    p = load_problem(os.path.join(CONFIGS, "figure1.yaml"), check_states=False)
    # the Figure 1 straight line at the chart's motion-check spacing 0.5: gripper gaps of up to
    # several centimetres and tens of degrees per row
    n = 43
    A = p.start + np.linspace(0, 1, n)[:, None] * (p.goal - p.start)
    flags = np.zeros(n, bool)
    flags[[0, -1]] = True
    dp0, ang0 = pose_gaps(p.rod.tip(A))
    assert dp0.max() > 5 * MAX_STEP and ang0.max() > 5 * MAX_ANGLE
    B, fB, T = refine(p.rod, A, flags)
    dp, ang = pose_gaps(T)
    assert dp.max() <= MAX_STEP * p.rod.length and ang.max() <= MAX_ANGLE + 1e-12
    # the original rows are kept, in order, with their flags; the new rows lie on the chart
    # segments between them (parameter t in (0, 1) along the line)
    t = (B - p.start) @ (p.goal - p.start) / np.dot(p.goal - p.start, p.goal - p.start)
    assert np.allclose(B, p.start + t[:, None] * (p.goal - p.start), atol=1e-12)
    assert np.all(np.diff(t) > 0)
    assert np.array_equal(B[fB], A[flags]) and fB.sum() == 2
    assert all(np.any(np.all(B == a, axis=1)) for a in A)
    # tips are the kernel's at every row (not interpolated)
    assert np.allclose(T, p.rod.tip(B), atol=1e-12)
    # a bound of 0.5 degrees needs at least 4x the rows of 2 degrees where angles dominate
    _, _, T2 = refine(p.rod, A, flags, max_angle=math.radians(0.5))
    assert pose_gaps(T2)[1].max() <= math.radians(0.5) + 1e-12
    assert len(T2) > 2 * len(T)
