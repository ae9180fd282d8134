"""B-edges (paper section 5.5) by length: how often they connect and what one costs.

    python scripts/bench_b_edges.py [--stiffness 1,1,1] [--pairs 8] [--seed 1]
        [--problem FILE] [--baseline DIR] [--screen] [--last]

Pairs of valid samples of the paper's box (radius 0, no obstacles; or the rod, box and
obstacles of ``--problem``), binned by their distance in the planner's metric y = w a
(rodplan/planning/metric.py). Per bin: the share that is B-connected (``motion.b_edge`` at the
default resolution, every point on alpha to 1e-10: the edges of a path), and the CPU time
(process time, so the figure depends less on the machine's load than wall time) of one edge,
connected and not, for

* ``full``: ``b_edge`` as a path's edges are made (the accurate continuation and every point
  of alpha inserted to the resolution at 1e-10);
* ``check``: ``b_edge(verdict_only=True)``, a planner's motion check (the screen, the screen's
  points polished, the inserted points corrected to 1e-6), with the pairs whose verdict
  differs from ``full``'s counted (``check`` connected where ``full`` is not must never happen);
* ``baseline`` (``--baseline DIR``): ``b_edge`` of the rodplan checkout DIR (run with
  DIR/.venv/bin/python in a subprocess on the same pairs, right after; e.g. /work/main), its
  verdicts compared too.

``--last``: every edge with the last valid point asked for (``need_last``, OMPL's lastValid, as
PRM's expansion phase asks), in all three.

``--screen``: also the screen alone (``connect.b_screen``) against ``full``: its CPU time and its
false refusals (pairs ``full`` connects that the screen does not bring to a1).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from rodplan.connect import b_screen
from rodplan.freeconf import FreeConf
from rodplan.mechanics import Rod
from rodplan.motion import Checker, b_edge, default_resolution
from rodplan.planning.metric import chart_scale
from rodplan.problem import load_problem
from rodplan.tolerances import PAPER_FORCE_MAX, PAPER_MOMENT_MAX

BINS = (0.0, 10.0, 20.0, 40.0, 80.0, 160.0)

#: run in the baseline's interpreter: b_edge of that checkout on the pairs of a .npz file
BASELINE = """
import json, sys, time
import numpy as np
from rodplan.freeconf import FreeConf
from rodplan.mechanics import Rod
from rodplan.motion import Checker, b_edge
z = np.load(sys.argv[1])
if str(z["problem"]):
    from rodplan.problem import load_problem
    p = load_problem(str(z["problem"]))
    rod, fc = p.rod, p.freeconf
else:
    rod = Rod([float(x) for x in z["stiffness"]], 0.0, 1.0)
    fc = FreeConf(rod)
checker = Checker(fc, float(z["resolution"]))
last = bool(z["last"])
b_edge(checker, rod, z["a0"][0], z["a1"][0], last)  # compile and warm up
out = []
for a0, a1 in zip(z["a0"], z["a1"]):
    t0 = time.process_time()
    ok = bool(b_edge(checker, rod, a0, a1, last).connected)
    out.append((ok, time.process_time() - t0))
print(json.dumps(out))
"""


def setup(args):
    """(rod, FreeConf, box half widths) of the problem file or the paper's free rod."""
    if args.problem:
        p = load_problem(args.problem)
        h = np.array([p.moment_max] * 3 + [p.force_max] * 3)
        return p.rod, p.freeconf, h
    rod = Rod([float(x) for x in args.stiffness.split(",")], 0.0, 1.0)
    return rod, FreeConf(rod), np.array([PAPER_MOMENT_MAX] * 3 + [PAPER_FORCE_MAX] * 3)


def draw_pairs(rng, S, Y, n):
    """n pairs of rows of S per bin of BINS (distance in Y): [(bin, a0, a1)]."""
    out = []
    for b, (lo, hi) in enumerate(zip(BINS[:-1], BINS[1:], strict=True)):
        k = 0
        for _ in range(200_000):
            if k == n:
                break
            i, j = rng.integers(len(S), size=2)
            if lo < np.linalg.norm(Y[i] - Y[j]) <= hi:
                out.append((b, S[i], S[j]))
                k += 1
    return out


def timed(f):
    t0 = time.process_time()
    ok = bool(f().connected)
    return ok, time.process_time() - t0


def run_baseline(directory, pairs, args, rod, resolution):
    """[(connected, CPU s)] of the baseline checkout's b_edge on the pairs."""
    python = os.path.join(directory, ".venv", "bin", "python")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "pairs.npz")
        np.savez(path, a0=np.array([p[1] for p in pairs]), a1=np.array([p[2] for p in pairs]),
                 problem=np.array(os.path.abspath(args.problem) if args.problem else ""),
                 stiffness=np.asarray(rod.stiffness, float), resolution=np.array(resolution),
                 last=np.array(args.last))
        r = subprocess.run([python, "-c", BASELINE, path], cwd=directory, capture_output=True,
                           text=True, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def mean(x):
    return f"{np.mean(x):.3f}" if len(x) else "-"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stiffness", default="1,1,1")
    ap.add_argument("--pairs", type=int, default=8, help="pairs per distance bin")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--problem", default=None, help="rod, box and obstacles of this file")
    ap.add_argument("--baseline", default=None, help="a rodplan checkout with .venv")
    ap.add_argument("--screen", action="store_true", help="the screen alone too")
    ap.add_argument("--last", action="store_true", help="ask for the last valid point")
    args = ap.parse_args(argv)
    rod, fc, h = setup(args)
    checker = Checker(fc, default_resolution(rod))
    w = chart_scale(rod, h[0], h[3])
    rng = np.random.default_rng(args.seed)
    A = rng.uniform(-h, h, (40_000, 6))
    S = A[fc.check_batch(A)[0]]
    print(f"{args.problem or 'c = ' + args.stiffness}: {len(S)} valid samples of {len(A)}, "
          f"w = {np.round(w, 3)}, resolution {checker.resolution:g}")
    pairs = draw_pairs(rng, S, S * w, args.pairs)
    b_edge(checker, rod, pairs[0][1], pairs[0][2])  # compile and warm up
    rows = []
    for b, a0, a1 in pairs:
        row = {"bin": b,
               "full": timed(lambda a0=a0, a1=a1: b_edge(checker, rod, a0, a1, args.last)),
               "check": timed(lambda a0=a0, a1=a1: b_edge(checker, rod, a0, a1, args.last,
                                                          verdict_only=True))}
        if args.screen:
            row["screen"] = timed(lambda a0=a0, a1=a1: b_screen(rod, a0, a1))
        rows.append(row)
    if args.baseline:
        for row, r in zip(rows, run_baseline(args.baseline, pairs, args, rod,
                                             checker.resolution), strict=True):
            row["baseline"] = tuple(r)
    kinds = ["full", "check"] + (["baseline"] if args.baseline else [])
    print("| distance in y | pairs | B-connected | " + " | ".join(
        f"{k}: CPU s connected, not" for k in kinds) + " | check/full differ | full/check |"
          + (" baseline/check |" if args.baseline else ""))
    print("|---" * (5 + len(kinds) + bool(args.baseline)) + "|")
    for b, (lo, hi) in enumerate(zip(BINS[:-1], BINS[1:], strict=True)):
        rs = [r for r in rows if r["bin"] == b]
        if not rs:
            continue
        conn = np.array([r["full"][0] for r in rs])
        cells = []
        tot = {}
        for k in kinds:
            t = np.array([r[k][1] for r in rs])
            cells.append(f"{mean(t[conn])}, {mean(t[~conn])}")
            tot[k] = t.sum()
        differ = sum(r["check"][0] != r["full"][0] for r in rs)
        line = (f"| ({lo:g}, {hi:g}] | {len(rs)} | {conn.mean():.0%} | " + " | ".join(cells)
                + f" | {differ} | {tot['full'] / tot['check']:.1f} |")
        if args.baseline:
            differ_b = sum(r["baseline"][0] != r["full"][0] for r in rs)
            line += f" {tot['baseline'] / tot['check']:.1f} (verdicts differ: {differ_b}) |"
        print(line, flush=True)
    full = np.array([r["full"][0] for r in rows])
    check = np.array([r["check"][0] for r in rows])
    print(f"all: {len(rows)} pairs, {full.sum()} connected; check connected where full is not: "
          f"{int((check & ~full).sum())}, not where full is: {int((~check & full).sum())}")
    if args.screen:
        scr = np.array([r["screen"][0] for r in rows])
        ts = np.array([r["screen"][1] for r in rows])
        print(f"screen: refuses {int((~scr).sum())} pairs ({int((~scr & ~full).sum())} of the "
              f"{int((~full).sum())} not connected), falsely {int((~scr & full).sum())} of the "
              f"{int(full.sum())} connected; CPU s {ts.mean():.4f} per pair")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
