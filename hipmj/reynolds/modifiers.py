"""Modifiers of the Reynolds equation's coefficients: flow factors of rough surfaces
(`contact.flow_factors`) and the pressure-dependent viscosity (`fluid.piezoviscosity`).

Both act in the one assembly kernel, ``hipmj.reynolds.kernels.assemble_level``, which the
rigid multigrid and the coupled EHL cycle share; it reads them as the scalar tuple

    mods = (flow, inv_sigma, shear_m, law, alpha, g, Z)

that `kernel_modifiers` builds (`NO_MODIFIERS`: all off, the plain equation bit for bit).

Flow factors (Patir & Cheng 1978, 1979; isotropic roughness, gamma = 1), average Reynolds
equation with the cup at rest (surface 2, U2 = 0) and the head sliding (surface 1, U1 = U):

    div( phi_x h^3 / (12 mu) grad p ) = (U / 2) . grad h + (U / 2) . sigma grad phi_s + dh/dt

    phi_x = phi_y = 1 - 0.9 exp(-0.56 H), H = h / sigma  (fitted for H > 0.5; below it the
            same formula is evaluated, an extrapolation toward percolation)
    phi_s = (Vr_head - Vr_cup) Phi_s(H),  Vr = Rq^2 / sigma^2,  sigma^2 = Rq_head^2 + Rq_cup^2

(U1 - U2 = U1 + U2 = U for a head sliding in a fixed cup, so the shear flow term is the
head's velocity times the face value of sigma phi_s: in the conservative form it adds
sigma Vs Phi_s(H_f) to the film of each face's wedge flux). A rough head in a smooth cup
(Vs = 1) lowers the wedge's effective gradient (Phi_s falls with H above H = 1.2); a rough
cup (Vs = -1) raises it; equal roughness (Vs = 0) has no shear-flow term. Not included: the
Wu & Zheng contact factor (the average gap h_T = h, exact for H > 3) and the shear stress
factors of the friction integral (the friction stays the smooth-film shear stress).

Piezoviscosity (hipmj.viscosity): the face coefficients use mu(p) at the mean of the face's
two node pressures of the current iterate (the EHL cycle re-assembles before every sweep;
the rigid path iterates assembly and multigrid cycles, FilmSolver._solve_rigid), the
friction integral mu(p) at the node.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError
from ..registry import Registry
from ..viscosity import PIEZOVISCOSITY_MODELS, ROELANDS_LN_ETA_INF, ROELANDS_P_REF_PA

__all__ = ["FLOW_FACTOR_MODELS", "PIEZOVISCOSITY_LAWS", "FlowFactors", "flow_factor_model",
           "kernel_modifiers", "NO_MODIFIERS"]

#: contact.flow_factors -> the `flow` code of kernels.assemble_level
FLOW_FACTOR_MODELS: Registry[int] = Registry("flow-factor model", "contact.flow_factors")
FLOW_FACTOR_MODELS.register("none", 0, description="smooth-surface Reynolds equation (the default)")
FLOW_FACTOR_MODELS.register("patir-cheng", 1, description="Patir & Cheng (1978, 1979) pressure and shear flow "
                            "factors of isotropic roughness, sigma from bearing.head_Rq_m / cup_Rq_m")

#: fluid.piezoviscosity -> the `law` code of kernels.viscosity_ratio (the laws of hipmj.viscosity)
PIEZOVISCOSITY_LAWS = {"none": 0, "barus": 1, "roelands": 2}
assert tuple(PIEZOVISCOSITY_LAWS) == tuple(PIEZOVISCOSITY_MODELS)

#: every modifier off
NO_MODIFIERS = (0, 0.0, 0.0, 0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FlowFactors:
    """The flow-factor model of a bearing: `model` (a FLOW_FACTOR_MODELS name other than
    'none') and the RMS roughness of the head and of the cup's bearing surface (m)."""
    head_Rq_m: float
    cup_Rq_m: float
    model: str = "patir-cheng"

    def __post_init__(self):
        FLOW_FACTOR_MODELS.check(self.model)
        if self.model == "none":
            raise ConfigError("contact.flow_factors", "FlowFactors is the model of rough surfaces, not 'none'",
                              "pass flow_factors=None for the smooth equation")
        for k in ("head_Rq_m", "cup_Rq_m"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"bearing.{k}", f"must be a finite roughness >= 0 in metres, got {v!r}",
                                  "e.g. 12.5e-9 (polished CoCrMo)")
        if not self.sigma_m > 0.0:
            raise ConfigError("bearing.head_Rq_m", f"contact.flow_factors = {self.model!r} needs rough surfaces "
                              "(head_Rq_m and cup_Rq_m are both 0)", "give the RMS roughness in metres, e.g. 12.5e-9")

    @property
    def sigma_m(self) -> float:
        """Composite roughness sqrt(Rq_head^2 + Rq_cup^2) (m)."""
        return math.hypot(self.head_Rq_m, self.cup_Rq_m)

    @property
    def variance_difference(self) -> float:
        """Vs = Vr_head - Vr_cup = (Rq_head^2 - Rq_cup^2) / sigma^2 (dimensionless, in [-1, 1])."""
        return (self.head_Rq_m ** 2 - self.cup_Rq_m ** 2) / self.sigma_m ** 2

    @classmethod
    def from_bearing(cls, bearing, model: str = "patir-cheng") -> "FlowFactors":
        """From the [bearing] section (hipmj.config.Bearing: head_Rq_m, cup_Rq_m)."""
        return cls(float(bearing.head_Rq_m), float(bearing.cup_Rq_m), model)


def flow_factor_model(cfg) -> FlowFactors | None:
    """The FlowFactors of a RunConfig (contact.flow_factors with the [bearing] roughness),
    None for 'none': what FilmSolver(flow_factors=...) takes."""
    if cfg.contact.flow_factors == "none":
        return None
    return FlowFactors.from_bearing(cfg.bearing, cfg.contact.flow_factors)


def kernel_modifiers(fluid, flow_factors: FlowFactors | None = None) -> tuple:
    """The `mods` tuple of kernels.assemble_level / film_integrals for a hipmj.config.Fluid
    (piezoviscosity, alpha_per_Pa, mu_Pas) and the flow factors (None: smooth)."""
    law = PIEZOVISCOSITY_LAWS[fluid.piezoviscosity]
    alpha = float(fluid.alpha_per_Pa) if law else 0.0
    g = Z = 0.0
    if law == 2:
        g = math.log(fluid.mu_Pas) + ROELANDS_LN_ETA_INF
        Z = alpha * ROELANDS_P_REF_PA / g
    if flow_factors is None:
        return (0, 0.0, 0.0, law, alpha, g, Z)
    sig = flow_factors.sigma_m
    return (FLOW_FACTOR_MODELS[flow_factors.model], 1.0 / sig, sig * flow_factors.variance_difference,
            law, alpha, g, Z)
