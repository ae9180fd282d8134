"""The ``rodplan`` command line: parse, call, print, exit status.

Subcommands live in the ``COMMANDS`` registry (name -> :class:`Command`); a new one is a
function that adds its arguments and a function that runs it, registered with
:func:`register`. Exit status: 0 success, 1 not solved (or a failure while running), 2 bad
input. A :class:`~rodplan.errors.RodplanError` is printed as one line on stderr, without a
traceback; progress of long runs goes to stderr too.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

from .errors import InvalidInputError, RodplanError, Terminated

EXIT_OK, EXIT_NOT_SOLVED, EXIT_BAD_INPUT = 0, 1, 2


@dataclass(frozen=True)
class Command:
    """A subcommand: ``add_arguments(parser)`` and ``run(args) -> exit status``."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


COMMANDS: dict[str, Command] = {}


def register(name: str, help: str, add_arguments, run) -> None:
    """Add a subcommand to ``COMMANDS`` (a name can be registered once)."""
    if name in COMMANDS:
        raise ValueError(f"subcommand {name!r} is already registered")
    COMMANDS[name] = Command(help, add_arguments, run)


def _err(msg: str) -> None:
    print(f"rodplan: {msg}", file=sys.stderr, flush=True)


class _Progress:
    """One-line progress messages on stderr (only after the first second)."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.t0 = time.perf_counter()

    def __call__(self, msg: str) -> None:
        if not self.quiet and time.perf_counter() - self.t0 >= 1.0:
            print(f"rodplan: {msg}", file=sys.stderr, flush=True)


def _positive_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not x > 0 or x == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return x


def _seed(text: str) -> int:
    from .problem import SEED_MAX

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= n <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, {SEED_MAX}], got {n}")
    return n


# ---- rodplan plan ----
def _plan_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", metavar="PROBLEM.yaml", help="problem file (CONTRACT section 4)")
    p.add_argument("--planner", metavar="NAME",
                   help="OMPL geometric planner class name (overrides planner.name; the "
                        "file's planner.params are then not used)")
    p.add_argument("--time", metavar="SECONDS", type=_positive_float,
                   help="time limit for planning (overrides planner.time_limit)")
    p.add_argument("--seed", metavar="N", type=_seed, help="random seed (overrides seed)")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default: out/<problem file name without .yaml>)")
    p.add_argument("--no-simplify", action="store_true",
                   help="keep the planner's path as it is (no PathSimplifier)")
    p.add_argument("--resolution", metavar="DA", type=_positive_float,
                   help="motion-check resolution in chart units (default: "
                        "rodplan.planning.validity.default_resolution)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.add_argument("--show", action="store_true",
                   help="also write the storyboard DIR/storyboard.png (as `rodplan show DIR`)")


def _plan_run(args: argparse.Namespace) -> int:
    from .atomic import check_output_dir
    from .export import write_result
    from .planning import plan
    from .planning.registry import planner_class
    from .planning.solve import check_resolution
    from .problem import load_problem

    problem = load_problem(args.problem)
    if args.planner is not None:
        try:
            planner_class(args.planner)
        except InvalidInputError as e:
            raise InvalidInputError(f"--planner: {e}") from None
        if args.planner != problem.planner and problem.planner_params:
            _err(f"note: planner.params of the file are for {problem.planner}; not used "
                 f"with --planner {args.planner}")
    out = args.out or os.path.join("out", os.path.splitext(os.path.basename(args.problem))[0])
    check_output_dir(out)  # before planning, not after
    check_resolution(problem, args.resolution, "--resolution")
    progress = _Progress(args.quiet)
    result = plan(problem, planner=args.planner, time_limit=args.time, seed=args.seed,
                  simplify=not args.no_simplify, resolution=args.resolution, progress=progress)
    written = write_result(out, result, problem)
    if result.exact:
        print(f"solved exactly with {result.planner} in {result.time_s:.2f} s (seed "
              f"{result.seed}): {len(result.waypoints)} waypoints, {len(result.path)} states, "
              f"path length {result.path_length_a:.4g} in A")
    elif result.solved:
        print(f"only approximately solved with {result.planner} in {result.time_s:.2f} s "
              f"(seed {result.seed}): {result.message}")
    else:
        print(f"not solved with {result.planner} in {result.time_s:.2f} s (seed "
              f"{result.seed}): {result.message}")
    if args.show and result.solved:
        from . import plots

        written.append(plots.storyboard(plots.load_plan_output(out),
                                        os.path.join(out, "storyboard.png")))
    print(f"wrote {', '.join(written)}")
    return EXIT_OK if result.exact else EXIT_NOT_SOLVED


# ---- rodplan check ----
def _check_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", metavar="PROBLEM.yaml", help="problem file (CONTRACT section 4)")


def _check_run(args: argparse.Namespace) -> int:
    from .problem import load_problem, state_verdict

    problem = load_problem(args.problem, check_states=False)
    all_ok = True
    for key, a in problem.points():
        ok, why = state_verdict(problem, a)
        all_ok &= ok
        print(f"{key}: {'valid' if ok else 'invalid: ' + why}")
    return EXIT_OK if all_ok else EXIT_NOT_SOLVED


# ---- rodplan planners ----
def _planners_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", nargs="?", help="show this planner's parameters")


def _planners_run(args: argparse.Namespace) -> int:
    from .planning.registry import planner_param_names, planners

    names = [args.name] if args.name else list(planners())
    for n in names:
        params = planner_param_names(n)
        print(f"{n}: {', '.join(params) if params else '(no parameters)'}")
    return EXIT_OK


register("plan", "plan a path from a problem file", _plan_args, _plan_run)
register("check", "say whether the start, via points and goal are valid, and why not",
         _check_args, _check_run)
register("planners", "list the OMPL planners and their parameters", _planners_args,
         _planners_run)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="rodplan",
        description="Quasi-static manipulation planning for a Kirchhoff elastic rod "
                    "(Bretl & McCarthy 2014) with OMPL.",
    )
    parser.add_argument("--version", action="version", version=f"rodplan {__version__}")
    _load_command_modules()
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, cmd in COMMANDS.items():
        cmd.add_arguments(sub.add_parser(name, help=cmd.help, description=cmd.help))
    return parser


def _load_command_modules() -> None:
    """Import the subcommand modules of rodplan.commands (each registers itself)."""
    import importlib

    from .commands import MODULES

    for name in MODULES:
        try:
            importlib.import_module(f"rodplan.commands.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"rodplan.commands.{name}":
                raise


def _terminate(signum, frame) -> None:
    """SIGTERM -> Terminated, so that outputs being written are cleaned up on the way out."""
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rodplan`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _terminate)
    try:
        return COMMANDS[args.command].run(args)
    except InvalidInputError as e:
        _err(str(e))
        return EXIT_BAD_INPUT
    except RodplanError as e:
        _err(str(e))
        return EXIT_NOT_SOLVED
    except KeyboardInterrupt:
        _err("interrupted")
        return 130
    except Terminated:
        _err("terminated")
        return 128 + signal.SIGTERM
    except BrokenPipeError:  # stdout closed early (`rodplan planners | head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_NOT_SOLVED


if __name__ == "__main__":  # run the registered module, not a second copy of it
    from rodplan.cli import main as _main

    sys.exit(_main())
