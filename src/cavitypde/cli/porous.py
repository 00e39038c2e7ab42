"""Porous-flow commands: ``leakoff``, ``leakoff-map``, ``leakoff-audit`` and ``show``.

``cavitypde leakoff --R M --Rm M --P PA --d-p M [--law L] [--cells N] [--json] [--out DIR]``
    one resolved steady ring solve (FiPy) against eqs 3.13, 3.14 and 3.17.
``cavitypde leakoff-map [--out DIR]``
    the approximation map u(3.14)/u(resolved) and u(Darcy)/u(resolved) over the paper's range.
``cavitypde leakoff-audit CASE``
    the model's leak-off error along an ODE trajectory.
``cavitypde show FILE --field P --out PNG``
    off-screen render of one of our VTK files.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from cavitypde.errors import CavityInputError

COMMANDS = (
    ("leakoff", "resolved steady gas leak-off through the ring (FiPy) against eqs 3.13, 3.14, 3.17"),
    ("leakoff-map", "map of u(3.14)/u(resolved) and u(Darcy)/u(resolved) over P/P0, R_m/R, d_p"),
    ("leakoff-audit", "leak-off error of the closed model along a case's trajectory (resolved steady)"),
    ("show", "render a VTK file (.vtu, .pvd) off-screen to PNG with pyvista"),
)


def _medium_args(p):
    p.add_argument("--alpha-g", type=float, default=0.4, help="gas volume fraction [-] (default 0.4)")
    p.add_argument("--mu", type=float, default=1.81e-5, help="gas viscosity [Pa s] (default 1.81e-5)")
    p.add_argument("--P0", type=float, default=1.0e5, help="ambient pressure [Pa] (default 1e5)")
    p.add_argument("--rho-g0", type=float, default=1.18, help="ambient gas density [kg/m3] (default 1.18)")


def add_args(name, p):
    if name == "leakoff":
        p.add_argument("--R", type=float, required=True, help="cavity radius [m]")
        p.add_argument("--Rm", type=float, required=True, help="outer ring radius [m], > R")
        p.add_argument("--P", type=float, required=True, help="cavity pressure [Pa], > 0")
        p.add_argument("--d-p", type=float, required=True, help="particle diameter [m], > 0")
        p.add_argument("--law", default="ergun-local",
                       help="resolved momentum law: darcy | ergun-local (physical, default) | ergun-ambient")
        p.add_argument("--re-density", default="ambient",
                       help="density in Re* of eqs 3.14/3.17: ambient (default, as Pi4) | local")
        p.add_argument("--cells", type=int, default=200, help="FiPy cells across the ring (default 200)")
        p.add_argument("--grading", default="cos", help="'cos' (default: Chebyshev points of ln r, refined at both "
                       "faces; second order also for thick rings), 'log' (uniform in ln r) or a cell-size ratio "
                       "outward (1: uniform; inaccurate for R_m/R >> 10 at 200 cells)")
        _medium_args(p)
        p.add_argument("--transient", type=float, default=None, metavar="TAU",
                       help="with --out: also run the transient filling of the ring from P0 (cavity face held at P) "
                            "for TAU relaxation times alpha_g mu (R_m-R)^2/(K P), written as series.pvd + .vtu")
        p.add_argument("--json", action="store_true", help="print JSON instead of a table")
        p.add_argument("--out", default=None, metavar="DIR", help="write leakoff.json and ring.vtu into DIR")
    elif name == "leakoff-map":
        from cavitypde.porous.leakmap import DEFAULT_GRID

        p.add_argument("--out", default="out/leakoff-map", metavar="DIR", help="output folder (default out/leakoff-map)")
        p.add_argument("--n-P", type=int, default=DEFAULT_GRID["n_P"], help=f"P/P0 points in [1.01, 20] (default {DEFAULT_GRID['n_P']})")
        p.add_argument("--n-ratio", type=int, default=DEFAULT_GRID["n_ratio"], help=f"R_m/R points in [1.05, 50] (default {DEFAULT_GRID['n_ratio']})")
        p.add_argument("--n-dp", type=int, default=DEFAULT_GRID["n_dp"], help=f"d_p points in [50 um, 1 mm] (default {DEFAULT_GRID['n_dp']})")
        p.add_argument("--Rm", type=float, default=DEFAULT_GRID["R_m"], help=f"outer radius [m] held fixed (default {DEFAULT_GRID['R_m']})")
        p.add_argument("--method", default="fipy", help="resolved solution: fipy (default, with the exact one beside it) | exact")
        p.add_argument("--cells", type=int, default=DEFAULT_GRID["cells"], help=f"FiPy cells (default {DEFAULT_GRID['cells']})")
        p.add_argument("--workers", type=int, default=None, help="processes (default: the CPU count)")
        p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    elif name == "leakoff-audit":
        from cavitypde.cli.common import add_set_arg

        p.add_argument("case", help="case id (S1-S7) or TOML path")
        add_set_arg(p)
        p.add_argument("--method", default="exact", help="resolved solution at each output time: exact (default) | fipy")
        p.add_argument("--cells", type=int, default=100, help="FiPy cells with --method fipy (default 100)")
        p.add_argument("--every", type=int, default=1, help="use every k-th output time (default 1)")
        p.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/leakoff-audit-CASE)")
        p.add_argument("--json", action="store_true", help="print the summary as JSON")
    elif name == "show":
        p.add_argument("file", help=".vtu, .vtk, .vtp or .pvd file")
        p.add_argument("--field", default="P", help="cell or point array to colour by (default P)")
        p.add_argument("--out", required=True, metavar="PNG", help="PNG to write")
        p.add_argument("--index", type=int, default=None, help="dataset of a .pvd (default: last)")
        p.add_argument("--log", action="store_true", help="logarithmic colour scale")


#: |u_resolved/u_exact - 1| above which ``leakoff`` warns on stderr that the mesh is too coarse
MESH_WARNING = 1e-2


def leakoff_report(R, R_m, P, d_p, *, law="ergun-local", re_density="ambient", cells=200, grading="cos",
                   alpha_g=0.4, mu=1.81e-5, P0=1.0e5, rho_g0=1.18):
    """Resolve one ring and compare with eqs 3.13, 3.14, 3.17.  Returns ``(report dict, RingSolution)``."""
    from cavitypde.model import leakoff
    from cavitypde.porous import exact, radial

    if re_density not in ("ambient", "local"):
        raise CavityInputError(f"re_density = {re_density!r} is unknown: accepted ambient | local")
    med = exact.Medium(d_p=d_p, alpha_g=alpha_g, mu=mu, P0=P0, rho_g0=rho_g0)
    exact.check_ring(R, R_m, P, law)
    sol = radial.solve_steady(R, R_m, P, med, law, cells=cells, grading=grading)
    rho = rho_g0 if re_density == "ambient" else P / med.RgT
    args = (R, R_m, P, P0, med.K, mu)
    u314 = float(leakoff.ergun_314(*args, rho, d_p, alpha_g))
    u317 = float(leakoff.ergun_317(*args, rho, d_p, alpha_g))
    ud = float(leakoff.darcy_313(*args))
    u_ex = float(exact.steady_velocity(R, R_m, P, med, law))
    rep = {
        "inputs": {"R_m": R, "R_outer_m": R_m, "P_Pa": P, "d_p_m": d_p, "law": law, "re_density": re_density,
                   "alpha_g": alpha_g, "mu_Pa_s": mu, "P0_Pa": P0, "rho_g0_kg_m3": rho_g0, "K_KC_m2": med.K},
        "u_resolved_m_s": sol.u_l,
        "u_exact_m_s": u_ex,
        "u_eq314_m_s": u314,
        "u_eq317_m_s": u317,
        "u_darcy_m_s": ud,
        "ratio_eq314_to_resolved": u314 / sol.u_l,
        "ratio_eq317_to_resolved": u317 / sol.u_l,
        "ratio_darcy_to_resolved": ud / sol.u_l,
        "resolved_vs_exact_rel_error": sol.u_l / u_ex - 1.0,
        "Re_star_cavity_ambient": float(leakoff.reynolds_star(sol.u_l, rho_g0, d_p, mu, alpha_g)),
        "Re_star_cavity_local": float(leakoff.reynolds_star(sol.u_l, P / med.RgT, d_p, mu, alpha_g)),
        "mass_flux_kg_m_s": sol.m,
        "cells": sol.cells,
        "grading": grading,
        "sweeps": sol.sweeps,
        "final_residual": sol.change,
        "flux_imbalance": sol.imbalance,
    }
    return rep, sol


def _print_table(rep):
    rows = [(k, v) for k, v in rep.items() if k != "inputs"]
    inp = rep["inputs"]
    print(f"ring R = {inp['R_m']:g} m, R_m = {inp['R_outer_m']:g} m, P = {inp['P_Pa']:g} Pa, d_p = {inp['d_p_m']:g} m, "
          f"law {inp['law']}, Re* density in 3.14/3.17: {inp['re_density']}")
    for k, v in rows:
        print(f"  {k:30s} {v:.10g}" if isinstance(v, float) else f"  {k:30s} {v}")


def _grading(text):
    if text in ("log", "cos"):
        return text
    try:
        return float(text)
    except ValueError:
        raise CavityInputError(f"--grading = {text!r}: accepted a ratio in [0.5, 2], 'log' or 'cos'") from None


def _run_leakoff(args):
    args.grading = _grading(args.grading)
    for name, v in (("R", args.R), ("Rm", args.Rm), ("P", args.P), ("d_p", args.d_p)):
        if not (v == v and v > 0):
            raise CavityInputError(f"--{name.replace('_', '-')} = {v!r} is out of range: accepted > 0")
    rep, sol = leakoff_report(args.R, args.Rm, args.P, args.d_p, law=args.law, re_density=args.re_density,
                              cells=args.cells, grading=args.grading, alpha_g=args.alpha_g, mu=args.mu,
                              P0=args.P0, rho_g0=args.rho_g0)
    err = rep["resolved_vs_exact_rel_error"]
    if abs(err) > MESH_WARNING:
        print(f"cavitypde leakoff: warning: the resolved leak-off differs from the exact solution by {100 * err:+.2g}% "
              f"({sol.cells} cells, grading {args.grading}): refine --cells"
              + ("" if args.grading == "cos" else " or use --grading cos"), file=sys.stderr)
    if args.out:
        from cavitypde.io.output import atomic_dir, write_json
        from cavitypde.io.vtk_porous import write_ring_vtu

        with atomic_dir(args.out) as tmp:
            if args.transient is not None:
                rep["transient"] = _transient_series(args, sol, tmp)
            write_json(tmp / "leakoff.json", rep)
            write_ring_vtu(tmp / "ring.vtu", sol)
    if args.json:
        from cavitypde.io.output import _jsonable

        print(json.dumps(_jsonable(rep), indent=2))
    else:
        _print_table(rep)
        if args.out:
            print(f"wrote {args.out}/leakoff.json and {args.out}/ring.vtu")
    return 0


def _transient_series(args, sol, folder):
    """Fixed-boundary transient run written as a ParaView time series; returns a small summary."""
    import numpy as np

    from cavitypde.io.vtk_porous import write_ring_series
    from cavitypde.porous import radial

    if not (args.transient == args.transient and 0 < args.transient <= 100):
        raise CavityInputError(f"--transient = {args.transient!r} is out of range: accepted 0 < TAU <= 100")
    med = sol.medium
    tau = radial.relaxation_time_estimate(args.R, args.Rm, args.P, med)
    t_end = args.transient * tau
    t_out = np.geomspace(1e-3 * t_end, t_end, 20)
    run = radial.solve_transient(args.R, args.Rm, args.P, med, args.law, t_end=t_end, cells=min(args.cells, 100),
                                 grading=args.grading, dt_max=t_end / 100, growth=1.2, t_out=t_out)
    pvd = write_ring_series(folder, run.snapshots)
    return {"relaxation_time_estimate_s": tau, "t_end_s": t_end, "steps": int(run.t.size - 1),
            "final_u_l_m_s": float(run.u_l[-1]), "final_over_steady": float(run.u_l[-1] / sol.u_l),
            "series": pvd.name}


def run(name, args):
    if name == "leakoff":
        return _run_leakoff(args)
    if name == "leakoff-map":
        from cavitypde.porous.leakmap import run_map_command

        return run_map_command(args)
    if name == "leakoff-audit":
        from cavitypde.porous.leakmap import run_audit_command

        return run_audit_command(args)
    if name == "show":
        from cavitypde.plot.show import load, render

        out = Path(args.out)
        if out.suffix.lower() != ".png":
            raise CavityInputError(f"--out {args.out!r}: accepted a .png path")
        loaded = load(args.file, args.field, index=args.index)  # validate before creating anything
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.tmp.png")
        try:
            render(args.file, args.field, tmp, index=args.index, log=args.log, loaded=loaded)
            tmp.replace(out)
        finally:
            if tmp.exists():
                tmp.unlink()
        print(f"wrote {out}")
        return 0
    raise CavityInputError(f"unknown command {name!r}")
