"""Every numerical tolerance of rodplan, and the paper's sampling box, each with its origin.

Integration tolerances come in two families, with the absolute tolerance a fixed fraction of
the relative one:

* the stability verdict (Theorem 7) and the shapes computed with it: ``verdict_atol(rtol)``
  = ``rtol * 1e-3``;
* tip poses, J(1), whole equilibria and strains: ``pose_atol(rtol)`` = ``rtol * 1e-2``.

(The state's entries are of order 1 to 100 over the paper's box; both ratios keep the
absolute term below the relative one for all but the tiny entries of J near t = 0.)
"""

from __future__ import annotations

import numpy as np

# ---- the chart ----
#: nu(a) above which a is in the chart A (eq. (27)); why 1e-5: nu^2 >= 1e-10 stays a
#: thousandfold above round-off times the growth of J (rod.py's module docstring;
#: tests/test_abnormal.py shows the verdict does not change as nu falls to it)
CHART_TOL = 1e-5

# ---- integration: the stability verdict ----
#: the verdict's loose screening pass (a sign change of det J proves instability); chosen with
#: VERDICT_RTOL against the DOP853 reference at rtol 1e-10 (tests/reference.py) over the
#: paper's box: identical verdicts on 3000 of 3000 samples (c = (1, 1, 1))
SCREEN_RTOL = 1e-3
#: the verdict's full count with multiplicity (FREECONF's tolerance; same study as SCREEN_RTOL)
VERDICT_RTOL = 1e-4
#: the stricter verdict of start, goal, via points and every output state: VERDICT_RTOL misses
#: a close pair of conjugate points in about 1 of 500 stable samples of the paper's box, 1e-6
#: finds them (its verdicts agree with ``Rod.equilibrium``'s)
RECHECK_RTOL = 1e-6


#: atol / rtol of a verdict (module docstring); the kernel's screening pass uses it too
VERDICT_ATOL_RATIO = 1e-3


def verdict_atol(rtol: float) -> float:
    """Absolute tolerance of a verdict integrated at ``rtol`` (module docstring)."""
    return rtol * VERDICT_ATOL_RATIO


#: the absolute tolerance of the verdict at VERDICT_RTOL (``Rod.is_stable``)
VERDICT_ATOL = verdict_atol(VERDICT_RTOL)

# ---- integration: tips, J(1), equilibria ----
#: tip poses and whole equilibria (tip error < 1e-6 against the DOP853 reference at 1e-10)
ACCURATE_RTOL = 1e-10


def pose_atol(rtol: float) -> float:
    """Absolute tolerance of a tip, J(1) or equilibrium integrated at ``rtol`` (module doc)."""
    return rtol * 1e-2


#: the absolute tolerance at ACCURATE_RTOL (``Rod.tip``)
ACCURATE_ATOL = pose_atol(ACCURATE_RTOL)
#: tip and J(1) for Newton's method and the B-connection (``Rod.tip_and_jacobian``'s default,
#: ``b_connect``'s integration tolerance): Newton's corrector reaches NEWTON_TOL with it
TIP_JACOBIAN_RTOL = 1e-9
#: strains for the distance in U of the connection experiment (experiments.py; no study of
#: its own: between ACCURATE_RTOL and the verdict's, the distance needs no more)
STRAIN_RTOL = 1e-8

# ---- Newton's method and the B-connection ----
#: body residual at which Newton's method on tip(a) = b stops (so tip(alpha(s)) = beta(s) to
#: this accuracy at every point of a B-connection)
NEWTON_TOL = 1e-10
#: Newton's corrector of the B-connection's inserted points (``connect.fill_alpha``) iterates
#: with tips and J(1) at this looser tolerance (about 4x cheaper) while the body residual is
#: above NEWTON_COARSE_UNTIL, then at TIP_JACOBIAN_RTOL to NEWTON_TOL: far above the coarse
#: integration's own error (~1e-7), a step with it is as good a Newton step
NEWTON_COARSE_RTOL = 1e-6
NEWTON_COARSE_UNTIL = 1e-5
#: alpha(1) must equal a_goal to this (relative to max(1, |a_goal|)) for a B-connection; other
#: equilibria with the goal's tip are isolated (Theorem 8) and miss by far more
B_GOAL_TOL = 1e-6
#: an alpha(1) this close to a_goal (relative, as B_GOAL_TOL) is polished by Newton's method
#: at the accurate tolerance before the comparison with B_GOAL_TOL; the screen's arrival test
B_POLISH_WITHIN = 1e-3
#: the loose corrector and integration tolerances of a planner's B motion check
#: (``motion.b_edge`` verdict_only): the screen (``connect.b_screen``: the continuation
#: without verdicts, to refuse cheaply most pairs that do not connect), and the points
#: inserted between the continuation's before FREECONF tests them (body residual below
#: B_SCREEN_TOL; a path's points are computed again at NEWTON_TOL). Tips and J(1) at 1e-6
#: cost a quarter of those at TIP_JACOBIAN_RTOL (scripts/bench_b_edges.py --screen measures
#: the screen against the accurate continuation)
B_SCREEN_TOL = 1e-6
B_SCREEN_RTOL = 1e-6

# ---- equilibria with a given tip ----
#: tip error |r(a)| of every equilibrium returned by ``Rod.equilibria_at`` (measured with
#: ``Rod.tip`` at ACCURATE_RTOL)
TIP_TOL = 1e-8
#: relative distance below which two solutions of tip(a) = b are one
MERGE_TOL = 1e-6

# ---- the paper's sampling box (section 6.1) ----
#: |a1|, |a2|, |a3| <= PAPER_MOMENT_MAX and |a4|, |a5|, |a6| <= PAPER_FORCE_MAX, for the unit rod
#: of stiffness (1, 1, 1)
PAPER_MOMENT_MAX = 2 * np.pi
PAPER_FORCE_MAX = 100.0


def box_half_widths(moment_max: float, force_max: float) -> np.ndarray:
    """(6,) half widths of the box |a1..a3| <= moment_max, |a4..a6| <= force_max."""
    return np.array([moment_max] * 3 + [force_max] * 3, dtype=float)


def paper_box(stiffness: float = 1.0, length: float = 1.0) -> np.ndarray:
    """(6,) half widths of the paper's box, scaled to a rod of the given (largest) stiffness
    and length: moments scale as c / L, forces as c / L^2 (rod.py's unit scaling)."""
    c = float(stiffness)
    L = float(length)
    return box_half_widths(PAPER_MOMENT_MAX * c / L, PAPER_FORCE_MAX * c / L**2)
