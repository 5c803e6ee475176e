"""The dynamics-mode interface and its registry.

A dynamics mode turns the coupled problem into y' = rhs(t, y, stage) for the adaptive
Cash-Karp integrator: it declares its state size `n`, its absolute tolerances `atol()`,
how the initial head state becomes y (`initial_state`), the right-hand side (`rhs`, one
film solve or force balance per stage), and what it reports (`counters`). The shared
machinery lives here: one warm-start pressure field per Cash-Karp stage (Fig. 4 of the
paper) with rollback on a rejected step, the rupture check, the record of the accepted
state (`record_accepted`, the one place a record is filled), and checkpoints.

A new mode is a subclass registered with `register_dynamics_mode`; its class attributes
`name`, `description`, `film_tol_default` (the film solver's tolerance inside a run when
integrator.film_tol is unset) and `needs_squeeze` are what config validation, the CLI and
the run read. Everything is SI and in the cup grid frame.
"""
from __future__ import annotations

import contextlib
import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from ..contact.regime import composite_roughness_m
from ..errors import FilmRupture, SolverError, format_time_s
from ..film import FilmResult, FilmSolver, FilmState
from ..model import HipModel
from ..records import StageRecord
from ..registry import Registry
from ..reynolds import kernels as K

__all__ = ["DYNAMICS_MODES", "DynamicsMode", "register_dynamics_mode", "THIN_FILM_FACTOR"]

#: the thin-film zone of an elastic run: the nodes where h < THIN_FILM_FACTOR hmin (h doubles
#: there, as at the rigid measure's half-width sqrt(2 hmin / |e|))
THIN_FILM_FACTOR = 2.0

#: dynamics mode name -> DynamicsMode subclass (`dynamics.mode`)
DYNAMICS_MODES: Registry[type] = Registry("dynamics mode", "dynamics.mode")


def register_dynamics_mode(cls):
    """Class decorator: register a DynamicsMode subclass under its `name`."""
    return DYNAMICS_MODES.register(cls.name, cls, description=cls.description)


class DynamicsMode(ABC):
    """One way of moving the head; see the module docstring for the contract."""

    name: ClassVar[str]
    description: ClassVar[str]
    #: integrator.film_tol when unset (docs/architecture.md, "Film tolerance")
    film_tol_default: ClassVar[float]
    #: the mode cannot run without the squeeze term dh/dt in the Reynolds equation
    needs_squeeze: ClassVar[bool] = False
    #: size of the integrated state y
    n: ClassVar[int]

    def __init__(self, cfg, loading, solver: FilmSolver, hip: HipModel):
        self.cfg = cfg
        self.loading = loading
        self.solver = solver
        self.hip = hip
        self.m = hip.head_mass()
        self.g_grid = np.array(hip.gravity)
        self.film_floor_m = solver.film_floor_m   # the film the Reynolds equation sees is floored there (m)
        shape = solver.pressure.shape
        self._bank = np.zeros((6,) + shape)   # warm start per Cash-Karp stage: its newest field (Pa)
        self._bank_ok = np.zeros(6, bool)
        self._bank_t = np.full(6, -math.inf)  # the simulated time (s) of each
        self._prev = np.zeros((6,) + shape)   # the field before it at the same stage, earlier time
        self._prev_t = np.full(6, -math.inf)
        self._prev_ok = np.zeros(6, bool)
        b, geo = cfg.bearing, cfg.geometry
        self.record = StageRecord(sigma_m=composite_roughness_m(b.head_Rq_m, b.cup_Rq_m),
                                  head_radius_m=geo.Rc_m - geo.c_m)
        self.film_solves = 0
        self.last_failure: Exception | None = None
        self.last_film: FilmResult | None = None
        self.tight = False        # film solves at solver.tol instead of integrator.film_tol
        self.tightened = 0
        self._mj_accepted = np.zeros(hip.state_size)   # MuJoCo state at the accepted point
        # the thinnest deformed film of the run so far (elastic surfaces only; rigid runs skip it):
        # hmin (m), t (s), zone widths along theta and phi (node spacings, `K.thin_film_width`)
        self._elastic = solver.elastic
        self._thinnest = np.array([math.inf, math.nan, math.nan, math.nan])

    # ---------------------------------------------------------------- the interface
    @abstractmethod
    def atol(self) -> np.ndarray:
        """Absolute tolerance per component of y."""

    @abstractmethod
    def initial_state(self, e0, v0) -> np.ndarray:
        """y at the start from the head's eccentricity e0 (m) and velocity v0 (m/s)."""

    @abstractmethod
    def rhs(self, t: float, y: np.ndarray, stage: int) -> np.ndarray:
        """dy/dt at Cash-Karp stage `stage`; at stage 0 (the accepted state) it also fills
        `record` (`record_accepted`). A failing later stage returns NaN (the step is
        rejected and retried smaller); a failure at stage 0 raises."""

    @abstractmethod
    def counters(self) -> dict:
        """The mode's own counts for the run summary."""

    @classmethod
    def create(cls, cfg, loading, solver: FilmSolver, hip: HipModel) -> "DynamicsMode":
        """The mode object for a run (a mode may pick a variant from the solver, e.g. the
        massless mode's transient-EHL variant on elastic surfaces)."""
        return cls(cfg, loading, solver, hip)

    def make_integrator(self, control):
        """The time integrator of the mode: adaptive Cash-Karp over `rhs` (hipmj.integrate)."""
        from ..integrate import AdaptiveCashKarp
        return AdaptiveCashKarp(self.rhs, self.n, control, on_reject=self.on_reject)

    def context(self):
        """Context manager held around the whole run (e.g. a MuJoCo control callback)."""
        return contextlib.nullcontext()

    def h_cap(self, t, y) -> float:
        """Largest step the mode allows from (t, y), s."""
        return math.inf

    # ---------------------------------------------------------------- shared machinery
    def film(self, t, e, v, omega, stage, tol=None) -> FilmResult:
        """The film at stage `stage` of the step at time t (tol: overrides the run's film tolerance)."""
        s = self.solver
        warm = self.cfg.integrator.warm_start
        if self.warm_field(t, stage, s.pressure):
            s.has_solution = True
        if self.tight:
            tol = self.cfg.solver.tol
        try:
            r = s.solve(FilmState(e, v, omega), warm=warm, tol=tol)
        except SolverError:
            self.film_solves += 1
            r = s.solve(FilmState(e, v, omega), warm=False, tol=tol)  # one cold retry (full multigrid)
        self.film_solves += 1
        self.keep_field(t, stage, s.pressure)
        self.last_film = r
        return r

    def warm_field(self, t, stage, out) -> bool:
        """The warm start of stage `stage` at time t written into `out` (Pa, the finest nodes,
        shaped as the solver's pressure): that stage's newest field, extrapolated linearly in
        time through its last two (integrator.warm_extrapolation), or stage 0's after a
        rejection. False (out untouched) with integrator.warm_start = false or no field yet."""
        it = self.cfg.integrator
        slot = stage if self._bank_ok[stage] else 0
        if not (it.warm_start and self._bank_ok[slot]):
            return False
        t1, t2 = self._bank_t[slot], self._prev_t[slot]
        if it.warm_extrapolation and slot == stage and self._prev_ok[slot] and t > t1 > t2:
            # linear in time through this stage's last two fields, at most two of their
            # spacings ahead (a long step after short ones must not overshoot)
            K.extrapolate_field(self._bank[slot], self._prev[slot], min((t - t1) / (t1 - t2), 2.0), out)
        else:
            np.copyto(out, self._bank[slot])
        return True

    def keep_field(self, t, stage, field) -> None:
        """Keep `field` (Pa, finest nodes, shaped as the solver's pressure), solved at time t,
        as stage `stage`'s newest warm start (its older one becomes the previous field)."""
        if self._bank_ok[stage] and t > self._bank_t[stage]:
            # time moved on at this stage: its newest field becomes the previous one
            np.copyto(self._prev[stage], self._bank[stage])
            self._prev_t[stage] = self._bank_t[stage]
            self._prev_ok[stage] = True
        elif not self._bank_ok[stage]:
            self._prev_ok[stage] = False   # after a rejection: no consistent pair to extrapolate from
        np.copyto(self._bank[stage], field)
        self._bank_t[stage] = t
        self._bank_ok[stage] = True

    def accepted_field(self) -> np.ndarray:
        """The pressure field (Pa, nodes of the finest grid) at the accepted state: stage 0's
        warm start (a view; copy it to keep it)."""
        return self._bank[0]

    def record_accepted(self, t, e, v, r: FilmResult, load) -> None:
        """At stage 0: remember the MuJoCo state a rejected step restores, stop on a
        rupture, and fill the record of the accepted state."""
        self.hip.get_state(out=self._mj_accepted)   # mj_getState
        self.rupture_check(t, r, e)
        self.record.fill(t, e, v, r, load)
        if self._elastic and r.hmin_m < self._thinnest[0]:
            g = self.solver.grid
            hm, _, _, wi, wj = K.thin_film_width(0, int(g.ni[0]), int(g.nj[0]), self.accepted_film(),
                                                 THIN_FILM_FACTOR)
            self._thinnest[:] = (hm, t, wi, wj)

    def accepted_film(self) -> np.ndarray:
        """The film h (m, nodes of the finest grid, flat) at the accepted state, with the
        surfaces' deformation: the solver's film at stage 0 (a mode whose solver moves on
        before `record_accepted` keeps its own copy and overrides this)."""
        g = self.solver.grid
        return self.solver.film.h_node[: int(g.ni[0] * g.nj[0])]

    def thinnest_film(self) -> dict | None:
        """The run's thinnest deformed film (elastic surfaces; None on rigid ones or before the
        first record): hmin_m, t_s, the widths of the zone h < THIN_FILM_FACTOR hmin around its
        thinnest node along theta and phi (node spacings) and the narrower of the two
        (`K.thin_film_width`), measured on the film of the accepted state with the thinnest film
        (each record is filled in `record_accepted`; the width is computed only when hmin falls
        to a new low, so a run pays one O(nodes) kernel call per new minimum). After a rupture
        this can be the last accepted state, whose record the series lacks (the step after it
        failed)."""
        hm, t, wi, wj = (float(x) for x in self._thinnest)
        if not self._elastic or not math.isfinite(hm):
            return None
        return dict(hmin_m=hm, t_s=t, width_theta_cells=wi, width_phi_cells=wj, width_cells=min(wi, wj))

    def on_reject(self):
        # roll MuJoCo back to the accepted state (mj_setState) and the warm starts of
        # stages 1..5 back to the accepted state's field (stage 0's)
        self.hip.set_state(self._mj_accepted)
        self._bank_ok[1:6] = False

    def rupture_check(self, t, r: FilmResult, e):
        if self.cfg.contact.model != "none":
            return   # the asperities carry the load; the film solver stops deeper penetration
        if r.hmin_m < self.cfg.integrator.rupture_hmin_m:
            raise FilmRupture(f"film rupture at t = {format_time_s(t)}: hmin = {r.hmin_m * 1e9:.3f} nm < "
                              f"integrator.rupture_hmin_m = {self.cfg.integrator.rupture_hmin_m * 1e9:.3g} nm, "
                              f"e = {np.round(e * 1e6, 5)} um (grid frame)", time_s=t, state=e.copy())

    def failed_stage(self, ex: Exception, dy: np.ndarray) -> np.ndarray:
        """A later stage failed: remember why and return NaN, which makes the integrator
        reject the step and retry it smaller."""
        self.last_failure = ex
        dy[:] = np.nan
        return dy

    # ---------------------------------------------------------------- checkpoints
    def checkpoint_state(self) -> dict:
        """Everything a resumed run needs to repeat this one bit for bit: warm starts,
        the solver workspace, counters, MuJoCo state."""
        return dict(bank=self._bank.copy(), bank_ok=self._bank_ok.copy(), bank_t=self._bank_t.copy(),
                    prev=self._prev.copy(), prev_t=self._prev_t.copy(), prev_ok=self._prev_ok.copy(),
                    film_solves=self.film_solves,
                    p_work=self.solver.p.copy(), has_solution=self.solver.has_solution,
                    mj_state=self.hip.get_state(), thinnest=self._thinnest.copy())

    def restore_state(self, d: dict):
        self._bank[:] = d["bank"]
        self._bank_ok[:] = d["bank_ok"]
        self._bank_t[:] = d["bank_t"]
        self._prev[:] = d["prev"]
        self._prev_t[:] = d["prev_t"]
        self._prev_ok[:] = d["prev_ok"]
        self.film_solves = int(d["film_solves"])
        self.solver.p[:] = d["p_work"]
        self.solver.has_solution = bool(d["has_solution"])
        self.hip.set_state(d["mj_state"])
        if "thinnest" in d:   # checkpoints written before it was tracked start the tracking afresh
            self._thinnest[:] = d["thinnest"]
