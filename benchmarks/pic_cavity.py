"""Benchmark (and acceptance run) of the particle solver on a cavity case: S4 to t* = 1.

Usage::

    nice -n 10 .venv/bin/python benchmarks/pic_cavity.py [--case S4] [--cells N] [--t-end TSTAR]
        [--parcels-per-cell X] [--paper-steps 100] [--out FILE.json] [--columns FILE.csv] [--write]

Runs ``CavityRun(setup_case(case))`` at the default preset to ``--t-end`` (default the case's t_end*)
and reports

* the wall time, gas steps, DEM sub-steps, parcels and parcel-steps/s (N x DEM sub-steps / wall time);
* the share of the gas step, the DEM sub-steps, the mapping (stencil, deposition, alpha_g), the cavity
  measurement and the rest of the coupled step (drag exchange, sources, interpolation, budget);
* the acceptance table: R* of the particle solver and of the closed model (``cavitypde.model.solve``,
  the case's own closed model) at t* = 0.1 ... 1, their relative error, P* and peak P*;
* the paper preset (1.6 m, 400 x 400) **extrapolated**: ``--paper-steps`` gas steps of the 400 x 400
  grid with the injection are timed (gas only, the bed template of the paper's parcels would take
  hours to settle here), and the DEM cost is the measured cost per parcel-sub-step times the paper's
  parcel count and sub-steps (parcels of the 2 mm lattice: (r_default/r_paper)^2 times more parcels,
  sub-steps r_default/r_paper times more); the gas steps are those of the default run (the same 4 mm
  cells and CFL).

``--write`` replaces the ``## pic cavity`` section of ``benchmarks/RESULTS.md``; ``--out`` writes the
numbers as JSON.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import re
import time
from pathlib import Path

import numpy as np


class Timer:
    """Accumulates the wall time of a wrapped callable."""

    def __init__(self, fn):
        self.fn, self.total, self.calls = fn, 0.0, 0

    def __call__(self, *a, **k):
        t0 = time.perf_counter()
        try:
            return self.fn(*a, **k)
        finally:
            self.total += time.perf_counter() - t0
            self.calls += 1


def run_case(case, cells, t_end_star, columns=None, **setup_kw):
    from cavitypde.cases import load_case
    from cavitypde.model import solve
    from cavitypde.pic.cavity import CavityRun, setup_case

    p = load_case(case).params
    t0 = time.perf_counter()
    setup = setup_case(p, cells=cells, t_end_star=t_end_star, **setup_kw)
    run = CavityRun(setup)
    t_init = time.perf_counter() - t0
    st = run.stepper
    timers = {"gas": Timer(st.gas.step), "dem": Timer(st.dem.substep), "mapping": Timer(st._deposit),
              "measure": Timer(run._measure)}
    st.gas.step, st.dem.substep, st._deposit, run._measure = (timers["gas"], timers["dem"], timers["mapping"],
                                                               timers["measure"])
    t0, c0 = time.perf_counter(), time.process_time()
    while not run.done:
        run.advance()
        r = run._rows[-1]
        print(f"t* = {run.t / p.t_c:.3f}  steps {run.n_steps}  R* = {r['R_eff'] / p.L:.4f}  "
              f"P* = {r['P_c'] / p.P0:.3f}  wall {time.perf_counter() - t0:.0f} s", flush=True)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    res = run.result()
    if columns:
        import csv

        cols = res.columns()
        with open(columns, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(list(cols))
            for row in zip(*cols.values()):
                w.writerow([repr(float(v)) for v in row])
    model = "symmetric" if setup.geometry == "symmetric" else "asymmetric"
    ode = solve(p.replace(t_end_star=setup.t_end / p.t_c), model)
    table = []
    for ts in np.round(np.arange(0.1, setup.t_end / p.t_c + 1e-9, 0.1), 10):
        k = int(np.argmin(np.abs(res.t_star - ts)))
        Ro = float(np.interp(res.t_star[k], ode.t_star, ode.R_star))
        table.append({"t_star": float(res.t_star[k]), "R_star_pic": float(res.R_star[k]), "R_star_ode": Ro,
                      "rel_err": float(res.R_star[k] / Ro - 1), "P_star_pic": float(res.P_star[k]),
                      "P_star_ode": float(np.interp(res.t_star[k], ode.t_star, ode.P_star))})
    n_sub = st.n_substeps
    N = run.n_parcels0
    shares = {k: v.total / wall for k, v in timers.items()}
    shares["coupling_rest"] = 1.0 - sum(shares.values())
    return {"case": case, "cells": setup.gas.nx, "cell_m": setup.gas.dx, "domain_m": setup.gas.lx,
            "parcels": N, "parcel_radius_m": setup.packing.r, "template": [setup.packing.nx, setup.packing.ny],
            "t_end_star": setup.t_end / p.t_c, "wall_s": wall, "cpu_s": cpu, "init_s": t_init, "steps": run.n_steps,
            "substeps": n_sub, "parcel_steps_per_s": N * n_sub / wall, "shares": shares,
            "status": res.status, "message": res.message, "peak_P_star_pic": res.peak_P_star,
            "peak_P_star_ode": ode.peak_P_star, "t_peak_star_pic": res.extrema["t_P_max_s"] / p.t_c,
            "table": table, "mass_residual_max_kg_m": float(np.max(np.abs(res.budget.get("mass_residual_kg_m", [0])))),
            "energy_residual_end_J_m": float(res.budget.get("energy_residual_J_m", [math.nan])[-1]),
            "injected_energy_end_J_m": float(res.budget.get("injected_energy_J_m", [math.nan])[-1]),
            "dem_substep_s": timers["dem"].total / max(timers["dem"].calls, 1)}


def paper_estimate(out, case, steps):
    """Gas-only timing of the paper grid and the extrapolated DEM cost (module docstring)."""
    from cavitypde.cases import load_case
    from cavitypde.pic.cavity import PAPER_PITCH, _pitch_radius
    from cavitypde.pic.gas import GasStepper, conserved
    from cavitypde.pic.params import GasParams

    p = load_case(case).params
    g = GasParams(nx=400, ny=400, Q_E=p.Q_E, t_inj=p.t_injection)
    st = GasStepper(g)
    W = np.zeros((4, 400, 400))
    W[0], W[3] = p.rho_g0, p.P0
    U = conserved(W, st.alpha, g.gamma)
    t, t0 = 0.0, time.perf_counter()
    for _ in range(steps):
        dt = st.max_dt(U)
        U = st.step(U, dt, t)
        t += dt
    gas_step = (time.perf_counter() - t0) / steps
    ratio = out["parcel_radius_m"] / _pitch_radius(PAPER_PITCH)
    n_paper = out["parcels"] * ratio**2
    sub_paper = out["substeps"] * ratio
    dem = n_paper * sub_paper / out["parcel_steps_per_s"]
    gas = gas_step * out["steps"]
    return {"gas_step_s_400x400": gas_step, "gas_steps": out["steps"], "gas_s": gas, "parcels": n_paper,
            "substeps": sub_paper, "dem_s": dem, "total_s": gas + dem, "timed_steps": steps}


def write_results(out, paper):
    path = Path(__file__).resolve().parent / "RESULTS.md"
    text = path.read_text() if path.exists() else ""
    sh = out["shares"]
    load = os.getloadavg()
    rows = "\n".join(f"| {r['t_star']:.1f} | {r['R_star_pic']:.4f} | {r['R_star_ode']:.4f} | {r['rel_err']:+.3f} | "
                     f"{r['P_star_pic']:.3f} | {r['P_star_ode']:.3f} |" for r in out["table"])
    sec = f"""## pic cavity

`benchmarks/pic_cavity.py --case {out['case']}` ({datetime.date.today().isoformat()}, {platform.machine()},
{os.cpu_count()} cores shared with other jobs, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} at the end,
numba {'on' if _numba() else 'off'}).

Default preset: {out['cells']} x {out['cells']} cells of {out['cell_m'] * 1e3:.3g} mm on {out['domain_m']:.3g} m,
{out['parcels']} parcels (mean collision radius {out['parcel_radius_m'] * 1e3:.3g} mm, template
{out['template'][0]} x {out['template'][1]}), to t* = {out['t_end_star']:.3g}:

| wall time | CPU time | set-up (bed from cache) | gas steps | DEM sub-steps | parcel-steps/s | gas | DEM | mapping | measurement | rest of the coupled step |
|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|
| {out['wall_s']:.0f} s | {out.get('cpu_s', math.nan):.0f} s | {out['init_s']:.1f} s | {out['steps']} | {out['substeps']} | {out['parcel_steps_per_s']:.3g} | {sh['gas']:.0%} | {sh['dem']:.0%} | {sh['mapping']:.0%} | {sh['measure']:.0%} | {sh['coupling_rest']:.0%} |

Paper preset (400 x 400 on 1.6 m, parcels of the 2 mm lattice), **extrapolated** from {paper['timed_steps']}
timed gas steps of the 400 x 400 grid ({paper['gas_step_s_400x400'] * 1e3:.0f} ms a step) times the
default run's {paper['gas_steps']} steps, and the default run's cost per parcel-sub-step times
{paper['parcels']:.0f} parcels x {paper['substeps']:.0f} sub-steps: gas {paper['gas_s'] / 60:.0f} min + DEM
{paper['dem_s'] / 60:.0f} min = **{paper['total_s'] / 60:.0f} min** (not run: settling the paper's
template would itself take hours here).

Acceptance (S4, default preset; closed model = `cavitypde.model.solve(params, "symmetric")`):
peak P* {out['peak_P_star_pic']:.3f} (PIC, at t* = {out['t_peak_star_pic']:.3f}) vs {out['peak_P_star_ode']:.3f} (closed model).

| t* | R* PIC | R* closed model | rel. error | P* PIC | P* closed model |
|---:|---:|---:|---:|---:|---:|
{rows}

Mass budget: max |residual| {out['mass_residual_max_kg_m']:.2g} kg/m; energy residual at the end
{out['energy_residual_end_J_m']:.3g} J/m of {out['injected_energy_end_J_m']:.4g} J/m injected.
"""
    if "## pic cavity" in text:
        text = re.sub(r"## pic cavity\n.*?(?=\n## |\Z)", sec.rstrip("\n") + "\n", text, flags=re.S)
    else:
        text = text.rstrip("\n") + "\n\n" + sec
    path.write_text(text)


def _numba():
    from cavitypde.pic import _compiled

    return _compiled.use_compiled()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="S4")
    ap.add_argument("--cells", type=int, default=None)
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--paper-steps", type=int, default=100)
    ap.add_argument("--out", default=None)
    ap.add_argument("--columns", default=None, help="write the result's timeseries columns to this CSV")
    ap.add_argument("--parcels-per-cell", type=float, default=None)
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    kw = {} if a.parcels_per_cell is None else {"parcels_per_cell": a.parcels_per_cell}
    out = run_case(a.case, a.cells, a.t_end, columns=a.columns, **kw)
    paper = paper_estimate(out, a.case, a.paper_steps) if a.paper_steps > 0 else None
    out["paper_extrapolated"] = paper
    print(json.dumps(out, indent=1, default=float))
    if a.out:
        Path(a.out).write_text(json.dumps(out, indent=1, default=float))
    if a.write and paper is not None:
        write_results(out, paper)


if __name__ == "__main__":
    main()
