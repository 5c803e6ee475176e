"""The coupled elastohydrodynamic (EHL) film solve: Reynolds with cavitation and the film
h = c - e.e_r + w(p), w = K p, the surface deformation of the deformation operator.

Nonlinear full approximation scheme (Venner & Lubrecht, isoviscous FAS) over the solver's
levels. On every level l the operator is

    N_l(p) = A_l(h_l(p)) p - f0_l(h_l(p)),   h_l = h_rigid,l + K_l p_l

with the level's OWN deformation operator (op.apply(l, ...)), never frozen: before every
relaxation sweep w_l is refreshed from the current p_l, the level's film field refilled
and its coefficients and native right-hand side f0_l re-assembled (one operator apply per
level per sweep). The coarse right-hand side is tau_H = N_H(R p_h) + R r_h, r_h the fine
complementarity residual restricted with the truncation at the cavitated set as in the
rigid solver; the correction is p_h += P(p_H - R p_h) outside the cavitated set.
The cycle: TOP_VISITS (2) V-cycles on the coarse problem of the finest level, one on
those below, 2 / 1 sweeps on the coarse levels; one V-cycle everywhere lets the factor per
cycle degrade with N (0.054, 0.19, 0.27 at 64, 128, 256; two: 0.046, 0.056, 0.066).

Relaxation: projected line Gauss-Seidel along phi in which the wedge term's dependence on
the pressures of the line being solved is Newton-linearised with the self-influence
D = op.diagonal(l) (kernels.ehl_wedge_jacobian); where the Poiseuille diagonal dominates
this is ordinary line Gauss-Seidel. On the coarse levels, where the Poiseuille term is
smallest against the deformation (Venner's epsilon ~ h^3 / (mu U D dx) falls 4x per
level), the line updates are under-relaxed (COARSE_RELAXATION). Measured limits (see
the report in scripts/bench_ehl_solver.py): converges at 0.5 Pa s for metal-on-metal up
to 3.4 kN at 64 x 64; at 0.0025 Pa s only while the deformation is small against the film
(the pointwise/line relaxation is unstable where epsilon << 1). Venner's switch to
first-order upwind wedge and distributive line relaxation where epsilon is small is
implemented (kernels.ehl_flag_upwind, smooth_ehl_distributive) but OFF (XI = 0): it does
not yet give a working solver (measurements at XI).

Units SI; grid frame.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernels as K

#: sweeps before / after the coarse-grid correction on the coarse levels (the finest level
#: uses SolverOptions.pre_sweeps / post_sweeps, 2 / 1 by default). With one V-cycle on the
#: finest level's coarse problem, 2 / 1 on every level stalls on the coupled problem (0.1-0.7
#: per cycle at 32 and 64, mom, 0.5 Pa s, 2-2.5 kN) and 3 / 2 on the coarse levels gives
#: 0.054, 0.19, 0.27 per cycle at 64, 128, 256 (0.5 Pa s, c - 0.5 um): the factor degrades
#: with N. With TOP_VISITS = 2, 2 / 1 on the coarse levels: 0.046, 0.056, 0.066, 5 cycles on
#: all three grids (issue 12, docs/validation_ehl.md)
PRE_SWEEPS = 2
POST_SWEEPS = 1
#: V-cycles on the coarse problem of the finest level per cycle (the levels below: one): the
#: level below the finest solves its FAS problem (tau_H with the coarse deformation K_H)
#: better than one V-cycle does, which is what held the factor per cycle with N. Measured
#: (mom, 0.5 Pa s, c - 0.5 um, 2 / 1 coarse sweeps): 2 visits 0.046 / 0.056 / 0.066 at
#: 64 / 128 / 256, 5 cycles each; an F-cycle: 0.045 / 0.051 / 0.060 for 50-100 % more coarse
#: applies; 2 visits with 1 / 1 on the finest level: 0.13 per cycle, 8 cycles at 64
TOP_VISITS = 2
#: sweeps on the coarsest level (at most; SolverOptions.coarse_sweeps, 20 by default, is the
#: rigid solver's). Each is an operator apply, a film refill and a re-assembly of a 5 x 5
#: level, ~40 % of the sweeps of a solve at 20. Measured (mom, 0.5 Pa s, 1.5 rad/s, e = c +
#: 2 um / c - 0.5 um): the factor per cycle and the cycles are those of 20 sweeps at 6
#: (0.052 / 0.054 at 64, 0.076 / 0.193 at 128), 369 -> 229 applies per cold solve at 64.
#: With TOP_VISITS = 2 (the coarsest level visited twice per cycle): 3 sweeps keep the
#: factor and the cycles of 6 to 3 digits at 64, 128, 256 (0.5 and 0.0025 Pa s, c - 0.5 um;
#: 0.5 Pa s, c + 2 um), 401 -> 341 applies per cold solve at 128
COARSEST_SWEEPS = 3
#: under-relaxation of the line updates on the coarse levels: with full updates the coarse
#: relaxation of the stiff coupled problem diverges (residual x30 in 20 sweeps at 32 x 32,
#: 2.5 kN, mom); 0.5 converges there and keeps the V-cycle at 0.05 per cycle at 64
COARSE_RELAXATION = 0.5
#: Venner's switch (kernels.ehl_flag_upwind, smooth_ehl_distributive): a node goes over to
#: the first-order upwind wedge and to distributive relaxation where the Poiseuille diagonal
#: is below XI times the wedge term's self-dependence through the deformation. OFF (0.0):
#: EXPERIMENTAL, not yet a working solver (measured, 64 x 64, mom, e = c + 2 um,
#: omega 1.5 rad/s, distributive relaxation 0.5, switch on levels with >= 9 nodes along
#: theta; the plain solver diverges in the first cycle at 0.0025 Pa s): XI = 3 at
#: 0.0025 Pa s reaches 1e-8 in 26 cycles (about 0.6 per cycle) but on a film that closes
#: (hmin -1.7 um: FilmRupture); XI = 3 at 0.5 Pa s limit-cycles between 3e-7 and 3e-3 (the
#: flagged set, and with it the discretisation, changes between sweeps); XI = 0.3 at
#: 0.5 Pa s: 5 cycles, the fine level unflagged (hmin as without the switch to 1e-9);
#: XI = 0.3 at 0.0025 Pa s: 1.8e-6 after 40 cycles, 6.1e-8 after 120 (0.85 falling to
#: 0.96 per cycle), at e = c + 1 um 7.6e-6 after 120; 0.05 Pa s stalls at 1e-2 to 4e-2
#: for every setting tried; the central wedge with distributive relaxation diverges; the
#: upwind wedge on every node converges at 0.5 Pa s but moves hmin by -22 % at 64 x 64).
#: EHLCycle.xi is per solver (0: the plain projected line Gauss-Seidel, bit for bit).
XI = 0.0
#: levels with fewer nodes along theta keep Gauss-Seidel everywhere (with the switch on
#: the 5 x 5 coarsest level diverges)
MIN_SWITCH_NODES = 9
#: hold the flagged set found by the FMG start through the V-cycles (the discrete problem
#: then stays the same). Measured with XI = 3 (64 x 64, e = c + 2 um): 0.5 Pa s converges
#: held (0.43 per cycle, 16 cycles; recomputed every sweep it stalls at 1e-2); 0.0025 and
#: 0.05 Pa s stall at 8e-2 and 4e-2 held. Flagging only where p > 0 (and its neighbours)
#: makes the FMG start diverge (it begins from p = 0).
FREEZE = False
#: under-relaxation of the distributed line changes
DISTRIBUTIVE_RELAXATION = 0.5


def distributed_influence(op, l, ni, nj):
    """Kd[a + 2, b + 2], a, b in -2..2: the deformation at offset (a, b) from a change 1 at
    a node and -1/4 at its four neighbours (from one apply of a unit pulse at the level's
    centre node, translation along theta assumed locally), and the pulse's self-influence
    D (m/Pa); Kr the pulse's own deformation at those offsets."""
    p = np.zeros(ni * nj)
    w = np.zeros(ni * nj)
    i0, j0 = ni // 2, nj // 2
    p[i0 * nj + j0] = 1.0
    op.apply(l, p, w)
    W = np.pad(w.reshape(ni, nj), 4)
    c0, c1 = i0 + 4, j0 + 4
    Kd = np.zeros((5, 5))
    for a in range(-2, 3):
        for b in range(-2, 3):
            Kd[a + 2, b + 2] = W[c0 + a, c1 + b] - 0.25 * (W[c0 + a - 1, c1 + b] + W[c0 + a + 1, c1 + b]
                                                           + W[c0 + a, c1 + b - 1] + W[c0 + a, c1 + b + 1])
    Kr = W[c0 - 2:c0 + 3, c1 - 2:c1 + 3].copy()
    return Kd, Kr, float(W[c0, c1])


class EHLCycle:
    """The coupled multigrid of one FilmSolver workspace (arrays shared with it)."""

    def __init__(self, solver, op, asperities=None):
        self.s = solver
        self.op = op
        g = solver.grid
        if op.levels != g.levels:
            raise ValueError(f"deformation operator has {op.levels} levels, the grid {g.levels}")
        n = int(g.node_offset[-1])
        # Greenwood-Tripp asperities on the elastic surfaces (a hipmj.contact GreenwoodTripp
        # model, or None): the deformation is that of the fluid plus the asperity pressure
        self.asperity = None
        if asperities is not None:
            from ..contact.elastic import AsperityDeformation
            self.asperity = AsperityDeformation(asperities, op, [int(g.ni[l] * g.nj[l]) for l in range(g.levels)])
            self.h_rigid = np.zeros(n)
        self.tau = np.zeros(n)
        self.gD, self.gN, self.gS = np.zeros(n), np.zeros(n), np.zeros(n)
        self.D = np.zeros(n)
        for l in range(g.levels):
            o, m = self._span(l)
            self.D[o:o + m] = op.diagonal(l)
        m = int(max(g.nj.max(), g.ni.max()))
        self._line = [np.zeros(m) for _ in range(4)]   # rhs, x, dpr, cpr
        self._act = np.zeros(m, np.bool_)
        # line relaxation factor per level: 1 on the finest, COARSE_RELAXATION below
        self.fresh = np.zeros(g.levels, bool)   # per level: w, film, coefficients match p
        self.omega = np.full(g.levels, COARSE_RELAXATION)
        self.omega[0] = 1.0
        self.applies = 0        # deformation-operator applies in the last solve (per level weighted below)
        self.apply_work = 0.0   # the applies in finest-level node units
        self.e = None
        self.v = None
        self.xi = XI                           # Venner's switch (0: off)
        self.frozen = False                    # flagged set held (after the FMG start)
        self.flag = np.zeros(n, np.bool_)      # the switch per node (ehl_flag_upwind)
        self.nflag = np.zeros(g.levels, np.int64)
        self.dlt = np.zeros(int(max(g.ni * g.nj)))
        self.Kd = np.zeros((g.levels, 5, 5))
        self.Kr = np.zeros((g.levels, 5, 5))
        self.Dref = np.zeros(g.levels)
        for l in range(g.levels):
            self.Kd[l], self.Kr[l], self.Dref[l] = distributed_influence(op, l, int(g.ni[l]), int(g.nj[l]))

    def _span(self, l):
        g = self.s.grid
        return int(g.node_offset[l]), int(g.ni[l] * g.nj[l])

    # ----------------------------------------------------------------- one level
    def deform(self, l):
        """w_l = K_l p_l, then the film of level l. With asperities (Greenwood-Tripp on the
        elastic surfaces): w_l = K_l (p_l + p_a(h_l)), h_l = h_rigid,l + w_l, solved for w_l
        at the level's p_l by Newton (hipmj.contact.elastic), so that the film, the
        coefficients and f0 of every refresh are those of the consistent gap."""
        s = self.s
        o, m = self._span(l)
        if self.asperity is None:
            self.op.apply(l, s.p[o:o + m], s.film.w[o:o + m])
            self.applies += 1
        else:
            fl = s.film
            hr = self.h_rigid[o:o + m]
            np.subtract(fl.h_node[o:o + m], fl.w[o:o + m], out=hr)   # the film holds w of level l
            a = self.asperity
            a0 = a.applies
            a.solve(l, s.p[o:o + m], fl.w[o:o + m], hr)
            self.applies += a.applies - a0
            self.apply_work += (a.applies - a0 - 1) * m / self._n0
        self.apply_work += m / self._n0
        s.film.fill_level(l, self.e, self.v)

    def refresh(self, l):
        """w_l from p_l, the film, coefficients, f0_l and f_l = f0_l + tau_l of level l
        (skipped when p_l has not changed since the last refresh: `fresh`)."""
        if self.fresh[l]:
            return
        self.fresh[l] = True
        s = self.s
        g = s.grid
        self.deform(l)
        fl = s.film
        K.assemble_level(l, g.ni, g.nj, g.node_offset, g.theta_offset, g.sin_theta, g.sin_theta_half,
                         g.dtheta, g.dphi, s.geometry.Rc_m, s.fluid.mu_Pas, s.squeeze, s.ut_face,
                         s.up_face, fl.h_theta, fl.h_phi, fl.dhdt, s.aE, s.aW, s.aN, s.aS, s.f0,
                         self.hfloor, s.p, s.mods)
        if self.xi > 0.0 and g.ni[l] >= MIN_SWITCH_NODES:
            self.nflag[l] = K.ehl_flag_upwind(l, g.ni, g.nj, g.node_offset, g.theta_offset, g.sin_theta_half,
                                              g.dtheta, g.dphi, s.geometry.Rc_m, s.ut_face, s.up_face,
                                              self.D, s.aE, s.aW, s.aN, s.aS, self.xi, fl.w, fl.h_theta,
                                              fl.h_phi, self.hfloor, not self.frozen, self.flag, s.f0)
        o, m = self._span(l)
        K.add_into(o, m, s.f0, self.tau, s.f)

    def relax(self, l, sweeps, reverse):
        s = self.s
        g = s.grid
        o = int(g.node_offset[l])
        r = self._line
        for _ in range(sweeps):
            self.refresh(l)
            if self.nflag[l] == 0:
                K.smooth_ehl(o, int(g.ni[l]), int(g.nj[l]), s.p, s.f, s.aE, s.aW, s.aN, s.aS, self.gD,
                             self.gN, self.gS, self.cav, self.omega[l], reverse, r[0], r[1], self._act, r[2], r[3])
            else:
                ot = int(g.theta_offset[l])
                K.smooth_ehl_distributive(o, int(g.ni[l]), int(g.nj[l]), s.p, s.f, s.aE, s.aW, s.aN, s.aS,
                                          self.gD, self.gN, self.gS, self.cav, self.omega[l],
                                          DISTRIBUTIVE_RELAXATION, reverse, self.flag, g.sin_theta_half[ot:],
                                          float(g.dtheta[l]), float(g.dphi[l]), s.geometry.Rc_m, s.ut_face,
                                          s.up_face, self.D, self.Kd[l], self.Kr[l],
                                          self.Dref[l], self.dlt,
                                          r[0], r[1], self._act, r[2], r[3])
            self.fresh[l] = False
        self.work += sweeps * int(g.ni[l] * g.nj[l]) / self._n0

    def residual(self, l):
        """Coupled complementarity residual of level l at the current p (w refreshed);
        returns its 2-norm."""
        s = self.s
        g = s.grid
        self.refresh(l)
        return math.sqrt(K.residual(int(g.node_offset[l]), int(g.ni[l]), int(g.nj[l]), s.p, s.f, s.aE,
                                    s.aW, s.aN, s.aS, self.cav, s.r))

    def steady_residual(self, e, v, hfloor):
        """The relative residual of `solve` (2-norm of the finest level's coupled
        complementarity residual over the 2-norm of f0) of the pressure now in the workspace
        at head position e (m) and head-centre velocity v (m/s), grid frame: w = K p
        refreshed, the film, coefficients and f0 assembled (the surface velocities as the
        workspace holds them), no coarse-grid term."""
        s = self.s
        self.e, self.v = e, v
        self.cav = bool(s.options.cavitation)
        self.hfloor = hfloor
        self._n0 = int(s.grid.ni[0] * s.grid.nj[0])
        self.applies = 0
        self.apply_work = 0.0
        self.tau[:self._n0] = 0.0
        self.fresh[0] = False
        rn = self.residual(0)
        fn = math.sqrt(K.norm2(0, self._n0, s.f0))
        return rn / fn if fn > 0.0 else 0.0

    def _pre(self, l):
        """Sweeps before the coarse-grid correction: the solver options' on the finest
        level (each costs a finest-level operator apply), PRE_SWEEPS below."""
        return self.s.options.pre_sweeps if l == 0 else PRE_SWEEPS

    def _post(self, l):
        return self.s.options.post_sweeps if l == 0 else POST_SWEEPS

    def _coarsest(self):
        """Sweeps on the coarsest level: the solver options' coarse_sweeps, at most
        COARSEST_SWEEPS."""
        return min(self.s.options.coarse_sweeps, COARSEST_SWEEPS)

    # ----------------------------------------------------------------- the cycle
    def cycle(self, top):
        """One nonlinear FAS cycle from level `top`: TOP_VISITS V-cycles on the coarse
        problem of level `top`, one V-cycle on the coarse problems below."""
        self._visit(top, TOP_VISITS)

    def _visit(self, l, visits):
        """The FAS cycle from level l: pre-relaxation, the coarse problem (R p_h and tau_H,
        built once), `visits` V-cycles on it, the correction p_h += P(p_H - R p_h), the
        post-relaxation. The coarsest level: COARSEST_SWEEPS sweeps."""
        s = self.s
        g = s.grid
        L = g.levels
        if l == L - 1:
            self.relax(L - 1, self._coarsest() if L > 1 else PRE_SWEEPS + POST_SWEEPS, False)
            return
        self.relax(l, self._pre(l), False)
        self.residual(l)
        oF, oC = int(g.node_offset[l]), int(g.node_offset[l + 1])
        niC, njC = int(g.ni[l + 1]), int(g.nj[l + 1])
        K.inject(oF, int(g.nj[l]), oC, niC, njC, s.p)
        self.fresh[l + 1] = False
        self.tau[oC:oC + niC * njC] = 0.0
        self.refresh(l + 1)    # N_H at the injected pressure: coefficients and f0_H there
        K.restrict_fas(oF, int(g.ni[l]), int(g.nj[l]), oC, niC, njC, s.p, s.r, s.aE, s.aW, s.aN,
                       s.aS, s.f, s.pold, self.cav)
        # tau_H = N_H(R p_h) + R r_h = f_H - f0_H(R p_h)
        np.subtract(s.f[oC:oC + niC * njC], s.f0[oC:oC + niC * njC], out=self.tau[oC:oC + niC * njC])
        for _ in range(visits if l + 1 < L - 1 else 1):
            self._visit(l + 1, 1)
        K.prolong_correct(oC, niC, njC, oF, int(g.ni[l]), int(g.nj[l]), s.p, s.pold, self.cav, False)
        self.fresh[l] = False
        self.relax(l, self._post(l), True)

    def solve(self, e, v, fmg, tol, max_cycles, history, hfloor):
        """Solve the coupled finest-level problem to relative residual `tol` (2-norm of the
        coupled complementarity residual, w recomputed from the final p, over the 2-norm of
        f0 of the final film). Returns (status, cycles, rel, work units); status as
        kernels.mg_solve. history[k]: the relative residual after cycle k."""
        s = self.s
        g = s.grid
        L = g.levels
        self.e, self.v = e, v
        self.cav = bool(s.options.cavitation)
        self.hfloor = hfloor
        self._n0 = int(g.ni[0] * g.nj[0])
        self.work = 0.0
        self.applies = 0
        self.apply_work = 0.0
        self.tau[:] = 0.0
        self.fresh[:] = False
        self.frozen = False
        if fmg:
            self.flag[:] = False     # found again by the FMG start (a warm start keeps the last set)
        else:
            self.frozen = FREEZE
        for l in range(L):
            K.ehl_wedge_jacobian(l, g.ni, g.nj, g.node_offset, g.theta_offset, g.sin_theta_half, g.dtheta,
                                 g.dphi, s.geometry.Rc_m, s.ut_face, s.up_face, self.D, self.gD, self.gN, self.gS)
        if fmg:
            oc, mc = self._span(L - 1)
            s.p[oc:oc + mc] = 0.0
            self.relax(L - 1, self._coarsest(), False)
            for l in range(L - 2, -1, -1):
                K.prolong_correct(int(g.node_offset[l + 1]), int(g.ni[l + 1]), int(g.nj[l + 1]),
                                  int(g.node_offset[l]), int(g.ni[l]), int(g.nj[l]), s.p, s.pold, self.cav, True)
                if self.asperity is not None:
                    # the asperity Newton of level l starts from the coarse level's
                    # deformation (interpolated), not from w = 0 with the rigid gap closed
                    K.prolong_correct(int(g.node_offset[l + 1]), int(g.ni[l + 1]), int(g.nj[l + 1]),
                                      int(g.node_offset[l]), int(g.ni[l]), int(g.nj[l]), s.film.w, s.pold,
                                      False, True)
                    s.film.fill_level(l, e, v)
                self.fresh[l] = False
                o, m = self._span(l)
                P = s.p[o:o + m].reshape(int(g.ni[l]), int(g.nj[l]))
                P[0, :] = P[-1, :] = P[:, 0] = P[:, -1] = 0.0
                self.cycle(l)
        n0 = self._n0
        self.frozen = FREEZE
        rn = self.residual(0)
        fn = math.sqrt(K.norm2(0, n0, s.f0))
        rel = rn / fn if fn > 0.0 else 0.0
        cycles = 0
        if not math.isfinite(rel):
            return 2, cycles, rel, self.work
        while rel > tol:
            if cycles >= max_cycles:
                return 1, cycles, rel, self.work
            self.cycle(0)
            rn = self.residual(0)
            fn = math.sqrt(K.norm2(0, n0, s.f0))
            rel_new = rn / fn if fn > 0.0 else 0.0
            history[cycles] = rel_new
            cycles += 1
            if not math.isfinite(rel_new) or rel_new > 1e6 * max(rel, 1.0):
                return 2, cycles, rel_new, self.work
            rel = rel_new
        return 0, cycles, rel, self.work
