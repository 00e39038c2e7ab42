"""Helpers shared by the verification problems: observed orders, result records, figures.

A verification problem is a function ``run(cells=None, cfl=None) -> dict`` returning at least

``name``        the problem name;
``error``       the measured error (float) in the units stated by ``metric``;
``tolerance``   the accepted bound on ``error``;
``passed``      bool (``error <= tolerance`` and any further checks, e.g. an observed order);
``metric``      one line saying what ``error`` measures;
``profile``     dict of equal-length columns written to ``profile.csv``;
``plot``        list of (x column, [(column, style, label), ...], y label) panels for the figure;

``kind``        ``"error"`` (passes when error <= tolerance) or ``"order"`` (error is an observed
                order; passes when order >= tolerance);
``reason``      one line, why the check failed ("order 0.40 < 0.75"), empty when it passed;

and any further JSON-able details (orders, errors per resolution, step counts, floor counters).
A 2-D problem adds ``field``: its final gas state (:func:`gas_field`), written as ``field.vtu``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: step budget of a verification run, in multiples of its expected step count (see :func:`budget`)
BUDGET_FACTOR = 20


def observed_order(n_cells, errors):
    """Least-squares slope of log(error) against log(1/N): the observed order of convergence."""
    n = np.asarray(n_cells, dtype=float)
    e = np.asarray(errors, dtype=float)
    return float(-np.polyfit(np.log(n), np.log(e), 1)[0])


def budget(params, W0, t_end, alpha_g=None, alpha_faces=None, factor=BUDGET_FACTOR):
    """``params`` with ``max_steps`` = ``factor`` x the expected step count t_end/dt0.

    dt0 is the CFL step of the initial state.  The wave speeds of the verification problems grow by at
    most a factor ~2 during a run (Sod: from c_L = 1.18 to u* + c* = 1.9; blast2d similar), so a
    healthy run needs well under 20 x t_end/dt0 steps; a broken scheme (a run-away state with a
    collapsing time step) ends with status -1 after that budget instead of hanging the suite.
    """
    from cavitypde.pic.gas import GasStepper, conserved

    st = GasStepper(params, alpha_g=alpha_g, alpha_faces=alpha_faces)
    dt0 = st.max_dt(conserved(np.asarray(W0, float), st.alpha, params.gamma))
    n = 1 if not math.isfinite(dt0) else max(1, math.ceil(t_end / dt0))
    return dataclasses.replace(params, max_steps=int(factor * n))


def record(name, error, tolerance, metric, profile, plot, passed=None, kind="error", reason=None,
           **details):
    """Assemble a result dict (``passed`` defaults to the check of ``kind`` on error and tolerance).

    ``reason`` (why it failed) defaults to "error E > tolerance T" (or "order E < T"), and to
    "a further check failed (see the details)" when the main number passes but ``passed`` is False.
    """
    main_ok = bool(error >= tolerance) if kind == "order" else bool(error <= tolerance)
    ok = main_ok if passed is None else bool(passed)
    if ok:
        reason = ""
    elif reason is None:
        if not main_ok:
            reason = (f"order {error:.3g} < {tolerance:.3g}" if kind == "order"
                      else f"error {error:.3g} > tolerance {tolerance:.3g}")
        else:
            reason = "a further check failed (see the details in result.json)"
    out = {"name": name, "error": float(error), "tolerance": float(tolerance), "passed": ok,
           "metric": metric, "kind": kind, "reason": reason, "profile": profile, "plot": plot}
    out.update(details)
    return out


def gas_field(params, W, alpha_g):
    """The ``field`` entry of a 2-D result: grid nodes [m], final primitive state W (4, nx, ny) and
    alpha_g (nx, ny), and R_g [J/kg/K] (written by :func:`cavitypde.plot.verify.write_outputs`)."""
    return {"x_edges": params.x0 + np.arange(params.nx + 1) * params.dx,
            "y_edges": params.y0 + np.arange(params.ny + 1) * params.dy,
            "W": np.asarray(W, float), "alpha_g": np.broadcast_to(np.asarray(alpha_g, float),
                                                                  (params.nx, params.ny)),
            "R_g": params.R_g}
