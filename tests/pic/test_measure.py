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


@pytest.mark.parametrize("n", [40, 80, 160])
def test_leak_off_of_a_radial_source_flow(n):
    """Exact radial source flow of volume rate Q per unit depth at uniform density: superficial
    velocity u = Q/(2 pi r) e_r (alpha_g rho u = rho Q/(2 pi r) whatever alpha_g), so the gas leaving
    any closed curve around the source is rho Q and the leak-off velocity through the cavity wall is
    Q/(2 pi R_eff).  The face-mean fluxes of the staircase boundary converge to it at second order."""
    Q, rho, R_c = 2.0, 1.5, 0.05
    xc, yc, h = _grid(n, 0.1)
    X, Y = np.meshgrid(xc - C[0], yc - C[1], indexing="ij")
    r2 = X * X + Y * Y
    alpha = np.where(r2 < R_c**2, 1.0, 0.4)
    u = Q / (2 * math.pi) * X / r2 / alpha
    v = Q / (2 * math.pi) * Y / r2 / alpha
    R = np.full(64, R_c)
    cells = ms.cavity_cells(xc, yc, C, R)
    rho_f = np.full_like(u, rho)
    ul, m = ms.leak_off_velocity(rho_f, u, v, alpha, cells, h, h, rho, R_c)
    err = abs(m / (rho * Q) - 1)
    # midpoint rule on each face: relative error ~ (h/R)^2/24 summed over the staircase; observed
    # below 0.5 (h/R_c)^2
    assert err < 0.5 * (h / R_c) ** 2
    assert ul == pytest.approx(Q / (2 * math.pi * R_c), rel=0.5 * (h / R_c) ** 2)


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
    # gas at rest while the wall moves out at 3 m/s: relative to the wall the gas flows in at 3 m/s
    # (the cells' area differs from the cavity's, but rho_dot = 0 here)
    assert m["u_l"] == pytest.approx(-3.0, rel=1e-12) and m["n_empty"] == 0
    light = ms.measure(snap, C, n, full=False)
    assert "u_l" not in light and light["P_c"] == m["P_c"]


def test_leak_off_of_a_uniformly_expanding_cavity_is_zero():
    """Gas that only follows the expanding wall (u = r Rdot/R, uniform density falling at
    d rho/dt = -rho div u = -2 rho Rdot/R) does not leak: the flux through the fixed cell set is the
    gas swept by the wall plus the density change between the set and the wall, to round-off."""
    R_c, Rdot, rho = 0.05, 4.0, 2.0
    xc, yc, h = _grid(50, 0.1)
    X, Y = np.meshgrid(xc - C[0], yc - C[1], indexing="ij")
    cells = ms.cavity_cells(xc, yc, C, np.full(64, R_c))
    u, v = X * Rdot / R_c, Y * Rdot / R_c
    ones = np.ones_like(u)
    ul, m = ms.leak_off_velocity(rho * ones, u, v, ones, cells, h, h, rho, R_c, Rdot,
                                 rho_dot=-2 * rho * Rdot / R_c)
    assert m > 0
    assert abs(ul) < 1e-12 * Rdot
