"""B-edges (paper section 5.5) by length: how often they connect and what one costs.

    python scripts/bench_b_edges.py [--stiffness 1,1,1] [--pairs 8] [--seed 1]

Pairs of stable samples of the paper's box (radius 0, no obstacles), binned by their distance
in the planner's metric y = w a (rodplan/planning/metric.py). Per bin: the share that is
B-connected (``motion.b_edge`` at the default resolution), the CPU time (process time, so the
figure does not depend on the machine's load as much as wall time) of one edge, and, for the
connected ones, the time of the same edges with the points of alpha inserted one at a time
(``connect.FILL_ROUNDS = 0``: the sequential Euler-Newton refinement with the verdict at every
iterate, as rodplan refined B-edges before the batched ``fill_alpha``), measured in the same
run: the ratio is the speed-up of the refinement.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rodplan import connect
from rodplan.freeconf import FreeConf
from rodplan.mechanics import Rod
from rodplan.motion import Checker, b_edge, default_resolution
from rodplan.planning.metric import chart_scale
from rodplan.tolerances import PAPER_FORCE_MAX, PAPER_MOMENT_MAX

BINS = (0.0, 10.0, 20.0, 40.0, 80.0, 160.0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stiffness", default="1,1,1")
    ap.add_argument("--pairs", type=int, default=8, help="pairs per distance bin")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rod = Rod([float(x) for x in args.stiffness.split(",")], 0.0, 1.0)
    fc = FreeConf(rod)
    checker = Checker(fc, default_resolution(rod))
    w = chart_scale(rod, PAPER_MOMENT_MAX, PAPER_FORCE_MAX)
    rng = np.random.default_rng(args.seed)
    h = np.array([PAPER_MOMENT_MAX] * 3 + [PAPER_FORCE_MAX] * 3)
    A = rng.uniform(-h, h, (40_000, 6))
    S = A[fc.check_batch(A)[0]]
    Y = S * w
    print(f"c = {args.stiffness}: {len(S)} stable samples of {len(A)}, w = {np.round(w, 3)}, "
          f"resolution {checker.resolution:g}")
    print("| distance in y | pairs | B-connected | CPU s per edge | connected: CPU s, "
          "sequential refinement | ratio |")
    print("|---|---|---|---|---|---|")
    fill_rounds = connect.FILL_ROUNDS
    for lo, hi in zip(BINS[:-1], BINS[1:], strict=True):
        pairs = []
        for _ in range(200_000):
            if len(pairs) == args.pairs:
                break
            i, j = rng.integers(len(S), size=2)
            if lo < np.linalg.norm(Y[i] - Y[j]) <= hi:
                pairs.append((S[i], S[j]))
        if not pairs:
            continue
        ok, cpu = [], []
        for a0, a1 in pairs:
            t0 = time.process_time()
            ok.append(b_edge(checker, rod, a0, a1).connected)
            cpu.append(time.process_time() - t0)
        conn = [p for p, o in zip(pairs, ok, strict=True) if o]
        t_new = float(np.sum([c for c, o in zip(cpu, ok, strict=True) if o]))
        connect.FILL_ROUNDS = 0
        t0 = time.process_time()
        for a0, a1 in conn:
            b_edge(checker, rod, a0, a1)
        t_old = time.process_time() - t0
        connect.FILL_ROUNDS = fill_rounds
        n = max(1, len(conn))
        print(f"| ({lo:g}, {hi:g}] | {len(pairs)} | {np.mean(ok):.0%} | {np.mean(cpu):.3f} | "
              f"{t_new / n:.3f}, {t_old / n:.3f} | "
              f"{(t_old / t_new if t_new > 0 else float('nan')):.1f} |", flush=True)


if __name__ == "__main__":
    main()
