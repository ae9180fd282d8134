#!/usr/bin/env python
"""Cold compile and warm start-up of rodplan's numba kernels: a checkout against the working
tree, measured in the same run.

Each tree runs the same workload in a new process, first with a new, empty numba cache
(``NUMBA_CACHE_DIR``, so nothing is cached: the cold compile of a new machine or a fresh
install), then again with that cache (warm: what every later process pays). The workload is
what a 3-D plan calls first: ``import rodplan``, one ``Rod.is_stable(a)``, and on a batch of
8 chart points ``Rod.stability``, ``Rod.shapes`` (with and without the screening pass),
``Rod.tip``, ``Rod.tip_and_jacobian`` (with and without the verdict) and FREECONF's
``check_batch`` (the centre lines' fold and self-collision test). Each stage's first call is
timed (CPU time of the process, all its threads, and wall time); ``--profile`` also lists the
compile time of each numba function (the ``numba:compile`` events, less the compiles nested in
them) and, for the warm run, any function that compiled although its cache was warm.

Batches of 8 rows run on every kernel thread the process has (rodplan/threads.py); ``--threads
1`` (``RODPLAN_THREADS=1``) runs them serially, as a one-core machine or a local worker process
does. ``--plan CONFIG`` times ``rodplan plan CONFIG --seed 0`` instead (the README's first
run), cold and warm, as the whole process's CPU and wall time.

    python scripts/bench_compile.py --baseline REV [--baseline-python PY] [--threads N]
                                    [--profile] [--plan CONFIG] [--json out.json]

REV is a git revision (exported with ``git archive`` into a temporary directory); the baseline
runs with ``--baseline-python`` (default: this interpreter) and PYTHONPATH set to the export, the
working tree with this interpreter and PYTHONPATH set to the repository root. Without
``--baseline`` only the working tree is measured. Use ``nice``: a cold compile takes minutes.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STAGES = ("import", "is_stable(a)", "stability", "shapes", "tip", "tip_and_jacobian", "freeconf")


# ------------------------------------------------------------------ the child (one process)

class _CompileTimes:
    """numba:compile events: exclusive CPU seconds (nested compiles subtracted) per function."""

    def __init__(self):
        from numba.core import event

        outer = self

        class Listener(event.Listener):
            def on_start(self, ev):
                outer.stack.append([_name(ev.data), time.process_time(), 0.0])

            def on_end(self, ev):
                name, t0, nested = outer.stack.pop()
                total = time.process_time() - t0
                outer.own[name] = outer.own.get(name, 0.0) + total - nested
                outer.count[name] = outer.count.get(name, 0) + 1
                if outer.stack:
                    outer.stack[-1][2] += total

        self.stack: list = []
        self.own: dict[str, float] = {}
        self.count: dict[str, int] = {}
        event.register("numba:compile", Listener())


def _name(data) -> str:
    d = data["dispatcher"]
    return f"{d.py_func.__module__}.{d.py_func.__qualname__}"


def _child(profile: bool) -> dict:
    times = _CompileTimes() if profile else None
    out: dict = {"stages": {}}

    def stage(name, fn):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        out["stages"][name] = {"cpu_s": time.process_time() - c0,
                               "wall_s": time.perf_counter() - w0}

    mods = {}

    def do_import():
        import numpy as np

        import rodplan
        from rodplan.collision import RodCollision
        from rodplan.freeconf import FreeConf
        mods.update(np=np, rodplan=rodplan, RodCollision=RodCollision, FreeConf=FreeConf)

    stage("import", do_import)
    if times is not None:
        out["import_compiled"] = sorted(times.own)  # compiled eagerly at import
    np = mods["np"]
    rod = mods["rodplan"].Rod((1.0, 0.7, 1.6), 0.02, 1.0)
    rng = np.random.default_rng(3)
    A = np.concatenate([rng.uniform(-2 * np.pi, 2 * np.pi, (8, 3)),
                        rng.uniform(-100.0, 100.0, (8, 3))], axis=1)
    A[0] = (0.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # stable (a lightly bent rod)
    fc = mods["FreeConf"](rod, mods["RodCollision"].from_spec(rod, []))
    stage("is_stable(a)", lambda: rod.is_stable(A[0]))
    stage("stability", lambda: rod.stability(A))
    stage("shapes", lambda: (rod.shapes(A, 33), rod.shapes(A, 33, screen=False)))
    stage("tip", lambda: rod.tip(A))
    stage("tip_and_jacobian", lambda: (rod.tip_and_jacobian(A, verdict=True),
                                       rod.tip_and_jacobian(A, verdict=False)))
    stage("freeconf", lambda: fc.check_batch(A))
    from rodplan.threads import threads
    ru = resource.getrusage(resource.RUSAGE_SELF)
    out["cpu_s"] = ru.ru_utime + ru.ru_stime  # the whole process (interpreter start included)
    out["threads"] = threads(len(A))
    if times is not None:
        out["compiled"] = {k: [times.own[k], times.count[k]] for k in times.own}
    return out


# ------------------------------------------------------------------ the parent

def _run(python: str, tree: Path, cache: Path, threads: int | None, profile: bool) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(tree))
    env.pop("NUMBA_DISABLE_JIT", None)
    if threads is not None:
        env["RODPLAN_THREADS"] = str(threads)
    cmd = [python, str(Path(__file__).resolve()), "--child"] + (["--profile"] if profile else [])
    w0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        sys.exit(f"bench_compile: the run in {tree} failed:\n{r.stderr[-3000:]}")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = time.perf_counter() - w0
    return out


def _run_plan(python: str, tree: Path, cache: Path, threads: int | None, config: str,
              out: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(tree))
    if threads is not None:
        env["RODPLAN_THREADS"] = str(threads)
    cmd = [python, "-m", "rodplan", "plan", config, "--seed", "0", "--out", str(out)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - w0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    # a plan may fail (exit status 1: no path within the time limit) and still be timed
    lines = r.stderr.strip().splitlines()
    return {"cpu_s": cpu, "wall_s": wall, "exit": r.returncode,
            "stderr": [ln for ln in lines if "compiling" in ln or "planning:" in ln]}


def _load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def _print(label: str, cold: dict, warm: dict, profile: bool) -> None:
    print(f"\n{label}  (batches on {cold['threads']} kernel thread(s))")
    print(f"  {'stage':18s} {'cold CPU s':>11s} {'cold wall s':>12s} {'warm CPU s':>11s}"
          f" {'warm wall s':>12s}")
    for s in STAGES:
        c, w = cold["stages"][s], warm["stages"][s]
        print(f"  {s:18s} {c['cpu_s']:11.2f} {c['wall_s']:12.2f} {w['cpu_s']:11.3f}"
              f" {w['wall_s']:12.3f}")
    print(f"  {'whole process':18s} {cold['cpu_s']:11.2f} {cold['process_wall_s']:12.2f}"
          f" {warm['cpu_s']:11.3f} {warm['process_wall_s']:12.3f}")
    if profile:
        top = sorted(cold["compiled"].items(), key=lambda kv: -kv[1][0])
        print("  compile CPU time per function (cold; own seconds, compiles):")
        for name, (sec, n) in top[:25]:
            print(f"    {sec:8.2f} s  {n:2d}x  {name}")
        print("  compiled during the import (cold):",
              ", ".join(cold["import_compiled"]) or "nothing")
        if warm.get("compiled"):
            print("  compiled although the cache was warm:",
                  ", ".join(f"{k} ({v[0]:.2f} s)" for k, v in warm["compiled"].items()))
        else:
            print("  compiled although the cache was warm: nothing")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--baseline", metavar="REV", help="git revision to compare against")
    p.add_argument("--baseline-python", default=sys.executable)
    p.add_argument("--threads", type=int, default=None, help="RODPLAN_THREADS for both")
    p.add_argument("--profile", action="store_true", help="compile time per numba function")
    p.add_argument("--plan", metavar="CONFIG", help="time `rodplan plan CONFIG` instead")
    p.add_argument("--json", help="write the measurements here")
    p.add_argument("--keep", metavar="DIR", help="keep the export (DIR/baseline) and the caches "
                   "(DIR/cache0, DIR/cache1 ...) in DIR (new or empty) instead of a temporary one")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.profile)))
        return 0

    results = {}
    with tempfile.TemporaryDirectory(prefix="bench_compile_") as tmp:
        tmp = Path(args.keep or tmp)
        tmp.mkdir(parents=True, exist_ok=True)
        trees = []
        if args.baseline:
            base = tmp / "baseline"
            base.mkdir()
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline],
                                     capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
            trees.append((f"baseline {args.baseline}", args.baseline_python, base))
        trees.append(("working tree", sys.executable, ROOT))
        print(f"start: {_load()}")
        for i, (label, python, tree) in enumerate(trees):
            cache = tmp / f"cache{i}"
            cache.mkdir()
            if args.plan:
                runs = [_run_plan(python, tree, cache, args.threads, args.plan,
                                  tmp / f"out{i}{w}") for w in ("cold", "warm")]
                results[label] = dict(zip(("cold", "warm"), runs, strict=True))
                r = results[label]
                print(f"{label}: rodplan plan {args.plan}: cold {r['cold']['cpu_s']:.1f} s CPU, "
                      f"{r['cold']['wall_s']:.1f} s wall, exit {r['cold']['exit']} "
                      f"{r['cold']['stderr']}; warm {r['warm']['cpu_s']:.2f} s CPU, "
                      f"{r['warm']['wall_s']:.2f} s wall, exit {r['warm']['exit']} "
                      f"{r['warm']['stderr']}; {_load()}", flush=True)
                continue
            cold = _run(python, tree, cache, args.threads, args.profile)
            print(f"{label}: cold done, {_load()}", flush=True)
            warm = _run(python, tree, cache, args.threads, args.profile)
            results[label] = {"cold": cold, "warm": warm}
        for label, r in results.items():
            if not args.plan:
                _print(label, r["cold"], r["warm"], args.profile)
        if args.baseline and not args.plan:
            (b, n) = (results[f"baseline {args.baseline}"], results["working tree"])
            print(f"\ncold compile, whole process CPU: {n['cold']['cpu_s']:.1f} s against "
                  f"{b['cold']['cpu_s']:.1f} s ({n['cold']['cpu_s'] / b['cold']['cpu_s']:.2f}x)"
                  f"; warm start-up CPU {n['warm']['cpu_s']:.2f} s against "
                  f"{b['warm']['cpu_s']:.2f} s")
        print(f"end: {_load()}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
