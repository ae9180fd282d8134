"""A planner's B motion check (``motion.b_edge(verdict_only=True)``: the screen, the screen's
points polished, the inserted points corrected loosely) against the accurate B-edge of a path
(``b_edge``), on pairs of the paper's box and on a region FREECONF forbids."""

import numpy as np
import pytest

import rodplan
from rodplan.connect import b_connect, b_line, b_polish, b_screen, newton_tip
from rodplan.experiments import Box, sample_valid
from rodplan.freeconf import FreeConf
from rodplan.motion import Checker, b_edge

A0 = np.array([0.5, 1.0, -0.8, 8.0, 3.0, -2.0])
HOP = np.array([0.2, -0.1, 0.1, 1.0, -0.5, 0.3])


@pytest.fixture(scope="module")
def rod():
    return rodplan.Rod()


@pytest.fixture(scope="module")
def pairs(rod):
    """Pairs of valid samples of the paper's box (mostly far apart) and short hops from them
    (mostly connected), so that both verdicts occur."""
    P = sample_valid(FreeConf(rod), Box(), 24, np.random.default_rng(5)).reshape(-1, 2, 6)
    rng = np.random.default_rng(6)
    hops = []
    fc = FreeConf(rod)
    for a, _ in P[:8]:
        b = a + rng.normal(scale=[0.3, 0.3, 0.3, 3, 3, 3])
        if fc.check_batch(b[None, :])[0][0]:
            hops.append((a, b))
    return [*map(tuple, P), *hops]


def tip_error(rod, beta, s, A):
    T = rod.tip(A)
    return max(np.abs(T[k] - beta(x)).max() for k, x in enumerate(s))


def test_the_check_decides_as_the_accurate_edge(rod, pairs):
    """Every pair the motion check connects is B-connected by the accurate edge and vice
    versa; the points the check returns lie on alpha (tip(alpha(s)) = beta(s) to 1e-8 by
    Rod.tip at 1e-10, an integration independent of the continuation's) and are valid. The
    screen alone (b_screen: no verdicts, loose tolerances) brings every connected pair to a1
    and refuses most of the others."""
    fc = FreeConf(rod)
    checker = Checker(fc, 0.5)
    n_conn = refused = 0
    for a0, a1 in pairs:
        full = b_edge(checker, rod, a0, a1)
        quick = b_edge(checker, rod, a0, a1, verdict_only=True)
        assert quick.connected == full.connected, (a0.tolist(), a1.tolist(), quick.reason,
                                                   full.reason)
        scr = b_screen(rod, a0, a1).connected
        assert scr or not full.connected, (a0.tolist(), a1.tolist())
        refused += not scr
        if quick.connected:
            n_conn += 1
            assert np.array_equal(quick.alpha[0], a0) and np.array_equal(quick.alpha[-1], a1)
            assert np.all(np.diff(quick.s) > 0) and quick.s[-1] == 1.0
            _, _, _, beta, _ = b_line(rod.tip(a0), rod.tip(a1))
            assert tip_error(rod, beta, quick.s, quick.alpha) < 1e-8
            assert fc.check_batch(quick.alpha)[0].all()
    assert 3 <= n_conn <= len(pairs) - 3  # both outcomes occur
    assert refused >= 0.8 * (len(pairs) - n_conn)


def test_polished_screen_points_are_an_accurate_continuation(rod):
    """b_polish: the screen's points corrected to tip(alpha(s)) = beta(s) (to 1e-8 by
    Rod.tip), stable at 1e-9, valid, s increasing, alpha from a0 to a1 exactly."""
    a1 = A0 + 4 * HOP
    scr = b_screen(rod, A0, a1)
    assert scr.connected
    fc = FreeConf(rod)
    r = b_polish(rod, scr, A0, a1, lambda A: fc.check_batch(A)[0])
    assert r is not None and r.connected
    assert np.array_equal(r.s, scr.s) and np.all(np.diff(r.s) > 0)
    assert np.array_equal(r.alpha[0], A0) and np.array_equal(r.alpha[-1], a1)
    _, _, _, beta, _ = b_line(rod.tip(A0), rod.tip(a1))
    assert tip_error(rod, beta, r.s, r.alpha) < 1e-8
    assert np.abs(r.alpha[1:-1] - scr.alpha[1:-1]).max() > 0  # corrected, not copied
    assert rod.tip_and_jacobian(r.alpha, rtol=1e-9)[0].all()
    # a validity test that refuses the third point: not connected, the points end before it
    r = b_polish(rod, scr, A0, a1, lambda A: np.arange(len(A)) != 2)
    assert not r.connected and "invalid" in r.reason and len(r.s) == 3
    assert np.array_equal(r.s, scr.s[:3])


class _Hole:
    """FREECONF with a ball of the chart taken out."""

    def __init__(self, freeconf, centre, radius):
        self.fc, self.centre, self.radius = freeconf, centre, radius
        self.n_nodes = freeconf.n_nodes

    def check_batch(self, A, screen=True):
        ok, tips = self.fc.check_batch(A)
        return ok & (np.linalg.norm(np.asarray(A) - self.centre, axis=1) > self.radius), tips


def test_a_hole_between_the_continuation_points_is_found_by_the_check(rod):
    """A forbidden ball on alpha, away from every continuation point: only the inserted
    points (corrected loosely by the check) meet it. Both the accurate edge and the check
    refuse the pair; without the ball both connect it."""
    a1 = A0 + 4 * HOP
    r = b_connect(rod, A0, a1)
    assert r.connected
    k = int(np.argmax(np.diff(r.s)))
    s_mid = 0.5 * (r.s[k] + r.s[k + 1])
    _, _, _, beta, _ = b_line(rod.tip(A0), rod.tip(a1))
    centre, conv, _, _, _ = newton_tip(rod, 0.5 * (r.alpha[k] + r.alpha[k + 1]), beta(s_mid))
    assert conv
    radius = 0.5
    assert np.linalg.norm(r.alpha - centre, axis=1).min() > 3 * radius
    fc = FreeConf(rod)
    hole = Checker(_Hole(fc, centre, radius), 0.25)
    full = b_edge(hole, rod, A0, a1)
    quick = b_edge(hole, rod, A0, a1, verdict_only=True)
    assert not full.connected and not quick.connected
    assert "between the continuation's points" in quick.reason
    # the last valid point (OMPL's lastValid): a continuation point before the ball, on alpha
    # and valid, as far as the accurate edge's last valid point within the gap's continuation
    # points
    last = b_edge(hole, rod, A0, a1, need_last=True, verdict_only=True)
    ref = b_edge(hole, rod, A0, a1, need_last=True)
    assert not last.connected and not ref.connected
    assert r.s[k] <= last.s[-1] < s_mid and ref.s[-1] < s_mid
    assert tip_error(rod, beta, last.s, last.alpha) < 1e-8
    assert hole.freeconf.check_batch(last.alpha)[0].all()
    free = Checker(fc, 0.25)
    assert b_edge(free, rod, A0, a1).connected
    assert b_edge(free, rod, A0, a1, verdict_only=True).connected
