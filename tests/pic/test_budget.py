"""Mass and energy budgets of the gas stepper and of the coupled solver (issue 11, "Must show"),
the steady-jump momentum exchange with parcels, and the fixed parcel ring against the exact
steady Ergun flow (docs/pic_gas.md, "Edges of a parcel bed" and "Budgets")."""

import math

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.pic.coupling import CoupledStepper, solve
from cavitypde.pic.dem import DEMParams
from cavitypde.pic.drag import ergun_beta
from cavitypde.pic.gas import GasStepper, conserved
from cavitypde.pic.gas import solve as gas_solve
from cavitypde.pic.params import GasParams
from cavitypde.pic.parcels import ParcelParams, Parcels
from cavitypde.verify import fixed_ring as fr

RHO, P0 = 1.18, 1.0e5


def _rest(gp, p=P0):
    W = np.zeros((4, gp.nx, gp.ny))
    W[0], W[3] = RHO, p
    return W


# ----------------------------------------------------------------------------- gas only
@pytest.mark.parametrize("rk, bc", [(2, "open"), (3, ("open", "wall", "periodic", "periodic")),
                                   (2, ("open", "open", "wall", "open"))])
def test_gas_budget_closes_with_injection_and_open_sides(rk, bc):
    """Injection (cut at t_inj), a granular ring with Ergun drag and the steady-jump/balanced edge
    treatment, open sides: mass(t) = mass(0) + injected - out and the same for the total energy,
    to round-off (a telescoping sum of the numbers the scheme applies; with the particles at rest
    the gas's energy is exactly conserved, so the exchange term is 0).  Walls carry exactly
    nothing, a periodic pair cancels, the injected totals are Q_E t_inj/h_I and Q_E t_inj."""
    t_inj = 1.5e-4
    gp = GasParams(nx=16, ny=16, lx=0.08, ly=0.08, x0=-0.04, y0=-0.04, bc=bc, Q_E=5e4, rk_order=rk,
                   porosity_jump="steady", drag_scheme="balanced", t_inj=t_inj)
    x = gp.x_centres()
    X, Y = np.meshgrid(x, x, indexing="ij")
    r = np.hypot(X, Y)
    ag = np.where((r > 0.012) & (r < 0.028), 0.4, 1.0)

    def beta(W, a, up):
        return np.where(ag < 1, ergun_beta(0.4, W[0], np.hypot(W[1], W[2]), 1e-3, 1.81e-5), 0.0)

    keep = {}
    res = gas_solve(gp, _rest(gp), 3e-4, alpha_g=ag, beta=beta, t_eval=[0.0],
                    callback=lambda st, t, U: keep.setdefault("st", st) is None)
    assert res.status == 0 and res.n_steps > 50
    st = keep["st"]
    b, o = st.budget, st.boundary_out
    m0, m1 = res.mass[0], res.mass[-1]
    e0, e1 = res.energy[0], res.energy[-1]
    assert abs(m1 - m0 - b["injected_mass"] + b["outflow_mass"]) <= 1e-12 * m1
    assert abs(e1 - e0 - b["injected_energy"] + b["outflow_energy"]) <= 1e-12 * e1
    assert b["exchange_energy"] == 0.0 and b["floor_mass"] == b["floor_energy"] == 0.0
    assert b["injected_mass"] == pytest.approx(gp.Q_E * t_inj / gp.h_I, rel=1e-12)
    assert b["injected_energy"] == pytest.approx(gp.Q_E * t_inj, rel=1e-12)
    # the pulse has reached the sides: what left is far above round-off
    assert o["mass"] > 0.1 * b["injected_mass"]
    for k, side in enumerate(("xlo", "xhi", "ylo", "yhi")):
        if st.params.bc[k] == "wall":
            assert o[f"mass_{side}"] == 0.0 and o[f"energy_{side}"] == 0.0
        if st.params.bc[k] == "open":
            assert o[f"mass_{side}"] > 0
    if st.params.bc[2] == "periodic":
        assert abs(o["mass_ylo"] + o["mass_yhi"]) <= 1e-14 * o["mass"]
    assert o["mass"] == pytest.approx(sum(o[f"mass_{s}"] for s in ("xlo", "xhi", "ylo", "yhi")),
                                      rel=1e-14)


@pytest.mark.parametrize("rk", [2, 3])
def test_gas_budget_counts_the_floors(rk):
    """A tube torn apart at +-1000 m/s with floors set high (rho 0.5, p 3e4): the floors add mass
    and energy (thousands of resets, 25 % of the mass); counted with the stage weights they close
    the budget to round-off, without them it is off by what they added."""
    gp = GasParams(nx=50, ny=1, lx=1.0, ly=0.02, bc=("open", "open", "wall", "wall"), rk_order=rk,
                   p_floor=3e4, rho_floor=0.5)
    x = gp.x_centres()
    W = _rest(gp)
    W[0] = 1.2
    W[1] = np.where(x < 0.5, -1000.0, 1000.0)[:, None]
    st = GasStepper(gp)
    U = conserved(W, st.alpha, gp.gamma)
    m0, e0 = st.totals(U)
    t = 0.0
    for _ in range(60):
        dt = st.max_dt(U)
        U = st.step(U, dt, t)
        t += dt
    m1, e1 = st.totals(U)
    b = st.budget
    assert st.n_floor_rho > 100 and st.n_floor_p > 100
    assert b["floor_mass"] > 0.1 * m0
    assert abs(m1 - m0 + b["outflow_mass"] - b["floor_mass"]) <= 1e-12 * m0
    assert abs(e1 - e0 + b["outflow_energy"] - b["floor_energy"]) <= 1e-12 * e0


# ----------------------------------------------------------------------------- coupled
def _sparse(n=16, L=0.08, Q_E=2e5, r=0.7e-3, two_way=True, **kw):
    """Open box, injection (cut at 0.5 ms), 12 parcels on a jittered 5 x 5 lattice of pitch L/5
    (never closer than 2 cm - 4 mm: no contact can form in 2 ms)."""
    gp = GasParams(nx=n, ny=n, lx=L, ly=L, bc="open", Q_E=Q_E, r_inj=6e-3, t_inj=5e-4)
    rng = np.random.default_rng(3)
    k = rng.permutation(25)[:12]
    x = L / 10 + L / 5 * np.column_stack([k // 5, k % 5]) + rng.uniform(-2e-3, 2e-3, (12, 2))
    p = Parcels.from_radii(x, r, 0.01)
    dp = DEMParams.for_parcels(float(p.M.min()), r, 3.0)
    return CoupledStepper(gp, ParcelParams(d_p=2e-4, depth=0.01, two_way=two_way), dp, p, _rest(gp),
                          **kw)


@pytest.mark.parametrize("kw", [{}, {"porosity_jump": "plain", "drag_scheme": "cell"}])
def test_coupled_budget_contact_free_closes_to_round_off(kw):
    """Sparse parcels under the injection's flow (drag, pressure force, steady-jump force,
    injection, open sides), no contacts: the coupling gives the gas exactly the energy the parcels
    lose (drag: J . v_step with the Verlet mean velocity; pressure: the compression work
    -P_step d(alpha) corrected per parcel to -F_p . v_step dt), so the energy budget closes to
    round-off of the gas energy, 1e-12 (measured 4e-16); mass likewise; the parcel mass exactly."""
    st = _sparse(**kw)
    res = solve(st, 1e-3, t_eval=[0.0, 5e-4])
    assert res.status == 0 and res.n_steps > 150 and res.n_removed == 0
    b = st.budget()
    # tracked in the time series: at each output time, the same closure
    assert len(res.budget) == len(res.t) == 3 and res.budget[-1] == b
    assert res.budget[0]["injected_energy"] == 0.0 and res.budget[1]["injected_energy"] > 0
    for bk in res.budget:
        assert abs(bk["energy_residual"]) <= 1e-12 * bk["gas_energy"]
    assert b["contact_dissipated"] == 0.0 and b["contact_elastic"] == 0.0
    assert abs(b["mass_residual"]) <= 1e-12 * b["gas_mass"]
    assert b["parcel_mass_residual"] == 0.0
    assert abs(b["energy_residual"]) <= 1e-12 * b["gas_energy"]
    # the exchange is far above the residual: parcels accelerated, drag heat, pressure work
    assert b["parcel_kinetic"] > 1e6 * abs(b["energy_residual"])
    assert b["drag_heat"] > 10 * b["parcel_kinetic"] and abs(b["pressure_work"]) > 1e-3 * b["parcel_kinetic"]
    assert b["injected_energy"] == pytest.approx(st.gp.Q_E * 5e-4 * st.grid.depth, rel=1e-12)
    # the per-parcel pairing changes the local compression work by a grid-scale amount only
    assert b["compression_correction"] < 1e-3 * b["compression_gross"]


def test_coupled_budget_counts_parcels_leaving():
    """Two-way coupling, a parcel leaving through an open side at 3 m/s: its mass and kinetic
    energy are counted as removed, and both budgets close."""
    gp = GasParams(nx=6, ny=6, lx=0.03, ly=0.03, bc=("open", "wall", "wall", "wall"), cfl=0.9)
    p = Parcels.from_radii([[0.0015, 0.015], [0.02, 0.015]], 1e-3, 0.01, v=[[-3.0, 0.0], [0.0, 0.0]])
    M0, v0 = float(p.M[0]), 3.0
    st = CoupledStepper(gp, ParcelParams(d_p=1e-3, depth=0.01), DEMParams.for_parcels(p.M[0], 1e-3, 3.0),
                        p, _rest(gp))
    res = solve(st, 7e-4)
    assert res.status == 0 and res.n_removed == 1
    b = st.budget()
    assert b["removed_parcel_mass"] == pytest.approx(M0, rel=1e-15)
    assert b["parcel_mass_residual"] == 0.0
    # it left with most of its kinetic energy (the drag of 0.5 ms at 3 m/s costs a few per cent)
    assert 0.5 * (0.5 * M0 * v0 * v0) < b["removed_parcel_energy"] < 0.5 * M0 * v0 * v0
    assert abs(b["energy_residual"]) <= 1e-12 * b["gas_energy"]
    assert abs(b["mass_residual"]) <= 1e-12 * b["gas_mass"]


def _jet(spc, t_end=4e-4):
    """A small bed (3 rows of 6 parcels, r = 1.5 mm, random velocities 0.5 m/s) on a wall, hit by the
    injection's jet 1 mm below it: contacts between the parcels and with the wall."""
    gp = GasParams(nx=16, ny=16, lx=0.06, ly=0.06, bc=("open", "open", "wall", "open"), Q_E=3e5,
                   x_I=0.03, y_I=0.006, r_inj=5e-3)
    r = 1.5e-3
    x = np.array([[0.03 + (i - 2.5 + 0.5 * (j % 2)) * 2.05 * r, 0.005 + j * 2.05 * r * 0.866]
                  for j in range(3) for i in range(6)])
    p = Parcels.from_radii(x, r, 0.01, v=np.random.default_rng(1).normal(0, 0.5, x.shape))
    dp = DEMParams.for_parcels(float(p.M.min()), r, 3.0, restitution=0.5, mu=0.3, steps_per_contact=spc)
    st = CoupledStepper(gp, ParcelParams(d_p=3e-4, depth=0.01), dp, p, _rest(gp))
    res = solve(st, t_end)
    assert res.status == 0
    return st.budget()


def test_coupled_budget_with_contacts_converges_with_the_dem_step():
    """With contacts the energy budget (using the DEM's dissipated and elastic counters) is closed
    up to the integration error of the springs in the Verlet sub-steps, second order in the
    sub-step (``DEM.substep``): measured 1.6e-7 J at t_c/20 and 5.5e-8 J at t_c/40 (order 1.53;
    1.95 from t_c/40 to t_c/80) against 6.8e-5 J dissipated.  Asserted: order >= 1.3 and
    |residual| <= 5e-3 of the dissipated energy at t_c/20; the mass budget to round-off."""
    b20, b40 = _jet(20), _jet(40)
    for b in (b20, b40):
        assert b["contact_dissipated"] > 1e-3 * b["parcel_kinetic"] > 0
        assert abs(b["mass_residual"]) <= 1e-12 * b["gas_mass"]
        assert b["parcel_mass_residual"] == 0.0
    assert abs(b20["energy_residual"]) <= 5e-3 * b20["contact_dissipated"]
    order = math.log2(abs(b20["energy_residual"]) / abs(b40["energy_residual"]))
    assert order >= 1.3, (b20["energy_residual"], b40["energy_residual"])


def test_periodic_nonuniform_bed_with_steady_jump_conserves_momentum():
    """Closed periodic box, gas in motion, a dense clustered bed (alpha_g 0.45-1, jumps on most faces)
    with porosity_jump = steady: the steady-jump momentum source of the gas is given back to the
    parcels of each face's cells, so total momentum is conserved to 1e-12 of sum |momentum|
    (before: a 2.2e-7 drift); the gas mass to round-off."""
    rng = np.random.default_rng(5)
    gp = GasParams(nx=10, ny=10, lx=0.05, ly=0.05, bc="periodic")
    W = _rest(gp)
    W[1:3] = rng.uniform(-5, 5, (2, 10, 10))
    W[3] *= rng.uniform(0.99, 1.01, (10, 10))
    xs = np.array([[i, j] for i in range(6) for j in range(6)], float)
    x = 0.012 + 2.2e-3 * xs + rng.uniform(-2e-4, 2e-4, xs.shape)
    p = Parcels.from_radii(x, 1.05e-3, 0.01, v=rng.normal(0, 0.3, x.shape))
    dp = DEMParams.for_parcels(float(p.M.min()), 1.05e-3, 2.0, restitution=0.7)
    st = CoupledStepper(gp, ParcelParams(d_p=2e-4, depth=0.01), dp, p, W)
    assert st.gp.porosity_jump == "steady" and st.gas.alpha.min() < 0.6
    m0, mg0, _ = st.totals()
    res = solve(st, 4e-4, t_eval=np.linspace(0, 4e-4, 3))
    assert res.status == 0 and res.n_steps > 20 and res.n_alpha_clip == 0
    assert st.gas.E_step is not None and np.abs(st.gas.E_step).max() > 0
    scale = float(np.abs(st.U[1:3]).sum() * st.grid.cell_volume + np.abs(st.p.M[:, None] * st.p.v).sum())
    assert np.abs(res.momentum - m0).max() <= 1e-12 * scale
    np.testing.assert_allclose(res.gas_mass, mg0, rtol=1e-13)


def _ring(n, sub=2, d_p=1e-3, ratio=2.0, depth=0.01, **kw):
    """The fixed-ring problem of ``verify/fixed_ring.py`` with the ring made of fixed parcels (sub x sub
    per cell on a lattice, solid fraction 0.6 inside the ring) on the same open square."""
    half = fr.R_M + 0.01
    m = fr.flux_for(d_p, ratio)
    t_end = fr.N_TAU * fr.relaxation_time(d_p, ratio)
    gp = GasParams(nx=n, ny=n, lx=2 * half, ly=2 * half, x0=-half, y0=-half, bc="open",
                   Q_E=2 * math.pi * m * fr.H_I, x_I=0.0, y_I=0.0, cfl=fr.CFL)
    s = gp.dx / sub
    xs = np.arange(-half + s / 2, half, s)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    inr = (np.hypot(X, Y) > fr.R) & (np.hypot(X, Y) < fr.R_M)
    x = np.column_stack([X[inr], Y[inr]])
    V = (1 - fr.ALPHA) * s * s * depth
    p = Parcels(x=x, v=np.zeros_like(x), w=np.zeros(len(x)), V=np.full(len(x), V),
                r=np.full(len(x), math.sqrt(V / (math.pi * depth))))
    xc = gp.x_centres()
    XC, YC = np.meshgrid(xc, xc, indexing="ij")
    rc = np.hypot(XC, YC)
    W = np.zeros((4, n, n))
    W[3] = fr.exact_profile(rc, m, d_p)
    W[0] = W[3] / fr.RGT
    st = CoupledStepper(gp, ParcelParams(d_p=d_p, depth=depth, mu_g=fr.MU),
                        DEMParams.for_parcels(float(p.M.min()), float(p.r[0]), 1.0), p, W, fixed=True, **kw)
    res = solve(st, t_end, t_eval=[t_end / 3, 2 * t_end / 3])
    area = np.full_like(rc, gp.dx ** 2)
    samples = []
    for Wn in res.W[-3:]:
        ps = Wn[3] + 0.5 * Wn[0] * (Wn[1] ** 2 + Wn[2] ** 2)
        samples.append((fr._means(rc, area, ps, 0.25 * fr.R, 0.75 * fr.R),
                        fr._means(rc, area, ps, fr.R_M, fr.R_M + 5e-3)))
    pc = fr.extrapolate(*(q[0] for q in samples))
    po = samples[-1][1]
    pex = fr.inertial_cavity_pressure(m, d_p, po)
    return (pc - pex) / (pex - po), res, st


def test_fixed_parcel_ring_matches_the_exact_ring():
    """The fixed ring (d_p = 1 mm, P_c/P0 = 2) built of fixed parcels, 24 cells (5.8 mm), the coupled
    stepper's defaults (steady jump, balanced drag, series drag of the bed's edge cells): the cavity
    pressure is within the 2 % the gas-only fixed ring meets (measured -1.3 %; 30 cells -0.54 %,
    40 cells -0.37 %; with the local drag law at the edge -11.8 % at 40 cells, with the first version
    of the scheme -16.7 %; docs/pic_gas.md)."""
    err, res, st = _ring(24)
    assert res.status == 0 and res.n_floor_rho == res.n_floor_p == 0
    assert abs(err) <= fr.TOL, err
    # a fixed bed takes no energy: the gas budget closes by itself (injection, outflow)
    b = st.budget()
    assert abs(b["mass_residual"]) <= 1e-12 * b["gas_mass"]
    assert abs(b["energy_residual"]) <= 1e-12 * b["gas_energy"] and b["parcel_kinetic"] == 0.0


def test_coupled_edge_options_are_validated():
    gp = GasParams(nx=4, ny=4, lx=0.04, ly=0.04, bc="wall")
    p = Parcels.from_radii([[0.02, 0.02]], 1e-3, 0.01)
    args = (gp, ParcelParams(d_p=1e-3, depth=0.01), DEMParams.for_parcels(p.M[0], 1e-3, 1.0), p, _rest(gp))
    for kw, name in (({"edge_drag": "sharp"}, "edge_drag"), ({"alpha_pack": 1.0}, "alpha_pack"),
                     ({"porosity_jump": "exact"}, "porosity_jump"), ({"drag_scheme": "x"}, "drag_scheme")):
        with pytest.raises(CavityInputError, match=f"^{name} = ") as exc:
            CoupledStepper(*args, **kw)
        assert "\n" not in str(exc.value)
    st = CoupledStepper(*args)
    assert (st.gp.porosity_jump, st.gp.drag_scheme, st.edge_drag) == ("steady", "balanced", "series")
    assert gp.porosity_jump == "plain"            # the gas parameters themselves are unchanged


def test_series_edge_drag_gives_a_smeared_edge_the_sharp_resistance():
    """A bed filling x < 6 h (3 x 3 parcels per cell, solid fraction 0.6, against a wall), edge on a
    cell face: the kernel smears the edge over ~3 cells.  At a uniform superficial velocity the
    resistance sum(beta/alpha^2) h of the series edge equals that of the sharp bed of the same solid
    content, R_pack (sum a_s h)/a_p, to round-off (it is linear in a_s; measured 4e-15), while the
    local law loses 10.5 % of it on this 6-cell bed (all in the edge cells, a_s = 0.503 and 0.097)."""
    from cavitypde.pic.coupling import edge_beta
    from cavitypde.pic.drag import blended_beta
    from cavitypde.pic.mapping import Grid, gas_fraction

    n, h, depth = 16, 4e-3, 0.01
    grid = Grid(n, 4, h, h, bc=("wall", "wall", "periodic", "periodic"), depth=depth)
    s = h / 3
    xs, ys = np.arange(s / 2, 6 * h, s), np.arange(s / 2, 4 * h, s)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel()])
    V = np.full(len(x), 0.6 * s * s * depth)
    alpha, a_s, _ = gas_fraction(x, V, grid, 0.2)
    U, rho, d_p, mu = 0.05, np.full(alpha.shape, 1.18), 2e-4, 1.81e-5
    slip = U / alpha
    local = blended_beta(alpha, rho, slip, d_p, mu)
    series = edge_beta(local, alpha, a_s, rho, slip, d_p, mu, 0.4, grid.bc)
    Rp = float(blended_beta(0.4, 1.18, U / 0.4, d_p, mu)) / 0.16
    sharp = Rp * float(a_s[:, 0].sum()) * h / 0.6
    R = lambda b: float(np.sum(np.where(a_s[:, 0] > 0, b[:, 0] / alpha[:, 0] ** 2, 0.0))) * h
    assert np.any(series != local)
    assert R(series) == pytest.approx(sharp, rel=1e-12)
    assert R(local) < 0.92 * sharp
