r"""The physics of the closed model, written once: cavity equations and leak-off laws (SI or scaled).

Every function here is pure and takes floats or numpy arrays alike (the elementary functions
:func:`_sqrt`, :func:`_log1p`, :func:`_hypot` dispatch on the type, so a scalar solve stays in fast
Python floats and a batch of cases runs as array operations with the same formula).  The solvers
(:mod:`~cavitypde.model.symmetric`, :mod:`~cavitypde.model.asymmetric`, :mod:`~cavitypde.model.batch`,
the equivalent circle through the symmetric one) and their Jacobians call these and nothing else.

The same expressions serve the dimensional and the dimensionless equations: a coefficient carries
the scaling (``drive = 1/rho_s`` or ``Pi1``, ``mobility = K/mu`` or ``Pi3``, ``P0`` or 1, ...).
Notation: ``ring2 = R_m^2 - R^2 = R_m0^2 - R0^2`` (the conserved ring area per pi, or per radian x 2),
``lnr = ln(R_m/R)``.

=====================  ================================================================================
function               equation
=====================  ================================================================================
``outer_radius``       ring area conserved: ``R_m = sqrt(R^2 + ring2)``
``log_ratio``          ``ln(R_m/R) = (1/2) log1p(ring2/R^2)`` (accurate for thin rings)
``radius_acceleration`` eq. 3.4 (3.16 per direction) solved for R'' (``n``: a ring velocity profile (R/r)^n)
``ring_profile_factors`` the ring inertia factor of the profile (R/r)^n (ln(R_m/R) for n = 1)
``ring_force``         the steady Darcy pressure profile's force on the profile (R/r)^n (P - P0 for n = 1)
``pressure_rate``      eq. 3.7 (adiabatic, k = 1), 3.9 (isothermal, k = gamma), 3.19 (per direction)
``darcy_velocity``     eq. 3.13
``reynolds_star``      Re* = rho |u| d_p / (mu (1 - alpha_g))
``inertial_coefficient`` b0 = beta Re*/|u| [s/m]
``average_velocity_factor`` eq. 3.15: u_bar = c u_l, c = (2 + alpha)/(2 + 2 alpha) = (1 + R/R_m)/2
``forchheimer_root``   the root of u (1 + b|u|) = S with the sign of S (eqs. 3.14 and 3.17)
``ergun_velocity``     eqs. 3.14 + 3.15 in closed form
``ergun_317_velocity`` eq. 3.17 in closed form
``symmetric_rhs``      the three-equation symmetric system (3.4, 3.7/3.9, leak-off), and its Jacobian
=====================  ================================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cavitypde.constants import BETA

__all__ = ["outer_radius", "log_ratio", "radius_acceleration", "radius_acceleration_jac", "ring_profile_factors",
           "ring_force", "pressure_rate", "darcy_velocity",
           "reynolds_star", "inertial_coefficient", "average_velocity_factor", "forchheimer_root",
           "forchheimer_root_derivatives", "ergun_velocity", "ergun_317_velocity", "SymmetricCoefficients",
           "symmetric_leak", "symmetric_rhs", "symmetric_rhs_jac", "BETA"]


# ----------------------------------------------------------------------------- float-or-array helpers
def _sqrt(x):
    return math.sqrt(x) if isinstance(x, float) else np.sqrt(x)


def _log1p(x):
    return math.log1p(x) if isinstance(x, float) else np.log1p(x)


def _hypot(x, y):
    return math.hypot(x, y) if isinstance(y, float) else np.hypot(x, y)


# ----------------------------------------------------------------------------- geometry
def outer_radius(R, ring2):
    """Outer ring radius R_m = sqrt(R^2 + ring2) [m or L]; the ring area is conserved."""
    return _sqrt(R * R + ring2)


def log_ratio(R, ring2):
    """ln(R_m/R) = (1/2) log1p(ring2/R^2) [-] (no cancellation when the ring is thin)."""
    return 0.5 * _log1p(ring2 / (R * R))


# ----------------------------------------------------------------------------- cavity equations
def radius_acceleration(R, V, P, P0, drive, ring2, n=1.0, force="wall"):
    """R'' from eq. 3.4 (and 3.16 per direction), with R_m^2 = R^2 + ring2::

        (R R'' + R'^2) ln(R_m/R) + (1/2) R'^2 ((R/R_m)^2 - 1) = drive (P - P0)

    ``drive = 1/rho_s`` [m^3/kg] for the dimensional equation (R [m], V = R' [m/s], P [Pa]), or
    ``Pi1`` with ``P0 = 1`` for the dimensionless one (3.20).  ``1 - (R/R_m)^2 = ring2/R_m^2``.

    ``n`` (a float, default 1: the paper's) is the exponent of an assumed ring velocity profile
    ``u(r) = R' (R/r)^n``, a diagnostic of the ring's inertia (``docs/model.md``, "Ring inertia");
    n = 1 is the incompressible ring of 3.4 and evaluates exactly the expression above, whatever
    ``force``.  For n != 1 Lagrange's equation of the kinetic energy ``(1/2) I(R) R'^2``,
    ``I = 2 pi rho_s R^2 g``, ``g = ((R_m/R)^(2-2n) - 1)/(2-2n)``, with the generalised force
    ``2 pi R F`` of the gas on the ring::

        R g R'' + (1/2) R'^2 (2 n g + (R/R_m)^(2n) - 1) = drive F

    ``force = 'wall'``: F = P - P0, the pressure acting on the cavity wall only (an impermeable ring);
    ``'darcy'``: the pressure drop spread through the ring as the steady Darcy leak-off of 3.13 spreads
    it (``p^2`` linear in ``ln r``), ``F = R^(n-1) int_R^R_m (-dp/dr) r^(1-n) dr``
    (:func:`ring_force`).  Both are P - P0 at n = 1.  (n = 0, wall: a rigid shell of the ring's mass,
    ``pi rho_s ring2 R'' = 2 pi R (P - P0)``.)
    """
    VV = V * V
    if n == 1.0:
        return (drive * (P - P0) + 0.5 * VV * ring2 / (R * R + ring2)) / (R * log_ratio(R, ring2)) - VV / R
    g, w = ring_profile_factors(R, ring2, n)
    if force == "wall":
        F = P - P0
    elif force == "darcy":
        F = ring_force(R, ring2, P, P0, n)
    else:
        raise ValueError(f"force = {force!r}: accepted 'wall' | 'darcy'")
    return (drive * F + 0.5 * VV * w) / (R * g) - n * VV / R


_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)
_GL_X, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W


def ring_force(R, ring2, P, P0, n):
    """F [Pa] of the steady Darcy pressure profile on the ring velocity profile (R/r)^n::

        F = R^(n-1) int_R^R_m (-dp/dr) r^(1-n) dr,   p(r)^2 = P^2 - (P^2 - P0^2) ln(r/R)/ln(R_m/R)

    (the virtual work of the pressure gradient over the ring per 2 pi R dR; P - P0 at n = 1).
    Substituting p for r: ``F = int_P0^P exp((1-n) ln(R_m/R) (P^2 - p^2)/(P^2 - P0^2)) dp``, a smooth
    integrand, by 24-point Gauss-Legendre with ``p = P0 + (P - P0) xi`` and
    ``(P^2 - p^2)/(P^2 - P0^2) = (1 - xi)(P + p)/(P + P0)`` (no cancellation at P -> P0).  Scalars."""
    lnr = log_ratio(R, ring2)
    dP = P - P0
    p = P0 + dP * _GL_X
    expo = (1.0 - n) * lnr * (1.0 - _GL_X) * (P + p) / (P + P0)
    return float(dP * np.dot(_GL_W, np.exp(expo)))


def ring_profile_factors(R, ring2, n):
    """(g, w) of the ring velocity profile ``u(r) = R' (R/r)^n`` on R <= r <= R_m [-]:
    ``g = int_R^R_m (R/r)^(2n) r dr / R^2 = ((R_m/R)^(2-2n) - 1)/(2-2n)`` (ln(R_m/R) at n = 1), so
    the ring's kinetic energy is ``pi rho_s R^2 g R'^2``, and ``w = 1 - (R/R_m)^(2n)``.
    Evaluated with expm1 of ``ln(R_m/R)`` (:func:`log_ratio`), accurate for thin rings; n a float."""
    lnr = log_ratio(R, ring2)
    a = 2.0 - 2.0 * n
    expm1 = math.expm1 if isinstance(lnr, float) else np.expm1
    g = lnr if a == 0.0 else expm1(a * lnr) / a
    return g, -expm1(-2.0 * n * lnr)


def radius_acceleration_jac(R, V, P, P0, drive, ring2):
    """Exact partial derivatives (d/dR, d/dV, d/dP) of :func:`radius_acceleration`."""
    VV = V * V
    Rm2 = R * R + ring2
    lnr = log_ratio(R, ring2)
    D = R * lnr
    dD = lnr - ring2 / Rm2                         # dD/dR
    w = ring2 / Rm2                                # 1 - (R/R_m)^2
    N = drive * (P - P0) + 0.5 * VV * w
    dw = -2.0 * ring2 * R / (Rm2 * Rm2)
    return (0.5 * VV * dw / D - N * dD / (D * D) + VV / (R * R), V * w / D - 2.0 * V / R, drive / D)


def pressure_rate(P, area, area_flux, source, gamma, k):
    """P' from eq. 3.7 (k = 1, adiabatic), 3.9 (k = gamma, isothermal) and 3.19 (per direction)::

        k A P' + gamma P F = source,    F = dA/dt + (leak-off volume flux) = oint (R' + u_l) R dtheta

    For the symmetric cavity ``A = pi R^2`` and ``F = 2 pi R (R' + u_l)``; ``source = (gamma - 1) Q(t)``
    [W/m] (or ``(gamma - 1) Pi2 q`` in the dimensionless form, A and F in units of L^2 and L^2/t_c).
    """
    return (source - gamma * P * area_flux) / (k * area)


# ----------------------------------------------------------------------------- leak-off
def darcy_velocity(R, lnr, P, P0, mobility):
    """Darcy leak-off of eq. 3.13: ``S = mobility (P^2 - P0^2) / (2 R P ln(R_m/R))``.

    ``mobility = K/mu`` [m^2/(Pa s)] (SI: S [m/s]), or ``Pi3`` with ``P0 = 1`` (S = u* of 3.20).
    """
    return mobility * (P * P - P0 * P0) / (2.0 * R * P * lnr)


def reynolds_star(u, rho, d_p, mu, alpha_g):
    """Modified particle Reynolds number Re* = rho |u| d_p / (mu (1 - alpha_g)) [-]."""
    return rho * abs(u) * d_p / (mu * (1.0 - alpha_g))


def inertial_coefficient(rho, d_p, mu, alpha_g):
    """b0 = beta Re*/|u| = beta rho d_p/(mu (1 - alpha_g)) [s/m] (beta = 1.75/150)."""
    return BETA * reynolds_star(1.0, rho, d_p, mu, alpha_g)


def average_velocity_factor(R, R_m):
    """c of eq. 3.15 (u_bar = c u_l): (2 + alpha)/(2 + 2 alpha) = (1 + R/R_m)/2, alpha = R_m/R - 1 [-]."""
    return 0.5 * (1.0 + R / R_m)


def forchheimer_root(S, b):
    """The root u of ``u (1 + b |u|) = S`` with the sign of S (b >= 0), float or array.

    ``u = 2 S/(1 + sqrt(1 + 4 b |S|)) = S/(1/2 + hypot(1/2, sqrt(|S|) sqrt(b)))``: the second form is
    the same number, free of cancellation, and cannot overflow (``sqrt(|S|) sqrt(b)`` stays finite for
    |S|, b up to 1.8e308 and ``hypot`` does not square it), so for b|S| >> 1 it gives
    ``sign(S) sqrt(|S|/b)`` instead of 0.
    """
    return S / (0.5 + _hypot(0.5, _sqrt(abs(S)) * _sqrt(b)))


def forchheimer_root_derivatives(u, b):
    """(du/dS, du/db) of the root u of ``u + b u|u| = S``: ``1/(1 + 2b|u|)`` and ``-u|u|/(1 + 2b|u|)``."""
    den = 1.0 + 2.0 * b * abs(u)
    return 1.0 / den, -u * abs(u) / den


def ergun_velocity(S, b0, R, R_m):
    """Ergun leak-off of eqs. 3.14 + 3.15 in closed form: ``(1 + b0 c(R) |u|) u = S``.

    ``S`` is the Darcy velocity (:func:`darcy_velocity`), ``b0`` the inertial coefficient
    (:func:`inertial_coefficient` [s/m], or ``beta Pi4`` (x P* for the local density) scaled).
    """
    return forchheimer_root(S, b0 * average_velocity_factor(R, R_m))


def ergun_317_velocity(R, R_m, lnr, P, P0, mobility, b0):
    """Leak-off of eq. 3.17 (Ergun integrated along r with u(r) = u_l R/r), closed form [m/s]::

        (1/mobility) [u R ln(R_m/R) + b0 u|u| R (1 - R/R_m)] = P - P0

    i.e. ``u (1 + b|u|) = S`` with ``S = mobility (P - P0)/(R ln(R_m/R))`` and
    ``b = b0 (1 - R/R_m)/ln(R_m/R)``; ``1 - R/R_m = (R_m^2 - R^2)/(R_m (R_m + R))`` (thin rings).
    """
    S = mobility * (P - P0) / (R * lnr)
    b = b0 * ((R_m * R_m - R * R) / (R_m * (R_m + R))) / lnr
    return forchheimer_root(S, b)


# ----------------------------------------------------------------------------- the symmetric system
@dataclass(frozen=True)
class SymmetricCoefficients:
    """Coefficients of the symmetric three-equation system, scalars or arrays (one value per case).

    The same object describes the dimensional system (SI) and the dimensionless one (3.20):

    ==========  =========================================  ===========================
    field       dimensional                                dimensionless
    ==========  =========================================  ===========================
    drive       1/rho_s [m^3/kg]                           Pi1
    P0          P0 [Pa]                                    1
    ring2       R_m0^2 - R0^2 [m^2]                        (R_m0^2 - R0^2)/L^2
    mobility    K_KC/mu_g [m^2/(Pa s)] (0: no leak-off)    Pi3 (0: no leak-off)
    b0          beta rho_g0 d_p/(mu (1-alpha_g)) [s/m]     beta Pi4 (0: Darcy)
    local       1 if Re* uses rho_g0 P/P0, else 0          same
    gamma, k    gamma; k = 1 adiabatic, gamma isothermal   same
    source      (gamma - 1) Q_E [W/m] (times q in {0,1})   (gamma - 1) Pi2
    ==========  =========================================  ===========================
    """

    drive: object
    P0: object
    ring2: object
    mobility: object
    b0: object
    local: object
    gamma: object
    k: object
    source: object


def symmetric_leak(R, Rm, lnr, P, c: SymmetricCoefficients):
    """(S, b, u): Darcy velocity, inertial factor and Ergun leak-off (3.13-3.15) of the symmetric system
    (u = S when b0 = 0, u = 0 when the mobility is 0)."""
    S = darcy_velocity(R, lnr, P, c.P0, c.mobility)
    b = c.b0 * average_velocity_factor(R, Rm) * _density_factor(P, c)
    return S, b, forchheimer_root(S, b)


def _density_factor(P, c: SymmetricCoefficients):
    """rho/rho_g0 in Re*: 1 (ambient) or |P|/P0 (local; |P| keeps b >= 0 at the non-physical P < 0 an
    integrator may try within a step)."""
    return 1.0 + c.local * (abs(P) / c.P0 - 1.0)


def symmetric_rhs(R, V, P, q, c: SymmetricCoefficients, u=None, n=1.0, force="wall"):
    """(R', V', P') of the symmetric system; ``q`` = Q(t)/Q_E (1 or 0).

    ``u`` replaces the closed-form leak-off (a resolved ring flow, already in the units of R/t);
    ``n``, ``force``: the ring velocity-profile exponent and the gas force of :func:`radius_acceleration`
    (default 1, the paper's; ``force`` matters only for n != 1).
    """
    Rm = outer_radius(R, c.ring2)
    if u is None:
        u = symmetric_leak(R, Rm, log_ratio(R, c.ring2), P, c)[2]
    acc = radius_acceleration(R, V, P, c.P0, c.drive, c.ring2, n, force)
    dP = pressure_rate(P, math.pi * R * R, 2.0 * math.pi * R * (V + u), q * c.source, c.gamma, c.k)
    return V, acc, dP


def symmetric_rhs_jac(R, V, P, q, c: SymmetricCoefficients):
    """(R', V', P') and the Jacobian rows 2, 3: (J21, J22, J23, J31, J32, J33); row 1 is (0, 1, 0).

    Exact derivatives of :func:`symmetric_rhs` (closed-form leak-off), float or array.
    """
    ring2 = c.ring2
    R2 = R * R
    Rm2 = R2 + ring2
    Rm = _sqrt(Rm2)
    lnr = log_ratio(R, ring2)
    D = R * lnr
    S, b, u = symmetric_leak(R, Rm, lnr, P, c)
    S_R = -S * (lnr - ring2 / Rm2) / D             # D = R ln(R_m/R), dD/dR = ln(R_m/R) - ring2/R_m^2
    S_P = c.mobility * (1.0 + c.P0 * c.P0 / (P * P)) / (2.0 * D)
    b_R = c.b0 * _density_factor(P, c) * 0.5 * ring2 / (Rm2 * Rm)   # d/dR of (1 + R/R_m)/2 = ring2/(2 R_m^3)
    b_P = c.b0 * average_velocity_factor(R, Rm) * c.local / c.P0     # (P > 0)
    u_S, u_b = forchheimer_root_derivatives(u, b)
    u_R = u_S * S_R + u_b * b_R
    u_P = u_S * S_P + u_b * b_P
    acc = radius_acceleration(R, V, P, c.P0, c.drive, ring2)
    J21, J22, J23 = radius_acceleration_jac(R, V, P, c.P0, c.drive, ring2)
    W = V + u
    dP = pressure_rate(P, math.pi * R2, 2.0 * math.pi * R * W, q * c.source, c.gamma, c.k)
    g2k = 2.0 * c.gamma / c.k
    J31 = -2.0 * dP / R - g2k * P * (W / R + u_R) / R   # dP = s/(k pi R^2) - (2 g/k) P W/R
    J32 = -g2k * P / R
    J33 = -g2k * (W + P * u_P) / R
    return (V, acc, dP), (J21, J22, J23, J31, J32, J33)
