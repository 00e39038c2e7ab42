"""Figures of closed-model trajectories: paper figure 4 a, b, d and the ``run --plot`` figure.

* :func:`radius_figure` -- log-log R* vs t* with the scaling law R* = C_R t*^(1/2) (figure 4a);
* :func:`overpressure_figure` -- log-log |P*-1| vs t* with C_P t*^-2 (figure 4b);
* :func:`comparison_figure` -- R* vs t* of one case under several assumptions (figure 4d);
* :func:`run_figure` -- one run: R [mm] vs t [ms] beside R*, |P*-1| vs t*, injection end marked.

Every function writes a PNG; with ``return_fig=True`` it returns the (open) matplotlib Figure too.
"""

from __future__ import annotations

import os
from typing import Iterable, Mapping, Sequence

import numpy as np

from cavitypde.model.scaling import overpressure_law, radius_law
from cavitypde.plot.style import LINESTYLES, MARKERS, colors, overrides_text, pyplot, save

#: Two curves whose R* differ by less than this relative amount everywhere are called overlapping.
OVERLAP_RTOL = 0.01


def _finish(fig, ax, path, xlabel, ylabel, title, which="both", return_fig=False, legend_loc="best"):
    """Labels, grid, legend, save and close: the common end of every figure here."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which=which, alpha=0.3)
    ax.legend(fontsize=8, loc=legend_loc)
    return save(fig, path, return_fig=return_fig)


def radius_figure(results: Sequence, labels: Sequence[str], path: str | os.PathLike, *, law: bool = True,
                  ylabel: str = r"$R^* = R/R_m^0$", return_fig: bool = False):
    """Log-log R* vs t* of each result, with the scaling law R* = C_R t*^(1/2) dashed in the same colour.

    The legend names each case with its C_R and has one entry for the dashed scaling lines.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for res, lab, c in zip(results, labels, colors(len(results))):
        m = res.t_star > 0
        C_R = res.params.C_R
        ax.loglog(res.t_star[m], res.R_star[m], color=c, label=f"{lab} ($C_R$ = {C_R:.3g})" if law else lab)
        if law and m.any():
            tt = np.geomspace(max(res.t_star[m][0], 1e-3), res.t_star[-1], 50)
            ax.loglog(tt, radius_law(tt, C_R), "--", color=c, lw=0.9)
    if law:
        ax.plot([], [], "--", color="0.3", lw=0.9, label=r"scaling law $C_R\,t^{*1/2}$ (dashed, same colour)")
    return _finish(fig, ax, path, r"$t^* = t Q_E/E_T$", ylabel, "cavity radius (paper fig. 4a)",
                   return_fig=return_fig, legend_loc="upper left")


def overpressure_figure(results: Sequence, labels: Sequence[str], path: str | os.PathLike, *,
                        return_fig: bool = False):
    """Log-log |P*-1| vs t*, with the late-stage law C_P t*^-2 dashed and the 0.01 threshold dotted."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for res, lab, c in zip(results, labels, colors(len(results))):
        dp = np.abs(res.P_star - 1.0)
        m = (res.t_star > 0) & (dp > 0)
        ax.loglog(res.t_star[m], dp[m], color=c, label=lab)
        if m.any():
            tt = np.geomspace(min(max(res.t_star[m][0], 0.1), res.t_star[-1]), res.t_star[-1], 50)
            ax.loglog(tt, overpressure_law(tt, res.params.C_P), "--", color=c, lw=0.9)
    ax.plot([], [], "--", color="0.3", lw=0.9, label=r"late-stage law $C_P\,t^{*-2}$ (dashed, $t^* \geq 0.1$)")
    ax.axhline(0.01, color="k", lw=0.7, ls=":", label=r"$|P^*-1| = 0.01$ (critical time)")
    return _finish(fig, ax, path, r"$t^* = t Q_E/E_T$", r"$|P^* - 1|$", "cavity over-pressure (paper fig. 4b)",
                   return_fig=return_fig)


def _max_rel_diff(a, b) -> float:
    """Largest |R*_a - R*_b| / R*_b over the common t* range (b interpolated onto a's times)."""
    if len(a.t_star) < 2 or len(b.t_star) < 2:
        return float("inf")
    lo, hi = max(a.t_star[0], b.t_star[0]), min(a.t_star[-1], b.t_star[-1])
    m = (a.t_star >= lo) & (a.t_star <= hi)
    if m.sum() < 2:
        return float("inf")
    rb = np.interp(a.t_star[m], b.t_star, b.R_star)
    return float(np.max(np.abs(a.R_star[m] - rb) / np.abs(rb)))


def overlapping_pairs(groups: Mapping, rtol: float = OVERLAP_RTOL) -> list[tuple[str, str, float]]:
    """Pairs of ``groups`` (label -> result) whose R*(t*) differ by less than ``rtol`` everywhere:
    ``(label_a, label_b, max relative difference)``."""
    items = list(groups.items())
    pairs = []
    for i in range(len(items)):
        for j in range(i + 1, len(items)):
            d = _max_rel_diff(items[i][1], items[j][1])
            if d < rtol:
                pairs.append((items[i][0], items[j][0], d))
    return pairs


def comparison_figure(groups: dict, path: str | os.PathLike, title: str, *, return_fig: bool = False):
    """R* vs t* for several variants of one case (figure 4d style): ``groups`` label -> result.

    Each variant has its own colour, line style and marker; variants that overlap (R* within 1 %
    everywhere) are named in a note on the figure.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    n = len(groups)
    for k, ((lab, res), c) in enumerate(zip(groups.items(), colors(n))):
        # markers evenly spaced along the drawn line (output times are not), staggered between curves
        ax.plot(res.t_star, res.R_star, color=c, ls=LINESTYLES[k % len(LINESTYLES)], lw=1.6 if k == 0 else 1.2,
                marker=MARKERS[k % len(MARKERS)], markevery=(0.1 * k / max(n, 1), 0.1), ms=5, mfc="none",
                label=lab)
    notes = [f"'{a}' and '{b}' overlap: R* within {100 * d:.2g} %" for a, b, d in overlapping_pairs(groups)]
    if notes:
        ax.text(0.98, 0.03, "\n".join(notes), transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.6", "alpha": 0.9})
    return _finish(fig, ax, path, r"$t^* = t Q_E/E_T$", r"$R^*$", title, which="major", return_fig=return_fig,
                   legend_loc="upper left")


def run_figure(res, path: str | os.PathLike, *, label: str = "", overrides: Mapping | Iterable[str] | None = None,
               return_fig: bool = False):
    """The figure of one run (``cavitypde run --plot``).

    Left: R [mm] vs t [ms] (dimensional, linear axes). Right: log-log R* = R/L and |P* - 1| vs
    t* = t/t_c with the scaling laws C_R t*^(1/2) and C_P t*^-2 dashed. Both panels mark the end of
    the injection t_inj with a vertical line (a run that ends earlier says so in the legend). The
    legend shows ``label`` and the ``--set`` ``overrides`` (a mapping or ``KEY=VALUE`` strings), e.g.
    ``S4, d_p=4e-4, leak=darcy``. A failed or stopped run shows its message under the panels.

    Parameters
    ----------
    res : CavityResult
        The run (``t`` [s], ``R`` [m], ``P`` [Pa], ``params``).
    path : path
        PNG to write.
    label : str
        Case name (e.g. ``S4``); the model name is appended.
    overrides : mapping or iterable of str, optional
        ``--set`` overrides to show in the legend.
    """
    plt = pyplot()
    p = res.params
    buried = p.D_b is not None
    name = ", ".join(s for s in (label or "run", overrides_text(overrides)) if s)
    curve = f"{name} ({res.model})"
    t_inj = p.t_injection
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 5.0))

    # dimensional panel
    a1.plot(res.t * 1e3, res.R * 1e3, color="C0", lw=1.6, label=curve)
    inside = len(res.t) > 0 and t_inj <= res.t[-1] * (1 + 1e-9)
    inj = f"end of injection, $t_{{inj}}$ = {t_inj * 1e3:.3g} ms"
    if inside:
        a1.axvline(t_inj * 1e3, color="0.4", ls=":", lw=1.0, label=inj)
    else:  # the run ends before the injection does: say so instead of stretching the axis
        a1.plot([], [], color="0.4", ls=":", lw=1.0, label=inj + " (after the last output)")
    a1.set_xlabel("t [ms]")
    a1.set_ylabel(r"$R_{eff}$ [mm]" if buried else "R [mm]")
    a1.set_title("dimensional", fontsize=10)
    a1.grid(True, alpha=0.3)
    a1.legend(fontsize=8, loc="lower right")

    # dimensionless panel
    m = res.t_star > 0
    dp = np.abs(res.P_star - 1.0)
    a2.loglog(res.t_star[m], res.R_star[m], color="C0", lw=1.6,
              label=(r"$R_{eff}^* = R_{eff}/D_b$" if buried else r"$R^* = R/R_m^0$"))
    mp = m & (dp > 0)
    a2.loglog(res.t_star[mp], dp[mp], color="C3", lw=1.6, label=r"$|P^* - 1|$")
    if m.any():
        tt = np.geomspace(max(res.t_star[m][0], 1e-3), res.t_star[-1], 50)
        a2.loglog(tt, radius_law(tt, p.C_R), "--", color="C0", lw=0.9, label=rf"$C_R\,t^{{*1/2}}$, $C_R$ = {p.C_R:.3g}")
        tp = tt[tt >= min(max(0.1, tt[0]), tt[-1])]  # the late-stage law
        a2.loglog(tp, overpressure_law(tp, p.C_P), "--", color="C3", lw=0.9,
                  label=rf"$C_P\,t^{{*-2}}$, $C_P$ = {p.C_P:.3g}")
    if inside:
        a2.axvline(t_inj / p.t_c, color="0.4", ls=":", lw=1.0, label=rf"$t^*_{{inj}}$ = {t_inj / p.t_c:.3g}")
    a2.set_xlabel(r"$t^* = t Q_E/E_T$")
    a2.set_ylabel(r"$R^*$, $|P^* - 1|$")
    a2.set_title(r"dimensionless (dashed: scaling laws; $C_P t^{*-2}$ for $t^* \geq 0.1$)", fontsize=10)
    fig.suptitle(curve, fontsize=11)
    a2.grid(True, which="both", alpha=0.3)
    a2.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
    if getattr(res, "status", 0) != 0 and getattr(res, "message", ""):
        fig.text(0.5, 0.01, str(res.message).splitlines()[0][:140], ha="center", va="bottom", fontsize=8,
                 color="C3" if res.status < 0 else "0.3")
        return save(fig, path, return_fig=return_fig, rect=(0, 0.04, 1, 1))
    return save(fig, path, return_fig=return_fig)
