"""``cavitypde leakoff2d``: both forms, the JSON keys of the issue, outputs, bad geometry (one line, exit 2)."""

import json

import numpy as np
import pytest

from cavitypde.cli.main import main


def test_raw_circle_json_and_outputs(tmp_path, capsys):
    out = tmp_path / "l2d"
    rc = main(["leakoff2d", "--circle", "0.01,0.02", "--P", "3e5", "--d-p", "4e-4", "--resolution", "24",
               "--directions", "8", "--json", "--out", str(out)])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    for k in ("mdot_cavity_kg_m_s", "mdot_surface_kg_m_s", "K_m2", "n_cells", "sweeps", "final_residual", "table"):
        assert k in rep
    assert rep["K_m2"] == pytest.approx(0.4**3 * 4e-4**2 / (150 * 0.6**2), rel=1e-14)  # Kozeny-Carman
    assert abs(rep["mdot_surface_kg_m_s"] / rep["mdot_cavity_kg_m_s"] - 1) < 1e-6
    assert rep["width_m"] == pytest.approx(0.8) and rep["height_m"] == pytest.approx(0.4)  # 40 and 20 depths
    tab = rep["table"]
    assert len(tab["theta_rad"]) == 8 and all(u > 0 for u in tab["u_leak_2d_m_s"])
    # the total leak-off is the integral of the per-direction leak-off (8 bins of the face fluxes)
    m8 = sum(tab["u_leak_2d_m_s"]) * 2 * np.pi / 8 * 0.01 * 3e5 / (1e5 / 1.18)
    assert m8 == pytest.approx(rep["mdot_cavity_kg_m_s"], rel=2e-2)
    for f in ("leakoff2d.json", "per_direction.csv", "bed.vtu", "bed_outline.vtu", "P.png", "speed.png",
              "u_leak_theta.png"):
        assert (out / f).is_file(), f


def test_raw_outline_file(tmp_path, capsys):
    """An outline CSV in the per-direction model's columns (theta_rad, R_cavity_m) of one time."""
    th = 2 * np.pi * np.arange(48) / 48
    R = 0.01 * (1 + 0.2 * np.cos(th))
    f = tmp_path / "outline.csv"
    f.write_text("t_s,theta_rad,R_cavity_m\n" + "".join(f"0.001,{a:.17g},{r:.17g}\n" for a, r in zip(th, R)))
    assert main(["leakoff2d", "--outline", str(f), "--depth", "0.03", "--P", "2e5", "--d-p", "1e-4",
                 "--resolution", "24", "--law", "darcy", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["status"] == 0 and rep["mdot_cavity_kg_m_s"] > 0
    assert rep["table"]["R_cavity_m"][0] == pytest.approx(0.012, rel=1e-3)  # theta = 0: R(0) = 1.2 R


def test_case_form(capsys):
    """N1 at t* = 0.02: the per-direction model's outline and pressure, compared per direction."""
    assert main(["leakoff2d", "N1", "--time", "0.02", "--resolution", "24", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["case"] == "N1" and rep["D_b_m"] == pytest.approx(0.032)
    tab = rep["table"]
    assert "u_leak_model_m_s" in tab and len(tab["theta_rad"]) == len(tab["u_leak_2d_m_s"])
    assert abs(rep["mdot_surface_kg_m_s"] / rep["mdot_cavity_kg_m_s"] - 1) < 1e-6


@pytest.mark.parametrize("argv, needle", [
    (["--circle", "0.03,0.02", "--P", "2e5", "--d-p", "1e-4"], "free surface"),
    (["--circle", "0,0.02", "--P", "2e5", "--d-p", "1e-4"], "radius"),
    (["--circle", "0.01", "--P", "2e5", "--d-p", "1e-4"], "RADIUS,DEPTH"),
    (["--circle", "0.01,0.02", "--width", "0.015", "--P", "2e5", "--d-p", "1e-4"], "side wall"),
    (["--circle", "0.01,0.02", "--height", "0.025", "--P", "2e5", "--d-p", "1e-4"], "bottom"),
    (["--circle", "0.01,0.02", "--P", "2e5"], "--d-p"),
    (["--circle", "0.01,0.02", "--P", "2e5", "--d-p", "1e-4", "--resolution", "100000"], "--resolution"),
    (["--circle", "0.01,0.02", "--P", "2e5", "--d-p", "1e-4", "--law", "stokes"], "--law"),
    (["--outline", "missing.csv", "--depth", "0.05", "--P", "2e5", "--d-p", "1e-4"], "does not exist"),
    (["N1"], "--time"),
    (["N1", "--time", "0.5"], "free surface"),  # the model's cavity has broken through the surface by t* = 0.5
    ([], "accepted CASE"),
])
def test_bad_geometry_and_input(argv, needle, tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["leakoff2d", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cavitypde leakoff2d: error:") and "\n" not in err and needle in err, err
    assert not out.exists()


def test_self_intersecting_outline_file(tmp_path, capsys):
    f = tmp_path / "bow.csv"
    pts = [(-1, -1), (1, 1), (1, -1), (-1, 1), (-0.5, -0.9), (0.5, 0.9), (0.4, -0.95), (-0.4, 0.95)]
    f.write_text("x,y\n" + "".join(f"{0.01 * x},{0.01 * y}\n" for x, y in pts))
    assert main(["leakoff2d", "--outline", str(f), "--depth", "0.05", "--P", "2e5", "--d-p", "1e-4"]) == 2
    assert "intersects itself" in capsys.readouterr().err
