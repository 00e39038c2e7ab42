"""The gas solver: well-balancing, symmetry, boundaries, drag, injection, floors, result object."""

import math

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.pic.gas import GasStepper, conserved, primitive, solve, solve_steps
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import budget


def _solve(params, W0, t_end, **kw):
    """``solve`` with a step budget of 20 x the expected step count (verify.common.budget): a broken
    scheme fails the test instead of running for minutes."""
    res = solve(budget(params, W0, t_end, alpha_g=kw.get("alpha_g")), W0, t_end, **kw)
    assert res.status in (0, 1), res.message
    return res


def _rest(n, m, rng, p=1e5):
    W = np.zeros((4, n, m))
    W[0] = rng.uniform(0.5, 3.0, (n, m))          # density jumps everywhere
    W[3] = p
    return W


@pytest.mark.parametrize("bc", [("open", "wall", "symmetry", "open"), "periodic", "wall"])
@pytest.mark.parametrize("alpha_kind, rho_range", [("uniform", (0.5, 3.0)), ("two_values", (0.1, 10.0))])
def test_well_balanced_any_alpha_field(bc, alpha_kind, rho_range):
    """Uniform P, u = 0, random density: the gas stays at rest across any alpha_g field.

    ``uniform``: alpha_g random in [0.3, 1] (exactly at rest, measured 0).  ``two_values``: alpha_g
    0.01 or 1 cell by cell with density 0.1-10 (a 100-fold jump of alpha and of rho).  There the HLLC
    star density rho_K (S_K - u_K)/(S_K - S*) is rho_K only to one rounding, so mass and energy fluxes
    carry ~eps |S| rho errors that turn into pressure differences of relative size ~eps and velocities
    of ~eps c per step (measured 1.5e-13 m/s after 1000 steps).  The bound asserted is the linear growth
    of that round-off, max|u| <= n_steps eps max(c), |dP|/P <= n_steps eps: a bounded drift, whereas the
    CFL without the alpha_f/alpha_i factor blows up (NaN within 100 steps).
    """
    rng = np.random.default_rng(10)
    n, m = 20, 14
    pr = GasParams(nx=n, ny=m, lx=0.08, ly=0.056, bc=bc)
    W = _rest(n, m, rng)
    W[0] = rng.uniform(*rho_range, (n, m))
    if alpha_kind == "uniform":
        alpha = rng.uniform(0.3, 1.0, (n, m))
    else:
        alpha = np.where(rng.uniform(size=(n, m)) < 0.5, 0.01, 1.0)
    st = GasStepper(pr, alpha_g=alpha)
    dt = st.max_dt(conserved(W, alpha, pr.gamma))
    n_steps = 300
    U, st = solve_steps(pr, W, n_steps, dt, alpha_g=alpha)
    Wf = st.primitive(U)
    eps = np.finfo(float).eps
    c_max = math.sqrt(1.4 * 1e5 / W[0].min())
    assert np.all(np.isfinite(Wf))
    assert np.abs(Wf[1:3]).max() <= n_steps * eps * c_max
    assert np.abs(Wf[3] - 1e5).max() <= n_steps * eps * 1e5


def _checkerboard_run(cfl, n_steps):
    """1-D periodic tube, alpha_g alternating 0.4 / 1, air at rest with 1 % pressure noise."""
    rng = np.random.default_rng(2)
    n = 32
    pr = GasParams(nx=n, ny=1, lx=0.128, ly=0.004, bc="periodic", cfl=cfl)
    W = np.zeros((4, n, 1))
    W[0] = 1.18
    W[3] = 1e5 * (1 + 0.01 * rng.standard_normal((n, 1)))
    alpha = np.where(np.arange(n)[:, None] % 2 == 0, 0.4, 1.0)
    st = GasStepper(pr, alpha_g=alpha)
    U, t, umax = conserved(W, alpha, pr.gamma), 0.0, []
    for _ in range(n_steps):
        dt = st.max_dt(U)
        assert math.isfinite(dt)
        U = st.step(U, dt, t)
        t += dt
        umax.append(float(np.abs(st.primitive(U)[1]).max()))
    return W, st.primitive(U), np.array(umax), st


def test_cfl_accounts_for_alpha_face_to_cell_ratio():
    """CFL 1.0 on an alpha_g checkerboard: stable for 2000 steps (the CFL that ignores the factor
    max(alpha_f)/alpha_i = 1.75 here blows up after 84 steps, p = 1.8e22 Pa).

    Bounds: the acoustic waves are born with |u| <= max|P' - mean|/(rho c) (linear acoustics, the
    characteristic variables P' +- Z u are bounded by their initial maximum for a dissipative scheme);
    afterwards max|u| must not grow: the last 100 steps stay below the maximum of the first 100.
    """
    W0, Wf, umax, st = _checkerboard_run(1.0, 2000)
    assert np.all(np.isfinite(Wf)) and st.n_floor_p == 0 and st.n_floor_rho == 0
    dp0 = np.abs(W0[3] - W0[3].mean()).max()
    z = 1.18 * math.sqrt(1.4 * 1e5 / 1.18)
    assert umax.max() <= dp0 / z
    assert umax[-100:].max() <= umax[:100].max()


def test_max_dt_formula_on_nonuniform_state():
    """max_dt = cfl / max[(|u|+c)/dx a_x + (|v|+c)/dy a_y], a_x = max(alpha_f left, right)/alpha_i."""
    rng = np.random.default_rng(21)
    n, m = 9, 7
    pr = GasParams(nx=n, ny=m, lx=0.9, ly=0.35, bc=("open", "wall", "periodic", "periodic"),
                   cfl=0.7, gamma=1.3)
    W = np.stack([rng.uniform(0.5, 2, (n, m)), rng.uniform(-300, 300, (n, m)),
                  rng.uniform(-300, 300, (n, m)), rng.uniform(0.5e5, 2e5, (n, m))])
    alpha = rng.uniform(0.2, 1.0, (n, m))
    st = GasStepper(pr, alpha_g=alpha)
    ap = np.pad(alpha, 1, mode="edge")                 # open / wall ends along x: copy
    ap[1:-1, 0], ap[1:-1, -1] = alpha[:, -1], alpha[:, 0]    # periodic along y
    ax = np.maximum(ap[:-2, 1:-1] + alpha, ap[2:, 1:-1] + alpha) / (2 * alpha)
    ay = np.maximum(ap[1:-1, :-2] + alpha, ap[1:-1, 2:] + alpha) / (2 * alpha)
    c = np.sqrt(1.3 * W[3] / W[0])
    rate = (np.abs(W[1]) + c) / pr.dx * ax + (np.abs(W[2]) + c) / pr.dy * ay
    assert st.max_dt(conserved(W, alpha, 1.3)) == pytest.approx(0.7 / rate.max(), rel=1e-14)
    assert ax.max() > 1.5                              # the factor matters on this state


def test_not_balanced_without_nozzling_would_move():
    """Control: the same state with a pressure jump does move (the test above can fail)."""
    rng = np.random.default_rng(10)
    pr = GasParams(nx=20, ny=14, lx=0.08, ly=0.056, bc="wall")
    W = _rest(20, 14, rng)
    W[3, :10] *= 1.001
    alpha = rng.uniform(0.3, 1.0, (20, 14))
    U, st = solve_steps(pr, W, 20, 1e-7, alpha_g=alpha)
    assert np.abs(st.primitive(U)[1]).max() > 1e-3


def test_transpose_symmetry():
    """Swapping x and y (and u, v) gives the transposed solution to round-off."""
    rng = np.random.default_rng(11)
    n, m = 16, 12
    W = np.stack([rng.uniform(0.5, 1.5, (n, m)), rng.uniform(-.3, .3, (n, m)),
                  rng.uniform(-.3, .3, (n, m)), rng.uniform(0.5, 1.5, (n, m))])
    alpha = rng.uniform(0.4, 1.0, (n, m))
    up = rng.uniform(-.2, .2, (2, n, m))
    kw = dict(p_far=1.0, rho_far=1.0, limiter="mc")
    a = GasParams(nx=n, ny=m, lx=1.0, ly=0.75, bc=("open", "wall", "symmetry", "open"), **kw)
    b = GasParams(nx=m, ny=n, lx=0.75, ly=1.0, bc=("symmetry", "open", "open", "wall"), **kw)
    ra = _solve(a, W, 0.2, alpha_g=alpha, u_p=up)
    Wt = W[[0, 2, 1, 3]].transpose(0, 2, 1)
    rb = _solve(b, Wt, 0.2, alpha_g=alpha.T, u_p=up[::-1].transpose(0, 2, 1))
    assert ra.n_steps == rb.n_steps
    np.testing.assert_allclose(rb.W[-1][[0, 2, 1, 3]].transpose(0, 2, 1), ra.W[-1], rtol=1e-12,
                               atol=1e-13)


def _pulse_run(bc_right):
    """Right-going acoustic simple wave (amplitude 1e-3) leaving a 1-D tube through its right end."""
    n = 200
    pr = GasParams(nx=n, ny=1, lx=1.0, ly=1.0 / n, bc=("open", bc_right, "open", "open"),
                   p_far=1.0, rho_far=1.0)
    x = pr.x_centres()
    dp = 1e-3 * np.exp(-((x - 0.5) / 0.05) ** 2)
    c = math.sqrt(1.4)
    W = np.zeros((4, n, 1))
    W[3, :, 0] = 1.0 + dp
    W[0, :, 0] = (1.0 + dp) ** (1 / 1.4)            # isentropic
    W[1, :, 0] = dp / c                            # u = dp/(rho c): right-going
    res = _solve(pr, W, 1.0 / c)                   # the pulse has crossed the right end
    return float(np.abs(res.p[-1] - 1.0).max())


def test_open_boundary_lets_waves_leave():
    open_end = _pulse_run("open")
    wall_end = _pulse_run("wall")
    # a wall reflects the pulse (peak ~1e-3 reduced only by dissipation); the open end reflects
    # < 2 % of it (the characteristic condition is exact for linear waves: measured 1.4e-7, 0.014 %)
    assert wall_end > 5e-4
    assert open_end < 0.02 * 1e-3


def test_open_boundary_relaxes_to_far_field():
    pr = GasParams(nx=40, ny=1, lx=0.16, ly=0.004, bc="open")
    W = np.zeros((4, 40, 1))
    W[0], W[3] = 1.18 * 1.2, 1.2e5
    res = _solve(pr, W, 0.01)
    assert np.abs(res.p[-1] - 1e5).max() < 1e-2 * 2e4


def test_point_implicit_drag_is_stable_and_conservative():
    n = 8
    pr = GasParams(nx=n, ny=n, lx=0.032, ly=0.032, bc="periodic")
    W = np.zeros((4, n, n))
    W[0], W[1], W[3] = 1.18, 10.0, 1e5
    beta = np.full((n, n), 1e9)                    # beta dt / (alpha rho) ~ 1e4
    st = GasStepper(pr, beta=beta)
    U0 = conserved(W, np.ones((n, n)), pr.gamma)
    U = st.step(U0, 1e-5, 0.0)
    Wn = st.primitive(U)
    assert np.abs(Wn[1]).max() < 1e-2             # relaxed to u_p = 0
    assert np.sum(U[3]) == pytest.approx(np.sum(U0[3]), rel=1e-13)   # heat, not loss
    assert np.all(Wn[3] > 1e5)


def test_drag_relaxes_toward_particle_velocity_exactly():
    """Uniform gas, uniform u_p, beta constant: backward-Euler relaxation u -> u_p over stages."""
    n = 4
    pr = GasParams(nx=n, ny=n, lx=0.016, ly=0.016, bc="periodic", rk_order=2)
    W = np.zeros((4, n, n))
    W[0], W[3] = 1.0, 1e5
    up = np.zeros((2, n, n))
    up[0] = 2.0
    beta = np.full((n, n), 50.0)
    st = GasStepper(pr, u_p=up, beta=beta)
    U = st.step(conserved(W, np.ones((n, n)), pr.gamma), 0.01, 0.0)
    k = 50.0 * 0.01
    u1 = 2.0 * k / (1 + k)                          # stage 1, backward Euler
    u2 = (0.5 * 0 + 0.5 * u1 + 0.5 * k * 2.0) / (1 + 0.5 * k)
    assert st.primitive(U)[1].mean() == pytest.approx(u2, rel=1e-12)
    # energy: the drag work f_d . u_p stays in the gas.  Stage 1 adds u_p (m u1 - 0); the RK2 average
    # halves it to u_p m u1/2 and stage 2 adds u_p (m u2 - m u1/2): in total u_p m u2 per unit volume
    # (m = alpha rho = 1); the opposite sign of the work would give -u_p m u2.
    E0 = 1e5 / 0.4
    dE = U[3] - E0
    np.testing.assert_allclose(dE, 2.0 * 1.0 * u2, rtol=0, atol=8 * np.finfo(float).eps * E0)


def test_injection_goes_into_the_injection_cell():
    pr = GasParams(nx=9, ny=9, lx=0.036, ly=0.036, bc="wall", Q_E=5.6e4, x_I=0.006, y_I=0.03,
                   r_inj=0.0)
    W = np.zeros((4, 9, 9))
    W[0], W[3] = 1.18, 1e5
    st = GasStepper(pr)
    R = st.rhs(conserved(W, np.ones((9, 9)), pr.gamma), 0.0)
    i, j = pr.injection_cell
    assert (i, j) == (1, 7)
    assert R[0, i, j] * pr.dx * pr.dy == pytest.approx(5.6e4 / pr.h_I, rel=1e-14)
    assert R[3, i, j] * pr.dx * pr.dy == pytest.approx(5.6e4, rel=1e-14)
    R[:, i, j] = 0
    assert np.abs(R).max() == 0.0
    # after t_inj the source is off (rhs decides from t unless told)
    late = GasStepper(GasParams(nx=9, ny=9, lx=0.036, ly=0.036, bc="wall", Q_E=5.6e4, t_inj=1e-3,
                                r_inj=0.0))
    U = conserved(W, np.ones((9, 9)), pr.gamma)
    assert np.abs(late.rhs(U, 1e-3)).max() == 0.0 and late.rhs(U, 0.9e-3)[0].max() > 0
    assert late.rhs(U, 1e-3, inject=True)[0].max() > 0


def test_floors_are_counted_and_reported():
    """Toro's test 2 (two rarefactions, p_min 1.9e-3) with a floor above p_min hits the floor."""
    n = 100
    pr = GasParams(nx=n, ny=1, lx=1.0, ly=0.01, bc="open", p_far=0.4, rho_far=1.0, p_floor=0.05)
    x = pr.x_centres()
    W = np.zeros((4, n, 1))
    W[0], W[3] = 1.0, 0.4
    W[1, :, 0] = np.where(x < 0.5, -2.0, 2.0)
    res = _solve(pr, W, 0.05)
    assert res.n_floor_p > 0 and "floors hit" in res.message
    # its star density is 0.02185 (Toro 2009, table 4.3): a density floor of 0.05 is reached
    dense = _solve(GasParams(nx=n, ny=1, lx=1.0, ly=0.01, bc="open", p_far=0.4, rho_far=1.0,
                             rho_floor=0.05), W, 0.05)
    assert dense.n_floor_rho > 0 and "floors hit: rho" in dense.message
    ok = _solve(GasParams(nx=n, ny=1, lx=1.0, ly=0.01, bc="open", p_far=0.4, rho_far=1.0), W, 0.05)
    assert ok.n_floor_p == 0 and ok.n_floor_rho == 0


def test_result_object_and_output_times():
    pr = GasParams(nx=10, ny=10, lx=0.04, ly=0.04, bc="wall")
    W = np.zeros((4, 10, 10))
    W[0], W[3] = 1.18, 1e5
    W[3, :5] = 2e5
    res = _solve(pr, W, 1e-4, t_eval=[0.0, 3e-5, 7e-5])
    assert res.success and res.status == 0
    np.testing.assert_array_equal(res.t, [0.0, 3e-5, 7e-5, 1e-4])
    assert res.W.shape == (4, 4, 10, 10) and res.T.shape == (4, 10, 10)
    np.testing.assert_allclose(res.T[0, 7], 1e5 / (1.18 * 287.0))
    stopped = _solve(pr, W, 1e-4, callback=lambda st, t, U: t > 2e-5)
    assert stopped.status == 1 and stopped.t[-1] > 2e-5
    short = solve(GasParams(nx=10, ny=10, lx=0.04, ly=0.04, bc="wall", max_steps=3), W, 1e-4)
    assert short.status == -1 and short.n_steps == 3 and not short.success


def test_solve_rejects_bad_state():
    pr = GasParams(nx=4, ny=4)
    with pytest.raises(CavityInputError):
        solve(pr, np.zeros((4, 3, 4)), 1.0)
    W = np.ones((4, 4, 4))
    W[3, 0, 0] = -1
    with pytest.raises(CavityInputError):
        solve(pr, W, 1.0)
    with pytest.raises(CavityInputError):
        solve(pr, np.ones((4, 4, 4)), 1.0, alpha_g=np.zeros((4, 4)))


def test_primitive_conserved_roundtrip():
    rng = np.random.default_rng(5)
    W = np.stack([rng.uniform(.5, 2, (6, 5)), rng.normal(size=(6, 5)), rng.normal(size=(6, 5)),
                  rng.uniform(.5, 2, (6, 5))])
    a = rng.uniform(.3, 1, (6, 5))
    np.testing.assert_allclose(primitive(conserved(W, a, 1.4), a, 1.4), W, rtol=1e-13, atol=1e-15)


def test_energy_nozzling_term_p_grad_alpha_dot_up():
    """Uniform P, u = 0, alpha_g linear in x, uniform u_p = (U, 0): the only residual is the energy
    term P (alpha_{i+1/2} - alpha_{i-1/2})/dx U (face values: neighbour means, the wall faces take the
    wall cell's alpha); the fluxes of a uniform gas at rest cancel exactly."""
    n, m = 10, 3
    pr = GasParams(nx=n, ny=m, lx=0.5, ly=0.15, bc=("wall", "wall", "periodic", "periodic"))
    x = pr.x_centres()
    alpha = np.repeat((0.3 + 1.2 * x)[:, None], m, axis=1)
    W = np.zeros((4, n, m))
    W[0], W[3] = 1.0, 1.0e5           # uniform density: the HLLC star density is rho exactly
    up = np.zeros((2, n, m))
    up[0] = 3.0
    R = GasStepper(pr, alpha_g=alpha, u_p=up).rhs(conserved(W, alpha, pr.gamma), 0.0)
    a = alpha[:, 0]
    af = np.concatenate([[a[0]], 0.5 * (a[:-1] + a[1:]), [a[-1]]])
    expect = 1.0e5 * (af[1:] - af[:-1]) / pr.dx * 3.0
    np.testing.assert_allclose(R[3], np.repeat(expect[:, None], m, axis=1), rtol=1e-13, atol=0)
    assert np.all(R[3, 1:-1] > 0)
    # mass and tangential momentum exactly 0; normal momentum up to the rounding of P_i recovered
    # from alpha P/(gamma-1) (one ulp of P per cell, times alpha_f/dx)
    assert np.all(R[0] == 0.0) and np.all(R[2] == 0.0)
    assert np.abs(R[1]).max() <= 4 * np.finfo(float).eps * 1.0e5 / pr.dx


def test_explicit_drag_sources_enter_rhs_as_given():
    """rhs with f_d = F, q_d = Q minus rhs without them is (0, F, Q): exactly for a gas at rest (whose
    own residual is exactly 0), and to the rounding of the sum for a random state."""
    rng = np.random.default_rng(31)
    n, m = 7, 6
    pr = GasParams(nx=n, ny=m, lx=0.07, ly=0.06, bc=("open", "wall", "symmetry", "open"))
    alpha = rng.choice([0.25, 0.5, 1.0], (n, m))    # powers of 2: alpha (rho, P)/alpha is exact
    F = rng.normal(0.0, 1e4, (2, n, m))
    Q = rng.normal(0.0, 1e6, (n, m))
    plain = GasStepper(pr, alpha_g=alpha)
    forced = GasStepper(pr, alpha_g=alpha, f_d=F, q_d=Q)
    W = np.zeros((4, n, m))
    W[0], W[3] = 1.0, 1e5            # uniform density: the HLLC star density is rho exactly
    U = conserved(W, alpha, pr.gamma)
    assert np.all(plain.rhs(U, 0.0) == 0.0)
    D = forced.rhs(U, 0.0) - plain.rhs(U, 0.0)
    assert np.all(D[0] == 0.0) and np.all(D[1:3] == F) and np.all(D[3] == Q)
    W[0] = rng.uniform(0.5, 2.0, (n, m))
    W[1:3] = rng.uniform(-20, 20, (2, n, m))
    W[3] = rng.uniform(0.9e5, 1.1e5, (n, m))
    U = conserved(W, alpha, pr.gamma)
    R0 = plain.rhs(U, 0.0)
    D = forced.rhs(U, 0.0) - R0
    tol = 4 * np.finfo(float).eps * np.abs(R0).max(axis=(1, 2))
    assert np.all(D[0] == 0.0)
    for k, expect in ((1, F[0]), (2, F[1]), (3, Q)):
        assert np.abs(D[k] - expect).max() <= tol[k]


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_open_ends_pass_uniform_supersonic_flow(sign):
    """u = 2c through open ends (both directions): the ghosts copy the interior, the flow stays
    uniform (to round-off of the flux differences, 1e-12 relative)."""
    n = 40
    pr = GasParams(nx=n, ny=1, lx=1.0, ly=1.0 / n, bc="open", p_far=1.0, rho_far=1.0)
    c = math.sqrt(1.4)
    W = np.zeros((4, n, 1))
    W[0], W[1], W[3] = 1.0, sign * 2.0 * c, 1.0
    res = _solve(pr, W, 0.5)
    Wf = res.W[-1]
    np.testing.assert_allclose(Wf[0], 1.0, rtol=1e-12)
    np.testing.assert_allclose(Wf[1], sign * 2.0 * c, rtol=1e-12)
    np.testing.assert_allclose(Wf[3], 1.0, rtol=1e-12)


def test_open_inflow_takes_far_field_tangential_velocity():
    """Subsonic inflow through open sides: the ghosts carry the far field's tangential velocity,
    which is 0 (the far field is at rest); outflow carries the interior's (documented rule)."""
    from cavitypde.pic.boundary import fill_ghosts

    n, m = 6, 5
    Wp = np.zeros((4, n + 4, m + 4))
    Wp[0], Wp[3] = 1.0, 1.0
    Wp[1, 2:-2, 2:-2] = 0.2                   # flows in through xlo, out through xhi (c = 1.18)
    Wp[2, 2:-2, 2:-2] = 0.3                   # ... and in through ylo, out through yhi
    far = ((1.0, 1.0),) * 4
    fill_ghosts(Wp, ("open",) * 4, far, 1.4)
    assert np.all(Wp[2, :2, 2:-2] == 0.0)     # xlo inflow: v = far-field 0
    assert np.all(Wp[2, -2:, 2:-2] == 0.3)    # xhi outflow: v from the interior
    assert np.all(Wp[1, 2:-2, :2] == 0.0)     # ylo inflow: u = 0
    assert np.all(Wp[1, 2:-2, -2:] == 0.2)    # yhi outflow: u from the interior
    assert np.all(Wp[1, :2, 2:-2] > 0) and np.all(Wp[2, 2:-2, :2] > 0)   # normal velocity inward
