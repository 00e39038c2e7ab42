"""Physical constants shared by every solver: one frozen :class:`Medium` (SI units).

The closed model's :class:`~cavitypde.params.Params`, the porous solvers' medium, the gas solver's
:class:`~cavitypde.pic.params.GasParams` and the CLI defaults are all built from these values, so a
constant is written once.  Defaults are those of the seed paper (they reproduce its Tables 2 and 3):

=========  ==================  ============================================================
field      default             meaning
=========  ==================  ============================================================
P0         1.0e5 Pa            ambient pressure
rho_g0     1.18 kg m^-3        ambient gas density
mu_g       1.81e-5 Pa s        gas dynamic viscosity
alpha_g    0.4                 gas volume fraction of the packed medium
gamma      1.4                 adiabatic index
rho_grain  2500 kg m^-3        material density of a grain
=========  ==================  ============================================================

Derived: the bulk density ``rho_s = (1 - alpha_g) rho_grain`` (1500 kg m^-3), ``R_g T0 = P0/rho_g0``,
the Kozeny-Carman permeability :func:`kozeny_carman` and the Forchheimer coefficient
:func:`forchheimer_coefficient` of the Ergun law -dP/dr = (mu/K) u + c_F rho |u| u.
"""

from __future__ import annotations

from dataclasses import dataclass

from cavitypde.checks import in_range, positive

#: Specific gas constant of air R_g [J kg^-1 K^-1]; with the ambient state of :data:`PAPER` it gives
#: T0 = P0/(rho_g0 R_g) = 295.27 K (the gas solver's ambient and injection temperature).
R_G = 287.0

#: Ergun's viscous constant (150) and inertial constant (1.75).
ERGUN_A = 150.0
ERGUN_B = 1.75
#: Ergun coefficient ratio beta = 1.75/150 (eq. 3.14).
BETA = ERGUN_B / ERGUN_A


def kozeny_carman(d_p, alpha_g):
    """Kozeny-Carman permeability alpha_g^3 d_p^2 / (150 (1-alpha_g)^2) [m^2].

    Parameters
    ----------
    d_p : float or ndarray
        Grain diameter [m].
    alpha_g : float or ndarray
        Gas volume fraction [-], in (0, 1).
    """
    return alpha_g**3 * d_p**2 / (ERGUN_A * (1.0 - alpha_g) ** 2)


def forchheimer_coefficient(d_p, alpha_g):
    """Inertial (Forchheimer) coefficient c_F = 1.75 (1-alpha_g)/(alpha_g^3 d_p) [m^-1]."""
    return ERGUN_B * (1.0 - alpha_g) / (alpha_g**3 * d_p)


@dataclass(frozen=True, kw_only=True)
class Medium:
    """Gas and packing constants of a granular medium (SI).

    Attributes
    ----------
    P0 : float
        Ambient pressure [Pa].
    rho_g0 : float
        Ambient gas density [kg m^-3].
    mu_g : float
        Gas dynamic viscosity [Pa s].
    alpha_g : float
        Gas volume fraction of the packed medium [-], 0 < alpha_g < 1.
    gamma : float
        Adiabatic index [-], 1 < gamma <= 5/3.
    rho_grain : float
        Material density of one grain [kg m^-3].
    """

    P0: float = 1.0e5
    rho_g0: float = 1.18
    mu_g: float = 1.81e-5
    alpha_g: float = 0.4
    gamma: float = 1.4
    rho_grain: float = 2500.0

    def __post_init__(self) -> None:
        for name in ("P0", "rho_g0", "mu_g", "rho_grain"):
            positive(name, getattr(self, name))
        in_range("alpha_g", self.alpha_g, 0.0, 1.0, lo_open=True, hi_open=True, accepted="0 < alpha_g < 1")
        in_range("gamma", self.gamma, 1.0, 5.0 / 3.0 + 1e-12, lo_open=True, accepted="1 < gamma <= 5/3")

    @property
    def rho_s(self) -> float:
        """Bulk density of the packed medium (1 - alpha_g) rho_grain [kg m^-3]."""
        return (1.0 - self.alpha_g) * self.rho_grain

    @property
    def RgT0(self) -> float:
        """R_g T0 = P0/rho_g0 [J kg^-1] (ideal gas at the ambient state)."""
        return self.P0 / self.rho_g0

    def K(self, d_p):
        """Kozeny-Carman permeability [m^2] for grains of diameter ``d_p`` [m]."""
        return kozeny_carman(d_p, self.alpha_g)

    def c_F(self, d_p):
        """Forchheimer coefficient [m^-1] for grains of diameter ``d_p`` [m]."""
        return forchheimer_coefficient(d_p, self.alpha_g)


#: The paper's medium (SPEC.md constants).
PAPER = Medium()
