"""The options of commands that run chunked jobs (:mod:`rodplan.jobs`): ``--processes``,
``--cluster``, ``--resume``, added and checked in one place."""

from __future__ import annotations

import argparse

from .. import checks
from ..errors import InvalidInputError
from .common import option


def add_arguments(p: argparse.ArgumentParser, processes_default: str | None,
                  processes_help: str, chunk: str) -> None:
    """--processes P (default ``processes_default``), --cluster ADDRESS, --resume; ``chunk``
    names what one chunk is (for the help)."""
    p.add_argument("--processes", metavar="P", default=processes_default, help=processes_help)
    p.add_argument("--cluster", metavar="ADDRESS", default=None,
                   help=f"run the {chunk}s on this Dask scheduler (e.g. tcp://127.0.0.1:8786; "
                        "the same results as local processes)")
    p.add_argument("--resume", action="store_true",
                   help=f"finish an interrupted run in DIR (its finished {chunk}s are kept)")


def processes(args: argparse.Namespace) -> int | None:
    """--processes checked (an integer >= 1, or None when not given), and not with
    --cluster."""
    n = option(args.processes, "--processes", checks.integer, int, low=1)
    if n is None:
        return None
    if args.cluster is not None:
        raise InvalidInputError(f"--processes: not used with --cluster {args.cluster} (the "
                                "cluster's workers run the work)")
    return n
