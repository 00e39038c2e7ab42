r"""The closed three-equation model for a centrally symmetric cavity (paper section 3.1).

State ``y = (R, dR/dt, P)``; the ring area is conserved, ``R_m = sqrt(R^2 + R_m0^2 - R0^2)``::

    (R R'' + R'^2) ln(R_m/R) + (1/2) R'^2 ((R/R_m)^2 - 1) = (P - P0)/rho_s            (3.4)
    k pi R^2 P' + 2 pi gamma P R R' = -2 pi gamma R P u_l + (gamma - 1) Q(t)         (3.7, 3.9)

with ``k = 1`` adiabatic (3.7), ``k = gamma`` isothermal (3.9), ``Q(t) = Q_E`` for ``t <= t_inj``, and
``u_l`` the closed-form leak-off (``none``, ``darcy`` 3.13, ``ergun`` 3.14/3.15) or, for
``leak = 'resolved'``, a callable ``leak_velocity(R, R_m, P)`` supplied by the caller (the FiPy ring
flow lives in a higher layer: :func:`cavitypde.drivers.solve_case` dispatches it).

The equations are those of :mod:`cavitypde.model.kernels` (:func:`~cavitypde.model.kernels.symmetric_rhs`
and its exact Jacobian), with coefficients of either formulation (:func:`coefficients`):

* ``dimensional`` (default, these govern): SI state;
* ``dimensionless`` (t* = t/t_c, R* = R/L, P* = P/P0, u* = u_l t_c/L; eq. 3.20 with the third equation
  corrected, see ``docs/model.md``).  The same kernel with the Pi numbers as coefficients; it is
  integrated separately, in other variables and with another error scaling, and serves as an
  independent check of the dimensional solve (the tests require agreement to 1e-6; the two formulas
  are one code, so the check is on the scalings and the Pi numbers, not on the kernel itself).

Both are integrated by :func:`cavitypde.model.segments.integrate` (scipy's public ODE solver objects,
LSODA by default, two segments split at t_inj, events, extrema, critical time, step budget).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from cavitypde.checks import is_real
from cavitypde.errors import CavityInputError
from cavitypde.model import kernels
from cavitypde.model.kernels import SymmetricCoefficients
from cavitypde.model.result import CavityResult
from cavitypde.model.segments import CRITICAL_OVERPRESSURE, Event, integrate
from cavitypde.params import Params

__all__ = ["solve", "coefficients", "leak_velocity", "rhs_dimensional", "output_times", "ring_outer_radius",
           "require_symmetric", "CRITICAL_OVERPRESSURE", "energy_budget", "gas_mass"]

FORMULATIONS = ("dimensional", "dimensionless")
#: Leak-off laws with a closed form (``resolved`` needs ``leak_velocity=``; ``transient`` is a coupled solve).
CLOSED_FORM_LEAKS = ("none", "darcy", "ergun")

energy_budget = CavityResult.energy_budget
gas_mass = CavityResult.gas_mass


def require_symmetric(p: Params) -> None:
    if p.R_m0 is None:
        raise CavityInputError("R_m0 is unset: the symmetric model needs R_m0 > R0 [m] (use --model equivalent for buried cases)")


def ring_outer_radius(R, R_m0: float, R0: float):
    """R_m = sqrt(R^2 + R_m0^2 - R0^2) [m]: the ring area is conserved."""
    R = np.asarray(R, dtype=float)
    return kernels.outer_radius(R, R_m0 * R_m0 - R0 * R0)


def reynolds_density(p: Params, P):
    """Density in Re* [kg/m^3]: rho_g0 (ambient) or rho_g0 |P|/P0 (local; |P| for the non-physical
    trial states P < 0 an integrator may try)."""
    return p.rho_g0 if p.re_density == "ambient" else p.rho_g0 * np.abs(P) / p.P0


def coefficients(p: Params, formulation: str = "dimensional") -> SymmetricCoefficients:
    """Coefficients of :func:`~cavitypde.model.kernels.symmetric_rhs` for ``p`` (table in
    :class:`~cavitypde.model.kernels.SymmetricCoefficients`); ``source`` is that of q = 1."""
    leak = p.leak if p.leak in CLOSED_FORM_LEAKS else "none"
    k = 1.0 if p.thermo == "adiabatic" else p.gamma
    local = 1.0 if p.re_density == "local" else 0.0
    ring2 = p.R_m0 * p.R_m0 - p.R0 * p.R0
    if formulation == "dimensional":
        mobility = p.K_KC / p.mu_g
        b0 = kernels.inertial_coefficient(p.rho_g0, p.d_p, p.mu_g, p.alpha_g)
        drive, P0, source = 1.0 / p.rho_s, p.P0, (p.gamma - 1.0) * p.Q_E
    else:
        pis = p.pis
        mobility, b0 = pis["Pi3"], kernels.BETA * pis["Pi4"]
        drive, P0, source, ring2 = pis["Pi1"], 1.0, (p.gamma - 1.0) * pis["Pi2"], ring2 / (p.L * p.L)
    return SymmetricCoefficients(drive=drive, P0=P0, ring2=ring2, mobility=0.0 if leak == "none" else mobility,
                                 b0=b0 if leak == "ergun" else 0.0, local=local, gamma=p.gamma, k=k, source=source)


def leak_velocity(p: Params, R, R_m, P):
    """Closed-form leak-off velocity u_l [m/s] of law ``p.leak`` at cavity radius R, ring radius R_m [m]
    and pressure P [Pa] (arrays or floats)."""
    if p.leak not in CLOSED_FORM_LEAKS:
        raise CavityInputError(f"leak = {p.leak!r} has no closed-form velocity: accepted {' | '.join(CLOSED_FORM_LEAKS)} "
                               "(resolved/transient are dispatched by cavitypde.drivers.solve_case)")
    R, R_m, P = (np.asarray(x, dtype=float) for x in (R, R_m, P))
    c = coefficients(p)
    return kernels.symmetric_leak(R, R_m, np.log(R_m / R), P, c)[2] * np.ones(np.broadcast(R, R_m, P).shape)


def injection_rate(p: Params, t: float) -> float:
    """Q(t) [J m^-1 s^-1]: Q_E while t <= t_inj, then 0."""
    return p.Q_E if t <= p.t_injection else 0.0


def rhs_dimensional(t, y, p: Params, Q: float, leak: Callable | None = None):
    """dy/dt of the dimensional state y = (R [m], R' [m/s], P [Pa]) with injection rate Q [W/m].

    ``leak(R, R_m, P) -> u_l`` [m/s] replaces the closed-form law when given (required for
    ``p.leak = 'resolved'``).
    """
    if leak is None and p.leak not in CLOSED_FORM_LEAKS:
        raise CavityInputError(f"leak = {p.leak!r} has no closed-form velocity: pass leak=(R, R_m, P) -> u_l")
    R, V, P = (float(v) for v in y)
    c = coefficients(p)
    u = None if leak is None else float(leak(R, kernels.outer_radius(R, c.ring2), P))
    return kernels.symmetric_rhs(R, V, P, Q / p.Q_E, c, u=u)


def output_times(t_end: float, n: int, extra=()) -> np.ndarray:
    """Output times [s]: 0, a geometric grid from 1e-4 t_end to t_end (n - 1 points, or t_end alone
    for n = 2), t_end itself, and the ``extra`` times inside (0, t_end)."""
    grid = np.geomspace(1e-4 * t_end, t_end, n - 1) if n > 2 else np.array([t_end])
    return np.unique(np.concatenate([[0.0], grid, [t_end], [e for e in extra if 0 < e < t_end]]))


def system(p: Params, formulation: str, leak: Callable | None, ring_exponent: float = 1.0,
           ring_force: str = "wall"):
    """(make_fun, make_jac, y0, atol scale, tscale, observe) of one formulation, as
    :func:`cavitypde.model.segments.integrate` takes them (make_jac None with a leak_velocity or a
    ring exponent other than 1)."""
    c = coefficients(p, formulation)
    L, tc, P0 = p.L, p.t_c, p.P0
    dimless = formulation == "dimensionless"
    if dimless:
        y0, scale, tscale = np.array([p.R0 / L, 0.0, 1.0]), np.ones(3), tc
        ul = None if leak is None else (lambda R, Rm, P: leak(R * L, Rm * L, P * P0) * tc / L)
        observe = lambda Y: (Y[0] * L, Y[2] * P0)
    else:
        y0, scale, tscale = np.array([p.R0, 0.0, P0]), np.array([L, L / tc, P0]), 1.0
        ul = leak
        observe = lambda Y: (Y[0], Y[2])
    ring2 = c.ring2
    n = float(ring_exponent)

    def make_fun(q):
        if ul is None:
            return lambda t, y: kernels.symmetric_rhs(float(y[0]), float(y[1]), float(y[2]), q, c, n=n,
                                                      force=ring_force)
        return lambda t, y: kernels.symmetric_rhs(float(y[0]), float(y[1]), float(y[2]), q, c,
                                                  u=float(ul(float(y[0]), kernels.outer_radius(float(y[0]), ring2),
                                                             float(y[2]))), n=n, force=ring_force)

    def make_jac(q):
        def jac(t, y):
            _, (J21, J22, J23, J31, J32, J33) = kernels.symmetric_rhs_jac(float(y[0]), float(y[1]), float(y[2]), q, c)
            return np.array([[0.0, 1.0, 0.0], [J21, J22, J23], [J31, J32, J33]])
        return jac

    return make_fun, (make_jac if ul is None and n == 1.0 else None), y0, scale, tscale, observe


_ZERO_GUARD = Event("nonphysical", lambda t, y: min(y[0], y[2]), failure=True,
                    describe=lambda t, y: "R or P reached zero")


def check_leak_options(p: Params, leak_velocity: Callable | None) -> None:
    """The leak-off law is closed-form, or ``resolved`` with a ``leak_velocity`` callable."""
    if p.leak == "transient":
        raise CavityInputError("leak = 'transient' is a coupled porous-flow solve: it is dispatched by "
                               "cavitypde.drivers.solve_case (or 'cavitypde run'), not by the closed model")
    if p.leak == "resolved" and leak_velocity is None:
        raise CavityInputError("leak = 'resolved' needs leak_velocity=(R, R_m, P) -> u_l: it is dispatched by "
                               "cavitypde.drivers.solve_case (or 'cavitypde run')")
    if leak_velocity is not None and p.leak != "resolved":
        raise CavityInputError(f"leak_velocity is given with leak = {p.leak!r}: accepted only with leak = 'resolved'")
    if leak_velocity is not None and not callable(leak_velocity):
        raise CavityInputError("leak_velocity must be a callable (R [m], R_m [m], P [Pa]) -> u_l [m/s]")


def solve(p: Params, *, formulation: str = "dimensional", model: str = "symmetric",
          leak_velocity: Callable | None = None, progress=None, ring_exponent: float = 1.0,
          ring_force: str = "wall") -> CavityResult:
    """Integrate the symmetric model from t = 0 to ``t_end_star * t_c``.

    Parameters
    ----------
    p : Params
        Parameters (``R_m0`` must be set; ``leak`` none | darcy | ergun, or resolved with ``leak_velocity``).
    formulation : {'dimensional', 'dimensionless'}
        Which equation set to integrate; both give the same trajectory to solver tolerance.
    leak_velocity : callable, optional
        ``(R [m], R_m [m], P [Pa]) -> u_l [m/s]``, used instead of the closed-form law; required when
        ``p.leak == 'resolved'``, refused otherwise.
    progress : cavitypde.progress.Progress, optional
        Updated with the simulated time [s] after every accepted step.
    ring_exponent : float
        A diagnostic, not part of the paper's model: the exponent n of an assumed ring velocity
        profile u(r) = R' (R/r)^n in the radius equation (:func:`cavitypde.model.kernels.radius_acceleration`;
        ``docs/model.md``, "Ring inertia"), 0 <= n <= 3.  The default 1 is eq. 3.4.  With n != 1 the
        result's ``energy_budget()`` kinetic term is still 3.4's (n = 1), and the Jacobian is by
        finite differences.
    ring_force : {'wall', 'darcy'}
        With ``ring_exponent`` != 1: the gas force on the ring, the cavity pressure on its wall
        (``wall``) or the steady Darcy pressure drop spread through it (``darcy``); no effect at n = 1.

    Returns
    -------
    CavityResult
        ``status`` 0 on success, -1 when the integrator failed (the result holds what was computed
        up to the failure and ``message`` says where and when).  ``extrema`` from the solver's steps.
    """
    require_symmetric(p)
    if formulation not in FORMULATIONS:
        raise CavityInputError(f"formulation = {formulation!r}: accepted {' | '.join(FORMULATIONS)}")
    check_leak_options(p, leak_velocity)
    if not (is_real(ring_exponent) and 0.0 <= ring_exponent <= 3.0):
        raise CavityInputError(f"ring_exponent = {ring_exponent!r}: accepted a number 0 <= n <= 3 (1: eq. 3.4)")
    if ring_force not in ("wall", "darcy"):
        raise CavityInputError(f"ring_force = {ring_force!r}: accepted wall | darcy")
    make_fun, make_jac, y0, scale, tscale, observe = system(p, formulation, leak_velocity, ring_exponent, ring_force)
    t_end = p.t_end_star * p.t_c
    t_out = output_times(t_end, p.n_out, extra=(p.t_injection,))
    tr = integrate(make_fun, y0, t_end=t_end / tscale, t_inj=p.t_injection / tscale, t_out=t_out / tscale,
                   method=p.method, rtol=p.rtol, atol=p.atol * scale, observe=observe, P_ref=p.P0, t_c=p.t_c,
                   label=f"{model} model ({formulation})", events=(_ZERO_GUARD,), make_jac=make_jac,
                   progress=progress, tscale=tscale)
    R, V, P = tr.y * (np.array([p.L, p.L / p.t_c, p.P0])[:, None] if formulation == "dimensionless" else 1.0)
    R_m = ring_outer_radius(R, p.R_m0, p.R0)
    if leak_velocity is None:
        u = leak_velocity_closed(p, R, R_m, P)
    else:
        u = np.array([float(leak_velocity(a, b, c)) for a, b, c in zip(R, R_m, P)])
    return CavityResult(t=tr.t, R=R, Rdot=V, P=P, u_l=u, R_m=R_m, params=p, model=model, status=tr.status,
                        message=tr.message, nfev=tr.nfev, njev=tr.njev, n_steps=tr.n_steps,
                        t_events=tr.t_events, t_cr_measured=tr.t_cr, extrema=tr.extrema)


leak_velocity_closed = leak_velocity
