"""Two-way gas-parcel coupling: drag ODE, terminal velocity, stiff drag, exact exchange, rest."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from cavitypde.errors import CavityInputError
from cavitypde.pic.coupling import CoupledStepper, drag_exchange, solve
from cavitypde.pic.dem import DEMParams
from cavitypde.pic.mapping import interpolate
from cavitypde.pic.drag import blended_beta
from cavitypde.pic.params import GasParams
from cavitypde.pic.parcels import ParcelParams, Parcels

RHO, P0 = 1.18, 1.0e5


def _gas(n=4, L=0.4, bc="periodic", **kw):
    return GasParams(nx=n, ny=n, lx=L, ly=L, bc=bc, **kw)


def _uniform(gp, u=0.0, v=0.0):
    W = np.zeros((4, gp.nx, gp.ny))
    W[0], W[1], W[2], W[3] = RHO, u, v, P0
    return W


def _single(d_p, gravity=(0.0, 0.0), u=0.0, two_way=False, bc="periodic", depth=0.01, r=1e-3):
    gp = _gas(bc=bc)
    pp = ParcelParams(d_p=d_p, depth=depth, gravity=gravity, two_way=two_way)
    p = Parcels.from_radii([[0.2, 0.2]], r, depth)
    dp = DEMParams.for_parcels(p.M[0], r, 1.0)
    return CoupledStepper(gp, pp, dp, p, _uniform(gp, u)), pp, p


def _K_over_M(pp, p, st, slip):
    """Drag rate [1/s] of a lone parcel at ``slip`` [m/s]: the cell law beta_c at each kernel cell's
    deposited alpha_g, shared by volume, sum_c S_c beta_c/(alpha_s,c rho_p) (coupling docstring)."""
    from cavitypde.pic.mapping import gas_fraction, stencil

    a, a_s, _ = gas_fraction(p.x, p.V, st.grid, pp.alpha_g_min)
    idx, w = stencil(p.x, st.grid)
    keep = w[0] > 0
    c = idx[0][keep]
    beta = blended_beta(a.ravel()[c], RHO, slip, pp.d_p, pp.mu_g)
    return float(np.sum(w[0][keep] * beta / (a_s.ravel()[c] * pp.rho_p)))


def test_parcel_relaxes_along_the_drag_ode():
    """One-way, gas at 1 m/s: v(t) against scipy's solution of dv/dt = (K(|u - v|)/M) (u - v).  The
    exchange freezes K over a step: first order in dt (observed order >= 0.9); at dt = tau/100 the
    error is below dt/tau x the relative change of K between slip u and 0 (< 0.1 u: 1e-3)."""
    st0, pp, p0 = _single(30e-6, u=1.0)
    rate = lambda s: _K_over_M(pp, p0, st0, s)
    tau = 1.0 / rate(1.0)
    sol = solve_ivp(lambda t, y: [rate(abs(1 - y[0])) * (1 - y[0])], (0, 3 * tau), [0.0],
                    rtol=1e-11, atol=1e-13, dense_output=True)
    errs = []
    for frac in (100, 200):
        st, _, p = _single(30e-6, u=1.0)
        assert st.max_dt() > tau / 100
        res = solve(st, 3 * tau, t_eval=np.linspace(0, 3 * tau, 7), max_dt=tau / frac)
        assert res.status == 0, res.message
        v = np.array([vp[0, 0] for vp in res.v_p])
        errs.append(float(np.max(np.abs(v - sol.sol(res.t)[0]))))
        np.testing.assert_allclose(res.W[:, 1], 1.0, rtol=0, atol=1e-12)   # one-way: gas unchanged
    assert math.log2(errs[0] / errs[1]) >= 0.9, errs
    assert errs[0] < 0.1 / 100, errs


def test_settling_parcel_reaches_terminal_velocity():
    """Gas at rest, g = 9.81 m/s^2: the exchange is exact for a steady slip, so v reaches the
    terminal velocity v_t (K(v_t) v_t/M = g) to the decay e^(-t/tau) of the transient (1e-6)."""
    g = 9.81
    st, pp, p = _single(20e-6, gravity=(0.0, -g), bc="wall")
    vt = brentq(lambda s: _K_over_M(pp, p, st, s) * s - g, 1e-6, 10.0)
    tau = vt / g
    res = solve(st, 16 * tau)
    assert res.status == 0
    # the parcel's own deposited volume makes alpha_g at its centre depend on where it sits in its
    # cell (a 3e-4 effect on K): take v_t at the final position
    vt = brentq(lambda s: _K_over_M(pp, p, st, s) * s - g, 1e-6, 10.0)
    assert -p.v[0, 1] == pytest.approx(vt, rel=1e-6)
    assert abs(p.v[0, 0]) < 1e-12


def test_stiff_drag_is_stable():
    """tau_p = rho_p d_p^2/(18 mu) = 7.7e-8 s for 0.1 um grains, 200 x below the gas step: the parcel
    locks to the gas without overshoot, in one-way and two-way coupling."""
    for two_way in (False, True):
        st, pp, p = _single(0.1e-6, u=0.5, two_way=two_way)
        dt = st.max_dt()
        assert dt * _K_over_M(pp, p, st, 0.5) > 100
        vs = []
        res = solve(st, 20 * dt, t_eval=[0.0], callback=lambda s, t: vs.append(s.p.v[0, 0]) and False)
        assert res.status == 0
        vs = np.array(vs)
        # locked to the gas velocity interpolated at the parcel (two-way: the gas has slowed a bit,
        # and it keeps moving by its own acoustics after each exchange: 1e-4)
        u_gas = float(interpolate(res.W[-1, 1], p.x, st.grid)[0]) if two_way else 0.5
        assert np.all(vs >= 0) and np.all(vs <= 0.5 + 1e-12)
        assert vs[-1] == pytest.approx(u_gas, rel=1e-4 if two_way else 1e-12)
        if two_way:
            np.testing.assert_allclose(res.momentum[-1], res.momentum[0], rtol=0,
                                       atol=1e-13 * np.abs(res.momentum[0]).max())


def test_drag_exchange_kernel_two_body_solution():
    """One parcel, one cell: the slip decays at lambda = K/M + K/m_g and momentum is exchanged
    exactly (the same numbers on both sides)."""
    K, M, m = 3.0, 2.0, np.array([0.5])
    idx = np.zeros((1, 9), dtype=np.intp)
    k = np.zeros((1, 9))
    k[0, 4] = K
    rate = np.full((1, 9), K / M)
    u = np.array([[1.0], [0.0]])
    v = np.array([[0.0, 0.0]])
    dt = 0.7
    J = drag_exchange(k, rate, idx, u, v, m, np.array([K]), dt).sum(axis=1)
    lam = K / M + K / 0.5
    mu = 1.0 / (1 / M + 1 / 0.5)
    assert J[0, 0] == pytest.approx(mu * (1 - math.exp(-lam * dt)), rel=1e-14)
    v_new, u_new = J[0, 0] / M, 1.0 - J[0, 0] / m[0]
    assert u_new - v_new == pytest.approx(math.exp(-lam * dt), rel=1e-13)


def _box(seed=7, depth=0.02, n_parcels=60, gas_motion=True):
    """Closed periodic box with random gas and a dilute cloud of colliding parcels."""
    rng = np.random.default_rng(seed)
    gp = GasParams(nx=8, ny=8, lx=0.08, ly=0.08, bc="periodic")
    W = _uniform(gp)
    if gas_motion:
        W[1:3] = rng.uniform(-5, 5, (2, 8, 8))
        W[3] *= rng.uniform(0.98, 1.02, (8, 8))
    r = rng.uniform(1.5e-3, 2.5e-3, n_parcels)
    # on a jittered 8 x 8 lattice of pitch 1 cm: no initial overlap (r <= 2.5 mm)
    k = rng.permutation(64)[:n_parcels]
    x = 0.005 + 0.01 * np.column_stack([k // 8, k % 8]) + rng.uniform(-2e-3, 2e-3, (n_parcels, 2))
    p = Parcels.from_radii(x, r, depth, v=rng.normal(0, 1.0, (n_parcels, 2)))
    pp = ParcelParams(d_p=2e-4, depth=depth)
    dp = DEMParams.for_parcels(float(p.M.min()), 1.5e-3, 3.0, restitution=0.8, mu=0.3)
    return CoupledStepper(gp, pp, dp, p, W)


def test_periodic_box_conserves_momentum_and_mass():
    """Gas + parcels in a closed periodic box: drag, pressure-gradient force (against the gas's
    nozzling term) and contacts exchange momentum pairwise, so the total is conserved to
    round-off; the parcel mass exactly."""
    st = _box()
    m0, mg0, mp0 = st.totals()
    res = solve(st, 2e-3, t_eval=np.linspace(0, 2e-3, 5))
    assert res.status == 0 and res.n_steps > 50 and st.dem.n_substeps > res.n_steps
    assert res.n_alpha_clip == 0 and res.n_floor_rho == res.n_floor_p == 0
    scale = float(np.abs(st.U[1:3]).sum() * st.grid.cell_volume + np.abs(st.p.M[:, None] * st.p.v).sum())
    drift = np.abs(res.momentum - m0).max()
    assert drift <= 1e-13 * scale, (drift, scale)
    assert np.all(res.parcel_mass == mp0)
    np.testing.assert_allclose(res.gas_mass, mg0, rtol=1e-14)
    # and the exchange did something: the parcels' own momentum changed by far more than round-off
    assert np.abs(st.p.momentum() - (st.p.M[:, None] * res.v_p[0]).sum(axis=0)).max() > 1e6 * drift


def test_results_do_not_depend_on_the_hele_shaw_depth():
    """d only converts a parcel's volume to its area: trajectories and gas fields are the same for
    d = 0.02 m and d = 0.5 m (same parcel areas V/d), up to round-off amplified by the collisions
    (positions to 1e-9 m of 0.08 m)."""
    a, b = _box(depth=0.02), _box(depth=0.5)
    ra, rb = solve(a, 1e-3), solve(b, 1e-3)
    np.testing.assert_allclose(ra.x_p[-1], rb.x_p[-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ra.v_p[-1], rb.v_p[-1], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(ra.W[-1], rb.W[-1], rtol=1e-10)
    np.testing.assert_allclose(ra.alpha_g[-1], rb.alpha_g[-1], rtol=1e-12)
    assert ra.n_steps == rb.n_steps


def test_quiescent_bed_stays_at_rest():
    """Parcels on a staggered lattice (not touching), gas at rest at uniform pressure, no gravity:
    no force appears from the coupling (drag, pressure gradient, nozzling), parcels and gas stay at
    rest; alpha_g is far from uniform."""
    gp = GasParams(nx=10, ny=10, lx=0.1, ly=0.1, bc=("wall", "wall", "open", "open"))
    xs = []
    for j in range(12):
        for i in range(12):
            xs.append([0.004 + i * 0.0078 + (0.0039 if j % 2 else 0.0), 0.005 + j * 0.0068])
    x = np.array(xs)
    x = x[(x[:, 0] < 0.097) & (x[:, 1] < 0.07)]
    p = Parcels.from_radii(x, 3.2e-3, 0.01)
    pp = ParcelParams(d_p=1e-3, depth=0.01)
    dp = DEMParams.for_parcels(float(p.M.min()), 3.2e-3, 1.0)
    st = CoupledStepper(gp, pp, dp, p, _uniform(gp))
    assert st.gas.alpha.min() < 0.6 and st.gas.alpha.max() == 1.0
    res = solve(st, 200 * st.max_dt())
    assert res.status == 0 and res.n_steps >= 199
    assert np.abs(p.v).max() < 1e-12 and np.abs(p.w).max() == 0.0
    assert np.abs(res.W[-1, 1:3]).max() < 1e-10
    assert np.abs(res.W[-1, 3] - P0).max() < 1e-6


def test_parcels_leaving_an_open_side_are_counted():
    gp = GasParams(nx=4, ny=4, lx=0.04, ly=0.04, bc=("open", "wall", "wall", "wall"))
    p = Parcels.from_radii([[0.005, 0.02], [0.02, 0.02]], 1e-3, 0.01, v=[[-2.0, 0.0], [0.0, 0.0]])
    st = CoupledStepper(gp, ParcelParams(d_p=1e-3, depth=0.01, two_way=False),
                        DEMParams.for_parcels(p.M[0], 1e-3, 2.0), p, _uniform(gp))
    M0 = float(p.M[0])
    res = solve(st, 3e-3, t_eval=[0.0])
    assert res.status == 0 and res.n_removed == 1 and st.p.n == 1
    assert res.removed_mass == pytest.approx(M0, rel=1e-15)
    assert res.parcel_mass[-1] + res.removed_mass == pytest.approx(res.parcel_mass[0], rel=1e-15)


def test_bad_parameters_are_one_line_errors():
    for kw, name in (({"d_p": -1.0}, "d_p"), ({"depth": 0.0}, "depth"),
                     ({"alpha_g_min": 1.0}, "alpha_g_min"), ({"gravity": (0.0, float("nan"))}, "gravity")):
        with pytest.raises(CavityInputError, match=f"^{name} = ") as exc:
            ParcelParams(**kw)
        assert "\n" not in str(exc.value)


def test_exchange_loop_kernel_equals_the_numpy_oracle():
    """The loop form of the exchange (numba-compiled when installed, and plain Python) equals the
    numpy kernel to 1e-12, one-way and two-way, with non-drag accelerations."""
    from cavitypde.pic import _compiled

    rng = np.random.default_rng(21)
    N, nc = 50, 30
    idx = rng.integers(0, nc, (N, 9))
    k = rng.uniform(0, 2.0, (N, 9))
    k[:, 0] = 0.0
    rate = rng.uniform(0, 50.0, (N, 9))
    u = rng.normal(0, 1, (2, nc))
    v = rng.normal(0, 1, (N, 2))
    m = rng.uniform(0.1, 1.0, nc)
    K = np.bincount(idx.ravel(), k.ravel(), nc)
    a = rng.normal(0, 5, (N, 9, 2))
    for two_way in (False, True):
        ref = drag_exchange(k, rate, idx, u, v, m, K, 0.03, a, two_way)
        for compiled in [False] + ([True] if _compiled.AVAILABLE else []):
            J = _compiled.drag_exchange_loop(k, rate, idx, u, v, m, K, 0.03, a, two_way, compiled=compiled)
            np.testing.assert_allclose(J, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
