"""``cavitypde demo``: the main validation job (S1-S7 with paper-figure-4 style figures)."""

from __future__ import annotations

import json
from pathlib import Path

from cavitypde.cases import load_case
from cavitypde.io.output import atomic_dir, write_json
from cavitypde.model import symmetric

COMMANDS = (("demo", "validation run: S1-S7 of the closed model with paper-style figures under DIR"),)


def _buried_step(out: Path) -> dict:
    from cavitypde.cli.experiment import demo_step  # figures 2, 6, 7, 10 and the N1-N25 table

    return demo_step(out)


#: Extra demo steps registered by other parts of the package: name -> callable(out_dir) -> dict.
EXTRA_STEPS: dict = {
    "buried": _buried_step,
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
    print(f"figures and data written to {out}/")
    return 0
