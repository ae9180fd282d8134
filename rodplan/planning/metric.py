"""The planner's metric: moments and forces made comparable by the spread of the stable set.

Why. In the paper's box (|m| <= 2 pi, |f| <= 100) the Euclidean distance of the chart is
dominated by the forces, while stability (Theorem 7) is as sensitive to the moments: the stable
set fills the moment range of the box but only a small part of its force range. A roadmap
planner's nearest neighbours in the chart metric agree in force and differ arbitrarily in
moment, and the straight lines between them often leave the stable set. Measured on 600 stable
samples, each joined to its 5 nearest neighbours (scripts/bench_metric.py): with the chart
metric 74 % of these edges are valid for c = (1, 0.7, 1.6) and the graph has 18 components;
with moments weighted 4x, 89 % and 3 components (c = (1, 1, 1): 89 % -> 97 %, 3 -> 1).
LazyPRM (5 neighbours within a range) then leaves the start with no valid edge and no new
milestone near it, which is how it timed out on far problems of c = (1, 0.7, 1.6).

What. The planner works in y = w a with w = 1 on the forces and w = sigma_f / sigma_m on the
moments, sigma_m and sigma_f the root-mean-square moment and force coordinates of stable
samples of the box (stability only: a property of the rod and the box, not of the obstacles),
drawn from a fixed seed and cached per (stiffness, length, box). Distances in y are in force
units. A straight line in y is a straight line in a, so validity and the motion checks (at the
resolution in a) are unchanged; see :class:`.space.Chart`.
"""

from __future__ import annotations

import functools

import numpy as np

from ..freeconf import FreeConf
from ..mechanics import Rod

#: stable samples the spreads are estimated from (the estimate's relative error ~ 1/sqrt(2n))
METRIC_SAMPLES = 64
#: uniform samples drawn at most (below METRIC_SAMPLES stable ones, or fewer than
#: METRIC_MIN stable samples found, the plain chart is used)
METRIC_MAX_DRAWS = 40_000
METRIC_MIN = 16
METRIC_SEED = 20140601
#: the choices of plan(metric=...)
METRICS = ("stable", "chart")


@functools.cache
def _stable_scale(stiffness: tuple, length: float, moment_max: float,
                  force_max: float, load: tuple = ()) -> tuple:
    w = float(np.linalg.norm(load)) if load else 0.0
    rod = (Rod(stiffness, 0.0, length) if w == 0.0 else
           Rod(stiffness, 0.0, length, weight=w, gravity=np.asarray(load) / w))
    fc = FreeConf(rod)
    h = np.array([moment_max] * 3 + [force_max] * 3, dtype=float)
    rng = np.random.default_rng(METRIC_SEED)
    found, drawn = [], 0
    while sum(len(x) for x in found) < METRIC_SAMPLES and drawn < METRIC_MAX_DRAWS:
        A = rng.uniform(-h, h, (1024, 6))
        ok, _ = fc.check_batch(A)
        found.append(A[ok])
        drawn += len(A)
    S = np.vstack(found)
    if len(S) < METRIC_MIN:
        return (1.0,) * 6
    sigma_m = float(np.sqrt(np.mean(S[:, :3] ** 2)))
    sigma_f = float(np.sqrt(np.mean(S[:, 3:] ** 2)))
    if not (sigma_m > 0 and sigma_f > 0):
        return (1.0,) * 6
    lam = sigma_f / sigma_m
    return (lam,) * 3 + (1.0,) * 3


def chart_scale(rod: Rod, moment_max: float, force_max: float,
                metric: str = "stable") -> np.ndarray:
    """(6,) w of the planning coordinates y = w a (module docstring); ``metric`` "chart": 1."""
    if metric == "chart":
        return np.ones(6)
    if metric != "stable":
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    c = tuple(float(x) for x in rod.stiffness)
    load = () if rod.weightless else tuple(rod.load.tolist())  # with weight: its base-frame load
    return np.array(_stable_scale(c, float(rod.length), float(moment_max), float(force_max),
                                  load))
