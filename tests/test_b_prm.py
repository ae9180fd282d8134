"""PRM with local connection B: the refinement of a B-edge stops where alpha from a gap's
left point does not lead to its right point (``motion.refine``), and every edge of a PRM path
is B-connected by the accurate continuation (``b_edge`` in full: ``b_connect`` at 1e-10, not
the planner's screened motion check). PRM's connection filter: tests/test_prm_filter.py.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import yaml

from rodplan.motion import Checker, b_edge
from rodplan.planning import plan
from rodplan.planning.solve import check_resolution
from rodplan.problem import load_problem

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")
FIGURE1 = os.path.join(CONFIGS, "figure1.yaml")
#: as tests/test_b_connection_planning.py's HOP (B-connected in one edge), three times longer
HOP3 = 3.0 * np.array([0.3, -0.2, 0.2, 3.0, -2.0, 1.5])


@pytest.mark.slow
def test_prm_b_path_every_edge_connected_by_the_accurate_continuation():
    """PRM (new components only) on a B problem of the paper's rod: every edge of the path
    is B-connected by b_edge in full (b_connect at 1e-10, every point tested), and every
    output state passes FREECONF."""
    p = load_problem(FIGURE1)
    p = p.replace(goal=p.start + HOP3, local_connection="B")
    r = plan(p, planner="PRM", time_limit=60.0, seed=2, simplify=False)
    assert r.exact, r.message
    checker = Checker(p.freeconf, r.resolution)
    for a0, a1 in zip(r.waypoints[:-1], r.waypoints[1:], strict=True):
        e = b_edge(checker, p.rod, a0, a1)
        assert e.connected, e.reason
    assert p.freeconf.check_batch(r.path)[0].all()


#: a B-edge of c = (1, 0.7, 1.6) that PRM tried (class c1,0.7,1.6-far-free-r0-B, seed 0,
#: problem 3): the screen and the polished points arrive at a1, but alpha from the point at
#: s = 0.955 ends 2.3 chart units from the continuation's point at s = 0.9804 (the
#: continuation stepped from one branch to another). The refinement's steps, 1/n of the s
#: left, approached s = 0.9804 without end: 100,000 points and 190 s of CPU before.
SLOW_A0 = [-0.9193108854458614, 2.611384819328233, 0.5904516101076953, 1.4998491129409803,
           -5.750190879286523, 27.093040893479174]
SLOW_A1 = [-3.226878672111898, -0.3598940619774152, -3.2929724390022614, -11.705690846337514,
           -7.1546375130589785, 30.18484907354509]


@pytest.fixture(scope="module")
def branch_jump(tmp_path_factory):
    doc = {"rod": {"stiffness": [1.0, 0.7, 1.6], "radius": 0.0, "length": 1.0},
           "sampling": {"moment_max": float(2 * np.pi), "force_max": 100.0},
           "local_connection": "B", "start": SLOW_A0, "goal": SLOW_A1, "seed": 3}
    path = tmp_path_factory.mktemp("branch") / "p.yaml"
    path.write_text(yaml.safe_dump(doc))
    return load_problem(str(path))


@pytest.mark.parametrize("verdict_only", [True, False])
def test_refinement_stops_where_alpha_leaves_the_gap(branch_jump, verdict_only):
    p = branch_jump
    checker = Checker(p.freeconf, check_resolution(p, None))
    e = b_edge(checker, p.rod, p.start, p.goal, verdict_only=verdict_only)
    assert not e.connected
    if verdict_only:
        assert e.reason.startswith("refinement stalled at s = 0.98"), e.reason
    # a few hundred states checked at most (the points up to the stall), not 100,000
    assert checker.checks < 1000
    assert p.freeconf.check_batch(e.alpha)[0].all()  # the points returned were tested
