"""The connection experiment of the paper's Fig. 7: ``rodplan experiment
connection`` and :mod:`rodplan.experiments`.

A small run (20 pairs: two chunks, so two processes both work) is checked for
reproducibility (twice in this process, and through the CLI with two worker processes), for
its files, and against independent computations: the distance in B from b^-1 b' of
``Rod.equilibrium`` tips, the distance in U from ``Equilibrium.strain`` on a fine grid, and
the A-connection verdict from a ten times denser check of the straight line (Theorem 7 at a
tighter tolerance, self-collision on centre lines from ``Rod.shapes``).
"""

from __future__ import annotations

import contextlib
import csv
import io
import os

import numpy as np
import pytest
from conftest import rodplan_cli

from rodplan import Rod
from rodplan.collision import RodCollision
from rodplan.experiments import (
    CHUNK,
    CSV_HEADER,
    Box,
    chunk_rng,
    claim_check,
    make_freeconf,
    read_csv,
    run_connection,
    sample_valid,
    wilson_interval,
)

PAIRS = CHUNK + 4
SEED = 3
RADIUS = 0.01


@pytest.fixture(scope="module")
def run():
    return run_connection(PAIRS, SEED, radius=RADIUS, processes=1, progress=False)


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("connection")
    r = rodplan_cli("experiment", "connection", "--pairs", PAIRS, "--seed", SEED, "--radius",
                RADIUS, "--processes", 2, "--out", out)
    return r, out


def test_same_seed_same_rows(run):
    again = run_connection(PAIRS, SEED, radius=RADIUS, processes=1, progress=False)
    assert np.array_equal(run.rows, again.rows)
    assert run.rows.shape == (PAIRS, 17)


def test_cli_with_two_processes_writes_the_same_rows(run, cli_run):
    r, out = cli_run
    assert r.returncode == 0, r.stderr
    rows = read_csv(os.path.join(out, "connection.csv"))
    # the CSV holds floats by repr: exactly the numbers of the in-process run
    assert np.array_equal(rows, run.rows)
    assert "2 processes" in r.stdout
    assert f"{PAIRS} pairs" in r.stdout and "claim" in r.stdout


def test_csv_and_png(cli_run):
    r, out = cli_run
    with open(os.path.join(out, "connection.csv"), newline="") as f:
        lines = list(csv.reader(f))
    assert lines[0] == CSV_HEADER
    assert len(lines) == PAIRS + 1 and all(len(x) == 17 for x in lines)
    data = np.array(lines[1:], dtype=float)
    assert set(np.unique(data[:, 15:])) <= {0.0, 1.0}
    assert all(x[15] in ("0", "1") and x[16] in ("0", "1") for x in lines[1:])
    assert np.allclose(data[:, 12], np.linalg.norm(data[:, 6:12] - data[:, :6], axis=1))
    png = os.path.join(out, "connection.png")
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert sorted(os.listdir(out)) == [".rodplan.json", "connection.csv", "connection.png"]


def test_samples_are_valid_and_inside_the_box(run):
    rod = Rod((1, 1, 1), RADIUS)
    A = run.rows[:, :12].reshape(-1, 6)
    assert np.all(np.abs(A) <= Box().high)
    for a in A:
        assert rod.equilibrium(a, n=2).stable  # the full count at the accurate tolerance


def test_pairs_come_from_the_chunk_streams(run):
    # pair k is drawn from the stream of chunk k // CHUNK: chunk 1's first sample is row CHUNK
    rod = Rod((1, 1, 1), RADIUS)
    S = sample_valid(make_freeconf(rod), Box(), 2, chunk_rng(SEED, 1))
    assert np.array_equal(run.rows[CHUNK, :6], S[0])
    assert np.array_equal(run.rows[CHUNK, 6:12], S[1])


def _rotation_angle(R):
    return float(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)))


def test_distances_against_independent_computations(run):
    from scipy.integrate import trapezoid

    rod = Rod((1, 1, 1), RADIUS)
    n = 4001
    for row in run.rows[:3]:
        a, b = row[:6], row[6:12]
        ea, eb = rod.equilibrium(a, n=n), rod.equilibrium(b, n=n)
        D = np.linalg.inv(ea.tip) @ eb.tip  # b^-1 b'
        theta = _rotation_angle(D[:3, :3])
        v = D[:3, 3]
        assert row[12] == pytest.approx(np.linalg.norm(b - a), rel=1e-12)
        assert row[13] == pytest.approx(np.sqrt(theta**2 + v @ v), rel=1e-7, abs=1e-9)
        du = eb.strain - ea.strain
        d_u = 0.5 * trapezoid(np.sum(du * du, axis=1), ea.s)
        assert row[14] == pytest.approx(d_u, rel=1e-6)


def test_a_connected_agrees_with_a_dense_check(run):
    rod = Rod((1, 1, 1), RADIUS)
    coll = RodCollision(RADIUS, 1.0, [], np.eye(4))
    nodes = 81
    for row in run.rows:
        a, b = row[:6], row[6:12]
        m = int(np.ceil(np.linalg.norm(b - a) / 0.05)) + 1
        line = a + np.linspace(0, 1, m)[:, None] * (b - a)
        stable, _ = rod.stability(line, rtol=1e-6)
        ok = bool(np.all(stable))
        if ok:
            _, _, _, pos = rod.shapes(line, nodes, rtol=1e-6)
            ok = not np.any(coll.collides_batch(pos))
        assert ok == bool(row[15]), f"pair {row[:12].tolist()}"


@pytest.mark.parametrize("args, option", [
    (["--pairs", "0"], "--pairs"),
    (["--pairs", "many"], "--pairs"),
    (["--stiffness", "1,1"], "--stiffness"),
    (["--stiffness", "1,-1,1"], "--stiffness"),
    (["--stiffness", "1,x,1"], "--stiffness"),
    (["--radius", "-0.1"], "--radius"),
    (["--seed", "-1"], "--seed"),
])
def test_bad_options_exit_2_with_one_line(args, option, tmp_path):
    import contextlib
    import io

    from rodplan.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = main(["experiment", "connection", *args, "--out", str(tmp_path / "x")])
    assert status == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and option in lines[0]
    assert not (tmp_path / "x").exists()


def test_out_that_is_a_file_exits_2(tmp_path):
    from rodplan.cli import main

    f = tmp_path / "file"
    f.write_text("x")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["experiment", "connection", "--pairs", "1", "--out", str(f)]) == 2
    assert "--out" in err.getvalue() and f.read_text() == "x"


def test_claim_check_finds_a_bin_where_b_beats_a():
    rng = np.random.default_rng(0)
    n = 2400
    rows = np.zeros((n, 17))
    rows[:, 12:15] = rng.uniform(0, 1, (n, 3))
    rows[:, 15] = rng.uniform(size=n) < 0.6
    rows[:, 16] = rng.uniform(size=n) < 0.3
    assert claim_check(rows) == []
    far = rows[:, 12] > 0.9  # in the last tenth of the distance in A, B wins
    rows[far, 15] = 0
    rows[far, 16] = 1
    lines = claim_check(rows)
    assert lines and all(x.startswith("distance in A") for x in lines)


def test_wilson_interval_contains_the_fraction():
    lo, hi = wilson_interval(np.array([0, 3, 10]), np.array([10, 10, 10]))
    assert np.all(lo <= np.array([0, 0.3, 1.0]) + 1e-15)
    assert np.all(hi >= np.array([0, 0.3, 1.0]) - 1e-15)
    assert lo[0] == pytest.approx(0.0, abs=1e-15) and hi[2] == pytest.approx(1.0)
    # the textbook value for 3 of 10 at z = 1.96
    assert (lo[1], hi[1]) == pytest.approx((0.1078, 0.6032), abs=1e-4)
