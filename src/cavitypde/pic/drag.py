r"""Gas-particle drag coefficients: Ergun (dense) blended with Di Felice (dilute).

The drag force on the gas per unit volume is f_d = -beta (u_g - u_p), beta in kg m^-3 s^-1, so that
in a fixed bed alpha_g grad P = -beta u_g (momentum eq. 2.2 at steady state with the nozzling term).

Ergun (1952) in Gidaspow's form (Gidaspow 1994, eq. 5.66), alpha = alpha_g, s = |u_g - u_p|:

    beta_E = 150 (1 - alpha)^2 mu_g / (alpha d_p^2) + 1.75 (1 - alpha) rho_g s / d_p,

which reproduces the Ergun pressure drop -dP/dx = 150 mu (1-alpha)^2/(alpha^3 d^2) U
+ 1.75 (1-alpha) rho U^2/(alpha^3 d) with the superficial velocity U = alpha u_g.

Di Felice (1994), in the Wen-Yu form with Di Felice's voidage exponent chi:

    Re = alpha rho_g s d_p / mu_g,   C_D = (0.63 + 4.8/sqrt(Re))^2,
    chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2),
    beta_DF = (3/4) C_D rho_g alpha (1 - alpha) s alpha^(-chi) / d_p.

Blend (Huilin & Gidaspow 2003), smooth around alpha = 0.8:

    phi = 1/2 + arctan(262.5 (alpha - 0.8))/pi,    beta = phi beta_DF + (1 - phi) beta_E.

At alpha = 0.4 (the packed medium of the paper), phi = 3.0e-3.  The paper (section 2.1) states only
"the Di Felice model combined with Ergun's equation"; the blend is this project's choice.
"""

from __future__ import annotations

import numpy as np

from cavitypde.constants import ERGUN_A, ERGUN_B


def ergun_beta(alpha_g, rho_g, slip, d_p, mu_g):
    """Ergun drag coefficient beta_E [kg m^-3 s^-1] (arrays broadcast; ``slip`` = |u_g - u_p| [m/s])."""
    a = np.asarray(alpha_g, dtype=float)
    return ERGUN_A * (1.0 - a) ** 2 * mu_g / (a * d_p**2) + ERGUN_B * (1.0 - a) * rho_g * np.abs(slip) / d_p


def di_felice_beta(alpha_g, rho_g, slip, d_p, mu_g):
    """Di Felice drag coefficient beta_DF [kg m^-3 s^-1] (0 where the slip is 0)."""
    a = np.asarray(alpha_g, dtype=float)
    s = np.abs(np.asarray(slip, dtype=float))
    re = np.maximum(a * rho_g * s * d_p / mu_g, 1e-12)
    cd = (0.63 + 4.8 / np.sqrt(re)) ** 2
    chi = 3.7 - 0.65 * np.exp(-0.5 * (1.5 - np.log10(re)) ** 2)
    return 0.75 * cd * rho_g * a * (1.0 - a) * s * a ** (-chi) / d_p


def blend_weight(alpha_g):
    """Huilin-Gidaspow weight phi of the dilute (Di Felice) law, 0.5 at alpha_g = 0.8."""
    return 0.5 + np.arctan(262.5 * (np.asarray(alpha_g, dtype=float) - 0.8)) / np.pi


def blended_beta(alpha_g, rho_g, slip, d_p, mu_g):
    """Drag coefficient of CMP-PIC: Ergun blended with Di Felice, see the module docstring."""
    phi = blend_weight(alpha_g)
    return phi * di_felice_beta(alpha_g, rho_g, slip, d_p, mu_g) + (1.0 - phi) * ergun_beta(
        alpha_g, rho_g, slip, d_p, mu_g)


def gas_drag_callback(d_p, mu_g, law=blended_beta, where=None):
    """A ``beta(W, alpha_g, u_p)`` callable for :class:`cavitypde.pic.gas.GasStepper`.

    ``where`` (bool array (nx, ny)) restricts the drag to the cells holding particles.
    """

    def beta(W, alpha, up):
        slip = np.hypot(W[1] - up[0], W[2] - up[1])
        b = law(alpha, W[0], slip, d_p, mu_g)
        return b if where is None else np.where(where, b, 0.0)

    return beta
