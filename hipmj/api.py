"""hipmj's Python API, re-exported by ``import hipmj`` (examples: docs/api.md).

    cfg = hipmj.load_config(preset="default", overrides=["grid.n_theta=32", "grid.n_phi=32"])
    result = hipmj.run(cfg, until=0.01)          # in memory; out="DIR" writes a results folder
    result.series["hmin_um"], result.summary["status"]
    film = hipmj.solve_film([0.0, 27e-6, 0.0], omega_radps=[0.0, 0.0, 2.0], cfg=cfg)
    eq = hipmj.equilibrium(cfg, time_s=0.16)
    cmp = hipmj.compare(cfg, until=0.01)

SI units in every argument (the series columns and summary keys name their units);
vectors in the cup grid frame unless an argument says anatomical.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .config import RunConfig, load_config as _load_config
# imported here, before hipmj/__init__ binds the function `equilibrium`, so that a later
# `import hipmj.equilibrium` finds the module loaded and leaves `hipmj.equilibrium` alone
from .equilibrium import steady_equilibrium

__all__ = ["load_config", "run", "compare", "solve_film", "equilibrium", "RunResult", "ComparisonResult"]


def load_config(path=None, preset: str = "default", overrides=()) -> RunConfig:
    """The validated run configuration: the preset ("default", "paper", "paper-literal"),
    then the TOML file at `path` (if any), then `overrides` ("section.key=value" strings, as
    `--set` takes them). Bad input raises `hipmj.errors.ConfigError` naming the field."""
    return _load_config(None if path is None else str(path), preset, tuple(overrides))


@dataclass(frozen=True)
class RunResult:
    """One coupled run. series: structured array, one row per accepted step, fields named
    with their units (time_s, e_x_um, e_y_um, e_z_um, v_x_mps, ..., fluid_x_N, ...,
    friction_N, load_x_N, ..., contact_x_N, ..., hmin_um, pmax_MPa, step_s,
    solver_cycles, film_solves; grid frame). summary: the run's summary dict (status,
    message, t_end_s, steps, film_solves, phases, hmin_min_um, pmax_max_MPa, ...).
    out: the results folder, or None for a run kept in memory."""
    series: np.ndarray
    summary: dict
    out: Path | None = None


@dataclass(frozen=True)
class ComparisonResult:
    """Both velocity models from the same state: `runs` maps each model's name to its
    RunResult; `report` is comparison.json (models, summaries, report_cycle_index,
    phases); `out` the compare folder or None."""
    runs: dict
    report: dict
    out: Path | None = None


def _t_end(cfg: RunConfig, until, cycles):
    if cycles is not None:
        cfg = replace(cfg, run=replace(cfg.run, cycles=int(cycles), duration_s=0.0))
    if until is not None:
        from .errors import ConfigError
        if not (np.isfinite(until) and until > cfg.run.t_start_s):
            raise ConfigError("until", f"must be a finite time after run.t_start_s = {cfg.run.t_start_s} s, "
                              f"got {until!r}", "give the simulated end time in seconds, e.g. until=0.02")
    return cfg, (None if until is None else float(until))


def run(cfg: RunConfig | None = None, out=None, *, until: float | None = None, cycles: int | None = None,
        force: bool = False, progress: bool = False) -> RunResult:
    """Run the coupled simulation of `cfg` (default: `load_config()`) to simulated time
    `until` (s; default: run.cycles walking cycles, or `cycles`). With `out`, the full
    results folder is written there (as `hipmj run --out`; `force` overwrites one);
    without, the run stays in memory (no files; the same series and summary)."""
    from .output.series import read_series, records_to_series, series_table
    from .runs import run_summary, run_to_folder
    from .simulate import Loading, simulate
    cfg, t_end = _t_end(load_config() if cfg is None else cfg, until, cycles)
    if out is not None:
        summary = run_to_folder(cfg, out, force=force, progress=progress, t_end_s=t_end)
        return RunResult(series_table(read_series(Path(out) / "series.csv")), summary, Path(out))
    period = Loading(cfg).period_s
    outcome = simulate(cfg, t_end_s=t_end)
    series = records_to_series(outcome.records)
    return RunResult(series_table(series), run_summary(cfg, outcome, series, cfg.run.t_start_s, period), None)


def compare(cfg: RunConfig | None = None, out=None, *, models=None, until: float | None = None,
            cycles: int | None = None, force: bool = False, progress: bool = False,
            parallel: bool = True) -> ComparisonResult:
    """The velocity models (default: every registered one) from the same initial state over
    the same time, as `hipmj compare`. With `out` the compare folder is written there;
    without, it is made in a temporary folder (no plots, no Rerun recording) and removed."""
    from .output.series import read_series, series_table
    from .runs import compare as compare_to_folder
    cfg, t_end = _t_end(load_config() if cfg is None else cfg, until, cycles)

    def collect(folder: Path, keep: bool):
        rep = compare_to_folder(cfg, folder, models=models, force=force, progress=progress, parallel=parallel,
                                t_end_s=t_end)
        runs = {m: RunResult(series_table(read_series(folder / m / "series.csv")), s, folder / m if keep else None)
                for m, s in zip(rep["models"], rep["summaries"]) if (folder / m / "series.csv").exists()}
        return ComparisonResult(runs, rep, folder if keep else None)

    if out is not None:
        return collect(Path(out), True)
    cfg = replace(cfg, output=replace(cfg.output, rerun=False, plots=False))
    with tempfile.TemporaryDirectory(prefix="hipmj-compare-") as tmp:
        return collect(Path(tmp) / "compare", False)


def solve_film(e_m, v_mps=(0.0, 0.0, 0.0), omega_radps=(0.0, 0.0, 0.0), cfg: RunConfig | None = None,
               squeeze: bool | None = None, method: str = "auto"):
    """One cold film solve at eccentricity e (m), head-centre velocity v (m/s) and angular
    velocity omega (rad/s), grid frame, with the geometry, fluid, grid, solver options,
    velocity model, contact model and bearing surfaces (rigid, or elastic: the coupled EHL
    solve of `hipmj film`) of `cfg` (default: `load_config()`); `squeeze`
    overrides film.squeeze. Elastic surfaces: `method` (hipmj.film.STEADY_METHODS) "auto"
    takes the FAS solve and, where it fails, the pseudo-transient continuation
    (FilmSolver.solve_steady); "fas" or "continuation" only that one. Returns a
    `hipmj.film.FilmResult` (force_N, friction_N, friction_torque_Nm, hmin_m, pmax_Pa,
    pressure_Pa, method: which produced the film, ...; its own copy of the field)."""
    from .film import FilmSolver, FilmState
    from .reynolds.modifiers import flow_factor_model
    cfg = load_config() if cfg is None else cfg
    sq = cfg.film.squeeze if squeeze is None else bool(squeeze)
    if cfg.bearing.deformation_model != "none":   # elastic surfaces: the coupled EHL solve of `hipmj film`
        from .ehl import film_solver
        solver = film_solver(cfg, sq)
    else:
        solver = FilmSolver(cfg.geometry, cfg.fluid, cfg.grid, cfg.solver, cfg.film.velocity_model, sq, cfg.contact,
                            flow_factors=flow_factor_model(cfg))
    return solver.solve_steady(FilmState.of(e_m, v_mps, omega_radps), method).copy()


#: a steady load above this (N) is refused (gait tables: hipmj.gait.MAX_PEAK_FORCE_N)
MAX_LOAD_N = 20e3


def equilibrium(cfg: RunConfig | None = None, *, load_N=None, omega_radps=None, time_s: float = 0.0,
                frame: str = "grid", note=None, solver=None):
    """The steady load balance (`hipmj.equilibrium.steady_equilibrium`): the eccentricity
    at which the film carries a load, without the squeeze term. Default load: the gait
    load at `time_s` (s) plus the head's weight, with the gait's angular velocity there;
    or `load_N` (N) and `omega_radps` (rad/s) given in `frame` ("grid" or "anatomical").
    With `load_N` but no `omega_radps` the gait's angular velocity at `time_s` is used
    (`note(text)` is told so). Returns an `Equilibrium` (e_m, relative_residual,
    iterations, film_solves, film). Raises ConfigError (fields load_N, omega_radps,
    time_s) for a load over MAX_LOAD_N, a zero rotation (no steady film exists) or a load
    the film cannot carry."""
    from .equilibrium import EquilibriumError
    from .errors import ConfigError
    from .simulate import Loading
    cfg = load_config() if cfg is None else cfg
    if frame not in ("grid", "anatomical"):
        raise ConfigError("frame", f"unknown frame {frame!r}", "grid or anatomical")
    loading = Loading(cfg)
    to = (lambda x: np.asarray(x, float)) if frame == "grid" else loading.to_grid
    if load_N is not None:
        W = to(load_N)
        if omega_radps is not None:
            omega = to(omega_radps)
        else:
            # a steady film needs the surfaces to move: the gait's rotation at time_s
            omega = loading.omega(time_s)
            if note is not None:
                note(f"omega not given: using the gait's angular velocity at t = {time_s:g} s, "
                     f"({', '.join(f'{x:.4g}' for x in omega)}) rad/s, grid frame")
    else:
        W = loading.load(time_s) + cfg.dynamics.head_mass_kg * loading.to_grid(cfg.dynamics.gravity_anatomical_mps2)
        omega = loading.omega(time_s)
    load_field = "load_N" if load_N is not None else "time_s"
    if not float(np.linalg.norm(W)) <= MAX_LOAD_N:
        raise ConfigError(load_field, f"|load| = {float(np.linalg.norm(W)):.4g} N is over {MAX_LOAD_N:g} N, "
                          "no hip carries that", "give the load in N (grid frame unless the frame says "
                          "anatomical), a few hundred to a few thousand")
    if not np.any(np.asarray(omega) != 0.0):
        raise ConfigError("omega_radps", "the angular velocity is zero: without sliding the film has no "
                          "entrainment and carries no steady load (the Newton solve would be singular)",
                          "give an angular velocity, e.g. 0,0,2 (rad/s, grid frame), or a time at which the gait rotates")
    if solver is None:   # the config's surfaces (hipmj.ehl.film_solver: rigid or elastic), no squeeze
        from .ehl import film_solver
        solver = film_solver(cfg, False)
    try:
        from .equilibrium import contact_reach_m
        reach = contact_reach_m(cfg) if solver.contact.model != "none" else 0.0
        return steady_equilibrium(solver, W, omega, penetration_m=reach)
    except EquilibriumError as ex:
        raise ConfigError(load_field, str(ex), "give a load pushing the head into the cup that the film can carry "
                          "(a few hundred to a few thousand N), or refine the grid") from None
