"""VTK time series of the gas fields: meshio round trip and a ParaView-style reader."""

import numpy as np

from cavitypde.io.vtk import read_gas_series, write_result
from cavitypde.pic.gas import solve
from cavitypde.pic.params import GasParams


def _result():
    pr = GasParams(nx=6, ny=4, lx=0.024, ly=0.016, bc="wall", x0=0.1)
    W = np.zeros((4, 6, 4))
    W[0] = 1.18
    W[3] = 1e5
    W[3, :3] = 1.5e5
    alpha = np.linspace(0.4, 1.0, 24).reshape(6, 4)
    return solve(pr, W, 2e-5, t_eval=[0.0, 1e-5], alpha_g=alpha)


def test_roundtrip_through_meshio(tmp_path):
    res = _result()
    pvd = write_result(tmp_path, res)
    series = read_gas_series(pvd)
    assert [t for t, _ in series] == list(res.t)
    for k, (t, mesh) in enumerate(series):
        cd = {n: v[0] for n, v in mesh.cell_data.items()}
        # x-fastest cell numbering: reshape (ny, nx) and transpose back to [i, j]
        back = lambda a: np.asarray(a).reshape(4, 6).T
        np.testing.assert_array_equal(back(cd["rho_kg_m3"]), res.rho[k])
        np.testing.assert_array_equal(back(cd["P_Pa"]), res.p[k])
        np.testing.assert_array_equal(back(cd["u_m_s"][:, 0]), res.u[k])
        np.testing.assert_array_equal(back(cd["u_m_s"][:, 1]), res.v[k])
        np.testing.assert_allclose(back(cd["T_K"]), res.T[k], rtol=1e-15)
        np.testing.assert_array_equal(back(cd["alpha_g"]), res.alpha_g)
        assert mesh.points.shape == (35, 3)
        assert mesh.points[:, 0].min() == 0.1
    # cell 0 is the lower-left cell: its first node is the domain corner
    q = series[0][1].cells_dict["quad"][0]
    assert np.allclose(series[0][1].points[q[0]], [0.1, 0.0, 0.0])


def test_pvd_opens_in_pyvista(tmp_path):
    import pyvista as pv

    res = _result()
    pvd = write_result(tmp_path, res)
    reader = pv.get_reader(str(pvd))
    assert np.allclose(reader.time_values, res.t)
    reader.set_active_time_value(res.t[-1])
    mesh = reader.read()[0]
    assert mesh.n_cells == 24
    assert np.allclose(np.sort(mesh.cell_data["P_Pa"]), np.sort(res.p[-1].ravel()))


def test_parcel_point_cloud_roundtrip(tmp_path):
    import meshio

    from cavitypde.io.vtk import write_parcels
    from cavitypde.pic.parcels import Parcels

    p = Parcels.from_radii([[0.01, 0.02], [0.03, 0.04], [0.05, 0.01]], [1e-3, 2e-3, 1.5e-3], 0.01,
                           v=[[1.0, 0.0], [0.0, -2.0], [0.5, 0.5]])
    path = write_parcels(tmp_path / "parcels.vtu", p.x, p.v, p.r, p.V, p.w)
    m = meshio.read(path)
    np.testing.assert_array_equal(m.points[:, :2], p.x)
    np.testing.assert_array_equal(m.point_data["v_m_s"][:, :2], p.v)
    np.testing.assert_array_equal(m.point_data["r_m"], p.r)
    np.testing.assert_array_equal(m.point_data["V_m3"], p.V)
    assert len(m.cells_dict["vertex"]) == 3
