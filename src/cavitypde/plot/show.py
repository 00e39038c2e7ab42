"""Off-screen pyvista rendering of any of our VTK files (``cavitypde show FILE --field P --out PNG``).

``.vtu``/``.vtk``/``.vtp`` files are read with pyvista; a ``.pvd`` collection renders its last dataset
(or ``index``).  The field is taken from cell data, then point data.  Rendering is off-screen
(``pyvista.OFF_SCREEN = True``), so no display is needed.
"""

from __future__ import annotations

import os
from pathlib import Path

from cavitypde.errors import CavityInputError


def _dataset(path: Path, index: int | None):
    import pyvista as pv

    if path.suffix.lower() == ".pvd":
        from cavitypde.io.vtk_porous import read_pvd

        entries = read_pvd(path)
        if not entries:
            raise CavityInputError(f"{path} lists no datasets")
        i = len(entries) - 1 if index is None else index
        if not -len(entries) <= i < len(entries):
            raise CavityInputError(f"index = {index} is out of range: {path} has {len(entries)} datasets")
        t, f = entries[i]
        return pv.read(str(f)), f"t = {t:.4g} s"
    return pv.read(str(path)), ""


def load(file: str | os.PathLike, field: str, index: int | None = None):
    """Read and check a VTK file and its ``field`` without writing anything; returns ``(mesh, label)``.

    Raises :class:`CavityInputError` (one line) for a missing, unknown or unreadable file, a bad
    ``.pvd`` index or a field that is not in the dataset.
    """
    path = Path(file)
    if not path.is_file():
        raise CavityInputError(f"file {str(file)!r} does not exist")
    if path.suffix.lower() not in (".vtu", ".vtk", ".vtp", ".pvd"):
        raise CavityInputError(f"file {str(file)!r}: accepted .vtu | .vtk | .vtp | .pvd")
    import pyvista as pv

    pv.OFF_SCREEN = True
    try:
        mesh, label = _dataset(path, index)
    except CavityInputError:
        raise
    except Exception as exc:  # a file pyvista cannot parse
        raise CavityInputError(f"cannot read {path}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    names = list(mesh.cell_data.keys()) + list(mesh.point_data.keys())
    if field not in names:
        raise CavityInputError(f"field {field!r} is not in {path.name}: accepted {' | '.join(names) or '(none)'}")
    return mesh, label


def render(file: str | os.PathLike, field: str, out: str | os.PathLike, *, index: int | None = None,
           window_size=(900, 800), cmap: str = "viridis", log: bool = False, loaded=None) -> Path:
    """Render ``field`` of a VTK file to the PNG ``out``; returns its path.

    Parameters
    ----------
    file : path
        ``.vtu``, ``.vtk``, ``.vtp`` or ``.pvd``.
    field : str
        Name of a cell or point array (e.g. ``P``, ``u``, ``rho``, ``Re_star``).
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
    pl = pv.Plotter(off_screen=True, window_size=list(window_size))
    pl.add_mesh(mesh, scalars=field, cmap=cmap, log_scale=log,
                scalar_bar_args={"title": field, "vertical": True, "position_x": 0.8, "width": 0.08, "fmt": "%.3g"})
    if label:
        pl.add_text(label, font_size=10)
    pl.view_xy()
    out = Path(out)
    pl.screenshot(str(out))
    pl.close()
    return out
