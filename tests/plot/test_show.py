"""``cavitypde.plot.show``: field summary with units, off-screen renders, one-line errors for bad files."""

import meshio
import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.plot import show


def _grid(n=4):
    pts = np.array([[x, y, 0.0] for y in range(n + 1) for x in range(n + 1)], float)
    quads = np.array([[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i]
                      for j in range(n) for i in range(n)])
    return pts, quads


@pytest.fixture(scope="module")
def vtu(tmp_path_factory):
    """A 4 x 4 quad mesh with a pressure, a velocity vector, a dimensionless and a point field."""
    pts, quads = _grid()
    P = 1.0e5 + 250.0 * np.arange(16.0)
    u = np.zeros((16, 3))
    u[:, 0], u[:, 1] = 3.0, 4.0  # |u| = 5 everywhere
    u[5, :2] = 0.6, 0.8  # |u| = 1 in one cell
    path = tmp_path_factory.mktemp("vtk") / "ring.vtu"
    meshio.write(path, meshio.Mesh(pts, [("quad", quads)],
                                   cell_data={"P_Pa": [P], "u_m_s": [u], "Re_star": [np.full(16, 2.5)]},
                                   point_data={"T_K": 290.0 + np.arange(25.0)}))
    return path


@pytest.mark.parametrize("name, unit", [("P_Pa", "Pa"), ("u_leak_m_s", "m/s"), ("rho_kg_m3", "kg/m^3"),
                                        ("R_cavity_m", "m"), ("t_s", "s"), ("T_K", "K"), ("Re_star", "-"),
                                        ("P", "Pa"), ("rho", "kg/m^3"), ("alpha_g", "-"), ("mu_g_Pa_s", "Pa s"),
                                        ("K_KC_m2", "m^2"), ("id", "-"), ("weird", "?"), ("m", "?")])
def test_unit_of(name, unit):
    assert show.unit_of(name) == unit


def test_info_one_line_per_field_with_unit_and_range(vtu):
    lines = show.info(vtu)
    assert len(lines) == 4
    by_name = {ln.split()[0]: ln for ln in lines}
    assert set(by_name) == {"P_Pa", "u_m_s", "Re_star", "T_K"}
    assert by_name["P_Pa"].split() == ["P_Pa", "[Pa]", "cell", "min", "1e+05", "max", "1.038e+05"]
    assert "[m/s]" in by_name["u_m_s"] and "3 components" in by_name["u_m_s"]
    assert by_name["u_m_s"].endswith("min 1  max 5")  # the magnitude of the vectors
    assert by_name["T_K"].split()[1:3] == ["[K]", "point"] and by_name["T_K"].endswith("min 290  max 314")
    assert "[-]" in by_name["Re_star"] and all("\n" not in ln for ln in lines)


def test_info_pvd_index(vtu, tmp_path):
    pts, quads = _grid(2)
    for k in range(2):
        meshio.write(tmp_path / f"s{k}.vtu", meshio.Mesh(pts, [("quad", quads)], cell_data={"P_Pa": [np.full(4, 1e5 * (1 + k))]}))
    pvd = tmp_path / "series.pvd"
    pvd.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1"><Collection>\n'
                   '<DataSet timestep="0.0" file="s0.vtu"/>\n<DataSet timestep="0.5" file="s1.vtu"/>\n'
                   '</Collection></VTKFile>\n')
    assert show.info(pvd)[0].endswith("min 2e+05  max 2e+05")  # the last dataset by default
    assert show.info(pvd, index=0)[0].endswith("min 1e+05  max 1e+05")
    with pytest.raises(CavityInputError, match="index = 5 is out of range"):
        show.info(pvd, index=5)


def test_render_not_blank_with_titled_colorbar(vtu, tmp_path, capfd):
    import matplotlib.image as mpimg

    out = show.render(vtu, "P_Pa", tmp_path / "p.png", window_size=(400, 360))
    img = mpimg.imread(out)[..., :3]
    assert img.shape[:2] == (360, 400) and img.std() > 0.05
    assert show.colorbar_title("P_Pa") == "P_Pa [Pa]" and show.colorbar_title("rho") == "rho [kg/m^3]"
    assert show.colorbar_title("weird") == "weird"
    err = capfd.readouterr().err
    assert "X server" not in err and err == ""


def _assert_one_line_error(fn, capfd, needle):
    capfd.readouterr()
    with pytest.raises(CavityInputError) as exc:
        fn()
    msg = str(exc.value)
    assert "\n" not in msg and needle in msg, msg
    cap = capfd.readouterr()
    assert cap.err == "" and cap.out == "", (cap.out, cap.err)  # nothing from VTK or meshio on fd 1/2


def test_corrupt_vtu_one_line_nothing_on_stderr(vtu, tmp_path, capfd):
    bad = tmp_path / "bad.vtu"
    bad.write_bytes(vtu.read_bytes()[:700] + b"garbage<<<")
    _assert_one_line_error(lambda: show.info(bad), capfd, "bad.vtu")
    _assert_one_line_error(lambda: show.load(bad, "P_Pa"), capfd, "bad.vtu")


def test_corrupt_vtp_and_pvd_one_line(tmp_path, capfd):
    vtp = tmp_path / "bad.vtp"
    vtp.write_text("<VTKFile type='PolyData'><garbage")
    _assert_one_line_error(lambda: show.info(vtp), capfd, "bad.vtp")
    pvd = tmp_path / "bad.pvd"
    pvd.write_text("<VTKFile><Collection><DataSet")
    _assert_one_line_error(lambda: show.info(pvd), capfd, "bad.pvd")
    missing = tmp_path / "m.pvd"
    missing.write_text('<VTKFile><Collection><DataSet timestep="0" file="nope.vtu"/></Collection></VTKFile>')
    _assert_one_line_error(lambda: show.info(missing), capfd, "nope.vtu")


def test_load_unknown_field_and_missing_file(vtu, tmp_path, capfd):
    _assert_one_line_error(lambda: show.load(vtu, "nope"), capfd, "accepted P_Pa | u_m_s | Re_star | T_K")
    _assert_one_line_error(lambda: show.info(tmp_path / "missing.vtu"), capfd, "does not exist")
    txt = tmp_path / "x.txt"
    txt.write_text("x")
    _assert_one_line_error(lambda: show.info(txt), capfd, "accepted .vtu")
