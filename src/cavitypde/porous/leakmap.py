r"""Where can eq. 3.14 be trusted?  The approximation map and the audit along trajectories.

Map.  On a grid of P/P0 in [1.01, 20], R_m/R in [1.05, 50] and d_p in [50 um, 1 mm] (the paper's
range), with R_m held fixed (default 64 mm, the middle of the paper's R_m0 = 32-96 mm; R = R_m/(R_m/R)),
each point is resolved twice (FiPy, ``cells`` cells at Chebyshev points of ln r, Picard tolerance 1e-8, beside
the exact/semi-analytic solution):

* ``ergun-ambient`` -- the *apples-to-apples* reference of eq. 3.14: the same momentum law (inertia
  with rho_g0, as Pi4 is built), so u(3.14)/u(resolved) measures only the average-permeability
  approximation (3.14 with the average velocity 3.15);
* ``ergun-local``   -- the *physical* reference (inertia with the local gas density): the total error
  of the model's leak-off law, including the choice of rho_g0 in Re*.

Ratios written: ``ratio_314_ambient = u(3.14)/u(ergun-ambient)``, ``ratio_314_local =
u(3.14)/u(ergun-local)``, ``ratio_314loc_local`` (3.14 with the local density in Re*),
``ratio_darcy_*`` (eq. 3.13) and ``ratio_317_*``.  The statement of where |ratio - 1| < 5% and < 20%
is printed and written to ``summary.json``.

Audit.  :func:`audit` integrates the closed model for a case, then at every output time solves the
resolved steady problem for the model's (R, R_m, P) and reports the leak-off error over time and in the
cumulative leaked gas mass ``int 2 pi R rho u_l dt``.

Parallelism.  Map points are computed in chunks by a process pool (``workers`` processes; results are
assembled by index, so the output does not depend on the worker count or the completion order).
"""

from __future__ import annotations

import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from cavitypde.errors import CavityInputError

#: Default resolution of ``cavitypde leakoff-map`` (196 points, 2 FiPy solves each, cos-graded mesh).
DEFAULT_GRID = {"n_P": 7, "n_ratio": 7, "n_dp": 4, "R_m": 0.064, "cells": 48}
#: The paper's range.
RANGE = {"P_ratio": (1.01, 20.0), "Rm_over_R": (1.05, 50.0), "d_p": (5e-5, 1e-3)}
METHODS = ("fipy", "exact")


class Progress:
    """A small progress bar on a stream (stderr): ``[#####.....] 40/81 12.3 s``."""

    def __init__(self, total: int, label: str = "", stream=None, width: int = 30, enabled: bool = True):
        self.total, self.label, self.width, self.enabled = max(int(total), 1), label, width, enabled
        self.stream = sys.stderr if stream is None else stream
        self.done, self.t0 = 0, time.time()
        self._draw()

    def _draw(self):
        if not self.enabled:
            return
        k = int(self.width * self.done / self.total)
        self.stream.write(f"\r{self.label} [{'#' * k}{'.' * (self.width - k)}] {self.done}/{self.total} "
                          f"{time.time() - self.t0:.1f} s")
        self.stream.flush()

    def update(self, n: int = 1):
        self.done = min(self.total, self.done + n)
        self._draw()

    def close(self):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def map_grid(n_P: int, n_ratio: int, n_dp: int):
    """The grid axes (geometric spacing): P/P0 [-], R_m/R [-], d_p [m]."""
    for name, n in (("n_P", n_P), ("n_ratio", n_ratio), ("n_dp", n_dp)):
        if not (isinstance(n, int) and 2 <= n <= 200):
            raise CavityInputError(f"{name} = {n!r} is out of range: accepted an integer 2..200")
    return (np.geomspace(*RANGE["P_ratio"], n_P), np.geomspace(*RANGE["Rm_over_R"], n_ratio),
            np.geomspace(*RANGE["d_p"], n_dp))


def map_point(P_ratio: float, Rm_over_R: float, d_p: float, R_m: float, method: str = "fipy",
              cells: int = 64, base=None) -> dict:
    """All leak-off velocities and ratios at one map point (see the module docstring)."""
    from cavitypde.model import leakoff
    from cavitypde.porous import exact

    base = base or {}
    med = exact.Medium(d_p=d_p, **base)
    R, P = R_m / Rm_over_R, P_ratio * med.P0
    row = {"P_ratio": P_ratio, "Rm_over_R": Rm_over_R, "d_p_m": d_p, "R_m": R, "R_outer_m": R_m, "P_Pa": P}
    for law, key in (("ergun-ambient", "ambient"), ("ergun-local", "local")):
        u_ex = float(exact.steady_velocity(R, R_m, P, med, law))
        row[f"u_exact_{key}"] = u_ex
        if method == "fipy":
            from cavitypde.porous import radial

            s = radial.solve_steady(R, R_m, P, med, law, cells=cells, grading="cos", tol=1e-8)
            row[f"u_fipy_{key}"] = s.u_l
            row[f"fipy_error_{key}"] = s.u_l / u_ex - 1.0
            row[f"sweeps_{key}"] = s.sweeps
    args = (R, R_m, P, med.P0, med.K, med.mu)
    row["u_eq314"] = float(leakoff.ergun_314(*args, med.rho_g0, d_p, med.alpha_g))
    row["u_eq314_localrho"] = float(leakoff.ergun_314(*args, P / med.RgT, d_p, med.alpha_g))
    row["u_eq317"] = float(leakoff.ergun_317(*args, med.rho_g0, d_p, med.alpha_g))
    row["u_darcy"] = float(leakoff.darcy_313(*args))
    res = {k: row[f"u_fipy_{k}"] if method == "fipy" else row[f"u_exact_{k}"] for k in ("ambient", "local")}
    for k, u in res.items():
        row[f"u_resolved_{k}"] = u
        row[f"ratio_314_{k}"] = row["u_eq314"] / u
        row[f"ratio_317_{k}"] = row["u_eq317"] / u
        row[f"ratio_darcy_{k}"] = row["u_darcy"] / u
    row["ratio_314loc_local"] = row["u_eq314_localrho"] / res["local"]
    row["Re_star_ambient"] = float(leakoff.reynolds_star(res["ambient"], med.rho_g0, d_p, med.mu, med.alpha_g))
    row["Re_star_local"] = float(leakoff.reynolds_star(res["local"], P / med.RgT, d_p, med.mu, med.alpha_g))
    return row


def _chunk(points, R_m, method, cells, base):
    return [map_point(*pt, R_m, method, cells, base) for pt in points]


def compute_map(n_P: int = 7, n_ratio: int = 7, n_dp: int = 4, *, R_m: float = 0.064, method: str = "fipy",
                cells: int = 48, workers: int | None = None, progress: bool = True, base=None,
                chunk: int = 7) -> dict[str, np.ndarray]:
    """The map as columns (one row per grid point, ordered d_p slowest, then R_m/R, then P/P0).

    Parameters
    ----------
    n_P, n_ratio, n_dp : int
        Grid points along P/P0, R_m/R and d_p.
    R_m : float
        Outer radius [m] held fixed.
    method : {'fipy', 'exact'}
        Resolved solution used in the ratios (the exact one is always computed beside FiPy's).
    cells : int
        FiPy cells.
    workers : int, optional
        Processes (default: CPU count; 1 runs in this process).
    progress : bool
        Progress bar on stderr.
    base : dict, optional
        Medium constants other than d_p (``alpha_g``, ``mu``, ``P0``, ``rho_g0``).
    """
    if method not in METHODS:
        raise CavityInputError(f"method = {method!r} is unknown: accepted {' | '.join(METHODS)}")
    if not (math.isfinite(R_m) and R_m > 0):
        raise CavityInputError(f"R_m = {R_m!r} is out of range: accepted > 0 [m]")
    if not (isinstance(cells, (int, np.integer)) and not isinstance(cells, bool) and cells >= 2):
        raise CavityInputError(f"cells = {cells!r} is out of range: accepted an integer >= 2")
    if workers is not None and not (isinstance(workers, (int, np.integer)) and not isinstance(workers, bool)
                                    and workers >= 1):
        raise CavityInputError(f"workers = {workers!r} is out of range: accepted an integer >= 1")
    Ps, lams, dps = map_grid(n_P, n_ratio, n_dp)
    pts = [(float(p), float(l), float(d)) for d in dps for l in lams for p in Ps]
    chunks = [pts[i:i + chunk] for i in range(0, len(pts), chunk)]
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    bar = Progress(len(pts), "leakoff-map", enabled=progress)
    results: list = [None] * len(chunks)
    try:
        if workers == 1 or len(chunks) == 1:
            for i, c in enumerate(chunks):
                results[i] = _chunk(c, R_m, method, cells, base)
                bar.update(len(c))
        else:
            if method == "fipy":
                import fipy  # noqa: F401  imported once before the fork
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futs = {pool.submit(_chunk, c, R_m, method, cells, base): i for i, c in enumerate(chunks)}
                for f in as_completed(futs):
                    i = futs[f]
                    results[i] = f.result()
                    bar.update(len(chunks[i]))
    finally:
        bar.close()
    rows = [r for c in results for r in c]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def region_statement(cols: dict[str, np.ndarray], key: str) -> dict:
    """Fractions of the grid where |ratio - 1| < 5% and < 20%, and simple bounds that guarantee them.

    The bounds are empirical thresholds on the grid: the resolved Re* (ambient density) and the P/P0
    below which every grid point is within the tolerance (the smallest value at a failing point), and
    the fraction per d_p slice.
    """
    r = cols[key]
    err = np.abs(r - 1.0)
    Re = cols["Re_star_ambient"]
    out = {"key": key, "points": int(r.size), "max_abs_error": float(err.max()),
           "min_ratio": float(r.min()), "max_ratio": float(r.max())}
    for tol in (0.05, 0.20):
        ok = err < tol
        bad_Re = Re[~ok]
        out[f"fraction_within_{int(tol * 100)}pct"] = float(ok.mean())
        out[f"Re_star_below_which_within_{int(tol * 100)}pct"] = float(bad_Re.min()) if bad_Re.size else float("inf")
        bad_P = cols["P_ratio"][~ok]
        out[f"P_ratio_below_which_within_{int(tol * 100)}pct"] = float(bad_P.min()) if bad_P.size else float("inf")
        per = {}
        for d in np.unique(cols["d_p_m"]):
            sel = cols["d_p_m"] == d
            per[f"{d * 1e6:.0f}um"] = float(ok[sel].mean())
        out[f"fraction_within_{int(tol * 100)}pct_by_d_p"] = per
    return out


def map_figures(cols: dict[str, np.ndarray], out: Path) -> list[Path]:
    """Heat maps of (ratio - 1) in percent over (P/P0, R_m/R), one panel per d_p, with 5%/20% contours."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    Ps, lams, dps = (np.unique(cols[k]) for k in ("P_ratio", "Rm_over_R", "d_p_m"))
    files = []
    for key, title in (("ratio_314_ambient", "u(3.14) / u(resolved ergun-ambient)  [apples-to-apples]"),
                       ("ratio_314_local", "u(3.14) / u(resolved ergun-local)  [physical]"),
                       ("ratio_darcy_local", "u(3.13 Darcy) / u(resolved ergun-local)")):
        fig, axes = plt.subplots(1, dps.size, figsize=(3.2 * dps.size + 1.2, 3.4), sharey=True, squeeze=False)
        Z = 100.0 * (cols[key].reshape(dps.size, lams.size, Ps.size) - 1.0)
        vmax = max(float(np.nanmax(np.abs(Z))), 25.0)
        norm = TwoSlopeNorm(vcenter=0.0, vmin=min(-25.0, float(Z.min())), vmax=max(25.0, float(Z.max())))
        for j, ax in enumerate(axes[0]):
            pc = ax.pcolormesh(Ps, lams, Z[j], shading="nearest", cmap="RdBu_r", norm=norm)
            if Ps.size > 1 and lams.size > 1:
                cs = ax.contour(Ps, lams, np.abs(Z[j]), levels=[5.0, 20.0], colors=["k", "k"],
                                linestyles=["-", "--"], linewidths=1)
                ax.clabel(cs, fmt={5.0: "5%", 20.0: "20%"}, fontsize=7)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("P/P0")
            ax.set_title(f"d_p = {dps[j] * 1e6:.0f} um", fontsize=9)
        axes[0][0].set_ylabel("R_m/R")
        fig.colorbar(pc, ax=axes[0].tolist(), label="error [%]")
        fig.suptitle(title, fontsize=10)
        f = out / f"map_{key}.png"
        fig.savefig(f, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.append(f)
    return files


def run_map_command(args) -> int:
    from cavitypde.io.output import atomic_dir, write_csv, write_json

    t0 = time.time()
    cols = compute_map(args.n_P, args.n_ratio, args.n_dp, R_m=args.Rm, method=args.method, cells=args.cells,
                       workers=args.workers, progress=not args.no_progress)
    elapsed = time.time() - t0
    summary = {
        "grid": {"n_P": args.n_P, "n_ratio": args.n_ratio, "n_dp": args.n_dp, "R_outer_m": args.Rm,
                 "range": RANGE, "method": args.method, "cells": args.cells},
        "elapsed_s": elapsed,
        "eq314_vs_ergun_ambient": region_statement(cols, "ratio_314_ambient"),
        "eq314_vs_ergun_local": region_statement(cols, "ratio_314_local"),
        "eq314_localrho_vs_ergun_local": region_statement(cols, "ratio_314loc_local"),
        "darcy_vs_ergun_local": region_statement(cols, "ratio_darcy_local"),
    }
    if args.method == "fipy":
        summary["fipy_vs_exact_max_rel_error"] = {
            k: float(np.max(np.abs(cols[f"fipy_error_{k}"]))) for k in ("ambient", "local")}
    with atomic_dir(args.out) as tmp:
        write_csv(tmp / "leakoff_map.csv", cols)
        write_json(tmp / "summary.json", summary)
        map_figures(cols, tmp)
    for key in ("eq314_vs_ergun_ambient", "eq314_vs_ergun_local", "eq314_localrho_vs_ergun_local",
                "darcy_vs_ergun_local"):
        s = summary[key]
        print(f"{key:30s} ratio in [{s['min_ratio']:.3g}, {s['max_ratio']:.3g}]")
        for tol in (5, 20):
            print(f"    within {tol:2d}%: {100 * s[f'fraction_within_{tol}pct']:5.1f}% of points; every point with "
                  f"resolved Re* < {s[f'Re_star_below_which_within_{tol}pct']:.3g} is")
    if "fipy_vs_exact_max_rel_error" in summary:
        e = summary["fipy_vs_exact_max_rel_error"]
        print(f"FiPy vs exact, max relative difference: ambient {e['ambient']:.2e}, local {e['local']:.2e}")
    print(f"{cols['P_ratio'].size} points in {elapsed:.1f} s; wrote {args.out}/leakoff_map.csv, summary.json, map_*.png")
    return 0


# ----------------------------------------------------------------------------- audit
def audit(params, *, method: str = "exact", cells: int = 100, every: int = 1, result=None) -> dict[str, np.ndarray]:
    """Leak-off error of the closed model along its own trajectory.

    Parameters
    ----------
    params : Params
        A symmetric case (its ``leak`` law is the model audited; ``ergun`` = eq. 3.14 by default).
    method : {'exact', 'fipy'}
        Resolved steady solution at each output time.
    every : int
        Use every k-th output time.
    result : CavityResult, optional
        A trajectory already computed for ``params``.

    Returns
    -------
    dict of ndarray
        Columns t_star, R_m, R_outer_m, P_Pa, u_model, u_resolved_ambient, u_resolved_local and the
        ratios u_model/u_resolved; points with |P/P0 - 1| < 1e-9 are skipped (u = 0/0).
    """
    from cavitypde.model import symmetric
    from cavitypde.porous import exact

    if method not in METHODS:
        raise CavityInputError(f"method = {method!r} is unknown: accepted {' | '.join(METHODS)}")
    if params.leak in ("resolved", "transient", "none"):
        raise CavityInputError(f"leak = {params.leak!r}: the audit checks a closed leak-off law (ergun | darcy)")
    res = symmetric.solve(params) if result is None else result
    med = exact.medium_from_params(params)
    idx = np.arange(0, res.t.size, max(1, int(every)))
    keep = idx[np.abs(res.P[idx] / params.P0 - 1.0) > 1e-9]
    R, Rm, P, u_mod = res.R[keep], res.R_m[keep], res.P[keep], res.u_l[keep]
    cols = {"t_star": res.t_star[keep], "R_m": R, "R_outer_m": Rm, "P_Pa": P, "u_model": u_mod}
    for law, key in (("ergun-ambient", "ambient"), ("ergun-local", "local")):
        if method == "exact":
            u = exact.steady_velocity(R, Rm, P, med, law)
        else:
            from cavitypde.porous import radial

            u = np.array([radial.solve_steady(a, b, c, med, law, cells=cells).u_l for a, b, c in zip(R, Rm, P)])
        cols[f"u_resolved_{key}"] = np.asarray(u, float)
        cols[f"ratio_{key}"] = u_mod / u
    cols["Re_star_ambient"] = med.rho_g0 * np.abs(cols["u_resolved_ambient"]) * med.d_p / (med.mu * (1 - med.alpha_g))
    cols["_t_s"] = res.t[keep]
    return cols


def _trapezoid(y, x):
    from scipy.integrate import trapezoid

    return trapezoid(y, x)


def audit_summary(cols: dict[str, np.ndarray], params) -> dict:
    """Max and leak-weighted errors of an audit, and the error of the cumulative leaked mass."""
    t = cols["_t_s"]
    out = {}
    rho = cols["P_Pa"] / params.RgT0
    for key in ("ambient", "local"):
        r = cols[f"ratio_{key}"]
        flux_res = 2 * np.pi * cols["R_m"] * rho * cols[f"u_resolved_{key}"]
        flux_mod = 2 * np.pi * cols["R_m"] * rho * cols["u_model"]
        w = np.abs(flux_res)
        M_res = float(_trapezoid(flux_res, t)) if t.size > 1 else float("nan")
        M_mod = float(_trapezoid(flux_mod, t)) if t.size > 1 else float("nan")
        out[key] = {"max_abs_error": float(np.max(np.abs(r - 1))), "min_ratio": float(r.min()),
                    "max_ratio": float(r.max()),
                    "leak_weighted_mean_ratio": float(np.sum(w * r) / np.sum(w)) if np.sum(w) > 0 else float("nan"),
                    "leaked_mass_model_kg_m": M_mod, "leaked_mass_resolved_kg_m": M_res,
                    "leaked_mass_ratio": M_mod / M_res if M_res else float("nan")}
    out["max_Re_star_ambient"] = float(np.max(cols["Re_star_ambient"]))
    return out


def run_audit_command(args) -> int:
    from cavitypde.cli.common import case_with_overrides
    from cavitypde.io.output import atomic_dir, write_csv, write_json

    case = case_with_overrides(args.case, args.sets)
    if case.params.R_m0 is None:
        raise CavityInputError(f"case {case.id!r} is not symmetric: the audit needs R_m0")
    cols = audit(case.params, method=args.method, cells=args.cells, every=args.every)
    summ = {"case": case.id, "leak": case.params.leak, "re_density": case.params.re_density,
            "method": args.method, "points": int(cols["t_star"].size), **audit_summary(cols, case.params)}
    out = args.out or f"out/leakoff-audit-{case.id}"
    with atomic_dir(out) as tmp:
        write_csv(tmp / "audit.csv", {k: v for k, v in cols.items() if not k.startswith("_")})
        write_json(tmp / "summary.json", summ)
    if args.json:
        import json

        from cavitypde.io.output import _jsonable

        print(json.dumps(_jsonable(summ), indent=2))
    else:
        for key, lab in (("ambient", "vs resolved ergun-ambient"), ("local", "vs resolved ergun-local")):
            s = summ[key]
            print(f"{case.id} u(model)/u(resolved) {lab}: range [{s['min_ratio']:.4g}, {s['max_ratio']:.4g}], "
                  f"leak-weighted mean {s['leak_weighted_mean_ratio']:.4g}, leaked-mass ratio {s['leaked_mass_ratio']:.4g}")
        print(f"max Re* {summ['max_Re_star_ambient']:.3g}; wrote {out}/audit.csv and summary.json")
    return 0
