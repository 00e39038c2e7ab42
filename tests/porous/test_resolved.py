"""The resolved quasi-steady leak-off used inside the ODE, checked against FiPy and in the ODE."""

import numpy as np
import pytest

from cavitypde import drivers
from cavitypde.cases import load_case
from cavitypde.model import leakoff, symmetric
from cavitypde.porous import exact, radial
from cavitypde.porous.resolved import resolved_law, resolved_leakoff


@pytest.mark.parametrize("re_density,law", [("ambient", "ergun-ambient"), ("local", "ergun-local")])
def test_resolved_leakoff_matches_fipy(re_density, law):
    """resolved_leakoff equals the FiPy solution of its law (Richardson-extrapolated, 80/160 cells)."""
    p = load_case("S6").params.replace(re_density=re_density)
    assert resolved_law(p) == law
    med = exact.medium_from_params(p)
    for R, Rm, P in ((0.01, 0.096, 4e5), (0.05, 0.1, 1.3e5)):
        u1 = radial.solve_steady(R, Rm, P, med, law, cells=80, grading="cos").u_l
        u2 = radial.solve_steady(R, Rm, P, med, law, cells=160, grading="cos").u_l
        u_rich = u2 + (u2 - u1) / 3.0  # second order
        u = resolved_leakoff(p, R, Rm, P)
        assert isinstance(u, float)
        assert abs(u / u_rich - 1) < 2e-5
        assert abs(u / u2 - 1) < 1e-3


def test_resolved_leakoff_vectorised_and_suction():
    p = load_case("S1").params
    R = np.array([0.005, 0.01, 0.02])
    Rm = np.sqrt(R**2 + p.R_m0**2 - p.R0**2)
    P = np.array([3e5, 1.2e5, 0.8e5])
    u = resolved_leakoff(p, R, Rm, P)
    assert u.shape == (3,)
    np.testing.assert_allclose(u, [resolved_leakoff(p, a, b, c) for a, b, c in zip(R, Rm, P)], rtol=1e-12)
    assert u[2] < 0 < u[1] < u[0]


def test_ode_with_resolved_leakoff_small_particles_equals_eq314():
    """At low Re* (d_p = 10 um) the resolved law and eq. 3.14 both reduce to Darcy: same trajectory."""
    p = load_case("S1").params.replace(d_p=1e-5, t_end_star=0.3, n_out=60)
    a = symmetric.solve(p)
    b = drivers.solve_case(p.replace(leak="resolved"))   # the driver hands the resolved law to the ODE
    assert b.success
    np.testing.assert_allclose(b.R, a.R, rtol=2e-4)
    np.testing.assert_allclose(b.P, a.P, rtol=2e-4)


def test_ode_with_resolved_leakoff_uses_the_resolved_velocity():
    """The trajectory's u_l is resolved_leakoff of its own (R, R_m, P), and differs from eq. 3.14."""
    p = load_case("S7").params.replace(t_end_star=0.2, n_out=40, leak="resolved")
    res = drivers.solve_case(p)
    assert res.success
    np.testing.assert_allclose(res.u_l, resolved_leakoff(p, res.R, res.R_m, res.P), rtol=1e-12)
    u314 = leakoff.ergun_314(res.R, res.R_m, res.P, p.P0, p.K_KC, p.mu_g, p.rho_g0, p.d_p, p.alpha_g)
    sel = res.P > 1.5 * p.P0
    assert np.max(np.abs(u314[sel] / res.u_l[sel] - 1)) > 0.01
