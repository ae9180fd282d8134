"""What a user knows, as the chart needs it: materials, strain limits, gripper poses, wrenches.

Problem files may give, instead of chart points a = (m, f) and a stiffness triple:

- ``rod: {material: {young_modulus: E, shear_modulus: G, yield_strain: e}, radius: r}``: a
  circular section, c1 = G J, c2 = c3 = E I with J = pi r^4 / 2, I = pi r^4 / 4
  (:func:`material_stiffness`); ``yield_strain`` (or ``max_strain``) makes every state whose
  surface strain exceeds it invalid (:class:`StrainLimit`);
- a start, via point or goal as the moving gripper's pose (``gripper``), the wrench a
  force/torque sensor at the base gripper reads (``wrench``), or a seen centre line
  (``shape``); :func:`resolve_point` turns each into a chart point.

The wrench convention (paper eq. (34) at t = 0): a = (m(0), f(0)) is the moment and force the
rod exerts on the base gripper, at the base frame's origin, in base-frame coordinates. A sensor
frame at position p and rotation R in the base frame reading (m_S, f_S) in its own frame, moment
about its own origin, gives a = (R m_S + p x (R f_S), R f_S) (:func:`wrench_to_chart`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError, ProblemError

#: nodes along the centre line at which the strain limit is checked (at least)
STRAIN_NODES = 51


def material_stiffness(young_modulus: float, shear_modulus: float, radius: float) -> np.ndarray:
    """(c1, c2, c3) = (G J, E I, E I) of a solid circular section of the given radius, with
    J = pi r^4 / 2 and I = pi r^4 / 4 [force * length^2 in the units of E, G and r]."""
    r4 = float(radius) ** 4
    EI = float(young_modulus) * math.pi * r4 / 4.0
    GJ = float(shear_modulus) * math.pi * r4 / 2.0
    return np.array([GJ, EI, EI])


@dataclass(frozen=True)
class StrainLimit:
    """States whose largest surface strain exceeds ``limit`` are invalid.

    For a circular section (c2 = c3) the twisting moment m1 is constant along the rod and the
    bending moment at s has norm sqrt(|m_w(s)|^2 - m1^2), with m_w(s) = m(0) - p(s) x f(0) the
    moment in the base frame (the balance of eq. (34): R m + p x R f is constant). So at each
    node the bending strain is radius * curvature = r sqrt(|m_w|^2 - m1^2) / c2, from the
    centre line alone, and the shear strain of twist is r |m1| / c1.
    """

    radius: float
    stiffness: tuple
    limit: float
    key: str = "rod.material.yield_strain"

    def strains(self, A: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                      np.ndarray]:
        """(bending (k,), at node (k,), twist (k,)): the largest bending strain over the nodes
        of ``positions`` (k, n, 3) (base frame), where, and the shear strain of twist."""
        c1, c2, _ = self.stiffness
        M, F = A[:, None, :3], A[:, None, 3:]
        mw = M - np.cross(positions, F)
        m1sq = A[:, 0, None] ** 2
        bend = self.radius * np.sqrt(np.maximum(np.sum(mw * mw, axis=2) - m1sq, 0.0)) / c2
        i = np.argmax(bend, axis=1)
        return bend[np.arange(len(A)), i], i, self.radius * np.abs(A[:, 0]) / c1

    def exceeds(self, A: np.ndarray, positions: np.ndarray) -> np.ndarray:
        bend, _, twist = self.strains(A, positions)
        return (bend > self.limit) | (twist > self.limit)

    def explain(self, a: np.ndarray, positions: np.ndarray, length: float) -> str | None:
        """Why one state exceeds the limit (None if it does not); positions (n, 3)."""
        bend, i, twist = self.strains(a[None], positions[None])
        n = positions.shape[0]
        if bend[0] > self.limit:
            return (f"bending strain radius x curvature = {bend[0]:.4g} at s = "
                    f"{length * i[0] / (n - 1):.4g} exceeds {self.key} = {self.limit:g}")
        if twist[0] > self.limit:
            return (f"shear strain of twist radius x |u1| = {twist[0]:.4g} exceeds "
                    f"{self.key} = {self.limit:g}")
        return None


def rod_from_spec(rod_d: dict, number, vector) -> tuple[np.ndarray, float, float,
                                                        StrainLimit | None]:
    """(stiffness, radius, length, strain limit or None) from the ``rod`` mapping of a problem
    file; ``number(value, key, strict=...)`` and ``vector(value, key, n)`` are problem.py's
    checked readers."""
    if "stiffness" in rod_d and "material" in rod_d:
        raise ProblemError("rod.material: give either rod.stiffness or rod.material, not both")
    if "stiffness" not in rod_d and "material" not in rod_d:
        raise ProblemError("rod.stiffness: missing (required unless rod.material is given)")
    if "radius" not in rod_d:
        raise ProblemError("rod.radius: missing (required)")
    radius = number(rod_d["radius"], "rod.radius", strict=False)
    length = number(rod_d.get("length", 1.0), "rod.length")
    if "stiffness" in rod_d:
        stiffness = vector(rod_d["stiffness"], "rod.stiffness", 3)
        if np.any(stiffness <= 0):
            raise ProblemError(f"rod.stiffness: must be three numbers > 0, got "
                               f"{rod_d['stiffness']!r}")
        return stiffness, radius, length, None
    mat = rod_d["material"]
    keys = ("young_modulus", "shear_modulus", "yield_strain", "max_strain")
    if not isinstance(mat, dict):
        raise ProblemError(f"rod.material: must be a mapping with young_modulus and "
                           f"shear_modulus, got {mat!r}")
    for k in mat:
        if k not in keys:
            raise ProblemError(f"rod.material.{k}: unknown key {k!r}; valid keys of "
                               f"rod.material: {', '.join(keys)}")
    for k in keys[:2]:
        if k not in mat:
            raise ProblemError(f"rod.material.{k}: missing (required)")
    E = number(_float(mat["young_modulus"]), "rod.material.young_modulus")
    G = number(_float(mat["shear_modulus"]), "rod.material.shear_modulus")
    if radius <= 0:
        raise ProblemError(f"rod.radius: must be > 0 with rod.material (the section's "
                           f"radius), got {rod_d['radius']!r}")
    if "yield_strain" in mat and "max_strain" in mat:
        raise ProblemError("rod.material.max_strain: give yield_strain or max_strain, not both")
    stiffness = material_stiffness(E, G, radius)
    limit = None
    for k in ("yield_strain", "max_strain"):
        if k in mat:
            limit = StrainLimit(radius, tuple(stiffness.tolist()),
                                number(_float(mat[k]), f"rod.material.{k}"),
                                f"rod.material.{k}")
    return stiffness, radius, length, limit


def _float(v):
    """YAML 1.1 (PyYAML) reads 2.0e11 (no sign in the exponent) as a string: such a string is
    taken as the number it spells; anything else is returned unchanged (and checked)."""
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            return v
    return v


# ---- wrenches ----
def wrench_to_chart(torque, force, sensor_pose=None) -> np.ndarray:
    """a = (R m_S + p x (R f_S), R f_S) for a sensor at (p, R) in the base frame (module
    docstring); ``sensor_pose`` (4, 4) or None (the sensor frame is the base frame)."""
    m_s = _three(torque, "torque")
    f_s = _three(force, "force")
    T = np.eye(4) if sensor_pose is None else np.asarray(sensor_pose, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInputError(f"`sensor_pose` must be a finite (4, 4) pose, got shape "
                                f"{T.shape}")
    R, p = T[:3, :3], T[:3, 3]
    f = R @ f_s
    return np.concatenate([R @ m_s + np.cross(p, f), f])


def _three(v, name: str) -> np.ndarray:
    try:
        x = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"`{name}` must be three numbers, got {v!r}") from None
    if x.shape != (3,) or not np.all(np.isfinite(x)):
        raise InvalidInputError(f"`{name}` must be three finite numbers, got {v!r}")
    return x
