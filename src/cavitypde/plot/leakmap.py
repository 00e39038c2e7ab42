"""Figures of the leak-off approximation map (``cavitypde leakoff-map``).

Each figure shows one ratio u(law)/u(resolved) over (P/P0, R_m/R), one panel per d_p, with the 5% and
20% contours.  The eq. 3.14 ratios stay within tens of percent and are drawn as errors in percent; the
Darcy ratio spans orders of magnitude (Darcy ignores inertia), so it is drawn on a log-ratio scale
(log2 of the ratio, symmetric about 1, colour bar labelled with the ratio itself).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: (column, title, scale) of the three maps; scale 'percent' or 'log-ratio'.
MAPS = (("ratio_314_ambient", "u(3.14) / u(resolved ergun-ambient)  [apples-to-apples]", "percent"),
        ("ratio_314_local", "u(3.14) / u(resolved ergun-local)  [physical]", "percent"),
        ("ratio_darcy_local", "u(3.13 Darcy) / u(resolved ergun-local)", "log-ratio"))


def map_figures(cols: dict[str, np.ndarray], out: Path) -> list[Path]:
    """Heat maps of the ratios in ``cols`` (see :data:`MAPS`) written as ``out/map_<column>.png``."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    out = Path(out)
    Ps, lams, dps = (np.unique(cols[k]) for k in ("P_ratio", "Rm_over_R", "d_p_m"))
    files = []
    for key, title, scale in MAPS:
        fig, axes = plt.subplots(1, dps.size, figsize=(3.2 * dps.size + 1.2, 3.4), sharey=True, squeeze=False)
        ratio = cols[key].reshape(dps.size, lams.size, Ps.size)
        err = 100.0 * np.abs(ratio - 1.0)
        if scale == "percent":
            Z = 100.0 * (ratio - 1.0)
            norm = TwoSlopeNorm(vcenter=0.0, vmin=min(-25.0, float(Z.min())), vmax=max(25.0, float(Z.max())))
            label = "error u/u_resolved - 1 [%]"
        else:
            Z = np.log2(ratio)
            m = max(float(np.max(np.abs(Z))), 0.5)
            norm = TwoSlopeNorm(vcenter=0.0, vmin=-m, vmax=m)
            label = "u/u_resolved (log scale)"
        for j, ax in enumerate(axes[0]):
            pc = ax.pcolormesh(Ps, lams, Z[j], shading="nearest", cmap="RdBu_r", norm=norm)
            if Ps.size > 1 and lams.size > 1:
                cs = ax.contour(Ps, lams, err[j], levels=[5.0, 20.0], colors=["k", "k"], linestyles=["-", "--"],
                                linewidths=1)
                ax.clabel(cs, fmt={5.0: "5%", 20.0: "20%"}, fontsize=7)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("P/P0")
            ax.set_title(f"d_p = {dps[j] * 1e6:.0f} um", fontsize=9)
        axes[0][0].set_ylabel("R_m/R")
        cb = fig.colorbar(pc, ax=axes[0].tolist(), label=label)
        if scale == "log-ratio":
            ticks = np.arange(np.floor(norm.vmin), np.ceil(norm.vmax) + 1)
            ticks = ticks[(ticks >= norm.vmin) & (ticks <= norm.vmax)]
            if ticks.size > 9:
                ticks = ticks[:: int(np.ceil(ticks.size / 9))]
            cb.set_ticks(ticks)
            cb.set_ticklabels([f"{2.0 ** t:.3g}" for t in ticks])
        fig.suptitle(title, fontsize=10)
        f = out / f"map_{key}.png"
        fig.savefig(f, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.append(f)
    return files
