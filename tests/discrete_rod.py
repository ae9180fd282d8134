"""A discretised Kirchhoff rod clamped at both ends: an independent second-order stability test.

Nothing here uses the paper's Jacobi matrix J(t) or rodplan's kernel beyond the initial guess;
the verdict comes from the energy Hessian of a discrete rod, so it checks Theorem 7 from the
outside.

The model (N segments of length h = L / N):

* Segment k = 1..N has frame R_k in SO(3) (tangent = body x), standing for q(s) at the
  segment's midpoint s_k = (k - 1/2) h. The centre line is p_{k+1} = p_k + h R_k e1 from
  p_0 = 0, so the tip position is  g(R) = h sum_k R_k e1  (the midpoint rule for
  p(L) = int R e1 ds; the rod is inextensible by construction).
* The clamps are two fixed frames, F_0 = I at s = 0 (the base, the world frame) and
  F_{N+1} = R_tip at s = L; with F_k = R_k in between there are N + 1 joints
  j = 0..N between F_j and F_{j+1}, with rotation w_j = vee(log(F_j^T F_{j+1})) ordered
  (twist x, bending y, bending z) like rodplan's u = (u1, u2, u3).
* Energy E = sum_j c . w_j^2 / (2 l_j), with l_j the arclength the joint spans: h for the
  interior joints and h / 2 for the two end joints (a midpoint frame is h / 2 from a clamp;
  w_j ~ l_j u, so each term is l_j c . u^2 / 2, a second-order quadrature of
  1/2 int c . u^2 ds; giving the end joints l = h would stiffen the clamps by O(h)).
* Unknowns: the N frames, perturbed as R_k exp(hat(theta_k)), theta in R^{3N}. The tip pose is
  imposed by R_tip in the last joint (rotation) and by the equality constraint
  g(R) = p_tip (position; Lagrange multiplier lambda in R^3).

Equilibrium: a KKT point of L = E - lambda . (g - p_tip), found by Newton's method on
(grad_theta L, g - p_tip) = 0 (sparse LU of the KKT matrix: block tridiagonal plus the three
constraint rows) from rodplan's continuous equilibrium sampled at the midpoints (or, where
``Rod.equilibrium`` raises, from an own scipy integration of eqs. (24)-(26), (25)); it converges
in 3-6 steps, and not converging means a fold of the discrete problem nearby.
lambda = dE*/dp_tip is the force that the tip gripper applies, in the world frame; for the
continuous rod it is the constant world-frame force R(s) f(s) = (a4, a5, a6), so lambda -> a[3:6]
as N grows (tested).

Weight: a load w per unit length (base frame, ``load``) adds the potential V = -int w . x ds.
The centre line is linear on each segment, x = p_k + (s - k h) R_k e1, so the integral is
exact: V = -sum_k alpha_k w . R_k e1 with alpha_k = h^2 (N - k - 1/2) (k = 0..N-1), a sum of
the same form as the constraint term lambda . g (with h lambda replaced by alpha_k w on
segment k), and its gradient and Hessian in theta are those of that term. Then
lambda -> F(L) = a[3:6] - w L, the force at the tip cut (F' = -w).

Second-order test: with Z an orthonormal basis of the null space of the constraint Jacobian
G = dg/dtheta (3 x 3N, rank 3), the reduced Hessian Z^T (d^2 L / dtheta^2) Z is positive
definite iff the equilibrium is a strict local minimum of E on the constraint manifold, i.e.
stable (computed without forming Z, see :func:`reduced_eigenvalues`); its number of negative
eigenvalues is the Morse index, which by the Morse index theorem
converges to the number of conjugate points in (0, L) counted with multiplicity. The Hessian of
the Lagrangian in exponential coordinates at a KKT point is a valid second-order test (it is a
chart of the manifold; the multiplier term carries the curvature of the constraint).

Eigenvalue scale: theta^T H theta approximates int c |theta'|^2 ds while |theta|^2 approximates
(1/h) int |theta|^2 ds, so eigenvalue / h converges to a Rayleigh quotient of the continuous
second variation (``DiscreteEquilibrium.normalised``); the largest eigenvalues grow like c / h.

Derivatives are analytic. For one joint w(a, b) = log(exp(-a^) exp(w0^) exp(b^)) with
Jr^-1(w) = I + w^/2 + beta(|w|) w^2 (beta(t) = 1/t^2 - (1 + cos t) / (2 t sin t)),

    dw/db = Jr^-1(w0),   dw/da = -Jr^-1(-w0),
    d2w/db2 = sym T(w0)[Jr^-1(w0) ., .],   d2w/da db = T(w0)[-Jr^-1(-w0) ., .],
    d2w/da2 = -sym T(-w0)[Jr^-1(-w0) ., .],

where T(w)[v, b] = D_v(Jr^-1(w) b) = v x b / 2 + (beta'/t)(w . v) w x (w x b)
+ beta (v x (w x b) + w x (v x b)). (For b: d/de log(exp(w0) exp(e b)) = Jr^-1(w(e)) b, so
the second derivative along the line is T(w0)[Jr^-1(w0) b, b]; for a use
log(exp(-a) exp(w0)) = -log(exp(-w0) exp(a)).) The tests hold all of it to finite differences
on the manifold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg as sla
from scipy import sparse
from scipy.sparse import linalg as splinalg
from scipy.spatial.transform import Rotation

import rodplan
from rodplan.errors import IntegrationError

_E1 = np.array([1.0, 0.0, 0.0])
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0
_I3 = np.eye(3)


def hat(w: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3), hat(w) @ v = w x v."""
    return np.einsum("ipq,...p->...iq", _EPS, w)


def exp_so3(w: np.ndarray) -> np.ndarray:
    R = Rotation.from_rotvec(np.reshape(w, (-1, 3))).as_matrix()
    return R.reshape(np.shape(w)[:-1] + (3, 3))


def log_so3(R: np.ndarray) -> np.ndarray:
    w = Rotation.from_matrix(np.reshape(R, (-1, 3, 3))).as_rotvec()
    return w.reshape(np.shape(R)[:-2] + (3,))


def _beta(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """beta(t) = 1/t^2 - (1 + cos t)/(2 t sin t) and beta'(t)/t, for t = |w| in [0, pi).

    Below t = 0.1 the Taylor series (from cot x = 1/x - x/3 - x^3/45 - 2x^5/945 - ...) is used:
    the closed forms cancel ~1/t^3 terms there; the truncation error is < 1e-12 relative.
    """
    t = np.asarray(t, dtype=float)
    t2 = t * t
    small = t < 0.1
    ts = np.where(small, 1.0, t)
    x = 0.5 * ts
    cot = np.cos(x) / np.sin(x)
    csc2 = 1.0 / np.sin(x) ** 2
    beta_big = 1.0 / ts**2 - cot / (2.0 * ts)
    dbeta_big = (-2.0 / ts**3 + cot / (2.0 * ts**2) + csc2 / (4.0 * ts)) / ts
    beta_small = 1 / 12 + t2 / 720 + t2**2 / 30240 + t2**3 / 1209600
    dbeta_small = 1 / 360 + t2 / 7560 + t2**2 / 201600
    return np.where(small, beta_small, beta_big), np.where(small, dbeta_small, dbeta_big)


def jr_inv(w: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian of SO(3): log(exp(w) exp(e b)) = w + e Jr^-1(w) b + O(e^2)."""
    t = np.linalg.norm(w, axis=-1)
    beta, _ = _beta(t)
    W = hat(w)
    return _I3 + 0.5 * W + beta[..., None, None] * (W @ W)


def djr_inv(w: np.ndarray) -> np.ndarray:
    """T[..., i, p, q] = d(Jr^-1(w))_{iq} / dw_p, i.e. T(w)[v, b]_i = T[i, p, q] v_p b_q."""
    t = np.linalg.norm(w, axis=-1)
    beta, dbt = _beta(t)
    W = hat(w)
    W2 = W @ W
    T = 0.5 * np.broadcast_to(_EPS, w.shape[:-1] + (3, 3, 3)).copy()
    T += dbt[..., None, None, None] * np.einsum("...p,...iq->...ipq", w, W2)
    T += beta[..., None, None, None] * (
        np.einsum("...i,pq->...ipq", w, _I3)
        + np.einsum("ip,...q->...ipq", _I3, w)
        - 2.0 * np.einsum("iq,...p->...ipq", _I3, w)
    )
    return T


def _sym(B: np.ndarray) -> np.ndarray:
    return 0.5 * (B + np.swapaxes(B, -1, -2))


def joint_derivatives(A: np.ndarray, B: np.ndarray):
    """For frames A, B (k, 3, 3): w0 = log(A^T B) and the derivatives of
    w(a, b) = log((A exp(a^))^T B exp(b^)) at a = b = 0.

    Returns w0 (k, 3), Dw (k, 3, 6) (columns a then b), D2w (k, 3, 6, 6) (symmetric in the last
    two axes).
    """
    w0 = log_so3(np.swapaxes(A, -1, -2) @ B)
    Jb = jr_inv(w0)
    Jm = jr_inv(-w0)
    Ja = -Jm
    T0 = djr_inv(w0)
    Tm = djr_inv(-w0)
    Hbb = _sym(np.einsum("...irq,...rp->...ipq", T0, Jb))
    Hab = np.einsum("...irq,...rp->...ipq", T0, Ja)
    Haa = -_sym(np.einsum("...irq,...rp->...ipq", Tm, Jm))
    k = len(w0)
    Dw = np.concatenate([Ja, Jb], axis=-1)
    D2 = np.empty((k, 3, 6, 6))
    D2[..., :3, :3] = Haa
    D2[..., :3, 3:] = Hab
    D2[..., 3:, :3] = np.swapaxes(Hab, -1, -2)
    D2[..., 3:, 3:] = Hbb
    return w0, Dw, D2


def reduced_eigenvalues(H: np.ndarray, G: np.ndarray, k: int = 32) -> np.ndarray:
    """The k smallest eigenvalues (all of them if those k are all negative) of Z^T H Z, with Z an
    orthonormal basis of the null space of G (m x n, full rank m).

    With B an orthonormal basis of range(G^T) and P = I - B B^T, the matrix P H P + sigma B B^T
    has eigenvalue sigma on range(B) (P H P B = 0) and the eigenvalues of Z^T H Z on range(P);
    sigma above the Gershgorin bound of H puts the former on top. This avoids forming Z.
    """
    m, n = G.shape
    B, _ = np.linalg.qr(G.T)
    HB = H @ B
    M = H - HB @ B.T - B @ HB.T + B @ (B.T @ HB) @ B.T
    sigma = 2.0 * np.abs(H).sum(axis=1).max() + 1.0
    M += sigma * (B @ B.T)
    M = 0.5 * (M + M.T)
    k = min(k, n - m)
    eig = sla.eigh(M, eigvals_only=True, subset_by_index=[0, k - 1], driver="evr")
    if eig[-1] < 0.0:
        eig = np.linalg.eigvalsh(M)[: n - m]
    return eig


class DiscreteRodError(RuntimeError):
    """The discrete equilibrium could not be found (Newton did not converge)."""


@dataclass(frozen=True)
class DiscreteEquilibrium:
    """A KKT point of the discrete rod and its second-order test (module docstring)."""

    a: np.ndarray
    n_segments: int
    h: float
    frames: np.ndarray  # (N, 3, 3) R_1..R_N
    force: np.ndarray  # (3,) lambda: tip gripper's force on the rod, world frame
    energy: float
    eigenvalues: np.ndarray  # the smallest (32) of the reduced Hessian, ascending; all < 0 ones
    iterations: int
    residual: float  # |grad L| + |g - p_tip| at the end
    guess_distance: float  # max_k |log(R_k,guess^T R_k)| [rad]
    guess_source: str  # "rodplan", "scipy" or "given"

    @property
    def n_negative(self) -> int:
        """Morse index: number of negative eigenvalues of the reduced Hessian."""
        return int(np.sum(self.eigenvalues < 0.0))

    @property
    def stable(self) -> bool:
        return bool(self.eigenvalues[0] > 0.0)

    @property
    def normalised(self) -> np.ndarray:
        """eigenvalues / h: these converge to Rayleigh quotients of the continuous problem."""
        return self.eigenvalues / self.h


class DiscreteRod:
    """N-segment rod with stiffness (c1, c2, c3) and length L, clamped at both ends."""

    def __init__(self, stiffness=(1.0, 1.0, 1.0), length: float = 1.0, n_segments: int = 128,
                 load=(0.0, 0.0, 0.0)):
        self.c = np.asarray(stiffness, dtype=float)
        #: the weight per unit length in the base frame (module docstring)
        self.load = np.asarray(load, dtype=float)
        self.length = float(length)
        self.N = int(n_segments)
        self.h = self.length / self.N
        self.ell = np.full(self.N + 1, self.h)
        self.ell[[0, -1]] = 0.5 * self.h
        # the weight's potential: V = -sum_k alpha_k w . R_k e1 (module docstring)
        self.alpha = self.h**2 * (self.N - np.arange(self.N) - 0.5)

    # ---- energy, constraint and their derivatives in theta at theta = 0 ----
    def energy(self, frames: np.ndarray, R_tip: np.ndarray) -> float:
        F = self._all_frames(frames, R_tip)
        w = log_so3(np.swapaxes(F[:-1], -1, -2) @ F[1:])
        return float(np.sum((w**2 @ self.c) / (2.0 * self.ell))) + self.potential(frames)

    def potential(self, frames: np.ndarray) -> float:
        """The weight's potential -int w . x ds (exact for the segments' centre line)."""
        return -float(self.alpha @ (frames[:, :, 0] @ self.load))

    def tip_position(self, frames: np.ndarray) -> np.ndarray:
        return self.h * frames[:, :, 0].sum(axis=0)

    def derivatives(self, frames: np.ndarray, R_tip: np.ndarray, lam: np.ndarray):
        """(E, grad E (3N,), Hessian of L = E - lam . g (3N, 3N), G = dg/dtheta (3, 3N))."""
        N = self.N
        F = self._all_frames(frames, R_tip)
        w0, Dw, D2 = joint_derivatives(F[:-1], F[1:])
        if np.max(np.linalg.norm(w0, axis=1)) > 2.0:
            # log's branch cut at pi is near: the segments are far too long for this shape
            raise DiscreteRodError(f"a joint turns by more than 2 rad (N = {N}): refine")
        cw = w0 * self.c  # (N+1, 3)
        inv_l = 1.0 / self.ell
        E = float(np.sum(np.sum(w0 * cw, axis=1) * 0.5 * inv_l)) + self.potential(frames)
        ge = np.einsum("jip,ji->jp", Dw, cw) * inv_l[:, None]  # (N+1, 6): (a, b)
        He = (np.einsum("jip,i,jiq->jpq", Dw, self.c, Dw)
              + np.einsum("ji,jipq->jpq", cw, D2)) * inv_l[:, None, None]  # (N+1, 6, 6)
        # joint j moves F_j (a, variable j-1, if j >= 1) and F_{j+1} (b, variable j, if j < N)
        grad = np.zeros((N, 3))
        grad[:, :] += ge[1:, :3]  # a parts of joints 1..N -> variables 0..N-1
        grad[:, :] += ge[:-1, 3:]  # b parts of joints 0..N-1 -> variables 0..N-1
        H4 = np.zeros((N, 3, N, 3))
        k = np.arange(N)
        H4[k, :, k, :] += He[1:, :3, :3] + He[:-1, 3:, 3:]
        k1 = np.arange(N - 1)
        # joint j = 1..N-1 couples variable j-1 (a) with variable j (b)
        H4[k1, :, k1 + 1, :] += He[1:N, :3, 3:]
        H4[k1 + 1, :, k1, :] += He[1:N, 3:, :3]
        # constraint g = h sum_k R_k exp(theta_k^) e1: dg/dtheta_k = -h R_k e1^
        G = (-self.h * frames @ hat(_E1)).transpose(1, 0, 2).reshape(3, 3 * N)
        ell = np.einsum("kji,j->ki", frames, lam)  # R_k^T lam
        le1 = ell[:, :, None] * _E1[None, None, :]  # ell e1^T
        Hg = self.h * (0.5 * (le1 + np.swapaxes(le1, 1, 2)) - ell[:, 0, None, None] * _I3)
        H4[k, :, k, :] -= Hg
        if np.any(self.load != 0.0):
            # V = -sum_k alpha_k w . R_k exp(theta_k^) e1: the form of -lam . g (module doc)
            v = self.alpha[:, None] * np.einsum("kji,j->ki", frames, self.load)
            grad -= np.cross(_E1, v)
            ve1 = v[:, :, None] * _E1[None, None, :]
            H4[k, :, k, :] -= 0.5 * (ve1 + np.swapaxes(ve1, 1, 2)) - v[:, 0, None, None] * _I3
        return E, grad.reshape(3 * N), H4.reshape(3 * N, 3 * N), G

    @staticmethod
    def _all_frames(frames, R_tip):
        return np.concatenate([_I3[None], frames, R_tip[None]], axis=0)

    # ---- equilibrium and test ----
    def midpoints(self) -> np.ndarray:
        return (np.arange(self.N) + 0.5) * self.h

    def guess(self, a) -> tuple[np.ndarray, np.ndarray, str]:
        """Continuous equilibrium of chart point a at the segment midpoints: (frames, tip, source).

        From rodplan's ``Rod.equilibrium`` (source "rodplan"); where that raises
        IntegrationError (its full conjugate-point count can hit the step limit), from
        :func:`continuous_frames` (source "scipy").
        """
        wn = float(np.linalg.norm(self.load))
        rod = rodplan.Rod(self.c, 0.0, self.length, weight=wn,
                          gravity=self.load / wn if wn else (0, 0, -1))
        try:
            eq = rod.equilibrium(a, n=2 * self.N + 1)
        except IntegrationError:
            R, tip = continuous_frames(a, self.c, self.length, self.midpoints(), self.load)
            return R, tip, "scipy"
        return eq.frames[1::2, :3, :3].copy(), eq.tip.copy(), "rodplan"

    def solve(self, a, frames=None, tip=None, max_iter: int = 12,
              n_eig: int = 32) -> DiscreteEquilibrium:
        """Newton's method on the KKT system from the continuous guess; then the reduced Hessian.

        From a guess O(h^2) away Newton converges quadratically in 3-6 iterations; failing to
        converge in ``max_iter`` means there is no nondegenerate discrete equilibrium nearby (a
        fold of the discrete problem) and raises DiscreteRodError.
        """
        a = np.asarray(a, dtype=float)
        source = "given"
        if frames is None:
            frames, tip, source = self.guess(a)
        guess = frames.copy()
        R_tip, p_tip = tip[:3, :3], tip[:3, 3]
        lam = a[3:] - self.load * self.length
        N3 = 3 * self.N
        scale = float(np.max(self.c)) * (1.0 + np.abs(a[:3]).max() + np.abs(a[3:]).max()
                                         + np.abs(self.load).max() * self.length)
        res = np.inf
        iterations = 0
        for _ in range(max_iter):
            _, grad, H, G = self.derivatives(frames, R_tip, lam)
            r = grad - G.T @ lam
            cres = self.tip_position(frames) - p_tip
            res = float(np.linalg.norm(r) + np.linalg.norm(cres))
            if (np.linalg.norm(r) <= 1e-10 * scale * self.h
                    and np.linalg.norm(cres) <= 1e-12 * self.length):
                break
            iterations += 1
            # the KKT matrix is block tridiagonal plus three dense rows and columns: sparse LU
            K = sparse.bmat([[sparse.csr_matrix(H), sparse.csr_matrix(-G.T)],
                             [sparse.csr_matrix(G), None]], format="csc")
            step = splinalg.spsolve(K, -np.concatenate([r, cres]))
            frames = frames @ exp_so3(step[:N3].reshape(self.N, 3))
            lam = lam + step[N3:]
        else:
            raise DiscreteRodError(
                f"Newton did not converge for a = {a.tolist()} (N = {self.N}, residual {res:.3g})"
            )
        E, _, H, G = self.derivatives(frames, R_tip, lam)
        eig = reduced_eigenvalues(H, G, n_eig)
        dist = float(np.max(np.linalg.norm(log_so3(np.swapaxes(guess, -1, -2) @ frames), axis=-1)))
        return DiscreteEquilibrium(
            a=a, n_segments=self.N, h=self.h, frames=frames, force=lam, energy=E,
            eigenvalues=eig, iterations=iterations, residual=res, guess_distance=dist,
            guess_source=source,
        )


def continuous_frames(a, stiffness, length: float, s: np.ndarray, load=(0.0, 0.0, 0.0)):
    """Rotations R(s) (k, 3, 3) and the tip pose (4, 4) of the continuous rod for chart point a,
    integrated here with scipy (DOP853) from eqs. (24)-(26) and (25):
    m' = m x u + f x e1, f' = f x u - R^T w, u = m / c, R' = R u^, p' = R e1, mu(0) = a,
    q(0) = I (w the load per unit length in the base frame; 0 for the paper's rod).

    Independent of rodplan's kernel; the fallback guess where ``Rod.equilibrium`` fails.
    """
    from scipy.integrate import solve_ivp

    c = np.asarray(stiffness, dtype=float)
    w = np.asarray(load, dtype=float)

    def rhs(_t, y):
        m, f = y[0:3], y[3:6]
        R = y[6:15].reshape(3, 3)
        u = m / c
        dR = R @ hat(u)
        dm = np.cross(m, u) + np.cross(f, _E1)
        return np.concatenate([dm, np.cross(f, u) - R.T @ w, dR.ravel(), R[:, 0]])

    y0 = np.concatenate([np.asarray(a, dtype=float), _I3.ravel(), np.zeros(3)])
    sol = solve_ivp(rhs, (0.0, length), y0, method="DOP853", rtol=1e-11, atol=1e-12,
                    t_eval=np.append(s, length))
    if not sol.success:
        raise DiscreteRodError(f"scipy integration failed for a = {list(a)}: {sol.message}")
    Y = sol.y.T
    R = Y[:, 6:15].reshape(-1, 3, 3)
    U, _, Vt = np.linalg.svd(R)
    R = U @ Vt
    tip = np.eye(4)
    tip[:3, :3] = R[-1]
    tip[:3, 3] = Y[-1, 15:18]
    return R[:-1], tip
