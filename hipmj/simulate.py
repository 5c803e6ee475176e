"""The coupled gait simulation: one loop for every dynamics mode.

    config -> loading (gait, frames) + FilmSolver + MuJoCo model -> dynamics mode ->
    adaptive Cash-Karp (hipmj.integrate) -> accepted steps -> writers

Dynamics modes are registered by name in `hipmj.dynamics.DYNAMICS_MODES` (``inertial``:
the paper's M q'' = F through MuJoCo; ``massless``: the force balance with the squeeze term
solved for de/dt); the loop sees only the `hipmj.dynamics.DynamicsMode` interface.

The record of an accepted step is the state at its start, produced by the first stage of
the step (the stage Cash-Karp evaluates at the accepted point), so recording costs no
extra film solve. Everything is SI and in the cup grid frame.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .config import RunConfig
from .contact import asperity_model
from .dynamics import DYNAMICS_MODES
from .ehl import bearing_deformation
from .equilibrium import contact_reach_m, steady_equilibrium
from .errors import ConfigError, FilmRupture, HipmjError, SolverError, format_time_s
from .film import FilmSolver
from .integrate import StepControl, StepSizeUnderflow
from .loading import ConstantLoading, Loading
from .model import HipModel, load_model
from .records import RECORD_DTYPE, StageRecord
from .reynolds.modifiers import flow_factor_model

__all__ = ["simulate", "build", "prepare", "Prepared", "end_time", "initial_state", "check_start",
           "start_solve_rejects_input", "RunOutcome", "Loading", "ConstantLoading"]


# ----------------------------------------------------------------------------- the run
@dataclass
class RunOutcome:
    status: str                  # completed | ruptured | solver-failed | interrupted
    message: str
    t_start_s: float
    t_end_s: float               # simulated time reached
    t_target_s: float
    steps: int
    rejected: int
    film_solves: int
    wall_s: float
    e_final_m: np.ndarray
    records: np.ndarray          # all accepted records (RECORD_DTYPE)
    extra: dict = field(default_factory=dict)
    thinnest_film: dict | None = None   # elastic surfaces: DynamicsMode.thinnest_film()


def build(cfg: RunConfig, model_path=None, loading=None):
    """Loading, film solver, MuJoCo model and dynamics for a config (all validation first).
    `loading`: anything with load(t), omega(t), quaternion(t), to_grid(v) and period_s
    (default: the config's gait cycle)."""
    loading = Loading(cfg) if loading is None else loading
    from dataclasses import replace as _replace
    solver = FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, _replace(cfg.solver, tol=cfg.integrator.film_tolerance(cfg.dynamics.mode)),
                        cfg.film.velocity_model, cfg.film.squeeze, cfg.contact,
                        deformation=bearing_deformation(cfg), asperities=asperity_model(cfg),
                        flow_factors=flow_factor_model(cfg))
    g_grid = loading.to_grid(cfg.dynamics.gravity_anatomical_mps2)
    hip = load_model(model_path, head_mass_kg=cfg.dynamics.head_mass_kg, gravity_grid=g_grid)
    dyn = DYNAMICS_MODES.get(cfg.dynamics.mode).create(cfg, loading, solver, hip)
    return loading, solver, hip, dyn


def _load_source(cfg: RunConfig) -> tuple[str, str]:
    """(field, description) of where the run's load comes from, for messages."""
    if cfg.gait.file:
        return "gait.file", f"the gait file {cfg.gait.file}"
    return "initial.mode", "the bundled gait cycle"


_GIVEN = "or set initial.mode = 'given' with initial.e_um (um) inside the clearance"


def start_solve_rejects_input(cfg: RunConfig) -> bool:
    """Whether the initial state's steady solve can reject the input (a load the film cannot
    carry: a ConfigError). False for a given state and for the massless mode on elastic
    surfaces, whose start falls back to the Jin, Dowson & Fisher film where no steady
    balance is found (`initial_state`): a caller that checks the input before its results
    folder exists (hipmj.runs.compare) then needs only `check_start`, not the solve."""
    return cfg.initial.mode != "given" and not (cfg.dynamics.mode == "massless"
                                                 and cfg.bearing.deformation_model != "none")


def check_start(cfg: RunConfig, loading: Loading, t0: float):
    """The initial state's checks that need no film solve: with initial.mode = 'equilibrium'
    the head must rotate at t0 (without sliding no steady film carries the load), else a
    ConfigError naming the load's source and a fix."""
    if cfg.initial.mode == "given":
        return
    field_, src = _load_source(cfg)
    if not np.any(loading.omega(t0) != 0.0):
        raise ConfigError(field_, f"the head does not rotate at run.t_start_s = {format_time_s(t0)} in {src} "
                          "(no angle columns, or a still pose): without sliding no steady film carries the load, "
                          "so initial.mode = 'equilibrium' has no solution",
                          f"add Flexion/Abduction/Rotation columns (deg) to the gait file, {_GIVEN}")


def initial_state(cfg: RunConfig, loading: Loading, solver: FilmSolver, hip: HipModel, t0: float):
    """(e0, v0) in the grid frame for the config's initial-state mode. A steady balance
    that does not exist (no rotation, a load the film cannot carry) is a ConfigError
    naming the load's source and a fix, raised before any results are written."""
    from .equilibrium import EquilibriumError
    ini = cfg.initial
    if ini.mode == "given":
        e0 = np.array(ini.e_um) * 1e-6
        v0 = np.array(ini.v_mps)
        if ini.frame == "anatomical":
            e0, v0 = loading.to_grid(e0), loading.to_grid(v0)
        return e0, v0
    check_start(cfg, loading, t0)
    W = loading.load(t0) + hip.head_mass() * np.array(hip.gravity)
    omega = loading.omega(t0)
    field_, src = _load_source(cfg)
    # the steady solve differentiates the film force: it uses the tight single-solve tolerance
    # the run's contact model carries its share of the steady load too
    steady = FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver, cfg.film.velocity_model, False,
                        cfg.contact, deformation=bearing_deformation(cfg), asperities=asperity_model(cfg),
                        flow_factors=flow_factor_model(cfg))
    elastic_massless = cfg.dynamics.mode == "massless" and steady.elastic
    try:
        eq = steady_equilibrium(steady, W, omega, penetration_m=contact_reach_m(cfg))
    except FilmRupture:
        if not elastic_massless:
            raise
        return elastic_start_guess(cfg, W, omega), np.zeros(3)   # as below
    except EquilibriumError as ex:
        if elastic_massless:
            # the massless mode on elastic surfaces starts from any state (its first step is
            # the consistent initialisation): where the steady EHL balance is not found (the
            # steady solver's limits, e.g. synovial viscosity), the head starts along the load
            # with the undeformed gap at its thinnest equal to the Jin, Dowson & Fisher film
            # for the load and speed, and the surfaces deform under the load in the first step
            return elastic_start_guess(cfg, W, omega), np.zeros(3)
        raise ConfigError(field_, f"no steady film balance for the load of {float(np.linalg.norm(W)):.4g} N at "
                          f"run.t_start_s = {format_time_s(t0)} from {src} (head mass {hip.head_mass():g} kg): {ex}",
                          "check the gait file's force unit and body weight (a walking load peaks at 1.5-4 kN), "
                          f"dynamics.head_mass_kg, or refine the grid; {_GIVEN}") from None
    return eq.e_m, np.zeros(3)


def elastic_start_guess(cfg: RunConfig, W_N, omega_radps) -> np.ndarray:
    """e0 (m, grid frame) along the load W with c - |e0| = the Jin, Dowson & Fisher (1997)
    minimum film hmin = 2.8 R (eta u / E' R)^0.65 (W / E' R^2)^-0.21 (u = |omega| R1 / 2),
    capped at c / 2: the start of a massless elastic run where no steady EHL balance is found."""
    from .elastic.formulas import equivalent_radius, jin_hmin
    geo = cfg.geometry
    R1 = geo.Rc_m - geo.c_m
    W = np.asarray(W_N, float)
    Wn = float(np.linalg.norm(W))
    h0 = jin_hmin(Wn, equivalent_radius(R1, geo.Rc_m), cfg.bearing.reduced_modulus_Pa, cfg.fluid.mu_Pas,
                  0.5 * float(np.linalg.norm(omega_radps)) * R1)
    return (geo.c_m - min(h0, 0.5 * geo.c_m)) * W / Wn


def end_time(cfg: RunConfig, period_s: float, t_end_s: float | None = None) -> float:
    """The simulated end time (s): t_end_s if given, else run.duration_s or run.cycles cycles."""
    if t_end_s is not None:
        return float(t_end_s)
    r = cfg.run
    return r.t_start_s + (r.duration_s if r.duration_s > 0 else r.cycles * period_s)


@dataclass
class Prepared:
    """A run set up and checked up to its first step: built objects and the initial state
    (e0, v0: None for a resumed run, which takes its state from the checkpoint)."""
    loading: object
    solver: FilmSolver
    hip: HipModel
    dyn: object              # a hipmj.dynamics mode
    t0: float
    t_end: float
    e0: np.ndarray | None
    v0: np.ndarray | None


def prepare(cfg: RunConfig, model_path=None, t_end_s: float | None = None, loading=None,
            initial: bool | str = True) -> Prepared:
    """Everything before the first step, with every check that bad input can fail: the
    gait file, the model, the time span against the clock's resolution, and (initial) the
    initial state, solved here. initial = "checks": the initial state's checks, and its
    solve only where that can reject the input (`start_solve_rejects_input`; e0, v0 are
    None otherwise). Raises ConfigError/GaitDataError/ModelError; a caller that runs this
    before creating its results folder leaves nothing behind on bad input."""
    from .config import time_resolution_check
    if (cfg.film.squeeze and cfg.bearing.deformation_model != "none"
            and cfg.dynamics.mode not in ("massless", "inertial")):
        raise ConfigError("film.squeeze", f"the squeeze term with elastic surfaces (bearing.material = "
                          f"{cfg.bearing.material!r}) needs the rate of the deformation, dh/dt = -(V_Ob . e_r) + dw/dt "
                          f"(transient EHL), which the {cfg.dynamics.mode!r} mode does not compute (the massless and "
                          "inertial modes do: hipmj.dynamics.massless_ehl, hipmj.dynamics.inertial_ehl)",
                          "use dynamics.mode = 'massless' or 'inertial', film.squeeze = false, or bearing.material = 'rigid'")
    if (cfg.film.squeeze and cfg.bearing.deformation_model != "none" and cfg.dynamics.mode == "inertial"
            and cfg.contact.model != "none"):
        raise ConfigError("contact.model", f"contact.model = {cfg.contact.model!r} in the inertial mode on elastic "
                          f"surfaces (bearing.material = {cfg.bearing.material!r}) with film.squeeze = true: its film "
                          "step (hipmj.dynamics.inertial_ehl, the rate of the whole film dh/dt = -(V_Ob . e_r) + dw/dt) "
                          "carries no asperities",
                          "use contact.model = 'none' (the run stops if the film closes), dynamics.mode = 'massless' "
                          "(Greenwood-Tripp asperities on elastic surfaces), film.squeeze = false in the inertial mode "
                          "(the steady EHL film at every stage), or bearing.material = 'rigid'")
    if (cfg.dynamics.mode == "massless" and cfg.bearing.deformation_model != "none"
            and cfg.contact.model not in ("none", "greenwood-tripp")):
        raise ConfigError("contact.model", f"contact.model = {cfg.contact.model!r} in the massless mode on elastic "
                          f"surfaces (bearing.material = {cfg.bearing.material!r}): the transient EHL step carries "
                          "Greenwood-Tripp asperities (hipmj.dynamics.massless_mixed), not the penalty law",
                          "use contact.model = 'greenwood-tripp', 'none' (the run stops if the film closes), the "
                          "inertial mode with film.squeeze = false, or bearing.deformation = 'none'")
    loading, solver, hip, dyn = build(cfg, model_path, loading)
    t0 = cfg.run.t_start_s
    t_end = end_time(cfg, loading.period_s, t_end_s)
    field_ = "--until" if t_end_s is not None else ("run.duration_s" if cfg.run.duration_s > 0 else "run.cycles")
    time_resolution_check(field_, t_end, cfg.integrator.h_min_s, "ask for a shorter run")
    if not t_end - t0 >= cfg.integrator.h_min_s:
        raise ConfigError(field_, f"the run from run.t_start_s = {format_time_s(t0)} to {format_time_s(t_end)} "
                          "would make no step", "give an end time after run.t_start_s")
    e0 = v0 = None
    if initial == "checks" and not start_solve_rejects_input(cfg):
        check_start(cfg, loading, t0)
    elif initial:
        e0, v0 = initial_state(cfg, loading, solver, hip, t0)
    return Prepared(loading, solver, hip, dyn, t0, t_end, e0, v0)


def simulate(cfg: RunConfig, on_block=None, on_field=None, progress=None, block_size: int = 100,
             model_path=None, t_end_s: float | None = None, stop_flag=None, loading=None,
             on_checkpoint=None, resume: dict | None = None, prepared: Prepared | None = None) -> RunOutcome:
    """Run the coupled simulation of `cfg`.

    on_block(records): called with each block of accepted records (RECORD_DTYPE) as soon
    as it is complete, and with the remainder at the end, also when the run stops early.
    on_field(t, pressure_Pa, e_m): called every output.field_interval_s of simulated time with
    the accepted state's pressure field (Pa, finest nodes) and head eccentricity (m), grid frame.
    progress(t, info): called after every accepted step. stop_flag(): True to stop cleanly
    after the current step. on_checkpoint(state): called after every block and when the
    run is stopped, with a dict of arrays from which `resume=state` continues the run so
    that its results equal those of an uninterrupted run exactly. prepared: the result of
    `prepare` (made here when None), so that a caller can finish the set-up first.
    """
    wall0 = time.perf_counter()
    if prepared is None:
        prepared = prepare(cfg, model_path, t_end_s, loading, initial=resume is None)
    loading, dyn = prepared.loading, prepared.dyn
    t0, t_end = prepared.t0, prepared.t_end
    it = cfg.integrator
    control = StepControl(atol=dyn.atol(), rtol=it.rtol, h_initial=it.h_initial_s, h_min=it.h_min_s,
                          h_max=it.h_max_s, rule=it.rule, h_cap_fn=dyn.h_cap)
    integ = dyn.make_integrator(control)
    buf = np.zeros(block_size, RECORD_DTYPE)
    all_blocks = []
    nbuf = 0
    status, message = "completed", "reached the end time"
    if resume is None:
        y = dyn.initial_state(prepared.e0, prepared.v0)
        t, steps, next_field, n_written = t0, 0, t0, 0
    else:
        t, y = float(resume["t"]), np.array(resume["y"], float)
        steps, next_field, n_written = int(resume["steps"]), float(resume["next_field"]), int(resume["n_records"])
        integ.restore_state(resume)
        dyn.restore_state(resume)
        if "t_end" in resume and float(resume["t_end"]) != t_end:
            raise HipmjError(f"the checkpoint was made for a run to t = {float(resume['t_end'])} s, not {t_end} s; "
                             "resume with the same end time")
    solves_before = dyn.film_solves

    def checkpoint():
        if on_checkpoint is None:
            return
        d = dyn.checkpoint_state()
        d.update(integ.checkpoint_state())
        d.update(t=t, y=y.copy(), steps=steps, next_field=next_field, n_records=n_written, t_end=t_end)
        on_checkpoint(d)

    def push(rec: StageRecord, h, solves):
        nonlocal nbuf
        rec.write(buf[nbuf], h, solves)
        nbuf += 1

    def flush():
        nonlocal nbuf, n_written
        if nbuf:
            block = buf[:nbuf].copy()
            all_blocks.append(block)
            nbuf = 0
            if on_block is not None:
                on_block(block)
            n_written += len(block)

    with dyn.context():
        try:
            for step in integ.advance(t, y, t_end):
                rec = dyn.record
                solves = dyn.film_solves - solves_before
                solves_before = dyn.film_solves
                if on_field is not None and rec.t >= next_field:
                    on_field(rec.t, dyn.accepted_field(), rec.e)
                    next_field += cfg.output.field_interval_s
                push(rec, step.h_used, solves)
                t, y = step.t, step.y
                steps += 1
                if progress is not None:
                    progress(t, dict(steps=steps, rejected=integ.n_rejected, solves=dyn.film_solves,
                                     hmin=rec.hmin, h=step.h_used))
                if stop_flag is not None and stop_flag():
                    status, message = "interrupted", f"stopped at t = {format_time_s(t)} (resume with --resume)"
                    flush()
                    checkpoint()
                    break
                if nbuf == block_size:
                    flush()
                    checkpoint()
            else:
                # the record of the final state
                dyn.rhs(t, y, 0)
                push(dyn.record, 0.0, dyn.film_solves - solves_before)
        except FilmRupture as ex:
            status, message = "ruptured", str(ex)
        except StepSizeUnderflow as ex:
            cause = dyn.last_failure
            if isinstance(cause, FilmRupture):
                status = "ruptured"
                message = (f"film rupture: the head reaches the cup within {ex.h:.3g} s after t = {format_time_s(ex.t)} "
                           f"(no step can avoid h <= 0; last accepted e = {np.round(ex.y[:3] * 1e6, 5)} um, "
                           f"|e|/c = {np.linalg.norm(ex.y[:3]) / cfg.geometry.c_m:.6f})")
            else:
                status = "solver-failed"
                message = f"step size underflow at t = {format_time_s(ex.t)}: {cause or ex}"
        except SolverError as ex:
            status, message = "solver-failed", f"at t = {format_time_s(t)}: {ex}"
        except KeyboardInterrupt:
            # not at a step boundary: what was written stays, the last checkpoint resumes
            status, message = "interrupted", f"interrupted at t = {format_time_s(t)} (resume from the last checkpoint)"
        except HipmjError as ex:
            status, message = "output-failed", f"at t = {format_time_s(t)}: {ex}"
            on_block = None
        finally:
            try:
                flush()
            except HipmjError as ex:
                status, message = "output-failed", f"at t = {format_time_s(t)}: {ex}"
    records = np.concatenate(all_blocks) if all_blocks else np.zeros(0, RECORD_DTYPE)
    extra = dyn.counters()
    return RunOutcome(status, message, t0, float(t), float(t_end), steps, integ.n_rejected,
                      dyn.film_solves, time.perf_counter() - wall0, np.array(y[:3]), records, extra,
                      dyn.thinnest_film())
