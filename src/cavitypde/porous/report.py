"""The physics of ``cavitypde leakoff``: one resolved ring against eqs 3.13, 3.14 and 3.17.

Returned keys carry their unit and never reuse a paper symbol for another quantity: ``R_cavity_m`` is
the cavity radius R, ``R_outer_m`` the outer ring radius R_m, ``P_cavity_Pa`` the cavity pressure P.
"""

from __future__ import annotations

import math

from cavitypde.checks import choice
from cavitypde.constants import PAPER
from cavitypde.errors import CavityInputError
from cavitypde.params import RE_DENSITY_OPTIONS as RE_DENSITIES


def _ratio(a, b):
    """a/b, or None when the resolved leak-off is exactly zero (P = P0: every law gives 0)."""
    return None if b == 0 else a / b


def leakoff_report(R, R_m, P, d_p, *, law="ergun-local", re_density="ambient", cells=200, grading="cos",
                   alpha_g=PAPER.alpha_g, mu=PAPER.mu_g, P0=PAPER.P0, rho_g0=PAPER.rho_g0, solver=None):
    """Resolve one ring (FiPy) and compare with eqs 3.13, 3.14, 3.17.  Returns ``(report dict, RingSolution)``.

    The ring solution's ``status``/``message`` tell whether the Picard sweeps converged; the report copies
    them.  At P = P0 every leak-off is 0 and the ratios are ``None``.
    """
    from cavitypde.model import leakoff
    from cavitypde.porous import exact, radial

    choice("re_density", re_density, RE_DENSITIES, what="is unknown")
    med = exact.Medium(d_p=d_p, alpha_g=alpha_g, mu=mu, P0=P0, rho_g0=rho_g0)
    exact.check_ring(R, R_m, P, law)
    sol = radial.solve_steady(R, R_m, P, med, law, cells=cells, grading=grading, solver=solver)
    rho = rho_g0 if re_density == "ambient" else P / med.RgT
    args = (R, R_m, P, P0, med.K, mu)
    u314 = float(leakoff.ergun_314(*args, rho, d_p, alpha_g))
    u317 = float(leakoff.ergun_317(*args, rho, d_p, alpha_g))
    ud = float(leakoff.darcy_313(*args))
    u_ex = float(exact.steady_velocity(R, R_m, P, med, law))
    for name, v in (("u_eq314", u314), ("u_eq317", u317), ("u_darcy", ud), ("u_exact", u_ex), ("u_resolved", sol.u_l)):
        if not math.isfinite(v):
            raise CavityInputError(f"the inputs overflow the leak-off ({name} = {v}); accepted physical values "
                                   f"(d_p = {d_p:g} m, P = {P:g} Pa, R = {R:g} m)")
    rep = {
        "inputs": {"R_cavity_m": R, "R_outer_m": R_m, "P_cavity_Pa": P, "d_p_m": d_p, "law": law,
                   "re_density": re_density, "alpha_g": alpha_g, "mu_Pa_s": mu, "P0_Pa": P0,
                   "rho_g0_kg_m3": rho_g0, "K_KC_m2": med.K},
        "status": sol.status,
        "message": sol.message,
        "u_resolved_m_s": sol.u_l,
        "u_exact_m_s": u_ex,
        "u_eq314_m_s": u314,
        "u_eq317_m_s": u317,
        "u_darcy_m_s": ud,
        "ratio_eq314_to_resolved": _ratio(u314, sol.u_l),
        "ratio_eq317_to_resolved": _ratio(u317, sol.u_l),
        "ratio_darcy_to_resolved": _ratio(ud, sol.u_l),
        "resolved_vs_exact_rel_error": 0.0 if u_ex == 0 and sol.u_l == 0 else _ratio(sol.u_l - u_ex, u_ex),
        "Re_star_cavity_ambient": float(leakoff.reynolds_star(sol.u_l, rho_g0, d_p, mu, alpha_g)),
        "Re_star_cavity_local": float(leakoff.reynolds_star(sol.u_l, P / med.RgT, d_p, mu, alpha_g)),
        "mass_flux_kg_m_s": sol.m,
        "cells": sol.cells,
        "grading": grading,
        "sweeps": sol.sweeps,
        "final_residual": sol.change,
        "flux_imbalance": sol.imbalance,
    }
    return rep, sol
