"""How many threads run the rows of a batched kernel call (``RODPLAN_THREADS``).

The batched kernels (the rod's verdicts, shapes, tips and J(1), the centre lines' fold and
self-collision test) check independent rows: each row is computed alone, with its own
scratch, so a batch gives the same bits on any number of threads. They take the thread count
as their last argument; :func:`threads` is what rodplan passes.

* Default: the cores this process may use (``os.sched_getaffinity``), capped by numba's
  ``NUMBA_NUM_THREADS`` (the threads numba starts).
* ``RODPLAN_THREADS=N`` overrides it (1: serial; above ``NUMBA_NUM_THREADS`` capped);
  :func:`set_threads` does so in a running process. With numba's OpenMP layer
  ``OMP_NUM_THREADS`` caps it too (libgomp runs no more threads than that).
* Serial anyway: batches of fewer than ``MIN_PARALLEL_ROWS`` rows (no parallel region is
  started for them, see :func:`threads`), processes forked from one that used GNU OpenMP (its
  runtime is not fork-safe: a child entering a parallel region is killed), and numba's
  ``workqueue`` threading layer (numba's fallback when neither TBB nor OpenMP loads): it is
  not thread-safe and aborts the process when two threads enter it at once, which OMPL's
  planner threads and Dask's worker threads can do, as the kernels release the GIL.

numba picks its layer itself (TBB if installed, else OpenMP, else workqueue); rodplan does not
pin it, so a user's ``NUMBA_THREADING_LAYER`` is honoured.
"""

from __future__ import annotations

import os

# GNU OpenMP's threads spin while they wait (for the next parallel region, and the caller at a
# region's end): on a loaded machine a batch of a few rows then took ~10 ms on two threads
# against 0.3-2 ms on one, the spinning thread holding the core the other one waited for
# (scripts/bench_kernel.py --threads 1,2; about the same as one thread with passive waiting),
# and an idle spinning thread takes a core from everything else. Passive waiting sleeps
# instead. libgomp reads this once, when numba loads its OpenMP layer (the first parallel
# call), so it is set before; a user's own value is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "passive")

import numba as nb  # noqa: E402

from .errors import InvalidInputError  # noqa: E402

#: the environment variable that sets the thread count
ENV = "RODPLAN_THREADS"
#: batches with fewer rows run serially: waking the other thread costs about as much as a
#: cheap row (an unstable point screened out, 30-60 us here), far more on a loaded machine;
#: two lanes of 2 or 3 rows gained nothing at load 3-6 (0.88-0.95x for stable rows)
MIN_PARALLEL_ROWS = 4
#: numba threading layers that may be entered by several threads at once
THREADSAFE_LAYERS = ("tbb", "omp")

_threads: int | None = None  # resolved on first use


def available() -> int:
    """The cores this process may run on, capped by ``numba.config.NUMBA_NUM_THREADS``."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, int(nb.config.NUMBA_NUM_THREADS)))


def parse(value: str) -> int:
    """The thread count a ``RODPLAN_THREADS`` value asks for (capped by :func:`available`'s
    numba limit). Raises InvalidInputError for anything but a positive integer."""
    try:
        n = int(value.strip())
    except ValueError:
        n = 0
    if n < 1:
        raise InvalidInputError(f"{ENV} must be a positive integer (1 = serial), got {value!r}")
    return min(n, int(nb.config.NUMBA_NUM_THREADS))


def _layer_threads(n: int) -> int:
    """Start numba's threading layer (if not yet) and say how many of n threads it runs: 1 if
    it is not thread-safe or none loads; with GNU OpenMP at most ``OMP_NUM_THREADS`` (libgomp
    gives numba's parallel regions no more threads than that)."""
    try:
        nb.get_num_threads()  # launches the layer
        layer = nb.threading_layer()
    except (ValueError, ImportError, OSError):  # no layer could be loaded
        return 1
    if layer not in THREADSAFE_LAYERS:
        return 1
    if layer == "omp":
        try:
            n = min(n, max(1, int(os.environ.get("OMP_NUM_THREADS", "").split(",")[0])))
        except ValueError:
            pass
    return n


def requested() -> int | None:
    """The thread count ``RODPLAN_THREADS`` asks for, None if unset or empty; raises
    InvalidInputError for a bad value (the command line checks it before any work)."""
    value = os.environ.get(ENV, "").strip()
    return parse(value) if value else None


def threads(rows: int | None = None) -> int:
    """The thread count the batched kernels get (see the module docstring); for a batch of
    ``rows`` rows, 1 if there are fewer than MIN_PARALLEL_ROWS.

    The kernels run the rows on t = min(threads, rows) threads: lane j of t takes rows j,
    j + t, j + 2t, ..., so neighbouring rows (the points along one motion, stable and costly
    together) are spread over the threads; with t = 1 the caller's thread runs them all and no
    parallel region is started. (The threshold is applied here, not in the compiled kernels:
    numba's cache of a kernel would not see an edit of this file.)"""
    global _threads
    if _threads is None:
        n = requested() or available()
        _threads = n if n == 1 else _layer_threads(n)
    if rows is not None and rows < MIN_PARALLEL_ROWS:
        return 1
    return _threads


def set_threads(n: int | None) -> None:
    """Use n threads from now on in this process (None: ``RODPLAN_THREADS`` or the default
    again, resolved at the next use)."""
    global _threads
    _threads = None if n is None else parse(str(n))
    if _threads is not None and _threads > 1:
        _threads = _layer_threads(_threads)


def _after_fork_in_child() -> None:
    global _threads
    try:
        layer = nb.threading_layer()
    except ValueError:  # no parallel layer started in the parent: the child may use one
        return
    if layer == "omp":
        _threads = 1


os.register_at_fork(after_in_child=_after_fork_in_child)
