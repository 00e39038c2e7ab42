"""The loop kernels of the gas right-hand side (pic/_compiled_gas.py) against the numpy oracle.

The loops are the compiled kernels when numba is installed, else the same functions run as plain
Python (CI): both must reproduce the numpy formulation of :meth:`GasStepper.rhs` (and of the floors
and the solid-side source) to round-off, 1e-12 of each field's scale, on the rhs and over a few
Runge-Kutta steps.  The grids are small (12 x 10) for the plain-Python loops to stay fast.
"""

from __future__ import annotations

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.pic import _compiled_gas, drag
from cavitypde.pic.coupling import edge_beta
from cavitypde.pic.gas import GasStepper, conserved
from cavitypde.pic.params import GasParams

LOOPS = "compiled" if _compiled_gas.AVAILABLE else "loops"
RTOL = 1e-12
P0, RHO0 = 1.0e5, 1.2


def assert_close(a, b, what):
    """max |a - b| <= RTOL x max |b| per leading component (the field's scale)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    a2 = a.reshape(a.shape[0], -1) if a.ndim > 1 else a[None]
    b2 = b.reshape(b.shape[0], -1) if b.ndim > 1 else b[None]
    for k in range(a2.shape[0]):
        scale = np.max(np.abs(b2[k]))
        err = np.max(np.abs(a2[k] - b2[k]))
        assert err <= RTOL * scale or (scale == 0 and err == 0), (what, k, err, scale)


def flow(nx, ny, seed, amp=1.0):
    """A seeded, non-smooth state: pressure and density jumps, velocities up to ~0.3 c (x amp)."""
    rng = np.random.default_rng(seed)
    W = np.empty((4, nx, ny))
    W[0] = RHO0 * (1.0 + 0.5 * rng.random((nx, ny)))
    W[1] = amp * 100.0 * rng.standard_normal((nx, ny))
    W[2] = amp * 100.0 * rng.standard_normal((nx, ny))
    W[3] = P0 * (1.0 + 0.8 * rng.random((nx, ny)))
    W[3, nx // 2:, :ny // 3] *= 3.0            # a strong pressure jump
    return W


def ring_alpha(nx, ny):
    """alpha_g = 1 with a packed block (0.4), a cut edge (0.7) and an isolated cell (0.55)."""
    a = np.ones((nx, ny))
    a[3:8, 2:7] = 0.4
    a[2, 2:7] = 0.7
    a[8, 3:6] = 0.85
    a[10, 8] = 0.55
    return a


def pair(params, **coupling):
    """The same stepper twice: numpy oracle and loop kernels."""
    sn = GasStepper(params, **coupling)
    sn.kernel = "numpy"
    sl = GasStepper(params, **coupling)
    sl.kernel = LOOPS
    return sn, sl


def compare_rhs(sn, sl, U, t=0.0):
    dn, dl = sn.max_dt(U), sl.max_dt(U)
    assert abs(dl - dn) <= RTOL * dn, "max_dt"
    Rn = sn.rhs(U, t)
    Rl = sl.rhs(U, t)
    assert_close(Rl, Rn, "rhs")
    assert_close(sl.Wp[:, 2:-2, 2:-2], sn.Wp[:, 2:-2, 2:-2], "primitive")
    assert_close(sl._rhs_acc, sn._rhs_acc, "boundary and exchange rates")
    for name in ("D_rhs", "E_rhs"):
        a, b = getattr(sl, name), getattr(sn, name)
        assert (a is None) == (b is None), name
        if b is not None:
            assert_close(a, b, name)
    return Rn


def compare_steps(sn, sl, U, n, dt):
    Un = Ul = U
    t = 0.0
    for _ in range(n):
        Un = sn.step(Un, dt, t)
        Ul = sl.step(Ul, dt, t)
        t += dt
        assert_close(Ul, Un, "state after a step")
        assert_close(sl.P_step, sn.P_step, "P_step")
        for name in ("D_step", "E_step"):
            a, b = getattr(sl, name), getattr(sn, name)
            assert (a is None) == (b is None), name
            if b is not None:
                assert_close(a, b, name)
    bn, bl = sn.budget, sl.budget
    for k in bn:
        assert abs(bl[k] - bn[k]) <= RTOL * max(abs(bn[k]), 1e-300) or bn[k] == bl[k] == 0, k
    assert (sl.n_floor_rho, sl.n_floor_p) == (sn.n_floor_rho, sn.n_floor_p)
    return Un


@pytest.mark.parametrize("limiter,bc,rk", [
    ("minmod", ("open", "wall", "symmetry", "open"), 2),
    ("vanleer", ("wall", "open", "open", "wall"), 3),
    ("mc", ("periodic", "periodic", "open", "symmetry"), 2),
])
def test_gas_only_open_and_wall_sides(limiter, bc, rk):
    """A 2-D gas-only problem with open, wall, symmetry and periodic sides, the three limiters and
    a smooth injection: rhs and three RK steps agree with numpy."""
    nx, ny = 12, 10
    pr = GasParams(nx=nx, ny=ny, lx=0.048, ly=0.04, bc=bc, limiter=limiter, rk_order=rk,
                   p_far=P0, rho_far=RHO0, Q_E=5.0e4, r_inj=6e-3)
    sn, sl = pair(pr)
    U = conserved(flow(nx, ny, 1), sn.alpha, pr.gamma)
    R = compare_rhs(sn, sl, U)
    assert np.max(np.abs(R)) > 0
    dt = 0.5 * sn.max_dt(U)
    compare_steps(sn, sl, U, 3, dt)


def test_open_side_supersonic_and_inflow_ghosts():
    """Open sides with inflow, outflow and supersonic cells next to them (each branch of the open
    ghost state), and 1-D grids along x and along y (one inactive axis)."""
    nx, ny = 12, 10
    W = flow(nx, ny, 2)
    W[1, 0, :5] = -600.0          # supersonic outflow through xlo
    W[1, 0, 5:] = 50.0            # subsonic inflow through xlo
    W[1, -1, :4] = -700.0         # supersonic inflow through xhi
    W[2, :, -1] = 30.0            # subsonic outflow through yhi
    pr = GasParams(nx=nx, ny=ny, lx=0.048, ly=0.04, bc="open", p_far=1.3 * P0, rho_far=RHO0)
    sn, sl = pair(pr)
    compare_rhs(sn, sl, conserved(W, sn.alpha, pr.gamma))
    p1 = GasParams(nx=nx, ny=1, lx=0.048, ly=0.004, bc=("open", "wall", "open", "open"),
                   p_far=P0, rho_far=RHO0)
    sn, sl = pair(p1)
    U = conserved(W[:, :, :1].copy(), sn.alpha, p1.gamma)
    compare_rhs(sn, sl, U)
    compare_steps(sn, sl, U, 2, 0.5 * sn.max_dt(U))
    p2 = GasParams(nx=1, ny=ny, lx=0.004, ly=0.04, bc=("open", "open", "symmetry", "open"),
                   p_far=P0, rho_far=RHO0)
    sn, sl = pair(p2)
    U = conserved(W[:, :1, :].copy(), sn.alpha, p2.gamma)
    compare_rhs(sn, sl, U)
    compare_steps(sn, sl, U, 2, 0.5 * sn.max_dt(U))


def coupled_fields(pr, alpha, W, seed):
    """u_p, and the series edge drag f_d = -beta (u - u_p), q_d = f_d . u_p of the coupling."""
    rng = np.random.default_rng(seed)
    nx, ny = alpha.shape
    up = np.where(alpha < 1.0, 1.0, 0.0) * 5.0 * rng.standard_normal((2, nx, ny))
    a_s = 1.0 - alpha
    slip = np.hypot(W[1] - up[0], W[2] - up[1])
    d_p, mu = 2e-4, 1.8e-5
    local = drag.blended_beta(alpha, W[0], slip, d_p, mu)
    beta = edge_beta(local, alpha, a_s, W[0], slip, d_p, mu, 0.4, pr.bc)
    assert np.any(beta > local)                 # the series law is in force on some edge cells
    beta = np.where(a_s > 0, beta, 0.0)
    f_d = -beta * (W[1:3] - up)
    q_d = f_d[0] * up[0] + f_d[1] * up[1]
    return up, f_d, q_d, beta


@pytest.mark.parametrize("bc", [("open", "wall", "wall", "open"),
                                ("periodic", "periodic", "symmetry", "open")])
def test_coupled_edges_steady_jump_balanced(bc):
    """The coupled set-up: alpha_g jumps with porosity_jump = "steady", drag_scheme = "balanced",
    the series edge drag given as f_d, q_d, u_p, smooth injection, the solid-side jump force and no
    nozzling energy (as the coupled stepper runs it): rhs and RK steps agree with numpy."""
    nx, ny = 12, 10
    pr = GasParams(nx=nx, ny=ny, lx=0.048, ly=0.04, bc=bc, p_far=P0, rho_far=RHO0,
                   porosity_jump="steady", drag_scheme="balanced", Q_E=5.0e4, r_inj=6e-3,
                   x_I=0.02, y_I=0.021)
    alpha = ring_alpha(nx, ny)
    W = flow(nx, ny, 3, amp=0.3)
    up, f_d, q_d, beta = coupled_fields(pr, alpha, W, 4)
    sn, sl = pair(pr, alpha_g=alpha, u_p=up, f_d=f_d, q_d=q_d)
    for s in (sn, sl):
        s.solid_jump_force = True
        s.nozzling_energy = False
    U = conserved(W, alpha, pr.gamma)
    compare_rhs(sn, sl, U)
    # the jump corrections are active on faces of both axes and not all zero
    assert np.count_nonzero(sn.D_rhs[0]) and np.count_nonzero(sn.D_rhs[1])
    dt = 0.5 * sn.max_dt(U)
    compare_steps(sn, sl, U, 3, dt)


def test_two_threads_agree_with_numpy():
    """threads = 2 (the x and the y faces swept at once) on the coupled set-up with jumps."""
    nx, ny = 12, 10
    pr = GasParams(nx=nx, ny=ny, lx=0.048, ly=0.04, bc=("open", "wall", "periodic", "periodic"),
                   p_far=P0, rho_far=RHO0, porosity_jump="steady", drag_scheme="balanced",
                   limiter="vanleer", Q_E=5.0e4)
    alpha = ring_alpha(nx, ny)
    W = flow(nx, ny, 9, amp=0.3)
    up, f_d, q_d, beta = coupled_fields(pr, alpha, W, 10)
    sn, sl = pair(pr, alpha_g=alpha, u_p=up, f_d=f_d, q_d=q_d)
    sl.threads = 2
    for s in (sn, sl):
        s.solid_jump_force = True
    U = conserved(W, alpha, pr.gamma)
    compare_rhs(sn, sl, U)
    compare_steps(sn, sl, U, 2, 0.5 * sn.max_dt(U))


def test_beta_drag_balanced_with_nozzling_energy():
    """The point-implicit beta drag with the balanced face drag, the nozzling energy and RK3."""
    nx, ny = 12, 10
    pr = GasParams(nx=nx, ny=ny, lx=0.048, ly=0.04, bc=("open", "open", "wall", "open"),
                   p_far=P0, rho_far=RHO0, porosity_jump="steady", drag_scheme="balanced",
                   rk_order=3)
    alpha = ring_alpha(nx, ny)
    W = flow(nx, ny, 5, amp=0.3)
    up, f_d, q_d, beta = coupled_fields(pr, alpha, W, 6)
    sn, sl = pair(pr, alpha_g=alpha, u_p=up, beta=beta)
    U = conserved(W, alpha, pr.gamma)
    compare_rhs(sn, sl, U)
    compare_steps(sn, sl, U, 2, 0.5 * sn.max_dt(U))


def test_at_rest_stays_at_rest():
    """Gas at rest at uniform pressure over alpha_g jumps (steady jumps, balanced scheme): the
    loops keep the well-balanced property of the numpy form: momentum residual a few eps P/dx (the
    nozzling P (alpha_+ - alpha_-) against the flux difference), mass and energy a few eps c U/dx."""
    nx, ny = 12, 10
    pr = GasParams(nx=nx, ny=ny, lx=0.048, ly=0.04, bc=("open", "wall", "periodic", "periodic"),
                   p_far=P0, rho_far=RHO0, porosity_jump="steady", drag_scheme="balanced")
    alpha = ring_alpha(nx, ny)
    W = np.zeros((4, nx, ny))
    W[0] = RHO0 * (1 + np.random.default_rng(7).random((nx, ny)))
    W[3] = P0
    sn, sl = pair(pr, alpha_g=alpha)
    U = conserved(W, alpha, pr.gamma)
    Rl = compare_rhs(sl, sn, U)
    eps = np.finfo(float).eps
    assert np.max(np.abs(Rl[1:3])) <= 8 * eps * P0 / pr.dx
    # mass and energy: one rounding of the star density per face, times the wave speed c
    c = np.sqrt(pr.gamma * P0 / W[0].min())
    assert np.max(np.abs(Rl[0])) <= 8 * eps * c * W[0].max() / pr.dx
    assert np.max(np.abs(Rl[3])) <= 8 * eps * c * (P0 / (pr.gamma - 1)) / pr.dx


def test_floors_counted_like_numpy():
    """Density and pressure floors hit by the loop form: same counts and budget as numpy."""
    nx, ny = 12, 10
    pr = GasParams(nx=nx, ny=ny, lx=0.048, ly=0.04, bc="open", p_far=P0, rho_far=RHO0,
                   rho_floor=0.5, p_floor=2.0e4)
    W = flow(nx, ny, 8)
    W[0, 4:6, 4:6] = 0.4
    W[3, 7:9, 2:4] = 1.5e4
    sn, sl = pair(pr)
    U = conserved(W, sn.alpha, pr.gamma)
    Un = U.copy()
    Ul = U.copy()
    sn._floors(Un, 1.0)
    sl._floors(Ul, 1.0)
    assert sn.n_floor_rho == sl.n_floor_rho == 4 and sn.n_floor_p == sl.n_floor_p >= 4
    assert_close(Ul, Un, "floored state")
    assert_close(sl._post, sn._post, "floor budget")


def test_kernel_setting_and_env(monkeypatch):
    """CAVITYPDE_NO_NUMBA=1 (and CAVITYPDE_GAS_NUMPY=1) select numpy by default; bad settings of
    the kernel and of CAVITYPDE_THREADS (shared with the particle kernels) are refused in one line."""
    pr = GasParams(nx=4, ny=3, lx=0.016, ly=0.012)
    st = GasStepper(pr)
    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1")
    assert st._loops() is None
    monkeypatch.delenv("CAVITYPDE_NO_NUMBA")
    assert (st._loops() is not None) == _compiled_gas.AVAILABLE
    monkeypatch.setenv("CAVITYPDE_GAS_NUMPY", "1")           # the gas alone on numpy
    assert st._loops() is None
    monkeypatch.delenv("CAVITYPDE_GAS_NUMPY")
    st.kernel = "loops"
    assert st._loops()[0] is _compiled_gas.flux_kernel
    st.kernel = "fast"
    with pytest.raises(CavityInputError, match="kernel"):
        st._loops()
    monkeypatch.setenv("CAVITYPDE_THREADS", "two")
    with pytest.raises(CavityInputError, match="CAVITYPDE_THREADS"):
        st._n_threads()
    monkeypatch.setenv("CAVITYPDE_THREADS", "1")
    assert st._n_threads() == 1
    monkeypatch.setenv("CAVITYPDE_THREADS", "4")
    assert st._n_threads() == 2                               # the gas uses at most the x and the y sweeps
    st.threads = 3
    with pytest.raises(CavityInputError, match="threads"):
        st._n_threads()


@pytest.mark.parametrize("bc", [("open", "wall", "wall", "open"),
                                ("periodic", "periodic", "symmetry", "open"),
                                ("wall", "open", "periodic", "periodic")])
@pytest.mark.parametrize("shape", [(12, 10), (12, 1), (1, 10)])
def test_set_coupling_kernel_equals_numpy(bc, shape):
    """GasStepper.set_coupling of a new alpha_g by the one-pass loop kernel (plain Python, and
    compiled when numba is installed) against its numpy formulation: face alpha, dax/day, the CFL
    factors and the steady-jump faces (values and masks, per axis, None where there is none) equal
    bit for bit (the same operations), for steady and plain porosity jumps, 2-D and 1-D grids,
    across every kind of side; an alpha_g not > 0 or not finite is refused alike, keeping the state."""
    nx, ny = shape
    alpha = ring_alpha(12, 10)[:nx, :ny].copy() if nx > 1 and ny > 1 else \
        np.where(np.arange(max(nx, ny)) % 4 == 1, 0.4, 1.0).reshape(nx, ny)
    for jump in ("steady", "plain"):
        pr = GasParams(nx=nx, ny=ny, lx=0.004 * nx, ly=0.004 * ny, bc=bc, porosity_jump=jump)
        ref = GasStepper(pr)
        ref.kernel = "numpy"
        ref.set_coupling(alpha_g=alpha)
        forms = ["loops"] + (["compiled"] if _compiled_gas.AVAILABLE else [])
        for form in forms:
            st = GasStepper(pr)
            st.kernel = form
            st.set_coupling(alpha_g=alpha)
            for name in ("alpha", "afx", "afy", "dax", "day", "cfl_x", "cfl_y"):
                a, b = getattr(st, name), getattr(ref, name)
                assert np.shape(a) == np.shape(b), name
                np.testing.assert_array_equal(a, b, err_msg=name)
            for axis in (0, 1):
                ja, jb = st._jumps[axis], ref._jumps[axis]
                assert (ja is None) == (jb is None), (jump, axis)
                if jb is not None:
                    for u, z in zip(ja, jb):
                        assert u.dtype == z.dtype and u.shape == z.shape
                        np.testing.assert_array_equal(u, z)
            if jump == "steady" and nx > 1:
                assert st._jumps[0] is not None                   # the problem has jumps
            for bad in (0.0, -0.1, np.nan, np.inf):
                a = alpha.copy()
                a.flat[3] = bad
                with pytest.raises(CavityInputError, match=r"^alpha_g is out of range"):
                    st.set_coupling(alpha_g=a)
                np.testing.assert_array_equal(st.afx, ref.afx)
            with pytest.raises(CavityInputError, match="alpha_g has shape"):
                st.set_coupling(alpha_g=np.ones((nx + 1, ny)))
