"""``cavitypde keys`` / ``run --list-keys`` generated from Params; summary.json from the solver's state;
the dispatcher :func:`cavitypde.drivers.solve_case`."""

import dataclasses
import json

import numpy as np
import pytest

from cavitypde.cases import load_case, parameter_table
from cavitypde.cli.main import main
from cavitypde.cli.run import summary
from cavitypde.drivers import model_for, solve_case
from cavitypde.errors import CavityInputError
from cavitypde.params import Params


def test_every_field_listed_with_unit_default_range(capsys):
    fields = [f.name for f in dataclasses.fields(Params)]
    rows = {r["key"]: r for r in parameter_table()}
    assert list(rows) == fields
    for name, r in rows.items():
        assert r["meaning"], name                      # from the Attributes section of Params.__doc__
        assert r["accepted"], name                     # from the validator's own message
    for name in ("Q_E", "d_p", "R_m0", "D_b", "alpha_g", "gamma", "leak", "thermo", "n_out", "n_dir", "rtol", "atol"):
        assert rows[name]["accepted"] != "any", name
    assert rows["Q_E"]["unit"] == "J m^-1 s^-1" and rows["d_p"]["unit"] == "m"
    assert rows["alpha_g"]["accepted"] == "0 < alpha_g < 1" and rows["alpha_g"]["default"] == "0.4"
    assert "darcy" in rows["leak"]["accepted"]
    assert main(["run", "--list-keys"]) == 0
    txt = capsys.readouterr().out
    assert main(["keys", "--json"]) == 0
    assert [r["key"] for r in json.loads(capsys.readouterr().out)] == fields
    listed = [ln.split()[0] for ln in txt.splitlines()[1:] if ln and not ln.startswith(" ")]
    assert listed == fields


def test_missing_case_is_one_line(capsys):
    assert main(["run"]) == 2
    assert "case is missing" in capsys.readouterr().err


def test_summary_peak_from_solver_extrema_and_end_from_last_point():
    """summary.json takes the peaks from ``res.extrema`` (every accepted step, filled by the model), never
    from the output samples, and ``final`` from the solver's last point.  (The n_out=2 case -- peak P* of
    S1 1.884, not the sampled 1.133 -- is the model's test: it needs the model's output grid and extrema.)"""
    case = load_case("S1", n_out=40)
    res = solve_case(case.params)
    res.extrema = {"P_max_Pa": 1.884e5, "t_P_max_s": 1.5e-3, "P_min_Pa": 0.95e5, "t_P_min_s": 0.02,
                   "R_max_m": 0.0716, "t_R_max_s": 0.1}
    s = summary(case, res)
    assert s["peak_P_star"] == pytest.approx(1.884) and s["extrema"]["source"].startswith("solver")
    assert s["extrema"]["R_max_star"] == pytest.approx(0.0716 / 0.032)
    assert s["final"]["t_s"] == res.t[-1] and s["final"]["P_cavity_Pa"] == res.P[-1]
    del res.extrema
    s = summary(case, res)
    assert s["extrema"]["source"].startswith("output samples") and s["peak_P_star"] == pytest.approx(res.P_star.max())


def _result(n):
    res = solve_case(load_case("S1", t_end_star=0.05).params)
    for k in ("t", "R", "Rdot", "P", "u_l", "R_m"):
        setattr(res, k, getattr(res, k)[:n])
    res.status, res.message = -1, "symmetric model failed at t = 0 s (t* = 0): test"
    if hasattr(res, "extrema"):
        res.extrema = {}
    return res


@pytest.mark.parametrize("n", [0, 1])
def test_summary_of_a_result_with_0_or_1_points(n, tmp_path):
    case = load_case("S1")
    res = _result(n)
    s = summary(case, res)
    assert (s["final"] is None) == (n == 0)
    assert s["solver"]["n_output_points"] == n and not s["solver"]["success"]
    json.dumps(s)


def test_solver_failure_before_first_output_exits_3_and_keeps_files(tmp_path, monkeypatch, capsys):
    import cavitypde.cli.run as run_mod

    monkeypatch.setattr(run_mod, "solve_case", lambda p, m, progress=None: _result(0))
    out = tmp_path / "o"
    assert main(["run", "S1", "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "solver failure" in err and err.count("\n") == 1
    assert (out / "summary.json").is_file() and (out / "timeseries.csv").is_file()


def test_model_follows_geometry():
    assert model_for(load_case("S3").params) == "symmetric"
    assert model_for(load_case("N3").params) == "asymmetric"
    assert model_for(load_case("N3").params, "equivalent") == "equivalent"
    with pytest.raises(CavityInputError, match="unknown model"):
        model_for(load_case("N3").params, "round")


def test_porous_leaks_need_the_symmetric_model():
    with pytest.raises(CavityInputError, match="needs the symmetric model"):
        solve_case(load_case("N1", leak="resolved").params)


def test_resolved_leak_dispatch_matches_the_resolved_law():
    """leak=resolved through the dispatcher: the reported u_l is the exact steady ring leak-off."""
    from cavitypde.porous.resolved import resolved_leakoff

    p = load_case("S1", leak="resolved", t_end_star=0.02, n_out=20).params
    res = solve_case(p)
    assert res.success and res.model == "symmetric"
    u = np.array([resolved_leakoff(p, R, Rm, P) for R, Rm, P in zip(res.R, res.R_m, res.P)])
    np.testing.assert_allclose(res.u_l, u, rtol=1e-10)
