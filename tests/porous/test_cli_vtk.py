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
    # eqs 3.14 / 3.17 with the documented default Re* density: ambient rho_g0 = 1.18 kg/m^3
    from cavitypde.model import leakoff

    K = 0.4**3 * (4e-4) ** 2 / (150 * 0.6**2)
    args = (0.01, 0.05, 5e5, 1e5, K, 1.81e-5, 1.18, 4e-4, 0.4)
    assert rep["u_eq317_m_s"] == pytest.approx(float(leakoff.ergun_317(*args)), rel=1e-12)
    assert rep["u_eq314_m_s"] == pytest.approx(float(leakoff.ergun_314(*args)), rel=1e-12)
    assert rep["ratio_eq317_to_resolved"] == pytest.approx(rep["u_eq317_m_s"] / rep["u_resolved_m_s"])


def test_leakoff_default_mesh_thick_ring_and_warning(capsys):
    """R_m/R = 640: the default cos-graded 200 cells are within 1e-3 of the exact solution (uniform cells:
    -19%); a coarse uniform mesh still runs (exit 0) but warns on stderr."""
    argv = ["leakoff", "--R", "1e-4", "--Rm", "0.064", "--P", "5e5", "--d-p", "4e-4", "--json"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    rep = json.loads(cap.out)
    assert rep["grading"] == "cos" and rep["cells"] == 200
    assert abs(rep["resolved_vs_exact_rel_error"]) < 1e-3 and "warning" not in cap.err
    assert main([*argv, "--grading", "1"]) == 0
    cap = capsys.readouterr()
    rep = json.loads(cap.out)
    assert abs(rep["resolved_vs_exact_rel_error"]) > 0.1
    assert cap.err.startswith("cavitypde leakoff: warning:") and cap.err.count("\n") == 1


def test_leakoff_out_writes_vtk(tmp_path, capsys):
    out = tmp_path / "lo"
    rc = main(["leakoff", "--R", "0.01", "--Rm", "0.05", "--P", "3e5", "--d-p", "9e-5", "--cells", "40",
               "--law", "darcy", "--grading", "cos", "--out", str(out)])
    assert rc == 0
    assert "u_resolved_m_s" in capsys.readouterr().out
    m = meshio.read(out / "ring.vtu")
    assert set(m.cell_data) >= {"P_Pa", "u_r_m_s", "velocity_m_s", "rho_kg_m3", "Re_star"}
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
    P = m.cell_data["P_Pa"][0].reshape(30, 16)
    np.testing.assert_allclose(P, np.repeat(s.P[:, None], 16, axis=1))
    np.testing.assert_allclose(m.field_data["u_l_m_s"], [s.u_l])
    r = np.hypot(m.points[:, 0], m.points[:, 1])
    assert r.min() == pytest.approx(0.01) and r.max() == pytest.approx(0.05)
    # the revolved velocity is radial and its cell flux r rho u matches the face fluxes
    u = m.cell_data["u_r_m_s"][0].reshape(30, 16)[:, 0]
    np.testing.assert_allclose(s.r * s.P / MED.RgT * u, s.m, rtol=1e-6)
    # rho and Re* as documented in vtk_porous: rho = P/(R_g T0), Re* with the local density,
    # Re* = rho |u| d_p / (mu (1 - alpha_g)) -- written out here from the paper's definition
    rho = m.cell_data["rho_kg_m3"][0].reshape(30, 16)[:, 0]
    Pf = P[:, 0]
    np.testing.assert_allclose(rho, Pf / MED.RgT, rtol=1e-14)
    Re = m.cell_data["Re_star"][0].reshape(30, 16)[:, 0]
    np.testing.assert_allclose(Re, Pf / MED.RgT * np.abs(u) * 4e-4 / (1.81e-5 * (1 - 0.4)), rtol=1e-13)
    assert Re.max() > 10  # the inertial regime of this medium, where the (1 - alpha_g) matters


def test_series_pvd_and_render(tmp_path, capsys):
    run = radial.solve_transient(0.01, 0.05, 3e5, exact.Medium(d_p=9e-5), "darcy", t_end=2e-3, cells=20,
                                 dt_max=2e-4, growth=1.5, t_out=(5e-4, 1e-3, 2e-3))
    assert len(run.snapshots) == 3
    pvd = vtk_porous.write_ring_series(tmp_path, run.snapshots, n_theta=24)
    entries = vtk_porous.read_pvd(pvd)
    assert [t for t, _ in entries] == pytest.approx([s.t for s in run.snapshots])
    med = exact.Medium(d_p=9e-5)
    for i, (t, f) in enumerate(entries):
        m = meshio.read(f)
        assert m.field_data["t_s"][0] == pytest.approx(t)
        k = int(np.flatnonzero(run.t == run.snapshots[i].t)[0])  # the step of this snapshot
        snap = run.snapshots[i]
        # the snapshot's leak-off is the run's cavity-face flux at that step (not the outer face's)
        assert snap.m == pytest.approx(run.m_cavity[k], rel=1e-12)
        assert m.field_data["u_l_m_s"][0] == pytest.approx(run.u_l[k], rel=1e-12)
        if i == 0:  # early: the ring is still filling, so the two faces differ strongly
            assert run.m_cavity[k] > 1.5 * run.m_outer[k]
        # cell u from the mean of its two face fluxes, the interior ones written out here for Darcy from
        # the file's cell pressures (uniform mesh: face P = mean, dP/dr = difference / spacing)
        P = m.cell_data["P_Pa"][0].reshape(20, 24)[:, 0]
        u = m.cell_data["u_r_m_s"][0].reshape(20, 24)[:, 0]
        r_f = np.linspace(0.01, 0.05, 21)
        r_c = 0.5 * (r_f[1:] + r_f[:-1])
        m_in = -r_f[1:-1] * med.K / med.mu * 0.5 * (P[1:] + P[:-1]) / med.RgT * np.diff(P) / np.diff(r_c)
        m_f = np.concatenate([[run.m_cavity[k]], m_in, [run.m_outer[k]]])
        np.testing.assert_allclose(u * r_c * P / med.RgT, 0.5 * (m_f[1:] + m_f[:-1]), rtol=1e-7)
    png = tmp_path / "p.png"
    rc = main(["show", str(pvd), "--field", "P_Pa", "--out", str(png)])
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
    # a bad file or field creates no output folder
    assert main(["show", str(tmp_path / "missing.vtu"), "--out", str(tmp_path / "newdir" / "x.png")]) == 2
    assert main(["show", str(f), "--field", "nope", "--out", str(tmp_path / "newdir2" / "sub" / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("cavitypde show: error:") for e in err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.vtu"]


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
