"""The fast paths are the same mathematics as the slow ones: a kept line factorisation
gives the iterates of a fresh one, coarse-level face velocities copied from the finest
nodes are the velocity model at those faces, the time-extrapolated warm start is exact for
a field linear in time, and the inertial mode's film tolerance keeps the force error far
below what its integrator tolerance allows."""
import numpy as np
import pytest

from conftest import C, FilmState, make_solver, tilted_apex
from hipmj.config import load_config
from hipmj.film import SMOOTHER_MODES
from hipmj.reynolds import kernels as K
from hipmj.velocity import get_velocity_model

OMEGA = np.array([0.3564, 0.2348, -0.4262])


def _sweeps(solver, keep, sweeps=6):
    """`sweeps` line sweeps on the finest level from the field in p, the factorisation kept between
    sweeps (keep) or invalidated before each; returns the iterates."""
    g = solver.grid
    s = solver._scratch
    n_i, n_j = int(g.ni[0]), int(g.nj[0])
    p = solver.p
    solver._fac[2, :] = 0.0
    out = []
    for _ in range(sweeps):
        if not keep:
            solver._fac[2, :] = 0.0
        K.smooth(0, n_i, n_j, p, solver.f0, solver.aE, solver.aW, solver.aN, solver.aS, True,
                 SMOOTHER_MODES["line"], 1, False, s[0], s[1], solver._act, solver._fac, s[2])
        out.append(p[: n_i * n_j].copy())
    return out


def test_kept_line_factorisation_gives_the_iterates_of_a_fresh_one():
    solver = make_solver(48, velocity_model="modified")
    w = np.array([1.5, 1.5, 0.8])
    e = (C - 1.5e-6) * tilted_apex(25, (1.0, 0.0, 0.0))
    # start from the converged field of a neighbouring state, then assemble this one
    solver.solve(FilmState.of(e - np.array([0.3e-6, 0.0, 0.0]), (0.01, 0.02, 0.0), w), warm=False, tol=1e-10)
    start = solver.p.copy()
    solver.solve(FilmState.of(e, (0.01, 0.02, 0.0), w), warm=True, tol=1e30)   # 0 cycles: assembly only
    solver.p[:] = start
    kept = _sweeps(solver, True)
    solver.p[:] = start
    fresh = _sweeps(solver, False)
    scale = max(np.abs(x).max() for x in fresh)
    assert scale > 1e6   # a real pressure field (Pa), partly cavitated
    assert 0.1 < np.mean(fresh[-1] == 0.0) < 0.9
    assert np.abs(fresh[-1] - start[: fresh[-1].size]).max() > 1e-3 * scale   # the sweeps do change it
    for a, b in zip(kept, fresh):
        assert np.abs(a - b).max() <= 1e-12 * scale


@pytest.mark.parametrize("model", ["goenka-booker", "modified"])
def test_coarse_face_velocities_are_the_model_at_the_coarse_faces(model):
    solver = make_solver(64, velocity_model=model)
    e, v = 0.8 * C * tilted_apex(20, (0.0, 1.0, 0.0)), np.array([0.02, -0.01, 0.005])
    solver.solve(FilmState.of(e, v, OMEGA), warm=False)
    g, vm = solver.grid, get_velocity_model(model)
    assert g.levels >= 4
    for lev in range(1, g.levels):
        th, ph = g.level_theta(lev), g.level_phi(lev)
        ni, nj, o = int(g.ni[lev]), int(g.nj[lev]), int(g.node_offset[lev])
        ut_exact, _ = vm.evaluate(0.5 * (th[1:] + th[:-1]), ph, 0.014, C, e, v, OMEGA)
        _, up_exact = vm.evaluate(th, 0.5 * (ph[1:] + ph[:-1]), 0.014, C, e, v, OMEGA)
        ut = solver.ut_face[o:o + ni * nj].reshape(ni, nj)[: ni - 1, :]
        up = solver.up_face[o:o + ni * nj].reshape(ni, nj)[:, : nj - 1]
        scale = max(np.abs(ut_exact).max(), np.abs(up_exact).max())
        np.testing.assert_allclose(ut, ut_exact, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(up, up_exact, rtol=0, atol=1e-13 * scale)


def test_extrapolated_warm_start_is_exact_for_a_field_linear_in_time():
    rng = np.random.default_rng(3)
    a, b = rng.uniform(0.0, 1.0, (9, 7)), rng.uniform(-3.0, 1.0, (9, 7))
    t1, t2, t = 0.3, 0.1, 0.55
    p1, p2 = a + b * t1, a + b * t2
    out = np.empty_like(a)
    K.extrapolate_field(p1, p2, (t - t1) / (t1 - t2), out)
    exact = a + b * t
    np.testing.assert_allclose(out, np.maximum(exact, 0.0), rtol=0, atol=1e-14)
    assert (exact < 0).any() and (out >= 0).all()   # projected onto p >= 0 where it went negative


def test_film_tolerance_per_mode():
    assert load_config().integrator.film_tolerance("massless") == 1e-6
    assert load_config(preset="paper").integrator.film_tolerance("inertial") == 1e-4
    assert load_config(overrides=("integrator.film_tol=3e-7",)).integrator.film_tolerance("inertial") == 3e-7


def test_inertial_film_tolerance_keeps_the_force_error_within_its_budget():
    """A head 1.4-1.85 um from the wall (the paper's orbit, no squeeze, 64 x 64): a warm
    solve to the inertial default 1e-4 from the field one orbit step (0.3 um) away is
    within 5e-5 of the converged force (measured 3e-7 to 1.4e-5). Its budget: the film
    stiffness turns a force error dF into a position error dF / k; with atol_position =
    1 nm and k ~ |F| / hmin the integrator tolerates dF / |F| ~ 1 nm / hmin ~ 7e-4, 14x
    the bound asserted here."""
    solver = make_solver(64, velocity_model="modified", squeeze=False)
    w = np.array([1.5, 1.5, 0.8])
    errs = []
    for k in range(4):
        e = (C - (1.4e-6 + 0.15e-6 * k)) * tilted_apex(25 + 5 * k, (np.cos(k), np.sin(k), 0.0))
        v = np.array([0.01, 0.02, -0.01]) * (1 + 0.2 * k)
        de = 0.3e-6 * np.array([np.cos(2 * k), np.sin(2 * k), 0.0])
        conv = solver.solve(FilmState.of(e, v, w), warm=False, tol=1e-11)
        ref = conv.total_N.copy()
        assert conv.pmax_Pa > 5e5 and np.linalg.norm(ref) > 200.0   # a loaded, cavitating film
        solver.solve(FilmState.of(e - de, v, w), warm=False, tol=1e-11)
        r = solver.solve(FilmState.of(e, v, w), warm=True, tol=1e-4)
        assert r.cycles >= 2
        errs.append(np.linalg.norm(r.total_N - ref) / np.linalg.norm(ref))
    assert max(errs) < 5e-5, errs
