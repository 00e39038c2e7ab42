"""VTK output of the resolved ring flow (meshio): the radial solution revolved into a 2-D ring mesh.

Each radial cell [r_i, r_{i+1}] becomes ``n_theta`` quadrilaterals of the annulus, with cell data

* ``P_Pa``       pressure [Pa],
* ``u_r_m_s``    radial superficial velocity [m/s] (scalar) and ``velocity_m_s`` (vector, 3 components),
* ``rho_kg_m3``  gas density [kg/m^3],
* ``Re_star``  modified particle Reynolds number with the local density [-].

Field data carries the scalars ``R_cavity_m``, ``R_outer_m``, ``P_c_Pa``, ``u_l_m_s`` and ``t_s`` (meshio's
VTU writer drops field data, so it is inserted as an ASCII ``<FieldData>`` block that VTK reads).  A transient
run is written as one ``.vtu`` per snapshot plus a ParaView collection ``series.pvd`` listing them
with their times.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np


def ring_mesh(r_faces: np.ndarray, n_theta: int = 96):
    """Points (shape (n_theta (n+1), 3)) and quads (shape (n_theta n, 4)) of the annulus.

    Parameters
    ----------
    r_faces : ndarray, shape (n+1,)
        Face radii [m].
    n_theta : int
        Sectors around the ring.
    """
    r_faces = np.asarray(r_faces, float)
    n = r_faces.size - 1
    th = np.linspace(0.0, 2.0 * np.pi, n_theta, endpoint=False)
    rr, tt = np.meshgrid(r_faces, th, indexing="ij")  # (n+1, n_theta)
    pts = np.stack([rr * np.cos(tt), rr * np.sin(tt), np.zeros_like(rr)], axis=-1).reshape(-1, 3)
    idx = np.arange((n + 1) * n_theta).reshape(n + 1, n_theta)
    nxt = np.roll(idx, -1, axis=1)
    quads = np.stack([idx[:-1], idx[1:], nxt[1:], nxt[:-1]], axis=-1).reshape(-1, 4)
    return pts, quads, th


def ring_meshio(sol, n_theta: int = 96):
    """A :class:`meshio.Mesh` of a :class:`cavitypde.porous.radial.RingSolution`."""
    import meshio

    pts, quads, th = ring_mesh(sol.r_faces, n_theta)
    f = sol.cell_fields()
    rep = lambda a: np.repeat(np.asarray(a, float), n_theta)  # noqa: E731  radial cell -> its sectors
    thc = np.tile(th + np.pi / n_theta, sol.r.size)
    u = rep(f["u"])
    vel = np.stack([u * np.cos(thc), u * np.sin(thc), np.zeros_like(u)], axis=-1)
    cell_data = {"P_Pa": [rep(f["P"])], "u_r_m_s": [u], "velocity_m_s": [vel], "rho_kg_m3": [rep(f["rho"])],
                 "Re_star": [rep(f["Re_star"])]}
    field_data = {"R_cavity_m": np.array([sol.R]), "R_outer_m": np.array([sol.R_m]), "P_c_Pa": np.array([sol.P_c]),
                  "u_l_m_s": np.array([sol.u_l]), "t_s": np.array([sol.t if np.isfinite(sol.t) else 0.0])}
    return meshio.Mesh(pts, [("quad", quads)], cell_data=cell_data, field_data=field_data)


def _add_field_data(path: Path, field_data: dict) -> None:
    """Insert a VTK ``<FieldData>`` block (ASCII) into a .vtu written by meshio, which drops field data."""
    text = path.read_text(encoding="utf-8", errors="surrogateescape")
    arrays = "".join(f'<DataArray type="Float64" Name={quoteattr(k)} NumberOfTuples="{np.size(v)}" format="ascii">'
                     f'{" ".join(repr(float(x)) for x in np.ravel(v))}</DataArray>\n' for k, v in field_data.items())
    tag = "<UnstructuredGrid>"
    i = text.index(tag) + len(tag)
    path.write_text(text[:i] + "\n<FieldData>\n" + arrays + "</FieldData>" + text[i:], encoding="utf-8",
                    errors="surrogateescape")


def write_ring_vtu(path: str | os.PathLike, sol, n_theta: int = 96) -> Path:
    """Write one ring solution as a ``.vtu`` file (with its field data); returns the path."""
    path = Path(path)
    mesh = ring_meshio(sol, n_theta)
    mesh.write(path, file_format="vtu")
    _add_field_data(path, mesh.field_data)
    return path


def write_pvd(path: str | os.PathLike, files: Sequence[str | os.PathLike], times: Sequence[float]) -> Path:
    """Write a ParaView collection file listing ``files`` (relative names) at ``times`` [s]."""
    path = Path(path)
    rows = "\n".join(f'    <DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(Path(f).name)}/>'
                     for f, t in zip(files, times))
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                    f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n", encoding="utf-8")
    return path


def write_ring_series(folder: str | os.PathLike, sols: Sequence, stem: str = "ring", n_theta: int = 96) -> Path:
    """Write snapshots ``stem_0000.vtu ...`` and ``series.pvd`` into ``folder``; returns the .pvd path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files, times = [], []
    for i, s in enumerate(sols):
        files.append(write_ring_vtu(folder / f"{stem}_{i:04d}.vtu", s, n_theta))
        times.append(s.t)
    return write_pvd(folder / "series.pvd", files, times)


def read_pvd(path: str | os.PathLike) -> list[tuple[float, Path]]:
    """(time, file) pairs of a ``.pvd`` collection (files resolved next to it)."""
    import xml.etree.ElementTree as ET

    path = Path(path)
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), path.parent / d.get("file")) for d in root.iter("DataSet")]


# ----------------------------------------------------------------------------- 2-D bed (gmsh mesh)
#: Cell fields of a bed ``.vtu`` (name -> unit).
BED_FIELDS = {"P_Pa": "Pa", "speed_m_s": "m/s", "velocity_m_s": "m/s", "rho_kg_m3": "kg/m^3", "Re_star": "-"}


def bed_meshio(sol):
    """A :class:`meshio.Mesh` of a :class:`cavitypde.porous.bed2d.BedSolution` (triangles and quads).

    Cell data (names carry the unit): ``P_Pa``, ``speed_m_s`` (|u|), ``velocity_m_s`` (3 components),
    ``rho_kg_m3``, ``Re_star`` (local density).
    """
    import meshio

    md = sol.mesh
    blocks, order = md.cell_blocks()
    f = sol.cell_fields()
    src = {"P_Pa": f["P"], "speed_m_s": f["speed"], "velocity_m_s": f["velocity"], "rho_kg_m3": f["rho"],
           "Re_star": f["Re_star"]}
    cell_data = {k: [np.asarray(v)[o] for o in order] for k, v in src.items()}
    pts = np.column_stack([md.points, np.zeros(md.points.shape[0])])
    field_data = {"P_cavity_Pa": np.array([sol.P_c]), "mdot_cavity_kg_m_s": np.array([sol.mdot_cavity]),
                  "mdot_surface_kg_m_s": np.array([sol.mdot_surface]), "K_m2": np.array([sol.medium.K]),
                  "t_s": np.array([sol.t if np.isfinite(sol.t) else 0.0])}
    return meshio.Mesh(pts, blocks, cell_data=cell_data, field_data=field_data)


def outline_meshio(sol):
    """The cavity outline as a VTK line set: one line cell per cavity face, cell data ``u_leak_m_s``
    (leak-off velocity [m/s]) and ``theta_rad`` (direction, 0 at the bottom)."""
    import meshio

    md = sol.mesh
    cav = np.flatnonzero(md.groups["cavity"])
    xf, yf = (np.asarray(c, float) for c in md.mesh.faceCenters)
    th = np.mod(np.arctan2(xf[cav], -(yf[cav] + sol.geometry.depth)), 2 * np.pi)
    order = np.argsort(th)
    lines = md.edges[cav[order]]
    pts = np.column_stack([md.points, np.zeros(md.points.shape[0])])
    used = np.unique(lines)
    remap = -np.ones(pts.shape[0], np.int64)
    remap[used] = np.arange(used.size)
    return meshio.Mesh(pts[used], [("line", remap[lines])],
                       cell_data={"u_leak_m_s": [np.asarray(sol.u_l, float)], "theta_rad": [np.asarray(sol.theta)]})


def write_bed_vtu(folder: str | os.PathLike, sol, stem: str = "bed") -> tuple[Path, Path]:
    """Write ``stem.vtu`` (the gas field, with field data) and ``stem_outline.vtu`` (the cavity outline as
    a line set) into ``folder``; returns both paths."""
    folder = Path(folder)
    field = folder / f"{stem}.vtu"
    mesh = bed_meshio(sol)
    mesh.write(field, file_format="vtu")
    _add_field_data(field, mesh.field_data)
    line = folder / f"{stem}_outline.vtu"
    outline_meshio(sol).write(line, file_format="vtu")
    return field, line
