"""A gripper pose as an OMPL goal region: every valid equilibrium with that pose.

:class:`PoseGoalRegion` is an ``ompl.base.GoalSampleableRegion``: ``sampleGoal`` hands out the
stable, collision-free equilibria found with the pose (``rodplan.taskspace.pose_equilibria``,
each with the tip asked for to ``rodplan.tipmap.TIP_TOL``), in turn; ``distanceGoal`` is the
pose distance (``rodplan.tipmap.pose_distance``) from the state's tip to the pose, so a
planner may end at any state whose tip is the pose, sampled or not. The threshold is
``THRESHOLD`` in that distance.
"""

from __future__ import annotations

import numpy as np

from ..tipmap import pose_distance
from ._ompl import ob

#: a state is in the region when its tip is this close to the pose (pose_distance)
THRESHOLD = 1e-8


class PoseGoalRegion(ob.GoalSampleableRegion):
    """The states whose tip is ``tip`` (base frame); samples: the rows of ``equilibria``."""

    def __init__(self, si, rod, tip: np.ndarray, equilibria: np.ndarray, chart):
        super().__init__(si)
        self._chart = chart  # OMPL's states are the chart's scaled coordinates
        self.setThreshold(THRESHOLD)
        self._rod = rod
        self._tip = np.asarray(tip, dtype=float)
        self._E = np.asarray(equilibria, dtype=float).reshape(-1, 6)
        self._next = 0
        self.samples = 0

    def distanceGoal(self, state) -> float:
        T = self._rod.tip(self._chart.to_array(state))
        return float(pose_distance(T, self._tip, self._rod.length))

    def sampleGoal(self, state) -> None:
        self._chart.set_state(state, self._E[self._next % len(self._E)])
        self._next += 1
        self.samples += 1

    def maxSampleCount(self) -> int:
        return len(self._E)

    def couldSample(self) -> bool:
        return len(self._E) > 0
