r"""One segment driver for the closed models (symmetric and per-direction).

:func:`integrate` runs a scipy ODE solver object (``LSODA``, ``Radau``, ``BDF``, ``RK45``, ``DOP853``
from :mod:`scipy.integrate`, public API only) step by step over the injection segment ``[0, t_inj]``
and the free segment ``[t_inj, t_end]`` (the source switches off exactly at t_inj), and keeps every
accepted step's end state and dense output (``solver.dense_output()``).  From these:

* the output grid values (``t_out`` inside the step);
* the terminal events (checked at every step end, as ``solve_ivp`` does; root by ``brentq`` on the
  step's interpolant): a zero guard (R or P reached zero: a failure, ``status = -1``) and model
  events (e.g. a directional collapse, ``status = 1``);
* the downward crossings of P0 (non-terminal event ``P_below_P0``);
* the true extrema of P and R over the whole run: the best of the step ends and output samples,
  refined by a bounded scalar search on the interpolants of the two steps around it (not the extrema
  of the output samples);
* the critical time: the last time at which ``|P/P0 - 1| = CRITICAL_OVERPRESSURE``
  (:data:`cavitypde.params.CRITICAL_OVERPRESSURE`, 0.01), root on the dense output.

Failures end the run with ``status = -1`` and a one-line message saying where (label) and when
(t [s], t*): the integrator's own failure, a non-finite state, or the step budget ``max_steps``
(a step-size collapse, or an end time so far away that it cannot be reached) -- so no input hangs.
The output grid always holds t = 0, t_inj (if inside) and the time the run really ended.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK45, Radau
from scipy.optimize import brentq, minimize_scalar

from cavitypde.params import CRITICAL_OVERPRESSURE
from cavitypde.result import STATUS_EVENT, STATUS_FAILED, STATUS_SUCCESS

#: Default step budget of one run (S1-S7 need 220-400 steps at the default tolerances, ~1500 at the
#: tightest, rtol 1e-13, ~1000 to t* = 1e3; a symmetric step costs ~20-50 us unloaded, so a spent
#: budget ends within about half a second).
MAX_STEPS = 10_000

SOLVERS = {"LSODA": LSODA, "Radau": Radau, "BDF": BDF, "RK45": RK45, "DOP853": DOP853}
IMPLICIT = ("LSODA", "Radau", "BDF")


@dataclass(frozen=True)
class Event:
    """A terminal event ``fun(t, y) -> g`` (one state y (n,)), fired when g falls through zero between
    two step ends.  ``failure``: a fired event is a solver failure (status -1), else a stop (status 1).
    ``describe(t, y) -> str`` words the message (t [s], y the state at the root)."""

    name: str
    fun: Callable
    failure: bool
    describe: Callable


@dataclass
class Trajectory:
    """What :func:`integrate` returns (times in s; the state in the caller's units).

    t : (m,) output times; y : (n, m) states there; status, message; nfev, njev, n_steps;
    t_events : ``P_below_P0`` -> (k,) times; extrema : P_max_Pa, t_P_max_s, P_min_Pa, t_P_min_s,
    R_max_m, t_R_max_s (values in the units of ``observe``); t_cr : critical time (0 if never above
    the threshold, NaN if still above at the end); y_stop : state at a terminal event (or None).
    """

    t: np.ndarray
    y: np.ndarray
    status: int
    message: str
    nfev: int
    njev: int
    n_steps: int
    t_events: dict
    extrema: dict
    t_cr: float
    y_stop: np.ndarray | None = None


def _root(f, a, b):
    """Root of f in [a, b] (brentq; an end if the bracket holds no sign change on this interpolant)."""
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0 or fa * fb > 0:
        return b
    return brentq(f, a, b, xtol=4 * np.finfo(float).eps * max(abs(a), abs(b), 1e-300), rtol=8.9e-16)


def _fail(label, t, t_c, why):
    return f"{label} failed at t = {t:.6g} s (t* = {t / t_c:.6g}): {why}"


def _quiet(f):
    """Run ``f`` with numpy's floating-point warnings off: the integrator's trial states may overflow
    (the step is then rejected, or the run fails with a message: a non-finite state)."""
    @functools.wraps(f)
    def run(*args, **kwargs):
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return f(*args, **kwargs)
    return run


@_quiet
def integrate(make_fun: Callable, y0, *, t_end: float, t_inj: float, t_out: np.ndarray, method: str,
              rtol: float, atol, observe: Callable, P_ref: float, t_c: float, label: str,
              events: Sequence[Event] = (), make_jac: Callable | None = None, max_steps: int = MAX_STEPS,
              progress=None, tscale: float = 1.0) -> Trajectory:
    """Integrate ``y' = make_fun(q)(t, y)`` from 0 to ``t_end``, split at ``t_inj``.

    Parameters
    ----------
    make_fun : callable
        ``q -> fun(t, y)`` with ``q = 1`` during injection and 0 after.
    y0 : array_like (n,)
        Initial state (at t = 0).
    t_end, t_inj : float
        End of the run and of the injection (integration units).
    t_out : ndarray
        Output times in [0, t_end], sorted (0 and t_end are always output).
    method, rtol, atol
        Solver class name (:data:`SOLVERS`) and tolerances (``atol`` scalar or (n,)).
    observe : callable
        ``Y (n, m) -> (R (m,), P (m,))``: the radius [m] and pressure [Pa] reported in ``extrema`` and
        used for the pressure event and the critical time.
    P_ref : float
        Ambient pressure [Pa] (the P of ``observe``).
    t_c, label : float, str
        Characteristic time [s] (t* in messages) and the solver's name in messages.
    events : sequence of Event
        Terminal events checked after every accepted step.
    make_jac : callable, optional
        ``q -> jac(t, y)`` for the implicit methods.
    max_steps : int
        Step budget over the whole run; spending it is a failure (status -1).
    progress : cavitypde.progress.Progress, optional
        Updated with the simulated time [s] after every accepted step.
    tscale : float
        Seconds per integration time unit (t_c for the dimensionless equations); everything returned
        and reported is in seconds.
    """
    y = np.asarray(y0, dtype=float)
    segments = [(0.0, t_inj, 1.0), (t_inj, t_end, 0.0)] if t_inj < t_end else [(0.0, t_end, 1.0)]
    ends, states, interps = [0.0], [y.copy()], []
    t_out = np.append(np.asarray(t_out, dtype=float)[np.asarray(t_out) > 0], np.inf)   # inf: a sentinel
    out_t, out_y, k_out = [np.zeros(1)], [y[:, None].copy()], 0
    nfev = njev = n_steps = 0
    status, message, y_stop = STATUS_SUCCESS, "success", None
    g_old = [ev.fun(0.0, y) for ev in events]
    for a, b, q in segments:
        kw = {"jac": make_jac(q)} if make_jac is not None and method in IMPLICIT else {}
        solver = SOLVERS[method](make_fun(q), a, y, b, rtol=rtol, atol=atol, **kw)
        while solver.status == "running":
            msg = solver.step()
            if solver.status == "failed":
                status, message = STATUS_FAILED, _fail(label, solver.t * tscale, t_c, msg or "integrator failed")
                break
            if not np.isfinite(solver.y).all():
                status, message = STATUS_FAILED, _fail(label, solver.t * tscale, t_c, "non-finite state")
                break
            n_steps += 1
            interp = solver.dense_output()
            t1, y1 = solver.t, solver.y.copy()
            fired = None
            for j, ev in enumerate(events):
                g = ev.fun(t1, y1)
                if g_old[j] > 0.0 >= g:
                    tr = _root(lambda s: ev.fun(s, interp(s)), solver.t_old, t1)
                    if fired is None or tr < fired[0]:
                        fired = (tr, ev)
                g_old[j] = g
            if fired is not None:
                t1, y1 = fired[0], interp(fired[0])
            interps.append(interp)
            ends.append(t1)
            states.append(y1)
            if t_out[k_out] <= t1:       # output times inside the step
                k1 = int(np.searchsorted(t_out, t1, side="right"))
                out_t.append(t_out[k_out:k1])
                out_y.append(interp(t_out[k_out:k1]))
                k_out = k1
            if progress is not None:
                progress.update(t1 * tscale)
            if fired is not None:
                tr, ev = fired
                y_stop, status = y1, (STATUS_FAILED if ev.failure else STATUS_EVENT)
                why = ev.describe(tr * tscale, y1)
                message = (_fail(label, tr * tscale, t_c, why) if ev.failure else
                           f"{label} stopped at t = {tr * tscale:.6g} s (t* = {tr * tscale / t_c:.6g}): {why}")
                break
            if n_steps >= max_steps and solver.status == "running":
                status, message = STATUS_FAILED, _fail(
                    label, t1 * tscale, t_c, f"step budget of {max_steps} steps spent before t_end = "
                    f"{t_end * tscale:.6g} s (step-size collapse, or an end time out of reach)")
                break
        nfev += solver.nfev
        njev += getattr(solver, "njev", 0)
        y = np.asarray(solver.y, dtype=float)
        if status != STATUS_SUCCESS:
            break
    t_arr, Y_arr = np.concatenate(out_t), np.concatenate(out_y, axis=1)
    if t_arr[-1] < ends[-1]:          # the run ended early: its last state is an output point
        t_arr = np.append(t_arr, ends[-1])
        Y_arr = np.concatenate([Y_arr, states[-1][:, None]], axis=1)
    run = _Run(np.array(ends), np.array(states).T, interps, t_arr, Y_arr, observe)
    ext = run.extrema()
    for key in ("t_P_max_s", "t_P_min_s", "t_R_max_s"):
        ext[key] *= tscale
    return Trajectory(t=t_arr * tscale, y=Y_arr, status=status, message=message, nfev=nfev, njev=njev,
                      n_steps=n_steps, t_events={"P_below_P0": run.crossings(P_ref) * tscale}, extrema=ext,
                      t_cr=run.critical_time(P_ref, finished=status == STATUS_SUCCESS) * tscale, y_stop=y_stop)


class _Run:
    """Post-processing of a run: samples are the step ends and the output points, sorted, t = 0 first.

    Sample ``i > 0`` lies in step ``owner[i]``, whose interpolant covers ``[T[i-1], T[i]]`` (every step
    end is a sample).
    """

    def __init__(self, ends, Y_ends, interps, t_out, Y_out, observe):
        self.interps, self.observe, self.ends = interps, observe, ends
        T = np.concatenate([ends, t_out])
        Y = np.concatenate([Y_ends, Y_out], axis=1)
        self.T, first = np.unique(T, return_index=True)
        self.R, self.P = observe(Y[:, first])
        # step k covers [ends[k], ends[k+1]]: a sample equal to a step end belongs to the step it ends
        self.owner = np.clip(np.searchsorted(ends, self.T, side="left") - 1, 0, max(len(interps) - 1, 0))

    def at(self, x, comp, i):
        """R (comp 0) or P (comp 1) at time x on the interpolant that covers sample i."""
        return float(self.observe(self.interps[self.owner[i]](x)[:, None])[comp][0])

    def crossings(self, P_ref) -> np.ndarray:
        """Downward crossings of P = P_ref, found on the samples and refined on the interpolants."""
        g = self.P - P_ref
        hits = np.flatnonzero((g[:-1] >= 0) & (g[1:] < 0)) + 1
        return np.array([_root(lambda x: self.at(x, 1, i) - P_ref, self.T[i - 1], self.T[i]) for i in hits])

    def extrema(self) -> dict:
        """P max/min and R max over the run (values in the units of ``observe``) and their times."""
        T = self.T

        def refine(comp, sign):
            v = (self.R, self.P)[comp]
            i = int(np.argmax(sign * v))
            best_t, best_v = float(T[i]), float(v[i])
            for j in (i, i + 1):           # the intervals on either side of the best sample
                if 0 < j < T.size and self.interps:
                    lo, hi = float(T[j - 1]), float(T[j])
                    r = minimize_scalar(lambda x: -sign * self.at(x, comp, j), bounds=(lo, hi), method="bounded",
                                        options={"xatol": 1e-7 * (hi - lo)})
                    if -r.fun > sign * best_v:
                        best_t, best_v = float(r.x), float(-r.fun * sign)
            return best_v, best_t

        (P_max, t_P_max), (P_min, t_P_min), (R_max, t_R_max) = refine(1, 1.0), refine(1, -1.0), refine(0, 1.0)
        return {"P_max_Pa": P_max, "t_P_max_s": t_P_max, "P_min_Pa": P_min, "t_P_min_s": t_P_min,
                "R_max_m": R_max, "t_R_max_s": t_R_max}

    def critical_time(self, P_ref, *, finished: bool, thr: float = CRITICAL_OVERPRESSURE) -> float:
        """Last time at which |P/P_ref - 1| = thr (after it the over-pressure stays below thr).

        0 if the over-pressure never reaches thr; NaN if it is still >= thr at the end of a run that
        reached t_end; the end time of a run that stopped early while still above.
        """
        g = np.abs(self.P / P_ref - 1.0) - thr
        idx = np.flatnonzero(g >= 0)
        if not idx.size:
            return 0.0
        i = int(idx[-1])
        if i == g.size - 1:
            return float("nan") if finished else float(self.T[-1])
        return float(_root(lambda x: abs(self.at(x, 1, i + 1) / P_ref - 1.0) - thr, self.T[i], self.T[i + 1]))
