r"""The three solvers side by side: closed models, the transient ("buffer") leak-off and the particle solver.

Pipeline layer (above ``model``, ``porous``, ``pic`` and :mod:`cavitypde.drivers`, below ``plot`` and
``cli``): it computes, it never writes or plots (except :func:`run_pic`, which hands a folder to the
particle-run pipeline :mod:`cavitypde.picrun`).

A solver enters as a :class:`Series`: the dimensionless time series of one run, from a solver result
(:func:`series_from_result`) or from a run folder holding ``timeseries.csv`` (:func:`series_from_folder`,
the particle solver's folder, or any ``cavitypde run`` folder).  :func:`compare_series` puts several
series on a common t* grid and builds the error table against a reference; :func:`compare_case` runs
the models of a case and calls it.

Definitions (``docs/pic_validation.md``)
----------------------------------------
* Radius: R* = R/R_m0 (symmetric) or R_eff* = R_eff/D_b (buried; ``R_eff_star`` of the per-direction
  model and of the particle solver, ``R_star`` of the equivalent circle, whose R is its R_eff).
* Common end T = the earliest end time t* among the series (the experiment excluded); the error window
  is [``t_from``, T] with ``t_from`` = 0.3 by default (where the closed model no longer depends on R0).
* Every series is interpolated linearly in t* onto ``n_err`` uniformly spaced times of the window.  With
  ``e_k = (X_model(t_k) - X_ref(t_k)) / X_ref(t_k)``: ``R_mean_rel_err`` = mean_k |e_k|,
  ``R_max_rel_err`` = max_k |e_k|, ``R_signed_mean_rel_err`` = mean_k e_k (> 0: the model is larger).
* Peak pressure: ``peak_P_star`` of each series (the solver's extremum over every step when it reports
  it, else the largest sample); ``peak_P_rel_diff = peak/peak_ref - 1``;
  ``peak_overpressure_rel_diff = (peak - 1)/(peak_ref - 1) - 1`` (the overpressure is what differs).
* Leak-off: u* on the same window, mean |e_k| over the times where both u* are finite and u*_ref != 0
  (``u_n_points`` says how many).
* The reference is the particle run when present, else the first model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cavitypde.checks import is_int
from cavitypde.errors import CavityInputError

__all__ = ["MODEL_CHOICES", "ODE_MODELS", "Series", "Comparison", "default_models", "parse_models",
           "series_from_result", "series_from_columns", "series_from_folder", "experiment_series",
           "compare_series", "compare_case", "experiment_errors", "onset_shift", "run_ode", "pic_setup", "run_pic", "ensure_pic",
           "pic_state"]

#: Closed-model runs (solve_case) and what each name means.
ODE_MODELS = {"symmetric": "symmetric closed model (3.4, 3.7, 3.14)",
              "equivalent": r"equivalent circle, R_m0 = delta D_b (4.3)",
              "asymmetric": "per-direction model (3.16, 3.17, 3.19)",
              "transient": "symmetric model, transient FiPy ring leak-off (leak = transient)"}
#: Every name ``--models`` accepts.
MODEL_CHOICES = tuple(ODE_MODELS) + ("pic", "gao")
#: Default error window start [t_c].
T_FROM = 0.3
#: Points of the uniform error grid.
N_ERR = 141
#: Points of the (geometric) common grid of the output series.
N_GRID = 200
#: Experiment errors are also given for t >= this time [s] (as cavitypde.model.calibrate).
GAO_LATE_S = 20e-3
#: The experiment of case N1.
GAO_EXPERIMENT = "gao2018"


@dataclass
class Series:
    """Dimensionless time series of one solver run (or of the experiment).

    Attributes
    ----------
    name : str
        Model name (``symmetric``, ``pic``, ``gao``, ...).
    t_star : ndarray, shape (n,)
        t/t_c [-], increasing.
    R_star : ndarray, shape (n,)
        R/L [-] (buried: R_eff/D_b).
    P_star, u_star : ndarray, shape (n,) or None
        P/P0 and u_leak t_c/L [-]; None when the source has none (the experiment).
    peak_P_star : float
        Largest P/P0 of the run [-] (NaN without pressure).
    peak_source : str
        Where the peak comes from (``solver`` extrema or ``samples``).
    outline : dict or None
        Long-format outline (``t_s`` [s], ``theta_rad`` [rad], ``R_cavity_m`` [m], ``R_outer_m`` [m])
        when the source has one.
    status : int
        0 ok, 1 stopped by an event, -1 failure (what was computed is kept).
    message, source : str
        The solver's message; where the series came from (``solver`` or a folder path).
    extra : dict
        ``Rdot_star`` (dR*/dt* [-]) and ``R_outer_star`` [-] when known.
    """

    name: str
    t_star: np.ndarray
    R_star: np.ndarray
    P_star: np.ndarray | None = None
    u_star: np.ndarray | None = None
    peak_P_star: float = float("nan")
    peak_source: str = "samples"
    outline: dict | None = None
    status: int = 0
    message: str = ""
    source: str = "solver"
    extra: dict = field(default_factory=dict)

    @property
    def t_end(self) -> float:
        return float(self.t_star[-1]) if self.t_star.size else float("nan")

    def at(self, key: str, t_star) -> np.ndarray:
        """Series ``key`` (``R_star``, ``P_star``, ``u_star``) interpolated linearly in t* at ``t_star``
        (NaN outside the series' time range or where the series has no such quantity)."""
        y = getattr(self, key) if key in ("R_star", "P_star", "u_star") else self.extra.get(key)
        t_star = np.asarray(t_star, dtype=float)
        if y is None or self.t_star.size < 2:
            return np.full(t_star.shape, np.nan)
        inside = (t_star >= self.t_star[0] - 1e-12) & (t_star <= self.t_star[-1] * (1 + 1e-12))
        out = np.interp(t_star, self.t_star, y)
        return np.where(inside, out, np.nan)


def _validate_series(s: Series) -> Series:
    t = np.asarray(s.t_star, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise CavityInputError(f"series {s.name!r} ({s.source}): needs at least two times, got {t.size}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise CavityInputError(f"series {s.name!r} ({s.source}): t_star must be finite and non-decreasing")
    for k in ("R_star", "P_star", "u_star"):
        v = getattr(s, k)
        if v is not None and np.asarray(v).shape != t.shape:
            raise CavityInputError(f"series {s.name!r} ({s.source}): {k} has {np.asarray(v).size} values for "
                                   f"{t.size} times")
    # repeated times (an output at t_inj written twice): keep the last sample of each
    keep = np.append(np.diff(t) > 0, True)
    s.t_star = t[keep]
    for k in ("R_star", "P_star", "u_star"):
        v = getattr(s, k)
        if v is not None:
            setattr(s, k, np.asarray(v, dtype=float)[keep])
    s.extra = {k: np.asarray(v, dtype=float)[keep] if np.ndim(v) == 1 and np.size(v) == keep.size else v
               for k, v in s.extra.items()}
    if math.isnan(s.peak_P_star) and s.P_star is not None and np.isfinite(s.P_star).any():
        s.peak_P_star = float(np.nanmax(s.P_star))
        s.peak_source = "samples"
    return s


def series_from_columns(name: str, cols: dict, *, geometry: str, peak_P_star: float | None = None,
                        outline: dict | None = None, status: int = 0, message: str = "",
                        source: str = "solver") -> Series:
    """A :class:`Series` from timeseries.csv columns (docs/outputs.md names).

    Radius column: ``R_eff_star`` if present (per-direction model, buried particle runs), else ``R_star``.
    """
    if "t_star" not in cols:
        raise CavityInputError(f"{source}: timeseries has no 't_star' column (found {', '.join(cols) or 'none'})")
    rkey = "R_eff_star" if "R_eff_star" in cols else "R_star"
    if rkey not in cols:
        raise CavityInputError(f"{source}: timeseries has no 'R_star' or 'R_eff_star' column "
                               f"(found {', '.join(cols)})")
    extra = {}
    if "R_outer_m" in cols:
        rm = "R_eff_m" if "R_eff_m" in cols else "R_cavity_m"
        if rm in cols:
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.asarray(cols[rkey]) / np.asarray(cols[rm])
            extra["R_outer_star"] = np.asarray(cols["R_outer_m"]) * scale
    s = Series(name=name, t_star=np.asarray(cols["t_star"], dtype=float), R_star=np.asarray(cols[rkey], dtype=float),
               P_star=np.asarray(cols["P_star"], dtype=float) if "P_star" in cols else None,
               u_star=np.asarray(cols["u_star"], dtype=float) if "u_star" in cols else None,
               peak_P_star=float("nan") if peak_P_star is None else float(peak_P_star),
               peak_source="solver" if peak_P_star is not None else "samples", outline=outline, status=status,
               message=message, source=source, extra=extra)
    return _validate_series(s)


def series_from_result(name: str, res, *, geometry: str) -> Series:
    """A :class:`Series` from a closed-model (or particle) result with ``.columns()``."""
    cols = res.columns()
    ex = getattr(res, "extrema", None) or {}
    P0 = res.params.P0 if hasattr(res, "params") else None
    peak = ex.get("P_max_Pa") / P0 if ("P_max_Pa" in ex and P0) else ex.get("P_max_star")
    outline = None
    extra = getattr(res, "extra", None) or {}
    if "csv" in extra and "outline.csv" in extra["csv"]:
        outline = {k: np.asarray(v) for k, v in extra["csv"]["outline.csv"].items()}
    elif hasattr(res, "outline"):
        outline = {k: np.asarray(v) for k, v in res.outline().items()}
    return series_from_columns(name, cols, geometry=geometry, peak_P_star=peak, outline=outline,
                               status=int(getattr(res, "status", 0)), message=str(getattr(res, "message", "")))


def series_from_folder(name: str, folder, *, geometry: str, case_id: str | None = None) -> Series:
    """A :class:`Series` from a run folder: ``timeseries.csv`` (required), ``outline.csv`` and
    ``summary.json`` (``peak_P_star``, ``solver.status``/``message``, ``case``) when present.

    Raises :class:`CavityInputError` (one line) for a missing folder, a folder without a readable
    ``timeseries.csv``, or a ``summary.json`` naming another case than ``case_id``.
    """
    import json

    from cavitypde.io.output import read_csv

    folder = Path(folder)
    if not folder.is_dir():
        raise CavityInputError(f"run folder {str(folder)!r} does not exist: accepted a finished run folder "
                               "holding timeseries.csv")
    ts = folder / "timeseries.csv"
    if not ts.is_file():
        hint = " (an interrupted particle run: continue it first)" if (folder / "checkpoint.pkl").exists() else ""
        raise CavityInputError(f"run folder {str(folder)!r} has no timeseries.csv{hint}: accepted a finished "
                               "run folder")
    try:
        cols = read_csv(ts)
    except (ValueError, IndexError, UnicodeDecodeError) as exc:
        raise CavityInputError(f"cannot read {str(ts)!r}: {str(exc).splitlines()[0]}") from None
    summary = {}
    if (folder / "summary.json").is_file():
        try:
            summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise CavityInputError(f"cannot read {str(folder / 'summary.json')!r}: {str(exc).splitlines()[0]}") from None
        if not isinstance(summary, dict):
            summary = {}
    if case_id is not None and summary.get("case") not in (None, case_id):
        raise CavityInputError(f"run folder {str(folder)!r} is a run of case {summary.get('case')!r}, not "
                               f"{case_id!r}")
    peak = summary.get("peak_P_star")
    if peak is None:
        peak = (summary.get("extrema") or {}).get("P_max_star")
    outline = None
    if (folder / "outline.csv").is_file():
        try:
            outline = read_csv(folder / "outline.csv")
        except (ValueError, IndexError, UnicodeDecodeError) as exc:
            raise CavityInputError(f"cannot read {str(folder / 'outline.csv')!r}: {str(exc).splitlines()[0]}") from None
    solver = summary.get("solver") or {}
    return series_from_columns(name, cols, geometry=geometry, peak_P_star=peak, outline=outline,
                               status=int(solver.get("status", 0) or 0), message=str(solver.get("message", "")),
                               source=str(folder))


def experiment_series(params, experiment: str = GAO_EXPERIMENT) -> tuple[Series, np.ndarray, np.ndarray]:
    """The measured R_eff(t) of ``experiment`` as a :class:`Series` on the case's t_c and L = D_b.

    Returns ``(series, t [s], R_eff [m])``.
    """
    from cavitypde.cases import load_experiment

    exp = load_experiment(experiment)
    t = np.asarray(exp["table"]["t_ms"], dtype=float) * 1e-3
    R = np.asarray(exp["table"]["R_eff_mm"], dtype=float) * 1e-3
    s = Series(name="gao", t_star=t / params.t_c, R_star=R / params.L, source=str(exp["path"]),
               message=f"{exp['id']} (measured)")
    return _validate_series(s), t, R


# ----------------------------------------------------------------------------- the comparison
@dataclass
class Comparison:
    """Several series of one case on common grids, and the error table against a reference.

    Attributes
    ----------
    case : str
    geometry : str
        ``symmetric`` or ``buried``.
    series : dict
        Model name -> :class:`Series` (in the order given).
    reference : str
        The reference model's name.
    t_from, t_to : float
        Error window [t_c].
    grid : ndarray
        Common (geometric) t* grid of :meth:`on_grid` [-].
    t_err : ndarray
        Uniform error grid on [t_from, t_to] [-].
    errors : list of dict
        One row per model other than the reference (keys in :data:`ERROR_KEYS`).
    notes : list of str
    """

    case: str
    geometry: str
    series: dict
    reference: str
    t_from: float
    t_to: float
    grid: np.ndarray
    t_err: np.ndarray
    errors: list
    notes: list = field(default_factory=list)

    @property
    def radius_name(self) -> str:
        return "R_eff_star" if self.geometry == "buried" else "R_star"

    def on_grid(self) -> dict:
        """Columns ``t_star`` and ``<quantity>_<model>`` of every series on :attr:`grid` (NaN outside a
        series' range)."""
        cols = {"t_star": self.grid}
        rn = self.radius_name
        for name, s in self.series.items():
            cols[f"{rn}_{name}"] = s.at("R_star", self.grid)
            if s.P_star is not None:
                cols[f"P_star_{name}"] = s.at("P_star", self.grid)
            if s.u_star is not None:
                cols[f"u_star_{name}"] = s.at("u_star", self.grid)
        return cols

    def error_columns(self) -> dict:
        """The error table as columns (errors.csv)."""
        return {k: [row[k] for row in self.errors] for k in ERROR_KEYS}

    def to_dict(self) -> dict:
        return {"case": self.case, "geometry": self.geometry, "reference": self.reference,
                "radius": self.radius_name, "window_t_star": [self.t_from, self.t_to], "n_err": int(self.t_err.size),
                "errors": self.errors, "notes": self.notes,
                "series": {n: {"source": s.source, "status": s.status, "message": s.message,
                               "t_star_end": s.t_end, "peak_P_star": s.peak_P_star, "peak_source": s.peak_source}
                           for n, s in self.series.items()}}


#: Columns of the error table.
ERROR_KEYS = ("case", "model", "reference", "t_star_from", "t_star_to", "n_points", "R_mean_rel_err",
              "R_max_rel_err", "R_signed_mean_rel_err", "peak_P_star", "peak_P_star_ref", "peak_P_rel_diff",
              "peak_overpressure_rel_diff", "u_mean_rel_err", "u_n_points")


def _rel(a, b) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return (a - b) / b


def _stats(e) -> tuple[float, float, float, int]:
    e = e[np.isfinite(e)]
    if not e.size:
        nan = float("nan")
        return nan, nan, nan, 0
    return float(np.mean(np.abs(e))), float(np.max(np.abs(e))), float(np.mean(e)), int(e.size)


def compare_series(series: dict, *, case: str = "", geometry: str = "symmetric", reference: str | None = None,
                   t_from: float = T_FROM, n_err: int = N_ERR, n_grid: int = N_GRID) -> Comparison:
    """Common grids and the error table of ``series`` (name -> :class:`Series`), see the module docstring.

    ``reference``: the reference model (default: ``pic`` when present, else the first series).
    """
    if not series:
        raise CavityInputError("nothing to compare: accepted at least one model")
    names = list(series)
    ref = reference or ("pic" if "pic" in series else names[0])
    if ref not in series:
        raise CavityInputError(f"reference {ref!r} is not among the models {', '.join(names)}")
    if not (math.isfinite(t_from) and t_from >= 0):
        raise CavityInputError(f"t_from = {t_from!r} is out of range: accepted >= 0 [t_c]")
    if not (is_int(n_err) and 2 <= n_err <= 100_000):
        raise CavityInputError(f"n_err = {n_err!r} is out of range: accepted an integer 2 <= n_err <= 100000")
    runs = [s for n, s in series.items() if n != "gao"] or list(series.values())
    t_to = min(s.t_end for s in runs)
    notes = []
    for n, s in series.items():
        if s.status != 0:
            notes.append(f"{n}: {s.message or 'status ' + str(s.status)}")
    if t_to > t_from:
        t_err = np.linspace(t_from, t_to, n_err)
    else:
        t_err = np.array([])
        notes.append(f"the common end t* = {t_to:.4g} is before the window start {t_from:g}: no R*/u* errors")
    lo = min((float(s.t_star[s.t_star > 0][0]) for s in runs if np.any(s.t_star > 0)), default=1e-3)
    lo = max(lo, 1e-4 * t_to) if t_to > 0 else lo
    grid = np.geomspace(lo, t_to, n_grid) if t_to > lo > 0 else np.array([t_to])
    r = series[ref]
    R_ref, u_ref = r.at("R_star", t_err), r.at("u_star", t_err)
    rows = []
    for n, s in series.items():
        if n == ref:
            continue
        Rm, Rx, Rs, npts = _stats(_rel(s.at("R_star", t_err), R_ref))
        ue = _rel(s.at("u_star", t_err), u_ref)
        ue[~np.isfinite(u_ref) | (u_ref == 0)] = np.nan
        um, _, _, un = _stats(ue)
        pk, pr = s.peak_P_star, r.peak_P_star
        rows.append({"case": case, "model": n, "reference": ref, "t_star_from": float(t_from), "t_star_to": float(t_to),
                     "n_points": npts, "R_mean_rel_err": Rm, "R_max_rel_err": Rx, "R_signed_mean_rel_err": Rs,
                     "peak_P_star": pk, "peak_P_star_ref": pr,
                     "peak_P_rel_diff": pk / pr - 1.0 if math.isfinite(pk) and math.isfinite(pr) else float("nan"),
                     "peak_overpressure_rel_diff": (pk - 1.0) / (pr - 1.0) - 1.0
                     if math.isfinite(pk) and math.isfinite(pr) and pr != 1.0 else float("nan"),
                     "u_mean_rel_err": um, "u_n_points": un})
    return Comparison(case=case, geometry=geometry, series=dict(series), reference=ref, t_from=float(t_from),
                      t_to=float(t_to), grid=grid, t_err=t_err, errors=rows, notes=notes)


# ----------------------------------------------------------------------------- running the models
def default_models(geometry: str, case_id: str = "") -> list[str]:
    """The default model list of a geometry (symmetric: symmetric, transient, pic; buried: asymmetric,
    equivalent, pic, and gao for N1)."""
    if geometry == "buried":
        return ["asymmetric", "equivalent", "pic"] + (["gao"] if case_id == "N1" else [])
    return ["symmetric", "transient", "pic"]


def parse_models(text: str | None, geometry: str, case_id: str = "") -> list[str]:
    """``"symmetric,pic"`` -> ``["symmetric", "pic"]`` (validated; None -> :func:`default_models`)."""
    if text is None:
        return default_models(geometry, case_id)
    names = [m.strip() for m in str(text).split(",") if m.strip()]
    if not names:
        raise CavityInputError(f"--models {text!r} is empty: accepted a comma-separated list of "
                               f"{' | '.join(MODEL_CHOICES)}")
    for m in names:
        if m not in MODEL_CHOICES:
            raise CavityInputError(f"--models: unknown model {m!r}: accepted a comma-separated list of "
                                   f"{' | '.join(MODEL_CHOICES)}")
    if len(set(names)) != len(names):
        raise CavityInputError(f"--models {text!r} names a model twice: accepted each model once")
    if geometry == "buried" and "transient" in names:
        raise CavityInputError("--models transient needs a symmetric case (the transient ring is the symmetric "
                               "model's): accepted symmetric | equivalent | asymmetric | pic | gao for a buried case")
    if geometry == "symmetric" and ("asymmetric" in names or "equivalent" in names):
        raise CavityInputError("--models asymmetric/equivalent need a buried case (D_b): accepted symmetric | "
                               "transient | pic for a symmetric case")
    if "gao" in names and case_id != "N1":
        raise CavityInputError(f"--models gao: the Gao et al. (2018) data are the experiment of case N1, not "
                               f"{case_id!r}: accepted gao only with N1")
    return names


def run_ode(params, model: str, *, progress=None):
    """The closed-model run of ``model`` (``transient`` = symmetric with ``leak = transient``)."""
    from cavitypde.drivers import solve_case

    if model == "transient":
        return solve_case(params.replace(leak="transient"), "symmetric", progress=progress)
    return solve_case(params, model, progress=progress)


def pic_state(folder) -> str:
    """State of a particle-run folder: ``missing`` (no folder or empty), ``complete`` (timeseries.csv, no
    checkpoint), ``interrupted`` (checkpoint.pkl: continue with resume), ``other`` (anything else)."""
    folder = Path(folder)
    if not folder.is_dir() or not any(folder.iterdir()):
        return "missing"
    if (folder / "checkpoint.pkl").is_file():
        return "interrupted"
    if (folder / "timeseries.csv").is_file():
        return "complete"
    return "other"


def pic_setup(params, *, preset: str = "default", cells: int | None = None, t_end_star: float | None = None):
    """The particle solver's set-up of a case (:func:`cavitypde.pic.cavity.setup_case`; its input errors
    are one-line :class:`CavityInputError`)."""
    try:
        from cavitypde.pic.cavity import setup_case
    except ImportError as exc:
        raise CavityInputError(f"the particle solver's cavity set-ups are not available in this install ({exc}): "
                               "give --pic-dir with a finished pic run folder, or leave pic out of --models") from None
    return setup_case(params, preset=preset, cells=cells, t_end_star=t_end_star)


def run_pic(setup, out, *, resume: bool = False, progress=None, label: str = "pic", case=None,
            resume_command: str | None = None):
    """Run the particle solver's ``setup`` into folder ``out`` (:func:`cavitypde.picrun.run_pic_case`;
    ``resume=True`` continues an interrupted run there; ``case`` names it in its summary.json;
    ``resume_command`` goes into its RESUME.txt).  Returns the run's result."""
    try:
        from cavitypde.picrun import run_pic_case
    except ImportError as exc:
        raise CavityInputError(f"the particle-run pipeline is not available in this install ({exc}): give "
                               "--pic-dir with a finished pic run folder, or leave pic out of --models") from None
    return run_pic_case(setup, Path(out), resume=resume, progress=progress, label=label, case=case,
                        resume_command=resume_command)


def ensure_pic(setup, out, *, progress=None, label: str = "pic", case=None, resume_command: str | None = None) -> str:
    """Make ``out`` a finished particle run folder: nothing if it is one, continue it (resume) if it was
    interrupted, run it if it is missing.  A run that fails is resumed once, which writes the results
    computed up to the failure (status -1 in its summary.json).  Returns the state found
    (:func:`pic_state`)."""
    state = pic_state(out)
    if state == "complete":
        return state
    if state == "other":
        raise CavityInputError(f"{str(out)!r} is neither a finished nor an interrupted particle run: move it away "
                               "and run the command again")
    kw = dict(progress=progress, label=label, case=case, resume_command=resume_command)
    res = run_pic(setup, out, resume=state == "interrupted", **kw)
    if res is not None and getattr(res, "status", 0) == -1 and pic_state(out) == "interrupted":
        run_pic(setup, out, resume=True, **kw)
    return state


def compare_case(case, models, *, pic_dir=None, pic_out=None, preset: str = "default", cells: int | None = None,
                 t_from: float = T_FROM, n_err: int = N_ERR, progress: bool = False) -> Comparison:
    """Run ``models`` on ``case`` (a :class:`cavitypde.cases.Case`) and compare them.

    Parameters
    ----------
    case : Case
        The case (its ``params.t_end_star`` is every run's end).
    models : sequence of str
        Names of :data:`MODEL_CHOICES`.
    pic_dir : path, optional
        A finished particle run folder (``timeseries.csv``): used instead of running ``pic``.
    pic_out : path, optional
        Where ``pic`` runs when ``pic_dir`` is None (:func:`run_pic`; required then).
    preset, cells : for the particle run's set-up.
    progress : bool
        Progress bars for the runs.

    Returns
    -------
    Comparison
        With ``.series`` in the order of ``models``; the ODE results are in ``.series[name].extra['result']``.
    """
    p = case.params
    geometry = case.geometry
    names = parse_models(",".join(models), geometry, case.id)
    if "gao" in names:  # every run covers the measured times (as cavitypde.model.calibrate does)
        t_max = float(experiment_series(p)[1].max())
        p = p.replace(t_end_star=max(p.t_end_star, 1.05 * t_max / p.t_c))
    series = {}
    for m in names:
        if m == "gao":
            series[m] = experiment_series(p)[0]
        elif m == "pic":
            if pic_dir is None:
                if pic_out is None:
                    raise CavityInputError("pic needs --pic-dir or an output folder to run in")
                setup = pic_setup(p, preset=preset, cells=cells, t_end_star=p.t_end_star)
                bar = _bar(p, f"{case.id} pic", progress)
                try:
                    ensure_pic(setup, pic_out, progress=bar, label=f"{case.id} pic", case=case)
                finally:
                    if bar is not None:
                        bar.close()
                folder = pic_out
            else:
                folder = pic_dir
            series[m] = series_from_folder("pic", folder, geometry=geometry, case_id=case.id)
        else:
            bar = _bar(p, f"{case.id} {m}", progress)
            try:
                res = run_ode(p, m, progress=bar)
            finally:
                if bar is not None:
                    bar.close()
            s = series_from_result(m, res, geometry=geometry)
            s.extra["result"] = res
            series[m] = s
    return compare_series(series, case=case.id, geometry=geometry, t_from=t_from, n_err=n_err)


def _bar(p, label, on):
    if not on:
        return None
    from cavitypde.progress import Progress

    return Progress(p.t_end_star * p.t_c, label, "s")


# ----------------------------------------------------------------------------- the experiment (N1)
def experiment_errors(series: dict, params, *, t0: float = 0.0, experiment: str = GAO_EXPERIMENT) -> list[dict]:
    """Errors of each series (not ``gao``) against the measured R_eff(t) of ``experiment``.

    The model is read at the measured times shifted by the onset ``t0`` [s] (R_pred(t_k) =
    R_eff^model(t_k - t0), linear interpolation in t*, R0 before the model's start);
    :func:`cavitypde.model.calibrate.error_summary`: mean and max |rel. error| over all times and over
    t >= 20 ms.  A measured time beyond a model's end is left out of that model's statistics.
    """
    from cavitypde.model.calibrate import error_summary

    _, t, R = experiment_series(params, experiment)
    rows = []
    for n, s in series.items():
        if n == "gao":
            continue
        ts = (t - t0) / params.t_c
        Rp = s.at("R_star", np.maximum(ts, s.t_star[0])) * params.L
        Rp = np.where(ts <= 0, params.R0, Rp)
        ok = np.isfinite(Rp)
        if ok.sum() < 1:
            rows.append({"model": n, "t0_s": t0, "n_all": 0, "note": "no measured time inside the run"})
            continue
        e = error_summary(t[ok], R[ok], Rp[ok], late=GAO_LATE_S)
        rows.append({"model": n, "t0_s": float(t0), "mean_rel_err_all": e["mean_rel_err_all"],
                     "max_rel_err_all": e["max_rel_err_all"], "mean_rel_err_late": e["mean_rel_err_late"],
                     "max_rel_err_late": e["max_rel_err_late"], "n_all": e["n_all"], "n_late": e["n_late"],
                     "late_from_s": GAO_LATE_S})
    return rows


_SHIFTS: dict = {}


def onset_shift(params, experiment: str = GAO_EXPERIMENT, model: str = "equivalent") -> float:
    """The onset shift t0 [s] of :func:`cavitypde.model.calibrate.calibrate` fitted alone (Q_E kept),
    computed once per parameter set."""
    from cavitypde.model import calibrate as cal

    key = (repr(sorted(params.to_dict().items())), experiment, model)
    if key not in _SHIFTS:
        _, t, R = experiment_series(params, experiment)
        _SHIFTS[key] = float(cal.calibrate(params, t, R, model=model, fit=("t0",)).values["t0"])
    return _SHIFTS[key]
