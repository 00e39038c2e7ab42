"""``cavitypde compare CASE`` and ``cavitypde validate-pic``: the error table against hand-computed numbers,
the figures, bad input, and the validation job's skip/resume logic.

The particle side enters as a folder with timeseries.csv (what ``cavitypde run CASE --model pic`` writes);
here that folder is written from a closed-model run with known changes, so every number of the error
table is known by hand.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cavitypde import compare as cp
from cavitypde.cases import load_case
from cavitypde.cli.main import main
from cavitypde.io.output import read_csv, write_csv, write_json


def _series(name, t, R, P=None, u=None, peak=None):
    s = cp.Series(name=name, t_star=np.asarray(t, float), R_star=np.asarray(R, float),
                  P_star=None if P is None else np.asarray(P, float), u_star=None if u is None else np.asarray(u, float),
                  peak_P_star=float("nan") if peak is None else peak)
    return cp._validate_series(s)


# ----------------------------------------------------------------------------- the error table, by hand
def test_error_table_two_known_curves():
    """Reference R* = 2, model R* = 2 + 0.4 (t* - 1/2): e(t*) = 0.2 (t* - 1/2), linear, so linear
    interpolation from any sampling is exact.  On 141 uniform points of [0.3, 1] (spacing 0.005):
    mean |e| = 0.2 (41 x 0.1 + 100 x (0.005 + 0.5)/2)/141 = 0.2 x 29.35/141, max |e| = 0.2 x 0.5,
    signed mean = 0.2 (0.65 - 0.5).  u*: the model is 1.1 x the reference -> 0.1 everywhere.
    Peaks 2.5 vs 2.0 -> +0.25; overpressure 1.5/1.0 - 1 = +0.5."""
    t_ref = np.linspace(0.0, 1.0, 11)
    t_mod = np.geomspace(1e-3, 1.2, 37)  # another sampling, longer: the common end is the reference's 1.0
    ref = _series("pic", t_ref, np.full(t_ref.size, 2.0), P=1 + t_ref, u=1 + t_ref, peak=2.0)
    mod = _series("symmetric", t_mod, 2 + 0.4 * (t_mod - 0.5), P=1 + t_mod, u=1.1 * (1 + t_mod), peak=2.5)
    c = cp.compare_series({"symmetric": mod, "pic": ref}, case="X", n_err=141)
    assert c.reference == "pic" and (c.t_from, c.t_to) == (0.3, 1.0)
    (row,) = c.errors
    assert row["model"] == "symmetric" and row["n_points"] == 141
    assert row["R_mean_rel_err"] == pytest.approx(0.2 * 29.35 / 141, rel=1e-12)
    assert row["R_max_rel_err"] == pytest.approx(0.1, rel=1e-12)
    assert row["R_signed_mean_rel_err"] == pytest.approx(0.03, rel=1e-12)
    assert row["u_mean_rel_err"] == pytest.approx(0.1, rel=1e-12) and row["u_n_points"] == 141
    assert row["peak_P_rel_diff"] == pytest.approx(0.25, rel=1e-14)
    assert row["peak_overpressure_rel_diff"] == pytest.approx(0.5, rel=1e-14)
    grid = c.on_grid()
    assert np.isfinite(grid["R_star_pic"]).all() and grid["t_star"][-1] == 1.0


def test_reference_is_first_model_without_pic_and_window_after_end():
    t = np.linspace(0, 0.2, 5)
    a, b = _series("symmetric", t, 1 + t), _series("transient", t, 1 + t)
    c = cp.compare_series({"symmetric": a, "transient": b})
    assert c.reference == "symmetric" and math.isnan(c.errors[0]["R_mean_rel_err"])
    assert c.errors[0]["n_points"] == 0 and "before the window start" in c.notes[0]


def test_experiment_errors_exact():
    """A model 10 % above the data at every measured time: mean = max = 0.1 over all and late times."""
    p = load_case("N1").params
    gao, t, R = cp.experiment_series(p)
    fine = np.union1d(gao.t_star, [0.0])  # sampled at the data's own times: no interpolation error
    Rf = np.interp(fine, gao.t_star, gao.R_star)
    model = _series("equivalent", fine, 1.1 * Rf)
    (row,) = cp.experiment_errors({"equivalent": model, "gao": gao}, p)
    assert row["n_all"] == t.size == 24 and row["n_late"] == int((t >= 0.02 - 1e-12).sum())
    for k in ("mean_rel_err_all", "max_rel_err_all", "mean_rel_err_late", "max_rel_err_late"):
        assert row[k] == pytest.approx(0.1, rel=1e-12)


# ----------------------------------------------------------------------------- folders
def _png_not_blank(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert np.std(img[..., :3]) > 0.02, f"{path} looks blank"


def _fake_pic_folder(folder, case_id, *, r_scale=1.05, over_scale=0.8, u_scale=1.25):
    """A 'pic' run folder from the closed model of ``case_id``: R* x r_scale, (P* - 1) x over_scale,
    u* x u_scale, on the model's output times (so that interpolation changes nothing: the ratios are
    exact at every time); summary.json with the peak P* so scaled."""
    from cavitypde.drivers import solve_case

    case = load_case(case_id)
    res = solve_case(case.params)
    cols = {k: np.asarray(v) for k, v in res.columns().items()}
    rk = "R_eff_star" if "R_eff_star" in cols else "R_star"
    cols[rk] = cols[rk] * r_scale
    cols["P_star"] = 1 + (cols["P_star"] - 1) * over_scale
    cols["u_star"] = cols["u_star"] * u_scale
    folder.mkdir(parents=True)
    write_csv(folder / "timeseries.csv", cols)
    peak = 1 + (res.extrema["P_max_Pa"] / case.params.P0 - 1) * over_scale
    write_json(folder / "summary.json", {"case": case_id, "peak_P_star": peak, "solver": {"status": 0, "message": "ok"}})
    return res


def test_compare_with_pic_folder_hand_numbers(tmp_path, capsys):
    """The symmetric model against a 'pic' folder that is the model with R* x 1.05: every error of the
    table is known: R*: 1/1.05 - 1 at every time; u*: 1/1.25 - 1; peak overpressure 1/0.8 - 1."""
    pic = tmp_path / "pic"
    _fake_pic_folder(pic, "S1")
    out = tmp_path / "o"
    assert main(["-q", "compare", "S1", "--models", "symmetric,pic", "--pic-dir", str(pic), "--out", str(out)]) == 0
    rows = read_csv_rows(out / "errors.csv")
    (r,) = rows
    assert r["model"] == "symmetric" and r["reference"] == "pic"
    e = 1 / 1.05 - 1
    assert float(r["R_mean_rel_err"]) == pytest.approx(abs(e), rel=1e-9)
    assert float(r["R_max_rel_err"]) == pytest.approx(abs(e), rel=1e-9)
    assert float(r["R_signed_mean_rel_err"]) == pytest.approx(e, rel=1e-9)
    assert float(r["peak_overpressure_rel_diff"]) == pytest.approx(0.25, rel=1e-9)
    assert float(r["u_mean_rel_err"]) == pytest.approx(0.2, rel=1e-9)
    summ = json.loads((out / "summary.json").read_text())
    assert summ["reference"] == "pic" and summ["series"]["pic"]["source"] == str(pic)
    assert "| S1 | symmetric | pic |" in (out / "errors.md").read_text()
    _png_not_blank(out / "fig4_series.png")
    # the model's own run is kept as a run folder that reads back to the same series
    back = cp.series_from_folder("symmetric", out / "runs" / "symmetric", geometry="symmetric")
    assert back.peak_P_star == pytest.approx(summ["series"]["symmetric"]["peak_P_star"], rel=1e-15)
    assert "-> " in capsys.readouterr().out


def read_csv_rows(path):
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_compare_buried_two_ode_models(tmp_path):
    """N2 with the per-direction model and the equivalent circle: figures 4, 6, 7 written and not blank,
    series.csv on one grid, the error table consistent with the series it was built from."""
    out = tmp_path / "n2"
    assert main(["-q", "compare", "N2", "--models", "asymmetric,equivalent", "--out", str(out)]) == 0
    for f in ("fig4_series.png", "fig6_outlines.png", "fig7_effective_radius.png"):
        _png_not_blank(out / f)
    ser = read_csv(out / "series.csv")
    assert {"t_star", "R_eff_star_asymmetric", "R_eff_star_equivalent"} <= set(ser)
    (r,) = read_csv_rows(out / "errors.csv")
    assert r["reference"] == "asymmetric" and r["model"] == "equivalent"
    a = cp.series_from_folder("asymmetric", out / "runs" / "asymmetric", geometry="buried")
    q = cp.series_from_folder("equivalent", out / "runs" / "equivalent", geometry="buried")
    assert a.outline is not None and q.outline is None
    tk = np.linspace(0.3, min(a.t_end, q.t_end), cp.N_ERR)
    e = np.abs(q.at("R_star", tk) / a.at("R_star", tk) - 1)
    assert float(r["R_mean_rel_err"]) == pytest.approx(e.mean(), rel=1e-9)
    assert float(r["R_max_rel_err"]) == pytest.approx(e.max(), rel=1e-9)


@pytest.mark.parametrize("argv, needle", [
    (["compare", "S1", "--models", "symmetric,bogus"], "unknown model 'bogus'"),
    (["compare", "S1", "--models", "symmetric,asymmetric"], "need a buried case"),
    (["compare", "N2", "--models", "transient"], "needs a symmetric case"),
    (["compare", "S1", "--models", "symmetric,gao"], "only with N1"),
    (["compare", "S1", "--models", "symmetric,pic", "--pic-dir", "/nonexistent/pic"], "does not exist"),
    (["compare", "S1", "--models", "symmetric", "--pic-dir", "/tmp"], "needs pic in --models"),
    (["compare", "S1", "--t0", "0.01"], "experiment comparison"),
    (["compare", "gao2018", "--models", "pic"], "needs a case"),
    (["compare", "S1", "--t-end", "-1"], "--t-end"),
    (["validate-pic", "--cases", "S1,S99"], "unknown case 'S99'"),
    (["validate-pic", "--cases", "S3-S1"], "backwards"),
    (["validate-pic", "--cells", "0"], "--cells"),
])
def test_bad_input_one_line(bad_input, argv, needle):
    bad_input(argv, needle)


def test_pic_dir_without_timeseries(tmp_path, capsys):
    d = tmp_path / "pic"
    d.mkdir()
    (d / "checkpoint.pkl").write_bytes(b"x")
    out = tmp_path / "o"
    assert main(["compare", "S1", "--models", "symmetric,pic", "--pic-dir", str(d), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no timeseries.csv" in err and "interrupted" in err
    assert not out.exists()


def test_experiment_compare_still_served(tmp_path):
    """``compare gao2018`` (and no target) keep the experiment comparison of cavitypde.cli.experiment."""
    out = tmp_path / "g"
    assert main(["-q", "compare", "gao2018", "--model", "equivalent", "--out", str(out)]) == 0
    assert (out / "comparison.json").is_file() and (out / "comparison.png").is_file()


# ----------------------------------------------------------------------------- validate-pic
@pytest.fixture()
def fake_pic(monkeypatch):
    """The particle solver replaced by :func:`_fake_pic_folder`; counts of particle and ODE runs."""
    calls = {"pic": [], "ode": []}

    def setup(params, *, preset="default", cells=None, t_end_star=None):
        if cells is not None and cells < 8:
            from cavitypde.errors import CavityInputError

            raise CavityInputError(f"cells = {cells} is out of range: accepted >= 8")
        return params

    def run(setup_, out, *, resume=False, progress=None, label="", case=None, resume_command=None):
        calls["pic"].append((label, resume))
        if out.exists():  # an interrupted run: its checkpoint goes, the finished files come
            for f in out.iterdir():
                f.unlink()
            out.rmdir()
        cid = label.split()[0]
        _fake_pic_folder(out, cid)

    real_ode = cp.run_ode

    def ode(params, model, *, progress=None):
        calls["ode"].append(model)
        return real_ode(params, model, progress=progress)

    monkeypatch.setattr(cp, "pic_setup", setup)
    monkeypatch.setattr(cp, "run_pic", run)
    monkeypatch.setattr(cp, "run_ode", ode)
    return calls


def test_validate_pic_interrupt_skip_resume(tmp_path, capsys, fake_pic, monkeypatch):
    """The job: Ctrl-C in the second case keeps the first complete and says how to continue (exit 130);
    the same command then runs only the second case; a third invocation does no work and gives the same
    bytes; an interrupted particle run (checkpoint) is continued with resume=True."""
    fake = cp.run_pic

    def interrupt_n2(setup_, out, *, resume=False, progress=None, label="", case=None, resume_command=None):
        if label.startswith("N2"):
            raise KeyboardInterrupt
        fake(setup_, out, resume=resume, progress=progress, label=label, case=case)

    out = tmp_path / "job"
    argv = ["-q", "validate-pic", "--cases", "S1,N2", "--out", str(out)]
    monkeypatch.setattr(cp, "run_pic", interrupt_n2)
    assert main(argv) == 130
    assert "Continue with: cavitypde validate-pic --cases S1,N2" in capsys.readouterr().err
    assert (out / "S1" / "compare" / "summary.json").is_file() and not (out / "N2" / "compare").exists()
    monkeypatch.setattr(cp, "run_pic", fake)
    fake_pic["pic"].clear()
    fake_pic["ode"].clear()
    assert main(argv) == 0
    assert fake_pic["pic"] == [("N2 pic", False)] and sorted(fake_pic["ode"]) == ["asymmetric", "equivalent"]
    rows = read_csv_rows(out / "errors.csv")
    assert [(r["case"], r["model"]) for r in rows] == [("S1", "symmetric"), ("N2", "asymmetric"), ("N2", "equivalent")]
    e = abs(1 / 1.05 - 1)
    for r in rows[:2]:  # each case's own default model against its 'pic' (the same model, R* x 1.05)
        assert float(r["R_mean_rel_err"]) == pytest.approx(e, rel=1e-9)
        assert float(r["peak_overpressure_rel_diff"]) == pytest.approx(0.25, rel=1e-9)
    first = (out / "errors.csv").read_bytes()
    mtime = (out / "S1" / "compare" / "summary.json").stat().st_mtime_ns
    _png_not_blank(out / "symmetric_R_star.png")
    capsys.readouterr()
    # a further invocation does no work and gives the same table
    fake_pic["pic"].clear()
    fake_pic["ode"].clear()
    assert main(argv) == 0
    assert fake_pic["pic"] == [] and fake_pic["ode"] == []
    assert (out / "errors.csv").read_bytes() == first
    assert (out / "S1" / "compare" / "summary.json").stat().st_mtime_ns == mtime
    assert "0 case(s) run, 2 already complete" in capsys.readouterr().out
    # an interrupted particle run (checkpoint, no comparison yet) is continued with resume=True
    import shutil

    shutil.rmtree(out / "S1")
    (out / "S1" / "pic").mkdir(parents=True)
    (out / "S1" / "pic" / "checkpoint.pkl").write_bytes(b"state")
    assert main(argv) == 0
    assert fake_pic["pic"] == [("S1 pic", True)] and fake_pic["ode"] == ["symmetric"]
    assert (out / "errors.csv").read_bytes() == first
    # other particle-solver arguments for the same job folder: refused before any work
    capsys.readouterr()
    assert main(["validate-pic", "--cases", "S1", "--out", str(out), "--cells", "32"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--cells None" in err and "--cells 32" in err


def test_validate_pic_refuses_a_foreign_folder(tmp_path, capsys, fake_pic):
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("user data")
    assert main(["validate-pic", "--cases", "S1", "--out", str(other)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a validate-pic job folder" in err
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"] and fake_pic["pic"] == []


def test_validate_models_and_job_arguments():
    import argparse

    from cavitypde.cli import compare as cc

    assert cc.validate_models(load_case("S1")) == ["symmetric", "pic"]
    assert cc.validate_models(load_case("S1"), transient=True) == ["symmetric", "transient", "pic"]
    assert cc.validate_models(load_case("N1"), transient=True) == ["asymmetric", "equivalent", "pic", "gao"]
    assert cc.validate_models(load_case("N3")) == ["asymmetric", "equivalent", "pic"]
    ns = argparse.Namespace(preset="default", cells=None, with_transient=False)
    assert cc._job_args(ns) == {"preset": "default", "cells": None}
    ns.with_transient = True
    assert cc._job_args(ns)["with_transient"] is True
    assert cc.parse_cases("S1-S3,N2,S2") == ["S1", "S2", "S3", "N2"]


def test_particle_api_takes_what_compare_passes():
    """compare calls setup_case and run_pic_case with these keywords (cavity.md / picli.md contracts);
    the fakes above stand in for them, so the real signatures are checked here."""
    import inspect

    from cavitypde.pic.cavity import setup_case
    from cavitypde.picrun import run_pic_case

    assert {"preset", "cells", "t_end_star"} <= set(inspect.signature(setup_case).parameters)
    assert {"resume", "progress", "label", "case", "resume_command"} <= set(inspect.signature(run_pic_case).parameters)
    from cavitypde.errors import CavityInputError

    p = load_case("S4").params
    with pytest.raises(CavityInputError, match="cells"):
        cp.pic_setup(p, cells=1)  # the set-up's own one-line range error reaches the CLI unchanged
