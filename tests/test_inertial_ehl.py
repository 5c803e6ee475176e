"""The inertial mode on elastic surfaces with the squeeze term (issue 13 item 2):
dh/dt = -(V_Ob . e_r) + dw/dt at every Cash-Karp stage by a backward-Euler film step from the
last accepted state (hipmj.dynamics.inertial_ehl). mom, 0.5 Pa s, 1.5 rad/s, 1 kN along the
apex, 16 x 16 (its steady EHL balance has |e| just inside the clearance, where the cold
coupled FAS solve of the start converges on this grid)."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from hipmj.config import load_config
from hipmj.dynamics.inertial_ehl import InertialElasticDynamics
from hipmj.ehl import film_solver
from hipmj.equilibrium import steady_equilibrium
from hipmj.errors import ConfigError
from hipmj.grid import cup_apex
from hipmj.simulate import ConstantLoading, build, prepare, simulate

A = cup_apex(math.pi / 4)
W, OMEGA = 1000.0 * A, np.array([0.0, 0.0, 1.5])
BASE = ("grid.n_theta=16", "grid.n_phi=16", "bearing.material='mom'", "dynamics.gravity_anatomical_mps2=[0,0,0]",
        "dynamics.mode='inertial'", "film.squeeze=true")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def eq():
    cfg = load_config(overrides=BASE)
    return steady_equilibrium(film_solver(cfg), W, OMEGA)


def _given(e_m):
    e_um = ",".join(f"{x * 1e6:.15g}" for x in e_m)
    return ("initial.mode='given'", "initial.frame='grid'", f"initial.e_um=[{e_um}]")


def _run(e0, t_end, *extra, **kw):
    cfg = load_config(overrides=BASE + _given(e0) + tuple(extra))
    out = simulate(cfg, loading=ConstantLoading(W, OMEGA), t_end_s=t_end, **kw)
    assert out.status == "completed", out.message
    return out


def test_inertial_squeeze_on_elastic_surfaces_picks_the_transient_variant():
    """InertialDynamics.create picks the variant on elastic surfaces with the squeeze term only."""
    cfg = load_config(overrides=BASE)
    assert type(build(cfg, loading=ConstantLoading(W, OMEGA))[3]) is InertialElasticDynamics
    cfg = load_config(overrides=BASE[:-1] + ("film.squeeze=false",))
    assert type(build(cfg, loading=ConstantLoading(W, OMEGA))[3]).__name__ == "InertialDynamics"


def test_released_at_the_steady_balance_the_head_stays_there(eq):
    """Released at rest at the steady EHL balance (coupled FAS multigrid + Newton on e,
    hipmj.equilibrium, a different method from the stages' PCG film steps), the head stays:
    the steady film solves every stage's film step (its squeeze term vanishes when h does not
    change), so the only drift is the balance's own residual (rtol 1e-6 of the load) over the
    film's stiffness k ~ |F| / (hmin + max w) ~ 2e8 N/m: ~5e-15 m; asserted to 1e-12 m (1e-3
    of the 1 nm position tolerance), measured 6e-14 m over 0.1 ms (16 steps, 97 film steps)."""
    out = _run(eq.e_m, 1e-4)
    drift = float(np.linalg.norm(out.records["e_m"] - eq.e_m, axis=1).max())
    assert drift < 1e-12, drift
    rec = out.records[-1]
    np.testing.assert_allclose(rec["fluid_N"] + rec["friction_N"], -W, rtol=0, atol=1e-6 * 1000.0)
    assert rec["hmin_m"] == pytest.approx(eq.film.hmin_m, rel=1e-6)


@pytest.fixture(scope="module")
def off_balance(eq):
    """5 nm closer to the cup than the balance along the load, 0.1 ms, step_cap 0.2, 0.1, 0.05
    (the cap h omega_film <= step_cap binds here: the steps are the cap's, atol_position_m
    1e-9, 1e-10, 1e-11 gave the same steps and e to the last digit)."""
    e0 = eq.e_m + 5e-9 * A
    return {cap: _run(e0, 1e-4, f"integrator.step_cap={cap}") for cap in (0.2, 0.1, 0.05)}


def test_step_size_convergence(eq, off_balance):
    """The change of e(t_end) between successive halvings of the step shrinks: observed order
    log2(d1 / d2) > 1.5 (the stages' deformation rate is a backward difference from the last
    accepted state; measured d1 = 0.118 nm, d2 = 0.033 nm, order 1.85 here, and 2.5 over 0.2 ms),
    and the film minimum agrees across the steps to 1e-4 nm (measured 2e-15 m)."""
    e = {c: off_balance[c].e_final_m for c in off_balance}
    d1 = float(np.linalg.norm(e[0.2] - e[0.1]))
    d2 = float(np.linalg.norm(e[0.1] - e[0.05]))
    order = math.log2(d1 / d2)
    assert order > 1.5, (d1, d2, order)
    # the head has moved by far more than the step error
    assert float(np.linalg.norm(e[0.05] - off_balance[0.05].records["e_m"][0])) > 5 * d1
    h = [off_balance[c].records["hmin_m"][-1] for c in off_balance]
    assert max(h) - min(h) < 1e-13, h
    # the steps halve with the cap
    hs = {c: float(np.median(np.diff(off_balance[c].records["time_s"]))) for c in off_balance}
    assert hs[0.2] / hs[0.1] == pytest.approx(2.0, rel=0.05) and hs[0.1] / hs[0.05] == pytest.approx(2.0, rel=0.05)


def test_warm_starts_do_not_change_the_run(eq, off_balance):
    """integrator.warm_start false (every stage's film step starts from the reference field
    p_ref) against true (each stage's own last field, extrapolated): the same run to the
    film step's tolerance (1e-7 of its right-hand side's norm): e within 1e-12 m (measured
    2e-17 m: the same active sets; the warm starts save 6 % of the CG iterations)."""
    ref = off_balance[0.2]
    cold = _run(eq.e_m + 5e-9 * A, 1e-4, "integrator.step_cap=0.2", "integrator.warm_start=false")
    assert cold.steps == ref.steps
    assert float(np.abs(cold.records["e_m"] - ref.records["e_m"]).max()) < 1e-12
    assert float(np.abs(cold.records["hmin_m"] - ref.records["hmin_m"]).max()) < 1e-13


def test_resumed_run_equals_the_uninterrupted_one(eq):
    """A checkpoint mid-run carries the reference state (t_ref, e_ref, p_ref): resuming from it
    gives the uninterrupted run's remaining records exactly."""
    e0 = eq.e_m + 5e-9 * A
    cfg = load_config(overrides=BASE + _given(e0))
    states = []
    full = simulate(cfg, loading=ConstantLoading(W, OMEGA), t_end_s=1e-4, block_size=5,
                    on_checkpoint=lambda d: states.append(d))
    assert full.status == "completed" and len(states) >= 2
    d = states[1]
    rest = simulate(cfg, loading=ConstantLoading(W, OMEGA), t_end_s=1e-4, block_size=5, resume=d).records
    ref = full.records[int(d["n_records"]):]
    assert len(rest) == len(ref) > 0
    for name in ("time_s", "e_m", "v_mps", "fluid_N", "friction_N", "hmin_m", "pmax_Pa"):
        np.testing.assert_array_equal(rest[name], ref[name], err_msg=name)


def test_contact_models_are_still_refused():
    cfg = load_config(overrides=BASE + ("contact.model='greenwood-tripp'",))
    with pytest.raises(ConfigError, match="contact.model.*inertial_ehl"):
        prepare(cfg, loading=ConstantLoading(W, OMEGA))


def test_cli_runs_the_inertial_elastic_squeeze_mode(tmp_path):
    """`hipmj run --dynamics inertial` on mom with the squeeze term (refused before this mode):
    the bundled gait's first millisecond completes, the film thickness recorded is that of
    the gait's steady start (0.577 um on this grid, within 1 %) and changes by under 2 % in
    1 ms (the squeeze-film time of the deformed contact is ~1e2 s)."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "hipmj.cli", "run", "--dynamics", "inertial", "--set", 'bearing.material="mom"',
           "--set", "film.squeeze=true", "--set", "grid.n_theta=16", "--set", "grid.n_phi=16", "--until", "0.001",
           "--out", str(out), "--no-progress", "--set", "output.rerun=false"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                       env=dict(os.environ, PYTHONPATH=ROOT), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    from hipmj.output.series import read_series
    rec = read_series(out / "series.csv")
    assert rec["time_s"][-1] == pytest.approx(1e-3, abs=1e-12)
    h = rec["hmin_um"]
    assert h[0] == pytest.approx(0.577, rel=0.01)
    assert abs(h[-1] - h[0]) < 0.02 * h[0]
