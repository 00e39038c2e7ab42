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

Figures are drawn by :mod:`cavitypde.plot.leakmap`, the commands live in :mod:`cavitypde.cli.porous`.

Parallelism.  Map points are computed in chunks by a process pool (``workers`` processes; results are
assembled by index, so the output does not depend on the worker count or the completion order).
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from cavitypde.checks import choice, integer, is_int, require
from cavitypde.errors import CavityInputError

#: Default resolution of ``cavitypde leakoff-map`` (196 points, 2 FiPy solves each, cos-graded mesh).
DEFAULT_GRID = {"n_P": 7, "n_ratio": 7, "n_dp": 4, "R_m": 0.064, "cells": 48}
#: The paper's range.
RANGE = {"P_ratio": (1.01, 20.0), "Rm_over_R": (1.05, 50.0), "d_p": (5e-5, 1e-3)}
METHODS = ("fipy", "exact")


def map_grid(n_P: int, n_ratio: int, n_dp: int):
    """The grid axes (geometric spacing): P/P0 [-], R_m/R [-], d_p [m]."""
    for name, n in (("n_P", n_P), ("n_ratio", n_ratio), ("n_dp", n_dp)):
        require(is_int(n) and 2 <= n <= 200, name, "an integer 2..200", n)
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
    row = {"P_ratio": P_ratio, "Rm_over_R": Rm_over_R, "d_p_m": d_p, "R_cavity_m": R, "R_outer_m": R_m,
           "P_cavity_Pa": P}
    for law, key in (("ergun-ambient", "ambient"), ("ergun-local", "local")):
        u_ex = float(exact.steady_velocity(R, R_m, P, med, law))
        row[f"u_exact_{key}"] = u_ex
        if method == "fipy":
            from cavitypde.porous import radial

            s = radial.solve_steady(R, R_m, P, med, law, cells=cells, grading="cos", tol=1e-8)
            s.raise_for_status("leakmap.map_point")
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
                cells: int = 48, workers: int | None = None, progress=None, base=None,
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
    progress : cavitypde.progress.Progress, optional
        Updated with the number of points done (None or False: silent).
    base : dict, optional
        Medium constants other than d_p (``alpha_g``, ``mu``, ``P0``, ``rho_g0``).
    """
    choice("method", method, METHODS, what="is unknown")
    require(math.isfinite(R_m) and R_m > 0, "R_m", "> 0 [m]", R_m)
    integer("cells", cells, 2, accepted="an integer >= 2")
    if workers is not None:
        integer("workers", workers, 1, accepted="an integer >= 1")
    Ps, lams, dps = map_grid(n_P, n_ratio, n_dp)
    pts = [(float(p), float(l), float(d)) for d in dps for l in lams for p in Ps]
    chunks = [pts[i:i + chunk] for i in range(0, len(pts), chunk)]
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    bar = progress or None
    results: list = [None] * len(chunks)
    done = 0
    if workers == 1 or len(chunks) == 1:
        for i, c in enumerate(chunks):
            results[i] = _chunk(c, R_m, method, cells, base)
            done += len(c)
            if bar is not None:
                bar.update(done)
    else:
        if method == "fipy":
            from cavitypde.porous.problem import import_fipy

            import_fipy()  # imported once before the fork
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futs = {pool.submit(_chunk, c, R_m, method, cells, base): i for i, c in enumerate(chunks)}
            for f in as_completed(futs):
                i = futs[f]
                results[i] = f.result()
                done += len(chunks[i])
                if bar is not None:
                    bar.update(done)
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


# ----------------------------------------------------------------------------- audit
def audit(params, *, method: str = "exact", cells: int = 100, every: int = 1, result=None,
          progress=None) -> dict[str, np.ndarray]:
    """Leak-off error of the closed model along its own trajectory.

    Parameters
    ----------
    params : Params
        A symmetric case (its ``leak`` law is the model audited; ``ergun`` = eq. 3.14 by default).
    method : {'exact', 'fipy'}
        Resolved steady solution at each output time.
    every : int
        Use every k-th output time, 1 <= every < n_out.
    result : CavityResult, optional
        A trajectory already computed for ``params``.

    progress : cavitypde.progress.Progress, optional
        Updated with the number of resolved points done (``method = 'fipy'``).

    Returns
    -------
    dict of ndarray
        Columns t_s, t_star, R_cavity_m, R_outer_m, P_cavity_Pa, u_leak_model_m_s,
        u_resolved_ambient, u_resolved_local [m/s] and the ratios u_model/u_resolved; points with
        |P/P0 - 1| < 1e-9 are skipped (u = 0/0).
    """
    from cavitypde.model import symmetric
    from cavitypde.porous import exact

    choice("method", method, METHODS, what="is unknown")
    n_out = int(params.n_out)
    require(is_int(every) and 1 <= every < max(n_out, 2), "every", f"an integer 1 <= every < n_out = {n_out}", every)
    if params.leak in ("resolved", "transient", "none"):
        raise CavityInputError(f"leak = {params.leak!r}: the audit checks a closed leak-off law (ergun | darcy)")
    res = symmetric.solve(params) if result is None else result
    med = exact.medium_from_params(params)
    idx = np.arange(0, res.t.size, int(every))
    keep = idx[np.abs(res.P[idx] / params.P0 - 1.0) > 1e-9]
    if keep.size == 0:
        raise CavityInputError(f"every = {every}: no output time with P != P0 is left to audit; accepted a smaller every")
    R, Rm, P, u_mod = res.R[keep], res.R_m[keep], res.P[keep], res.u_l[keep]
    cols = {"t_s": res.t[keep], "t_star": res.t_star[keep], "R_cavity_m": R, "R_outer_m": Rm, "P_cavity_Pa": P,
            "u_leak_model_m_s": u_mod}
    for law, key in (("ergun-ambient", "ambient"), ("ergun-local", "local")):
        if method == "exact":
            u = exact.steady_velocity(R, Rm, P, med, law)
        else:
            from cavitypde.porous import radial

            u = []
            for a, b, c in zip(R, Rm, P):
                u.append(radial.solve_steady(a, b, c, med, law, cells=cells).raise_for_status("leakmap.audit").u_l)
                if progress is not None:
                    progress.step()
            u = np.array(u)
        cols[f"u_resolved_{key}"] = np.asarray(u, float)
        cols[f"ratio_{key}"] = u_mod / u
    cols["Re_star_ambient"] = med.rho_g0 * np.abs(cols["u_resolved_ambient"]) * med.d_p / (med.mu * (1 - med.alpha_g))
    return cols


def _trapezoid(y, x):
    from scipy.integrate import trapezoid

    return trapezoid(y, x)


def audit_summary(cols: dict[str, np.ndarray], params) -> dict:
    """Max and leak-weighted errors of an audit, and the error of the cumulative leaked mass."""
    t = cols["t_s"]
    out = {}
    rho = cols["P_cavity_Pa"] / params.RgT0
    for key in ("ambient", "local"):
        r = cols[f"ratio_{key}"]
        flux_res = 2 * np.pi * cols["R_cavity_m"] * rho * cols[f"u_resolved_{key}"]
        flux_mod = 2 * np.pi * cols["R_cavity_m"] * rho * cols["u_leak_model_m_s"]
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
