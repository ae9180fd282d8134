"""``rodplan plan`` and ``rodplan check`` end to end, in fresh processes.

The outputs are checked independently of the planner: every state is stable by
``Rod.equilibrium`` (Theorem 7 with the full count at the accurate tolerance) and free of
self-collision and obstacles by the brute-force distances of ``tests/collision_reference.py``
(golden-section search, no FCL, no numba) on a finer centre line; gripper poses equal
``base_pose @ rod.tip(a)``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys

import collision_reference as reference
import numpy as np
import pytest
import yaml
from conftest import read_path_csv, rodplan_cli

from rodplan.cli import main
from rodplan.problem import load_problem

ROOT = os.path.join(os.path.dirname(__file__), "..")
CONFIGS = os.path.join(ROOT, "configs")
NODES = 61  # centre-line nodes of the independent collision check (FREECONF uses 17+)


def _read_outputs(out):
    header, data = read_path_csv(out)
    tum = np.array([line.split() for line in open(os.path.join(out, "gripper.tum"))
                    if not line.startswith("#")], dtype=float)
    summary = json.load(open(os.path.join(out, "summary.json")))
    shapes = np.load(os.path.join(out, "shapes.npz"))
    return header, data, tum, summary, shapes


def _pose(row):
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(row[4:8]).as_matrix()
    T[:3, 3] = row[1:4]
    return T


def _independently_valid(problem, a) -> bool:
    rod = problem.rod
    eq = rod.equilibrium(a, n=NODES)
    if not eq.stable:
        return False
    r = rod.radius
    P = eq.positions
    if r > 0:
        ds = rod.length / (NODES - 1)
        gap = math.ceil(math.pi * r / ds) + 1
        d, _, _ = reference.self_distance(P, gap)
        if d <= 2 * r:
            return False
    return all(reference.obstacle_segment_distances(P, ob, problem.base_pose).min() > r
               for ob in problem.obstacles)


@pytest.mark.parametrize("config, planner", [
    ("figure1", "PRM"), ("far", "LazyPRM"),
    pytest.param("obstacles", "PRM", marks=pytest.mark.slow)])
def test_plan_end_to_end(tmp_path, config, planner):
    path = os.path.join(CONFIGS, f"{config}.yaml")
    out = tmp_path / "out"
    res = rodplan_cli("plan", path, "--planner", planner, "--time", 10, "--seed", 4, "--out", out)
    assert res.returncode == 0, res.stderr
    assert "solved exactly" in res.stdout
    problem = load_problem(path)
    header, data, tum, summary, shapes = _read_outputs(out)

    assert header == ["s", "waypoint", "a1", "a2", "a3", "a4", "a5", "a6"]
    A = data[:, 2:]
    assert np.array_equal(A[0], problem.start) and np.array_equal(A[-1], problem.goal)
    assert data[0, 0] == 0.0 and data[-1, 0] == 1.0 and np.all(np.diff(data[:, 0]) >= 0)
    assert set(data[:, 1]) <= {0.0, 1.0} and data[0, 1] == data[-1, 1] == 1.0
    steps = np.linalg.norm(np.diff(A, axis=0), axis=1)
    assert steps.max() <= summary["resolution_a"] * (1 + 1e-12)
    assert np.allclose(np.cumsum(np.r_[0, steps]) / steps.sum(), data[:, 0], atol=1e-12)

    for key in ("solved", "exact", "planner", "time_s", "seed", "waypoints", "states",
                "path_length_a"):
        assert key in summary
    assert summary["solved"] and summary["exact"] and summary["planner"] == planner
    assert summary["seed"] == 4 and summary["states"] == len(A)
    assert summary["waypoints"] == int(data[:, 1].sum())
    assert summary["path_length_a"] == pytest.approx(steps.sum())

    assert len(tum) == len(A) and np.array_equal(tum[:, 0], data[:, 0])
    tips = problem.rod.tip(A)
    for row, tip in zip(tum, tips, strict=True):
        assert np.allclose(_pose(row), problem.base_pose @ tip, atol=1e-9)
    q = tum[:, 4:8]
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0) and np.all(np.sum(q[1:] * q[:-1], 1) > 0)

    P = shapes["positions"]
    assert P.shape[0] == len(A) and P.shape[2] == 3
    assert np.allclose(P[:, 0], problem.base_pose[:3, 3], atol=1e-12)
    assert np.allclose(P[:, -1], tum[:, 1:4], atol=1e-4)

    bad = [i for i, a in enumerate(A) if not _independently_valid(problem, a)]
    assert not bad, f"states {bad[:5]} of {len(A)} fail the independent check"


def test_figure1_is_one_straight_line(tmp_path):
    out = tmp_path / "f1"
    res = rodplan_cli("plan", os.path.join(CONFIGS, "figure1.yaml"), "--seed", 1, "--out", out)
    assert res.returncode == 0, res.stderr
    _, data, tum, summary, _ = _read_outputs(out)
    assert summary["waypoints"] == 2  # start and goal: one straight line in the chart
    # the gripper starts and ends at the same pose (the paper's Fig. 1)
    assert np.allclose(_pose(tum[0]), _pose(tum[-1]), atol=1e-8)
    assert np.max(np.abs(tum[:, 1:4] - tum[0, 1:4])) > 1e-3  # ... and moves in between


def test_not_solved_exit_1_writes_summary_only(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "path.csv").write_text("stale\n")
    res = rodplan_cli("plan", os.path.join(CONFIGS, "far.yaml"), "--time", 1e-9, "--out", out)
    assert res.returncode == 1, res.stderr
    assert "not solved" in res.stdout
    summary = json.load(open(out / "summary.json"))
    assert summary["solved"] is False and summary["states"] == 0
    # a path.csv rodplan did not write is kept (tests/test_outputs.py: rodplan's own goes)
    assert sorted(os.listdir(out)) == [".rodplan.json", "path.csv", "summary.json"]
    assert (out / "path.csv").read_text() == "stale\n"


BASE = yaml.safe_load(open(os.path.join(CONFIGS, "figure1.yaml")))


def _variant(**top):
    d = yaml.safe_load(yaml.safe_dump(BASE))
    for k, v in top.items():
        if "." in k:
            a, b = k.split(".")
            d[a][b] = v
        else:
            d[k] = v
    return d


BAD_INPUTS = [
    (_variant(colour="red"), "colour"),
    (_variant(**{"rod.stiffness": [1, 0, 1]}), "rod.stiffness"),
    (_variant(**{"rod.radius": -1}), "rod.radius"),
    (_variant(**{"sampling.force_max": "big"}), "sampling.force_max"),
    (_variant(start=[1, 2, 3]), "start"),
    (_variant(goal=[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]), "goal"),  # outside the chart
    (_variant(goal=[0.1, 0.2, 0.3, -100.0, 1.0, 1.0]), "goal"),  # unstable
    (_variant(**{"planner.name": "NoSuchPlanner"}), "planner.name"),
    (_variant(**{"planner.params": {"bogus": 1}}), "planner.params"),
    (_variant(**{"planner.time_limit": -1}), "planner.time_limit"),
    (_variant(local_connection="C"), "local_connection"),
    (_variant(seed="one"), "seed"),
    (_variant(obstacles=[{"type": "cone", "position": [0, 0, 0]}]), "obstacles[0].type"),
]


@pytest.mark.parametrize("data, key", BAD_INPUTS)
def test_bad_input_exit_2_one_line(tmp_path, capsys, data, key):
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(data))
    assert main(["plan", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"rodplan: {key}:"), lines[0]
    assert not (tmp_path / "o").exists()
    status = main(["check", str(f)])
    out, err = capsys.readouterr()
    if key == "goal" and len(data["goal"]) == 6:
        # a well-formed but invalid goal: check reports it (exit 1) instead of refusing
        assert status == 1 and out.splitlines()[1].startswith("goal: invalid: ")
    else:
        assert status == 2 and err.startswith(f"rodplan: {key}:")


def test_bad_input_in_a_fresh_process(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(_variant(**{"rod.stiffness": [1, -1, 1]})))
    res = rodplan_cli("plan", f, "--out", tmp_path / "o")
    assert res.returncode == 2
    assert res.stderr == ("rodplan: rod.stiffness: must be three finite numbers > 0, got "
                          "[1, -1, 1]\n")


def test_bad_command_line_exit_2(tmp_path, capsys):
    f = os.path.join(CONFIGS, "figure1.yaml")
    assert main(["plan", f, "--planner", "NoSuchPlanner", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rodplan: --planner: unknown planner") and err.count("\n") == 1
    for bad, what in ((["--time", "-3"], "a finite number > 0"),
                      (["--time", "inf"], "a finite number > 0"),
                      (["--seed", "x"], "an integer in [0, 4294967294]"),
                      (["--seed", "-1"], "an integer in [0, 4294967294]"),
                      (["--seed", "4294967295"], "an integer in [0, 4294967294]"),
                      (["--resolution", "0"], "a finite number > 0")):
        assert main(["plan", f, *bad, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err == f"rodplan: {bad[0]}: must be {what}, got {bad[1]!r}\n", err
    assert not (tmp_path / "o").exists()
    assert main(["plan", str(tmp_path / "missing.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_a_binary_problem_file_exits_2_with_one_line(tmp_path, capsys):
    f = tmp_path / "p.yaml"
    f.write_bytes(bytes(range(256)))  # not UTF-8 from byte 0x80 on
    for command in ("plan", "check", "benchmark"):
        out = ["--out", str(tmp_path / "o")] if command != "check" else []
        assert main([command, str(f), *out]) == 2
        assert capsys.readouterr().err == (
            f"rodplan: {f}: not a text file in UTF-8 (byte 0x80 at line 2, offset 128)\n")
    assert not (tmp_path / "o").exists()


def test_planners_name_shows_defaults_and_ranges(capsys):
    assert main(["planners", "RRTConnect"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("RRTConnect: 2 parameters")
    # OMPL's RRTConnect: intermediate_states off (choices 0,1); range 0 until setup, then 0.2
    # of the space's largest extent: the probe box [-1, 1]^6 has extent sqrt(6 * 2^2)
    assert lines[1].split() == ["intermediate_states", "=", "0", "(0,1)"]
    assert lines[2].split() == ["range", "=", "0", "->", f"{0.2 * 24 ** 0.5:g}", "at",
                                "setup*", "(0.:1.:10000.)"]
    assert lines[3].startswith("* OMPL chooses this value when the planner is set up")
    assert main(["planners", "PRM"]) == 0
    # PRM connects to 10 nearest neighbours (OMPL's magic::DEFAULT_NEAREST_NEIGHBORS)
    assert capsys.readouterr().out.splitlines()[1].split() == [
        "max_nearest_neighbors", "=", "0", "->", "10", "at", "setup*", "(8:1000)"]
    assert main(["planners", "NoSuchPlanner"]) == 2
    assert capsys.readouterr().err.startswith("rodplan: NAME: unknown planner 'NoSuchPlanner'")


def test_compiling_is_announced_once_when_the_cache_is_cold(monkeypatch, capsys):
    from rodplan import jit
    from rodplan.commands.common import announce_compiling

    assert jit.cache_is_cold() is False  # the suite has compiled and cached the kernels
    monkeypatch.setattr(jit, "cache_is_cold", lambda: True)
    announce_compiling(quiet=True)
    assert capsys.readouterr().err == ""
    announce_compiling(quiet=False)
    err = capsys.readouterr().err
    assert err.startswith("rodplan: compiling the numba kernels") and err.count("\n") == 1


def test_a_fresh_numba_cache_is_cold(tmp_path):
    code = "from rodplan.jit import cache_is_cold; print(cache_is_cold())"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, env=env)
    assert res.stdout == "True\n", res.stderr


def test_check_reports_validity_and_reason(tmp_path, capsys):
    res = rodplan_cli("check", os.path.join(CONFIGS, "obstacles.yaml"))
    assert res.returncode == 0 and res.stdout.splitlines() == ["start: valid", "goal: valid"]
    d = _variant(goal=[0.1, 0.2, 0.3, -100.0, 1.0, 1.0])
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(d))
    assert main(["check", str(f)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "start: valid"
    assert lines[1].startswith("goal: invalid: unstable at t = ")


def test_callback_error_is_an_error_not_a_crash(tmp_path):
    code = (
        "import sys\n"
        "from rodplan.freeconf import FreeConf\n"
        "from rodplan.errors import IntegrationError\n"
        "n = [0]\n"
        "orig = FreeConf.check_batch\n"
        "def flaky(self, A, screen=True):\n"
        "    n[0] += 1\n"
        "    if n[0] > 5: raise IntegrationError('integration failed (injected)')\n"
        "    return orig(self, A, screen)\n"
        "FreeConf.check_batch = flaky\n"
        "from rodplan.cli import main\n"
        f"sys.exit(main(['plan', {os.path.join(CONFIGS, 'far.yaml')!r}, '--out', "
        f"{str(tmp_path / 'o')!r}]))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 1, res.stderr  # not 134 / 139 / -11
    assert res.stderr.strip() == "rodplan: integration failed (injected)"
    assert not (tmp_path / "o").exists()


def test_progress_on_stderr_for_long_runs(capsys, tmp_path):
    # RRTstar optimizes until the time limit: a run of 2.5 s reports progress each second
    f = os.path.join(CONFIGS, "figure1.yaml")
    assert main(["plan", f, "--planner", "RRTstar", "--time", "2.5", "--seed", "1",
                 "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("rodplan: planning: ")]
    assert len(lines) >= 1 and "state checks" in lines[0]
    assert main(["plan", f, "--planner", "RRTstar", "--time", "2.5", "--seed", "1", "--quiet",
                 "--out", str(tmp_path / "o")]) == 0
    assert "planning:" not in capsys.readouterr().err


def test_outputs_written_whole_or_not_at_all(tmp_path, monkeypatch):
    from rodplan import export
    from rodplan.atomic import OutputError
    from rodplan.planning import plan

    problem = load_problem(os.path.join(CONFIGS, "figure1.yaml"))
    result = plan(problem, planner="RRTConnect", time_limit=2.0, seed=1)
    out = tmp_path / "o"
    export.write_result(out, result, problem)
    before = {n: (out / n).read_bytes() for n in os.listdir(out)}
    assert sorted(before) == [".rodplan.json", "gripper.tum", "path.csv", "shapes.npz",
                              "summary.json"]

    def broken(*args, **kwargs):
        raise OSError("disk full (injected)")

    monkeypatch.setattr(export.np, "savez_compressed", broken)
    result2 = dataclasses.replace(result, s=0.5 * result.s, seed=2)  # other contents
    with pytest.raises(OutputError, match="injected"):
        export.write_result(out, result2, problem)
    after = {n: (out / n).read_bytes() for n in os.listdir(out)}
    assert after == before  # old files untouched, no temporaries left


def _wait_for_library(pid: int, name: str, timeout: float = 60.0) -> None:
    """Until a shared library whose path contains ``name`` is mapped into process ``pid``."""
    import time

    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        with open(f"/proc/{pid}/maps") as fh:
            if name in fh.read():
                return
        time.sleep(0.005)
    raise AssertionError(f"{name} never loaded")


def test_ctrl_c_while_importing_is_one_line(tmp_path):
    """The console script's own imports load neither numba nor OMPL (the subcommands' imports
    run inside main's handlers), so a SIGINT while numba is being imported (its llvmlite
    library just mapped) ends in "rodplan: interrupted" and status 130, no traceback.
    (A process that CPython ends by re-raising SIGINT after printing the line has status
    -SIGINT here, 130 in a shell.)"""
    import signal

    probe = subprocess.run(
        [sys.executable, "-c", "import sys, rodplan, rodplan.cli; "
         "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'ompl')))"],
        capture_output=True, text=True, timeout=60)
    assert probe.returncode == 0 and probe.stdout.strip() == "[]", probe.stderr
    # SIGINT as a terminal's user has it: a runner that starts the suite in the background
    # (bash's "cmd &") hands its children SIGINT ignored, and Python then keeps it ignored
    p = subprocess.Popen([sys.executable, "-m", "rodplan", "plan",
                          os.path.join(CONFIGS, "far.yaml"), "--out", tmp_path / "out"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for_library(p.pid, "llvmlite")
    finally:
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
    assert p.returncode in (130, -signal.SIGINT), err
    assert err.strip() == "rodplan: interrupted", err
    assert not (tmp_path / "out").exists()
