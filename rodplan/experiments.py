"""The paper's Figure 7: how often do straight lines in A and in B connect two stable samples?

Pairs of valid samples (stable, and free of self-collision when the rod has a radius) are
drawn uniformly from the sampling box by rejection (:func:`sample_valid`), and for each pair

* A-connection: the straight line in the chart, FREECONF at points no farther apart than
  ``resolution`` (:func:`a_connected_early_exit`, stopping at the first invalid point);
* B-connection: paper section 5.5, :func:`rodplan.connect.b_connect` with the looser
  continuation tolerances ``B_OPTIONS`` (corrector to 1e-6, tips at rtol 1e-7, stability at
  FREECONF's tolerance at every accepted point) and, with a radius, self-collision at points
  of alpha no farther apart than ``resolution``, as for A (:class:`CollisionFree`: stability
  between the accepted points is guaranteed by the continuation, see b_connect);

are tried. The success probability is reported against three distances (paper section 6.2):
in A, |a' - a|; in B, sqrt(theta^2 + v.v) of b^-1 b'; in U, 1/2 int_0^L |u' - u|^2 ds.

Reproducibility: the pairs are drawn in chunks of ``CHUNK`` pairs, chunk k from its own random
stream ``SeedSequence(seed, spawn_key=(k,))``, and each pair's outcome depends only on the pair,
so a run is a function of (seed, pairs, rod, box, resolution), whatever the number and kind of
workers; a run of n pairs is the first n pairs of a longer run with the same seed. The chunks
are a :class:`rodplan.jobs.Job` (:func:`connection_job`): they run on local processes (the numba
kernel holds the GIL) or a Dask cluster, their results are written to the output directory as
they arrive and a run can be resumed (:mod:`rodplan.jobs`).

A sweep: several stiffness triples in one run, chunk k of every rod from the same stream k, so
each rod's rows are those of a run of that rod alone; the rows gain the columns c1, c2, c3.
"""

from __future__ import annotations

import csv
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from . import checks
from .connect import b_connect, default_resolution, distance_b, line_valid
from .errors import InvalidInputError
from .freeconf import FreeConf
from .jobs import Job, run_job
from .mechanics import Rod
from .tolerances import (
    PAPER_FORCE_MAX,
    PAPER_MOMENT_MAX,
    STRAIN_RTOL,
    VERDICT_RTOL,
    box_half_widths,
)

CSV_HEADER = [
    "a1", "a2", "a3", "a4", "a5", "a6", "b1", "b2", "b3", "b4", "b5", "b6",
    "distance_a", "distance_b", "distance_u", "a_connected", "b_connected",
]
#: the columns a sweep over several rods adds to connection.csv: each row's stiffness
SWEEP_COLUMNS = ["c1", "c2", "c3"]
#: columns of ``ConnectionResult.times``: seconds per pair spent on each part
TIME_PARTS = ("sample", "A", "B", "U")
#: pairs per task (fixed: the random streams depend on it, see the module docstring)
CHUNK = 16
#: nodes for the distance in U (Simpson's rule on an even number of intervals)
U_NODES = 129
#: integration tolerance of the strains for the distance in U
U_RTOL = STRAIN_RTOL
#: b_connect's options here: corrector and integration tolerances of the continuation, and
#: FREECONF's verdict tolerance at the accepted points (the verdicts agree with b_connect's
#: defaults, 1e-10 / 1e-9 / 1e-9, on 300 of 300 pairs of the paper's box; 5x faster)
B_OPTIONS = {"tol": 1e-6, "rtol": 1e-7, "verdict_rtol": VERDICT_RTOL}
#: box draws per rejection-sampling batch (about 2 % of the paper's box is stable)
SAMPLE_BATCH = 1024
#: sample_valid gives up after this many batches in a row without a valid sample: in the
#: paper's box a batch holds about 20 valid samples, so 100 empty batches in a row (102,400
#: draws) mean the settings leave (almost) nothing valid (a radius as long as the rod, a
#: stiffness so low that every shape winds up) rather than bad luck
SAMPLE_MAX_EMPTY = 100


@dataclass(frozen=True)
class Box:
    """The sampling box of paper section 6.1: |a1..a3| <= moment_max, |a4..a6| <= force_max."""

    moment_max: float = PAPER_MOMENT_MAX
    force_max: float = PAPER_FORCE_MAX

    @property
    def high(self) -> np.ndarray:
        return box_half_widths(self.moment_max, self.force_max)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(-self.high, self.high, size=(n, 6))


@dataclass(frozen=True)
class ConnectionResult:
    """A run of the experiment.

    rows: (pairs, 17) in the columns of CSV_HEADER; times: (pairs, 4) seconds per pair for
    TIME_PARTS (sampling: the chunk's sampling time shared by its pairs); wall_s: the run's
    wall time [s]; the settings it ran with.
    """

    rows: np.ndarray
    times: np.ndarray
    wall_s: float
    seed: int
    stiffness: tuple
    radius: float
    length: float
    resolution: float
    processes: int
    box: Box = field(default_factory=Box)
    #: where the chunks ran, and (chunks found from an earlier run, chunks computed now)
    where: str = "this process"
    chunks: tuple = (0, 0)
    #: the rods' weight per unit length (gravity along -z of the base frame)
    weight: float = 0.0

    @property
    def a_rate(self) -> float:
        return float(np.mean(self.rows[:, 15]))

    @property
    def b_rate(self) -> float:
        return float(np.mean(self.rows[:, 16]))


def make_freeconf(rod: Rod) -> FreeConf:
    """FREECONF with self-collision when the rod has a radius (no obstacles)."""
    if rod.radius > 0.0:
        from .collision import RodCollision

        return FreeConf(rod, RodCollision(rod.radius, rod.length, [], np.eye(4)))
    return FreeConf(rod)


def sample_valid(fc: FreeConf, box: Box, n: int, rng: np.random.Generator,
                 batch: int = SAMPLE_BATCH) -> np.ndarray:
    """n chart points drawn uniformly from the box and kept only if FREECONF holds and
    Theorem 7 holds again at ``b_connect``'s tolerance (``Rod.tip_and_jacobian``, rtol 1e-9:
    FREECONF's faster verdict misses a close pair of conjugate points in about 1 of 500
    stable samples)."""
    out = []
    have = empty = 0
    while have < n:
        A = box.sample(rng, batch)
        ok, _ = fc.check_batch(A)
        A = A[ok]
        if len(A):
            A = A[fc.rod.tip_and_jacobian(A)[0]]
        empty = 0 if len(A) else empty + 1
        if empty >= SAMPLE_MAX_EMPTY:
            r = fc.rod
            raise InvalidInputError(
                f"no valid sample in {SAMPLE_MAX_EMPTY * batch} draws from the box in a row "
                f"(stiffness {','.join(f'{c:g}' for c in r.stiffness)}, radius {r.radius:g}, "
                f"length {r.length:g}): with these settings valid configurations are absent "
                "or too rare to sample")
        out.append(A)
        have += len(A)
    return np.concatenate(out)[:n]


def a_connected_early_exit(fc: FreeConf, a, b, resolution: float, chunk: int = 64) -> bool:
    """A-connection of two valid points: the straight line's points (``connect.line_points``,
    end points excluded, they are valid), checked in order from a in chunks, stopping at the
    first invalid one."""
    return line_valid(lambda P: fc.check_batch(P)[0], a, b, resolution, ends=False,
                      chunk=chunk)


def strains(rod: Rod, a, n: int = U_NODES, rtol: float = U_RTOL) -> np.ndarray:
    """(n, 3) strains at n nodes evenly spaced on [0, L] (``Rod.strains``)."""
    return rod.strains(np.asarray(a, dtype=float), n, rtol)


def distance_u(rod: Rod, a, b, n: int = U_NODES) -> float:
    """1/2 int_0^L |u_b - u_a|^2 ds (Simpson's rule on n nodes)."""
    from scipy.integrate import simpson

    du = strains(rod, b, n) - strains(rod, a, n)
    return 0.5 * float(simpson(np.sum(du * du, axis=1), x=np.linspace(0.0, rod.length, n)))


def centre_lines(rod: Rod, A, n: int, rtol: float = VERDICT_RTOL) -> np.ndarray:
    """(k, n, 3) centre lines of chart points A (k, 6) at n nodes (``Rod.centre_lines``)."""
    return rod.centre_lines(np.asarray(A, dtype=float).reshape(-1, 6), n, rtol)


class CollisionFree:
    """(k, 6) -> (free of collision (k,), None) for points known to be stable: the centre
    lines of :func:`centre_lines` through FREECONF's collision checker, at FREECONF's node
    count. B-connection's test between the continuation's points (whose stability the
    continuation guarantees)."""

    def __init__(self, fc: FreeConf):
        if fc.collision is None:
            raise InvalidInputError("CollisionFree needs a FreeConf with a collision checker")
        self.fc = fc

    def __call__(self, A):
        A = np.asarray(A, dtype=float).reshape(-1, 6)
        pos = centre_lines(self.fc.rod, A, self.fc.nodes_for(A))
        return ~np.asarray(self.fc.collision.collides_batch(pos), dtype=bool), None


def chunk_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of chunk ``index`` (module docstring)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(index),)))


# ---- the work of one chunk (in a worker process, a Dask worker, or this process) ----
_W = threading.local()  # per thread: {setup: (rod, FreeConf)}


def _setup(setup):
    """(rod, FreeConf, resolution, box) of setup = (stiffness, radius, length, resolution,
    box[, weight]), made once per worker thread (a weight: gravity along -z of the base frame,
    the base horizontal)."""
    cache = getattr(_W, "cache", None)
    if cache is None:
        cache = _W.cache = {}
    if setup not in cache:
        stiffness, radius, length, resolution, box, *weight = setup
        rod = Rod(stiffness, radius, length, weight=weight[0] if weight else 0.0)
        cache[setup] = (rod, make_freeconf(rod), resolution, box)
    return cache[setup]


def connection_chunk(shared, task) -> dict:
    """One chunk: shared = the rods' setups, task = (rod index, seed, chunk index, pairs) ->
    {"rows": (pairs, 17), "times": (pairs, 4)} as lists (the chunk file's content)."""
    j, seed, index, n = task
    rod, fc, res, box = _setup(shared[j])
    t0 = time.perf_counter()
    P = sample_valid(fc, box, 2 * n, chunk_rng(seed, index)).reshape(n, 2, 6)
    t_sample = (time.perf_counter() - t0) / n
    check_batch = CollisionFree(fc) if rod.radius > 0 else None
    rows = np.empty((n, 17))
    times = np.empty((n, 4))
    for k, (a, b) in enumerate(P):
        t0 = time.perf_counter()
        a_ok = a_connected_early_exit(fc, a, b, res)
        t1 = time.perf_counter()
        b_ok = b_connect(rod, a, b, check_batch=check_batch, resolution=res,
                         **B_OPTIONS).connected
        tips = rod.tip(np.stack([a, b]))
        d_b = distance_b(tips[0], tips[1])
        t2 = time.perf_counter()
        d_u = distance_u(rod, a, b)
        t3 = time.perf_counter()
        rows[k, :6] = a
        rows[k, 6:12] = b
        rows[k, 12] = np.linalg.norm(b - a)
        rows[k, 13] = d_b
        rows[k, 14] = d_u
        rows[k, 15] = float(a_ok)
        rows[k, 16] = float(b_ok)
        times[k] = (t_sample, t1 - t0, t2 - t1, t3 - t2)
    return {"rows": rows.tolist(), "times": times.tolist()}


def check_settings(pairs, stiffness, radius) -> tuple[int, tuple, float]:
    """Validated (pairs, stiffness, radius); InvalidInputError naming the bad one."""
    n = checks.integer(pairs, "`pairs`", low=1)
    c = checks.stiffness(stiffness, "`stiffness`")
    r = checks.number(radius, "`radius`", strict=False)
    return n, tuple(float(x) for x in c), r


def connection_job(pairs: int, seed: int, stiffness=(1.0, 1.0, 1.0), radius: float = 0.0,
                   length: float = 1.0, box: Box | None = None,
                   resolution: float | None = None, weight: float = 0.0) -> Job:
    """The experiment as a :class:`rodplan.jobs.Job`: ``pairs`` pairs per rod, chunks of
    ``CHUNK`` pairs, chunk k of every rod from ``chunk_rng(seed, k)`` (so each rod's rows are
    those of a run of that rod alone). ``stiffness``: one triple, or a list of triples (a
    sweep). ``weight``: the rods' weight per unit length, gravity along -z of the base frame
    (the base horizontal; 0: the paper's weightless rod)."""
    weight = checks.number(weight, "`weight`", strict=False)
    several = np.ndim(stiffness) == 2
    triples = list(stiffness) if several else [stiffness]
    if several and not triples:
        raise InvalidInputError("`stiffness` must hold at least one triple, got []")
    setups, checked = [], []
    for c in triples:
        pairs, c, radius = check_settings(pairs, c, radius)
        rod = Rod(c, radius, length, weight=weight)
        res = (default_resolution(rod) if resolution is None
               else checks.number(resolution, "`resolution`"))
        box = box or Box()
        # a weightless setup keeps its old form (and so its chunk files and manifest)
        setups.append((c, radius, float(length), res, box) + ((weight,) if weight else ()))
        checked.append(c)
    if len(set(checked)) < len(checked):
        raise InvalidInputError(f"`stiffness`: a triple is given twice in {checked}")
    seed = checks.seed(seed, "`seed`")
    chunks = [(j, seed, k, min(CHUNK, pairs - k * CHUNK))
              for j in range(len(setups)) for k in range((pairs + CHUNK - 1) // CHUNK)]
    params = {"experiment": "connection", "pairs": pairs, "seed": seed,
              "stiffness": [list(c) for c in checked], "radius": radius,
              "length": float(length), "box": [box.moment_max, box.force_max],
              "resolution": [s[3] for s in setups], "chunk": CHUNK}
    if weight:
        params["weight"] = weight
    return Job("connection", connection_chunk, tuple(setups), chunks, params,
               sizes=[t[3] for t in chunks], unit="pair", decode=_decode_chunk)


def _decode_chunk(result: dict) -> tuple[np.ndarray, np.ndarray]:
    return (np.array(result["rows"], dtype=float).reshape(-1, 17),
            np.array(result["times"], dtype=float).reshape(-1, 4))


def run_connection(pairs: int, seed: int, stiffness=(1.0, 1.0, 1.0), radius: float = 0.0,
                   length: float = 1.0, box: Box | None = None,
                   resolution: float | None = None, processes: int | None = None,
                   progress: bool = True, out_dir: str | None = None,
                   cluster: str | None = None, resume: bool = False,
                   weight: float = 0.0) -> ConnectionResult:
    """Run the experiment (module docstring) with :func:`rodplan.jobs.run_job`: on
    ``processes`` processes (default: the machine's cores, at most 2; 1 runs in this process)
    or on the Dask cluster at ``cluster``; chunk files in ``out_dir`` (``resume``: keep those
    of an interrupted run). Progress bar on stderr. With several stiffness triples the rows
    gain the columns c1, c2, c3 (rod after rod) and ``stiffness`` is the tuple of triples."""
    job = connection_job(pairs, seed, stiffness, radius, length, box, resolution, weight)
    if processes is not None:
        processes = checks.integer(processes, "`processes`", low=1)
    run = run_job(job, out_dir, processes=processes, cluster=cluster, resume=resume,
                  progress=progress)
    setups = job.shared
    rows, times = [], []
    for (j, *_), (block, t) in zip(job.chunks, run.results, strict=True):
        if len(setups) > 1:
            block = np.hstack([block, np.tile(setups[j][0], (len(block), 1))])
        rows.append(block)
        times.append(t)
    one = len(setups) == 1
    return ConnectionResult(
        rows=np.concatenate(rows), times=np.concatenate(times), wall_s=run.wall_s,
        seed=int(seed), stiffness=setups[0][0] if one else tuple(s[0] for s in setups),
        radius=setups[0][1], length=float(length),
        resolution=setups[0][3] if one else tuple(s[3] for s in setups),
        processes=run.workers, box=setups[0][4], where=run.where, weight=float(weight),
        chunks=(len(run.reused), len(run.computed)))


def success_by_distance(dist: np.ndarray, ok: np.ndarray, bins: np.ndarray):
    """Per bin: (centres, success fraction (nan where empty), counts)."""
    idx = np.clip(np.digitize(dist, bins) - 1, 0, len(bins) - 2)
    counts = np.bincount(idx, minlength=len(bins) - 1)
    hits = np.bincount(idx, weights=ok.astype(float), minlength=len(bins) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(counts > 0, hits / np.maximum(counts, 1), np.nan)
    return 0.5 * (bins[1:] + bins[:-1]), frac, counts


DISTANCES = ((12, "A"), (13, "B"), (14, "U"))


def claim_bins(rows: np.ndarray, nbins: int = 12, min_count: int = 20):
    """The bins claim_check compares: [(space, lo, hi, pairs, A rate, B rate)] for bins of
    equal counts (quantiles) of each distance with at least ``min_count`` pairs."""
    out = []
    for col, name in DISTANCES:
        d = rows[:, col]
        bins = np.unique(np.quantile(d, np.linspace(0, 1, nbins + 1)))
        if len(bins) < 2:
            continue
        _, fa, n = success_by_distance(d, rows[:, 15] > 0.5, bins)
        _, fb, _ = success_by_distance(d, rows[:, 16] > 0.5, bins)
        for k in range(len(n)):
            if n[k] >= min_count:
                out.append((name, bins[k], bins[k + 1], int(n[k]), fa[k], fb[k]))
    return out


def claim_check(rows: np.ndarray, nbins: int = 12, min_count: int = 20) -> list[str]:
    """Where A-connection is less likely than B-connection (bins with >= min_count pairs).

    Returns human-readable lines; empty when the paper's claim holds in every such bin. The
    comparison allows for sampling noise: a bin fails only if the B rate exceeds the A rate by
    more than two standard errors of the difference.
    """
    lines = []
    for name, lo, hi, n, fa, fb in claim_bins(rows, nbins, min_count):
        se = np.sqrt((fa * (1 - fa) + fb * (1 - fb)) / n)
        if fb - fa > 2 * se:
            lines.append(f"distance in {name} {lo:.3g}..{hi:.3g}: A {fa:.3f} < B {fb:.3f} "
                         f"({n} pairs)")
    return lines


def write_csv(path: str, rows: np.ndarray) -> None:
    """connection.csv (header ``CSV_HEADER``) at ``path``; rows of a sweep (20 columns) add
    the columns of SWEEP_COLUMNS (written into write_outputs' fresh directory)."""
    header = CSV_HEADER + (SWEEP_COLUMNS if rows.shape[1] == 20 else [])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([repr(float(x)) for x in r[:15]] + [int(r[15]), int(r[16])]
                       + [repr(float(x)) for x in r[17:]])


def read_csv(path: str) -> np.ndarray:
    """connection.csv -> (pairs, 17) in the columns of CSV_HEADER, or (pairs, 20) for a sweep
    (the rod's stiffness in the last three columns)."""
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        if header not in (CSV_HEADER, CSV_HEADER + SWEEP_COLUMNS):
            raise InvalidInputError(f"{path}: not a connection.csv (header {header})")
        return np.array([[float(x) for x in row] for row in r]).reshape(-1, len(header))


def rods_of(rows: np.ndarray) -> list[tuple[tuple, np.ndarray]]:
    """[(stiffness, that rod's rows (k, 17))] of a sweep's rows (20 columns), in the order the
    rods first appear; [((), rows)] for the rows of one rod."""
    if rows.shape[1] == 17:
        return [((), rows)]
    out = []
    for c in dict.fromkeys(map(tuple, rows[:, 17:20])):
        keep = np.all(rows[:, 17:20] == c, axis=1)
        out.append((tuple(float(x) for x in c), rows[keep, :17]))
    return out


def wilson_interval(k: np.ndarray, n: np.ndarray, z: float = 1.96):
    """(lo, hi) of the Wilson score interval of a binomial fraction k / n (nan where n = 0)."""
    k, n = np.asarray(k, float), np.asarray(n, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        den = 1 + z * z / n
        mid = (p + z * z / (2 * n)) / den
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return mid - half, mid + half


_LABELS = {"A": r"distance in $\mathcal{A}$:  $|a' - a|$",
           "B": r"distance in $\mathcal{B}$:  $\sqrt{\theta^2 + v^T v}$",
           "U": r"distance in $\mathcal{U}$:  $\frac{1}{2}\int_0^1 |u' - u|^2\,dt$"}


def _panel(ax, rows: np.ndarray, col: int, nbins: int, hist: bool = True) -> list:
    """P(A) and P(B) against the distance in column ``col`` of ``rows`` (bins of equal width
    up to the 99.5th percentile, 95 % Wilson intervals), over the distance's histogram;
    returns the legend handles."""
    d = rows[:, col]
    hi = float(np.quantile(d, 0.995)) if len(d) > 20 else float(d.max())
    bins = np.linspace(0.0, hi if hi > 0 else 1.0, nbins + 1)
    keep = d <= bins[-1]
    c, fa, n = success_by_distance(d[keep], rows[keep, 15] > 0.5, bins)
    _, fb, _ = success_by_distance(d[keep], rows[keep, 16] > 0.5, bins)
    if hist:
        ax2 = ax.twinx()
        ax2.bar(c, n, width=0.92 * (bins[1] - bins[0]), color="0.86", zorder=0)
        ax2.set_ylabel("pairs per bin", color="0.4")
        ax2.tick_params(axis="y", colors="0.4")
        ax2.set_ylim(0, 1.1 * max(1, n.max()))
        ax.set_zorder(ax2.get_zorder() + 1)
        ax.patch.set_visible(False)
    show = n >= 5  # too few pairs for a fraction to mean anything
    handles = []
    for f, style, color, lab in (
            (fa, "o-", "tab:blue", r"A-connection (straight line in $\mathcal{A}$)"),
            (fb, "^-", "tab:orange", r"B-connection (straight line in $\mathcal{B}$)")):
        lo, up = wilson_interval(f * n, n)
        err = np.clip([(f - lo)[show], (up - f)[show]], 0.0, None)
        h = ax.errorbar(c[show], f[show], yerr=err, fmt=style,
                        color=color, ms=5, capsize=2, lw=1.4, elinewidth=0.9, label=lab)
        handles.append(h)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlim(bins[0], bins[-1])
    ax.grid(alpha=0.3)
    return handles


def _save(fig, path: str) -> None:
    import matplotlib.pyplot as plt

    from .plots import _save as save_png

    try:
        save_png(fig, path, dpi=110)
    finally:
        plt.close(fig)


def plot_connection(path: str, rows: np.ndarray, nbins: int = 15) -> None:
    """Three panels like the paper's Fig. 7: the success probability of A- and B-connection
    against the distance in A, B and U (bins of equal width up to the 99.5th percentile; each
    point is the fraction of its bin's pairs, with a 95 % Wilson interval), over the histogram
    of the distance. The rows of a sweep (20 columns): :func:`plot_sweep`."""
    if rows.shape[1] == 20:
        return plot_sweep(path, rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.8), constrained_layout=True)
    handles = []
    for ax, (col, name) in zip(axes, DISTANCES, strict=True):
        handles = _panel(ax, rows, col, nbins)
        ax.set_xlabel(_LABELS[name])
        ax.set_ylabel("probability of connection")
    handles.append(Patch(color="0.86", label="histogram of the distance (right axis)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3, frameon=False)
    a_rate, b_rate = rows[:, 15].mean(), rows[:, 16].mean()
    fig.suptitle(f"Local connection between random valid pairs: {len(rows)} pairs, "
                 f"A-connected {100 * a_rate:.1f} %, B-connected {100 * b_rate:.1f} % "
                 "(bars: 95 % intervals)")
    _save(fig, path)


def plot_sweep(path: str, rows: np.ndarray, nbins: int = 12) -> None:
    """A sweep over rods (rows with the stiffness columns): one row of panels per rod, P(A)
    and P(B) against the distance in A, B and U, as in :func:`plot_connection`; each rod's
    overall rates and the claim's verdict in its row's title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    rods = rods_of(rows)
    fig, axes = plt.subplots(len(rods), 3, figsize=(13, 0.6 + 2.9 * len(rods)),
                             constrained_layout=True, squeeze=False)
    handles = []
    for i, (c, r) in enumerate(rods):
        fails, bins = claim_check(r), claim_bins(r)
        verdict = ("too few pairs" if not bins else "claim holds in all "
                   f"{len(bins)} bins" if not fails else f"claim fails in {len(fails)} of "
                   f"{len(bins)} bins")
        for ax, (col, name) in zip(axes[i], DISTANCES, strict=True):
            handles = _panel(ax, r, col, nbins)
            if i == len(rods) - 1:
                ax.set_xlabel(_LABELS[name])
        axes[i, 0].set_ylabel("P(connection)")
        axes[i, 1].set_title(
            f"stiffness {','.join(f'{x:g}' for x in c)}: {len(r)} pairs, "
            f"A {100 * r[:, 15].mean():.1f} %, B {100 * r[:, 16].mean():.1f} %; {verdict}",
            fontsize=10)
    handles.append(Patch(color="0.86", label="histogram of the distance (right axis)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle(f"Local connection per rod (c1, c2, c3): {len(rods)} rods, bars 95 % intervals")
    _save(fig, path)


def write_outputs(out_dir: str, result: ConnectionResult) -> list[str]:
    """DIR/connection.csv and DIR/connection.png, one set (:func:`rodplan.atomic.write_set`)."""
    from .atomic import write_set

    return write_set(out_dir, {
        "connection.csv": lambda p: write_csv(p, result.rows),
        "connection.png": lambda p: plot_connection(p, result.rows),
    })
