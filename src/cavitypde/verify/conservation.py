"""``conservation``: a closed box with a random initial state conserves mass and energy to round-off.

Walls on all four sides, N x N cells (default 32) of a unit box, seeded random (numpy default_rng(4))
rho in [0.5, 1.5], u, v in [-0.5, 0.5], p in [0.5, 1.5] and alpha_g in [0.4, 1] per cell (dimensionless
units, gamma 1.4), integrated to t = 0.5.  The nozzling term of (2.3) vanishes with u_p = 0, so the
totals sum(alpha rho) dx dy and sum(alpha rho E) dx dy are invariants of the discrete scheme: the fluxes
telescope and the wall faces carry exactly zero mass and energy flux.

Check: max over the stored times of |M - M0|/M0 and |E - E0|/E0 below 1e-12 (round-off of ~1e4 cell
updates per step over ~100 steps is ~1e-14), and no floor hit.
"""

from __future__ import annotations

import numpy as np

from cavitypde.errors import CavityInputError
from cavitypde.pic.gas import GasStepper, conserved, solve
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import budget, gas_field, record

TOL = 1e-12
SEED = 4


def random_state(n, seed=SEED):
    """Seeded random primitive state (4, n, n) and alpha_g (n, n)."""
    rng = np.random.default_rng(seed)
    W = np.stack([rng.uniform(0.5, 1.5, (n, n)), rng.uniform(-0.5, 0.5, (n, n)),
                  rng.uniform(-0.5, 0.5, (n, n)), rng.uniform(0.5, 1.5, (n, n))])
    alpha = rng.uniform(0.4, 1.0, (n, n))
    return W, alpha


def run(cells=None, cfl=None):
    """Random closed box; see the module docstring."""
    n = 32 if cells is None else int(cells)
    if n < 4:
        raise CavityInputError(f"--cells = {n} is out of range: accepted >= 4 for conservation")
    pr = GasParams(nx=n, ny=n, lx=1.0, ly=1.0, bc="wall", p_far=1.0, rho_far=1.0,
                   cfl=0.5 if cfl is None else cfl)
    W, alpha = random_state(n)
    st = GasStepper(pr, alpha_g=alpha)
    m0, e0 = st.totals(conserved(W, alpha, pr.gamma))
    times = np.linspace(0.0, 0.5, 11)
    res = solve(budget(pr, W, 0.5, alpha_g=alpha), W, 0.5, alpha_g=alpha, t_eval=times)
    em = np.abs(res.mass - m0) / m0
    ee = np.abs(res.energy - e0) / e0
    err = float(max(em.max(), ee.max()))
    prof = {"t": res.t, "mass": res.mass, "energy": res.energy, "rel_err_mass": em, "rel_err_energy": ee}
    plot = [("t", [("rel_err_mass", "o-", "mass"), ("rel_err_energy", "s-", "energy")], "relative error")]
    floors = res.n_floor_rho + res.n_floor_p
    return record("conservation", err, TOL, "max relative error of total mass and energy", prof, plot,
                  passed=err < TOL and floors == 0 and res.status == 0, n_steps=res.n_steps,
                  status=res.status, mass_rel_err=float(em.max()),
                  energy_rel_err=float(ee.max()), floor_hits=floors, seed=SEED,
                  params=res.params.to_dict(), field=gas_field(pr, res.W[-1], alpha))
