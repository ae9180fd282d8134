"""Runs that must not hang, crash or lie (issue 11): the motion-check resolution bounded by what
the check can trust, time limits beyond what OMPL's clock holds, planner parameters that OMPL
would wrap or allocate without bound, an experiment whose settings leave nothing valid, and an
experiment stopped with SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from rodplan.errors import InvalidInputError, ProblemError
from rodplan.planning import plan
from rodplan.planning.registry import check_params
from rodplan.planning.solve import MAX_SEGMENT_POINTS, check_resolution
from rodplan.planning.validity import Checker, default_resolution
from rodplan.problem import load_problem

ROOT = os.path.join(os.path.dirname(__file__), "..")
CONFIGS = os.path.join(ROOT, "configs")
RODPLAN = [sys.executable, "-c", "import sys; from rodplan.cli import main; sys.exit(main())"]


@pytest.fixture(scope="module")
def far():
    return load_problem(os.path.join(CONFIGS, "far.yaml"))


@pytest.fixture(scope="module")
def figure1():
    return load_problem(os.path.join(CONFIGS, "figure1.yaml"))


def test_coarse_checks_pass_far_yaml_s_invalid_line(far):
    """Why the bound: at resolution 30 the straight line from far.yaml's start to its goal
    passes, but it is not valid (its own comment says so): checked at 0.05 it fails."""
    coarse = Checker(far.freeconf, 30.0)
    assert coarse.motion(far.start, far.goal, need_first=True)[0]
    dense = Checker(far.freeconf, 0.05)
    P = dense.segment(far.start, far.goal)
    ok, _ = far.freeconf.check_batch(P)
    assert (~ok).sum() > 100  # the probe found 267 of 1956
    assert not dense.motion(far.start, far.goal, need_first=True)[0]


@pytest.mark.parametrize("res", [30.0, 100.0, 1.0, 0.51, 1e-9, 1e-300, float("inf"),
                                 float("nan"), 0.0, -1.0])
def test_resolution_outside_what_the_check_can_trust_is_bad_input(far, res):
    """Before the fix 30 and 100 gave far.yaml "solved exactly" along an invalid line, 1e-9 tried
    to allocate 157 GiB, and values at or above the box's extent an OMPL RuntimeError."""
    with pytest.raises(InvalidInputError, match=r"`resolution`: must be a number in \["):
        plan(far, resolution=res, time_limit=1.0, seed=1)


def test_resolution_bounds_are_the_validated_ones(far):
    trusted = default_resolution(far.rod)
    assert trusted == 0.5  # scripts/bench_resolution.py: no miss at 0.5, 1 % at 1.0
    diagonal = float(np.linalg.norm(2 * far.half_widths))
    assert check_resolution(far, trusted) == trusted
    finest = diagonal / MAX_SEGMENT_POINTS
    assert check_resolution(far, finest * 1.000001) == pytest.approx(finest)
    assert check_resolution(far, None) == trusted


def test_cli_resolution_is_checked_before_planning(tmp_path, capsys):
    from rodplan.cli import main

    t0 = time.perf_counter()
    assert main(["plan", os.path.join(CONFIGS, "far.yaml"), "--resolution", "30", "--out",
                 str(tmp_path / "o"), "--time", "60"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rodplan: --resolution: must be")
    assert time.perf_counter() - t0 < 30 and not (tmp_path / "o").exists()


@pytest.mark.parametrize("limit", [1e10, 1e300])
def test_huge_time_limits_plan_as_long_as_needed(figure1, limit):
    """Before the fix from about 9e9 s the deadline overflowed: "not solved" in 0.01 s."""
    r = plan(figure1, planner="RRTConnect", time_limit=limit, seed=1, simplify_time=1.0)
    assert r.exact and r.time_s < 60


@pytest.mark.parametrize("value, ok", [(-5, False), (10**9, False), (10**400, False),
                                       (1001, False), ("-1", False), (2.5, False),
                                       (True, False), (10, True), (1000, True), ("12", True)])
def test_integer_planner_parameters_within_ompl_s_range(value, ok):
    """Before the fix -5 wrapped to 4294967291 and 1e9 raised MemoryError (PRM reserves that many
    neighbours), and 400 digits raised IndexError (std::stoul)."""
    if ok:
        check_params("PRM", {"max_nearest_neighbors": value})
    else:
        with pytest.raises(InvalidInputError, match=r"must be an integer in \[0, 1000\]"):
            check_params("PRM", {"max_nearest_neighbors": value})


@pytest.mark.parametrize("planner, key, value", [("AITstar", "samples_per_batch", 10**9),
                                                 ("RRTXstatic", "rejection_variant", 4),
                                                 ("SORRTstar", "ordering_batch_size", 10**9)])
def test_other_integer_parameters_that_crashed_or_hung(planner, key, value):
    """Measured with OMPL 1.7.0 at 1e9: AITstar's samples_per_batch MemoryError, SORRTstar's
    ordering_batch_size a hang; RRTXstatic's rejection_variant 4 a RuntimeError."""
    with pytest.raises(InvalidInputError, match=rf"'{key}' of planner {planner}: must be an"):
        check_params(planner, {key: value})


def test_planner_parameter_in_a_problem_file_names_the_key(tmp_path):
    text = open(os.path.join(CONFIGS, "figure1.yaml")).read().replace(
        "params: {}", "params: {max_nearest_neighbors: -5}")
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(ProblemError, match=r"^planner.params: parameter 'max_nearest"):
        load_problem(f)


def test_experiment_without_valid_samples_stops_with_a_message(tmp_path, capsys):
    """Before the fix the sampling loop had no bound: `--radius 10` hung without a message."""
    from rodplan.cli import main

    t0 = time.perf_counter()
    code = main(["experiment", "connection", "--pairs", "2", "--processes", "1", "--quiet",
                 "--out", str(tmp_path / "c"), "--radius", "10"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert err[0].startswith("rodplan: no valid sample in 102400 draws")
    assert time.perf_counter() - t0 < 120 and not (tmp_path / "c").exists()


def test_sampling_without_valid_samples_stops():
    """`--stiffness 1e-12,1e-12,1e-12`: every shape of the box winds up (unstable)."""
    from rodplan.experiments import SAMPLE_MAX_EMPTY, Box, make_freeconf, sample_valid
    from rodplan.mechanics import Rod

    fc = make_freeconf(Rod((1e-12, 1e-12, 1e-12), 0.0))
    with pytest.raises(InvalidInputError, match=f"no valid sample in {SAMPLE_MAX_EMPTY * 16} "
                                                r"draws .*\(stiffness 1e-12,1e-12,1e-12"):
        sample_valid(fc, Box(), 2, np.random.default_rng(0), batch=16)


@pytest.mark.slow
def test_sigterm_stops_an_experiment_without_tracebacks(tmp_path):
    """Before the fix the workers printed about 70 lines of BrokenPipe tracebacks."""
    out = tmp_path / "c"
    p = subprocess.Popen([*RODPLAN, "experiment", "connection", "--pairs", "400",
                          "--processes", "2", "--radius", "0", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen = b""
    t0 = time.perf_counter()
    while b"pairs" not in seen and time.perf_counter() - t0 < 300:  # the first progress line
        seen += os.read(p.stderr.fileno(), 200)
    assert b"pairs" in seen, seen
    p.send_signal(signal.SIGTERM)
    _, rest = p.communicate(timeout=120)
    err = (seen + rest).decode(errors="replace")
    assert p.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err and err.rstrip().endswith("rodplan: terminated")
    assert not out.exists() and os.listdir(tmp_path) == []
