"""Massless runs that start anywhere: mid-cycle, away from equilibrium (issue 13, item 5).

A start from a given state far from the steady balance (the head near the wall on the side
away from the load, or the paper's e0 at a time whose load points elsewhere) used to fail
at its first force balance: Newton from the predicted head velocity left residuals of
1e2-1e3 N. The balance now falls back to continuation in the load from the squeeze-film
closed form; the first record must balance the forces to integrator.balance_rtol."""
import math

import numpy as np
import pytest

from hipmj.config import load_config
from hipmj.simulate import simulate
from hipmj.squeeze import squeeze_damping_Nspm, squeeze_load_factor

# (start time s, e in the anatomical frame um): each failed its first balance on main before
CASES = [(0.3, (0.0, -29.0, 0.0)), (0.0, (0.0, -29.0, 0.0)), (0.3, (1.4, -5.57, 29.32)),
         (0.9, (0.0, -29.0, 0.0))]


@pytest.mark.parametrize("t0,e_um", CASES)
def test_first_balance_from_a_state_away_from_equilibrium(t0, e_um):
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "initial.mode='given'", "bearing.material='rigid'",
                                 f"initial.e_um=[{e_um[0]},{e_um[1]},{e_um[2]}]",
                                 f"run.t_start_s={t0}", "run.duration_s=0.001"))
    out = simulate(cfg)
    assert out.status == "completed", out.message
    r = out.records
    assert r["time_s"][0] == t0
    # the force balance at the first record: fluid + friction + contact + load + m g = 0
    from hipmj.simulate import build
    loading, _, hip, _ = build(cfg)
    mg = hip.head_mass() * np.array(hip.gravity)
    f_ext = r["load_N"][0] + mg
    resid = r["fluid_N"][0] + r["friction_N"][0] + r["contact_N"][0] + f_ext
    assert np.linalg.norm(resid) <= cfg.integrator.balance_rtol * np.linalg.norm(f_ext) * (1 + 1e-9)
    assert out.extra.get("balance_continuations", 0) >= 1   # the fallback was what saved it


def test_squeeze_closed_form_series_and_limits():
    """F(eps)/eps: the concentric limit 2/3 (W = 4 pi mu Rc^4 e'/c^3), the series branch
    continuous with the closed form at |eps| = 1e-3, and the wall singularity ~ 1/(1-eps)."""
    assert squeeze_load_factor(0.0) == pytest.approx(2.0 / 3.0, rel=1e-15)
    for eps in (1e-3, -1e-3):
        closed = ((eps / (1 - eps) + math.log1p(-eps)) / eps ** 2 - 0.5) / eps
        assert squeeze_load_factor(eps * (1 - 1e-12)) == pytest.approx(closed, rel=1e-8)
    eps = 1 - 1e-6
    assert squeeze_load_factor(eps) * (1 - eps) == pytest.approx(1.0, rel=2e-5)
    C = squeeze_damping_Nspm(0.014, 30e-6, 0.5, 0.0)
    assert C == pytest.approx(4 * math.pi * 0.5 * 0.014 ** 4 / (30e-6) ** 3, rel=1e-14)
