"""Runs split into independent chunks: on local processes or a Dask cluster, resumable, with a
progress bar.

A :class:`Job` is a pure, module-level function ``func(shared, chunk)`` and the per-chunk
arguments (each carrying what its randomness depends on, e.g. its own seed), so a chunk's
result depends only on its arguments, never on where or in which order it runs.
:func:`run_job` runs the chunks

* in this process (``processes=1``), on ``processes`` local worker processes (spawned, one BLAS
  and one kernel thread each, SIGINT ignored: the parent decides), or on a running Dask cluster
  (``cluster=ADDRESS``, a scheduler address as Dask prints it, e.g. ``tcp://10.0.0.5:8786``;
  the workers must import the same rodplan; a worker lost mid-run has its chunks rerun
  elsewhere by the scheduler);
* writing each chunk's result as it arrives to ``OUT/<name>.chunks/<hash>-<index>.json``
  (written to a temporary file and renamed: whole or absent), where ``hash`` is a digest of
  the job's parameters; ``OUT/<name>.chunks/run.json`` names the parameters;
* with ``resume=True``, skipping the chunks already there; a resume with other parameters is
  refused (:class:`~rodplan.errors.InvalidInputError` naming the parameters that differ), and
  so is a fresh run into a directory holding an unfinished run;
* on SIGINT or SIGTERM, stopping at once (pending chunks cancelled, local workers
  terminated: at most the chunks in flight are lost) and raising :class:`Interrupted`.

The results come back in chunk order, so whatever assembles the final files from them writes
the same rows as an uninterrupted run on any workers. The caller writes its final files (inside
:func:`deferred_interrupts`, so they are whole or absent) and then calls :func:`clear`, which
removes the chunk directory: it exists only while a run is unfinished.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import multiprocessing as mp
import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from .errors import InvalidInputError, RodplanError

#: version of the chunk files' layout (part of the hash: a new layout never resumes an old one)
FORMAT = 1
#: seconds before the progress bar appears (shorter runs show none)
PROGRESS_DELAY = 2.0
#: seconds to wait for a Dask scheduler to answer
CONNECT_TIMEOUT = 20.0
#: environment of local worker processes: one BLAS thread (the work is many tiny 6x6 solves)
#: and one kernel thread (rodplan/threads.py): P processes already use P cores
WORKER_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "RODPLAN_THREADS")


class Interrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM; ``str()`` says what was kept; ``signum``."""

    def __init__(self, message: str = "", signum: int = signal.SIGINT):
        super().__init__(message)
        self.signum = int(signum)


class ChunkError(RodplanError, RuntimeError):
    """A chunk failed on a worker (the message names the chunk and the worker's error)."""


@dataclass(frozen=True)
class Job:
    """Independent chunks of one run.

    name: the run's kind (names the chunk directory, e.g. ``connection``); func: a module-level
    function ``func(shared, chunk) -> JSON-serialisable result``; shared: picklable arguments
    common to all chunks; chunks: the per-chunk arguments; params: JSON-serialisable settings
    the results depend on (hashed; named when a resume does not match); sizes: items per chunk
    for the progress bar (default 1 each), counted in ``unit``.
    """

    name: str
    func: Callable[[Any, Any], Any]
    shared: Any
    chunks: Sequence
    params: dict
    sizes: Sequence[int] | None = None
    unit: str = "chunk"
    decode: Callable[[Any], Any] | None = None

    @property
    def digest(self) -> str:
        text = json.dumps({"format": FORMAT, "name": self.name, "params": self.params,
                           "chunks": len(self.chunks)}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass
class JobRun:
    """What :func:`run_job` did: results (in chunk order), the indices computed now and those
    found from an earlier run, seconds per chunk computed now (as the caller saw them arrive:
    wall time / concurrency is not subtracted), wall time [s], workers used and where."""

    results: list
    computed: list[int] = field(default_factory=list)
    reused: list[int] = field(default_factory=list)
    wall_s: float = 0.0
    workers: int = 1
    where: str = "this process"


def chunk_dir(out_dir: str, name: str) -> str:
    return os.path.join(out_dir, f"{name}.chunks")


def _chunk_path(cdir: str, digest: str, index: int) -> str:
    return os.path.join(cdir, f"{digest}-{index:07d}.json")


def _write_json(path: str, obj) -> None:
    """obj as JSON into path, whole or not at all (a temporary file renamed)."""
    d = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(prefix=".", suffix=".tmp", dir=d)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(obj, f, allow_nan=True)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _prepare(job: Job, out_dir: str, resume: bool) -> tuple[str, dict[int, Any]]:
    """The chunk directory (made, with run.json) and the results found there (resume)."""
    cdir = chunk_dir(out_dir, job.name)
    digest = job.digest
    found: dict[int, Any] = {}
    if os.path.isdir(cdir):
        names = [n for n in os.listdir(cdir) if n.endswith(".json") and n != "run.json"]
        desc_path = os.path.join(cdir, "run.json")
        if names and not resume:
            raise InvalidInputError(
                f"--out: {out_dir} holds {len(names)} finished chunks of an unfinished run "
                f"({cdir}); add --resume to finish it, or remove {cdir} to start afresh")
        if resume and os.path.exists(desc_path):
            with open(desc_path) as f:
                old = json.load(f)
            if old.get("hash") != digest:
                before = old.get("params", {})
                diff = {k for k in set(before) | set(job.params)
                        if before.get(k) != json.loads(json.dumps(job.params.get(k),
                                                                  default=str))}
                what = "; ".join(
                    f"{k} {json.dumps(before.get(k), default=str)} there, "
                    f"{json.dumps(job.params.get(k), default=str)} here" for k in sorted(diff))
                raise InvalidInputError(
                    f"--resume: {cdir} holds an unfinished run with other parameters "
                    f"({what or 'another chunk layout'}); run it with those, or remove {cdir}")
        for n in names:
            stem = n[:-5]
            h, _, k = stem.partition("-")
            if h != digest or not k.isdigit():
                raise InvalidInputError(
                    f"--resume: {cdir} holds a chunk file {n} of another run; remove {cdir}")
            try:
                with open(os.path.join(cdir, n)) as f:
                    data = json.load(f)
            except (OSError, ValueError):
                continue  # unreadable: computed again (files are renamed whole, so rare)
            if data.get("hash") == digest and data.get("index") == int(k) < len(job.chunks):
                found[int(k)] = data["result"]
        for n in os.listdir(cdir):  # temporary files of an interrupted write
            if n.endswith(".tmp"):
                os.unlink(os.path.join(cdir, n))
    try:
        os.makedirs(cdir, exist_ok=True)
        _write_json(os.path.join(cdir, "run.json"),
                    {"name": job.name, "hash": digest, "chunks": len(job.chunks),
                     "params": json.loads(json.dumps(job.params, default=str))})
    except OSError as e:
        raise InvalidInputError(f"--out: cannot write to {out_dir!r} ({e.strerror})") from None
    return cdir, found


def clear(out_dir: str, name: str) -> None:
    """Remove the chunk directory of a finished run."""
    cdir = chunk_dir(out_dir, name)
    if not os.path.isdir(cdir):
        return
    for n in os.listdir(cdir):
        os.unlink(os.path.join(cdir, n))
    os.rmdir(cdir)


def _remove_empty(out_dir: str, name: str, out_existed: bool) -> None:
    """The chunk directory of a run that kept nothing, and out_dir if the run made it and it
    is empty now."""
    with contextlib.suppress(OSError):
        clear(out_dir, name)
        if not out_existed:
            os.rmdir(out_dir)


# ---- signals ----
class _Signals:
    """While active, SIGTERM (and SIGINT) raise Interrupted in the main thread; with
    ``defer``, they are recorded and raised when the block ends."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, defer: bool = False):
        self.defer = defer
        self.got: int | None = None
        self.saved: dict = {}

    def _handler(self, signum, _frame):
        if self.defer:
            self.got = self.got or signum
            return
        raise Interrupted("", signum)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self.saved[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc):
        for s, h in self.saved.items():
            signal.signal(s, h)
        if self.got is not None and exc[0] is None:
            raise Interrupted("", self.got)
        return False


def deferred_interrupts() -> _Signals:
    """A block during which SIGINT/SIGTERM wait until it ends (then raise Interrupted): final
    files written inside it are whole."""
    return _Signals(defer=True)


# ---- executors ----
def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the run


class _Local:
    """Chunks on local spawned processes."""

    def __init__(self, processes: int):
        saved = {v: os.environ.get(v) for v in WORKER_ENV}
        for v in WORKER_ENV:
            os.environ.setdefault(v, "1")
        try:
            self.pool = ProcessPoolExecutor(processes, mp_context=mp.get_context("spawn"),
                                            initializer=_worker_init)
        finally:
            for v, x in saved.items():
                if x is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = x
        self.workers = processes
        self.where = f"{processes} processes"

    def run(self, func, shared, todo):
        futures = {self.pool.submit(func, shared, chunk): k for k, chunk in todo}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=futures.get):
                k = futures[f]
                try:
                    yield k, f.result()
                except BrokenProcessPool:
                    time.sleep(0.2)  # a SIGTERM to the process group reaches us too
                    raise ChunkError(f"chunk {k}: a worker process died") from None
                except RodplanError as e:
                    raise type(e)(f"chunk {k}: {e}") from None

    def close(self, abort: bool) -> None:
        if abort:
            procs = list(getattr(self.pool, "_processes", {}).values())
            self.pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                if p.is_alive():
                    p.terminate()
            for p in procs:
                p.join(5)
        else:
            self.pool.shutdown(wait=True)


class _InProcess:
    workers = 1
    where = "this process"

    def run(self, func, shared, todo):
        for k, chunk in todo:
            yield k, func(shared, chunk)

    def close(self, abort: bool) -> None:
        pass


class _Dask:
    """Chunks on a running Dask cluster."""

    def __init__(self, address: str, name: str, digest: str):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - a dependency
            raise InvalidInputError("--cluster: the `distributed` package is not installed") \
                from None
        from distributed.comm.addressing import parse_address, parse_host_port

        try:  # before Client: a malformed address leaves it half made
            scheme, where = parse_address(str(address), strict=False)
            if scheme in ("tcp", "tls"):
                parse_host_port(where)
        except (ValueError, TypeError) as e:
            raise InvalidInputError(f"--cluster: expected a Dask scheduler address such as "
                                    f"tcp://127.0.0.1:8786, got {address!r} ({e})") from None
        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as e:
            raise InvalidInputError(f"--cluster: cannot reach a Dask scheduler at {address!r} "
                                    f"({type(e).__name__}: {e})") from None
        info = self.client.scheduler_info()
        self.workers = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
        self.where = (f"Dask cluster {address} ({len(info.get('workers', {}))} workers, "
                      f"{self.workers} threads at the start)")
        self.prefix = f"rodplan-{name}-{digest}"
        self.futures: list = []

    def run(self, func, shared, todo):
        from distributed import as_completed

        common = self.client.scatter(shared, broadcast=True, hash=False)
        names = [f"{self.prefix}-{k}" for k, _ in todo]
        self.futures = self.client.map(func, [common] * len(todo), [c for _, c in todo],
                                       key=names, pure=False)
        keys = {f.key: k for f, (k, _) in zip(self.futures, todo, strict=True)}
        for f in as_completed(self.futures, loop=self.client.loop):
            k = keys[f.key]
            try:
                result = f.result()
            except RodplanError as e:
                raise type(e)(f"chunk {k}: {e}") from None
            except Exception as e:  # a worker's error, or the scheduler gave the chunk up
                raise ChunkError(f"chunk {k}: {type(e).__name__}: {e}") from None
            f.release()
            yield k, result

    def close(self, abort: bool) -> None:
        try:
            if abort and self.futures:
                self.client.cancel(self.futures)
        finally:
            self.client.close()


def _progress_bar(job: Job, initial: int, total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit=job.unit, file=sys.stderr,
                disable=not (enabled and sys.stderr.isatty()), delay=PROGRESS_DELAY,
                dynamic_ncols=True, smoothing=0.05, desc=job.name)


def run_job(job: Job, out_dir: str | None, processes: int | None = None, cluster: str | None = None,
            resume: bool = False, progress: bool = True) -> JobRun:
    """Run ``job``'s chunks (module docstring): in this process when ``processes`` is 1, on
    ``processes`` local processes (default: the cores, at most 2), or on the Dask cluster at
    ``cluster``; chunk files go to ``out_dir`` (None: none, and nothing to resume). Returns
    the results in chunk order. Raises Interrupted on SIGINT/SIGTERM (the message says how
    many chunks are kept), InvalidInputError for a bad resume or an unreachable cluster,
    ChunkError when a chunk failed."""
    n = len(job.chunks)
    sizes = list(job.sizes) if job.sizes is not None else [1] * n
    digest = job.digest
    ex = _Dask(cluster, job.name, digest) if cluster is not None else None
    out_existed = out_dir is not None and os.path.isdir(out_dir)
    try:
        if out_dir is None:  # nothing written, nothing to resume
            cdir, found = None, {}
        else:
            cdir, found = _prepare(job, out_dir, resume)
    except BaseException:
        if ex is not None:
            ex.close(abort=False)
        raise
    decode = job.decode or (lambda r: r)
    results: list = [None] * n
    for k, r in found.items():
        results[k] = decode(r)
    todo = [(k, job.chunks[k]) for k in range(n) if k not in found]
    run = JobRun(results=results, reused=sorted(found))
    t0 = time.perf_counter()
    if ex is None:
        p = int(processes or min(2, os.cpu_count() or 1))
        if p < 1:
            raise InvalidInputError(f"`processes` must be >= 1, got {processes}")
        p = min(p, max(1, len(todo)))
        ex = _InProcess() if p == 1 else _Local(p)
    run.workers, run.where = ex.workers, ex.where
    bar = _progress_bar(job, sum(sizes[k] for k in found), sum(sizes), progress)
    abort = True
    try:
        with _Signals():
            if todo:
                for k, result in ex.run(job.func, job.shared, todo):
                    if cdir is not None:
                        _write_json(_chunk_path(cdir, digest, k),
                                    {"hash": digest, "index": k, "result": result})
                    results[k] = decode(json.loads(json.dumps(result)))  # as a resume reads
                    run.computed.append(k)
                    bar.update(sizes[k])
            abort = False
    except KeyboardInterrupt as e:
        signum = getattr(e, "signum", signal.SIGINT)
        kept = len(found) + len(run.computed)
        if cdir is not None:  # the files are the truth (a signal may come after a rename)
            kept = sum(1 for x in os.listdir(cdir) if x.startswith(digest + "-")
                       and x.endswith(".json"))
        if cdir is None:
            raise Interrupted(f"after {kept} of {n} chunks", signum) from None
        raise Interrupted(f"{kept} of {n} chunks are kept in {cdir}; run the same command "
                          "with --resume to finish", signum) from None
    except Exception:
        # a failed run that kept no chunk leaves no chunk directory (and no --out it made)
        if cdir is not None and not any(x.startswith(digest + "-") for x in os.listdir(cdir)):
            _remove_empty(out_dir, job.name, out_existed)
        raise
    finally:
        bar.close()
        ex.close(abort)
    run.wall_s = time.perf_counter() - t0
    return run
