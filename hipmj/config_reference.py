"""docs/config.md, generated from the config dataclasses: every key with its unit, default
and allowed values.

    python -m hipmj.config_reference --write     # rewrite docs/config.md
    python -m hipmj.config_reference --check     # exit 1 if docs/config.md is out of date

Sections, keys and defaults come from `hipmj.config.SECTION_CLASSES`; units from the key
name's suffix (SI, the project's naming rule); the names allowed for a registry-backed key
from its registry; the rest from `KEY_DOCS` below (what the key means and the range its
section's validation enforces). A key without an entry there is listed as undocumented.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import MISSING, fields
from pathlib import Path

from .config import INITIAL_MODES, PRESETS, SECTION_CLASSES, contact_models, dynamics_modes

__all__ = ["KEY_DOCS", "unit_of", "config_reference_markdown"]

#: key name suffix -> unit (longest suffix first)
UNITS = (("_per_Pa", "1/Pa"), ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_Pas", "Pa s"), ("_Pa", "Pa"), ("_um", "um"),
         ("_deg", "deg"), ("_kg", "kg"), ("_N", "N"), ("_m", "m"), ("_s", "s"))


def _registry_names(key: str):
    from .reynolds.smoothers import SMOOTHERS
    from .reynolds.modifiers import FLOW_FACTOR_MODELS
    from .velocity import VELOCITY_MODELS
    from .viscosity import PIEZOVISCOSITY_MODELS
    from .elastic import DEFORMATION_MODELS
    from .elastic.materials import MATERIAL_NAMES
    return {"film.velocity_model": list(VELOCITY_MODELS), "dynamics.mode": list(dynamics_modes()),
            "solver.smoother": list(SMOOTHERS), "initial.mode": list(INITIAL_MODES),
            "contact.model": list(contact_models()), "bearing.material": list(MATERIAL_NAMES),
            "bearing.deformation": ["auto", *DEFORMATION_MODELS.names()],
            "fluid.piezoviscosity": list(PIEZOVISCOSITY_MODELS),
            "contact.flow_factors": list(FLOW_FACTOR_MODELS)}.get(key)


#: section.key -> (meaning, allowed values as the validation enforces them)
KEY_DOCS: dict[str, tuple[str, str]] = {
    "geometry.Rc_m": ("cup radius", "> 0, <= 1"),
    "geometry.c_m": ("radial clearance c = Rc - head radius", ">= 1e-9, < 0.1 Rc"),
    "fluid.mu_Pas": ("dynamic viscosity (Newtonian, isoviscous)", "1e-6 to 1e6"),
    "grid.n_theta": ("theta intervals of the cup grid (nodes = intervals + 1)", "integer 8 to 8192"),
    "grid.n_phi": ("phi intervals of the cup grid", "integer 8 to 8192"),
    "grid.beta_deg": ("start of the phi range (the grid frame's rim angle)", "[0, 180)"),
    "solver.levels": ("multigrid levels (unset: full depth; 3: the paper's V-cycle; 1: single grid)",
                      "unset or integer 1 to 30, coarsening must fit the grid"),
    "solver.coarsest": ("intervals of the coarsest level at full depth", "integer 1 to 10000"),
    "solver.cycle": ("multigrid cycle", "V or W"),
    "solver.smoother": ("relaxation of the multigrid cycle", ""),
    "solver.pre_sweeps": ("smoothing sweeps before the coarse correction", "integer 0 to 10000"),
    "solver.post_sweeps": ("smoothing sweeps after it (pre + post >= 1)", "integer 0 to 10000"),
    "solver.coarse_sweeps": ("sweeps on the coarsest level", "integer 1 to 10000"),
    "solver.tol": ("relative 2-norm of the complementarity residual of a single solve", "> 0"),
    "solver.max_cycles": ("cycles before a solve fails", "integer 1 to 100000"),
    "solver.cavitation": ("Swift-Stieber cavitation p >= 0 (false: full Sommerfeld)", "true, false"),
    "solver.full_multigrid": ("full multigrid for cold solves", "true, false"),
    "film.velocity_model": ("surface velocity model (Eqs. 4-5 or 6-14)", ""),
    "film.squeeze": ("squeeze term dh/dt in the Reynolds equation (false: the paper)", "true, false"),
    "dynamics.mode": ("how the head moves (a massless mode needs film.squeeze)", ""),
    "dynamics.head_mass_kg": ("head mass", "> 0"),
    "dynamics.gravity_anatomical_mps2": ("gravity, anatomical frame", "three finite numbers"),
    "integrator.atol_position_m": ("absolute error tolerance on e", "> 0"),
    "integrator.atol_velocity_mps": ("absolute error tolerance on de/dt (inertial mode)", "> 0"),
    "integrator.rtol": ("relative error tolerance", ">= 0"),
    "integrator.h_initial_s": ("first step", "> 0, h_min_s <= h_initial_s <= h_max_s"),
    "integrator.h_min_s": ("smallest step before a run stops", "> 0"),
    "integrator.h_max_s": ("largest step", "> 0"),
    "integrator.rule": ("step-size controller", "pi, standard or halving (the paper)"),
    "integrator.step_cap": ("inertial mode: h * omega_film <= step_cap (0: no cap)", ">= 0"),
    "integrator.rupture_hmin_m": ("a thinner film stops the run as ruptured (contact.model = none)", "> 0"),
    "integrator.balance_rtol": ("massless force balance tolerance, relative to the load", "> 0"),
    "integrator.film_tol": ("film solver tolerance inside a run (unset: the dynamics mode's default, "
                            "1e-6 massless, 1e-4 inertial)", "unset or > 0"),
    "integrator.warm_start": ("each stage's film solve starts from that stage's last field", "true, false"),
    "integrator.warm_extrapolation": ("warm starts extrapolated linearly in time", "true, false"),
    "integrator.reuse_jacobian": ("massless: Broyden-updated dF/d(de/dt) kept between stages", "true, false"),
    "integrator.force_reuse": ("inertial: film solved at stages 0 and 4 only, the rest predicted", "true, false"),
    "integrator.reuse_rtol": ("inertial: stage-4 prediction error that rejects a step", "> 0"),
    "gait.file": ("gait table ('' : the bundled reconstructed normal-walking cycle)", "a file path or ''"),
    "gait.format": ("format of gait.file", "hipmj or orthoload"),
    "gait.body_weight_N": ("body weight that scales %BW loads (unset: the file's '# body_weight_N:' header, "
                           "else 836 N)", "> 0"),
    "gait.period_s": ("cycle period of an OrthoLoad file whose time is in % of the cycle", "> 0"),
    "gait.allow_aperiodic": ("accept a table whose first and last rows disagree (seam blended)", "true, false"),
    "cup.inclination_deg": ("radiographic cup inclination", "0 to 90"),
    "cup.anteversion_deg": ("radiographic cup anteversion", "-45 to 60"),
    "initial.mode": ("initial head state: steady balance at rest, or given", ""),
    "initial.e_um": ("given initial eccentricity (|e| < c)", "three finite numbers"),
    "initial.v_mps": ("given initial head-centre velocity", "three finite numbers"),
    "initial.frame": ("frame of e_um and v_mps", "anatomical or grid"),
    "run.cycles": ("walking cycles simulated (unless duration_s > 0)", "integer >= 1"),
    "run.t_start_s": ("simulated start time", ">= 0"),
    "run.duration_s": ("simulated duration (0: run.cycles cycles)", ">= 0"),
    "output.field_interval_s": ("simulated time between pressure-field snapshots (Rerun)", "> 0"),
    "output.rerun": ("write the Rerun recording run.rrd", "true, false"),
    "output.plots": ("write the PNG plots", "true, false"),
    "fluid.piezoviscosity": ("pressure-viscosity law: mu(p) in the Reynolds coefficients (rigid and EHL "
                             "solves) and the shear stress; mineral-oil laws, none established for synovial "
                             "fluid", ""),
    "fluid.alpha_per_Pa": ("pressure-viscosity coefficient of 'barus'/'roelands' (0 with 'none')",
                           "0 to 1e-7; > 0 exactly when piezoviscosity is not 'none'"),
    "contact.model": ("what happens when the gap closes: stop (none), the penalty law (asperity, "
                      "uncalibrated) or Greenwood-Tripp asperity contact from [bearing] (greenwood-tripp; "
                      "rigid or elastic bulk surfaces)", ""),
    "bearing.material": ("named bearing pair (rigid: the paper; mom CoCrMo/CoCrMo, coc alumina, coc-zta, "
                         "mop CoCrMo/UHMWPE, cop ceramic/UHMWPE) filling every value left unset, or custom", ""),
    "bearing.deformation": ("surface deformation model (auto: none for rigid, constrained-column with a "
                            "liner, half-space otherwise)", ""),
    "bearing.head_E_Pa": ("Young's modulus of the head (unset: the material's)", "1e6 to 2e12"),
    "bearing.head_nu": ("Poisson's ratio of the head (unset: the material's)", "[0, 0.5)"),
    "bearing.cup_E_Pa": ("Young's modulus of the cup (the metal backing when there is a liner)", "1e6 to 2e12"),
    "bearing.cup_nu": ("Poisson's ratio of the cup (the backing when there is a liner)", "[0, 0.5)"),
    "bearing.liner_thickness_m": ("thickness of a soft liner on a rigid backing (unset: no liner)",
                                  "c < thickness < Rc; with liner_E_Pa and liner_nu"),
    "bearing.liner_E_Pa": ("Young's modulus of the liner (e.g. UHMWPE ~1 GPa)", "1e6 to 2e12"),
    "bearing.liner_nu": ("Poisson's ratio of the liner", "[0, 0.5)"),
    "bearing.head_Rq_m": ("RMS roughness of the head (unset: the material's; 'custom': smooth, 0); "
                          "lambda = hmin / sqrt(head_Rq^2 + cup_Rq^2)", ">= 0, combined below c"),
    "bearing.cup_Rq_m": ("RMS roughness of the cup's bearing surface (the liner when there is one)",
                         ">= 0, combined below c"),
    "contact.sigma_m": ("combined RMS roughness", "> 0"),
    "contact.stiffness_Pa": ("asperity contact pressure at zero gap", "> 0"),
    "contact.exponent": ("exponent of the contact law", "> 0"),
    "contact.friction": ("Coulomb (boundary) friction coefficient", ">= 0"),
    "contact.film_floor": ("Reynolds film floor, a fraction of sigma_m", "(0, 1]"),
    "contact.flow_factors": ("flow factors of rough surfaces in the Reynolds equation (patir-cheng: "
                             "pressure and shear flow factors, sigma from bearing.head_Rq_m / cup_Rq_m)", ""),
}


def unit_of(key: str) -> str:
    """The unit a key's name carries ('-' for none: counts, ratios, names, flags)."""
    for suffix, unit in UNITS:
        if key.endswith(suffix):
            return unit
    return "-"


def _fmt(v) -> str:
    if v is None:
        return "unset"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, tuple):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return repr(v)


def config_reference_markdown() -> str:
    """The text of docs/config.md."""
    out = ["# hipmj configuration reference", "",
           "Generated from the config dataclasses by `python -m hipmj.config_reference --write` "
           "(`tests/test_config_reference.py` checks it is up to date). A config file is TOML with "
           "these sections; `--set section.key=value` overrides one key; SI units, named in each key. "
           "Presets (`--preset`): " + ", ".join(f"`{p}`" for p in PRESETS) + " (hipmj/config.py, `PRESETS`).", ""]
    for sec, cls in SECTION_CLASSES.items():
        doc = " ".join((cls.__doc__ or "").split())
        out += [f"## [{sec}]", "", doc, "", "| key | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
        for f in fields(cls):
            if not f.init:
                continue
            key = f"{sec}.{f.name}"
            default = f.default if f.default is not MISSING else f.default_factory()
            meaning, allowed = KEY_DOCS.get(key, ("(undocumented)", ""))
            names = _registry_names(key)
            if names:
                allowed = ", ".join(names)
            out.append(f"| `{f.name}` | {unit_of(f.name)} | {_fmt(default)} | {allowed or '-'} | {meaning} |")
        out.append("")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hipmj.config_reference", description=__doc__.split("\n")[0])
    ap.add_argument("--write", action="store_true", help="rewrite docs/config.md of this checkout")
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/config.md is out of date")
    args = ap.parse_args(argv)
    text = config_reference_markdown()
    path = Path(__file__).resolve().parent.parent / "docs" / "config.md"
    if args.check:
        ok = path.is_file() and path.read_text(encoding="utf-8") == text
        print(f"{path}: {'up to date' if ok else 'out of date (run python -m hipmj.config_reference --write)'}")
        return 0 if ok else 1
    if args.write:
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}")
        return 0
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
