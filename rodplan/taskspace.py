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

from . import checks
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

    With weight (``load`` w per unit length in the base frame, ``length`` L; the nodes evenly
    spaced on [0, L]) the force is F(s) = f(0) - w s and the moment about the base's origin
    loses (int_0^s p) x w, so m_w(s) = m(0) - (int_0^s p) x w - p(s) x (f(0) - w s), the
    integral by the trapezoidal rule on the nodes (relative error ~ (L / n)^2 / 12 in the
    weight's part, 3e-5 at the STRAIN_NODES nodes).
    """

    radius: float
    stiffness: tuple
    limit: float
    key: str = "rod.material.yield_strain"
    load: tuple = ()
    length: float = 1.0

    def strains(self, A: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                      np.ndarray]:
        """(bending (k,), at node (k,), twist (k,)): the largest bending strain over the nodes
        of ``positions`` (k, n, 3) (base frame), where, and the shear strain of twist."""
        c1, c2, _ = self.stiffness
        M, F = A[:, None, :3], A[:, None, 3:]
        if self.load:  # a rod with weight (class docstring)
            w = np.asarray(self.load)
            n = positions.shape[1]
            s = np.linspace(0.0, self.length, n)
            h = self.length / (n - 1)
            ip = np.concatenate([np.zeros_like(positions[:, :1]),
                                 np.cumsum(0.5 * h * (positions[:, 1:] + positions[:, :-1]),
                                           axis=1)], axis=1)
            mw = M - np.cross(ip, w) - np.cross(positions, F - s[None, :, None] * w)
        else:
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
        stiffness = checks.stiffness(rod_d["stiffness"], "rod.stiffness", error=ProblemError)
        return stiffness, radius, length, None
    mat = rod_d["material"]
    keys = ("young_modulus", "shear_modulus", "yield_strain", "max_strain")
    if not isinstance(mat, dict):
        raise ProblemError(f"rod.material: must be a mapping with young_modulus and "
                           f"shear_modulus, got {mat!r}")
    checks.keys(mat, "rod.material", keys, required=keys[:2], error=ProblemError)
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


# ---- starts, via points and goals as a user states them ----
#: how an equilibrium is picked among those with a gripper pose
POSE_CHOICES = ("any", "lowest_energy", "nearest")
#: equilibria looked for at a gripper pose
POSE_COUNT = 16


@dataclass(frozen=True)
class PointSpec:
    """One start, via point or goal as the file states it (before it is resolved).

    kind: 'chart' (value: a (6,)), 'wrench' (value: a (6,), already converted), 'gripper'
    (value: the moving gripper's (4, 4) pose in the world; choice: one of POSE_CHOICES or an
    index).
    """

    key: str
    kind: str
    value: np.ndarray
    choice: str | int | None = None


@dataclass(frozen=True)
class Resolved:
    """A start, via point or goal given by a gripper pose or a wrench, and what it became.

    a: the chart point; note: one line for ``rodplan check``; for a gripper pose also tip
    (4, 4, base frame), world (4, 4), choice, and every valid equilibrium with that pose
    (``equilibria`` (k, 6), sorted by ``energies``).
    """

    key: str
    kind: str
    a: np.ndarray
    note: str
    choice: str | int | None = None
    tip: np.ndarray | None = None
    world: np.ndarray | None = None
    equilibria: np.ndarray | None = None
    energies: np.ndarray | None = None

    @property
    def is_region(self) -> bool:
        """A goal region (``equilibrium: any``): the planner may end at any of them."""
        return self.kind == "gripper" and self.choice == "any"


def parse_point(value, key: str, vector, base_dir: str | None = None) -> PointSpec:
    """A PointSpec from a problem file's start / via entry / goal (``vector`` is problem.py's
    checked reader of a list of numbers)."""
    from .collision import pose_from_spec

    if not isinstance(value, dict):
        return PointSpec(key, "chart", vector(value, key, 6))
    forms = [k for k in ("gripper", "wrench", "shape") if k in value]
    allowed = {"gripper": ("gripper", "equilibrium"), "wrench": ("wrench",), "shape": ("shape",)}
    if len(forms) != 1:
        raise ProblemError(f"{key}: must be six numbers or a mapping with one of gripper, "
                           f"wrench or shape, got {_short(value)}")
    form = forms[0]
    checks.keys(value, key, allowed[form], error=ProblemError)
    spec = value[form]
    where = f"{key}.{form}"
    if not isinstance(spec, dict):
        raise ProblemError(f"{where}: must be a mapping, got {_short(spec)}")
    if form == "shape":
        return _shape_spec(spec, key, where, base_dir)
    if form == "gripper":
        checks.keys(spec, where, ("position", "quaternion"), error=ProblemError)
        pose = pose_from_spec(spec, where)
        choice = value.get("equilibrium", "any")
        ok = choice in POSE_CHOICES if isinstance(choice, str) else (
            isinstance(choice, int) and not isinstance(choice, bool) and choice >= 0)
        if not ok:
            raise ProblemError(f"{key}.equilibrium: must be any, lowest_energy, nearest or an "
                               f"index >= 0 into `rodplan equilibria`'s list, got {choice!r}")
        if key == "start" and choice in ("any", "nearest"):
            raise ProblemError(f"start.equilibrium: a gripper pose alone is ambiguous as a "
                               f"start (several equilibria share it): give lowest_energy or an "
                               f"index, got {choice!r}")
        return PointSpec(key, "gripper", pose, choice)
    checks.keys(spec, where, ("torque", "force", "sensor_pose"), required=("torque", "force"),
                error=ProblemError)
    m_s = vector(spec["torque"], f"{where}.torque", 3)
    f_s = vector(spec["force"], f"{where}.force", 3)
    sensor = None
    if spec.get("sensor_pose") is not None:
        sp = spec["sensor_pose"]
        if not isinstance(sp, dict):
            raise ProblemError(f"{where}.sensor_pose: must be a mapping with position and "
                               f"quaternion, got {_short(sp)}")
        sensor = pose_from_spec(sp, f"{where}.sensor_pose", position_required=False)
    return PointSpec(key, "wrench", wrench_to_chart(m_s, f_s, sensor))


def _shape_spec(spec: dict, key: str, where: str, base_dir: str | None) -> PointSpec:
    """shape: {points: [[x, y, z], ...]} or {file: points.csv}, optional max_rms."""
    import os

    checks.keys(spec, where, ("points", "file", "max_rms"), error=ProblemError)
    if ("points" in spec) == ("file" in spec):
        raise ProblemError(f"{where}.points: give either points or file")
    if "file" in spec:
        name = spec["file"]
        if not isinstance(name, str):
            raise ProblemError(f"{where}.file: must be a file name, got {_short(name)}")
        path = name if os.path.isabs(name) or base_dir is None else os.path.join(base_dir, name)
        try:
            with open(path, encoding="utf-8") as fh:
                lines = [ln.strip() for ln in fh if ln.strip() and not ln.startswith("#")]
        except OSError as e:
            raise ProblemError(f"{where}.file: cannot read {name!r} ({e.strerror})") from None
        rows = []
        for i, ln in enumerate(lines):
            try:
                rows.append([float(x) for x in ln.replace(",", " ").split()])
            except ValueError:
                if i == 0:  # a header
                    continue
                raise ProblemError(f"{where}.file: line {i + 1} of {name!r} is not three "
                                   f"numbers: {_short(ln)}") from None
        pts = rows
    else:
        pts = spec["points"]
    try:
        P = np.asarray(pts, dtype=float)
    except (TypeError, ValueError):
        P = np.zeros((0, 0))
    if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
        raise ProblemError(f"{where}.points: must be a list of [x, y, z] points, got "
                           f"{_short(pts)}")
    if len(P) < 3:
        raise ProblemError(f"{where}.points: needs at least 3 points, got {len(P)}")
    max_rms = None
    if "max_rms" in spec:
        v = spec["max_rms"]
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                and v > 0):
            raise ProblemError(f"{where}.max_rms: must be a finite number > 0, got {v!r}")
        max_rms = float(v)
    return PointSpec(key, "shape", P, max_rms)


def _short(v, limit: int = 80) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def pose_equilibria(problem, world: np.ndarray, count: int = POSE_COUNT,
                    key: str = "--gripper") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tip (4, 4) in the base frame, equilibria (k, 6), energies (k,)): every valid state
    (inside the box, stable, collision-free, within the strain limit) found with the moving
    gripper at ``world`` (world frame), lowest energy first; the list `rodplan equilibria`
    prints. Raises ProblemError naming ``key`` if the pose is out of reach."""
    from .problem import state_verdict
    from .tipmap import UnreachableError, equilibria_at

    tip = np.linalg.inv(problem.base_pose) @ world
    tip[3] = (0.0, 0.0, 0.0, 1.0)
    try:
        E = equilibria_at(problem.rod, tip, count=count, box=problem.half_widths)
    except UnreachableError as e:
        raise ProblemError(f"{key}: unreachable pose: {e}") from None
    keep = [a for a in E if state_verdict(problem, a)[0]]
    E = np.array(keep).reshape(-1, 6)
    energies = np.array([problem.rod.equilibrium(a, n=2).energy for a in E])
    return tip, E, energies


def resolve_points(problem, specs: list[PointSpec]):
    """The problem with its start, via points and goal set from ``specs`` (start first, then
    via points and the goal in order) and ``resolved`` listing the forms that were not chart
    points. ProblemError (naming the key) for an unreachable pose, or one with no valid
    equilibrium found, or an index past the list."""
    import dataclasses

    points, resolved = {}, []
    for spec in specs:
        if spec.kind == "chart":
            points[spec.key] = spec.value
            continue
        if spec.kind == "shape":
            from .shapefit import fit_shape

            B = problem.base_pose
            P = (spec.value - B[:3, 3]) @ B[:3, :3]  # world -> base frame
            fit = fit_shape(problem.rod, P, max_rms=spec.choice, box=problem.half_widths,
                            key=f"{spec.key}.shape")
            points[spec.key] = fit.a
            resolved.append(Resolved(spec.key, "shape", fit.a, f"from the shape: a = "
                                     f"{_fmt(fit.a)}, RMS residual {fit.rms:.3g}"))
            continue
        if spec.kind == "wrench":
            a = spec.value
            points[spec.key] = a
            resolved.append(Resolved(spec.key, "wrench", a, f"from the wrench: a = "
                                     f"{_fmt(a)}"))
            continue
        where = f"{spec.key}.gripper"
        # the verdicts: an arm's (which starts from the start) once the start is known
        judge = (dataclasses.replace(problem, start=points["start"]) if "start" in points
                 else dataclasses.replace(problem, robot=None))
        tip, E, energies = pose_equilibria(judge, spec.value, key=where)
        if len(E) == 0:
            raise ProblemError(f"{where}: no stable, collision-free equilibrium inside the "
                               f"sampling box found with the gripper at "
                               f"{_fmt(spec.value[:3, 3])}")
        c = spec.choice
        if c == "lowest_energy":
            i = 0
        elif c in ("nearest", "any"):
            i = int(np.argmin(np.linalg.norm(E - points["start"], axis=1)))
        else:
            if c >= len(E):
                raise ProblemError(f"{spec.key}.equilibrium: index {c} past the {len(E)} "
                                   f"equilibria found with that gripper pose")
            i = c
        a = E[i]
        points[spec.key] = a
        how = ("a goal region" if c == "any" else f"equilibrium {c}" if isinstance(c, int)
               else c.replace("_", " "))
        note = (f"from the gripper pose: {len(E)} valid equilibria ({how}); "
                + (f"nearest to the start: [{i}] " if c == "any" else f"[{i}] ")
                + f"a = {_fmt(a)}, energy {energies[i]:.6g}")
        resolved.append(Resolved(spec.key, "gripper", a, note, c, tip, spec.value, E, energies))
    via = np.array([points[s.key] for s in specs if s.key.startswith("via[")]).reshape(-1, 6)
    return dataclasses.replace(problem, start=points["start"], goal=points["goal"], via=via,
                               resolved=tuple(resolved))


def _fmt(a) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in np.asarray(a, dtype=float)) + "]"


def goal_regions(problem) -> list:
    """For each of problem.goals (the via points, then the goal): the Resolved goal region
    (``equilibrium: any``) that leg ends in, or None (a single chart point)."""
    by_key = {r.key: r for r in getattr(problem, "resolved", ()) if r.is_region}
    keys = [f"via[{i}]" for i in range(len(problem.via))] + ["goal"]
    return [by_key.get(k) for k in keys]


def summary_extras(problem, result) -> dict:
    """summary.json's start_a and goal_a (the path's first and last states) and, for a goal
    given by a gripper pose, goal_equilibrium {a, energy, tip_error, index} of the state
    reached (tip error: |log(b^-1 tip(a))| by Rod.tip, rotation [rad] and position together)."""
    from .tipmap import body_residual

    if len(result.path) == 0:
        return {}
    out = {"start_a": result.path[0].tolist(), "goal_a": result.path[-1].tolist()}
    goal = next((r for r in getattr(problem, "resolved", ()) if r.key == "goal"
                 and r.kind == "gripper"), None)
    if goal is not None:
        a = result.path[-1]
        err = float(np.linalg.norm(body_residual(goal.tip, problem.rod.tip(a)[None])[0]))
        d = np.linalg.norm(goal.equilibria - a, axis=1)
        out["goal_equilibrium"] = {
            "a": a.tolist(), "energy": float(problem.rod.equilibrium(a, n=2).energy),
            "tip_error": err, "index": int(np.argmin(d)) if d.min() <= 1e-9 * max(
                1.0, float(np.linalg.norm(a))) else None,
        }
    return out
