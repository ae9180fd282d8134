"""Output files of ``rodplan plan``: written as one set (:func:`write_result`) and read back
(:func:`read_result`, used by ``rodplan show``).

- ``path.csv``: ``s,waypoint,a1,...,a6``, one row per state of the dense path (first row the
  start, last row the goal for an exact solution); ``waypoint`` 1 on the planner's vertices.
- ``gripper.tum``: ``s tx ty tz qx qy qz qw`` per row of path.csv, the moving gripper's pose
  in the world (quaternions scalar-last, signs chosen continuous along the path).
- ``summary.json``: ``solved``, ``exact``, ``planner``, ``time_s``, ``seed``, ``waypoints``
  (how many), ``states`` (how many), ``path_length_a`` and more (see :func:`summary`).
- ``shapes.npz``: ``positions`` (k, n, 3), the rod's centre line at every row of path.csv in
  the world frame; also ``s`` (k,) and ``a`` (k, 6).

The set changes as one (:func:`rodplan.atomic.write_set`: a fresh directory swapped in for
the old one; other files in the directory are kept). Without a path (not solved) only
summary.json is written, and the path files of an earlier run in the same directory are
removed if rodplan wrote them (they are kept otherwise).

The reader checks what the writer promises: the four files, path.csv's header, eight finite
columns in path.csv and gripper.tum, unit quaternions, finite centre lines, the same number
of rows in all three and the same s in path.csv and gripper.tum.
"""

from __future__ import annotations

import io
import json
import math
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .atomic import write_set
from .errors import InvalidInputError
from .lie import quaternion_xyzw_from_rotation

PATH_FILES = ("path.csv", "gripper.tum", "shapes.npz")
#: the timed outputs of a solved plan with ``execution`` or ``robot`` (rodplan.ros_export)
TIMED_FILES = ("trajectory.csv", "joints.csv", "trajectory.mcap")
SUMMARY_FILE = "summary.json"
#: the files of a plan's output directory, in the order they are described above
OUTPUT_FILES = (*PATH_FILES, SUMMARY_FILE)
CSV_HEADER = "s,waypoint,a1,a2,a3,a4,a5,a6"


def csv_header(dim: int = 6) -> str:
    """path.csv's header for a chart of dimension dim (3 for the planar rod: a1, a2, a3 =
    m, f1, f2)."""
    return "s,waypoint," + ",".join(f"a{i + 1}" for i in range(dim))


def continuous_quaternions(R: np.ndarray) -> np.ndarray:
    """(k, 3, 3) rotations -> (k, 4) quaternions (x, y, z, w), each sign chosen so that
    consecutive quaternions have a non-negative dot product (no jumps from q to -q)."""
    q = quaternion_xyzw_from_rotation(R).reshape(-1, 4)
    for i in range(1, len(q)):
        if q[i] @ q[i - 1] < 0:
            q[i] = -q[i]
    return q


def _num(x) -> str:
    """Shortest text that reads back as the same float."""
    return repr(float(x))


def path_csv(s: np.ndarray, is_waypoint: np.ndarray, A: np.ndarray) -> str:
    out = io.StringIO()
    out.write(csv_header(np.shape(A)[1]) + "\n")
    for si, w, a in zip(s, is_waypoint, A, strict=True):
        out.write(f"{_num(si)},{int(bool(w))}," + ",".join(map(_num, a)) + "\n")
    return out.getvalue()


def gripper_tum(s: np.ndarray, gripper: np.ndarray, comment: str = "") -> str:
    q = continuous_quaternions(gripper[:, :3, :3])
    out = io.StringIO()
    out.write("# the moving gripper's pose in the world frame, one line per row of path.csv\n")
    if comment:
        out.write(f"# {comment}\n")
    out.write("# s tx ty tz qx qy qz qw\n")
    for si, T, qi in zip(s, gripper, q, strict=True):
        vals = [si, *T[:3, 3], *qi]
        out.write(" ".join(map(_num, vals)) + "\n")
    return out.getvalue()


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def summary(result, problem=None) -> dict:
    """The summary.json mapping for a PlanResult (and the problem it solved)."""
    has_path = len(result.path) > 0
    d = {
        "solved": bool(result.solved),
        "exact": bool(result.exact),
        "status": result.status,
        "message": result.message,
        "planner": result.planner,
        "time_s": result.time_s,
        "seed": result.seed,
        "waypoints": int(len(result.waypoints)),
        "states": int(len(result.path)),
        "path_length_a": result.path_length_a if has_path else None,
        "goal_distance_a": result.goal_distance,
        "simplified": bool(result.simplified),
        "simplify_s": result.simplify_s,
        "output_s": result.output_s,
        "resolution_a": result.resolution,
        "retries": int(getattr(result, "retries", 0)),
        "escapes": [{k: (bool(v) if isinstance(v, (bool, np.bool_)) else v) for k, v in e.items()}
                    for e in getattr(result, "escapes", [])],
        "bridges": getattr(result, "bridges", None),
        "connection_filter": getattr(result, "connection_filter", None),
        "growth": getattr(result, "growth", None),
        "state_checks": int(result.checks),
        "state_checks_per_s": result.checks_per_second,
        "motion_checks": int(result.motions),
        "local_connection": getattr(result, "local_connection", "A"),
    }
    if problem is not None:
        d["problem"] = {
            "file": problem.source,
            "file_abs": os.path.abspath(problem.source) if problem.source else None,
            "base_pose": problem.base_pose,
            "start": problem.start,
            "goal": problem.goal,
            "via": problem.via,
            "planner_params": problem.planner_params if result.planner == problem.planner
            else {},
            "time_limit": problem.time_limit,
            "stiffness": problem.rod.stiffness,
            "radius": problem.rod.radius,
            "length": problem.rod.length,
            "obstacles": len(problem.obstacles),
            "planar": getattr(problem, "dim", 6) == 3,
        }
        if getattr(problem.rod, "weight", 0.0):  # a rod with weight (absent without)
            d["problem"].update(weight=problem.rod.weight, gravity=problem.rod.gravity)
        from .taskspace import summary_extras

        d.update(summary_extras(problem, result))  # start_a, goal_a, goal_equilibrium
    return _jsonable(d)


def _write_npz(path: str, **arrays) -> None:
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def _write_text(text: str) -> Callable[[str], None]:
    def write(path: str) -> None:
        with open(path, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)

    return write


def write_result(out_dir, result, problem=None) -> list[str]:
    """Write the output files of a PlanResult into out_dir as one set (module docstring)."""
    out_dir = os.fspath(out_dir)
    summ = summary(result, problem)
    writers = {SUMMARY_FILE: _write_text(json.dumps(summ, indent=2) + "\n")}
    if len(result.path) == 0:
        return write_set(out_dir, writers, drop=PATH_FILES + TIMED_FILES)
    note = f"planner {result.planner}, seed {result.seed}, exact {str(result.exact).lower()}"
    writers = {
        "path.csv": _write_text(path_csv(result.s, result.is_waypoint, result.path)),
        "gripper.tum": _write_text(gripper_tum(result.s, result.gripper, note)),
        "shapes.npz": lambda p: _write_npz(p, positions=result.positions, s=result.s,
                                           a=result.path),
        **writers,
    }
    from .ros_export import timed_writers  # trajectory.csv, joints.csv, trajectory.mcap

    writers.update(timed_writers(result, problem))
    # timed files of an earlier run (robot or execution since removed) go if rodplan wrote them
    return write_set(out_dir, writers, drop=tuple(f for f in TIMED_FILES if f not in writers))


def write_atomically(out_dir: str, writers: dict[str, Callable[[str], None]],
                     remove: tuple[str, ...] = ()) -> list[str]:
    """The former name of :func:`rodplan.atomic.write_set` (``remove`` is its ``drop``)."""
    return write_set(out_dir, writers, drop=remove)


# ---- reading ----
@dataclass
class PlanOutput:
    """The contents of an output directory of ``rodplan plan``."""

    out_dir: str
    s: np.ndarray  # (k,)
    waypoint: np.ndarray  # (k,) bool
    a: np.ndarray  # (k, 6), (k, 3) for the planar rod
    gripper: np.ndarray  # (k, 7): tx ty tz qx qy qz qw, world frame
    positions: np.ndarray  # (k, n, 3), world frame
    summary: dict
    obstacles: list = field(default_factory=list)
    base_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    radius: float = 0.0
    bounds: tuple[float, float] | None = None
    arm: np.ndarray | None = None  # (k, m, 3) the arm's skeleton per row (with joints.csv)

    @property
    def planar(self) -> bool:
        """A plan of the planar rod (chart points (m, f1, f2)): drawn in 2-D."""
        return self.a.shape[1] == 3


#: largest deviation from 1 of a quaternion's norm in gripper.tum (they are written from
#: rotation matrices, unit to rounding; 1e-6 leaves room for files written by other tools)
QUATERNION_NORM_TOL = 1e-6


class _Bad(Exception):
    """One thing wrong with an output directory (becomes the InvalidInputError's message)."""


def _table(path: str, name: str, columns: int, comments: str | None, skip: int) -> np.ndarray:
    """A numeric table of ``columns`` finite columns, or _Bad saying where it is not."""
    with open(path, encoding="utf-8", errors="replace") as fh:
        lines = fh.read().splitlines()
    rows = []
    for i, line in enumerate(lines[skip:], start=skip + 1):
        if comments and line.lstrip().startswith(comments) or not line.strip():
            continue
        fields = line.split(",") if name.endswith(".csv") else line.split()
        if len(fields) != columns:
            raise _Bad(f"{name} line {i} has {len(fields)} columns, expected {columns}")
        try:
            row = [float(x) for x in fields]
        except ValueError:
            raise _Bad(f"{name} line {i} holds a value that is not a number") from None
        if not all(math.isfinite(x) for x in row):
            raise _Bad(f"{name} line {i} holds a value that is not finite (nan or inf)")
        rows.append(row)
    if not rows:
        raise _Bad(f"{name} has no rows")
    return np.array(rows)


def _positions(path: str) -> np.ndarray:
    try:
        z = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile):
        # random bytes make numpy suggest allow_pickle, which would run code from the file
        raise _Bad("shapes.npz is not a NumPy .npz archive") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise _Bad("shapes.npz is not a NumPy .npz archive (a single array)")
    try:
        with z:
            if "positions" not in z.files:
                raise _Bad("shapes.npz has no array `positions`")
            pos = np.asarray(z["positions"])
    except (ValueError, OSError, EOFError, zipfile.BadZipFile):
        raise _Bad("shapes.npz: its array `positions` cannot be read (damaged, or not a "
                   "plain numeric array)") from None
    if pos.ndim != 3 or pos.shape[2] != 3 or not np.issubdtype(pos.dtype, np.number):
        raise _Bad(f"shapes.npz `positions` has shape {pos.shape}, expected (states, nodes, 3)")
    if not np.all(np.isfinite(pos)):
        raise _Bad("shapes.npz `positions` holds values that are not finite (nan or inf)")
    return pos.astype(float)


def read_result(out_dir) -> PlanOutput:
    """Read and cross-check an output directory of ``rodplan plan`` (the files, headers and
    columns the writer above writes); one-line InvalidInputError saying what is wrong."""
    out_dir = os.fspath(out_dir)
    if not os.path.isdir(out_dir):
        raise InvalidInputError(f"`{out_dir}` is not a directory written by `rodplan plan`")
    missing = [f for f in OUTPUT_FILES if not os.path.isfile(os.path.join(out_dir, f))]
    summary = _summary(out_dir)
    if missing and summary is not None and summary.get("states") == 0:
        raise InvalidInputError(f"`{out_dir}`: the plan there was not solved (no path to show: "
                                f"{summary.get('message') or 'no message'})")
    if missing:
        raise InvalidInputError(f"`{out_dir}` is missing {', '.join(missing)} (not a complete "
                                "output of `rodplan plan`)")
    try:
        if summary is None:
            raise _Bad("summary.json is not a JSON object")
        with open(os.path.join(out_dir, "path.csv"), encoding="utf-8", errors="replace") as f:
            header = f.readline().strip()
        dim = 3 if header == csv_header(3) else 6  # the planar rod's chart has 3 coordinates
        if header != csv_header(dim):
            raise _Bad(f"path.csv has header {header[:60]!r}, expected {CSV_HEADER!r}")
        P = _table(os.path.join(out_dir, "path.csv"), "path.csv", dim + 2, None, 1)
        G = _table(os.path.join(out_dir, "gripper.tum"), "gripper.tum", 8, "#", 0)
        pos = _positions(os.path.join(out_dir, "shapes.npz"))
        k = len(P)
        if len(G) != k or len(pos) != k:
            raise _Bad(f"path.csv has {k} rows, gripper.tum {len(G)}, shapes.npz {len(pos)} "
                       "shapes (not one set)")
        norm = np.linalg.norm(G[:, 4:8], axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_NORM_TOL)
        if len(bad):
            raise _Bad(f"gripper.tum row {int(bad[0]) + 1} has a quaternion of norm "
                       f"{norm[bad[0]]:.6g}, expected 1")
        if not np.array_equal(P[:, 0], G[:, 0]):
            raise _Bad("the s columns of path.csv and gripper.tum differ (not one set)")
        if P[0, 0] != 0.0 or np.any(np.diff(P[:, 0]) < 0) or P[-1, 0] > 1.0:
            raise _Bad("path.csv's s does not run from 0 up to at most 1")
    except OSError as e:
        raise InvalidInputError(f"`{out_dir}` cannot be read: {e.strerror or e}") from None
    except _Bad as e:
        raise InvalidInputError(f"`{out_dir}` is not a readable output of `rodplan plan`: "
                                f"{e}") from None
    return PlanOutput(out_dir=out_dir, s=P[:, 0], waypoint=P[:, 1] > 0.5, a=P[:, 2:],
                      gripper=G[:, 1:8], positions=pos, summary=summary)


def _summary(out_dir: str) -> dict | None:
    """summary.json as a dict, or None if it is missing or not a JSON object."""
    try:
        with open(os.path.join(out_dir, SUMMARY_FILE), encoding="utf-8") as fh:
            d = json.load(fh)
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None
