"""Porous-flow commands: ``leakoff``, ``leakoff-map``, ``leakoff-audit`` and ``show``.

``cavitypde leakoff --R M --Rm M --P PA --d-p M [--law L] [--cells N] [--json] [--out DIR]``
    one resolved steady ring solve (FiPy) against eqs 3.13, 3.14 and 3.17.
``cavitypde leakoff-map [--out DIR]``
    the approximation map u(3.14)/u(resolved) and u(Darcy)/u(resolved) over the paper's range.
``cavitypde leakoff-audit CASE``
    the model's leak-off error along an ODE trajectory.
``cavitypde leakoff2d (CASE --time TSTAR | --circle RADIUS,DEPTH | --outline FILE --depth M) ...``
    the resolved 2-D gas field in a bed with walls and a free surface (FiPy on a gmsh mesh), leak-off
    along the outline against the per-direction law (eq. 3.17) and eq. 3.14 on the equivalent circle.
``cavitypde show FILE --field P --out PNG``
    off-screen render of one of our VTK files.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from cavitypde.checks import is_real
from cavitypde.constants import PAPER
from cavitypde.errors import CavityInputError

COMMANDS = (
    ("leakoff", "resolved steady gas leak-off through the ring (FiPy) against eqs 3.13, 3.14, 3.17"),
    ("leakoff-map", "map of u(3.14)/u(resolved) and u(Darcy)/u(resolved) over P/P0, R_m/R, d_p"),
    ("leakoff-audit", "leak-off error of the closed model along a case's trajectory (resolved steady)"),
    ("show", "render a VTK file (.vtu, .pvd) off-screen to PNG with pyvista"),
    ("leakoff2d", "resolved 2-D gas leak-off from a buried cavity in a bed with walls and a free surface (FiPy, gmsh)"),
)


def _medium_args(p):
    p.add_argument("--alpha-g", type=float, default=PAPER.alpha_g, help=f"gas volume fraction [-] (default {PAPER.alpha_g:g})")
    p.add_argument("--mu", type=float, default=PAPER.mu_g, help=f"gas viscosity [Pa s] (default {PAPER.mu_g:g})")
    p.add_argument("--P0", type=float, default=PAPER.P0, help=f"ambient pressure [Pa] (default {PAPER.P0:g})")
    p.add_argument("--rho-g0", type=float, default=PAPER.rho_g0, help=f"ambient gas density [kg/m3] (default {PAPER.rho_g0:g})")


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
                       help="(needs --out) also run the transient filling of the ring from P0 (cavity face held at P) "
                            "for TAU relaxation times alpha_g mu (R_m-R)^2/(K P), written as series.pvd + .vtu")
        p.add_argument("--json", action="store_true", help="print JSON instead of a table")
        from cavitypde.cli.common import add_out_args

        add_out_args(p, help="write leakoff.json and ring.vtu into DIR")
    elif name == "leakoff-map":
        from cavitypde.porous.leakmap import DEFAULT_GRID

        from cavitypde.cli.common import add_out_args

        add_out_args(p, default="out/leakoff-map")
        p.add_argument("--n-P", type=int, default=DEFAULT_GRID["n_P"], help=f"P/P0 points in [1.01, 20] (default {DEFAULT_GRID['n_P']})")
        p.add_argument("--n-ratio", type=int, default=DEFAULT_GRID["n_ratio"], help=f"R_m/R points in [1.05, 50] (default {DEFAULT_GRID['n_ratio']})")
        p.add_argument("--n-dp", type=int, default=DEFAULT_GRID["n_dp"], help=f"d_p points in [50 um, 1 mm] (default {DEFAULT_GRID['n_dp']})")
        p.add_argument("--Rm", type=float, default=DEFAULT_GRID["R_m"], help=f"outer radius [m] held fixed (default {DEFAULT_GRID['R_m']})")
        p.add_argument("--method", default="fipy", help="resolved solution: fipy (default, with the exact one beside it) | exact")
        p.add_argument("--cells", type=int, default=DEFAULT_GRID["cells"], help=f"FiPy cells (default {DEFAULT_GRID['cells']})")
        p.add_argument("--workers", type=int, default=None, help="processes (default: the CPU count)")
        p.add_argument("--no-progress", action="store_true", help="no progress report on stderr")
    elif name == "leakoff-audit":
        from cavitypde.cli.common import add_out_args, add_set_arg

        p.add_argument("case", help="case id (S1-S7) or TOML path")
        add_set_arg(p)
        p.add_argument("--method", default="exact", help="resolved solution at each output time: exact (default) | fipy")
        p.add_argument("--cells", type=int, default=100, help="FiPy cells with --method fipy (default 100)")
        p.add_argument("--every", type=int, default=1, help="use every k-th output time, 1 <= k < n_out (default 1)")
        add_out_args(p, help="output folder (default out/leakoff-audit-CASE)")
        p.add_argument("--json", action="store_true", help="print the summary as JSON")
    elif name == "show":
        p.add_argument("file", help=".vtu, .vtk, .vtp or .pvd file")
        p.add_argument("--field", default=None,
                       help="cell or point array to colour by (default: the pressure, P_Pa or P)")
        p.add_argument("--out", default=None, metavar="PNG", help="PNG to write (required unless --info)")
        p.add_argument("--overwrite", action="store_true", help="replace an existing PNG")
        p.add_argument("--info", action="store_true",
                       help="print one line per field (name, unit, where, min, max) and write nothing")
        p.add_argument("--index", type=int, default=None, help="dataset of a .pvd (default: last)")
        p.add_argument("--log", action="store_true", help="logarithmic colour scale")
    elif name == "leakoff2d":
        _leakoff2d_args(p)


#: |u_resolved/u_exact - 1| above which ``leakoff`` warns on stderr that the mesh is too coarse
MESH_WARNING = 1e-2


def leakoff_report(*a, **kw):
    """See :func:`cavitypde.porous.report.leakoff_report` (the physics lives in the porous layer)."""
    from cavitypde.porous.report import leakoff_report as _report

    return _report(*a, **kw)


def _print_table(rep):
    rows = [(k, v) for k, v in rep.items() if k != "inputs"]
    inp = rep["inputs"]
    print(f"ring R = {inp['R_cavity_m']:g} m, R_m = {inp['R_outer_m']:g} m, P = {inp['P_cavity_Pa']:g} Pa, d_p = {inp['d_p_m']:g} m, "
          f"law {inp['law']}, Re* density in 3.14/3.17: {inp['re_density']}")
    for k, v in rows:
        print(f"  {k:30s} {v:.10g}" if isinstance(v, float) else f"  {k:30s} {'n/a (P = P0)' if v is None else v}")


def _grading(text):
    if text in ("log", "cos"):
        return text
    try:
        return float(text)
    except ValueError:
        raise CavityInputError(f"--grading = {text!r}: accepted a ratio in [0.5, 2], 'log' or 'cos'") from None


#: most processes ``leakoff-map --workers`` may start
MAX_WORKERS = 64

#: smallest accepted value of each dimensional input (below it the resolved solvers divide by zero, the
#: Forchheimer term overflows or the FiPy matrix is exactly singular; found by the input audit)
MIN_LENGTH = 1e-9     # m: --R, --Rm, --d-p, --circle, --depth, --width, --height
MIN_PRESSURE = 1e-3   # Pa: --P, --P0
MIN_DENSITY = 1e-9    # kg/m3: --rho-g0
MIN_VISCOSITY = 1e-9  # Pa s: --mu
MIN_ALPHA_G = 1e-6    # -: --alpha-g


def _positive(flag, v, hi=None, unit="", lo=None):
    ok = is_real(v) and v > 0 and (lo is None or v >= lo)
    if not (ok and (hi is None or v <= hi)):
        left = f"{lo:g} <= " if lo is not None else "0 < "
        rng = f"{left}{flag} <= {hi:g}" if hi is not None else (f"{flag} >= {lo:g}" if lo is not None else f"{flag} > 0")
        raise CavityInputError(f"{flag} = {v!r} is out of range: accepted {rng}{' [' + unit + ']' if unit else ''}")


def _check_medium_args(args):
    from cavitypde.porous.exact import MAX_D_P, MAX_PRESSURE

    _positive("--d-p", args.d_p, MAX_D_P, "m", lo=MIN_LENGTH)
    _positive("--mu", args.mu, 1.0, "Pa s", lo=MIN_VISCOSITY)
    _positive("--P0", args.P0, MAX_PRESSURE, "Pa", lo=MIN_PRESSURE)
    _positive("--rho-g0", args.rho_g0, 1e4, "kg/m3", lo=MIN_DENSITY)
    if not (isinstance(args.alpha_g, float) and MIN_ALPHA_G <= args.alpha_g < 1):
        raise CavityInputError(f"--alpha-g = {args.alpha_g!r} is out of range: accepted {MIN_ALPHA_G:g} <= --alpha-g < 1")


def _run_leakoff(args):
    from cavitypde.porous.exact import MAX_LENGTH, MAX_PRESSURE
    from cavitypde.porous.radial import MAX_CELLS

    args.grading = _grading(args.grading)
    _positive("--R", args.R, MAX_LENGTH, "m", lo=MIN_LENGTH)
    _positive("--Rm", args.Rm, MAX_LENGTH, "m", lo=MIN_LENGTH)
    if not args.Rm > args.R:
        raise CavityInputError(f"--Rm = {args.Rm!r} is out of range: accepted --Rm > --R = {args.R!r} [m]")
    _positive("--P", args.P, MAX_PRESSURE, "Pa", lo=MIN_PRESSURE)
    _check_medium_args(args)
    if not 2 <= args.cells <= MAX_CELLS:
        raise CavityInputError(f"--cells = {args.cells} is out of range: accepted 2..{MAX_CELLS}")
    if args.out is not None:  # '' included: refused by check_out, never silently ignored
        from cavitypde.io.output import check_out

        check_out(args.out, args.overwrite)
    if args.transient is not None:
        if args.out is None:
            raise CavityInputError("--transient needs --out DIR (the series is written there)")
        if not (args.transient == args.transient and 0 < args.transient <= 100):
            raise CavityInputError(f"--transient = {args.transient!r} is out of range: accepted 0 < TAU <= 100")
    from cavitypde.porous.problem import default_solver

    rep, sol = leakoff_report(args.R, args.Rm, args.P, args.d_p, law=args.law, re_density=args.re_density,
                              cells=args.cells, grading=args.grading, alpha_g=args.alpha_g, mu=args.mu,
                              P0=args.P0, rho_g0=args.rho_g0, solver=default_solver())
    sol.raise_for_status("leakoff")
    err = rep["resolved_vs_exact_rel_error"]
    if err is not None and abs(err) > MESH_WARNING:
        print(f"cavitypde leakoff: warning: the resolved leak-off differs from the exact solution by {100 * err:+.2g}% "
              f"({sol.cells} cells, grading {args.grading}): refine --cells"
              + ("" if args.grading == "cos" else " or use --grading cos"), file=sys.stderr)
    if args.out is not None:
        from cavitypde.io.output import atomic_dir, write_json
        from cavitypde.io.vtk_porous import write_ring_vtu

        with atomic_dir(args.out, args.overwrite) as tmp:
            if args.transient is not None:
                rep["transient"] = _transient_series(args, sol, tmp)
            write_json(tmp / "leakoff.json", rep)
            write_ring_vtu(tmp / "ring.vtu", sol)
    if args.json:
        from cavitypde.io.output import _jsonable

        print(json.dumps(_jsonable(rep), indent=2))
    else:
        _print_table(rep)
        if args.out is not None:
            print(f"wrote {args.out}/leakoff.json and {args.out}/ring.vtu")
    return 0


def _transient_series(args, sol, folder):
    """Fixed-boundary transient run written as a ParaView time series; returns a small summary."""
    import numpy as np

    from cavitypde.io.vtk_porous import write_ring_series
    from cavitypde.porous import radial

    from cavitypde.progress import Progress
    from cavitypde.porous.problem import default_solver

    med = sol.medium
    tau = radial.relaxation_time_estimate(args.R, args.Rm, args.P, med)
    t_end = args.transient * tau
    t_out = np.geomspace(1e-3 * t_end, t_end, 20)
    with Progress(t_end, "leakoff --transient", "s") as bar:
        run = radial.solve_transient(args.R, args.Rm, args.P, med, args.law, t_end=t_end, cells=min(args.cells, 100),
                                     grading=args.grading, dt_max=t_end / 100, growth=1.2, t_out=t_out,
                                     solver=default_solver(), progress=bar)
    run.raise_for_status("leakoff --transient")
    pvd = write_ring_series(folder, run.snapshots)
    return {"relaxation_time_estimate_s": tau, "t_end_s": t_end, "steps": int(run.t.size - 1),
            "final_u_l_m_s": float(run.u_l[-1]), "final_over_steady": float(run.u_l[-1] / sol.u_l),
            "series": pvd.name}


def run(name, args):
    if name == "leakoff":
        return _run_leakoff(args)
    if name == "leakoff-map":
        return run_map_command(args)
    if name == "leakoff-audit":
        return run_audit_command(args)
    if name == "leakoff2d":
        return run_leakoff2d(args)
    if name == "show":
        from cavitypde.plot.show import default_field, info, load, render

        if args.info:
            print("\n".join(info(args.file, index=args.index)))
            return 0
        if args.out is None:
            raise CavityInputError("--out is missing: accepted a .png path (or --info to list the fields)")
        from cavitypde.io.output import check_out_file

        out = check_out_file(args.out, args.overwrite, suffix=".png")
        field = args.field or default_field(args.file, index=args.index)
        loaded = load(args.file, field, index=args.index)  # validate before creating anything
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CavityInputError(f"--out {args.out!r}: cannot create its folder: {exc.strerror or exc}") from None
        tmp = out.with_name(f".{out.name}.tmp.png")
        try:
            render(args.file, field, tmp, index=args.index, log=args.log, loaded=loaded)
            tmp.replace(out)
        finally:
            if tmp.exists():
                tmp.unlink()
        print(f"wrote {out}")
        return 0
    raise CavityInputError(f"unknown command {name!r}")


# ----------------------------------------------------------------------------- leakoff-map, leakoff-audit
def run_map_command(args) -> int:
    import numpy as np

    from cavitypde.io.output import atomic_dir, check_out, write_csv, write_json
    from cavitypde.plot.leakmap import map_figures
    from cavitypde.porous.leakmap import RANGE, compute_map, map_grid, region_statement
    from cavitypde.progress import Progress

    map_grid(args.n_P, args.n_ratio, args.n_dp)  # validates the counts before anything else
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:  # 1e8 was a fork bomb
        raise CavityInputError(f"--workers = {args.workers} is out of range: accepted 1..{MAX_WORKERS}")
    from cavitypde.porous.exact import MAX_LENGTH

    _positive("--Rm", args.Rm, MAX_LENGTH, "m", lo=MIN_LENGTH)  # 1e-300: NaN in the exact flux, exit 3
    out = check_out(args.out, args.overwrite)  # and the folder, before any computation
    t0 = time.time()
    n = args.n_P * args.n_ratio * args.n_dp
    with Progress(n, "leakoff-map", "point", enabled=not args.no_progress) as bar:
        cols = compute_map(args.n_P, args.n_ratio, args.n_dp, R_m=args.Rm, method=args.method, cells=args.cells,
                           workers=args.workers, progress=bar)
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
    with atomic_dir(out, args.overwrite) as tmp:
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


def run_audit_command(args) -> int:
    from cavitypde.cli.common import case_with_overrides
    from cavitypde.io.output import _jsonable, atomic_dir, check_out, write_csv, write_json
    from cavitypde.porous.leakmap import audit, audit_summary
    from cavitypde.progress import Progress

    case = case_with_overrides(args.case, args.sets)
    if case.params.R_m0 is None:
        raise CavityInputError(f"case {case.id!r} is not symmetric: the audit needs R_m0")
    n_out = int(case.params.n_out)
    if not 1 <= args.every < max(n_out, 2):
        raise CavityInputError(f"--every = {args.every} is out of range: accepted 1 <= --every < n_out = {n_out}")
    if args.method not in ("exact", "fipy"):
        raise CavityInputError(f"--method = {args.method!r} is unknown: accepted exact | fipy")
    if not 2 <= args.cells <= 1_000_000:
        raise CavityInputError(f"--cells = {args.cells} is out of range: accepted 2..1000000")
    out = check_out(args.out if args.out is not None else f"out/leakoff-audit-{case.id}", args.overwrite)
    total = 2 * len(range(0, n_out, args.every)) if args.method == "fipy" else 1
    with Progress(total, f"leakoff-audit {case.id}", "solve") as bar:
        cols = audit(case.params, method=args.method, cells=args.cells, every=args.every,
                     progress=bar if args.method == "fipy" else None)
        bar.update(total)
    summ = {"case": case.id, "leak": case.params.leak, "re_density": case.params.re_density,
            "method": args.method, "points": int(cols["t_star"].size), **audit_summary(cols, case.params)}
    with atomic_dir(out, args.overwrite) as tmp:
        write_csv(tmp / "audit.csv", cols)
        write_json(tmp / "summary.json", summ)
    if args.json:
        print(json.dumps(_jsonable(summ), indent=2))
    else:
        for key, lab in (("ambient", "vs resolved ergun-ambient"), ("local", "vs resolved ergun-local")):
            s = summ[key]
            print(f"{case.id} u(model)/u(resolved) {lab}: range [{s['min_ratio']:.4g}, {s['max_ratio']:.4g}], "
                  f"leak-weighted mean {s['leak_weighted_mean_ratio']:.4g}, leaked-mass ratio {s['leaked_mass_ratio']:.4g}")
        print(f"max Re* {summ['max_Re_star_ambient']:.3g}; wrote {out}/audit.csv and summary.json")
    return 0


# ----------------------------------------------------------------------------- leakoff2d
def _leakoff2d_args(p):
    from cavitypde.cli.common import add_out_args, add_set_arg

    p.add_argument("case", nargs="?", default=None, help="buried case id (N1-N25) or TOML path; with --time")
    p.add_argument("--time", type=float, default=None, metavar="TSTAR", help="t* of the per-direction model's state")
    add_set_arg(p)
    p.add_argument("--circle", default=None, metavar="RADIUS,DEPTH", help="circular cavity: radius and centre depth [m]")
    p.add_argument("--outline", default=None, metavar="FILE", help="CSV outline relative to the centre: x,y or theta,R [m]")
    p.add_argument("--depth", type=float, default=None, help="with --outline: centre depth below the free surface [m]")
    p.add_argument("--P", type=float, default=None, help="cavity pressure [Pa] (raw form)")
    p.add_argument("--d-p", type=float, default=None, help="particle diameter [m] (raw form)")
    _medium_args(p)
    p.add_argument("--width", type=float, default=None, help="bed width [m] (default 40 depths, >= 4 cavity sizes)")
    p.add_argument("--height", type=float, default=None, help="bed height [m] (default 20 depths, >= 4 cavity sizes)")
    p.add_argument("--law", default="ergun-local", help="darcy | ergun-local (physical, default) | ergun-ambient")
    p.add_argument("--re-density", default="ambient", help="density in Re* of eqs 3.14/3.17 (raw form): ambient | local")
    p.add_argument("--resolution", type=int, default=64, help="segments along the cavity outline (default 64)")
    p.add_argument("--directions", type=int, default=32, help="directions of the table in the raw form (default 32)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_out_args(p, help="write leakoff2d.json, per_direction.csv, VTK and figures into DIR")


def _leakoff2d_geometry(args):
    from cavitypde.porous import bed2d, meshes
    from cavitypde.porous.leakoff2d import read_outline

    if (args.circle is None) == (args.outline is None):
        raise CavityInputError("leakoff2d: accepted CASE --time TSTAR, or exactly one of --circle RADIUS,DEPTH | --outline FILE")
    if args.circle is not None:
        try:
            radius, depth = (float(v) for v in args.circle.split(","))
        except ValueError:
            raise CavityInputError(f"--circle = {args.circle!r}: accepted RADIUS,DEPTH in metres") from None
        _positive("--circle radius", radius, 1e4, "m", lo=MIN_LENGTH)
        _positive("--circle depth", depth, 1e4, "m", lo=MIN_LENGTH)
        for flag, v in (("--width", args.width), ("--height", args.height)):
            if v is not None:
                _positive(flag, v, 1e5, "m", lo=MIN_LENGTH)
        return bed2d.circle_geometry(radius, depth, args.width, args.height)
    if args.depth is None:
        raise CavityInputError("--outline needs --depth M (centre depth below the free surface)")
    _positive("--depth", args.depth, 1e4, "m", lo=MIN_LENGTH)
    pts = read_outline(args.outline)
    ext = float(np.max(np.hypot(pts[:, 0], pts[:, 1])))
    W0, H0 = bed2d.default_bed(args.depth, ext)
    W, H = args.width or W0, args.height or H0
    _positive("--width", W, 1e5, "m", lo=MIN_LENGTH)
    _positive("--height", H, 1e5, "m", lo=MIN_LENGTH)
    return meshes.outline_geometry(pts, args.depth, W, H)


def run_leakoff2d(args) -> int:
    from cavitypde.porous import leakoff2d
    from cavitypde.porous.problem import LAWS, default_solver

    if args.law not in LAWS:
        raise CavityInputError(f"--law = {args.law!r} is unknown: accepted {' | '.join(LAWS)}")
    if not 8 <= args.resolution <= 4096:
        raise CavityInputError(f"--resolution = {args.resolution} is out of range: accepted 8..4096")
    if args.out is not None:  # before any computation ('' is refused, not ignored)
        from cavitypde.io.output import check_out

        check_out(args.out, args.overwrite)
    if args.case is not None:
        from cavitypde.cli.common import case_with_overrides

        if args.time is None:
            raise CavityInputError("leakoff2d CASE needs --time TSTAR")
        if args.circle or args.outline:
            raise CavityInputError("leakoff2d: CASE and --circle/--outline exclude each other")
        case = case_with_overrides(args.case, args.sets)
        sol, rep = leakoff2d.from_case(case.params, args.time, args.law, resolution=args.resolution,
                                       width=args.width, height=args.height, solver=default_solver())
        rep["case"] = case.id
    else:
        if (args.circle is None) == (args.outline is None):
            raise CavityInputError("leakoff2d: accepted CASE --time TSTAR, or exactly one of --circle RADIUS,DEPTH | "
                                   "--outline FILE")
        if args.P is None or args.d_p is None:
            raise CavityInputError("leakoff2d --circle/--outline needs --P PA and --d-p M")
        from cavitypde.porous.exact import MAX_PRESSURE, Medium

        _positive("--P", args.P, MAX_PRESSURE, "Pa", lo=MIN_PRESSURE)
        _check_medium_args(args)
        if not 4 <= args.directions <= 4096:
            raise CavityInputError(f"--directions = {args.directions} is out of range: accepted 4..4096")
        geom = _leakoff2d_geometry(args)
        med = Medium(d_p=args.d_p, alpha_g=args.alpha_g, mu=args.mu, P0=args.P0, rho_g0=args.rho_g0)
        sol, rep = leakoff2d.raw(geom, args.P, med, args.law, resolution=args.resolution, n_dir=args.directions,
                                 re_density=args.re_density, solver=default_solver())
    sol.raise_for_status("leakoff2d")
    if args.out is not None:
        from cavitypde.io.output import atomic_dir, write_csv, write_json
        from cavitypde.io.vtk_porous import write_bed_vtu
        from cavitypde.plot.bed2d import leakoff_figure, render_field

        with atomic_dir(args.out, args.overwrite) as tmp:
            write_json(tmp / "leakoff2d.json", rep)
            write_csv(tmp / "per_direction.csv", rep["table"])
            f, line = write_bed_vtu(tmp, sol)
            render_field(f, line, tmp / "P.png", "P_Pa")
            render_field(f, line, tmp / "speed.png", "speed_m_s")
            tab = rep["table"]
            curves = {f"2-D resolved ({sol.law})": tab["u_leak_2d_m_s"], "eq. 3.17 per direction": tab["u_leak_eq317_m_s"],
                      "eq. 3.14 equivalent circle": tab["u_leak_eq314_equiv_m_s"]}
            if "u_leak_model_m_s" in tab:
                curves["per-direction model"] = tab["u_leak_model_m_s"]
            leakoff_figure(tab["theta_rad"], curves, tmp / "u_leak_theta.png",
                           title=f"P = {sol.P_c:.4g} Pa, {sol.n_cells} cells")
    if args.json:
        from cavitypde.io.output import _jsonable

        print(json.dumps(_jsonable(rep), indent=2))
    else:
        print(f"2-D bed {rep['width_m']:g} x {rep['height_m']:g} m, cavity centre at depth {rep['depth_m']:g} m, "
              f"P = {rep['P_cavity_Pa']:g} Pa, law {rep['law']}, {rep['n_cells']} cells, {rep['sweeps']} sweeps")
        for k in ("mdot_cavity_kg_m_s", "mdot_surface_kg_m_s", "mdot_eq317_kg_m_s", "mdot_eq314_equiv_kg_m_s",
                  "ratio_mdot_eq317_to_2d", "ratio_mdot_eq314_equiv_to_2d", "K_m2", "final_residual"):
            v = rep[k]
            print(f"  {k:30s} {v:.6g}" if isinstance(v, float) else f"  {k:30s} {v}")
        tab = rep["table"]
        print("  theta[deg]  u_2d[m/s]    u_317/u_2d  u_314eq/u_2d")
        for i in range(tab["theta_rad"].size):
            print(f"  {np.degrees(tab['theta_rad'][i]):9.1f}  {tab['u_leak_2d_m_s'][i]:.5g}  "
                  f"{tab['ratio_eq317_to_2d'][i]:10.4g}  {tab['ratio_eq314_equiv_to_2d'][i]:10.4g}")
        if args.out is not None:
            print(f"wrote {args.out}/leakoff2d.json, per_direction.csv, bed.vtu, bed_outline.vtu, *.png")
    return 0
