r"""Cavity measurement from a particle-solver state (pure functions of arrays, SI units).

What the closed models call the cavity, measured on the parcels and the gas of one snapshot:

Directions and bins
    theta = 0 points straight down (-y) from the injection point, theta = pi straight up (towards
    the free surface of a buried case), increasing counter-clockwise seen with x to the right and y
    up: the direction of theta is ``(sin theta, -cos theta)`` (SPEC.md, per-direction model).  The
    ``n_dir`` directions theta_k = 2 pi k/n_dir are the model's; bin k is the sector
    [theta_k - pi/n_dir, theta_k + pi/n_dir).

Cavity radius R(theta_k) (:func:`cavity_radii`)
    The distance from the injection point to the nearest point of granular material in sector k,
    the granular material being the parcels' collision disks (centre x_j, radius r_j).  For a disk at
    distance d_j and angle phi_j, the nearest of its points inside the sector lies on the sector's
    ray closest in angle to phi_j (offset Delta >= 0, 0 when phi_j is inside the sector): at
    d cos(Delta) - sqrt(r^2 - d^2 sin^2 Delta) if d sin(Delta) < r (and cos Delta > 0), else the disk
    does not reach into the sector; a disk that covers the injection point gives 0.  This is SPEC.md's
    "distance from the injection point to the nearest parcel in that angular bin" made exact for bins
    narrower than a parcel (early on the cavity is a few mm and a bin subtends 0.1 R): the answer does
    not depend on the gas grid or the deposition kernel, unlike the alpha_g = (1 + alpha_bed)/2 crossing,
    which the 3-cell kernel smears over +-1.5 cells (6 mm on the paper's grid, more than R0).  The
    collision disks touch in the packed bed (the packing holds them at their settled contacts), so
    a ray does not see through the first layer.  An empty sector (the ring broken through, or no
    parcel there) gives ``inf`` for R and NaN for the outer radius; see :func:`fill_empty`.
Outer radius R_m(theta_k) (:func:`outer_radii`)
    The farthest point of a collision disk in sector k, d cos(Delta) + sqrt(r^2 - d^2 sin^2 Delta).
Areas (:func:`outline_area`)
    A = (1/2) sum_k R_k^2 dtheta (the model's A_c = (1/2) oint R^2 dtheta, same bins); R_eff =
    sqrt(A_c/pi); the outer ring gives sqrt(A_outer/pi), the per-direction model's effective outer radius.
Cavity cells (:func:`cavity_cells`)
    Grid cells whose centre lies inside the cavity outline (r < R(theta of the centre's bin)); the cell
    that holds the injection point always counts (early on the cavity is smaller than a cell).
Cavity pressure (:func:`cavity_pressure`)
    Mean P over the cavity cells weighted by their gas volume alpha_g A_cell.
Cavity gas mass
    M_c = rho_c A_c [kg/m, per unit depth]: the closed model's cavity gas (pure gas of the cavity
    density filling the outline), rho_c the alpha_g-weighted mean density of the cavity cells.
Leak-off velocity (:func:`budget_leak_off`)
    The closed model's u_l is defined by the cavity's gas-mass balance (eq. 3.8),
    d(rho_g A_c)/dt = -2 pi R rho_g u_l + Q_E/h_I: the volume flux of cavity gas through the moving
    wall, relative to the wall, per unit wall length (the per-direction model's sum u_k R_k dtheta
    over 2 pi R_eff).  Measured the same way, in the solver's own terms: the leaked mass
    M_leak(t) = M_inj(t) - (M_c(t) - M_c(0)) with M_inj the injected mass (the solver's counter),
    and u_l = (dM_leak/dt)/(rho_c 2 pi R_eff), the derivative taken on the output samples (second
    order, :func:`numpy.gradient`; M_leak is C^1 across t_inj where M_inj and M_c have kinks).  It is
    therefore a mean over about one output interval on either side of the sample.
    Not from the gas face fluxes of the cavity cells: the 3-cell deposition kernel smears the wall
    over the cells just inside the outline (alpha_g 0.8-0.9 there on S4), and as the wall passes,
    their alpha_g rises and stores gas that a face-flux count through a fixed cell set misses.  On
    S4 that storage, rho d(alpha_g)/dt summed over the set beyond its uniform density change, is
    1.5-1.9 m/s of u_l (the wall moves at 5-7 m/s): the former face-flux column was that much low.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["bin_centres", "direction_angles", "cavity_radii", "radial_speed", "outer_radii", "fill_empty",
           "outline_area", "effective_radius", "cavity_cells", "cavity_pressure",
           "budget_leak_off", "measure"]


def bin_centres(n_dir):
    """The model's directions theta_k = 2 pi k/n_dir [rad], shape (n_dir,)."""
    return 2.0 * math.pi * np.arange(n_dir) / n_dir


def direction_angles(dx, dy):
    """theta in [0, 2 pi) of the offsets (dx, dy) [m] from the injection point: 0 straight down
    (-y), pi/2 towards +x, pi straight up."""
    return np.mod(np.arctan2(dx, -dy), 2.0 * math.pi)


def _sector_offsets(phi, n_dir):
    """Angular distance (P, n_dir) [rad] from each angle ``phi`` (P,) to each sector (0 inside)."""
    theta = bin_centres(n_dir)
    half = math.pi / n_dir
    d = np.abs(np.mod(phi[:, None] - theta[None, :] + math.pi, 2.0 * math.pi) - math.pi)
    return np.maximum(d - half, 0.0)


def _hits(x_p, r_p, centre, n_dir, far):
    x = np.asarray(x_p, float).reshape(-1, 2)
    r = np.asarray(r_p, float).reshape(-1)
    c = np.asarray(centre, float)
    dx, dy = x[:, 0] - c[0], x[:, 1] - c[1]
    d = np.hypot(dx, dy)
    phi = direction_angles(dx, dy)
    delta = _sector_offsets(phi, n_dir)                     # (P, n)
    s = d[:, None] * np.sin(np.minimum(delta, 0.5 * math.pi))
    reach = (s < r[:, None]) & (delta < 0.5 * math.pi)
    root = np.sqrt(np.maximum(r[:, None] ** 2 - s * s, 0.0))
    proj = d[:, None] * np.cos(delta)
    hit = proj + root if far else proj - root
    inside = d <= r                                          # the disk covers the injection point
    if far:
        hit = np.where(inside[:, None], d[:, None] + r[:, None], hit)
        reach = reach | inside[:, None]
    else:
        hit = np.where(inside[:, None], 0.0, hit)
        reach = reach | inside[:, None]
    return hit, reach


def cavity_radii(x_p, r_p, centre, n_dir, return_index=False):
    """R(theta_k) [m], shape (n_dir,): nearest collision-disk point in each sector (module docstring).

    ``x_p`` (N, 2) [m] parcel centres, ``r_p`` (N,) [m] collision radii, ``centre`` (2,) [m] the
    injection point.  Sectors no disk reaches are ``inf``.  With ``return_index`` also the index of
    the nearest parcel of each sector (-1 where empty).
    """
    x = np.asarray(x_p, float).reshape(-1, 2)
    r = np.asarray(r_p, float).reshape(-1)
    if len(r) == 0:
        R = np.full(n_dir, np.inf)
        return (R, np.full(n_dir, -1)) if return_index else R
    # exact shortcut: a disk whose nearest point (d - r) lies beyond every sector's answer cannot be
    # the nearest in any sector; try the disks up to a bound q first and accept if max R <= q
    c = np.asarray(centre, float)
    near = np.hypot(x[:, 0] - c[0], x[:, 1] - c[1]) - r
    order = np.sort(near)
    for q in (order[min(len(order) - 1, 4 * n_dir)], np.inf):
        sel = np.flatnonzero(near <= q)
        hit, reach = _hits(x[sel], r[sel], c, n_dir, far=False)
        hit = np.where(reach, hit, np.inf)
        j = np.argmin(hit, axis=0)
        R = hit[j, np.arange(n_dir)]
        if np.all(R <= q):
            break
    if not return_index:
        return R
    return R, np.where(np.isfinite(R), sel[j], -1)


def radial_speed(x_p, v_p, centre, index):
    """Radial velocity [m/s] (away from ``centre``) of the parcels ``index`` (n_dir,), NaN for -1:
    the wall speed dR_k/dt of each sector from its nearest parcel."""
    index = np.asarray(index)
    out = np.full(index.shape, np.nan)
    ok = index >= 0
    if ok.any():
        x = np.asarray(x_p, float)[index[ok]] - np.asarray(centre, float)
        v = np.asarray(v_p, float)[index[ok]]
        d = np.hypot(x[:, 0], x[:, 1])
        out[ok] = np.where(d > 0, np.einsum("ij,ij->i", x, v) / np.where(d > 0, d, 1.0), 0.0)
    return out


def outer_radii(x_p, r_p, centre, n_dir):
    """Outer radius of the granular material per sector [m], (n_dir,): the farthest collision-disk
    point in each sector (NaN where no disk reaches)."""
    if len(np.asarray(r_p).reshape(-1)) == 0:
        return np.full(n_dir, np.nan)
    hit, reach = _hits(x_p, r_p, centre, n_dir, far=True)
    out = np.max(np.where(reach, hit, -np.inf), axis=0)
    return np.where(np.isfinite(out), out, np.nan)


def fill_empty(R):
    """Replace non-finite entries of a per-sector radius (n_dir,) by the periodic linear
    interpolation between the nearest finite neighbours; returns (filled, number replaced).  All
    non-finite: returned unchanged."""
    R = np.asarray(R, float)
    ok = np.isfinite(R)
    n_bad = int(np.count_nonzero(~ok))
    if n_bad == 0 or not ok.any():
        return R.copy(), n_bad
    n = R.size
    k = np.arange(n)
    kk = np.concatenate([k[ok] - n, k[ok], k[ok] + n])
    vv = np.tile(R[ok], 3)
    out = R.copy()
    out[~ok] = np.interp(k[~ok], kk, vv)
    return out, n_bad


def outline_area(R):
    """(1/2) sum_k R_k^2 dtheta [m^2] of a per-sector radius (n_dir,) (the model's A_c)."""
    R = np.asarray(R, float)
    return 0.5 * float(np.sum(R * R)) * 2.0 * math.pi / R.size


def effective_radius(R):
    """sqrt(A/pi) [m] of the outline R (n_dir,)."""
    return math.sqrt(outline_area(R) / math.pi)


def cavity_cells(x_c, y_c, centre, R):
    """Bool (nx, ny): cells whose centre lies inside the outline ``R`` (n_dir,) around ``centre``,
    plus the cell holding ``centre``.  ``x_c`` (nx,), ``y_c`` (ny,) cell centres [m] of a uniform grid."""
    x_c, y_c = np.asarray(x_c, float), np.asarray(y_c, float)
    c = np.asarray(centre, float)
    R = np.asarray(R, float)
    n = R.size
    X, Y = np.meshgrid(x_c - c[0], y_c - c[1], indexing="ij")
    d = np.hypot(X, Y)
    th = direction_angles(X, Y)
    k = np.mod(np.floor(th / (2.0 * math.pi / n) + 0.5).astype(int), n)
    inside = d < R[k]
    hx = (x_c[1] - x_c[0]) if x_c.size > 1 else np.inf
    hy = (y_c[1] - y_c[0]) if y_c.size > 1 else np.inf
    i = int(np.clip(np.floor((c[0] - (x_c[0] - 0.5 * hx)) / hx), 0, x_c.size - 1)) if x_c.size > 1 else 0
    j = int(np.clip(np.floor((c[1] - (y_c[0] - 0.5 * hy)) / hy), 0, y_c.size - 1)) if y_c.size > 1 else 0
    inside[i, j] = True
    return inside


def cavity_pressure(P, alpha_g, cells):
    """Mean pressure [Pa] over the cavity ``cells`` (bool (nx, ny)) weighted by alpha_g."""
    w = np.where(cells, alpha_g, 0.0)
    return float(np.sum(w * P) / np.sum(w))


def budget_leak_off(t, injected_mass, rho_c, A_c, R_eff):
    """Leak-off velocity u_l [m/s] of the closed model (eq. 3.8) from the cavity gas-mass budget.

    ``t`` (n,) [s] strictly increasing sample times; ``injected_mass`` (n,) [kg/m] the gas injected
    up to t (per unit depth); ``rho_c`` (n,) [kg/m^3] the cavity gas density; ``A_c`` (n,) [m^2] the
    cavity area; ``R_eff`` (n,) [m] sqrt(A_c/pi).  Returns (u_l, M_leak): M_leak (n,) [kg/m] the
    mass leaked through the cavity wall since t[0], M_inj - (rho_c A_c - rho_c[0] A_c[0]), and
    u_l = (dM_leak/dt)/(rho_c 2 pi R_eff), the derivative by second-order differences on the
    samples (first order with two samples; NaN with fewer, where R_eff or rho_c is not a
    positive finite number, and where the difference is not finite).
    """
    t = np.asarray(t, float)
    M_c = np.asarray(rho_c, float) * np.asarray(A_c, float)
    M_leak = np.asarray(injected_mass, float) - (M_c - M_c[0]) if t.size else np.zeros(0)
    if t.size < 2:
        return np.full(t.shape, np.nan), M_leak
    if not np.all(np.diff(t) > 0):
        raise ValueError("budget_leak_off: sample times must be strictly increasing")
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.gradient(M_leak, t, edge_order=2 if t.size > 2 else 1)
        per = np.asarray(rho_c, float) * 2.0 * math.pi * np.asarray(R_eff, float)
        ok = np.isfinite(per) & (per > 0) & np.isfinite(rate)
        u_l = np.where(ok, rate / np.where(ok, per, 1.0), np.nan)
    return u_l, M_leak


def measure(snap, centre, n_dir, full=True):
    """All cavity quantities of one snapshot (the dict of :meth:`cavitypde.pic.cavity.CavityRun.snapshot`).

    Returns a dict: ``R_dir`` (n_dir,) [m] (empty sectors filled, :func:`fill_empty`), ``Rdot_dir``
    (n_dir,) [m/s] (radial speed of each sector's nearest parcel), ``n_empty`` sectors, ``R_eff`` [m],
    ``Rdot_eff`` [m/s] (d R_eff/dt from the R_k and their speeds), ``P_c`` [Pa], ``rho_c`` [kg/m^3],
    ``n_cells``, ``A_c`` [m^2] (outline area, inf when a sector is unbounded), ``M_c`` = rho_c A_c
    [kg/m]; with ``full`` also ``R_outer_dir`` (n_dir,) [m], ``R_outer`` [m] (effective, from the
    outer area).  The leak-off needs the time series: :func:`budget_leak_off`.
    """
    R_raw, idx = cavity_radii(snap["x_p"], snap["r_p"], centre, n_dir, return_index=True)
    R, n_empty = fill_empty(R_raw)
    Rdot_dir, _ = fill_empty(radial_speed(snap["x_p"], snap["v_p"], centre, idx))
    R_eff = effective_radius(R) if np.all(np.isfinite(R)) else math.inf
    # d R_eff/dt = sum R_k R_k' dtheta/(2 pi R_eff), R_eff = sqrt(A_c/pi)
    Rdot = (float(np.sum(R * Rdot_dir)) * 2.0 * math.pi / n_dir / (2.0 * math.pi * R_eff)
            if 0 < R_eff < math.inf else math.nan)
    x_c, y_c = snap["x_c"], snap["y_c"]
    cells = cavity_cells(x_c, y_c, centre, R)
    a = snap["alpha_g"]
    P_c = cavity_pressure(snap["P"], a, cells)
    rho_c = cavity_pressure(snap["rho"], a, cells)
    A_c = math.pi * R_eff**2 if math.isfinite(R_eff) else math.inf    # R_eff = sqrt(A_c/pi)
    out = {"R_dir": R, "Rdot_dir": Rdot_dir, "n_empty": n_empty, "R_eff": R_eff, "Rdot_eff": Rdot,
           "P_c": P_c, "rho_c": rho_c, "n_cells": int(cells.sum()), "A_c": A_c, "M_c": rho_c * A_c}
    if not full:
        return out
    Ro, _ = fill_empty(outer_radii(snap["x_p"], snap["r_p"], centre, n_dir))
    R_out = effective_radius(Ro) if np.all(np.isfinite(Ro)) else math.nan
    out.update({"R_outer_dir": Ro, "R_outer": R_out})
    return out
