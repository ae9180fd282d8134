"""The integration kernel: equations (24)-(26), (25) and (33) of Bretl & McCarthy (2014),
and the stability verdict of Theorem 7. All of the paper's equations live in this file.

Everything here is for the paper's unit-length rod; :mod:`rodplan.mechanics.rod` scales a
physical rod to it. The module is private to :mod:`rodplan.mechanics`: everything else goes
through :class:`rodplan.mechanics.Rod` (its state layout, options and status codes are not an
interface).

State vector ``y`` (length ``NY = 90``)::

    y[0:6]    mu = (m1, m2, m3, f1, f2, f3)       co-state (moment, force), eq. (24)
    y[6:42]   M  (6x6, row-major)                  eq. (33), M(0) = I
    y[42:78]  J  (6x6, row-major)                  eq. (33), J(0) = 0
    y[78:87]  R  (3x3, row-major)                  rotation of q(t), eq. (25)
    y[87:90]  p  (3,)                              position of q(t), eq. (25)

The pose block is integrated only when asked (``OPT_POSE``); the verdict does not need it.

Integrator: Dormand-Prince 5(4) with its 4th-order dense output (the tableau of
``scipy.integrate.RK45``), error control on the whole state, written out for numba.

The verdict (Theorem 7, det J(t) != 0 on (0, 1]) is decided by counting conjugate points
with their multiplicity, not by the sign of det J alone:

* Symplectic structure. With K(mu) the matrix of the bracket form <mu, [eta1, eta2]> =
  eta1^T K eta2 on se(3), K = [[-m^, -f^], [-f^, 0]], the columns of (J, P) with
  P = M + K J / 2 span a Lagrangian plane: J^T P is symmetric for all t (equivalently
  M^T J - J^T M = J^T K J; tested). In these canonical coordinates J' = G P + (H - G K / 2) J,
  so the "B block" of the linear Hamiltonian system is G = diag(1/c1, 1/c2, 1/c3, 0, 0, 0) >= 0.
* For a constant symmetric S, W_S = J (P - S J)^{-1} is symmetric where it exists (the
  shear p -> p - S x is symplectic and leaves the B block G unchanged); at a zero eigenvalue
  with eigenvector v, d(lambda)/dt = v^T G v >= 0: eigenvalues of W_S cross zero only upwards,
  and its zeros are exactly the conjugate points. By Sylvester's law of inertia W_S has as
  many negative eigenvalues, n_S(t), as the symmetric matrix Q_S = (P - S J)^T J, which exists
  for every t. On a step over which P - S J stays nonsingular (no pole of W_S),
  n_S(t_old) - n_S(t_new) is exactly the number of conjugate points in (t_old, t_new], with
  multiplicity: two that coincide or nearly coincide (det J touching zero, or crossing it
  twice within a step, without a sign change between step points, as for planar shapes with
  c2 = c3) lower n_S by two.
* The reference of each counted step is built at its start (M_COUNT), from the frame made
  orthonormal there: for an orthonormal Lagrangian frame (X; Y) = (J; P), the plane of
  (-Y; X) meets it at 90 degrees in every principal angle, and (turned by at most 45 degrees
  where needed to be a graph over x) it is the graph {p = S x} of a symmetric S
  (_far_reference). Its singular set is then >= 45 degrees from the plane, and the step is
  retried smaller if the plane turns by more than ROT_MAX (sine bound, _plane_turn) in it: no
  pole of W_S can occur in the step, so the drop of n_S counts its conjugate points.
  Independently, a sign change of det J means an odd number of them.
* Steps far from the vertical are not counted: the sine of the plane's least angle to
  {x = 0} is sigma_min of the J block of the orthonormal frame; if that angle exceeds
  ANGLE_SAFETY times the largest principal angle between the planes at the step's two ends
  (_plane_turn), J is taken not to become singular in it. The end points do not bound the
  plane's excursion inside the step, which the margin ANGLE_SAFETY and the step control
  (the turn per step is kept below what the distance allows) are there to cover; and the
  sign of det J is checked at the end of such a step as well: a change means the step is
  counted after all (a case found over the paper's box, c = (2, 1, 1)).
  Distances here are measured after a fixed symplectic scaling of rotations and translations
  (SCALE_ROT, SCALE_TRANS), which changes no count, only which steps are provably far.
  The frame is also renormalised whenever its columns grow (exponential growth under large
  forces), which changes nothing either.
* The start. At t = 0, J = 0 and det J vanishes to high order (about t^14), so nothing is tested
  there. W_0(0) = 0 and its eigenvalues can only leave zero upwards, so W_0 stays positive
  definite, and there is no conjugate point, until P(t) first becomes singular (Sturm
  separation: the clamped-free piece [0, t] buckles before the clamped-clamped one). That is
  the bound on the first conjugate point used here: while ||P - I||_F <= 1/2 at the step points
  P is provably nonsingular and nothing is computed (mode M_TRUSTED); then, while W_0 stays
  positive definite (a Cholesky test) and pole-free, no conjugate point is possible (M_PD).
  Counting starts only at the first pole, long after round-off in the tiny entries of J has
  stopped mattering.
* Screening. A verdict runs in two passes (``two_pass``): first a loose pass (OPT_SCREEN_ONLY,
  tolerance ``screen_rtol``, no pose) that, past the first pole, follows only the sign of
  det J (M_SCREEN), compared only at points where J is well conditioned (pivot ratio
  >= SCREEN_COND_MIN). A sign change between two such points proves a conjugate point and ends
  the integration: that settles most unstable points cheaply. Otherwise the second pass
  decides with the full count at the accurate tolerance, so a stable verdict always comes from
  the full count.
  (OPT_SCREEN alone does both in one integration: past t = 1 without a trusted sign change it
  goes back to the first pole and redoes that stretch with the full count.)
* Near the abnormal set ((a2, a3, a5, a6) small, a nearly straight rod) one eigenvalue of W is
  of order nu^2 for all t; its sign is meaningful only well above round-off. The chart test in
  :mod:`rodplan.mechanics.rod` rejects points too close to the abnormal set (see there).

A rod with weight (``ci`` = (1/c1, 1/c2, 1/c3, w1, w2, w3); tests/test_gravity.py):

* The load. A weight w per unit length, constant in the world frame, is given to the kernel
  as the unit rod's load in the base frame: w = weight R_wb^T g (R_wb the rotation of the
  base gripper's pose in the world, g the unit direction of gravity), scaled to the unit rod
  as w L^3 (with s = L t, m_unit = L m and f_unit = L^2 f, df_unit/dt = L^3 df/ds: the shapes
  depend on w L^3 / c only). With F = R f the force at the cut in the base frame, the balance
  of a piece [t, t + dt] with the paper's sign convention (eq. (34)) gains the load w dt:
  F' = -w, while the moment balance gains nothing to first order in dt (the load on the piece
  acts at a distance O(dt) from the cut). In body coordinates (f = R^T F, R' = R u^):

      m' = m x u + f x e1,    f' = f x u - w_b,    w_b = R^T w,

  so R (eq. (25)) is integrated with the co-state whenever w != 0, for the verdict too
  (n = NY). This is Pontryagin's principle for the cost 1/2 int c.u^2 + V(q) with the weight's
  potential V = -w . p; its Hamiltonian H = h(mu) + w . p is constant along a solution (the
  energy of ``Rod.equilibrium`` uses it), and mu(1) is still the derivative of the total
  energy with respect to the tip pose (virtual work; tested by finite differences).
* The chart. a = mu(0) still fixes the solution of an initial-value problem, so the
  equilibria are still parameterised by a in R^6, and a is unique exactly where the extremal
  is not abnormal. Abnormal extremals do not see the cost, so they are still the straight
  rods, u2 = u3 = 0; but a straight rod is an equilibrium with weight only if it lies along
  the weight (f' = -w_b must stay along e1): with the base not vertical no a is abnormal,
  and with w_b along e1 the abnormal set is (a2, a3, a5, a6) = 0 as before. The chart test
  (chart_nu2) measures the distance from a straight rod by (u2, u3, u2', u3')(0) and, with
  weight, by the second derivatives the load gives at (a2, a3, a5, a6) = 0,
  (u2'', u3'')(0) = (-w3 / c2, w2 / c3): nu^2 + (w3 / c2)^2 + (w2 / c3)^2. The weightless rod
  with a = 0 is straight; with a load across the base the rod at a = 0 is curved (a rod
  hanging from the tip gripper with a free base end), and the rod "at rest", carrying its
  own weight at the base (the cantilever, tip wrench zero), is near
  a_w = (L^2 / 2 e1 x w, L w) (``Rod.weight_wrench``), not 0.
* The variational equations. A variation of a moves q by q eta (eta = J da in body
  coordinates, its first three rows omega the rotation) and mu by M da; R -> R exp(omega^)
  changes w_b by -omega x w_b, so f' gains omega x w_b and

      M' = F M + Gamma J,   J' = G M + H J,   Gamma = [[0, 0], [-w_b^, 0]]

  (Gamma J = (0; J_rot x w_b), _rhs_weight). J(0) = 0 and M(0) = I as before, and J(1) is
  still the body Jacobian of the tip pose with respect to a (Theorem 8's analogue; tested by
  finite differences).
* What carries over. With the same K(mu) and P = M + K J / 2, d/dt (M^T J - J^T M - J^T K J) gains
  J^T (Gamma^T - Gamma) J from M' and -J^T K(0, -w_b) J from mu' (K is linear in mu), and
  Gamma^T - Gamma = [[0, w_b^], [w_b^, 0]] = K(0, -w_b): they cancel, so J^T P is still symmetric
  (tested with weight). In the canonical coordinates (x, p) = (J, P), J' = G P + (H - G K / 2) J is
  unchanged, so the B block is still G >= 0; P' = -C J - A^T P gains (Gamma + K(0, -w_b) / 2) J =
  [[0, w_b^ / 2], [w_b^T / 2, 0]] J, so C gains the negative of this symmetric matrix (the second
  variation of V, coupling rotation and translation; indefinite, which Theorem 7's argument never
  needed). So the linearised system is Hamiltonian with B = G >= 0, and everything above carries
  over word for word: the monotone crossings of W_S, Sylvester's count with multiplicity, the far
  references, the start (W_0 = J P^-1 from 0 upwards until the first pole of W_0) and the
  screening pass. Conjugate points are still the zeros of det J (a Jacobi field vanishing at both
  ends), and no conjugate point on (0, 1] is still necessary and sufficient for a strict local
  minimum of the total energy with both ends clamped. What changed: the state (R is integrated, 12
  more components in the verdict), the chart's domain (above), and the dependence on the base pose
  (the verdict depends on the direction of gravity in the base frame, no longer on a alone). A
  weightless rod passes ``ci`` of length 3 and runs exactly the code of the paper's rod.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..tolerances import VERDICT_ATOL_RATIO

NY = 90
NV = 78  # mu, M and J: all that the verdict needs
I_MU, I_M, I_J, I_R, I_P = 0, 6, 42, 78, 87

# Status codes, the kernel's one encoding (integrate, the verdicts and batches here, and the
# planar kernel): UNSTABLE also for a point outside the chart (not integrated); NOT_FINITE for
# a non-finite input. A batch over many points is summed up as (status, row): STABLE and -1 if
# every row was decided, else FAILED or NOT_FINITE and the first row at fault (first_fault).
STABLE = 0
UNSTABLE = 1
FAILED = 2
NOT_FINITE = 3

# Kernel options (bit flags).
OPT_POSE = 1  # integrate q(t) as well
OPT_VERDICT = 2  # decide Theorem 7, stop at the first conjugate point
OPT_LOCATE = 4  # locate the first conjugate point by bisection (else report the step end)
OPT_FULL = 8  # integrate to t = 1 even past a conjugate point, counting them all
OPT_SCREEN = 16  # after the first pole of W_0, screen by det J's sign first (see docstring)
OPT_SCREEN_ONLY = 32  # the screening pass alone: STABLE then means "no sign change of det J"

# Verdict modes.
M_TRUSTED = 0  # ||P - I||_F <= 1/2: no conjugate point possible, nothing computed
M_PD = 1  # W_0 positive definite, det P of one sign: no conjugate point possible
M_SCREEN = 2  # det J's sign only; early exit on a change; else redo from the checkpoint
M_COUNT = 3  # the full count with multiplicity

# Normalised det P below this is singular to working precision (positive-definite mode).
PROXY_MIN = 1e-12
# While counting, a step is retried smaller if the plane of the orthonormal frame (J; P) turns
# by more than this in it (_plane_turn, a bound on the sines of its principal angles): it
# then stays well inside the 45 degrees that separate it from the step's reference
# (_far_reference).
ROT_MAX = 0.5
# The counting metric: rotations and translations are scaled by SCALE_ROT sqrt(c) and
# SCALE_TRANS sqrt(c) (c the geometric mean stiffness), moments and forces by the inverses.
# Only speed depends on it: with the plain metric the orthonormal frame's J block is tiny (the
# plane looks close to the vertical, sines ~ 3e-3) and every step needs the full count; these
# values (chosen on the stable points of the paper's box) make 83 % of the steps provably free
# of conjugate points and bring a stable state's count from 40 to 23 steps (20 without verdict).
SCALE_ROT = 5.0
SCALE_TRANS = 50.0
# A counting step far from the vertical (the plane's angle to it above ANGLE_SAFETY times the
# angle it turns in the step) has no conjugate point and is not counted.
ANGLE_SAFETY = 1.25
# The loose screening pass compares the sign of det J only at points where the pivot ratio of
# the equilibrated J (about 1 / cond J) is at least this, far above its relative error.
SCREEN_COND_MIN = 1e-2
# Renormalise the columns of (M; J) when one grows past this (see _renormalize).
RENORM_MAX = 1e3

# Dormand-Prince 5(4) (as scipy.integrate.RK45), the one tableau of both kernels: stages _A,
# weights _B, error weights _E, dense output _P (no nodes c: the equations are autonomous).
_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1 / 5, 0.0, 0.0, 0.0, 0.0],
        [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
        [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    ]
)
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_P = np.array(
    [
        [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408,
         701980252875 / 199316789632],
        [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)

# fastmath without nnan/ninf (non-finite values are still seen by the checks) and without
# reassoc: with reassociation LLVM may vectorise a floating-point sum differently for two
# specialisations of one function (array layouts), so results would depend on which ran first.
_jit = nb.njit(cache=True, nogil=True, fastmath={"contract", "nsz", "arcp"})
# The batched entry points, ``*_rows(lane, step, ...)``, compute rows lane, lane + step, ... of
# a batch, each row alone with its own scratch, so a row gives the same bits however the rows
# are shared out: rodplan.threads.run_rows calls one with (0, 1), or with (j, t) on each of t
# threads (they release the GIL). Not numba's parallel=True: each compiled function links and
# optimises the code of all its callees anew, and a parallel entry point compiled its rows
# function three times (the serial path and two argument types in its gufunc), then its gufunc
# and itself, which about doubled the cold compile (scripts/bench_compile.py).
# Their integer arguments to integrate and two_pass are passed as _int(...): numba compiles a
# function anew for each distinct constant passed to it (typed Literal[int]); integrate was
# compiled three times (about 11 s of CPU each); as int64 values all callers share one.
_int = np.int64


@_jit
def rhs(y, ci, n, dy):
    """dy = f(y): equations (24)-(26) for mu, (33) for M and J, (25) for q (if n == NY).

    ``ci`` = (1/c1, 1/c2, 1/c3), or (1/c1, 1/c2, 1/c3, w1, w2, w3) for a rod with weight: w the
    load per unit length of the unit rod in the base frame (module docstring; then n == NY).
    Every kernel function that takes ``ci`` takes either form.
    """
    m1, m2, m3, f1, f2, f3 = y[0], y[1], y[2], y[3], y[4], y[5]
    k1, k2, k3 = ci[0], ci[1], ci[2]
    u1, u2, u3 = m1 * k1, m2 * k2, m3 * k3  # eq. (26)
    # eq. (24): m' = m x u + f x e1, f' = f x u
    dy[0] = u3 * m2 - u2 * m3
    dy[1] = f3 + u1 * m3 - u3 * m1
    dy[2] = -f2 + u2 * m1 - u1 * m2
    dy[3] = u3 * f2 - u2 * f3
    dy[4] = u1 * f3 - u3 * f1
    dy[5] = u2 * f1 - u1 * f2
    # Theorem 7: the entries of F (rows 0..5; F[1,5] = 1, F[2,4] = -1).
    F01 = m3 * (k3 - k2)
    F02 = m2 * (k3 - k2)
    F10 = m3 * (k1 - k3)
    F12 = m1 * (k1 - k3)
    F20 = m2 * (k2 - k1)
    F21 = m1 * (k2 - k1)
    F31 = -f3 * k2
    F32 = f2 * k3
    F34 = m3 * k3
    F35 = -m2 * k2
    F40 = f3 * k1
    F42 = -f1 * k3
    F43 = -m3 * k3
    F45 = m1 * k1
    F50 = -f2 * k1
    F51 = f1 * k2
    F53 = m2 * k2
    F54 = -m1 * k1
    for j in range(6):
        a0 = y[6 + j]
        a1 = y[12 + j]
        a2 = y[18 + j]
        a3 = y[24 + j]
        a4 = y[30 + j]
        a5 = y[36 + j]
        # M' = F M
        dy[6 + j] = F01 * a1 + F02 * a2
        dy[12 + j] = F10 * a0 + F12 * a2 + a5
        dy[18 + j] = F20 * a0 + F21 * a1 - a4
        dy[24 + j] = F31 * a1 + F32 * a2 + F34 * a4 + F35 * a5
        dy[30 + j] = F40 * a0 + F42 * a2 + F43 * a3 + F45 * a5
        dy[36 + j] = F50 * a0 + F51 * a1 + F53 * a3 + F54 * a4
        b0 = y[42 + j]
        b1 = y[48 + j]
        b2 = y[54 + j]
        b3 = y[60 + j]
        b4 = y[66 + j]
        b5 = y[72 + j]
        # J' = G M + H J, G = diag(1/c1, 1/c2, 1/c3, 0, 0, 0)
        dy[42 + j] = k1 * a0 + u3 * b1 - u2 * b2
        dy[48 + j] = k2 * a1 - u3 * b0 + u1 * b2
        dy[54 + j] = k3 * a2 + u2 * b0 - u1 * b1
        dy[60 + j] = u3 * b4 - u2 * b5
        dy[66 + j] = b2 - u3 * b3 + u1 * b5
        dy[72 + j] = -b1 + u2 * b3 - u1 * b4
    if n == NY:
        # eq. (25): R' = R u^, p' = R e1
        for i in range(3):
            r0 = y[78 + 3 * i]
            r1 = y[79 + 3 * i]
            r2 = y[80 + 3 * i]
            dy[78 + 3 * i] = r1 * u3 - r2 * u2
            dy[79 + 3 * i] = -r0 * u3 + r2 * u1
            dy[80 + 3 * i] = r0 * u2 - r1 * u1
            dy[87 + i] = r0
    if ci.shape[0] > 3:
        _rhs_weight(y, ci, dy)


@_jit
def _rhs_weight(y, ci, dy):
    """The weight's terms (module docstring, "A rod with weight"): f' -= w_b and
    M' += Gamma J with w_b = R^T w the load in body coordinates, w = ci[3:6] (unit rod, base
    frame) and Gamma J = (0; J_rot x w_b), J_rot the rotation rows of J. Needs R (n == NY)."""
    w0, w1, w2 = ci[3], ci[4], ci[5]
    # w_b = R^T w (R row-major at y[78:87])
    wb0 = y[78] * w0 + y[81] * w1 + y[84] * w2
    wb1 = y[79] * w0 + y[82] * w1 + y[85] * w2
    wb2 = y[80] * w0 + y[83] * w1 + y[86] * w2
    dy[3] -= wb0
    dy[4] -= wb1
    dy[5] -= wb2
    for j in range(6):
        b0 = y[42 + j]
        b1 = y[48 + j]
        b2 = y[54 + j]
        # delta(-R^T w) = omega x w_b, omega = (b0, b1, b2) the rotation variation (body)
        dy[24 + j] += b1 * wb2 - b2 * wb1
        dy[30 + j] += b2 * wb0 - b0 * wb2
        dy[36 + j] += b0 * wb1 - b1 * wb0


@_jit
def initial_state(a, n, y):
    for i in range(n):
        y[i] = 0.0
    for i in range(6):
        y[i] = a[i]
        y[6 + 7 * i] = 1.0  # M(0) = I
    if n == NY:
        y[78] = 1.0
        y[82] = 1.0
        y[86] = 1.0


@_jit
def _lu_det(A, n):
    """Determinant of the n x n matrix A (overwritten), Gaussian elimination, partial pivoting."""
    det = 1.0
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if big == 0.0:
            return 0.0
        if p != k:
            for j in range(n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
            det = -det
        piv = A[k, k]
        det *= piv
        for i in range(k + 1, n):
            f = A[i, k] / piv
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
    return det


@_jit
def _chol_logdet(A, n):
    """log det of a symmetric positive definite A (overwritten); -inf if not positive definite."""
    prod = 1.0
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if d <= 0.0:
            return -np.inf
        prod *= d
        d = np.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= A[i, k] * A[j, k]
            A[i, j] = v / d
    return np.log(prod)


@_jit
def _n_negative(A, n, perm):
    """Number of negative eigenvalues of the symmetric n x n matrix A (overwritten).

    Sylvester's law of inertia with a Bunch-Parlett LDL^T factorisation (complete pivoting with
    1x1 and 2x2 pivots) after symmetric diagonal scaling, which leaves the inertia unchanged.
    Returns -1 if A is singular to working precision.
    """
    # symmetric scaling D A D with D = diag(|A_ii|^-1/2) (rows with zero diagonal left alone)
    for i in range(n):
        d = abs(A[i, i])
        s = 1.0 / np.sqrt(d) if d > 0.0 else 1.0
        for j in range(n):
            A[i, j] *= s
            A[j, i] *= s
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(A[i, j]))
    if scale == 0.0:
        return -1
    tiny = 1e-13 * scale
    alpha = (1.0 + np.sqrt(17.0)) / 8.0
    for i in range(n):
        perm[i] = i
    neg = 0
    k = 0
    while k < n:
        # largest remaining diagonal and off-diagonal entries
        dmax = -1.0
        idiag = k
        omax = -1.0
        io = k
        jo = k
        for i in range(k, n):
            pi = perm[i]
            if abs(A[pi, pi]) > dmax:
                dmax = abs(A[pi, pi])
                idiag = i
            for j in range(i + 1, n):
                pj = perm[j]
                if abs(A[pi, pj]) > omax:
                    omax = abs(A[pi, pj])
                    io = i
                    jo = j
        if dmax >= alpha * omax:
            if dmax <= tiny:
                return -1
            tmp = perm[k]
            perm[k] = perm[idiag]
            perm[idiag] = tmp
            pk = perm[k]
            piv = A[pk, pk]
            if piv < 0.0:
                neg += 1
            for i in range(k + 1, n):
                pi = perm[i]
                f = A[pi, pk] / piv
                for j in range(k + 1, n):
                    pj = perm[j]
                    A[pi, pj] -= f * A[pk, pj]
            k += 1
        else:
            # 2x2 pivot on (io, jo): one positive and one negative eigenvalue (det < 0)
            tmp = perm[k]
            perm[k] = perm[io]
            perm[io] = tmp
            if jo == k:
                jo = io
            tmp = perm[k + 1]
            perm[k + 1] = perm[jo]
            perm[jo] = tmp
            p0 = perm[k]
            p1 = perm[k + 1]
            e00 = A[p0, p0]
            e01 = A[p0, p1]
            e11 = A[p1, p1]
            det = e00 * e11 - e01 * e01
            if abs(det) <= tiny * tiny:
                return -1
            neg += 1
            i00 = e11 / det
            i01 = -e01 / det
            i11 = e00 / det
            for i in range(k + 2, n):
                pi = perm[i]
                c0 = A[pi, p0] * i00 + A[pi, p1] * i01
                c1 = A[pi, p0] * i01 + A[pi, p1] * i11
                for j in range(k + 2, n):
                    pj = perm[j]
                    A[pi, pj] -= c0 * A[p0, pj] + c1 * A[p1, pj]
            k += 2
    return neg


@_jit
def _frame(y, Jm, Pm):
    """J and P = M + K(mu) J / 2 from the state (the canonical Lagrangian frame)."""
    m1, m2, m3, f1, f2, f3 = y[0], y[1], y[2], y[3], y[4], y[5]
    for i in range(6):
        for j in range(6):
            Jm[i, j] = y[42 + 6 * i + j]
    # K = [[-m^, -f^], [-f^, 0]]; rows of K J
    for j in range(6):
        w0, w1, w2 = Jm[0, j], Jm[1, j], Jm[2, j]
        z0, z1, z2 = Jm[3, j], Jm[4, j], Jm[5, j]
        # -m^ w - f^ z
        k0 = (m3 * w1 - m2 * w2) + (f3 * z1 - f2 * z2)
        k1 = (-m3 * w0 + m1 * w2) + (-f3 * z0 + f1 * z2)
        k2 = (m2 * w0 - m1 * w1) + (f2 * z0 - f1 * z1)
        # -f^ w
        k3 = f3 * w1 - f2 * w2
        k4 = -f3 * w0 + f1 * w2
        k5 = f2 * w0 - f1 * w1
        Pm[0, j] = y[6 + j] + 0.5 * k0
        Pm[1, j] = y[12 + j] + 0.5 * k1
        Pm[2, j] = y[18 + j] + 0.5 * k2
        Pm[3, j] = y[24 + j] + 0.5 * k3
        Pm[4, j] = y[30 + j] + 0.5 * k4
        Pm[5, j] = y[36 + j] + 0.5 * k5


@_jit
def _frame_scaled(y, Jm, Pm, dsc):
    """The canonical frame in the counting metric: D J and D^-1 P, D = diag(dsc) (a symplectic
    scaling: inertias, the sign of det J and conjugate points are unchanged; it only decides
    which planes count as far apart, see SCALE_ROT)."""
    _frame(y, Jm, Pm)
    for i in range(6):
        d = dsc[i]
        for j in range(6):
            Jm[i, j] *= d
            Pm[i, j] /= d


@_jit
def _near_identity(Pm):
    s = 0.0
    for i in range(6):
        for j in range(6):
            d = Pm[i, j] - (1.0 if i == j else 0.0)
            s += d * d
    return s <= 0.25


@_jit
def _dense(y0, K, h, theta, lo, hi, out):
    """Dormand-Prince 4th-order dense output at t_old + theta h, components lo..hi-1."""
    t1 = theta
    t2 = theta * theta
    t3 = t2 * theta
    t4 = t3 * theta
    q0 = _P[0, 0] * t1 + _P[0, 1] * t2 + _P[0, 2] * t3 + _P[0, 3] * t4
    q2 = _P[2, 0] * t1 + _P[2, 1] * t2 + _P[2, 2] * t3 + _P[2, 3] * t4
    q3 = _P[3, 0] * t1 + _P[3, 1] * t2 + _P[3, 2] * t3 + _P[3, 3] * t4
    q4 = _P[4, 0] * t1 + _P[4, 1] * t2 + _P[4, 2] * t3 + _P[4, 3] * t4
    q5 = _P[5, 0] * t1 + _P[5, 1] * t2 + _P[5, 2] * t3 + _P[5, 3] * t4
    q6 = _P[6, 0] * t1 + _P[6, 1] * t2 + _P[6, 2] * t3 + _P[6, 3] * t4
    for i in range(lo, hi):  # row 1 of _P is zero
        out[i - lo] = y0[i] + h * (
            K[0, i] * q0 + K[2, i] * q2 + K[3, i] * q3 + K[4, i] * q4 + K[5, i] * q5
            + K[6, i] * q6
        )


@_jit
def _col_norms(Jm, Pm):
    """Product of the column norms of the frame (J; P) (Hadamard's bound on its volume)."""
    prod = 1.0
    for j in range(6):
        s = 0.0
        for k in range(6):
            s += Jm[k, j] * Jm[k, j] + Pm[k, j] * Pm[k, j]
        prod *= s
    return np.sqrt(prod)


@_jit
def _proxy_signed(Pm, vol, W):
    """det P / vol, vol the product of the frame's column norms.

    Zero means P is singular (to working precision); the sign is what the bookkeeping uses: a
    single pole of W_0 = J P^-1 flips it.
    """
    for i in range(6):
        for j in range(6):
            W[i, j] = Pm[i, j]
    d = _lu_det(W, 6)
    if vol <= 0.0 or not np.isfinite(vol):
        return 0.0
    return d / vol


@_jit
def _q_positive_definite(Jm, Pm, W):
    """Is Q_0 = P^T J positive definite (n_-(Q_0) = 0)? Cholesky after scaling."""
    for i in range(6):
        for j in range(i, 6):
            s = 0.0
            for k in range(6):
                s += Pm[k, i] * Jm[k, j] + Pm[k, j] * Jm[k, i]
            W[i, j] = 0.5 * s
            W[j, i] = 0.5 * s
    for i in range(6):
        if W[i, i] <= 0.0:
            return False
    for i in range(6):
        si = 1.0 / np.sqrt(W[i, i])
        for j in range(6):
            W[i, j] *= si
            W[j, i] *= si
    return _chol_logdet(W, 6) > np.log(1e-13)


@_jit
def _det_sign_j(Jm, W):
    for i in range(6):
        for j in range(6):
            W[i, j] = Jm[i, j]
    d = _lu_det(W, 6)
    return 1 if d > 0.0 else (-1 if d < 0.0 else 0)


@_jit
def _det_sign_cond(Jm, W):
    """(sign of det J, smallest over largest LU pivot of the row- and column-equilibrated J).

    The pivot ratio is a cheap estimate of 1 / cond(J): a sign of det J is trusted from a
    loose integration only where it is well above the integration's relative error.
    """
    for i in range(6):
        big = 0.0
        for j in range(6):
            big = max(big, abs(Jm[i, j]))
        sc = 1.0 / big if big > 0.0 else 1.0
        for j in range(6):
            W[i, j] = Jm[i, j] * sc
    for j in range(6):
        big = 0.0
        for i in range(6):
            big = max(big, abs(W[i, j]))
        sc = 1.0 / big if big > 0.0 else 1.0
        for i in range(6):
            W[i, j] *= sc
    det = 1.0
    pmin = np.inf
    pmax = 0.0
    for k in range(6):
        p = k
        big = abs(W[k, k])
        for i in range(k + 1, 6):
            if abs(W[i, k]) > big:
                big = abs(W[i, k])
                p = i
        if big == 0.0:
            return 0, 0.0
        if p != k:
            for j in range(6):
                tmp = W[k, j]
                W[k, j] = W[p, j]
                W[p, j] = tmp
            det = -det
        piv = W[k, k]
        det *= piv
        pmin = min(pmin, abs(piv))
        pmax = max(pmax, abs(piv))
        for i in range(k + 1, 6):
            f = W[i, k] / piv
            for j in range(k + 1, 6):
                W[i, j] -= f * W[k, j]
    return (1 if det > 0.0 else -1), pmin / pmax


@_jit
def _inverse(A, Ainv, M):
    """Ainv = A^-1 for a 6x6 A (Gauss-Jordan, partial pivoting, M a (6, 12) scratch);
    returns |min pivot| / |max pivot| (0 if singular)."""
    for i in range(6):
        for j in range(6):
            M[i, j] = A[i, j]
            M[i, 6 + j] = 1.0 if i == j else 0.0
    pmin = np.inf
    pmax = 0.0
    for k in range(6):
        p = k
        big = abs(M[k, k])
        for i in range(k + 1, 6):
            if abs(M[i, k]) > big:
                big = abs(M[i, k])
                p = i
        if big == 0.0:
            return 0.0
        if p != k:
            for j in range(12):
                tmp = M[k, j]
                M[k, j] = M[p, j]
                M[p, j] = tmp
        piv = M[k, k]
        pmin = min(pmin, abs(piv))
        pmax = max(pmax, abs(piv))
        for j in range(12):
            M[k, j] /= piv
        for i in range(6):
            if i != k:
                f = M[i, k]
                if f != 0.0:
                    for j in range(12):
                        M[i, j] -= f * M[k, j]
    for i in range(6):
        for j in range(6):
            Ainv[i, j] = M[i, 6 + j]
    return pmin / pmax


@_jit
def _gershgorin_max(G):
    """An upper bound on the largest eigenvalue of the symmetric positive semidefinite 6x6 G:
    the smaller of the trace and the largest row abs sum (Gershgorin)."""
    big = 0.0
    tr = 0.0
    for i in range(6):
        r = 0.0
        for j in range(6):
            r += abs(G[i, j])
        big = max(big, r)
        tr += G[i, i]
    return min(big, tr)


@_jit
def _plane_turn(Jo, Po, Jm, Pm, W, C, Gn, L):
    """The sine of the largest principal angle between the plane of (Jm; Pm) and that of the
    orthonormal (Jo; Po): how far the plane has turned in a step.

    With Z_new = (Jm; Pm), Gn = Z_new^T Z_new = L L^T (Cholesky) and C = Z_old^T Z_new,
    Q = Z_new L^-T is an orthonormal basis of the new plane and E = Z_old^T Q = C L^-T has the
    cosines of the principal angles as its singular values, so sin^2 of the largest one is
    lambda_max(I - E^T E), bounded above by the trace or Gershgorin (_gershgorin_max). This
    holds however far Z_new is from orthonormal (the columns of a long step's frame skew: the
    smallest column norm, used here before, overstates sigma_min(Z_new) and so understated the
    turn). Returns inf if Gn is not numerically positive definite. W, C (6, 6) are scratch;
    Gn receives Z_new^T Z_new and L its Cholesky factor, which _renormalize_chol reuses.
    """
    for i in range(6):
        for j in range(6):
            v = 0.0
            for k in range(6):
                v += Jo[k, i] * Jm[k, j] + Po[k, i] * Pm[k, j]
            C[i, j] = v
    for i in range(6):
        for j in range(i, 6):
            v = 0.0
            for k in range(6):
                v += Jm[k, i] * Jm[k, j] + Pm[k, i] * Pm[k, j]
            Gn[i, j] = v
            Gn[j, i] = v
    if not _cholesky(Gn, L):
        return np.inf
    # E = C L^-T, row by row: L e_i^T = c_i^T (forward substitution), into W
    for i in range(6):
        for j in range(6):
            v = C[i, j]
            for k in range(j):
                v -= L[j, k] * W[i, k]
            W[i, j] = v / L[j, j]
    # I - E^T E (positive semidefinite: cosines <= 1), into C
    for i in range(6):
        for j in range(i, 6):
            v = 1.0 if i == j else 0.0
            for k in range(6):
                v -= W[k, i] * W[k, j]
            C[i, j] = v
            C[j, i] = v
    lam = max(0.0, _gershgorin_max(C))
    return np.sqrt(lam)


@_jit
def _cholesky(G, L):
    """G = L L^T for a symmetric 6x6 G: L lower triangular (zeros above the diagonal).
    Returns False if G is not numerically positive definite."""
    for j in range(6):
        d = G[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 1e-300:
            return False
        d = np.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, 6):
            v = G[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@_jit
def _apply_upper(y, k0, Racc, R, T):
    """(M; J) <- (M; J) R^-1, k0 <- k0 R^-1 and Racc <- R Racc for an upper triangular R (the
    change of frame of a renormalisation, see _renormalize). T (6, 6) is scratch."""
    for base in (6, 42):
        _right_solve_upper(y, base, R)
        _right_solve_upper(k0, base, R)
    for i in range(6):
        for j in range(6):
            v = 0.0
            for k in range(i, 6):
                v += R[i, k] * Racc[k, j]
            T[i, j] = v
    for i in range(6):
        for j in range(6):
            Racc[i, j] = T[i, j]


@_jit
def _renormalize_chol(y, k0, Racc, L, T):
    """Make the counting frame orthonormal from the Cholesky factor L of its Gram matrix
    Z^T Z = L L^T (left by _plane_turn): (M; J) <- (M; J) L^-T, so that Z <- Z L^-T, and
    Racc <- L^T Racc (see _renormalize). L is overwritten by L^T; T (6, 6) is scratch."""
    for i in range(6):
        for j in range(i + 1, 6):
            L[i, j] = L[j, i]
            L[j, i] = 0.0
    _apply_upper(y, k0, Racc, L, T)


@_jit
def _sin_vertical(Po, W):
    """A lower bound on the sine of the least angle between the plane of the orthonormal frame
    (X; Y) and the vertical {x = 0}, i.e. on sigma_min(X): X^T X + Y^T Y = I, so
    sigma_min(X)^2 = 1 - lambda_max(Y^T Y), with lambda_max bounded above (Gershgorin)."""
    for i in range(6):
        for j in range(i, 6):
            v = 0.0
            for k in range(6):
                v += Po[k, i] * Po[k, j]
            W[i, j] = v
            W[j, i] = v
    return np.sqrt(max(0.0, 1.0 - _gershgorin_max(W)))


@_jit
def _far_reference(X, Y, S, W, G, Gi, M):
    """A reference S (symmetric) whose graph {p = S x} is far from the plane of (X; Y).

    (X; Y) = (J; P) must be orthonormal. The plane spanned by (-Y; X) meets it at 90 degrees
    in every principal angle; turned by phi it stays at 90 - |phi| degrees. With
    G = -(sin(phi) X + cos(phi) Y), H = cos(phi) X - sin(phi) Y it is the graph of S = H G^-1,
    provided G is invertible: phi is chosen in {0, +-pi/8, +-pi/4} for the best-conditioned G.
    So the singular set of the reference is >= 45 degrees away from the plane.
    G, Gi (6, 6) and M (6, 12) are scratch.
    """
    best = -1.0
    bphi = 0.0
    for phi in (0.0, np.pi / 8, -np.pi / 8, np.pi / 4, -np.pi / 4):
        c = np.cos(phi)
        sn = np.sin(phi)
        for i in range(6):
            for j in range(6):
                G[i, j] = -(sn * X[i, j] + c * Y[i, j])
        q = _inverse(G, Gi, M)
        if q > best:
            best = q
            bphi = phi
        if q > 0.1:
            break
    if bphi != phi:
        c = np.cos(bphi)
        sn = np.sin(bphi)
        for i in range(6):
            for j in range(6):
                G[i, j] = -(sn * X[i, j] + c * Y[i, j])
        _inverse(G, Gi, M)
    c = np.cos(bphi)
    sn = np.sin(bphi)
    for i in range(6):
        for j in range(6):
            v = 0.0
            for k in range(6):
                v += (c * X[i, k] - sn * Y[i, k]) * Gi[k, j]
            W[i, j] = v
    for i in range(6):
        for j in range(6):
            S[i, j] = 0.5 * (W[i, j] + W[j, i])


@_jit
def _n_neg_qs(Jm, Pm, S, W, perm, A):
    """n_-(Q_S) for Q_S = (P - S J)^T J, symmetrised; -1 if Q_S is singular (A is scratch)."""
    for i in range(6):
        for j in range(6):
            v = Pm[i, j]
            for k in range(6):
                v -= S[i, k] * Jm[k, j]
            A[i, j] = v
    for i in range(6):
        for j in range(i, 6):
            sm = 0.0
            for k in range(6):
                sm += A[k, i] * Jm[k, j] + A[k, j] * Jm[k, i]
            W[i, j] = 0.5 * sm
            W[j, i] = 0.5 * sm
    return _n_negative(W, 6, perm)


@_jit
def _locate(y, K, h, S, n_start, s_start, ytmp, Jo, Po, W, perm, dsc, A):
    """Bisect the dense output for the first conjugate point in the step; theta in (0, 1].

    The event at theta is a drop of n_-(Q_S) below n_start or a sign change of det J. The
    dense output of the stored (M, J) is in the frame normalised at the step's start.
    """
    lo = 0.0
    hi = 1.0
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        _dense(y, K, h, mid, 0, NV, ytmp)
        _frame_scaled(ytmp, Jo, Po, dsc)
        nm = _n_neg_qs(Jo, Po, S, W, perm, A)
        sm = _det_sign_j(Jo, W)
        if nm >= n_start and sm == s_start:
            lo = mid
        else:
            hi = mid
    return hi


@_jit
def _right_solve_upper(v, base, R):
    """The 6x6 block v[base:base+36] (row-major) <- block R^-1, R upper triangular."""
    for i in range(6):
        for j in range(6):
            x = v[base + 6 * i + j]
            for k in range(j):
                x -= v[base + 6 * i + k] * R[k, j]
            v[base + 6 * i + j] = x / R[j, j]


@_jit
def _renormalize(y, k0, Racc, canonical, dsc, Y, R, T, Jt, Pt):
    """Right-multiply the columns of (M; J) by R^-1, R from the QR factorisation of the frame.

    canonical False: the frame is Y = (M; J), which becomes orthonormal. canonical True: the
    frame is (J; P) (P = M + K J / 2), which becomes orthonormal, so that normalised
    determinants of P - r J are exactly products of sines of principal angles.
    The ODE for (M, J) is linear, so (M; J) R^-1 solves it too (and k0, its derivative, becomes
    k0 R^-1); the plane spanned by (J, P) is unchanged, Q_r changes by the congruence
    R^-T Q_r R^-1 (same inertia) and det J by det R^-1 > 0 (same sign). Racc <- R Racc keeps
    the factor, so that the true (M, J) is the stored one times Racc. Y (12, 6), R, T, Jt, Pt
    (6, 6) are scratch.
    """
    if canonical:
        _frame_scaled(y, Jt, Pt, dsc)
        for i in range(6):
            for j in range(6):
                Y[i, j] = Jt[i, j]
                Y[6 + i, j] = Pt[i, j]
    else:
        for i in range(6):
            for j in range(6):
                Y[i, j] = y[6 + 6 * i + j]
                Y[6 + i, j] = y[42 + 6 * i + j]
    for i in range(6):
        for j in range(6):
            R[i, j] = 0.0
    for j in range(6):  # modified Gram-Schmidt
        for k in range(j):
            d = 0.0
            for i in range(12):
                d += Y[i, k] * Y[i, j]
            R[k, j] = d
            for i in range(12):
                Y[i, j] -= d * Y[i, k]
        nrm = 0.0
        for i in range(12):
            nrm += Y[i, j] * Y[i, j]
        nrm = np.sqrt(nrm)
        R[j, j] = nrm
        for i in range(12):
            Y[i, j] /= nrm
    _apply_upper(y, k0, Racc, R, T)


@_jit
def _frame_growth(y):
    """Largest column norm of Y = (M; J)."""
    big = 0.0
    for j in range(6):
        v = 0.0
        for i in range(6):
            v += y[6 + 6 * i + j] ** 2 + y[42 + 6 * i + j] ** 2
        big = max(big, v)
    return np.sqrt(big)


@_jit
def _locate_sign(y, K, h, s_start, ytmp, Jt, W):
    """Bisect the dense output for the sign change of det J in the step; theta in (0, 1]."""
    lo = 0.0
    hi = 1.0
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        _dense(y, K, h, mid, 42, 78, ytmp)
        for i in range(6):
            for j in range(6):
                Jt[i, j] = ytmp[6 * i + j]
        if _det_sign_j(Jt, W) == s_start:
            lo = mid
        else:
            hi = mid
    return hi


@_jit
def _failed(info, t, n_acc, n_rej):
    """integrate's FAILED, with info = (where it stopped, accepted and rejected steps)."""
    info[0] = t
    info[1] = n_acc
    info[2] = n_rej
    return FAILED


@_jit
def _copy_checkpoint(n, y, k0, Jo, Po, Racc, y2, k02, Jo2, Po2, Racc2):
    """(y[:n], k0[:n], Jo, Po, Racc) -> (y2, k02, Jo2, Po2, Racc2): the screening pass's
    checkpoint, kept or restored (copies only)."""
    for i in range(n):
        y2[i] = y[i]
        k02[i] = k0[i]
    for i in range(6):
        for j in range(6):
            Jo2[i, j] = Jo[i, j]
            Po2[i, j] = Po[i, j]
    for i in range(6):
        for j in range(6):
            Racc2[i, j] = Racc[i, j]


@_jit
def integrate(a, ci, rtol, atol, opts, t_out, out_lo, out_hi, y_end, y_out, info, conj_out):
    """Integrate the unit rod from mu(0) = a over t in [0, 1].

    a: (6,) chart point (unit rod); ci: (1/c1, 1/c2, 1/c3); rtol, atol: error tolerances.
    opts: OPT_* flags. t_out: sorted output times in [0, 1]; y_out[k, :] receives components
    out_lo..out_hi-1 of y(t_out[k]) (dense output). y_end: (NY,) receives y at the last point.
    info: (4,) float: [0] first conjugate point (if unstable; else the end time), [1] accepted
    steps, [2] rejected steps, [3] conjugate points counted with multiplicity (all of (0, 1]
    with OPT_FULL, else those in the step where the first one was found).
    conj_out: receives the conjugate points found, repeated by multiplicity (as many as fit).

    Returns STABLE, UNSTABLE or FAILED (step limit, non-finite state).
    """
    # with weight (ci.shape[0] > 3) the load in body coordinates needs R: the pose is integrated
    n = NY if (opts & OPT_POSE) or ci.shape[0] > 3 else NV
    verdict = (opts & OPT_VERDICT) != 0
    full = (opts & OPT_FULL) != 0
    screen_only = (opts & OPT_SCREEN_ONLY) != 0 and not full
    screen = ((opts & OPT_SCREEN) != 0 or screen_only) and not full
    y = np.empty(NY)
    ynew = np.empty(NY)
    yt = np.empty(NY)
    K = np.empty((7, NY))
    Jm = np.empty((6, 6))
    Pm = np.empty((6, 6))
    Jo = np.empty((6, 6))
    Po = np.empty((6, 6))
    W = np.empty((6, 6))
    perm = np.empty(6, np.int64)
    dtmp = np.empty(NY)
    # checkpoint for the screening pass
    y_ck = np.empty(NY)
    k0_ck = np.empty(NY)
    Jo_ck = np.empty((6, 6))
    Po_ck = np.empty((6, 6))
    Racc = np.eye(6)
    Racc_ck = np.eye(6)
    cbar = (ci[0] * ci[1] * ci[2]) ** (-1.0 / 3.0)
    dsc = np.empty(6)
    for i in range(3):
        dsc[i] = SCALE_ROT * np.sqrt(cbar)
        dsc[3 + i] = SCALE_TRANS * np.sqrt(cbar)
    # scratch for the counting mode's linear algebra
    sY = np.empty((12, 6))
    sR = np.empty((6, 6))
    sT = np.empty((6, 6))
    sJ = np.empty((6, 6))
    sP = np.empty((6, 6))
    sM = np.empty((6, 12))
    S_ref = np.empty((6, 6))  # the counting reference of the current step (M_COUNT)
    s_ref_ok = False  # sin_v is known for the current step's start
    counted = False  # S_ref and n_ref_start are known for it
    sin_v = 0.0
    n_ref_start = 0
    rot = 0.0
    initial_state(a, n, y)
    rhs(y, ci, n, K[0])
    # initial step: about the step DOPRI5 settles on for the fastest scale (|u| and
    # sqrt(|f| / c) bound the rates); error control shrinks it if needed. A smaller start
    # (0.2 rtol**0.2 / rate) costs two or three more steps of ramp-up per call.
    fn = np.sqrt(a[3] * a[3] + a[4] * a[4] + a[5] * a[5])
    cmax = max(ci[0], max(ci[1], ci[2]))
    mn = np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    rate = 1.0 + mn * cmax + np.sqrt(fn * cmax)
    h = min(0.05, 2.0 * rtol**0.2 / rate)
    t = 0.0
    n_acc = 0
    n_rej = 0
    n_conj = 0
    k_out = 0
    n_out = t_out.shape[0]
    while k_out < n_out and t_out[k_out] <= 0.0:
        for i in range(out_lo, out_hi):
            y_out[k_out, i - out_lo] = y[i]
        k_out += 1
    # verdict bookkeeping: see the module docstring
    mode = M_TRUSTED
    s_j = 1  # sign of det J at the last step point
    v_old = 1.0  # column-norm volume of the frame at the last step point
    p_old = 1.0  # normalised det P there
    t_ck = 0.0
    h_ck = 0.0
    kout_ck = 0
    v_ck = 1.0
    p_ck = 1.0
    s_ck = 1
    status = STABLE
    t_conj = 2.0
    n_rec = 0

    max_steps = 200000
    a10 = _A[1, 0]
    a20, a21 = _A[2, 0], _A[2, 1]
    a30, a31, a32 = _A[3, 0], _A[3, 1], _A[3, 2]
    a40, a41, a42, a43 = _A[4, 0], _A[4, 1], _A[4, 2], _A[4, 3]
    a50, a51, a52, a53, a54 = _A[5, 0], _A[5, 1], _A[5, 2], _A[5, 3], _A[5, 4]
    b0, b2, b3, b4, b5 = _B[0], _B[2], _B[3], _B[4], _B[5]
    e0, e2, e3, e4, e5, e6 = _E[0], _E[2], _E[3], _E[4], _E[5], _E[6]
    while True:
        if t >= 1.0:
            if mode == M_SCREEN and not screen_only:
                # no sign change of det J: redo the stretch past the first pole with the
                # full count, which also sees conjugate points of even multiplicity
                mode = M_COUNT
                t = t_ck
                h = h_ck
                k_out = kout_ck
                _copy_checkpoint(n, y_ck, k0_ck, Jo_ck, Po_ck, Racc_ck, y, K[0], Jo, Po, Racc)
                v_old = v_ck
                p_old = p_ck
                s_j = s_ck
                _renormalize(y, K[0], Racc, True, dsc, sY, sR, sT, sJ, sP)
                _frame_scaled(y, Jo, Po, dsc)
                s_ref_ok = False
                continue
            break
        if n_acc + n_rej > max_steps:
            return _failed(info, t, n_acc, n_rej)
        if t + h > 1.0:
            h = 1.0 - t
        for i in range(n):
            yt[i] = y[i] + h * (a10 * K[0, i])
        rhs(yt, ci, n, K[1])
        for i in range(n):
            yt[i] = y[i] + h * (a20 * K[0, i] + a21 * K[1, i])
        rhs(yt, ci, n, K[2])
        for i in range(n):
            yt[i] = y[i] + h * (a30 * K[0, i] + a31 * K[1, i] + a32 * K[2, i])
        rhs(yt, ci, n, K[3])
        for i in range(n):
            yt[i] = y[i] + h * (a40 * K[0, i] + a41 * K[1, i] + a42 * K[2, i] + a43 * K[3, i])
        rhs(yt, ci, n, K[4])
        for i in range(n):
            yt[i] = y[i] + h * (
                a50 * K[0, i] + a51 * K[1, i] + a52 * K[2, i] + a53 * K[3, i] + a54 * K[4, i]
            )
        rhs(yt, ci, n, K[5])
        for i in range(n):
            ynew[i] = y[i] + h * (
                b0 * K[0, i] + b2 * K[2, i] + b3 * K[3, i] + b4 * K[4, i] + b5 * K[5, i]
            )
        rhs(ynew, ci, n, K[6])
        err = 0.0
        for i in range(n):
            e = h * (
                e0 * K[0, i] + e2 * K[2, i] + e3 * K[3, i] + e4 * K[4, i] + e5 * K[5, i]
                + e6 * K[6, i]
            )
            sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
            err += (e / sc) * (e / sc)
        err = np.sqrt(err / n)
        if not np.isfinite(err):
            if h < 1e-12:
                return _failed(info, t, n_acc, n_rej)
            h *= 0.25
            n_rej += 1
            continue
        if err > 1.0:
            h *= max(0.2, 0.9 * err**-0.2)
            n_rej += 1
            continue
        # ---- the step is accurate; the verdict may still ask for a smaller one ----
        event = False
        if verdict and (t_conj > 1.0 or full):
            if mode == M_SCREEN:
                for i in range(6):
                    for j in range(6):
                        Jm[i, j] = ynew[42 + 6 * i + j]
            elif mode != M_COUNT:  # the counting mode takes the scaled frame below
                _frame(ynew, Jm, Pm)
            if mode == M_TRUSTED and not _near_identity(Pm):
                # the last point of the stretch: n_0 = 0 and det J > 0 there (theory)
                _frame(y, Jo, Po)
                v_old = _col_norms(Jo, Po)
                p_old = _proxy_signed(Po, v_old, W)
                mode = M_PD
                first = True
            else:
                first = False
            if mode == M_PD:
                v_new = _col_norms(Jm, Pm)
                p_new = _proxy_signed(Pm, v_new, W)
                if (p_old * p_new > 0.0 and min(abs(p_old), abs(p_new)) >= PROXY_MIN
                        and _q_positive_definite(Jm, Pm, W)):
                    # W_0 stays positive definite and has no pole: no conjugate point
                    s_j = 1 if p_new > 0.0 else -1
                    v_old = v_new
                    p_old = p_new
                    for i in range(6):
                        for j in range(6):
                            Jo[i, j] = Jm[i, j]
                            Po[i, j] = Pm[i, j]
                elif first:
                    # keep W_0 (n_0 = 0 is known for it) and shrink the step instead
                    mode = M_TRUSTED
                    h *= 0.5
                    n_rej += 1
                    continue
                elif screen:
                    # the first pole of W_0: keep the step's start, screen by det J's sign
                    mode = M_SCREEN
                    t_ck = t
                    h_ck = h
                    kout_ck = k_out
                    _copy_checkpoint(n, y, K[0], Jo, Po, Racc, y_ck, k0_ck, Jo_ck, Po_ck, Racc_ck)
                    v_ck = v_old
                    p_ck = p_old
                    s_ck = s_j
                else:
                    # start counting: orthonormalise the frame at the step's start, redo it
                    mode = M_COUNT
                    _renormalize(y, K[0], Racc, True, dsc, sY, sR, sT, sJ, sP)
                    _frame_scaled(y, Jo, Po, dsc)
                    s_ref_ok = False
                    n_rej += 1
                    continue
            if mode == M_SCREEN:
                s_new, c_new = _det_sign_cond(Jm, W)
                if c_new >= SCREEN_COND_MIN:
                    # a point where the sign of det J is reliable at this tolerance; a change
                    # from the last such point proves an odd number of conjugate points since
                    if s_new != s_j:
                        n_conj += 1
                        event = True
                        status = UNSTABLE
                        t_conj = t + h
                        if (opts & OPT_LOCATE) != 0:
                            t_conj = t + h * _locate_sign(y, K, h, s_j, dtmp, Jo, W)
                        if conj_out.shape[0] > 0:
                            conj_out[0] = t_conj
                            n_rec = 1
                    s_j = s_new
            if mode == M_COUNT:
                _frame_scaled(ynew, Jm, Pm, dsc)
                # Jo, Po: the orthonormal frame at the step's start. The step is counted with
                # the reference S_ref built there (at >= 45 degrees from the plane in every
                # principal angle) if the plane turns by less than ROT_MAX in the step.
                rot = _plane_turn(Jo, Po, Jm, Pm, W, sT, sJ, sP)
                if not s_ref_ok:
                    # sine of the plane's least angle to the vertical {x = 0} at the step's
                    # start: sigma_min of the J block of the orthonormal frame (lower bound)
                    sin_v = _sin_vertical(Po, W)
                    s_ref_ok = True
                    counted = False
                far = np.arcsin(min(1.0, sin_v)) > ANGLE_SAFETY * np.arcsin(min(1.0, rot))
                if far:
                    # the bound compares end points only; a sign change of det J at the step's
                    # end proves the plane met the vertical after all: count the step
                    s_end = _det_sign_j(Jm, W)
                    if s_end != 0 and s_end != s_j:
                        far = False
                if not far and rot > ROT_MAX:
                    # near the vertical the step is counted with a reference 45 degrees away:
                    # the plane must turn less than that
                    if h > 1e-9:
                        h *= max(0.2, 0.8 * ROT_MAX / rot)
                        n_rej += 1
                        continue
                    return _failed(info, t, n_acc, n_rej)
                if far:
                    # the plane cannot reach the vertical in this step: no conjugate point
                    n_start = 0
                    n_new = 0
                    s_new = s_j
                else:
                    if not counted:
                        _far_reference(Jo, Po, S_ref, W, sR, sT, sM)
                        n_ref_start = _n_neg_qs(Jo, Po, S_ref, W, perm, sR)
                        counted = True
                    n_start = n_ref_start
                    n_new = _n_neg_qs(Jm, Pm, S_ref, W, perm, sR)
                    s_new = _det_sign_j(Jm, W)
                # conjugate points in (t, t + h]: n_-(Q_S) dropped (exactly their number, with
                # multiplicity, since no pole of W_S can occur in the step), det J changed
                # sign (an odd number), or Q_S is singular at t + h (J singular there)
                if n_new < 0 or n_new < n_start or (s_new != 0 and s_new != s_j):
                    k_ev = max(1, n_start - n_new)
                    n_conj += k_ev
                    t_ev = t + h
                    if (opts & OPT_LOCATE) != 0:
                        t_ev = t + h * _locate(y, K, h, S_ref, n_start, s_j, dtmp, Jo, Po, W,
                                               perm, dsc, sR)
                    for _q in range(k_ev):
                        if n_rec < conj_out.shape[0]:
                            conj_out[n_rec] = t_ev
                            n_rec += 1
                    if t_conj > 1.0:
                        event = True
                        t_conj = t_ev
                        status = UNSTABLE
                if s_new != 0:
                    s_j = s_new
        # dense output for the requested times in (t, t + h]
        tn = t + h
        while k_out < n_out and t_out[k_out] <= tn:
            _dense(y, K, h, (t_out[k_out] - t) / h, out_lo, out_hi, y_out[k_out])
            k_out += 1
        for i in range(n):
            y[i] = ynew[i]
            K[0, i] = K[6, i]
        t = tn
        n_acc += 1
        if mode == M_COUNT:
            # keep the canonical frame orthonormal while counting (module docstring), from the
            # Cholesky factor of its Gram matrix that _plane_turn left in sP (an accepted step
            # has one: where Gn is not positive definite the turn is inf and the step retried)
            _renormalize_chol(y, K[0], Racc, sP, sJ)
            _frame_scaled(y, Jo, Po, dsc)
            s_ref_ok = False
        elif mode != M_TRUSTED and _frame_growth(y) > RENORM_MAX:
            _renormalize(y, K[0], Racc, False, dsc, sY, sR, sT, sJ, sP)
            if verdict and mode != M_SCREEN:
                _frame(y, Jo, Po)
                v_old = _col_norms(Jo, Po)
                p_old = _proxy_signed(Po, v_old, W)
        h_now = h
        if err < 1e-10:
            h *= 5.0
        else:
            h *= min(5.0, 0.9 * err**-0.2)
        if mode == M_COUNT and rot > 0.0:
            # the plane turns about linearly with the step: keep it within the next step's
            # allowance (0.8 ROT_MAX near the vertical, else what the distance to it allows)
            allow = max(0.8 * ROT_MAX, 0.8 * np.sin(np.arcsin(min(1.0, sin_v)) / ANGLE_SAFETY))
            h = min(h, h_now * allow / rot)
        if event and not full:
            break
    for i in range(n):
        y_end[i] = y[i]
    for blk in (6, 42):  # the true M and J: stored columns times the factor Racc
        for i in range(6):
            for j in range(6):
                v = 0.0
                for k in range(6):
                    v += y[blk + 6 * i + k] * Racc[k, j]
                y_end[blk + 6 * i + j] = v
    info[0] = t_conj if status == UNSTABLE else t
    info[1] = n_acc
    info[2] = n_rej
    info[3] = n_conj
    return status


@_jit
def chart_nu2(a, ci):
    """nu^2 of the chart test (rod.py) for a unit-rod point: |(u2, u3, u2', u3')(0)|^2; a is
    in the chart iff nu^2 > chart_tol^2. The only implementation of the test.

    With weight (ci[3:6] = w) nu^2 gains |(u2'', u3'')(0)|^2 at (a2, a3, a5, a6) = 0, i.e.
    (w3 / c2)^2 + (w2 / c3)^2 (module docstring, "the chart"): the base carries a load across
    the rod, which curves it, and only a rod along the weight can be straight."""
    nu2 = ((a[1] * ci[1]) ** 2 + (a[2] * ci[2]) ** 2 + (a[5] * ci[1]) ** 2
           + (a[4] * ci[2]) ** 2)
    if ci.shape[0] > 3:
        nu2 += (ci[5] * ci[1]) ** 2 + (ci[4] * ci[2]) ** 2
    return nu2


@_jit
def chart_nu2_batch(U, ci, out):
    """out[k] = chart_nu2(U[k], ci) for unit-rod points U (k, 6)."""
    for k in range(U.shape[0]):
        out[k] = chart_nu2(U[k], ci)


@_jit
def two_pass(a, ci, rtol, atol, screen_rtol, opts, t_out, out_lo, out_hi, y_end, y_out, info):
    """Theorem 7 for one unit-rod chart point, in two passes; returns STABLE, UNSTABLE, FAILED.
    The one place of this policy (verdict, shapes_rows, tip_jacobian_rows).

    Pass 1 (skipped if ``screen_rtol <= 0``) screens at the loose ``screen_rtol`` (atol
    ``screen_rtol * VERDICT_ATOL_RATIO``) without the pose: a sign change of det J proves a
    conjugate point (unstable). Otherwise pass 2 decides with the full count at rtol, atol,
    with the extra ``opts`` (OPT_POSE) and the dense output of ``integrate``, so a stable
    verdict always comes from the accurate count with multiplicity.
    info[0] receives the first conjugate point's t (upper bound of its step) if unstable.
    """
    no_conj = np.empty(0)
    st = STABLE
    if screen_rtol > 0.0:
        t_none = np.empty(0)
        y_none = np.empty((0, 1))
        st = integrate(a, ci, screen_rtol, screen_rtol * VERDICT_ATOL_RATIO,
                       _int(OPT_VERDICT | OPT_SCREEN_ONLY), t_none, _int(0), _int(1), y_end,
                       y_none, info, no_conj)
    if st == UNSTABLE:
        return UNSTABLE
    return integrate(a, ci, rtol, atol, _int(opts | OPT_VERDICT), t_out, _int(out_lo),
                     _int(out_hi), y_end, y_out, info, no_conj)


@_jit
def verdict(a, ci, rtol, atol, screen_rtol, info):
    """Theorem 7 for one unit-rod chart point (``two_pass`` without the pose)."""
    y_end = np.empty(NY)
    t_out = np.empty(0)
    y_out = np.empty((0, 1))
    return two_pass(a, ci, rtol, atol, screen_rtol, _int(0), t_out, _int(0), _int(1), y_end,
                    y_out, info)


@_jit
def _unit_row(a, scale, u):
    """u = a * scale (a physical chart point to the unit rod's); False if a is not finite."""
    for i in range(6):
        if not np.isfinite(a[i]):
            return False
        u[i] = a[i] * scale[i]
    return True


@_jit
def is_stable_one(a_phys, ci, scale, chart_tol, rtol, atol, screen_rtol):
    """The single-point fast path of Rod.is_stable: chart test, unit scaling and verdict.

    Returns STABLE, UNSTABLE (also outside the chart), FAILED or NOT_FINITE.
    """
    u = np.empty(6)
    if not _unit_row(a_phys, scale, u):
        return NOT_FINITE
    if chart_nu2(u, ci) <= chart_tol * chart_tol:
        return UNSTABLE
    info = np.zeros(4)
    return verdict(u, ci, rtol, atol, screen_rtol, info)


@_jit
def first_fault(status):
    """(status, row) of a batch from its rows' status codes (the batches' encoding, above):
    (NOT_FINITE, the lowest such row) if a row is not finite, else (FAILED, the lowest such
    row) if an integration failed, else (STABLE, -1)."""
    for code in (NOT_FINITE, FAILED):
        for k in range(status.shape[0]):
            if status[k] == code:
                return code, k
    return STABLE, -1


@_jit
def stability_rows(lane, step, A, scale, length, ci, chart_tol, rtol, atol, screen_rtol, status,
                   stable, s_first):
    """Rod.stability for rows lane, lane + step, ... of the physical chart points A (k, 6):
    unit scaling (a * scale), the chart test and the verdict. status[k]: STABLE, UNSTABLE
    (also outside the chart, not integrated), FAILED or NOT_FINITE (see first_fault);
    stable[k]; s_first[k]: the first conjugate point's arclength (upper bound of its step),
    inf if stable, 0 outside the chart."""
    u = np.empty(6)
    for k in range(lane, A.shape[0], step):
        stable[k] = False
        if not _unit_row(A[k], scale, u):
            status[k] = NOT_FINITE
            continue
        t_first = 0.0
        if chart_nu2(u, ci) <= chart_tol * chart_tol:
            st = UNSTABLE
        else:
            info = np.zeros(4)
            st = verdict(u, ci, rtol, atol, screen_rtol, info)
            t_first = info[0]
        status[k] = st
        stable[k] = st == STABLE
        s_first[k] = np.inf if st == STABLE else t_first * length


@_jit
def tip_rows(lane, step, A, ci, rtol, atol, out_R, out_p, status):
    """Tip pose q(1) for rows lane, lane + step, ... of the unit-rod points A (k, 6) (status
    FAILED if the integration failed)."""
    no_conj = np.empty(0)
    t_out = np.empty(0)
    y_out = np.empty((0, 1))
    for k in range(lane, A.shape[0], step):
        y_end = np.empty(NY)
        info = np.zeros(4)
        st = integrate(
            A[k], ci, rtol, atol, _int(OPT_POSE), t_out, _int(0), _int(1), y_end, y_out, info,
            no_conj
        )
        status[k] = st
        for i in range(3):
            for j in range(3):
                out_R[k, i, j] = y_end[78 + 3 * i + j]
            out_p[k, i] = y_end[87 + i]


@_jit
def shapes_rows(lane, step, A, scale, length, ci, chart_tol, rtol, atol, screen_rtol, t_nodes,
                status, stable, s_first, tips, positions):
    """Rod.shapes (FREECONF's pass) for rows lane, lane + step, ... of the physical chart points
    A (k, 6): unit scaling (a * scale), the chart test, the verdict, the tip pose and the centre
    line at t_nodes, scaled back by ``length``.

    The screening pass (no pose) settles most unstable points; the others are integrated with
    the pose and the full count. ``screen_rtol <= 0`` skips the screening pass: the full count
    alone decides (the same verdicts; faster where most points are stable, as along a motion
    between valid states). status[k], stable[k], s_first[k] as in stability_rows; tips[k]:
    (4, 4), the identity unless stable; positions[k]: (len(t_nodes), 3), written only if
    stable.
    """
    m = t_nodes.shape[0]
    u = np.empty(6)
    for k in range(lane, A.shape[0], step):
        for i in range(4):
            for j in range(4):
                tips[k, i, j] = 0.0
        tips[k, 3, 3] = 1.0
        stable[k] = False
        if not _unit_row(A[k], scale, u):
            status[k] = NOT_FINITE
            continue
        if chart_nu2(u, ci) <= chart_tol * chart_tol:  # outside the chart: not integrated
            status[k] = UNSTABLE
            s_first[k] = 0.0 * length
            continue
        y_end = np.empty(NY)
        info = np.zeros(4)
        buf = np.empty((m, 3))
        st = two_pass(u, ci, rtol, atol, screen_rtol, _int(OPT_POSE), t_nodes, _int(I_P),
                      _int(I_P + 3), y_end, buf, info)
        status[k] = st
        if st == STABLE:
            stable[k] = True
            s_first[k] = np.inf
            for i in range(3):
                for j in range(3):
                    tips[k, i, j] = y_end[I_R + 3 * i + j]
                tips[k, i, 3] = y_end[I_P + i] * length
            for i in range(m):
                for j in range(3):
                    positions[k, i, j] = buf[i, j] * length
        else:
            s_first[k] = info[0] * length


@_jit
def jacobian_to_physical(y, length, out):
    """J(1) of a rod of the given length from the unit rod's state y (rod.py's module
    docstring): out = diag(1, 1, 1, L, L, L) J_unit diag(L, L, L, L^2, L^2, L^2)."""
    for i in range(6):
        r = 1.0 if i < 3 else length
        for j in range(6):
            c = length if j < 3 else length * length
            out[i, j] = (r * y[I_J + 6 * i + j]) * c


@_jit
def tip_jacobian_rows(lane, step, A, scale, length, ci, chart_tol, rtol, atol, screen_rtol,
                      verdict, tips, jac, status):
    """Tip pose q(L) and J(1) for rows lane, lane + step, ... of the physical chart points A
    (k, 6) in one pass (Newton, continuation), with the verdict (``two_pass``, screened at
    ``screen_rtol``) or (``verdict`` False) without it: unit scaling (a * scale), the chart
    test, the integration, and the tips and J scaled back.

    status[k] as in integrate (UNSTABLE outside the chart, not integrated; without the
    verdict STABLE means integrated); tips[k] (4, 4) (the rotation block as integrated) and
    jac[k] (6, 6) are filled where STABLE, NaN elsewhere.
    """
    no_conj = np.empty(0)
    t_out = np.empty(0)
    y_out = np.empty((0, 1))
    for k in range(lane, A.shape[0], step):
        for i in range(4):
            for j in range(4):
                tips[k, i, j] = np.nan
        for i in range(6):
            for j in range(6):
                jac[k, i, j] = np.nan
        u = np.empty(6)
        for i in range(6):
            u[i] = A[k, i] * scale[i]
        if chart_nu2(u, ci) <= chart_tol * chart_tol:  # outside the chart: not integrated
            status[k] = UNSTABLE
            continue
        y_end = np.empty(NY)
        info = np.zeros(4)
        if verdict:
            st = two_pass(u, ci, rtol, atol, screen_rtol, _int(OPT_POSE), t_out, _int(0), _int(1),
                          y_end, y_out, info)
        else:
            st = integrate(u, ci, rtol, atol, _int(OPT_POSE), t_out, _int(0), _int(1), y_end,
                           y_out, info, no_conj)
        status[k] = st
        if st == STABLE:
            for i in range(3):
                for j in range(3):
                    tips[k, i, j] = y_end[I_R + 3 * i + j]
                tips[k, i, 3] = y_end[I_P + i] * length
                tips[k, 3, i] = 0.0
            tips[k, 3, 3] = 1.0
            jacobian_to_physical(y_end, length, jac[k])
