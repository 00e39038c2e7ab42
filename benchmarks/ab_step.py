"""Paired A/B timing of the coupled particle step of two code versions, step by step in turns.

Usage::

    python benchmarks/ab_step.py A_SRC B_SRC [--steps 120] [--threads 2] [--size 10000]

``A_SRC`` and ``B_SRC`` are the ``src`` folders of two checkouts (e.g. ``.`` 's ``src`` and a
``git worktree`` of an older commit).  Two worker processes of this interpreter (the same numpy,
scipy and numba; ``PYTHONPATH`` set to each ``src``) build the bed of ``benchmarks/pic_parcels.py``
(``coupled_bed``: a packed bed of N parcels, walls on three sides, one DEM sub-step per gas step),
then step it in turns, A B B A A B ...: each one coupled step while the other waits, so both see
the same state of a machine whose speed drifts (a shared 2-core VM here ran the same step 1.5-2x
slower from one minute to the next, which makes runs made one after the other hard to compare).
Printed: per version the particle part of a step (the step less its gas step) [ms], mean / median /
fastest, the gas step's median (the same code in both: a check that both saw the same machine) and
parcel-steps/s from the total and from the median; and the paired ratio A/B of the particle part
(median of the per-step ratios, and of the sums).  The first 3 steps are warm-up (compilation).
Nothing is written.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def worker(n):
    """Build the bed, then one coupled step per 'go' line on stdin; print the particle part and
    the gas step [s] of each."""
    sys.path.insert(0, str(HERE))
    from pic_parcels import coupled_bed

    import cavitypde

    st, dt, _ = coupled_bed(n)
    gas = [0.0]
    step = st.gas.step

    def timed(*a):
        t0 = time.perf_counter()
        out = step(*a)
        gas[0] += time.perf_counter() - t0
        return out

    st.gas.step = timed
    for _ in range(3):
        st.step(dt)
    print("ready", cavitypde.__file__, flush=True)
    for line in sys.stdin:
        if line.strip() != "go":
            break
        gas[0] = 0.0
        t0 = time.perf_counter()
        st.step(dt)
        w = time.perf_counter() - t0
        print(w - gas[0], gas[0], flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a_src")
    ap.add_argument("b_src")
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--threads", default="2")
    ap.add_argument("--size", type=int, default=10000)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        return worker(a.size)
    procs = []
    for src in (a.a_src, a.b_src):
        src = str(Path(src).resolve())
        if not (Path(src) / "cavitypde").is_dir():
            print(f"error: {src} has no cavitypde package: give the src folder of a checkout",
                  file=sys.stderr)
            return 2
        env = dict(os.environ, CAVITYPDE_THREADS=str(a.threads), PYTHONPATH=src)
        procs.append(subprocess.Popen([sys.executable, __file__, src, src, "--worker", "--size", str(a.size)],
                                      env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True))
    for p, src in zip(procs, (a.a_src, a.b_src)):
        head = p.stdout.readline().split()
        if not head or head[0] != "ready":
            print(f"error: the worker of {src} did not start", file=sys.stderr)
            return 3
        print(f"{src}: cavitypde from {head[1]}")
    res = [[], []]
    for k in range(a.steps):
        for i in ((0, 1) if k % 2 == 0 else (1, 0)):
            procs[i].stdin.write("go\n")
            procs[i].stdin.flush()
            res[i].append([float(q) for q in procs[i].stdout.readline().split()])
    for p in procs:
        p.stdin.close()
        p.wait()
    A, B = (np.array(r) * 1e3 for r in res)
    for src, R in ((a.a_src, A), (a.b_src, B)):
        part = R[:, 0]
        print(f"{src}: particle part [ms] mean {part.mean():.2f} median {np.median(part):.2f} "
              f"fastest {part.min():.2f}; gas step median {np.median(R[:, 1]):.2f}; parcel-steps/s "
              f"{a.size * len(part) / part.sum() * 1e3:.3g} (total), {a.size / np.median(part) * 1e3:.3g} (median)")
    print(f"paired ratio A/B of the particle part: median of the steps {np.median(A[:, 0] / B[:, 0]):.3f}, "
          f"of the sums {A[:, 0].sum() / B[:, 0].sum():.3f} ({a.steps} steps each, "
          f"CAVITYPDE_THREADS={a.threads}, N = {a.size})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
