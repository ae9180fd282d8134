#!/usr/bin/env python
"""Speed and completeness of ``Rod.equilibria_at`` (rodplan.tipmap) on the paper's box.

Poses: the tips of stable points drawn uniformly from the paper's box (c = (1, 1, 1), L = 1).
For each pose:

1. baseline (the first ``--baseline-poses`` poses): the previous search,
   ``rodplan.mechanics.equilibria_at_tip.equilibria_at`` (Levenberg-Marquardt from random stable
   starts), asked for 16, timed in the same run;
2. the map search: time to the first equilibrium (``tipmap.iter_equilibria``), and to all it
   finds (``Rod.equilibria_at(b, count=16)``, each answer confirmed by ``Rod.equilibrium``);
3. the reference: Newton from uniformly drawn random stable starts only (no map), for
   ``--factor`` (default 100) times as long as 2. took, every answer confirmed the same way;
   completeness = the share of the reference's distinct equilibria that 2. found too.

With ``--previous REV`` the module ``rodplan/tipmap.py`` of git revision REV is loaded beside
the current one and timed on the same poses, interleaved (first and all, as in 2.), so that
before and after share the load; the summary gives the medians and the ratios.

The map (built once per rod and kept on disk) is built before the timings; its build time is
reported. Run from the repository root::

    python scripts/bench_equilibria.py [--poses 6] [--factor 100] [--previous REV] [--json F]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from rodplan import Rod
from rodplan import tipmap as tm


def distinct(F: np.ndarray) -> np.ndarray:
    out: list[np.ndarray] = []
    for a in F:
        if tm._is_new(a, out):
            out.append(a)
    return np.array(out).reshape(-1, 6)


def confirmed(rod: Rod, b: np.ndarray, F) -> np.ndarray:
    keep = []
    for a in F:
        eq = rod.equilibrium(a, n=2)
        if eq.stable and np.linalg.norm(tm.body_residual(b, eq.tip[None])[0]) <= tm.TIP_TOL:
            keep.append(a)
    return np.array(keep).reshape(-1, 6)


def previous_tipmap(rev: str):
    """rodplan/tipmap.py of git revision ``rev``, imported as rodplan._tipmap_previous (it
    imports the rest of rodplan, the current one, relatively)."""
    import importlib.util
    import subprocess
    import sys
    import tempfile

    text = subprocess.run(["git", "show", f"{rev}:rodplan/tipmap.py"], check=True,
                          capture_output=True, text=True).stdout
    fd, path = tempfile.mkstemp(suffix=".py")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    name = "rodplan._tipmap_previous"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    os.unlink(path)
    return mod


def timed(mod, rod, b) -> dict:
    """Wall and CPU time [s] to the first equilibrium (``mod.iter_equilibria``) and to all
    (``mod.equilibria_at``, count 16), and how many. The process runs on one core, so its CPU
    time is what an idle core's wall time would be, nearly (the machine's load only adds to the
    wall time)."""
    t, c = time.perf_counter(), time.process_time()
    it = mod.iter_equilibria(rod, b)
    next(it)
    first, first_cpu = time.perf_counter() - t, time.process_time() - c
    it.close()
    t, c = time.perf_counter(), time.process_time()
    E = mod.equilibria_at(rod, b, count=16)
    return {"first_s": first, "first_cpu_s": first_cpu, "all_s": time.perf_counter() - t,
            "all_cpu_s": time.process_time() - c, "found": len(E), "E": E}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=6)
    ap.add_argument("--baseline-poses", type=int, default=4)
    ap.add_argument("--factor", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--previous", metavar="REV", help="also time tipmap.py of this revision")
    args = ap.parse_args()
    prev = previous_tipmap(args.previous) if args.previous else None
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    rod = Rod((1.0, 1.0, 1.0), 0.0, 1.0)
    box = tm.default_box(rod)
    t0 = time.perf_counter()
    m = tm.tip_map(tm.normalised_rod(rod), box)
    print(f"map: {len(m.A)} stable samples of {m.drawn} drawn, built in {m.build_s:.1f} s "
          f"(loaded in {time.perf_counter() - t0:.2f} s)")
    rng = np.random.default_rng(args.seed)
    P = np.zeros((0, 6))
    while len(P) < args.poses:
        X = rng.uniform(-box, box, (8192, 6))
        P = np.vstack([P, X[rod.is_stable(X)]])
    rows = []
    for j, a0 in enumerate(P[: args.poses]):
        b = rod.tip(a0)
        row = {"pose": j}
        if j < args.baseline_poses:
            from rodplan.mechanics.equilibria_at_tip import equilibria_at as old

            t = time.perf_counter()
            E_old = old(rod, b, count=16, rng=np.random.default_rng(j))
            row["baseline_s"], row["baseline_found"] = time.perf_counter() - t, len(E_old)
        if prev is not None:
            prev.tip_map(prev.normalised_rod(rod), box)
            row.update({f"previous_{k}": v for k, v in timed(prev, rod, b).items() if k != "E"})
        now = timed(tm, rod, b)
        E = now.pop("E")
        row.update(now)
        stats: dict = {}
        t = time.perf_counter()
        R = list(tm.iter_equilibria(rod, b, starts=0, random_starts=10**9,
                                    rng=np.random.default_rng(1000 + j),
                                    time_limit=args.factor * row["all_s"], stats=stats))
        R = distinct(confirmed(rod, b, R))
        row["reference_s"] = time.perf_counter() - t
        row["reference_starts"] = stats.get("random_starts", 0)
        row["reference_found"] = len(R)
        both = sum(1 for a in R if not tm._is_new(a, list(E), tol=1e-5))
        row["reference_also_found"] = both
        row["found_not_in_reference"] = sum(1 for a in E if tm._is_new(a, list(R), tol=1e-5))
        rows.append(row)
        print(json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()}),
              flush=True)
    first = np.array([r["first_s"] for r in rows])
    all_s = np.array([r["all_s"] for r in rows])

    def med(key: str, scale: float = 1.0) -> float:
        return scale * float(np.median([r[key] for r in rows]))
    ref = sum(r["reference_found"] for r in rows)
    got = sum(r["reference_also_found"] for r in rows)
    base = [r for r in rows if "baseline_s" in r]
    summary = {
        "poses": len(rows),
        "first_median_ms": 1e3 * float(np.median(first)),
        "first_max_ms": 1e3 * float(first.max()),
        "all_median_s": float(np.median(all_s)),
        "all_max_s": float(all_s.max()),
        "first_cpu_median_ms": med("first_cpu_s", 1e3),
        "all_cpu_median_s": med("all_cpu_s"),
        "completeness": got / ref if ref else float("nan"),
        "reference_equilibria": ref,
        "found_by_map_search": got,
        "baseline_median_s": float(np.median([r["baseline_s"] for r in base])) if base else None,
        "baseline_found": [r["baseline_found"] for r in base],
        "speedup_all_vs_baseline": (float(np.median([r["baseline_s"] / r["all_s"] for r in base]))
                                    if base else None),
        "map_build_s": m.build_s,
        **({} if prev is None else {
            "previous": args.previous,
            "previous_first_median_ms": med("previous_first_s", 1e3),
            "previous_all_median_s": med("previous_all_s"),
            "previous_first_cpu_median_ms": med("previous_first_cpu_s", 1e3),
            "previous_all_cpu_median_s": med("previous_all_cpu_s"),
            "previous_found": sum(r["previous_found"] for r in rows),
            "found": sum(r["found"] for r in rows),
            "speedup_first_vs_previous": float(np.median([r["previous_first_s"] / r["first_s"]
                                                          for r in rows])),
            "speedup_all_vs_previous": float(np.median([r["previous_all_s"] / r["all_s"]
                                                        for r in rows]))}),
        "load_average": os.getloadavg()[0],
    }
    print(json.dumps(summary, indent=1))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": rows, "summary": summary}, fh, indent=1)


if __name__ == "__main__":
    main()
