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

from cavitypde.errors import CavityInputError

__all__ = ["MODEL_NAMES", "model_for", "solve_case"]

#: Closed models accepted by :func:`solve_case` (``None``: from the case geometry).
MODEL_NAMES = ("symmetric", "equivalent", "asymmetric")
#: Leak-off laws that need the porous solvers (symmetric model only).
POROUS_LEAKS = ("resolved", "transient")


def model_for(params, model: str | None = None) -> str:
    """The closed model to run: ``model`` if given (validated), else the one of the geometry."""
    from cavitypde.model import default_model

    if model is None or model == "auto":
        return default_model(params)
    if model not in MODEL_NAMES:
        raise CavityInputError(f"unknown model {model!r}: accepted {' | '.join(MODEL_NAMES)} (default: from the "
                               "case geometry)")
    return model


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

            return solve_transient(params, progress=progress)
        from cavitypde.porous.resolved import resolved_leakoff

        def leak(R, R_m, P):
            return resolved_leakoff(params, R, R_m, P)

        from cavitypde.model import solve

        return solve(params, name, progress=progress, leak_velocity=leak)
    from cavitypde.model import solve

    return solve(params, name, progress=progress)
