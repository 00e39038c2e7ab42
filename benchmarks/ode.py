"""Benchmark of the symmetric closed model: one case, and a batch of 10,000 random cases.

Usage::

    .venv/bin/python benchmarks/ode.py [--n-batch 10000] [--fp-budget 60] [--write]

Measures, in one run (rtol 1e-6 everywhere, t* from 0 to 1):

* one case, :func:`cavitypde.model.symmetric.solve` on S1 (LSODA, both formulations; best, median wall
  and median CPU time of 100 runs), and the best of 20 runs of each of S1-S7; and, as the floor the
  segment driver adds to, the bare public LSODA stepping of the same S1 right-hand side
  (``solver.step()`` and ``solver.dense_output()`` only, nothing recorded);
* the batch: :func:`cavitypde.model.batch.solve_batch` (vectorised Rosenbrock ROS4) on ``--n-batch``
  random cases within the ranges of Tables 2-3 (Q_E log-uniform in 5.6e4-4.48e6 J/m/s, R_m0 uniform
  in 30-96 mm, d_p log-uniform in 50-1000 um; Ergun, adiabatic, ambient Re* density; 16 output times);
  wall time (best of 3) and cases/s, with its largest deviation from ``symmetric.solve`` at rtol 1e-10
  on 20 of the cases;
* the reference: a plain loop of ``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-6) whose right-hand side
  takes u_l from the paper's fixed-point iteration (:func:`cavitypde.model.leakoff.ergun_314_fixed_point`,
  converged to ``--fp-tol``).  It is too slow to run on all cases: random cases of the same sample are
  run until ``--fp-budget`` seconds have passed, and the mean time per case is extrapolated to the
  batch size (the standard error of that mean is printed).  The same is done, on 200 cases, for a loop
  of ``symmetric.solve`` (closed-form leak-off).

``--write`` replaces the ``## ode`` section of ``benchmarks/RESULTS.md`` (other sections kept).
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import LSODA, solve_ivp

from cavitypde.cases import load_case
from cavitypde.model import leakoff, symmetric
from cavitypde.model.batch import BatchInputs, solve_batch
from cavitypde.params import Params

RTOL = 1e-6
#: The measurement behind the removal of the private LSODA shim (written into RESULTS.md with each run).
HISTORY = (
    "Removal of `model/_fast_ivp.py` (it read LSODA's private work arrays and imported "
    "`scipy.integrate._ivp.lsoda`). Measured 2026-12-15 on this machine, S1 at rtol 1e-6, best of 100, "
    "alternating runs in separate processes of the code before (commit 1eeed6b, `_fast_ivp` + float-only "
    "right-hand side) and after (the public segment driver + the kernels, exact Jacobian): at 07:47 UTC "
    "(load average 1.9) before 10.5 / 10.8 ms, after 22.2 / 21.8 ms (median CPU 12.7 / 12.7 against "
    "24.7 / 25.1 ms); at 07:12 UTC (load 5) before 24.1 / 23.8 / 27.1 ms, after 46.7 / 47.1 / 63.5 ms. "
    "The same S1 run took 3.2 ms before on 2026-12-14 (a faster moment of the shared machine). The gain "
    "of the shim is about 2x on one case: not large, and irrelevant next to the batch integrator for many "
    "cases, so it was removed. The driver's cost above the bare public stepping (the floor row) is the "
    "dense output evaluated at the output times and the extrema, event and critical-time refinement.")
T_OUT = np.geomspace(1e-3, 1.0, 16)
RANGES = {"Q_E": (5.6e4, 4.48e6), "R_m0": (0.030, 0.096), "d_p": (50e-6, 1e-3)}


def machine():
    model = platform.processor() or "unknown"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        m = re.search(r"Model name:\s*(.+)", out)
        model = m.group(1).strip() if m else model
    except (OSError, subprocess.CalledProcessError):
        pass
    return model, os.cpu_count()


def sample(n, seed=2026):
    """n random (Q_E, R_m0, d_p) within the ranges of Tables 2-3."""
    rng = np.random.default_rng(seed)
    lo, hi = RANGES["Q_E"]
    Q = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
    L = rng.uniform(*RANGES["R_m0"], n)
    lo, hi = RANGES["d_p"]
    d = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
    return Q, L, d


def timed(f, repeat):
    """(median wall, best wall, median CPU time of this process) of ``repeat`` calls [s]."""
    ts, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        f()
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(ts)), float(np.min(ts)), float(np.median(cpu))


def rhs_fixed_point(t, y, p: Params, Q: float, fp_tol: float):
    """``symmetric.rhs_dimensional`` with u_l from the paper's fixed-point iteration of eq. 3.14."""
    def law(R, R_m, P):
        u, _ = leakoff.ergun_314_fixed_point(np.array([R]), np.array([R_m]), np.array([P]), p.P0, p.K_KC, p.mu_g,
                                             p.rho_g0, p.d_p, p.alpha_g, tol=fp_tol)
        return float(u[0])
    return symmetric.rhs_dimensional(t, y, p, Q, leak=law)


def solve_fixed_point(p: Params, fp_tol: float):
    """One case, t* in [0, 1], the plain way: solve_ivp (LSODA) over the fixed-point leak-off."""
    scale = np.array([p.L, p.L / p.t_c, p.P0])
    sol = solve_ivp(rhs_fixed_point, (0.0, p.t_c), [p.R0, 0.0, p.P0], method="LSODA", t_eval=T_OUT * p.t_c,
                    rtol=RTOL, atol=1e-12 * scale, args=(p, p.Q_E, fp_tol))
    return sol


def loop_time(params, run, budget, max_cases):
    """Mean and standard error of the time per case over random cases, within ``budget`` seconds."""
    ts = []
    t_start = time.perf_counter()
    for p in params[:max_cases]:
        t0 = time.perf_counter()
        run(p)
        ts.append(time.perf_counter() - t0)
        if time.perf_counter() - t_start > budget:
            break
    ts = np.array(ts)
    return ts.mean(), ts.std(ddof=1) / math.sqrt(ts.size) if ts.size > 1 else float("nan"), ts.size


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-batch", type=int, default=10_000)
    ap.add_argument("--fp-budget", type=float, default=60.0, help="seconds for the fixed-point loop subset")
    ap.add_argument("--fp-tol", type=float, default=1e-12, help="relative tolerance of the fixed-point iteration")
    ap.add_argument("--write", action="store_true", help="write the ## ode section of benchmarks/RESULTS.md")
    args = ap.parse_args(argv)
    model, cores = machine()
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = []

    def say(s=""):
        print(s, flush=True)
        lines.append(s)

    # ---------------------------------------------------------------- one case
    single = {}
    for form in ("dimensional", "dimensionless"):
        p = load_case("S1", rtol=RTOL).params
        symmetric.solve(p, formulation=form)
        single[form] = timed(lambda: symmetric.solve(p, formulation=form), 100)
    p = load_case("S1", rtol=RTOL).params
    make_fun, make_jac, y0, scale, _, _ = symmetric.system(p, "dimensional", None)

    def bare():
        s = LSODA(make_fun(1.0), 0.0, y0, p.t_c, rtol=RTOL, atol=p.atol * scale, jac=make_jac(1.0))
        while s.status == "running":
            s.step()
            s.dense_output()

    bare_t = timed(bare, 100)
    per_case = []
    for i in range(1, 8):
        p = load_case(f"S{i}", rtol=RTOL).params
        per_case.append(timed(lambda: symmetric.solve(p), 20))
    # ---------------------------------------------------------------- batch
    Q, L, d = sample(args.n_batch)
    c = BatchInputs.from_arrays(Q, L, d)
    solve_batch(c.take(slice(0, 100)), T_OUT, RTOL)
    walls, cpus = [], []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        res = solve_batch(c, T_OUT, RTOL)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    wall = min(walls)
    params = [Params(Q_E=float(q), R_m0=float(l), d_p=float(dd), rtol=RTOL) for q, l, dd in zip(Q, L, d)]
    rng = np.random.default_rng(7)
    order = rng.permutation(args.n_batch)
    check = order[:20]
    errs = []
    for i in check:
        ref = symmetric.solve(params[i].replace(rtol=1e-10, atol=1e-14, n_out=3), formulation="dimensionless")
        errs.append(max(abs(res.R_star[i, -1] / ref.R_star[-1] - 1), abs(res.P_star[i, -1] / ref.P_star[-1] - 1)))
    # ---------------------------------------------------------------- reference loops
    shuffled = [params[i] for i in order]
    cf_mean, cf_se, cf_n = loop_time(shuffled, lambda p: symmetric.solve(p), 1e9, 200)
    fp_mean, fp_se, fp_n = loop_time(shuffled, lambda p: solve_fixed_point(p, args.fp_tol), args.fp_budget, 10**6)
    n = args.n_batch
    fp_total, cf_total = fp_mean * n, cf_mean * n

    load = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    say(f"`benchmarks/ode.py` on {model}, {cores} cores, {now}; numpy {np.__version__}, scipy {scipy.__version__}; "
        f"load average at the end {load} (the machine is shared: other jobs inflate the times).")
    say("All at rtol 1e-6, t* from 0 to 1 (Ergun, adiabatic, ambient Re* density).")
    say("")
    say("| what | figure |")
    say("|---|---|")
    for form, label in (("dimensional", "one case, S1, `symmetric.solve` dimensional (LSODA)"),
                        ("dimensionless", "one case, S1, dimensionless formulation")):
        w, b, cpu = single[form]
        say(f"| {label} | {b*1e3:.2f} ms best of 100 ({w*1e3:.2f} ms median wall, {cpu*1e3:.2f} ms median CPU) |")
    w, b, cpu = bare_t
    say(f"| floor: bare LSODA stepping of S1 (step + dense_output, public API) | {b*1e3:.2f} ms best of 100 "
        f"({w*1e3:.2f} ms median wall, {cpu*1e3:.2f} ms median CPU) |")
    best7 = [x[1] for x in per_case]
    say(f"| one case, S1-S7 (default dimensional), best of 20 each | median {np.median(best7)*1e3:.2f} ms, "
        f"max {max(best7)*1e3:.2f} ms (medians of the runs: {np.median([x[0] for x in per_case])*1e3:.2f} ms) |")
    say(f"| batch of {n} random cases, `solve_batch` (vectorised ROS4, 1 process) | {wall:.2f} s best of 3 "
        f"({', '.join(f'{w:.2f}' for w in walls)}; CPU {min(cpus):.2f} s) |")
    say(f"| batch throughput | {n / wall:,.0f} cases/s ({wall / n * 1e6:.0f} us per case) |")
    say(f"| batch steps per case: mean / max; rejected mean | {res.n_steps.mean():.0f} / {res.n_steps.max()} ; "
        f"{res.n_rejected.mean():.1f} ({res.message}) |")
    say(f"| batch vs `symmetric.solve` at rtol 1e-10, 20 cases, R* and P* at t* = 1 | max rel. deviation {max(errs):.1e} |")
    say(f"| loop of `symmetric.solve` (closed-form 3.14), {cf_n} cases timed | {cf_mean*1e3:.2f} +- {cf_se*1e3:.2f} ms "
        f"per case -> {cf_total:.1f} s extrapolated to {n} |")
    say(f"| loop of `solve_ivp` over the fixed-point 3.14 (tol {args.fp_tol:g}), {fp_n} random cases timed "
        f"in {args.fp_budget:g} s | {fp_mean:.2f} +- {fp_se:.2f} s per case -> {fp_total:,.0f} s extrapolated to {n} |")
    say(f"| **ratio** fixed-point loop / batch | **{fp_total / wall:,.0f}x** |")
    say(f"| ratio closed-form loop / batch | {cf_total / wall:,.0f}x |")
    say("")
    say(f"Targets: one case < 5 ms: {'met' if single['dimensional'][1] < 5e-3 else 'NOT met'} on the best of 100 "
        f"(S1; S1-S7 max {max(best7)*1e3:.2f} ms), {'met' if single['dimensional'][0] < 5e-3 else 'NOT met'} "
        f"on the median wall under this load; "
        f"10,000-case batch < 10 s: {'met' if wall < 10 else 'NOT met'}.")
    say("")
    say("Notes. The batch is vectorised across cases in numpy (one process): every case has its own t and h, "
        "each iteration advances all unfinished cases by one ROS4 step (3 right-hand sides, an analytic "
        "Jacobian, one 3x3 elimination per case), and finished cases are compacted out. A step of 10^4 "
        "cases costs ~2-3 ms, so the batch takes about (max steps per case) x 2-3 ms; two processes would at "
        "best halve a figure that is already ~10x under target, so they are not used. The fixed-point "
        f"loop was timed on {fp_n} random cases of the same sample (run until the {args.fp_budget:g} s "
        "budget was spent) and extrapolated linearly to the batch size; its cost per case varies 20-fold "
        "with d_p (the iteration contracts by b|u|/(1+b|u|) per sweep), hence the quoted standard error. "
        "The closed-form loop was timed on 200 cases and extrapolated the same way. The single-case "
        "times are wall-clock on a shared machine (see the load average): the best of N is the figure "
        "least affected by other jobs (as the timeit documentation recommends), the median shows the load.")
    say("")
    say(HISTORY)
    if args.write:
        write_section("\n".join(lines))


def write_section(body: str):
    path = Path(__file__).resolve().parent / "RESULTS.md"
    text = path.read_text() if path.exists() else "# Benchmark results\n"
    section = f"## ode\n\n{body}\n"
    pat = re.compile(r"^## ode\n.*?(?=^## |\Z)", re.S | re.M)
    if pat.search(text):
        text = pat.sub(lambda m: section + "\n", text, count=1)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text.rstrip("\n") + "\n")


if __name__ == "__main__":
    main()
