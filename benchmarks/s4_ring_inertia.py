"""Diagnostic of the S4 gap (issue 11): the ring's inertia, and the restitution coefficient.

Usage::

    nice -n 10 .venv/bin/python benchmarks/s4_ring_inertia.py [--case S4] [--pic DIR] [--n-list 1,M,0]
    nice -n 10 .venv/bin/python benchmarks/s4_ring_inertia.py --restitution 0.5,0.9,0.99 [--pic DIR]
    .venv/bin/python benchmarks/s4_ring_inertia.py --val VALDIR [--n-list 1,0.62]

**Ring inertia** (default mode).  The closed model's radius equation 3.4 assumes the incompressible
ring's potential flow, u(r) = R' R/r.  With a general profile u(r) = R' (R/r)^n the ring's kinetic
energy is ``(1/2) I(R) R'^2``, ``I = 2 pi rho_s R^2 g_n(R_m/R)``, and Lagrange's equation
``d/dt(I R') - (1/2) I'(R) R'^2 = 2 pi R F`` replaces 3.4
(:func:`cavitypde.model.kernels.radius_acceleration` with ``n``, ``force``; ``symmetric.solve(p,
ring_exponent=n, ring_force=...)``); pressure (3.7) and leak-off (3.14) are the model's own.  The gas
force F is the cavity pressure on the wall (``wall``, F = P - P0) or the steady Darcy pressure drop spread
through the ring (``darcy``); n = 1 is the paper's whatever the force, n = 0 a rigid shell.

1. The particle run: ``CavityRun(setup_case(S4))`` (default preset) to t* = 1, or read back from
   ``--pic DIR`` (the files this script writes there: ``timeseries.csv``, the run's columns, and
   ``parcels.npz``, the parcels and the gas pressure at every output time; the profile table goes to
   ``profile_binsB.csv``).  At every output time the parcels' radial velocity v_r = v.(x - x_I)/|x - x_I|
   is averaged in ``--bins`` equal radial bins across the ring (from the cavity radius R_eff to the
   ring's effective outer radius; bins with < 3 parcels dropped), and ``ln v_r = ln A - n ln r`` is
   fitted by least squares over the bins with v_r > 0 (``n_fit``).  A second, independent estimate:
   ``n_energy``, the n whose inertia gives the parcels' radial kinetic energy sum (1/2) M v_r^2 at the
   measured R_eff, dR_eff/dt (with the particle bed's own mass per area in place of rho_s).
2. Where the particle run's gas pushes the ring (:func:`force_factors`): the generalised force of its
   pressure field on the profile over the wall force, against the same factor of the Darcy profile.
3. The closed model with n = 1, the fitted n (mean of n_fit over t* in [0.1, 0.5]; earlier the cavity
   is under two cells), the energy n (same window) and n = 0, each with both forces; R* and its error
   against the particle run at t* = 0.1 ... 1; and a sweep of n: the error at t* = 0.3, 0.5, 1.

**Other cases** (``--val DIR``): the closed model with n = 1, the ``--n-list`` exponents and the case's
own fitted n (from the run's VTK parcel frames, ``parcels/*.pvd``, read with meshio) against the particle
run of every case of a ``cavitypde validate-pic`` job folder (``DIR/CASE/pic/``).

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
FIT_WINDOW = (0.1, 0.5)   # before t* = 0.1 the cavity spans < 2 cells and < 4 parcel radii (docs/pic.md)


# ----------------------------------------------------------------------------- the profile
def radial_profile(x, v, centre, R_in, R_out, bins):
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


def run_pic(params, out: Path):
    """The particle run; writes timeseries.csv (the run's columns) and parcels.npz (t_star, parcel
    positions and velocities at every output time, masses, centre, depth)."""
    from cavitypde.io.output import write_csv
    from cavitypde.pic.cavity import CavityRun, setup_case

    setup = setup_case(params)
    t0 = time.perf_counter()
    run = CavityRun(setup)
    frames = []

    def record():
        snap = run.snapshot()
        frames.append((run.t / params.t_c, snap["x_p"], snap["v_p"], run.stepper.p.M.copy(), snap["P"]))

    res = run.run(on_output=record)
    wall = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "timeseries.csv", res.columns())
    if len({len(f[3]) for f in frames}) != 1:
        raise RuntimeError("parcels left the domain: the frames have different sizes")
    np.savez_compressed(out / "parcels.npz", t_star=np.array([f[0] for f in frames]),
                        x=np.array([f[1] for f in frames]), v=np.array([f[2] for f in frames]), M=frames[0][3],
                        centre=np.asarray(setup.centre), depth=setup.parcel.depth,
                        P=np.array([f[4] for f in frames]), x_c=setup.gas.x_centres(), y_c=setup.gas.y_centres())
    (out / "run.txt").write_text(f"status {res.status} wall {wall:.1f} s steps {run.n_steps} parcels {run.n_parcels0} "
                                 f"load {os.getloadavg()[0]:.2f} {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}\n")
    print(f"particle run: {wall:.1f} s wall, {run.n_steps} coupled steps, {run.n_parcels0} parcels -> {out}")


def profile_table(params, ts, frames, bins):
    """Per output time: the fitted exponent, the energy exponent and the profile's shape."""
    ring2 = params.R_m0 ** 2 - params.R0 ** 2
    d = float(frames["depth"])
    M = frames["M"]
    c = frames["centre"]
    rho_bed = float(np.sum(M)) / d / (math.pi * ring2)
    rows = []
    for k, t in enumerate(frames["t_star"]):
        j = int(np.argmin(abs(ts["t_star"] - t)))
        R, V, Ro = ts["R_cavity_m"][j], ts["Rdot_cavity_m_s"][j], ts["R_outer_m"][j]
        x, v = frames["x"][k], frames["v"][k]
        prof = radial_profile(x, v, c, R, Ro, bins)
        n_fit, n_se = fit_exponent(prof[:, 0], prof[:, 1]) if len(prof) else (math.nan, math.nan)
        dx = x - c[None, :]
        vr = np.sum(v * dx, axis=1) / np.hypot(dx[:, 0], dx[:, 1])
        ke_r = 0.5 * float(np.sum(M * vr * vr)) / d
        ke = 0.5 * float(np.sum(M * np.sum(v * v, axis=1))) / d
        g_eff = ke_r / (math.pi * rho_bed * R * R * V * V) if V > 0 else math.nan
        n_en = energy_exponent(g_eff, R, ring2) if math.isfinite(g_eff) else math.nan
        ratio = prof[0, 1] / prof[-1, 1] if len(prof) >= 2 and prof[-1, 1] > 0 else math.nan
        rows.append({"t_star": t, "R_eff_m": R, "Rdot_m_s": V, "R_outer_m": Ro, "n_fit": n_fit, "n_fit_se": n_se,
                     "n_energy": n_en, "v_inner_over_outer": ratio, "ke_radial_J_m": ke_r, "ke_J_m": ke,
                     "rho_bed_kg_m3": rho_bed, "bins": len(prof)})
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def force_factors(params, ts, frames, ns, cell):
    """Where the gas pushes the ring: per output time, the generalised force of the particle run's own
    gas pressure on the profile (R/r)^n relative to the wall force, for each n of ``ns``::

        phi_n = int_R^R_o (-dp/dr) (r/R)^(1-n) dr / (p(R) - p(R_o))

    (p(r) the angular mean of the cell pressures in rings one cell wide; phi = 1: the pressure drop is
    at the cavity wall, as the closed-model force 2 pi R (P - P0) assumes for n != 1), and the same
    factor of the closed model's steady leak-off profile p^2 linear in ln r (Darcy), phi_D, which is the
    other bound: the whole drop spread through the ring."""
    xc, yc, c = frames["x_c"], frames["y_c"], frames["centre"]
    X, Y = np.meshgrid(xc, yc, indexing="ij")
    rc = np.hypot(X - c[0], Y - c[1])
    out = []
    xg, wg = np.polynomial.legendre.leggauss(32)
    xg, wg = 0.5 * (xg + 1.0), 0.5 * wg
    for k, t in enumerate(frames["t_star"]):
        j = int(np.argmin(abs(ts["t_star"] - t)))
        R, Ro = ts["R_cavity_m"][j], ts["R_outer_m"][j]
        P = frames["P"][k]
        edges = np.arange(R, Ro + 0.5 * cell, cell)
        if len(edges) < 3:
            continue
        pr = np.array([np.mean(P[(rc >= a) & (rc < b)]) if np.any((rc >= a) & (rc < b)) else np.nan
                       for a, b in zip(edges[:-1], edges[1:])])
        if np.any(~np.isfinite(pr)):
            continue
        r_f = edges[1:-1]                 # the faces between the rings
        drop = pr[:-1] - pr[1:]
        total = pr[0] - pr[-1]
        if not total > 0:
            continue
        row = {"t_star": t, "R_eff_m": R, "dp_ring_over_dp_cavity": total / (ts["P_cavity_Pa"][j] - params.P0)}
        Pc, P0 = ts["P_cavity_Pa"][j], params.P0
        L = math.log(Ro / R)
        pp = np.sqrt(Pc * Pc - (Pc * Pc - P0 * P0) * xg)
        for n in ns:
            row[f"phi_{n:g}"] = float(np.sum(drop * (r_f / R) ** (1.0 - n)) / total)
            row[f"phiD_{n:g}"] = float(0.5 * (Pc + P0) * np.sum(wg * np.exp((1.0 - n) * L * xg) / pp))
        out.append(row)
    return out


def read_csv(path: Path) -> dict:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) if r[k] not in ("", "nan") else math.nan for r in rows]) for k in rows[0]}


def closed_R_star(params, n, t_star, force="wall"):
    from cavitypde.model import symmetric

    r = symmetric.solve(params, ring_exponent=float(n), ring_force=force)
    if r.status != 0:
        raise RuntimeError(f"closed model n = {n}: {r.message}")
    return np.interp(t_star, r.t / params.t_c, r.R / params.L)


# ----------------------------------------------------------------------------- modes
def ring_inertia(args, params):
    from cavitypde.io.output import write_csv

    out = Path(args.pic)
    if not (out / "parcels.npz").exists():
        run_pic(params, out)
    ts = read_csv(out / "timeseries.csv")
    with np.load(out / "parcels.npz") as z:
        frames = {k: z[k] for k in z.files}
    prof = profile_table(params, ts, frames, args.bins)
    write_csv(out / f"profile_bins{args.bins}.csv", prof)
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
    late = (prof["t_star"] >= FIT_WINDOW[0] - 1e-9) & np.isfinite(prof["n_fit"])
    print(f"\nmean n_fit over t* in [{FIT_WINDOW[0]}, 1]: {np.mean(prof['n_fit'][late]):.3f}; "
          f"mean n_energy {np.nanmean(prof['n_energy'][late]):.3f}")
    n_meas = float(np.mean(prof["n_fit"][w]))
    n_en = float(np.nanmean(prof["n_energy"][w]))
    print(f"\nmean n_fit over t* in [{FIT_WINDOW[0]}, {FIT_WINDOW[1]}]: {n_meas:.3f} "
          f"(min {np.min(prof['n_fit'][w]):.3f}, max {np.max(prof['n_fit'][w]):.3f}); mean n_energy {n_en:.3f}")
    ns = [1.0, round(n_meas, 3), round(n_en, 3), 0.0] if args.n_list is None else \
        [round(n_meas, 3) if s == "M" else (round(n_en, 3) if s == "E" else float(s)) for s in args.n_list.split(",")]
    t = np.array(T_TABLE)
    Rp = np.interp(t, t_pic, R_pic)
    combos = [(n, f) for n in ns for f in (("wall",) if n == 1.0 else ("wall", "darcy"))]
    model = {nf: closed_R_star(params, nf[0], t, nf[1]) for nf in combos}
    head = " | ".join(f"n={n:g} {f}" for n, f in combos)
    print(f"\nR*(t*): particle run and the closed model with u(r) = R' (R/r)^n, gas force on the wall or spread "
          f"(darcy); err = (pic - model)/model")
    print(f"| t* | R* PIC | {head} |")
    print("|---:|---:|" + "---:|" * len(combos))
    for k, tk in enumerate(t):
        cells = " | ".join(f"{model[nf][k]:.4f} ({(Rp[k] - model[nf][k]) / model[nf][k]:+.1%})" for nf in combos)
        print(f"| {tk:.1f} | {Rp[k]:.4f} | {cells} |")
    if "P" in frames:
        ff = force_factors(params, ts, frames, (0.625, 0.7), float(frames["x_c"][1] - frames["x_c"][0]))
        print("\nwhere the gas pushes the ring: generalised force of the run's pressure field on the profile "
              "(R/r)^n over the wall force (1: all the drop at the wall; phi_D: the closed model's steady Darcy profile)")
        print("| t* | R_eff [mm] | ring drop / cavity overpressure | phi n=0.625 | phi_D n=0.625 | phi n=0.7 | phi_D n=0.7 |")
        print("|---:|---:|---:|---:|---:|---:|---:|")
        for r in ff:
            if any(abs(r["t_star"] - s) < 1e-6 for s in (0.1, 0.2, 0.3, 0.5, 0.7, 1.0)):
                print(f"| {r['t_star']:.2f} | {1e3 * r['R_eff_m']:.1f} | {r['dp_ring_over_dp_cavity']:.2f} | "
                      f"{r['phi_0.625']:.3f} | {r['phiD_0.625']:.3f} | {r['phi_0.7']:.3f} | {r['phiD_0.7']:.3f} |")
    print("\nsweep of n: (pic - model)/model at t* = 0.3 / 0.5 / 1, force on the wall | spread (darcy)")
    print("| n | wall | darcy |")
    print("|---:|---:|---:|")
    ts3 = np.array([0.3, 0.5, 1.0])
    Rp3 = np.interp(ts3, t_pic, R_pic)
    for n in (1.0, 0.9, 0.8, 0.75, 0.7, 0.65, 0.6, 0.55, 0.5, 0.3, 0.0):
        cells = []
        for f in ("wall", "darcy"):
            m = closed_R_star(params, n, ts3, f)
            cells.append(" / ".join(f"{(a - b) / b:+.1%}" for a, b in zip(Rp3, m)))
        print(f"| {n:.2f} | " + " | ".join(cells) + " |")
    g03 = np.argmin(abs(t - 0.3))
    e1 = (Rp[g03] - model[(1.0, "wall")][g03]) / model[(1.0, "wall")][g03]
    for nf in combos[1:]:
        en = (Rp[g03] - model[nf][g03]) / model[nf][g03]
        print(f"t* = 0.3: gap {e1:+.1%} with n = 1, {en:+.1%} with n = {nf[0]:g} ({nf[1]}): "
              f"explains {1 - en / e1:.0%} of it")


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
        res = run.run()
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


def vtk_exponents(params, folder: Path, ts, bins):
    """n_fit of every parcel frame of a particle run folder (``parcels/parcels.pvd``, meshio), t* [t_c]."""
    import xml.etree.ElementTree as ET

    import meshio

    from cavitypde.pic.cavity import setup_case

    pvd = next((folder / "parcels").glob("*.pvd"))
    centre = np.asarray(setup_case(params).centre)
    out = []
    for ds in ET.parse(pvd).getroot().iter("DataSet"):
        t = float(ds.get("timestep")) / params.t_c
        if t < FIT_WINDOW[0] - 1e-9:
            continue
        m = meshio.read(pvd.parent / ds.get("file"))
        j = int(np.argmin(abs(ts["t_star"] - t)))
        x, v = m.points[:, :2], m.point_data["velocity_m_s"][:, :2]
        prof = radial_profile(x, v, centre, ts["R_cavity_m"][j], ts["R_outer_m"][j], bins)
        out.append((t, fit_exponent(prof[:, 0], prof[:, 1])[0] if len(prof) else math.nan))
    return np.array(out)


def vtk_force_factors(params, folder: Path, ts, n):
    """phi and phi_D (:func:`force_factors`) at t* = 0.2, 0.3, 0.5 from the run's VTK gas frames."""
    import xml.etree.ElementTree as ET

    import meshio

    from cavitypde.pic.cavity import setup_case

    setup = setup_case(params)
    pvd = next((folder / "gas").glob("*.pvd"))
    frames = {"t_star": [], "P": [], "x_c": setup.gas.x_centres(), "y_c": setup.gas.y_centres(),
              "centre": np.asarray(setup.centre)}
    nx, ny = setup.gas.nx, setup.gas.ny
    for ds in ET.parse(pvd).getroot().iter("DataSet"):
        t = float(ds.get("timestep")) / params.t_c
        if not any(abs(t - s) < 1e-6 for s in (0.2, 0.3, 0.5)):
            continue
        m = meshio.read(pvd.parent / ds.get("file"))
        q = m.cells[0].data
        cx = m.points[q, 0].mean(axis=1)
        cy = m.points[q, 1].mean(axis=1)
        P = np.full((nx, ny), np.nan)
        i = np.clip(np.round((cx - setup.gas.x0) / setup.gas.dx - 0.5).astype(int), 0, nx - 1)
        j = np.clip(np.round((cy - setup.gas.y0) / setup.gas.dy - 0.5).astype(int), 0, ny - 1)
        P[i, j] = m.cell_data["P_Pa"][0]
        frames["t_star"].append(t)
        frames["P"].append(P)
    frames["t_star"] = np.array(frames["t_star"])
    cell = float(frames["x_c"][1] - frames["x_c"][0])
    return force_factors(params, ts, frames, (n,), cell)


def other_cases(args):
    """The closed model with n = 1, the given n and each case's own fitted n against the particle runs
    of a validate-pic job (the exponent fitted from the run's VTK parcel frames, t* in FIT_WINDOW)."""
    from cavitypde.cases import load_case

    ns = [float(x) for x in args.n_list.split(",")] if args.n_list else [1.0, 0.62]
    t = np.array([0.1, 0.3, 0.5, 1.0])
    root = Path(args.val)
    print(f"\n(pic - model)/model at t* = {' / '.join(f'{x:g}' for x in t)}; n_own: the case's fitted exponent, "
          f"mean over t* in [{FIT_WINDOW[0]}, {FIT_WINDOW[1]}] ({args.bins} bins)")
    print("| case | R_m0 [mm] | d_p [mm] | " + " | ".join(f"n = {n:g}, wall" for n in ns) +
          " | n_own | n_own, wall | n_own, darcy |")
    print("|---|---:|---:|" + "---|" * len(ns) + "---:|---|---|")
    phis = []
    for case in sorted(p.name for p in root.iterdir() if (p / "pic" / "timeseries.csv").exists()):
        params = load_case(case).params
        ts = read_csv(root / case / "pic" / "timeseries.csv")
        Rp = np.interp(t, ts["t_star"], ts["R_star"])
        nt = vtk_exponents(params, root / case / "pic", ts, args.bins)
        w = (nt[:, 0] <= FIT_WINDOW[1] + 1e-9) & np.isfinite(nt[:, 1])
        n_own = float(np.mean(nt[w, 1]))
        cells = []
        for n, f in [(n, "wall") for n in ns] + [(n_own, "wall"), (n_own, "darcy")]:
            m = closed_R_star(params, n, t, f)
            cells.append(" / ".join(f"{(a - b) / b:+.1%}" for a, b in zip(Rp, m)))
        print(f"| {case} | {1e3 * params.R_m0:g} | {1e3 * params.d_p:g} | " + " | ".join(cells[:-2]) +
              f" | {n_own:.3f} (t* = 1: {nt[-1, 1]:.2f}) | {cells[-2]} | {cells[-1]} |", flush=True)
        ff = vtk_force_factors(params, root / case / "pic", ts, round(n_own, 3))
        phis.append((case, round(n_own, 3), ff))
    print("\nwhere the gas pushes the ring (phi: the run's pressure field; phi_D: the Darcy profile; n = n_own)")
    print("| case | n | t* = 0.2: phi / phi_D | 0.3 | 0.5 |")
    print("|---|---:|---|---|---|")
    for case, n, ff in phis:
        cells = [f"{r[f'phi_{n:g}']:.3f} / {r[f'phiD_{n:g}']:.3f}" for r in ff] if len(ff) == 3 else \
            ["n/a (ring under 3 cells thick, or no overpressure)"] * 3
        print(f"| {case} | {n:g} | " + " | ".join(cells) + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="S4")
    ap.add_argument("--pic", default=None, help="folder of the particle run (ring inertia: read if present, else "
                    "run and written; restitution: the runs' columns written there)")
    ap.add_argument("--bins", type=int, default=7, help="radial bins across the ring (default 7)")
    ap.add_argument("--n-list", default=None, help="exponents to compare, M = the fitted mean, E = the energy one "
                    "(default 1,M,E,0)")
    ap.add_argument("--restitution", default=None, help="comma-separated restitution coefficients: run that study")
    ap.add_argument("--val", default=None, help="a validate-pic job folder: the closed model with the exponents of "
                    "--n-list (default 1,0.62) against each case's particle run (no particle run is made)")
    args = ap.parse_args(argv)
    from cavitypde.cases import load_case

    params = load_case(args.case).params
    print(f"{args.case}: load {os.getloadavg()[0]:.2f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    if args.val:
        other_cases(args)
    elif args.restitution:
        restitution(args, params)
    else:
        if args.pic is None:
            args.pic = f"out/ring-inertia-{args.case}"
        ring_inertia(args, params)


if __name__ == "__main__":
    main()
