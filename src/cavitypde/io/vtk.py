"""Gas fields of the CMP-PIC solver as a VTK time series that ParaView opens.

One VTU file (unstructured grid of quads, written by meshio) per output time plus a ParaView
collection file ``<prefix>.pvd`` listing them with their times::

    out/gas.pvd
    out/gas_0000.vtu  (t = 0)
    out/gas_0001.vtu  ...

Cell data, the unit in each name: ``rho_kg_m3`` [kg/m^3], ``u_m_s`` (3 components, z = 0) [m/s],
``P_Pa`` [Pa], ``T_K`` [K], ``alpha_g`` [-].
Cells are numbered x-fastest: cell (i, j) is number j nx + i; points are the grid nodes at z = 0.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np


def grid_mesh(x_edges, y_edges):
    """Nodes (N, 3) and quad connectivity (M, 4) of the tensor grid, cells numbered x-fastest."""
    x_edges, y_edges = np.asarray(x_edges, float), np.asarray(y_edges, float)
    nx, ny = len(x_edges) - 1, len(y_edges) - 1
    X, Y = np.meshgrid(x_edges, y_edges, indexing="xy")          # (ny+1, nx+1), x fastest
    points = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    n0 = (j * (nx + 1) + i).ravel()
    quads = np.column_stack([n0, n0 + 1, n0 + nx + 2, n0 + nx + 1])
    return points, quads


def _cell(field):
    """(nx, ny) array -> (nx ny,) in the x-fastest cell order."""
    return np.ascontiguousarray(np.asarray(field, float).T).ravel()


def gas_cell_data(W, alpha_g, R_g):
    """Cell-data dict of one primitive state W (4, nx, ny)."""
    rho, u, v, p = W
    vel = np.column_stack([_cell(u), _cell(v), np.zeros(u.size)])
    return {"rho_kg_m3": _cell(rho), "u_m_s": vel, "P_Pa": _cell(p), "T_K": _cell(p / (rho * R_g)),
            "alpha_g": _cell(alpha_g)}


def write_gas_field(path, x_edges, y_edges, W, alpha_g, R_g):
    """Write one primitive state W (4, nx, ny) as a single ``.vtu`` file at ``path``."""
    import meshio

    points, quads = grid_mesh(x_edges, y_edges)
    data = gas_cell_data(W, np.asarray(alpha_g, float), R_g)
    mesh = meshio.Mesh(points, [("quad", quads)], cell_data={n: [v] for n, v in data.items()})
    meshio.write(path, mesh, binary=True)
    return Path(path)


def write_gas_series(folder, x_edges, y_edges, times, states, alpha_g, R_g, prefix="gas"):
    """Write the VTU files and the PVD collection; returns the path of the ``.pvd`` file.

    Parameters
    ----------
    folder : path
        Output folder (created).
    x_edges, y_edges : array (nx+1,), (ny+1,)
        Grid nodes [m].
    times : array (nt,)
        Output times [s].
    states : array (nt, 4, nx, ny)
        Primitive states (rho, u, v, P).
    alpha_g : array (nx, ny) or (nt, nx, ny)
        Gas volume fraction.
    R_g : float
        Gas constant [J/kg/K] (for T).
    """
    import meshio

    folder = Path(folder)
    os.makedirs(folder, exist_ok=True)
    points, quads = grid_mesh(x_edges, y_edges)
    alpha_g = np.asarray(alpha_g, float)
    coll = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    sets = ET.SubElement(coll, "Collection")
    for k, (t, W) in enumerate(zip(times, states)):
        a = alpha_g[k] if alpha_g.ndim == 3 else alpha_g
        data = gas_cell_data(W, a, R_g)
        name = f"{prefix}_{k:04d}.vtu"
        mesh = meshio.Mesh(points, [("quad", quads)], cell_data={n: [v] for n, v in data.items()})
        meshio.write(folder / name, mesh, binary=True)
        ET.SubElement(sets, "DataSet", timestep=repr(float(t)), group="", part="0", file=name)
    pvd = folder / f"{prefix}.pvd"
    ET.ElementTree(coll).write(pvd, xml_declaration=True, encoding="utf-8")
    return pvd


def write_result(folder, result, prefix="gas"):
    """Write a :class:`cavitypde.pic.gas.GasResult` as a time series (see :func:`write_gas_series`)."""
    p = result.params
    xe = p.x0 + np.arange(p.nx + 1) * p.dx
    ye = p.y0 + np.arange(p.ny + 1) * p.dy
    return write_gas_series(folder, xe, ye, result.t, result.W, result.alpha_g, p.R_g, prefix=prefix)


def read_gas_series(pvd):
    """Read a series back: list of (t, meshio.Mesh) in the order of the collection."""
    import meshio

    pvd = Path(pvd)
    root = ET.parse(pvd).getroot()
    out = []
    for ds in root.iter("DataSet"):
        out.append((float(ds.get("timestep")), meshio.read(pvd.parent / ds.get("file"))))
    return out


def write_parcels(path, x, v=None, r=None, V=None, w=None):
    """Write parcels as a ``.vtu`` point cloud (one vertex cell per parcel, z = 0) at ``path``.

    Point data, the unit in each name: ``v_m_s`` (3 components) [m/s], ``r_m`` collision radius [m],
    ``V_m3`` volume [m^3], ``omega_rad_s`` angular velocity [rad/s] (each when given).  In ParaView,
    a "Glyph" filter with sphere glyphs scaled by ``r_m`` draws the disks.
    """
    import meshio

    x = np.asarray(x, float).reshape(-1, 2)
    n = len(x)
    points = np.column_stack([x, np.zeros(n)])
    data = {}
    if v is not None:
        v = np.asarray(v, float).reshape(-1, 2)
        data["v_m_s"] = np.column_stack([v, np.zeros(n)])
    for name, arr in (("r_m", r), ("V_m3", V), ("omega_rad_s", w)):
        if arr is not None:
            data[name] = np.asarray(arr, float).reshape(n)
    cells = [("vertex", np.arange(n).reshape(-1, 1))]
    meshio.write(path, meshio.Mesh(points, cells, point_data=data), binary=True)
    return Path(path)
