"""Time along the gripper's path: the problem file's ``execution`` limits, TOPP-RA, and a
check that the motion is slow enough for the quasi-static model.

Limits (SI units, the moving gripper in the world frame): ``max_speed`` [m/s] bounds |v|,
``max_angular_speed`` [rad/s] bounds |omega|, ``max_acceleration`` [m/s^2] bounds |dv/dt| and
``max_angular_acceleration`` [rad/s^2] bounds |d omega/dt| (Euclidean norms).

Why TOPP-RA (``toppra``) and not ruckig: the geometric path is fixed (the rows of the plan,
each valid, dense in the chart and in the gripper's space); what is wanted is the fastest
timing *along that path*, which is TOPP-RA's problem (time-optimal path parameterisation by
reachability analysis, Pham & Pham 2018). Ruckig generates jerk-limited point-to-point
motions whose path between waypoints is its own (intermediate waypoints along a path are in
its commercial version only), so the gripper would leave the checked path.

The path for TOPP-RA is the cubic spline through the rows' positions p and quaternions q
(x, y, z, w, signs continuous) over a time-like parameter sigma (the cumulative
sqrt((dp / max_speed)^2 + (dtheta / max_angular_speed)^2)). With sigma' = d/dsigma,
u = sigma-double-dot and x = sigma-dot^2:

* |v| = |p'| sigma-dot and |omega| = |M(q) q'| sigma-dot, M(q) = 2 [w I - hat(v_q), -v_q]
  (omega = 2 vec(conj(q) q-dot), body frame, same norm as in the world), so the speed limits
  are exact upper bounds on x at every grid point;
* dv/dt = p' u + p'' x and d omega/dt = M(q) (q' u + q'' x) (exact: conj(q-dot) q-dot is a
  scalar), linear in (u, x); their norms are bounded by a polytope inscribed in the ball of
  radius max_acceleration (100 directions of a Fibonacci lattice, scaled so that every
  vertex lies inside the ball: at most 3.7 % of the limit is given away).

TOPP-RA enforces these at its grid points, the output rows and the midpoints between them;
the time of each follows from sigma-dot: t_{i+1} = t_i + 2 (sigma_{i+1} - sigma_i) /
(sigma-dot_i + sigma-dot_{i+1}) (constant sigma-double-dot between grid points). Rows where
the gripper does not move share the previous row's time.

Quasi-static check (:func:`lowest_frequency`, :func:`quasi_static_warning`). The paper's model
neglects inertia. The wire's lowest natural frequency is estimated as the first bending mode
of a straight clamped-clamped beam (both grippers hold it rigidly): omega_1 = (4.730 / L)^2
sqrt(EI / mu), EI = min(c2, c3) [N m^2], mu the mass per length [kg/m]: ``rod.weight / 9.81``
where the rod has a weight [N/m]; otherwise a solid steel wire is assumed (E = 200 GPa,
density 7850 kg/m^3) whose bending stiffness is EI, i.e. radius r = (4 EI / (pi E))^(1/4) and
mu = 7850 pi r^2. A gripper accelerating at a excites that mode with an amplitude of about
a / omega_1^2 (a single mode under a step of acceleration); ``plan`` warns when the limits
allow a / omega_1^2 > ``QUASI_STATIC_TOL`` rod lengths, with a = max(max_acceleration,
max_angular_acceleration * L). The straight rod is the stiffest state: loaded rods near a
conjugate point (where stability is lost) have lower frequencies, down to zero, so the
estimate is optimistic there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ProblemError
from .lie import hat3

EXECUTION_KEYS = ("max_speed", "max_angular_speed", "max_acceleration",
                  "max_angular_acceleration")
#: standard gravity [m/s^2]: rod.weight [N/m] / G = mass per length [kg/m]
G = 9.80665
#: steel, the material assumed without a weight
STEEL_E = 200e9
STEEL_DENSITY = 7850.0
#: beta_1 L of a clamped-clamped beam's first bending mode (cos(bL) cosh(bL) = 1)
CLAMPED_BETA_L = 4.730040744862704
#: directions of the polytope that bounds the norm of an acceleration (100: 3.7 % of the
#: limit given away)
POLYTOPE_DIRECTIONS = 100
#: the largest inertial deflection a / omega_1^2 accepted, in rod lengths
QUASI_STATIC_TOL = 0.01


@dataclass(frozen=True)
class Execution:
    """The gripper's limits (SI units; module docstring)."""

    max_speed: float
    max_angular_speed: float
    max_acceleration: float
    max_angular_acceleration: float

    @classmethod
    def from_spec(cls, spec) -> Execution:
        """From the problem file's ``execution`` mapping (ProblemError naming the key)."""
        if not isinstance(spec, dict):
            raise ProblemError(f"execution: must be a mapping, got {spec!r}")
        from . import checks

        checks.keys(spec, "execution", EXECUTION_KEYS, required=EXECUTION_KEYS,
                    error=ProblemError)
        return cls(*(checks.number(spec[k], f"execution.{k}", error=ProblemError)
                     for k in EXECUTION_KEYS))


def _directions(n: int = POLYTOPE_DIRECTIONS) -> tuple[np.ndarray, float]:
    """n unit directions D (a Fibonacci lattice on the sphere) and the scale s such that
    {a : D a <= s r} lies inside the ball of radius r (s = 1 / the largest vertex norm of
    {a : D a <= 1}, from the polytope's vertices)."""
    from scipy.spatial import HalfspaceIntersection

    i = np.arange(n) + 0.5
    polar, azimuth = np.arccos(1.0 - 2.0 * i / n), math.pi * (1.0 + math.sqrt(5.0)) * i
    D = np.column_stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar),
                         np.cos(polar)])

    hs = HalfspaceIntersection(np.hstack([D, -np.ones((len(D), 1))]), np.zeros(3))
    return D, 1.0 / float(np.max(np.linalg.norm(hs.intersections, axis=1)))


def omega_matrix(q: np.ndarray) -> np.ndarray:
    """M(q) (3, 4) with omega = M(q) q-dot (body angular velocity; q = (x, y, z, w))."""
    v, w = q[:3], q[3]
    return 2.0 * np.hstack([w * np.eye(3) - hat3(v), -v[:, None]])


def _gripper_constraint(limits: Execution):
    """The TOPP-RA constraint of the limits (module docstring), built on first use."""
    from toppra.constraint import DiscretizationType, LinearConstraint

    D, scale = _directions()
    k = len(D)
    F = np.zeros((2 * k, 6))
    F[:k, :3] = D
    F[k:, 3:] = D
    g = np.concatenate([np.full(k, scale * limits.max_acceleration),
                        np.full(k, scale * limits.max_angular_acceleration)])

    class GripperLimits(LinearConstraint):
        def __init__(self):
            super().__init__()
            self.dof = 7
            self.identical = True
            self.discretization_type = DiscretizationType.Collocation

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            X, X1, X2 = (np.asarray(path(gridpoints, order=i)).reshape(-1, 7) for i in range(3))
            M = np.array([omega_matrix(q / np.linalg.norm(q)) for q in X[:, 3:]])
            a = np.hstack([X1[:, :3], np.einsum("kij,kj->ki", M, X1[:, 3:])])
            b = np.hstack([X2[:, :3], np.einsum("kij,kj->ki", M, X2[:, 3:])])
            v2 = np.sum(X1[:, :3] ** 2, axis=1)
            w2 = np.sum(a[:, 3:] ** 2, axis=1)
            with np.errstate(divide="ignore"):
                xmax = np.minimum(limits.max_speed ** 2 / v2,
                                  limits.max_angular_speed ** 2 / w2)
            xbound = np.column_stack([np.zeros(len(xmax)), np.minimum(xmax, 1e12)])
            return a, b, np.zeros_like(a), F, g, None, xbound

    return GripperLimits()


def time_path(poses: np.ndarray, limits: Execution) -> np.ndarray:
    """Times t (k,) [s] of the rows of a gripper path (k, 4, 4) (world frame, SI units):
    time-optimal along the path under the limits, at rest at both ends (module docstring)."""
    import toppra
    import toppra.algorithm

    from .export import continuous_quaternions

    poses = np.asarray(poses, dtype=float)
    k = len(poses)
    if k < 2:
        return np.zeros(k)
    from .gripper_refine import pose_gaps

    dp, ang = pose_gaps(poses)
    dsig = np.hypot(dp / limits.max_speed, ang / limits.max_angular_speed)
    # rows where the gripper does not move (to round-off) share the previous row's time
    moves = np.concatenate([[True], dsig > 1e-12 * max(float(dsig.sum()), 1e-300)])
    keep = np.flatnonzero(moves)
    if len(keep) < 2:
        return np.zeros(k)
    poses_u = poses[keep]
    dp, ang = pose_gaps(poses_u)
    sig = np.concatenate([[0.0], np.cumsum(np.hypot(dp / limits.max_speed,
                                                    ang / limits.max_angular_speed))])
    X = np.hstack([poses_u[:, :3, 3], continuous_quaternions(poses_u[:, :3, :3])])
    path = toppra.SplineInterpolator(sig, X)
    # the grid: the rows and the midpoints between them (a rest-to-rest step needs two
    # intervals: accelerate, then brake)
    grid = np.empty(2 * len(sig) - 1)
    grid[0::2], grid[1::2] = sig, 0.5 * (sig[:-1] + sig[1:])
    instance = toppra.algorithm.TOPPRA([_gripper_constraint(limits)], path, gridpoints=grid,
                                       parametrizer="ParametrizeConstAccel")
    sd = instance.compute_parameterization(0.0, 0.0)[1]
    if sd is None or not np.all(np.isfinite(sd)):
        raise RuntimeError("TOPP-RA found no parameterisation of the gripper's path")
    dt = 2.0 * np.diff(grid) / (sd[:-1] + sd[1:])
    t_u = np.concatenate([[0.0], np.cumsum(dt)])[0::2]
    return t_u[np.cumsum(moves) - 1]


def mass_per_length(rod) -> tuple[float, str]:
    """(mu [kg/m], how it was found): from ``rod.weight`` [N/m] if the rod has one > 0, else
    the steel wire of the rod's bending stiffness (module docstring)."""
    weight = float(getattr(rod, "weight", 0.0) or 0.0)
    if weight > 0:
        return weight / G, f"rod.weight {weight:g} N/m"
    ei = float(min(rod.stiffness[1], rod.stiffness[2]))
    r = (4.0 * ei / (math.pi * STEEL_E)) ** 0.25
    return STEEL_DENSITY * math.pi * r * r, (f"no rod.weight: assumed a steel wire of "
                                             f"radius {r * 1e3:.3g} mm")


def lowest_frequency(rod) -> tuple[float, str]:
    """(omega_1 [rad/s], the mass assumption): first bending mode of the straight rod held
    at both ends (clamped-clamped beam)."""
    mu, how = mass_per_length(rod)
    ei = float(min(rod.stiffness[1], rod.stiffness[2]))
    return (CLAMPED_BETA_L / rod.length) ** 2 * math.sqrt(ei / mu), how


def quasi_static_warning(rod, limits: Execution) -> str | None:
    """One line if the limits are too fast for the quasi-static model, else None."""
    w1, how = lowest_frequency(rod)
    a = max(limits.max_acceleration, limits.max_angular_acceleration * rod.length)
    deflection = a / w1 ** 2
    if deflection <= QUASI_STATIC_TOL * rod.length:
        return None
    return (f"warning: execution limits too fast for the quasi-static model: an acceleration "
            f"of {a:.3g} m/s^2 excites the wire's lowest mode (f1 = {w1 / (2 * math.pi):.3g} "
            f"Hz, {how}) by about {deflection:.3g} m, more than {QUASI_STATIC_TOL:g} of its "
            f"length; lower max_acceleration or max_angular_acceleration")
