"""The rod's collision geometry: self-collision and obstacles (python-fcl).

- :mod:`.sampling`: how many nodes, how far to skip neighbours, how much to inflate.
- :mod:`.geometry`: numba kernels (segment distances, self-collision, pre-filter).
- :mod:`.selfcollision`: the self-collision methods (numba, numpy, fcl).
- :mod:`.obstacles`: obstacle types and the problem file's ``obstacles:`` list.
- :mod:`.meshes`: mesh files (trimesh), closedness, inside tests.
- :mod:`.checker`: :class:`RodCollision`, the checker FREECONF uses, and clearance.

The tests hold these to a brute-force reference of their own, tests/collision_reference.py.
"""

from .checker import Clearance as Clearance
from .checker import ObstacleHit as ObstacleHit
from .checker import RodCollision as RodCollision
from .checker import SelfHit as SelfHit
from .obstacles import OBSTACLE_TYPES as OBSTACLE_TYPES
from .obstacles import Obstacle as Obstacle
from .obstacles import obstacle_from_spec as obstacle_from_spec
from .obstacles import obstacles_from_spec as obstacles_from_spec
from .obstacles import pose_from_spec as pose_from_spec
from .sampling import curvature_bound as curvature_bound
from .sampling import nodes_for as nodes_for
from .sampling import skip_gap as skip_gap
from .selfcollision import SELF_COLLISION_METHODS as SELF_COLLISION_METHODS

__all__ = [
    "OBSTACLE_TYPES",
    "SELF_COLLISION_METHODS",
    "Clearance",
    "Obstacle",
    "ObstacleHit",
    "RodCollision",
    "SelfHit",
    "curvature_bound",
    "nodes_for",
    "obstacle_from_spec",
    "obstacles_from_spec",
    "pose_from_spec",
    "skip_gap",
]
