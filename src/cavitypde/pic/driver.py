"""One explicit time loop for every CMP-PIC solver (gas only, gas + parcels).

:func:`march` owns what every explicit solver needs around its step and nothing else:

* the **stops**: output times ``t_eval`` (hit exactly, each recorded once), ``t_end`` (always
  recorded), and *cuts* that are hit exactly but not recorded (the end of the injection t_inj, so the
  injected mass and energy are exact);
* the **step budget** ``max_steps``: exhausting it before ``t_end`` ends the run with status -1;
* the **non-finite guard**: the model's ``advance`` reports a non-finite state (and where) instead of
  committing it; the run ends with status -1 and a message saying where and when, the last good state
  kept (and recorded);
* a non-finite or non-positive time step from ``max_dt`` ends the run the same way (``inf``, a state
  with no wave speed, steps straight to the next stop);
* ``callback(t) -> bool`` after every step: True stops the run (status 1, a terminal event);
* ``progress``: a :class:`cavitypde.progress.Progress` (or None) updated with the simulated time;
* ``checkpoint(t, n)``: called every ``checkpoint_every`` steps (a hook for restart files).

The model is three callables, so the gas stepper and the coupled gas-parcel stepper share the loop:

``max_dt(t) -> float``
    Largest stable step [s] from the current state.
``advance(dt, t) -> str | None``
    Advance the state by ``dt`` from ``t``; return None on success, or a one-line description of
    where the new state is not finite (the state is then left unchanged).
``record(t)``
    Store the current state as the output at time ``t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cavitypde.result import STATUS_EVENT, STATUS_FAILED, STATUS_SUCCESS, SolverResult

__all__ = ["March", "march", "stops"]


@dataclass
class March(SolverResult):
    """Outcome of :func:`march`.

    Attributes
    ----------
    t : float
        Time reached [s].
    n_steps : int
        Steps taken.
    status : int
        0 reached ``t_end``; 1 stopped by the callback; -1 failed (budget, non-finite state or step).
    message : str
        One line; for a failure where and when.
    """

    t: float
    n_steps: int
    status: int
    message: str


def stops(t_end, t_eval=None, cuts=()):
    """(marks, stops): the recorded output times and every time the loop must hit exactly [s]."""
    marks = sorted({float(s) for s in (() if t_eval is None else t_eval) if 0 <= s < t_end}
                   | {float(t_end)})
    extra = {float(c) for c in cuts if 0 < c < t_end}
    return marks, sorted(set(marks) | extra)


def march(max_dt, advance, record, t_end, *, t_eval=None, cuts=(), max_steps=10_000_000,
          dt_cap=math.inf, callback=None, progress=None, checkpoint=None, checkpoint_every=0,
          where="pic", t0=0.0):
    """Run the explicit loop from ``t0`` to ``t_end`` (see the module docstring); returns :class:`March`.

    ``dt_cap`` bounds every step [s].  ``t0`` is recorded first when it is one of the output times
    (``t_eval`` containing 0).
    """
    marks, targets = stops(t_end, t_eval, cuts)
    t, n = float(t0), 0
    if marks and t_end > t0 and marks[0] == t0:
        record(t0)
    k = 0

    def finish(status, message):
        if progress is not None:
            progress.update(t)
        return March(t=t, n_steps=n, status=status, message=message)

    while t < t_end:
        while k < len(targets) and targets[k] <= t:
            k += 1
        target = targets[k]
        dt = min(max_dt(t), dt_cap)
        if dt == math.inf:
            dt = target - t
        if not (math.isfinite(dt) and dt > 0):
            record(t)
            return finish(STATUS_FAILED, f"{where}: time step {dt!r} (non-finite state) at t = {t:.6g} s "
                          f"after {n} steps")
        last = t + dt >= target * (1 - 1e-14)
        if last:
            dt = target - t
        bad = advance(dt, t)
        if bad is not None:
            record(t)
            return finish(STATUS_FAILED, f"{where}: non-finite state ({bad}) in step {n + 1} from "
                          f"t = {t:.6g} s (dt = {dt:.3g} s); last good state kept")
        t = target if last else t + dt
        n += 1
        if last and t in marks:
            record(t)
        if progress is not None:
            progress.update(t)
        if checkpoint is not None and checkpoint_every and n % checkpoint_every == 0:
            checkpoint(t, n)
        if callback is not None and callback(t):
            if not (last and t in marks):
                record(t)
            return finish(STATUS_EVENT, f"stopped by callback at t = {t:.6g} s")
        if n >= max_steps and t < t_end:
            record(t)
            return finish(STATUS_FAILED, f"{where}: step budget max_steps = {max_steps} exhausted at "
                          f"t = {t:.6g} s of t_end = {t_end:.6g} s")
    if t_end == t0:
        record(t)
    return finish(STATUS_SUCCESS, "reached t_end")
