"""Figures of buried (non-centrally symmetric) cavities: paper figures 6 a-d, 6e / 7 and 2.

* :func:`outline_figure` -- outlines R*(theta) = R(theta)/D_b at several times, free surface drawn (figure 6 a-d);
* :func:`outline_panels` -- the same for several cases side by side;
* :func:`effective_radius_figure` -- R_eff* vs t* of several cases and models, small multiples (figures 6e, 7, 10);
* :func:`experiment_figure` -- measured and predicted R_eff(t) (figure 2).

theta = 0 is the bottom of the cavity; outlines are drawn in the plane (x/D_b, z/D_b) with z up, the
injection point at the origin and the initial free surface at z/D_b = 1 (the bed above the cavity is
pushed up as it grows, so an outline may pass that line).  With ``return_fig=True`` a function
returns the open Figure after writing the PNG.
"""

from __future__ import annotations

import math
import os
from typing import Sequence

import numpy as np

from cavitypde.plot.style import LINESTYLES, colors, pyplot, save

DEFAULT_TIMES = (0.05, 0.1, 0.25, 0.5, 1.0)
#: At most this many curves in one panel of :func:`effective_radius_figure`.
MAX_CURVES_PER_PANEL = 6


def _nearest(res, t_star):
    return int(np.argmin(np.abs(res.t_star - t_star)))


def _draw_outlines(ax, res, times, title, *, surface=True):
    """Outlines x* = R* sin(theta), z* = -R* cos(theta) (theta = 0 down), the injection point and the
    free surface z* = 1 (D_b above the injection point); returns the outline handles."""
    theta = np.append(res.extra["theta"], 2 * np.pi)
    L = res.params.L
    handles = []
    rmax = 0.0
    cm = pyplot().get_cmap("viridis")
    cols = [cm(0.85 * i / max(len(times) - 1, 1)) for i in range(len(times))]  # no pale yellow on the bed
    for ts, c in zip(times, cols):
        if ts > res.t_star[-1] * (1 + 1e-9):
            continue
        k = _nearest(res, ts)
        r = res.extra["R_dir"][k] / L
        r = np.append(r, r[0])
        rmax = max(rmax, float(np.max(r)))
        (h,) = ax.plot(r * np.sin(theta), -r * np.cos(theta), color=c, lw=1.4, label=f"t* = {res.t_star[k]:.2g}")
        handles.append(h)
    ax.plot([0], [0], "k+", ms=8, mew=1.2)
    half = max(1.15 * rmax, 1.2)
    top = max(1.25, 1.1 * rmax)
    if surface:
        ax.axhline(1.0, color="saddlebrown", lw=1.6, label="initial free surface ($z = D_b$)")
        ax.axhspan(-half * 1.5, 1.0, color="tan", alpha=0.18, lw=0)
    ax.set_xlim(-half, half)
    ax.set_ylim(-max(half, rmax * 1.1), top)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)
    ax.grid(True, alpha=0.25)
    return handles


def outline_figure(res, path: str | os.PathLike, *, times: Sequence[float] = DEFAULT_TIMES, title: str = "",
                   return_fig: bool = False):
    """Cavity outlines R(theta)/D_b of a per-direction run at the output times nearest ``times``.

    Drawn in the plane: x/D_b horizontal, z/D_b up, the injection point at the origin (+) and the
    free surface at z = D_b (theta = 0 is the bottom of the cavity, theta = pi the top).
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.4, 5.4))
    _draw_outlines(ax, res, times, title or r"cavity outline $R(\theta)/D_b$")
    ax.set_xlabel(r"$x/D_b$")
    ax.set_ylabel(r"$z/D_b$ (up)")
    ax.legend(fontsize=7, loc="lower right", framealpha=0.9)
    return save(fig, path, return_fig=return_fig)


def outline_panels(results: Sequence, labels: Sequence[str], path: str | os.PathLike, *,
                   times: Sequence[float] = DEFAULT_TIMES, return_fig: bool = False):
    """Outlines of several per-direction runs side by side (paper figure 6 a-d), with the free surface
    z = D_b and one legend inside the figure below the panels."""
    plt = pyplot()
    n = len(results)
    fig, axes = plt.subplots(1, n, figsize=(3.3 * n, 4.3), squeeze=False)
    axes = axes[0]
    best = []
    for ax, res, lab in zip(axes, results, labels):
        h = _draw_outlines(ax, res, times, lab)
        if len(h) > len(best):
            best = h
        ax.set_xlabel(r"$x/D_b$", fontsize=8)
    axes[0].set_ylabel(r"$z/D_b$ (up)", fontsize=8)
    surf = axes[0].get_legend_handles_labels()
    handles = best + [h for h, l in zip(*surf) if "free surface" in l]
    fig.legend(handles, [h.get_label() for h in handles], loc="lower center", ncol=len(handles), fontsize=8,
               frameon=False)
    fig.suptitle(r"cavity outlines $R(\theta)/D_b$ (injection point +, free surface up; paper fig. 6a-d)",
                 fontsize=10)
    return save(fig, path, return_fig=return_fig, rect=(0, 0.07, 1, 1))


def panel_sizes(n_cases: int, curves_per_case: int = 2, max_curves: int = MAX_CURVES_PER_PANEL) -> list[int]:
    """Cases per panel of a small-multiples figure: as few panels as keep each at or below
    ``max_curves`` curves, the cases spread evenly (7 cases of 2 curves -> [3, 2, 2])."""
    per_panel = max(max_curves // max(curves_per_case, 1), 1)
    npan = max(math.ceil(n_cases / per_panel), 1)
    return [n_cases // npan + (1 if i < n_cases % npan else 0) for i in range(npan)]


def effective_radius_figure(groups: dict, path: str | os.PathLike, *, title: str = "", return_fig: bool = False):
    """Log-log R_eff* vs t*: ``groups`` maps a case label to ``{model_name: result}``.

    Small multiples: at most :data:`MAX_CURVES_PER_PANEL` curves per panel (3 cases when each has two
    models), shared axes.  Solid lines: the per-direction model; dashed: the equivalent circle
    (paper figures 6e, 7 and 10).
    """
    plt = pyplot()
    styles = {"asymmetric": "-", "equivalent": "--"}
    names = {"asymmetric": "per-direction (3.16, 3.17, 3.19)", "equivalent": r"equivalent circle, $R_m^0 = \delta D_b$"}
    items = list(groups.items())
    per_case = max((len(v) for _, v in items), default=1)
    sizes = panel_sizes(len(items), per_case)
    npan = len(sizes)
    starts = np.cumsum([0] + sizes)
    chunks = [items[starts[i]:starts[i + 1]] for i in range(npan)]
    ncol = min(3, npan)
    nrow = math.ceil(npan / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow + 0.6), sharex=True, sharey=True,
                             squeeze=False)
    models = []
    for ax, chunk in zip(axes.flat, chunks):
        for (lab, by_model), c in zip(chunk, colors(len(chunk))):
            for k, (model, res) in enumerate(by_model.items()):
                if model not in models:
                    models.append(model)
                m = res.t_star > 0
                ax.loglog(res.t_star[m], res.R_star[m], styles.get(model, LINESTYLES[(k + 2) % 4]), color=c,
                          lw=1.4, label=lab if k == 0 else None)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    for ax in axes.flat[npan:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(r"$t^* = t Q_E/E_T$")
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$R_{eff}^* = R_{eff}/D_b$")
    axes.flat[0].set_xlim(left=1e-3)
    proxies = [axes.flat[0].plot([], [], styles.get(mdl, LINESTYLES[(i + 2) % 4]), color="k", lw=1.2)[0]
               for i, mdl in enumerate(models)]
    fig.legend(proxies, [names.get(mdl, mdl) for mdl in models], loc="lower center", ncol=max(len(models), 1),
               fontsize=8, frameon=False)
    fig.suptitle(title or "effective cavity radius (paper figures 6e, 7)", fontsize=10)
    return save(fig, path, return_fig=return_fig, rect=(0, 0.05 if nrow > 1 else 0.08, 1, 1))


def experiment_figure(t_meas, R_meas, predictions: dict, path: str | os.PathLike, *, D_b: float, t_c: float,
                      C_R: float | None = None, title: str = "", return_fig: bool = False):
    """Measured R_eff(t) (markers) against model predictions (lines), paper figure 2 style.

    Left: R_eff [mm] vs t [ms]; right: log-log R_eff* = R_eff/D_b vs t* = t/t_c with C_R t*^(1/2).
    ``predictions`` maps a label to ``(t [s], R_eff [m])``.
    """
    plt = pyplot()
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
    return save(fig, path, return_fig=return_fig)
