"""Steady load balance: the eccentricity at which the film carries a given load.

Solves  F_fluid(e) + F_friction(e) + F_contact(e) + W = 0  for e (grid frame, m) at a prescribed angular
velocity (and optionally a head-centre velocity) with a damped Newton method on the film
solver (the one damped Newton of `hipmj.newton`, through `balance_in_clearance`):
finite-difference Jacobian on the local film-gap scale, backtracking that never lets the
head leave the clearance (with a contact model: the clearance plus the penetration the
model allows). F_contact is the asperity contact force of the solver's contact model
(normal force and, with the friction, its boundary friction; zero without a contact
model), so the asperities carry their share of a steady load. With elastic surfaces (the
EHL film solver) the rigid gap may close: the head approaches the cup by the elastic
deformation, the gap scale is the film itself (hmin plus the maximum deformation), and the
start is along the load at e = c (zero rigid gap) unless a guess is given. Raises EquilibriumError when no balance exists (e.g. a
load that does not point into the cup, or one the film cannot carry at this grid).

Elastic surfaces have two methods (`method`): "newton", the Newton above on coupled FAS film
solves (hipmj.reynolds.ehl), and "continuation", the pseudo-transient continuation of the
implicit film step with the force balance inside every step
(hipmj.reynolds.pseudo_transient), which converges where the FAS relaxation does not
(Moes' M of hundreds: synovial viscosity, slow rotation). "auto" (the default) takes the
continuation from M >= CONTINUATION_MOES_M and the Newton below it, falling back to the
continuation where the Newton finds no balance; both give the same film to the solver
tolerance where both converge (tests/test_pseudo_transient.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import FilmRupture, HipmjError, SolverError
from .film import FilmResult, FilmSolver, FilmState
from .grid import cup_apex
from .newton import DampedNewton, NewtonFailure, NewtonResult


#: Moes' M from which the elastic balance goes straight to the pseudo-transient continuation
#: ("auto"): the FAS Newton finds no balance for mom at 3 kN, 0.2 Pa s (M = 41.5) in 60 s
#: and none at 0.05 Pa s (M ~ 80) (docs/validation_ehl.md), and fails only after many
#: film solves there
CONTINUATION_MOES_M = 40.0
#: the balance methods on elastic surfaces (rigid surfaces: always the Newton)
METHODS = ("auto", "newton", "continuation")
#: the continuation starts from the Hertz pressure with the film minimum at START_FILM_FACTOR
#: times Jin, Dowson & Fisher's hmin (hipmj.reynolds.pseudo_transient, shared with the film at a
#: given head position)
from .reynolds.pseudo_transient import START_FILM_FACTOR  # noqa: E402


def contact_reach_m(cfg) -> float:
    """How far (m) the head may pass the clearance under a config's contact model: the film
    solver's range of 10 sigma (hipmj.film, FilmRupture beyond), sigma the Greenwood-Tripp
    composite roughness or contact.sigma_m of the penalty law; 0 for 'none'."""
    if cfg.contact.model == "none":
        return 0.0
    if cfg.contact.model == "greenwood-tripp":
        from .contact import asperity_model
        return 10.0 * asperity_model(cfg).sigma_m
    return 10.0 * cfg.contact.sigma_m


class EquilibriumError(HipmjError, RuntimeError):
    """No steady load balance was found."""


@dataclass(frozen=True)
class Equilibrium:
    e_m: np.ndarray           # eccentricity, grid frame
    residual_N: np.ndarray    # F_fluid + F_friction + W at e
    relative_residual: float  # |residual| / |W|
    iterations: int
    film_solves: int
    film: FilmResult          # the film at e (pressure copied)
    load_N: np.ndarray | None = None       # the load balanced, grid frame
    omega_radps: np.ndarray | None = None  # the head's angular velocity, grid frame
    method: str = "newton"                 # how it was found: "newton" (FAS or rigid film solves) or
                                           # "continuation" (iterations = pseudo-time steps)


def _total(solver: FilmSolver, e, v, omega, W, include_friction):
    r = solver.solve(FilmState(np.asarray(e, float), v, omega), warm=True)
    f = r.force_N + r.contact_force_N
    if include_friction:
        f = f + r.friction_N + r.contact_friction_N
    return f + W, r


def steady_equilibrium(solver: FilmSolver, load_N, omega_radps=(0.0, 0.0, 0.0), v_mps=(0.0, 0.0, 0.0),
                       e_guess_m=None, rtol: float = 1e-6, max_iter: int = 60,
                       include_friction: bool = True, penetration_m: float = 0.0,
                       method: str = "auto") -> Equilibrium:
    """Eccentricity (grid frame, m) where the film (and the asperities of the solver's
    contact model) balance `load_N` (N, grid frame, the total external force on the head:
    physiological load plus weight). penetration_m: how far beyond the clearance |e| may go
    (m; 0 without a contact model; `contact_reach_m` of the config with one). method: one
    of METHODS (elastic surfaces; see the module docstring)."""
    W = np.asarray(load_N, float)
    omega = np.asarray(omega_radps, float)
    v = np.asarray(v_mps, float)
    c = solver.geometry.c_m
    Wn = float(np.linalg.norm(W))
    if not np.isfinite(Wn) or Wn == 0.0:
        raise EquilibriumError(f"load {W} N: a steady balance needs a finite, non-zero load")
    a = cup_apex(solver.grid.beta_rad)
    if W @ a <= 0.0:
        raise EquilibriumError(
            f"no equilibrium: the load {W} N points away from the cup (its component along the apex "
            f"{a} is {W @ a:.4g} N); the film can only push the head back from the cup wall")
    elastic = solver.elastic
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if elastic and method != "newton" and solver.contact.model == "none" and not np.any(v):
        from .reynolds.pseudo_transient import moes_M
        M = moes_M(solver, W, omega)
        if method == "continuation" or (M is not None and M >= CONTINUATION_MOES_M):
            return continuation_equilibrium(solver, W, omega, rtol, include_friction)
        try:
            return steady_equilibrium(solver, W, omega, v, e_guess_m, rtol, max_iter, include_friction,
                                      penetration_m, method="newton")
        except EquilibriumError:
            return continuation_equilibrium(solver, W, omega, rtol, include_friction)
    if e_guess_m is None and penetration_m > 0.0 and not elastic:
        # with a contact model: first inside the clearance from c/2 (a thick film converges
        # exactly as without the model), then from the radial guess with the penetration
        kw = dict(omega_radps=omega, v_mps=v, rtol=rtol, max_iter=max_iter, include_friction=include_friction)
        try:
            return steady_equilibrium(solver, W, **kw)
        except EquilibriumError:
            return steady_equilibrium(solver, W, e_guess_m=_radial_guess(solver, v, omega, W, c, float(penetration_m)),
                                      penetration_m=penetration_m, **kw)
    if e_guess_m is not None:
        e = np.array(e_guess_m, float)
    else:
        e = (c if elastic else 0.5 * c) * W / Wn
    if not elastic and np.linalg.norm(e) >= c + penetration_m:
        raise EquilibriumError(f"initial guess |e| = {np.linalg.norm(e) * 1e6:.4g} um is outside the clearance")
    counts = [0]   # film solves

    def total(x):
        counts[0] += 1
        return _total(solver, x, v, omega, W, include_friction)

    try:
        R, film = total(e)
    except (SolverError, FilmRupture) as ex:
        raise EquilibriumError(f"film solve failed at the initial guess: {ex}") from ex
    try:
        # elastic: the local film scale is the film plus the deformation (the head moves by
        # about that much before the load changes by O(1)), taken at the start
        res = balance_in_clearance(total, e, R, film, c + float(penetration_m), rtol * Wn, max_iter,
                                   film_scale_m=(film.hmin_m + film.max_deformation_m) if elastic else None)
    except NewtonFailure as ex:
        rn = ex.residual_norm
        if ex.reason == "singular":
            raise EquilibriumError(f"singular film Jacobian at e = {ex.x * 1e6} um") from None
        if ex.reason == "stalled":
            raise EquilibriumError(
                f"no equilibrium found: Newton stalled at |e| = {np.linalg.norm(ex.x) * 1e6:.5g} um "
                f"(c = {c * 1e6:.4g} um), residual {rn / Wn:.3e} of the load; the film on this grid "
                "cannot carry the load (refine the grid, or the load is too large)") from None
        raise EquilibriumError(f"no convergence in {max_iter} Newton iterations "
                               f"(residual {rn / Wn:.3e} of the load)") from None
    return Equilibrium(res.x.copy(), res.R, float(np.linalg.norm(res.R)) / Wn, res.iterations, counts[0],
                       res.extra.copy(), W, omega)


def continuation_equilibrium(solver: FilmSolver, load_N, omega_radps, rtol: float = 1e-6,
                             include_friction: bool = True, e_guess_m=None, p_guess_Pa=None) -> Equilibrium:
    """The steady elastic balance by pseudo-transient continuation (hipmj.reynolds.
    pseudo_transient, the force balance inside every implicit step) from the Hertz pressure
    at Jin, Dowson & Fisher's film (`hertz_start`), or from e_guess_m (m) and p_guess_Pa
    (finest nodes); the steady residual to solver.options.tol, the balance (friction
    included unless include_friction is False) to rtol of the load. No head-centre
    velocity, no contact model. Raises EquilibriumError."""
    import time
    from .reynolds.pseudo_transient import ContinuationError, PseudoTransient, film_guess_m, hertz_start
    W = np.asarray(load_N, float)
    omega = np.asarray(omega_radps, float)
    Wn = float(np.linalg.norm(W))
    if solver.contact.model != "none":
        raise EquilibriumError("the pseudo-transient continuation carries no asperity pressure: "
                               f"contact.model {solver.contact.model!r} needs the Newton balance")
    t0 = time.perf_counter()
    pt = PseudoTransient(solver)
    if e_guess_m is None:
        e0, p0 = hertz_start(solver, W, START_FILM_FACTOR * film_guess_m(solver, W, omega), step=pt.step)
    else:
        e0, p0 = np.asarray(e_guess_m, float), np.asarray(p_guess_Pa, float).ravel()
    try:
        res = pt.run(e0, omega, p0, solver.options.tol, load_N=W, rtol_N=rtol,
                     friction=include_friction)
    except ContinuationError as ex:
        raise EquilibriumError(f"no equilibrium found: {ex}") from None
    state = FilmState(res.e_m, np.zeros(3), omega)
    try:
        film = solver.result_of_fields(state, res.steps, res.residual, 0.0, solver.elastic_floor_m, t0,
                                       "continuation")
    except FilmRupture as ex:
        raise EquilibriumError(f"no equilibrium found: {ex}") from None
    solver.has_solution = True
    R = film.force_N + film.contact_force_N + W
    if include_friction:
        R = R + film.friction_N + film.contact_friction_N
    return Equilibrium(res.e_m.copy(), R, float(np.linalg.norm(R)) / Wn, res.steps, res.step_solves, film.copy(),
                       W, omega, "continuation")


def _radial_guess(solver: FilmSolver, v, omega, W, c: float, penetration_m: float) -> np.ndarray:
    """With a contact model: the start of the Newton solve on the line of the load, e = s W/|W|,
    at the s where the radial part of fluid + asperity force carries |W| (bisection on
    s in [c/2, c + penetration); that force grows with s). The asperity force rises so
    steeply with the penetration that a Newton solve from c/2 overshoots the model's range
    and stalls; from here it converges in a few iterations. 0.5 c W/|W| when the film
    already carries the load there."""
    Wn = float(np.linalg.norm(W))
    u = W / Wn

    def carried(s):
        try:
            r = solver.solve(FilmState(s * u, v, omega), warm=False)
        except (SolverError, FilmRupture):
            return np.inf                # beyond the model's range: more than any load
        return -float((r.force_N + r.contact_force_N) @ u)

    lo, hi = 0.5 * c, c + penetration_m * (1.0 - 1e-6)
    if carried(lo) >= Wn:
        return lo * u
    while hi - lo > 1e-4 * penetration_m:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if carried(mid) >= Wn else (mid, hi)
    return lo * u


def spherical_step(e, step, lam: float) -> np.ndarray:
    """The trial eccentricity of a Newton step in the head's spherical coordinates: the
    step's radial part lam (s . e_hat) changes |e|, its tangential part s_t turns e about
    the cup centre by the angle lam |s_t| / |e| (to first order e + lam s). On elastic
    surfaces the film is a steep function of |e| (the gap plus the approach, a micrometre)
    but a slow one of the direction: a straight step of several micrometres along the wall
    (the attitude of the load) leaves the sphere |e| = const and lands micrometres outside
    it, where the residual is several times larger."""
    r = float(np.linalg.norm(e))
    if r == 0.0:
        return e + lam * step
    u = e / r
    s_r = float(step @ u)
    s_t = step - s_r * u
    st = float(np.linalg.norm(s_t))
    r_new = r + lam * s_r
    if st == 0.0:
        return r_new * u
    ang = lam * st / r
    return r_new * (np.cos(ang) * u + np.sin(ang) * (s_t / st))


def _fd_jacobian(residual, e, R0, basis, steps) -> np.ndarray:
    """dR/de (N/m, grid frame) by forward differences along the orthonormal columns of
    `basis` with the steps `steps` (m)."""
    J_local = np.empty((3, 3))
    for k, d in enumerate(steps):
        Rk, _ = residual(e + d * basis[:, k])
        J_local[:, k] = (Rk - R0) / d
    return J_local @ basis.T


def _radial_basis(e) -> np.ndarray:
    """An orthonormal basis (columns) whose first column is e's direction."""
    u = e / float(np.linalg.norm(e))
    t1 = np.cross(u, np.eye(3)[int(np.argmin(np.abs(u)))])
    t1 /= np.linalg.norm(t1)
    return np.column_stack((u, t1, np.cross(u, t1)))


def balance_in_clearance(residual, e, R, extra, c: float, tol_N: float, max_iter: int = 60,
                         film_scale_m: float | None = None) -> NewtonResult:
    """The one damped Newton (`hipmj.newton`) for a force balance residual(e) -> (R, extra)
    = 0 in the eccentricity e (m, grid frame) inside the clearance c (m): a fresh
    finite-difference Jacobian per iteration on the local gap scale (step 1e-4 (c - |e|)),
    no step closing more than 90 % of the remaining radial gap, backtracking that keeps
    |e| < c and treats a failed film solve as a failed try. Elastic surfaces
    (`film_scale_m`: the film plus the deformation, m): that scale replaces the rigid gap
    and |e| may exceed c (the rigid gap closes by the elastic approach), each step is taken
    in spherical coordinates (`spherical_step`) and the Jacobian differenced along e's radial
    and tangential directions. Raises NewtonFailure."""

    def gap_of(x):
        return film_scale_m if film_scale_m is not None else c - np.linalg.norm(x)

    def jacobian(x, R0, _J_prev):
        if film_scale_m is None:
            d = 1e-4 * gap_of(x)
            return _fd_jacobian(residual, x, R0, np.eye(3), (d, d, d))
        # elastic: along e's radial direction on the film's scale, along the two tangential
        # ones by 1e-4 |e| (a turn of the load's direction by 1e-4 rad: a step on the film's
        # scale would change the tangential force by less than the film solve's error)
        r = float(np.linalg.norm(x))
        return _fd_jacobian(residual, x, R0, _radial_basis(x), (1e-4 * film_scale_m, 1e-4 * r, 1e-4 * r))

    def first_lam(x, step):
        # never let one step close more than 90 % of the remaining radial gap (tangential
        # moves along the wall are not limited)
        gap = gap_of(x)
        if film_scale_m is None:
            grow = float(np.linalg.norm(x + step)) - float(np.linalg.norm(x))
        else:
            grow = float(step @ x) / float(np.linalg.norm(x))
        return 0.9 * gap / grow if grow > 0.9 * gap else 1.0

    newton = DampedNewton(jacobian, max_iter=max_iter, max_halvings=30, decrease=1e-4, min_lam=1e-3,
                          admissible=(lambda x: True) if film_scale_m is not None else
                          (lambda x: np.linalg.norm(x) < c * (1 - 1e-9)), first_lam=first_lam,
                          retract=spherical_step if film_scale_m is not None else None,
                          trial_errors=(SolverError, FilmRupture))
    return newton.solve(residual, np.asarray(e, float), R, extra, tol_N)
