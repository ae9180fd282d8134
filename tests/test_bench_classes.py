"""scripts/bench_classes.py: rows appended as runs finish, a rerun skips the runs already in
the CSV (and repairs a line cut off by a kill), worker processes, Ctrl-C."""

from __future__ import annotations

import csv
import importlib.util
import os
import signal
import subprocess
import sys
import time

import pytest

from rodplan.problem_classes import ROW, class_name, write_class

SCRIPT = os.path.join(os.path.dirname(__file__), "..", "scripts", "bench_classes.py")
NAME = class_name((1.0, 1.0, 1.0), "near", "free", 0.0, "A")


def _script():
    spec = importlib.util.spec_from_file_location("bench_classes", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def two_problems(tmp_path_factory):
    root = tmp_path_factory.mktemp("classes")
    write_class(NAME, 3, 2, str(root))
    return root / NAME


def test_bench_classes_resumes(two_problems, tmp_path, capsys):
    bench, d, out = _script(), str(two_problems), tmp_path / "runs.csv"
    # a CSV whose last line a kill cut off: the line is dropped, the header kept
    out.write_text(",".join(ROW) + "\n" + f"{NAME},p00.yaml,PR")
    assert bench.main([d, "--planners", "PRM", "--problems", "1", "--time", "5",
                       "--csv", str(out)]) == 0
    (first,) = _rows(out)
    assert (first["class"], first["problem"], first["planner"]) == (NAME, "p00.yaml", "PRM")
    assert first["clock"] == "cpu" and first["time_s"] == first["cpu_s"]
    assert first["solved"] == "True" and float(first["cpu_s"]) <= 5.0 and not first["error"]
    # PRM on p00 is not run again
    assert bench.main([d, "--planners", "PRM,LazyPRM", "--problems", "1", "--time", "5",
                       "--csv", str(out), "--clock", "wall"]) == 0
    assert "1 runs to do (1 already in" in capsys.readouterr().err
    rows = _rows(out)
    assert rows[0] == first and [(r["planner"], r["clock"]) for r in rows] == [
        ("PRM", "cpu"), ("LazyPRM", "wall")]
    assert bench.main([d, "--planners", "PRM,LazyPRM", "--problems", "1", "--csv",
                       str(out)]) == 0
    assert "0 runs to do (2 already in" in capsys.readouterr().err and len(_rows(out)) == 2
    assert bench.main(["--table", str(out), "--time", "5"]) == 0
    assert f"| {NAME} | 1 |" in capsys.readouterr().out
    # a CSV of other columns is refused, in one line
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(SystemExit) as e:
        bench.main([d, "--csv", str(other)])
    assert e.value.code == 2 and "its columns a,b are not" in capsys.readouterr().err


def test_bench_classes_reruns_the_misses(two_problems, tmp_path, capsys):
    """--misses OLD.csv: only the runs OLD.csv left unsolved (here one of three rows)."""
    bench, d = _script(), str(two_problems)
    old = tmp_path / "old.csv"
    with open(old, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(ROW)
        for p, planner, solved in (("p00.yaml", "PRM", "True"), ("p01.yaml", "PRM", "False"),
                                   ("p00.yaml", "LazyPRM", "True")):
            row = {k: "" for k in ROW} | {"class": NAME, "problem": p, "planner": planner,
                                          "solved": solved}
            w.writerow([row[k] for k in ROW])
    out = tmp_path / "again.csv"
    assert bench.main([d, "--planners", "PRM,LazyPRM", "--time", "5", "--misses", str(old),
                       "--csv", str(out)]) == 0
    assert "1 runs to do (0 already in" in capsys.readouterr().err
    assert [(r["problem"], r["planner"]) for r in _rows(out)] == [("p01.yaml", "PRM")]
    with pytest.raises(SystemExit) as e:
        bench.main([d, "--misses", str(tmp_path / "none.csv"), "--csv", str(out)])
    assert e.value.code == 2 and "--misses" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_classes_in_processes(two_problems, tmp_path):
    out = tmp_path / "runs.csv"
    res = subprocess.run([sys.executable, SCRIPT, str(two_problems), "--planners",
                          "PRM,RRTConnect", "--time", "5", "--csv", str(out), "--processes", "2"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert sorted((r["problem"], r["planner"]) for r in _rows(out)) == [
        ("p00.yaml", "PRM"), ("p00.yaml", "RRTConnect"), ("p01.yaml", "PRM"),
        ("p01.yaml", "RRTConnect")]


@pytest.mark.slow
def test_bench_classes_ctrl_c_keeps_the_finished_rows(tmp_path):
    """SIGINT during a run: the process ends at once (status 130), the CSV holds the header
    and no half row."""
    d = tmp_path / "c"
    d.mkdir()
    src = os.path.join(os.path.dirname(__file__), "..", "configs", "figure1.yaml")
    with open(src) as f:
        (d / "p00.yaml").write_text(f.read())
    out = tmp_path / "runs.csv"
    # PRMstar optimizes to its limit: a run of 60 s of CPU, interrupted after 2 s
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


def test_write_class_skips_a_missing_number_and_keeps_files(tmp_path, monkeypatch):
    """write_class: a k without a problem is left out and the next k tried; files of the same
    seed are kept on a rerun, those of another seed made again."""
    from rodplan import problem_classes as pc

    made = []

    def fake(name, seed, k):
        made.append((seed, k))
        if k == 1:
            raise RuntimeError("none found")
        return {"k": k, "seed": seed}

    monkeypatch.setattr(pc, "make_problem", fake)
    paths, missed = pc.write_class(NAME, 3, 3, str(tmp_path))
    assert [os.path.basename(p) for p in paths] == ["p00.yaml", "p02.yaml", "p03.yaml"]
    assert missed == [1] and made == [(3, 0), (3, 1), (3, 2), (3, 3)]
    made.clear()
    assert pc.write_class(NAME, 3, 3, str(tmp_path)) == (paths, [1]) and made == [(3, 1)]
    made.clear()
    pc.write_class(NAME, 4, 1, str(tmp_path))
    assert made == [(4, 0)] and "--seed 4\n" in open(paths[0]).readline()
    monkeypatch.setattr(pc, "make_problem", lambda *a: (_ for _ in ()).throw(RuntimeError()))
    with pytest.raises(RuntimeError, match="0 problems found"):
        pc.write_class(NAME, 5, 2, str(tmp_path))


def test_shortfalls_names_every_class_below_the_goals():
    """The goal lines of a made-up summary, counted by hand: PRM 19 of 20 is below its 99 %,
    LazyPRM 19 of 20 meets 95 %, RRTConnect at 2.5 s is 25x PRM's 0.1 s."""
    from rodplan.problem_classes import shortfalls, summarize

    rows = []
    for k in range(20):
        rows.append({"class": "c", "problem": f"p{k:02d}", "planner": "PRM",
                     "solved": k != 3, "time_s": 0.1, "checks": 100})
        rows.append({"class": "c", "problem": f"p{k:02d}", "planner": "LazyPRM",
                     "solved": k != 5, "time_s": 0.2, "checks": 100})
        rows.append({"class": "c", "problem": f"p{k:02d}", "planner": "RRTConnect",
                     "solved": True, "time_s": 2.5, "checks": 100})
    lines = shortfalls(summarize(rows, 10.0))
    assert lines[0] == "PRM: 19 of 20 runs solved (95.0 %) over 1 classes"
    assert lines[1] == "LazyPRM: 19 of 20 runs solved (95.0 %) over 1 classes"
    assert lines[3:] == ["c PRM: 95 % of 20 (goal 99 %)",
                         "c RRTConnect: median 2.50 s, 25x the best (0.10 s)"]
