r"""Grid <-> parcel mapping of CMP-PIC: one quadratic B-spline kernel for deposition and interpolation.

Kernel
------
The tensor product of the quadratic B-spline in cell units, centred on the parcel:
with xi = (x - x0)/dx - 1/2 the position in cell-centre units, i = round(xi) the nearest cell and
f = xi - i in [-1/2, 1/2], the weights of cells i-1, i, i+1 are

    (1/2 - f)^2/2,    3/4 - f^2,    (1/2 + f)^2/2.

Why this kernel: it is the smoothest of the low-order B-splines that fits in a 3 x 3 stencil (C1,
so the force on a parcel varies continuously as it crosses a cell face, unlike the nearest-cell or
the linear (cloud-in-cell) kernel whose gradient jumps at the cell centres); it spreads a parcel over
a smoothing length of 3 cells, the enlarged kernel the CMP-PIC method uses to keep the deposited solid
fraction smooth with a few parcels per cell; its weights are non-negative and sum to 1 (partition of
unity), so the deposited totals equal the parcel totals; and it reproduces linear fields exactly
(interpolation error O(h^2)).

Boundaries: weights that fall into a ghost cell are folded back.  Across a periodic side they go to
the cell at the other end; at any other side (wall, symmetry, open) to the mirror cell, which is the
adjacent interior cell.  So every deposited quantity is conserved exactly (to round-off) for parcels
anywhere in the domain, and interpolation with the same weights is the adjoint of deposition: the
momentum a parcel gives the gas is the momentum the gas gives the parcel.  A parcel outside the domain
(about to be removed at an open side) is mapped as if on the boundary cell row.

With numba installed (and ``CAVITYPDE_NO_NUMBA`` unset) :func:`stencil`, :func:`deposit` and
:func:`interpolate` run the loop kernels of :mod:`cavitypde.pic._compiled`, one serial pass over the
parcels each; the numpy formulations here are their oracles (``tests/pic/test_mapping.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Grid", "stencil", "deposit", "interpolate", "gas_fraction", "solid_to_gas_fraction",
           "pressure_gradient"]


@dataclass(frozen=True)
class Grid:
    """Cartesian cell-centred grid: nx x ny cells of dx x dy [m] from (x0, y0); ``bc`` per side
    (xlo, xhi, ylo, yhi), the gas solver's names; ``depth`` the Hele-Shaw width d [m]."""

    nx: int
    ny: int
    dx: float
    dy: float
    x0: float = 0.0
    y0: float = 0.0
    bc: tuple = ("wall", "wall", "wall", "wall")
    depth: float = 1.0

    @classmethod
    def from_gas(cls, params, depth=1.0):
        """The grid of a :class:`cavitypde.pic.params.GasParams`."""
        return cls(params.nx, params.ny, params.dx, params.dy, params.x0, params.y0, tuple(params.bc),
                   float(depth))

    @property
    def cell_volume(self) -> float:
        """Volume of a cell in the Hele-Shaw cell, dx dy d [m^3]."""
        return self.dx * self.dy * self.depth

    @property
    def periodic(self):
        return (self.bc[0] == "periodic", self.bc[2] == "periodic")

    @property
    def box(self):
        """Periodic lengths (lx or 0, ly or 0) [m]."""
        px, py = self.periodic
        return (self.nx * self.dx if px else 0.0, self.ny * self.dy if py else 0.0)


def _axis_weights(xc, n, periodic):
    """Indices (N, 3) and weights (N, 3) along one axis; ``xc`` in cell-centre units."""
    i = np.floor(xc + 0.5)
    f = xc - i
    if not periodic:
        inside = (i >= 0) & (i <= n - 1)
        i = np.clip(i, 0, n - 1)
        f = np.where(inside, f, np.clip(xc - i, -0.5, 0.5))
    i = i.astype(np.intp)
    w = np.empty(xc.shape + (3,))
    w[..., 0] = 0.5 * (0.5 - f) ** 2
    w[..., 1] = 0.75 - f * f
    w[..., 2] = 0.5 * (0.5 + f) ** 2
    idx = np.stack([i - 1, i, i + 1], axis=-1)
    if periodic:
        idx %= n
    else:
        idx[..., 0] = np.where(idx[..., 0] < 0, 0, idx[..., 0])          # mirror of cell -1 is 0
        idx[..., 2] = np.where(idx[..., 2] > n - 1, n - 1, idx[..., 2])  # mirror of cell n is n-1
    return idx, w


def _kernels():
    """The compiled loop kernels of :mod:`cavitypde.pic._compiled` when in use, else None."""
    from cavitypde.pic import _compiled

    return _compiled if _compiled.use_compiled() else None


def stencil(x, grid):
    """Flat cell indices (N, 9) (i ny + j) and weights (N, 9) of the parcels at ``x`` (N, 2) [m]."""
    x = np.asarray(x, float)
    px, py = grid.periodic
    C = _kernels()
    if C is not None:
        n = len(x)
        idx = np.empty((n, 9), dtype=np.intp)
        w = np.empty((n, 9))
        C.compiled_stencil_kernel(np.ascontiguousarray(x), float(grid.x0), float(grid.y0),
                                  float(grid.dx), float(grid.dy), int(grid.nx), int(grid.ny),
                                  bool(px), bool(py), idx, w)
        return idx, w
    ix, wx = _axis_weights((x[:, 0] - grid.x0) / grid.dx - 0.5, grid.nx, px)
    iy, wy = _axis_weights((x[:, 1] - grid.y0) / grid.dy - 0.5, grid.ny, py)
    idx = (ix[:, :, None] * grid.ny + iy[:, None, :]).reshape(-1, 9)
    w = (wx[:, :, None] * wy[:, None, :]).reshape(-1, 9)
    return idx, w


def deposit(x, w, grid, st=None):
    """Deposit the per-parcel quantities ``w`` ((N,) or (N, k)) onto the grid.

    Returns the cell sums, (nx, ny) or (k, nx, ny), in the units of ``w`` (not divided by the cell
    volume): their total equals sum(w) to round-off.  ``st`` reuses a :func:`stencil`.
    """
    idx, wt = stencil(x, grid) if st is None else st
    w = np.asarray(w, float)
    m = grid.nx * grid.ny
    C = _kernels()
    if C is not None and w.ndim in (1, 2):
        vals = np.ascontiguousarray(w.reshape(len(w), -1))
        out = np.zeros((vals.shape[1], m))
        C.compiled_deposit_kernel(np.ascontiguousarray(idx, np.intp), np.ascontiguousarray(wt), vals, out)
        return out.reshape(grid.nx, grid.ny) if w.ndim == 1 else out.reshape(-1, grid.nx, grid.ny)
    flat = idx.ravel()
    if w.ndim == 1:
        return np.bincount(flat, (wt * w[:, None]).ravel(), m).reshape(grid.nx, grid.ny)
    out = np.empty((w.shape[1], grid.nx, grid.ny))
    for k in range(w.shape[1]):
        out[k] = np.bincount(flat, (wt * w[:, k, None]).ravel(), m).reshape(grid.nx, grid.ny)
    return out


def interpolate(field, x, grid, st=None):
    """Cell field(s) ``field`` ((nx, ny) or (k, nx, ny)) at the parcels: (N,) or (N, k)."""
    idx, wt = stencil(x, grid) if st is None else st
    f = np.asarray(field, float)
    C = _kernels()
    if C is not None and f.ndim in (2, 3):
        flat = np.ascontiguousarray(f.reshape(1, -1) if f.ndim == 2 else f.reshape(f.shape[0], -1))
        out = np.empty((len(idx), flat.shape[0]))
        C.compiled_interpolate_kernel(flat, np.ascontiguousarray(idx, np.intp), np.ascontiguousarray(wt), out)
        return out[:, 0] if f.ndim == 2 else out
    if f.ndim == 2:
        return np.einsum("pk,pk->p", f.reshape(-1)[idx], wt)
    flat = f.reshape(f.shape[0], -1)
    return np.stack([np.einsum("pk,pk->p", flat[k][idx], wt) for k in range(f.shape[0])], axis=1)


def gas_fraction(x, V, grid, alpha_min, st=None):
    """Gas volume fraction alpha_g = max(1 - sum(V w)/(dx dy d), alpha_min) on the grid.

    Returns (alpha_g (nx, ny), alpha_s (nx, ny) unclipped, number of clipped cells).
    """
    return solid_to_gas_fraction(deposit(x, V, grid, st) / grid.cell_volume, alpha_min)


def solid_to_gas_fraction(a_s, alpha_min):
    """(alpha_g = max(1 - a_s, alpha_min), a_s, number of clipped cells) of the solid fraction
    ``a_s`` (:func:`gas_fraction` from a deposit already made)."""
    a_g = 1.0 - a_s
    low = a_g < alpha_min
    n = int(np.count_nonzero(low))
    if n:
        a_g = np.where(low, alpha_min, a_g)
    return a_g, a_s, n


def pressure_gradient(P, grid):
    """Cell-centred grad P (2, nx, ny) [Pa/m]: central differences, with the ghost values of the
    gas solver's boundaries (mirror at walls and symmetry planes, so dP/dn = 0 there; a copy of the
    boundary cell at open sides; wrap-around across periodic sides); zero along an axis with one cell."""
    P = np.asarray(P, float)
    g = np.zeros((2,) + P.shape)
    for a, (lo, hi), h in ((0, grid.bc[0:2], grid.dx), (1, grid.bc[2:4], grid.dy)):
        n = P.shape[a]
        if n == 1:
            continue
        if lo == "periodic":
            Pp = np.concatenate([np.take(P, [-1], a), P, np.take(P, [0], a)], axis=a)
        else:
            Pp = np.concatenate([np.take(P, [0], a), P, np.take(P, [n - 1], a)], axis=a)
        g[a] = (np.take(Pp, np.arange(2, n + 2), a) - np.take(Pp, np.arange(0, n), a)) / (2.0 * h)
    return g
