"""rodplan: quasi-static manipulation planning for a Kirchhoff elastic rod.

Bretl & McCarthy, "Quasi-static manipulation of a Kirchhoff elastic rod based on a geometric
analysis of equilibrium configurations", IJRR 33(1), 2014.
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
from .mechanics import Equilibrium as Equilibrium
from .mechanics import Rod as Rod
from .mechanics.planar import PlanarEquilibrium as PlanarEquilibrium
from .mechanics.planar import PlanarRod as PlanarRod

__version__ = "0.1.0"

__all__ = [
    "Equilibrium",
    "IntegrationError",
    "InvalidInputError",
    "PlanarEquilibrium",
    "PlanarRod",
    "PlanningError",
    "ProblemError",
    "Rod",
    "RodplanError",
]
