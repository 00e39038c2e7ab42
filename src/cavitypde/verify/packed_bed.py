"""``packed-bed``: steady gas flow forced through a bed of fixed particles against Ergun's equation.

A channel x in [0, 1] m of N cells (default 100; the y axis is inactive), a bed 0.25 <= x <= 0.75 m of
fixed particles (alpha_g = 0.4, d_p = 1 mm, mu_g = 1.81e-5 Pa s, u_p = 0), drag from the blended
Ergun/Di Felice law of :mod:`cavitypde.pic.drag` (point-implicit), air with gamma 1.4, R_g 287.
The left side is open to a reservoir at 1.02e5 Pa, the right one to 1.0e5 Pa (both at 295.27 K);
the gas starts at rest at T0 with P linear through the bed and runs to t = 0.03 s (~20 diffusion e-folding times of the bed,
D = K P/(mu alpha) = 16 m^2/s).

Reference: Ergun with gas compressibility.  With the superficial mass flux G = alpha rho u uniform at
steady state, -dP/dx = (A G + B G^2)/rho, A = 150 mu (1-alpha)^2/(alpha^3 d^2),
B = 1.75 (1-alpha)/(alpha^3 d), and rho = P/(R_g T) (T uniform: no heat exchange with the fixed
particles, total enthalpy conserved, and Mach 2e-3), so

    P_a^2 - P_b^2 = 2 R_g T (A G + B G^2) (x_b - x_a).

It is evaluated between the bed cells two cells inside each edge, with G and T measured there.

Check: |dP_num - dP_Ergun|/dP_Ergun < 2 % and the flow steady (spread of G along the bed < 0.1 %).
With the blended law the Di Felice part (weight phi = 3.0e-3 at alpha 0.4, beta_DF/beta_E = 2.27
here) raises the drop by 0.38 %; the run is repeated with the pure Ergun law
(``error_pure_ergun_law``), which isolates the discretisation error (measured 2.7e-6 at 100 cells).
"""

from __future__ import annotations

import numpy as np

from cavitypde.errors import CavityInputError
from cavitypde.pic.drag import blend_weight, blended_beta, ergun_beta, gas_drag_callback
from cavitypde.pic.gas import solve
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import record

TOL = 0.02
ALPHA = 0.4
D_P = 1.0e-3
MU = 1.81e-5
P_IN, P_OUT = 1.02e5, 1.0e5
T0 = 1.0e5 / (1.18 * 287.0)
T_END = 0.03


def ergun_drop(p_a, G, T, length, R_g=287.0, alpha=ALPHA, d_p=D_P, mu=MU):
    """Pressure drop [Pa] over ``length`` [m] from Ergun with an isothermal ideal gas."""
    A = 150.0 * mu * (1 - alpha) ** 2 / (alpha**3 * d_p**2)
    B = 1.75 * (1 - alpha) / (alpha**3 * d_p)
    return p_a - np.sqrt(p_a**2 - 2.0 * R_g * T * (A * G + B * G * G) * length)


def bed_run(n, law=blended_beta, cfl=0.5):
    """The packed bed on n cells with drag law ``law``; returns (error, details, profile, result)."""
    R_g = 287.0
    pr = GasParams(nx=n, ny=1, lx=1.0, ly=1.0 / n, bc=("open", "open", "symmetry", "symmetry"),
                   p_far=(P_IN, P_OUT, P_OUT, P_OUT),
                   rho_far=(P_IN / (R_g * T0), P_OUT / (R_g * T0), 1.18, 1.18), R_g=R_g, cfl=cfl)
    x = pr.x_centres()
    bed = (x > 0.25) & (x < 0.75)
    alpha = np.where(bed, ALPHA, 1.0)[:, None]
    W = np.zeros((4, n, 1))
    W[3, :, 0] = np.interp(x, [0.25, 0.75], [P_IN, P_OUT])      # at rest, a linear guess of P
    W[0] = W[3] / (R_g * T0)                                      # at T0: no entropy to flush
    beta = gas_drag_callback(D_P, MU, law=law, where=bed[:, None])
    res = solve(pr, W, T_END, alpha_g=alpha, beta=beta, u_p=np.zeros((2, n, 1)))
    rho, u, p = (res.W[-1][k][:, 0] for k in (0, 1, 3))
    G_all = (alpha[:, 0] * rho * u)
    ib = np.flatnonzero(bed)
    ia, ie = ib[0] + 2, ib[-1] - 2
    Gb = G_all[ia:ie + 1]
    G = float(Gb.mean())
    spread = float((Gb.max() - Gb.min()) / abs(G))
    T = float(np.mean(p[ia:ie + 1] / (rho[ia:ie + 1] * R_g)))
    length = x[ie] - x[ia]
    dp_num = float(p[ia] - p[ie])
    dp_ref = float(ergun_drop(p[ia], G, T, length, R_g=R_g))
    err = abs(dp_num - dp_ref) / dp_ref
    # the Ergun profile through the bed for the figure
    p_ref = np.full(n, np.nan)
    xs = x[ia:ie + 1]
    p_ref[ia:ie + 1] = p[ia] - ergun_drop(p[ia], G, T, xs - x[ia], R_g=R_g)
    prof = {"x_m": x, "alpha_g": alpha[:, 0], "p": p, "p_ergun": p_ref, "rho": rho, "u": u,
            "mass_flux": G_all}
    details = dict(dp_num_Pa=dp_num, dp_ergun_Pa=dp_ref, mass_flux=G, mass_flux_spread=spread, T_K=T,
                   superficial_velocity=G / float(np.mean(rho[ia:ie + 1])), n_steps=res.n_steps,
                   floor_hits=res.n_floor_rho + res.n_floor_p)
    return err, details, prof, res


def run(cells=None, cfl=None):
    """Packed bed; see the module docstring."""
    n = 100 if cells is None else int(cells)
    if n < 20:
        raise CavityInputError(f"--cells = {n} is out of range: accepted >= 20 for packed-bed")
    err, det, prof, res = bed_run(n, cfl=0.5 if cfl is None else cfl)
    err_e, det_e, _, _ = bed_run(n, law=ergun_beta, cfl=0.5 if cfl is None else cfl)
    plot = [("x_m", [("p", "o", "P"), ("p_ergun", "-", "Ergun (compressible)")], "pressure [Pa]"),
            ("x_m", [("mass_flux", "o-", "alpha rho u")], "mass flux [kg m^-2 s^-1]")]
    return record("packed-bed", err, TOL, "relative error of the bed pressure drop vs Ergun", prof, plot,
                  passed=err < TOL and det["mass_flux_spread"] < 1e-3 and det["floor_hits"] == 0,
                  di_felice_weight=float(blend_weight(ALPHA)), error_pure_ergun_law=err_e,
                  mass_flux_spread_pure_ergun_law=det_e["mass_flux_spread"],
                  params=res.params.to_dict(), **det)
