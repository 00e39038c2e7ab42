"""Benchmark of the CMP-PIC gas solver against pyro2's compressible solver (2-D Sedov).

Usage::

    .venv/bin/pip install pyro-hydro        # benchmark-only extra ("bench" in pyproject.toml)
    .venv/bin/python benchmarks/pic_gas.py [--sizes 200 400 800] [--write]
    .venv/bin/python benchmarks/pic_gas.py --compiled [--write]   # numpy vs compiled gas step

Measures, in one run:

* cell updates per second (cells x full time steps / wall time, best of 3 repetitions) of
  :class:`cavitypde.pic.gas.GasStepper` (minmod MUSCL, HLLC, SSP-RK2, open sides) on a Sedov blast
  (rho = 1, P = 1e-5, E = 1 inside r = 0.1 of the centre of the unit square, as pyro2's ``sedov``);
* the same figure for pyro2's ``compressible`` solver (unsplit CTU PLM + Riemann solvers compiled
  with numba) on its ``sedov`` problem of the same size (numba compilation excluded);
* the machine's memory bandwidth from a large numpy copy (read + write bytes / time), and the fraction
  of it that the gas step achieves for the bytes it must move: 160 B per cell per step (SSP-RK2: each
  of the two stages reads and writes the 4 conserved doubles, the second one also reads U^n).

``--compiled`` instead times one gas step with the numpy right-hand side and with the compiled loops
(:mod:`cavitypde.pic._compiled_gas`, numba) at 67^2, 117 x 103 and 400^2 cells, on the gas step of a
coupled cavity run (a synthetic bed, :func:`bed_stepper`) and on the Sedov problem.

``--write`` replaces the ``## pic_gas`` section of ``benchmarks/RESULTS.md`` (other sections kept; with
``--compiled`` only its ``### Compiled gas step`` part).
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

BYTES_PER_CELL_STEP = 160.0


def machine():
    model, cores = platform.processor() or "unknown", os.cpu_count()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
            if line.startswith("CPU(s):"):
                cores = int(line.split(":", 1)[1])
    except (OSError, subprocess.CalledProcessError):
        pass
    return model, cores


def bandwidth(n=2**25, reps=5):
    """Copy bandwidth [B/s] of an n-double numpy copy (read + write), best of ``reps``."""
    a = np.ones(n)
    b = np.empty_like(a)
    np.copyto(b, a)
    best = math.inf
    for _ in range(reps):
        t = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t)
    return 2 * a.nbytes / best


def sedov_state(n, r_init=0.1, e_sedov=1.0, gamma=1.4, nsub=4):
    """pyro2's Sedov initial data on an n x n unit square (sub-sampled energy deposit)."""
    h = 1.0 / n
    x = (np.arange(n) + 0.5) * h
    sub = (np.arange(nsub) + 0.5) / nsub * h - 0.5 * h
    xs = (x[:, None] + sub[None, :]).ravel()
    XS, YS = np.meshgrid(xs, xs, indexing="ij")
    inside = (np.hypot(XS - 0.5, YS - 0.5) <= r_init).reshape(n, nsub, n, nsub).sum(axis=(1, 3))
    p = (inside * (gamma - 1.0) * e_sedov / (math.pi * r_init**2)
         + (nsub * nsub - inside) * 1e-5) / (nsub * nsub)
    W = np.zeros((4, n, n))
    W[0] = 1.0
    W[3] = p
    return W


def ours(n, steps, reps=3):
    from cavitypde.pic.gas import GasStepper, conserved
    from cavitypde.pic.params import GasParams

    pr = GasParams(nx=n, ny=n, lx=1.0, ly=1.0, bc="open", p_far=1e-5, rho_far=1.0, cfl=0.5)
    st = GasStepper(pr)
    U = conserved(sedov_state(n), st.alpha, pr.gamma)
    t = 0.0
    dt = st.max_dt(U)
    U = st.step(U, dt, t)                          # warm-up
    best = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(steps):
            dt = st.max_dt(U)
            U = st.step(U, dt, t)
            t += dt
        best = min(best, time.perf_counter() - t0)
    assert st.n_floor_p == 0 and st.n_floor_rho == 0 and np.all(np.isfinite(U))
    return n * n * steps / best


def pyro(n, steps, reps=3):
    from pyro import Pyro

    p = Pyro("compressible")
    p.initialize_problem("sedov", inputs_dict={"mesh.nx": n, "mesh.ny": n, "driver.max_steps": 10**7,
                                               "driver.tmax": 1e9, "io.do_io": 0, "vis.dovis": 0})
    p.single_step()                                # numba compilation
    best = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(steps):
            p.single_step()
        best = min(best, time.perf_counter() - t0)
    return n * n * steps / best


def bed_stepper(nx, ny, kernel, cell=4.0e-3):
    """The gas step of a coupled cavity run, synthetic: 4 mm cells, a granular ring (alpha_g
    0.4-0.55, seeded per cell, between 0.1 and 0.35 of the domain, edge cells by their covered
    fraction), a radial flow through it, the series edge drag as f_d, q_d, parcel velocities u_p,
    S4's injection, steady jumps, balanced drag, the solid-side jump force and no nozzling energy
    (as ``CoupledStepper`` runs it).  Returns (stepper, U)."""
    from cavitypde.pic import drag
    from cavitypde.pic.coupling import edge_beta
    from cavitypde.pic.gas import GasStepper, conserved
    from cavitypde.pic.params import GasParams

    lx, ly = nx * cell, ny * cell
    pr = GasParams(nx=nx, ny=ny, lx=lx, ly=ly, Q_E=5.6e5, t_inj=0.01, porosity_jump="steady",
                   drag_scheme="balanced")
    x = pr.x_centres()[:, None] - 0.5 * lx
    y = pr.y_centres()[None, :] - 0.5 * ly
    r = np.hypot(x, y)
    L = min(lx, ly)
    cover = np.clip((r - 0.1 * L) / cell + 0.5, 0, 1) * np.clip((0.35 * L - r) / cell + 0.5, 0, 1)
    rng = np.random.default_rng(0)
    # deposited parcels: alpha_g differs from cell to cell (0.4-0.55), so every face in the bed
    # carries a steady-jump state, as in a coupled run (S4: 43 % of the faces)
    alpha = 1.0 - cover * (0.6 - 0.15 * rng.random((nx, ny)))
    W = np.zeros((4, nx, ny))
    W[0] = pr.rho_far[0] * (1 + 0.05 * rng.random((nx, ny)))
    W[3] = pr.p_far[0] * (1 + 0.2 * np.exp(-(r / (0.2 * L)) ** 2))
    ur = 2.0 * np.minimum(1.0, 0.1 * L / np.maximum(r, 1e-9))
    W[1], W[2] = ur * x / np.maximum(r, 1e-9), ur * y / np.maximum(r, 1e-9)
    up = 0.1 * W[1:3] * (cover > 0)
    a_s = 1.0 - alpha
    slip = np.hypot(W[1] - up[0], W[2] - up[1])
    beta = drag.blended_beta(alpha, W[0], slip, 2e-3, 1.8e-5)
    beta = np.where(a_s > 0, edge_beta(beta, alpha, a_s, W[0], slip, 2e-3, 1.8e-5, 0.4, pr.bc), 0.0)
    f_d = -beta * (W[1:3] - up)
    st = GasStepper(pr, alpha_g=alpha, u_p=up, f_d=f_d, q_d=f_d[0] * up[0] + f_d[1] * up[1])
    st.solid_jump_force = True
    st.nozzling_energy = False
    st.kernel = kernel
    return st, conserved(W, alpha, pr.gamma)


def sedov_stepper(nx, ny, kernel):
    """The 2-D Sedov problem of :func:`ours` on an nx x ny grid of the unit square's cell size."""
    from cavitypde.pic.gas import GasStepper, conserved
    from cavitypde.pic.params import GasParams

    n = max(nx, ny)
    pr = GasParams(nx=nx, ny=ny, lx=nx / n, ly=ny / n, bc="open", p_far=1e-5, rho_far=1.0, cfl=0.5)
    st = GasStepper(pr)
    st.kernel = kernel
    W = sedov_state(n)[:, (n - nx) // 2:(n - nx) // 2 + nx, (n - ny) // 2:(n - ny) // 2 + ny]
    return st, conserved(np.ascontiguousarray(W), st.alpha, pr.gamma)


def step_time(make, nx, ny, kernel, reps=3, budget=1.0, threads=1, clock=time.process_time):
    """Seconds (CPU by default) of one gas step (max_dt + SSP-RK2 step), best of ``reps`` runs of
    k steps (k sized to about ``budget`` seconds of the numpy form); compilation excluded."""
    st, U = make(nx, ny, kernel)
    st.threads = threads
    t = 0.0
    U = st.step(U, st.max_dt(U), t)                # warm-up (numba compiles or loads its cache)
    k = max(2, int(budget / (2.2e-6 * nx * ny)) // (4 if kernel == "compiled" else 1))
    best = math.inf
    for _ in range(reps):
        Ur = U
        t0 = clock()
        for _ in range(k):
            Ur = st.step(Ur, st.max_dt(Ur), t)
        best = min(best, (clock() - t0) / k)
    assert np.all(np.isfinite(Ur))
    return best


def compiled_rows(grids):
    """(set-up, nx, ny, numpy s/step, compiled s/step, wall s/step serial, wall s/step 2 threads)
    for each grid and set-up."""
    rows = []
    for name, make in (("bed", bed_stepper), ("sedov", sedov_stepper)):
        for nx, ny in grids:
            a = step_time(make, nx, ny, "numpy")
            b = step_time(make, nx, ny, "compiled")
            w1 = step_time(make, nx, ny, "compiled", clock=time.perf_counter)
            w2 = step_time(make, nx, ny, "compiled", threads=2, clock=time.perf_counter)
            rows.append((name, nx, ny, a, b, w1, w2))
            print(f"{name} {nx} x {ny}: numpy {a * 1e3:.2f} ms, compiled {b * 1e3:.2f} ms, "
                  f"{a / b:.1f}x; wall 1 thread {w1 * 1e3:.2f} ms, 2 threads {w2 * 1e3:.2f} ms",
                  flush=True)
    return rows


def compiled_section(rows, model, cores, load):
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    import numba

    lines = ["### Compiled gas step (`--compiled`)", "",
             f"`benchmarks/pic_gas.py --compiled` on {model}, {cores} cores, {date}; numpy "
             f"{np.__version__}, numba {numba.__version__}; load average before / after "
             f"{load[0]:.1f} / {load[1]:.1f} (the 2 cores are shared: CPU times, best of 3).",
             "CPU time of one gas step (max_dt + SSP-RK2 step, 2 right-hand sides) with the numpy",
             "right-hand side and with the compiled loops of `pic/_compiled_gas.py` (serial).",
             "`bed`: the gas step of a coupled cavity run (4 mm cells, a granular ring whose alpha_g",
             "varies per cell, 0.4-0.55, so that 36 % of the faces carry a steady-jump state, S4 has",
             "43 %; balanced drag, series edge drag as f_d, q_d, u_p, injection, the solid-side jump",
             "force); `sedov`: the gas-only Sedov problem of the table above.", "",
             "The last two columns are wall times of the compiled step, serial and with",
             "`threads = 2` (`CAVITYPDE_THREADS=2`: the x and the y faces at once); on a loaded",
             "machine the second thread finds no free core.", "",
             "| set-up | grid | numpy [ms/step] | compiled [ms/step] | speed-up | compiled [cells/s] "
             "| wall, 1 thread [ms] | wall, 2 threads [ms] |",
             "|---|---|---|---|---|---|---|---|"]
    for name, nx, ny, a, b, w1, w2 in rows:
        lines.append(f"| {name} | {nx} x {ny} | {a * 1e3:.2f} | {b * 1e3:.2f} | {a / b:.1f}x "
                     f"| {nx * ny / b:.3g} | {w1 * 1e3:.2f} | {w2 * 1e3:.2f} |")
    lines.append("")
    return "\n".join(lines)


def section(rows, bw, model, cores):
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = ["## pic_gas", "",
             f"`benchmarks/pic_gas.py` on {model}, {cores} cores, {date}; numpy {np.__version__}.",
             "Cell updates per second (cells x full time steps / wall time, best of 3) of the",
             "CMP-PIC gas step (minmod MUSCL-HLLC, SSP-RK2, 2 stages) and of pyro2's `compressible`",
             "solver (unsplit CTU, numba), both on the 2-D Sedov problem of the same size.",
             f"Memory bandwidth (numpy copy, read + write): {bw / 1e9:.2f} GB/s; the bandwidth fraction",
             f"counts {BYTES_PER_CELL_STEP:.0f} B per cell per step.", "",
             "| grid | cavitypde [cells/s] | pyro2 [cells/s] | ratio | bandwidth fraction |",
             "|---|---|---|---|---|"]
    for n, a, b in rows:
        ratio = f"{a / b:.1f}x" if b else "n/a"
        bs = f"{b:.3g}" if b else "n/a"
        lines.append(f"| {n}^2 | {a:.3g} | {bs} | {ratio} | {a * BYTES_PER_CELL_STEP / bw:.1%} |")
    lines.append("")
    return "\n".join(lines)


def write_section(text, path):
    path = Path(path)
    old = path.read_text() if path.exists() else "# Benchmark results\n\n"
    # up to the next section or the first ### part (the --compiled and N1 parts are kept)
    pat = re.compile(r"^## pic_gas\n.*?(?=^## |^### |\Z)", re.S | re.M)
    new = pat.sub(lambda m: text + "\n", old) if pat.search(old) else old.rstrip("\n") + "\n\n" + text
    path.write_text(new)


def write_subsection(text, path):
    """Replace (or append) the ``### Compiled gas step`` part at the end of ``## pic_gas``."""
    path = Path(path)
    old = path.read_text()
    sec = re.compile(r"^## pic_gas\n.*?(?=^## |\Z)", re.S | re.M)
    m = sec.search(old)
    if m is None:
        path.write_text(old.rstrip("\n") + "\n\n## pic_gas\n\n" + text)
        return
    body = m.group(0)
    sub = re.compile(r"^### Compiled gas step.*?(?=^## |^### |\Z)", re.S | re.M)
    if sub.search(body):
        body = sub.sub(lambda _: text + "\n", body)
    else:
        body = body.rstrip("\n") + "\n\n" + text + "\n"
    path.write_text(old[:m.start()] + body + old[m.end():])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[200, 400, 800])
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    ap.add_argument("--no-pyro", action="store_true", help="skip pyro2")
    ap.add_argument("--compiled", action="store_true",
                    help="only the numpy vs compiled gas step at 67^2, 117 x 103 and 400^2")
    args = ap.parse_args(argv)
    model, cores = machine()
    if args.compiled:
        load0 = os.getloadavg()[0]
        rows = compiled_rows([(67, 67), (117, 103), (400, 400)])
        text = compiled_section(rows, model, cores, (load0, os.getloadavg()[0]))
        print()
        print(text)
        if args.write:
            write_subsection(text, Path(__file__).with_name("RESULTS.md"))
        return 0
    bw = bandwidth()
    print(f"{model}, {cores} cores; copy bandwidth {bw / 1e9:.2f} GB/s")
    rows = []
    for n in args.sizes:
        steps = max(2, int(2e6 / (n * n)))
        a = ours(n, steps)
        b = None
        if not args.no_pyro:
            try:
                b = pyro(n, max(1, steps // 2))
            except ImportError:
                print("pyro2 not installed: .venv/bin/pip install pyro-hydro")
        rows.append((n, a, b))
        print(f"{n}^2: cavitypde {a:.3g} cells/s, pyro2 {b if b is None else f'{b:.3g}'} cells/s"
              + (f", ratio {a / b:.1f}x" if b else "")
              + f", bandwidth fraction {a * BYTES_PER_CELL_STEP / bw:.1%}", flush=True)
    text = section(rows, bw, model, cores)
    print()
    print(text)
    if args.write:
        write_section(text, Path(__file__).with_name("RESULTS.md"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
