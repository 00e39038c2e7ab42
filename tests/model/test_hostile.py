"""Hostile inputs of the closed model: refused up front, or ended with a status and a where/when message
within seconds; true extrema and end state from the solver; leak-off options; progress; nfev budgets.

Each test here failed before the fix it pins (the audit of the closed model: tracebacks, hangs and
silently wrong answers)."""

import math
import time

import numpy as np
import pytest

from cavitypde.cases import load_case
from cavitypde.errors import CavityInputError
from cavitypde.model import asymmetric, equivalent, solve, symmetric
from cavitypde.params import Params


# ----------------------------------------------------------------------------- refused up front
@pytest.mark.parametrize("field, value, needle", [
    ("rtol", 0.09, "rtol"),                 # accepted before, moved t_cr* of S1 tenfold
    ("rtol", 1e-16, "rtol"),
    ("atol", 1e-300, "atol"),
    ("t_end_star", 1e300, "t_end_star"),    # --t-end 1e300 spent minutes in the event loop
    ("t_end_star", 1e-300, "t_end_star"),   # step budget spent before an end of 1e-301 s
    ("t_inj", 1e-300, "t_inj"),             # step budget spent at t = 0
    ("rho_s", 1e-300, "rho_s"),             # ZeroDivisionError in the radius equation
    ("R0", 1e-300, "R0"),                   # ZeroDivisionError in ln(R_m/R)
    ("mu_g", 1e300, "mu_g"),                # Newton of the resolved leak-off did not converge
    ("t_end_star", 1e6, "t_end_star"),
    ("n_out", 10**9, "n_out"),              # MemoryError before
    ("n_dir", 10**6, "n_dir"),
    ("Q_E", 1e-300, "Pi1"),                 # Pi1 = P0 E_T^2/(rho_s Q_E^2 L^2) overflows
    ("d_p", 1e160, "K_KC"),                 # kozeny_carman overflows (d_p^2)
    ("E_T", 1e300, "Pi1"),
    ("geometry", "round", "geometry"),
])
def test_overflowing_or_memory_sized_values_are_refused(field, value, needle):
    with pytest.raises(CavityInputError) as exc:
        load_case("S1", **{field: value})
    msg = str(exc.value)
    assert "\n" not in msg and needle in msg


def test_rtol_near_the_bound_keeps_the_critical_time():
    """The tolerance bound is where the answer stops moving: t_cr* of S1 at rtol 1e-3 is within 5 % of
    rtol 1e-8 (0.0794), while the refused rtol 0.09 moved it tenfold."""
    p = load_case("S1").params
    ref = symmetric.solve(p).t_cr_star_measured
    loose = symmetric.solve(p.replace(rtol=1e-3)).t_cr_star_measured
    assert ref == pytest.approx(0.0794, abs=5e-4)
    assert loose == pytest.approx(ref, rel=0.05)


def test_both_lengths_without_geometry_is_an_error():
    with pytest.raises(CavityInputError, match="geometry"):
        Params(Q_E=56000.0, d_p=9e-5, R_m0=0.032, D_b=0.032)


def test_symmetric_case_with_D_b_set_keeps_L_equal_R_m0():
    """S1 with D_b also set used to scale by D_b silently (L = D_b): now L follows geometry."""
    base = load_case("S1").params
    p = load_case("S1", D_b=0.05).params
    assert p.geometry == "symmetric" and p.L == 0.032
    assert p.pis == base.pis
    a, b = symmetric.solve(base.replace(n_out=20)), symmetric.solve(p.replace(n_out=20))
    assert np.array_equal(a.R_star, b.R_star)


def test_buried_case_runs_with_the_default_model():
    p = load_case("N4", n_dir=16, n_out=20).params
    assert p.geometry == "buried"
    r = solve(p)
    assert r.model == "asymmetric" and r.success


def test_n_out_times_n_dir_bounded_by_memory():
    with pytest.raises(CavityInputError, match="n_out"):
        asymmetric.solve(load_case("N1", n_out=10**6, n_dir=1024).params)


# ----------------------------------------------------------------------------- ends within seconds
def test_per_direction_step_collapse_ends_with_a_message():
    """alpha_g = 0.999999 (a leak-off 1e12 times stronger) hung the per-direction model: no budget."""
    p = load_case("N1", alpha_g=0.999999, n_dir=16).params
    t0 = time.monotonic()
    r = asymmetric.solve(p, max_steps=300)
    assert time.monotonic() - t0 < 30
    assert r.status == -1 and "step budget of 300 steps" in r.message and "t* = " in r.message
    assert r.t.size >= 2 and r.t[0] == 0.0
    assert r.columns()["t_s"].size == r.t.size


def test_default_per_direction_budget_has_headroom_over_the_library():
    """N1-N25 take at most ~520 steps; the default budget is 5000 (a collapse ends in seconds)."""
    assert asymmetric.MAX_STEPS_PER_DIRECTION == 5000
    r = asymmetric.solve(load_case("N25").params)
    assert r.success and r.n_steps < asymmetric.MAX_STEPS_PER_DIRECTION / 5


def test_end_time_at_the_bound_finishes():
    """t_end_star = 1e3 (the upper bound) finishes in well under the step budget."""
    r = symmetric.solve(load_case("S7", t_end_star=1e3, n_out=50).params)
    assert r.success and r.n_steps < 2000
    assert r.t[-1] == pytest.approx(1e3 * r.params.t_c, rel=1e-14)
    assert np.any(np.isclose(r.t, r.params.t_injection, rtol=0, atol=0))   # injection end kept


def test_smallest_atol_finishes():
    r = symmetric.solve(load_case("S1", atol=1e-20, rtol=1e-13, n_out=20).params)
    assert r.success and r.n_steps < 5000


# ----------------------------------------------------------------------------- true extrema and end state
def test_two_output_points_report_the_true_peak_and_end():
    """--set n_out=2 reported t* = 1e-4 as the end and peak P* 1.133 instead of 1.884 (S1)."""
    r = symmetric.solve(load_case("S1", n_out=2).params)
    assert list(r.t_star) == [0.0, 1.0]
    # the S1 peak of docs/model.md (1.884), which a 400-point grid and this 2-point one both give
    assert r.peak_P_star == pytest.approx(1.8836, abs=1e-4)
    full = symmetric.solve(load_case("S1").params)
    for k in ("P_max_Pa", "P_min_Pa", "R_max_m"):
        assert r.extrema[k] == pytest.approx(full.extrema[k], rel=1e-12)
    for k in ("t_P_max_s", "t_P_min_s", "t_R_max_s"):  # a flat extremum fixes its time to ~sqrt(eps)
        assert r.extrema[k] == pytest.approx(full.extrema[k], rel=1e-6)
    assert r.final()["t_star"] == 1.0 and r.final()["R_star"] == pytest.approx(full.R_star[-1], rel=1e-12)


def test_extrema_are_not_below_a_fine_sampling_of_the_run():
    """The refined extrema are at least those of a 20001-point output grid, and within 1e-7 of them
    (the grid's spacing, 4.6e-4 relative, misses a quadratic peak by up to ~1e-7)."""
    r = symmetric.solve(load_case("S2", n_out=20001).params)
    coarse = symmetric.solve(load_case("S2", n_out=10).params)
    assert coarse.extrema["P_max_Pa"] >= r.P.max() * (1 - 1e-12)
    assert coarse.extrema["P_min_Pa"] <= r.P.min() * (1 + 1e-12)
    assert coarse.extrema["P_max_Pa"] == pytest.approx(r.P.max(), rel=1e-7)
    assert coarse.extrema["P_min_Pa"] == pytest.approx(r.P.min(), rel=1e-7)
    assert coarse.extrema["R_max_m"] == pytest.approx(r.R.max(), rel=1e-12)


def test_output_grid_holds_zero_injection_end_and_end():
    p = load_case("S3", t_end_star=2.0, n_out=5).params
    r = symmetric.solve(p)
    assert r.t[0] == 0.0 and p.t_injection in r.t and r.t[-1] == pytest.approx(2.0 * p.t_c, rel=1e-15)


def test_collapse_before_the_first_output_point():
    """N23 collapses at t* = 3.92 < t_end* = 4: with n_out = 2 no output point lies between t_inj and
    the collapse (a crash before); the grid is 0, t_inj and the collapse time."""
    p = load_case("N23", n_out=2).params
    r = asymmetric.solve(p)
    assert r.status == 1 and "stopped at t = " in r.message
    assert list(r.t[:2]) == [0.0, p.t_injection] and r.t_star[-1] == pytest.approx(3.924, abs=1e-3)
    assert r.t_events["collapse"][0] == r.t[-1]
    cols = r.columns()
    assert all(v.size == 3 for v in cols.values())
    assert r.extra["csv"]["outline.csv"]["t_s"].size == 3 * p.n_dir


def test_failure_before_the_first_output_point():
    """A failure on the first step leaves one point (t = 0): columns/final/extrema still work."""
    p = load_case("S1", leak="resolved").params
    r = symmetric.solve(p, leak_velocity=lambda R, R_m, P: float("nan"))
    assert r.status == -1 and "non-finite state" in r.message and "failed at t = " in r.message
    assert r.t.size == 1 and r.t[0] == 0.0
    assert r.final()["P_Pa"] == p.P0 and r.extrema["P_max_Pa"] == p.P0
    assert all(v.size == 1 for v in r.columns().values())


def test_ergun_leakoff_does_not_underflow_for_tiny_viscosity():
    """mu_g = 1e-200: S and b both ~1/mu, the root ~ sqrt(S/b) is finite; it used to be exactly 0."""
    p = load_case("S1", mu_g=1e-200).params
    R, R_m, P = 0.01, math.sqrt(0.01**2 + 0.032**2 - p.R0**2), 2.0 * p.P0
    u = float(symmetric.leak_velocity(p, R, R_m, P))
    S = p.K_KC * (P * P - p.P0**2) / (2 * p.mu_g * R * P * math.log(R_m / R))
    b = 1.75 / 150 * p.rho_g0 * p.d_p / (p.mu_g * (1 - p.alpha_g)) * (1 + R / R_m) / 2
    sqrt_Sb = math.sqrt(S) / math.sqrt(b)          # the inertia-dominated limit b|u| >> 1
    assert u > 0 and u == pytest.approx(sqrt_Sb, rel=1e-12)
    r = symmetric.solve(p.replace(n_out=20, t_end_star=0.05))
    none = symmetric.solve(p.replace(n_out=20, t_end_star=0.05, leak="none"))
    assert r.success and r.peak_P_star < 0.5 * none.peak_P_star


# ----------------------------------------------------------------------------- leak-off options
def test_transient_is_not_solved_by_the_closed_model():
    with pytest.raises(CavityInputError, match="cavitypde.drivers.solve_case"):
        symmetric.solve(load_case("S1", leak="transient").params)


def test_resolved_needs_a_leak_velocity_and_nothing_else_takes_one():
    with pytest.raises(CavityInputError, match="leak_velocity"):
        symmetric.solve(load_case("S1", leak="resolved").params)
    with pytest.raises(CavityInputError, match="leak_velocity"):
        symmetric.solve(load_case("S1").params, leak_velocity=lambda R, R_m, P: 0.0)
    with pytest.raises(CavityInputError, match="leak_velocity"):
        solve(load_case("N1").params, "asymmetric", leak_velocity=lambda R, R_m, P: 0.0)


@pytest.mark.parametrize("formulation", ["dimensional", "dimensionless"])
def test_leak_velocity_callable_drives_the_model(formulation):
    """A callable equal to the closed-form Ergun law reproduces the Ergun run (both formulations)."""
    p = load_case("S4", n_out=30).params
    ref = symmetric.solve(p, formulation=formulation)
    calls = []

    def law(R, R_m, P):
        calls.append(R)
        return float(symmetric.leak_velocity(p, R, R_m, P))

    r = symmetric.solve(p.replace(leak="resolved"), formulation=formulation, leak_velocity=law)
    assert r.success and calls and all(isinstance(x, float) for x in calls)
    np.testing.assert_allclose(r.R, ref.R, rtol=1e-6)
    np.testing.assert_allclose(r.P, ref.P, rtol=1e-6)
    np.testing.assert_allclose(r.u_l, ref.u_l, rtol=1e-5, atol=1e-9)


# ----------------------------------------------------------------------------- progress
class Recorder:
    def __init__(self):
        self.values = []

    def update(self, value, note=""):
        self.values.append(value)


@pytest.mark.parametrize("run", [
    lambda pr: symmetric.solve(load_case("S1", t_end_star=1.5, n_out=20).params, progress=pr),
    lambda pr: symmetric.solve(load_case("S1", t_end_star=1.5, n_out=20).params, formulation="dimensionless",
                               progress=pr),
    lambda pr: equivalent.solve(load_case("N4", n_out=20).params, progress=pr),
    lambda pr: asymmetric.solve(load_case("N4", n_out=20, n_dir=16).params, progress=pr),
    lambda pr: solve(load_case("N4", n_out=20, n_dir=16).params, progress=pr),
])
def test_progress_gets_the_simulated_time_once_per_step(run):
    pr = Recorder()
    r = run(pr)
    v = np.array(pr.values)
    assert r.success and v.size == r.n_steps
    assert np.all(np.diff(v) > 0) and v[-1] == pytest.approx(r.t[-1], rel=1e-14)


# ----------------------------------------------------------------------------- evaluation budgets
# Ceilings at ~2x the counts measured at the default tolerances (rtol 1e-8, atol 1e-12) with scipy
# 1.17: S1 718 / 394 steps, S7 633 / 314, N1 (N = 64) 770 / 442, N23 921 / 426 (to the collapse).
@pytest.mark.parametrize("cid, model, nfev_max, steps_max", [
    ("S1", "symmetric", 1500, 800), ("S7", "symmetric", 1300, 650),
    ("N1", "asymmetric", 1600, 900), ("N23", "asymmetric", 1900, 900),
])
def test_right_hand_side_evaluation_budget(cid, model, nfev_max, steps_max):
    r = solve(load_case(cid).params, model)
    assert r.status >= 0
    assert r.nfev < nfev_max and r.n_steps < steps_max


def test_progress_object_of_the_project_reports_plain_lines():
    """With a real :class:`cavitypde.progress.Progress` on a non-terminal stream: plain lines, the last at 100 %."""
    import io

    from cavitypde.progress import Progress

    p = load_case("S1", n_out=20).params
    buf = io.StringIO()
    pr = Progress(p.t_end_star * p.t_c, "S1", "s", stream=buf, min_interval=0.0)
    r = symmetric.solve(p, progress=pr)
    pr.close()
    lines = buf.getvalue().splitlines()
    assert r.success and 1 <= len(lines) <= r.n_steps and "\r" not in buf.getvalue()
    assert lines[-1].startswith("S1: 100%")


@pytest.mark.filterwarnings("ignore:lsoda:UserWarning")
def test_trial_state_with_negative_pressure_is_not_a_traceback():
    """Found by fuzzing: with the local Re* density a trial state P < 0 made b < 0 and math.sqrt raised
    'math domain error' out of the solver.  Now b uses |P| and the run ends with a status and message."""
    import warnings

    p = Params(Q_E=7.996954947570523, d_p=0.012879098502053299, R_m0=38.88788048620009,
               alpha_g=0.050337182522975116, mu_g=1.0535023813115251e-182, t_end_star=0.16375677694065,
               leak="ergun", thermo="isothermal", re_density="local", n_out=5, rtol=7.942473992666256e-05,
               atol=1.0596197695611652e-14)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)      # no numpy overflow chatter either
        r = symmetric.solve(p)
    assert r.status in (-1, 0, 1) and r.message and r.t[0] == 0.0
    if r.status == -1:
        assert "failed at t = " in r.message


def test_local_density_factor_uses_the_magnitude_of_P():
    from cavitypde.model import kernels

    c = symmetric.coefficients(load_case("S7", re_density="local").params)
    R, Rm = 0.01, 0.05
    lnr = math.log(Rm / R)
    S, b, u = kernels.symmetric_leak(R, Rm, lnr, -2.0e5, c)
    assert b > 0 and math.isfinite(u)
    assert kernels.symmetric_leak(R, Rm, lnr, 2.0e5, c)[1] == b
