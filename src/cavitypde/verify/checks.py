"""The closed-model and porous-flow verification checks as ``cavitypde verify`` problems.

:mod:`cavitypde.model.verification` (energy and mass invariants, formulation and reference agreement,
scaling law) and :mod:`cavitypde.porous.verification` (exact radial solutions of the three laws with
their observed orders, flux uniformity, the bipolar 2-D Darcy problem) return
:class:`cavitypde.result.Check` objects; :func:`as_record` turns one into the result dict of
:mod:`cavitypde.verify.common` so every solver is checked by the same command.  These problems have
their own fixed sizes: ``--cells`` and ``--cfl`` do not apply to them.
"""

from __future__ import annotations

from cavitypde.errors import CavityInputError
from cavitypde.verify.common import record

#: verify name -> (module, function, *positional arguments) of a check (other arguments: its defaults)
CHECKS = {
    "model-energy": ("cavitypde.model.verification", "energy_symmetric"),
    "model-energy-per-direction": ("cavitypde.model.verification", "energy_per_direction"),
    "model-mass-isothermal": ("cavitypde.model.verification", "mass_isothermal"),
    "model-formulations": ("cavitypde.model.verification", "formulations"),
    "model-batch": ("cavitypde.model.verification", "batch_vs_lsoda"),
    "model-reduction": ("cavitypde.model.verification", "per_direction_reduction"),
    "model-scaling": ("cavitypde.model.verification", "scaling_law"),
    "porous-darcy-order": ("cavitypde.porous.verification", "radial_order", "darcy"),
    "porous-ergun-local-order": ("cavitypde.porous.verification", "radial_order", "ergun-local"),
    "porous-ergun-ambient-order": ("cavitypde.porous.verification", "radial_order", "ergun-ambient"),
    "porous-flux-uniformity": ("cavitypde.porous.verification", "flux_uniformity"),
    "porous-bipolar-2d": ("cavitypde.porous.verification", "bipolar_2d"),
}


def as_record(check) -> dict:
    """The verify result dict of a check (no profile, no figure)."""
    kind = getattr(check, "kind", "error")
    details = dict(getattr(check, "details", {}) or {})
    if getattr(check, "detail", ""):
        details["detail"] = check.detail
    reason = None if check.passed else (getattr(check, "message", "") or None)
    return record(check.name, check.value, check.tolerance, check.metric, {}, [], passed=check.passed,
                  kind=kind, reason=reason, **details)


def run(name: str, cells=None, cfl=None) -> dict:
    """Run check ``name`` of :data:`CHECKS` at its own size."""
    if cells is not None or cfl is not None:
        raise CavityInputError(f"--cells/--cfl do not apply to {name}: accepted no --cells and no --cfl "
                               "(the check has its own fixed resolutions)")
    import importlib

    mod, fn, *args = CHECKS[name]
    return as_record(getattr(importlib.import_module(mod), fn)(*args))
