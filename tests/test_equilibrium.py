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


# ------------------------------------------------------------------ asperity contact in the balance
def test_steady_balance_includes_the_asperity_force():
    """Rough CoCrMo (Rq 0.3 um each, sigma 0.424 um), 32 x 32, omega_z = 2 rad/s: the load W
    that the film + asperities (+ their friction) carry at a chosen e* (lambda = 1 and 0, off
    the apex axis) is balanced again at e* from the default start, so the asperities carry
    their known share there (0.95 % and 3.1 % of the load, computed at e*); a solver without
    the contact model must put the head deeper (smaller hmin) for the same load."""
    from hipmj.config import Bearing, Contact, GridSpec
    from hipmj.contact.greenwood_tripp import GreenwoodTripp
    from hipmj.film import FilmSolver, FilmState
    from hipmj.grid import cup_apex
    gt = GreenwoodTripp.from_bearing(Bearing(material="mom", deformation="none",
                                             head_Rq_m=0.3e-6, cup_Rq_m=0.3e-6))
    rough = FilmSolver(grid=GridSpec(32, 32), contact=Contact(model="greenwood-tripp"), asperities=gt)
    smooth = FilmSolver(grid=GridSpec(32, 32))
    omega = np.array([0.0, 0.0, 2.0])
    d = cup_apex(np.pi / 4) + np.array([0.03, -0.02, 0.0])
    d /= np.linalg.norm(d)
    for lam, share_expected in ((1.0, 0.0095), (0.0, 0.031)):
        e_star = (30e-6 - lam * gt.sigma_m) * d
        r = rough.solve(FilmState(e_star, np.zeros(3), omega), warm=False)
        W = -(r.force_N + r.friction_N + r.contact_force_N + r.contact_friction_N)
        share = np.linalg.norm(r.contact_force_N) / np.linalg.norm(W)
        assert share == pytest.approx(share_expected, rel=0.02)
        eq = steady_equilibrium(rough, W, omega, penetration_m=10 * gt.sigma_m)
        assert eq.relative_residual < 1e-6
        assert np.linalg.norm(eq.e_m - e_star) < 1e-3 * gt.sigma_m       # 0.4 nm
        assert np.linalg.norm(eq.film.contact_force_N) / np.linalg.norm(W) == pytest.approx(share, rel=1e-3)
        if lam == 1.0:   # without the asperities the film alone must carry W: a thinner film
            eq0 = steady_equilibrium(smooth, W, omega)
            assert eq0.film.hmin_m < eq.film.hmin_m


def test_spherical_step_turns_the_tangential_part_about_the_cup_centre():
    """spherical_step: |e'| = |e| + lam s_r exactly, e' turned by lam |s_t| / |e| in the plane
    of e and s_t, and e' = e + lam s + O((lam |s|)^2 / |e|) (the Newton stays quadratic)."""
    from hipmj.equilibrium import spherical_step
    e = np.array([-18.2e-6, 21.4e-6, 4.7e-6])
    s = np.array([5.15e-6, 0.58e-6, 6.88e-6])
    u = e / np.linalg.norm(e)
    s_r = s @ u
    for lam in (1.0, 0.5, 1e-3):
        x = spherical_step(e, s, lam)
        assert abs(np.linalg.norm(x) - (np.linalg.norm(e) + lam * s_r)) < 1e-18
        ang = np.arccos(np.clip(x @ e / (np.linalg.norm(x) * np.linalg.norm(e)), -1, 1))
        assert ang == pytest.approx(lam * np.linalg.norm(s - s_r * u) / np.linalg.norm(e), rel=1e-7)
        assert abs(np.linalg.det(np.column_stack((e, s, x)))) < 1e-30    # in the plane of e and s
        assert np.linalg.norm(x - (e + lam * s)) <= (lam * np.linalg.norm(s)) ** 2 / np.linalg.norm(e)


def test_elastic_start_of_the_default_run_converges_in_a_few_newton_steps():
    """The default run's steady start (mom, 128 x 128, modified velocities, the gait's load at
    t = 0: 500 N, 28 deg off the apex): the film wants the head 8 um along the wall (the
    load's attitude) but only 0.13 um radially. With straight Cartesian steps and a Jacobian
    differenced on the film's scale (tangential force changes below the solve's error) this
    took 67 film solves, most of them failed line-search tries (session 10); in spherical
    coordinates 4 iterations and 17 solves."""
    from hipmj.config import load_config
    from hipmj.simulate import bearing_deformation, prepare
    cfg = load_config(overrides=("film.velocity_model='modified'", "output.rerun=false"))
    P = prepare(cfg, initial=False)
    W = P.loading.load(0.0) + P.hip.head_mass() * np.array(P.hip.gravity)
    s = FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver, "modified", False, cfg.contact,
                   deformation=bearing_deformation(cfg))
    eq = steady_equilibrium(s, W, P.loading.omega(0.0))
    assert eq.relative_residual < 1e-6
    assert eq.iterations <= 5
    assert np.linalg.norm(eq.e_m) == pytest.approx(29.874e-6, abs=2e-9)   # measured 29.87409 um
