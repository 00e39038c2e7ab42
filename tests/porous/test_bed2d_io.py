"""VTK round trip of a bed solution (meshio) and a non-blank off-screen pyvista render."""

import numpy as np
import pytest

from cavitypde.porous import bed2d
from cavitypde.porous import exact as ex


@pytest.fixture(scope="module")
def sol():
    return bed2d.solve_steady(bed2d.circle_geometry(0.01, 0.02), 3e5, ex.Medium(d_p=4e-4), "ergun-local",
                              resolution=24, tol=1e-9)


def test_vtk_round_trip(sol, tmp_path):
    import meshio

    from cavitypde.io.vtk_porous import write_bed_vtu

    f, line = write_bed_vtu(tmp_path, sol)
    m = meshio.read(f)
    n = sum(len(c.data) for c in m.cells)
    assert n == sol.n_cells
    P = np.concatenate(m.cell_data["P_Pa"])
    blocks, order = sol.mesh.cell_blocks()
    np.testing.assert_array_equal(P, np.concatenate([sol.P[o] for o in order]))
    assert np.all(P >= sol.medium.P0 * (1 - 1e-9)) and np.all(P <= 3e5 * (1 + 1e-9))
    vel = np.concatenate(m.cell_data["velocity_m_s"])
    assert vel.shape == (n, 3) and np.all(np.isfinite(vel))
    lm = meshio.read(line)
    assert lm.cells[0].type == "line" and len(lm.cells[0].data) == sol.u_l.size
    np.testing.assert_allclose(lm.cell_data["u_leak_m_s"][0], sol.u_l)
    assert "<FieldData>" in f.read_text() and "mdot_cavity_kg_m_s" in f.read_text()


def test_render_not_blank(sol, tmp_path):
    from PIL import Image

    from cavitypde.io.vtk_porous import write_bed_vtu
    from cavitypde.plot.bed2d import render_field

    f, line = write_bed_vtu(tmp_path, sol)
    png = render_field(f, line, tmp_path / "P.png")
    img = np.asarray(Image.open(png).convert("RGB"), float)
    assert img.shape[0] > 100 and img.std() > 10.0  # not a uniform image
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # a colour map, not two colours
