"""Fixed granular ring (issue 11, 'First'): exact reference, alpha_g edges, smooth injection."""

import math

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.pic.gas import GasStepper, conserved, cosine_bell_weights, steady_jump
from cavitypde.pic.params import GasParams
from cavitypde.porous.exact import Medium, ergun_local_flux, steady_profile
from cavitypde.verify import fixed_ring as fr

EPS = np.finfo(float).eps


@pytest.mark.parametrize("d_p", sorted(fr.CASES))
def test_reference_is_the_porous_ergun_local_law(d_p):
    """The closed form of the verification equals porous.exact's ergun-local solution."""
    ratio = fr.CASES[d_p]
    med = Medium(d_p=d_p, alpha_g=fr.ALPHA, mu=fr.MU, P0=fr.P0, rho_g0=fr.RHO0)
    m = fr.flux_for(d_p, ratio)
    assert m == pytest.approx(float(ergun_local_flux(fr.R, fr.R_M, ratio * fr.P0, med)), rel=1e-13)
    assert fr.cavity_pressure(m, d_p) == pytest.approx(ratio * fr.P0, rel=1e-14)
    r = np.linspace(fr.R, fr.R_M, 7)
    np.testing.assert_allclose(fr.exact_profile(r, m, d_p),
                               steady_profile(r, fr.R, fr.R_M, ratio * fr.P0, med, "ergun-local"),
                               rtol=1e-13)


def test_steady_jump_keeps_the_invariants_and_is_the_identity_at_rest():
    rng = np.random.default_rng(3)
    k = 200
    W = np.vstack([rng.uniform(0.5, 3, k), rng.uniform(-60, 60, k), rng.uniform(-20, 20, k),
                   rng.uniform(5e4, 3e5, k)])
    ratio = rng.uniform(0.4, 2.5, k)
    g = 1.4
    Ws, ok = steady_jump(W, ratio, g)
    assert ok.all()
    np.testing.assert_allclose(Ws[0] * Ws[1], ratio * W[0] * W[1], rtol=1e-13)   # alpha rho u_n
    np.testing.assert_allclose(Ws[3] / Ws[0] ** g, W[3] / W[0] ** g, rtol=1e-13)  # entropy
    H = lambda w: g / (g - 1) * w[3] / w[0] + 0.5 * (w[1] ** 2 + w[2] ** 2)
    np.testing.assert_allclose(H(Ws), H(W), rtol=1e-13)
    np.testing.assert_array_equal(Ws[2], W[2])
    back, ok2 = steady_jump(Ws, 1.0 / ratio, g)
    np.testing.assert_allclose(back, W, rtol=1e-12)
    W0 = W.copy()
    W0[1] = 0.0
    Ws0, ok0 = steady_jump(W0, ratio, g)
    assert ok0.all() and np.array_equal(Ws0, W0)
    # a jump that would choke the flow has no subsonic solution: reported, not used
    c = np.sqrt(g * W[3] / W[0])
    Wc = W.copy()
    Wc[1] = 0.9 * c
    assert not steady_jump(Wc, np.full(k, 2.0), g)[1].any()


def test_alpha_edges_cost_the_right_pressure_drop_radial():
    """1-D radial form, d_p = 1 mm, P_c/P0 = 2 (the fastest flow), 6.7 / 3.3 / 1.7 mm cells: within
    2 % from 3.3 mm on and converging (at least first order above the floor); the first scheme
    (plain faces, cell drag) loses 17 % at 4 mm and 6 % at 2 mm cells at the two edges."""
    e = {n: fr.radial_run(n, 1e-3, 2.0) for n in (3, 6, 12)}
    old = fr.radial_run(6, 1e-3, 2.0, porosity_jump="plain", drag_scheme="cell")
    for r in list(e.values()) + [old]:
        assert r["status"] == 0 and r["floors"] == 0
    assert abs(e[6]["error"]) < fr.TOL and abs(e[12]["error"]) < fr.TOL
    for a, b in ((3, 6), (6, 12)):
        assert abs(e[b]["error"]) <= 0.5**fr.ORDER_MIN * abs(e[a]["error"]) + fr.FLOOR
    assert abs(old["error"]) > 5 * abs(e[6]["error"]) and abs(old["error"]) > 0.05


@pytest.mark.parametrize("n, x_I, y_I", [(20, 0.04, 0.04), (21, 0.04, 0.04), (33, 0.031, 0.047),
                                         (20, 0.002, 0.04)])
def test_injection_kernel_rates_exact_on_any_grid(n, x_I, y_I):
    """Mass and energy rates Q_E/h_I and Q_E to round-off, also off-centre and cut by a wall."""
    pr = GasParams(nx=n, ny=n, lx=0.08, ly=0.08, bc="wall", Q_E=5.6e4, x_I=x_I, y_I=y_I,
                   r_inj=4e-3)
    st = GasStepper(pr)
    W = np.zeros((4, n, n))
    W[0], W[3] = 1.18, 1e5
    R = st.rhs(conserved(W, np.ones((n, n)), 1.4), 0.0)
    a = pr.dx * pr.dy
    assert abs(R[0].sum() * a - 5.6e4 / pr.h_I) <= 50 * EPS * 5.6e4 / pr.h_I
    assert abs(R[3].sum() * a - 5.6e4) <= 50 * EPS * 5.6e4
    assert np.count_nonzero(R[0]) > 1


def test_injection_kernel_does_not_sharpen_with_the_grid():
    """The spread <d^2> of the source converges to the bell's a^2 (1/3 - 2/pi^2)/(1/2 - 2/pi^2)
    under refinement (2nd order); the single cell (r_inj = 0) shrinks as h^2/6."""
    a = 4e-3
    exact = a * a * (1.0 / 3.0 - 2.0 / math.pi**2) / (0.5 - 2.0 / math.pi**2) / 1.0
    # <d^2> of the bell: int k d^2 2 pi d dd / int k 2 pi d dd; int_0^a (1+cos(pi d/a))/2 d^3 dd
    # = a^4 (1/8 + 3/pi^2 ... ) evaluated numerically below for the reference
    d = np.linspace(0.0, a, 200001)
    k = 0.5 * (1 + np.cos(np.pi * d / a))
    exact = np.trapezoid(k * d**3, d) / np.trapezoid(k * d, d)
    errs = []
    for n in (21, 41, 81):
        pr = GasParams(nx=n, ny=n, lx=0.04, ly=0.04, bc="open", r_inj=a)
        x = pr.x_centres() - pr.x_I
        w = cosine_bell_weights(pr.x_centres(), pr.y_centres(), pr.x_I, pr.y_I, pr.dx, pr.dy, a)
        w /= w.sum()
        X, Y = np.meshgrid(x, x, indexing="ij")
        errs.append(abs(np.sum(w * (X**2 + Y**2)) - exact) / exact)
    assert errs[-1] < 0.02 and errs[2] < errs[1] < errs[0]
    single = GasParams(nx=41, ny=41, lx=0.04, ly=0.04, r_inj=0.0, Q_E=1.0)
    st = GasStepper(single)
    assert np.count_nonzero(st.injection_w) == 1


def test_two_d_ring_is_symmetric_to_roundoff():
    """2-D ring, d_p = 1 mm, P_c/P0 = 2, 0.2 ms with the 4 mm kernel: the pressure field is 4-fold
    symmetric (both mirrors and the transpose) to round-off."""
    pl = fr.planar_run(24, 1e-3, 2.0, t_end=2e-4)
    assert pl["status"] == 0 and pl["floors"] == 0
    assert pl["symmetry"] <= 1e-12


def test_smooth_source_has_no_jets():
    """The near field of the source (the ring's flux at P_c/P0 = 2 into free gas, 0.1 ms): with the
    4 mm bell the max Mach number converges (2 mm -> 1 mm cells) below the source-flow bound; the
    single-cell source's jets get faster as the cell shrinks."""
    d_p, ratio = 1e-3, 2.0
    k20, _ = fr.source_mach(20, d_p, ratio)
    k40, _ = fr.source_mach(40, d_p, ratio)
    s20, _ = fr.source_mach(20, d_p, ratio, r_inj=0.0)
    s40, _ = fr.source_mach(40, d_p, ratio, r_inj=0.0)
    bound = fr.MACH_FACTOR * fr.mach_source(d_p, ratio)
    assert k40 <= bound and k20 <= bound
    assert abs(k40 - k20) < 0.2 * k40
    assert s40 > 1.3 * s20 and s40 > 1.5 * k40


def test_bad_injection_and_scheme_parameters_are_one_line_errors():
    for kw in ({"r_inj": -1e-3}, {"r_inj": 1.0}, {"r_inj": math.nan}, {"r_inj": True},
               {"porosity_jump": "x"},
               {"drag_scheme": "x"}):
        with pytest.raises(CavityInputError) as e:
            GasParams(nx=8, ny=8, lx=0.1, ly=0.1, **kw)
        assert "\n" not in str(e.value) and next(iter(kw)) in str(e.value)
    st = GasStepper(GasParams(nx=8, ny=8, lx=0.1, ly=0.1))
    with pytest.raises(CavityInputError):
        st.set_injection_weights(-np.ones((8, 8)))


@pytest.mark.parametrize("rk", [2, 3])
def test_steady_jump_momentum_source_is_reported_per_step(rk):
    """Periodic tube, alpha_g with jumps, gas in motion, porosity_jump = steady: the gas momentum
    change of a step is dt sum(P_step (alpha_{i+1/2} - alpha_{i-1/2})/dx + D_step) dx dy to round-off
    (what an exact exchange with the particles has to give back)."""
    n = 40
    pr = GasParams(nx=n, ny=1, lx=1.0, ly=1.0 / n, bc="periodic", porosity_jump="steady",
                   rk_order=rk)
    x = pr.x_centres()
    alpha = np.where((x > 0.3) & (x < 0.6), 0.4, 1.0)[:, None]
    W = np.zeros((4, n, 1))
    W[0] = 1.2 + 0.1 * np.sin(2 * np.pi * x)[:, None]
    W[1] = 20.0 / alpha
    W[3] = 1e5 * (1 + 0.01 * np.cos(2 * np.pi * x))[:, None]
    st = GasStepper(pr, alpha_g=alpha, u_p=np.zeros((2, n, 1)))
    U = conserved(W, alpha, pr.gamma)
    dt = st.max_dt(U)
    U2 = st.step(U, dt, 0.0)
    assert st.D_step is not None and np.abs(st.D_step[0]).max() > 0
    dmom = (U2[1].sum() - U[1].sum()) * pr.dx * pr.dy
    source = dt * np.sum(st.P_step * st.dax + st.D_step[0]) * pr.dx * pr.dy
    scale = dt * np.sum(np.abs(st.P_step * st.dax)) * pr.dx * pr.dy
    assert abs(dmom - source) <= 1e-12 * scale
    plain = GasStepper(GasParams(nx=n, ny=1, lx=1.0, ly=1.0 / n, bc="periodic"), alpha_g=alpha)
    plain.step(U, dt, 0.0)
    assert plain.D_step is None


@pytest.mark.parametrize("beta", [1e5, 1e7, 1e9])
def test_balanced_drag_is_stable_for_stiff_drag(beta):
    """Random alpha_g 0.4 / 1 (jumps everywhere), gas moving at 10 m/s through fixed particles,
    beta dt/(alpha rho) from 0.35 to 3.5e3: both edge treatments on, 300 steps, the gas comes to
    rest (without the bound |u_f - u| <= |u - u_p|/2 it ran away to 1.8e3 m/s at 3.5e1)."""
    n = 16
    pr = GasParams(nx=n, ny=n, lx=0.064, ly=0.064, bc="periodic", drag_scheme="balanced",
                   porosity_jump="steady")
    rng = np.random.default_rng(1)
    alpha = np.where(rng.uniform(size=(n, n)) < 0.5, 0.4, 1.0)
    W = np.zeros((4, n, n))
    W[0], W[1], W[2] = 1.18, 10 + rng.normal(size=(n, n)), rng.normal(size=(n, n))
    W[3] = 1e5 * (1 + 0.01 * rng.normal(size=(n, n)))
    st = GasStepper(pr, alpha_g=alpha, beta=np.full((n, n), beta), u_p=np.zeros((2, n, n)))
    U = conserved(W, alpha, 1.4)
    for _ in range(300):
        U = st.step(U, st.max_dt(U), 0.0)
    Wn = st.primitive(U)
    assert np.all(np.isfinite(Wn)) and np.abs(Wn[1:3]).max() < 0.1


def test_run_rejects_too_few_cells():
    with pytest.raises(CavityInputError) as e:
        fr.run(cells=5)
    assert "--cells" in str(e.value) and "\n" not in str(e.value)


def test_balanced_reconstruction_with_explicit_drag():
    """The parcel coupling passes its drag as explicit f_d: the drag-balanced pressure
    reconstruction takes f_d/alpha as the slope.  1-D radial ring, d_p = 1 mm, 3.3 mm cells, drag
    -beta u given as f_d each step: the error of the overpressure shrinks against the plain
    reconstruction (the face-velocity part needs beta and is not used)."""
    errs = {}
    for ds in ("cell", "balanced"):
        errs[ds] = abs(_explicit_drag_ring(6, 1e-3, 2.0, ds))
    assert errs["balanced"] < 0.7 * errs["cell"]


def _explicit_drag_ring(cells, d_p, ratio, drag_scheme):
    from cavitypde.pic.drag import ergun_beta

    ref = fr.radial_run(cells, d_p, ratio, t_end=1e-9)        # geometry and start, no time
    h = fr.R / cells
    n = 4 * cells
    r = (np.arange(n) + 0.5) * h
    m = fr.flux_for(d_p, ratio)
    pr = GasParams(nx=n, ny=1, lx=n * h, ly=h, bc=("symmetry", "open", "symmetry", "symmetry"),
                   Q_E=2 * math.pi * m * fr.H_I * h / (2 * math.pi), x_I=0.5 * h, y_I=0.5 * h,
                   r_inj=0.0, cfl=0.8, porosity_jump="steady", drag_scheme=drag_scheme)
    ring = (r > fr.R) & (r < fr.R_M)
    ag = np.where(ring, fr.ALPHA, 1.0)
    agf = np.ones(n + 1)
    agf[1:-1] = 0.5 * (ag[1:] + ag[:-1])
    rf = np.arange(n + 1) * h
    alpha = (r * ag)[:, None]
    st = GasStepper(pr, alpha_g=alpha, alpha_faces=((rf * agf)[:, None], np.repeat(alpha, 2, axis=1)))
    st.set_injection_weights(fr.bell_annulus(rf[:-1], rf[1:], fr.R_INJ)[:, None])
    W = np.zeros((4, n, 1))
    W[3, :, 0] = ref["p"]
    W[0, :, 0] = ref["p"] / fr.RGT
    W[1, :, 0] = np.where(r > fr.R_INJ, m / (r * ag * W[0, :, 0]), 0.0)
    U = conserved(W, alpha, 1.4)
    t, t_end = 0.0, 3 * fr.relaxation_time(d_p, ratio)
    zero = np.zeros((2, n, 1))
    while t < t_end:
        Wn = st.primitive(U)
        b = np.where(ring[:, None], r[:, None] * ergun_beta(fr.ALPHA, Wn[0], Wn[1], d_p, fr.MU), 0.0)
        fd = np.zeros((2, n, 1))
        fd[0] = -b * Wn[1]
        st.set_coupling(u_p=zero, f_d=fd)
        dt = min(st.max_dt(U), t_end - t)
        U = st.step(U, dt, t)
        t += dt
    Wn = st.primitive(U)[:, :, 0]
    ps = Wn[3] + 0.5 * Wn[0] * Wn[1] ** 2
    sel_c = (r >= 0.25 * fr.R) & (r <= 0.75 * fr.R)
    sel_o = (r >= fr.R_M) & (r <= fr.R_M + 5e-3)
    pc = np.sum(ps[sel_c] * r[sel_c]) / np.sum(r[sel_c])
    po = np.sum(ps[sel_o] * r[sel_o]) / np.sum(r[sel_o])
    ex = fr.inertial_cavity_pressure(m, d_p, po)
    return (pc - ex) / (ex - po)
