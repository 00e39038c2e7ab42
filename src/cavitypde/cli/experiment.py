"""``cavitypde compare EXP`` and ``cavitypde calibrate EXP``: the closed models against a measured R_eff(t).

``compare`` runs the experiment's model case (N1 for ``gao2018``) with the per-direction and/or the
equivalent-circle model and writes ``comparison.csv`` (one row per measured time), ``comparison.json``
(mean and max relative errors, all times and t >= 20 ms) and ``comparison.png`` (paper figure 2 style).
``calibrate`` fits Q_E (and optionally an onset shift t0) by least squares and writes
``calibration.json``, ``calibration.csv`` and ``calibration.png``.  See :mod:`cavitypde.model.calibrate`.
"""

from __future__ import annotations

import math

from pathlib import Path

import numpy as np

from cavitypde import __version__
from cavitypde.cases import load_experiment
from cavitypde.cli.common import add_out_args, add_set_arg, case_with_overrides
from cavitypde.errors import CavityInputError
from cavitypde.io.output import atomic_dir, check_out, read_csv, write_csv, write_json
from cavitypde.model import calibrate as cal
from cavitypde.validate import errors_json

# ``compare`` is served by cavitypde.cli.compare, which hands an experiment id to run_compare below.
COMMANDS = (
    ("calibrate", "least-squares fit of Q_E (and an onset shift t0) to a measured R_eff(t)"),
)
MODEL_CHOICES = cal.COMPARE_MODELS + ("both",)


def add_args(name, p):
    p.add_argument("experiment", nargs="?", default="gao2018", help="experiment id (default gao2018)")
    p.add_argument("--model", default="asymmetric",
                   help="asymmetric (per-direction) | equivalent (circle of radius delta D_b)"
                        + (" | both" if name == "compare" else "") + " (default asymmetric)")
    add_set_arg(p)
    p.add_argument("--data", default=None, metavar="CSV",
                   help="measured data to use instead of the experiment's (columns t_ms,R_eff_mm)")
    add_out_args(p, help=f"output folder (default out/{name}-EXP-MODEL)")
    if name == "compare":
        p.add_argument("--t0", type=float, default=0.0, metavar="SECONDS",
                       help="onset shift: the model starts at t = t0 of the experiment's clock [s] (default 0)")
    else:
        p.add_argument("--fit", action="append", default=None, metavar="NAME",
                       help="unknown to fit: Q_E | t0 (repeatable; default Q_E)")
        p.add_argument("--injection", default="fixed",
                       help="fixed: t_inj stays the case's (100 ms for N1) | follow: t_inj = t_c = E_T/Q_E (default fixed)")
        p.add_argument("--weights", default="absolute",
                       help="absolute: residuals R_pred - R_meas | relative: divided by R_meas (default absolute)")


def _load(args):
    """(experiment dict, case, t [s], R_meas [m]) with every input validated."""
    exp = load_experiment(args.experiment)
    if args.data is not None:
        path = Path(args.data)
        if not path.is_file():
            raise CavityInputError(f"data file {args.data!r} does not exist")
        try:
            table = read_csv(path)
        except (ValueError, IndexError) as exc:
            raise CavityInputError(f"cannot read {args.data!r}: {str(exc).splitlines()[0]}") from None
    else:
        table = exp["table"]
    if "t_ms" not in table or "R_eff_mm" not in table:
        raise CavityInputError(f"data need columns t_ms,R_eff_mm: found {','.join(table)}")
    t = np.asarray(table["t_ms"], dtype=float) * 1e-3
    R = np.asarray(table["R_eff_mm"], dtype=float) * 1e-3
    if t.size < 2 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(R))) or np.any(t <= 0) or np.any(R <= 0):
        raise CavityInputError("data need at least two rows with finite t_ms > 0 and R_eff_mm > 0")
    case = case_with_overrides(exp["case"], args.sets)
    return exp, case, t, R


def _models(arg: str):
    if arg not in MODEL_CHOICES:
        raise CavityInputError(f"unknown model {arg!r}: accepted {' | '.join(MODEL_CHOICES)}")
    return list(cal.COMPARE_MODELS) if arg == "both" else [arg]


_errors_json = errors_json


def _print_table(t, R, preds: dict, errs: dict) -> None:
    head = f"{'t [ms]':>7} {'R_meas [mm]':>12}" + "".join(f" {m[:5] + ' [mm]':>12} {'rel.err':>8}" for m in preds)
    print(head)
    for k in range(t.size):
        row = f"{t[k] * 1e3:7.1f} {R[k] * 1e3:12.4f}"
        for m in preds:
            row += f" {preds[m][k] * 1e3:12.4f} {errs[m]['rel_err'][k]:+8.4f}"
        print(row)
    for m, e in errs.items():
        print(f"{m}: |rel.err| mean {e['mean_rel_err_all']:.4f}, max {e['max_rel_err_all']:.4f} (all {e['n_all']} times); "
              f"mean {e['mean_rel_err_late']:.4f}, max {e['max_rel_err_late']:.4f} (t >= {e['late_from_s'] * 1e3:g} ms, "
              f"{e['n_late']} times)")


def run_compare(args) -> int:
    models = _models(args.model)
    exp, case, t, R = _load(args)
    if not (math.isfinite(args.t0) and abs(args.t0) <= cal.T0_BOUND):
        raise CavityInputError(f"--t0 = {args.t0!r} s is out of range: accepted |t0| <= {cal.T0_BOUND:g} s")
    out = check_out(args.out if args.out is not None else f"out/compare-{exp['id']}-{args.model}", args.overwrite)
    results = {m: cal.compare(case.params, t, R, m, t0=args.t0) for m in models}
    table = {"t_ms": t * 1e3, "R_eff_meas_mm": R * 1e3}
    for m, r in results.items():
        table[f"R_eff_{m}_mm"] = r["R_pred"] * 1e3
        table[f"rel_err_{m}"] = r["rel_err"]
    p = case.params
    report = {"cavitypde_version": __version__, "experiment": exp["id"], "case": case.id, "t0_s": args.t0,
              "data": str(args.data) if args.data else str(exp["path"].parent / exp["data"]),
              "parameters": p.to_dict(), "derived": p.derived(),
              "models": {m: {"errors": _errors_json(r), "nfev": r["result"].nfev, "message": r["result"].message,
                             "run_parameters": r["result"].params.to_dict()} for m, r in results.items()}}
    with atomic_dir(out, args.overwrite) as tmp:
        write_csv(tmp / "comparison.csv", table)
        write_json(tmp / "comparison.json", report)
        from cavitypde.plot.asymmetric import experiment_figure

        preds = {f"{m} model": (r["result"].t + args.t0, r["result"].R) for m, r in results.items()}
        experiment_figure(t, R, preds, tmp / "comparison.png", D_b=p.L, t_c=p.t_c, C_R=p.C_R,
                          title=f"{exp['id']} vs case {case.id} (Q_E = {p.Q_E:.4g} J/m/s, t0 = {args.t0 * 1e3:g} ms)")
    _print_table(t, R, {m: r["R_pred"] for m, r in results.items()}, results)
    print(f"-> {out}")
    return 0


def run_calibrate(args) -> int:
    models = _models(args.model)
    if len(models) != 1:
        raise CavityInputError("calibrate fits one model at a time: accepted asymmetric | equivalent")
    model = models[0]
    fit = tuple(args.fit or ["Q_E"])
    for f in fit:
        if f not in cal.FIT_NAMES:
            raise CavityInputError(f"cannot fit {f!r}: accepted {' | '.join(cal.FIT_NAMES)}")
    if args.injection not in cal.INJECTION_POLICIES:
        raise CavityInputError(f"--injection {args.injection!r}: accepted {' | '.join(cal.INJECTION_POLICIES)}")
    if args.weights not in cal.WEIGHTS:
        raise CavityInputError(f"--weights {args.weights!r}: accepted {' | '.join(cal.WEIGHTS)}")
    exp, case, t, R = _load(args)
    out = check_out(args.out if args.out is not None else f"out/calibrate-{exp['id']}-{model}", args.overwrite)
    c = cal.calibrate(case.params, t, R, model=model, fit=fit, injection=args.injection, weights=args.weights)
    paper_Q = exp.get("paper_Q_E")
    start = cal.compare(case.params, t, R, model)
    report = {"cavitypde_version": __version__, "experiment": exp["id"], "case": case.id, "model": model,
              "fit": list(fit), "injection": args.injection, "weights": args.weights,
              "fitted": {k: {"value": c.values[k], "sigma": c.sigma[k], "at_bound": k in c.at_bound} for k in fit},
              "correlation": c.correlation, "residual_std": c.residual_std,
              "paper_Q_E": paper_Q, "start_Q_E": case.params.Q_E,
              "least_squares": {"status": c.status, "message": c.message, "nfev": c.nfev},
              "errors_fitted": _errors_json(c.summary), "errors_start": _errors_json(start),
              "fitted_parameters": c.params.to_dict(), "t0_s": c.t0}
    table = {"t_ms": t * 1e3, "R_eff_meas_mm": R * 1e3, "R_eff_fit_mm": c.summary["R_pred"] * 1e3,
             "rel_err_fit": c.summary["rel_err"], "R_eff_start_mm": start["R_pred"] * 1e3}
    with atomic_dir(out, args.overwrite) as tmp:
        write_json(tmp / "calibration.json", report)
        write_csv(tmp / "calibration.csv", table)
        from cavitypde.plot.asymmetric import experiment_figure

        lab = ", ".join(f"{k} = {_fmt(k, c.values[k])}" for k in fit)
        preds = {f"{model}, paper Q_E": (start["result"].t, start["result"].R),
                 f"{model}, fitted {lab}": (c.result.t + c.t0, c.result.R)}
        p0 = case.params
        experiment_figure(t, R, preds, tmp / "calibration.png", D_b=p0.L, t_c=p0.t_c, C_R=p0.C_R,
                          title=f"calibration of {', '.join(fit)} ({model} model, injection {args.injection})")
    for k in fit:
        flag = "  (on a bound: sigma not meaningful)" if k in c.at_bound else ""
        print(f"{k} = {_fmt(k, c.values[k])} +- {_fmt(k, c.sigma[k])} (1 sigma){flag}")
    if paper_Q is not None:
        print(f"paper's calibrated Q_E = {paper_Q:.4g} J/m/s" + (f" ({(c.values['Q_E'] / paper_Q - 1) * 100:+.1f} %)" if "Q_E" in fit else ""))
    e = c.summary
    print(f"fitted {model}: |rel.err| mean {e['mean_rel_err_all']:.4f}, max {e['max_rel_err_all']:.4f} (all); "
          f"mean {e['mean_rel_err_late']:.4f}, max {e['max_rel_err_late']:.4f} (t >= 20 ms); "
          f"residual s = {c.residual_std * 1e3:.4g} mm" if args.weights == "absolute" else
          f"fitted {model}: |rel.err| mean {e['mean_rel_err_all']:.4f}, max {e['max_rel_err_all']:.4f} (all); "
          f"mean {e['mean_rel_err_late']:.4f}, max {e['max_rel_err_late']:.4f} (t >= 20 ms); residual s = {c.residual_std:.4g}")
    print(f"-> {out}")
    return 0


def _fmt(name: str, v: float) -> str:
    return f"{v:.5g} J/m/s" if name == "Q_E" else f"{v * 1e3:.4g} ms"


def run(name, args):
    return run_compare(args) if name == "compare" else run_calibrate(args)


def demo_step(out: Path) -> dict:
    """The buried block of ``cavitypde demo`` into ``out/buried`` (kept for existing callers: the
    pipeline is :func:`cavitypde.validate.buried_suite`, the writing :func:`cavitypde.cli.demo.buried_step`)."""
    from cavitypde.cli.demo import buried_step

    return buried_step(Path(out))
