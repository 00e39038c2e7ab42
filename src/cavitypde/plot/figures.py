"""Paper-style figures of closed-model trajectories (figure 4 a, b of the seed paper)."""

from __future__ import annotations

import os
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cavitypde.model.scaling import overpressure_law, radius_law  # noqa: E402


def _colors(n):
    cmap = plt.get_cmap("viridis" if n > 10 else "tab10")
    return [cmap(i / max(n - 1, 1)) if n > 10 else cmap(i) for i in range(n)]


def _finish(fig, ax, path, xlabel, ylabel, title, which="both") -> None:
    """Labels, grid, legend, save and close: the common end of every figure here."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which=which, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def radius_figure(results: Sequence, labels: Sequence[str], path: str | os.PathLike, *, law: bool = True,
                  ylabel: str = r"$R^* = R/R_m^0$") -> None:
    """Log-log R* vs t* of each result, with the scaling law R* = C_R t*^(1/2) dashed."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for res, lab, c in zip(results, labels, _colors(len(results))):
        m = res.t_star > 0
        ax.loglog(res.t_star[m], res.R_star[m], color=c, label=lab)
        if law:
            tt = np.geomspace(max(res.t_star[m][0], 1e-3), res.t_star[-1], 50)
            ax.loglog(tt, radius_law(tt, res.params.C_R), "--", color=c, lw=0.8)
    _finish(fig, ax, path, r"$t^* = t Q_E/E_T$", ylabel, r"cavity radius (dashed: $C_R t^{*1/2}$)")


def overpressure_figure(results: Sequence, labels: Sequence[str], path: str | os.PathLike) -> None:
    """Log-log |P*-1| vs t*, with the late-stage law C_P t*^-2 dashed."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for res, lab, c in zip(results, labels, _colors(len(results))):
        m = res.t_star > 0
        ax.loglog(res.t_star[m], np.abs(res.P_star[m] - 1.0), color=c, label=lab)
        tt = np.geomspace(max(res.t_star[m][0], 1e-2), res.t_star[-1], 50)
        ax.loglog(tt, overpressure_law(tt, res.params.C_P), "--", color=c, lw=0.8)
    ax.axhline(0.01, color="k", lw=0.6, ls=":")
    _finish(fig, ax, path, r"$t^*$", r"$|P^* - 1|$", r"cavity over-pressure (dashed: $C_P t^{*-2}$; dotted: 0.01)")


def comparison_figure(groups: dict, path: str | os.PathLike, title: str) -> None:
    """R* vs t* for several variants of one case (figure 4d style): ``groups`` label -> result."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for (lab, res), c in zip(groups.items(), _colors(len(groups))):
        ax.plot(res.t_star, res.R_star, color=c, label=lab)
    _finish(fig, ax, path, r"$t^*$", r"$R^*$", title, which="major")
