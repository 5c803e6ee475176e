"""The inertial mode on elastic surfaces with the squeeze term: transient EHL at every stage.

dh/dt = -(V_Ob . e_r) + dw/dt (issue 13 item 2). The head moves as in the inertial mode
(hipmj.dynamics.inertial: Cash-Karp RK45 on y = (e, de/dt), accelerations from MuJoCo's
mj_forward, the film force applied through xfrc_applied by the control callback, the step
capped at h omega_film <= integrator.step_cap), but each stage's film is a backward-Euler
film step (hipmj.reynolds.transient.TransientFilmStep) from a reference state instead of
the steady EHL film, so that the deformation rate dw/dt enters the squeeze term:

- the reference (t_ref, e_ref, p_ref; its film h_ref = c - e_ref . e_r + K p_ref) is the last
  accepted state. At the run's start it is the initial state's steady EHL film (the coupled
  FAS solve at de/dt = 0; the undeformed film p = 0 where none is found). At stage 0 of a
  step from a new accepted time t_n > t_ref the backward-Euler film step from the reference
  to (t_n, e_n) (dt = t_n - t_ref, the plain step of the massless mode: (h(e_n, p) - h_ref) /
  dt, the rigid part the displacement e_n - e_ref) is solved first and (t_n, e_n, p_n)
  becomes the reference; a retried (rejected) step's stage 0 at the same t_n reuses it, and
  the record is the film of p_n at (e_n, de/dt_n). This chain of reference steps is the one
  that carries the deformation from step to step: with the displacement its film volume
  telescopes exactly (sum of the steps' h_n - h_{n-1} = h_N - h_0). With the stage-0 head
  velocity in its place (V_n dt for e_n - e_{n-1}) e did not converge as the step shrank
  (mom, 1 kN, 16 x 16, 5 nm off the balance, e at 0.2 ms for step_cap 0.2, 0.1, 0.05, 0.025:
  3.56, 3.45, 3.27, 3.13 nm; with the displacement 3.08, 2.93, 2.90 nm).
- at a stage i >= 1 (t = t_ref + c_i h) the step is prepared on the reference film
  (TransientFilmStep.prepare(e_ref, V, omega(t), p_ref, dt = t - t_ref): Poiseuille
  coefficients and wedge lagged on h_ref, the surface velocities of the stage) and its
  reference film set to h_prev' = h_ref + (e_ref - e + V dt) . e_r, so that

      (h(e, p) - h_prev') / dt = -(V . e_r) + (K p - K p_ref) / dt

  with the stage's own head velocity V in the rigid part (the squeeze damping of the stage's
  state, which the Runge-Kutta slopes need) and the deformation rate a backward difference
  over [t_ref, t]; then TransientFilmStep.solve(e, p) (the complementarity problem, SPD
  matrix A + S K / dt) to STEP_TOL, and the stage's force and friction are the film
  integrals of that pressure (TransientFilmStep.film_result).

The deformation rate is first order in the stage's distance from the reference: the stage
forces carry an O(c_i h) error in dw/dt, so the method is first order in h in the
deformation part while the rigid squeeze, the inertia and the wedge at the reference are
those of the inertial mode (observed orders: tests/test_inertial_ehl.py). The warm start of a
stage's solve is that stage's own last field (DynamicsMode.warm_field; integrator.warm_start
= false: the reference field p_ref). integrator.force_reuse does not apply here (every
stage solves its film step: the stage force depends on the stage time through dt, which the
Jacobian in (e, de/dt) does not carry). Units SI; grid frame.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import FilmRupture, SolverError
from ..film import FilmState
from ..reynolds.transient import TransientFilmStep
from .inertial import InertialDynamics

__all__ = ["InertialElasticDynamics"]

#: relative residual of every stage's film step (TransientFilmStep.solve): the reference
#: chain carries the deformation from step to step (TransientFilmStep.cg_tol, the class
#: default; the massless mode solves to massless_ehl.STEP_CG_TOL); 1e-4 and 1e-9 gave the
#: same e to 1e-5 nm (tests/test_inertial_ehl.py setup)
STEP_TOL = 1e-7


class InertialElasticDynamics(InertialDynamics):
    """dynamics.mode = "inertial" on elastic surfaces (a deformation model other than "none")
    with film.squeeze = true (selected by InertialDynamics.create); y = (e m, de/dt m/s)."""

    def __init__(self, *a):
        super().__init__(*a)
        T = self.step_solver = TransientFilmStep(self.solver)
        n0 = T.n0
        self._t_ref = None             # time of the reference state (s; None: not started)
        self._e_ref = np.zeros(3)      # its head position (m)
        self._p_ref = np.zeros(n0)     # its pressure (Pa, finest nodes)
        self._p_stage = np.zeros(n0)   # the stage's pressure (warm start in, solution out)
        self._shift = np.zeros(n0)     # (e_ref - e + V dt) . e_r at the finest nodes (m)
        self._d = np.zeros(3)
        self.reference_solves = 0      # film steps that moved the reference (stage 0 of a new step)

    # ---------------------------------------------------------------- the film of a stage
    def _start(self, t, e, omega):
        """The reference at the run's start: the steady EHL film at e and de/dt = 0 (no
        squeeze) where it exists, else the undeformed film (p = 0)."""
        s = self.solver
        try:
            s.solve(FilmState(np.array(e, float), np.zeros(3), omega), warm=False, tol=self.cfg.solver.tol)
            np.copyto(self._p_ref, s.pressure.ravel())
        except (SolverError, FilmRupture):
            self._p_ref[:] = 0.0
        self.film_solves += 1
        self._t_ref = t
        self._e_ref[:] = e
        self.keep_field(t, 0, self._p_ref.reshape(s.pressure.shape))

    def _film_step(self, t, e, v, omega, stage):
        """The stage's film step from the reference to time t at head position e (m) and
        velocity v (m/s); the pressure in self._p_stage (Pa)."""
        T = self.step_solver
        dt = t - self._t_ref
        p = self._p_stage
        if not self.warm_field(t, stage, p.reshape(self.solver.pressure.shape)):
            np.copyto(p, self._p_ref)
        T.prepare(self._e_ref, v, omega, self._p_ref, dt)
        d = self._d
        if stage != 0:
            # a stage: the rigid part of dh/dt from the stage's own velocity,
            # h_prev' = h_ref + (e_ref - e + V dt) . e_r
            np.subtract(self._e_ref, e, out=d)
            d += dt * v
            np.dot(T.e_r, d, out=self._shift)
            T.h_prev += self._shift
        tol = self.cfg.solver.tol if self.tight else STEP_TOL
        try:
            T.solve(e, p, tol)
        finally:
            self.film_solves += 1
        self.keep_field(t, stage, p.reshape(self.solver.pressure.shape))

    def control_callback(self, model, data):
        """MuJoCo control callback: the stage's film step -> xfrc_applied."""
        hip = self.hip
        e = hip.translation_view
        v = hip.velocity_view
        t, st, omega = self._t, self._stage, self._omega
        if st == 0:
            if self._t_ref is None:
                self._start(t, e, omega)
            elif t > self._t_ref:      # a new accepted state: the film step to it becomes the reference
                self._film_step(t, e, v, omega, 0)
                self.reference_solves += 1
                self._t_ref = t
                self._e_ref[:] = e
                np.copyto(self._p_ref, self._p_stage)
            p = self._p_ref
        else:
            self._film_step(t, e, v, omega, st)
            p = self._p_stage
        r = self.step_solver.film_result(e.copy(), v.copy(), omega, p)
        self.last_film = r
        hip.set_wrench(r.total_N + self._load, r.friction_torque_Nm)

    def accepted_field(self) -> np.ndarray:
        return self._p_ref.reshape(self.solver.pressure.shape)

    # ---------------------------------------------------------------- checkpoints
    def checkpoint_state(self):
        d = super().checkpoint_state()
        T = self.step_solver
        d.update(t_ref=-math.inf if self._t_ref is None else self._t_ref, e_ref=self._e_ref.copy(),
                 p_ref=self._p_ref.copy(), reference_solves=self.reference_solves,
                 step_counts=np.array([T.cg_iterations, T.active_set_iterations, T.solves]))
        return d

    def restore_state(self, d):
        super().restore_state(d)
        t = float(d["t_ref"])
        self._t_ref = None if t == -math.inf else t
        self._e_ref[:] = d["e_ref"]
        self._p_ref[:] = d["p_ref"]
        self.reference_solves = int(d["reference_solves"])
        T = self.step_solver
        T.cg_iterations, T.active_set_iterations, T.solves = (int(x) for x in d["step_counts"])

    def counters(self) -> dict:
        T = self.step_solver
        return dict(reference_solves=self.reference_solves, cg_iterations=T.cg_iterations,
                    active_set_iterations=T.active_set_iterations)
