"""The Gao et al. (2018) comparison and the least-squares calibration (`compare`, `calibrate`)."""

import json
import math

import numpy as np
import pytest

from cavitypde.cases import load_case, load_experiment
from cavitypde.cli.main import main
from cavitypde.errors import CavityInputError
from cavitypde.io.output import read_csv, write_csv
from cavitypde.model import calibrate as cal
from cavitypde.model import equivalent


@pytest.fixture(scope="module")
def gao():
    exp = load_experiment("gao2018")
    t = exp["table"]["t_ms"] * 1e-3
    R = exp["table"]["R_eff_mm"] * 1e-3
    return exp, load_case(exp["case"]).params, t, R


def test_experiment_data(gao):
    exp, p, t, R = gao
    assert exp["case"] == "N1" and exp["paper_Q_E"] == 5.6e4
    assert t.size == 24 and np.allclose(np.diff(t), 5e-3)
    assert p.D_b == 0.032 and p.t_c == pytest.approx(0.1)


# ----------------------------------------------------------------------------- prediction
def test_interpolated_prediction_is_accurate(gao):
    """The spline on the output grid agrees with a 10x finer grid to far below the data's precision."""
    _, p, t, _ = gao
    a, _ = cal.predict(p, "equivalent", t)
    b, _ = cal.predict(p.replace(n_out=8000), "equivalent", t)
    assert np.max(np.abs(a / b - 1.0)) < 1e-6


def test_onset_shift(gao):
    _, p, t, _ = gao
    t0 = 3e-3
    a, res = cal.predict(p, "equivalent", t, t0=t0)
    b = cal.interpolate_radius(res, t - t0)
    assert np.array_equal(a, b)
    c, _ = cal.predict(p, "equivalent", t[t > t0] - t0)
    assert np.max(np.abs(a[t > t0] / c - 1.0)) < 1e-6
    early = cal.predict(p, "equivalent", np.array([1e-3, 2e-3, 10e-3]), t0=t0)[0]
    assert early[0] == early[1] == p.R0 and early[2] > p.R0


def test_error_summary():
    t = np.array([0.01, 0.02, 0.03])
    e = cal.error_summary(t, np.array([1.0, 2.0, 4.0]), np.array([1.5, 1.0, 4.4]))
    assert np.allclose(e["rel_err"], [0.5, -0.5, 0.1])
    assert e["mean_rel_err_all"] == pytest.approx(1.1 / 3) and e["max_rel_err_all"] == pytest.approx(0.5)
    assert e["mean_rel_err_late"] == pytest.approx(0.3) and e["n_late"] == 2


# ----------------------------------------------------------------------------- compare CLI
def test_cli_compare_both_models(tmp_path, capsys, gao):
    _, p, t, R = gao
    out = tmp_path / "cmp"
    assert main(["compare", "gao2018", "--model", "both", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert sum(1 for line in text.splitlines() if line[:7].strip().replace(".", "").isdigit()) == 24
    tab = read_csv(out / "comparison.csv")
    assert np.allclose(tab["t_ms"], t * 1e3) and np.allclose(tab["R_eff_meas_mm"], R * 1e3)
    rep = json.loads((out / "comparison.json").read_text())
    assert (out / "comparison.png").stat().st_size > 10_000
    for m in ("asymmetric", "equivalent"):
        e = np.abs(tab[f"R_eff_{m}_mm"] / tab["R_eff_meas_mm"] - 1.0)
        r = rep["models"][m]["errors"]
        assert r["mean_rel_err_all"] == pytest.approx(e.mean(), rel=1e-12)
        assert r["max_rel_err_all"] == pytest.approx(e.max(), rel=1e-12)
        assert r["mean_rel_err_late"] == pytest.approx(e[t >= 0.02 - 1e-12].mean(), rel=1e-12)
        assert r["n_late"] == 21
        assert f"{m}: |rel.err| mean" in text
    # regression (values of this implementation, docs/asymmetric.md): the paper's Q_E and no onset
    # shift overpredict the early cavity; from 20 ms on the mean error is about 14 %.  Provenance: the
    # comparison.json of ``cavitypde compare gao2018 --model both`` (the call above) at commit b7ff8d5 (2026-12-14).
    ra, re = rep["models"]["asymmetric"]["errors"], rep["models"]["equivalent"]["errors"]
    assert ra["mean_rel_err_late"] == pytest.approx(0.1385, abs=2e-3)
    assert re["mean_rel_err_late"] == pytest.approx(0.1405, abs=2e-3)
    assert ra["max_rel_err_late"] == pytest.approx(0.462, abs=5e-3)


def test_cli_compare_default_model_and_t0(tmp_path, capsys):
    out = tmp_path / "cmp1"
    assert main(["compare", "--set", "n_dir=16", "--t0", "0.009", "--out", str(out)]) == 0
    rep = json.loads((out / "comparison.json").read_text())
    assert list(rep["models"]) == ["asymmetric"] and rep["t0_s"] == 0.009
    assert rep["models"]["asymmetric"]["errors"]["mean_rel_err_late"] < 0.06  # the shift helps a lot


# ----------------------------------------------------------------------------- calibration
def test_calibration_recovers_known_Q_E(gao):
    _, p, t, _ = gao
    Q_true = 7.3e4
    data = cal.synthesize(p, "equivalent", t, Q_E=Q_true)
    c = cal.calibrate(p, t, data, model="equivalent", fit=("Q_E",))
    assert abs(c.values["Q_E"] / Q_true - 1.0) < 1e-2
    assert abs(c.values["Q_E"] / Q_true - 1.0) < 1e-5  # the numerics do much better than the 1 %
    assert c.sigma["Q_E"] < 1e-4 * Q_true and not c.at_bound


def test_calibration_recovers_known_Q_E_per_direction_model(gao):
    _, p, t, _ = gao
    p = p.replace(n_dir=16)
    data = cal.synthesize(p, "asymmetric", t, Q_E=4.4e4, injection="follow")
    c = cal.calibrate(p, t, data, model="asymmetric", fit=("Q_E",), injection="follow")
    assert abs(c.values["Q_E"] / 4.4e4 - 1.0) < 1e-3
    assert c.params.t_inj is None and c.params.t_injection == pytest.approx(p.E_T / c.values["Q_E"])


def test_cli_calibration_recovers_Q_E_and_t0_from_synthetic_data(tmp_path, capsys, gao):
    _, p, t, _ = gao
    data = cal.synthesize(p, "equivalent", t, Q_E=4.1e4, t0=2.5e-3)
    f = tmp_path / "synthetic.csv"
    write_csv(f, {"t_ms": t * 1e3, "R_eff_mm": data * 1e3})
    out = tmp_path / "cal"
    assert main(["calibrate", "gao2018", "--data", str(f), "--fit", "Q_E", "--fit", "t0", "--model", "equivalent",
                 "--out", str(out)]) == 0
    rep = json.loads((out / "calibration.json").read_text())
    assert rep["fitted"]["Q_E"]["value"] == pytest.approx(4.1e4, rel=1e-2)
    assert rep["fitted"]["t0"]["value"] == pytest.approx(2.5e-3, abs=5e-5)
    assert rep["injection"] == "fixed" and rep["fitted_parameters"]["t_inj"] == pytest.approx(0.1)
    assert "Q_E = " in capsys.readouterr().out


def test_uncertainty_is_the_linearised_one(gao):
    """One unknown: sigma = s / |dR/dQ| with s^2 = sum r^2/(m-1) (checked with our own derivative)."""
    _, p, t, R = gao
    c = cal.calibrate(p, t, R, model="equivalent", fit=("Q_E",))
    Q = c.values["Q_E"]
    h = 1e-3 * Q
    up, _ = cal.predict(p, "equivalent", t, Q_E=Q + h)
    dn, _ = cal.predict(p, "equivalent", t, Q_E=Q - h)
    g = (up - dn) / (2 * h)
    r = c.summary["R_pred"] - R
    s = math.sqrt(np.sum(r**2) / (t.size - 1))
    assert c.residual_std == pytest.approx(s, rel=1e-6)
    assert c.sigma["Q_E"] == pytest.approx(s / math.sqrt(np.sum(g**2)), rel=1e-3)
    # the gradient vanishes at the optimum
    assert abs(np.dot(g, r)) < 1e-4 * np.linalg.norm(g) * np.linalg.norm(r)


def test_cli_calibrate_real_data(tmp_path, capsys):
    """With an onset shift, the calibrated Q_E lands within 10 % of the paper's 5.6e4 J/m/s."""
    out = tmp_path / "cal"
    assert main(["calibrate", "--fit", "Q_E", "--fit", "t0", "--model", "equivalent", "--out", str(out)]) == 0
    rep = json.loads((out / "calibration.json").read_text())
    q = rep["fitted"]["Q_E"]
    assert rep["paper_Q_E"] == 5.6e4 and 0 < q["sigma"] < 0.05 * q["value"]
    assert abs(q["value"] / 5.6e4 - 1.0) < 0.1
    assert rep["errors_fitted"]["mean_rel_err_late"] < rep["errors_start"]["mean_rel_err_late"]
    tab = read_csv(out / "calibration.csv")
    assert tab["t_ms"].size == 24 and (out / "calibration.png").is_file()
    assert "paper's calibrated Q_E = 5.6e+04" in capsys.readouterr().out


def test_bad_calibration_arguments(gao):
    _, p, t, R = gao
    with pytest.raises(CavityInputError, match="cannot fit"):
        cal.calibrate(p, t, R, fit=("E_T",))
    with pytest.raises(CavityInputError, match="unknown model"):
        cal.calibrate(p, t, R, model="symmetric")
    with pytest.raises(CavityInputError, match="injection"):
        cal.calibrate(p, t, R, injection="sometimes")
    with pytest.raises(CavityInputError, match="data points"):
        cal.calibrate(p, t[:2], R[:2], fit=("Q_E", "t0"))


@pytest.mark.parametrize("argv,needle", [
    (["compare", "--model", "symmetric"], "unknown model"),
    (["compare", "--model", "equivalent", "--set", "delta=0"], "delta"),
    (["compare", "--set", "n_dir=4"], "n_dir"),
    (["compare", "N1", "--t0", "0.01"], "experiment comparison"),  # N1 is a case: compare N1 is the side by side
    (["compare", "nosuch"], "unknown case"),
    (["compare", "--data", "/nonexistent.csv"], "does not exist"),
    (["calibrate", "--fit", "Q"], "cannot fit"),
    (["calibrate", "--model", "both"], "one model"),
    (["calibrate", "--model", "bogus"], "unknown model"),
    (["calibrate", "--injection", "sometimes"], "injection"),
])
def test_cli_bad_input_exit_2(bad_input, argv, needle):
    bad_input(argv, needle)


def test_equivalent_parameters_for_experiment(gao):
    _, p, t, _ = gao
    q = cal.model_params(p, 6e4, t_max=t.max())
    assert q.t_end_star * q.t_c >= t.max() and q.t_inj == pytest.approx(0.1)
    assert equivalent.equivalent_params(q).R_m0 == pytest.approx(0.064)


def test_demo_step_writes_buried_figures_and_table(tmp_path):
    from cavitypde.cli.experiment import demo_step

    rep = demo_step(tmp_path)
    d = tmp_path / "buried"
    for f in ("fig6ad_outlines.png", "fig6e_fig7_effective_radius.png", "fig10_effective_radius_N8_N25.png",
              "fig2_gao2018.png"):
        assert (d / f).stat().st_size > 10_000
    assert set(rep["R_eff_star_t1"]) == {f"N{i}" for i in range(1, 26)}
    n1 = rep["R_eff_star_t1"]["N1"]
    assert abs(n1["equivalent"] / n1["asymmetric"] - 1.0) < 0.01
    assert rep["gao2018"]["asymmetric"]["mean_rel_err_late"] == pytest.approx(0.1385, abs=2e-3)
    assert list(rep["asymmetric_stopped_early"]) == ["N23"]
    cal_q = rep["gao2018_calibrated_equivalent"]
    assert abs(cal_q["Q_E"] / 5.6e4 - 1.0) < 0.1 and cal_q["sigma_Q_E"] > 0
    with open(d / "buried_cases_t1.csv") as fh:
        assert sum(1 for _ in fh) == 26


def test_calibration_with_relative_weights_runs(gao):
    """``calibrate --model equivalent --weights relative`` died in brentq (a sign error in the critical
    time of a trial run); it now fits.  Relative weights let the three onset points (R near R0) dominate;
    the fit minimises the relative residuals: moving Q_E by 1 % either way makes them larger."""
    _, p, t, R = gao
    c = cal.calibrate(p, t, R, model="equivalent", fit=("Q_E",), weights="relative")
    assert c.weights == "relative" and math.isfinite(c.sigma["Q_E"]) and c.sigma["Q_E"] > 0
    rel = lambda pred: np.sum(((pred - R) / R) ** 2)
    best = rel(c.summary["R_pred"])
    for f in (0.99, 1.01):
        pred, _ = cal.predict(p, "equivalent", t, Q_E=f * c.values["Q_E"])
        assert rel(pred) > best


def test_error_summary_of_data_ending_before_the_late_window():
    """Data ending before 20 ms passed the check and then crashed (max of an empty array)."""
    t = np.array([2e-3, 5e-3, 10e-3])
    s = cal.error_summary(t, np.array([1.0, 2.0, 3.0]), np.array([1.1, 2.0, 2.7]))
    assert s["n_late"] == 0 and math.isnan(s["mean_rel_err_late"]) and math.isnan(s["max_rel_err_late"])
    assert s["max_rel_err_all"] == pytest.approx(0.1)
