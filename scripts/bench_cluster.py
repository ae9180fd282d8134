#!/usr/bin/env python
"""Chunked runs (rodplan.jobs): the overhead per chunk, the speed-up against workers, and what
the chunking would give on 16 or 64 workers.

1. Overhead per chunk: a job of empty chunks (``noop``) run in this process, on two local
   processes and on a ``distributed.LocalCluster`` of two worker processes, with chunk files
   (what ``rodplan experiment`` does) and, in this process, without: wall time / chunks.
   The start-up of a local pool (two spawned processes importing rodplan) is timed apart.
2. Speed-up: the connection experiment (``--pairs`` pairs, radius 0.01, seed 0) in this
   process (the baseline, 1 worker), on two local processes, and on the LocalCluster with 1
   and 2 workers (warmed up: the numba caches loaded); speed-up = baseline wall / wall.
3. Projection: chunk k's compute time from the baseline run's per-pair times, scaled by the
   share of a core the baseline process had (its CPU time / wall time); W workers
   take the chunks in order, each the next chunk when it is free (as Dask and the local pool
   do), and the client handles the results one at a time at the overhead per chunk measured
   in 1 (on the LocalCluster); T(W) = max(makespan, chunks x overhead) + start-up. For the
   measured run and for the paper's Fig. 7 at 1,000,000 pairs (62,500 chunks, their times
   drawn from the measured ones).

The machine may be shared: every ratio is against the baseline measured in the same run.
Writes a figure (``--out``, default docs/cluster_scaling.png) and prints the numbers. Run from
the repository root (about 3 minutes on two idle cores with the default 320 pairs)::

    python scripts/bench_cluster.py [--pairs 320] [--out docs/cluster_scaling.png]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from rodplan import jobs
from rodplan.experiments import CHUNK, run_connection

EMPTY_CHUNKS = 400
BIG = 1_000_000


def noop(shared, chunk):
    return {"k": chunk}


def _proc_cpu() -> float:
    t = os.times()
    return t.user + t.system


def _cpu(client=None) -> np.ndarray:
    """CPU seconds so far: [this process, its waited-for children + Dask workers, Dask
    scheduler]."""
    t = os.times()
    workers = t.children_user + t.children_system
    sched = 0.0
    if client is not None:
        sched = client.run_on_scheduler(_proc_cpu)
        workers += sum(client.run(_proc_cpu).values())
    return np.array([t.user + t.system, workers, sched])


def _empty_run(n: int, out_dir, processes, cluster, client):
    job = jobs.Job("noop", noop, None, list(range(n)), {"n": n})
    c0 = _cpu(client)
    t0 = time.perf_counter()
    jobs.run_job(job, out_dir, processes=processes, cluster=cluster, progress=False)
    if out_dir is not None:
        jobs.clear(out_dir, "noop")
    return time.perf_counter() - t0, _cpu(client) - c0


def overhead(out_dir: str | None, processes=None, cluster=None, client=None):
    """Per empty chunk: (wall seconds, CPU seconds [this process, workers, scheduler]), as
    (run of EMPTY_CHUNKS - run of 2) / (EMPTY_CHUNKS - 2), so that the start-up (spawning a
    pool, connecting to the scheduler) is not counted. The CPU times hardly depend on how
    loaded the machine is; the wall time does."""
    w2, c2 = _empty_run(2, out_dir, processes, cluster, client)
    w, c = _empty_run(EMPTY_CHUNKS, out_dir, processes, cluster, client)
    return (w - w2) / (EMPTY_CHUNKS - 2), (c - c2) / (EMPTY_CHUNKS - 2)


def pool_start() -> float:
    """Seconds to spawn two local processes and run one empty chunk on each."""
    job = jobs.Job("noop", noop, None, [0, 1], {"n": 2})
    t0 = time.perf_counter()
    jobs.run_job(job, None, processes=2, progress=False)
    return time.perf_counter() - t0


def makespan(chunk_s: np.ndarray, workers: int, per_chunk: float, start: float) -> float:
    free = np.zeros(workers)
    for t in chunk_s:
        i = int(np.argmin(free))
        free[i] += t
    return max(float(free.max()), len(chunk_s) * per_chunk) + start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=320)
    ap.add_argument("--out", default=os.path.join("docs", "cluster_scaling.png"))
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    tmp = tempfile.mkdtemp(prefix="bench_cluster.")
    over = {}
    over["this process, no files"] = overhead(None, processes=1)
    over["this process, chunk files"] = overhead(tmp, processes=1)
    start_local = pool_start()
    over["2 local processes, chunk files"] = overhead(tmp, processes=2)
    walls = {}
    cpu0 = time.process_time()
    base = run_connection(args.pairs, 0, radius=0.01, processes=1, progress=False)
    cpu_share = (time.process_time() - cpu0) / base.wall_s  # < 1 on a shared machine
    walls["1: this process"] = base.wall_s
    walls["2: local processes"] = run_connection(args.pairs, 0, radius=0.01, processes=2,
                                                 progress=False).wall_s
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None) as lc, Client(lc) as c:
            c.run(lambda: __import__("rodplan.experiments").experiments.run_connection(
                CHUNK, 99, radius=0.01, processes=1, progress=False) and None)  # warm up
            if n == 2:
                over["LocalCluster, 2 workers, chunk files"] = overhead(
                    tmp, cluster=lc.scheduler_address, client=c)
            r = run_connection(args.pairs, 0, radius=0.01, cluster=lc.scheduler_address,
                               progress=False, out_dir=tmp)
            jobs.clear(tmp, "connection")
            assert np.array_equal(r.rows, base.rows)
            walls[f"{n}: LocalCluster"] = r.wall_s
    print(f"overhead per chunk ({EMPTY_CHUNKS} empty chunks), ms: wall; CPU of this process, "
          "of the workers, of the scheduler")
    for k, (w, c) in over.items():
        print(f"  {k}: wall {1e3 * w:.2f}; CPU {1e3 * c[0]:.2f}, {1e3 * c[1]:.2f}, "
              f"{1e3 * c[2]:.2f}")
    print(f"start-up of 2 local processes: {start_local:.2f} s")
    print(f"connection experiment, {args.pairs} pairs ({args.pairs // CHUNK} chunks of "
          f"{CHUNK}), radius 0.01:")
    for k, v in walls.items():
        print(f"  {k}: {v:.1f} s, speed-up {walls['1: this process'] / v:.2f}, "
              f"{1e3 * v / args.pairs:.1f} ms per pair")
    per_pair = base.times.sum(axis=1) * cpu_share  # what a core of its own would take
    print(f"this process had {100 * cpu_share:.0f} % of a core in the baseline run: "
          f"{1e3 * per_pair.mean():.1f} ms of CPU per pair, "
          f"{1 / per_pair.mean():.1f} pairs per second per core")
    chunk_s = np.add.reduceat(per_pair, np.arange(0, len(per_pair), CHUNK))
    _, (o_client, o_worker, o_sched) = over["LocalCluster, 2 workers, chunk files"]
    o = max(o_client, o_sched)  # serial: the client and the scheduler handle every chunk
    chunk_s = chunk_s + o_worker  # what each chunk costs its worker beyond the work
    rng = np.random.default_rng(0)
    big = rng.choice(chunk_s, BIG // CHUNK)
    W = np.array([1, 2, 4, 8, 16, 32, 64])
    t1 = makespan(chunk_s, 1, o, 0.0)
    s_small = [t1 / makespan(chunk_s, w, o, 0.0) for w in W]
    t1_big = makespan(big, 1, o, 0.0)
    t_big = [makespan(big, w, o, 0.0) for w in W]
    print(f"model: chunk time on a core of its own median {np.median(chunk_s):.3f} s, mean "
          f"{chunk_s.mean():.3f} s; serial cost per chunk (client or scheduler, CPU) "
          f"{1e3 * o:.2f} ms")
    for w, s, tb in zip(W, s_small, t_big, strict=True):
        print(f"  {w:3d} workers: {args.pairs} pairs speed-up {s:5.2f}; 1,000,000 pairs "
              f"speed-up {t1_big / tb:6.2f}, {tb / 3600:.2f} h")
    plot(args.out, W, s_small, [t1_big / t for t in t_big], walls, over, args.pairs,
         float(np.mean(chunk_s)))
    print(f"wrote {args.out}")


def plot(path, W, s_small, s_big, walls, over, pairs, chunk_cpu):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    a.plot(W, W, ":", color="0.5", label="ideal")
    a.plot(W, s_small, "o-", label=f"model, {pairs} pairs ({pairs // CHUNK} chunks)")
    a.plot(W, s_big, "s-", label=f"model, 1,000,000 pairs ({BIG // CHUNK} chunks)")
    base = walls["1: this process"]
    marks = {"this process": "ko", "local processes": "kv", "LocalCluster": "k^"}
    for k, v in walls.items():
        n, kind = k.split(": ")
        a.plot([int(n)], [base / v], marks[kind], ms=8, mfc="none" if n == "1" else "k",
               label=f"measured, {n} worker{'s' if n != '1' else ''}: {kind}")
    a.set_xscale("log", base=2)
    a.set_yscale("log", base=2)
    a.set_xticks(W, [str(w) for w in W])
    a.set_yticks([0.5, *W], ["0.5", *[str(w) for w in W]])
    a.set_ylim(0.35, 90)
    a.set_xlabel("workers")
    a.set_ylabel("speed-up against 1 worker")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    a.set_title("connection experiment: speed-up against workers")
    names = list(over)
    y = np.arange(len(names))
    parts = ("this process", "workers", "scheduler")
    for i, part in enumerate(parts):
        b.barh(y + (i - 1) * 0.25, [1e3 * over[n][1][i] for n in names], height=0.25,
               label=f"CPU of {part}")
    b.plot([1e3 * over[n][0] for n in names], y, "kD", label="wall (loaded machine)")
    b.set_yticks(y, names, fontsize=8)
    b.set_xscale("symlog", linthresh=0.1)
    b.set_xlabel("overhead per chunk [ms] (empty chunks)")
    b.grid(alpha=0.3, axis="x")
    b.legend(fontsize=8)
    b.set_title(f"overhead per chunk (a chunk of {CHUNK} pairs: "
                f"{chunk_cpu:.2f} s of CPU)", fontsize=10)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
