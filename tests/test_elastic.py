"""The deformation operators (hipmj.elastic) against closed forms, symmetry and direct sums."""
import numpy as np
import pytest

from hipmj.config import Bearing, ConfigError
from hipmj.elastic import DEFORMATION_MODELS, get_deformation_model, kernels
from hipmj.grid import CupGrid
from hipmj.elastic.operators import DENSE_MAX_NODES

RC = 0.014


def _rim_zero(p):
    p[0, :] = p[-1, :] = 0.0
    p[:, 0] = p[:, -1] = 0.0
    return p


def test_registry_names():
    assert set(DEFORMATION_MODELS) >= {"none", "half-space", "constrained-column"}
    with pytest.raises(ConfigError):
        get_deformation_model("fe-kernel")


def _exact(g):
    """The half-space operator of CoCrMo on CoCrMo with the kernel stored in float64 (the
    exact operator; the default float32 storage is tested against it below)."""
    from hipmj.elastic import HalfSpaceOperator
    return HalfSpaceOperator(g, RC, Bearing(material="mom").reduced_modulus_Pa, kernel_dtype=np.float64)


def _check_direct_sum(op, g, level, rng):
    """op.apply of a random rim-zero pressure on `level` == the direct sum of the influence
    coefficients, to 1e-12 relative; returns (ni, nj, w workspace)."""
    ni, nj = int(g.ni[level]), int(g.nj[level])
    p = _rim_zero(rng.random((ni, nj)) * 1e7)
    w = np.empty(ni * nj)
    op.apply(level, p.ravel(), w)
    wd = np.empty((ni, nj))
    kernels.direct_apply(op.coefficients(level), op.scale, p, wd)
    assert np.abs(w - wd.ravel()).max() <= 1e-12 * np.abs(wd).max()
    return ni, nj, w


def test_dense_small_levels_equal_direct_sum():
    """The levels of at most DENSE_MAX_NODES nodes (applied as a dense matrix built from the
    transform path) and the levels above it (the transform) both == dense direct summation
    of the influence coefficients, to 1e-12 relative, on the 32 x 32 grid (33 x 33 nodes, 4 levels)."""
    g = CupGrid.full_depth(32, 32)
    op = _exact(g)
    sizes = [op.size(l) for l in range(op.levels)]
    assert min(sizes) <= DENSE_MAX_NODES < max(sizes)     # both paths are checked
    rng = np.random.default_rng(3)
    for level in range(op.levels):
        _check_direct_sum(op, g, level, rng)


@pytest.mark.parametrize("backend", ["numba", "numpy-blas"])
@pytest.mark.parametrize("n_theta", [16, 17])
def test_fft_apply_equals_direct_sum_every_level(backend, n_theta):
    """FFT along phi + sum over theta (by the even and odd parts in theta: an odd and an even
    number of theta nodes) == dense direct summation, to 1e-12 relative (the small levels,
    at most DENSE_MAX_NODES nodes, by their dense matrix: test_dense_small_levels_equal_direct_sum)."""
    g = CupGrid.full_depth(n_theta, 24)
    op = _exact(g)
    op.backend = backend
    rng = np.random.default_rng(1)
    for level in range(op.levels):
        ni, nj, w = _check_direct_sum(op, g, level, rng)
        # the diagonal is the self-influence of each node
        k = (ni // 2) * nj + nj // 2
        e = np.zeros(ni * nj)
        e[k] = 1.0
        op.apply(level, e, w)
        assert w[k] == pytest.approx(op.diagonal(level)[k], rel=1e-12)
        assert w[k - 1] == pytest.approx(op.coupling(level)[k], rel=1e-12)
        assert w[k + 1] == pytest.approx(op.coupling(level)[k], rel=1e-12)
        assert 0.0 < op.coupling(level)[k] < op.diagonal(level)[k]


def test_banded_high_frequencies_keep_the_operator_to_its_tolerance():
    """At 128 x 128 the phi frequencies from f0 on are applied by their band in theta
    (operators.BAND_TOL): fewer than half the kernel entries are kept, and the deformation of
    a random and of a Hertz-like pressure differs from the exact operator's (band_tol = 0,
    every entry) by less than BAND_TOL of its largest value. The 64 x 64 operator keeps every
    entry (its results are those of the exact operator)."""
    from hipmj.elastic.operators import BAND_TOL
    g = CupGrid(128, 128, math.pi / 4, 1)
    banded = HalfSpaceOperator(g, RC, E_STAR, kernel_dtype=np.float64)
    exact = HalfSpaceOperator(g, RC, E_STAR, band_tol=0.0, kernel_dtype=np.float64)
    assert exact.band_fraction() == 1.0
    assert 0.3 < banded.band_fraction() < 0.5
    assert HalfSpaceOperator(CupGrid(64, 64, math.pi / 4, 1), RC, E_STAR).band_fraction() == 1.0
    rng = np.random.default_rng(5)
    th = np.linspace(0.0, 1.0, g.shape[0])[:, None]
    ph = np.linspace(0.0, 1.0, g.shape[1])[None, :]
    r2 = ((th - 0.45) ** 2 + (ph - 0.55) ** 2) / 0.04
    hertz = 5e7 * np.sqrt(np.clip(1.0 - r2, 0.0, None))
    for p in (_rim_zero(rng.random(g.shape) * 1e7), hertz):
        w0, w1 = np.empty(p.size), np.empty(p.size)
        exact.apply(0, p.ravel(), w0)
        banded.apply(0, p.ravel(), w1)
        assert np.abs(w1 - w0).max() < BAND_TOL * np.abs(w0).max()


@pytest.mark.parametrize("n", [32, 128])
def test_float32_kernel_storage_moves_w_by_less_than_its_bound(n):
    """The default storage of the transformed kernel (operators.KERNEL_DTYPE, float32) against
    float64 on every level (the transform and the dense small levels, built from it): a
    random and a Hertz-like pressure, |w32 - w64| < KERNEL_F32_ERROR max |w64| (measured
    <= 8.7e-9), and the kernel's memory halved."""
    from hipmj.elastic.operators import KERNEL_DTYPE, KERNEL_F32_ERROR
    assert np.dtype(KERNEL_DTYPE) == np.float32
    g = CupGrid(n, n, math.pi / 4, 1)
    op32 = get_deformation_model("half-space").build(g, RC, Bearing(material="mom"))
    op64 = _exact(g)
    assert op32.memory_bytes() < 0.51 * op64.memory_bytes()
    rng = np.random.default_rng(7)
    for level in range(op64.levels):
        ni, nj = int(g.ni[level]), int(g.nj[level])
        th = np.linspace(0.0, 1.0, ni)[:, None]
        ph = np.linspace(0.0, 1.0, nj)[None, :]
        hertz = 5e7 * np.sqrt(np.clip(1.0 - ((th - 0.45) ** 2 + (ph - 0.55) ** 2) / 0.04, 0.0, None))
        for p in (_rim_zero(rng.random((ni, nj)) * 1e7), hertz):
            w32, w64 = np.empty(ni * nj), np.empty(ni * nj)
            op32.apply(level, p.ravel(), w32)
            op64.apply(level, p.ravel(), w64)
            err = np.abs(w32 - w64).max() / np.abs(w64).max()
            assert 0.0 < err < KERNEL_F32_ERROR      # rounded (not the same), within the bound


def test_rigid_and_column():
    g = CupGrid.full_depth(16, 16)
    p = np.linspace(0.0, 5e6, 17 * 17)
    w = np.full_like(p, 7.0)
    rig = get_deformation_model("none").build(g, RC, Bearing())
    assert rig.is_rigid and rig.levels == g.levels
    rig.apply(0, p, w)
    assert not w.any()
    b = Bearing(material="mop")
    col = get_deformation_model("constrained-column").build(g, RC, b)
    col.apply(0, p, w)
    # (1 + nu)(1 - 2 nu) / ((1 - nu) E) t with E 1 GPa, nu 0.4, t 8 mm: 1.4 * 0.2 / 0.6 * 8e-12
    C = 1.4 * 0.2 / 0.6 * 8e-3 / 1e9
    assert np.allclose(w, C * p, rtol=1e-14, atol=0)
    assert col.diagonal(1)[3] == pytest.approx(C, rel=1e-14)


# ---------------------------------------------------------------- closed forms on the cup
import math  # noqa: E402

from scipy.integrate import quad  # noqa: E402

from hipmj.elastic import HalfSpaceOperator  # noqa: E402
from hipmj.grid import cup_apex  # noqa: E402

E_STAR = 126e9            # Pa (CoCrMo on CoCrMo: 126.4 GPa)
P_PA = 10e6
BETA = math.pi / 4
APEX = cup_apex(BETA)
ALPHA = 6 * math.pi / 64  # cap half-angle: 6, 12, 24 cells at 64, 128, 256 (a = 0.29 Rc)
A_CHORD = 2 * math.sin(ALPHA / 2)   # chord radius of the cap on the unit sphere
_OPS = {}


def _op(n):
    if n not in _OPS:
        _OPS[n] = HalfSpaceOperator(CupGrid(n, n, BETA, 1), RC, E_STAR)
    return _OPS[n]


def _meridian_point(arc):
    """Unit vector at geodesic `arc` from the apex along the meridian phi = beta + 90 deg."""
    return np.array([math.cos(arc) * APEX[0], math.cos(arc) * APEX[1], math.sin(arc)])


def sphere_reference(nf, nc, alpha, pressure):
    """int p / chord dA over the cap of half-angle alpha about nc, at the field point nf (unit
    sphere: multiply by Rc). Chord-polar coordinates (rho, chi) about nf have dA = rho drho dchi
    exactly on a sphere (Archimedes), so the integrand p drho dchi is regular; pressure(cos
    of the arc from nc)."""
    t1 = np.cross(nf, [0.0, 0.0, 1.0]) if abs(nf[2]) < 0.9 else np.cross(nf, [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(nf, t1)
    A, ca = float(nf @ nc), math.cos(alpha)

    def along(chi):
        B = float((math.cos(chi) * t1 + math.sin(chi) * t2) @ nc)
        R0 = math.hypot(A, B)
        if R0 < ca:
            return 0.0
        psi_b = math.atan2(B, A) + math.acos(min(1.0, ca / R0))   # arc to the cap boundary
        if psi_b <= 0.0:
            return 0.0
        f = lambda psi: pressure(math.cos(psi) * A + math.sin(psi) * B) * math.cos(psi / 2)  # drho = cos(psi/2) dpsi
        return quad(f, 0.0, psi_b, epsabs=0, epsrel=1e-12, limit=200)[0]

    return quad(along, 0.0, 2 * math.pi, epsabs=0, epsrel=1e-11, limit=400)[0]


def _cos_arc(g, centre, sub=1):
    """cos of the arc from `centre` at the nodes (sub = 1) or at sub x sub points per cell."""
    s = (np.arange(sub) + 0.5) / sub - 0.5 if sub > 1 else np.zeros(1)
    th = ((np.arange(g.ni[0])[:, None] + s) * g.dtheta[0]).ravel()
    ph = (BETA + (np.arange(g.nj[0])[:, None] + s) * g.dphi[0]).ravel()
    return (np.outer(np.sin(th), np.cos(ph)) * centre[0] + np.outer(np.sin(th), np.sin(ph)) * centre[1]
            + np.outer(np.cos(th), np.ones_like(ph)) * centre[2]), th


def _uniform_cap(g, centre, alpha, sub=16):
    """Uniform pressure on the cap, cell-averaged (area fraction of each cell inside)."""
    c, th = _cos_arc(g, centre, sub)
    wt = np.sin(np.abs(th))[:, None] * np.ones(c.shape[1])[None, :]
    n1, n2 = int(g.ni[0]), int(g.nj[0])
    inside = ((c > math.cos(alpha)) * wt).reshape(n1, sub, n2, sub).sum((1, 3))
    area = wt.reshape(n1, sub, n2, sub).sum((1, 3))
    return P_PA * np.divide(inside, area, out=np.zeros_like(inside), where=area > 0)


def _apply(n, p):
    w = np.empty(p.size)
    _op(n).apply(0, np.ascontiguousarray(p).ravel(), w)
    return w.reshape(p.shape)


def _order(errors):
    return math.log2(abs(errors[0]) / abs(errors[-1])) / (len(errors) - 1)


def test_sphere_reference_reproduces_johnson():
    """The reference integral itself: centre of a uniform cap 2 p a / E* exactly (a = chord
    radius; Johnson eq. 3.33 with E*, i.e. 2 (1 - nu^2) p a / E per body), edge 4 p a / (pi E*)
    within the curvature term O((a / Rc)^2), Hertz centre pi p0 a / (2 E*) exactly."""
    one = lambda c: 1.0
    w0 = sphere_reference(APEX, APEX, ALPHA, one) / (math.pi * E_STAR) * P_PA * RC
    assert w0 == pytest.approx(2 * P_PA * A_CHORD * RC / E_STAR, rel=1e-10)
    # two equal CoCrMo bodies: each deflects 2 (1 - nu^2) p a / E = half the total
    assert w0 / 2 == pytest.approx(2 * (1 - 0.3 ** 2) * P_PA * A_CHORD * RC / 230e9, rel=0.003)
    we = sphere_reference(_meridian_point(ALPHA), APEX, ALPHA, one) / (math.pi * E_STAR) * P_PA * RC
    flat = 4 * P_PA * A_CHORD * RC / (math.pi * E_STAR)
    assert abs(we / flat - 1) < 0.5 * A_CHORD ** 2 and we / flat - 1 == pytest.approx(0.0036, abs=3e-4)
    hz = lambda c: math.sqrt(max(0.0, 1 - (2 - 2 * c) / A_CHORD ** 2))
    wh = sphere_reference(APEX, APEX, ALPHA, hz) / (math.pi * E_STAR)
    assert wh == pytest.approx(math.pi * A_CHORD / (2 * E_STAR), rel=1e-10)


def test_uniform_circle_centre_and_edge_converge_second_order():
    """Uniform p on a cap of chord radius a = 0.29 Rc at the cup apex (cell-averaged): centre
    deflection against 2 p a / E*, edge against the sphere reference (4 p a / (pi E*) within
    0.4 %). Measured errors 64/128/256: centre 2.3e-3, 6.8e-4, 1.5e-4; edge 1.5e-3, 5.2e-4,
    6.6e-5: order about 2."""
    we_ref = sphere_reference(_meridian_point(ALPHA), APEX, ALPHA, lambda c: 1.0) / (math.pi * E_STAR) * P_PA * RC
    ec, ee = [], []
    for n in (64, 128, 256):
        g = _op(n).grid
        w = _apply(n, _uniform_cap(g, APEX, ALPHA))
        i0, m = n // 2, n // 64
        ec.append(w[i0, i0] / (2 * P_PA * A_CHORD * RC / E_STAR) - 1)
        ee.append(w[i0 - 6 * m, i0] / we_ref - 1)
    assert abs(ec[-1]) < 3e-4 and abs(ee[-1]) < 1.5e-4, (ec, ee)
    assert _order(ec) > 1.8 and _order(ee) > 1.8, (ec, ee)


def test_hertz_pressure_gives_parabolic_displacement():
    """p = p0 sqrt(1 - r^2/a^2) (r chord from the apex) at the nodes: w against the sphere
    reference at r = 0, 2/64 pi, 4/64 pi rad of arc (the reference is Johnson's
    w = pi p0 (2 a^2 - r^2) / (4 a E*) within 0.06 % and 0.21 %: the curvature term); the
    profile's drop w(0) - w(r) against the parabola pi p0 r^2 / (4 a E*). Measured errors of w
    at 64/128/256: 5.8e-3, 3.0e-3, 7.2e-4 at the centre (order 1.5: the sqrt edge)."""
    hz = lambda c: math.sqrt(max(0.0, 1 - (2 - 2 * c) / A_CHORD ** 2))
    arcs = (0, 2, 4)
    ref = [sphere_reference(_meridian_point(k * math.pi / 64), APEX, ALPHA, hz) * RC / (math.pi * E_STAR)
           for k in arcs]
    r = [2 * math.sin(k * math.pi / 128) for k in arcs]
    johnson = [math.pi * (2 * A_CHORD ** 2 - x * x) / (4 * A_CHORD * E_STAR) * RC for x in r]
    assert abs(ref[1] / johnson[1] - 1) < 1e-3 and abs(ref[2] / johnson[2] - 1) < 3e-3
    errs = []
    for n in (64, 128, 256):
        c, _ = _cos_arc(_op(n).grid, APEX)
        w = _apply(n, P_PA * np.sqrt(np.clip(1 - (2 - 2 * c) / A_CHORD ** 2, 0.0, None))) / P_PA
        i0, m = n // 2, n // 64
        errs.append([w[i0 - k * m, i0] / rf - 1 for k, rf in zip(arcs, ref)])
    errs = np.array(errs)
    assert np.abs(errs[-1]).max() < 1.5e-3, errs
    assert all(_order(errs[:, k]) > 1.4 for k in range(3)), errs
    drop = (w[i0, i0] - w[i0 - 4 * m, i0]) * E_STAR / RC
    assert drop == pytest.approx(math.pi * r[2] ** 2 / (4 * A_CHORD), rel=0.01)


def test_deflection_depends_on_distances_only():
    """Symmetries of the cup kernel: (1) a pattern shifted along phi by whole cells gives the
    shifted deflection exactly (to rounding), no edge effect (zero-padded, not periodic);
    (2) mirrored in theta about the equator, mirrored deflection; (3) the same cap centred at
    theta = 67.5 deg instead of the apex (another row of the kernel) gives the same centre
    deflection 2 p a / E* within the discretisation error."""
    n = 64
    g = _op(n).grid
    p = _uniform_cap(g, APEX, ALPHA / 2)
    w = _apply(n, p)
    s = 9
    ps = np.zeros_like(p)
    ps[:, s:] = p[:, :-s]
    ws = _apply(n, ps)
    assert np.abs(ws[:, s:] - w[:, :-s]).max() < 1e-12 * np.abs(w).max()
    wm = _apply(n, p[::-1].copy())
    assert np.abs(wm - w[::-1]).max() < 1e-12 * np.abs(w).max()
    n = 128
    off = np.array([math.cos(math.radians(22.5)) * APEX[0], math.cos(math.radians(22.5)) * APEX[1],
                    math.sin(math.radians(22.5))])       # theta = 67.5 deg on the apex meridian
    w2 = _apply(n, _uniform_cap(_op(n).grid, off, ALPHA))
    exact = 2 * P_PA * A_CHORD * RC / E_STAR
    assert w2[n // 2 - 16, n // 2] / exact - 1 == pytest.approx(0.0, abs=1e-3)


def test_reciprocity_weighted_by_cell_areas():
    """Betti: for the continuous operator int p1 w2 dA = int p2 w1 dA. Discretely
    A_i K_ij = A_j K_ji holds up to the rectangles' anisotropy, O((cell / distance)^2):
    measured <= 1.0e-3 relative for pairs 8 or more cells apart at 64 (1 % next to each
    other); the area-weighted Betti sums for two smooth patterns agree to 1.5e-5 (32) and
    3.8e-6 (64): second order."""
    out = []
    for n in (32, 64):
        op = HalfSpaceOperator(CupGrid(n, n, BETA, 1), RC, E_STAR)
        th = op.grid.theta
        T, P = np.meshgrid(th, op.grid.phi - BETA, indexing="ij")
        p1 = np.sin(T) ** 2 * np.sin(P) ** 2 * np.exp(np.cos(T))
        p2 = np.sin(T) ** 3 * np.sin(P) * (1 + np.cos(2 * P))
        w1, w2 = np.empty(p1.size), np.empty(p1.size)
        op.apply(0, p1.ravel(), w1)
        op.apply(0, p2.ravel(), w2)
        area = np.repeat(np.sin(th), n + 1)
        out.append(abs((area * p1.ravel() * w2).sum() / (area * p2.ravel() * w1).sum() - 1))
    assert out[0] < 3e-5 and out[1] < 8e-6 and out[0] / out[1] > 3.0, out
    K = op.coefficients(0)
    st, ct = np.sin(th), np.cos(th)
    M1 = st[:, None, None] * K
    i, k, d = np.meshgrid(np.arange(n + 1), np.arange(n + 1), np.arange(n + 1), indexing="ij")
    chord_cells = np.sqrt(np.maximum(0, 2 - 2 * (st[i] * st[k] * np.cos(d * math.pi / n) + ct[i] * ct[k]))) * n / math.pi
    far = (chord_cells >= 8) & (st[i] > 0.3) & (st[k] > 0.3)
    rel = np.abs(M1 - M1.transpose(1, 0, 2))[far] / M1[far]
    assert rel.max() < 1.5e-3, rel.max()


# ---------------------------------------------------------------- closed-form helpers
from hipmj.elastic import formulas  # noqa: E402

R1, R2 = 0.014 - 30e-6, 0.014


def test_hertz_and_moes_numbers_of_the_issue():
    """Issue 12 / physics notes, by hand: R = 6.52 m; CoCrMo E* = 126.4 GPa at 2 kN:
    a = 4.3 mm (17 deg of arc), p0 = 53 MPa, approach a^2/R = 2.8 um; 500 N: 2.7 mm, 33 MPa;
    M = 14 at 0.5 Pa s and 1.5 rad/s, 200^0.75 times that (745) at 0.0025 Pa s."""
    R = formulas.equivalent_radius(R1, R2)
    assert R == pytest.approx(6.5193, rel=1e-4)
    Es = 1.0 / (2 * (1 - 0.3 ** 2) / 230e9)
    h = formulas.hertz_contact(2000.0, R, Es)
    assert h.a_m == pytest.approx(4.26e-3, rel=2e-3) and h.p0_Pa == pytest.approx(52.6e6, rel=3e-3)
    assert math.degrees(h.a_m / R1) == pytest.approx(17.5, abs=0.1) and h.approach_m == pytest.approx(2.78e-6, rel=5e-3)
    h5 = formulas.hertz_contact(500.0, R, Es)
    assert h5.a_m == pytest.approx(2.7e-3, rel=0.01) and h5.p0_Pa == pytest.approx(33e6, rel=0.01)
    u = formulas.entraining_speed(1.5, R1)
    assert u == pytest.approx(0.0104775, rel=1e-12)
    m = formulas.moes_parameters(2000.0, R, Es, 0.5, u)
    assert m.M == pytest.approx(13.9, rel=0.01) and m.L == 0.0
    m2 = formulas.moes_parameters(2000.0, R, Es, 0.0025, u)
    assert m2.M / m.M == pytest.approx(200 ** 0.75, rel=1e-12) and m2.M == pytest.approx(745, rel=0.01)
    # L = alpha E' U^(1/4): with alpha = 1e-8 /Pa, E' = 252.7 GPa, U = 3.18e-15: 0.60
    assert formulas.moes_parameters(2000.0, R, Es, 0.5, u, 1e-8).L == pytest.approx(0.601, rel=3e-3)


def test_film_formulas():
    """Jin-Dowson-Fisher is Hamrock-Dowson's isoviscous-elastic hmin at ellipticity 1
    (7.43 (1 - 0.85 e^-0.31) = 2.798); by hand for mom, 2 kN, 0.5 Pa s, 1.5 rad/s:
    U = 3.18e-15, Wbar = 1.862e-10, hmin = 2.8 R U^0.65 Wbar^-0.21 = 0.76 um; central film
    3.34 R U^0.64 Wbar^-0.22 = 1.58 um."""
    R = formulas.equivalent_radius(R1, R2)
    Es = 1.0 / (2 * (1 - 0.3 ** 2) / 230e9)
    u = formulas.entraining_speed(1.5, R1)
    h = formulas.jin_hmin(2000.0, R, Es, 0.5, u)
    assert h == pytest.approx(0.76e-6, rel=0.01)
    hm, hc = formulas.hamrock_dowson_ie(2000.0, R, Es, 0.5, u)
    assert hm / h == pytest.approx(7.43 * (1 - 0.85 * math.exp(-0.31)) / 2.8, rel=1e-12)
    assert abs(hm / h - 1) < 1e-3
    assert hc == pytest.approx(1.58e-6, rel=0.01)
    # scaling: hmin ~ eta^0.65, W^-0.21
    assert formulas.jin_hmin(2000.0, R, Es, 0.005, u) / h == pytest.approx(0.01 ** 0.65, rel=1e-12)
    assert formulas.jin_hmin(500.0, R, Es, 0.5, u) / h == pytest.approx(0.25 ** -0.21, rel=1e-12)


def test_contact_radius_of_a_hertz_field():
    """The area-equivalent chord radius of p > 1 % pmax recovers a of a Hertz field on the
    cup (a = 0.29 Rc) within the cell size: 1.2 % at 64, 0.3 % at 256; so does the
    second-moment radius sqrt(5/2 <r^2>_p) (chord r: exact for Hertz on the sphere, where
    dA = r dr dchi)."""
    errs = []
    for n in (64, 256):
        g = CupGrid(n, n, BETA, 1)
        c, _ = _cos_arc(g, APEX)
        p = P_PA * np.sqrt(np.clip(1 - (2 - 2 * c) / A_CHORD ** 2, 0.0, None))
        a = formulas.contact_radius(p, np.sin(g.theta), RC, g.dtheta[0], g.dphi[0])
        errs.append(a / (A_CHORD * RC) - 1)
        am = formulas.moment_radius(p, g.theta, g.phi, APEX, RC)
        assert am / (A_CHORD * RC) - 1 == pytest.approx(0.0, abs=0.01 if n == 64 else 0.002)
    assert abs(errs[0]) < 0.02 and abs(errs[1]) < 0.005, errs


# ---------------------------------------------------------------- CLI outputs
def test_film_cli_reports_the_elastic_keys(capsys):
    """`hipmj film --json` with --set: hmin and pmax those of the solver, central film
    c - e.n_c on the load line (rigid), Moes M from the carried load with u = |Omega x n_c| R1/2;
    an elastic material goes through the EHL solver: the deformation is reported and the
    film is the rigid gap plus it (central film > the rigid one)."""
    import json

    from hipmj.cli import main
    from hipmj.config import load_config
    from hipmj.film import FilmSolver, FilmState
    argv = ["film", "--n", "32", "--json", "--e", "0,27,0", "--omega", "0,0,2", "--set", 'bearing.material="mom"',
            "--set", "bearing.deformation=none", "--set", "fluid.mu_Pas=0.0025"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    cfg = load_config(None, "default", ("grid.n_theta=32", "grid.n_phi=32", "fluid.mu_Pas=0.0025"))
    r = FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver).solve(FilmState.of([0, 27e-6, 0], [0, 0, 0], [0, 0, 2]))
    assert out["hmin_um"] == r.hmin_m * 1e6 and out["pmax_MPa"] == r.pmax_Pa / 1e6
    F = np.array(out["force_N"])
    n_c = -F / np.linalg.norm(F)
    assert out["central_film_um"] == pytest.approx(30.0 - 27.0 * n_c[1], rel=1e-12)
    R1 = 0.014 - 30e-6
    u = 0.5 * np.linalg.norm(np.cross([0, 0, 2.0], n_c)) * R1
    m = formulas.moes_parameters(np.linalg.norm(F), formulas.equivalent_radius(R1, 0.014), 230e9 / 1.82, 0.0025, u)
    assert out["moes_M"] == pytest.approx(m.M, rel=1e-9) and out["moes_L"] == 0.0
    assert out["max_deformation_um"] == 0.0 and 0.0 < out["contact_radius_mm"] < 14.0 * np.pi / 2
    assert out["film_method"] == "multigrid"
    argv_el = ["film", "--n", "32", "--json", "--e", "0,27,0", "--omega", "0,0,2", "--set", 'bearing.material="mom"']
    assert main(argv_el) == 0
    el = json.loads(capsys.readouterr().out)
    assert el["deformation_model"] == "half-space" and el["max_deformation_um"] > 0.0
    assert el["central_film_um"] > 30.0 - 27.0 * n_c[1]
    assert el["film_method"] == "fas"   # FAS converges here (the continuation only where it fails)


def test_piezoviscosity_laws_and_config():
    """Barus mu0 exp(alpha p); Roelands with the same low-pressure slope d ln mu/dp = alpha
    and milder growth at high pressure; off by default; alpha with 'none' is an error."""
    from hipmj.config import Fluid, load_config
    from hipmj.viscosity import viscosity
    assert load_config().fluid.piezoviscosity == "none" and load_config().fluid.alpha_per_Pa == 0.0
    mu0, alpha = 0.5, 2e-8
    assert viscosity("barus", 50e6, mu0, alpha) == pytest.approx(0.5 * math.exp(1.0), rel=1e-14)
    dp = 1.0
    slope = math.log(viscosity("roelands", dp, mu0, alpha) / mu0) / dp
    assert slope == pytest.approx(alpha, rel=1e-6)
    assert viscosity("roelands", 1e9, mu0, alpha) < viscosity("barus", 1e9, mu0, alpha)
    assert viscosity("none", np.array([0.0, 1e9]), mu0, 0.0).tolist() == [0.5, 0.5]
    Fluid(0.0025, "barus", 1e-8)
    for kw, field in ((dict(piezoviscosity="barus"), "fluid.alpha_per_Pa"),
                      (dict(alpha_per_Pa=1e-8), "fluid.alpha_per_Pa"),
                      (dict(piezoviscosity="barus", alpha_per_Pa=1e-5), "fluid.alpha_per_Pa"),
                      (dict(piezoviscosity="doolittle", alpha_per_Pa=1e-8), "fluid.piezoviscosity"),
                      (dict(mu_Pas=5e-5, piezoviscosity="roelands", alpha_per_Pa=1e-8), "fluid.mu_Pas")):
        with pytest.raises(ConfigError) as ei:
            Fluid(**kw)
        assert ei.value.field == field


# ---------------------------------------------------------------- dry contact (Hertz limit)
def test_dry_contact_paraboloid_is_hertz_and_the_sphere_is_hertz_with_the_approach():
    """mom at 2 kN along the apex, 128 x 128 (cell 0.34 mm). On Hertz's own problem
    (paraboloid gap r^2/2R, load sum A p) the half-space kernel gives Hertz: p0 52.6 MPa,
    a 4.26 mm, approach 2.79 um (measured +0.5 %, +0.8 %, +0.1 %). The ball in socket's exact
    gap is c - (c + delta) cos psi = (c + delta) r^2 / (2 Rc^2) - delta in the chord r: Hertz
    with R' = Rc^2 / (c + delta) (the approach enlarges the clearance), the load carried along
    n being sum A cos(psi) p: p0 = 56.4 MPa (+7 % on the plain Hertz value) is that Hertz value
    within 1 %, a within half a cell."""
    Es = 230e9 / 1.82
    R = formulas.equivalent_radius(R1, R2)
    hz = formulas.hertz_contact(2000.0, R, Es)
    from hipmj.elastic.contact import dry_contact
    n = 128
    cell = RC * math.pi / n
    g = CupGrid(n, n, BETA, 1)
    par = dry_contact(g, RC, 30e-6, Es, 2000.0, APEX, gap="paraboloid")
    assert par.pmax_Pa / hz.p0_Pa - 1 == pytest.approx(0.0, abs=0.01)
    assert abs(par.contact_radius_m - hz.a_m) < 0.5 * cell
    assert par.approach_m / hz.approach_m - 1 == pytest.approx(0.0, abs=0.005)
    sph = dry_contact(g, RC, 30e-6, Es, 2000.0, APEX)
    assert sph.pmax_Pa / hz.p0_Pa - 1 == pytest.approx(0.073, abs=0.01)
    c_psi, _ = _cos_arc(g, APEX)
    area = np.sin(g.theta)[:, None] * np.ones(n + 1)
    mean_cos = (area * c_psi * sph.pressure_Pa).sum() / (area * sph.pressure_Pa).sum()
    assert 0.97 < mean_cos < 0.99
    hz2 = formulas.hertz_contact(2000.0 / mean_cos, RC ** 2 / (30e-6 + sph.approach_m), Es)
    assert sph.pmax_Pa / hz2.p0_Pa - 1 == pytest.approx(0.0, abs=0.01)
    assert abs(sph.contact_radius_m - hz2.a_m) < 0.5 * cell
