r"""The closed model coupled to a transient FiPy ring solve (``leak = "transient"``).

Cavity (the lead's equations, :mod:`cavitypde.model.symmetric`)::

    (R R'' + R'^2) ln(R_m/R) + (1/2) R'^2 ((R/R_m)^2 - 1) = (P - P0)/rho_s           (3.4)
    k pi R^2 P' + 2 pi gamma P R R' = -2 pi gamma R P u_l + (gamma - 1) Q(t)        (3.7 / 3.9)

with ``R P u_l = m R_g T0``, m the gas mass flux per radian leaving the cavity.  The ring's gas is
resolved instead of quasi-steady (the paper's "buffer", section 4.1).  The ring moves: the solid is
incompressible, r u_s = R R', so ``s = r^2 - R(t)^2`` is a material (Lagrangian) coordinate of the
grains, s in [0, S], S = R_m0^2 - R0^2 fixed.  Gas storage, mass and Ergun's law for the gas flux
*relative to the grains* (superficial u; rho = P/(R_g T0); alpha_g constant) become, at fixed s::

    (alpha_g/(R_g T0)) dP/dt = d/ds ( Gamma_s dP/ds ),   Gamma_s = 4 r^2 rho k(G),   G = -dP/dr = -2 r dP/ds
    m = r rho u = -(Gamma_s/2) dP/ds,   r = sqrt(s + R(t)^2),   P(s=0) = P_c(t),   P(S) = P0

with k(G) the inverted Forchheimer law of :mod:`cavitypde.porous.radial` and the inertial density chosen
by ``params.re_density`` (ambient -> ergun-ambient, local -> ergun-local), like ``leak = "resolved"``.

Numerics.  The mesh-agnostic :class:`cavitypde.porous.problem.GasFlowProblem` on a FiPy ``Grid1D`` in s
with the mapped-coordinate face arrays grad_scale = 2 r_f and coeff_scale = 4 r_f^2 (faces at Chebyshev points of ln r of the initial ring, refined at
both faces), implicit Euler with Picard sweeps (equation built once, FaceVariable coefficient updated
in place).  One coupled step t_n -> t_n + dt solves for the end-of-step cavity pressure P_c^{n+1} by a
secant iteration on ``P_ode(P_c) - P_c``: the ring step with boundary value P_c gives m^{n+1}, the
cavity ODE is integrated over the step (``solve_ivp``, the case's method and rtol) with m = m^{n+1}
held constant -- the same flux the implicit ring step used, so the gas mass of cavity + ring + outflow
is conserved to the solver tolerances (exactly so in the isothermal model, where the cavity gas mass is
P pi R^2/(R_g T0)).  The step is first-order in time; dt adapts to keep the relative change of P and R per
step below ``change`` (default 2%; a step changing them by more than 3x that is redone smaller), and a
step boundary falls on t_inj.
"""

from __future__ import annotations

import math

import numpy as np

from cavitypde.errors import SolverFailure
from cavitypde.params import CRITICAL_OVERPRESSURE
from cavitypde.porous.exact import medium_from_params
from cavitypde.porous.problem import GasFlowProblem, StepBudget, import_fipy
from cavitypde.porous.radial import RingSolution
from cavitypde.porous.resolved import resolved_law


class MovingRing:
    """The gas in the moving ring on its Lagrangian coordinate s = r^2 - R^2 (FiPy, built once).

    Parameters
    ----------
    S : float
        R_m^2 - R^2 [m^2] (conserved).
    R0 : float
        Cavity radius [m] at which the s-mesh is laid out (Chebyshev points of ln r, both faces refined).
    med : Medium
        Gas and packing constants.
    law : str
        Momentum law.
    cells : int
        Cells.
    P_init : float or ndarray
        Initial pressure [Pa].
    """

    def __init__(self, S, R0, med, law, cells, P_init, solver=None):
        fipy = import_fipy()
        self.med, self.law, self.S = med, law, S
        lam = math.sqrt(R0 * R0 + S) / R0
        r = R0 * lam ** (0.5 * (1.0 - np.cos(np.pi * np.arange(cells + 1) / cells)))
        sf = r * r - R0 * R0
        sf[0], sf[-1] = 0.0, S
        self.sf = sf
        self.sc = 0.5 * (sf[:-1] + sf[1:])
        self.ds = np.diff(sf)
        self.mesh = fipy.Grid1D(dx=self.ds)
        P0_c = float(np.atleast_1d(P_init)[0])
        self.problem = GasFlowProblem(self.mesh, med, law, {"cavity": (self.mesh.facesLeft, P0_c),
                                                            "outer": (self.mesh.facesRight, med.P0)},
                                      P_init, transient=True, solver=solver)
        self.var = self.problem.var
        self.nx = np.asarray(self.mesh.faceNormals, float)[0]
        self._set_radius(R0)

    def _set_radius(self, R):
        """Face radii r_f = sqrt(s_f + R^2) and the mapped-coordinate factors of the face law."""
        self.R = R
        r_f = np.sqrt(self.sf + R * R)
        self.r_f = r_f
        self.problem.grad_scale = 2.0 * r_f
        self.problem.coeff_scale = 4.0 * r_f * r_f

    def fluxes(self, R, gamma=None):
        """Face fluxes per radian m_f = -(Gamma_s/2) dP/ds [kg m^-1 s^-1] at cavity radius R, face P, r, rho."""
        self._set_radius(R)
        P_f, grad, rho_f, gam = self.problem.face_state()
        F = self.problem.face_flux(gam if gamma is None else gamma)
        return 0.5 * F * self.nx, P_f, self.r_f, rho_f

    def mass(self) -> float:
        """Gas mass in the ring per unit depth 2 pi sum alpha_g rho ds/2 [kg/m]."""
        return float(2.0 * math.pi * np.sum(self.med.alpha_g * self.var.value / self.med.RgT * 0.5 * self.ds))

    def step(self, P_c, R, dt, tol=1e-8, max_sweeps=60, warm=None):
        """One implicit-Euler step from the stored old state with cavity pressure P_c and radius R.

        Picard sweeps start from ``warm`` (e.g. the previous secant trial) or the old state.  Returns
        ``(m_cavity, m_outer, sweeps)``; the ring keeps the new state until the next call.  Raises
        :class:`SolverFailure` (caught by the coupled loop, which then reports status -1).
        """
        self.problem.set_value("cavity", P_c)
        self._set_radius(R)
        x0 = (self.var.old.value if warm is None else warm)
        rep = self.problem.picard(tol, max_sweeps, dt=dt, x0=x0)
        if not rep.success:
            raise SolverFailure(f"transient ring: {rep.message}", where="coupled.step")
        self._gam = rep.gamma
        m_f = self.fluxes(R, rep.gamma)[0]
        return float(m_f[0]), float(m_f[-1]), rep.sweeps

    def accept(self, R):
        self._set_radius(R)
        self.problem.update_old()

    def snapshot(self, t, R) -> RingSolution:
        """The ring at time t as a :class:`RingSolution` in r (for VTK)."""
        m_f, P_f, r_f, rho_f = self.fluxes(R, getattr(self, "_gam", None))
        r_c = np.sqrt(self.sc + R * R)
        m0 = float(m_f[0])
        P_c = float(self.problem.values["cavity"].value)
        return RingSolution(law=self.law, R=R, R_m=float(r_f[-1]), P_c=P_c, medium=self.med,
                            r=r_c, P=self.var.value.copy(), r_faces=r_f, P_faces=P_f, u_faces=m_f / (r_f * rho_f),
                            rho_faces=rho_f, flux=m_f, m=m0, u_l=m0 * self.med.RgT / (R * P_c),
                            sweeps=0, change=0.0, imbalance=float("nan"), t=t)


def _cavity_rhs(p, Q, m, k):
    from cavitypde.model.symmetric import rhs_dimensional

    p_none = p.replace(leak="none")
    RgT, g = p.RgT0, p.gamma

    def f(t, y):
        V, acc, dP = rhs_dimensional(t, y, p_none, Q)
        return (V, acc, dP - 2.0 * g * m * RgT / (k * y[0] * y[0]))
    return f


def _ode_step(p, y, t, dt, Q, m, k):
    from scipy.integrate import solve_ivp

    sol = solve_ivp(_cavity_rhs(p, Q, m, k), (t, t + dt), y, method="LSODA" if p.method == "LSODA" else p.method,
                    rtol=min(p.rtol, 1e-8), atol=np.array([p.L, p.L / p.t_c, p.P0]) * p.atol)
    if sol.status != 0 or sol.y[0, -1] <= 0 or sol.y[2, -1] <= 0:
        raise SolverFailure(f"transient coupling: cavity ODE failed at t = {t:.6g} s: {sol.message}",
                            where="coupled.ode", t=t)
    return sol.y[:, -1], sol.nfev


#: Ring snapshots kept by default (geometric in t) for the ParaView series of ``run --set leak=transient``.
N_SNAPSHOTS = 20


def solve_transient(params, *, cells: int = 48, change: float = 0.02, dt0_star: float = 1e-6,
                    n_snapshots: int = N_SNAPSHOTS, secant_tol: float = 1e-7, max_steps: int = 200_000,
                    progress=None):
    """Integrate the symmetric closed model with the transient FiPy ring (``leak = "transient"``).

    Parameters
    ----------
    params : Params
        A symmetric case (R_m0 set); ``re_density`` picks the ring's momentum law.
    cells : int
        Ring cells.
    change : float
        Target relative change of P and R per step [-].
    dt0_star : float
        First step in units of t_c.
    n_snapshots : int
        Ring fields kept at this many times (geometric in t, default 20) in ``extra["ring_snapshots"]``
        (a list of :class:`~cavitypde.porous.radial.RingSolution` with their time ``t`` [s]; write them
        with :func:`cavitypde.io.vtk_porous.write_ring_series`).
    secant_tol : float
        Relative tolerance on the end-of-step cavity pressure.
    progress : cavitypde.progress.Progress, optional
        Updated with the simulated time [s] after every accepted step.

    Returns
    -------
    CavityResult
        ``model = "transient"``, on the output times of the ODE model; ``extra`` holds the step
        history (``steps``: t, R, P, m_cavity, m_outer, ring_mass, cavity and injected gas), sweeps,
        and the snapshots.
    """
    from cavitypde.model.result import CavityResult
    from cavitypde.model.symmetric import require_symmetric, output_times, ring_outer_radius

    require_symmetric(params)
    p = params
    med = medium_from_params(p)
    law = resolved_law(p)
    k = 1.0 if p.thermo == "adiabatic" else p.gamma
    S = p.R_m0**2 - p.R0**2
    ring = MovingRing(S, p.R0, med, law, cells, med.P0)
    t_end, t_inj, tc = p.t_end_star * p.t_c, p.t_injection, p.t_c
    y = np.array([p.R0, 0.0, p.P0])
    t, dt, m = 0.0, dt0_star * tc, 0.0
    hist = {k_: [] for k_ in ("t", "R", "V", "P", "m", "m_outer", "ring_mass", "sweeps")}

    def record(t_, y_, m_, mo_, sw):
        for key, v in zip(hist, (t_, y_[0], y_[1], y_[2], m_, mo_, ring.mass(), sw)):
            hist[key].append(v)

    record(t, y, 0.0, 0.0, 0)
    snap_times = list(np.geomspace(1e-3 * t_end, t_end, n_snapshots)) if n_snapshots else []
    snaps, nfev, total_sweeps = [], 0, 0
    dPdt = 0.0
    budget = StepBudget(t_end, max_steps, "transient model", message="success")
    while budget.running(t):
        dt = min(dt, t_end - t)
        if t < t_inj < t + dt:
            dt = t_inj - t
        Q = p.Q_E if t + 0.5 * dt <= t_inj else 0.0
        try:
            P_pred = y[2] + dPdt * dt
            y_new, m_new, mo, sw, fe = _coupled_step(p, ring, y, t, dt, Q, m, k, secant_tol, P_pred)
        except SolverFailure as exc:
            budget.fail(f"transient model failed at t = {t:.6g} s (t* = {t / tc:.6g}): {exc}")
            break
        nfev += fe
        total_sweeps += sw
        rel = max(abs(y_new[2] - y[2]) / y[2], abs(y_new[0] - y[0]) / y[0])
        if rel > 3 * change and dt > 1e-12 * tc:  # too big a step: retry smaller (ring state is reset)
            dt *= 0.3
            continue
        ring.accept(y_new[0])
        dPdt = (y_new[2] - y[2]) / dt
        t += dt
        y, m = y_new, m_new
        record(t, y, m, mo, sw)
        while snap_times and t >= snap_times[0] * (1 - 1e-12):
            snap_times.pop(0)
            snaps.append(ring.snapshot(t, y[0]))
        if progress is not None:
            progress.update(t)
        dt *= min(2.0, max(0.3, change / max(rel, 1e-12)))
    status, message = budget.status, budget.message
    H = {k_: np.array(v) for k_, v in hist.items()}
    t_out = output_times(H["t"][-1] if status else t_end, p.n_out, extra=(t_inj,))
    t_out = t_out[t_out <= H["t"][-1]]
    R = np.interp(t_out, H["t"], H["R"])
    V = np.interp(t_out, H["t"], H["V"])
    P = np.interp(t_out, H["t"], H["P"])
    mm = np.interp(t_out, H["t"], H["m"])
    u = mm * p.RgT0 / (R * P)
    H["cavity_gas"] = H["P"] * math.pi * H["R"] ** 2 / p.RgT0
    H["injected_gas"] = p.Q_E * np.minimum(H["t"], t_inj) / p.h_I
    H["outflow_gas"] = np.concatenate([[0.0], np.cumsum(2 * math.pi * H["m_outer"][1:] * np.diff(H["t"]))])
    res = CavityResult(t=t_out, R=R, Rdot=V, P=P, u_l=u, R_m=ring_outer_radius(R, p.R_m0, p.R0), params=p,
                       model="transient", status=status, message=message, nfev=nfev,
                       t_events={"P_below_P0": _crossings(H["t"], H["P"], p.P0)},
                       extra={"steps": H, "n_steps": int(H["t"].size - 1), "sweeps": total_sweeps, "cells": cells,
                              "law": law, "ring_snapshots": snaps,
                              "csv": {"transient_steps.csv": {
                                  "t_s": H["t"], "R_cavity_m": H["R"], "P_cavity_Pa": H["P"],
                                  "m_cavity_kg_m_s": H["m"],
                                  "m_outer_kg_m_s": H["m_outer"], "ring_gas_kg_m": H["ring_mass"]}}})
    res.t_cr_measured = _critical_time(H["t"], H["P"], p.P0, t_end)
    return res


def _critical_time(t, P, P0, t_end, thr=CRITICAL_OVERPRESSURE):
    """Last time [s] with |P/P0 - 1| = thr, linear between steps (NaN if still above at the end, 0 if never)."""
    g = np.abs(P / P0 - 1.0) - thr
    idx = np.flatnonzero(g >= 0)
    if idx.size == 0:
        return 0.0
    i = idx[-1]
    if i == t.size - 1:
        return float("nan") if t[-1] >= t_end * (1 - 1e-12) else float(t[-1])
    return float(t[i] + (t[i + 1] - t[i]) * g[i] / (g[i] - g[i + 1]))


def _crossings(t, P, P0):
    g = P - P0
    i = np.flatnonzero((g[:-1] > 0) & (g[1:] <= 0))
    return t[i] + (t[i + 1] - t[i]) * g[i] / (g[i] - g[i + 1])


def _coupled_step(p, ring, y, t, dt, Q, m_old, k, tol, P_pred=None):
    """Secant iteration on the end-of-step cavity pressure.  Returns (y_new, m, m_outer, sweeps, nfev)."""
    sweeps, nfev = 0, 0
    warm = [None]

    def G(Pc, R_end):
        nonlocal sweeps, nfev
        mc, mo, sw = ring.step(Pc, R_end, dt, warm=warm[0])
        warm[0] = ring.var.value.copy()
        sweeps += sw
        y_new, fe = _ode_step(p, y, t, dt, Q, mc, k)
        nfev += fe
        return y_new[2] - Pc, y_new, mc, mo

    x0 = y[2] if P_pred is None or not P_pred > 0 else P_pred
    f0, y0, mc0, mo0 = G(x0, y[0] + y[1] * dt)
    if abs(f0) <= tol * x0:
        return y0, mc0, mo0, sweeps, nfev
    x1 = y0[2]
    f1, y1, mc1, mo1 = G(x1, y0[0])
    for _ in range(30):
        if abs(f1) <= tol * x1:
            return y1, mc1, mo1, sweeps, nfev
        if f1 == f0:
            break
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        if not x2 > 0:
            x2 = 0.5 * x1
        x0, f0 = x1, f1
        x1 = x2
        f1, y1, mc1, mo1 = G(x1, y1[0])
    raise SolverFailure(f"transient coupling: the cavity pressure did not converge at t = {t:.6g} s",
                        where="coupled.secant", t=t)
