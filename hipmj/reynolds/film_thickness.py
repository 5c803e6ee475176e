"""The film thickness as one field: h = c - e.e_r + w on every multigrid level.

`FilmField` owns the arrays (allocated once per grid) that the solver, the integrals, the
asperity contact, the velocity models and hmin all read:

* ``h_node``  film at the nodes of every level (m), flat like the pressure
  (level l's node (i, j) at node_offset[l] + i nj[l] + j);
* ``h_theta`` film at the theta faces (row i = face i+1/2, column j = node j), same layout;
* ``h_phi``   film at the phi faces (row i = node i, column j = face j+1/2), same layout;
* ``dhdt``    dh/dt at the nodes (m/s): the squeeze term -(V_Ob . e_r) (Eq. 15 in time);
* ``w``       the per-level node field added to the rigid gap (m): the surface
  deformation (zero for rigid surfaces), room for wear or form error. At a face the film
  adds the mean of the face's two nodes.

Grid frame; SI. Rigid surfaces (``w`` unused) give exactly the film the solver always
evaluated at its faces and nodes.
"""
from __future__ import annotations

import numpy as np

from ..grid import CupGrid
from . import kernels as K


class FilmField:
    """Workspace of the film-thickness field of one grid (all levels)."""

    def __init__(self, grid: CupGrid, c_m: float):
        self.grid = grid
        self.c_m = float(c_m)
        n = int(grid.node_offset[-1])
        self.h_node = np.zeros(n)
        self.h_theta = np.zeros(n)
        self.h_phi = np.zeros(n)
        self.dhdt = np.zeros(n)
        self.w = np.zeros(n)
        self.has_w = False   # True once a deformation (or other added field) is in use
        g = grid
        # the grid's arrays of the fill kernels, gathered once (the FAS refills a level ~300
        # times per elastic solve)
        self._args = (g.ni, g.nj, g.node_offset, g.theta_offset, g.phi_offset, g.sin_theta, g.cos_theta,
                      g.sin_theta_half, g.cos_theta_half, g.sin_phi, g.cos_phi, g.sin_phi_half, g.cos_phi_half)

    def fill(self, e_m: np.ndarray, v_mps: np.ndarray):
        """h, dh/dt on every level for eccentricity e (m) and head-centre velocity v (m/s)."""
        K.fill_film(self.grid.levels, *self._args, self.c_m, e_m, v_mps, self.w, self.has_w,
                    self.h_node, self.h_theta, self.h_phi, self.dhdt)

    def fill_level(self, level: int, e_m: np.ndarray, v_mps: np.ndarray):
        """h, dh/dt on one level (after its part of w changed)."""
        K.fill_film_level(level, *self._args, self.c_m, e_m, v_mps, self.w, self.has_w,
                          self.h_node, self.h_theta, self.h_phi, self.dhdt)

    def level(self, name: str, level: int = 0) -> np.ndarray:
        """A (ni, nj) view of field `name` ('h_node', 'h_theta', 'h_phi', 'dhdt', 'w') on `level`."""
        g = self.grid
        o = int(g.node_offset[level])
        ni, nj = int(g.ni[level]), int(g.nj[level])
        return getattr(self, name)[o:o + ni * nj].reshape(ni, nj)

    def minimum(self, level: int = 0):
        """(hmin (m), theta (rad), phi (rad)) over the nodes of `level`."""
        g = self.grid
        h, i, j = K.min_field(int(g.node_offset[level]), int(g.ni[level]), int(g.nj[level]), self.h_node)
        return float(h), float(i * g.dtheta[level]), float(g.beta_rad + j * g.dphi[level])
