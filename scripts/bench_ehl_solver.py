"""Coupled EHL film solve against the rigid solve on the same grid and state.

    PYTHONPATH=. python3 scripts/bench_ehl_solver.py [--n 64 128 256] [--mu 0.5 0.0025]
        [--material mom] [--gap-um -0.5] [--repeat 5]

Rows: grid, viscosity, rigid cold/warm solve time and cycles, elastic cold/warm time and
cycles, the per-cycle convergence factor (geometric mean of the residual history of the
coupled problem, w recomputed from the final p each cycle), deformation applies and work
units, force, pmax, hmin, max deformation. The state: e = (c + gap) along the cup apex,
omega = 1.5 rad/s about grid z; the rigid row at e = min(c + gap, 0.9 c). A warm solve re-solves at e (1 + 1e-4) from the previous
pressure (as the time stepper does). Each time is the fastest of `--repeat` solves, the rigid
and the elastic ones alternating (single timings on a shared machine spread by 2x);
elastic_over_rigid_cold is the issue's ratio.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from hipmj.config import Bearing, Fluid, Geometry, GridSpec, SolverOptions
from hipmj.elastic import get_deformation_model
from hipmj.errors import HipmjError
from hipmj.film import FilmSolver, FilmState
from hipmj.grid import cup_apex


def conv_factor(history, cycles):
    h = history[:cycles]
    if cycles < 2:
        return float("nan")
    return float((h[-1] / h[0]) ** (1.0 / (cycles - 1)))


def timed(solver, state, warm):
    t = time.perf_counter()
    r = solver.solve(state, warm=warm)
    return time.perf_counter() - t, r


def row(n, mu, material, gap_m, omega=1.5, repeat=5):
    geo = Geometry()
    b = Bearing(material=material)
    A = cup_apex(math.pi / 4)
    st = FilmState.of((geo.c_m + gap_m) * A, omega_radps=(0, 0, omega))
    st2 = FilmState.of((geo.c_m + gap_m) * (1 + 1e-4) * A, omega_radps=(0, 0, omega))
    out = {"n": n, "mu_Pas": mu}
    # the rigid film cannot reach an elastic state past the clearance: its row is at
    # e = min(c + gap, 0.9 c) on the same grid
    er = min(geo.c_m + gap_m, 0.9 * geo.c_m)
    rs, rs2 = (FilmState.of(er * f * A, omega_radps=(0, 0, omega)) for f in (1.0, 1 + 1e-4))
    rig = FilmSolver(geo, Fluid(mu_Pas=mu), GridSpec(n, n), SolverOptions())
    timed(rig, rs, False)   # compile / warm caches
    out["rigid_e_over_c"] = er / geo.c_m
    t = time.perf_counter()
    build = lambda g: get_deformation_model(b.deformation_model).build(g, geo.Rc_m, b)
    el = FilmSolver(geo, Fluid(mu_Pas=mu), GridSpec(n, n), SolverOptions(), deformation=build)
    out["operator_build_s"] = time.perf_counter() - t
    try:
        timed(el, st, False)
        # the rigid and the elastic solves alternate, `repeat` times each: every time is the
        # fastest of its repeats, so that both see the same state of a shared machine
        best = dict(rigid_cold_s=math.inf, rigid_warm_s=math.inf, elastic_cold_s=math.inf, elastic_warm_s=math.inf)
        for _ in range(repeat):
            for key, solver, state, warm in (("rigid_cold_s", rig, rs, False), ("rigid_warm_s", rig, rs2, True),
                                             ("elastic_cold_s", el, st, False), ("elastic_warm_s", el, st2, True)):
                dt, res = timed(solver, state, warm)
                best[key] = min(best[key], dt)
                if key == "rigid_cold_s":
                    out["rigid_cycles"] = res.cycles
                elif key == "elastic_cold_s":
                    r = res
                    out["elastic_cycles"] = r.cycles
                    out["conv_factor"] = conv_factor(el.residual_history, r.cycles)
                elif key == "elastic_warm_s":
                    out["elastic_warm_cycles"] = res.cycles
        out.update(best)
        out["elastic_over_rigid_cold"] = best["elastic_cold_s"] / best["rigid_cold_s"]
        out["applies"] = r.deformation_applies
        out["work_units"] = r.work_units
        out.update(F_N=float(np.linalg.norm(r.force_N)), pmax_MPa=r.pmax_Pa / 1e6, hmin_nm=r.hmin_m * 1e9,
                   wmax_um=r.max_deformation_m * 1e6)
    except HipmjError as ex:
        out["error"] = str(ex)[:120]
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[64, 128, 256])
    ap.add_argument("--mu", type=float, nargs="+", default=[0.5, 0.0025])
    ap.add_argument("--material", default="mom")
    ap.add_argument("--gap-um", type=float, default=-0.5)
    ap.add_argument("--repeat", type=int, default=5, help="solves per time (the fastest is reported)")
    a = ap.parse_args()
    for n in a.n:
        for mu in a.mu:
            r = row(n, mu, a.material, a.gap_um * 1e-6, repeat=a.repeat)
            print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()), flush=True)
