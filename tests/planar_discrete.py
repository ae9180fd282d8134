"""An independent planar rod for the tests: a discretised elastica and its constrained Hessian.

Nothing here imports rodplan. The continuous shape of chart point a = (m, f1, f2) (moment and
force at the base; the paper's p(0) = (f1, f2, m)) comes from the paper's eqs. (1), (6), (7)
in the world frame, integrated with scipy (DOP853):

    x' = cos theta, y' = sin theta, theta' = p3 / c, p3' = p1 sin theta - p2 cos theta.

The discrete rod: N segments of length h = L / N with angles phi_1..phi_N at their midpoints,
the clamped tangents theta(0) = 0 and theta(L) = theta_b at the ends, energy

    E = c/2 [ phi_1^2 / (h/2) + sum_i (phi_{i+1} - phi_i)^2 / h + (theta_b - phi_N)^2 / (h/2) ]

and the tip constraints g = h (sum cos phi_i, sum sin phi_i) - (x_b, y_b) = 0 (midpoint rule:
second order, like the energy). The equilibrium is found by Newton's method on the KKT system
from the continuous shape; it is stable iff the Hessian of the Lagrangian E - lambda . g,
restricted to the null space of dg, is positive definite. Its smallest eigenvalue divided by h
approximates the smallest eigenvalue of the continuous constrained second variation.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import null_space


def continuous_shape(a, c: float = 1.0, length: float = 1.0, s_eval=None):
    """(s, x, y, theta) of the continuous equilibrium for chart point a (world = base frame)."""
    m, f1, f2 = (float(v) for v in a)

    def f(_, z):
        x, y, th, p3 = z
        return [np.cos(th), np.sin(th), p3 / c, f1 * np.sin(th) - f2 * np.cos(th)]

    sol = solve_ivp(f, (0.0, length), [0.0, 0.0, 0.0, m], method="DOP853", rtol=1e-12,
                    atol=1e-12, dense_output=True)
    s = np.linspace(0, length, 201) if s_eval is None else np.asarray(s_eval)
    z = sol.sol(s)
    return s, z[0], z[1], z[2]


class DiscreteRod:
    """The discretised planar rod with N segments (module docstring)."""

    def __init__(self, c: float = 1.0, length: float = 1.0, N: int = 200):
        self.c, self.L, self.N = float(c), float(length), int(N)
        self.h = self.L / self.N
        self.s_mid = (np.arange(self.N) + 0.5) * self.h

    def _energy_grad_hess(self, phi, theta_b):
        c, h, N = self.c, self.h, self.N
        w = np.full(N + 1, c / h)
        w[0] = w[-1] = 2 * c / h
        ext = np.concatenate([[0.0], phi, [theta_b]])
        d = np.diff(ext)  # N + 1 differences
        grad = -(w[1:] * d[1:]) + w[:-1] * d[:-1]
        H = np.diag(w[:-1] + w[1:]) - np.diag(w[1:-1], 1) - np.diag(w[1:-1], -1)
        return grad, H

    def _constraints(self, phi, xb, yb):
        h = self.h
        g = np.array([h * np.sum(np.cos(phi)) - xb, h * np.sum(np.sin(phi)) - yb])
        G = np.vstack([-h * np.sin(phi), h * np.cos(phi)])  # dg / dphi (2, N)
        return g, G

    def equilibrium(self, a, max_iter: int = 50):
        """(phi, lambda, converged, max |phi - continuous|) for chart point a."""
        _, xs, ys, ths = continuous_shape(a, self.c, self.L, np.r_[self.s_mid, self.L])
        phi = ths[:-1].copy()
        xb, yb, tb = continuous_shape(a, self.c, self.L, [self.L])[1:]
        xb, yb, tb = float(xb[0]), float(yb[0]), float(tb[0])
        phi0 = phi.copy()
        grad, _ = self._energy_grad_hess(phi, tb)
        _, G = self._constraints(phi, xb, yb)
        lam = np.linalg.lstsq(G.T, grad, rcond=None)[0]
        N = self.N
        for _ in range(max_iter):
            grad, H = self._energy_grad_hess(phi, tb)
            g, G = self._constraints(phi, xb, yb)
            r = np.concatenate([grad - G.T @ lam, g])
            if np.max(np.abs(r)) < 1e-11 * max(1.0, np.max(np.abs(grad))):
                return phi, lam, True, float(np.max(np.abs(phi - phi0)))
            HL = H + np.diag(lam[0] * self.h * np.cos(phi) + lam[1] * self.h * np.sin(phi))
            KKT = np.zeros((N + 2, N + 2))
            KKT[:N, :N] = HL
            KKT[:N, N:] = -G.T
            KKT[N:, :N] = G
            step = np.linalg.solve(KKT, -r)
            phi += step[:N]
            lam += step[N:]
        return phi, lam, False, float(np.max(np.abs(phi - phi0)))

    def stability_margin(self, a) -> tuple[float, bool]:
        """(smallest eigenvalue of the constrained Hessian / h, converged): > 0 is stable."""
        phi, lam, ok, dev = self.equilibrium(a)
        if not ok or dev > 0.05:
            return np.nan, False
        _, H = self._energy_grad_hess(phi, 0.0)
        HL = H + np.diag(lam[0] * self.h * np.cos(phi) + lam[1] * self.h * np.sin(phi))
        _, G = self._constraints(phi, 0.0, 0.0)
        Z = null_space(G)
        ev = np.linalg.eigvalsh(Z.T @ HL @ Z)
        return float(ev[0] / self.h), True
