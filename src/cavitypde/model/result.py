"""The result object of the closed-model solvers (shaped like scipy's ``OdeResult``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cavitypde.params import Params


@dataclass
class CavityResult:
    """Trajectory of a cavity run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Output times [s].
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
        Human-readable status (where and when a failure happened).
    nfev : int
        Number of right-hand-side evaluations.
    t_events : dict
        Event name -> times [s] (``P_below_P0``: first downward crossing of P0).
    t_cr_measured : float
        Measured critical time [s]: after it |P/P0 - 1| stays below 0.01 (NaN if never).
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
    t_events: dict = field(default_factory=dict)
    t_cr_measured: float = float("nan")
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status >= 0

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

    def columns(self) -> dict[str, np.ndarray]:
        """The timeseries.csv columns (SI first, then dimensionless).

        For the per-direction model (``model == 'asymmetric'``) the radius column ``R_m`` is named
        ``R_eff_m`` (R holds sqrt(A_c/pi)) and ``R_eff_star = R_eff/D_b`` is appended.
        """
        cols = {
            "t_s": self.t,
            "R_m": self.R,
            "Rdot_m_s": self.Rdot,
            "P_Pa": self.P,
            "u_l_m_s": self.u_l,
            "t_star": self.t_star,
            "R_star": self.R_star,
            "P_star": self.P_star,
            "u_star": self.u_star,
            "R_outer_m": self.R_m,
        }
        if self.model == "asymmetric":
            cols = {("R_eff_m" if k == "R_m" else k): v for k, v in cols.items()}
            cols["R_eff_star"] = self.R_star
        return cols
