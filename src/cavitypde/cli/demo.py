"""``cavitypde demo``: the main validation job (S1-S7 with paper-figure-4 style figures)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from cavitypde.cases import load_case
from cavitypde.io.output import atomic_dir, write_json
from cavitypde.model import symmetric

COMMANDS = (("demo", "validation run: S1-S7 of the closed model with paper-style figures under DIR"),)


def _buried_step(out: Path) -> dict:
    from cavitypde.cli.experiment import demo_step  # figures 2, 6, 7, 10 and the N1-N25 table

    return demo_step(out)


def _leakoff_step(out: Path) -> dict:
    """How good is eq. 3.14? The approximation map (exact resolved solutions) and the S1-S7 audit."""
    from cavitypde.io.output import write_csv
    from cavitypde.plot.leakmap import map_figures
    from cavitypde.porous import leakmap

    d = out / "leakoff"
    d.mkdir()
    cols = leakmap.compute_map(9, 9, 4, method="exact", workers=1, progress=False)
    write_csv(d / "map.csv", cols)
    map_figures(cols, d)
    report = {"map": {k: leakmap.region_statement(cols, k) for k in ("ratio_314_ambient", "ratio_314_local")}}
    for cid in [f"S{i}" for i in range(1, 8)]:
        p = load_case(cid).params
        report[cid] = leakmap.audit_summary(leakmap.audit(p, method="exact", every=4), p)
    return report


def _verification_step(out: Path) -> dict:
    """The gas solver's verification suite (exact solutions, orders, conservation) at default sizes."""
    from cavitypde import verify

    report = {}
    for name in verify.PROBLEMS:
        res = verify.run(name)
        verify.write_outputs(res, out / "verify" / name)
        report[name] = {k: res.get(k) for k in ("passed", "metric", "error", "tolerance") if k in res}
    return report


#: Extra demo steps registered by other parts of the package: name -> callable(out_dir) -> dict.
EXTRA_STEPS: dict = {
    "buried": _buried_step,
    "leakoff": _leakoff_step,
    "verification": _verification_step,
}


def add_args(name, p):
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default out)")


def symmetric_step(out: Path) -> dict:
    from cavitypde.cli.run import write_run
    from cavitypde.plot.figures import comparison_figure, overpressure_figure, radius_figure

    ids = [f"S{i}" for i in range(1, 8)]
    results, report = [], {}
    for cid in ids:
        case = load_case(cid)
        res = symmetric.solve(case.params)
        results.append(res)
        d = out / "symmetric" / cid
        d.mkdir(parents=True)
        write_run(case, res, d, plot=False)
        report[cid] = {"R_star_t1": float(res.R_star[-1]), "peak_P_star": float(res.P_star.max()),
                       "t_cr_star_measured": res.t_cr_star_measured, "t_cr_star_estimate": case.params.t_cr_star,
                       "status": res.message}
    radius_figure(results, ids, out / "fig4a_radius.png")
    overpressure_figure(results, ids, out / "fig4b_overpressure.png")
    s7 = load_case("S7").params
    variants = {"adiabatic, Ergun (3.14)": s7, "isothermal": s7.replace(thermo="isothermal"),
                "no leak-off": s7.replace(leak="none"), "Darcy (3.13)": s7.replace(leak="darcy")}
    comparison_figure({k: symmetric.solve(v) for k, v in variants.items()}, out / "fig4d_S7_assumptions.png",
                      "S7 under different assumptions (paper fig. 4d)")
    return report


def run(name, args):
    out = Path(args.out)
    with atomic_dir(out) as tmp:
        report = {"symmetric": symmetric_step(tmp)}
        for step, fn in EXTRA_STEPS.items():
            report[step] = fn(tmp)
        write_json(tmp / "report.json", report)
    for cid, r in report["symmetric"].items():
        print(f"{cid}: R*(1) = {r['R_star_t1']:.4f}  peak P* = {r['peak_P_star']:.3f}  "
              f"t_cr* measured {r['t_cr_star_measured']:.3g} / estimate {r['t_cr_star_estimate']:.3g}")
    for name, r in report.get("verification", {}).items():
        bound = "required >=" if "order" in str(r.get("metric", "")) else "tolerance"
        print(f"verify {name:<14} {'PASS' if r['passed'] else 'FAIL'}  {r.get('metric', 'error')} = {r['error']:.3g} "
              f"({bound} {r['tolerance']:.3g})")
    for key, r in report.get("leakoff", {}).get("map", {}).items():
        print(f"leak-off map {key}: within 5% at {100 * r['fraction_within_5pct']:.0f}% of points, within 20% at "
              f"{100 * r['fraction_within_20pct']:.0f}%")
    print(f"figures and data written to {out}/")
    failed = [n for n, r in report.get("verification", {}).items() if not r["passed"]]
    if failed:
        print(f"cavitypde demo: verification failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0
