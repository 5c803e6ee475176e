"""The steady elastic film by pseudo-transient continuation: implicit film steps with a
growing step size until the step no longer changes the film.

The steady coupled EHL problem (hipmj.reynolds.ehl: A(h) p = f0(h), h = c - e . e_r + K p,
p >= 0) is the fixed point of the backward-Euler film step of the massless mode
(hipmj.reynolds.transient.TransientFilmStep, its public prepare / solve / force_jacobian /
pressure_force):

    A(h_k) p_{k+1} + S (h(e, p_{k+1}) - h_k) / dt_k = f0(h_k),   p_{k+1} >= 0

(a steady film solves the step at any dt: the squeeze term vanishes). The step is an SPD
complementarity problem for every dt, so where the FAS cycle's relaxation fails (Venner's
epsilon << 1: synovial viscosity, slow rotation; Moes' M of hundreds) the continuation
still converges. The step size follows switched evolution relaxation (Mulder & van Leer):

    dt_{k+1} = dt_k * clip(r_k / r_{k+1}, SER_MIN, SER_MAX)

r_k the steady residual (the FAS solve's own measure: the 2-norm of the coupled
complementarity residual with w = K p recomputed, over the 2-norm of f0, EHLCycle.steady_residual)
after step k; a step that fails (PCG or active set), closes the film (h <= 0) or lets the
residual grow by more than REJECT_GROWTH is rejected and retried with dt / 4. The
continuation ends when r_k is below the solver tolerance.

Two problems:

* `film_at` (the `hipmj film` fallback): e fixed (m, grid frame); the step's squeeze term
  is that of the deformation alone.
* `balance` (the `hipmj equilibrium` steady load balance): every step also solves the
  force balance F_pressure(p_{k+1}) + F_friction + W = 0 for its head position e_{k+1}
  (a Newton on e around the step's solve, the massless mode's reference step, dF/de from force_jacobian,
  Broyden updates between refreshes; the friction lagged by one step and balanced again
  at the end), so the pseudo-time is the squeeze-film approach of the loaded head to its
  steady balance; it ends when the steady residual is below the solver tolerance and the
  force balance with the final friction holds to rtol of the load.

Start (`hertz_start`): the Hertz pressure of the load about the load line (E* of the
deformation operator where it has one) with the head placed so that the film's minimum is
a given film (Jin, Dowson & Fisher's), or the rigid gap at that film with p = 0.

Units SI; grid frame; the per-node work is in the transient step's and the EHL cycle's
numba kernels (this module only orchestrates steps).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import FilmRupture, SolverError
from .transient import TransientFilmStep

__all__ = ["PseudoTransient", "ContinuationError", "ContinuationResult", "hertz_start", "hertz_start_at",
           "film_at", "film_guess_m", "moes_M", "contact_groups", "START_FILM_FACTOR"]

#: the continuation starts from the Hertz pressure with the film minimum at this multiple of
#: Jin, Dowson & Fisher's hmin (the balance, hipmj.equilibrium, and the film at a given head
#: position, `film_at`; measured, mom, 0.01 Pa s, 500 N, 64 x 64: from 1x the film closes at
#: the outlet node on the way and the continuation gives up; from 3x and 10x it reaches the
#: same film, hmin 25.29 nm)
START_FILM_FACTOR = 3.0
#: hertz_start_at: the bracket of the load (N) searched for the Hertz start at a given head
#: position, and the relative width of the bracket where the bisection stops
START_LOAD_RANGE_N = (1e-3, 1e6)
START_LOAD_RTOL = 1e-3

#: first pseudo-time step (s): small against the squeeze-film time of a deformed contact
#: (~1e2 s for metal-on-metal at 0.5 Pa s, ~0.5 s at 0.0025 Pa s), large against nothing
DT0_S = 1e-4
#: growth of the step size per accepted step times the residual ratio (switched evolution
#: relaxation with a base growth: the residual of the squeeze-film transient falls slowly at
#: small dt, r_k / r_{k+1} ~ 1), and the bounds of the factor
GROWTH = 2.0
SER_MIN, SER_MAX = 0.5, 4.0
#: the largest step as a Courant number of the wedge, max |U| dt / (Rc min(dtheta, dphi)):
#: the step lags the wedge term (explicit in h), unstable beyond about 1 (measured: mom,
#: 0.5 Pa s, 32 x 32: the head oscillates by 1 um at dt = 0.2-1 s, Courant 3-15)
COURANT = 0.5
#: a step (above DT0_S) whose steady residual grows by more than this factor is rejected
REJECT_GROWTH = 10.0
#: steps (accepted and rejected) before the continuation gives up
MAX_STEPS = 600
#: the continuation gives up when a rejection brings the step below DT0_S times this
DT_GIVE_UP = 1e-4
#: where it gives up (or runs out of steps) with the best steady residual at or below this,
#: it returns that state (stalled = True; its residual is reported): at synovial viscosity the
#: residual stalls at 1e-6-1e-5 and oscillates there (mom, 0.01 Pa s, 500 N, 64 x 64: hmin
#: 25.29 nm to 4 digits over the last 100 steps), the complementarity set flipping at the
#: outlet constriction
STALL_TOL = 1e-5
#: Newton iterations on e per step (balance) before the step is rejected
MAX_NEWTON = 12
#: relative PCG tolerance of a step's solve, against the target steady residual
STEP_TOL_FACTOR = 0.1


class ContinuationError(SolverError):
    """The pseudo-transient continuation did not reach the steady film."""


@dataclass(frozen=True)
class ContinuationResult:
    e_m: np.ndarray            # head position (m, grid frame)
    residual: float            # steady residual reached (EHLCycle.steady_residual)
    steps: int                 # accepted pseudo-time steps
    rejected: int              # rejected steps
    step_solves: int           # complementarity solves of the steps (Newton on e included)
    cg_iterations: int
    dt_final_s: float
    history: tuple             # steady residual after each accepted step
    stalled: bool = False      # True: the residual stalled above tol, at or below STALL_TOL


def contact_groups(solver, load_N, omega_radps):
    """(|W| (N), R (m), E* (Pa), u (m/s)) of the load and rotation on the solver's cup and
    deformation operator: R = R1 R2 / (R2 - R1), u = |omega x n| R1 / 2 with n along the
    load; None for an operator without E* (e.g. the constrained column) or without
    entrainment."""
    from ..elastic.formulas import entraining_speed, equivalent_radius
    W = np.asarray(load_N, float)
    Wn = float(np.linalg.norm(W))
    c, Rc = solver.geometry.c_m, solver.geometry.Rc_m
    Es = getattr(solver.deformation, "E_star_Pa", None)
    u = entraining_speed(float(np.linalg.norm(np.cross(np.asarray(omega_radps, float), W / Wn))), Rc - c)
    if Es is None or not u > 0.0:
        return None
    return Wn, equivalent_radius(Rc - c, Rc), float(Es), u


def film_guess_m(solver, load_N, omega_radps, fallback_rel: float = 0.01) -> float:
    """Jin, Dowson & Fisher's hmin (m) for the load (N) and rotation (rad/s)
    (`contact_groups`); fallback_rel times the clearance where those do not apply."""
    from ..elastic.formulas import jin_hmin
    grp = contact_groups(solver, load_N, omega_radps)
    if grp is None:
        return fallback_rel * solver.geometry.c_m
    Wn, R, Es, u = grp
    return jin_hmin(Wn, R, Es, solver.fluid.mu_Pas, u)


def moes_M(solver, load_N, omega_radps) -> float | None:
    """Moes' M of the load (N) and rotation (rad/s) (`contact_groups`; None where those do
    not apply)."""
    from ..elastic.formulas import moes_parameters
    grp = contact_groups(solver, load_N, omega_radps)
    if grp is None:
        return None
    Wn, R, Es, u = grp
    return moes_parameters(Wn, R, Es, solver.fluid.mu_Pas, u).M


def _hertz_field(solver, T, Wn, u):
    """(p (Pa), w (m)) at the finest nodes: the Hertz pressure of the load Wn (N) about the
    unit vector u on the deformation operator's E* (zero without one) and its deformation."""
    from ..elastic.formulas import equivalent_radius, hertz_contact
    c, Rc = solver.geometry.c_m, solver.geometry.Rc_m
    p = np.zeros(T.n0)
    w = np.zeros(T.n0)
    Es = getattr(solver.deformation, "E_star_Pa", None)
    if Es is not None:
        hz = hertz_contact(Wn, equivalent_radius(Rc - c, Rc), float(Es))
        chord = Rc * np.sqrt(np.maximum(0.0, 2.0 - 2.0 * (T.e_r @ u)))
        p = hz.p0_Pa * np.sqrt(np.maximum(0.0, 1.0 - (chord / hz.a_m) ** 2)) * T.interior
        solver.deformation.apply(0, p, w)
    return p, w


def _start_distance(solver, T, u, w, h_film_m):
    """The head's distance s (m) along u where h = c + w - s (u . e_r) has its minimum h_film_m."""
    cos_psi = T.e_r @ u
    pos = cos_psi > 1e-3
    return float(np.min((solver.geometry.c_m + w[pos] - h_film_m) / cos_psi[pos]))


def hertz_start(solver, load_N, h_film_m: float, step=None):
    """(e (m), p (Pa, finest nodes)) to start from: the Hertz pressure of |load| about the
    load line on the deformation operator's E* (the chord from the load line as the radius;
    R = R1 R2 / (R2 - R1)), the head on the load line where the film h = c - e . e_r + K p
    has its minimum h_film_m (m); an operator without E* (e.g. the constrained column): p =
    0 and the rigid gap's minimum h_film_m. step: the continuation's TransientFilmStep on
    this solver (its e_r and interior mask; made here if None)."""
    T = TransientFilmStep(solver) if step is None else step
    W = np.asarray(load_N, float)
    Wn = float(np.linalg.norm(W))
    u = W / Wn
    p, w = _hertz_field(solver, T, Wn, u)
    return _start_distance(solver, T, u, w, h_film_m) * u, p


def hertz_start_at(solver, e_m, omega_radps, factor: float = START_FILM_FACTOR, step=None):
    """p (Pa, finest nodes) to start the continuation at the given head position
    e_m (m, grid frame; `film_at`): the Hertz start (`hertz_start`) of the load W along e
    whose head position is e, i.e. the film minimum at `factor` times Jin, Dowson & Fisher's
    hmin of W (`film_guess_m`), found by bisection on log W in START_LOAD_RANGE_N (the start's
    |e| grows with W: the deformation grows, the film falls). Where even the smallest load
    puts the head beyond |e| (a thick film, |e| well inside the clearance): p = 0 (the rigid
    gap is open there). step: as in `hertz_start`."""
    e = np.asarray(e_m, float)
    en = float(np.linalg.norm(e))
    T = TransientFilmStep(solver) if step is None else step
    n0 = T.n0
    if en == 0.0:
        return np.zeros(n0)
    u = e / en

    def distance(Wn):
        p, w = _hertz_field(solver, T, Wn, u)
        return _start_distance(solver, T, u, w, factor * film_guess_m(solver, Wn * u, omega_radps)), p

    lo, hi = (math.log(x) for x in START_LOAD_RANGE_N)
    s_lo, p_lo = distance(math.exp(lo))
    if s_lo >= en:
        if en < solver.geometry.c_m:
            return np.zeros(n0)
        raise ContinuationError(f"no Hertz start at |e| = {en * 1e6:.6g} um: the smallest load "
                                f"{START_LOAD_RANGE_N[0]:g} N already puts the head at {s_lo * 1e6:.6g} um")
    s_hi, p_hi = distance(math.exp(hi))
    if s_hi < en:
        raise ContinuationError(f"no Hertz start at |e| = {en * 1e6:.6g} um: {START_LOAD_RANGE_N[1]:g} N puts "
                                f"the head only at {s_hi * 1e6:.6g} um")
    while hi - lo > START_LOAD_RTOL:
        mid = 0.5 * (lo + hi)
        s_mid, p_mid = distance(math.exp(mid))
        if s_mid < en:
            lo, p_lo = mid, p_mid
        else:
            hi = mid
    # the head at |e| sees the film above factor x hmin at this load
    return p_lo


def film_at(solver, state, tol: float | None = None, time_limit_s: float | None = None):
    """The steady elastic film at the head position state.e_m (m, grid frame) and angular
    velocity state.omega_radps (rad/s) by pseudo-transient continuation from
    `hertz_start_at` (no head-centre velocity: the steady film; no contact model: the
    continuation carries no asperity pressure). tol: the steady residual (default
    solver.options.tol). Returns the ContinuationResult; the workspace then holds the film
    (FilmSolver.result_of_fields). Raises ContinuationError."""
    if np.any(np.asarray(state.v_mps, float) != 0.0):
        raise ContinuationError("the pseudo-transient continuation solves the steady film: the head-centre "
                                f"velocity must be zero (got {np.asarray(state.v_mps, float)} m/s)")
    if solver.contact.model != "none":
        raise ContinuationError("the pseudo-transient continuation carries no asperity pressure: "
                                f"contact.model {solver.contact.model!r} needs the FAS solve")
    tol = solver.options.tol if tol is None else float(tol)
    pt = PseudoTransient(solver)
    p0 = hertz_start_at(solver, state.e_m, state.omega_radps, step=pt.step)
    return pt.run(state.e_m, state.omega_radps, p0, tol, time_limit_s=time_limit_s)


class PseudoTransient:
    """Pseudo-transient continuation to the steady elastic film on one FilmSolver workspace
    (its grid, film field, deformation operator and EHL cycle)."""

    def __init__(self, solver, dt0_s: float = DT0_S, max_steps: int = MAX_STEPS):
        if not solver.elastic:
            raise ValueError("the pseudo-transient continuation is for elastic surfaces")
        self.s = solver
        self.step = TransientFilmStep(solver)
        self.n0 = self.step.n0
        self.dt0_s = float(dt0_s)
        self.max_steps = int(max_steps)
        self._p = np.zeros(self.n0)
        self._p_acc = np.zeros(self.n0)

    # ------------------------------------------------------------------ pieces
    def steady_residual(self, e, omega, p) -> float:
        """The steady coupled residual of pressure p (Pa, finest nodes) at head position e,
        no squeeze (the FAS solve's measure); leaves the workspace's pressure, deformation
        and film at p (ready for FilmSolver.result_of_fields)."""
        s = self.s
        z = np.zeros(3)
        s.p[:self.n0] = p
        s.set_state(e, z, omega)
        s.deformation.apply(0, s.p[:self.n0], s.film.w[:self.n0])
        s.fill_film_and_velocities()
        return s.ehl_steady_residual(e, z)

    # ------------------------------------------------------------------ the continuation
    def run(self, e0, omega, p0, tol: float, load_N=None, rtol_N: float = 1e-6,
            time_limit_s: float | None = None, friction: bool = True):
        """Continue from (e0 (m), p0 (Pa, finest nodes)) to the steady film at angular
        velocity omega (rad/s, grid frame): at e0 fixed (load_N None) or at the force
        balance with load_N (N, grid frame, the external force on the head) to rtol_N of
        |load| (the film's friction included unless `friction` is False). Returns a ContinuationResult; the workspace then holds
        the steady film (FilmSolver.result_of_fields). Raises ContinuationError."""
        s, T = self.s, self.step
        t_start = time.perf_counter()
        omega = np.asarray(omega, float)
        z = np.zeros(3)
        e = np.array(e0, float)
        p_acc = self._p_acc
        p_acc[:] = p0
        balance = load_N is not None
        W = None if not balance else np.asarray(load_N, float)
        tol_N = 0.0 if not balance else rtol_N * float(np.linalg.norm(W))
        step_tol = STEP_TOL_FACTOR * tol
        fric = np.zeros(3)
        r_prev = self.steady_residual(e, omega, p_acc)
        balance_friction = balance and friction
        if balance_friction:
            fric = self._friction(fric)
        history = []
        g = s.grid
        umax = max(float(np.max(np.abs(s.ut_face[:self.n0]))), float(np.max(np.abs(s.up_face[:self.n0]))))
        dt_max = math.inf if umax == 0.0 else COURANT * s.geometry.Rc_m * min(float(g.dtheta[0]), float(g.dphi[0])) / umax
        dt = min(self.dt0_s, dt_max)
        steps = rejected = solves = 0
        cg0 = T.cg_iterations
        J = None
        p = self._p
        best = [math.inf, e.copy(), p_acc.copy()]   # the accepted state of the lowest residual
        closed = 0          # rejections because the film closed (h <= 0 at a node)
        failed = 0          # rejections because the step's solve failed
        last_failure = ""
        while True:
            if steps + rejected >= self.max_steps or dt < DT_GIVE_UP * self.dt0_s:
                if best[0] <= STALL_TOL:
                    e, r = best[1], best[0]
                    np.copyto(p_acc, best[2])
                    self.steady_residual(e, omega, p_acc)
                    return ContinuationResult(e.copy(), float(r), steps, rejected, solves, T.cg_iterations - cg0, dt,
                                              tuple(history), True)
                why = (f" ({closed} steps rejected because the film closed at a node: the outlet constriction is "
                       "narrower than the grid resolves; refine the grid)" if closed else "")
                if failed:
                    why += f" ({failed} step solves failed, the last: {last_failure})"
                raise ContinuationError(f"pseudo-transient continuation: steady residual {r_prev:.3e} after "
                                        f"{steps} steps ({rejected} rejected, last dt {dt:.3g} s), tolerance "
                                        f"{tol:.1e}{why}")
            if time_limit_s is not None and time.perf_counter() - t_start > time_limit_s:
                raise ContinuationError(f"pseudo-transient continuation ran past {time_limit_s:g} s "
                                        f"(steady residual {r_prev:.3e} after {steps} steps)")
            ok = True
            try:
                T.prepare(e, z, omega, p_acc, dt)
                np.copyto(p, p_acc)
                e_new = e.copy()
                if balance:
                    e_new, J, n = self._newton(e_new, p, W + fric, tol_N, step_tol, J)
                    solves += n
                else:
                    T.solve(e_new, p, step_tol)
                    solves += 1
            except SolverError as ex:
                ok = False
                failed += 1
                last_failure = str(ex)
            r = math.inf
            if ok:
                r = self.steady_residual(e_new, omega, p)
                ok = s.film.minimum(0)[0] > 0.0     # the new film h = c - e . e_r + K p
                closed += not ok
            # growth of the residual rejects only steps above the first step size: below it the
            # step follows the physical squeeze-film transient, whose steady residual need not
            # fall (from the Hertz start at slow rotation it rises first)
            if not (ok and math.isfinite(r)) or (r > REJECT_GROWTH * r_prev and dt > self.dt0_s):
                rejected += 1
                dt *= 0.25
                J = None
                continue
            steps += 1
            history.append(r)
            e = e_new
            np.copyto(p_acc, p)
            if balance_friction:
                fric_new = self._friction(fric)
                settled = float(np.linalg.norm(fric_new - fric)) <= tol_N
                fric = fric_new
            else:
                settled = True
            if r <= tol and settled:
                break
            if r < best[0] and settled:
                best[0] = r
                best[1][:] = e
                np.copyto(best[2], p_acc)
            dt = min(dt_max, dt * min(SER_MAX, max(SER_MIN, GROWTH * r_prev / r)))
            r_prev = r
        # the workspace at the final film (steady_residual left it there for the accepted p)
        self.steady_residual(e, omega, p_acc)
        return ContinuationResult(e.copy(), float(r), steps, rejected, solves, T.cg_iterations - cg0, dt,
                                  tuple(history))

    def _friction(self, last):
        """Friction force (N, grid frame) of the workspace's film (as steady_residual left it;
        the shear stress sees the film above the EHL floor); `last` where the film touches
        the floor (a transient state on the way)."""
        s = self.s
        try:   # the state only names a rupture, which is caught here
            r = s.result_of_fields(None, 0, 0.0, 0.0, s.elastic_floor_m, time.perf_counter())
        except FilmRupture:
            return last
        return r.friction_N.copy()

    def _newton(self, e, p, f_ext, tol_N, step_tol, J):
        """The force balance of one step: e (m) with pressure_force(p(e)) + f_ext = 0 to tol_N
        (p solved in place). Returns (e, dF/de, solves)."""
        T = self.step
        R_prev = de = None
        res_prev = math.inf
        for k in range(MAX_NEWTON):
            T.solve(e, p, step_tol)
            R = T.pressure_force(p) + f_ext
            rn = float(np.linalg.norm(R))
            if de is not None and J is not None:
                J = J + np.outer(R - R_prev - J @ de, de) / float(de @ de)   # Broyden
            if rn <= tol_N:
                return e, J, k + 1
            if J is None or rn > 0.5 * res_prev:
                J = T.force_jacobian()
            res_prev, R_prev = rn, R
            de = -np.linalg.solve(J, R)
            e = e + de
        raise ContinuationError(f"force balance of a pseudo-time step: residual {rn:.3e} N after {MAX_NEWTON} "
                                f"Newton iterations (tolerance {tol_N:.3e} N)")
