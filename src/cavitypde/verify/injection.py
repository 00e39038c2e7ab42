"""``injection``: a closed box with gas injected at Q_E gains exactly Q_E t of energy and Q_E t/h_I of mass.

Air at P0 = 1e5 Pa, rho_g0 = 1.18 kg/m^3 at rest in a walled square of side N x 4 mm (default N = 32),
alpha_g = 0.4 inside a disk of radius 0.032 m around the injection cell (the paper's bed of S1, to
exercise the nozzling term), Q_E = 5.6e4 J m^-1 s^-1 (case S1) into the centre cell as gas at
T0 = P0/(rho_g0 R_g) = 295.27 K, h_I = gamma/(gamma-1) R_g T0 = 2.966e5 J/kg (eq. in section 2.2), to
t = 1 ms with injection ending at t_inj = 0.63 ms (the step is cut to hit t_inj; 0.63 ms is not one
of the output times 0, 0.1, ..., 1 ms, so a step that crosses t_inj uncut would inject too much or too
little and fail the check).

Check: E(t) = E0 + Q_E min(t, t_inj) and M(t) = M0 + Q_E min(t, t_inj)/h_I with relative error below
1e-12 at every stored time.  The reference uses the enthalpy computed here from its definition,
h_I = gamma/(gamma-1) R_g T0 with T0 = P0/(rho_g0 R_g), not the solver's ``params.h_I``.
"""

from __future__ import annotations

import numpy as np

from cavitypde.constants import PAPER, R_G
from cavitypde.errors import CavityInputError
from cavitypde.pic.gas import GasStepper, conserved, solve
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import budget, gas_field, record

TOL = 1e-12
Q_E = 5.6e4
T_END = 1.0e-3
T_INJ = 0.63e-3


def run(cells=None, cfl=None):
    """Closed box with injection; see the module docstring."""
    n = 32 if cells is None else int(cells)
    if n < 3:
        raise CavityInputError(f"--cells = {n} is out of range: accepted >= 3 for injection")
    L = 4.0e-3 * n
    pr = GasParams(nx=n, ny=n, lx=L, ly=L, bc="wall", Q_E=Q_E, t_inj=T_INJ,
                   cfl=0.5 if cfl is None else cfl)
    X, Y = np.meshgrid(pr.x_centres(), pr.y_centres(), indexing="ij")
    alpha = np.where(np.hypot(X - pr.x_I, Y - pr.y_I) < 0.032, 0.4, 1.0)
    W = np.zeros((4, n, n))
    W[0], W[3] = PAPER.rho_g0, PAPER.P0
    st = GasStepper(pr, alpha_g=alpha)
    m0, e0 = st.totals(conserved(W, alpha, pr.gamma))
    times = np.linspace(0.0, T_END, 11)
    res = solve(budget(pr, W, T_END, alpha_g=alpha), W, T_END, alpha_g=alpha, t_eval=times)
    tin = np.minimum(res.t, T_INJ)
    e_ex = e0 + Q_E * tin
    T0 = PAPER.P0 / (PAPER.rho_g0 * R_G)
    h_I = PAPER.gamma / (PAPER.gamma - 1.0) * R_G * T0                 # J/kg, section 2.2
    m_ex = m0 + Q_E * tin / h_I
    em = np.abs(res.mass - m_ex) / m_ex
    ee = np.abs(res.energy - e_ex) / e_ex
    err = float(max(em.max(), ee.max()))
    prof = {"t_s": res.t, "mass": res.mass, "mass_exact": m_ex, "energy": res.energy,
            "energy_exact": e_ex, "rel_err_mass": em, "rel_err_energy": ee}
    plot = [("t_s", [("energy", "o", "E"), ("energy_exact", "-", "E0 + Q_E t")], "energy [J/m]"),
            ("t_s", [("mass", "o", "M"), ("mass_exact", "-", "M0 + Q_E t/h_I")], "mass [kg/m]"),
            ("t_s", [("rel_err_mass", "o-", "mass"), ("rel_err_energy", "s-", "energy")],
             "relative error")]
    floors = res.n_floor_rho + res.n_floor_p
    return record("injection", err, TOL, "max relative error of total mass and energy vs exact", prof,
                  plot, passed=err < TOL and floors == 0 and res.status == 0, n_steps=res.n_steps,
                  status=res.status, h_I=h_I,
                  mass_rel_err=float(em.max()), energy_rel_err=float(ee.max()), floor_hits=floors,
                  p_max_Pa=float(res.p[-1].max()), params=res.params.to_dict(),
                  field=gas_field(pr, res.W[-1], alpha))
