"""Issue 11, the S4 gap closure by closure: each equation of the closed model fed the particle run's states.

Usage::

    nice -n 10 .venv/bin/python benchmarks/s4_closures.py --run DIR        # the particle run, ~3-5 min
    .venv/bin/python benchmarks/s4_closures.py --pic DIR [--transient CSV] [--out FIGDIR]   # ~8 min

``--run DIR``: S4 on the particle solver, default preset, with 201 output times (``setup_case(S4,
n_out=201)``), writing ``DIR/timeseries.csv`` (the run's columns) and ``DIR/frames.npz`` (gas fields and
parcels of every output time).  ``--pic DIR``: the analysis of such a run (without ``frames.npz``, e.g.
on a ``cavitypde run S4 --model pic`` folder, the leak-off is the run's ``u_leak_m_s`` column, the
porosity comes from the ring's area and the rows that need the gas field are left out).
``--transient``: the closed model with ``leak = transient`` (``timeseries.csv`` of ``cavitypde compare
S4 --models symmetric,transient``) for its row of the table.

The closed model is three equations (src/cavitypde/model/kernels.py, :func:`symmetric_rhs`): the ring
momentum 3.4 (R''), the cavity energy 3.7 (P') and the leak-off 3.13-3.15 (u_l).  Each is evaluated
here with the model's own functions -- ``kernels.symmetric_rhs`` with the ``u=`` of a given leak-off,
``symmetric.leak_velocity``, ``symmetric.coefficients`` -- never re-typed; only the *inputs* are the
particle run's (linear interpolation in t of its output columns; R' is the run's measured
``Rdot_cavity_m_s``):

1. **Leak-off** (3.14 + 3.15): the model's u_l at the measured R, P and (a) the model's incompressible
   ring R_m(R), (b) the measured outer radius, (c) also the measured porosity of the ring (Kozeny-Carman
   K and Ergun's b0 at the ring's effective alpha_g: the series (harmonic) mean of K(alpha_g(r)) over
   the angular-mean gas alpha_g profile from R to R_out, r-weighted as the radial Darcy resistance
   ``int dr/(r K)``), and (d) the transient ("buffer") ring of ``leak = transient``
   (:class:`cavitypde.porous.coupled.MovingRing`, the same FiPy ring) driven by the measured P(t) and
   R(t); against the particle run's measured ``u_leak_m_s``, and against the leak-off the model's
   energy equation needs to give the measured P(t) from the measured R(t) (``u_implied``: 3.7 is linear
   in the leak volume flux, solved from two evaluations of the model's P').
2. **Pressure** (3.7): P(t) integrated (``solve_ivp``) from the model's P' with the measured R, R' and
   the leak-off of 1 (measured / model's closures), against the measured P(t).
3. **Ring momentum** (3.4, and the ring-profile variants ``n``, ``force`` of
   :func:`cavitypde.model.kernels.radius_acceleration`): R(t) integrated from the model's R'' driven by
   the measured P(t), with the model's R_m(R) or the measured R_out(t) (``ring2`` = R_out^2 - R^2 at
   each t); started at the measured R(0), R'(0) = 0, or at the measured state at t* = 0.1.
4. **The table** (:func:`model_with`): the full closed model with closures replaced by measured ones
   (the leak-off by the measured one or by 3.14 at the ring's measured area and porosity; the drive of
   the radius equation by the measured P_c, the measured field force or a measured force factor times
   the model's P - P0; the ring profile n), started at the particle run's R(0) and ring area (and, as a
   check of where the gap is made, restarted at t* = 0.1 from the particle state); R* at t* = 0.1-1,
   the maximum |error| over the output times t* 0.3-1, and the peak P*.

Prints the tables, writes ``s4_closures.png`` and ``s4_closures.csv`` (the per-time series) to --out.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

T_TABLE = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0)


# ----------------------------------------------------------------------------- data
def read_columns(path) -> dict:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


class Measured:
    """The particle run's output columns as functions of t [s] (linear interpolation, SI)."""

    def __init__(self, ts: dict):
        self.ts = ts
        self.t = ts["t_s"]
        self.extra = {}

    def add(self, name, t, values):
        """A further measured series (e.g. from the frames), on its own times t [s]."""
        self.extra[name] = (np.asarray(t, dtype=float), np.asarray(values, dtype=float))

    def __call__(self, name, t):
        if name in self.extra:
            return np.interp(t, *self.extra[name])
        return np.interp(t, self.t, self.ts[name])


def ring_porosity(frames, ts, p, cell):
    """Per output time of ``frames``: (t [s], alpha_mean, alpha_eff [-]) of the particle ring between the
    measured R_eff and R_out: the plain area mean of the cells' gas alpha_g, and the alpha_g whose
    Kozeny-Carman permeability is the series mean of the angular-mean profile (one cell per ring)."""
    from scipy.optimize import brentq

    from cavitypde.constants import kozeny_carman

    X, Y = np.meshgrid(frames["x_c"], frames["y_c"], indexing="ij")
    c = frames["centre"]
    rc = np.hypot(X - c[0], Y - c[1])
    out = []
    for k, ts_k in enumerate(frames["t_star"]):
        t = ts_k * p.t_c
        R = float(np.interp(t, ts["t_s"], ts["R_cavity_m"]))
        Ro = float(np.interp(t, ts["t_s"], ts["R_outer_m"]))
        a = frames["alpha_g"][k].astype(float)
        sel = (rc >= R) & (rc < Ro)
        a_mean = float(np.mean(a[sel]))
        edges = np.linspace(R, Ro, max(2, int(round((Ro - R) / cell))) + 1)
        prof = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            s = (rc >= lo) & (rc < hi)
            prof.append((0.5 * (lo + hi), hi - lo, float(np.mean(a[s])) if np.any(s) else math.nan))
        prof = np.array([q for q in prof if math.isfinite(q[2])])
        resist = np.sum(prof[:, 1] / (prof[:, 0] * kozeny_carman(p.d_p, np.minimum(prof[:, 2], 0.999))))
        K_eff = math.log(Ro / R) / resist
        a_eff = brentq(lambda x: kozeny_carman(p.d_p, x) - K_eff, 1e-3, 0.999)
        out.append((t, a_mean, a_eff))
    return np.array(out)


def frame_measures(frames, p, n_dir, ns=(1.0, 0.625), samples=32):
    """Per output time of ``frames`` (gas fields and parcels): the cavity quantities as the run measures
    them (:func:`cavitypde.pic.measure.measure`), and

    * ``u_mass`` [m/s], the leak-off from the cavity's gas mass budget: the model's cavity gas mass
      M_c = rho_c pi R^2, m_leak = Q/h_I - dM_c/dt (central differences), u = m_leak/(rho_c 2 pi R);
      independent of the face fluxes of the ``u_leak_m_s`` column;
    * ``T_ratio`` = P_c/(rho_c R_g T0) [-];
    * ``F_n`` [Pa] for each n of ``ns``: the generalised force of the run's own gas pressure field on the
      ring velocity profile (R/r)^n per 2 pi R, ``int_R^R_out (-dp/dr) (r/R)^(1-n) dr`` along each of the
      n_dir rays from the parcel surface R(theta) to the ring's outer surface R_out(theta) (the pressure
      interpolated bilinearly, ``samples`` points per ray), averaged over theta; for n = 1 it is
      p(R) - p(R_out), the drive of 3.4 whatever the profile of the drop;
    * ``p_wall``, ``p_out`` [Pa]: the field pressure at the cavity wall and at the outer surface.
    """
    from scipy.interpolate import RegularGridInterpolator

    from cavitypde.model import symmetric
    from cavitypde.pic import measure

    t = frames["t_star"] * p.t_c
    c = np.asarray(frames["centre"], dtype=float)
    th = np.arange(n_dir) * 2.0 * math.pi / n_dir
    d = np.stack([np.sin(th), -np.cos(th)], axis=1)          # theta = 0 down (pic.measure's convention)
    xi = np.linspace(0.0, 1.0, samples)
    rows = []
    for k in range(len(t)):
        snap = {key: frames[key][k].astype(float) for key in ("rho", "u", "v", "P", "alpha_g", "x_p", "v_p")}
        snap.update(x_c=frames["x_c"], y_c=frames["y_c"], r_p=frames["r_p"])
        mk = measure.measure(snap, c, n_dir, full=True)
        I = RegularGridInterpolator((frames["x_c"], frames["y_c"]), snap["P"], bounds_error=False, fill_value=None)
        Rk, Ro = mk["R_dir"], mk["R_outer_dir"]
        r = Rk[:, None] + (Ro - Rk)[:, None] * xi[None, :]                  # (n_dir, samples)
        pr = I((c[None, None, :] + r[:, :, None] * d[:, None, :]).reshape(-1, 2)).reshape(r.shape)
        row = {"R": mk["R_eff"], "rho_c": mk["rho_c"], "P_c": mk["P_c"], "p_wall": float(np.mean(pr[:, 0])),
               "p_out": float(np.mean(pr[:, -1]))}
        for n in ns:
            w = (0.5 * (r[:, 1:] + r[:, :-1]) / Rk[:, None]) ** (1.0 - n)
            row[f"F_{n:g}"] = float(np.mean(np.sum(-(pr[:, 1:] - pr[:, :-1]) * w, axis=1)))
        rows.append(row)
    out = {key: np.array([r_[key] for r_ in rows]) for key in rows[0]}
    M = out["rho_c"] * math.pi * out["R"] ** 2
    inj = np.array([symmetric.injection_rate(p, ti) for ti in t]) / p.h_I
    out["t"] = t
    out["u_mass"] = (inj - np.gradient(M, t)) / (out["rho_c"] * 2.0 * math.pi * out["R"])
    out["T_ratio"] = out["P_c"] / (out["rho_c"] * p.RgT0)
    return out


def porosity_from_area(ts, alpha0):
    """alpha_g of the ring from its area, the parcels' solid volume conserved: 1 - (1 - alpha0) A0/A."""
    A = ts["R_outer_m"] ** 2 - ts["R_cavity_m"] ** 2
    return 1.0 - (1.0 - alpha0) * A[0] / A


# ----------------------------------------------------------------------------- closures fed measured states
def leak_closures(p, m: Measured, t, alpha_eff=None):
    """The model's leak-off u_l [m/s] (3.14 + 3.15, ``symmetric.leak_velocity``) at the measured states."""
    from cavitypde.model import symmetric

    R, P, Ro = m("R_cavity_m", t), m("P_cavity_Pa", t), m("R_outer_m", t)
    out = {"ergun, model R_m": symmetric.leak_velocity(p, R, symmetric.ring_outer_radius(R, p.R_m0, p.R0), P),
           "ergun, measured R_out": symmetric.leak_velocity(p, R, Ro, P)}
    if alpha_eff is not None:
        out["ergun, measured R_out and porosity"] = np.array([
            float(symmetric.leak_velocity(p.replace(alpha_g=float(a)), r, ro, pp))
            for a, r, ro, pp in zip(alpha_eff(t), R, Ro, P)])
    return out


def implied_leak(p, m: Measured, t):
    """The u_l [m/s] for which the model's energy equation 3.7 gives the measured P'(t) at the measured
    R, R', P: P' is affine in u (``kernels.symmetric_rhs``), solved from two evaluations."""
    from cavitypde.model import kernels, symmetric

    c = symmetric.coefficients(p)
    tt = m.t
    dPdt = np.gradient(m.ts["P_cavity_Pa"], tt)
    out = []
    for ti in t:
        R, V, P = m("R_cavity_m", ti), m("Rdot_cavity_m_s", ti), m("P_cavity_Pa", ti)
        q = symmetric.injection_rate(p, ti) / p.Q_E
        f0 = kernels.symmetric_rhs(R, V, P, q, c, u=0.0)[2]
        f1 = kernels.symmetric_rhs(R, V, P, q, c, u=1.0)[2]
        out.append((np.interp(ti, tt, dPdt) - f0) / (f1 - f0))
    return np.array(out)


def transient_leak(p, m: Measured, t_end, cells=48, steps=1500):
    """The transient ("buffer") ring of ``leak = transient`` (``porous.coupled.MovingRing``) driven by
    the measured P(t), R(t), its area the particle ring's initial one.  Returns (t [s], u_l [m/s])."""
    from cavitypde.porous.coupled import MovingRing
    from cavitypde.porous.exact import medium_from_params
    from cavitypde.porous.resolved import resolved_law

    R0, Ro0 = float(m.ts["R_cavity_m"][0]), float(m.ts["R_outer_m"][0])
    ring = MovingRing(Ro0 * Ro0 - R0 * R0, R0, medium_from_params(p), resolved_law(p), cells, p.P0)
    tt = np.concatenate([[0.0], np.geomspace(1e-4 * t_end, t_end, steps)])
    u = [0.0]
    for a, b in zip(tt[:-1], tt[1:]):
        Pc, R = float(m("P_cavity_Pa", b)), float(m("R_cavity_m", b))
        mc, _, _ = ring.step(Pc, R, b - a)
        ring.accept(R)
        u.append(mc * p.RgT0 / (R * Pc))
    return tt, np.array(u)


def integrate_pressure(p, m: Measured, leak, t_end, rtol=1e-8):
    """P(t) [Pa] from the model's 3.7 (``kernels.symmetric_rhs``, third component) with the measured R,
    R' and ``leak(t, P) -> u_l``; from the measured P(0)."""
    from scipy.integrate import solve_ivp

    from cavitypde.model import kernels, symmetric

    c = symmetric.coefficients(p)

    def f(t, y):
        R, V = float(m("R_cavity_m", t)), float(m("Rdot_cavity_m_s", t))
        q = symmetric.injection_rate(p, t) / p.Q_E
        return [kernels.symmetric_rhs(R, V, float(y[0]), q, c, u=float(leak(t, float(y[0]))))[2]]

    sol = solve_ivp(f, (0.0, t_end), [float(m.ts["P_cavity_Pa"][0])], method="LSODA", rtol=rtol,
                    atol=1e-6 * p.P0, dense_output=True, max_step=t_end / 2000)
    return sol


def model_with(p, m: Measured, t_end, *, t0=0.0, leak=None, drive=None, n=1.0, force="wall", start="model",
               rtol=1e-8):
    """The closed model (``kernels.symmetric_rhs``: 3.4 or its ring-profile variant ``n``, ``force``;
    3.7; 3.14 + 3.15) from t0 to t_end with closures replaced by measured ones:

    * ``leak(t, R, P) -> u_l`` [m/s]: the leak-off (the ``u=`` of ``symmetric_rhs``; R, P the model's);
    * ``drive(t, P) -> P_drive`` [Pa]: the pressure in the radius equation (with ``force='wall'`` and
      ``P_drive = P0 + F`` a measured generalised force F); 3.7 is still integrated, with the model's P.

    ``start``: ``model`` (t0 = 0: the paper's R0 and ring area R_m0^2 - R0^2) or ``measured`` (the
    particle run's R, R', P and ring area R_out^2 - R^2 at t0; R' = 0 at t0 = 0).
    Returns the solve_ivp solution of (R, R', P) (dense)."""
    from scipy.integrate import solve_ivp

    from cavitypde.model import kernels, symmetric

    c = symmetric.coefficients(p)
    if start == "model":
        y0 = [p.R0, 0.0, p.P0]
    else:
        R0 = float(m("R_cavity_m", t0))
        c = dataclasses.replace(c, ring2=float(m("R_outer_m", t0)) ** 2 - R0 * R0)
        y0 = [R0, float(m("Rdot_cavity_m_s", t0)) if t0 > 0 else 0.0,
              float(m("P_cavity_Pa", t0)) if t0 > 0 else p.P0]

    def f(t, y):
        R, V, P = (float(v) for v in y)
        q = symmetric.injection_rate(p, t) / p.Q_E
        u = None if leak is None else float(leak(t, R, P))
        dR, acc, dP = kernels.symmetric_rhs(R, V, P, q, c, u=u, n=n, force=force)
        if drive is not None:
            acc = kernels.symmetric_rhs(R, V, float(drive(t, P)), q, c, u=u, n=n, force=force)[1]
        return [dR, acc, dP]

    return solve_ivp(f, (t0, t_end), y0, method="LSODA", rtol=rtol, atol=[1e-10, 1e-7, 1e-3],
                     dense_output=True, max_step=(t_end - t0) / 2000)


# ----------------------------------------------------------------------------- report
def _peak(sol, t_end, P0):
    tt = np.linspace(0.0, t_end, 20001)
    return float(np.max(sol.sol(tt)[-1])) / P0


def _err(pic, model):
    return f"{(pic - model) / model:+.1%}"


def run_pic_frames(params, out: Path, n_out=201):
    """The particle run of ``params`` (default preset) with ``n_out`` output times; writes
    ``timeseries.csv`` and ``frames.npz`` (gas P, rho, u, v, alpha_g as float32 and the parcels'
    positions and velocities at every output time; cell centres, radii, masses, centre, cell)."""
    from cavitypde.io.output import write_csv
    from cavitypde.pic.cavity import CavityRun, setup_case

    out.mkdir(parents=True, exist_ok=True)
    setup = setup_case(params, n_out=n_out)
    t0 = time.perf_counter()
    run = CavityRun(setup)
    keys = ("P", "rho", "u", "v", "alpha_g", "x_p", "v_p")
    fr = {k: [] for k in ("t_star",) + keys}

    def record():
        snap = run.snapshot()
        fr["t_star"].append(run.t / params.t_c)
        for k in keys:
            fr[k].append(snap[k] if k == "x_p" else snap[k].astype(np.float32))

    res = run.run(on_output=record)
    wall = time.perf_counter() - t0
    write_csv(out / "timeseries.csv", res.columns())
    if len({len(x) for x in fr["x_p"]}) != 1:
        raise RuntimeError("parcels left the domain: the frames have different sizes")
    snap = run.snapshot()
    np.savez_compressed(out / "frames.npz", **{k: np.array(v) for k, v in fr.items()}, x_c=snap["x_c"],
                        y_c=snap["y_c"], r_p=snap["r_p"], M=run.stepper.p.M.copy(), depth=setup.parcel.depth,
                        centre=np.asarray(setup.centre), cell=setup.gas.lx / setup.gas.nx)
    print(f"particle run: {wall:.1f} s wall, {run.n_steps} coupled steps, {run.n_parcels0} parcels, "
          f"status {res.status}, peak P* {res.extrema['P_max_Pa'] / params.P0:.3f} -> {out}")


def main(argv=None):
    from cavitypde.cases import load_case
    from cavitypde.model import symmetric

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pic", type=Path)
    ap.add_argument("--run", type=Path, help="run the particle solver (201 output times) into this folder")
    ap.add_argument("--transient", type=Path)
    ap.add_argument("--out", type=Path, default=Path("s4_closures_out"))
    ap.add_argument("--case", default="S4")
    ap.add_argument("--n-dir", type=int, default=64)
    ap.add_argument("--n", type=float, default=0.625, help="the particle ring's fitted profile exponent")
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    p = load_case(a.case).params
    if a.run is not None:
        run_pic_frames(p, a.run)
        return
    if a.pic is None:
        ap.error("--pic DIR or --run DIR is required")
    tc, L, P0 = p.t_c, p.L, p.P0
    t_end = p.t_end_star * tc
    ts = read_columns(a.pic / "timeseries.csv")
    m = Measured(ts)
    a.out.mkdir(parents=True, exist_ok=True)
    nf = f"F_{a.n:g}"

    # measured series beyond the run's columns
    fpath = a.pic / "frames.npz"
    if fpath.exists():
        fr = np.load(fpath)
        fm = frame_measures(fr, p, a.n_dir, ns=(1.0, a.n))
        por = ring_porosity(fr, ts, p, float(fr["cell"]))
        m.add("u_mass", fm["t"], fm["u_mass"])
        m.add("F_1", fm["t"], P0 + fm["F_1"])
        m.add(nf, fm["t"], P0 + fm[nf])
        m.add("alpha_eff", por[:, 0], por[:, 2])
        m.add("alpha_mean", por[:, 0], por[:, 1])
        u_name = "u_mass"
        print(f"frames: {len(fm['t'])} output times; measured: the cavity mass-budget leak-off, the gas "
              f"field's force on the ring, the ring's porosity")
    else:
        fm = None
        m.add("alpha_eff", ts["t_s"], porosity_from_area(ts, p.alpha_g))
        u_name = "u_leak_m_s"
        print("no frames.npz: the leak-off is the run's u_leak_m_s column, the porosity from the ring's area")
    alpha_eff = lambda t: m("alpha_eff", t)
    ev = ts["t_s"][ts["t_s"] > 0]
    base = symmetric.solve(p)
    Rb = lambda t: np.interp(t, base.t, base.R)
    Pb = lambda t: np.interp(t, base.t, base.P)

    # ------------------------------------------------------------------ 1. leak-off
    closures = {"measured, u_leak_m_s column": m("u_leak_m_s", ev)}
    if fm is not None:
        closures["measured, cavity mass budget"] = m("u_mass", ev)
    closures["3.7 implied by the measured P, R, R'"] = implied_leak(p, m, ev)
    closures.update(leak_closures(p, m, ev, alpha_eff))
    tt_tr, u_tr = transient_leak(p, m, t_end)
    closures["transient ring at the measured P, R"] = np.interp(ev, tt_tr, u_tr)
    print(f"\n# 1. leak-off u_l [m/s] at the particle run's states (output every t* = {ts['t_star'][1]:.3g})")
    print("ring gas alpha_g (series-mean permeability; area mean; from the ring area): " + ", ".join(
        f"t*={s_:g}: {float(alpha_eff(s_ * tc)):.3f}" + (f", {float(m('alpha_mean', s_ * tc)):.3f}" if fm is not None else "")
        + f", {np.interp(s_ * tc, ts['t_s'], porosity_from_area(ts, p.alpha_g)):.3f}" for s_ in (0.1, 0.3, 0.5, 1.0)))
    names = list(closures)
    print("| t* window | R [mm] | P* | " + " | ".join(names) + " |")
    print("|---|---:|---:|" + "---:|" * len(names))
    win = ((0.02, 0.06), (0.06, 0.1), (0.1, 0.15), (0.15, 0.2), (0.2, 0.3), (0.3, 0.4), (0.4, 0.5), (0.5, 0.7),
           (0.7, 1.0))
    for lo, hi in win:
        w = (ev > lo * tc * (1 + 1e-9)) & (ev <= hi * tc * (1 + 1e-9))
        print(f"| {lo:g}-{hi:g} | {1e3 * np.mean(m('R_cavity_m', ev[w])):.1f} | {np.mean(m('P_cavity_Pa', ev[w])) / P0:.2f} | "
              + " | ".join(f"{np.mean(closures[k][w]):.2f}" for k in names) + " |")

    # ------------------------------------------------------------------ 2. energy equation
    P_runs = {f"measured u_l ({u_name})": lambda t, P: m(u_name, t),
              "3.14, model R_m": lambda t, P: symmetric.leak_velocity(
                  p, m("R_cavity_m", t), symmetric.ring_outer_radius(m("R_cavity_m", t), p.R_m0, p.R0), P),
              "3.14, measured R_out and porosity": lambda t, P: symmetric.leak_velocity(
                  p.replace(alpha_g=float(alpha_eff(t))), m("R_cavity_m", t), m("R_outer_m", t), P),
              "transient ring at the measured P, R": lambda t, P: np.interp(t, tt_tr, u_tr),
              "no leak-off": lambda t, P: 0.0}
    if fm is not None:
        P_runs["measured u_l (u_leak_m_s column)"] = lambda t, P: m("u_leak_m_s", t)
    P_sols = {k: integrate_pressure(p, m, f_, t_end) for k, f_ in P_runs.items()}
    print("\n# 2. energy equation 3.7 integrated with the measured R, R' and a leak-off: P*")
    print("| t* | measured | paper model | " + " | ".join(P_sols) + " |")
    print("|---:|---:|---:|" + "---:|" * len(P_sols))
    for s_ in T_TABLE:
        t = s_ * tc
        print(f"| {s_:g} | {m('P_cavity_Pa', t) / P0:.3f} | {Pb(t) / P0:.3f} | "
              + " | ".join(f"{float(sol.sol(t)[0]) / P0:.3f}" for sol in P_sols.values()) + " |")
    print(f"| peak | {np.max(ts['P_cavity_Pa']) / P0:.3f} | {np.max(base.P) / P0:.3f} | "
          + " | ".join(f"{_peak(sol, t_end, P0):.3f}" for sol in P_sols.values()) + " |")
    if fm is not None:
        print("cavity gas T/T0 (measured): " + ", ".join(f"t*={s_:g}: {np.interp(s_ * tc, fm['t'], fm['T_ratio']):.3f}"
                                                          for s_ in (0.05, 0.1, 0.3, 0.5, 1.0)))
        print("force of the gas field on the ring per 2 pi R over P_c - P0 (n = 1: p(R) - p(R_out); n = %g): " % a.n
              + ", ".join(f"t*={s_:g}: {np.interp(s_ * tc, fm['t'], fm['F_1']) / (m('P_cavity_Pa', s_ * tc) - P0):.3f}, "
                          f"{np.interp(s_ * tc, fm['t'], fm[nf]) / (m('P_cavity_Pa', s_ * tc) - P0):.3f}"
                          for s_ in (0.05, 0.1, 0.2, 0.3, 0.4)))

    # ------------------------------------------------------------------ 3. + 4. the model, closure by closure
    def drive_rows(t0, start):
        rows = {"paper model (all closures the model's)": model_with(p, m, t_end, t0=t0, start=start),
                f"leak-off = measured ({u_name})": model_with(p, m, t_end, t0=t0, start=start,
                                                               leak=lambda t, R, P: m(u_name, t)),
                "leak-off = transient ring at the measured P, R": model_with(
                    p, m, t_end, t0=t0, start=start, leak=lambda t, R, P: np.interp(t, tt_tr, u_tr)),
                "leak-off = 3.14 at the ring's measured area and porosity": model_with(
                    p, m, t_end, t0=t0, start=start, leak=dilated),
                "3.4 driven by the measured P_c": model_with(p, m, t_end, t0=t0, start=start,
                                                             drive=lambda t, P: m("P_cavity_Pa", t))}
        if fm is not None:
            rows["3.4 driven by the measured field force p(R) - p(R_out)"] = model_with(
                p, m, t_end, t0=t0, start=start, drive=lambda t, P: m("F_1", t))
        rows[f"n = {a.n:g}, darcy force (model's P)"] = model_with(p, m, t_end, t0=t0, start=start, n=a.n,
                                                                   force="darcy")
        rows[f"n = {a.n:g}, darcy force, driven by the measured P_c"] = model_with(
            p, m, t_end, t0=t0, start=start, n=a.n, force="darcy", drive=lambda t, P: m("P_cavity_Pa", t))
        if fm is not None:
            rows[f"n = {a.n:g}, driven by the measured field force on the profile"] = model_with(
                p, m, t_end, t0=t0, start=start, n=a.n, force="wall", drive=lambda t, P: m(nf, t))
        rows[f"n = {a.n:g}, darcy force + 3.14 at the measured area and porosity"] = model_with(
            p, m, t_end, t0=t0, start=start, n=a.n, force="darcy", leak=dilated)
        if fm is not None:
            rows[f"n = {a.n:g}, measured force factor x (P - P0) + 3.14 at the measured area and porosity"] = \
                model_with(p, m, t_end, t0=t0, start=start, n=a.n, force="wall", leak=dilated,
                           drive=lambda t, P: P0 + float(np.interp(t, t_phi, phi)) * (P - P0))
        return rows

    def dilated(t, R, P):
        """3.14 at the model's R, P in a ring of the particle ring's measured area and porosity."""
        ring2 = float(m("R_outer_m", t)) ** 2 - float(m("R_cavity_m", t)) ** 2
        return float(symmetric.leak_velocity(p.replace(alpha_g=float(alpha_eff(t))), R, math.sqrt(R * R + ring2), P))

    if fm is not None:   # the measured force factor F_n/(P_c - P0), where the overpressure is > 0.15 P0
        ok = (fm["P_c"] - P0 > 0.15 * P0) & (fm["t"] > 0.02 * tc)
        t_phi, phi = fm["t"][ok], fm[nf][ok] / (fm["P_c"][ok] - P0)

        from cavitypde.model import kernels

        fd = []
        for s_ in (0.05, 0.1, 0.2, 0.3, 0.4):
            t = s_ * tc
            R, Ro, P = (float(m(k_, t)) for k_ in ("R_cavity_m", "R_outer_m", "P_cavity_Pa"))
            fd.append(f"t*={s_:g}: {kernels.ring_force(R, Ro * Ro - R * R, P, P0, a.n) / (P - P0):.3f}")
        print(f"the model's darcy force on n = {a.n:g} over P_c - P0 at the measured R, R_out, P: " + ", ".join(fd))

    pic = {s_: m("R_cavity_m", s_ * tc) / L for s_ in (0.1, 0.2, 0.3, 0.5, 1.0)}
    pk_pic = np.max(ts["P_cavity_Pa"]) / P0
    print(f"\n# 3./4. the closed model with closures replaced by the particle run's; err = (pic - model)/model")
    print("particle run: " + ", ".join(f"R*({k:g}) = {v:.4f}" for k, v in pic.items())
          + f", peak P* (output times) {pk_pic:.3f}")
    all_rows = {}
    for t0, start, title in ((0.0, "model", "from t = 0, the paper's R0 = %.2f mm and ring" % (1e3 * p.R0)),
                             (0.0, "measured", "from t = 0, the particle run's R(0) = %.2f mm and ring"
                              % (1e3 * ts["R_cavity_m"][0])),
                             (0.1 * tc, "measured", "restarted at t* = 0.1 from the particle run's R, R', P")):
        rows = drive_rows(t0, start) if start == "measured" or t0 > 0 else {
            "paper model (all closures the model's)": model_with(p, m, t_end)}
        print(f"\n{title}:")
        print("| closed model with | R*(0.1) | R*(0.2) | R*(0.3) | err | R*(0.5) | R*(1) | err | max abs err t* 0.3-1 "
              "| peak P* |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for k, sol in rows.items():
            R = {s_: float(sol.sol(s_ * tc)[0]) / L for s_ in pic}
            pk = _peak(sol, t_end, P0) if t0 == 0 else math.nan
            all_rows[(title, k)] = (R, pk, sol)
            tw = ts["t_s"][(ts["t_s"] >= 0.3 * tc * (1 - 1e-9)) & (ts["t_s"] <= t_end * (1 + 1e-9))]
            Rw = sol.sol(np.clip(tw, sol.t[0], sol.t[-1]))[0]
            emax = float(np.max(np.abs((ts["R_cavity_m"][np.searchsorted(ts["t_s"], tw)] - Rw) / Rw)))
            print(f"| {k} | {R[0.1]:.4f} | {R[0.2]:.4f} | {R[0.3]:.4f} | {_err(pic[0.3], R[0.3])} | {R[0.5]:.4f} | "
                  f"{R[1.0]:.4f} | {_err(pic[1.0], R[1.0])} | {emax:.1%} | {pk:.3f} |")
    if a.transient is not None:
        tr = read_columns(a.transient)
        r3, r1 = np.interp(0.3, tr["t_star"], tr["R_star"]), np.interp(1.0, tr["t_star"], tr["R_star"])
        print(f"| (closed-model run with leak = transient, paper's R0) | - | - | {r3:.4f} | {_err(pic[0.3], r3)} | - | "
              f"{r1:.4f} | {_err(pic[1.0], r1)} | {float(np.max(tr['P_star'])):.3f} |")

    # series + figure
    out_cols = {"t_s": ev, "t_star": ev / tc}
    out_cols.update({f"u_{k}": v for k, v in closures.items()})
    with open(a.out / "s4_closures.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([k.replace(",", "").replace(" ", "_") for k in out_cols])
        w.writerows(zip(*out_cols.values()))
    _figure(a.out / "s4_closures.png", p, m, ev, closures, P_sols, all_rows, base)
    print(f"\nwall {time.perf_counter() - t_start:.1f} s; figure {a.out / 's4_closures.png'}")


def _figure(path, p, m, ev, closures, P_sols, rows, base):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tc, L, P0 = p.t_c, p.L, p.P0
    fig, ax = plt.subplots(1, 3, figsize=(17, 5))
    for k, v in closures.items():
        ax[0].plot(ev / tc, v, ".-" if k.startswith("measured") else "-", label=k, lw=1)
    ax[0].set(xlabel="t*", ylabel="u_l [m/s]", title="1. leak-off at the particle run's R, R_out, P", ylim=(-3, 12))
    tt = np.linspace(0, tc, 1001)
    ax[1].plot(ev / tc, m("P_cavity_Pa", ev) / P0, "k.", label="particles (measured)")
    ax[1].plot(base.t / tc, base.P / P0, "k--", label="paper model")
    for k, sol in P_sols.items():
        ax[1].plot(tt / tc, sol.sol(tt)[0] / P0, label=f"3.7, measured R, R'; {k}", lw=1)
    ax[1].set(xlabel="t*", ylabel="P*", title="2. energy equation 3.7", yscale="log")
    tt = np.linspace(0.05 * tc, tc, 400)
    for (title, k), (R, pk, sol) in rows.items():
        if title.startswith("from t = 0, the particle"):
            Rm = sol.sol(tt)[0]
            ax[2].plot(tt / tc, (m("R_cavity_m", tt) - Rm) / Rm, lw=1.2 if "paper" in k else 1, label=k,
                       ls="--" if "paper" in k else "-")
    ax[2].axhspan(-0.1, 0.1, color="0.9")
    ax[2].set(xlabel="t*", ylabel="(R_pic - R_model)/R_model",
              title="4. closed model with closures replaced (start: particle R(0))", ylim=(-0.5, 0.5))
    for x in ax:
        x.legend(fontsize=5.5)
        x.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
