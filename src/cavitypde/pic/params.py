"""Frozen, validated parameters of the CMP-PIC gas phase (SI units).

One :class:`GasParams` describes the grid, the numerics, the boundaries and the gas injection of one
run of :func:`cavitypde.pic.gas.solve`.  The defaults are the paper's set-up (section 2.2): a
1.6 m x 1.6 m domain on a 400 x 400 grid, air with gamma = 1.4 at P0 = 1e5 Pa and rho_g0 = 1.18
kg/m^3 (SPEC.md), all four sides open to the ambient.

Injection (section 2.2): the energy rate ``Q_E`` [J m^-1 s^-1] enters the one cell that contains
``(x_I, y_I)`` as gas at ``T_I`` (default the ambient temperature ``T0 = P0/(rho_g0 R_g)``) with
specific enthalpy ``h_I = gamma/(gamma-1) R_g T_I``; the mass rate per unit depth is ``Q_E/h_I``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cavitypde.checks import is_int, is_real, python_numbers, require
from cavitypde.constants import PAPER, R_G
from cavitypde.errors import CavityInputError

#: Boundary conditions accepted on each side (``periodic`` must be set on both sides of an axis).
BOUNDARIES = ("open", "wall", "symmetry", "periodic")
LIMITERS = ("minmod", "vanleer", "mc")
#: Treatment of the face states where alpha_g changes (see :mod:`cavitypde.pic.gas`).
POROSITY_JUMPS = ("steady", "plain")
#: Velocity in the beta drag of the gas stepper: the cell's, or the mean of its face mass fluxes.
DRAG_SCHEMES = ("balanced", "cell")
SIDES = ("xlo", "xhi", "ylo", "yhi")


def _four(value, name):
    """A scalar or a 4-sequence (xlo, xhi, ylo, yhi) -> tuple of 4 floats."""
    if is_real(value) or isinstance(value, float):  # a NaN or inf float is refused by the caller
        return (float(value),) * 4
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise CavityInputError(f"{name} = {value!r} is not a number or 4 numbers (xlo, xhi, ylo, yhi)")
    require(len(out) == 4, name, "one number or 4 numbers (xlo, xhi, ylo, yhi)", value)
    return out


def ambient_temperature(p: float, rho: float, R_g: float) -> float:
    """Ideal-gas temperature ``T = p/(rho R_g)`` [K] (1e5 Pa, 1.18 kg/m^3, 287 -> 295.27 K)."""
    return p / (rho * R_g)


def injection_enthalpy(gamma: float, R_g: float, T: float) -> float:
    """Specific enthalpy of the injected gas ``h_I = gamma/(gamma-1) R_g T`` [J/kg]."""
    return gamma / (gamma - 1.0) * R_g * T


@dataclass(frozen=True, kw_only=True)
class GasParams:
    """Grid, numerics, boundaries and injection of the gas solver.

    Attributes
    ----------
    nx, ny : int
        Cell counts along x and y (>= 1; an axis with one cell is inactive: no flux along it).
    lx, ly : float
        Domain size [m].
    x0, y0 : float
        Lower-left corner [m].
    gamma : float
        Adiabatic index [-], > 1.
    R_g : float
        Specific gas constant [J kg^-1 K^-1].
    cfl : float
        Courant number in (0, 1]: ``dt = cfl / max((|u|+c)/dx a_x + (|v|+c)/dy a_y)`` [-], with
        a_x = max(alpha_f of the two x faces)/alpha_g of the cell (same in y; 1 for uniform
        alpha_g), see :meth:`cavitypde.pic.gas.GasStepper.max_dt`.
    limiter : str
        Slope limiter of the MUSCL reconstruction of (rho, u, v, P): ``minmod``, ``vanleer``, ``mc``.
    rk_order : int
        SSP Runge-Kutta order, 2 (Heun) or 3 (Shu-Osher).
    bc : tuple of 4 str
        Boundary per side (xlo, xhi, ylo, yhi), each one of ``open``, ``wall``, ``symmetry``,
        ``periodic``.  A single string applies to all four sides.
    p_far : float or 4 floats
        Far-field pressure of ``open`` sides [Pa].
    rho_far : float or 4 floats
        Far-field density of ``open`` sides [kg m^-3].
    rho_floor, p_floor : float
        Positivity floors [kg m^-3], [Pa]; every cell reset to a floor is counted in the result.
    Q_E : float
        Injected energy rate per unit depth [J m^-1 s^-1] (0: no injection).
    x_I, y_I : float or None
        Injection point [m]; default the domain centre.
    t_inj : float
        Injection stops at this time [s] (default: never).
    T_I : float or None
        Temperature of the injected gas [K]; default ``p_far/(rho_far R_g)`` of side xlo.
    max_steps : int
        Step budget; exceeding it ends the run with status -1.
    r_inj : float
        Radius [m] of the injection kernel: the source is spread over the cells by the cell integrals
        of a cosine bell (1 + cos(pi d/r_inj))/2, d the distance to (x_I, y_I), normalised so the
        rates are exactly Q_E/h_I and Q_E whatever the grid (default 4 mm, the paper's cell size);
        0 puts it all into the one cell containing (x_I, y_I) (the paper's section 2.2).  Accepted
        0 <= r_inj <= the domain diagonal (a bell cut by the domain is normalised over its cells).
    porosity_jump : str
        Face states where alpha_g changes: ``steady`` carries each reconstructed state from
        its cell's alpha to the face alpha along the steady isentropic jump (mass flux, entropy and
        total enthalpy kept), with the matching momentum correction, so steady flow through an alpha
        jump costs only its Bernoulli pressure change; ``plain`` uses the reconstructed states as
        they are (default of the gas-only solver: the nozzling term is then exactly P_step grad(alpha)).
        The coupled stepper (:class:`cavitypde.pic.coupling.CoupledStepper`) uses ``steady`` by default
        and gives the momentum source of the jump back to the parcels, so that the exchange stays
        exact (docs/pic_gas.md, "Edges of a parcel bed").
    drag_scheme : str
        Treatment of the drag in the gas stepper: ``balanced`` reconstructs the pressure of the
        cells with drag around the slope that balances their drag, -beta (u - u_p)/alpha for the
        point-implicit ``beta`` drag plus f_d/alpha for an explicit f_d (the parcel coupling's), and,
        for ``beta`` only, adds the explicit correction
        -beta (u_f - u), u_f the mean of the cell's face mass fluxes over alpha rho, so a steady
        flow has the drag of its through-flow and its pressure profile to second order even in the
        cells next to an alpha_g edge; ``cell`` (default, the first version) uses the cell velocity
        and the plain reconstruction.
    """

    nx: int = 400
    ny: int = 400
    lx: float = 1.6
    ly: float = 1.6
    x0: float = 0.0
    y0: float = 0.0
    gamma: float = PAPER.gamma
    R_g: float = R_G
    cfl: float = 0.5
    limiter: str = "minmod"
    rk_order: int = 2
    bc: tuple = ("open", "open", "open", "open")
    p_far: tuple = PAPER.P0
    rho_far: tuple = PAPER.rho_g0
    rho_floor: float = 1.0e-10
    p_floor: float = 1.0e-8
    Q_E: float = 0.0
    x_I: float | None = None
    y_I: float | None = None
    t_inj: float = math.inf
    T_I: float | None = None
    max_steps: int = 10_000_000
    r_inj: float = 4.0e-3
    porosity_jump: str = "plain"
    drag_scheme: str = "cell"

    def __post_init__(self):
        python_numbers(self)  # NumPy scalars as Python numbers (to_dict is JSON; float64 arithmetic below)
        for name in ("nx", "ny"):
            v = getattr(self, name)
            require(is_int(v) and v >= 1, name, "an integer cell count >= 1", v)
        for name in ("lx", "ly", "R_g", "rho_floor", "p_floor", "t_inj"):
            v = getattr(self, name)
            # t_inj = inf (the default): the injection never stops
            require((is_real(v) or (name == "t_inj" and v == math.inf)) and v > 0, name, "a number > 0", v)
        require(is_real(self.gamma) and self.gamma > 1.0, "gamma", "a number > 1", self.gamma)
        require(is_real(self.cfl) and 0.0 < self.cfl <= 1.0, "cfl", "0 < cfl <= 1", self.cfl)
        require(self.limiter in LIMITERS, "limiter", "one of " + ", ".join(LIMITERS), self.limiter)
        require(self.rk_order in (2, 3), "rk_order", "2 or 3", self.rk_order)
        require(self.porosity_jump in POROSITY_JUMPS, "porosity_jump",
                "one of " + ", ".join(POROSITY_JUMPS), self.porosity_jump)
        require(self.drag_scheme in DRAG_SCHEMES, "drag_scheme",
                "one of " + ", ".join(DRAG_SCHEMES), self.drag_scheme)
        bc = (self.bc,) * 4 if isinstance(self.bc, str) else tuple(self.bc)
        require(len(bc) == 4, "bc", "4 names (xlo, xhi, ylo, yhi)", self.bc)
        for side, b in zip(SIDES, bc):
            require(b in BOUNDARIES, f"bc.{side}", "one of " + ", ".join(BOUNDARIES), b)
        for a, (lo, hi) in (("x", bc[0:2]), ("y", bc[2:4])):
            require((lo == "periodic") == (hi == "periodic"), f"bc along {a}",
                    "periodic on both sides or on neither", (lo, hi))
        object.__setattr__(self, "bc", bc)
        p_far, rho_far = _four(self.p_far, "p_far"), _four(self.rho_far, "rho_far")
        for name, vals in (("p_far", p_far), ("rho_far", rho_far)):
            require(all(v > 0 and math.isfinite(v) for v in vals), name, "numbers > 0", vals)
        object.__setattr__(self, "p_far", p_far)
        object.__setattr__(self, "rho_far", rho_far)
        require(is_real(self.Q_E) and self.Q_E >= 0, "Q_E", "a number >= 0 [J/m/s]", self.Q_E)
        require(is_int(self.max_steps) and self.max_steps >= 1, "max_steps", "an integer >= 1", self.max_steps)
        if self.x_I is None:
            object.__setattr__(self, "x_I", self.x0 + 0.5 * self.lx)
        if self.y_I is None:
            object.__setattr__(self, "y_I", self.y0 + 0.5 * self.ly)
        require(self.x0 <= self.x_I <= self.x0 + self.lx, "x_I", "inside the domain [m]", self.x_I)
        require(self.y0 <= self.y_I <= self.y0 + self.ly, "y_I", "inside the domain [m]", self.y_I)
        if self.T_I is None:
            object.__setattr__(self, "T_I", ambient_temperature(p_far[0], rho_far[0], self.R_g))
        require(self.T_I > 0, "T_I", "a temperature > 0 [K]", self.T_I)
        require(is_real(self.r_inj) and 0.0 <= self.r_inj <= math.hypot(self.lx, self.ly),
                "r_inj", "0 (one cell) or a radius <= the domain diagonal [m]", self.r_inj)

    @property
    def dx(self) -> float:
        """Cell size along x [m]."""
        return self.lx / self.nx

    @property
    def dy(self) -> float:
        """Cell size along y [m]."""
        return self.ly / self.ny

    @property
    def h_I(self) -> float:
        """Specific enthalpy of the injected gas [J/kg]."""
        return injection_enthalpy(self.gamma, self.R_g, self.T_I)

    @property
    def injection_cell(self) -> tuple[int, int]:
        """Indices (i, j) of the cell containing (x_I, y_I)."""
        i = min(int((self.x_I - self.x0) / self.dx), self.nx - 1)
        j = min(int((self.y_I - self.y0) / self.dy), self.ny - 1)
        return i, j

    def x_centres(self):
        """Cell-centre x coordinates [m], shape (nx,)."""
        import numpy as np

        return self.x0 + (np.arange(self.nx) + 0.5) * self.dx

    def y_centres(self):
        """Cell-centre y coordinates [m], shape (ny,)."""
        import numpy as np

        return self.y0 + (np.arange(self.ny) + 0.5) * self.dy

    def to_dict(self) -> dict:
        """The resolved parameters as plain data (written beside every output)."""
        from dataclasses import asdict

        return asdict(self)
