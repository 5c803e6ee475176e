"""CupGrid layout, multigrid coarsening checks and the exact minimum film thickness."""
import numpy as np
import pytest

from conftest import APEX, BETA, C
from hipmj.errors import ConfigError
from hipmj.grid import CupGrid, cup_apex, film_thickness, minimum_film, unit_radial


def _brute_hmin(e, n=1441):
    """Minimum of h over a fine (theta, phi) sampling of the cup hemisphere."""
    th = np.linspace(0, np.pi, n)
    ph = BETA + np.linspace(0, np.pi, n)
    h = film_thickness(C, e, th[:, None], ph[None, :])
    k = np.unravel_index(h.argmin(), h.shape)
    return h[k], th[k[0]], ph[k[1]]


def test_apex_is_grid_centre_node():
    g = CupGrid(16, 16, BETA, 3)
    er = unit_radial(g.theta[8], g.phi[8])
    assert np.allclose(er, cup_apex(BETA), atol=1e-15)
    assert g.shape == (17, 17)
    assert g.theta[-1] == pytest.approx(np.pi, abs=1e-15) and g.phi[0] == BETA
    assert g.phi[-1] == pytest.approx(BETA + np.pi, abs=1e-15)
    # coarse level l has n / 2**l intervals over the same ranges
    assert list(g.ni) == [17, 9, 5] and g.dtheta[2] == pytest.approx(np.pi / 4)
    # exact zeros of sin(theta) at both poles on every level
    for l in range(3):
        assert g.sin_theta[g.theta_offset[l]] == 0.0
        assert g.sin_theta[g.theta_offset[l] + g.ni[l] - 1] == 0.0


@pytest.mark.parametrize("eps,tilt", [(0.3, 0.0), (0.9, 40.0), (0.999, 85.0), (0.6, 89.9)])
def test_minimum_film_inside_cup_is_c_minus_e(eps, tilt):
    # direction inside the cup: tilt degrees away from the apex towards (1, 0, 0.4)
    t = np.array([1.0, 0.0, 0.4])
    t -= (t @ APEX) * APEX
    t /= np.linalg.norm(t)
    d = np.cos(np.deg2rad(tilt)) * APEX + np.sin(np.deg2rad(tilt)) * t
    e = eps * C * d
    hmin, th, ph = minimum_film(C, e, BETA)
    assert hmin == pytest.approx(C - eps * C, rel=1e-12, abs=1e-18)
    assert np.allclose(unit_radial(th, ph), d, atol=1e-9)
    hb, _, _ = _brute_hmin(e)
    assert hmin <= hb + 1e-15 and hb - hmin < 2e-3 * C  # the brute force can only be above


@pytest.mark.parametrize("away", [10.0, 45.0, 120.0])
def test_minimum_film_outside_cup_is_on_rim(away):
    # e pointing `away` degrees beyond the rim plane (e . a < 0)
    rim_dir = np.array([np.cos(BETA), np.sin(BETA), 0.0]) * np.cos(0.7) + np.array([0, 0, 1.0]) * np.sin(0.7)
    d = np.cos(np.deg2rad(away)) * rim_dir - np.sin(np.deg2rad(away)) * APEX
    e = 0.8 * C * d
    hmin, th, ph = minimum_film(C, e, BETA)
    ep = e - (e @ APEX) * APEX
    assert hmin == pytest.approx(C - np.linalg.norm(ep), rel=1e-12)
    assert abs(unit_radial(th, ph) @ APEX) < 1e-9  # on the rim
    assert BETA - 1e-12 <= ph <= BETA + np.pi + 1e-12
    hb, _, _ = _brute_hmin(e)
    assert hb == pytest.approx(hmin, abs=1e-5 * C)


def test_minimum_film_concentric():
    assert minimum_film(C, np.zeros(3), BETA)[0] == C


@pytest.mark.parametrize("n,m,levels", [(30, 32, 3), (12, 12, 4), (16, 16, 5), (64, 62, 3), (3, 8, 1)])
def test_cupgrid_rejects_non_coarsenable(n, m, levels):
    with pytest.raises(ConfigError) as ex:
        CupGrid(n, m, BETA, levels)
    assert ex.value.field.startswith("grid.")


def test_full_depth_levels():
    assert CupGrid.full_depth(128, 128).levels == 6  # 128 -> 4 intervals
    assert CupGrid.full_depth(96, 64).levels == 5   # 64 -> 4 limits it
    assert CupGrid(16, 16, BETA, 4).ni[-1] == 3      # 2 intervals left is allowed
