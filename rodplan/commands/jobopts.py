"""The options of commands that run chunked jobs (:mod:`rodplan.jobs`): ``--processes``,
``--cluster``, ``--resume``, added and checked in one place."""

from __future__ import annotations

import argparse

from ..errors import InvalidInputError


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
    if args.processes is None:
        return None
    try:
        n = int(args.processes)
    except ValueError:
        n = 0
    if n < 1:
        raise InvalidInputError(f"--processes: expected an integer >= 1, got "
                                f"{args.processes!r}")
    if args.cluster is not None:
        raise InvalidInputError(f"--processes: not used with --cluster {args.cluster} (the "
                                "cluster's workers run the work)")
    return n
