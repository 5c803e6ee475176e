"""Surface velocity models: the paper's Goenka-Booker extremes and the modified model."""
import numpy as np
import pytest

from conftest import BETA, C, RC, rotation, tilted_apex
from hipmj.grid import unit_radial
from hipmj.velocity import get_velocity_model
from hipmj.errors import ConfigError

OMEGA = np.array([0.3564, 0.2348, -0.4262])
GB = get_velocity_model("goenka-booker")
MOD = get_velocity_model("modified")
TH = np.linspace(0, np.pi, 721)
PH = BETA + np.linspace(0, np.pi, 721)


def _tangent_basis():
    T, P = np.meshgrid(TH, PH, indexing="ij")
    et = np.stack([np.cos(T) * np.cos(P), np.cos(T) * np.sin(P), -np.sin(T)], -1)
    ep = np.stack([-np.sin(P), np.cos(P), 0 * P], -1)
    return unit_radial(T, P), et, ep


def test_goenka_booker_extremes_match_paper_section3():
    ut, up = GB.evaluate(TH, PH, RC, C, np.zeros(3), np.zeros(3), OMEGA)
    # paper: U_theta in [-0.0060, 0.0012], U_phi in [-0.0084, 0.0060] m/s (2 s.f.)
    assert round(ut.min(), 4) == -0.0060 and round(ut.max(), 4) == 0.0012
    assert round(up.min(), 4) == -0.0084 and round(up.max(), 4) == 0.0060
    # and U_theta depends on phi only (Eq. 4)
    assert np.ptp(ut, axis=0).max() < 1e-15


def test_goenka_booker_is_tangential_rigid_rotation():
    er, et, ep = _tangent_basis()
    U = RC * np.cross(OMEGA, er)
    ut, up = GB.evaluate(TH, PH, RC, C, np.zeros(3), np.zeros(3), OMEGA)
    assert np.allclose(ut, np.einsum("ijk,ijk->ij", U, et), atol=1e-15)
    assert np.allclose(up, np.einsum("ijk,ijk->ij", U, ep), atol=1e-15)


def test_modified_equals_goenka_booker_scaled_when_concentric():
    ut0, up0 = GB.evaluate(TH, PH, RC, C, np.zeros(3), np.zeros(3), OMEGA)
    ut1, up1 = MOD.evaluate(TH, PH, RC, C, np.zeros(3), np.zeros(3), OMEGA)
    # exactly the lever-arm factor (Rc - h)/Rc = 1 - c/Rc at e = 0
    assert np.allclose(ut1, (1 - C / RC) * ut0, rtol=1e-12, atol=1e-18)
    assert np.allclose(up1, (1 - C / RC) * up0, rtol=1e-12, atol=1e-18)
    # and within c/Rc (relative to max |U|) for a small eccentricity
    e = 1e-3 * C * tilted_apex(30)
    ut2, up2 = MOD.evaluate(TH, PH, RC, C, e, np.zeros(3), OMEGA)
    Umax = max(abs(ut0).max(), abs(up0).max())
    d = max(abs(ut2 - ut0).max(), abs(up2 - up0).max()) / Umax
    assert 0.5 * C / RC < d < 1.01 * C / RC


def test_modified_pure_translation_is_tangential_projection():
    v = np.array([3e-3, -1e-3, 2e-3])
    e = 0.7 * C * tilted_apex(25)
    ut, up = MOD.evaluate(TH, PH, RC, C, e, v, np.zeros(3))
    er, et, ep = _tangent_basis()
    assert np.allclose(ut, et @ v, atol=1e-16)
    assert np.allclose(up, ep @ v, atol=1e-16)
    # the normal part is removed: |U_t|^2 + (v . e_r)^2 = |v|^2
    assert np.allclose(ut ** 2 + up ** 2 + (er @ v) ** 2, v @ v, rtol=1e-12)


def test_modified_is_rigid_body_velocity_of_head_point():
    # V_Q1 = v + Omega x ((Rc - h) e_r - e), tangential part
    v = np.array([1e-3, 2e-3, -5e-4])
    e = 0.8 * C * tilted_apex(10)
    ut, up = MOD.evaluate(TH, PH, RC, C, e, v, OMEGA)
    er, et, ep = _tangent_basis()
    h = C - er @ e
    V = v + np.cross(OMEGA, (RC - h)[..., None] * er - e)
    assert np.allclose(ut, np.einsum("ijk,ijk->ij", V, et), atol=1e-15)
    assert np.allclose(up, np.einsum("ijk,ijk->ij", V, ep), atol=1e-15)


def test_velocity_frame_covariance():
    # rotating omega by R rotates the GB velocity field: |U| at R x equals |U| at x
    R = rotation([0.2, 1.0, 0.3], 0.8)
    th, ph = np.array([0.7]), np.array([1.9])
    x = unit_radial(th, ph)[0]
    y = R @ x
    thy, phy = np.arccos(y[2]), np.arctan2(y[1], y[0])
    a = np.hypot(*GB.evaluate(th, ph, RC, C, np.zeros(3), np.zeros(3), OMEGA))
    b = np.hypot(*GB.evaluate(np.array([thy]), np.array([phy]), RC, C, np.zeros(3), np.zeros(3), R @ OMEGA))
    assert a[0, 0] == pytest.approx(b[0, 0], rel=1e-12)


def test_unknown_model_is_config_error():
    with pytest.raises(ConfigError):
        get_velocity_model("no-such-model")
