"""Input validation written once: every bad-input error of the package comes from here.

Each check raises :class:`cavitypde.errors.CavityInputError` with the one-line message ::

    <name> = <value!r> is out of range: accepted <accepted>

(``what`` replaces "is out of range", e.g. "is unknown" for a name that is not an option).  The CLI maps
the error to exit status 2.  This module is in the base layer: it imports only :mod:`cavitypde.errors`
and the standard library, so every layer may use it.

>>> positive("d_p", 1e-3)
>>> in_range("alpha_g", 0.4, 0.0, 1.0, lo_open=True, hi_open=True)
>>> choice("law", "darcy", ("darcy", "ergun"))
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any, Iterable

from cavitypde.errors import CavityInputError

__all__ = ["fail", "require", "is_real", "is_int", "as_python", "python_numbers", "positive", "in_range", "integer",
           "choice"]


def fail(name: str, value: Any, accepted: str, *, what: str = "is out of range") -> None:
    """Raise the one-line :class:`CavityInputError` ``"{name} = {value!r} {what}: accepted {accepted}"``."""
    raise CavityInputError(f"{name} = {value!r} {what}: accepted {accepted}")


def require(cond: Any, name: str, accepted: str, value: Any, *, what: str = "is out of range") -> None:
    """:func:`fail` unless ``cond`` is true."""
    if not cond:
        fail(name, value, accepted, what=what)


def is_real(v: Any) -> bool:
    """True for a finite real number (Python or NumPy scalar), False for a bool, NaN, inf, an integer too
    large for a float (10**400) or anything else."""
    if not isinstance(v, numbers.Real) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def is_int(v: Any) -> bool:
    """True for an integer (Python or NumPy), False for a bool or a float."""
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def as_python(v: Any) -> Any:
    """A validated NumPy scalar as a Python number (NumPy integer -> int, other NumPy real -> float), for
    the fields of frozen dataclasses and whatever goes into JSON, TOML, file names or cache keys; a Python
    int or float, a bool and anything else are returned as they are.

    >>> import numpy as np
    >>> as_python(np.int64(3)), as_python(np.float32(0.5)), as_python(2)
    (3, 0.5, 2)
    """
    if type(v) in (int, float) or isinstance(v, bool) or not isinstance(v, numbers.Real):
        return v
    return int(v) if isinstance(v, numbers.Integral) else float(v)


def python_numbers(obj: Any, names: Iterable[str] | None = None) -> None:
    """Store the fields ``names`` (default: all) of the (frozen) dataclass ``obj`` through :func:`as_python`,
    in place: NumPy scalars become Python numbers, everything else stays."""
    for name in (f.name for f in dataclasses.fields(obj)) if names is None else names:
        object.__setattr__(obj, name, as_python(getattr(obj, name)))


def positive(name: str, v: Any, accepted: str = "> 0 (finite)") -> None:
    """Require a finite real number ``v > 0``."""
    require(is_real(v) and v > 0, name, accepted, v)


def _bounds_text(name: str, lo, hi, lo_open: bool, hi_open: bool) -> str:
    left = "" if lo is None else f"{lo:g} {'<' if lo_open else '<='} "
    right = "" if hi is None else f" {'<' if hi_open else '<='} {hi:g}"
    return f"{left}{name}{right}"


def in_range(name: str, v: Any, lo=None, hi=None, *, lo_open: bool = False, hi_open: bool = False,
             accepted: str | None = None, integer: bool = False) -> None:
    """Require a finite real (``integer=True``: an integer) ``v`` with ``lo <= v <= hi``.

    ``lo_open``/``hi_open`` make a bound strict; ``None`` drops it.  ``accepted`` defaults to the bounds
    written out, e.g. ``0 < alpha_g < 1``.
    """
    ok = is_int(v) if integer else is_real(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v < hi if hi_open else v <= hi
    if not ok:
        fail(name, v, accepted if accepted is not None else _bounds_text(name, lo, hi, lo_open, hi_open))


def integer(name: str, v: Any, lo=None, hi=None, *, accepted: str | None = None) -> None:
    """Require an integer ``lo <= v <= hi`` (either bound may be ``None``)."""
    in_range(name, v, lo, hi, accepted=accepted, integer=True)


def choice(name: str, v: Any, options: Iterable, *, accepted: str | None = None,
           what: str = "is out of range") -> None:
    """Require ``v`` to be one of ``options``; ``accepted`` defaults to ``"a | b | c"``."""
    options = tuple(options)
    require(v in options, name, accepted if accepted is not None else " | ".join(map(str, options)), v, what=what)
