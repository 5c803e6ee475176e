"""The implicit elastic film step: transient EHL with the squeeze term of the whole film.

With elastic surfaces the squeeze term is the rate of the whole film (issue 13),

    dh/dt = -(V_Ob . e_r) + dw/dt,      h = c - e . e_r + w,   w = K p.

Its deformation part is stiff: in the contact the term S K p / dt is larger than the
Poiseuille term by 12 mu a^3 / (E' h^3 dt) (about 2e5 for metal-on-metal at 0.5 Pa s,
a = 4 mm, h = 0.2 um, dt = 1 ms: a squeeze-film time of ~200 s), so an explicit (lagged)
rate is unstable and the film is advanced implicitly in the film thickness (backward Euler
here; hipmj.dynamics.massless_ehl makes BDF2 steps of it with dt / a0 and the reference film
(a1 h_n - a2 h_{n-1}) / a0):

    A(h_n) p + S (c - e . e_r + K p - h_n) / dt = f0(h_n),    p >= 0 (cavitation),  (Eq. 13 + dh/dt)

A the Poiseuille operator of the solver's finite volumes on the last accepted film h_n
(the kernels' A, symmetric positive definite), S = Rc^2 sin(theta) (the row scaling of the
squeeze term in kernels.assemble_level), f0 = -wedge on h_n with the stage's surface
velocities (the wedge lagged: explicit; its Courant number U dt / dx is ~0.03 at the gait's
steps; the coefficient modifiers of the assembly, flow factors and mu(p), from p_n). M = A + S K / dt is symmetric positive definite up to the quadrature of K, so the
cavitation problem is a linear complementarity problem with an SPD matrix: an active-set
loop around flexible preconditioned conjugate gradients, the preconditioner one linear
V-cycle of A_l + S_l K5_l / dt on every level l, K5_l the level's own self-influence and
its four neighbour influences (the multilevel diagonal scales each band of wavelengths like
the first-kind integral operator K does, a BPX-type preconditioner for it; the along-phi
neighbours go into the line sweeps' tridiagonal lines, the theta neighbours into their
right-hand sides with A's, the four scaled to at most NEIGHBOUR_SHARE of the diagonal (K's
add up to 1.18 of it on square cells, an indefinite truncation): 15 % fewer CG iterations
than the diagonal alone over the main job's first half cycle on 128 x 128, 19 % over a cycle
on 64 x 64, docs/bench_gait.md; the
sweeps use Thomas factorisations kept per step on the coarse levels and per active set on
the finest). The active set is inexact on
the way: until it settles, each pass runs CG to set_tol (1e-3) only, then CG to the solve's
tolerance and one more check (a set that still moves is iterated at that tolerance); over
the main job this cuts the CG iterations by 40 % at the same sets. CG carries K x along with
x (K of each direction comes with its matvec), so the complementarity check's full residual
needs no extra apply of K.

The eccentricity e enters linearly (through c - e . e_r): b(e) = b(0) - a e / (dtheta dphi
dt) at the interior nodes, a = force_weights (the pressure force F = a^T p). So the step's
pressure and its head position solve one problem (solve_balanced): the complementarity
problem with the force balance a^T p = F as an equality constraint, e its Lagrange
multiplier,

    M p + a mu = b(0),   a^T p = F,   p >= 0 (with the cavitation complementarity),   e = mu dtheta dphi dt,

by the same active-set loop around a projected flexible PCG (Gould, Hribar & Nocedal 2001):
each preconditioned residual is projected in the V-cycle's metric onto a^T z = 0 (V a, three
V-cycles per active set; (a^T V a)^-1 a 3 x 3), the multiplier step taken off the residual.
It replaces the Newton iteration on e around `solve` (one solve per step instead of 2.8,
none of the Jacobian's three solves): over one walking cycle on 128 x 128, 5 685 CG
iterations and 1 751 active-set passes against 11 354 and 3 305 (docs/bench_gait.md).
Its active-set loop remembers, within one solve, the nodes that were freed and came out
negative again: those are freed again only by a residual above the pass's CG tolerance
(below it the sign is the CG's error, and with e moving with the set such a node otherwise
flips for ever); the others by a residual above the solve's final tolerance. `solve` and
`force_jacobian` (the Newton path, the inertial mode's stages, the mixed step) stay.

Units SI; grid frame; all per-node work in numba.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import SolverError
from ..film import FilmState
from . import kernels as K

__all__ = ["TransientFilmStep", "StepSolveError"]

#: the preconditioner carries the along-phi (PHI_COUPLING) and the theta (THETA_COUPLING)
#: neighbour influences of S K / dt besides its diagonal (False, False: the diagonal alone;
#: read when a TransientFilmStep is made)
PHI_COUPLING = True
THETA_COUPLING = True
#: the largest share of the diagonal the four neighbour influences may have in a row (they
#: are scaled down to it where K's are larger: 1.18 on square cells, 1.43 near the poles)
NEIGHBOUR_SHARE = 0.9
#: projected line Gauss-Seidel sweeps of the release prediction after an active-set pass that
#: changed the set (predict_released; 0: off). The cavitation boundary otherwise advances by
#: about one node per pass along the rows next to the rim poles, where the film carries
#: 1-100 Pa against the contact's 1e7 (one solve took 24 passes on 64 x 64); with 2 sweeps the
#: main job's first 2.4 s on 128 x 128 take 26 % fewer passes and 18 % fewer CG iterations
#: (docs/bench_gait.md, session 10)
RELEASE_SWEEPS = 2


# --------------------------------------------------------------------------- kernels
#: The 2-D kernels below index one row at a time through views (x[base:base + n_j]) with
#: loop indices that are provably non-negative: numba then drops its negative-index
#: wraparound test and LLVM vectorises the row loops (residual_into 0.55 -> 0.09 ms at
#: 129 x 129, docs/bench_gait.md, session 10). The arithmetic is that of the flat-index
#: form, operation for operation (the same results bit for bit).
@njit(cache=True, inline="always")
def _operator_row(e, w, nn, s, c, xc, xe, xw, j):
    """(A + diag(creact)) x at node j of a row (views of the row's coefficients, of x on it and
    on its two theta neighbours)."""
    return ((e[j] + w[j] + nn[j] + s[j] + c[j]) * xc[j]
            - e[j] * xe[j] - w[j] * xw[j]
            - nn[j] * xc[j + 1] - s[j] * xc[j - 1])


@njit(cache=True, inline="always")
def _zero_rim_rows(o, n_i, n_j, y):
    """y = 0 on the first and last theta rows of a level (the rim along phi)."""
    for j in range(n_j):
        y[o + j] = 0.0
        y[o + (n_i - 1) * n_j + j] = 0.0


@njit(cache=True)
def apply_operator(o, n_i, n_j, aE, aW, aN, aS, creact, x, y):
    """y = (A + diag(creact)) x on the interior nodes of a level, 0 on the rim."""
    _zero_rim_rows(o, n_i, n_j, y)
    for i in range(1, n_i - 1):
        base = o + i * n_j
        e, w, nn, s = aE[base:base + n_j], aW[base:base + n_j], aN[base:base + n_j], aS[base:base + n_j]
        c = creact[base:base + n_j]
        xc, xe, xw = x[base:base + n_j], x[base + n_j:base + 2 * n_j], x[base - n_j:base]
        yr = y[base:base + n_j]
        yr[0] = 0.0
        yr[n_j - 1] = 0.0
        for j in range(1, n_j - 1):
            yr[j] = _operator_row(e, w, nn, s, c, xc, xe, xw, j)


@njit(cache=True)
def line_factor(o, n_i, n_j, aE, aW, aN, aS, creact, cphi, fixed, use_fixed, lo, inv, up):
    """The Thomas factorisation of the lines along phi of (A + diag(creact) + cphi T) on a level
    (T: the along-phi neighbour couplings, cphi per node, the same on both sides)
    (`fixed` nodes of the finest level, use_fixed: identity rows, decoupled from their
    neighbours): per node the reciprocal pivot inv, the sub-diagonal times it lo and the
    eliminated super-diagonal up (line_gs's forward pass then needs no division). Per grid arrays of
    all levels (node offsets), written on the interior nodes."""
    for i in range(1, n_i - 1):
        base = o + i * n_j
        e, w, nn, s = aE[base:base + n_j], aW[base:base + n_j], aN[base:base + n_j], aS[base:base + n_j]
        c, cp = creact[base:base + n_j], cphi[base:base + n_j]
        fx = fixed[base:base + n_j] if use_fixed else fixed[0:0]
        lor, invr, upr = lo[base:base + n_j], inv[base:base + n_j], up[base:base + n_j]
        up_prev = 0.0
        for j in range(1, n_j - 1):
            if use_fixed and fx[j]:
                dg, l_, hi = 1.0, 0.0, 0.0
            else:
                dg = e[j] + w[j] + nn[j] + s[j] + c[j]
                l_ = cp[j] - s[j] if j > 1 else 0.0
                hi = cp[j] - nn[j] if j < n_j - 2 else 0.0
                if use_fixed:
                    if j > 1 and fx[j - 1]:
                        l_ = 0.0
                    if j < n_j - 2 and fx[j + 1]:
                        hi = 0.0
            d = 1.0 / (dg - l_ * up_prev)
            lor[j] = l_ * d
            invr[j] = d
            up_prev = hi * d
            upr[j] = up_prev


@njit(cache=True)
def line_gs(o, n_i, n_j, aE, aW, cth, x, b, fixed, use_fixed, reverse, lo, inv, up, dp):
    """One line Gauss-Seidel sweep (lines along phi, the Thomas algorithm on line_factor's
    factorisation) of (A + diag(creact) + cphi T + cth T_theta) x = b, the theta neighbours
    (A's aE, aW less the faces' cth) on the right-hand side; `fixed` nodes (finest level,
    use_fixed) stay 0."""
    for ii in range(1, n_i - 1):
        i = n_i - 1 - ii if reverse else ii
        base = o + i * n_j
        e, w, ct, ctm = aE[base:base + n_j], aW[base:base + n_j], cth[base:base + n_j], cth[base - n_j:base]
        xc, xe, xw = x[base:base + n_j], x[base + n_j:base + 2 * n_j], x[base - n_j:base]
        bb = b[base:base + n_j]
        fx = fixed[base:base + n_j] if use_fixed else fixed[0:0]
        lor, invr, upr = lo[base:base + n_j], inv[base:base + n_j], up[base:base + n_j]
        d = 0.0
        for j in range(1, n_j - 1):
            if use_fixed and fx[j]:
                rhs = 0.0
            else:
                rhs = bb[j] + (e[j] - ct[j]) * xe[j] + (w[j] - ctm[j]) * xw[j]
            d = rhs * invr[j] - lor[j] * d      # one multiply-add on the recurrence
            dp[j] = d
        xn = dp[n_j - 2]
        xc[n_j - 2] = xn
        for j in range(n_j - 3, 0, -1):
            xn = dp[j] - upr[j] * xn
            xc[j] = xn


@njit(cache=True)
def residual_into(o, n_i, n_j, aE, aW, aN, aS, creact, cphi, cth, x, b, r):
    """r = b - (A + diag(creact) + cphi T + cth T_theta) x on the interior (T: the along-phi
    neighbours; cth[idx]: the face between rows i and i + 1 at node idx of row i), 0 on the
    rim."""
    _zero_rim_rows(o, n_i, n_j, r)
    for i in range(1, n_i - 1):
        base = o + i * n_j
        e, w, nn, s = aE[base:base + n_j], aW[base:base + n_j], aN[base:base + n_j], aS[base:base + n_j]
        c, cp, ct, ctm = creact[base:base + n_j], cphi[base:base + n_j], cth[base:base + n_j], cth[base - n_j:base]
        xc, xe, xw = x[base:base + n_j], x[base + n_j:base + 2 * n_j], x[base - n_j:base]
        bb, rr = b[base:base + n_j], r[base:base + n_j]
        rr[0] = 0.0
        rr[n_j - 1] = 0.0
        for j in range(1, n_j - 1):
            ax = _operator_row(e, w, nn, s, c, xc, xe, xw, j)
            rr[j] = (bb[j] - ax - cp[j] * (xc[j + 1] + xc[j - 1])
                     - ct[j] * xe[j] - ctm[j] * xw[j])


@njit(cache=True)
def restrict_full_weighting(oF, njF, oC, niC, njC, rF, bC):
    """bC = full weighting of rF on the interior coarse nodes, 0 on the coarse rim."""
    _zero_rim_rows(oC, niC, njC, bC)
    for I in range(1, niC - 1):
        bc = bC[oC + I * njC:oC + (I + 1) * njC]
        f0 = oF + (2 * I) * njF
        rc, rm, rp = rF[f0:f0 + njF], rF[f0 - njF:f0], rF[f0 + njF:f0 + 2 * njF]
        bc[0] = 0.0
        bc[njC - 1] = 0.0
        for J in range(1, njC - 1):
            j = 2 * J
            bc[J] = (4.0 * rc[j] + 2.0 * (rc[j - 1] + rc[j + 1] + rm[j] + rp[j])
                     + rm[j - 1] + rm[j + 1] + rp[j - 1] + rp[j + 1]) / 16.0


@njit(cache=True)
def prolong_add(oC, njC, oF, niF, njF, x, fixed, use_fixed):
    """x_F += bilinear interpolation of x_C (interior fine nodes, not the fixed ones)."""
    for i in range(1, niF - 1):
        I0 = i // 2
        wi = 0.5 * (i % 2)
        c0 = oC + I0 * njC
        x0 = x[c0:c0 + njC]
        x1 = x[c0 + njC:c0 + 2 * njC] if wi > 0.0 else x0
        base = oF + i * njF
        xf = x[base:base + njF]
        fx = fixed[base:base + njF] if use_fixed else fixed[0:0]
        for j in range(1, njF - 1):
            if use_fixed and fx[j]:
                continue
            J0 = j // 2
            wj = 0.5 * (j % 2)
            val = (1.0 - wi) * (1.0 - wj) * x0[J0]
            if wj > 0.0:
                val += (1.0 - wi) * wj * x0[J0 + 1]
            if wi > 0.0:
                val += wi * (1.0 - wj) * x1[J0]
                if wj > 0.0:
                    val += wi * wj * x1[J0 + 1]
            xf[j] += val


@njit(cache=True)
def vcycle_precondition(L, ni, nj, noff, aE, aW, aN, aS, creact, cphi, cth, rin, z, b, r, fixed, nu1, nu2, ncoarse,
                        lo, inv, up, dp):
    """z = one symmetric linear V-cycle for (A_l + diag(creact_l)) on every level applied to
    the finest-level vector rin (z = 0 at the fixed nodes); lo, inv, up: line_factor's
    factorisation of every level (the finest one for this `fixed`)."""
    n0 = ni[0] * nj[0]
    for k in range(n0):
        b[k] = 0.0 if fixed[k] else rin[k]
    for l in range(L):
        o = noff[l]
        for k in range(ni[l] * nj[l]):
            z[o + k] = 0.0
    for l in range(L - 1):
        o = noff[l]
        for s in range(nu1):
            line_gs(o, ni[l], nj[l], aE, aW, cth, z, b, fixed, l == 0, False, lo, inv, up, dp)
        residual_into(o, ni[l], nj[l], aE, aW, aN, aS, creact, cphi, cth, z, b, r)
        if l == 0:
            for k in range(n0):
                if fixed[k]:
                    r[k] = 0.0
        restrict_full_weighting(o, nj[l], noff[l + 1], ni[l + 1], nj[l + 1], r, b)
    lc = L - 1
    for s in range(ncoarse):
        line_gs(noff[lc], ni[lc], nj[lc], aE, aW, cth, z, b, fixed, lc == 0, s % 2 == 1, lo, inv, up, dp)
    for l in range(L - 2, -1, -1):
        prolong_add(noff[l + 1], nj[l + 1], noff[l], ni[l], nj[l], z, fixed, l == 0)
        for s in range(nu2):
            line_gs(noff[l], ni[l], nj[l], aE, aW, cth, z, b, fixed, l == 0, True, lo, inv, up, dp)
    for k in range(n0):
        if fixed[k]:
            z[k] = 0.0


@njit(cache=True)
def combine_operator(n_i, n_j, aE, aW, aN, aS, zero, S_over_dt, w, x, y, fixed):
    """y = A x + S_over_dt * w (w = K x) at the free interior nodes of the finest level,
    0 at the rim and the fixed nodes (`zero`: a zero reaction term for apply_operator)."""
    apply_operator(0, n_i, n_j, aE, aW, aN, aS, zero, x, y)
    for k in range(n_i * n_j):
        y[k] = 0.0 if fixed[k] else y[k] + S_over_dt[k] * w[k]


@njit(cache=True)
def step_rhs(h_prev, e_r, ex, ey, ez, c, S_over_dt, f0, out):
    """b(e) = f0 - S (c - e . e_r - h_ref) / dt at the finest nodes (S_over_dt is 0 on the rim,
    f0 too)."""
    for k in range(out.shape[0]):
        out[k] = f0[k] + S_over_dt[k] * (h_prev[k] + ex * e_r[k, 0] + ey * e_r[k, 1] + ez * e_r[k, 2] - c)


@njit(cache=True)
def free_interior(n_i, n_j, x, fixed):
    """x = 0 at the rim and the fixed nodes (in place)."""
    for i in range(n_i):
        for j in range(n_j):
            idx = i * n_j + j
            if i == 0 or j == 0 or i == n_i - 1 or j == n_j - 1 or fixed[idx]:
                x[idx] = 0.0


@njit(cache=True)
def cg_update(al, pv, q, kpv, x, r, kx, fixed):
    """x += al pv, r -= al q, kx += al kpv (one CG step, in place; kx = K x carried along
    with x, kpv = K pv); returns |r|^2 over the free nodes."""
    rr = 0.0
    for k in range(x.shape[0]):
        x[k] += al * pv[k]
        r[k] -= al * q[k]
        kx[k] += al * kpv[k]
        if not fixed[k]:
            rr += r[k] * r[k]
    return rr


@njit(cache=True)
def dot2_masked(n, r, z, zold, fixed):
    """(r . z, r . zold) over the free nodes."""
    s1 = 0.0
    s2 = 0.0
    for k in range(n):
        if not fixed[k]:
            s1 += r[k] * z[k]
            s2 += r[k] * zold[k]
    return s1, s2


@njit(cache=True)
def cg_direction(beta, z, pv):
    """pv = z + beta pv (in place)."""
    for k in range(pv.shape[0]):
        pv[k] = z[k] + beta * pv[k]


@njit(cache=True)
def weighted_norm(w, a):
    """|w a| (2-norm of the elementwise product)."""
    t = 0.0
    for k in range(a.shape[0]):
        t += (w[k] * a[k]) ** 2
    return math.sqrt(t)


@njit(cache=True)
def dot_masked(n, a, b, fixed):
    s = 0.0
    for k in range(n):
        if not fixed[k]:
            s += a[k] * b[k]
    return s


@njit(cache=True)
def active_set_update(n_i, n_j, x, r, fixed):
    """Primal-dual active-set step of the complementarity problem p >= 0, r = b - M p <= 0
    where p = 0: a free node that came out negative is fixed at 0, a fixed node whose
    residual would push it positive is freed. Returns the number of changes."""
    changes = 0
    for i in range(1, n_i - 1):
        for j in range(1, n_j - 1):
            idx = i * n_j + j
            if fixed[idx]:
                if r[idx] > 0.0:
                    fixed[idx] = False
                    changes += 1
            elif x[idx] < 0.0:
                fixed[idx] = True
                x[idx] = 0.0
                changes += 1
    return changes


@njit(cache=True)
def constraint_columns(n_i, n_j, fw, fixed, aT):
    """aT[k] = fw[:, k] (the pressure-force weights, m^2) at the free interior nodes, 0 at the
    rim and the fixed nodes: the balanced step's constraint a^T p = F."""
    for i in range(n_i):
        for j in range(n_j):
            idx = i * n_j + j
            free = not (i == 0 or j == 0 or i == n_i - 1 or j == n_j - 1 or fixed[idx])
            for k in range(3):
                aT[k, idx] = fw[idx, k] if free else 0.0


@njit(cache=True)
def columns_dot(aT, x, out):
    """out = a^T x (3,)."""
    for k in range(3):
        out[k] = 0.0
    for m in range(x.shape[0]):
        out[0] += aT[0, m] * x[m]
        out[1] += aT[1, m] * x[m]
        out[2] += aT[2, m] * x[m]


@njit(cache=True)
def add_columns(YT, u, x):
    """x += Y u (Y = YT.T, n x 3), in place."""
    for m in range(x.shape[0]):
        x[m] += YT[0, m] * u[0] + YT[1, m] * u[1] + YT[2, m] * u[2]


@njit(cache=True)
def project_balance(aT, YT, Ginv, r, z, fixed, mu, t):
    """The balanced CG's projection in the preconditioner's metric (z = V r on entry): u =
    (a^T V a)^-1 a^T z, then z -= V a u, r -= a u, mu += u (so that z = V r again and
    a^T z = 0: the direction stays on the force constraint); returns |r|^2 over the free nodes."""
    columns_dot(aT, z, t)
    u0 = Ginv[0, 0] * t[0] + Ginv[0, 1] * t[1] + Ginv[0, 2] * t[2]
    u1 = Ginv[1, 0] * t[0] + Ginv[1, 1] * t[1] + Ginv[1, 2] * t[2]
    u2 = Ginv[2, 0] * t[0] + Ginv[2, 1] * t[1] + Ginv[2, 2] * t[2]
    mu[0] += u0
    mu[1] += u1
    mu[2] += u2
    rr = 0.0
    for m in range(r.shape[0]):
        z[m] -= YT[0, m] * u0 + YT[1, m] * u1 + YT[2, m] * u2
        r[m] -= aT[0, m] * u0 + aT[1, m] * u1 + aT[2, m] * u2
        if not fixed[m]:
            rr += r[m] * r[m]
    return rr


@njit(cache=True)
def active_set_update_sticky(n_i, n_j, x, r, fixed, released, flipped, release_above, flipped_above):
    """active_set_update with a memory over one solve: a node freed (released) that comes out
    negative again is marked flipped, and a flipped node is freed again only by a residual
    above flipped_above (the others: above release_above). Returns (changes, of which
    fixed)."""
    changes = 0
    fixed_now = 0
    for i in range(1, n_i - 1):
        for j in range(1, n_j - 1):
            idx = i * n_j + j
            if fixed[idx]:
                if r[idx] > (flipped_above if flipped[idx] else release_above):
                    fixed[idx] = False
                    released[idx] = True
                    changes += 1
            elif x[idx] < 0.0:
                fixed[idx] = True
                x[idx] = 0.0
                if released[idx]:
                    flipped[idx] = True
                changes += 1
                fixed_now += 1
    return changes, fixed_now


@njit(cache=True)
def predict_released(n_i, n_j, aE, aW, aN, aS, creact, cphi, cth, p, r, fixed, flipped, released, release_above,
                     sweeps, delta, act, rhs, cc, dd):
    """The fixed nodes the next active-set pass should free as well: `sweeps` projected line
    Gauss-Seidel sweeps (lines along phi, alternating direction) of the preconditioner's local
    operator (A + diag(creact) + cphi T + cth T_theta, the V-cycle's finest level) on the
    correction delta of the pass's pressure p (Pa), (A + K5) delta = r (r = b - M p, the
    pass's full residual), with p + delta >= 0. Each line is solved as a 1-D complementarity
    problem (primal-dual active set from the current fixed set: a line node is held at p +
    delta = 0 until its residual exceeds release_above). The fixed, not flipped, interior
    nodes where p + delta > 0 are freed in place and marked released, as
    active_set_update_sticky frees a node (a prediction only: the pass that follows checks
    every node against the exact residual). Returns their number. delta (n0,), act, rhs, cc,
    dd (n_j,) workspace."""
    for k in range(n_i * n_j):
        delta[k] = 0.0
    for sw in range(sweeps):
        for ii in range(1, n_i - 1):
            i = ii if sw % 2 == 0 else n_i - 1 - ii
            base = i * n_j
            e, w, nn, s = aE[base:base + n_j], aW[base:base + n_j], aN[base:base + n_j], aS[base:base + n_j]
            c, cp, ct, ctm = creact[base:base + n_j], cphi[base:base + n_j], cth[base:base + n_j], cth[base - n_j:base]
            pr, rr, fx = p[base:base + n_j], r[base:base + n_j], fixed[base:base + n_j]
            dl, de, dw = delta[base:base + n_j], delta[base + n_j:base + 2 * n_j], delta[base - n_j:base]
            for j in range(1, n_j - 1):
                rhs[j] = rr[j] + (e[j] - ct[j]) * de[j] + (w[j] - ctm[j]) * dw[j]
                act[j] = fx[j] if sw == 0 else pr[j] + dl[j] <= 0.0
            for it in range(n_j):
                # Thomas on the line, the held nodes at delta = -p (identity rows)
                cprev = 0.0
                dprev = 0.0
                for j in range(1, n_j - 1):
                    if act[j]:
                        cc[j] = 0.0
                        dd[j] = -pr[j]
                        cprev = 0.0
                        dprev = dd[j]
                        continue
                    lo = cp[j] - s[j] if j > 1 else 0.0
                    hi = cp[j] - nn[j] if j < n_j - 2 else 0.0
                    q = rhs[j]
                    if j > 1 and act[j - 1]:
                        q += lo * pr[j - 1]
                        lo = 0.0
                    if j < n_j - 2 and act[j + 1]:
                        q += hi * pr[j + 1]
                        hi = 0.0
                    den = e[j] + w[j] + nn[j] + s[j] + c[j] - lo * cprev
                    cc[j] = hi / den
                    dd[j] = (q - lo * dprev) / den
                    cprev = cc[j]
                    dprev = dd[j]
                x = 0.0
                for j in range(n_j - 2, 0, -1):
                    x = dd[j] - cc[j] * x
                    dl[j] = x
                changed = False
                for j in range(1, n_j - 1):
                    if not act[j]:
                        if pr[j] + dl[j] < 0.0:
                            act[j] = True
                            changed = True
                    elif not (fx[j] and flipped[base + j]):
                        res = rhs[j] - (e[j] + w[j] + nn[j] + s[j] + c[j]) * dl[j]
                        if j > 1:
                            res -= (cp[j] - s[j]) * dl[j - 1]
                        if j < n_j - 2:
                            res -= (cp[j] - nn[j]) * dl[j + 1]
                        if res > release_above:
                            act[j] = False
                            changed = True
                if not changed:
                    break
    count = 0
    for i in range(1, n_i - 1):
        base = i * n_j
        for j in range(1, n_j - 1):
            k = base + j
            if fixed[k] and not flipped[k] and p[k] + delta[k] > 0.0:
                fixed[k] = False
                released[k] = True
                count += 1
    return count


@njit(cache=True)
def signed_pressure(n_i, n_j, aE, aW, aN, aS, creact, p, r, fixed, out):
    """out = p at the free nodes, r / M_kk at the fixed ones (Pa; r = b - M p <= 0 there: the
    pressure the node would take, freed alone, negative), 0 on the rim: a field that is
    continuous across the cavitation boundary and crosses zero on it."""
    for i in range(n_i):
        for j in range(n_j):
            idx = i * n_j + j
            if i == 0 or j == 0 or i == n_i - 1 or j == n_j - 1:
                out[idx] = 0.0
            elif fixed[idx]:
                out[idx] = r[idx] / (aE[idx] + aW[idx] + aN[idx] + aS[idx] + creact[idx])
            else:
                out[idx] = p[idx]


class StepSolveError(SolverError):
    """The implicit film step did not converge (the integrator rejects the step)."""


class TransientFilmStep:
    """The backward-Euler elastic film step on one FilmSolver workspace (its grid, film
    field, velocity model, coefficient arrays and deformation operator).

    prepare(e_n, v_n, omega, p_n, dt): the step's matrix from the accepted state n (film
    h_n = c - e_n . e_r + K p_n, coefficients and wedge on h_n, surface velocities at the
    step's end). solve(e, p): the pressure p_{n+1} (Pa, finest nodes, in place) at the head
    position e (m) of the step's end. The head position of the force balance is found by
    the caller (hipmj.dynamics.massless) with `force_jacobian` and `pressure_force`.
    """

    def __init__(self, solver, nu1: int = 1, nu2: int = 1, coarse_sweeps: int = 2,
                 cg_tol: float = 1e-7, max_cg: int = 400, max_active_set: int = 40, set_tol: float = 1e-3):
        self.s = solver
        self.op = solver.deformation
        g = solver.grid
        self.g = g
        ntot = int(g.node_offset[-1])
        ni, nj = int(g.ni[0]), int(g.nj[0])
        self.ni, self.nj, self.n0 = ni, nj, ni * nj
        n0 = self.n0
        self.nu1, self.nu2, self.coarse_sweeps = nu1, nu2, coarse_sweeps
        self.cg_tol, self.max_cg, self.max_active_set = cg_tol, max_cg, max_active_set
        #: relative CG tolerance of the active-set iterations before the set settles (solve)
        self.set_tol = float(set_tol)
        self.creact = np.zeros(ntot)
        self._z, self._b, self._r = np.zeros(ntot), np.zeros(ntot), np.zeros(ntot)
        m = int(max(g.nj.max(), g.ni.max()))
        self._dp = np.zeros(m)
        # the preconditioner's line factorisations, all levels (line_factor): the coarse
        # ones per step (prepare), the finest one per active set (cg)
        self._lo, self._inv, self._up = np.zeros(ntot), np.ones(ntot), np.zeros(ntot)
        self.fixed = np.zeros(n0, np.bool_)
        self._fixed_work = np.zeros(n0, np.bool_)
        self._rv, self._zv, self._zold, self._pv, self._q, self._w = (np.zeros(n0) for _ in range(6))
        #: the CG vectors (r, z, z_old, p, q) of `cg`, sized as its unknowns
        self.cg_work = (self._rv, self._zv, self._zold, self._pv, self._q)
        self._res = np.zeros(n0)
        self._kx = np.zeros(n0)      # K x of cg's iterate x (m)
        self._zero = np.zeros(n0)
        Rc = solver.geometry.Rc_m
        st, ct = g.sin_theta[:ni], g.cos_theta[:ni]
        sp, cph = g.sin_phi[:nj], g.cos_phi[:nj]
        #: S = Rc^2 sin(theta) at the finest nodes (the squeeze term's row scaling), m^2
        self.S_m2 = np.repeat(Rc * Rc * st, nj)
        #: e_r at the finest nodes, grid frame, (n0, 3)
        self.e_r = np.stack([np.outer(st, cph), np.outer(st, sp), np.outer(ct, np.ones(nj))], -1).reshape(n0, 3)
        wi = np.where((np.arange(ni) == 0) | (np.arange(ni) == ni - 1), 0.5, 1.0)
        wj = np.where((np.arange(nj) == 0) | (np.arange(nj) == nj - 1), 0.5, 1.0)
        area = Rc * Rc * float(g.dtheta[0] * g.dphi[0]) * np.outer(wi * st, wj).ravel()
        #: pressure force on the head F = force_weights.T @ p (N; kernels.film_integrals' trapezoid, Eq. 16)
        self.force_weights = -area[:, None] * self.e_r
        self.interior = np.zeros((ni, nj), bool)
        self.interior[1:-1, 1:-1] = True
        self.interior = self.interior.ravel()
        self.S_over_dt = np.zeros(n0)
        self._S_interior = self.S_m2 * self.interior
        # S_l diag(K_l) per level (m^3/Pa, 0 on the rims): the preconditioner's reaction
        # term times dt, fixed for the grid
        self._SK_diag = np.zeros(ntot)
        # and S_l K_l(k, k +- 1) (the along-phi neighbour influences, the same on both sides):
        # the preconditioner's tridiagonal part of S K / dt on its lines (PHI_COUPLING)
        self._SK_phi = np.zeros(ntot)
        self.cphi = np.zeros(ntot)
        # S_l K_l between theta neighbours, per node the face to row i + 1 (the preconditioner's
        # line sweeps carry it with the theta neighbours on their right-hand side)
        self._SK_theta = np.zeros(ntot)
        self.cth = np.zeros(ntot)
        for l in range(g.levels):
            o, li, lj = int(g.node_offset[l]), int(g.ni[l]), int(g.nj[l])
            ot = int(g.theta_offset[l])
            c = (np.repeat(Rc * Rc * g.sin_theta[ot:ot + li], lj) * self.op.diagonal(l)).reshape(li, lj)
            c[0, :] = c[-1, :] = c[:, 0] = c[:, -1] = 0.0
            self._SK_diag[o:o + li * lj] = c.ravel()
            if PHI_COUPLING or THETA_COUPLING:
                Srow = np.repeat(Rc * Rc * g.sin_theta[ot:ot + li], lj).reshape(li, lj)
                cp = Srow * self.op.coupling(l).reshape(li, lj) * float(PHI_COUPLING)
                cp[0, :] = cp[-1, :] = cp[:, 0] = cp[:, -1] = 0.0
                # across the face between rows i and i + 1 (both interior): the mean of
                # S_i K(i <- i+1) and S_{i+1} K(i+1 <- i) (equal up to the cells' quadrature)
                nxt, prv = (a.reshape(li, lj) * float(THETA_COUPLING) for a in self.op.theta_coupling(l))
                ct = np.zeros((li, lj))
                ct[:-1] = 0.5 * (Srow[:-1] * prv[1:] + Srow[1:] * nxt[:-1])
                ct[0, :] = ct[-2:, :] = ct[:, 0] = ct[:, -1] = 0.0
                # K's neighbours add up to more than its diagonal (1.18 of it on square cells):
                # scaled so that each row's four stay below NEIGHBOUR_SHARE of the diagonal,
                # the preconditioner's S K5 / dt then diagonally dominant (positive definite)
                dd = self._SK_diag[o:o + li * lj].reshape(li, lj)
                off = 2.0 * cp + ct
                off[1:] += ct[:-1]
                f = np.minimum(1.0, NEIGHBOUR_SHARE * dd / np.where(off > 0.0, off, 1.0))
                cp *= f
                ct[:-1] *= np.minimum(f[:-1], f[1:])
                self._SK_phi[o:o + li * lj] = cp.ravel()
                self._SK_theta[o:o + li * lj] = ct.ravel()
        # the balanced solve (solve_balanced): the constraint columns a (the force weights on
        # the free nodes), V a, (a^T V a)^-1, the multiplier mu (N / m^2 per Pa... : b - M p = a mu)
        self._aT, self._YT = np.zeros((3, n0)), np.zeros((3, n0))
        self._Ginv = np.zeros((3, 3))
        self.balance_mu = np.zeros(3)
        self._t3 = np.zeros(3)
        self._col = np.zeros(n0)
        self._res_e = np.zeros(n0)
        self._e_per_mu = 0.0
        self._released, self._flipped = np.zeros(n0, np.bool_), np.zeros(n0, np.bool_)
        # predict_released's workspace
        self._delta = np.zeros(n0)
        self._line_work = (np.zeros(nj, np.bool_), np.zeros(nj), np.zeros(nj), np.zeros(nj))
        #: nodes freed by the release prediction (counter)
        self.predicted_releases = 0
        self.h_prev = np.zeros(n0)    # h_n at the finest nodes (m)
        self.f0 = np.zeros(n0)        # -wedge on h_n
        self.f_scale = 1.0
        self.dt = None
        self.cg_iterations = 0        # counters (benchmarks, the run summary)
        self.active_set_iterations = 0
        self.solves = 0

    # ------------------------------------------------------------------ the matrix
    def prepare(self, e_n, v_n, omega, p_n, dt, load_n=None):
        """Coefficients of the step from the accepted state n (p_n, Pa, finest nodes; load_n:
        the pressure the surfaces deform under, Pa, default p_n: the mixed step's p_n + p_a,n)."""
        s, g, op = self.s, self.g, self.op
        n0 = self.n0
        self.dt = float(dt)
        # b(e) = b(0) + S e . e_r / dt = b(0) - a e / (dtheta dphi dt) at the interior nodes
        # (a = force_weights = -Rc^2 sin(theta) dtheta dphi e_r there): e = mu dtheta dphi dt
        self._e_per_mu = float(g.dtheta[0] * g.dphi[0]) * self.dt
        s.p[:n0] = p_n if load_n is None else load_n
        fl = s.film
        for l in range(g.levels):
            o, m = int(g.node_offset[l]), int(g.ni[l] * g.nj[l])
            if l > 0:
                K.inject(int(g.node_offset[l - 1]), int(g.nj[l - 1]), o, int(g.ni[l]), int(g.nj[l]), s.p)
            op.apply(l, s.p[o:o + m], fl.w[o:o + m])
        if load_n is not None:      # the assembly's pressure (mu(p)) is the fluid's
            s.p[:n0] = p_n
            K.inject_levels(g.levels, g.ni, g.nj, g.node_offset, s.p)
        s.set_state(e_n, v_n, omega)
        s.fill_film_and_velocities()
        K.assemble_levels(g.levels, g.ni, g.nj, g.node_offset, g.theta_offset, g.sin_theta, g.sin_theta_half,
                          g.dtheta, g.dphi, s.geometry.Rc_m, s.fluid.mu_Pas, False, s.ut_face, s.up_face,
                          fl.h_theta, fl.h_phi, fl.dhdt, s.aE, s.aW, s.aN, s.aS, s.f0, s.film_floor_m, s.p, s.mods)
        np.multiply(self._SK_diag, 1.0 / dt, out=self.creact)
        np.multiply(self._SK_phi, 1.0 / dt, out=self.cphi)
        np.multiply(self._SK_theta, 1.0 / dt, out=self.cth)
        for l in range(1, g.levels):
            line_factor(int(g.node_offset[l]), int(g.ni[l]), int(g.nj[l]), s.aE, s.aW, s.aN, s.aS, self.creact,
                        self.cphi, self.fixed, False, self._lo, self._inv, self._up)
        np.copyto(self.h_prev, fl.h_node[:n0])
        np.copyto(self.f0, s.f0[:n0])
        np.multiply(self._S_interior, 1.0 / dt, out=self.S_over_dt)
        self.f_scale = max(math.sqrt(float(self.f0 @ self.f0)), weighted_norm(self.S_over_dt, self.h_prev) * 1e-6)

    def rhs(self, e, out):
        """b(e) = f0 - S (c - e . e_r - h_n) / dt at the finest nodes."""
        step_rhs(self.h_prev, self.e_r, float(e[0]), float(e[1]), float(e[2]), self.s.geometry.c_m,
                 self.S_over_dt, self.f0, out)
        return out

    def matvec(self, x, y, fixed):
        self.op.apply(0, x, self._w)
        combine_operator(self.ni, self.nj, self.s.aE, self.s.aW, self.s.aN, self.s.aS, self._zero, self.S_over_dt,
                         self._w, x, y, fixed)

    def precondition(self, r, z):
        self.vcycle(r, z, self._fixed_cur, self.creact)

    def vcycle(self, r, z, fixed, reaction):
        """z = one linear V-cycle of A_l + diag(reaction_l) + the neighbour influences cphi,
        cth of S K / dt (every level, flat like creact)
        applied to the finest-level r, z = 0 at the `fixed` nodes (finest level, n0 each)."""
        g = self.g
        s = self.s
        vcycle_precondition(g.levels, g.ni, g.nj, g.node_offset, s.aE, s.aW, s.aN, s.aS, reaction, self.cphi, self.cth, r,
                            self._z, self._b, self._r, fixed, self.nu1, self.nu2, self.coarse_sweeps,
                            self._lo, self._inv, self._up, self._dp)
        z[:] = self._z[:self.n0]

    @property
    def cg_fixed(self):
        """The fixed mask of the CG solve in progress (for a preconditioner)."""
        return self._fixed_cur

    def free_nodes(self, x, fixed):
        """x = 0 where not an unknown (the rim and the fixed nodes), in place."""
        free_interior(self.ni, self.nj, x, fixed)

    def factor_finest(self, fixed, reaction):
        """The finest level's line factorisation of the preconditioner for this fixed mask and
        reaction term (the coarse levels' are made once per step in prepare)."""
        s = self.s
        line_factor(0, self.ni, self.nj, s.aE, s.aW, s.aN, s.aS, reaction, self.cphi, fixed, True, self._lo,
                    self._inv, self._up)

    # the hooks of `cg` (the mixed step, hipmj.reynolds.transient_mixed, has block unknowns)
    def begin_cg(self, fixed):
        """Before a CG solve on this fixed mask."""
        self.factor_finest(fixed, self.creact)

    def start_residual(self, x, q, fixed):
        """q = M x at the start of CG, K x kept (kx) to be carried along with x."""
        s = self.s
        self.op.apply(0, x, self._kx)
        combine_operator(self.ni, self.nj, s.aE, s.aW, s.aN, s.aS, self._zero, self.S_over_dt, self._kx, x, q,
                         fixed)

    def restart_residual(self, x, q, fixed):
        """q = M x with the K x carried out of the last CG solve (x and the fixed set unchanged
        since: solve's second pass on a set that held, which also keeps begin_cg's factorisation)."""
        s = self.s
        combine_operator(self.ni, self.nj, s.aE, s.aW, s.aN, s.aS, self._zero, self.S_over_dt, self._kx, x, q,
                         fixed)

    def update_iterate(self, al, pv, q, x, r, fixed):
        """x += al pv, r -= al q, K x += al K pv (matvec left K pv in w); returns |r|^2 (free nodes)."""
        return cg_update(al, pv, q, self._w, x, r, self._kx, fixed)

    # ------------------------------------------------------------------ the solves
    def cg(self, b, x, fixed, target, restart=False):
        """Flexible preconditioned CG for M x = b on the free interior nodes (x = 0 at the
        fixed ones), from the given x, to the residual 2-norm `target`; returns the iterations.
        restart: x and `fixed` are those the last cg left (restart_residual: no apply, no
        refactorisation)."""
        self._fixed_cur = fixed
        r, q = self.cg_work[0], self.cg_work[4]
        if restart:
            self.restart_residual(x, q, fixed)
        else:
            self.begin_cg(fixed)
            self.free_nodes(x, fixed)
            self.start_residual(x, q, fixed)
        np.subtract(b, q, out=r)
        self.free_nodes(r, fixed)
        return self._iterate(x, fixed, target, False)

    def _iterate(self, x, fixed, target, balanced):
        """The flexible PCG iterations of `cg` and `cg_balanced` from the residual in
        cg_work's r; balanced: every preconditioned residual projected onto the force
        constraint (project_balance, which also takes the multiplier step off r), the
        convergence checked after it. Returns the iterations."""
        n0 = x.shape[0]          # the unknowns (the mixed step's are blocks, transient_mixed)
        r, z, zold, pv, q = self.cg_work
        aT, YT, Ginv, mu, t3 = self._aT, self._YT, self._Ginv, self.balance_mu, self._t3
        if balanced:
            self.precondition(r, z)
            rr = project_balance(aT, YT, Ginv, r, z, fixed, mu, t3)
        else:
            rr = dot_masked(n0, r, r, fixed)
        if math.sqrt(rr) <= target:
            return 0
        if not balanced:
            self.precondition(r, z)
        pv[:] = z
        rz = dot_masked(n0, r, z, fixed)
        for it in range(1, self.max_cg + 1):
            self.matvec(pv, q, fixed)
            al = rz / dot_masked(n0, pv, q, fixed)
            rr = self.update_iterate(al, pv, q, x, r, fixed)
            z, zold = zold, z
            if balanced:
                self.precondition(r, z)
                rr = project_balance(aT, YT, Ginv, r, z, fixed, mu, t3)
            if math.sqrt(rr) <= target:
                self.cg_iterations += it
                return it
            if not balanced:
                self.precondition(r, z)
            rz_new, rzold = dot2_masked(n0, r, z, zold, fixed)
            beta = (rz_new - rzold) / rz   # Polak-Ribiere: flexible
            rz = rz_new
            cg_direction(beta, z, pv)
        self.cg_iterations += self.max_cg
        raise StepSolveError(f"conjugate gradients did not reach the residual {target:.3e} in {self.max_cg} "
                             f"iterations (residual {math.sqrt(rr):.3e})")

    def full_residual(self, b, p):
        """r = b - M p at all interior nodes (0 on the rim, where b and M p are 0), with the
        K p that the last CG carried along (no apply); r is cg_work's q."""
        s = self.s
        combine_operator(self.ni, self.nj, s.aE, s.aW, s.aN, s.aS, self._zero, self.S_over_dt, self._kx, p,
                         self._q, self._fixed_work)
        np.subtract(b, self._q, out=self._q)
        return self._q

    def _next_pass_tolerance(self, held, cur, tol):
        """The inexact active set of `solve` and `solve_balanced`: the passes run CG to the
        looser set_tol until the set holds, then to tol, and the set is checked again.
        Returns the next pass's relative CG tolerance, or None when the set held at tol (the
        solve is done; counted in `solves`)."""
        if not held:
            return cur
        if cur <= tol:
            self.solves += 1
            return None
        return tol

    def solve(self, e, p, tol: float | None = None):
        """The complementarity problem at head position e (m): p (Pa, finest nodes, warm
        start in, solution out, 0 at the rim and where cavitated), to the relative residual
        `tol` (default cg_tol). Returns the CG iterations."""
        tol = self.cg_tol if tol is None else tol
        b = self.rhs(e, self._res)
        fixed = self.fixed
        np.logical_and(p <= 0.0, self.interior, out=fixed)
        its = 0
        # inexact active set: the sets on the way are found with CG to the looser
        # set_tol; once the set holds there, CG to tol and the set checked again
        cur = max(tol, self.set_tol)
        held = False
        for k in range(self.max_active_set):
            its += self.cg(b, p, fixed, cur * self.f_scale, restart=held)
            r = self.full_residual(b, p)
            self.active_set_iterations += 1
            held = active_set_update(self.ni, self.nj, p, r, fixed) == 0
            cur = self._next_pass_tolerance(held, cur, tol)
            if cur is None:
                return its
        raise StepSolveError(f"the cavitated set did not settle in {self.max_active_set} active-set iterations")

    # ------------------------------------------------------------------ the balanced solve
    #: solve_balanced works on this step's unknowns (the mixed step's block unknowns do not)
    BALANCED = True

    def begin_balanced(self, fixed):
        """Before a balanced CG solve on this fixed mask: the finest factorisation (begin_cg),
        the constraint columns a on the free nodes, V a (three V-cycles) and (a^T V a)^-1
        (measured over a cycle at 64 x 64: V a kept from an earlier set of the solve costs 2.3x the
        CG iterations, the Euclidean projection (a alone) 1.9x over 0.4 s at 128 x 128)."""
        self.begin_cg(fixed)
        self._fixed_cur = fixed
        constraint_columns(self.ni, self.nj, self.force_weights, fixed, self._aT)
        for k in range(3):
            self._col[:] = self._aT[k]
            self.precondition(self._col, self._YT[k])
        G = self._aT @ self._YT.T     # not symmetrised: a^T (z - V a G^-1 a^T z) = 0 exactly for any V
        d = np.sqrt(np.abs(np.diag(G)))
        if not np.all(d > 0.0) or np.linalg.cond(G / np.outer(d, d)) > 1e12:
            raise StepSolveError("the force constraint of the balanced step is singular on this cavitated set "
                                 "(too few free nodes to carry the load)")
        self._Ginv[:] = np.linalg.inv(G)

    def cg_balanced(self, b0, x, fixed, force, target, restart=False, kept=False):
        """Projected flexible PCG for the step with the force balance as a constraint: M x =
        b0 - a mu on the free interior nodes with a^T x = force (a: the force weights there;
        mu: the multiplier, in balance_mu), from the given x, to the residual 2-norm `target`
        of b0 - a mu - M x; returns the iterations. Each preconditioned residual is projected in
        the V-cycle's metric onto a^T z = 0 (Gould, Hribar & Nocedal 2001, with their residual
        update: the projection's multiplier step comes off r), so every direction keeps the
        force; x is first moved onto it along V a. restart: x, `fixed` and `force` are those the
        last cg_balanced left (no apply, no refactorisation). kept: x and `force` are, the set
        only freed nodes (x = 0 there): the new factorisation and V a, but K x carried (no
        apply) and x already on the constraint."""
        self._fixed_cur = fixed
        r, q = self.cg_work[0], self.cg_work[4]
        if restart:
            self.restart_residual(x, q, fixed)
        elif kept:
            self.begin_balanced(fixed)
            self.restart_residual(x, q, fixed)
        else:
            self.begin_balanced(fixed)
            self.free_nodes(x, fixed)
            columns_dot(self._aT, x, self._t3)
            add_columns(self._YT, self._Ginv @ (force - self._t3), x)
            self.free_nodes(x, fixed)
            self.start_residual(x, q, fixed)
        np.subtract(b0, q, out=r)
        self.free_nodes(r, fixed)
        self.balance_mu[:] = 0.0
        return self._iterate(x, fixed, target, True)

    def signed_field(self, p, out):
        """After a solve: the pressure p (Pa) at the free nodes and r / M_kk (Pa, <= 0) at the
        cavitated ones (signed_pressure); extrapolated in time it predicts the next step's
        cavitated set (solve_balanced's `predicted`)."""
        s = self.s
        signed_pressure(self.ni, self.nj, s.aE, s.aW, s.aN, s.aS, self.creact, p, self._q, self.fixed, out)
        return out

    def _release_predicted(self, p, r, fixed, release_above):
        """Frees, in place, the fixed nodes predict_released expects to carry pressure after
        the pass's changes (marked released, like the nodes the residual freed); returns
        their number."""
        s = self.s
        act, rhs, cc, dd = self._line_work
        n = predict_released(self.ni, self.nj, s.aE, s.aW, s.aN, s.aS, self.creact, self.cphi, self.cth, p, r, fixed,
                             self._flipped, self._released, release_above, RELEASE_SWEEPS, self._delta, act, rhs, cc,
                             dd)
        self.predicted_releases += n
        return n

    def solve_balanced(self, force, p, tol: float | None = None, predicted=None):
        """The pressure and the head position of the step together: the complementarity
        problem with the pressure force fixed, force_weights.T p = force (N, grid frame; the
        caller's -(friction + load)). p (Pa, finest nodes): warm start in, solution out.
        Returns the head position e (m, grid frame) of the step's end. The head position is
        the constraint's multiplier (b(e) = b(0) - a e / (dtheta dphi dt)), so one projected
        CG per active set replaces the Newton iteration on e around `solve` (its three
        Jacobian solves and its 2.8 solves per step)."""
        tol = self.cg_tol if tol is None else tol
        force = np.asarray(force, float)
        b0 = self.rhs(np.zeros(3), self._res)
        fixed = self.fixed
        if predicted is None:
            np.logical_and(p <= 0.0, self.interior, out=fixed)
        else:
            np.logical_and(predicted <= 0.0, self.interior, out=fixed)
            np.putmask(p, fixed, 0.0)
        cur = max(tol, self.set_tol)
        held = False
        self._released[:] = False
        self._flipped[:] = False
        kept = False
        for k in range(self.max_active_set):
            target = cur * self.f_scale
            self.cg_balanced(b0, p, fixed, force, target, restart=held, kept=kept)
            e = self.balance_mu * self._e_per_mu
            r = self.full_residual(self.rhs(e, self._res_e), p)
            self.active_set_iterations += 1
            # a fixed node is freed by a residual above the solve's final tolerance; one that
            # was freed and came out negative again only by a residual above the pass's CG
            # tolerance: below it the sign is the CG's error, and with e moving with the set
            # such a node otherwise flips between the two states (measured: 3 of 72 steps on
            # 64 x 64 never settled with no threshold; with the pass's tolerance for every
            # node the loose passes left 20-40 nodes of the settled set to the tight ones)
            changes, fixed_now = active_set_update_sticky(self.ni, self.nj, p, r, fixed, self._released,
                                                          self._flipped, tol * self.f_scale, target)
            if changes and RELEASE_SWEEPS:
                changes += self._release_predicted(p, r, fixed, tol * self.f_scale)
            held = changes == 0
            kept = fixed_now == 0       # only freed nodes: p (and K p) unchanged
            cur = self._next_pass_tolerance(held, cur, tol)
            if cur is None:
                return e
        raise StepSolveError(f"the cavitated set did not settle in {self.max_active_set} active-set iterations")

    def force_jacobian(self, fixed=None):
        """dF/de (N/m, 3 x 3) of the pressure force at the current active set (three linear
        solves: p is affine in e while the set does not change)."""
        fixed = self.fixed if fixed is None else fixed
        J = np.empty((3, 3))
        x = np.zeros(self.n0)
        for k in range(3):
            bk = self.S_over_dt * self.e_r[:, k]
            x[:] = 0.0
            self.cg(bk, x, fixed, 1e-8 * float(np.linalg.norm(bk)))
            J[:, k] = self.force_weights.T @ x
        return J

    def pressure_force(self, p):
        """Pressure force on the head (N, grid frame) of the finest-level field p (Eq. 16)."""
        return self.force_weights.T @ p

    def film_result(self, e, v, omega, p, load=None):
        """The FilmResult of the finest-level pressure p (Pa) at the state (e m, v m/s, omega
        rad/s; grid frame): the workspace's pressure set to p, the film refilled with w = K load
        (load: the pressure the surfaces deform under, Pa, default p; the mixed step's p + p_a),
        the velocity model's surface velocities, the film integrals (forces, friction, hmin,
        FilmRupture where the film reaches the floor without a contact model). Shared by the
        dynamics modes that step the film with this class (hipmj.dynamics.massless_ehl,
        hipmj.dynamics.inertial_ehl); the result's arrays are views of the workspace."""
        s = self.s
        n0 = self.n0
        s.p[:n0] = p
        s.set_state(e, v, omega)
        self.op.apply(0, s.p[:n0] if load is None else load, s.film.w[:n0])
        s.fill_film_and_velocities()
        return s.result_of_fields(FilmState(e, v, omega), 0, 0.0, 0.0, s.elastic_floor_m, 0.0, "implicit-step")
