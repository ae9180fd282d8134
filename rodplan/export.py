"""Output files of ``rodplan plan`` (the README's Outputs), written whole or not at all.

- ``path.csv``: ``s,waypoint,a1,...,a6``, one row per state of the dense path (first row the
  start, last row the goal for an exact solution); ``waypoint`` 1 on the planner's vertices.
- ``gripper.tum``: ``s tx ty tz qx qy qz qw`` per row of path.csv, the moving gripper's pose
  in the world (quaternions scalar-last, signs chosen continuous along the path).
- ``summary.json``: ``solved``, ``exact``, ``planner``, ``time_s``, ``seed``, ``waypoints``
  (how many), ``states`` (how many), ``path_length_a`` and more (see :func:`summary`).
- ``shapes.npz``: ``positions`` (k, n, 3), the rod's centre line at every row of path.csv in
  the world frame; also ``s`` (k,) and ``a`` (k, 6).

Atomicity: every file is first written to a temporary file in the output directory and the
set is renamed into place only once all are written; on any failure the temporaries are
removed and no output file is touched. Without a path (not solved) only summary.json is
written, and path files of an earlier run in the same directory are removed.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from collections.abc import Callable

import numpy as np

from .errors import InvalidInputError
from .lie import quaternion_xyzw_from_rotation

PATH_FILES = ("path.csv", "gripper.tum", "shapes.npz", "trajectory.csv", "joints.csv",
              "trajectory.mcap")
SUMMARY_FILE = "summary.json"
CSV_HEADER = "s,waypoint,a1,a2,a3,a4,a5,a6"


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
    out.write(CSV_HEADER + "\n")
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
        }
    return _jsonable(d)


def _write_npz(path: str, **arrays) -> None:
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def _write_text(text: str) -> Callable[[str], None]:
    def write(path: str) -> None:
        with open(path, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)

    return write


def write_atomically(out_dir: str, writers: dict[str, Callable[[str], None]],
                     remove: tuple[str, ...] = ()) -> list[str]:
    """Write each file name -> writer(temp_path) into out_dir, all or none; then delete the
    names in ``remove``. Returns the paths written."""
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as e:
        raise InvalidInputError(f"--out {out_dir}: cannot create the directory ({e.strerror})") \
            from None
    temps: dict[str, str] = {}
    umask = os.umask(0)
    os.umask(umask)
    try:
        for name, write in writers.items():
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=out_dir)
            os.close(fd)
            temps[name] = tmp
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual mode
            write(tmp)
        for name, tmp in temps.items():
            os.replace(tmp, os.path.join(out_dir, name))
    except BaseException:
        for tmp in temps.values():
            if os.path.exists(tmp):
                os.unlink(tmp)
        raise
    for name in remove:
        p = os.path.join(out_dir, name)
        if os.path.exists(p):
            os.unlink(p)
    return [os.path.join(out_dir, n) for n in writers]


def write_result(out_dir, result, problem=None) -> list[str]:
    """Write the output files of a PlanResult into out_dir (module docstring)."""
    out_dir = os.fspath(out_dir)
    summ = summary(result, problem)
    writers = {SUMMARY_FILE: _write_text(json.dumps(summ, indent=2) + "\n")}
    if len(result.path) == 0:
        return write_atomically(out_dir, writers, remove=PATH_FILES)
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
    return write_atomically(out_dir, writers)
