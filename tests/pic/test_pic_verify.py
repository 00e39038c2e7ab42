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
    assert r["passed"] and r["floor_hits"] == 0


def test_sod_same_numbers_along_x_and_y(sod):
    np.testing.assert_allclose(sod["x"]["l1_errors"], sod["y"]["l1_errors"], rtol=1e-12)
    np.testing.assert_allclose(sod["x"]["profile"]["rho"], sod["y"]["profile"]["rho"], rtol=1e-12)
    np.testing.assert_allclose(sod["x"]["profile"]["u"], sod["y"]["profile"]["u"], atol=1e-12)


def test_smooth_second_order():
    r = verify.run("smooth")
    assert r["order"] >= 1.8 and r["finest_pair_order"] >= 1.8
    assert r["passed"]


def test_blast2d_profiles_agree_and_converge():
    r = verify.run("blast2d")
    fine, coarse = r["errors"], r["errors_half"]
    assert r["cells"] == [50, 100]
    for k in fine:
        assert fine[k] <= blast_tol(100)
        assert coarse[k] <= blast_tol(50)
        assert fine[k] < coarse[k]                       # shrinks under refinement
    assert fine["x_axis"] == pytest.approx(fine["y_axis"], rel=1e-10)
    assert r["passed"]


def test_quiescent_bed_stays_at_rest():
    r = verify.run("quiescent-bed")
    assert r["n_steps"] == 1000
    assert r["error"] < 1e-10 and r["passed"]


def test_conservation_round_off():
    r = verify.run("conservation")
    assert r["mass_rel_err"] < 1e-12 and r["energy_rel_err"] < 1e-12 and r["passed"]
    assert r["n_steps"] > 50


def test_injection_exact_totals():
    r = verify.run("injection")
    assert r["mass_rel_err"] < 1e-12 and r["energy_rel_err"] < 1e-12 and r["passed"]
    # the injected energy is visible: E grows by Q_E t_inj = 33.6 J/m
    prof = r["profile"]
    assert prof["energy"][-1] - prof["energy"][0] == pytest.approx(5.6e4 * 0.6e-3, rel=1e-9)


def test_packed_bed_matches_ergun():
    r = verify.run("packed-bed")
    assert r["error"] < 0.02 and r["passed"]
    assert r["mass_flux_spread"] < 1e-3
    # with the pure Ergun law only the discretisation error remains (second order, smooth profile)
    assert r["error_pure_ergun_law"] < 1e-4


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
