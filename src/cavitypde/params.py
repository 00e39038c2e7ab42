"""Frozen, validated physical and numerical parameters (SI units, per unit depth).

One :class:`Params` object describes one run of the closed model.  The medium constants default to
those of :data:`cavitypde.constants.PAPER` (the seed paper's values):

=========  ==================  ============================================================
symbol     default             meaning
=========  ==================  ============================================================
P0         1.0e5 Pa            ambient pressure
rho_s      1500 kg/m^3         bulk density of the granular medium, 0.6 x 2500
alpha_g    0.4                 gas volume fraction of the packed medium
rho_g0     1.18 kg/m^3         ambient gas density
mu_g       1.81e-5 Pa s        gas viscosity
gamma      1.4                 adiabatic index
E_T        5.6e3 J/m           total injected energy per unit depth
R0         2.257e-3 m          initial cavity radius sqrt(A_cell/pi), A_cell = (4 mm)^2
=========  ==================  ============================================================

Derived (paper eq. 3.21, SPEC.md): ``t_c = E_T/Q_E``, ``K_KC = alpha_g^3 d_p^2/(150 (1-alpha_g)^2)``,
``Pi1 = P0 E_T^2/(rho_s Q_E^2 L^2)``, ``Pi2 = E_T/(P0 L^2)``, ``Pi3 = P0 K_KC E_T/(mu_g Q_E L^2)``,
``Pi4 = rho_g0 L d_p Q_E/((1-alpha_g) mu_g E_T)``, with ``L = R_m0`` (symmetric) or ``D_b`` (buried),
``C_R = sqrt((gamma-1) Pi2/(gamma pi))``, ``C_P = 1/(8 Pi1)``, ``t_cr* = sqrt(12.5/Pi1)``.

The length scale follows ``geometry``: ``symmetric`` uses R_m0, ``buried`` uses D_b; with ``geometry``
unset exactly one of R_m0 and D_b may be given (both set is an error, not a silent choice).

Validation happens before anything is computed: every field's type and range, and every derived
quantity (t_c, K_KC, Pi1-Pi4, C_R, C_P, t_cr*) must come out finite and positive, so no value accepted
here overflows downstream.  Bounds that are not physical say why:

* ``n_out <= 1e6`` and ``n_dir <= 1024``: the output arrays (~10 columns x n_out, and per direction
  n_out x (2 n_dir + 1), see :data:`cavitypde.model.asymmetric.MAX_OUTPUT_VALUES`) and the dense
  (2 n_dir + 1)^2 Jacobian of the per-direction model (34 MB at 1024) must fit in memory;
* ``1e-13 <= rtol <= 1e-3``: scipy's solvers need rtol >= 100 eps, and a loose rtol silently changes
  the answer (rtol = 0.09 moves the measured t_cr* of S1 tenfold);
* ``1e-20 <= atol <= 1e-2`` (dimensionless state): below, the error control would demand more than
  the floating-point resolution of R* ~ 1 near t = 0 and the step size collapses;
* ``t_end_star <= 1e3``: by then the late-stage scaling laws of section 4.1 hold to many digits; the
  step budget of the segment driver (:data:`cavitypde.model.segments.MAX_STEPS`) stops anything
  that would otherwise crawl on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from cavitypde.checks import as_python, choice, is_int, is_real, positive, require
from cavitypde.constants import BETA, PAPER, kozeny_carman
from cavitypde.errors import CavityInputError

__all__ = ["Params", "BETA", "kozeny_carman", "dimensionless_numbers", "field_names", "coerce", "CELL_EDGE",
           "GEOMETRY_OPTIONS", "CRITICAL_OVERPRESSURE"]

#: Default injection cell edge [m] (the paper's 1.6 m / 400 mesh).
CELL_EDGE = 4.0e-3

THERMO_OPTIONS = ("adiabatic", "isothermal")
#: Leak-off laws of the closed model.  ``resolved``/``transient`` use the porous solvers.
LEAK_OPTIONS = ("none", "darcy", "ergun", "resolved", "transient")
RE_DENSITY_OPTIONS = ("ambient", "local")
LEAK_DIR_OPTIONS = ("eq317", "eq314")
METHOD_OPTIONS = ("LSODA", "Radau", "BDF", "RK45", "DOP853")
GEOMETRY_OPTIONS = ("symmetric", "buried")
#: Upper bounds of the memory-sized fields (module docstring).
MAX_N_OUT = 1_000_000
MAX_N_DIR = 1024
#: Tolerance ranges (module docstring).
RTOL_RANGE = (1e-13, 1e-3)
ATOL_RANGE = (1e-20, 1e-2)
#: Largest end time [t_c] (module docstring).
MAX_T_END_STAR = 1e3
#: |P/P0 - 1| threshold of the critical time (paper section 4.1): the estimate t_cr* solves
#: C_P t*^-2 = threshold, the measured one is the last time |P* - 1| = threshold.
#: Floors and ceilings that keep every derived quantity representable: the smallest length [m] (a
#: nanometre), bulk density [kg m^-3], largest viscosity [Pa s] and the smallest time in units of t_c
#: (t_end_star, t_inj / t_c) accepted.
MIN_LENGTH = 1e-9
MIN_DENSITY = 1e-6
MAX_VISCOSITY = 1e3
MIN_T_STAR = 1e-9
CRITICAL_OVERPRESSURE = 0.01


@dataclass(frozen=True, kw_only=True)
class Params:
    """Inputs of one cavity run.  Every field is SI.

    Attributes
    ----------
    Q_E : float
        Energy injection rate per unit depth [J m^-1 s^-1].
    d_p : float
        Physical particle diameter [m].
    R_m0 : float or None
        Initial outer radius of the granular disk [m] (symmetric cases).
    D_b : float or None
        Burial depth of the injection point [m] (non-centrally symmetric cases).
    geometry : str or None
        ``symmetric`` (L = R_m0), ``buried`` (L = D_b) or None (the one of R_m0, D_b that is set).
    E_T : float
        Total injected energy per unit depth [J m^-1].
    t_inj : float or None
        Injection duration [s]; ``None`` means ``t_c = E_T/Q_E``.
    P0 : float
        Ambient pressure [Pa].
    rho_s : float
        Bulk density of the granular medium [kg m^-3].
    alpha_g : float
        Gas volume fraction of the packed medium [-], 0 < alpha_g < 1.
    rho_g0 : float
        Ambient gas density [kg m^-3].
    mu_g : float
        Gas dynamic viscosity [Pa s].
    gamma : float
        Adiabatic index [-], > 1.
    R0 : float
        Initial cavity radius [m].
    thermo : str
        ``adiabatic`` (eq. 3.7) or ``isothermal`` (eq. 3.9).
    leak : str
        Leak-off law: ``none``, ``darcy`` (3.13), ``ergun`` (3.14 + 3.15), ``resolved``, ``transient``.
    re_density : str
        Density in Re*: ``ambient`` (rho_g0, as Pi4 is built) or ``local`` (rho_g0 P/P0).
    delta : float
        Shape factor of the equivalent-circle model (eq. 4.3) [-].
    n_dir : int
        Number of directions of the per-direction model [-].
    leak_dir : str
        Per-direction leak-off: ``eq317`` (default) or ``eq314``.
    t_end_star : float
        End of the run in units of t_c [-].
    rtol, atol : float
        Integrator tolerances (atol applies to the dimensionless state).
    method : str
        ``scipy.integrate.solve_ivp`` method (stiff-capable LSODA by default).
    n_out : int
        Number of output times [-].
    """

    Q_E: float
    d_p: float
    R_m0: float | None = None
    D_b: float | None = None
    geometry: str | None = None
    E_T: float = 5.6e3
    t_inj: float | None = None
    P0: float = PAPER.P0
    rho_s: float = PAPER.rho_s
    alpha_g: float = PAPER.alpha_g
    rho_g0: float = PAPER.rho_g0
    mu_g: float = PAPER.mu_g
    gamma: float = PAPER.gamma
    R0: float = math.sqrt(CELL_EDGE**2 / math.pi)
    thermo: str = "adiabatic"
    leak: str = "ergun"
    re_density: str = "ambient"
    delta: float = 2.0
    n_dir: int = 64
    leak_dir: str = "eq317"
    t_end_star: float = 1.0
    rtol: float = 1e-8
    atol: float = 1e-12
    method: str = "LSODA"
    n_out: int = 400

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            t = str(f.type)
            if t.startswith("float") and not (v is None and "None" in t):
                # a NaN or an infinite Python float goes on to the range checks below, which refuse it
                # naming the accepted range
                if not (is_real(v) or isinstance(v, float)):
                    raise CavityInputError(f"{f.name} = {v!r} is not a number: accepted a real value [SI]")
            elif t == "int" and not is_int(v):
                raise CavityInputError(f"{f.name} = {v!r} is not an integer")
            elif t.startswith("str") and not isinstance(v, str) and not (v is None and "None" in t):
                raise CavityInputError(f"{f.name} = {v!r} is not a string")
            object.__setattr__(self, f.name, as_python(v))  # a NumPy scalar: a Python number (JSON, TOML)
        pos = ("Q_E", "d_p", "E_T", "P0", "rho_s", "rho_g0", "mu_g", "R0", "delta", "t_end_star")
        for name in pos:
            v = getattr(self, name)
            positive(name, v)
        # physical floors: below them 1/R0, 1/rho_s and the step sizes under- or overflow downstream
        require(self.R0 >= MIN_LENGTH, "R0", f">= {MIN_LENGTH:g} m", self.R0)
        require(self.rho_s >= MIN_DENSITY, "rho_s", f">= {MIN_DENSITY:g} kg/m^3", self.rho_s)
        require(self.mu_g <= MAX_VISCOSITY, "mu_g", f"0 < mu_g <= {MAX_VISCOSITY:g} Pa s", self.mu_g)
        require(self.t_end_star >= MIN_T_STAR, "t_end_star", f"{MIN_T_STAR:g} <= t_end_star <= {MAX_T_END_STAR:g} [t_c]",
                self.t_end_star)
        require(0.0 < self.alpha_g < 1.0, "alpha_g", "0 < alpha_g < 1", self.alpha_g)
        require(1.0 < self.gamma <= 5.0 / 3.0 + 1e-12, "gamma", "1 < gamma <= 5/3", self.gamma)
        if self.R_m0 is None and self.D_b is None:
            raise CavityInputError("R_m0 and D_b are both unset: accepted one of them > 0 [m]")
        if self.R_m0 is not None:
            require(math.isfinite(self.R_m0) and self.R_m0 > self.R0, "R_m0", f"> R0 = {self.R0:g} m", self.R_m0)
        if self.D_b is not None:
            require(math.isfinite(self.D_b) and self.D_b > self.R0, "D_b", f"> R0 = {self.R0:g} m", self.D_b)
        require(self.geometry is None or self.geometry in GEOMETRY_OPTIONS, "geometry",
                " | ".join(GEOMETRY_OPTIONS) + " or unset", self.geometry)
        if self.geometry is None and self.R_m0 is not None and self.D_b is not None:
            raise CavityInputError("R_m0 and D_b are both set and geometry is unset: accepted geometry = "
                                   "symmetric (L = R_m0) | buried (L = D_b), or only one of R_m0, D_b")
        if self.geometry == "symmetric" and self.R_m0 is None:
            raise CavityInputError("R_m0 is unset with geometry = symmetric: accepted R_m0 > R0 [m]")
        if self.geometry == "buried" and self.D_b is None:
            raise CavityInputError("D_b is unset with geometry = buried: accepted D_b > R0 [m]")
        if self.t_inj is not None:
            require(math.isfinite(self.t_inj) and self.t_inj >= MIN_T_STAR * self.E_T / self.Q_E, "t_inj",
                    f">= {MIN_T_STAR:g} t_c [s] or unset", self.t_inj)
        choice("thermo", self.thermo, THERMO_OPTIONS)
        choice("leak", self.leak, LEAK_OPTIONS)
        choice("re_density", self.re_density, RE_DENSITY_OPTIONS)
        choice("leak_dir", self.leak_dir, LEAK_DIR_OPTIONS)
        choice("method", self.method, METHOD_OPTIONS)
        require(8 <= self.n_dir <= MAX_N_DIR, "n_dir", f"integer 8 <= n_dir <= {MAX_N_DIR} (dense Jacobian in memory)",
                self.n_dir)
        require(2 <= self.n_out <= MAX_N_OUT, "n_out", f"integer 2 <= n_out <= {MAX_N_OUT:g} (output arrays in memory)",
                self.n_out)
        require(RTOL_RANGE[0] <= self.rtol <= RTOL_RANGE[1], "rtol", f"{RTOL_RANGE[0]:g} <= rtol <= {RTOL_RANGE[1]:g}",
                self.rtol)
        require(ATOL_RANGE[0] <= self.atol <= ATOL_RANGE[1], "atol", f"{ATOL_RANGE[0]:g} <= atol <= {ATOL_RANGE[1]:g}",
                self.atol)
        require(self.t_end_star <= MAX_T_END_STAR, "t_end_star", f"0 < t_end_star <= {MAX_T_END_STAR:g} [t_c]",
                self.t_end_star)
        self._check_derived()

    def _check_derived(self) -> None:
        """Every derived quantity finite and > 0 (so nothing overflows downstream)."""
        with np.errstate(all="ignore"):
            try:
                derived = self.derived()
                derived["t_end_s"] = self.t_end_star * self.t_c
                derived["K_KC/mu_g"] = self.K_KC / self.mu_g
            except (OverflowError, ZeroDivisionError, ValueError):
                derived = None
        if derived is None:
            raise CavityInputError("derived quantities overflow: inputs out of range (t_c = E_T/Q_E, K_KC, Pi1-Pi4 "
                                   "must be finite)")
        for name, v in derived.items():
            if not (math.isfinite(v) and v > 0):
                raise CavityInputError(f"derived {name} = {v!r} is not finite and > 0: inputs out of range "
                                       f"(Q_E, d_p, E_T, lengths and medium constants must give finite {name})")

    # ----------------------------------------------------------------- derived quantities
    @property
    def L(self) -> float:
        """Characteristic length [m]: R_m0 for symmetric cases, D_b for buried ones (``geometry``)."""
        if self.geometry == "symmetric":
            return self.R_m0
        if self.geometry == "buried":
            return self.D_b
        return self.D_b if self.D_b is not None else self.R_m0

    @property
    def t_c(self) -> float:
        """Characteristic time E_T/Q_E [s]."""
        return self.E_T / self.Q_E

    @property
    def t_injection(self) -> float:
        """Injection duration [s] (``t_inj`` or t_c)."""
        return self.t_c if self.t_inj is None else self.t_inj

    @property
    def K_KC(self) -> float:
        """Kozeny-Carman permeability alpha_g^3 d_p^2 / (150 (1-alpha_g)^2) [m^2]."""
        return kozeny_carman(self.d_p, self.alpha_g)

    @property
    def RgT0(self) -> float:
        """R_g T0 = P0/rho_g0 [J/kg] (ideal gas at ambient state)."""
        return self.P0 / self.rho_g0

    @property
    def h_I(self) -> float:
        """Specific enthalpy of the injected gas gamma/(gamma-1) R_g T0 [J/kg]."""
        return self.gamma / (self.gamma - 1.0) * self.RgT0

    @property
    def A_s(self) -> float:
        """Ring area pi (R_m0^2 - R0^2) [m^2] (symmetric model)."""
        return math.pi * (self.R_m0**2 - self.R0**2)

    @property
    def pis(self) -> dict[str, float]:
        """Dimensionless numbers Pi1-Pi4 of eq. 3.21 with L = :attr:`L`."""
        return dimensionless_numbers(self, self.L)

    @property
    def C_R(self) -> float:
        """Scaling constant of R* = C_R t*^(1/2): sqrt((gamma-1) Pi2/(gamma pi)) [-]."""
        return math.sqrt((self.gamma - 1.0) * self.pis["Pi2"] / (self.gamma * math.pi))

    @property
    def C_P(self) -> float:
        """Scaling constant of |P*-1| ~ C_P t*^-2: 1/(8 Pi1) [-]."""
        return 1.0 / (8.0 * self.pis["Pi1"])

    @property
    def t_cr_star(self) -> float:
        """Estimated critical time [-] (section 4.1): C_P t*^-2 = 0.01, i.e. sqrt(12.5/Pi1)."""
        return math.sqrt(self.C_P / CRITICAL_OVERPRESSURE)

    def replace(self, **changes: Any) -> "Params":
        """A copy with fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise CavityInputError(f"unknown parameter {sorted(unknown)[0]!r}: accepted {', '.join(field_names())}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Fields as a plain dict (for summary.json)."""
        return dataclasses.asdict(self)

    def derived(self) -> dict[str, float]:
        """Derived quantities with their units in the key names, for reports."""
        d = {"t_c_s": self.t_c, "t_inj_s": self.t_injection, "K_KC_m2": self.K_KC, "L_m": self.L}
        d.update(self.pis)
        d.update({"C_R": self.C_R, "C_P": self.C_P, "t_cr_star": self.t_cr_star})
        return d


def dimensionless_numbers(p: Params, L: float) -> dict[str, float]:
    """Pi1-Pi4 (eq. 3.21) of parameters ``p`` for the characteristic length ``L`` [m]."""
    return {
        "Pi1": p.P0 * p.E_T**2 / (p.rho_s * p.Q_E**2 * L**2),
        "Pi2": p.E_T / (p.P0 * L**2),
        "Pi3": p.P0 * p.K_KC * p.E_T / (p.mu_g * p.Q_E * L**2),
        "Pi4": p.rho_g0 * L * p.d_p * p.Q_E / ((1.0 - p.alpha_g) * p.mu_g * p.E_T),
    }


def field_names() -> list[str]:
    return [f.name for f in fields(Params)]


def coerce(name: str, text: str) -> Any:
    """Convert the text of ``--set name=text`` to the type of field ``name``."""
    types = {f.name: f.type for f in fields(Params)}
    if name not in types:
        raise CavityInputError(f"unknown parameter {name!r}: accepted {', '.join(field_names())}")
    t = str(types[name])
    text = text.strip()
    if "None" in t and text.lower() in ("none", "null", ""):
        return None
    try:
        if t.startswith("int"):
            return int(text)
        if t.startswith("float"):
            return float(text)
    except ValueError:
        raise CavityInputError(f"{name} = {text!r} is not a number") from None
    return text
