"""Inspect and render our VTK files off-screen (``cavitypde show FILE --field P --out PNG``, ``--info``).

* :func:`info` -- one line per field: name, unit (from the name's suffix, e.g. ``P_Pa`` -> Pa), where
  it lives (cell, point or field data), min and max;
* :func:`load` -- read and check a file and one of its fields, without writing anything;
* :func:`render` -- the field to a PNG with a colour bar titled ``name [unit]``.

``.vtu``/``.vtk`` files are checked with meshio before VTK sees them, and VTK's own messages (parser
errors, the "bad X server connection" warning of off-screen renders) are captured instead of printed,
so a corrupt file gives one :class:`CavityInputError` line and nothing else on stderr.  ``.vtp`` files
are read by VTK alone (with its output captured).  A ``.pvd`` collection uses its last dataset (or
``index``).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np

from cavitypde.errors import CavityInputError

SUFFIXES = (".vtu", ".vtk", ".vtp", ".pvd")

#: Unit of a field from the end of its name (longest match first): ``P_Pa``, ``u_leak_m_s``, ``rho_kg_m3``.
UNIT_SUFFIXES = (
    ("kg_m2_s", "kg/(m^2 s)"), ("kg_m3", "kg/m^3"), ("J_kg", "J/kg"), ("J_m", "J/m"), ("W_m3", "W/m^3"),
    ("N_m3", "N/m^3"), ("m2_s", "m^2/s"), ("m_s2", "m/s^2"), ("m_s", "m/s"), ("Pa_s", "Pa s"), ("Pa", "Pa"),
    ("m2", "m^2"), ("mm", "mm"), ("ms", "ms"), ("m", "m"), ("s", "s"), ("K", "K"), ("star", "-"), ("1", "-"),
)
#: Units of the plain names our older files use.
UNIT_NAMES = {"P": "Pa", "p": "Pa", "rho": "kg/m^3", "rho_g": "kg/m^3", "u": "m/s", "velocity": "m/s",
              "T": "K", "alpha_g": "-", "alpha_p": "-", "Re_star": "-", "rho_s": "kg/m^3",
              "id": "-"}   # the parcel identity of the particle solver's point clouds (io/vtk_pic.py)


def unit_of(name: str) -> str:
    """The unit of a field from its name: ``P_Pa`` -> ``Pa``, ``u_m_s`` -> ``m/s``, ``Re_star`` -> ``-``;
    ``?`` when the name carries none."""
    if name in UNIT_NAMES:
        return UNIT_NAMES[name]
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith("_" + suffix) and len(name) > len(suffix) + 1:
            return unit
    return "?"


def colorbar_title(field: str) -> str:
    """The colour-bar title of a render: ``P_Pa [Pa]``, ``rho [kg/m^3]``; the bare name if no unit is known."""
    unit = unit_of(field)
    return f"{field} [{unit}]" if unit != "?" else field


@contextlib.contextmanager
def quiet_vtk():
    """Capture VTK's output window (errors, warnings such as "bad X server connection") for the
    duration; yields a callable returning the captured text."""
    from vtkmodules.vtkCommonCore import vtkObject, vtkOutputWindow, vtkStringOutputWindow

    previous_display = vtkObject.GetGlobalWarningDisplay()
    previous_window = vtkOutputWindow.GetInstance()
    sink = vtkStringOutputWindow()
    vtkOutputWindow.SetInstance(sink)
    vtkObject.GlobalWarningDisplayOff()
    try:
        yield sink.GetOutput
    finally:
        vtkOutputWindow.SetInstance(previous_window)
        vtkObject.SetGlobalWarningDisplay(previous_display)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _pvd_entry(path: Path, index: int | None) -> tuple[Path, str]:
    from cavitypde.io.vtk_porous import read_pvd

    try:
        entries = read_pvd(path)
    except Exception as exc:  # malformed XML, a DataSet without timestep/file
        raise CavityInputError(f"cannot read {path}: {_first_line(exc)}") from None
    if not entries:
        raise CavityInputError(f"{path} lists no datasets")
    i = len(entries) - 1 if index is None else index
    if not -len(entries) <= i < len(entries):
        raise CavityInputError(f"index = {index} is out of range: {path} has {len(entries)} datasets")
    t, f = entries[i]
    if not Path(f).is_file():
        raise CavityInputError(f"{path} lists {f}, which does not exist")
    return Path(f), f"t = {t:.4g} s"


def _check_with_meshio(path: Path) -> None:
    """Parse ``.vtu``/``.vtk`` with meshio (pure Python, silent); a one-line error if it cannot."""
    if path.suffix.lower() not in (".vtu", ".vtk"):
        return
    import meshio

    # the format's own reader: ``meshio.read`` prints and calls sys.exit on a file it cannot parse
    reader = meshio.vtu.read if path.suffix.lower() == ".vtu" else meshio.vtk.read
    try:
        reader(str(path))
    except Exception as exc:
        raise CavityInputError(f"cannot read {path.name}: not a valid VTK file ({_first_line(exc)})") from None


def _read(path: Path):
    """The pyvista dataset of ``path`` (.vtu/.vtk/.vtp), VTK's messages captured."""
    import pyvista as pv

    _check_with_meshio(path)
    with quiet_vtk() as captured:
        try:
            mesh = pv.read(str(path))
        except Exception as exc:
            raise CavityInputError(f"cannot read {path.name}: {_first_line(exc)}") from None
        vtk_text = captured().strip()
    if mesh is None or (mesh.n_points == 0 and mesh.n_cells == 0):
        detail = vtk_text.splitlines()[0].strip() if vtk_text else "VTK found no points or cells (corrupt or empty file)"
        raise CavityInputError(f"cannot read {path.name}: {detail[:200]}")
    return mesh


def _dataset(path: Path, index: int | None):
    if path.suffix.lower() == ".pvd":
        f, label = _pvd_entry(path, index)
        return _read(f), label
    return _read(path), ""


def _open(file) -> Path:
    path = Path(file)
    if not path.is_file():
        raise CavityInputError(f"file {str(file)!r} does not exist")
    if path.suffix.lower() not in SUFFIXES:
        raise CavityInputError(f"file {str(file)!r}: accepted {' | '.join(SUFFIXES)}")
    return path


def _arrays(mesh):
    """(name, association, array) of every cell, point and field array of ``mesh``."""
    out = []
    for assoc, data in (("cell", mesh.cell_data), ("point", mesh.point_data), ("field", mesh.field_data)):
        for name in data.keys():
            out.append((name, assoc, np.asarray(data[name])))
    return out


def info(file: str | os.PathLike, index: int | None = None) -> list[str]:
    """One line per field of a VTK file: name, unit, association, min and max.

    Vectors are summarised by their magnitude, a single value (field data) is printed as such.
    Example line::

        P_Pa  [Pa]  cell  min 1.000e+05  max 2.931e+05

    Raises :class:`CavityInputError` (one line) for a missing or unreadable file.
    """
    path = _open(file)
    mesh, _ = _dataset(path, index)
    lines = []
    for name, assoc, a in _arrays(mesh):
        a = np.asarray(a)
        what = ""
        if a.dtype.kind not in "biuf":
            lines.append(f"{name}  [{unit_of(name)}]  {assoc}  (non-numeric, {a.size} values)")
            continue
        if a.ndim == 2 and a.shape[1] > 1:
            what = f" |{a.shape[1]} components|"
            a = np.linalg.norm(a, axis=1)
        a = a[np.isfinite(a)] if a.size else a
        if a.size == 0:
            lines.append(f"{name}  [{unit_of(name)}]  {assoc}{what}  (no finite values)")
            continue
        if a.size == 1:
            lines.append(f"{name}  [{unit_of(name)}]  {assoc}{what}  value {a[0]:.6g}")
            continue
        lines.append(f"{name}  [{unit_of(name)}]  {assoc}{what}  min {a.min():.4g}  max {a.max():.4g}")
    return lines


#: Field names tried, in order, when the user names none (the pressure, with or without its unit).
DEFAULT_FIELDS = ("P_Pa", "P")


def default_field(file: str | os.PathLike, index: int | None = None) -> str:
    """The field ``show`` colours by when none is named: the pressure if the file has one, else the
    first array of the dataset (CavityInputError if it has none)."""
    mesh, _ = _dataset(_open(file), index)
    names = list(mesh.cell_data.keys()) + list(mesh.point_data.keys())
    for name in DEFAULT_FIELDS:
        if name in names:
            return name
    if not names:
        raise CavityInputError(f"{Path(file).name} has no cell or point array to show")
    return names[0]


def load(file: str | os.PathLike, field: str, index: int | None = None):
    """Read and check a VTK file and its ``field`` without writing anything; returns ``(mesh, label)``.

    Raises :class:`CavityInputError` (one line) for a missing, unknown or unreadable file, a bad
    ``.pvd`` index or a field that is not in the dataset.
    """
    path = _open(file)
    mesh, label = _dataset(path, index)
    names = list(mesh.cell_data.keys()) + list(mesh.point_data.keys())
    if field not in names:
        raise CavityInputError(f"field {field!r} is not in {path.name}: accepted {' | '.join(names) or '(none)'}")
    return mesh, label


def render(file: str | os.PathLike, field: str, out: str | os.PathLike, *, index: int | None = None,
           window_size=(900, 800), cmap: str = "viridis", log: bool = False, loaded=None) -> Path:
    """Render ``field`` of a VTK file to the PNG ``out`` off-screen; returns its path.

    The colour bar is titled ``field [unit]`` (unit from :func:`unit_of`).

    Parameters
    ----------
    file : path
        ``.vtu``, ``.vtk``, ``.vtp`` or ``.pvd``.
    field : str
        Name of a cell or point array (e.g. ``P_Pa``, ``u``, ``rho``, ``Re_star``).
    out : path
        PNG to write (its folder must exist).
    index : int, optional
        Dataset of a ``.pvd`` (default: the last).
    log : bool
        Logarithmic colour scale.
    loaded : tuple, optional
        ``(mesh, label)`` from :func:`load` (the file is not read again).
    """
    import pyvista as pv

    mesh, label = load(file, field, index) if loaded is None else loaded
    pv.OFF_SCREEN = True
    title = colorbar_title(field)
    out = Path(out)
    with quiet_vtk():
        pl = pv.Plotter(off_screen=True, window_size=list(window_size))
        try:
            pl.add_mesh(mesh, scalars=field, cmap=cmap, log_scale=log,
                        scalar_bar_args={"title": title, "vertical": True, "position_x": 0.80, "position_y": 0.08,
                                         "width": 0.07, "height": 0.78, "fmt": "%.3g", "title_font_size": 18,
                                         "label_font_size": 14, "color": "black", "n_labels": 5})
            pl.scalar_bar.SetVerticalTitleSeparation(14)  # pixels between the title and the top label
            pl.set_background("white")
            if label:
                pl.add_text(label, font_size=10, color="black")
            pl.view_xy()
            pl.camera.zoom(0.9)
            pl.screenshot(str(out))
        finally:
            pl.close()
    return out
