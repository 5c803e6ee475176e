"""Coupled simulation: both dynamics modes against closed forms and steady solutions."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hipmj.config import load_config
from hipmj.equilibrium import steady_equilibrium
from hipmj.film import FilmSolver
from hipmj.grid import cup_apex
from hipmj.model import DEFAULT_MODEL_PATH
from hipmj.simulate import ConstantLoading, simulate

A = cup_apex(math.pi / 4)
C, RC, MU = 30e-6, 0.014, 0.5


def cfg_for(*extra, n=32):
    base = (f"grid.n_theta={n}", f"grid.n_phi={n}", "dynamics.gravity_anatomical_mps2=[0,0,0]",
            "initial.mode='given'", "initial.frame='grid'", "bearing.material='rigid'")
    return load_config(overrides=base + tuple(extra))


def squeeze_F(eps):
    return (eps / (1 - eps) + math.log(1 - eps)) / eps ** 2 - 0.5


def test_pure_squeeze_film_thinning_follows_closed_form():
    """Constant load along the apex, no rotation: the massless head obeys
    W = 6 pi mu Rc^4 e'/(c^3 eps) F(eps) (physics notes), integrated in time."""
    W, eps0 = 1000.0, 0.3
    cfg = cfg_for(f"initial.e_um=[{-eps0 * C * 1e6 * math.sin(math.pi / 4)},{eps0 * C * 1e6 * math.cos(math.pi / 4)},0]",
                  "integrator.h_max_s=0.02", n=48)
    out = simulate(cfg, loading=ConstantLoading(W * A), t_end_s=0.5)
    assert out.status == "completed"
    r = out.records
    eps_num = (r["e_m"] @ A) / C
    # the head stays on the apex axis
    assert np.abs(r["e_m"] - np.outer(r["e_m"] @ A, A)).max() < 1e-6 * C

    def rate(t, y):  # d eps / dt from the closed-form load-velocity relation
        return [W * C ** 2 * y[0] / (6 * math.pi * MU * RC ** 4 * squeeze_F(y[0]))]

    ref = solve_ivp(rate, (0, r["time_s"][-1]), [eps0], t_eval=r["time_s"], rtol=1e-11, atol=1e-13)
    gap_num, gap_ref = 1 - eps_num, 1 - ref.y[0]
    assert ref.y[0][-1] > 0.85  # the film has really thinned
    # the 48 x 48 film carries the squeeze load to ~0.1 % (test_reynolds); the gap follows
    assert np.max(np.abs(gap_num - gap_ref) / gap_ref) < 0.01


def test_pure_squeeze_same_trajectory_for_both_velocity_models():
    """Along the apex with Omega = 0 the head has no tangential translation: the two models
    give the same trajectory up to the tangential part of the approach velocity itself
    (v sin(gamma) away from the apex, which the modified terms keep), whose flux
    div(h v_t / 2) is O(c/Rc) of the squeeze term: the trajectories agree to c/Rc."""
    outs = []
    for m in ("goenka-booker", "modified"):
        cfg = cfg_for("initial.e_um=[-10,10,0]", f"film.velocity_model='{m}'")
        outs.append(simulate(cfg, loading=ConstantLoading(300.0 * A), t_end_s=0.1).records)
    gb, mod = outs
    assert len(gb) == len(mod)
    moved = np.linalg.norm(gb["e_m"][-1] - gb["e_m"][0])
    assert moved > 0.02 * C
    diff = np.abs(gb["e_m"] - mod["e_m"]).max()
    assert diff < (C / RC) * moved
    assert diff > 0.0  # ... and it is not exactly zero: the modified terms see v_t


def test_massless_constant_load_and_rotation_converges_to_steady_equilibrium():
    W = 1000.0 * (0.9 * A + np.array([0.0, 0.0, 0.4359]))
    om = np.array([0.0, 0.0, 2.0])
    cfg = cfg_for("initial.e_um=[-10,10,0]", "integrator.h_max_s=0.05")
    eq = steady_equilibrium(FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver), W, om)
    out = simulate(cfg, loading=ConstantLoading(W, om), t_end_s=5.0)
    assert out.status == "completed"
    d = np.linalg.norm(out.records["e_m"] - eq.e_m, axis=1) / C
    assert d[0] > 0.5
    assert d[-1] < 1e-5
    # monotone approach at late times (a damped, not an oscillating, film)
    assert np.all(np.diff(d[len(d) // 2:]) < 0)


@pytest.mark.parametrize("reuse", [False, True])
def test_inertial_with_slide_damping_settles_at_steady_equilibrium(tmp_path, reuse):
    """The paper's inertial mode (no squeeze), with viscous damping added to the head's
    slide joints in the MJCF, comes to rest where the steady solver balances the load."""
    xml = DEFAULT_MODEL_PATH.read_text()
    for ax, axis in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")):
        xml = xml.replace(f'<joint name="head_{ax}" type="slide" axis="{axis}" damping="0"',
                          f'<joint name="head_{ax}" type="slide" axis="{axis}" damping="2e4"')
    assert xml.count('damping="2e4"') == 3
    path = tmp_path / "damped.xml"
    path.write_text(xml)
    W = 300.0 * A
    om = np.array([0.0, 0.0, 2.0])
    cfg = cfg_for("dynamics.mode='inertial'", "film.squeeze=false", "initial.e_um=[-17,17,1]",
                  f"integrator.force_reuse={'true' if reuse else 'false'}")
    eq = steady_equilibrium(FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver), W, om)
    out = simulate(cfg, loading=ConstantLoading(W, om), t_end_s=0.022, model_path=path)
    assert out.status == "completed", out.message
    r = out.records
    d = np.linalg.norm(r["e_m"] - eq.e_m, axis=1) / C
    assert d[0] > 0.5
    # within 3 nm of the steady solution: a few times the integrator's 1 nm position tolerance
    assert d[-1] < 1e-4
    speed = np.linalg.norm(r["v_mps"], axis=1)
    assert speed[-1] < 0.02 * speed.max()  # the transient has died out
    if reuse:  # two film solves per step instead of six, once the Jacobian is built
        assert out.film_solves < 0.45 * 6 * (out.steps + out.rejected)
        assert out.extra["predicted_stages"] > 3 * out.steps


def test_paper_setup_without_squeeze_ruptures_and_says_so():
    """The paper's initial state (0.12 um from the wall, 5.5 mm/s) without the squeeze term:
    the wedge film alone cannot stop the head (physics notes); the run must stop with a
    rupture report, never NaN."""
    cfg = load_config(preset="paper", overrides=("grid.n_theta=32", "grid.n_phi=32"))
    out = simulate(cfg, t_end_s=0.005)
    assert out.status == "ruptured"
    assert "rupture" in out.message
    assert out.t_end_s < 0.005
    assert np.all(np.isfinite(out.records["hmin_m"]))
    assert np.all(out.records["hmin_m"] > 0)


def test_short_coupled_run_is_deterministic():
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "bearing.material='rigid'"))
    a = simulate(cfg, t_end_s=0.01).records
    b = simulate(cfg, t_end_s=0.01).records
    assert len(a) > 3
    assert a.tobytes() == b.tobytes()


def test_massless_balance_holds_at_every_record():
    """Massless mode: fluid + friction + load + m g = 0 at each accepted state."""
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "bearing.material='rigid'"))
    out = simulate(cfg, t_end_s=0.02)
    r = out.records
    from hipmj.simulate import Loading
    L = Loading(cfg)
    mg = cfg.dynamics.head_mass_kg * L.to_grid(cfg.dynamics.gravity_anatomical_mps2)
    res = r["fluid_N"] + r["friction_N"] + r["contact_N"] + r["load_N"] + mg
    assert np.max(np.linalg.norm(res, axis=1) / np.linalg.norm(r["load_N"], axis=1)) < 2 * cfg.integrator.balance_rtol
