"""Verification problems of cavitypde, each a function ``run(cells=None, cfl=None) -> dict``.

:data:`PROBLEMS` maps a problem name to its function; add a problem by adding an entry (or with
:func:`register`).  The result dict is described in :mod:`cavitypde.verify.common`;
:func:`cavitypde.plot.verify.write_outputs` turns it into ``result.json``, ``profile.csv`` and ``figure.png``.
"""

from __future__ import annotations

import functools
import importlib

from cavitypde.checks import as_python, is_int, is_real
from cavitypde.errors import CavityInputError

#: name -> "module:function" (imported on first use, so one broken problem does not hide the others)
PROBLEMS = {
    "sod-x": "cavitypde.verify.sod:run_x",
    "sod-y": "cavitypde.verify.sod:run_y",
    "smooth": "cavitypde.verify.smooth:run",
    "blast2d": "cavitypde.verify.blast2d:run",
    "quiescent-bed": "cavitypde.verify.quiescent:run",
    "conservation": "cavitypde.verify.conservation:run",
    "injection": "cavitypde.verify.injection:run",
    "packed-bed": "cavitypde.verify.packed_bed:run",
    "dem-collision": "cavitypde.verify.particles:run_collision",
    "drag-settling": "cavitypde.verify.particles:run_settling",
    "coupled-momentum": "cavitypde.verify.particles:run_momentum",
    "fixed-ring": "cavitypde.verify.fixed_ring:run",
}


# the closed-model (and porous) checks, at their own fixed sizes
from cavitypde.verify import checks as _checks  # noqa: E402

for _name in _checks.CHECKS:
    PROBLEMS[_name] = functools.partial(_checks.run, _name)

#: smallest ``--cells`` each problem accepts (checked before any problem runs)
MIN_CELLS = {"sod-x": 8, "sod-y": 8, "smooth": 16, "blast2d": 20, "quiescent-bed": 4,
             "conservation": 4, "injection": 3, "packed-bed": 20, "dem-collision": 20,
             "drag-settling": 2, "coupled-momentum": 4, "fixed-ring": 6}
#: largest ``--cells`` (bounded work: each is a run of minutes at most on a 2-core machine; a
#: refinement study runs up to 2x its ``--cells``)
MAX_CELLS = {"sod-x": 4000, "sod-y": 4000, "smooth": 256, "blast2d": 300, "quiescent-bed": 256,
             "conservation": 256, "injection": 256, "packed-bed": 2000, "dem-collision": 2000,
             "drag-settling": 64, "coupled-momentum": 64, "fixed-ring": 24}
#: smallest ``--cfl`` accepted: the step count grows as 1/cfl
CFL_MIN = 0.05


def check_cells(name, cells, cfl=None):
    """CavityInputError unless ``cells`` is None or an integer in the problem's range (and, for the
    fixed-size closed-model and porous checks, unless ``cells`` and ``cfl`` are both None)."""
    if name in _checks.CHECKS and (cells is not None or cfl is not None):
        raise CavityInputError(f"--cells/--cfl do not apply to {name}: accepted no --cells and no --cfl "
                               "(the check has its own fixed resolutions)")
    if cells is None:
        return
    if not is_int(cells) or cells <= 0:
        raise CavityInputError(f"--cells = {cells!r} is out of range: accepted a positive integer")
    lo = MIN_CELLS.get(name, 1)
    hi = MAX_CELLS.get(name)
    if cells < lo:
        raise CavityInputError(f"--cells = {cells} is out of range: accepted >= {lo} for {name}")
    if hi is not None and cells > hi:
        raise CavityInputError(f"--cells = {cells} is out of range: accepted <= {hi} for {name} "
                               "(bounded work)")


def check_cfl(cfl):
    """CavityInputError unless ``cfl`` is None or in [CFL_MIN, 1]."""
    if cfl is None:
        return
    if not (is_real(cfl) and CFL_MIN <= cfl <= 1.0):
        raise CavityInputError(f"--cfl = {cfl!r} is out of range: accepted {CFL_MIN} <= cfl <= 1")


def register(name, func):
    """Add a verification problem: ``func(cells=None) -> dict`` or a ``"module:function"`` string."""
    PROBLEMS[name] = func


def get(name):
    """The function of problem ``name`` (CavityInputError for an unknown name)."""
    if name not in PROBLEMS:
        raise CavityInputError(f"verify problem = {name!r} is unknown: accepted "
                               + ", ".join(list(PROBLEMS) + ["all"]))
    f = PROBLEMS[name]
    if isinstance(f, str):
        mod, fn = f.split(":")
        f = getattr(importlib.import_module(mod), fn)
    return f


def run(name, cells=None, cfl=None):
    """Run problem ``name`` at ``cells`` (None: its default size) and Courant number ``cfl`` (None:
    the problem's own); returns its result dict."""
    check_cells(name, cells, cfl)
    check_cfl(cfl)
    cells, cfl = as_python(cells), as_python(cfl)  # NumPy scalars as Python numbers (result JSON, grid sizes)
    if cfl is not None:
        return get(name)(cells=cells, cfl=cfl)
    return get(name)(cells=cells)


def summary(res):
    """The JSON-able part of a result (without the profile and the plot recipe)."""
    return {k: v for k, v in res.items() if k not in ("profile", "plot", "field")}
