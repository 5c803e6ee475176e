"""Frozen dataclasses for every input, TOML loading and validation, the paper preset.

SI units in every field. Validation happens here, before any work starts, and raises
ConfigError naming the field and the fix.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from .errors import ConfigError
from .reynolds.smoothers import SMOOTHERS


def _is_number(value) -> bool:
    """A real number (int or float, numpy scalars included), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _as_float(value) -> float:
    """float(value), with ints too large for a float mapped to +-inf (caught as non-finite)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _positive(name: str, value: float, fix: str):
    if not _is_number(value) or not math.isfinite(_as_float(value)) or value <= 0:
        raise ConfigError(name, f"must be a positive finite number, got {value!r}", fix)


def _finite(name: str, value, fix: str, lo: float = -math.inf, hi: float = math.inf,
            hi_open: bool = False, what: str = "") -> None:
    """A finite real number (not a bool) in [lo, hi] (or [lo, hi) with hi_open)."""
    ok = _is_number(value) and math.isfinite(_as_float(value))
    if ok:
        v = _as_float(value)
        ok = lo <= v and (v < hi if hi_open else v <= hi)
    if not ok:
        rng = what or (f"in [{lo:g}, {hi:g}{')' if hi_open else ']'}" if math.isfinite(hi)
                       else f">= {lo:g}" if math.isfinite(lo) else "")
        raise ConfigError(name, f"must be a finite number {rng}, got {value!r}".replace("  ", " "), fix)


def _integer(name: str, value, lo: int, hi: int, fix: str) -> None:
    """An integer (not a bool, not a float such as 64.0) in [lo, hi]."""
    if (not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_))
            or not lo <= value <= hi):
        raise ConfigError(name, f"must be an integer in [{lo}, {hi}], got {value!r}", fix)


def _boolean(name: str, value, fix: str) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(name, f"must be true or false, got {value!r}", fix)


def _choice(name: str, value, choices: tuple, what: str, fix: str | None = None) -> None:
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(name, f"unknown {what} {value!r}", fix or f"choose one of {list(choices)}")


#: Upper limits that keep a run inside memory; far beyond any sensible setting.
MAX_GRID_INTERVALS = 8192
MAX_LEVELS = 30
MAX_CYCLES = 100_000
#: run.cycles above this is refused: one gait cycle takes minutes of wall time on the
#: default grid, so 1000 cycles are already days; longer studies continue with --until.
MAX_RUN_CYCLES = 1000
#: the head mass (kg) a femoral head can have: 28-56 mm heads of alumina to CoCr weigh
#: about 0.03-0.5 kg; outside [1e-3, 10] kg the value is in the wrong unit
HEAD_MASS_RANGE_KG = (1e-3, 10.0)


def dynamics_modes():
    """The dynamics-mode registry (imported when first needed: the modes import the film
    solver and MuJoCo, which import this module)."""
    from .dynamics import DYNAMICS_MODES
    return DYNAMICS_MODES


@dataclass(frozen=True)
class Geometry:
    """Cup radius and radial clearance, m (paper: Rc = 14 mm, c = 30 um)."""
    Rc_m: float = 0.014
    c_m: float = 30e-6

    def __post_init__(self):
        _positive("geometry.Rc_m", self.Rc_m, "the cup radius in metres, e.g. 0.014")
        _positive("geometry.c_m", self.c_m, "the radial clearance in metres, e.g. 30e-6")
        if self.Rc_m > 1.0:
            raise ConfigError("geometry.Rc_m", f"cup radius {self.Rc_m} m is over 1 m",
                              "give the radius in metres, e.g. 0.014 for a 28 mm bearing")
        if self.c_m < 1e-9:
            raise ConfigError("geometry.c_m", f"clearance {self.c_m} m is below 1 nm, under the "
                              "surface roughness and the film solver's floating-point range",
                              "give the radial clearance in metres, e.g. 30e-6")
        if self.c_m >= 0.1 * self.Rc_m:
            raise ConfigError("geometry.c_m", f"clearance {self.c_m} m is not small against Rc = {self.Rc_m} m",
                              "the thin-film Reynolds equation needs c << Rc (typically c/Rc ~ 1e-3)")


@dataclass(frozen=True)
class Fluid:
    """Newtonian lubricant (paper: isoviscous, mu = 0.5 Pa s). piezoviscosity: 'none'
    (default), 'barus' or 'roelands' (hipmj.viscosity) with the pressure-viscosity
    coefficient alpha_per_Pa; not established for synovial fluid (mineral-oil laws, for
    sensitivity studies). The film solver (rigid and EHL) uses mu(p) in the Reynolds
    coefficients and the shear stress (hipmj.reynolds.modifiers)."""
    mu_Pas: float = 0.5
    piezoviscosity: str = "none"
    alpha_per_Pa: float = 0.0

    def __post_init__(self):
        fix = "dynamic viscosity in Pa s, e.g. 0.5 (the paper) or 0.001-0.01 (synovial fluid)"
        _positive("fluid.mu_Pas", self.mu_Pas, fix)
        if not 1e-6 <= self.mu_Pas <= 1e6:
            raise ConfigError("fluid.mu_Pas", f"viscosity {self.mu_Pas} Pa s is outside [1e-6, 1e6] Pa s", fix)
        _choice("fluid.piezoviscosity", self.piezoviscosity, ("none", "barus", "roelands"), "pressure-viscosity law")
        _finite("fluid.alpha_per_Pa", self.alpha_per_Pa, "a pressure-viscosity coefficient in 1/Pa, e.g. 2e-8 "
                "(mineral oil; none is established for synovial fluid), or 0 without piezoviscosity", lo=0.0, hi=1e-7)
        if (self.piezoviscosity == "none") != (self.alpha_per_Pa == 0.0):
            raise ConfigError("fluid.alpha_per_Pa", f"piezoviscosity {self.piezoviscosity!r} with alpha_per_Pa = "
                              f"{self.alpha_per_Pa!r}", "give alpha_per_Pa > 0 with 'barus' or 'roelands', "
                              "0 with 'none'")
        if self.piezoviscosity == "roelands" and not math.log(self.mu_Pas) + 9.67 > 0.0:
            raise ConfigError("fluid.mu_Pas", f"Roelands' law needs mu0 above 6.3e-5 Pa s, got {self.mu_Pas}",
                              "use 'barus', or a larger viscosity")


@dataclass(frozen=True)
class GridSpec:
    """Cup grid: intervals in theta and phi (nodes = intervals + 1), phi start beta. The
    default 128 x 128 is the coarsest grid on which the elastic main job's headline numbers
    hold against a grid twice as fine (docs/validation_ehl.md, "The main job on a finer
    grid"); the paper presets keep 64 x 64."""
    n_theta: int = 128
    n_phi: int = 128
    beta_deg: float = 45.0

    def __post_init__(self):
        for name in ("n_theta", "n_phi"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, (bool, np.bool_)) or v < 8:
                raise ConfigError(f"grid.{name}", f"must be an integer >= 8, got {v!r}", "use e.g. 64, 128 or 256 intervals")
            if v > MAX_GRID_INTERVALS:
                raise ConfigError(f"grid.{name}", f"{v} intervals is more than the {MAX_GRID_INTERVALS} a "
                                  "film workspace fits in memory", "use at most 1024 (256 is mesh-converged)")
        if not _is_number(self.beta_deg) or not (0.0 <= _as_float(self.beta_deg) < 180.0):
            raise ConfigError("grid.beta_deg", f"must be a number in [0, 180) degrees, got {self.beta_deg!r}",
                              "the paper uses 45")


@dataclass(frozen=True)
class SolverOptions:
    """Film solver settings.

    levels: multigrid levels (None: full depth down to `coarsest` intervals; 3: the
    paper's three-level V-cycle; 1: single-grid relaxation). cycle: "V" or "W".
    smoother: a name in `hipmj.reynolds.smoothers.SMOOTHERS` ("line": line Gauss-Seidel
    along phi, exact 1-D complementarity solve per line; "hybrid"; "point": projected point
    Gauss-Seidel). tol: relative 2-norm of the
    complementarity residual. cavitation: Swift-Stieber p >= 0 (False: full Sommerfeld).
    """
    levels: int | None = None
    coarsest: int = 4
    cycle: str = "V"
    smoother: str = "line"
    pre_sweeps: int = 2
    post_sweeps: int = 1
    coarse_sweeps: int = 20
    tol: float = 1e-8
    max_cycles: int = 60
    cavitation: bool = True
    full_multigrid: bool = True

    def __post_init__(self):
        if self.levels is not None:
            _integer("solver.levels", self.levels, 1, MAX_LEVELS,
                     "leave unset for full depth, or 3 for the paper's V-cycle")
        if not isinstance(self.cycle, str) or self.cycle not in ("V", "W"):
            raise ConfigError("solver.cycle", f"must be 'V' or 'W', got {self.cycle!r}", "use 'V'")
        if not isinstance(self.smoother, str) or self.smoother not in SMOOTHERS:
            raise ConfigError("solver.smoother", f"must be {SMOOTHERS.alternatives()}, got {self.smoother!r}",
                              f"use {SMOOTHERS.names()[0]!r}")
        for name in ("pre_sweeps", "post_sweeps", "coarse_sweeps", "max_cycles", "coarsest"):
            v = getattr(self, name)
            lo = 0 if name in ("pre_sweeps", "post_sweeps") else 1
            hi = MAX_CYCLES if name == "max_cycles" else 10_000
            default = getattr(SolverOptions, name)
            _integer(f"solver.{name}", v, lo, hi, f"use the default, {default}")
        if self.pre_sweeps + self.post_sweeps < 1:
            raise ConfigError("solver.pre_sweeps", "pre_sweeps + post_sweeps must be >= 1", "use 1 and 1")
        _positive("solver.tol", self.tol, "a relative residual such as 1e-8")
        _boolean("solver.cavitation", self.cavitation, "true (Swift-Stieber, p >= 0) or false (full Sommerfeld)")
        _boolean("solver.full_multigrid", self.full_multigrid, "true (the default) or false")


# ============================================================================ run config
INITIAL_MODES = ("equilibrium", "given")
FRAMES = ("anatomical", "grid")


def _vec3(name: str, value, fix: str) -> tuple:
    if isinstance(value, (str, bytes, dict, set, frozenset)) or not hasattr(value, "__iter__"):
        raise ConfigError(name, f"must be a list of three numbers, got {value!r}", fix)
    try:
        items = list(value)
    except TypeError:
        raise ConfigError(name, f"must be a list of three numbers, got {value!r}", fix) from None
    if not all(_is_number(x) for x in items):
        raise ConfigError(name, f"must be a list of three numbers, got {value!r}", fix)
    t = tuple(_as_float(x) for x in items)
    if len(t) != 3 or not all(math.isfinite(x) for x in t):
        raise ConfigError(name, f"must be three finite numbers, got {value!r}", fix)
    return t


def _check_type(name, value, types, fix):
    what = {"str": "a string", "bool": "true or false"}.get(types[0].__name__, types[0].__name__)
    if isinstance(value, bool) and bool not in types:
        raise ConfigError(name, f"must be {what}, got {value!r}", fix)
    if not isinstance(value, types):
        raise ConfigError(name, f"must be {what}, got {value!r}", fix)


@dataclass(frozen=True)
class FilmOptions:
    """Which Reynolds equation: surface velocity model and the squeeze term dh/dt."""
    velocity_model: str = "goenka-booker"
    squeeze: bool = True

    def __post_init__(self):
        from .velocity import VELOCITY_MODELS, get_velocity_model
        _check_type("film.velocity_model", self.velocity_model, (str,), " or ".join(VELOCITY_MODELS))
        try:
            get_velocity_model(self.velocity_model)
        except ConfigError as ex:
            raise ConfigError("film.velocity_model", ex.problem, ex.fix) from None
        _check_type("film.squeeze", self.squeeze, (bool,), "true (physics) or false (the paper)")


@dataclass(frozen=True)
class Dynamics:
    """Dynamics mode, a name in `hipmj.dynamics.DYNAMICS_MODES`: 'massless' (force balance
    solved for the head velocity, needs the squeeze term) or 'inertial' (the paper's
    M q'' = F through MuJoCo)."""
    mode: str = "massless"
    head_mass_kg: float = 0.1
    gravity_anatomical_mps2: tuple = (0.0, 0.0, -9.81)

    def __post_init__(self):
        dynamics_modes().check(self.mode)
        _positive("dynamics.head_mass_kg", self.head_mass_kg, "about 0.1 kg for a 28 mm CoCr head, 0.05 for alumina")
        lo, hi = HEAD_MASS_RANGE_KG
        if not lo <= self.head_mass_kg <= hi:
            raise ConfigError("dynamics.head_mass_kg", f"{self.head_mass_kg!r} kg is outside [{lo:g}, {hi:g}] kg, "
                              "no femoral head weighs that", "give the mass in kg: about 0.1 for a 28 mm CoCr head, "
                              "0.05 for alumina")
        object.__setattr__(self, "gravity_anatomical_mps2",
                           _vec3("dynamics.gravity_anatomical_mps2", self.gravity_anatomical_mps2, "e.g. [0, 0, -9.81]"))


@dataclass(frozen=True)
class Integrator:
    """Adaptive Cash-Karp settings. Tolerances are absolute, per component of the state:
    atol_position_m on e, atol_velocity_mps on de/dt (inertial mode only).
    step_cap: h * omega_film <= step_cap in the inertial mode (omega_film from the cheap
    stiffness estimate |F_fluid| / hmin); 0 disables it (the paper). rule: 'pi' (default:
    Hairer's PI controller, measured 3-4x fewer rejected steps than 'standard' on the
    paper's orbiting head), 'standard' or 'halving' (the paper). rupture_hmin_m: a film thinner than this stops the run as a
    rupture. balance_rtol: massless force balance, relative to the applied load.
    film_tol: the film solver's residual tolerance inside a run (replaces solver.tol there).
    Unset: 1e-6 in the massless mode (measured force error of a warm solve ~2e-8 relative;
    1e-5 is too loose there: Newton then stalls at ~2e-5 of the load, above balance_rtol),
    1e-4 in the inertial mode (measured force error <= 1e-5 relative, over 20x below what
    the default atol_velocity_mps lets a stage's force be off by: m * atol_v / h ~ 1 N of
    ~500 N; docs/architecture.md, "film tolerance").
    warm_start: each stage's film solve starts from that stage's last pressure field
    (false: a cold full-multigrid solve at every stage, the naive reference).
    warm_extrapolation: with warm_start, a stage's starting field is extrapolated linearly
    in time through that stage's last two fields (projected onto p >= 0, at most two of
    their spacings ahead); false: the last field as it is.
    reuse_jacobian: massless mode keeps dF/d(de/dt) between stages with Broyden updates
    (false: a fresh finite-difference Jacobian at every stage).
    force_reuse (inertial mode): solve the film at stages 0 and 4 of each step only and
    predict the force at the other four from a Broyden-updated Jacobian; a step whose
    stage-4 prediction misses the solved force by more than reuse_rtol (relative to the
    larger of |F| and the load) is rejected and retried, and the next 20 steps solve the film
    at every stage (40, 80, ... up to 5120 after misses in quick succession). reuse_rtol 3e-4:
    near equilibrium at heel strike the window's highest pressure then stays within 0.7 % of
    a run without reuse (1e-3: 2.1 %, for 5 % more speed; scripts/bench_gait.py). Not on
    elastic surfaces with film.squeeze = true (hipmj.dynamics.inertial_ehl: every stage solves
    its film step, whose force depends on the stage time through dt)."""
    atol_position_m: float = 1e-9
    atol_velocity_mps: float = 1e-4
    rtol: float = 0.0
    h_initial_s: float = 1e-6
    h_min_s: float = 1e-12
    h_max_s: float = 5e-3
    rule: str = "pi"
    step_cap: float = 0.5
    rupture_hmin_m: float = 1e-9
    balance_rtol: float = 1e-5
    film_tol: float | None = None
    warm_start: bool = True
    warm_extrapolation: bool = True
    reuse_jacobian: bool = True
    force_reuse: bool = True
    reuse_rtol: float = 3e-4

    def film_tolerance(self, mode: str) -> float:
        """The film solver's tolerance inside a run of dynamics mode `mode`."""
        if self.film_tol is not None:
            return self.film_tol
        return dynamics_modes().get(mode).film_tol_default   # the mode's registration

    def __post_init__(self):
        for name in ("atol_position_m", "atol_velocity_mps", "h_initial_s", "h_min_s", "h_max_s",
                     "rupture_hmin_m", "balance_rtol", "reuse_rtol"):
            _positive(f"integrator.{name}", getattr(self, name), "see the README's integrator section")
        if self.film_tol is not None:
            _positive("integrator.film_tol", self.film_tol, "e.g. 1e-6, or leave it unset for the mode's default")
        _finite("integrator.rtol", self.rtol, "use 0", lo=0.0)
        _finite("integrator.step_cap", self.step_cap, "use 0.5 (0 disables the cap)", lo=0.0)
        if not isinstance(self.rule, str) or self.rule not in ("standard", "halving", "pi"):
            raise ConfigError("integrator.rule", f"unknown rule {self.rule!r}", "pi, standard or halving")
        if self.h_initial_s < self.h_min_s or self.h_max_s < self.h_initial_s:
            raise ConfigError("integrator.h_initial_s", "needs h_min_s <= h_initial_s <= h_max_s", "e.g. 1e-12, 1e-6, 2e-3")


def contact_models() -> tuple[str, ...]:
    """The names contact.model accepts: the contact registry's models that the film solver
    uses (``hipmj.contact.contact_model_names(wired_only=True)``; that package imports
    neither numba nor this module at import time, so config stays importable without numba)."""
    from .contact import contact_model_names
    return contact_model_names(wired_only=True)


def __getattr__(name):
    # CONTACT_MODELS: read from the contact registry on every access (a model registered
    # after import is seen); a module-level __getattr__ (PEP 562) instead of a stale tuple
    if name == "CONTACT_MODELS":
        return contact_models()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class Contact:
    """What happens when the gap closes. 'none' (default): a film thinner than
    integrator.rupture_hmin_m stops the run as a rupture. 'asperity': a simple documented
    asperity-contact model lets the run continue: where the rigid gap h = c - e.e_r is below
    the combined roughness sigma_m, the surfaces carry a contact pressure
    p_c = stiffness_Pa * ((sigma_m - h)/sigma_m)^exponent and a Coulomb friction
    friction * p_c against the sliding direction, and the Reynolds equation sees the film
    max(h, film_floor * sigma_m). Not calibrated against a rough-surface model: a
    penalty law for carrying on past contact, nothing more. 'greenwood-tripp': the
    Greenwood & Tripp asperity model of hipmj.contact, with the roughness (Rq of each
    surface), E and nu of [bearing] and the pair's asperity parameters (its sigma_m,
    stiffness_Pa, exponent and friction are not used; film_floor is, times its sigma), on
    rigid bulk surfaces (bearing.deformation = 'none') or elastic ones (the surfaces then
    deform under the fluid and the asperity pressure together, hipmj.contact.elastic).
    flow_factors: 'none' (default, the smooth Reynolds equation) or 'patir-cheng' (the
    average Reynolds equation of Patir & Cheng with the roughness of [bearing],
    hipmj.reynolds.modifiers), independent of the contact model."""
    model: str = "none"
    sigma_m: float = 20e-9
    stiffness_Pa: float = 100e6
    exponent: float = 1.5
    friction: float = 0.1
    film_floor: float = 0.05
    flow_factors: str = "none"

    def __post_init__(self):
        from .reynolds.modifiers import FLOW_FACTOR_MODELS   # the registry (no numba)
        FLOW_FACTOR_MODELS.check(self.flow_factors)
        names = contact_models()
        if not isinstance(self.model, str) or self.model not in names:
            raise ConfigError("contact.model", f"unknown contact model {self.model!r}", f"choose one of {names}")
        for name, fix in (("sigma_m", "combined RMS roughness in metres, e.g. 20e-9"),
                          ("stiffness_Pa", "contact pressure at zero gap in Pa, e.g. 100e6"),
                          ("exponent", "e.g. 1.5"), ("film_floor", "a fraction of sigma_m, e.g. 0.05")):
            _positive(f"contact.{name}", getattr(self, name), fix)
        _finite("contact.friction", self.friction, "a boundary friction coefficient, e.g. 0.1", lo=0.0)
        if self.film_floor > 1.0:
            raise ConfigError("contact.film_floor", f"must be <= 1 (a fraction of sigma_m), got {self.film_floor!r}", "e.g. 0.05")


#: body weight (N) for a %BW gait table when neither gait.body_weight_N nor the file says
DEFAULT_BODY_WEIGHT_N = 836.0


@dataclass(frozen=True)
class Gait:
    """Gait table: a file path, or the name of a bundled reconstructed cycle
    ("normal-walking", "iso-14242-1": hipmj.gait.BUNDLED_GAITS; a name wins over a file of
    that name); '' = "normal-walking".

    body_weight_N (N) scales a %BW table. Unset (the default): the file's own
    '# body_weight_N:' header, else DEFAULT_BODY_WEIGHT_N (836 N). Set: it wins over the
    header (a published %BW table scaled to another patient). period_s (s): the cycle
    period of an OrthoLoad file whose time column is in % of the cycle."""
    file: str = ""
    format: str = "hipmj"
    body_weight_N: float | None = None
    allow_aperiodic: bool = False
    period_s: float | None = None

    def __post_init__(self):
        from .gait import BUNDLED_GAITS
        _check_type("gait.file", self.file, (str,), "a path to a gait CSV, or '' for the bundled cycle")
        if "\x00" in self.file:
            raise ConfigError("gait.file", f"{self.file!r} contains a NUL character", "give a valid file path")
        if not isinstance(self.format, str) or self.format not in ("hipmj", "orthoload"):
            raise ConfigError("gait.format", f"unknown format {self.format!r}", "hipmj or orthoload")
        if self.file in BUNDLED_GAITS and self.format != "hipmj":
            raise ConfigError("gait.format", f"the bundled cycle {self.file!r} is in hipmj's format, not {self.format!r}",
                              "drop gait.format or set it to \"hipmj\"")
        if self.body_weight_N is not None:
            _positive("gait.body_weight_N", self.body_weight_N,
                      "body weight in newtons, e.g. 836, or leave it unset for the file's header")
        if self.period_s is not None:
            _positive("gait.period_s", self.period_s, "the gait cycle period in seconds, e.g. 1.1")
        _check_type("gait.allow_aperiodic", self.allow_aperiodic, (bool,), "true or false")


@dataclass(frozen=True)
class Cup:
    """Cup orientation in the pelvis (radiographic, Murray): rotation anatomical -> grid."""
    inclination_deg: float = 45.0
    anteversion_deg: float = 15.0

    def __post_init__(self):
        for name, lo, hi in (("inclination_deg", 0.0, 90.0), ("anteversion_deg", -45.0, 60.0)):
            v = getattr(self, name)
            if not _is_number(v) or not (lo <= _as_float(v) <= hi):
                raise ConfigError(f"cup.{name}", f"must be a number in [{lo}, {hi}] degrees, got {v!r}",
                                  "typical: inclination 40-45, anteversion 15-20")


@dataclass(frozen=True)
class Initial:
    """Initial head state. 'equilibrium': at rest at the steady load balance of the first
    load sample; 'given': e_um (micrometres) and v_mps in `frame`."""
    mode: str = "equilibrium"
    e_um: tuple = (0.0, 0.0, 0.0)
    v_mps: tuple = (0.0, 0.0, 0.0)
    frame: str = "anatomical"

    def __post_init__(self):
        if not isinstance(self.mode, str) or self.mode not in INITIAL_MODES:
            raise ConfigError("initial.mode", f"unknown initial state {self.mode!r}", f"choose one of {INITIAL_MODES}")
        if not isinstance(self.frame, str) or self.frame not in FRAMES:
            raise ConfigError("initial.frame", f"unknown frame {self.frame!r}", f"choose one of {FRAMES}")
        object.__setattr__(self, "e_um", _vec3("initial.e_um", self.e_um, "three numbers in micrometres"))
        object.__setattr__(self, "v_mps", _vec3("initial.v_mps", self.v_mps, "three numbers in m/s"))


@dataclass(frozen=True)
class Run:
    """How long: `cycles` walking cycles from t_start_s, or `duration_s` when > 0."""
    cycles: int = 4
    t_start_s: float = 0.0
    duration_s: float = 0.0

    def __post_init__(self):
        if not isinstance(self.cycles, (int, np.integer)) or isinstance(self.cycles, bool) or self.cycles < 1:
            raise ConfigError("run.cycles", f"must be an integer >= 1, got {self.cycles!r}", "e.g. 4 (the paper)")
        if self.cycles > MAX_RUN_CYCLES:
            raise ConfigError("run.cycles", f"{self.cycles} cycles is more than the {MAX_RUN_CYCLES} a run may ask "
                              "for (a cycle takes minutes of wall time: this would run for weeks)",
                              f"ask for at most {MAX_RUN_CYCLES} (the paper uses 4); continue a finished "
                              "stretch with --until instead")
        for name in ("t_start_s", "duration_s"):
            v = getattr(self, name)
            if not _is_number(v) or not math.isfinite(_as_float(v)) or v < 0:
                raise ConfigError(f"run.{name}", f"must be a finite number >= 0, got {v!r}", "seconds")


@dataclass(frozen=True)
class Output:
    """Results: field snapshots every field_interval_s of simulated time (Rerun)."""
    field_interval_s: float = 0.01
    rerun: bool = True
    plots: bool = True

    def __post_init__(self):
        _positive("output.field_interval_s", self.field_interval_s, "seconds of simulated time, e.g. 0.01")
        _boolean("output.rerun", self.rerun, "true (write run.rrd) or false")
        _boolean("output.plots", self.plots, "true (write the PNG plots) or false")


# ============================================================================ bearing
_BEARING_VALUES = ("head_E_Pa", "head_nu", "cup_E_Pa", "cup_nu", "liner_thickness_m", "liner_E_Pa",
                   "liner_nu", "head_Rq_m", "cup_Rq_m")
_LINER_VALUES = ("liner_thickness_m", "liner_E_Pa", "liner_nu")


@dataclass(frozen=True)
class Bearing:
    """Bearing materials and surface deformation.

    material: a named pair of hipmj.elastic.materials (mom: the default, CoCrMo on CoCrMo;
    rigid: the paper, kept by the paper presets; coc, coc-zta,
    mop, cop; values and sources in the README, "Bearing materials") or 'custom'. A named
    pair fills every value left unset; a value given overrides it. head/cup E (Pa) and nu:
    the two bearing surfaces; with a liner (liner_thickness_m, liner_E_Pa, liner_nu: a soft
    liner on a rigid metal backing) the cup values are those of the shell. head_Rq_m,
    cup_Rq_m: RMS roughness of each surface (m; unset in 'custom': smooth, 0).
    deformation: a hipmj.elastic model ('none', 'half-space', 'constrained-column') or
    'auto': none for rigid, constrained-column with a liner, half-space otherwise.
    """
    material: str = "mom"
    deformation: str = "auto"
    head_E_Pa: float | None = None
    head_nu: float | None = None
    cup_E_Pa: float | None = None
    cup_nu: float | None = None
    liner_thickness_m: float | None = None
    liner_E_Pa: float | None = None
    liner_nu: float | None = None
    head_Rq_m: float | None = None
    cup_Rq_m: float | None = None

    def __post_init__(self):
        from .elastic import DEFORMATION_MODELS   # the registry (no numba: operators load lazily)
        from .elastic.materials import MATERIAL_NAMES, MATERIALS
        _choice("bearing.material", self.material, MATERIAL_NAMES, "bearing material")
        _choice("bearing.deformation", self.deformation, ("auto",) + DEFORMATION_MODELS.names(), "deformation model")
        for part in ("head", "cup", "liner"):
            E, nu = getattr(self, f"{part}_E_Pa"), getattr(self, f"{part}_nu")
            if E is not None:
                _finite(f"bearing.{part}_E_Pa", E, "Young's modulus in Pa, e.g. 230e9 (CoCrMo) or 1e9 (UHMWPE)",
                        lo=1e6, hi=2e12)
            if nu is not None:
                _finite(f"bearing.{part}_nu", nu, "Poisson's ratio, e.g. 0.3 (CoCrMo) or 0.4 (UHMWPE)",
                        lo=0.0, hi=0.5, hi_open=True)
        if self.liner_thickness_m is not None:
            _positive("bearing.liner_thickness_m", self.liner_thickness_m, "liner thickness in metres, e.g. 8e-3")
        for k in ("head_Rq_m", "cup_Rq_m"):
            if getattr(self, k) is not None:
                _finite(f"bearing.{k}", getattr(self, k), "RMS roughness in metres, e.g. 12.5e-9 (polished CoCrMo)",
                        lo=0.0)
        given = {k for k in _BEARING_VALUES if getattr(self, k) is not None}
        if self.material == "rigid" and given - {"head_Rq_m", "cup_Rq_m"}:
            k = sorted(given - {"head_Rq_m", "cup_Rq_m"})[0]
            raise ConfigError(f"bearing.{k}", "material 'rigid' has no elastic data",
                              "set bearing.material = 'custom' (or a named pair such as 'mom') to give moduli")
        named = MATERIALS.get(self.material, {})
        for k in _BEARING_VALUES:
            if getattr(self, k) is None and k in named:
                object.__setattr__(self, k, named[k])
        if self.material == "custom":
            need = ["head_E_Pa", "head_nu"] + (["cup_E_Pa", "cup_nu"] if self.liner_thickness_m is None else [])
            for k in need:
                if getattr(self, k) is None:
                    raise ConfigError(f"bearing.{k}", "material 'custom' needs it",
                                      "give the value, or choose a named material (mom, coc, coc-zta, mop, cop)")
        liner = [k for k in _LINER_VALUES if getattr(self, k) is not None]
        if liner and len(liner) < 3:
            k = [k for k in _LINER_VALUES if getattr(self, k) is None][0]
            raise ConfigError(f"bearing.{k}", "a liner needs its thickness, E and nu",
                              "give liner_thickness_m, liner_E_Pa and liner_nu (e.g. 8e-3, 1e9, 0.4), or none of them")
        for k in ("head_Rq_m", "cup_Rq_m"):
            if getattr(self, k) is None:
                object.__setattr__(self, k, 0.0)
        if self.deformation == "half-space" and self.material == "rigid":
            raise ConfigError("bearing.deformation", "the half-space model needs elastic surfaces, but the "
                              "material is 'rigid'", "choose a material such as 'mom', or deformation = 'none'")
        if self.deformation == "constrained-column" and not self.has_liner:
            raise ConfigError("bearing.deformation", f"the constrained-column model needs a liner, but "
                              f"material {self.material!r} has none",
                              "choose 'mop' or 'cop', give the liner_* values, or deformation = 'half-space'")

    @property
    def has_liner(self) -> bool:
        return self.liner_thickness_m is not None

    @property
    def deformation_model(self) -> str:
        """The hipmj.elastic model name ('auto' resolved)."""
        if self.deformation != "auto":
            return self.deformation
        if self.material == "rigid":
            return "none"
        return "constrained-column" if self.has_liner else "half-space"

    @property
    def reduced_modulus_Pa(self) -> float:
        """E* with 1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2 (Johnson), head against the cup's
        bearing surface (the liner when there is one); inf for 'rigid'."""
        if self.material == "rigid":
            return math.inf
        E2, nu2 = (self.liner_E_Pa, self.liner_nu) if self.has_liner else (self.cup_E_Pa, self.cup_nu)
        return 1.0 / ((1.0 - self.head_nu ** 2) / self.head_E_Pa + (1.0 - nu2 ** 2) / E2)

    @property
    def combined_Rq_m(self) -> float:
        """sqrt(Rq_head^2 + Rq_cup^2), m."""
        return math.hypot(self.head_Rq_m, self.cup_Rq_m)

    def check_geometry(self, geometry: "Geometry") -> None:
        """Checks against the cup: the liner thicker than the clearance and thinner than the cup
        radius (a thin layer on the backing); the combined roughness below the clearance."""
        if self.has_liner and not geometry.c_m < self.liner_thickness_m < geometry.Rc_m:
            raise ConfigError("bearing.liner_thickness_m", f"{self.liner_thickness_m} m is not between the "
                              f"clearance c = {geometry.c_m} m and the cup radius Rc = {geometry.Rc_m} m",
                              "give the liner thickness in metres, e.g. 8e-3 for a 28 mm bearing")
        if not self.combined_Rq_m < geometry.c_m:
            raise ConfigError("bearing.head_Rq_m", f"combined roughness {self.combined_Rq_m:.3g} m is not below the "
                              f"clearance c = {geometry.c_m} m", "give RMS roughness in metres, e.g. 12.5e-9")


@dataclass(frozen=True)
class RunConfig:
    geometry: Geometry = field(default_factory=Geometry)
    fluid: Fluid = field(default_factory=Fluid)
    grid: GridSpec = field(default_factory=GridSpec)
    solver: SolverOptions = field(default_factory=SolverOptions)
    film: FilmOptions = field(default_factory=FilmOptions)
    dynamics: Dynamics = field(default_factory=Dynamics)
    integrator: Integrator = field(default_factory=Integrator)
    gait: Gait = field(default_factory=Gait)
    cup: Cup = field(default_factory=Cup)
    initial: Initial = field(default_factory=Initial)
    run: Run = field(default_factory=Run)
    output: Output = field(default_factory=Output)
    contact: Contact = field(default_factory=Contact)
    bearing: Bearing = field(default_factory=Bearing)

    def __post_init__(self):
        for f in fields(self):
            sec = getattr(self, f.name)
            if not isinstance(sec, SECTION_CLASSES[f.name]):
                raise ConfigError(f.name, f"must be a {SECTION_CLASSES[f.name].__name__}, got {sec!r}",
                                  f"build it with hipmj.config.{SECTION_CLASSES[f.name].__name__}(...)")
            # a safety net for fields added without their own check: by annotation
            for k in fields(sec):
                if not k.init:
                    continue
                v, name = getattr(sec, k.name), f"{f.name}.{k.name}"
                if k.type in ("bool", bool):
                    _boolean(name, v, f"true or false (default {str(k.default).lower()})")
                elif k.type in ("float", float):
                    _finite(name, v, f"a number such as the default, {k.default!r}")
                elif k.type in ("str", str) and not isinstance(v, str):
                    raise ConfigError(name, f"must be a string, got {v!r}", f"e.g. the default, {k.default!r}")
        # the multigrid depth must fit the grid now, not when the film solver is built
        # (hipmj.grid.CupGrid makes the same check)
        lv = self.solver.levels
        if lv is not None:
            div = 2 ** (lv - 1)
            for name in ("n_theta", "n_phi"):
                n = getattr(self.grid, name)
                if n % div or n // div < 2:
                    k = div * max(2, round(n / div))
                    raise ConfigError(f"grid.{name}", f"{n} intervals cannot be coarsened {lv - 1} times for "
                                      f"solver.levels = {lv} (needs a multiple of {div} with at least 2 "
                                      f"intervals left)", f"use a multiple of {div}, e.g. {k}, fewer solver.levels, "
                                      "or leave solver.levels unset (full depth)")
        self.bearing.check_geometry(self.geometry)
        if self.contact.model == "greenwood-tripp":
            from .contact import ASPERITY_PARAMETERS
            b = self.bearing
            if b.material not in ASPERITY_PARAMETERS:
                raise ConfigError("bearing.material", f"contact.model = 'greenwood-tripp' needs a named elastic pair, "
                                  f"got {b.material!r}", f"choose one of {sorted(ASPERITY_PARAMETERS)}")
            if not b.combined_Rq_m > 0.0:
                raise ConfigError("bearing.head_Rq_m", "contact.model = 'greenwood-tripp' needs rough surfaces "
                                  "(head_Rq_m and cup_Rq_m are both 0)", "give the RMS roughness in metres, e.g. 12.5e-9")
        if self.contact.flow_factors != "none" and not self.bearing.combined_Rq_m > 0.0:
            raise ConfigError("bearing.head_Rq_m", f"contact.flow_factors = {self.contact.flow_factors!r} needs rough "
                              "surfaces (head_Rq_m and cup_Rq_m are both 0)",
                              "give the RMS roughness in metres (e.g. 12.5e-9), a named pair such as 'mom', "
                              "or contact.flow_factors = 'none'")
        cross_check(self)
        modes = dynamics_modes()
        if modes.get(self.dynamics.mode).needs_squeeze and not self.film.squeeze:
            others = " or ".join(repr(n) for n in modes if not modes[n].needs_squeeze)
            raise ConfigError("film.squeeze", f"the {self.dynamics.mode} mode needs the squeeze term: without it the "
                              "film force does not depend on the head velocity and the force balance has no solution",
                              f"set film.squeeze = true, or dynamics.mode = {others}")
        if self.initial.mode == "given" and self.bearing.deformation_model == "none":
            # (elastic surfaces: the rigid gap closes by the elastic approach, |e0| > c is
            # physical; the EHL solve judges whether a film remains)
            e = math.sqrt(sum(x * x for x in self.initial.e_um)) * 1e-6
            # relative margin: |e0| = c given in um must not slip through by rounding
            if not e < self.geometry.c_m * (1.0 - 1e-12):
                raise ConfigError("initial.e_um", f"|e0| = {e * 1e6:.4g} um is not inside the clearance "
                                  f"c = {self.geometry.c_m * 1e6:.4g} um", "give |e0| < c")

    def to_dict(self) -> dict:
        out = {}
        for f in fields(self):
            sec = getattr(self, f.name)
            out[f.name] = {k.name: (list(v) if isinstance(v, tuple) else v)
                           for k in fields(sec) if k.init for v in [getattr(sec, k.name)]}
        return out

    def to_toml(self) -> str:
        lines = ["# hipmj run configuration (SI units unless the key says otherwise)"]
        for sec, vals in self.to_dict().items():
            lines.append(f"\n[{sec}]")
            for k, v in vals.items():
                if v is None:
                    lines.append(f"# {k} = (unset)")
                    continue
                lines.append(f"{k} = {_toml_value(v)}")
        return "\n".join(lines) + "\n"

    def replace(self, **sections) -> "RunConfig":
        return replace(self, **sections)


def time_resolution_check(field: str, t_s: float, h_min_s: float, fix: str) -> None:
    """ConfigError when the simulated clock at t_s cannot advance by the smallest step
    h_min_s in double precision (t + h == t): a run there would make no steps at all."""
    if math.isfinite(t_s) and math.ulp(abs(t_s)) > h_min_s:
        t_max = h_min_s / 2.0 ** -52
        raise ConfigError(field, f"at t = {t_s:g} s a time step of integrator.h_min_s = {h_min_s:g} s is below "
                          f"the resolution of a double ({math.ulp(abs(t_s)):.3g} s): the run could not make one step",
                          fix + f" (times up to about {t_max:.3g} s resolve that step)")


def cross_check(cfg: "RunConfig") -> None:
    """Settings checked against each other and against the physics, before any work:
    the film and roughness scales against the clearance, times against the clock's
    resolution. Raises ConfigError naming the field to change."""
    c = cfg.geometry.c_m
    it = cfg.integrator
    if it.rupture_hmin_m >= c:
        raise ConfigError("integrator.rupture_hmin_m", f"{it.rupture_hmin_m:g} m is not below the clearance "
                          f"geometry.c_m = {c:g} m: every film would count as ruptured at once",
                          "a film thickness far below the clearance, e.g. 1e-9 (the default) or 1e-7 (the paper)")
    if cfg.contact.model != "none" and cfg.contact.sigma_m >= c:
        raise ConfigError("contact.sigma_m", f"a combined roughness of {cfg.contact.sigma_m:g} m is not below the "
                          f"clearance geometry.c_m = {c:g} m: the surfaces would touch everywhere",
                          "the RMS roughness of both surfaces in m, e.g. 20e-9 (well below the clearance)")
    r = cfg.run
    fix = "start the run at a time of the gait cycle in seconds, e.g. run.t_start_s = 0 or 0.55"
    time_resolution_check("run.t_start_s", r.t_start_s + r.duration_s, it.h_min_s, fix)
    if r.duration_s > 0 and r.duration_s < it.h_min_s:
        raise ConfigError("run.duration_s", f"{r.duration_s:g} s is shorter than one smallest step "
                          f"integrator.h_min_s = {it.h_min_s:g} s", "give the simulated duration in s, e.g. 0.02, "
                          "or 0 to run run.cycles cycles")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        body = v.replace("\\", "\\\\").replace('"', '\\"')
        # control characters are not allowed raw in a TOML basic string
        body = "".join(f"\\u{ord(ch):04x}" if (ord(ch) < 0x20 and ch != "\t") or ord(ch) == 0x7f else ch
                       for ch in body)
        return '"' + body + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


#: config section name -> its dataclass (the TOML layout)
SECTION_CLASSES = {"geometry": Geometry, "fluid": Fluid, "grid": GridSpec, "solver": SolverOptions,
                    "film": FilmOptions, "dynamics": Dynamics, "integrator": Integrator, "gait": Gait,
                    "cup": Cup, "initial": Initial, "run": Run, "output": Output, "contact": Contact,
                    "bearing": Bearing}

#: The paper's experiment (Section 2.5) with trustworthy numerics: inertial Cash-Karp,
#: no squeeze term, the paper's e0/v0 (anatomical frame, see README), error control tight
#: against hmin and the film-frequency step cap.
PRESETS: dict[str, dict] = {
    # the everyday run (the dataclass defaults): the paper's geometry and viscosity on
    # CoCrMo-on-CoCrMo surfaces (bearing.material = "mom": the coupled EHL film, massless with
    # the squeeze term of the whole film); bearing.material = "rigid" gives the paper's
    # rigid surfaces, which the paper presets keep
    "default": {},
    "paper": {
        "bearing": {"material": "rigid"},
        "film": {"squeeze": False},
        "dynamics": {"mode": "inertial"},
        # the grid of the paper model's documented runs (README, docs/validation.md); the
        # everyday default moved to 128 x 128 for the elastic film
        "grid": {"n_theta": 64, "n_phi": 64},
        "initial": {"mode": "given", "e_um": [1.4, -5.57, 29.32], "v_mps": [-0.0052, 0.0018, 0.0006],
                    "frame": "anatomical"},
        # force reuse does not pay on the head's orbit (the prediction misses by 4 %, median):
        # scripts/bench_gait.py measured it 10 % slower at heel strike, even in swing
        "integrator": {"h_initial_s": 1e-6, "force_reuse": False},
    },
    # the paper's numerics as printed: 0.1 um threshold, halving, no step cap, 250x250
    # (256: the nearest size multigrid can coarsen)
    "paper-literal": {
        "bearing": {"material": "rigid"},
        "film": {"squeeze": False},
        "dynamics": {"mode": "inertial"},
        "grid": {"n_theta": 256, "n_phi": 256},
        "initial": {"mode": "given", "e_um": [1.4, -5.57, 29.32], "v_mps": [-0.0052, 0.0018, 0.0006],
                    "frame": "anatomical"},
        "integrator": {"atol_position_m": 1e-7, "atol_velocity_mps": 1.0, "rule": "halving",
                       "step_cap": 0.0, "h_initial_s": 1e-6},
    },
}


def merge_sections(base: dict, over: dict) -> dict:
    """`over` merged into a copy of `base`, section by section (TOML layout)."""
    out = {k: dict(v) for k, v in base.items()}
    for sec, vals in over.items():
        if not isinstance(vals, dict):
            raise ConfigError(sec, f"must be a table [{sec}], got {vals!r}", f"write [{sec}] and its keys")
        out.setdefault(sec, {}).update(vals)
    return out


def _did_you_mean(name, choices) -> str:
    import difflib
    close = difflib.get_close_matches(str(name), sorted(choices), n=1, cutoff=0.6)
    return f"did you mean {close[0]!r}? " if close else ""


def config_from_dict(d: dict) -> RunConfig:
    """Build and validate a RunConfig from nested dicts (TOML layout)."""
    if not isinstance(d, dict):
        raise ConfigError("config", f"must be a table of sections, got {d!r}",
                          "write [geometry], [grid], ... sections as in the README")
    sections = {}
    for sec, vals in d.items():
        if not isinstance(sec, str) or sec not in SECTION_CLASSES:
            raise ConfigError(str(sec) or "(empty section name)", "unknown section",
                              _did_you_mean(sec, SECTION_CLASSES) + f"valid sections: {sorted(SECTION_CLASSES)}")
        if not isinstance(vals, dict):
            raise ConfigError(sec, f"must be a table [{sec}] of keys, got {vals!r}", f"write [{sec}] and its keys")
        cls = SECTION_CLASSES[sec]
        names = {f.name for f in fields(cls) if f.init}
        for k in vals:
            if not isinstance(k, str) or k not in names:
                raise ConfigError(f"{sec}.{k}", "unknown key",
                                  _did_you_mean(k, names) + f"valid keys of [{sec}]: {sorted(names)}")
        types = {f.name: f.type for f in fields(cls)}
        # lists become tuples only where a tuple goes (vectors); elsewhere the type check
        # reports the list as the user wrote it
        kw = {k: (tuple(v) if isinstance(v, list) and types[k] in ("tuple", tuple) else v)
              for k, v in vals.items()}
        # integers given as floats in grid/solver/run are an error, floats given as ints are fine
        for k, v in kw.items():
            if types[k] in ("float", float) and isinstance(v, int) and not isinstance(v, bool):
                kw[k] = _as_float(v)
        try:
            sections[sec] = cls(**kw)
        except ConfigError:
            raise
        except TypeError as ex:
            raise ConfigError(sec, str(ex), "check the keys and types of this section") from None
    return RunConfig(**sections)


def parse_override(text: str) -> tuple[str, str, Any]:
    """'section.key=value' (value in TOML syntax; bare words are strings)."""
    import tomllib
    if not isinstance(text, str) or "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError("--set", f"{text!r} is not section.key=value", "e.g. --set grid.n_theta=64")
    lhs, rhs = text.split("=", 1)
    sec, key = (x.strip() for x in lhs.strip().split(".", 1))
    if not sec or not key or "." in key:
        problem = ("has an empty section name" if not sec else "has an empty key name" if not key
                   else "has more than one dot (keys are section.key)")
        raise ConfigError("--set", f"{text!r} {problem}",
                          f"write section.key=value, e.g. --set {sec or 'grid'}.{key or 'n_theta'}={rhs.strip() or '64'}")
    try:
        val = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        val = rhs.strip()
    return sec, key, val


def load_config(path: str | None = None, preset: str = "default", overrides: tuple = ()) -> RunConfig:
    """Preset, then the TOML file, then --set overrides; validated before any work."""
    import tomllib
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ConfigError("--preset", f"unknown preset {preset!r}", f"choose one of {sorted(PRESETS)}")
    d = merge_sections({}, PRESETS[preset])
    if path:
        try:
            with open(path, "rb") as fh:
                raw = fh.read()
            # a UTF-8 byte-order mark (Windows editors write one) is not TOML: drop it
            d = merge_sections(d, tomllib.loads(raw.removeprefix(b"\xef\xbb\xbf").decode("utf-8")))
        except IsADirectoryError:
            raise ConfigError("--config", f"cannot read {path!r}: it is a folder", "give the path of a TOML file") from None
        except FileNotFoundError:
            raise ConfigError("--config", f"file {path!r} not found", "give the path of a TOML config") from None
        except tomllib.TOMLDecodeError as ex:
            raise ConfigError("--config", f"{path}: not valid TOML ({ex})", "fix the TOML syntax") from None
        except UnicodeDecodeError as ex:
            raise ConfigError("--config", f"{path}: not UTF-8 text ({ex})", "save the config as UTF-8 TOML") from None
        except OSError as ex:
            raise ConfigError("--config", f"cannot read {path!r}: {ex.strerror or ex}",
                              "give the path of a readable TOML file") from None
    for o in overrides:
        sec, key, val = parse_override(o)
        d = merge_sections(d, {sec: {key: val}})
    return config_from_dict(d)
