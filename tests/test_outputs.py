"""Output sets whole or not at all, with real processes and real signals (issue 11).

A plan's four files change as one set, even when SIGTERM or SIGINT arrives in the middle of
writing them or at the swap; no temporary file or directory is left behind; files rodplan
did not write are never deleted; unwritable, full or missing output locations are one-line
errors; two experiments into one directory both succeed and leave one whole result; and
``rodplan show`` refuses damaged outputs with one line.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from rodplan import atomic, export
from rodplan.errors import InvalidInputError

ROOT = os.path.join(os.path.dirname(__file__), "..")
CONFIGS = os.path.join(ROOT, "configs")
FIGURE1 = os.path.join(CONFIGS, "figure1.yaml")
FAR = os.path.join(CONFIGS, "far.yaml")
RODPLAN = [sys.executable, "-c", "import sys; from rodplan.cli import main; sys.exit(main())"]


def rodplan(*args, **kw):
    return subprocess.run([*RODPLAN, *map(str, args)], capture_output=True, text=True,
                          timeout=600, **kw)


class Ran:
    def __init__(self, code, out, err):
        self.returncode, self.stdout, self.stderr = code, out, err


def run_main(capsys, *args) -> Ran:
    """The command in this process (no signals needed: cheaper than a fresh process)."""
    from rodplan.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return Ran(code, out, err)


def _digest(folder) -> dict[str, str]:
    return {n: hashlib.sha256(open(os.path.join(folder, n), "rb").read()).hexdigest()
            for n in sorted(os.listdir(folder)) if os.path.isfile(os.path.join(folder, n))}


def _is_whole_plan(folder) -> bool:
    """The four files are one set: same rows everywhere and as summary.json says, and the
    manifest's hashes are the files' own."""
    out = export.read_result(folder)
    manifest = atomic.read_manifest(folder)
    d = _digest(folder)
    return (len(out.s) == out.summary["states"]
            and all(d[n] == manifest[n] for n in export.OUTPUT_FILES))


def _sigint_default() -> None:
    """In the child: SIGINT as a terminal gives it (a runner started in the background
    ignores SIGINT, and the child would inherit that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _leftovers(parent) -> list[str]:
    found = []
    for dirpath, dirnames, filenames in os.walk(parent):
        found += [os.path.join(dirpath, n) for n in dirnames + filenames
                  if ".rodplan-" in n or n.endswith(".tmp") or ".tmp." in n]
    return found


@pytest.fixture(scope="module")
def old_set(tmp_path_factory):
    """A finished plan of figure1.yaml with seed 1 (the set a later run replaces)."""
    out = tmp_path_factory.mktemp("old") / "out"
    res = rodplan("plan", FIGURE1, "--seed", 1, "--time", 5, "--out", out, "--quiet")
    assert res.returncode == 0, res.stderr
    return out


def _copy_set(src, dst) -> None:
    os.makedirs(dst)
    for n in os.listdir(src):
        with open(os.path.join(src, n), "rb") as a, open(os.path.join(dst, n), "wb") as b:
            b.write(a.read())


# A real rodplan process, its SIGTERM handler installed by the CLI, that sends itself a real
# signal at a given moment of writing the set: after the first file, or inside the swap.
SIGNAL_AT = textwrap.dedent("""
    import os, signal, sys
    from rodplan import atomic, cli, export
    moment, sig = sys.argv[1], getattr(signal, sys.argv[2])
    orig_text, orig_swap = export._write_text, atomic._swap
    count = [0]
    def text(t):
        w = orig_text(t)
        def write(p):
            w(p)
            count[0] += 1
            if moment == "after-first-file" and count[0] == 1:
                os.kill(os.getpid(), sig)
        return write
    def swap(new, real):
        if moment == "in-swap":
            os.kill(os.getpid(), sig)
        return orig_swap(new, real)
    export._write_text, atomic._swap = text, swap
    sys.exit(cli.main(sys.argv[3:]))
""")


@pytest.mark.parametrize("sig, moment", [
    pytest.param("SIGTERM", "after-first-file", marks=pytest.mark.slow),
    ("SIGTERM", "in-swap"),
    pytest.param("SIGINT", "after-first-file", marks=pytest.mark.slow)])
def test_signal_while_writing_leaves_one_whole_set(tmp_path, old_set, sig, moment):
    """Before the fix a signal after the first rename left the new path.csv beside the old
    gripper.tum, shapes.npz and summary.json (6/6 SIGINT, 7/8 SIGTERM trials), and SIGTERM left
    hidden .NAME.*.tmp files."""
    out = tmp_path / "out"
    _copy_set(old_set, out)
    (out / "notes.txt").write_text("mine\n")
    before = _digest(out)
    res = subprocess.run([sys.executable, "-c", SIGNAL_AT, moment, sig, "plan", FIGURE1,
                          "--seed", "2", "--time", "5", "--out", str(out), "--quiet"],
                         capture_output=True, text=True, timeout=600,
                         preexec_fn=_sigint_default)
    code = {"SIGTERM": 128 + signal.SIGTERM, "SIGINT": 130}[sig]
    assert res.returncode == code, res.stderr
    assert res.stderr.strip().splitlines()[-1] in ("rodplan: terminated",
                                                   "rodplan: interrupted")
    after = _digest(out)
    if moment == "after-first-file":  # interrupted before the swap: the old set, untouched
        assert after == before
    else:  # the swap had begun: it completes, then the signal takes effect
        assert after != before and _is_whole_plan(out)
        assert json.load(open(out / "summary.json"))["seed"] == 2
    assert (out / "notes.txt").read_text() == "mine\n"
    assert _leftovers(tmp_path) == []


def test_unsolved_run_keeps_files_rodplan_did_not_write(tmp_path, old_set, capsys):
    """Before the fix an unsolved run deleted any path.csv, gripper.tum or shapes.npz."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "path.csv").write_text("my own table\n")
    (out / "shapes.npz").write_bytes(b"mine")
    res = run_main(capsys, "plan", FAR, "--time", 1e-9, "--out", out, "--quiet")
    assert res.returncode == 1, res.stderr
    assert (out / "path.csv").read_text() == "my own table\n"
    assert (out / "shapes.npz").read_bytes() == b"mine"
    assert json.load(open(out / "summary.json"))["states"] == 0
    # the path files of an earlier plan (rodplan's, unchanged) go: the set stays one set
    out2 = tmp_path / "o2"
    _copy_set(old_set, out2)
    (out2 / "sub").mkdir()
    (out2 / "sub" / "x").write_text("kept")
    res = run_main(capsys, "plan", FAR, "--time", 1e-9, "--out", out2, "--quiet")
    assert res.returncode == 1, res.stderr
    assert sorted(os.listdir(out2)) == [".rodplan.json", "sub", "summary.json"]
    assert (out2 / "sub" / "x").read_text() == "kept"
    res = run_main(capsys, "show", out2)
    assert res.returncode == 2 and "was not solved" in res.stderr
    assert _leftovers(tmp_path) == []


def test_changed_path_file_of_an_earlier_plan_is_kept(tmp_path, old_set, capsys):
    out = tmp_path / "o"
    _copy_set(old_set, out)
    with open(out / "path.csv", "a") as fh:
        fh.write("# edited by the user\n")
    res = run_main(capsys, "plan", FAR, "--time", 1e-9, "--out", out, "--quiet")
    assert res.returncode == 1
    assert (out / "path.csv").read_text().endswith("# edited by the user\n")
    assert not (out / "gripper.tum").exists()  # rodplan's own, unchanged: removed


def _read_only(folder, on: bool) -> None:
    """chmod for users; root writes anywhere except into an immutable directory."""
    if os.geteuid() == 0:
        subprocess.run(["chattr", "+i" if on else "-i", str(folder)], check=True)
    else:
        folder.chmod(0o500 if on else 0o700)


def test_read_only_out_is_refused_before_planning(tmp_path, capsys):
    """Before the fix: a PermissionError traceback after the planning was done."""
    out = tmp_path / "ro"
    out.mkdir()
    _read_only(out, True)
    try:
        t0 = time.perf_counter()
        res = run_main(capsys, "plan", FIGURE1, "--out", out, "--time", 60)
        assert res.returncode == 2 and res.stderr.startswith(f"rodplan: --out {out}")
        assert "Traceback" not in res.stderr and time.perf_counter() - t0 < 50
    finally:
        _read_only(out, False)


def test_out_that_holds_the_working_directory_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = run_main(capsys, "plan", os.path.abspath(FIGURE1), "--out", ".")
    assert res.returncode == 2 and "is the working directory" in res.stderr
    assert os.listdir(tmp_path) == []


def test_full_disk_is_a_one_line_error(tmp_path, old_set):
    """A file-size limit (RLIMIT_FSIZE) makes the kernel refuse the write as a full disk would
    (EFBIG instead of ENOSPC): one line, exit 1, the old set untouched, no temporaries."""
    import resource

    out = tmp_path / "out"
    _copy_set(old_set, out)
    before = _digest(out)

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    res = subprocess.run([*RODPLAN, "plan", FIGURE1, "--seed", "2", "--time", "5", "--out",
                          str(out), "--quiet"], capture_output=True, text=True, timeout=600,
                         preexec_fn=limit)
    assert res.returncode == 1, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"rodplan: cannot write --out {out}")
    assert "File too large" in lines[0]
    assert _digest(out) == before and _leftovers(tmp_path) == []


def test_show_into_a_missing_directory_is_a_one_line_error(tmp_path, old_set, capsys):
    """Before the fix: FileNotFoundError after drawing."""
    for opt in ("--png", "--chart", "--gif"):
        res = run_main(capsys, "show", old_set, opt, tmp_path / "missing" / "x.gif")
        assert res.returncode == 2, res.stderr
        assert res.stderr.startswith(f"rodplan: {opt} ") and "does not exist" in res.stderr
        assert "Traceback" not in res.stderr


@pytest.mark.slow
def test_two_experiments_into_one_out_both_finish_whole(tmp_path):
    """Before the fix the fixed temporary names made one of two runs fail with exit 2 (3/3)."""
    out = tmp_path / "conn"
    cmd = [*RODPLAN, "experiment", "connection", "--pairs", "2", "--processes", "1",
           "--radius", "0", "--quiet", "--out", str(out)]
    procs = [subprocess.Popen([*cmd, "--seed", str(s)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for s in (1, 2)]
    results = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], results
    from rodplan.experiments import read_csv

    rows = read_csv(out / "connection.csv")
    assert rows.shape == (2, 17)
    assert sorted(os.listdir(out)) == [".rodplan.json", "connection.csv", "connection.png"]
    assert _digest(out)["connection.csv"] == atomic.read_manifest(out)["connection.csv"]
    assert _leftovers(tmp_path) == []


# ---- `rodplan show` on damaged outputs ----
def _damaged(old_set, tmp_path, name, change):
    out = tmp_path / "d"
    _copy_set(old_set, out)
    change(out / name)
    return out


def _npz(**arrays):
    def write(p):
        np.savez(p, **arrays)
    return write


def _edit_line(k, fn):
    def change(p):
        lines = p.read_text().splitlines()
        lines[k] = fn(lines[k])
        p.write_text("\n".join(lines) + "\n")
    return change


@pytest.mark.parametrize("name, change, words", [
    ("path.csv", _edit_line(3, lambda x: x.replace(x.split(",")[4], "nan", 1)), "not finite"),
    ("path.csv", _edit_line(5, lambda x: x.replace(x.split(",")[4], "inf", 1)), "not finite"),
    ("path.csv", _edit_line(2, lambda x: x.rsplit(",", 1)[0]), "line 3 has 7 columns"),
    ("gripper.tum", _edit_line(5, lambda x: x.rsplit(" ", 1)[0] + " nan"), "not finite"),
    ("gripper.tum", _edit_line(5, lambda x: " ".join(x.split()[:4] + ["0", "0", "0", "0"])),
     "quaternion of norm 0"),
    ("summary.json", lambda p: p.write_text("[1, 2, 3]\n"), "summary.json is not a JSON"),
    ("shapes.npz", lambda p: p.write_bytes(os.urandom(2000)), "not a NumPy .npz archive"),
    ("shapes.npz", lambda p: p.write_bytes(b"PK\x03\x04" + os.urandom(200)), "npz"),
    ("shapes.npz", lambda p: _npz(positions=np.full((44, 51, 3), np.nan))(p), "not finite"),
    ("shapes.npz", lambda p: _npz(positions=np.zeros((44, 51)))(p), "has shape (44, 51)"),
    ("shapes.npz", lambda p: _npz(other=np.zeros(3))(p), "no array `positions`"),
])
def test_show_refuses_damaged_outputs(tmp_path, old_set, name, change, words, capsys):
    """Before the fix: NaN rows drawn silently (exit 0), tracebacks for NaN shapes, a zero
    quaternion or a JSON list, a 7-column path.csv reported as a row-count mismatch, and
    random bytes in shapes.npz answered with a hint about allow_pickle."""
    out = _damaged(old_set, tmp_path, name, change)
    with pytest.raises(InvalidInputError) as e:
        export.read_result(out)
    assert words in str(e.value) and "allow_pickle" not in str(e.value)
    res = run_main(capsys, "show", out, "--png", tmp_path / "s.png", "--chart",
                   tmp_path / "c.png")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0]
    assert not (tmp_path / "s.png").exists()


SHOW_CAPPED = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (1500 * 2**20, 1500 * 2**20))
    from rodplan.plots import load_plan_output
    out = load_plan_output(sys.argv[1])
    print("states", len(out.s), "obstacles", len(out.obstacles))
""")


def test_show_does_not_expand_a_bomb_in_the_problem_it_names(tmp_path, old_set):
    """`show` reloads the problem file named in summary.json: an alias bomb there is refused
    by the loader's bounds (the plot does without the obstacles), in a process capped at
    1.5 GB (before the fix: MemoryError)."""
    out = tmp_path / "d"
    _copy_set(old_set, out)
    base = open(FIGURE1, encoding="utf-8").read()
    bomb = ["b0: &a0 [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]"]
    bomb += [f"b{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    (tmp_path / "bomb.yaml").write_text("\n".join(bomb) + "\n" + base + "obstacles: *a9\n")
    summary = json.load(open(out / "summary.json"))
    summary["problem"]["file_abs"] = str(tmp_path / "bomb.yaml")
    (out / "summary.json").write_text(json.dumps(summary))
    res = subprocess.run([sys.executable, "-c", SHOW_CAPPED, str(out)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ["states", str(summary["states"]), "obstacles", "0"]


def test_show_reads_the_writers_own_output(old_set):
    out = export.read_result(old_set)
    assert out.a.shape == (out.summary["states"], 6) and out.waypoint[0] and out.waypoint[-1]
    assert np.allclose(np.linalg.norm(out.gripper[:, 3:], axis=1), 1.0, atol=1e-12)


# ---- signals at many moments (slow) ----
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signals_at_many_moments_of_a_plan(tmp_path, old_set, sig):
    """The real command, a real signal after delays spread over its whole run (planning,
    writing, swapping): every time the directory holds the old set or the new one, whole, and
    nothing temporary is left."""
    t0 = time.perf_counter()
    probe = tmp_path / "probe"
    _copy_set(old_set, probe)
    assert rodplan("plan", FIGURE1, "--seed", 2, "--time", 5, "--out", probe,
                   "--quiet").returncode == 0
    span = time.perf_counter() - t0
    old = _digest(old_set)
    outcomes = {"old": 0, "new": 0}
    for i, delay in enumerate(np.linspace(0.3 * span, 1.05 * span, 16)):
        out = tmp_path / f"o{i}"
        _copy_set(old_set, out)
        p = subprocess.Popen([*RODPLAN, "plan", FIGURE1, "--seed", "2", "--time", "5",
                              "--out", str(out), "--quiet"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default)
        time.sleep(delay)
        p.send_signal(sig)
        _, err = p.communicate(timeout=600)
        assert "Traceback" not in err, err
        d = _digest(out)
        if d == old:
            outcomes["old"] += 1
        else:
            assert _is_whole_plan(out), (delay, err)
            outcomes["new"] += 1
        assert _leftovers(tmp_path) == [], (delay, err)
    assert sum(outcomes.values()) == 16
    assert outcomes["old"] > 0 and outcomes["new"] > 0, outcomes  # both sides were hit
