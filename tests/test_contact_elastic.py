"""Greenwood-Tripp asperities on elastic surfaces (hipmj.contact.elastic inside the coupled
EHL cycle, hipmj/reynolds/ehl.py): the surfaces deform under the fluid and the asperity
pressure together, w = K (p + p_a(h)), h = c - e.e_r + w."""
import math

import numpy as np
import pytest

from hipmj.config import Bearing, Contact, Fluid, Geometry, GridSpec
from hipmj.contact import greenwood_tripp as G
from hipmj.elastic import HalfSpaceOperator
from hipmj.elastic.formulas import hertz_contact, moment_radius
from hipmj.equilibrium import steady_equilibrium
from hipmj.film import FilmSolver, FilmState
from hipmj.grid import CupGrid, cup_apex

GEO = Geometry()
RC, C = GEO.Rc_m, GEO.c_m
A = cup_apex(math.pi / 4)
OMEGA = (0.0, 0.0, 1.5)


def mom_model(sigma_m):
    rq = sigma_m / math.sqrt(2.0)
    return G.GreenwoodTripp.from_bearing(Bearing(material="mom", head_Rq_m=rq, cup_Rq_m=rq))


def solver(gt, n, mu_Pas=0.0025, rough=True):
    """A FilmSolver on the mom half-space (E* of the model) with or without its asperities."""
    kw = dict(contact=Contact(model="greenwood-tripp"), asperities=gt) if rough else {}
    return FilmSolver(GEO, Fluid(mu_Pas=mu_Pas), GridSpec(n, n),
                      deformation=lambda g: HalfSpaceOperator(g, RC, gt.E_prime_Pa / 2), **kw)


def node_areas(grid):
    """Trapezoidal node areas (m^2) of the finest level, (ni, nj)."""
    wi = np.ones(grid.shape[0])
    wi[[0, -1]] = 0.5
    wj = np.ones(grid.shape[1])
    wj[[0, -1]] = 0.5
    return np.outer(np.sin(grid.theta) * wi, wj) * grid.dtheta[0] * grid.dphi[0] * RC * RC


def unit_radial(grid):
    th, ph = np.meshgrid(grid.theta, grid.phi, indexing="ij")
    return np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)


def test_thick_film_equals_the_smooth_elastic_solve():
    """lambda large (0.5 Pa s, head 1 um past the clearance, EHL film 0.58 um, sigma 17.7 nm:
    lambda 33): the asperity load is below 1e-6 of the fluid load (measured 6e-241 N) and the
    film equals the smooth elastic solve (force measured equal to 1e-11, the same cycles)."""
    gt = G.GreenwoodTripp.from_bearing(Bearing(material="mom"))
    st = FilmState.of((C + 1e-6) * A, omega_radps=OMEGA)
    smooth = solver(gt, 32, 0.5, rough=False).solve(st, warm=False).copy()
    rough = solver(gt, 32, 0.5).solve(st, warm=False).copy()
    W = float(np.linalg.norm(smooth.force_N))
    assert W > 1000.0 and rough.hmin_m / gt.sigma_m > 30.0
    assert rough.asperity_load_N < 1e-6 * W
    np.testing.assert_allclose(rough.force_N, smooth.force_N, rtol=1e-8, atol=1e-8 * W)
    assert rough.hmin_m == pytest.approx(smooth.hmin_m, rel=1e-8)
    np.testing.assert_allclose(rough.deformation_m, smooth.deformation_m, rtol=0, atol=1e-8 * smooth.max_deformation_m)


def test_dry_limit_is_the_harness_dry_contact():
    """omega = 0, no squeeze: the fluid carries nothing and the EHL solve is the dry rough
    contact of hipmj.contact.dry (the same discrete equations, solved there by its own Newton
    on t = h / sigma): at that harness's eccentricity for 2 kN the film solver's asperity
    pressure equals the harness's to 1e-9 of the peak (measured 9e-11) and carries 2 kN."""
    from hipmj.contact.dry import dry_contact
    gt = mom_model(10e-9)
    grid = CupGrid(32, 32)
    d = dry_contact(grid, RC, C, 2000.0, gt, operator=HalfSpaceOperator(grid, RC, gt.E_prime_Pa / 2))
    r = solver(gt, 32).solve(FilmState.of(d.e_m * A), warm=False)
    assert np.linalg.norm(r.force_N) == 0.0
    assert float(-(r.contact_force_N @ A)) == pytest.approx(2000.0, rel=1e-8)
    pa = gt.pressure_Pa(r.film_m.ravel()).reshape(r.film_m.shape)
    assert np.abs(pa - d.pressure_Pa).max() < 1e-9 * d.pressure_Pa.max()
    assert r.asperity_pmax_Pa == pytest.approx(d.pressure_Pa.max(), rel=1e-9)


def test_dry_limit_tends_to_hertz_as_sigma_goes_to_zero():
    """The asperities alone carry 2 kN (omega = 0: no fluid) on the mom half-space, 64 x 64,
    the balance found by hipmj.equilibrium. As sigma -> 0 the asperity pressure tends to the
    smooth dry contact of hipmj.elastic.contact on the same grid (its sigma = 0 limit), the
    differences halving with sigma (first order), measured:

        sigma (nm)   pmax / smooth - 1   a / smooth - 1   approach / smooth - 1
        20           -0.0059             +0.0062          +0.0010
        10           -0.0029             +0.0029          +0.0006
         5           -0.0014             +0.0015          +0.0003

    (a the moment radius sqrt(5/2 <r^2>_p)); against Hertz's closed form with the gap's own
    radius R' = Rc^2 / |e| pmax / p0' = 1.0061, 1.0091, 1.0106 (the smooth grid solution's
    1.0120: the 64 x 64 discretisation)."""
    from hipmj.elastic.contact import dry_contact
    W = 2000.0
    Es = Bearing(material="mom").reduced_modulus_Pa
    g = solver(mom_model(10e-9), 64).grid
    sm = dry_contact(g, RC, C, Es, W, A)
    a_sm = moment_radius(sm.pressure_Pa, g.theta, g.phi, A, RC)
    dev = {}
    for sigma in (20e-9, 10e-9, 5e-9):
        gt = mom_model(sigma)
        assert gt.E_prime_Pa / 2 == pytest.approx(Es, rel=1e-12)
        s = solver(gt, 64)
        eq = steady_equilibrium(s, W * A, e_guess_m=(C + sm.approach_m) * A, rtol=1e-8)
        r = eq.film
        assert np.linalg.norm(r.force_N) == 0.0 and eq.relative_residual < 1e-8
        pa = gt.pressure_Pa(r.film_m.ravel()).reshape(r.film_m.shape)
        e = float(np.linalg.norm(eq.e_m))
        hz = hertz_contact(W, RC * RC / e, Es)
        dev[sigma] = (r.asperity_pmax_Pa / sm.pmax_Pa - 1, moment_radius(pa, g.theta, g.phi, A, RC) / a_sm - 1,
                      (e - C) / sm.approach_m - 1, r.asperity_pmax_Pa / hz.p0_Pa - 1)
    p20, a20, _, _ = dev[20e-9]
    p5, a5, d5, h5 = dev[5e-9]
    assert -0.008 < p20 < -0.004 and 0.004 < a20 < 0.008, dev
    assert abs(p5) < 0.002 and abs(a5) < 0.002 and abs(d5) < 0.001, dev
    for big, small in ((20e-9, 10e-9), (10e-9, 5e-9)):     # first order in sigma
        for k in (0, 1):
            assert 1.7 < dev[big][k] / dev[small][k] < 2.3, dev
    assert 0.0 < h5 < 0.015, dev


def test_load_split_at_an_equilibrium_and_the_deformation_under_the_total_pressure():
    """mom, 0.1 Pa s, 500 N along the apex, omega 1.5 rad/s, composite sigma 0.3 um (32 x 32,
    lambda 0.91, measured: fluid 483 N, asperities 17.6 N). At the balance found by
    hipmj.equilibrium: the film's pressure and the asperity pressure p_a(h) of its film field,
    integrated here, plus the fluid and boundary friction, balance the load to 1e-6 of it;
    the deformation is that of the total pressure, w = K (p + p_a(h)) to 1e-6 sigma (an
    independent apply), not K p alone; the cold solve there converges at <= 0.1 per cycle
    (measured 0.030, 0.039, 0.043, 0.049; the smooth elastic solve at that e: 0.21-0.27)."""
    gt = mom_model(0.3e-6)
    s = solver(gt, 32, 0.1)
    W = 500.0 * A
    eq = steady_equilibrium(s, W, OMEGA, rtol=1e-8)
    r = eq.film
    g = s.grid
    dA = node_areas(g)[..., None]
    er = unit_radial(g)
    fluid = -(r.pressure_Pa[..., None] * er * dA).sum(axis=(0, 1))
    pa = gt.pressure_Pa(r.film_m.ravel()).reshape(r.film_m.shape)
    asperity = -(pa[..., None] * er * dA).sum(axis=(0, 1))
    np.testing.assert_allclose(fluid, r.force_N, rtol=0, atol=1e-9 * 500.0)
    np.testing.assert_allclose(asperity, r.contact_force_N, rtol=0, atol=1e-9 * 500.0)
    share = float(-(asperity @ A)) / 500.0
    assert 0.02 < share < 0.1
    total = fluid + asperity + r.friction_N + r.contact_friction_N
    assert np.linalg.norm(total + W) < 1e-6 * 500.0
    assert float(np.linalg.norm(r.contact_friction_N)) == pytest.approx(gt.mu_boundary * r.asperity_load_N, rel=1e-2)
    op = HalfSpaceOperator(g, RC, gt.E_prime_Pa / 2)
    w = np.zeros(r.pressure_Pa.size)
    op.apply(0, (r.pressure_Pa + pa).ravel(), w)
    assert np.abs(w - r.deformation_m.ravel()).max() < 1e-6 * gt.sigma_m
    op.apply(0, np.ascontiguousarray(pa.ravel()), w)
    assert w.max() > 1e3 * gt.sigma_m * 1e-6
    cold = s.solve(FilmState.of(eq.e_m, omega_radps=OMEGA), warm=False)
    h = s.residual_history
    assert cold.cycles >= 2 and (h[1:] / h[:-1]).max() < 0.1, h


def test_cli_equilibrium_and_film_with_greenwood_tripp_on_mom(capsys):
    """`hipmj equilibrium` and `hipmj film` accept greenwood-tripp on the elastic mom bearing
    (once refused) and report the rough-surface keys: lambda = hmin / sigma, an asperity
    share of the 500 N load of a few per cent (0.1 Pa s, composite sigma 0.3 um, 32 x 32),
    the scalar asperity load >= the asperity force's magnitude, the boundary friction at most
    mu_boundary times it; `hipmj film` at the balance gives the same asperity force."""
    import json
    from hipmj.cli import main
    rq = 0.3e-6 / math.sqrt(2.0)
    common = ["--set", 'bearing.material="mom"', "--set", 'contact.model="greenwood-tripp"',
              "--set", f"bearing.head_Rq_m={rq!r}", "--set", f"bearing.cup_Rq_m={rq!r}",
              "--set", "fluid.mu_Pas=0.1", "--set", "grid.n_theta=32", "--set", "grid.n_phi=32"]
    W = 500.0 * A
    assert main(["equilibrium", *common, "--load=" + ",".join(repr(float(x)) for x in W), "--omega", "0,0,1.5", "--json"]) == 0
    eq = json.loads(capsys.readouterr().out)
    assert eq["deformation_model"] == "half-space" and eq["relative_residual"] < 1e-6
    assert eq["lambda"] == pytest.approx(eq["hmin_um"] * 1e-6 / 0.3e-6, rel=1e-9)
    Fa = np.asarray(eq["asperity_force_N"])
    assert 0.02 < float(-(Fa @ A)) / 500.0 < 0.1
    assert eq["asperity_load_N"] >= np.linalg.norm(Fa)
    mu_b = mom_model(0.3e-6).mu_boundary
    assert 0.0 < np.linalg.norm(eq["boundary_friction_N"]) <= mu_b * eq["asperity_load_N"] * (1 + 1e-12)
    e_um = ",".join(repr(float(x)) for x in eq["e_grid_um"])
    assert main(["film", *common, f"--e={e_um}", "--omega", "0,0,1.5", "--json"]) == 0
    film = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(film["asperity_force_N"], Fa, rtol=1e-6, atol=1e-9 * 500.0)


def _gt_elastic_cfg(*extra):
    from hipmj.config import load_config
    rq = 0.3e-6 / math.sqrt(2.0)
    return load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'",
                                  "contact.model='greenwood-tripp'", f"bearing.head_Rq_m={rq!r}",
                                  f"bearing.cup_Rq_m={rq!r}", "fluid.mu_Pas=0.1",
                                  "dynamics.gravity_anatomical_mps2=[0,0,0]", "dynamics.mode='inertial'",
                                  "film.squeeze=false") + extra)


def test_inertial_run_at_the_mixed_balance_keeps_the_load_split():
    """The inertial mode with greenwood-tripp on the elastic mom bearing (0.1 Pa s, composite
    sigma 0.3 um, lambda ~ 0.9): released at rest at the steady balance of a constant 500 N,
    the head stays there (drift < 1e-9 m) and at every record fluid force + shear + asperity
    force + boundary friction balance the load to 1e-3 of it (the run's film tolerance), the
    asperities carrying 2-10 % of it."""
    from hipmj.ehl import film_solver
    from hipmj.simulate import ConstantLoading, simulate
    W, omega = 500.0 * A, np.array(OMEGA)
    cfg = _gt_elastic_cfg()
    eq = steady_equilibrium(film_solver(cfg), W, omega)
    e_um = ",".join(f"{x * 1e6:.12g}" for x in eq.e_m)
    cfg = _gt_elastic_cfg("initial.mode='given'", "initial.frame='grid'", f"initial.e_um=[{e_um}]")
    out = simulate(cfg, loading=ConstantLoading(W, omega), t_end_s=2e-4)
    assert out.status == "completed", out.message
    rec = out.records
    assert np.linalg.norm(rec["e_m"] - eq.e_m, axis=1).max() < 1e-9
    total = rec["fluid_N"] + rec["friction_N"] + rec["contact_N"]
    assert np.abs(total + W).max() < 1e-3 * 500.0
    share = -(rec["contact_N"] @ A) / 500.0
    assert share.min() > 0.02 and share.max() < 0.1


def test_field_snapshot_logs_the_asperity_pressure_on_elastic_surfaces():
    """The Rerun field callback with greenwood-tripp on elastic surfaces solves w = K (p + p_a)
    for the snapshot's pressure: for the converged field of a balance it gives the solve's
    own deformation (to 1e-6 sigma) and its asperity pressure p_a(h) (to 1e-6 of the peak)."""
    from hipmj.contact import asperity_model
    from hipmj.ehl import film_solver
    from hipmj.runs import field_logger
    cfg = _gt_elastic_cfg()
    solver = film_solver(cfg)
    eq = steady_equilibrium(solver, 500.0 * A, OMEGA)
    got = {}

    class Capture:
        def log_field(self, t, p, e_m=None, deformation_m=None, asperity_pressure_Pa=None):
            got["w"], got["pa"] = deformation_m.copy(), asperity_pressure_Pa.copy()

    field_logger(cfg, solver.grid, Capture(), solver.deformation)(0.0, eq.film.pressure_Pa, eq.e_m)
    gt = asperity_model(cfg)
    pa = gt.pressure_Pa(eq.film.film_m.ravel()).reshape(solver.grid.shape)
    assert pa.max() > 0.1e6
    np.testing.assert_allclose(got["w"], eq.film.deformation_m, rtol=0, atol=1e-6 * gt.sigma_m)
    np.testing.assert_allclose(got["pa"], pa, rtol=0, atol=1e-6 * pa.max())
