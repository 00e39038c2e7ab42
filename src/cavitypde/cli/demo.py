"""``cavitypde demo``: the main validation job (S1-S7, N1-N25, the leak-off map, the gas verification).

The demo writes only its own entries under ``--out`` (default ``out/``): ``symmetric/``, the three
figure-4 PNGs, ``buried/``, ``leakoff/``, ``verify/`` and ``report.json``, and lists them in
``out/.cavitypde-demo.json``.  A second demo replaces its own earlier entries (it knows them from that
manifest) without a flag and leaves everything else under ``out/`` alone; an entry of the same name that
the demo did not write is refused up front unless ``--overwrite``.  Everything is computed into a
temporary folder first, so an interrupted demo leaves the previous output as it was.

The pipelines live in :mod:`cavitypde.validate`; this module writes and plots their results.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cavitypde.io.output import check_merge, merge_entries, write_csv, write_json
from cavitypde import validate

COMMANDS = (("demo", "validation run: S1-S7 and N1-N25 of the closed model, the leak-off map, the gas "
                     "verification suite, with paper-style figures under DIR"),)


def add_args(name, p):
    p.add_argument("--out", default="out", metavar="DIR",
                   help="output folder (default out); only the demo's own entries in it are replaced")
    p.add_argument("--overwrite", action="store_true",
                   help="also replace entries of the demo's names that an earlier demo did not write")
    # reduced set for the test suite: checks the wiring, not the science (hidden)
    p.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)


def symmetric_step(out: Path, quick: bool = False) -> dict:
    from cavitypde.cli.run import write_run
    from cavitypde.plot.figures import comparison_figure, overpressure_figure, radius_figure

    ids = ("S1", "S4") if quick else validate.SYMMETRIC_IDS
    suite = validate.symmetric_suite(ids, progress=not quick)
    for cid, (case, res) in suite["runs"].items():
        d = out / "symmetric" / cid
        d.mkdir(parents=True)
        write_run(case, res, d, plot=False)
    results = [res for _, res in suite["runs"].values()]
    radius_figure(results, list(ids), out / "fig4a_radius.png")
    overpressure_figure(results, list(ids), out / "fig4b_overpressure.png")
    comparison_figure(suite["variants"], out / "fig4d_S7_assumptions.png",
                      "S7 under different assumptions (paper fig. 4d)")
    return suite["report"]


def buried_step(out: Path, quick: bool = False) -> dict:
    """Figure 6 a-d outlines, R_eff* of N1-N7 (figures 6e/7), N8-N25 (figure 10), the N1-N25 table and
    the comparison with Gao et al. (2018) (figure 2), under ``out/buried``."""
    from cavitypde.model import calibrate as cal
    from cavitypde.plot.asymmetric import effective_radius_figure, experiment_figure, outline_panels

    d = out / "buried"
    d.mkdir(parents=True)
    ids = ("N1", "N8") if quick else validate.BURIED_IDS
    suite = validate.buried_suite(ids, calibrate=not quick, progress=not quick)
    rows, results = suite["rows"], suite["results"]
    write_csv(d / "buried_cases_t1.csv", rows)
    fig6 = [c for c in validate.FIG6_IDS if c in results]
    outline_panels([results[c]["asymmetric"] for c in fig6], fig6, d / "fig6ad_outlines.png")
    first = [c for c in (f"N{i}" for i in range(1, 8)) if c in results]
    late = [c for c in (f"N{i}" for i in range(8, 26)) if c in results]
    effective_radius_figure({c: results[c] for c in first}, d / "fig6e_fig7_effective_radius.png")
    if late:
        effective_radius_figure({c: results[c] for c in late}, d / "fig10_effective_radius_N8_N25.png",
                                title="effective cavity radius, N8-N25 (paper figure 10)")
    t, R, p = suite["experiment"]
    preds = {f"{m} (paper Q_E)": (r["result"].t, r["result"].R) for m, r in suite["compare"].items()}
    fit = suite["fit"]
    if fit is not None:
        preds[f"equivalent, fitted Q_E = {fit.values['Q_E']:.4g}, t0 = {fit.t0 * 1e3:.3g} ms"] = \
            (fit.result.t + fit.t0, fit.result.R)
    experiment_figure(t, R, preds, d / "fig2_gao2018.png", D_b=p.L, t_c=p.t_c, C_R=p.C_R)
    assert set(suite["compare"]) == set(cal.COMPARE_MODELS)
    return suite["report"]


def leakoff_step(out: Path, quick: bool = False) -> dict:
    """How good is eq. 3.14? The approximation map (exact resolved solutions) and the S1-S7 audit."""
    from cavitypde.plot.leakmap import map_figures

    d = out / "leakoff"
    d.mkdir()
    suite = (validate.leakoff_suite(grid=(3, 3, 2), ids=("S1",), every=16) if quick
             else validate.leakoff_suite(progress=True))
    write_csv(d / "map.csv", suite["map"])
    map_figures(suite["map"], d)
    return suite["report"]


def verification_step(out: Path, quick: bool = False) -> dict:
    """The verification suite of every solver (exact solutions, orders, conservation) at default sizes."""
    from cavitypde.plot.verify import write_outputs

    report = {}
    for name, res in validate.verification_suite(["conservation"] if quick else None, progress=not quick).items():
        write_outputs(res, out / "verify" / name)
        report[name] = {k: res.get(k) for k in ("passed", "metric", "kind", "error", "tolerance", "reason") if k in res}
    return report


def fields_step(out: Path, quick: bool = False) -> dict:
    """Gas fields to open in ParaView (field names carry units), with a PNG of each, under ``out/fields``:
    ``ring/series.pvd`` (the S4 ring relaxing from its peak state) and ``bed2d/bed.vtu`` (N1's buried
    cavity in a bed with walls and a free surface, and its outline ``bed_outline.vtu``)."""
    from cavitypde.io.vtk_porous import write_bed_vtu, write_ring_series
    from cavitypde.plot.show import render

    d = out / "fields"
    suite = validate.fields_suite(quick)
    pvd = write_ring_series(d / "ring", suite["ring"])
    (d / "bed2d").mkdir(parents=True)
    field, _ = write_bed_vtu(d / "bed2d", suite["bed"])
    render(pvd, "P_Pa", d / "ring_P.png")
    render(field, "P_Pa", d / "bed2d_P.png")
    return suite["report"]


#: The demo's steps in order: name -> (callable(out_dir, quick) -> report dict, top-level entries it writes).
STEPS: dict = {
    "symmetric": (symmetric_step, ("symmetric", "fig4a_radius.png", "fig4b_overpressure.png",
                                   "fig4d_S7_assumptions.png")),
    "buried": (buried_step, ("buried",)),
    "leakoff": (leakoff_step, ("leakoff",)),
    "fields": (fields_step, ("fields",)),
    "verification": (verification_step, ("verify",)),
}
#: Extra demo steps registered by other parts of the package: name -> callable(out_dir) -> dict,
#: writing only under ``out_dir/name``.
EXTRA_STEPS: dict = {}
REPORT = "report.json"


def _all_steps() -> dict:
    steps = dict(STEPS)
    for name, fn in EXTRA_STEPS.items():
        steps[name] = ((lambda out, quick, fn=fn: fn(out)), (name,))
    return steps


def run(name, args):
    from cavitypde.progress import Progress

    steps = _all_steps()
    entries = [e for _, ents in steps.values() for e in ents] + [REPORT]
    check_merge(args.out, entries, args.overwrite)  # before any computation
    out = Path(args.out)
    report = {}
    with merge_entries(out, entries, args.overwrite, label="cavitypde demo") as tmp:
        with Progress(len(steps), "demo", "step", min_interval=0.0) as bar:
            for step, (fn, _) in steps.items():
                report[step] = fn(tmp, args.quick)
                bar.step(note=step)
        write_json(tmp / REPORT, report)
    for cid, r in report["symmetric"].items():
        print(f"{cid}: R*({r['t_star_end']:.3g}) = {r['R_star_end']:.4f}  peak P* = {r['peak_P_star']:.3f}  "
              f"t_cr* measured {r['t_cr_star_measured']:.3g} / estimate {r['t_cr_star_estimate']:.3g}")
    for vname, r in report.get("verification", {}).items():
        bound = "required >=" if r.get("kind") == "order" else "required <="
        why = f" -- {r['reason']}" if r.get("reason") else ""
        print(f"verify {vname:<14} {'PASS' if r['passed'] else 'FAIL'}  {r.get('metric', 'error')}: {r['error']:.3g} "
              f"({bound} {r['tolerance']:.3g}){why}")
    for key, r in report.get("leakoff", {}).get("map", {}).items():
        print(f"leak-off map {key}: within 5% at {100 * r['fraction_within_5pct']:.0f}% of points, within 20% at "
              f"{100 * r['fraction_within_20pct']:.0f}%")
    print(f"figures and data written to {out}/ (entries listed in {out}/.cavitypde-demo.json)")
    failed = [n for n, r in report.get("verification", {}).items() if not r["passed"]]
    if failed:
        print(f"cavitypde demo: verification failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0
