"""Compiled (numba) forms of the hot particle kernels, with the numpy formulations as their oracles.

* :func:`pair_kernel` (parcel-parcel contacts) and :func:`exchange_kernel` (the drag exchange of each
  parcel-cell pair): the same arithmetic as :func:`cavitypde.pic.dem.contact_forces` and
  :func:`cavitypde.pic.coupling.drag_exchange` (``tests/pic/test_dem.py``, ``test_coupling.py``);
* :func:`predict_kernel` and :func:`correct_kernel`: the DEM sub-step fused into two passes (the
  numpy :meth:`cavitypde.pic.dem.DEM.substep` is the oracle, ``tests/pic/test_pic_kernels.py``);
* :func:`cell_pairs`: the Verlet-list candidates by a cell list (the same pairs in the same order as
  the tree of :class:`cavitypde.pic.dem.NeighbourList`);
* :func:`stencil_kernel`, :func:`deposit_kernel`, :func:`interpolate_kernel`: the grid <-> parcel
  mapping of :mod:`cavitypde.pic.mapping`, one serial pass over the parcels
  (``tests/pic/test_mapping.py``).

The kernels are plain Python loops; when numba is importable they are compiled with
``@njit(cache=True)``, otherwise :data:`AVAILABLE` is False and the numpy formulations are used (the
plain-Python loops would be far slower; the tests run them as the stand-in).  The DEM sub-step's two
kernels and the cell list's (and those of :mod:`cavitypde.pic._compiled_coupling`) are compiled twice by
:func:`two_forms`, serial and ``parallel=True`` (``prange`` loops whose iterations write disjoint
elements; the contact forces added to the parcels by two tasks that own the parcels below and
above a split, each in ascending pair order: :func:`correct_kernel`), and run on
``CAVITYPDE_THREADS`` threads (:func:`particle_threads`,
:func:`apply_threads`; 1 runs the serial forms) with the same results bit for bit.
``CAVITYPDE_NO_NUMBA=1`` forces the numpy formulations.  numba is an optional dependency
(``pip install cavitypde[fast]``).
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np

from cavitypde.errors import CavityInputError

# The OpenMP pool of numba's parallel kernels sleeps between loops instead of spinning (a spinning
# idle thread takes a core from the serial parts and from other jobs on a shared machine); set
# before numba starts its threads, and only if the user has not set it.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

try:  # optional dependency
    import numba as _numba
except ImportError:  # pragma: no cover - exercised by the fallback test through AVAILABLE
    _numba = None


def _spring(delta, vn, vt, xi0, dxi, kn, eta_n, kt, eta_t, mu):
    """The linear spring-dashpot + Coulomb law of one contact (:func:`cavitypde.pic.dem._pair_law`):
    normal force Fn, tangential force Ft, new tangential displacement xin, the dissipative parts
    Fd (normal dashpot) and Ftd (tangential force less its spring) and the spring energy that
    sliding removed [J]."""
    Fn = kn * delta - eta_n * vn
    xin = xi0 + dxi
    Ft = -kt * xin - eta_t * vt
    cap = mu * max(Fn, 0.0)
    if abs(Ft) > cap:
        Ft = math.copysign(cap, Ft)
        if kt > 0.0:
            xin = -(Ft + eta_t * vt) / kt
        else:
            xin = 0.0
    Fd = -eta_n * vn
    Ftd = Ft + kt * xin
    return Fn, Ft, xin, Fd, Ftd, kt * 0.5 * (xi0 + xin) * (xi0 + dxi - xin)


def _uix(i):
    """The array index i >= 0 as an unsigned integer: compiled, an access through it has no
    negative-index wrap (a compare, mask and add per array and index: ~8 % of a stencil-pair loop
    on one thread).  Only for indices that cannot be negative (stencil cells, pair members)."""
    return np.uint64(i)


def _image(d, L):
    """The minimum image d - L round(d/L) of a separation d [m] along a periodic axis of length
    L > 0; d itself where L = 0 (a bounded axis)."""
    if L > 0.0:
        return d - L * np.round(d / L)
    return d


def pair_kernel(x, v, w, r, pairs, kn, eta, mu, kt, eta_t, xi, dt, box_x, box_y, ddx, dth, use_disp,
                F, T, xi_out, D, TD, plastic):
    """Accumulate the contact forces F (N, 2) and torques T (N,) of ``pairs`` (P, 2) in place and
    write the new tangential displacements into ``xi_out`` (P,) (see ``dem.contact_forces``); the
    dissipative parts into D (N, 2), TD (N,) and the removed spring energy into plastic[0]."""
    for k in range(pairs.shape[0]):
        i = pairs[k, 0]
        j = pairs[k, 1]
        dx = _image(x[j, 0] - x[i, 0], box_x)
        dy = _image(x[j, 1] - x[i, 1], box_y)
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
        Fn, Ft, xin, Fd, Ftd, dpl = _spring(delta, vn, vt, xi[k], dxi, kn, eta[k], kt, eta_t[k], mu)
        xi_out[k] = xin
        fx = Fn * nx + Ft * tx
        fy = Fn * ny + Ft * ty
        F[j, 0] += fx
        F[j, 1] += fy
        F[i, 0] -= fx
        F[i, 1] -= fy
        T[i] -= r[i] * Ft
        T[j] -= r[j] * Ft
        dx_ = Fd * nx + Ftd * tx
        dy_ = Fd * ny + Ftd * ty
        D[j, 0] += dx_
        D[j, 1] += dy_
        D[i, 0] -= dx_
        D[i, 1] -= dy_
        TD[i] -= r[i] * Ftd
        TD[j] -= r[j] * Ftd
        plastic[0] += dpl


def _relax(lam, dt, coef, w0x, w0y, arx, ary):
    """Impulse (Jx, Jy) [N s] of one parcel-cell pair over ``dt`` (:func:`cavitypde.pic.coupling.drag_exchange`):
    the slip w0 relaxes at the rate ``lam`` [1/s] towards a_rel/lam, ``coef`` = k dt [kg]."""
    x = lam * dt
    if x > 1e-12:
        phi = -math.expm1(-x) / x
    else:
        phi = 1.0 - 0.5 * x
    if lam > 0:
        ex = arx / lam
        ey = ary / lam
    else:
        ex = 0.0
        ey = 0.0
    return coef * (ex + (w0x - ex) * phi), coef * (ey + (w0y - ey) * phi)


def exchange_kernel(k, rate_p, idx, ux, uy, v, m_cells, K_cells, dt, arx, ary, two_way, J):
    """Pair impulses J (N, 9, 2) of :func:`cavitypde.pic.coupling.drag_exchange`, by loops."""
    for p in range(k.shape[0]):
        for s in range(k.shape[1]):
            c = idx[p, s]
            lam = rate_p[p, s]
            if two_way:
                lam += K_cells[c] / m_cells[c]
            J[p, s, 0], J[p, s, 1] = _relax(lam, dt, k[p, s] * dt, ux[c] - v[p, 0], uy[c] - v[p, 1],
                                            arx[p, s], ary[p, s])


AVAILABLE = _numba is not None
#: ``numba.prange`` (parallel loop of the ``parallel=True`` kernels; every iteration writes its own
#: output elements, so the results do not depend on the thread count), ``range`` without numba
prange = _numba.prange if AVAILABLE else range
#: the fixed number of parcel chunks whose private grid sums are added in chunk order (the
#: deposits of :mod:`cavitypde.pic._compiled_coupling`): a constant, not the thread count
NCHUNK = 4


def particle_threads() -> int:
    """Threads of the parallel particle kernels: ``CAVITYPDE_THREADS`` (a positive integer), default
    2 on a machine with at least 2 cores, else 1; at most numba's ``NUMBA_NUM_THREADS``."""
    env = os.environ.get("CAVITYPDE_THREADS", "").strip()
    if env:
        if not env.isdigit() or int(env) < 1:
            raise CavityInputError(f"CAVITYPDE_THREADS is {env!r}: accepted a positive integer")
        n = int(env)
    else:
        n = 2 if (os.cpu_count() or 1) >= 2 else 1
    if _numba is not None:
        n = min(n, int(_numba.config.NUMBA_NUM_THREADS))
    return n


_LAST = [None, 1]                                # (CAVITYPDE_THREADS, its thread count)


def apply_threads(n=None) -> int:
    """Set the thread count of the parallel kernels (``n`` or :func:`particle_threads`) for the
    calling thread; returns it (1 without numba)."""
    if _numba is None:
        return 1
    if n is None:
        env = os.environ.get("CAVITYPDE_THREADS", "")
        if env != _LAST[0]:                      # (read and checked again only when it changes)
            _LAST[:] = [None, particle_threads()]
            _LAST[0] = env
        n = _LAST[1]
    else:
        n = min(int(n), int(_numba.config.NUMBA_NUM_THREADS))
    if n < 1:
        raise CavityInputError(f"threads is {n!r}: accepted a positive integer")
    if getattr(_APPLIED, "n", None) != n:       # (numba asked only on a change: ~5 us a call)
        _numba.set_num_threads(n)
        _APPLIED.n = n
    return n


#: the thread count of the last :func:`apply_threads` in each Python thread (numba's count is per
#: thread; nothing else in cavitypde sets it)
_APPLIED = threading.local()


def two_forms(f, serial=None):
    """``f`` compiled twice: serial and ``parallel=True``; the returned callable runs the parallel
    form when :func:`apply_threads` gives more than one thread, else the serial one (no thread
    pool, no fork-join at all).  Both forms do the same operations in the same order (the parallel
    loops write disjoint elements), so they give the same results bit for bit.  The serial form is
    compiled from a copy of ``f`` under another name (its own on-disk cache entry), or is
    ``serial`` (a function of the same interface and the same results bit for bit)."""
    import types

    if serial is None:
        serial = types.FunctionType(f.__code__, f.__globals__, f.__name__ + "_serial", f.__defaults__,
                                    f.__closure__)
        serial.__qualname__ = f.__qualname__ + "_serial"
        serial.__doc__ = f.__doc__
    ser = _numba.njit(cache=True)(serial)
    par = _numba.njit(cache=True, parallel=True)(f)

    def run(*args):
        return (par if apply_threads() > 1 else ser)(*args)

    run.__name__, run.__qualname__, run.__doc__ = f.__name__, f.__qualname__, f.__doc__
    run.serial, run.parallel = ser, par
    return run

if AVAILABLE:
    _image = _numba.njit(cache=True)(_image)
    _uix = _numba.njit(cache=True, inline="always")(_uix)
    _spring = _numba.njit(cache=True)(_spring)
    _relax = _numba.njit(cache=True)(_relax)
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


# ----------------------------------------------------------------------------- fused DEM sub-step
# The two halves of :meth:`cavitypde.pic.dem.DEM.substep` (numpy oracle: the same method with the
# compiled path off), split where the neighbour list may have to be rebuilt (scipy, in Python).

def _wrap(q, o, L):
    """o + mod(q - o, L) with numpy's (Python's) sign convention of the floating-point modulo."""
    a = q - o
    m = np.fmod(a, L)
    if m != 0.0:
        if (L < 0.0) != (m < 0.0):
            m += L
    else:
        m = math.copysign(0.0, L)
    return o + m


def predict_kernel(x, v, w, F, T, ext, gx, gy, M, I, dt, box_x, box_y, ox, oy, x_ref, has_ref,
                   dx, dth, a0, al0, v_pred, w_pred, x_old, v_old):
    """First half of the velocity-Verlet sub-step, in place: accelerations a0 (N, 2), al0 (N,) from
    the stored contact force F, T and the constant ``ext`` (N, 2) [N] and (gx, gy) [m/s^2];
    displacements dx, dth; x += dx (wrapped on periodic axes); predicted velocities; x_old = x - dx;
    v_old = v (the start velocities, which :func:`correct_kernel` reads while it advances v).
    Returns the largest squared displacement [m^2] since ``x_ref`` (minimum image), -1 without one.
    Parallel over the parcels (each writes only its own rows)."""
    h2 = 0.5 * dt * dt
    d2a = np.zeros(x.shape[0])
    for p in prange(x.shape[0]):
        ax = (F[p, 0] + ext[p, 0]) / M[p] + gx
        ay = (F[p, 1] + ext[p, 1]) / M[p] + gy
        al = T[p] / I[p]
        a0[p, 0] = ax
        a0[p, 1] = ay
        al0[p] = al
        ddx = dt * v[p, 0] + h2 * ax
        ddy = dt * v[p, 1] + h2 * ay
        dx[p, 0] = ddx
        dx[p, 1] = ddy
        dth[p] = dt * w[p] + h2 * al
        qx = x[p, 0] + ddx
        qy = x[p, 1] + ddy
        if box_x > 0.0:
            qx = _wrap(qx, ox, box_x)
        if box_y > 0.0:
            qy = _wrap(qy, oy, box_y)
        x[p, 0] = qx
        x[p, 1] = qy
        x_old[p, 0] = qx - ddx
        x_old[p, 1] = qy - ddy
        v_old[p, 0] = v[p, 0]
        v_old[p, 1] = v[p, 1]
        v_pred[p, 0] = v[p, 0] + dt * ax
        v_pred[p, 1] = v[p, 1] + dt * ay
        w_pred[p] = w[p] + dt * al
        if has_ref:
            ex = _image(qx - x_ref[p, 0], box_x)
            ey = _image(qy - x_ref[p, 1], box_y)
            d2a[p] = ex * ex + ey * ey
    if not has_ref:
        return -1.0
    dmax = 0.0
    for p in range(x.shape[0]):
        if d2a[p] > dmax:
            dmax = d2a[p]
    return dmax


def _event(del0, del1, vn0, vn1, eta, kn, h):
    """(normal impulse correction, its dashpot part) of a contact whose overlap changes sign in the
    step (``DEM._event_impulse`` and ``DEM._event_dashpot``)."""
    s = del0 / (del0 - del1)
    F0 = kn * del0 - eta * vn0
    F1 = kn * del1 - eta * vn1
    both = -eta * (vn0 + vn1)
    if del1 > 0:
        return ((1.0 - s) * h * 0.5 * (-eta * vn0 + F1) - 0.5 * h * F1,
                (1.0 - s) * h * 0.5 * both + 0.5 * h * eta * vn1)
    return (s * h * 0.5 * (F0 - eta * vn1) - 0.5 * h * F0,
            s * h * 0.5 * both + 0.5 * h * eta * vn0)


def correct_kernel(x, v, w, r, M, I, pairs, eta, eta_t, xi, kn, kt, mu, box_x, box_y,
                   wall_axis, wall_pos, wall_sign, eta_w, eta_tw, xi_wall,
                   dx, dth, v_pred, w_pred, x_old, v_old, a0, al0, ext, gx, gy, dt, D0, TD0,
                   split, k_split, pl, plw, wk,
                   F1, T1, D1, TD1, xi_out, xi_wall_out, Jev, Ev):
    """Second half of the sub-step, in place: contact forces F1, T1 at the new positions x with the
    predicted velocities (parcel-parcel ``pairs`` and plane walls), their dissipative parts D1, TD1
    and the new springs xi_out, xi_wall_out; v, w advanced by the trapezoid of the forces plus the
    opening/closing corrections (Jev, dashpot part Ev).  Returns (spring energy removed by sliding
    and opening [J], work of the dissipative forces in the step [J]).

    Each contact's terms are added to its two parcels as they come (a scatter), by two tasks run in
    parallel, each over its own parcels: task 0 those below ``split``, task 1 the others (the pairs
    are sorted lexicographically; ``k_split`` is the first pair whose i >= split).  Task 0 goes
    through the pairs k < k_split, task 1 through the same pairs keeping those across the split
    (i < split <= j) and then the pairs k >= k_split; a pair across is worked out by both and added
    by each to its own parcel (task 1 keeps its spring).  Every parcel so gets its pairs in
    ascending pair order, the order of one serial pass: the same bits whatever the split and the
    thread count (at most 2 threads do the pairs).  This needs the list sorted by i with i < j (as
    every builder makes it); with split >= N one task takes every pair, in any order.  With parcels
    in a spatial order (templates, lattices) few pairs cross.  Each task zeroes its parcels' sums
    first and ends with the walls and the Verlet update of its parcels, so the kernel is one
    parallel region (each one costs a wake-up of the sleeping worker thread); the contacts read
    the start velocities from ``v_old`` (:func:`predict_kernel`), since the other task may be
    advancing v meanwhile.  The energy sums in a fixed serial order (``pl`` (P,), ``plw``, ``wk``
    (N,) scratch)."""
    N = x.shape[0]
    P = pairs.shape[0]
    nw = wall_axis.shape[0]
    hh = 0.5 * dt
    sp = min(split, N)
    for task in prange(2):
        low = task == 0
        p_lo = 0 if low else sp           # (the task's own parcels)
        p_hi = sp if low else N
        for p in range(p_lo, p_hi):
            F1[p, 0] = 0.0
            F1[p, 1] = 0.0
            T1[p] = 0.0
            D1[p, 0] = 0.0
            D1[p, 1] = 0.0
            TD1[p] = 0.0
            Jev[p, 0] = 0.0
            Jev[p, 1] = 0.0
            Ev[p, 0] = 0.0
            Ev[p, 1] = 0.0
        # (split >= N: one task has every pair, the other none)
        for k in range(k_split if low else (P if split < N else 0)):
            i = pairs[k, 0]
            j = pairs[k, 1]
            iu = _uix(i)                  # (i, j for the ownership tests, iu, ju to index)
            ju = _uix(j)
            mine_i = (i < split) == low
            mine_j = (j < split) == low
            if not mine_i and not mine_j:
                continue
            if mine_j:                    # (the pair's owner: its spring, its energy)
                pl[k] = 0.0
            ddx = _image(x[ju, 0] - x[iu, 0], box_x)
            ddy = _image(x[ju, 1] - x[iu, 1], box_y)
            d2 = ddx * ddx + ddy * ddy
            rs = r[iu] + r[ju]
            # opening/closing: the overlap at the start of the step, needed only when it can have
            # the other sign: |del0 - delta| <= |relative displacement| (+ round-off of x_old)
            bound = abs(dx[ju, 0] - dx[iu, 0]) + abs(dx[ju, 1] - dx[iu, 1]) + 1e-9 * rs
            # apart now and at the start, no spring: nothing to do (decided without the square
            # root: d2 > (rs + bound)^2 (1 + 1e-12) makes rs - sqrt(d2) < -bound however it rounds)
            lim = rs + bound
            if d2 > lim * lim * (1.0 + 1e-12) and xi[k] == 0.0:
                if mine_j:
                    xi_out[k] = 0.0
                continue
            dist = math.sqrt(d2)
            delta = rs - dist
            if abs(delta) > bound:
                del0 = delta
            else:
                ox = _image(x_old[ju, 0] - x_old[iu, 0], box_x)
                oy = _image(x_old[ju, 1] - x_old[iu, 1], box_y)
                del0 = rs - math.sqrt(ox * ox + oy * oy)
            if not delta > 0.0 and xi[k] == 0.0 and not del0 > 0.0:
                if mine_j:
                    xi_out[k] = 0.0
                continue
            nx = ddx / dist
            ny = ddy / dist
            event = (del0 > 0.0) != (delta > 0.0)
            q0 = q1 = q2 = q3 = 0.0
            if event:
                vn0 = (v_old[ju, 0] - v_old[iu, 0]) * nx + (v_old[ju, 1] - v_old[iu, 1]) * ny
                vn1 = (v_pred[ju, 0] - v_pred[iu, 0]) * nx + (v_pred[ju, 1] - v_pred[iu, 1]) * ny
                dJ, dD = _event(del0, delta, vn0, vn1, eta[k], kn, dt)
                q0 = dJ * nx
                q1 = dJ * ny
                q2 = dD * nx
                q3 = dD * ny
            tx = -ny
            ty = nx
            dvx = v_pred[ju, 0] - v_pred[iu, 0]
            dvy = v_pred[ju, 1] - v_pred[iu, 1]
            vt = dvx * tx + dvy * ty - (w_pred[iu] * r[iu] + w_pred[ju] * r[ju])
            dxi = (dx[ju, 0] - dx[iu, 0]) * tx + (dx[ju, 1] - dx[iu, 1]) * ty - (dth[iu] * r[iu] + dth[ju] * r[ju])
            force = delta > 0.0
            fx = fy = Ft = gx_ = gy_ = Ftd = 0.0
            if force:
                vn = dvx * nx + dvy * ny
                Fn, Ft, xin, Fd, Ftd, dpl = _spring(delta, vn, vt, xi[k], dxi, kn, eta[k], kt, eta_t[k], mu)
                fx = Fn * nx + Ft * tx
                fy = Fn * ny + Ft * ty
                gx_ = Fd * nx + Ftd * tx
                gy_ = Fd * ny + Ftd * ty
                if mine_j:
                    xi_out[k] = xin
                    pl[k] = dpl
            elif mine_j:                  # opened: the spring's energy is lost
                xi_out[k] = 0.0
                pl[k] = kt * 0.5 * xi[k] * (xi[k] + dxi)
            for side in range(2):         # +(terms) to j, -(terms) to i; torques -r Ft to both
                if side == 0:
                    if not mine_j:
                        continue
                    q = ju
                    s = 1.0
                else:
                    if not mine_i:
                        continue
                    q = iu
                    s = -1.0
                if event:
                    Jev[q, 0] += s * q0
                    Jev[q, 1] += s * q1
                    Ev[q, 0] += s * q2
                    Ev[q, 1] += s * q3
                if force:
                    F1[q, 0] += s * fx
                    F1[q, 1] += s * fy
                    T1[q] -= r[q] * Ft
                    D1[q, 0] += s * gx_
                    D1[q, 1] += s * gy_
                    TD1[q] -= r[q] * Ftd
        # then the walls and the Verlet update of its own parcels (their contacts are all in)
        for p in range(p_lo, p_hi):
            rp = r[p]
            pw = 0.0
            for q in range(nw):
                ax_ = wall_axis[q]
                pos = wall_pos[q]
                sg = wall_sign[q]
                nx = sg if ax_ == 0 else 0.0
                ny = sg if ax_ == 1 else 0.0
                tx = -ny
                ty = nx
                xi_wall_out[p, q] = 0.0
                delta = rp - sg * (x[p, ax_] - pos)
                del0 = rp - sg * (x_old[p, ax_] - pos)
                x0 = xi_wall[p, q]
                if not delta > 0.0 and x0 == 0.0 and not del0 > 0.0:
                    continue
                if (del0 > 0.0) != (delta > 0.0):
                    vn0 = v[p, 0] * nx + v[p, 1] * ny
                    vn1 = v_pred[p, 0] * nx + v_pred[p, 1] * ny
                    dJ, dD = _event(del0, delta, vn0, vn1, eta_w[p], kn, dt)
                    Jev[p, 0] += dJ * nx
                    Jev[p, 1] += dJ * ny
                    Ev[p, 0] += dD * nx
                    Ev[p, 1] += dD * ny
                dxi = dx[p, 0] * tx + dx[p, 1] * ty - dth[p] * rp
                if not delta > 0.0:
                    pw += kt * 0.5 * x0 * (x0 + dxi)
                    continue
                vn = v_pred[p, 0] * nx + v_pred[p, 1] * ny
                vt = v_pred[p, 0] * tx + v_pred[p, 1] * ty - w_pred[p] * rp
                Fn, Ft, xin, Fd, Ftd, dpl = _spring(delta, vn, vt, x0, dxi, kn, eta_w[p], kt, eta_tw[p], mu)
                xi_wall_out[p, q] = xin
                F1[p, 0] += Fn * nx + Ft * tx
                F1[p, 1] += Fn * ny + Ft * ty
                T1[p] -= rp * Ft
                D1[p, 0] += Fd * nx + Ftd * tx
                D1[p, 1] += Fd * ny + Ftd * ty
                TD1[p] -= rp * Ftd
                pw += dpl
            plw[p] = pw
            f0 = F1[p, 0]
            f1 = F1[p, 1]
            t_ = T1[p]
            d0 = D1[p, 0]
            d1 = D1[p, 1]
            td = TD1[p]
            j0 = Jev[p, 0]
            j1 = Jev[p, 1]
            e0 = Ev[p, 0]
            e1 = Ev[p, 1]
            a1x = (f0 + ext[p, 0]) / M[p] + gx
            a1y = (f1 + ext[p, 1]) / M[p] + gy
            v0x = v[p, 0]
            v0y = v[p, 1]
            w0 = w[p]
            v1x = v0x + hh * (a0[p, 0] + a1x) + j0 / M[p]
            v1y = v0y + hh * (a0[p, 1] + a1y) + j1 / M[p]
            w1 = w0 + hh * (al0[p] + t_ / I[p])
            v[p, 0] = v1x
            v[p, 1] = v1y
            w[p] = w1
            wk[p] = hh * ((D0[p, 0] + d0) * 0.5 * (v0x + v1x) + (D0[p, 1] + d1) * 0.5 * (v0y + v1y)
                          + (TD0[p] + td) * 0.5 * (w0 + w1)) \
                + e0 * 0.5 * (v0x + v1x) + e1 * 0.5 * (v0y + v1y)
    plastic = 0.0
    for k in range(P):
        plastic += pl[k]
    work = 0.0
    for p in range(N):
        plastic += plw[p]
        work += wk[p]
    return plastic, work


if AVAILABLE:
    _wrap = _numba.njit(cache=True)(_wrap)
    _event = _numba.njit(cache=True)(_event)
    compiled_predict_kernel = two_forms(predict_kernel)
    compiled_correct_kernel = two_forms(correct_kernel)
else:  # pragma: no cover
    compiled_predict_kernel = compiled_correct_kernel = None


# ----------------------------------------------------------------------------- grid <-> parcel mapping
# Loop forms of :func:`cavitypde.pic.mapping.stencil`, ``deposit`` and ``interpolate`` (their numpy
# formulations are the oracles; ``tests/pic/test_mapping.py``): one pass over the parcels each,
# serial accumulation (no atomics needed).

def _axis3(xc, n, periodic):
    """Cell indices and quadratic B-spline weights along one axis (``mapping._axis_weights`` of one
    parcel, ``xc`` in cell-centre units): (i0, i1, i2, w0, w1, w2)."""
    i = math.floor(xc + 0.5)
    f = xc - i
    if not periodic:
        inside = i >= 0.0 and i <= n - 1.0
        if i < 0.0:
            i = 0.0
        elif i > n - 1.0:
            i = n - 1.0
        if not inside:
            f = min(max(xc - i, -0.5), 0.5)
    ii = int(i)
    a = 0.5 - f
    b = 0.5 + f
    i0 = ii - 1
    i2 = ii + 1
    if periodic:
        i0 %= n
        ii %= n
        i2 %= n
    else:
        i0 = max(i0, 0)
        i2 = min(i2, n - 1)
    return i0, ii, i2, 0.5 * (a * a), 0.75 - f * f, 0.5 * (b * b)


def _axis(xc, n, periodic, idx, w):
    """:func:`_axis3` into the arrays idx (3,) and w (3,)."""
    i0, i1, i2, w0, w1, w2 = _axis3(xc, n, periodic)
    idx[0] = i0
    idx[1] = i1
    idx[2] = i2
    w[0] = w0
    w[1] = w1
    w[2] = w2
    return 0


def stencil_kernel(x, x0, y0, dx, dy, nx, ny, px, py, idx, wt):
    """Flat cell indices idx (N, 9) and weights wt (N, 9) of the parcels at x (N, 2), in place."""
    ix = np.empty(3, np.intp)
    iy = np.empty(3, np.intp)
    wx = np.empty(3)
    wy = np.empty(3)
    for p in range(x.shape[0]):
        _axis((x[p, 0] - x0) / dx - 0.5, nx, px, ix, wx)
        _axis((x[p, 1] - y0) / dy - 0.5, ny, py, iy, wy)
        for a in range(3):
            for b in range(3):
                idx[p, 3 * a + b] = ix[a] * ny + iy[b]
                wt[p, 3 * a + b] = wx[a] * wy[b]


def deposit_kernel(idx, wt, vals, out):
    """out[c, idx[p, s]] += wt[p, s] vals[p, c] over parcels p and stencil cells s (out (k, m))."""
    for p in range(idx.shape[0]):
        for s in range(idx.shape[1]):
            c = idx[p, s]
            for q in range(vals.shape[1]):
                out[q, c] += wt[p, s] * vals[p, q]


def interpolate_kernel(field, idx, wt, out):
    """out[p, c] = sum_s field[c, idx[p, s]] wt[p, s] (field (k, m), out (N, k))."""
    for p in range(idx.shape[0]):
        for q in range(field.shape[0]):
            acc = 0.0
            for s in range(idx.shape[1]):
                acc += field[q, idx[p, s]] * wt[p, s]
            out[p, q] = acc


if AVAILABLE:
    _axis3 = _numba.njit(cache=True, inline="always")(_axis3)     # (inlined: ~7 % of a post-DEM pass)
    _axis = _numba.njit(cache=True)(_axis)
    compiled_stencil_kernel = _numba.njit(cache=True)(stencil_kernel)
    compiled_deposit_kernel = _numba.njit(cache=True)(deposit_kernel)
    compiled_interpolate_kernel = _numba.njit(cache=True)(interpolate_kernel)
else:  # pragma: no cover
    compiled_stencil_kernel = compiled_deposit_kernel = compiled_interpolate_kernel = None


# ----------------------------------------------------------------------------- neighbour list
def _cell_runs(cx_i, b, ncx, ncy, box_x, box_y, da, run, nrun):
    """(first, end) cells of run ``run`` of column cx_i + da around row b: the three cells
    b - 1 .. b + 1 as one run of the cell-sorted order (cell c = a ncy + b), or, when they wrap
    around a periodic y edge (nrun = 3), one cell each; (0, 0) for a column outside a wall."""
    a = cx_i + da
    if box_x > 0.0:
        a = a % ncx
    elif a < 0 or a >= ncx:
        return 0, 0
    if nrun == 1:
        return a * ncy + max(b - 1, 0), a * ncy + min(b + 1, ncy - 1) + 1
    lo = a * ncy + (b + run - 1) % ncy
    return lo, lo + 1


def cell_pairs_kernel(x, cut, x0, y0, ncx, ncy, hx, hy, box_x, box_y, out):
    """Pairs (i < j) closer than ``cut`` (|d|^2 <= cut^2, minimum image on periodic axes), from a cell
    list of ncx x ncy cells of hx x hy >= cut from (x0, y0) (at least 3 cells along a periodic axis),
    written into ``out`` (a work buffer of rows (k, 2), replaced by a larger one when short): each
    i's partners ascending, so the rows come out in lexicographic order, as
    ``NeighbourList.build`` sorts them.  Each parcel's candidates (the parcels of its nine cells)
    go to a slot range of their own, kept or not by the test without a branch, in parallel over
    the parcels; then the kept rows are packed in parcel order.  Returns (out, count), count -1
    (nothing written) when the candidates exceed 128 N + 2^22 slots (64 MB and more)."""
    N = x.shape[0]
    cx = np.empty(N, np.intp)
    cy = np.empty(N, np.intp)
    for p in range(N):
        a = int(np.floor((x[p, 0] - x0) / hx))
        b = int(np.floor((x[p, 1] - y0) / hy))
        if box_x > 0.0:
            a = a % ncx
        if box_y > 0.0:
            b = b % ncy
        cx[p] = min(max(a, 0), ncx - 1)
        cy[p] = min(max(b, 0), ncy - 1)
    # counting sort of the parcels by cell
    nc = ncx * ncy
    head = np.zeros(nc + 1, np.intp)
    for p in range(N):
        head[cx[p] * ncy + cy[p] + 1] += 1
    for c in range(nc):
        head[c + 1] += head[c]
    order = np.empty(N, np.intp)
    pos = head[:nc].copy()
    for p in range(N):
        c = cx[p] * ncy + cy[p]
        order[pos[c]] = p
        pos[c] += 1
    # slot ranges: room[i] .. room[i + 1] for the candidates of parcel i
    room = np.zeros(N + 1, np.intp)
    for i in prange(N):
        b = cy[i]
        nrun = 3 if (box_y > 0.0 and (b == 0 or b == ncy - 1)) else 1
        m = 0
        for da in range(-1, 2):
            for run in range(nrun):
                lo, hi = _cell_runs(cx[i], b, ncx, ncy, box_x, box_y, da, run, nrun)
                m += head[hi] - head[lo]
        room[i + 1] = m
    for i in range(N):
        room[i + 1] += room[i]
    if room[N] > 128 * N + 4194304:           # (a dense cluster: slots ~ N^2; the caller uses the tree)
        return out, -1
    if room[N] > out.shape[0]:
        out = np.empty((room[N] + room[N] // 4 + 16, 2), np.intp)
    kept = np.empty(N, np.intp)
    c2 = cut * cut
    for i in prange(N):
        xi_ = x[i, 0]
        yi_ = x[i, 1]
        b = cy[i]
        nrun = 3 if (box_y > 0.0 and (b == 0 or b == ncy - 1)) else 1
        m = room[i]
        for da in range(-1, 2):
            for run in range(nrun):
                lo, hi = _cell_runs(cx[i], b, ncx, ncy, box_x, box_y, da, run, nrun)
                for q in range(head[lo], head[hi]):
                    j = order[q]
                    dx = _image(x[j, 0] - xi_, box_x)
                    dy = _image(x[j, 1] - yi_, box_y)
                    # (no branch on the test: written always, kept by the count)
                    out[m, 1] = j
                    m += (j > i) & (dx * dx + dy * dy <= c2)
        # i's partners ascending (insertion sort of the few)
        for k in range(room[i] + 1, m):
            j = out[k, 1]
            q = k
            while q > room[i] and out[q - 1, 1] > j:
                out[q, 1] = out[q - 1, 1]
                q -= 1
            out[q, 1] = j
        kept[i] = m - room[i]
    P = 0                                   # packed in place: row P <= room[i] <= k
    for i in range(N):
        for k in range(room[i], room[i] + kept[i]):
            out[P, 0] = i
            out[P, 1] = out[k, 1]
            P += 1
    return out, P


if AVAILABLE:
    _cell_runs = _numba.njit(cache=True)(_cell_runs)
    compiled_cell_pairs_kernel = two_forms(cell_pairs_kernel)
else:  # pragma: no cover
    compiled_cell_pairs_kernel = None


def cell_pairs(x, cut, box=None, origin=(0.0, 0.0), compiled=True):
    """Candidate pairs (P, 2), sorted, closer than ``cut`` [m], by the cell-list kernel; None when the
    cell list does not apply (fewer than 3 cells along a periodic axis: use the tree)."""
    x = np.ascontiguousarray(x, float)
    N = len(x)
    if N < 2:
        return np.zeros((0, 2), dtype=np.intp)
    bx = float(box[0]) if box is not None and box[0] else 0.0
    by = float(box[1]) if box is not None and box[1] else 0.0
    lo, hi = _bounds(x)
    ext = []
    for a, L in ((0, bx), (1, by)):
        if L > 0.0:
            n = int(L // cut)
            if n < 3:
                return None
            ext.append((float(origin[a]), n, L / n))
        else:
            span = float(hi[a] - lo[a])
            n = max(1, min(int(span // cut), 4 * int(math.sqrt(N)) + 1))
            ext.append((float(lo[a]), n, max(span / n, cut) * (1.0 + 1e-12)))
    (x0, ncx, hx), (y0, ncy, hy) = ext
    if ncx * ncy > 16 * N + 1024:          # a sparse periodic box: the tree needs less memory
        return None
    kern = compiled_cell_pairs_kernel if (compiled and AVAILABLE) else cell_pairs_kernel
    buf = _PAIR_BUFFER[0]
    if buf is None or buf.shape[0] < 16 * N:     # (reused: its pages are not faulted in anew)
        buf = np.empty((20 * N, 2), np.intp)
    out, P = kern(x, float(cut), x0, y0, ncx, ncy, hx, hy, bx, by, buf)
    _PAIR_BUFFER[0] = out if out.shape[0] <= 32 * N + 1024 else None   # (kept unless grown large)
    if P < 0:
        return None
    return out[:P].copy()


#: the work buffer of :func:`cell_pairs` (one per process; the pairs are returned as a copy; the
#: compiled kernel holds the GIL, so two Python threads never fill it at once)
_PAIR_BUFFER = [None]


def _bounds_loop(x):
    """(x.min(axis=0), x.max(axis=0)) of the positions (N, 2), N >= 1, in one pass; NaN on an axis
    with a NaN position, as numpy's."""
    lo = x[0].copy()
    hi = x[0].copy()
    for p in range(1, x.shape[0]):
        for a in range(2):
            q = x[p, a]
            if q < lo[a]:
                lo[a] = q
            if q > hi[a]:
                hi[a] = q
            if q != q:                      # (a NaN once met stays: comparisons with it fail)
                lo[a] = q
                hi[a] = q
    return lo, hi


def _bounds(x):
    if _compiled_bounds is not None and use_compiled():
        return _compiled_bounds(x)
    return x.min(axis=0), x.max(axis=0)


_compiled_bounds = _numba.njit(cache=True)(_bounds_loop) if AVAILABLE else None


def pair_damping_kernel(M, pairs, kn, two_zeta, eta):
    """eta[k] = 2 zeta sqrt(kn m_eff) [kg/s] of pair k, m_eff = M_i M_j/(M_i + M_j) (the numpy lines
    of ``DEM._pair_damping`` with :func:`cavitypde.pic.dem.damping_from_restitution`, the same
    operations; ``two_zeta`` = 2 zeta)."""
    for k in range(pairs.shape[0]):
        a = M[pairs[k, 0]]
        b = M[pairs[k, 1]]
        eta[k] = two_zeta * math.sqrt(kn * (a * b / (a + b)))


compiled_pair_damping_kernel = _numba.njit(cache=True)(pair_damping_kernel) if AVAILABLE else None


# ----------------------------------------------------------------------------- history carry
def carry_kernel(old_pairs, old_xi, new_pairs, new_xi):
    """:func:`cavitypde.pic.dem.carry_history` by a merge of two lexicographically sorted pair lists:
    new_xi[k] = old_xi of the same pair (left as is, zero from the caller, for a new pair).
    Returns False (nothing written) if either list is not strictly sorted."""
    for k in range(1, old_pairs.shape[0]):
        a0, a1, b0, b1 = old_pairs[k - 1, 0], old_pairs[k - 1, 1], old_pairs[k, 0], old_pairs[k, 1]
        if not (a0 < b0 or (a0 == b0 and a1 < b1)):
            return False
    for k in range(1, new_pairs.shape[0]):
        a0, a1, b0, b1 = new_pairs[k - 1, 0], new_pairs[k - 1, 1], new_pairs[k, 0], new_pairs[k, 1]
        if not (a0 < b0 or (a0 == b0 and a1 < b1)):
            return False
    q = 0
    P = old_pairs.shape[0]
    for k in range(new_pairs.shape[0]):
        i = new_pairs[k, 0]
        j = new_pairs[k, 1]
        while q < P and (old_pairs[q, 0] < i or (old_pairs[q, 0] == i and old_pairs[q, 1] < j)):
            q += 1
        if q < P and old_pairs[q, 0] == i and old_pairs[q, 1] == j:
            new_xi[k] = old_xi[q]
    return True


compiled_carry_kernel = _numba.njit(cache=True)(carry_kernel) if AVAILABLE else None

