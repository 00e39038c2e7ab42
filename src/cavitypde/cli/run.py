"""``cavitypde run CASE``: integrate a closed model and write timeseries.csv and summary.json.

The model follows the case's geometry (buried -> per-direction ``asymmetric``, symmetric -> ``symmetric``)
unless ``--model`` says otherwise; the leak-off law ``--set leak=resolved|transient`` couples the porous
solvers (:func:`cavitypde.drivers.solve_case`).  ``--list-keys`` prints every ``--set`` key.
``--model pic`` runs the particle solver instead (:func:`cavitypde.picrun.run_pic_case`: VTK frames,
checkpoints, ``--resume DIR``; options ``--preset``, ``--cells``, ``--gravity``, ``--checkpoint-every``).
The files and their columns are described in ``docs/outputs.md``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from cavitypde import __version__
from cavitypde.cli.common import add_out_args, add_set_arg, case_with_overrides, out_dir
from cavitypde.drivers import MODEL_NAMES, model_for, solve_case
from cavitypde.errors import CavityInputError
from cavitypde.params import CRITICAL_OVERPRESSURE
from cavitypde.io.output import atomic_dir, finite_or_none as _f, write_csv, write_json

COMMANDS = (("run", "integrate the closed model for a case (or run the particle solver: --model pic); writes "
                    "DIR/timeseries.csv and DIR/summary.json"),)


def add_args(name, p):
    p.add_argument("case", nargs="?", default=None, help="case id (S1-S7, N1-N25) or path to a TOML file")
    p.add_argument("--model", default=None,
                   help=f"closed model: {' | '.join(MODEL_NAMES)} (default: from the case geometry, "
                        "symmetric -> symmetric, buried -> asymmetric), or pic: the particle solver (CMP-PIC)")
    add_set_arg(p)
    p.add_argument("--t-end", type=float, default=None, metavar="TSTAR", help="end time in units of t_c (default: the case's t_end_star)")
    add_out_args(p, help="output folder (default out/run-CASE-MODEL)")
    p.add_argument("--plot", action="store_true", help="also write PNG figures: run.png (R [mm] vs t [ms] beside R*, |P*-1| vs t*), radius.png, overpressure.png")
    p.add_argument("--list-keys", action="store_true", help="print every --set key (meaning, unit, default, range) and exit")
    g = p.add_argument_group("particle solver (--model pic only)")
    g.add_argument("--preset", default=None, metavar="NAME",
                   help="default (domain and grid sized from the case) | paper (1.6 m x 1.6 m, 400 x 400 cells)")
    g.add_argument("--cells", type=int, default=None, metavar="N", help="cells across the domain (overrides the preset's)")
    g.add_argument("--gravity", action="store_true", default=None, help="gravity on the parcels (off by default)")
    g.add_argument("--checkpoint-every", type=int, default=None, metavar="K",
                   help="coupled steps between two checkpoints (default 2000; also on Ctrl-C/SIGTERM)")
    g.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the unfinished run in DIR (same other arguments, see DIR/RESUME.txt); "
                        "the files end byte-identical to an uninterrupted run's")




def final_state(res) -> dict | None:
    """The solver's end state (the last point of the result, which the solver places at its end time)."""
    if len(res.t) == 0:
        return None
    p = res.params
    r, rs = ("R_eff_m", "R_eff_star") if res.model == "asymmetric" else ("R_cavity_m", "R_star")
    return {"t_s": _f(res.t[-1]), "t_star": _f(res.t[-1] / p.t_c), r: _f(res.R[-1]),
            rs: _f(res.R[-1] / p.L), "Rdot_cavity_m_s": _f(res.Rdot[-1]), "P_cavity_Pa": _f(res.P[-1]),
            "P_star": _f(res.P[-1] / p.P0), "R_outer_m": _f(res.R_m[-1])}


def extrema(res) -> dict:
    """Peaks of P and R with their times: the solver's own (every accepted step) when it gives them."""
    ex = getattr(res, "extrema", None)
    if ex:
        out = {k: _f(v) for k, v in ex.items()}
        out["source"] = "solver (every accepted step)"
    elif len(res.t):
        iP, jP, iR = int(np.argmax(res.P)), int(np.argmin(res.P)), int(np.argmax(res.R))
        out = {"P_max_Pa": _f(res.P[iP]), "t_P_max_s": _f(res.t[iP]), "P_min_Pa": _f(res.P[jP]),
               "t_P_min_s": _f(res.t[jP]), "R_max_m": _f(res.R[iR]), "t_R_max_s": _f(res.t[iR]),
               "source": "output samples (this solver reports no extrema)"}
    else:
        return {"source": "none: the solver produced no output point"}
    p = res.params
    for k, scale in (("P_max", p.P0), ("P_min", p.P0)):
        v = out.get(f"{k}_Pa")
        out[f"{k}_star"] = None if v is None else v / scale
    v = out.get("R_max_m")
    out["R_max_star"] = None if v is None else v / p.L
    return out


def summary(case, res) -> dict:
    """The summary.json content of a run (see docs/outputs.md)."""
    p = res.params
    ex = extrema(res)
    return {
        "cavitypde_version": __version__,
        "case": case.id,
        "geometry": case.geometry,
        "model": res.model,
        "parameters": p.to_dict(),
        "derived": p.derived(),
        "solver": {"status": res.status, "success": res.success, "message": res.message, "nfev": res.nfev,
                   "n_output_points": int(len(res.t))},
        "events": {k: [float(x) for x in np.asarray(v).ravel()] for k, v in res.t_events.items()},
        "critical_time": {"t_cr_star_measured": _f(res.t_cr_star_measured), "t_cr_star_estimate": p.t_cr_star,
                          "threshold_abs_P_star_minus_1": CRITICAL_OVERPRESSURE},
        "final": final_state(res),
        "extrema": ex,
        "peak_P_star": ex.get("P_max_star"),
    }


def write_run(case, res, out: Path, plot: bool, overrides=None) -> None:
    """Write a run's files into folder ``out`` (which must exist); ``overrides`` are the ``--set`` items."""
    write_csv(out / "timeseries.csv", res.columns())
    write_json(out / "summary.json", summary(case, res))
    for name, table in res.extra.get("csv", {}).items():
        write_csv(out / name, table)
    snaps = res.extra.get("ring_snapshots")
    if snaps:  # leak = transient: the resolved gas field of the ring over time, for ParaView
        from cavitypde.io.vtk_porous import write_ring_series

        write_ring_series(out / "ring", snaps)
    if plot and len(res.t) >= 2:
        from cavitypde.plot.figures import overpressure_figure, radius_figure, run_figure

        run_figure(res, out / "run.png", label=f"{case.id} ({res.model})", overrides=overrides)
        lab = f"{case.id} ({res.model})"
        ylabel = r"$R_{eff}^* = R_{eff}/D_b$" if case.geometry == "buried" else r"$R^* = R/R_m^0$"
        radius_figure([res], [lab], out / "radius.png", ylabel=ylabel)
        overpressure_figure([res], [lab], out / "overpressure.png")
        if res.model == "asymmetric":
            from cavitypde.plot.asymmetric import outline_figure

            outline_figure(res, out / "outline.png", title=rf"{case.id}: cavity outline $R(\theta)/D_b$")


def print_keys(stream=None) -> None:
    """The ``--set`` keys table (generated from Params)."""
    from cavitypde.cases import parameter_table

    stream = stream or sys.stdout
    rows = parameter_table()
    w = max(len(r["key"]) for r in rows)
    print(f"{'key':<{w}}  {'unit':<12} {'default':<12} accepted / meaning", file=stream)
    for r in rows:
        meaning = r["meaning"].replace("``", "")
        print(f"{r['key']:<{w}}  {r['unit']:<12} {r['default']:<12} {r['accepted']}\n{'':<{w}}  {meaning}", file=stream)


#: Options of the particle solver only (argparse dest -> option).
PIC_OPTIONS = {"preset": "--preset", "cells": "--cells", "gravity": "--gravity",
               "checkpoint_every": "--checkpoint-every", "resume": "--resume"}


def run(name, args):
    if args.list_keys:
        print_keys()
        return 0
    if args.case is None:
        raise CavityInputError("the case is missing: accepted a case id (cavitypde cases) or a .toml path")
    if args.t_end is not None and not (math.isfinite(args.t_end) and args.t_end > 0):
        raise CavityInputError(f"--t-end = {args.t_end!r} is out of range: accepted > 0 (finite) [t_c]")
    if args.model == "pic":
        return run_pic(args)
    given = [opt for dest, opt in PIC_OPTIONS.items() if getattr(args, dest, None) is not None]
    if given:
        raise CavityInputError(f"{given[0]} applies to the particle solver only: accepted with --model pic")
    case = case_with_overrides(args.case, args.sets, t_end_star=args.t_end)
    model = model_for(case.params, args.model or case.default_model)
    out = out_dir(args, f"out/run-{case.id}-{model}")
    from cavitypde.progress import Progress

    p = case.params
    with Progress(p.t_end_star * p.t_c, f"{case.id} {model}", "s") as bar:
        res = solve_case(p, model, progress=bar)
    with atomic_dir(out, args.overwrite) as tmp:
        write_run(case, res, tmp, args.plot, overrides=args.sets)
    if not res.success:
        print(f"cavitypde run: solver failure: {res.message} (what was computed is in {out})", file=sys.stderr)
        return 3
    if res.status == 1:  # stopped by a terminal physical event (e.g. collapse back to R0)
        print(f"cavitypde run: stopped early: {res.message}", file=sys.stderr)
    s = summary(case, res)
    fin, peak = s["final"], s["peak_P_star"]
    if fin is None:
        print(f"{case.id} {res.model}: no output point ({res.message}) -> {out}")
        return 0
    R_end = fin.get("R_star", fin.get("R_eff_star"))
    print(f"{case.id} {res.model}: R*(t*={fin['t_star']:.3g}) = {R_end:.5g}, peak P* = "
          + (f"{peak:.4g}" if peak is not None else "n/a")
          + f", t_cr* measured {res.t_cr_star_measured:.4g} (estimate {p.t_cr_star:.4g}) -> {out}")
    return 0


# --------------------------------------------------------------------------- --model pic
def _resume_command(args, case_arg: str, out: Path) -> str:
    """The command that continues this run (for RESUME.txt): the same arguments, ``--resume DIR``."""
    import os
    import shlex

    words = ["cavitypde", "run", case_arg, "--model", "pic"]
    if args.preset is not None:
        words += ["--preset", args.preset]
    if args.cells is not None:
        words += ["--cells", str(args.cells)]
    if args.t_end is not None:
        words += ["--t-end", repr(float(args.t_end))]
    if args.gravity:
        words.append("--gravity")
    for item in args.sets:
        words += ["--set", item]
    if args.checkpoint_every is not None:
        words += ["--checkpoint-every", str(args.checkpoint_every)]
    if args.plot:
        words.append("--plot")
    words += ["--resume", os.path.abspath(out)]
    return " ".join(shlex.quote(w) for w in words)


def run_pic(args) -> int:
    """``cavitypde run CASE --model pic``: the particle solver into DIR with checkpoints and resume."""
    import os

    from cavitypde.cases import resolve_path
    from cavitypde.picrun import CHECKPOINT, DEFAULT_CHECKPOINT_EVERY, RESUME, check_pic_out, run_arguments, run_pic_case

    if args.resume is not None and args.out is not None:
        raise CavityInputError("--resume DIR continues the run in DIR: accepted without --out")
    if args.resume is not None and args.overwrite:
        raise CavityInputError("--resume DIR continues the run in DIR: accepted without --overwrite")
    every = DEFAULT_CHECKPOINT_EVERY if args.checkpoint_every is None else args.checkpoint_every
    if not 1 <= every <= 10**9:
        raise CavityInputError(f"--checkpoint-every = {every} is out of range: accepted an integer in [1, 1e9] "
                               "[coupled steps]")
    case = case_with_overrides(args.case, args.sets, t_end_star=args.t_end)
    out = Path(args.resume) if args.resume is not None else Path(args.out or f"out/run-{case.id}-pic")
    check_pic_out(out, arguments=None, overwrite=args.overwrite, resume=args.resume is not None)  # before computing
    from cavitypde.pic.cavity import setup_case

    setup = setup_case(case.params, preset=args.preset or "default", cells=args.cells, gravity=bool(args.gravity),
                       t_end_star=args.t_end)
    arguments = run_arguments(setup, case)
    state = check_pic_out(out, arguments=arguments, overwrite=args.overwrite, resume=args.resume is not None)
    if state == "complete":
        print(f"{case.id} pic: {out} is already complete: nothing to do")
        return 0
    try:
        path = resolve_path(args.case)
        case_arg = os.path.abspath(path) if os.path.exists(str(args.case)) else str(args.case)
    except CavityInputError:
        case_arg = str(args.case)
    plot = None
    if args.plot:
        def plot(folder, result):
            from cavitypde.plot.pic import run_figures

            run_figures(folder, result, case=case, label=case.id, origin=setup.centre)

    from cavitypde.progress import Progress

    try:
        with Progress(setup.t_end, f"{case.id} pic", "s") as bar:
            res = run_pic_case(setup, out, resume=args.resume is not None, overwrite=args.overwrite,
                               checkpoint_every=every, progress=bar, plot=plot, label=case.id, case=case,
                               arguments=arguments, resume_command=_resume_command(args, case_arg, out))
    except CavityInputError:
        raise
    except BaseException:
        if (out / CHECKPOINT).is_file() and (out / RESUME).is_file():
            print(f"cavitypde run: the run so far is in {out} ({RESUME} says how to continue)", file=sys.stderr)
        raise
    if not res.success:
        print(f"cavitypde run: solver failure: {res.message} (checkpoint and frames so far in {out}; "
              f"{RESUME} says how to continue)" if (out / RESUME).is_file() else
              f"cavitypde run: solver failure: {res.message} (what was computed is in {out})", file=sys.stderr)
        return 3
    fin = final_pic(res)
    peak = res.extrema.get("P_max_Pa", math.nan) / case.params.P0
    print(f"{case.id} pic: R*(t*={fin[0]:.3g}) = {fin[1]:.5g}, peak P* = {peak:.4g} ({res.n_steps} coupled steps) -> {out}")
    return 0


def final_pic(res) -> tuple[float, float]:
    """(t*, R*) of the last output of a pic result (NaN if none)."""
    if len(res.t) == 0:
        return math.nan, math.nan
    return float(res.t_star[-1]), float(res.R_star[-1])
