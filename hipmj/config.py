"""Frozen dataclasses for every input, TOML loading and validation, the paper preset.

SI units in every field. Validation happens here, before any work starts, and raises
ConfigError naming the field and the fix.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Any

from .errors import ConfigError


def _positive(name: str, value: float, fix: str):
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
        raise ConfigError(name, f"must be a positive finite number, got {value!r}", fix)


@dataclass(frozen=True)
class Geometry:
    """Cup radius and radial clearance, m (paper: Rc = 14 mm, c = 30 um)."""
    Rc_m: float = 0.014
    c_m: float = 30e-6

    def __post_init__(self):
        _positive("geometry.Rc_m", self.Rc_m, "the cup radius in metres, e.g. 0.014")
        _positive("geometry.c_m", self.c_m, "the radial clearance in metres, e.g. 30e-6")
        if self.c_m >= 0.1 * self.Rc_m:
            raise ConfigError("geometry.c_m", f"clearance {self.c_m} m is not small against Rc = {self.Rc_m} m",
                              "the thin-film Reynolds equation needs c << Rc (typically c/Rc ~ 1e-3)")


@dataclass(frozen=True)
class Fluid:
    """Newtonian isoviscous lubricant (paper: mu = 0.5 Pa s)."""
    mu_Pas: float = 0.5

    def __post_init__(self):
        _positive("fluid.mu_Pas", self.mu_Pas, "dynamic viscosity in Pa s, e.g. 0.5 (the paper) or 0.001-0.01 (synovial fluid)")


@dataclass(frozen=True)
class GridSpec:
    """Cup grid: intervals in theta and phi (nodes = intervals + 1), phi start beta."""
    n_theta: int = 128
    n_phi: int = 128
    beta_deg: float = 45.0

    def __post_init__(self):
        for name in ("n_theta", "n_phi"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 8:
                raise ConfigError(f"grid.{name}", f"must be an integer >= 8, got {v!r}", "use e.g. 64, 128 or 256 intervals")
        if not isinstance(self.beta_deg, (int, float)) or not (0.0 <= self.beta_deg < 180.0):
            raise ConfigError("grid.beta_deg", f"must be in [0, 180) degrees, got {self.beta_deg!r}",
                              "the paper uses 45")


@dataclass(frozen=True)
class SolverOptions:
    """Film solver settings.

    levels: multigrid levels (None: full depth down to `coarsest` intervals; 3: the
    paper's three-level V-cycle; 1: single-grid relaxation). cycle: "V" or "W".
    smoother: "line" (line Gauss-Seidel along phi, exact 1-D complementarity solve per
    line) or "point" (projected point Gauss-Seidel). tol: relative 2-norm of the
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
        if self.levels is not None and (not isinstance(self.levels, int) or self.levels < 1):
            raise ConfigError("solver.levels", f"must be a positive integer or unset, got {self.levels!r}",
                              "leave unset for full depth, or 3 for the paper's V-cycle")
        if self.cycle not in ("V", "W"):
            raise ConfigError("solver.cycle", f"must be 'V' or 'W', got {self.cycle!r}", "use 'V'")
        if self.smoother not in ("line", "point"):
            raise ConfigError("solver.smoother", f"must be 'line' or 'point', got {self.smoother!r}", "use 'line'")
        for name in ("pre_sweeps", "post_sweeps", "coarse_sweeps", "max_cycles", "coarsest"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < (0 if name.endswith("sweeps") and name != "coarse_sweeps" else 1):
                raise ConfigError(f"solver.{name}", f"must be a non-negative integer, got {v!r}", "use the default")
        if self.pre_sweeps + self.post_sweeps < 1:
            raise ConfigError("solver.pre_sweeps", "pre_sweeps + post_sweeps must be >= 1", "use 1 and 1")
        _positive("solver.tol", self.tol, "a relative residual such as 1e-8")
