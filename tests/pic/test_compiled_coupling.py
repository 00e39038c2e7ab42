"""The fused loop kernels of the coupled step (pic/_compiled_coupling.py) against the numpy
formulation of CoupledStepper.step, their oracle (issue 10: "the numba kernels equal the numpy
oracle to 1e-12").

Without numba the loop kernels run as plain Python (the form CI tests); with numba the compiled
forms are tested too.  The oracle is the whole numpy path (``CAVITYPDE_NO_NUMBA=1``: the DEM and
the mapping in numpy as well).  Tolerance 1e-12 of each quantity's scale: the two forms apply the
same formulas, and differ only by the order of the floating-point sums (round-off, ~1e-16 relative
per operation, amplified by the steps and by the cancellations of the energy corrections, which
are therefore measured against their gross magnitudes).
"""

import numpy as np
import pytest

from cavitypde.pic import _compiled
from cavitypde.pic import _compiled_coupling as CC
from cavitypde.pic.coupling import CoupledStepper, edge_beta, exchange_pairs
from cavitypde.pic.dem import DEMParams
from cavitypde.pic.drag import blended_beta
from cavitypde.pic.mapping import Grid, pressure_gradient
from cavitypde.pic.params import GasParams
from cavitypde.pic.parcels import ParcelParams, Parcels

TOL = 1e-12
H = 4e-3                                    # gas cell [m]


def _problem(bc, two_way=True, alpha_g_min=None):
    """A packed block of overlapping parcels against the x-low side (contacts, walls), its edge
    smeared over the grid (steady jumps, series edge drag), in gas with a pressure gradient and a
    flow towards the x-high side, and two fast parcels about to leave through it (removal when it
    is open)."""
    nx, ny = 12, 8
    gp = GasParams(nx=nx, ny=ny, lx=nx * H, ly=ny * H, bc=bc)
    r = 1e-3
    rng = np.random.default_rng(3)
    i, j = np.meshgrid(np.arange(8), np.arange(15), indexing="ij")
    x = np.column_stack([(i.ravel() + 0.5 + 0.5 * (j.ravel() % 2)) * 2 * r * 0.99,
                         (j.ravel() + 0.5) * 2 * r * 0.99 * np.sqrt(3) / 2])
    x = np.vstack([x, [[nx * H - 0.02e-3, 0.3 * ny * H], [nx * H - 0.5e-3, 0.7 * ny * H]]])
    v = rng.normal(0.0, 0.05, (len(x), 2))
    v[-2:] = [[6.0, 0.5], [5.0, -0.3]]
    p = Parcels.from_radii(x, r * rng.uniform(0.97, 1.03, len(x)), 0.01, v=v)
    W = np.zeros((4, nx, ny))
    xc = gp.x_centres()
    W[0] = 1.18
    W[1] = 0.4
    W[2] = 0.1
    W[3] = 1e5 + 2e3 * (1.0 - xc / (nx * H))[:, None]
    kw = {} if alpha_g_min is None else {"alpha_g_min": alpha_g_min}
    pp = ParcelParams(d_p=1e-3, depth=0.01, gravity=(0.0, -9.81), two_way=two_way, **kw)
    dp = DEMParams.for_parcels(float(p.M.min()), float(p.r.min()), 0.5, skin=2e-4)
    return gp, pp, dp, p, W


def _run(monkeypatch, bc, numpy_dem, loops, steps=4, two_way=True, sub=3.0, alpha_g_min=None):
    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1" if numpy_dem else "0")
    gp, pp, dp, p, W = _problem(bc, two_way, alpha_g_min)
    st = CoupledStepper(gp, pp, dp, p, W)
    st.loop_kernels = loops
    assert (st._kernels() is not None) == (bool(loops) or (loops is None and _compiled.use_compiled()))
    dt = sub * st.dem.dt_max()               # several DEM sub-steps per step (sub = 3)
    n0 = st.p.n
    for _ in range(steps):
        assert st.step(min(dt, st.max_dt())) is None
    return st, n0


def _state(st):
    return {"U": st.U, "x": st.p.x, "v": st.p.v, "w": st.p.w, "F_contact": st.F_contact,
            "F_pressure": st.F_pressure, "a_gas": st.a_gas, "xi": st.dem.xi, "xi_wall": st.dem.xi_wall}


def _force_scale(st):
    """The scale [N] of the terms the pressure force F_pressure = -V ((grad P)~ + (E/alpha_s)~) is
    computed from: V P/h.  Both parts are differences of pressures over a cell (grad P the central
    difference; the steady-jump source E = D/h with D = alpha_f (Pi(W*) - P) - alpha (Pi(W) - P),
    Pi ~ P), so a round-off difference dP of the gas pressure (which the U check allows up to
    TOL max|U|) moves F_pressure by ~V dP/h, not by TOL max|F_pressure|.  Measured (bed of
    ``_problem``): P ~ 1.0e5 Pa, h = 4 mm, max|E| ~ 4e3 Pa/m: the compiled gas step and the numpy
    one give E_step 1-2 ulps of P/h apart (7-9e-9 Pa/m, i.e. 1.6e-12 of max|E|), and F_pressure
    1.75e-15 N apart, 1.8e-12 of max|F_pressure| = 9.8e-4 N but 2e-15 of V P/h; on the same
    inputs the forces kernel equals the numpy forces to 3e-16 of max|F_pressure|."""
    g = st.grid
    return float(st.p.V.max()) * float(np.abs(st.gas.P_step).max()) / min(g.dx, g.dy)


def _assert_same(got, ref):
    for k, b in _state(ref).items():
        a = _state(got)[k]
        assert a.shape == b.shape, k
        scale = max(np.abs(b).max(), 1e-300)
        if k == "F_pressure" and ref.gas.P_step is not None and ref.p.n:
            scale = max(scale, _force_scale(ref))
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL * scale, err_msg=k)
    assert got.n_alpha_clip == ref.n_alpha_clip and got.n_substeps == ref.n_substeps
    assert got.p.n_removed == ref.p.n_removed and got.p.removed_mass == ref.p.removed_mass
    bg, br = got.budget(), ref.budget()
    # energy terms against the gross energies they are made of (the corrections are differences)
    gross = max(br["compression_gross"], br["pressure_work_gross"], abs(br["drag_heat"]),
                br["parcel_kinetic"], abs(br["gravity_work"]), br["contact_dissipated"])
    for k, b in br.items():
        scale = {"mass_residual": br["gas_mass"], "parcel_mass_residual": br["parcel_mass"],
                 "energy_residual": br["gas_energy"]}.get(k, max(abs(b), gross))
        assert abs(bg[k] - b) <= TOL * scale, (k, bg[k], b)


@pytest.mark.parametrize("bc", [("wall", "open", "wall", "open"),
                                ("wall", "open", "periodic", "periodic")])
def test_fused_step_equals_the_numpy_step(monkeypatch, bc):
    """Four coupled steps (three DEM sub-steps each) of a two-way bed with contacts, walls, the
    steady-jump E force, series edge drag, open sides and parcels removed there: the loop kernels
    (plain Python; and numba-compiled when installed) give the numpy path's gas, parcels, contact
    histories, counters and budget to 1e-12."""
    ref, n0 = _run(monkeypatch, bc, numpy_dem=True, loops=False)
    # the problem exercises what it claims
    assert ref.p.n_removed >= 1 and ref.p.n < n0
    assert ref.gas.E_step is not None and np.abs(ref.gas.E_step).max() > 0
    assert len(ref.dem.nlist.pairs) and np.count_nonzero(ref.dem.xi) > 10
    assert np.count_nonzero(ref.dem.xi_wall) > 0
    got, _ = _run(monkeypatch, bc, numpy_dem=True, loops=True)       # plain-Python loops
    _assert_same(got, ref)
    if CC.AVAILABLE:
        got, _ = _run(monkeypatch, bc, numpy_dem=False, loops=None)  # everything compiled
        _assert_same(got, ref)
    # ... and the series edge drag (checked last: _deposit consumes the cached deposit)
    W = ref.gas.primitive(ref.U)
    alpha, up = ref._deposit()
    a_s = ref._a_s
    slip = np.hypot(W[1] - up[0], W[2] - up[1])
    local = blended_beta(alpha, W[0], slip, ref.pp.d_p, ref.pp.mu_g)
    series = edge_beta(local, alpha, a_s, W[0], slip, ref.pp.d_p, ref.pp.mu_g, ref.alpha_pack, ref.gp.bc)
    assert np.count_nonzero(series > local) >= 3          # edge cells with the series drag


def _loop_forms():
    return [CC.step_kernels(compiled=False)] + ([CC.step_kernels(compiled=True)] if CC.AVAILABLE else [])


@pytest.mark.parametrize("bc", [("wall", "open", "wall", "wall"), ("periodic", "periodic", "open", "wall"),
                                ("periodic", "periodic", "periodic", "periodic")])
def test_cell_drag_and_gradient_kernels_equal_numpy(bc):
    """The cell drag per solid volume (blended law, series edge drag with the 3 x 3 neighbourhood
    across each kind of side) and the pressure gradient against their numpy forms, on random fields
    with empty, dilute, edge and packed cells, to 1e-12."""
    rng = np.random.default_rng(5)
    nx, ny = 7, 6
    a_s = rng.choice([0.0, 0.05, 0.2, 0.35, 0.55, 0.6], (nx, ny))
    alpha = np.maximum(1.0 - a_s, 0.2)
    W = np.stack([rng.uniform(0.5, 3.0, (nx, ny)), rng.normal(0, 2, (nx, ny)), rng.normal(0, 2, (nx, ny)),
                  rng.uniform(9e4, 2e5, (nx, ny))])
    up = rng.normal(0, 0.5, (2, nx, ny))
    d_p, mu, ap = 1e-3, 1.81e-5, 0.4
    slip = np.hypot(W[1] - up[0], W[2] - up[1])
    beta = edge_beta(blended_beta(alpha, W[0], slip, d_p, mu), alpha, a_s, W[0], slip, d_p, mu, ap, bc)
    ref = np.where(a_s > 0, beta / np.where(a_s > 0, a_s, 1.0), 0.0).ravel()
    g = Grid(nx, ny, 0.01, 0.02, bc=bc)
    gref = pressure_gradient(W[3], g).reshape(2, -1)
    for K in _loop_forms():
        per = np.empty(nx * ny)
        f = [np.ascontiguousarray(a).ravel() for a in (alpha, a_s, W[0], W[1], W[2], up[0], up[1])]
        K["cell_drag_kernel"](*f, d_p, mu, True, ap, nx, ny, bc[0] == "periodic", bc[2] == "periodic", per)
        np.testing.assert_allclose(per, ref, rtol=TOL, atol=0)
        gP = np.empty((2, nx * ny))
        K["grad_kernel"](W[3].ravel(), nx, ny, 0.01, 0.02, bc[0] == "periodic", bc[2] == "periodic", gP)
        np.testing.assert_allclose(gP, gref, rtol=0, atol=TOL * np.abs(gref).max())


@pytest.mark.parametrize("fixed, two_way", [(False, True), (False, False), (True, True)])
def test_exchange_step_kernel_equals_exchange_pairs(fixed, two_way):
    """The one-pass pair arrays (cell rates once per cell, K_c = per_c vol_c, a_p from the forces)
    against coupling.exchange_pairs, to 1e-12: pair impulses, parcel sums, v_bar, cell sources."""
    rng = np.random.default_rng(8)
    N, nc = 40, 25
    idx = rng.integers(0, nc, (N, 9))
    wt = rng.uniform(0, 1, (N, 9))
    wt /= wt.sum(axis=1, keepdims=True)
    V = rng.uniform(1e-9, 3e-9, N)
    rho_p = 2500.0
    M = rho_p * V
    per = rng.uniform(0, 5e5, nc)
    per[3] = 0.0
    vol = np.bincount(idx.ravel(), (wt * V[:, None]).ravel(), nc)
    m_c = rng.uniform(1e-7, 1e-6, nc)
    u = rng.normal(0, 2, (2, nc))
    v = rng.normal(0, 1, (N, 2))
    ag = rng.normal(0, 50, (2, nc))
    Fc, Fpr, grav = rng.normal(0, 1e-5, (N, 2)), rng.normal(0, 1e-5, (N, 2)), (0.3, -9.81)
    ap = np.zeros((N, 2)) if fixed else np.asarray(grav)[None, :] + (Fc + Fpr) / M[:, None]
    Vc, dt = 2.5e-6, 1e-5
    Jp0, J0, Fs0, Ws0 = exchange_pairs(wt, idx, V, per, rho_p, (m_c / Vc) * Vc, u, v, ag, ap, dt, two_way,
                                       fixed)
    vbar0 = v if fixed else v + 0.5 * J0 / M[:, None]
    for K in _loop_forms():
        Jp, J, vbar = np.empty((N, 9, 2)), np.empty((N, 2)), np.empty((N, 2))
        Fs, Ws, f_d, q_d = np.zeros((2, nc)), np.zeros(nc), np.zeros((2, nc)), np.zeros(nc)
        K["exchange_step_kernel"](idx, wt, V, M, per, vol, rho_p, m_c / Vc, Vc, u[0].copy(), u[1].copy(), v,
                                  ag[0].copy(), ag[1].copy(), Fc, Fpr, grav[0], grav[1], dt, two_way, fixed,
                                  np.empty((nc, 8)), np.empty((_compiled.NCHUNK, nc, 4)), Jp, J, vbar, Fs, Ws,
                                  f_d, q_d)
        for a, b in ((Jp, Jp0), (J, J0), (vbar, vbar0), (Fs, Fs0), (Ws, Ws0)):
            np.testing.assert_allclose(a, b, rtol=0, atol=TOL * np.abs(b).max())
        if two_way:      # the sources, bit for bit the numpy lines of the step
            np.testing.assert_array_equal(f_d, -Fs / (Vc * dt))
            np.testing.assert_array_equal(q_d, -Ws / (Vc * dt))


def test_fused_step_with_clipped_cells_equals_the_numpy_step(monkeypatch):
    """The same with the close-packing floor of alpha_g raised to 0.5, above the block's packed
    cells: the post-DEM pass's clip of the next alpha_g and its count agree with numpy's."""
    bc = ("wall", "open", "wall", "open")
    ref, _ = _run(monkeypatch, bc, numpy_dem=True, loops=False, alpha_g_min=0.5)
    assert ref.n_alpha_clip > 0
    forms = [dict(numpy_dem=True, loops=True)] + ([dict(numpy_dem=False, loops=None)] if CC.AVAILABLE else [])
    for kw in forms:
        got, _ = _run(monkeypatch, bc, alpha_g_min=0.5, **kw)
        _assert_same(got, ref)


def test_fused_one_way_step_equals_the_numpy_step(monkeypatch):
    """The same with ``two_way = False`` (the gas a reservoir: no sources, no energy corrections, no
    steady-jump force; the drag and pressure forces act on the parcels only)."""
    bc = ("wall", "open", "wall", "open")
    ref, n0 = _run(monkeypatch, bc, numpy_dem=True, loops=False, two_way=False)
    assert ref.p.n_removed >= 1 and np.count_nonzero(ref.dem.xi) > 10
    assert np.abs(ref.F_pressure).max() > 0
    got, _ = _run(monkeypatch, bc, numpy_dem=True, loops=True, two_way=False)
    _assert_same(got, ref)
    if CC.AVAILABLE:
        got, _ = _run(monkeypatch, bc, numpy_dem=False, loops=None, two_way=False)
        _assert_same(got, ref)


def test_fused_single_substep_equals_the_numpy_step(monkeypatch):
    """The same with one DEM sub-step per step (the loop kernels then take the step's mean parcel
    velocity (v0 + v)/2 inside the post-DEM pass)."""
    bc = ("wall", "open", "wall", "open")
    ref, _ = _run(monkeypatch, bc, numpy_dem=True, loops=False, steps=3, sub=0.9)
    assert ref.n_substeps == 3 and ref.p.n_removed >= 1
    got, _ = _run(monkeypatch, bc, numpy_dem=True, loops=True, steps=3, sub=0.9)
    _assert_same(got, ref)
    if CC.AVAILABLE:
        got, _ = _run(monkeypatch, bc, numpy_dem=False, loops=None, steps=3, sub=0.9)
        _assert_same(got, ref)


def test_use_compiled_selects_the_loop_kernels(monkeypatch):
    """By default the stepper takes the loop kernels exactly when the compiled kernels are in use."""
    gp, pp, dp, p, W = _problem(("wall", "open", "wall", "wall"))
    st = CoupledStepper(gp, pp, dp, p, W)
    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1")
    assert st._kernels() is None
    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "0")
    assert (st._kernels() is CC.step_kernels(True)) == _compiled.AVAILABLE


def test_history_carry_merge_equals_the_search(monkeypatch):
    """The merge of two sorted pair lists (the DEM's rebuilds with the compiled kernels) carries the
    same tangential springs as the numpy search, and declines unsorted lists (numpy then)."""
    from cavitypde.pic.dem import carry_history

    rng = np.random.default_rng(2)
    n = 60

    def pairs(k):
        a = rng.integers(0, n, (k, 2))
        a = np.unique(np.sort(a[a[:, 0] != a[:, 1]], axis=1), axis=0)   # sorted, unique, i < j
        return a.astype(np.intp)

    old, new = pairs(300), pairs(300)
    new = np.unique(np.vstack([new, old[::3]]), axis=0)                 # many shared pairs
    xi = rng.normal(size=len(old))
    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1")
    ref = carry_history(old, xi, new, n)
    assert np.count_nonzero(ref) >= len(old) // 3
    kerns = [_compiled.carry_kernel] + ([_compiled.compiled_carry_kernel] if _compiled.AVAILABLE else [])
    for kern in kerns:
        got = np.zeros(len(new))
        assert kern(old, xi, new, got)
        np.testing.assert_array_equal(got, ref)
        assert not kern(old[::-1].copy(), xi[::-1].copy(), new, np.zeros(len(new)))
    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "0")
    np.testing.assert_array_equal(carry_history(old, xi, new, n), ref)
    np.testing.assert_array_equal(carry_history(old[::-1], xi[::-1], new, n), ref)


def test_pair_damping_kernel_equals_the_numpy_lines():
    """The pair dashpots of a rebuilt list, by the loop (plain Python, and compiled when numba is
    installed): bit for bit the numpy lines of DEM._pair_damping."""
    from cavitypde.pic.dem import damping_from_restitution, damping_ratio

    rng = np.random.default_rng(2)
    M = rng.uniform(1e-6, 5e-6, 50)
    pairs = np.unique(np.sort(rng.integers(0, 50, (300, 2)), axis=1), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]].astype(np.intp)
    m_eff = M[pairs[:, 0]] * M[pairs[:, 1]] / (M[pairs[:, 0]] + M[pairs[:, 1]])
    ref = damping_from_restitution(3.0e3, m_eff, 0.4)
    kerns = [_compiled.pair_damping_kernel] + ([_compiled.compiled_pair_damping_kernel] if _compiled.AVAILABLE else [])
    for kern in kerns:
        eta = np.empty(len(pairs))
        kern(M, pairs, 3.0e3, 2.0 * damping_ratio(0.4), eta)
        np.testing.assert_array_equal(eta, ref)


# ------------------------------------------------------------------ threads (issue 10)
def test_thread_switch_reads_and_checks_cavitypde_threads(monkeypatch):
    """CAVITYPDE_THREADS: a positive integer (capped at numba's pool), else a one-line input
    error naming it; unset: 2 on a machine with 2 or more cores, else 1."""
    import os

    from cavitypde.errors import CavityInputError

    monkeypatch.setenv("CAVITYPDE_THREADS", "1")
    assert _compiled.particle_threads() == 1
    for bad in ("0", "two", "-1", "1.5"):
        monkeypatch.setenv("CAVITYPDE_THREADS", bad)
        with pytest.raises(CavityInputError, match=r"^CAVITYPDE_THREADS is .*accepted a positive integer$"):
            _compiled.particle_threads()
    gp, pp, dp, p, W = _problem(("wall", "open", "wall", "wall"))
    with pytest.raises(CavityInputError, match="CAVITYPDE_THREADS"):      # before any step
        CoupledStepper(gp, pp, dp, p, W)
    monkeypatch.delenv("CAVITYPDE_THREADS")
    cap = _compiled._numba.config.NUMBA_NUM_THREADS if _compiled.AVAILABLE else 2
    assert _compiled.particle_threads() == min(2 if (os.cpu_count() or 1) >= 2 else 1, cap)


def test_one_and_two_threads_give_the_same_bits(monkeypatch):
    """The coupled step (all kernels compiled, the DEM's too) on 1 and on 2 threads: gas, parcels,
    contact histories and budget equal bit for bit (every parallel loop writes disjoint elements;
    the sums run in a fixed order: the DEM's two tasks each in pair order, NCHUNK fixed parcel
    chunks).  Without numba
    (CI) the plain-Python loops, which have no threads, run twice and must agree as well."""
    if _compiled.AVAILABLE:
        assert CC.step_kernels(True)["post_kernel"].parallel is not None
    runs = []
    for nt in ("1", "2"):
        monkeypatch.setenv("CAVITYPDE_THREADS", nt)
        st, _ = _run(monkeypatch, ("wall", "open", "periodic", "periodic"), numpy_dem=False,
                     loops=None if _compiled.AVAILABLE else True)
        if _compiled.AVAILABLE:
            cap = _compiled._numba.config.NUMBA_NUM_THREADS
            assert _compiled._numba.get_num_threads() == min(int(nt), cap)
        runs.append(st)
    a, b = runs
    assert len(a.dem.nlist.pairs) and np.count_nonzero(a.dem.xi) > 10
    for k, x in _state(a).items():
        np.testing.assert_array_equal(x, _state(b)[k], err_msg=k)
    assert a.budget() == b.budget()


def test_non_finite_parcel_reported_alike(monkeypatch):
    """A parcel whose velocity is NaN (one-way: the gas stays finite) stops the step with the same
    "parcel j" report on the numpy path and on the loop kernels, before the post-DEM pass (whose
    stencil of a NaN position has no cells: the numpy path crashed there, the loops read garbage)."""
    msgs = []
    for numpy_dem, loops in ((True, False), (True, True)) + (((False, None),) if CC.AVAILABLE else ()):
        monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1" if numpy_dem else "0")
        gp, pp, dp, p, W = _problem(("wall", "open", "wall", "open"), two_way=False)
        st = CoupledStepper(gp, pp, dp, p, W)
        st.loop_kernels = loops
        assert st.step(min(3.0 * st.dem.dt_max(), st.max_dt())) is None
        st.p.v[40, 0] = np.nan
        msgs.append(st.step(min(3.0 * st.dem.dt_max(), st.max_dt())))
    assert msgs[0] is not None and msgs[0].startswith("parcel ")
    assert all(m == msgs[0] for m in msgs), msgs


@pytest.mark.parametrize("form", ["python", "python, task 1 first", "compiled"])
@pytest.mark.parametrize("periodic", [False, True])
def test_dem_correction_gives_the_same_bits_for_any_task_split(monkeypatch, periodic, form):
    """The DEM correction adds each contact to its two parcels in two tasks split at a parcel
    (run in parallel on two threads; each task then advances its own parcels): every split gives
    the bits of one serial pass (split = n): 40 sub-steps of a random bed (parcels in no spatial
    order: many pairs across any split) with walls or periodic sides, gravity, sliding and
    sticking contacts, openings, closings and rebuilds, the split at the middle pair, at the first
    parcel, and drawn at random at every sub-step.  As plain Python with the tasks in order and
    reversed (task 1 first: a task that read what the other writes in the region, e.g. the
    velocities it advances, fails one of the two), and compiled on two threads (the plain-Python
    tasks in order once more without numba, as in CI)."""
    from cavitypde.pic import dem as dem_mod
    from cavitypde.pic.dem import DEM, DEMParams

    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "0")
    if form == "compiled" and _compiled.AVAILABLE:
        monkeypatch.setenv("CAVITYPDE_THREADS", "2")
    else:
        monkeypatch.setattr(_compiled, "AVAILABLE", True)
        for name in ("predict_kernel", "cell_pairs_kernel", "carry_kernel", "pair_kernel", "correct_kernel",
                     "pair_damping_kernel"):
            monkeypatch.setattr(_compiled, "compiled_" + name, getattr(_compiled, name))
        if form == "python, task 1 first":
            monkeypatch.setattr(_compiled, "prange", lambda m: range(m - 1, -1, -1))
    rng = np.random.default_rng(11)
    box = np.array([0.3, 0.25])
    n = 90
    x0 = rng.uniform(0, 1, (n, 2)) * box
    r0 = rng.uniform(0.8, 1.2, n) * 0.02
    v0, w0 = rng.normal(0, 0.3, (n, 2)), rng.normal(0, 3.0, n)
    walls = [] if periodic else [(0, 0.0, 1.0), (0, 0.3, -1.0), (1, 0.0, 1.0), (1, 0.25, -1.0)]
    draw = np.random.default_rng(5)
    middle = dem_mod._task_split
    splits = {"serial": lambda pairs, n_, nt: n_,
              "middle": lambda pairs, n_, nt: middle(pairs, n_, 2),
              "first": lambda pairs, n_, nt: 0,
              "random": lambda pairs, n_, nt: int(draw.integers(0, n_ + 1))}
    out = []
    for how, rule in splits.items():
        monkeypatch.setattr(dem_mod, "_task_split", rule)
        p = Parcels.from_radii(x0.copy(), r0, 1.0, v=v0.copy())
        p.w[:] = w0
        d = DEM(DEMParams(kn=50.0, restitution=0.4, mu=0.4, skin=0.004), p, walls=walls,
                box=tuple(box) if periodic else None)
        h = d.dt_max()
        for _ in range(40):
            if how == "random":
                d._cache.pop("eta", None)         # (a new split at every sub-step)
            d.substep(h, accel=(0.0, -9.81))
        out.append((p.x, p.v, p.w, d.F, d.T, d.D, d.TD, d.xi, d.xi_wall, d.dissipated, d.nlist.n_builds))
    a = out[0]
    assert a[-1] >= 2 and np.count_nonzero(a[7]) > 5 and (periodic or np.count_nonzero(a[8]) > 0)
    for b in out[1:]:
        for u, z in zip(a, b):
            np.testing.assert_array_equal(u, z)


def test_dem_correction_takes_a_pair_list_in_any_order(monkeypatch):
    """A pair list set from outside in no order (shuffled rows, some written j, i): the compiled
    correction runs it as one task (two tasks need the sorted list) and agrees with the numpy
    sub-step on the same list to 1e-12 (positions, velocities, forces, springs), with the split
    rule of two threads in force."""
    from cavitypde.pic import dem as dem_mod
    from cavitypde.pic.dem import DEM, DEMParams

    monkeypatch.setattr(_compiled, "AVAILABLE", True)
    for name in ("predict_kernel", "cell_pairs_kernel", "carry_kernel", "pair_kernel", "correct_kernel",
                 "pair_damping_kernel"):
        monkeypatch.setattr(_compiled, "compiled_" + name, getattr(_compiled, name))
    middle = dem_mod._task_split
    monkeypatch.setattr(dem_mod, "_task_split", lambda pairs, n, nt: middle(pairs, n, 2))
    rng = np.random.default_rng(12)
    n = 80
    x0 = rng.uniform(0, 1, (n, 2)) * [0.3, 0.25]
    r0 = rng.uniform(0.8, 1.2, n) * 0.02
    v0 = rng.normal(0, 0.3, (n, 2))
    walls = [(0, 0.0, 1.0), (0, 0.3, -1.0), (1, 0.0, 1.0), (1, 0.25, -1.0)]
    out = []
    for numpy_path in (True, False):
        monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1" if numpy_path else "0")
        p = Parcels.from_radii(x0.copy(), r0, 1.0, v=v0.copy())
        d = DEM(DEMParams(kn=50.0, restitution=0.4, mu=0.4, skin=0.05), p, walls=walls)
        built = d.nlist.build(p.x, p.r).copy()
        shuffled = built[np.random.default_rng(1).permutation(len(built))]
        shuffled[::3] = shuffled[::3, ::-1]                      # some rows (j, i)
        d.nlist.pairs = shuffled
        d.nlist.x_ref = p.x.copy()
        d.xi = np.zeros(len(shuffled))
        d._eta = d._pair_damping(shuffled)
        h = d.dt_max() / 10.0
        for _ in range(3):                                     # (no rebuild: the list stays)
            d.substep(h, accel=(0.0, -9.81))
            assert d.nlist.pairs is shuffled
        out.append((p.x.copy(), p.v.copy(), d.F.copy(), d.xi.copy()))
    (xa, va, Fa, xia), (xb, vb, Fb, xib) = out
    assert np.count_nonzero(Fa) > 10
    for a, b in ((xa, xb), (va, vb), (Fa, Fb), (xia, xib)):
        np.testing.assert_allclose(b, a, rtol=0, atol=TOL * max(np.abs(a).max(), 1e-300))


def test_glue_kernels_equal_their_numpy_lines():
    """The loop forms of the step's glue (plain Python, and compiled when numba is installed): the
    after-gas pass (a_gas, u_mean bit for bit the numpy lines of CoupledStepper.step; the first
    non-finite cell in C order, as np.argwhere), the parcel check (the first non-finite parcel and
    the open-side count of _remove_outside's mask, where NaN positions count as outside), the
    primitive variables (bit for bit gas.primitive) and np.array_equal."""
    rng = np.random.default_rng(9)
    nx, ny, dt = 5, 4, 1e-5
    U, Un = rng.uniform(0.5, 2.0, (4, nx, ny)), rng.uniform(0.5, 2.0, (4, nx, ny))
    W, f_d = rng.normal(0, 1, (4, nx, ny)), rng.normal(0, 1e3, (2, nx, ny))
    x = rng.uniform(-0.1, 1.1, (50, 2))
    x[7, 1] = np.nan
    v = rng.normal(0, 1, (50, 2))
    for K in _loop_forms():
        for fd in (f_d, None):
            a_gas, u_mean = np.empty((2, nx * ny)), np.empty((2, nx * ny))
            fdk = fd if fd is not None else np.zeros((2, 1, 1))
            assert K["after_gas_kernel"](U, Un, W, fdk, fd is not None, dt, a_gas, u_mean) == -1
            dm = (Un[1:3] - U[1:3]) / dt
            if fd is not None:
                dm = dm - fd
            np.testing.assert_array_equal(a_gas, (dm / Un[0]).reshape(2, -1))
            np.testing.assert_array_equal(u_mean, 0.5 * (W[1:3] + Un[1:3] / Un[0]).reshape(2, -1))
        bad = Un.copy()
        bad[3, 3, 1] = np.inf
        bad[2, 4, 0] = np.nan
        i, j = np.argwhere(~np.all(np.isfinite(bad), axis=0))[0]
        assert K["after_gas_kernel"](U, bad, W, f_d, True, dt, a_gas, u_mean) == i * ny + j
        for sides in ((True, True, True, True), (False, True, False, False), (True, False, False, True),
                      (False, False, False, False)):
            keep = np.ones(len(x), bool)
            for s, axis, lo, hi in zip(sides, (0, 0, 1, 1), (0.0, None, 0.0, None), (None, 1.0, None, 1.0)):
                if s:
                    keep &= x[:, axis] >= lo if lo is not None else x[:, axis] <= hi
            sd = np.array(sides)
            assert K["check_parcels_kernel"](x, v, sd, 0.0, 1.0, 0.0, 1.0) == (7, np.count_nonzero(~keep))
            assert K["check_parcels_kernel"](v, x, sd, -9.0, 9.0, -9.0, 9.0)[0] == 7
            assert K["check_parcels_kernel"](v, v, sd, -9.0, 9.0, -9.0, 9.0) == (-1, 0)
        from cavitypde.pic.gas import primitive

        Wk, alpha = np.empty_like(U), rng.uniform(0.3, 1.0, (nx, ny))
        K["primitive_kernel"](U, alpha, 1.4, Wk)
        np.testing.assert_array_equal(Wk, primitive(U, alpha, 1.4))
        y = v.copy()
        assert K["same_kernel"](v, y, v, y) == (True, True) and np.array_equal(v, y)
        y[31, 1] = np.nextafter(y[31, 1], 2.0)
        assert K["same_kernel"](v, y, v, v) == (False, False)
        assert K["same_kernel"](v, v, v, y) == (True, False)
        assert K["same_kernel"](x, x, v, v) == (False, False)         # (NaN != NaN)


def test_dem_pair_list_out_of_range_is_refused(monkeypatch):
    """The compiled kernels index the parcels without a negative-index wrap: a pair list set from
    outside with a parcel index outside 0..n-1 is refused in one line before the kernels run."""
    from cavitypde.pic.dem import DEM, DEMParams

    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "0")
    monkeypatch.setattr(_compiled, "AVAILABLE", True)
    for name in ("predict_kernel", "cell_pairs_kernel", "carry_kernel", "pair_kernel", "correct_kernel",
                 "pair_damping_kernel"):
        monkeypatch.setattr(_compiled, "compiled_" + name, getattr(_compiled, name))
    x = np.array([[0.1, 0.1], [0.13, 0.1], [0.2, 0.1]])
    for bad in ([[0, 1], [1, 3]], [[-1, 1], [0, 1]]):
        p = Parcels.from_radii(x.copy(), 0.02, 1.0)
        d = DEM(DEMParams(kn=50.0, restitution=0.4, mu=0.4, skin=0.004), p)
        d.substep(d.dt_max())
        d.nlist.pairs = np.array(bad, dtype=np.intp)
        d.xi = np.zeros(2)
        with pytest.raises(ValueError, match="outside 0..2"):
            d.substep(d.dt_max())
