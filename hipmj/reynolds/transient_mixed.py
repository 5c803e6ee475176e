"""The implicit elastic film step with Greenwood-Tripp asperities (mixed lubrication, transient EHL).

The surfaces deform under the fluid and the asperity pressure together (hipmj.contact.elastic
for the steady solve): h = c - e . e_r + K (p + p_a(h)), p_a(h) = k E' F_5/2(h / sigma). The
step of hipmj.reynolds.transient (backward Euler in the film; BDF2 via dt / a0 and the reference
film) becomes, with the asperity pressure linearised around a film h* (p_a* = p_a(h*),
Q = -dp_a/dh (h*) >= 0, diagonal),

    p_a(h) ~ p_a* - Q (h - h*)    on the touching set T (nodes with D Q > TOUCH, the rim's
                                  included; D the operator's self-influence), p_a = p_a*
                                  (explicit) elsewhere,

and the unknowns x = [p (free interior nodes, p >= 0); g (the asperity pressure on T)]:

    A p + (S/dt) K (p + g)             = b(e) - (S/dt) K a          (the film step's row)
    (S/dt) [Q^-1 g + K (p + g)]        = (S/dt) [Q^-1 p_a* + h* - (c - e . e_r) - K a]   (on T)

(a = p_a* off T). Its matrix [[A + B, B], [B, B + C]] (B = S K / dt, C = S Q^-1 / dt) is
symmetric positive definite as the smooth step's M = A + B is, so the cavitation problem stays
a linear complementarity problem for the flexible PCG and active set of TransientFilmStep (one
K apply per matvec, of p + g).

Preconditioner. Where the asperities are stiff (D Q >= 1: "strong" nodes) p and g are nearly
interchangeable for K and only their sum u = p + g is well determined by B; in the variables
(p_T, v) with v = u on the strong nodes and v = p elsewhere the matrix is
[[A_TT + C, -C, ...], [-C, B + C + A', ...]]: the coupling C / sqrt((A + C)(B + C)) is small
where B >> C. So the preconditioner is L P^-1 L^T with x = L y: v by one linear V-cycle of
A_l + S_l diag(K_l) / dt (+ C on the strong nodes of the finest level; the smooth step's
preconditioner), p_T by the diagonal A_d + C. On the weakly touching nodes (D Q < 1: C > B)
p and g stay the variables, g by the diagonal S (D + 1/Q) / dt. Measured on the bundled gait
(mom, 0.001 Pa s, 32 x 32, 0.1 s from a 1.5 um film down to lambda -0.1, asperities carrying
up to 11 % of the load): 11.6 CG iterations per PCG solve (25 per film solve, 1.5
linearisations per film solve); with the diagonal S (D + 1/Q) / dt on every node of T (no
change of variables) 19.8 (43); with the change of variables on every node of T (also the
weak ones, where C >> B makes the 2 x 2 blocks nearly singular) the run did not finish in 300 s.

The linearisation is redone (Newton on the asperity law at fixed e, inside `solve`) until
p_a(h) of the new film equals the carried asperity pressure to LIN_TOL (relative to the larger
of the fluid and asperity peak); where no node touches and p_a underflows everywhere the step
is the smooth step's arithmetic exactly (g all fixed, a = 0).

Units SI; grid frame; per-node work in numba; workspaces allocated once.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..contact import kernels as CK
from ..contact.greenwood_tripp import chebyshev_table
from .transient import StepSolveError, TransientFilmStep, active_set_update, combine_operator, free_interior

__all__ = ["MixedFilmStep", "TOUCH", "STRONG", "LIN_TOL_FACTOR", "MAX_LINEARISATIONS"]

#: a node joins the linearised (implicit) set T when D Q exceeds this (elsewhere p_a explicit)
TOUCH = 1e-8
#: D Q at and above which a node of T is preconditioned in the variable p + g
STRONG = 1.0
#: the linearisation is converged when max |p_a(h) - a| <= LIN_TOL_FACTOR * tol * max(p, p_a)
LIN_TOL_FACTOR = 10.0
#: linearisations per solve at most
MAX_LINEARISATIONS = 30


# --------------------------------------------------------------------------- kernels
@njit(cache=True)
def film_of_load(e_r, ex, ey, ez, c, w, out):
    """out = c - e . e_r + w (m) at the finest nodes."""
    for k in range(out.shape[0]):
        out[k] = c - (ex * e_r[k, 0] + ey * e_r[k, 1] + ez * e_r[k, 2]) + w[k]


@njit(cache=True)
def linearise_asperities(n_i, n_j, h, sigma, k_Pa, coef52, coef32, D, S_g, touch, strong_dq,
                         pa, Q, in_T, strong, C, jac_g, a_off, bg0, g0):
    """The asperity law linearised at the film h (m): p_a = k_Pa F_5/2(h/sigma) (Pa), Q = -dp_a/dh
    (Pa/m); the set T (D Q > touch, the rim phi = beta, beta + pi included: p is 0 there, g is not), its strong part
    (interior, D Q >= strong_dq); on T (S_g = S / dt at every node): C = S Q^-1 / dt,
    jac_g = S (D + 1/Q) / dt, bg0 = S (p_a / Q + h) / dt, g0 = p_a (the start of g); off T:
    a_off = p_a (explicit). Returns (nodes in T, largest a_off)."""
    inv = 1.0 / sigma
    nT = 0
    amax = 0.0
    for i in range(n_i):
        for j in range(n_j):
            k = i * n_j + j
            t = h[k] * inv
            f = CK.gt_integral(2.5, t, coef52)
            p = k_Pa * f
            q = 2.5 * k_Pa * inv * CK.gt_integral(1.5, t, coef32) if f > 0.0 else 0.0
            pa[k] = p
            Q[k] = q
            rim = i == 0 or j == 0 or i == n_i - 1 or j == n_j - 1
            if D[k] * q > touch and S_g[k] > 0.0:     # (not the poles theta = 0, pi: no area)
                nT += 1
                in_T[k] = True
                strong[k] = (not rim) and D[k] * q >= strong_dq
                qi = 1.0 / q
                C[k] = S_g[k] * qi
                jac_g[k] = S_g[k] * (D[k] + qi)
                bg0[k] = S_g[k] * (p * qi + h[k])
                g0[k] = p
                a_off[k] = 0.0
            else:
                in_T[k] = False
                strong[k] = False
                C[k] = 0.0
                jac_g[k] = 1.0
                bg0[k] = 0.0
                g0[k] = 0.0
                a_off[k] = p
                if p > amax:
                    amax = p
    return nT, amax


@njit(cache=True)
def mixed_rhs(n0, bp, S_over_dt, S_g, Ka, use_Ka, e_r, ex, ey, ez, c, bg0, in_T, out):
    """The block right-hand side: out[:n0] = b(e) - (S/dt) K a (S_over_dt: 0 on the rim),
    out[n0:] = bg0 - (S/dt) (c - e . e_r + K a) on T (S_g: S / dt at every node), 0 elsewhere
    (K a only where use_Ka)."""
    for k in range(n0):
        ka = Ka[k] if use_Ka else 0.0
        out[k] = bp[k] - S_over_dt[k] * ka if use_Ka else bp[k]
        if in_T[k]:
            out[n0 + k] = bg0[k] - S_g[k] * (c - (ex * e_r[k, 0] + ey * e_r[k, 1] + ez * e_r[k, 2]) + ka)
        else:
            out[n0 + k] = 0.0


@njit(cache=True)
def block_load(n0, x, u):
    """u = p + g (the pressure K sees: g is 0 off T)."""
    for k in range(n0):
        u[k] = x[k] + x[n0 + k]


@njit(cache=True)
def asperity_rows(n0, S_g, w, x, Q, in_T, fixed, y):
    """y[n0:] = (S/dt) (K (p + g) + g / Q) on the free part of T (w = K (p + g)), 0 elsewhere."""
    for k in range(n0):
        if in_T[k] and not fixed[n0 + k]:
            y[n0 + k] = S_g[k] * (w[k] + x[n0 + k] / Q[k])
        else:
            y[n0 + k] = 0.0


@njit(cache=True)
def cg_update_block(al, pv, q, x, r, fixed):
    """x += al pv, r -= al q (one CG step on [p; g], in place); returns |r|^2 over the free unknowns."""
    rr = 0.0
    for k in range(x.shape[0]):
        x[k] += al * pv[k]
        r[k] -= al * q[k]
        if not fixed[k]:
            rr += r[k] * r[k]
    return rr


@njit(cache=True)
def free_block(n_i, n_j, x, fixed):
    """x = 0 at the rim and the fixed nodes of p, and off T for g (in place)."""
    n0 = n_i * n_j
    free_interior(n_i, n_j, x[:n0], fixed[:n0])
    for k in range(n0):
        if fixed[n0 + k]:
            x[n0 + k] = 0.0


@njit(cache=True)
def precondition_in(n0, r, fixed, strong, rv, fixed_v, rq):
    """L^T r: rv = r_g on the strong nodes, r_p elsewhere; rq = r_p - r_g on the strong nodes;
    the V-cycle's fixed nodes: p's, less the strong ones (v = p + g is free there)."""
    for k in range(n0):
        if strong[k]:
            rv[k] = r[n0 + k]
            rq[k] = r[k] - r[n0 + k]
            fixed_v[k] = False
        else:
            rv[k] = r[k]
            rq[k] = 0.0
            fixed_v[k] = fixed[k]


@njit(cache=True)
def precondition_out(n0, zv, rq, r, fixed, in_T, strong, Ad, C, jac_g, z):
    """z = L (zv, zq): zq = rq / (A_d + C) on the strong nodes (0 where p is fixed), z_p = zq
    there and zv elsewhere, z_g = zv - zq on the strong nodes, r_g / jac_g on the weak ones."""
    for k in range(n0):
        if strong[k]:
            zq = 0.0 if fixed[k] else rq[k] / (Ad[k] + C[k])
            z[k] = zq
            z[n0 + k] = zv[k] - zq
        else:
            z[k] = zv[k]
            z[n0 + k] = r[n0 + k] / jac_g[k] if (in_T[k] and not fixed[n0 + k]) else 0.0


@njit(cache=True)
def linearisation_residual(n0, pa, x, a_off):
    """max |p_a(h) - (g + a_off)| (Pa) and the largest p_a, p (Pa)."""
    res = 0.0
    scale = 0.0
    for k in range(n0):
        d = abs(pa[k] - x[n0 + k] - a_off[k])
        if d > res:
            res = d
        if pa[k] > scale:
            scale = pa[k]
        if x[k] > scale:
            scale = x[k]
    return res, scale


@njit(cache=True)
def total_asperity(n0, x, a_off, a):
    """a = g + a_off: the asperity pressure the step carries (Pa)."""
    for k in range(n0):
        a[k] = x[n0 + k] + a_off[k]


# --------------------------------------------------------------------------- the step
class MixedFilmStep(TransientFilmStep):
    """The elastic film step with Greenwood-Tripp asperities on one FilmSolver workspace.

    gt: the bearing's hipmj.contact.greenwood_tripp.GreenwoodTripp model. The interface is the
    smooth step's (prepare, solve, force_jacobian, pressure_force), plus `a` (Pa, finest
    nodes): the asperity pressure of the last solve (the warm start of the next; prepare(...,
    a_n) sets it), which the surfaces deform under beside p and which pressure_force counts.
    """

    #: the balanced solve is the smooth step's (its unknowns are p alone): the Newton on e here
    BALANCED = False


    def __init__(self, solver, gt, **kw):
        super().__init__(solver, **kw)
        n0, ntot = self.n0, int(self.g.node_offset[-1])
        self.gt = gt
        self._gt_args = (float(gt.sigma_m), float(gt.k_Pa), chebyshev_table(2.5), chebyshev_table(1.5))
        self.D = np.ascontiguousarray(self.op.diagonal(0), dtype=float)
        z = lambda: np.zeros(n0)
        #: the asperity pressure the step carries (Pa): g on T, explicit p_a* elsewhere
        self.a = z()
        self.pa, self.Q, self.C, self.jac_g, self.a_off, self.bg0, self.Ka, self.Ad = (z() for _ in range(8))
        self.h_lin, self._u, self._wk, self._rvv, self._rq, self._load = (z() for _ in range(6))
        self._zvv, self._Ku, self._zeros, self._bp = z(), z(), z(), z()
        #: S / dt at every node (the asperity rows' scaling; S_over_dt is 0 on the rim, where p is)
        self.S_g = z()
        self.in_T = np.zeros(n0, np.bool_)
        self.strong = np.zeros(n0, np.bool_)
        self._fixed_v = np.zeros(n0, np.bool_)
        self.X = np.zeros(2 * n0)              # [p; g]
        self._B = np.zeros(2 * n0)
        self.fixed2 = np.zeros(2 * n0, np.bool_)
        self._fixed_work2 = np.zeros(2 * n0, np.bool_)
        self.cg_work = tuple(np.zeros(2 * n0) for _ in range(5))
        self._q2 = np.zeros(2 * n0)
        self._creact_mixed = np.zeros(ntot)
        self._use_Ka = False
        self.n_touching = 0                    # nodes of T at the last linearisation
        self.linearisations = 0                # counters
        self.max_linearisations_seen = 0

    # ------------------------------------------------------------------ the matrix
    def prepare(self, e_n, v_n, omega, p_n, dt, a_n=None):
        """The smooth step's prepare with the surfaces deformed by p_n + a_n (a_n: the asperity
        pressure of state n, Pa; None: 0); a_n is also the asperity warm start of the solves."""
        if a_n is None:
            self.a[:] = 0.0
            super().prepare(e_n, v_n, omega, p_n, dt)
        else:
            np.copyto(self.a, a_n)
            np.add(p_n, a_n, out=self._load)
            super().prepare(e_n, v_n, omega, p_n, dt, load_n=self._load)
        s = self.s
        n0 = self.n0
        np.add(s.aE[:n0], s.aW[:n0], out=self.Ad)
        self.Ad += s.aN[:n0]
        self.Ad += s.aS[:n0]
        np.copyto(self._creact_mixed, self.creact)
        np.multiply(self.S_m2, 1.0 / self.dt, out=self.S_g)

    def linearise(self, h):
        """The asperity law linearised at the film h (m, finest nodes)."""
        n0 = self.n0
        nT, amax = linearise_asperities(self.ni, self.nj, h, *self._gt_args, self.D, self.S_g, TOUCH,
                                        STRONG, self.pa, self.Q, self.in_T, self.strong, self.C, self.jac_g,
                                        self.a_off, self.bg0, self.X[n0:])
        self.n_touching = nT
        self._use_Ka = amax > 0.0
        if self._use_Ka:
            self.op.apply(0, self.a_off, self.Ka)
        np.copyto(self._creact_mixed[:n0], self.creact[:n0])
        np.multiply(self.C, self.strong, out=self._wk)
        self._creact_mixed[:n0] += self._wk
        np.logical_not(self.in_T, out=self.fixed2[n0:])
        np.logical_not(self.in_T, out=self._fixed_work2[n0:])
        self.linearisations += 1

    def film(self, e, load, out):
        """out = c - e . e_r + K load (m)."""
        self.op.apply(0, load, self._wk)
        film_of_load(self.e_r, float(e[0]), float(e[1]), float(e[2]), self.s.geometry.c_m, self._wk, out)
        return out

    def free_nodes(self, x, fixed):
        free_block(self.ni, self.nj, x, fixed)

    def begin_cg(self, fixed):
        """The V-cycle's fixed nodes (p's, less the strong ones, where v = p + g is free) and
        the finest level's factorisation with the mixed reaction term."""
        np.logical_not(self.strong, out=self._fixed_v)
        np.logical_and(self._fixed_v, fixed[:self.n0], out=self._fixed_v)
        self.factor_finest(self._fixed_v, self._creact_mixed)

    def start_residual(self, x, q, fixed):
        self.matvec(x, q, fixed)

    def update_iterate(self, al, pv, q, x, r, fixed):
        return cg_update_block(al, pv, q, x, r, fixed)

    def matvec(self, x, y, fixed):
        n0 = self.n0
        block_load(n0, x, self._u)
        self.op.apply(0, self._u, self._Ku)
        s = self.s
        combine_operator(self.ni, self.nj, s.aE, s.aW, s.aN, s.aS, self._zeros, self.S_over_dt, self._Ku, x[:n0],
                         y[:n0], fixed[:n0])
        asperity_rows(n0, self.S_g, self._Ku, x, self.Q, self.in_T, fixed, y)

    def precondition(self, r, z):
        n0 = self.n0
        fixed = self.cg_fixed
        precondition_in(n0, r, fixed, self.strong, self._rvv, self._fixed_v, self._rq)
        self.vcycle(self._rvv, self._zvv, self._fixed_v, self._creact_mixed)
        precondition_out(n0, self._zvv, self._rq, r, fixed, self.in_T, self.strong, self.Ad, self.C,
                         self.jac_g, z)

    # ------------------------------------------------------------------ the solves
    def _block_lcp(self, e, tol):
        """The complementarity problem of the current linearisation at head position e (X in
        and out); returns the CG iterations."""
        n0 = self.n0
        X = self.X
        bp = self.rhs(e, self._bp)
        mixed_rhs(n0, bp, self.S_over_dt, self.S_g, self.Ka, self._use_Ka, self.e_r, float(e[0]), float(e[1]),
                  float(e[2]), self.s.geometry.c_m, self.bg0, self.in_T, self._B)
        fixed = self.fixed2
        np.logical_and(X[:n0] <= 0.0, self.interior, out=fixed[:n0])
        its = 0
        # the smooth step's inexact active set: sets found with CG to set_tol, the last to tol
        cur = max(tol, self.set_tol)
        for k in range(self.max_active_set):
            its += self.cg(self._B, X, fixed, cur * self.f_scale)
            self.matvec(X, self._q2, self._fixed_work2)     # the full residual
            r = self._q2
            np.subtract(self._B, r, out=r)
            self.active_set_iterations += 1
            if active_set_update(self.ni, self.nj, X[:n0], r[:n0], fixed[:n0]) == 0:
                if cur <= tol:
                    return its
                cur = tol
        raise StepSolveError(f"the cavitated set of the mixed step did not settle in {self.max_active_set} "
                             "active-set iterations")

    def solve(self, e, p, tol: float | None = None):
        """The mixed step at head position e (m): p (Pa, finest nodes; warm start in, solution
        out) and `a` (the asperity pressure, Pa) with p_a(h) = a to LIN_TOL_FACTOR tol of the
        peak pressure. Returns the CG iterations."""
        tol = self.cg_tol if tol is None else tol
        n0 = self.n0
        X = self.X
        X[:n0] = p
        np.add(p, self.a, out=self._load)
        self.film(e, self._load, self.h_lin)
        its = 0
        for lin in range(1, MAX_LINEARISATIONS + 1):
            self.linearise(self.h_lin)
            its += self._block_lcp(e, tol)
            # the new film and the asperity law on it
            total_asperity(n0, X, self.a_off, self.a)
            np.add(X[:n0], self.a, out=self._load)
            self.film(e, self._load, self.h_lin)
            CK.asperity_pressure_field(self.h_lin, self._gt_args[0], self._gt_args[1], self._gt_args[2], self.pa)
            res, scale = linearisation_residual(n0, self.pa, X, self.a_off)
            if res <= LIN_TOL_FACTOR * tol * scale:
                break
        else:
            raise StepSolveError(f"the asperity linearisation of the mixed step did not converge in "
                                 f"{MAX_LINEARISATIONS} iterations (max |p_a(h) - a| = {res:.3e} Pa, peak {scale:.3e} Pa)")
        self.max_linearisations_seen = max(self.max_linearisations_seen, lin)
        p[:] = X[:n0]
        self.solves += 1
        return its

    def force_jacobian(self, fixed=None):
        """dF/de (N/m) of the pressure force of p + a at the last linearisation and active set
        (three block solves)."""
        fixed = self.fixed2 if fixed is None else fixed
        n0 = self.n0
        J = np.empty((3, 3))
        x = np.zeros(2 * n0)
        B = self._B
        for k in range(3):
            np.multiply(self.S_over_dt, self.e_r[:, k], out=B[:n0])
            np.multiply(self.S_g, self.e_r[:, k], out=B[n0:])
            B[n0:] *= self.in_T
            x[:] = 0.0
            self.cg(B, x, fixed, 1e-8 * float(np.linalg.norm(B)))
            J[:, k] = self.force_weights.T @ x[:n0] + self.force_weights.T @ x[n0:]
        return J

    def pressure_force(self, p):
        """Force of the fluid pressure p and the carried asperity pressure `a` on the head (N, grid frame)."""
        return self.force_weights.T @ p + self.force_weights.T @ self.a
