"""The quasi-static check of scripts/quasi_static_ehl.py (issue 13): at a constant load and
rotation, the transient massless EHL run started at the steady balance stays there (the
steady film is a fixed point of the backward-Euler film step), so the script's transient /
steady ratios are 1 at every instant and at the cycle-mean load and speed."""
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

from hipmj.config import load_config
from hipmj.grid import cup_apex
from hipmj.output.series import records_to_series
from hipmj.simulate import ConstantLoading, simulate

_SPEC = importlib.util.spec_from_file_location(
    "quasi_static_ehl", Path(__file__).resolve().parent.parent / "scripts" / "quasi_static_ehl.py")
Q = importlib.util.module_from_spec(_SPEC)
sys.modules["quasi_static_ehl"] = Q
_SPEC.loader.exec_module(Q)

PERIOD_S = 0.04
# a heavy head (5 kg, 49 N): the script must add the weight to the series' load columns as the run does
CFG = ("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'", "dynamics.mode='massless'",
       "film.squeeze=true", "dynamics.head_mass_kg=5.0", "run.cycles=2")
W0, OMEGA = 1500.0 * cup_apex(math.pi / 4), np.array([0.0, 0.0, 1.5])


def test_constant_load_run_started_at_the_steady_balance_has_ratio_one():
    cfg = load_config(overrides=CFG)
    loading = ConstantLoading(W0, OMEGA, period_s=PERIOD_S)
    out = simulate(cfg, loading=loading)
    assert out.status == "completed", out.message
    series = records_to_series(out.records)
    t0 = Q.cycle_start_s(series, PERIOD_S, None)
    assert t0 == PERIOD_S        # the last of the two cycles
    res = Q.quasi_static(cfg, series, PERIOD_S, t0, points=4, loading=loading)
    rows = res["rows"]
    assert len(rows) >= 3 and all(r["failure"] is None for r in rows), rows
    W_total = float(np.linalg.norm(W0 + 5.0 * np.array([0.0, 0.0, -9.81])))
    for r in rows:
        assert abs(r["load_N"] - W_total) < 1e-9 * W_total, r
        assert abs(r["hmin_ratio"] - 1.0) < 1e-4, r
        assert abs(r["pmax_ratio"] - 1.0) < 1e-4, r
        assert t0 <= r["t_s"] < t0 + PERIOD_S and r["phase"] == ("stance" if r["t_s"] - t0 < 0.6 * PERIOD_S else "swing")
    # the cycle-mean load and speed of a constant operating point are that point
    j = res["mean_load"]
    np.testing.assert_allclose(j["load_N"], W0 + 5.0 * np.array([0.0, 0.0, -9.81]), rtol=1e-12)
    np.testing.assert_allclose(j["omega_radps"], OMEGA, rtol=0, atol=1e-12)
    assert j["failure"] is None and abs(j["hmin_ratio"] - 1.0) < 1e-4, j
