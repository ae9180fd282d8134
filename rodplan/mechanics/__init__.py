"""Mechanics of the Kirchhoff elastic rod: the chart A, equilibria and Theorem 7."""

from .equilibrium_shape import Equilibrium as Equilibrium
from .rod import Rod as Rod

__all__ = ["Equilibrium", "Rod"]
