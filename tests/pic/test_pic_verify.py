"""Every verification problem at its default size, asserting what issue 4 asks for."""

import numpy as np
import pytest

from cavitypde import verify
from cavitypde.verify.blast2d import tolerance as blast_tol


@pytest.fixture(scope="module")
def sod():
    return {ax: verify.run(f"sod-{ax}") for ax in ("x", "y")}


@pytest.mark.parametrize("ax", ["x", "y"])
def test_sod_converges_with_order(sod, ax):
    r = sod[ax]
    e = r["l1_errors"]
    assert r["cells"] == [100, 200, 400, 800]
    assert all(a > b for a, b in zip(e, e[1:]))          # decreasing under refinement
    assert r["order"] >= 0.75
    # minmod MUSCL-HLLC: about 2.4e-3 at 400 cells (issue 4); 25 % margin
    assert e[2] < 3.0e-3
    assert r["passed"] and r["floor_hits"] == 0 and r["status"] == 0
    # u and p: below (sum of their jumps across shock and rarefaction) x 2 h, first order
    assert r["l1_errors_u"][2] <= r["tolerance_u"] == pytest.approx(2 * 2 * 0.92745 / 400, rel=1e-4)
    assert r["l1_errors_p"][2] <= r["tolerance_p"] == pytest.approx(2 * (1 - 0.1) / 400, rel=1e-12)
    assert r["order_u"] >= 0.75 and r["order_p"] >= 0.75


def test_sod_same_numbers_along_x_and_y(sod):
    np.testing.assert_allclose(sod["x"]["l1_errors"], sod["y"]["l1_errors"], rtol=1e-12)
    np.testing.assert_allclose(sod["x"]["profile"]["rho"], sod["y"]["profile"]["rho"], rtol=1e-12)
    np.testing.assert_allclose(sod["x"]["profile"]["u"], sod["y"]["profile"]["u"], atol=1e-12)


def test_smooth_second_order():
    r = verify.run("smooth")
    assert r["order"] >= 1.8 and r["finest_pair_order"] >= 1.8
    # the default scheme (minmod, RK2): >= 1.5, see verify/smooth.py for the floor
    assert r["cells_minmod_rk2"] == [32, 64] and r["order_minmod_rk2"] >= 1.5
    assert r["passed"] and r["status"] == 0


def test_blast2d_profiles_agree_and_converge():
    r = verify.run("blast2d")
    fine, coarse = r["errors"], r["errors_half"]
    assert r["cells"] == [50, 100]
    for k in fine:
        assert fine[k] <= blast_tol(100)
        assert coarse[k] <= blast_tol(50)
        assert fine[k] < coarse[k]                       # shrinks under refinement
    assert fine["x_axis"] == pytest.approx(fine["y_axis"], rel=1e-10)
    assert r["passed"] and r["status"] == 0


def test_quiescent_bed_stays_at_rest():
    r = verify.run("quiescent-bed")
    assert r["n_steps"] == 1000
    assert r["error"] < 1e-10 and r["passed"]


def test_conservation_round_off():
    r = verify.run("conservation")
    assert r["mass_rel_err"] < 1e-12 and r["energy_rel_err"] < 1e-12 and r["passed"]
    assert r["n_steps"] > 50 and r["status"] == 0


def test_injection_exact_totals():
    r = verify.run("injection")
    assert r["mass_rel_err"] < 1e-12 and r["energy_rel_err"] < 1e-12 and r["passed"]
    # the injected energy is visible: E grows by Q_E t_inj = 35.28 J/m (t_inj = 0.63 ms, between
    # output times, so the cut of the step at t_inj is exercised)
    prof = r["profile"]
    assert prof["energy"][-1] - prof["energy"][0] == pytest.approx(5.6e4 * 0.63e-3, rel=1e-9)
    assert r["h_I"] == pytest.approx(3.5 * 1e5 / 1.18, rel=1e-14)
    assert r["status"] == 0


def test_packed_bed_matches_ergun():
    r = verify.run("packed-bed")
    assert r["error"] < 0.02 and r["passed"]
    assert r["mass_flux_spread"] < 1e-3
    # pure Ergun law against the local balance: only the discretisation error remains, second order
    # on a profile of scale L = x_b - x_a (the bed less 2 cells each side): <= (h/L)^2
    assert r["error_pure_ergun_law_local"] <= (0.01 / 0.46) ** 2
    # large drop (inlet 1.5e5 Pa): incompressible Ergun is > 10 % off, the compressible one < 2 %
    high = r["high"]
    assert high["error_incompressible"] > 0.10
    assert high["error"] < 0.02 and high["mass_flux_spread"] < 0.02
    assert r["status"] == 0


def test_verify_runs_have_a_step_budget():
    """Each run gets max_steps = 20 x its expected step count (t_end over the initial CFL step), so
    a broken scheme ends with status -1 (a failure) instead of hanging the suite."""
    import math

    from cavitypde.pic.params import GasParams
    from cavitypde.verify.common import budget

    pr = GasParams(nx=50, ny=1, lx=1.0, ly=0.02, bc="wall", p_far=1.0, rho_far=1.0)
    W = np.zeros((4, 50, 1))
    W[0], W[3] = 1.0, 1.0
    b = budget(pr, W, 0.2)
    assert b.max_steps == 20 * math.ceil(0.2 / (0.5 / (math.sqrt(1.4) * 50)))
    from cavitypde.pic.gas import solve

    fast = W.copy()
    fast[1, :25] = 50.0                     # 40 x faster than the budgeted state: runs out of steps
    short = solve(b, fast, 0.2)
    assert short.status == -1 and not short.success


def test_registry_is_extensible():
    calls = []

    def fake(cells=None):
        calls.append(cells)
        return {"name": "fake", "error": 1.0, "tolerance": 2.0, "passed": True, "metric": "m",
                "profile": {"a": [1.0]}, "plot": []}

    verify.register("fake-test", fake)
    try:
        assert verify.run("fake-test", 7)["passed"] and calls == [7]
    finally:
        verify.PROBLEMS.pop("fake-test")
