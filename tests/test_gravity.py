"""A rod with weight (rodplan/mechanics/_kernel.py, "A rod with weight"), held to what does not
share the kernel's code: finite differences, beam theory, the exact scalings, the symplectic
identity, and the discrete rod of tests/discrete_rod.py with the weight's potential.
"""

from __future__ import annotations

import numpy as np
import pytest
from discrete_rod import DiscreteRod
from scipy.integrate import simpson
from scipy.linalg import logm
from scipy.optimize import fsolve
from scipy.spatial.transform import Rotation
from test_discrete_stability import check_records, compare, sample_configurations, summarise

import rodplan
from rodplan.errors import InvalidInputError
from rodplan.mechanics import _kernel as _k

C_ANISO = (1.3, 1.0, 0.8)
#: a base gripper tilted about two axes (gravity then has components along all body axes)
TILT = np.eye(4)
TILT[:3, :3] = Rotation.from_euler("yx", [35.0, -20.0], degrees=True).as_matrix()
TILT[:3, 3] = (0.3, -0.2, 1.0)
#: a base gripper pointing straight down: body x along gravity -z
DOWN = np.eye(4)
DOWN[:3, :3] = Rotation.from_euler("y", 90.0, degrees=True).as_matrix()
POINTS = np.array([[0.3, 1.0, -0.5, 0.4, 0.8, 2.0],
                   [-1.0, 2.5, 1.0, 6.0, -3.0, 1.0],
                   [0.5, -1.5, 2.0, -2.0, 1.0, -4.0]])


def vee(X):
    return np.array([X[2, 1], X[0, 2], X[1, 0], X[0, 3], X[1, 3], X[2, 3]])


def unit_state(rod, a, t=None, rtol=1e-11):
    """The unit rod's state at the times t (and at t = 1), accurate, for identities."""
    t = np.linspace(0.0, 1.0, 11) if t is None else t
    y_end, info = np.empty(_k.NY), np.zeros(4)
    out = np.empty((len(t), _k.NY))
    u = rod.to_unit(np.asarray(a, float)[None])[0]
    st = _k.integrate(u, rod._ci, rtol, rtol * 1e-2, _k.OPT_POSE, t, 0, _k.NY, y_end, out, info,
                      np.empty(0))
    assert st != _k.FAILED
    return out, y_end


# ---------------------------------------------------------------- the weightless limit
def test_weightless_rod_is_the_paper_rod():
    """weight 0 passes the paper's parameters alone (the kernel's path of the paper's rod) and
    the base pose then changes nothing."""
    a = POINTS[1]
    plain = rodplan.Rod(C_ANISO, 0.0, 1.3)
    zero = rodplan.Rod(C_ANISO, 0.0, 1.3, weight=0.0, gravity=(1, 2, 3), base_pose=TILT)
    assert zero._ci.shape == (3,) and np.array_equal(zero.load, np.zeros(3))
    e0, e1 = plain.equilibrium(a), zero.equilibrium(a)
    for k in ("tip", "jacobian", "positions", "mu"):
        assert np.array_equal(getattr(e0, k), getattr(e1, k)), k
    assert e0.energy == e1.energy and e1.potential == 0.0


@pytest.mark.parametrize("a", POINTS.tolist())
def test_small_weight_tends_to_the_weightless_rod(a):
    """A weight of 1e-9 (the other code path: R integrated with the co-state) gives the
    weightless tip, J(1), energy and conjugate points to the weight's order."""
    e0 = rodplan.Rod(C_ANISO).equilibrium(a)
    e1 = rodplan.Rod(C_ANISO, weight=1e-9, base_pose=TILT).equilibrium(a)
    assert np.abs(e1.tip - e0.tip).max() < 1e-8
    assert np.abs(e1.jacobian - e0.jacobian).max() < 1e-7 * np.abs(e0.jacobian).max()
    assert e1.energy == pytest.approx(e0.energy, rel=1e-8)
    assert e1.stable == e0.stable
    assert len(e1.conjugate_points) == len(e0.conjugate_points)
    assert np.allclose(e1.conjugate_points, e0.conjugate_points, atol=1e-6)


# ---------------------------------------------------------------- the kernel's identities
@pytest.mark.parametrize("pose", [np.eye(4), TILT])
def test_lagrangian_frame_with_weight(pose):
    """J^T P symmetric, P = M + K(mu) J / 2, along the rod with weight (the identity holds only
    because Gamma^T - Gamma = K(0, -w_b): the kernel's docstring)."""
    rod = rodplan.Rod(C_ANISO, weight=2.0, gravity=(0.2, -0.3, -1.0), base_pose=pose)
    Jm, Pm = np.empty((6, 6)), np.empty((6, 6))
    for a in POINTS:
        out, _ = unit_state(rod, a)
        for y in out[1:]:
            _k._frame(y, Jm, Pm)
            S = Jm.T @ Pm
            assert np.abs(S - S.T).max() < 1e-9 * np.abs(S).max()


@pytest.mark.parametrize("pose", [np.eye(4), TILT])
def test_variations_match_finite_differences(pose):
    """Theorem 8's analogue: J(1) is the body Jacobian of the tip, vee(b^-1 db/da_j) (through
    Rod.equilibrium, physical units, length 0.7); and M(1) = d mu(1) / da (the unit rod), which
    holds the Gamma J term of the force rows."""
    rod = rodplan.Rod(C_ANISO, 0.0, 0.7, weight=3.0, gravity=(0.2, -0.3, -1.0), base_pose=pose)
    e = 1e-6
    for a in POINTS[:2]:
        eq = rod.equilibrium(a)
        J_fd = np.empty((6, 6))
        for j in range(6):
            d = np.zeros(6)
            d[j] = e
            bp, bm = rod.tip(a + d), rod.tip(a - d)
            J_fd[:, j] = vee(np.real(logm(np.linalg.inv(bm) @ bp))) / (2 * e)
        assert np.abs(eq.jacobian - J_fd).max() < 1e-7 * np.abs(J_fd).max()
        u = rod.to_unit(a[None])[0]
        M_fd = np.empty((6, 6))
        unit = rodplan.Rod(C_ANISO, weight=3.0 * 0.7**3, gravity=(0.2, -0.3, -1.0),
                           base_pose=pose)
        for j in range(6):
            d = np.zeros(6)
            d[j] = e
            M_fd[:, j] = (unit_state(unit, u + d)[1][:6] - unit_state(unit, u - d)[1][:6]) / (2 * e)
        M = unit_state(unit, u)[1][_k.I_M:_k.I_M + 36].reshape(6, 6)
        assert np.abs(M - M_fd).max() < 1e-6 * np.abs(M_fd).max()


def test_virtual_work():
    """The wrench mu(L) at the moving gripper is the derivative of the total energy (elastic
    plus the weight's potential) with respect to the gripper's pose: dE/da = J(1)^T mu(L),
    with dE/da by central differences."""
    rod = rodplan.Rod(C_ANISO, 0.0, 0.7, weight=3.0, gravity=(0.2, -0.3, -1.0), base_pose=TILT)

    def total(a):
        eq = rod.equilibrium(a, n=2)
        return eq.energy + eq.potential

    e = 1e-6
    for a in POINTS[:2]:
        eq = rod.equilibrium(a)
        g = np.array([(total(a + d) - total(a - d)) / (2 * e) for d in np.eye(6) * e])
        assert np.abs(g - eq.jacobian.T @ eq.mu[-1]).max() < 1e-6 * np.abs(g).max()


def test_energies_match_quadrature():
    """energy = 1/2 int c.u^2 ds (from the conserved Hamiltonian) and potential =
    -int w.x ds, both against Simpson's rule on the nodes."""
    rod = rodplan.Rod(C_ANISO, 0.0, 0.7, weight=3.0, gravity=(0.2, -0.3, -1.0), base_pose=TILT)
    for a in POINTS:
        eq = rod.equilibrium(a, n=801)
        el = 0.5 * simpson(np.sum(np.asarray(C_ANISO) * eq.strain**2, axis=1), x=eq.s)
        pot = -simpson(eq.positions @ rod.load, x=eq.s)
        assert eq.energy == pytest.approx(el, rel=1e-9)
        assert eq.potential == pytest.approx(pot, rel=1e-9, abs=1e-12)


# ---------------------------------------------------------------- units and frames
def test_weight_scales_as_w_length_cubed_over_stiffness():
    """Shapes depend on w L^3 / c only: length L with weight w is the unit rod with w L^3
    (a -> (L m, L^2 f), positions x L), and stiffness k c with weight k w is the same rod
    (a -> k a)."""
    L, w, k = 0.45, 0.06, 2.5
    phys = rodplan.Rod(C_ANISO, 0.0, L, weight=w, base_pose=TILT)
    unit = rodplan.Rod(C_ANISO, 0.0, 1.0, weight=w * L**3, base_pose=TILT)
    stiff = rodplan.Rod(np.asarray(C_ANISO) * k, 0.0, L, weight=k * w, base_pose=TILT)
    for a in POINTS:
        a_phys = a / np.r_[L, L, L, L * L, L * L, L * L]
        ep, eu, es = phys.equilibrium(a_phys), unit.equilibrium(a), stiff.equilibrium(k * a_phys)
        assert np.abs(ep.positions - L * eu.positions).max() < 1e-9
        assert np.abs(es.positions - ep.positions).max() < 1e-9
        assert ep.stable == eu.stable == es.stable
        assert ep.energy == pytest.approx(eu.energy / L, rel=1e-9)
        assert es.energy == pytest.approx(k * ep.energy, rel=1e-9)


def test_gravity_enters_through_the_base_pose():
    """A base pose rotating the base is the same as gravity rotated into the base frame; the
    translation of the base pose changes nothing (the weight's potential is measured from the
    base's height)."""
    g = np.array([0.2, -0.3, -1.0])
    R = TILT[:3, :3]
    posed = rodplan.Rod(C_ANISO, weight=2.0, gravity=g, base_pose=TILT)
    turned = rodplan.Rod(C_ANISO, weight=2.0, gravity=R.T @ g)
    assert np.allclose(posed.load, 2.0 * R.T @ g / np.linalg.norm(g), atol=1e-15)
    for a in POINTS:
        e1, e2 = posed.equilibrium(a), turned.equilibrium(a)
        assert np.abs(e1.tip - e2.tip).max() < 1e-12
        assert e1.stable == e2.stable
    assert np.array_equal(posed.is_stable(POINTS), turned.is_stable(POINTS))


def test_chart_with_weight():
    """With a load across the rod no chart point is abnormal (nu^2 gains (w3/c2)^2 + (w2/c3)^2);
    along the rod (the base pointing down) the abnormal set is (a2, a3, a5, a6) = 0 again."""
    across = rodplan.Rod(C_ANISO, weight=2.0)  # gravity -z of the base frame
    assert across.in_chart(np.zeros(6))
    assert across.abnormal_distance(np.zeros(6)) == pytest.approx(2.0 / C_ANISO[1])
    along = rodplan.Rod(C_ANISO, weight=2.0, base_pose=DOWN)
    assert np.allclose(along.load, [2.0, 0.0, 0.0], atol=1e-15)
    assert not along.in_chart([1.0, 0.0, 0.0, 3.0, 0.0, 0.0])
    eq = along.equilibrium([0.0, 0.0, 0.0, 3.0, 0.0, 0.0])
    assert np.abs(eq.positions[:, 1:]).max() < 1e-12  # straight down, stretched by its weight
    assert eq.mu[-1, 3] == pytest.approx(3.0 - 2.0, rel=1e-12)  # f1(L) = f1(0) - w L


def test_bad_weight_gravity_and_base_pose_are_refused():
    with pytest.raises(InvalidInputError, match="`weight`: must be a finite number >= 0"):
        rodplan.Rod(weight=-1.0)
    with pytest.raises(InvalidInputError, match="`gravity`: must be three finite numbers"):
        rodplan.Rod(weight=1.0, gravity=(0, 0, 0))
    with pytest.raises(InvalidInputError, match="`gravity`"):
        rodplan.Rod(weight=1.0, gravity=(0, 1))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(InvalidInputError, match="`base_pose`: must be a 4x4"):
        rodplan.Rod(weight=1.0, base_pose=bad)


# ---------------------------------------------------------------- beam theory
def cantilever(ratio, EI=9.8e-3, L=0.5):
    """The free-end equilibrium (tip wrench mu(L) = 0) of a rod with w L^3 / (E I) = ratio,
    base horizontal: (rod, a, tip deflection / (w L^4 / (8 E I)))."""
    w = ratio * EI / L**3
    rod = rodplan.Rod((EI / 1.3, EI, EI), 0.0, L, weight=w)
    sc = np.array([EI / L] * 3 + [EI / L**2] * 3)

    def tip_wrench(x):
        return rod.equilibrium(x * sc, n=2).mu[-1] / sc

    x = fsolve(tip_wrench, rod.weight_wrench() / sc, xtol=1e-13)
    assert np.abs(tip_wrench(x)).max() < 1e-12
    a = x * sc
    eq = rod.equilibrium(a)
    return rod, a, eq, -eq.tip[2, 3] / (w * L**4 / (8 * EI))


def test_cantilever_deflects_as_beam_theory_for_small_loads():
    """The steel wire of the README (E I = 9.8e-3 N m^2, L = 0.5 m) as a cantilever: its tip
    deflection tends to w L^4 / (8 E I) as w -> 0, with a relative error of second order in
    the load (slope of log|error| against log(load) in [1.9, 2.1]), 5e-4 at w L^3/(EI) = 0.2;
    it is stable, and its base wrench tends to the weight's own, a_w = (L^2/2 e1 x w, L w),
    with a relative difference of second order."""
    ratios = np.array([0.2, 0.1, 0.05, 0.025])
    errs, a_errs = [], []
    for r in ratios:
        rod, a, eq, d = cantilever(r)
        assert eq.stable
        errs.append(abs(d - 1.0))
        a_errs.append(np.abs(a - rod.weight_wrench()).max() / np.abs(rod.weight_wrench()).max())
    slope = np.polyfit(np.log(ratios), np.log(errs), 1)[0]
    assert 1.9 < slope < 2.1, (errs, slope)
    assert errs[0] < 6e-4
    # the exact free-end wrench differs from the straight rod's at second order: the moment
    # arm shortens by O(deflection^2)
    assert np.polyfit(np.log(ratios), np.log(a_errs), 1)[0] == pytest.approx(2.0, abs=0.1)


# ---------------------------------------------------------------- the discrete rod
def test_discrete_rod_with_weight_matches_the_kernel_at_second_order():
    """The discrete rod with the weight's potential (its own derivatives, no kernel code):
    its frames approach rodplan's at the segment midpoints at second order in h, and its tip
    multiplier approaches the tip cut's force F(L) = f(0) - w L, also at second order (both
    errors fall by 3.5 to 4.5 per halving of h, N = 16, 32, 64)."""
    c, L = C_ANISO, 0.8
    rod = rodplan.Rod(c, 0.0, L, weight=2.5, gravity=(0.2, -0.3, -1.0), base_pose=TILT)
    a = np.array([0.3, 1.0, -0.5, 0.4, 0.8, 2.0])
    assert rod.is_stable(a)
    errs, ferrs = [], []
    for n in (16, 32, 64):
        d = DiscreteRod(c, L, n, rod.load).solve(a, n_eig=4)
        ref = rod.equilibrium(a, n=2 * n + 1).frames[1::2, :3, :3]
        errs.append(np.abs(d.frames - ref).max())
        ferrs.append(np.linalg.norm(d.force - (a[3:] - rod.load * L)))
        assert d.stable
    assert 3.5 < errs[0] / errs[1] < 4.5 and 3.5 < errs[1] / errs[2] < 4.5, errs
    assert 3.5 < ferrs[0] / ferrs[1] < 4.5 and 3.5 < ferrs[1] / ferrs[2] < 4.5, ferrs


def test_discrete_derivatives_with_weight_match_finite_differences():
    """The weight's gradient and Hessian in the discrete rod (theta coordinates)."""
    rng = np.random.default_rng(11)  # the state of the weightless rod's own test
    n = 5
    dr = DiscreteRod(C_ANISO, length=1.3, n_segments=n, load=(0.5, -1.0, 2.0))
    from discrete_rod import exp_so3

    frames = exp_so3(0.6 * rng.normal(size=(n, 3)))
    R_tip = exp_so3(rng.normal(size=3))
    lam = rng.normal(size=3) * 5
    E, grad, H, G = dr.derivatives(frames, R_tip, lam)

    def lagr(x):
        F = frames @ exp_so3(x.reshape(n, 3))
        return dr.energy(F, R_tip) - lam @ dr.tip_position(F)

    e = 1e-4
    Id = np.eye(3 * n) * e
    g_fd = np.array([(lagr(Id[i]) - lagr(-Id[i])) / (2 * e) for i in range(3 * n)])
    H_fd = np.array([[(lagr(Id[i] + Id[j]) - lagr(Id[i] - Id[j]) - lagr(Id[j] - Id[i])
                       + lagr(-Id[i] - Id[j])) / (4 * e * e) for j in range(3 * n)]
                     for i in range(3 * n)])
    assert E == pytest.approx(dr.energy(frames, R_tip), rel=1e-13)
    assert np.abs(grad - G.T @ lam - g_fd).max() < 1e-7 * np.abs(g_fd).max()
    assert np.abs(H - H_fd).max() < 1e-5 * np.abs(H_fd).max()


#: the loads (w L^3 / c) and base poses of the comparison
LOADS = (0.5, 1.0, 2.0)
POSES = {"horizontal": np.eye(4), "tilted": TILT, "down": DOWN}


def _weight_records(rng, loads, poses, k_uniform, k_small, k_tensile, k_near, n_segments,
                    pool_size=20000):
    records = []
    for w in loads:
        for name in poses:
            kw = dict(weight=w, gravity=(0.0, 0.0, -1.0), base_pose=POSES[name])
            for _, a in sample_configurations(C_ANISO, rng, k_uniform, k_small, k_tensile,
                                              k_near, weight_kw=kw, pool_size=pool_size):
                records.append(compare(C_ANISO, a, n_segments=n_segments, weight_kw=kw))
    return records


def test_discrete_hessian_agrees_with_the_verdict_with_weight():
    """The constrained energy Hessian of the discrete rod (elastic + weight) is positive
    definite exactly where Theorem 7 with weight says stable, and its Morse index is the
    number of conjugate points: a default subset (two loads, two base poses; N = 128, as the
    tensile samples, |f| ~ 80, need it for the discrete shape to be within 0.05 rad)."""
    rng = np.random.default_rng(14)
    records = _weight_records(rng, (1.0, 2.0), ("horizontal", "tilted"), 1, 1, 1, 2, 128, 3000)
    check_records(records)
    s = summarise(records)
    assert s["compared"] >= 12 and s["stable"] >= 4 and s["unstable"] >= 4, s


@pytest.mark.slow
def test_discrete_hessian_sweep_with_weight():
    """>= 200 compared configurations: loads w L^3 / c in {0.5, 1, 2} x base poses
    {horizontal, tilted, down} x (10 uniform, 6 small-force, 6 tensile, 8 near-stable)
    candidates; N = 128 (against N = 64), doubled up to 512 where needed."""
    rng = np.random.default_rng(1414)
    records = _weight_records(rng, LOADS, tuple(POSES), 10, 6, 6, 8, 128)
    check_records(records)
    s = summarise(records)
    assert s["compared"] >= 200 and s["stable"] >= 60 and s["unstable"] >= 60, s


# ---------------------------------------------------------------- problem files
STEEL_WIRE = __file__.replace("tests/test_gravity.py", "docs/steel_wire.yaml")


def _wire(**change) -> dict:
    import yaml

    with open(STEEL_WIRE) as fh:
        d = yaml.safe_load(fh)
    for path, value in change.items():
        node = d
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[k]
        if value is None:
            node.pop(keys[-1])
        else:
            node[keys[-1]] = value
    return d


def test_steel_wire_problem():
    """rod.density with the material and radius gives the weight rho pi r^2 g0 (0.0605 N/m for
    the steel wire, w L^3 / (E I) = 0.77), gravity and base_pose reach the Rod; rod.weight gives
    the same rod. The start, the weight's own base wrench, is stable."""
    from rodplan.problem import problem_from_dict

    p = problem_from_dict(_wire(), check_states=False)
    w = 7850 * np.pi * 0.0005**2 * 9.80665
    assert p.rod.weight == pytest.approx(w, rel=1e-15)
    assert p.rod.weight == pytest.approx(0.0605, abs=1e-4)
    assert p.rod.weight * 0.5**3 / p.rod.stiffness[1] == pytest.approx(0.77, abs=0.005)
    assert np.allclose(p.start, p.rod.weight_wrench(), atol=1e-6)
    assert p.rod.is_stable(p.start)
    q = problem_from_dict(_wire(rod__density=None, rod__weight=float(w),
                                base_pose={"quaternion": [0.0, 0.0, 0.38268343, 0.92387953]}),
                          check_states=False)
    assert q.rod.weight == p.rod.weight
    # a turn about the vertical leaves gravity along -z of the base frame
    assert np.allclose(q.rod.load, p.rod.load, atol=1e-12)


@pytest.mark.parametrize("change, key", [
    (dict(rod__density=-1.0), "rod.density"),
    (dict(rod__weight=0.06), "rod.density"),  # both given
    (dict(gravity=[0, 0, 0]), "gravity"),
    (dict(gravity="down"), "gravity"),
    (dict(rod__density=None, rod__weight="heavy"), "rod.weight"),
])
def test_bad_weight_keys_are_one_line_errors(change, key):
    from rodplan import ProblemError
    from rodplan.problem import problem_from_dict

    with pytest.raises(ProblemError) as e:
        problem_from_dict(_wire(**change), check_states=False)
    msg = str(e.value)
    assert msg.startswith(key + ":") and "\n" not in msg, msg


def test_density_needs_a_radius():
    from rodplan import ProblemError
    from rodplan.problem import problem_from_dict

    d = _wire(rod__material=None, rod__radius=0.0)
    d["rod"]["stiffness"] = [1.0, 1.0, 1.0]
    with pytest.raises(ProblemError, match=r"^rod.radius: must be > 0 with rod.density"):
        problem_from_dict(d, check_states=False)


@pytest.mark.parametrize("text", ["-1", "heavy", "nan"])
def test_experiment_weight_option_is_checked(tmp_path, capsys, text):
    from rodplan.cli import main

    out = tmp_path / "o"
    assert main(["experiment", "connection", "--weight", text, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"rodplan: --weight: must be a finite number >= 0, got {text!r}\n", err
    assert not out.exists()


def test_bad_weight_in_a_plan_is_one_line(tmp_path, capsys):
    import yaml

    from rodplan.cli import main

    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(_wire(gravity=[0, 0, 0])))
    assert main(["plan", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rodplan: gravity: must be three finite numbers, not all zero, got")
    assert err.count("\n") == 1 and not (tmp_path / "o").exists()


@pytest.mark.slow
def test_equilibria_at_with_weight():
    """equilibria_at on a rod with weight (the tip map of the normalised rod keeps the load
    w L^3 / max(c)): the stable equilibrium a tip came from is found again, and every answer
    reaches the tip and is stable."""
    rod = rodplan.Rod(C_ANISO, 0.0, 0.7, weight=2.0, base_pose=TILT)
    a = POINTS[0] / np.r_[0.7, 0.7, 0.7, 0.49, 0.49, 0.49]
    assert rod.is_stable(a)
    b = rod.tip(a)
    E = rod.equilibria_at(b, count=4)
    assert len(E) >= 1
    assert min(np.abs(e - a).max() for e in E) < 1e-6 * np.abs(a).max()
    for e in E:
        assert rod.equilibrium(e).stable
        assert np.abs(rod.tip(e) - b).max() < 1e-7


def test_strain_limit_with_weight():
    """The surface strain of the strain limit, from the centre line alone, with the weight's
    moment (taskspace.StrainLimit with ``load``): against the kernel's strains at the nodes
    (radius x |(u2, u3)|), to the trapezoidal rule's accuracy (1e-4 at 51 nodes); without the
    load the same formula is wrong by far more."""
    from rodplan.taskspace import STRAIN_NODES, StrainLimit

    c = (0.8, 1.0, 1.0)
    rod = rodplan.Rod(c, 0.01, 0.7, weight=4.0, gravity=(0.2, -0.3, -1.0), base_pose=TILT)
    A = POINTS / np.r_[0.7, 0.7, 0.7, 0.49, 0.49, 0.49]
    pos = rod.centre_lines(A, STRAIN_NODES, rtol=1e-10)
    heavy = StrainLimit(0.01, c, 1.0, load=tuple(rod.load), length=rod.length)
    light = StrainLimit(0.01, c, 1.0)
    for k, a in enumerate(A):
        eq = rod.equilibrium(a, n=STRAIN_NODES)
        exact = 0.01 * np.max(np.hypot(eq.strain[:, 1], eq.strain[:, 2]))
        got = heavy.strains(a[None], pos[k][None])[0][0]
        wrong = light.strains(a[None], pos[k][None])[0][0]
        assert got == pytest.approx(exact, rel=1e-4)
        assert abs(wrong - exact) > 100 * abs(got - exact)


def test_verdict_near_a_zero_with_weight():
    """With a load across the rod a = 0 is in the chart (the rod hangs from the tip gripper,
    curved by its weight): the verdict along a -> 0 does not change (here stable, for three
    loads and five directions), and the discrete rod's Hessian agrees at a = 0."""
    rng = np.random.default_rng(0)
    D = rng.normal(size=(5, 6))
    for w in (0.1, 1.0, 2.0):
        rod = rodplan.Rod(C_ANISO, weight=w)
        V = rod.is_stable(np.concatenate([e * D for e in (1e-1, 1e-3, 1e-5, 1e-7)]))
        assert np.all(V == V[0]) and rod.is_stable(np.zeros(6)) == V[0]
    recs = [compare(C_ANISO, np.zeros(6), n_segments=64, weight_kw=dict(weight=1.0))]
    check_records(recs)
    assert not recs[0]["excluded"] and recs[0]["discrete_stable"]
