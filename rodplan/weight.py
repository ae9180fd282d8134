"""The rod's weight in problem files: ``rod: {weight: W}`` or ``rod: {density: rho}``, and
``gravity: [gx, gy, gz]``.

- ``rod.weight``: force per unit length in the rod's units (N/m for a rod in metres and
  newtons), >= 0; 0 (or absent) is the paper's weightless rod, exactly as before.
- ``rod.density``: mass per unit volume in SI units (kg/m^3) with a circular section of
  ``rod.radius`` (> 0): weight = density * pi r^2 * STANDARD_GRAVITY (N/m, so the problem's
  lengths are metres). Give weight or density, not both.
- ``gravity``: the direction of gravity in the world frame (normalised; default [0, 0, -1]).
  The base gripper's pose (``base_pose``) turns it into the base frame, where the mechanics
  work (``rodplan.Rod``): with weight the verdict and the shapes depend on the base's
  orientation.

The mechanics (the kernel's docstring, "A rod with weight"): the shapes depend on the load
through w L^3 / c only. Sampling with weight: a = 0 is no longer the straight rod; the rod at
rest, carrying its weight at the base (tip wrench zero), is near the weight's own base wrench
a_w = (L^2 / 2 e1 x w, L w) (``Rod.weight_wrench``), which the box must contain for the
hanging shapes to be sampled: |a_w| = (w L^2 / 2, w L), so with the paper's box
(|m| <= 2 pi c / L, |f| <= 100 c / L^2) that is w L^3 / c <= 4 pi, far above real wires
(0.77 for the README's steel wire). With the base not vertical no chart point is abnormal.
"""

from __future__ import annotations

import math

import numpy as np

from . import checks
from .errors import ProblemError

#: standard gravity [m/s^2], for ``rod.density``
STANDARD_GRAVITY = 9.80665


def weight_from_spec(rod_d: dict, top: dict, radius: float) -> tuple[float, np.ndarray]:
    """(weight per unit length, gravity direction (3,) unit) of a problem file's mapping
    ``top`` and its ``rod`` mapping ``rod_d``; ProblemError (one line) on bad values."""
    if "weight" in rod_d and "density" in rod_d:
        raise ProblemError("rod.density: give either rod.weight or rod.density, not both")
    weight = 0.0
    if "weight" in rod_d:
        weight = checks.number(rod_d["weight"], "rod.weight", strict=False, error=ProblemError)
    elif "density" in rod_d:
        rho = checks.number(rod_d["density"], "rod.density", strict=False, error=ProblemError)
        if radius <= 0.0:
            raise checks.fail("rod.radius", "must be > 0 with rod.density (the section's "
                              "radius)", radius, ProblemError)
        weight = rho * math.pi * radius**2 * STANDARD_GRAVITY
    gravity = checks.direction(top.get("gravity", (0.0, 0.0, -1.0)), "gravity",
                               error=ProblemError)
    return weight, gravity
