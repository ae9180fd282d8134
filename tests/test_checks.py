"""The validators of rodplan.checks: what each accepts, what it refuses, and the one message
form ``KEY: must be ..., got VALUE`` every caller (problem files, options, the API) shares."""

import numpy as np
import pytest

from rodplan import checks
from rodplan.errors import InvalidInputError, ProblemError


def _message(check, value, key="k", **kw):
    with pytest.raises(InvalidInputError) as e:
        check(value, key, **kw)
    return str(e.value)


@pytest.mark.parametrize("value", [(1, 2, 3), [1.5, 1e-9, 1e9], np.array([1.0, 2.0, 3.0]),
                                   np.array([1, 2, 3], dtype=np.int32)])
def test_stiffness_accepts_three_positive_numbers(value):
    c = checks.stiffness(value, "k")
    assert c.dtype == float and c.shape == (3,)
    assert np.array_equal(c, np.asarray(value, dtype=float))


@pytest.mark.parametrize("value", [[1, 0, 1], [1, -1, 1], [1, 1], [1, 1, 1, 1], "stiff",
                                   [1, np.inf, 1], [1, np.nan, 1], [True, 1, 1], ["1", 1, 1],
                                   np.ones((3, 1)), 3.0, None])
def test_stiffness_refuses(value):
    msg = _message(checks.stiffness, value, "rod.stiffness")
    assert msg == f"rod.stiffness: must be three finite numbers > 0, got {checks.show(value)}"


def test_seed_bounds_are_those_of_a_32_bit_ompl_seed():
    # rodplan hands OMPL seed + 1 (OMPL refuses 0): the largest must fit in 32 bits unsigned
    assert checks.SEED_MAX + 1 == np.iinfo(np.uint32).max
    assert checks.seed(0, "s") == 0
    assert checks.seed(np.int64(checks.SEED_MAX), "s") == checks.SEED_MAX
    for bad in (-1, checks.SEED_MAX + 1, 1.0, True, "3", None):
        assert _message(checks.seed, bad, "seed") == (
            f"seed: must be an integer in [0, 4294967294], got {checks.show(bad)}")


@pytest.mark.parametrize("low, high, what", [
    (1, None, "an integer >= 1"), (None, 5, "an integer <= 5"),
    (2, 5, "an integer in [2, 5]"), (None, None, "an integer")])
def test_integer_bounds_and_message(low, high, what):
    assert checks.integer(5 if high else 7, "--n", low=low, high=high) == (5 if high else 7)
    assert _message(checks.integer, 2.5, "--n", low=low, high=high) == (
        f"--n: must be {what}, got 2.5")
    if low is not None:
        assert _message(checks.integer, low - 1, "--n", low=low, high=high) == (
            f"--n: must be {what}, got {low - 1}")


def test_numbers_and_time_limits():
    assert checks.number(0.5, "r") == 0.5 and checks.number(np.array(2.0), "r") == 2.0
    assert checks.number(0, "r", strict=False) == 0.0
    assert checks.time_limit(3, "t") == 3.0
    for bad in (0, -1, np.inf, np.nan, "1", True, None):
        assert _message(checks.time_limit, bad, "t") == (
            f"t: must be a finite number > 0, got {checks.show(bad)}")
    assert _message(checks.number, -0.1, "r", strict=False) == (
        "r: must be a finite number >= 0, got -0.1")


def test_the_error_class_and_the_value_shown_are_the_callers():
    with pytest.raises(ProblemError, match=r"^planner.time_limit: .*, got 'soon'$"):
        checks.time_limit("soon", "planner.time_limit", error=ProblemError)
    assert _message(checks.integer, 0, "--runs", low=1, got="0") == (
        "--runs: must be an integer >= 1, got '0'")
    # long values are shown shortened (problem_file.short_repr): the first items, then "..."
    assert checks.show(list(range(100))) == "[0, 1, 2, 3, 4, 5, 6, 7, ...]"


def test_no_via_refuses_a_problem_with_via_points():
    class P:
        via = np.zeros((2, 6))

    assert _message(checks.no_via, P(), "benchmarks") == (
        "via: must be empty, as benchmarks of problems with via points are not supported, "
        "got 2 via points")
    P.via = np.zeros((0, 6))
    checks.no_via(P(), "benchmarks")  # no error


@pytest.mark.parametrize("make", [
    lambda: __import__("rodplan").Rod(stiffness=(1, -1, 1)),
    lambda: __import__("rodplan.experiments").experiments.check_settings(10, (1, 0, 1), 0.0),
])
def test_every_stiffness_caller_gives_the_same_message(make):
    with pytest.raises(InvalidInputError, match=r"^`stiffness`: must be three finite numbers "
                                                r"> 0, got "):
        make()
