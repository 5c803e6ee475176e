"""The runs layer: one run into its results folder, the comparison of velocity models,
resume from a checkpoint, and the worker pool. Above `simulate` (which computes) and
below `cli` and `sweep` (which call it); `hipmj.output` only writes what this layer hands it.

    DIR/config.toml      the config used (all sections, SI units)
    DIR/versions.json    hipmj and dependency versions, config hash
    DIR/series.csv       one row per accepted step (units in the column names, grid frame),
                         appended and flushed per block
    DIR/summary.json     status, time reached, counts, wall time, phase table (atomic)
    DIR/run.rrd          Rerun recording: pressure field over the cup, head trajectory, series
    DIR/*.png            friction, hmin, pmax over the reported cycle

Public names: `run_to_folder`, `compare`, `comparison_report`, `warm_numba`,
`config_hash`, `config_to_dict`, `CHECKPOINT_FILE`, `has_checkpoint`, `save_checkpoint`,
`load_checkpoint`, `FINAL_STATUSES`, `StopOnSignal`, `Progress`, `film_resolution`,
`RESOLVED_CELLS`.
"""
from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .config import RunConfig, config_from_dict, load_config
from .errors import ConfigError, HipmjError, format_time_s
from .output.series import (SeriesWriter, current_umask, environment_versions, json_safe, prepare_results_dir,
                            read_series, write_json_atomic, write_text_atomic)
from .output.summary import comparison_page, cycle_position, phase_table

__all__ = ["run_to_folder", "run_summary", "compare", "comparison_report", "warm_numba", "config_hash", "config_to_dict",
           "CHECKPOINT_FILE", "has_checkpoint", "save_checkpoint", "load_checkpoint", "FINAL_STATUSES",
           "StopOnSignal", "Progress", "film_resolution", "RESOLVED_CELLS"]


def config_to_dict(cfg: RunConfig) -> dict:
    """The config as plain sections (unset optional values dropped), so that
    `config_from_dict` rebuilds the same config in a worker process."""
    d = cfg.to_dict()
    return {sec: {k: v for k, v in vals.items() if v is not None} for sec, vals in d.items()}


def config_hash(cfg: RunConfig) -> str:
    """First 16 hex digits of the SHA-256 of the config's TOML (kept in versions.json)."""
    return hashlib.sha256(cfg.to_toml().encode()).hexdigest()[:16]


class Progress:
    """tqdm bar over simulated time (ms): % of cycle, steps/s and ETA."""

    def __init__(self, t0, t1, period, label, enabled=True, position=0):
        self.t0, self.t1, self.period = t0, t1, period
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=round((t1 - t0) * 1e3, 3), unit="ms", desc=label, position=position,
                            dynamic_ncols=True, leave=True, file=sys.stderr,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} ms sim "
                                       "[{elapsed}<{remaining}{postfix}]")
        self.last = t0
        self.wall0 = time.perf_counter()
        self.last_update = 0.0

    def __call__(self, t, info):
        if self.bar is None:
            return
        now = time.perf_counter()
        if now - self.last_update < 0.25 and t < self.t1:
            return
        self.last_update = now
        self.bar.update(round((t - self.last) * 1e3, 3))
        self.last = t
        cyc, pct = cycle_position(t, self.t0, self.period)
        self.bar.set_postfix_str(f"cycle {cyc} {pct:.0f}%, "
                                 f"{info['steps'] / max(now - self.wall0, 1e-9):.0f} steps/s, "
                                 f"hmin {info['hmin'] * 1e6:.4f} um", refresh=False)

    def close(self):
        if self.bar is not None:
            self.bar.close()


#: the checkpoint of a run, in its results folder (the one place this name is defined)
CHECKPOINT_FILE = "checkpoint.npz"
#: Statuses of a run that ended for good: `--resume` (of a run, a compare or a sweep case)
#: does not run it again, it would end the same way. "failed" is a case whose input was
#: rejected (a HipmjError); "interrupted", "output-failed" and "error" (an unexpected
#: exception, a worker lost) are not final.
FINAL_STATUSES = ("completed", "ruptured", "solver-failed", "failed")


def has_checkpoint(out_dir) -> bool:
    """Whether the results folder holds a checkpoint to resume from."""
    return (Path(out_dir) / CHECKPOINT_FILE).is_file()


def save_checkpoint(out: Path, state: dict):
    """Atomic: write to a temporary file in the folder, fsync, rename."""
    tmp = out / (CHECKPOINT_FILE + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **{k: np.asarray(v) for k, v in state.items()})
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, out / CHECKPOINT_FILE)


def load_checkpoint(out: Path) -> dict:
    p = Path(out) / CHECKPOINT_FILE
    if not p.is_file():
        raise HipmjError(f"no checkpoint in {out}: nothing to resume (the run finished, or never wrote a block)")
    with np.load(p) as z:
        return {k: z[k] for k in z.files}


class StopOnSignal:
    """SIGINT/SIGTERM set a flag; the run stops after the current step, writes what it
    has and a checkpoint. A second SIGINT interrupts at once."""

    def __init__(self):
        self.stop = False
        self._old = {}

    def __enter__(self):
        import signal
        import threading
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, signum, frame):
        import signal
        if self.stop and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.stop = True

    def __exit__(self, *exc):
        import signal
        for sig, h in self._old.items():
            signal.signal(sig, h)

    def __call__(self):
        return self.stop


def _resume_error(out, problem: str, fix: str = "") -> ConfigError:
    return ConfigError("resume", f"{out}: {problem}",
                       fix or "the folder is damaged: start the run again with --out (a new folder) or --force")


def _read_json(path: Path, out) -> dict:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise _resume_error(out, f"{path.name} is missing") from None
    except (OSError, UnicodeDecodeError, ValueError) as ex:
        raise _resume_error(out, f"{path.name} is not readable JSON ({ex})") from None
    if not isinstance(d, dict):
        raise _resume_error(out, f"{path.name} does not hold a JSON object")
    return d


#: checkpoint entries that must be finite numbers for a run to continue from it
_FINITE_CHECKPOINT_KEYS = ("t", "y", "h", "t_end", "steps", "n_records", "p_work", "bank", "prev", "mj_state")
#: the integrator's entries (the dynamics add theirs: DynamicsBase.restore_state reads them)
_INTEGRATOR_CHECKPOINT_KEYS = ("t", "y", "steps", "next_field", "n_records", "h",
                               "n_accepted", "n_rejected", "n_rhs", "t_end")


def folder_kind(out) -> str:
    """'run', 'compare' or '' (neither) for a results folder, from what it holds."""
    out = Path(out)
    if (out / "versions.json").is_file() or (out / "series.csv").is_file():
        return "run"
    if (out / "comparison.json").is_file() or any((out / m / "config.toml").is_file()
                                                  for m in ("goenka-booker", "modified")):
        return "compare"
    return ""


def check_resumable(out, t_end_s: float | None = None):
    """Everything `--resume` reads, checked before anything is written: config.toml,
    versions.json (config hash), summary.json, the checkpoint (a readable npz with every
    key the run needs, finite state). Returns (cfg, summary, state, prepared), with
    state None when the run ended for good (nothing to resume). Raises ConfigError
    ('resume', ...). t_end_s: continue to this new end time (it must lie ahead)."""
    import zipfile
    from .simulate import prepare
    out = Path(out)
    if not out.is_dir():
        raise _resume_error(out, "no such results folder", "give the folder of an interrupted run")
    if folder_kind(out) == "compare":
        raise _resume_error(out, "is a compare folder, not a run folder", f"hipmj compare --resume {out}")
    if not (out / "config.toml").is_file():
        raise _resume_error(out, "is not a hipmj results folder (no config.toml): nothing to resume",
                            "give the folder of an interrupted run")
    try:
        cfg = load_config(str(out / "config.toml"))
    except ConfigError as ex:
        raise _resume_error(out, f"its config.toml is not valid: {ex}") from None
    summary = _read_json(out / "summary.json", out)
    versions = _read_json(out / "versions.json", out)
    if versions.get("config_sha256_16") != config_hash(cfg):
        raise _resume_error(out, "config.toml was changed after the run started; cannot resume",
                            "restore the config the run started with, or start a new run")
    if summary.get("status") in FINAL_STATUSES:
        if t_end_s is not None:
            raise _resume_error(out, f"the run ended for good ({summary.get('status')}) and kept no checkpoint: "
                                "--until cannot extend it", "start a new run with --until and a new --out")
        return cfg, summary, None, None
    p = out / CHECKPOINT_FILE
    if not p.is_file():
        raise _resume_error(out, f"no checkpoint ({CHECKPOINT_FILE}) to resume from (the run never wrote a block)",
                            "start the run again with --force")
    try:
        with np.load(p, allow_pickle=False) as z:
            state = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as ex:
        raise _resume_error(out, f"{CHECKPOINT_FILE} is not a readable checkpoint ({type(ex).__name__}: {ex})") from None
    try:
        n_rows = sum(1 for ln in (out / "series.csv").read_text(encoding="utf-8").splitlines()
                     if ln and not ln.startswith("#")) - 1        # less the header row
    except (OSError, UnicodeDecodeError) as ex:
        raise _resume_error(out, f"series.csv is not readable ({ex})") from None
    missing = [k for k in _INTEGRATOR_CHECKPOINT_KEYS if k not in state]
    if missing:
        raise _resume_error(out, f"{CHECKPOINT_FILE} lacks {missing}")
    for k in _FINITE_CHECKPOINT_KEYS:
        if k in state and not (np.issubdtype(state[k].dtype, np.number) and np.all(np.isfinite(state[k]))):
            raise _resume_error(out, f"{CHECKPOINT_FILE} holds a non-finite or non-numeric {k!r}: the saved state "
                                "is corrupt")
    if n_rows < int(state["n_records"]):
        raise _resume_error(out, f"series.csv holds {n_rows} rows, the checkpoint covers {int(state['n_records'])}")
    if t_end_s is not None:
        if not (np.isfinite(t_end_s) and t_end_s > float(state["t"])):
            raise ConfigError("--until", f"must lie after the checkpoint's time {float(state['t']):.6g} s, got {t_end_s!r}",
                              "give a later simulated end time in seconds")
        state["t_end"] = np.asarray(float(t_end_s))
    prepared = prepare(cfg, t_end_s=float(state["t_end"]), initial=False)
    try:
        prepared.dyn.restore_state(state)
    except (KeyError, ValueError, TypeError, IndexError) as ex:
        raise _resume_error(out, f"{CHECKPOINT_FILE} does not fit this run ({type(ex).__name__}: {ex})") from None
    if len(state["y"]) != prepared.dyn.n:
        raise _resume_error(out, f"{CHECKPOINT_FILE} holds a state of {len(state['y'])} values, the run needs "
                            f"{prepared.dyn.n}")
    return cfg, summary, state, prepared


def _inside(path, folder: Path) -> bool:
    try:
        Path(path).resolve().relative_to(folder.resolve())
        return True
    except (ValueError, OSError):
        return False


def check_inputs_outside(out: Path, cfg: RunConfig, inputs: dict | None = None) -> None:
    """ConfigError when a file the run reads (the gait file, the --config file, a model
    file) lies inside the results folder: --force would delete it, and a results folder
    holds one run's outputs only."""
    files = {"gait.file": cfg.gait.file} if cfg.gait.file else {}
    files.update({k: v for k, v in (inputs or {}).items() if v})
    for field_, f in files.items():
        if _inside(f, out):
            raise ConfigError(field_, f"{f} lies inside the results folder {out}, which this run writes "
                              "(and --force replaces)", "move the file out of the results folder, or choose another --out")


def _claim_folder(out: Path, force: bool, cfg: RunConfig) -> Path:
    """Write config.toml and versions.json into a fresh sibling folder, then swap it in
    for `out` (only now is an old folder replaced: set-up has finished cleanly). The new
    folder carries this process's lock. Refuses a folder that a live run holds, a
    non-empty one without force, and the protected folders of prepare_results_dir."""
    from .output.series import acquire_lock, check_replaceable, check_results_dir, release_lock
    non_empty = check_results_dir(out, force)
    exists = out.is_dir()
    if exists and not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError("--out", f"the results folder {out} is not writable", "choose another --out or fix its permissions")
    parent = out.parent if str(out.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=parent))
    except OSError as ex:
        raise ConfigError("--out", f"cannot create the results folder {out}: {ex.strerror or ex}",
                          "choose a folder you can write with --out") from None
    try:
        os.chmod(tmp, 0o777 & ~current_umask())     # mkdtemp's 0700, as mkdir would make it
        acquire_lock(tmp)
        write_text_atomic(tmp / "config.toml", cfg.to_toml())
        versions = environment_versions()
        versions["config_sha256_16"] = config_hash(cfg)
        write_json_atomic(tmp / "versions.json", versions)
        if non_empty:
            # hold the old folder while it is swapped out: a second --force sees a live lock
            acquire_lock(out)
            check_replaceable(out)        # again, now that it is held: no live run below it
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=parent))
            os.replace(out, old / "run")
            try:
                os.replace(tmp, out)
            except OSError:
                os.replace(old / "run", out)     # put the old folder back
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)                 # onto a missing or empty folder; fails if one appeared
    except ConfigError:
        shutil.rmtree(tmp, ignore_errors=True)
        if non_empty:
            release_lock(out)            # only if this process took it
        raise
    except OSError as ex:
        shutil.rmtree(tmp, ignore_errors=True)
        if non_empty:
            release_lock(out)
        raise ConfigError("--out", f"cannot write the results folder {out}: {ex.strerror or ex}",
                          "choose a folder you can write with --out (another run may have created it meanwhile)") from None
    return out


def run_to_folder(cfg: RunConfig | None, out_dir, force: bool = False, progress: bool = True, label: str = "",
                  position: int = 0, t_end_s: float | None = None, resume: bool = False,
                  inputs: dict | None = None) -> dict:
    """Run `cfg` and write its results folder; returns the summary dict.

    A new run finishes its set-up first (gait, model, initial state: `simulate.prepare`),
    so that bad input leaves no folder; then the folder is claimed (`_claim_folder`: with
    `force` an old folder is replaced only now, never while a live run holds it), and it
    carries a lock (LOCK_FILE, the owner's pid) until the run ends. `inputs`: further files
    the run read ({"--config": path}), refused if they lie inside the folder.

    With `resume`, the folder's own config.toml and checkpoint continue an interrupted run
    (cfg ignored; `check_resumable` checks every file first); t_end_s then continues to a
    new end time.
    """
    from .output.series import acquire_lock, release_lock
    out = Path(out_dir)
    if resume:
        cfg, summary, state, prepared = check_resumable(out, t_end_s)
        if state is None:
            if (out / CHECKPOINT_FILE).exists():
                (out / CHECKPOINT_FILE).unlink()
            return summary   # nothing left to do: it ended for good
        acquire_lock(out)
        part = 2   # the Rerun recording of a resumed stretch goes to its own file
        while (out / f"run.part{part}.rrd").exists():
            part += 1
        rrd_name = f"run.part{part}.rrd"
    else:
        from .simulate import prepare
        check_inputs_outside(out, cfg, inputs)
        prepared = prepare(cfg, t_end_s=t_end_s)   # bad input fails here, before any folder exists
        state = None
        out = _claim_folder(out, force, cfg)
        rrd_name = "run.rrd"
    try:
        with StopOnSignal() as stop:
            return _start_and_run(cfg, out, state, prepared, rrd_name, label, progress, position, stop)
    except KeyboardInterrupt:
        # a second Ctrl-C outside the stepping loop (which handles its own): the folder must
        # not go on saying "running"
        _mark_interrupted(out, cfg)
        raise
    finally:
        release_lock(out)


def _mark_interrupted(out: Path, cfg: RunConfig) -> None:
    """Rewrite a summary that still says running as interrupted (resumable when a
    checkpoint is there); a finished summary stays as it is."""
    try:
        s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        s = {"status": "running"}
    if s.get("status") != "running":
        return
    try:
        write_json_atomic(out / "summary.json", dict(
            status="interrupted", velocity_model=cfg.film.velocity_model, resumable=has_checkpoint(out),
            message="interrupted (Ctrl-C) while setting up or finishing the outputs"
                    + (f" (fix: hipmj run --resume {out})" if has_checkpoint(out) else
                       " (fix: run it again with --force)")))
    except (OSError, KeyboardInterrupt):
        pass


def _start_and_run(cfg, out, state, prepared, rrd_name, label, progress, position, stop):
    period = prepared.loading.period_s
    t0, t1 = prepared.t0, prepared.t_end
    logger = writer = None
    try:
        if cfg.output.rerun:
            from .output.rerun_log import RerunLogger
            g = cfg.grid
            logger = RerunLogger(out / rrd_name, cfg.geometry.Rc_m, np.deg2rad(g.beta_deg), g.n_theta + 1,
                                 g.n_phi + 1, recording_name=label or cfg.film.velocity_model)
        writer = SeriesWriter(out / "series.csv", resume_rows=int(state["n_records"]) if state is not None else None)
        write_json_atomic(out / "summary.json", dict(status="running", velocity_model=cfg.film.velocity_model,
                                                     pid=os.getpid()))
    except (OSError, HipmjError) as ex:
        if writer is not None:
            writer.close()
        return _output_failed(out, cfg, f"cannot start writing the results: {ex}")
    bar = Progress(float(state["t"]) if state is not None else t0, t1, period,
                   label or cfg.film.velocity_model, progress, position)
    return _run_and_report(cfg, out, state, prepared, logger, bar, writer, stop, t0, t1, period)


def field_logger(cfg: RunConfig, grid, logger, deformation=None):
    """The on_field callback of a run with a Rerun recording: the pressure snapshot and the
    head centre; on elastic surfaces (`deformation`, the film solver's operator) also the
    deformation w = K p (m) of that pressure field; with contact.model = "greenwood-tripp"
    also the asperity pressure p_a(h) (Pa) on the nodes of `grid` (the finest CupGrid),
    h = c - e.e_r (Eq. 15) plus, on elastic surfaces, w = K (p + p_a(h)), solved for w at
    the snapshot's p as the film solver does (hipmj.contact.elastic, Newton from the last
    snapshot's w)."""
    from .contact import asperity_model
    from .grid import film_thickness
    elastic = deformation is not None and not deformation.is_rigid
    gt = asperity_model(cfg)
    theta, phi = np.meshgrid(grid.theta, grid.phi, indexing="ij")
    c = cfg.geometry.c_m
    if elastic:
        w = np.zeros(grid.shape)   # allocated once: one apply per field snapshot
        if gt is None:
            def on_field(t, p, e):
                deformation.apply(0, np.ascontiguousarray(p).ravel(), w.reshape(-1))
                logger.log_field(t, p, e_m=e, deformation_m=w)
            return on_field
        from .contact.elastic import AsperityDeformation
        asp = AsperityDeformation(gt, deformation, [int(grid.ni[l] * grid.nj[l]) for l in range(grid.levels)])

        def on_field(t, p, e):
            hr = film_thickness(c, e, theta, phi).ravel()
            asp.solve(0, np.ascontiguousarray(p).ravel(), w.reshape(-1), hr)
            pa = gt.pressure_Pa(hr + w.reshape(-1)).reshape(theta.shape)
            logger.log_field(t, p, e_m=e, deformation_m=w, asperity_pressure_Pa=pa)
        return on_field
    if gt is None:
        return lambda t, p, e: logger.log_field(t, p, e_m=e)

    def on_field(t, p, e):
        pa = gt.pressure_Pa(film_thickness(c, e, theta, phi)).reshape(theta.shape)
        logger.log_field(t, p, e_m=e, asperity_pressure_Pa=pa)
    return on_field


def rough_surface_scalars(series: dict) -> dict:
    """The rough-surface columns of a series for the Rerun recording (issue 14): the friction
    factor, the fluid and boundary friction and the asperity load always; lambda and the
    regime only where the bearing has roughness (a column without values is left out)."""
    names = ("friction_factor", "fluid_friction_N", "boundary_friction_N", "asperity_load_N", "lambda", "regime")
    return {k: series[k] for k in names if k in series and np.isfinite(series[k]).all()}


def _output_failed(out: Path, cfg: RunConfig, message: str, summary: dict | None = None) -> dict:
    """The summary of a run whose outputs could not all be written: status
    'output-failed', written if the disk lets us (else returned only)."""
    s = dict(summary or {}, status="output-failed", velocity_model=cfg.film.velocity_model,
             message=message + " (fix: free disk space or choose a writable --out, then run again)",
             resumable=has_checkpoint(out))
    try:
        write_json_atomic(out / "summary.json", s)
    except OSError as ex:
        s["message"] += f"; summary.json could not be written either ({ex.strerror or ex})"
    return s


def _run_and_report(cfg, out, state, prepared, logger, bar, writer, stop, t0, t1, period):
    from .simulate import simulate
    try:
        outcome = simulate(cfg, on_block=writer.append,
                           on_field=field_logger(cfg, prepared.solver.grid, logger, prepared.solver.deformation) if logger else None,
                           progress=bar, t_end_s=t1, stop_flag=stop,
                           on_checkpoint=lambda d: save_checkpoint(out, d), resume=state, prepared=prepared)
    finally:
        writer.close()
        bar.close()
    series = read_series(out / "series.csv")
    summary = run_summary(cfg, outcome, series, t0, period,
                          # a run that ended for good (ruptured, solver-failed) would end the same way again
                          resumable=has_checkpoint(out) and outcome.status not in FINAL_STATUSES)
    summary["body_weight_N"] = getattr(getattr(prepared.loading, "cycle", None), "body_weight_N", None)
    report_cycle = summary["report_cycle_index"]
    # every output first, the final summary last: it never says "completed" over a failed output
    try:
        if logger is not None:
            if len(series["time_s"]):
                logger.log_scalars_batch(series["time_s"], {
                    "hmin_um": series["hmin_um"], "pmax_MPa": series["pmax_MPa"], "friction_N": series["friction_N"],
                    "e_x_um": series["e_x_um"], "e_y_um": series["e_y_um"], "e_z_um": series["e_z_um"],
                    **rough_surface_scalars(series)})
            logger.close()
        if cfg.output.plots and len(series["time_s"]) > 1:
            from .output.plots import plot_comparison
            plot_comparison({cfg.film.velocity_model: series}, period, report_cycle + int(round(t0 / period)), out)
    except (OSError, HipmjError) as ex:
        return _output_failed(out, cfg, f"the run reached t = {format_time_s(outcome.t_end_s)} ({outcome.status}), "
                              f"but writing its recording or plots failed: {ex}", summary)
    summary = json_safe(summary)
    try:
        write_json_atomic(out / "summary.json", summary)
    except OSError as ex:
        return _output_failed(out, cfg, f"cannot write summary.json: {ex}", summary)
    if outcome.status in FINAL_STATUSES and (out / CHECKPOINT_FILE).exists():
        (out / CHECKPOINT_FILE).unlink()   # after the summary: a crash in between leaves a resumable folder
    return summary


def run_summary(cfg: RunConfig, outcome, series: dict, t0: float, period: float, resumable: bool = False) -> dict:
    """The summary of a run (summary.json): status, times, counts, the phase table of the
    last complete cycle, extremes and the grid-resolution check, from the simulation's
    `RunOutcome` and its series (a `read_series` dict, CSV units)."""
    n_cycles_done = int(np.floor((outcome.t_end_s - t0) / period + 1e-9))
    report_cycle = max(n_cycles_done - 1, 0)
    summary = dict(
        status=outcome.status, message=outcome.message, velocity_model=cfg.film.velocity_model,
        dynamics=cfg.dynamics.mode, squeeze=cfg.film.squeeze, grid=[cfg.grid.n_theta, cfg.grid.n_phi],
        t_start_s=t0, t_end_s=outcome.t_end_s, t_target_s=outcome.t_target_s, period_s=period,
        steps=outcome.steps, rejected_steps=outcome.rejected, film_solves=outcome.film_solves,
        wall_s=outcome.wall_s, film_solves_per_simulated_s=outcome.film_solves / max(outcome.t_end_s - t0, 1e-12),
        e_final_um=(outcome.e_final_m * 1e6).tolist(), report_cycle_index=report_cycle,
        resumable=resumable, **outcome.extra)
    if len(series["time_s"]) > 1:
        tab = phase_table(series, period, report_cycle + int(round(t0 / period)))
        summary["phases"] = tab
        summary["hmin_min_um"] = float(np.min(series["hmin_um"]))
        summary["pmax_max_MPa"] = float(np.max(series["pmax_MPa"]))
        summary["resolution"] = film_resolution(series, cfg, outcome.thinnest_film)
    return summary


#: cells across the pressure spike at which the mesh study (docs/validation.md) found
#: hmin and |F| within 1 % (GCI) on the default grid
RESOLVED_CELLS = 2.0


#: cells across the diameter of the Hertz contact of the run's largest load: the elastic main
#: job at 64 x 64 (12.4 cells at 1990 N) has its pmax and friction within 2 % of 128 x 128 and
#: its stance hmin within 2.5 % (docs/validation_ehl.md, "The main job on a finer grid")
RESOLVED_CONTACT_CELLS = 12.0
#: cells across the thinnest-film zone of elastic surfaces (the deformed film h < 2 hmin around
#: its minimum, narrowest grid direction; `DynamicsMode.thinnest_film`): the main job's swing
#: minimum spans 5.96 cells at 64 x 64, where hmin is 11 % off the 128 x 128 run's, which spans
#: 13.8 (itself not checked against a finer grid); 12 = twice the failing count, rounded
#: (docs/validation_ehl.md, "The main job on a finer grid")
RESOLVED_THIN_FILM_CELLS_ELASTIC = 12.0


def film_resolution(series: dict, cfg: RunConfig, thinnest_film: dict | None = None) -> dict:
    """How well the grid resolves the thinnest film of a run. Rigid surfaces: the half-width
    of the low-film zone, gamma* = sqrt(2 hmin / |e|) (h doubles there), in grid cells.
    Elastic surfaces: the diameter 2a of the Hertz contact of the run's largest load in grid
    cells of arc (Rc dtheta), and the thinnest-film zone of the deformed film, `thinnest_film`
    (a `DynamicsMode.thinnest_film` dict: the full width, in cells, of the zone h < 2 hmin
    around the run's thinnest node, in the grid direction where it is narrower); without it
    (a run resumed from a checkpoint that predates it) the rigid-gap width 2 sqrt(2 hmin / |e|)
    stands in, and the summary says so."""
    if cfg.bearing.deformation_model != "none":
        return _contact_resolution(series, cfg, thinnest_film)
    h, e, k = _thinnest_record(series)
    width = _rigid_half_width_rad(h[k], e[k])
    cells = width / (np.pi / cfg.grid.n_theta)
    ok = cells >= RESOLVED_CELLS
    need = int(2 ** np.ceil(np.log2(cfg.grid.n_theta * RESOLVED_CELLS / max(cells, 1e-9))))
    return dict(thinnest_hmin_um=float(h[k] * 1e6), at_time_s=float(series["time_s"][k]),
                spike_half_width_deg=float(np.rad2deg(width)), cells_across=float(cells), resolved=bool(ok),
                note="resolved as in the mesh study" if ok else
                (f"the thinnest film ({h[k] * 1e6:.4g} um at t = {format_time_s(series['time_s'][k])}) spans only "
                 f"{cells:.2f} cells of this {cfg.grid.n_theta}-interval grid (the mesh study needs "
                 f">= {RESOLVED_CELLS:g}): values there are not grid-converged; about "
                 f"--set grid.n_theta={need} --set grid.n_phi={need} would resolve it"))


def _thinnest_record(series: dict):
    """hmin (m), |e| (m) of every record and the index of the thinnest."""
    h = np.asarray(series["hmin_um"]) * 1e-6
    e = np.linalg.norm(np.stack([series[f"e_{c}_um"] for c in "xyz"], axis=1), axis=1) * 1e-6
    return h, e, int(np.argmin(h))


def _rigid_half_width_rad(h_m: float, e_m: float) -> float:
    """sqrt(2 hmin / |e|) (rad): where the rigid gap doubles (h <= 0: asperity contact, 0)."""
    return float(np.sqrt(2.0 * max(h_m, 0.0) / max(e_m, 1e-30)))


#: a grid estimate within 2**0.05 - 1 = 3.5 % above a power of two is that power (elastic runs)
NEED_LOG2_SLACK = 0.05


def _contact_resolution(series: dict, cfg: RunConfig, thinnest_film: dict | None) -> dict:
    from .elastic.formulas import equivalent_radius, hertz_contact
    W = np.linalg.norm(np.stack([series[f"load_{k}_N"] for k in "xyz"], axis=1), axis=1)
    k = int(np.argmax(W))
    geo = cfg.geometry
    a = hertz_contact(float(W[k]), equivalent_radius(geo.Rc_m - geo.c_m, geo.Rc_m),
                      cfg.bearing.reduced_modulus_Pa).a_m
    dx = geo.Rc_m * np.pi / cfg.grid.n_theta
    cells = 2.0 * a / dx
    h, e, j = _thinnest_record(series)
    if thinnest_film is not None:
        thin, measure = float(thinnest_film["width_cells"]), "the deformed film"
        hmin_m, t_s = float(thinnest_film["hmin_m"]), float(thinnest_film["t_s"])
    else:
        thin = 2.0 * _rigid_half_width_rad(h[j], e[j]) / (np.pi / cfg.grid.n_theta)
        measure, hmin_m, t_s = "the rigid gap (no film field recorded)", float(h[j]), float(series["time_s"][j])
    ok_contact = cells >= RESOLVED_CONTACT_CELLS
    ok_thin = thin >= RESOLVED_THIN_FILM_CELLS_ELASTIC
    # a zone under one cell is a film closing at a single node: its width does not scale with
    # the grid, so it does not estimate the grid needed (the contact count still does)
    single_node = thin < 1.0
    worst = min(cells / RESOLVED_CONTACT_CELLS, 1.0 if single_node else thin / RESOLVED_THIN_FILM_CELLS_ELASTIC)
    # the next power of two of the linear estimate, or the one within 4 % below it (the
    # estimate is conservative: the main job's zone grew 5.96 -> 13.8 cells, not 11.9, when the
    # grid doubled, so 64 x 12 / 5.96 = 129 asks for 128, which passes, not 256)
    need = int(2 ** np.ceil(np.log2(cfg.grid.n_theta / max(worst, 1e-9)) - NEED_LOG2_SLACK))
    notes = [f"the Hertz contact of the largest load ({W[k]:.4g} N, a = {a * 1e3:.3g} mm) spans {cells:.1f} cells"
             + ("" if ok_contact else f" (fewer than {RESOLVED_CONTACT_CELLS:g}: stance hmin, pmax, friction not resolved)"),
             f"the thinnest film ({hmin_m * 1e6:.4g} um at t = {format_time_s(t_s)}): its zone h < 2 hmin spans "
             f"{thin:.2f} cells ({measure})" + ("" if ok_thin else f" (fewer than {RESOLVED_THIN_FILM_CELLS_ELASTIC:g}: "
                                                                   "the run's minimum hmin is not grid-converged)")]
    if single_node:
        n2 = max(need, 2 * cfg.grid.n_theta)
        notes.append(f"the thin zone is a single node (the film closes there): at least --set grid.n_theta={n2} "
                     f"--set grid.n_phi={n2}; how fine a grid it needs is not estimated")
    elif not (ok_contact and ok_thin):
        notes.append(f"about --set grid.n_theta={need} --set grid.n_phi={need} would resolve it")
    out = dict(thinnest_hmin_um=hmin_m * 1e6, at_time_s=t_s,
               contact_radius_mm=float(a * 1e3), at_load_N=float(W[k]), cells_across_contact=float(cells),
               contact_resolved=bool(ok_contact), cells_across_thinnest_film=float(thin),
               thinnest_film_measure="deformed" if thinnest_film is not None else "rigid-gap",
               resolved=bool(ok_contact and ok_thin), note="; ".join(notes))
    if thinnest_film is not None:
        out.update(thin_zone_cells_theta=float(thinnest_film["width_theta_cells"]),
                   thin_zone_cells_phi=float(thinnest_film["width_phi_cells"]))
    return out


def _worker(args):
    cfg_dict, out_dir, force, label, position, t_end_s, progress, resume = args
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    try:
        if resume:
            return run_to_folder(None, out_dir, progress=progress, label=label, position=position, resume=True)
        cfg = config_from_dict(cfg_dict)
        return run_to_folder(cfg, out_dir, force=force, progress=progress, label=label, position=position,
                             t_end_s=t_end_s)
    except ConfigError as ex:
        return {"status": "failed", "message": str(ex), "velocity_model": label}
    except HipmjError as ex:
        return {"status": "error", "message": str(ex), "velocity_model": label}


def warm_numba(cfgs) -> float:
    """Compile (or load from numba's cache) the kernels once in this process before worker
    processes fork: one tiny run (16 x 16 grid, three micro-steps) per velocity model and
    dynamics mode used, so the workers neither compile twice nor race on the cache. Errors
    are ignored here (the real run reports them). Returns the seconds it took."""
    from dataclasses import replace
    from .config import GridSpec, SolverOptions
    from .simulate import simulate
    t = time.perf_counter()
    seen = set()
    for cfg in cfgs:
        key = (cfg.film.velocity_model, cfg.dynamics.mode, cfg.contact.model)
        if key in seen:
            continue
        seen.add(key)
        try:
            small = replace(cfg, grid=GridSpec(16, 16, cfg.grid.beta_deg), solver=SolverOptions())
            simulate(small, t_end_s=small.run.t_start_s + 3 * small.integrator.h_initial_s)
        except Exception:  # noqa: BLE001 - the case itself reports it
            pass
    return time.perf_counter() - t


def _default_signals():
    """Pool initializer: workers start with the default SIGINT/SIGTERM handling (a run
    installs its own stop-and-checkpoint handler while it steps), so that the pool can
    terminate idle workers."""
    import signal
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _run_jobs(jobs, parallel):
    if parallel and len(jobs) > 1 and (os.cpu_count() or 1) > 1:
        ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        # the workers stop on SIGINT/SIGTERM themselves (checkpoint); the parent, with its
        # own handler installed only after the workers exist, waits for them
        with ctx.Pool(min(len(jobs), os.cpu_count() or 1), initializer=_default_signals) as pool, StopOnSignal():
            return pool.map(_worker, jobs)
    return [_worker(j) for j in jobs]


def compare(cfg: RunConfig | None, out_dir, models=None, force: bool = False,
            progress: bool = True, parallel: bool = True, t_end_s: float | None = None,
            resume: bool = False) -> dict:
    """Both velocity models from the same initial state over the same time, side by side:
    OUT/<model>/ (full run folders), OUT/comparison.md, comparison.json, the PNG plots.
    models: the velocity model names (default: every registered one, `hipmj.velocity.VELOCITY_MODELS`).
    resume: continue the interrupted model runs of an existing compare folder (cfg ignored)."""
    from dataclasses import replace as dc_replace
    from .velocity import VELOCITY_MODELS
    models = tuple(VELOCITY_MODELS) if models is None else tuple(models)
    if resume:
        out = Path(out_dir)
        if not out.is_dir():
            raise _resume_error(out, "no such compare folder", "give the folder of an interrupted hipmj compare")
        if folder_kind(out) == "run":
            raise _resume_error(out, "is a run folder, not a compare folder", f"hipmj run --resume {out}")
        if not (out / "config.toml").is_file():
            raise _resume_error(out, "is not a hipmj compare folder (no config.toml): nothing to resume",
                                "give the folder of an interrupted hipmj compare")
        try:
            cfg = load_config(str(out / "config.toml"))
        except ConfigError as ex:
            raise _resume_error(out, f"its config.toml is not valid: {ex}") from None
        if (out / "comparison.json").exists():
            info = _read_json(out / "comparison.json", out)
            if not isinstance(info.get("models"), list) or not all(isinstance(m, str) for m in info["models"]):
                raise _resume_error(out, "comparison.json names no models")
            models = tuple(info["models"])
        for m in models:            # every model folder checked before anything is written
            if (out / m).is_dir():
                check_resumable(out / m)
        jobs = [(None, str(out / m), False, m, k, None, progress, True) for k, m in enumerate(models)]
    else:
        from .simulate import prepare
        check_inputs_outside(Path(out_dir), cfg)
        # set-up (gait, model, the first model's initial state where its solve can reject the
        # input) fails here, before any folder exists; the massless elastic start cannot (it
        # falls back), so its solve is left to the model processes, which run side by side
        prepare(dc_replace(cfg, film=dc_replace(cfg.film, velocity_model=models[0])), t_end_s=t_end_s,
                initial="checks")
        out = prepare_results_dir(out_dir, force=force)
        write_text_atomic(out / "config.toml", cfg.to_toml())
        jobs = []
        for k, m in enumerate(models):
            c = dc_replace(cfg, film=dc_replace(cfg.film, velocity_model=m))
            jobs.append((config_to_dict(c), str(out / m), True, m, k, t_end_s, progress, False))
    if parallel:
        warm_numba([dc_replace(cfg, film=dc_replace(cfg.film, velocity_model=m)) for m in models])
    return comparison_report(cfg, out, models, _run_jobs(jobs, parallel))


def comparison_report(cfg: RunConfig, out: Path, models, summaries) -> dict:
    """comparison.md/.json and the two-model plots from the model folders' series."""
    from .output.plots import plot_comparison
    from .simulate import Loading
    period = Loading(cfg).period_s
    series = {}
    for m, s in zip(models, summaries):
        p = out / m / "series.csv"
        if p.exists():
            series[m] = read_series(p)
    done = [s.get("t_end_s", cfg.run.t_start_s) for s in summaries]
    t0 = cfg.run.t_start_s
    n_done = int(np.floor((min(done) - t0) / period + 1e-9))
    cycle = max(n_done - 1, 0) + int(round(t0 / period))
    tables = {m: phase_table(s, period, cycle) for m, s in series.items() if len(s["time_s"]) > 1}
    heading = (f"dynamics: {cfg.dynamics.mode}, squeeze term: {'on' if cfg.film.squeeze else 'off'}, "
               f"grid {cfg.grid.n_theta} x {cfg.grid.n_phi}, reported cycle: {cycle + 1} "
               f"(t = {cycle * period:.3f} to {(cycle + 1) * period:.3f} s)")
    write_text_atomic(out / "comparison.md", comparison_page(heading, dict(zip(models, summaries)), tables))
    result = dict(models=list(models), summaries=summaries, report_cycle_index=cycle, phases=tables)
    write_json_atomic(out / "comparison.json", result)
    if cfg.output.plots and series:
        plot_comparison(series, period, cycle, out)
    return result
