"""Materials, units and strain limits (rodplan.taskspace): rod.material -> stiffness, the
default box in the rod's own units, and the surface-strain limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rodplan import ProblemError, Rod
from rodplan.problem import problem_from_dict, state_verdict
from rodplan.taskspace import StrainLimit, material_stiffness

STEEL = {"young_modulus": 2.0e11, "shear_modulus": 7.9e10}


def _steel(**material):
    return {"rod": {"material": {**STEEL, **material}, "radius": 0.0005, "length": 0.5},
            "start": [0.0, 0.02, 0.01, 0.1, 0.2, 0.1], "goal": [0.0, 0.02, 0.01, 0.1, 0.2, 0.1]}


def test_material_stiffness_by_hand():
    # r = 0.5 mm: r^4 = 6.25e-14 m^4; I = pi r^4 / 4 = 4.9087e-14, J = 2 I = 9.8175e-14
    c = material_stiffness(2.0e11, 7.9e10, 0.0005)
    assert c[1] == c[2] == pytest.approx(2.0e11 * 4.908738521234052e-14, rel=1e-12)
    assert c[1] == pytest.approx(9.817477042468104e-3, rel=1e-12)
    assert c[0] == pytest.approx(7.9e10 * 9.817477042468104e-14, rel=1e-12)


def test_steel_problem_stiffness_and_default_box():
    p = problem_from_dict(_steel(), check_states=False)
    EI = 9.817477042468104e-3
    assert np.allclose(p.rod.stiffness, [7.9e10 * 9.817477042468104e-14, EI, EI], rtol=1e-12)
    # no `sampling`: the paper's box in the rod's units, 2 pi max(c) / L and 100 max(c) / L^2
    assert p.moment_max == pytest.approx(2 * math.pi * EI / 0.5, rel=1e-12)
    assert p.force_max == pytest.approx(100 * EI / 0.25, rel=1e-12)


def test_yaml_exponent_without_sign_is_read():
    import yaml

    data = yaml.safe_load("rod: {material: {young_modulus: 2.0e11, shear_modulus: 7.9e10},"
                          " radius: 0.0005, length: 0.5}\nstart: [0, 0.02, 0.01, 0.1, 0.2, 0.1]"
                          "\ngoal: [0, 0.02, 0.01, 0.1, 0.2, 0.1]\n")
    assert isinstance(data["rod"]["material"]["young_modulus"], str)  # PyYAML's YAML 1.1
    p = problem_from_dict(data, check_states=False)
    assert p.rod.stiffness[1] == pytest.approx(9.817477042468104e-3, rel=1e-12)


@pytest.mark.parametrize("change, key", [
    ({"young_modulus": 0.0}, "rod.material.young_modulus"),
    ({"shear_modulus": -1.0}, "rod.material.shear_modulus"),
    ({"yield_strain": 0.0}, "rod.material.yield_strain"),
    ({"colour": "grey"}, "rod.material.colour"),
])
def test_bad_material_named(change, key):
    with pytest.raises(ProblemError) as e:
        problem_from_dict(_steel(**change), check_states=False)
    assert str(e.value).startswith(key + ":") and "\n" not in str(e.value)


def test_stiffness_and_material_both():
    d = _steel()
    d["rod"]["stiffness"] = [1.0, 1.0, 1.0]
    with pytest.raises(ProblemError, match=r"^rod.material: give either"):
        problem_from_dict(d, check_states=False)
    d = _steel()
    del d["rod"]["material"]["young_modulus"]
    with pytest.raises(ProblemError, match=r"^rod.material.young_modulus: missing"):
        problem_from_dict(d, check_states=False)


def test_strain_from_the_centre_line_matches_the_kernel_strains():
    # independent: eq.strain (u = mu / c along the rod, from the kernel's mu(t))
    c = material_stiffness(2.0e11, 7.9e10, 0.0005)
    rod = Rod(c, 0.0005, 0.5)
    a = rod.from_unit(c[1] * np.array([[1.5, 3.0, -1.0, -20.0, 12.0, 8.0]]))[0]
    eq = rod.equilibrium(a, n=201)
    assert eq.stable
    lim = StrainLimit(0.0005, tuple(c), 1.0)
    bend, i, twist = lim.strains(a[None], eq.positions[None])
    kappa = np.linalg.norm(eq.strain[:, 1:], axis=1)
    assert bend[0] == pytest.approx(0.0005 * kappa.max(), rel=1e-8)
    assert i[0] == np.argmax(kappa)
    assert twist[0] == pytest.approx(0.0005 * abs(eq.strain[0, 0]), rel=1e-12)
    assert np.ptp(eq.strain[:, 0]) < 1e-9 * abs(eq.strain[0, 0])  # m1 constant when c2 = c3


def test_yield_strain_makes_states_invalid_with_the_reason():
    c2 = material_stiffness(2.0e11, 7.9e10, 0.0005)[1]
    d = _steel(yield_strain=0.003)
    p = problem_from_dict(d, check_states=False)
    rod = p.rod
    a = rod.from_unit(c2 * np.array([[1.5, 3.0, -1.0, -20.0, 12.0, 8.0]]))[0]
    eq = rod.equilibrium(a, n=201)
    strain = 0.0005 * np.linalg.norm(eq.strain[:, 1:], axis=1).max()
    assert strain > 0.003  # this state bends the wire past 0.3 %
    ok, why = state_verdict(p, a)
    assert not ok and why.startswith("bending strain radius x curvature = ")
    assert "rod.material.yield_strain = 0.003" in why
    assert not p.freeconf.check_batch(a[None])[0][0]
    # the same state with a higher limit is valid
    p2 = problem_from_dict(_steel(yield_strain=1.5 * strain), check_states=False)
    assert state_verdict(p2, a)[0]
