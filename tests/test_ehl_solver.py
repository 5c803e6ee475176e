"""The coupled elastohydrodynamic film solve (hipmj/reynolds/ehl.py)."""
import math

import numpy as np
import pytest

from hipmj.config import Bearing, Fluid, Geometry, GridSpec, SolverOptions
from hipmj.elastic import ColumnOperator, get_deformation_model
from hipmj.elastic.formulas import equivalent_radius, hertz_contact
from hipmj.equilibrium import steady_equilibrium
from hipmj.film import FilmSolver, FilmState
from hipmj.grid import cup_apex

GEO = Geometry()
A = cup_apex(math.pi / 4)
OMEGA = (0.0, 0.0, 1.5)


def half_space(material="mom"):
    b = Bearing(material=material)
    return lambda g: get_deformation_model("half-space").build(g, GEO.Rc_m, b)


class Scaled:
    """An operator scaled by a constant (E -> E / s)."""

    is_rigid = False

    def __init__(self, op, s):
        self.op, self.s, self.levels = op, s, op.levels

    def apply(self, level, p, w):
        self.op.apply(level, p, w)
        w *= self.s

    def diagonal(self, level):
        return self.s * self.op.diagonal(level)


def reynolds_residual(g, Rc, mu, e, p, w, ut_th, up_ph):
    """Independent numpy evaluation of the discrete coupled Reynolds equations at the
    finest level: A(h) p - f0(h) with h = c - e.e_r + w (w at a face the mean of its two
    nodes), complementarity as the solver (p > 0: the residual; p = 0: its negative part)."""
    th, ph = g.theta, g.phi
    dt, dp = g.dtheta[0], g.dphi[0]
    c = GEO.c_m

    def gap(t, f):
        return c - (e[0] * np.sin(t) * np.cos(f) + e[1] * np.sin(t) * np.sin(f) + e[2] * np.cos(t))

    tf = th[:-1] + 0.5 * dt
    pf = ph[:-1] + 0.5 * dp
    h_th = gap(tf[:, None], ph[None, :]) + 0.5 * (w[1:] + w[:-1])        # (ni-1, nj)
    h_ph = gap(th[:, None], pf[None, :]) + 0.5 * (w[:, 1:] + w[:, :-1])  # (ni, nj-1)
    s = np.sin(th)[1:-1, None]
    sE = np.sin(tf)[1:, None]
    sW = np.sin(tf)[:-1, None]
    hE, hW = h_th[1:, 1:-1], h_th[:-1, 1:-1]
    hN, hS = h_ph[1:-1, 1:], h_ph[1:-1, :-1]
    k = 1 / (12 * mu)
    aE, aW = sE * hE ** 3 * k / dt ** 2, sW * hW ** 3 * k / dt ** 2
    aN, aS = hN ** 3 * k / (s * dp ** 2), hS ** 3 * k / (s * dp ** 2)
    utE, utW = ut_th[1:, 1:-1], ut_th[:-1, 1:-1]
    upN, upS = up_ph[1:-1, 1:], up_ph[1:-1, :-1]
    rhs = 0.5 * Rc * ((hE * utE * sE - hW * utW * sW) / dt + (hN * upN - hS * upS) / dp)
    P = p
    Ap = ((aE + aW + aN + aS) * P[1:-1, 1:-1] - aE * P[2:, 1:-1] - aW * P[:-2, 1:-1]
          - aN * P[1:-1, 2:] - aS * P[1:-1, :-2])
    r = -rhs - Ap                   # f0 - A p (f0 = -rhs)
    cav = P[1:-1, 1:-1] <= 0
    r[cav] = np.maximum(r[cav], 0.0)
    return r, -rhs


def goenka_booker_faces(g, omega):
    """U on the finest theta and phi faces (goenka-booker: no film dependence)."""
    from hipmj.velocity import get_velocity_model
    th, ph = g.theta, g.phi
    vm = get_velocity_model("goenka-booker")
    ut, _ = vm.evaluate(th[:-1] + 0.5 * g.dtheta[0], ph, GEO.Rc_m, GEO.c_m, np.zeros(3), np.zeros(3), omega)
    _, up = vm.evaluate(th, ph[:-1] + 0.5 * g.dphi[0], GEO.Rc_m, GEO.c_m, np.zeros(3), np.zeros(3), omega)
    return ut, up


@pytest.fixture(scope="module")
def column_case():
    """A soft liner (constrained column, k = 2e-13 m/Pa, e.g. 1 mm of UHMWPE) at 64 x 64."""
    k = 2e-13
    s = FilmSolver(GEO, Fluid(mu_Pas=0.5), GridSpec(64, 64), SolverOptions(),
                   deformation=lambda g: ColumnOperator(g, k))
    st = FilmState.of(0.97 * GEO.c_m * A, omega_radps=OMEGA)
    return k, s, st, s.solve(st, warm=False).copy()


def test_column_solution_satisfies_the_discrete_coupled_equations(column_case):
    k, s, st, r = column_case
    g = s.grid
    p = r.pressure_Pa
    np.testing.assert_allclose(r.deformation_m, k * p, rtol=1e-14, atol=0)   # w = k p at the final p
    ut, up = goenka_booker_faces(g, np.array(OMEGA))
    res, f0 = reynolds_residual(g, GEO.Rc_m, 0.5, st.e_m, p, k * p, ut, up)
    rel = np.linalg.norm(res) / np.linalg.norm(f0)
    assert rel < 1e-8           # the solver's tolerance, evaluated independently
    assert r.residual < 1e-8
    # the film field is the rigid gap plus the deformation
    hr = GEO.c_m - np.einsum("ijk,k->ij", np.stack(np.broadcast_arrays(
        np.sin(g.theta)[:, None] * np.cos(g.phi), np.sin(g.theta)[:, None] * np.sin(g.phi),
        np.cos(g.theta)[:, None] + 0 * g.phi), -1), st.e_m)
    np.testing.assert_allclose(r.film_m, hr + k * p, rtol=0, atol=1e-18)
    assert r.hmin_m == pytest.approx(r.film_m.min(), rel=0, abs=0)


def test_coupling_matters_frozen_first_iterate_is_far_from_the_coupled_solution(column_case):
    """The frozen-deformation first iterate (rigid pressure -> w = k p0 -> Reynolds with that
    film) is not the coupled solution: the liner's deformation changes the film by O(1)."""
    k, s, st, r = column_case
    rig = FilmSolver(GEO, Fluid(mu_Pas=0.5), GridSpec(64, 64), SolverOptions())
    p0 = rig.solve(st, warm=False).pressure_Pa.copy()
    frozen = FilmSolver(GEO, Fluid(mu_Pas=0.5), GridSpec(64, 64), SolverOptions())
    g = frozen.grid
    frozen.film.has_w = True           # a fixed added field: the frozen deformation on every level
    for l in range(g.levels):
        o, ni, nj = int(g.node_offset[l]), int(g.ni[l]), int(g.nj[l])
        step = 1 << l
        frozen.film.w[o:o + ni * nj] = (k * p0[::step, ::step]).ravel()
    r1 = frozen.solve(st, warm=False)
    assert r.pmax_Pa < 0.7 * float(p0.max())           # the liner spreads the load
    assert abs(r1.pmax_Pa - r.pmax_Pa) > 0.2 * r.pmax_Pa  # one frozen iterate is far off
    F, F1 = np.linalg.norm(r.force_N), np.linalg.norm(r1.force_N)
    assert abs(F1 - F) > 0.1 * F


def test_stiff_surfaces_reproduce_the_rigid_film():
    """E -> infinity (half-space operator scaled by 1e-9): the rigid force within 1e-6."""
    st = FilmState.of(0.9 * GEO.c_m * A, omega_radps=OMEGA)
    rig = FilmSolver(GEO, Fluid(), GridSpec(64, 64), SolverOptions()).solve(st, warm=False)
    hs = half_space()
    el = FilmSolver(GEO, Fluid(), GridSpec(64, 64), SolverOptions(), deformation=lambda g: Scaled(hs(g), 1e-9))
    r = el.solve(st, warm=False)
    assert 0 < r.max_deformation_m < 1e-15
    assert np.linalg.norm(r.force_N - rig.force_N) < 1e-6 * np.linalg.norm(rig.force_N)
    assert abs(r.pmax_Pa - rig.pmax_Pa) < 1e-6 * rig.pmax_Pa


@pytest.mark.parametrize("n, bound", [(64, 0.15), (128, 0.15)])
def test_convergence_factor_per_v_cycle_metal_on_metal_2kN(n, bound):
    """CoCrMo on CoCrMo, 0.5 Pa s, 1.5 rad/s, the head 2 um past the rigid clearance
    (about 2.46 kN): the coupled residual (w from the final p) falls by a factor < bound per
    V-cycle (measured 0.052 at 64, 0.076 at 128), cold and warm."""
    s = FilmSolver(GEO, Fluid(mu_Pas=0.5), GridSpec(n, n), SolverOptions(), deformation=half_space())
    st = FilmState.of((GEO.c_m + 2e-6) * A, omega_radps=OMEGA)
    r = s.solve(st, warm=False)
    h = s.residual_history
    assert r.residual < 1e-8 and r.cycles <= 8
    assert (h[-1] / h[0]) ** (1 / (r.cycles - 1)) < bound
    F = np.linalg.norm(r.force_N)
    assert 2300 < F < 2600
    # Hertz of this ball in socket at that load (p0 56 MPa): the EHL peak is just below it
    R = equivalent_radius(GEO.Rc_m - GEO.c_m, GEO.Rc_m)
    hz = hertz_contact(F, R, Bearing(material="mom").reduced_modulus_Pa)
    assert 0.8 < r.pmax_Pa / hz.p0_Pa < 1.0   # measured 0.88 at 64 and 128 (M ~ 14: not yet dry)
    assert r.max_deformation_m > 4 * r.hmin_m       # deep in the elastic regime
    r2 = s.solve(FilmState.of((GEO.c_m + 2.2e-6) * A, omega_radps=OMEGA), warm=True)
    h2 = s.residual_history
    assert r2.cycles <= 8 and (h2[-1] / h2[0]) ** (1 / max(r2.cycles - 1, 1)) < bound


@pytest.mark.parametrize("n", [64, 128])
def test_convergence_factor_per_cycle_holds_with_the_grid(n):
    """CoCrMo on CoCrMo, 0.5 Pa s, 1.5 rad/s, the head 0.5 um inside the rigid clearance
    (about 0.79 kN): with two V-cycles on the finest level's coarse problem (ehl.TOP_VISITS)
    the factor per cycle stays below 0.1 from 64 to 128 (measured 0.046, 0.056; one V-cycle
    with 3 / 2 coarse sweeps: 0.054, 0.19) and the cold solve takes 5 cycles on both grids."""
    s = FilmSolver(GEO, Fluid(mu_Pas=0.5), GridSpec(n, n), SolverOptions(), deformation=half_space())
    r = s.solve(FilmState.of((GEO.c_m - 0.5e-6) * A, omega_radps=OMEGA), warm=False)
    h = s.residual_history
    assert r.residual < 1e-8 and r.cycles <= 6
    assert (h[-1] / h[0]) ** (1 / (r.cycles - 1)) < 0.1
    assert 780 < np.linalg.norm(r.force_N) < 805     # measured 792.4 (64), 792.3 (128)


def test_equilibrium_with_elastic_surfaces_balances_2kN():
    """Steady load balance at 2 kN along the apex, metal on metal: the head sits beyond the
    rigid clearance by about the elastic approach, the film carries the load."""
    s = FilmSolver(GEO, Fluid(mu_Pas=0.5), GridSpec(64, 64), SolverOptions(), deformation=half_space())
    eq = steady_equilibrium(s, 2000.0 * A, OMEGA)
    assert eq.relative_residual < 1e-6
    assert np.linalg.norm(eq.e_m) > GEO.c_m                  # the rigid gap is closed
    assert 0.3e-6 < eq.film.hmin_m < 1.5e-6
    assert eq.film.max_deformation_m > 2 * eq.film.hmin_m


def test_synovial_viscosity_light_load_converges():
    """0.0025 Pa s, the head at the rigid clearance (about 24 N): the coupled V-cycle
    converges (measured 0.053 per cycle at 64) and the film is the deformation itself
    (rigid gap zero at the contact centre: hmin ~ max deformation)."""
    s = FilmSolver(GEO, Fluid(mu_Pas=0.0025), GridSpec(64, 64), SolverOptions(), deformation=half_space())
    r = s.solve(FilmState.of(GEO.c_m * A, omega_radps=OMEGA), warm=False)
    h = s.residual_history
    assert r.residual < 1e-8 and (h[-1] / h[0]) ** (1 / (r.cycles - 1)) < 0.15
    assert 10 < np.linalg.norm(r.force_N) < 50
    assert 0.5 * r.max_deformation_m < r.hmin_m < 1.0 * r.max_deformation_m


@pytest.mark.xfail(strict=True, reason="not done: at 0.0025 Pa s and loads beyond ~30 N (Moes M >> 100) the "
                   "line relaxation of the coupled problem is unstable (Venner's Jacobi distributive "
                   "relaxation is needed there)")
def test_synovial_viscosity_2kN_converges():
    s = FilmSolver(GEO, Fluid(mu_Pas=0.0025), GridSpec(64, 64), SolverOptions(), deformation=half_space())
    r = s.solve(FilmState.of((GEO.c_m + 2e-6) * A, omega_radps=OMEGA), warm=False)
    assert r.residual < 1e-8


def test_upwind_wedge_switch_changes_f0_by_the_first_order_truncation_term():
    """Venner's switch (kernels.ehl_flag_upwind, experimental, off by default): at a
    flagged node the wedge term's w goes over from the face mean to the upstream node.
    For uniform U along phi the change of the native right-hand side is the upwind
    scheme's truncation term, f0 += (Rc/2) U / (2 dphi) (w_{k+1} - 2 w_k + w_{k-1}):
    zero for w linear in phi, 2 c (Rc/2) U / (2 dphi) for w = c k^2 (and no node is
    flagged where the Poiseuille diagonal dominates)."""
    from hipmj.reynolds import kernels as K
    n = 7
    ni = np.array([n]); nj = np.array([n]); noff = np.array([0]); toff = np.array([0])
    sth = np.ones(n); dth = np.array([0.01]); dph = np.array([0.02])
    Rc, U, c = 0.014, 0.03, 1e-9
    ut = np.zeros(n * n); up = np.full(n * n, U); D = np.full(n * n, 1e-14)
    h_th = np.full(n * n, 1e-6); h_ph = np.full(n * n, 1e-6)
    k = np.tile(np.arange(n, dtype=float), n)
    for w, expect in ((3e-8 * k, 0.0), (c * k ** 2, 2 * c * 0.5 * Rc * U / (2 * dph[0]))):
        a = np.zeros(n * n); f0 = np.zeros(n * n); flag = np.zeros(n * n, np.bool_)
        nflag = K.ehl_flag_upwind(0, ni, nj, noff, toff, sth, dth, dph, Rc, ut, up, D, a, a, a, a, 0.3,
                                  w, h_th, h_ph, 0.0, True, flag, f0)
        assert nflag == (n - 2) ** 2
        inner = f0.reshape(n, n)[1:-1, 1:-1]
        assert np.allclose(inner, expect, rtol=1e-12, atol=1e-12 * abs(2 * c * Rc * U / dph[0]))
    big = np.full(n * n, 1.0)     # Poiseuille diagonal >> 0.3 (Rc/2) 2 U / dphi D
    assert K.ehl_flag_upwind(0, ni, nj, noff, toff, sth, dth, dph, Rc, ut, up, D, big, big, big, big, 0.3,
                             w, h_th, h_ph, 0.0, True, flag, f0) == 0
