"""Validation pipelines of ``cavitypde demo``: compute, never write or plot.

Each function runs one block of the validation and returns plain results (solver results, tables as
dicts of columns, a JSON-ready report); :mod:`cavitypde.cli.demo` writes and plots them.  Layer: above
``model``, ``porous``, ``pic``/``verify`` and :mod:`cavitypde.drivers`, below ``io``/``plot``/``cli``.

* :func:`symmetric_suite` -- S1-S7 with the symmetric model, and S7 under four assumptions (paper fig. 4);
* :func:`buried_table` / :func:`buried_suite` -- N1-N25 with the per-direction and equivalent-circle
  models (figures 6, 7, 10) and the comparison with Gao et al. (2018) (figure 2);
* :func:`leakoff_suite` -- the leak-off approximation map and the S1-S7 audit;
* :func:`verification_suite` -- the gas solver's verification problems.
"""

from __future__ import annotations

from cavitypde.cases import load_case, load_experiment
from cavitypde.drivers import solve_case

SYMMETRIC_IDS = tuple(f"S{i}" for i in range(1, 8))
BURIED_IDS = tuple(f"N{i}" for i in range(1, 26))
#: Buried cases of the outline panels (paper figure 6 a-d).
FIG6_IDS = ("N1", "N3", "N5", "N7")


def _each(items, label: str, unit: str, progress: bool):
    """Iterate over ``items``; with ``progress`` one report line per finished item, naming it."""
    items = list(items)
    if not progress:
        yield from items
        return
    from cavitypde.progress import Progress

    with Progress(len(items), label, unit, min_interval=0.0) as bar:
        for item in items:
            yield item
            bar.step(note=str(item))


def errors_json(d: dict) -> dict:
    """The error statistics of a :func:`cavitypde.model.calibrate.compare` result, JSON-ready."""
    keys = ("mean_rel_err_all", "max_rel_err_all", "mean_rel_err_late", "max_rel_err_late", "late_from_s",
            "n_all", "n_late", "rms_abs_err_m")
    return {k: d[k] for k in keys}


def symmetric_suite(ids=SYMMETRIC_IDS, *, progress: bool = False) -> dict:
    """S1-S7 with the symmetric model and S7 under different assumptions (paper figure 4).

    Returns
    -------
    dict
        ``runs``: id -> (Case, CavityResult); ``report``: id -> R*(end), peak P*, t_cr* measured and
        estimated, status; ``variants``: label -> CavityResult of S7 (adiabatic Ergun, isothermal, no
        leak-off, Darcy).
    """
    runs, report = {}, {}
    for cid in _each(ids, "demo symmetric", "case", progress):
        case = load_case(cid)
        res = solve_case(case.params, "symmetric")
        runs[cid] = (case, res)
        ex = getattr(res, "extrema", None)
        peak = ex["P_max_Pa"] / case.params.P0 if ex else float(res.P_star.max()) if len(res.t) else float("nan")
        report[cid] = {"R_star_end": float(res.R_star[-1]) if len(res.t) else float("nan"),
                       "t_star_end": float(res.t_star[-1]) if len(res.t) else float("nan"),
                       "peak_P_star": peak, "t_cr_star_measured": res.t_cr_star_measured,
                       "t_cr_star_estimate": case.params.t_cr_star, "status": res.message}
    s7 = load_case("S7").params
    variants = {"adiabatic, Ergun (3.14)": s7, "isothermal": s7.replace(thermo="isothermal"),
                "no leak-off": s7.replace(leak="none"), "Darcy (3.13)": s7.replace(leak="darcy")}
    return {"runs": runs, "report": report,
            "variants": {k: solve_case(v, "symmetric") for k, v in variants.items()}}


def buried_table(ids=None, *, progress: bool = False) -> dict:
    """R_eff* at t* = 1 and at the case's end of both models for buried cases (default N1-N25)."""
    from cavitypde.model import asymmetric

    ids = list(ids or BURIED_IDS)
    rows = {k: [] for k in ("case", "Pi1", "Pi2", "Pi3", "Pi4", "R_eff_star_t1_asymmetric", "R_eff_star_t1_equivalent",
                            "rel_diff_t1", "t_end_star", "t_end_star_asymmetric", "R_eff_star_end_asymmetric",
                            "R_eff_star_end_equivalent")}
    results = {}
    for cid in _each(ids, "demo buried", "case", progress):
        p = load_case(cid).params
        ra, re = solve_case(p, "asymmetric"), solve_case(p, "equivalent")
        results[cid] = {"asymmetric": ra, "equivalent": re}
        a1, e1 = asymmetric.effective_radius_at(ra, 1.0), asymmetric.effective_radius_at(re, 1.0)
        for k, v in zip(rows, (cid, *[p.pis[f"Pi{i}"] for i in range(1, 5)], a1, e1, e1 / a1 - 1.0, p.t_end_star,
                               ra.t_star[-1], ra.R_star[-1], re.R_star[-1])):
            rows[k].append(v)
    return {"rows": rows, "results": results}


def buried_suite(ids=None, *, calibrate: bool = True, progress: bool = False) -> dict:
    """The buried cases (:func:`buried_table`) and the Gao et al. (2018) comparison (paper figure 2).

    Returns
    -------
    dict
        ``rows``/``results`` of :func:`buried_table`; ``experiment``: (t [s], R_eff [m], Params of its
        case); ``compare``: model -> compare result; ``fit``: the equivalent-model calibration of Q_E and
        t0 (None if ``calibrate`` is False); ``report``: JSON-ready summary.
    """
    from cavitypde.model import calibrate as cal

    tab = buried_table(ids, progress=progress)
    rows, results = tab["rows"], tab["results"]
    exp = load_experiment("gao2018")
    t = exp["table"]["t_ms"] * 1e-3
    R = exp["table"]["R_eff_mm"] * 1e-3
    p = load_case(exp["case"]).params
    cmp = {m: cal.compare(p, t, R, m) for m in cal.COMPARE_MODELS}
    fit = cal.calibrate(p, t, R, model="equivalent", fit=("Q_E", "t0")) if calibrate else None
    report = {"gao2018": {m: errors_json(r) for m, r in cmp.items()},
              "R_eff_star_t1": {c: {"asymmetric": a, "equivalent": e} for c, a, e in
                                zip(rows["case"], rows["R_eff_star_t1_asymmetric"], rows["R_eff_star_t1_equivalent"])},
              "asymmetric_stopped_early": {c: results[c]["asymmetric"].message for c in rows["case"]
                                           if results[c]["asymmetric"].status != 0}}
    if fit is not None:
        report["gao2018_calibrated_equivalent"] = {"Q_E": fit.values["Q_E"], "sigma_Q_E": fit.sigma["Q_E"],
                                                   "t0_s": fit.values["t0"], "sigma_t0_s": fit.sigma["t0"],
                                                   "errors": errors_json(fit.summary)}
    return {"rows": rows, "results": results, "experiment": (t, R, p), "compare": cmp, "fit": fit,
            "report": report}


def leakoff_suite(grid=(9, 9, 4), ids=SYMMETRIC_IDS, every: int = 4, *, progress: bool = False) -> dict:
    """How good is eq. 3.14?  The approximation map (exact resolved solutions) and the audit of ``ids``.

    Returns ``{"map": columns of the map, "report": JSON-ready statements and audit summaries}``.
    """
    from cavitypde.porous import leakmap

    cols = leakmap.compute_map(*grid, method="exact", workers=1, progress=None)
    report = {"map": {k: leakmap.region_statement(cols, k) for k in ("ratio_314_ambient", "ratio_314_local")}}
    for cid in _each(ids, "demo leak-off audit", "case", progress):
        p = load_case(cid).params
        report[cid] = leakmap.audit_summary(leakmap.audit(p, method="exact", every=every), p)
    return {"map": cols, "report": report}


def verification_suite(names=None, *, progress: bool = False) -> dict:
    """Run the verification problems of every solver (default: all) at their default sizes.

    Returns ``{name: result}`` (the dicts of :func:`cavitypde.verify.run`).
    """
    from cavitypde import verify

    names = list(names or verify.PROBLEMS)
    return {n: verify.run(n) for n in _each(names, "demo verification", "problem", progress)}


def fields_suite(quick: bool = False) -> dict:
    """Resolved gas fields to open in ParaView: the ring of S4 relaxing from its peak-pressure state
    (transient FiPy ring, fixed R, R_m, P) and the 2-D bed around a buried circular cavity of N1.

    Returns ``{"ring": [RingSolution snapshots], "bed": BedSolution, "report": numbers}`` (SI).
    """
    import numpy as np

    from cavitypde.model import solve as solve_model
    from cavitypde.porous import bed2d, radial
    from cavitypde.porous.exact import medium_from_params
    from cavitypde.porous.problem import default_solver

    p = load_case("S4").params
    res = solve_model(p)
    i = int(np.argmax(res.P))
    R, R_m, P = float(res.R[i]), float(res.R_m[i]), float(res.P[i])
    med = medium_from_params(p)
    tau = radial.relaxation_time_estimate(R, R_m, P, med)
    t_end = 3.0 * tau
    ring = radial.solve_transient(R, R_m, P, med, "ergun-local", t_end=t_end, cells=16 if quick else 60,
                                  dt_max=t_end / (5 if quick else 50), growth=2.0 if quick else 1.2,
                                  t_out=np.geomspace(1e-3 * t_end, t_end, 3 if quick else 12),
                                  solver=default_solver())
    pn = load_case("N1").params
    radius = 0.25 * pn.D_b
    geom = bed2d.circle_geometry(radius, pn.D_b)
    bed = bed2d.solve_steady(geom, 2.0 * pn.P0, medium_from_params(pn), "ergun-local",
                             resolution=16 if quick else 48, solver=default_solver())
    report = {"ring": {"case": "S4", "t_peak_s": float(res.t[i]), "R_cavity_m": R, "R_outer_m": R_m,
                       "P_cavity_Pa": P, "relaxation_time_estimate_s": tau, "t_end_s": t_end,
                       "status": ring.status, "message": ring.message},
              "bed2d": {"case": "N1", "R_cavity_m": radius, "depth_m": pn.D_b, "P_cavity_Pa": 2.0 * pn.P0,
                        "mdot_cavity_kg_m_s": bed.mdot_cavity, "mdot_surface_kg_m_s": bed.mdot_surface,
                        "status": bed.status, "message": bed.message}}
    return {"ring": ring.snapshots, "bed": bed, "report": report}
