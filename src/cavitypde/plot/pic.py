"""Figures of a particle-solver cavity run (``cavitypde run CASE --model pic --plot``), from its files.

* :func:`particle_snapshot` -- one output time like the paper's figures 3 and 5: every parcel drawn as
  a disk of its collision radius (pyvista glyphs, off-screen), coloured by its speed [m/s] or by the
  gas pressure [Pa] of the cell it is in, colour bar with the unit, the measured cavity outline
  R(theta) from the injection point overlaid (white line) when given;
* :func:`snapshot_panel` -- several output times side by side with one colour range;
* :func:`run_figures` -- what ``--plot`` writes into a finished run folder: ``parcels_speed_NNNN.png``
  for a few output times, ``parcels_panel_speed.png``, ``parcels_panel_pressure.png`` and, against the
  closed model of the case, ``radius.png`` (R* vs t*) and ``overpressure.png`` (|P*-1| vs t*) drawn by
  :mod:`cavitypde.plot.figures` (the full side-by-side comparison is ``cavitypde compare``).

Everything is read back from the run's VTK frames and ``outline.csv`` (so a resumed run draws the same
figures as an uninterrupted one).  theta = 0 points straight down (the per-direction model's convention),
so a direction theta is (sin theta, -cos theta); an outline given on [0, pi] only is mirrored.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from types import SimpleNamespace
from typing import Sequence

import numpy as np

from cavitypde.io.vtk_pic import pvd_entries
from cavitypde.plot.show import quiet_vtk

__all__ = ["particle_snapshot", "snapshot_panel", "run_figures", "COLOR_BY"]

#: Colouring choices: point-data name and colour-bar title.
COLOR_BY = {"speed": ("speed_m_s", "parcel speed [m/s]"), "pressure": ("P_gas_Pa", "gas pressure [Pa]")}


def _frame(parcels_vtu, gas_vtu=None):
    """The parcels of one frame as pyvista PolyData, with the gas pressure of their cell (``P_gas_Pa``)
    when ``gas_vtu`` is given; and the gas grid's bounds (or None)."""
    import pyvista as pv

    g = pv.read(str(parcels_vtu))
    cloud = pv.PolyData(np.asarray(g.points, float))
    for name in g.point_data.keys():
        cloud.point_data[name] = np.asarray(g.point_data[name])
    bounds = None
    if gas_vtu is not None:
        gas = pv.read(str(gas_vtu))
        xe, ye = np.unique(gas.points[:, 0]), np.unique(gas.points[:, 1])
        bounds = (xe[0], xe[-1], ye[0], ye[-1])
        if cloud.n_points:
            x = np.asarray(cloud.points)
            i = np.clip(np.searchsorted(xe, x[:, 0], side="right") - 1, 0, len(xe) - 2)
            j = np.clip(np.searchsorted(ye, x[:, 1], side="right") - 1, 0, len(ye) - 2)
            cloud.point_data["P_gas_Pa"] = np.asarray(gas.cell_data["P_Pa"])[j * (len(xe) - 1) + i]
        else:
            cloud.point_data["P_gas_Pa"] = np.zeros(0)
    return cloud, bounds


def _disks(cloud):
    """One disk (16-gon) of radius ``radius_m`` per parcel, the parcel's data on its points."""
    import pyvista as pv

    disc = pv.Disc(center=(0.0, 0.0, 0.0), inner=0.0, outer=1.0, normal=(0.0, 0.0, 1.0), r_res=1, c_res=16)
    return cloud.glyph(geom=disc, scale="radius_m", orient=False, factor=1.0)


def _outline_line(origin, theta, R):
    """Closed polyline (pyvista) of the outline R(theta) [m] around ``origin`` (x, y) [m]."""
    import pyvista as pv

    theta, R = np.asarray(theta, float), np.asarray(R, float)
    ok = np.isfinite(R) & np.isfinite(theta)
    theta, R = theta[ok], R[ok]
    if theta.size < 2:
        return None
    if theta.max() <= math.pi + 1e-9:  # half outline (symmetric about the vertical): mirror it
        theta = np.concatenate([theta, 2 * math.pi - theta[::-1]])
        R = np.concatenate([R, R[::-1]])
    order = np.argsort(theta)
    theta, R = theta[order], R[order]
    pts = np.column_stack([origin[0] + R * np.sin(theta), origin[1] - R * np.cos(theta), np.full(R.size, 1e-6)])
    pts = np.vstack([pts, pts[:1]])
    return pv.lines_from_points(pts)


def _add(pl, cloud, bounds, field, title, clim, outline, text):
    name, bar = COLOR_BY[field]
    if cloud.n_points:
        pl.add_mesh(_disks(cloud), scalars=name, cmap="viridis" if field == "speed" else "plasma", clim=clim,
                    scalar_bar_args={"title": bar, "vertical": True, "position_x": 0.84, "position_y": 0.1,
                                     "width": 0.06, "height": 0.75, "fmt": "%.4g", "title_font_size": 14,
                                     "label_font_size": 12, "color": "white", "n_labels": 5})
    if outline is not None:
        pl.add_mesh(outline, color="white", line_width=2.5)
    if bounds is not None:
        import pyvista as pv

        box = pv.Box(bounds=(bounds[0], bounds[1], bounds[2], bounds[3], 0.0, 0.0)).extract_feature_edges()
        pl.add_mesh(box, color=(0.6, 0.6, 0.6), line_width=1)
    pl.add_text(text, font_size=10, color="white")
    pl.set_background("black")
    pl.view_xy()
    pl.enable_parallel_projection()
    if bounds is not None:  # the domain fills the view (parcels that flew off do not shrink it)
        pl.reset_camera(bounds=(bounds[0], bounds[1], bounds[2], bounds[3], 0.0, 0.0))
    else:
        pl.reset_camera()


def _clim(clouds, field):
    name = COLOR_BY[field][0]
    vals = np.concatenate([np.asarray(c.point_data[name]) for c in clouds if c.n_points] or [np.zeros(1)])
    lo, hi = float(np.min(vals)), float(np.max(vals))
    return (lo, hi if hi > lo else lo + max(abs(lo), 1.0) * 1e-6)


def particle_snapshot(parcels_vtu, gas_vtu, path, *, field: str = "speed", outline=None, origin=(0.0, 0.0),
                      title: str = "", window_size=(900, 800)) -> Path:
    """Render one frame to ``path`` (PNG).

    Parameters
    ----------
    parcels_vtu, gas_vtu : path
        The frame's ``parcels_NNNN.vtu`` and ``gas_NNNN.vtu`` (the gas gives the domain box and the
        pressure for ``field="pressure"``; may be None with ``field="speed"``).
    field : {'speed', 'pressure'}
        Colour by the parcel speed [m/s] or the gas pressure [Pa] of the parcel's cell.
    outline : (theta [rad], R [m]) arrays, optional
        Cavity outline to overlay, directions from ``origin`` (x, y) [m].
    """
    import pyvista as pv

    if field not in COLOR_BY:
        raise ValueError(f"field = {field!r}: accepted {' | '.join(COLOR_BY)}")
    with quiet_vtk():
        cloud, bounds = _frame(parcels_vtu, gas_vtu)
        pl = pv.Plotter(off_screen=True, window_size=list(window_size))
        line = _outline_line(origin, *outline) if outline is not None else None
        _add(pl, cloud, bounds, field, COLOR_BY[field][1], _clim([cloud], field), line, title)
        pl.screenshot(str(path))
        pl.close()
    return Path(path)


def snapshot_panel(frames: Sequence[tuple], path, *, field: str = "speed", origin=(0.0, 0.0),
                   titles: Sequence[str] | None = None, size: int = 420) -> Path:
    """Frames side by side in one PNG with a common colour range.

    ``frames``: [(parcels_vtu, gas_vtu, outline or None)], ``outline`` = (theta [rad], R [m]).
    """
    import pyvista as pv

    if field not in COLOR_BY:
        raise ValueError(f"field = {field!r}: accepted {' | '.join(COLOR_BY)}")
    with quiet_vtk():
        data = [_frame(p, g) for p, g, _ in frames]
        clim = _clim([c for c, _ in data], field)
        pl = pv.Plotter(off_screen=True, shape=(1, len(frames)), window_size=[size * len(frames), size],
                        border=False)
        for k, ((cloud, bounds), (_, _, outline)) in enumerate(zip(data, frames)):
            pl.subplot(0, k)
            line = _outline_line(origin, *outline) if outline is not None else None
            _add(pl, cloud, bounds, field, COLOR_BY[field][1], clim, line, titles[k] if titles else "")
        pl.screenshot(str(path))
        pl.close()
    return Path(path)


def _outline_at(table, t):
    """(theta, R_cavity) of ``outline.csv`` (long format) at the output time nearest ``t`` [s], or None."""
    if not table or "theta_rad" not in table or len(table["t_s"]) == 0:
        return None
    ts = np.asarray(table["t_s"], float)
    tk = ts[np.argmin(np.abs(ts - t))]
    m = ts == tk
    return np.asarray(table["theta_rad"], float)[m], np.asarray(table["R_cavity_m"], float)[m]


def _pic_view(columns, params):
    """The run's time series in the shape :mod:`cavitypde.plot.figures` reads."""
    R = columns.get("R_eff_star", columns.get("R_star"))
    return SimpleNamespace(t_star=np.asarray(columns["t_star"], float), R_star=np.asarray(R, float),
                           P_star=np.asarray(columns["P_star"], float), params=params)


def run_figures(folder, result=None, *, case=None, label: str = "", origin=(0.0, 0.0), n_snapshots: int = 4,
                ode=None) -> list[Path]:
    """Write the ``--plot`` figures of the finished run in ``folder``; return their paths.

    Parameters
    ----------
    folder : path
        The run folder (``gas/``, ``parcels/``, ``timeseries.csv``, ``outline.csv`` written).
    result : PicCavityResult, optional
        The run's result (its columns; else ``timeseries.csv`` is read).
    case : cavitypde.cases.Case, optional
        The case: R* and P* are then drawn against its closed model (``ode``, or solved here).
    origin : (x, y) [m]
        The injection point (centre of the outline's directions).
    n_snapshots : int
        Output times drawn (evenly spaced over the frames, the last included).
    """
    from cavitypde.io.output import read_csv

    folder = Path(folder)
    gas = pvd_entries(folder / "gas" / "series.pvd")
    parcels = pvd_entries(folder / "parcels" / "series.pvd")
    n = min(len(gas), len(parcels))
    written: list[Path] = []
    if n == 0:
        return written
    outline = read_csv(folder / "outline.csv") if (folder / "outline.csv").is_file() else None
    pick = sorted(set(np.linspace(0, n - 1, max(1, min(n, n_snapshots))).round().astype(int).tolist()))
    tc = case.params.t_c if case is not None else None
    name = label or (case.id if case is not None else "pic")

    def title(t):
        return f"{name}  t = {t * 1e3:.3g} ms" + (f"  (t* = {t / tc:.3g})" if tc else "")

    frames = []
    for k in pick:
        t, pf = parcels[k]
        gf = gas[k][1]
        ol = _outline_at(outline, t)
        frames.append((pf, gf, ol))
        written.append(particle_snapshot(pf, gf, folder / f"parcels_speed_{k:04d}.png", outline=ol, origin=origin,
                                         title=title(t)))
    titles = [title(parcels[k][0]) for k in pick]
    for field in ("speed", "pressure"):
        written.append(snapshot_panel(frames, folder / f"parcels_panel_{field}.png", field=field, origin=origin,
                                      titles=titles))
    if case is not None:
        cols = result.columns() if result is not None else read_csv(folder / "timeseries.csv")
        written += _against_closed_model(folder, cols, case, ode, name)
    return written


def _against_closed_model(folder: Path, cols, case, ode, name) -> list[Path]:
    from cavitypde.plot.figures import overpressure_figure, radius_figure

    if ode is None:
        from cavitypde.drivers import solve_case

        ode = solve_case(case.params.replace(t_end_star=max(float(np.max(cols["t_star"])), 1e-9)))
    pic = _pic_view(cols, case.params)
    if len(pic.t_star) < 2:
        return []
    labels = [f"{case.id} closed model ({ode.model})", f"{name} CMP-PIC"]
    buried = "R_eff_star" in cols
    ylabel = r"$R_{eff}^* = R_{eff}/D_b$" if buried else r"$R^* = R/R_m^0$"
    radius_figure([ode, pic], labels, folder / "radius.png", ylabel=ylabel)
    overpressure_figure([ode, pic], labels, folder / "overpressure.png")
    return [folder / "radius.png", folder / "overpressure.png"]
