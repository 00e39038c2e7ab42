"""Tier 1: the exact / semi-analytic steady solutions of the radial ring problem.

Each closed form is checked against an independent integration of the radial ODE (or the identity it
claims), the fast ergun-ambient solver against the solve_ivp/brentq reference over the paper's range.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cavitypde.errors import CavityInputError
from cavitypde.model import leakoff
from cavitypde.porous import exact as ex

MED = ex.Medium(d_p=4e-4)


def test_darcy_is_eq_313():
    """The exact isothermal Darcy leak-off is eq. 3.13 to round-off (identity, many points)."""
    R = np.array([1e-3, 5e-3, 0.02, 0.03])
    Rm = np.array([0.05, 0.006, 0.021, 0.5])
    P = np.array([2e6, 1.01e5, 5e4, 3e5])
    u = ex.steady_velocity(R, Rm, P, MED, "darcy")
    u313 = leakoff.darcy_313(R, Rm, P, MED.P0, MED.K, MED.mu)
    np.testing.assert_allclose(u, u313, rtol=1e-13)


@pytest.mark.parametrize("Pc", [5e5, 0.9e5, 0.5e5])  # blowing and suction (P_c < P0: u < 0)
@pytest.mark.parametrize("law", ["darcy", "ergun-local", "ergun-ambient"])
def test_profile_satisfies_momentum_and_boundary_values(law, Pc):
    """P(r) of the exact solution has P(R)=P_c, P(R_m)=P0 and uniform m = r rho u with u from 3.10."""
    R, Rm = 0.01, 0.05
    r = np.linspace(R, Rm, 401)
    P = ex.steady_profile(r, R, Rm, Pc, MED, law)
    assert abs(P[0] / Pc - 1) < 1e-10 and abs(P[-1] / MED.P0 - 1) < 1e-12
    m = float(ex.steady_flux(R, Rm, Pc, MED, law, reference=True))
    u = m * MED.RgT / (r * P)
    rhoF = {"darcy": 0.0, "ergun-local": P / MED.RgT, "ergun-ambient": MED.rho_g0}[law]
    G = MED.mu / MED.K * u + MED.c_F * rhoF * u * np.abs(u)
    # integrate the momentum law with this u: int_r^Rm G dr = P(r) - P0
    # trapezoidal int_r^Rm G dr on 401 points: error O(h^2), measured <= 1.2e-4 of the drop (ergun-ambient
    # at P_c = 0.5 P0, the steepest profile; exactly 4x smaller than on 201 points)
    seg = 0.5 * (G[1:] + G[:-1]) * np.diff(r)
    drop = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    np.testing.assert_allclose(drop, P - MED.P0, rtol=0, atol=3e-4 * abs(Pc - MED.P0))


@pytest.mark.parametrize("Pc", [1.2e6, 0.9e5, 0.5e5])  # suction too: the sign of the quadratic's root
def test_ergun_local_closed_form_against_ode(Pc):
    """ergun-local: the quadratic closed form equals shooting on -dP/dr = A m/(rP) + c_F m|m| RgT/(r^2 P)."""
    R, Rm = 0.003, 0.09
    m = float(ex.ergun_local_flux(R, Rm, Pc, MED))
    A = MED.mu * MED.RgT / MED.K
    f = lambda r, y: [-(A * m / (r * y[0]) + MED.c_F * MED.RgT * m * abs(m) / (r * r * y[0]))]
    sol = solve_ivp(f, (Rm, R), [MED.P0], method="DOP853", rtol=1e-12, atol=1e-6)
    assert abs(sol.y[0, -1] / Pc - 1) < 1e-9


@pytest.mark.parametrize("Pc", [1.01e5, 5e5, 2e6, 0.6e5])
def test_ambient_fast_matches_reference(Pc):
    """The spectral ergun-ambient solver agrees with the solve_ivp/brentq reference to 1e-8."""
    for d_p in (5e-5, 1e-3):
        med = ex.Medium(d_p=d_p)
        for R, Rm in ((0.01, 0.0105), (0.01, 0.05), (0.002, 0.1)):
            ref = ex.ergun_ambient_reference(R, Rm, Pc, med)
            fast = float(ex.ergun_ambient_fast(R, Rm, Pc, med))
            assert abs(fast / ref - 1) < 1e-8, (d_p, R, Rm, Pc)


def test_ambient_fast_vectorised_equals_scalar():
    R = np.array([0.01, 0.002, 0.02])
    Rm = np.array([0.05, 0.1, 0.03])
    P = np.array([3e5, 0.7e5, 1.5e6])
    v = ex.ergun_ambient_fast(R, Rm, P, MED)
    s = [float(ex.ergun_ambient_fast(a, b, c, MED)) for a, b, c in zip(R, Rm, P)]
    np.testing.assert_allclose(v, s, rtol=1e-12)


def test_ordering_of_the_laws():
    """Inertia lowers the flux; ambient inertia (rho_g0 < rho) lowers it less than local for P > P0."""
    R, Rm = 0.01, 0.05
    for Pc in (1.5e5, 1e6):
        md, ml, ma = (float(ex.steady_flux(R, Rm, Pc, MED, law)) for law in ex.LAWS)
        assert md > ma > ml > 0
    md, ml, ma = (float(ex.steady_flux(R, Rm, 0.5e5, MED, law)) for law in ex.LAWS)
    assert md < ml < ma < 0  # suction: P < P0 in the ring, rho < rho_g0


def test_linear_in_overpressure():
    """P -> P0: u -> K (P - P0)/(mu R ln(R_m/R)) linearly, for every law (error O(P - P0))."""
    R, Rm = 0.01, 0.05
    lim = MED.K / (MED.mu * R * math.log(Rm / R))
    for law in ex.LAWS:
        errs = []
        for eps in (1e-3, 1e-4, 1e-5):
            u = float(ex.steady_velocity(R, Rm, MED.P0 * (1 + eps), MED, law))
            errs.append(abs(u / (eps * MED.P0) / lim - 1))
        assert errs[0] < 0.2 and errs[2] < 1e-3
        assert errs[0] / errs[1] > 8 and errs[1] / errs[2] > 8  # first order in eps


def test_ambient_exact_tends_to_eq317_near_ambient_pressure():
    """Eq. 3.17 is Ergun with rho_g0 integrated for incompressible flow (u = u_l R/r): the exact
    ergun-ambient solution differs from it only through the density variation, so
    u_exact/u_317 - 1 = O(P - P0): the Darcy part gives (P + P0)/(2P) - 1 = -eps/2 + O(eps^2), and the
    inertial terms (both ~ eps^2 of the drop) agree to leading order."""
    R, Rm = 0.01, 0.05
    gaps = []
    for eps in (1e-2, 1e-3, 1e-4):
        P = MED.P0 * (1 + eps)
        u_ex = float(ex.steady_velocity(R, Rm, P, MED, "ergun-ambient", reference=True))
        u317 = float(leakoff.ergun_317(R, Rm, P, MED.P0, MED.K, MED.mu, MED.rho_g0, MED.d_p, MED.alpha_g))
        gaps.append((u_ex / u317 - 1) / eps)
    # (u_exact/u_317 - 1)/eps -> -1/2, itself with an O(eps) remainder (measured 0.017, 0.0025, 0.00025)
    dev = np.abs(np.array(gaps) + 0.5)
    assert np.all(dev < 5 * np.array([1e-2, 1e-3, 1e-4])) and np.all(dev[:-1] / dev[1:] > 5), gaps


def test_medium_constants_from_the_paper():
    """Kozeny-Carman K = alpha^3 d^2/(150 (1-alpha)^2) and the Forchheimer constant of Ergun's 1.75,
    c_F = 1.75 (1 - alpha)/(alpha^3 d), written out for alpha_g = 0.4, d_p = 400 um."""
    med = ex.Medium(d_p=400e-6)
    assert med.alpha_g == 0.4
    assert med.K == pytest.approx(0.4**3 * (400e-6) ** 2 / (150 * 0.6**2), rel=1e-14)
    assert med.K == pytest.approx(1.8962962962962963e-10, rel=1e-14)
    assert med.c_F == pytest.approx(1.75 * (1 - 0.4) / (0.4**3 * 400e-6), rel=1e-14)
    assert med.c_F == pytest.approx(41015.625, rel=1e-14)


def test_small_particles_reduce_to_darcy_and_eq314_to_313():
    """Low Re*: resolved Ergun -> resolved Darcy = eq. 3.13 and eq. 3.14 -> eq. 3.13, linearly in d_p."""
    R, Rm, Pc = 0.01, 0.05, 3e5
    gaps = {k: [] for k in ("local", "ambient", "eq314")}
    for d_p in (2e-6, 1e-6):
        med = ex.Medium(d_p=d_p)
        u313 = float(leakoff.darcy_313(R, Rm, Pc, med.P0, med.K, med.mu))
        gaps["local"].append(abs(float(ex.steady_velocity(R, Rm, Pc, med, "ergun-local")) / u313 - 1))
        gaps["ambient"].append(abs(float(ex.steady_velocity(R, Rm, Pc, med, "ergun-ambient")) / u313 - 1))
        u314 = float(leakoff.ergun_314(R, Rm, Pc, med.P0, med.K, med.mu, med.rho_g0, d_p, med.alpha_g))
        gaps["eq314"].append(abs(u314 / u313 - 1))
    for k, (g2, g1) in gaps.items():
        assert g1 < 1e-2, k
        # the gap is ~ b u_darcy with b u ~ d_p * d_p^2 = d_p^3 (K ~ d_p^2): halving d_p -> /8
        assert 6 < g2 / g1 < 10, k


@pytest.mark.parametrize("bad", [(0.05, 0.05, 2e5), (0.06, 0.05, 2e5), (0.01, 0.05, 0.0),
                                 (0.01, 0.05, -1.0), (-0.01, 0.05, 2e5)])
def test_bad_ring_rejected(bad):
    with pytest.raises(CavityInputError) as e:
        ex.steady_flux(*bad, MED, "darcy")
    assert "\n" not in str(e.value)


def test_bad_law_and_medium_rejected():
    with pytest.raises(CavityInputError):
        ex.steady_flux(0.01, 0.05, 2e5, MED, "forchheimer")
    with pytest.raises(CavityInputError):
        ex.Medium(d_p=0.0)
    with pytest.raises(CavityInputError):
        ex.Medium(d_p=-1e-4)
