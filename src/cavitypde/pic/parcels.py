r"""Lagrangian parcels of CMP-PIC as a structure of arrays (paper eq. 2.4, section 6.2).

A parcel j stands for many grains of the physical diameter ``d_p``, which enters the drag law only.
It carries (SI units)

=========  ============  ==============================================================
array      shape         meaning
=========  ============  ==============================================================
``x``      (N, 2)        position [m]
``v``      (N, 2)        velocity [m/s]
``w``      (N,)          angular velocity [rad/s], counter-clockwise
``V``      (N,)          solid volume [m^3] (grain material, in the Hele-Shaw cell of width d)
``r``      (N,)          collision radius [m], eq. 6.1
=========  ============  ==============================================================

and the derived mass ``M = rho_p V`` [kg] and moment of inertia ``I = M r^2/2`` [kg m^2] (a disk
of the collision radius).

Hele-Shaw depth convention
--------------------------
The gas phase is solved per unit depth.  The parcels live in a cell of width ``d`` (``depth``):
a parcel's volume V and mass M are for the whole width, its collision radius is, eq. 6.1,

    R_c = sqrt(alpha_cp/alpha_d) sqrt(V/(pi d)),

(alpha_cp = 0.9069 the close packing of monodisperse disks, alpha_d = 0.60 the target packing), and
its solid volume fraction in a grid cell of area A is sum(V)/(A d).  The drag, pressure-gradient and
contact forces are all proportional to V (the contact stiffness is set from the parcel mass), so the
accelerations, the solid fraction and the gas sources per unit volume do not depend on d: d only
converts between a parcel's volume and its area V/d.  ``tests/pic/test_coupling.py`` checks that a
coupled run gives the same trajectories and gas fields for d = 1 m and d = 1 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cavitypde.checks import is_real, positive, python_numbers, require
from cavitypde.constants import PAPER
from cavitypde.errors import CavityInputError

#: close packing of monodisperse 2-D disks, sqrt(3) pi/6 (paper section 6.2)
ALPHA_CP = math.pi * math.sqrt(3.0) / 6.0
#: target solid fraction of the settled bed (paper section 6.2; 0.60 gives the closed model's 1500
#: kg/m^3 with grains of 2500 kg/m^3)
ALPHA_D = 0.60


def collision_radius(V, depth, alpha_cp=ALPHA_CP, alpha_d=ALPHA_D):
    """Collision radius [m] of parcels of volume ``V`` [m^3] in a cell of width ``depth`` [m], eq. 6.1."""
    return math.sqrt(alpha_cp / alpha_d) * np.sqrt(np.asarray(V, float) / (math.pi * depth))


def parcel_volume(r, depth, alpha_cp=ALPHA_CP, alpha_d=ALPHA_D):
    """Inverse of :func:`collision_radius`: volume [m^3] of parcels of collision radius ``r`` [m]."""
    return math.pi * depth * np.asarray(r, float) ** 2 * alpha_d / alpha_cp


@dataclass(frozen=True, kw_only=True)
class ParcelParams:
    """Material and coupling parameters of the particle phase (SI), frozen and validated.

    Attributes
    ----------
    rho_p : float
        Grain material density [kg/m^3] (default 2500, the paper's grains).
    d_p : float
        Physical grain diameter [m]; enters the drag law only.
    mu_g : float
        Gas viscosity for the drag [Pa s].
    depth : float
        Width d of the Hele-Shaw cell [m] (see the module docstring).
    gravity : (float, float)
        Body acceleration [m/s^2] (the paper neglects it in the cavity runs; used for settling).
    alpha_g_min : float
        Floor of the gas volume fraction deposited on the grid: alpha_g = max(1 - alpha_s,
        alpha_g_min).  Default 0.2: the settled bed has alpha_g = 0.40 and any 3-D random packing
        of spheres stays above 0.36 (random close packing 0.64); a deposited solid fraction beyond
        0.8 is kernel noise of overlapping parcels, and the floor keeps the Ergun drag
        (1 - alpha)^2/alpha^3 finite.  Every clipped cell is counted (``n_alpha_clip``).
    two_way : bool
        False: the gas feels no drag from the parcels and acts as an infinite reservoir (one-way
        coupling, for checks against single-particle ODEs).
    pressure_force : bool
        Apply -V grad P to the parcels (eq. 2.4).
    """

    rho_p: float = PAPER.rho_grain
    d_p: float = 1.0e-3
    mu_g: float = PAPER.mu_g
    depth: float = 1.0
    gravity: tuple = (0.0, 0.0)
    alpha_g_min: float = 0.2
    two_way: bool = True
    pressure_force: bool = True

    def __post_init__(self):
        python_numbers(self)  # NumPy scalars as Python numbers (float64 arithmetic, JSON of the set-up)
        for name in ("rho_p", "d_p", "mu_g", "depth"):
            v = getattr(self, name)
            positive(name, v, "a finite number > 0")
        g = tuple(float(c) for c in self.gravity)
        require(len(g) == 2 and all(math.isfinite(c) and abs(c) < 1e6 for c in g), "gravity",
                "two finite components |g| < 1e6 [m/s^2]", self.gravity)
        object.__setattr__(self, "gravity", g)
        a = self.alpha_g_min
        require(is_real(a) and 0.0 < a < 1.0, "alpha_g_min", "0 < alpha_g_min < 1", a)


@dataclass
class Parcels:
    """Structure of arrays of N parcels (see the module docstring); ``rho_p`` [kg/m^3]."""

    x: np.ndarray
    v: np.ndarray
    w: np.ndarray
    V: np.ndarray
    r: np.ndarray
    rho_p: float = PAPER.rho_grain
    removed_mass: float = 0.0
    n_removed: int = 0
    M: np.ndarray = field(init=False, repr=False)
    I: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        n = len(self.x)
        self.x = np.array(self.x, dtype=float).reshape(n, 2)
        self.v = np.array(self.v, dtype=float).reshape(n, 2)
        self.w = np.array(self.w, dtype=float).reshape(n)
        self.V = np.array(self.V, dtype=float).reshape(n)
        self.r = np.array(self.r, dtype=float).reshape(n)
        if n and not (np.all(self.V > 0) and np.all(self.r > 0)):
            raise CavityInputError("parcel V and r are out of range: accepted > 0")
        if not all(np.all(np.isfinite(a)) for a in (self.x, self.v, self.w)):
            raise CavityInputError("parcel x, v, w are out of range: accepted finite values")
        self._derive()

    def _derive(self):
        self.M = self.rho_p * self.V
        self.I = 0.5 * self.M * self.r**2

    @classmethod
    def from_radii(cls, x, r, depth, rho_p=PAPER.rho_grain, v=None, alpha_cp=ALPHA_CP,
                   alpha_d=ALPHA_D):
        """Parcels at ``x`` (N, 2) with collision radii ``r`` (N,), volumes from eq. 6.1."""
        x = np.asarray(x, float).reshape(-1, 2)
        r = np.broadcast_to(np.asarray(r, float), (len(x),)).copy()
        V = parcel_volume(r, depth, alpha_cp, alpha_d)
        v = np.zeros_like(x) if v is None else np.asarray(v, float).reshape(-1, 2)
        return cls(x=x, v=v, w=np.zeros(len(x)), V=V, r=r, rho_p=rho_p)

    @property
    def n(self) -> int:
        """Number of parcels."""
        return len(self.x)

    def momentum(self):
        """Total momentum sum(M v) [kg m/s] (for the whole cell width), shape (2,)."""
        return (self.M[:, None] * self.v).sum(axis=0)

    def kinetic_energy(self):
        """Translational plus rotational kinetic energy [J]."""
        return float(0.5 * np.sum(self.M * np.einsum("ij,ij->i", self.v, self.v))
                     + 0.5 * np.sum(self.I * self.w**2))

    def keep(self, mask):
        """Keep the parcels where ``mask`` is True; the others' mass and count are recorded."""
        mask = np.asarray(mask, bool)
        gone = ~mask
        if np.any(gone):
            self.removed_mass += float(np.sum(self.M[gone]))
            self.n_removed += int(np.count_nonzero(gone))
            for name in ("x", "v", "w", "V", "r"):
                setattr(self, name, getattr(self, name)[mask])
            self._derive()

    def copy(self):
        c = Parcels(x=self.x.copy(), v=self.v.copy(), w=self.w.copy(), V=self.V.copy(),
                    r=self.r.copy(), rho_p=self.rho_p)
        c.removed_mass, c.n_removed = self.removed_mass, self.n_removed
        return c
