"""CG-DEM of the parcels against the exact answers of the linear spring-dashpot model."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from cavitypde.errors import CavityInputError
from cavitypde.pic.dem import (DEM, DEMParams, NeighbourList, contact_forces,
                               damping_from_restitution, damping_ratio, restitution_from_damping,
                               stiffness_from_overlap)
from cavitypde.pic.parcels import Parcels
from cavitypde.verify.particles import head_on_collision

R = 1e-3
KN = 1e4


def test_damping_helpers_invert_and_validate():
    for e in (0.1, 0.5, 0.9, 1.0):
        eta = damping_from_restitution(KN, 2e-3, e)
        assert restitution_from_damping(KN, 2e-3, eta) == pytest.approx(e, rel=1e-12)
    assert damping_from_restitution(KN, 2e-3, 1.0) == 0.0
    # zeta = -ln e/sqrt(pi^2 + ln^2 e): e = exp(-pi) gives zeta = 1/sqrt(2)
    assert damping_ratio(math.exp(-math.pi)) == pytest.approx(1 / math.sqrt(2), rel=1e-14)
    for bad in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(CavityInputError, match="restitution"):
            damping_from_restitution(KN, 1.0, bad)
    with pytest.raises(CavityInputError, match="^kn = "):
        DEMParams(kn=-1.0)
    with pytest.raises(CavityInputError, match="steps_per_contact"):
        DEMParams(kn=1.0, steps_per_contact=3)


def test_stiffness_from_overlap_bounds_the_overlap():
    """An undamped head-on impact at the characteristic speed reaches the maximum overlap."""
    p = Parcels.from_radii([[0.0, 0.0], [2 * R, 0.0]], R, 1.0, v=[[0.5, 0.0], [-0.5, 0.0]])
    kn = stiffness_from_overlap(0.5 * p.M[0], 1.0, 0.01 * R)
    d = DEM(DEMParams(kn=kn, restitution=1.0, mu=0.0, steps_per_contact=200), p)
    h = d.dt_max()
    ov = 0.0
    for _ in range(250):
        d.substep(h)
        ov = max(ov, 2 * R - (p.x[1, 0] - p.x[0, 0]))
    # the sampled maximum of a sine sampled 200 times per half period (1 - cos(pi/200) = 1.2e-4 low)
    # and the second-order error of the sub-step (energy 2.6e-5 (20/200)^2; measured 3.1e-5 high)
    assert abs(ov / (0.01 * R) - 1) < 2e-4


@pytest.mark.parametrize("e", [0.1, 0.5, 0.9])
def test_head_on_restitution_and_contact_time(e):
    """Within 1 % at t_c/50 for every phase of the contact against the sub-steps (the error is
    second order, measured worst 5.0 %, 1.0 %, 0.12 % at t_c/20 for e = 0.1, 0.5, 0.9); duration
    within 2 %."""
    for shift in np.linspace(0.0, 1.0, 9)[:-1]:
        e_num, dur, _ = head_on_collision(e, 50, shift)
        assert abs(e_num / e - 1) < 0.01, (shift, e_num)
        assert abs(dur - 1) < 0.02, (shift, dur)


def test_restitution_error_is_second_order():
    errs = [abs(head_on_collision(0.1, n, 0.8)[0] / 0.1 - 1) for n in (20, 40, 80)]
    order = math.log(errs[0] / errs[2], 2) / 2
    assert order >= 1.8, errs


def test_elastic_collision_conserves_energy():
    """e = 1: kinetic energy conserved to 1e-6 at t_c/100 (error second order: 2.6e-5 at t_c/20)."""
    for shift in np.linspace(0.0, 1.0, 5)[:-1]:
        _, _, ke = head_on_collision(1.0, 100, shift)
        assert abs(ke - 1) < 1e-6, shift


def test_bounces_on_a_wall_mfix_dem01():
    """MFiX DEM01: a parcel dropped from h0 on a wall rebounds to h_k = (h0 - r) e^(2k) + r.

    The contact lasts t_c = 1e-3 s; gravity acting during it shifts each apex by less than g t_c/v
    (v the impact speed, >= 0.8 m/s here: 1.2 %), and the
    restitution error at t_c/40 is 0.03 % (e = 0.9), 0.06 % per bounce in height: tolerance 1 %
    of the rebound height (measured -0.15, -0.31, -0.48 %; at t_c/20 the restitution error, 0.12 %,
    makes it 0.26 % per bounce)."""
    e, h0, g = 0.9, 0.05, 9.81
    p = Parcels.from_radii([[0.0, h0]], R, 1.0)
    M = p.M[0]
    kn = M * (math.pi / 1e-3) ** 2                # t_c ~ 1e-3 s against a wall (m* = M)
    d = DEM(DEMParams(kn=kn, restitution=e, mu=0.0, steps_per_contact=40), p, walls=[(1, 0.0, 1.0)])
    h = d.params.dt(M)
    apex, going_up, top = [], False, -1.0
    t = 0.0
    while len(apex) < 3 and t < 1.0:
        d.substep(h, accel=(0.0, -g))
        t += h
        vy = p.v[0, 1]
        if vy > 0:
            going_up = True
            top = max(top, p.x[0, 1])
        elif going_up:
            going_up = False
            apex.append(max(top, p.x[0, 1]))
            top = -1.0
    assert len(apex) == 3
    for k, hk in enumerate(apex, start=1):
        expect = (h0 - R) * e ** (2 * k) + R
        assert abs(hk - expect) < 0.01 * (expect - R), (k, hk, expect)


def _normal_impulse_positive(e, m):
    """Integral of max(F_n, 0) over a linear spring-dashpot contact at unit approach speed [N s]."""
    eta = float(damping_from_restitution(KN, m, e))
    w0 = math.sqrt(KN / m)
    z = eta / (2 * math.sqrt(KN * m))
    wd = w0 * math.sqrt(1 - z * z)
    delta = lambda t: math.exp(-z * w0 * t) / wd * math.sin(wd * t)
    ddelta = lambda t: math.exp(-z * w0 * t) * (math.cos(wd * t) - z * w0 / wd * math.sin(wd * t))
    F = lambda t: max(KN * delta(t) + eta * ddelta(t), 0.0)
    return quad(F, 0.0, math.pi / wd, limit=200, points=[0.95 * math.pi / wd])[0]


def _oblique(vt0, mu, e=0.9, spc=50):
    """A parcel hitting the wall y = 0 at v_n = 1 m/s with tangential speed vt0, no spin."""
    p = Parcels.from_radii([[0.0, R + 1e-9]], R, 1.0, v=[[vt0, -1.0]])
    d = DEM(DEMParams(kn=KN, restitution=e, mu=mu, steps_per_contact=spc), p, walls=[(1, 0.0, 1.0)])
    h = d.params.dt(p.M[0])
    for _ in range(3 * spc):
        d.substep(h)
    return p


def test_oblique_impact_sliding_regime():
    """Gross sliding (v_t > 3 mu (1 + e) v_n): the tangential impulse is mu times the compressive
    normal impulse: v_t' = v_t - mu J+/M, omega' = -2 mu J+/(M r) (I = M r^2/2); rebound angle from
    v_t'/v_n'.  Tolerance 1 %: the restitution error at t_c/50 (0.05 %) and the sampling of the
    end of the compressive phase."""
    mu, e = 0.1, 0.9
    p = _oblique(3.0, mu, e)
    M = p.M[0]
    Jp = _normal_impulse_positive(e, M)
    assert p.v[0, 1] == pytest.approx(e, rel=2e-3)
    assert p.v[0, 0] == pytest.approx(3.0 - mu * Jp / M, rel=1e-3)
    assert p.w[0] * R == pytest.approx(-2 * mu * Jp / M, rel=1e-2)
    angle = math.atan2(p.v[0, 0], p.v[0, 1])
    assert angle == pytest.approx(math.atan2(3.0 - mu * Jp / M, e), rel=1e-3)


def test_oblique_impact_sticking_regime():
    """Sticking (|v_t| < 3 mu v_n): with k_t = k_n/3 and the same damping ratio the tangential
    oscillation of the contact point has the normal period, so the contact-point tangential velocity
    reverses with the normal restitution: v_c' = -e v_c (the tangential restitution is -e).  2 %: the
    brief tensile end of the contact, where friction cannot hold."""
    mu, e = 0.5, 0.9
    vt0 = 0.5 * 3 * mu                       # half the sticking limit
    p = _oblique(vt0, mu, e)
    vc = p.v[0, 0] + p.w[0] * R              # contact point of the bottom of the disk
    assert vc / vt0 == pytest.approx(-e, rel=0.02)
    # angular momentum about the contact point, M r (v_x - r w/2), is conserved by the impact
    assert p.v[0, 0] - 0.5 * p.w[0] * R == pytest.approx(vt0, rel=1e-9)


@pytest.mark.parametrize("mu, rolls", [(0.3, True), (0.05, False)])
def test_disk_on_an_incline(mu, rolls):
    """theta = 20 deg (tan(theta)/3 = 0.121): rolls without slipping at (2/3) g sin(theta) for mu =
    0.3; slides at g (sin - mu cos) and spins up at 2 mu g cos/r for mu = 0.05.  Accelerations from
    a quadratic fit over 0.04 s (1.4 m/s^2 x 0.04 s^2/2 = 1.1 mm of travel); 1 %."""
    th, g = math.radians(20.0), 9.81
    p = Parcels.from_radii([[0.0, R]], R, 1.0)
    M = p.M[0]
    kn = M * (math.pi / 2.5e-4) ** 2
    p.x[0, 1] = R - M * g * math.cos(th) / kn          # start at the static overlap
    d = DEM(DEMParams(kn=kn, restitution=0.5, mu=mu, steps_per_contact=20), p, walls=[(1, 0.0, 1.0)])
    h = d.params.dt(M)
    acc = (g * math.sin(th), -g * math.cos(th))
    ts, xs, ws = [], [], []
    t = 0.0
    for k in range(int(0.04 / h)):
        d.substep(h, accel=acc)
        t += h
        if k % 20 == 0:
            ts.append(t)
            xs.append(p.x[0, 0])
            ws.append(p.w[0])
    ts, xs, ws = map(np.asarray, (ts, xs, ws))
    a_fit = 2 * np.polyfit(ts, xs, 2)[0]
    alpha_fit = np.polyfit(ts, ws, 1)[0]
    if rolls:
        assert a_fit == pytest.approx(2 / 3 * g * math.sin(th), rel=1e-2)
        assert alpha_fit * R == pytest.approx(-a_fit, rel=1e-2)        # no slip: w = -v/r
    else:
        assert a_fit == pytest.approx(g * (math.sin(th) - mu * math.cos(th)), rel=1e-2)
        assert alpha_fit == pytest.approx(-2 * mu * g * math.cos(th) / R, rel=1e-2)


@pytest.mark.parametrize("periodic", [False, True])
def test_neighbour_list_finds_every_contact(periodic, random_parcels):
    """Forces from the Verlet list equal the forces over all pairs (brute force), also across
    periodic edges; the list is rebuilt only after a parcel moved more than half the skin."""
    box = np.array([0.5, 0.4])
    p = random_parcels(200, 3, box)
    bx = tuple(box) if periodic else None
    nl = NeighbourList(skin=0.01, box=bx)
    pairs = nl.build(p.x, p.r)
    allp = np.array([(i, j) for i in range(p.n) for j in range(i + 1, p.n)])
    eta = 0.3
    F1, T1, _ = contact_forces(p.x, p.v, p.w, p.r, pairs, 50.0, eta, 0.3, box=bx)
    F2, T2, _ = contact_forces(p.x, p.v, p.w, p.r, allp, 50.0, eta, 0.3, box=bx)
    np.testing.assert_allclose(F1, F2, rtol=0, atol=1e-14)
    # in contact across the periodic edge only when periodic
    i, j = allp[:, 0], allp[:, 1]
    d = p.x[j] - p.x[i]
    d_img = d - box * np.round(d / box)
    across = (np.hypot(*d_img.T) < p.r[i] + p.r[j]) & (np.hypot(*d.T) >= p.r[i] + p.r[j])
    assert np.any(across) == periodic or not periodic
    x2 = p.x.copy()
    x2[0, 0] += 0.004                        # less than skin/2 = 0.005: no rebuild
    assert not nl.needs_rebuild(x2)
    x2[0, 0] += 0.002
    assert nl.needs_rebuild(x2)
    assert np.all(F1.sum(axis=0) == pytest.approx(0.0, abs=1e-12))   # action = reaction


def test_dem_run_conserves_momentum_periodic(random_parcels):
    box = np.array([0.5, 0.4])
    p = random_parcels(150, 5, box)
    d = DEM(DEMParams(kn=50.0, restitution=0.7, mu=0.4, skin=0.005), p, box=tuple(box))
    m0 = p.momentum()
    d.run(0.5)
    assert d.n_substeps > 20 and d.nlist.n_builds >= 2
    np.testing.assert_allclose(p.momentum(), m0, rtol=0, atol=1e-13 * np.abs(p.M).sum())
    assert np.all((p.x >= 0) & (p.x < box))


@pytest.mark.parametrize("periodic", [False, True])
def test_loop_kernels_equal_the_numpy_oracle(periodic, random_parcels):
    """The loop kernel (numba-compiled when numba is installed, and always as plain Python) gives the
    numpy kernel's forces, torques and tangential springs to 1e-12, with friction, sliding contacts,
    tangential history and displacements, across periodic edges; and the energy account's parts (the
    dissipative force and torque parts D, TD and the spring energy removed by sliding or opening)."""
    from cavitypde.pic import _compiled

    box = np.array([0.5, 0.4])
    p = random_parcels(300, 11, box)
    bx = tuple(box) if periodic else None
    pairs = NeighbourList(skin=0.01, box=bx).build(p.x, p.r)
    rng = np.random.default_rng(12)
    eta = rng.uniform(0.1, 0.5, len(pairs))
    xi = rng.normal(0, 1e-3, len(pairs))
    disp = (rng.normal(0, 1e-4, (p.n, 2)), rng.normal(0, 1e-2, p.n))
    kw = dict(kt=20.0, eta_t=eta / 3, xi=xi, dt=1e-3, box=bx, disp=disp)
    e0 = {}
    F0, T0, x0 = contact_forces(p.x, p.v, p.w, p.r, pairs, 60.0, eta, 0.2, energy=e0, **kw)
    assert np.count_nonzero(x0) > 20 and np.count_nonzero(np.abs(T0) > 0) > 20
    assert e0["plastic"] > 0 and np.abs(e0["D"]).max() > 0
    runs = [False] + ([True] if _compiled.AVAILABLE else [])
    for compiled in runs:
        e1 = {}
        F1, T1, x1 = _compiled.contact_forces_loop(p.x, p.v, p.w, p.r, pairs, 60.0, eta, 0.2,
                                                   compiled=compiled, energy=e1, **kw)
        scale = np.abs(F0).max()
        np.testing.assert_allclose(F1, F0, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(T1, T0, rtol=0, atol=1e-12 * np.abs(T0).max())
        np.testing.assert_allclose(x1, x0, rtol=0, atol=1e-12 * np.abs(x0).max())
        np.testing.assert_allclose(e1["D"], e0["D"], rtol=0, atol=1e-12 * np.abs(e0["D"]).max())
        np.testing.assert_allclose(e1["TD"], e0["TD"], rtol=0, atol=1e-12 * np.abs(e0["TD"]).max())
        assert e1["plastic"] == pytest.approx(e0["plastic"], rel=1e-12)


def test_dem_runs_the_same_without_numba(monkeypatch, random_parcels):
    """Forcing the numpy kernel (numba absent or CAVITYPDE_NO_NUMBA=1) gives the same DEM run."""
    from cavitypde.pic import _compiled

    def run():
        box = np.array([0.5, 0.4])
        p = random_parcels(150, 5, box)
        d = DEM(DEMParams(kn=50.0, restitution=0.7, mu=0.4, skin=0.005), p, box=tuple(box))
        d.run(0.2)
        return p

    monkeypatch.setattr(_compiled, "AVAILABLE", False)
    assert not _compiled.use_compiled()
    a = run()
    monkeypatch.setattr(_compiled, "AVAILABLE", _compiled.compiled_pair_kernel is not None)
    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1")
    assert not _compiled.use_compiled()
    b = run()
    monkeypatch.delenv("CAVITYPDE_NO_NUMBA")
    c = run()
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_allclose(c.x, a.x, rtol=0, atol=1e-12)


@pytest.mark.parametrize("box", [None, (0.5, 0.0), (0.0, 0.4), (0.5, 0.4)])
def test_cell_list_equals_the_tree(monkeypatch, box):
    """The cell list of the compiled path (its plain-Python loop when numba is absent) gives exactly
    the tree's candidate pairs in the same order (i < j, lexicographic), also across periodic edges
    and for parcels outside the box; with fewer than 3 cells along a periodic axis it declines."""
    from cavitypde.pic import _compiled

    rng = np.random.default_rng(21)
    for n in (2, 40, 2000):
        x = rng.uniform(0, 1, (n, 2)) * [0.5, 0.4]
        x[: n // 10] += rng.uniform(-0.6, 0.6, (n // 10, 2))
        r = rng.uniform(0.8, 1.2, n) * 0.01
        monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1")
        tree = NeighbourList(0.005, box).build(x.copy(), r)
        assert n < 2000 or len(tree) > n
        for compiled in [False] + ([True] if _compiled.AVAILABLE else []):
            cells = _compiled.cell_pairs(x, 2 * r.max() + 0.005, box, compiled=compiled)
            np.testing.assert_array_equal(cells, tree)
    assert _compiled.cell_pairs(x, 0.2, (0.5, 0.0)) is None


def test_cell_list_gives_way_to_the_tree_for_a_dense_cluster():
    """A cluster of 3000 parcels and one far away (the cell count per axis is capped, so the whole
    cluster falls into one cell: ~N^2 candidate slots): the cell list declines (None) instead of
    taking that memory, and the neighbour list then comes from the tree (its pairs within the cut)."""
    from cavitypde.pic import _compiled

    rng = np.random.default_rng(4)
    x = np.vstack([rng.uniform(0, 1, (3000, 2)), [[1e4, 1e4]]])
    r = np.full(len(x), 1e-3)
    for compiled in [False] + ([True] if _compiled.AVAILABLE else []):
        assert _compiled.cell_pairs(x, 0.01, compiled=compiled) is None
    got = NeighbourList(0.008).build(x.copy(), r)
    d = x[got[:, 1]] - x[got[:, 0]]
    assert len(got) > 100 and np.all(np.einsum("ij,ij->i", d, d) <= 0.01 ** 2 * (1 + 1e-12))


def test_contact_free_check_keeps_the_histories(monkeypatch, random_parcels):
    """``contact_free`` (asked by the coupled stepper before sub-cycling) may rebuild the neighbour
    list; the tangential springs and pair damping follow the new list, so the run is the same as
    without the check (numpy and compiled paths)."""
    from cavitypde.pic import _compiled

    box = np.array([0.5, 0.4])
    for off in ["1"] + (["0"] if _compiled.AVAILABLE else []):
        monkeypatch.setenv("CAVITYPDE_NO_NUMBA", off)
        runs = []
        for ask in (False, True):
            p = random_parcels(150, 5, box)
            d = DEM(DEMParams(kn=50.0, restitution=0.7, mu=0.4, skin=0.005), p, box=tuple(box))
            h = d.dt_max()
            for _ in range(40):
                if ask:
                    d.contact_free(1e-3)
                d.substep(h)
            assert d.nlist.n_builds >= 3 and np.count_nonzero(d.xi) > 10
            runs.append((p.x.copy(), p.v.copy(), d.xi.copy()))
        for a, b in zip(*runs):
            np.testing.assert_array_equal(a, b)
