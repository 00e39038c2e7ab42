r"""Gas leak-off velocity through the granular ring (paper section 3.1-3.2).

All functions are pure, vectorised over numpy arrays, and SI.  Notation::

    S      = K_KC (P^2 - P0^2) / (2 mu R P ln(R_m/R))          Darcy leak-off, eq. 3.13 [m/s]
    b      = beta rho d_p c / (mu (1 - alpha_g)),  c = (2+alpha)/(2+2 alpha)        [s/m]
    eq. 3.14 + 3.15:   (1 + b |u|) u = S   =>   u = 2 S / (1 + sqrt(1 + 4 b |S|))
    eq. 3.17:  (mu/K) [u R ln(R_m/R) + b0 u|u| R (1 - R/R_m)] = P - P0,  b0 = beta rho d_p/(mu (1-alpha_g))

with ``alpha = R_m/R - 1`` and ``beta = 1.75/150``.  Eq. 3.14 is quadratic in u once Re* is written out;
the closed form above is the root with the sign of S (:func:`cavitypde.model.kernels.forchheimer_root`,
evaluated without cancellation or overflow).  This module is the (R, R_m)-signature face of the
kernels in :mod:`cavitypde.model.kernels`, where each law is written once.  The
paper's fixed-point iteration is kept as :func:`ergun_314_fixed_point` (a reference for tests).

Eq. 3.17 integrates Ergun's law along r with u'(r) = u_l R/r (incompressible, mass-conserving); it is
also quadratic in u_l: ``a u|u| + c u = D`` with ``a = b0 R (1 - R/R_m)``, ``c = R ln(R_m/R)``,
``D = K (P - P0)/mu``, i.e. ``u (1 + (a/c)|u|) = D/c``: the same root.
"""

from __future__ import annotations

import numpy as np

from cavitypde.model import kernels
from cavitypde.model.kernels import average_velocity_factor, inertial_coefficient, reynolds_star

__all__ = ["darcy_313", "inertial_coefficient", "average_velocity_factor", "solve_quadratic_velocity",
           "ergun_314", "ergun_314_fixed_point", "ergun_317", "reynolds_star"]

#: The root u of (1 + b|u|) u = S with the sign of S (:func:`cavitypde.model.kernels.forchheimer_root`).
solve_quadratic_velocity = kernels.forchheimer_root


def _lnr(R, R_m):
    R = np.asarray(R, dtype=float)
    return R, np.log(np.asarray(R_m, dtype=float) / R)


def darcy_313(R, R_m, P, P0, K, mu):
    """Darcy leak-off velocity of eq. 3.13 [m/s].

    Parameters
    ----------
    R, R_m : array_like
        Cavity radius and outer ring radius [m], ``R_m > R``.
    P, P0 : array_like
        Cavity and ambient pressure [Pa].
    K : array_like
        Permeability [m^2].
    mu : float
        Gas viscosity [Pa s].
    """
    R, lnr = _lnr(R, R_m)
    return kernels.darcy_velocity(R, lnr, P, P0, K / mu)


def ergun_314(R, R_m, P, P0, K, mu, rho, d_p, alpha_g):
    """Ergun leak-off of eq. 3.14 with the average velocity of 3.15, in closed form [m/s].

    ``rho`` is the density used in Re* [kg/m^3] (ambient rho_g0, or the local cavity density).
    """
    S = darcy_313(R, R_m, P, P0, K, mu)
    return kernels.ergun_velocity(S, inertial_coefficient(rho, d_p, mu, alpha_g), np.asarray(R, dtype=float), R_m)


def ergun_314_fixed_point(R, R_m, P, P0, K, mu, rho, d_p, alpha_g, *, tol=1e-13, maxiter=1_000_000):
    """The paper's fixed-point iteration for eq. 3.14: u <- S / (1 + beta Re*(u_bar)) (reference).

    The map contracts with factor -b|u|/(1 + b|u|): it converges, alternating, so the error is about
    half the last step, but slowly at large Re* (about (1 + b|u|) ln(1/tol) sweeps).  It stops when the
    relative step is below ``tol``; round-off keeps steps at a few ulp sqrt(1 + b|u|), so ``tol`` must
    stay well above 1e-15.  Returns ``(u, iterations)``; raises ``RuntimeError`` after ``maxiter``.
    """
    S = np.asarray(darcy_313(R, R_m, P, P0, K, mu), dtype=float)
    b = inertial_coefficient(rho, d_p, mu, alpha_g) * average_velocity_factor(np.asarray(R, dtype=float), R_m)
    b = np.broadcast_to(b, S.shape)
    u = S.copy()
    active = np.ones(S.shape, dtype=bool)
    it = 0
    while active.any():
        it += 1
        if it > maxiter:
            raise RuntimeError("fixed-point iteration of eq. 3.14 did not converge")
        ua = u[active]
        new = S[active] / (1.0 + b[active] * np.abs(ua))
        done = np.abs(new - ua) <= tol * np.maximum(np.abs(new), 1e-300)
        u[active] = new
        idx = np.flatnonzero(active)
        active[idx[done]] = False
    return u, it


def ergun_317(R, R_m, P, P0, K, mu, rho, d_p, alpha_g):
    """Leak-off of eq. 3.17 (Ergun integrated along r with u'(r) = u_l R/r), closed form [m/s]."""
    R, lnr = _lnr(R, R_m)
    return kernels.ergun_317_velocity(R, np.asarray(R_m, dtype=float), lnr, np.asarray(P, dtype=float), P0, K / mu,
                                      inertial_coefficient(rho, d_p, mu, alpha_g))
