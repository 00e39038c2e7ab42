r"""2-D resolved gas flow in a bed with walls and a free surface around a buried cavity (FiPy on gmsh meshes).

Problem (per unit depth; isothermal compressible gas, :mod:`cavitypde.porous.problem`)::

    (alpha_g/(R_g T0)) dP/dt = div(Gamma grad P),   Gamma = rho k(|grad P|)     Darcy / ergun-local / ergun-ambient
    P = P_cavity on the cavity outline,  P = P0 on the free surface y = 0,  no flux through the walls

on the gmsh triangle mesh of :mod:`cavitypde.porous.meshes` (bed W x H, cavity centre at (0, -depth)),
solved by :class:`~cavitypde.porous.problem.GasFlowProblem` (Picard sweeps with the explicit face
coefficient, convergence on the solution).

Outputs.  The leak-off along the outline comes from the conservative face fluxes of the discrete
balance: on a cavity face f, ``u_l,f = -F_f/(A_f rho_c)`` (F_f is positive along the outward normal of
the bed, i.e. into the cavity; rho_c = P_cavity/(R_g T0)), at the direction
``theta_f = atan2(x_f, -(y_f + depth))`` of the face centre (the per-direction model's convention:
theta = 0 at the bottom, theta = pi towards the free surface).  The total leak-off mass rate is
``mdot_cavity = -sum_cavity F_f`` and the outflow through the surface ``mdot_surface = sum_surface F_f``
[kg m^-1 s^-1]; in steady state they agree to the Picard tolerance.

Truncation of the bed.  For a cavity at depth h the default bed is W = 40 h wide and H = 20 h deep
(:func:`default_bed`): the walls and the bottom change the leak-off of the half-plane by O((h/L)^2)
(L = 20 h; measured 0.1% for Darcy at h/a = 2, see ``docs/leakoff2d.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cavitypde.checks import choice, integer, is_real, require
from cavitypde.errors import CavityInputError
from cavitypde.porous import meshes as _meshes
from cavitypde.porous.exact import MAX_PRESSURE, Medium
from cavitypde.porous.problem import (LAWS, GasFlowProblem, StepBudget, forchheimer_conductance, inertial_density,
                                      step_growth)
from cavitypde.result import SolverResult

#: Default bed size in units of the cavity depth: width, height.
BED_WIDTH_PER_DEPTH = 40.0
BED_HEIGHT_PER_DEPTH = 20.0
#: Largest mesh accepted [cells] (memory: LU of the 2-D Laplacian).
MAX_CELLS = 2_000_000


def default_bed(depth: float, cavity_extent: float = 0.0) -> tuple[float, float]:
    """Default (W, H) [m] for a cavity centred at ``depth``: 40 and 20 depths, at least 4 cavity extents."""
    return (max(BED_WIDTH_PER_DEPTH * depth, 4 * cavity_extent), max(BED_HEIGHT_PER_DEPTH * depth, 4 * cavity_extent))


def circle_geometry(radius: float, depth: float, width: float | None = None, height: float | None = None):
    """A :class:`~cavitypde.porous.meshes.BedGeometry` with a circular cavity (default bed size)."""
    _meshes._finite_pos("radius", radius)
    _meshes._finite_pos("depth", depth)
    W0, H0 = default_bed(depth, radius)
    return _meshes.BedGeometry(width=W0 if width is None else width, height=H0 if height is None else height,
                               depth=depth, radius=radius)


def estimate_cells(geom, resolution: int, grading: float = 0.5) -> float:
    """Rough number of triangles of a bed mesh (to refuse meshes that would not fit before building them)."""
    h0 = geom.perimeter() / resolution
    L = geom.equivalent_radius()
    # area integral of 1/(0.43 h(d)^2) around the cavity with h = h0 (1 + g d/L), capped at 40 h0
    dmax = min(0.5 * max(geom.width, geom.height), L * 39.0 / max(grading, 1e-9))
    d = np.linspace(0.0, dmax, 400)
    h = np.minimum(h0 * (1 + grading * d / L), 40 * h0)
    per = 2 * math.pi * (L + d)
    n = np.trapezoid(per / (0.43 * h * h), d) if hasattr(np, "trapezoid") else np.trapz(per / (0.43 * h * h), d)
    return float(n + geom.width * geom.height / (0.43 * (40 * h0) ** 2))


@dataclass
class BedSolution(SolverResult):
    """Steady (or last transient) gas field in the bed.

    Attributes
    ----------
    status : int
        0 converged, -1 failed (fields are the last iterate).
    message : str
        One line.
    law : str
        Momentum law.
    P_c : float
        Cavity pressure [Pa].
    medium : Medium
        Gas and packing constants (``medium.K`` [m^2] is the permeability used).
    mesh : MeshData
        Mesh, boundary groups, triangles.
    P : ndarray (n_cells,)
        Cell pressures [Pa].
    velocity : ndarray (n_cells, 2)
        Cell superficial velocity [m/s] from the cell gradient and the momentum law.
    face_flux : ndarray (n_faces,)
        Conservative mass flux through each face along its normal [kg m^-1 s^-1] (per unit depth).
    mdot_cavity, mdot_surface, mdot_walls : float
        Leak-off mass rate out of the cavity, outflow through the free surface and through the walls
        (0 up to rounding) [kg m^-1 s^-1].
    theta, u_l, face_length : ndarray (n_cavity_faces,)
        Direction [rad] of each cavity face (sorted), its leak-off velocity [m/s] and length [m].
    sweeps : int
        Picard sweeps.
    change : float
        Final relative solution change [-].
    t : float
        Time [s] (inf for steady).
    """

    status: int
    message: str
    law: str
    P_c: float
    medium: Medium
    mesh: object
    geometry: object
    P: np.ndarray
    velocity: np.ndarray
    face_flux: np.ndarray
    mdot_cavity: float
    mdot_surface: float
    mdot_walls: float
    theta: np.ndarray
    u_l: np.ndarray
    face_length: np.ndarray
    sweeps: int
    change: float
    t: float = float("inf")
    extra: dict = field(default_factory=dict)

    @property
    def n_cells(self) -> int:
        return int(self.P.size)

    def cell_fields(self) -> dict[str, np.ndarray]:
        """P [Pa], |u| [m/s], velocity (n, 3) [m/s], rho [kg/m^3], Re_star [-] (local density) per cell."""
        med = self.medium
        rho = self.P / med.RgT
        speed = np.hypot(self.velocity[:, 0], self.velocity[:, 1])
        vel3 = np.column_stack([self.velocity, np.zeros(self.P.size)])
        return {"P": self.P, "speed": speed, "velocity": vel3, "rho": rho,
                "Re_star": rho * speed * med.d_p / (med.mu * (1.0 - med.alpha_g))}

    def leakoff_profile(self, theta) -> np.ndarray:
        """u_l(theta) [m/s] at directions ``theta`` [rad]: the face values, averaged over each direction's
        bin (length-weighted mean of the faces whose direction is nearest), so the integral is kept; a
        direction without a face of its own (more directions than faces) is interpolated."""
        theta = np.mod(np.asarray(theta, float), 2 * np.pi)
        d = np.abs(np.angle(np.exp(1j * (self.theta[:, None] - theta[None, :]))))  # (faces, directions)
        which = np.argmin(d, axis=1)
        num = np.bincount(which, weights=self.u_l * self.face_length, minlength=theta.size)
        den = np.bincount(which, weights=self.face_length, minlength=theta.size)
        out = np.full(theta.size, np.nan)
        ok = den > 0
        out[ok] = num[ok] / den[ok]
        if not np.all(ok):  # more directions than faces: periodic linear interpolation of the face values
            out[~ok] = np.interp(theta[~ok], self.theta, self.u_l, period=2 * np.pi)
        return out


def _checks(P_c, med, law, tol, max_sweeps):
    require(is_real(P_c) and 0 < P_c <= MAX_PRESSURE, "P",
            f"0 < P <= {MAX_PRESSURE:g} [Pa]", P_c)
    choice("law", law, LAWS, what="is unknown")
    require(is_real(tol) and 0 < tol < 1, "tol", "0 < tol < 1", tol)
    integer("max_sweeps", max_sweeps, 1, accepted="an integer >= 1")


def build_problem(md, geom, P_c, med, law, *, transient=False, solver=None, P_init=None, far_field=None):
    """The :class:`GasFlowProblem` of a bed mesh (``far_field(x, y)`` [Pa]: Dirichlet walls instead of no flux)."""
    dirichlet = {"cavity": (md.groups["cavity"], P_c), "surface": (md.groups["surface"], med.P0)}
    if far_field is not None:
        xf, yf = (np.asarray(c, float) for c in md.mesh.faceCenters)
        dirichlet["walls"] = (md.groups["walls"], far_field(xf, yf))
    if P_init is None:
        # start from the linear-in-P^2 profile of a line source and its image (the bipolar Darcy shape)
        xc, yc = (np.asarray(c, float) for c in md.mesh.cellCenters)
        a = geom.equivalent_radius()
        h = geom.depth
        c = math.sqrt(max(h * h - a * a, 1e-6 * h * h))
        s = np.log(np.hypot(xc, yc - c) / np.hypot(xc, yc + c)) / math.acosh(max(h / a, 1.0 + 1e-6))
        P_init = np.sqrt(np.maximum(med.P0**2 + (P_c**2 - med.P0**2) * np.clip(s, 0, 1), 1e-6 * med.P0**2))
    return GasFlowProblem(md.mesh, med, law, dirichlet, P_init, transient=transient, solver=solver)


def _solution(pb, md, geom, P_c, med, law, rep, t=float("inf"), status=None, message=None) -> BedSolution:
    F = pb.face_flux(rep.gamma)
    cav, surf = md.groups["cavity"], md.groups["surface"]
    walls = md.groups.get("walls", np.zeros_like(cav))
    xf, yf = (np.asarray(c, float) for c in md.mesh.faceCenters)
    A = pb.areas
    rho_c = P_c / med.RgT
    th = np.mod(np.arctan2(xf[cav], -(yf[cav] + geom.depth)), 2 * np.pi)
    u_l = -F[cav] / (A[cav] * rho_c)
    order = np.argsort(th)
    # cell velocity from the cell gradient and the momentum law (for output only)
    grad = np.asarray(pb.var.grad.value, float).T
    Gm = np.hypot(grad[:, 0], grad[:, 1])
    P = np.asarray(pb.var.value, float).copy()
    k = forchheimer_conductance(Gm, inertial_density(law, P, med), med.mu, med.K, med.c_F)
    vel = -k[:, None] * grad
    return BedSolution(status=rep.status if status is None else status, message=rep.message if message is None else message,
                       law=law, P_c=P_c, medium=med, mesh=md, geometry=geom, P=P, velocity=vel, face_flux=F,
                       mdot_cavity=float(-np.sum(F[cav])), mdot_surface=float(np.sum(F[surf])),
                       mdot_walls=float(np.sum(F[walls])), theta=th[order], u_l=u_l[order],
                       face_length=A[cav][order], sweeps=rep.sweeps, change=rep.change, t=t,
                       extra={"linear_solver": rep.linear} if rep.linear is not None else {})


def mesh_for(geom, resolution: int = 64, grading: float = 0.5):
    """The (cached) bed mesh, refusing meshes beyond :data:`MAX_CELLS` before building them."""
    _meshes._check_resolution(resolution, grading)
    n = estimate_cells(geom, resolution, grading)
    if n > MAX_CELLS:
        raise CavityInputError(f"resolution = {resolution}: about {n:.3g} cells, accepted <= {MAX_CELLS:g} cells "
                               "(lower --resolution)")
    path = _meshes.bed_mesh_file(geom, resolution, grading)
    try:
        return _meshes.read_mesh(path)
    except CavityInputError:
        raise
    except Exception:  # a damaged cache file (e.g. a run killed while another process read it): rebuild once
        path.unlink(missing_ok=True)
        return _meshes.read_mesh(_meshes.bed_mesh_file(geom, resolution, grading))


def solve_steady(geom, P_c: float, med: Medium, law: str = "ergun-local", *, resolution: int = 64,
                 grading: float = 0.5, tol: float = 1e-10, max_sweeps: int = 300, solver=None,
                 far_field=None, mesh=None, method: str = "picard") -> BedSolution:
    """Steady 2-D resolved gas flow around the cavity of ``geom`` (Picard, FiPy).

    Parameters
    ----------
    geom : BedGeometry
        Bed and cavity (:mod:`cavitypde.porous.meshes`).
    P_c : float
        Cavity pressure [Pa].
    med : Medium
        Gas and packing constants.
    law : {'darcy', 'ergun-local', 'ergun-ambient'}
        Momentum law.
    resolution : int
        Segments along the cavity boundary (mesh size h0 = perimeter/resolution at the cavity).
    grading : float
        Growth of the mesh size with the distance to the cavity (:mod:`cavitypde.porous.meshes`).
    tol, max_sweeps : float, int
        Picard criterion on max|P_new - P_old|/max(P_c, P0), and the sweep budget.
    solver : fipy solver or SparseSolver, optional
        Linear solver (default :func:`cavitypde.porous.problem.default_solver`); with a
        :class:`~cavitypde.porous.problem.SparseSolver` the result's ``extra["linear_solver"]`` holds its
        counters over this solve (factorisations, fallbacks...).
    far_field : callable (x, y) -> P [Pa], optional
        Dirichlet values on the walls instead of no flux (verification against an exact solution).
    mesh : MeshData, optional
        A mesh already read for ``geom``.
    method : {'picard', 'newton'}
        ``picard`` (default): :meth:`GasFlowProblem.picard`; ``newton``: :meth:`GasFlowProblem.newton`
        (exact Jacobian, 5-6 steps instead of 11-21 sweeps, same converged field to the tolerance;
        ``sweeps`` then counts Newton steps and ``solver`` is not used).

    Returns
    -------
    BedSolution
    """
    _checks(P_c, med, law, tol, max_sweeps)
    choice("method", method, ("picard", "newton"), what="is unknown")
    md = mesh if mesh is not None else mesh_for(geom, resolution, grading)
    pb = build_problem(md, geom, float(P_c), med, law, solver=solver, far_field=far_field)
    rep = pb.newton(tol, max_sweeps) if method == "newton" else pb.picard(tol, max_sweeps)
    sol = _solution(pb, md, geom, float(P_c), med, law, rep)
    if not rep.success:
        sol.message = f"bed2d.solve_steady ({law}, {md.n_cells} cells): {rep.message}"
    return sol


def solve_transient(geom, P_c: float, med: Medium, law: str = "ergun-local", *, t_end: float, dt0: float,
                    growth: float = 1.2, dt_max: float | None = None, resolution: int = 64, grading: float = 0.5,
                    tol: float = 1e-9, max_sweeps: int = 100, solver=None, mesh=None, progress=None,
                    max_steps: int = 100_000):
    """Filling of the bed from P0 with the cavity held at P_c from t = 0 (implicit Euler, gas storage).

    Returns ``(history, final)``: history is a dict of arrays ``t_s``, ``mdot_cavity_kg_m_s``,
    ``mdot_surface_kg_m_s``, ``bed_gas_kg_m`` (gas mass above P0 in the bed [kg/m]); final is the
    :class:`BedSolution` at the last step (status -1 and the history so far on failure).
    """
    _checks(P_c, med, law, tol, max_sweeps)
    for name, v in (("t_end", t_end), ("dt0", dt0)) + ((("dt_max", dt_max),) if dt_max is not None else ()):
        require(is_real(v) and v > 0, name, "> 0 [s]", v)
    t_end, growth = float(t_end), step_growth(growth)  # (a NumPy float32 would make the steps float32)
    md = mesh if mesh is not None else mesh_for(geom, resolution, grading)
    pb = build_problem(md, geom, float(P_c), med, law, transient=True, solver=solver,
                       P_init=np.full(md.n_cells, med.P0))
    vol = np.asarray(md.mesh.cellVolumes, float)
    hist = {"t_s": [0.0], "mdot_cavity_kg_m_s": [0.0], "mdot_surface_kg_m_s": [0.0], "bed_gas_kg_m": [0.0]}
    t, dt = 0.0, float(dt0)
    dt_max = t_end / 20 if dt_max is None else float(dt_max)
    rep = None
    budget = StepBudget(t_end, max_steps, "bed2d.solve_transient")
    while budget.running(t):
        dt = min(dt, dt_max, t_end - t)
        pb.update_old()
        rep = pb.picard(tol, max_sweeps, dt=dt)
        if not rep.success:
            budget.fail(f"bed2d.solve_transient failed at t = {t:.6g} s: {rep.message}")
            break
        t += dt
        F = pb.face_flux(rep.gamma)
        hist["t_s"].append(t)
        hist["mdot_cavity_kg_m_s"].append(float(-np.sum(F[md.groups["cavity"]])))
        hist["mdot_surface_kg_m_s"].append(float(np.sum(F[md.groups["surface"]])))
        hist["bed_gas_kg_m"].append(float(np.sum(med.alpha_g * (np.asarray(pb.var.value) - med.P0) / med.RgT * vol)))
        if progress is not None:
            progress.update(t)
        dt *= growth
    status, message = budget.status, budget.message
    if rep is None:
        rep = pb.picard(tol, max_sweeps)
    final = _solution(pb, md, geom, float(P_c), med, law, rep, t=t, status=status, message=message)
    return {k: np.array(v) for k, v in hist.items()}, final
