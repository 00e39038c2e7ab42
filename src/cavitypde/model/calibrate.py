r"""Comparison with a measured R_eff(t) and least-squares calibration (paper section 2.3, Table 1).

The experiment of Gao et al. (2018) is mirrored by case N1 (``load_experiment('gao2018')['case']``).
A model (``asymmetric``: the per-direction model; ``equivalent``: the equivalent circle, delta D_b)
predicts ``R_eff(t)``; the prediction at a measured time ``t_k`` is::

    R_pred(t_k) = R_eff^model(t_k - t0)     (R0 while t_k <= t0)

with an optional onset shift ``t0`` [s] (the experiment's clock origin is not the model's).  The
model output is interpolated with a cubic spline in log t on the solver's output grid, one spline
on each side of t_inj; predictions use at least ``N_OUT = 1000`` output times (relative interpolation
error ~2e-7; it falls as the fourth power of the spacing, 5e-6 at 400).

Errors reported by :func:`compare`: ``e_k = (R_pred - R_meas)/R_meas``; mean and maximum of |e_k| over
all times and over ``t >= 20 ms`` (the first three points lie in the onset stage, below or near R0).

Calibration (:func:`calibrate`) minimises ``sum_k (R_pred(t_k) - R_meas(t_k))^2`` (absolute residuals,
i.e. one uniform measurement error; ``weights='relative'`` divides by R_meas) over ``Q_E`` and,
optionally, ``t0``, with :func:`scipy.optimize.least_squares` (3-point finite-difference Jacobian).
The 1-sigma uncertainty is ``sqrt(diag(s^2 (J^T J)^-1))`` with the residual variance
``s^2 = sum r_k^2 / (m - n)``: the scatter of the data about the fitted model sets the error scale.

Injection when Q_E changes (``injection``): E_T stays 5.6e3 J/m, so t_c = E_T/Q_E changes.

* ``'fixed'`` (default): the injection window is held at the case's t_inj (for N1, 100 ms, the
  paper's investigated range from which it derived E_T = Q_E x 100 ms); the injected energy is then
  Q_E x 100 ms and only the rate is fitted.
* ``'follow'``: t_inj = t_c = E_T/Q_E follows Q_E; the total energy E_T is held and the injection
  ends earlier for a larger Q_E.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import least_squares

from cavitypde.errors import CavityInputError, SolverFailure
from cavitypde.params import Params

#: Models that predict an effective radius of a buried cavity.
COMPARE_MODELS = ("asymmetric", "equivalent")
#: Parameters :func:`calibrate` can fit.
FIT_NAMES = ("Q_E", "t0")
INJECTION_POLICIES = ("fixed", "follow")
WEIGHTS = ("absolute", "relative")
#: Errors are also summarised for t >= this time [s].
LATE_TIME = 20e-3
#: Bound on the onset shift |t0| [s].
T0_BOUND = 20e-3
#: Minimum number of output times of a prediction run (interpolation accuracy).
N_OUT = 1000


def check_model(model: str) -> str:
    if model not in COMPARE_MODELS:
        raise CavityInputError(f"unknown model {model!r} for an experiment: accepted {' | '.join(COMPARE_MODELS)}")
    return model


def solve_model(p: Params, model: str):
    """Run ``model`` (asymmetric | equivalent) on ``p``; raise :class:`SolverFailure` if it failed."""
    from cavitypde.model import solve

    res = solve(p, model=check_model(model))
    if not res.success:
        raise SolverFailure(res.message, where=model, partial=res)
    return res


def model_params(p: Params, Q_E: float | None = None, *, t_max: float, t0: float = 0.0,
                 injection: str = "fixed") -> Params:
    """``p`` with injection rate ``Q_E``, an end time covering ``t_max - t0`` [s] (5 % margin) and
    at least ``N_OUT`` output times."""
    if injection not in INJECTION_POLICIES:
        raise CavityInputError(f"injection = {injection!r}: accepted {' | '.join(INJECTION_POLICIES)}")
    kw = {}
    if Q_E is not None:
        kw["Q_E"] = float(Q_E)
        kw["t_inj"] = p.t_injection if injection == "fixed" else None
    q = p.replace(**kw) if kw else p
    return q.replace(t_end_star=max(q.t_end_star, 1.05 * (t_max - t0) / q.t_c), n_out=max(q.n_out, N_OUT))


def interpolate_radius(res, t) -> np.ndarray:
    """R_eff [m] of result ``res`` at times ``t`` [s] (cubic spline in log t; R0 for t <= 0)."""
    t = np.asarray(t, dtype=float)
    out = np.full(t.shape, res.params.R0)
    pos = t > 0
    if np.any(t[pos] > res.t[-1] * (1 + 1e-12)):
        raise SolverFailure(f"prediction asked at t = {t.max():g} s beyond the run's end {res.t[-1]:g} s "
                            f"({res.message})", where=res.model, partial=res)
    # one spline per injection segment: the third derivative of R jumps at t_inj (an output time)
    ti = res.params.t_injection
    for lo, hi in ((0.0, ti), (ti, math.inf)):
        m = (res.t > 0) & (res.t <= hi) if lo == 0.0 else (res.t >= lo)
        k = pos & (t > lo) & (t <= hi)
        if not k.any():
            continue
        f = CubicSpline(np.log(res.t[m]), res.R[m])
        out[k] = f(np.log(t[k]))
    return out


def predict(p: Params, model: str, t, *, t0: float = 0.0, Q_E: float | None = None,
            injection: str = "fixed"):
    """Predicted R_eff [m] at measured times ``t`` [s] and the model result.

    Returns ``(R_pred, result)``; the run uses :func:`model_params` (injection rate ``Q_E``, policy
    ``injection``) and ends after ``max(t) - t0``.
    """
    t = np.asarray(t, dtype=float)
    q = model_params(p, Q_E, t_max=float(t.max()), t0=t0, injection=injection)
    res = solve_model(q, model)
    return interpolate_radius(res, t - t0), res


def error_summary(t, R_meas, R_pred, late: float = LATE_TIME) -> dict:
    """Signed relative errors and their mean/max |.| over all times and over t >= ``late`` [s].

    The late statistics are NaN (``n_late = 0``) when no measurement lies at or after ``late``.
    """
    t = np.asarray(t, dtype=float)
    e = (np.asarray(R_pred) - np.asarray(R_meas)) / np.asarray(R_meas)
    a = np.abs(e)
    late_m = t >= late - 1e-12
    n_late = int(late_m.sum())
    nan = float("nan")
    return {"rel_err": e,
            "mean_rel_err_all": float(a.mean()), "max_rel_err_all": float(a.max()),
            "mean_rel_err_late": float(a[late_m].mean()) if n_late else nan,
            "max_rel_err_late": float(a[late_m].max()) if n_late else nan,
            "late_from_s": late, "n_all": int(t.size), "n_late": n_late,
            "rms_abs_err_m": float(np.sqrt(np.mean((np.asarray(R_pred) - R_meas) ** 2)))}


def compare(p: Params, t, R_meas, model: str, *, t0: float = 0.0) -> dict:
    """Prediction of ``model`` against measured R_eff [m] at times t [s].

    Returns a dict with ``R_pred`` [m], the :func:`error_summary` entries and ``result`` (the run).
    """
    R_pred, res = predict(p, model, t, t0=t0)
    out = error_summary(t, R_meas, R_pred)
    out.update({"R_pred": R_pred, "result": res, "model": model, "t0_s": t0})
    return out


@dataclass
class Calibration:
    """Result of :func:`calibrate`.

    Attributes
    ----------
    values, sigma : dict
        Fitted value and 1-sigma uncertainty per fitted name (``Q_E`` [J m^-1 s^-1], ``t0`` [s]).
    correlation : ndarray, shape (n, n)
        Correlation matrix of the fitted parameters.
    params : Params
        The parameters of the fitted run (Q_E, t_inj and t_end_star set).
    t0 : float
        Onset shift of the fitted run [s] (0 unless fitted).
    summary : dict
        :func:`error_summary` of the fitted prediction, plus ``R_pred`` [m].
    status, message, nfev : solver report of ``least_squares``.
    residual_std : float
        s = sqrt(sum r^2/(m - n)) [m] (or [-] with relative weights).
    at_bound : list of str
        Fitted names that ended on a bound (their sigma is then not meaningful).
    """

    values: dict
    sigma: dict
    correlation: np.ndarray
    params: Params
    t0: float
    summary: dict
    status: int
    message: str
    nfev: int
    residual_std: float
    fit: tuple = ()
    model: str = ""
    injection: str = "fixed"
    weights: str = "absolute"
    at_bound: list = field(default_factory=list)
    result: object = field(default=None, repr=False)


def calibrate(p: Params, t, R_meas, *, model: str = "equivalent", fit: Sequence[str] = ("Q_E",),
              injection: str = "fixed", weights: str = "absolute", t0: float = 0.0) -> Calibration:
    """Least-squares fit of ``fit`` (a subset of ``Q_E``, ``t0``) to measured R_eff(t).

    Parameters
    ----------
    p : Params
        Starting parameters (``p.Q_E`` is the initial guess and the scale of the Q_E unknown).
    t, R_meas : array_like, shape (m,)
        Measured times [s] and effective radii [m].
    model : {'asymmetric', 'equivalent'}
    fit : sequence of str
        Unknowns; names not fitted keep their value (``t0`` the argument ``t0`` [s]).
    injection : {'fixed', 'follow'}
        Whether t_inj stays fixed or follows t_c = E_T/Q_E (module docstring).
    weights : {'absolute', 'relative'}
        Residuals ``R_pred - R_meas`` [m] or ``(R_pred - R_meas)/R_meas``.
    """
    check_model(model)
    fit = tuple(dict.fromkeys(fit))
    if not fit:
        raise CavityInputError("nothing to fit: accepted --fit Q_E and/or --fit t0")
    for name in fit:
        if name not in FIT_NAMES:
            raise CavityInputError(f"cannot fit {name!r}: accepted {' | '.join(FIT_NAMES)}")
    if weights not in WEIGHTS:
        raise CavityInputError(f"weights = {weights!r}: accepted {' | '.join(WEIGHTS)}")
    model_params(p, t_max=1.0, injection=injection)  # validates the policy
    t = np.asarray(t, dtype=float)
    R_meas = np.asarray(R_meas, dtype=float)
    if t.size <= len(fit):
        raise CavityInputError(f"{t.size} data points for {len(fit)} unknowns: need more points than unknowns")
    Q_ref, t_ref = p.Q_E, 1e-3  # unknowns are x = (Q_E/Q_ref, t0/1 ms)
    w = np.ones_like(R_meas) if weights == "absolute" else 1.0 / R_meas
    # Bounds: Q_E within a factor 20 of the start; |t0| <= T0_BOUND (measurements before the onset
    # are predicted R0, and R_eff(t - t0) is C^1 there because the cavity starts at rest).
    lo = {"Q_E": 0.05, "t0": -T0_BOUND / t_ref}
    hi = {"Q_E": 20.0, "t0": T0_BOUND / t_ref}
    x0 = np.array([1.0 if n == "Q_E" else t0 / t_ref for n in fit])

    def unpack(x):
        d = dict(zip(fit, x))
        return (d.get("Q_E", 1.0) * Q_ref, d["t0"] * t_ref if "t0" in d else t0)

    def residual(x):
        Q, tt0 = unpack(x)
        R_pred, _ = predict(p, model, t, t0=tt0, Q_E=Q, injection=injection)
        return (R_pred - R_meas) * w

    sol = least_squares(residual, x0, jac="3-point", bounds=([lo[n] for n in fit], [hi[n] for n in fit]),
                        x_scale=1.0, diff_step=1e-4, xtol=1e-10, ftol=1e-12, gtol=1e-12)
    m, n = t.size, len(fit)
    s2 = 2.0 * sol.cost / (m - n)
    J = sol.jac
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((n, n), np.nan)
    scales = np.array([Q_ref if k == "Q_E" else t_ref for k in fit])
    sd = np.sqrt(np.abs(np.diag(cov))) * scales
    with np.errstate(invalid="ignore", divide="ignore"):
        dstd = np.sqrt(np.abs(np.diag(cov)))
        corr = cov / np.outer(dstd, dstd)
    Q, tt0 = unpack(sol.x)
    R_pred, res = predict(p, model, t, t0=tt0, Q_E=Q, injection=injection)
    summ = error_summary(t, R_meas, R_pred)
    summ["R_pred"] = R_pred
    values = {k: float(v) for k, v in zip(fit, sol.x * scales)}
    at_bound = [k for k, a in zip(fit, sol.active_mask) if a != 0]
    return Calibration(values=values, sigma={k: float(s) for k, s in zip(fit, sd)}, correlation=corr, at_bound=at_bound,
                       params=res.params, t0=tt0, summary=summ, status=int(sol.status), message=str(sol.message),
                       nfev=int(sol.nfev), residual_std=float(math.sqrt(s2)), fit=fit, model=model,
                       injection=injection, weights=weights, result=res)


def synthesize(p: Params, model: str, t, *, Q_E: float, t0: float = 0.0, injection: str = "fixed") -> np.ndarray:
    """R_eff [m] the model itself predicts at times t [s] for rate ``Q_E`` and shift ``t0`` (test data)."""
    R, _ = predict(p, model, t, t0=t0, Q_E=Q_E, injection=injection)
    return R
