"""``cavitypde verify``: outputs, exit codes, bad input."""

import json

import pytest

from cavitypde import verify
from cavitypde.cli.main import main
from cavitypde.io.output import read_csv


def test_verify_writes_result_profile_figure(tmp_path, capsys):
    out = tmp_path / "cons"
    assert main(["verify", "conservation", "--cells", "8", "--out", str(out)]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["passed"] is True and res["error"] < res["tolerance"] == 1e-12
    assert "profile" not in res and res["params"]["bc"] == ["wall"] * 4
    prof = read_csv(out / "profile.csv")
    assert set(prof) >= {"t", "mass", "energy"}
    assert (out / "figure.png").stat().st_size > 1000
    assert "conservation" in capsys.readouterr().out


def test_sod_profile_columns(tmp_path):
    out = tmp_path / "sod"
    assert main(["verify", "sod-y", "--cells", "40", "--out", str(out)]) in (0, 1)
    prof = read_csv(out / "profile.csv")
    assert list(prof) == ["x_m", "rho", "u", "p", "rho_exact", "u_exact", "p_exact"]
    assert len(prof["x_m"]) == 40


def test_failing_check_exits_nonzero(tmp_path):
    def bad(cells=None):
        return {"name": "bad", "error": 3.0, "tolerance": 1.0, "passed": False, "metric": "m",
                "profile": {"x": [0.0, 1.0], "y": [1.0, 2.0]}, "plot": [("x", [("y", "-", "y")], "y")]}

    verify.register("bad-test", bad)
    try:
        assert main(["verify", "bad-test", "--out", str(tmp_path / "bad")]) == 1
        assert json.loads((tmp_path / "bad" / "result.json").read_text())["passed"] is False
    finally:
        verify.PROBLEMS.pop("bad-test")


@pytest.mark.parametrize("argv", [
    ["verify", "nope"],
    ["verify", "sod-x", "--cells", "0"],
    ["verify", "sod-x", "--cells", "-5"],
    ["verify", "sod-x", "--cfl", "0"],
    ["verify", "sod-x", "--cfl", "1.5"],
    ["verify", "all", "--cfl", "-0.1"],
    ["verify", "sod-x", "--cells", "4"],
    ["verify", "all", "--cells", "10"],
    ["verify", "sod-x", "--cfl", "1e-300"],
    ["verify", "all", "--cfl", "0.01"],
    ["verify", "sod-x", "--cells", "100000"],
    ["verify", "blast2d", "--cells", "100000"],
    ["verify", "all", "--cells", "100000"],
    ["verify", "dem-collision", "--cells", "5"],
])
def test_bad_input_one_line_exit_2(argv, capsys, tmp_path):
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""                       # validated before the table header
    err = cap.err.strip()
    assert err.startswith("cavitypde verify: error:") and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_non_integer_cells_is_one_line_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["verify", "--cells", "abc", "sod-x"])
    assert exc.value.code == 2
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert cap.out == "" and "\n" not in err and "--cells" in err and "'abc'" in err


def test_2d_problem_writes_vtu_with_units(tmp_path):
    import meshio

    out = tmp_path / "q"
    assert main(["verify", "conservation", "--cells", "6", "--out", str(out)]) == 0
    mesh = meshio.read(out / "field.vtu")
    names = set(mesh.cell_data)
    assert {"rho_kg_m3", "P_Pa", "u_m_s", "T_K", "alpha_g"} <= names
    assert len(mesh.cell_data["P_Pa"][0]) == 36
    assert "field" not in json.loads((out / "result.json").read_text())


def test_failed_check_says_why(tmp_path, capsys):
    from cavitypde.verify.common import record

    def low_order(cells=None):
        return record("low-order", 0.40, 0.75, "observed order", {"x": [0.0, 1.0], "y": [1.0, 2.0]},
                      [("x", [("y", "-", "y")], "y")], kind="order")

    verify.register("low-order-test", low_order)
    try:
        assert main(["verify", "low-order-test", "--out", str(tmp_path / "lo")]) == 1
        out = capsys.readouterr().out
        assert "FAILED: order 0.4 < 0.75" in out and "order" in out.splitlines()[1]
    finally:
        verify.PROBLEMS.pop("low-order-test")


def test_particle_problems_pass():
    r = verify.run("dem-collision")
    assert r["passed"] and r["error"] < 0.01 and r["elastic_energy_error"] < 1e-6
    r = verify.run("coupled-momentum", 4)
    assert r["passed"] and r["error"] < 1e-13 and r["parcel_mass_exact"]
