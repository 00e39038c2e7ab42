"""Hostile input to the porous commands: one-line errors (exit 2) or correct answers, never a traceback;
FiPy immune to FIPY_SOLVERS and sys.argv; renamed columns; progress; non-convergence reported."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from cavitypde.cli.main import main
from cavitypde.errors import CavityInputError, SolverFailure
from cavitypde.porous import exact

RING = ["--R", "0.01", "--Rm", "0.05", "--d-p", "4e-4", "--cells", "40"]


def _one_line_error(capsys, command):
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cavitypde {command}: error:") and "\n" not in err, err
    return err


def test_fipy_solvers_env_and_argv_are_ignored(tmp_path):
    """FIPY_SOLVERS=petsc (not installed) and --petsc/--trilinos in sys.argv: FiPy still imports with the
    SciPy suite and the explicit solver is used (before: ImportError traceback)."""
    env = {**os.environ, "FIPY_SOLVERS": "petsc", "MPLBACKEND": "Agg"}
    code = ("import sys; sys.argv = ['cavitypde', '--petsc', '--trilinos', '--inline']\n"
            "from cavitypde.cli.main import main\n"
            "rc = main(['leakoff', '--R', '0.01', '--Rm', '0.05', '--P', '3e5', '--d-p', '4e-4', '--cells', '30',"
            " '--json'])\n"
            "import os, json; print(json.dumps({'rc': rc, 'env': os.environ.get('FIPY_SOLVERS'), "
            "'argv': sys.argv[1:]}))\n")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    tail = json.loads(r.stdout.strip().splitlines()[-1])
    assert tail == {"rc": 0, "env": "petsc", "argv": ["--petsc", "--trilinos", "--inline"]}  # restored
    assert "Traceback" not in r.stderr


def test_leakoff_at_ambient_pressure(capsys):
    """P = P0: no leak-off; every velocity is 0 and the ratios are null (before: ZeroDivisionError)."""
    assert main(["leakoff", *RING, "--P", "1e5", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["u_resolved_m_s"] == 0.0 and rep["u_exact_m_s"] == 0.0 and rep["u_eq314_m_s"] == 0.0
    assert rep["ratio_eq314_to_resolved"] is None and rep["status"] == 0


@pytest.mark.parametrize("argv, needle", [
    (["--P", "3e5", "--grading", "2", "--cells", "200"], "grading"),  # before: "Factor is exactly singular"
    (["--P", "3e5", "--d-p", "1e150"], "--d-p"),  # before: nan printed, exit 0
    (["--P", "1e300"], "--P"),  # overflow of P^2 downstream
    (["--P", "3e5", "--cells", "1000000000"], "--cells"),  # before: MemoryError
    (["--P", "3e5", "--transient", "1"], "--out"),  # before: silently ignored
    (["--P", "3e5", "--Rm", "0.005"], "--Rm"),  # names the option, not R_m
    (["--P", "3e5", "--mu", "0"], "--mu"),
    (["--P", "3e5", "--alpha-g", "1.5"], "--alpha-g"),
])
def test_leakoff_bad_values_one_line(argv, needle, capsys, tmp_path):
    args = list(RING)
    for flag in ("--d-p", "--cells", "--Rm"):
        if flag in argv and flag in args:
            i = args.index(flag)
            del args[i:i + 2]
    assert main(["leakoff", *args, *argv]) == 2
    assert needle in _one_line_error(capsys, "leakoff")


def test_grading_two_is_usable_with_few_cells(capsys):
    """The documented range [0.5, 2] holds where the system is not singular: 2 with 20 cells works."""
    assert main(["leakoff", "--R", "0.01", "--Rm", "0.05", "--P", "3e5", "--d-p", "4e-4", "--cells", "20",
                 "--grading", "2", "--law", "darcy", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["status"] == 0 and abs(rep["resolved_vs_exact_rel_error"]) < 0.05


def test_exact_solutions_refuse_overflowing_values():
    med = exact.Medium(d_p=4e-4)
    with pytest.raises(CavityInputError, match="P"):
        exact.steady_flux(0.01, 0.05, 1e200, med, "ergun-local")
    with pytest.raises(CavityInputError, match="R_m"):
        exact.steady_flux(0.01, 1e300, 2e5, med, "darcy")
    with pytest.raises(CavityInputError, match="d_p"):
        exact.Medium(d_p=1e150)
    # the largest accepted values give finite closed forms ...
    big = (1e-6, exact.MAX_LENGTH, exact.MAX_PRESSURE, exact.Medium(d_p=exact.MAX_D_P))
    for law in ("darcy", "ergun-local"):
        assert np.isfinite(exact.steady_flux(*big, law)) and exact.steady_flux(*big, law) > 0
    # ... while Newton's method of ergun-ambient says that it did not converge there instead of
    # returning an iterate (it converges over the paper's range and well beyond it)
    with pytest.raises(SolverFailure, match="did not converge"):
        exact.steady_flux(*big, "ergun-ambient")
    m = exact.steady_flux(1e-4, 0.5, 1e8, exact.Medium(d_p=1e-3), "ergun-ambient")
    # P/P0 = 1000: the two methods agree to 2e-8 (the reference integrates a steep profile)
    assert m == pytest.approx(exact.ergun_ambient_reference(1e-4, 0.5, 1e8, exact.Medium(d_p=1e-3)), rel=1e-7)


def test_ergun_ambient_fast_reports_non_convergence():
    """maxiter = 1 used to return a flux 61% off without a word; now SolverFailure says so."""
    med = exact.Medium(d_p=1e-3)
    with pytest.raises(SolverFailure, match="did not converge in 1 iterations"):
        exact.ergun_ambient_fast(0.00128, 0.064, 2e6, med, maxiter=1)
    ref = exact.ergun_ambient_reference(0.00128, 0.064, 2e6, med)
    assert float(exact.ergun_ambient_fast(0.00128, 0.064, 2e6, med)) == pytest.approx(ref, rel=1e-10)
    with pytest.raises(CavityInputError):
        exact.ergun_ambient_fast(0.01, 0.05, 2e5, med, maxiter=0)


@pytest.mark.parametrize("every", ["0", "30", "31", "-1"])
def test_audit_every_out_of_range(every, capsys, tmp_path):
    """n_out = 30: --every 0 (before: quietly replaced by 1) and --every >= n_out (before: traceback)."""
    out = tmp_path / "a"
    assert main(["leakoff-audit", "S3", "--set", "t_end_star=0.2", "--set", "n_out=30", "--every", every,
                 "--out", str(out)]) == 2
    assert "--every" in _one_line_error(capsys, "leakoff-audit") and not out.exists()


def test_audit_columns_and_progress(tmp_path, capsys):
    """audit.csv columns carry units and no paper symbol (R_cavity_m, not R_m); fipy audits report progress."""
    from cavitypde.io.output import read_csv

    out = tmp_path / "a"
    assert main(["leakoff-audit", "S3", "--set", "t_end_star=0.2", "--set", "n_out=12", "--every", "4",
                 "--method", "fipy", "--cells", "24", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    cols = read_csv(out / "audit.csv")
    assert {"t_s", "t_star", "R_cavity_m", "R_outer_m", "P_cavity_Pa", "u_leak_model_m_s"} <= set(cols)
    assert "R_m" not in cols and "P_Pa" not in cols
    assert "leakoff-audit S3: 100%" in cap.err


def test_leakoff_json_columns_and_transient_progress(tmp_path, capsys):
    out = tmp_path / "t"
    ring = ["--R", "0.01", "--Rm", "0.05", "--d-p", "4e-4", "--cells", "12"]
    assert main(["leakoff", *ring, "--P", "3e5", "--law", "darcy", "--transient", "0.2", "--out", str(out),
                 "--json"]) == 0
    cap = capsys.readouterr()
    rep = json.loads(cap.out)
    assert set(rep["inputs"]) >= {"R_cavity_m", "R_outer_m", "P_cavity_Pa"} and "R_m" not in rep["inputs"]
    assert (out / "series.pvd").is_file() and rep["transient"]["steps"] > 10
    assert "leakoff --transient: 100%" in cap.err


def test_map_figure_darcy_log_ratio(tmp_path):
    """The Darcy map is drawn on a log-ratio scale: its colour bar is labelled with ratios spanning > 10x."""
    import matplotlib

    matplotlib.use("Agg")
    from cavitypde.plot import leakmap as plm
    from cavitypde.porous import leakmap

    cols = leakmap.compute_map(3, 3, 2, method="exact", workers=1)
    files = plm.map_figures(cols, tmp_path)
    assert [f.name for f in files] == ["map_ratio_314_ambient.png", "map_ratio_314_local.png",
                                       "map_ratio_darcy_local.png"]
    assert dict((k, s) for k, _, s in plm.MAPS)["ratio_darcy_local"] == "log-ratio"
    assert cols["ratio_darcy_local"].max() / cols["ratio_darcy_local"].min() > 10  # why a log scale is needed
