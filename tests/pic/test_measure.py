"""Cavity measurement kernels (pic/measure.py) on synthetic parcel sets and gas fields with known answers."""

import math

import numpy as np
import pytest

from cavitypde.pic import measure as ms

C = np.array([0.3, 0.5])          # injection point, off the origin on purpose


def _ray_min(x, r, centre, n_dir, rays=4001):
    """Independent reference: nearest disk point in each sector by casting ``rays`` rays across it
    (sector edges included) and taking the nearest ray-disk intersection."""
    out = np.full(n_dir, np.inf)
    h = 2 * math.pi / n_dir
    d = x - centre
    for k in range(n_dir):
        th = k * h + np.linspace(-h / 2, h / 2, rays)
        e = np.stack([np.sin(th), -np.cos(th)], axis=1)            # (rays, 2)
        b = e @ d.T                                                 # (rays, P) projection
        c = np.sum(d * d, axis=1) - r * r                           # (P,)
        disc = b * b - c[None, :]
        t = b - np.sqrt(np.maximum(disc, 0))
        t = np.where(c[None, :] <= 0, 0.0, t)                       # the ray starts inside the disk
        ok = (disc >= 0) & ((t >= 0) | (c[None, :] <= 0))
        out[k] = np.min(np.where(ok, np.maximum(t, 0), np.inf))
    return out


def test_directions_follow_the_model():
    """theta = 0 straight down, pi/2 towards +x, pi straight up (x = R sin theta, z = -R cos theta)."""
    th = ms.direction_angles(np.array([0.0, 1.0, 0.0, -1.0]), np.array([-1.0, 0.0, 1.0, 0.0]))
    assert th == pytest.approx([0.0, math.pi / 2, math.pi, 3 * math.pi / 2])
    assert ms.bin_centres(4) == pytest.approx([0, math.pi / 2, math.pi, 3 * math.pi / 2])


def test_ring_with_one_parcel_per_sector_gives_its_inner_radius_exactly():
    """Disks of radius r centred at R_in + r on each sector's centre line: the nearest granular
    point of every sector is R_in (the neighbours' disks reach the sector only farther out), the
    outer radius R_in + 2 r, R_eff = R_in."""
    n, R_in, r = 64, 0.05, 2e-3
    th = ms.bin_centres(n)
    rho = R_in + r
    x = C + rho * np.stack([np.sin(th), -np.cos(th)], axis=1)
    rr = np.full(n, r)
    R = ms.cavity_radii(x, rr, C, n)
    assert R == pytest.approx(np.full(n, R_in), rel=1e-13)
    assert ms.outer_radii(x, rr, C, n) == pytest.approx(np.full(n, R_in + 2 * r), rel=1e-13)
    assert ms.effective_radius(R) == pytest.approx(R_in, rel=1e-13)


def test_nearest_point_matches_ray_casting_on_random_disks():
    """Random disks (some straddling sectors, some near the injection point): the closed form equals
    the nearest hit of densely cast rays, to the ray spacing's resolution."""
    rng = np.random.default_rng(7)
    n = 16
    P = 60
    ang = rng.uniform(0, 2 * math.pi, P)
    d = rng.uniform(0.01, 0.05, P)
    x = C + d[:, None] * np.stack([np.sin(ang), -np.cos(ang)], axis=1)
    r = rng.uniform(1e-3, 6e-3, P)
    R = ms.cavity_radii(x, r, C, n)
    ref = _ray_min(x, r, C, n)
    assert np.all(R <= ref + 1e-12)                  # the closed form is the infimum
    # rays 2 pi/(16 * 4000) apart: a ray misses the nearest point by at most d h^2/8-ish plus a
    # tangency term sqrt(2 r d dphi) ~ 1e-4 m for the grazing sectors
    assert np.max(ref - R) < 2e-4
    assert np.median(ref - R) < 1e-6


def test_disk_covering_the_injection_point_gives_zero():
    x = np.array([C + [0.001, 0.0]])
    assert ms.cavity_radii(x, np.array([0.002]), C, 8) == pytest.approx(np.zeros(8))


def test_ellipse_sector_minima_and_area():
    """Dense tiny disks on the ellipse x^2/a^2 + z^2/b^2 = 1 around the injection point: each
    sector's radius is the ellipse's smallest polar radius rho(theta) over the sector less r (to the
    spacing of the disks), and R_eff lies between the sector-minimum and sector-maximum areas of the
    exact ellipse (bounds of the binning), which bracket sqrt(a b)."""
    a, b, n, r = 0.06, 0.03, 64, 1e-5
    s = np.linspace(0, 2 * math.pi, 20000, endpoint=False)
    x = C + np.stack([a * np.sin(s), -b * np.cos(s)], axis=1)
    R = ms.cavity_radii(x, np.full(s.size, r), C, n)

    def rho(th):
        return 1.0 / np.sqrt(np.sin(th) ** 2 / a**2 + np.cos(th) ** 2 / b**2)

    h = 2 * math.pi / n
    lo = np.array([rho(k * h + np.linspace(-h / 2, h / 2, 2001)).min() for k in range(n)])
    hi = np.array([rho(k * h + np.linspace(-h / 2, h / 2, 2001)).max() for k in range(n)])
    spacing = 2 * math.pi * a / s.size
    assert R == pytest.approx(lo - r, abs=spacing)
    A = ms.outline_area(R)
    assert ms.outline_area(lo) - 1e-9 <= A + 2 * math.pi * a * (r + spacing)
    assert A <= ms.outline_area(hi)
    assert ms.outline_area(lo) <= math.pi * a * b <= ms.outline_area(hi)


def test_half_empty_and_empty_sectors():
    """A sector whose half holds material at R1 and whose other half is empty measures R1 (the
    nearest material in it, not an average); a sector without any disk is inf, filled by the
    periodic linear interpolation of its neighbours, and counted."""
    n = 8
    h = 2 * math.pi / n
    R1, r = 0.04, 1e-4
    # sector 0 spans [-h/2, h/2]: tiny disks (each subtending 5e-3 rad) on its left half at R1 + r, sectors 2..7
    # filled at 0.05; sector 1 left empty
    rows, rads = [], []
    for th in np.linspace(-h / 2 + 5e-3, -5e-3, 200):
        rows.append(C + (R1 + r) * np.array([np.sin(th), -np.cos(th)]))
        rads.append(r)
    for k in range(2, n):
        for th in k * h + np.linspace(-h / 2 + 5e-3, h / 2 - 5e-3, 200):
            rows.append(C + (0.05 + r) * np.array([np.sin(th), -np.cos(th)]))
            rads.append(r)
    x, rr = np.array(rows), np.array(rads)
    R = ms.cavity_radii(x, rr, C, n)
    assert R[0] == pytest.approx(R1, rel=1e-9)
    assert np.isinf(R[1])
    filled, n_bad = ms.fill_empty(R)
    assert n_bad == 1
    assert filled[1] == pytest.approx(0.5 * (R[0] + R[2]), rel=1e-12)
    assert filled[[0, 2, 3]] == pytest.approx(R[[0, 2, 3]])
    assert np.isnan(ms.outer_radii(x, rr, C, n)[1])


def _grid(n, half):
    h = 2 * half / n
    xc = C[0] - half + (np.arange(n) + 0.5) * h
    yc = C[1] - half + (np.arange(n) + 0.5) * h
    return xc, yc, h


def test_cavity_cells_and_pressure():
    """Cells with centres inside the outline; the cavity pressure is the alpha_g-weighted mean over
    them: uniform 3 P0 inside and 1 P0 outside gives 3 P0 exactly; a cavity smaller than a cell
    still holds the injection cell."""
    xc, yc, h = _grid(41, 0.1)
    R = np.full(64, 0.05)
    cells = ms.cavity_cells(xc, yc, C, R)
    X, Y = np.meshgrid(xc - C[0], yc - C[1], indexing="ij")
    assert np.array_equal(cells, np.hypot(X, Y) < 0.05)
    P = np.where(cells, 3e5, 1e5)
    alpha = np.where(cells, 1.0, 0.4)
    assert ms.cavity_pressure(P, alpha, cells) == pytest.approx(3e5, rel=1e-14)
    tiny = ms.cavity_cells(xc, yc, C, np.full(64, 1e-4))
    assert tiny.sum() == 1 and tiny[20, 20]


def test_measure_bundles_the_kernels():
    """measure() on a synthetic snapshot: ring of one disk per sector, gas at 2 P0 in the cavity."""
    n, R_in, r = 64, 0.05, 2e-3
    th = ms.bin_centres(n)
    x = C + (R_in + r) * np.stack([np.sin(th), -np.cos(th)], axis=1)
    vp = 3.0 * np.stack([np.sin(th), -np.cos(th)], axis=1)          # radial 3 m/s
    xc, yc, h = _grid(60, 0.1)
    X, Y = np.meshgrid(xc - C[0], yc - C[1], indexing="ij")
    inside = np.hypot(X, Y) < R_in
    snap = {"x_c": xc, "y_c": yc, "rho": np.full((60, 60), 1.18), "u": np.zeros((60, 60)),
            "v": np.zeros((60, 60)), "P": np.where(inside, 2e5, 1e5), "alpha_g": np.ones((60, 60)),
            "x_p": x, "v_p": vp, "r_p": np.full(n, r)}
    m = ms.measure(snap, C, n)
    assert m["R_eff"] == pytest.approx(R_in, rel=1e-12)
    assert m["Rdot_eff"] == pytest.approx(3.0, rel=1e-12)
    assert m["R_outer"] == pytest.approx(R_in + 2 * r, rel=1e-12)
    assert m["P_c"] == pytest.approx(2e5, rel=1e-14)
    assert m["A_c"] == pytest.approx(math.pi * R_in**2, rel=1e-12) and m["n_empty"] == 0
    assert m["M_c"] == pytest.approx(1.18 * math.pi * R_in**2, rel=1e-12)
    light = ms.measure(snap, C, n, full=False)
    assert "R_outer" not in light and light["P_c"] == m["P_c"] and light["M_c"] == m["M_c"]


# prescribed expanding cavity with a known leak-off (the closed model's eq. 3.8 run backwards)
R0, V, ACC, T_END = 0.03, 5.0, -800.0, 2e-3          # R(t) = R0 + V t + ACC t^2/2 [m]
RHO0, TAU = 4.0, 4e-3                                 # rho_c(t) = RHO0 exp(-t/TAU) [kg/m^3]
U0 = 1.5                                              # u_l(t) = U0 (1 - t/T_END) + 0.5 sin(2 pi t/T_END) [m/s]


def _R(t):
    return R0 + V * t + 0.5 * ACC * t * t


def _rho(t):
    return RHO0 * np.exp(-np.asarray(t, float) / TAU)


def _u(t):
    return U0 * (1 - t / T_END) + 0.5 * math.sin(2 * math.pi * t / T_END)


def _prescribed_snapshot(t, n_dir=64, r=2e-3, n=90, L=0.12):
    """Snapshot of the prescribed cavity at t: one disk per sector touching R(t), gas of density
    rho_c(t) with a smeared wall (alpha_g 0.8 in the band of 1.5 cells inside R, 0.4 outside) and
    outside the cavity a density that is not the cavity's (the measurement must not see it)."""
    R = _R(t)
    th = ms.bin_centres(n_dir)
    x = C + (R + r) * np.stack([np.sin(th), -np.cos(th)], axis=1)
    h = L / n
    xc = C[0] - L / 2 + h * (np.arange(n) + 0.5)
    yc = C[1] - L / 2 + h * (np.arange(n) + 0.5)
    X, Y = np.meshgrid(xc - C[0], yc - C[1], indexing="ij")
    d = np.hypot(X, Y)
    alpha = np.where(d < R - 1.5 * h, 1.0, np.where(d < R, 0.8, 0.4))
    rho = np.where(d < R, _rho(t), 1.18 + 50 * (d - R))
    z = np.zeros((n, n))
    return {"x_c": xc, "y_c": yc, "rho": rho, "u": z, "v": z, "P": rho * 287.0 * 300.0, "alpha_g": alpha,
            "x_p": x, "v_p": np.zeros_like(x), "r_p": np.full(n_dir, r)}


def _injected(t):
    """M_inj(t) = M_c(t) - M_c(0) + int_0^t rho_c 2 pi R u_l dt' (eq. 3.8 integrated) [kg/m]."""
    from scipy.integrate import quad
    leaked = quad(lambda s: _rho(s) * 2 * math.pi * _R(s) * _u(s), 0.0, t, epsabs=0, epsrel=1e-13)[0]
    return _rho(t) * math.pi * _R(t) ** 2 - RHO0 * math.pi * R0**2 + leaked


def _measured_leak(n_samples, extra=None):
    t = np.linspace(0.0, T_END, n_samples)
    if extra is not None:                   # a non-uniform set, as t_inj inserted in the output times
        t = np.sort(np.append(t, extra))
    rows = [ms.measure(_prescribed_snapshot(tk), C, 64, full=False) for tk in t]
    col = lambda k: np.array([r[k] for r in rows])  # noqa: E731
    m_inj = np.array([_injected(tk) for tk in t])
    u_l, M_leak = ms.budget_leak_off(t, m_inj, col("rho_c"), col("A_c"), col("R_eff"))
    return t, u_l, M_leak, col


def test_budget_leak_off_recovers_a_prescribed_leak_at_second_order():
    """An expanding cavity (the wall at 5 -> 3.4 m/s, the density falling) leaking a prescribed
    u_l(t) through its smeared wall: the measured leak-off equals it with an error O(dt^2) of the
    output spacing dt (np.gradient: second order inside and at the ends), observed order 2 +- 0.3;
    the leaked mass equals the prescribed integral to round-off (the area and density are exact
    here: one disk per sector on the bin centre rays, uniform cavity density)."""
    errs = []
    for n_s in (11, 21, 41):
        t, u_l, M_leak, col = _measured_leak(n_s)
        assert col("R_eff") == pytest.approx(_R(t), rel=1e-12)
        assert col("rho_c") == pytest.approx(_rho(t), rel=1e-12)
        exact_leak = np.array([_injected(tk) for tk in t]) - (_rho(t) * math.pi * _R(t) ** 2 - RHO0 * math.pi * R0**2)
        assert np.max(np.abs(M_leak - exact_leak)) <= 1e-12 * np.max(np.abs(exact_leak))
        errs.append(np.max(np.abs(u_l - np.array([_u(tk) for tk in t]))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.3), (errs, orders)
    # size of the error: the third derivative of M_leak over its rate, times dt^2 (~ (2 pi/T)^2 dt^2/3
    # of the 0.5 m/s sine on 41 samples); 0.5 % of U0 bounds it
    assert errs[-1] < 5e-3 * U0


def test_budget_leak_off_is_second_order_on_non_uniform_samples():
    """The same prescribed leak with one extra sample at an arbitrary time (0.37 T_END + a third of a
    spacing, as t_inj joins the run's uniform output times): still observed order 2 +- 0.3."""
    errs = []
    for n_s in (11, 21, 41):
        t, u_l, _, _ = _measured_leak(n_s, extra=0.37 * T_END + T_END / (3 * (n_s - 1)))
        assert t.size == n_s + 1
        errs.append(np.max(np.abs(u_l - np.array([_u(tk) for tk in t]))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.3), (errs, orders)


def test_budget_leak_off_is_not_the_wall_following_gas():
    """Without leak (M_inj = the growth of rho_c A_c) the measured u_l is 0 to round-off even though
    the wall moves at 5 m/s and the smeared wall cells change their gas content."""
    t = np.linspace(0.0, T_END, 9)
    rows = [ms.measure(_prescribed_snapshot(tk), C, 64, full=False) for tk in t]
    M_c = np.array([r["M_c"] for r in rows])
    u_l, M_leak = ms.budget_leak_off(t, M_c - M_c[0], [r["rho_c"] for r in rows], [r["A_c"] for r in rows],
                                     [r["R_eff"] for r in rows])
    assert np.max(np.abs(u_l)) < 1e-9 * V and np.all(M_leak == 0.0)


def test_budget_leak_off_edge_cases():
    u, M = ms.budget_leak_off([0.0], [0.0], [1.0], [1.0], [1.0])
    assert np.isnan(u).all() and M.tolist() == [0.0]
    # two samples: the one-sided slope; a non-positive radius gives NaN
    u, M = ms.budget_leak_off([0.0, 0.5], [0.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 0.0])
    assert u[0] == pytest.approx(2.0 / (2 * math.pi)) and np.isnan(u[1])
    with pytest.raises(ValueError, match="strictly increasing"):
        ms.budget_leak_off([0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0])


def test_budget_leak_off_is_nan_not_inf_next_to_an_unmeasured_row():
    """A row whose cavity could not be measured (R_eff = inf: every sector empty) makes its leaked
    mass infinite; the rows whose differences use it get NaN, never +-inf, and the others keep
    their values (a constant leak of 2 kg m^-1 s^-1 at rho_c = 1, R_eff = 0.01 m)."""
    t = np.linspace(0.0, 1.0, 9)
    R = np.full(9, 0.01)
    rho = np.ones(9)
    A = np.pi * R**2
    inj = 2.0 * t                           # injected = leaked: the cavity's gas stays constant
    u, _ = ms.budget_leak_off(t, inj, rho, A, R)
    assert np.allclose(u, 2.0 / (2 * np.pi * 0.01), rtol=1e-12)
    A_bad, R_bad = A.copy(), R.copy()
    A_bad[4], R_bad[4] = np.inf, np.inf
    u, _ = ms.budget_leak_off(t, inj, rho, A_bad, R_bad)
    assert not np.any(np.isinf(u))
    assert np.all(np.isnan(u[3:6]))
    assert np.allclose(u[[0, 1, 2, 6, 7, 8]], 2.0 / (2 * np.pi * 0.01), rtol=1e-12)
