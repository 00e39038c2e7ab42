"""Benchmark of the CMP-PIC particle phase: parcel-steps per second in a packed bed.

Usage::

    .venv/bin/python benchmarks/pic_parcels.py [--sizes 1000 10000 100000] [--steps 20] [--write]

A packed bed of N parcels (a staggered lattice of polydisperse disks in contact, r = 1 mm +-10 %,
about 4 parcels per gas cell, walls on three sides, open top) with small random velocities
(0.05 m/s) under gravity, in air at rest, advanced by :class:`cavitypde.pic.coupling.CoupledStepper`
with one DEM sub-step per gas step (the gas step is set to the DEM sub-step), for ``--steps`` steps
after two warm-up steps.  Reported per N:

* parcel-steps/s = N x DEM sub-steps / (wall time less the gas step), the particle phase's throughput;
* the share of each part: mapping (deposition of volume and momentum, alpha_g), coupling (cell drag,
  pair exchange, interpolation, gas sources), contact search (Verlet-list checks and rebuilds),
  contact forces (pair and wall kernels), integration (velocity Verlet and contact opening/closing),
  and the gas step (reported, not counted in parcel-steps/s);
* the growth exponent of the cost between sizes (N log N would be ~1.1).

``--write`` replaces the ``## pic parcels`` section of ``benchmarks/RESULTS.md`` (other sections kept).
"""

from __future__ import annotations

import argparse
import datetime
import math
import re
import time
from collections import defaultdict
from pathlib import Path

import numpy as np


def packed_bed(n, seed=0, r=1e-3, depth=0.01):
    """N parcels on a staggered lattice of pitch 2 r (touching), radii r (1 +- 0.1)."""
    from cavitypde.pic.parcels import Parcels

    rng = np.random.default_rng(seed)
    ncol = int(math.ceil(math.sqrt(n)))
    nrow = int(math.ceil(n / ncol))
    a = 2.0 * r
    i, j = np.meshgrid(np.arange(ncol), np.arange(nrow), indexing="ij")
    i, j = i.ravel()[:n], j.ravel()[:n]
    x = np.column_stack([(i + 0.5 + 0.5 * (j % 2)) * a, (j + 0.5) * a * math.sqrt(3) / 2])
    rad = r * (1.0 + 0.1 * rng.uniform(-1, 1, n)) * 0.98
    p = Parcels.from_radii(x, rad, depth, v=rng.normal(0, 0.05, (n, 2)))
    width, height = (ncol + 1) * a, (nrow + 2) * a
    return p, width, height


class Timers:
    def __init__(self):
        self.t = defaultdict(float)

    def wrap(self, obj, name, label, subtract=None):
        f = getattr(obj, name)

        def timed(*a, **k):
            t0 = time.perf_counter()
            out = f(*a, **k)
            self.t[label] += time.perf_counter() - t0
            return out

        setattr(obj, name, timed)


def run_size(n, steps):
    import cavitypde.pic.coupling as cp
    from cavitypde.pic.dem import DEMParams
    from cavitypde.pic.params import GasParams
    from cavitypde.pic.parcels import ParcelParams

    p, width, height = packed_bed(n)
    h = 4e-3                                                  # ~4 parcels (r = 1 mm) per cell
    nx, ny = max(2, int(math.ceil(width / h))), max(2, int(math.ceil(height / h)))
    gp = GasParams(nx=nx, ny=ny, lx=nx * h, ly=ny * h, bc=("wall", "wall", "wall", "open"))
    W = np.zeros((4, nx, ny))
    W[0], W[3] = 1.18, 1e5
    pp = ParcelParams(d_p=1e-3, depth=0.01, gravity=(0.0, -9.81))
    dp = DEMParams.for_parcels(float(p.M.min()), float(p.r.min()), 0.5, skin=2e-4)
    st = cp.CoupledStepper(gp, pp, dp, p, W)
    dt = st.dem.dt_max()
    T = Timers()
    # mapping / coupling / gas / contacts / integration
    T.wrap(st, "_deposit", "mapping")
    T.wrap(cp, "drag_exchange", "coupling: pair exchange")
    T.wrap(cp, "interpolate", "coupling: interpolation")
    T.wrap(st.gas, "step", "gas step")
    T.wrap(st.dem.nlist, "update", "contact search")
    import cavitypde.pic.dem as dm

    from cavitypde.pic import _compiled

    T.wrap(dm, "contact_forces", "contact forces")
    T.wrap(_compiled, "contact_forces_loop", "contact forces")
    T.wrap(dm, "wall_forces", "contact forces")
    T.wrap(_compiled, "drag_exchange_loop", "coupling: pair exchange")
    for _ in range(2):
        st.step(dt)
    T.t.clear()
    st.dem.n_substeps = 0
    b0 = st.dem.nlist.n_builds
    t0 = time.perf_counter()
    for _ in range(steps):
        st.step(dt)
    wall = time.perf_counter() - t0
    sub = st.dem.n_substeps
    parts = dict(T.t)
    # contact search is called inside forces: take it out of the force time
    known = parts.get("mapping", 0) + parts.get("coupling: pair exchange", 0) \
        + parts.get("coupling: interpolation", 0) + parts.get("gas step", 0) \
        + parts.get("contact forces", 0) + parts.get("contact search", 0)
    parts["integration and the rest"] = max(wall - known, 0.0)
    part_time = wall - parts.get("gas step", 0.0)
    return {"n": n, "cells": nx * ny, "substeps": sub, "wall_s": wall, "particle_s": part_time,
            "rate": n * sub / part_time, "rebuilds": st.dem.nlist.n_builds - b0, "pairs":
            len(st.dem.nlist.pairs), "parts": parts}


def machine():
    import os
    import platform
    import subprocess

    model, cores = platform.processor() or "unknown", os.cpu_count()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return model, cores


def table(results):
    lines = ["| N parcels | cells | parcel-steps/s | mapping | coupling | contact search | contact forces"
             " | integration, rest | gas step (not counted) | Verlet rebuilds / steps |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        P = r["parts"]
        tot = r["wall_s"]
        sh = lambda *k: 100 * sum(P.get(x, 0.0) for x in k) / tot
        lines.append(f"| {r['n']:,} | {r['cells']:,} | {r['rate']:.3g} | {sh('mapping'):.0f} % | "
                     f"{sh('coupling: pair exchange', 'coupling: interpolation'):.0f} % | "
                     f"{sh('contact search'):.0f} % | {sh('contact forces'):.0f} % | "
                     f"{sh('integration and the rest'):.0f} % | {sh('gas step'):.0f} % | "
                     f"{r['rebuilds']} / {r['substeps']} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    results = []
    for n in a.sizes:
        r = run_size(n, a.steps)
        results.append(r)
        print(f"N = {n}: {r['rate']:.3g} parcel-steps/s ({r['wall_s']:.2f} s for {r['substeps']} "
              f"sub-steps, {r['pairs']} candidate pairs)", flush=True)
    tab = table(results)
    print(tab)
    growth = ""
    if len(results) >= 2:
        c = [r["particle_s"] / r["substeps"] for r in results]
        ns = [r["n"] for r in results]
        k = np.polyfit(np.log(ns), np.log(c), 1)[0]
        growth = f"Cost per sub-step grows as N^{k:.2f} over N = {ns[0]:,}..{ns[-1]:,}."
        print(growth)
    if a.write:
        import os

        from cavitypde.pic import _compiled

        model, cores = machine()
        load = os.getloadavg()[0]
        kern = ("numba kernels for the contacts and the exchange" if _compiled.use_compiled()
                else "numpy only")
        body = (f"## pic parcels\n\nMachine: {model}, {cores} cores (shared with other jobs, load "
                f"average {load:.1f} during the run), {datetime.date.today().isoformat()}; {kern}, "
                f"`python benchmarks/pic_parcels.py "
                f"--sizes {' '.join(map(str, a.sizes))} --steps {a.steps}`.\n\n{tab}\n\n{growth}\n")
        path = Path(__file__).with_name("RESULTS.md")
        text = path.read_text() if path.exists() else ""
        pat = re.compile(r"^## pic parcels\n.*?(?=^## |\Z)", re.S | re.M)
        text = pat.sub(body + "\n", text) if pat.search(text) else text.rstrip() + "\n\n" + body
        path.write_text(text)


if __name__ == "__main__":
    main()
