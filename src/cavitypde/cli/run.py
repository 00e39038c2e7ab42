"""``cavitypde run CASE``: integrate a closed model and write timeseries.csv and summary.json."""

from __future__ import annotations

import sys
from pathlib import Path

from cavitypde import __version__
from cavitypde.cli.common import add_set_arg, case_with_overrides
from cavitypde.io.output import atomic_dir, write_csv, write_json
from cavitypde.model import MODEL_NAMES, solve

COMMANDS = (("run", "integrate the closed model for a case; writes DIR/timeseries.csv and DIR/summary.json"),)


def add_args(name, p):
    p.add_argument("case", help="case id (S1-S7, N1-N25) or path to a TOML file")
    p.add_argument("--model", default="symmetric", help=f"closed model: {' | '.join(MODEL_NAMES)} (default symmetric)")
    add_set_arg(p)
    p.add_argument("--t-end", type=float, default=None, metavar="TSTAR", help="end time in units of t_c (default: the case's t_end_star)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/run-CASE-MODEL)")
    p.add_argument("--plot", action="store_true", help="also write PNG figures (R* and |P*-1| vs t*, log-log)")


def summary(case, res) -> dict:
    """The summary.json content of a run."""
    p = res.params
    return {
        "cavitypde_version": __version__,
        "case": case.id,
        "model": res.model,
        "parameters": p.to_dict(),
        "derived": p.derived(),
        "solver": {"status": res.status, "success": res.success, "message": res.message, "nfev": res.nfev},
        "events": {k: list(v) for k, v in res.t_events.items()},
        "critical_time": {"t_cr_star_measured": res.t_cr_star_measured, "t_cr_star_estimate": p.t_cr_star,
                          "threshold_abs_P_star_minus_1": 0.01},
        "final": {"t_star": float(res.t_star[-1]), "R_star": float(res.R_star[-1]), "P_star": float(res.P_star[-1])},
        "peak_P_star": float(res.P_star.max()),
    }


def write_run(case, res, out: Path, plot: bool) -> None:
    """Write a run's files into folder ``out`` (which must exist)."""
    write_csv(out / "timeseries.csv", res.columns())
    write_json(out / "summary.json", summary(case, res))
    for name, table in res.extra.get("csv", {}).items():
        write_csv(out / name, table)
    if plot:
        from cavitypde.plot.figures import overpressure_figure, radius_figure

        lab = f"{case.id} ({res.model})"
        ylabel = r"$R_{eff}^* = R_{eff}/D_b$" if res.params.D_b is not None else r"$R^* = R/R_m^0$"
        radius_figure([res], [lab], out / "radius.png", ylabel=ylabel)
        overpressure_figure([res], [lab], out / "overpressure.png")
        if res.model == "asymmetric":
            from cavitypde.plot.asymmetric import outline_figure

            outline_figure(res, out / "outline.png", title=rf"{case.id}: cavity outline $R(\theta)/D_b$")


def run(name, args):
    more = {"t_end_star": args.t_end}
    case = case_with_overrides(args.case, args.sets, **more)
    res = solve(case.params, model=args.model)
    out = Path(args.out or f"out/run-{case.id}-{args.model}")
    with atomic_dir(out) as tmp:
        write_run(case, res, tmp, args.plot)
    if not res.success:
        print(f"cavitypde run: solver failure: {res.message} (what was computed is in {out})", file=sys.stderr)
        return 3
    if res.status == 1:  # stopped by a terminal physical event (e.g. collapse back to R0)
        print(f"cavitypde run: stopped early: {res.message}", file=sys.stderr)
    print(f"{case.id} {res.model}: R*(t*={res.t_star[-1]:.3g}) = {res.R_star[-1]:.5g}, peak P* = {res.P_star.max():.4g}, "
          f"t_cr* measured {res.t_cr_star_measured:.4g} (estimate {case.params.t_cr_star:.4g}) -> {out}")
    return 0
