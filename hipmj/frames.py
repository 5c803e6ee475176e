r"""Anatomical frame <-> cup-grid (solver) frame.

Two Cartesian frames share one origin, the centre of the cup (= nominal head centre).

Anatomical frame ("anat", pelvis-fixed, right hip)::

                 +z superior
                   ^
                   |    +y anterior (out of the page, towards the viewer)
                   |   /
                   |  /
     lateral <-----o-----> +x medial (towards the body midline)
                   |
                   v inferior

    a_anat: cup apex (pole, deepest point of the cup), pointing into the pelvis,
            medial-superior-posterior; the cup opens lateral-inferior-anterior.

Cup-grid frame ("grid", the film solver's frame; spherical angles theta, phi)::

                +z_grid  (theta = 0: a coordinate pole, ON THE RIM)
                   ^
                   |         a_grid = (-sin b, cos b, 0)   (theta = 90 deg,
                   |        /                                phi = b + 90 deg):
                   |      /   phi = b + 90 deg               the cup APEX
                   |    /
                   |  /  ) b                 e_r = (sin t cos p, sin t sin p, cos t)
                   o--------------> +x_grid    cup  = {e_r : e_r . a_grid >= 0}
                  /                            grid = t in [0, pi], p in [b, b + pi]
                 /  rim plane = {v : v . a_grid = 0}, contains +z_grid and
                +y_grid         r_grid = a_grid x z_grid = (cos b, sin b, 0) (phi = b)

    b = beta; both coordinate poles (theta = 0, pi) and the phi = b, b + pi meridians lie
    on the rim, where p = 0, so the sin(theta) = 0 singularity never enters the interior.

Cup orientation (Murray 1993, *radiographic* definitions):

* radiographic inclination alpha: angle between the cup axis projected onto the coronal
  (x-z) plane and the longitudinal (z) axis;
* radiographic anteversion v: angle between the cup axis and the coronal plane.

With the opening axis n (out of the cup) pointing lateral-inferior-anterior, these give
n_y = sin v and (n_x, n_z) = cos v (-sin alpha, -cos alpha), i.e.::

    n      = (-sin(alpha) cos(v),  sin(v), -cos(alpha) cos(v))
    a_anat = -n = ( sin(alpha) cos(v), -sin(v),  cos(alpha) cos(v))

(check: v = 0 puts a_anat in the coronal plane at alpha from the vertical; alpha = 90 deg,
v = 0 makes the cup open straight laterally; v > 0 tilts the opening anteriorly.)

Rotation ``R = rotation_grid_from_anatomical(alpha, v, beta)``, ``v_grid = R @ v_anat``,
a proper rotation (det +1) fixed by two conditions:

1. ``R @ a_anat = a_grid`` (apex onto apex);
2. roll about the apex axis: the part of the anatomical ANTERIOR direction (0, 1, 0)
   perpendicular to a_anat maps to +z_grid (the grid pole at theta = 0, on the rim).
   Consequently ``a_anat x anterior_perp`` (superior-lateral; (-cos alpha, 0, sin alpha)
   when v = 0) maps to ``a_grid x z_grid = (cos b, sin b, 0)``, the rim point phi = b.
   This choice puts the grid's coordinate poles at the anterior and posterior rim, away
   from the superior-lateral excursion of the physiological load from the apex, so the
   loaded zone stays in the interior of the grid. It needs |v| < 90 deg.

Defaults: inclination 45 deg, anteversion 15 deg (within the Lewinnek safe zone,
40 +/- 10 deg and 15 +/- 10 deg), beta 45 deg (the paper's grid).

Caveat on handedness: the triple (medial, anterior, superior) of a RIGHT hip is, as a
physical set of directions, left-handed (it is right-handed for a left hip). hipmj does
all its algebra treating it as a right-handed frame, i.e. it models the mirror image of
the right hip; forces, film thickness and pressures are mirror-symmetric physics, and the
anatomical angle signs are handled in hipmj.gait, so nothing downstream changes. Data in a
physical right-handed right-hip frame (e.g. Bergmann's x lateral) need x negated on input.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import ConfigError

DEFAULT_INCLINATION_DEG = 45.0   # deg, radiographic (Murray)
DEFAULT_ANTEVERSION_DEG = 15.0   # deg, radiographic (Murray)
DEFAULT_BETA_DEG = 45.0          # deg, grid azimuth offset: phi in [beta, beta + pi]

__all__ = [
    "DEFAULT_INCLINATION_DEG", "DEFAULT_ANTEVERSION_DEG", "DEFAULT_BETA_DEG",
    "cup_apex_anatomical", "cup_apex_grid", "rotation_grid_from_anatomical",
    "to_grid", "to_anatomical",
]


def _finite(name: str, value, lo: float | None = None, hi: float | None = None,
            what: str = "") -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(name, f"must be a number in degrees, got {value!r}",
                          "give a plain number such as 45") from None
    if not math.isfinite(x):
        raise ConfigError(name, f"must be finite, got {x}", "give a finite angle in degrees")
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        raise ConfigError(name, f"{x:g} deg is outside {what}",
                          f"use a value in [{lo:g}, {hi:g}] deg")
    return x


def cup_apex_anatomical(inclination_deg: float = DEFAULT_INCLINATION_DEG,
                        anteversion_deg: float = DEFAULT_ANTEVERSION_DEG) -> np.ndarray:
    """Unit cup-apex direction (3,), dimensionless, anatomical frame.

    ``(sin a cos v, -sin v, cos a cos v)``: medial-superior-posterior, into the pelvis
    (Murray's radiographic inclination a and anteversion v, see the module docstring).
    """
    a = math.radians(_finite("cup.inclination_deg", inclination_deg, 0.0, 90.0,
                             "the radiographic range [0, 90] deg"))
    v = math.radians(_finite("cup.anteversion_deg", anteversion_deg, -89.0, 89.0,
                             "(-90, 90) deg (the roll is undefined at +/-90 deg)"))
    return np.array([math.sin(a) * math.cos(v), -math.sin(v), math.cos(a) * math.cos(v)])


def cup_apex_grid(beta_deg: float = DEFAULT_BETA_DEG) -> np.ndarray:
    """Unit cup-apex direction (3,), grid frame: ``(-sin b, cos b, 0)``.

    That is theta = 90 deg, phi = beta + 90 deg, the centre of the grid's phi range.
    """
    b = math.radians(_finite("grid.beta_deg", beta_deg))
    return np.array([-math.sin(b), math.cos(b), 0.0])


def rotation_grid_from_anatomical(inclination_deg: float = DEFAULT_INCLINATION_DEG,
                                  anteversion_deg: float = DEFAULT_ANTEVERSION_DEG,
                                  beta_deg: float = DEFAULT_BETA_DEG) -> np.ndarray:
    """Rotation matrix R (3, 3), dimensionless, with ``v_grid = R @ v_anat``.

    Proper rotation (det +1) with ``R @ a_anat = a_grid`` and the roll fixed so that the
    component of the anatomical anterior direction perpendicular to the apex maps to
    +z_grid (see the module docstring). Raises ConfigError for non-finite or
    out-of-range angles (inclination in [0, 90], |anteversion| <= 89 deg).
    """
    h1 = cup_apex_anatomical(inclination_deg, anteversion_deg)
    ant = np.array([0.0, 1.0, 0.0])
    h2 = ant - (ant @ h1) * h1
    h2 /= np.linalg.norm(h2)          # |h2| = cos(v) > 0 by the range check
    h3 = np.cross(h1, h2)
    g1 = cup_apex_grid(beta_deg)
    g2 = np.array([0.0, 0.0, 1.0])
    g3 = np.cross(g1, g2)             # (cos b, sin b, 0)
    G = np.column_stack([g1, g2, g3])
    H = np.column_stack([h1, h2, h3])
    return G @ H.T


def _check(R, v):
    R = np.asarray(R, dtype=float)
    v = np.asarray(v, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"rotation must have shape (3, 3), got {R.shape}")
    if v.ndim not in (1, 2) or v.shape[-1] != 3:
        raise ValueError(f"vectors must have shape (3,) or (N, 3), got {v.shape}")
    return R, v


def to_grid(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Anatomical -> grid components: ``R @ v`` for (3,) or row-wise for (N, 3).

    Units are kept (N stays N, m stays m, rad/s stays rad/s).
    """
    R, v = _check(R, v)
    return v @ R.T if v.ndim == 2 else R @ v


def to_anatomical(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Grid -> anatomical components: ``R.T @ v`` for (3,) or row-wise for (N, 3)."""
    R, v = _check(R, v)
    return v @ R if v.ndim == 2 else R.T @ v
