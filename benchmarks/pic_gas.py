"""Benchmark of the CMP-PIC gas solver against pyro2's compressible solver (2-D Sedov).

Usage::

    .venv/bin/pip install pyro-hydro        # benchmark-only extra ("bench" in pyproject.toml)
    .venv/bin/python benchmarks/pic_gas.py [--sizes 200 400 800] [--write]

Measures, in one run:

* cell updates per second (cells x full time steps / wall time, best of 3 repetitions) of
  :class:`cavitypde.pic.gas.GasStepper` (minmod MUSCL, HLLC, SSP-RK2, open sides) on a Sedov blast
  (rho = 1, P = 1e-5, E = 1 inside r = 0.1 of the centre of the unit square, as pyro2's ``sedov``);
* the same figure for pyro2's ``compressible`` solver (unsplit CTU PLM + Riemann solvers compiled
  with numba) on its ``sedov`` problem of the same size (numba compilation excluded);
* the machine's memory bandwidth from a large numpy copy (read + write bytes / time), and the fraction
  of it that the gas step achieves for the bytes it must move: 160 B per cell per step (SSP-RK2: each
  of the two stages reads and writes the 4 conserved doubles, the second one also reads U^n).

``--write`` replaces the ``## pic_gas`` section of ``benchmarks/RESULTS.md`` (other sections kept).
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
    pat = re.compile(r"^## pic_gas\n.*?(?=^## |\Z)", re.S | re.M)
    new = pat.sub(lambda m: text + "\n", old) if pat.search(old) else old.rstrip("\n") + "\n\n" + text
    path.write_text(new)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[200, 400, 800])
    ap.add_argument("--write", action="store_true", help="update benchmarks/RESULTS.md")
    ap.add_argument("--no-pyro", action="store_true", help="skip pyro2")
    args = ap.parse_args(argv)
    model, cores = machine()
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
