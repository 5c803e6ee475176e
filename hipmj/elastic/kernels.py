"""numba kernels of the deformation operators (all per node, no Python loops per node).

Frame: the cup grid frame of hipmj.grid (theta polar angle from +z, phi azimuth). The
kernel of the elastic half-space on the cup surface is

    w(x_i) = 1 / (pi E*) * sum_j K_ij p_j,     K_ij = int_{cell j} dA / |x_i - x| (m),

with piecewise-constant pressure per node-centred cell (Rc dtheta by Rc sin(theta_j) dphi).
Near the source K_ij is Love's closed form for a uniformly loaded rectangle (Johnson,
Contact Mechanics, Sec. 3.7) evaluated in the source cell's tangent plane, with the field
point placed at the chord distance along the direction of its tangent-plane projection,
so that far from the source K_ij -> area_j / chord_ij (the chord correction; the plain
tangent projection would shrink distances beyond 90 degrees of arc to zero). K depends on (theta_i, theta_j, phi_i - phi_j)
only, and it is even in phi_i - phi_j.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _corner(u, v):
    """A primitive G(u, v) of 1/sqrt(u^2 + v^2) (d2G/du dv = 1/r), G(0, .) = G(., 0) = 0."""
    g = 0.0
    if u != 0.0:
        g += u * math.asinh(v / abs(u))
    if v != 0.0:
        g += v * math.asinh(u / abs(v))
    return g


@njit(cache=True)
def love_rectangle(x, y, a, b):
    """int over the rectangle |s| <= a, |t| <= b of ds dt / sqrt((x-s)^2 + (y-t)^2), metres.

    Love (1929) / Johnson (1985) Sec. 3.7: the surface displacement at (x, y) under a uniform
    unit pressure on the rectangle is this integral over pi E*.
    """
    return (_corner(x + a, y + b) - _corner(x - a, y + b)
            - _corner(x + a, y - b) + _corner(x - a, y - b))


@njit(cache=True)
def influence(Rc, st_i, ct_i, st_j, ct_j, dth, dph, cdp, sdp):
    """K (m) of the source cell at (theta_j, phi_j) on the node at (theta_i, phi_j + dphi).

    st, ct: sin and cos of the node angles; cdp, sdp: cos and sin of dphi. The field point
    is projected onto the source cell's tangent plane (x along e_theta_j, y along e_phi_j)
    and moved along that direction to the chord distance; Love's rectangle integral there.
    """
    # e_r_i in the source's local basis (e_theta_j, e_phi_j, e_r_j)
    xt = st_i * cdp * ct_j - ct_i * st_j
    yt = st_i * sdp
    x = Rc * xt
    y = Rc * yt
    # |e_r_i - e_r_j| from Cartesian differences: exactly 0 for the source node itself
    dx = st_i * cdp - st_j
    dz = ct_i - ct_j
    chord = Rc * math.sqrt(dx * dx + yt * yt + dz * dz)
    a = 0.5 * Rc * dth
    b = 0.5 * Rc * st_j * dph
    if b == 0.0:
        return 0.0  # a pole: the cell has no area
    r_t = math.sqrt(x * x + y * y)
    if chord == 0.0:
        return love_rectangle(0.0, 0.0, a, b)
    if r_t < 1e-9 * chord:
        # the antipode of the source (rim only): the tangent direction is undefined
        return 4.0 * a * b / chord
    # the field point at the chord distance along its tangent-plane direction
    s = chord / r_t
    return love_rectangle(s * x, s * y, a, b)


@njit(cache=True)
def influence_rows(Rc, sin_i, cos_i, sin_k, cos_k, dth, dph, M, out):
    """out[i, k, d] = K for field rows i (sin_i, cos_i), source rows k, phi offset d cells
    (d = 0..M)."""
    for i in range(sin_i.shape[0]):
        for k in range(sin_k.shape[0]):
            for d in range(M + 1):
                ang = d * dph
                out[i, k, d] = influence(Rc, sin_i[i], cos_i[i], sin_k[k], cos_k[k], dth, dph,
                                         math.cos(ang), math.sin(ang))


@njit(cache=True)
def circulant_rows(coef_i, L, out):
    """The even circulant embedding of one field row's coefficients along phi.

    coef_i: (n, M + 1) coefficients for offsets 0..M; out: (n, L) with L = 2 M:
    out[k, d] = coef[k, d] for d <= M and out[k, L - d] = coef[k, d] for 0 < d < M. The
    aliased offset +-M couples only the two phi-edge columns, where p = 0 (the rim).
    """
    n, m1 = coef_i.shape
    M = m1 - 1
    for k in range(n):
        for d in range(M + 1):
            out[k, d] = coef_i[k, d]
        for d in range(1, M):
            out[k, L - d] = coef_i[k, d]


@njit(cache=True)
def direct_apply(coef, scale, p, w):
    """w = scale * sum_k K p by direct summation (O(N^4); the reference for small grids).

    coef: (ni, ni, nj) coefficients by |phi offset|; p, w: (ni, nj) row-major, w overwritten.
    """
    ni, nj = p.shape
    for i in range(ni):
        for j in range(nj):
            s = 0.0
            for k in range(ni):
                for l in range(nj):
                    s += coef[i, k, abs(j - l)] * p[k, l]
            w[i, j] = scale * s


#: the theta sums' floating-point flags: reassociation lets LLVM vectorise the dot products
#: (summation order only; no finite-math assumptions)
_SUM_FLAGS = {"reassoc", "contract"}


@njit(cache=True)
def even_odd_parts(p_hat, f, h, z):
    """The even and odd parts in theta of column f of p_hat (n, F) complex: z[0] = re, z[1] =
    im of [pe(0..h-1) | po(0..n-h-1)], pe(k) = p(k) + p(n-1-k) (pe(m) = p(m) at the middle row
    of an odd n, m = n - h), po(k) = p(k) - p(n-1-k)."""
    n = p_hat.shape[0]
    m = n - h
    for k in range(m):
        a = p_hat[k, f]
        b = p_hat[n - 1 - k, f]
        z[0, k] = a.real + b.real
        z[1, k] = a.imag + b.imag
        z[0, h + k] = a.real - b.real
        z[1, h + k] = a.imag - b.imag
    if h > m:
        a = p_hat[m, f]
        z[0, m] = a.real
        z[1, m] = a.imag


@njit(cache=True, fastmath=_SUM_FLAGS)
def theta_sum_even_odd(keo, p_hat, w_hat, z):
    """Per phi frequency f the theta sum w_hat[:, f] = K_f p_hat[:, f] of a kernel with the
    mirror symmetry K_f(i, k) = K_f(n-1-i, n-1-k) (theta -> pi - theta), by its even and odd
    parts.

    With h = (n + 1) // 2, m = n - h and the even and odd parts pe, po of p (even_odd_parts),
    rows i < h give w(i) = Ke pe + Ko po and w(n-1-i) = Ke pe - Ko po with Ke(i, k) =
    (K(i, k) + K(i, n-1-k)) / 2 (K(i, m) at the middle column), Ko(i, k) = (K(i, k) -
    K(i, n-1-k)) / 2: half the products of the plain sum. keo: (F, h, n) real, keo[f, i] =
    [Ke(i, :h) | Ko(i, :m)]; p_hat, w_hat: (n, F) complex (theta rows, frequency columns);
    z: (2, n) workspace.
    """
    F, h, n = keo.shape
    m = n - h
    zr = z[0]
    zi = z[1]
    for f in range(F):
        even_odd_parts(p_hat, f, h, z)
        per, pei, por, poi = zr[:h], zi[:h], zr[h:], zi[h:]
        for i in range(h):
            row = keo[f, i, :h]
            er = 0.0
            ei = 0.0
            for k in range(h):
                er += row[k] * per[k]
                ei += row[k] * pei[k]
            row = keo[f, i, h:]
            o_r = 0.0
            o_i = 0.0
            for k in range(m):
                o_r += row[k] * por[k]
                o_i += row[k] * poi[k]
            w_hat[i, f] = complex(er + o_r, ei + o_i)
            if n - 1 - i != i:
                w_hat[n - 1 - i, f] = complex(er - o_r, ei - o_i)


@njit(cache=True, fastmath=_SUM_FLAGS)
def theta_sum_banded(vals, ptr, band, f0, p_hat, w_hat, z):
    """Per phi frequency f >= f0 the theta sum w_hat[:, f] = K_f p_hat[:, f] of a banded
    kernel: K_f(i, k) = 0 for |i - k| > band[f] (the entries dropped there are below the
    operator's band tolerance: HalfSpaceOperator). vals[ptr[f] + i * (2 b + 1) + (k - i + b)]
    = K_f(i, k) for every row i (b = band[f]; the entries outside the grid stay 0 and are
    skipped). p_hat, w_hat: (n, F) complex; z: (2, n) workspace. Frequencies f < f0 are left
    to theta_sum_even_odd."""
    n, F = p_hat.shape
    zr = z[0]
    zi = z[1]
    for f in range(f0, F):
        b = band[f]
        width = 2 * b + 1
        base = ptr[f]
        for k in range(n):
            zr[k] = p_hat[k, f].real
            zi[k] = p_hat[k, f].imag
        for i in range(n):
            lo = max(0, i - b)
            hi = min(n, i + b + 1)
            o = base + i * width - (i - b)
            row = vals[o + lo:o + hi]
            a = zr[lo:hi]
            c = zi[lo:hi]
            sr = 0.0
            si = 0.0
            for k in range(hi - lo):
                sr += row[k] * a[k]
                si += row[k] * c[k]
            w_hat[i, f] = complex(sr, si)


@njit(cache=True)
def even_odd_columns(p_hat, h, z, zz):
    """The right-hand sides of theta_sum_even_odd for a matrix product: zz[f, :, 0:2] =
    (re, im) of [pe | po] (rows i < h of w), zz[f, :, 2:4] = of [pe | -po] (rows n-1-i).
    p_hat: (n, F) complex; z: (2, n) workspace; zz: (F0, n, 4), the frequencies f < F0."""
    n = p_hat.shape[0]
    for f in range(zz.shape[0]):
        even_odd_parts(p_hat, f, h, z)
        for k in range(n):
            sign = 1.0 if k < h else -1.0
            zz[f, k, 0] = z[0, k]
            zz[f, k, 1] = z[1, k]
            zz[f, k, 2] = sign * z[0, k]
            zz[f, k, 3] = sign * z[1, k]


@njit(cache=True)
def even_odd_rows(ww, w_hat):
    """w_hat (n, F) complex from the products ww[f, i, :] = keo[f] @ zz[f] (F, h, 4) of
    even_odd_columns: row i from columns 0:2, row n-1-i from columns 2:4 (the frequencies
    f < F0 of ww (F0, h, 4))."""
    n = w_hat.shape[0]
    h = ww.shape[1]
    for i in range(h):
        for f in range(ww.shape[0]):
            w_hat[i, f] = complex(ww[f, i, 0], ww[f, i, 1])
            if n - 1 - i != i:
                w_hat[n - 1 - i, f] = complex(ww[f, i, 2], ww[f, i, 3])


@njit(cache=True)
def column_apply(compliance_m_per_Pa, p, w):
    """Constrained column: w = C p per node (C = (1 + nu)(1 - 2 nu) t / ((1 - nu) E), m/Pa)."""
    for k in range(p.shape[0]):
        w[k] = compliance_m_per_Pa * p[k]
