"""Greenwood-Tripp asperities on elastic surfaces: the deformation under the fluid and the
asperity pressure together, on one multigrid level of the coupled EHL solve.

The surfaces deform under the total pressure (fluid p plus asperity p_a of the local gap)::

    w = K (p + p_a(h)),   h = h_rigid + w,   p_a(h) = K_GT E' F_5/2(h / sigma)

(K the deformation operator of hipmj.elastic, h_rigid = c - e.e_r). For a given fluid
pressure this is a nonlinear equation in w, R(w) = w - K (p + p_a(h_rigid + w)) = 0,
solved here by Newton's method: (I + K Q) dw = -R with Q = -dp_a/dh >= 0 (the asperity
stiffness, (5/2) K_GT E' F_3/2 / sigma), by restarted GMRES right-preconditioned with
the diagonal 1 / (1 + D Q) (D the operator's self-influence), backtracking on max |R|.
The plain fixed point w <- K (p + p_a(h(w))) diverges as soon as the smooth modes' D-scaled
stiffness K Q exceeds 2 (for mom at sigma ~ 10 nm, D Q alone is ~8 at h = 0 on a 64 x 64
grid), which is why Newton is needed. Where no asperity touches (Q D < 1e-12 at every node)
the Newton matrix is I to round-off: the step is the plain one, one apply, as for smooth
surfaces; its residual is bounded by the operator's largest row sum times the change of
p_a, so no second apply is made when that bound is below the tolerance.

Units SI (m, Pa), fields flat per level as the solver's. Workspaces allocated once.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import SolverError
from . import kernels as CK
from .greenwood_tripp import GreenwoodTripp, chebyshev_table

__all__ = ["AsperityDeformation", "NEWTON_TOL", "GMRES_RESTART", "GMRES_RTOL", "MAX_NEWTON"]

#: Newton stops when max |R| <= NEWTON_TOL * sigma (m)
NEWTON_TOL = 1e-8
#: Krylov vectors per GMRES restart, restarts at most
GMRES_RESTART = 40
GMRES_MAX_RESTARTS = 10
#: GMRES reduces the Newton residual by this factor (inexact Newton)
GMRES_RTOL = 1e-4
#: Newton iterations at most (a cold start with the head pressed microns into the cup
#: takes ~15: each step closes ~40 % of the penetration while F_5/2 is a power law)
MAX_NEWTON = 60
#: the Newton start is projected onto h >= -START_DEPTH sigma (p_a = 18 k_Pa F_5/2 there
#: is 0.55 GPa for mom: beyond any load a hip carries)
START_DEPTH = 3.0
#: a node counts as touching when its D Q exceeds this
TOUCH = 1e-12


class AsperityDeformation:
    """The nonlinear deformation w(p) of elastic rough surfaces on every level of a grid.

    gt: the bearing's GreenwoodTripp model; op: the deformation operator (hipmj.elastic
    interface: levels, apply(level, p, w), diagonal(level)); sizes: nodes per level."""

    def __init__(self, gt: GreenwoodTripp, op, sizes):
        self.gt = gt
        self.op = op
        self.sizes = [int(m) for m in sizes]
        self.sigma_m = float(gt.sigma_m)
        self.k_Pa = float(gt.k_Pa)
        self.coef52 = chebyshev_table(2.5)
        self.coef32 = chebyshev_table(1.5)
        self.tol_m = NEWTON_TOL * self.sigma_m
        n = max(self.sizes)
        z = lambda: np.zeros(n)
        self.q, self.dq, self.R, self.dw, self.wt, self.ht, self.tmp, self.kq = z(), z(), z(), z(), z(), z(), z(), z()
        self.minv, self.x, self.y, self.z2, self.qz = z(), z(), z(), z(), z()
        self.V = np.zeros((GMRES_RESTART + 1, n))
        self.H = np.zeros((GMRES_RESTART + 1, GMRES_RESTART))
        self.cs = np.zeros(GMRES_RESTART)
        self.sn = np.zeros(GMRES_RESTART)
        self.g = np.zeros(GMRES_RESTART + 1)
        self.hcol = np.zeros(GMRES_RESTART + 1)
        self.diag = [np.asarray(op.diagonal(l)) for l in range(len(self.sizes))]
        # largest row sum of each level's (non-negative) operator: |K dq|_inf <= rowsum max|dq|
        self.rowsum = np.zeros(len(self.sizes))
        for l, m in enumerate(self.sizes):
            one, out = np.ones(m), np.zeros(m)
            op.apply(l, one, out)
            self.rowsum[l] = float(np.abs(out).max())
        self.applies = 0          # operator applies since the last reset (the caller's counter)
        self.newton_iterations = 0
        self.gmres_iterations = 0

    # ------------------------------------------------------------------ pieces
    def _K(self, l, v, out):
        self.op.apply(l, v, out)
        self.applies += 1

    def _gmres(self, l, m, Q, r, x) -> None:
        """x: an approximate solution of (I + K Q) x = r (right preconditioned, diag(minv))."""
        V, H, cs, sn, g, hc = self.V[:, :m], self.H, self.cs, self.sn, self.g, self.hcol
        minv, z, av, qz = self.minv[:m], self.z2[:m], self.tmp[:m], self.qz[:m]
        np.multiply(self.diag[l], Q, out=minv)
        minv += 1.0
        np.divide(1.0, minv, out=minv)
        x[:] = 0.0
        r0 = math.sqrt(float(r @ r))
        if r0 == 0.0:
            return
        target = GMRES_RTOL * r0
        for restart in range(GMRES_MAX_RESTARTS):
            if restart == 0:
                V[0] = r
            else:                                   # V[0] = r - (I + K Q) x
                np.multiply(Q, x, out=z)
                self._K(l, z, av)
                np.subtract(r, x, out=V[0])
                V[0] -= av
            beta = math.sqrt(float(V[0] @ V[0]))
            if beta <= target:
                return
            V[0] /= beta
            g[:] = 0.0
            g[0] = beta
            k = 0
            for j in range(GMRES_RESTART):
                np.multiply(minv, V[j], out=z)     # z = M^-1 v_j
                np.multiply(Q, z, out=qz)
                self._K(l, qz, av)
                av += z                            # (I + K Q) z
                self.gmres_iterations += 1
                np.dot(V[:j + 1], av, out=hc[:j + 1])   # classical Gram-Schmidt, twice
                H[:j + 1, j] = hc[:j + 1]
                av -= np.dot(hc[:j + 1], V[:j + 1], out=qz)
                np.dot(V[:j + 1], av, out=hc[:j + 1])
                H[:j + 1, j] += hc[:j + 1]
                av -= np.dot(hc[:j + 1], V[:j + 1], out=qz)
                hn = math.sqrt(float(av @ av))
                H[j + 1, j] = hn
                if hn > 0.0:
                    np.divide(av, hn, out=V[j + 1])
                for i in range(j):                 # the earlier rotations on column j
                    a, b = H[i, j], H[i + 1, j]
                    H[i, j] = cs[i] * a + sn[i] * b
                    H[i + 1, j] = -sn[i] * a + cs[i] * b
                a, b = H[j, j], H[j + 1, j]
                d = math.hypot(a, b)
                cs[j], sn[j] = (1.0, 0.0) if d == 0.0 else (a / d, b / d)
                H[j, j] = d
                H[j + 1, j] = 0.0
                g[j + 1] = -sn[j] * g[j]
                g[j] = cs[j] * g[j]
                k = j + 1
                if abs(g[j + 1]) <= target or hn == 0.0:
                    break
            yk = np.linalg.solve(np.triu(H[:k, :k]), g[:k])   # k <= GMRES_RESTART: small
            np.dot(yk, V[:k], out=z)
            z *= minv
            x += z
            if abs(g[k]) <= target:
                return

    # ------------------------------------------------------------------ the level solve
    def solve(self, l: int, p, w, h_rigid) -> int:
        """w (in place) with w = K (p + p_a(h_rigid + w)) to NEWTON_TOL sigma on level l,
        Newton from the w given. p, w, h_rigid: flat (ni nj,) fields of the level (Pa, m, m).
        Returns the Newton iterations (0: the plain step sufficed)."""
        m = self.sizes[l]
        q, dq, R, dw, wt, ht, kq = (a[:m] for a in (self.q, self.dq, self.R, self.dw, self.wt, self.ht, self.kq))
        qt, dqt = self.x[:m], self.y[:m]
        D = self.diag[l]
        args = (self.sigma_m, self.k_Pa, self.coef52, self.coef32)
        # start no deeper than START_DEPTH sigma into the roughness (a cold start has w = 0
        # with the rigid gap microns closed: p_a there is 1e5 times any carried pressure)
        CK.project_gap(h_rigid, w, -START_DEPTH * self.sigma_m)
        CK.asperity_state(h_rigid, w, *args, q, dq)
        np.add(p, q, out=wt)
        self._K(l, wt, kq)
        rn, touch = CK.deformation_residual(w, kq, D, dq, R)    # R(w) = w - K (p + p_a(h))
        it = 0
        while rn > self.tol_m:
            if it >= MAX_NEWTON:
                raise SolverError(f"asperity deformation: Newton did not converge on level {l} "
                                  f"(max residual {rn / self.sigma_m:.2e} sigma)", cycles=it, residual=rn)
            it += 1
            touching = touch > TOUCH
            if touching:
                self._gmres(l, m, dq, np.negative(R, out=wt), dw)
            else:
                np.negative(R, out=dw)             # J = I to round-off: the plain step
            lam = 1.0
            for _ in range(40):
                CK.step_into(w, lam, dw, wt)
                CK.asperity_state(h_rigid, wt, *args, qt, dqt)
                if not touching and lam == 1.0:
                    # w + dw = K (p + q): R there is K (q - q_new), bounded without an apply
                    if self.rowsum[l] * CK.max_abs_difference(qt, q) <= self.tol_m:
                        w[:] = wt
                        self.newton_iterations += it
                        return it
                np.add(p, qt, out=ht)
                self._K(l, ht, kq)
                rt, touch_t = CK.deformation_residual(wt, kq, D, dqt, ht)   # R at the trial
                if rt < rn or rt <= self.tol_m:
                    break
                lam *= 0.5
            else:
                raise SolverError(f"asperity deformation: no Newton step on level {l} reduces the residual "
                                  f"({rn / self.sigma_m:.2e} sigma)", cycles=it, residual=rn)
            w[:] = wt
            R[:] = ht
            q[:] = qt
            dq[:] = dqt
            rn, touch = rt, touch_t
        self.newton_iterations += it
        return it
