"""The milestone sampler's proposal: the Gaussian of the stable samples (planning/metric.py),
mixed with uniform draws of the box (planning/validity.py, BatchValidStateSampler)."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from rodplan import load_problem
from rodplan.freeconf import FreeConf
from rodplan.mechanics import Rod
from rodplan.planning._ompl import ob
from rodplan.planning.metric import PROPOSAL_SHARE, Proposal, chart_scale, stable_proposal
from rodplan.planning.solve import _Run, check_resolution, seed_rngs
from rodplan.planning.validity import SAMPLE_BATCH, BatchValidStateSampler

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
H = np.array([2 * np.pi] * 3 + [100.0] * 3)


def test_draws_are_the_kernels_cut_to_the_box():
    """One centre: in a box far wider than the kernel the draws have its mean and variances;
    in a box that cuts it, the share kept is its mass in the box (a product of erf's), every
    draw inside. Two centres far apart: each gets half of the draws (binomial bound)."""
    rng = np.random.default_rng(3)
    mean = rng.normal(size=6)
    sd = np.array([1.0, 2.0, 0.5, 3.0, 1.5, 1.0])
    n = 40_000
    G = Proposal(mean[None, :], sd, np.full(6, 1e3)).draw(rng, n)
    assert len(G) == n
    assert np.all(np.abs(G.mean(axis=0) - mean) < 4.5 * sd / math.sqrt(n))
    # the sample variance's standard error is sd^2 sqrt(2 / n)
    assert np.all(np.abs(G.var(axis=0) - sd**2) < 4.5 * sd**2 * math.sqrt(2 / n))

    h = np.array([1.0, 3.0, 1.0, 2.0, 4.0, 2.5])
    G = Proposal(np.zeros((1, 6)), sd, h).draw(rng, n)
    p_in = math.prod(math.erf(hi / (si * math.sqrt(2))) for hi, si in zip(h, sd, strict=True))
    assert abs(len(G) / n - p_in) < 4.5 * math.sqrt(p_in * (1 - p_in) / n)
    assert np.all(np.abs(G) <= h)

    two = Proposal(np.array([[-50.0] + [0] * 5, [50.0] + [0] * 5]), np.ones(6), np.full(6, 100))
    G = two.draw(rng, n)
    assert len(G) == n and abs(np.mean(G[:, 0] > 0) - 0.5) < 4.5 * math.sqrt(0.25 / n)


def test_added_centres_are_the_samplers_own():
    P = Proposal(np.zeros((2, 6)), np.ones(6), np.full(6, 10.0))
    Q = P.copy()
    Q.add(np.ones((3, 6)))
    assert len(Q.centres) == 5 and len(P.centres) == 2
    assert np.all(Q.centres[2:] == 1.0)


def _sampler(problem_file="far.yaml", metric="stable", proposal=None, seed=0):
    problem = load_problem(os.path.join(CONFIGS, problem_file))
    run = _Run(problem, check_resolution(problem, None), seed_rngs(0), None, None, False,
               "PRM", metric)
    prop = run.proposal if proposal is None else proposal
    s = BatchValidStateSampler(run.si, run.checker, problem.half_widths,
                               np.random.default_rng(seed), run.chart, prop)
    return s, run, problem


def test_the_uniform_share_covers_the_whole_box():
    """A region that the Gaussian (a narrow one around 0) never reaches gets exactly the
    uniform share of the draws times its share of the box's volume: f1 > 90, a twentieth of
    the box, gets (1 - PROPOSAL_SHARE) / 20 of them (binomial bound), and the draws near 0
    are the Gaussian's."""
    narrow = Proposal(np.zeros((1, 6)), H * 0.01, H)
    s, _, _ = _sampler(proposal=narrow)
    A = np.vstack([s._draw(SAMPLE_BATCH)[0] for _ in range(300)])
    n = len(A)
    expected = (1 - PROPOSAL_SHARE) * (10.0 / 200.0)
    got = np.mean(A[:, 3] > 90.0)
    assert abs(got - expected) < 4.5 * math.sqrt(expected * (1 - expected) / n)
    near0 = np.mean(np.all(np.abs(A) < 0.05 * H, axis=1))
    # the Gaussian's mass within 5 of its standard deviations on every axis is ~1; the
    # uniform part adds 0.05^6 of the box
    assert near0 == pytest.approx(PROPOSAL_SHARE + (1 - PROPOSAL_SHARE) * 0.05**6, abs=0.01)


def test_the_learned_proposal_finds_stable_states_often():
    """For c = (1, 2, 0.6) about 1 % of the paper's box is stable; at least 40 % of the
    proposal's draws are (measured: about 70 %), by the full verdict."""
    rod = Rod((1, 2, 0.6), 0.0, 1.0)
    fc = FreeConf(rod)
    P = stable_proposal(rod, 2 * np.pi, 100.0, chart_scale(rod, 2 * np.pi, 100.0))
    rng = np.random.default_rng(11)
    G = P.draw(rng, 1000)
    U = rng.uniform(-H, H, (1000, 6))
    assert np.all(np.abs(G) <= H)
    assert fc.check_batch(G)[0].mean() > 0.4
    assert fc.check_batch(U)[0].mean() < 0.05


def test_samples_are_valid_and_the_chart_metric_has_no_proposal():
    s, run, problem = _sampler()
    assert run.proposal is not None
    state = ob.State(run.space)
    for _ in range(30):
        assert s.sample(state)
        r = problem.freeconf.check(run.chart.to_array(state))
        assert r.ok, r.reason
    _, plain, _ = _sampler(metric="chart")
    assert plain.proposal is None


def test_valid_uniform_candidates_become_centres_and_proposal_draws_do_not():
    """A proposal of one valid centre with a tiny kernel: all its draws are valid, and none
    of them (all within 1e-6 of the centre) is added; the uniform candidates that are valid
    are added, each valid by FREECONF alone."""
    s, run, problem = _sampler()
    c = run.proposal.centres[0]
    assert problem.freeconf.check(c).ok
    s.proposal = Proposal(c[None, :], np.full(6, 1e-9), problem.half_widths)
    state = ob.State(run.space)
    for _ in range(400):
        assert s.sample(state)
    added = s.proposal.centres[1:]
    assert len(added) > 0
    assert np.all(np.linalg.norm(added - c, axis=1) > 1e-3)
    assert all(problem.freeconf.check(a).ok for a in added)


def test_query_bias_samples_become_centres():
    """With a query, every QUERY_SHARE-th sample is drawn in a cube around its start or goal;
    those samples become centres too (inside the cube, valid)."""
    from rodplan.planning.validity import QUERY_SHARE

    s, run, problem = _sampler()
    s.near = [problem.start, problem.goal]
    n0 = len(s.proposal.centres)
    state = ob.State(run.space)
    sampled = []
    for _ in range(6 * QUERY_SHARE):
        assert s.sample(state)
        sampled.append(run.chart.to_array(state))
    added = s.proposal.centres[n0:]
    in_cube = [min(np.max(np.abs(a - q) * run.chart.w) for q in s.near) <= s.reach * (1 + 1e-12)
               for a in added]
    assert sum(in_cube) == 6  # one per QUERY_SHARE-th sample
    assert all(problem.freeconf.check(a).ok for a in added)


def test_bench_script_runs(capsys):
    """scripts/bench_proposal.py: one row per kind, the proposal's valid share the larger."""
    import importlib.util

    path = os.path.join(os.path.dirname(__file__), "..", "scripts", "bench_proposal.py")
    spec = importlib.util.spec_from_file_location("bench_proposal", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(["--candidates", "256", "--stiffness", "1,2,0.6"])
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    share = {r[1]: float(r[2].rstrip("%")) for r in rows}
    assert set(share) == {"uniform", "proposal"}
    assert share["proposal"] > 10 * share["uniform"]


def test_sample_near_a_state_outside_the_box():
    """OMPL's tree planners sample near their own states (``sampleNear``), and a state can lie
    outside the sampling box: with B-connection the last valid state of an edge is an
    equilibrium along the gripper's path, anywhere in the chart. The cube is then clipped to
    the box around the box's nearest point (as OMPL's RealVectorStateSampler clips): the
    sample is valid, inside the box and within the distance of that point in y (before, the
    cube's bounds crossed and numpy's uniform raised, which ended the plan)."""
    s, run, problem = _sampler()
    h = problem.half_widths
    near, out = ob.State(run.space), ob.State(run.space)
    # a valid state close to the box's wall in one coordinate, moved far beyond that wall
    V = []
    for _ in range(100):
        assert s.sample(out)
        V.append(run.chart.to_array(out))
    V = np.array(V)
    k, i = np.unravel_index(np.argmax(np.abs(V) / h), V.shape)
    a = V[k].copy()
    a[i] = np.sign(a[i]) * (h[i] + 40.0)
    run.chart.set_state(near, a)
    d = 0.05 * run.space.getMaximumExtent()
    c = np.clip(a, -h, h)
    assert np.all(np.abs((V[k] - c) * run.chart.w) <= d)  # a valid state in the clipped cube
    assert s.sampleNear(out, near, d)
    assert run.checker.error is None
    b = run.chart.to_array(out)
    assert np.all(np.abs(b) <= h)
    assert np.all(np.abs((b - c) * run.chart.w) <= d * (1 + 1e-12))
    assert bool(run.checker.check(b[None, :])[0])
