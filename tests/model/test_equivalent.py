"""The equivalent-circle model (section 4.2, eq. 4.3): the symmetric model with R_m0 = delta D_b,
Pi numbers and R* with L = D_b, and its agreement with the per-direction model where the paper says so."""

import json

import numpy as np
import pytest

from cavitypde.cases import load_case
from cavitypde.cli.main import main
from cavitypde.errors import CavityInputError
from cavitypde.io.output import read_csv
from cavitypde.model import asymmetric, equivalent, solve, symmetric


@pytest.mark.parametrize("delta", [2.0, 3.5])
def test_equivalent_is_symmetric_model_with_outer_radius_delta_Db(delta):
    p = load_case("N4").params.replace(delta=delta)
    re = equivalent.solve(p)
    rs = symmetric.solve(p.replace(R_m0=delta * p.D_b))
    assert re.model == "equivalent" and re.success
    assert re.params.R_m0 == delta * p.D_b and re.params.D_b == p.D_b
    assert np.array_equal(re.R, rs.R) and np.array_equal(re.P, rs.P)
    assert np.array_equal(re.R, solve(p, model="equivalent").R)  # the dispatcher


def test_delta_is_used():
    p = load_case("N4").params
    a, b = equivalent.solve(p), equivalent.solve(p.replace(delta=3.0))
    assert abs(a.R[-1] / b.R[-1] - 1.0) > 1e-2


@pytest.mark.parametrize("cid", ["N1", "N5", "N12"])
def test_dimensionless_numbers_and_radius_use_Db(cid):
    p = load_case(cid).params
    re = equivalent.solve(p)
    D_b = p.D_b
    assert re.params.L == D_b
    assert re.params.pis["Pi2"] == pytest.approx(p.E_T / (p.P0 * D_b**2), rel=1e-14)
    assert re.params.pis == p.pis  # unchanged by R_m0 = delta D_b
    assert np.allclose(re.R_star, re.R / D_b, rtol=1e-15)
    assert np.allclose(re.u_star, re.u_l * p.t_c / D_b, rtol=1e-15)


def test_N1_Pi1_is_the_papers():
    assert load_case("N1").params.pis["Pi1"] == pytest.approx(651.0, abs=0.5)


def test_equivalent_matches_per_direction_for_N1():
    """For the experiment's case N1 (large Pi1, thin rings everywhere) the two models agree closely."""
    p = load_case("N1").params
    a = asymmetric.effective_radius_at(asymmetric.solve(p), 1.0)
    e = asymmetric.effective_radius_at(equivalent.solve(p), 1.0)
    assert abs(e / a - 1.0) < 0.01


def test_adiabatic_and_isothermal_close_for_buried_case():
    """Paper section 4.2: adiabatic vs isothermal makes little difference to R_eff (N1, t* = 1)."""
    p = load_case("N1").params
    a = equivalent.solve(p).R[-1]
    b = equivalent.solve(p.replace(thermo="isothermal")).R[-1]
    assert 0 < abs(a / b - 1.0) < 0.05


def test_bad_inputs():
    with pytest.raises(CavityInputError, match="D_b is unset"):
        equivalent.solve(load_case("S1").params)
    p = load_case("N1").params
    with pytest.raises(CavityInputError, match="delta"):
        p.replace(delta=0.0)
    with pytest.raises(CavityInputError, match="delta \\* D_b"):
        equivalent.solve(p.replace(delta=0.05))


def test_cli_run_equivalent(tmp_path, capsys):
    out = tmp_path / "n4e"
    assert main(["run", "N4", "--model", "equivalent", "--set", "n_out=40", "--out", str(out)]) == 0
    ts = read_csv(out / "timeseries.csv")
    assert "R_cavity_m" in ts and "R_eff_m" not in ts
    assert np.allclose(ts["R_star"], ts["R_cavity_m"] / 0.064, rtol=1e-14)
    s = json.loads((out / "summary.json").read_text())
    assert s["model"] == "equivalent"
    assert s["derived"]["L_m"] == 0.064
    assert s["parameters"]["R_m0"] == pytest.approx(0.128)
    assert s["derived"]["Pi2"] == pytest.approx(5.6e3 / (1e5 * 0.064**2), rel=1e-12)


@pytest.mark.parametrize("value", ["0", "-1.5"])
def test_cli_delta_not_positive_exit_2(tmp_path, capsys, value):
    out = tmp_path / "bad"
    assert main(["run", "N4", "--model", "equivalent", "--set", f"delta={value}", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "delta" in err
    assert not out.exists() and not any(tmp_path.iterdir())
