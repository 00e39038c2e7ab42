"""Progress feedback on stderr for long work, shared by every solver and command.

On a terminal a :mod:`tqdm` bar shows the work done (simulated time [s], cases, sweeps, ...) and an ETA;
when stderr is not a terminal (a log file, CI) one plain line is written per reported step, never a
carriage return. :func:`set_quiet` (the CLI's ``--quiet``) silences everything.

Solvers take a ``progress`` argument that is either ``None`` (silent, the library default) or a
:class:`Progress` created by the caller; they call :meth:`Progress.update` with the absolute amount of
work done. Nothing here is ever inside a numerical kernel: the solver loop reports, at most once per
step, and this module throttles the output.

Examples
--------
>>> with Progress(total=2.0, label="S4", unit="s") as bar:   # doctest: +SKIP
...     for t in solver_steps():
...         bar.update(t)
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress", "set_quiet", "is_quiet", "steps"]

_QUIET = False


def set_quiet(quiet: bool = True) -> None:
    """Silence (or re-enable) every progress report of this process."""
    global _QUIET
    _QUIET = bool(quiet)


def is_quiet() -> bool:
    """True if :func:`set_quiet` silenced progress reports."""
    return _QUIET


class Progress:
    """Progress of one piece of work from 0 to ``total``.

    Parameters
    ----------
    total : float
        Amount of work at completion, in ``unit`` (e.g. the end time [s], or a number of cases).
    label : str
        Short name shown before the bar or at the start of each line.
    unit : str
        Unit of the work amount ("s" for simulated time, "case", "sweep", ...).
    enabled : bool
        False makes every call a no-op (as does :func:`set_quiet`).
    stream : file-like, optional
        Where to write (default ``sys.stderr``).
    min_interval : float
        Minimum wall time [s] between two plain lines when the stream is not a terminal; the first and
        the last report are always written (default 10 s: a 30-min run logs ~180 lines).
    """

    def __init__(self, total: float, label: str = "", unit: str = "", *, enabled: bool = True,
                 stream=None, min_interval: float = 10.0):
        self.total = float(total) if total and total > 0 else 1.0
        self.label = label
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and not _QUIET
        self.min_interval = float(min_interval)
        self.value = 0.0
        self._v0 = 0.0                  # work done before this process (start_at): not in the ETA's rate
        self._t0 = time.monotonic()
        self._last_line = -float("inf")
        self._bar = None
        self._tty = False
        self._closed = False
        if not self.enabled:
            return
        try:
            self._tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self._tty = False

    def _make_bar(self):
        from tqdm import tqdm

        self._bar = tqdm(total=self.total, initial=self.value, desc=self.label, unit=self.unit or "it",
                         file=self.stream, dynamic_ncols=True, leave=False,
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} {unit} "
                                    "[{elapsed}<{remaining}]")

    # -- reporting -------------------------------------------------------------------------------
    def update(self, value: float, note: str = "") -> None:
        """Report that ``value`` (absolute, in ``unit``) of ``total`` is done; ``note`` is shown too."""
        if not self.enabled or self._closed:
            return
        value = min(max(float(value), 0.0), self.total)
        if self._tty and self._bar is None:
            self._make_bar()
        if self._bar is not None:
            self._bar.update(value - self.value)
            if note:
                self._bar.set_postfix_str(note, refresh=False)
            self.value = value
            return
        self.value = value
        now = time.monotonic()
        if now - self._last_line >= self.min_interval or value >= self.total:
            self._last_line = now
            self._line(note)

    def start_at(self, value: float) -> None:
        """The work starts at ``value`` (absolute, in ``unit``): work done before this process, e.g. by
        the run a checkpoint continues. The bar starts there, and the ETA counts only the rate of the
        work done from now on (it would otherwise credit this process with the earlier work)."""
        if not self.enabled or self._closed:
            return
        self.value = self._v0 = min(max(float(value), 0.0), self.total)
        self._t0 = time.monotonic()
        if self._bar is not None:
            self._bar.close()
        if self._tty:
            self._make_bar()
        else:
            self._last_line = self._t0
            self._line("")

    def step(self, note: str = "") -> None:
        """Advance by one unit of work (for counted work: cases, demo steps)."""
        self.update(self.value + 1.0, note)

    def _line(self, note: str) -> None:
        frac = self.value / self.total
        done = (self.value - self._v0) / self.total          # the part done by this process
        elapsed = time.monotonic() - self._t0
        eta = elapsed * (1.0 - frac) / done if done > 0 else float("nan")
        extra = f" {note}" if note else ""
        # an ETA from the first per cent or the first second of work is noise (work is rarely uniform)
        eta_s = f", eta {eta:.0f} s" if frac < 1 and done >= 0.01 and elapsed >= 1.0 else ""
        self.stream.write(f"{self.label}: {100 * frac:3.0f}% {self.value:.4g}/{self.total:.4g} {self.unit}"
                          f" ({elapsed:.1f} s{eta_s}){extra}\n")
        self.stream.flush()

    def close(self) -> None:
        """End the report (the terminal bar is removed)."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def steps(items, label: str = "", unit: str = "step", *, enabled: bool = True):
    """Iterate over ``items`` reporting one step each (a plain line per item off a terminal)."""
    items = list(items)
    with Progress(len(items), label, unit, enabled=enabled, min_interval=0.0) as bar:
        for item in items:
            yield item
            bar.step()
