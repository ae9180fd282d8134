"""An arm carrying the moving gripper: kinematics, reachability along the path, collisions."""

from .arm import Arm

__all__ = ["Arm"]
