"""Greenwood-Tripp asperities in the transient EHL step (the massless mode on elastic rough
surfaces: hipmj.reynolds.transient_mixed, hipmj.dynamics.massless_mixed)."""
import math

import numpy as np
import pytest

from hipmj.config import load_config
from hipmj.contact import asperity_model
from hipmj.ehl import film_solver
from hipmj.equilibrium import steady_equilibrium
from hipmj.film import FilmState
from hipmj.grid import cup_apex
from hipmj.reynolds.transient import TransientFilmStep
from hipmj.reynolds.transient_mixed import MixedFilmStep
from hipmj.simulate import ConstantLoading, build, simulate

A = cup_apex(math.pi / 4)
OMEGA = np.array([0.0, 0.0, 1.5])
RQ = 0.3e-6 / math.sqrt(2.0)       # composite sigma 0.3 um (as tests/test_contact_elastic.py)
MIXED = ("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'", "contact.model='greenwood-tripp'",
         f"bearing.head_Rq_m={RQ!r}", f"bearing.cup_Rq_m={RQ!r}", "fluid.mu_Pas=0.1",
         "dynamics.gravity_anatomical_mps2=[0,0,0]", "dynamics.mode='massless'")
W0 = 500.0 * A


@pytest.fixture(scope="module")
def mixed_balance():
    """The steady elastic Greenwood-Tripp balance at 500 N (hipmj.contact.elastic inside the
    coupled EHL solve): lambda 0.91, fluid 483 N, asperities 18 N."""
    cfg = load_config(overrides=MIXED)
    solver = film_solver(cfg)
    eq = steady_equilibrium(solver, W0, OMEGA, rtol=1e-8)
    gt = asperity_model(cfg)
    p = solver.pressure.ravel().copy()
    pa = gt.pressure_Pa(eq.film.film_m.ravel())
    return cfg, solver, eq, gt, p, pa


def test_untouched_step_is_the_smooth_step_bit_for_bit():
    """lambda 33 (0.5 Pa s, head 1 um past the clearance, mom sigma 17.7 nm): no node touches
    (T is empty; the largest p_a is 1e-233 Pa, explicit), and the mixed step's block solve is
    the smooth step's arithmetic: the same pressure, dF/de and force to the last bit."""
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'", "fluid.mu_Pas=0.5"))
    solver = film_solver(cfg)
    e0 = (cfg.geometry.c_m + 1e-6) * A
    solver.solve(FilmState.of(e0, omega_radps=OMEGA), warm=False)
    p0 = solver.pressure.ravel().copy()
    gt = asperity_model(load_config(overrides=("bearing.material='mom'", "contact.model='greenwood-tripp'")))
    e1 = e0 + 2e-9 * A                   # 2 nm further in: a real step
    out = []
    for T in (TransientFilmStep(solver), MixedFilmStep(solver, gt)):
        T.prepare(e0, np.zeros(3), OMEGA, p0, 1e-3)
        p = p0.copy()
        T.solve(e1, p)
        out.append((p, T.force_jacobian(), T.pressure_force(p)))
    assert T.n_touching == 0 and T.a.max() < 1e-200
    assert np.abs(out[0][0] - p0).max() > 5e-4 * p0.max()      # measured 7.6e-4
    for a, b in zip(out[0], out[1]):
        np.testing.assert_array_equal(a, b)


def test_steady_mixed_film_is_a_fixed_point_of_the_step(mixed_balance):
    """The steady elastic Greenwood-Tripp film (FAS multigrid with the Newton-GMRES asperity
    deformation, a different method) solves the mixed step at its e for any dt (the squeeze
    term vanishes at h = h_n). From half the fluid and half the asperity pressure the step's
    PCG + active set + linearisation loop returns the steady fields: p and p_a to 1e-6 of
    their peaks (measured 3e-8 and 4e-7), the fluid and asperity load and hmin to 1e-6, and
    the force balance with the steady friction to 1e-5 of the load (measured 4e-9)."""
    cfg, solver, eq, gt, p_eq, pa_eq = mixed_balance
    r = eq.film
    assert 0.8 < r.hmin_m / gt.sigma_m < 1.0 and 0.02 < r.asperity_load_N / 500.0 < 0.05
    T = MixedFilmStep(solver, gt)
    for dt in (1e-4, 1e-2, 1.0):
        T.prepare(eq.e_m, np.zeros(3), OMEGA, p_eq, dt, pa_eq)
        p = 0.5 * p_eq
        T.a[:] = 0.5 * pa_eq
        T.solve(eq.e_m, p)
        assert np.abs(p - p_eq).max() < 1e-6 * p_eq.max(), dt
        assert np.abs(T.a - pa_eq).max() < 1e-6 * pa_eq.max(), dt
        Fp = T.force_weights.T @ p
        Fa = T.force_weights.T @ T.a
        np.testing.assert_allclose(Fp, r.force_N, rtol=0, atol=1e-6 * 500.0)
        np.testing.assert_allclose(Fa, r.contact_force_N, rtol=0, atol=1e-6 * 500.0)
        h = T.film(eq.e_m, p + T.a, np.zeros(T.n0))
        assert h.min() == pytest.approx(r.hmin_m, rel=1e-6)
        F = T.pressure_force(p) + r.friction_N + r.contact_friction_N + W0
        assert np.linalg.norm(F) < 1e-5 * 500.0


def test_mixed_force_jacobian_equals_central_differences(mixed_balance):
    """dF/de of the pressure force of p + p_a from three augmented block solves equals central
    differences (+-0.1 nm) of full nonlinear mixed steps (re-linearised, active set) to 1e-4
    of its largest entry (measured 1.6e-6)."""
    cfg, solver, eq, gt, p_eq, pa_eq = mixed_balance
    T = MixedFilmStep(solver, gt)
    T.prepare(eq.e_m, np.zeros(3), OMEGA, p_eq, 1e-3, pa_eq)
    p = p_eq.copy()
    T.solve(eq.e_m, p)
    assert T.n_touching > 10
    J = T.force_jacobian()
    d = 1e-10
    for k in range(3):
        F = []
        for s in (d, -d):
            e = eq.e_m.copy()
            e[k] += s
            q = p_eq.copy()
            T.a[:] = pa_eq
            T.solve(e, q)
            F.append(T.pressure_force(q))
        fd = (F[0] - F[1]) / (2 * d)
        np.testing.assert_allclose(J[:, k], fd, rtol=0, atol=1e-4 * np.abs(J).max())


@pytest.fixture(scope="module")
def low_viscosity_run():
    """The bundled gait, mom (sigma 17.7 nm), 0.001 Pa s, 32 x 32, massless, from rest at a
    1.5 um film: the film drops into the roughness within 0.1 s."""
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'", "fluid.mu_Pas=0.001",
                                 "contact.model='greenwood-tripp'", "initial.mode='given'",
                                 "initial.e_um=[0.0,0.0,28.5]", "initial.frame='anatomical'"))
    run = simulate(cfg, t_end_s=0.1)
    assert run.status == "completed", run.message
    return cfg, run


def test_load_split_is_conserved_when_the_film_drops_into_the_roughness(low_viscosity_run):
    """fluid + fluid shear + asperity + boundary friction + load + m g = 0 (massless: no
    inertia) at every record to integrator.balance_rtol of the load; lambda falls from 85 to
    below 0.5 (measured -0.1) and the asperities then carry > 5 % of the load (measured 11 %)."""
    cfg, run = low_viscosity_run
    rec = run.records
    _, _, hip, _ = build(cfg)
    total = (rec["fluid_N"] + rec["friction_N"] + rec["contact_N"] + rec["load_N"]
             + cfg.dynamics.head_mass_kg * np.asarray(hip.gravity))
    rel = np.linalg.norm(total, axis=1) / np.linalg.norm(rec["load_N"], axis=1)
    assert rel[1:].max() <= 1.0001 * cfg.integrator.balance_rtol
    sigma = asperity_model(cfg).sigma_m
    lam = rec["hmin_m"] / sigma
    assert lam[0] > 50.0 and lam.min() < 0.5
    share = np.linalg.norm(rec["contact_N"], axis=1) / np.linalg.norm(rec["load_N"], axis=1)
    assert share[-1] > 0.05
    assert run.extra["asperity_linearisations"] > run.extra["step_newton_iterations"]


def test_thick_film_run_equals_the_smooth_run(monkeypatch):
    """The bundled gait's first 20 ms from a 1.5 um film (the default 0.5 Pa s, lambda > 90): the
    greenwood-tripp run on elastic surfaces has the contact.model = 'none' run's states and
    forces to 1e-10 of their scales (measured: e 5e-14, fluid force 2e-12, hmin 1.6e-11; the
    steps themselves are the smooth ones bit for bit, the first test: the difference is the
    steady start's elastic solve, the asperity deformation's Newton against the plain apply)
    and asperity forces below 1e-100 N (measured 0). The smooth run with the mixed step's
    force balance, the Newton iteration on e (massless_ehl.BALANCED_STEP = False; the smooth
    default's balanced solve agrees with it to the balance tolerance, ~1e-13 m here:
    tests/test_transient_ehl.py)."""
    import hipmj.dynamics.massless_ehl as me
    base = ("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'", "initial.mode='given'",
            "initial.e_um=[0.0,0.0,28.5]", "initial.frame='anatomical'")
    monkeypatch.setattr(me, "BALANCED_STEP", False)
    smooth = simulate(load_config(overrides=base), t_end_s=0.02).records
    rough = simulate(load_config(overrides=base + ("contact.model='greenwood-tripp'",)), t_end_s=0.02).records
    assert len(rough) == len(smooth) >= 5
    sigma = asperity_model(load_config(overrides=base + ("contact.model='greenwood-tripp'",))).sigma_m
    assert rough["hmin_m"].min() / sigma > 90.0
    W = np.abs(smooth["load_N"]).max()
    for name, scale in (("e_m", 30e-6), ("fluid_N", W), ("friction_N", W), ("hmin_m", 1.5e-6)):
        np.testing.assert_allclose(rough[name], smooth[name], rtol=0, atol=1e-10 * scale, err_msg=name)
    assert np.abs(rough["contact_N"]).max() < 1e-100


def _load_step(eq, bdf2):
    """From the mixed balance at 500 N the load jumps to 700 N: fixed steps of 2, 1, 0.5, 0.25 ms."""
    import hipmj.dynamics.massless_ehl as me
    e_um = ",".join(f"{x * 1e6:.15g}" for x in eq.e_m)
    keep = me.BDF2
    me.BDF2 = bdf2
    runs = {}
    try:
        for h in (2e-3, 1e-3, 5e-4, 2.5e-4):
            cfg = load_config(overrides=MIXED + ("initial.mode='given'", "initial.frame='grid'", f"initial.e_um=[{e_um}]",
                                                 f"integrator.h_initial_s={h}", f"integrator.h_max_s={h}",
                                                 "integrator.atol_position_m=1.0"))
            out = simulate(cfg, loading=ConstantLoading(W0 * 700.0 / 500.0, OMEGA), t_end_s=0.04)
            assert out.status == "completed", out.message
            runs[h] = out
    finally:
        me.BDF2 = keep
    return runs


@pytest.mark.parametrize("bdf2,lo,hi", [(False, 0.8, 1.25), (True, 1.6, 3.0)])
def test_mixed_load_step_converges_at_the_order_of_the_method(mixed_balance, bdf2, lo, hi):
    """A 40 % load step on the mixed film: the change of e at 40 ms between successive step
    halvings falls at the method's order (backward Euler ~1, BDF2 ~2, as for smooth surfaces in
    tests/test_transient_ehl.py; BDF2 measured 1.73, 2.07, and 1.46 from 4 ms, 2.64 at 0.125 ms
    where the differences near the solver tolerances; backward Euler 0.91, 0.94), and the asperities carry more of the
    load at the end."""
    runs = _load_step(mixed_balance[2], bdf2)
    e = {h: runs[h].e_final_m for h in runs}
    d1 = float(np.linalg.norm(e[2e-3] - e[1e-3]))
    d2 = float(np.linalg.norm(e[1e-3] - e[5e-4]))
    d3 = float(np.linalg.norm(e[5e-4] - e[2.5e-4]))
    o1, o2 = math.log2(d1 / d2), math.log2(d2 / d3)
    assert lo < o1 < hi and lo < o2 < hi, (d1, d2, d3, o1, o2)
    rec = runs[2.5e-4].records
    share = np.linalg.norm(rec["contact_N"], axis=1) / np.linalg.norm(rec["load_N"], axis=1)
    assert share[-1] > share[0] > 0.02


def test_resumed_mixed_run_equals_the_uninterrupted_one():
    """A checkpoint taken inside the mixed regime (the low-viscosity run's state carries the
    asperity field beside p, BDF2's previous one too): resuming from it gives the uninterrupted
    run's remaining records exactly (e, forces, hmin)."""
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'", "fluid.mu_Pas=0.001",
                                 "contact.model='greenwood-tripp'", "initial.mode='given'",
                                 "initial.e_um=[0.0,0.0,28.5]", "initial.frame='anatomical'"))
    states = []
    full = simulate(cfg, t_end_s=0.1, block_size=10, on_checkpoint=lambda d: states.append(d))
    assert full.status == "completed"
    sigma = asperity_model(cfg).sigma_m
    # the first checkpoint with the film below lambda = 1 (measured: after 80 of 87 records, t = 0.080 s, lambda 0.20)
    d = next(d for d in states if full.records["hmin_m"][int(d["n_records"]) - 1] < sigma)
    rest = simulate(cfg, t_end_s=0.1, block_size=10, resume=d).records
    ref = full.records[int(d["n_records"]):]
    assert len(rest) == len(ref) > 0
    assert np.linalg.norm(ref["contact_N"][0]) > 0.0
    for name in ("time_s", "e_m", "fluid_N", "friction_N", "contact_N", "hmin_m"):
        np.testing.assert_array_equal(rest[name], ref[name], err_msg=name)
