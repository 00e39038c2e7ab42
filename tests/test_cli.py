"""Every command of the closed-model CLI on real cases, and its handling of bad input."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from cavitypde.cli.main import main

#: The timeseries.csv header of docs/outputs.md (no bare R_m: that is the paper's outer radius).
TIMESERIES_HEAD = ["t_s", "R_cavity_m", "Rdot_cavity_m_s", "P_cavity_Pa", "u_leak_m_s", "R_outer_m", "t_star",
                   "R_star", "P_star", "u_star"]


def test_cases_lists_all(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 1 + 32
    s1 = next(l for l in out if l.startswith("S1 "))
    assert "651" in s1 and "54.69" in s1


def test_pis_text_and_json(capsys):
    assert main(["pis", "S6"]) == 0
    txt = capsys.readouterr().out
    assert "Pi4" in txt and "417" in txt
    assert main(["pis", "N10", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["case"] == "N10" and d["Pi4"] == pytest.approx(3912, abs=0.5)
    assert d["t_cr_star"] == pytest.approx((12.5 / d["Pi1"]) ** 0.5)
    assert set(d) >= {"Pi1", "Pi2", "Pi3", "Pi4", "t_c_s", "C_R", "C_P", "t_cr_star"}


def test_pis_with_set(capsys):
    assert main(["pis", "S1", "--json", "--set", "Q_E=1.12e5"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["Pi1"] == pytest.approx(651.04 / 4, rel=1e-4)


def read_csv(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_run_writes_timeseries_and_summary(tmp_path, capsys):
    out = tmp_path / "s2"
    assert main(["run", "S2", "--out", str(out), "--plot", "--set", "leak=darcy", "--set", "d_p=4e-4", "--t-end", "0.5"]) == 0
    head, data = read_csv(out / "timeseries.csv")
    assert head == TIMESERIES_HEAD
    names = ("t_s", "R_cavity_m", "P_cavity_Pa")
    t, R, P, ts, Rs, Ps = (data[:, head.index(k)] for k in names + ("t_star", "R_star", "P_star"))
    s = json.loads((out / "summary.json").read_text())
    p = s["parameters"]
    assert p["leak"] == "darcy" and p["d_p"] == 4e-4 and p["t_end_star"] == 0.5
    assert ts[-1] == pytest.approx(0.5)
    np.testing.assert_allclose(t / s["derived"]["t_c_s"], ts, rtol=1e-12)
    np.testing.assert_allclose(R / p["R_m0"], Rs, rtol=1e-12)
    np.testing.assert_allclose(P / p["P0"], Ps, rtol=1e-12)
    assert s["solver"]["success"] and s["derived"]["Pi3"] > 0
    assert (out / "radius.png").stat().st_size > 10_000 and (out / "overpressure.png").stat().st_size > 10_000


def test_run_from_toml_path(tmp_path):
    case = tmp_path / "mine.toml"
    case.write_text('id = "mine"\nQ_E = 2.0e5\nR_m0 = 0.05\nd_p = 2e-4\n')
    out = tmp_path / "o"
    assert main(["run", str(case), "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["case"] == "mine"


@pytest.mark.parametrize("argv, needle", [
    (["run", "S42"], "unknown case"),
    (["run", "S1", "--set", "colour=3"], "unknown parameter 'colour'"),
    (["run", "S1", "--set", "d_p=-1e-4"], "d_p"),
    (["run", "S1", "--set", "alpha_g=1"], "alpha_g"),
    (["run", "S1", "--set", "d_p"], "KEY=VALUE"),
    (["run", "S1", "--set", "d_p=abc"], "not a number"),
    (["run", "S1", "--model", "bogus"], "unknown model"),
    (["pis", "S99"], "unknown case"),
])
def test_bad_input_one_line_exit_2_no_output(tmp_path, capsys, argv, needle):
    out = tmp_path / "never"
    argv = argv + (["--out", str(out)] if argv[0] == "run" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
    assert not out.exists()
    assert not list(tmp_path.iterdir())  # no temporary folder left behind either


def test_malformed_toml_subprocess(tmp_path):
    """Through the real console entry: exit 2, one line, no traceback."""
    bad = tmp_path / "bad.toml"
    bad.write_text("Q_E = 5.6e4\nR_m0 = [0.032\n")
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-m", "cavitypde.cli.main", "run", str(bad), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "malformed TOML" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_demo_quick_writes_its_entries_and_keeps_the_users(tmp_path, capsys):
    """The demo's wiring on a reduced set (hidden --quick): figures, report, manifest; an earlier demo's
    entry is replaced without a flag, a user's file under out/ is left alone."""
    out = tmp_path / "demo"
    (out / "symmetric").mkdir(parents=True)
    (out / "symmetric" / "stale.txt").write_text("from an earlier demo")
    (out / ".cavitypde-demo.json").write_text(json.dumps({"entries": ["symmetric"]}))
    (out / "notes.txt").write_text("the user's")
    assert main(["demo", "--quick", "--out", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert set(rep["symmetric"]) == {"S1", "S4"}
    assert rep["verification"]["conservation"]["passed"]
    for f in ("fig4a_radius.png", "fig4b_overpressure.png", "fig4d_S7_assumptions.png", "buried/fig2_gao2018.png",
              "buried/fig6ad_outlines.png", "leakoff/map.csv", "fields/ring/series.pvd", "fields/bed2d/bed.vtu",
              "fields/bed2d/bed_outline.vtu", "fields/ring_P.png", "fields/bed2d_P.png"):
        assert (out / f).stat().st_size > 300, f
    assert rep["fields"]["bed2d"]["mdot_cavity_kg_m_s"] == pytest.approx(rep["fields"]["bed2d"]["mdot_surface_kg_m_s"],
                                                                         rel=1e-6)  # mass conservation
    assert (out / "symmetric" / "S4" / "timeseries.csv").exists()
    assert not (out / "symmetric" / "stale.txt").exists()
    assert (out / "notes.txt").read_text() == "the user's"
    manifest = json.loads((out / ".cavitypde-demo.json").read_text())["entries"]
    assert sorted(p.name for p in out.iterdir()) == sorted(manifest + [".cavitypde-demo.json", "notes.txt"])
    err = capsys.readouterr().err.splitlines()
    from cavitypde.cli.demo import _all_steps

    steps = list(_all_steps())
    assert {"symmetric", "buried", "leakoff", "fields", "verification"} <= set(steps)
    assert [ln.split()[-1] for ln in err] == steps  # one line a step, in order


def test_demo_refuses_a_foreign_entry_before_computing(tmp_path, capsys):
    out = tmp_path / "demo"
    (out / "buried").mkdir(parents=True)
    (out / "buried" / "mine.csv").write_text("user data")
    assert main(["demo", "--quick", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not written by this command" in err and err.count("\n") == 1
    assert sorted(p.name for p in out.rglob("*")) == ["buried", "mine.csv"]
