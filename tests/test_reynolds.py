"""The discretisation itself: manufactured solutions, a direct sparse solve, the
complementarity of the cavitated solution, exact zero-pressure cases, pure squeeze."""
import numpy as np
import pytest
import scipy.sparse.linalg as spl

from conftest import (APEX, BETA, C, MU, RC, FilmState, assemble, force_of, make_solver,
                      mg_solve_custom, n0, observed_orders, sparse_matrix, tilted_apex)

OMEGA = np.array([0.3564, 0.2348, -0.4262])
P0 = 1e6


def _mms_fields(T, P, e):
    """p = P0 sin^2(t) (1 + 0.3 cos t) sin(phi - beta) (> 0 inside, 0 on the rim) and the
    continuous L(p) = d_t(sin t G d_t p) + (1/sin t) d_p(G d_p p), G = h^3/(12 mu), analytically."""
    s, cs = np.sin(T), np.cos(T)
    g, gp, gpp = np.sin(P - BETA), np.cos(P - BETA), -np.sin(P - BETA)
    q, qt, qtt = 1 + 0.3 * cs, -0.3 * s, -0.3 * cs
    A, At, Att = s * s, 2 * s * cs, 2 * (cs * cs - s * s)
    f_, ft, ftt = A * q, At * q + A * qt, Att * q + 2 * At * qt + A * qtt
    p, p_t, p_tt, p_p, p_pp = P0 * f_ * g, P0 * ft * g, P0 * ftt * g, P0 * f_ * gp, P0 * f_ * gpp
    er = np.stack([s * np.cos(P), s * np.sin(P), cs], -1)
    et = np.stack([cs * np.cos(P), cs * np.sin(P), -s], -1)
    ep = np.stack([-s * np.sin(P), s * np.cos(P), 0 * P], -1)
    h, h_t, h_p = C - er @ e, -et @ e, -ep @ e
    G, G_t, G_p = h ** 3 / (12 * MU), h ** 2 * h_t / (4 * MU), h ** 2 * h_p / (4 * MU)
    with np.errstate(divide="ignore", invalid="ignore"):
        L = s * G * p_tt + (cs * G + s * G_t) * p_t + (G_p * p_p + G * p_pp) / s
    L[s == 0] = 0.0
    return p, L


@pytest.mark.parametrize("cav", [False, True])
def test_manufactured_solution_second_order(cav):
    e = 0.5 * C * tilted_apex(30, (1.0, 0.0, 0.5))
    errs = []
    for n in (16, 32, 64, 128):
        s = make_solver(n, cavitation=cav)
        assemble(s, e)  # zero velocity: the coefficients only
        T, P = np.meshgrid(s.grid.theta, s.grid.phi, indexing="ij")
        T[-1, :] = np.pi
        p_ex, L = _mms_fields(T, P, e)
        rim = np.zeros(T.shape, bool)
        rim[0] = rim[-1] = rim[:, 0] = rim[:, -1] = True
        p_ex[rim] = 0.0
        f = -L
        f[rim] = 0.0
        assert p_ex[~rim].min() > 0  # the cavitating solve sees a positive solution
        p, status, cycles = mg_solve_custom(s, f, tol=1e-12, fmg=False)
        assert status == 0
        errs.append(abs(p - p_ex).max() / P0)
    order = observed_orders(errs)
    assert np.all(np.abs(order - 2.0) < 0.2), (errs, order)
    assert errs[-1] < 1e-4


@pytest.fixture(scope="module")
def wedge():
    """Linear (full-Sommerfeld) and cavitated solutions of a wedge case at 64."""
    e = 0.6 * C * tilted_apex(25, (0, 0, 1))
    st = FilmState.of(e, omega_radps=OMEGA)
    lin = make_solver(64, cavitation=False, tol=1e-10)
    rl = lin.solve(st, warm=False).copy()
    A, f = sparse_matrix(lin)
    cav = make_solver(64, tol=1e-10)
    rc = cav.solve(st, warm=False).copy()
    return dict(lin=lin, rl=rl, A=A, f=f, cav=cav, rc=rc)


def test_direct_sparse_solve_matches_multigrid(wedge):
    A, f, rl = wedge["A"], wedge["f"], wedge["rl"]
    pd = spl.spsolve(A.tocsc(), f).reshape(rl.pressure_Pa.shape)
    assert abs(rl.pressure_Pa - pd).max() / abs(pd).max() < 1e-7
    assert np.allclose(force_of(pd, wedge["lin"]), rl.force_N, rtol=1e-7)
    assert pd.min() < -0.1 * pd.max()  # full Sommerfeld: a real suction region


def test_cavitation_is_complementarity(wedge):
    A, f, rc = wedge["A"], wedge["f"], wedge["rc"]
    p = rc.pressure_Pa.ravel()
    res = A @ p - f
    fs = abs(f).max()
    inner = np.zeros(rc.pressure_Pa.shape, bool)
    inner[1:-1, 1:-1] = True
    inner = inner.ravel()
    cavm, pos = inner & (p <= 0), inner & (p > 0)
    assert p.min() >= 0.0
    assert cavm.sum() > 0.2 * inner.sum() and pos.sum() > 0.2 * inner.sum()
    assert res[cavm].min() >= -1e-9 * fs       # A p - f >= 0 where cavitated
    assert abs(res[pos]).max() < 1e-8 * fs     # A p = f where pressurised
    assert abs(p * res).max() < 1e-8 * fs * p.max()
    assert rc.cavitated_fraction == pytest.approx(cavm.sum() / inner.sum())


def test_cavitated_solution_is_not_clipped_sommerfeld(wedge):
    pd = spl.spsolve(wedge["A"].tocsc(), wedge["f"]).reshape(wedge["rc"].pressure_Pa.shape)
    Fclip = force_of(np.maximum(pd, 0.0), wedge["lin"])
    Fc = wedge["rc"].force_N
    assert np.linalg.norm(Fclip - Fc) / np.linalg.norm(Fc) > 0.01  # measured ~14 %
    # and the clipped field violates A p - f = 0 on its pressurised nodes
    pc = np.maximum(pd, 0.0).ravel()
    r = wedge["A"] @ pc - wedge["f"]
    assert abs(r[pc > 0]).max() > 1e-3 * abs(wedge["f"]).max()


@pytest.mark.parametrize("omega", [(0, 0, 2.0), (0.3564, 0.2348, -0.4262), (1.0, 0, 0), (0, 1.0, 0)])
@pytest.mark.parametrize("cav", [True, False])
def test_concentric_head_gives_zero_pressure(omega, cav):
    s = make_solver(32, cavitation=cav)
    r = s.solve(FilmState.of(np.zeros(3), omega_radps=omega), warm=False)
    # scale: the pressure of the same rotation at e = 0.5 c is ~1e5 Pa
    assert abs(r.pressure_Pa).max() <= 1e-12 * 1e5
    assert np.linalg.norm(r.force_N) <= 1e-12


def test_spin_about_line_of_centres_gives_zero_pressure_to_second_order():
    """Omega || e with Goenka-Booker: div(h U) = 0 exactly in the continuum (U runs along
    circles around e, h is constant on them); the discrete divergence is O(dt^2), so the
    pressure relative to a perpendicular spin of the same size falls at second order."""
    d = tilted_apex(30, (1, 0, 0.3))
    perp = np.cross(d, [0, 0, 1.0])
    perp /= np.linalg.norm(perp)
    ratios = []
    for n in (32, 64, 128):
        s = make_solver(n)
        par = abs(s.solve(FilmState.of(0.6 * C * d, omega_radps=2 * d), warm=False).pressure_Pa).max()
        ref = s.solve(FilmState.of(0.6 * C * d, omega_radps=2 * perp), warm=False).pmax_Pa
        ratios.append(par / ref)
    # measured 1.3e-4, 3.3e-5, 8.3e-6
    assert ratios[0] < 3e-4 and ratios[-1] < 2e-5
    assert np.all(observed_orders(ratios) > 1.8)


def _F(eps):
    """F(eps) = [eps/(1-eps) + ln(1-eps)]/eps^2 - 1/2 = sum_m eps^m (m+1)/(m+2)."""
    if eps < 1e-2:
        return sum(eps ** m * (m + 1) / (m + 2) for m in range(1, 12))
    return (eps / (1 - eps) + np.log1p(-eps)) / eps ** 2 - 0.5


def _squeeze(n, eps, edot=1e-3, cav=True):
    s = make_solver(n, squeeze=True, cavitation=cav, tol=1e-10)
    # e grows along the apex (the head approaches the apex): v = +edot a
    r = s.solve(FilmState.of(eps * C * APEX, v_mps=edot * APEX), warm=False)
    W = 6 * np.pi * MU * RC ** 4 * edot / (C ** 3 * eps) * _F(eps)
    return s, r, W


@pytest.mark.parametrize("eps", [0.5, 0.9])
def test_pure_squeeze_load_second_order(eps):
    errs = []
    for n in (32, 64, 128):
        s, r, W = _squeeze(n, eps)
        # the load points along -a (away from the thin film at the apex)
        assert np.linalg.norm(r.force_N + W * APEX) / W < 3e-3
        assert r.cavitated_fraction == 0.0
        errs.append(abs(-r.force_N @ APEX - W) / W)
    assert errs[-1] < 2e-4
    assert np.all(np.abs(observed_orders(errs) - 2) < 0.2)


def test_pure_squeeze_pressure_field():
    eps, edot = 0.9, 1e-3
    s, r, W = _squeeze(128, eps, edot)
    T, P = np.meshgrid(s.grid.theta, s.grid.phi, indexing="ij")
    cosg = np.clip(np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1) @ APEX, 0, 1)
    h = C - eps * C * cosg
    p = 3 * MU * RC ** 2 * edot / (eps * C) * (1 / h ** 2 - 1 / C ** 2)
    assert abs(r.pressure_Pa - p).max() / p.max() < 0.01  # measured 7e-4
    assert r.pmax_Pa == pytest.approx(p.max(), rel=0.01)


def test_pure_squeeze_small_eccentricity_limit():
    s, r, W = _squeeze(64, 1e-3)
    W0 = 4 * np.pi * MU * RC ** 4 * 1e-3 / C ** 3
    assert W == pytest.approx(W0, rel=1.2e-3)  # series: W/W0 = 1 + 9 eps/8 + ...
    assert -r.force_N @ APEX == pytest.approx(W, rel=1e-3)


def test_squeeze_sign_receding_head_cavitates():
    # receding (e shrinking): tension everywhere, cavitation wipes the film out
    s = make_solver(32, squeeze=True)
    r = s.solve(FilmState.of(0.5 * C * APEX, v_mps=-1e-3 * APEX), warm=False)
    assert r.pmax_Pa == 0.0 and r.cavitated_fraction == 1.0
