"""Anatomical <-> cup-grid frame rotation (hipmj.frames)."""
import math

import numpy as np
import pytest

from hipmj import frames
from hipmj.errors import ConfigError
from hipmj.gait import bundled_gait_path, load_gait_csv

CASES = [(45.0, 15.0, 45.0), (40.0, 20.0, 0.0), (55.0, -5.0, 30.0), (30.0, 0.0, 90.0),
         (0.0, 10.0, 45.0), (90.0, 25.0, -60.0)]


@pytest.mark.parametrize("inc,ant,beta", CASES)
def test_rotation_is_proper_orthonormal(inc, ant, beta):
    R = frames.rotation_grid_from_anatomical(inc, ant, beta)
    assert R.shape == (3, 3)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("inc,ant,beta", CASES)
def test_apex_maps_to_apex_and_roll_is_fixed(inc, ant, beta):
    R = frames.rotation_grid_from_anatomical(inc, ant, beta)
    a_anat = frames.cup_apex_anatomical(inc, ant)
    a_grid = frames.cup_apex_grid(beta)
    np.testing.assert_allclose(R @ a_anat, a_grid, atol=1e-14)
    # roll: anterior direction's part perpendicular to the apex -> +z_grid
    y = np.array([0.0, 1.0, 0.0])
    yp = y - (y @ a_anat) * a_anat
    np.testing.assert_allclose(R @ (yp / np.linalg.norm(yp)), [0, 0, 1], atol=1e-14)


def test_default_rotation_numbers():
    R = frames.rotation_grid_from_anatomical()
    # defaults 45/15/45: superior-lateral rim direction (-1,0,1)/sqrt2 rotated about the
    # apex... checked via the known image of a_anat x anterior_perp = (cos b, sin b, 0)
    a = frames.cup_apex_anatomical()
    np.testing.assert_allclose(a, [math.sin(math.pi / 4) * math.cos(math.radians(15)),
                                   -math.sin(math.radians(15)),
                                   math.cos(math.pi / 4) * math.cos(math.radians(15))])
    y = np.array([0.0, 1.0, 0.0])
    h2 = y - (y @ a) * a
    h3 = np.cross(a, h2 / np.linalg.norm(h2))
    np.testing.assert_allclose(R @ h3, [math.cos(math.pi / 4), math.sin(math.pi / 4), 0],
                               atol=1e-14)
    assert frames.DEFAULT_INCLINATION_DEG == 45.0
    assert frames.DEFAULT_ANTEVERSION_DEG == 15.0
    assert frames.DEFAULT_BETA_DEG == 45.0


@pytest.mark.parametrize("inc,ant", [(45.0, 15.0), (38.0, 22.0), (60.0, -8.0)])
def test_apex_satisfies_murray_radiographic_definitions(inc, ant):
    n = -frames.cup_apex_anatomical(inc, ant)       # opening axis, out of the cup
    assert n[0] < 0 and n[2] < 0                    # lateral, inferior
    # RA: angle between the axis and the coronal (x-z) plane
    assert math.degrees(math.asin(n[1])) == pytest.approx(ant, abs=1e-12)
    # RI: angle between the coronal projection and the longitudinal axis
    assert math.degrees(math.atan2(-n[0], -n[2])) == pytest.approx(inc, abs=1e-12)


def test_apex_grid_is_theta90_phi_beta_plus_90():
    beta = 45.0
    t, p = math.pi / 2, math.radians(beta + 90.0)
    e_r = np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])
    np.testing.assert_allclose(frames.cup_apex_grid(beta), e_r, atol=1e-15)


def test_bundled_peak_load_points_into_cup():
    c = load_gait_csv(bundled_gait_path())
    R = frames.rotation_grid_from_anatomical()
    k = int(np.argmax(c.force_magnitude_N))
    d = frames.to_grid(R, c.force_N[k] / c.force_magnitude_N[k])
    assert d @ frames.cup_apex_grid() > 0.5
    # and throughout the cycle the load stays well inside the cup hemisphere
    dirs = frames.to_grid(R, c.force_N / c.force_magnitude_N[:, None])
    assert np.min(dirs @ frames.cup_apex_grid()) > 0.5
    # ... and away from the grid's coordinate poles (theta = 0, pi at +-z_grid)
    assert np.max(np.abs(dirs[:, 2])) < 0.5


def test_to_grid_to_anatomical_shapes_and_roundtrip():
    R = frames.rotation_grid_from_anatomical(50.0, 10.0, 45.0)
    rng = np.random.default_rng(0)
    v = rng.normal(size=(7, 3))
    g = frames.to_grid(R, v)
    assert g.shape == (7, 3)
    np.testing.assert_allclose(g[3], R @ v[3], atol=1e-15)
    np.testing.assert_allclose(frames.to_grid(R, v[3]), R @ v[3], atol=1e-15)
    np.testing.assert_allclose(frames.to_anatomical(R, g), v, atol=1e-14)
    np.testing.assert_allclose(frames.to_anatomical(R, g[2]), v[2], atol=1e-14)
    with pytest.raises(ValueError):
        frames.to_grid(R, np.zeros((3, 2)))


@pytest.mark.parametrize("kwargs,field", [
    (dict(inclination_deg=float("nan")), "cup.inclination_deg"),
    (dict(inclination_deg=120.0), "cup.inclination_deg"),
    (dict(anteversion_deg=90.0), "cup.anteversion_deg"),
    (dict(anteversion_deg="fifteen"), "cup.anteversion_deg"),
    (dict(beta_deg=float("inf")), "grid.beta_deg"),
])
def test_bad_angles_raise_config_error(kwargs, field):
    with pytest.raises(ConfigError) as ei:
        frames.rotation_grid_from_anatomical(**kwargs)
    assert ei.value.field == field
