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
so a run is a function of (seed, pairs, rod, box, resolution), whatever the number of
processes; a run of n pairs is the first n pairs of a longer run with the same seed. Work is
spread over processes (the numba kernel holds the GIL), one chunk per task.
"""

from __future__ import annotations

import csv
import multiprocessing as mp
import os
import signal
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from . import checks
from .connect import a_line, b_connect, default_resolution, distance_b
from .errors import InvalidInputError
from .freeconf import FreeConf
from .mechanics import Rod
from .mechanics.rod import VERDICT_RTOL

CSV_HEADER = [
    "a1", "a2", "a3", "a4", "a5", "a6", "b1", "b2", "b3", "b4", "b5", "b6",
    "distance_a", "distance_b", "distance_u", "a_connected", "b_connected",
]
#: columns of ``ConnectionResult.times``: seconds per pair spent on each part
TIME_PARTS = ("sample", "A", "B", "U")
#: pairs per task (fixed: the random streams depend on it, see the module docstring)
CHUNK = 16
#: nodes for the distance in U (Simpson's rule on an even number of intervals)
U_NODES = 129
#: integration tolerance of the strains for the distance in U
U_RTOL = 1e-8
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

    moment_max: float = 2 * np.pi
    force_max: float = 100.0

    @property
    def high(self) -> np.ndarray:
        return np.array([self.moment_max] * 3 + [self.force_max] * 3)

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
    """A-connection of two valid points: the straight line's points no farther apart than
    ``resolution`` (end points excluded, they are valid), checked in order from a in chunks,
    stopping at the first invalid one."""
    d = float(np.linalg.norm(np.asarray(b) - np.asarray(a)))
    n = max(2, int(np.ceil(d / resolution)) + 1)
    line = a_line(a, b, n)[1:-1]
    for i in range(0, len(line), chunk):
        ok, _ = fc.check_batch(line[i:i + chunk])
        if not np.all(ok):
            return False
    return True


def strains(rod: Rod, a, n: int = U_NODES, rtol: float = U_RTOL) -> np.ndarray:
    """(n, 3) strains u = (m1/c1, m2/c2, m3/c3) at n nodes evenly spaced on [0, L].

    Eq. (24) for mu alone (no pose, no verdict), the kernel's dense output at the nodes; the
    same strains as ``Rod.equilibrium(a, n).strain``, several times faster.
    """
    from .mechanics import kernel as k

    u = rod.to_unit(np.asarray(a, dtype=float)[None, :])[0]
    t = np.linspace(0.0, 1.0, int(n))
    out = np.empty((int(n), 3))
    st = k.integrate(u, 1.0 / rod.stiffness, rtol, rtol * 1e-2, 0, t, 0, 3, np.empty(k.NY), out,
                     np.zeros(4), np.empty(0))
    if st == k.FAILED:
        from .errors import IntegrationError

        raise IntegrationError(f"integration failed for a = {np.asarray(a).tolist()}")
    return out / rod.stiffness / rod.length


def distance_u(rod: Rod, a, b, n: int = U_NODES) -> float:
    """1/2 int_0^L |u_b - u_a|^2 ds (Simpson's rule on n nodes)."""
    from scipy.integrate import simpson

    du = strains(rod, b, n) - strains(rod, a, n)
    return 0.5 * float(simpson(np.sum(du * du, axis=1), x=np.linspace(0.0, rod.length, n)))


def centre_lines(rod: Rod, A, n: int, rtol: float = VERDICT_RTOL) -> np.ndarray:
    """(k, n, 3) centre lines of chart points A (k, 6) at n nodes, in the base frame: eq. (25)
    without the verdict (FREECONF's positions, ``Rod.shapes``, come with it, at this rtol)."""
    from .mechanics import kernel as k

    U = rod.to_unit(np.asarray(A, dtype=float).reshape(-1, 6))
    t = np.linspace(0.0, 1.0, int(n))
    out = np.empty((len(U), int(n), 3))
    y_end, info, conj = np.empty(k.NY), np.zeros(4), np.empty(0)
    ci = 1.0 / rod.stiffness
    for i, u in enumerate(U):
        if k.integrate(u, ci, rtol, rtol * 1e-3, k.OPT_POSE, t, k.I_P, k.I_P + 3, y_end, out[i],
                       info, conj) == k.FAILED:
            from .errors import IntegrationError

            raise IntegrationError(f"integration failed for a = {A[i].tolist()}")
    return out * rod.length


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


# ---- the work of one chunk (in a worker process, or in this one) ----
_W: dict = {}


def _init_worker(stiffness, radius, length, resolution, box):
    if mp.parent_process() is not None:
        # Ctrl-C reaches every process of the terminal's group: the parent alone handles it
        # (and terminates the pool), instead of each worker printing a traceback
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    rod = Rod(stiffness, radius, length)
    _W.update(rod=rod, fc=make_freeconf(rod), res=resolution, box=box)


def _run_chunk(task) -> tuple[np.ndarray, np.ndarray]:
    """task = (seed, chunk index, pairs): the chunk's rows (pairs, 17) and times (pairs, 4)."""
    seed, index, n = task
    rod, fc, res, box = _W["rod"], _W["fc"], _W["res"], _W["box"]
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
    return rows, times


def check_settings(pairs, stiffness, radius) -> tuple[int, tuple, float]:
    """Validated (pairs, stiffness, radius); InvalidInputError naming the bad one."""
    n = checks.integer(pairs, "`pairs`", low=1)
    c = checks.stiffness(stiffness, "`stiffness`")
    r = checks.number(radius, "`radius`", strict=False)
    return n, tuple(float(x) for x in c), r


def run_connection(pairs: int, seed: int, stiffness=(1.0, 1.0, 1.0), radius: float = 0.0,
                   length: float = 1.0, box: Box | None = None,
                   resolution: float | None = None, processes: int | None = None,
                   progress: bool = True) -> ConnectionResult:
    """Run the experiment (module docstring) on ``processes`` processes (default: the
    machine's cores, at most 2; 1 runs in this process). Progress goes to stderr."""
    pairs, stiffness, radius = check_settings(pairs, stiffness, radius)
    seed = checks.seed(seed, "`seed`")
    box = box or Box()
    rod = Rod(stiffness, radius, length)
    resolution = (default_resolution(rod) if resolution is None
                  else checks.number(resolution, "`resolution`"))
    processes = (min(2, os.cpu_count() or 1) if processes is None
                 else checks.integer(processes, "`processes`", low=1))
    tasks = [(seed, k, min(CHUNK, pairs - k * CHUNK))
             for k in range((pairs + CHUNK - 1) // CHUNK)]
    processes = min(processes, len(tasks))
    init = (stiffness, radius, length, resolution, box)
    rows, times = [], []
    t0 = time.perf_counter()
    done = 0

    def collect(results) -> None:
        nonlocal done
        for r, t in results:
            rows.append(r)
            times.append(t)
            done += len(r)
            if progress:
                _progress(done, pairs, time.perf_counter() - t0)

    if processes == 1:
        saved = dict(_W)
        _init_worker(*init)
        try:
            collect(map(_run_chunk, tasks))
        finally:
            _W.clear()
            _W.update(saved)
    else:
        with _one_blas_thread():
            ctx = mp.get_context("spawn")
            with ctx.Pool(processes, initializer=_init_worker, initargs=init) as pool:
                collect(pool.imap(_run_chunk, tasks))
    if progress:
        sys.stderr.write("\n")
        sys.stderr.flush()
    return ConnectionResult(
        rows=np.concatenate(rows), times=np.concatenate(times),
        wall_s=time.perf_counter() - t0, seed=int(seed), stiffness=stiffness, radius=radius,
        length=float(length), resolution=resolution, processes=processes, box=box)


class _one_blas_thread:
    """Worker processes start with one BLAS thread (the work is many tiny 6x6 solves)."""

    VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

    def __enter__(self):
        self.saved = {v: os.environ.get(v) for v in self.VARS}
        for v in self.VARS:
            os.environ.setdefault(v, "1")

    def __exit__(self, *exc):
        for v, x in self.saved.items():
            if x is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = x


def _progress(done: int, total: int, elapsed: float) -> None:
    width = 30
    filled = int(width * done / total)
    eta = elapsed / done * (total - done) if done else 0.0
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} pairs "
                     f"{elapsed:6.1f} s elapsed, {eta:6.1f} s left")
    sys.stderr.flush()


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
    """connection.csv (header ``CSV_HEADER``) at ``path``."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_HEADER)
        for r in rows:
            w.writerow([repr(float(x)) for x in r[:15]] + [int(r[15]), int(r[16])])


def read_csv(path: str) -> np.ndarray:
    """connection.csv -> (pairs, 17) in the columns of CSV_HEADER."""
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        if header != CSV_HEADER:
            raise InvalidInputError(f"{path}: not a connection.csv (header {header})")
        return np.array([[float(x) for x in row] for row in r]).reshape(-1, 17)


def wilson_interval(k: np.ndarray, n: np.ndarray, z: float = 1.96):
    """(lo, hi) of the Wilson score interval of a binomial fraction k / n (nan where n = 0)."""
    k, n = np.asarray(k, float), np.asarray(n, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        den = 1 + z * z / n
        mid = (p + z * z / (2 * n)) / den
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return mid - half, mid + half


def plot_connection(path: str, rows: np.ndarray, nbins: int = 15) -> None:
    """Three panels like the paper's Fig. 7: the success probability of A- and B-connection
    against the distance in A, B and U (bins of equal width up to the 99.5th percentile; each
    point is the fraction of its bin's pairs, with a 95 % Wilson interval), over the histogram
    of the distance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.8), constrained_layout=True)
    labels = {"A": r"distance in $\mathcal{A}$:  $|a' - a|$",
              "B": r"distance in $\mathcal{B}$:  $\sqrt{\theta^2 + v^T v}$",
              "U": r"distance in $\mathcal{U}$:  $\frac{1}{2}\int_0^1 |u' - u|^2\,dt$"}
    handles = []
    for ax, (col, name) in zip(axes, DISTANCES, strict=True):
        d = rows[:, col]
        hi = float(np.quantile(d, 0.995)) if len(d) > 20 else float(d.max())
        bins = np.linspace(0.0, hi if hi > 0 else 1.0, nbins + 1)
        keep = d <= bins[-1]
        c, fa, n = success_by_distance(d[keep], rows[keep, 15] > 0.5, bins)
        _, fb, _ = success_by_distance(d[keep], rows[keep, 16] > 0.5, bins)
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
        ax.set_xlabel(labels[name])
        ax.set_ylabel("probability of connection")
        ax.grid(alpha=0.3)
    handles.append(Patch(color="0.86", label="histogram of the distance (right axis)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3, frameon=False)
    a_rate, b_rate = rows[:, 15].mean(), rows[:, 16].mean()
    fig.suptitle(f"Local connection between random valid pairs: {len(rows)} pairs, "
                 f"A-connected {100 * a_rate:.1f} %, B-connected {100 * b_rate:.1f} % "
                 "(bars: 95 % intervals)")
    try:
        fig.savefig(path, dpi=110, format="png")
    finally:
        plt.close(fig)


def write_outputs(out_dir: str, result: ConnectionResult) -> list[str]:
    """DIR/connection.csv and DIR/connection.png, one set (:func:`rodplan.atomic.write_set`)."""
    from .atomic import write_set

    return write_set(out_dir, {
        "connection.csv": lambda p: write_csv(p, result.rows),
        "connection.png": lambda p: plot_connection(p, result.rows),
    })
