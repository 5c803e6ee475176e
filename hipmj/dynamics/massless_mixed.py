"""The massless mode on elastic rough surfaces: transient EHL with Greenwood-Tripp asperities.

hipmj.dynamics.massless_ehl with the film step of hipmj.reynolds.transient_mixed: the
surfaces deform under the fluid and the asperity pressure together, h = c - e . e_r +
K (p + p_a(h)), and the force balance counts both (F_pressure(p + p_a) + fluid shear +
boundary friction mu_boundary p_a + load + m g = 0; the records' fluid_N, friction_N,
contact_N and the asperity load from the film integrals of hipmj.contact). The accepted
state carries the asperity field p_a beside p (its BDF2 extrapolation with p's); the
boundary friction enters the balance lagged by one Newton round, like the fluid shear.
"""
from __future__ import annotations

import numpy as np

from ..contact import asperity_model
from ..reynolds.transient_mixed import MixedFilmStep
from .massless_ehl import STEP_CG_TOL, MasslessElasticDynamics

__all__ = ["MasslessMixedDynamics"]


class MasslessMixedDynamics(MasslessElasticDynamics):
    """dynamics.mode = "massless" on elastic surfaces with contact.model = "greenwood-tripp"."""

    def __init__(self, *a):
        super().__init__(*a)
        n0 = self.step_solver.n0
        self._a_acc, self._a_old, self._a_x, self._load_w = (np.zeros(n0) for _ in range(4))

    def make_step(self, solver):
        return MixedFilmStep(solver, asperity_model(self.cfg), cg_tol=STEP_CG_TOL)   # the smooth step's tolerance

    def _prepare_step(self, e, omega, p, dt, w):
        if w is None:
            a = self._a_acc
        else:       # the BDF2 extrapolation of the asperity field, as p's
            np.multiply(self._a_old, -w, out=self._a_x)
            np.multiply(self._a_acc, 1.0 + w, out=self._load_w)
            self._a_x += self._load_w
            a = self._a_x
        self.step_solver.prepare(e, self._v_acc, omega, p, dt, a)

    def _deformation_load(self, p):
        return np.add(p, self.step_solver.a, out=self._load_w)

    def _start(self, t, e):
        super()._start(t, e)
        # the start's asperity field: the Greenwood-Tripp pressure of its film
        T = self.step_solver
        h = self.solver.film.h_node[:T.n0]
        self._a_acc[:] = T.gt.pressure_Pa(h)
        T.a[:] = self._a_acc

    def commit(self):
        np.copyto(self._a_old, self._a_acc)
        np.copyto(self._a_acc, self.step_solver.a)
        super().commit()

    def checkpoint_state(self):
        d = super().checkpoint_state()
        d.update(a_acc=self._a_acc.copy(), a_old=self._a_old.copy())
        return d

    def restore_state(self, d):
        self._a_acc[:] = d["a_acc"]
        self._a_old[:] = d["a_old"]
        self.step_solver.a[:] = self._a_acc
        super().restore_state(d)

    def counters(self) -> dict:
        c = super().counters()
        T = self.step_solver
        c.update(asperity_linearisations=T.linearisations)
        return c
