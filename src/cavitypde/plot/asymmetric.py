"""Figures of buried (non-centrally symmetric) cavities: paper figures 6 a-d, 6e / 7 and 2.

* :func:`outline_figure` -- polar outlines R*(theta) = R(theta)/D_b at several times (figure 6 a-d);
* :func:`outline_panels` -- the same for several cases side by side;
* :func:`effective_radius_figure` -- R_eff* vs t* of several cases and models (figure 6e / 7);
* :func:`experiment_figure` -- measured and predicted R_eff(t) (figure 2).

theta = 0 is the bottom of the cavity: the polar axes put it at "S" so the free surface is up.
"""

from __future__ import annotations

import os
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DEFAULT_TIMES = (0.05, 0.1, 0.25, 0.5, 1.0)


def _colors(n):
    cmap = plt.get_cmap("viridis")
    return [cmap(i / max(n - 1, 1)) for i in range(n)]


def _nearest(res, t_star):
    return int(np.argmin(np.abs(res.t_star - t_star)))


def _draw_outlines(ax, res, times, title):
    theta = np.append(res.extra["theta"], 2 * np.pi)
    L = res.params.L
    for ts, c in zip(times, _colors(len(times))):
        if ts > res.t_star[-1] * (1 + 1e-9):
            continue
        k = _nearest(res, ts)
        r = res.extra["R_dir"][k] / L
        ax.plot(theta, np.append(r, r[0]), color=c, label=f"t* = {res.t_star[k]:.2g}")
    ax.set_theta_zero_location("S")
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def outline_figure(res, path: str | os.PathLike, *, times: Sequence[float] = DEFAULT_TIMES, title: str = "") -> None:
    """Polar plot of R*(theta) = R(theta)/D_b of a per-direction run at the output times nearest ``times``."""
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="polar")
    _draw_outlines(ax, res, times, title or r"cavity outline $R^*(\theta) = R(\theta)/D_b$ ($\theta = 0$ at the bottom)")
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.15, -0.15))
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def outline_panels(results: Sequence, labels: Sequence[str], path: str | os.PathLike, *,
                   times: Sequence[float] = DEFAULT_TIMES) -> None:
    """Polar outlines of several per-direction runs side by side (paper figure 6 a-d)."""
    n = len(results)
    fig = plt.figure(figsize=(3.4 * n, 3.8))
    for i, (res, lab) in enumerate(zip(results, labels)):
        ax = fig.add_subplot(1, n, i + 1, projection="polar")
        _draw_outlines(ax, res, times, lab)
    fig.axes[0].legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.3, -0.25))
    fig.suptitle(r"$R^* = R(\theta)/D_b$, $\theta = 0$ at the bottom (free surface up)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def effective_radius_figure(groups: dict, path: str | os.PathLike, *, title: str = "") -> None:
    """Log-log R_eff* vs t*: ``groups`` maps a case label to ``{model_name: result}``.

    Solid lines: the per-direction model; dashed: the equivalent circle (paper figures 6e and 7).
    """
    styles = {"asymmetric": "-", "equivalent": "--"}
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for (lab, byModel), c in zip(groups.items(), _colors(len(groups))):
        for model, res in byModel.items():
            m = res.t_star > 0
            ax.loglog(res.t_star[m], res.R_star[m], styles.get(model, ":"), color=c,
                      label=lab if model == "asymmetric" or "asymmetric" not in byModel else None)
    ax.plot([], [], "k-", label="per-direction (3.16, 3.17, 3.19)")
    ax.plot([], [], "k--", label=r"equivalent circle, $R_m^0 = \delta D_b$")
    ax.set_xlabel(r"$t^* = t Q_E/E_T$")
    ax.set_ylabel(r"$R_{eff}^* = R_{eff}/D_b$")
    ax.set_xlim(left=1e-3)
    ax.set_title(title or "effective cavity radius (paper figures 6e, 7)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def experiment_figure(t_meas, R_meas, predictions: dict, path: str | os.PathLike, *, D_b: float, t_c: float,
                      C_R: float | None = None, title: str = "") -> None:
    """Measured R_eff(t) (markers) against model predictions (lines), paper figure 2 style.

    Left: R_eff [mm] vs t [ms]; right: log-log R_eff* = R_eff/D_b vs t* = t/t_c with C_R t*^(1/2).
    ``predictions`` maps a label to ``(t [s], R_eff [m])``.
    """
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    t_meas = np.asarray(t_meas)
    R_meas = np.asarray(R_meas)
    for (lab, (t, R)), c in zip(predictions.items(), plt.get_cmap("tab10").colors):
        t, R = np.asarray(t), np.asarray(R)
        a1.plot(t * 1e3, R * 1e3, color=c, label=lab)
        m = t > 0
        a2.loglog(t[m] / t_c, R[m] / D_b, color=c, label=lab)
    for ax, x, y in ((a1, t_meas * 1e3, R_meas * 1e3), (a2, t_meas / t_c, R_meas / D_b)):
        ax.plot(x, y, "ko", mfc="none", label="Gao et al. (2018), Table 1")
        ax.grid(True, which="both", alpha=0.3)
    if C_R is not None:
        tt = np.geomspace(t_meas.min() / t_c, t_meas.max() / t_c, 30)
        a2.loglog(tt, C_R * np.sqrt(tt), "k:", lw=0.8, label=r"$C_R t^{*1/2}$")
    a1.set_xlabel("t [ms]")
    a1.set_ylabel(r"$R_{eff}$ [mm]")
    a2.set_xlabel(r"$t^* = t Q_E/E_T$")
    a2.set_ylabel(r"$R_{eff}^* = R_{eff}/D_b$")
    a2.set_xlim(0.5 * t_meas.min() / t_c, 1.5 * t_meas.max() / t_c)
    a1.legend(fontsize=7)
    a2.legend(fontsize=7)
    fig.suptitle(title or "effective cavity radius: experiment and models (paper figure 2)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
