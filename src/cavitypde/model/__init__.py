"""The closed ODE model of the seed paper.

* :mod:`~cavitypde.model.leakoff`  -- leak-off velocity laws (3.13, 3.14/3.15 in closed form, 3.17);
* :mod:`~cavitypde.model.symmetric` -- the centrally symmetric three-equation model (3.4, 3.7/3.9, 3.14);
* :mod:`~cavitypde.model.scaling`  -- the late-stage scaling laws of section 4.1.
"""

from cavitypde.errors import CavityInputError

#: Model names accepted by :func:`solve` and ``cavitypde run --model``.
MODEL_NAMES = ("symmetric", "equivalent", "asymmetric")


def solve(params, model: str = "symmetric"):
    """Run closed model ``model`` on ``params`` and return a :class:`~cavitypde.model.result.CavityResult`."""
    if model not in MODEL_NAMES:
        raise CavityInputError(f"unknown model {model!r}: accepted {' | '.join(MODEL_NAMES)}")
    if model == "symmetric":
        from cavitypde.model.symmetric import solve as _solve
    elif model == "equivalent":
        from cavitypde.model.equivalent import solve as _solve
    else:
        from cavitypde.model.asymmetric import solve as _solve
    return _solve(params)
