r"""Verification problems of the porous-flow solvers for ``cavitypde verify`` (short by default).

Each function returns a :class:`Check` with ``name``, ``value``, ``tolerance``, ``passed`` and
``metric`` (one line saying what ``value`` is and how it is judged), plus the numbers behind it in
``details``.  ``kind = "order"`` passes when value >= tolerance (an observed order of convergence),
``kind = "error"`` when value <= tolerance.

* ``radial_order(law)``  -- FiPy ring solver against the exact steady solution (darcy: eq. 3.13 in P^2
  form; ergun-local: closed form; ergun-ambient: solve_ivp/brentq reference), observed order over 25,
  50, 100 uniform cells, accepted >= 1.8 (second-order scheme);
* ``flux_uniformity``    -- steady state: max |m_f/m_0 - 1| over the faces (mass conservation), <= 1e-6;
* ``bipolar_2d``         -- the 2-D solver on the gmsh bed with the exact half-plane pressure on the walls:
  relative error of the total Darcy leak-off against pi K (P_c^2 - P0^2)/(mu R_g T0 arccosh(h/a)) at
  resolution 64, <= 1e-2, and the observed order from 32 to 64 >= 0.6 (first-order scheme on triangles).
"""

from __future__ import annotations

import math

import numpy as np

from cavitypde.porous import exact as ex
from cavitypde.result import Check

MEDIUM = ex.Medium(d_p=4e-4)  # Re* ~ 10-100: inertia matters
RING = (0.01, 0.05, 5e5)


def _order(n, e):
    n, e = np.asarray(n, float), np.asarray(e, float)
    return float(-np.polyfit(np.log(n), np.log(e), 1)[0])


def radial_order(law: str = "ergun-local", cells=(25, 50, 100), tolerance: float = 1.8) -> Check:
    """Observed order of the FiPy ring solver's leak-off against the exact solution of ``law``."""
    from cavitypde.porous import radial

    u_ex = float(ex.steady_velocity(*RING, MEDIUM, law, reference=True))
    errs = []
    for n in cells:
        s = radial.solve_steady(*RING, MEDIUM, law, cells=n)
        if not s.success:
            return Check(f"porous ring {law} order", float("nan"), tolerance, False, "solver failed", "order",
                         -1, s.message)
        errs.append(abs(s.u_l / u_ex - 1))
    p = _order(cells, errs)
    return Check(f"porous ring {law} order", p, tolerance, bool(p >= tolerance),
                 f"observed order of |u_l/u_exact - 1| over {list(cells)} cells (required >= {tolerance:g})",
                 "order", 0, f"order {p:.3f}" + ("" if p >= tolerance else f" < {tolerance:g}"),
                 {"cells": list(cells), "errors": errs})


def flux_uniformity(law: str = "ergun-local", cells: int = 100, tolerance: float = 1e-6) -> Check:
    """Steady ring: the mass flux per radian is the same on every face (discrete conservation)."""
    from cavitypde.porous import radial

    s = radial.solve_steady(*RING, MEDIUM, law, cells=cells)
    return Check(f"porous ring {law} flux uniformity", s.imbalance, tolerance, bool(s.success and s.imbalance <= tolerance),
                 f"max_f |m_f/m_0 - 1| at {cells} cells (required <= {tolerance:g})", "error", s.status, s.message,
                 {"sweeps": s.sweeps, "change": s.change})


def bipolar_2d(resolutions=(32, 64), tolerance: float = 1e-2, min_order: float = 0.6) -> Check:
    """2-D bed solver against the exact bipolar Darcy leak-off (walls held at the exact pressure)."""
    from cavitypde.porous import bed2d, meshes

    med = ex.Medium(d_p=1e-4)
    a, h, Pc = 0.01, 0.02, 3e5
    b = ex.bipolar_darcy(a, h, Pc, med)
    g = meshes.BedGeometry(width=20 * h, height=10 * h, depth=h, radius=a)
    errs, cells = [], []
    for n in resolutions:
        s = bed2d.solve_steady(g, Pc, med, "darcy", resolution=n, far_field=b["pressure"], tol=1e-9)
        if not s.success:
            return Check("porous 2-D bipolar leak-off", float("nan"), tolerance, False, "solver failed", "error", -1,
                         s.message)
        errs.append(abs(s.mdot_cavity / b["m_dot"] - 1))
        cells.append(s.n_cells)
    p = math.log(errs[0] / errs[-1]) / math.log(resolutions[-1] / resolutions[0])
    ok = errs[-1] <= tolerance and p >= min_order
    why = "" if ok else (f" (error {errs[-1]:.3g} > {tolerance:g})" if errs[-1] > tolerance else f" (order {p:.2f} < {min_order:g})")
    return Check("porous 2-D bipolar leak-off", errs[-1], tolerance, bool(ok),
                 f"|mdot/mdot_exact - 1| at resolution {resolutions[-1]} (required <= {tolerance:g}, order >= {min_order:g})",
                 "error", 0, f"error {errs[-1]:.3g}, order {p:.2f}{why}",
                 {"resolutions": list(resolutions), "cells": cells, "errors": errs, "order": p})


def all_checks() -> list[Check]:
    """Every porous verification problem at its default (short) size."""
    return [radial_order("darcy"), radial_order("ergun-local"), radial_order("ergun-ambient"),
            flux_uniformity(), bipolar_2d()]
