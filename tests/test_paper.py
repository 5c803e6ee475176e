"""Regression checks against the paper (Table 1 first row, Goenka-Booker velocity extremes).

The Table 1 tolerance comes from hipmj's own mesh study (docs/validation.md, section 1),
not from the published number: the value at the test grid (64 x 64) must lie within
SAFETY x |h(64) - h(512)| of the finest grid's value h(512).
"""
from __future__ import annotations

import numpy as np

from hipmj.validate import FIG_OMEGA, FIG_PUBLISHED, table1_sweep, velocity_fields

# mesh study of set-up z (rotation about grid z, load along the apex, Reynolds
# cavitation), D = 0.0083: hmin/c on 64 x 64 and on the finest grid, 512 x 512
H64 = 0.0021598
H_FINEST = 0.0020789
SAFETY = 2.0


def test_table1_first_row_regression():
    p = table1_sweep([0.0083], 64, "z", "reynolds")[0]
    assert p.hmin_over_c is not None, p.error
    tol = SAFETY * abs(H64 - H_FINEST)
    assert abs(p.hmin_over_c - H_FINEST) <= tol, (p.hmin_over_c, H_FINEST, tol)


def test_goenka_booker_extremes_at_paper_omega():
    _, _, f = velocity_fields()
    ut, up = f["goenka-booker"]
    ours = {"U_theta_max": ut.max(), "U_theta_min": ut.min(), "U_phi_max": up.max(), "U_phi_min": up.min()}
    for k, pub in FIG_PUBLISHED["goenka-booker"].items():
        assert float(f"{ours[k]:.2g}") == pub, (k, ours[k], pub)
    # and exactly: U_theta = Rc(-wx sin phi + wy cos phi) peaks at Rc |(wx, wy)| on the phi range
    Rc = 0.014
    assert np.isclose(ut.min(), -Rc * np.hypot(FIG_OMEGA[0], FIG_OMEGA[1]), rtol=1e-3)
