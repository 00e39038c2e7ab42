"""Benchmarks of the porous-flow solvers (not timed tests).  Prints a markdown section for RESULTS.md.

    .venv/bin/python benchmarks/porous.py            # steady sweeps/time vs cells, transient steps, map
    .venv/bin/python benchmarks/porous.py --cases    # also R*(t*=1), peak P* of S1-S7 (slow: ~1-3 min a run)

Steady: ergun-local and darcy at R = 10 mm, R_m = 50 mm, P = 5 P0, d_p = 400 um, relative solution change
1e-10, best of 3.  Transient: fixed-geometry implicit-Euler step (100 cells) and one coupled step of
``leak=transient`` (48 cells).  Map: ``compute_map`` at the default resolution with 2 workers.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np


def best(f, n=3):
    ts = []
    out = None
    for _ in range(n):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return min(ts), out


def steady_table():
    from cavitypde.porous import exact, radial

    med = exact.Medium(d_p=4e-4)
    rows = []
    for law in ("darcy", "ergun-local", "ergun-ambient"):
        u_ex = float(exact.steady_velocity(0.01, 0.05, 5e5, med, law, reference=True))
        for n in (50, 100, 200, 400, 800, 1600, 3200):
            t, s = best(lambda: radial.solve_steady(0.01, 0.05, 5e5, med, law, cells=n, tol=1e-10))
            rows.append((law, n, t, s.sweeps, abs(s.u_l / u_ex - 1)))
    return rows


def transient_step():
    from cavitypde.porous import exact, radial

    med = exact.Medium(d_p=9e-5)
    tau = radial.relaxation_time_estimate(0.01, 0.05, 3e5, med)
    t0 = time.perf_counter()
    run = radial.solve_transient(0.01, 0.05, 3e5, med, "ergun-local", t_end=tau, cells=100, dt_max=tau / 100,
                                 growth=1.2)
    dt = time.perf_counter() - t0
    return dt / (run.t.size - 1), run.sweeps / (run.t.size - 1)


def coupled_step():
    from cavitypde.cases import load_case
    from cavitypde.porous.coupled import solve_transient

    p = load_case("S3").params.replace(t_end_star=0.05, leak="transient", n_out=20)
    t0 = time.perf_counter()
    r = solve_transient(p, cells=48)
    dt = time.perf_counter() - t0
    return dt / r.extra["n_steps"], r.extra["sweeps"] / r.extra["n_steps"], r.extra["n_steps"]


def resolved_call():
    from cavitypde.cases import load_case
    from cavitypde.porous.resolved import resolved_leakoff

    out = {}
    for rd in ("ambient", "local"):
        p = load_case("S6").params.replace(re_density=rd)
        n = 300
        t0 = time.perf_counter()
        for i in range(n):
            resolved_leakoff(p, 0.01 + 1e-5 * i, 0.096, 4e5)
        out[rd] = (time.perf_counter() - t0) / n
    return out


def map_time():
    from cavitypde.porous.leakmap import compute_map

    t0 = time.perf_counter()
    cols = compute_map(workers=2, progress=False)
    t2 = time.perf_counter() - t0
    t0 = time.perf_counter()
    compute_map(workers=1, progress=False)
    t1 = time.perf_counter() - t0
    return t2, t1, cols["P_ratio"].size


def cases_table():
    from cavitypde.cases import load_case
    from cavitypde.model import symmetric
    from cavitypde.porous.coupled import solve_transient

    rows = []
    for cid in ("S1", "S2", "S3", "S4", "S5", "S6", "S7"):
        p = load_case(cid).params
        a = symmetric.solve(p)
        b = symmetric.solve(p.replace(leak="resolved"))
        t0 = time.perf_counter()
        c = solve_transient(p.replace(leak="transient"), cells=32)
        rows.append((cid, a.R_star[-1], b.R_star[-1], c.R_star[-1], a.P_star.max(), b.P_star.max(), c.P_star.max(),
                     time.perf_counter() - t0, c.extra["n_steps"]))
        print(rows[-1], flush=True)
    return rows


def n1_audit_time(solver_name="lu-reuse", t_stars=(0.002, 0.005, 0.01, 0.02, 0.05)):
    """Wall and CPU time of ``porous.leakoff2d.audit`` for N1 at the times of docs/leakoff2d.md section 5
    (resolution 32, ergun-ambient), and its rows."""
    from cavitypde.cases import load_case
    from cavitypde.porous.leakoff2d import audit

    p = load_case("N1").params
    t0, c0 = time.perf_counter(), time.process_time()
    cols = audit(p, t_stars, solver=_bed2d_solver(solver_name))
    return time.perf_counter() - t0, time.process_time() - c0, cols


BED2D_SOLVERS = ("LU", "lu-reuse", "ilu")


def _bed2d_solver(name):
    from cavitypde.porous.problem import SparseSolver, fipy_lu_solver, iterative_solver

    if name == "LU":
        return fipy_lu_solver()
    if name == "PCG+ILU":
        return iterative_solver()
    return SparseSolver(name)


def bed2d_table(resolutions=(44, 88, 176), laws=("darcy", "ergun-local"), solvers=BED2D_SOLVERS):
    """2-D steady bed solve (circle a = 10 mm at depth 20 mm, default bed 0.8 x 0.4 m, P = 5 P0, d_p = 400 um)
    with each linear solver: ``LU`` = FiPy's SciPy LU (``problem.fipy_lu_solver``, the old default),
    ``lu-reuse`` (the default, ``problem.SparseSolver``), ``lu`` (splu per sweep), ``ilu`` (spilu + GMRES),
    ``PCG+ILU`` (FiPy's PCG with its ILU: at 2e4 cells it had not finished one Ergun solve in 10 min on
    2026-12-15, so it is not in the default list); ``newton`` = ``solve_steady(method="newton")``.  Wall and CPU (process) time of the solve; the mesh
    build (cached afterwards) timed apart."""
    from cavitypde.porous import bed2d, meshes
    from cavitypde.porous import exact as ex

    med = ex.Medium(d_p=4e-4)
    g = bed2d.circle_geometry(0.01, 0.02)
    rows = []
    for n in resolutions:
        t0 = time.perf_counter()
        path = meshes.bed_mesh_file(g, n)
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        md = meshes.read_mesh(path)
        t_read = time.perf_counter() - t0
        for law in laws:
            ref = None
            for name in solvers:
                load = os.getloadavg()[0]
                t0, c0 = time.perf_counter(), time.process_time()
                if name == "newton":  # GasFlowProblem.newton (its own symmetric-ordering LU reuse)
                    s = bed2d.solve_steady(g, 5e5, med, law, mesh=md, method="newton")
                else:
                    s = bed2d.solve_steady(g, 5e5, med, law, mesh=md, solver=_bed2d_solver(name))
                t, c = time.perf_counter() - t0, time.process_time() - c0
                lin = s.extra.get("linear_solver") or {}
                dP = 0.0 if ref is None else float(np.max(np.abs(s.P - ref.P)) / 5e5)
                ref = ref or s
                rows.append((n, md.n_cells, law, name, t, c, s.sweeps, lin.get("factorizations", s.sweeps),
                             lin.get("fallbacks", 0), s.mdot_cavity, dP, load, t_build, t_read))
                print(rows[-1], flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", action="store_true")
    ap.add_argument("--bed2d-only", action="store_true", help="only the 2-D bed table")
    ap.add_argument("--resolutions", type=int, nargs="+", default=[44, 88, 176], help="bed resolutions")
    ap.add_argument("--solvers", nargs="+", default=list(BED2D_SOLVERS),
                    help="LU | lu | lu-reuse | ilu | PCG+ILU (the last is very slow) | newton (Newton, not a linear solver)")
    ap.add_argument("--laws", nargs="+", default=["darcy", "ergun-local"])
    ap.add_argument("--n1-audit", action="store_true", help="only time the N1 audit (LU and lu-reuse)")
    a = ap.parse_args()
    import fipy
    import numpy

    if a.n1_audit:
        for name in ("lu-reuse", "LU"):
            load = os.getloadavg()[0]
            t, c, cols = n1_audit_time(name)
            print(f"N1 audit ({name}): wall {t:.1f} s, CPU {c:.1f} s, load {load:.1f}; "
                  f"cells {cols['n_cells'].tolist()}; model/2-D {np.round(cols['ratio_mdot_model_to_2d'], 3).tolist()}",
                  flush=True)
        return
    if a.bed2d_only:
        _print_bed2d(a)
        return

    cpu = platform.processor() or platform.machine()
    print(f"## porous\n\n`benchmarks/porous.py` on {cpu}, {os.cpu_count()} cores, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; fipy {fipy.__version__}, numpy {numpy.__version__}; "
          f"load average at start {os.getloadavg()[0]:.1f}.\n")
    print("Steady ring solve (R = 10 mm, R_m = 50 mm, P = 5 P0, d_p = 400 um; SciPy LU; Picard + Anderson to a "
          "relative change of 1e-10; best of 3):\n")
    print("| law | cells | time [s] | sweeps | error of u_l vs exact |\n|---|---|---|---|---|")
    for law, n, t, sw, e in steady_table():
        print(f"| {law} | {n} | {t:.3f} | {sw} | {e:.2e} |")
    ts, ss = transient_step()
    print(f"\nTransient, fixed geometry (100 cells, ergun-local): {1e3 * ts:.1f} ms per implicit-Euler step, "
          f"{ss:.1f} Picard sweeps per step.")
    tc, sc, nc = coupled_step()
    print(f"Coupled `leak=transient` (S3 to t* = 0.05, 48 cells): {1e3 * tc:.0f} ms per coupled step "
          f"({sc:.1f} sweeps per step over the secant trials, {nc} steps).")
    rc = resolved_call()
    print(f"`resolved_leakoff` scalar call: ambient {1e3 * rc['ambient']:.2f} ms, local {1e3 * rc['local']:.3f} ms.")
    t2, t1, npts = map_time()
    print(f"`leakoff-map` default resolution ({npts} points, 2 FiPy solves each): {t2:.1f} s with 2 workers, "
          f"{t1:.1f} s with 1.")
    _print_bed2d(a)
    if a.cases:
        print("\n| case | R*(1) eq. 3.14 | R*(1) resolved | R*(1) transient | peak P* 3.14 | peak P* resolved | "
              "peak P* transient | transient run [s] | steps |\n|---|---|---|---|---|---|---|---|---|")
        for r in cases_table():
            print(f"| {r[0]} | {r[1]:.4f} | {r[2]:.4f} | {r[3]:.4f} | {r[4]:.3f} | {r[5]:.3f} | {r[6]:.3f} | "
                  f"{r[7]:.0f} | {r[8]} |")


def _print_bed2d(a):
    print(f"\n2-D bed, steady (circle 10 mm at depth 20 mm, bed 0.8 x 0.4 m, P = 5 P0, d_p = 400 um; Picard to "
          f"1e-10; one run; mesh built once by gmsh and cached; {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}):\n")
    print("| resolution | cells | law | linear solver | solve wall [s] | solve CPU [s] | sweeps | LU factorisations | "
          "fallbacks | mdot_cavity [kg/m/s] | max dP/P_c vs LU | load | gmsh build [s] | read [s] |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in bed2d_table(tuple(a.resolutions), tuple(a.laws), tuple(a.solvers)):
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]:.2f} | {r[5]:.2f} | {r[6]} | {r[7]} | {r[8]} | {r[9]:.6g} | "
              f"{r[10]:.1e} | {r[11]:.1f} | {r[12]:.2f} | {r[13]:.2f} |")


if __name__ == "__main__":
    main()
