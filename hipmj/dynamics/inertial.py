"""The paper's inertial dynamics mode (Eqs. 26-29, Fig. 4): y = (e, de/dt).

Each Cash-Karp stage writes its state into MuJoCo, and a MuJoCo control callback
(installed for the run by a context manager) solves the film for that stage, warm-started
from that stage's own pressure field, and applies fluid force + friction + physiological
load to the head through ``xfrc_applied``; MuJoCo's ``mj_forward`` supplies the
accelerations (mass matrix, gravity, any bodies a user adds). A step is capped at
h * omega_film <= ``integrator.step_cap`` (omega_film = sqrt(k/m), k ~ |F_fluid| / hmin)
because Cash-Karp amplifies an undamped oscillation otherwise (physics notes). With
``integrator.force_reuse`` the film is solved at stages 0 and 4 and predicted at the
others from a Broyden-updated Jacobian checked against the stage-4 solve.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import FilmRupture, SolverError, format_time_s
from ..model import accelerations, installed_control_callback
from .base import DynamicsMode, register_dynamics_mode

__all__ = ["InertialDynamics"]


REUSE_PAUSE = 20         # steps with full solves at every stage after a failed force prediction,
REUSE_FILM_TOL = 1e-6   # film tolerance of the full solves behind the force prediction
REUSE_PAUSE_MAX = 5120   # doubled (up to this) after each failure within REUSE_PAUSE steps of resuming


@register_dynamics_mode
class InertialDynamics(DynamicsMode):
    """The paper's M q'' = F (Eqs. 26-28) with accelerations from MuJoCo."""

    name = "inertial"
    description = "the paper's M q'' = F on y = (e, de/dt), accelerations from MuJoCo"
    # a force error dF moves the head by dF / k: 1e-4 is within the 1 nm position
    # tolerance at the paper's films (docs/architecture.md, "Film tolerance")
    film_tol_default = 1e-4
    n = 6

    def __init__(self, *a):
        super().__init__(*a)
        self._dy = np.zeros(6)
        self._acc = np.zeros(3)
        self._stage = 0
        self._t = 0.0
        self._omega = np.zeros(3)
        self._load = np.zeros(3)
        self._k_est = 0.0
        # accuracy-controlled force reuse (integrator.force_reuse): the film force
        # F = fluid + friction is solved at stages 0 and 4 of a step and predicted at the
        # others from a Broyden-updated Jacobian dF/d(e, de/dt) in scaled variables
        self._J = None                  # (3, 6), N per scaled unit
        self._x0 = np.zeros(6)          # scaled state of the last full solve
        self._F0 = np.zeros(3)
        self._T0 = np.zeros(3)          # friction torque there
        self._xs = np.zeros(6)
        self._stage0_key = None         # (t, y) of the last stage-0 solve: a retried step reuses it
        self._prediction_failed = False
        self._reuse_off = 0             # accepted steps left without reuse after a miss
        self._reuse_pause = REUSE_PAUSE # the length of the next pause
        self._reuse_run = 0             # steps since reuse resumed
        self.predicted_stages = 0
        self.reuse_failures = 0

    @classmethod
    def create(cls, cfg, loading, solver, hip):
        """Elastic surfaces (a deformation model other than "none") with film.squeeze = true:
        the transient-EHL variant (hipmj.dynamics.inertial_ehl, a backward-Euler film step
        from the last accepted state at every stage); without the squeeze term the steady
        EHL film at every stage (this class)."""
        if cls is InertialDynamics and solver.elastic and cfg.film.squeeze:
            from .inertial_ehl import InertialElasticDynamics
            return InertialElasticDynamics(cfg, loading, solver, hip)
        return cls(cfg, loading, solver, hip)

    def atol(self):
        i = self.cfg.integrator
        return np.array([i.atol_position_m] * 3 + [i.atol_velocity_mps] * 3)

    def _scaled(self, e, v, out):
        c = self.cfg.geometry.c_m
        tau = 1e-5  # s: the film's oscillation period scale
        out[:3] = e
        out[3:] = v
        out[:3] /= c
        out[3:] *= tau / c
        return out

    def _full(self, e, v):
        # the secant update divides force differences by small displacements: its solves
        # are converged to REUSE_FILM_TOL (at film_tol 1e-4 the noise made 4 of 6 predictions miss)
        r = self.film(self._t, e, v, self._omega, self._stage, tol=min(self.solver.options.tol, REUSE_FILM_TOL))
        return r, r.total_N

    def _fd_jacobian(self, e, v, F):
        """Finite-difference dF/d(x scaled), 6 extra solves (start and after repeated misses)."""
        c = self.cfg.geometry.c_m
        tau = 1e-5
        J = np.empty((3, 6))
        d = 1e-4 * max(self.last_film.hmin_m, 1e-9) / c   # scaled step
        for k in range(6):
            ep, vp = e.copy(), v.copy()
            if k < 3:
                ep[k] += d * c
            else:
                vp[k - 3] += d * c / tau
            _, Fk = self._full(ep, vp)
            J[:, k] = (Fk - F) / d
        self._J = J

    def control_callback(self, model, data):
        """MuJoCo control callback: the film for the current stage -> xfrc_applied."""
        hip = self.hip
        e = hip.translation_view
        v = hip.velocity_view
        it = self.cfg.integrator
        st = self._stage
        if st == 0 and (self._t, tuple(e), tuple(v)) != self._stage0_key:   # a new step
            if self._reuse_off > 0:
                self._reuse_off -= 1   # counts accepted steps since the last failed prediction
            else:
                self._reuse_run += 1
        if not it.force_reuse or self._reuse_off > 0:
            if st == 0:
                self._stage0_key = (self._t, tuple(e), tuple(v))
            self._J = None if it.force_reuse else self._J   # re-initialised when reuse resumes
            r = self.film(self._t, e, v, self._omega, st)
            hip.set_wrench(r.total_N + self._load, r.friction_torque_Nm)
            return
        xs = self._scaled(e, v, self._xs)
        if st in (0, 4) or self._J is None:
            key = (self._t, tuple(e), tuple(v))
            if st == 0 and key == self._stage0_key:
                F = self._F0            # the retry of a rejected step starts where it did
            else:
                if st == 4 and self._J is not None:
                    Fpred = self._F0 + self._J @ (xs - self._x0)
                r, F = self._full(e.copy(), v.copy())
                if self._J is None:
                    self._fd_jacobian(e.copy(), v.copy(), F)
                else:
                    dx = xs - self._x0
                    n2 = float(dx @ dx)
                    if n2 > 0.0:   # Broyden update from the previous full solve to this one
                        self._J += np.outer((F - self._F0) - self._J @ dx, dx) / n2
                    if st == 4:
                        scale = max(float(np.linalg.norm(F)), float(np.linalg.norm(self._load)), 1e-9)
                        if float(np.linalg.norm(F - Fpred)) > it.reuse_rtol * scale:
                            # reject this step and redo it, and the next REUSE_PAUSE steps,
                            # with a full solve at every stage
                            self._prediction_failed = True
                            self.reuse_failures += 1
                            # a miss soon after resuming: the regime does not suit reuse,
                            # pause twice as long (a head orbiting fast: measured 4 % median
                            # prediction error); after a long good spell, the short pause again
                            if self._reuse_run < REUSE_PAUSE:
                                self._reuse_pause = min(2 * self._reuse_pause, REUSE_PAUSE_MAX)
                            else:
                                self._reuse_pause = REUSE_PAUSE
                            self._reuse_off = self._reuse_pause + 1
                            self._reuse_run = 0
                self._x0[:] = xs
                self._F0[:] = F
                self._T0[:] = r.friction_torque_Nm
                if st == 0:
                    self._stage0_key = key
        else:
            F = self._F0 + self._J @ (xs - self._x0)
            self.predicted_stages += 1
        hip.set_wrench(F + self._load, self._T0)

    def rhs(self, t, y, stage):
        if not np.isfinite(y).all():   # an earlier stage of this attempt failed
            self._dy[:] = np.nan
            return self._dy
        hip = self.hip
        self._t = t
        self._stage = stage
        self._omega[:] = self.loading.omega(t)
        self._load[:] = self.loading.load(t)
        hip.set_rotation(self.loading.quaternion(t), self._omega)
        try:
            accelerations(hip, t, y, out=self._acc)   # mj_forward: the control callback solves the film
        except (FilmRupture, SolverError) as ex:
            if stage == 0:
                raise
            return self.failed_stage(ex, self._dy)
        if self._prediction_failed:
            # the force predicted at stage 4 missed the solved one: reject and shrink
            self._prediction_failed = False
            return self.failed_stage(SolverError(
                f"force reuse: prediction error above integrator.reuse_rtol at t = {format_time_s(t)}"), self._dy)
        r = self.last_film
        if stage == 0:
            self.record_accepted(t, y[:3], y[3:], r, self._load)
            # film stiffness ~ |F| / (the film plus the elastic deformation: zero for rigid surfaces)
            self._k_est = float(np.linalg.norm(r.force_N)) / max(r.hmin_m + r.max_deformation_m, self.film_floor_m, 1e-12)
        self._dy[:3] = y[3:]
        self._dy[3:] = self._acc
        return self._dy

    def h_cap(self, t, y):
        cap = self.cfg.integrator.step_cap
        if cap <= 0.0 or self._k_est <= 0.0:
            return math.inf
        return cap / math.sqrt(self._k_est / self.m)

    def initial_state(self, e0, v0):
        return np.concatenate([e0, v0])

    def checkpoint_state(self):
        d = super().checkpoint_state()
        key = self._stage0_key
        d.update(k_est=self._k_est, reuse_J=np.zeros((0, 0)) if self._J is None else self._J.copy(),
                 reuse_x0=self._x0.copy(), reuse_F0=self._F0.copy(), reuse_T0=self._T0.copy(),
                 reuse_key=np.zeros(0) if key is None else np.array([key[0], *key[1], *key[2]]),
                 reuse_counts=np.array([self.predicted_stages, self.reuse_failures, self._reuse_off,
                                        self._reuse_pause, self._reuse_run]))
        return d

    def restore_state(self, d):
        super().restore_state(d)
        self._k_est = float(d["k_est"])
        if "reuse_J" in d:
            self._J = None if d["reuse_J"].size == 0 else np.array(d["reuse_J"])
            self._x0[:], self._F0[:], self._T0[:] = d["reuse_x0"], d["reuse_F0"], d["reuse_T0"]
            k = d["reuse_key"]
            self._stage0_key = None if k.size == 0 else (float(k[0]), tuple(k[1:4]), tuple(k[4:7]))
            (self.predicted_stages, self.reuse_failures, self._reuse_off, self._reuse_pause,
             self._reuse_run) = (int(x) for x in d["reuse_counts"])

    def counters(self) -> dict:
        return dict(predicted_stages=self.predicted_stages, reuse_failures=self.reuse_failures)

    def context(self):
        return installed_control_callback(self.control_callback)
