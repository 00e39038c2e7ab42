"""The result object of the closed-model solvers (the :mod:`cavitypde.result` convention)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cavitypde.params import Params
from cavitypde.result import SolverResult

#: Keys of :attr:`CavityResult.extrema`.
EXTREMA_KEYS = ("P_max_Pa", "t_P_max_s", "P_min_Pa", "t_P_min_s", "R_max_m", "t_R_max_s")


@dataclass
class CavityResult(SolverResult):
    """Trajectory of a cavity run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Output times [s]: always 0, t_inj (if inside the run) and the time the run really ended.
    R : ndarray, shape (n,)
        Cavity radius [m] (the effective radius sqrt(A_c/pi) for the per-direction model).
    Rdot : ndarray, shape (n,)
        dR/dt [m/s].
    P : ndarray, shape (n,)
        Cavity pressure [Pa].
    u_l : ndarray, shape (n,)
        Gas leak-off velocity at the cavity boundary [m/s] (circumference-averaged for the
        per-direction model).
    R_m : ndarray, shape (n,)
        Outer radius of the granular ring [m] (for the per-direction model the effective
        sqrt((A_c + A_s)/pi), A_s the conserved ring area).
    params : Params
        The parameters that produced it.
    model : str
        ``symmetric``, ``equivalent``, ``asymmetric`` or ``transient``.
    status : int
        0 success, -1 integration failure, 1 stopped by a terminal event.
    message : str
        One line: what happened (where and when a failure happened).
    nfev, njev, n_steps : int
        Right-hand-side and Jacobian evaluations, accepted steps.
    t_events : dict
        Event name -> times [s] (``P_below_P0``: downward crossings of P0; ``collapse``).
    t_cr_measured : float
        Measured critical time [s]: after it |P/P0 - 1| stays below
        :data:`cavitypde.params.CRITICAL_OVERPRESSURE` (0 if never above, NaN if still above at the end).
    extrema : dict
        ``P_max_Pa, t_P_max_s, P_min_Pa, t_P_min_s, R_max_m, t_R_max_s`` [Pa, s, m]: the true extrema
        over every accepted integrator step and the dense output between (not the output samples).
        A solver that does not supply them gets those of its output samples.
    extra : dict
        Model-specific series (e.g. the per-direction radii).
    """

    t: np.ndarray
    R: np.ndarray
    Rdot: np.ndarray
    P: np.ndarray
    u_l: np.ndarray
    R_m: np.ndarray
    params: Params
    model: str = "symmetric"
    status: int = 0
    message: str = ""
    nfev: int = 0
    njev: int = 0
    n_steps: int = 0
    t_events: dict = field(default_factory=dict)
    t_cr_measured: float = float("nan")
    extrema: dict = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.extrema and len(self.t):
            iP, jP, iR = int(np.argmax(self.P)), int(np.argmin(self.P)), int(np.argmax(self.R))
            self.extrema = {"P_max_Pa": float(self.P[iP]), "t_P_max_s": float(self.t[iP]),
                            "P_min_Pa": float(self.P[jP]), "t_P_min_s": float(self.t[jP]),
                            "R_max_m": float(self.R[iR]), "t_R_max_s": float(self.t[iR])}

    @property
    def t_star(self) -> np.ndarray:
        """t/t_c [-]."""
        return self.t / self.params.t_c

    @property
    def R_star(self) -> np.ndarray:
        """R/L [-] (L = R_m0, or D_b for buried cases)."""
        return self.R / self.params.L

    @property
    def P_star(self) -> np.ndarray:
        """P/P0 [-]."""
        return self.P / self.params.P0

    @property
    def u_star(self) -> np.ndarray:
        """u_l t_c / L [-]."""
        return self.u_l * self.params.t_c / self.params.L

    @property
    def t_cr_star_measured(self) -> float:
        """Measured critical time in units of t_c [-]."""
        return self.t_cr_measured / self.params.t_c

    @property
    def peak_P_star(self) -> float:
        """Largest P/P0 of the run [-] (from :attr:`extrema`; NaN for an empty result)."""
        return self.extrema.get("P_max_Pa", float("nan")) / self.params.P0

    def final(self) -> dict[str, float]:
        """The state at the end of the run: ``t_s, t_star, R_m, R_star, P_Pa, P_star`` (NaN if empty)."""
        if not len(self.t):
            nan = float("nan")
            return {"t_s": nan, "t_star": nan, "R_m": nan, "R_star": nan, "P_Pa": nan, "P_star": nan}
        return {"t_s": float(self.t[-1]), "t_star": float(self.t_star[-1]), "R_m": float(self.R[-1]),
                "R_star": float(self.R_star[-1]), "P_Pa": float(self.P[-1]), "P_star": float(self.P_star[-1])}

    def columns(self) -> dict[str, np.ndarray]:
        """The timeseries.csv columns (SI first, then dimensionless); units in the names.

        ``t_s`` [s], ``R_cavity_m`` [m], ``Rdot_cavity_m_s`` [m/s], ``P_cavity_Pa`` [Pa], ``u_leak_m_s``
        [m/s], ``R_outer_m`` [m] (outer radius of the ring), ``t_star = t/t_c``, ``R_star = R/L``,
        ``P_star = P/P0``, ``u_star = u_l t_c/L``.  For the per-direction model (``model ==
        'asymmetric'``) the radius columns are the effective ones: ``R_eff_m`` instead of
        ``R_cavity_m`` and ``R_eff_star = R_eff/D_b`` instead of ``R_star``.
        """
        cols = {
            "t_s": self.t,
            "R_cavity_m": self.R,
            "Rdot_cavity_m_s": self.Rdot,
            "P_cavity_Pa": self.P,
            "u_leak_m_s": self.u_l,
            "R_outer_m": self.R_m,
            "t_star": self.t_star,
            "R_star": self.R_star,
            "P_star": self.P_star,
            "u_star": self.u_star,
        }
        if self.model == "asymmetric":
            rename = {"R_cavity_m": "R_eff_m", "R_star": "R_eff_star"}
            cols = {rename.get(k, k): v for k, v in cols.items()}
        return cols

    # ------------------------------------------------------------------ invariants
    def _directions(self):
        """(weight [rad], R, R', R_m) per direction: the per-direction radii, or the symmetric cavity
        as one direction of weight 2 pi (arrays (n_t, N))."""
        x = self.extra
        if "R_dir" in x:
            return 2.0 * math.pi / x["theta"].size, x["R_dir"], x["Rdot_dir"], x["R_m_dir"]
        return 2.0 * math.pi, self.R[:, None], self.Rdot[:, None], self.R_m[:, None]

    def energy_budget(self) -> dict[str, np.ndarray]:
        """Energy terms [J/m] along the trajectory (an exact invariant for ``leak='none'``, adiabatic).

        ``kinetic = (1/2) rho_s oint R^2 R'^2 ln(R_m/R) dtheta`` (pi rho_s R^2 R'^2 ln(R_m/R) for the
        symmetric cavity), ``internal = P A/(gamma-1)`` with the cavity area ``A = pi R^2`` (``R`` the
        effective radius: A = A_c), ``work = P0 (A - pi R0^2)``, ``injected = Q_E min(t, t_inj)``;
        ``total - injected`` is constant (d kinetic/dt = (P - P0) dA/dt follows from 3.4 and 3.7).
        """
        p = self.params
        w, R, V, R_m = self._directions()
        kin = 0.5 * p.rho_s * w * np.sum(R**2 * V**2 * np.log(R_m / R), axis=1)
        A = math.pi * self.R**2
        internal = self.P * A / (p.gamma - 1.0)
        work = p.P0 * (A - math.pi * p.R0**2)
        injected = p.Q_E * np.minimum(self.t, p.t_injection)
        return {"kinetic": kin, "internal": internal, "work": work, "injected": injected,
                "total": kin + internal + work}

    def gas_mass(self) -> np.ndarray:
        """Gas mass in the cavity P A/(R_g T0) [kg/m], A = pi R^2 (isothermal: m0 + Q_E t/h_I, leak 'none')."""
        return self.P * math.pi * self.R**2 / self.params.RgT0
