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
from cavitypde.cli.common import add_set_arg, case_with_overrides
from cavitypde.errors import CavityInputError
from cavitypde.io.output import atomic_dir, read_csv, write_csv, write_json
from cavitypde.model import calibrate as cal

COMMANDS = (
    ("compare", "compare the buried-cavity models with a measured R_eff(t) (gao2018: Gao et al. 2018, case N1)"),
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
    p.add_argument("--out", default=None, metavar="DIR", help=f"output folder (default out/{name}-EXP-MODEL)")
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


def _errors_json(d: dict) -> dict:
    keys = ("mean_rel_err_all", "max_rel_err_all", "mean_rel_err_late", "max_rel_err_late", "late_from_s",
            "n_all", "n_late", "rms_abs_err_m")
    return {k: d[k] for k in keys}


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
    results = {m: cal.compare(case.params, t, R, m, t0=args.t0) for m in models}
    out = Path(args.out or f"out/compare-{exp['id']}-{args.model}")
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
    with atomic_dir(out) as tmp:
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
    c = cal.calibrate(case.params, t, R, model=model, fit=fit, injection=args.injection, weights=args.weights)
    paper_Q = exp.get("paper_Q_E")
    out = Path(args.out or f"out/calibrate-{exp['id']}-{model}")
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
    with atomic_dir(out) as tmp:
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


# ----------------------------------------------------------------------------- demo step
def buried_table(ids=None) -> dict:
    """R_eff* at t* = 1 and at the case's end of both models for buried cases (default N1-N25)."""
    from cavitypde.cases import load_case
    from cavitypde.model import asymmetric, equivalent

    ids = ids or [f"N{i}" for i in range(1, 26)]
    rows = {k: [] for k in ("case", "Pi1", "Pi2", "Pi3", "Pi4", "R_eff_star_t1_asymmetric", "R_eff_star_t1_equivalent",
                            "rel_diff_t1", "t_end_star", "t_end_star_asymmetric", "R_eff_star_end_asymmetric",
                            "R_eff_star_end_equivalent")}
    results = {}
    for cid in ids:
        p = load_case(cid).params
        ra, re = asymmetric.solve(p), equivalent.solve(p)
        results[cid] = {"asymmetric": ra, "equivalent": re}
        a1, e1 = asymmetric.effective_radius_at(ra, 1.0), asymmetric.effective_radius_at(re, 1.0)
        for k, v in zip(rows, (cid, *[p.pis[f"Pi{i}"] for i in range(1, 5)], a1, e1, e1 / a1 - 1.0, p.t_end_star,
                               ra.t_star[-1], ra.R_star[-1], re.R_star[-1])):
            rows[k].append(v)
    return {"rows": rows, "results": results}


def demo_step(out: Path) -> dict:
    """Demo: figure 6 a-d outlines (N1, N3, N5, N7), R_eff* of N1-N7 with both models (figures 6e/7),
    the N1-N25 table, and the comparison with Gao et al. (2018) (figure 2), under ``out/buried``."""
    from cavitypde.plot.asymmetric import effective_radius_figure, experiment_figure, outline_panels

    d = out / "buried"
    d.mkdir(parents=True, exist_ok=True)
    tab = buried_table()
    rows, results = tab["rows"], tab["results"]
    write_csv(d / "buried_cases_t1.csv", rows)
    fig6 = ["N1", "N3", "N5", "N7"]
    outline_panels([results[c]["asymmetric"] for c in fig6], fig6, d / "fig6ad_outlines.png")
    effective_radius_figure({c: results[c] for c in [f"N{i}" for i in range(1, 8)]}, d / "fig6e_fig7_effective_radius.png")
    effective_radius_figure({c: results[c] for c in [f"N{i}" for i in range(8, 26)]}, d / "fig10_effective_radius_N8_N25.png",
                            title="effective cavity radius, N8-N25 (paper figure 10)")
    exp = load_experiment("gao2018")
    t = exp["table"]["t_ms"] * 1e-3
    R = exp["table"]["R_eff_mm"] * 1e-3
    from cavitypde.cases import load_case

    p = load_case(exp["case"]).params
    cmp = {m: cal.compare(p, t, R, m) for m in cal.COMPARE_MODELS}
    fit = cal.calibrate(p, t, R, model="equivalent", fit=("Q_E", "t0"))
    preds = {f"{m} (paper Q_E)": (r["result"].t, r["result"].R) for m, r in cmp.items()}
    preds[f"equivalent, fitted Q_E = {fit.values['Q_E']:.4g}, t0 = {fit.t0 * 1e3:.3g} ms"] = (fit.result.t + fit.t0, fit.result.R)
    experiment_figure(t, R, preds, d / "fig2_gao2018.png", D_b=p.L, t_c=p.t_c, C_R=p.C_R)
    report = {"gao2018": {m: _errors_json(r) for m, r in cmp.items()},
              "gao2018_calibrated_equivalent": {"Q_E": fit.values["Q_E"], "sigma_Q_E": fit.sigma["Q_E"],
                                                "t0_s": fit.values["t0"], "sigma_t0_s": fit.sigma["t0"],
                                                "errors": _errors_json(fit.summary)},
              "R_eff_star_t1": {c: {"asymmetric": a, "equivalent": e} for c, a, e in
                                zip(rows["case"], rows["R_eff_star_t1_asymmetric"], rows["R_eff_star_t1_equivalent"])},
              "asymmetric_stopped_early": {c: results[c]["asymmetric"].message for c in rows["case"]
                                           if results[c]["asymmetric"].status != 0}}
    return report
