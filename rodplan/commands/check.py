"""``rodplan check PROBLEM.yaml``: is each of the start, via points and goal valid, and why not."""

from __future__ import annotations

import argparse

from .common import EXIT_NOT_SOLVED, EXIT_OK, add_problem_argument, load_problem

HELP = "say whether the start, via points and goal are valid, and why not"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_problem_argument(p)


def run(args: argparse.Namespace) -> int:
    from ..problem import state_verdict

    problem = load_problem(args.problem, False, check_states=False)
    all_ok = True
    for key, a in problem.points():
        ok, why = state_verdict(problem, a)
        all_ok &= ok
        print(f"{key}: {'valid' if ok else 'invalid: ' + why}")
    return EXIT_OK if all_ok else EXIT_NOT_SOLVED
