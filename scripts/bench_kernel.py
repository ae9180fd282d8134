#!/usr/bin/env python
"""Speed benchmark of the rod mechanics kernel, as ratios to a baseline timed in the same run.

The baseline is what the paper's MATLAB code did (Bretl & McCarthy 2014, section 7): integrate
eqs. (24)-(26), (25) and (33) (mu, q = (R, p), M, J: 90 components) with an explicit Runge-Kutta
5(4) method at a loose tolerance, and decide Theorem 7 by event location on det J(t), stopping
at the first sign change. Here that is scipy's ``solve_ivp(method="RK45")`` (the same
Dormand-Prince pair as ode45) with a vectorised numpy right-hand side and a terminal ``events``
function on det J.

Samples are drawn uniformly from the paper's box |a1..a3| <= moment_max, |a4..a6| <= force_max
(2 pi and 100 by default). The measurements, one function each:

1. baseline: scipy RK45 + det J event, per-call wall time;
2. ``rod.is_stable(a)``, single calls from Python, and the ratio baseline / rodplan;
3. ``rod.is_stable(A)`` on a (k, 6) batch: states per second;
4. ``rod.tip(A)`` batch rate and ``rod.equilibrium(a)`` per call (for information);
5. ``import rodplan`` plus a first call in a fresh interpreter (numba cache warmed first);
6. agreement of the verdicts with the baseline on the baseline's samples (for information);
7. with ``--threads 1,2``: the batches' wall time on each kernel thread count
   (rodplan/threads.py), timed alternately, as speed-ups over the first count: the paper's box
   (``rod.stability``), stable states in batches as the planner's motion checks make them
   (``rod.shapes``, 32 and 4 rows) and ``rod.tip_and_jacobian``.

The process is pinned to one core (``--no-pin`` to keep the inherited affinity; ``--threads``
keeps it, and runs 1-6 on its first thread count), so every rate of 1-6 is a one-core rate.
Run from the repository root::

    python scripts/bench_kernel.py [--samples 2000] [--baseline-samples 50] [--json out.json]
    python scripts/bench_kernel.py --threads 1,2 --no-subprocess   # 1 against 2 threads
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import scipy
from scipy.integrate import solve_ivp

import rodplan
from rodplan.mechanics import _kernel
from rodplan.threads import set_threads

GOAL_RATIO = 500.0  # baseline / rodplan per single verdict call
GOAL_BATCH_RATE = 50_000.0  # states per second, one core
GOAL_FIRST_CALL_S = 2.0  # import + first call in a fresh interpreter


# ---------------------------------------------------------------- the baseline (scipy RK45)


def det_j_event(t, y):
    """det J(t), a terminal event (Theorem 7: the first zero of det J on (0, 1]).

    J(0) = 0, so det J vanishes at t = 0; there the function returns +1, the sign of det J just
    after 0, else scipy reports a terminal event at t = 0 on the first step.
    """
    if t <= 0.0:
        return 1.0
    return np.linalg.det(y[42:78].reshape(6, 6))


det_j_event.terminal = True


class ScipyBaseline:
    """The paper's method in scipy: RK45 on the 90-component system, terminal event on det J.

    State layout as the kernel's: y[0:6] mu, y[6:42] M, y[42:78] J, y[78:87] R, y[87:90] p, so
    that y[6:78].reshape(12, 6) is [M; J] and eq. (33) is one product with the 12 x 12 matrix
    [[F, 0], [G, H]], whose mu-dependent entries are a constant linear map of mu.
    """

    def __init__(self, stiffness, rtol: float, atol: float):
        c = np.asarray(stiffness, dtype=float)
        k1, k2, k3 = self.ci = 1.0 / c
        self.rtol = rtol
        self.atol = atol
        self._B = np.zeros((12, 12))
        # constant entries: F[1, 5] = 1, F[2, 4] = -1, G = diag(1/c, 0), H[4, 2] = 1, H[5, 1] = -1
        self._B[1, 5] = 1.0
        self._B[2, 4] = -1.0
        for i in range(3):
            self._B[6 + i, i] = self.ci[i]
        self._B[10, 8] = 1.0
        self._B[11, 7] = -1.0
        # mu-dependent entries (row, col of the 12 x 12 matrix, index of mu, coefficient)
        F = [(0, 1, 2, k3 - k2), (0, 2, 1, k3 - k2), (1, 0, 2, k1 - k3), (1, 2, 0, k1 - k3),
             (2, 0, 1, k2 - k1), (2, 1, 0, k2 - k1),
             (3, 1, 5, -k2), (3, 2, 4, k3), (3, 4, 2, k3), (3, 5, 1, -k2),
             (4, 0, 5, k1), (4, 2, 3, -k3), (4, 3, 2, -k3), (4, 5, 0, k1),
             (5, 0, 4, -k1), (5, 1, 3, k2), (5, 3, 1, k2), (5, 4, 0, -k1)]
        # H: -hat(u) on both diagonal blocks, u = mu[:3] / c
        uhat = [(0, 1, 2, k3), (0, 2, 1, -k2), (1, 0, 2, -k3), (1, 2, 0, k1),
                (2, 0, 1, k2), (2, 1, 0, -k1)]
        H = [(6 + r, 6 + s, m, v) for r, s, m, v in uhat]
        H += [(9 + r, 9 + s, m, v) for r, s, m, v in uhat]
        entries = F + H
        rows = np.array([e[0] for e in entries])
        cols = np.array([e[1] for e in entries])
        self._C = np.zeros((len(entries), 6))
        for n, (_, _, m, v) in enumerate(entries):
            self._C[n, m] = v
        self._Bf = self._B.reshape(-1)  # a view: entries set by flat index
        self._flat = rows * 12 + cols
        self._H = self._B[6:12, 6:12]
        self._S = np.zeros((4, 6))

    def rhs(self, t, y):
        """eqs. (24)-(26) for mu, (33) for M and J, (25) for q = (R, p): two matrix products.

        With H = H(mu) of Theorem 7 and H11 = H[:3, :3] = -hat(u), eq. (24) is the co-state
        equation mu' = -H^T mu, and eq. (25) is R' = R hat(u) = -R H11, p' = R e1; both come
        from one product S H with S = [[mu^T], [R, 0]] (4 x 6).
        """
        self._Bf[self._flat] = self._C @ y[:6]
        S = self._S
        S[0] = y[:6]
        S[1:, :3] = y[78:87].reshape(3, 3)
        dy = np.empty(90)
        # eq. (33): [M; J]' = [[F, 0], [G, H]] [M; J]
        dy[6:78] = (self._B @ y[6:78].reshape(12, 6)).ravel()
        P = S @ self._H
        P *= -1.0
        dy[0:6] = P[0]
        dy[78:87] = P[1:, :3].ravel()
        dy[87:90] = y[78:87:3]
        return dy

    def initial_state(self, a):
        y0 = np.zeros(90)
        y0[:6] = a
        y0[6:42] = np.eye(6).ravel()
        y0[78:87] = np.eye(3).ravel()
        return y0

    def verdict(self, a):
        """(stable, first event time or None, nfev, status) for a unit-rod chart point a."""
        sol = solve_ivp(self.rhs, (0.0, 1.0), self.initial_state(a), method="RK45",
                        rtol=self.rtol, atol=self.atol, events=det_j_event)
        if sol.status < 0:
            return None, None, sol.nfev, sol.status
        hit = sol.status == 1
        t_ev = float(sol.t_events[0][0]) if hit else None
        return not hit, t_ev, sol.nfev, sol.status


def check_baseline_rhs(base: ScipyBaseline, rng) -> float:
    """Max |baseline rhs - kernel rhs| / max |rhs| at a random state (the same system)."""
    y = rng.normal(size=90) * np.r_[np.full(6, 5.0), np.ones(84)]
    dy_kernel = np.empty(90)
    _kernel.rhs(y, base.ci, _kernel.NY, dy_kernel)
    dy_base = base.rhs(0.5, y)
    return float(np.max(np.abs(dy_base - dy_kernel)) / np.max(np.abs(dy_kernel)))


# ---------------------------------------------------------------- measurements


def sample_box(rng, k: int, moment_max: float, force_max: float) -> np.ndarray:
    hi = np.array([moment_max] * 3 + [force_max] * 3)
    return rng.uniform(-hi, hi, size=(k, 6))


def summarise(times_s) -> dict:
    t = np.asarray(times_s)
    return {"n": int(t.size), "median_s": float(np.median(t)), "mean_s": float(np.mean(t)),
            "min_s": float(np.min(t)), "max_s": float(np.max(t))}


def measure_baseline(rod, A, rtol: float, atol: float) -> dict:
    base = ScipyBaseline(rod.stiffness, rtol, atol)
    base.verdict(rod.to_unit(A[:1])[0])  # warm-up (imports, caches)
    U = rod.to_unit(A)
    times, stable, t_event, nfev, failed = [], [], [], [], 0
    for u in U:
        t0 = time.perf_counter()
        st, t_ev, nf, status = base.verdict(u)
        times.append(time.perf_counter() - t0)
        stable.append(st)
        t_event.append(t_ev)
        nfev.append(nf)
        failed += status < 0
    return {**summarise(times), "rtol": rtol, "atol": atol, "stable": stable,
            "t_event": t_event, "nfev_mean": float(np.mean(nfev)), "failed": int(failed),
            "stable_fraction": float(np.mean([s is True for s in stable])),
            "rhs_check": check_baseline_rhs(base, np.random.default_rng(0))}


def stable_subset(rod, rng, n: int, moment_max: float, force_max: float,
                  max_draws: int = 100_000) -> np.ndarray:
    """Up to n box samples that rodplan calls stable (rejection sampling, at most max_draws)."""
    A = sample_box(rng, max_draws, moment_max, force_max)
    found = []
    for chunk in np.array_split(A, max(1, max_draws // (50 * n))):
        found.extend(chunk[rod.is_stable(chunk)])
        if len(found) >= n:
            break
    return np.array(found[:n]).reshape(-1, 6)


def measure_stable_only(rod, A, rtol: float, atol: float) -> dict:
    """Baseline and rodplan single calls on stable states only, where both integrate to t = 1."""
    base = measure_baseline(rod, A, rtol, atol)
    ours = summarise(time_single_calls(rod.is_stable, A, warmup=2))
    return {"baseline": {k: base[k] for k in ("n", "median_s", "mean_s", "nfev_mean")},
            "rodplan": ours, "ratio_median": base["median_s"] / ours["median_s"],
            "baseline_stable_fraction": base["stable_fraction"]}


def time_single_calls(fn, A, warmup: int) -> list[float]:
    for a in A[:warmup]:
        fn(a)
    times = []
    for a in A:
        t0 = time.perf_counter()
        fn(a)
        times.append(time.perf_counter() - t0)
    return times


def measure_single(rod, A, warmup: int) -> dict:
    times = time_single_calls(rod.is_stable, A, warmup)
    return {**summarise(times), "stable_fraction": float(np.mean(rod.is_stable(A)))}


def time_batch(fn, A, repeats: int) -> dict:
    fn(A[:10])  # warm-up (loads the compiled kernel)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(A)
        times.append(time.perf_counter() - t0)
    t = float(np.median(times))
    return {"k": len(A), "repeats": repeats, "median_s": t, "rate_per_s": len(A) / t}


def measure_threads(rod, settings, A_box, A_stable, repeats: int) -> dict:
    """Measurement 7: each batch on each thread count, alternately; median wall times and the
    speed-ups over the first count."""
    cases = [("rod.stability(A), paper's box", rod.stability, A_box),
             ("rod.shapes(A, 33), stable, 32 rows", lambda A: rod.shapes(A, 33), A_stable[:32]),
             ("rod.shapes(A, 33), stable, 4 rows", lambda A: rod.shapes(A, 33), A_stable[:4]),
             ("rod.tip_and_jacobian(A), stable", rod.tip_and_jacobian, A_stable)]
    out = []
    for label, fn, A in cases:
        times = {n: [] for n in settings}
        calls = max(1, int(64 // len(A)))  # small batches: several calls per timing
        for _ in range(repeats):
            for n in settings:
                set_threads(n)
                fn(A)
                t0 = time.perf_counter()
                for _ in range(calls):
                    fn(A)
                times[n].append((time.perf_counter() - t0) / calls)
        med = {n: float(np.median(times[n])) for n in settings}
        out.append({"case": label, "k": len(A), "median_s": med,
                    "speedup": {n: med[settings[0]] / med[n] for n in settings}})
    set_threads(None)
    return {"settings": list(settings), "cases": out}


def measure_equilibrium(rod, A, warmup: int) -> dict:
    return summarise(time_single_calls(rod.equilibrium, A, warmup))


def _numba_cache_files(module_file: str) -> int:
    cache = Path(module_file).parent / "__pycache__"
    stem = Path(module_file).stem
    return len(list(cache.glob(f"{stem}.*.nbi"))) if cache.is_dir() else 0


def _time_subprocess(code: str, runs: int) -> list[float]:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        times.append(time.perf_counter() - t0)
    return times


def measure_first_call(rod, a, runs: int) -> dict:
    """import rodplan + Rod(...).is_stable(a) in a fresh interpreter (wall time of the process)."""
    c = ", ".join(repr(float(x)) for x in rod.stiffness)
    args = ", ".join(repr(float(x)) for x in a)
    call = f"import rodplan; rodplan.Rod(stiffness=({c})).is_stable([{args}])"
    n_index = _numba_cache_files(_kernel.__file__)
    warmup = _time_subprocess(call, 1)[0]  # fills the numba cache if it was cold
    times = _time_subprocess(call, runs)
    import_only = _time_subprocess("import rodplan", runs)
    bare = _time_subprocess("pass", runs)
    return {"command": f"{sys.executable} -c \"{call}\"", "runs": runs,
            "median_s": float(np.median(times)), "times_s": times, "warmup_run_s": warmup,
            "cache_index_files_before": n_index,
            "cache_warm_before": n_index > 0 and warmup < 2.0 * max(times),
            "import_only_median_s": float(np.median(import_only)),
            "python_startup_median_s": float(np.median(bare))}


def measure_agreement(rod, A, baseline: dict) -> dict:
    ours, s_first = rod.stability(A)
    theirs = baseline["stable"]
    valid = [i for i, s in enumerate(theirs) if s is not None]
    same = [bool(ours[i]) == theirs[i] for i in valid]
    differ = [{"a": A[i].tolist(), "rodplan_stable": bool(ours[i]), "baseline_stable": theirs[i],
               "rodplan_s_first": float(s_first[i]), "baseline_t_event": baseline["t_event"][i]}
              for i, ok in zip(valid, same, strict=True) if not ok]
    return {"n": len(valid), "identical_fraction": float(np.mean(same)) if same else float("nan"),
            "differ": differ}


# ---------------------------------------------------------------- reporting


def machine_info() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, cwd=Path(rodplan.__file__).parent, check=True)
        commit = commit.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {"cpu": cpu, "nproc": os.cpu_count(), "affinity": sorted(os.sched_getaffinity(0)),
            "loadavg_start": os.getloadavg(), "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__,
            "rodplan": rodplan.__version__, "rodplan_commit": commit}


def _us(x: float) -> str:
    return f"{x * 1e6:,.1f} us" if x < 1e-3 else f"{x * 1e3:,.2f} ms"


def print_report(r: dict) -> None:
    m = r["machine"]
    print(f"machine: {m['cpu']}, nproc {m['nproc']}, pinned to {m['affinity']}, "
          f"load {m['loadavg_start'][0]:.2f} (start) / {m['loadavg_end'][0]:.2f} (end)")
    print(f"python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, numba {m['numba']}, "
          f"rodplan {m['rodplan']} ({m['rodplan_commit']}); stiffness {r['stiffness']}, "
          f"box |m| <= {r['moment_max']:g}, |f| <= {r['force_max']:g}, seed {r['seed']}")
    b, s, ba = r["baseline"], r["single"], r["batch"]
    rows = [
        ("1 baseline: scipy RK45 + det J event", f"n={b['n']}", _us(b["median_s"]),
         _us(b["mean_s"]), f"rtol {b['rtol']:g}, atol {b['atol']:g}"),
        ("2 rod.is_stable(a), single call", f"n={s['n']}", _us(s["median_s"]),
         _us(s["mean_s"]), ""),
        ("  ratio baseline / rodplan", "", f"{r['ratio_median']:,.0f}x",
         f"{r['ratio_mean']:,.0f}x", _goal(min(r["ratio_median"], r["ratio_mean"]),
                                          GOAL_RATIO, ">=", "x")),
        ("3 rod.is_stable(A), batch", f"k={ba['k']}", _us(ba["median_s"] / ba["k"]), "",
         f"{ba['rate_per_s']:,.0f} states/s " + _goal(ba["rate_per_s"], GOAL_BATCH_RATE, ">=",
                                                       "/s")),
        ("4 rod.tip(A), batch", f"k={r['tip']['k']}", _us(r["tip"]["median_s"] / r["tip"]["k"]),
         "", f"{r['tip']['rate_per_s']:,.0f} states/s"),
        ("  rod.equilibrium(a), single call", f"n={r['equilibrium']['n']}",
         _us(r["equilibrium"]["median_s"]), _us(r["equilibrium"]["mean_s"]), "n = 101 nodes"),
    ]
    so = r.get("stable_only")
    if so is not None:
        rows.insert(3, ("  stable states only: baseline", f"n={so['baseline']['n']}",
                     _us(so["baseline"]["median_s"]), _us(so["baseline"]["mean_s"]),
                     f"mean nfev {so['baseline']['nfev_mean']:.0f} (for information)"))
        rows.insert(4, ("  stable states only: rodplan", f"n={so['rodplan']['n']}",
                     _us(so["rodplan"]["median_s"]), _us(so["rodplan"]["mean_s"]),
                     f"ratio of medians {so['ratio_median']:,.0f}x; baseline agrees on "
                     f"{so['baseline_stable_fraction']:.2f}"))
    f = r.get("first_call")
    if f is not None:
        rows.append(("5 import + first call, fresh process", f"runs={f['runs']}",
                     f"{f['median_s']:.3f} s", "",
                     _goal(f["median_s"], GOAL_FIRST_CALL_S, "<", " s")
                     + f"; cache warm before: {'yes' if f['cache_warm_before'] else 'no'}"))
    th = r.get("threads")
    if th is not None:
        for c in th["cases"]:
            med = ", ".join(f"{n}: {_us(c['median_s'][n])}" for n in th["settings"])
            up = ", ".join(f"{c['speedup'][n]:.2f}x" for n in th["settings"][1:])
            rows.append((f"7 {c['case']}", f"k={c['k']}", med, "",
                         f"speed-up {up} over {th['settings'][0]} thread(s), per batch"))
    ag = r["agreement"]
    rows.append(("6 verdict agreement with baseline", f"n={ag['n']}",
                 f"{ag['identical_fraction']:.3f}", "", "fraction identical"))
    head = ("measurement", "samples", "median", "mean", "notes")
    w = [max(len(str(x[i])) for x in [head, *rows]) for i in range(5)]
    line = "  ".join(f"{{:{'<' if i in (0, 4) else '>'}{w[i]}}}" for i in range(5))
    print()
    print(line.format(*head))
    print("  ".join("-" * x for x in w))
    for row in rows:
        print(line.format(*row))
    print()
    print(f"baseline: mean nfev {b['nfev_mean']:.0f}, failed {b['failed']}, stable fraction "
          f"{b['stable_fraction']:.3f} (rodplan on its own samples: {s['stable_fraction']:.3f}); "
          f"rhs vs kernel rhs: rel. diff {b['rhs_check']:.1e}")
    sb = r["single_on_base"]
    print(f"rodplan per call on the baseline's samples: median {_us(sb['median_s'])}, "
          f"mean {_us(sb['mean_s'])} (paired ratio of means {b['mean_s'] / sb['mean_s']:,.0f}x)")
    if f is not None:
        runs = ", ".join(f"{t:.3f}" for t in f["times_s"])
        print(f"first call: runs {runs} s; warm-up run {f['warmup_run_s']:.3f} s; "
              f"'import rodplan' alone {f['import_only_median_s']:.3f} s; "
              f"bare interpreter {f['python_startup_median_s']:.3f} s")
        print(f"  command: {f['command']}")
    for d in ag["differ"]:
        print(f"disagreement: a = {np.round(d['a'], 4).tolist()}: rodplan stable "
              f"{d['rodplan_stable']} (s_first {d['rodplan_s_first']:.4g}), baseline stable "
              f"{d['baseline_stable']} (event at {d['baseline_t_event']})")


def _goal(value: float, goal: float, op: str, unit: str) -> str:
    ok = value >= goal if op == ">=" else value < goal
    return f"goal {op} {goal:,g}{unit}: {'met' if ok else 'NOT met'}"


# ---------------------------------------------------------------- main


def _triple(text: str) -> list[float]:
    try:
        c = [float(x) for x in text.split(",")]
    except ValueError:
        c = []
    if len(c) != 3:
        raise argparse.ArgumentTypeError(f"expected c1,c2,c3, got {text!r}")
    return c


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--samples", type=int, default=2000, help="single-call samples (default 2000)")
    p.add_argument("--baseline-samples", type=int, default=50,
                   help="samples for the scipy baseline (default 50)")
    p.add_argument("--batch", type=int, default=20000, help="batch size k (default 20000)")
    p.add_argument("--tip-batch", type=int, default=2000, help="batch size of rod.tip")
    p.add_argument("--equilibrium-samples", type=int, default=200)
    p.add_argument("--stable-samples", type=int, default=10,
                   help="stable states for the stable-only comparison (0 skips it)")
    p.add_argument("--repeats", type=int, default=3, help="repeats of each batch timing")
    p.add_argument("--subprocess-runs", type=int, default=3)
    p.add_argument("--no-subprocess", action="store_true", help="skip measurement 5")
    p.add_argument("--stiffness", type=_triple,
                   default=[1.0, 1.0, 1.0], help="c1,c2,c3 (default 1,1,1)")
    p.add_argument("--moment-max", type=float, default=2.0 * np.pi)
    p.add_argument("--force-max", type=float, default=100.0)
    p.add_argument("--rtol", type=float, default=1e-6, help="baseline rtol (default 1e-6)")
    p.add_argument("--atol", type=float, default=1e-9, help="baseline atol (default 1e-9)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-pin", action="store_true", help="do not pin the process to one core")
    p.add_argument("--json", type=Path, help="also write the results to this JSON file")
    p.add_argument("--threads", default=None,
                   help="kernel thread counts to compare, e.g. 1,2 (measurement 7; implies "
                        "--no-pin)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    settings = [int(t) for t in args.threads.split(",")] if args.threads else None
    if settings:
        set_threads(settings[0])  # measurements 1-6 on the first count
    elif not args.no_pin:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    t_start = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    try:
        rod = rodplan.Rod(stiffness=args.stiffness)
    except rodplan.RodplanError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    box = (args.moment_max, args.force_max)
    A_base = sample_box(rng, args.baseline_samples, *box)
    A_single = sample_box(rng, args.samples, *box)
    A_batch = sample_box(rng, args.batch, *box)
    A_tip = sample_box(rng, args.tip_batch, *box)
    A_eq = sample_box(rng, args.equilibrium_samples, *box)
    r = {"machine": machine_info(), "stiffness": rod.stiffness.tolist(), "seed": args.seed,
         "moment_max": args.moment_max, "force_max": args.force_max,
         "command": " ".join([Path(sys.executable).name, *sys.argv])}
    # 5 first, in fresh processes, before this one loads its own caches
    r["first_call"] = None if args.no_subprocess else measure_first_call(
        rod, A_single[0], args.subprocess_runs)
    r["baseline"] = measure_baseline(rod, A_base, args.rtol, args.atol)
    A_stable = stable_subset(rod, rng, args.stable_samples, *box) if args.stable_samples else []
    r["stable_only"] = (measure_stable_only(rod, A_stable, args.rtol, args.atol)
                        if len(A_stable) else None)
    r["single"] = measure_single(rod, A_single, warmup=20)
    r["single_on_base"] = summarise(time_single_calls(rod.is_stable, A_base, warmup=5))
    r["ratio_median"] = r["baseline"]["median_s"] / r["single"]["median_s"]
    r["ratio_mean"] = r["baseline"]["mean_s"] / r["single"]["mean_s"]
    r["batch"] = time_batch(rod.is_stable, A_batch, args.repeats)
    r["tip"] = time_batch(rod.tip, A_tip, args.repeats)
    r["equilibrium"] = measure_equilibrium(rod, A_eq, warmup=5)
    r["agreement"] = measure_agreement(rod, A_base, r["baseline"])
    if settings:
        A_many = A_stable if len(A_stable) >= 32 else stable_subset(rod, rng, 64, *box)
        r["threads"] = measure_threads(rod, settings, A_batch, A_many, args.repeats)
    r["machine"]["loadavg_end"] = os.getloadavg()
    r["wall_s"] = time.perf_counter() - t_start
    print_report(r)
    print(f"\ntotal wall time {r['wall_s']:.1f} s; command: {r['command']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(r, indent=2, default=_json_default))
        print(f"wrote {args.json}")
    return 0


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))


if __name__ == "__main__":
    sys.exit(main())
