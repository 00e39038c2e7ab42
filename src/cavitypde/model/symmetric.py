r"""The closed three-equation model for a centrally symmetric cavity (paper section 3.1).

State ``y = (R, dR/dt, P)``; the ring area is conserved, ``R_m = sqrt(R^2 + R_m0^2 - R0^2)``::

    (R R'' + R'^2) ln(R_m/R) + (1/2) R'^2 ((R/R_m)^2 - 1) = (P - P0)/rho_s            (3.4)
    k pi R^2 P' + 2 pi gamma P R R' = -2 pi gamma R P u_l + (gamma - 1) Q(t)         (3.7, 3.9)

with ``k = 1`` adiabatic (3.7), ``k = gamma`` isothermal (3.9), ``Q(t) = Q_E`` for ``t <= t_inj``, and
``u_l`` from :mod:`cavitypde.model.leakoff` (``none``, ``darcy`` 3.13, ``ergun`` 3.14/3.15).

Dimensionless form (t* = t/t_c, R* = R/L, P* = P/P0, u* = u_l t_c/L; eq. 3.20 with the third
equation corrected, see ``docs/model.md``)::

    ln(1+alpha)(R* R*'' + R*'^2) + (1/2) R*'^2 (1/(1+alpha)^2 - 1) = Pi1 (P* - 1)
    k R*^2 P*' + 2 gamma R* R*' P* = ((gamma-1)/pi) Pi2 q(t*) - 2 gamma P* R* u*
    (1 + beta Re* ) ln(1+alpha) R* u* = (Pi3/2) (P* - 1/P*),   Re* = Pi4 u_bar* (x P* if local)

Initial state (SPEC.md): R = R0, R' = 0, P = P0.  Both formulations are integrated with
scipy's ``solve_ivp`` solvers (LSODA by default; :func:`cavitypde.model._fast_ivp.lean_solve_ivp` runs solve_ivp's step loop
with the event and output bookkeeping vectorised after the loop) in two segments split at t_inj.
"""

from __future__ import annotations

import math
import numpy as np
from scipy.optimize import brentq

from cavitypde.errors import CavityInputError
from cavitypde.model import leakoff
from cavitypde.model._fast_ivp import evaluate, lean_solve_ivp
from cavitypde.model.result import CavityResult
from cavitypde.params import BETA, Params

#: |P*-1| threshold of the measured critical time (section 4.1).
CRITICAL_OVERPRESSURE = 0.01


def require_symmetric(p: Params) -> None:
    if p.R_m0 is None:
        raise CavityInputError("R_m0 is unset: the symmetric model needs R_m0 > R0 [m] (use --model equivalent for buried cases)")


def ring_outer_radius(R, R_m0: float, R0: float):
    """R_m = sqrt(R^2 + R_m0^2 - R0^2) [m]: the ring area is conserved."""
    return np.sqrt(np.asarray(R) ** 2 + (R_m0 * R_m0 - R0 * R0))


def reynolds_density(p: Params, P):
    """Density in Re* [kg/m^3]: rho_g0 (ambient) or rho_g0 P/P0 (local)."""
    return p.rho_g0 if p.re_density == "ambient" else p.rho_g0 * np.asarray(P) / p.P0


def leak_velocity(p: Params, R, R_m, P):
    """Leak-off velocity u_l [m/s] of law ``p.leak`` at cavity radius R, ring radius R_m, pressure P."""
    if p.leak == "none":
        return np.zeros_like(np.asarray(P, dtype=float))
    if p.leak == "darcy":
        return leakoff.darcy_313(R, R_m, P, p.P0, p.K_KC, p.mu_g)
    if p.leak == "ergun":
        rho = reynolds_density(p, P)
        return leakoff.ergun_314(R, R_m, P, p.P0, p.K_KC, p.mu_g, rho, p.d_p, p.alpha_g)
    if p.leak == "resolved":
        from cavitypde.porous.resolved import resolved_leakoff

        return resolved_leakoff(p, R, R_m, P)
    raise CavityInputError(f"leak = {p.leak!r} has no instantaneous velocity (transient is a coupled solve)")


def injection_rate(p: Params, t: float) -> float:
    """Q(t) [J m^-1 s^-1]: Q_E while t <= t_inj, then 0."""
    return p.Q_E if t <= p.t_injection else 0.0


def rhs_dimensional(t, y, p: Params, Q: float):
    """dy/dt of the dimensional state y = (R [m], R' [m/s], P [Pa]) with injection rate Q."""
    R, V, P = y
    R_m = math.sqrt(R * R + p.R_m0 * p.R_m0 - p.R0 * p.R0)
    lnr = math.log(R_m / R)
    u = float(leak_velocity(p, R, R_m, P))
    acc = ((P - p.P0) / p.rho_s - 0.5 * V * V * ((R / R_m) ** 2 - 1.0)) / (R * lnr) - V * V / R
    k = 1.0 if p.thermo == "adiabatic" else p.gamma
    dP = ((p.gamma - 1.0) * Q - 2.0 * math.pi * p.gamma * R * P * (V + u)) / (k * math.pi * R * R)
    return (V, acc, dP)


def leak_star(p: Params, Rs, Rms, Ps):
    """Dimensionless leak-off u* of the corrected third equation of 3.20."""
    if p.leak == "none":
        return np.zeros_like(np.asarray(Ps, dtype=float))
    pis = p.pis
    lnr = np.log(Rms / Rs)
    S = 0.5 * pis["Pi3"] * (Ps - 1.0 / Ps) / (Rs * lnr)
    if p.leak == "darcy":
        return S
    if p.leak == "ergun":
        b = BETA * pis["Pi4"] * leakoff.average_velocity_factor(Rs, Rms)
        if p.re_density == "local":
            b = b * Ps
        return leakoff.solve_quadratic_velocity(S, b)
    L, tc = p.L, p.t_c
    return leak_velocity(p, Rs * L, Rms * L, Ps * p.P0) * tc / L


def rhs_dimensionless(ts, y, p: Params, q: float, consts):
    """dy*/dt* of y* = (R*, R*', P*); q is Q(t)/Q_E (1 or 0)."""
    Rs, Vs, Ps = y
    Pi1, Pi2, ring2 = consts
    Rms = math.sqrt(Rs * Rs + ring2)
    lnr = math.log(Rms / Rs)
    us = float(leak_star(p, Rs, Rms, Ps))
    acc = (Pi1 * (Ps - 1.0) - 0.5 * Vs * Vs * ((Rs / Rms) ** 2 - 1.0)) / (Rs * lnr) - Vs * Vs / Rs
    k = 1.0 if p.thermo == "adiabatic" else p.gamma
    dP = ((p.gamma - 1.0) / math.pi * Pi2 * q - 2.0 * p.gamma * Ps * Rs * (Vs + us)) / (k * Rs * Rs)
    return (Vs, acc, dP)


def _fast_rhs(p: Params, formulation: str, q: float):
    """A float-only closure equal to :func:`rhs_dimensional` / :func:`rhs_dimensionless`, or ``None``
    for a leak law it does not cover.

    ``q`` is Q(t)/Q_E (1 or 0).  The operations are those of the generic right-hand sides in the same
    order (constants hoisted out only where that leaves every rounding unchanged), so the solver takes
    the same steps; it exists because the generic ones call numpy on scalars, which made the
    right-hand side the larger part of the cost of one case.
    """
    if p.leak not in ("none", "darcy", "ergun"):
        return None
    g = p.gamma
    k = 1.0 if p.thermo == "adiabatic" else g
    sqrt, log, pi = math.sqrt, math.log, math.pi
    leak, local = p.leak, p.re_density == "local"
    two_g = 2.0 * g
    if formulation == "dimensional":
        P0, rho_s, R_m0, R0 = p.P0, p.rho_s, p.R_m0, p.R0
        K, two_mu = p.K_KC, 2.0 * p.mu_g
        rho_g0, d_p, mu_a = p.rho_g0, p.d_p, p.mu_g * (1.0 - p.alpha_g)
        b_amb = BETA * rho_g0 * d_p / mu_a
        src = (g - 1.0) * (q * p.Q_E)
        two_pi_g, k_pi = 2.0 * pi * g, k * pi

        def fun(t, y):
            R, V, P = y
            R_m = sqrt(R * R + R_m0 * R_m0 - R0 * R0)
            lnr = log(R_m / R)
            if leak == "none":
                u = 0.0
            else:
                u = K * (P * P - P0 * P0) / (two_mu * R * P * log(R_m / R))
                if leak == "ergun":
                    b0 = BETA * (rho_g0 * P / P0) * d_p / mu_a if local else b_amb
                    alpha = R_m / R - 1.0
                    b = b0 * ((2.0 + alpha) / (2.0 + 2.0 * alpha))
                    u = 2.0 * u / (1.0 + sqrt(1.0 + 4.0 * b * abs(u)))
            acc = ((P - P0) / rho_s - 0.5 * V * V * ((R / R_m) ** 2 - 1.0)) / (R * lnr) - V * V / R
            dP = (src - two_pi_g * R * P * (V + u)) / (k_pi * R * R)
            return (V, acc, dP)

        return fun
    pis = p.pis
    Pi1 = pis["Pi1"]
    ring2 = (p.R_m0**2 - p.R0**2) / p.L**2
    src = (g - 1.0) / pi * pis["Pi2"] * q
    cS = 0.5 * pis["Pi3"]
    cb = BETA * pis["Pi4"]

    def fun(t, y):
        Rs, Vs, Ps = y
        Rms = sqrt(Rs * Rs + ring2)
        lnr = log(Rms / Rs)
        if leak == "none":
            us = 0.0
        else:
            us = cS * (Ps - 1.0 / Ps) / (Rs * lnr)
            if leak == "ergun":
                alpha = Rms / Rs - 1.0
                b = cb * ((2.0 + alpha) / (2.0 + 2.0 * alpha))
                if local:
                    b = b * Ps
                us = 2.0 * us / (1.0 + sqrt(1.0 + 4.0 * b * abs(us)))
        acc = (Pi1 * (Ps - 1.0) - 0.5 * Vs * Vs * ((Rs / Rms) ** 2 - 1.0)) / (Rs * lnr) - Vs * Vs / Rs
        dP = (src - two_g * Ps * Rs * (Vs + us)) / (k * Rs * Rs)
        return (Vs, acc, dP)

    return fun

def output_times(t_end: float, n: int, extra=()) -> np.ndarray:
    """Output times [s]: 0 and a geometric grid from 1e-4 t_end to t_end, plus ``extra``."""
    grid = np.geomspace(1e-4 * t_end, t_end, n - 1)
    return np.unique(np.concatenate([[0.0], grid, [e for e in extra if 0 < e < t_end]]))


def _segments(p: Params, t_end: float):
    ti = p.t_injection
    if ti < t_end:
        return [(0.0, ti, 1.0), (ti, t_end, 0.0)]
    return [(0.0, t_end, 1.0)]


def _nonphysical(t, y, *args):
    return min(y[0], y[2])


_nonphysical.terminal = True
_nonphysical.direction = -1


def solve(p: Params, *, formulation: str = "dimensional", model: str = "symmetric") -> CavityResult:
    """Integrate the symmetric model from t = 0 to ``t_end_star * t_c``.

    Parameters
    ----------
    p : Params
        Parameters (``R_m0`` must be set).  ``p.leak == 'transient'`` hands over to the coupled
        FiPy solver :func:`cavitypde.porous.coupled.solve_transient`.
    formulation : {'dimensional', 'dimensionless'}
        Which equation set to integrate; both give the same trajectory to solver tolerance.

    Returns
    -------
    CavityResult
        ``status`` 0 on success, -1 when the integrator failed (the result holds what was computed
        up to the failure and ``message`` says where and when).
    """
    require_symmetric(p)
    if formulation not in ("dimensional", "dimensionless"):
        raise CavityInputError(f"formulation = {formulation!r}: accepted dimensional | dimensionless")
    if p.leak == "transient":
        from cavitypde.porous.coupled import solve_transient

        return solve_transient(p)
    t_end = p.t_end_star * p.t_c
    t_out = output_times(t_end, p.n_out, extra=(p.t_injection,))
    L, tc, P0 = p.L, p.t_c, p.P0
    if formulation == "dimensional":
        y0 = np.array([p.R0, 0.0, P0])
        scale = np.array([L, L / tc, P0])
        tscale = 1.0
        def make(Q):
            return _fast_rhs(p, formulation, Q) or (lambda t, y: rhs_dimensional(t, y, p, Q * p.Q_E))
    else:
        y0 = np.array([p.R0 / L, 0.0, 1.0])
        scale = np.ones(3)
        tscale = tc
        consts = (p.pis["Pi1"], p.pis["Pi2"], (p.R_m0**2 - p.R0**2) / L**2)
        def make(q):
            return _fast_rhs(p, formulation, q) or (lambda t, y: rhs_dimensionless(t, y, p, q, consts))

    ts, ys, nfev, status, message = [], [], 0, 0, "success"
    crossings = []
    dense = []
    y = y0
    for (a, b, q) in _segments(p, t_end):
        fun = make(q)
        sel = t_out[(t_out >= a) & (t_out <= b)]
        if ts and sel.size and sel[0] == a:
            sel = sel[1:]
        ev = _event_pressure(1.0 if formulation == "dimensionless" else P0)
        sol = lean_solve_ivp(fun, (a / tscale, b / tscale), y, method=p.method, t_eval=sel / tscale,
                              rtol=p.rtol, atol=p.atol * scale, events=(ev, _nonphysical))
        nfev += sol.nfev
        ts.append(sol.t * tscale)
        ys.append(sol.y)
        dense.append((a, sol.t[-1] * tscale if sol.t.size else a, sol.sol))
        crossings.extend((sol.t_events[0] * tscale).tolist())
        failed = failure_message(sol, a, tscale, tc, f"{model} model ({formulation})", "R or P")
        if failed:
            status, message = -1, failed
            break
        y = sol.y[:, -1]
    t = np.concatenate(ts)
    Y = np.concatenate(ys, axis=1)
    if formulation == "dimensionless":
        Y = Y * np.array([L, L / tc, P0])[:, None]
    R, V, P = Y
    R_m = ring_outer_radius(R, p.R_m0, p.R0)
    u = np.asarray(leak_velocity(p, R, R_m, P), dtype=float) * np.ones_like(R)
    res = CavityResult(t=t, R=R, Rdot=V, P=P, u_l=u, R_m=R_m, params=p, model=model,
                       status=status, message=message, nfev=nfev,
                       t_events={"P_below_P0": np.array(crossings)})
    res.t_cr_measured = measured_critical_time(dense, t_end, tscale, 1.0 if formulation == "dimensionless" else P0)
    return res


def failure_message(sol, a, tscale, t_c, label, what_zero):
    """Why and when the segment ``sol`` (started at ``a`` [s]) failed, or None if it did not.

    A segment fails when the integrator did not finish (``sol.status != 0``) or the zero guard (event 1)
    fired; ``sol`` times are in units of ``tscale``, the message gives t [s] and t* = t/t_c.
    """
    if sol.status == 0 and not sol.t_events[1].size:
        return None
    when = (sol.t_events[1][0] if sol.t_events[1].size else (sol.t[-1] if sol.t.size else a / tscale)) * tscale
    why = f"{what_zero} reached zero" if sol.t_events[1].size else sol.message
    return f"{label} failed at t = {when:.6g} s (t* = {when / t_c:.6g}): {why}"


def _event_pressure(Pref):
    def ev(t, y, *args):
        return y[2] - Pref
    ev.terminal = False
    ev.direction = -1
    return ev


def measured_critical_time(dense, t_end, tscale, Pref, thr=CRITICAL_OVERPRESSURE, component=2) -> float:
    """Last time [s] at which |P/P0 - 1| = thr (after it the overpressure stays below thr).

    ``dense`` is a list of ``(t_start, t_stop, OdeSolution)`` with solution times in units of
    ``tscale``; row ``component`` of the state is the pressure in units of ``Pref``.  Returns 0 if
    the overpressure never reaches thr, NaN if |P/P0 - 1| >= thr at the end.
    """
    last = None
    for a, b, sol in dense:
        if sol is None or b <= a:
            continue
        tt = np.linspace(a, b, 4001) / tscale
        g = np.abs(evaluate(sol, tt, component=component) / Pref - 1.0) - thr
        idx = np.flatnonzero(g >= 0)
        if idx.size:
            last = (tt, g, idx[-1], sol)
    if last is None:
        return 0.0
    tt, g, i, sol = last
    if i == tt.size - 1:
        return float("nan") if tt[-1] * tscale >= t_end * (1 - 1e-12) else tt[-1] * tscale
    f = lambda s: abs(sol(s)[component] / Pref - 1.0) - thr
    return float(brentq(f, tt[i], tt[i + 1], xtol=1e-14 * max(1.0, tt[i + 1]))) * tscale


def energy_budget(res: CavityResult) -> dict[str, np.ndarray]:
    """Energy terms [J/m] along a trajectory (exact invariant for ``leak='none'``, adiabatic).

    ``kinetic = pi rho_s R^2 R'^2 ln(R_m/R)``, ``internal = P A/(gamma-1)``, ``work = P0 (A - A0)``,
    ``injected = Q_E min(t, t_inj)``; ``total - injected`` is constant.
    """
    p = res.params
    A = math.pi * res.R**2
    A0 = math.pi * p.R0**2
    kin = math.pi * p.rho_s * res.R**2 * res.Rdot**2 * np.log(res.R_m / res.R)
    internal = res.P * A / (p.gamma - 1.0)
    work = p.P0 * (A - A0)
    injected = p.Q_E * np.minimum(res.t, p.t_injection)
    return {"kinetic": kin, "internal": internal, "work": work, "injected": injected,
            "total": kin + internal + work}


def gas_mass(res: CavityResult) -> np.ndarray:
    """Gas mass in the cavity per unit depth P A/(R_g T0) [kg/m] (isothermal model)."""
    return res.P * math.pi * res.R**2 / res.params.RgT0
