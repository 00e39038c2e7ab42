"""Issue 11, the S4 gap closure by closure: each equation of the closed model fed the particle run's states.

Usage::

    .venv/bin/python benchmarks/s4_closures.py --pic DIR [--pic-ref DIR] [--transient CSV] [--out FIGDIR]

``--pic DIR``: a particle run of S4 (``timeseries.csv``, the run's columns; optionally ``frames.npz`` with
the gas fields and parcels of every output time, from which the ring's porosity profile is measured;
without it the porosity comes from the ring's area, the parcels' mass being conserved).  ``--pic-ref``:
the acceptance run (its R*, P* are printed beside, as a check that DIR is the same run statistically).
``--transient``: the closed model with ``leak = transient`` (``timeseries.csv`` of ``cavitypde run S4
--set leak=transient`` or of ``compare S4 --models symmetric,transient``) for its row of the table.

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
4. **The table**: the full closed model with one closure replaced by the measured one (``u`` =
   measured u_l(t); P = measured P(t) in 3.4; R, R' = measured in 3.7), R*(0.3), R*(1), peak P* and
   their error against the particle run.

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

    def __call__(self, name, t):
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


def transient_leak(p, m: Measured, t_end, cells=48, steps=4000):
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


def integrate_radius(p, m: Measured, t0, t_end, *, n=1.0, force="wall", outer="model", rtol=1e-8):
    """R(t) [m] from the model's R'' (``kernels.symmetric_rhs``, second component; ``n``, ``force`` the
    ring profile of :func:`~cavitypde.model.kernels.radius_acceleration`) driven by the measured P(t),
    from the measured R(t0), R'(t0) (R'(0) = 0).  ``outer``: the model's conserved ring area, or the
    measured R_out(t) (``ring2 = R_out(t)^2 - R^2``)."""
    from scipy.integrate import solve_ivp

    from cavitypde.model import kernels, symmetric

    c = symmetric.coefficients(p)

    def f(t, y):
        R, V = float(y[0]), float(y[1])
        cc = c if outer == "model" else dataclasses.replace(c, ring2=float(m("R_outer_m", t)) ** 2 - R * R)
        q = symmetric.injection_rate(p, t) / p.Q_E
        return kernels.symmetric_rhs(R, V, float(m("P_cavity_Pa", t)), q, cc, u=0.0, n=n, force=force)[:2]

    if outer == "model":   # the model's ring area, laid at the measured start
        c = dataclasses.replace(c, ring2=float(m("R_outer_m", t0)) ** 2 - float(m("R_cavity_m", t0)) ** 2)
    y0 = [float(m("R_cavity_m", t0)), float(m("Rdot_cavity_m_s", t0)) if t0 > 0 else 0.0]
    return solve_ivp(f, (t0, t_end), y0, method="LSODA", rtol=rtol, atol=[1e-9, 1e-6], dense_output=True,
                     max_step=t_end / 2000)


def model_with(p, m: Measured, t_end, *, leak=None, pressure=None, rtol=1e-8, R0=None):
    """The full closed model (``kernels.symmetric_rhs``) with one closure replaced by a measured one:
    ``leak(t) -> u_l`` (the leak-off), or ``pressure(t) -> P`` (3.4 driven by it, 3.7 still integrated
    for the record).  Returns the solve_ivp solution of (R, R', P)."""
    from scipy.integrate import solve_ivp

    from cavitypde.model import kernels, symmetric

    c = symmetric.coefficients(p)

    def f(t, y):
        R, V, P = (float(v) for v in y)
        q = symmetric.injection_rate(p, t) / p.Q_E
        u = None if leak is None else float(leak(t))
        dR, acc, dP = kernels.symmetric_rhs(R, V, P, q, c, u=u)
        if pressure is not None:
            acc = kernels.symmetric_rhs(R, V, float(pressure(t)), q, c, u=u)[1]
        return [dR, acc, dP]

    y0 = [p.R0 if R0 is None else R0, 0.0, p.P0]
    return solve_ivp(f, (0.0, t_end), y0, method="LSODA", rtol=rtol, atol=[1e-10, 1e-7, 1e-3],
                     dense_output=True, max_step=t_end / 4000)


# ----------------------------------------------------------------------------- report
def _peak(sol, t_end, P0):
    tt = np.linspace(0.0, t_end, 20001)
    return float(np.max(sol.sol(tt)[-1])) / P0


def main(argv=None):
    from cavitypde.cases import load_case
    from cavitypde.model import symmetric

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pic", required=True, type=Path)
    ap.add_argument("--pic-ref", type=Path)
    ap.add_argument("--transient", type=Path)
    ap.add_argument("--out", type=Path, default=Path("s4_closures_out"))
    ap.add_argument("--case", default="S4")
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    p = load_case(a.case).params
    tc, L, P0 = p.t_c, p.L, p.P0
    t_end = p.t_end_star * tc
    ts = read_columns(a.pic / "timeseries.csv")
    m = Measured(ts)
    ts_out = ts["t_s"]
    a.out.mkdir(parents=True, exist_ok=True)

    # ring porosity
    fpath = a.pic / "frames.npz"
    alpha_area = porosity_from_area(ts, p.alpha_g)
    if fpath.exists():
        fr = np.load(fpath)
        por = ring_porosity(fr, ts, p, float(fr["cell"]))
        alpha_eff = lambda t: np.interp(t, por[:, 0], por[:, 2])
        alpha_mean = lambda t: np.interp(t, por[:, 0], por[:, 1])
    else:
        por = None
        alpha_eff = lambda t: np.interp(t, ts_out, alpha_area)
        alpha_mean = alpha_eff

    # the paper's model
    base = symmetric.solve(p)
    Rb = lambda t: np.interp(t, base.t, base.R)
    Pb = lambda t: np.interp(t, base.t, base.P)

    # 1. leak-off
    ev = ts_out[ts_out > 0]
    u_meas = m("u_leak_m_s", ev)
    closures = leak_closures(p, m, ev, alpha_eff)
    closures["model energy eq. (u implied by measured P')"] = implied_leak(p, m, ev)
    tt_tr, u_tr = transient_leak(p, m, t_end)
    closures["transient ring (buffer)"] = np.interp(ev, tt_tr, u_tr)
    print(f"# 1. leak-off u_l [m/s] at the particle run's R, R_out, P (t* spacing {ts['t_star'][1]:.3g})")
    print("ring alpha_g: " + ", ".join(f"t*={s:g}: area {np.interp(s * tc, ts_out, alpha_area):.3f}, "
                                       f"mean {float(alpha_mean(s * tc)):.3f}, eff {float(alpha_eff(s * tc)):.3f}"
                                       for s in (0.1, 0.3, 0.5, 1.0)))
    names = list(closures)
    print("| t* | R [mm] | P* | measured u_l | " + " | ".join(names) + " |")
    print("|---:|---:|---:|---:|" + "---:|" * len(names))
    for s in T_TABLE:
        i = int(np.argmin(abs(ev / tc - s)))
        print(f"| {ev[i] / tc:.3g} | {1e3 * m('R_cavity_m', ev[i]):.2f} | {m('P_cavity_Pa', ev[i]) / P0:.3f} | "
              f"{u_meas[i]:.3f} | " + " | ".join(f"{closures[k][i]:.3f}" for k in names) + " |")
    # window means (the measured u_l is noisy)
    for lo, hi in ((0.05, 0.15), (0.15, 0.3), (0.3, 0.5), (0.5, 1.0)):
        w = (ev >= lo * tc) & (ev <= hi * tc + 1e-12)
        print(f"mean u_l, t* {lo}-{hi}: measured {np.mean(u_meas[w]):.3f}; " +
              "; ".join(f"{k} {np.mean(closures[k][w]):.3f}" for k in names))

    # 2. pressure equation with measured R, R'
    print("\n# 2. energy equation 3.7 integrated with the measured R, R' and a leak-off")
    P_runs = {"measured u_l": lambda t, P: m("u_leak_m_s", t),
              "u_l = 0": lambda t, P: 0.0,
              "ergun, model R_m": lambda t, P: symmetric.leak_velocity(
                  p, m("R_cavity_m", t), symmetric.ring_outer_radius(m("R_cavity_m", t), p.R_m0, p.R0), P),
              "ergun, measured R_out": lambda t, P: symmetric.leak_velocity(p, m("R_cavity_m", t),
                                                                          m("R_outer_m", t), P),
              "ergun, measured R_out and porosity": lambda t, P: symmetric.leak_velocity(
                  p.replace(alpha_g=float(alpha_eff(t))), m("R_cavity_m", t), m("R_outer_m", t), P),
              "transient ring (measured P)": lambda t, P: np.interp(t, tt_tr, u_tr)}
    P_sols = {k: integrate_pressure(p, m, f, t_end) for k, f in P_runs.items()}
    print("| t* | P* measured | P* paper model | " + " | ".join(P_sols) + " |")
    print("|---:|---:|---:|" + "---:|" * len(P_sols))
    for s in T_TABLE:
        t = s * tc
        print(f"| {s:g} | {m('P_cavity_Pa', t) / P0:.3f} | {Pb(t) / P0:.3f} | "
              + " | ".join(f"{float(sol.sol(t)[0]) / P0:.3f}" for sol in P_sols.values()) + " |")
    print("peak P*: measured (output times) %.3f, run extrema %s; " % (np.max(ts["P_cavity_Pa"]) / P0, "-")
          + "; ".join(f"{k} {_peak(sol, t_end, P0):.3f}" for k, sol in P_sols.items()))

    # 3. radius equation with measured P
    print("\n# 3. ring momentum 3.4 (and profile variants) integrated with the measured P(t)")
    R_runs = {}
    for t0 in (0.0, 0.1 * tc):
        for n, force in ((1.0, "wall"), (0.625, "darcy"), (0.625, "wall")):
            for outer in ("model", "measured"):
                key = f"from t*={t0 / tc:g}, n={n:g}{'' if n == 1 else ' ' + force}, R_m {outer}"
                R_runs[key] = integrate_radius(p, m, t0, t_end, n=n, force=force, outer=outer)
    print("| run | " + " | ".join(f"R* t*={s:g} (err)" for s in (0.1, 0.2, 0.3, 0.5, 1.0)) + " |")
    print("|---|" + "---|" * 5)
    print("| measured (particles) | " + " | ".join(f"{m('R_cavity_m', s * tc) / L:.4f}" for s in (0.1, 0.2, 0.3, 0.5, 1.0))
          + " |")
    print("| paper model (its own P) | " + " | ".join(
        f"{Rb(s * tc) / L:.4f} ({(m('R_cavity_m', s * tc) - Rb(s * tc)) / Rb(s * tc):+.1%})" for s in (0.1, 0.2, 0.3, 0.5, 1.0))
          + " |")
    for k, sol in R_runs.items():
        cells = []
        for s in (0.1, 0.2, 0.3, 0.5, 1.0):
            t = s * tc
            if t < sol.t[0] - 1e-15:
                cells.append("-")
                continue
            R = float(sol.sol(t)[0])
            cells.append(f"{R / L:.4f} ({(m('R_cavity_m', t) - R) / R:+.1%})")
        print(f"| {k} | " + " | ".join(cells) + " |")

    # 4. the table: the model with one closure replaced by the measured one
    print("\n# 4. the closed model with one closure replaced by the particle run's (err = (pic - model)/model)")
    R0m = float(ts["R_cavity_m"][0])
    rows = {"paper model (R0 = %.2f mm)" % (1e3 * p.R0): model_with(p, m, t_end),
            "paper model, R0 = measured %.2f mm" % (1e3 * R0m): model_with(p, m, t_end, R0=R0m),
            "leak-off = measured u_l(t)": model_with(p, m, t_end, leak=lambda t: m("u_leak_m_s", t), R0=R0m),
            "leak-off = transient ring at the measured P, R": model_with(
                p, m, t_end, leak=lambda t: np.interp(t, tt_tr, u_tr), R0=R0m),
            "pressure in 3.4 = measured P(t)": model_with(p, m, t_end, pressure=lambda t: m("P_cavity_Pa", t),
                                                          R0=R0m)}
    pic = [m("R_cavity_m", 0.3 * tc) / L, m("R_cavity_m", tc) / L, np.max(ts["P_cavity_Pa"]) / P0]
    print(f"particle run: R*(0.3) = {pic[0]:.4f}, R*(1) = {pic[1]:.4f}, peak P* (output times) = {pic[2]:.3f}")
    print("| closed model with | R*(0.3) | err | R*(1) | err | peak P* | err |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    table = []
    for k, sol in rows.items():
        r3, r1 = float(sol.sol(0.3 * tc)[0]) / L, float(sol.sol(tc)[0]) / L
        pk = _peak(sol, t_end, P0)
        table.append((k, r3, r1, pk))
        print(f"| {k} | {r3:.4f} | {(pic[0] - r3) / r3:+.1%} | {r1:.4f} | {(pic[1] - r1) / r1:+.1%} | {pk:.3f} | "
              f"{(pic[2] - pk) / pk:+.1%} |")
    if a.transient is not None:
        tr = read_columns(a.transient)
        r3, r1 = np.interp(0.3, tr["t_star"], tr["R_star"]), np.interp(1.0, tr["t_star"], tr["R_star"])
        pk = float(np.max(tr["P_star"]))
        print(f"| leak-off = transient (closed-model run) | {r3:.4f} | {(pic[0] - r3) / r3:+.1%} | {r1:.4f} | "
              f"{(pic[1] - r1) / r1:+.1%} | {pk:.3f} | {(pic[2] - pk) / pk:+.1%} |")

    # series + figure
    out_cols = {"t_s": ev, "t_star": ev / tc, "u_leak_measured_m_s": u_meas}
    out_cols.update({f"u_{k}": v for k, v in closures.items()})
    with open(a.out / "s4_closures.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([k.replace(",", "").replace(" ", "_") for k in out_cols])
        w.writerows(zip(*out_cols.values()))
    _figure(a.out / "s4_closures.png", p, m, ev, u_meas, closures, P_sols, R_runs, rows, base)
    print(f"\nwall {time.perf_counter() - t_start:.1f} s; figure {a.out / 's4_closures.png'}")


def _figure(path, p, m, ev, u_meas, closures, P_sols, R_runs, rows, base):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tc, L, P0 = p.t_c, p.L, p.P0
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
    ax[0].plot(ev / tc, u_meas, "k.-", label="particles (measured)")
    for k, v in closures.items():
        ax[0].plot(ev / tc, v, label=k)
    ax[0].set(xlabel="t*", ylabel="u_l [m/s]", title="leak-off at the particle run's R, P", ylim=(-3, 8))
    tt = np.linspace(0, tc, 1001)
    ax[1].plot(ev / tc, m("P_cavity_Pa", ev) / P0, "k.-", label="particles (measured)")
    ax[1].plot(base.t / tc, base.P / P0, "k--", label="paper model")
    for k, sol in P_sols.items():
        ax[1].plot(tt / tc, sol.sol(tt)[0] / P0, label=f"3.7 with measured R, R'; {k}")
    ax[1].set(xlabel="t*", ylabel="P*", title="energy equation", yscale="log")
    ax[2].plot(ev / tc, m("R_cavity_m", ev) / L, "k.-", label="particles (measured)")
    ax[2].plot(base.t / tc, base.R / L, "k--", label="paper model")
    for k, sol in R_runs.items():
        if "R_m model" in k:
            t2 = tt[tt >= sol.t[0]]
            ax[2].plot(t2 / tc, sol.sol(t2)[0] / L, label=f"3.4 with measured P, {k}")
    ax[2].set(xlabel="t*", ylabel="R*", title="ring momentum")
    for x in ax:
        x.legend(fontsize=6)
        x.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
