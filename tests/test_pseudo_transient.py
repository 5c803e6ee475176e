"""The steady elastic film by pseudo-transient continuation (hipmj.reynolds.pseudo_transient):
implicit film steps of the massless mode with a growing step and the force balance inside
each step, until the steady coupled residual is below the solver tolerance."""
import math

import numpy as np
import pytest

from hipmj.config import load_config
from hipmj.ehl import film_solver
from hipmj.equilibrium import CONTINUATION_MOES_M, steady_equilibrium
from hipmj.grid import cup_apex
from hipmj.reynolds.pseudo_transient import moes_M

A = cup_apex(math.pi / 4)
OMEGA = np.array([0.0, 0.0, 1.5])


def _solver(*extra):
    return film_solver(load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'") + extra))


def test_continuation_equals_the_fas_balance_where_both_converge():
    """mom, 0.5 Pa s, 1.5 kN along the apex, 1.5 rad/s, 32 x 32 (M = 10): the continuation from
    the Hertz start (159 steps) and the Newton on coupled FAS solves reach the same discrete
    film: both stop at the steady residual 1e-8 and the balance 1e-6 of the load, i.e. within
    ~1.5 mN / (dF/de ~ 1e9 N/m) = a few pm of the same head position. Measured: |de| = 3.7 pm,
    max |dp| = 8.4e-7 pmax, hmin 1e-6 apart."""
    W = 1500.0 * A
    s = _solver()
    assert moes_M(s, W, OMEGA) < CONTINUATION_MOES_M     # "auto" would take the Newton here
    fas = steady_equilibrium(s, W, OMEGA, method="newton")
    p_fas = fas.film.pressure_Pa
    pt = steady_equilibrium(s, W, OMEGA, method="continuation")
    assert pt.film.residual <= s.options.tol
    assert pt.relative_residual <= 1e-6
    assert np.linalg.norm(pt.e_m - fas.e_m) < 2e-11
    assert np.abs(pt.film.pressure_Pa - p_fas).max() < 1e-5 * p_fas.max()
    assert abs(pt.film.hmin_m - fas.film.hmin_m) < 1e-5 * fas.film.hmin_m


#: the synovial balance of mom, 500 N along the apex, 0.0025 Pa s, 1.5 rad/s on 128 x 128 (grid
#: frame, m): `hipmj equilibrium` ("auto": the continuation, M = 185; 749 film solves, ~4 min
#: on a shared 2-core 2.0 GHz Xeon) put the head here, hmin 19.0755 nm, pmax 33.53 MPa
E_SYNOVIAL_128 = np.array([-2.224499784398737e-05, 2.1678300431594297e-05, 0.0])


@pytest.mark.slow
def test_synovial_balance_holds_to_its_tolerance():
    """`hipmj equilibrium` (hipmj.api.equilibrium) at 0.0025 Pa s: mom, 500 N along the apex,
    1.5 rad/s, 64 x 64 (M = 185: "auto" takes the continuation; 32 x 32 closes the film at a
    node). The force balance fluid + friction + load = 0, integrated again from the returned
    film, to the balance tolerance 1e-6 of the load; the film's steady residual at or below the
    continuation's stall bound (1e-5; the solver tolerance 1e-8 where it gets there); the head
    where E_SYNOVIAL_64 (the film tests below) says, to 20 pm: the balance itself fixes e to
    0.5 pm (dF/de ~ 1e9 N/m: 1e-6 of the load), but the continuation stops at its stall bound,
    where the path taken matters (the float32 kernel storage, which moves the deformation by
    1e-8 of itself, moved e by 7.3 pm; session 10's float64 kernel gave 1e-16 m).
    Measured (session 10, float64 kernel): 952 film solves, residual 3.5e-8."""
    from hipmj.api import equilibrium
    from hipmj.reynolds.pseudo_transient import STALL_TOL
    cfg = load_config(overrides=("grid.n_theta=64", "grid.n_phi=64", "bearing.material='mom'",
                                 "fluid.mu_Pas=0.0025"))
    s = film_solver(cfg)
    W = 500.0 * A
    eq = equilibrium(cfg, load_N=W, omega_radps=OMEGA, solver=s)
    assert eq.method == "continuation"
    R = eq.film.force_N + eq.film.friction_N + W
    assert np.linalg.norm(R) <= 1e-6 * np.linalg.norm(W) * (1 + 1e-9)
    assert eq.relative_residual <= 1e-6
    assert eq.film.residual <= STALL_TOL
    assert eq.film.hmin_m > 0.0
    assert np.linalg.norm(eq.e_m - E_SYNOVIAL_64) < 2e-11


@pytest.mark.slow
def test_synovial_film_at_the_128_balance_carries_the_load_within_the_scatter_of_jin_dowson_fisher():
    """128 x 128, the set-up above: the film at the balance's head position E_SYNOVIAL_128
    (FilmSolver.solve_steady, "auto": FAS diverges there, 1.2e10 after 11 cycles; the
    continuation from the Hertz start at that e) carries the balanced load, |F + friction + W|
    < 1e-5 |W| (both at the steady residual 1e-8, the balance at 1e-6 of the load; a film that
    changed by more than a few pm of head position fails it), and its hmin against Jin, Dowson
    & Fisher (1997): the regression was fitted to full numerical solutions that scatter by
    20-30 %; this grid resolves the outlet constriction with about 2 cells, so the bound
    asserted is the physics one, a factor of 2 (0.5-2). Measured: 207 steps, 9.6e-7 of W, hmin
    19.0754 nm (the balance's 19.0755 nm) against 32.5 nm: 0.59 (64 x 64: 5.7 nm, 0.18, the
    constriction on one node; docs/validation_ehl.md)."""
    from hipmj.elastic.formulas import entraining_speed, equivalent_radius, jin_hmin
    from hipmj.film import FilmState
    cfg = load_config(overrides=("grid.n_theta=128", "grid.n_phi=128", "bearing.material='mom'",
                                 "fluid.mu_Pas=0.0025"))
    s = film_solver(cfg)
    W = 500.0 * A
    r = s.solve_steady(FilmState.of(E_SYNOVIAL_128, (0, 0, 0), OMEGA))
    assert r.method == "continuation"
    assert r.residual <= cfg.solver.tol
    assert np.linalg.norm(r.force_N + r.friction_N + W) < 1e-5 * np.linalg.norm(W)
    assert abs(r.hmin_m / 19.0755e-9 - 1.0) < 1e-3
    Rc, c = cfg.geometry.Rc_m, cfg.geometry.c_m
    h_jdf = jin_hmin(500.0, equivalent_radius(Rc - c, Rc), cfg.bearing.reduced_modulus_Pa, 0.0025,
                     entraining_speed(1.5, Rc - c))
    assert 0.5 < r.hmin_m / h_jdf < 2.0


def _against_dry_contact(cfg, s, eq, W_N):
    """(EHL pmax / dry pmax, EHL / dry second-moment contact radius) of the balance `eq` on
    solver s's grid, the dry contact of W_N along the apex with the same kernel."""
    from hipmj.elastic import formulas
    from hipmj.elastic.contact import dry_contact
    g = s.grid
    d = dry_contact(g, cfg.geometry.Rc_m, cfg.geometry.c_m, cfg.bearing.reduced_modulus_Pa, W_N, A)
    a_dry = formulas.moment_radius(d.pressure_Pa, g.theta, g.phi, A, cfg.geometry.Rc_m)
    a_ehl = formulas.moment_radius(eq.film.pressure_Pa, g.theta, g.phi, A, cfg.geometry.Rc_m)
    return eq.film.pmax_Pa / d.pmax_Pa, a_ehl / a_dry


def test_slow_rotation_approaches_the_dry_contact():
    """mom, 2 kN along the apex, 0.5 Pa s, omega 0.1 rad/s (M = 106, beyond the FAS balance),
    64 x 64: the EHL peak pressure within 5 % of the dry elastic contact on the same grid and
    kernel (hipmj.elastic.contact.dry_contact; 56.5 MPa, Hertz 52.6 MPa) and the pressure's
    second-moment radius within 25 % of the dry one (the hydrodynamic inlet adds a tail).
    Measured: pmax 0.972, radius 1.18 of the dry contact (at 0.5 rad/s, FAS: 0.899 and 1.56)."""
    cfg = load_config(overrides=("grid.n_theta=64", "grid.n_phi=64", "bearing.material='mom'"))
    s = film_solver(cfg)
    W = 2000.0 * A
    omega = np.array([0.0, 0.0, 0.1])
    eq = steady_equilibrium(s, W, omega)
    p_ratio, a_ratio = _against_dry_contact(cfg, s, eq, 2000.0)
    assert abs(p_ratio - 1.0) < 0.05
    assert 1.0 < a_ratio < 1.25


def test_slower_rotation_is_closer_to_the_dry_contact():
    """The case above at omega 0.05 rad/s (M = 178), 64 x 64, "auto" (the continuation from
    the Hertz start): the peak pressure within 1.5 % of the dry contact on the same grid and
    kernel and the second-moment radius within 15 % of the dry one, both closer than at
    0.1 rad/s (5 %, 25 %: the inlet tail shrinks as omega -> 0). Measured: pmax 0.994,
    radius 1.101 of the dry contact (0.1 rad/s: 0.972, 1.179; on 128 x 128 at 0.1 rad/s:
    0.971, 1.183), 308 steps. hmin (13.4 nm against JDF 83 nm) is not resolved on this grid
    (docs/validation_ehl.md, "Slow rotation towards the dry contact"): not asserted."""
    cfg = load_config(overrides=("grid.n_theta=64", "grid.n_phi=64", "bearing.material='mom'"))
    s = film_solver(cfg)
    eq = steady_equilibrium(s, 2000.0 * A, np.array([0.0, 0.0, 0.05]))
    assert eq.method == "continuation" and eq.relative_residual <= 1e-6
    p_ratio, a_ratio = _against_dry_contact(cfg, s, eq, 2000.0)
    assert abs(p_ratio - 1.0) < 0.015
    assert 1.0 < a_ratio < 1.15


# ---------------------------------------------------------------- the film at a given head position
#: the synovial balance of mom, 500 N along the apex, 0.0025 Pa s, 1.5 rad/s on 64 x 64 (grid
#: frame, m): steady_equilibrium ("auto": the continuation, M = 185) put the head here, with
#: the film force (353.5106, -353.5915, 0) N and friction (0.0427, 0.0381, 0) N
E_SYNOVIAL_64 = np.array([-22.255656017995424e-6, 21.666609330455874e-6, 0.0])


def test_film_at_a_head_position_fas_and_continuation_agree():
    """mom, 0.5 Pa s, e = 31 um along the apex (1 um past the clearance: the rigid gap is
    closed, the deformation opens it), 1.5 rad/s, 32 x 32: FAS converges, and the continuation
    at the same e from the Hertz start (hertz_start_at) reaches the same discrete film; both
    stop at the steady residual 1e-8, so they agree to ~1e-7. Measured: force 3.8e-8 apart
    (|F| 1612 N), max |dp| 1.2e-7 pmax, hmin 1e-7 apart (89 steps)."""
    from hipmj.film import FilmState
    s = _solver()
    st = FilmState.of(31e-6 * A, (0, 0, 0), OMEGA)
    fas = s.solve_steady(st, "fas").copy()
    auto = s.solve_steady(st).copy()
    pt = s.solve_steady(st, "continuation").copy()
    assert (fas.method, auto.method, pt.method) == ("fas", "fas", "continuation")
    assert pt.residual <= s.options.tol and fas.residual <= s.options.tol
    assert np.linalg.norm(pt.force_N - fas.force_N) < 1e-6 * np.linalg.norm(fas.force_N)
    assert np.abs(pt.pressure_Pa - fas.pressure_Pa).max() < 1e-5 * fas.pmax_Pa
    assert abs(pt.hmin_m - fas.hmin_m) < 1e-5 * fas.hmin_m
    assert np.array_equal(auto.pressure_Pa, fas.pressure_Pa)
    assert 1000.0 < -fas.force_N @ A < 3000.0     # an elastic contact load, Hertz-sized


def test_synovial_film_at_a_head_position_falls_back_to_the_continuation():
    """`hipmj.solve_film` at synovial viscosity (mom, 0.0025 Pa s, 1.5 rad/s, 64 x 64, M =
    185) at the head position of the synovial balance (E_SYNOVIAL_64): FAS diverges there
    (residual 3e26 after 30 cycles), "auto" returns the continuation's film (method
    "continuation"); its pressure is non-negative, satisfies the steady coupled
    complementarity problem to the solver tolerance (re-evaluated on a fresh workspace:
    EHLCycle.steady_residual with w = K p recomputed) and its force balances the load of the
    equilibrium at that e: |F + friction + W| < 1e-5 |W| (measured 8e-8: the film force
    4e-5 N from the balance's; the balance's own tolerance 1e-6). Measured: 463 steps, hmin
    5.741 nm, pmax 37.18 MPa."""
    import hipmj
    from hipmj.errors import SolverError
    from hipmj.film import FilmState
    from hipmj.reynolds.pseudo_transient import PseudoTransient
    cfg = load_config(overrides=("grid.n_theta=64", "grid.n_phi=64", "bearing.material='mom'", "fluid.mu_Pas=0.0025"))
    s = film_solver(cfg)
    with pytest.raises(SolverError):
        s.solve_steady(FilmState.of(E_SYNOVIAL_64, (0, 0, 0), OMEGA), "fas")
    r = hipmj.solve_film(E_SYNOVIAL_64, (0, 0, 0), OMEGA, cfg=cfg)
    assert r.method == "continuation"
    assert r.residual <= cfg.solver.tol
    assert r.pressure_Pa.min() >= 0.0 and r.hmin_m > 0.0
    fresh = film_solver(cfg)
    assert PseudoTransient(fresh).steady_residual(E_SYNOVIAL_64, OMEGA, r.pressure_Pa.ravel()) <= cfg.solver.tol * (1 + 1e-6)
    W = 500.0 * A
    assert np.linalg.norm(r.force_N + r.friction_N + W) < 1e-5 * 500.0
