r"""FiPy finite-volume solver for isothermal gas flow through the granular ring R <= r <= R_m.

Equations (per radian; superficial velocity u; rho = P/(R_g T0); paper eq. 3.10 and SPEC.md)::

    alpha_g d(rho)/dt + (1/r) d(r rho u)/dr = 0                         gas storage + mass
    -dP/dr = (mu/K) u + c_F rho_F u|u|,  c_F = 1.75 (1-alpha_g)/(alpha_g^3 d_p)   Ergun / Forchheimer
    P(R) = P_c,  P(R_m) = P0

``rho_F`` is the gas density in the inertial term: 0 (``darcy``), rho (``ergun-local``, physical) or
rho_g0 (``ergun-ambient``, as Pi4 and eq. 3.14 are built).  The Forchheimer law is inverted in closed
form per face, ``u = k G`` with ``G = -dP/dr`` and ::

    k(G) = 2 / (mu/K + sqrt((mu/K)^2 + 4 c_F rho_F |G|))              [m^2 Pa^-1 s^-1]

so the mass equation is a nonlinear diffusion equation for P::

    (alpha_g/(R_g T0)) dP/dt = (1/r) d/dr ( r Gamma dP/dr ),   Gamma = rho_f k(G_f)  (FaceVariable)

Numerics.  Cell-centred finite volumes on ``CylindricalGrid1D`` (face areas r_f, cell volumes r_c dr),
uniform or geometrically graded towards the cavity (``grading`` = ratio of neighbouring cell sizes,
outward), solved by the mesh-agnostic :class:`cavitypde.porous.problem.GasFlowProblem`: the face law
from FiPy's face operators (``arithmeticFaceValue``, ``faceGrad``; on this mesh the two-point values,
including the half-cells at the two Dirichlet faces), an explicit FaceVariable coefficient updated in
place per Picard sweep, the linear solver passed as ``solver=`` (default
:func:`cavitypde.porous.problem.default_solver`: one SciPy LU factorisation reused across sweeps), Anderson-accelerated
sweeps stopped when max|P_new - P_old| / max(P_c, P0) < tol.  Transient problems use implicit Euler
steps with Picard sweeps inside each step.

Leak-off.  The mass flux through the cavity face is the conservative two-point flux
``m_0 = -R Gamma_0 (P_1 - P_c) / (r_1 - R)`` -- the flux the discrete mass balance of cell 1 uses -- and
``u_l = m_0 R_g T0 / (R P_c)``.  (FiPy's cell gradient ``var.grad`` is the wrong route on cylindrical
meshes: it is the Gauss sum (1/V) sum_f P_f A_f n_f = dP/dr + P/r, an O(1) error that does not decrease
under refinement.)  In steady state m_f is uniform over all faces.

Results carry ``status`` (0 converged, -1 failed), ``message`` and the derived ``success``
(:class:`cavitypde.result.SolverResult`); a failed solve keeps the last iterate.

All pressures are in Pa, radii in m, times in s, fluxes per radian in kg m^-1 s^-1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cavitypde.checks import fail, integer, is_real, positive, require
from cavitypde.errors import CavityInputError
from cavitypde.porous.exact import Medium, check_ring, darcy_flux
from cavitypde.porous.problem import (GasFlowProblem, StepBudget, default_solver, forchheimer_conductance,  # noqa: F401
                                      import_fipy, inertial_density, picard_iterate, step_growth)
from cavitypde.result import SolverResult

#: Largest number of cells of a ring (memory and time stay bounded).
MAX_CELLS = 1_000_000
#: Largest ratio of the biggest to the smallest cell of a geometric grading.
MAX_CELL_RATIO = 1e8


# ----------------------------------------------------------------------------- mesh
def ring_faces(R: float, R_m: float, cells: int, grading: float | str = 1.0) -> np.ndarray:
    """Face radii [m], shape (cells+1,), from R to R_m; cell sizes grow outward by ``grading``.

    ``grading="log"`` makes the mesh uniform in ln r (ratio (R_m/R)^(1/cells)), which keeps the
    cells next to the cavity small when R_m/R is large; ``grading="cos"`` places the faces at
    Chebyshev-Lobatto points of ln r, refining at both faces (the ergun-ambient law has a steep,
    square-root-like pressure drop at the outer face when P_c >> P0).
    """
    integer("cells", cells, 2, MAX_CELLS, accepted=f"an integer 2..{MAX_CELLS}")
    if isinstance(grading, str):
        if grading == "log":
            return R * (R_m / R) ** np.linspace(0.0, 1.0, cells + 1)
        if grading == "cos":
            return R * (R_m / R) ** (0.5 * (1.0 - np.cos(np.pi * np.arange(cells + 1) / cells)))
        fail("grading", grading, "a ratio in [0.5, 2], 'log' or 'cos'")
    require(is_real(grading) and 0.5 <= grading <= 2.0, "grading", "0.5 <= grading <= 2, 'log' or 'cos'",
            grading)
    if abs(math.log(grading)) * (cells - 1) > math.log(MAX_CELL_RATIO):
        raise CavityInputError(f"grading = {grading!r} with cells = {cells}: largest/smallest cell = grading^(cells-1) "
                               f"exceeds {MAX_CELL_RATIO:g} (a singular system); accepted |ln grading| (cells - 1) <= "
                               f"ln {MAX_CELL_RATIO:g}, or grading 'cos' / 'log'")
    w = np.ones(cells) if grading == 1.0 else grading ** np.arange(cells)
    f = np.concatenate([[0.0], np.cumsum(w)]) / np.sum(w)
    faces = R + (R_m - R) * f
    faces[-1] = R_m
    return faces


# ----------------------------------------------------------------------------- results
@dataclass
class RingSolution(SolverResult):
    """Resolved gas field in the ring (steady, or the last state of a transient run).

    Attributes
    ----------
    status : int
        0 converged, -1 failed (the fields are the last iterate).
    message : str
        One line.
    law : str
        Momentum law.
    r, P : ndarray, shape (n,)
        Cell-centre radii [m] and pressures [Pa].
    r_faces : ndarray, shape (n+1,)
        Face radii [m] (``r_faces[0] = R``, ``r_faces[-1] = R_m``).
    P_faces, u_faces, rho_faces, flux : ndarray, shape (n+1,)
        Face pressure [Pa], superficial velocity [m/s], density [kg/m^3] and mass flux per radian
        m_f = r_f rho_f u_f [kg m^-1 s^-1].
    m : float
        Mass flux per radian through the cavity face [kg m^-1 s^-1].
    u_l : float
        Leak-off velocity at the cavity face m R_g T0 / (R P_c) [m/s].
    sweeps : int
        Picard sweeps used (total over steps for transients).
    change : float
        Final relative solution change of the Picard loop [-].
    imbalance : float
        max |m_f - m| / |m| over the faces (steady: the flux uniformity) [-].
    """

    law: str
    R: float
    R_m: float
    P_c: float
    medium: Medium
    r: np.ndarray
    P: np.ndarray
    r_faces: np.ndarray
    P_faces: np.ndarray
    u_faces: np.ndarray
    rho_faces: np.ndarray
    flux: np.ndarray
    m: float
    u_l: float
    sweeps: int
    change: float
    imbalance: float
    t: float = float("inf")
    status: int = 0
    message: str = "converged"
    extra: dict = field(default_factory=dict)

    @property
    def cells(self) -> int:
        return self.r.size

    def cell_fields(self) -> dict[str, np.ndarray]:
        """Cell fields P [Pa], u [m/s], rho [kg/m^3], Re* [-] (u from the uniform-m relation)."""
        med = self.medium
        # cell velocity from the mean of the neighbouring face fluxes (conservative, per radian)
        m_c = 0.5 * (self.flux[:-1] + self.flux[1:])
        rho = self.P / med.RgT
        u = m_c / (self.r * rho)
        Re = rho * np.abs(u) * med.d_p / (med.mu * (1.0 - med.alpha_g))
        return {"P": self.P, "u": u, "rho": rho, "Re_star": Re}


class _Ring:
    """The ring problem on a ``CylindricalGrid1D``: a :class:`GasFlowProblem` with the ring's bookkeeping."""

    def __init__(self, R, R_m, P_c, med: Medium, law: str, cells: int, grading: float, solver,
                 transient: bool = False, P_init=None):
        fipy = import_fipy()
        self.R, self.R_m, self.P_c, self.med, self.law = R, R_m, P_c, med, law
        self.xf = ring_faces(R, R_m, cells, grading)
        self.mesh = fipy.CylindricalGrid1D(dx=np.diff(self.xf), origin=(R,))
        self.xc = 0.5 * (self.xf[:-1] + self.xf[1:])
        if P_init is None:  # the exact Darcy profile: a good start for every law
            m_d = float(darcy_flux(R, R_m, P_c, med))
            A = med.mu * med.RgT / med.K
            P_init = np.sqrt(np.maximum(med.P0**2 + 2.0 * A * m_d * np.log(R_m / self.xc), 1e-6 * med.P0**2))
        self.problem = GasFlowProblem(self.mesh, med, law, {"cavity": (self.mesh.facesLeft, P_c),
                                                            "outer": (self.mesh.facesRight, med.P0)},
                                      P_init, transient=transient, solver=solver)
        self.var = self.problem.var
        self.nx = np.asarray(self.mesh.faceNormals, float)[0]

    def fluxes(self, gamma=None):
        """Face pressure [Pa], density [kg/m^3] and outward (+r) mass flux per radian [kg m^-1 s^-1]."""
        P_f, grad, rho_f, g = self.problem.face_state()
        F = self.problem.face_flux(g if gamma is None else gamma)
        return P_f, rho_f, F * self.nx

    def picard(self, tol, max_sweeps, dt=None, depth=3):
        """Picard sweeps; returns ``(sweeps, change, gamma)``, sweeps <= 0 when they failed."""
        rep = self.problem.picard(tol, max_sweeps, dt=dt, depth=depth)
        return (rep.sweeps if rep.success else -max(rep.sweeps, 1)), rep.change, rep.gamma, rep.message

    def solution(self, sweeps, change, t=float("inf"), gamma=None, status=0, message="converged") -> RingSolution:
        med = self.med
        P_f, rho_f, m_f = self.fluxes(gamma)
        m0 = float(m_f[0])
        u_f = m_f / (self.xf * rho_f)
        imb = float(np.max(np.abs(m_f - m0)) / abs(m0)) if m0 != 0.0 else float(np.max(np.abs(m_f)))
        P_c = float(self.problem.values["cavity"].value)
        return RingSolution(law=self.law, R=self.R, R_m=self.R_m, P_c=P_c, medium=med,
                            r=self.xc.copy(), P=np.asarray(self.var.value, float).copy(), r_faces=self.xf.copy(),
                            P_faces=P_f, u_faces=u_f, rho_faces=rho_f, flux=m_f, m=m0,
                            u_l=m0 * med.RgT / (self.R * P_c), sweeps=sweeps,
                            change=change, imbalance=imb, t=t, status=status, message=message)


def solve_steady(R: float, R_m: float, P_c: float, med: Medium, law: str = "ergun-local", *,
                 cells: int = 200, grading: float | str = 1.0, tol: float = 1e-10, max_sweeps: int = 500,
                 solver=None) -> RingSolution:
    """Steady resolved ring flow by Picard sweeps (FiPy).

    Parameters
    ----------
    R, R_m : float
        Cavity radius and outer radius [m], 0 < R < R_m.
    P_c : float
        Cavity pressure [Pa] > 0 (P0 is ``med.P0``).
    med : Medium
        Gas and packing constants.
    law : {'darcy', 'ergun-local', 'ergun-ambient'}
        Momentum law.
    cells : int
        Number of cells.
    grading : float or 'log'
        Ratio of neighbouring cell sizes (outward); 1 is uniform, > 1 refines towards the cavity,
        ``'log'`` is uniform in ln r.
    tol : float
        Convergence criterion on max|P_new - P_old|/max(P_c, P0).
    max_sweeps : int
        Sweeps allowed (then ``status = -1``).
    solver : fipy solver, optional
        Linear solver instance (default :func:`default_solver`).

    Returns
    -------
    RingSolution
        With ``m``, ``u_l``, the face fields, ``sweeps``, ``change`` and the flux ``imbalance``;
        ``status = -1`` (and the last iterate) if the sweeps failed.
    """
    check_ring(R, R_m, P_c, law)
    _check_solve(tol, max_sweeps)
    ring = _Ring(float(R), float(R_m), float(P_c), med, law, cells, grading, solver)
    sweeps, change, g, msg = ring.picard(tol, max_sweeps)
    if sweeps < 0:
        return ring.solution(-sweeps, change, gamma=g, status=-1,
                             message=f"porous ring steady solve (radial.solve_steady): {msg}")
    return ring.solution(sweeps, change, gamma=g, message=msg)


def _check_solve(tol, max_sweeps):
    require(is_real(tol) and 0 < tol < 1, "tol", "0 < tol < 1", tol)
    integer("max_sweeps", max_sweeps, 1, 100_000, accepted="an integer 1..100000")


@dataclass
class TransientRun(SolverResult):
    """Time history of a fixed-geometry transient ring run.

    Attributes
    ----------
    status : int
        0 reached t_end, -1 failed (histories up to the failure).
    message : str
        One line (where and when for a failure).
    t : ndarray, shape (k,)
        Step times [s].
    m_cavity, m_outer : ndarray, shape (k,)
        Mass flux per radian through the cavity face and the outer face [kg m^-1 s^-1].
    u_l : ndarray, shape (k,)
        Leak-off velocity at the cavity face [m/s].
    snapshots : list of RingSolution
        Fields at the requested output times.
    final : RingSolution
        The last state.
    sweeps : int
        Total Picard sweeps.
    """

    t: np.ndarray
    m_cavity: np.ndarray
    m_outer: np.ndarray
    u_l: np.ndarray
    snapshots: list
    final: RingSolution
    sweeps: int
    status: int = 0
    message: str = "reached t_end"


def relaxation_time_estimate(R, R_m, P, med: Medium) -> float:
    """Diffusive relaxation time alpha_g mu (R_m - R)^2 / (K P) [s] of the gas in the ring."""
    return med.alpha_g * med.mu * (R_m - R) ** 2 / (med.K * P)


def solve_transient(R: float, R_m: float, P_c: float, med: Medium, law: str = "ergun-local", *,
                    t_end: float, dt0: float | None = None, dt_max: float | None = None, growth: float = 1.05,
                    P_init=None, cells: int = 100, grading: float = 1.0, tol: float = 1e-9,
                    max_sweeps: int = 100, t_out=(), solver=None, progress=None,
                    max_steps: int = 1_000_000) -> TransientRun:
    """Transient ring flow with gas storage, fixed R, R_m and boundary values (implicit Euler, FiPy).

    The ring starts at ``P_init`` (default P0 everywhere) and the cavity face is held at ``P_c`` from
    t = 0.  Time steps grow geometrically by ``growth`` from ``dt0`` to ``dt_max`` (defaults:
    1e-6 and 1e-2 times :func:`relaxation_time_estimate`).

    ``progress`` (a :class:`cavitypde.progress.Progress` over t [s], optional) is updated once per step.

    Returns
    -------
    TransientRun
        Flux histories, snapshots at ``t_out`` [s] (nearest step at or after), final state;
        ``status = -1`` with the history so far if a step's Picard sweeps failed or ``max_steps`` ran out.
    """
    check_ring(R, R_m, P_c, law)
    _check_solve(tol, max_sweeps)
    positive("t_end", t_end, "> 0 [s]")
    growth = step_growth(growth)
    tau = relaxation_time_estimate(R, R_m, P_c, med)
    dt = 1e-6 * tau if dt0 is None else dt0
    dt_max = 1e-2 * tau if dt_max is None else dt_max
    if P_init is None:
        P_init = np.full(cells, med.P0)
    ring = _Ring(float(R), float(R_m), float(P_c), med, law, cells, grading, solver, transient=True, P_init=P_init)
    if not (is_real(dt) and dt > 0 and is_real(dt_max) and dt_max > 0):
        raise CavityInputError(f"dt0 = {dt!r}, dt_max = {dt_max!r}: accepted > 0 [s]")
    t_end, dt, dt_max = float(t_end), float(dt), float(dt_max)   # (float32 would make the steps float32)
    t, ts, mc, mo, snaps, total = 0.0, [0.0], [], [], [], 0
    change, g = 0.0, None
    budget = StepBudget(t_end, max_steps, f"porous ring transient ({law})")
    outs = sorted(float(x) for x in t_out)
    P_f, rho_f, m_f = ring.fluxes()
    mc.append(float(m_f[0]))
    mo.append(float(m_f[-1]))
    while budget.running(t):
        dt = min(dt, dt_max, t_end - t)
        ring.var.updateOld()
        sweeps, change, g, msg = ring.picard(tol, max_sweeps, dt=dt)
        if sweeps < 0:
            budget.fail(f"porous ring transient (radial.solve_transient) failed at t = {t:.6g} s: {msg}")
            ring.var.setValue(ring.var.old.value)
            g = None
            break
        total += sweeps
        t += dt
        P_f, rho_f, m_f = ring.fluxes(g)
        ts.append(t)
        mc.append(float(m_f[0]))
        mo.append(float(m_f[-1]))
        while outs and t >= outs[0] * (1 - 1e-12):
            outs.pop(0)
            snaps.append(ring.solution(sweeps, change, t=t, gamma=g))
        if progress is not None:
            progress.update(t)
        dt *= growth
    status, message = budget.status, budget.message
    final = ring.solution(total, change, t=t, status=status, message=message)
    mc_a = np.array(mc)
    return TransientRun(t=np.array(ts), m_cavity=mc_a, m_outer=np.array(mo),
                        u_l=mc_a * med.RgT / (R * P_c), snapshots=snaps, final=final, sweeps=total,
                        status=status, message=message)
