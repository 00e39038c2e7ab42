"""``packed-bed``: steady gas flow forced through a bed of fixed particles against Ergun's equation.

A channel x in [0, 1] m of N cells (default 100; the y axis is inactive), a bed 0.25 <= x <= 0.75 m of
fixed particles (alpha_g = 0.4, d_p = 1 mm, mu_g = 1.81e-5 Pa s, u_p = 0), drag from the blended
Ergun/Di Felice law of :mod:`cavitypde.pic.drag` (point-implicit), air with gamma 1.4, R_g 287.
The left side is open to a far field at 1.02e5 Pa, the right one to 1.0e5 Pa (both at 295.27 K); the
gas starts near the steady state (:func:`initial_guess`) and runs to t = 0.03 s (~20 diffusion
e-folding times of the bed, D = K P/(mu alpha) = 16 m^2/s).  The open ends are not ideal reservoirs:
in steady through-flow they act as an impedance, P_b = p_far - rho c u_n (see
:mod:`cavitypde.pic.boundary`), so the inlet sits 80 Pa below 1.02e5 Pa (870 Pa below 1.5e5 Pa in the
high case).  The check uses the pressures measured at the bed, so this does not enter it.

Reference: Ergun with gas compressibility.  With the superficial mass flux G = alpha rho u uniform at
steady state, -dP/dx = (A G + B G^2)/rho, A = 150 mu (1-alpha)^2/(alpha^3 d^2),
B = 1.75 (1-alpha)/(alpha^3 d), and rho = P/(R_g T) (T uniform: no heat exchange with the fixed
particles, total enthalpy conserved, and Mach 2e-3), so

    P_a^2 - P_b^2 = 2 R_g T (A G + B G^2) (x_b - x_a).

It is evaluated between the bed cells two cells inside each edge, with G and T measured there.

Checks (all in ``passed``):

* |dP_num - dP_Ergun|/dP_Ergun < 2 % and the flow steady (spread of G along the bed < 0.1 %).  With the
  blended law the Di Felice part (weight phi = 3.0e-3 at alpha 0.4, beta_DF/beta_E = 2.27 here)
  raises the drop by 0.38 %.
* High case: inlet far field 1.5e5 Pa (dP over the bed 4.4e4 Pa, G = 2.54 kg m^-2 s^-1), where
  Ergun at the constant inlet density is 18 % off (``high.error_incompressible``): the compressible
  reference must still hold within 2 %, quasi-steady (spread of G < 2 %: the entropy of the initial gas
  is still being flushed at t = 0.03 s; the uniform-G reference then errs by ~ the spread at most).
* Pure Ergun law (``error_pure_ergun_law_local``): against the local form of the same balance,
  d(P^2)/dx = -2 R_g T(x) (A G(x) + B G(x)^2) integrated over the cells with the measured G and T of
  each, plus the momentum-flux change (G/alpha)(u_b - u_a) and the unsteady term, which the uniform
  formula leaves out.  What remains is the discretisation error of a second-order scheme on a profile
  whose scale is the bed length L = x_b - x_a, bounded by (h/L)^2 = 4.7e-4 at 100 cells (measured
  6.9e-7; the uniform formula gives 2.7e-6: the terms it leaves out are worth ~2e-6 here).
"""

from __future__ import annotations

import numpy as np

from cavitypde.constants import PAPER, R_G
from cavitypde.errors import CavityInputError
from cavitypde.pic.drag import blend_weight, blended_beta, ergun_beta, gas_drag_callback
from cavitypde.pic.gas import solve
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import budget, record

TOL = 0.02
ALPHA = 0.4
D_P = 1.0e-3
MU = PAPER.mu_g
P_IN, P_OUT = 1.02e5, 1.0e5
P_IN_HIGH = 1.5e5
SPREAD_MAX, SPREAD_MAX_HIGH = 1e-3, 2e-2
T0 = PAPER.P0 / (PAPER.rho_g0 * R_G)
T_END = 0.03


def ergun_drop(p_a, G, T, length, R_g=R_G, alpha=ALPHA, d_p=D_P, mu=MU):
    """Pressure drop [Pa] over ``length`` [m] from Ergun with an isothermal ideal gas."""
    A = 150.0 * mu * (1 - alpha) ** 2 / (alpha**3 * d_p**2)
    B = 1.75 * (1 - alpha) / (alpha**3 * d_p)
    return p_a - np.sqrt(p_a**2 - 2.0 * R_g * T * (A * G + B * G * G) * length)


def ergun_drop_incompressible(rho, G, length, alpha=ALPHA, d_p=D_P, mu=MU):
    """Pressure drop [Pa] over ``length`` [m] from Ergun at the constant density ``rho``."""
    A = 150.0 * mu * (1 - alpha) ** 2 / (alpha**3 * d_p**2)
    B = 1.75 * (1 - alpha) / (alpha**3 * d_p)
    return (A * G + B * G * G) * length / rho


def initial_guess(x, p_in, R_g=R_G, gamma=PAPER.gamma):
    """A start near the steady state, (4, n, 1): the flow of the compressible Ergun law between the
    two far-field pressures (mass flux G0 from P_in^2 - P_out^2 = 2 R_g T (A G0 + B G0^2) L_bed, the
    open ends' losses ignored), the isothermal P profile through the bed, and the temperature the gas
    enters with: isentropic from the far field to P_in - rho c u (the open inlet's impedance, see
    :mod:`cavitypde.pic.boundary`).  Only the time to reach the steady state depends on it."""
    A = 150.0 * MU * (1 - ALPHA) ** 2 / (ALPHA**3 * D_P**2)
    B = 1.75 * (1 - ALPHA) / (ALPHA**3 * D_P)
    c2 = (p_in**2 - P_OUT**2) / (2.0 * R_g * T0 * 0.5)
    G0 = (-A + np.sqrt(A * A + 4.0 * B * c2)) / (2.0 * B)
    rho_in = p_in / (R_g * T0)
    p_b = p_in - np.sqrt(gamma * p_in * rho_in) * G0 / rho_in
    T_in = T0 * (p_b / p_in) ** ((gamma - 1.0) / gamma)
    s = np.clip((x - 0.25) / 0.5, 0.0, 1.0)
    W = np.zeros((4, x.size, 1))
    W[3, :, 0] = np.sqrt(p_in**2 - (p_in**2 - P_OUT**2) * s)
    W[0, :, 0] = W[3, :, 0] / (R_g * T_in)
    alpha = np.where((x > 0.25) & (x < 0.75), ALPHA, 1.0)
    W[1, :, 0] = G0 / (alpha * W[0, :, 0])
    return W


def bed_run(n, law=blended_beta, cfl=0.5, p_in=P_IN, t_end=T_END):
    """The packed bed on n cells with drag law ``law`` and inlet far-field pressure ``p_in`` [Pa];
    returns (error, details, profile, result)."""
    R_g = R_G
    pr = GasParams(nx=n, ny=1, lx=1.0, ly=1.0 / n, bc=("open", "open", "symmetry", "symmetry"),
                   p_far=(p_in, P_OUT, P_OUT, P_OUT),
                   rho_far=(p_in / (R_g * T0), P_OUT / (R_g * T0), PAPER.rho_g0, PAPER.rho_g0), R_g=R_g, cfl=cfl)
    x = pr.x_centres()
    bed = (x > 0.25) & (x < 0.75)
    alpha = np.where(bed, ALPHA, 1.0)[:, None]
    W = initial_guess(x, p_in, R_g)
    beta = gas_drag_callback(D_P, MU, law=law, where=bed[:, None])
    res = solve(budget(pr, W, t_end, alpha_g=alpha), W, t_end, alpha_g=alpha, beta=beta,
                u_p=np.zeros((2, n, 1)), t_eval=[0.9 * t_end])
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
    dp_inc = float(ergun_drop_incompressible(p[ia] / (R_g * T), G, length))
    # local form: d(P^2)/dx = -2 R_g T(x) (A G(x) + B G(x)^2), integrated with the trapezoid rule over
    # the cells ia..ie with the measured G and T of each cell (valid while the flow is quasi-steady)
    Tc = p[ia:ie + 1] / (rho[ia:ie + 1] * R_g)
    A = 150.0 * MU * (1 - ALPHA) ** 2 / (ALPHA**3 * D_P**2)
    Bc = 1.75 * (1 - ALPHA) / (ALPHA**3 * D_P)
    rate = 2.0 * R_g * Tc * (A * Gb + Bc * Gb * Gb)
    dp2 = float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(x[ia:ie + 1])))
    dp_loc = float(p[ia] - np.sqrt(p[ia] ** 2 - dp2))
    # plus the momentum-flux change the Ergun balance leaves out: alpha dP/dx = -beta u - d(G u)/dx
    dp_loc += float(G / ALPHA * (u[ie] - u[ia]))
    # and the unsteady term: int d(alpha rho u)/dt dx / alpha, from the last tenth of the run
    G_prev = alpha[:, 0] * res.W[-2][0][:, 0] * res.W[-2][1][:, 0]
    dGdt = (G_all - G_prev)[ia:ie + 1] / (res.t[-1] - res.t[-2])
    dp_loc += float(np.sum(0.5 * (dGdt[1:] + dGdt[:-1]) * np.diff(x[ia:ie + 1])) / ALPHA)
    err_loc = abs(dp_num - dp_loc) / dp_loc
    # the Ergun profile through the bed for the figure
    p_ref = np.full(n, np.nan)
    xs = x[ia:ie + 1]
    p_ref[ia:ie + 1] = p[ia] - ergun_drop(p[ia], G, T, xs - x[ia], R_g=R_g)
    prof = {"x_m": x, "alpha_g": alpha[:, 0], "p": p, "p_ergun": p_ref, "rho": rho, "u": u,
            "mass_flux": G_all}
    details = dict(dp_num_Pa=dp_num, dp_ergun_Pa=dp_ref, dp_ergun_incompressible_Pa=dp_inc,
                   error_incompressible=abs(dp_num - dp_inc) / dp_inc, status=res.status,
                   dp_ergun_local_Pa=dp_loc, error_local=err_loc, inlet_loss_Pa=float(p_in - p[0]),
                   mass_flux=G, mass_flux_spread=spread, T_K=T,
                   superficial_velocity=G / float(np.mean(rho[ia:ie + 1])), n_steps=res.n_steps,
                   floor_hits=res.n_floor_rho + res.n_floor_p)
    return err, details, prof, res


def run(cells=None, cfl=None):
    """Packed bed; see the module docstring."""
    n = 100 if cells is None else int(cells)
    if n < 20:
        raise CavityInputError(f"--cells = {n} is out of range: accepted >= 20 for packed-bed")
    cfl = 0.5 if cfl is None else cfl
    err, det, prof, res = bed_run(n, cfl=cfl)
    err_e, det_e, _, _ = bed_run(n, law=ergun_beta, cfl=cfl)
    err_h, det_h, _, _ = bed_run(n, cfl=cfl, p_in=P_IN_HIGH)
    # discretisation bound of the pure-Ergun run against the local reference (see the docstring)
    length = 0.5 - 4.0 / n                      # x_e - x_a: the bed less two cells at each edge
    tol_local = (1.0 / n / length) ** 2
    plot = [("x_m", [("p", "o", "P"), ("p_ergun", "-", "Ergun (compressible)")], "pressure [Pa]"),
            ("x_m", [("mass_flux", "o-", "alpha rho u")], "mass flux [kg m^-2 s^-1]")]
    status = max(abs(det["status"]), abs(det_e["status"]), abs(det_h["status"]))
    floors = det["floor_hits"] + det_e["floor_hits"] + det_h["floor_hits"]
    ok = (err < TOL and det["mass_flux_spread"] < SPREAD_MAX and err_h < TOL
          and det_h["mass_flux_spread"] < SPREAD_MAX_HIGH and det_e["error_local"] <= tol_local
          and floors == 0 and status == 0)
    det = dict(det, floor_hits=floors, status=status)
    return record("packed-bed", err, TOL, "relative error of the bed pressure drop vs Ergun", prof, plot,
                  passed=ok, di_felice_weight=float(blend_weight(ALPHA)), error_pure_ergun_law=err_e,
                  error_pure_ergun_law_local=det_e["error_local"],
                  tolerance_pure_ergun_law_local=tol_local,
                  mass_flux_spread_pure_ergun_law=det_e["mass_flux_spread"],
                  high={"p_in_Pa": P_IN_HIGH, "error": err_h, "error_incompressible":
                        det_h["error_incompressible"], "mass_flux_spread": det_h["mass_flux_spread"],
                        "dp_num_Pa": det_h["dp_num_Pa"], "dp_ergun_Pa": det_h["dp_ergun_Pa"],
                        "dp_ergun_incompressible_Pa": det_h["dp_ergun_incompressible_Pa"],
                        "mass_flux": det_h["mass_flux"], "inlet_loss_Pa": det_h["inlet_loss_Pa"]},
                  params=res.params.to_dict(), **det)
