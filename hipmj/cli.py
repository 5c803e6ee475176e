"""The `hipmj` command: film, equilibrium, run, compare (validate and sweep where built).

Units shown: um for eccentricity and film, MPa for pressure, N, N m, m/s, rad/s; vectors in
the cup grid frame unless a flag says anatomical. Bad input exits with code 2 and
hipmj's own message before any work starts.
"""
from __future__ import annotations

import argparse
import json
import re
import sys

import numpy as np

from . import __version__
from .errors import HipmjError
from .output.series import json_text


class Names:
    """The names of a registry (or any list) as argparse `choices`: shown in the usage and
    help, but every value passes argparse so that an unknown one is reported by the config
    validation, with the config field and the fix (hipmj's ConfigError, exit code 2)."""

    def __init__(self, names):
        self.names = tuple(names)

    def __iter__(self):
        return iter(self.names)

    def __contains__(self, value) -> bool:
        return True

    def __len__(self) -> int:
        return len(self.names)


def _names_help(what: str, names) -> str:
    return f"{what}: {' | '.join(names)}"


def _vec(text: str) -> np.ndarray:
    try:
        v = np.array([float(x) for x in text.replace(" ", "").split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three comma-separated numbers, e.g. 0,27,0") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected three finite numbers")
    return v


#: a token that reads as a number or a comma-separated list of numbers with a leading
#: minus: argparse takes "-19,19,0" for an option, so "--e -19,19,0" becomes "--e=-19,19,0"
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)[\w.+\-, ]*$", re.IGNORECASE)


def join_negative_values(argv: list[str]) -> list[str]:
    """argv with every `--flag -value` (a long option followed by a token that starts with
    '-' and a digit: a negative number or grid-frame vector) joined into `--flag=-value`,
    so that argparse reads the value instead of an unknown option. Tokens after `--` stay."""
    out: list[str] = []
    k = 0
    while k < len(argv):
        a = argv[k]
        if a == "--":
            out += argv[k:]
            break
        if (a.startswith("--") and "=" not in a and k + 1 < len(argv)
                and _NEGATIVE_VALUE.match(argv[k + 1])):
            out.append(f"{a}={argv[k + 1]}")
            k += 2
            continue
        out.append(a)
        k += 1
    return out


#: string options that must not be empty ("" would otherwise fall back on a default)
_NON_EMPTY = {"config": "give the path of a TOML file, or leave --config out for the defaults",
              "velocity_model": "goenka-booker or modified, or leave the flag out",
              "dynamics": "massless or inertial, or leave the flag out",
              "initial_state": "equilibrium or given, or leave the flag out",
              "preset": "default, paper or paper-literal",
              "out": "give a folder name, e.g. --out results/my-run",
              "resume": "give the results folder to continue",
              "scheduler": "give a Dask scheduler address, or leave --scheduler out",
              "sweep_file": "give the path of a SWEEP.toml"}


def check_non_empty(args) -> None:
    """ConfigError for a string option given as '' (or blanks): never a silent default."""
    from .errors import ConfigError
    for name, fix in _NON_EMPTY.items():
        v = getattr(args, name, None)
        if isinstance(v, str) and not v.strip():
            raise ConfigError("--" + name.replace("_", "-"), f"is empty ({v!r})", fix)


def _config_args(p: argparse.ArgumentParser):
    p.add_argument("--config", help="TOML config file (sections as in the README)")
    from .config import PRESETS
    p.add_argument("--preset", default="default", choices=Names(PRESETS), help=_names_help("preset", PRESETS))
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one config value, e.g. --set grid.n_theta=64 (repeatable)")


def _load(args, extra=()):
    from .config import load_config
    from .errors import ConfigError
    extra = tuple(extra)
    if getattr(args, "allow_aperiodic", False):
        extra += ("gait.allow_aperiodic=true",)
    cfg = load_config(args.config, args.preset, tuple(args.set) + extra)
    until = getattr(args, "until", None)
    if until is not None and not (np.isfinite(until) and until > cfg.run.t_start_s):
        raise ConfigError("--until", f"must be a finite time after run.t_start_s = {cfg.run.t_start_s} s, got {until!r}",
                          "give the simulated end time in seconds, e.g. --until 0.02")
    return cfg


def _film_overrides(args) -> list:
    """The film command's own flags as config overrides (they win over --set)."""
    extra = []
    if args.n is not None:
        extra += [f"grid.n_theta={args.n}", f"grid.n_phi={args.n if args.m is None else args.m}"]
    elif args.m is not None:
        extra += [f"grid.n_phi={args.m}"]
    for flag, key in (("beta", "grid.beta_deg"), ("Rc", "geometry.Rc_m"), ("c", "geometry.c_m"), ("mu", "fluid.mu_Pas")):
        if getattr(args, flag) is not None:
            extra.append(f"{key}={getattr(args, flag)!r}")
    if args.velocity_model is not None:
        extra.append(f"film.velocity_model={json.dumps(args.velocity_model)}")
    return extra


def cmd_film(args) -> int:
    import time
    from .ehl import film_outputs, film_solver
    from .errors import ConfigError
    from .film import FilmState
    cfg = _load(args, _film_overrides(args))
    geo, fluid, grid = cfg.geometry, cfg.fluid, cfg.grid
    if cfg.bearing.deformation_model == "none" and not np.linalg.norm(args.e) * 1e-6 < geo.c_m:
        raise ConfigError("--e", f"|e| = {np.linalg.norm(args.e):.6g} um is not inside the clearance "
                          f"c = {geo.c_m * 1e6:.6g} um (the head would touch the cup)",
                          "give an eccentricity in um with |e| < c, e.g. --e 0,27,0")
    solver = film_solver(cfg, args.squeeze)
    state = FilmState.of(args.e * 1e-6, args.v, args.omega)
    t = time.perf_counter()
    try:
        r = solver.solve_steady(state, args.method)
    except ConfigError as ex:
        if ex.field != "method":
            raise
        raise ConfigError("--method", ex.problem, ex.fix) from None
    wall = time.perf_counter() - t
    if r.method != "continuation":   # compile and warm numba, then time a cold solve (the continuation: once)
        t = time.perf_counter()
        r = solver.solve_steady(state, r.method if solver.elastic else "auto")
        wall = time.perf_counter() - t
    velocity_model = cfg.film.velocity_model
    ela = film_outputs(cfg, solver, r, args.e * 1e-6, args.omega)
    out = {
        "inputs": {"e_um": args.e.tolist(), "v_mps": args.v.tolist(), "omega_radps": args.omega.tolist(),
                   "velocity_model": velocity_model, "grid": [grid.n_theta, grid.n_phi],
                   "squeeze": args.squeeze, "Rc_m": geo.Rc_m, "c_m": geo.c_m, "mu_Pas": fluid.mu_Pas,
                   "frame": "cup grid frame"},
        "force_N": r.force_N.tolist(), "force_magnitude_N": float(np.linalg.norm(r.force_N)),
        "friction_N": r.friction_N.tolist(), "friction_torque_Nm": r.friction_torque_Nm.tolist(),
        "hmin_um": r.hmin_m * 1e6, "hmin_at_deg": [np.rad2deg(r.hmin_theta_rad), np.rad2deg(r.hmin_phi_rad)],
        "pmax_MPa": r.pmax_Pa / 1e6, "pmax_at_deg": [np.rad2deg(r.pmax_theta_rad), np.rad2deg(r.pmax_phi_rad)],
        "cavitated_fraction": r.cavitated_fraction, "solver_cycles": r.cycles, "residual": r.residual,
        "work_units": r.work_units, "wall_s": wall, "film_method": r.method,
    }
    out.update({k: v for k, v in ela.items() if k not in out})
    if args.json:
        print(json_text(out))
        return 0
    v3 = lambda a, f="{:.6g}": "(" + ", ".join(f.format(x) for x in a) + ")"
    rows = [("eccentricity e (um, grid frame)", v3(args.e)), ("head-centre velocity (m/s)", v3(args.v)),
            ("angular velocity (rad/s)", v3(args.omega)),
            ("velocity model", velocity_model), ("bearing", f"{cfg.bearing.material} ({cfg.bearing.deformation_model})"),
            ("squeeze term", "on" if args.squeeze else "off"), ("grid (intervals)", f"{grid.n_theta} x {grid.n_phi}"),
            ("fluid force (N)", v3(r.force_N)), ("|fluid force| (N)", f"{np.linalg.norm(r.force_N):.6g}"),
            ("friction force (N)", v3(r.friction_N)), ("friction torque (N m)", v3(r.friction_torque_Nm)),
            ("hmin (um)", f"{r.hmin_m * 1e6:.6g} at theta, phi = {np.rad2deg(r.hmin_theta_rad):.2f}, "
                          f"{np.rad2deg(r.hmin_phi_rad):.2f} deg"),
            ("pmax (MPa)", f"{r.pmax_Pa / 1e6:.6g} at theta, phi = {np.rad2deg(r.pmax_theta_rad):.2f}, "
                           f"{np.rad2deg(r.pmax_phi_rad):.2f} deg"),
            ("central film (um)", f"{ela['central_film_um']:.6g}"),
            ("contact radius, p > 1 % pmax (mm)", f"{ela['contact_radius_mm']:.4g}"),
            ("max deformation (um)", f"{ela['max_deformation_um']:.4g}"),
            ("Moes M, L", "n/a (rigid)" if ela["moes_M"] is None else f"{ela['moes_M']:.4g}, {ela['moes_L']:.4g}"),
            ("cavitated share of the cup", f"{r.cavitated_fraction:.3f}"),
            ("film method", r.method + (" (cycles: pseudo-time steps)" if r.method == "continuation" else "")),
            ("solver cycles / residual", f"{r.cycles} / {r.residual:.2e}"), ("wall time (s)", f"{wall:.4f}")]
    if "asperity_load_N" in ela:   # contact.model = "greenwood-tripp"
        rows[-2:-2] = [("lambda = hmin / sigma", f"{ela['lambda']:.4g}"),
                       ("asperity load (N)", f"{ela['asperity_load_N']:.6g}"),
                       ("asperity force (N)", v3(ela["asperity_force_N"])),
                       ("boundary friction (N)", v3(ela["boundary_friction_N"])),
                       ("asperity pmax (MPa)", f"{ela['asperity_pmax_MPa']:.6g}")]
    w = max(len(a) for a, _ in rows)
    for a, b in rows:
        print(f"{a:<{w}}  {b}")
    return 0


def cmd_equilibrium(args) -> int:
    from .api import equilibrium
    from .ehl import film_outputs, film_solver
    from .errors import ConfigError
    cfg = _load(args)
    flags = {"load_N": "--load", "omega_radps": "--omega", "time_s": "--time"}
    solver = film_solver(cfg, False)
    try:
        eq = equilibrium(cfg, load_N=args.load, omega_radps=args.omega, time_s=args.time, frame=args.frame,
                         note=lambda text: print(f"hipmj: note: --{text}", file=sys.stderr), solver=solver)
    except ConfigError as ex:
        if ex.field not in flags:
            raise
        raise ConfigError(flags[ex.field], ex.problem,
                          ex.fix.replace("an angular velocity, e.g.", "--omega, e.g. --omega")) from None
    W, omega = eq.load_N, eq.omega_radps
    out = {"load_grid_N": W.tolist(), "omega_grid_radps": np.asarray(omega).tolist(),
           "e_grid_um": (eq.e_m * 1e6).tolist(), "e_over_c": float(np.linalg.norm(eq.e_m) / cfg.geometry.c_m),
           "hmin_um": eq.film.hmin_m * 1e6, "pmax_MPa": eq.film.pmax_Pa / 1e6,
           "friction_N": eq.film.friction_N.tolist(), "relative_residual": eq.relative_residual,
           "newton_iterations": eq.iterations, "film_solves": eq.film_solves, "balance_method": eq.method}
    out.update({k: v for k, v in film_outputs(cfg, solver, eq.film, eq.e_m, omega).items() if k not in out})
    print(json_text(out) if args.json else "\n".join(f"{k:<20} {v}" for k, v in out.items()))
    return 0


def _refuse_with_resume(args, until_ok: bool = True) -> None:
    """--resume continues a run with the config it started with: a flag that would change
    it is an error, never silently ignored (--until is honoured by `run`: a new end time)."""
    from .errors import ConfigError
    flags = [("--config", args.config is not None), ("--preset", args.preset != "default"), ("--set", bool(args.set)),
             ("--out", args.out is not None), ("--force", args.force), ("--cycles", args.cycles is not None),
             ("--dynamics", args.dynamics is not None), ("--initial-state", args.initial_state is not None),
             ("--allow-aperiodic", args.allow_aperiodic),
             ("--velocity-model", getattr(args, "velocity_model", None) is not None),
             ("--until", args.until is not None and not until_ok)]
    for flag, given in flags:
        if given:
            raise ConfigError(flag, "cannot be combined with --resume: a resumed run keeps the folder, config and "
                              "settings it started with", f"leave {flag} out to resume"
                              + (", or start a new run with --out NEW" if flag != "--until" else
                                 " (hipmj run --resume honours --until; hipmj compare --resume does not)"))


def cmd_run(args) -> int:
    from .runs import run_to_folder
    extra = [f"film.velocity_model={json.dumps(args.velocity_model)}"] if args.velocity_model else []
    extra += [f"run.cycles={args.cycles}"] if args.cycles is not None else []
    extra += [f"dynamics.mode={json.dumps(args.dynamics)}"] if args.dynamics else []
    extra += [f"initial.mode={json.dumps(args.initial_state)}"] if args.initial_state else []
    if args.resume:
        _refuse_with_resume(args)
        s = run_to_folder(None, args.resume, progress=not args.no_progress, resume=True, t_end_s=args.until)
        out = args.resume
    else:
        cfg = _load(args, extra)
        out = args.out or f"results/run-{cfg.film.velocity_model}"
        s = run_to_folder(cfg, out, force=args.force, progress=not args.no_progress, t_end_s=args.until,
                          inputs={"--config": args.config})
    print(f"{s['status']}: {s['message']}\nresults in {out}/ (series.csv, summary.json, run.rrd, *.png)")
    return 0 if s["status"] == "completed" else 3


def cmd_compare(args) -> int:
    from .runs import compare
    extra = [f"run.cycles={args.cycles}"] if args.cycles is not None else []
    extra += [f"dynamics.mode={json.dumps(args.dynamics)}"] if args.dynamics else []
    extra += [f"initial.mode={json.dumps(args.initial_state)}"] if args.initial_state else []
    if args.resume:
        _refuse_with_resume(args, until_ok=False)
        out = args.resume
        res = compare(None, out, progress=not args.no_progress, parallel=not args.serial, resume=True)
    else:
        cfg = _load(args, extra)
        out = args.out or ("results/compare" if args.preset == "default" else f"results/compare-{args.preset}")
        res = compare(cfg, out, force=args.force, progress=not args.no_progress, parallel=not args.serial,
                      t_end_s=args.until)
    print(open(f"{out}/comparison.md").read())
    print(f"results in {out}/")
    return 0 if all(s.get("status") == "completed" for s in res["summaries"]) else 3


def build_parser() -> argparse.ArgumentParser:
    from .config import INITIAL_MODES, FilmOptions, dynamics_modes
    from .film import STEADY_METHODS
    from .velocity import VELOCITY_MODELS
    DYNAMICS_MODES = dynamics_modes()
    ap = argparse.ArgumentParser(prog="hipmj", description="Fluid-film lubrication of total hip replacements")
    ap.add_argument("--version", action="version", version=f"hipmj {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("film", help="solve the film for one state and print forces")
    _config_args(p)
    p.add_argument("--e", type=_vec, default=_vec("0,27,0"), help="eccentricity, um, grid frame (x,y,z)")
    p.add_argument("--v", type=_vec, default=_vec("0,0,0"), help="head-centre velocity, m/s, grid frame")
    p.add_argument("--omega", type=_vec, default=_vec("0,0,2"), help="angular velocity, rad/s, grid frame")
    p.add_argument("--velocity-model", default=None, choices=Names(VELOCITY_MODELS),
                   help=_names_help("surface velocity model", VELOCITY_MODELS) + " (default: film.velocity_model)")
    p.add_argument("--n", type=int, default=None, help="theta intervals (default: grid.n_theta of the config, 128)")
    p.add_argument("--m", type=int, default=None, help="phi intervals (default: = n)")
    p.add_argument("--beta", type=float, default=None, help="phi range start, deg (default: grid.beta_deg, 45)")
    p.add_argument("--squeeze", action="store_true", help="include the squeeze term dh/dt")
    p.add_argument("--method", default="auto", choices=Names(STEADY_METHODS),
                   help="elastic surfaces: " + _names_help("steady film method", STEADY_METHODS)
                   + " (auto: FAS, the pseudo-transient continuation where FAS fails; JSON film_method)")
    p.add_argument("--Rc", type=float, default=None, help="cup radius, m (default: geometry.Rc_m)")
    p.add_argument("--c", type=float, default=None, help="radial clearance, m (default: geometry.c_m)")
    p.add_argument("--mu", type=float, default=None, help="viscosity, Pa s (default: fluid.mu_Pas)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_film)

    p = sub.add_parser("equilibrium", help="steady load balance (eccentricity carrying a load)")
    _config_args(p)
    p.add_argument("--load", type=_vec, default=None, help="load on the head, N (default: the gait load at --time)")
    p.add_argument("--omega", type=_vec, default=None, help="angular velocity, rad/s")
    p.add_argument("--frame", choices=("grid", "anatomical"), default="grid", help="frame of --load/--omega")
    p.add_argument("--time", type=float, default=0.0, help="gait time for the default load, s")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_equilibrium)

    for name, fn, hl in (("run", cmd_run, "one coupled gait simulation"),
                         ("compare", cmd_compare, "both velocity models from the same state, compared")):
        p = sub.add_parser(name, help=hl)
        _config_args(p)
        if name == "run":
            p.add_argument("--velocity-model", default=None, choices=Names(VELOCITY_MODELS),
                           help=_names_help("surface velocity model (film.velocity_model)", VELOCITY_MODELS))
        p.add_argument("--cycles", type=int, default=None, help="walking cycles (default 4)")
        p.add_argument("--dynamics", default=None, choices=Names(DYNAMICS_MODES),
                       help=_names_help("dynamics mode (dynamics.mode)", DYNAMICS_MODES))
        p.add_argument("--initial-state", default=None, choices=Names(INITIAL_MODES),
                       help=_names_help("initial state (initial.mode)", INITIAL_MODES))
        p.add_argument("--until", type=float, default=None, help="stop at this simulated time, s")
        p.add_argument("--allow-aperiodic", action="store_true",
                       help="accept a gait table whose first and last rows disagree (the seam is blended)")
        p.add_argument("--out", default=None, help="results folder")
        p.add_argument("--force", action="store_true", help="overwrite an existing results folder")
        p.add_argument("--no-progress", action="store_true")
        if name == "compare":
            p.add_argument("--serial", action="store_true", help="run the models one after the other")
        p.add_argument("--resume", default=None, metavar="DIR",
                       help="continue an interrupted run (or compare) from its results folder's checkpoints")
        p.set_defaults(func=fn)
    p = sub.add_parser("validate", help="the validation report: Table 1, asymptote, velocity figures, mesh study")
    p.add_argument("--out", default="results/validation", help="results folder")
    p.add_argument("--quick", action="store_true", help="coarse grids only (minutes), for a first look")
    p.add_argument("--force", action="store_true", help="overwrite an existing results folder")
    p.add_argument("--json", action="store_true", help="print the JSON instead of the Markdown")
    p.add_argument("--compare-dir", action="append", default=None, metavar="DIR",
                   help="a `hipmj compare` results folder to check the paper's claims against (repeatable)")
    p.set_defaults(func=lambda a: __import__("hipmj.validate", fromlist=["cli_main"]).cli_main(a))
    p = sub.add_parser("sweep", help="parameter study: many runs from a SWEEP.toml (process pool or Dask)")
    p.add_argument("sweep_file", help="SWEEP.toml: a base config plus the parameters to vary")
    p.add_argument("--out", default=None, help="results folder (default results/sweep-<name>)")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    p.add_argument("--local-pool", action="store_true", help="use a local process pool even if Dask is installed")
    p.add_argument("--resume", action="store_true", help="skip cases whose results are complete")
    p.add_argument("--force", action="store_true", help="overwrite an existing results folder")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=lambda a: __import__("hipmj.sweep", fromlist=["cli_main"]).cli_main(a))
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(join_negative_values(list(sys.argv[1:] if argv is None else argv)))
    try:
        check_non_empty(args)
        return args.func(args)
    except HipmjError as ex:
        print(f"hipmj: error: {ex}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # Ctrl-C outside a run's own stop handler (during set-up, before any folder exists)
        print("hipmj: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (`hipmj film | head`): no traceback
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
