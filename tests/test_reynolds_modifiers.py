"""The Reynolds equation's coefficient modifiers (hipmj/reynolds/modifiers.py, applied in
kernels.assemble_level): Patir & Cheng flow factors and piezoviscosity, on the rigid path
and on the coupled EHL path."""
import math

import numpy as np
import pytest

from hipmj.config import Bearing, Contact, Fluid, Geometry, GridSpec, RunConfig, SolverOptions
from hipmj.contact.kernels import pressure_flow_factor
from hipmj.elastic import get_deformation_model
from hipmj.equilibrium import steady_equilibrium
from hipmj.errors import ConfigError, SolverError
from hipmj.film import FilmSolver, FilmState
from hipmj.grid import CupGrid, cup_apex
from hipmj.reynolds import kernels as K
from hipmj.reynolds.modifiers import NO_MODIFIERS, FlowFactors, flow_factor_model, kernel_modifiers
from hipmj.viscosity import viscosity

GEO = Geometry()
C, RC, MU = GEO.c_m, GEO.Rc_m, Fluid().mu_Pas
A = cup_apex(math.pi / 4)
OMEGA = (0.0, 0.0, 1.5)
WEDGE = FilmState.of(0.97 * C * A, omega_radps=OMEGA)   # isoviscous pmax 19.3 MPa at 64 x 64
PATIR_CHENG = Contact(flow_factors="patir-cheng")


class ZeroDeformation:
    """An elastic operator that never deforms: the coupled EHL path on a rigid film."""

    is_rigid = False

    def __init__(self, g):
        self.levels, self.g = g.levels, g

    def apply(self, level, p, w):
        w[:] = 0.0

    def diagonal(self, level):
        return np.zeros(int(self.g.ni[level] * self.g.nj[level]))


def solver(n=64, fluid=Fluid(), ff=None, ehl=False, **opt):
    opt.setdefault("tol", 1e-10)
    sq = opt.pop("squeeze", False)
    return FilmSolver(GEO, fluid, GridSpec(n, n), SolverOptions(**opt), squeeze=sq,
                      contact=PATIR_CHENG if ff is not None else Contact(), flow_factors=ff,
                      deformation=ZeroDeformation if ehl else None)


def phi_x_published(H):
    """Patir & Cheng (1978) Table: gamma = 1, phi_x = 1 - C exp(-r H), C = 0.90, r = 0.56."""
    return 1.0 - 0.90 * np.exp(-0.56 * H)


def phi_s_published(H):
    """Patir & Cheng (1979) Table: gamma = 1, Phi_s = A1 H^a1 exp(-a2 H + a3 H^2) for H <= 5
    (A1 1.899, a1 0.98, a2 0.92, a3 0.05), A2 exp(-0.25 H) above (A2 1.126)."""
    H = np.asarray(H, float)
    return np.where(H <= 5.0, 1.899 * H ** 0.98 * np.exp(-0.92 * H + 0.05 * H * H), 1.126 * np.exp(-0.25 * H))


# ------------------------------------------------------------------ flow factors
def test_assembled_pressure_flow_factor_is_patir_cheng_at_every_face():
    """aE, aN with flow factors over the smooth ones = the published phi_x(h_face / sigma) at
    every interior node (H from 1.0 to 20 over this film); f0 unchanged for equal roughness."""
    ff = FlowFactors(1.5e-6 / math.sqrt(2), 1.5e-6 / math.sqrt(2))   # sigma 1.5 um, Vs = 0
    st = FilmState.of(0.95 * C * A, omega_radps=OMEGA)
    s0, s1 = solver(32), solver(32, ff=ff)
    s0.solve(st, warm=False)
    s1.solve(st, warm=False)
    n, m = 33, 33
    k = slice(0, n * m)
    inner = np.zeros((n, m), bool)
    inner[1:-1, 1:-1] = True
    inner = inner.ravel()
    hE = s1.film.h_theta[k][inner]
    hN = s1.film.h_phi[k][inner]
    assert 1.0 < hE.min() / ff.sigma_m < 1.1 and hE.max() / ff.sigma_m > 19
    np.testing.assert_allclose(s1.aE[k][inner] / s0.aE[k][inner], phi_x_published(hE / ff.sigma_m), rtol=1e-13)
    np.testing.assert_allclose(s1.aN[k][inner] / s0.aN[k][inner], phi_x_published(hN / ff.sigma_m), rtol=1e-13)
    np.testing.assert_array_equal(s1.f0[k], s0.f0[k])
    # the kernel function at the table's points
    for H in (0.5, 1.0, 2.0, 4.0, 6.0):
        assert pressure_flow_factor(H) == pytest.approx(phi_x_published(H), rel=1e-15)


def test_shear_flow_term_is_the_published_phi_s_flux_at_every_face():
    """f0 with a rough head (Vs = +1) minus f0 with equal roughness (Vs = 0), same sigma:
    -(Rc/2)[(sigma Phi_s(H_E) U_E sin_E - ...W)/dtheta + (sigma Phi_s(H_N) U_N - ...S)/dphi],
    evaluated here in numpy with the published constants (1e-12 of the term's size)."""
    sig = 1.5e-6
    st = FilmState.of(0.95 * C * A, omega_radps=OMEGA)
    s_eq = solver(32, ff=FlowFactors(sig / math.sqrt(2), sig / math.sqrt(2)))
    s_hd = solver(32, ff=FlowFactors(sig, 0.0))
    s_eq.solve(st, warm=False)
    s_hd.solve(st, warm=False)
    g = s_hd.grid
    n, m = int(g.ni[0]), int(g.nj[0])
    sl = slice(0, n * m)
    h_th = s_hd.film.h_theta[sl].reshape(n, m)
    h_ph = s_hd.film.h_phi[sl].reshape(n, m)
    ut = s_hd.ut_face[sl].reshape(n, m)
    up = s_hd.up_face[sl].reshape(n, m)
    sth = g.sin_theta_half[: n - 1]
    qth = sig * phi_s_published(h_th / sig) * ut * np.r_[sth, 0.0][:, None]   # theta-face flux / (U/2)
    qph = sig * phi_s_published(h_ph / sig) * up
    d = np.zeros((n, m))
    d[1:-1, 1:-1] = -0.5 * RC * ((qth[1:-1, 1:-1] - qth[:-2, 1:-1]) / g.dtheta[0]
                                 + (qph[1:-1, 1:-1] - qph[1:-1, :-2]) / g.dphi[0])
    got = (s_hd.f0[sl] - s_eq.f0[sl]).reshape(n, m)
    assert np.abs(d).max() > 1e-3 * np.abs(s_eq.f0[sl]).max()    # a term of a size that matters
    assert np.abs(got - d).max() < 1e-12 * np.abs(d).max() + 1e-13 * np.abs(s_eq.f0[sl]).max()


def test_large_h_over_sigma_reproduces_the_smooth_film():
    """h / sigma >= 60 everywhere: phi_x - 1 ~ 2e-15, sigma Phi_s ~ 1e-15 sigma; the force
    equals the smooth one (measured 5e-10 at tol 1e-10), rough head or rough cup."""
    r0 = solver().solve(WEDGE, warm=False).copy()
    sig = r0.hmin_m / 60.0
    for hq, cq in ((sig, 0.0), (0.0, sig)):
        r = solver(ff=FlowFactors(hq, cq)).solve(WEDGE, warm=False)
        assert np.linalg.norm(r.force_N - r0.force_N) < 1e-6 * np.linalg.norm(r0.force_N)


@pytest.mark.parametrize("ehl", [False, True])
def test_uniform_squeeze_film_scales_as_one_over_phi_x(ehl):
    """Concentric head approaching the apex at 1 mm/s: h = c everywhere, so phi_x(c/sigma) is
    one constant and the pressure is exactly the smooth one over phi_x (sigma = c/2: phi_x =
    0.70635); the load is the closed form 4 pi mu Rc^4 e' / c^3 (hipmj.squeeze, concentric
    limit) over phi_x to the grid's error (measured 2.8e-4 at 64). Rigid and EHL paths."""
    ff = FlowFactors(12e-6, 9e-6)        # sigma 15 um = c / 2, Vs = 0.28 (no shear term without sliding)
    phi = phi_x_published(C / ff.sigma_m)
    assert phi == pytest.approx(0.706348, abs=1e-6)
    st = FilmState.of(np.zeros(3), v_mps=1e-3 * A)
    r0 = solver(squeeze=True, ehl=ehl).solve(st, warm=False).copy()
    r1 = solver(squeeze=True, ff=ff, ehl=ehl).solve(st, warm=False).copy()
    assert r0.cavitated_fraction == 0.0
    assert abs(r1.pressure_Pa * phi - r0.pressure_Pa).max() < 1e-8 * r0.pmax_Pa
    W0 = 4 * math.pi * MU * RC ** 4 * 1e-3 / C ** 3
    assert -r1.force_N @ A == pytest.approx(W0 / phi, rel=1e-3)


def test_shear_flow_is_affine_in_the_variance_difference_and_a_rough_cup_carries_more():
    """Same sigma (1.5 um, H >= 2 here, where Phi_s falls with H): full Sommerfeld (no
    cavitation) is linear in the shear term, so p(Vs = +1) + p(Vs = -1) = 2 p(Vs = 0); with
    cavitation the rough stationary cup (Vs = -1) steepens the effective wedge
    h + sigma Vs Phi_s(h/sigma) and carries more than equal roughness, a rough head less
    (measured 346.7, 317.7, 288.7 N; smooth 301.3 N)."""
    sig = 1.5e-6
    st = FilmState.of(0.9 * C * A, omega_radps=OMEGA)
    cases = {"head": FlowFactors(sig, 0.0), "cup": FlowFactors(0.0, sig),
             "equal": FlowFactors(sig / math.sqrt(2), sig / math.sqrt(2))}
    assert [cases[k].variance_difference for k in ("head", "cup")] == [1.0, -1.0]
    assert abs(cases["equal"].variance_difference) < 1e-15
    p = {k: solver(ff=ff, cavitation=False, tol=1e-11).solve(st, warm=False).pressure_Pa.copy()
         for k, ff in cases.items()}
    assert abs(p["head"] + p["cup"] - 2 * p["equal"]).max() < 1e-9 * abs(p["equal"]).max()
    assert abs(p["head"] - p["cup"]).max() > 0.05 * abs(p["equal"]).max()
    W = {k: float(-solver(ff=ff).solve(st, warm=False).force_N @ A) for k, ff in cases.items()}
    W0 = float(-solver().solve(st, warm=False).force_N @ A)
    assert W["cup"] > W["equal"] > W["head"]
    assert W["equal"] > W0    # phi_x < 1 holds the fluid back: a higher pressure for the same wedge
    assert W["cup"] / W["head"] == pytest.approx(1.20, abs=0.02)


def test_flow_factor_config():
    with pytest.raises(ConfigError) as ex:
        Contact(flow_factors="christensen")
    assert ex.value.field == "contact.flow_factors"
    with pytest.raises(ConfigError) as ex:
        RunConfig(contact=PATIR_CHENG, bearing=Bearing(material="rigid"))   # smooth, Rq 0
    assert ex.value.field == "bearing.head_Rq_m"
    with pytest.raises(ConfigError) as ex:
        FilmSolver(grid=GridSpec(16, 16), contact=PATIR_CHENG)
    assert ex.value.field == "contact.flow_factors"
    cfg = RunConfig(contact=PATIR_CHENG, bearing=Bearing(material="mop"))
    ff = flow_factor_model(cfg)
    # CoCrMo head Rq 12.5 nm in a UHMWPE liner Rq 125 nm: sigma 125.6 nm, Vs = -0.980
    assert ff.sigma_m == pytest.approx(math.hypot(12.5e-9, 125e-9), rel=1e-12)
    assert ff.variance_difference == pytest.approx((12.5 ** 2 - 125 ** 2) / (12.5 ** 2 + 125 ** 2), rel=1e-12)
    assert flow_factor_model(RunConfig()) is None
    assert kernel_modifiers(Fluid()) == NO_MODIFIERS


# ------------------------------------------------------------------ piezoviscosity
def test_viscosity_ratio_kernel_is_the_viscosity_law():
    mu0, alpha = 0.5, 2e-8
    for law, name in ((1, "barus"), (2, "roelands")):
        mods = kernel_modifiers(Fluid(mu_Pas=mu0, piezoviscosity=name, alpha_per_Pa=alpha))
        for p in (0.0, 1e6, 5e7, 1e9):
            assert K.viscosity_ratio(law, p, *mods[4:7]) * mu0 == pytest.approx(
                float(viscosity(name, p, mu0, alpha)), rel=1e-14)


def test_barus_raises_the_couette_friction_by_exp_alpha_p_under_a_uniform_pressure():
    """A uniform pressure p0 has no gradient: the shear stress is mu(p0) U / h, the friction
    exactly exp(alpha p0) times the isoviscous one (Barus, alpha 2e-8 /Pa, p0 = 40 MPa: e^0.8);
    Roelands by its own mu(p0) / mu0."""
    g = CupGrid.full_depth(32, 32, math.pi / 4, 2)
    n, m = int(g.ni[0]), int(g.nj[0])
    rng = np.random.default_rng(1)
    h = C * (0.3 + rng.random(n * m))
    ut, up = rng.standard_normal(n * m), rng.standard_normal(n * m)
    p = np.full(n * m, 40e6)
    e = np.array([1e-6, -2e-6, 3e-6])
    args = (n, m, g.sin_theta[:n], g.cos_theta[:n], g.sin_phi[:m], g.cos_phi[:m], g.dtheta[0], g.dphi[0], RC,
            h, MU, e, p, ut, up)
    out0, out1 = np.zeros(13), np.zeros(13)
    K.film_integrals(*args, out0, 0.0, NO_MODIFIERS)
    for name in ("barus", "roelands"):
        K.film_integrals(*args, out1, 0.0, kernel_modifiers(Fluid(piezoviscosity=name, alpha_per_Pa=2e-8)))
        ratio = float(viscosity(name, 40e6, MU, 2e-8)) / MU
        np.testing.assert_allclose(out1[3:6], ratio * out0[3:6], rtol=1e-13, atol=1e-13 * abs(out0[3:6]).max())
        np.testing.assert_array_equal(out1[0:3], out0[0:3])    # the pressure force is the same
    assert float(viscosity("barus", 40e6, MU, 2e-8)) / MU == pytest.approx(math.exp(0.8), rel=1e-15)


def test_barus_film_is_the_reduced_pressure_transform_second_order():
    """On rigid surfaces the Barus film is exact in closed form: q = (1 - exp(-alpha p))/alpha
    satisfies the isoviscous Reynolds equation (grad q = grad p / exp(alpha p); q >= 0 exactly
    where p >= 0), so p = -ln(1 - alpha q)/alpha with q the isoviscous film. alpha with
    alpha q_max = 0.5 (peak raised 1.386 times): the discrete film (face viscosity at the
    mean node pressure) reaches the transform at second order (measured max error over pmax
    2.6e-3, 6.7e-4, 1.6e-4 at 32, 64, 128)."""
    errs = []
    for n in (32, 64, 128):
        q = solver(n).solve(WEDGE, warm=False).pressure_Pa.copy()
        alpha = 0.5 / q.max()
        r = solver(n, Fluid(piezoviscosity="barus", alpha_per_Pa=alpha)).solve(WEDGE, warm=False)
        P = -np.log1p(-alpha * q) / alpha
        errs.append(abs(r.pressure_Pa - P).max() / P.max())
    assert errs[1] < 1e-3
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.2), orders


def test_piezoviscous_ehl_path_solves_the_same_discrete_problem():
    """The coupled EHL cycle (re-assembling mu(p) before every sweep) on a film that does not
    deform gives the rigid path's piezoviscous film (which iterates assembly and V-cycles)."""
    q = solver().solve(WEDGE, warm=False)
    fl = Fluid(piezoviscosity="barus", alpha_per_Pa=0.5 / q.pmax_Pa)
    rr = solver(fluid=fl).solve(WEDGE, warm=False).copy()
    re = solver(fluid=fl, ehl=True).solve(WEDGE, warm=False)
    assert abs(re.pressure_Pa - rr.pressure_Pa).max() < 1e-8 * rr.pmax_Pa
    assert np.linalg.norm(re.friction_N - rr.friction_N) < 1e-8 * np.linalg.norm(rr.friction_N)


def test_rigid_barus_film_exists_only_below_alpha_q_max_one():
    """The transform has no solution where alpha q_max >= 1 (the viscosity diverges): the
    solve there is a SolverError naming the bound; at alpha q_max = 0.5 the lagged
    coefficients converge in a few more cycles than the isoviscous solve (measured 9 vs 5)."""
    st = FilmState.of(0.99 * C * A, omega_radps=OMEGA)
    q = solver(tol=1e-8).solve(st, warm=False)
    iso_cycles = q.cycles
    r = solver(fluid=Fluid(piezoviscosity="barus", alpha_per_Pa=0.5 / q.pmax_Pa), tol=1e-8).solve(st, warm=False)
    assert r.cycles <= iso_cycles + 6
    with pytest.raises(SolverError, match="below 1"):
        solver(fluid=Fluid(piezoviscosity="barus", alpha_per_Pa=1.1 / q.pmax_Pa), tol=1e-8).solve(st, warm=False)


def half_space(material="mom"):
    b = Bearing(material=material)
    return lambda g: get_deformation_model("half-space").build(g, GEO.Rc_m, b)


def test_piezoviscous_ehl_metal_on_metal_film_thickens():
    """CoCrMo on CoCrMo, 0.5 Pa s, 2 kN along the apex at 1.5 rad/s (64 x 64): Barus at
    alpha = 2e-8 /Pa thickens the film (measured hmin 611 -> 752 nm, +23 %; Roelands 747 nm)
    and the coupled cycle converges as fast as isoviscous (0.053 per cycle, 5 cycles at
    e = c + 2 um). Reported, not tuned: the bounds only catch a change of behaviour."""
    hmin = {}
    for name, alpha in (("none", 0.0), ("barus", 2e-8), ("roelands", 2e-8)):
        s = FilmSolver(GEO, Fluid(mu_Pas=0.5, piezoviscosity=name, alpha_per_Pa=alpha), GridSpec(64, 64),
                       SolverOptions(), deformation=half_space())
        r = s.solve(FilmState.of((C + 2e-6) * A, omega_radps=OMEGA), warm=False)
        h = s.residual_history
        assert r.residual < 1e-8 and (h[-1] / h[0]) ** (1 / (r.cycles - 1)) < 0.15
        eq = steady_equilibrium(s, 2000.0 * A, OMEGA)
        assert eq.relative_residual < 1e-6
        hmin[name] = eq.film.hmin_m
    assert 1.15 < hmin["barus"] / hmin["none"] < 1.35
    assert hmin["none"] < hmin["roelands"] < hmin["barus"]    # Roelands is milder above p ~ 0.1 GPa
