"""Verification problems of the particle phase: DEM collisions, drag, exact momentum exchange.

``dem-collision``
    Two equal parcels collide head-on at 1 m/s (linear spring-dashpot, k_n = 1e4 N/m, r = 1 mm);
    for e in {0.1, 0.5, 0.9} and 8 phases of the contact against the sub-steps, the recovered
    restitution is within 1 % of e and the contact duration within 2 % of pi/sqrt(k/m* - (eta/2m*)^2);
    an elastic collision (e = 1) keeps the kinetic energy to 1e-6 at t_c/100.  ``--cells`` is the
    number of DEM sub-steps per contact (default 50; the restitution error is second order,
    measured 5 % at 20 for e = 0.1).  Error = the largest relative restitution error.
``drag-settling``
    One parcel of 20 um grains (one-way coupling) settles in air at rest under g = 9.81 m/s^2; after
    16 relaxation times its speed equals the terminal velocity of the drag law (Ergun/Di Felice
    blend of :mod:`cavitypde.pic.drag`, the cell law shared by volume) to 1e-6 (the exchange is exact
    for a steady slip, whatever the step).  ``--cells``: cells per side of the gas grid (default 4).
``coupled-momentum``
    Gas with random velocities (+-5 m/s) and pressures (+-2 %) and 60 colliding parcels in a closed
    periodic box: drag, pressure-gradient force and contacts exchange momentum pairwise, so total
    momentum (gas + parcels) is conserved to 1e-13 of the sum of |momentum|; the parcel mass exactly.
    ``--cells``: cells per side (default 8).
"""

from __future__ import annotations

import math

import numpy as np

from cavitypde.pic.dem import DEM, DEMParams, contact_time, damping_from_restitution
from cavitypde.pic.parcels import Parcels
from cavitypde.verify.common import record

R, KN = 1e-3, 1e4


def head_on_collision(e, spc, shift):
    """Two equal parcels meeting head-on at 1 m/s relative speed with restitution ``e``, ``spc`` DEM
    sub-steps per contact and first touching ``shift`` of a sub-step late (the contact's phase against
    the sub-steps); returns (numerical restitution [-], contact duration / t_c [-], KE after / before [-])."""
    p = Parcels.from_radii([[0.0, 0.0], [2 * R, 0.0]], R, 1.0, v=[[0.5, 0.0], [-0.5, 0.0]])
    d = DEM(DEMParams(kn=KN, restitution=e, mu=0.0, steps_per_contact=spc), p)
    h = d.dt_max()
    p.x[1, 0] += (shift + 1e-3) * h
    ke0 = p.kinetic_energy()
    t, ov_prev, t_in, t_out = 0.0, -(shift + 1e-3) * h, None, None
    for _ in range(4 * spc):
        d.substep(h)
        ov = 2 * R - (p.x[1, 0] - p.x[0, 0])
        if ov_prev <= 0 < ov:
            t_in = t + h * ov_prev / (ov_prev - ov)
        if ov_prev > 0 >= ov:
            t_out = t + h * ov_prev / (ov_prev - ov)
        t += h
        ov_prev = ov
    m = 0.5 * p.M[0]
    tc = float(contact_time(KN, m, damping_from_restitution(KN, m, e)))
    return float(p.v[1, 0] - p.v[0, 0]), (t_out - t_in) / tc, p.kinetic_energy() / ke0


def run_collision(cells=None, cfl=None):
    """Head-on collisions; see the module docstring."""
    spc = 50 if cells is None else int(cells)
    shifts = np.linspace(0.0, 1.0, 9)[:-1]
    prof = {"phase": shifts}
    worst_e, worst_t = 0.0, 0.0
    for e in (0.1, 0.5, 0.9):
        es, ts = [], []
        for s in shifts:
            en, dur, _ = head_on_collision(e, spc, s)
            es.append(en / e - 1)
            ts.append(dur - 1)
        prof[f"rel_err_e{e}"] = np.array(es)
        prof[f"rel_err_tc_e{e}"] = np.array(ts)
        worst_e = max(worst_e, float(np.abs(es).max()))
        worst_t = max(worst_t, float(np.abs(ts).max()))
    ke = max(abs(head_on_collision(1.0, max(spc, 100), s)[2] - 1) for s in shifts[::2])
    ok = worst_e <= 0.01 and worst_t <= 0.02 and ke <= 1e-6
    why = "; ".join(t for c, t in ((worst_e <= 0.01, f"restitution error {worst_e:.3g} > 0.01"),
                                   (worst_t <= 0.02, f"contact-time error {worst_t:.3g} > 0.02"),
                                   (ke <= 1e-6, f"elastic energy error {ke:.3g} > 1e-6")) if not c)
    plot = [("phase", [(f"rel_err_e{e}", "o-", f"e = {e}") for e in (0.1, 0.5, 0.9)],
             "relative restitution error")]
    return record("dem-collision", worst_e, 0.01,
                  f"max relative restitution error (e = 0.1, 0.5, 0.9; 8 phases; t_c/{spc})", prof,
                  plot, passed=ok, reason=why or None, contact_time_error=worst_t,
                  elastic_energy_error=ke, steps_per_contact=spc)


def _gas(n, L, bc, cfl):
    from cavitypde.pic.params import GasParams

    return GasParams(nx=n, ny=n, lx=L, ly=L, bc=bc, cfl=0.5 if cfl is None else cfl)


def run_settling(cells=None, cfl=None):
    """Terminal velocity of a settling parcel; see the module docstring."""
    from scipy.optimize import brentq

    from cavitypde.pic.coupling import CoupledStepper, solve
    from cavitypde.pic.drag import blended_beta
    from cavitypde.pic.mapping import gas_fraction, stencil
    from cavitypde.pic.parcels import ParcelParams

    n = 4 if cells is None else int(cells)
    gp = _gas(n, 0.4, "wall", cfl)
    pp = ParcelParams(d_p=20e-6, depth=0.01, gravity=(0.0, -9.81), two_way=False)
    p = Parcels.from_radii([[0.2, 0.2]], 1e-3, 0.01)
    W = np.zeros((4, n, n))
    W[0], W[3] = 1.18, 1e5
    st = CoupledStepper(gp, pp, DEMParams.for_parcels(p.M[0], 1e-3, 1.0), p, W)

    def rate(s):
        a, a_s, _ = gas_fraction(p.x, p.V, st.grid, pp.alpha_g_min)
        idx, w = stencil(p.x, st.grid)
        k = w[0] > 0
        c = idx[0][k]
        return float(np.sum(w[0][k] * blended_beta(a.ravel()[c], 1.18, s, pp.d_p, pp.mu_g)
                            / (a_s.ravel()[c] * pp.rho_p)))

    vt = brentq(lambda s: rate(s) * s - 9.81, 1e-6, 10.0)
    tau = vt / 9.81
    times = np.linspace(0, 16 * tau, 17)
    res = solve(st, 16 * tau, t_eval=times)
    vt = brentq(lambda s: rate(s) * s - 9.81, 1e-6, 10.0)       # at the final position
    v = np.array([-vp[0, 1] for vp in res.v_p])
    err = abs(v[-1] / vt - 1)
    prof = {"t_s": res.t, "v_m_s": v, "v_terminal_m_s": np.full(len(v), vt)}
    plot = [("t_s", [("v_m_s", "o-", "parcel"), ("v_terminal_m_s", "-", "terminal")],
             "settling speed [m/s]")]
    return record("drag-settling", err, 1e-6, "relative error of the final speed vs the terminal "
                  "velocity", prof, plot, passed=err <= 1e-6 and res.status == 0,
                  reason=None if res.status == 0 else res.message, v_terminal_m_s=vt, tau_s=tau,
                  n_steps=res.n_steps, status=res.status)


def run_momentum(cells=None, cfl=None):
    """Exact momentum exchange in a closed periodic box; see the module docstring."""
    from cavitypde.pic.coupling import CoupledStepper, solve
    from cavitypde.pic.parcels import ParcelParams

    n = 8 if cells is None else int(cells)
    rng = np.random.default_rng(7)
    gp = _gas(n, 0.08, "periodic", cfl)
    W = np.zeros((4, n, n))
    W[0], W[3] = 1.18, 1e5
    W[1:3] = rng.uniform(-5, 5, (2, n, n))
    W[3] *= rng.uniform(0.98, 1.02, (n, n))
    npar = 60
    r = rng.uniform(1.5e-3, 2.5e-3, npar)
    k = rng.permutation(64)[:npar]
    x = 0.005 + 0.01 * np.column_stack([k // 8, k % 8]) + rng.uniform(-2e-3, 2e-3, (npar, 2))
    p = Parcels.from_radii(x, r, 0.02, v=rng.normal(0, 1.0, (npar, 2)))
    pp = ParcelParams(d_p=2e-4, depth=0.02)
    dp = DEMParams.for_parcels(float(p.M.min()), 1.5e-3, 3.0, restitution=0.8, mu=0.3)
    st = CoupledStepper(gp, pp, dp, p, W)
    m0, _, mp0 = st.totals()
    times = np.linspace(0, 2e-3, 5)
    res = solve(st, 2e-3, t_eval=times)
    scale = float(np.abs(st.U[1:3]).sum() * st.grid.cell_volume + np.abs(p.M[:, None] * p.v).sum())
    drift = np.abs(res.momentum - m0).max(axis=1) / scale
    err = float(drift.max())
    mass_ok = bool(np.all(res.parcel_mass == mp0))
    ok = err <= 1e-13 and mass_ok and res.status == 0 and res.n_alpha_clip == 0
    prof = {"t_s": res.t, "momentum_drift_rel": drift, "parcel_mass_kg": res.parcel_mass}
    plot = [("t_s", [("momentum_drift_rel", "o-", "|P(t) - P(0)|/sum|p|")], "relative drift")]
    return record("coupled-momentum", err, 1e-13, "max relative drift of the total momentum (gas + "
                  "parcels)", prof, plot, passed=ok, n_steps=res.n_steps, n_substeps=res.n_substeps,
                  parcel_mass_exact=mass_ok, alpha_clips=res.n_alpha_clip, status=res.status)
