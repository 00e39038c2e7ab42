"""The closed ODE model of the seed paper (no FiPy; layer above ``params``, below ``porous``/``pic``).

* :mod:`~cavitypde.model.kernels`   -- the physics, written once: cavity equations 3.4, 3.7/3.9/3.19,
  leak-off laws 3.13, 3.14-3.15, 3.17, Re*, the Forchheimer root (floats and arrays);
* :mod:`~cavitypde.model.segments`  -- the one segment driver (t_inj split, events, extrema, critical
  time, step budget, progress) of the symmetric and per-direction models;
* :mod:`~cavitypde.model.symmetric` -- the centrally symmetric three-equation model;
* :mod:`~cavitypde.model.equivalent` -- the equivalent circle of a buried cavity (eq. 4.3);
* :mod:`~cavitypde.model.asymmetric` -- the per-direction model of a buried cavity (3.16-3.19);
* :mod:`~cavitypde.model.batch`     -- many symmetric cases at once (vectorised Rosenbrock);
* :mod:`~cavitypde.model.leakoff`   -- the leak-off laws with an (R, R_m) signature;
* :mod:`~cavitypde.model.scaling`   -- the late-stage scaling laws of section 4.1;
* :mod:`~cavitypde.model.calibrate` -- comparison with measured R_eff(t) and least-squares fits;
* :mod:`~cavitypde.model.verification` -- invariants and reference agreement as verification problems.
"""

from cavitypde.errors import CavityInputError

#: Model names accepted by :func:`solve` and ``cavitypde run --model``.
MODEL_NAMES = ("symmetric", "equivalent", "asymmetric")


def default_model(params) -> str:
    """The model a case runs with when none is named: ``asymmetric`` for ``geometry = 'buried'`` (or a
    case with only D_b set), else ``symmetric``."""
    if params.geometry == "buried" or (params.geometry is None and params.R_m0 is None):
        return "asymmetric"
    return "symmetric"


def solve(params, model: str | None = None, *, progress=None, leak_velocity=None):
    """Run closed model ``model`` (default :func:`default_model`) on ``params``.

    ``progress`` (a :class:`cavitypde.progress.Progress`) is updated with the simulated time [s];
    ``leak_velocity`` ((R, R_m, P) -> u_l [m/s], for ``leak = 'resolved'``) goes to the symmetric and
    equivalent models.  Returns a :class:`~cavitypde.model.result.CavityResult`.
    """
    model = default_model(params) if model is None else model
    if model not in MODEL_NAMES:
        raise CavityInputError(f"unknown model {model!r}: accepted {' | '.join(MODEL_NAMES)}")
    if model == "asymmetric":
        if leak_velocity is not None:
            raise CavityInputError("leak_velocity is not available in the asymmetric model: accepted with "
                                   "--model symmetric | equivalent")
        from cavitypde.model.asymmetric import solve as _solve

        return _solve(params, progress=progress)
    if model == "equivalent":
        from cavitypde.model.equivalent import solve as _solve
    else:
        from cavitypde.model.symmetric import solve as _solve
    return _solve(params, progress=progress, leak_velocity=leak_velocity)
