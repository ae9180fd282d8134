"""The planar rod (paper section 3): mechanics against theory and independent computations,
collision against matplotlib's polygon test and dense sampling, and the command line.

Independent references: the paper's identities (eq. (9), the Lagrangian structure), Euler's
clamped-clamped buckling loads, the closed-form elastica (Jacobi elliptic functions,
scipy.special), the 3-D kernel (rodplan.Rod) on planar shapes, finite differences, the
discretised planar rod of tests/planar_discrete.py (constrained Hessian; no rodplan) and the
discretised 3-D rod of tests/discrete_rod.py.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml
from planar_discrete import DiscreteRod as PlanarDiscrete
from planar_discrete import continuous_shape
from scipy.optimize import brentq
from scipy.special import ellipeinc, ellipj

import rodplan
from rodplan.cli import main
from rodplan.mechanics import planar_kernel as pk
from rodplan.mechanics.planar import PlanarRod
from rodplan.planar_problem import embed

ROOT = os.path.join(os.path.dirname(__file__), "..")
FIG3 = os.path.join(ROOT, "configs", "figure3.yaml")
BOX = np.array([2 * np.pi, 100.0, 100.0])


def _kernel(a, c=1.0, opts=pk.OPT_VERDICT | pk.OPT_FULL | pk.OPT_LOCATE, t=None, rtol=1e-9):
    t = np.empty(0) if t is None else t
    yo = np.empty((len(t), pk.NY))
    ye = np.empty(pk.NY)
    info = np.zeros(4)
    conj = np.empty(16)
    st = pk.integrate(np.asarray(a, float), 1.0 / c, rtol, rtol * 1e-3, opts, t, yo, ye, info,
                      conj)
    return st, conj[: int(info[3])], yo, ye


# ---- theory ----
def test_lagrangian_plane_and_planar_block_of_the_3d_system():
    """J^T P is symmetric along the rod (P = M + K J / 2), and the planar J is the in-plane
    block (rows and columns 3, 4, 5) of the 3-D kernel's J(1) at the embedded point."""
    a = np.array([2.3, -17.0, 8.0])
    t = np.linspace(0, 1, 11)
    _, _, yo, ye = _kernel(a, opts=0, t=t)
    X, Y = np.empty((3, 3)), np.empty((3, 3))
    for y in yo[1:]:
        pk.lagrangian_frame(y, 1.0, 1.0, 1.0, X, Y)
        S = X.T @ Y
        assert np.abs(S - S.T).max() < 1e-9 * np.abs(S).max()
    J3 = rodplan.Rod((1.7, 1.0, 1.0)).equilibrium(embed(a)[0]).jacobian
    Jp = ye[pk.I_J:pk.I_J + 9].reshape(3, 3)
    assert np.abs(J3[2:5, 2:5] - Jp).max() < 1e-7 * np.abs(Jp).max()
    # the blocks decouple: in-plane columns have no out-of-plane rows
    assert np.abs(J3[[0, 1, 5]][:, 2:5]).max() < 1e-9


@pytest.mark.parametrize("c", [1.0, 2.5])
def test_equation_9_along_solutions(c):
    """2 k'' + k^3 = lambda k with lambda = mu3(0)^2 + 2 mu1(0) (paper, c = 1); in our chart
    and with stiffness c: k = m / c and lambda = (a1 / c)^2 + 2 a2 / c, constant along the rod
    (checked on the states) and the ODE itself (central differences of the curvature)."""
    rod = PlanarRod(stiffness=c)
    for a in ([3.0, -20.0, 5.0], [-1.5, 40.0, -30.0], [5.0, 10.0, 0.0]):
        a = np.array(a) * [c, c, c]
        e = rod.equilibrium(a, n=4001)
        lam0 = (a[0] / c) ** 2 + 2 * a[1] / c
        m, f1 = e.mu[:, 0], e.mu[:, 1]
        lam = (m / c) ** 2 + 2 * f1 / c
        assert np.abs(lam - lam0).max() < 1e-7 * (1 + abs(lam0))
        k = e.curvature
        ds = e.s[1] - e.s[0]
        kdd = (k[2:] - 2 * k[1:-1] + k[:-2]) / ds**2
        resid = 2 * kdd + k[1:-1] ** 3 - lam0 * k[1:-1]
        scale = np.abs(lam0 * k).max() + np.abs(k).max() ** 3
        assert np.abs(resid).max() < 1e-4 * scale


def _second_clamped_root() -> float:
    """The antisymmetric clamped-clamped mode: tan(x / 2) = x / 2, x in (2 pi, 3 pi)."""
    return brentq(lambda x: math.tan(x / 2) - x / 2, 2 * math.pi + 0.1, 3 * math.pi - 0.1)


@pytest.mark.parametrize("c", [1.0, 2.0])
def test_straight_rod_buckles_at_the_clamped_clamped_euler_load(c):
    """The straight rod under compression F (a = (0, -F, 0), the abnormal set: the kernel's
    count with the axial direction an exact eigenvalue -1 of U) has its first conjugate point
    where F t^2 = 4 pi^2 c, the second where F t^2 = x2^2 c (tan(x2/2) = x2/2): stable for
    F < 4 pi^2 c, not above. The chart itself excludes the straight rod."""
    euler = 4 * math.pi**2 * c
    st, conj, _, _ = _kernel([0.0, -0.97 * euler, 0.0], c)
    assert st == pk.STABLE and len(conj) == 0
    for F in (1.03 * euler, 100.0 * c, 300.0 * c):
        st, conj, _, _ = _kernel([0.0, -F, 0.0], c)
        omega = math.sqrt(F / c)
        expected = [x / omega for x in (2 * math.pi, _second_clamped_root()) if x / omega <= 1]
        assert st == pk.UNSTABLE
        assert len(conj) >= len(expected)
        # located to 1e-4 here: the axial direction's eigenvalue sits at -1 throughout, next
        # to the crossing one, where the closed-form eigenvalues lose digits
        assert np.abs(conj[: len(expected)] - expected).max() < 1e-4
    rod = PlanarRod(stiffness=c)
    assert not rod.in_chart([0.0, -10.0, 0.0]) and not rod.is_stable([0.0, -10.0, 0.0])


@pytest.mark.parametrize("m, F", [(1.0, 5.0), (3.0, 20.0), (-4.0, 30.0), (6.0, 60.0)])
def test_closed_form_inflectional_elastica(m, F):
    """c theta'' = -F sin theta (a = (m, -F, 0), compression along x), theta(0) = 0,
    theta'(0) = m / c: sin(theta / 2) = k sn(w s, k), w = sqrt(F / c), k = m / (2 sqrt(c F)),
    x = -s + 2 E(am(w s), k) / w, y = 2 k (1 - cn(w s, k)) / w."""
    c = 1.3
    rod = PlanarRod(stiffness=c)
    e = rod.equilibrium([m, -F, 0.0], n=201)
    w = math.sqrt(F / c)
    k = m / (2 * math.sqrt(c * F))
    assert abs(k) < 1
    sn, cn, _, ph = ellipj(w * e.s, k * k)
    x = -e.s + 2 * ellipeinc(ph, k * k) / w
    y = 2 * k * (1 - cn) / w
    assert np.abs(e.positions[:, 0] - x).max() < 1e-8
    assert np.abs(e.positions[:, 1] - y).max() < 1e-8
    assert np.abs(np.sin(e.angles / 2) - k * sn).max() < 1e-8


def test_3d_kernel_agrees_on_planar_shapes():
    """rodplan.Rod with c2 = c3 = c (any c1) at (0, 0, m, f1, f2, 0): the same centre line in
    z = 0, tip, energy and tip Jacobian."""
    rng = np.random.default_rng(5)
    for c, L in ((1.0, 1.0), (2.0, 0.6)):
        rod, rod3 = PlanarRod(c, 0.0, L), rodplan.Rod((0.7 * c, c, c), 0.0, L)
        for a in rng.uniform(-1, 1, (4, 3)) * BOX * [c / L, c / L**2, c / L**2] * 0.5:
            e, e3 = rod.equilibrium(a, n=41), rod3.equilibrium(embed(a)[0], n=41)
            assert np.abs(e3.positions[:, :2] - e.positions).max() < 1e-8 * L
            assert np.abs(e3.positions[:, 2]).max() < 1e-12
            th = e.tip[2]
            R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
            assert np.abs(e3.tip[:2, :2] - R).max() < 1e-8
            assert abs(e3.energy - e.energy) < 1e-8 * (1 + abs(e.energy))
            D3 = np.vstack([(e3.tip[:3, :3] @ e3.jacobian[3:, 2:5])[:2], e3.jacobian[2, 2:5]])
            assert np.abs(D3 - e.jacobian).max() < 1e-6 * np.abs(e.jacobian).max()


def test_tip_jacobian_against_finite_differences():
    rod = PlanarRod(stiffness=1.5, length=0.8)
    rng = np.random.default_rng(2)
    cases = [(rod, a) for a in rng.uniform(-1, 1, (5, 3)) * [5.0, 60.0, 60.0]]
    # a point whose columns of (M; J) grow past RENORM_MAX: the verdict's renormalised frame
    # is turned back into the Jacobian at the end
    big = np.array([0.5, 300.0, 10.0])
    _, _, _, ye = _kernel(big, 1.0, opts=0)
    assert np.abs(ye[pk.I_M:pk.I_Q]).max() > pk.RENORM_MAX
    cases.append((PlanarRod(), big))
    for r, a in cases:
        D = r.equilibrium(a).jacobian
        h = 1e-5 * np.array([1.0, 10.0, 10.0])
        fd = np.column_stack([(r.tip(a + h[j] * np.eye(3)[j]) - r.tip(a - h[j] * np.eye(3)[j]))
                              / (2 * h[j]) for j in range(3)])
        assert np.abs(fd - D).max() < 1e-6 * (1 + np.abs(D).max())


def test_length_scaling_is_exact():
    rod1, rodL = PlanarRod(2.0, 0.0, 1.0), PlanarRod(2.0, 0.0, 0.5)
    a = np.array([1.2, -30.0, 12.0])  # physical point of the length-0.5 rod
    au = a * [0.5, 0.25, 0.25]
    e1, eL = rod1.equilibrium(au), rodL.equilibrium(a)
    assert np.abs(eL.positions - 0.5 * e1.positions).max() < 1e-12
    assert abs(eL.energy - e1.energy / 0.5) < 1e-9
    assert eL.stable == e1.stable
    assert np.allclose(np.asarray(eL.conjugate_points), 0.5 * np.asarray(e1.conjugate_points))


# ---- planar stability is not 3-D stability restricted to the plane ----
def test_planar_stability_differs_from_3d_stability_on_planar_shapes():
    """With c2 = c3 the 3-D Jacobi system at a planar point splits into the in-plane block
    (the planar system) and an out-of-plane one, so the 3-D conjugate points are the planar
    ones plus out-of-plane ones: 3-D stable implies planar stable, never the converse
    (over 300 samples of the box), and the planar conjugate points are among the 3-D ones.
    The example a = (2.782, 5.071, -37.952): planar stable (independently, the discrete planar
    rod's constrained Hessian is positive definite), 3-D unstable at t = 0.943 (the discrete
    3-D rod has a negative direction): it buckles out of its plane, which a planar rod cannot."""
    rod, rod3 = PlanarRod(), rodplan.Rod((1.0, 1.0, 1.0))
    A = np.random.default_rng(0).uniform(-BOX, BOX, (300, 3))
    sp, s3 = rod.is_stable(A), rod3.is_stable(embed(A))
    assert not np.any(s3 & ~sp)
    assert np.sum(sp & ~s3) > 50
    for a in A[:20]:
        cp = rod.equilibrium(a).conjugate_points
        c3 = rod3.equilibrium(embed(a)[0]).conjugate_points
        for t in cp:
            assert np.min(np.abs(np.asarray(c3) - t)) < 1e-4
    a = np.array([2.782, 5.071, -37.952])
    assert rod.is_stable(a) and not rod3.is_stable(embed(a)[0])
    assert rod3.equilibrium(embed(a)[0]).conjugate_points[0] == pytest.approx(0.943, abs=2e-3)
    margin, ok = PlanarDiscrete(N=200).stability_margin(a)
    assert ok and margin > 0.5
    from discrete_rod import DiscreteRod as Discrete3D

    d3 = Discrete3D((1.0, 1.0, 1.0), 1.0, 64).solve(embed(a)[0])
    assert d3.n_negative >= 1


# ---- against the independent discretised planar rod ----
def _discrete_cases(n: int, seed: int):
    """(a, c, L) over the paper's box scaled to c and L (m ~ c / L, f ~ c / L^2)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        c, L = ((1.0, 1.0), (2.5, 1.0), (1.0, 0.7))[i % 3]
        out.append((rng.uniform(-BOX, BOX) * [c / L, c / L**2, c / L**2], c, L))
    return out


def _compare_with_discrete(cases, N, margin_min):
    compared, disagree = 0, []
    for a, c, L in cases:
        mu, ok = PlanarDiscrete(c, L, N).stability_margin(a)
        if not ok or abs(mu) < margin_min * c / L**2:
            continue  # no discrete equilibrium nearby, or too close to the boundary
        compared += 1
        if (mu > 0) != PlanarRod(c, 0.0, L).is_stable(a):
            disagree.append((a.tolist(), c, L, mu))
    return compared, disagree


def test_verdict_against_discrete_planar_rod_small():
    compared, disagree = _compare_with_discrete(_discrete_cases(24, 11), N=100, margin_min=0.5)
    assert compared >= 18
    assert disagree == []


@pytest.mark.slow
def test_verdict_against_discrete_planar_rod():
    """>= 200 configurations (three stiffness/length pairs) at N = 300 segments."""
    compared, disagree = _compare_with_discrete(_discrete_cases(240, 12), N=300, margin_min=0.05)
    assert compared >= 200
    assert disagree == []


def test_equilibria_at_returns_stable_points_with_the_tip():
    rod = PlanarRod(stiffness=1.0)
    b = np.array([0.6, 0.1, 0.5])
    E = rod.equilibria_at(b, count=3, rng=1)
    assert len(E) >= 2
    for a in E:
        e = rod.equilibrium(a)
        r = e.tip - b
        r[2] = np.angle(np.exp(1j * r[2]))
        assert e.stable and np.abs(r).max() < 1e-8
        # an independent integration has the same tip
        _, x, y, th = continuous_shape(a, s_eval=[1.0])
        assert abs(x[0] - e.tip[0]) < 1e-8 and abs(y[0] - e.tip[1]) < 1e-8


# ---- collision ----
def test_planar_obstacle_distances_against_dense_sampling():
    """The exact chord-obstacle distance against 4001 points on the chord: matplotlib's
    point-in-polygon test and point-edge distances in numpy (circles: |x - c| - R)."""
    from matplotlib.path import Path

    from rodplan.collision import planar as cp

    rng = np.random.default_rng(3)
    obs = [cp.PlanarObstacle.circle(0.2, [0.1, 0.3]),
           cp.PlanarObstacle.box([0.4, 0.2], [-0.2, -0.1], 0.7),
           cp.PlanarObstacle.polygon([[0.3, -0.4], [0.8, -0.3], [0.5, 0.0], [0.6, -0.25]])]
    checker = cp.PlanarCollision(0.0, 1.0, obs)
    kind, V, start, R, _, _ = checker._args()
    t = np.linspace(0, 1, 4001)[:, None]
    for _ in range(200):
        P = np.zeros((2, 3))
        P[:, :2] = rng.uniform(-1, 1, (2, 2))
        X = P[0, :2] * (1 - t) + P[1, :2] * t
        for o, ob in enumerate(obs):
            d = cp._seg_obstacle_dist(P, 0, kind[o], V, start[o], start[o + 1], R[o])
            if ob.kind == "circle":
                ref = np.min(np.linalg.norm(X - ob.vertices[0], axis=1)) - ob.radius
            else:
                W = ob.vertices
                if Path(W).contains_points(X).any():
                    ref = 0.0
                else:
                    E0, E1 = W, np.roll(W, -1, axis=0)
                    D = E1 - E0
                    u = np.clip(np.einsum("pej,ej->pe", X[:, None] - E0, D) / (D * D).sum(1),
                                0, 1)
                    Q = E0 + u[..., None] * D
                    ref = np.min(np.linalg.norm(X[:, None] - Q, axis=2))
            assert abs(max(d, 0.0) - max(ref, 0.0)) < 2e-4 or (d <= 0 and ref <= 0)


def test_planar_self_collision_and_obstacle_reasons():
    from rodplan.collision import planar as cp
    from rodplan.planar_problem import PlanarFreeConf

    rod = PlanarRod(stiffness=1.0, radius=0.02)
    # a full loop (m = 2 pi + a little: the rod crosses itself near the base)
    fc = PlanarFreeConf(rod, cp.PlanarCollision(0.02, 1.0, []))
    e = rod.equilibrium([6.6, 0.0, 0.0])
    assert e.stable
    assert "self-collision" in fc.check([6.6, 0.0, 0.0]).reason
    assert fc.check([3.0, 0.0, 0.0]).ok
    fc = PlanarFreeConf(rod, cp.PlanarCollision(0.02, 1.0, [
        cp.PlanarObstacle.box([0.1, 0.1], [0.5, 0.0])]))
    res = fc.check([0.1, 1.0, 0.0])
    assert not res.ok and "obstacle 0 (box)" in res.reason
    ok, _ = fc.check_batch(np.array([[0.1, 1.0, 0.0], [6.0, 0.0, 0.0]]))
    assert ok.tolist() == [False, True]


# ---- the command line ----
def test_the_readme_planar_example_loads():
    """The README's planar problem-file example is a valid planar problem (states checked)."""
    import re

    from rodplan.planar_problem import PlanarProblem
    from rodplan.problem import problem_from_dict

    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    (block,) = [b for b in re.findall(r"^```yaml\n(.*?)^```", text, re.S | re.M)
                if "planar: true" in b]
    p = problem_from_dict(yaml.safe_load(block))
    assert isinstance(p, PlanarProblem) and len(p.obstacles) == 3



def test_figure3_plan_same_gripper_pose_two_equilibria(tmp_path):
    """The paper's Fig. 3: the plan starts and ends with the moving gripper in the same pose
    while the rod's equilibria differ; outputs in the planar format; rodplan show draws it."""
    out = str(tmp_path / "fig3")
    assert main(["plan", FIG3, "--out", out, "--quiet", "--time", "5"]) == 0
    rows = open(os.path.join(out, "path.csv")).read().splitlines()
    assert rows[0] == "s,waypoint,a1,a2,a3"
    P = np.array([r.split(",") for r in rows[1:]], float)
    tum = np.loadtxt(os.path.join(out, "gripper.tum"), comments="#")
    assert len(tum) == len(P)
    assert np.abs(tum[:, 3]).max() == 0.0 and np.abs(tum[:, 4:6]).max() == 0.0  # z, qx, qy
    assert np.abs(tum[0, 1:] - tum[-1, 1:]).max() < 1e-8  # same gripper pose ...
    assert np.linalg.norm(P[0, 2:] - P[-1, 2:]) > 1.0  # ... different equilibria
    prob = yaml.safe_load(open(FIG3))
    assert np.allclose(P[0, 2:], prob["start"]) and np.allclose(P[-1, 2:], prob["goal"])
    rod = PlanarRod(1.0, 0.01)
    idx = np.linspace(0, len(P) - 1, 12).astype(int)
    assert all(rod.equilibrium(P[i, 2:]).stable for i in idx)
    q = rod.tip(P[idx, 2:])
    assert np.abs(q[:, :2] - tum[idx, 1:3]).max() < 1e-8
    assert np.abs(2 * np.arctan2(tum[idx, 6], tum[idx, 7]) - q[:, 2]).max() < 1e-8
    shapes = np.load(os.path.join(out, "shapes.npz"))["positions"]
    assert shapes.shape[0] == len(P) and np.abs(shapes[..., 2]).max() == 0.0
    assert main(["show", out]) == 0
    assert os.path.getsize(os.path.join(out, "storyboard.png")) > 10000


@pytest.mark.parametrize("change, key", [
    ({"rod": {"planar": True, "stiffness": [1.0, 1.0, 1.0], "radius": 0.0}}, "rod.stiffness"),
    ({"start": [0, 0, 1.0, 0, 0, 0]}, "start"),
    ({"obstacles": [{"type": "sphere", "radius": 0.1, "position": [0, 0, 0]}]},
     "obstacles[0].type"),
    ({"base_pose": {"position": [0, 0, 0]}}, "base_pose"),
    ({"local_connection": "B"}, "local_connection"),
    ({"goal": [0.0, -10.0, 0.0]}, "goal"),  # the straight rod: outside the chart
])
def test_bad_planar_input_is_one_line_exit_2(tmp_path, capsys, change, key):
    data = yaml.safe_load(open(FIG3))
    data.update(change)
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(data))
    if key == "goal":  # rodplan check reports it (exit 1), rodplan plan refuses it (exit 2)
        assert main(["check", str(f)]) == 1
        assert "goal: invalid: outside the chart" in capsys.readouterr().out
    assert main(["plan", str(f), "--out", str(tmp_path / "o")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"rodplan: {key}")


def test_bad_planar_input_in_a_fresh_process(tmp_path):
    """One line on stderr, exit status 2, no traceback, from the console entry point."""
    data = yaml.safe_load(open(FIG3))
    data["start"] = [0, 0, 1.0, 0, 0, 0]
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(data))
    cmd = [sys.executable, "-c", "import sys; from rodplan.cli import main; sys.exit(main())",
           "plan", str(f)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert r.stderr.strip() == ("rodplan: start: a planar rod's chart point must be 3 numbers "
                                "[m, f1, f2], got [0, 0, 1.0, 0, 0, 0]")


def test_equilibria_at_refuses_a_newton_step_whose_integration_fails(monkeypatch):
    """A damped Newton step can leap to a point the integration cannot finish (found by the
    README's unseeded call in a fresh-check: a = (-1.0, 6.2e6, -1181)); that step is refused as
    an unstable one is: with every third candidate replaced by that point (whose integration is
    made to fail), the search still ends and returns stable equilibria with the tip."""
    from rodplan.errors import IntegrationError
    from rodplan.mechanics import planar

    rod = PlanarRod(stiffness=1.0)
    far = np.array([-1.0031597142915671, 6151215.893463553, -1180.5121403646622])
    is_stable = rod.is_stable

    def fails_far(a):  # whether the integration fails there depends on the build: make it
        if np.array_equal(np.asarray(a, dtype=float), far):
            raise IntegrationError(f"integration failed for a = {far.tolist()}")
        return is_stable(a)

    monkeypatch.setattr(rod, "is_stable", fails_far)
    assert planar._stable_iterate(rod, far) is False
    real = planar._stable_iterate
    calls = []

    def every_third_leaps(r, a):
        calls.append(1)
        return real(r, far) if len(calls) % 3 == 1 else real(r, a)

    monkeypatch.setattr(planar, "_stable_iterate", every_third_leaps)
    b = np.array([0.8, 0.0, 0.0])
    E = rod.equilibria_at(b, count=2, rng=0)
    assert len(calls) > 3 and len(E) >= 1
    for a in E:
        e = rod.equilibrium(a)
        r = e.tip - b
        r[2] = np.angle(np.exp(1j * r[2]))
        assert e.stable and np.abs(r).max() < 1e-8
