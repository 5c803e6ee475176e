"""Transient EHL in the massless mode (issue 13 item 1): backward Euler in the whole film,
dh/dt = -(V_Ob . e_r) + dw/dt (hipmj.reynolds.transient, hipmj.dynamics.massless_ehl)."""
import math

import numpy as np
import pytest

from hipmj.config import load_config
from hipmj.ehl import film_solver
from hipmj.equilibrium import steady_equilibrium
from hipmj.grid import cup_apex
from hipmj.reynolds.transient import TransientFilmStep
from hipmj.simulate import ConstantLoading, simulate

A = cup_apex(math.pi / 4)
BASE = ("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'", "dynamics.gravity_anatomical_mps2=[0,0,0]",
        "dynamics.mode='massless'", "film.squeeze=true")
W0, OMEGA = 1500.0 * A, np.array([0.0, 0.0, 1.5])


@pytest.fixture(scope="module")
def steady():
    cfg = load_config(overrides=BASE)
    solver = film_solver(cfg)
    eq = steady_equilibrium(solver, W0, OMEGA)
    return cfg, solver, eq


def test_steady_ehl_film_is_a_fixed_point_of_the_step(steady):
    """The steady EHL film (coupled FAS multigrid, hipmj.reynolds.ehl) solves the backward-Euler
    step (PCG complementarity solve, a different method) at the same e for any step size: the
    squeeze term vanishes when h_{n+1} = h_n, so p_{n+1} = p_n and the force balance holds."""
    cfg, solver, eq = steady
    p_eq = solver.pressure.ravel().copy()
    T = TransientFilmStep(solver)
    for dt in (1e-4, 1e-2):
        T.prepare(eq.e_m, np.zeros(3), OMEGA, p_eq, dt)
        p = p_eq.copy()
        T.solve(eq.e_m, p)
        assert np.abs(p - p_eq).max() < 1e-5 * p_eq.max(), dt
        F = T.pressure_force(p) + eq.film.friction_N + W0
        assert np.linalg.norm(F) < 1e-5 * 1500.0, (dt, F)


def test_force_jacobian_equals_finite_difference(steady):
    """The pressure force is affine in e while the cavitated set holds: dF/de from three linear
    solves equals a central difference of full complementarity solves at +-0.1 nm (to 1 %: the cavitated set shifts by a node here and there)."""
    cfg, solver, eq = steady
    T = TransientFilmStep(solver)
    p_eq = solver.pressure.ravel().copy()
    T.prepare(eq.e_m, np.zeros(3), OMEGA, p_eq, 1e-3)
    p = p_eq.copy()
    T.solve(eq.e_m, p)
    J = T.force_jacobian()
    d = 1e-10
    for k in range(3):
        fp, fm = [], []
        for s, out in ((d, fp), (-d, fm)):
            e = eq.e_m.copy()
            e[k] += s
            q = p_eq.copy()
            T.solve(e, q)
            out.append(T.pressure_force(q))
        fd = (fp[0] - fm[0]) / (2 * d)
        np.testing.assert_allclose(J[:, k], fd, rtol=0, atol=1e-2 * np.abs(J).max())


def _run(extra, t_end, loading):
    cfg = load_config(overrides=BASE + tuple(extra))
    out = simulate(cfg, loading=loading, t_end_s=t_end)
    assert out.status == "completed", out.message
    return out


def _load_step(eq, bdf2):
    """From the steady balance at 1.5 kN the load jumps to 2 kN; fixed steps of 4, 2, 1 and
    0.5 ms (atol huge: the controller keeps h = h_max); BDF2 in the film or backward Euler."""
    import hipmj.dynamics.massless_ehl as me
    e_um = ",".join(f"{x * 1e6:.15g}" for x in eq.e_m)
    runs = {}
    keep = me.BDF2
    me.BDF2 = bdf2
    try:
        for h in (4e-3, 2e-3, 1e-3, 5e-4):
            extra = ("initial.mode='given'", "initial.frame='grid'", f"initial.e_um=[{e_um}]",
                     f"integrator.h_initial_s={h}", f"integrator.h_max_s={h}", "integrator.atol_position_m=1.0")
            runs[h] = _run(extra, 0.04, ConstantLoading(W0 * 2000.0 / 1500.0, OMEGA))
    finally:
        me.BDF2 = keep
    return runs


@pytest.fixture(scope="module")
def load_step_runs(steady):
    """The load step with the default method (BDF2 from the third step)."""
    return _load_step(steady[2], True)


@pytest.mark.parametrize("bdf2,lo,hi", [(False, 0.8, 1.25), (True, 1.6, 3.0)])
def test_load_step_converges_at_the_order_of_the_method(steady, load_step_runs, bdf2, lo, hi):
    """The change of e at t = 40 ms between successive step halvings: backward Euler halves
    it (observed orders log2(|e_4 - e_2| / |e_2 - e_1|) and the next one in 0.8-1.25), BDF2
    quarters it (order > 1.6; measured 1.8 and 2.7: the last difference nears the solver
    tolerances)."""
    runs = load_step_runs if bdf2 else _load_step(steady[2], False)
    e = {h: runs[h].e_final_m for h in runs}
    d1 = float(np.linalg.norm(e[4e-3] - e[2e-3]))
    d2 = float(np.linalg.norm(e[2e-3] - e[1e-3]))
    d3 = float(np.linalg.norm(e[1e-3] - e[5e-4]))
    o1, o2 = math.log2(d1 / d2), math.log2(d2 / d3)
    assert lo < o1 < hi and lo < o2 < hi, (d1, d2, d3, o1, o2)
    # the head has moved by far more than the step error (the elastic approach under +500 N)
    assert float(np.linalg.norm(e[5e-4] - runs[5e-4].records["e_m"][0])) > 20 * d1


def test_force_balance_holds_at_every_record(load_step_runs):
    """Massless: fluid pressure + friction + load = 0 at every accepted state, to
    integrator.balance_rtol (1e-5) of the load (after the given initial state, the 1.5 kN
    balance, which the 2 kN step leaves out of balance by 500 N)."""
    rec = load_step_runs[1e-3].records[1:]
    R = rec["fluid_N"] + rec["friction_N"] + rec["load_N"]
    assert np.linalg.norm(R, axis=1).max() < 1e-5 * 2000.0


def test_film_barely_thins_under_a_load_step(load_step_runs):
    """The squeeze-film time of the deformed contact is far longer than the 40 ms run (about
    12 mu a^3 / (E' h^3) ~ 1e2 s): a 33 % load step is carried by more deformation, not by a
    thinner film: hmin changes by < 2 % while the peak pressure rises."""
    rec = load_step_runs[1e-3].records
    h0, h1 = rec["hmin_m"][0], rec["hmin_m"][-1]
    assert abs(h1 - h0) < 0.02 * h0, (h0, h1)
    assert rec["pmax_Pa"][-1] > 1.05 * rec["pmax_Pa"][0]


def test_rigid_limit_equals_the_rigid_squeeze_film_solve():
    """With K = 0 (hipmj.elastic RigidOperator) the backward-Euler step from h_n = c - (e - v dt).e_r
    is the rigid Reynolds equation with the squeeze term dh/dt = -(v . e_r) at e: its PCG
    complementarity solve equals the rigid cavitating multigrid (a different method) to the
    solvers' tolerances."""
    from hipmj.elastic.operators import RigidOperator
    from hipmj.film import FilmSolver, FilmState
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32"))
    c = cfg.geometry.c_m
    e = 0.6 * c * A
    v = np.array([2e-6, -1e-6, 3e-6])
    dt = 1e-3
    rigid = FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver, cfg.film.velocity_model, True)
    ref = rigid.solve(FilmState.of(e, v, OMEGA), warm=False, tol=1e-10)
    host = FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver, cfg.film.velocity_model, False,
                      deformation=RigidOperator)
    T = TransientFilmStep(host)
    T.prepare(e, v, OMEGA, np.zeros(T.n0), dt)
    T.h_prev[:] = c - T.e_r @ (e - v * dt)
    p = np.zeros(T.n0)
    T.solve(e, p)
    P = ref.pressure_Pa.ravel()
    assert np.abs(p - P).max() < 1e-6 * P.max()
    np.testing.assert_allclose(T.pressure_force(p), ref.force_N, rtol=1e-6)
    assert np.array_equal(p > 0.0, P > 0.0)      # the same cavitated set


@pytest.mark.parametrize("n,contact_resolved", [(64, True), (32, False)])
def test_elastic_run_summary_counts_cells_across_the_hertz_contact(n, contact_resolved):
    """The run summary's resolution check on elastic surfaces: the diameter of the Hertz
    contact of the run's largest load (a = (3 W R / 4 E*)^(1/3), R = R1 Rc / (Rc - R1)) in
    cells of arc Rc pi / n (2 kN on mom: a = 4.26 mm, 12.4 cells at 64 x 64), and the width of
    the deformed thin-film zone the run tracked (the narrower direction: 3.1 cells, fewer than
    the RESOLVED_THIN_FILM_CELLS_ELASTIC needed: not resolved). Without a tracked film (a
    resumed old checkpoint) the rigid-gap width 2 sqrt(2 hmin / |e|) stands in (0.3 um at
    |e| = 30.4 um: 2 x 2.84 cells at 64 x 64) and the summary names the measure."""
    from hipmj.runs import RESOLVED_CONTACT_CELLS, RESOLVED_THIN_FILM_CELLS_ELASTIC, film_resolution
    cfg = load_config(overrides=(f"grid.n_theta={n}", f"grid.n_phi={n}"))
    W = np.array([500.0, 2000.0, 1200.0])
    series = {"time_s": np.array([0.0, 0.1, 0.2]), "hmin_um": np.array([0.5, 0.3, 0.4]),
              "load_x_N": W * 0.6, "load_y_N": W * 0.8, "load_z_N": W * 0.0,
              "e_x_um": np.array([30.4, 30.4, 30.4]), "e_y_um": np.zeros(3), "e_z_um": np.zeros(3)}
    thin = dict(hmin_m=0.29e-6, t_s=0.1, width_theta_cells=4.5, width_phi_cells=3.1, width_cells=3.1)
    r = film_resolution(series, cfg, thin)
    R1, Rc = cfg.geometry.Rc_m - cfg.geometry.c_m, cfg.geometry.Rc_m
    a = (3 * 2000.0 * (R1 * Rc / (Rc - R1)) / (4 * 230e9 / (2 * (1 - 0.3 ** 2)))) ** (1 / 3)
    assert a == pytest.approx(4.26e-3, rel=2e-3)
    assert r["contact_radius_mm"] == pytest.approx(a * 1e3, rel=1e-9)
    assert r["cells_across_contact"] == pytest.approx(2 * a / (Rc * math.pi / n), rel=1e-9)
    assert r["contact_resolved"] is contact_resolved
    assert (r["cells_across_contact"] >= RESOLVED_CONTACT_CELLS) is contact_resolved
    assert r["cells_across_thinnest_film"] == 3.1 and r["thinnest_film_measure"] == "deformed"
    assert r["thin_zone_cells_theta"] == 4.5 and 3.1 < RESOLVED_THIN_FILM_CELLS_ELASTIC
    assert r["resolved"] is False and "not grid-converged" in r["note"]
    assert r["thinnest_hmin_um"] == pytest.approx(0.29, rel=1e-12) and r["at_load_N"] == 2000.0
    # 64 x 64: 64 x 12 / 3.1 = 248 -> 256; 32 x 32: 32 x 12 / 3.1 = 124 -> 128
    assert f"grid.n_theta={256 if n == 64 else 128}" in r["note"]
    # within 3.5 % above a power of two: that power (64 x 12 / 5.96 = 128.9 -> 128, the main
    # job's case, where 128 x 128 resolves the film: 13.8 cells)
    r2 = film_resolution(series, cfg, dict(thin, width_cells=5.96 * n / 64))
    assert "grid.n_theta=128 " in r2["note"]
    closed = film_resolution(series, cfg, dict(thin, width_theta_cells=0.04, width_phi_cells=0.3, width_cells=0.04))
    assert "single node" in closed["note"] and closed["cells_across_thinnest_film"] == 0.04
    # the one-node zone gives no grid estimate: the contact's (32 x 32: 32 x 12 / 6.2 = 62 -> 64), else twice this grid
    assert f"grid.n_theta={2 * n}" in closed["note"]
    old = film_resolution(series, cfg)
    assert old["cells_across_thinnest_film"] == pytest.approx(2 * math.sqrt(2 * 0.3 / 30.4) / (math.pi / n), rel=1e-9)
    assert old["thinnest_film_measure"] == "rigid-gap" and "rigid gap" in old["note"]
    assert old["thinnest_hmin_um"] == pytest.approx(0.3, rel=1e-12)


def test_step_solution_does_not_depend_on_the_warm_start(steady):
    """The step's complementarity problem has one solution (M symmetric positive definite):
    with the head moved 20 nm into the cup, the pressure from the accepted field
    and from p = 0 agree to the CG tolerance (1e-5 of pmax), the cavitated set too."""
    cfg, solver, eq = steady
    p_eq = solver.pressure.ravel().copy()
    T = TransientFilmStep(solver)
    T.prepare(eq.e_m, np.zeros(3), OMEGA, p_eq, 1e-3)
    e = eq.e_m + 20e-9 * A
    warm, cold = p_eq.copy(), np.zeros(T.n0)
    T.solve(e, warm)
    T.solve(e, cold)
    assert np.abs(warm - cold).max() < 1e-5 * warm.max()
    assert np.array_equal(warm > 0.0, cold > 0.0)
    assert np.abs(warm - p_eq).max() > 1e-3 * p_eq.max()    # the step did change the field (100x the tolerance)


@pytest.mark.parametrize("theta_cancel", [False, True])
def test_line_sweep_on_kept_factorisation_solves_decoupled_lines_exactly(theta_cancel):
    """The preconditioner's line sweep (transient.line_gs on line_factor's kept Thomas
    factorisation, no division) of (A + diag(creact) + the along-phi and theta couplings of
    S K / dt) x = b: with no coupling between the lines one sweep is the exact solve, the
    residual (transient.residual_into) 0 to 1e-12 of b at the free interior nodes, x = 0 at
    the fixed ones; the same factorisation serves a second right-hand side. The lines are
    decoupled either by aE = aW = cth = 0 or (theta_cancel) by theta couplings cth equal to
    A's theta coefficients (M(i, i +- 1) = -a + cth = 0: the sign of cth in both kernels),
    with a random along-phi coupling cphi inside the lines."""
    from hipmj.reynolds.transient import line_factor, line_gs, residual_into
    ni, nj = 7, 11
    n = ni * nj
    rng = np.random.default_rng(3)
    aN, aS, creact = rng.random(n) + 0.1, rng.random(n) + 0.1, rng.random(n)
    cphi = 0.05 * rng.random(n)
    if theta_cancel:
        cth = rng.random(n) + 0.1              # the face between rows i and i + 1 at node (i, j)
        aE, aW = cth.copy(), np.roll(cth, nj)  # aW at (i, j) = the face to row i - 1
    else:
        cth = np.zeros(n)
        aE = aW = np.zeros(n)
    fixed = np.zeros(n, np.bool_)
    fixed[[2 * nj + 4, 3 * nj + 1, 3 * nj + 2, 5 * nj + 9]] = True
    free = np.zeros((ni, nj), bool)
    free[1:-1, 1:-1] = True
    free = free.ravel() & ~fixed
    lo, inv, up, dp = np.zeros(n), np.ones(n), np.zeros(n), np.zeros(nj)
    line_factor(0, ni, nj, aE, aW, aN, aS, creact, cphi, fixed, True, lo, inv, up)
    for seed in (4, 5):
        b = np.random.default_rng(seed).random(n)
        x, r = np.zeros(n), np.zeros(n)
        line_gs(0, ni, nj, aE, aW, cth, x, b, fixed, True, False, lo, inv, up, dp)
        residual_into(0, ni, nj, aE, aW, aN, aS, creact, cphi, cth, x, b, r)
        assert np.abs(r[free]).max() < 1e-12 * np.abs(b).max()
        assert not x[fixed].any()


class _Decay:
    """y' = -k y, whose backward-Euler step is y / (1 + k h) exactly."""
    last_failure = None

    def __init__(self, k):
        self.k, self.pending, self.commits = k, None, 0

    def implicit_step(self, t, y, h):
        self.pending = y / (1.0 + self.k * h)
        return self.pending

    def commit(self):
        self.commits += 1


def test_adaptive_backward_euler_error_and_steps_scale_as_its_order():
    """AdaptiveBackwardEuler on y' = -y, y(0) = 1 to t = 2. With the local error kept at atol
    (h^2 |y''| / 2 = atol), the steps grow as atol^-1/2 and the global error, the sum of the
    local ones, as atol^1/2: 100 times tighter gives about 10 times both (6-14 asserted), and
    the error stays below T sqrt(2 atol max|y''|) (= 2.8e-3 at atol 1e-6)."""
    from hipmj.integrate import AdaptiveBackwardEuler, StepControl
    err, n = {}, {}
    for atol in (1e-6, 1e-8):
        mode = _Decay(1.0)
        integ = AdaptiveBackwardEuler(mode, 1, StepControl(atol=atol, rtol=0.0, h_initial=1e-6, h_max=1.0))
        steps = list(integ.advance(0.0, np.array([1.0]), 2.0))
        assert steps[-1].t == 2.0 and mode.commits == len(steps)
        err[atol] = abs(steps[-1].y[0] - math.exp(-2.0))
        n[atol] = len(steps)
        assert err[atol] < 2.0 * math.sqrt(2.0 * atol), (atol, err[atol])
    assert 6 < err[1e-6] / err[1e-8] < 14, err
    assert 6 < n[1e-8] / n[1e-6] < 14, n


def test_massless_elastic_starts_where_no_steady_ehl_balance_is_found():
    """At synovial viscosity (0.0025 Pa s) the steady EHL balance of the first load is not
    found on this grid; the massless elastic run starts along the load with the undeformed
    gap c - |e0| equal to the Jin, Dowson & Fisher film (2.8 R U^0.65 W^-0.21, computed here
    from its closed form) and balances from its first step on (to 1e-5 of the load)."""
    from hipmj.elastic.formulas import equivalent_radius, jin_hmin
    from hipmj.simulate import Loading, prepare
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "fluid.mu_Pas=0.0025"))
    pr = prepare(cfg, t_end_s=0.005)
    ld = Loading(cfg)
    W = ld.load(0.0) + pr.hip.head_mass() * np.array(pr.hip.gravity)
    geo = cfg.geometry
    R1 = geo.Rc_m - geo.c_m
    h0 = jin_hmin(float(np.linalg.norm(W)), equivalent_radius(R1, geo.Rc_m), cfg.bearing.reduced_modulus_Pa,
                  0.0025, 0.5 * float(np.linalg.norm(ld.omega(0.0))) * R1)
    assert 1e-9 < h0 < 1e-7
    assert geo.c_m - np.linalg.norm(pr.e0) == pytest.approx(h0, rel=1e-9)
    np.testing.assert_allclose(np.cross(pr.e0, W), 0.0, atol=1e-12 * np.linalg.norm(W))   # along the load
    out = simulate(cfg, prepared=pr)
    assert out.status == "completed", out.message
    rec = out.records[1:]
    f_ext = rec["load_N"] + pr.hip.head_mass() * np.array(pr.hip.gravity)
    R = rec["fluid_N"] + rec["friction_N"] + f_ext
    # to 1e-5 of the load at each record (integrator.balance_rtol; the load grows by 10 % over the 5 ms)
    assert np.all(np.linalg.norm(R, axis=1) <= 1e-5 * np.linalg.norm(f_ext, axis=1))


def test_massless_elastic_run_whose_film_closes_stops_as_a_rupture():
    """A film that closes inside a massless elastic step (h <= 0 at a node: the transient step's
    complementarity problem has no h >= 0 constraint) is a rupture, reported as one. At
    1e-5 Pa s the squeeze film cannot hold the head 0.1 um from the wall: within a
    millisecond the converged step has h < 0 in the contact. The step's film integrals see
    the film floored at the solver's elastic floor (1e-6 c, hipmj.film.EHL_FLOOR_REL), so
    the closed film raises FilmRupture; with the floor of the rigid solver (0 without a contact
    model) the shear stress mu U / h divided by zero there (ZeroDivisionError in numba)."""
    from hipmj.film import EHL_FLOOR_REL
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "initial.mode='given'",
                                 "initial.e_um=[0,0,-29.9]", "fluid.mu_Pas=1e-5"))
    assert film_solver(cfg).elastic_floor_m == pytest.approx(EHL_FLOOR_REL * cfg.geometry.c_m, rel=1e-15)
    out = simulate(cfg, t_end_s=0.05)
    assert out.status == "ruptured", out.message
    assert "elastic film closes" in out.message
    assert out.t_end_s < 0.005, out.t_end_s


def test_preconditioner_with_the_neighbour_influences_saves_cg_iterations(steady, monkeypatch):
    """The preconditioner's lines carry the along-phi and theta neighbour influences of
    S K / dt (transient.PHI_COUPLING, THETA_COUPLING) besides its diagonal: on the step of a
    head moved 20 nm into the cup (dt 5 ms, the gait's step cap) the same complementarity
    solution (to the CG tolerance: 1e-5 of pmax, the same cavitated set) in fewer CG
    iterations than with the diagonal alone. Measured on this 32 x 32 grid: 14 against 17
    iterations (over the main job's first half cycle on 128 x 128: 4 255 against 4 996)."""
    from hipmj.reynolds import transient
    cfg, solver, eq = steady
    p_eq = solver.pressure.ravel().copy()
    e = eq.e_m + 20e-9 * A
    out = {}
    for on in (False, True):
        monkeypatch.setattr(transient, "PHI_COUPLING", on)
        monkeypatch.setattr(transient, "THETA_COUPLING", on)
        T = TransientFilmStep(solver)
        T.prepare(eq.e_m, np.zeros(3), OMEGA, p_eq, 5e-3)
        p = p_eq.copy()
        T.solve(e, p)
        out[on] = (p, T.cg_iterations)
    (p0, it0), (p1, it1) = out[False], out[True]
    assert np.abs(p1 - p0).max() < 1e-5 * p0.max()
    assert np.array_equal(p1 > 0.0, p0 > 0.0)
    assert it1 < 0.95 * it0


def test_neighbour_influences_are_capped_to_a_diagonally_dominant_share(steady):
    """The half-space kernel's four neighbour influences add up to more than its
    self-influence (on a square cell each is ~0.29 of it, sum ~1.18: the five-point truncation
    of K alone is indefinite), so the preconditioner scales them to at most NEIGHBOUR_SHARE of
    the diagonal per row: S K5 / dt is then diagonally dominant, positive definite. On every
    level: the largest share is NEIGHBOUR_SHARE (to rounding; rows whose K exceeds it) and no
    row above it; the raw sum at the equator row is 1.1-1.25 of the diagonal."""
    from hipmj.reynolds import transient
    cfg, solver, eq = steady
    T = TransientFilmStep(solver)
    g = T.g
    for l in range(g.levels - 1):
        o, li, lj = int(g.node_offset[l]), int(g.ni[l]), int(g.nj[l])
        d = T._SK_diag[o:o + li * lj].reshape(li, lj)
        cp = T._SK_phi[o:o + li * lj].reshape(li, lj)
        ct = T._SK_theta[o:o + li * lj].reshape(li, lj)
        off = 2.0 * cp + ct
        off[1:] += ct[:-1]
        share = off[1:-1, 1:-1] / d[1:-1, 1:-1]
        assert share.max() <= transient.NEIGHBOUR_SHARE * (1 + 1e-12)
        assert share.max() >= transient.NEIGHBOUR_SHARE * (1 - 1e-12)
    op = solver.deformation
    i = int(g.ni[0]) // 2
    nxt, prv = (a.reshape(int(g.ni[0]), int(g.nj[0])) for a in op.theta_coupling(0))
    raw = (2 * op.coupling(0).reshape(nxt.shape)[i, 5] + nxt[i, 5] + prv[i, 5]) / op.diagonal(0).reshape(nxt.shape)[i, 5]
    assert 1.1 < raw < 1.25


def test_balanced_solve_carries_the_force_and_is_the_complementarity_solution_at_its_e(steady):
    """TransientFilmStep.solve_balanced: the step's pressure and head position together, the
    force balance the constraint of the complementarity problem and e its multiplier (b(e) =
    b(0) - a e / (dtheta dphi dt), a the force weights: the identity checked first). From the
    1.5 kN balance the load jumps to 2 kN (dt 1 ms): the pressure force equals the demanded
    one to rounding (1e-9 of the load); the plain complementarity solve at the e it returns
    gives the same pressure (1e-5 of pmax) and cavitated set; and e equals the Newton
    iteration's on `solve` (dF/de from force_jacobian) to 1e-6 of the distance the head moved."""
    cfg, solver, eq = steady
    p_eq = solver.pressure.ravel().copy()
    T = TransientFilmStep(solver)
    dt = 1e-3
    T.prepare(eq.e_m, np.zeros(3), OMEGA, p_eq, dt)
    g = solver.grid
    inner = T.interior
    lhs = T.S_over_dt[inner, None] * T.e_r[inner]
    rhs = -T.force_weights[inner] / (float(g.dtheta[0] * g.dphi[0]) * dt)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12 * np.abs(rhs).max())
    W = W0 * 2000.0 / 1500.0
    force = -(W + eq.film.friction_N)
    p = p_eq.copy()
    e = T.solve_balanced(force, p)
    assert np.linalg.norm(T.pressure_force(p) - force) < 1e-9 * 2000.0
    q = p_eq.copy()
    T.solve(e, q)
    assert np.abs(q - p).max() < 1e-5 * p.max()
    assert np.array_equal(q > 0.0, p > 0.0)
    # Newton on e around the plain solve (dF/de on each new cavitated set), to 1e-7 of the load
    eN, pN = eq.e_m.copy(), p_eq.copy()
    T.solve(eN, pN)
    for _ in range(20):
        R = T.pressure_force(pN) - force
        if np.linalg.norm(R) < 1e-7 * 2000.0:
            break
        eN = eN - np.linalg.solve(T.force_jacobian(), R)
        T.solve(eN, pN)
    assert np.linalg.norm(R) < 1e-7 * 2000.0
    moved = float(np.linalg.norm(eN - eq.e_m))
    assert moved > 50e-9                                  # the 500 N step moves the head (~0.1 um)
    assert float(np.linalg.norm(e - eN)) < 1e-6 * moved, (e - eN, moved)


def test_balanced_and_newton_steps_give_the_same_run_in_fewer_cg_iterations(steady, monkeypatch):
    """The load step at fixed 1 ms steps with the balanced step (the default) and with the
    Newton iteration on e (massless_ehl.BALANCED_STEP = False): the same head path at every
    record to 0.05 nm (Newton stops at 1e-5 of the load, 0.02 N, over dF/de ~ 1.1e9 N/m:
    2e-11 m; measured 1.2e-11 m) and the same film, in fewer film solves and CG iterations
    (measured on these 30 steps: 33 solves and 356 CG iterations against 73 and 814)."""
    import hipmj.dynamics.massless_ehl as me
    eq = steady[2]
    e_um = ",".join(f"{x * 1e6:.15g}" for x in eq.e_m)
    extra = ("initial.mode='given'", "initial.frame='grid'", f"initial.e_um=[{e_um}]",
             "integrator.h_initial_s=1e-3", "integrator.h_max_s=1e-3", "integrator.atol_position_m=1.0")
    out = {}
    for flag in (False, True):
        monkeypatch.setattr(me, "BALANCED_STEP", flag)
        out[flag] = _run(extra, 0.03, ConstantLoading(W0 * 2000.0 / 1500.0, OMEGA))
    a, b = out[False], out[True]
    ra, rb = a.records, b.records
    assert len(ra) == len(rb)
    assert np.abs(ra["e_m"] - rb["e_m"]).max() < 5e-11
    np.testing.assert_allclose(rb["hmin_m"], ra["hmin_m"], rtol=0, atol=5e-11)
    np.testing.assert_allclose(rb["pmax_Pa"], ra["pmax_Pa"], rtol=1e-5)
    ca, cb = a.extra["cg_iterations"], b.extra["cg_iterations"]
    assert b.film_solves < 0.6 * a.film_solves, (b.film_solves, a.film_solves)
    assert cb < 0.8 * ca, (cb, ca)


def test_sticky_active_set_update_frees_a_node_that_flipped_only_above_the_loose_threshold():
    """transient.active_set_update_sticky on a 3 x 4 interior: a fixed node is freed by a
    residual above release_above; a node freed earlier in the solve that came out negative
    is fixed again and marked flipped, and is then freed only by a residual above
    flipped_above; a free node that stays positive is left as it is. It returns the changes and
    how many of them fixed a node."""
    from hipmj.reynolds.transient import active_set_update_sticky
    ni, nj = 5, 6
    n = ni * nj
    x, r = np.zeros(n), np.zeros(n)
    fixed, released, flipped = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
    a, b, c = 1 * nj + 1, 2 * nj + 2, 3 * nj + 3
    fixed[[a, b]] = True
    r[a], r[b] = 2e-3, 5e-4                 # a above 1e-3, b below
    x[c] = 1.0
    assert active_set_update_sticky(ni, nj, x, r, fixed, released, flipped, 1e-3, 1e-1) == (1, 0)
    assert not fixed[a] and released[a] and fixed[b] and not fixed[c]
    x[a] = -1e-9                             # the freed node comes out negative
    assert active_set_update_sticky(ni, nj, x, r, fixed, released, flipped, 1e-3, 1e-1) == (1, 1)
    assert fixed[a] and flipped[a] and x[a] == 0.0
    r[a] = 2e-2                              # above release_above, below flipped_above: held
    assert active_set_update_sticky(ni, nj, x, r, fixed, released, flipped, 1e-3, 1e-1) == (0, 0)
    r[a] = 0.2
    assert active_set_update_sticky(ni, nj, x, r, fixed, released, flipped, 1e-3, 1e-1) == (1, 0)
    assert not fixed[a]


def _line_lcp_psor(L, c, sweeps=20000):
    """q >= 0, L q - c >= 0, q (L q - c) = 0 for a small M-matrix L: projected Gauss-Seidel to
    convergence (the reference of the release prediction's line solves)."""
    q = np.zeros(len(c))
    for _ in range(sweeps):
        for j in range(len(c)):
            q[j] = max(0.0, q[j] + (c[j] - L[j] @ q) / L[j, j])
    return q


def test_release_prediction_solves_decoupled_lines_exactly():
    """transient.predict_released: with no coupling between the lines (aE = aW = cth = 0) the
    projected line sweep is the exact complementarity solution of each line, (A + K5)(q - p)
    = r where q > 0, q = 0 where the residual stays <= 0. On a 7 x 12 grid with a random
    pressure on part of each row and a random residual, the nodes it frees (in place, marked
    released; it fixes none) are exactly the fixed nodes where the line solution (projected
    Gauss-Seidel to convergence) is positive, except a flipped node, which it never frees;
    it returns their number."""
    from hipmj.reynolds.transient import predict_released
    ni, nj = 7, 12
    n = ni * nj
    rng = np.random.default_rng(11)
    aN, aS, creact = rng.random(n) + 0.5, rng.random(n) + 0.5, 0.2 * rng.random(n)
    cphi = 0.1 * rng.random(n)
    zero = np.zeros(n)
    interior = np.zeros((ni, nj), bool)
    interior[1:-1, 1:-1] = True
    interior = interior.ravel()
    fixed = interior & (rng.random(n) < 0.6)
    p = np.where(interior & ~fixed, rng.random(n), 0.0)
    r = rng.standard_normal(n) * interior
    expect = np.zeros(n, bool)
    for i in range(1, ni - 1):
        js = np.arange(1, nj - 1)
        k = i * nj + js
        m = len(js)
        L = np.diag(aN[k] + aS[k] + creact[k])
        for a in range(m - 1):
            L[a, a + 1] = cphi[k[a]] - aN[k[a]]
            L[a + 1, a] = cphi[k[a + 1]] - aS[k[a + 1]]
        q = _line_lcp_psor(L, r[k] + L @ p[k])
        expect[k] = fixed[k] & (q > 1e-12)
    assert 3 < expect.sum() < fixed.sum()                   # the case frees some, not all
    flipped = np.zeros(n, bool)
    flipped[np.flatnonzero(expect)[0]] = True
    delta, released = np.zeros(n), np.zeros(n, bool)
    work = (np.zeros(nj, np.bool_), np.zeros(nj), np.zeros(nj), np.zeros(nj))
    before = fixed.copy()
    count = predict_released(ni, nj, zero, zero, aN, aS, creact, cphi, zero, p, r, fixed, flipped, released, 0.0, 1,
                             delta, *work)
    freed = before & ~fixed
    assert np.array_equal(freed, expect & ~flipped)
    assert np.array_equal(released, freed)
    assert not (fixed & ~before).any()
    assert count == int((expect & ~flipped).sum())


def test_release_prediction_keeps_the_balanced_step(steady, monkeypatch):
    """The balanced solve of the 1.5 -> 2 kN load step (dt 1 ms) with the release prediction
    (transient.RELEASE_SWEEPS = 2, the default; it frees nodes) and without it (0): the same
    head position to 1e-6 of the distance the head moves, the same pressure to 1e-5 of pmax
    and the same cavitated set. The prediction only changes the path of the active set: on
    this isolated 500 N jump it takes more passes (measured on 32 x 32: 9 against 7), over the
    gait fewer (26 % over the main job's first 2.4 s on 128 x 128, docs/bench_gait.md)."""
    import hipmj.reynolds.transient as tr
    cfg, solver, eq = steady
    p_eq = solver.pressure.ravel().copy()
    force = -(W0 * 2000.0 / 1500.0 + eq.film.friction_N)
    out = {}
    for sweeps in (0, 2):
        monkeypatch.setattr(tr, "RELEASE_SWEEPS", sweeps)
        T = TransientFilmStep(solver)
        T.prepare(eq.e_m, np.zeros(3), OMEGA, p_eq, 1e-3)
        p = p_eq.copy()
        e = T.solve_balanced(force, p)
        out[sweeps] = (e, p, T.active_set_iterations, T.predicted_releases)
    (e0, p0, n0, r0), (e2, p2, n2, r2) = out[0], out[2]
    moved = float(np.linalg.norm(e0 - eq.e_m))
    assert moved > 50e-9
    assert float(np.linalg.norm(e2 - e0)) < 1e-6 * moved
    assert np.abs(p2 - p0).max() < 1e-5 * p0.max()
    assert np.array_equal(p2 > 0.0, p0 > 0.0)
    assert r0 == 0 and r2 > 0
