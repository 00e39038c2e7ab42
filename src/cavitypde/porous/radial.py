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
outward).  The equation is built once with an explicit FaceVariable coefficient; each Picard sweep
re-evaluates Gamma from the current P (face pressure by linear interpolation, face gradient by the
two-point difference, including the half-cells at the two Dirichlet faces) *in place* and solves the
linear problem with the solver passed as ``solver=`` (default: SciPy LU).  The sweeps are
Anderson-accelerated (:func:`picard_iterate`; the fixed point is Picard's) and stop when
max|P_new - P_old| / max(P_c, P0) < tol.  Transient problems use implicit Euler steps with Picard sweeps
inside each step.

Leak-off.  The mass flux through the cavity face is the conservative two-point flux
``m_0 = -R Gamma_0 (P_1 - P_c) / (r_1 - R)`` -- the flux the discrete mass balance of cell 1 uses -- and
``u_l = m_0 R_g T0 / (R P_c)``.  (FiPy's cell gradient ``var.grad`` is the wrong route on cylindrical
meshes: it is the Gauss sum (1/V) sum_f P_f A_f n_f = dP/dr + P/r, an O(1) error that does not decrease
under refinement.  In FiPy 4.0.3 ``faceGrad`` on a constrained boundary face equals the two-point
gradient, so it happens to give the same value as the flux used here.)  In steady state m_f is uniform
over all faces.

All pressures are in Pa, radii in m, times in s, fluxes per radian in kg m^-1 s^-1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cavitypde.errors import CavityInputError, SolverFailure
from cavitypde.porous.exact import LAWS, Medium, check_ring, darcy_flux


def _fipy():
    import fipy

    return fipy


def default_solver():
    """SciPy sparse LU, the explicit default backend (never chosen from sys.argv or the environment).

    FiPy's default linear tolerance (1e-5 of the initial residual) would stop the Picard loop early
    with a zero change; the LU solve is asked for a residual of 1e-14 of the right-hand side.
    """
    from fipy.solvers.scipy import LinearLUSolver

    return LinearLUSolver(tolerance=1e-14, criterion="RHS", iterations=10)


# ----------------------------------------------------------------------------- pure kernels
def forchheimer_conductance(G, rho_F, mu, K, c_F):
    """k = u/G [m^2 Pa^-1 s^-1] of the Forchheimer law -dP/dr = G = (mu/K) u + c_F rho_F u|u|.

    Parameters
    ----------
    G : ndarray
        Pressure gradient -dP/dr [Pa/m] (either sign).
    rho_F : ndarray or float
        Density in the inertial term [kg/m^3] (0 for Darcy).
    mu, K, c_F : float
        Viscosity [Pa s], permeability [m^2], Forchheimer coefficient [1/m].
    """
    a = mu / K
    return 2.0 / (a + np.sqrt(a * a + 4.0 * c_F * rho_F * np.abs(G)))


def inertial_density(law: str, P_f, med: Medium):
    """rho_F [kg/m^3] at faces for ``law`` (0, local rho = P/(R_g T0), or rho_g0)."""
    if law == "darcy":
        return 0.0
    if law == "ergun-local":
        return P_f / med.RgT
    if law == "ergun-ambient":
        return med.rho_g0
    raise CavityInputError(f"law = {law!r} is unknown: accepted {' | '.join(LAWS)}")


def face_pressure_and_gradient(P, P_left, P_right, xc, xf):
    """Face pressures and dP/dx at all faces (two-point, Dirichlet values at the end faces).

    Parameters
    ----------
    P : ndarray, shape (n,)
        Cell values [Pa].
    P_left, P_right : float
        Boundary values at ``xf[0]`` and ``xf[-1]`` [Pa].
    xc : ndarray, shape (n,)
        Cell centres; ``xf`` : ndarray, shape (n+1,), face positions (same coordinate).

    Returns
    -------
    P_f, dPdx : ndarray, shape (n+1,)
    """
    ext_x = np.concatenate([[xf[0]], xc, [xf[-1]]])
    ext_P = np.concatenate([[P_left], P, [P_right]])
    d = np.diff(ext_x)
    dPdx = np.diff(ext_P) / d
    w = (xf - ext_x[:-1]) / d
    P_f = ext_P[:-1] + w * np.diff(ext_P)
    return P_f, dPdx


def ring_faces(R: float, R_m: float, cells: int, grading: float | str = 1.0) -> np.ndarray:
    """Face radii [m], shape (cells+1,), from R to R_m; cell sizes grow outward by ``grading``.

    ``grading="log"`` makes the mesh uniform in ln r (ratio (R_m/R)^(1/cells)), which keeps the
    cells next to the cavity small when R_m/R is large; ``grading="cos"`` places the faces at
    Chebyshev-Lobatto points of ln r, refining at both faces (the ergun-ambient law has a steep,
    square-root-like pressure drop at the outer face when P_c >> P0).
    """
    if not (isinstance(cells, (int, np.integer)) and cells >= 2):
        raise CavityInputError(f"cells = {cells!r} is out of range: accepted an integer >= 2")
    if isinstance(grading, str):
        if grading == "log":
            return R * (R_m / R) ** np.linspace(0.0, 1.0, cells + 1)
        if grading == "cos":
            return R * (R_m / R) ** (0.5 * (1.0 - np.cos(np.pi * np.arange(cells + 1) / cells)))
        raise CavityInputError(f"grading = {grading!r} is out of range: accepted a ratio in [0.5, 2], 'log' or 'cos'")
    if not (math.isfinite(grading) and 0.5 <= grading <= 2.0):
        raise CavityInputError(f"grading = {grading!r} is out of range: accepted 0.5 <= grading <= 2, 'log' or 'cos'")
    w = np.ones(cells) if grading == 1.0 else grading ** np.arange(cells)
    f = np.concatenate([[0.0], np.cumsum(w)]) / np.sum(w)
    faces = R + (R_m - R) * f
    faces[-1] = R_m
    return faces


# ----------------------------------------------------------------------------- results
@dataclass
class RingSolution:
    """Resolved gas field in the ring (steady, or the last state of a transient run).

    Attributes
    ----------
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
    extra: dict = field(default_factory=dict)

    @property
    def cells(self) -> int:
        return self.r.size

    def reynolds_faces(self, rho: str = "local") -> np.ndarray:
        """Re* = rho |u| d_p / (mu (1 - alpha_g)) at faces, with local or ambient density [-]."""
        med = self.medium
        dens = self.rho_faces if rho == "local" else med.rho_g0
        return dens * np.abs(self.u_faces) * med.d_p / (med.mu * (1.0 - med.alpha_g))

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
    """A FiPy ring problem built once: mesh, variable, FaceVariable coefficient, equation."""

    def __init__(self, R, R_m, P_c, med: Medium, law: str, cells: int, grading: float, solver,
                 transient: bool = False, P_init=None):
        fipy = _fipy()
        self.R, self.R_m, self.P_c, self.med, self.law = R, R_m, P_c, med, law
        self.xf = ring_faces(R, R_m, cells, grading)
        self.mesh = fipy.CylindricalGrid1D(dx=np.diff(self.xf), origin=(R,))
        self.xc = 0.5 * (self.xf[:-1] + self.xf[1:])
        if P_init is None:  # the exact Darcy profile: a good start for every law
            m_d = float(darcy_flux(R, R_m, P_c, med))
            A = med.mu * med.RgT / med.K
            P_init = np.sqrt(np.maximum(med.P0**2 + 2.0 * A * m_d * np.log(R_m / self.xc), 1e-6 * med.P0**2))
        self.var = fipy.CellVariable(mesh=self.mesh, value=np.asarray(P_init, float), hasOld=transient)
        self.left = fipy.Variable(value=P_c)
        self.var.constrain(self.left, self.mesh.facesLeft)
        self.var.constrain(med.P0, self.mesh.facesRight)
        self.gamma = fipy.FaceVariable(mesh=self.mesh, value=1.0)
        diff = fipy.DiffusionTerm(coeff=self.gamma)
        if transient:
            self.eq = fipy.TransientTerm(coeff=med.alpha_g / med.RgT) == diff
        else:
            self.eq = diff == 0.0
        self.solver = solver if solver is not None else default_solver()
        self.vol = self.mesh.cellVolumes

    def face_state(self, P):
        med = self.med
        P_f, dPdr = face_pressure_and_gradient(P, self.left.value, med.P0, self.xc, self.xf)
        rho_f = P_f / med.RgT
        k = forchheimer_conductance(-dPdr, inertial_density(self.law, P_f, med), med.mu, med.K, med.c_F)
        return P_f, dPdr, rho_f, k

    def update_coefficient(self) -> np.ndarray:
        P_f, dPdr, rho_f, k = self.face_state(self.var.value)
        g = rho_f * k
        self.gamma.setValue(g)
        return g

    def fluxes(self, gamma=None):
        """Face fluxes m_f = -r_f Gamma_f dP/dr (Gamma: the one of the last solve, or re-evaluated)."""
        P_f, dPdr, rho_f, k = self.face_state(self.var.value)
        g = rho_f * k if gamma is None else gamma
        m = -self.xf * g * dPdr
        return P_f, rho_f, m

    def picard(self, tol, max_sweeps, dt=None, depth=3):
        """Picard sweeps (coefficient from the iterate, then one linear solve), Anderson-accelerated.

        See :func:`picard_iterate`.  Returns ``(sweeps, change, gamma)``; sweeps is negative when
        ``max_sweeps`` was reached.
        """
        def sweep(x):
            self.var.setValue(x)
            g = self.update_coefficient()
            if dt is None:
                self.eq.solve(var=self.var, solver=self.solver)
            else:
                self.eq.solve(var=self.var, dt=dt, solver=self.solver)
            return self.var.value.copy(), g

        scale = max(float(self.left.value), self.med.P0)
        return picard_iterate(self.var.value.copy(), sweep, tol, max_sweeps, scale, depth,
                              setter=self.var.setValue)

    def solution(self, sweeps, change, t=float("inf"), gamma=None) -> RingSolution:
        med = self.med
        P_f, rho_f, m_f = self.fluxes(gamma)
        m0 = float(m_f[0])
        u_f = m_f / (self.xf * rho_f)
        imb = float(np.max(np.abs(m_f - m0)) / abs(m0)) if m0 != 0.0 else float(np.max(np.abs(m_f)))
        return RingSolution(law=self.law, R=self.R, R_m=self.R_m, P_c=float(self.left.value), medium=med,
                            r=self.xc.copy(), P=self.var.value.copy(), r_faces=self.xf.copy(), P_faces=P_f,
                            u_faces=u_f, rho_faces=rho_f, flux=m_f, m=m0,
                            u_l=m0 * med.RgT / (self.R * float(self.left.value)), sweeps=sweeps,
                            change=change, imbalance=imb, t=t)


def picard_iterate(x, sweep, tol, max_sweeps, scale, depth=3, setter=None):
    """Fixed-point iteration x <- g(x) with Anderson mixing (type II, ``depth`` previous residuals).

    ``sweep(x)`` returns ``(g(x), aux)``.  The loop stops when max|g(x) - x|/scale < tol (a criterion on
    the solution change, not a sweep count), leaving g(x) as the solution.  Anderson mixing keeps the
    fixed point and cuts the number of sweeps about twofold; an accelerated iterate that is not
    positive falls back to the plain update.  Returns ``(sweeps, change, aux)``, sweeps negative when
    ``max_sweeps`` was reached.
    """
    X, F = [], []
    change, aux = float("inf"), None
    for k in range(1, max_sweeps + 1):
        gx, aux = sweep(x)
        if not np.all(np.isfinite(gx)):
            raise SolverFailure("porous ring: non-finite pressure in a Picard sweep", where="radial.picard")
        f = gx - x
        change = float(np.max(np.abs(f))) / scale
        if change < tol:
            return k, change, aux
        X.append(gx)
        F.append(f)
        if len(F) > depth + 1:
            X.pop(0)
            F.pop(0)
        x = gx
        if depth and len(F) > 1:
            dF = np.array([F[i + 1] - F[i] for i in range(len(F) - 1)]).T
            dX = np.array([X[i + 1] - X[i] for i in range(len(X) - 1)]).T
            coef, *_ = np.linalg.lstsq(dF / scale, f / scale, rcond=None)
            xa = gx - dX @ coef
            if np.all(xa > 0):
                x = xa
    if setter is not None:
        setter(x)
    return -max_sweeps, change, aux


def _check_law(law):
    if law not in LAWS:
        raise CavityInputError(f"law = {law!r} is unknown: accepted {' | '.join(LAWS)}")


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
        Sweeps allowed before :class:`SolverFailure`.
    solver : fipy solver, optional
        Linear solver instance (default :func:`default_solver`).

    Returns
    -------
    RingSolution
        With ``m``, ``u_l``, the face fields, ``sweeps``, ``change`` and the flux ``imbalance``.
    """
    check_ring(R, R_m, P_c, law)
    ring = _Ring(float(R), float(R_m), float(P_c), med, law, cells, grading, solver)
    sweeps, change, g = ring.picard(tol, max_sweeps)
    if sweeps < 0:
        raise SolverFailure(f"porous ring ({law}): Picard sweeps did not reach tol = {tol:g} in {max_sweeps} "
                            f"sweeps (change {change:.3g})", where="radial.solve_steady",
                            partial=ring.solution(-sweeps, change))
    return ring.solution(sweeps, change)


@dataclass
class TransientRun:
    """Time history of a fixed-geometry transient ring run.

    Attributes
    ----------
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


def relaxation_time_estimate(R, R_m, P, med: Medium) -> float:
    """Diffusive relaxation time alpha_g mu (R_m - R)^2 / (K P) [s] of the gas in the ring."""
    return med.alpha_g * med.mu * (R_m - R) ** 2 / (med.K * P)


def solve_transient(R: float, R_m: float, P_c: float, med: Medium, law: str = "ergun-local", *,
                    t_end: float, dt0: float | None = None, dt_max: float | None = None, growth: float = 1.05,
                    P_init=None, cells: int = 100, grading: float = 1.0, tol: float = 1e-9,
                    max_sweeps: int = 100, t_out=(), solver=None) -> TransientRun:
    """Transient ring flow with gas storage, fixed R, R_m and boundary values (implicit Euler, FiPy).

    The ring starts at ``P_init`` (default P0 everywhere) and the cavity face is held at ``P_c`` from
    t = 0.  Time steps grow geometrically by ``growth`` from ``dt0`` to ``dt_max`` (defaults:
    1e-6 and 1e-2 times :func:`relaxation_time_estimate`).

    Returns
    -------
    TransientRun
        Flux histories, snapshots at ``t_out`` [s] (nearest step at or after), final state.
    """
    check_ring(R, R_m, P_c, law)
    if not (math.isfinite(t_end) and t_end > 0):
        raise CavityInputError(f"t_end = {t_end!r} is out of range: accepted > 0 [s]")
    tau = relaxation_time_estimate(R, R_m, P_c, med)
    dt = 1e-6 * tau if dt0 is None else dt0
    dt_max = 1e-2 * tau if dt_max is None else dt_max
    if P_init is None:
        P_init = np.full(cells, med.P0)
    ring = _Ring(float(R), float(R_m), float(P_c), med, law, cells, grading, solver, transient=True, P_init=P_init)
    t, ts, mc, mo, snaps, total = 0.0, [0.0], [], [], [], 0
    outs = sorted(float(x) for x in t_out)
    P_f, rho_f, m_f = ring.fluxes()
    mc.append(float(m_f[0]))
    mo.append(float(m_f[-1]))
    while t < t_end * (1 - 1e-12):
        dt = min(dt, dt_max, t_end - t)
        ring.var.updateOld()
        sweeps, change, g = ring.picard(tol, max_sweeps, dt=dt)
        if sweeps < 0:
            raise SolverFailure(f"porous ring transient ({law}): Picard did not converge at t = {t:.6g} s",
                                where="radial.solve_transient", t=t)
        total += sweeps
        t += dt
        P_f, rho_f, m_f = ring.fluxes(g)
        ts.append(t)
        mc.append(float(m_f[0]))
        mo.append(float(m_f[-1]))
        while outs and t >= outs[0] * (1 - 1e-12):
            outs.pop(0)
            snaps.append(ring.solution(sweeps, change, t=t, gamma=g))
        dt *= growth
    final = ring.solution(total, change, t=t)
    mc_a = np.array(mc)
    return TransientRun(t=np.array(ts), m_cavity=mc_a, m_outer=np.array(mo),
                        u_l=mc_a * med.RgT / (R * P_c), snapshots=snaps, final=final, sweeps=total)
