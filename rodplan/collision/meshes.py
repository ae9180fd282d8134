"""Triangle meshes: reading STL/OBJ files (trimesh), checking them, and telling inside from
outside for closed meshes (generalised winding number)."""

from __future__ import annotations

import io
import os

import numpy as np

from ..errors import ProblemError
from ..problem_file import short_repr

#: file types read with trimesh
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")


def load_mesh_file(path: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (v, 3), faces (f, 3)) of a mesh file; ProblemError naming ``where`` otherwise.

    Duplicate vertices are merged (STL stores triangle soup), so closedness can be judged.
    """
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in MESH_SUFFIXES:
        raise ProblemError(
            f"{where}: unknown mesh file type {suffix or '(none)'!r} for {path!r}; "
            f"valid types: {', '.join(MESH_SUFFIXES)}"
        )
    if not os.path.isfile(path):
        raise ProblemError(f"{where}: no such file {path!r}")
    import trimesh  # imported here: only problems with mesh files need it

    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as e:
        raise ProblemError(f"{where}: cannot read {path!r} ({e.strerror})") from None
    try:
        mesh = trimesh.load(io.BytesIO(_ascii_text(data, suffix)), file_type=suffix[1:],
                            force="mesh", process=True)
        V = np.asarray(mesh.vertices, dtype=float)
        F = np.asarray(mesh.faces, dtype=np.int64)
    except Exception as exc:  # noqa: BLE001 - any failure of the reader is bad input here
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ProblemError(f"{where}: cannot read {path!r} as a mesh ({msg})") from None
    if len(F) == 0:
        raise ProblemError(f"{where}: {path!r} holds no triangles")
    return check_mesh(V, F, where)


#: every byte >= 0x80 -> b"?"
_NON_ASCII = bytes(range(128)) + b"?" * 128


def _ascii_text(data: bytes, suffix: str) -> bytes:
    """The file's bytes with the text parts made valid UTF-8.

    The text formats' syntax (OBJ, OFF, ASCII STL, PLY headers) is ASCII; bytes >= 0x80 can only
    stand in comments and names, which carry no geometry. trimesh decodes text as UTF-8 and,
    when that fails, guesses the encoding with the optional package charset_normalizer: a
    dependency for a guess that cannot change a single vertex. Instead, a file that is not
    UTF-8 has each such byte replaced by '?' in its text parts (binary STL and the binary body
    of a PLY file are left as they are).
    """
    try:
        data.decode("utf-8")
        return data
    except UnicodeDecodeError:
        pass
    if suffix == ".stl" and len(data) >= 84 and \
            len(data) == 84 + 50 * int.from_bytes(data[80:84], "little"):
        return data  # binary STL
    if suffix == ".ply":
        end = data.find(b"end_header")
        if end >= 0:
            return data[:end].translate(_NON_ASCII) + data[end:]
    return data.translate(_NON_ASCII)


def check_mesh(vertices, faces, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Validated (vertices (v, 3) float, faces (f, 3) int) or a ProblemError naming the field."""
    try:
        V = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise ProblemError(
            f"{where}.vertices: must be a list of [x, y, z], got {short_repr(vertices)}") from None
    if V.ndim != 2 or V.shape[1] != 3 or len(V) < 3 or not np.all(np.isfinite(V)):
        raise ProblemError(
            f"{where}.vertices: must be at least 3 points [x, y, z] of finite numbers, "
            f"got shape {V.shape}"
        )
    try:
        Fa = np.asarray(faces)
        F = Fa.astype(np.int64)
    except (TypeError, ValueError):
        raise ProblemError(f"{where}.faces: must be a list of [i, j, k], got {short_repr(faces)}"
                           ) from None
    if F.ndim != 2 or F.shape[1] != 3 or len(F) < 1 or np.any(Fa != F):
        raise ProblemError(
            f"{where}.faces: must be at least one triple [i, j, k] of integers, got shape {F.shape}"
        )
    bad = (F < 0) | (F >= len(V))
    if np.any(bad):
        raise ProblemError(
            f"{where}.faces: vertex index {int(F[bad][0])} out of range 0..{len(V) - 1}"
        )
    return V, F


def is_closed(faces: np.ndarray) -> bool:
    """Closed and consistently oriented: every directed edge appears once and its reverse once.

    Such a mesh bounds a solid; any other is treated as a surface only.
    """
    F = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    if np.any(e[:, 0] == e[:, 1]):
        return False
    key = e[:, 0] * (F.max() + 1) + e[:, 1]
    rkey = e[:, 1] * (F.max() + 1) + e[:, 0]
    uniq, counts = np.unique(key, return_counts=True)
    if np.any(counts != 1):
        return False
    return bool(np.all(np.isin(rkey, uniq)))


def winding_number(vertices: np.ndarray, faces: np.ndarray, points) -> np.ndarray:
    """Generalised winding number of points (k, 3) (Jacobson et al., SIGGRAPH 2013): about +-1
    inside a closed mesh, 0 outside (sign by orientation)."""
    X = np.atleast_2d(np.asarray(points, dtype=float))
    T = vertices[faces]  # (f, 3, 3)
    a = T[None, :, 0, :] - X[:, None, :]
    b = T[None, :, 1, :] - X[:, None, :]
    c = T[None, :, 2, :] - X[:, None, :]
    la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
    det = np.einsum("kfi,kfi->kf", a, np.cross(b, c))
    div = (la * lb * lc + np.einsum("kfi,kfi->kf", a, b) * lc
           + np.einsum("kfi,kfi->kf", b, c) * la + np.einsum("kfi,kfi->kf", c, a) * lb)
    return np.sum(np.arctan2(det, div), axis=1) / (2.0 * np.pi)


def inside_closed_mesh(vertices: np.ndarray, faces: np.ndarray, points) -> np.ndarray:
    """Points (k, 3) strictly inside a closed mesh (|winding number| > 1/2)."""
    return np.abs(winding_number(vertices, faces, points)) > 0.5
