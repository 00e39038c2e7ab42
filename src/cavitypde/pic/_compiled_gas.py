"""Compiled (numba) form of the gas right-hand side, with the numpy formulation as its oracle.

:meth:`cavitypde.pic.gas.GasStepper.rhs` (numpy) recovers the primitive state, fills the ghost cells
(:func:`cavitypde.pic.boundary.fill_ghosts`), reconstructs the face states (MUSCL,
:func:`cavitypde.pic.reconstruct.muscl_faces`; the drag-balanced pressure of
``GasStepper._balanced_pressure``), carries them along the steady porosity jump
(``GasStepper._jump_correction``, :func:`cavitypde.pic.gas.steady_jump`), evaluates the HLLC flux
(:func:`cavitypde.pic.riemann.hllc_flux`) weighted by the face alpha, closes the wall faces
(:func:`cavitypde.pic.boundary.close_faces`) and assembles the well-balanced flux divergence.
:func:`flux_kernel` does the same arithmetic (same formulas, same order of the floating-point
operations, the same Newton iterations) in plain loops: :func:`cells_kernel` (primitive recovery
and ghosts), :func:`faces_kernel` for the x and the y faces (one line at a time: a reconstruction
pass into a line buffer, then the balanced pressure, the jump and the HLLC passes over it; such
simple loops vectorise), then :func:`assemble_kernel` (the divergence).  The two-thread form of
``GasStepper`` calls these itself, the x faces in a worker thread (the kernels release the GIL).
:func:`solid_side_kernel` is ``GasStepper._solid_side``, :func:`max_rate_kernel` the CFL rate of
``GasStepper.max_dt`` and :func:`floors_kernel` the positivity floors of ``GasStepper._floors``.

The kernels are plain Python; when numba is importable they are compiled with ``@njit(cache=True)``
(:func:`kernels` gives the compiled or the plain set).  The gas stepper uses the compiled set when
:func:`cavitypde.pic._compiled.use_compiled` is true and ``CAVITYPDE_GAS_NUMPY`` is unset
(``CAVITYPDE_NO_NUMBA=1`` forces numpy everywhere), otherwise the numpy formulation, which stays
the oracle: ``tests/pic/test_compiled_gas.py`` checks the loops (compiled when numba is installed,
else the plain Python loops) against it to 1e-12 of each field's scale.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cavitypde.pic._compiled import AVAILABLE, _numba

__all__ = ["AVAILABLE", "BC_CODES", "LIMITER_CODES", "Kernels", "kernels", "flux_kernel",
           "cells_kernel", "faces_kernel", "assemble_kernel", "solid_side_kernel", "floors_kernel",
           "max_rate_kernel"]

#: boundary kinds as the kernels see them
OPEN, REFLECT, PERIODIC = 0, 1, 2
BC_CODES = {"open": OPEN, "wall": REFLECT, "symmetry": REFLECT, "periodic": PERIODIC}
LIMITER_CODES = {"minmod": 0, "vanleer": 1, "mc": 2}


def _limit(dL, dR, lim):
    """One limited slope (:func:`cavitypde.pic.reconstruct.limited_slope`)."""
    if lim == 0:
        s = min(dL, dR)
        t = max(dL, dR)
        t = min(t, 0.0)
        return max(s, t)
    if lim == 1:
        den = abs(dL) + abs(dR)
        if den > 0:
            return (dL * abs(dR) + abs(dL) * dR) / den
        return 0.0
    sgn = 0.0
    if dL > 0:
        sgn += 1.0
    elif dL < 0:
        sgn -= 1.0
    if dR > 0:
        sgn += 1.0
    elif dR < 0:
        sgn -= 1.0
    s = min(min(2.0 * abs(dL), 2.0 * abs(dR)), 0.5 * abs(dL + dR))
    return s * (0.5 * sgn)


def _open_ghost(rho, un_in, ut, p, rho_f, p_f, gamma, outward):
    """Ghost state (rho, u_n, u_t, P) of an open side (``boundary._open_state``); ``un_in`` is the
    normal velocity of the first interior cell in the grid's sense."""
    un = un_in * outward
    c = math.sqrt(gamma * p / rho)
    Z = rho * c
    pb = 0.5 * (p + p_f) + 0.5 * Z * un
    ub = 0.5 * (p - p_f) / Z + 0.5 * un
    if abs(un) >= c or pb <= 0.0:
        return rho, un_in, ut, p
    pb_safe = max(pb, 1e-300)
    if ub > 0.0:
        return rho * (pb_safe / p) ** (1.0 / gamma), ub * outward, ut, pb
    return rho_f * (pb_safe / p_f) ** (1.0 / gamma), ub * outward, 0.0, pb


def _hllc(rL, uL, vL, pL, rR, uR, vR, pR, ga):
    """HLLC flux (mass, normal momentum, tangential momentum, energy) of one face
    (:func:`cavitypde.pic.riemann.hllc_flux`); u normal, v tangential."""
    cL = math.sqrt(pL / rL * ga)
    cR = math.sqrt(pR / rR * ga)
    SL = min(uL - cL, uR - cR)
    SR = max(uL + cL, uR + cR)
    aL = (SL - uL) * rL
    aR = (SR - uR) * rR
    Ss = (pR - pL + aL * uL - aR * uR) / (aL - aR)
    if Ss >= 0.0:
        r, un, ut, p, aK, SK, s = rL, uL, vL, pL, aL, SL, min(SL, 0.0)
    else:
        r, un, ut, p, aK, SK, s = rR, uR, vR, pR, aR, SR, max(SR, 0.0)
    m = r * un
    fac = aK / (SK - Ss)
    f0 = (fac - r) * s + m
    fn = (fac * Ss - m) * s + p + m * un
    ft = ut * f0
    E = (un * un + ut * ut) * (0.5 * r) + p / (ga - 1.0)
    q = ((((p / aK + Ss) * (Ss - un)) + E / r) * fac - E) * s
    f3 = (E + p) * un + q
    return f0, fn, ft, f3


def _slope_h(sl, k, j, n, h, lo, hi, axis):
    """The balanced slope times the cell size of padded cell ``k`` (0..n+3) along ``axis`` on line
    ``j``, with the ghost rules of ``GasStepper._balanced_pressure`` (wrapped, negated, 0)."""
    if k < 2:
        if lo == PERIODIC:
            c = n + k - 2
        elif lo == REFLECT:
            c = 1 - k
            return -(sl[c, j] * h if axis == 0 else sl[j, c] * h)
        else:
            return 0.0
    elif k > n + 1:
        if hi == PERIODIC:
            c = k - n - 2
        elif hi == REFLECT:
            c = 2 * n + 1 - k
            return -(sl[c, j] * h if axis == 0 else sl[j, c] * h)
        else:
            return 0.0
    else:
        c = k - 2
    return sl[c, j] * h if axis == 0 else sl[j, c] * h


def _fill_ghosts(Wp, nx, ny, bc, far, gamma, act_x, act_y):
    """Ghost layers of ``Wp`` (4, nx + 4, ny + 4) in place (:func:`cavitypde.pic.boundary.fill_ghosts`)."""
    if act_x:
        for j in range(2, ny + 2):
            for side in range(2):
                kind = bc[side]
                if kind == PERIODIC:
                    for c in range(4):
                        if side == 0:
                            Wp[c, 0, j] = Wp[c, nx, j]
                            Wp[c, 1, j] = Wp[c, nx + 1, j]
                        else:
                            Wp[c, nx + 2, j] = Wp[c, 2, j]
                            Wp[c, nx + 3, j] = Wp[c, 3, j]
                elif kind == REFLECT:
                    g0, g1, i0, i1 = (1, 0, 2, 3) if side == 0 else (nx + 2, nx + 3, nx + 1, nx)
                    for c in range(4):
                        Wp[c, g0, j] = Wp[c, i0, j]
                        Wp[c, g1, j] = Wp[c, i1, j]
                    Wp[1, g0, j] *= -1.0
                    Wp[1, g1, j] *= -1.0
                else:
                    i0 = 2 if side == 0 else nx + 1
                    outward = -1.0 if side == 0 else 1.0
                    r, un, ut, p = _open_ghost(Wp[0, i0, j], Wp[1, i0, j], Wp[2, i0, j], Wp[3, i0, j],
                                               far[side, 0], far[side, 1], gamma, outward)
                    for g in ((0, 1) if side == 0 else (nx + 2, nx + 3)):
                        Wp[0, g, j] = r
                        Wp[1, g, j] = un
                        Wp[2, g, j] = ut
                        Wp[3, g, j] = p
    if act_y:
        for i in range(2, nx + 2):
            for side in range(2):
                kind = bc[2 + side]
                if kind == PERIODIC:
                    for c in range(4):
                        if side == 0:
                            Wp[c, i, 0] = Wp[c, i, ny]
                            Wp[c, i, 1] = Wp[c, i, ny + 1]
                        else:
                            Wp[c, i, ny + 2] = Wp[c, i, 2]
                            Wp[c, i, ny + 3] = Wp[c, i, 3]
                elif kind == REFLECT:
                    g0, g1, i0, i1 = (1, 0, 2, 3) if side == 0 else (ny + 2, ny + 3, ny + 1, ny)
                    for c in range(4):
                        Wp[c, i, g0] = Wp[c, i, i0]
                        Wp[c, i, g1] = Wp[c, i, i1]
                    Wp[2, i, g0] *= -1.0
                    Wp[2, i, g1] *= -1.0
                else:
                    i0 = 2 if side == 0 else ny + 1
                    outward = -1.0 if side == 0 else 1.0
                    r, un, ut, p = _open_ghost(Wp[0, i, i0], Wp[2, i, i0], Wp[1, i, i0], Wp[3, i, i0],
                                               far[2 + side, 0], far[2 + side, 1], gamma, outward)
                    for g in ((0, 1) if side == 0 else (ny + 2, ny + 3)):
                        Wp[0, i, g] = r
                        Wp[2, i, g] = un
                        Wp[1, i, g] = ut
                        Wp[3, i, g] = p


def _recon_line(Wp, axis, o, n_in, lim, B):
    """MUSCL face values (:func:`cavitypde.pic.reconstruct.muscl_faces`) of the faces of line ``o``
    into B (8, n_in): B[0:4] the low side (rho, u_n, u_t, P), B[4:8] the high side.  Axis 0: line o
    is the face index f, the faces along it j = 0..ny-1 between padded cells (f + 1, f + 2, j + 2);
    axis 1: line o is the cell row i, faces f = 0..ny between padded cells (i + 2, f + 1, f + 2)."""
    for c in range(4):
        k = c
        if axis == 1 and c == 1:
            k = 2
        elif axis == 1 and c == 2:
            k = 1
        if axis == 0:
            for q in range(n_in):
                w0 = Wp[k, o, q + 2]
                w1 = Wp[k, o + 1, q + 2]
                w2 = Wp[k, o + 2, q + 2]
                w3 = Wp[k, o + 3, q + 2]
                d1 = w2 - w1
                B[c, q] = w1 + _limit(w1 - w0, d1, lim) * 0.5
                B[4 + c, q] = w2 - _limit(d1, w3 - w2, lim) * 0.5
        else:
            for q in range(n_in):
                w0 = Wp[k, o + 2, q]
                w1 = Wp[k, o + 2, q + 1]
                w2 = Wp[k, o + 2, q + 2]
                w3 = Wp[k, o + 2, q + 3]
                d1 = w2 - w1
                B[c, q] = w1 + _limit(w1 - w0, d1, lim) * 0.5
                B[4 + c, q] = w2 - _limit(d1, w3 - w2, lim) * 0.5


def _pad_slopes(sl, axis, n, m, h, lo, hi, SP):
    """The balanced slopes times the cell size with two ghost cells per end along ``axis``
    (``GasStepper._balanced_pressure``): SP (n + 4, m) for axis 0, (m, n + 4) for axis 1."""
    if axis == 0:
        for k in range(n + 4):
            for j in range(m):
                SP[k, j] = _slope_h(sl, k, j, n, h, lo, hi, 0)
    else:
        for j in range(m):
            for k in range(n + 4):
                SP[j, k] = _slope_h(sl, k, j, n, h, lo, hi, 1)


def _balanced_line(Wp, axis, o, n_in, SP, B):
    """Drag-balanced pressure face values (``GasStepper._balanced_pressure``) of the faces of line
    ``o`` (see :func:`_recon_line`), in place in B[3] and B[7] where a cell of the face has a slope."""
    for q in range(n_in):
        if axis == 0:
            w0 = Wp[3, o, q + 2]
            w1 = Wp[3, o + 1, q + 2]
            w2 = Wp[3, o + 2, q + 2]
            w3 = Wp[3, o + 3, q + 2]
            s0 = SP[o, q]
            s1 = SP[o + 1, q]
            s2 = SP[o + 2, q]
            s3 = SP[o + 3, q]
        else:
            w0 = Wp[3, o + 2, q]
            w1 = Wp[3, o + 2, q + 1]
            w2 = Wp[3, o + 2, q + 2]
            w3 = Wp[3, o + 2, q + 3]
            s0 = SP[o, q]
            s1 = SP[o, q + 1]
            s2 = SP[o, q + 2]
            s3 = SP[o, q + 3]
        # evaluated everywhere, kept where a cell of the face has a slope (a select: vectorises)
        q0 = w1 - w0 - 0.5 * (s1 + s0)
        q1 = w2 - w1 - 0.5 * (s2 + s1)
        q2 = w3 - w2 - 0.5 * (s3 + s2)
        g1 = math.copysign(min(abs(q0), abs(q1)), q0) if q0 * q1 > 0 else 0.0
        g2 = math.copysign(min(abs(q1), abs(q2)), q1) if q1 * q2 > 0 else 0.0
        pmin = min(w1, w2)
        pmax = max(w1, w2)
        on = s1 != 0 or s2 != 0
        B[3, q] = min(max(w1 + 0.5 * (s1 + g1), pmin), pmax) if on else B[3, q]
        B[7, q] = min(max(w2 - 0.5 * (s2 + g2), pmin), pmax) if on else B[7, q]


def _jump_batch(X, nb, gamma, iterations):
    """:func:`cavitypde.pic.gas.steady_jump` for ``nb`` states at once: X[0:4] the inputs (rho, u_n,
    P, ratio); the Newton iterations run over the batch, so that the powers of different states
    overlap (one state is a chain of dependent powers, about 1.7x slower).  Fills X[4] theta,
    X[5] theta^(gamma-1), X[6] f, X[7] f', X[8] h, X[9] q, X[10] q ratio^2; per state the same
    operations as the numpy form.  The first residual, at theta = 1, needs no power
    (theta^(gamma-1) = 1 and 1/theta^2 = 1 exactly)."""
    g1 = gamma - 1.0
    for k in range(nb):
        h = gamma / (gamma - 1.0) * X[2, k] / X[0, k]
        q = 0.5 * X[1, k] * X[1, k]
        qr = q * X[3, k] * X[3, k]
        tg = 1.0
        X[4, k] = 1.0
        X[5, k] = tg
        X[6, k] = h * (tg - 1.0) + qr - q
        X[7, k] = g1 * h * tg - 2.0 * qr
        X[8, k] = h
        X[9, k] = q
        X[10, k] = qr
    for it in range(iterations):
        for k in range(nb):
            fp = X[7, k]
            th = X[4, k] - X[6, k] / (fp if fp > 0 else math.inf)
            if th < 0.5:
                th = 0.5
            tg = th ** g1
            it2 = 1.0 / (th * th)
            h = X[8, k]
            qr = X[10, k]
            X[6, k] = h * (tg - 1.0) + qr * it2 - X[9, k]
            X[7, k] = (g1 * h * tg - 2.0 * qr * it2) / th
            X[4, k] = th
            X[5, k] = tg


def _jump_line(axis, o, n, n_in, gamma, af, jr, jm, P, B, DL, DR, JI, JX):
    """The steady-jump states and momentum corrections D = alpha_f (Pi* - P_c) - alpha_c (Pi - P_c),
    Pi = rho u_n^2 + P (``GasStepper._jump_correction``) of the masked faces of line ``o`` (see
    :func:`_recon_line`), in place in B; DL, DR of the line (0 where a side is not mapped, and where
    the jump fails, which keeps the state).  JI, JX: work space."""
    nb = 0
    for q in range(n_in):
        f = o if axis == 0 else q
        j = q if axis == 0 else o
        for side in range(2):
            if axis == 0:
                on = jm[side, f, j]
            else:
                on = jm[side, j, f]
            if not on:
                continue
            # the cell of this side: f - 1 on the left, f on the right (clamped at the ends)
            if side == 0:
                k = f - 1 if f > 0 else 0
            else:
                k = f if f < n else n - 1
            if axis == 0:
                JX[11, nb] = jr[side, f, j]
                JX[3, nb] = jr[2 + side, f, j]
                JX[12, nb] = P[k, j]
            else:
                JX[11, nb] = jr[side, j, f]
                JX[3, nb] = jr[2 + side, j, f]
                JX[12, nb] = P[j, k]
            JX[0, nb] = B[4 * side, q]
            JX[1, nb] = B[4 * side + 1, q]
            JX[2, nb] = B[4 * side + 3, q]
            JI[nb] = 2 * q + side
            nb += 1
        if axis == 0:
            DL[f, j] = 0.0
            DR[f, j] = 0.0
        else:
            DL[j, f] = 0.0
            DR[j, f] = 0.0
    _jump_batch(JX, nb, gamma, 4)
    for e in range(nb):
        th = JX[4, e]
        f_ = JX[6, e]
        fp = JX[7, e]
        if not (fp > 0 and abs(f_) <= 1e-12 * (JX[8, e] + JX[9, e]) and math.isfinite(th)):
            continue
        r = JX[0, e]
        un = JX[1, e]
        p = JX[2, e]
        rs = r * th
        us = un * JX[3, e] / th
        ps = p * (JX[5, e] * th)
        q = JI[e] // 2
        side = JI[e] - 2 * q
        f = o if axis == 0 else q
        j = q if axis == 0 else o
        a_f = af[f, j] if axis == 0 else af[j, f]
        Pc = JX[12, e]
        pi0 = r * un * un + p
        pis = rs * us * us + ps
        d = a_f * (pis - Pc) - JX[11, e] * (pi0 - Pc)
        B[4 * side, q] = rs
        B[4 * side + 1, q] = us
        B[4 * side + 3, q] = ps
        if side == 0:
            if axis == 0:
                DL[f, j] = d
            else:
                DL[j, f] = d
        else:
            if axis == 0:
                DR[f, j] = d
            else:
                DR[j, f] = d


def _faces(Wp, axis, n, m, lim, gamma, bc_lo, bc_hi, h, af, has_bal, sl, has_jump, jr, jm, P, F, DL, DR):
    """All faces normal to ``axis`` (n + 1 per line, m lines): reconstruction, balanced pressure,
    steady jump and the alpha-weighted HLLC flux into F (4, faces), corrections into DL, DR.

    One line at a time in simple passes over a line buffer (they vectorise): axis 0 runs over the
    face index f with the faces j = 0..m-1 of the line contiguous in memory, axis 1 over the cell rows.
    """
    nn = 1 + axis
    tt = 2 - axis
    n_out = n + 1 if axis == 0 else m
    n_in = m if axis == 0 else n + 1
    B = np.empty((8, n_in))
    if has_bal:
        SP = np.empty((n + 4, m)) if axis == 0 else np.empty((m, n + 4))
        _pad_slopes(sl, axis, n, m, h, bc_lo, bc_hi, SP)
    else:
        SP = np.empty((1, 1))
    # the jump states of one line (both sides of every face at most)
    JI = np.empty(2 * n_in, dtype=np.int64)
    JX = np.empty((13, 2 * n_in))
    for o in range(n_out):
        _recon_line(Wp, axis, o, n_in, lim, B)
        if has_bal:
            _balanced_line(Wp, axis, o, n_in, SP, B)
        if has_jump:
            _jump_line(axis, o, n, n_in, gamma, af, jr, jm, P, B, DL, DR, JI, JX)
        if axis == 0:
            for q in range(n_in):
                f0, fn, ft, f3 = _hllc(B[0, q], B[1, q], B[2, q], B[3, q],
                                       B[4, q], B[5, q], B[6, q], B[7, q], gamma)
                a_f = af[o, q]
                F[0, o, q] = f0 * a_f
                F[1, o, q] = fn * a_f
                F[2, o, q] = ft * a_f
                F[3, o, q] = f3 * a_f
        else:
            for q in range(n_in):
                f0, fn, ft, f3 = _hllc(B[0, q], B[1, q], B[2, q], B[3, q],
                                       B[4, q], B[5, q], B[6, q], B[7, q], gamma)
                a_f = af[o, q]
                F[0, o, q] = f0 * a_f
                F[2, o, q] = fn * a_f
                F[1, o, q] = ft * a_f
                F[3, o, q] = f3 * a_f
    # walls and symmetry planes: no mass, energy or tangential momentum through the face
    for side in range(2):
        if (bc_lo if side == 0 else bc_hi) != REFLECT:
            continue
        f = 0 if side == 0 else n
        for j in range(m):
            for c in (0, tt, 3):
                if axis == 0:
                    F[c, f, j] = 0.0
                else:
                    F[c, j, f] = 0.0


def cells_kernel(U, alpha, Wp, gamma, bc, far, act_x, act_y):
    """Primitive state of U into the interior of Wp (:func:`cavitypde.pic.gas.primitive`) and its
    ghost cells (:func:`_fill_ghosts`)."""
    nx = U.shape[1]
    ny = U.shape[2]
    g1 = gamma - 1.0
    for i in range(nx):
        for j in range(ny):
            a = alpha[i, j]
            r = U[0, i, j] / a
            u = U[1, i, j] / U[0, i, j]
            v = U[2, i, j] / U[0, i, j]
            Wp[0, i + 2, j + 2] = r
            Wp[1, i + 2, j + 2] = u
            Wp[2, i + 2, j + 2] = v
            Wp[3, i + 2, j + 2] = g1 * (U[3, i, j] / a - 0.5 * r * (u * u + v * v))
    _fill_ghosts(Wp, nx, ny, bc, far, gamma, act_x, act_y)


def assemble_kernel(Wp, dx, dy, act_x, act_y, afx, afy, has_jx, has_jy, R, Fx, Fy, DxL, DxR, DyL,
                    DyR, dsrc):
    """R (4, nx, ny): the flux divergence with the well-balanced nozzling and the jump source
    ``dsrc`` (2, nx, ny) [N/m^3] (``GasStepper._flux_numpy``)."""
    nx = R.shape[1]
    ny = R.shape[2]
    P = Wp[3, 2:nx + 2, 2:ny + 2]
    idx = 1.0 / dx
    idy = 1.0 / dy
    for i in range(nx):
        for j in range(ny):
            p = P[i, j]
            r0 = 0.0
            r1 = 0.0
            r2 = 0.0
            r3 = 0.0
            if act_x:
                r0 = (Fx[0, i, j] - Fx[0, i + 1, j]) * idx
                r1 = ((Fx[1, i, j] - afx[i, j] * p) - (Fx[1, i + 1, j] - afx[i + 1, j] * p)) * idx
                r2 = (Fx[2, i, j] - Fx[2, i + 1, j]) * idx
                r3 = (Fx[3, i, j] - Fx[3, i + 1, j]) * idx
                if has_jx:
                    d = idx * (DxL[i + 1, j] - DxR[i, j])
                    dsrc[0, i, j] = d
                    r1 += d
            if act_y:
                r0 += idy * (Fy[0, i, j] - Fy[0, i, j + 1])
                r1 += idy * (Fy[1, i, j] - Fy[1, i, j + 1])
                r3 += idy * (Fy[3, i, j] - Fy[3, i, j + 1])
                r2 += idy * ((Fy[2, i, j] - afy[i, j] * p) - (Fy[2, i, j + 1] - afy[i, j + 1] * p))
                if has_jy:
                    d = idy * (DyL[i, j + 1] - DyR[i, j])
                    dsrc[1, i, j] = d
                    r2 += d
            R[0, i, j] = r0
            R[1, i, j] = r1
            R[2, i, j] = r2
            R[3, i, j] = r3


def flux_kernel(U, alpha, Wp, gamma, dx, dy, lim, bc, far, act_x, act_y, afx, afy,
                has_bal, slx, sly, has_jx, jrx, jmx, has_jy, jry, jmy,
                R, Fx, Fy, DxL, DxR, DyL, DyR, dsrc):
    """Flux part of ``GasStepper.rhs``: fills Wp (primitive with ghosts), the alpha-weighted face
    fluxes Fx (4, nx + 1, ny), Fy (4, nx, ny + 1), the jump corrections DxL, DxR, DyL, DyR, their
    source ``dsrc`` (2, nx, ny) [N/m^3] and R (4, nx, ny), the flux divergence with the
    well-balanced nozzling and the jump source.  ``bc`` (4,) codes :data:`BC_CODES`, ``far`` (4, 2)
    (rho_far, p_far) per side, ``jr*`` (4, faces) = (alpha_L, alpha_R, ratio_L, ratio_R),
    ``jm*`` (2, faces) the masks; ``sl*`` (nx, ny) the balanced pressure slopes [Pa/m].
    The same as :func:`cells_kernel`, :func:`faces_kernel` for each active axis and
    :func:`assemble_kernel` in turn (which the two-thread form calls itself)."""
    nx = U.shape[1]
    ny = U.shape[2]
    _cells(U, alpha, Wp, gamma, bc, far, act_x, act_y)
    P = Wp[3, 2:nx + 2, 2:ny + 2]
    if act_x:
        _faces(Wp, 0, nx, ny, lim, gamma, bc[0], bc[1], dx, afx, has_bal, slx, has_jx, jrx, jmx, P,
               Fx, DxL, DxR)
    if act_y:
        _faces(Wp, 1, ny, nx, lim, gamma, bc[2], bc[3], dy, afy, has_bal, sly, has_jy, jry, jmy, P,
               Fy, DyL, DyR)
    _assemble(Wp, dx, dy, act_x, act_y, afx, afy, has_jx, has_jy, R, Fx, Fy, DxL, DxR, DyL, DyR,
              dsrc)


def _share(T, sL, sR, fL, fR):
    tot = sL + sR
    if tot > 0:
        return T * sL / tot, T * sR / tot
    return fL, fR


def solid_side_kernel(alpha, DxL, DxR, DyL, DyR, has_x, has_y, per_x, per_y, dx, dy, E):
    """``GasStepper._solid_side``: the jump corrections shared among the two cells of each face in
    proportion to their solid fractions, into E (2, nx, ny) [N/m^3] (zeroed by the caller)."""
    nx = alpha.shape[0]
    ny = alpha.shape[1]
    if has_x:
        for f in range(1, nx):
            for j in range(ny):
                T = DxL[f, j] - DxR[f, j]
                a, b = _share(T, 1.0 - alpha[f - 1, j], 1.0 - alpha[f, j], DxL[f, j], -DxR[f, j])
                E[0, f - 1, j] += a
                E[0, f, j] += b
        for j in range(ny):
            if per_x:
                a, b = _share(DxL[nx, j] - DxR[0, j], 1.0 - alpha[nx - 1, j], 1.0 - alpha[0, j],
                              DxL[nx, j], -DxR[0, j])
                E[0, nx - 1, j] += a
                E[0, 0, j] += b
            else:
                E[0, 0, j] -= DxR[0, j]
                E[0, nx - 1, j] += DxL[nx, j]
        for i in range(nx):
            for j in range(ny):
                E[0, i, j] /= dx
    if has_y:
        for i in range(nx):
            for f in range(1, ny):
                T = DyL[i, f] - DyR[i, f]
                a, b = _share(T, 1.0 - alpha[i, f - 1], 1.0 - alpha[i, f], DyL[i, f], -DyR[i, f])
                E[1, i, f - 1] += a
                E[1, i, f] += b
            if per_y:
                a, b = _share(DyL[i, ny] - DyR[i, 0], 1.0 - alpha[i, ny - 1], 1.0 - alpha[i, 0],
                              DyL[i, ny], -DyR[i, 0])
                E[1, i, ny - 1] += a
                E[1, i, 0] += b
            else:
                E[1, i, 0] -= DyR[i, 0]
                E[1, i, ny - 1] += DyL[i, ny]
            for j in range(ny):
                E[1, i, j] /= dy


def max_rate_kernel(U, alpha, gamma, cfl_x, cfl_y, act_x, act_y):
    """max over the cells of ((|u| + c) cfl_x + (|v| + c) cfl_y) [1/s] (``GasStepper.max_dt``);
    NaN if any cell's rate is NaN."""
    nx = U.shape[1]
    ny = U.shape[2]
    g1 = gamma - 1.0
    rmax = 0.0
    bad = False
    for i in range(nx):
        for j in range(ny):
            a = alpha[i, j]
            r = U[0, i, j] / a
            u = U[1, i, j] / U[0, i, j]
            v = U[2, i, j] / U[0, i, j]
            p = g1 * (U[3, i, j] / a - 0.5 * r * (u * u + v * v))
            c = math.sqrt(gamma * p / r) if gamma * p / r >= 0 else math.nan
            rate = 0.0
            if act_x:
                rate = (abs(u) + c) * cfl_x[i, j]
            if act_y:
                rate = rate + (abs(v) + c) * cfl_y[i, j]
            if rate > rmax:
                rmax = rate
            elif not rate == rate:
                bad = True
    return math.nan if bad else rmax


def floors_kernel(U, alpha, rho_floor, p_floor, gamma, out):
    """The positivity floors of ``GasStepper._floors`` on U (4, nx, ny) in place; ``out`` (4,) gets
    (resets of rho, added mass per cell area, resets of P, added energy per cell area)."""
    nx = U.shape[1]
    ny = U.shape[2]
    nr = 0
    npf = 0
    dm = 0.0
    de = 0.0
    for i in range(nx):
        for j in range(ny):
            lo = alpha[i, j] * rho_floor
            if U[0, i, j] < lo:
                dm += lo - U[0, i, j]
                U[0, i, j] = lo
                nr += 1
    for i in range(nx):
        for j in range(ny):
            ke = 0.5 * (U[1, i, j] ** 2 + U[2, i, j] ** 2) / U[0, i, j]
            emin = alpha[i, j] * p_floor / (gamma - 1.0)
            if U[3, i, j] - ke < emin:
                new = ke + emin
                de += new - U[3, i, j]
                U[3, i, j] = new
                npf += 1
    out[0] = nr
    out[1] = dm
    out[2] = npf
    out[3] = de


_cells = cells_kernel
_assemble = assemble_kernel
faces_kernel = _faces
if AVAILABLE:
    # nogil: the two-thread form runs the x and the y faces at once (GasStepper.threads)
    _jit = _numba.njit(cache=True, error_model="numpy", nogil=True)
    _limit = _jit(_limit)
    _open_ghost = _jit(_open_ghost)
    _hllc = _jit(_hllc)
    _slope_h = _jit(_slope_h)
    _recon_line = _jit(_recon_line)
    _pad_slopes = _jit(_pad_slopes)
    _balanced_line = _jit(_balanced_line)
    _jump_batch = _jit(_jump_batch)
    _jump_line = _jit(_jump_line)
    _fill_ghosts = _jit(_fill_ghosts)
    _faces = _jit(_faces)
    _share = _jit(_share)
    _cells = _jit(_cells)
    _assemble = _jit(_assemble)


class Kernels(NamedTuple):
    """The loop kernels of one form (compiled or plain Python)."""
    flux: object
    solid_side: object
    floors: object
    max_rate: object
    cells: object
    faces: object
    assemble: object


PLAIN = Kernels(flux_kernel, solid_side_kernel, floors_kernel, max_rate_kernel, cells_kernel,
                faces_kernel, assemble_kernel)
COMPILED = None
if AVAILABLE:
    COMPILED = Kernels(_jit(flux_kernel), _jit(solid_side_kernel), _jit(floors_kernel),
                       _jit(max_rate_kernel), _cells, _faces, _assemble)


def kernels(compiled=True):
    """The :class:`Kernels` (flux, solid side, floors, max rate, cells, faces, assemble): compiled
    when ``compiled`` and numba is available, else the plain Python loops."""
    return COMPILED if (compiled and AVAILABLE) else PLAIN


def set_coupling_kernel(a, per_x, per_y, dx, dy, act_x, act_y, steady, afx, afy, dax, day, cfl_x,
                        cfl_y, jrx, jmx, jry, jmy):
    """``GasStepper.set_coupling`` of a new alpha_g ``a`` (nx, ny) in one pass per face direction
    (the numpy formulation there is the oracle: the same operations, so the same bits).

    Writes the face alpha afx (nx + 1, ny) and afy (nx, ny + 1) (the mean of the two cells, ghosts
    by :func:`cavitypde.pic.boundary.pad_alpha`: a copy of the boundary cell, the other end across a
    periodic side), dax = (afx[i+1] - afx[i])/dx (nx, ny) and day (when the axis is active), the CFL
    factors cfl_x = max(afx[i], afx[i+1])/(a dx) and cfl_y, and with ``steady`` the steady-jump
    faces of each active axis: jrx (4, nx + 1, ny) = (alpha_L, alpha_R, alpha_L/alpha_f,
    alpha_R/alpha_f) (1 for alpha_f where alpha_f <= 0) and jmx (2, nx + 1, ny) the masks
    alpha_f > 0 and alpha_L (alpha_R) != alpha_f; jry, jmy the same on the y faces.  Returns
    (number of masked x faces, number of masked y faces, number of cells with alpha not > 0 or not
    finite): when the last is not 0 nothing else is computed, and the caller refuses the input."""
    nx = a.shape[0]
    ny = a.shape[1]
    bad = 0
    for i in range(nx):
        for j in range(ny):
            q = a[i, j]
            if not (q > 0.0 and math.isfinite(q)):
                bad += 1
    if bad:
        return 0, 0, bad                  # (validated before anything is computed)
    nmx = 0
    for i in range(nx + 1):
        il = i - 1
        ir = i
        if il < 0:
            il = nx - 1 if per_x else 0
        if ir > nx - 1:
            ir = 0 if per_x else nx - 1
        for j in range(ny):
            aL = a[il, j]
            aR = a[ir, j]
            af = 0.5 * (aL + aR)
            afx[i, j] = af
            if steady and act_x:
                pos = af > 0.0
                safe = af if pos else 1.0
                jrx[0, i, j] = aL
                jrx[1, i, j] = aR
                jrx[2, i, j] = aL / safe
                jrx[3, i, j] = aR / safe
                mL = pos and aL != af
                mR = pos and aR != af
                jmx[0, i, j] = mL
                jmx[1, i, j] = mR
                if mL or mR:
                    nmx += 1
    nmy = 0
    for i in range(nx):
        for j in range(ny + 1):
            jl = j - 1
            jr = j
            if jl < 0:
                jl = ny - 1 if per_y else 0
            if jr > ny - 1:
                jr = 0 if per_y else ny - 1
            aL = a[i, jl]
            aR = a[i, jr]
            af = 0.5 * (aL + aR)
            afy[i, j] = af
            if steady and act_y:
                pos = af > 0.0
                safe = af if pos else 1.0
                jry[0, i, j] = aL
                jry[1, i, j] = aR
                jry[2, i, j] = aL / safe
                jry[3, i, j] = aR / safe
                mL = pos and aL != af
                mR = pos and aR != af
                jmy[0, i, j] = mL
                jmy[1, i, j] = mR
                if mL or mR:
                    nmy += 1
    for i in range(nx):
        for j in range(ny):
            ad = a[i, j] * dx
            ay = a[i, j] * dy
            lo = afx[i, j]
            hi = afx[i + 1, j]
            cfl_x[i, j] = (hi if hi > lo else lo) / ad
            if act_x:
                dax[i, j] = (hi - lo) / dx
            lo = afy[i, j]
            hi = afy[i, j + 1]
            cfl_y[i, j] = (hi if hi > lo else lo) / ay
            if act_y:
                day[i, j] = (hi - lo) / dy
    return nmx, nmy, bad


#: :func:`set_coupling_kernel` compiled (None without numba)
COMPILED_SET_COUPLING = _jit(set_coupling_kernel) if AVAILABLE else None


def set_coupling_kernel_for(compiled=True):
    """:func:`set_coupling_kernel`, compiled when ``compiled`` and numba is available, else the
    plain-Python loop."""
    return COMPILED_SET_COUPLING if (compiled and AVAILABLE) else set_coupling_kernel
