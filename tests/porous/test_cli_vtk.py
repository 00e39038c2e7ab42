"""CLI smoke runs, bad input (one line, exit 2, nothing written), VTK round trips and rendering."""

import json

import meshio
import numpy as np
import pytest

from cavitypde.cli.main import main
from cavitypde.io import vtk_porous
from cavitypde.porous import exact, radial

MED = exact.Medium(d_p=4e-4)


def test_leakoff_json(capsys):
    rc = main(["leakoff", "--R", "0.01", "--Rm", "0.05", "--P", "5e5", "--d-p", "4e-4", "--cells", "50", "--json"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    for k in ("u_resolved_m_s", "u_eq314_m_s", "u_eq317_m_s", "u_darcy_m_s", "ratio_eq314_to_resolved",
              "ratio_darcy_to_resolved", "cells", "sweeps", "final_residual"):
        assert k in rep
    assert rep["cells"] == 50 and rep["final_residual"] < 1e-10
    assert abs(rep["resolved_vs_exact_rel_error"]) < 1e-3
    assert rep["ratio_eq314_to_resolved"] == pytest.approx(rep["u_eq314_m_s"] / rep["u_resolved_m_s"])


def test_leakoff_out_writes_vtk(tmp_path, capsys):
    out = tmp_path / "lo"
    rc = main(["leakoff", "--R", "0.01", "--Rm", "0.05", "--P", "3e5", "--d-p", "9e-5", "--cells", "40",
               "--law", "darcy", "--grading", "cos", "--out", str(out)])
    assert rc == 0
    assert "u_resolved_m_s" in capsys.readouterr().out
    m = meshio.read(out / "ring.vtu")
    assert set(m.cell_data) >= {"P", "u", "rho", "Re_star"}
    assert json.loads((out / "leakoff.json").read_text())["inputs"]["law"] == "darcy"


@pytest.mark.parametrize("argv", [
    ["--R", "0.01", "--Rm", "0.05", "--P", "2e5", "--d-p", "1e-4", "--grading", "steep"],
    ["--R", "0.05", "--Rm", "0.05", "--P", "2e5", "--d-p", "1e-4"],
    ["--R", "0.06", "--Rm", "0.05", "--P", "2e5", "--d-p", "1e-4"],
    ["--R", "0.01", "--Rm", "0.05", "--P", "0", "--d-p", "1e-4"],
    ["--R", "0.01", "--Rm", "0.05", "--P=-3", "--d-p", "1e-4"],
    ["--R", "0.01", "--Rm", "0.05", "--P", "2e5", "--d-p", "0"],
    ["--R", "0.01", "--Rm", "0.05", "--P", "2e5", "--d-p=-1e-4"],
    ["--R", "0.01", "--Rm", "0.05", "--P", "2e5", "--d-p", "1e-4", "--law", "brinkman"],
])
def test_leakoff_bad_input(argv, tmp_path, capsys):
    out = tmp_path / "never"
    rc = main(["leakoff", *argv, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("cavitypde leakoff: error:") and "\n" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_ring_vtu_round_trip(tmp_path):
    s = radial.solve_steady(0.01, 0.05, 5e5, MED, "ergun-local", cells=30)
    f = vtk_porous.write_ring_vtu(tmp_path / "r.vtu", s, n_theta=16)
    m = meshio.read(f)
    assert m.cells[0].type == "quad" and len(m.cells[0].data) == 30 * 16
    P = m.cell_data["P"][0].reshape(30, 16)
    np.testing.assert_allclose(P, np.repeat(s.P[:, None], 16, axis=1))
    np.testing.assert_allclose(m.field_data["u_l_m_s"], [s.u_l])
    r = np.hypot(m.points[:, 0], m.points[:, 1])
    assert r.min() == pytest.approx(0.01) and r.max() == pytest.approx(0.05)
    # the revolved velocity is radial and its cell flux r rho u matches the face fluxes
    u = m.cell_data["u"][0].reshape(30, 16)[:, 0]
    np.testing.assert_allclose(s.r * s.P / MED.RgT * u, s.m, rtol=1e-6)


def test_series_pvd_and_render(tmp_path, capsys):
    run = radial.solve_transient(0.01, 0.05, 3e5, exact.Medium(d_p=9e-5), "darcy", t_end=2e-3, cells=20,
                                 dt_max=2e-4, growth=1.5, t_out=(5e-4, 1e-3, 2e-3))
    assert len(run.snapshots) == 3
    pvd = vtk_porous.write_ring_series(tmp_path, run.snapshots, n_theta=24)
    entries = vtk_porous.read_pvd(pvd)
    assert [t for t, _ in entries] == pytest.approx([s.t for s in run.snapshots])
    for t, f in entries:
        m = meshio.read(f)
        assert m.field_data["t_s"][0] == pytest.approx(t)
    png = tmp_path / "p.png"
    rc = main(["show", str(pvd), "--field", "P", "--out", str(png)])
    assert rc == 0 and png.is_file()
    import matplotlib.image as mpimg

    img = mpimg.imread(png)
    assert img.ndim == 3 and img.shape[0] > 100
    assert np.std(img[..., :3]) > 0.05  # not blank
    assert len(np.unique(np.round(img[..., :3].reshape(-1, 3), 2), axis=0)) > 20  # a colour map, not one colour


def test_show_bad_input(tmp_path, capsys):
    s = radial.solve_steady(0.01, 0.05, 2e5, MED, "darcy", cells=10)
    f = vtk_porous.write_ring_vtu(tmp_path / "r.vtu", s, n_theta=8)
    assert main(["show", str(f), "--field", "nope", "--out", str(tmp_path / "x.png")]) == 2
    assert main(["show", str(tmp_path / "missing.vtu"), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("cavitypde show: error:") for e in err)
    assert not (tmp_path / "x.png").exists()


def test_leakoff_map_cli_small(tmp_path, capsys):
    out = tmp_path / "map"
    rc = main(["leakoff-map", "--out", str(out), "--n-P", "2", "--n-ratio", "2", "--n-dp", "2", "--cells", "16",
               "--workers", "1"])
    assert rc == 0
    cap = capsys.readouterr()
    assert "within  5%" in cap.out and "8/8" in cap.err
    for f in ("leakoff_map.csv", "summary.json", "map_ratio_314_ambient.png", "map_ratio_314_local.png"):
        assert (out / f).is_file()


def test_leakoff_audit_cli(tmp_path, capsys):
    out = tmp_path / "audit"
    rc = main(["leakoff-audit", "S3", "--set", "t_end_star=0.2", "--set", "n_out=30", "--out", str(out), "--json"])
    assert rc == 0
    summ = json.loads(capsys.readouterr().out)
    assert summ["case"] == "S3" and summ["points"] > 10
    assert 0.5 < summ["ambient"]["leak_weighted_mean_ratio"] < 2
    assert (out / "audit.csv").is_file()
    assert main(["leakoff-audit", "S3", "--set", "leak=none", "--out", str(tmp_path / "a2")]) == 2
    assert not (tmp_path / "a2").exists()
    # the FiPy route on a few output times agrees with the exact route
    rc = main(["leakoff-audit", "S3", "--set", "t_end_star=0.2", "--set", "n_out=30", "--every", "10",
               "--method", "fipy", "--cells", "64", "--out", str(tmp_path / "a3"), "--json"])
    fipy_summ = json.loads(capsys.readouterr().out)
    from cavitypde.io.output import read_csv

    a = read_csv(out / "audit.csv")
    b = read_csv(tmp_path / "a3" / "audit.csv")
    sel = np.isin(a["t_star"], b["t_star"])
    np.testing.assert_allclose(b["ratio_ambient"], a["ratio_ambient"][sel], rtol=3e-3)
    np.testing.assert_allclose(b["ratio_local"], a["ratio_local"][sel], rtol=3e-3)
