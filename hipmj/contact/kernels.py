"""Numba kernels of the rough-surface models: the Greenwood-Tripp integrals F_n(t), the
asperity pressure and its force/friction integrals over the cup, the Patir-Cheng flow factors.

Everything here takes plain arrays and scalars (SI: metres, pascals, newtons; vectors in the
cup grid frame) and allocates nothing.

Greenwood-Tripp integral (Greenwood & Tripp 1970/71, Gaussian summit heights, t = h / sigma)::

    F_n(t) = 1/sqrt(2 pi) int_t^inf (s - t)^n exp(-s^2 / 2) ds
           = Gamma(n + 1)/sqrt(2 pi) exp(-t^2 / 4) D_{-n-1}(t)   (parabolic cylinder function)

``gt_integral(n, t, coef)`` evaluates it from a piecewise Chebyshev fit of log F_n on
[FIT_T_LO, FIT_T_HI] (intervals of FIT_WIDTH, degree FIT_DEGREE; ``coef`` is built once by
``hipmj.contact.greenwood_tripp.chebyshev_table(n)``) and from the two asymptotic series
outside it (30 terms each). Relative error, measured against 40-digit mpmath values of the
parabolic-cylinder form for n = 2 and 5/2: below 3e-14 on [-10, 10] and below 2e-14 for
|t| in [10, 30] (``tests/test_contact_gt.py`` asserts < 1e-10 against scipy quad).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Fit range of log F_n (t = h / sigma) and its pieces.
FIT_T_LO = -10.0
FIT_T_HI = 10.0
FIT_WIDTH = 1.0
FIT_DEGREE = 12
FIT_PIECES = int(round((FIT_T_HI - FIT_T_LO) / FIT_WIDTH))
#: Terms of the asymptotic series outside the fit range (|t| >= 10).
TAIL_TERMS = 30


@njit(cache=True)
def gt_upper_tail(n, t):
    """F_n(t) for large positive t: Gamma(n+1)/sqrt(2 pi) exp(-t^2/2) t^-(n+1)
    sum_k (-1)^k (n+1)_(2k) / (k! (2 t^2)^k) (the large-argument series of D_{-n-1})."""
    if 0.5 * t * t > 745.2:          # exp underflows: F_n(t) < 5e-324
        return 0.0
    x = 1.0 / (2.0 * t * t)
    term = 1.0
    s = 1.0
    for k in range(1, TAIL_TERMS):
        term *= -(n + 2 * k - 1) * (n + 2 * k) * x / k
        s += term
    return math.exp(math.lgamma(n + 1.0) - 0.5 * t * t - (n + 1.0) * math.log(t)) / math.sqrt(2.0 * math.pi) * s


@njit(cache=True)
def gt_lower_tail(n, t):
    """F_n(t) for large negative t (a = -t): a^n sum_k C(n, 2k) (2k - 1)!! a^-2k, the moments
    of (s + a)^n over the Gaussian (the part below s = -a is exponentially small)."""
    a = -t
    x = 1.0 / (a * a)
    term = 1.0
    s = 1.0
    for k in range(1, TAIL_TERMS):
        # C(n, 2k) (2k-1)!! / (C(n, 2k-2) (2k-3)!!) = (n-2k+2)(n-2k+1) / (2k (2k-1)) * (2k-1)
        term *= (n - 2 * k + 2) * (n - 2 * k + 1) / (2.0 * k) * x
        s += term
    return a ** n * s


@njit(cache=True)
def gt_integral(n, t, coef):
    """Greenwood-Tripp integral F_n(t) (dimensionless), t = h / sigma; ``coef`` the
    (FIT_PIECES, FIT_DEGREE + 1) Chebyshev table of log F_n for this n."""
    if t >= FIT_T_HI:
        return gt_upper_tail(n, t)
    if t < FIT_T_LO:
        return gt_lower_tail(n, t)
    i = int((t - FIT_T_LO) / FIT_WIDTH)
    if i >= FIT_PIECES:
        i = FIT_PIECES - 1
    x = 2.0 * (t - (FIT_T_LO + i * FIT_WIDTH)) / FIT_WIDTH - 1.0
    # Clenshaw recurrence for sum_k c_k T_k(x)
    b1 = 0.0
    b2 = 0.0
    for k in range(FIT_DEGREE, 0, -1):
        b0 = 2.0 * x * b1 - b2 + coef[i, k]
        b2 = b1
        b1 = b0
    return math.exp(x * b1 - b2 + coef[i, 0])


@njit(cache=True)
def gt_integral_many(n, t, coef, out):
    """F_n at every entry of the flat array t (into out)."""
    for k in range(t.shape[0]):
        out[k] = gt_integral(n, t[k], coef)


@njit(cache=True)
def asperity_pressure_field(h, sigma, k_Pa, coef52, out):
    """Greenwood-Tripp asperity pressure p_a = k_Pa F_5/2(h / sigma) (Pa) at every node of the
    flat gap field h (m); k_Pa = K E' (``GreenwoodTripp.k_Pa``)."""
    inv = 1.0 / sigma
    for k in range(h.shape[0]):
        out[k] = k_Pa * gt_integral(2.5, h[k] * inv, coef52)


@njit(cache=True)
def asperity_state(h_rigid, w, sigma, k_Pa, coef52, coef32, q, dq):
    """Greenwood-Tripp asperity pressure q = k_Pa F_5/2(h / sigma) (Pa) and its stiffness
    dq = -dq/dh = (5/2) k_Pa F_3/2(h / sigma) / sigma (Pa/m, >= 0; dF_n/dt = -n F_(n-1)) at the
    gap h = h_rigid + w (m) of every node (flat fields of one level; no temporary)."""
    inv = 1.0 / sigma
    for k in range(w.shape[0]):
        t = (h_rigid[k] + w[k]) * inv
        f = gt_integral(2.5, t, coef52)
        q[k] = k_Pa * f
        # F_3/2 < 1e-297 wherever F_5/2 underflows: no stiffness there
        dq[k] = 2.5 * k_Pa * inv * gt_integral(1.5, t, coef32) if f > 0.0 else 0.0


@njit(cache=True)
def project_gap(h_rigid, w, h_min):
    """w = max(w, h_min - h_rigid) in place: the gap h_rigid + w no smaller than h_min (m)."""
    for k in range(w.shape[0]):
        lo = h_min - h_rigid[k]
        if w[k] < lo:
            w[k] = lo


@njit(cache=True)
def deformation_residual(w, kq, D, dq, R):
    """R = w - kq (m; kq = K (p + q)); returns (max |R|, max D dq): the residual of the
    relation w = K (p + p_a(h)) and the largest D-scaled asperity stiffness."""
    rn = 0.0
    touch = 0.0
    for k in range(w.shape[0]):
        r = w[k] - kq[k]
        R[k] = r
        if abs(r) > rn:
            rn = abs(r)
        s = D[k] * dq[k]
        if s > touch:
            touch = s
    return rn, touch


@njit(cache=True)
def step_into(w, lam, dw, out):
    """out = w + lam dw."""
    for k in range(w.shape[0]):
        out[k] = w[k] + lam * dw[k]


@njit(cache=True)
def max_abs_difference(a, b):
    """max |a - b| over two flat arrays."""
    m = 0.0
    for k in range(a.shape[0]):
        d = abs(a[k] - b[k])
        if d > m:
            m = d
    return m


@njit(cache=True)
def asperity_integrals(n_i, n_j, st, ct, sp, cp, dt, dp, Rc, e, h, ut, up, sigma, k_Pa, area_k,
                       mu_boundary, coef52, coef2, out):
    """Asperity load, boundary friction and real contact area over the cup, from the gap field.

    h (n_i * n_j,) m: the film gap at the nodes (the one h field of the solver: rigid gap plus
    deformation); ut, up the sliding velocity of the head surface (m/s, e_theta / e_phi parts).
    Asperity pressure p_a = k_Pa F_5/2(h / sigma) (Greenwood & Tripp), boundary shear
    mu_boundary p_a against the sliding direction, real area fraction area_k F_2(h / sigma)
    (area_k = pi^2 (eta beta sigma)^2). Trapezoidal weights in theta and phi, Rc^2 sin(theta).

    out[0:3] asperity normal force on the head (N, grid frame, = -int p_a e_r dA),
    out[3:6] boundary friction on the head (N), out[6] asperity load int p_a dA (N, scalar),
    out[7] real contact area (m^2), out[8] largest p_a (Pa), out[9] share of nodes with
    F_5/2(h / sigma) > 1e-12 (asperities touching), out[10:13] torque of the boundary friction
    about the head centre (N m; arm (Rc - h) e_r - e as in the fluid shear torque, e (3,) m the
    eccentricity).
    """
    for k in range(13):
        out[k] = 0.0
    w0 = dt * dp * Rc * Rc
    inv = 1.0 / sigma
    n_in = 0
    for i in range(n_i):
        wi = 0.5 if (i == 0 or i == n_i - 1) else 1.0
        s = st[i]
        cth = ct[i]
        for j in range(n_j):
            idx = i * n_j + j
            t = h[idx] * inv
            f52 = gt_integral(2.5, t, coef52)
            if f52 <= 1e-300:
                continue
            if f52 > 1e-12:
                n_in += 1
            wj = 0.5 if (j == 0 or j == n_j - 1) else 1.0
            da = wi * wj * w0 * s
            pa = k_Pa * f52
            if pa > out[8]:
                out[8] = pa
            erx = s * cp[j]
            ery = s * sp[j]
            w = da * pa
            out[0] -= w * erx
            out[1] -= w * ery
            out[2] -= w * cth
            out[6] += w
            out[7] += da * area_k * gt_integral(2.0, t, coef2)
            u = math.sqrt(ut[idx] * ut[idx] + up[idx] * up[idx])
            if u > 0.0:
                tx = (ut[idx] * cth * cp[j] - up[idx] * sp[j]) / u
                ty = (ut[idx] * cth * sp[j] + up[idx] * cp[j]) / u
                tz = (-ut[idx] * s) / u
                fx = -mu_boundary * w * tx
                fy = -mu_boundary * w * ty
                fz = -mu_boundary * w * tz
                out[3] += fx
                out[4] += fy
                out[5] += fz
                rh = Rc - h[idx]
                ax = rh * erx - e[0]
                ay = rh * ery - e[1]
                az = rh * cth - e[2]
                out[10] += ay * fz - az * fy
                out[11] += az * fx - ax * fz
                out[12] += ax * fy - ay * fx
    out[9] = n_in / (n_i * n_j)


# --------------------------------------------------------------------------- flow factors
#: Patir & Cheng (1978), pressure flow factor for isotropic roughness (gamma = 1):
#: phi_x = 1 - C exp(-r H), H = h / sigma, fitted for H > 0.5.
PC_PRESSURE_C = 0.90
PC_PRESSURE_R = 0.56
#: Patir & Cheng (1979), shear flow factor Phi_s for gamma = 1:
#: A1 H^a1 exp(-a2 H + a3 H^2) for H <= 5, A2 exp(-0.25 H) for H > 5.
PC_SHEAR_A1 = 1.899
PC_SHEAR_ALPHA1 = 0.98
PC_SHEAR_ALPHA2 = 0.92
PC_SHEAR_ALPHA3 = 0.05
PC_SHEAR_A2 = 1.126
PC_SHEAR_SWITCH_H = 5.0
#: Wu & Zheng (1989) contact factor phi_c = exp(-0.6912 + 0.782 H - 0.304 H^2 + 0.0401 H^3)
#: for 0 <= H < 3, 1 above (the share of the nominal gap open to flow).
WZ_CONTACT = (-0.6912, 0.782, -0.304, 0.0401)
WZ_CONTACT_SWITCH_H = 3.0


@njit(cache=True)
def pressure_flow_factor(H):
    """Patir & Cheng pressure flow factor phi_x = phi_y (isotropic, gamma = 1), H = h / sigma."""
    return 1.0 - PC_PRESSURE_C * math.exp(-PC_PRESSURE_R * H)


@njit(cache=True)
def shear_flow_factor(H):
    """Patir & Cheng shear flow factor Phi_s(H) (gamma = 1). In the average Reynolds
    equation the shear-flow term is (U1 - U2)/2 * sigma * d/dx[(Vr1 - Vr2) Phi_s(H)] with the
    variance ratios Vr_i = sigma_i^2 / sigma^2: it vanishes for two equally rough surfaces."""
    if H <= PC_SHEAR_SWITCH_H:
        return PC_SHEAR_A1 * H ** PC_SHEAR_ALPHA1 * math.exp(-PC_SHEAR_ALPHA2 * H + PC_SHEAR_ALPHA3 * H * H)
    return PC_SHEAR_A2 * math.exp(-0.25 * H)


@njit(cache=True)
def contact_flow_factor(H):
    """Wu & Zheng contact factor phi_c(H) (isotropic roughness): multiplies the Couette and
    squeeze terms in the mixed regime; 1 for H >= 3."""
    if H >= WZ_CONTACT_SWITCH_H:
        return 1.0
    a0, a1, a2, a3 = WZ_CONTACT
    return math.exp(a0 + H * (a1 + H * (a2 + H * a3)))


@njit(cache=True)
def flow_factor_fields(h, sigma, phi_x, phi_s, phi_c):
    """The three flow factors at every node of the flat gap field h (m)."""
    inv = 1.0 / sigma
    for k in range(h.shape[0]):
        H = h[k] * inv
        phi_x[k] = pressure_flow_factor(H)
        phi_s[k] = shear_flow_factor(H)
        phi_c[k] = contact_flow_factor(H)


def empty_out() -> np.ndarray:
    """The output buffer ``asperity_integrals`` fills (allocate once per solver)."""
    return np.zeros(13)
