"""The planar rod's kernel: equations (7)/(8) of Bretl & McCarthy (2014), section 3, with the
planar Jacobi system and the stability verdict (no conjugate point on (0, 1]).

Everything here is for the unit-length rod with stiffness c (k = 1 / c);
:mod:`rodplan.mechanics.planar` scales a physical rod to it exactly as the 3-D rod is scaled.

Chart. a = mu(0) = (m, f1, f2): the moment about the plane's normal and the force in the
plane, at the base, in the base frame; the 3-D chart's (a3, a4, a5). The paper's co-state is
p(0) = (f1, f2, m) (eq. (8) with q3(0) = 0), and its mu = (mu1, mu2, mu3) = (f1, f2, m).

State vector ``y`` (length ``NY = 24``)::

    y[0:3]    mu = (m, f1, f2)      eq. (8): m' = -f2, f1' = f2 u, f2' = -f1 u, u = m / c
    y[3:12]   M (3x3, row-major)    M = d mu / d a, M' = F M, M(0) = I
    y[12:21]  J (3x3, row-major)    J = vee(q^-1 dq/da) in se(2) (rotation, x, y),
                                    J' = G M + H J, J(0) = 0
    y[21:24]  (x, y, theta)         eq. (1): x' = cos theta, y' = sin theta, theta' = u

with F = d(mu')/d(mu) = [[0, 0, -1], [f2 k, 0, m k], [-f1 k, -m k, 0]], G = diag(k, 0, 0)
and H = -ad_xi for xi = (u, 1, 0): [[0, 0, 0], [0, 0, u], [1, -u, 0]]. This is exactly the
in-plane block (rows and columns 3, 4, 5 of the 3-D chart) of the 3-D Jacobi system at a
planar chart point, which decouples from the out-of-plane block (1, 2, 6) there; the
out-of-plane block is what a planar rod does not have (it cannot buckle out of its plane).

Verdict: a count of conjugate points with multiplicity, from the eigenvalues of a unitary
matrix (the Maslov-index picture of the 3-D kernel's count, which the 3x3 case makes cheap):

* With K(mu) the bracket form on se(2)* (K = [[0, f2, -f1], [-f2, 0, 0], [f1, 0, 0]]),
  the columns of (J; P), P = M + K J / 2, span a Lagrangian plane (J^T P symmetric; tested),
  and in these coordinates J' = G P + (H - G K / 2) J: the "B block" G >= 0.
* For a Lagrangian frame (X; Y), orthonormalised (QR), Z = X + iY is unitary and
  U = Z Z^T is a symmetric unitary matrix that depends on the plane only. X v = 0 iff U has
  the eigenvalue -1 (with the same multiplicity), so the conjugate points are the times at
  which an eigenvalue of U passes through -1, and their multiplicity is the number of
  eigenvalues there. Where Y is invertible, U = (W + i)(W - i)^-1 with W = X Y^-1 symmetric;
  an eigenvalue w of W gives the phase 2 atan2(1, w) of U's eigenvalue.
* Direction. At a conjugate point the eigenvalues of W_S = J (P - S J)^-1 cross zero only
  upwards (B block G >= 0, see the 3-D kernel's docstring), i.e. U's eigenvalues pass through
  -1 clockwise (phase decreasing through +-pi), never back. So with each eigenvalue's phase
  Phi_k(t) followed continuously, the conjugate points in (0, t] are counted, with
  multiplicity, by  N(t) = sum_k floor((pi - Phi_k(t)) / (2 pi)):  a double root (two
  eigenvalues at -1 at once) counts 2, and a tangency of det J (an even number of crossings
  close together) is two crossings of the tracked phases, not a sign change that is missed.
* Tracking. After every accepted step the three eigenvalues are matched to the previous
  ones (the best of the 6 permutations); the step is retried smaller if a phase moved by
  more than ROT_MAX (or if a phase crossed +-pi counter-clockwise, which theory forbids), and
  the phases at the step's midpoint (dense output) are checked against the same bound. The
  end and mid points do not bound the phases' excursion inside a step rigorously; the bound
  ROT_MAX = 0.3 (far below the pi a phase would need to go round unseen) is the margin.
* The start. At t = 0, J = 0, P = I and U = -I: all three phases start at pi and leave it
  clockwise (W_0 = J P^-1 is positive definite for small t > 0). While P stays near I
  (||P - I||_F <= 1/2 at the first step's end, else the first step is retried smaller) P is
  nonsingular, W_0 stays positive definite and no conjugate point is possible (Sturm
  separation, as in the 3-D kernel): the phases are then in (0, pi) and are taken as the
  tracked phases' initial values.
* Metric. Rotations are scaled by SCALE_ROT sqrt(c) and translations by SCALE_TRANS sqrt(c)
  (moments and forces by the inverses) before the frame is formed: a symplectic change of
  coordinates that leaves the conjugate points and their count unchanged (the 3-D kernel's).
* Near the abnormal set (a straight rod: m = f2 = 0) one eigenvalue of W is of order nu^2 for
  all t (its phase hovers just below pi); the chart test of :mod:`rodplan.mechanics.rod`
  (CHART_TOL, reused) keeps points too close to it out.
"""

from __future__ import annotations

import numpy as np

from ._kernel import (
    _A,
    _B,
    _E,
    FAILED,
    NOT_FINITE,
    SCALE_ROT,
    SCALE_TRANS,
    STABLE,
    UNSTABLE,
    _dense,
    _jit,
)

NY = 24
I_MU, I_M, I_J, I_Q = 0, 3, 12, 21

OPT_VERDICT = 2  # decide stability, stop at the first conjugate point
OPT_LOCATE = 4  # locate the first conjugate point by bisection (else report the step end)
OPT_FULL = 8  # integrate to t = 1 past conjugate points, counting them all

#: a tracked phase may move at most this much (radians) per step (module docstring)
ROT_MAX = 0.3
#: the smallest step the verdict may ask for before it gives up (FAILED)
H_MIN = 1e-8
MAX_STEPS = 100000

#: the columns of (M; J) are made orthonormal again when one grows past this (verdict only)
RENORM_MAX = 1e3


@_jit
def _p_far_from_identity(y, k):
    """||P - I||_F > 1/2 (unscaled frame)."""
    X = np.empty((3, 3))
    Y = np.empty((3, 3))
    lagrangian_frame(y, k, 1.0, 1.0, X, Y)
    nrm = 0.0
    for i in range(3):
        for j in range(3):
            d = Y[i, j] - (1.0 if i == j else 0.0)
            nrm += d * d
    return np.sqrt(nrm) > 0.5


@_jit
def _renormalize(y, Racc):
    """If a column of (M; J) has grown past RENORM_MAX, replace (M; J) by an orthonormal basis
    of the same column space, (M; J) = (M; J)_new R, and keep Racc <- R Racc (so that the
    original columns are (M; J)_new Racc). The plane, and so the count, is unchanged."""
    big = 0.0
    for j in range(3):
        nrm = 0.0
        for r in range(3):
            nrm += y[3 + 3 * r + j] ** 2 + y[12 + 3 * r + j] ** 2
        big = max(big, nrm)
    if big <= RENORM_MAX * RENORM_MAX:
        return False
    F = np.empty((6, 3))
    for r in range(3):
        for j in range(3):
            F[r, j] = y[3 + 3 * r + j]
            F[3 + r, j] = y[12 + 3 * r + j]
    R = np.empty((3, 3))
    _orthonormalize(F, R)
    for r in range(3):
        for j in range(3):
            y[3 + 3 * r + j] = F[r, j]
            y[12 + 3 * r + j] = F[3 + r, j]
    Racc[:, :] = R @ Racc
    return True


@_jit
def _restore(y, Racc):
    """The original columns of M and J: (M; J) Racc."""
    for base in (3, 12):
        B = np.empty((3, 3))
        for r in range(3):
            for j in range(3):
                B[r, j] = y[base + 3 * r + j]
        C = B @ Racc
        for r in range(3):
            for j in range(3):
                y[base + 3 * r + j] = C[r, j]


@_jit
def rhs(y, k, dy):
    """dy = f(y) for the planar state (module docstring); k = 1 / c."""
    m, f1, f2 = y[0], y[1], y[2]
    u = m * k
    dy[0] = -f2
    dy[1] = f2 * u
    dy[2] = -f1 * u
    # M' = F M
    for j in range(3):
        M0 = y[3 + j]
        M1 = y[6 + j]
        M2 = y[9 + j]
        dy[3 + j] = -M2
        dy[6 + j] = f2 * k * M0 + u * M2
        dy[9 + j] = -f1 * k * M0 - u * M1
        # J' = G M + H J
        J1 = y[15 + j]
        J2 = y[18 + j]
        J0 = y[12 + j]
        dy[12 + j] = k * M0
        dy[15 + j] = u * J2
        dy[18 + j] = J0 - u * J1
    th = y[23]
    dy[21] = np.cos(th)
    dy[22] = np.sin(th)
    dy[23] = u


@_jit
def initial_state(a, y):
    for i in range(NY):
        y[i] = 0.0
    y[0] = a[0]
    y[1] = a[1]
    y[2] = a[2]
    y[3] = 1.0
    y[7] = 1.0
    y[11] = 1.0


@_jit
def _step(y, K, h, k, yt, ynew, atol, rtol):
    """One Dormand-Prince 5(4) step from y (K[0] = f(y) given): ynew, K[1..6]; the error norm."""
    for s in range(1, 6):
        for i in range(NY):
            acc = 0.0
            for j in range(s):
                acc += _A[s, j] * K[j, i]
            yt[i] = y[i] + h * acc
        rhs(yt, k, K[s])
    for i in range(NY):
        acc = 0.0
        for j in range(6):
            acc += _B[j] * K[j, i]
        ynew[i] = y[i] + h * acc
    rhs(ynew, k, K[6])
    err = 0.0
    for i in range(NY):
        e = 0.0
        for j in range(7):
            e += _E[j] * K[j, i]
        e *= h
        sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        err += (e / sc) * (e / sc)
    return np.sqrt(err / NY)


@_jit
def lagrangian_frame(y, k, dr, dt, X, Y):
    """The scaled frame X = D J, Y = D^-1 (M + K J / 2) of state y (D = diag(dr, dt, dt))."""
    f1, f2 = y[1], y[2]
    for j in range(3):
        J0, J1, J2 = y[12 + j], y[15 + j], y[18 + j]
        # K J with K = [[0, f2, -f1], [-f2, 0, 0], [f1, 0, 0]]
        X[0, j] = dr * J0
        X[1, j] = dt * J1
        X[2, j] = dt * J2
        Y[0, j] = (y[3 + j] + 0.5 * (f2 * J1 - f1 * J2)) / dr
        Y[1, j] = (y[6 + j] - 0.5 * f2 * J0) / dt
        Y[2, j] = (y[9 + j] + 0.5 * f1 * J0) / dt


@_jit
def _sym_eig3(W, out):
    """Eigenvalues of a symmetric 3x3 matrix (closed form, trigonometric), ascending."""
    p1 = W[0, 1] ** 2 + W[0, 2] ** 2 + W[1, 2] ** 2
    q = (W[0, 0] + W[1, 1] + W[2, 2]) / 3.0
    d0, d1, d2 = W[0, 0] - q, W[1, 1] - q, W[2, 2] - q
    p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
    if p2 <= 1e-300:
        out[0] = out[1] = out[2] = q
        return
    p = np.sqrt(p2 / 6.0)
    b00, b11, b22 = d0 / p, d1 / p, d2 / p
    b01, b02, b12 = W[0, 1] / p, W[0, 2] / p, W[1, 2] / p
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
               + b02 * (b01 * b12 - b11 * b02))
    r = min(1.0, max(-1.0, r))
    phi = np.arccos(r) / 3.0
    e_hi = q + 2.0 * p * np.cos(phi)
    e_lo = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    out[0] = e_lo
    out[1] = 3.0 * q - e_hi - e_lo
    out[2] = e_hi


@_jit
def _orthonormalize(F, R):
    """Modified Gram-Schmidt on the columns of F (6, 3) in place; R (3, 3) upper: F_in = F R."""
    for j in range(3):
        for i in range(j):
            acc = 0.0
            for r in range(6):
                acc += F[r, i] * F[r, j]
            R[i, j] = acc
            for r in range(6):
                F[r, j] -= acc * F[r, i]
        nrm = 0.0
        for r in range(6):
            nrm += F[r, j] * F[r, j]
        nrm = np.sqrt(nrm)
        R[j, j] = nrm
        for i in range(j + 1, 3):
            R[i, j] = 0.0
        for r in range(6):
            F[r, j] /= nrm


@_jit
def _det3(A):
    return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
            - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))


@_jit
def phases(y, k, dr, dt, out):
    """The phases in (-pi, pi] of the eigenvalues of U = Z Z^T (module docstring), ascending.

    Computed without complex linear algebra: for the orthonormal frame, the rotated frame
    (X cos a + Y sin a; -X sin a + Y cos a) has U_a = exp(-2ia) U, and where its lower block
    Y_a is invertible W_a = X_a Y_a^-1 is symmetric with eigenvalues w and U_a's phases are
    2 atan2(1, w). Of a = 0, pi/4, pi/2, 3 pi/4 the one with the largest |det Y_a| is used
    (|det Y_a| is the product of |sin(psi / 2)| over U_a's phases psi: no pole near).
    """
    S = np.empty((6, 3, 3))  # scratch: X, Y, R, Ya, Xa / W, Yi
    X, Y, R, Ya, Xa, Yi = S[0], S[1], S[2], S[3], S[4], S[5]
    lagrangian_frame(y, k, dr, dt, X, Y)
    F = np.empty((6, 3))
    for i in range(3):
        for j in range(3):
            F[i, j] = X[i, j]
            F[3 + i, j] = Y[i, j]
    _orthonormalize(F, R)
    best = -1.0
    bc = 0
    for c in range(4):
        ca, sa = _COS4[c], _SIN4[c]
        for i in range(3):
            for j in range(3):
                Ya[i, j] = -F[i, j] * sa + F[3 + i, j] * ca
        d = abs(_det3(Ya))
        if d > best:
            best = d
            bc = c
    ca, sa = _COS4[bc], _SIN4[bc]
    for i in range(3):
        for j in range(3):
            Xa[i, j] = F[i, j] * ca + F[3 + i, j] * sa
            Ya[i, j] = -F[i, j] * sa + F[3 + i, j] * ca
    det = _det3(Ya)
    for i in range(3):
        for j in range(3):
            i1, i2 = (j + 1) % 3, (j + 2) % 3
            j1, j2 = (i + 1) % 3, (i + 2) % 3
            Yi[i, j] = (Ya[i1, j1] * Ya[i2, j2] - Ya[i1, j2] * Ya[i2, j1]) / det
    W = X  # X is no longer needed
    for i in range(3):
        for j in range(3):
            W[i, j] = Xa[i, 0] * Yi[0, j] + Xa[i, 1] * Yi[1, j] + Xa[i, 2] * Yi[2, j]
    for i in range(3):
        for j in range(i + 1, 3):
            s = 0.5 * (W[i, j] + W[j, i])
            W[i, j] = s
            W[j, i] = s
    _sym_eig3(W, out)
    shift = 0.5 * np.pi * bc
    for i in range(3):
        out[i] = _wrap(2.0 * np.arctan2(1.0, out[i]) + shift)
    # ascending
    if out[0] > out[1]:
        out[0], out[1] = out[1], out[0]
    if out[1] > out[2]:
        out[1], out[2] = out[2], out[1]
    if out[0] > out[1]:
        out[0], out[1] = out[1], out[0]


_COS4 = np.cos(0.25 * np.pi * np.arange(4))
_SIN4 = np.sin(0.25 * np.pi * np.arange(4))


@_jit
def _wrap(x):
    """x mod 2 pi into (-pi, pi]."""
    return x - 2.0 * np.pi * np.ceil((x - np.pi) / (2.0 * np.pi))


_PERMS = np.array([[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]])


@_jit
def _match(Phi, ph, dmove):
    """Moves of the tracked phases Phi to the new principal phases ph (best permutation):
    writes dmove, returns the largest |move|."""
    best = 1e300
    bp = 0
    for p in range(6):
        worst = 0.0
        for i in range(3):
            d = abs(_wrap(ph[_PERMS[p, i]] - Phi[i]))
            if d > worst:
                worst = d
        if worst < best:
            best = worst
            bp = p
    for i in range(3):
        dmove[i] = _wrap(ph[_PERMS[bp, i]] - Phi[i])
    return best


@_jit
def _count(Phi):
    n = 0
    for i in range(3):
        n += int(np.floor((np.pi - Phi[i]) / (2.0 * np.pi) + 1e-14))
    return n


@_jit
def _bad_direction(Phi, dmove):
    """A phase that crosses an odd multiple of pi counter-clockwise (theory forbids it)."""
    for i in range(3):
        a = (np.pi - Phi[i]) / (2.0 * np.pi)
        b = (np.pi - Phi[i] - dmove[i]) / (2.0 * np.pi)
        if np.floor(b + 1e-14) < np.floor(a + 1e-14):
            return True
    return False


@_jit
def integrate(a, k, rtol, atol, opts, t_out, y_out, y_end, info, conj_out):
    """Integrate the unit planar rod from mu(0) = a (3,) over t in [0, 1].

    k = 1 / c. t_out: sorted output times in [0, 1]; y_out[i, :] receives y(t_out[i]) (dense
    output). y_end: (NY,) y at t = 1 (or where the integration stopped).
    info: (4,) [0] first conjugate point (end of the integration if none), [1] accepted steps,
    [2] rejected steps, [3] conjugate points counted with multiplicity.
    conj_out: receives the conjugate points, repeated by multiplicity (as many as fit).
    Returns STABLE, UNSTABLE or FAILED.
    """
    verdict = (opts & OPT_VERDICT) != 0
    full = (opts & OPT_FULL) != 0
    locate = (opts & OPT_LOCATE) != 0
    y = np.empty(NY)
    ynew = np.empty(NY)
    yt = np.empty(NY)
    ym = np.empty(NY)
    K = np.empty((7, NY))
    Phi = np.zeros(3)
    ph = np.empty(3)
    dmove = np.empty(3)
    dmid = np.empty(3)
    Phim = np.empty(3)
    Racc = np.eye(3)
    dr = SCALE_ROT * np.sqrt(1.0 / k)
    dt = SCALE_TRANS * np.sqrt(1.0 / k)
    initial_state(a, y)
    rhs(y, k, K[0])
    fn = np.sqrt(a[1] * a[1] + a[2] * a[2])
    rate = 1.0 + abs(a[0]) * k + np.sqrt(fn * k)
    h = min(0.05, 2.0 * rtol**0.2 / rate)
    t = 0.0
    n_acc = 0
    n_rej = 0
    n_conj = 0
    started = False
    t_first = 2.0
    status = STABLE
    k_out = 0
    n_out = t_out.shape[0]
    while k_out < n_out and t_out[k_out] <= 0.0:
        for i in range(NY):
            y_out[k_out, i] = y[i]
        k_out += 1
    while t < 1.0:
        if n_acc + n_rej > MAX_STEPS:
            info[0] = t
            info[1] = n_acc
            info[2] = n_rej
            return FAILED
        if t + h > 1.0:
            h = 1.0 - t
        err = _step(y, K, h, k, yt, ynew, atol, rtol)
        if not np.isfinite(err):
            h *= 0.25
            n_rej += 1
            if h < H_MIN:
                info[0] = t
                return FAILED
            continue
        if err > 1.0:
            h *= max(0.2, 0.9 * err**-0.2)
            n_rej += 1
            continue
        new_conj = 0
        worst = 0.0
        if verdict:
            if not started:
                # P near I at the step's end: no conjugate point yet (module docstring)
                phases(ynew, k, dr, dt, ph)
                for i in range(3):  # a phase at pi to round-off (a straight rod's axial
                    if ph[i] < -np.pi + 1e-9:  # direction) is at pi, not past it
                        ph[i] = np.pi
                if _p_far_from_identity(ynew, k) or min(ph[0], min(ph[1], ph[2])) <= 0.0:
                    h *= 0.5
                    n_rej += 1
                    if h < H_MIN:
                        info[0] = t
                        info[1] = n_acc
                        info[2] = n_rej
                        return FAILED
                    continue
                for i in range(3):
                    Phi[i] = ph[i]
                started = True
            else:
                phases(ynew, k, dr, dt, ph)
                worst = _match(Phi, ph, dmove)
                retry = worst > ROT_MAX or _bad_direction(Phi, dmove)
                if not retry:
                    # the midpoint, from the dense output: both halves within the bound
                    _dense(y, K, h, 0.5, 0, NY, ym)
                    phases(ym, k, dr, dt, ph)
                    w1 = _match(Phi, ph, dmid)
                    for i in range(3):
                        Phim[i] = Phi[i] + dmid[i]
                    phases(ynew, k, dr, dt, ph)
                    w2 = _match(Phim, ph, dmid)
                    for i in range(3):
                        dmove[i] = Phim[i] + dmid[i] - Phi[i]
                    retry = max(w1, w2) > ROT_MAX or _bad_direction(Phi, dmove)
                    worst = max(worst, 2.0 * max(w1, w2))
                if retry:
                    h *= max(0.2, min(0.5, 0.8 * ROT_MAX / max(worst, 1e-300)))
                    n_rej += 1
                    if h < H_MIN:
                        info[0] = t
                        info[1] = n_acc
                        info[2] = n_rej
                        return FAILED
                    continue
                c_old = _count(Phi)
                for i in range(3):
                    Phi[i] += dmove[i]
                new_conj = _count(Phi) - c_old
        # accepted: dense output at the nodes in (t, t + h]
        while k_out < n_out and t_out[k_out] <= t + h:
            theta = (t_out[k_out] - t) / h
            _dense(y, K, h, theta, 0, NY, ym)
            for i in range(NY):
                y_out[k_out, i] = ym[i]
            k_out += 1
        if new_conj > 0:
            tc = t + h
            if locate:
                tc = _locate(y, K, h, k, dr, dt, Phi, dmove, t)
            for _ in range(new_conj):
                if n_conj < conj_out.shape[0]:
                    conj_out[n_conj] = tc
                n_conj += 1
            if t_first > 1.0:
                t_first = tc
            status = UNSTABLE
        for i in range(NY):
            y[i] = ynew[i]
            K[0, i] = K[6, i]
        t += h
        n_acc += 1
        if status == UNSTABLE and not full:
            break
        if verdict and _renormalize(y, Racc):
            rhs(y, k, K[0])
        grow = min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.2))
        if worst > 0.0:
            grow = min(grow, max(1.0, 0.7 * ROT_MAX / worst))
        h *= grow
    for i in range(NY):
        y_end[i] = y[i]
    _restore(y_end, Racc)
    while k_out < n_out:  # nodes past an early stop: the last state
        for i in range(NY):
            y_out[k_out, i] = y[i]
        k_out += 1
    info[0] = t_first if status == UNSTABLE else t
    info[1] = n_acc
    info[2] = n_rej
    info[3] = n_conj
    return status


@_jit
def _locate(y, K, h, k, dr, dt, Phi_new, dmove, t0):
    """Bisection on the dense output for the first time in the step where the count rises."""
    Phi0 = np.empty(3)
    for i in range(3):
        Phi0[i] = Phi_new[i] - dmove[i]
    c0 = _count(Phi0)
    lo = 0.0
    hi = 1.0
    ym = np.empty(NY)
    ph = np.empty(3)
    d = np.empty(3)
    Pm = np.empty(3)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        _dense(y, K, h, mid, 0, NY, ym)
        phases(ym, k, dr, dt, ph)
        _match(Phi0, ph, d)
        for i in range(3):
            Pm[i] = Phi0[i] + d[i]
        if _count(Pm) > c0:
            hi = mid
        else:
            lo = mid
        if (hi - lo) * h < 1e-9:
            break
    return t0 + hi * h


@_jit
def verdict_batch(A, scale, k, chart_tol, rtol, atol, t_nodes, stable, s_first, states):
    """Verdicts (and states at t_nodes if states has rows) for physical points A (k, 3).

    scale = (L, L^2, L^2). Points with nu <= chart_tol are not stable (s_first 0). Returns
    (STABLE, -1), or (FAILED, row) for the first point whose integration failed, or
    (NOT_FINITE, row) for the first non-finite one (the 3-D kernel's status codes).
    """
    n_nodes = t_nodes.shape[0]
    a = np.empty(3)
    y_end = np.empty(NY)
    info = np.zeros(4)
    conj = np.empty(1)
    yo = np.empty((n_nodes, NY))
    for p in range(A.shape[0]):
        for i in range(3):
            a[i] = A[p, i] * scale[i]
            if not np.isfinite(a[i]):
                return NOT_FINITE, p
        nu = np.sqrt((a[0] * k) ** 2 + (a[2] * k) ** 2)
        if nu <= chart_tol:
            stable[p] = False
            s_first[p] = 0.0
            continue
        st = integrate(a, k, rtol, atol, OPT_VERDICT, t_nodes, yo, y_end, info, conj)
        tighter = 1.0
        while st == FAILED and tighter > 1e-5:
            # the phase tracking could not settle a step (the integration error at this
            # tolerance moves a phase against the theory's direction): again, more accurately
            tighter *= 1e-2
            st = integrate(a, k, rtol * tighter, atol * tighter, OPT_VERDICT, t_nodes, yo,
                           y_end, info, conj)
        if st == FAILED:
            return FAILED, p
        stable[p] = st == STABLE
        s_first[p] = np.inf if st == STABLE else info[0]
        if states.shape[0] > 0 and st == STABLE:
            for j in range(n_nodes):
                for i in range(NY):
                    states[p, j, i] = yo[j, i]
    return STABLE, -1
