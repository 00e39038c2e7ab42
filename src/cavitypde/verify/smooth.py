"""``smooth``: the isentropic vortex advected across a periodic box, observed order of accuracy.

Shu (1998) / Yee, Sandham & Djomehri (1999): in dimensionless units (R_g = 1, gamma = 1.4) a
background (rho, u, v, p) = (1, 1, 1, 1) carries the vortex of strength b = 5 centred at (5, 5) in the
periodic box [0, 10]^2:

    (du, dv) = b/(2 pi) exp((1 - r^2)/2) (-(y - y_c), x - x_c),
    T = 1 - (gamma - 1) b^2/(8 gamma pi^2) exp(1 - r^2),   rho = T^(1/(gamma-1)),   p = rho T.

The exact solution at time t is the initial field translated by (t, t).  Run to t = 2 with the MC
limiter, SSP-RK3, CFL 0.4 on N/2 and N cells a side (default N = 64; the order is fitted over
N/4, N/2, N when N >= 64).  Initial data and the reference are point values at cell centres
(the difference from cell averages is O(h^2), consistent with a second-order scheme).

Check: observed order of the L1 density error >= 1.8.  The default scheme of the solver (minmod,
SSP-RK2) is run too, on N/2 and N: minmod sets the slope to zero in the cells where a component of
the gradient changes sign (a band of O(1) cells along the vortex's ridge lines), a first-order error
there, second order elsewhere.  Asymptotically that band's weight shrinks like h and the order tends to
2, but at 32-64 cells it still counts; the floor 1.5 is halfway between first order (all-clipped) and
second order, which a first-order reconstruction (order ~1) or a first-order time integrator fails.
(Measured: 1.38 for 16 -> 32, 1.86 for 32 -> 64, 1.89 for 64 -> 128.)
"""

from __future__ import annotations

import numpy as np

from cavitypde.errors import CavityInputError
from cavitypde.pic.gas import solve
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import budget, gas_field, observed_order, record

ORDER_MIN = 1.8
ORDER_MIN_MINMOD = 1.5
L = 10.0
T_END = 2.0
B = 5.0
G = 1.4


def vortex(x, y, t=0.0):
    """Exact primitive state (4, nx, ny) of the advected vortex at time t, points (x, y) (nx,), (ny,)."""
    X, Y = np.meshgrid(x, y, indexing="ij")
    xc, yc = 0.5 * L + t, 0.5 * L + t
    dx = (X - xc + 0.5 * L) % L - 0.5 * L
    dy = (Y - yc + 0.5 * L) % L - 0.5 * L
    r2 = dx * dx + dy * dy
    f = np.exp(0.5 * (1.0 - r2))
    T = 1.0 - (G - 1.0) * B * B / (8.0 * G * np.pi**2) * f * f
    rho = T ** (1.0 / (G - 1.0))
    return np.stack([rho, 1.0 - B / (2 * np.pi) * f * dy, 1.0 + B / (2 * np.pi) * f * dx, rho * T])


def vortex_error(n, limiter="mc", rk_order=3, cfl=0.4):
    """L1 density error (per unit area) at t = 2 on an n x n grid; returns (err, x, rho, rho_exact)."""
    pr = GasParams(nx=n, ny=n, lx=L, ly=L, bc="periodic", limiter=limiter, rk_order=rk_order,
                   cfl=cfl, R_g=1.0, p_far=1.0, rho_far=1.0, gamma=G)
    x = pr.x_centres()
    W0 = vortex(x, x)
    res = solve(budget(pr, W0, T_END), W0, T_END)
    ex = vortex(x, x, T_END)
    err = float(np.mean(np.abs(res.rho[-1] - ex[0])))
    return err, x, res.rho[-1], ex[0], res


def run(cells=None, cfl=None):
    """Isentropic vortex; see the module docstring."""
    n = 64 if cells is None else int(cells)
    if n < 16:
        raise CavityInputError(f"--cells = {n} is out of range: accepted >= 16 for smooth")
    ns = [n // 4, n // 2, n] if n >= 64 else [n // 2, n]
    cfl = 0.4 if cfl is None else cfl
    errs, status = [], 0
    for k in ns:
        e, x, rho, rho_ex, res = vortex_error(k, cfl=cfl)
        errs.append(e)
        status = status or res.status
    order = observed_order(ns, errs)
    # the default scheme (minmod, SSP-RK2) on the finest pair
    ns2 = [n // 2, n]
    errs2 = []
    for k in ns2:
        e2, *_, res2 = vortex_error(k, limiter="minmod", rk_order=2, cfl=cfl)
        errs2.append(e2)
        status = status or res2.status
    order2 = observed_order(ns2, errs2)
    j = int(np.argmin(np.abs(x - (0.5 * L + T_END))))
    prof = {"x": x, "rho": rho[:, j], "rho_exact": rho_ex[:, j]}
    plot = [("x", [("rho", "o", "rho (y = y_c)"), ("rho_exact", "-", "exact")], "density")]
    pair_order = observed_order(ns[-2:], errs[-2:])
    ok = order >= ORDER_MIN and pair_order >= ORDER_MIN and order2 >= ORDER_MIN_MINMOD and status == 0
    why = "; ".join(t for c, t in ((order >= ORDER_MIN, f"order {order:.3g} < {ORDER_MIN}"),
                                   (pair_order >= ORDER_MIN,
                                    f"finest-pair order {pair_order:.3g} < {ORDER_MIN}"),
                                   (order2 >= ORDER_MIN_MINMOD,
                                    f"minmod/RK2 order {order2:.3g} < {ORDER_MIN_MINMOD}"),
                                   (status == 0, f"solver status {status}")) if not c)
    return record("smooth", order, ORDER_MIN, "observed order of the L1 density error (error = order)",
                  prof, plot, passed=ok, kind="order", reason=why or None,
                  field=gas_field(res.params, res.W[-1], 1.0), cells=ns, l1_errors=errs, order=order,
                  finest_pair_order=pair_order, order_min=ORDER_MIN, cells_minmod_rk2=ns2,
                  l1_errors_minmod_rk2=errs2, order_minmod_rk2=order2,
                  order_min_minmod_rk2=ORDER_MIN_MINMOD, status=status,
                  n_steps=res.n_steps, params=res.params.to_dict())
