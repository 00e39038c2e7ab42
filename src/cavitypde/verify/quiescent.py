"""``quiescent-bed``: a gas at rest at uniform pressure across a sharp-edged disk of alpha_g = 0.4.

Air at P0 = 1e5 Pa, rho_g0 = 1.18 kg/m^3, u = 0 in a square of side 0.128 m (N x N cells, default
32: the paper's 4 mm cells), a disk of radius 0.032 m (the paper's R_m0 of S1) with alpha_g = 0.4 in
pure gas (alpha_g = 1), jump from cell to cell.  Mixed boundaries (open, wall, symmetry, open) so that
every boundary kind is exercised.  1,000 steps at CFL 0.5.

Check: max |u| < 1e-10 m/s after 1,000 steps (the discretisation is exactly well balanced, see
:mod:`cavitypde.pic.gas`, so round-off is the only source of motion).
"""

from __future__ import annotations

import numpy as np

from cavitypde.constants import PAPER, R_G
from cavitypde.errors import CavityInputError
from cavitypde.pic.gas import GasStepper, conserved, solve_steps
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import gas_field, record

N_STEPS = 1000
TOL = 1e-10


def run(cells=None, cfl=None, n_steps=N_STEPS):
    """Quiescent bed; see the module docstring."""
    n = 32 if cells is None else int(cells)
    if n < 4:
        raise CavityInputError(f"--cells = {n} is out of range: accepted >= 4 for quiescent-bed")
    L = 0.128
    pr = GasParams(nx=n, ny=n, lx=L, ly=L, bc=("open", "wall", "symmetry", "open"),
                   cfl=0.5 if cfl is None else cfl)
    X, Y = np.meshgrid(pr.x_centres(), pr.y_centres(), indexing="ij")
    r = np.hypot(X - L / 2, Y - L / 2)
    alpha = np.where(r < 0.032, 0.4, 1.0)
    W = np.zeros((4, n, n))
    W[0], W[3] = PAPER.rho_g0, PAPER.P0
    dt = GasStepper(pr, alpha_g=alpha).max_dt(conserved(W, alpha, pr.gamma))
    U, st = solve_steps(pr, W, n_steps, dt, alpha_g=alpha)
    Wf = st.primitive(U)
    speed = np.hypot(Wf[1], Wf[2])
    umax = float(speed.max())
    dp = float(np.abs(Wf[3] - 1e5).max())
    j = n // 2
    prof = {"x_m": pr.x_centres(), "alpha_g": alpha[:, j], "u": Wf[1, :, j], "v": Wf[2, :, j],
            "p": Wf[3, :, j], "rho": Wf[0, :, j]}
    plot = [("x_m", [("alpha_g", "-", "alpha_g")], "alpha_g"),
            ("x_m", [("u", "o", "u"), ("v", "x", "v")], "velocity [m/s]"),
            ("x_m", [("p", "o", "P")], "pressure [Pa]")]
    return record("quiescent-bed", umax, TOL, f"max |u| [m/s] after {n_steps} steps", prof, plot,
                  passed=umax < TOL and st.n_floor_p + st.n_floor_rho == 0, n_steps=n_steps, dt_s=dt,
                  max_dp_Pa=dp, floor_hits=st.n_floor_p + st.n_floor_rho,
                  params=pr.to_dict(), field=gas_field(pr, Wf, alpha))
