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


def test_building_blocks_against_hand_formulas():
    """The pieces every other leak-off test reuses, checked against the paper's formulas by hand."""
    # eq. 3.15: u_bar = (2 + alpha)/(2 + 2 alpha) u, alpha = R_m/R - 1; R_m = 3R gives alpha = 2 -> 2/3
    assert leakoff.average_velocity_factor(1.0, 3.0) == pytest.approx(2.0 / 3.0, rel=1e-15)
    assert leakoff.average_velocity_factor(2.0, 2.0 * 1.5) == pytest.approx(2.5 / 3.0, rel=1e-15)
    # eq. 3.13 is quadratic in P: at P = 5 P0 it is (25 - 1)/(2*5) = 2.4 times K P0/(mu R ln(R_m/R))
    R, R_m, d = 0.01, 0.03, 90e-6
    K = kozeny_carman(d, AG)
    assert K == pytest.approx(0.064 * d * d / (150 * 0.36), rel=1e-14)
    assert leakoff.darcy_313(R, R_m, 5 * P0, P0, K, MU) == pytest.approx(2.4 * K * P0 / (MU * R * np.log(3.0)), rel=1e-14)
    # Re* = rho |u| d_p / (mu (1 - alpha_g)); beta Re* = b0 |u|
    assert leakoff.reynolds_star(-2.0, 1.18, d, MU, AG) == pytest.approx(1.18 * 2.0 * d / (MU * 0.6), rel=1e-15)
    assert leakoff.inertial_coefficient(1.18, d, MU, AG) == pytest.approx(1.75 / 150 * 1.18 * d / (MU * 0.6), rel=1e-15)


def test_314_against_polynomial_roots():
    """Eq. 3.14 rebuilt from its definitions and solved by numpy.roots, independently of leakoff.py."""
    R, R_m, P, d, rho = random_inputs(200, seed=3)
    K = 0.4**3 * d**2 / (150 * 0.6**2)
    for i in range(R.size):
        alpha = R_m[i] / R[i] - 1
        S = K[i] / MU * (P[i] ** 2 - P0**2) / (2 * R[i] * P[i] * np.log(1 + alpha))
        b = 1.75 / 150 * rho[i] * d[i] / (MU * 0.6) * (2 + alpha) / (2 + 2 * alpha)
        s = np.sign(S)
        roots = np.roots([b * s, 1.0, -S])  # (1 + b s u) u = S with sign(u) = s
        ref = [r.real for r in roots if abs(r.imag) < 1e-12 * abs(r) and np.sign(r.real) == s]
        assert len(ref) == 1
        u = leakoff.ergun_314(R[i], R_m[i], P[i], P0, K[i], MU, rho[i], d[i], AG)
        assert u == pytest.approx(ref[0], rel=1e-8)  # np.roots (eigenvalues) is accurate to ~1e-10 here
