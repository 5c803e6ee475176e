"""Every numba kernel of the Reynolds solver, in one place.

Discretisation (physics notes, point 1: the conservative form of Eq. 3). Multiplying the
spherical Reynolds equation by Rc^2 sin(theta) gives

    d/dt( sin t G dp/dt ) + (1/sin t) d/dp( G dp/dp )
        = (Rc/2) [ d(h U_t sin t)/dt + d(h U_p)/dp ] + Rc^2 sin t dh/dt,   G = h^3 / (12 mu)

(t = theta, p = phi). A vertex-centred finite-volume stencil with h evaluated exactly at
the cell faces (Eq. 15) gives, at interior node (i, j),

    aE (p[i+1,j] - p) + aW (p[i-1,j] - p) + aN (p[i,j+1] - p) + aS (p[i,j-1] - p) = RHS
    aE = sin t_{i+1/2} G_{i+1/2,j} / dt^2       aN = G_{i,j+1/2} / (sin t_i dp^2)

second-order accurate. hipmj stores it as A p = f with A = -(left side), an M-matrix,
and f = -RHS. Swift-Stieber cavitation is the complementarity problem
p >= 0, A p - f >= 0, p (A p - f) = 0, solved by projected (line) Gauss-Seidel inside a
full-approximation-scheme multigrid (Brandt & Cryer's projected FAS).

Levels live in flat arrays: level l's node (i, j) is at index node_offset[l] + i * nj[l] + j;
1-D theta arrays at theta_offset[l] + i, phi arrays at phi_offset[l] + j. Row i of a
theta-face array holds face i+1/2, column j of a phi-face array holds face j+1/2.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..contact.kernels import pressure_flow_factor, shear_flow_factor
from ..viscosity import ROELANDS_P_REF_PA


# --------------------------------------------------------------------------- film thickness
@njit(cache=True)
def fill_film_level(l, ni, nj, noff, toff, poff, st, ct, sth, cth, sp, cp, sph, cph, c, e, v,
                    w, has_w, h_node, h_th, h_ph, dhdt):
    """The film thickness field of level l (Eq. 15 plus the surface deformation), m:

        h = c - e . e_r + w

    at the nodes (h_node), at the theta faces (h_th, row i = face i+1/2) and at the phi
    faces (h_ph, column j = face j+1/2), and dh/dt = -(V_Ob . e_r) at the nodes (m/s; the
    squeeze term; a deformation rate would be added here). w: the per-level node field of
    the deformation (plus any wear or form error), read only when `has_w`; at a face it
    is the mean of the face's two nodes. h is not floored here: each consumer floors it.
    The rigid face values are evaluated exactly as the assembly always has."""
    ex, ey, ez = e[0], e[1], e[2]
    vx, vy, vz = v[0], v[1], v[2]
    n_i = ni[l]
    n_j = nj[l]
    o = noff[l]
    ot = toff[l]
    op = poff[l]
    cpl, spl, cphl, sphl = cp[op:op + n_j], sp[op:op + n_j], cph[op:op + n_j], sph[op:op + n_j]
    for i in range(n_i):
        s = st[ot + i]
        cti = ct[ot + i]
        base = o + i * n_j
        # the row through views (no wraparound test; the flat-index arithmetic unchanged)
        hn_r, dh_r, hth_r, hph_r = h_node[base:base + n_j], dhdt[base:base + n_j], h_th[base:base + n_j], h_ph[base:base + n_j]
        wr = w[base:base + n_j] if has_w else w[0:0]
        wn = w[base + n_j:base + 2 * n_j] if has_w and i < n_i - 1 else w[0:0]
        last_row = i == n_i - 1
        sE = sth[ot + i] if not last_row else 0.0
        cE = cth[ot + i] if not last_row else 0.0
        for j in range(n_j):
            erx = s * cpl[j]
            ery = s * spl[j]
            erz = cti
            hn = c - (ex * erx + ey * ery + ez * erz)
            if has_w:
                hn += wr[j]
            hn_r[j] = hn
            dh_r[j] = -(vx * erx + vy * ery + vz * erz)
            if not last_row:
                hE = c - (ex * sE * cpl[j] + ey * sE * spl[j] + ez * cE)
                if has_w:
                    hE += 0.5 * (wr[j] + wn[j])
                hth_r[j] = hE
            if j < n_j - 1:
                hN = c - (ex * s * cphl[j] + ey * s * sphl[j] + ez * cti)
                if has_w:
                    hN += 0.5 * (wr[j] + wr[j + 1])
                hph_r[j] = hN


@njit(cache=True)
def fill_film(L, ni, nj, noff, toff, poff, st, ct, sth, cth, sp, cp, sph, cph, c, e, v,
              w, has_w, h_node, h_th, h_ph, dhdt):
    """fill_film_level on every level (once per solve)."""
    for l in range(L):
        fill_film_level(l, ni, nj, noff, toff, poff, st, ct, sth, cth, sp, cp, sph, cph, c, e, v,
                        w, has_w, h_node, h_th, h_ph, dhdt)


@njit(cache=True)
def min_field(o, n_i, n_j, h):
    """(minimum, i, j) of a level's node field h."""
    m = h[o]
    im = 0
    jm = 0
    for i in range(n_i):
        for j in range(n_j):
            x = h[o + i * n_j + j]
            if x < m:
                m = x
                im = i
                jm = j
    return m, im, jm


@njit(cache=True)
def _zone_extent(h, base, stride, k0, n, lim):
    """Extent (in node spacings) of the run of nodes h[base + k stride] < lim through node k0
    of a line of n nodes: between the two crossings of lim, linear between nodes; a run that
    reaches the end of the line ends at its last node."""
    up = k0
    while up + 1 < n and h[base + (up + 1) * stride] < lim:
        up += 1
    x_up = float(up)
    if up + 1 < n:
        a = h[base + up * stride]
        x_up += (lim - a) / (h[base + (up + 1) * stride] - a)
    lo = k0
    while lo > 0 and h[base + (lo - 1) * stride] < lim:
        lo -= 1
    x_lo = float(lo)
    if lo > 0:
        a = h[base + lo * stride]
        x_lo -= (lim - a) / (h[base + (lo - 1) * stride] - a)
    return x_up - x_lo


@njit(cache=True)
def thin_film_width(o, n_i, n_j, h, factor):
    """The thin-film zone of a level's node film h (m): the nodes around the thinnest node
    (i0, j0) where h < factor * hmin. Returns (hmin, i0, j0, width_i, width_j): the zone's
    extent along the grid line of constant j0 (the theta direction) and of constant i0 (phi),
    in node spacings of that direction, between the crossings of factor * hmin (linear between
    nodes). hmin <= 0 (a closed film): both widths 0. A parabolic trough h0 + k x^2 of node
    spacing dx has width 2 sqrt((factor - 1) h0 / k) / dx across it."""
    m, im, jm = min_field(o, n_i, n_j, h)
    if not m > 0.0:
        return m, im, jm, 0.0, 0.0
    lim = factor * m
    wi = _zone_extent(h, o + jm, n_j, im, n_i, lim)
    wj = _zone_extent(h, o + im * n_j, 1, jm, n_j, lim)
    return m, im, jm, wi, wj


# --------------------------------------------------------------------------- assembly
@njit(cache=True)
def viscosity_ratio(law, p, alpha, g, Z):
    """mu(p) / mu0 of the piezoviscosity law `law` at pressure p (Pa): 0 isoviscous (1),
    1 Barus exp(alpha p), 2 Roelands exp(g ((1 + p / p_r)^Z - 1)) with g = ln mu0 + 9.67,
    Z = alpha p_r / g (hipmj.viscosity has the same laws in numpy)."""
    if law == 1:
        return math.exp(alpha * p)
    if law == 2:
        return math.exp(g * ((1.0 + p / ROELANDS_P_REF_PA) ** Z - 1.0))
    return 1.0


@njit(cache=True, inline="always")
def _zero_row_coefficients(aE, aW, aN, aS, f0, idx):
    """A rim node of assemble_level: no coefficients, no right-hand side."""
    aE[idx] = 0.0
    aW[idx] = 0.0
    aN[idx] = 0.0
    aS[idx] = 0.0
    f0[idx] = 0.0


@njit(cache=True)
def assemble_level(l, ni, nj, noff, toff, st, sth, dth, dph, Rc, mu, squeeze, ut_face, up_face,
                   h_th, h_ph, dhdt, aE, aW, aN, aS, f0, hfloor, p, mods):
    """Coefficients and native right-hand side of level l from the film field (rows of
    rim nodes are zero): the one place the Reynolds coefficients are assembled (rigid and
    EHL paths). hfloor: the film thickness the Reynolds equation sees is max(h, hfloor); 0
    unless the asperity-contact model is on (it then replaces the film where asperities
    touch) or the surfaces deform (a tiny floor during iterations).

    mods = (flow, inv_sigma, shear_m, law, alpha, g, Z), the coefficient modifiers
    (hipmj.reynolds.modifiers.kernel_modifiers; all off: (0, 0, 0, 0, 0, 0, 0), the plain
    equation bit for bit):
    - flow = 1: Patir & Cheng's average Reynolds equation on isotropic rough surfaces. The
      face coefficient is multiplied by the pressure flow factor phi_x(h_f / sigma) of the
      face film (phi_x = phi_theta = phi_phi, gamma = 1), and the wedge flux of a face
      carries (h_f + shear_m Phi_s(h_f / sigma)) U / 2, shear_m = sigma (Vr_head - Vr_cup)
      (the shear-flow term (U1 - U2)/2 sigma d phi_s / dx with the cup at rest, U2 = 0, so
      U1 - U2 = U1 + U2 = the face velocity U of the wedge; inv_sigma = 1 / sigma (1/m).
    - law = 1 (Barus) or 2 (Roelands): G = h^3 / (12 mu(p_f)) with p_f the mean of the
      face's two node pressures of the current iterate p (Pa; level l's part is read), mu
      from viscosity_ratio(law, p_f, alpha, g, Z)."""
    flow, inv_sig, shear_m, law, alpha, rg, rZ = mods
    k12 = 1.0 / (12.0 * mu)
    n_i = ni[l]
    n_j = nj[l]
    o = noff[l]
    ot = toff[l]
    dt = dth[l]
    dp = dph[l]
    cdt = k12 / (dt * dt)
    cdp = k12 / (dp * dp)
    # rows through views (loop indices provably non-negative: no wraparound test; the
    # arithmetic of the flat-index form, operation for operation)
    for i in (0, n_i - 1):
        for j in range(n_j):
            _zero_row_coefficients(aE, aW, aN, aS, f0, o + i * n_j + j)
    for i in range(1, n_i - 1):
        base = o + i * n_j
        s = st[ot + i]
        sE = sth[ot + i]
        sW = sth[ot + i - 1]
        hth, hthW = h_th[base:base + n_j], h_th[base - n_j:base]
        hph = h_ph[base:base + n_j]
        uth, uthW = ut_face[base:base + n_j], ut_face[base - n_j:base]
        uph = up_face[base:base + n_j]
        pc_, pE_, pW_ = p[base:base + n_j], p[base + n_j:base + 2 * n_j], p[base - n_j:base]
        dh = dhdt[base:base + n_j]
        rE, rW, rN, rS, rf = aE[base:base + n_j], aW[base:base + n_j], aN[base:base + n_j], aS[base:base + n_j], f0[base:base + n_j]
        _zero_row_coefficients(aE, aW, aN, aS, f0, base)
        _zero_row_coefficients(aE, aW, aN, aS, f0, base + n_j - 1)
        for j in range(1, n_j - 1):
            # the film at the four faces
            hE = max(hth[j], hfloor)
            hW = max(hthW[j], hfloor)
            hN = max(hph[j], hfloor)
            hS = max(hph[j - 1], hfloor)
            # face modifiers of the Poiseuille coefficients (1: the smooth isoviscous film)
            gE = gW = gN = gS = 1.0
            if flow:
                gE = pressure_flow_factor(hE * inv_sig)
                gW = pressure_flow_factor(hW * inv_sig)
                gN = pressure_flow_factor(hN * inv_sig)
                gS = pressure_flow_factor(hS * inv_sig)
            if law:
                pc = pc_[j]
                gE /= viscosity_ratio(law, 0.5 * (pc + pE_[j]), alpha, rg, rZ)
                gW /= viscosity_ratio(law, 0.5 * (pc + pW_[j]), alpha, rg, rZ)
                gN /= viscosity_ratio(law, 0.5 * (pc + pc_[j + 1]), alpha, rg, rZ)
                gS /= viscosity_ratio(law, 0.5 * (pc + pc_[j - 1]), alpha, rg, rZ)
            rE[j] = sE * hE * hE * hE * cdt * gE
            rW[j] = sW * hW * hW * hW * cdt * gW
            rN[j] = hN * hN * hN * cdp / s * gN
            rS[j] = hS * hS * hS * cdp / s * gS
            utE = uth[j]
            utW = uthW[j]
            upN = uph[j]
            upS = uph[j - 1]
            if flow and shear_m != 0.0:
                # Patir & Cheng's shear flow: the face's wedge flux carries sigma Vs Phi_s too
                hE += shear_m * shear_flow_factor(hE * inv_sig)
                hW += shear_m * shear_flow_factor(hW * inv_sig)
                hN += shear_m * shear_flow_factor(hN * inv_sig)
                hS += shear_m * shear_flow_factor(hS * inv_sig)
            rhs = 0.5 * Rc * ((hE * utE * sE - hW * utW * sW) / dt + (hN * upN - hS * upS) / dp)
            if squeeze:
                # dh/dt = -(V_Ob . e_r): the squeeze term the paper drops
                rhs += Rc * Rc * s * dh[j]
            rf[j] = -rhs


@njit(cache=True)
def assemble_levels(L, ni, nj, noff, toff, st, sth, dth, dph, Rc, mu, squeeze, ut_face, up_face,
                    h_th, h_ph, dhdt, aE, aW, aN, aS, f0, hfloor, p, mods):
    """assemble_level on every level."""
    for l in range(L):
        assemble_level(l, ni, nj, noff, toff, st, sth, dth, dph, Rc, mu, squeeze, ut_face, up_face,
                       h_th, h_ph, dhdt, aE, aW, aN, aS, f0, hfloor, p, mods)


@njit(cache=True)
def inject_levels(L, ni, nj, noff, p):
    """p on every coarser level = p at the coinciding nodes of the level above (the finest
    pressure carried down, for coefficients that depend on it)."""
    for l in range(L - 1):
        inject(noff[l], nj[l], noff[l + 1], ni[l + 1], nj[l + 1], p)


# --------------------------------------------------------------------------- smoothers
@njit(cache=True)
def _active_set_update(m, base, rhs, x, act, aS, aN, gS, gN, coupled):
    """The primal-dual active-set step of a line's 1-D complementarity problem, shared by
    the rigid (_line_solve) and the coupled (_line_solve_ehl) line solves: a fixed node
    (p = 0) is released where its line equation, whose off-diagonals are lo_k = -aS
    (coupled: gS - aS) and hi_k = -aN (gN - aN), would push it positive at the trial x; a
    free node that came out negative is fixed. Returns (changed, number of fixed nodes)."""
    changed = False
    nact = 0
    for k in range(m):
        if act[k]:
            xl = x[k - 1] if k > 0 else 0.0
            xr = x[k + 1] if k < m - 1 else 0.0
            idx = base + k + 1
            if coupled:
                lo = gS[idx] - aS[idx]
                hi = gN[idx] - aN[idx]
            else:
                lo = -aS[idx]
                hi = -aN[idx]
            if rhs[k] - lo * xl - hi * xr > 0.0:
                act[k] = False
                changed = True
        elif x[k] < 0.0:
            act[k] = True
            changed = True
        if act[k]:
            nact += 1
    return changed, nact


@njit(cache=True)
def _line_solve(o, n_i, n_j, i, p, f, aE, aW, aN, aS, cav, rhs, x, act, fac, dpr):
    """Exact solve of row i (a line of constant theta, along phi) with cavitation handled
    as a 1-D complementarity problem by a primal-dual active set (not a clamp). The
    coefficients are read in place; rhs, x, act, dpr are per-line scratch.

    fac (3, nodes of all levels): the line's Thomas factorisation, kept between sweeps of
    one solve (the coefficients do not change within it): fac[0] the eliminated
    super-diagonal c'_k, fac[1] the pivot's inverse, fac[2] the active set (1: p fixed at 0)
    it was made for; fac[2] at the row's first node (a rim node) is 1 when the row's
    factorisation is valid. A sweep whose active set matches reuses it: the forward pass
    then has no division, the serial chain that bounds a line sweep's speed."""
    m = n_j - 2
    base = o + i * n_j
    nact = 0
    for k in range(m):
        idx = base + k + 1
        rhs[k] = f[idx] + aE[idx] * p[idx + n_j] + aW[idx] * p[idx - n_j]
        a = cav and p[idx] <= 0.0
        act[k] = a
        if a:
            nact += 1
    if nact == m:
        # a fully cavitated line stays so unless some node's update would be positive
        release = False
        for k in range(m):
            if rhs[k] > 0.0:
                release = True
                break
        if not release:
            for k in range(m):
                p[base + k + 1] = 0.0
            return
    fc = fac[0]
    fi = fac[1]
    fm = fac[2]
    for it in range(8):
        same = fm[base] == 1.0   # the kept factorisation is for this active set
        if same:
            for k in range(m):
                if (fm[base + k + 1] == 1.0) != act[k]:
                    same = False
                    break
        dprev = 0.0
        if same:
            # forward substitution with the kept factorisation
            for k in range(m):
                idx = base + k + 1
                if act[k]:
                    dprev = 0.0
                    dpr[k] = 0.0
                    continue
                a_k = -aS[idx] if k > 0 else 0.0
                dprev = (rhs[k] - a_k * dprev) * fi[idx]
                dpr[k] = dprev
        else:
            # Thomas elimination, active rows fixed at zero; kept for the next sweeps
            cprev = 0.0
            for k in range(m):
                idx = base + k + 1
                if act[k]:
                    fc[idx] = 0.0
                    fi[idx] = 0.0
                    fm[idx] = 1.0
                    dpr[k] = 0.0
                    cprev = 0.0
                    dprev = 0.0
                    continue
                a_k = -aS[idx] if k > 0 else 0.0
                c_k = -aN[idx] if k < m - 1 else 0.0
                inv = 1.0 / (aE[idx] + aW[idx] + aN[idx] + aS[idx] - a_k * cprev)
                cprev = c_k * inv
                dprev = (rhs[k] - a_k * dprev) * inv
                fc[idx] = cprev
                fi[idx] = inv
                fm[idx] = 0.0
                dpr[k] = dprev
            fm[base] = 1.0
        xv = dpr[m - 1]
        x[m - 1] = xv
        neg = xv < 0.0
        for k in range(m - 2, -1, -1):
            xv = dpr[k] - fc[base + k + 1] * xv
            x[k] = xv
            if xv < 0.0:
                neg = True
        if not cav or (nact == 0 and not neg):
            break
        changed, nact = _active_set_update(m, base, rhs, x, act, aS, aN, aS, aN, False)
        if not changed:
            break
    for k in range(m):
        xv = x[k]
        if cav and (act[k] or xv < 0.0):
            xv = 0.0
        p[base + k + 1] = xv


@njit(cache=True)
def smooth(o, n_i, n_j, p, f, aE, aW, aN, aS, cav, line, sweeps, reverse,
           rhs, x, act, fac, dpr):
    """`sweeps` Gauss-Seidel sweeps over the interior: line relaxation along phi (exact
    tridiagonal solve per theta row) when `line`, else pointwise; projected onto p >= 0
    when `cav`. `reverse` runs the rows backwards (for a symmetric cycle)."""
    # line: 0 pointwise everywhere, 1 lines everywhere, 2 lines only on rows where the phi
    # coupling dominates (constant-h anisotropy (dtheta/dphi)^2 / sin^2(theta) > 2)
    aniso = ((n_j - 1.0) / (n_i - 1.0)) ** 2
    for s in range(sweeps):
        for ii in range(1, n_i - 1):
            i = n_i - 1 - ii if reverse else ii
            use_line = line == 1
            if line == 2:
                st = np.sin(np.pi * i / (n_i - 1.0))
                use_line = aniso > 2.0 * st * st
            if use_line:
                _line_solve(o, n_i, n_j, i, p, f, aE, aW, aN, aS, cav, rhs, x, act, fac, dpr)
            else:
                for jj in range(1, n_j - 1):
                    j = n_j - 1 - jj if reverse else jj
                    idx = o + i * n_j + j
                    d = aE[idx] + aW[idx] + aN[idx] + aS[idx]
                    val = (f[idx] + aE[idx] * p[idx + n_j] + aW[idx] * p[idx - n_j]
                           + aN[idx] * p[idx + 1] + aS[idx] * p[idx - 1]) / d
                    if cav and val < 0.0:
                        val = 0.0
                    p[idx] = val


@njit(cache=True)
def residual(o, n_i, n_j, p, f, aE, aW, aN, aS, cav, r):
    """Complementarity residual r = f - A p (where p > 0), max(f - A p, 0) where p = 0;
    returns its squared 2-norm."""
    ss = 0.0
    for i in range(n_i):
        for j in range(n_j):
            idx = o + i * n_j + j
            if i == 0 or j == 0 or i == n_i - 1 or j == n_j - 1:
                r[idx] = 0.0
                continue
            rv = f[idx] - ((aE[idx] + aW[idx] + aN[idx] + aS[idx]) * p[idx]
                           - aE[idx] * p[idx + n_j] - aW[idx] * p[idx - n_j]
                           - aN[idx] * p[idx + 1] - aS[idx] * p[idx - 1])
            if cav and p[idx] <= 0.0 and rv < 0.0:
                rv = 0.0
            r[idx] = rv
            ss += rv * rv
    return ss


@njit(cache=True)
def max_abs(o, n, a):
    m = 0.0
    for k in range(n):
        x = abs(a[o + k])
        if x > m:
            m = x
    return m


@njit(cache=True)
def coarse_face_velocities(L, ni, nj, noff, ut_node, up_node, ut_face, up_face):
    """Surface velocities (m/s) on the faces of levels 1..L-1 from the finest level's nodes.

    Coarsening halves the spacing's count, so a face of level l >= 1 (midway between two of
    its nodes, 2^l finest spacings apart) sits exactly on a finest node: theta face
    (I + 1/2, J) of level l is finest node (I 2^l + 2^(l-1), J 2^l), phi face (I, J + 1/2)
    is finest node (I 2^l, J 2^l + 2^(l-1)). Copying those values replaces one velocity-model
    call per level and face family."""
    nj0 = nj[0]
    for l in range(1, L):
        s = 1 << l
        hs = s >> 1
        o = noff[l]
        nil = ni[l]
        njl = nj[l]
        for I in range(nil - 1):
            base = (I * s + hs) * nj0
            for J in range(njl):
                ut_face[o + I * njl + J] = ut_node[base + J * s]
        for I in range(nil):
            base = I * s * nj0 + hs
            for J in range(njl - 1):
                up_face[o + I * njl + J] = up_node[base + J * s]


@njit(cache=True)
def extrapolate_field(p1, p2, w, out):
    """out = max(0, p1 + w (p1 - p2)): a warm start extrapolated linearly in time from the
    fields p1 (newest) and p2 of the same stage, projected onto p >= 0 (Pa, any shape)."""
    a = p1.ravel()
    b = p2.ravel()
    o = out.ravel()
    for k in range(a.size):
        x = a[k] + w * (a[k] - b[k])
        o[k] = x if x > 0.0 else 0.0


@njit(cache=True)
def norm2(o, n, a):
    ss = 0.0
    for k in range(n):
        ss += a[o + k] * a[o + k]
    return ss


# --------------------------------------------------------------------------- transfers
@njit(cache=True)
def restrict_fas(oF, niF, njF, oC, niC, njC, p, r, aE, aW, aN, aS, f, pold, cav):
    """FAS restriction: pold_C = injection of p_F, f_C = A_C pold_C + full-weighted r_F."""
    for I in range(niC):
        for J in range(njC):
            iC = oC + I * njC + J
            iF = oF + (2 * I) * njF + 2 * J
            pold[iC] = p[iF]
            p[iC] = p[iF]
    for I in range(1, niC - 1):
        for J in range(1, njC - 1):
            iC = oC + I * njC + J
            iF = oF + (2 * I) * njF + 2 * J
            rw = (4.0 * r[iF] + 2.0 * (r[iF - 1] + r[iF + 1] + r[iF - njF] + r[iF + njF])
                  + r[iF - njF - 1] + r[iF - njF + 1] + r[iF + njF - 1] + r[iF + njF + 1]) / 16.0
            Ap = ((aE[iC] + aW[iC] + aN[iC] + aS[iC]) * pold[iC] - aE[iC] * pold[iC + njC]
                  - aW[iC] * pold[iC - njC] - aN[iC] * pold[iC + 1] - aS[iC] * pold[iC - 1])
            f[iC] = Ap + rw
            if cav and pold[iC] <= 0.0:
                # truncation: a coarse node injected from a cavitated fine node stays
                # cavitated on the coarse level (its correction is zero); the coarse
                # grid corrects the pressurised region only and the fine smoother moves
                # the free boundary (Kornhuber's truncated monotone multigrid)
                f[iC] = -1e300
    for I in range(niC):
        for J in range(njC):
            if I == 0 or J == 0 or I == niC - 1 or J == njC - 1:
                f[oC + I * njC + J] = 0.0


@njit(cache=True)
def prolong_correct(oC, niC, njC, oF, niF, njF, p, pold, cav, as_solution):
    """Bilinear interpolation from the coarse level: the FAS correction p_C - pold_C added
    to p_F (as_solution False) or p_C itself written to p_F (as_solution True, full
    multigrid); projected onto p >= 0 when `cav`."""
    for i in range(1, niF - 1):
        I0 = i // 2
        wi = 0.5 * (i % 2)
        for j in range(1, njF - 1):
            J0 = j // 2
            wj = 0.5 * (j % 2)
            a00 = oC + I0 * njC + J0
            e00 = p[a00]
            if not as_solution:
                e00 -= pold[a00]
            val = (1.0 - wi) * (1.0 - wj) * e00
            if wj > 0.0:
                a01 = a00 + 1
                e01 = p[a01] if as_solution else p[a01] - pold[a01]
                val += (1.0 - wi) * wj * e01
            if wi > 0.0:
                a10 = a00 + njC
                e10 = p[a10] if as_solution else p[a10] - pold[a10]
                val += wi * (1.0 - wj) * e10
                if wj > 0.0:
                    a11 = a10 + 1
                    e11 = p[a11] if as_solution else p[a11] - pold[a11]
                    val += wi * wj * e11
            idx = oF + i * njF + j
            if as_solution:
                nv = val
            elif cav and p[idx] <= 0.0:
                # no coarse correction inside the cavitated region: the interpolated
                # correction is not valid across the free boundary (Venner & Lubrecht);
                # the smoother moves the boundary
                continue
            else:
                nv = p[idx] + val
            if cav and nv < 0.0:
                nv = 0.0
            p[idx] = nv


# --------------------------------------------------------------------------- the cycle
@njit(cache=True)
def mg_cycle(top, L, ni, nj, noff, p, f, aE, aW, aN, aS, r, pold, cav, line, nu1, nu2,
             gamma, coarse_sweeps, cnt, rhs, x, act, fac, dpr):
    """One multigrid cycle from level `top` (V for gamma = 1, W for gamma = 2), written
    without recursion. Returns the work done in fine-grid work units (one sweep on
    level 0 = 1)."""
    n0 = ni[0] * nj[0]
    work = 0.0
    for k in range(L):
        cnt[k] = 0
    l = top
    descend = True
    while True:
        if descend:
            if l == L - 1:
                smooth(noff[l], ni[l], nj[l], p, f, aE, aW, aN, aS, cav, line, coarse_sweeps, False,
                       rhs, x, act, fac, dpr)
                work += coarse_sweeps * ni[l] * nj[l] / n0
                descend = False
            else:
                smooth(noff[l], ni[l], nj[l], p, f, aE, aW, aN, aS, cav, line, nu1, False,
                       rhs, x, act, fac, dpr)
                residual(noff[l], ni[l], nj[l], p, f, aE, aW, aN, aS, cav, r)
                work += (nu1 + 1) * ni[l] * nj[l] / n0
                restrict_fas(noff[l], ni[l], nj[l], noff[l + 1], ni[l + 1], nj[l + 1],
                             p, r, aE, aW, aN, aS, f, pold, cav)
                l += 1
                continue
        # the cycle on level l has just finished
        if l == top:
            break
        cnt[l] += 1
        if cnt[l] < gamma and l < L - 1:
            descend = True
            continue
        cnt[l] = 0
        prolong_correct(noff[l], ni[l], nj[l], noff[l - 1], ni[l - 1], nj[l - 1], p, pold, cav, False)
        l -= 1
        smooth(noff[l], ni[l], nj[l], p, f, aE, aW, aN, aS, cav, line, nu2, True,
               rhs, x, act, fac, dpr)
        work += (nu2 + 1) * ni[l] * nj[l] / n0
    return work


@njit(cache=True)
def mg_solve(L, ni, nj, noff, p, f, f0, aE, aW, aN, aS, r, pold, cav, line, nu1, nu2, gamma,
             coarse_sweeps, tol, max_cycles, fmg, history, cnt, rhs, x, act, fac, dpr):
    """Solve the finest level to relative complementarity residual `tol` (2-norm of r over
    2-norm of f0). `fmg`: start with full multigrid from the coarsest level (cold start);
    otherwise cycle from the pressure already in p (warm start).

    Returns (status, cycles, relative residual, work units); status 0 converged,
    1 not converged within max_cycles, 2 diverged or not finite. history[k] holds the
    relative residual after cycle k.
    """
    n0 = ni[0] * nj[0]
    fn = np.sqrt(norm2(noff[0], n0, f0))
    work = 0.0
    for l in range(L):   # new coefficients: no line factorisation is valid yet
        for i in range(ni[l]):
            fac[2, noff[l] + i * nj[l]] = 0.0
    if fn == 0.0:
        for k in range(n0):
            p[k] = 0.0
        return 0, 0, 0.0, 0.0
    for k in range(n0):
        f[k] = f0[k]
    if fmg and L > 1:
        lc = L - 1
        nlc = ni[lc] * nj[lc]
        for k in range(nlc):
            p[noff[lc] + k] = 0.0
            f[noff[lc] + k] = f0[noff[lc] + k]
        smooth(noff[lc], ni[lc], nj[lc], p, f, aE, aW, aN, aS, cav, line, coarse_sweeps, False,
               rhs, x, act, fac, dpr)
        for l in range(L - 2, -1, -1):
            prolong_correct(noff[l + 1], ni[l + 1], nj[l + 1], noff[l], ni[l], nj[l], p, pold, cav, True)
            nl = ni[l] * nj[l]
            for k in range(nl):
                f[noff[l] + k] = f0[noff[l] + k]
            for j in range(nj[l]):  # rim rows
                p[noff[l] + j] = 0.0
                p[noff[l] + (ni[l] - 1) * nj[l] + j] = 0.0
            for i in range(ni[l]):
                p[noff[l] + i * nj[l]] = 0.0
                p[noff[l] + i * nj[l] + nj[l] - 1] = 0.0
            work += mg_cycle(l, L, ni, nj, noff, p, f, aE, aW, aN, aS, r, pold, cav, line, nu1, nu2,
                             gamma, coarse_sweeps, cnt, rhs, x, act, fac, dpr)
    rel = np.sqrt(residual(noff[0], ni[0], nj[0], p, f, aE, aW, aN, aS, cav, r)) / fn
    cycles = 0
    if not np.isfinite(rel):
        return 2, cycles, rel, work
    while rel > tol:
        if cycles >= max_cycles:
            return 1, cycles, rel, work
        if L > 1:
            work += mg_cycle(0, L, ni, nj, noff, p, f, aE, aW, aN, aS, r, pold, cav, line, nu1, nu2,
                             gamma, coarse_sweeps, cnt, rhs, x, act, fac, dpr)
        else:
            smooth(0, ni[0], nj[0], p, f, aE, aW, aN, aS, cav, line, nu1 + nu2, False,
                   rhs, x, act, fac, dpr)
            work += nu1 + nu2
        rel_new = np.sqrt(residual(noff[0], ni[0], nj[0], p, f, aE, aW, aN, aS, cav, r)) / fn
        history[cycles] = rel_new
        cycles += 1
        if not np.isfinite(rel_new) or rel_new > 1e6 * max(rel, 1.0):
            return 2, cycles, rel_new, work
        rel = rel_new
    return 0, cycles, rel, work


# --------------------------------------------------------------------------- integrals
@njit(cache=True)
def film_integrals(n_i, n_j, st, ct, sp, cp, dt, dp, Rc, h_node, mu, e, p, ut, up, out, hfloor, mods):
    """Force and friction on the head from the finest-level pressure p (Pa) and surface
    velocity (ut, up) (m/s) at the nodes, trapezoidal rule (second order).

    out[0:3]  fluid (pressure) force on the head, N: -Rc^2 int p e_r sin t dt dp (Eq. 16,
              physical sign: away from the thin film)
    out[3:6]  friction force on the head, N: -Rc^2 int tau sin t dt dp (Eqs. 17-22),
              tau = mu U/h + (h/2) grad p, full-film shear over the whole cup, mu = mu(p)
              at the node with a piezoviscosity law in mods (assemble_level; the flow
              factors there do not change this smooth-film shear stress)
    out[6:9]  friction torque about the head centre, N m: int ((Rc - h) e_r - e) x dF
    out[9]    pmax (Pa), out[10], out[11] its theta, phi node index, out[12] number of
              cavitated interior nodes (p == 0)
    """
    # scalar accumulators and reciprocals hoisted out of the node loop
    f0x = f0y = f0z = 0.0
    f1x = f1y = f1z = 0.0
    tqx = tqy = tqz = 0.0
    pmax = -1.0
    imax = 0
    jmax = 0
    ncav = 0
    w0 = dt * dp * Rc * Rc
    i2dt = 0.5 / dt
    i2dp = 0.5 / dp
    h2r = 0.5 / Rc
    ex, ey, ez = e[0], e[1], e[2]
    law, alpha, rg, rZ = mods[3], mods[4], mods[5], mods[6]
    for i in range(n_i):
        wi = 0.5 if (i == 0 or i == n_i - 1) else 1.0
        s = st[i]
        cth = ct[i]
        row = i * n_j
        for j in range(n_j):
            wj = 0.5 if (j == 0 or j == n_j - 1) else 1.0
            idx = row + j
            pij = p[idx]
            if pij > pmax:
                pmax = pij
                imax = i
                jmax = j
            if 0 < i < n_i - 1 and 0 < j < n_j - 1 and pij <= 0.0:
                ncav += 1
            spj = sp[j]
            cpj = cp[j]
            erx = s * cpj
            ery = s * spj
            erz = cth
            w = wi * wj * w0
            # pressure force
            ws = w * s
            f0x -= pij * erx * ws
            f0y -= pij * ery * ws
            f0z -= pij * erz * ws
            # shear stress on the head surface (Eqs. 17-18) times sin(theta)
            h = max(h_node[idx], hfloor)
            if i == 0:
                dpt = (-3.0 * pij + 4.0 * p[idx + n_j] - p[idx + 2 * n_j]) * i2dt
            elif i == n_i - 1:
                dpt = (3.0 * pij - 4.0 * p[idx - n_j] + p[idx - 2 * n_j]) * i2dt
            else:
                dpt = (p[idx + n_j] - p[idx - n_j]) * i2dt
            if j == 0:
                dpp = (-3.0 * pij + 4.0 * p[idx + 1] - p[idx + 2]) * i2dp
            elif j == n_j - 1:
                dpp = (3.0 * pij - 4.0 * p[idx - 1] + p[idx - 2]) * i2dp
            else:
                dpp = (p[idx + 1] - p[idx - 1]) * i2dp
            muh = (mu * viscosity_ratio(law, pij, alpha, rg, rZ) if law else mu) / h
            hh = h * h2r
            tt_s = (muh * ut[idx] + hh * dpt) * s   # tau_theta sin t
            tp_s = muh * up[idx] * s + hh * dpp     # tau_phi sin t
            # e_theta = (ct cp, ct sp, -st), e_phi = (-sp, cp, 0)
            fx = -w * (tt_s * cth * cpj - tp_s * spj)
            fy = -w * (tt_s * cth * spj + tp_s * cpj)
            fz = w * tt_s * s
            f1x += fx
            f1y += fy
            f1z += fz
            rh = Rc - h
            ax = rh * erx - ex
            ay = rh * ery - ey
            az = rh * erz - ez
            tqx += ay * fz - az * fy
            tqy += az * fx - ax * fz
            tqz += ax * fy - ay * fx
    out[0] = f0x
    out[1] = f0y
    out[2] = f0z
    out[3] = f1x
    out[4] = f1y
    out[5] = f1z
    out[6] = tqx
    out[7] = tqy
    out[8] = tqz
    out[9] = pmax
    out[10] = imax
    out[11] = jmax
    out[12] = ncav


@njit(cache=True)
def contact_integrals(n_i, n_j, st, ct, sp, cp, dt, dp, Rc, h_node, ut, up, sigma, stiffness, exponent,
                      friction, out):
    """Asperity contact where the film h_node (finest nodes, m) is below the combined roughness sigma:
    contact pressure p_c = stiffness * ((sigma - h) / sigma)^exponent on the head, Coulomb
    friction friction * p_c against the sliding velocity (ut, up). out[0:3] normal contact
    force on the head (N), out[3:6] contact friction (N), out[6] share of the cup in contact."""
    for k in range(7):
        out[k] = 0.0
    w0 = dt * dp * Rc * Rc
    n_in = 0
    for i in range(n_i):
        wi = 0.5 if (i == 0 or i == n_i - 1) else 1.0
        s = st[i]
        cth = ct[i]
        for j in range(n_j):
            erx = s * cp[j]
            ery = s * sp[j]
            erz = cth
            h = h_node[i * n_j + j]
            if h >= sigma:
                continue
            n_in += 1
            wj = 0.5 if (j == 0 or j == n_j - 1) else 1.0
            pc = stiffness * ((sigma - h) / sigma) ** exponent
            w = wi * wj * w0 * s * pc
            out[0] -= w * erx
            out[1] -= w * ery
            out[2] -= w * erz
            idx = i * n_j + j
            u = np.sqrt(ut[idx] * ut[idx] + up[idx] * up[idx])
            if u > 0.0:
                # tangential unit sliding direction from e_theta, e_phi components
                tx = (ut[idx] * cth * cp[j] - up[idx] * sp[j]) / u
                ty = (ut[idx] * cth * sp[j] + up[idx] * cp[j]) / u
                tz = (-ut[idx] * s) / u
                out[3] -= friction * w * tx
                out[4] -= friction * w * ty
                out[5] -= friction * w * tz
    out[6] = n_in / (n_i * n_j)


# --------------------------------------------------------------------------- elastic (EHL) film
@njit(cache=True)
def ehl_wedge_jacobian(l, ni, nj, noff, toff, sth, dth, dph, Rc, ut_face, up_face, D, gD, gN, gS):
    """Along-phi Newton linearisation of the wedge term in the surface deformation on level l.

    The wedge term -(Rc/2)[d(h U_t sin t)/dt + d(h U_p)/dp] (f0 = -RHS) depends on the
    pressure through h = ... + w(p), w at a face the mean of its two nodes. With the local
    part of the deformation operator, w_m ~ D_m p_m (D = dw_m/dp_m, m/Pa), the derivative
    of the row's residual A p - f0 with respect to the pressures of its own line is gD
    (node k), gN (node k+1) and gS (node k-1), units m^3/(Pa s) like A."""
    n_i = ni[l]
    n_j = nj[l]
    o = noff[l]
    ot = toff[l]
    q = 0.25 * Rc
    dt = dth[l]
    dp = dph[l]
    for i in range(n_i):
        for j in range(n_j):
            idx = o + i * n_j + j
            if i == 0 or j == 0 or i == n_i - 1 or j == n_j - 1:
                gD[idx] = 0.0
                gN[idx] = 0.0
                gS[idx] = 0.0
                continue
            fE = ut_face[idx] * sth[ot + i] / dt        # flux factors of the four faces
            fW = ut_face[idx - n_j] * sth[ot + i - 1] / dt
            fN = up_face[idx] / dp
            fS = up_face[idx - 1] / dp
            gD[idx] = q * (fE - fW + fN - fS) * D[idx]
            gN[idx] = q * fN * D[idx + 1]
            gS[idx] = -q * fS * D[idx - 1]


@njit(cache=True)
def _line_solve_ehl(o, n_j, i, p, f, aE, aW, aN, aS, gD, gN, gS, cav, omega, rhs, x, act, dpr, cpr):
    """Row i of level (o, n_j) solved exactly with the along-line linearised deformation
    (ehl_wedge_jacobian), cavitation as a 1-D complementarity problem (primal-dual active
    set, _active_set_update as in _line_solve). Line equation, for the new p_k of the row:
        (sum a + gD) p_k + (gS - aS) p_{k-1} + (gN - aN) p_{k+1}
            = f + aE p_E + aW p_W + gS p_{k-1}' + gD p_k' + gN p_{k+1}'     (' = old)."""
    m = n_j - 2
    base = o + i * n_j
    b1 = base + 1
    # the row through views (no wraparound test; the flat-index arithmetic unchanged):
    # node k of the line is row index k + 1
    fr, eR, wR, nR, sR = f[b1:b1 + m], aE[b1:b1 + m], aW[b1:b1 + m], aN[b1:b1 + m], aS[b1:b1 + m]
    gDr, gNr, gSr = gD[b1:b1 + m], gN[b1:b1 + m], gS[b1:b1 + m]
    prow, pE, pW = p[base:base + n_j], p[b1 + n_j:b1 + n_j + m], p[b1 - n_j:b1 - n_j + m]
    nact = 0
    for k in range(m):
        rhs[k] = (fr[k] + eR[k] * pE[k] + wR[k] * pW[k]
                  + gSr[k] * prow[k] + gDr[k] * prow[k + 1] + gNr[k] * prow[k + 2])
        a = cav and prow[k + 1] <= 0.0
        act[k] = a
        if a:
            nact += 1
    for it in range(12):
        cprev = 0.0
        dprev = 0.0
        for k in range(m):
            if act[k]:
                cpr[k] = 0.0
                dpr[k] = 0.0
                cprev = 0.0
                dprev = 0.0
                continue
            a_k = gSr[k] - sR[k] if k > 0 else 0.0
            c_k = gNr[k] - nR[k] if k < m - 1 else 0.0
            inv = 1.0 / (eR[k] + wR[k] + nR[k] + sR[k] + gDr[k] - a_k * cprev)
            cprev = c_k * inv
            dprev = (rhs[k] - a_k * dprev) * inv
            cpr[k] = cprev
            dpr[k] = dprev
        xv = dpr[m - 1]
        x[m - 1] = xv
        neg = xv < 0.0
        for k in range(m - 2, -1, -1):
            xv = dpr[k] - cpr[k] * xv
            x[k] = xv
            if xv < 0.0:
                neg = True
        if not cav or (nact == 0 and not neg):
            break
        changed, nact = _active_set_update(m, base, rhs, x, act, aS, aN, gS, gN, True)
        if not changed:
            break
    for k in range(m):
        xv = x[k]
        if cav and (act[k] or xv < 0.0):
            xv = 0.0
        prow[k + 1] += omega * (xv - prow[k + 1])


@njit(cache=True)
def smooth_ehl(o, n_i, n_j, p, f, aE, aW, aN, aS, gD, gN, gS, cav, omega, reverse, rhs, x, act, dpr, cpr):
    """One projected line Gauss-Seidel sweep (lines along phi) of the coupled problem with
    the coefficients of the current film and the along-line linearised deformation."""
    for ii in range(1, n_i - 1):
        i = n_i - 1 - ii if reverse else ii
        _line_solve_ehl(o, n_j, i, p, f, aE, aW, aN, aS, gD, gN, gS, cav, omega, rhs, x, act, dpr, cpr)


@njit(cache=True)
def inject(oF, njF, oC, niC, njC, p):
    """p on the coarse level = p at the coinciding fine nodes."""
    for I in range(niC):
        for J in range(njC):
            p[oC + I * njC + J] = p[oF + (2 * I) * njF + 2 * J]


@njit(cache=True)
def add_into(o, n, a, b, out):
    """out = a + b on [o, o + n) (through views: a flat index k from o keeps numba's
    negative-index test and LLVM from vectorising, 30 us against 2.6 us at 65 x 65)."""
    av, bv, ov = a[o:o + n], b[o:o + n], out[o:o + n]
    for k in range(n):
        ov[k] = av[k] + bv[k]


# --------------------------------------------------------------------------- EHL: small epsilon
@njit(cache=True)
def _face_weights(vel, lo_is_self):
    """Weights (self, other) of the film w at a face from its two nodes, first-order
    upwind: the whole weight on the node the flow comes from (`lo_is_self`: the node of
    the row is the face's lower-index node)."""
    if (vel >= 0.0) == lo_is_self:
        return 1.0, 0.0
    return 0.0, 1.0


@njit(cache=True)
def ehl_flag_upwind(l, ni, nj, noff, toff, sth, dth, dph, Rc, ut_face, up_face, D, aE, aW, aN, aS,
                    xi, w, h_th, h_ph, hfloor, update, flag, f0):
    """Venner's switch on level l: node k is flagged where the Poiseuille diagonal is small
    against the wedge term's self-dependence through the deformation,
        aE + aW + aN + aS < xi * (Rc / 2) (|fE| + |fW| + |fN| + |fS|) D_k
    (f the face flux factors U sin / dtheta, U / dphi; both sides m^3/(Pa s)); there the
    wedge term of f0 is re-discretised first-order upwind in w (the face film = the rigid
    face film + w of the upstream node instead of the mean of the two). Returns the number
    of flagged nodes (0: level untouched)."""
    n_i = ni[l]
    n_j = nj[l]
    o = noff[l]
    ot = toff[l]
    dt = dth[l]
    dp = dph[l]
    q = 0.5 * Rc
    nflag = 0
    for i in range(n_i):
        for j in range(n_j):
            idx = o + i * n_j + j
            if i == 0 or j == 0 or i == n_i - 1 or j == n_j - 1:
                flag[idx] = False
                continue
            sE = sth[ot + i]
            sW = sth[ot + i - 1]
            fE = ut_face[idx] * sE / dt
            fW = ut_face[idx - n_j] * sW / dt
            fN = up_face[idx] / dp
            fS = up_face[idx - 1] / dp
            A = aE[idx] + aW[idx] + aN[idx] + aS[idx]
            if update:
                flag[idx] = A < xi * q * (abs(fE) + abs(fW) + abs(fN) + abs(fS)) * D[idx]
            if not flag[idx]:
                continue
            nflag += 1
            # f0 = -rhs; the change of each face film from central to upwind w
            dE = 0.5 * (w[idx + n_j] - w[idx]) * (-1.0 if fE >= 0.0 else 1.0)
            dW = 0.5 * (w[idx] - w[idx - n_j]) * (-1.0 if fW >= 0.0 else 1.0)
            dN = 0.5 * (w[idx + 1] - w[idx]) * (-1.0 if fN >= 0.0 else 1.0)
            dS = 0.5 * (w[idx] - w[idx - 1]) * (-1.0 if fS >= 0.0 else 1.0)
            hE, hW = max(h_th[idx], hfloor), max(h_th[idx - n_j], hfloor)
            hN, hS = max(h_ph[idx], hfloor), max(h_ph[idx - 1], hfloor)
            d = (fE * (max(h_th[idx] + dE, hfloor) - hE) - fW * (max(h_th[idx - n_j] + dW, hfloor) - hW)
                 + fN * (max(h_ph[idx] + dN, hfloor) - hN) - fS * (max(h_ph[idx - 1] + dS, hfloor) - hS))
            f0[idx] -= q * d
    return nflag


@njit(cache=True)
def _dist_coef(Kd, a, b):
    """Kd[a, b] of the 5 x 5 table of offsets -2..2 (0 outside)."""
    if a < -2 or a > 2 or b < -2 or b > 2:
        return 0.0
    return Kd[a + 2, b + 2]


@njit(cache=True)
def _wedge_dist(Kd, dj, cE, cW, cN, cS, wE0, wE1, wW0, wW1, wN0, wN1, wS0, wS1):
    """d(wedge residual of a node)/d(distributed change at the node (0, dj) of its line):
    the face coefficients times the weights of the face's two nodes times Kd."""
    return (cE * (wE0 * _dist_coef(Kd, 0, -dj) + wE1 * _dist_coef(Kd, 1, -dj))
            + cW * (wW0 * _dist_coef(Kd, 0, -dj) + wW1 * _dist_coef(Kd, -1, -dj))
            + cN * (wN0 * _dist_coef(Kd, 0, -dj) + wN1 * _dist_coef(Kd, 0, 1 - dj))
            + cS * (wS0 * _dist_coef(Kd, 0, -dj) + wS1 * _dist_coef(Kd, 0, -1 - dj)))


@njit(cache=True)
def smooth_ehl_distributive(o, n_i, n_j, p, f, aE, aW, aN, aS, gD, gN, gS, cav, omega, omega_d, reverse,
                            flag, sth_l, dt, dp, Rc, ut_face, up_face, D, Kd, Kr, Dref, dlt,
                            rhs, x, act, dpr, cpr):
    """One sweep of Venner's mixed relaxation on a level (lines along phi). A line with no
    flagged node (ehl_flag_upwind) is solved by the projected line Gauss-Seidel of
    smooth_ehl. In a line with flagged nodes every node has its own kind of change: a
    flagged node j the distributive pattern (delta_j at j, -delta_j / 4 at its four
    neighbours), the others the plain change delta_j at j. The line system M delta = -N(p)
    has M the derivative of the row residuals with respect to those patterns: the
    Poiseuille part exact along the line, the wedge part through the deformation of the
    pattern (Kd for a distributed change, Kr for a plain one: offsets -2..2 from a unit
    pulse, scaled per node by D / Dref). Plain changes are applied at once (Gauss-Seidel,
    omega, then p >= 0); distributed ones after the sweep as p += omega_d (delta - the
    neighbours' delta / 4), then p >= 0 (projection). Nodes at p = 0 whose residual pushes
    them negative keep delta = 0."""
    m = n_j - 2
    q = 0.5 * Rc
    for k in range(n_i * n_j):
        dlt[k] = 0.0
    for ii in range(1, n_i - 1):
        i = n_i - 1 - ii if reverse else ii
        base = o + i * n_j
        anyf = False
        for k in range(1, n_j - 1):
            if flag[base + k]:
                anyf = True
                break
        if not anyf:
            _line_solve_ehl(o, n_j, i, p, f, aE, aW, aN, aS, gD, gN, gS, cav, omega, rhs, x, act, dpr, cpr)
            continue
        sE = sth_l[i]
        sW = sth_l[i - 1]
        cprev = 0.0
        dprev = 0.0
        for k in range(m):
            idx = base + k + 1
            sa = aE[idx] + aW[idx] + aN[idx] + aS[idx]
            N = (sa * p[idx] - aE[idx] * p[idx + n_j] - aW[idx] * p[idx - n_j] - aN[idx] * p[idx + 1]
                 - aS[idx] * p[idx - 1] - f[idx])
            if cav and (f[idx] < -1e299 or (p[idx] <= 0.0 and N >= 0.0)):
                # cavitated, or truncated by restrict_fas (stays cavitated on this level)
                act[k] = True
                cpr[k] = 0.0
                dpr[k] = 0.0
                cprev = 0.0
                dprev = 0.0
                continue
            act[k] = False
            # wedge coefficients on the w of each face's two nodes
            cE = q * ut_face[idx] * sE / dt
            cW = -q * ut_face[idx - n_j] * sW / dt
            cN = q * up_face[idx] / dp
            cS = -q * up_face[idx - 1] / dp
            if flag[idx]:
                wE0, wE1 = _face_weights(ut_face[idx], True)       # nodes (0,0), (1,0)
                wW0, wW1 = _face_weights(ut_face[idx - n_j], False)  # nodes (0,0), (-1,0)
                wN0, wN1 = _face_weights(up_face[idx], True)        # (0,0), (0,1)
                wS0, wS1 = _face_weights(up_face[idx - 1], False)    # (0,0), (0,-1)
            else:
                wE0 = wE1 = wW1 = wW0 = wN0 = wN1 = wS1 = wS0 = 0.5
            sc = D[idx] / Dref
            Tm = Kd if flag[idx - 1] else Kr
            T0 = Kd if flag[idx] else Kr
            Tp = Kd if flag[idx + 1] else Kr
            g_m = sc * _wedge_dist(Tm, -1, cE, cW, cN, cS, wE0, wE1, wW0, wW1, wN0, wN1, wS0, wS1)
            g_0 = sc * _wedge_dist(T0, 0, cE, cW, cN, cS, wE0, wE1, wW0, wW1, wN0, wN1, wS0, wS1)
            g_p = sc * _wedge_dist(Tp, 1, cE, cW, cN, cS, wE0, wE1, wW0, wW1, wN0, wN1, wS0, wS1)
            a_k = (-aS[idx] - (0.25 * sa if flag[idx - 1] else 0.0) + g_m) if k > 0 else 0.0
            c_k = (-aN[idx] - (0.25 * sa if flag[idx + 1] else 0.0) + g_p) if k < m - 1 else 0.0
            dia = (1.25 if flag[idx] else 1.0) * sa + g_0
            if abs(a_k) + abs(c_k) > dia:
                # not diagonally dominant: the node changes by its own diagonal alone
                a_k = 0.0
                c_k = 0.0
            piv = dia - a_k * cprev
            if not piv > 0.0:
                # no usable pivot (no flow, no Poiseuille term, or a sign the pattern
                # does not support): the node keeps its pressure this sweep
                act[k] = True
                cpr[k] = 0.0
                dpr[k] = 0.0
                cprev = 0.0
                dprev = 0.0
                continue
            inv = 1.0 / piv
            cprev = c_k * inv
            dprev = (-N - a_k * dprev) * inv
            cpr[k] = cprev
            dpr[k] = dprev
        xv = dpr[m - 1]
        x[m - 1] = xv
        for k in range(m - 2, -1, -1):
            xv = dpr[k] - cpr[k] * xv
            x[k] = xv
        for k in range(m):
            idx = base + k + 1
            if flag[idx]:
                dlt[idx - o] = x[k]
            elif not act[k]:
                v = p[idx] + omega * x[k]
                if cav and v < 0.0:
                    v = 0.0
                p[idx] = v
    for i in range(1, n_i - 1):
        for j in range(1, n_j - 1):
            kk = i * n_j + j
            d = dlt[kk] - 0.25 * (dlt[kk - 1] + dlt[kk + 1] + dlt[kk - n_j] + dlt[kk + n_j])
            if d != 0.0 and not (cav and (f[o + kk] < -1e299 or (p[o + kk] <= 0.0 and not flag[o + kk]))):
                v = p[o + kk] + omega_d * d
                if cav and v < 0.0:
                    v = 0.0
                p[o + kk] = v
