"""Compiled (numba) forms of the two hot kernels, with the numpy kernels as their oracles.

:func:`pair_kernel` (parcel-parcel contacts) and :func:`exchange_kernel` (the drag exchange of each
parcel-cell pair) are written as plain Python loops, the same arithmetic as
:func:`cavitypde.pic.dem.contact_forces` and :func:`cavitypde.pic.coupling.drag_exchange` (the numpy
formulations, which stay the reference: ``tests/pic/test_dem.py`` and ``test_coupling.py`` check that
they agree to 1e-12).  When numba is importable it is compiled
with ``@njit(cache=True)``; otherwise :data:`AVAILABLE` is False and the numpy kernel is used (the
plain-Python loop would be far slower).  ``CAVITYPDE_NO_NUMBA=1`` forces the numpy kernel.
numba is an optional dependency (``pip install cavitypde[fast]``).
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # optional dependency
    import numba as _numba
except ImportError:  # pragma: no cover - exercised by the fallback test through AVAILABLE
    _numba = None


def pair_kernel(x, v, w, r, pairs, kn, eta, mu, kt, eta_t, xi, dt, box_x, box_y, ddx, dth, use_disp,
                F, T, xi_out, D, TD, plastic):
    """Accumulate the contact forces F (N, 2) and torques T (N,) of ``pairs`` (P, 2) in place and
    write the new tangential displacements into ``xi_out`` (P,) (see ``dem.contact_forces``); the
    dissipative parts into D (N, 2), TD (N,) and the removed spring energy into plastic[0]."""
    for k in range(pairs.shape[0]):
        i = pairs[k, 0]
        j = pairs[k, 1]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        if box_x > 0.0:
            dx -= box_x * np.round(dx / box_x)
        if box_y > 0.0:
            dy -= box_y * np.round(dy / box_y)
        dist = math.sqrt(dx * dx + dy * dy)
        delta = r[i] + r[j] - dist
        if not delta > 0.0 and xi[k] == 0.0:
            xi_out[k] = 0.0
            continue
        nx = dx / dist
        ny = dy / dist
        tx = -ny
        ty = nx
        dvx = v[j, 0] - v[i, 0]
        dvy = v[j, 1] - v[i, 1]
        vt = dvx * tx + dvy * ty - (w[i] * r[i] + w[j] * r[j])
        if use_disp:
            dxi = (ddx[j, 0] - ddx[i, 0]) * tx + (ddx[j, 1] - ddx[i, 1]) * ty \
                - (dth[i] * r[i] + dth[j] * r[j])
        else:
            dxi = vt * dt
        if not delta > 0.0:               # opened in the step: its spring is reset
            xi_out[k] = 0.0
            plastic[0] += kt * 0.5 * xi[k] * (xi[k] + dxi)
            continue
        vn = dvx * nx + dvy * ny
        Fn = kn * delta - eta[k] * vn
        xi0 = xi[k]
        xin = xi0 + dxi
        Ft = -kt * xin - eta_t[k] * vt
        cap = mu * max(Fn, 0.0)
        if abs(Ft) > cap:
            Ft = math.copysign(cap, Ft) if Ft != 0.0 else 0.0
            if kt > 0.0:
                xin = -(Ft + eta_t[k] * vt) / kt
            else:
                xin = 0.0
        xi_out[k] = xin
        fx = Fn * nx + Ft * tx
        fy = Fn * ny + Ft * ty
        F[j, 0] += fx
        F[j, 1] += fy
        F[i, 0] -= fx
        F[i, 1] -= fy
        T[i] -= r[i] * Ft
        T[j] -= r[j] * Ft
        Fd = -eta[k] * vn
        Ftd = Ft + kt * xin
        dx_ = Fd * nx + Ftd * tx
        dy_ = Fd * ny + Ftd * ty
        D[j, 0] += dx_
        D[j, 1] += dy_
        D[i, 0] -= dx_
        D[i, 1] -= dy_
        TD[i] -= r[i] * Ftd
        TD[j] -= r[j] * Ftd
        plastic[0] += kt * 0.5 * (xi0 + xin) * (xi0 + dxi - xin)


def exchange_kernel(k, rate_p, idx, ux, uy, v, m_cells, K_cells, dt, arx, ary, two_way, J):
    """Pair impulses J (N, 9, 2) of :func:`cavitypde.pic.coupling.drag_exchange`, by loops."""
    for p in range(k.shape[0]):
        for s in range(k.shape[1]):
            c = idx[p, s]
            lam = rate_p[p, s]
            if two_way:
                lam += K_cells[c] / m_cells[c]
            x = lam * dt
            if x > 1e-12:
                phi = -math.expm1(-x) / x
            else:
                phi = 1.0 - 0.5 * x
            coef = k[p, s] * dt
            w0x = ux[c] - v[p, 0]
            w0y = uy[c] - v[p, 1]
            if lam > 0:
                ex = arx[p, s] / lam
                ey = ary[p, s] / lam
            else:
                ex = 0.0
                ey = 0.0
            J[p, s, 0] = coef * (ex + (w0x - ex) * phi)
            J[p, s, 1] = coef * (ey + (w0y - ey) * phi)


AVAILABLE = _numba is not None
compiled_pair_kernel = _numba.njit(cache=True)(pair_kernel) if AVAILABLE else None
compiled_exchange_kernel = _numba.njit(cache=True)(exchange_kernel) if AVAILABLE else None


def drag_exchange_loop(k, rate_p, idx, u_cells, v, m_cells, K_cells, dt, a_rel=None, two_way=True,
                       compiled=True):
    """Same interface and results as :func:`cavitypde.pic.coupling.drag_exchange`."""
    N, S = k.shape
    J = np.empty((N, S, 2))
    ar = np.zeros((N, S, 2)) if a_rel is None else np.asarray(a_rel, float)
    kern = compiled_exchange_kernel if (compiled and AVAILABLE) else exchange_kernel
    kern(np.ascontiguousarray(k), np.ascontiguousarray(rate_p), np.ascontiguousarray(idx, np.intp),
         np.ascontiguousarray(u_cells[0]), np.ascontiguousarray(u_cells[1]), np.ascontiguousarray(v),
         np.ascontiguousarray(m_cells, float), np.ascontiguousarray(K_cells, float), float(dt),
         np.ascontiguousarray(ar[:, :, 0]), np.ascontiguousarray(ar[:, :, 1]), bool(two_way), J)
    return J


def use_compiled() -> bool:
    """True when the compiled kernel is available and not disabled by ``CAVITYPDE_NO_NUMBA``."""
    return AVAILABLE and os.environ.get("CAVITYPDE_NO_NUMBA", "") in ("", "0")


def contact_forces_loop(x, v, w, r, pairs, kn, eta, mu, *, kt=0.0, eta_t=0.0, xi=None, dt=0.0,
                        box=None, disp=None, energy=None, compiled=True):
    """Same interface and results as :func:`cavitypde.pic.dem.contact_forces`, by the loop kernel
    (compiled when ``compiled`` and numba is present, plain Python otherwise)."""
    N, P = len(x), len(pairs)
    F = np.zeros((N, 2))
    T = np.zeros(N)
    xi_out = np.zeros(P)
    D, TD, plastic = np.zeros((N, 2)), np.zeros(N), np.zeros(1)
    if energy is not None:
        energy.update(D=D, TD=TD, plastic=0.0)
    if P == 0:
        return F, T, (None if xi is None else xi_out)
    eta_a = np.broadcast_to(np.asarray(eta, float), (P,)).copy()
    eta_t_a = np.broadcast_to(np.asarray(eta_t, float), (P,)).copy()
    xi_in = np.zeros(P) if xi is None else np.asarray(xi, float)
    has_t = xi is not None
    bx = float(box[0]) if box is not None else 0.0
    by = float(box[1]) if box is not None else 0.0
    if disp is not None and has_t:
        ddx, dth, use = np.asarray(disp[0], float), np.asarray(disp[1], float), True
    else:
        ddx, dth, use = np.zeros((N, 2)), np.zeros(N), False
    kern = compiled_pair_kernel if (compiled and AVAILABLE) else pair_kernel
    kern(np.ascontiguousarray(x, float), np.ascontiguousarray(v, float), np.ascontiguousarray(w, float),
         np.ascontiguousarray(r, float), np.ascontiguousarray(pairs, np.intp), float(kn), eta_a,
         float(mu), float(kt) if has_t else 0.0, eta_t_a if has_t else np.zeros(P), xi_in, float(dt),
         bx, by, ddx, dth, use, F, T, xi_out, D, TD, plastic)
    if energy is not None:
        energy["plastic"] = float(plastic[0])
    if not has_t:
        # normal force only: redo without the tangential part (kt = eta_t = 0, mu = 0 keeps Ft = 0)
        return F, T, None
    return F, T, xi_out
