"""Files of a verification result: ``result.json``, ``profile.csv``, ``figure.png``, ``field.vtu``."""

from __future__ import annotations

import os
from pathlib import Path

from cavitypde.io.output import write_csv, write_json
from cavitypde.plot.style import pyplot
from cavitypde.verify import summary


def plot_result(res, path):
    """Draw the panels of ``res['plot']`` from ``res['profile']`` into a PNG at ``path``."""
    plt = pyplot()

    panels = res["plot"]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False)
    prof = res["profile"]
    for ax, (xcol, curves, ylabel) in zip(axes[0], panels):
        for col, style, label in curves:
            ax.plot(prof[xcol], prof[col], style, label=label, ms=3, lw=1.2)
        ax.set_xlabel(xcol)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
    status = "PASS" if res["passed"] else "FAIL"
    fig.suptitle(f"{res['name']}: error {res['error']:.3g} (tol {res['tolerance']:.3g}) {status}",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(res, folder):
    """Write ``result.json``, ``profile.csv`` and ``figure.png`` of a result into ``folder``, and
    ``field.vtu`` (final gas state, field names with units) for a 2-D problem."""
    folder = Path(folder)
    os.makedirs(folder, exist_ok=True)
    write_json(folder / "result.json", summary(res))
    if res["profile"]:  # the closed-model and porous checks have a number, not a profile
        write_csv(folder / "profile.csv", res["profile"])
        plot_result(res, folder / "figure.png")
    f = res.get("field")
    if f is not None:
        from cavitypde.io.vtk import write_gas_field

        write_gas_field(folder / "field.vtu", f["x_edges"], f["y_edges"], f["W"], f["alpha_g"], f["R_g"])
