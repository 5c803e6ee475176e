"""The thin-film zone width of elastic runs (`kernels.thin_film_width`, the run summary's
"cells across the thinnest film"): on analytic films and on the rigid gap, where it must
equal twice the rigid measure sqrt(2 hmin / |e|) in cells."""
import math

import numpy as np
import pytest

from hipmj.grid import CupGrid
from hipmj.reynolds import kernels as K
from hipmj.reynolds.film_thickness import FilmField


@pytest.mark.parametrize("h0,k", [(0.2e-6, 4e-3), (35e-9, 2.5e-3), (1e-9, 1e-4)])
def test_parabolic_trough_width(h0, k):
    """h = h0 + k x^2 (x in node spacings along theta, constant along phi): the zone h < 2 h0
    is |x| < sqrt(h0 / k), width 2 sqrt(h0 / k) cells (h0 = 0.2 um, k = 4e-3 um: 14.1 cells;
    35 nm, 2.5e-3 um: 7.48; 1 nm, 1e-4 um: 6.32); along phi the trough runs to the rim."""
    ni, nj = 65, 33
    x = np.arange(ni) - 31.3          # the trough's bottom between nodes
    h = (h0 + k * 1e-6 * x ** 2)[:, None] * np.ones((1, nj))
    hm, i0, j0, wi, wj = K.thin_film_width(0, ni, nj, h.ravel(), 2.0)
    exact = 2.0 * math.sqrt(h0 / (k * 1e-6))
    assert hm == pytest.approx(h0 + k * 1e-6 * 0.3 ** 2, rel=1e-12) and i0 == 31
    assert abs(wi - exact) < 1.0
    assert wj == nj - 1               # a zone along the whole line ends at the rim


def test_elliptic_dimple_is_narrowest_across_the_short_axis():
    """h = h0 + kt x^2 + kp y^2 on a flat block (kt = 4 kp): widths 2 sqrt(h0/kt) = 8 cells
    along theta and 16 along phi; the narrower is the theta one."""
    ni = nj = 65
    x = np.arange(ni)[:, None] - 32.0
    y = np.arange(nj)[None, :] - 32.0
    h0, kp = 1e-7, 1e-7 / 64.0
    h = h0 + 4.0 * kp * x ** 2 + kp * y ** 2
    _, i0, j0, wi, wj = K.thin_film_width(0, ni, nj, h.ravel(), 2.0)
    assert (i0, j0) == (32, 32)
    assert abs(wi - 8.0) < 1.0 and abs(wj - 16.0) < 1.0
    assert abs(min(wi, wj) - 8.0) < 1.0


def test_closed_film_has_no_width():
    h = np.full(9 * 9, 1e-7)
    h[40] = 0.0
    assert K.thin_film_width(0, 9, 9, h, 2.0)[3:] == (0.0, 0.0)


@pytest.mark.parametrize("n,e_frac,theta0,dphi0", [(64, 0.9, 1.2, 1.4), (128, 0.97, 1.9, 1.0)])
def test_rigid_gap_width_is_twice_the_rigid_measure(n, e_frac, theta0, dphi0):
    """On the rigid gap h = c - e.e_r the zone h < 2 hmin around the minimum is the cap
    gamma < sqrt(2 hmin / |e|) (to O(gamma^2)): along theta (a great circle through the
    minimum) its width is twice the rigid summary's count sqrt(2 hmin / |e|) / dtheta, to one
    cell (64 x 64, |e| = 0.9 c: 2 x 9.6 cells; 128 x 128, |e| = 0.97 c: 2 x 10.1 cells)."""
    c = 30e-6
    g = CupGrid(n, n)
    fl = FilmField(g, c)
    ph = g.beta_rad + dphi0
    e = e_frac * c * np.array([math.sin(theta0) * math.cos(ph), math.sin(theta0) * math.sin(ph), math.cos(theta0)])
    fl.fill(e, np.zeros(3))
    hm, i0, j0, wi, wj = K.thin_film_width(0, int(g.ni[0]), int(g.nj[0]), fl.h_node, 2.0)
    en = float(np.linalg.norm(e))
    assert hm == pytest.approx(c - en, rel=0.05)          # the node nearest the analytic minimum
    old = math.sqrt(2.0 * (c - en) / en) / (math.pi / n)
    assert abs(wi / 2.0 - old) < 1.0
    assert wj >= wi - 1.0    # along phi at theta0 the cap is wider: 1 / sin(theta0) times in dphi


def test_default_main_job_summary_reports_the_deformed_thin_film_zone(tmp_path):
    """The default main job (mom, 0.5 Pa s, massless transient EHL) at 64 x 64 over its
    first 0.3 s: the summary's thinnest film is the series' minimum (tracked at that record),
    its zone h < 2 hmin is measured on the deformed film, and the flag follows the threshold.
    Measured: 8.4 cells (0.3 s into the first stance), fewer than the 12 needed: flagged."""
    from hipmj.config import load_config
    from hipmj.output.series import read_series
    from hipmj.runs import RESOLVED_THIN_FILM_CELLS_ELASTIC, run_to_folder
    cfg = load_config(overrides=("grid.n_theta=64", "grid.n_phi=64", "output.plots=false"))
    s = run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=0.3)
    r = s["resolution"]
    series = read_series(tmp_path / "r" / "series.csv")
    k = int(np.argmin(series["hmin_um"]))
    assert r["thinnest_film_measure"] == "deformed"
    assert r["thinnest_hmin_um"] == pytest.approx(series["hmin_um"][k], rel=1e-6)
    assert r["at_time_s"] == pytest.approx(series["time_s"][k], abs=1e-9)
    w = r["cells_across_thinnest_film"]
    assert w == min(r["thin_zone_cells_theta"], r["thin_zone_cells_phi"])
    assert w == pytest.approx(8.4, abs=0.5)
    assert r["resolved"] is (w >= RESOLVED_THIN_FILM_CELLS_ELASTIC and r["contact_resolved"])
    assert r["resolved"] is False and "not grid-converged" in r["note"]   # 8.4 < 12 cells


@pytest.mark.slow
def test_default_grid_resolves_the_main_jobs_thin_film(tmp_path):
    """The default grid (128 x 128, config.GridSpec) over the main job's first 0.3 s: the
    deformed film's thin zone spans twice the cells of the 64 x 64 run above (the zone is
    the same length, the spacing half: 8.4 -> ~17), at least the 12 the resolution criterion
    asks, so the summary marks its thinnest film resolved."""
    from hipmj.config import GridSpec, load_config
    from hipmj.runs import RESOLVED_THIN_FILM_CELLS_ELASTIC, run_to_folder
    assert (GridSpec().n_theta, GridSpec().n_phi) == (128, 128)
    cfg = load_config(overrides=("output.plots=false", "output.rerun=false"))
    s = run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=0.3)
    r = s["resolution"]
    w = r["cells_across_thinnest_film"]
    assert w == pytest.approx(2 * 8.4, rel=0.1)
    assert w >= RESOLVED_THIN_FILM_CELLS_ELASTIC and r["resolved"] is True
