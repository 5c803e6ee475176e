"""One film solve: state in, pressure, cavitated region, forces, friction out.

`FilmSolver` owns the workspace of one grid (allocated once, reused by every solve, so a
time-stepping loop allocates nothing per stage); `solve_film` is the one-call convenience.
All quantities SI, vectors in the cup grid frame.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .config import Contact, Fluid, Geometry, GridSpec, SolverOptions
from .errors import ConfigError, FilmRupture, SolverError
from .grid import CupGrid, minimum_film_kernel
from .contact import kernels as CK
from .reynolds import kernels as K
from .reynolds.ehl import EHLCycle
from .reynolds.film_thickness import FilmField
from .reynolds.modifiers import kernel_modifiers
from .velocity import get_velocity_model


@dataclass(frozen=True)
class FilmState:
    """Head kinematics in the grid frame: eccentricity e (m), head-centre velocity v
    (m/s), angular velocity omega (rad/s)."""
    e_m: np.ndarray
    v_mps: np.ndarray
    omega_radps: np.ndarray

    @staticmethod
    def of(e_m, v_mps=(0.0, 0.0, 0.0), omega_radps=(0.0, 0.0, 0.0)) -> "FilmState":
        return FilmState(np.asarray(e_m, float), np.asarray(v_mps, float), np.asarray(omega_radps, float))


@dataclass
class FilmResult:
    """Outcome of one solve. `pressure_Pa` (n_theta+1, n_phi+1) on the finest grid is a
    view of the solver's workspace, valid until its next solve: `.copy()` to keep it."""
    pressure_Pa: np.ndarray
    force_N: np.ndarray            # fluid (pressure) force on the head, grid frame
    friction_N: np.ndarray         # shear (friction) force on the head, grid frame
    friction_torque_Nm: np.ndarray  # friction torque about the head centre, grid frame
    hmin_m: float
    hmin_theta_rad: float
    hmin_phi_rad: float
    pmax_Pa: float
    pmax_theta_rad: float
    pmax_phi_rad: float
    cavitated_fraction: float      # share of interior nodes with p = 0
    cycles: int
    residual: float                # relative complementarity residual reached
    work_units: float              # relaxation work in finest-grid sweeps
    wall_s: float
    contact_force_N: np.ndarray = None     # asperity contact (normal) force on the head, grid frame
    contact_friction_N: np.ndarray = None  # asperity (Coulomb) friction on the head, grid frame
    contact_fraction: float = 0.0          # share of the cup's nodes in asperity contact
    asperity_load_N: float = 0.0           # greenwood-tripp: int p_a dA (N, scalar)
    real_contact_area_m2: float = 0.0      # greenwood-tripp: int pi^2 (eta beta sigma)^2 F_2(h/sigma) dA
    asperity_pmax_Pa: float = 0.0          # greenwood-tripp: largest asperity pressure
    contact_friction_torque_Nm: np.ndarray = None  # greenwood-tripp: boundary-friction torque about the head centre
    deformation_m: np.ndarray = None       # surface deformation w (m) at the finest nodes, a view like
                                           # pressure_Pa (zeros for rigid surfaces); the film is c - e.e_r + w
    max_deformation_m: float = 0.0
    film_m: np.ndarray = None              # film thickness h (m) at the finest nodes, a view like pressure_Pa
    film_floored: bool = False             # elastic: the converged film touches the iteration floor (dry contact)
    deformation_applies: int = 0           # elastic: deformation-operator applies (all levels)
    deformation_work_units: float = 0.0    # elastic: those applies in finest-level node units
    method: str = "multigrid"              # what produced the film (FILM_METHODS): "multigrid" (rigid surfaces),
                                           # "fas" (the coupled EHL multigrid), "continuation" (the
                                           # pseudo-transient continuation: cycles = its pseudo-time steps)
                                           # or "implicit-step" (a massless run's elastic film step)

    @property
    def total_N(self) -> np.ndarray:
        """Everything the lubricated contact exerts on the head: pressure, shear, asperities (N)."""
        return self.force_N + self.friction_N + self.contact_force_N + self.contact_friction_N

    @property
    def cavitated(self) -> np.ndarray:
        """Boolean mask of cavitated interior nodes (p == 0)."""
        m = self.pressure_Pa <= 0.0
        m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = False
        return m

    def copy(self) -> "FilmResult":
        d = dict(self.__dict__)
        d["pressure_Pa"] = self.pressure_Pa.copy()
        for k in ("deformation_m", "film_m"):
            if d[k] is not None:
                d[k] = d[k].copy()
        return FilmResult(**d)


_EPS = float(np.finfo(float).eps)
#: elastic surfaces: the film the Reynolds equation sees during the iterations is floored at
#: this fraction of the clearance (a converged film on the floor is dry contact)
EHL_FLOOR_REL = 1e-6
#: piezoviscous rigid solves: multigrid cycles between two assemblies with mu(p) (FilmSolver._solve_rigid)
PIEZO_CYCLES_PER_PASS = 1
#: piezoviscous rigid solves: an iterate whose largest mu(p) / mu0 reaches this has run away
#: (diverged: on rigid surfaces a Barus film exists only while alpha times the isoviscous
#: peak pressure is below 1, the reduced-pressure transform)
PIEZO_MAX_RATIO = 1e30
#: what produced a film (FilmResult.method): the rigid multigrid, the coupled EHL FAS
#: multigrid (hipmj.reynolds.ehl), the pseudo-transient continuation (hipmj.reynolds.
#: pseudo_transient), the massless mode's implicit film step (hipmj.reynolds.transient, a run's film)
FILM_METHODS = ("multigrid", "fas", "continuation", "implicit-step")
#: FilmSolver.solve_steady's choices on elastic surfaces: "auto" (FAS, the continuation where
#: FAS fails), "fas", "continuation"
STEADY_METHODS = ("auto", "fas", "continuation")
#: SolverOptions.smoother -> the `line` mode argument of kernels.smooth (the smoother registry)
from .reynolds.smoothers import SMOOTHERS as SMOOTHER_MODES  # noqa: E402


class FilmSolver:
    """Workspace and settings for repeated film solves on one grid.

    deformation: None (rigid surfaces, the paper) or a callable grid -> deformation operator
    (hipmj.elastic interface: is_rigid, levels, apply(level, p, w), diagonal(level)), e.g.
    ``lambda g: get_deformation_model("half-space").build(g, Rc_m, bearing)``, or such an
    operator already built on this solver's grid. A rigid operator takes the rigid path
    (bit-for-bit); an elastic one the coupled EHL multigrid (hipmj/reynolds/ehl.py).

    asperities: the hipmj.contact.greenwood_tripp.GreenwoodTripp model of the bearing, needed
    by contact.model = "greenwood-tripp" (hipmj.contact.asperity_model(cfg) builds it from
    [bearing]): the asperities carry p_a(h) at every node of the one film field beside the
    fluid, which sees max(h, contact.film_floor * sigma) (TODO: the Wu-Zheng average gap);
    on elastic surfaces the surfaces deform under the fluid and the asperity pressure
    together, w = K (p + p_a(h)), solved inside the EHL cycle (hipmj.contact.elastic).

    flow_factors: the hipmj.reynolds.modifiers.FlowFactors of the bearing, needed by
    contact.flow_factors other than 'none' (hipmj.reynolds.modifiers.flow_factor_model(cfg)
    builds it from [bearing]): the average Reynolds equation of rough surfaces. The fluid's
    piezoviscosity law (fluid.piezoviscosity) is read from `fluid`. Both modify the one
    assembly (kernels.assemble_level) of the rigid and the EHL paths (`mods`)."""

    def __init__(self, geometry: Geometry = Geometry(), fluid: Fluid = Fluid(),
                 grid: GridSpec = GridSpec(), options: SolverOptions = SolverOptions(),
                 velocity_model: str = "goenka-booker", squeeze: bool = False, contact: Contact = Contact(),
                 deformation=None, asperities=None, flow_factors=None):
        self.geometry = geometry
        if contact.flow_factors != "none" and flow_factors is None:
            raise ConfigError("contact.flow_factors", f"{contact.flow_factors!r} needs the bearing's roughness",
                              "pass flow_factors=hipmj.reynolds.modifiers.flow_factor_model(cfg) (from [bearing])")
        if flow_factors is not None and flow_factors.model != contact.flow_factors:
            raise ConfigError("contact.flow_factors", f"the solver's contact.flow_factors is {contact.flow_factors!r}, "
                              f"the flow factors passed are {flow_factors.model!r}", "pass the same model in both")
        self.flow_factors = flow_factors
        #: the coefficient modifiers of kernels.assemble_level (flow factors, piezoviscosity)
        self.mods = kernel_modifiers(fluid, flow_factors)
        self.piezoviscous = fluid.piezoviscosity != "none"
        self.contact = contact
        self._contact_on = contact.model != "none"   # the run may go on past h = 0
        self._asperities = None
        self._contact_sigma = contact.sigma_m
        if contact.model == "greenwood-tripp":
            if asperities is None:
                raise ConfigError("contact.model", "'greenwood-tripp' needs the bearing's asperity model",
                                  "pass asperities=hipmj.contact.asperity_model(cfg) (built from [bearing])")
            self._asperities = asperities
            self._asperity_args = asperities.kernel_args()
            self._contact_sigma = asperities.sigma_m
        #: the film the Reynolds equation sees is max(h, film_floor_m) (m): the asperity-contact floor, 0 without contact
        self.film_floor_m = contact.film_floor * self._contact_sigma if self._contact_on else 0.0
        self._contact_out = np.zeros(7)
        self._asperity_out = CK.empty_out()
        self.fluid = fluid
        self.gridspec = grid
        self.options = options
        self.velocity_model = get_velocity_model(velocity_model)
        self.squeeze = bool(squeeze)
        beta = np.deg2rad(grid.beta_deg)
        if options.levels is None:
            self.grid = CupGrid.full_depth(grid.n_theta, grid.n_phi, beta, options.coarsest)
        else:
            self.grid = CupGrid(grid.n_theta, grid.n_phi, beta, options.levels)
        g = self.grid
        ntot = int(g.node_offset[-1])
        z = lambda: np.zeros(ntot)
        self.p, self.f, self.f0 = z(), z(), z()
        self.aE, self.aW, self.aN, self.aS = z(), z(), z(), z()
        self.r, self.pold = z(), z()
        self.ut_face, self.up_face = z(), z()
        self.film = FilmField(g, geometry.c_m)   # h at nodes and faces of every level
        n0 = int(g.ni[0] * g.nj[0])
        self.ut_node = np.zeros(n0)
        self.up_node = np.zeros(n0)
        m = int(max(g.nj.max(), g.ni.max()))
        self._scratch = [np.zeros(m) for _ in range(3)]   # rhs, x, dpr of a line solve
        self._fac = np.zeros((3, ntot))   # line factorisations kept within a solve (kernels.smooth)
        self._act = np.zeros(m, np.bool_)
        self._cnt = np.zeros(g.levels, np.int64)
        self._history = np.zeros(options.max_cycles + 1)
        self._pass_history = np.zeros(options.max_cycles + 1)   # piezoviscous rigid solves
        self._integrals = np.zeros(13)
        self._e = np.zeros(3)
        self._v = np.zeros(3)
        self._w = np.zeros(3)
        # finest-level views and node trigonometry for the velocity-model kernels (made
        # once); the coarser levels' face velocities are copied from the finest nodes
        for l in range(1, g.levels):
            if (g.ni[0] - 1) != (g.ni[l] - 1) << l or (g.nj[0] - 1) != (g.nj[l] - 1) << l:
                raise SolverError(f"level {l} of the grid is not a factor-2 coarsening of the finest")
        ni, nj = int(g.ni[0]), int(g.nj[0])
        ut = self.ut_face[:ni * nj].reshape(ni, nj)[: ni - 1, :]
        up = self.up_face[:ni * nj].reshape(ni, nj)[:, : nj - 1]
        th_n = (g.sin_theta[:ni], g.cos_theta[:ni])
        th_h = (g.sin_theta_half[:ni - 1], g.cos_theta_half[:ni - 1])
        ph_n = (g.sin_phi[:nj], g.cos_phi[:nj])
        ph_h = (g.sin_phi_half[:nj - 1], g.cos_phi_half[:nj - 1])
        # the kernel writes both components; the unused one goes to a dummy array; it reads
        # the film field at its points
        fl = self.film
        self._vel_theta_faces = th_h + ph_n + (fl.level("h_theta")[: ni - 1, :], ut, np.empty(ut.shape))
        self._vel_phi_faces = th_n + ph_h + (fl.level("h_phi")[:, : nj - 1], np.empty(up.shape), up)
        self._node_trig = (g.sin_theta[:ni], g.cos_theta[:ni], g.sin_phi[:nj], g.cos_phi[:nj], fl.level("h_node"))
        self._ut_node2 = self.ut_node.reshape(g.shape)
        self._up_node2 = self.up_node.reshape(g.shape)
        op = deformation(g) if callable(deformation) else deformation
        self.deformation = op
        self._ehl = None if (op is None or op.is_rigid) else EHLCycle(self, op, self._asperities)
        if self._ehl is not None:
            self.film.has_w = True
        self.has_solution = False
        self.last_status = None
        self.total_solves = 0   # counters for benchmarks
        self.total_cycles = 0

    @property
    def residual_history(self) -> np.ndarray:
        """The relative residual after each cycle of the last solve (read-only view; for
        the coupled EHL solve, of the coupled problem): its ratios are the convergence
        factors benchmarks and tests report."""
        n = 0 if self.last_status is None else int(self.last_status[1])
        v = self._history[:n]
        v.flags.writeable = False
        return v

    @property
    def elastic(self) -> bool:
        """True when the surfaces deform (a deformation operator that is not rigid): the film
        is the coupled EHL film and the massless mode steps it implicitly."""
        return self._ehl is not None

    @property
    def elastic_floor_m(self) -> float:
        """The floor of the film on elastic surfaces (m): the film the shear stress and
        the Reynolds coefficients see is max(h, elastic_floor_m); a converged elastic film
        on it is dry contact (FilmRupture without a contact model)."""
        return max(self.film_floor_m, EHL_FLOOR_REL * self.geometry.c_m)

    # ------------------------------------------------------------------ warm starts
    @property
    def pressure(self) -> np.ndarray:
        """Finest-level pressure (Pa), a view of the workspace."""
        n0 = int(self.grid.ni[0] * self.grid.nj[0])
        return self.p[:n0].reshape(self.grid.shape)

    def store_warm(self, out: np.ndarray):
        """Copy the finest pressure into `out` (shape of `pressure`)."""
        np.copyto(out, self.pressure)

    def load_warm(self, p_init: np.ndarray):
        np.copyto(self.pressure, p_init)
        self.has_solution = True

    def _check_rigid_gap(self, hmin, state):
        c = self.geometry.c_m
        if self._contact_on:
            sig = self._contact_sigma
            if hmin < -10.0 * sig:
                raise FilmRupture(f"the head penetrates the cup by {-hmin * 1e9:.3g} nm, beyond the asperity-contact "
                                  f"model's range (10 sigma = {10e9 * sig:.3g} nm)", state=state)
        elif hmin <= 1e-12 * c:   # h <= 0 up to the rounding of |e| = c
            raise FilmRupture(f"film rupture: |e| = {np.linalg.norm(state.e_m) * 1e6:.4f} um reaches the clearance "
                              f"c = {c * 1e6:.4f} um (hmin = {hmin * 1e6:.4g} um)", state=state)

    def _assemble_rigid(self):
        """Coefficients and f0 of every level from the film field (and, with a
        piezoviscosity law, the pressure in the workspace carried down to every level)."""
        g, fl = self.grid, self.film
        Rc, c = self.geometry.Rc_m, self.geometry.c_m
        e, v = self._e, self._v
        ex, ey, ez = float(e[0]), float(e[1]), float(e[2])
        if self.piezoviscous:
            K.inject_levels(g.levels, g.ni, g.nj, g.node_offset, self.p)
        K.assemble_levels(g.levels, g.ni, g.nj, g.node_offset, g.theta_offset, g.sin_theta,
                          g.sin_theta_half, g.dtheta, g.dphi, Rc, self.fluid.mu_Pas, self.squeeze, self.ut_face,
                          self.up_face, fl.h_theta, fl.h_phi, fl.dhdt,
                          self.aE, self.aW, self.aN, self.aS, self.f0, self.film_floor_m, self.p, self.mods)
        # A right-hand side that is zero up to round-off (e.g. a concentric head, where
        # the wedge terms cancel exactly in exact arithmetic) has the exact solution p = 0;
        # "solving" the round-off noise to a relative tolerance is meaningless and the
        # cavitating multigrid stalls on such rough data, so treat it as exactly zero.
        n0 = int(g.ni[0] * g.nj[0])
        umax = max(K.max_abs(0, n0, self.ut_face), K.max_abs(0, n0, self.up_face))
        en = math.hypot(ex, ey, ez)
        vn = math.hypot(float(v[0]), float(v[1]), float(v[2]))
        fscale = (0.5 * Rc * (c + en) * umax * (1.0 / g.dtheta[0] + 1.0 / g.dphi[0])
                  + (Rc * Rc * vn if self.squeeze else 0.0))
        if math.sqrt(K.norm2(0, n0, self.f0)) <= 64.0 * _EPS * fscale * math.sqrt(n0):
            self.f0[:] = 0.0

    def _mg_solve(self, fmg, tol, max_cycles):
        g, opt, s = self.grid, self.options, self._scratch
        return K.mg_solve(
            g.levels, g.ni, g.nj, g.node_offset, self.p, self.f, self.f0, self.aE, self.aW, self.aN,
            self.aS, self.r, self.pold, opt.cavitation, SMOOTHER_MODES[opt.smoother], opt.pre_sweeps,
            opt.post_sweeps, 1 if opt.cycle == "V" else 2, opt.coarse_sweeps, tol, max_cycles, fmg,
            self._history, self._cnt, s[0], s[1], self._act, self._fac, s[2])

    def _solve_rigid(self, warm, tol):
        """The rigid multigrid (kernels.mg_solve) on the coefficients of the film field.

        With a piezoviscosity law the coefficients depend on the pressure: assembly with
        mu(p) of the current iterate and PIEZO_CYCLES_PER_PASS multigrid cycles alternate
        (coefficients lagged by one pass) until a fresh assembly finds the iterate within
        `tol` (the relative residual of the nonlinear problem), at most options.max_cycles
        cycles in all. The residual history then holds the residual after each cycle against
        the coefficients of its pass."""
        opt = self.options
        tol = opt.tol if tol is None else tol
        self._assemble_rigid()
        fmg = not (warm and self.has_solution) and opt.full_multigrid
        if not (warm and self.has_solution) and not opt.full_multigrid:
            self.p[:] = 0.0
        if not self.piezoviscous:
            return self._mg_solve(fmg, tol, opt.max_cycles)
        # the isoviscous start of a cold solve: full multigrid on mu0 (p = 0)
        status, cycles, rel, work = self._mg_solve(fmg, tol, PIEZO_CYCLES_PER_PASS)
        hist = self._pass_history
        hist[:cycles] = self._history[:cycles]
        law, alpha, rg, rZ = self.mods[3:7]
        n0 = int(self.grid.ni[0] * self.grid.nj[0])
        while status != 2:
            if not K.viscosity_ratio(law, K.max_abs(0, n0, self.p), alpha, rg, rZ) < PIEZO_MAX_RATIO:
                status = 2   # the iterate runs away (no piezoviscous film at this state)
                break
            self._assemble_rigid()   # mu(p) at the faces of the new iterate
            left = opt.max_cycles - cycles
            status, c, rel, w = self._mg_solve(False, tol, min(PIEZO_CYCLES_PER_PASS, max(left, 0)))
            hist[cycles:cycles + c] = self._history[:c]
            cycles += c
            work += w
            if c == 0:   # the fresh coefficients accept the iterate (status 0), or no cycles are left (1)
                break
        self._history[:] = hist
        return status, cycles, rel, work

    def _solve_ehl(self, e, v, fmg, tol, hfloor):
        """The coupled EHL cycle (reynolds/ehl.py). A piezoviscous iterate that runs away
        until mu(p) overflows (zero coefficients: a division by zero in the line solve) is
        reported as diverged (status 2)."""
        try:
            return self._ehl.solve(e, v, fmg, tol, self.options.max_cycles, self._history, hfloor)
        except ZeroDivisionError:
            if not self.piezoviscous:
                raise
            return 2, 0, math.inf, 0.0

    def ehl_steady_residual(self, e_m, v_mps) -> float:
        """Elastic surfaces: the coupled EHL solve's relative residual (its convergence
        measure) of the finest pressure now in the workspace at head position e_m (m) and
        velocity v_mps (m/s), grid frame, the surface velocities as filled
        (fill_film_and_velocities); the film field is left at that pressure."""
        return self._ehl.steady_residual(np.asarray(e_m, float), np.asarray(v_mps, float), self.elastic_floor_m)

    # ------------------------------------------------------------------ solve
    def set_state(self, e_m, v_mps, omega_radps):
        """Set the workspace's eccentricity (m), head-centre velocity (m/s) and angular
        velocity (rad/s), grid frame, for fill_film_and_velocities (solve() does this itself)."""
        self._e[:] = e_m
        self._v[:] = v_mps
        self._w[:] = omega_radps

    def fill_film_and_velocities(self):
        """The one film field (h at nodes and faces, dh/dt, every level) at the workspace's
        state with the deformation now in film.w, and the surface velocities of the velocity
        model on the finest faces and nodes and the coarse faces."""
        g, Rc = self.grid, self.geometry.Rc_m
        e, v, w, fl = self._e, self._v, self._w, self.film
        # h (nodes, faces) and dh/dt on every level: the one film field. Elastic surfaces: the
        # velocity kernels below read it with the deformation of the previous solution (zero
        # cold); the EHL cycle refills it from its own iterates
        fl.fill(e, v)
        kern = self.velocity_model.kernel
        a1, a2, a3, a4, ha, ut, dummy_up = self._vel_theta_faces
        b1, b2, b3, b4, hb, dummy_ut, up = self._vel_phi_faces
        kern(a1, a2, a3, a4, Rc, ha, e, v, w, ut, dummy_up)  # U_theta on the finest theta faces
        kern(b1, b2, b3, b4, Rc, hb, e, v, w, dummy_ut, up)  # U_phi on the finest phi faces
        st0, ct0, sp0, cp0, h0 = self._node_trig             # both at the finest nodes (shear stress)
        kern(st0, ct0, sp0, cp0, Rc, h0, e, v, w, self._ut_node2, self._up_node2)
        K.coarse_face_velocities(g.levels, g.ni, g.nj, g.node_offset, self.ut_node, self.up_node,
                                 self.ut_face, self.up_face)

    def solve(self, state: FilmState, warm: bool = True, tol: float | None = None) -> FilmResult:
        """Solve the film for `state`; warm-start from the pressure in the workspace when
        `warm` and a previous solution exists, otherwise full multigrid from zero. `tol`
        overrides options.tol for this solve."""
        t0 = time.perf_counter()
        geo, g, opt = self.geometry, self.grid, self.options
        Rc, c, mu = geo.Rc_m, geo.c_m, self.fluid.mu_Pas
        e, v, w = self._e, self._v, self._w
        e[:] = state.e_m
        v[:] = state.v_mps
        w[:] = state.omega_radps
        ex, ey, ez = float(e[0]), float(e[1]), float(e[2])
        if not all(map(math.isfinite, (ex, ey, ez, float(v[0]), float(v[1]), float(v[2]),
                                       float(w[0]), float(w[1]), float(w[2])))):
            raise ConfigError("state", f"non-finite state e={e}, v={v}, omega={w}", "pass finite numbers")
        ehl = self._ehl
        hmin, th_h, ph_h = minimum_film_kernel(c, ex, ey, ez, g.beta_rad)
        if ehl is None:   # elastic surfaces: the rigid gap may close; the film is checked after the solve
            self._check_rigid_gap(hmin, state)
        fl = self.film
        if ehl is not None and not (warm and self.has_solution):
            fl.w[:] = 0.0   # a cold elastic solve starts undeformed
        self.fill_film_and_velocities()
        if ehl is None:
            status, cycles, rel, work = self._solve_rigid(warm, tol)
            hfloor = self.film_floor_m
        else:
            if not (warm and self.has_solution):
                self.p[:] = 0.0
            hfloor = self.elastic_floor_m
            tl = opt.tol if tol is None else tol
            had = warm and self.has_solution
            self.has_solution = False   # until this solve succeeds (an error inside leaves no warm start)
            status, cycles, rel, work = self._solve_ehl(e, v, not had, tl, hfloor)
            if status != 0 and had:
                # a warm start far from the new state (a large step of e) can leave the
                # stiff coupled problem's basin: start again from full multigrid
                self.p[:] = 0.0
                fl.w[:] = 0.0
                w0 = work + ehl.apply_work
                status, cycles, rel, work = self._solve_ehl(e, v, True, tl, hfloor)
                work += w0
            work += ehl.apply_work
        self.last_status = (status, cycles, rel)
        self.total_solves += 1
        self.total_cycles += cycles
        if status != 0:
            self.has_solution = False
            what = "did not converge" if status == 1 else "diverged"
            if self.piezoviscous:
                what += f" with piezoviscosity ({self.fluid.piezoviscosity}, alpha {self.fluid.alpha_per_Pa:g} /Pa"
                what += ("; rigid surfaces carry a Barus film only while alpha times the isoviscous peak pressure "
                         "is below 1)" if ehl is None else ")")
            raise SolverError(f"film solver {what}: relative residual {rel:.3e} after {cycles} cycles "
                              f"(tol {opt.tol if tol is None else tol:.1e}) at e = {e * 1e6} um, v = {v} m/s, omega = {w} rad/s",
                              cycles=cycles, residual=rel)
        self.has_solution = True
        return self.result_of_fields(state, cycles, rel, work, hfloor, t0)

    def result_of_fields(self, state: FilmState, cycles: int, rel: float, work: float, hfloor: float,
                         t0: float, method: str | None = None) -> FilmResult:
        """The FilmResult of the workspace's finest pressure and film field at `state`
        (forces and friction, Eqs. 16-22, hmin, pmax, contact and asperity integrals);
        the surfaces deform: hmin over the field, FilmRupture where the film reaches the
        floor without a contact model. t0: perf_counter at the solve's start. method: the
        FilmResult.method (one of FILM_METHODS; default the solver's multigrid, "multigrid"
        rigid or "fas" elastic)."""
        if method is None:
            method = "multigrid" if self._ehl is None else "fas"
        elif method not in FILM_METHODS:
            raise ValueError(f"method must be one of {FILM_METHODS}, got {method!r}")
        g, fl, ehl = self.grid, self.film, self._ehl
        Rc, c, mu = self.geometry.Rc_m, self.geometry.c_m, self.fluid.mu_Pas
        e = self._e
        hmin, th_h, ph_h = minimum_film_kernel(c, float(e[0]), float(e[1]), float(e[2]), g.beta_rad)
        v, w = self._v, self._w
        out = self._integrals
        n0 = int(g.ni[0] * g.nj[0])
        nj0 = int(g.nj[0])
        K.film_integrals(int(g.ni[0]), nj0, g.sin_theta[: g.ni[0]], g.cos_theta[: g.ni[0]],
                         g.sin_phi[:nj0], g.cos_phi[:nj0], g.dtheta[0], g.dphi[0], Rc, fl.h_node, mu, e,
                         self.p[:n0], self.ut_node, self.up_node, out, hfloor, self.mods)
        co = self._contact_out
        ao = self._asperity_out
        if self._asperities is not None:   # Greenwood-Tripp on the one film field
            CK.asperity_integrals(int(g.ni[0]), nj0, g.sin_theta[: g.ni[0]], g.cos_theta[: g.ni[0]],
                                  g.sin_phi[:nj0], g.cos_phi[:nj0], g.dtheta[0], g.dphi[0], Rc, e, fl.h_node[:n0],
                                  self.ut_node, self.up_node, *self._asperity_args, ao)
            co[0:6] = ao[0:6]
            co[6] = ao[9]
        elif self._contact_on:
            ct = self.contact
            K.contact_integrals(int(g.ni[0]), nj0, g.sin_theta[: g.ni[0]], g.cos_theta[: g.ni[0]],
                                g.sin_phi[:nj0], g.cos_phi[:nj0], g.dtheta[0], g.dphi[0], Rc, fl.h_node,
                                self.ut_node, self.up_node, ct.sigma_m, ct.stiffness_Pa, ct.exponent,
                                ct.friction, co)
        if not np.all(np.isfinite(out)):
            self.has_solution = False
            raise SolverError(f"film solver produced non-finite forces at e = {e * 1e6} um, v = {v} m/s, "
                              f"omega = {w} rad/s (residual {rel:.3e})", cycles=cycles, residual=rel)
        ncav = out[12]
        nint = (g.ni[0] - 2) * (g.nj[0] - 2)
        floored = False
        wfield = fl.level("w")
        wmax = 0.0
        if ehl is not None:
            hmin, th_h, ph_h = fl.minimum(0)
            wmax = float(K.max_abs(0, n0, fl.w))
            floored = hmin <= hfloor * (1.0 + 1e-9)
            if floored and not self._contact_on:
                self.has_solution = False
                raise FilmRupture(f"film rupture: the elastic film closes (hmin {hmin * 1e9:.3g} nm at the "
                                  f"iteration floor {hfloor * 1e9:.3g} nm): dry contact at e = {e * 1e6} um",
                                  state=state)
        return FilmResult(
            pressure_Pa=self.pressure, force_N=out[0:3].copy(), friction_N=out[3:6].copy(),
            friction_torque_Nm=out[6:9].copy(), hmin_m=hmin, hmin_theta_rad=th_h, hmin_phi_rad=ph_h,
            pmax_Pa=float(out[9]), pmax_theta_rad=float(out[10] * g.dtheta[0]),
            pmax_phi_rad=float(g.beta_rad + out[11] * g.dphi[0]),
            cavitated_fraction=float(ncav / nint), cycles=int(cycles), residual=float(rel),
            work_units=float(work), wall_s=time.perf_counter() - t0,
            contact_force_N=co[0:3].copy(), contact_friction_N=co[3:6].copy(), contact_fraction=float(co[6]),
            asperity_load_N=float(ao[6]), real_contact_area_m2=float(ao[7]), asperity_pmax_Pa=float(ao[8]),
            contact_friction_torque_Nm=ao[10:13].copy(),
            deformation_m=wfield, max_deformation_m=wmax, film_m=fl.level("h_node"), film_floored=bool(floored),
            deformation_applies=0 if ehl is None else int(ehl.applies),
            deformation_work_units=0.0 if ehl is None else float(ehl.apply_work), method=method)

    def solve_steady(self, state: FilmState, method: str = "auto", tol: float | None = None) -> FilmResult:
        """The steady film at `state` from a cold start (`hipmj film`, hipmj.solve_film).
        Rigid surfaces: the multigrid solve (`solve`). Elastic surfaces, `method` one of
        STEADY_METHODS: "fas", the coupled EHL multigrid (`solve`); "continuation", the
        pseudo-transient continuation at the fixed head position (hipmj.reynolds.
        pseudo_transient.film_at: no head-centre velocity, no contact model); "auto", FAS and,
        where it fails to converge or diverges (SolverError: Venner's epsilon << 1, synovial
        viscosity or slow rotation, Moes' M of hundreds), the continuation where it applies.
        FilmResult.method says which produced the film; the continuation's `cycles` are its
        pseudo-time steps and its `residual` the steady residual (EHLCycle.steady_residual)
        it reached: solver tolerance, or up to pseudo_transient.STALL_TOL where it stalls.
        Raises SolverError (FilmRupture where the film closes)."""
        if method not in STEADY_METHODS:
            raise ConfigError("method", f"unknown steady film method {method!r}", f"use one of {', '.join(STEADY_METHODS)}")
        if self._ehl is None and method == "continuation":
            raise ConfigError("method", "the pseudo-transient continuation is for elastic surfaces; these are rigid",
                              "use 'auto' (the multigrid), or a bearing with a deformation model")
        if not all(math.isfinite(float(x)) for x in (*state.e_m, *state.v_mps, *state.omega_radps)):
            raise ConfigError("state", f"non-finite state e={state.e_m}, v={state.v_mps}, omega={state.omega_radps}",
                              "pass finite numbers")
        if self._ehl is None or method == "fas":
            return self.solve(state, warm=False, tol=tol)
        if method == "auto":
            try:
                return self.solve(state, warm=False, tol=tol)
            except SolverError as ex:   # not FilmRupture: a converged film on the floor is dry contact
                fas_failure = ex        # (a state the continuation refuses says why in the error below)
        else:
            fas_failure = None
        from .reynolds.pseudo_transient import ContinuationError, film_at
        t0 = time.perf_counter()
        self.set_state(state.e_m, state.v_mps, state.omega_radps)
        self.has_solution = False
        try:
            res = film_at(self, state, tol)
        except ContinuationError as ex:
            if fas_failure is None:
                raise
            raise SolverError(f"{fas_failure}; the pseudo-transient continuation also failed: {ex}",
                              cycles=fas_failure.cycles, residual=fas_failure.residual) from None
        r = self.result_of_fields(state, res.steps, res.residual, 0.0, self.elastic_floor_m, t0, "continuation")
        self.last_status = (0, res.steps, res.residual)
        self.has_solution = True
        return r




def solve_film(state: FilmState, geometry: Geometry = Geometry(), fluid: Fluid = Fluid(),
               grid: GridSpec = GridSpec(), options: SolverOptions = SolverOptions(),
               velocity_model: str = "goenka-booker", squeeze: bool = False) -> FilmResult:
    """One cold solve (allocates a workspace; use FilmSolver for repeated solves)."""
    solver = FilmSolver(geometry, fluid, grid, options, velocity_model, squeeze)
    return solver.solve(state, warm=False).copy()
