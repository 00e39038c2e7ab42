"""Run a case with the right solver: the one dispatcher of the closed models and the porous-coupled laws.

:func:`solve_case` is what ``cavitypde run`` (and any script) calls.  It picks

* the closed model: ``model`` if given, else the case's geometry (``symmetric`` for a disk with
  ``R_m0``, ``asymmetric`` -- the per-direction model -- for a buried charge with ``D_b``), see
  :data:`cavitypde.cases.DEFAULT_MODEL`;
* the leak-off coupling of ``params.leak``: the closed-form laws (``none``, ``darcy``, ``ergun``) run
  inside the model; ``resolved`` hands the symmetric model the exact steady ring leak-off of
  :func:`cavitypde.porous.resolved.resolved_leakoff` as its ``leak_velocity``; ``transient`` runs the
  coupled FiPy ring :func:`cavitypde.porous.coupled.solve_transient`.

This module sits above ``model`` and ``porous`` (it imports both), below ``io``/``plot``/``cli``.
"""

from __future__ import annotations

import inspect

from cavitypde.errors import CavityInputError

__all__ = ["MODEL_NAMES", "model_for", "solve_case"]

#: Closed models accepted by :func:`solve_case` (``None``: from the case geometry).
MODEL_NAMES = ("symmetric", "equivalent", "asymmetric")
#: Leak-off laws that need the porous solvers (symmetric model only).
POROUS_LEAKS = ("resolved", "transient")


def geometry_of(params) -> str:
    """``symmetric`` or ``buried``: ``params.geometry`` if it has one, else from the length it sets."""
    g = getattr(params, "geometry", None)
    if g:
        return g
    if params.R_m0 is not None and params.D_b is not None:
        raise CavityInputError("R_m0 and D_b are both set and geometry is unset: accepted geometry = "
                               "symmetric (L = R_m0) | buried (L = D_b)")
    return "buried" if params.D_b is not None else "symmetric"


def model_for(params, model: str | None = None) -> str:
    """The closed model to run: ``model`` if given (validated), else the one of the geometry."""
    if model is None or model == "auto":
        return "asymmetric" if geometry_of(params) == "buried" else "symmetric"
    if model not in MODEL_NAMES:
        raise CavityInputError(f"unknown model {model!r}: accepted {' | '.join(MODEL_NAMES)} (default: from the "
                               "case geometry)")
    return model


def _accepts(fn, name: str) -> bool:
    """True if callable ``fn`` has a keyword parameter ``name`` (solvers gain ``progress=`` one by one)."""
    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def _call(fn, *args, progress=None, **kw):
    if progress is not None and _accepts(fn, "progress"):
        kw["progress"] = progress
    return fn(*args, **kw)


def solve_case(params, model: str | None = None, *, progress=None):
    """Integrate ``params`` with closed model ``model`` (default: from the geometry) and its leak law.

    Parameters
    ----------
    params : Params
        The run's parameters.
    model : {'symmetric', 'equivalent', 'asymmetric'} or None
        Closed model; ``None`` follows the geometry (buried -> ``asymmetric``).
    progress : cavitypde.progress.Progress, optional
        Updated with the simulated time [s] by solvers that report progress.

    Returns
    -------
    CavityResult
        As returned by the solver (``status``, ``message``, SI arrays).
    """
    name = model_for(params, model)
    if params.leak in POROUS_LEAKS:
        if name != "symmetric":
            raise CavityInputError(f"leak = {params.leak!r} needs the symmetric model (got --model {name}): "
                                   "accepted leak = none | darcy | ergun for the other models")
        if params.leak == "transient":
            from cavitypde.porous.coupled import solve_transient

            return _call(solve_transient, params, progress=progress)
        from cavitypde.model import symmetric
        from cavitypde.porous.resolved import resolved_leakoff

        if _accepts(symmetric.solve, "leak_velocity"):
            def leak(R, R_m, P):
                return resolved_leakoff(params, R, R_m, P)

            return _call(symmetric.solve, params, progress=progress, leak_velocity=leak)
        return _call(symmetric.solve, params, progress=progress)  # the model still resolves it itself
    if name == "symmetric":
        from cavitypde.model.symmetric import solve
    elif name == "equivalent":
        from cavitypde.model.equivalent import solve
    else:
        from cavitypde.model.asymmetric import solve
    return _call(solve, params, progress=progress)
