"""``rodplan experiment NAME``: the paper's experiments.

``rodplan experiment connection [--pairs N] [--seed S] [--stiffness C1,C2,C3] [--radius R]
[--out DIR] [--processes P] [--quiet]``: the paper's Figure 7 (:mod:`rodplan.experiments`).
Writes DIR/connection.csv and DIR/connection.png (both or neither) and prints a summary.
Options are checked here, so a bad one is one line naming it, exit status 2.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from .. import checks
from .common import EXIT_OK, announce_compiling, option

HELP = "run one of the paper's experiments (connection: Fig. 7)"

#: default number of pairs: about a minute on two cores
DEFAULT_PAIRS = 2000
#: default rod radius: the paper included self-collision; 0.01 is the radius of the problem
#: files in configs/ (a wire 1/100 of its length thick)
DEFAULT_RADIUS = 0.01
DEFAULT_OUT = os.path.join("out", "connection")


def _stiffness(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.split(","))


def _connection_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pairs", metavar="N", default=str(DEFAULT_PAIRS),
                   help=f"pairs of valid samples (default {DEFAULT_PAIRS}, about a minute on "
                        "two cores; the paper used 30000)")
    p.add_argument("--seed", metavar="S", default="0", help="random seed (default 0)")
    p.add_argument("--stiffness", metavar="C1,C2,C3", default="1,1,1",
                   help="the rod's stiffness (default 1,1,1)")
    p.add_argument("--radius", metavar="R", default=str(DEFAULT_RADIUS),
                   help=f"the rod's radius for self-collision (default {DEFAULT_RADIUS}, as in "
                        "configs/; 0 turns self-collision off)")
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT,
                   help=f"output directory (default {DEFAULT_OUT})")
    p.add_argument("--processes", metavar="P", default=None,
                   help="worker processes (default: the cores, at most 2; results do not "
                        "depend on it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")


def _ms(x: np.ndarray) -> str:
    return f"median {1e3 * np.median(x):.2f}, mean {1e3 * np.mean(x):.2f}"


def summary(result, written: list[str]) -> list[str]:
    """The lines printed after a connection experiment."""
    from ..experiments import TIME_PARTS, claim_bins, claim_check

    r = result
    n = len(r.rows)
    c = ",".join(f"{x:g}" for x in r.stiffness)
    lines = [
        f"connection experiment: {n} pairs of valid samples (seed {r.seed}, stiffness {c}, "
        f"radius {r.radius:g}, A resolution {r.resolution:g}), {r.processes} process"
        f"{'es' if r.processes > 1 else ''}, {r.wall_s:.1f} s wall "
        f"({1e3 * r.wall_s / n:.2f} ms per pair)",
        f"A-connected: {int(r.rows[:, 15].sum())} of {n} ({100 * r.a_rate:.1f} %); "
        f"B-connected: {int(r.rows[:, 16].sum())} of {n} ({100 * r.b_rate:.1f} %)",
        "time per pair [ms]: " + "; ".join(
            f"{name} {_ms(r.times[:, i])}" for i, name in enumerate(TIME_PARTS)),
    ]
    bins = claim_bins(r.rows)
    fails = claim_check(r.rows)
    claim = "A-connection at least as likely as B-connection at every distance"
    if not bins:
        lines.append(f"claim \"{claim}\": too few pairs to test (no bin of >= 20 pairs)")
    elif not fails:
        lines.append(f"claim \"{claim}\": holds in all {len(bins)} bins of >= 20 pairs "
                     "(distance in A, B and U; B above A by more than 2 standard errors "
                     "nowhere)")
    else:
        lines.append(f"claim \"{claim}\": does NOT hold in {len(fails)} of {len(bins)} bins:")
        lines.extend(f"  {x}" for x in fails)
    lines.append(f"wrote {', '.join(written)}")
    return lines


def _connection_run(args: argparse.Namespace) -> int:
    from ..atomic import check_output_dir
    from ..experiments import run_connection, write_outputs

    check_output_dir(args.out)
    pairs = option(args.pairs, "--pairs", checks.integer, int, low=1)
    seed = option(args.seed, "--seed", checks.seed, int)
    stiffness = option(args.stiffness, "--stiffness", checks.stiffness, _stiffness)
    radius = option(args.radius, "--radius", checks.number, strict=False)
    processes = option(args.processes, "--processes", checks.integer, int, low=1)
    announce_compiling(args.quiet)
    result = run_connection(pairs, seed, stiffness=stiffness, radius=radius,
                            processes=processes, progress=not args.quiet)
    written = write_outputs(args.out, result)
    print("\n".join(summary(result, written)))
    return EXIT_OK


#: experiments by name: (help, add_arguments, run)
EXPERIMENTS = {
    "connection": ("the paper's Fig. 7: A- vs B-connection of random pairs of valid samples",
                   _connection_args, _connection_run),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="experiment", metavar="NAME", required=True)
    for name, (help_, add, _) in EXPERIMENTS.items():
        add(sub.add_parser(name, help=help_, description=help_))


def run(args: argparse.Namespace) -> int:
    return EXPERIMENTS[args.experiment][2](args)
