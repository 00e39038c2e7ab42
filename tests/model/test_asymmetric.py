"""The per-direction model (eqs 3.16, 3.17, 3.19): reduction to the symmetric model, invariants,
direction convergence, the per-direction leak-off closed forms, the Jacobian, and `run --model asymmetric`."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from cavitypde.cases import load_case
from cavitypde.cli.main import main
from cavitypde.errors import CavityInputError
from cavitypde.io.output import read_csv
from cavitypde.model import asymmetric, leakoff, symmetric
from cavitypde.params import BETA


@pytest.fixture(scope="module")
def n1():
    return load_case("N1").params


# ----------------------------------------------------------------------------- reduction
@pytest.mark.parametrize("thermo,leak", [("adiabatic", "ergun"), ("isothermal", "ergun"), ("adiabatic", "darcy")])
def test_constant_outer_radius_reproduces_symmetric_model(n1, thermo, leak):
    """R_m0(theta) = const and eq. 3.14 per direction: the symmetric model, to 1e-6 in R and P."""
    p = n1.replace(leak_dir="eq314", thermo=thermo, leak=leak, rtol=1e-10, atol=1e-14, n_dir=16)
    R_m0 = 2.0 * p.D_b
    ra = asymmetric.solve(p, outer_radius=R_m0)
    rs = symmetric.solve(p.replace(R_m0=R_m0))
    assert ra.success and rs.success
    assert np.array_equal(ra.t, rs.t)
    assert np.max(np.abs(ra.R / rs.R - 1.0)) < 1e-6
    assert np.max(np.abs(ra.P / rs.P - 1.0)) < 1e-6
    # every direction is the same circle, and the effective quantities are the circle's
    assert np.max(np.abs(ra.extra["R_dir"] / rs.R[:, None] - 1.0)) < 1e-6
    assert np.max(np.abs(ra.u_l - rs.u_l)) <= 1e-6 * np.max(np.abs(rs.u_l))
    assert np.max(np.abs(ra.R_m / rs.R_m - 1.0)) < 1e-6
    # the events and the measured critical time are the symmetric model's too
    assert ra.t_events["P_below_P0"].size == rs.t_events["P_below_P0"].size
    assert np.allclose(ra.t_events["P_below_P0"], rs.t_events["P_below_P0"], rtol=1e-6)
    assert math.isfinite(rs.t_cr_measured) and ra.t_cr_measured == pytest.approx(rs.t_cr_measured, rel=1e-6)


def test_reduction_compares_like_with_like(n1):
    """Eq. 3.17 per direction is a different leak-off law from 3.14: the reduction must then fail."""
    p = n1.replace(leak_dir="eq317", n_dir=16)
    ra = asymmetric.solve(p, outer_radius=2.0 * p.D_b)
    rs = symmetric.solve(p.replace(R_m0=2.0 * p.D_b))
    assert np.max(np.abs(ra.P / rs.P - 1.0)) > 1e-4


# ----------------------------------------------------------------------------- invariants
def test_energy_budget_without_leakoff_adiabatic():
    """KE (summed over directions) + internal + P0 work - injected energy is constant (= 0)."""
    p = load_case("N4").params.replace(leak="none", rtol=1e-10, atol=1e-14, t_end_star=1.5)
    res = asymmetric.solve(p)
    assert res.success
    e = asymmetric.energy_budget(res)
    R = res.extra["R_dir"][-1]
    assert R.max() / R.min() > 1.5  # a genuinely non-circular cavity
    assert e["kinetic"].max() > 0.05 * e["injected"][-1]  # kinetic energy is a real part of the budget
    drift = np.abs(e["total"] - e["total"][0] - e["injected"])
    assert drift.max() < 1e-6 * e["injected"][-1]


def test_energy_budget_detects_a_wrong_kinetic_energy():
    """The budget is sharp: the kinetic energy of the effective circle instead of the sum breaks it."""
    p = load_case("N4").params.replace(leak="none", rtol=1e-10, atol=1e-14)
    res = asymmetric.solve(p)
    e = asymmetric.energy_budget(res)
    A_s = res.R_m**2 - res.R**2
    kin_circle = math.pi * p.rho_s * res.R**2 * res.Rdot**2 * np.log(np.sqrt(res.R**2 + A_s) / res.R)
    wrong = kin_circle + e["internal"] + e["work"]
    assert np.max(np.abs(wrong - wrong[0] - e["injected"])) > 1e-3 * e["injected"][-1]


def test_isothermal_gas_mass_without_leakoff():
    """Isothermal, no leak-off: gas mass P A_c/(R_g T0) = m0 + Q_E min(t, t_inj)/h_I."""
    p = load_case("N4").params.replace(leak="none", thermo="isothermal", rtol=1e-10, atol=1e-14, t_end_star=1.5)
    res = asymmetric.solve(p)
    m = asymmetric.gas_mass(res)
    m0 = p.P0 * math.pi * p.R0**2 / p.RgT0
    expect = m0 + p.Q_E * np.minimum(res.t, p.t_injection) / p.h_I
    assert np.max(np.abs(m - expect)) < 1e-7 * expect[-1]


def test_outline_is_mirror_symmetric_and_grows_towards_the_surface(n1):
    res = asymmetric.solve(n1)
    R = res.extra["R_dir"]
    n = n1.n_dir
    assert np.max(np.abs(R[:, 1:] - R[:, :0:-1])) < 1e-9 * R.max()  # R(theta) = R(2 pi - theta)
    assert R[-1, n // 2] > 1.5 * R[-1, 0]  # theta = pi (thin top ring) outruns theta = 0
    # R_eff = sqrt(A_c/pi) with the trapezoid area
    A = 0.5 * (2 * math.pi / n) * np.sum(R**2, axis=1)
    assert np.allclose(res.R, np.sqrt(A / math.pi), rtol=1e-14)


def test_collapse_of_the_thin_top_ring_stops_the_run():
    """N23: after the injection the over-expanded cavity (P* ~ 0.3) collapses at the top (theta = pi)
    near t* = 3.92: the run stops there with status 1 and says so, keeping what was computed."""
    p = load_case("N23").params
    res = asymmetric.solve(p.replace(n_dir=16))
    assert res.status == 1 and res.success
    assert "theta = 3.142" in res.message and "R0" in res.message
    t_c = res.t_events["collapse"][0] / p.t_c
    assert 3.8 < t_c < 4.0 and res.t_star[-1] <= t_c
    assert res.P_star.min() < 0.5
    top, bottom = res.extra["R_dir"][-1, 8], res.extra["R_dir"][-1, 0]
    assert top < bottom and res.extra["Rdot_dir"][-1, 8] < 0


def test_effective_quantities_satisfy_eq_37(n1):
    """(R_eff, R_eff', u_eff) satisfy the symmetric pressure equation 3.7 exactly, and R_eff' = dR_eff/dt."""
    p = n1.replace(n_dir=16)
    res = asymmetric.solve(p)
    sysm = asymmetric.PerDirectionSystem(p, res.extra["R_m0_dir"])
    for k in (50, 150, 300):
        y = np.concatenate([res.extra["R_dir"][k], res.extra["Rdot_dir"][k], [res.P[k]]])
        dP = sysm.rhs(res.t[k], y, p.Q_E)[-1]
        lhs = math.pi * res.R[k] ** 2 * dP + 2 * math.pi * p.gamma * res.P[k] * res.R[k] * (res.Rdot[k] + res.u_l[k])
        assert lhs == pytest.approx((p.gamma - 1.0) * p.Q_E, rel=1e-9)
    k = np.arange(100, 300)
    fd = (res.R[k + 1] - res.R[k - 1]) / (res.t[k + 1] - res.t[k - 1])
    assert np.max(np.abs(fd / res.Rdot[k] - 1.0)) < 1e-3


# ----------------------------------------------------------------------------- directions
@pytest.mark.parametrize("cid", ["N1", "N4", "N7"])
def test_direction_convergence(cid):
    """R_eff at t* = 1 changes by < 0.5 % from N = 64 to 128 (issue); the trapezoid rule on the smooth
    periodic outline is spectral, so N = 8 -> 16 -> 32 must fall fast and 64 vs 128 sits at solver level."""
    p = load_case(cid).params
    v = {n: asymmetric.solve(p.replace(n_dir=n)).R_star[-1] for n in (8, 16, 32, 64, 128)}
    err = {n: abs(v[n] / v[128] - 1.0) for n in (8, 16, 32, 64)}
    assert err[64] < 5e-3
    assert err[64] < 1e-7
    assert err[16] < 0.1 * err[8] and err[32] < 0.1 * err[16]


# ----------------------------------------------------------------------------- leak-off per direction
def _snapshot(cid, k_frac=0.02, **kw):
    p = load_case(cid).params.replace(**kw)
    res = asymmetric.solve(p)
    k = int(np.argmax(res.t_star >= k_frac))
    return p, res.extra["R_dir"][k], res.extra["R_m_dir"][k], res.P[k]


def _root_317(p, R, R_m, P, rho):
    """Solve eq. 3.17 numerically: int_R^Rm (1 + beta Re*(u R/r)) (mu/K) u R/r dr = P - P0."""
    K, mu = p.K_KC, p.mu_g
    b0 = BETA * rho * p.d_p / (mu * (1 - p.alpha_g))

    def F(u):
        f = lambda r: (1.0 + b0 * abs(u * R / r)) * mu / K * u * R / r
        val, _ = quad(f, R, R_m, epsabs=0.0, epsrel=1e-13, limit=200)
        return val - (P - p.P0)

    u_darcy = K * (P - p.P0) / (mu * R * math.log(R_m / R))
    lo, hi = sorted((0.0, 1.01 * u_darcy))
    return brentq(F, lo, hi, xtol=1e-300, rtol=1e-14, maxiter=500)


@pytest.mark.parametrize("re_density", ["ambient", "local"])
def test_eq317_closed_form_matches_root_find(re_density):
    p, R, R_m, P = _snapshot("N7", re_density=re_density)
    rho = symmetric.reynolds_density(p, P)
    u = asymmetric.leak_velocity_dir(p, R, R_m, P)
    assert np.array_equal(u, leakoff.ergun_317(R, R_m, P, p.P0, p.K_KC, p.mu_g, rho, p.d_p, p.alpha_g))
    b0 = BETA * rho * p.d_p / (p.mu_g * (1 - p.alpha_g))
    assert np.max(b0 * np.abs(u)) > 10.0  # strongly non-Darcy: the quadratic term matters
    for i in range(0, R.size, 4):
        ref = _root_317(p, R[i], R_m[i], P, rho)
        assert abs(u[i] / ref - 1.0) < 1e-10


def test_eq314_closed_form_matches_root_find():
    p, R, R_m, P = _snapshot("N7", leak_dir="eq314")
    rho = symmetric.reynolds_density(p, P)
    u = asymmetric.leak_velocity_dir(p, R, R_m, P)
    S = leakoff.darcy_313(R, R_m, P, p.P0, p.K_KC, p.mu_g)
    c = leakoff.average_velocity_factor(R, R_m)
    for i in range(R.size):
        F = lambda v: (1.0 + leakoff.reynolds_star(c[i] * v, rho, p.d_p, p.mu_g, p.alpha_g) * BETA) * v - S[i]
        ref = brentq(F, 0.0, 1.01 * S[i], xtol=1e-300, rtol=1e-14, maxiter=500)
        assert abs(u[i] / ref - 1.0) < 1e-10
    assert np.max(np.abs(u / S - 1.0)) > 0.5  # far from the Darcy limit


def test_leak_dispatch():
    p, R, R_m, P = _snapshot("N4")
    assert np.all(asymmetric.leak_velocity_dir(p.replace(leak="none"), R, R_m, P) == 0.0)
    K, mu = p.K_KC, p.mu_g
    darcy317 = K * (P - p.P0) / (mu * R * np.log(R_m / R))
    assert np.allclose(asymmetric.leak_velocity_dir(p.replace(leak="darcy"), R, R_m, P), darcy317, rtol=1e-13)
    assert np.allclose(asymmetric.leak_velocity_dir(p.replace(leak="darcy", leak_dir="eq314"), R, R_m, P),
                       leakoff.darcy_313(R, R_m, P, p.P0, K, mu), rtol=1e-13)


@pytest.mark.parametrize("leak_dir,thermo", [("eq317", "adiabatic"), ("eq314", "isothermal")])
def test_analytic_jacobian_matches_finite_differences(leak_dir, thermo):
    p = load_case("N4").params.replace(leak_dir=leak_dir, thermo=thermo, n_dir=12)
    res = asymmetric.solve(p)
    k = int(np.argmax(res.t_star >= 0.3))
    y = np.concatenate([res.extra["R_dir"][k], res.extra["Rdot_dir"][k], [res.P[k]]])
    sysm = asymmetric.PerDirectionSystem(p, asymmetric.paper_outer_radius(asymmetric.directions(12), p.D_b))
    J = sysm.jac(0.0, y, p.Q_E)
    Jfd = np.empty_like(J)
    for j in range(y.size):
        h = 1e-6 * (abs(y[j]) + 1e-3)
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        Jfd[:, j] = (sysm.rhs(0, yp, p.Q_E) - sysm.rhs(0, ym, p.Q_E)) / (2 * h)
    scale = np.abs(Jfd).max(axis=1, keepdims=True)
    assert np.max(np.abs(J - Jfd) / scale) < 1e-5


def test_second_stiff_method_agrees_with_default(n1):
    """BDF and the default LSODA, two independent stiff integrators, give the same trajectory."""
    a = asymmetric.solve(n1.replace(n_dir=16))
    b = asymmetric.solve(n1.replace(n_dir=16, method="BDF"))
    assert abs(a.R[-1] / b.R[-1] - 1.0) < 1e-5 and abs(a.P[-1] / b.P[-1] - 1.0) < 1e-5


# ----------------------------------------------------------------------------- inputs
def test_bad_inputs_raise_one_line_errors(n1):
    with pytest.raises(CavityInputError, match="D_b is unset"):
        asymmetric.solve(load_case("S1").params)
    with pytest.raises(CavityInputError, match="not available in the asymmetric model"):
        asymmetric.solve(n1.replace(leak="resolved"))
    with pytest.raises(CavityInputError, match="R_m0"):
        asymmetric.solve(n1, outer_radius=lambda th: n1.R0 * (1 + np.cos(th)))
    with pytest.raises(CavityInputError, match="n_dir"):
        n1.replace(n_dir=7)


# ----------------------------------------------------------------------------- CLI
ASYM_COLUMNS = ["t_s", "R_eff_m", "Rdot_cavity_m_s", "P_cavity_Pa", "u_leak_m_s", "R_outer_m", "t_star", "R_eff_star",
                "P_star", "u_star"]
SYM_COLUMNS = ["t_s", "R_cavity_m", "Rdot_cavity_m_s", "P_cavity_Pa", "u_leak_m_s", "R_outer_m", "t_star", "R_star",
               "P_star", "u_star"]


def test_cli_run_asymmetric_writes_timeseries_and_outline(tmp_path, capsys):
    out = tmp_path / "n4"
    assert main(["run", "N4", "--model", "asymmetric", "--set", "n_dir=16", "--set", "n_out=50",
                 "--out", str(out), "--plot"]) == 0
    ts = read_csv(out / "timeseries.csv")
    assert list(ts) == ASYM_COLUMNS
    ol = read_csv(out / "outline.csv")
    assert list(ol) == ["t_s", "theta_rad", "R_cavity_m", "R_outer_m"]
    n_t = ts["t_s"].size
    assert ol["t_s"].size == 16 * n_t
    R = ol["R_cavity_m"].reshape(n_t, 16)
    assert np.allclose(ol["t_s"].reshape(n_t, 16)[:, 0], ts["t_s"], rtol=0, atol=0)
    assert np.allclose(ol["theta_rad"][:16], 2 * np.pi * np.arange(16) / 16)
    R_eff = np.sqrt(0.5 * (2 * np.pi / 16) * np.sum(R**2, axis=1) / np.pi)
    assert np.allclose(R_eff, ts["R_eff_m"], rtol=1e-14)
    assert np.allclose(ts["R_eff_star"], ts["R_eff_m"] / 0.064, rtol=1e-14)
    for f in ("outline.png", "radius.png", "summary.json"):
        assert (out / f).is_file()


def test_symmetric_columns():
    res = symmetric.solve(load_case("S4").params.replace(n_out=10))
    assert list(res.columns()) == SYM_COLUMNS


@pytest.mark.parametrize("argv,needle", [
    (["run", "N4", "--model", "asymmetric", "--set", "n_dir=7"], "n_dir"),
    (["run", "N4", "--model", "asymmetric", "--set", "delta=0"], "delta"),
    (["run", "N4", "--model", "asymmetric", "--set", "leak=transient"], "leak"),
    (["run", "S4", "--model", "asymmetric"], "D_b"),
    (["run", "N4", "--model", "asymetric"], "unknown model"),
])
def test_cli_bad_input_exit_2(bad_input, argv, needle):
    bad_input(argv, needle)
