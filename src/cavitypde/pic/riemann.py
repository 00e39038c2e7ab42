"""HLLC approximate Riemann solver for the 2-D Euler equations of an ideal gas.

Toro, Spruce & Speares (1994); Toro, *Riemann Solvers and Numerical Methods for Fluid Dynamics*,
3rd ed., section 10.4.  With the Davis wave-speed estimates

    S_L = min(u_L - c_L, u_R - c_R),     S_R = max(u_L + c_L, u_R + c_R),

the contact speed (Toro eq. 10.37)

    S* = (p_R - p_L + rho_L u_L (S_L - u_L) - rho_R u_R (S_R - u_R))
         / (rho_L (S_L - u_L) - rho_R (S_R - u_R))

and the star states (Toro eq. 10.39), K = L, R,

    U*_K = rho_K (S_K - u_K)/(S_K - S*) [1, S*, v_K, E_K/rho_K + (S* - u_K)(S* + p_K/(rho_K (S_K - u_K)))],

the flux is F = F_K + s (U*_K - U_K) with K = L, s = min(S_L, 0) when S* >= 0 and K = R,
s = max(S_R, 0) otherwise.  This covers the four regions of the wave fan (s = 0 gives the
supersonic upwind flux) while evaluating one side only: the upwind state is selected first.

A stationary contact (u_L = u_R = 0, p_L = p_R, any rho_L, rho_R) gives S* = 0 and a normal-momentum
flux equal to p exactly, which the well-balanced nozzling discretisation of :mod:`cavitypde.pic.gas`
relies on.

Arrays: primitive states ``W = (rho, u, v, p)`` stacked on the first axis, shape (4, ...); units
kg m^-3, m s^-1, m s^-1, Pa.  Fluxes are per unit face area: (kg, kg m s^-1, kg m s^-1, J) m^-2 s^-1.
"""

from __future__ import annotations

import numpy as np


def euler_flux(W, gamma, axis):
    """Exact Euler flux along ``axis`` (0 = x, 1 = y) of primitive states ``W`` (4, ...)."""
    rho, p = W[0], W[3]
    un, ut = W[1 + axis], W[2 - axis]
    E = p / (gamma - 1.0) + 0.5 * rho * (un * un + ut * ut)
    F = np.empty_like(W)
    m = rho * un
    F[0] = m
    F[1 + axis] = m * un + p
    F[2 - axis] = m * ut
    F[3] = (E + p) * un
    return F


def hllc_flux(WL, WR, gamma, axis, out=None):
    """HLLC flux between left and right primitive states along ``axis``.

    Parameters
    ----------
    WL, WR : ndarray, shape (4, ...)
        Primitive states (rho [kg/m^3], u [m/s], v [m/s], p [Pa]) on the two sides of each face;
        "left" is the side of lower index along ``axis``.
    gamma : float
        Adiabatic index.
    axis : int
        0 for faces normal to x, 1 for faces normal to y.
    out : ndarray, shape (4, ...), optional
        Where to write the flux.

    Returns
    -------
    F : ndarray, shape (4, ...)
        Flux of (rho, rho u, rho v, rho E) per unit face area.
    """
    n, t = 1 + axis, 2 - axis
    rL, uL, pL = WL[0], WL[n], WL[3]
    rR, uR, pR = WR[0], WR[n], WR[3]
    ga = float(gamma)
    cL = np.divide(pL, rL)
    cL *= ga
    np.sqrt(cL, out=cL)
    cR = np.divide(pR, rR)
    cR *= ga
    np.sqrt(cR, out=cR)
    SL = np.minimum(uL - cL, uR - cR)
    np.add(uL, cL, out=cL)
    np.add(uR, cR, out=cR)
    SR = np.maximum(cL, cR, out=cL)
    del cR
    aL = np.subtract(SL, uL)
    aL *= rL                         # rho_L (S_L - u_L) < 0
    aR = np.subtract(SR, uR)
    aR *= rR                         # rho_R (S_R - u_R) > 0
    Ss = pR - pL
    Ss += aL * uL
    Ss -= aR * uR
    Ss /= aL - aR                    # contact speed S*
    left = Ss >= 0.0
    # upwind side of the contact: one evaluation of F_K + s (U*_K - U_K)
    r = np.where(left, rL, rR)
    un = np.where(left, uL, uR)
    ut = np.where(left, WL[t], WR[t])
    p = np.where(left, pL, pR)
    aK = np.where(left, aL, aR)
    SK = np.where(left, SL, SR)
    s = np.where(left, np.minimum(SL, 0.0, out=SL), np.maximum(SR, 0.0, out=SR))
    del aL, aR, SL, SR, left
    F = np.empty_like(WL) if out is None else out
    m = r * un
    fac = np.subtract(SK, Ss, out=SK)
    np.divide(aK, fac, out=fac)      # rho_K (S_K - u_K)/(S_K - S*) = star density
    # mass: rho u + s (rho* - rho)
    f0 = F[0]
    np.subtract(fac, r, out=f0)
    f0 *= s
    f0 += m
    # normal momentum: rho u^2 + p + s (rho* S* - rho u)
    fn = F[n]
    np.multiply(fac, Ss, out=fn)
    fn -= m
    fn *= s
    fn += p
    fn += m * un
    # tangential momentum: v times the mass flux
    np.multiply(ut, f0, out=F[t])
    # energy: E = p/(gamma-1) + rho |u|^2/2; E* = fac (E/rho + (S* - u)(S* + p/aK))
    E = un * un
    E += ut * ut
    E *= 0.5 * r
    E += p / (ga - 1.0)
    q = np.divide(p, aK, out=aK)
    q += Ss
    Ss -= un
    q *= Ss                          # (S* - u)(S* + p/aK)
    q += E / r
    q *= fac                         # E*
    q -= E
    q *= s
    E += p
    E *= un
    np.add(E, q, out=F[3])
    return F
