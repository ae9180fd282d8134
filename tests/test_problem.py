"""Problem files: the loader accepts the configs and rejects every bad
input with one ProblemError line that names the key and shows the value found."""

from __future__ import annotations

import copy
import os

import numpy as np
import pytest
import yaml

from rodplan import ProblemError, Rod
from rodplan.problem import Problem, load_problem, problem_from_dict, state_verdict

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
FIGURE1 = os.path.join(CONFIGS, "figure1.yaml")


@pytest.fixture(scope="module")
def base() -> dict:
    with open(FIGURE1) as fh:
        return yaml.safe_load(fh)


def _err(data, tmp_path=None) -> str:
    with pytest.raises(ProblemError) as e:
        problem_from_dict(data, str(tmp_path) if tmp_path else None)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


def _with(base, path: str, value):
    d = copy.deepcopy(base)
    keys = path.split(".")
    node = d
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    node[keys[-1]] = value
    return d


def _without(base, path: str):
    d = copy.deepcopy(base)
    keys = path.split(".")
    node = d
    for k in keys[:-1]:
        node = node[k]
    del node[keys[-1]]
    return d


def test_configs_load():
    for name in ("figure1.yaml", "far.yaml", "obstacles.yaml"):
        p = load_problem(os.path.join(CONFIGS, name))
        assert p.start.shape == (6,) and p.goal.shape == (6,)
        assert p.local_connection == "A"
        assert state_verdict(p, p.start) == (True, "valid")
        assert state_verdict(p, p.goal) == (True, "valid")
    p = load_problem(os.path.join(CONFIGS, "obstacles.yaml"))
    assert len(p.obstacles) >= 1 and p.collision is not None
    assert not np.allclose(p.base_pose, np.eye(4))


def test_fields_and_defaults(base):
    d = _without(_without(base, "planner"), "rod.length")
    d = _without(d, "seed")
    p = problem_from_dict(d)
    assert p.planner == "PRM" and p.planner_params == {} and p.time_limit == 10.0
    assert p.rod.length == 1.0 and p.seed is None and p.via.shape == (0, 6)
    assert np.array_equal(p.base_pose, np.eye(4)) and p.obstacles == ()
    assert p.moment_max == base["sampling"]["moment_max"]
    p = problem_from_dict(_with(_with(base, "planner.params", {"max_nearest_neighbors": 7}),
                                "seed", 5))
    assert p.planner_params == {"max_nearest_neighbors": 7} and p.seed == 5


@pytest.mark.parametrize("path, value, key", [
    ("colour", "red", "colour"),
    ("rod.colour", "red", "rod.colour"),
    ("sampling.extra", 1, "sampling.extra"),
    ("planner.extra", 1, "planner.extra"),
    ("base_pose.scale", 1, "base_pose.scale"),
])
def test_unknown_keys(base, path, value, key):
    msg = _err(_with(base, path, value))
    assert msg.startswith(key + ":") and "unknown key" in msg and "valid keys" in msg


@pytest.mark.parametrize("path", ["rod", "sampling", "start", "goal", "rod.stiffness",
                                  "rod.radius", "sampling.moment_max", "sampling.force_max"])
def test_missing_required(base, path):
    msg = _err(_without(base, path))
    assert msg.startswith(path + ":") and "missing" in msg


@pytest.mark.parametrize("path, value", [
    ("rod.stiffness", [1.0, -1.0, 1.0]),
    ("rod.stiffness", [1.0, 0.0, 1.0]),
    ("rod.stiffness", [1.0, 1.0]),
    ("rod.stiffness", "stiff"),
    ("rod.radius", -0.01),
    ("rod.radius", "thin"),
    ("rod.length", 0.0),
    ("rod.length", float("nan")),
    ("sampling.moment_max", 0),
    ("sampling.force_max", -5.0),
    ("sampling.force_max", True),
    ("start", [1, 2, 3]),
    ("start", [1, 2, 3, 4, 5, "six"]),
    ("goal", [1, 2, 3, 4, 5, float("inf")]),
    ("goal", 7),
    ("via", [[1, 2, 3]]),
    ("via", "none"),
    ("planner.time_limit", 0),
    ("planner.time_limit", "long"),
    ("planner.params", [1, 2]),
    ("planner.name", 3),
    ("seed", -1),
    ("seed", 1.5),
    ("seed", True),
    ("local_connection", "C"),
    ("base_pose.quaternion", [0, 0, 0, 2]),
    ("base_pose.position", [0, 0]),
])
def test_malformed_values(base, path, value):
    msg = _err(_with(base, path, value))
    key = path if path != "via" or isinstance(value, str) else "via[0]"
    assert msg.startswith(key + ":") and "got" in msg, msg


def test_non_positive_stiffness_named(base):
    msg = _err(_with(base, "rod.stiffness", [1.0, 1.0, -2.0]))
    assert msg == "rod.stiffness: must be three finite numbers > 0, got [1.0, 1.0, -2.0]"


def test_local_connection_b_accepted(base):
    assert problem_from_dict(_with(base, "local_connection", "B")).local_connection == "B"
    msg = _err(_with(base, "local_connection", "b"))
    assert msg == "local_connection: must be one of A, B, got 'b'"


def test_unknown_planner_lists_valid(base):
    msg = _err(_with(base, "planner.name", "FancyRRT"))
    assert msg.startswith("planner.name:") and "'FancyRRT'" in msg
    for name in ("PRM", "LazyPRM", "RRTConnect", "BITstar", "KPIECE1"):
        assert name in msg
    msg = _err(_with(base, "planner.name", "rrtconnect"))
    assert "did you mean RRTConnect" in msg


def test_unknown_planner_param_lists_valid(base):
    d = _with(base, "planner.params", {"max_neighbours": 5})
    msg = _err(d)
    assert msg.startswith("planner.params:") and "'max_neighbours'" in msg
    assert "max_nearest_neighbors" in msg
    d = _with(_with(base, "planner.name", "RRTConnect"), "planner.params", {"range": "far"})
    msg = _err(d)
    assert msg.startswith("planner.params:") and "'far'" in msg


def test_obstacle_errors_named(base):
    msg = _err(_with(base, "obstacles", [{"type": "torus", "position": [0, 0, 0]}]))
    assert msg.startswith("obstacles[0].type:") and "torus" in msg
    msg = _err(_with(base, "obstacles", [{"type": "sphere", "radius": -1, "position": [0, 0, 0]}]))
    assert msg.startswith("obstacles[0].radius:")


def test_start_outside_box(base):
    a = list(base["start"])
    a[4] = 1.5 * base["sampling"]["force_max"]
    msg = _err(_with(base, "start", a))
    assert msg.startswith("start:") and "outside the sampling box" in msg and "a5" in msg


def test_start_outside_chart(base):
    msg = _err(_with(base, "start", [1.0, 0.0, 0.0, 2.0, 0.0, 0.0]))
    assert msg.startswith("start:") and "outside the chart" in msg
    assert "[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]" in msg


def test_goal_unstable(base):
    # a strongly compressed rod (f1 = -100 at the base, |f1| >> pi^2 c): buckled, unstable
    a = [0.1, 0.2, 0.3, -100.0, 1.0, 1.0]
    assert not Rod((1, 1, 1)).equilibrium(a).stable
    msg = _err(_with(base, "goal", a))
    assert msg.startswith("goal:") and "unstable" in msg and "-100.0" in msg


def test_start_in_collision(base):
    rod = Rod(base["rod"]["stiffness"], base["rod"]["radius"])
    mid = rod.equilibrium(base["start"], n=21).positions[10]
    d = _with(base, "obstacles", [{"type": "sphere", "radius": 0.05, "position": mid.tolist()}])
    msg = _err(d)
    assert msg.startswith("start:") and "obstacle 0" in msg


def test_via_invalid_named(base):
    msg = _err(_with(base, "via", [base["start"], [0.1, 0.2, 0.3, -100.0, 1.0, 1.0]]))
    assert msg.startswith("via[1]:") and "unstable" in msg


def test_file_errors(tmp_path):
    with pytest.raises(ProblemError, match="cannot read"):
        load_problem(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("rod: [1, 2\nstart: 3\n")
    with pytest.raises(ProblemError, match=r"not valid YAML at line \d+"):
        load_problem(bad)
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing\n")
    with pytest.raises(ProblemError, match="empty"):
        load_problem(empty)
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ProblemError, match="must be a mapping"):
        load_problem(lst)


def test_a_file_that_is_not_utf8_is_named_with_the_byte(tmp_path):
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"rod:\n  radius: 0.01\n\x89PNG\r\n")
    with pytest.raises(ProblemError) as e:
        load_problem(binary)
    assert str(e.value) == f"{binary}: not a text file in UTF-8 (byte 0x89 at line 3, offset 20)"
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes("# Müller\n".encode("latin-1"))
    with pytest.raises(ProblemError, match=r"byte 0xfc at line 1, offset 3\)$"):
        load_problem(latin1)


def test_check_states_off_and_replace(base):
    d = _with(base, "goal", [0.1, 0.2, 0.3, -100.0, 1.0, 1.0])
    p = problem_from_dict(d, check_states=False)
    ok, why = state_verdict(p, p.goal)
    assert not ok and "unstable" in why
    with pytest.raises(ProblemError, match="^goal:"):
        p.replace(time_limit=3.0)
    q = problem_from_dict(base).replace(time_limit=3.0)
    assert isinstance(q, Problem) and q.time_limit == 3.0
