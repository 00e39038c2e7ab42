"""The symmetric closed model: formulations agree, invariants hold, the paper's scaling laws emerge."""

import math

import numpy as np
import pytest

from cavitypde.cases import load_case
from cavitypde.model import scaling, symmetric

S_CASES = [f"S{i}" for i in range(1, 8)]


def tight(cid, **kw):
    return load_case(cid, rtol=1e-11, atol=1e-14, **kw).params


@pytest.mark.parametrize("thermo", ["adiabatic", "isothermal"])
@pytest.mark.parametrize("cid", S_CASES)
def test_dimensional_equals_dimensionless(cid, thermo):
    p = tight(cid, thermo=thermo)
    a = symmetric.solve(p, formulation="dimensional")
    b = symmetric.solve(p, formulation="dimensionless")
    assert a.success and b.success
    np.testing.assert_allclose(a.t, b.t, rtol=1e-14)
    # both integrate to rtol 1e-11; 1e-6 is the bound, with a wide margin for error growth
    assert np.max(np.abs(b.R / a.R - 1)) < 1e-6
    assert np.max(np.abs(b.P / a.P - 1)) < 1e-6


@pytest.mark.parametrize("cid", ["S1", "S4", "S7"])
def test_energy_budget_without_leakoff(cid):
    # run past t_inj = t_c so that the switch-off of the injection is part of the check
    p = tight(cid, leak="none", t_end_star=2.0)
    r = symmetric.solve(p)
    e = symmetric.energy_budget(r)
    drift = e["total"] - e["injected"] - e["total"][0]
    after = r.t >= p.t_injection
    assert after.sum() > 10 and np.ptp(e["total"][after]) < 1e-7 * p.E_T
    # E_T = 5.6e3 J/m is the scale; rtol 1e-11 on each state component bounds the drift near 1e-9
    assert np.max(np.abs(drift)) / p.E_T < 1e-7
    # the kinetic term is resolved: the allowed drift is below 1e-3 of the peak ring kinetic energy
    assert e["kinetic"].max() > 1e3 * 1e-7 * p.E_T


def test_energy_budget_detects_leakoff():
    """With leak-off on, the same budget must fail: the check can tell."""
    p = tight("S7")
    e = symmetric.energy_budget(symmetric.solve(p))
    drift = e["total"] - e["injected"] - e["total"][0]
    assert np.max(np.abs(drift)) / p.E_T > 0.05


@pytest.mark.parametrize("cid", ["S1", "S5"])
def test_isothermal_conserves_gas_mass(cid):
    p = tight(cid, leak="none", thermo="isothermal", t_end_star=2.0)
    r = symmetric.solve(p)
    m = symmetric.gas_mass(r)
    expected = m[0] + p.Q_E * np.minimum(r.t, p.t_injection) / p.h_I
    assert np.max(np.abs(m - expected) / expected) < 1e-7


def test_scaling_law_S1():
    p = load_case("S1").params
    r = symmetric.solve(p)
    ts, Rs = r.t_star, r.R_star
    late = ts >= 0.5
    assert scaling.log_slope(ts[late], Rs[late]) == pytest.approx(0.5, abs=0.03)
    ratio = Rs[-1] / scaling.radius_law(ts[-1], p.C_R)
    assert abs(ratio - 1) < 0.05


def test_overpressure_follows_eq_4_2_S1():
    p = load_case("S1").params
    r = symmetric.solve(p)
    ts, Ps = r.t_star, r.P_star
    w = (ts >= 0.5) & (ts <= 1.0)
    Pi1 = p.pis["Pi1"]
    both = scaling.overpressure_42(ts[w], Pi1, p.C_R)
    assert np.max(np.abs((Ps[w] - 1) / both - 1)) < 0.05
    # the t*^-3 term matters: the pure C_P t*^-2 law is still ~15% off at t* = 1
    pure = scaling.overpressure_law(ts[-1], p.C_P)
    assert abs(abs(Ps[-1] - 1) / pure - 1) > 0.10


def test_critical_time_S1():
    p = load_case("S1").params
    r = symmetric.solve(p)
    # measured: about 0.08 (|P*-1| < 0.01 from then on); the estimate sqrt(12.5/Pi1) = 0.139
    assert 0.07 < r.t_cr_star_measured < 0.09
    after = r.t_star > r.t_cr_star_measured * (1 + 1e-6)
    assert np.all(np.abs(r.P_star[after] - 1) < 0.01)
    assert p.t_cr_star == pytest.approx(0.1386, abs=1e-4)
    assert r.t_events["P_below_P0"].size >= 1  # P first falls below P0 before t_cr
    assert r.t_events["P_below_P0"][0] / p.t_c < r.t_cr_star_measured


def test_figure_4d_ordering_S7():
    base = load_case("S7").params
    R = {leak: symmetric.solve(base.replace(leak=leak)).R_star[-1] for leak in ("none", "ergun", "darcy")}
    assert R["none"] > R["ergun"] > R["darcy"]
    # isothermal vs adiabatic: 'negligible difference' (fig. 4d): within 2%
    iso = symmetric.solve(base.replace(thermo="isothermal")).R_star[-1]
    assert abs(iso / R["ergun"] - 1) < 0.02


def test_late_radius_independent_of_R0():
    a = symmetric.solve(load_case("S4", R0=1e-3).params).R_star[-1]
    b = symmetric.solve(load_case("S4", R0=4e-3).params).R_star[-1]
    assert abs(a / b - 1) < 0.02


def test_closed_form_leakoff_in_rhs_matches_fixed_point():
    """The ODE's u_l (closed form) equals the paper's fixed-point value along the S6 trajectory."""
    from cavitypde.model import leakoff

    p = load_case("S6").params
    r = symmetric.solve(p)
    u_fp, _ = leakoff.ergun_314_fixed_point(r.R, r.R_m, r.P, p.P0, p.K_KC, p.mu_g, p.rho_g0, p.d_p, p.alpha_g)
    np.testing.assert_allclose(r.u_l, u_fp, rtol=1e-10, atol=1e-14)


def test_time_convergence_of_integrator():
    """Tightening rtol converges: the rtol-1e-6 answer is within ~1e-4 of the rtol-1e-11 one."""
    ref = symmetric.solve(tight("S3"))
    loose = symmetric.solve(load_case("S3", rtol=1e-6, atol=1e-9).params)
    err = np.max(np.abs(loose.R / ref.R - 1))
    assert 0 < err < 1e-4


def test_local_density_reduces_inertia_at_high_pressure():
    """With Re* at the cavity density (P > P0 during injection) the Ergun drag is larger, u_l smaller."""
    amb = symmetric.solve(load_case("S7").params)
    loc = symmetric.solve(load_case("S7", re_density="local").params)
    assert abs(loc.R_star[-1] / amb.R_star[-1] - 1) > 1e-3
    i = np.argmax(amb.P)
    p = amb.params
    u_loc = symmetric.leak_velocity(loc.params, amb.R[i], amb.R_m[i], amb.P[i])
    assert u_loc < amb.u_l[i]


def test_failure_is_reported_with_time():
    """A failure is reported with its time, and what was computed up to it is kept."""
    # an absurd leak-off law: it drains the cavity within microseconds, and R then shrinks to zero
    p = load_case("S1", leak="resolved").params
    r = symmetric.solve(p, leak_velocity=lambda R, R_m, P: 1e4)
    assert r.status == -1 and not r.success
    assert "failed at t = " in r.message and "(t* = " in r.message
    assert r.t.size >= 2 and np.all(np.isfinite(r.P)) and r.t[-1] < p.t_c
    assert r.R[-1] < 1e-3 * p.R0          # kept up to the collapse


@pytest.mark.parametrize("leak", ["none", "darcy", "ergun"])
@pytest.mark.parametrize("dens", ["ambient", "local"])
@pytest.mark.parametrize("cid", ["S1", "S4", "S7"])
def test_formulations_agree_for_every_law(cid, leak, dens):
    p = tight(cid, leak=leak, re_density=dens, t_end_star=1.5)
    a = symmetric.solve(p, formulation="dimensional")
    b = symmetric.solve(p, formulation="dimensionless")
    assert np.max(np.abs(b.R / a.R - 1)) < 1e-6 and np.max(np.abs(b.P / a.P - 1)) < 1e-6


@pytest.mark.parametrize("cid, opts", [("S6", {}), ("S7", {"re_density": "local"}), ("S3", {"leak": "darcy"}),
                                       ("S5", {"thermo": "isothermal"})])
def test_reported_leakoff_is_the_one_that_drives_the_pressure(cid, opts):
    """u_l in the result equals the leak-off implied by the pressure equation (3.7/3.9) along the run."""
    p = load_case(cid, **opts).params
    r = symmetric.solve(p)
    k = 1.0 if p.thermo == "adiabatic" else p.gamma
    i = slice(1, None, 7)
    for t, R, V, P, u in zip(r.t[i], r.R[i], r.Rdot[i], r.P[i], r.u_l[i]):
        Q = symmetric.injection_rate(p, t)
        dP = symmetric.rhs_dimensional(t, (R, V, P), p, Q)[2]
        u_implied = ((p.gamma - 1) * Q - k * np.pi * R * R * dP) / (2 * np.pi * p.gamma * R * P) - V
        assert u_implied == pytest.approx(u, rel=1e-9, abs=1e-9 * max(abs(V), 1e-3))
