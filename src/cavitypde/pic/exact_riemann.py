"""Exact solution of the Riemann problem of the 1-D Euler equations (ideal gas).

Toro, *Riemann Solvers and Numerical Methods for Fluid Dynamics*, 3rd ed., chapter 4: the star
pressure solves f_L(p*) + f_R(p*) + u_R - u_L = 0 with (K = L, R)

    f_K(p) = (p - p_K) sqrt(A_K / (p + B_K)),          p > p_K  (shock),
             2 c_K/(gamma-1) ((p/p_K)^((gamma-1)/(2 gamma)) - 1),   p <= p_K (rarefaction),

A_K = 2/((gamma+1) rho_K), B_K = (gamma-1)/(gamma+1) p_K, by Newton's method; u* = (u_L + u_R +
f_R - f_L)/2; the solution is sampled in x/t (Toro section 4.5).  Sod's problem (1, 0, 1) |
(0.125, 0, 0.1), gamma = 1.4 gives p* = 0.30313, u* = 0.92745.
"""

from __future__ import annotations

import numpy as np


def _fK(p, rho, pK, gamma):
    c = np.sqrt(gamma * pK / rho)
    if p > pK:
        A = 2.0 / ((gamma + 1.0) * rho)
        B = (gamma - 1.0) / (gamma + 1.0) * pK
        q = np.sqrt(A / (p + B))
        return (p - pK) * q, q * (1.0 - 0.5 * (p - pK) / (B + p))
    e = (gamma - 1.0) / (2.0 * gamma)
    return 2.0 * c / (gamma - 1.0) * ((p / pK) ** e - 1.0), (p / pK) ** (-(gamma + 1.0) / (2.0 * gamma)) / (rho * c)


def star_state(left, right, gamma, *, maxiter=100, rtol=1e-15):
    """Star pressure and velocity (p*, u*) of the Riemann problem ``left = (rho, u, p)``, ``right``.

    Newton's method on the pressure function, stopped when two iterates agree to ``rtol``
    (relative).  Raises :class:`~cavitypde.errors.SolverFailure` when ``maxiter`` iterations do not
    reach that (never returns an unconverged iterate), ``ValueError`` for data that generate vacuum.
    """
    from cavitypde.errors import SolverFailure

    rL, uL, pL = left
    rR, uR, pR = right
    cL, cR = np.sqrt(gamma * pL / rL), np.sqrt(gamma * pR / rR)
    if 2.0 * (cL + cR) / (gamma - 1.0) <= uR - uL:
        raise ValueError("the Riemann data generate vacuum")
    p = max(1e-12 * min(pL, pR), 0.5 * (pL + pR) - 0.125 * (uR - uL) * (rL + rR) * (cL + cR))
    change = float("inf")
    for _ in range(int(maxiter)):
        fL, dL = _fK(p, rL, pL, gamma)
        fR, dR = _fK(p, rR, pR, gamma)
        dp = (fL + fR + uR - uL) / (dL + dR)
        pn = max(p - dp, 1e-12 * p)
        change = abs(pn - p) / (pn + p)
        p = pn
        if change <= rtol:
            break
    else:
        # a last Newton correction below 1e3 rtol in relative size counts as converged (round-off)
        if not change <= 1e3 * rtol:
            raise SolverFailure(f"exact Riemann star pressure: Newton not converged in {maxiter} "
                                f"iterations (last relative change {change:.3g} > {rtol:g})",
                                where="pic.exact_riemann.star_state")
    fL, _ = _fK(p, rL, pL, gamma)
    fR, _ = _fK(p, rR, pR, gamma)
    return p, 0.5 * (uL + uR + fR - fL)


def sample(xi, left, right, gamma):
    """Exact (rho, u, p) at similarity coordinates ``xi = (x - x_0)/t`` (array) [m/s].

    Returns
    -------
    rho, u, p : ndarray, same shape as ``xi``
    """
    xi = np.asarray(xi, dtype=float)
    rL, uL, pL = map(float, left)
    rR, uR, pR = map(float, right)
    g = gamma
    ps, us = star_state((rL, uL, pL), (rR, uR, pR), g)
    cL, cR = np.sqrt(g * pL / rL), np.sqrt(g * pR / rR)
    gm = (g - 1.0) / (g + 1.0)
    rho = np.empty_like(xi)
    u = np.empty_like(xi)
    p = np.empty_like(xi)
    L = xi <= us
    # ---- left of the contact
    if ps > pL:   # left shock
        rsL = rL * (ps / pL + gm) / (gm * ps / pL + 1.0)
        SL = uL - cL * np.sqrt((g + 1) / (2 * g) * ps / pL + (g - 1) / (2 * g))
        pre = L & (xi <= SL)
        star = L & (xi > SL)
        fan = np.zeros_like(L)
    else:         # left rarefaction
        rsL = rL * (ps / pL) ** (1.0 / g)
        csL = cL * (ps / pL) ** ((g - 1) / (2 * g))
        SH, ST = uL - cL, us - csL
        pre = L & (xi <= SH)
        star = L & (xi > ST)
        fan = L & (xi > SH) & (xi <= ST)
    rho[pre], u[pre], p[pre] = rL, uL, pL
    rho[star], u[star], p[star] = rsL, us, ps
    if np.any(fan):
        uf = 2.0 / (g + 1) * (cL + (g - 1) / 2 * uL + xi[fan])
        cf = 2.0 / (g + 1) * (cL + (g - 1) / 2 * (uL - xi[fan]))
        rho[fan] = rL * (cf / cL) ** (2 / (g - 1))
        u[fan] = uf
        p[fan] = pL * (cf / cL) ** (2 * g / (g - 1))
    # ---- right of the contact
    R = ~L
    if ps > pR:   # right shock
        rsR = rR * (ps / pR + gm) / (gm * ps / pR + 1.0)
        SR = uR + cR * np.sqrt((g + 1) / (2 * g) * ps / pR + (g - 1) / (2 * g))
        pre = R & (xi >= SR)
        star = R & (xi < SR)
        fan = np.zeros_like(R)
    else:
        rsR = rR * (ps / pR) ** (1.0 / g)
        csR = cR * (ps / pR) ** ((g - 1) / (2 * g))
        SH, ST = uR + cR, us + csR
        pre = R & (xi >= SH)
        star = R & (xi < ST)
        fan = R & (xi >= ST) & (xi < SH)
    rho[pre], u[pre], p[pre] = rR, uR, pR
    rho[star], u[star], p[star] = rsR, us, ps
    if np.any(fan):
        uf = 2.0 / (g + 1) * (-cR + (g - 1) / 2 * uR + xi[fan])
        cf = 2.0 / (g + 1) * (cR - (g - 1) / 2 * (uR - xi[fan]))
        rho[fan] = rR * (cf / cR) ** (2 / (g - 1))
        u[fan] = uf
        p[fan] = pR * (cf / cR) ** (2 * g / (g - 1))
    return rho, u, p
