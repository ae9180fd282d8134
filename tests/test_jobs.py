"""Chunked runs (rodplan.jobs): chunk files, resume, interruption, and a Dask cluster.

The jobs machinery on a toy job (each chunk's result a function of its arguments alone, and
a log of which chunks were computed), then the connection experiment for real: on a
``distributed.LocalCluster`` of two worker processes (the same rows as in this process),
interrupted by SIGINT mid-way and resumed (the same rows as an uninterrupted run, the chunks
kept not computed again), and (slow) against a ``dask scheduler`` and two ``dask worker``
processes on 127.0.0.1, one of them killed mid-run.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from rodplan import jobs
from rodplan.cli import main
from rodplan.errors import InvalidInputError
from rodplan.experiments import CHUNK, connection_job, read_csv, run_connection

CALLS: list[int] = []


def toy(shared, chunk):
    """A pure chunk: a number from the chunk's own random stream; raises KeyboardInterrupt
    at chunk ``shared["stop_at"]`` (an interruption arriving while it runs)."""
    if chunk == shared.get("stop_at"):
        raise KeyboardInterrupt
    CALLS.append(chunk)
    return {"x": float(np.random.default_rng([shared["seed"], chunk]).random()), "k": chunk}


def toy_job(seed=1, n=6, stop_at=None):
    return jobs.Job("toy", toy, {"seed": seed, "stop_at": stop_at}, list(range(n)),
                    {"seed": seed, "n": n})


def test_toy_interrupted_then_resumed_gives_the_same_results_without_recomputing(tmp_path):
    full = jobs.run_job(toy_job(), None, processes=1, progress=False).results
    CALLS.clear()
    out = str(tmp_path)
    with pytest.raises(jobs.Interrupted, match="3 of 6 chunks are kept"):
        jobs.run_job(toy_job(stop_at=3), out, processes=1, progress=False)
    cdir = jobs.chunk_dir(out, "toy")
    files = sorted(n for n in os.listdir(cdir) if n != "run.json")
    digest = toy_job().digest
    assert files == [f"{digest}-{k:07d}.json" for k in range(3)]
    assert CALLS == [0, 1, 2]
    CALLS.clear()
    again = jobs.run_job(toy_job(), out, processes=1, resume=True, progress=False)
    assert CALLS == [3, 4, 5]  # the kept chunks are not computed again
    assert again.reused == [0, 1, 2] and again.computed == [3, 4, 5]
    assert again.results == full  # in chunk order, as an uninterrupted run


def test_progress_bar_on_a_terminal_with_rate_and_time_left():
    import fcntl
    import pty
    import struct
    import termios

    code = ("import time; from rodplan import jobs; jobs.run_job(jobs.Job('toy', lambda s, c: "
            "time.sleep(0.5) or c, None, list(range(6)), {}), None, processes=1)")
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    p = subprocess.Popen([sys.executable, "-c", code], stderr=slave, stdout=subprocess.DEVNULL)
    os.close(slave)
    text = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        text += chunk
    os.close(master)
    assert p.wait(60) == 0
    last = text.decode(errors="replace").replace("\r", "\n").strip().splitlines()[-1]
    # tqdm's line: name, 6 of 6 done, elapsed<left, rate
    assert last.startswith("toy: 100%") and "6/6 [00:0" in last and "chunk/s]" in last, last


def test_resume_with_other_parameters_is_refused_naming_them(tmp_path):
    out = str(tmp_path)
    with pytest.raises(jobs.Interrupted):
        jobs.run_job(toy_job(stop_at=2), out, processes=1, progress=False)
    with pytest.raises(InvalidInputError, match=r"seed 1 there, 2 here"):
        jobs.run_job(toy_job(seed=2), out, processes=1, resume=True, progress=False)
    # and a fresh run into a directory with an unfinished run is refused too
    with pytest.raises(InvalidInputError, match="2 finished chunks of an unfinished run"):
        jobs.run_job(toy_job(), out, processes=1, progress=False)
    jobs.clear(out, "toy")
    assert not os.path.exists(jobs.chunk_dir(out, "toy"))


def test_cli_resume_with_another_seed_is_one_line_exit_2(tmp_path, capsys):
    out = str(tmp_path)
    job = connection_job(CHUNK, 1, radius=0.0)
    jobs._prepare(job, out, resume=False)  # an unfinished run of seed 1 (its run.json)
    code = main(["experiment", "connection", "--pairs", str(CHUNK), "--seed", "2",
                 "--radius", "0", "--out", out, "--resume", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert err.startswith("rodplan: --resume:") and "seed 1 there, 2 here" in err


# ---- the connection experiment for real ----
PAIRS = CHUNK + 4  # two chunks
LONG = 4 * CHUNK  # four chunks
SEED = 5


@pytest.fixture(scope="module")
def long_here():
    """The uninterrupted run in this process; its first PAIRS rows are a run of PAIRS pairs
    (experiments' module docstring)."""
    return run_connection(LONG, SEED, radius=0.0, processes=1, progress=False)


@pytest.mark.slow
def test_local_dask_cluster_gives_the_rows_of_this_process(long_here):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        there = run_connection(PAIRS, SEED, radius=0.0, cluster=cluster.scheduler_address,
                               progress=False)
    assert np.array_equal(there.rows, long_here.rows[:PAIRS])
    assert "Dask cluster" in there.where and there.processes == 2


def rodplan_cli(*args, **kw):
    cmd = [sys.executable, "-c", "import sys; from rodplan.cli import main; sys.exit(main())",
           *map(str, args)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kw)


def chunk_files(out):
    cdir = jobs.chunk_dir(str(out), "connection")
    if not os.path.isdir(cdir):
        return []
    return sorted(n for n in os.listdir(cdir) if n.endswith(".json") and n != "run.json")


def wait_for_chunks(proc, out, count, timeout=300):
    t0 = time.monotonic()
    while len(chunk_files(out)) < count:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "no chunks written"
        time.sleep(0.05)


@pytest.mark.slow
def test_sigint_mid_run_then_resume_gives_the_rows_of_an_uninterrupted_run(tmp_path,
                                                                          long_here):
    args = ("experiment", "connection", "--pairs", LONG, "--seed", SEED, "--radius", 0,
            "--processes", 2, "--out", tmp_path, "--quiet")
    p = rodplan_cli(*args)
    wait_for_chunks(p, tmp_path, 1)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    kept = chunk_files(tmp_path)
    assert p.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("rodplan: interrupted: ")
    assert f"{len(kept)} of 4 chunks are kept" in err
    assert 1 <= len(kept) < 4, "the run was not interrupted mid-way"
    assert not os.path.exists(tmp_path / "connection.csv")  # final files: absent
    assert not os.path.exists(tmp_path / "connection.png")
    assert not [n for n in os.listdir(tmp_path) if n.endswith((".tmp", ".part"))]
    p = rodplan_cli(*args, "--resume")
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    assert err == ""  # stderr is not a terminal: no progress bar
    assert f"resumed: {len(kept)} chunks from the interrupted run, {4 - len(kept)} computed " \
           "now" in out
    assert np.array_equal(read_csv(tmp_path / "connection.csv"), long_here.rows)
    assert not os.path.exists(jobs.chunk_dir(str(tmp_path), "connection"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_dask_scheduler_and_two_workers_one_killed_mid_run(tmp_path, long_here):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]
    try:
        time.sleep(3)
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                 "--no-nanny", "--no-dashboard"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        time.sleep(5)
        p = rodplan_cli("experiment", "connection", "--pairs", LONG, "--seed", SEED,
                        "--radius", 0, "--cluster", address, "--out", tmp_path, "--quiet")
        wait_for_chunks(p, tmp_path, 1)
        procs[1].kill()  # a worker lost mid-run: its chunks go to the other one
        procs[1].wait(10)
        assert p.poll() is None, "the run ended before the worker was killed"
        out, err = p.communicate(timeout=900)
        assert p.returncode == 0, err
        assert "Dask cluster" in out
        assert np.array_equal(read_csv(tmp_path / "connection.csv"), long_here.rows)
    finally:
        for q in procs[::-1]:
            if q.poll() is None:
                q.terminate()
                q.wait(20)


def test_chunk_files_hold_what_the_run_returns(tmp_path):
    out = str(tmp_path)
    with pytest.raises(jobs.Interrupted):
        jobs.run_job(toy_job(stop_at=1), out, processes=1, progress=False)
    (name,) = [n for n in os.listdir(jobs.chunk_dir(out, "toy")) if n != "run.json"]
    with open(os.path.join(jobs.chunk_dir(out, "toy"), name)) as f:
        data = json.load(f)
    assert data["index"] == 0 and data["hash"] == toy_job().digest
    assert data["result"] == toy({"seed": 1}, 0)


@pytest.mark.slow
def test_benchmark_resumed_keeps_the_finished_planner_and_merges_the_log(tmp_path):
    from ompl_log_reader import read_log

    from rodplan.planning.ompl_benchmark import benchmark
    from rodplan.problem import load_problem

    problem = load_problem(os.path.join(os.path.dirname(__file__), "..", "configs",
                                        "figure1.yaml"))
    out = str(tmp_path)
    first = benchmark(problem, ["PRM", "RRTConnect"], 2, time_limit=0.5, seed=4, out_dir=out)
    cdir = jobs.chunk_dir(out, "benchmark")
    files = sorted(n for n in os.listdir(cdir) if n != "run.json")
    assert len(files) == 2
    os.unlink(os.path.join(cdir, files[1]))  # as if interrupted during RRTConnect
    again = benchmark(problem, ["PRM", "RRTConnect"], 2, time_limit=0.5, seed=4, out_dir=out,
                      resume=True)
    assert again.chunks == (1, 1)
    assert [r for r in again.runs if r["planner"] == "PRM"] == \
        [r for r in first.runs if r["planner"] == "PRM"]  # kept, not run again
    db = read_log(again.log)
    names = [n for (n,) in db.execute("SELECT name FROM plannerConfigs ORDER BY id")]
    assert names == ["geometric_PRM", "geometric_RRTConnect"]
    assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 4


# ---- sweeps over rods ----
def test_stiffness_syntax_lists_grids_and_duplicates():
    from rodplan.commands.experiment import stiffness_list

    assert stiffness_list(["1,1,1", "1,0.7,1.6"]) == [(1, 1, 1), (1, 0.7, 1.6)]
    assert stiffness_list(["1,1,1;2,1,1"]) == [(1, 1, 1), (2, 1, 1)]
    assert stiffness_list(["1,0.5:2,1:3"]) == [(1, 0.5, 1), (1, 0.5, 3), (1, 2, 1), (1, 2, 3)]
    with pytest.raises(InvalidInputError, match="1,1,1 is given twice"):
        stiffness_list(["1,1,1", "1,1:1,1"])
    with pytest.raises(InvalidInputError, match="--stiffness: must be three finite numbers > 0"):
        stiffness_list(["1,1"])
    with pytest.raises(InvalidInputError, match="--stiffness: must be three finite numbers > 0"):
        stiffness_list(["1,0:2,1"])


def test_sweep_rows_are_each_rods_own_run(long_here, tmp_path):
    from rodplan.experiments import CSV_HEADER, SWEEP_COLUMNS, rods_of, write_outputs

    HALF = CHUNK // 2  # the first pairs of chunk 0 (a prefix of any longer run)

    sweep = run_connection(HALF, SEED, stiffness=[(1, 1, 1), (1, 2, 1)], radius=0.0,
                           processes=1, progress=False)
    alone = run_connection(HALF, SEED, stiffness=(1, 2, 1), radius=0.0, processes=1,
                           progress=False)
    assert sweep.rows.shape == (2 * HALF, 20)
    assert np.array_equal(sweep.rows[:HALF, :17], long_here.rows[:HALF])
    assert np.array_equal(sweep.rows[HALF:, :17], alone.rows)
    assert np.all(sweep.rows[HALF:, 17:] == (1, 2, 1))
    assert [c for c, _ in rods_of(sweep.rows)] == [(1, 1, 1), (1, 2, 1)]
    write_outputs(str(tmp_path), sweep)
    with open(tmp_path / "connection.csv") as f:
        assert f.readline().strip().split(",") == CSV_HEADER + SWEEP_COLUMNS
    assert np.array_equal(read_csv(tmp_path / "connection.csv"), sweep.rows)
    with open(tmp_path / "connection.png", "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
