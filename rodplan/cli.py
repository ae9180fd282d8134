"""The ``rodplan`` command line: parse, call, print, exit status.

The subcommands are the modules of :mod:`rodplan.commands` (``commands/<name>.py`` is
``rodplan <name>``). Exit status: 0 success, 1 not solved (or a failure while running), 2 bad
input. A :class:`~rodplan.errors.RodplanError` is printed as one line on stderr, without a
traceback; progress of long runs goes to stderr too.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from . import commands
from .commands.common import EXIT_BAD_INPUT, EXIT_NOT_SOLVED, say
from .errors import InvalidInputError, RodplanError, Terminated, raise_terminated
from .threads import requested


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``rodplan`` and every subcommand (``args.run`` is the command)."""
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="rodplan",
        description="Quasi-static manipulation planning for a Kirchhoff elastic rod "
                    "(Bretl & McCarthy 2014) with OMPL.",
    )
    parser.add_argument("--version", action="version", version=f"rodplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module in commands.load().items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rodplan`` console script; returns the exit status."""
    if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
        # SIGTERM -> Terminated, so that outputs being written are cleaned up on the way out
        signal.signal(signal.SIGTERM, raise_terminated)
    try:
        # inside the try: the subcommands' imports (numba, OMPL) take a second or more
        args = build_parser().parse_args(argv)
        requested()  # RODPLAN_THREADS: a bad value is bad input before any work
        return args.run(args)
    except InvalidInputError as e:
        say(str(e))
        return EXIT_BAD_INPUT
    except RodplanError as e:
        say(str(e))
        return EXIT_NOT_SOLVED
    except KeyboardInterrupt as e:  # SIGINT; rodplan.jobs.Interrupted: also SIGTERM, and why
        say(f"interrupted: {e}" if str(e) else "interrupted")
        return 128 + getattr(e, "signum", signal.SIGINT)
    except Terminated:
        say("terminated")
        return 128 + signal.SIGTERM
    except BrokenPipeError:  # stdout closed early (`rodplan planners | head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_NOT_SOLVED


if __name__ == "__main__":  # run the registered module, not a second copy of it
    from rodplan.cli import main as _main

    sys.exit(_main())
