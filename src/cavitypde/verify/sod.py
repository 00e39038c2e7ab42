"""Sod's shock tube along x (``sod-x``) and along y (``sod-y``) against the exact Riemann solution.

Unit tube, diaphragm at 0.5, (rho, u, p) = (1, 0, 1) | (0.125, 0, 0.1), gamma = 1.4, t = 0.2
(dimensionless units).  Open ends with the far field equal to the initial states (the waves stay
inside the tube until t = 0.2).  Minmod MUSCL, HLLC, SSP-RK2, CFL 0.5.

Check: the L1 density error  sum_i |rho_i - rho_exact(x_i)| dx  at N/4, N/2, N, 2N cells
(default N = 400, i.e. 100-800 cells) decreases with a fitted observed order >= 0.75, and the error at
N is below 3.0e-3 (400/N)^0.75: 25 % above the 2.4e-3 a minmod MUSCL-HLLC scheme reaches at 400
cells, scaled with the minimum accepted order.  The x and y runs must agree to round-off.
"""

from __future__ import annotations

import numpy as np

from cavitypde.errors import CavityInputError
from cavitypde.pic.exact_riemann import sample, star_state
from cavitypde.pic.gas import solve
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import budget, observed_order, record

LEFT = (1.0, 0.0, 1.0)
RIGHT = (0.125, 0.0, 0.1)
T_END = 0.2
ORDER_MIN = 0.75


def sod_run(n, axis, limiter="minmod", cfl=0.5):
    """Sod's tube with ``n`` cells along ``axis``; returns (x, W (4, n), n_steps, result)."""
    lo, hi = 2 * axis, 2 * axis + 1
    p_far, rho_far = [1.0] * 4, [1.0] * 4          # far field of the tube ends = initial states
    p_far[lo], p_far[hi] = LEFT[2], RIGHT[2]
    rho_far[lo], rho_far[hi] = LEFT[0], RIGHT[0]
    nx, ny = (n, 1) if axis == 0 else (1, n)
    pr = GasParams(nx=nx, ny=ny, lx=1.0 if axis == 0 else 1.0 / n, ly=1.0 if axis == 1 else 1.0 / n,
                   bc="open", p_far=tuple(p_far), rho_far=tuple(rho_far), cfl=cfl, limiter=limiter,
                   gamma=1.4)
    x = (np.arange(n) + 0.5) / n
    W = np.zeros((4, n))
    W[0] = np.where(x < 0.5, LEFT[0], RIGHT[0])
    W[3] = np.where(x < 0.5, LEFT[2], RIGHT[2])
    W = W.reshape(4, nx, ny)
    res = solve(budget(pr, W, T_END), W, T_END)
    Wn = res.W[-1].reshape(4, n)
    if axis == 1:
        Wn = Wn[[0, 2, 1, 3]]            # report the velocity along the tube as "u"
    return x, Wn, res


def wave_jumps():
    """Jumps of u and p across the waves of Sod's problem, from the exact star state.

    Returns ((|du| rarefaction, |du| shock), (|dp| rarefaction, |dp| shock)); u and p are continuous
    across the contact.
    """
    p_star, u_star = star_state(LEFT, RIGHT, 1.4)
    return ((abs(u_star - LEFT[1]), abs(u_star - RIGHT[1])),
            (abs(LEFT[2] - p_star), abs(p_star - RIGHT[2])))


def up_tolerances(n):
    """Accepted L1 errors of u and p at n cells: sum of the wave jumps x 2 h.

    u and p jump only across the shock and the rarefaction (not the contact).  A captured
    discontinuity of jump dq spread over w cells costs about dq w h/2 of L1 error and the corners of a
    rarefaction less; a minmod MUSCL-HLLC scheme captures a shock in w <= 4 cells (2-3 typically),
    so L1 <= (sum dq) 2 h with h = 1/n.  This is first order, which discontinuities allow; the fitted
    orders of u and p must also be >= ORDER_MIN.  (Measured at 400 cells: u 4.04e-3 against 9.27e-3,
    p 1.60e-3 against 4.5e-3: effective widths w = 1.7 and 1.4 cells in L1 = (sum dq) w h/2.)
    """
    du, dp = wave_jumps()
    return float(2.0 * sum(du) / n), float(2.0 * sum(dp) / n)


def _run(axis, cells, cfl=None):
    n = 400 if cells is None else int(cells)
    if n < 8:
        raise CavityInputError(f"--cells = {n} is out of range: accepted >= 8 for sod (runs N/4..2N)")
    ns = [n // 4, n // 2, n, 2 * n]
    errs, errs_u, errs_p, steps, floors, status = [], [], [], [], 0, 0
    prof = None
    for k in ns:
        x, W, res = sod_run(k, axis, cfl=0.5 if cfl is None else cfl)
        re, ue, pe = sample((x - 0.5) / T_END, LEFT, RIGHT, 1.4)
        errs.append(float(np.sum(np.abs(W[0] - re)) / k))
        errs_u.append(float(np.sum(np.abs(W[1] - ue)) / k))
        errs_p.append(float(np.sum(np.abs(W[3] - pe)) / k))
        steps.append(res.n_steps)
        floors += res.n_floor_rho + res.n_floor_p
        status = status or res.status
        if k == n:
            params = res.params.to_dict()
            prof = {"x_m": x, "rho": W[0], "u": W[1], "p": W[3], "rho_exact": re, "u_exact": ue,
                    "p_exact": pe}
    order = observed_order(ns, errs)
    order_u, order_p = observed_order(ns, errs_u), observed_order(ns, errs_p)
    tol = 3.0e-3 * (400.0 / n) ** ORDER_MIN
    tol_u, tol_p = up_tolerances(n)
    e, eu, ep = errs[2], errs_u[2], errs_p[2]
    name = "sod-x" if axis == 0 else "sod-y"
    plot = [("x_m", [("rho", "o", "rho"), ("rho_exact", "-", "exact")], "density"),
            ("x_m", [("u", "o", "u"), ("u_exact", "-", "exact")], "velocity"),
            ("x_m", [("p", "o", "p"), ("p_exact", "-", "exact")], "pressure")]
    ok = (e <= tol and order >= ORDER_MIN and eu <= tol_u and ep <= tol_p and order_u >= ORDER_MIN
          and order_p >= ORDER_MIN and floors == 0 and status == 0)
    why = "; ".join(t for c, t in (
        (e <= tol, f"error {e:.3g} > tolerance {tol:.3g}"),
        (order >= ORDER_MIN, f"order {order:.3g} < {ORDER_MIN}"),
        (eu <= tol_u, f"u error {eu:.3g} > {tol_u:.3g}"), (ep <= tol_p, f"p error {ep:.3g} > {tol_p:.3g}"),
        (order_u >= ORDER_MIN, f"u order {order_u:.3g} < {ORDER_MIN}"),
        (order_p >= ORDER_MIN, f"p order {order_p:.3g} < {ORDER_MIN}"),
        (floors == 0, f"{floors} floor hits"), (status == 0, f"solver status {status}")) if not c)
    return record(name, e, tol, f"L1 density error at {n} cells (sum |rho - rho_exact| dx)", prof,
                  plot, passed=ok, reason=why or None, cells=ns, l1_errors=errs, order=order,
                  order_min=ORDER_MIN,
                  l1_errors_u=errs_u, l1_errors_p=errs_p, order_u=order_u, order_p=order_p,
                  tolerance_u=tol_u, tolerance_p=tol_p, n_steps=steps, floor_hits=floors,
                  status=status, params=params)


def run_x(cells=None, cfl=None):
    """Sod along x; see the module docstring."""
    return _run(0, cells, cfl)


def run_y(cells=None, cfl=None):
    """Sod along y; see the module docstring."""
    return _run(1, cells, cfl)
