"""``rodplan planners [NAME]``: the OMPL planners rodplan can use; with NAME, its parameters
with their default values and OMPL's suggested ranges."""

from __future__ import annotations

import argparse

from ..errors import InvalidInputError
from .common import EXIT_OK

HELP = "list the OMPL planners, or one planner's parameters with defaults and ranges"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", nargs="?",
                   help="show this planner's parameters: name, default value and OMPL's "
                        "suggested range (low:step:high, or the choices a,b)")


def run(args: argparse.Namespace) -> int:
    from ..planning.registry import planner_param_names, planner_params, planners

    if args.name is None:
        for n in planners():
            params = planner_param_names(n)
            print(f"{n}: {', '.join(params) if params else '(no parameters)'}")
        return EXIT_OK
    try:
        params = planner_params(args.name)
    except InvalidInputError as e:
        raise InvalidInputError(f"NAME: {e}") from None
    n = len(params)
    print(f"{args.name}: {n or 'no'} parameter{'' if n == 1 else 's'}"
          + (": name = default  (OMPL's suggested range: low:step:high, or the choices)"
             if n else ""))
    width = max((len(p.name) for p in params), default=0)
    for p in params:
        value = p.default if p.at_setup == p.default else f"{p.default} -> {p.at_setup} at setup*"
        print(f"  {p.name:<{width}} = {value}" + (f"  ({p.range})" if p.range else ""))
    if any(p.at_setup != p.default for p in params):
        print("* OMPL chooses this value when the planner is set up, from the state space; "
              "shown for a 6-D box [-1, 1]^6 (a range scales with the sampling box)")
    return EXIT_OK
