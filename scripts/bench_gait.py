"""Coupled-run benchmark: what each speed lever buys, and what it costs in accuracy.

Prints one table, every row measured in this run on this machine:

* massless squeeze-film mode (the default) over two 20 ms windows (heel-strike load peak,
  t = 0.15-0.17 s, and swing, t = 0.80-0.82 s), both started from the steady equilibrium
  at the window start: the naive reference (cold, fully converged film solve at every
  stage, a fresh Jacobian at every stage, 2 ms step limit), then each lever switched on in
  turn up to the default;
* the paper's inertial mode without the squeeze term (`--preset paper`, modified velocity
  model: the Goenka-Booker run ruptures within 0.3 ms) over two 20 ms windows at the same
  instants, started from the paper's e0 and v0: the naive reference (cold converged solve
  per stage, the standard step rule, no reuse), then each lever in turn up to the default,
  and the default at a tenfold tighter integrator tolerance (what the integrator's own
  error is);
  (these lever rows run the paper's rigid surfaces, bearing.material = "rigid": the levers
  are those of the Cash-Karp film solves)
* the inertial mode near equilibrium (2 ms at heel strike from the steady equilibrium),
  where the force reuse pays: reuse off and on;

with wall time per simulated ms, steps, stages, film solves and V-cycles per simulated
second, and the largest deviation of hmin, pmax, friction and e from the naive reference
of the same window; then peak memory, profile summaries of the default massless and
inertial heel-strike windows, and (with --full-cycle) one whole walking cycle per velocity
model in the default massless mode; with --elastic the main job's rows: `--cycles` walking
cycles per velocity model on rigid surfaces and on the default CoCrMo-on-CoCrMo ones
(transient EHL, hipmj.dynamics.massless_ehl) in the same run, their wall-time ratio, film
solves and conjugate-gradient iterations per cycle, and a profile of one elastic cycle (a
separate run: the timed rows run without the profiler).

    python scripts/bench_gait.py [--grid 64] [--full-cycle] [--span 0.02] [--out FILE.md]
    python scripts/bench_gait.py --elastic [--cycles 1] [--out FILE.md]
"""
from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import resource
import sys
import time

import numpy as np

import hipmj.film as film_module
from hipmj.config import load_config
from hipmj.simulate import Loading, simulate

WINDOWS = {"heel-strike": 0.15, "swing": 0.80}
_cycles = [0]


def _count_cycles():
    """Count V-cycles of every film solve (wraps FilmSolver.solve; the bench only)."""
    solve = film_module.FilmSolver.solve

    def counted(self, *a, **k):
        r = solve(self, *a, **k)
        _cycles[0] += self.last_status[1]
        return r
    film_module.FilmSolver.solve = counted


def run_case(preset, overrides, t0, span, profile=False):
    cfg = load_config(preset=preset, overrides=tuple(overrides) + (f"run.t_start_s={t0}",))
    prof = cProfile.Profile() if profile else None
    _cycles[0] = 0
    t = time.perf_counter()
    if prof:
        prof.enable()
    out = simulate(cfg, t_end_s=t0 + span)
    if prof:
        prof.disable()
    wall = time.perf_counter() - t
    return cfg, out, wall, _cycles[0], prof


def numba_kernels():
    """(file name, function name) of every numba-compiled function of the hipmj modules loaded."""
    from numba.core.registry import CPUDispatcher
    out = set()
    for mod in list(sys.modules.values()):
        if getattr(mod, "__name__", "").startswith("hipmj") and getattr(mod, "__file__", None):
            for name, obj in vars(mod).items():
                if isinstance(obj, CPUDispatcher) and getattr(obj.py_func, "__module__", None) == mod.__name__:
                    out.add((os.path.basename(mod.__file__), name))
    return out


def profile_table(prof, top=10):
    st = pstats.Stats(prof, stream=io.StringIO())
    total = sum(v[2] for v in st.stats.values())
    lines = ["| function | share of run time (own time) |", "|---|---|"]
    for (fn, line, name), v in sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:top]:
        lines.append(f"| {name} ({fn.split('/')[-1]}:{line}) | {100 * v[2] / total:.1f} % |")
    # everything outside the film solves: integrator, dynamics, MuJoCo, gait, Python glue
    in_film = sum(v[3] for (fn, line, name), v in st.stats.items()
                  if (fn.endswith("film.py") and name == "solve")
                  or (fn.endswith("transient.py") and name in ("solve", "solve_balanced")))
    kernels = numba_kernels()
    in_kernels = sum(v[2] for (fn, line, name), v in st.stats.items() if (os.path.basename(fn), name) in kernels)
    lines.append(f"| *inside the film solves (FilmSolver.solve, TransientFilmStep.solve and solve_balanced; "
                 f"cumulative)* | {100 * in_film / total:.1f} % |")
    lines.append(f"| *of which numba kernels* | {100 * in_kernels / total:.1f} % |")
    lines.append(f"| *outside the film solves (integrator, MuJoCo, dynamics, gait)* | {100 * (1 - in_film / total):.1f} % |")
    return "\n".join(lines)


def deviations(rec, ref):
    """Largest deviation from the reference at the reference's record times (linear
    interpolation), relative to the reference's largest value (hmin, pmax, friction) or
    smallest |e| (e)."""
    t = ref["time_s"]

    def interp(a, col):
        return np.interp(t, a["time_s"], col)
    dev = {}
    for name, f in (("hmin", lambda r: r["hmin_m"]), ("pmax", lambda r: r["pmax_Pa"]),
                    ("friction", lambda r: np.linalg.norm(r["friction_N"], axis=1))):
        x, y = interp(rec, f(rec)), f(ref)
        dev[name] = float(np.max(np.abs(x - y) / np.abs(y).max()))
    e = np.stack([interp(rec, rec["e_m"][:, k]) for k in range(3)], axis=1)
    de = np.linalg.norm(e - ref["e_m"], axis=1)
    dev["e"] = float(np.max(de) / np.linalg.norm(ref["e_m"], axis=1).min())
    dev["e_nm"] = float(np.max(de) * 1e9)
    # what a comparison over a window reads: the thinnest film, the highest pressure and the
    # time-mean friction of the window (pointwise values of a film oscillating at ~16 kHz,
    # sampled every few us, also carry the linear interpolation's error)
    def tmean(a, y):
        t = a["time_s"]
        return float(0.5 * np.sum((y[1:] + y[:-1]) * np.diff(t)) / (t[-1] - t[0]))
    fr, fref = np.linalg.norm(rec["friction_N"], axis=1), np.linalg.norm(ref["friction_N"], axis=1)
    dev["w_hmin"] = abs(rec["hmin_m"].min() / ref["hmin_m"].min() - 1)
    dev["w_pmax"] = abs(rec["pmax_Pa"].max() / ref["pmax_Pa"].max() - 1)
    dev["w_friction"] = abs(tmean(rec, fr) / tmean(ref, fref) - 1)
    return dev


def main_job_rows(base, cycles, out_path):
    """The main job (massless, bundled gait) on rigid and on elastic (mom) surfaces, per
    velocity model, `cycles` cycles each, measured in this run: wall, steps, film solves and
    CG iterations per cycle, the elastic / rigid wall ratio; a profile of one elastic run."""
    simulate(load_config(overrides=tuple(base) + ("bearing.material='rigid'",)), t_end_s=1e-3)   # numba caches
    simulate(load_config(overrides=tuple(base)), t_end_s=1e-3)
    import hipmj.dynamics.massless_ehl as me
    rows, prof_text = [], ""
    # the last goenka-booker row: the elastic step with the Newton iteration on e around the
    # film solve (massless_ehl.BALANCED_STEP = False), the reference of the balanced step
    runs = [(m, b, True) for m in ("goenka-booker", "modified") for b in ("rigid", "mom")]
    runs.insert(2, ("goenka-booker", "mom", False))
    for model, bearing, balanced in runs:
        cfg = load_config(overrides=tuple(base) + (f"bearing.material='{bearing}'", f"film.velocity_model='{model}'"))
        T = cycles * Loading(cfg).period_s
        me.BALANCED_STEP = balanced
        t = time.perf_counter()
        try:
            out = simulate(cfg, t_end_s=T)
        finally:
            me.BALANCED_STEP = True
        wall = time.perf_counter() - t
        if not balanced:
            bearing = "mom, Newton on e"
        r = out.records
        rows.append(dict(model=model, bearing=bearing, wall=wall, steps=out.steps / cycles,
                         solves=out.film_solves / cycles, cg=out.extra.get("cg_iterations", 0) / cycles,
                         passes=out.extra.get("active_set_iterations", 0) / cycles,
                         status=out.status, hmin=float(r["hmin_m"].min()), pmax=float(r["pmax_Pa"].max())))
        print(rows[-1], flush=True)
    # the profile: one more elastic goenka-booker cycle, apart from the timed rows (cProfile's
    # own overhead is ~10 % of a run of many short calls)
    cfg = load_config(overrides=tuple(base) + ("film.velocity_model='goenka-booker'",))
    prof = cProfile.Profile()
    prof.enable()
    simulate(cfg, t_end_s=Loading(cfg).period_s)
    prof.disable()
    prof_text = profile_table(prof)
    cfg0 = load_config(overrides=tuple(base))
    md = [f"# hipmj bench_gait --elastic: grid {cfg0.grid.n_theta} x {cfg0.grid.n_phi}, {cycles} cycle(s) per run, "
          f"{time.strftime('%Y-%m-%d %H:%M')}", "",
          "| velocity model | bearing | wall s | wall / rigid | steps per cycle | film solves per cycle | "
          "CG iterations per cycle | active-set passes per cycle | min hmin (um) | max pmax (MPa) | status |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        rigid = next(x for x in rows if x["model"] == r["model"] and x["bearing"] == "rigid")
        md.append(f"| {r['model']} | {r['bearing']} | {r['wall']:.1f} | {r['wall'] / rigid['wall']:.2f} | "
                  f"{r['steps']:.0f} | {r['solves']:.0f} | {r['cg']:.0f} | {r['passes']:.0f} | {r['hmin'] * 1e6:.4g} | "
                  f"{r['pmax'] / 1e6:.4g} | {r['status']} |")
    md += ["", "Film solves: Cash-Karp stage solves (rigid: multigrid V-cycles) or backward-Euler "
           "complementarity solves (mom: PCG, hipmj.reynolds.transient; one balanced solve per step, "
           "the force balance its constraint, or with 'Newton on e' the reference: a Newton "
           "iteration on e around the plain solve).", "",
           "Profile of one elastic goenka-booker cycle, run after the timed rows (own time per function, top 10):",
           "", prof_text]
    text = "\n".join(md)
    print("\n" + text)
    if out_path:
        with open(out_path, "w") as fh:
            fh.write(text + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grid", type=int, default=None, help="grid intervals (default: the config default)")
    ap.add_argument("--full-cycle", action="store_true", help="also one whole massless cycle per velocity model")
    ap.add_argument("--span", type=float, default=0.02, help="window length of the massless and paper rows, s")
    ap.add_argument("--near-span", type=float, default=0.002, help="window of the near-equilibrium inertial rows, s")
    ap.add_argument("--only", choices=("massless", "paper", "near"), action="append", default=None,
                    help="run only these sections (repeatable)")
    ap.add_argument("--out", default=None, help="also write the tables as Markdown")
    ap.add_argument("--elastic", action="store_true",
                    help="only the main job's rows: rigid against elastic (mom) surfaces, --cycles cycles per model")
    ap.add_argument("--cycles", type=int, default=1, help="walking cycles per model of the --elastic rows")
    args = ap.parse_args(argv)
    base = []
    if args.grid:
        base = [f"grid.n_theta={args.grid}", f"grid.n_phi={args.grid}"]
    if args.elastic:
        return main_job_rows(base, args.cycles, args.out)
    base = base + ["bearing.material='rigid'"]
    cfg0 = load_config(overrides=tuple(base))
    n = cfg0.grid.n_theta
    _count_cycles()
    # warm numba's cache before timing anything
    simulate(load_config(overrides=tuple(base)), t_end_s=1e-4)
    simulate(load_config(preset="paper", overrides=tuple(base)), t_end_s=2e-6)

    naive_m = ["integrator.warm_start=false", "integrator.reuse_jacobian=false", "integrator.film_tol=1e-8",
               "integrator.h_max_s=2e-3"]
    # (Broyden before film_tol: a fresh finite-difference Jacobian at film_tol 1e-6 is
    # noise, its perturbed solves need no cycle, and Newton stalls: measured 3x slower)
    massless = [("naive: cold converged solve per stage, fresh Jacobian, h <= 2 ms", naive_m),
                ("+ warm start per stage (extrapolated in time)", naive_m[1:]),
                ("+ Broyden Jacobian reuse", naive_m[2:]),
                ("+ film_tol 1e-6 (= massless default)", naive_m[3:]),
                ("+ h <= 5 ms (= default)", [])]
    paper = ["film.velocity_model='modified'"]
    naive_p = paper + ["integrator.warm_start=false", "integrator.film_tol=1e-8", "integrator.force_reuse=false",
                       "integrator.rule='standard'", "integrator.warm_extrapolation=false"]
    inertial = [("naive: cold converged solve per stage, standard step rule, no reuse", naive_p),
                ("+ warm start per stage", naive_p[:1] + naive_p[2:]),
                ("+ film_tol 1e-6", naive_p[:1] + ["integrator.film_tol=1e-6"] + naive_p[3:]),
                ("+ film_tol 1e-4 (= inertial default)", naive_p[:1] + naive_p[3:]),
                ("+ PI step control", naive_p[:1] + naive_p[3:4] + naive_p[5:]),
                ("+ warm start extrapolated in time (= the paper preset)", paper),
                ("+ force reuse with back-off (off in the paper preset)", paper + ["integrator.force_reuse=true"]),
                ("default at atol / 10 (the integrator's own error)",
                 paper + ["integrator.atol_position_m=1e-10", "integrator.atol_velocity_mps=1e-5"])]
    near = ["dynamics.mode='inertial'", "film.squeeze=false"]
    near_rows = [("inertial near equilibrium, reuse off", near + ["integrator.force_reuse=false"]),
                 ("+ force reuse (Broyden, stages 1-3 and 5 predicted; = default)", near),
                 ("reuse off at atol / 10 (the integrator's own error)",
                  near + ["integrator.force_reuse=false", "integrator.atol_position_m=1e-10",
                          "integrator.atol_velocity_mps=1e-5"])]
    sections = [("massless", "default", massless, args.span, WINDOWS),
                ("paper", "paper", inertial, args.span, WINDOWS),
                ("near", "default", near_rows, args.near_span, {"heel-strike": WINDOWS["heel-strike"]})]
    rows = []
    profiles = {}
    for sec, preset, levers, span, windows in sections:
        if args.only and sec not in args.only:
            continue
        for wname, t0 in windows.items():
            ref = None
            for k, (label, ov) in enumerate(levers):
                prof = wname == "heel-strike" and ("= default" in label or "= the paper preset" in label) and sec in ("massless", "paper")
                cfg, out, wall, cycles, pr = run_case(preset, base + ov, t0, span, profile=prof)
                if pr is not None:
                    profiles[sec] = profile_table(pr)
                rec = out.records
                if out.status != "completed":
                    label += f" [{out.status}]"
                if ref is None:
                    ref = rec
                dev = deviations(rec, ref) if rec is not ref else dict.fromkeys(("hmin", "pmax", "friction", "e", "e_nm", "w_hmin", "w_pmax", "w_friction"), 0.0)
                sim = out.t_end_s - t0
                rows.append(dict(mode=sec, window=wname, lever=label, wall_per_ms=wall / (sim * 1e3),
                                 steps=out.steps / sim, stages=6 * (out.steps + out.rejected) / sim,
                                 rejected=out.rejected, solves=out.film_solves / sim, cycles=cycles / sim,
                                 dev=dev, wall=wall))
                r = rows[-1]
                print(f"{sec:8s} {wname:11s} {label:64s} {r['wall_per_ms']:8.3f} s/ms  solves/s {r['solves']:9.0f} "
                      f"cyc/solve {cycles / max(out.film_solves, 1):.2f}  dev e {dev['e_nm']:.2f} nm hmin {dev['hmin']:.1e}",
                      flush=True)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    md = [f"# hipmj bench_gait: grid {n} x {cfg0.grid.n_phi}, {time.strftime('%Y-%m-%d %H:%M')}", "",
          "| mode | window | lever | wall s per sim. ms | steps/s | stages/s | rejected | film solves/s | V-cycles/s | "
          "max dev e (nm) | e | hmin | pmax | friction | window min hmin | window max pmax | window mean friction |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = r["dev"]
        md.append(f"| {r['mode']} | {r['window']} | {r['lever']} | {r['wall_per_ms']:.4f} | {r['steps']:.0f} | "
                  f"{r['stages']:.0f} | {r['rejected']} | {r['solves']:.0f} | {r['cycles']:.0f} | {d['e_nm']:.2f} | "
                  f"{d['e']:.1e} | {d['hmin']:.1e} | {d['pmax']:.1e} | {d['friction']:.1e} | {d['w_hmin']:.1e} | "
                  f"{d['w_pmax']:.1e} | {d['w_friction']:.1e} |")
    md += ["", "Deviations from the naive row of the same window: the largest pointwise difference "
           "(records interpolated linearly to the reference's times), relative to the reference's largest "
           "value (hmin, pmax, friction) or smallest |e| (e), e also in nm; and the relative difference of "
           "the window's thinnest film, highest pressure and time-mean friction. The 'atol / 10' row "
           "measures what the integrator's own tolerance allows.", "",
           f"Peak memory (max RSS of this process): {peak_mb:.0f} MB"]
    for sec, text in profiles.items():
        md += ["", f"Profile of the default {sec} heel-strike window (own time per function, top 10):", "", text]
    if args.full_cycle:
        md += ["", "## One walking cycle, default massless mode", "",
               "| velocity model | wall s | film solves | steps | status |", "|---|---|---|---|---|"]
        for m in ("goenka-booker", "modified"):
            cfg = load_config(overrides=tuple(base) + (f"film.velocity_model='{m}'",))
            t = time.perf_counter()
            out = simulate(cfg, t_end_s=Loading(cfg).period_s)
            md.append(f"| {m} | {time.perf_counter() - t:.1f} | {out.film_solves} | {out.steps} | {out.status} |")
            print(md[-1], flush=True)
    text = "\n".join(md)
    print("\n" + text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    sys.exit(main())
