"""Hostile problem files (issue 11): duplicate keys, alias bombs, deep nesting, huge files,
number-looking strings, numbers too large for a float, huge obstacles, mesh files that are
not UTF-8. Each is refused with one ProblemError line naming the file or key, quickly, or (the
huge obstacle, the Latin-1 mesh) handled correctly."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import yaml

from rodplan import ProblemError, Rod
from rodplan.collision import Obstacle, RodCollision
from rodplan.errors import InvalidInputError
from rodplan.problem import load_problem
from rodplan.problem_file import MAX_BYTES, MAX_DEPTH, MAX_VALUES, load_yaml

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
FIGURE1 = os.path.join(CONFIGS, "figure1.yaml")
BASE = open(FIGURE1, encoding="utf-8").read()


def _load_error(tmp_path, text: str) -> str:
    f = tmp_path / "p.yaml"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(ProblemError) as e:
        load_problem(f)
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < 400
    return msg


def test_the_configs_still_load():
    for name in ("figure1.yaml", "far.yaml", "obstacles.yaml", "figure8.yaml"):
        load_problem(os.path.join(CONFIGS, name), check_states=False)


def test_duplicate_keys_are_refused(tmp_path):
    assert "\nseed: 1\n" in BASE
    msg = _load_error(tmp_path, BASE + "seed: 4\n")
    assert "duplicate key 'seed' at lines" in msg
    with pytest.raises(ProblemError, match="duplicate key 'radius' at lines 1 and 1"):
        load_yaml("rod: {stiffness: [1.0, 1.0, 1.0], radius: 0.01, radius: 0.02}", "p.yaml")


def test_merge_keys_are_not_duplicates():
    """`<<: *defaults` followed by an override is YAML's way of overriding: allowed."""
    d = load_yaml("a: &d {x: 1, y: 2}\nb:\n  <<: *d\n  x: 3\n", "p.yaml")
    assert d["b"] == {"x": 3, "y": 2}


def _bomb(levels: int = 9) -> str:
    """A few hundred bytes that expand to 9**levels values (the billion laughs)."""
    lines = ["b0: &a0 [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]"]
    for i in range(1, levels + 1):
        lines.append(f"b{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


RUN_CAPPED = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (1500 * 2**20, 1500 * 2**20))
    from rodplan.problem import load_problem
    from rodplan.errors import ProblemError
    try:
        load_problem(sys.argv[1])
    except ProblemError as e:
        print("ProblemError:", e)
""")


@pytest.mark.parametrize("where", ["start", "obstacles", "vertices"])
def test_alias_bomb_is_refused_quickly_in_little_memory(tmp_path, where):
    """In a fresh process capped at 1.5 GB: before the fix the error message expanded the
    whole value (MemoryError after about 30 s)."""
    text = BASE
    if where == "start":
        text = _bomb() + text.replace("\nstart:", "\nstart: *a9\nold_start:", 1)
    elif where == "obstacles":
        text = _bomb() + text + "\nobstacles: *a9\n"
    else:
        text = _bomb() + text + ("\nobstacles: [{type: mesh, vertices: *a9, faces: [[0, 1, 2]], "
                                 "position: [0, 0, 0]}]\n")
    f = tmp_path / "bomb.yaml"
    f.write_text(text, encoding="utf-8")
    assert f.stat().st_size < 2000
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", RUN_CAPPED, str(f)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert f"holds more than {MAX_VALUES} values" in res.stdout
    assert time.perf_counter() - t0 < 60


@pytest.mark.parametrize("depth", [900, 3000])
def test_deep_nesting_is_refused(tmp_path, depth):
    """Before the fix: RecursionError (900 deep, under libyaml's own limit of 1000) or a
    scanner error about libyaml's limit."""
    block = "\nextra:\n  " + "- " * depth + "1\n"
    assert f"nested more than {MAX_DEPTH} deep" in _load_error(tmp_path, BASE + block)
    flow = "\nextra: " + "[" * depth + "]" * depth + "\n"
    # libyaml's scanner may meet its own limit (1000) before the events reach ours
    msg = _load_error(tmp_path, BASE + flow)
    assert f"nested more than {MAX_DEPTH} deep" in msg or "maximum nesting depth" in msg


def test_large_files_are_refused_before_parsing(tmp_path):
    big = BASE + "\n# " + "x" * MAX_BYTES + "\n"
    t0 = time.perf_counter()
    msg = _load_error(tmp_path, big)
    assert "bytes, more than" in msg and time.perf_counter() - t0 < 5


def test_long_lists_are_refused_from_the_events(tmp_path):
    """A list of 400,000 numbers (800 KB, under the byte bound) is refused when counted, not
    built: before the fix a 50 MB list took 5.5 GB and 263 s."""
    text = BASE + "\nextra: [" + ",".join(["1"] * 400_000) + "]\n"
    t0 = time.perf_counter()
    msg = _load_error(tmp_path, text)
    assert f"more than {MAX_VALUES} values" in msg
    assert time.perf_counter() - t0 < 30
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss < 3_000_000  # kB


@pytest.mark.parametrize("text, value", [("1e-12", "1.0e-12"), ("1e1", "1.0e+1"),
                                          ("2.5E3", "2.5e+3")])
def test_number_looking_strings_say_what_yaml_did(tmp_path, text, value):
    assert isinstance(yaml.safe_load(f"x: {text}")["x"], str)  # YAML 1.1, as PyYAML reads it
    msg = _load_error(tmp_path, BASE.replace("radius: 0.01", f"radius: {text}"))
    assert msg.startswith("rod.radius:") and f"e.g. {value}" in msg
    obs = BASE + f"\nobstacles: [{{type: sphere, radius: {text}, position: [1, 1, 1]}}]\n"
    assert f"e.g. {value}" in _load_error(tmp_path, obs)
    stiff = BASE.replace("stiffness: [1.0, 1.0, 1.0]", f"stiffness: [1.0, {text}, 1.0]")
    assert f"e.g. {value}" in _load_error(tmp_path, stiff)
    assert isinstance(yaml.safe_load(f"x: {value}")["x"], float)  # the suggestion is a float


HUGE = "9" * 400


@pytest.mark.parametrize("old, new, key", [
    ("radius: 0.01", f"radius: {HUGE}", "rod.radius"),
    ("stiffness: [1.0, 1.0, 1.0]", f"stiffness: [1.0, 1.0, {HUGE}]", "rod.stiffness"),
    ("force_max: 100\n", f"force_max: {HUGE}\n", "sampling.force_max"),
    ("\nseed: 1\n", f"\nseed: {HUGE}\n", "seed"),
])
def test_integers_too_large_for_a_float_are_bad_input(tmp_path, old, new, key):
    assert old in BASE
    msg = _load_error(tmp_path, BASE.replace(old, new))
    assert msg.startswith(key + ":") and "..." in msg  # the value is shown shortened


def test_huge_obstacle_numbers_are_bad_input(tmp_path):
    text = BASE + f"\nobstacles: [{{type: sphere, radius: {HUGE}, position: [1, 1, 1]}}]\n"
    assert _load_error(tmp_path, text).startswith("obstacles[0].radius:")
    text = BASE + f"\nobstacles: [{{type: box, size: [1, 1, 1], position: [{HUGE}, 0, 0]}}]\n"
    assert _load_error(tmp_path, text).startswith("obstacles[0].position:")


@pytest.mark.parametrize("bound", ["1.0e+154", "1.0e+200", "1.0e+308"])
def test_sampling_box_larger_than_ompl_can_measure_is_refused(tmp_path, bound):
    """Before the fix `check` called such a file valid and `plan` ended in OMPL's
    RuntimeError (its distances overflow)."""
    msg = _load_error(tmp_path, BASE.replace("force_max: 100", f"force_max: {bound}"))
    assert msg.startswith("sampling.force_max:") and "<= 1e+100" in msg


@pytest.mark.parametrize("kind", ["box", "cylinder", "capsule", "sphere"])
@pytest.mark.parametrize("size", [1e80, 1e120, 1e300])
def test_huge_obstacles_around_the_rod_collide(kind, size):
    """A primitive of size >= 1e80 that holds the whole rod: FCL's GJK finds no contact there
    (before the fix it was skipped and the plan "solved exactly")."""
    shape = {"box": lambda: Obstacle.box([size] * 3),
             "sphere": lambda: Obstacle.sphere(size),
             "cylinder": lambda: Obstacle.cylinder(size, size),
             "capsule": lambda: Obstacle.capsule(size, size)}[kind]()
    rod = Rod(radius=0.01)
    cc = RodCollision(0.01, 1.0, [shape], np.eye(4))
    pos = rod.equilibrium([0.0, 1.0, 0.0, 0.0, 1.0, 0.0]).positions
    assert cc.collides_batch(pos[None])[0]
    assert cc.explain(pos).startswith("hits obstacle 0")


def test_obstacle_containment_is_exact_at_the_surface():
    """contains_local against the obstacle's defining inequalities, on both sides of the
    surface."""
    box = Obstacle.box([2.0, 4.0, 6.0])
    assert box.contains_local([0.999, 1.999, 2.999]) and not box.contains_local([1.001, 0, 0])
    cyl = Obstacle.cylinder(1.0, 2.0)
    assert cyl.contains_local([0.7, 0.7, 0.99]) and not cyl.contains_local([0.71, 0.71, 0])
    assert not cyl.contains_local([0, 0, 1.01])
    cap = Obstacle.capsule(1.0, 2.0)
    assert cap.contains_local([0, 0, 1.99]) and not cap.contains_local([0, 0, 2.01])
    assert cap.contains_local([0.7, 0.7, 1.0]) and not cap.contains_local([0.6, 0.6, 1.6])


LATIN1_OBJ = (b"# a tetrahedron, caf\xe9 (Latin-1)\n"
              b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
              b"f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n")


@pytest.mark.parametrize("suffix, data", [
    (".obj", LATIN1_OBJ),
    (".off", b"OFF\n# caf\xe9\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n"
             b"3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n"),
    (".stl", b"solid caf\xe9\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
             b"vertex 0 1 0\nendloop\nendfacet\nendsolid caf\xe9\n"),
])
def test_mesh_files_that_are_not_utf8_are_read(tmp_path, suffix, data):
    """Before the fix: `No module named 'charset_normalizer'` (trimesh's encoding guess)."""
    with pytest.raises(UnicodeDecodeError):
        data.decode("utf-8")
    (tmp_path / f"m{suffix}").write_bytes(data)
    text = BASE + f"\nobstacles: [{{type: mesh, file: m{suffix}, position: [5, 5, 5]}}]\n"
    f = tmp_path / "p.yaml"
    f.write_text(text, encoding="utf-8")
    ob = load_problem(f, check_states=False).obstacles[0]
    n_v, n_f = (3, 1) if suffix == ".stl" else (4, 4)
    assert ob.vertices.shape == (n_v, 3) and ob.faces.shape == (n_f, 3)
    assert ob.closed == (suffix != ".stl")
    assert np.allclose(np.sort(ob.vertices.sum(axis=1)), [0, 1, 1, 1][:n_v])


@pytest.mark.parametrize("rtol, shown", [(0, "0"), (-1, "-1"), (float("nan"), "nan"),
                                          (1e-20, "1e-20"), (0.5, "0.5")])
def test_equilibrium_rtol_is_checked(rtol, shown):
    rod = Rod()
    a = [0.1, 1.0, 0.5, 2.0, 3.0, 1.0]
    for call in (lambda: rod.equilibrium(a, rtol=rtol),
                 lambda: rod.shapes(np.array([a]), 5, rtol=rtol),
                 lambda: rod.stability(np.array([a]), rtol=rtol),
                 lambda: rod.tip_and_jacobian(np.array([a]), rtol=rtol)):
        with pytest.raises(InvalidInputError, match=rf"`rtol`: must be .*got {shown}"):
            call()
    assert rod.equilibrium(a, rtol=1e-14).stable
