"""rodplan: quasi-static manipulation planning for a Kirchhoff elastic rod.

Bretl & McCarthy, "Quasi-static manipulation of a Kirchhoff elastic rod based on a geometric
analysis of equilibrium configurations", IJRR 33(1), 2014.

The front door: :class:`Rod` and :class:`Equilibrium` (the mechanics), :class:`FreeConf` (the
validity of a chart point), :func:`load_problem` (a problem file -> a validated Problem) and
:func:`plan` (a Problem -> a PlanResult, with OMPL), and the errors (all :class:`RodplanError`).
All of them but the errors are imported on first use, so ``import rodplan`` loads neither
numba nor OMPL (and the command line can answer Ctrl-C in one line from its first moment).
"""

from .errors import (
    IntegrationError as IntegrationError,
)
from .errors import (
    InvalidInputError as InvalidInputError,
)
from .errors import (
    PlanningError as PlanningError,
)
from .errors import (
    ProblemError as ProblemError,
)
from .errors import (
    RodplanError as RodplanError,
)

__version__ = "0.1.0"

#: name -> (module, attribute) of the exports imported on first use
_LAZY = {
    "Equilibrium": ("rodplan.mechanics", "Equilibrium"),
    "Rod": ("rodplan.mechanics", "Rod"),
    "PlanarEquilibrium": ("rodplan.mechanics.planar", "PlanarEquilibrium"),
    "PlanarRod": ("rodplan.mechanics.planar", "PlanarRod"),
    "FreeConf": ("rodplan.freeconf", "FreeConf"),
    "load_problem": ("rodplan.problem", "load_problem"),
    "plan": ("rodplan.planning.solve", "plan"),
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'rodplan' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "Equilibrium",
    "FreeConf",
    "IntegrationError",
    "InvalidInputError",
    "PlanarEquilibrium",
    "PlanarRod",
    "PlanningError",
    "ProblemError",
    "Rod",
    "RodplanError",
    "load_problem",
    "plan",
]
