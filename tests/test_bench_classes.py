"""scripts/bench_classes.py: rows appended as runs finish, a rerun skips the runs already in
the CSV (and repairs a line cut off by a kill), worker processes, Ctrl-C."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time

from rodplan.problem_classes import ROW, class_name, write_class

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "scripts", "bench_classes.py")


def _bench(*args, **kw):
    return subprocess.run([sys.executable, SCRIPT, *map(str, args)], capture_output=True,
                          text=True, timeout=300, **kw)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_bench_classes_resumes_and_runs_in_processes(tmp_path):
    name = class_name((1.0, 1.0, 1.0), "near", "free", 0.0, "A")
    write_class(name, 3, 2, str(tmp_path))
    d, out = tmp_path / name, tmp_path / "runs.csv"
    # a CSV whose last line a kill cut off: the line is dropped, the header kept
    out.write_text(",".join(ROW) + "\n" + f"{name},p00.yaml,PR")
    res = _bench(d, "--planners", "PRM", "--problems", 1, "--time", 5, "--csv", out)
    assert res.returncode == 0, res.stderr
    (first,) = _rows(out)
    assert (first["class"], first["problem"], first["planner"]) == (name, "p00.yaml", "PRM")
    assert first["clock"] == "cpu" and first["time_s"] == first["cpu_s"]
    assert first["solved"] == "True" and float(first["cpu_s"]) <= 5.0 and not first["error"]
    # the rest in two processes; PRM on p00 is not run again
    res = _bench(d, "--planners", "PRM,RRTConnect", "--time", 5, "--csv", out, "--processes", 2)
    assert res.returncode == 0, res.stderr
    assert "3 runs to do (1 already in" in res.stderr
    rows = _rows(out)
    assert rows[0] == first
    assert sorted((r["problem"], r["planner"]) for r in rows) == [
        ("p00.yaml", "PRM"), ("p00.yaml", "RRTConnect"), ("p01.yaml", "PRM"),
        ("p01.yaml", "RRTConnect")]
    res = _bench(d, "--planners", "PRM,RRTConnect", "--time", 5, "--csv", out)
    assert res.returncode == 0 and "0 runs to do (4 already in" in res.stderr
    assert len(_rows(out)) == 4
    res = _bench("--table", out, "--time", 5)
    assert res.returncode == 0 and f"| {name} | 2 |" in res.stdout, res.stdout


def test_bench_classes_ctrl_c_keeps_the_finished_rows(tmp_path):
    """SIGINT during a run: the process ends at once (status 130), the CSV holds the header
    and no half row, and the same command runs the lost run again."""
    d = tmp_path / "c"
    d.mkdir()
    src = os.path.join(os.path.dirname(__file__), "..", "configs", "figure1.yaml")
    (d / "p00.yaml").write_text(open(src).read())
    out = tmp_path / "runs.csv"
    # PRMstar optimizes to its limit: a run of 60 s of CPU, interrupted after a second or two
    p = subprocess.Popen([sys.executable, SCRIPT, str(d), "--planners", "PRMstar", "--time",
                          "60", "--csv", str(out)], stderr=subprocess.PIPE, text=True)
    try:
        assert "1 runs to do" in p.stderr.readline()
        time.sleep(2.0)
        p.send_signal(signal.SIGINT)
        t0 = time.perf_counter()
        assert p.wait(timeout=30) == 130
        assert time.perf_counter() - t0 < 10
        assert "interrupted: 0 runs written" in p.stderr.read()
    finally:
        p.kill()
        p.stderr.close()
    assert out.read_bytes() == (",".join(ROW) + "\r\n").encode()
