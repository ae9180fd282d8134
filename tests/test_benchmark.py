"""``rodplan benchmark`` and rodplan.planning.ompl_benchmark: OMPL's benchmark log, read back by an
independent reader of the format (tests/ompl_log_reader.py, the parsing rules of OMPL's
ompl_benchmark_statistics.py), the summary against the log, the files and bad input."""

from __future__ import annotations

import csv
import os
import statistics

import numpy as np
import pytest
import yaml
from conftest import rodplan_cli
from ompl_log_reader import read_log

from rodplan import benchmark_stats
from rodplan.cli import main
from rodplan.freeconf import FreeConf
from rodplan.planning.metric import chart_scale
from rodplan.planning.ompl_benchmark import benchmark, merge_logs
from rodplan.problem import load_problem

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
FIGURE1 = os.path.join(CONFIGS, "figure1.yaml")
PLANNERS = ["PRM", "RRTConnect"]
RUNS = 3
LIMIT = 2.0


@pytest.fixture(scope="module")
def figure1():
    return load_problem(FIGURE1)


@pytest.fixture(scope="module")
def result(figure1):
    return benchmark(figure1, PLANNERS, RUNS, time_limit=LIMIT, seed=4)


@pytest.fixture(scope="module")
def db(result):
    return read_log(result.log)


def _rows(db, sql, *args):
    return db.execute(sql, args).fetchall()


def test_log_loads_with_the_experiment(db, figure1):
    (exp,) = _rows(db, "SELECT name, timelimit, memorylimit, runcount, version, seed, "
                       "local_connection, rodplan_seed, resolution_a, simplify, problem "
                       "FROM experiments")
    assert exp == ("figure1", LIMIT, 4096.0, RUNS, "OMPL 1.7.0", "5", "A", 4, 0.5, 1, FIGURE1)
    names = [n for (n,) in _rows(db, "SELECT name FROM plannerConfigs ORDER BY id")]
    assert names == [f"geometric_{p}" for p in PLANNERS]
    enums = dict(_rows(db, "SELECT value, description FROM enums WHERE name = 'status'"))
    assert enums[6] == "Exact solution" and enums[4] == "Timeout"


def test_runs_have_sane_values(db, figure1):
    straight = float(np.linalg.norm(figure1.goal - figure1.start))
    # OMPL's own lengths are in the planner's coordinates y = w a (planning/metric.py), with
    # w >= 1 in every coordinate: |dy| lies between |da| and max(w) |da|
    w = chart_scale(figure1.rod, figure1.moment_max, figure1.force_max)
    assert w.min() == 1.0
    straight_y = float(np.linalg.norm((figure1.goal - figure1.start) * w))
    counts = _rows(db, "SELECT plannerid, count(*) FROM runs GROUP BY plannerid ORDER BY 1")
    assert [c for _, c in counts] == [RUNS] * len(PLANNERS)
    runs = _rows(db, "SELECT solved, status, time, state_checks, state_checks_per_second, "
                     "motion_checks, path_length_in_A, solution_length, "
                     "simplified_solution_length, correct_solution, valid_segment_fraction "
                     "FROM runs")
    assert sum(r[0] for r in runs) >= len(runs) - 1  # figure1 is one straight line in A
    for (solved, status, t, checks, rate, motions, length, raw, simple, correct,
         fraction) in runs:
        assert solved in (0, 1) and (status == 6) == (solved == 1)
        assert t > 0 and checks > 0 and motions > 0 and 0 <= fraction <= 1
        assert rate == pytest.approx(checks / t, rel=1e-12)
        if solved:
            assert correct == 1
            # no path from start to goal is shorter than the straight line (OMPL prints 6 digits)
            assert length >= straight * (1 - 1e-12)
            assert raw >= straight_y * (1 - 1e-5) and simple <= raw * (1 + 1e-5)
            # A: the vertices' distances, in the chart (length) and in y (simple)
            assert length * (1 - 1e-5) <= simple <= w.max() * length * (1 + 1e-5)


def test_summary_agrees_with_the_log(result, db):
    rows = benchmark_stats.summarize(result)
    assert [r["planner"] for r in rows] == PLANNERS
    for k, row in enumerate(rows, start=1):
        runs = _rows(db, "SELECT solved, time, path_length_in_A, state_checks FROM runs "
                         "WHERE plannerid = ? ORDER BY id", k)
        assert row["runs"] == len(runs) == RUNS
        assert row["solved"] == sum(r[0] for r in runs)
        assert row["solved_fraction"] == pytest.approx(row["solved"] / RUNS)
        assert row["time_median_s"] == pytest.approx(statistics.median(r[1] for r in runs))
        assert row["time_mean_s"] == pytest.approx(statistics.mean(r[1] for r in runs))
        lengths = [r[2] for r in runs if r[0]]
        if lengths:
            assert row["path_length_a_median"] == pytest.approx(statistics.median(lengths))
        assert row["state_checks_per_s"] == pytest.approx(
            sum(r[3] for r in runs) / sum(r[1] for r in runs))


def test_merged_logs_read_as_one_experiment(result):
    twice = merge_logs([result.log, result.log])
    db = read_log(twice)
    (total,) = _rows(db, "SELECT totaltime FROM experiments")[0]
    (one,) = _rows(read_log(result.log), "SELECT totaltime FROM experiments")[0]
    assert total == pytest.approx(2 * one, rel=1e-5)
    # the same planner settings are one planner configuration with twice the runs
    assert len(_rows(db, "SELECT id FROM plannerConfigs")) == len(PLANNERS)
    assert _rows(db, "SELECT count(*) FROM runs")[0][0] == 2 * RUNS * len(PLANNERS)


def test_progress_on_stderr_for_runs_longer_than_a_second(tmp_path):
    """RRTstar optimises until its time limit, so this run lasts more than a second."""
    res = rodplan_cli("benchmark", FIGURE1, "--planners", "RRTstar", "--runs", "1", "--time",
                      "1.3", "--seed", "3", "--out", tmp_path / "bench")
    assert res.returncode == 0, res.stderr[-2000:]
    assert "rodplan: benchmark: " in res.stderr


def test_command_writes_the_log_summary_and_plot(tmp_path):
    out = tmp_path / "bench"
    res = rodplan_cli("benchmark", FIGURE1, "--planners", "LazyPRM,RRTConnect", "--runs", "2",
                      "--time", "1", "--seed", "3", "--out", out)
    assert res.returncode == 0, res.stderr[-2000:]  # and no crash at exit
    assert sorted(os.listdir(out)) == [".rodplan.json", "benchmark.log", "benchmark.png",
                                       "summary.csv"]
    assert (out / "benchmark.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(out / "summary.csv") as fh:
        table = list(csv.DictReader(fh))
    assert list(table[0]) == list(benchmark_stats.COLUMNS)
    assert [r["planner"] for r in table] == ["LazyPRM", "RRTConnect"]
    assert all(r["runs"] == "2" for r in table)
    db = read_log((out / "benchmark.log").read_text())
    assert _rows(db, "SELECT count(*) FROM runs")[0][0] == 4
    assert "LazyPRM" in res.stdout and "RRTConnect" in res.stdout


def _variant(tmp_path, **top):
    d = yaml.safe_load(open(FIGURE1))
    d.update(top)
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(d))
    return str(f)


@pytest.mark.parametrize("argv, start", [
    (["--planners", "PRM,NoSuchPlanner"], "rodplan: --planners: unknown planner 'NoSuchPlanner'"),
    (["--planners", "PRM,PRM"], "rodplan: --planners: planner PRM is named twice"),
    (["--planners", ""], "rodplan: --planners: expected names separated by commas"),
    (["--runs", "0"], "rodplan: --runs: must be an integer >= 1, got '0'"),
    (["--runs", "many"], "rodplan: --runs: must be an integer >= 1, got 'many'"),
])
def test_bad_arguments_exit_2_one_line(tmp_path, capsys, argv, start):
    out = tmp_path / "o"
    assert main(["benchmark", FIGURE1, *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(start) and err.count("\n") == 1, err
    assert not out.exists()


def test_bad_problem_exit_2_one_line(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["benchmark", str(tmp_path / "missing.yaml"), "--out", str(out)]) == 2
    assert "cannot read the problem file" in capsys.readouterr().err
    bad = _variant(tmp_path, rod={"stiffness": [1, -1, 1], "radius": 0.01})
    assert main(["benchmark", bad, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == "rodplan: rod.stiffness: must be three finite numbers > 0, got [1, -1, 1]\n"
    d = yaml.safe_load(open(FIGURE1))
    via = _variant(tmp_path, via=[d["start"]])
    assert main(["benchmark", via, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "via" in err and err.count("\n") == 1
    assert not out.exists()


class _Boom(RuntimeError):
    pass


def test_exception_in_callback_is_raised(figure1, monkeypatch):
    from rodplan.planning.validity import SAMPLE_BATCH

    original = FreeConf.check_batch
    seen = []

    def flaky(self, A, screen=True):
        if len(A) == SAMPLE_BATCH:  # PRM's valid-state sampler, inside its first run
            seen.append(len(A))
            raise _Boom("raised inside a validity callback")
        return original(self, A, screen)

    monkeypatch.setattr(FreeConf, "check_batch", flaky)
    with pytest.raises(_Boom, match="inside a validity callback"):
        benchmark(figure1, ["PRM", "RRTConnect"], 3, time_limit=0.5, seed=1)
    assert len(seen) == 1  # later checks answer False at once; the next run is not started


@pytest.mark.parametrize("kw, message", [
    ({"seed": 2**32 - 1}, "`seed`: must be an integer in [0, 4294967294], got 4294967295"),
    ({"seed": -1}, "`seed`: must be an integer in [0, 4294967294], got -1"),
    ({"runs": 0}, "`runs`: must be an integer >= 1, got 0"),
    ({"time_limit": 0.0}, "`time_limit`: must be a finite number > 0, got 0.0"),
    ({"resolution": float("nan")}, "`resolution`: must be a number in [0.00347, 0.5] (coarser "
     "checks miss invalid stretches of straight lines; finer ones test more than 100000 points "
     "per segment), got nan"),
])
def test_benchmark_checks_its_arguments_before_running(figure1, kw, message):
    from rodplan.errors import InvalidInputError

    args = {"runs": 1, **kw}
    with pytest.raises(InvalidInputError) as e:
        benchmark(figure1, ["PRM"], args.pop("runs"), **args)
    assert str(e.value) == message


def test_benchmark_of_a_class_directory(tmp_path, capsys):
    """``rodplan benchmark DIR`` on a class of scripts/make_planning_classes.py: one run per
    planner and problem, the table and DIR/runs.csv; options it has no use for are bad input."""
    from rodplan.problem_classes import class_name, write_class

    name = class_name((1.0, 1.0, 1.0), "near", "free", 0.0, "A")
    (path,), _ = write_class(name, 3, 1, str(tmp_path))
    out = tmp_path / "o"
    assert main(["benchmark", os.path.dirname(path), "--planners", "LazyPRM,RRTConnect",
                 "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert [(r["class"], r["problem"], r["planner"]) for r in rows] == [
        (name, "p00.yaml", "LazyPRM"), (name, "p00.yaml", "RRTConnect")]
    assert all(r["solved"] == "True" for r in rows)  # a near pair without obstacles
    assert f"| {name} | 1 |" in capsys.readouterr().out
    for argv in (["--runs", "2"], ["--processes", "2"], ["--resume"]):
        assert main(["benchmark", os.path.dirname(path), *argv, "--out",
                     str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"rodplan: {argv[0]}: not used with a directory") and \
            err.count("\n") == 1
        assert not os.path.exists(tmp_path / "x")
