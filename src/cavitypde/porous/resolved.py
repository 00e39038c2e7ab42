r"""Resolved quasi-steady leak-off for the closed model (``leak = "resolved"``).

At every right-hand-side evaluation the ODE needs u_l(R, R_m, P).  Instead of eq. 3.14 this module
returns the leak-off of the *exact steady* solution of the resolved ring problem (isothermal gas,
Ergun/Forchheimer momentum, P(R) = P, P(R_m) = P0; see :mod:`cavitypde.porous.exact`), with the inertial
density chosen by ``params.re_density``:

* ``ambient`` -> ``ergun-ambient`` (rho_g0 in the inertial term, as Pi4 and eq. 3.14 are built): the
  same momentum law as eq. 3.14, so the ODE then differs from the eq. 3.14 model only by the
  average-permeability approximation;
* ``local``   -> ``ergun-local`` (the local gas density: the physical Ergun law), closed form::

      (P^2 - P0^2)/2 = R_g T0 [ (mu/K) m ln(R_m/R) + c_F m|m| (1/R - 1/R_m) ],   u_l = m R_g T0/(R P)

The ergun-ambient flux comes from the spectral Newton solver :func:`cavitypde.porous.exact.ergun_ambient_fast`
(~0.3 ms a call, ~1e-11 from the solve_ivp/brentq reference); both are verified against FiPy at
second order in ``tests/porous/test_radial.py`` and ``tests/porous/test_resolved.py``.
"""

from __future__ import annotations

import numpy as np

from cavitypde.porous import exact

#: Momentum law of the resolved leak-off for each ``re_density`` option.
LAW_FOR_DENSITY = {"ambient": "ergun-ambient", "local": "ergun-local"}


def resolved_law(params) -> str:
    """The resolved momentum law that ``params.re_density`` selects."""
    return LAW_FOR_DENSITY[params.re_density]


def resolved_leakoff(params, R, R_m, P):
    """Leak-off velocity u_l [m/s] of the exact steady resolved ring flow.

    Parameters
    ----------
    params : Params
        Supplies d_p, alpha_g, mu_g, P0, rho_g0 and ``re_density`` (ambient -> ergun-ambient,
        local -> ergun-local).
    R, R_m : float or ndarray
        Cavity and outer radius [m], R_m > R > 0.
    P : float or ndarray
        Cavity pressure [Pa] > 0.

    Returns
    -------
    float or ndarray
        u_l, positive outward; a float for scalar inputs.
    """
    med = exact.medium_from_params(params)
    law = resolved_law(params)
    scalar = np.ndim(R) == 0 and np.ndim(R_m) == 0 and np.ndim(P) == 0
    m = exact.steady_flux(R, R_m, P, med, law)
    u = exact.flux_to_velocity(m, R, P, med)
    return float(u) if scalar else u
