"""The radius equation with a general ring velocity profile u(r) = R' (R/r)^n (issue 11, the S4 gap).

``kernels.radius_acceleration(..., n)`` is Lagrange's equation of the kinetic energy
T = (1/2) rho_s int_R^R_m u(r)^2 2 pi r dr with the generalised force 2 pi R (P - P0); n = 1 is eq. 3.4.
The gas force is the cavity pressure on the wall (``force='wall'``) or the steady Darcy pressure drop
spread through the ring (``'darcy'``, :func:`kernels.ring_force`).
Checked here: the default is the paper's (bit for bit) and the general formula tends to it as n -> 1;
the inertia factor and the spread force against quadrature of their defining integrals; the
kinetic-energy theorem (work of the gas force = change of T, T by quadrature) along integrated
trajectories; the closed energy budget of the whole model without leak-off; the dimensionless solve;
bad input.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from cavitypde.cases import load_case
from cavitypde.errors import CavityInputError
from cavitypde.model import kernels, symmetric

RHO_S = 1500.0


def kinetic_quad(R, V, ring2, n, rho_s=RHO_S):
    """T = (1/2) rho_s int_R^R_m (V (R/r)^n)^2 2 pi r dr [J/m] by adaptive quadrature (the definition)."""
    Rm = math.sqrt(R * R + ring2)
    val, _ = quad(lambda r: (R / r) ** (2 * n) * r, R, Rm, epsabs=0.0, epsrel=1e-13, limit=200)
    return math.pi * rho_s * V * V * val


def test_default_exponent_is_eq_3_4_bit_for_bit():
    rng = np.random.default_rng(3)
    R = rng.uniform(1e-3, 0.05, 200)
    V = rng.uniform(-5, 20, 200)
    P = rng.uniform(0.5e5, 8e5, 200)
    ring2 = 0.064**2 - 0.00226**2
    ref = kernels.radius_acceleration(R, V, P, 1e5, 1 / RHO_S, ring2)
    assert np.array_equal(ref, kernels.radius_acceleration(R, V, P, 1e5, 1 / RHO_S, ring2, n=1.0))
    p = load_case("S4").params
    a, b = symmetric.solve(p), symmetric.solve(p, ring_exponent=1.0)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.P, b.P) and a.nfev == b.nfev


def test_general_formula_tends_to_eq_3_4():
    """The n != 1 branch (expm1 form) at n = 1 +- d: the mean of the two is eq. 3.4 to O(d^2)."""
    rng = np.random.default_rng(4)
    R = rng.uniform(1e-3, 0.05, 200)
    V = rng.uniform(-5, 20, 200)
    P = rng.uniform(0.5e5, 8e5, 200)
    ring2 = 0.064**2 - 0.00226**2
    ref = kernels.radius_acceleration(R, V, P, 1e5, 1 / RHO_S, ring2)
    d = 1e-5
    lo = kernels.radius_acceleration(R, V, P, 1e5, 1 / RHO_S, ring2, n=1 - d)
    hi = kernels.radius_acceleration(R, V, P, 1e5, 1 / RHO_S, ring2, n=1 + d)
    scale = np.abs(ref) + V * V / R
    assert np.max(np.abs(hi - lo) / scale) > 1e-7           # n matters at first order ...
    assert np.max(np.abs(0.5 * (lo + hi) - ref) / scale) < 1e-9   # ... and the limit is 3.4 (d^2 = 1e-10)


@pytest.mark.parametrize("n", [0.0, 0.3, 0.7, 1.0, 1.6])
def test_inertia_factor_is_its_integral(n):
    for R, ring2 in ((2e-3, 0.064**2), (0.03, 0.064**2), (0.06, 1e-6)):   # thick, medium, very thin ring
        g, w = kernels.ring_profile_factors(R, ring2, n)
        Rm = math.sqrt(R * R + ring2)
        val, _ = quad(lambda r: (R / r) ** (2 * n) * r, R, Rm, epsabs=0.0, epsrel=1e-13, limit=200)
        assert g == pytest.approx(val / R**2, rel=1e-11)
        assert w == pytest.approx(1 - (R / Rm) ** (2 * n), rel=1e-11, abs=1e-15)
    # n = 0: the shell carries the ring's mass, T = (1/2) rho_s pi ring2 V^2
    g0, _ = kernels.ring_profile_factors(0.01, 0.004, 0.0)
    assert math.pi * RHO_S * 0.01**2 * g0 == pytest.approx(0.5 * math.pi * RHO_S * 0.004, rel=1e-14)


def darcy_force_quad(R, ring2, P, P0, n):
    """R^(n-1) int_R^R_m (-dp/dr) r^(1-n) dr with p^2 = P^2 - (P^2 - P0^2) ln(r/R)/ln(R_m/R), by quadrature in r."""
    L = math.log(math.sqrt(R * R + ring2) / R)
    p = lambda r: math.sqrt(P * P - (P * P - P0 * P0) * math.log(r / R) / L)
    val, _ = quad(lambda r: (P * P - P0 * P0) / (2 * L * r * p(r)) * (r / R) ** (1 - n), R, R * math.exp(L),
                  epsabs=0.0, epsrel=1e-13, limit=400)
    return val


@pytest.mark.parametrize("n", [0.0, 0.6, 1.0, 1.5])
def test_spread_force_is_its_integral(n):
    for R, ring2 in ((2e-3, 0.064**2), (0.03, 0.064**2)):
        for P in (8e5, 1.5e5, 0.7e5):   # strong, weak overpressure, suction
            F = kernels.ring_force(R, ring2, P, 1e5, n)
            assert F == pytest.approx(darcy_force_quad(R, ring2, P, 1e5, n), rel=1e-12)
            if n == 1.0:
                assert F == pytest.approx(P - 1e5, rel=1e-14)
    assert kernels.ring_force(0.01, 0.004, 1e5, 1e5, 0.5) == 0.0


@pytest.mark.parametrize("n,force", [(0.0, "wall"), (0.5, "wall"), (0.7, "wall"), (1.0, "wall"), (1.5, "wall"),
                                     (0.0, "darcy"), (0.6, "darcy")])
def test_pressure_work_equals_kinetic_energy_change(n, force):
    """d T/dt = 2 pi R R' F along the model's own trajectory (Ergun leak-off, injection on), F = P - P0
    (wall) or the spread Darcy force: the radius equation is Lagrange's equation of T.
    The work is integrated as a fourth state."""
    p = load_case("S4").params
    c = symmetric.coefficients(p)

    def f(t, y):
        R, V, P, _ = y
        q = 1.0 if t <= p.t_injection else 0.0
        dR, dV, dP = kernels.symmetric_rhs(R, V, P, q, c, n=n, force=force)
        F = P - p.P0 if force == "wall" else kernels.ring_force(R, c.ring2, P, p.P0, n)   # = quadrature: tested above
        return [dR, dV, dP, 2 * math.pi * R * V * F]

    t_end = 0.6 * p.t_c
    sol = solve_ivp(f, (0.0, t_end), [p.R0, 0.0, p.P0, 0.0], method="DOP853", rtol=1e-11, atol=[1e-15, 1e-12, 1e-6, 1e-12],
                    t_eval=np.linspace(0, t_end, 13)[1:])
    assert sol.success
    R, V, _, W = sol.y
    T = np.array([kinetic_quad(a, b, c.ring2, n) for a, b in zip(R, V)])
    assert R[-1] > 5 * p.R0 and W.max() > 50.0   # a real expansion (n = 0: R* 0.21 at t* = 0.6), > 50 J/m of work
    assert np.max(np.abs(T - W)) < 1e-8 * W.max()


def test_wrong_kinetic_energy_breaks_the_theorem():
    """The check is sharp: the n = 1 trajectory with the kinetic energy of n = 0.9 misses by > 1 %."""
    p = load_case("S4").params
    c = symmetric.coefficients(p)

    def f(t, y):
        R, V, P, _ = y
        dR, dV, dP = kernels.symmetric_rhs(R, V, P, 1.0, c, n=1.0)
        return [dR, dV, dP, 2 * math.pi * R * V * (P - p.P0)]

    sol = solve_ivp(f, (0.0, 0.3 * p.t_c), [p.R0, 0.0, p.P0, 0.0], method="DOP853", rtol=1e-10, atol=1e-12)
    R, V, _, W = sol.y[:, -1]
    assert abs(kinetic_quad(R, V, c.ring2, 0.9) - W) > 1e-2 * W


def test_spread_force_drives_harder_than_the_wall_force():
    """For n < 1 the outer ring moves faster and the spread pressure drop does more work: a larger cavity."""
    p = load_case("S4").params
    Rw, Rd = (np.interp(0.3 * p.t_c, r.t, r.R) for r in (symmetric.solve(p, ring_exponent=0.6, ring_force=f)
                                                         for f in ("wall", "darcy")))
    assert Rd > 1.2 * Rw
    a, b = symmetric.solve(p), symmetric.solve(p, ring_exponent=1.0, ring_force="darcy")
    assert np.array_equal(a.R, b.R)


@pytest.mark.parametrize("n", [0.0, 0.7])
def test_solve_closes_the_energy_budget_without_leakoff(n):
    """symmetric.solve with ring_exponent: T_n + P A/(gamma-1) + P0 (A - A0) - injected is constant
    (adiabatic, no leak-off; rtol 1e-10 bounds the drift near 1e-8 E_T), through the end of injection."""
    p = load_case("S4").params.replace(leak="none", rtol=1e-10, atol=1e-14, t_end_star=1.5)
    r = symmetric.solve(p, ring_exponent=n)
    assert r.success
    ring2 = p.R_m0**2 - p.R0**2
    g, _ = kernels.ring_profile_factors(r.R, ring2, n)
    kin = math.pi * p.rho_s * r.R**2 * g * r.Rdot**2
    A = math.pi * r.R**2
    total = kin + r.P * A / (p.gamma - 1) + p.P0 * (A - math.pi * p.R0**2)
    drift = total - total[0] - p.Q_E * np.minimum(r.t, p.t_injection)
    assert kin.max() > 1e-2 * p.E_T
    assert np.max(np.abs(drift)) < 1e-7 * p.E_T
    # the 3.4 kinetic energy on this trajectory does not close it (the keyword reached the kernel)
    kin1 = math.pi * p.rho_s * r.R**2 * np.log(r.R_m / r.R) * r.Rdot**2
    assert np.max(np.abs(drift + kin1 - kin)) > 1e-3 * p.E_T


def test_dimensionless_solve_agrees_for_a_general_exponent():
    p = load_case("S4").params.replace(rtol=1e-10, atol=1e-14)
    a = symmetric.solve(p, ring_exponent=0.6)
    b = symmetric.solve(p, ring_exponent=0.6, formulation="dimensionless")
    Rb = np.interp(a.t, b.t, b.R)
    late = a.t >= 0.05 * p.t_c
    assert np.max(np.abs(Rb[late] - a.R[late]) / a.R[late]) < 1e-6


def test_smaller_exponent_means_more_inertia_and_a_smaller_cavity():
    p = load_case("S4").params
    R = [np.interp(0.3 * p.t_c, r.t, r.R) for r in (symmetric.solve(p, ring_exponent=n) for n in (1.0, 0.7, 0.0))]
    assert R[0] > R[1] > R[2]


@pytest.mark.parametrize("bad", [-0.1, 3.5, float("nan"), True, "1"])
def test_bad_ring_exponent_is_one_line(bad):
    with pytest.raises(CavityInputError) as e:
        symmetric.solve(load_case("S4").params, ring_exponent=bad)
    assert "ring_exponent" in str(e.value) and "\n" not in str(e.value)


def test_bad_ring_force_is_one_line():
    with pytest.raises(CavityInputError) as e:
        symmetric.solve(load_case("S4").params, ring_exponent=0.5, ring_force="gas")
    assert "ring_force" in str(e.value) and "wall | darcy" in str(e.value) and "\n" not in str(e.value)
