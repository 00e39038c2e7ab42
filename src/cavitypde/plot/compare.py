r"""Figures of :mod:`cavitypde.compare`: every solver of a case on the same axes.

* :func:`series_figure` -- paper figure 4 (a-c): R* (or R_eff*), |P* - 1| and |u*| vs t*, log-log;
* :func:`outline_compare_figure` -- paper figure 6 (a-d) style: cavity outlines R(theta)/D_b at a few
  times, one panel per time, every model with an outline in it (buried cases);
* :func:`effective_radius_compare_figure` -- paper figure 7: R_eff* vs t* of every model, the Gao et al.
  (2018) data as markers for N1;
* :func:`matrix_figure` -- the validation job: R*(t*) of the ODE and the particle solver per case,
  small multiples.

Each writes one PNG; ``return_fig=True`` returns the open Figure too.  The error window of the table
(t* >= t_from) is shaded.
"""

from __future__ import annotations

import math
import os
from typing import Sequence

import numpy as np

from cavitypde.plot.style import LINESTYLES, MARKERS, colors, pyplot, save

#: Legend names of the models.
LABELS = {"symmetric": "closed model (symmetric)", "equivalent": r"equivalent circle ($R_m^0 = \delta D_b$)",
          "asymmetric": "per-direction model", "transient": "closed model, transient leak-off",
          "pic": "CMP-PIC (particles)", "gao": "Gao et al. (2018), Table 1"}
#: Outline times [t_c] of :func:`outline_compare_figure`.
OUTLINE_TIMES = (0.1, 0.5, 1.0)


def _style(names):
    cols = colors(max(len(names), 1))
    return {n: dict(color=c, ls=LINESTYLES[i % len(LINESTYLES)]) for i, (n, c) in enumerate(zip(names, cols))}


def _no_minor_labels(ax):
    """Only the decade labels on log axes (minor labels overlap on short ranges)."""
    from matplotlib.ticker import NullFormatter

    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())


def _line(ax, s, y, st, label, *, absval=False):
    t = s.t_star
    y = np.abs(y) if absval else y
    m = (t > 0) & np.isfinite(y) & (y > 0)
    if s.name == "pic":  # the particle run: markers on the line, like the paper's reference data
        ax.loglog(t[m], y[m], marker="o", ms=3, mfc="none", lw=1.0, color=st["color"], ls="-", label=label)
    else:
        ax.loglog(t[m], y[m], color=st["color"], ls=st["ls"], lw=1.4, label=label)


def series_figure(cmp, path: str | os.PathLike, *, title: str = "", return_fig: bool = False):
    """Paper figure 4 (a-c) for one case: (a) R* vs t*, (b) |P* - 1| vs t*, (c) |u*| (leak-off velocity
    at the cavity wall) vs t*, every series on the same axes (experiment data as markers in a)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4))
    names = list(cmp.series)
    st = _style(names)
    for n, s in cmp.series.items():
        lab = LABELS.get(n, n) + (" (reference)" if n == cmp.reference else "")
        if n == "gao":
            axes[0].loglog(s.t_star, s.R_star, "ko", mfc="none", ms=4, label=lab)
            continue
        _line(axes[0], s, s.R_star, st[n], lab)
        if s.P_star is not None:
            _line(axes[1], s, s.P_star - 1.0, st[n], lab, absval=True)
        if s.u_star is not None:
            _line(axes[2], s, s.u_star, st[n], lab, absval=True)
    rlab = r"$R_{eff}^* = R_{eff}/D_b$" if cmp.geometry == "buried" else r"$R^* = R/R_m^0$"
    for ax, yl, t in zip(axes, (rlab, r"$|P^* - 1|$", r"$|u^*| = |u_l| t_c/L$"),
                         ("(a) cavity radius", "(b) cavity overpressure", "(c) gas leak-off velocity")):
        ax.set_xlabel(r"$t^* = t Q_E/E_T$")
        ax.set_ylabel(yl)
        ax.set_title(t, fontsize=10)
        ax.grid(True, which="major", alpha=0.3)
        if cmp.t_to > cmp.t_from:
            ax.axvspan(cmp.t_from, cmp.t_to, color="0.5", alpha=0.08, lw=0)
        ax.set_xlim(left=1e-3)
        _no_minor_labels(ax)
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle(title or f"{cmp.case}: solvers side by side (paper fig. 4a-c); shaded: error window "
                          f"t* >= {cmp.t_from:g}", fontsize=10)
    return save(fig, path, return_fig=return_fig)


def _outline_at(s, t_star, L):
    """(theta, R*) of series ``s`` at the output time nearest ``t_star``, or None.  A series without an
    outline (the equivalent circle, the symmetric model) is drawn as the circle of its radius."""
    o = s.outline
    if o is not None and "t_s" in o and len(o["t_s"]):
        t = np.asarray(o["t_s"])
        times = np.unique(t)
        # the outline's own times are in seconds: the series' t_c links them with t*
        t_c = _t_c_of(s)
        if t_c is None:
            return None
        k = times[int(np.argmin(np.abs(times / t_c - t_star)))]
        if abs(k / t_c - t_star) > 0.25 * t_star:
            return None
        m = t == k
        th, r = np.asarray(o["theta_rad"])[m], np.asarray(o["R_cavity_m"])[m] / L
        order = np.argsort(th)
        return th[order], r[order], k / t_c
    if s.name == "gao" or t_star > s.t_end * (1 + 1e-9) or t_star < s.t_star[0]:
        return None
    th = np.linspace(0, 2 * np.pi, 73)[:-1]
    return th, np.full(th.shape, float(s.at("R_star", t_star))), t_star


def _t_c_of(s):
    res = s.extra.get("result")
    if res is not None:
        return res.params.t_c
    return s.extra.get("t_c")


def outline_compare_figure(cmp, path: str | os.PathLike, *, L: float, t_c: float,
                           times: Sequence[float] = OUTLINE_TIMES, title: str = "", return_fig: bool = False):
    """Cavity outlines R(theta)/L at ``times`` [t_c], one panel per time, every model on the same axes
    (theta = 0 down; the initial free surface z = D_b of a buried case drawn)."""
    plt = pyplot()
    times = [t for t in times if t <= cmp.t_to * (1 + 1e-9)] or [cmp.t_to]
    fig, axes = plt.subplots(1, len(times), figsize=(4.2 * len(times), 4.6), squeeze=False)
    names = [n for n in cmp.series if n != "gao"]
    st = _style(names)
    rmax = 0.0
    for ax, ts in zip(axes[0], times):
        for n in names:
            s = cmp.series[n]
            s.extra.setdefault("t_c", t_c)
            got = _outline_at(s, ts, L)
            if got is None:
                continue
            th, r, tk = got
            th, r = np.append(th, th[0]), np.append(r, r[0])
            rmax = max(rmax, float(np.nanmax(r)))
            kw = dict(color=st[n]["color"], ls=st[n]["ls"], lw=1.4)
            if n == "pic":
                kw.update(ls="-", marker="o", ms=2.5, mfc="none", lw=1.0)
            ax.plot(r * np.sin(th), -r * np.cos(th), label=f"{LABELS.get(n, n)} (t* = {tk:.2g})", **kw)
        ax.plot([0], [0], "k+", ms=8)
        if cmp.geometry == "buried":
            ax.axhline(1.0, color="saddlebrown", lw=1.4, label="initial free surface")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"t* = {ts:g}", fontsize=10)
        ax.set_xlabel(r"$x/L$")
        ax.grid(True, alpha=0.25)
        ax.legend(fontsize=6, loc="lower right")
    axes[0][0].set_ylabel(r"$z/L$ (up)")
    fig.suptitle(title or f"{cmp.case}: cavity outlines $R(\\theta)/L$ (paper fig. 6a-d)", fontsize=10)
    return save(fig, path, return_fig=return_fig)


def effective_radius_compare_figure(cmp, path: str | os.PathLike, *, C_R: float | None = None, title: str = "",
                                    return_fig: bool = False):
    """R_eff* vs t* of every model, log-log, the experiment as open circles (paper figure 7a)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    st = _style(list(cmp.series))
    for n, s in cmp.series.items():
        lab = LABELS.get(n, n) + (" (reference)" if n == cmp.reference else "")
        if n == "gao":
            ax.loglog(s.t_star, s.R_star, "ko", mfc="none", ms=5, label=lab)
        else:
            _line(ax, s, s.R_star, st[n], lab)
    if C_R is not None and cmp.t_to > 0:
        tt = np.geomspace(max(cmp.grid[0], 1e-3), cmp.t_to, 30)
        ax.loglog(tt, C_R * np.sqrt(tt), "k:", lw=0.8, label=r"$C_R\,t^{*1/2}$")
    if cmp.t_to > cmp.t_from:
        ax.axvspan(cmp.t_from, cmp.t_to, color="0.5", alpha=0.08, lw=0)
    ax.set_xlabel(r"$t^* = t Q_E/E_T$")
    ax.set_ylabel(r"$R_{eff}^* = R_{eff}/D_b$")
    ax.grid(True, which="major", alpha=0.3)
    ax.set_xlim(left=1e-3)
    _no_minor_labels(ax)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title or f"{cmp.case}: effective cavity radius (paper fig. 7)", fontsize=10)
    return save(fig, path, return_fig=return_fig)


def matrix_figure(comparisons: Sequence, path: str | os.PathLike, *, title: str = "", return_fig: bool = False):
    """Small multiples of R* (R_eff*) vs t*, one panel per case, every series of its comparison."""
    plt = pyplot()
    n = max(len(comparisons), 1)
    ncol = min(4, n)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.0 * nrow + 0.5), squeeze=False)
    for ax, cmp in zip(axes.flat, comparisons):
        st = _style(list(cmp.series))
        for name, s in cmp.series.items():
            if name == "gao":
                ax.loglog(s.t_star, s.R_star, "ko", mfc="none", ms=3, label=LABELS[name])
            else:
                _line(ax, s, s.R_star, st[name], LABELS.get(name, name))
        ax.set_title(cmp.case, fontsize=9)
        ax.grid(True, which="major", alpha=0.3)
        ax.set_xlim(left=1e-3)
        _no_minor_labels(ax)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=5, loc="upper left")
    for ax in axes.flat[len(comparisons):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(r"$t^*$", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$R^*$ ($R_{eff}^*$ buried)", fontsize=8)
    fig.suptitle(title or "ODE vs particle solver: R*(t*) per case", fontsize=10)
    return save(fig, path, return_fig=return_fig)
