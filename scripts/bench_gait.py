"""Coupled-run benchmark: what each speed lever buys, and what it costs in accuracy.

Prints one table, every row measured in this run on this machine:

* massless squeeze-film mode over two 20 ms windows (heel-strike load peak at
  t = 0.15-0.17 s, swing at t = 0.80-0.82 s), both started from the steady equilibrium at
  the window start: the naive reference (cold, fully converged film solve at every stage,
  a fresh Jacobian at every stage, 2 ms step limit), then each lever switched on in turn
  up to the default;
* inertial mode (no squeeze) over 2 ms windows at the same two instants, naive (cold
  solves) and default (warm starts, film_tol);

with wall time per simulated ms, steps, stages, film solves and V-cycles per simulated
second, and the largest deviation of hmin, pmax, friction and e from the naive reference
of the same window; then peak memory, a profile summary of the default massless window,
and (with --full-cycle) one whole walking cycle per velocity model in the default mode.

    python scripts/bench_gait.py [--grid 64] [--full-cycle] [--out FILE.md]
"""
from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import resource
import sys
import time

import numpy as np

from hipmj.config import load_config
from hipmj.simulate import simulate

WINDOWS = {"heel-strike": 0.15, "swing": 0.80}


def run_case(overrides, t0, span):
    cfg = load_config(overrides=tuple(overrides) + (f"run.t_start_s={t0}",))
    t = time.perf_counter()
    out = simulate(cfg, t_end_s=t0 + span)
    wall = time.perf_counter() - t
    return cfg, out, wall


def deviations(rec, ref, c):
    """Largest deviation from the reference at the reference's record times (linear interp.)."""
    t = ref["time_s"]
    def interp(a, col):
        return np.interp(t, a["time_s"], col)
    dev = {}
    for name, f in (("hmin", lambda r: r["hmin_m"]), ("pmax", lambda r: r["pmax_Pa"]),
                    ("friction", lambda r: np.linalg.norm(r["friction_N"], axis=1))):
        x, y = interp(rec, f(rec)), f(ref)
        dev[name] = float(np.max(np.abs(x - y) / np.abs(y).max()))
    e = np.stack([interp(rec, rec["e_m"][:, k]) for k in range(3)], axis=1)
    dev["e"] = float(np.max(np.linalg.norm(e - ref["e_m"], axis=1)) / np.linalg.norm(ref["e_m"], axis=1).min())
    return dev


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grid", type=int, default=None, help="grid intervals (default: the config default)")
    ap.add_argument("--full-cycle", action="store_true", help="also one whole cycle per velocity model")
    ap.add_argument("--massless-span", type=float, default=0.02, help="window length, s")
    ap.add_argument("--inertial-span", type=float, default=0.002, help="window length, s")
    ap.add_argument("--out", default=None, help="also write the tables as Markdown")
    args = ap.parse_args(argv)
    base = []
    if args.grid:
        base = [f"grid.n_theta={args.grid}", f"grid.n_phi={args.grid}"]
    cfg0 = load_config(overrides=tuple(base))
    c = cfg0.geometry.c_m
    n = cfg0.grid.n_theta
    # warm numba's cache before timing anything
    simulate(load_config(overrides=tuple(base)), t_end_s=1e-4)
    simulate(load_config(preset="paper", overrides=tuple(base) + ("initial.mode='equilibrium'",)), t_end_s=2e-6)

    naive_m = ["integrator.warm_start=false", "integrator.reuse_jacobian=false", "integrator.film_tol=1e-8",
               "integrator.h_max_s=2e-3"]
    levers_m = [("naive: cold converged solve per stage, fresh Jacobian, h <= 2 ms", naive_m),
                ("+ warm start per stage", naive_m[1:]),
                ("+ film_tol 1e-6", naive_m[1:2] + naive_m[3:]),
                ("+ Broyden Jacobian reuse", naive_m[3:]),
                ("+ h <= 5 ms (= default)", [])]
    naive_i = ["dynamics.mode='inertial'", "film.squeeze=false", "integrator.warm_start=false",
               "integrator.film_tol=1e-8", "integrator.force_reuse=false"]
    levers_i = [("inertial naive: cold converged solve per stage", naive_i),
                ("inertial + warm start", naive_i[:2] + naive_i[3:]),
                ("inertial + film_tol 1e-6", naive_i[:2] + naive_i[4:]),
                ("inertial + force reuse (Broyden, 4 of 6 stages predicted; = default)", naive_i[:2])]
    rows = []
    profile_text = ""
    for mode, levers, span in (("massless", levers_m, args.massless_span), ("inertial", levers_i, args.inertial_span)):
        for wname, t0 in WINDOWS.items():
            ref = None
            for label, ov in levers:
                prof = None
                if mode == "massless" and wname == "heel-strike" and label.startswith("+ h <= 5"):
                    prof = cProfile.Profile()
                    prof.enable()
                cfg, out, wall = run_case(base + ov, t0, span)
                if prof is not None:
                    prof.disable()
                    sio = io.StringIO()
                    st = pstats.Stats(prof, stream=sio)
                    st.sort_stats("tottime").print_stats(8)
                    total = sum(v[2] for v in st.stats.values())
                    lines = ["| function | share of run time |", "|---|---|"]
                    for (fn, line, name), v in sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:8]:
                        lines.append(f"| {name} ({fn.split('/')[-1]}:{line}) | {100 * v[2] / total:.1f} % |")
                    profile_text = "\n".join(lines)
                rec = out.records
                if out.status != "completed":
                    label += f" [{out.status}]"
                if ref is None:
                    ref = rec
                dev = deviations(rec, ref, c) if rec is not ref else {k: 0.0 for k in ("hmin", "pmax", "friction", "e")}
                simulated = out.t_end_s - t0
                rows.append(dict(mode=mode, window=wname, lever=label, wall_per_ms=wall / (simulated * 1e3),
                                 steps=out.steps / simulated, stages=6 * (out.steps + out.rejected) / simulated,
                                 solves=out.film_solves / simulated, dev=dev, wall=wall))
                print(f"{mode:9s} {wname:12s} {label:62s} {wall / (simulated * 1e3):8.3f} s/ms  "
                      f"solves {out.film_solves:6d}  dev e {dev['e']:.1e} hmin {dev['hmin']:.1e}", flush=True)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    md = [f"# hipmj bench_gait: grid {n} x {cfg0.grid.n_phi}, {time.strftime('%Y-%m-%d %H:%M')}", "",
          "| mode | window | lever | wall s per sim. ms | steps/s | stages/s | film solves/s | max dev e | hmin | pmax | friction |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = r["dev"]
        md.append(f"| {r['mode']} | {r['window']} | {r['lever']} | {r['wall_per_ms']:.4f} | {r['steps']:.0f} | "
                  f"{r['stages']:.0f} | {r['solves']:.0f} | {d['e']:.1e} | {d['hmin']:.1e} | {d['pmax']:.1e} | {d['friction']:.1e} |")
    md += ["", "Deviations: largest difference from the naive row of the same window, relative to the "
           "reference's range (hmin, pmax, friction) or to |e| (e).", "",
           f"Peak memory (max RSS of this process): {peak_mb:.0f} MB", "",
           "Profile of the default massless heel-strike window (share of run time spent in each function itself, top 8):", "", profile_text]
    if args.full_cycle:
        md += ["", "## One walking cycle, default massless mode", "",
               "| velocity model | wall s | film solves | steps | status |", "|---|---|---|---|---|"]
        for m in ("goenka-booker", "modified"):
            cfg = load_config(overrides=tuple(base) + (f"film.velocity_model='{m}'",))
            t = time.perf_counter()
            out = simulate(cfg, t_end_s=1.1)
            md.append(f"| {m} | {time.perf_counter() - t:.1f} | {out.film_solves} | {out.steps} | {out.status} |")
            print(md[-1], flush=True)
        inert = [r for r in rows if r["mode"] == "inertial" and ("film_tol" in r["lever"] or "reuse" in r["lever"])]
        for r in inert:
            md.append(f"| {r['lever'].split(' (')[0]} ({r['window']} rate x 1100 ms, estimate) | {r['wall_per_ms'] * 1100:.0f} | "
                      f"{r['solves'] * 1.1:.0f} | {r['steps'] * 1.1:.0f} | estimate |")
    text = "\n".join(md)
    print("\n" + text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    sys.exit(main())
