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
from ..tolerances import box_half_widths
from .space import Chart

#: stable samples the spreads are estimated from (the estimate's relative error ~ 1/sqrt(2n))
METRIC_SAMPLES = 64
#: uniform samples drawn at most (below METRIC_SAMPLES stable ones, or fewer than
#: METRIC_MIN stable samples found, the plain chart is used)
METRIC_MAX_DRAWS = 40_000
METRIC_MIN = 16
METRIC_SEED = 20140601
#: the choices of plan(metric=...)
METRICS = ("stable", "chart")
#: the tree planners' range: the largest of extent / 2, extent / 4, ... (RANGE_LADDER steps)
#: at which at least RANGE_STABLE of the states that far from the stable samples are stable
RANGE_LADDER = 10
RANGE_STABLE = 0.5
#: the planners given the learned range. Measured on problems 0-7 of c1,2,0.6-far-clutter-r0.02-A
#: (10 s of CPU, OMPL's range against the learned one, solved and state checks in all):
#: RRT 3 and 3 of 8 (452k and 243k checks), RRTstar 3 and 3 (369k, 199k), KPIECE1 7 and 7
#: (202k, 60k), SBL 7 and 8 (203k, 32k); RRTConnect 18 and 20 of 20 (393k, 16.5k). The others
#: keep OMPL's: EST 7 and 6 of 8, BiEST 8 and 4; LazyPRM's range is the radius within which its
#: milestones are joined, and at the learned one it solved none of 20 problems it solves
RANGE_PLANNERS = frozenset({"RRTConnect", "RRT", "RRTstar", "KPIECE1", "SBL"})
#: share of the valid-state sampler's draws taken from the proposal (:class:`Proposal`); the
#: rest are uniform in the box. Paired runs on the 20 hardest A classes (10 s of CPU, the
#: previous code side by side; solved within the limit): PRM 392 of 400 with it and 390
#: without, LazyPRM 390 and 390, median CPU 0.187 and 0.210 s, 0.112 and 0.144 s. (One
#: Gaussian fitted to the stable samples instead: LazyPRM 386 and 390, PRM 391 and 390)
PROPOSAL_SHARE = 0.5


def _rod(stiffness: tuple, length: float, load: tuple) -> Rod:
    w = float(np.linalg.norm(load)) if load else 0.0
    return (Rod(stiffness, 0.0, length) if w == 0.0 else
            Rod(stiffness, 0.0, length, weight=w, gravity=np.asarray(load) / w))


@functools.cache
def _stable_samples(stiffness: tuple, length: float, moment_max: float, force_max: float,
                    load: tuple = ()) -> np.ndarray | None:
    """METRIC_SAMPLES (or more) stable samples of the box, or None if fewer than METRIC_MIN
    were found in METRIC_MAX_DRAWS draws."""
    fc = FreeConf(_rod(stiffness, length, load))
    h = box_half_widths(moment_max, force_max)
    rng = np.random.default_rng(METRIC_SEED)
    found, drawn = [], 0
    while sum(len(x) for x in found) < METRIC_SAMPLES and drawn < METRIC_MAX_DRAWS:
        A = rng.uniform(-h, h, (1024, 6))
        ok, _ = fc.check_batch(A)
        found.append(A[ok])
        drawn += len(A)
    S = np.vstack(found)
    return None if len(S) < METRIC_MIN else S


@functools.cache
def _stable_scale(stiffness: tuple, length: float, moment_max: float,
                  force_max: float, load: tuple = ()) -> tuple:
    S = _stable_samples(stiffness, length, moment_max, force_max, load)
    if S is None:
        return (1.0,) * 6
    sigma_m = float(np.sqrt(np.mean(S[:, :3] ** 2)))
    sigma_f = float(np.sqrt(np.mean(S[:, 3:] ** 2)))
    if not (sigma_m > 0 and sigma_f > 0):
        return (1.0,) * 6
    lam = sigma_f / sigma_m
    return (lam,) * 3 + (1.0,) * 3


@functools.cache
def _stable_range(stiffness: tuple, length: float, moment_max: float, force_max: float,
                  load: tuple, w: tuple) -> float | None:
    S = _stable_samples(stiffness, length, moment_max, force_max, load)
    if S is None:
        return None
    fc = FreeConf(_rod(stiffness, length, load))
    chart = Chart(moment_max, force_max, w)
    h, wa, extent = chart.half_widths, chart.w, chart.extent
    rng = np.random.default_rng(METRIC_SEED + 1)
    for k in range(1, RANGE_LADDER + 1):
        r = extent * 2.0 ** -k
        D = rng.normal(size=S.shape)
        D /= np.linalg.norm(D, axis=1)[:, None]
        P = S + r * D / wa
        inside = np.all(np.abs(P) <= h, axis=1)
        ok = np.zeros(len(P), dtype=bool)
        if inside.any():
            ok[inside] = fc.check_batch(P[inside])[0]
        if ok.mean() >= RANGE_STABLE:
            return r
    return None


class Proposal:
    """Milestone candidates near valid states: a kernel density estimate of the free set,
    Gaussians of standard deviation ``sd`` (per chart coordinate) at ``centres``, drawn inside
    the box. The valid-state sampler (``validity.BatchValidStateSampler``) draws a share of its
    candidates from it and adds the valid ones among its uniform candidates as centres, and
    its samples near the query's start and goal (the query bias), so that draws around these
    lead out of a thin part of the free set towards the rest.

    Why. Only 1.3-5.5 % of the paper's box is stable (c = (1, 2, 0.6) to (2, 1, 1);
    ``scripts/bench_proposal.py``), so a uniform sampler checks 20-80 states per valid
    milestone. Started at the metric's stable samples, with sd the tree planners' range /
    sqrt(6) in y (a draw lands about one range from its centre), 60-80 % of the draws are
    stable. The centres are uniform samples of
    the stable (then the free) set, so the draws follow its shape, thin far parts included;
    every draw is still checked by FREECONF, and the uniform share keeps every state of the box
    at a positive density.
    """

    def __init__(self, centres: np.ndarray, sd: np.ndarray, half_widths: np.ndarray):
        self.centres = np.asarray(centres, dtype=float)
        self.sd = np.asarray(sd, dtype=float)
        self.h = np.asarray(half_widths, dtype=float)

    def copy(self) -> Proposal:
        """The same proposal with centres of its own (``add`` does not touch this one)."""
        return Proposal(self.centres, self.sd, self.h)

    def add(self, points: np.ndarray) -> None:
        """More centres (k, 6): valid states drawn uniformly from the box, or by the query bias."""
        if len(points):  # at most once per batch of candidates
            self.centres = np.vstack([self.centres, points])

    def draw(self, rng: np.random.Generator, k: int) -> np.ndarray:
        """Up to k draws (m, 6), those outside the box dropped."""
        C = self.centres
        G = C[rng.integers(len(C), size=k)] + rng.standard_normal((k, C.shape[1])) * self.sd
        return G[np.all(np.abs(G) <= self.h, axis=1)]


def _key(rod: Rod, moment_max: float, force_max: float) -> tuple:
    """The arguments of the cached functions above for a rod and box: (stiffness, length,
    moment_max, force_max, load), load the base-frame weight with weight, else ()."""
    load = () if rod.weightless else tuple(rod.load.tolist())
    return (tuple(float(x) for x in rod.stiffness), float(rod.length), float(moment_max),
            float(force_max), load)


def stable_proposal(rod: Rod, moment_max: float, force_max: float, w) -> Proposal | None:
    """The milestone sampler's :class:`Proposal` for the rod and box, planned in y = w a: the
    metric's stable samples as centres, sd = tree_range / sqrt(6) in y; None if there are too
    few stable samples or no tree range."""
    S = _stable_samples(*_key(rod, moment_max, force_max))
    r = tree_range(rod, moment_max, force_max, w)
    if S is None or r is None:
        return None
    sd = r / np.sqrt(S.shape[1]) / np.asarray(w, dtype=float)
    return Proposal(S, sd, box_half_widths(moment_max, force_max))


def chart_scale(rod: Rod, moment_max: float, force_max: float,
                metric: str = "stable") -> np.ndarray:
    """(6,) w of the planning coordinates y = w a (module docstring); ``metric`` "chart": 1."""
    if metric == "chart":
        return np.ones(6)
    if metric != "stable":
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    return np.array(_stable_scale(*_key(rod, moment_max, force_max)))


def tree_range(rod: Rod, moment_max: float, force_max: float, w) -> float | None:
    """The tree planners' range in y = w a (module docstring), or None (too few stable
    samples, or none of the ladder's distances is short enough)."""
    return _stable_range(*_key(rod, moment_max, force_max),
                         tuple(float(x) for x in np.asarray(w, dtype=float)))


def set_tree_range(planner, name: str, params: dict, run) -> None:
    """With local connection A and the stable metric (``run``: the plan's ``solve._Run``): a
    planner of ``RANGE_PLANNERS`` whose ``range`` the user did not set gets ``run.tree_range``
    (OMPL's default is a fifth of the space's extent)."""
    from .registry import set_params

    r = run.tree_range
    if (r is None or run.local_connection != "A" or "range" in params
            or name not in RANGE_PLANNERS):
        return
    set_params(planner, name, {"range": r})
