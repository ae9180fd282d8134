"""The milestone proposal against uniform sampling: valid share and CPU time per valid milestone.

For each stiffness, N candidates drawn uniformly from the paper's box and N drawn from the
proposal (``rodplan.planning.metric.Proposal``: Gaussians at the metric's stable samples),
alternately in batches of 128 so both see the same load, each batch checked by FREECONF
without obstacles (stability and self-collision). Prints the valid share of each, the CPU time
per candidate and per valid milestone, and the ratio (uniform / proposal) of the latter.

    python scripts/bench_proposal.py [--candidates 4096] [--stiffness 1,2,0.6 ...]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rodplan.freeconf import FreeConf
from rodplan.mechanics import Rod
from rodplan.planning.metric import chart_scale, stable_proposal
from rodplan.tolerances import box_half_widths

BATCH = 128
STIFFNESS = ("1,1,1", "1,0.7,1.6", "2,1,1", "1,2,0.6")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--candidates", type=int, default=4096, help="per kind and stiffness")
    ap.add_argument("--stiffness", nargs="+", default=list(STIFFNESS))
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    mm, fm = 2 * np.pi, 100.0
    h = box_half_widths(mm, fm)
    print(f"{'stiffness':>11s} {'kind':>9s} {'valid':>7s} {'us/cand':>8s} {'ms/valid':>9s} "
          f"{'ratio':>6s}")
    for text in args.stiffness:
        c = tuple(float(x) for x in text.split(","))
        rod = Rod(c, 0.0, 1.0)
        fc = FreeConf(rod)
        prop = stable_proposal(rod, mm, fm, chart_scale(rod, mm, fm))
        rng = np.random.default_rng(args.seed)
        fc.check_batch(rng.uniform(-h, h, (8, 6)))  # compiled and warm
        stats = {"uniform": [0, 0, 0.0], "proposal": [0, 0, 0.0]}
        while stats["uniform"][0] < args.candidates:
            for kind in ("uniform", "proposal"):
                A = (rng.uniform(-h, h, (BATCH, 6)) if kind == "uniform"
                     else prop.draw(rng, BATCH))
                t0 = time.process_time()
                ok, _ = fc.check_batch(A)
                s = stats[kind]
                s[2] += time.process_time() - t0
                s[0] += len(A)
                s[1] += int(ok.sum())
        per = {}
        for kind, (n, v, t) in stats.items():
            per[kind] = t / max(v, 1)
            ratio = f"{per['uniform'] / per[kind]:.1f}" if kind == "proposal" else ""
            print(f"{text:>11s} {kind:>9s} {v / n:7.1%} {1e6 * t / n:8.0f} "
                  f"{1e3 * per[kind]:9.2f} {ratio:>6s}")


if __name__ == "__main__":
    main()
