"""Diagnostic of the S4 gap (issue 11): the ring's inertia, and the restitution coefficient.

Usage::

    nice -n 10 .venv/bin/python benchmarks/s4_ring_inertia.py [--case S4] [--pic DIR] [--n-list 1,M,0]
    nice -n 10 .venv/bin/python benchmarks/s4_ring_inertia.py --restitution 0.5,0.9,0.99 [--pic DIR]

**Ring inertia** (default mode).  The closed model's radius equation 3.4 assumes the incompressible
ring's potential flow, u(r) = R' R/r.  With a general profile u(r) = R' (R/r)^n the ring's kinetic
energy is ``(1/2) I(R) R'^2``, ``I = 2 pi rho_s R^2 g_n(R_m/R)``, and Lagrange's equation
``d/dt(I R') - (1/2) I'(R) R'^2 = 2 pi R (P - P0)`` replaces 3.4
(:func:`cavitypde.model.kernels.radius_acceleration` with ``n``; ``symmetric.solve(p,
ring_exponent=n)``); pressure (3.7) and leak-off (3.14) are the model's own.  n = 1 is the paper's, n = 0
a rigid shell (the ring's whole mass moving at R').

1. The particle run: ``CavityRun(setup_case(S4))`` (default preset) to t* = 1, or read back from
   ``--pic DIR`` (the files this script writes there: ``timeseries.csv``, the run's columns, and
   ``profile.csv``).  At every output time the parcels' radial velocity v_r = v.(x - x_I)/|x - x_I|
   is averaged in ``--bins`` equal radial bins across the ring (from the cavity radius R_eff to the
   ring's effective outer radius; bins with < 3 parcels dropped), and ``ln v_r = ln A - n ln r`` is
   fitted by least squares over the bins with v_r > 0 (``n_fit``).  A second, independent estimate:
   ``n_energy``, the n whose inertia gives the parcels' radial kinetic energy sum (1/2) M v_r^2 at the
   measured R_eff, dR_eff/dt (with the particle bed's own mass per area in place of rho_s).
2. The closed model with n = 1, the fitted n (mean of n_fit over t* in [0.05, 0.5]), and n = 0; R*
   and its error against the particle run at t* = 0.1 ... 1.

**Restitution** (``--restitution E1,E2,...``): S4 to t* = 0.3 (``setup_case(S4, t_end_star=0.3)``, the
friction study's set-up of docs/pic.md) with the DEM restitution replaced
(``dataclasses.replace(setup, dem=dataclasses.replace(setup.dem, restitution=e))``), R* at t* = 0.1,
0.2, 0.3 and the closed model's.  Each run ~1 min at load 1.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import time
from pathlib import Path

import numpy as np

T_TABLE = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
FIT_WINDOW = (0.05, 0.5)


# ----------------------------------------------------------------------------- the profile
def radial_profile(x, v, M, centre, R_in, R_out, bins):
    """Bin-mean radial velocity of the parcels between R_in and R_out [m].

    Returns (r_mid [m], v_r [m/s], count) of the bins with at least 3 parcels."""
    d = x - np.asarray(centre)[None, :]
    r = np.hypot(d[:, 0], d[:, 1])
    vr = np.sum(v * d, axis=1) / np.maximum(r, 1e-300)
    edges = np.linspace(R_in, R_out, bins + 1)
    k = np.digitize(r, edges) - 1
    out = []
    for b in range(bins):
        sel = k == b
        if np.count_nonzero(sel) >= 3:
            out.append((0.5 * (edges[b] + edges[b + 1]), float(np.mean(vr[sel])), int(np.count_nonzero(sel))))
    return np.array(out).reshape(-1, 3)


def fit_exponent(r_mid, v_r):
    """n and its standard error from ``ln v_r = ln A - n ln r`` over the bins with v_r > 0."""
    ok = v_r > 0
    if np.count_nonzero(ok) < 3:
        return math.nan, math.nan
    X = np.log(r_mid[ok])
    Y = np.log(v_r[ok])
    A = np.vstack([np.ones_like(X), X]).T
    coef, res, *_ = np.linalg.lstsq(A, Y, rcond=None)
    dof = len(X) - 2
    s2 = float(res[0]) / dof if res.size and dof > 0 else 0.0
    cov = s2 * np.linalg.inv(A.T @ A)
    return -float(coef[1]), float(math.sqrt(cov[1, 1]))


def energy_exponent(g_target, R, ring2):
    """The n in [0, 3] with ``g_n(R) = g_target`` (g decreases with n), or nan outside."""
    from scipy.optimize import brentq

    from cavitypde.model.kernels import ring_profile_factors

    f = lambda n: ring_profile_factors(float(R), float(ring2), n)[0] - g_target
    if not (f(0.0) >= 0.0 >= f(3.0)):
        return math.nan
    return float(brentq(f, 0.0, 3.0, xtol=1e-10))


def run_pic(params, out: Path, bins: int):
    """The particle run with the profile at every output time; writes timeseries.csv, profile.csv."""
    from cavitypde.io.output import write_csv
    from cavitypde.pic.cavity import CavityRun, setup_case

    setup = setup_case(params)
    t0 = time.perf_counter()
    run = CavityRun(setup)
    st = run.stepper
    d = setup.parcel.depth
    ring2 = params.R_m0 ** 2 - params.R0 ** 2
    rows = []

    def record():
        rs = run.result()
        c = rs.columns()
        R, V, Ro = c["R_cavity_m"][-1], c["Rdot_cavity_m_s"][-1], c["R_outer_m"][-1]
        snap = run.snapshot()
        M = st.p.M
        prof = radial_profile(snap["x_p"], snap["v_p"], M, setup.centre, R, Ro, bins)
        n_fit, n_se = fit_exponent(prof[:, 0], prof[:, 1]) if len(prof) else (math.nan, math.nan)
        dx = snap["x_p"] - np.asarray(setup.centre)[None, :]
        rr = np.hypot(dx[:, 0], dx[:, 1])
        vr = np.sum(snap["v_p"] * dx, axis=1) / rr
        ke_r = 0.5 * float(np.sum(M * vr * vr)) / d
        ke = 0.5 * float(np.sum(M * np.sum(snap["v_p"] ** 2, axis=1))) / d
        rho_bed = float(np.sum(M)) / d / (math.pi * ring2)
        g_eff = ke_r / (math.pi * rho_bed * R * R * V * V) if V > 0 else math.nan
        n_en = energy_exponent(g_eff, R, ring2) if math.isfinite(g_eff) else math.nan
        ratio = prof[0, 1] / prof[-1, 1] if len(prof) >= 2 and prof[-1, 1] > 0 else math.nan
        rows.append({"t_star": run.t / params.t_c, "R_eff_m": R, "Rdot_m_s": V, "R_outer_m": Ro, "n_fit": n_fit,
                     "n_fit_se": n_se, "n_energy": n_en, "v_inner_over_outer": ratio, "ke_radial_J_m": ke_r,
                     "ke_J_m": ke, "rho_bed_kg_m3": rho_bed, "bins": len(prof)})

    record()
    while not run.done:
        if run.advance():
            record()
    wall = time.perf_counter() - t0
    res = run.result()
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "timeseries.csv", res.columns())
    write_csv(out / "profile.csv", {k: np.array([r[k] for r in rows]) for k in rows[0]})
    (out / "run.txt").write_text(f"{params.name if hasattr(params, 'name') else ''} status {res.status} "
                                 f"wall {wall:.1f} s steps {run.n_steps} parcels {run.n_parcels0}\n")
    print(f"particle run: {wall:.1f} s wall, {run.n_steps} coupled steps, {run.n_parcels0} parcels -> {out}")


def read_csv(path: Path) -> dict:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) if r[k] not in ("", "nan") else math.nan for r in rows]) for k in rows[0]}


def closed_R_star(params, n, t_star):
    from cavitypde.model import symmetric

    r = symmetric.solve(params, ring_exponent=float(n))
    if r.status != 0:
        raise RuntimeError(f"closed model n = {n}: {r.message}")
    return np.interp(t_star, r.t / params.t_c, r.R / params.L)


# ----------------------------------------------------------------------------- modes
def ring_inertia(args, params):
    out = Path(args.pic)
    if not (out / "profile.csv").exists():
        run_pic(params, out, args.bins)
    ts = read_csv(out / "timeseries.csv")
    prof = read_csv(out / "profile.csv")
    t_pic, R_pic = ts["t_star"], ts["R_star"]
    print("\nPIC radial velocity profile u(r) ~ r^-n across the ring (bins from R_eff to R_outer)")
    print("| t* | R_eff [mm] | dR/dt [m/s] | n_fit (+- se) | n_energy | v_inner/v_outer | KE_r / KE |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for k, t in enumerate(prof["t_star"]):
        if any(abs(t - s) < 1e-6 for s in (0.02, 0.04, 0.06, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0)):
            print(f"| {t:.2f} | {1e3 * prof['R_eff_m'][k]:.2f} | {prof['Rdot_m_s'][k]:.3f} | "
                  f"{prof['n_fit'][k]:.3f} +- {prof['n_fit_se'][k]:.3f} | {prof['n_energy'][k]:.3f} | "
                  f"{prof['v_inner_over_outer'][k]:.2f} | {prof['ke_radial_J_m'][k] / prof['ke_J_m'][k]:.3f} |")
    w = (prof["t_star"] >= FIT_WINDOW[0] - 1e-9) & (prof["t_star"] <= FIT_WINDOW[1] + 1e-9) & np.isfinite(prof["n_fit"])
    n_meas = float(np.mean(prof["n_fit"][w]))
    n_en = float(np.nanmean(prof["n_energy"][w]))
    print(f"\nmean n_fit over t* in [{FIT_WINDOW[0]}, {FIT_WINDOW[1]}]: {n_meas:.3f} "
          f"(min {np.min(prof['n_fit'][w]):.3f}, max {np.max(prof['n_fit'][w]):.3f}); mean n_energy {n_en:.3f}")
    ns = [1.0, round(n_meas, 3), round(n_en, 3), 0.0] if args.n_list is None else \
        [n_meas if s == "M" else (n_en if s == "E" else float(s)) for s in args.n_list.split(",")]
    t = np.array(T_TABLE)
    Rp = np.interp(t, t_pic, R_pic)
    model = {n: closed_R_star(params, n, t) for n in ns}
    head = " | ".join(f"R* n={n:g} (err)" for n in ns)
    print(f"\nR*(t*): particle run and the closed model with u(r) = R' (R/r)^n; err = (pic - model)/model")
    print(f"| t* | R* PIC | {head} |")
    print("|---:|---:|" + "---:|" * len(ns))
    for k, tk in enumerate(t):
        cells = " | ".join(f"{model[n][k]:.4f} ({(Rp[k] - model[n][k]) / model[n][k]:+.1%})" for n in ns)
        print(f"| {tk:.1f} | {Rp[k]:.4f} | {cells} |")
    g03 = np.argmin(abs(t - 0.3))
    e1 = (Rp[g03] - model[1.0][g03]) / model[1.0][g03]
    for n in ns[1:]:
        en = (Rp[g03] - model[n][g03]) / model[n][g03]
        print(f"t* = 0.3: gap {e1:+.1%} with n = 1, {en:+.1%} with n = {n:g}: "
              f"n = {n:g} explains {1 - en / e1:.0%} of it")


def restitution(args, params):
    from cavitypde.pic.cavity import CavityRun, setup_case

    es = [float(s) for s in args.restitution.split(",")]
    t = np.array([0.1, 0.2, 0.3])
    base = setup_case(params, t_end_star=0.3)
    model = closed_R_star(params, 1.0, t)
    rows = {}
    for e in es:
        setup = dataclasses.replace(base, dem=dataclasses.replace(base.dem, restitution=e))
        t0 = time.perf_counter()
        run = CavityRun(setup)
        while not run.done:
            run.advance()
        res = run.result()
        c = res.columns()
        rows[e] = np.interp(t, c["t_star"], c["R_star"])
        diss = c.get("contact_dissipated_J_m")
        print(f"e = {e:g}: {time.perf_counter() - t0:.1f} s wall, {run.n_steps} steps, status {res.status}, "
              f"{setup.gas.nx} cells, contact dissipation at t* = 0.3 "
              f"{'n/a' if diss is None else f'{diss[-1]:.1f} J/m'}", flush=True)
        if args.pic:
            from cavitypde.io.output import write_csv
            Path(args.pic).mkdir(parents=True, exist_ok=True)
            write_csv(Path(args.pic) / f"restitution_{e:g}.csv", c)
    print("\n| t* | closed model | " + " | ".join(f"R* e = {e:g} (err)" for e in es) + " |")
    print("|---:|---:|" + "---:|" * len(es))
    for k, tk in enumerate(t):
        print(f"| {tk:.1f} | {model[k]:.4f} | " +
              " | ".join(f"{rows[e][k]:.4f} ({(rows[e][k] - model[k]) / model[k]:+.1%})" for e in es) + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="S4")
    ap.add_argument("--pic", default=None, help="folder of the particle run (ring inertia: read if present, else "
                    "run and written; restitution: the runs' columns written there)")
    ap.add_argument("--bins", type=int, default=7, help="radial bins across the ring (default 7)")
    ap.add_argument("--n-list", default=None, help="exponents to compare, M = the fitted mean, E = the energy one "
                    "(default 1,M,E,0)")
    ap.add_argument("--restitution", default=None, help="comma-separated restitution coefficients: run that study")
    args = ap.parse_args(argv)
    from cavitypde.cases import load_case

    params = load_case(args.case).params
    print(f"{args.case}: load {os.getloadavg()[0]:.2f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    if args.restitution:
        restitution(args, params)
    else:
        if args.pic is None:
            args.pic = f"out/ring-inertia-{args.case}"
        ring_inertia(args, params)


if __name__ == "__main__":
    main()
