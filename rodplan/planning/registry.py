"""Every OMPL geometric planner by its class name, and its parameters through ``params()``.

The registry is built by scanning ``ompl.geometric`` for subclasses of ``ompl.base.Planner``,
so it follows the installed OMPL. Planners that cannot plan in a plain RealVectorStateSpace
are left out, each with its reason (``EXCLUDED``). Unknown names and parameters raise
:class:`~rodplan.errors.InvalidInputError` listing the valid ones.
"""

from __future__ import annotations

import functools
import inspect
import re
from dataclasses import dataclass

from ..errors import InvalidInputError
from ..problem_file import short_repr
from ._ompl import ob, og, ou

#: planners of ompl.geometric that cannot run here, and why
EXCLUDED = {
    "STRRTstar": "plans in space-time (needs a SpaceTimeStateSpace)",
    "SPARS": "runs its own threads, which crash with a validity checker written in Python "
             "(OMPL's own warning; the process dies with SIGSEGV)",
    "SPARStwo": "runs its own threads, which crash with a validity checker written in Python "
                "(OMPL's own warning; the process dies with SIGSEGV)",
}

#: the named planners every release must run (tests/test_planning.py solves configs/figure1.yaml
#: with each; scripts/bench_classes.py --planners required runs them over the problem classes)
REQUIRED = ("PRM", "LazyPRM", "RRTConnect", "PRMstar", "LazyPRMstar", "RRT", "RRTstar",
            "BITstar", "KPIECE1", "SBL", "EST", "BiEST")

#: lazy roadmap planners: they take milestones from the plain state sampler and check them
#: only when a path through them is tried; with about 2 % of the paper's box stable, most
#: milestones are invalid and a path of valid ones can take very long to appear (LazyPRM
#: missed the 10 s limit in 3 of 30 far-apart problems), so plan() gives them uniform
#: samples that are valid (validity.ValidUniformStateSampler)
VALID_MILESTONES = frozenset({"LazyPRM", "LazyPRMstar"})
#: PRM and PRMstar spend a third of their time expanding the roadmap by random bounces from
#: weakly connected milestones towards states of the space's plain sampler, uniform in the
#: box; plan() gives them valid states there too (validity.ValidUniformStateSampler), so a
#: bounce heads for the free set instead of the 95-99 % of the box that is not
VALID_BOUNCES = frozenset({"PRM", "PRMstar"})


@functools.cache
def planners() -> dict[str, type]:
    """Name -> planner class, for every usable geometric planner of the installed OMPL."""
    found = {}
    for name, obj in inspect.getmembers(og, inspect.isclass):
        if issubclass(obj, ob.Planner) and obj is not ob.Planner and name not in EXCLUDED:
            found[name] = obj
    return dict(sorted(found.items(), key=lambda kv: kv[0].lower()))


def planner_class(name: str) -> type:
    """The planner class called ``name`` (case-sensitive, OMPL's spelling)."""
    table = planners()
    if name in table:
        return table[name]
    hint = ""
    if name in EXCLUDED:
        hint = f" ({name} {EXCLUDED[name]})"
    else:
        close = [n for n in table if n.lower() == str(name).lower()]
        if close:
            hint = f" (did you mean {close[0]}?)"
    raise InvalidInputError(
        f"unknown planner {name!r}{hint}; valid planners: {', '.join(table)}"
    )


def param_names(planner) -> list[str]:
    """Names of the parameters a planner instance declares through ``params()``."""
    names = ou.vectorString()
    planner.params().getParamNames(names)
    return sorted(names)


def _as_param_string(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, (int, float, str)):
        return str(value)
    raise InvalidInputError(f"must be a number, a bool or a string, got {value!r}")


#: an OMPL range suggestion of an integer parameter: "low:high" or "low:step:high"
_INT_RANGE = re.compile(r"^(\d+):(?:\d+:)?(\d+)$")


def _check_integer(planner, name: str, key: str, value) -> None:
    """Integer parameters (counts, sizes, choices: OMPL gives them an integer range
    suggestion) must be integers in [0, the suggestion's upper end]. OMPL parses them with
    std::stoul into unsigned ints, so -5 wraps to 4294967291 and 400 digits raise
    out_of_range; and several size memory up front (PRM's and LazyPRM's
    max_nearest_neighbors reserves that many neighbours, AITstar's samples_per_batch a batch):
    1e9 is a MemoryError."""
    m = _INT_RANGE.match(planner.params()[key].getRangeSuggestion().strip())
    if m is None:
        return
    high = int(m.group(2))
    n = value
    if isinstance(value, str):
        try:
            n = int(value.strip())
        except ValueError:
            n = None
    elif isinstance(value, float) and value.is_integer():
        n = int(value)
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= high:
        raise InvalidInputError(
            f"parameter {key!r} of planner {name}: must be an integer in [0, {high}] (OMPL's "
            f"range for it), got {short_repr(value)}")


def set_params(planner, name: str, params: dict) -> None:
    """Set each (key, value) of ``params`` on ``planner`` (called ``name``) via ``params()``."""
    valid = param_names(planner)
    for key, value in params.items():
        if key not in valid:
            raise InvalidInputError(
                f"unknown parameter {key!r} for planner {name}; valid parameters: "
                f"{', '.join(valid) if valid else '(none)'}"
            )
        _check_integer(planner, name, key, value)
        try:
            text = _as_param_string(value)
        except InvalidInputError as e:
            raise InvalidInputError(f"parameter {key!r} of planner {name}: {e}") from None
        try:
            accepted = planner.params().setParam(key, text)
        except RuntimeError:  # OMPL's lexical conversion failed
            accepted = False
        if not accepted:
            rng = planner.params()[key].getRangeSuggestion()
            raise InvalidInputError(
                f"parameter {key!r} of planner {name}: OMPL rejected the value {value!r}"
                + (f" (suggested range {rng})" if rng else "")
            )


def make_planner(name: str, si, params: dict | None = None):
    """A planner instance of class ``name`` for ``si`` with ``params`` set."""
    cls = planner_class(name)
    planner = cls(si)
    set_params(planner, name, dict(params or {}))
    return planner


@functools.cache
def _probe_si():
    """A 6-D box [-1, 1]^6 where every state is valid, to probe planners without a problem."""
    space = ob.RealVectorStateSpace(6)
    bounds = ob.RealVectorBounds(6)
    bounds.setLow(-1.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(ob.AllValidStateValidityChecker(si))
    si.setup()
    return si


def planner_param_names(name: str) -> list[str]:
    """Parameter names of planner ``name`` (from a probe instance; no problem needed)."""
    return param_names(planner_class(name)(_probe_si()))


@dataclass(frozen=True)
class PlannerParam:
    """One parameter of a planner, as strings: its name, the value of a new instance
    (``default``), the value after ``setup()`` on the probe space (``at_setup``: OMPL chooses
    some values there, e.g. ``range`` 0 becomes a fraction of the space's extent), and OMPL's
    suggested range (``low:step:high``, or the choices ``a,b``; empty when OMPL has none)."""

    name: str
    default: str
    at_setup: str
    range: str


def planner_params(name: str) -> list[PlannerParam]:
    """The parameters of planner ``name``: defaults, values after setup on the probe space
    (the 6-D box [-1, 1]^6, every state valid), suggested ranges."""
    si = _probe_si()
    planner = planner_class(name)(si)
    ps = planner.params()
    names = param_names(planner)
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)  # some getters warn that their option is obsolete
    try:
        default = {k: ps[k].getValue() for k in names}
        pdef = ob.ProblemDefinition(si)
        state = ob.State(si.getStateSpace())
        for i in range(6):
            state()[i] = 0.0
        pdef.setStartAndGoalStates(state, state)
        planner.setProblemDefinition(pdef)
        planner.setup()
        return [PlannerParam(k, default[k], ps[k].getValue(), ps[k].getRangeSuggestion())
                for k in names]
    finally:
        ou.setLogLevel(level)


def check_params(name: str, params: dict) -> None:
    """Raise InvalidInputError if ``params`` has a key or value planner ``name`` rejects."""
    set_params(planner_class(name)(_probe_si()), name, dict(params))
