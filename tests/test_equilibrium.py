"""Steady load balance (hipmj.equilibrium.steady_equilibrium) on coarse grids."""
from __future__ import annotations

import numpy as np
import pytest

from hipmj.config import GridSpec, SolverOptions
from hipmj.equilibrium import EquilibriumError, steady_equilibrium
from hipmj.film import FilmSolver, FilmState
from hipmj.grid import cup_apex

BETA = np.pi / 4
APEX = cup_apex(BETA)
C = 30e-6
OMEGA = np.array([0.0, 0.0, 1.0])          # rad/s about the grid z axis (in the rim plane)
TILT = np.array([0.0, 0.0, 1.0])


def _load(W):
    """Load of magnitude W (N) pointing into the cup, 10 deg off the apex towards +z."""
    g = np.deg2rad(10.0)
    return W * (np.cos(g) * APEX + np.sin(g) * TILT)


@pytest.fixture(scope="module")
def solver():
    return FilmSolver(grid=GridSpec(64, 64), options=SolverOptions())


def test_balances_load_to_1e6(solver):
    W = _load(400.0)
    eq = steady_equilibrium(solver, W, OMEGA)
    assert eq.relative_residual <= 1e-6
    # an independent cold solve at the returned e balances the load too
    fresh = FilmSolver(grid=GridSpec(64, 64), options=SolverOptions())
    r = fresh.solve(FilmState(eq.e_m, np.zeros(3), OMEGA), warm=False)
    res = r.force_N + r.friction_N + W
    assert np.linalg.norm(res) / np.linalg.norm(W) < 2e-6
    assert 0.0 < np.linalg.norm(eq.e_m) < C


def test_same_eccentricity_from_different_guesses(solver):
    W = _load(400.0)
    guesses = [None, 0.3 * C * APEX, 0.6 * C * (APEX + 0.3 * TILT) / np.linalg.norm(APEX + 0.3 * TILT),
               0.2 * C * np.array([0.0, 1.0, 0.0])]
    es = [steady_equilibrium(solver, W, OMEGA, e_guess_m=g).e_m for g in guesses]
    for e in es[1:]:
        assert np.linalg.norm(e - es[0]) < 1e-6 * C


def test_load_away_from_cup_raises(solver):
    with pytest.raises(EquilibriumError):
        steady_equilibrium(solver, -_load(400.0), OMEGA)


def test_eccentricity_grows_with_load(solver):
    e_prev = None
    norms = []
    for W in (50.0, 150.0, 400.0, 1000.0):
        eq = steady_equilibrium(solver, _load(W), OMEGA, e_guess_m=e_prev)
        e_prev = eq.e_m
        norms.append(np.linalg.norm(eq.e_m))
    assert np.all(np.diff(norms) > 0.0)
    assert norms[-1] < C
