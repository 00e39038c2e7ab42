r"""The per-direction model of a buried (non-centrally symmetric) cavity (paper sections 3.2, 4.2).

N directions ``theta_i = 2 pi i / N`` (``theta = 0`` at the bottom, ``theta = pi`` towards the free
surface) each carry their own radius equation (3.16); one shared cavity pressure obeys (3.19)::

    (R_i R_i'' + R_i'^2) ln(R_m,i/R_i) + (1/2) R_i'^2 ((R_i/R_m,i)^2 - 1) = (P - P0)/rho_s     (3.16)
    k (1/2) P' int R^2 dtheta + gamma P int R' R dtheta = -gamma P int u_l R dtheta + (gamma-1) Q(t)  (3.19)

with ``k = 1`` adiabatic (3.18/3.19 as printed) and ``k = gamma`` isothermal (the factor of 3.9 on the
P' term).  Geometry (SPEC.md): ``R_m0(theta) = D_b (2 + cos theta)^2`` by default (injectable through
``solve(..., outer_radius=...)``), and the ring area per radian is conserved in every direction::

    R_m(theta)^2 - R(theta)^2 = R_m0(theta)^2 - R0^2.

The theta integrals use the periodic trapezoid rule ``int f dtheta ~ (2 pi/N) sum_i f_i``, which is
spectrally accurate for the smooth periodic outline; ``A_c = (1/2) int R^2 dtheta`` and
``R_eff = sqrt(A_c/pi)``.  Leak-off per direction (``Params.leak_dir``, with ``Params.leak``):

* ``leak = 'ergun'``: eq. 3.17 in closed form (:func:`~cavitypde.model.kernels.ergun_317_velocity`,
  default ``leak_dir = 'eq317'``) or eq. 3.14/3.15 per direction (``leak_dir = 'eq314'``);
* ``leak = 'darcy'``: the Darcy limit of the chosen law (3.17 without the inertial term, or 3.13);
* ``leak = 'none'``: no leak-off.

Reported effective quantities (``CavityResult.R``, ``Rdot``, ``u_l``, ``R_m``)::

    R_eff = sqrt(A_c/pi),   R_eff' = int R R' dtheta / (2 pi R_eff),
    u_eff = int u_l R dtheta / (2 pi R_eff),   R_m,eff = sqrt((A_c + A_s)/pi)

so that eq. 3.7 holds exactly with ``(R_eff, R_eff', u_eff)`` (``A_s`` is the conserved ring area).

Initial state: ``R_i = R0``, ``R_i' = 0``, ``P = P0``.  The system of 2N+1 ODEs can be stiff (the thin
upper ring has little inertia); it is integrated by the segment driver
:func:`cavitypde.model.segments.integrate` (the one the symmetric model uses) with the method of
``Params.method`` (LSODA: stiffness detection) and an analytic (arrowhead) Jacobian, in two segments
split at t_inj, with a step budget.  The equations are the kernels of :mod:`cavitypde.model.kernels`
(3.16 is :func:`~cavitypde.model.kernels.radius_acceleration`, 3.19 is
:func:`~cavitypde.model.kernels.pressure_rate` with the trapezoid-rule area and flux).  The run stops
(status 1) if the outline falls back into the injection cell
(``min R_i < 0.999 R0``): a directional collapse, a finite-time singularity of the radial-flow model
(N23 at t* = 3.92, top direction).  See ``docs/asymmetric.md``.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from cavitypde.errors import CavityInputError
from cavitypde.model import kernels
from cavitypde.model.result import CavityResult
from cavitypde.model.segments import CRITICAL_OVERPRESSURE, Event, integrate
from cavitypde.model.symmetric import output_times, reynolds_density
from cavitypde.params import Params

__all__ = ["solve", "directions", "paper_outer_radius", "leak_velocity_dir", "PerDirectionSystem",
           "effective_radius_at", "energy_budget", "gas_mass", "COLLAPSE_FRACTION", "CRITICAL_OVERPRESSURE",
           "MAX_OUTPUT_VALUES"]

#: Leak-off laws the per-direction model accepts (``Params.leak``).
LEAK_LAWS = ("none", "darcy", "ergun")
#: The run stops when some R_i falls below this fraction of R0 (back into the injection cell).
COLLAPSE_FRACTION = 0.999
#: Step budget of one per-direction run: N1-N25 take 200-520 steps at the default tolerances (10x
#: headroom); a step costs ~1 ms at N = 64, so a step-size collapse ends within seconds.
MAX_STEPS_PER_DIRECTION = 5_000
#: Largest n_out x (2 n_dir + 1) accepted: the per-direction output arrays (R, R', u, R_m per
#: direction and time, 8 bytes each) stay below ~1 GB.
MAX_OUTPUT_VALUES = 3e7

energy_budget = CavityResult.energy_budget
gas_mass = CavityResult.gas_mass


def directions(n: int) -> np.ndarray:
    """Angles theta_i = 2 pi i / n [rad], shape (n,); theta = 0 is the bottom of the cavity."""
    return 2.0 * math.pi * np.arange(n) / n


def paper_outer_radius(theta, D_b: float):
    """Initial outer radius R_m0(theta) = D_b (2 + cos theta)^2 [m] (paper section 4.2)."""
    return D_b * (2.0 + np.cos(theta)) ** 2


def _leak_dir(p: Params, R, R_m, lnr, P):
    """u_l per direction [m/s] (law ``p.leak``, form ``p.leak_dir``), lnr = ln(R_m/R)."""
    if p.leak == "none":
        return np.zeros_like(R)
    mobility = p.K_KC / p.mu_g
    b0 = kernels.inertial_coefficient(reynolds_density(p, P), p.d_p, p.mu_g, p.alpha_g) if p.leak == "ergun" else 0.0
    if p.leak_dir == "eq317":
        return kernels.ergun_317_velocity(R, R_m, lnr, P, p.P0, mobility, b0)
    return kernels.ergun_velocity(kernels.darcy_velocity(R, lnr, P, p.P0, mobility), b0, R, R_m)


def leak_velocity_dir(p: Params, R, R_m, P):
    """Leak-off velocity u_l(theta) [m/s] per direction, shape of ``R``.

    Parameters
    ----------
    p : Params
        Uses ``leak`` (none | darcy | ergun), ``leak_dir`` (eq317 | eq314) and ``re_density``.
    R, R_m : ndarray, shape (N,)
        Cavity and outer ring radius per direction [m].
    P : float
        Shared cavity pressure [Pa].
    """
    R = np.asarray(R, dtype=float)
    R_m = np.asarray(R_m, dtype=float)
    return _leak_dir(p, R, R_m, np.log(R_m / R), P)


class PerDirectionSystem:
    """Right-hand side and Jacobian of the 2N+1 ODEs, state ``y = (R_0..R_N-1, R'_0..R'_N-1, P)`` (SI).

    Parameters
    ----------
    p : Params
    R_m0 : ndarray, shape (N,)
        Initial outer radius per direction [m].
    """

    def __init__(self, p: Params, R_m0: np.ndarray):
        self.p = p
        self.n = R_m0.size
        self.w = 2.0 * math.pi / self.n
        self.ring2 = R_m0**2 - p.R0**2
        self.k = 1.0 if p.thermo == "adiabatic" else p.gamma
        self.drive = 1.0 / p.rho_s
        self.nfev = 0
        self.njev = 0

    def split(self, y):
        n = self.n
        return y[:n], y[n:2 * n], y[2 * n]

    def leak(self, R, P):
        """u_l per direction [m/s] at radii R (N,) and pressure P."""
        return _leak_dir(self.p, R, kernels.outer_radius(R, self.ring2), kernels.log_ratio(R, self.ring2), P)

    def rhs(self, t, y, Q: float):
        """dy/dt [SI] with injection rate Q [J m^-1 s^-1]; vectorised over directions."""
        p, n = self.p, self.n
        R, V, P = self.split(y)
        u = self.leak(R, P)
        acc = kernels.radius_acceleration(R, V, P, p.P0, self.drive, self.ring2)
        dP = kernels.pressure_rate(P, 0.5 * self.w * np.dot(R, R), self.w * np.dot(V + u, R),
                                   (p.gamma - 1.0) * Q, p.gamma, self.k)
        self.nfev += 1
        return np.concatenate([V, acc, [dP]])

    def jac(self, t, y, Q: float):
        """Analytic Jacobian (dense, arrowhead pattern) of :meth:`rhs`.

        The radius rows are exact (:func:`~cavitypde.model.kernels.radius_acceleration_jac`); the
        leak-off derivatives du_i/dR_i and du_i/dP come from vectorised central differences of the
        leak-off kernel (u_i depends on R_i and P only).
        """
        p, n, w = self.p, self.n, self.w
        R, V, P = self.split(y)
        dacc_dR, dacc_dV, dacc_dP = kernels.radius_acceleration_jac(R, V, P, p.P0, self.drive, self.ring2)
        u = self.leak(R, P)
        hR = 1e-6 * R
        du_dR = (self.leak(R + hR, P) - self.leak(R - hR, P)) / (2.0 * hR)
        hP = 1e-6 * P
        du_dP = (self.leak(R, P + hP) - self.leak(R, P - hP)) / (2.0 * hP)
        A_c = 0.5 * w * np.dot(R, R)
        flux = w * np.dot(V + u, R)
        kA = self.k * A_c
        dP = kernels.pressure_rate(P, A_c, flux, (p.gamma - 1.0) * Q, p.gamma, self.k)
        J = np.zeros((2 * n + 1, 2 * n + 1))
        idx = np.arange(n)
        J[idx, n + idx] = 1.0
        J[n + idx, idx] = dacc_dR
        J[n + idx, n + idx] = dacc_dV
        J[n:2 * n, 2 * n] = dacc_dP
        J[2 * n, :n] = -p.gamma * P * w * (V + u + R * du_dR) / kA - dP * w * R / A_c
        J[2 * n, n:2 * n] = -p.gamma * P * w * R / kA
        J[2 * n, 2 * n] = -p.gamma * (flux + P * w * np.dot(R, du_dP)) / kA
        self.njev += 1
        return J


def _outer_radii(p: Params, theta: np.ndarray, outer_radius) -> np.ndarray:
    if outer_radius is None:
        if p.D_b is None:
            raise CavityInputError("D_b is unset: the asymmetric model needs a buried case (D_b > R0 [m])")
        R_m0 = paper_outer_radius(theta, p.D_b)
    elif callable(outer_radius):
        R_m0 = np.asarray(outer_radius(theta), dtype=float) * np.ones_like(theta)
    else:
        R_m0 = np.full_like(theta, float(outer_radius))
    if not np.all(np.isfinite(R_m0)) or np.min(R_m0) <= p.R0:
        raise CavityInputError(f"outer radius R_m0(theta) = {np.min(R_m0):g} m somewhere: accepted > R0 = {p.R0:g} m")
    return R_m0


def solve(p: Params, *, outer_radius: Callable | float | None = None, model: str = "asymmetric",
          jacobian: bool = True, progress=None, max_steps: int = MAX_STEPS_PER_DIRECTION) -> CavityResult:
    """Integrate the per-direction model from t = 0 to ``t_end_star * t_c``.

    Parameters
    ----------
    p : Params
        ``n_dir`` directions; ``D_b`` must be set unless ``outer_radius`` is given.  Pi numbers and
        ``R_star`` use ``L = p.L`` (D_b for buried cases).
    outer_radius : callable or float, optional
        Rule theta [rad] (shape (N,)) -> R_m0(theta) [m], or one constant radius [m] for every
        direction.  Default ``D_b (2 + cos theta)^2``.
    jacobian : bool
        Pass the analytic Jacobian to the integrator (ignored by the explicit methods).
    progress : cavitypde.progress.Progress, optional
        Updated with the simulated time [s] after every accepted step.
    max_steps : int
        Step budget of the run (status -1 with a message when spent).

    Returns
    -------
    CavityResult
        ``R``, ``Rdot``, ``u_l``, ``R_m`` are the effective quantities of the module docstring;
        ``extra`` holds ``theta`` (N,), ``R_m0_dir`` (N,), ``R_dir``, ``Rdot_dir``, ``u_dir``, ``R_m_dir``
        (n_t, N) [m, m/s], ``A_c`` (n_t,) [m^2] and ``csv = {"outline.csv": {t_s, theta_rad,
        R_cavity_m, R_outer_m}}`` (long format at the output times).  ``status`` -1 and a message if
        the integrator failed; 1 if the run stopped at a directional collapse (``t_events['collapse']``).
    """
    if p.leak not in LEAK_LAWS:
        raise CavityInputError(f"leak = {p.leak!r} is not available in the asymmetric model: accepted {' | '.join(LEAK_LAWS)}")
    n = p.n_dir
    if p.n_out * (2 * n + 1) > MAX_OUTPUT_VALUES:
        raise CavityInputError(f"n_out = {p.n_out} with n_dir = {n} is out of range: accepted "
                               f"n_out x (2 n_dir + 1) <= {MAX_OUTPUT_VALUES:.0e} (output arrays in memory)")
    theta = directions(n)
    R_m0 = _outer_radii(p, theta, outer_radius)
    sysm = PerDirectionSystem(p, R_m0)
    L, tc, P0 = p.L, p.t_c, p.P0
    t_end = p.t_end_star * tc
    y0 = np.concatenate([np.full(n, p.R0), np.zeros(n), [P0]])
    scale = np.concatenate([np.full(n, L), np.full(n, L / tc), [P0]])
    w = sysm.w

    def describe_collapse(t, y):
        i = int(np.argmin(y[:n]))
        return (f"the outline fell back to R0 in direction theta = {theta[i]:.4g} rad "
                "(collapse of the radial-flow model)")

    events = (Event("nonphysical", lambda t, y: min(float(np.min(y[:n])), float(y[2 * n])), failure=True,
                    describe=lambda t, y: "a radius or P reached zero"),
              Event("collapse", lambda t, y: float(np.min(y[:n])) - COLLAPSE_FRACTION * p.R0, failure=False,
                    describe=describe_collapse))
    observe = lambda Y: (np.sqrt(0.5 * w * np.sum(Y[:n] ** 2, axis=0) / math.pi), Y[2 * n])
    make_jac = (lambda q: (lambda t, yy: sysm.jac(t, yy, q * p.Q_E))) if jacobian else None
    tr = integrate(lambda q: (lambda t, yy: sysm.rhs(t, yy, q * p.Q_E)), y0, t_end=t_end, t_inj=p.t_injection,
                   t_out=output_times(t_end, p.n_out, extra=(p.t_injection,)), method=p.method, rtol=p.rtol,
                   atol=p.atol * scale, observe=observe, P_ref=P0, t_c=tc, label=f"{model} model (N = {n})",
                   events=events, make_jac=make_jac, max_steps=max_steps, progress=progress)
    res = _assemble(p, sysm, theta, R_m0, tr.t, tr.y, model, tr.status, tr.message)
    collapse = np.array([tr.t[-1]]) if tr.status == 1 else np.array([])
    res.t_events = {"P_below_P0": tr.t_events["P_below_P0"], "collapse": collapse}
    res.t_cr_measured, res.extrema, res.n_steps = tr.t_cr, tr.extrema, tr.n_steps
    return res


def _assemble(p, sysm, theta, R_m0, t, Y, model, status, message) -> CavityResult:
    n, w = sysm.n, sysm.w
    Rd = Y[:n].T
    Vd = Y[n:2 * n].T
    P = Y[2 * n]
    R_md = kernels.outer_radius(Rd, sysm.ring2)
    ud = np.stack([sysm.leak(Rd[k], P[k]) for k in range(t.size)]) if t.size else Rd * 0
    A_c = 0.5 * w * np.sum(Rd**2, axis=1)
    R_eff = np.sqrt(A_c / math.pi)
    Rdot_eff = w * np.sum(Rd * Vd, axis=1) / (2.0 * math.pi * R_eff)
    u_eff = w * np.sum(ud * Rd, axis=1) / (2.0 * math.pi * R_eff)
    A_s = 0.5 * w * np.sum(sysm.ring2)
    R_m_eff = np.sqrt((A_c + A_s) / math.pi)
    outline = {"t_s": np.repeat(t, n), "theta_rad": np.tile(theta, t.size), "R_cavity_m": Rd.ravel(),
               "R_outer_m": R_md.ravel()}
    extra = {"theta": theta, "R_m0_dir": R_m0, "R_dir": Rd, "Rdot_dir": Vd, "u_dir": ud, "R_m_dir": R_md,
             "A_c": A_c, "njev": sysm.njev, "csv": {"outline.csv": outline}}
    return CavityResult(t=t, R=R_eff, Rdot=Rdot_eff, P=P, u_l=u_eff, R_m=R_m_eff, params=p, model=model,
                        status=status, message=message, nfev=sysm.nfev, njev=sysm.njev, extra=extra)


def effective_radius_at(res: CavityResult, t_star: float) -> float:
    """R_eff* at ``t_star`` [-], by cubic interpolation in log t of the output grid."""
    from scipy.interpolate import CubicSpline

    m = res.t > 0
    f = CubicSpline(np.log(res.t_star[m]), res.R_star[m])
    return float(f(math.log(t_star)))
