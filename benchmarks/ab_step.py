"""Paired A/B timing of the coupled particle step: this checkout against another, in one process.

Usage::

    python benchmarks/ab_step.py OTHER_SRC [--steps 150] [--threads 2] [--size 10000]

``OTHER_SRC`` is the ``src`` folder of another checkout (e.g. a ``git worktree`` of an older
commit).  Its package is copied into a temporary folder as ``cavitypde_ab_other`` (its imports
renamed), so that both versions live in one process: the same interpreter, numpy and numba, the
same memory allocator.  Each builds the bed of ``benchmarks/pic_parcels.py`` (``coupled_bed``: a
packed bed of N parcels, walls on three sides, one DEM sub-step per gas step), and the two step it
in turns, A B B A A B ...: both see the same state of a machine whose speed drifts (the shared
2-core VM of this project ran the same step 1.5-2x slower from one minute to the next; two worker
processes stepping in turns still differed by 8-20 % on identical kernels).  Printed: per version
the particle part of a step (the step less its gas step) [ms], mean / median / fastest, the gas
step's median (identical code in both versions of the gas: a check of the pairing) and
parcel-steps/s from the total and from the median; the ratio this/other of the particle part
(median of the per-step ratios, and of the sums); and whether the two trajectories are the same
bit for bit (positions and gas state at the end).  Warm-up (compilation) until past the second Verlet
rebuild.
Nothing is written outside the temporary folder.
"""

from __future__ import annotations

import argparse
import importlib
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OTHER = "cavitypde_ab_other"


def copy_renamed(src, dest):
    """The package ``src/cavitypde`` copied to ``dest/OTHER`` with its imports renamed."""
    pkg = Path(src) / "cavitypde"
    if not pkg.is_dir():
        raise SystemExit(f"error: {src} has no cavitypde package: give the src folder of a checkout")
    out = Path(dest) / OTHER
    shutil.copytree(pkg, out, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    pat = re.compile(r"\bcavitypde(?=[.\s]|$)")
    for f in out.rglob("*.py"):
        f.write_text(pat.sub(OTHER, f.read_text()))
    return out


def stepper(pkg, n):
    """``pic_parcels.coupled_bed`` of package ``pkg``, its gas step timed: (stepper, dt, gas time)."""
    bench = importlib.import_module("pic_parcels")
    saved = {k: v for k, v in sys.modules.items() if k == "cavitypde" or k.startswith("cavitypde.")}
    if pkg != "cavitypde":            # (coupled_bed imports cavitypde: point it at the other copy)
        for k in list(saved):
            del sys.modules[k]
        sys.modules["cavitypde"] = importlib.import_module(pkg)
        for sub in ("pic", "pic.coupling", "pic.dem", "pic.params", "pic.parcels"):
            sys.modules["cavitypde." + sub] = importlib.import_module(f"{pkg}.{sub}")
    try:
        st, dt, _ = bench.coupled_bed(n)
    finally:
        for k in [k for k in sys.modules if k == "cavitypde" or k.startswith("cavitypde.")]:
            del sys.modules[k]
        sys.modules.update(saved)
    gas = [0.0]
    step = st.gas.step

    def timed(*a):
        t0 = time.perf_counter()
        out = step(*a)
        gas[0] += time.perf_counter() - t0
        return out

    st.gas.step = timed
    return st, dt, gas


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("other_src")
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--threads", default="2")
    ap.add_argument("--size", type=int, default=10000)
    a = ap.parse_args(argv)
    import os

    os.environ["CAVITYPDE_THREADS"] = str(a.threads)
    sys.path.insert(0, str(HERE))
    tmp = tempfile.mkdtemp(prefix="cavitypde_ab_")
    try:
        copy_renamed(a.other_src, tmp)
        sys.path.insert(0, tmp)
        import cavitypde

        runs = [stepper("cavitypde", a.size), stepper(OTHER, a.size)]
        print(f"this: {Path(cavitypde.__file__).parent}; other: {a.other_src}")
        for st, dt, _ in runs:           # (past the first Verlet rebuild: every kernel compiled)
            b0 = st.dem.nlist.n_builds
            for _ in range(40):
                st.step(dt)
                if st.dem.nlist.n_builds > b0 + 1:
                    break
        res = [[], []]
        for k in range(a.steps):
            for i in ((0, 1) if k % 2 == 0 else (1, 0)):
                st, dt, gas = runs[i]
                gas[0] = 0.0
                t0 = time.perf_counter()
                st.step(dt)
                w = time.perf_counter() - t0
                res[i].append((w - gas[0], gas[0]))
        A, B = (np.array(r) * 1e3 for r in res)
        for name, R in (("this", A), ("other", B)):
            part = R[:, 0]
            print(f"{name}: particle part [ms] mean {part.mean():.2f} median {np.median(part):.2f} "
                  f"fastest {part.min():.2f}; gas step median {np.median(R[:, 1]):.2f}; parcel-steps/s "
                  f"{a.size * len(part) / part.sum() * 1e3:.3g} (total), "
                  f"{a.size / np.median(part) * 1e3:.3g} (median)")
        print(f"this/other, particle part: median of the steps {np.median(A[:, 0] / B[:, 0]):.3f}, of the "
              f"sums {A[:, 0].sum() / B[:, 0].sum():.3f}; gas step {np.median(A[:, 1] / B[:, 1]):.3f} "
              f"({a.steps} steps each, CAVITYPDE_THREADS={a.threads}, N = {a.size})")
        (s1, s2) = (runs[0][0], runs[1][0])
        print("the same trajectory bit for bit:",
              bool(np.array_equal(s1.p.x, s2.p.x) and np.array_equal(s1.U, s2.U)))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
