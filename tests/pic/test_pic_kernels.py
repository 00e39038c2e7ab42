"""Kernels of the gas solver: HLLC, reconstruction, exact Riemann solver, drag laws, parameters."""

import math

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.pic.drag import blend_weight, blended_beta, di_felice_beta, ergun_beta
from cavitypde.pic.exact_riemann import sample, star_state
from cavitypde.pic.params import GasParams
from cavitypde.pic.reconstruct import limited_slope, muscl_faces
from cavitypde.pic.riemann import euler_flux, hllc_flux


def _random_states(rng, n):
    return np.stack([rng.uniform(0.1, 2, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n),
                     rng.uniform(0.1, 2, n)])


@pytest.mark.parametrize("axis", [0, 1])
def test_hllc_consistent_with_euler_flux(axis):
    W = _random_states(np.random.default_rng(0), 500)
    np.testing.assert_allclose(hllc_flux(W, W.copy(), 1.4, axis), euler_flux(W, 1.4, axis),
                               rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("axis", [0, 1])
def test_hllc_supersonic_is_upwind(axis):
    rng = np.random.default_rng(1)
    WL, WR = _random_states(rng, 200), _random_states(rng, 200)
    WL[1 + axis] = 10.0
    WR[1 + axis] = 10.0          # both sides supersonic to the right (c < 5)
    np.testing.assert_allclose(hllc_flux(WL, WR, 1.4, axis), euler_flux(WL, 1.4, axis), rtol=1e-13)


def test_hllc_stationary_contact_is_exact():
    WL = np.array([[1.0], [0.0], [0.3], [1e5]])
    WR = np.array([[7.0], [0.0], [-0.2], [1e5]])
    F = hllc_flux(WL, WR, 1.4, 0)
    assert F[0, 0] == 0.0 and F[1, 0] == 1e5 and F[3, 0] == 0.0


def test_hllc_mirror_symmetry():
    """Flux of the mirrored problem is the mirrored flux (x <-> -x)."""
    rng = np.random.default_rng(2)
    WL, WR = _random_states(rng, 100), _random_states(rng, 100)
    F = hllc_flux(WL, WR, 1.4, 0)
    mL, mR = WR.copy(), WL.copy()
    mL[1] *= -1
    mR[1] *= -1
    G = hllc_flux(mL, mR, 1.4, 0)
    np.testing.assert_allclose(G[[0, 2, 3]], -F[[0, 2, 3]], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(G[1], F[1], rtol=1e-12)


@pytest.mark.parametrize("limiter", ["minmod", "vanleer", "mc"])
def test_reconstruction_exact_for_linear_and_tvd(limiter):
    x = np.arange(14.0)
    Wp = np.stack([2 + 0.5 * x, 1 + 0 * x, -x, 3 + x])[:, :, None]
    WL, WR = muscl_faces(Wp, 0, limiter)
    faces = 0.5 * (Wp[:, 1:-2] + Wp[:, 2:-1])
    np.testing.assert_allclose(WL, faces, rtol=1e-14)
    np.testing.assert_allclose(WR, faces, rtol=1e-14)
    # step data: face values stay within the neighbouring averages
    rng = np.random.default_rng(3)
    Wp = rng.uniform(0.1, 1.0, (4, 30, 2))
    WL, WR = muscl_faces(Wp, 0, limiter)
    lo = np.minimum(Wp[:, 1:-2], Wp[:, 2:-1]) - 1e-15
    hi = np.maximum(Wp[:, 1:-2], Wp[:, 2:-1]) + 1e-15
    assert np.all((WL >= lo) & (WL <= hi) & (WR >= lo) & (WR <= hi))


def test_limiters_vanish_at_extrema():
    for lim in ("minmod", "vanleer", "mc"):
        assert limited_slope(np.array([1.0]), np.array([-2.0]), lim)[0] == 0.0


def test_exact_riemann_sod_star_state():
    # Toro (2009) table 4.3, test 1: p* = 0.30313, u* = 0.92745
    p, u = star_state((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 1.4)
    assert abs(p - 0.30313) < 1e-5 and abs(u - 0.92745) < 1e-5
    rho, uu, pp = sample(np.array([-10.0, 0.5, 1.5, 10.0]), (1, 0, 1), (0.125, 0, 0.1), 1.4)
    assert rho[0] == 1.0 and rho[-1] == 0.125
    assert abs(pp[1] - p) < 1e-12 and abs(pp[2] - p) < 1e-12
    # Toro test 3 (strong left rarefaction / right shock): p* = 460.894, u* = 19.5975
    p3, u3 = star_state((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), 1.4)
    assert abs(p3 - 460.894) < 1e-3 and abs(u3 - 19.5975) < 1e-4


def test_ergun_beta_reproduces_ergun_pressure_gradient():
    a, d, mu, rho, U = 0.4, 1e-3, 1.81e-5, 1.2, 0.3
    s = U / a
    dpdx = ergun_beta(a, rho, s, d, mu) * s / a
    ergun = 150 * mu * (1 - a) ** 2 / (a**3 * d**2) * U + 1.75 * (1 - a) * rho * U**2 / (a**3 * d)
    assert dpdx == pytest.approx(ergun, rel=1e-14)


def test_drag_blend_limits():
    assert blend_weight(0.8) == pytest.approx(0.5)
    assert blend_weight(0.4) < 0.004 and blend_weight(0.99) > 0.99
    args = (1.2, 1.0, 1e-3, 1.81e-5)
    for a in (0.4, 0.8, 0.99):
        phi = blend_weight(a)
        expect = phi * di_felice_beta(a, *args) + (1 - phi) * ergun_beta(a, *args)
        assert blended_beta(a, *args) == pytest.approx(expect, rel=1e-14)
    # Di Felice single-particle limit: C_D = (0.63 + 4.8/sqrt(Re))^2 at Re = 100 -> 1.2321
    re = 100.0
    s = re * 1.81e-5 / (1.2 * 1e-3)
    a = 1 - 1e-9
    beta = di_felice_beta(a, 1.2, s, 1e-3, 1.81e-5)
    cd = beta / (0.75 * 1.2 * a * (1 - a) * s / 1e-3)
    assert cd == pytest.approx((0.63 + 4.8 / 10) ** 2, rel=1e-6)


@pytest.mark.parametrize("kw, word", [
    (dict(cfl=0.0), "cfl"), (dict(cfl=1.5), "cfl"), (dict(cfl=-1), "cfl"),
    (dict(nx=0), "nx"), (dict(ny=-4), "ny"), (dict(nx=2.5), "nx"),
    (dict(bc="outflow"), "bc"), (dict(bc=("open", "wall", "sym", "open")), "bc.ylo"),
    (dict(bc=("periodic", "open", "open", "open")), "periodic"),
    (dict(gamma=1.0), "gamma"), (dict(limiter="superbee"), "limiter"), (dict(rk_order=4), "rk_order"),
    (dict(p_far=-1.0), "p_far"), (dict(Q_E=-5.0), "Q_E"), (dict(x_I=5.0), "x_I"),
])
def test_params_reject_bad_input_with_one_line(kw, word):
    with pytest.raises(CavityInputError) as exc:
        GasParams(**kw)
    msg = str(exc.value)
    assert word in msg and "\n" not in msg and "accepted" in msg


def test_params_derived_quantities():
    p = GasParams()
    assert p.T_I == pytest.approx(1e5 / (1.18 * 287.0))
    assert p.h_I == pytest.approx(3.5 * 287.0 * p.T_I)
    assert p.injection_cell == (200, 200) and p.dx == pytest.approx(4e-3)
    assert p.bc == ("open",) * 4 and p.p_far == (1e5,) * 4


def _toro_hllc(WL, WR, gamma, axis):
    """Independent HLLC, one face at a time, written from Toro (2009) section 10.4: Davis speeds,
    S* (eq. 10.37), the star states U*_K (eq. 10.39) and the four-region flux (eqs. 10.38, 10.40)."""
    n, t = 1 + axis, 2 - axis
    out = np.empty_like(WL)
    for i in range(WL.shape[1]):
        (rl, pl), (rr, pr) = (WL[0, i], WL[3, i]), (WR[0, i], WR[3, i])
        ul, vl, ur, vr = WL[n, i], WL[t, i], WR[n, i], WR[t, i]
        cl, cr = np.sqrt(gamma * pl / rl), np.sqrt(gamma * pr / rr)
        sl, sr = min(ul - cl, ur - cr), max(ul + cl, ur + cr)
        ss = (pr - pl + rl * ul * (sl - ul) - rr * ur * (sr - ur)) / (rl * (sl - ul) - rr * (sr - ur))

        def cons(r, u, v, p):
            E = p / (gamma - 1) + 0.5 * r * (u * u + v * v)
            return np.array([r, r * u, r * v, E])

        def flux(r, u, v, p):
            E = p / (gamma - 1) + 0.5 * r * (u * u + v * v)
            return np.array([r * u, r * u * u + p, r * u * v, u * (E + p)])

        def star(r, u, v, p, s):
            E = p / (gamma - 1) + 0.5 * r * (u * u + v * v)
            f = r * (s - u) / (s - ss)
            return f * np.array([1.0, ss, v, E / r + (ss - u) * (ss + p / (r * (s - u)))])

        L, R = (rl, ul, vl, pl), (rr, ur, vr, pr)
        if 0 <= sl:
            F = flux(*L)
        elif sl <= 0 <= ss:
            F = flux(*L) + sl * (star(*L, sl) - cons(*L))
        elif ss <= 0 <= sr:
            F = flux(*R) + sr * (star(*R, sr) - cons(*R))
        else:
            F = flux(*R)
        # local (normal, tangential) -> grid components
        out[0, i], out[n, i], out[t, i], out[3, i] = F[0], F[1], F[2], F[3]
    return out


@pytest.mark.parametrize("axis", [0, 1])
def test_hllc_matches_independent_toro_implementation(axis):
    """500 random pairs (subsonic and supersonic, both directions, density and pressure ratios up to
    20) against the independent per-face implementation above, rtol 1e-12 (round-off of a few tens of
    operations on O(1) quantities is ~1e-14; atol 1e-12 of the smallest component scale for fluxes
    that cancel to ~0)."""
    rng = np.random.default_rng(40 + axis)
    n = 500
    WL, WR = _random_states(rng, n), _random_states(rng, n)
    WL[1:3] *= rng.choice([0.3, 1.0, 3.0], (2, n))
    WR[1:3] *= rng.choice([0.3, 1.0, 3.0], (2, n))
    F = hllc_flux(WL, WR, 1.4, axis)
    G = _toro_hllc(WL, WR, 1.4, axis)
    scale = np.abs(G).max(axis=1, keepdims=True)
    np.testing.assert_allclose(F, G, rtol=1e-12, atol=1e-12 * scale.min())
    # the sample covers all four regions of the wave fan
    cl, cr = np.sqrt(1.4 * WL[3] / WL[0]), np.sqrt(1.4 * WR[3] / WR[0])
    sl = np.minimum(WL[1 + axis] - cl, WR[1 + axis] - cr)
    sr = np.maximum(WL[1 + axis] + cl, WR[1 + axis] + cr)
    aL, aR = WL[0] * (sl - WL[1 + axis]), WR[0] * (sr - WR[1 + axis])
    ss = (WR[3] - WL[3] + aL * WL[1 + axis] - aR * WR[1 + axis]) / (aL - aR)
    assert (sl > 0).sum() > 10 and (sr < 0).sum() > 10
    assert ((sl < 0) & (sr > 0) & (ss > 0)).sum() > 50 and ((sl < 0) & (sr > 0) & (ss < 0)).sum() > 50


def test_star_state_reports_non_convergence():
    """Newton stopped before convergence raises instead of returning an unconverged iterate (with
    maxiter = 1 the first iterate of Sod's problem is far from p* = 0.30313)."""
    from cavitypde.errors import SolverFailure
    from cavitypde.pic.exact_riemann import star_state

    with pytest.raises(SolverFailure, match="not converged in 1 iterations"):
        star_state((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 1.4, maxiter=1)
    p, u = star_state((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 1.4)
    assert p == pytest.approx(0.30313, abs=1e-5) and u == pytest.approx(0.92745, abs=1e-5)


# ------------------------------------------------------------------ compiled particle kernels
@pytest.fixture
def kernels(monkeypatch):
    """The compiled kernels; without numba their plain-Python loops stand in (same code)."""
    from cavitypde.pic import _compiled

    if not _compiled.AVAILABLE:
        monkeypatch.setattr(_compiled, "AVAILABLE", True)
        for name in ("predict_kernel", "correct_kernel", "cell_pairs_kernel", "pair_kernel", "pair_damping_kernel",
                     "exchange_kernel", "stencil_kernel", "deposit_kernel", "interpolate_kernel"):
            monkeypatch.setattr(_compiled, "compiled_" + name, getattr(_compiled, name))
    return _compiled


def test_fused_dem_substep_equals_the_numpy_oracle_on_a_settled_bed(monkeypatch, kernels):
    """A settled bed of 48 parcels (contact histories restored) shaken for 1500 sub-steps by a
    sinusoidal body force of 1.5 g up and down and 0.45 g sideways (the bed lifts off; contacts
    open, close, slide and stick; the list is rebuilt)
    by the fused compiled sub-step and by the numpy formulation: positions, velocities, spins, the
    contact histories (pairs, tangential springs of pairs and walls) and ``dissipated`` agree to
    1e-12 relative to their scales below (measured x 5e-15, v 4e-14, xi 1e-13: the bed is not
    chaotic, round-off does not grow)."""
    from cavitypde.pic.dem import DEM, DEMParams
    from cavitypde.pic.packing import PackingParams, settle

    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "0")
    pp = PackingParams(nx=8, ny=6, r=1e-3, spread=0.2, seed=3, check_every=100)
    bed = settle(pp)
    assert bed.status == 0

    def shake(compiled):
        monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "0" if compiled else "1")
        p = bed.parcels()
        d = DEM(DEMParams(kn=bed.kn, restitution=0.3, mu=0.3, skin=1e-5), p, walls=bed.walls())
        bed.restore_contacts(d)
        h = d.dt_max()
        for k in range(1500):
            a = 0.6 * 9.81 * math.sin(2 * math.pi * k / 300)
            d.substep(h, accel=(a, -9.81))
        return p, d

    (pa, da), (pb, db) = shake(False), shake(True)
    assert da.nlist.n_builds >= 20 and np.count_nonzero(da.xi) > 20 and np.count_nonzero(da.xi_wall) > 5
    # scales: the bed size; the design impact speed of the stiffness, v_c = sqrt(2 g H) (a contact
    # turns position round-off eps L into velocity round-off eps L pi/t_c, far above eps |v| of a
    # bed nearly at rest); v_c/r_min for the spins; r_min for the springs (sums of relative
    # displacements, whose round-off is that of the positions, eps L with L ~ 10 r_min)
    r_min = float(bed.r.min())
    v_c = math.sqrt(2 * pp.g * pp.ny * pp.pitch)          # as in packing.settle
    for u, z, scale in ((pb.x, pa.x, np.abs(pa.x).max()), (pb.v, pa.v, v_c), (pb.w, pa.w, v_c / r_min),
                        (db.xi, da.xi, r_min), (db.xi_wall, da.xi_wall, r_min)):
        np.testing.assert_allclose(u, z, rtol=0, atol=1e-12 * scale)
    np.testing.assert_array_equal(db.nlist.pairs, da.nlist.pairs)
    assert db.dissipated == pytest.approx(da.dissipated, rel=1e-12)
    assert da.dissipated > 0


@pytest.mark.parametrize("periodic", [False, True])
def test_fused_dem_substep_equals_the_numpy_oracle_step_by_step(monkeypatch, kernels, periodic):
    """One DEM advanced by both paths in turn from the same state, sub-step by sub-step (so chaos
    cannot amplify round-off): forces, torques, dissipative parts, springs, velocities, positions
    (wrapped across periodic edges) and the energy counter agree to 1e-12 relative, with a constant
    external force, gravity, sliding and sticking contacts and rebuilds."""
    from cavitypde.pic.dem import DEM, DEMParams
    from cavitypde.pic.parcels import Parcels

    rng = np.random.default_rng(5)
    box = np.array([0.5, 0.4])
    n = 150
    p = Parcels.from_radii(rng.uniform(0, 1, (n, 2)) * box, rng.uniform(0.8, 1.2, n) * 0.02, 1.0)
    p.v[:] = rng.normal(0, 0.1, (n, 2))
    p.w[:] = rng.normal(0, 1.0, n)
    walls = [] if periodic else [(0, 0.0, 1.0), (0, 0.5, -1.0), (1, 0.0, 1.0), (1, 0.4, -1.0)]
    d = DEM(DEMParams(kn=50.0, restitution=0.7, mu=0.4, skin=0.005), p, walls=walls,
            box=tuple(box) if periodic else None)
    h = d.dt_max()
    f = rng.normal(0, 0.1, (n, 2))
    names = ("F", "T", "D", "TD", "xi", "xi_wall")
    for k in range(60):
        state = (p.x.copy(), p.v.copy(), p.w.copy(), {a: getattr(d, a).copy() for a in names},
                 d.dissipated, d.nlist.pairs.copy(), None if d.nlist.x_ref is None else d.nlist.x_ref.copy(),
                 d._eta, d._eta_w, d._fresh)
        out = []
        for compiled in (False, True):
            x, v, w, arr, diss, pairs, xref, eta, eta_w, fresh = state
            p.x[:], p.v[:], p.w[:] = x, v, w
            for a in names:
                setattr(d, a, arr[a].copy())
            d.dissipated, d._eta, d._eta_w, d._fresh = diss, eta, eta_w, fresh
            d.nlist.pairs, d.nlist.x_ref = pairs.copy(), None if xref is None else xref.copy()
            monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "0" if compiled else "1")
            d.substep(h, f, (0.0, -9.81))
            out.append((p.x.copy(), p.v.copy(), p.w.copy(), {a: getattr(d, a).copy() for a in names},
                        d.dissipated, d.nlist.pairs.copy()))
        (x0, v0, w0, a0, e0, P0), (x1, v1, w1, a1, e1, P1) = out
        np.testing.assert_array_equal(P1, P0)
        for u, z in [(x1, x0), (v1, v0), (w1, w0)] + [(a1[a], a0[a]) for a in names]:
            if z.size:
                np.testing.assert_allclose(u, z, rtol=0, atol=1e-12 * max(np.abs(z).max(), 1e-300))
        assert e1 == pytest.approx(e0, rel=1e-12, abs=1e-300)
    assert d.nlist.n_builds >= 2 and np.count_nonzero(d.xi) > 20
    if periodic:
        assert np.all((p.x >= 0) & (p.x < box))
