"""Small validators of values a user gives: one check of each kind, one message form.

Every check takes the value and the ``key`` to name in the message (a problem-file key such as
``rod.stiffness``, an option such as ``--seed``, or a Python argument in backticks such as
``\\`seed\\```), returns the value converted, and otherwise raises ``error`` (default
:class:`~rodplan.errors.InvalidInputError`; problem files pass ``ProblemError``) with one line

    KEY: must be WHAT, got VALUE

``got`` replaces the value shown (the command line shows the text as typed). The command line
converts an option's text first (:func:`rodplan.commands.common.option`) and then runs the
same check, so a file key and its option are refused alike.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import InvalidInputError
from .problem_file import finite_float, number_hint, short_repr

#: The largest seed. OMPL's seed type is std::uint_fast32_t (64 bits on Linux x86-64, 32 bits
#: on other platforms) and rodplan gives OMPL seed + 1, as OMPL refuses 0; so seed + 1 must fit
#: in 32 bits for a seed to mean the same run everywhere.
SEED_MAX = 2**32 - 2

_NOT_GIVEN = object()


def show(value, limit: int = 80) -> str:
    """A value as a message shows it: its repr (an array as a list), a few elements of each
    list at most (an alias bomb is not expanded), cut at ``limit`` chars."""
    return short_repr(value, limit)


def fail(key: str, what: str, value, error: type[Exception] = InvalidInputError) -> Exception:
    """The error ``KEY: WHAT, got VALUE`` (to raise), with a note when VALUE holds a string
    YAML did not read as a number (``1e-12``)."""
    return error(f"{key}: {what}, got {show(value)}{number_hint(value)}")


def is_real(x) -> bool:
    """A real number that is not a bool (YAML's ``yes`` is not a number)."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def is_integer(x) -> bool:
    """An integer (Python or numpy) that is not a bool."""
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def number(value, key: str, *, low: float = 0.0, strict: bool = True,
           error: type[Exception] = InvalidInputError, got=_NOT_GIVEN) -> float:
    """A finite real number > low (``strict``) or >= low, as a float."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    x = finite_float(value)  # also None for integers too large for a float
    if x is None or (x <= low if strict else x < low):
        bound = f"> {low:g}" if strict else f">= {low:g}"
        raise fail(key, f"must be a finite number {bound}", _shown(value, got), error)
    return float(value)


def time_limit(value, key: str, **kw) -> float:
    """A time limit in seconds: a finite number > 0."""
    return number(value, key, **kw)


def integer(value, key: str, *, low: int | None = None, high: int | None = None,
            error: type[Exception] = InvalidInputError, got=_NOT_GIVEN) -> int:
    """An integer in [low, high] (either bound may be None), as an int."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if not is_integer(value) or (low is not None and value < low) or (
        high is not None and value > high
    ):
        if low is not None and high is not None:
            what = f"must be an integer in [{low}, {high}]"
        elif low is not None:
            what = f"must be an integer >= {low}"
        elif high is not None:
            what = f"must be an integer <= {high}"
        else:
            what = "must be an integer"
        raise fail(key, what, _shown(value, got), error)
    return int(value)


def seed(value, key: str, **kw) -> int:
    """A random seed: an integer in [0, SEED_MAX]."""
    return integer(value, key, low=0, high=SEED_MAX, **kw)


def stiffness(value, key: str, *, error: type[Exception] = InvalidInputError,
              got=_NOT_GIVEN) -> np.ndarray:
    """The rod's stiffness (c1, c2, c3): three finite numbers > 0, as a (3,) float array."""
    items = value.tolist() if isinstance(value, np.ndarray) else value
    try:
        items = None if isinstance(items, (str, bytes)) else list(items)
    except TypeError:
        items = None
    if items is None or len(items) != 3 or not all(
        finite_float(x) is not None and x > 0 for x in items
    ):
        raise fail(key, "must be three finite numbers > 0", _shown(value, got), error)
    return np.array(items, dtype=float)


#: the relative integration tolerances accepted: below 1e-14 the step controller works against
#: rounding (1e-16 takes 300 times as long as 1e-15, 0 divides by zero); above 0.1 its error
#: estimates no longer bound the error (at 0.1 a tip is off by 1e-2)
RTOL_RANGE = (1e-14, 0.1)


def rtol(value, key: str, *, error: type[Exception] = InvalidInputError) -> float:
    """A relative integration tolerance in ``RTOL_RANGE``."""
    lo, hi = RTOL_RANGE
    x = finite_float(value.item() if isinstance(value, np.ndarray) and value.ndim == 0
                     else value)
    if x is None or not lo <= x <= hi:
        raise fail(key, f"must be a number in [{lo:g}, {hi:g}]", value, error)
    return x


def _reals(value, n: int) -> list | None:
    items = value.tolist() if isinstance(value, np.ndarray) else value
    try:
        items = None if isinstance(items, (str, bytes)) else list(items)
    except TypeError:
        return None
    if items is None or len(items) != n or not all(
            is_real(x) and finite_float(x) is not None for x in items):
        return None
    return [float(x) for x in items]


def direction(value, key: str, *, error: type[Exception] = InvalidInputError,
              got=_NOT_GIVEN) -> np.ndarray:
    """A direction in space: three finite numbers, not all zero, as a unit (3,) float array."""
    items = _reals(value, 3)
    v = None if items is None else np.array(items)
    nrm = 0.0 if v is None else float(np.linalg.norm(v))
    if v is None or not (np.isfinite(nrm) and nrm > 0.0):
        raise fail(key, "must be three finite numbers, not all zero", _shown(value, got), error)
    return v / nrm


def pose(value, key: str, *, error: type[Exception] = InvalidInputError,
         got=_NOT_GIVEN) -> np.ndarray:
    """A rigid transformation: a (4, 4) homogeneous matrix with a rotation block (orthonormal to
    1e-6, determinant +1) and last row (0, 0, 0, 1); None is the identity. A (4, 4) array."""
    if value is None:
        return np.eye(4)
    try:
        T = np.array(value, dtype=float)
    except (TypeError, ValueError):
        T = None
    ok = (T is not None and T.shape == (4, 4) and bool(np.all(np.isfinite(T)))
          and np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], rtol=0.0, atol=0.0)
          and np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), rtol=0.0, atol=1e-6)
          and np.linalg.det(T[:3, :3]) > 0.0)
    if not ok:
        raise fail(key, "must be a 4x4 homogeneous matrix of a rotation and a translation",
                   _shown(value, got), error)
    return T


def chart_points(a, dim: int, name: str = "a", coords: str = "") -> tuple[np.ndarray, bool]:
    """(dim,) or (k, dim) array-like of chart points -> ((k, dim) C-contiguous float array,
    was_single); refuses what is not numbers, another shape (``coords`` names the columns in
    the message) or a non-finite entry (named with its index). The 3-D and the planar rod's
    check (``Rod``, ``PlanarRod``)."""
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"`{name}` must be an array of {dim} numbers, got {a!r}") from None
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidInputError(f"`{name}` must have shape ({dim},) or (k, {dim}){coords}, got "
                                f"shape {np.shape(a)}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidInputError(f"`{name}` must be finite, found {arr[tuple(bad)]} at {tuple(bad)}")
    return np.ascontiguousarray(arr), single


def keys(value: dict, key: str, allowed, *, required=(), context: str = "",
         error: type[Exception] = InvalidInputError) -> dict:
    """Refuse a key of the mapping ``value`` (found at ``key``, "" for the top level) that is
    not in ``allowed``, and a ``required`` one that is missing; ``context`` (such as " for a
    planar rod") follows the reason. Returns ``value``."""
    prefix = f"{key}." if key else ""
    for k in value:
        if k not in allowed:
            where = f"{prefix}{k}" if isinstance(k, str) else key or "problem"
            of = f" of {key}" if key else ""
            raise error(f"{where}: unknown key {show(k)}{context}; valid keys{of}: "
                        f"{', '.join(allowed)}")
    for k in required:
        if k not in value:
            raise error(f"{prefix}{k}: missing (required{context})")
    return value


def no_via(problem, what: str, key: str = "via",
           error: type[Exception] = InvalidInputError) -> None:
    """Refuse a problem with via points for ``what`` (e.g. "benchmarks")."""
    n = len(problem.via)
    if n:
        raise error(f"{key}: must be empty, as {what} of problems with via points are not "
                    f"supported, got {n} via point{'' if n == 1 else 's'}")


def _shown(value, got):
    return value if got is _NOT_GIVEN else got
