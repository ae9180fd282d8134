"""The batched kernels on several threads (rodplan/threads.py): the same bits as one thread.

Every row of a batch is computed alone, so the verdicts, first conjugate points, tips, J(1),
centre lines and FREECONF's answers of a batch must be identical, bit for bit, whether its
rows run on one thread or on two; the first failing row reported must be the lowest one; two
threads entering the kernels at once (OMPL's planner threads, Dask's worker threads) and a
process forked after a batch ran on threads must work.
"""

from __future__ import annotations

import multiprocessing as mp
import threading

import numba
import numpy as np
import pytest
from collision_cases import box_samples, stable_box_samples
from conftest import rodplan_cli

import rodplan
from rodplan import threads as T
from rodplan.collision import RodCollision
from rodplan.errors import IntegrationError, InvalidInputError
from rodplan.freeconf import FreeConf
from rodplan.mechanics import _kernel as _k
from rodplan.tolerances import CHART_TOL, SCREEN_RTOL, VERDICT_RTOL, verdict_atol

needs_two = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                               reason="numba starts a single thread on this machine")
FAILING = (0.0, 1e300, 1e300, 0.0, 0.0, 0.0)  # moments so large the first step overflows


@pytest.fixture
def two_threads():
    """Two kernel threads for the test, then the process's setting again."""
    T.set_threads(2)
    assert T.threads(1000) == 2
    yield
    T.set_threads(None)


@pytest.fixture(scope="module")
def rod():
    return rodplan.Rod((1.0, 0.7, 1.6), 0.02, 1.0)


@pytest.fixture(scope="module")
def points(rod):
    """300 points of the paper's box (about 2 % stable) and 100 stable ones, interleaved."""
    rng = np.random.default_rng(13)
    A = np.concatenate([box_samples(rng, 300), stable_box_samples(rod, rng, 100)])
    return A[rng.permutation(len(A))]


def _everything(rod, A) -> dict[str, np.ndarray]:
    """What each batched kernel gives for A (the rod's batches and FREECONF's)."""
    fc = FreeConf(rod, RodCollision.from_spec(rod, []))
    out = {}
    out["stable"], out["s_first"] = rod.stability(A)
    for screen in (True, False):
        st, s, tips, pos = rod.shapes(A, 33, screen=screen)
        out |= {f"shapes{screen}_stable": st, f"shapes{screen}_s_first": s,
                f"shapes{screen}_tips": tips, f"shapes{screen}_pos": pos}
    for verdict in (True, False):
        ok, tips, jac = rod.tip_and_jacobian(A, verdict=verdict)[:3]
        out |= {f"tj{verdict}_ok": ok, f"tj{verdict}_tips": tips, f"tj{verdict}_jac": jac}
    S = A[out["stable"]]
    out["tip"] = rod.tip(S)
    out["freeconf_ok"], out["freeconf_reason"] = fc.check_batch(A)
    return out


def _assert_bitwise(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        x, y = np.asarray(a[key]), np.asarray(b[key])
        assert x.shape == y.shape and x.dtype == y.dtype, key
        assert x.tobytes() == y.tobytes(), key  # NaN == NaN, +0 != -0


@needs_two
def test_tiny_batches_run_serially(two_threads):
    assert T.threads() == 2
    assert T.threads(T.MIN_PARALLEL_ROWS - 1) == 1  # the caller's thread alone
    assert T.threads(T.MIN_PARALLEL_ROWS) == 2
    T.set_threads(1)
    assert T.threads(1000) == 1


@needs_two
def test_two_threads_give_the_same_bits(rod, points, two_threads):
    par = _everything(rod, points)
    T.set_threads(1)
    ser = _everything(rod, points)
    _assert_bitwise(ser, par)
    # both kinds of rows ran: stable ones (tips, centre lines) and unstable ones
    assert 100 <= np.count_nonzero(ser["stable"]) < len(points) - 200
    assert np.all(np.isinf(ser["s_first"][ser["stable"]]))
    assert np.all(np.isfinite(ser["shapesTrue_pos"][ser["stable"]]))


@needs_two
def test_the_lowest_failing_row_is_reported(rod, points, two_threads):
    """FAILED and NOT_FINITE name the lowest such row, on any number of threads: rows 37 and
    120 run on different lanes, and the later one alone fails too."""
    A = points[:200].copy()
    A[37] = FAILING
    A[120] = np.array(FAILING) * 2.0
    k = len(A)
    args = (rod._to_unit, rod.length, rod._ci, CHART_TOL, VERDICT_RTOL,
            verdict_atol(VERDICT_RTOL), SCREEN_RTOL)

    def stability(A):
        k = len(A)
        status = np.empty(k, np.int64)
        T.run_rows(_k.stability_rows, k, A, *args, status, np.empty(k, bool), np.empty(k))
        return _k.first_fault(status)

    for threads in (2, 1):
        T.set_threads(threads)
        status = np.empty(k, np.int64)
        T.run_rows(_k.shapes_rows, k, A, *args, np.linspace(0, 1, 9), status,
                   np.empty(k, bool), np.empty(k), np.empty((k, 4, 4)), np.zeros((k, 9, 3)))
        assert np.flatnonzero(status == _k.FAILED).tolist() == [37, 120]
        assert _k.first_fault(status) == (_k.FAILED, 37)
        assert stability(A) == (_k.FAILED, 37)
        assert stability(A[38:]) == (_k.FAILED, 120 - 38)
        B = A.copy()
        B[[150, 60]] = np.nan
        assert stability(B) == (_k.NOT_FINITE, 60)  # before any failed row
    with pytest.raises(IntegrationError, match=r"1e\+300"):
        rod.shapes(A, 9)
    with pytest.raises(InvalidInputError):
        rod.stability(B)
    R = np.empty((k, 3, 3))
    st = np.empty(k, np.int64)
    T.set_threads(2)
    T.run_rows(_k.tip_rows, k, A * rod._to_unit, rod._ci, 1e-10, 1e-12, R, np.empty((k, 3)), st)
    assert np.flatnonzero(st == _k.FAILED).tolist() == [37, 120]


@needs_two
def test_lanes_run_on_their_own_threads(two_threads):
    """run_rows gives lane j of t the rows j, j + t, ... on t different threads (the caller's
    is lane 0), and hands a lane's exception to the caller; the lanes work on afterwards."""
    k = 9
    who = np.zeros(k, np.int64)
    lanes = {}

    def rows(lane, step, out):
        lanes[lane] = (step, threading.get_ident())
        for r in range(lane, len(out), step):
            out[r] = lane

    T.run_rows(rows, k, who)
    assert who.tolist() == [0, 1, 0, 1, 0, 1, 0, 1, 0]
    assert lanes[0] == (2, threading.get_ident()) and lanes[1][0] == 2
    assert lanes[1][1] != threading.get_ident()

    def failing(lane, step, out):
        if lane == 1:
            raise ZeroDivisionError("lane 1")
        out[lane] = 7

    with pytest.raises(ZeroDivisionError, match="lane 1"):
        T.run_rows(failing, k, who)
    assert who[0] == 7  # lane 0 ran to its end
    T.run_rows(rows, k, who)
    assert who.tolist() == [0, 1, 0, 1, 0, 1, 0, 1, 0]
    T.run_rows(rows, 3, who)  # a tiny batch: one lane, the caller's thread
    assert lanes[0] == (1, threading.get_ident()) and who[:3].tolist() == [0, 0, 0]


@needs_two
def test_two_callers_at_once(rod, points, two_threads):
    """The kernels release the GIL: two threads calling them at once (as OMPL's PRM and Dask's
    worker threads do) get what one caller gets (a batch that finds the lane threads busy runs
    on its caller's thread alone)."""
    want = rod.shapes(points, 17)
    got = [None, None]

    def work(i):
        for _ in range(4):
            got[i] = rod.shapes(points, 17)

    workers = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    for g in got:
        _assert_bitwise(dict(enumerate(want)), dict(enumerate(g)))


def _child(rod, A, queue):
    s_first = rod.stability(A)[1].tobytes()
    queue.put((T.threads(), len(T._lanes), s_first))


@needs_two
def test_a_forked_child_works(rod, points, two_threads):
    """A process forked after a batch ran on two threads checks points on two threads (it
    has none of its parent's lane threads: it starts its own; waiting on the parent's would
    hang)."""
    want = rod.stability(points)[1]  # lane threads in this process
    assert len(T._lanes) == 1
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child, args=(rod, points, queue))
    child.start()
    child.join(300)
    assert child.exitcode == 0
    threads, lanes, s_first = queue.get(timeout=10)
    assert s_first == want.tobytes()
    assert (threads, lanes) == (2, 1)


def test_bad_thread_counts():
    assert T.parse(" 1 ") == 1
    assert T.parse("1000") == numba.config.NUMBA_NUM_THREADS  # capped
    for bad in ("0", "-2", "two", "1.5", ""):
        with pytest.raises(InvalidInputError, match="RODPLAN_THREADS"):
            T.parse(bad)


def test_bad_thread_count_on_the_command_line():
    import os

    r = rodplan_cli("planners", env={**os.environ, "RODPLAN_THREADS": "many"})
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "rodplan: RODPLAN_THREADS must be a positive integer (1 = serial), got 'many'"]


def test_no_kernel_is_numba_parallel():
    """The rows run on rodplan's lane threads; a numba ``parallel=True`` kernel would compile
    its callees (the integrator) again, for its gufunc and itself (scripts/bench_compile.py:
    the cold compile took about twice as long)."""
    from numba.core.registry import CPUDispatcher

    from rodplan.collision import geometry
    from rodplan.mechanics import planar_kernel

    kernels = [f for m in (_k, geometry, planar_kernel) for f in vars(m).values()
               if isinstance(f, CPUDispatcher)]
    assert len(kernels) > 40
    assert [f.__name__ for f in kernels if f.targetoptions.get("parallel")] == []
