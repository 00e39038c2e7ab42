"""Frames of a particle-solver cavity run (``cavitypde run CASE --model pic``) as VTK time series.

Two series, each a folder with a ParaView collection ``series.pvd`` (file names relative to it) and one
``.vtu`` file per output time, written by meshio::

    gas/series.pvd       gas/gas_0000.vtu ...        the gas fields on the grid (quads, cell data)
    parcels/series.pvd   parcels/parcels_0000.vtu ... the parcels (a point cloud of vertex cells)

Gas cell data (unit in each name, as :mod:`cavitypde.io.vtk`): ``rho_kg_m3`` [kg/m^3], ``velocity_m_s``
(3 components, z = 0) [m/s], ``P_Pa`` [Pa], ``T_K`` [K], ``alpha_g`` [-]; cells numbered x-fastest
(cell (i, j) is number j nx + i), points are the grid nodes at z = 0.

Parcel point data: ``velocity_m_s`` (3 components, z = 0) [m/s], ``speed_m_s`` [m/s], ``radius_m``
(collision radius) [m], ``id`` (the parcel's identity, int64).  In ParaView a "Glyph" filter (sphere,
scale by ``radius_m``, scale factor 2) draws the disks.

Every file is written to a temporary name in its folder and renamed into place (``os.replace``), the
collection rewritten the same way after each frame: an interrupted run leaves whole frames and a
collection listing exactly them.  Input is the snapshot dict of
:meth:`cavitypde.pic.cavity.CavityRun.snapshot` (plain arrays; this module does not import the solver).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from cavitypde.io.vtk import grid_mesh

__all__ = ["GAS", "PARCELS", "edges_from_centres", "gas_mesh", "parcel_mesh", "write_frame", "write_pvd",
           "frame_name", "read_series", "pvd_entries"]

#: (folder, file prefix) of the two series.
GAS = ("gas", "gas")
PARCELS = ("parcels", "parcels")
PVD = "series.pvd"


def frame_name(prefix: str, k: int) -> str:
    """``gas_0003.vtu`` for frame 3 of prefix ``gas``."""
    return f"{prefix}_{k:04d}.vtu"


def edges_from_centres(c) -> np.ndarray:
    """Cell edges (n+1,) [m] of a uniform grid from its cell centres (n,) [m] (n >= 2, uniform to 1e-9)."""
    c = np.asarray(c, float).ravel()
    if c.size < 2:
        raise ValueError("a grid needs at least 2 cells along each axis to recover its edges")
    d = (c[-1] - c[0]) / (c.size - 1)
    if not d > 0 or np.max(np.abs(np.diff(c) - d)) > 1e-9 * abs(d) + 1e-15:
        raise ValueError("cell centres are not uniformly spaced and increasing")
    return c[0] - 0.5 * d + d * np.arange(c.size + 1)


def _cells(field) -> np.ndarray:
    """(nx, ny) array -> (nx ny,) in the x-fastest cell order."""
    return np.ascontiguousarray(np.asarray(field, float).T).ravel()


def gas_mesh(snap: Mapping):
    """meshio Mesh of the gas fields of snapshot ``snap`` (``x_c`` (nx,), ``y_c`` (ny,) [m]; ``rho``
    [kg/m^3], ``u``, ``v`` [m/s], ``P`` [Pa], ``T`` [K], ``alpha_g`` [-], each (nx, ny))."""
    import meshio

    points, quads = grid_mesh(edges_from_centres(snap["x_c"]), edges_from_centres(snap["y_c"]))
    u, v = _cells(snap["u"]), _cells(snap["v"])
    data = {"rho_kg_m3": _cells(snap["rho"]), "velocity_m_s": np.column_stack([u, v, np.zeros(u.size)]),
            "P_Pa": _cells(snap["P"]), "T_K": _cells(snap["T"]), "alpha_g": _cells(snap["alpha_g"])}
    return meshio.Mesh(points, [("quad", quads)], cell_data={n: [a] for n, a in data.items()})


def parcel_mesh(snap: Mapping):
    """meshio Mesh of the parcels of snapshot ``snap`` (``x_p`` (N, 2) [m], ``v_p`` (N, 2) [m/s], ``r_p``
    (N,) [m], ``id_p`` (N,) int): a point cloud of vertex cells at z = 0."""
    import meshio

    x = np.asarray(snap["x_p"], float).reshape(-1, 2)
    n = len(x)
    v = np.asarray(snap["v_p"], float).reshape(n, 2)
    data = {"velocity_m_s": np.column_stack([v, np.zeros(n)]), "speed_m_s": np.hypot(v[:, 0], v[:, 1]),
            "radius_m": np.asarray(snap["r_p"], float).reshape(n),
            "id": np.asarray(snap["id_p"]).astype(np.int64).reshape(n)}
    return meshio.Mesh(np.column_stack([x, np.zeros(n)]), [("vertex", np.arange(n).reshape(-1, 1))],
                       point_data=data)


def _write_mesh(path: Path, mesh) -> None:
    import meshio

    tmp = path.with_name(f".{path.name}.part")
    meshio.write(tmp, mesh, file_format="vtu", binary=True)
    os.replace(tmp, path)


def write_pvd(folder: str | os.PathLike, entries: Sequence[tuple[float, str]]) -> Path:
    """(Re)write ``folder/series.pvd`` listing ``entries`` = [(t [s], file name relative to folder)]."""
    folder = Path(folder)
    coll = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    sets = ET.SubElement(coll, "Collection")
    for t, name in entries:
        ET.SubElement(sets, "DataSet", timestep=repr(float(t)), group="", part="0", file=str(name))
    pvd = folder / PVD
    tmp = folder / f".{PVD}.part"
    ET.ElementTree(coll).write(tmp, xml_declaration=True, encoding="utf-8")
    os.replace(tmp, pvd)
    return pvd


def write_frame(root: str | os.PathLike, k: int, snap: Mapping, times: Sequence[float]) -> None:
    """Write frame ``k`` of both series under ``root`` (folders ``gas/`` and ``parcels/`` created) and
    rewrite both collections to list frames ``0..k`` at ``times[0..k]`` [s]."""
    root = Path(root)
    if len(times) != k + 1:
        raise ValueError(f"frame {k} needs {k + 1} times, got {len(times)}")
    for (sub, prefix), mesh in ((GAS, gas_mesh(snap)), (PARCELS, parcel_mesh(snap))):
        folder = root / sub
        folder.mkdir(exist_ok=True)
        _write_mesh(folder / frame_name(prefix, k), mesh)
        write_pvd(folder, [(t, frame_name(prefix, j)) for j, t in enumerate(times)])


def pvd_entries(pvd: str | os.PathLike) -> list[tuple[float, Path]]:
    """[(t [s], absolute path)] of a collection, in its order (``file`` resolved against its folder)."""
    pvd = Path(pvd)
    root = ET.parse(pvd).getroot()
    return [(float(ds.get("timestep")), pvd.parent / ds.get("file")) for ds in root.iter("DataSet")]


def read_series(pvd: str | os.PathLike) -> list[tuple[float, object]]:
    """[(t [s], meshio.Mesh)] of a collection written here."""
    import meshio

    return [(t, meshio.read(f)) for t, f in pvd_entries(pvd)]
