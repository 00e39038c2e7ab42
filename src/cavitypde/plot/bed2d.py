"""Figures of the 2-D bed solution: pyvista render of P and |u| with arrows and the cavity outline
(off-screen), and the leak-off u_l(theta) along the outline against the per-direction laws."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _quiet_vtk():
    """Silence VTK's "bad X server connection" warning of off-screen renders."""
    try:
        from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
        vtkObject.GlobalWarningDisplayOff()
    except ImportError:  # pragma: no cover
        pass


def render_field(vtu: str | Path, outline: str | Path, out: str | Path, field: str = "P_Pa", *, arrows: bool = True,
                 window_size=(1000, 700), zoom_to_cavity: float | None = 6.0) -> Path:
    """Render ``field`` of a bed ``.vtu`` with velocity arrows and the outline line set to a PNG (off-screen).

    ``zoom_to_cavity``: show a square of that many cavity extents around the cavity (None: the whole bed).
    """
    import pyvista as pv

    _quiet_vtk()
    pv.OFF_SCREEN = True
    mesh = pv.read(str(vtu))
    line = pv.read(str(outline))
    unit = {"P_Pa": "Pa", "speed_m_s": "m/s", "rho_kg_m3": "kg/m^3", "Re_star": "-"}.get(field, "")
    pl = pv.Plotter(off_screen=True, window_size=list(window_size))
    pl.add_mesh(mesh, scalars=field, cmap="viridis",
                scalar_bar_args={"title": f"{field.split('_')[0]} [{unit}]" if unit else field})
    if arrows and "velocity_m_s" in mesh.cell_data:
        cen = mesh.cell_centers()
        b = line.bounds
        ext = max(b[1] - b[0], b[3] - b[2])
        c0 = np.array([(b[0] + b[1]) / 2, (b[2] + b[3]) / 2, 0.0])
        pts = cen.points
        sel = np.flatnonzero(np.max(np.abs(pts - c0)[:, :2], axis=1) < 3 * ext)
        if sel.size > 250:
            sel = sel[np.linspace(0, sel.size - 1, 250).astype(int)]
        sub = pv.PolyData(pts[sel])
        v = np.asarray(mesh.cell_data["velocity_m_s"])[sel]
        sp = np.linalg.norm(v, axis=1)
        sub["v"] = v / max(float(sp.max()), 1e-300)
        pl.add_mesh(sub.glyph(orient="v", scale=False, factor=0.12 * ext), color="white")
    pl.add_mesh(line, color="red", line_width=3)
    pl.view_xy()
    if zoom_to_cavity:
        b = line.bounds
        ext = max(b[1] - b[0], b[3] - b[2])
        cx = (b[0] + b[1]) / 2
        top, bottom = 0.0, b[2] - 0.25 * zoom_to_cavity * ext  # from the free surface down
        yc = 0.5 * (top + bottom)
        pl.camera.focal_point = (cx, yc, 0.0)
        pl.camera.position = (cx, yc, 10.0)
        pl.camera.up = (0.0, 1.0, 0.0)
        pl.camera.parallel_projection = True
        pl.camera.parallel_scale = 0.55 * (top - bottom)
    out = Path(out)
    pl.screenshot(str(out))
    pl.close()
    return out


def leakoff_figure(theta, curves: dict, out: str | Path, title: str = "") -> Path:
    """u_l(theta) [m/s] of several laws (``curves``: label -> array over ``theta`` [rad]) to a PNG."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for label, u in curves.items():
        ax.plot(np.degrees(theta), u, marker="o", ms=3, label=label)
    ax.set_xlabel("theta [deg] (0: bottom, 180: towards the free surface)")
    ax.set_ylabel("leak-off velocity u_l [m/s]")
    ax.set_xlim(0, 360)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    out = Path(out)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
