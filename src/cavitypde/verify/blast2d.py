"""``blast2d``: a cylindrical explosion on a square grid against a fine 1-D radial solution.

Toro's 2-D explosion (Toro 2009, section 17.1.1), dimensionless, gamma = 1.4: (rho, u, p) = (1, 0, 1)
inside r < 0.4 and (0.125, 0, 0.1) outside, run to t = 0.2.  The quarter [0, 1]^2 is computed on
N x N cells (default N = 100) with symmetry planes at x = 0 and y = 0 and open sides at x = 1, y = 1
(far field = the outer state); initial cells cut by the circle get the area-weighted average
(8 x 8 sub-samples).

Reference: the radial equations with the geometric source terms,

    d(r U)/dt + d(r F(U))/dr = (0, p, 0)^T,        U = (rho, rho u, rho E),

are exactly the phase-weighted equations (2.1)-(2.3) with alpha_g = r (the nozzling term P d(alpha)/dr
is the geometric source p): the reference runs the same solver on a 1-D grid of max(2000, 20 N) cells
with alpha = r at cell centres and r at the faces (0 on the axis).  The radial reference therefore
shares the kernels but not the geometry: the 2-D run has no source terms and must produce the
cylindrical symmetry by itself.

Check: the L1 density errors (1/R) int_0^R |rho_2D - rho_ref| dr, R = 0.9, along the x axis, the
y axis and the diagonal, and the axis-diagonal difference, all below tol(N) = 0.02 (100/N)^0.75.  The
constant comes from Sod's tube (L1 = 2.4e-3 at 400 cells with order 0.83 for minmod MUSCL-HLLC,
i.e. 7.8e-3 at 100 cells, doubled for the doubled wave content, a shock and a contact of two
discontinuities and the cylindrical focusing); the exponent 0.75 is the minimum order accepted for Sod.
Run at N/2 and N, the errors must also decrease.
"""

from __future__ import annotations

import numpy as np

from cavitypde.errors import CavityInputError, SolverFailure
from cavitypde.pic.gas import solve
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import budget, gas_field, record

INNER = (1.0, 0.0, 1.0)
OUTER = (0.125, 0.0, 0.1)
R0 = 0.4
T_END = 0.2
R_MAX = 0.9


def tolerance(n):
    """Accepted L1 density error at N cells a side (see the module docstring)."""
    return 0.02 * (100.0 / n) ** 0.75


def radial_reference(nr, t_end=T_END, limiter="minmod", cfl=0.5):
    """1-D cylindrical solution on ``nr`` cells of [0, 1]; returns (r, rho, u, p) at cell centres."""
    pr = GasParams(nx=nr, ny=1, lx=1.0, ly=1.0 / nr, bc=("symmetry", "open", "symmetry", "symmetry"),
                   p_far=OUTER[2], rho_far=OUTER[0], limiter=limiter, cfl=cfl)
    r = pr.x_centres()
    rf = np.arange(nr + 1) / nr
    alpha = r[:, None].copy()
    afy = np.repeat(alpha, 2, axis=1)
    W = np.zeros((4, nr, 1))
    inside = r < R0
    W[0, :, 0] = np.where(inside, INNER[0], OUTER[0])
    W[3, :, 0] = np.where(inside, INNER[2], OUTER[2])
    faces = (rf[:, None], afy)
    res = solve(budget(pr, W, t_end, alpha_g=alpha, alpha_faces=faces), W, t_end, alpha_g=alpha,
                alpha_faces=faces)
    if res.status != 0:
        raise SolverFailure(f"radial reference: {res.message}", where="verify.blast2d")
    Wn = res.W[-1][:, :, 0]
    return r, Wn[0], Wn[1], Wn[3]


def blast_run(n, limiter="minmod", cfl=0.5):
    """2-D quarter-plane run on n x n cells; returns (x, W (4, n, n), result)."""
    pr = GasParams(nx=n, ny=n, lx=1.0, ly=1.0, bc=("symmetry", "open", "symmetry", "open"),
                   p_far=OUTER[2], rho_far=OUTER[0], limiter=limiter, cfl=cfl)
    x = pr.x_centres()
    h = 1.0 / n
    sub = (np.arange(8) + 0.5) / 8 * h
    xs = (x[:, None] - 0.5 * h + sub[None, :]).ravel()
    XS, YS = np.meshgrid(xs, xs, indexing="ij")
    f = (np.hypot(XS, YS) < R0).reshape(n, 8, n, 8).mean(axis=(1, 3))
    W = np.zeros((4, n, n))
    W[0] = f * INNER[0] + (1 - f) * OUTER[0]
    W[3] = f * INNER[2] + (1 - f) * OUTER[2]
    res = solve(budget(pr, W, T_END), W, T_END)
    return x, res.W[-1], res


def _l1(r, rho, r_ref, rho_ref):
    keep = r <= R_MAX
    dr = np.diff(r).mean()
    return float(np.sum(np.abs(rho[keep] - np.interp(r[keep], r_ref, rho_ref))) * dr / R_MAX)


def profiles(n, ref, cfl=0.5):
    """Errors (x axis, y axis, diagonal, axis-diagonal) and the profiles of an n x n run."""
    r_ref, rho_ref = ref
    x, W, res = blast_run(n, cfl=cfl)
    h = 1.0 / n
    rx = np.hypot(x, 0.5 * h)
    rho_x, rho_y = W[0, :, 0], W[0, 0, :]
    rd = np.sqrt(2.0) * x
    rho_d = W[0, np.arange(n), np.arange(n)]
    ex = _l1(rx, rho_x, r_ref, rho_ref)
    ey = _l1(rx, rho_y, r_ref, rho_ref)
    ed = _l1(rd, rho_d, r_ref, rho_ref)
    ead = _l1(rx, rho_x, rd, rho_d)
    prof = {"r_axis": rx, "rho_x_axis": rho_x, "rho_y_axis": rho_y,
            "rho_diagonal": np.interp(rx, rd, rho_d), "rho_radial_ref": np.interp(rx, r_ref, rho_ref)}
    return (ex, ey, ed, ead), prof, res


def run(cells=None, cfl=None):
    """Cylindrical explosion; see the module docstring."""
    n = 100 if cells is None else int(cells)
    if n < 20:
        raise CavityInputError(f"--cells = {n} is out of range: accepted >= 20 for blast2d")
    cfl = 0.5 if cfl is None else cfl
    r_ref, rho_ref, _, _ = radial_reference(max(2000, 20 * n), cfl=cfl)
    ref = (r_ref, rho_ref)
    (ex, ey, ed, ead), prof, res = profiles(n, ref, cfl)
    (cx, cy, cd, cad), _, res_half = profiles(n // 2, ref, cfl)
    err = max(ex, ey, ed, ead)
    coarse = max(cx, cy, cd, cad)
    tol = tolerance(n)
    plot = [("r_axis", [("rho_x_axis", "o", "x axis"), ("rho_y_axis", "x", "y axis"),
                        ("rho_diagonal", "s", "diagonal"), ("rho_radial_ref", "-", "1-D radial")],
             "density")]
    floors = res.n_floor_rho + res.n_floor_p
    status = max(abs(res.status), abs(res_half.status))
    return record("blast2d", err, tol, f"max L1 density error (x, y, diagonal, axis-diagonal) at {n}^2",
                  prof, plot,
                  passed=err <= tol and coarse <= tolerance(n // 2) and err < coarse and floors == 0
                  and status == 0,
                  errors={"x_axis": ex, "y_axis": ey, "diagonal": ed, "axis_vs_diagonal": ead},
                  errors_half={"x_axis": cx, "y_axis": cy, "diagonal": cd, "axis_vs_diagonal": cad},
                  tolerance_half=tolerance(n // 2), cells=[n // 2, n], n_steps=res.n_steps,
                  floor_hits=floors, status=status, params=res.params.to_dict(),
                  field=gas_field(res.params, res.W[-1], 1.0))
