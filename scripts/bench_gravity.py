#!/usr/bin/env python
"""The cost of the weight: Theorem 7's verdict with gravity against the weightless one, timed
side by side in the same run, as ratios (goal: at most GOAL_RATIO).

The same chart points are decided by ``Rod.stability`` for the weightless rod and for rods
with weight w L^3 / c in ``--loads`` (base horizontal, gravity -z), alternating the rods
``--repeats`` times and keeping each one's best time (the least disturbed by other load on
the machine). Two sets of points: uniform samples of the paper's box (most are unstable and
settled by the screening pass), and the weightless rod's stable points among uniform samples
of a quarter of the box (most of them stable for every load: nearly every verdict goes through
the full count with multiplicity, the worst case for the weight's 12 extra components).

    python scripts/bench_gravity.py [--samples 4000] [--loads 0.5,1,2] [--repeats 5]
        [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import rodplan
from rodplan.tolerances import paper_box

GOAL_RATIO = 2.0


def best_time(fn, repeats: int) -> float:
    return min(_timed(fn) for _ in range(repeats))


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def measure(samples: int, loads, repeats: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    A = rng.uniform(-1.0, 1.0, (samples, 6)) * paper_box()
    plain = rodplan.Rod()
    rods = {w: rodplan.Rod(weight=w) for w in loads}
    for r in (plain, *rods.values()):
        r.stability(A[:8])  # compiled and warm
    Q = rng.uniform(-1.0, 1.0, (samples, 6)) * 0.25 * paper_box()
    sets = {"box": A, "stable": Q[plain.stability(Q)[0]]}
    out = {"samples": samples, "repeats": repeats, "loads": list(loads),
           "load_average": os.getloadavg()[0], "sets": {}}
    for name, P in sets.items():
        times = {0.0: [], **{w: [] for w in loads}}
        for _ in range(repeats):  # alternate, so that a burst of load hits all alike
            times[0.0].append(_timed(lambda P=P: plain.stability(P)))
            for w, r in rods.items():
                times[w].append(_timed(lambda P=P, r=r: r.stability(P)))
        t0 = min(times[0.0])
        rows = {"points": len(P), "weightless_us": 1e6 * t0 / len(P)}
        for w, r in rods.items():
            tw = min(times[w])
            rows[f"w={w:g}"] = {"us": 1e6 * tw / len(P), "ratio": tw / t0,
                                "stable": int(np.sum(r.stability(P)[0]))}
        rows["stable_weightless"] = int(np.sum(plain.stability(P)[0]))
        out["sets"][name] = rows
    out["worst_ratio"] = max(v["ratio"] for s in out["sets"].values() for k, v in s.items()
                             if k.startswith("w="))
    out["goal_ratio"] = GOAL_RATIO
    out["load_average_end"] = os.getloadavg()[0]
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=4000)
    p.add_argument("--loads", default="0.5,1,2")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    loads = [float(x) for x in args.loads.split(",")]
    r = measure(args.samples, loads, args.repeats)
    print(f"load average {r['load_average']:.2f} (start), {r['load_average_end']:.2f} (end)")
    for name, s in r["sets"].items():
        print(f"{name}: {s['points']} points, weightless {s['weightless_us']:.1f} us/point "
              f"({s['stable_weightless']} stable)")
        for k, v in s.items():
            if k.startswith("w="):
                print(f"  {k} (w L^3/c): {v['us']:.1f} us/point, ratio {v['ratio']:.2f} "
                      f"({v['stable']} stable)")
    ok = r["worst_ratio"] <= GOAL_RATIO
    print(f"worst ratio {r['worst_ratio']:.2f} (goal <= {GOAL_RATIO:g}): "
          f"{'met' if ok else 'NOT met'}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(r, fh, indent=2)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
