"""``rodplan experiment NAME``: the paper's experiments.

``rodplan experiment connection [--pairs N] [--seed S] [--stiffness C1,C2,C3 ...] [--radius R]
[--weight W] [--out DIR] [--processes P | --cluster ADDRESS] [--resume] [--quiet]``: the paper's
Figure 7 (:mod:`rodplan.experiments`), for one rod or a sweep over several (``--stiffness`` given
several triples, or a grid: ``1,0.5:1:2,1:2`` is every combination of c2 in {0.5, 1, 2} and
c3 in {1, 2}). Writes DIR/connection.csv and DIR/connection.png (both or neither) and prints a
summary. Options are checked here, so a bad one is one line naming it, exit status 2.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from .. import checks
from ..errors import InvalidInputError
from . import jobopts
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


def stiffness_list(texts) -> list[tuple[float, float, float]]:
    """--stiffness's values -> triples: each value is C1,C2,C3, or several separated by ';',
    and any of C1, C2, C3 may be values joined by ':' (a grid: every combination, c3 fastest).
    A triple given twice is an error."""
    import itertools

    out = []
    for text in texts:
        for item in str(text).split(";"):
            parts = item.strip().split(",")
            combos = itertools.product(*(p.split(":") for p in parts)) if len(parts) == 3 \
                else [parts]
            for combo in combos:
                text3 = ",".join(combo)
                c = tuple(float(x) for x in option(text3, "--stiffness", checks.stiffness,
                                                   _stiffness))
                if c in out:
                    raise InvalidInputError(f"--stiffness: {text3} is given twice")
                out.append(c)
    return out


def _connection_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pairs", metavar="N", default=str(DEFAULT_PAIRS),
                   help=f"pairs of valid samples (default {DEFAULT_PAIRS}, about a minute on "
                        "two cores; the paper used 30000)")
    p.add_argument("--seed", metavar="S", default="0", help="random seed (default 0)")
    p.add_argument("--stiffness", metavar="C1,C2,C3", nargs="+", default=["1,1,1"],
                   help="the rod's stiffness (default 1,1,1); several triples (space- or "
                        "';'-separated) run a sweep over rods, and C2 or C3 may list values "
                        "joined by ':' for a grid (1,0.5:2,1:2 is four rods)")
    p.add_argument("--radius", metavar="R", default=str(DEFAULT_RADIUS),
                   help=f"the rod's radius for self-collision (default {DEFAULT_RADIUS}, as in "
                        "configs/; 0 turns self-collision off)")
    p.add_argument("--weight", metavar="W", default="0",
                   help="the rod's weight per unit length (default 0, the paper's weightless "
                        "rod); gravity along -z of the base frame, the base horizontal")
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT,
                   help=f"output directory (default {DEFAULT_OUT})")
    jobopts.add_arguments(p, None, "worker processes (default: the cores, at most 2; results "
                          "do not depend on it)", "chunk")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")


def _ms(x: np.ndarray) -> str:
    return f"median {1e3 * np.median(x):.2f}, mean {1e3 * np.mean(x):.2f}"


def _claim_lines(rows) -> list[str]:
    from ..experiments import claim_bins, claim_check

    bins = claim_bins(rows)
    fails = claim_check(rows)
    claim = "A-connection at least as likely as B-connection at every distance"
    if not bins:
        return [f"claim \"{claim}\": too few pairs to test (no bin of >= 20 pairs)"]
    if not fails:
        return [f"claim \"{claim}\": holds in all {len(bins)} bins of >= 20 pairs "
                "(distance in A, B and U; B above A by more than 2 standard errors nowhere)"]
    return ([f"claim \"{claim}\": does NOT hold in {len(fails)} of {len(bins)} bins:"]
            + [f"  {x}" for x in fails])


def summary(result, written: list[str]) -> list[str]:
    """The lines printed after a connection experiment (one rod, or a sweep over rods)."""
    from ..experiments import TIME_PARTS, rods_of

    r = result
    n = len(r.rows)
    sweep = r.rows.shape[1] == 20
    if sweep:
        what = f"{len(r.stiffness)} rods"
        res = ", ".join(f"{x:g}" for x in r.resolution)
    else:
        what = "stiffness " + ",".join(f"{x:g}" for x in r.stiffness)
        res = f"{r.resolution:g}"
    found, computed = r.chunks
    lines = [
        f"connection experiment: {n} pairs of valid samples (seed {r.seed}, {what}, "
        f"radius {r.radius:g}{f', weight {r.weight:g}' if r.weight else ''}, "
        f"A resolution {res}) on {r.where}, {r.wall_s:.1f} s wall "
        f"({1e3 * r.wall_s / n:.2f} ms per pair)",
    ]
    if found:
        lines.append(f"resumed: {found} chunks from the interrupted run, {computed} computed "
                     "now")
    for c, rows in rods_of(r.rows):
        k = len(rows)
        head = f"rod {','.join(f'{x:g}' for x in c)}: " if sweep else ""
        lines.append(f"{head}A-connected: {int(rows[:, 15].sum())} of {k} "
                     f"({100 * rows[:, 15].mean():.1f} %); B-connected: "
                     f"{int(rows[:, 16].sum())} of {k} ({100 * rows[:, 16].mean():.1f} %)")
        lines.extend(f"{head}{x}" if i == 0 else x for i, x in enumerate(_claim_lines(rows)))
    lines.append("time per pair [ms]: " + "; ".join(
        f"{name} {_ms(r.times[:, i])}" for i, name in enumerate(TIME_PARTS)))
    lines.append(f"wrote {', '.join(written)}")
    return lines


def _connection_run(args: argparse.Namespace) -> int:
    from .. import jobs
    from ..atomic import check_output_dir
    from ..experiments import run_connection, write_outputs

    check_output_dir(args.out)
    pairs = option(args.pairs, "--pairs", checks.integer, int, low=1)
    seed = option(args.seed, "--seed", checks.seed, int)
    triples = stiffness_list(args.stiffness)
    radius = option(args.radius, "--radius", checks.number, strict=False)
    weight = option(args.weight, "--weight", checks.number, strict=False)
    processes = jobopts.processes(args)
    announce_compiling(args.quiet)
    result = run_connection(pairs, seed, stiffness=triples[0] if len(triples) == 1 else triples,
                            radius=radius, processes=processes, progress=not args.quiet,
                            out_dir=args.out, cluster=args.cluster, resume=args.resume,
                            weight=weight)
    with jobs.deferred_interrupts():
        written = write_outputs(args.out, result)  # one set (rodplan.atomic.write_set)
        jobs.clear(args.out, "connection")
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
