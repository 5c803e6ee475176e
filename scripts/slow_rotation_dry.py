"""Slow rotation towards the dry contact (docs/validation_ehl.md, "Slow rotation towards the
dry contact"): mom, 2 kN along the apex, 0.5 Pa s; the steady balance by the pseudo-transient
continuation from the Hertz start (the body of hipmj.equilibrium.continuation_equilibrium,
with a time limit), against the dry elastic contact on the same grid and kernel.

    python scripts/slow_rotation_dry.py N OMEGA [START_FACTOR [TIME_LIMIT_S]]

prints one line: RESULT (hmin, pmax and the second-moment radius against the dry contact,
steps, residual, wall) or FAIL (the continuation's message).
"""
import math
import sys
import time

import numpy as np

from hipmj.config import load_config
from hipmj.ehl import film_solver
from hipmj.elastic import formulas
from hipmj.elastic.contact import dry_contact
from hipmj.film import FilmState
from hipmj.grid import cup_apex
from hipmj.reynolds import pseudo_transient as PT


def main(n: int, om: float, factor: float = PT.START_FILM_FACTOR, limit: float = 600.0):
    A = cup_apex(math.pi / 4)
    W = 2000.0 * A
    omega = np.array([0.0, 0.0, om])
    cfg = load_config(overrides=(f"grid.n_theta={n}", f"grid.n_phi={n}", "bearing.material='mom'"))
    s = film_solver(cfg)
    g, Rc, c = s.grid, cfg.geometry.Rc_m, cfg.geometry.c_m
    d = dry_contact(g, Rc, c, cfg.bearing.reduced_modulus_Pa, 2000.0, A)
    a_dry = formulas.moment_radius(d.pressure_Pa, g.theta, g.phi, A, Rc)
    M, jdf = PT.moes_M(s, W, omega), PT.film_guess_m(s, W, omega)
    head = f"n={n} omega={om} factor={factor} M={M:.4g} jdf_nm={jdf * 1e9:.4g} dry_pmax={d.pmax_Pa / 1e6:.4g} a_dry={a_dry * 1e3:.4g}"
    t0 = time.perf_counter()
    c0 = time.process_time()
    try:
        pt = PT.PseudoTransient(s)
        e0, p0 = PT.hertz_start(s, W, factor * jdf, step=pt.step)
        res = pt.run(e0, omega, p0, s.options.tol, load_N=W, rtol_N=1e-6, time_limit_s=limit)
        f = s.result_of_fields(FilmState(res.e_m, np.zeros(3), omega), res.steps, res.residual, 0.0,
                               s.elastic_floor_m, t0, "continuation")
    except Exception as ex:   # a measurement: report the failure and go on
        print(f"FAIL {head} wall={time.perf_counter() - t0:.1f} cpu={time.process_time() - c0:.1f}: "
              f"{type(ex).__name__}: {str(ex)[:400]}", flush=True)
        return
    a = formulas.moment_radius(f.pressure_Pa, g.theta, g.phi, A, Rc)
    bal = np.linalg.norm(f.force_N + f.friction_N + W) / 2000.0
    print(f"RESULT {head} hmin_nm={f.hmin_m * 1e9:.4g} pmax_MPa={f.pmax_Pa / 1e6:.4g} ratio={f.pmax_Pa / d.pmax_Pa:.4f} "
          f"a2={a * 1e3:.4g} aratio={a / a_dry:.4f} steps={res.steps} rej={res.rejected} res={res.residual:.2e} "
          f"stalled={res.stalled} bal={bal:.1e} wall={time.perf_counter() - t0:.1f} cpu={time.process_time() - c0:.1f}",
          flush=True)


if __name__ == "__main__":
    a = sys.argv[1:]
    main(int(a[0]), float(a[1]), *(float(x) for x in a[2:4]))
