r"""Verification problems of the closed model: invariants and agreement with independent answers.

Each function runs one short problem (about a second or less) and returns a :class:`Check`
(``name, metric, value, tolerance, passed``) that ``cavitypde verify`` lists.  The tolerances come
from the numerics: each problem runs at a stated ``rtol``, and the tolerance is a small multiple of
what that rtol allows (the factor is given with each problem), so a check fails on a broken equation,
not on round-off.

=============================  ==========================================================================
problem                        what is compared
=============================  ==========================================================================
``energy_symmetric``           leak 'none', adiabatic: ``kinetic + internal + work - injected`` is constant
                               (exact consequence of 3.4 and 3.7), S4 to t* = 1.5 (past t_inj)
``energy_per_direction``       the same invariant of the per-direction model (3.16, 3.19), N1, N = 16
``mass_isothermal``            leak 'none', isothermal: gas mass ``P A/(R_g T0) = m0 + Q_E min(t, t_inj)/h_I``
``formulations``               dimensional vs dimensionless integration of S7 (different variables and
                               error scaling; the Pi numbers and the scalings of eq. 3.20)
``batch_vs_lsoda``             the vectorised Rosenbrock batch vs the LSODA solve of S1-S7 at t* = 1
``per_direction_reduction``    per-direction model with a constant outer radius and eq. 3.14 per
                               direction vs the symmetric model (N1, N = 16)
``scaling_law``                S1 at late time against R* = C_R t*^(1/2) (section 4.1)
=============================  ==========================================================================
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from cavitypde.params import Params
from cavitypde.result import Check

__all__ = ["Check", "PROBLEMS", "run_all", "energy_symmetric", "energy_per_direction", "mass_isothermal",
           "formulations", "batch_vs_lsoda", "per_direction_reduction", "scaling_law"]


def _check(name, metric, value, tolerance, detail) -> Check:
    value = float(value)
    return Check(name=f"model.{name}", metric=metric, value=value, tolerance=float(tolerance),
                 passed=bool(math.isfinite(value) and value <= tolerance), detail=detail)


def _case(cid: str, **kw) -> Params:
    from cavitypde.cases import load_case

    return load_case(cid, **kw).params


def _energy(name: str, res, detail: str) -> Check:
    """The energy invariant of a leak-free adiabatic run: drift of total - injected relative to E_T."""
    e = res.energy_budget()
    drift = e["total"] - e["injected"]
    value = np.max(np.abs(drift - drift[0])) / res.params.E_T if res.success else math.inf
    return _check(name, "relative energy drift |dE|/E_T", value, 100 * res.params.rtol, detail)


def energy_symmetric(rtol: float = 1e-10) -> Check:
    """Energy invariant of the symmetric model (leak 'none', adiabatic), S4 to t* = 1.5.

    Tolerance 100 rtol on the drift relative to E_T (error of a few hundred steps, each within rtol).
    """
    from cavitypde.model import symmetric

    p = _case("S4", leak="none", t_end_star=1.5, rtol=rtol, atol=1e-14, n_out=200)
    return _energy("energy_symmetric", symmetric.solve(p), f"S4, leak none, adiabatic, t* in [0, 1.5], rtol {rtol:g}")


def energy_per_direction(rtol: float = 1e-10) -> Check:
    """Energy invariant of the per-direction model (leak 'none', adiabatic), N1, N = 16, t* in [0, 1.2].

    Tolerance 100 rtol relative to E_T, as for the symmetric model.
    """
    from cavitypde.model import asymmetric

    p = _case("N1", leak="none", n_dir=16, t_end_star=1.2, rtol=rtol, atol=1e-14, n_out=100)
    return _energy("energy_per_direction", asymmetric.solve(p),
                   f"N1, N = 16, leak none, adiabatic, t* in [0, 1.2], rtol {rtol:g}")


def mass_isothermal(rtol: float = 1e-10) -> Check:
    """Isothermal gas mass balance (leak 'none'), S4 to t* = 1.5: m(t) = m0 + Q_E min(t, t_inj)/h_I.

    Tolerance 100 rtol relative to the final mass.
    """
    from cavitypde.model import symmetric

    p = _case("S4", leak="none", thermo="isothermal", t_end_star=1.5, rtol=rtol, atol=1e-14, n_out=200)
    res = symmetric.solve(p)
    m = res.gas_mass()
    expected = m[0] + p.Q_E * np.minimum(res.t, p.t_injection) / p.h_I
    value = np.max(np.abs(m - expected)) / expected[-1] if res.success else math.inf
    return _check("mass_isothermal", "relative gas-mass error", value, 100 * rtol,
                  f"S4, leak none, isothermal, t* in [0, 1.5], rtol {rtol:g}")


def formulations(rtol: float = 1e-10) -> Check:
    """Dimensional vs dimensionless solve of S7 (Ergun, the stiffest case), R and P at the outputs.

    Tolerance 1000 rtol: two integrations at rtol, each with its own error scaling, compared
    pointwise after error growth over the run (measured ~10 rtol).
    """
    from cavitypde.model import symmetric

    p = _case("S7", t_end_star=1.5, rtol=rtol, atol=1e-14, n_out=100)
    a = symmetric.solve(p)
    b = symmetric.solve(p, formulation="dimensionless")
    ok = a.success and b.success and a.t.size == b.t.size
    value = max(np.max(np.abs(a.R / b.R - 1.0)), np.max(np.abs(a.P / b.P - 1.0))) if ok else math.inf
    return _check("formulations", "max relative deviation of R, P", value, 1000 * rtol,
                  f"S7, Ergun, t* in [0, 1.5], rtol {rtol:g}")


def batch_vs_lsoda(rtol: float = 1e-6) -> Check:
    """The vectorised ROS4 batch at ``rtol`` against LSODA at rtol 1e-10 on S1-S7, R* and P* at t* = 1
    (two integrators, one kernel).  Tolerance 100 rtol (measured 0.4-1.6 rtol).
    """
    from cavitypde.model import symmetric
    from cavitypde.model.batch import solve_batch

    ps = [_case(f"S{i}", rtol=rtol, atol=1e-12, n_out=3) for i in range(1, 8)]
    ref = [symmetric.solve(p.replace(rtol=1e-10), formulation="dimensionless") for p in ps]
    bat = solve_batch(ps, [0.0, 1.0], rtol=rtol, atol=1e-12)
    dev = [max(abs(bat.R_star[i, -1] / r.R_star[-1] - 1.0), abs(bat.P_star[i, -1] / r.P_star[-1] - 1.0))
           for i, r in enumerate(ref)]
    value = max(dev) if bat.success and all(r.success for r in ref) else math.inf
    return _check("batch_vs_lsoda", "max relative deviation of R*, P* at t* = 1", value, 100 * rtol,
                  f"S1-S7, Ergun, batch rtol {rtol:g}, LSODA rtol 1e-10")


def per_direction_reduction(rtol: float = 1e-10) -> Check:
    """Per-direction model with a constant outer radius 2 D_b and eq. 3.14 per direction against the
    symmetric model with R_m0 = 2 D_b (N1, N = 16): R and P at the outputs.

    Tolerance 1000 rtol (two integrations of different systems, 33 and 3 states).
    """
    from cavitypde.model import asymmetric, symmetric

    p = _case("N1", leak_dir="eq314", n_dir=16, rtol=rtol, atol=1e-14, n_out=100)
    a = asymmetric.solve(p, outer_radius=2.0 * p.D_b)
    s = symmetric.solve(p.replace(R_m0=2.0 * p.D_b))
    ok = a.success and s.success and a.t.size == s.t.size
    value = max(np.max(np.abs(a.R / s.R - 1.0)), np.max(np.abs(a.P / s.P - 1.0))) if ok else math.inf
    return _check("per_direction_reduction", "max relative deviation of R, P", value, 1000 * rtol,
                  f"N1, N = 16, R_m0 = 2 D_b, eq. 3.14, rtol {rtol:g}")


def scaling_law() -> Check:
    """S1 at t* = 1 against the late-stage law R* = C_R t*^(1/2) (section 4.1): |R*/(C_R t*^1/2) - 1|.

    The law is the leading term of an asymptotic expansion (P* -> 1, u* -> 0); the measured offset is
    3e-3 at t* = 1 (the t*^-1 corrections of eq. 4.2), tolerance 1e-2.
    """
    from cavitypde.model import symmetric

    p = _case("S1", rtol=1e-8, n_out=50)
    res = symmetric.solve(p)
    value = abs(res.R_star[-1] / (p.C_R * math.sqrt(res.t_star[-1])) - 1.0) if res.success else math.inf
    return _check("scaling_law", "|R*/(C_R t*^(1/2)) - 1| at t* = 1", value, 1e-2, "S1, Ergun, rtol 1e-8")


#: The problems, by name.
PROBLEMS: dict[str, Callable[[], Check]] = {
    "energy_symmetric": energy_symmetric,
    "energy_per_direction": energy_per_direction,
    "mass_isothermal": mass_isothermal,
    "formulations": formulations,
    "batch_vs_lsoda": batch_vs_lsoda,
    "per_direction_reduction": per_direction_reduction,
    "scaling_law": scaling_law,
}


def run_all() -> list[Check]:
    """Run every problem of :data:`PROBLEMS`."""
    return [f() for f in PROBLEMS.values()]
