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

* ``leak = 'ergun'``: eq. 3.17 in closed form (:func:`~cavitypde.model.leakoff.ergun_317`, default
  ``leak_dir = 'eq317'``) or eq. 3.14/3.15 per direction (``leak_dir = 'eq314'``);
* ``leak = 'darcy'``: the Darcy limit of the chosen law (3.17 without the inertial term, or 3.13);
* ``leak = 'none'``: no leak-off.

Reported effective quantities (``CavityResult.R``, ``Rdot``, ``u_l``, ``R_m``)::

    R_eff = sqrt(A_c/pi),   R_eff' = int R R' dtheta / (2 pi R_eff),
    u_eff = int u_l R dtheta / (2 pi R_eff),   R_m,eff = sqrt((A_c + A_s)/pi)

so that eq. 3.7 holds exactly with ``(R_eff, R_eff', u_eff)`` (``A_s`` is the conserved ring area).

Initial state: ``R_i = R0``, ``R_i' = 0``, ``P = P0``.  The system of 2N+1 ODEs can be stiff (the thin
upper ring has little inertia); it is integrated by ``scipy.integrate.solve_ivp`` with the method of
``Params.method`` (LSODA: stiffness detection) and an analytic (arrowhead) Jacobian, in two segments
split at t_inj.  The run stops (status 1) if the outline falls back into the injection cell
(``min R_i < 0.999 R0``): a directional collapse, a finite-time singularity of the radial-flow model
(N23 at t* = 3.92, top direction).  See ``docs/asymmetric.md``.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from cavitypde.errors import CavityInputError
from cavitypde.model import leakoff
from cavitypde.model.result import CavityResult
from cavitypde.model.symmetric import (CRITICAL_OVERPRESSURE, failure_message, measured_critical_time, output_times,
                                      reynolds_density)
from cavitypde.params import Params

#: Leak-off laws the per-direction model accepts (``Params.leak``).
LEAK_LAWS = ("none", "darcy", "ergun")


def directions(n: int) -> np.ndarray:
    """Angles theta_i = 2 pi i / n [rad], shape (n,); theta = 0 is the bottom of the cavity."""
    return 2.0 * math.pi * np.arange(n) / n


def paper_outer_radius(theta, D_b: float):
    """Initial outer radius R_m0(theta) = D_b (2 + cos theta)^2 [m] (paper section 4.2)."""
    return D_b * (2.0 + np.cos(theta)) ** 2


def ring_outer_radius(R, ring2):
    """R_m = sqrt(R^2 + R_m0^2 - R0^2) [m] per direction; ``ring2 = R_m0(theta)^2 - R0^2`` [m^2]."""
    return np.sqrt(np.asarray(R) ** 2 + ring2)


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
    if p.leak == "none":
        return np.zeros_like(R)
    rho = reynolds_density(p, P) if p.leak == "ergun" else 0.0
    if p.leak_dir == "eq317":
        return leakoff.ergun_317(R, R_m, P, p.P0, p.K_KC, p.mu_g, rho, p.d_p, p.alpha_g)
    if p.leak == "darcy":
        return leakoff.darcy_313(R, R_m, P, p.P0, p.K_KC, p.mu_g)
    return leakoff.ergun_314(R, R_m, P, p.P0, p.K_KC, p.mu_g, rho, p.d_p, p.alpha_g)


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
        self.nfev = 0
        self.njev = 0

    def split(self, y):
        n = self.n
        return y[:n], y[n:2 * n], y[2 * n]

    def rhs(self, t, y, Q: float):
        """dy/dt [SI] with injection rate Q [J m^-1 s^-1]; vectorised over directions."""
        p, n = self.p, self.n
        R, V, P = self.split(y)
        R_m = np.sqrt(R * R + self.ring2)
        lnr = 0.5 * np.log1p(self.ring2 / (R * R))  # ln(R_m/R), accurate for thin rings
        u = leak_velocity_dir(p, R, R_m, P)
        acc = ((P - p.P0) / p.rho_s + 0.5 * V * V * self.ring2 / (R_m * R_m)) / (R * lnr) - V * V / R
        A_c = 0.5 * self.w * np.dot(R, R)
        flux = self.w * np.dot(V + u, R)
        dP = ((p.gamma - 1.0) * Q - p.gamma * P * flux) / (self.k * A_c)
        out = np.empty(2 * n + 1)
        out[:n] = V
        out[n:2 * n] = acc
        out[2 * n] = dP
        self.nfev += 1
        return out

    def jac(self, t, y, Q: float):
        """Analytic Jacobian (dense, arrowhead pattern) of :meth:`rhs`.

        The leak-off derivatives du_i/dR_i and du_i/dP come from vectorised central differences of
        :func:`leak_velocity_dir` (u_i depends on R_i and P only).
        """
        p, n, w = self.p, self.n, self.w
        R, V, P = self.split(y)
        c = self.ring2
        Rm2 = R * R + c
        R_m = np.sqrt(Rm2)
        lnr = 0.5 * np.log1p(c / (R * R))
        num = (P - p.P0) / p.rho_s + 0.5 * V * V * c / Rm2
        den = R * lnr
        dnum_dR = -V * V * c * R / (Rm2 * Rm2)
        dden_dR = lnr - c / Rm2
        dacc_dR = (dnum_dR * den - num * dden_dR) / (den * den) + V * V / (R * R)
        dacc_dV = V * c / (Rm2 * den) - 2.0 * V / R
        dacc_dP = 1.0 / (p.rho_s * den)
        u = leak_velocity_dir(p, R, R_m, P)
        hR = 1e-6 * R
        up = leak_velocity_dir(p, R + hR, np.sqrt((R + hR) ** 2 + c), P)
        um = leak_velocity_dir(p, R - hR, np.sqrt((R - hR) ** 2 + c), P)
        du_dR = (up - um) / (2.0 * hR)
        hP = 1e-6 * P
        du_dP = (leak_velocity_dir(p, R, R_m, P + hP) - leak_velocity_dir(p, R, R_m, P - hP)) / (2.0 * hP)
        A_c = 0.5 * w * np.dot(R, R)
        flux = w * np.dot(V + u, R)
        kA = self.k * A_c
        dP = ((p.gamma - 1.0) * Q - p.gamma * P * flux) / kA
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


def _segments(p: Params, t_end: float):
    """(start, stop, Q/Q_E) of the injection and the free segment [s]."""
    ti = p.t_injection
    return [(0.0, ti, 1.0), (ti, t_end, 0.0)] if ti < t_end else [(0.0, t_end, 1.0)]


def _pressure_event(P0):
    def ev(t, y, *args):
        return y[-1] - P0
    ev.terminal = False
    ev.direction = -1
    return ev


def _nonphysical(t, y, *args):
    n = (y.size - 1) // 2
    return min(float(np.min(y[:n])), float(y[2 * n]))


_nonphysical.terminal = True
_nonphysical.direction = -1


#: The run stops when some R_i falls below this fraction of R0 (back into the injection cell).
COLLAPSE_FRACTION = 0.999


def _collapse_event(R0):
    """min_i R_i - 0.999 R0: the outline falls back into the injection cell somewhere (terminal)."""
    def ev(t, y, *args):
        n = (y.size - 1) // 2
        return float(np.min(y[:n])) - COLLAPSE_FRACTION * R0
    ev.terminal = True
    ev.direction = -1
    return ev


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
          jacobian: bool = True) -> CavityResult:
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

    Returns
    -------
    CavityResult
        ``R``, ``Rdot``, ``u_l``, ``R_m`` are the effective quantities of the module docstring;
        ``extra`` holds ``theta`` (N,), ``R_m0_dir`` (N,), ``R_dir``, ``Rdot_dir``, ``u_dir``, ``R_m_dir``
        (n_t, N), ``A_c`` (n_t,), ``njev`` and ``csv = {"outline.csv": {t_s, theta_rad, R_m}}`` (long
        format at the output times).  ``status`` -1 and a message if the integrator failed; 1 if the
        run stopped at a directional collapse (``t_events['collapse']``).
    """
    if p.leak not in LEAK_LAWS:
        raise CavityInputError(f"leak = {p.leak!r} is not available in the asymmetric model: accepted {' | '.join(LEAK_LAWS)}")
    n = p.n_dir
    theta = directions(n)
    R_m0 = _outer_radii(p, theta, outer_radius)
    sysm = PerDirectionSystem(p, R_m0)
    L, tc, P0 = p.L, p.t_c, p.P0
    t_end = p.t_end_star * tc
    t_out = output_times(t_end, p.n_out, extra=(p.t_injection,))
    y = np.concatenate([np.full(n, p.R0), np.zeros(n), [P0]])
    scale = np.concatenate([np.full(n, L), np.full(n, L / tc), [P0]])
    implicit = p.method in ("LSODA", "Radau", "BDF")
    ts, ys, crossings, collapses, dense = [], [], [], [], []
    status, message = 0, "success"
    for (a, b, q) in _segments(p, t_end):
        Q = q * p.Q_E
        sel = t_out[(t_out >= a) & (t_out <= b)]
        if ts and sel.size and sel[0] == a:
            sel = sel[1:]
        kw = {"jac": (lambda t, yy, Q=Q: sysm.jac(t, yy, Q))} if (jacobian and implicit) else {}
        sol = solve_ivp(lambda t, yy, Q=Q: sysm.rhs(t, yy, Q), (a, b), y, method=p.method, t_eval=sel,
                        rtol=p.rtol, atol=p.atol * scale,
                        events=(_pressure_event(P0), _nonphysical, _collapse_event(p.R0)),
                        dense_output=True, **kw)
        ts.append(sol.t)
        ys.append(sol.y)
        if sol.sol is not None and sol.t.size:
            dense.append((a, sol.t[-1], sol.sol))
        crossings.extend(sol.t_events[0].tolist())
        collapses.extend(sol.t_events[2].tolist())
        if sol.t_events[2].size and not sol.t_events[1].size:
            when = sol.t_events[2][0]
            i = int(np.argmin(sol.y_events[2][0][:n]))
            status = 1
            message = (f"{model} model (N = {n}) stopped at t = {when:.6g} s (t* = {when / tc:.6g}): the outline fell "
                       f"back to R0 in direction theta = {theta[i]:.4g} rad (collapse of the radial-flow model)")
            break
        failed = failure_message(sol, a, 1.0, tc, f"{model} model (N = {n})", "a radius or P")
        if failed:
            status, message = -1, failed
            break
        y = sol.y[:, -1]
    t = np.concatenate(ts)
    Y = np.concatenate(ys, axis=1)
    res = _assemble(p, sysm, theta, R_m0, t, Y, model, status, message)
    res.t_events = {"P_below_P0": np.array(crossings), "collapse": np.array(collapses)}
    res.t_cr_measured = critical_time(dense, t_end, P0)
    return res


def critical_time(dense, t_end: float, P0: float, thr: float = CRITICAL_OVERPRESSURE) -> float:
    """Last time [s] at which |P/P0 - 1| = thr (0 if never above, NaN if still above at t_end).

    ``dense`` is a list of ``(t_start, t_stop, OdeSolution)`` whose last state component is P [Pa];
    the symmetric model's :func:`~cavitypde.model.symmetric.measured_critical_time` does the work.
    """
    return measured_critical_time(dense, t_end, 1.0, P0, thr, component=-1)


def _assemble(p, sysm, theta, R_m0, t, Y, model, status, message) -> CavityResult:
    n, w = sysm.n, sysm.w
    Rd = Y[:n].T
    Vd = Y[n:2 * n].T
    P = Y[2 * n]
    R_md = np.sqrt(Rd**2 + sysm.ring2)
    ud = np.stack([leak_velocity_dir(p, Rd[k], R_md[k], P[k]) for k in range(t.size)]) if t.size else Rd * 0
    A_c = 0.5 * w * np.sum(Rd**2, axis=1)
    R_eff = np.sqrt(A_c / math.pi)
    Rdot_eff = w * np.sum(Rd * Vd, axis=1) / (2.0 * math.pi * R_eff)
    u_eff = w * np.sum(ud * Rd, axis=1) / (2.0 * math.pi * R_eff)
    A_s = 0.5 * w * np.sum(sysm.ring2)
    R_m_eff = np.sqrt((A_c + A_s) / math.pi)
    outline = {"t_s": np.repeat(t, n), "theta_rad": np.tile(theta, t.size), "R_m": Rd.ravel()}
    extra = {"theta": theta, "R_m0_dir": R_m0, "R_dir": Rd, "Rdot_dir": Vd, "u_dir": ud, "R_m_dir": R_md,
             "A_c": A_c, "njev": sysm.njev, "csv": {"outline.csv": outline}}
    return CavityResult(t=t, R=R_eff, Rdot=Rdot_eff, P=P, u_l=u_eff, R_m=R_m_eff, params=p, model=model,
                        status=status, message=message, nfev=sysm.nfev, extra=extra)


def effective_radius_at(res: CavityResult, t_star: float) -> float:
    """R_eff* at ``t_star`` [-], by cubic interpolation in log t of the output grid."""
    from scipy.interpolate import CubicSpline

    m = res.t > 0
    f = CubicSpline(np.log(res.t_star[m]), res.R_star[m])
    return float(f(math.log(t_star)))


def energy_budget(res: CavityResult) -> dict[str, np.ndarray]:
    """Energy terms [J/m] of a per-direction run (an exact invariant for ``leak='none'``, adiabatic).

    ``kinetic = sum_i (1/2) rho_s R_i^2 R_i'^2 ln(R_m,i/R_i) dtheta`` (summed over directions),
    ``internal = P A_c/(gamma-1)``, ``work = P0 (A_c - A_c0)``, ``injected = Q_E min(t, t_inj)``;
    ``total - injected`` is constant.
    """
    p = res.params
    x = res.extra
    w = 2.0 * math.pi / x["theta"].size
    R, V, R_m = x["R_dir"], x["Rdot_dir"], x["R_m_dir"]
    kin = 0.5 * p.rho_s * w * np.sum(R**2 * V**2 * np.log(R_m / R), axis=1)
    A_c = x["A_c"]
    internal = res.P * A_c / (p.gamma - 1.0)
    work = p.P0 * (A_c - math.pi * p.R0**2)
    injected = p.Q_E * np.minimum(res.t, p.t_injection)
    return {"kinetic": kin, "internal": internal, "work": work, "injected": injected,
            "total": kin + internal + work}


def gas_mass(res: CavityResult) -> np.ndarray:
    """Gas mass in the cavity P A_c/(R_g T0) [kg/m] (isothermal runs: m0 + Q_E t/h_I, leak 'none')."""
    return res.P * res.extra["A_c"] / res.params.RgT0
