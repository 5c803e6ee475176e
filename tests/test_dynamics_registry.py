"""A new dynamics mode is one registration: config validation, the film tolerance, the
CLI's choices and the coupled loop pick it up from hipmj.dynamics.DYNAMICS_MODES."""
import numpy as np
import pytest

from hipmj.config import load_config
from hipmj.dynamics import DYNAMICS_MODES, DynamicsMode, register_dynamics_mode
from hipmj.errors import ConfigError
from hipmj.film import FilmSolver, FilmState
from hipmj.simulate import ConstantLoading, simulate


class HeldHead(DynamicsMode):
    """Head held at its initial eccentricity: y = e, de/dt = 0."""

    name = "test-held"
    description = "head held where it starts (a test mode)"
    film_tol_default = 1e-9
    n = 3

    def __init__(self, *a):
        super().__init__(*a)
        self._dy = np.zeros(3)

    def atol(self):
        return np.full(3, 1e-9)

    def initial_state(self, e0, v0):
        return np.array(e0, float)

    def rhs(self, t, y, stage):
        r = self.film(t, y, np.zeros(3), self.loading.omega(t), stage)
        if stage == 0:
            self.record_accepted(t, y, np.zeros(3), r, self.loading.load(t))
        self._dy[:] = 0.0
        return self._dy

    def counters(self):
        return {"held": True}


@pytest.fixture
def held():
    register_dynamics_mode(HeldHead)
    yield HeldHead
    DYNAMICS_MODES.unregister(HeldHead.name)


def test_built_in_modes_and_their_registrations():
    assert DYNAMICS_MODES.names() == ("massless", "inertial")
    cfg = load_config()
    assert cfg.integrator.film_tolerance("massless") == 1e-6 and cfg.integrator.film_tolerance("inertial") == 1e-4
    assert DYNAMICS_MODES["massless"].needs_squeeze and not DYNAMICS_MODES["inertial"].needs_squeeze
    with pytest.raises(ConfigError, match="choose one of \\['massless', 'inertial'\\]"):
        load_config(overrides=["dynamics.mode=test-held"])


def test_a_registered_mode_runs_through_the_loop(held, capsys):
    from hipmj.cli import build_parser
    e0_um = [2.0, 20.0, 3.0]
    cfg = load_config(overrides=["dynamics.mode=test-held", "film.squeeze=false", "grid.n_theta=16", "grid.n_phi=16",
                                 "initial.mode=given", "initial.frame=grid", f"initial.e_um={e0_um}",
                                 "bearing.material=rigid"])
    assert cfg.integrator.film_tolerance("test-held") == 1e-9
    W, om = np.array([0.0, 500.0, 0.0]), np.array([0.0, 0.0, 2.0])
    out = simulate(cfg, loading=ConstantLoading(W, om), t_end_s=2e-4)
    assert out.status == "completed" and out.extra == {"held": True} and len(out.records) >= 2
    e0 = np.array(e0_um) * 1e-6
    assert np.all(out.records["e_m"] == e0) and np.all(out.records["v_mps"] == 0.0)
    # the recorded film force is that of a cold solve at e0 (to the film tolerance)
    r = FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver, cfg.film.velocity_model, False).solve(
        FilmState.of(e0, np.zeros(3), om), warm=False)
    np.testing.assert_allclose(out.records["fluid_N"][-1], r.force_N, rtol=1e-6)
    assert np.all(out.records["load_N"] == W)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--help"])
    assert "test-held" in capsys.readouterr().out
