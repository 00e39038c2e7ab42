r"""Late-stage scaling laws of the symmetric model (paper section 4.1).

With P* -> 1 and u* -> 0 the pressure equation gives R* R*' = const, hence::

    R* = C_R t*^(1/2),        C_R = sqrt((gamma - 1) Pi2 / (gamma pi))   (= sqrt(2 Pi2/(7 pi)), gamma 1.4)

and for a thin ring (alpha ~ 1/(2 R*^2)) the radius equation reduces to eq. 4.2::

    Pi1 (P* - 1) ~ -(1/8) t*^-2 + (3/(32 C_R^2)) t*^-3,

whose leading term gives |P* - 1| ~ C_P t*^-2 with C_P = 1/(8 Pi1), and the critical-time estimate
t_cr* = sqrt(12.5/Pi1) where C_P t*^-2 = 0.01.
"""

from __future__ import annotations

import numpy as np


def radius_law(t_star, C_R):
    """R* = C_R t*^(1/2) [-]."""
    return C_R * np.sqrt(t_star)


def overpressure_42(t_star, Pi1, C_R):
    """P* - 1 from both terms of eq. 4.2 [-]."""
    t = np.asarray(t_star, dtype=float)
    return (-(1.0 / 8.0) * t**-2 + 3.0 / (32.0 * C_R**2) * t**-3) / Pi1


def overpressure_law(t_star, C_P):
    """|P* - 1| = C_P t*^-2 [-] (leading term of eq. 4.2)."""
    return C_P * np.asarray(t_star, dtype=float) ** -2


def log_slope(t, y):
    """Least-squares slope of log y against log t."""
    return float(np.polyfit(np.log(t), np.log(y), 1)[0])
