"""Regenerate tests/data/rigid_reference.npz: rigid-film results of the code BEFORE the
film-thickness field (the test test_film_field.py asserts bit-for-bit equality with them).

    PYTHONPATH=<checkout of the reference commit> python3 tests/data/make_rigid_reference.py

The reference was made with main at 392832e (solver code as at a25bf17). Re-running it on a later commit only
reproduces the file if the rigid path is still bit-for-bit the same.
"""
import math
import os

import numpy as np

from hipmj.config import Contact, Fluid, Geometry, GridSpec, SolverOptions, load_config
from hipmj.film import FilmSolver, FilmState
from hipmj.grid import cup_apex
from hipmj.simulate import ConstantLoading, simulate

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "rigid_reference.npz")
A = cup_apex(math.pi / 4)
# (velocity model, squeeze, contact on, e (um), v (m/s), omega (rad/s))
FILM_CASES = [
    ("goenka-booker", False, False, (-12.0, 14.0, 3.0), (0.0, 0.0, 0.0), (0.3, -1.1, 0.7)),
    ("modified", True, False, (-15.0, 16.0, -4.0), (1e-4, -2e-4, 5e-5), (1.2, 0.4, -0.8)),
    ("goenka-booker", True, False, (-18.0, 19.0, 2.0), (-3e-5, 6e-5, 1e-5), (0.0, 0.0, 1.5)),
    ("modified", True, True, (-20.0, 21.0, 0.5), (-3e-5, 6e-5, 1e-5), (0.5, 0.2, 1.5)),
]
FIELDS = ("pressure_Pa", "force_N", "friction_N", "friction_torque_Nm", "hmin_m", "hmin_theta_rad",
          "hmin_phi_rad", "pmax_Pa", "pmax_theta_rad", "pmax_phi_rad", "cavitated_fraction", "cycles",
          "residual", "work_units", "contact_force_N", "contact_friction_N", "contact_fraction")
_INERTIAL = ("grid.n_theta=32", "grid.n_phi=32", "dynamics.mode='inertial'", "film.squeeze=false",
             "initial.mode='given'", "initial.frame='grid'", "initial.e_um=[-5,5,0]", "bearing.material='rigid'")
# (overrides, t_end_s); the goenka-booker inertial run ruptures after ~20 steps (the paper's
# wedge film alone), which is part of what it checks
# the paper's rigid surfaces (bearing.material = "rigid"; the default is "mom")
RUNS = {
    "massless": (("grid.n_theta=32", "grid.n_phi=32", "bearing.material='rigid'"), 0.01),
    "inertial": (_INERTIAL, 0.002),
    "inertial_modified": (_INERTIAL + ("film.velocity_model='modified'",), 0.002),
}


def film_cases():
    out = {}
    for k, (model, sq, con, e, v, w) in enumerate(FILM_CASES):
        contact = Contact(model="asperity", sigma_m=1.5e-6) if con else Contact()
        s = FilmSolver(Geometry(), Fluid(), GridSpec(48, 48), SolverOptions(), model, sq, contact)
        for warm in (False, True):
            st = FilmState.of(np.array(e) * 1e-6 * (1.0 + 0.01 * warm), v, w)
            r = s.solve(st, warm=warm)
            for f in FIELDS:
                out[f"film{k}_{int(warm)}_{f}"] = np.asarray(getattr(r, f))
    return out


def runs():
    out = {}
    for name, (ov, t_end) in RUNS.items():
        cfg = load_config(overrides=ov)
        rec = simulate(cfg, t_end_s=t_end).records
        for f in rec.dtype.names:
            out[f"run_{name}_{f}"] = np.asarray(rec[f])
    return out


if __name__ == "__main__":
    import hipmj
    print("hipmj from", hipmj.__file__)
    d = film_cases()
    d.update(runs())
    np.savez_compressed(OUT, **d)
    print("wrote", OUT, len(d), "arrays")
