"""Elastic surfaces in the walking simulation (issue 13, item 2): the inertial mode without the
squeeze term solves the steady EHL film at every Cash-Karp stage; with the squeeze term it
steps the whole film's rate (tests/test_inertial_ehl.py), as the massless mode does
(tests/test_transient_ehl.py)."""
import math

import numpy as np
import pytest

from hipmj.config import load_config
from hipmj.ehl import film_solver
from hipmj.equilibrium import steady_equilibrium
from hipmj.errors import ConfigError
from hipmj.grid import cup_apex
from hipmj.simulate import ConstantLoading, prepare, simulate

A = cup_apex(math.pi / 4)
BASE = ("grid.n_theta=32", "grid.n_phi=32", "bearing.material='mom'", "dynamics.gravity_anatomical_mps2=[0,0,0]")


def test_inertial_elastic_head_stays_at_the_steady_ehl_balance():
    """Released at rest at the steady EHL balance of a constant 2 kN load (|e| beyond the
    clearance by the elastic approach), the inertial head stays there: the balance is a fixed
    point of the dynamics, and the stage film solves are the coupled EHL ones."""
    W, omega = 2000.0 * A, np.array([0.0, 0.0, 1.5])
    cfg = load_config(overrides=BASE + ("dynamics.mode='inertial'", "film.squeeze=false"))
    eq = steady_equilibrium(film_solver(cfg), W, omega)
    c = cfg.geometry.c_m
    assert np.linalg.norm(eq.e_m) > c                       # the rigid gap has closed: elastic approach
    e_um = ",".join(f"{x * 1e6:.12g}" for x in eq.e_m)
    cfg = load_config(overrides=BASE + ("dynamics.mode='inertial'", "film.squeeze=false", "initial.mode='given'",
                                        "initial.frame='grid'", f"initial.e_um=[{e_um}]"))
    out = simulate(cfg, loading=ConstantLoading(W, omega), t_end_s=2e-4)
    assert out.status == "completed", out.message
    drift = np.linalg.norm(out.records["e_m"] - eq.e_m, axis=1).max()
    # the run's film tolerance (1e-4 of the force) moves the balance by ~1e-4 of the film scale
    assert drift < 1e-9, drift
    rec = out.records[0]
    np.testing.assert_allclose(rec["fluid_N"] + rec["friction_N"], -W, rtol=0, atol=1e-3 * 2000.0)
    assert rec["hmin_m"] == pytest.approx(eq.film.hmin_m, rel=1e-3)


def test_inertial_squeeze_with_elastic_surfaces_refuses_contact_models_before_any_work():
    """The inertial film step with the deformation rate (hipmj.dynamics.inertial_ehl) carries
    no asperities: a contact model there is refused by simulate.prepare, naming the field."""
    cfg = load_config(overrides=BASE + ("dynamics.mode='inertial'", "film.squeeze=true", "contact.model='asperity'"))
    with pytest.raises(ConfigError, match="contact.model.*inertial.*film.squeeze = true"):
        prepare(cfg)


def test_field_snapshot_logs_the_deformation_of_its_pressure_field():
    """With elastic surfaces the Rerun field callback logs w = K p of the snapshot's pressure:
    for the converged field of a steady EHL balance it is the solve's own deformation (the
    deformation the film thickness h = c - e.e_r + w holds), to rounding."""
    from hipmj.runs import field_logger
    W, omega = 2000.0 * A, np.array([0.0, 0.0, 1.5])
    cfg = load_config(overrides=BASE + ("dynamics.mode='inertial'", "film.squeeze=false"))
    solver = film_solver(cfg)
    eq = steady_equilibrium(solver, W, omega)
    got = {}

    class Capture:
        def log_field(self, t, p, e_m=None, deformation_m=None):
            got["w"] = deformation_m.copy()

    field_logger(cfg, solver.grid, Capture(), solver.deformation)(0.0, eq.film.pressure_Pa, eq.e_m)
    assert got["w"].shape == solver.grid.shape
    np.testing.assert_allclose(got["w"], eq.film.deformation_m, rtol=0, atol=1e-9 * eq.film.max_deformation_m)
    assert got["w"].max() == pytest.approx(eq.film.max_deformation_m, rel=1e-9)
