"""Regression data for three documented map points, the map command's structure and determinism."""

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.porous import leakmap

R_OUTER = 0.064
#: (P/P0, R_m/R, d_p [m]) -> (u314/u_ergun-ambient, u314/u_ergun-local, u_darcy/u_ergun-local); exact
#: solutions, regression tolerance 1e-9 relative (the solvers agree with their references to ~1e-11).
#: These are the three points quoted in docs/leakoff.md.  Provenance: the code's output at commit e36fdea
#: (2026-12-14), unchanged since, from
#: ``python -c "from cavitypde.porous import leakmap; print(leakmap.map_point(2.0, 2.0, 9e-5, 0.064, 'exact'))"``
#: (likewise for the other two points); the FiPy test below checks them independently to 0.3%.
POINTS = {
    (2.0, 2.0, 9e-5): (1.024443992178235, 1.0908977521791319, 1.2383665402956237),
    (5.0, 10.0, 4e-4): (1.0087563125585153, 1.8220527117351988, 13.512787091988924),
    (20.0, 50.0, 1e-3): (0.8569427901433893, 3.1227128838852285, 288.3273530041418),
}


@pytest.mark.parametrize("pt", list(POINTS))
def test_map_point_regression_exact(pt):
    row = leakmap.map_point(*pt, R_OUTER, "exact")
    got = (row["ratio_314_ambient"], row["ratio_314_local"], row["ratio_darcy_local"])
    np.testing.assert_allclose(got, POINTS[pt], rtol=1e-9)


@pytest.mark.parametrize("pt", list(POINTS))
def test_map_point_fipy_agrees(pt):
    """FiPy at the map's resolution (48 cos-graded cells) reproduces the ratios to 0.3%."""
    row = leakmap.map_point(*pt, R_OUTER, "fipy", 48)
    got = (row["ratio_314_ambient"], row["ratio_314_local"], row["ratio_darcy_local"])
    np.testing.assert_allclose(got, POINTS[pt], rtol=3e-3)
    assert abs(row["fipy_error_ambient"]) < 3e-3 and abs(row["fipy_error_local"]) < 3e-3


def test_map_parallel_equals_serial():
    """A 2x3x2 map: 2 workers give bit-identical columns to 1 worker (in this process)."""
    a = leakmap.compute_map(2, 3, 2, method="fipy", cells=16, workers=1, progress=False, chunk=3)
    b = leakmap.compute_map(2, 3, 2, method="fipy", cells=16, workers=2, progress=False, chunk=3)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    # the grid covers the paper's range
    assert a["P_ratio"].min() == pytest.approx(1.01) and a["P_ratio"].max() == pytest.approx(20)
    assert a["Rm_over_R"].max() == pytest.approx(50) and a["d_p_m"].min() == pytest.approx(5e-5)


def test_region_statement_hand_built():
    """Four points with errors 1%, 10%, 30%, 4%: the fractions, thresholds and per-d_p shares by hand."""
    cols = {"ratio_314_ambient": np.array([1.01, 0.9, 1.3, 1.04]), "Re_star_ambient": np.array([1.0, 5.0, 20.0, 3.0]),
            "P_ratio": np.array([1.5, 2.0, 10.0, 3.0]), "d_p_m": np.array([1e-4, 1e-4, 4e-4, 4e-4])}
    s = leakmap.region_statement(cols, "ratio_314_ambient")
    assert s["points"] == 4 and s["min_ratio"] == 0.9 and s["max_ratio"] == 1.3
    assert s["max_abs_error"] == pytest.approx(0.3)
    # 5%: points 1 and 4 pass; the failing ones have Re* 5, 20 and P/P0 2, 10
    assert s["fraction_within_5pct"] == 0.5
    assert s["Re_star_below_which_within_5pct"] == 5.0 and s["P_ratio_below_which_within_5pct"] == 2.0
    assert s["fraction_within_5pct_by_d_p"] == {"100um": 0.5, "400um": 0.5}
    # 20%: only point 3 fails
    assert s["fraction_within_20pct"] == 0.75
    assert s["Re_star_below_which_within_20pct"] == 20.0 and s["P_ratio_below_which_within_20pct"] == 10.0
    assert s["fraction_within_20pct_by_d_p"] == {"100um": 1.0, "400um": 0.5}
    # everything within: the thresholds are infinite
    cols["ratio_314_ambient"] = np.ones(4)
    s = leakmap.region_statement(cols, "ratio_314_ambient")
    assert s["fraction_within_5pct"] == 1.0 and s["Re_star_below_which_within_5pct"] == float("inf")


def test_progress_reports_points_done():
    """compute_map reports the points done to a cavitypde.progress.Progress (plain lines off a terminal)."""
    import io

    from cavitypde.progress import Progress

    buf = io.StringIO()
    with Progress(8, "leakoff-map", "point", stream=buf, min_interval=0.0) as bar:
        leakmap.compute_map(2, 2, 2, method="exact", workers=1, progress=bar, chunk=2)
    lines = buf.getvalue().splitlines()
    assert len(lines) == 4 and lines[-1].startswith("leakoff-map: 100% 8/8 point") and "\r" not in buf.getvalue()


def test_map_bad_input():
    with pytest.raises(CavityInputError):
        leakmap.compute_map(1, 3, 2, progress=False)
    with pytest.raises(CavityInputError):
        leakmap.compute_map(3, 3, 2, method="magic", progress=False)
    for kw in ({"cells": 1}, {"workers": 0}, {"workers": -2}, {"cells": 2.5}):
        with pytest.raises(CavityInputError):
            leakmap.compute_map(2, 2, 2, progress=False, **kw)


@pytest.mark.parametrize("argv", [["--cells", "1"], ["--workers", "0"], ["--workers", "-1"]])
def test_map_cli_bad_counts_before_progress(argv, tmp_path, capsys):
    """Bad --cells / --workers: one-line error, exit 2, no progress bar, nothing written."""
    from cavitypde.cli.main import main

    out = tmp_path / "m"
    rc = main(["leakoff-map", "--out", str(out), "--n-P", "2", "--n-ratio", "2", "--n-dp", "2", *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("cavitypde leakoff-map: error:") and "\n" not in err
    assert "[" not in err and "/8" not in err  # the bar is "leakoff-map [###...] k/8"
    assert not out.exists()
