"""Limited piecewise-linear (MUSCL) reconstruction of primitive variables.

For cell k with one-sided differences dL = W_k - W_{k-1}, dR = W_{k+1} - W_k the limited slope
(per cell width) is

* ``minmod``:  s = minmod(dL, dR)
* ``vanleer``: s = (dL |dR| + |dL| dR) / (|dL| + |dR|)
* ``mc``:      s = minmod(2 dL, 2 dR, (dL + dR)/2)      (monotonised central, van Leer 1977)

and the face values are W_k +- s/2.  All three are TVD: a face value lies between the averages of
the two cells it separates, so positive density and pressure stay positive after reconstruction.

The variables reconstructed are (rho, u, v, P); the gas volume fraction is not reconstructed (the
gas solver uses one value of alpha_g per face, see :mod:`cavitypde.pic.gas`), so a gas at rest at
uniform pressure reconstructs to u = 0 and the same P on both sides of every face, whatever alpha_g.
"""

from __future__ import annotations

import numpy as np


def limited_slope(dL, dR, limiter):
    """Limited slope from left and right differences (same shape); see the module docstring."""
    if limiter == "minmod":
        # minmod(a, b) = median(0, a, b) = max(min(a, b), min(max(a, b), 0)): four passes
        s = np.minimum(dL, dR)
        t = np.maximum(dL, dR)
        np.minimum(t, 0.0, out=t)
        np.maximum(s, t, out=s)
        return s
    if limiter == "vanleer":
        num = dL * np.abs(dR) + np.abs(dL) * dR
        den = np.abs(dL) + np.abs(dR)
        return np.divide(num, den, out=np.zeros_like(num), where=den > 0)
    if limiter == "mc":
        s = np.minimum(np.minimum(2.0 * np.abs(dL), 2.0 * np.abs(dR)), 0.5 * np.abs(dL + dR))
        s *= 0.5 * (np.sign(dL) + np.sign(dR))
        return s
    raise ValueError(f"unknown limiter {limiter!r}")


def muscl_faces(Wp, axis, limiter):
    """Left and right face states from cell averages padded with two ghost cells.

    Parameters
    ----------
    Wp : ndarray, shape (4, n + 4, m) for axis 0 or (4, m, n + 4) for axis 1
        Primitive variables of n interior cells with two ghost cells at each end along ``axis``.
    axis : int
        0 (x) or 1 (y): the grid axis, i.e. array axis ``1 + axis``.
    limiter : str
        ``minmod``, ``vanleer`` or ``mc``.

    Returns
    -------
    WL, WR : ndarray, shape (4, n + 1, m) or (4, m, n + 1)
        States on the low and high side of the n + 1 faces of the interior cells.
    """
    a = 1 + axis
    n4 = Wp.shape[a]

    def sl(lo, hi):
        idx = [slice(None)] * Wp.ndim
        idx[a] = slice(lo, hi)
        return tuple(idx)

    d = np.diff(Wp, axis=a)                       # n + 3 differences
    s = limited_slope(d[sl(0, n4 - 2)], d[sl(1, n4 - 1)], limiter)   # slopes of cells 1..n+2
    s *= 0.5
    WL = Wp[sl(1, n4 - 2)] + s[sl(0, n4 - 3)]
    WR = Wp[sl(2, n4 - 1)] - s[sl(1, n4 - 2)]
    return WL, WR
