"""What the subcommands share: exit statuses, messages on stderr, option conversion.

Exit status: 0 success, 1 not solved (or a failure while running), 2 bad input. Options are
converted and checked in a command's ``run`` by :func:`option`, with the validators of
:mod:`rodplan.checks`, so a bad option is one line naming it and the text given, exit 2, like a
bad key of a problem file.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

EXIT_OK, EXIT_NOT_SOLVED, EXIT_BAD_INPUT = 0, 1, 2


def say(msg: str) -> None:
    """One line ``rodplan: msg`` on stderr."""
    print(f"rodplan: {msg}", file=sys.stderr, flush=True)


class Progress:
    """One-line progress messages on stderr (only after the first second; none if quiet)."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.t0 = time.perf_counter()

    def __call__(self, msg: str) -> None:
        if not self.quiet and time.perf_counter() - self.t0 >= 1.0:
            say(msg)


def option(text: str | None, name: str, check: Callable, parse: Callable = float, **kw):
    """The value of option ``name`` given as ``text`` (None if not given): ``parse(text)``,
    then ``check(value, name, **kw)`` from :mod:`rodplan.checks`; text that does not parse is
    refused by the check with the text shown."""
    if text is None:
        return None
    try:
        value = parse(text)
    except ValueError:
        value = text  # not a number: the check refuses it
    return check(value, name, got=text, **kw)


def add_problem_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", metavar="PROBLEM.yaml",
                   help="problem file (YAML; see the README's section Problem files)")


def add_planning_options(p: argparse.ArgumentParser, *, time: str, seed: str, out: str,
                         no_simplify: str) -> None:
    """The options of the commands that plan (``plan``, ``benchmark``), with their helps;
    ``run`` converts them with :func:`option` (--time, --seed, --resolution)."""
    p.add_argument("--time", metavar="SECONDS", help=time)
    p.add_argument("--seed", metavar="N", help=seed)
    p.add_argument("--out", metavar="DIR", help=out)
    p.add_argument("--no-simplify", action="store_true", help=no_simplify)
    add_resolution_and_quiet(p)


def add_resolution_and_quiet(p: argparse.ArgumentParser) -> None:
    """--resolution (the motion check's, in chart units) and --quiet, for every command that
    checks motions (``plan``, ``benchmark``, ``roadmap build``)."""
    p.add_argument("--resolution", metavar="DA",
                   help="motion-check resolution in chart units (default: "
                        "rodplan.planning.validity.default_resolution)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")


def load_problem(path: str, quiet: bool, *, check_states: bool = True):
    """:func:`rodplan.problem.load_problem`, saying first (unless ``quiet``) when numba is
    about to compile: after the file's keys and values are checked (bad input stays one line)
    and before the start, via points and goal are (the kernels' first call)."""
    from ..problem import load_problem as load
    from ..problem import validate

    problem = load(path, check_states=False)
    announce_compiling(quiet)
    return validate(problem) if check_states else problem


def announce_compiling(quiet: bool) -> None:
    """Say once, on stderr, that numba is about to compile rodplan's kernels (their cache is
    cold: a new machine, a fresh install or changed kernel sources), unless ``quiet``."""
    if quiet:
        return
    from ..jit import cache_is_cold

    if cache_is_cold():
        say("compiling the numba kernels for this machine (once, about a minute; cached "
            "afterwards)")
