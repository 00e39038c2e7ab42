"""Compiled (numba) forms of the numpy work of the coupled step, with the numpy forms as their oracle.

:meth:`cavitypde.pic.coupling.CoupledStepper.step` outside the gas step and the DEM sub-step is
per-cell and per-pair numpy work (the cell drag of :mod:`cavitypde.pic.drag` with the series edge
drag of :func:`cavitypde.pic.coupling.edge_beta`; the (N, 9) pair arrays of
:func:`cavitypde.pic.coupling.exchange_pairs`; the pressure and steady-jump forces; the post-DEM
energy corrections, the new stencil and deposits).  The kernels here do the same arithmetic as
plain-Python loops, one pass over the cells or the parcels each, the stencil of the kernel computed
once per step and reused: :func:`cell_drag_kernel`, :func:`deposit_vm_kernel`,
:func:`exchange_step_kernel`, :func:`forces_kernel` (with :func:`grad_kernel`) and
:func:`post_kernel`; and the step's glue, serial: :func:`primitive_kernel`, :func:`after_gas_kernel`
(the non-finite check, a_gas, u_mean after the gas step), :func:`check_parcels_kernel` (the
non-finite check and the open-side count after the DEM) and :func:`same_kernel` (the checks of the
cached deposit).  Each parcel -> cell sum runs over :data:`cavitypde.pic._compiled.NCHUNK`
fixed parcel chunks (``prange``), each into its own grid buffer, added per cell in chunk order, so
the results do not depend on the thread count.  :func:`step_kernels` gives them compiled with
``@njit(cache=True)``, serial and parallel by ``CAVITYPDE_THREADS``
(:func:`cavitypde.pic._compiled.two_forms`), when numba is importable (``pip install
cavitypde[fast]``), else as plain Python (far slower: the tests run them as the stand-in).  The
stepper uses them when :func:`cavitypde.pic._compiled.use_compiled` (``CAVITYPDE_NO_NUMBA=1`` forces
numpy; :attr:`CoupledStepper.loop_kernels` overrides).  ``tests/pic/test_compiled_coupling.py``
checks both loop forms against the numpy step to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np

from cavitypde.constants import ERGUN_A, ERGUN_B
from cavitypde.pic._compiled import AVAILABLE, NCHUNK, _axis3, _numba, _uix, prange, two_forms

__all__ = ["AVAILABLE", "step_kernels"]


# ----------------------------------------------------------------------------- the fused coupled step
# Loop forms of the numpy work of :meth:`cavitypde.pic.coupling.CoupledStepper.step` (the numpy
# formulation there is their oracle, ``tests/pic/test_compiled_coupling.py``): the same formulas,
# one pass over the cells or the parcels each, the kernel stencil computed once and reused.

def _beta(a, rho, s, d_p, mu):
    """:func:`cavitypde.pic.drag.blended_beta` of one cell [kg m^-3 s^-1] (Ergun blended with Di
    Felice; ``s`` = |u_g - u_p| >= 0)."""
    ergun = ERGUN_A * (1.0 - a) ** 2 * mu / (a * d_p ** 2) + ERGUN_B * (1.0 - a) * rho * abs(s) / d_p
    re = max(a * rho * s * d_p / mu, 1e-12)
    cd = (0.63 + 4.8 / math.sqrt(re)) ** 2
    chi = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
    df = 0.75 * cd * rho * a * (1.0 - a) * s * a ** (-chi) / d_p
    phi = 0.5 + math.atan(262.5 * (a - 0.8)) / math.pi
    return phi * df + (1.0 - phi) * ergun


def _side_index(k, n, periodic):
    """The cell index k of a neighbour along an axis of n cells: wrapped on a periodic axis, else
    the boundary cell for one beyond a side (the mirror of the gas solver's ghost)."""
    if periodic:
        return k % n
    if k < 0:
        return 0
    if k > n - 1:
        return n - 1
    return k


def cell_drag_kernel(alpha, a_s, rho, ux, uy, upx, upy, d_p, mu, series, alpha_pack, nx, ny,
                     per_x, per_y, per):
    """The cell drag per solid volume per[c] = beta_c/alpha_s,c [kg m^-3 s^-1] (0 where no solids),
    beta the blended law at the cell's alpha_g, density and slip |u - u_p|, raised in the edge cells
    of a packed region to the series drag of :func:`cavitypde.pic.coupling.edge_beta` when
    ``series``.  Flat (nx ny) arrays, cell (i, j) at i ny + j."""
    a_p = 1.0 - alpha_pack
    half = 0.5 * a_p
    for i in prange(nx):
        for j in range(ny):
            c = i * ny + j
            s_ = a_s[c]
            if not s_ > 0.0:
                per[c] = 0.0
                continue
            a = alpha[c]
            slip = math.hypot(ux[c] - upx[c], uy[c] - upy[c])
            b = _beta(a, rho[c], slip, d_p, mu)
            if series and s_ < a_p:
                hi = s_
                lo = s_
                for di in range(-1, 2):
                    ii = _side_index(i + di, nx, per_x)
                    for dj in range(-1, 2):
                        q = a_s[ii * ny + _side_index(j + dj, ny, per_y)]
                        if q > hi:
                            hi = q
                        if q < lo:
                            lo = q
                if hi >= half and lo < half:
                    U = a * slip
                    bp = _beta(alpha_pack, rho[c], U / alpha_pack, d_p, mu)
                    b = max(b, (s_ / a_p) * (a / alpha_pack) ** 2 * bp)
            per[c] = b / s_


def _chunk(N, K, ch):
    """Parcels lo..hi of chunk ``ch`` of ``K`` contiguous chunks of ``N``."""
    return (N * ch) // K, (N * (ch + 1)) // K


def deposit_vm_kernel(idx, wt, V, v, acc, vol, mx, my):
    """vol[c] = sum w V, (mx, my)[c] = sum w V v over the stencil pairs (w, c) of the parcels (the
    deposits of volume and momentum of ``CoupledStepper._deposit``).  The parcels in ``K`` fixed
    chunks (``acc`` (K, nc, 3) their private sums, :data:`cavitypde.pic._compiled.NCHUNK`) in
    parallel, then per cell the chunks added in chunk order: independent of the thread count."""
    K = acc.shape[0]
    N = idx.shape[0]
    nc = acc.shape[1]
    for ch in prange(K):
        for c in range(nc):
            acc[ch, c, 0] = 0.0
            acc[ch, c, 1] = 0.0
            acc[ch, c, 2] = 0.0
        lo, hi = _chunk(N, K, ch)
        for p in range(_uix(lo), _uix(hi)):   # (unsigned: no index wrap)
            a = V[p]
            bx = a * v[p, 0]
            by = a * v[p, 1]
            for s in range(idx.shape[1]):
                c = _uix(idx[p, s])
                w = wt[p, s]
                acc[ch, c, 0] += w * a
                acc[ch, c, 1] += w * bx
                acc[ch, c, 2] += w * by
    for c in range(nc):          # (serial: one fork-join less)
        a = acc[0, c, 0]
        b = acc[0, c, 1]
        d = acc[0, c, 2]
        for ch in range(1, K):
            a += acc[ch, c, 0]
            b += acc[ch, c, 1]
            d += acc[ch, c, 2]
        vol[c] = a
        mx[c] = b
        my[c] = d


def exchange_step_kernel(idx, wt, V, M, per, vol, rho_p, rho_c, Vc, ux, uy, v, agx, agy, Fc, Fpr, gx, gy,
                         dt, two_way, fixed, cells, acc, Jp, J, vbar, Fs, Ws, f_d, q_d):
    """The pair arrays of :func:`cavitypde.pic.coupling.exchange_pairs` in one pass over the parcels:
    K_c = per_c vol_c (= sum_j S_jc V_j per_c), the cell rates lam_c = per_c/rho_p (0 when ``fixed``)
    + K_c/m_c (when ``two_way``) and phi_c = (1 - exp(-lam_c dt))/(lam_c dt) once per cell; per
    parcel the non-drag acceleration a_p = g + (Fc + Fpr)/M (0 when ``fixed``), the pair impulses
    Jp (N, S, 2), their sum J (N, 2), v_bar = v + J/(2M) (v when ``fixed``), and per cell the
    impulse sums Fs (2, nc) and Ws (nc,) = sum Jp . v_bar.  ``cells`` (nc, 8) and ``acc`` (K, nc, 4)
    scratch (the cell values a pair reads; the sums of K fixed parcel chunks, run in parallel and
    added per cell in chunk order: the results do not depend on the thread count).  m_c = rho_c Vc
    the gas mass of a cell [kg] (rho_c (nc,) the bulk density U[0] [kg/m^3], Vc [m^3]); with
    ``two_way`` also the gas's sources f_d (2, nc) = -Fs/(Vc dt) [N/m^3] and q_d (nc,) =
    -Ws/(Vc dt) [W/m^3] (the numpy lines of ``CoupledStepper.step``, the same operations)."""
    nc = per.shape[0]
    for c in range(nc):
        K = per[c] * vol[c]
        q = 0.0 if fixed else per[c] / rho_p
        if two_way:
            q += K / (rho_c[c] * Vc)
        x = q * dt
        cells[c, 0] = per[c] * dt
        cells[c, 1] = 1.0 / q if q > 0 else 0.0          # w_eq = a_rel/lam, 0 at lam = 0
        cells[c, 2] = -math.expm1(-x) / x if x > 1e-12 else 1.0 - 0.5 * x
        cells[c, 3] = ux[c]
        cells[c, 4] = uy[c]
        cells[c, 5] = agx[c]
        cells[c, 6] = agy[c]
    S = idx.shape[1]
    KC = acc.shape[0]
    for ch in prange(KC):
        for c in range(nc):
            acc[ch, c, 0] = 0.0
            acc[ch, c, 1] = 0.0
            acc[ch, c, 2] = 0.0
        lo, hi = _chunk(idx.shape[0], KC, ch)
        for p in range(_uix(lo), _uix(hi)):   # (unsigned: no index wrap)
            if fixed:
                apx = 0.0
                apy = 0.0
            else:
                apx = gx + (Fc[p, 0] + Fpr[p, 0]) / M[p]
                apy = gy + (Fc[p, 1] + Fpr[p, 1]) / M[p]
            vx = v[p, 0]
            vy = v[p, 1]
            Vp = V[p]
            jx = 0.0
            jy = 0.0
            for s in range(S):
                c = _uix(idx[p, s])
                coef = wt[p, s] * Vp * cells[c, 0]
                iq = cells[c, 1]
                f = cells[c, 2]
                ex = (cells[c, 5] - apx) * iq
                ey = (cells[c, 6] - apy) * iq
                a = coef * (ex + ((cells[c, 3] - vx) - ex) * f)
                b = coef * (ey + ((cells[c, 4] - vy) - ey) * f)
                Jp[p, s, 0] = a
                Jp[p, s, 1] = b
                jx += a
                jy += b
            J[p, 0] = jx
            J[p, 1] = jy
            if not fixed:
                vx = vx + 0.5 * jx / M[p]
                vy = vy + 0.5 * jy / M[p]
            vbar[p, 0] = vx
            vbar[p, 1] = vy
            for s in range(S):
                c = _uix(idx[p, s])
                a = Jp[p, s, 0]
                b = Jp[p, s, 1]
                acc[ch, c, 0] += a
                acc[ch, c, 1] += b
                acc[ch, c, 2] += a * vx + b * vy
    vdt = Vc * dt
    for c in range(nc):          # (serial: one fork-join less)
        a = acc[0, c, 0]
        b = acc[0, c, 1]
        d = acc[0, c, 2]
        for ch in range(1, KC):
            a += acc[ch, c, 0]
            b += acc[ch, c, 1]
            d += acc[ch, c, 2]
        Fs[0, c] = a
        Fs[1, c] = b
        Ws[c] = d
        if two_way:
            f_d[0, c] = -a / vdt
            f_d[1, c] = -b / vdt
            q_d[c] = -d / vdt


def grad_kernel(P, nx, ny, dx, dy, per_x, per_y, out):
    """:func:`cavitypde.pic.mapping.pressure_gradient` of the flat field P (nx ny) into out (2, nc)."""
    for i in range(nx):
        im = i - 1
        ip = i + 1
        if per_x:
            im %= nx
            ip %= nx
        else:
            im = max(im, 0)
            ip = min(ip, nx - 1)
        for j in range(ny):
            jm = j - 1
            jp = j + 1
            if per_y:
                jm %= ny
                jp %= ny
            else:
                jm = max(jm, 0)
                jp = min(jp, ny - 1)
            c = i * ny + j
            out[0, c] = (P[ip * ny + j] - P[im * ny + j]) / (2.0 * dx) if nx > 1 else 0.0
            out[1, c] = (P[i * ny + jp] - P[i * ny + jm]) / (2.0 * dy) if ny > 1 else 0.0


def forces_kernel(idx, wt, V, P, nx, ny, dx, dy, per_x, per_y, Ex, Ey, a_s, J, dt, pressure_force,
                  has_E, gP, cells, Fp, force, P_old):
    """Per parcel, at its stencil (idx, wt): the pressure force Fp = -V (grad P)~ (0 unless
    ``pressure_force``; grad P by :func:`grad_kernel` into ``gP`` (2, nc)) plus, when ``has_E``,
    the steady-jump force -V (E/alpha_s)~ (E = (Ex, Ey) the gas's jump source, per solid fraction,
    0 where no solids), the constant DEM force force = Fp + J/dt and the interpolated P_old = P~
    (~ the kernel interpolant).  ``cells`` (nc, 8) scratch (the cell values a parcel reads, side by
    side in memory).  Parallel over cells and parcel chunks.  Returns max |force component| [N]."""
    grad_kernel(P, nx, ny, dx, dy, per_x, per_y, gP)
    for c in range(P.shape[0]):
        cells[c, 0] = P[c]
        cells[c, 1] = gP[0, c]
        cells[c, 2] = gP[1, c]
        cells[c, 3] = 0.0
        cells[c, 4] = 0.0
        if has_E:
            q = a_s[c]
            r = 1.0 / q if q > 0 else 0.0
            cells[c, 3] = Ex[c] * r
            cells[c, 4] = Ey[c] * r
    S = idx.shape[1]
    N = idx.shape[0]
    fm = np.zeros(NCHUNK)
    for ch in prange(NCHUNK):
        lo, hi = _chunk(N, NCHUNK, ch)
        fmax = 0.0
        for p in range(_uix(lo), _uix(hi)):   # (unsigned: no index wrap)
            gx = 0.0
            gy = 0.0
            ex = 0.0
            ey = 0.0
            po = 0.0
            for s in range(S):
                c = _uix(idx[p, s])
                w = wt[p, s]
                po += cells[c, 0] * w
                gx += cells[c, 1] * w
                gy += cells[c, 2] * w
                ex += cells[c, 3] * w
                ey += cells[c, 4] * w
            if pressure_force:
                fx = -V[p] * gx
                fy = -V[p] * gy
            else:
                fx = 0.0
                fy = 0.0
            if has_E:
                fx = fx + -V[p] * ex
                fy = fy + -V[p] * ey
            Fp[p, 0] = fx
            Fp[p, 1] = fy
            P_old[p] = po
            a = fx + J[p, 0] / dt
            b = fy + J[p, 1] / dt
            force[p, 0] = a
            force[p, 1] = b
            a = abs(a)
            b = abs(b)
            if a > fmax:              # (explicit: the builtin max costs more than the rest here)
                fmax = a
            if b > fmax:
                fmax = b
        fm[ch] = fmax
    fmax = 0.0
    for ch in range(NCHUNK):
        if fm[ch] > fmax:
            fmax = fm[ch]
    return fmax


def post_kernel(x, x0, y0, dx, dy, nx, ny, px, py, V, M, v, P, idx, wt, Jp, v_step, vbar, umx, umy,
                Fp, P_old, gx, gy, dt, two_way, cells, acc, idx_new, wt_new, vol_new, mom_new, dep_c,
                corr, sums, x_keep, v_keep, mean_v0, v0, up_new, Vc, alpha_min, alpha, E, a_new, as_new):
    """The work after the DEM sub-cycle, one pass over the parcels: the new stencil (idx_new,
    wt_new) and the deposits of V and V v (the final velocities ``v``) at it (vol_new, mom_new
    (2, nc): the next step's deposits when nothing moves in between); with ``two_way`` the
    per-parcel compression correction c_j = -Fp_j . v_step_j dt - V_j (P~(x_new) - P_old_j)
    deposited at the old stencil (dep_c) and the drag energy correction corr[c] =
    sum Jp . (v_step - v_bar) (to be negated); sums (6,) += [sum Fp . v_step, sum |Fp . v_step|,
    sum M g . v_step, drag heat sum Jp . (u_mean[c] - v_step), sum |c_j|, 0] (the caller
    multiplies the work terms by dt).  ``cells`` (nc, 4) scratch (the cell values a parcel reads),
    ``acc`` (K, nc, 8) the private sums of K fixed parcel chunks (run in parallel, then added per
    cell and for ``sums`` in chunk order: the results do not depend on the thread count).
    x_keep, v_keep (N, 2): copies of x and v (the stepper's check that nothing moved before the
    next step uses the deposits).  With ``mean_v0`` the step's mean velocity is (v0 + v)/2 (one
    DEM sub-step from v0) and ``v_step`` is not read.  up_new (2, nc): the deposited solid velocity
    mom_new/vol_new (0 where vol_new = 0) of the next step.  Then per cell (the numpy lines of
    ``CoupledStepper._post_numpy``, the same operations, except that the three sums below run
    in cell order where numpy summed pairwise: they can differ in the last bits): the next step's
    solid and gas fractions
    as_new = vol_new/Vc, a_new = max(1 - as_new, alpha_min) (``mapping.solid_to_gas_fraction``;
    the clipped cells counted in sums[8]) and, with ``two_way``, the gas energy E (nc,) [J/m^3]
    (U[3], in place) += -corr/Vc, then += work/Vc, work = -P (a_new - alpha) Vc + dep_c [J] the
    compression work (alpha the gas fraction of the step); sums[5:8] += [sum -corr, sum work,
    sum |work|] (Vc the cell volume [m^3])."""
    nc = P.shape[0]
    for c in range(nc):
        cells[c, 0] = P[c]
        cells[c, 1] = umx[c]
        cells[c, 2] = umy[c]
    KC = acc.shape[0]
    sm = np.zeros((KC, 5))
    N = x.shape[0]
    S = idx.shape[1]
    for ch in prange(KC):
        for c in range(nc):
            for k in range(5):
                acc[ch, c, k] = 0.0
        lo, hi = _chunk(N, KC, ch)
        pw = 0.0
        pwg = 0.0
        gw = 0.0
        heat = 0.0
        cabs = 0.0
        for p in range(_uix(lo), _uix(hi)):   # (unsigned: no index wrap)
            a0, a1, a2, u0, u1, u2 = _axis3((x[p, 0] - x0) / dx - 0.5, nx, px)
            b0, b1, b2, w0, w1, w2 = _axis3((x[p, 1] - y0) / dy - 0.5, ny, py)
            a0 *= ny
            a1 *= ny
            a2 *= ny
            idx_new[p, 0] = a0 + b0          # (written out: the tuple form indexed in a loop costs more)
            idx_new[p, 1] = a0 + b1
            idx_new[p, 2] = a0 + b2
            idx_new[p, 3] = a1 + b0
            idx_new[p, 4] = a1 + b1
            idx_new[p, 5] = a1 + b2
            idx_new[p, 6] = a2 + b0
            idx_new[p, 7] = a2 + b1
            idx_new[p, 8] = a2 + b2
            wt_new[p, 0] = u0 * w0
            wt_new[p, 1] = u0 * w1
            wt_new[p, 2] = u0 * w2
            wt_new[p, 3] = u1 * w0
            wt_new[p, 4] = u1 * w1
            wt_new[p, 5] = u1 * w2
            wt_new[p, 6] = u2 * w0
            wt_new[p, 7] = u2 * w1
            wt_new[p, 8] = u2 * w2
            x_keep[p, 0] = x[p, 0]
            x_keep[p, 1] = x[p, 1]
            v_keep[p, 0] = v[p, 0]
            v_keep[p, 1] = v[p, 1]
            Vp = V[p]
            bx = Vp * v[p, 0]
            by = Vp * v[p, 1]
            pn = 0.0
            for k in range(9):
                c = _uix(idx_new[p, k])
                w = wt_new[p, k]
                acc[ch, c, 0] += w * Vp
                acc[ch, c, 1] += w * bx
                acc[ch, c, 2] += w * by
                pn += cells[c, 0] * w
            if mean_v0:
                sx = (v0[p, 0] + v[p, 0]) / 2.0
                sy = (v0[p, 1] + v[p, 1]) / 2.0
            else:
                sx = v_step[p, 0]
                sy = v_step[p, 1]
            fv = Fp[p, 0] * sx + Fp[p, 1] * sy
            pw += fv
            pwg += abs(fv)
            gw += M[p] * gx * sx + M[p] * gy * sy
            dvx = sx - vbar[p, 0]
            dvy = sy - vbar[p, 1]
            cp = -(fv * dt) - Vp * (pn - P_old[p])
            cabs += abs(cp)
            for s in range(S):
                c = _uix(idx[p, s])
                jx = Jp[p, s, 0]
                jy = Jp[p, s, 1]
                heat += jx * (cells[c, 1] - sx) + jy * (cells[c, 2] - sy)
                if two_way:
                    acc[ch, c, 3] += wt[p, s] * cp
                    acc[ch, c, 4] += jx * dvx + jy * dvy
        sm[ch, 0] = pw
        sm[ch, 1] = pwg
        sm[ch, 2] = gw
        sm[ch, 3] = heat
        sm[ch, 4] = cabs
    for c in range(nc):          # (serial: one fork-join less)
        q0 = acc[0, c, 0]
        q1 = acc[0, c, 1]
        q2 = acc[0, c, 2]
        q3 = acc[0, c, 3]
        q4 = acc[0, c, 4]
        for ch in range(1, KC):
            q0 += acc[ch, c, 0]
            q1 += acc[ch, c, 1]
            q2 += acc[ch, c, 2]
            q3 += acc[ch, c, 3]
            q4 += acc[ch, c, 4]
        vol_new[c] = q0
        mom_new[0, c] = q1
        mom_new[1, c] = q2
        dep_c[c] = q3
        corr[c] = q4
        up_new[0, c] = q1 / q0 if q0 > 0 else 0.0
        up_new[1, c] = q2 / q0 if q0 > 0 else 0.0
    for ch in range(KC):
        for k in range(5):
            sums[k] += sm[ch, k]
    nclip = 0
    s_corr = 0.0
    s_work = 0.0
    s_abs = 0.0
    for c in range(nc):
        a_s = vol_new[c] / Vc
        a_g = 1.0 - a_s
        if a_g < alpha_min:
            a_g = alpha_min
            nclip += 1
        as_new[c] = a_s
        a_new[c] = a_g
        if two_way:
            q = -corr[c]
            E[c] += q / Vc
            s_corr += q
            wk = -P[c] * (a_g - alpha[c]) * Vc
            wk += dep_c[c]
            E[c] += wk / Vc
            s_work += wk
            s_abs += abs(wk)
    sums[5] += s_corr
    sums[6] += s_work
    sums[7] += s_abs
    sums[8] += nclip


def after_gas_kernel(U, Un, W, f_d, has_fd, dt, a_gas, u_mean):
    """The glue of the coupled step after the gas step, one pass over the cells (the numpy lines of
    :meth:`cavitypde.pic.coupling.CoupledStepper.step` are its oracle, the same operations): the
    first cell (i ny + j) where the new state Un (4, nx, ny) is not finite, else -1 and then the
    non-drag gas acceleration a_gas (2, nc) = ((Un - U)[1:3]/dt - f_d)/Un[0] (f_d (2, nx, ny) when
    ``has_fd``) [m/s^2] and the step's mean gas velocity u_mean (2, nc) = (W[1:3] + Un[1:3]/Un[0])/2
    [m/s] (W the primitive state at the start)."""
    nx = Un.shape[1]
    ny = Un.shape[2]
    for i in range(nx):
        for j in range(ny):
            for k in range(4):
                if not math.isfinite(Un[k, i, j]):
                    return i * ny + j
    for i in range(nx):
        for j in range(ny):
            c = i * ny + j
            r = Un[0, i, j]
            for k in range(2):
                m = Un[1 + k, i, j]
                dm = (m - U[1 + k, i, j]) / dt
                if has_fd:
                    dm = dm - f_d[k, i, j]
                a_gas[k, c] = dm / r
                u_mean[k, c] = 0.5 * (W[1 + k, i, j] + m / r)
    return -1


def primitive_kernel(U, alpha, gamma, W):
    """:func:`cavitypde.pic.gas.primitive` (rho, u, v, P) of U (4, nx, ny) into W, the same
    operations (the same bits)."""
    for i in range(U.shape[1]):
        for j in range(U.shape[2]):
            a = alpha[i, j]
            r = U[0, i, j] / a
            u = U[1, i, j] / U[0, i, j]
            v = U[2, i, j] / U[0, i, j]
            W[0, i, j] = r
            W[1, i, j] = u
            W[2, i, j] = v
            W[3, i, j] = (gamma - 1.0) * (U[3, i, j] / a - 0.5 * r * (u * u + v * v))


def same_kernel(a, b, c, d):
    """Whether the (N, 2) arrays a and b are equal element by element (``np.array_equal`` of two
    arrays of one shape, in one pass without a temporary), and (second value) c and d as well (c
    and d of the shape of a; (False, False) when a and b differ)."""
    for p in range(a.shape[0]):
        if a[p, 0] != b[p, 0] or a[p, 1] != b[p, 1]:
            return False, False
    for p in range(c.shape[0]):
        if c[p, 0] != d[p, 0] or c[p, 1] != d[p, 1]:
            return True, False
    return True, True


def check_parcels_kernel(x, v, open_sides, lo_x, hi_x, lo_y, hi_y):
    """One pass over the parcels after the DEM: (the first parcel whose position or velocity (N, 2)
    is not finite, else -1; the number of parcels outside an open side), ``open_sides`` (4,) bool
    (x low, x high, y low, y high) with the bounds [m], by the test of
    ``CoupledStepper._remove_outside`` (kept: x >= lo, x <= hi)."""
    bad = -1
    n = 0
    for p in range(x.shape[0]):
        a = x[p, 0]
        b = x[p, 1]
        if bad < 0 and not (math.isfinite(a) and math.isfinite(b) and math.isfinite(v[p, 0])
                            and math.isfinite(v[p, 1])):
            bad = p
        if (open_sides[0] and not a >= lo_x) or (open_sides[1] and not a <= hi_x) or \
                (open_sides[2] and not b >= lo_y) or (open_sides[3] and not b <= hi_y):
            n += 1
    return bad, n


_KERNELS = ("cell_drag_kernel", "deposit_vm_kernel", "exchange_step_kernel", "grad_kernel",
            "forces_kernel", "post_kernel", "after_gas_kernel", "check_parcels_kernel", "same_kernel",
            "primitive_kernel")
_SERIAL = ("grad_kernel", "after_gas_kernel", "check_parcels_kernel", "same_kernel",
           "primitive_kernel")                                                # (no parallel loop)
_PLAIN = {k: globals()[k] for k in _KERNELS}
if AVAILABLE:
    # the helpers serial; each kernel serial and parallel (numba.prange), by the thread count
    for _name in ("_beta", "_chunk", "_side_index"):
        globals()[_name] = _numba.njit(cache=True)(globals()[_name])
    grad_kernel = _numba.njit(cache=True)(grad_kernel)          # also called by forces_kernel
    _COMPILED = {k: (_numba.njit(cache=True)(globals()[k]) if k != "grad_kernel" else grad_kernel)
                 if k in _SERIAL else two_forms(globals()[k]) for k in _KERNELS}
else:  # pragma: no cover
    _COMPILED = {}


def step_kernels(compiled=True):
    """The kernels of the fused coupled step by name: numba-compiled when ``compiled`` and numba is
    importable, else the plain-Python loops (the stand-in the tests run without numba)."""
    return _COMPILED if (compiled and AVAILABLE) else _PLAIN
