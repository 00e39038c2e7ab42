"""Benchmark of the CMP-PIC particle phase: parcel-steps per second in a packed bed.

Usage::

    nice .venv/bin/python benchmarks/pic_parcels.py [--sizes 1000 10000 100000] [--steps 20] [--numpy]
        [--threads 1 2] [--bed lattice|settled|both]
        [--write]

A packed bed of N parcels (r = 1 mm +-10 %, about 4 parcels per gas cell, walls on three sides,
open top) under gravity, in air at rest, advanced by :class:`cavitypde.pic.coupling.CoupledStepper`
with one DEM sub-step per gas step (the gas step is set to the DEM sub-step; the gas CFL step of
this bed, 2.2e-6 s, is below the DEM sub-step, 2.8e-6 s, so a run at its own step takes one DEM
sub-step per gas step too), for ``--steps`` steps after two warm-up steps.  Two beds (``--bed``):

* ``lattice`` (default; the bed of every earlier recorded run): a staggered lattice of pitch 2 r
  whose disks of radius 0.98 r (1 +- 0.1) overlap by up to 16 % of r, with random velocities of
  0.05 m/s.  The overlaps push it apart at up to ~5 m/s: a bed that is packed at the start and
  loosens, with a Verlet rebuild every 8-10 steps (5 in 40, 7 in 60 steps at 1e4).
* ``settled``: the settled template of :func:`cavitypde.pic.packing.prepare_bed` (the bed
  preparation of section 6.2: settled under gravity, radii rescaled to alpha_d = 0.60; ``nx = ny =
  ceil(sqrt(N))`` for N <= 1e4, else side by side copies of the 100 x 100 template), at rest, without
  its contact springs (the same DEM parameters as the lattice): the packed bed at rest of a cavity
  run's far field, which hardly ever rebuilds.  Its template is settled once (~1 min for 1e4
  parcels on this machine) and cached in the user cache folder (:func:`cavitypde.pic.packing.
  cache_dir`).  N is the template's (1,024 for 1e3).

Reported per N:

* parcel-steps/s = N x DEM sub-steps / (wall time less the gas step), the particle phase's throughput,
  and the same from the median step (robust to other jobs on a shared machine) and from the fastest
  step (the one they disturbed least); the same from the CPU time of the process (all threads);
* the share of each part in the median step (medians per part over the steps): deposit (volume,
  momentum, alpha_g, u_p), exchange (cell drag with the series edges, the (N, 9) pair impulses and
  the gas's sources), forces (interpolated grad P and steady-jump force, the DEM's constant force),
  post-DEM (drag energy correction, compression work, drag heat, the new stencil and deposits),
  contact search (Verlet-list checks, rebuilds, history carry), DEM sub-step (contact forces,
  velocity Verlet, opening/closing, energy account), rest (the step's glue: the gas's
  ``set_coupling``, primitive variables, checks), and the gas step (reported, not counted in
  parcel-steps/s);
* the median CPU time of the process per step and per part [ms] (all threads; on a machine shared
  with other jobs the CPU time moves far less than the wall time, so compare code versions by it);
* the growth exponent of the cost between sizes (N log N would be ~1.1).

With numba installed the compiled kernels are used (``--numpy`` adds a run with
``CAVITYPDE_NO_NUMBA=1``, the numpy formulation, in the same process).

``--reference PYTHON`` runs the DEM alone side by side with LAMMPS (the same bed, contact law, walls,
gravity, dt, skin and rebuild rule; best of 3 runs each), ``PYTHON`` being the interpreter of a
separate venv with the PyPI wheels ``lammps`` and ``mpich`` (its MPI library), e.g.::

    python -m venv .venv-ref && .venv-ref/bin/pip install lammps mpich
    nice .venv/bin/python benchmarks/pic_parcels.py --numpy --reference .venv-ref/bin/python --write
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
    """Inclusive wall time of wrapped callables, by label."""

    def __init__(self):
        self.t = defaultdict(float)
        self.cpu = defaultdict(float)          # the same in CPU time of the process (all threads)

    def wrap(self, obj, name, label):
        f = getattr(obj, name)

        def timed(*a, **k):
            t0, c0 = time.perf_counter(), time.process_time()
            out = f(*a, **k)
            self.t[label] += time.perf_counter() - t0
            self.cpu[label] += time.process_time() - c0
            return out

        setattr(obj, name, timed)


PARTS = ("deposit", "exchange", "forces", "post-DEM", "contact search", "DEM sub-step", "rest",
         "gas step")


SETTLED_SIDE = 100          # the largest settled template (100 x 100 parcels); larger beds tile it


def settled_bed(n, r=1e-3, depth=0.01):
    """About N parcels of the settled template of the bed preparation (section 6.2), at rest:
    one template of ceil(sqrt(N))^2 parcels for N <= SETTLED_SIDE^2, else ceil(N / SETTLED_SIDE^2)
    copies of the SETTLED_SIDE^2 template side by side.  (parcels, width [m], height [m])."""
    from cavitypde.pic.packing import PackingParams, prepare_bed
    from cavitypde.pic.parcels import Parcels

    import os

    side = min(SETTLED_SIDE, int(math.ceil(math.sqrt(n))))
    tiles = 1 if side < SETTLED_SIDE else int(math.ceil(n / SETTLED_SIDE ** 2))
    # (settled by the compiled kernels when numba is installed, also for the numpy run: the same
    # bed, and minutes instead of an hour; the template cache keys the kernels)
    mode = os.environ.get("CAVITYPDE_NO_NUMBA")
    os.environ["CAVITYPDE_NO_NUMBA"] = "0"
    try:
        bed = prepare_bed(PackingParams(nx=side, ny=side, r=r, spread=0.1, depth=depth, damping=0.3))
    finally:
        if mode is None:
            del os.environ["CAVITYPDE_NO_NUMBA"]
        else:
            os.environ["CAVITYPDE_NO_NUMBA"] = mode
    if bed.status != 0:
        raise RuntimeError(bed.message)
    m = len(bed.x)
    x = np.concatenate([bed.x + [k * bed.width, 0.0] for k in range(tiles)])
    p = Parcels(x=x, v=np.zeros((m * tiles, 2)), w=np.zeros(m * tiles), V=np.tile(bed.V, tiles),
                r=np.tile(bed.r, tiles), rho_p=bed.rho_p)
    return p, tiles * bed.width, bed.height + 2.0 * float(bed.r.max())


def coupled_bed(n, bed="lattice"):
    """The benchmark's coupled stepper on the packed bed of N parcels (``bed`` "lattice" or
    "settled", see the module docstring) in air at rest, and its step (the DEM sub-step):
    (stepper, dt [s], cells)."""
    import cavitypde.pic.coupling as cp
    from cavitypde.pic.dem import DEMParams
    from cavitypde.pic.params import GasParams
    from cavitypde.pic.parcels import ParcelParams

    if bed not in ("lattice", "settled"):
        raise ValueError(f"bed = {bed!r}: accepted 'lattice' or 'settled'")
    p, width, height = packed_bed(n) if bed == "lattice" else settled_bed(n)
    h = 4e-3                                                  # ~4 parcels (r = 1 mm) per cell
    nx, ny = max(2, int(math.ceil(width / h))), max(2, int(math.ceil(height / h)))
    gp = GasParams(nx=nx, ny=ny, lx=nx * h, ly=ny * h, bc=("wall", "wall", "wall", "open"))
    W = np.zeros((4, nx, ny))
    W[0], W[3] = 1.18, 1e5
    pp = ParcelParams(d_p=1e-3, depth=0.01, gravity=(0.0, -9.81), rho_p=float(p.rho_p))
    dp = DEMParams.for_parcels(float(p.M.min()), float(p.r.min()), 0.5, skin=2e-4)
    st = cp.CoupledStepper(gp, pp, dp, p, W)
    return st, st.dem.dt_max(), nx * ny


def run_size(n, steps, bed="lattice"):
    import cavitypde.pic.coupling as cp
    import cavitypde.pic.dem as dem_mod

    st, dt, cells = coupled_bed(n, bed)
    n = st.p.n
    nx, ny = st.gp.nx, st.gp.ny
    T = Timers()

    # inclusive timers; the parts are derived from them below (numpy path and fused loop path)
    T.wrap(st, "step", "step")
    T.wrap(st, "_deposit", "deposit")
    for name in ("_cell_drag", "parcel_accel", "_exchange_loops"):
        T.wrap(st, name, "exchange")
    T.wrap(cp, "exchange_pairs", "exchange")
    T.wrap(st, "_forces_numpy", "forces")
    T.wrap(st, "_forces_loops", "forces")
    T.wrap(st, "_post_numpy", "post")
    T.wrap(st, "_post_loops", "post")
    T.wrap(st.gas, "step", "gas step")
    T.wrap(st.dem, "substep", "substep")
    T.wrap(st.dem.nlist, "build", "search")
    T.wrap(st.dem.nlist, "needs_rebuild", "search")
    T.wrap(dem_mod, "carry_history", "search")
    for _ in range(2):
        st.step(dt)
    T.t.clear()
    st.dem.n_substeps = 0
    b0 = st.dem.nlist.n_builds

    def parts_of(t, wall):
        q = {"deposit": t["deposit"], "exchange": t["exchange"], "forces": t["forces"],
             "post-DEM": t["post"], "contact search": t["search"],
             "DEM sub-step": t["substep"] - t["search"], "gas step": t["gas step"]}
        q["rest"] = wall - sum(q.values())     # the step's glue: set_coupling, primitives, checks
        return q

    rows = []
    cpu = []
    cpu_rows = []
    t0 = time.perf_counter()
    for _ in range(steps):
        before, cbefore, cb = dict(T.t), dict(T.cpu), T.cpu["gas step"]
        s0, c0 = time.perf_counter(), time.process_time()
        st.step(dt)
        w = time.perf_counter() - s0
        c1 = time.process_time() - c0
        cpu.append(c1 - (T.cpu["gas step"] - cb))
        rows.append(parts_of(defaultdict(float, {k: T.t[k] - before.get(k, 0.0) for k in list(T.t)}), w))
        cpu_rows.append(parts_of(defaultdict(float, {k: T.cpu[k] - cbefore.get(k, 0.0) for k in list(T.cpu)}),
                                 c1))
    wall = time.perf_counter() - t0
    sub = st.dem.n_substeps
    parts = {k: sum(r[k] for r in rows) for k in PARTS}
    med = {k: float(np.median([r[k] for r in rows])) for k in PARTS}
    med_cpu = {k: float(np.median([r[k] for r in cpu_rows])) for k in PARTS}
    part_time = wall - parts["gas step"]
    per_step = [sum(r[k] for k in PARTS if k != "gas step") for r in rows]
    med_particle = float(np.median(per_step))
    return {"n": n, "cells": nx * ny, "substeps": sub, "wall_s": wall, "particle_s": part_time,
            "rate": n * sub / part_time, "rate_median": n * (sub / steps) / med_particle,
            "rate_best": n * (sub / steps) / float(np.min(per_step)),
            "rate_cpu": n * (sub / steps) / float(np.median(cpu)), "median_ms": 1e3 * med_particle,
            "rebuilds": st.dem.nlist.n_builds - b0, "pairs": len(st.dem.nlist.pairs), "parts": parts,
            "median_parts": med, "median_cpu_parts": med_cpu, "median_cpu_ms": 1e3 * float(np.median(cpu))}


# ----------------------------------------------------------------------------- reference DEM
def _bed_and_dem(n):
    """The benchmark's bed (positions, velocities, radii, masses) and its DEM parameters, and the
    side walls and floor of the coupled run's domain (width W [m])."""
    from cavitypde.pic.dem import DEMParams

    p, width, height = packed_bed(n)
    h = 4e-3
    nx = max(2, int(math.ceil(width / h)))
    dp = DEMParams.for_parcels(float(p.M.min()), float(p.r.min()), 0.5, skin=2e-4)
    return p, dp, nx * h


def dem_only(n, steps):
    """Parcel-steps/s of the DEM alone (contact search, forces, Verlet, events, energy) on the bed,
    with gravity and the three walls, as in the coupled run but without the gas."""
    from cavitypde.pic.dem import DEM

    p, dp, W = _bed_and_dem(n)
    d = DEM(dp, p, walls=[(0, 0.0, 1.0), (0, W, -1.0), (1, 0.0, 1.0)])
    h = d.dt_max()
    for _ in range(2):
        d.substep(h, accel=(0.0, -9.81))
    best = math.inf
    for _ in range(3):                       # best of 3 runs: the machine is shared
        t0 = time.perf_counter()
        for _ in range(steps):
            d.substep(h, accel=(0.0, -9.81))
        best = min(best, time.perf_counter() - t0)
    return n * steps / best, h


_LAMMPS_DRIVER = """
import sys, time
from lammps import lammps
L = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
L.file(sys.argv[1])
L.command("run 2")
best = 1e300
for _ in range(3):                           # best of 3 runs: the machine is shared
    t0 = time.perf_counter()
    L.command("run " + sys.argv[2])
    best = min(best, time.perf_counter() - t0)
L.command("variable m equal mass(all)")
print(best, L.get_natoms(), L.extract_variable("m"))
"""


def lammps_reference(n, steps, python, workdir):
    """The same bed and contact law run by LAMMPS (GRANULAR package, ``pair_style
    gran/hooke/history``: linear spring-dashpot, tangential spring with Coulomb friction; discs in
    2-D, ``fix nve/sphere disc``, velocity Verlet; walls by ``fix wall/gran``; same dt, same Verlet
    skin and rebuild criterion, one thread), run by the interpreter ``python`` of a separate venv
    that has the ``lammps`` wheel.  LAMMPS's dashpot is gamma_n m_eff v_n: gamma_n is set from the
    lightest pair (ours is per pair; the cost does not depend on it).  Returns parcel-steps/s."""
    import os
    import subprocess

    from cavitypde.pic.dem import damping_from_restitution

    p, dp, W = _bed_and_dem(n)
    d = Path(workdir)
    d.mkdir(parents=True, exist_ok=True)
    m_eff = 0.5 * float(p.M.min())
    gn = float(damping_from_restitution(dp.kn, m_eff, dp.restitution)) / m_eff
    # LAMMPS takes the density per volume of the sphere of the diameter (also in 2-D): give each
    # disc our mass M = rho_p V exactly (checked against the total mass LAMMPS reports)
    rows = [f"{k + 1} 1 {2 * p.r[k]:.17g} {p.M[k] / (4.0 / 3.0 * math.pi * p.r[k] ** 3):.17g} "
            f"{p.x[k, 0]:.17g} {p.x[k, 1]:.17g} 0" for k in range(p.n)]
    vel = [f"{k + 1} {p.v[k, 0]:.17g} {p.v[k, 1]:.17g} 0 0 0 0" for k in range(p.n)]
    top = float(p.x[:, 1].max() + 10 * p.r.max())
    (d / "bed.data").write_text(
        f"LAMMPS data: cavitypde benchmark bed\n\n{p.n} atoms\n1 atom types\n\n"
        f"0 {W:.17g} xlo xhi\n0 {top:.17g} ylo yhi\n-0.01 0.01 zlo zhi\n\nAtoms # sphere\n\n"
        + "\n".join(rows) + "\n\nVelocities\n\n" + "\n".join(vel) + "\n")
    law = f"{dp.kn:.17g} {dp.kt:.17g} {gn:.17g} {gn / 3:.17g} {dp.mu} 1"
    h = dp.dt(m_eff)
    (d / "in.bed").write_text(f"""units si
dimension 2
atom_style sphere
boundary f f p
comm_modify vel yes
read_data {d / 'bed.data'}
pair_style gran/hooke/history {law}
pair_coeff * *
neighbor {dp.skin:.17g} bin
neigh_modify delay 0 every 1 check yes
fix 1 all nve/sphere disc
fix 2 all gravity 9.81 vector 0 -1 0
fix 3 all wall/gran hooke/history {law} xplane 0 {W:.17g}
fix 4 all wall/gran hooke/history {law} yplane 0 NULL
fix 5 all enforce2d
timestep {h:.17g}
thermo_style custom step ke
""")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    lib = Path(python).absolute().parent.parent / "lib"
    env["LD_LIBRARY_PATH"] = f"{lib}:{env.get('LD_LIBRARY_PATH', '')}"
    run = subprocess.run([python, "-c", _LAMMPS_DRIVER, str(d / "in.bed"), str(steps)], env=env,
                         capture_output=True, text=True)
    if run.returncode:
        raise RuntimeError(f"LAMMPS reference failed: {run.stderr.strip()[-2000:]}")
    out = run.stdout.split()
    if int(float(out[1])) != p.n or abs(float(out[2]) / float(p.M.sum()) - 1) > 1e-9:
        raise RuntimeError(f"LAMMPS reference: {out[1]} atoms of total mass {out[2]} kg, expected "
                           f"{p.n} of {float(p.M.sum())} kg")
    return n * steps / float(out[0]), h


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
    lines = ["| N parcels | cells | parcel-steps/s | median step | best step | CPU time | particle step [ms] | "
             + " | ".join(f"{k}{' (not counted)' if k == 'gas step' else ''}" for k in PARTS)
             + " | Verlet rebuilds / steps |",
             "|---:|---:|---:|---:|---:|---:|---:|" + "---:|" * len(PARTS) + "---:|"]
    for r in results:
        P = r["median_parts"]
        tot = sum(P.values())
        sh = " | ".join(f"{1e3 * P[k]:.2f} ({100 * P[k] / tot:.0f} %)" for k in PARTS)
        lines.append(f"| {r['n']:,} | {r['cells']:,} | {r['rate']:.3g} | {r['rate_median']:.3g} | "
                     f"{r['rate_best']:.3g} | "
                     f"{r['rate_cpu']:.3g} | {r['median_ms']:.2f} | {sh} | "
                     f"{r['rebuilds']} / {r['substeps']} |")
    return "\n".join(lines)


def cpu_table(results):
    """The median CPU time of the process per step and per part [ms] (all threads; the gas step
    not counted in the particle step)."""
    lines = ["| N parcels | particle step CPU [ms] | " + " | ".join(PARTS) + " |",
             "|---:|---:|" + "---:|" * len(PARTS)]
    for r in results:
        P = r["median_cpu_parts"]
        lines.append(f"| {r['n']:,} | {r['median_cpu_ms']:.2f} | "
                     + " | ".join(f"{1e3 * P[k]:.2f}" for k in PARTS) + " |")
    return "\n".join(lines)


def growth(results):
    if len(results) < 2:
        return float("nan")
    # from the median step (robust to the other jobs on a shared machine)
    c = [r["n"] / r["rate_median"] for r in results]
    return float(np.polyfit(np.log([r["n"] for r in results]), np.log(c), 1)[0])


def run_all(sizes, steps, bed="lattice"):
    out = []
    for n in sizes:
        r = run_size(n, steps, bed)
        out.append(r)
        print(f"N = {n}: {r['rate']:.3g} parcel-steps/s ({r['wall_s']:.2f} s for {r['substeps']} "
              f"sub-steps, {r['pairs']} candidate pairs)", flush=True)
    print(table(out))
    print("CPU time per step [ms]:")
    print(cpu_table(out))
    print(f"cost per sub-step ~ N^{growth(out):.2f}")
    return out


def main(argv=None):
    import os

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--numpy", action="store_true", help="also run with CAVITYPDE_NO_NUMBA=1")
    ap.add_argument("--threads", type=int, nargs="+", default=None,
                    help="CAVITYPDE_THREADS of the numba runs, one table each (default: 1 and 2 on a "
                         "machine with 2 or more cores, else 1)")
    ap.add_argument("--bed", choices=("lattice", "settled", "both"), default="lattice",
                    help="the packed bed (see the module docstring); both: one table per bed")
    ap.add_argument("--reference", metavar="PYTHON",
                    help="interpreter of a venv with the `lammps` wheel: run the DEM side by side (on the "
                         "lattice bed, whatever --bed)")
    ap.add_argument("--only-reference", action="store_true",
                    help="skip the coupled runs (prints only, never writes)")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    from cavitypde.pic import _compiled

    load0 = os.getloadavg()[0]
    runs = []
    threads = a.threads or ([1, 2] if (os.cpu_count() or 1) >= 2 else [1])
    if any(t < 1 for t in threads):
        ap.error("--threads: positive integers")
    modes = [("numba", t) for t in threads] if _compiled.AVAILABLE else []
    if a.numpy or not modes:
        modes.append(("numpy", 1))
    uptime = [os.getloadavg()]
    beds = ("lattice", "settled") if a.bed == "both" else (a.bed,)
    for bed in beds:
        for mode, nt in ([] if a.only_reference else modes):
            os.environ["CAVITYPDE_NO_NUMBA"] = "1" if mode == "numpy" else "0"
            os.environ["CAVITYPDE_THREADS"] = str(nt)
            print(f"-- {bed} bed, {mode}, {nt} thread(s)", flush=True)
            runs.append(((mode, nt, bed), run_all(a.sizes, a.steps, bed)))
    uptime.append(os.getloadavg())
    ref = []
    if a.reference:
        import tempfile

        os.environ["CAVITYPDE_NO_NUMBA"] = "0"
        with tempfile.TemporaryDirectory() as tmp:
            for n in a.sizes:
                ours, h = dem_only(n, a.steps)
                theirs, h2 = lammps_reference(n, a.steps, a.reference, tmp)
                ref.append((n, ours, theirs, h))
                print(f"DEM only, N = {n}: cavitypde {ours:.3g}, LAMMPS {theirs:.3g} parcel-steps/s, "
                      f"ratio {ours / theirs:.2f} (dt = {h:.3g} s)", flush=True)
    load1 = os.getloadavg()[0]
    if a.write and not a.only_reference:
        model, cores = machine()
        ver = ""
        if _compiled.AVAILABLE:
            import numba

            ver = f"numba {numba.__version__}"
        cmd = (f"`nice python benchmarks/pic_parcels.py --sizes {' '.join(map(str, a.sizes))} "
               f"--steps {a.steps}{' --numpy' if a.numpy else ''}"
               f"{' --threads ' + ' '.join(map(str, a.threads)) if a.threads else ''}"
               f"{' --bed ' + a.bed if a.bed != 'lattice' else ''}"
               f"{' --reference .venv-ref/bin/python' if a.reference else ''} --write`")
        body = [f"## pic parcels\n\nMachine: {model}, {cores} cores shared with other jobs (load "
                f"average {load0:.1f} before, {load1:.1f} after the run), "
                f"{datetime.date.today().isoformat()} (`uptime` load averages 1/5/15 min before "
                f"{' / '.join(f'{q:.2f}' for q in uptime[0])}, after "
                f"{' / '.join(f'{q:.2f}' for q in uptime[-1])}); {cmd}.  A parcel-step is one parcel "
                f"through one "
                f"coupled step with one DEM sub-step; parcel-steps/s = N x sub-steps/(wall time less "
                f"the gas step); 'median step' is the same from the median step time (less "
                f"sensitive to the other jobs on the machine); 'best step' from the fastest step (the "
                f"one the other jobs disturbed least); 'CPU time' the same from the "
                f"median CPU time of the step (the process, all its threads, less the gas step's: "
                f"what the other jobs do not change, except through the shared caches; with 2 "
                f"threads it counts both cores' work, so it is not a wall rate); 'particle step' the median "
                f"wall time of a step less the gas step.  Parts (median wall ms per step and share "
                f"of the median step): deposit = volume, momentum, alpha_g, u_p; exchange = cell "
                f"drag (blended law, series edges), the (N, 9) pair impulses and the gas's sources; "
                f"forces = interpolated grad P and steady-jump force, the DEM's constant force; "
                f"post-DEM = drag energy correction, compression work, drag heat, the new stencil "
                f"and deposits; contact search = Verlet-list checks, rebuilds, history carry; DEM "
                f"sub-step = contact forces, velocity Verlet, opening/closing, energy account; rest "
                f"= the step's glue (the gas's `set_coupling`, primitive variables, checks).\n"]
        for (mode, nt, bed), res in runs:
            kern = (f"{ver}, `CAVITYPDE_THREADS={nt}`: fused DEM sub-step, cell list and the fused "
                    f"coupled-step kernels (`_compiled_coupling.step_kernels`), "
                    f"{'their serial forms' if nt == 1 else f'their parallel forms on {nt} threads'}"
                    if mode == "numba" else "numpy only (`CAVITYPDE_NO_NUMBA=1`)")
            if len(beds) > 1 or bed != "lattice":
                kern = f"{bed.capitalize()} bed, {kern}"
            body.append(f"{kern}:\n\n{table(res)}\n\nCost per sub-step grows as "
                        f"N^{growth(res):.2f} over N = {res[0]['n']:,}..{res[-1]['n']:,}.  Median CPU "
                        f"time per step and part [ms] (the process, all threads):\n\n"
                        f"{cpu_table(res)}\n")
        if ref:
            import subprocess

            v = subprocess.run([a.reference, "-c", "import importlib.metadata as m; "
                                "print(m.version('lammps'))"], capture_output=True, text=True).stdout
            rows = "\n".join(f"| {n:,} | {o:.3g} | {t:.3g} | {o / t:.2f} |" for n, o, t, _ in ref)
            body.append(f"Reference DEM side by side (DEM alone, no gas: the same bed, contact law, "
                        f"walls, gravity, dt = {ref[0][3]:.3g} s, skin and rebuild rule, best of 3 "
                        f"runs of {a.steps} steps after 2, one thread): LAMMPS {v.strip()} (PyPI wheel `lammps`, "
                        f"GRANULAR package, `pair_style gran/hooke/history`, discs via `fix "
                        f"nve/sphere disc`, `fix wall/gran`) in a separate venv, against "
                        f"`cavitypde.pic.dem.DEM` with the numba kernels.\n\n"
                        f"| N parcels | cavitypde DEM parcel-steps/s | LAMMPS parcel-steps/s | "
                        f"ratio |\n|---:|---:|---:|---:|\n{rows}\n")
        path = Path(__file__).with_name("RESULTS.md")
        text = path.read_text() if path.exists() else ""
        pat = re.compile(r"^## pic parcels\n.*?(?=^## |\Z)", re.S | re.M)
        old = pat.search(text)
        if not ref and old:
            # no reference run now: keep the last recorded one, marked as such
            m = re.search(r"^(?:\(From an earlier run[^\n]*\n)?Reference DEM side by side.*?\|\n(?=\n|\Z)",
                          old.group(0), re.S | re.M)
            if m:
                prev = m.group(0)
                if not prev.startswith("(From an earlier run"):
                    w = re.search(r"load average ([0-9.]+) before, ([0-9.]+) after the run\), "
                                  r"([0-9-]+)", old.group(0))
                    when = f" of {w.group(3)} at a load of {w.group(1)}-{w.group(2)}" if w else ""
                    prev = (f"(From an earlier run{when}, not re-run with the tables above.)\n" + prev)
                body.append(prev)
        sec = "\n".join(body)
        text = pat.sub(lambda m: sec + "\n", text) if pat.search(text) else text.rstrip() + "\n\n" + sec
        path.write_text(text)


if __name__ == "__main__":
    main()
