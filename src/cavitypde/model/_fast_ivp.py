"""A lean ``solve_ivp`` for the few-state closed models (a performance shim, private).

:func:`lean_solve_ivp` runs scipy's own solver objects step by step, exactly as
:func:`scipy.integrate.solve_ivp` does, but moves the per-step event and ``t_eval`` bookkeeping after
the loop and evaluates LSODA's Nordsieck interpolants all at once.  For a 3-state ODE this cuts the
cost of one S1 case at rtol 1e-6 from ~14 ms to ~3 ms.  It reads scipy's LSODA work arrays (the same
ones ``LSODA._dense_output_impl`` reads); on the first step it checks what it read against
``solver.dense_output()`` and falls back to the public interpolants if they differ, so a scipy whose
internals moved gives the same answers, only slower.  ``tests/model/test_fast_ivp.py`` holds it to
``solve_ivp``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK45, OdeSolution, Radau
from scipy.integrate._ivp.lsoda import LsodaDenseOutput
from scipy.optimize import OptimizeResult as OdeResult
from scipy.optimize import brentq

_SOLVERS = {"LSODA": LSODA, "Radau": Radau, "BDF": BDF, "RK45": RK45, "DOP853": DOP853}
_EPS = np.finfo(float).eps
#: Default step budget of :func:`lean_solve_ivp` (S1-S7 need a few hundred steps).
MAX_STEPS = 50_000


def lean_solve_ivp(fun, t_span, y0, *, method, t_eval, rtol, atol, events, max_steps=MAX_STEPS):
    """``solve_ivp(..., t_eval, events, dense_output=True)`` with the per-step bookkeeping moved out.

    The same solver object takes the same steps as in :func:`scipy.integrate.solve_ivp`; what
    differs is only where the work is done: terminal events are checked per step with plain float
    comparisons, non-terminal events and the ``t_eval`` values are found after the loop from the
    stored step ends and a vectorised evaluation of the interpolants (:func:`_evaluate`).  Event
    semantics are solve_ivp's: a sign change between step ends in the event's direction, root by
    ``brentq`` (xtol = rtol = 4 eps) on that step's interpolant; a terminal root ends the run
    (``status = 1``).  Two guards solve_ivp lacks end the run with ``status = -1``: a non-finite
    state, and more than ``max_steps`` steps (a step-size collapse that would otherwise crawl on).
    Returns an ``OdeResult`` with t, y, sol, t_events, nfev, status, message.
    """
    t0, tf = float(t_span[0]), float(t_span[1])
    solver = _SOLVERS[method](fun, t0, np.asarray(y0, dtype=float), tf, rtol=rtol, atol=atol)
    term = [i for i, e in enumerate(events) if getattr(e, "terminal", False)]
    direction = [float(getattr(e, "direction", 0.0)) for e in events]
    ts, ys = [t0], [solver.y.copy()]
    interps = _LsodaSteps.for_solver(solver)
    g_old = [events[i](t0, solver.y) for i in term]
    status, t_stop, message = None, None, ""
    while status is None:
        message = solver.step()
        if solver.status == "failed":
            status = -1
            break
        if not np.isfinite(solver.y).all():
            status, message = -1, f"non-finite state at t = {solver.t:.6g}"
            break
        if len(ts) > max_steps:
            status, message = -1, f"step budget of {max_steps} steps exhausted at t = {solver.t:.6g} (step size collapse)"
            break
        status = 0 if solver.status == "finished" else None
        if type(interps) is list:
            interps.append(solver.dense_output())
        elif not interps.record():     # scipy's LSODA internals differ from what record() reads
            interps = [interps[i] for i in range(len(interps))] + [solver.dense_output()]
        ts.append(solver.t)
        ys.append(solver.y)
        for j, i in enumerate(term):
            g_new = events[i](solver.t, solver.y)
            if _crossed(g_old[j], g_new, direction[i]):
                status = 1
            g_old[j] = g_new
    t_events = [[] for _ in events]
    if len(ts) > 1:
        ev_t = np.asarray(ts)
        Y = np.array(ys).T
        for i, e in enumerate(events):
            steps = [len(ts) - 2] if i in term else range(len(ts) - 1)
            if i in term and status != 1:
                continue
            g = _event_values(e, ev_t, Y, ys)
            d = direction[i]
            up, down = (g[:-1] <= 0) & (g[1:] >= 0), (g[:-1] >= 0) & (g[1:] <= 0)
            hit = (up & (d > 0)) | (down & (d < 0)) | ((up | down) & (d == 0))
            for k in np.flatnonzero(hit):
                if k in steps:
                    f = interps[k]
                    t_events[i].append(brentq(lambda s: e(s, f(s)), ev_t[k], ev_t[k + 1], xtol=4 * _EPS, rtol=4 * _EPS))
        if status == 1:  # solve_ivp keeps the events of the last step up to the first terminal root
            t_stop = min(t_events[i][-1] for i in term if t_events[i])
            t_events = [[r for r in te if r <= t_stop] for te in t_events]
            ts[-1] = max(t_stop, np.nextafter(ts[-2], np.inf))
    t_end = ts[-1]
    t_eval = np.asarray(t_eval, dtype=float)
    te = t_eval[t_eval <= t_end] if len(ts) > 1 else t_eval[:0]
    y = _evaluate_steps(np.asarray(ts), interps, te) if te.size else np.empty((len(ys[0]), 0))
    alt = method in ("LSODA", "BDF")
    # a failed run (step-size collapse) may end on steps too short to order: no dense output then
    ordered = len(ts) > 1 and bool(np.all(np.diff(ts) > 0))
    sol = OdeSolution(ts, interps, alt_segment=alt) if ordered else None
    messages = {0: "The solver successfully reached the end of the integration interval.",
                1: "A termination event occurred."}
    return OdeResult(t=te, y=y, sol=sol, t_events=[np.asarray(x) for x in t_events], nfev=solver.nfev,
                     status=status, message=messages.get(status, message), success=status >= 0)


def _event_values(e, t, Y, ys):
    """Event function values at the step ends: one vectorised call if ``e`` accepts arrays."""
    try:
        g = np.asarray(e(t, Y), dtype=float)
        if g.shape == t.shape:
            return g
    except (TypeError, ValueError):
        pass
    return np.array([e(tt, yy) for tt, yy in zip(t, ys)], dtype=float)


def _crossed(g, g_new, direction) -> bool:
    """solve_ivp's event test between two step ends (``find_active_events``)."""
    up = g <= 0 <= g_new
    down = g >= 0 >= g_new
    return (up and direction > 0) or (down and direction < 0) or ((up or down) and direction == 0)


def _evaluate_steps(ts, interps, t, side="left", component=None):
    """Values (n, m) of a piecewise dense output at sorted or unsorted times ``t`` (m,).

    Step ``i`` covers ``[ts[i], ts[i+1]]``; a time equal to a step end is given to the step on its
    ``side`` like :class:`scipy.integrate.OdeSolution` does.  LSODA's Nordsieck interpolants are
    evaluated all at once (``y = sum_k yh_k ((t - t_i)/h_i)^k``); other solvers' interpolants one
    step at a time.  ``component``: return only that row (m,).
    """
    t = np.asarray(t, dtype=float)
    seg = np.clip(np.searchsorted(ts, t, side=side) - 1, 0, len(interps) - 1)
    packed = _pack_nordsieck(interps)
    if packed is not None:
        C, T, H = packed
        kmax = C.shape[0]
        x = (t - T[seg]) / H[seg]
        Ck = C if component is None else C[:, component]
        y = Ck[kmax - 1][..., seg]
        for k in range(kmax - 2, -1, -1):  # Horner
            y = y * x + Ck[k][..., seg]
        return y
    out = np.empty((interps[0](ts[0]).shape[0], t.size))
    for i in np.unique(seg):
        m = seg == i
        out[:, m] = interps[i](t[m])
    return out if component is None else out[component]


class _LsodaSteps(Sequence):
    """The interpolants of an LSODA run, recorded cheaply and built on demand.

    ``record()`` after each step copies what ``LSODA._dense_output_impl`` reads (the Nordsieck array
    of the last step, its order and step size) without building the
    :class:`~scipy.integrate._ivp.lsoda.LsodaDenseOutput` object; ``self[i]`` builds that object (the
    same one ``solver.dense_output()`` returns) when something evaluates step ``i``, and
    :func:`_pack_nordsieck` reads the raw arrays directly.  Recording costs ~1 us a step instead of ~5.
    """

    def __init__(self, solver):
        self._solver = solver
        self._int = solver._lsoda_solver._integrator
        self._n = solver.n
        self.steps = []            # (t_old, t, h, order, yh (order+1, n))
        self._built = {}

    @classmethod
    def for_solver(cls, solver):
        """A recorder for an LSODA solver whose internals look as expected, else a plain list."""
        if isinstance(solver, LSODA) and hasattr(getattr(solver, "_lsoda_solver", None), "_integrator"):
            it = solver._lsoda_solver._integrator
            if hasattr(it, "iwork") and hasattr(it, "rwork"):
                return cls(solver)
        return []

    def record(self) -> bool:
        """Store the last step; on the first one, check against ``solver.dense_output()``."""
        iw, rw = self._int.iwork, self._int.rwork
        order, h, n = int(iw[13]), rw[11], self._n
        yhT = rw[20:20 + (order + 1) * n].reshape(order + 1, n).copy()
        if iw[14] < order:
            yhT[-1] *= (h / rw[10]) ** order
        self.steps.append((self._solver.t_old, self._solver.t, h, order, yhT))
        if len(self.steps) == 1:
            ref = self._solver.dense_output()
            f = self[0]
            if not (ref.yh.shape == f.yh.shape and np.array_equal(ref.yh, f.yh) and ref.h == f.h
                    and ref.t == f.t and ref.t_old == f.t_old):
                self.steps.pop()
                self._built.clear()
                return False
        return True

    def __len__(self):
        return len(self.steps)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        i = range(len(self))[i]
        f = self._built.get(i)
        if f is None:
            t_old, t, h, order, yhT = self.steps[i]
            f = self._built[i] = LsodaDenseOutput(t_old, t, h, order, yhT.T.copy())
        return f


_PACKED: dict = {}


def _pack_nordsieck(interps):
    """(C[k, component, step], t_step, h_step) of a list of LSODA interpolants, or None (cached)."""
    key = (id(interps), len(interps))
    hit = _PACKED.get(key)
    if hit is not None and hit[0] is interps:
        return hit[1]
    if isinstance(interps, _LsodaSteps) and len(interps):
        steps = interps.steps
        yhT = [s[4] for s in steps]
        T = np.array([s[1] for s in steps])
        H = np.array([s[2] for s in steps])
    elif interps and all(type(f) is LsodaDenseOutput for f in interps):
        yhT = [f.yh.T for f in interps]
        T = np.array([f.t for f in interps])
        H = np.array([f.h for f in interps])
    else:
        return None
    widths = [a.shape[0] for a in yhT]
    kmax, n = max(widths), yhT[0].shape[1]
    C = np.zeros((len(widths), kmax, n))
    rows = np.repeat(np.arange(len(widths)), widths)
    cols = np.arange(len(rows)) - np.repeat(np.cumsum(widths) - widths, widths)
    C[rows, cols] = np.concatenate(yhT, axis=0)
    C = np.ascontiguousarray(C.transpose(1, 2, 0))
    packed = (C, T, H)
    _PACKED.clear()                     # keep only the latest (one solve's segment)
    _PACKED[key] = (interps, packed)
    return packed


def evaluate(sol, t, component=None):
    """``sol(t)`` (or its row ``component``) for an :class:`~scipy.integrate.OdeSolution` and an array t,
    vectorised (same values)."""
    if sol.ascending:
        return _evaluate_steps(sol.ts, sol.interpolants, t, side=sol.side, component=component)
    y = sol(t)
    return y if component is None else y[component]
