"""The one place that chooses the matplotlib backend, and the look shared by every figure.

Nothing imports pyplot at module import time: each figure function calls :func:`pyplot`, which selects
the non-interactive ``Agg`` backend unless the user chose one (``MPLBACKEND``) or pyplot is already
loaded (an application or notebook that picked its backend keeps it).  Numerics modules never touch
the backend.
"""

from __future__ import annotations

import os
import sys
from typing import Iterable, Mapping

#: Resolution of every PNG [dots per inch].
DPI = 130
#: Line styles and markers that keep curves apart in print and for colour-blind readers.
LINESTYLES = ("-", "--", "-.", ":")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def pyplot():
    """``matplotlib.pyplot``, with the ``Agg`` backend unless a backend was chosen already."""
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def colors(n: int, cmap: str | None = None) -> list:
    """``n`` distinct colours: tab10 for up to 10 curves, otherwise samples of viridis."""
    plt = pyplot()
    if cmap is None and n <= 10:
        return [plt.get_cmap("tab10")(i) for i in range(n)]
    cm = plt.get_cmap(cmap or "viridis")
    return [cm(i / max(n - 1, 1)) for i in range(n)]


def save(fig, path, *, return_fig: bool = False, tight: bool = True, rect=None):
    """Save ``fig`` as a PNG at :data:`DPI`; close it unless ``return_fig`` (then return it)."""
    plt = pyplot()
    if tight:
        fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=DPI)
    if return_fig:
        return fig
    plt.close(fig)
    return None


def overrides_text(overrides: Mapping | Iterable[str] | None) -> str:
    """``--set`` overrides as legend text: ``{"d_p": 4e-4, "leak": "darcy"}`` or
    ``["d_p=4e-4", "leak=darcy"]`` -> ``"d_p=4e-4, leak=darcy"`` (empty string for none)."""
    if not overrides:
        return ""
    if isinstance(overrides, Mapping):
        items = [f"{k}={_fmt(v)}" for k, v in overrides.items()]
    elif isinstance(overrides, str):
        items = [overrides.strip()]
    else:
        items = [str(s).strip() for s in overrides]
    return ", ".join(s for s in items if s)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
