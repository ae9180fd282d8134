"""How many threads run the rows of a batched kernel call (``RODPLAN_THREADS``), and running
them (:func:`run_rows`).

The batched kernels (the rod's verdicts, shapes, tips and J(1), the centre lines' fold and
self-collision test) check independent rows: each row is computed alone, with its own
scratch, so a batch gives the same bits on any number of threads. Each is a serial compiled
function of the rows ``lane, lane + step, ...`` that releases the GIL; :func:`run_rows` calls
it once (one thread) or on t threads at once, lane j of t on thread j (the caller's thread
is lane 0). These are Python threads, not numba's ``parallel=True``: a parallel kernel
compiled its rows function three times (the serial path, and two argument types for its
gufunc), then its gufunc and itself, each linking and optimising the integrator anew, which
about doubled the kernels' cold compile (scripts/bench_compile.py: 223 s of CPU against 120 s
with the same kernels on these threads, in two runs at load 5-6); and numba's threading
layers brought their own failures (GNU OpenMP kills a forked child that enters a parallel
region; the workqueue layer aborts when two threads enter it at once). Handing a lane to a
waiting thread and back costs about what a numba parallel region did (22-37 us against
14-50 us for two lanes of a trivial kernel, at load 5 on 2 cores).

* Default: the cores this process may use (``os.sched_getaffinity``), capped by numba's
  ``NUMBA_NUM_THREADS`` (by default the machine's cores).
* ``RODPLAN_THREADS=N`` overrides it (1: serial; above ``NUMBA_NUM_THREADS`` capped);
  :func:`set_threads` does so in a running process.
* Serial anyway: batches of fewer than ``MIN_PARALLEL_ROWS`` rows (see :func:`threads`), and a
  batch that finds the lane threads busy with another caller's batch (OMPL's planner
  threads, Dask's worker threads): that caller already keeps the cores busy.
"""

from __future__ import annotations

import os
import threading

from .errors import InvalidInputError


def _numba_threads() -> int:
    """numba's ``NUMBA_NUM_THREADS`` (numba imported here, not when this module is)."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)

#: the environment variable that sets the thread count
ENV = "RODPLAN_THREADS"
#: batches with fewer rows run serially: waking the other thread costs about as much as a
#: cheap row (an unstable point screened out, 30-60 us here), far more on a loaded machine;
#: two lanes of 2 or 3 rows gained nothing at load 3-6 (0.88-0.95x for stable rows)
MIN_PARALLEL_ROWS = 4

_threads: int | None = None  # resolved on first use


def available() -> int:
    """The cores this process may run on, capped by ``numba.config.NUMBA_NUM_THREADS``."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, int(_numba_threads())))


def parse(value: str) -> int:
    """The thread count a ``RODPLAN_THREADS`` value asks for (capped by :func:`available`'s
    numba limit). Raises InvalidInputError for anything but a positive integer."""
    try:
        n = int(value.strip())
    except ValueError:
        n = 0
    if n < 1:
        raise InvalidInputError(f"{ENV} must be a positive integer (1 = serial), got {value!r}")
    return min(n, int(_numba_threads()))


def requested() -> int | None:
    """The thread count ``RODPLAN_THREADS`` asks for, None if unset or empty; raises
    InvalidInputError for a bad value (the command line checks it before any work)."""
    value = os.environ.get(ENV, "").strip()
    return parse(value) if value else None


def threads(rows: int | None = None) -> int:
    """The thread count the batched kernels get (see the module docstring); for a batch of
    ``rows`` rows, 1 if there are fewer than MIN_PARALLEL_ROWS.

    :func:`run_rows` runs the rows on t = min(threads, rows) threads: lane j of t takes rows
    j, j + t, j + 2t, ..., so neighbouring rows (the points along one motion, stable and
    costly together) are spread over the threads; with t = 1 the caller's thread runs them
    all."""
    global _threads
    if _threads is None:
        _threads = requested() or available()
    if rows is not None and rows < MIN_PARALLEL_ROWS:
        return 1
    return _threads


def set_threads(n: int | None) -> None:
    """Use n threads from now on in this process (None: ``RODPLAN_THREADS`` or the default
    again, resolved at the next use)."""
    global _threads
    _threads = None if n is None else parse(str(n))


class _Lane:
    """A thread that runs one lane of a batch at a time (``start``, then ``wait``)."""

    def __init__(self):
        self._go = threading.Lock()
        self._go.acquire()
        self._done = threading.Lock()
        self._done.acquire()
        self._job = None
        self._error: BaseException | None = None
        threading.Thread(target=self._loop, name="rodplan-kernel-lane", daemon=True).start()

    def _loop(self) -> None:
        while True:
            self._go.acquire()
            rows, args = self._job
            self._job = None
            try:
                rows(*args)
            except BaseException as e:  # handed to the caller (wait)
                self._error = e
            self._done.release()

    def start(self, rows, args: tuple) -> None:
        self._job = (rows, args)
        self._go.release()

    def wait(self) -> BaseException | None:
        self._done.acquire()
        error, self._error = self._error, None
        return error


_lanes: list[_Lane] = []  # lanes 1, 2, ... (lane 0 is the caller's thread), made when needed
_busy = threading.Lock()  # held by the caller whose batch runs on the lanes


def run_rows(rows, k: int, *args) -> None:
    """``rows(lane, step, *args)`` for a batch of k rows: ``rows(0, 1, *args)`` if
    :func:`threads` gives 1 for it (or another caller's batch holds the lane threads), else
    ``rows(j, t, *args)`` for j = 0 .. t - 1 on t = min(threads, k) threads at once, lane 0 on
    the caller's thread; returns when all are done and raises what a lane raised."""
    t = min(threads(k), k)
    if t <= 1 or not _busy.acquire(blocking=False):
        rows(0, 1, *args)
        return
    try:
        while len(_lanes) < t - 1:
            _lanes.append(_Lane())
        lanes = _lanes[:t - 1]
        for j, lane in enumerate(lanes, 1):
            lane.start(rows, (j, t) + args)
        try:
            rows(0, t, *args)
        finally:
            errors = [lane.wait() for lane in lanes]
        for error in errors:
            if error is not None:
                raise error
    finally:
        _busy.release()


def _after_fork_in_child() -> None:
    """A forked child has none of the parent's lane threads (and maybe a held lock)."""
    global _busy
    _lanes.clear()
    _busy = threading.Lock()


os.register_at_fork(after_in_child=_after_fork_in_child)
