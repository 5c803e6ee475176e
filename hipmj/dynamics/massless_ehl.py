"""The massless mode on elastic surfaces: transient EHL with the rate of the whole film.

dh/dt = -(V_Ob . e_r) + dw/dt (issue 13). The deformation rate is stiff (the squeeze-film
time of a deformed metal-on-metal contact is ~1e2 s against gait steps of ~1e-3 s,
hipmj.reynolds.transient), so instead of Cash-Karp stages with a lagged dw/dt (unstable
for steps below twice the local time constant) the film is advanced by an implicit BDF in
h: each step solves, at t + dt,

    A(h*) p + S (a0 h(e, p) - a1 h_n + a2 h_{n-1}) / dt = f0(h*),  h(e, p) = c - e . e_r + K p,  p >= 0
    F_pressure(p) + F_friction + load(t + dt) + m g = 0                          (force balance)

for the pressure and the head position e together: one balanced solve
(TransientFilmStep.solve_balanced, the force balance the constraint of the complementarity
problem and e its multiplier; BALANCED_STEP), with the friction force extrapolated
quadratically through the last three accepted states and the solve repeated with the
step's own friction when the whole balance misses integrator.balance_rtol (1.07 solves per
step over a cycle). It starts from the cavitated set of the signed pressure field (p where
the film carries, r / M_kk < 0 where cavitated: TransientFilmStep.signed_field) extrapolated
linearly in time (PREDICT_SET: 11 % fewer CG iterations over a cycle on 64 x 64). With
BALANCED_STEP = False (and always for the mixed step, hipmj.dynamics.massless_mixed): a
Newton iteration on e around the film step's complementarity solve, started from the
quadratic extrapolation of e (2.8 solves per step over the main job). BDF2 with variable steps (w = dt / dt_prev: a0 =
(1 + 2w)/(1 + w), a1 = 1 + w, a2 = w^2/(1 + w)) from the third step on, the coefficients and
the wedge on the film extrapolated linearly to t + dt (h*: e and p extrapolated), which
keeps the step second order; backward Euler (a0 = a1 = 1, a2 = 0, h* = h_n) on the first two
steps (the initialisation and the one after it). In TransientFilmStep terms a BDF2 step is
the backward-Euler one with dt / a0 and the reference film (a1 h_n - a2 h_{n-1}) / a0. The
head velocity recorded is the method's derivative (a0 e - a1 e_n + a2 e_{n-1}) / dt. The step
size is controlled by hipmj.integrate.AdaptiveBackwardEuler (the local error from the
predictor of the method's order, integrator.atol_position_m). On the first 0.3 s of the gait
at atol 1e-9 m BDF2 takes 67 steps against backward Euler's 106 and its hmin is within 2e-4
of the atol -> 0 limit, backward Euler's 4.6e-3 off (docs/validation_ehl.md). The friction force enters
the balance from the last evaluation of the film integrals (the solve repeats until the
balance with the step's own friction holds to integrator.balance_rtol). MuJoCo holds the
model as in the rigid massless mode (rotation, translation, wrench written each step).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import FilmRupture, SolverError, format_time_s
from ..film import FilmState
from ..integrate import AdaptiveBackwardEuler, quadratic_extrapolation_weights
from ..reynolds.transient import StepSolveError, TransientFilmStep
from .massless import MasslessDynamics

__all__ = ["MasslessElasticDynamics"]

#: Newton iterations on the head position per step before the step is rejected
MAX_NEWTON = 12
#: a Newton step that reduces the balance residual by less than this factor refreshes dF/de
#: (otherwise dF/de is Broyden-updated from the step)
SLOW_NEWTON = 0.5
#: second-order BDF in the film (False: backward Euler throughout)
BDF2 = True
#: the step's pressure and head position in one balanced solve (the force balance as the
#: constraint of the complementarity problem, TransientFilmStep.solve_balanced); False: the
#: Newton iteration on e around the film solve (the reference; the mixed step always)
BALANCED_STEP = True
#: the balanced step starts from the cavitated set of the signed pressure field extrapolated
#: in time (False: the set of the extrapolated pressure, p <= 0)
PREDICT_SET = True
#: relative PCG tolerance of the first solve of a step (at the predicted head position: its
#: balance residual, ~1e-3 of the load, is far above what this tolerance changes)
PREDICTOR_TOL = 1e-4
#: relative residual (of the right-hand side's 2-norm) to which each step's complementarity
#: problem is solved (TransientFilmStep.cg_tol; the class default is 1e-7). The force balance
#: is the solve's constraint and holds exactly at any tolerance; this one sets how well the
#: pressure field (and the cavitated set, whose nodes are freed by a residual above it) is
#: resolved. Over the main job's first 1.2 s at 128 x 128 (goenka-booker, docs/bench_gait.md,
#: session 11): 1e-7, 1e-6, 1e-5, 1e-4 give 4 726, 3 809, 2 898, 2 268 CG iterations and
#: 1 309, 1 300, 1 230, 1 131 active-set passes; hmin, pmax and the mean friction the same to
#: 2e-6 down to 1e-5, to 7e-6 at 1e-4
STEP_CG_TOL = 1e-5


def shear_force(r):
    """The tangential force of a FilmResult on the head (N): fluid shear and the asperities'
    boundary friction (zero without asperities)."""
    return r.friction_N + r.contact_friction_N


class MasslessElasticDynamics(MasslessDynamics):
    """dynamics.mode = "massless" with a deformation model other than "none" (selected by
    MasslessDynamics.create); y = e (m, grid frame)."""

    def __init__(self, *a):
        super().__init__(*a)
        s = self.solver
        self.step_solver = self.make_step(s)
        n0 = self.step_solver.n0
        self._p_acc = np.zeros(n0)     # accepted pressure (Pa, finest nodes)
        self._p_new = np.zeros(n0)     # the tentative step's
        self._v_acc = np.zeros(3)      # accepted head velocity (m/s)
        self._t_acc = None             # time of the accepted state (None: not started)
        self._e_acc = np.zeros(3)
        self._fric_acc = np.zeros(3)   # friction force of the accepted film (N)
        self._fric_prev = np.zeros(3)  # and of the state before it, at _t_prev (s)
        self._t_prev = None
        self._J = None                 # dF/de (N/m) of the step's pressure force, kept between steps
        self._pending = None           # (t, e, v, result, load) of the tentative step
        # BDF2: the state before the accepted one (e m, p Pa, film h m) and the accepted film
        self._e_old = np.zeros(3)
        # and the one before that (t s, e m, friction N): the quadratic predictors
        self._t_old2 = None
        self._e_old2 = np.zeros(3)
        self._fric_old2 = np.zeros(3)
        self._p_old, self._h_old, self._h_acc, self._h_new, self._p_x, self._scratch = (np.zeros(n0) for _ in range(6))
        self._n_acc = 0                # accepted steps (BDF2 from the third)
        self.order = 1                 # order of the last tentative step (read by the integrator)
        self.bdf = (1.0, 1.0, 0.0)
        self._w0 = np.zeros(n0)
        # the signed pressure field of the last accepted balanced steps (Pa: p where the film
        # carries, r / M_kk < 0 where cavitated; TransientFilmStep.signed_field): extrapolated
        # in time, the next step's cavitated set; _phi_steps counts the accepted steps that have one
        self._phi_acc, self._phi_old, self._phi_new, self._phi_x = (np.zeros(n0) for _ in range(4))
        self._phi_steps = 0
        self.step_newton_iterations = 0

    def make_step(self, solver):
        """The implicit film step (hipmj.dynamics.massless_mixed adds the asperities)."""
        return TransientFilmStep(solver, cg_tol=STEP_CG_TOL)

    def _prepare_step(self, e, omega, p, dt, w):
        """The step's matrix at head position e and pressure p (the accepted state's, or with
        w = dt / dt_prev the BDF2 extrapolation to the step's end)."""
        self.step_solver.prepare(e, self._v_acc, omega, p, dt)

    def _deformation_load(self, p):
        """The pressure the surfaces deform under (Pa): the fluid's p."""
        return p

    def make_integrator(self, control):
        return AdaptiveBackwardEuler(self, self.n, control, on_reject=self.on_reject)

    # ---------------------------------------------------------------- the start
    def _start(self, t, e):
        """The accepted state at the run's start: the steady EHL film at e (no squeeze)
        where it exists, else the undeformed film (p = 0)."""
        s = self.solver
        omega = self.loading.omega(t)
        load = self.loading.load(t)
        try:
            r = s.solve(FilmState(e, np.zeros(3), omega), warm=False, tol=self.cfg.solver.tol)
            np.copyto(self._p_acc, s.pressure.ravel())
        except (SolverError, FilmRupture):   # no steady film at e: start undeformed
            self._p_acc[:] = 0.0
            r = self._result(t, e, np.zeros(3), omega, self._p_acc)
        self.film_solves += 1
        self._t_acc = t
        self._e_acc[:] = e
        self._v_acc[:] = 0.0
        self._fric_acc[:] = shear_force(r)
        np.copyto(self._h_acc, self.solver.film.h_node[:self.step_solver.n0])
        self._write_model(t, e, self._v_acc, r, load, omega)
        self.record_accepted(t, e, self._v_acc, r, load)

    def _result(self, t, e, v, omega, p):
        """The FilmResult of pressure p (Pa) at state (e, v, omega) (TransientFilmStep.film_result
        with the surfaces deformed by `_deformation_load`)."""
        T = self.step_solver
        return T.film_result(e, v, omega, p, self._deformation_load(p))

    def _write_model(self, t, e, v, r, load, omega):
        hip = self.hip
        hip.set_rotation(self.loading.quaternion(t), omega)
        hip.set_translation(e, v)
        hip.set_wrench(r.total_N + load, r.friction_torque_Nm)
        hip.time = t

    # ---------------------------------------------------------------- one step
    def implicit_step(self, t, y, h):
        if self._t_acc is None:
            self._start(t, y)
        self._apply_pending()
        T = self.step_solver
        t1 = t + h
        omega = self.loading.omega(t1)
        load = self.loading.load(t1)
        f_ext = load + self.m * self.g_grid
        tol = self.cfg.integrator.balance_rtol * max(float(np.linalg.norm(f_ext)), 1e-9)
        first = self._t_prev is None       # the consistent initialisation (AdaptiveBackwardEuler)
        # BDF2 from the third step on (the first is the initialisation, the second has no
        # consistent previous film): dh/dt ~ (a0 h_{n+1} - a1 h_n + a2 h_{n-1}) / h, the
        # coefficients and the wedge on the film extrapolated linearly to t + h (second order)
        bdf2 = BDF2 and self._n_acc >= 2 and self._t_prev is not None and self._t_acc > self._t_prev
        if bdf2:
            w = h / (self._t_acc - self._t_prev)
            a0, a1, a2 = (1.0 + 2.0 * w) / (1.0 + w), 1.0 + w, w * w / (1.0 + w)
            e_x = self._e_acc + w * (self._e_acc - self._e_old)
            np.multiply(self._p_old, w, out=self._scratch)
            np.multiply(self._p_acc, 1.0 + w, out=self._p_x)
            self._p_x -= self._scratch
            self._prepare_step(e_x, omega, self._p_x, h / a0, w)
            # the reference film (a1 h_n - a2 h_{n-1}) / a0 in place of h_n
            np.multiply(self._h_old, a2 / a0, out=self._scratch)
            np.multiply(self._h_acc, a1 / a0, out=T.h_prev)
            T.h_prev -= self._scratch
            self.bdf = (a0, a1, a2)
        else:
            self._prepare_step(self._e_acc, omega, self._p_acc, h, None)
            self.bdf = (1.0, 1.0, 0.0)
        self.order = 2 if bdf2 else 1
        p = self._p_new
        np.copyto(p, self._p_x if bdf2 else self._p_acc)     # the warm start: p extrapolated in time
        # the predictor of e and the friction force of the step (it changes by ~1e-4 of the
        # load per step, more than the balance tolerance; the step's own friction follows):
        # quadratic through the last three accepted states once they follow the
        # initialisation (the balance residual at the predicted e is ~10x smaller than at the
        # linear one, and Newton needs one solve less per step), before that linear
        e = self._e_acc + h * self._v_acc
        fric = self._fric_acc.copy()
        if self._n_acc >= 3 and self._t_old2 is not None and self._t_prev > self._t_old2:
            l0, l1, l2 = quadratic_extrapolation_weights(h, self._t_acc - self._t_prev, self._t_prev - self._t_old2)
            e = l0 * self._e_acc + l1 * self._e_old + l2 * self._e_old2
            fric = l0 * self._fric_acc + l1 * self._fric_prev + l2 * self._fric_old2
        elif self._t_prev is not None and self._t_acc > self._t_prev:
            fric += (h / (self._t_acc - self._t_prev)) * (self._fric_acc - self._fric_prev)
        if BALANCED_STEP and T.BALANCED:
            predicted = None
            if bdf2 and PREDICT_SET and self._phi_steps >= 2:
                np.multiply(self._phi_old, w, out=self._scratch)
                np.multiply(self._phi_acc, 1.0 + w, out=self._phi_x)
                self._phi_x -= self._scratch
                predicted = self._phi_x
            return self._balanced_step(t1, h, first, fric, f_ext, omega, load, p, tol, predicted)
        if self._J is None:
            T.solve(e, p)
            self._J = T.force_jacobian()
            self.jacobian_refreshes += 1
        res_prev = math.inf
        R_prev = de = None
        for k in range(MAX_NEWTON):
            # inexact Newton: the predictor's solve only starts the iteration (its residual is
            # ~1e-3 of the load), so it is solved to PREDICTOR_TOL; the others to cg_tol
            T.solve(e, p, PREDICTOR_TOL if k == 0 else None)
            self.film_solves += 1
            R = T.pressure_force(p) + fric + f_ext
            rn = float(np.linalg.norm(R))
            if de is not None and R_prev is not None:
                # Broyden's update of dF/de from the step just taken (the pressure force is
                # piecewise affine in e: exact while the cavitated set holds)
                self._J += np.outer(R - R_prev - self._J @ de, de) / float(de @ de)
            if rn <= tol:
                # the initialisation's jump is not a velocity: the head starts at rest there;
                # else the method's own derivative of e
                a0, a1, a2 = self.bdf
                v = np.zeros(3) if first else (a0 * e - a1 * self._e_acc + a2 * self._e_old) / h
                r = self._result(t1, e, v, omega, p)
                np.copyto(self._h_new, self.solver.film.h_node[:T.n0])
                R_full = r.total_N + f_ext
                if float(np.linalg.norm(R_full)) <= tol:
                    self._pending = (t1, e.copy(), v, r, load, omega)
                    self.step_newton_iterations += k + 1
                    return e
                fric = shear_force(r)      # the step's own friction: balance again
                R_prev = de = None
                res_prev = math.inf
                continue
            if rn > SLOW_NEWTON * res_prev:
                self._J = T.force_jacobian()
                self.jacobian_refreshes += 1
            res_prev = rn
            R_prev = R
            de = -np.linalg.solve(self._J, R)
            e = e + de
        raise StepSolveError(f"massless elastic force balance did not converge at t = {format_time_s(t1)} "
                             f"in {MAX_NEWTON} Newton iterations (residual {rn:.3e} N, tolerance {tol:.3e} N)")

    def _balanced_step(self, t1, h, first, fric, f_ext, omega, load, p, tol, predicted):
        """The step's pressure and head position in one solve (TransientFilmStep.solve_balanced:
        the force balance as the constraint of the complementarity problem, e its multiplier),
        repeated with the step's own friction until the whole balance holds."""
        T = self.step_solver
        for k in range(MAX_NEWTON):
            e = T.solve_balanced(-(fric + f_ext), p, predicted=predicted if k == 0 else None)
            self.film_solves += 1
            T.signed_field(p, self._phi_new)
            a0, a1, a2 = self.bdf
            v = np.zeros(3) if first else (a0 * e - a1 * self._e_acc + a2 * self._e_old) / h
            r = self._result(t1, e, v, omega, p)
            R_full = r.total_N + f_ext
            if float(np.linalg.norm(R_full)) <= tol:
                np.copyto(self._h_new, self.solver.film.h_node[:T.n0])
                self._pending = (t1, e.copy(), v, r, load, omega)
                self.step_newton_iterations += k + 1
                return e
            fric = shear_force(r)
        raise StepSolveError(f"massless elastic force balance did not converge at t = {format_time_s(t1)} "
                             f"in {MAX_NEWTON} friction updates (residual {float(np.linalg.norm(R_full)):.3e} N, "
                             f"tolerance {tol:.3e} N)")

    def commit(self):
        t1, e, v, r, load, omega = self._pending
        np.copyto(self._p_old, self._p_acc)
        np.copyto(self._h_old, self._h_acc)
        self._t_old2 = self._t_prev
        self._e_old2[:] = self._e_old
        self._fric_old2[:] = self._fric_prev
        self._e_old[:] = self._e_acc
        np.copyto(self._p_acc, self._p_new)
        np.copyto(self._h_acc, self._h_new)
        if BALANCED_STEP and self.step_solver.BALANCED:
            np.copyto(self._phi_old, self._phi_acc)
            np.copyto(self._phi_acc, self._phi_new)
            self._phi_steps += 1
        self._n_acc += 1
        self._t_prev = self._t_acc
        self._fric_prev[:] = self._fric_acc
        self._t_acc = t1
        self._e_acc[:] = e
        self._v_acc[:] = v
        self._fric_acc[:] = shear_force(r)
        self._write_model(t1, e, v, r, load, omega)
        self._pending = ("accepted",) + self._pending

    def _apply_pending(self):
        """The record of the last accepted state (read by the run loop after the next step)."""
        if self._pending is not None and self._pending[0] == "accepted":
            _, t1, e, v, r, load, omega = self._pending
            self._pending = None
            self.record_accepted(t1, e, v, r, load)

    def rhs(self, t, y, stage):
        """Only the run loop's final record: the accepted state (no solve)."""
        if self._t_acc is None:
            self._start(t, y)
        self._apply_pending()
        self._dy[:] = self._v_acc
        return self._dy

    def on_reject(self):
        self.hip.set_state(self._mj_accepted)
        self._pending = None if self._pending is None or self._pending[0] != "accepted" else self._pending

    def accepted_field(self) -> np.ndarray:
        return self._p_acc.reshape(self.solver.pressure.shape)

    def accepted_film(self) -> np.ndarray:
        return self._h_acc

    # ---------------------------------------------------------------- checkpoints
    def checkpoint_state(self):
        d = super().checkpoint_state()
        d.update(p_acc=self._p_acc.copy(), v_acc=self._v_acc.copy(), e_acc=self._e_acc.copy(),
                 t_acc=-math.inf if self._t_acc is None else self._t_acc, fric_acc=self._fric_acc.copy(),
                 t_prev=-math.inf if self._t_prev is None else self._t_prev, fric_prev=self._fric_prev.copy(),
                 J_e=np.zeros((0, 0)) if self._J is None else self._J.copy(),
                 step_newton_iterations=self.step_newton_iterations, e_old=self._e_old.copy(),
                 p_old=self._p_old.copy(), h_old=self._h_old.copy(), h_acc=self._h_acc.copy(), n_acc=self._n_acc,
                 t_old2=-math.inf if self._t_old2 is None else self._t_old2, e_old2=self._e_old2.copy(),
                 fric_old2=self._fric_old2.copy(), phi_acc=self._phi_acc.copy(), phi_old=self._phi_old.copy(),
                 phi_steps=self._phi_steps)
        return d

    def restore_state(self, d):
        super().restore_state(d)
        self._p_acc[:] = d["p_acc"]
        self._v_acc[:] = d["v_acc"]
        self._e_acc[:] = d["e_acc"]
        t = float(d["t_acc"])
        self._t_acc = None if t == -math.inf else t
        self._fric_acc[:] = d["fric_acc"]
        t = float(d["t_prev"])
        self._t_prev = None if t == -math.inf else t
        self._fric_prev[:] = d["fric_prev"]
        self._J = None if d["J_e"].size == 0 else np.array(d["J_e"])
        self.step_newton_iterations = int(d["step_newton_iterations"])
        self._e_old[:] = d["e_old"]
        self._p_old[:] = d["p_old"]
        self._h_old[:] = d["h_old"]
        self._h_acc[:] = d["h_acc"]
        self._n_acc = int(d["n_acc"])
        t = float(d.get("t_old2", -math.inf))    # (absent in a checkpoint of an older version)
        self._t_old2 = None if t == -math.inf else t
        self._e_old2[:] = d.get("e_old2", self._e_old)
        self._fric_old2[:] = d.get("fric_old2", self._fric_prev)
        # the set predictor's fields (absent in an older checkpoint: the next two steps start
        # from the set of the extrapolated pressure; the solution is the same to the solver's
        # tolerance, only its cost differs)
        self._phi_steps = int(d.get("phi_steps", 0))
        if "phi_acc" in d:
            self._phi_acc[:] = d["phi_acc"]
            self._phi_old[:] = d["phi_old"]
        if self._t_acc is not None:
            # the record of the accepted state, recomputed from it exactly as commit() had it
            t, e, v = self._t_acc, self._e_acc.copy(), self._v_acc.copy()
            omega = self.loading.omega(t)
            r = self._result(t, e, v, omega, self._p_acc)
            self._pending = ("accepted", t, e, v, r, self.loading.load(t), omega)

    def counters(self) -> dict:
        T = self.step_solver
        return dict(step_newton_iterations=self.step_newton_iterations, jacobian_refreshes=self.jacobian_refreshes,
                    cg_iterations=T.cg_iterations, active_set_iterations=T.active_set_iterations)
