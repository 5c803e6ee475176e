"""Shared helpers for the film-solver tests: direct access to the finest-level
discretisation (coefficients, sparse matrix, custom right-hand sides)."""
from __future__ import annotations

import numpy as np

import pytest
import scipy.sparse as sp

from hipmj.config import Fluid, Geometry, GridSpec, SolverOptions
from hipmj.film import SMOOTHER_MODES, FilmSolver, FilmState
from hipmj.grid import cup_apex
from hipmj.reynolds import kernels as K
from hipmj.reynolds.reference import linear_system, pressure_force

BETA = np.pi / 4
RC = Geometry().Rc_m
C = Geometry().c_m
MU = Fluid().mu_Pas
APEX = cup_apex(BETA)


def rotation(axis, angle):
    """Rotation matrix about unit `axis` by `angle` (Rodrigues)."""
    k = np.asarray(axis, float)
    k = k / np.linalg.norm(k)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * Kx + (1 - np.cos(angle)) * Kx @ Kx


def tilted_apex(deg, toward=(0.0, 0.0, 1.0)):
    """The apex direction rotated by `deg` degrees towards `toward` (unit vector)."""
    t = np.asarray(toward, float)
    t = t - (t @ APEX) * APEX
    t /= np.linalg.norm(t)
    g = np.deg2rad(deg)
    return np.cos(g) * APEX + np.sin(g) * t


def make_solver(n, m=None, **opt):
    kw = {}
    for k in ("velocity_model", "squeeze"):
        if k in opt:
            kw[k] = opt.pop(k)
    return FilmSolver(grid=GridSpec(n, n if m is None else m), options=SolverOptions(**opt), **kw)


def n0(solver):
    g = solver.grid
    return int(g.ni[0] * g.nj[0])


def assemble(solver, e, v=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
    """Assemble the coefficients and f0 of every level for a state through the solver's own
    code path (a solve; with zero velocity it is trivial: f0 = 0, p = 0)."""
    solver.solve(FilmState.of(e, v, omega), warm=False)


def mg_solve_custom(solver, f_fine, tol=1e-10, fmg=False, cav=None):
    """Run the kernels' multigrid on the assembled coefficients with a custom finest-level
    right-hand side f_fine (shape of the finest grid), from p = 0. Returns (p, status, cycles)."""
    g, o = solver.grid, solver.options
    N = n0(solver)
    solver.f0[:N] = np.asarray(f_fine, float).ravel()
    solver.p[:] = 0.0
    s = solver._scratch
    status, cycles, rel, work = K.mg_solve(
        g.levels, g.ni, g.nj, g.node_offset, solver.p, solver.f, solver.f0, solver.aE, solver.aW,
        solver.aN, solver.aS, solver.r, solver.pold, o.cavitation if cav is None else cav,
        SMOOTHER_MODES[o.smoother], o.pre_sweeps, o.post_sweeps, 1 if o.cycle == "V" else 2,
        o.coarse_sweeps, tol, o.max_cycles, fmg, solver._history, solver._cnt,
        s[0], s[1], solver._act, solver._fac, s[2])
    return solver.p[:N].reshape(g.shape).copy(), status, cycles


def sparse_matrix(solver):
    """Finest-level A (rim rows = identity) as a CSR matrix, and f0 with zero rim."""
    return linear_system(solver)


def force_of(p, solver):
    """Pressure force -Rc^2 int p e_r sin t dt dp (trapezoid) of an arbitrary field p."""
    return pressure_force(p, solver)


def observed_orders(errors):
    e = np.asarray(errors, float)
    return np.log2(e[:-1] / e[1:])
