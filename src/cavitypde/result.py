"""The result convention shared by every solver (shaped like scipy's ``OdeResult``).

Every solver returns an object with

* ``status`` : int -- ``0`` reached the requested end, ``1`` stopped by a terminal event (a physical
  milestone, not an error), ``-1`` failed (NaN, step-size collapse, budget exhausted);
* ``message`` : str -- one line: what happened, and for a failure where (which solver, stage) and when
  (time [s] or sweep);
* ``success`` : bool -- derived, ``status >= 0`` (never stored separately);

and its arrays in SI units, each documented with its unit in the result's docstring.  A failed result
keeps what was computed up to the failure.  :class:`SolverResult` supplies the derived members; a
result dataclass inherits it and declares ``status`` and ``message`` itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cavitypde.errors import SolverFailure

__all__ = ["SolverResult", "Check", "STATUS_SUCCESS", "STATUS_EVENT", "STATUS_FAILED"]

STATUS_SUCCESS = 0
STATUS_EVENT = 1
STATUS_FAILED = -1


class SolverResult:
    """Mixin of the members derived from ``status`` and ``message``."""

    status: int
    message: str

    @property
    def success(self) -> bool:
        """True unless the solver failed (``status >= 0``)."""
        return self.status >= 0

    def raise_for_status(self, where: str = "") -> "SolverResult":
        """Raise :class:`~cavitypde.errors.SolverFailure` (carrying ``self`` as ``partial``) on failure."""
        if not self.success:
            t = getattr(self, "t", None)
            try:
                t_fail = float(t[-1]) if t is not None and len(t) else float("nan")
            except TypeError:
                t_fail = float(t) if t is not None else float("nan")
            raise SolverFailure(self.message or "solver failed", where=where, t=t_fail, partial=self)
        return self


@dataclass
class Check(SolverResult):
    """Outcome of one verification check (closed model, porous solvers; ``cavitypde verify`` shows it).

    Attributes
    ----------
    name : str
        Check name.
    value : float
        The measured number: an error [-] (``kind = "error"``) or an observed order [-] (``"order"``).
    tolerance : float
        Accepted bound: upper for errors, lower for orders.
    passed : bool
        Whether ``value`` is within ``tolerance`` and finite (and any further check in ``details``).
    metric : str
        What ``value`` measures, one line.
    kind : str
        ``"error"`` or ``"order"``.
    status, message : int, str
        0 and a summary when the solvers ran; -1 and where/when if a solver failed (``passed`` False).
    details : dict
        Errors per resolution and other JSON-able numbers.
    detail : str
        What was run (case, options, tolerances), one line.
    """

    name: str
    value: float
    tolerance: float
    passed: bool
    metric: str
    kind: str = "error"
    status: int = 0
    message: str = ""
    details: dict = field(default_factory=dict)
    detail: str = ""
