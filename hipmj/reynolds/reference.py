"""Reference forms of the discrete problem, for checks and benchmarks (not the time loop):
the finest level's linear system as a scipy sparse matrix, and the trapezoidal force of an
arbitrary pressure field with the same quadrature as kernels.film_integrals."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def linear_system(solver, scaled: bool = False):
    """(A, f) of the finest level after a solve/assembly: A (CSR) with identity rows on the
    rim, f = f0 with a zero rim. scaled: rows divided by the diagonal (for AMG/direct
    solvers that want O(1) entries)."""
    ni, nj = solver.grid.shape
    N = ni * nj
    aE, aW, aN, aS = (a[:N] for a in (solver.aE, solver.aW, solver.aN, solver.aS))
    idx = np.arange(N).reshape(ni, nj)
    inner = np.zeros((ni, nj), bool)
    inner[1:-1, 1:-1] = True
    k = idx[inner]
    b = idx[~inner]
    rows = np.concatenate([k, k, k, k, k, b])
    cols = np.concatenate([k, k + nj, k - nj, k + 1, k - 1, b])
    vals = np.concatenate([aE[k] + aW[k] + aN[k] + aS[k], -aE[k], -aW[k], -aN[k], -aS[k], np.ones(b.size)])
    A = sp.csr_matrix((vals, (rows, cols)), shape=(N, N))
    f = solver.f0[:N].copy()
    f[~inner.ravel()] = 0.0
    if scaled:
        d = A.diagonal()
        return (sp.diags(1.0 / d) @ A).tocsr(), f / d
    return A, f


def quadrature(solver):
    """Trapezoidal weights w (m^2, including sin(theta)) and e_r on the finest nodes."""
    g = solver.grid
    T, P = np.meshgrid(g.theta, g.phi, indexing="ij")
    w = np.ones(g.shape)
    w[0, :] *= 0.5
    w[-1, :] *= 0.5
    w[:, 0] *= 0.5
    w[:, -1] *= 0.5
    w *= g.dtheta[0] * g.dphi[0] * solver.geometry.Rc_m ** 2 * np.sin(T)
    er = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1)
    return w, er


def pressure_force(p, solver) -> np.ndarray:
    """-Rc^2 int p e_r sin(theta) dtheta dphi of an arbitrary field p (N, grid frame)."""
    w, er = quadrature(solver)
    return -np.einsum("ij,ijk->k", w * p, er)
