"""Leak-off laws: the closed form of eq. 3.14 against the paper's fixed-point iteration, 3.17 against a
root-find, and the limits."""

import numpy as np
import pytest
from scipy.optimize import brentq

from cavitypde.model import leakoff
from cavitypde.params import BETA, kozeny_carman

MU, AG, P0 = 1.81e-5, 0.4, 1e5


def random_inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    R = 10 ** rng.uniform(-3, -0.5, n)                # 1 mm .. 0.3 m
    R_m = R * (1 + 10 ** rng.uniform(-2, 1.7, n))     # R_m/R in 1.01 .. 51
    P = P0 * 10 ** rng.uniform(-1, 1.5, n)            # 0.1 .. 30 bar, both signs of P - P0
    d = 10 ** rng.uniform(np.log10(50e-6), np.log10(1e-3), n)
    rho = 1.18 * 10 ** rng.uniform(-1, 1.5, n)
    return R, R_m, P, d, rho


def test_closed_form_314_equals_fixed_point():
    R, R_m, P, d, rho = random_inputs(3000)
    K = kozeny_carman(d, AG)
    u = leakoff.ergun_314(R, R_m, P, P0, K, MU, rho, d, AG)
    # The fixed point contracts by b|u|/(1 + b|u|) per sweep: keep beta Re* = b|u| <= 300 (Re* up to
    # 2.6e4, beyond the paper's range) so the reference converges in ~1e4 sweeps.
    b = leakoff.inertial_coefficient(rho, d, MU, AG) * leakoff.average_velocity_factor(R, R_m)
    keep = b * np.abs(u) <= 300
    R, R_m, P, d, rho, K, u = (a[keep] for a in (R, R_m, P, d, rho, K, u))
    assert keep.sum() > 2000
    ufp, it = leakoff.ergun_314_fixed_point(R, R_m, P, P0, K, MU, rho, d, AG)
    rel = np.abs(u - ufp) / np.abs(u)
    assert rel.max() < 1e-10
    # the sample covers Darcy-like and strongly inertial leak-off
    b = leakoff.inertial_coefficient(rho, d, MU, AG) * leakoff.average_velocity_factor(R, R_m)
    assert (b * np.abs(u)).min() < 1e-2 and (b * np.abs(u)).max() > 1e2


def test_closed_form_314_satisfies_equation():
    R, R_m, P, d, rho = random_inputs(500, seed=1)
    K = kozeny_carman(d, AG)
    u = leakoff.ergun_314(R, R_m, P, P0, K, MU, rho, d, AG)
    ubar = leakoff.average_velocity_factor(R, R_m) * u
    re = leakoff.reynolds_star(ubar, rho, d, MU, AG)
    lhs = (1 + BETA * re) * u
    rhs = leakoff.darcy_313(R, R_m, P, P0, K, MU)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12)


def test_317_closed_form_matches_root_find():
    R, R_m, P, d, rho = random_inputs(200, seed=2)
    K = kozeny_carman(d, AG)
    u = leakoff.ergun_317(R, R_m, P, P0, K, MU, rho, d, AG)
    b0 = leakoff.inertial_coefficient(rho, d, MU, AG)
    for i in range(R.size):
        def resid(v):  # integral of Ergun along r with u'(r) = v R / r, minus (P - P0)
            return MU / K[i] * (v * R[i] * np.log(R_m[i] / R[i]) + b0[i] * v * abs(v) * R[i] * (1 - R[i] / R_m[i])) - (P[i] - P0)
        hi = 10 * abs(u[i]) + 1e-30
        ref = brentq(resid, -hi, hi, xtol=1e-300, rtol=1e-15, maxiter=500)
        assert abs(u[i] - ref) <= 1e-10 * abs(ref)


def test_limits_darcy_and_small_overpressure():
    R, R_m, d, rho = 0.01, 0.03, 90e-6, 1.18
    K = kozeny_carman(d, AG)
    # tiny particles: inertia negligible, 3.14 -> 3.13
    small = 1e-6
    u_e = leakoff.ergun_314(R, R_m, 5 * P0, P0, kozeny_carman(small, AG), MU, rho, small, AG)
    u_d = leakoff.darcy_313(R, R_m, 5 * P0, P0, kozeny_carman(small, AG), MU)
    assert u_e == pytest.approx(u_d, rel=1e-3)
    # P -> P0: u linear in (P - P0), with the Darcy slope K P0 ... d/dP (P^2 - P0^2)/(2P) = 1 at P0
    eps = np.array([1e-6, 2e-6, 4e-6])
    u = leakoff.ergun_314(R, R_m, P0 * (1 + eps), P0, K, MU, rho, d, AG)
    slope = K * P0 / (MU * R * np.log(R_m / R))
    np.testing.assert_allclose(u / eps, slope, rtol=1e-5)
    # antisymmetry of the sign: suction for P < P0
    assert leakoff.ergun_314(R, R_m, 0.5 * P0, P0, K, MU, rho, d, AG) < 0
