r"""The physics of ``cavitypde leakoff2d``: the 2-D resolved leak-off of a buried cavity against the
per-direction law (eq. 3.17 on each direction's tube R(theta) .. R_m(theta)) and eq. 3.14 on the
equivalent circle (R_eff = sqrt(A_c/pi), R_m,eff = sqrt((A_c + A_s)/pi)).

Per-direction table (one row per direction theta_i [rad], 0 at the bottom, pi towards the surface):
``R_cavity_m`` (the outline), ``R_outer_m`` (the model's R_m(theta)), ``u_leak_2d_m_s`` (2-D face fluxes
averaged over the direction's bin), ``u_leak_eq317_m_s``, ``u_leak_eq314_equiv_m_s`` and the ratios to
the 2-D value.  Mass rates per unit depth [kg m^-1 s^-1]: ``mdot_cavity_kg_m_s`` (2-D, through the
outline), ``mdot_surface_kg_m_s`` (2-D, through the free surface), ``mdot_eq317_kg_m_s`` (sum of
rho_c u_i R_i dtheta), ``mdot_eq314_equiv_kg_m_s`` (2 pi R_eff rho_c u_eff).
"""

from __future__ import annotations

import math

import numpy as np

from cavitypde.checks import choice, is_real
from cavitypde.errors import CavityInputError
from cavitypde.porous import bed2d, meshes
from cavitypde.params import RE_DENSITY_OPTIONS as RE_DENSITIES
from cavitypde.porous.exact import Medium


def compare(sol, theta, R_dir, R_m_dir, med: Medium, re_density: str = "ambient") -> dict:
    """The per-direction table and the mass rates of one 2-D solution (module docstring)."""
    from cavitypde.model import leakoff

    choice("re_density", re_density, RE_DENSITIES, what="is unknown")
    P = sol.P_c
    theta = np.asarray(theta, float)
    R_dir = np.asarray(R_dir, float)
    R_m_dir = np.asarray(R_m_dir, float)
    rho = med.rho_g0 if re_density == "ambient" else P / med.RgT
    args = (R_dir, R_m_dir, P, med.P0, med.K, med.mu)
    u317 = np.asarray(leakoff.ergun_317(*args, rho, med.d_p, med.alpha_g), float)
    w = 2 * math.pi / theta.size
    A_c = 0.5 * w * np.sum(R_dir**2)
    A_s = 0.5 * w * np.sum(R_m_dir**2 - R_dir**2)
    R_eff, R_m_eff = math.sqrt(A_c / math.pi), math.sqrt((A_c + A_s) / math.pi)
    u314 = float(leakoff.ergun_314(R_eff, R_m_eff, P, med.P0, med.K, med.mu, rho, med.d_p, med.alpha_g))
    u2d = sol.leakoff_profile(theta)
    rho_c = P / med.RgT
    with np.errstate(divide="ignore", invalid="ignore"):
        table = {"theta_rad": theta, "R_cavity_m": R_dir, "R_outer_m": R_m_dir, "u_leak_2d_m_s": u2d,
                 "u_leak_eq317_m_s": u317, "u_leak_eq314_equiv_m_s": np.full(theta.size, u314),
                 "ratio_eq317_to_2d": u317 / u2d, "ratio_eq314_equiv_to_2d": u314 / u2d}
    m317 = float(rho_c * w * np.sum(u317 * R_dir))
    m314 = float(2 * math.pi * R_eff * rho_c * u314)
    return {"table": table,
            "mdot_cavity_kg_m_s": sol.mdot_cavity, "mdot_surface_kg_m_s": sol.mdot_surface,
            "mdot_eq317_kg_m_s": m317, "mdot_eq314_equiv_kg_m_s": m314,
            "ratio_mdot_eq317_to_2d": m317 / sol.mdot_cavity if sol.mdot_cavity else None,
            "ratio_mdot_eq314_equiv_to_2d": m314 / sol.mdot_cavity if sol.mdot_cavity else None,
            "R_eff_m": R_eff, "R_outer_eff_m": R_m_eff}


def summary(sol, extra: dict) -> dict:
    """The JSON of ``leakoff2d`` (inputs, solver figures, mass rates, per-direction table)."""
    g = sol.geometry
    return {"status": sol.status, "message": sol.message, "law": sol.law, "P_cavity_Pa": sol.P_c,
            "K_m2": sol.medium.K, "d_p_m": sol.medium.d_p, "depth_m": g.depth, "width_m": g.width, "height_m": g.height,
            "n_cells": sol.n_cells, "sweeps": sol.sweeps, "final_residual": sol.change,
            "mdot_walls_kg_m_s": sol.mdot_walls,
            "conservation_error": (sol.mdot_surface / sol.mdot_cavity - 1.0) if sol.mdot_cavity else None,
            **extra}


def default_directions(n: int = 32) -> np.ndarray:
    return 2 * math.pi * np.arange(n) / n


def raw(geom, P: float, med: Medium, law: str, *, resolution: int = 64, n_dir: int = 32, re_density="ambient",
        solver=None):
    """Solve a given geometry and compare per direction with eq. 3.17 on tubes R(theta) .. R_m(theta).

    The tubes' outer radius is the paper's rule R_m(theta) = depth (2 + cos theta)^2 (section 4.2, with
    D_b = the centre depth); a direction where the outline reaches it gets NaN.
    Returns ``(BedSolution, summary dict)``.
    """
    sol = bed2d.solve_steady(geom, P, med, law, resolution=resolution, solver=solver)
    theta = default_directions(n_dir)
    # the outline radius per direction: ray from the centre (outline is star-shaped for polar input)
    pts = geom.points()
    ang = np.mod(np.arctan2(pts[:, 0], -pts[:, 1]), 2 * math.pi)
    order = np.argsort(ang)
    rr = np.hypot(pts[:, 0], pts[:, 1])[order]
    R_dir = np.interp(theta, ang[order], rr, period=2 * math.pi)
    R_m_dir = geom.depth * (2.0 + np.cos(theta)) ** 2
    R_m_dir = np.where(R_m_dir > R_dir, R_m_dir, np.nan)
    return sol, summary(sol, compare(sol, theta, R_dir, R_m_dir, med, re_density))


def case_state(params, t_star: float):
    """The per-direction model's state at t*: (theta, R(theta), R_m(theta), u_l(theta), P [Pa], result)."""
    from cavitypde.model import asymmetric

    if params.D_b is None:
        raise CavityInputError("the case has no D_b: leakoff2d CASE needs a buried case (geometry = buried)")
    if not (is_real(t_star) and 0 < t_star <= params.t_end_star):
        raise CavityInputError(f"--time = {t_star!r} is out of range: accepted 0 < TSTAR <= t_end_star = "
                               f"{params.t_end_star:g}")
    t_star = float(t_star)  # a NumPy float32 would make t float32
    res = asymmetric.solve(params)
    t = t_star * params.t_c
    if res.t[-1] < t * (1 - 1e-12):
        raise CavityInputError(f"--time = {t_star:g}: the per-direction model stopped at t* = {res.t[-1] / params.t_c:.4g} "
                               f"({res.message}); accepted an earlier time")
    x = res.extra
    R_dir = np.array([np.interp(t, res.t, x["R_dir"][:, i]) for i in range(x["theta"].size)])
    R_m_dir = np.array([np.interp(t, res.t, x["R_m_dir"][:, i]) for i in range(x["theta"].size)])
    u_dir = np.array([np.interp(t, res.t, x["u_dir"][:, i]) for i in range(x["theta"].size)])
    P = float(np.interp(t, res.t, res.P))
    return x["theta"], R_dir, R_m_dir, u_dir, P, res


def from_case(params, t_star: float, law: str = "ergun-local", *, resolution: int = 64, width=None, height=None,
              solver=None):
    """Solve the 2-D field for the per-direction model's state at t* (outline, P, D_b of the case).

    Returns ``(BedSolution, summary dict)``; the table also holds the model's own ``u_leak_model_m_s``.
    """
    from cavitypde.porous.exact import medium_from_params

    theta, R_dir, R_m_dir, u_dir, P, res = case_state(params, t_star)
    med = medium_from_params(params)
    ext = float(np.max(R_dir))
    W0, H0 = bed2d.default_bed(params.D_b, ext)
    geom = meshes.outline_geometry(meshes.polar_outline(theta, R_dir), params.D_b, width or W0, height or H0)
    sol = bed2d.solve_steady(geom, P, med, law, resolution=resolution, solver=solver)
    cmp_ = compare(sol, theta, R_dir, R_m_dir, med, params.re_density)
    with np.errstate(divide="ignore", invalid="ignore"):
        cmp_["table"]["u_leak_model_m_s"] = u_dir
        cmp_["table"]["ratio_model_to_2d"] = u_dir / cmp_["table"]["u_leak_2d_m_s"]
    extra = {"case": getattr(params, "id", None), "t_star": t_star, "t_s": t_star * params.t_c, "D_b_m": params.D_b,
             **cmp_}
    return sol, summary(sol, extra)


def read_outline(path) -> np.ndarray:
    """Outline points (x, y) [m] relative to the centre from a CSV with a header ``x,y`` or ``theta,R``
    (``theta_rad`` and ``R_cavity_m``/``R_m`` accepted: the per-direction model's outline.csv of one time)."""
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise CavityInputError(f"--outline {str(path)!r} does not exist")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise CavityInputError(f"--outline {str(path)!r}: not a UTF-8 text file") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 2:
        raise CavityInputError(f"--outline {str(path)!r}: accepted a header line and >= 8 rows")
    head = [h.strip().lower() for h in lines[0].split(",")]
    try:
        data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]], float)
    except ValueError:
        raise CavityInputError(f"--outline {str(path)!r}: non-numeric values after the header") from None
    if data.ndim != 2 or data.shape[1] != len(head):
        raise CavityInputError(f"--outline {str(path)!r}: every row needs {len(head)} values")
    col = {h: i for i, h in enumerate(head)}
    if "x" in col and "y" in col:
        return data[:, [col["x"], col["y"]]]
    th = next((col[k] for k in ("theta", "theta_rad") if k in col), None)
    R = next((col[k] for k in ("r", "r_cavity_m", "r_m") if k in col), None)
    if th is None or R is None:
        raise CavityInputError(f"--outline {str(path)!r}: header {lines[0]!r}; accepted columns x,y or theta,R")
    if "t_s" in col and np.unique(data[:, col["t_s"]]).size > 1:
        raise CavityInputError(f"--outline {str(path)!r} holds several times; accepted the rows of one time")
    return meshes.polar_outline(data[:, th], data[:, R])


def audit(params, t_stars, law: str = "ergun-ambient", *, resolution: int = 32, solver=None, progress=None) -> dict:
    """The per-direction leak-off (eq. 3.17 on R(theta) .. R_m(theta)) against the 2-D field along a buried
    case's trajectory, at the model times ``t_stars`` (each must precede the break-through of the outline
    at the free surface).  ``law`` defaults to ergun-ambient, the momentum law eq. 3.17 is built with.

    Returns columns (one row per time): ``t_star``, ``P_cavity_Pa``, ``mdot_2d_kg_m_s``,
    ``mdot_model_kg_m_s`` (the model's own per-direction u_l), ``ratio_mdot_model_to_2d``,
    ``ratio_mdot_eq314_equiv_to_2d``, ``max_dir_error`` (max over directions of |u_model/u_2d - 1|),
    ``theta_max_error_rad``, ``top_ratio`` and ``bottom_ratio`` (u_model/u_2d at theta = pi and 0).
    """
    from cavitypde.porous.exact import medium_from_params

    rows = []
    theta_all, Rd_all = None, None
    for k, ts in enumerate(t_stars):
        theta, R_dir, R_m_dir, u_dir, P, res = case_state(params, float(ts))
        med = medium_from_params(params)
        W0, H0 = bed2d.default_bed(params.D_b, float(np.max(R_dir)))
        geom = meshes.outline_geometry(meshes.polar_outline(theta, R_dir), params.D_b, W0, H0)
        sol = bed2d.solve_steady(geom, P, med, law, resolution=resolution, solver=solver)
        sol.raise_for_status("leakoff2d.audit")
        c = compare(sol, theta, R_dir, R_m_dir, med, params.re_density)
        u2d = c["table"]["u_leak_2d_m_s"]
        w = 2 * math.pi / theta.size
        rho_c = P / med.RgT
        m_model = float(rho_c * w * np.sum(u_dir * R_dir))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = u_dir / u2d
        i = int(np.nanargmax(np.abs(r - 1)))
        top = int(np.argmin(np.abs(theta - math.pi)))
        rows.append({"t_star": float(ts), "P_cavity_Pa": P, "mdot_2d_kg_m_s": sol.mdot_cavity,
                     "mdot_model_kg_m_s": m_model, "ratio_mdot_model_to_2d": m_model / sol.mdot_cavity,
                     "ratio_mdot_eq314_equiv_to_2d": c["ratio_mdot_eq314_equiv_to_2d"],
                     "max_dir_error": float(np.abs(r[i] - 1)), "theta_max_error_rad": float(theta[i]),
                     "top_ratio": float(r[top]), "bottom_ratio": float(r[0]), "n_cells": sol.n_cells})
        if progress is not None:
            progress.update(k + 1)
    return {key: np.array([row[key] for row in rows]) for key in rows[0]} if rows else {}
