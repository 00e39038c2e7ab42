"""``cavitypde compare CASE`` and ``cavitypde validate-pic``: the three solvers side by side.

``compare CASE --models symmetric,transient,pic [--pic-dir DIR]`` runs the closed models, the transient
("buffer") leak-off and the particle solver on one case (or reads a finished particle run folder) and
writes the paper's figures 4 (a-c), 6 and 7 with every model on the same axes, ``errors.csv`` /
``errors.md`` (the error table of :mod:`cavitypde.compare`), ``series.csv`` and ``summary.json``.

``compare`` keeps its older meaning for an experiment: ``cavitypde compare [gao2018] [--model ...]
[--data CSV] [--t0 S]`` (no case, or an experiment id) compares the buried models with the measured
R_eff(t) (:mod:`cavitypde.cli.experiment`).

``validate-pic [--cases S1-S7,N1-N7] [--out DIR] [--cells N]`` is the long-running validation job: one
sub-folder per case, skipped when complete, an interrupted particle run continued (``resume``), then
the combined error table, the N1-vs-Gao table and the figures.  See ``docs/pic_validation.md``.
"""

from __future__ import annotations

import math
import os
import re
import sys
from pathlib import Path

import numpy as np

from cavitypde import __version__
from cavitypde import compare as cp
from cavitypde.cli.common import add_out_args, add_set_arg, case_with_overrides, out_dir
from cavitypde.errors import CavityInputError
from cavitypde.io.output import atomic_dir, check_out, write_csv, write_json

COMMANDS = (
    ("compare", "the solvers side by side on a case: closed models, transient leak-off, particle solver "
                "(figures 4, 6, 7 and the error table); with an experiment id (gao2018): the buried models "
                "against the measured R_eff(t)"),
    ("validate-pic", "the ODE-vs-particle validation job over cases (resumable: run the same command again "
                     "to continue); combined error table and figures"),
)
PRESETS = ("default", "paper")
DEFAULT_CASES = "S1-S7,N1-N7"
#: The job manifest of validate-pic.
MANIFEST = "validate-pic.json"


def add_args(name, p):
    if name == "compare":
        p.add_argument("target", nargs="?", default=None, metavar="CASE",
                       help="case id (S1-S7, N1-N25) or .toml path: the solvers side by side; or an experiment id "
                            "(default gao2018): the buried models against the measured R_eff(t)")
        p.add_argument("--models", default=None, metavar="LIST",
                       help=f"comma-separated, among {' | '.join(cp.MODEL_CHOICES)} (default: symmetric case -> "
                            "symmetric,transient,pic; buried -> asymmetric,equivalent,pic (+gao for N1))")
        p.add_argument("--pic-dir", default=None, metavar="DIR",
                       help="a finished particle run folder (timeseries.csv) to use instead of running pic")
        _pic_args(p)
        p.add_argument("--t-end", type=float, default=None, metavar="TSTAR",
                       help="end time of every run in units of t_c (default: the case's t_end_star)")
        add_set_arg(p)
        add_out_args(p, help="output folder (default out/compare-CASE, or out/compare-EXP-MODEL for an experiment)")
        g = p.add_argument_group("experiment comparison only (no CASE, or an experiment id)")
        g.add_argument("--model", default=None,
                       help="asymmetric | equivalent | both (default asymmetric)")
        g.add_argument("--data", default=None, metavar="CSV",
                       help="measured data to use instead of the experiment's (columns t_ms,R_eff_mm)")
        g.add_argument("--t0", type=float, default=None, metavar="SECONDS",
                       help="onset shift: the model starts at t = t0 of the experiment's clock [s] (default 0)")
    else:
        p.add_argument("--cases", default=DEFAULT_CASES, metavar="LIST",
                       help=f"comma-separated case ids or ranges (default {DEFAULT_CASES})")
        _pic_args(p)
        p.add_argument("--with-transient", action="store_true",
                       help="also the transient (buffer) leak-off model on symmetric cases (about 2 min per case)")
        p.add_argument("--out", default="out/validate-pic", metavar="DIR",
                       help="the job folder (default out/validate-pic): new, empty, or an earlier job of the same "
                            "--cells/--preset to continue")


def _pic_args(p):
    p.add_argument("--preset", default="default", help="particle-solver preset: default (sized from the case) | "
                                                       "paper (1.6 m x 1.6 m, 400 x 400) (default default)")
    p.add_argument("--cells", type=int, default=None, metavar="N",
                   help="particle solver: cells across the domain (default: from the preset)")


def _check_pic_args(args):
    if args.preset not in PRESETS:
        raise CavityInputError(f"--preset {args.preset!r}: accepted {' | '.join(PRESETS)}")
    from cavitypde.pic.cavity import CELLS_RANGE

    lo, hi = CELLS_RANGE
    if args.cells is not None and not lo <= args.cells <= hi:
        raise CavityInputError(f"--cells = {args.cells} is out of range: accepted an integer in [{lo}, {hi}]")


# ----------------------------------------------------------------------------- dispatch
def is_experiment(target: str | None) -> bool:
    """True when ``target`` names an experiment (or is absent: the default gao2018), False for a case."""
    if target is None:
        return True
    from cavitypde.cases import case_ids, resolve_path

    s = os.fspath(target)
    path = resolve_path(s)  # one-line error for an unknown id or a missing file
    if not (s.endswith(".toml") or "/" in s or os.sep in s):
        return s in case_ids("experiment")
    import tomllib

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # load_case reports it in one line
    return data.get("kind", "model") == "experiment"


def run(name, args):
    if name == "validate-pic":
        return run_validate(args)
    if is_experiment(args.target):
        given = [o for o, v in (("--models", args.models), ("--pic-dir", args.pic_dir), ("--t-end", args.t_end),
                                ("--cells", args.cells)) if v is not None]
        if args.preset != "default":
            given.append("--preset")
        if given:
            raise CavityInputError(f"{given[0]} needs a case (compare CASE): with an experiment accepted --model, "
                                   "--data, --t0, --set, --out")
        from cavitypde.cli import experiment

        args.experiment = args.target or "gao2018"
        args.model = args.model or "asymmetric"
        args.t0 = 0.0 if args.t0 is None else args.t0
        return experiment.run_compare(args)
    for opt, v in (("--model", args.model), ("--data", args.data), ("--t0", args.t0)):
        if v is not None:
            raise CavityInputError(f"{opt} is an option of the experiment comparison (compare gao2018): for a case "
                                   "accepted --models, --pic-dir, --preset, --cells, --t-end, --set, --out")
    return run_compare_case(args)


# ----------------------------------------------------------------------------- compare CASE
def run_compare_case(args) -> int:
    _check_pic_args(args)
    if args.t_end is not None and not (math.isfinite(args.t_end) and args.t_end > 0):
        raise CavityInputError(f"--t-end = {args.t_end!r} is out of range: accepted > 0 (finite) [t_c]")
    case = case_with_overrides(args.target, args.sets, t_end_star=args.t_end)
    models = cp.parse_models(args.models, case.geometry, case.id)
    if args.pic_dir is not None:
        if "pic" not in models:
            raise CavityInputError("--pic-dir needs pic in --models")
        cp.series_from_folder("pic", args.pic_dir, geometry=case.geometry, case_id=case.id)  # checked up front
    elif "pic" in models:
        cp.pic_setup(case.params, preset=args.preset, cells=args.cells)  # set-up errors before any work
    out = out_dir(args, f"out/compare-{case.id}")
    from cavitypde.progress import is_quiet

    with atomic_dir(out, args.overwrite) as tmp:
        cmp = cp.compare_case(case, models, pic_dir=args.pic_dir, pic_out=tmp / "pic", preset=args.preset,
                              cells=args.cells, progress=not is_quiet())
        gao = gao_tables(cmp, case.params) if "gao" in cmp.series else None
        write_comparison(tmp, case, cmp, gao=gao, argv={"models": models, "pic_dir": args.pic_dir,
                                                         "preset": args.preset, "cells": args.cells,
                                                         "t_end_star": case.params.t_end_star, "set": args.sets})
    print_table(cmp)
    failed = [n for n, s in cmp.series.items() if s.status == -1]
    if failed:
        print(f"cavitypde compare: solver failure in {', '.join(failed)}: "
              f"{cmp.series[failed[0]].message} (what was computed is in {out})", file=sys.stderr)
        return 3
    print(f"-> {out}")
    return 0


def gao_tables(cmp, params) -> dict:
    """N1 against Gao et al. (2018): errors without and with the onset shift of calibrate."""
    t0 = cp.onset_shift(params)
    rows = cp.experiment_errors(cmp.series, params, t0=0.0) + cp.experiment_errors(cmp.series, params, t0=t0)
    return {"t0_s": t0, "rows": rows}


def _fmt(v, spec=".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, (float, np.floating)):
        return format(float(v), spec) if math.isfinite(v) else "-"
    return str(v)


def errors_markdown(rows, title: str) -> str:
    """The error table as markdown (errors.md)."""
    head = ("| case | model | reference | R* window t* | R* mean rel. err | R* max rel. err | R* signed mean | "
            "peak P* | peak P* ref | peak P* rel. diff | peak overpressure rel. diff | u* mean rel. err |")
    lines = [f"# {title}", "", head, "|" + "---|" * 12]
    for r in rows:
        lines.append(f"| {r['case']} | {r['model']} | {r['reference']} | {_fmt(r['t_star_from'], '.3g')}-"
                     f"{_fmt(r['t_star_to'], '.3g')} | {_fmt(r['R_mean_rel_err'])} | {_fmt(r['R_max_rel_err'])} | "
                     f"{_fmt(r['R_signed_mean_rel_err'])} | {_fmt(r['peak_P_star'], '.5g')} | "
                     f"{_fmt(r['peak_P_star_ref'], '.5g')} | {_fmt(r['peak_P_rel_diff'])} | "
                     f"{_fmt(r['peak_overpressure_rel_diff'])} | {_fmt(r['u_mean_rel_err'])} |")
    lines += ["", "Relative errors e = (model - reference)/reference on a uniform grid of the window "
              "(docs/pic_validation.md); R* is R_eff* = R_eff/D_b for a buried case.", ""]
    return "\n".join(lines)


GAO_KEYS = ("model", "t0_s", "mean_rel_err_all", "max_rel_err_all", "mean_rel_err_late", "max_rel_err_late",
            "n_all", "n_late")


def gao_markdown(gao) -> str:
    lines = ["# Case N1 against Gao et al. (2018), Table 1", "",
             f"Onset shift t0 = {gao['t0_s'] * 1e3:.4g} ms (cavitypde.model.calibrate, t0 fitted alone, equivalent "
             "model, Q_E kept); errors |R_pred - R_meas|/R_meas.", "",
             "| model | t0 [ms] | mean (all) | max (all) | mean (t >= 20 ms) | max (t >= 20 ms) | n (all) | n (late) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in gao["rows"]:
        lines.append(f"| {r['model']} | {r['t0_s'] * 1e3:.3g} | {_fmt(r.get('mean_rel_err_all'))} | "
                     f"{_fmt(r.get('max_rel_err_all'))} | {_fmt(r.get('mean_rel_err_late'))} | "
                     f"{_fmt(r.get('max_rel_err_late'))} | {r.get('n_all', 0)} | {r.get('n_late', 0)} |")
    return "\n".join(lines) + "\n"


def write_gao(folder: Path, gao) -> None:
    write_csv(folder / "gao_errors.csv", {k: [r.get(k, float("nan")) for r in gao["rows"]] for k in GAO_KEYS})
    (folder / "gao_errors.md").write_text(gao_markdown(gao), encoding="utf-8")


def write_run_folder(folder: Path, case, s) -> None:
    """A model's series as a run folder (timeseries.csv, outline.csv, summary.json) that
    :func:`cavitypde.compare.series_from_folder` reads back."""
    folder.mkdir(parents=True, exist_ok=True)
    res = s.extra.get("result")
    if res is not None:
        write_csv(folder / "timeseries.csv", res.columns())
    else:
        cols = {"t_star": s.t_star, "R_eff_star" if case.geometry == "buried" else "R_star": s.R_star}
        write_csv(folder / "timeseries.csv", cols)
    if s.outline is not None:
        write_csv(folder / "outline.csv", s.outline)
    write_json(folder / "summary.json", {"cavitypde_version": __version__, "case": case.id, "model": s.name,
                                         "peak_P_star": s.peak_P_star, "peak_source": s.peak_source,
                                         "solver": {"status": s.status, "message": s.message}})


def write_comparison(folder: Path, case, cmp, *, gao=None, argv=None) -> None:
    """Every file of a comparison into ``folder`` (which exists)."""
    from cavitypde.plot import compare as pc

    p = case.params
    write_csv(folder / "errors.csv", cmp.error_columns())
    (folder / "errors.md").write_text(errors_markdown(cmp.errors, f"{case.id}: error table (reference "
                                                                  f"{cmp.reference})"), encoding="utf-8")
    write_csv(folder / "series.csv", cmp.on_grid())
    for n, s in cmp.series.items():
        if n not in ("pic", "gao"):
            write_run_folder(folder / "runs" / n, case, s)
    summary = {"cavitypde_version": __version__, "case": case.id, "geometry": case.geometry,
               "arguments": argv or {}, "parameters": p.to_dict(), "derived": p.derived(), **cmp.to_dict()}
    if gao is not None:
        write_gao(folder, gao)
        summary["gao2018"] = gao
    pc.series_figure(cmp, folder / "fig4_series.png")
    if case.geometry == "buried":
        pc.outline_compare_figure(cmp, folder / "fig6_outlines.png", L=p.L, t_c=p.t_c)
        pc.effective_radius_compare_figure(cmp, folder / "fig7_effective_radius.png", C_R=p.C_R)
    write_json(folder / "summary.json", summary)


def print_table(cmp) -> None:
    rn = "R_eff*" if cmp.geometry == "buried" else "R*"
    print(f"{cmp.case}: reference {cmp.reference}, window t* = {cmp.t_from:.3g}-{cmp.t_to:.3g}")
    print(f"{'model':>11} {rn + ' mean':>11} {rn + ' max':>11} {'peak P*':>9} {'ref':>9} {'rel.diff':>9} {'u* mean':>9}")
    for r in cmp.errors:
        print(f"{r['model']:>11} {_fmt(r['R_mean_rel_err']):>11} {_fmt(r['R_max_rel_err']):>11} "
              f"{_fmt(r['peak_P_star'], '.5g'):>9} {_fmt(r['peak_P_star_ref'], '.5g'):>9} "
              f"{_fmt(r['peak_P_rel_diff']):>9} {_fmt(r['u_mean_rel_err']):>9}")
    for note in cmp.notes:
        print(f"note: {note}")


# ----------------------------------------------------------------------------- validate-pic
def parse_cases(text: str) -> list[str]:
    """``"S1-S7,N1-N3,N12"`` -> ids (validated against the case library, order kept, no repeats)."""
    from cavitypde.cases import case_ids

    known = case_ids()
    out = []
    for item in [s.strip() for s in str(text).split(",") if s.strip()]:
        m = re.fullmatch(r"([A-Za-z]+)(\d+)-([A-Za-z]+)?(\d+)", item)
        if m and (m.group(3) in (None, m.group(1))):
            a, b = int(m.group(2)), int(m.group(4))
            if a > b:
                raise CavityInputError(f"--cases {item!r}: the range runs backwards: accepted e.g. S1-S7")
            ids = [f"{m.group(1)}{i}" for i in range(a, b + 1)]
        else:
            ids = [item]
        for cid in ids:
            if cid not in known:
                raise CavityInputError(f"--cases: unknown case {cid!r}: accepted {', '.join(known)} and ranges "
                                       "like S1-S7")
            if cid not in out:
                out.append(cid)
    if not out:
        raise CavityInputError(f"--cases {text!r} is empty: accepted e.g. {DEFAULT_CASES}")
    return out


def validate_models(case, transient: bool = False) -> list[str]:
    """The models of the validation job for a case (the transient leak-off only with ``transient``)."""
    if case.geometry == "buried":
        return ["asymmetric", "equivalent", "pic"] + (["gao"] if case.id == "N1" else [])
    return ["symmetric"] + (["transient"] if transient else []) + ["pic"]


def _job_args(args) -> dict:
    job = {"preset": args.preset, "cells": args.cells}
    if args.with_transient:
        job["with_transient"] = True
    return job


def _open_job(out: Path, job: dict) -> None:
    """Create or re-open the job folder ``out`` (its manifest must hold the same ``job`` arguments)."""
    import json

    check_out(out, merge=True)
    man = out / MANIFEST
    if out.is_dir() and any(out.iterdir()):
        if not man.is_file():
            raise CavityInputError(f"--out {str(out)!r} exists and is not a validate-pic job folder (no {MANIFEST}): "
                                   "accepted a new or empty folder, or an earlier job's folder")
        try:
            old = json.loads(man.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError):
            raise CavityInputError(f"--out {str(out)!r}: {MANIFEST} is unreadable: accepted a folder this "
                                   "command wrote") from None
        if old.get("job") != job:
            raise CavityInputError(f"--out {str(out)!r} holds a job with {_show(old.get('job'))}, not "
                                   f"{_show(job)}: continue it with those arguments or use another --out")
        return
    out.mkdir(parents=True, exist_ok=True)
    _write_atomic_json(man, {"cavitypde_version": __version__, "command": "validate-pic", "job": job})


def _show(job) -> str:
    if not isinstance(job, dict):
        return repr(job)
    return ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in job.items())


def _write_atomic_json(path: Path, data) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    write_json(tmp, data)
    os.replace(tmp, path)


def _write_atomic(path: Path, writer) -> None:
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    try:
        writer(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def case_complete(folder: Path) -> bool:
    """A case of the job is complete when its comparison folder holds summary.json (written last, the
    folder installed atomically)."""
    return (folder / "compare" / "summary.json").is_file()


def _series_of_done_case(folder: Path, case) -> "cp.Comparison":
    """The comparison of a complete case, read back from its folders (no solver runs)."""
    import json

    summ = json.loads((folder / "compare" / "summary.json").read_text(encoding="utf-8"))
    series = {}
    for n in summ.get("series", {}):
        if n == "pic":
            series[n] = cp.series_from_folder("pic", folder / "pic", geometry=case.geometry, case_id=case.id)
        elif n == "gao":
            series[n] = cp.experiment_series(case.params)[0]
        else:
            series[n] = cp.series_from_folder(n, folder / "compare" / "runs" / n, geometry=case.geometry,
                                              case_id=case.id)
    return cp.compare_series(series, case=case.id, geometry=case.geometry)


def run_validate(args) -> int:
    _check_pic_args(args)
    ids = parse_cases(args.cases)
    out = Path(args.out)
    job = _job_args(args)
    from cavitypde.cases import load_case
    from cavitypde.progress import Progress, is_quiet

    cases = [load_case(c) for c in ids]
    todo = [c for c in cases if not case_complete(out / c.id)]
    for c in todo:  # set-up errors (e.g. --cells out of range) before any work
        cp.pic_setup(c.params, preset=args.preset, cells=args.cells)
    _open_job(out, job)
    cmd = f"cavitypde validate-pic --cases {args.cases} --out {args.out}" + (
        f" --cells {args.cells}" if args.cells is not None else "") + (
        f" --preset {args.preset}" if args.preset != "default" else "") + (
        " --with-transient" if args.with_transient else "")
    comparisons, done_before, ran = [], [], []
    try:
        with Progress(len(cases), "validate-pic", "case", min_interval=0.0) as bar:
            for case in cases:
                folder = out / case.id
                if case_complete(folder):
                    comparisons.append(_series_of_done_case(folder, case))
                    done_before.append(case.id)
                else:
                    folder.mkdir(parents=True, exist_ok=True)
                    comparisons.append(_run_case(folder, case, args, progress=not is_quiet(), resume_command=cmd))
                    ran.append(case.id)
                bar.step(note=case.id)
    except BaseException as exc:
        from cavitypde.cli.main import Terminated

        if isinstance(exc, (KeyboardInterrupt, Terminated)):
            print(f"cavitypde validate-pic: stopped; {len(ran) + len(done_before)} of {len(cases)} cases complete "
                  f"in {out}. Continue with: {cmd}", file=sys.stderr)
        raise
    _write_job_tables(out, cases, comparisons, job)
    print(errors_markdown([r for c in comparisons for r in c.errors], "ODE vs particle solver"))
    print(f"{len(ran)} case(s) run, {len(done_before)} already complete -> {out}")
    failed = [c.case for c in comparisons for s in c.series.values() if s.status == -1]
    if failed:
        print(f"cavitypde validate-pic: solver failure in case(s) {', '.join(dict.fromkeys(failed))} (see their "
              "summary.json)", file=sys.stderr)
        return 3
    return 0


def _run_case(folder: Path, case, args, *, progress: bool, resume_command: str | None = None):
    """One case of the job: the particle run in folder/pic (resumed if interrupted), the ODE models, the
    comparison installed atomically as folder/compare."""
    models = validate_models(case, args.with_transient)
    pic_dir = folder / "pic"
    if cp.pic_state(pic_dir) != "complete":
        bar = cp._bar(case.params, f"{case.id} pic", progress)
        try:
            cp.ensure_pic(cp.pic_setup(case.params, preset=args.preset, cells=args.cells), pic_dir, progress=bar,
                          label=f"{case.id} pic", case=case, resume_command=resume_command)
        finally:
            if bar is not None:
                bar.close()
    cmp = cp.compare_case(case, models, pic_dir=pic_dir, progress=progress)
    gao = gao_tables(cmp, case.params) if "gao" in cmp.series else None
    with atomic_dir(folder / "compare", overwrite=True) as tmp:
        write_comparison(tmp, case, cmp, gao=gao, argv={"models": models, "preset": args.preset, "cells": args.cells})
    return cmp


def _write_job_tables(out: Path, cases, comparisons, job) -> None:
    from cavitypde.plot import compare as pc

    rows = [r for c in comparisons for r in c.errors]
    cols = {k: [r[k] for r in rows] for k in cp.ERROR_KEYS}
    _write_atomic(out / "errors.csv", lambda p: write_csv(p, cols))
    _write_atomic(out / "errors.md", lambda p: p.write_text(errors_markdown(rows, "ODE vs particle solver (validate-pic)"),
                                                             encoding="utf-8"))
    report = {"cavitypde_version": __version__, "job": job, "cases": [c.id for c in cases],
              "comparisons": {c.case: c.to_dict() for c in comparisons}}
    n1 = next((c for c in comparisons if c.case == "N1" and "gao" in c.series), None)
    if n1 is not None:
        p = next(c.params for c in cases if c.id == "N1")
        gao = gao_tables(n1, p)
        tmp = out / f".gao-{os.getpid()}"
        tmp.mkdir(exist_ok=True)
        write_gao(tmp, gao)
        for f in ("gao_errors.csv", "gao_errors.md"):
            os.replace(tmp / f, out / f)
        tmp.rmdir()
        report["gao2018"] = gao
    sym = [c for c in comparisons if c.geometry == "symmetric"]
    bur = [c for c in comparisons if c.geometry == "buried"]
    for name, group in (("symmetric_R_star.png", sym), ("buried_R_eff_star.png", bur)):
        if group:
            _write_atomic(out / name, lambda p, g=group: pc.matrix_figure(g, p))
    _write_atomic_json(out / "summary.json", report)
