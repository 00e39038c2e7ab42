"""Compiled (numba) form of the coupling's (N, 9) pair arrays, with the numpy form as its oracle.

:func:`cavitypde.pic.coupling.exchange_pairs` (numpy) builds, for the parcel-cell pairs of the
kernel, the drag per slip k, the cell sums K_c, the parcel rates, the relative accelerations a_rel,
the exact pair impulses of :func:`cavitypde.pic.coupling.drag_exchange` and the gas's momentum and
energy sources; :func:`pairs_kernel` does the same arithmetic in two loops over the pairs, compiled
with ``@njit(cache=True)`` when numba is importable (``pip install cavitypde[fast]``), used by the
coupling when :func:`cavitypde.pic._compiled.use_compiled` (``CAVITYPDE_NO_NUMBA=1`` forces numpy).
``tests/pic/test_coupling.py`` checks both loop forms (compiled and plain Python) against the numpy
form to 1e-12.
"""

from __future__ import annotations

import numpy as np

from cavitypde.pic._compiled import AVAILABLE, _numba, _relax

__all__ = ["AVAILABLE", "pairs_kernel", "exchange_pairs_loop"]


def pairs_kernel(wt, idx, V, per, rho_p, m_c, ux, uy, v, agx, agy, ap, dt, two_way, fixed,
                 K, Jp, J, Fs, Ws):
    """Fill K (nc,), Jp (N, 9, 2), J (N, 2), Fs (2, nc) = sum of the pair impulses per cell and
    Ws (nc,) = sum of Jp . v_bar per cell, v_bar = v + J/(2 M) (v when ``fixed``); all outputs
    zeroed by the caller."""
    N, S = wt.shape
    for p in range(N):
        for s in range(S):
            c = idx[p, s]
            K[c] += wt[p, s] * V[p] * per[c]
    for p in range(N):
        jx = 0.0
        jy = 0.0
        for s in range(S):
            c = idx[p, s]
            kk = wt[p, s] * V[p] * per[c]
            lam = 0.0 if fixed else per[c] / rho_p
            if two_way:
                lam += K[c] / m_c[c]
            a, b = _relax(lam, dt, kk * dt, ux[c] - v[p, 0], uy[c] - v[p, 1],
                          agx[c] - ap[p, 0], agy[c] - ap[p, 1])
            Jp[p, s, 0] = a
            Jp[p, s, 1] = b
            jx += a
            jy += b
        J[p, 0] = jx
        J[p, 1] = jy
    for p in range(N):
        if fixed:
            vx = v[p, 0]
            vy = v[p, 1]
        else:
            M = rho_p * V[p]
            vx = v[p, 0] + 0.5 * J[p, 0] / M
            vy = v[p, 1] + 0.5 * J[p, 1] / M
        for s in range(S):
            c = idx[p, s]
            Fs[0, c] += Jp[p, s, 0]
            Fs[1, c] += Jp[p, s, 1]
            Ws[c] += Jp[p, s, 0] * vx + Jp[p, s, 1] * vy


compiled_pairs_kernel = _numba.njit(cache=True)(pairs_kernel) if AVAILABLE else None


def exchange_pairs_loop(wt, idx, V, per, rho_p, m_c, u_cells, v, a_gas, a_p, dt, two_way, fixed,
                        compiled=True):
    """Same interface and results as :func:`cavitypde.pic.coupling.exchange_pairs`."""
    N, S = wt.shape
    nc = len(per)
    K, Ws = np.zeros(nc), np.zeros(nc)
    Fs = np.zeros((2, nc))
    Jp, J = np.zeros((N, S, 2)), np.zeros((N, 2))
    kern = compiled_pairs_kernel if (compiled and AVAILABLE) else pairs_kernel
    c = np.ascontiguousarray
    kern(c(wt, float), c(idx, np.intp), c(V, float), c(per, float), float(rho_p), c(m_c, float),
         c(u_cells[0], float), c(u_cells[1], float), c(v, float), c(a_gas[0], float),
         c(a_gas[1], float), c(a_p, float), float(dt), bool(two_way), bool(fixed), K, Jp, J, Fs, Ws)
    return Jp, J, Fs, Ws
