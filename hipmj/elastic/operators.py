"""Deformation operators: the surface deformation w (m) of the bearing from the film
pressure p (Pa), on every multigrid level of a hipmj.grid.CupGrid.

The interface (docs/architecture.md, "Elastic surfaces"): `is_rigid`, `levels`,
`apply(level, p, w)` (w[:] = deformation at the nodes of `level`; p and w flat float64
arrays of length ni * nj, row i = theta node, column j = phi node), `diagonal(level)`
(dw_k / dp_k, m/Pa). Sign: w >= 0 where p >= 0 moves the surfaces apart, h = c - e.e_r + w.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernels


class DeformationOperator:
    """Base class. Subclasses fill `apply` and `diagonal`; workspaces are made in __init__."""

    is_rigid = False

    def __init__(self, grid):
        self.grid = grid
        self.levels = int(grid.levels)
        self._sizes = [(int(grid.ni[l]), int(grid.nj[l])) for l in range(self.levels)]

    def size(self, level: int) -> int:
        ni, nj = self._sizes[level]
        return ni * nj

    def apply(self, level: int, p: np.ndarray, w: np.ndarray) -> None:  # pragma: no cover
        raise NotImplementedError

    def diagonal(self, level: int) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def coupling(self, level: int) -> np.ndarray:
        """dw_{k+-1} / dp_k (m/Pa), the along-phi neighbour influences; zero for local models."""
        if not hasattr(self, "_no_coupling"):
            self._no_coupling = [np.zeros(self.size(l)) for l in range(self.levels)]
            for z in self._no_coupling:
                z.setflags(write=False)
        return self._no_coupling[level]

    def theta_coupling(self, level: int):
        """(to_next, to_prev), each (ni * nj,) m/Pa: dw at theta row i + 1 (to_next) and at row
        i - 1 (to_prev), same phi, per unit pressure at node (i, j); zero for local models (the
        preconditioner of hipmj.reynolds.transient reads them beside `coupling`)."""
        if not hasattr(self, "_no_theta_coupling"):
            z = [np.zeros(self.size(l)) for l in range(self.levels)]
            for a in z:
                a.setflags(write=False)
            self._no_theta_coupling = [(a, a) for a in z]
        return self._no_theta_coupling[level]

    def memory_bytes(self) -> int:
        """Bytes of precomputed kernel data over all levels."""
        return 0


class RigidOperator(DeformationOperator):
    """"none": rigid surfaces, w = 0 (the solver takes its rigid path when is_rigid)."""

    is_rigid = True

    def __init__(self, grid):
        super().__init__(grid)
        self._zero = [np.zeros(self.size(l)) for l in range(self.levels)]
        for z in self._zero:
            z.setflags(write=False)

    def apply(self, level, p, w):
        w[:] = 0.0

    def diagonal(self, level):
        return self._zero[level]


class ColumnOperator(DeformationOperator):
    """"constrained-column": a thin soft liner of thickness t on a rigid backing,
    w = (1 + nu)(1 - 2 nu) / ((1 - nu) E) * t * p at each node (local; no spreading)."""

    def __init__(self, grid, compliance_m_per_Pa: float):
        super().__init__(grid)
        self.compliance_m_per_Pa = float(compliance_m_per_Pa)
        self._diag = [np.full(self.size(l), self.compliance_m_per_Pa) for l in range(self.levels)]
        for d in self._diag:
            d.setflags(write=False)

    def apply(self, level, p, w):
        kernels.column_apply(self.compliance_m_per_Pa, p, w)

    def diagonal(self, level):
        return self._diag[level]


def column_compliance(E_Pa: float, nu: float, t_m: float) -> float:
    """Constrained-column compliance (1 + nu)(1 - 2 nu) t / ((1 - nu) E), m/Pa."""
    return (1.0 + nu) * (1.0 - 2.0 * nu) * t_m / ((1.0 - nu) * E_Pa)


#: levels with at most this many nodes apply the half-space operator as a dense matrix
#: (HalfSpaceOperator): below it the transform path's fixed cost (two FFT calls, copies)
#: is most of an apply (measured at 128 x 128, shared 2-core machine: 16-17 us per apply
#: on the 5 x 5 and 9 x 9 levels, ~300 applies per solve, against ~1-2 us dense; session 11,
#: the 17 x 17 level (289 nodes, 0.67 MB dense): 55-71 us by the transform, 25-36 us dense;
#: the 33 x 33 level stays a transform, 96-127 us against 345-364 us dense)
DENSE_MAX_NODES = 300


#: the band tolerance of the half-space kernel: per phi frequency f the theta kernel K_f(i, k)
#: decays like exp(-f |theta_i - theta_k| / sin theta) away from the diagonal; entries below
#: BAND_TOL times the largest self-influence are dropped where that leaves a band cheaper
#: than the full sum. The apply then costs O(N^2 log N) instead of O(N^3); its error is
#: below 2 BAND_TOL of the largest deformation (tests/test_elastic.py), some 1e5 below the
#: grid's discretisation error (scripts/bench_elastic.py measures both)
BAND_TOL = 1e-8

#: the storage type of the transformed kernel (keo and the bands; the FFTs, the sums and w
#: stay float64): float32 halves the kernel's memory (2.0 instead of 3.9 MB at 128 x 128),
#: which the theta sums stream once per apply; its rounding (2^-24 per entry) moves w by less
#: than KERNEL_F32_ERROR of its largest value (tests/test_elastic.py), 200 times below the
#: elastic steps' CG tolerance (massless_ehl.STEP_CG_TOL) and far below the film's
#: discretisation error. `hipmj compare` runs both models in parallel processes, which on the
#: 2-core machine slow each other by 1.5x (shared cache and memory bandwidth): there the
#: float32 kernel takes 8 % less wall per model (docs/bench_gait.md, session 11). float64
#: gives the exact operator (the 1e-12 direct-sum tests).
KERNEL_DTYPE = np.float32
#: the bound on float32 storage's effect on w, relative to max |w| (measured on every level
#: of 32 to 256: at most 8.7e-9)
KERNEL_F32_ERROR = 5e-8


def band_widths(khat: np.ndarray, tol: float):
    """Per frequency f the band b_f: the largest |i - k| with |K_f(i, k)| > tol * max_i
    K_0(i, i), from the rows i < h of khat (F, h, n) (the others follow by the mirror
    theta -> pi - theta, which keeps |i - k|); and f0, the first frequency from which every
    band is cheaper than the even and odd parts (2 b_f + 1 < h). Returns (band, f0)."""
    F, h, n = khat.shape
    ref = tol * float(np.max(np.abs([khat[0, i, i] for i in range(h)])))
    dist = np.abs(np.arange(h)[:, None] - np.arange(n)[None, :])
    band = np.empty(F, np.int64)
    for f in range(F):
        big = np.abs(khat[f]) > ref
        band[f] = int(dist[big].max()) if big.any() else 0
    cheap = 2 * band + 1 < h
    f0 = F
    while f0 > 0 and cheap[f0 - 1]:
        f0 -= 1
    return band, f0


class HalfSpaceOperator(DeformationOperator):
    """"half-space": w = 1 / (pi E*) int p / chord dA over the cup surface (elastic
    half-space with the reduced modulus E*, chord distances on the sphere of radius Rc).

    Per level the influence coefficients K(theta_i, theta_k, |phi offset|) (kernels.py)
    are embedded in an even circulant of length L = 2 M along phi (M intervals; the phi
    range is pi, not periodic, so this is a zero-padded linear convolution); their real
    transform K_f(i, k) (F = M + 1 frequencies) is symmetric under the mirror theta -> pi -
    theta, K_f(i, k) = K_f(ni-1-i, ni-1-k), so only its even and odd parts for the rows
    i < h = (ni + 1) / 2 are stored, keo[f, i] = [Ke(i, :h) | Ko(i, :ni - h)]
    (kernels.theta_sum_even_odd) for the low frequencies f < f0. From f0 on, K_f is banded
    to BAND_TOL (`band_tol`; band_widths): the band |i - k| <= b_f of every row is stored
    (kernels.theta_sum_banded), b_f ~ 1 / f. apply(): real FFT of each theta row of p along
    phi, per frequency the theta sum (even and odd parts below f0, the band above),
    inverse FFT: O(N^2 log N) per apply (O(N^3) with band_tol = 0, the exact operator), no
    allocation. Levels of at most DENSE_MAX_NODES nodes: the same operator as a dense matrix
    (built from the transform path), one matrix-vector product per apply.

    backend: "numba" (the theta sum as one numba loop; the default: measured fastest,
    scripts/bench_elastic.py) or "numpy-blas" (the same sum as a batched BLAS matmul with
    four right-hand sides per frequency, twice the products; with the float32 kernel numpy
    converts it to float64 per call, an allocation). kernel_dtype: the storage of the
    transformed kernel (KERNEL_DTYPE).
    """

    BACKENDS = ("numba", "numpy-blas")

    def __init__(self, grid, Rc_m: float, E_star_Pa: float, backend: str = "numba",
                 band_tol: float = BAND_TOL, kernel_dtype=KERNEL_DTYPE):
        super().__init__(grid)
        if backend not in self.BACKENDS:
            raise ValueError(f"backend must be one of {self.BACKENDS}, got {backend!r}")
        if not (0.0 <= band_tol < 1e-3):
            raise ValueError(f"band_tol must lie in [0, 1e-3), got {band_tol!r}")
        kernel_dtype = np.dtype(kernel_dtype)
        if kernel_dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
            raise ValueError(f"kernel_dtype must be float32 or float64, got {kernel_dtype}")
        self.kernel_dtype = kernel_dtype
        self.backend = backend
        self.band_tol = float(band_tol)
        self.Rc_m = float(Rc_m)
        self.E_star_Pa = float(E_star_Pa)
        self.scale = 1.0 / (np.pi * self.E_star_Pa)
        self._keo, self._diag, self._pad, self._phat, self._what, self._wpad = [], [], [], [], [], []
        self._z, self._zz, self._ww, self._coupling, self._band = [], [], [], [], []
        for l in range(self.levels):
            ni, nj = self._sizes[l]
            M = nj - 1
            L = 2 * M
            F = M + 1
            h = (ni + 1) // 2                             # rows kept: the mirror theta -> pi - theta gives the rest
            m = ni - h
            khat = np.empty((F, h, ni))
            circ = np.zeros((ni, L))
            chunk = min(h, 32)                            # field rows per numba call
            coef = np.empty((chunk, ni, M + 1))
            st, ct = self._trig(l)
            for i0 in range(0, h, chunk):
                i1 = min(h, i0 + chunk)
                kernels.influence_rows(self.Rc_m, st[i0:i1], ct[i0:i1], st, ct,
                                       float(grid.dtheta[l]), float(grid.dphi[l]), M, coef[:i1 - i0])
                for i in range(i0, i1):
                    kernels.circulant_rows(coef[i - i0], L, circ)
                    khat[:, i, :] = (self.scale * np.fft.rfft(circ, axis=1).real).T
            # the band of each frequency, and the first frequency f0 from which every band
            # is cheaper than the even and odd parts (2 b + 1 < h products per row)
            band, f0 = band_widths(khat, self.band_tol)
            # frequencies f < f0: even and odd parts in theta (kernels.theta_sum_even_odd)
            keo = np.empty((f0, h, ni), kernel_dtype)
            mirror = khat[:f0, :, ni - 1:ni - 1 - m:-1]   # K_f(i, ni-1-k), k < m
            keo[:, :, :m] = 0.5 * (khat[:f0, :, :m] + mirror)
            keo[:, :, h:] = 0.5 * (khat[:f0, :, :m] - mirror)
            if h > m:
                keo[:, :, m] = khat[:f0, :, m]
            # frequencies f >= f0: the band |i - k| <= b of every row (kernels.theta_sum_banded)
            ptr = np.zeros(F + 1, np.int64)
            ptr[f0 + 1:] = np.cumsum(ni * (2 * band[f0:] + 1))
            vals = np.zeros(int(ptr[-1]), kernel_dtype)
            for f in range(f0, F):
                b = int(band[f])
                width = 2 * b + 1
                for i in range(ni):
                    lo, hi = max(0, i - b), min(ni, i + b + 1)
                    o = int(ptr[f]) + i * width - (i - b)
                    # rows i >= h by the mirror: K_f(i, k) = K_f(ni-1-i, ni-1-k)
                    vals[o + lo:o + hi] = (khat[f, i, lo:hi] if i < h
                                           else khat[f, ni - 1 - i, ni - 1 - lo:(ni - 1 - hi if hi < ni else None):-1])
            del khat
            self._band.append((vals, ptr, band.astype(np.int64), f0))
            diag = np.empty((ni, nj))
            for i in range(ni):
                diag[i, :] = self.scale * kernels.influence(self.Rc_m, st[i], ct[i], st[i], ct[i],
                                                            float(grid.dtheta[l]), float(grid.dphi[l]), 1.0, 0.0)
            d = diag.ravel()
            d.setflags(write=False)
            cpl = np.empty((ni, nj))
            for i in range(ni):
                cpl[i, :] = self.scale * kernels.influence(self.Rc_m, st[i], ct[i], st[i], ct[i],
                                                           float(grid.dtheta[l]), float(grid.dphi[l]),
                                                           math.cos(float(grid.dphi[l])), math.sin(float(grid.dphi[l])))
            cp = cpl.ravel()
            cp.setflags(write=False)
            self._keo.append(keo)
            self._diag.append(d)
            self._coupling.append(cp)
            self._pad.append(np.zeros((ni, L)))           # p zero-padded along phi (rows: theta)
            self._phat.append(np.empty((ni, F), complex))
            self._what.append(np.empty((ni, F), complex))
            self._wpad.append(np.empty((ni, L)))
            self._z.append(np.empty((2, ni)))
            self._zz.append(np.zeros((f0, ni, 4)))        # numpy-blas: the right-hand sides
            self._ww.append(np.zeros((f0, h, 4)))
        # the small coarse levels: the dense influence matrix (from the transform path, one
        # apply per unit pulse), one BLAS matrix-vector product per apply
        self._dense = [None] * self.levels
        for l in range(self.levels):
            n = self.size(l)
            if n <= DENSE_MAX_NODES:
                Kd = np.empty((n, n))
                e = np.zeros(n)
                for k in range(n):
                    e[k] = 1.0
                    self._apply_transform(l, e, Kd[:, k])
                    e[k] = 0.0
                self._dense[l] = Kd

    def _trig(self, level):
        g = self.grid
        o, n = int(g.theta_offset[level]), int(g.ni[level])
        return np.ascontiguousarray(g.sin_theta[o:o + n]), np.ascontiguousarray(g.cos_theta[o:o + n])

    def coefficients(self, level: int) -> np.ndarray:
        """K[i, k, d] (m) for |phi offset| d = 0..M (allocates ni * ni * nj; small grids, tests)."""
        ni, nj = self._sizes[level]
        st, ct = self._trig(level)
        out = np.empty((ni, ni, nj))
        kernels.influence_rows(self.Rc_m, st, ct, st, ct, float(self.grid.dtheta[level]),
                               float(self.grid.dphi[level]), nj - 1, out)
        return out

    def apply(self, level, p, w):
        Kd = self._dense[level]
        if Kd is not None:
            np.dot(Kd, p, out=w)
            return
        self._apply_transform(level, p, w)

    def _apply_transform(self, level, p, w):
        ni, nj = self._sizes[level]
        pad, phat, what = self._pad[level], self._phat[level], self._what[level]
        pad[:, :nj] = p.reshape(ni, nj)                   # columns nj.. stay 0 (the padding)
        np.fft.rfft(pad, axis=1, out=phat)
        keo = self._keo[level]
        if self.backend == "numba":
            kernels.theta_sum_even_odd(keo, phat, what, self._z[level])
        else:
            kernels.even_odd_columns(phat, keo.shape[1], self._z[level], self._zz[level])
            np.matmul(keo, self._zz[level], out=self._ww[level])
            kernels.even_odd_rows(self._ww[level], what)
        vals, ptr, band, f0 = self._band[level]
        kernels.theta_sum_banded(vals, ptr, band, f0, phat, what, self._z[level])
        wpad = self._wpad[level]
        np.fft.irfft(what, n=wpad.shape[1], axis=1, out=wpad)
        w.reshape(ni, nj)[:] = wpad[:, :nj]

    def diagonal(self, level):
        return self._diag[level]

    def coupling(self, level):
        """(ni * nj,) dw_{k-1} / dp_k = dw_{k+1} / dp_k (m/Pa): the influence of node k on its
        two phi neighbours (equal by the kernel's evenness in phi)."""
        return self._coupling[level]

    def theta_coupling(self, level):
        """(to_next, to_prev), (ni * nj,) m/Pa each: the influence of node (i, j) on the nodes
        (i + 1, j) and (i - 1, j) (0 where that row is off the grid); computed on first use."""
        if not hasattr(self, "_theta_coupling"):
            self._theta_coupling = [None] * self.levels
        if self._theta_coupling[level] is None:
            ni, nj = self._sizes[level]
            st, ct = self._trig(level)
            dth, dph = float(self.grid.dtheta[level]), float(self.grid.dphi[level])
            nxt, prv = np.zeros((ni, nj)), np.zeros((ni, nj))
            for i in range(ni):
                if i + 1 < ni:
                    nxt[i, :] = self.scale * kernels.influence(self.Rc_m, st[i + 1], ct[i + 1], st[i], ct[i],
                                                               dth, dph, 1.0, 0.0)
                if i > 0:
                    prv[i, :] = self.scale * kernels.influence(self.Rc_m, st[i - 1], ct[i - 1], st[i], ct[i],
                                                               dth, dph, 1.0, 0.0)
            pair = (nxt.ravel(), prv.ravel())
            for a in pair:
                a.setflags(write=False)
            self._theta_coupling[level] = pair
        return self._theta_coupling[level]

    def band_fraction(self, level: int = 0) -> float:
        """The kernel entries kept on `level`, as a fraction of the even-and-odd sum over
        every frequency (1.0 with band_tol = 0)."""
        ni, nj = self._sizes[level]
        h, F = (ni + 1) // 2, nj
        vals, _, _, f0 = self._band[level]
        return (f0 * h * ni + vals.size) / (F * h * ni)

    def memory_bytes(self):
        return int(sum(k.nbytes for k in self._keo) + sum(b[0].nbytes for b in self._band)
                   + sum(d.nbytes for d in self._dense if d is not None))
