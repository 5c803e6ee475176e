"""Headless Rerun recording of a gait run, written to an ``.rrd`` file (no viewer spawned).

Open the file afterwards with ``rerun run.rrd``.

Entities (timeline ``sim_time``, a duration in seconds of simulated time):

* ``cup/surface``        Mesh3D of the cup grid nodes, metres, cup grid frame. Geometry
  (positions, triangles, normals) is static; the per-vertex colours are temporal (viridis
  over [0, pmax] of each field snapshot). In Rerun static data overrides temporal data of the
  same component, so the colours are never logged static.
* ``film/pressure_MPa``  Tensor (theta rows, phi columns), MPa.
* ``film/thickness_um``  Tensor (theta rows, phi columns), micrometres (optional).
* ``film/deformation_um`` Tensor (theta rows, phi columns), micrometres: the elastic
  deformation of the surfaces (film opening), for elastic bearings (optional).
* ``film/asperity_pressure_MPa`` Tensor (theta rows, phi columns), MPa: the Greenwood-Tripp
  asperity pressure (contact.model = "greenwood-tripp", rigid or elastic surfaces; optional).
* ``head/eccentricity_um`` Points3D: the head centre relative to the cup centre, in
  micrometres, cup grid frame (scale factor 1e6 against the metre-sized cup mesh; it is a
  separate entity so that micrometre motion is visible at its own scale): one point per
  field snapshot (``log_field(..., e_m=...)``) or per ``log_step``.
* ``head/trajectory_um`` LineStrips3D: the eccentricity path so far (um, grid frame), one
  strip per field snapshot, so the viewer shows where the head has been.
* ``series/hmin_um``, ``series/pmax_MPa``, ``series/friction_N``, ``series/e_x_um``,
  ``series/e_y_um``, ``series/e_z_um`` (a run logs these for every accepted step at its
  end, and any name given to ``log_scalars_batch``): Scalars. A run adds
  ``series/friction_factor``, ``series/fluid_friction_N``, ``series/boundary_friction_N``,
  ``series/asperity_load_N`` and, when the bearing has roughness, ``series/lambda`` and
  ``series/regime`` (0 full film, 1 mixed, 2 boundary).

Each logger owns a dedicated ``rr.RecordingStream`` (never the global one), so two loggers
in one process do not interfere. How often ``log_field`` is called is the caller's choice.
"""
from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np

from hipmj.errors import HipmjError

__all__ = ["RerunLogger", "hemisphere_mesh", "viridis_colors", "TIMELINE"]

TIMELINE = "sim_time"
_UM = 1e-6
_MPA = 1e6
_NEUTRAL_RGB = (180, 180, 180)


def hemisphere_mesh(Rc_m: float, beta_rad: float, n_theta_nodes: int, n_phi_nodes: int):
    """Vertices, outward normals and triangles of the cup grid.

    Vertex ``k = i * n_phi_nodes + j`` is node (theta_i, phi_j), at
    ``Rc * (sin t cos p, sin t sin p, cos t)``, theta_i = i*pi/(nt-1), phi_j = beta + j*pi/(np-1),
    so a pressure array p[i, j] raveled in C order gives the vertex values. Triangles that
    collapse at the poles (theta = 0 and pi) are left out.
    """
    nt, nph = int(n_theta_nodes), int(n_phi_nodes)
    if nt < 2 or nph < 2:
        raise HipmjError(f"cup mesh needs at least 2x2 grid nodes, got {nt}x{nph}")
    theta = np.linspace(0.0, np.pi, nt)
    phi = beta_rad + np.linspace(0.0, np.pi, nph)
    T, P = np.meshgrid(theta, phi, indexing="ij")
    normals = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1)
    normals = normals.reshape(-1, 3)
    verts = Rc_m * normals
    idx = np.arange(nt * nph).reshape(nt, nph)
    a = idx[:-1, :-1]  # (i, j)
    b = idx[1:, :-1]   # (i+1, j)
    c = idx[1:, 1:]    # (i+1, j+1)
    d = idx[:-1, 1:]   # (i, j+1)
    t1 = np.stack([a, b, c], axis=-1)  # degenerate where row i+1 is the pole theta = pi
    t2 = np.stack([a, c, d], axis=-1)  # degenerate where row i is the pole theta = 0
    tris = [t1[: nt - 2].reshape(-1, 3), t2[1:].reshape(-1, 3)]
    if nt == 2:  # one band between the two poles: everything degenerate; keep t1 anyway
        tris = [t1.reshape(-1, 3)]
    return verts, normals, np.concatenate(tris).astype(np.uint32)


def viridis_colors(values, vmax: float | None = None) -> np.ndarray:
    """uint8 RGB colours of ``values`` with the viridis colormap over [0, vmax]."""
    from matplotlib import colormaps

    v = np.asarray(values, dtype=np.float64).ravel()
    top = float(np.nanmax(v)) if vmax is None and v.size else float(vmax or 0.0)
    if not np.isfinite(top) or top <= 0.0:
        s = np.zeros_like(v)
    else:
        s = np.clip(np.nan_to_num(v / top, nan=0.0), 0.0, 1.0)
    rgba = colormaps["viridis"](s)
    return (rgba[:, :3] * 255.0 + 0.5).astype(np.uint8)


class RerunLogger:
    """Headless Rerun recording to ``path`` (.rrd). Use as a context manager or call close()."""

    def __init__(self, path, Rc_m: float, beta_rad: float, n_theta_nodes: int, n_phi_nodes: int,
                 application_id: str = "hipmj", recording_name: str | None = None):
        import rerun as rr

        self._rr = rr
        self.path = Path(path)
        self.Rc_m = float(Rc_m)
        self.beta_rad = float(beta_rad)
        self.shape = (int(n_theta_nodes), int(n_phi_nodes))
        self._closed = False
        self._path_um: list = []   # eccentricities of the field snapshots so far (um)
        self.rec = rr.RecordingStream(application_id, recording_id=str(uuid.uuid4()),
                                      make_default=False, make_thread_default=False)
        # sim_time is the only timeline: no wall-clock log_time / log_tick columns.
        for name in ("set_log_time_enabled", "set_log_tick_enabled"):
            fn = getattr(self.rec, name, None)
            if fn is not None:
                fn(False)
        try:
            self.rec.save(str(self.path))
        except Exception as exc:  # rerun raises its own error types
            raise HipmjError(f"cannot write the Rerun recording {self.path}: {exc}") from exc
        if recording_name:
            self.rec.send_recording_name(recording_name)
        self._scalars = getattr(rr, "Scalars", None) or getattr(rr, "Scalar")

        self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        verts, normals, tris = hemisphere_mesh(self.Rc_m, self.beta_rad, *self.shape)
        self.n_vertices = len(verts)
        mesh_kw = dict(vertex_positions=verts.astype(np.float32),
                       vertex_normals=normals.astype(np.float32),
                       triangle_indices=tris)
        if hasattr(rr.components, "MeshFaceRendering"):
            mesh_kw["face_rendering"] = rr.components.MeshFaceRendering.DoubleSided
        self.rec.log("cup/surface", rr.Mesh3D(**mesh_kw), static=True)
        # neutral colours at t = 0 until the first field snapshot
        self._set_time(0.0)
        self.rec.log("cup/surface", rr.Mesh3D.from_fields(
            vertex_colors=np.tile(np.array(_NEUTRAL_RGB, np.uint8), (self.n_vertices, 1))))

    # ------------------------------------------------------------------ helpers
    def _set_time(self, time_s: float) -> None:
        t = float(time_s)
        try:
            self.rec.set_time(TIMELINE, duration=t)
        except AttributeError:  # rerun-sdk < 0.23
            self._rr.set_time_seconds(TIMELINE, t, recording=self.rec)

    def _check_open(self) -> None:
        if self._closed:
            raise HipmjError(f"RerunLogger for {self.path} is closed")

    def _grid(self, name: str, arr) -> np.ndarray:
        a = np.asarray(arr, dtype=np.float64)
        if a.shape != self.shape:
            raise HipmjError(f"RerunLogger: {name} has shape {a.shape}, the cup grid is "
                             f"{self.shape} (n_theta_nodes, n_phi_nodes)")
        return a

    # ------------------------------------------------------------------ logging
    def log_field(self, time_s: float, pressure_Pa, film_thickness_m=None, e_m=None, deformation_m=None,
                  asperity_pressure_Pa=None) -> None:
        """Pressure snapshot: MPa tensor over (theta, phi) and viridis colours on the cup mesh;
        with `e_m` (head eccentricity, m, grid frame) also the head centre (um) and its path;
        with `deformation_m` (surface deformation at the nodes, m) its tensor in um; with
        `asperity_pressure_Pa` (Greenwood-Tripp p_a at the nodes, Pa) its tensor in MPa
        (film/asperity_pressure_MPa)."""
        self._check_open()
        rr = self._rr
        p = self._grid("pressure_Pa", pressure_Pa)
        p_mpa = p / _MPA
        pmax = float(np.nanmax(p_mpa)) if p_mpa.size else 0.0
        self._set_time(time_s)
        tensor_kw = {"dim_names": ["theta", "phi"]}
        if np.isfinite(pmax) and pmax > 0.0:
            tensor_kw["value_range"] = (0.0, pmax)
        self.rec.log("film/pressure_MPa", rr.Tensor(p_mpa.astype(np.float32), **tensor_kw))
        self.rec.log("cup/surface", rr.Mesh3D.from_fields(vertex_colors=viridis_colors(p_mpa, pmax)))
        if film_thickness_m is not None:
            h_um = self._grid("film_thickness_m", film_thickness_m) / _UM
            self.rec.log("film/thickness_um",
                         rr.Tensor(h_um.astype(np.float32), dim_names=["theta", "phi"]))
        if deformation_m is not None:
            w_um = self._grid("deformation_m", deformation_m) / _UM
            self.rec.log("film/deformation_um", rr.Tensor(w_um.astype(np.float32), dim_names=["theta", "phi"]))
        if asperity_pressure_Pa is not None:
            pa = self._grid("asperity_pressure_Pa", asperity_pressure_Pa) / _MPA
            self.rec.log("film/asperity_pressure_MPa", rr.Tensor(pa.astype(np.float32), dim_names=["theta", "phi"]))
        if e_m is not None:
            e_um = np.asarray(e_m, dtype=np.float64).reshape(3) / _UM
            if not np.all(np.isfinite(e_um)):
                raise HipmjError(f"RerunLogger: non-finite eccentricity {e_um} um at t = {time_s} s")
            self._path_um.append(e_um)
            self.rec.log("head/eccentricity_um", rr.Points3D([e_um], radii=0.5))
            if len(self._path_um) > 1:
                self.rec.log("head/trajectory_um", rr.LineStrips3D([np.array(self._path_um, np.float32)]))

    def log_step(self, time_s: float, e_m, hmin_m: float, pmax_Pa: float, friction_N) -> None:
        """One accepted step: eccentricity point (um) and the hmin/pmax/friction scalars.

        ``friction_N`` may be the (3,) force vector (its magnitude is logged) or a magnitude.
        """
        self._check_open()
        rr = self._rr
        e_um = np.asarray(e_m, dtype=np.float64).reshape(3) / _UM
        fr = np.asarray(friction_N, dtype=np.float64)
        fr_mag = float(np.linalg.norm(fr)) if fr.size == 3 else float(fr.reshape(()))
        self._set_time(time_s)
        self.rec.log("head/eccentricity_um", rr.Points3D([e_um], radii=0.5))
        self.rec.log("series/hmin_um", self._scalars(float(hmin_m) / _UM))
        self.rec.log("series/pmax_MPa", self._scalars(float(pmax_Pa) / _MPA))
        self.rec.log("series/friction_N", self._scalars(fr_mag))

    def log_scalars_batch(self, times_s, columns: dict) -> None:
        """Many scalar samples at once with ``send_columns``.

        ``columns`` maps a name (``"hmin_um"`` -> entity ``series/hmin_um``; a name holding a
        ``/`` is used as the entity path) to values already in the unit the name says.
        """
        self._check_open()
        rr = self._rr
        t = np.asarray(times_s, dtype=np.float64).ravel()
        for name, values in columns.items():
            v = np.asarray(values, dtype=np.float64).ravel()
            if v.shape != t.shape:
                raise HipmjError(f"log_scalars_batch: column {name!r} has {v.size} values "
                                 f"for {t.size} times")
            entity = name if "/" in name else f"series/{name}"
            self.rec.send_columns(entity,
                                  indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                                  columns=self._scalars.columns(scalars=v))

    def close(self) -> None:
        """Flush everything to the file and close the sink (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self.rec.flush()
        self.rec.disconnect()

    def __enter__(self) -> "RerunLogger":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()
