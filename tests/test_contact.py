"""The optional asperity-contact model: off above the roughness, the documented law below,
and a run of the paper's set-up that continues past the film rupture."""
import math

import numpy as np

from hipmj.config import Contact, load_config
from hipmj.film import FilmSolver, FilmState
from hipmj.config import GridSpec
from hipmj.grid import cup_apex, unit_radial
from hipmj.simulate import simulate

A = cup_apex(math.pi / 4)
C = 30e-6


def test_no_contact_force_above_the_roughness():
    st = FilmState.of(0.9 * C * A, (0, 0, 0), (0.0, 0.0, 2.0))
    off = FilmSolver(grid=GridSpec(32, 32)).solve(st, warm=False)
    on = FilmSolver(grid=GridSpec(32, 32), contact=Contact(model="asperity")).solve(st, warm=False)
    assert np.all(on.contact_force_N == 0.0) and np.all(on.contact_friction_N == 0.0)
    np.testing.assert_array_equal(on.force_N, off.force_N)


def test_contact_law_and_friction_direction():
    """Below sigma: F_c = -Rc^2 sum p_c e_r sin(t) w with p_c = K ((sigma - h)/sigma)^n, and the
    Coulomb friction mu |F_c| opposes the sliding surface (rotation about z)."""
    ct = Contact(model="asperity", sigma_m=20e-9, stiffness_Pa=100e6, exponent=1.5, friction=0.1)
    s = FilmSolver(grid=GridSpec(64, 64), contact=ct)
    e = (C + 30e-9) * A          # 30 nm beyond the rigid wall: a contact patch
    r = s.solve(FilmState.of(e, (0, 0, 0), (0.0, 0.0, 2.0)), warm=False)
    g = s.grid
    T, P = np.meshgrid(g.theta, g.phi, indexing="ij")
    er = unit_radial(T, P)
    h = C - er @ e
    w = np.ones(g.shape)
    w[0, :] *= 0.5
    w[-1, :] *= 0.5
    w[:, 0] *= 0.5
    w[:, -1] *= 0.5
    w *= g.dtheta[0] * g.dphi[0] * 0.014 ** 2 * np.sin(T)
    pc = np.where(h < ct.sigma_m, ct.stiffness_Pa * np.clip((ct.sigma_m - h) / ct.sigma_m, 0, None) ** 1.5, 0.0)
    Fc = -np.einsum("ij,ijk->k", w * pc, er)
    np.testing.assert_allclose(r.contact_force_N, Fc, rtol=1e-12)
    assert float(Fc @ A) < 0.0                       # pushes the head out of the cup
    # friction: magnitude mu * sum(p_c w) (the patch slides), direction against omega x r
    assert np.isclose(np.linalg.norm(r.contact_friction_N), 0.1 * np.sum(w * pc), rtol=0.05)
    slide = np.cross([0.0, 0.0, 2.0], A)              # surface velocity at the apex
    assert float(r.contact_friction_N @ slide) < 0.0
    assert 0.0 < r.contact_fraction < 0.05


def test_paper_setup_continues_past_rupture_with_contact():
    """Without contact the paper's set-up ruptures at 0.3 ms; with the asperity model the run
    carries on (the head meets the asperities and is pushed back), finite throughout."""
    cfg = load_config(preset="paper", overrides=("grid.n_theta=32", "grid.n_phi=32", "contact.model='asperity'"))
    out = simulate(cfg, t_end_s=0.001)
    assert out.status == "completed", out.message
    r = out.records
    assert np.all(np.isfinite(r["e_m"])) and np.all(np.isfinite(r["contact_N"]))
    touched = np.linalg.norm(r["contact_N"], axis=1) > 0
    assert touched.any()                              # it did reach the asperities
    assert r["hmin_m"].min() < cfg.contact.sigma_m
