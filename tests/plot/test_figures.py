"""The figure functions on tiny runs: each writes a PNG that is not blank, and carries what a reader
needs (scaling-law legend entries, override text, injection end, free surface, <= 6 curves a panel)."""

import subprocess
import sys

import numpy as np
import pytest

from cavitypde.cases import load_case
from cavitypde.model import asymmetric, equivalent, symmetric
from cavitypde.plot import asymmetric as A
from cavitypde.plot import figures as F
from cavitypde.plot.style import overrides_text


def _not_blank(path):
    """A non-empty PNG whose pixels vary (a blank or single-colour canvas has zero variance)."""
    import matplotlib.image as mpimg

    assert path.is_file() and path.stat().st_size > 1000
    img = mpimg.imread(path)[..., :3]
    assert img.std() > 0.02, f"{path.name} looks blank (pixel std {img.std():.3g})"
    # something besides the background: at least 1 % of the pixels differ from the most common one
    flat = img.reshape(-1, 3)
    vals, counts = np.unique(np.round(flat, 2), axis=0, return_counts=True)
    assert 1 - counts.max() / flat.shape[0] > 0.01


@pytest.fixture(autouse=True)
def _low_dpi(monkeypatch):
    """Smaller PNGs keep these tests fast; what is drawn does not depend on the resolution."""
    from cavitypde.plot import style

    monkeypatch.setattr(style, "DPI", 60)


@pytest.fixture(scope="module")
def sym():
    """Two short symmetric runs (S1, S4) with few output points."""
    return [symmetric.solve(load_case(c, n_out=60, t_end_star=0.5).params) for c in ("S1", "S4")]


@pytest.fixture(scope="module")
def buried():
    """Short per-direction and equivalent-circle runs of N1 and N4 (8 directions)."""
    out = {}
    for c in ("N1", "N4"):
        p = load_case(c, n_out=40, n_dir=8, t_end_star=0.3).params
        out[c] = {"asymmetric": asymmetric.solve(p), "equivalent": equivalent.solve(p)}
    return out


def _labels(fig):
    return [lab for ax in fig.axes for lab in ax.get_legend_handles_labels()[1]] + \
        [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def test_radius_figure_legend_has_scaling_line(sym, tmp_path):
    fig = F.radius_figure(sym, ["S1", "S4"], tmp_path / "r.png", return_fig=True)
    _not_blank(tmp_path / "r.png")
    labels = _labels(fig)
    assert any("C_R" in s and "t^{*1/2}" in s for s in labels), labels
    assert any(s.startswith("S1 (") and f"{sym[0].params.C_R:.3g}" in s for s in labels), labels
    # one dashed scaling line per case, drawn from the case's own C_R
    dashed = [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "--" and len(ln.get_xdata())]
    assert len(dashed) == 2
    x, y = dashed[1].get_data()
    np.testing.assert_allclose(y, sym[1].params.C_R * np.sqrt(x), rtol=1e-12)


def test_overpressure_figure_legend(sym, tmp_path):
    fig = F.overpressure_figure(sym, ["S1", "S4"], tmp_path / "p.png", return_fig=True)
    _not_blank(tmp_path / "p.png")
    labels = _labels(fig)
    assert any("C_P" in s for s in labels) and any("0.01" in s for s in labels)


def test_comparison_figure_distinguishes_and_notes_overlap(tmp_path):
    p = load_case("S7", n_out=60, t_end_star=0.5).params
    groups = {"adiabatic": symmetric.solve(p), "isothermal": symmetric.solve(p.replace(thermo="isothermal")),
              "no leak-off": symmetric.solve(p.replace(leak="none"))}
    fig = F.comparison_figure(groups, tmp_path / "c.png", "S7", return_fig=True)
    _not_blank(tmp_path / "c.png")
    lines = [ln for ln in fig.axes[0].get_lines() if ln.get_label() in groups]
    styles = {(ln.get_linestyle(), ln.get_marker()) for ln in lines}
    assert len(lines) == 3 and len(styles) == 3  # every curve its own line style and marker
    # the overlap note names exactly the pairs within 1 %, computed independently here
    texts = [t.get_text() for t in fig.axes[0].texts]
    a, b = groups["adiabatic"], groups["isothermal"]
    close = np.max(np.abs(a.R_star - np.interp(a.t_star, b.t_star, b.R_star)) / b.R_star) < 0.01
    assert any("'adiabatic' and 'isothermal' overlap" in t for t in texts) == bool(close)
    assert not any("no leak-off" in t for t in texts)  # leak-off changes R* by far more than 1 %
    # identical curves always overlap; distinct ones by more than 1 % do not
    assert F.overlapping_pairs({"one": a, "two": a}) == [("one", "two", 0.0)]
    assert F.overlapping_pairs({"a": a, "none": groups["no leak-off"]}) == []


def test_run_figure_panels_injection_end_and_overrides(tmp_path):
    c = load_case("S4", n_out=80, t_end_star=2.0, d_p=4e-4, leak="darcy")
    res = symmetric.solve(c.params)
    fig = F.run_figure(res, tmp_path / "run.png", label="S4", overrides=["d_p=4e-4", "leak=darcy"], return_fig=True)
    _not_blank(tmp_path / "run.png")
    a1, a2 = fig.axes[:2]
    assert "[mm]" in a1.get_ylabel() and "[ms]" in a1.get_xlabel()
    labels = _labels(fig)
    assert any("S4, d_p=4e-4, leak=darcy" in s for s in labels), labels
    # the injection end: a vertical line at t_inj [ms] on the left, t_inj/t_c on the right
    t_inj = c.params.t_injection
    vl = [ln for ln in a1.get_lines() if np.allclose(ln.get_xdata(), t_inj * 1e3)]
    vr = [ln for ln in a2.get_lines() if np.allclose(ln.get_xdata(), t_inj / c.params.t_c)]
    assert vl and vr
    # the dimensional curve is R [mm] against t [ms]
    curve = a1.get_lines()[0]
    np.testing.assert_allclose(curve.get_ydata(), res.R * 1e3)
    np.testing.assert_allclose(curve.get_xdata(), res.t * 1e3)
    assert any("C_R" in s for s in labels) and any("C_P" in s for s in labels)


def test_run_figure_buried_and_mapping_overrides(buried, tmp_path):
    res = buried["N4"]["asymmetric"]
    fig = F.run_figure(res, tmp_path / "n4.png", label="N4", overrides={"Q_E": 1e5}, return_fig=True)
    _not_blank(tmp_path / "n4.png")
    assert "R_{eff}" in fig.axes[0].get_ylabel()
    assert any("N4, Q_E=1e+05" in s for s in _labels(fig))


def test_overrides_text():
    assert overrides_text(None) == "" and overrides_text([]) == ""
    assert overrides_text(["d_p=4e-4", " leak=darcy "]) == "d_p=4e-4, leak=darcy"
    assert overrides_text({"d_p": 4e-4, "leak": "darcy", "n_out": 50}) == "d_p=0.0004, leak=darcy, n_out=50"


def test_outline_panels_free_surface_and_legend_inside(buried, tmp_path):
    res = [buried[c]["asymmetric"] for c in ("N1", "N4")]
    fig = A.outline_panels(res, ["N1", "N4"], tmp_path / "o.png", times=(0.1, 0.2, 0.3), return_fig=True)
    _not_blank(tmp_path / "o.png")
    for ax in fig.axes:
        surf = [ln for ln in ax.get_lines() if np.allclose(ln.get_ydata(), 1.0) and "free surface" in ln.get_label()]
        assert surf, "no free-surface line at z/D_b = 1"
    assert len(fig.legends) == 1
    renderer = fig.canvas.get_renderer()
    box = fig.legends[0].get_window_extent(renderer)
    fb = fig.bbox
    assert fb.x0 <= box.x0 and box.x1 <= fb.x1 and fb.y0 <= box.y0 and box.y1 <= fb.y1
    labels = _labels(fig)
    assert sum(s.startswith("t* =") for s in [t.get_text() for t in fig.legends[0].get_texts()]) == 3
    assert any("free surface" in s for s in labels)
    # the outline is R(theta)/D_b in the plane: its bottom point (theta = 0) is at z = -R(0)/D_b
    r0 = res[0].extra["R_dir"][-1][0] / res[0].params.L
    outline = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("t* =")][-1]
    assert outline.get_ydata()[0] == pytest.approx(-r0)


def test_outline_figure(buried, tmp_path):
    fig = A.outline_figure(buried["N1"]["asymmetric"], tmp_path / "o1.png", times=(0.1, 0.3), return_fig=True)
    _not_blank(tmp_path / "o1.png")
    assert any("free surface" in s for s in _labels(fig))


def test_panel_sizes():
    assert A.panel_sizes(18, 2) == [3] * 6  # paper figure 10: N8-N25 with both models
    assert A.panel_sizes(7, 2) == [3, 2, 2]
    assert A.panel_sizes(2, 2) == [2]
    assert A.panel_sizes(7, 1) == [4, 3] and A.panel_sizes(6, 1) == [6]
    assert A.panel_sizes(5, 7) == [1] * 5  # more models than the limit: one case a panel


def test_effective_radius_small_multiples(buried, tmp_path):
    groups = {f"case{i}": buried["N1" if i % 2 else "N4"] for i in range(7)}  # 7 cases x 2 models
    fig = A.effective_radius_figure(groups, tmp_path / "e.png", title="7 cases", return_fig=True)
    _not_blank(tmp_path / "e.png")
    visible = [ax for ax in fig.axes if ax.get_visible() and ax.get_lines()]
    counts = [sum(1 for ln in ax.get_lines() if len(ln.get_xdata())) for ax in visible]
    assert counts == [6, 4, 4] and max(counts) <= A.MAX_CURVES_PER_PANEL
    names = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("per-direction" in s for s in names) and any("equivalent" in s for s in names)


def test_experiment_figure(buried, tmp_path):
    res = buried["N1"]["equivalent"]
    t = np.linspace(5e-3, 0.03, 6)
    R = np.interp(t, res.t, res.R) * 1.05
    A.experiment_figure(t, R, {"equivalent": (res.t, res.R)}, tmp_path / "x.png", D_b=res.params.L,
                        t_c=res.params.t_c, C_R=res.params.C_R)
    _not_blank(tmp_path / "x.png")


def test_no_backend_or_pyplot_at_import():
    """Importing the numerics or the figure modules selects no backend and loads no pyplot."""
    code = ("import sys; import cavitypde.model.symmetric, cavitypde.model.asymmetric, cavitypde.plot.figures, "
            "cavitypde.plot.asymmetric, cavitypde.plot.show, cavitypde.plot.style; "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    env = {k: v for k, v in __import__("os").environ.items() if k != "MPLBACKEND"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr


def test_run_figure_short_and_failed_runs(tmp_path):
    """A run that ends before the injection does, and a failure with no output at all, still plot."""
    from cavitypde.model.result import CavityResult

    c = load_case("S1", n_out=30, t_end_star=0.5)
    res = symmetric.solve(c.params)
    fig = F.run_figure(res, tmp_path / "short.png", label="S1", return_fig=True)
    _not_blank(tmp_path / "short.png")
    assert any("after the last output" in s for s in _labels(fig))
    assert fig.axes[0].get_xlim()[1] < 0.6 * c.params.t_c * 1e3  # the axis is not stretched to t_inj
    p = c.params
    empty = np.array([])
    failed = CavityResult(t=empty, R=empty, Rdot=empty, P=empty, u_l=empty, R_m=empty, params=p, status=-1,
                          message="symmetric: step size collapsed at t = 1e-6 s")
    fig = F.run_figure(failed, tmp_path / "failed.png", label="S1", return_fig=True)
    assert (tmp_path / "failed.png").stat().st_size > 1000
    assert any("step size collapsed" in t.get_text() for t in fig.texts)
