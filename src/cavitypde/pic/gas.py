r"""Compressible gas phase of CMP-PIC: phase-weighted Euler equations on a Cartesian grid.

Equations (paper, section 2.1), per unit depth of the Hele-Shaw cell, with alpha = alpha_g the gas
volume fraction, u = u_g, E = e + |u|^2/2, P = (gamma - 1) rho e:

.. math::

    \partial_t(\alpha\rho) + \nabla\cdot(\alpha\rho u) = \rho_I q_I                      (2.1)

    \partial_t(\alpha\rho u) + \nabla\cdot(\alpha\rho u u + \alpha P) = P\nabla\alpha + f_d   (2.2)

    \partial_t(\alpha\rho E) + \nabla\cdot(\alpha(\rho E + P) u)
        = P\nabla\alpha\cdot u_p + q_d + \rho_I q_I h_I                              (2.3)

with h_I = gamma/(gamma-1) R_g T_I; rho_I q_I = w_ij Q_E/(h_I A_cell), with the injection weights
w_ij (sum 1) of :func:`injection_weights`: a cosine bell of fixed radius ``r_inj`` (default 4 mm)
integrated over the cells, or for ``r_inj = 0`` the one injection cell (section 2.2:
Q_E = rho_I h_I q_I A_cell).

Discretisation (details and measured accuracy in ``docs/pic_gas.md``)
---------------------------------------------------------------------
* Finite volumes, conserved U = alpha (rho, rho u, rho v, rho E) per unit total volume.
* MUSCL reconstruction of the primitive variables (rho, u, v, P) with a TVD limiter
  (:mod:`cavitypde.pic.reconstruct`); alpha is *not* reconstructed: each face carries one value
  alpha_f = (alpha_L + alpha_R)/2.
* HLLC flux of the pure gas at each face (:mod:`cavitypde.pic.riemann`), weighted by alpha_f.
* **Well-balanced nozzling.**  The nozzling term uses the same face values,
  (P grad alpha)_i = P_i (alpha_{i+1/2} - alpha_{i-1/2})/dx, and the normal-momentum balance of cell
  i is assembled as  -[alpha_{i+1/2}(F_{i+1/2} - P_i) - alpha_{i-1/2}(F_{i-1/2} - P_i)]/dx.
  At rest at uniform P the HLLC momentum flux equals P exactly, so the momentum residual is zero in
  floating point; the mass and energy fluxes vanish up to one rounding of the star density
  rho_K (S_K - u_K)/(S_K - S*) = rho_K.  Measured on seeded random fields: exactly at rest
  for alpha_g in {0.03, 1} with density 0.1-10 and for alpha_g in [0.3, 1] with density 0.5-3; for
  alpha_g in {0.01, 1} with density 0.1-10 a round-off drift, max|u| ~ 1e-13 m/s after 1000 steps
  (bounded by n_steps eps c in the tests).  This holds with the CFL of :meth:`GasStepper.max_dt`,
  which includes the alpha_f/alpha_i factor; without it such fields are unstable.
* Method of lines with SSP Runge-Kutta (order 2, Heun, or 3, Shu-Osher) and
  dt = CFL / max[((|u|+c)/dx) a_x + ((|v|+c)/dy) a_y], with a_x = max(alpha_{i-1/2}, alpha_{i+1/2})/alpha_i
  (same in y) the amplification of the Courant number by the face/cell ratio of alpha_g
  (:meth:`GasStepper.max_dt`).
* Drag: explicit sources f_d [N/m^3], q_d [W/m^3] (from parcels), and/or a drag coefficient beta
  [kg m^-3 s^-1] with f_d = -beta (u - u_p), q_d = f_d . u_p, applied point-implicitly inside each
  Runge-Kutta stage (stable at any beta dt/(alpha rho); steady states are those of the exact
  equations).
* **Alpha_g edges** (issue 11, opt-in, ``docs/pic_gas.md``): ``porosity_jump = "steady"`` carries
  the reconstructed state of a cell whose alpha differs from the face alpha along the steady
  isentropic jump (:func:`steady_jump`) and adds the matching momentum correction
  D = alpha_f (Pi* - P_i) - alpha_i (Pi - P_i), Pi = rho u_n^2 + P (zero at rest, so the
  well-balanced property is unchanged; the per-step source is ``D_step``);
  ``drag_scheme = "balanced"`` reconstructs the pressure of cells with beta drag around the slope
  that balances the drag and uses the face mass fluxes for the drag velocity (explicit correction
  -beta (u_f - u)).  Together they make steady flow through a sharp alpha_g edge cost its right
  pressure drop (fixed-ring, 0.2 mm grains: -4.4 % of the overpressure at 1.33 mm cells before,
  -0.05 % at 3.3 mm after).
* Positivity: density and pressure below ``rho_floor``/``p_floor`` are reset to the floor after a
  stage; each reset is counted in the result (``n_floor_rho``, ``n_floor_p``), never silent.
* With numba installed the right-hand side, the CFL rate and the floors run as the compiled loops
  of :mod:`cavitypde.pic._compiled_gas` (same formulas, equal to round-off; ``CAVITYPDE_NO_NUMBA=1``
  or ``CAVITYPDE_GAS_NUMPY=1`` select this module's numpy form, the oracle; :attr:`GasStepper.kernel`).

Array conventions: fields are (nx, ny) with index [i, j] = (x, y); stacked states are (4, nx, ny)
with components (rho, u, v, P) for primitive ``W`` and alpha (rho, rho u, rho v, rho E) for
conserved ``U``; vector fields (u_p, f_d) are (2, nx, ny).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from cavitypde.checks import require
from cavitypde.errors import CavityInputError
from cavitypde.pic import _compiled, _compiled_gas
from cavitypde.pic.boundary import REFLECTING, close_faces, face_alpha, fill_ghosts, pad_alpha
from cavitypde.pic.params import GasParams
from cavitypde.pic.reconstruct import muscl_faces
from cavitypde.pic.riemann import hllc_flux
from cavitypde.result import SolverResult


def conserved(W, alpha, gamma):
    """Conserved alpha (rho, rho u, rho v, rho E) from primitive W = (rho, u, v, P), both (4, nx, ny)."""
    rho, u, v, p = W
    U = np.empty_like(W, dtype=float)
    U[0] = alpha * rho
    U[1] = U[0] * u
    U[2] = U[0] * v
    U[3] = alpha * (p / (gamma - 1.0) + 0.5 * rho * (u * u + v * v))
    return U


def primitive(U, alpha, gamma, out=None):
    """Primitive (rho, u, v, P) from conserved U, both (4, nx, ny); ``alpha`` is (nx, ny)."""
    W = np.empty_like(U) if out is None else out
    W[0] = U[0] / alpha
    W[1] = U[1] / U[0]
    W[2] = U[2] / U[0]
    W[3] = (gamma - 1.0) * (U[3] / alpha - 0.5 * W[0] * (W[1] * W[1] + W[2] * W[2]))
    return W


def cosine_bell_weights(x, y, x_I, y_I, dx, dy, radius):
    r"""Cell integrals of the cosine bell k(d) = (1 + cos(pi d/a))/2 for d < a (0 beyond),
    d = |(x, y) - (x_I, y_I)|, a = ``radius`` [m], over the cells of centres ``x`` (nx,), ``y`` (ny,)
    and size dx, dy; returns (nx, ny) [m^2] (Gauss-Legendre, n_q^2 points per cell with
    n_q = max(4, 8 h/a) capped at 64, h = max(dx, dy)).  Bit-for-bit mirror symmetric about
    x_I (y_I) when the grid is (see :func:`injection_weights`).  The exact integral over the plane
    is pi a^2 (1/2 - 2/pi^2).
    """
    nq = int(min(64, max(4, math.ceil(8.0 * max(dx, dy) / radius))))
    xi, wq = np.polynomial.legendre.leggauss(nq)
    ox = np.abs(np.asarray(x, float) - x_I)
    oy = np.abs(np.asarray(y, float) - y_I)
    out = np.zeros((ox.size, oy.size))
    ix = np.flatnonzero(ox < radius + dx)
    iy = np.flatnonzero(oy < radius + dy)
    if ix.size == 0 or iy.size == 0:
        return out
    # |offset + node| with nodes symmetric about 0: the same set for a cell and its mirror
    px = np.abs(ox[ix, None] + 0.5 * dx * xi[None, :])           # (nix, nq)
    py = np.abs(oy[iy, None] + 0.5 * dy * xi[None, :])
    d = np.hypot(px[:, None, :, None], py[None, :, None, :])     # (nix, niy, nq, nq)
    k = np.where(d < radius, 0.5 * (1.0 + np.cos(np.pi * np.minimum(d, radius) / radius)), 0.0)
    out[np.ix_(ix, iy)] = np.einsum("abij,i,j->ab", k, wq, wq) * (0.25 * dx * dy)
    return out


def injection_weights(params):
    """Share of the injection per cell, (nx, ny), summing to 1.

    ``r_inj = 0``: the single cell containing (x_I, y_I) (section 2.2).  ``r_inj > 0``: the cell
    integrals of a cosine bell of radius r_inj [m] centred on (x_I, y_I)
    (:func:`cosine_bell_weights`), cut by the domain and normalised over the cells inside, so the
    source does not sharpen with the grid.  When (x_I, y_I) is the centre of the domain the weights
    are made exactly mirror symmetric (and transpose symmetric on square grids) by averaging with
    their images, so a symmetric problem stays symmetric to round-off.
    """
    p = params
    w = np.zeros((p.nx, p.ny))
    if p.r_inj == 0 or p.Q_E == 0:
        w[p.injection_cell] = 1.0
        return w
    w = cosine_bell_weights(p.x_centres(), p.y_centres(), p.x_I, p.y_I, p.dx, p.dy, p.r_inj)
    if w.sum() <= 0:
        w[p.injection_cell] = 1.0
        return w
    cx = abs(p.x_I - (p.x0 + 0.5 * p.lx)) <= 1e-12 * p.lx
    cy = abs(p.y_I - (p.y0 + 0.5 * p.ly)) <= 1e-12 * p.ly
    if cx:
        w = 0.5 * (w + w[::-1])
    if cy:
        w = 0.5 * (w + w[:, ::-1])
    if cx and cy and p.nx == p.ny and p.dx == p.dy:
        w = 0.5 * (w + w.T)
    return w / w.sum()


def steady_jump(W, ratio, gamma, n=1, iterations=4):
    r"""States ``W`` (4, m) carried along a steady isentropic porosity jump alpha_a -> alpha_b.

    ``ratio`` = alpha_a/alpha_b (m,), ``n`` the index of the normal velocity in W.  The jump keeps
    the mass flux alpha rho u_n, the entropy P/rho^gamma, the total enthalpy
    gamma/(gamma-1) P/rho + |u|^2/2 and the tangential velocity (these are the steady solutions of
    (2.1)-(2.3) through a change of alpha_g with particles at rest).  With theta = rho*/rho,
    h = c^2/(gamma-1), Newton's method from theta = 1 on the subsonic branch of

        f(theta) = h (theta^(gamma-1) - 1) + (u_n^2/2) (ratio^2/theta^2 - 1) = 0.

    At u_n = 0 the map is the identity bit for bit (f(1) = 0).  Returns (W*, ok): ``ok`` is False
    where no subsonic solution exists (the mapped flow would choke) or the iteration did not
    converge; the caller keeps the unmapped state there.
    """
    rho, un, p = W[0], W[n], W[3]
    h = gamma / (gamma - 1.0) * p / rho
    q = 0.5 * un * un
    qr = q * ratio * ratio
    g1 = gamma - 1.0
    th = np.ones_like(rho)

    def residual(th):
        # one power per evaluation: theta^(gamma-2) = theta^(gamma-1)/theta
        tg = th ** g1
        it2 = 1.0 / (th * th)
        f = h * (tg - 1.0) + qr * it2 - q
        fp = (g1 * h * tg - 2.0 * qr * it2) / th
        return f, fp, tg

    for _ in range(iterations):
        f, fp, _tg = residual(th)
        th = th - f / np.where(fp > 0, fp, np.inf)
        th = np.maximum(th, 0.5)
    f, fp, tg = residual(th)
    ok = (fp > 0) & (np.abs(f) <= 1e-12 * (h + q)) & np.isfinite(th)
    Ws = np.array(W, dtype=float, copy=True)
    Ws[0] = rho * th
    Ws[n] = un * ratio / th
    Ws[3] = p * (tg * th)
    return Ws, ok


@dataclass
class GasHistory(SolverResult):
    """Fields shared by the gas-only result (:class:`GasResult`) and the coupled one
    (:class:`cavitypde.pic.coupling.PicResult`); the counters and ``status``/``message`` are keyword-only.

    Attributes
    ----------
    t : ndarray (nt,)
        Output times [s].
    W : ndarray (nt, 4, nx, ny)
        Primitive fields (rho [kg/m^3], u [m/s], v [m/s], P [Pa]) at the output times.
    alpha_g : ndarray
        Gas volume fraction [-] (see the subclass for its shape).
    n_steps : int
        Gas time steps taken.
    n_floor_rho, n_floor_p : int
        Number of cell resets to the density and pressure floors (over all stages).
    status : int
        0 reached t_end, 1 stopped by the callback, -1 failure.
    message : str
        One line; for a failure where and when.
    """

    t: np.ndarray
    W: np.ndarray
    alpha_g: np.ndarray
    n_steps: int = field(default=0, kw_only=True)
    n_floor_rho: int = field(default=0, kw_only=True)
    n_floor_p: int = field(default=0, kw_only=True)
    status: int = field(default=0, kw_only=True)
    message: str = field(default="", kw_only=True)


@dataclass
class GasResult(GasHistory):
    """What :func:`solve` returns (like scipy's ``OdeResult``).

    Attributes
    ----------
    t : ndarray (nt,)
        Output times [s] (``t_eval`` plus the final time).
    W : ndarray (nt, 4, nx, ny)
        Primitive fields (rho [kg/m^3], u [m/s], v [m/s], P [Pa]) at the output times.
    alpha_g : ndarray (nx, ny)
        Gas volume fraction used.
    x, y : ndarray (nx,), (ny,)
        Cell centres [m].
    mass, energy : ndarray (nt,)
        Totals per unit depth: sum(alpha rho) dx dy [kg/m] and sum(alpha rho E) dx dy [J/m].
    U : ndarray (4, nx, ny)
        Final conserved state.
    n_steps : int
        Time steps taken.
    n_floor_rho, n_floor_p : int
        Number of cell resets to the density and pressure floors (over all stages).
    status : int
        0: reached t_end; 1: stopped by the callback; -1: failed (step budget exhausted or a
        non-finite state).
    message : str
        One line; for a failure where (step, cell) and when (t [s]).
    success : bool
        Derived: ``status >= 0``.
    """

    x: np.ndarray
    y: np.ndarray
    mass: np.ndarray
    energy: np.ndarray
    U: np.ndarray
    params: GasParams | None = None

    @property
    def rho(self):
        """Density at output times, (nt, nx, ny) [kg/m^3]."""
        return self.W[:, 0]

    @property
    def u(self):
        return self.W[:, 1]

    @property
    def v(self):
        return self.W[:, 2]

    @property
    def p(self):
        """Pressure at output times, (nt, nx, ny) [Pa]."""
        return self.W[:, 3]

    @property
    def T(self):
        """Temperature at output times, (nt, nx, ny) [K]."""
        return self.W[:, 3] / (self.W[:, 0] * self.params.R_g)


_POOL = []


def _pool():
    """The one worker thread of the two-thread loop form (created on first use)."""
    if not _POOL:
        from concurrent.futures import ThreadPoolExecutor

        _POOL.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix="cavitypde-gas"))
    return _POOL[0]


class GasStepper:
    """One grid, its boundaries and its coupling fields; advances a conserved state in time.

    The coupled gas-parcel stepper (:mod:`cavitypde.pic.coupling`) drives this object directly: it
    updates the coupling with :meth:`set_coupling` and calls :meth:`max_dt` and :meth:`step` once per
    gas step.

    Parameters
    ----------
    params : GasParams
    alpha_g : ndarray (nx, ny), optional
        Gas volume fraction in (0, 1] (default 1).
    u_p : ndarray (2, nx, ny), optional
        Particle-phase velocity [m/s] (default 0).
    f_d : ndarray (2, nx, ny), optional
        Explicit drag force on the gas per unit volume [N/m^3].
    q_d : ndarray (nx, ny), optional
        Explicit drag energy source per unit volume [W/m^3].
    beta : ndarray (nx, ny) or callable, optional
        Drag coefficient [kg m^-3 s^-1] for the point-implicit drag f_d = -beta (u - u_p),
        q_d = f_d . u_p; a callable ``beta(W, alpha_g, u_p) -> (nx, ny)`` is evaluated at each stage.
    alpha_faces : (afx, afy), optional
        Face values of alpha ((nx+1, ny), (nx, ny+1)) overriding the mean of the neighbours
        (used for area-weighted 1-D geometries, e.g. the radial reference of ``blast2d``).
    """

    #: which form of the right-hand side runs: None (the compiled loops when
    #: :func:`cavitypde.pic._compiled.use_compiled` and ``CAVITYPDE_GAS_NUMPY`` is unset, else
    #: numpy), ``"numpy"`` (the oracle), ``"compiled"`` or ``"loops"`` (the plain-Python loops of
    #: :mod:`cavitypde.pic._compiled_gas`)
    kernel = None
    #: threads of the loop forms: 1 (serial) or 2 (the x and the y faces at once); None: the
    #: particle kernels' setting, min(2, :func:`cavitypde.pic._compiled.particle_threads`), i.e.
    #: ``CAVITYPDE_THREADS`` (one switch for the gas and the particle kernels)
    threads = None
    _jump_packed = None

    def __init__(self, params, alpha_g=None, u_p=None, f_d=None, q_d=None, beta=None,
                 alpha_faces=None):
        self.params = params
        nx, ny = params.nx, params.ny
        self.shape = (nx, ny)
        self.active = (nx > 1, ny > 1)
        self.far = tuple(zip(params.rho_far, params.p_far))
        self.Wp = np.zeros((4, nx + 4, ny + 4))
        self.n_floor_rho = 0
        self.n_floor_p = 0
        #: whether the steady-jump momentum source is also reassigned to the solid side of each face
        #: (``E_step``; its work on the parcels is the coupling's to give to the gas energy)
        self.solid_jump_force = False
        #: the energy nozzling term P grad(alpha) . u_p of eq. 2.3 (the parcel coupling switches it
        #: off and applies the compression work -P d(alpha) of the moving parcels itself)
        self.nozzling_energy = True
        self.E_rhs = self.E_step = None
        self.reset_budget()
        self.set_coupling(alpha_g=np.ones((nx, ny)) if alpha_g is None else alpha_g,
                          u_p=u_p, f_d=f_d, q_d=q_d, beta=beta, alpha_faces=alpha_faces)
        i, j = params.injection_cell
        self.inj_cell = (i, j)
        area = params.dx * params.dy
        self.inj_mass = params.Q_E / (params.h_I * area)      # rho_I q_I [kg m^-3 s^-1], one cell
        self.inj_energy = params.Q_E / area                    # rho_I q_I h_I [W m^-3], one cell
        self.set_injection_weights(injection_weights(params))

    def set_injection_weights(self, w):
        """Share the injection among the cells with weights ``w`` (nx, ny), >= 0 (normalised here
        to a sum of 1, so the injected mass and energy rates are Q_E/h_I and Q_E whatever ``w``).

        The default is :func:`injection_weights` of the parameters; a verification in another
        geometry (e.g. the 1-D radial form) sets its own.
        """
        w = np.asarray(w, dtype=float)
        if w.shape != self.shape or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise CavityInputError(f"injection weights have shape {w.shape} or values out of range: "
                                   f"accepted shape {self.shape}, finite, >= 0, not all 0")
        w = w / w.sum()
        nz = np.argwhere(w > 0)
        lo, hi = nz.min(axis=0), nz.max(axis=0) + 1
        self.inj_box = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
        self.injection_w = w
        wb = w[self.inj_box]
        self.inj_mass_w = self.inj_mass * wb
        self.inj_energy_w = self.inj_energy * wb
        area = self.params.dx * self.params.dy
        # the rates the source applies, per unit depth [kg m^-1 s^-1], [W/m] (Q_E/h_I, Q_E to round-off)
        self._inj_rates = (float(np.sum(self.inj_mass_w)) * area, float(np.sum(self.inj_energy_w)) * area)

    # ------------------------------------------------------------------ coupling
    def set_coupling(self, *, alpha_g=None, u_p=None, f_d=None, q_d=None, beta=None,
                     alpha_faces=None):
        """Replace coupling fields (``None`` leaves alpha_g as is and clears the others)."""
        nx, ny = self.shape
        a = None if alpha_g is None else np.asarray(alpha_g, dtype=float)
        if a is not None and a.shape != (nx, ny):
            raise CavityInputError(f"alpha_g has shape {a.shape}: accepted ({nx}, {ny})")
        if a is not None and alpha_faces is None and self._loops() is not None:
            self._set_alpha_loops(a)
        elif a is not None:
            if not (np.all(a > 0) and np.all(np.isfinite(a))):
                raise CavityInputError("alpha_g is out of range: accepted values > 0")
            self.alpha = a
            afx, afy = face_alpha(a, self.params.bc) if alpha_faces is None else alpha_faces
            self.afx, self.afy = np.asarray(afx, float), np.asarray(afy, float)
            self.dax = (self.afx[1:] - self.afx[:-1]) / self.params.dx if self.active[0] else 0.0
            self.day = (self.afy[:, 1:] - self.afy[:, :-1]) / self.params.dy if self.active[1] else 0.0
            # CFL amplification alpha_f/alpha_i of each cell per axis, over the cell size (max_dt)
            self.cfl_x = np.maximum(self.afx[1:], self.afx[:-1]) / (a * self.params.dx)
            self.cfl_y = np.maximum(self.afy[:, 1:], self.afy[:, :-1]) / (a * self.params.dy)
            self._jumps = self._jump_faces(a)
            self._jump_packed = None
        for name, val, shape in (("u_p", u_p, (2, nx, ny)), ("f_d", f_d, (2, nx, ny)),
                                 ("q_d", q_d, (nx, ny))):
            if val is not None and np.shape(val) != shape:
                raise CavityInputError(f"{name} has shape {np.shape(val)}: accepted {shape}")
        self.u_p = None if u_p is None else np.asarray(u_p, float)
        self.f_d = None if f_d is None else np.asarray(f_d, float)
        self.q_d = None if q_d is None else np.asarray(q_d, float)
        self.beta = beta

    def _set_alpha_loops(self, alpha_g):
        """The alpha_g part of :meth:`set_coupling` by one loop kernel
        (:func:`cavitypde.pic._compiled_gas.set_coupling_kernel`, compiled with the gas's compiled
        kernels, else plain Python): the same arrays as the numpy formulation (its oracle, the same
        bits), the jump faces written straight into the packed form the flux kernels read."""
        nx, ny = self.shape
        p = self.params
        a = np.ascontiguousarray(alpha_g, dtype=float)        # shape checked by set_coupling
        afx, afy = np.empty((nx + 1, ny)), np.empty((nx, ny + 1))
        cfl_x, cfl_y = np.empty((nx, ny)), np.empty((nx, ny))
        ax, ay = self.active
        dax = np.empty((nx, ny)) if ax else np.empty((1, 1))
        day = np.empty((nx, ny)) if ay else np.empty((1, 1))
        steady = p.porosity_jump == "steady"
        jrx, jmx = (np.empty((4, nx + 1, ny)), np.empty((2, nx + 1, ny), np.bool_)) if steady and ax else \
            (np.empty((4, 1, 1)), np.empty((2, 1, 1), np.bool_))
        jry, jmy = (np.empty((4, nx, ny + 1)), np.empty((2, nx, ny + 1), np.bool_)) if steady and ay else \
            (np.empty((4, 1, 1)), np.empty((2, 1, 1), np.bool_))
        kern = _compiled_gas.set_coupling_kernel_for(self._loops() is _compiled_gas.COMPILED)
        nmx, nmy, bad = kern(a, p.bc[0] == "periodic", p.bc[2] == "periodic", float(p.dx), float(p.dy),
                             bool(ax), bool(ay), steady, afx, afy, dax, day, cfl_x, cfl_y, jrx, jmx, jry,
                             jmy)
        if bad:
            raise CavityInputError("alpha_g is out of range: accepted values > 0")
        self.alpha = a
        self.afx, self.afy = afx, afy
        self.dax = dax if ax else 0.0
        self.day = day if ay else 0.0
        self.cfl_x, self.cfl_y = cfl_x, cfl_y
        jumps, packed = [None, None], [None, None]
        for axis, n, r, m in ((0, nmx, jrx, jmx), (1, nmy, jry, jmy)):
            if n:
                jumps[axis] = (r[0], r[1], r[2], r[3], m[0], m[1])
                packed[axis] = (r, m)
        self._jumps = jumps
        self._jump_packed = packed

    def _jump_faces(self, a):
        """Faces where the face alpha differs from an adjacent cell's (steady-jump states, see rhs).

        Returns, per axis, None (no such face, or ``porosity_jump = "plain"``) or a tuple
        (face index tuple, cell-to-face ratio left, right, mask left, mask right) on the faces of
        the axis, for the reconstructed states of the cell on each side.
        """
        out = [None, None]
        if self.params.porosity_jump != "steady":
            return out
        ap = pad_alpha(a, self.params.bc)
        for axis, af in ((0, self.afx), (1, self.afy)):
            if not self.active[axis]:
                continue
            if axis == 0:
                aL, aR = ap[:-1, 1:-1], ap[1:, 1:-1]
            else:
                aL, aR = ap[1:-1, :-1], ap[1:-1, 1:]
            mL = (af > 0) & (aL != af)
            mR = (af > 0) & (aR != af)
            if not (np.any(mL) or np.any(mR)):
                continue
            safe = np.where(af > 0, af, 1.0)
            out[axis] = (aL, aR, aL / safe, aR / safe, mL, mR)
        return out

    def _jump_correction(self, WL, WR, axis, P):
        """Map the face states of cells whose alpha differs from the face's to the face alpha along
        the steady isentropic jump (in place), and return the momentum corrections (D_L, D_R).

        D = alpha_f (Pi(W*) - P_cell) - alpha_cell (Pi(W) - P_cell), Pi = rho u_n^2 + P, on mapped
        faces (0 elsewhere); see the module docstring.
        """
        jf = self._jumps[axis]
        af = self.afx if axis == 0 else self.afy
        aL, aR, rL, rR, mL, mR = jf
        g = self.params.gamma
        n = 1 + axis
        if axis == 0:
            PL = np.empty_like(af)
            PL[1:] = P
            PL[0] = P[0]
            PR = np.empty_like(af)
            PR[:-1] = P
            PR[-1] = P[-1]
        else:
            PL = np.empty_like(af)
            PL[:, 1:] = P
            PL[:, 0] = P[:, 0]
            PR = np.empty_like(af)
            PR[:, :-1] = P
            PR[:, -1] = P[:, -1]
        D = []
        for W, r, m, Pc, a in ((WL, rL, mL, PL, aL), (WR, rR, mR, PR, aR)):
            Dk = np.zeros_like(af)
            if np.any(m):
                w = W[:, m]
                pi0 = w[0] * w[n] * w[n] + w[3]
                ws, ok = steady_jump(w, r[m], g, n)
                pis = ws[0] * ws[n] * ws[n] + ws[3]
                d = af[m] * (pis - Pc[m]) - a[m] * (pi0 - Pc[m])
                d = np.where(ok, d, 0.0)
                ws[:, ~ok] = w[:, ~ok]
                W[:, m] = ws
                Dk[m] = d
            D.append(Dk)
        return D

    # ------------------------------------------------------------------ kernels
    def primitive(self, U):
        """Primitive state of conserved ``U``, (4, nx, ny)."""
        return primitive(U, self.alpha, self.params.gamma)

    def max_dt(self, U):
        r"""CFL time step [s] of state ``U``.

        The face flux carries alpha_f while the cell update divides by alpha_i, so a wave of speed
        |u| + c moves the cell average as if the cell were alpha_i/alpha_f times narrower.  For the
        first-order upwind (or HLL-type) update of cell i the coefficient of its own state stays
        non-negative when

            dt [ (|u|+c)/dx * max(alpha_{i-1/2}, alpha_{i+1/2})/alpha_i
               + (|v|+c)/dy * max(alpha_{j-1/2}, alpha_{j+1/2})/alpha_i ] <= CFL <= 1,

        (the outflow through each face is at most dt S alpha_f/(alpha_i dx) of the cell content),
        and SSP Runge-Kutta inherits that bound.  With uniform alpha_g the factors are 1 and the
        usual dt = CFL / max((|u|+c)/dx + (|v|+c)/dy) is recovered.
        """
        p = self.params
        loops = self._loops()
        if loops is not None:
            rmax = loops.max_rate(np.ascontiguousarray(U, dtype=float), np.ascontiguousarray(self.alpha),
                            float(p.gamma), np.ascontiguousarray(self.cfl_x),
                            np.ascontiguousarray(self.cfl_y), bool(self.active[0]),
                            bool(self.active[1]))
            if not math.isfinite(rmax) or rmax <= 0:
                return math.inf if rmax == 0 else math.nan
            return p.cfl / rmax
        W = self.primitive(U)
        c = np.sqrt(p.gamma * W[3] / W[0])
        rate = 0.0
        if self.active[0]:
            rate = (np.abs(W[1]) + c) * self.cfl_x
        if self.active[1]:
            rate = rate + (np.abs(W[2]) + c) * self.cfl_y
        rmax = float(np.max(rate))
        if not math.isfinite(rmax) or rmax <= 0:
            return math.inf if rmax == 0 else math.nan
        return p.cfl / rmax

    def rhs(self, U, t, inject=None):
        """Explicit right-hand side dU/dt (fluxes, nozzling, explicit sources), (4, nx, ny).

        ``inject`` switches the injection source on or off (default: ``t < t_inj``); :meth:`step`
        decides once per step, from the step's start time, so that every stage of a step that ends
        at t_inj injects.
        """
        p = self.params
        g = p.gamma
        Wp = self.Wp
        W = Wp[:, 2:-2, 2:-2]
        loops = self._loops()
        bal = self.beta is not None and p.drag_scheme == "balanced"
        if loops is None or bal:
            primitive(U, self.alpha, g, out=W)
        P = W[3]
        # drag-balanced pressure slope per axis [Pa/m]: from beta and/or the explicit f_d
        slopes = None
        if p.drag_scheme == "balanced" and (self.beta is not None or self.f_d is not None):
            slopes = [0.0, 0.0]
            if bal:
                up = np.zeros((2,) + self.shape) if self.u_p is None else self.u_p
                b = self.beta(W, self.alpha, up) if callable(self.beta) else self.beta
                b = np.broadcast_to(np.asarray(b, dtype=float), self.shape)
                slopes = [-b * (W[1] - up[0]) / self.alpha, -b * (W[2] - up[1]) / self.alpha]
            if self.f_d is not None:
                slopes = [slopes[0] + self.f_d[0] / self.alpha, slopes[1] + self.f_d[1] / self.alpha]
        if loops is not None:
            R, Fx, Fy, Dx, Dy, dsrc = self._flux_loops(loops, U, slopes)
        else:
            R, Fx, Fy, Dx, Dy, dsrc = self._flux_numpy(U, slopes)
        acc = self._rhs_acc
        acc[:] = 0.0
        # what leaves through each side per unit depth and time: mass [kg m^-1 s^-1] (acc[0:4]) and
        # energy [W/m] (acc[4:8]), sides xlo, xhi, ylo, yhi, from the boundary faces' fluxes
        for k, row in ((0, 0), (3, 4)):
            if Fx is not None:
                acc[row] = -float(np.sum(Fx[k, 0])) * p.dy
                acc[row + 1] = float(np.sum(Fx[k, -1])) * p.dy
            if Fy is not None:
                acc[row + 2] = -float(np.sum(Fy[k, :, 0])) * p.dx
                acc[row + 3] = float(np.sum(Fy[k, :, -1])) * p.dx
        noz = 0.0
        if self.u_p is not None:
            if Fx is not None:
                noz = self.dax * self.u_p[0]
            if Fy is not None:
                noz = noz + self.day * self.u_p[1]
        area = p.dx * p.dy
        ex = 0.0                                   # energy given to the gas by the particles [W/m]
        if self.u_p is not None and self.nozzling_energy:
            noz = P * noz
            R[3] += noz
            ex += float(np.sum(noz))
        if bal:
            ex += self._face_drag(R, U, b, up, Fx, Fy)
        self.D_rhs = dsrc
        self.E_rhs = None
        if dsrc is not None and self.solid_jump_force:
            self.E_rhs = self._solid_side(Dx, Dy, loops)
        if self.f_d is not None:
            R[1:3] += self.f_d
        if self.q_d is not None:
            R[3] += self.q_d
            ex += float(np.sum(self.q_d))
        acc[10] = ex * area
        if inject is None:
            inject = t < p.t_inj
        if p.Q_E > 0 and inject:
            b = self.inj_box
            R[0][b] += self.inj_mass_w
            R[3][b] += self.inj_energy_w
            acc[8] = self._inj_rates[0]
            acc[9] = self._inj_rates[1]
        return R

    def _loops(self):
        """The loop kernels (:class:`cavitypde.pic._compiled_gas.Kernels`) for the current
        :attr:`kernel` setting, or None for the numpy formulation."""
        mode = self.kernel
        if mode is None:
            mode = "compiled" if _compiled.use_compiled() else "numpy"
            if mode == "compiled" and os.environ.get("CAVITYPDE_GAS_NUMPY", "") not in ("", "0"):
                mode = "numpy"            # the gas alone on numpy (benchmarks: before/after)
        if mode == "numpy":
            return None
        if mode not in ("compiled", "loops"):
            raise CavityInputError(f"kernel is {mode!r}: accepted None, 'numpy', 'compiled', 'loops'")
        return _compiled_gas.kernels(compiled=(mode == "compiled"))

    def _n_threads(self):
        """Threads of the loop forms: :attr:`threads`, else min(2, ``CAVITYPDE_THREADS``) (the switch of
        the particle kernels, :func:`cavitypde.pic._compiled.particle_threads`)."""
        n = self.threads
        if n is None:
            from cavitypde.pic._compiled import particle_threads

            n = min(2, particle_threads())
        if n not in (1, 2):
            raise CavityInputError(f"threads is {n!r}: accepted None, 1 or 2")
        return n

    def _flux_loops(self, loops, U, slopes):
        """The flux part of :meth:`rhs` by the loop kernels (same results as :meth:`_flux_numpy`);
        with 2 threads (:attr:`threads`) the x and the y faces are swept at once."""
        p = self.params
        nx, ny = self.shape
        ax, ay = self.active
        bc = np.array([_compiled_gas.BC_CODES[b] for b in p.bc], dtype=np.int64)
        far = np.array(self.far, dtype=float).reshape(4, 2)
        if self._jump_packed is None:
            packed = []
            for axis in (0, 1):
                jf = self._jumps[axis]
                if jf is None:
                    packed.append(None)
                else:
                    aL, aR, rL, rR, mL, mR = jf
                    packed.append((np.ascontiguousarray(np.stack([aL, aR, rL, rR]), dtype=float),
                                   np.ascontiguousarray(np.stack([mL, mR]), dtype=np.bool_)))
            self._jump_packed = packed
        d2 = np.zeros((1, 1))
        d3 = np.zeros((4, 1, 1))
        db = np.zeros((2, 1, 1), dtype=np.bool_)
        jx, jy = self._jump_packed
        Fx = np.empty((4, nx + 1, ny)) if ax else None
        Fy = np.empty((4, nx, ny + 1)) if ay else None
        DxL, DxR = (np.empty((nx + 1, ny)), np.empty((nx + 1, ny))) if jx is not None else (d2, d2)
        DyL, DyR = (np.empty((nx, ny + 1)), np.empty((nx, ny + 1))) if jy is not None else (d2, d2)
        has_j = jx is not None or jy is not None
        dsrc = np.zeros((2, nx, ny)) if has_j else np.zeros((2, 1, 1))
        has_bal = slopes is not None
        if has_bal:
            slx = np.ascontiguousarray(np.broadcast_to(slopes[0], self.shape), dtype=float)
            sly = np.ascontiguousarray(np.broadcast_to(slopes[1], self.shape), dtype=float)
        else:
            slx = sly = d2
        R = np.empty((4, nx, ny))
        Uc = np.ascontiguousarray(U, dtype=float)
        alpha = np.ascontiguousarray(self.alpha)
        afx, afy = np.ascontiguousarray(self.afx), np.ascontiguousarray(self.afy)
        g, lim = float(p.gamma), _compiled_gas.LIMITER_CODES[p.limiter]
        jrx, jmx = (d3, db) if jx is None else jx
        jry, jmy = (d3, db) if jy is None else jy
        Fxa = d3 if Fx is None else Fx
        Fya = d3 if Fy is None else Fy
        if ax and ay and self._n_threads() == 2:
            Wp = self.Wp
            loops.cells(Uc, alpha, Wp, g, bc, far, True, True)
            P = Wp[3, 2:-2, 2:-2]
            fut = _pool().submit(loops.faces, Wp, 0, nx, ny, lim, g, bc[0], bc[1], float(p.dx), afx,
                                 has_bal, slx, jx is not None, jrx, jmx, P, Fxa, DxL, DxR)
            loops.faces(Wp, 1, ny, nx, lim, g, bc[2], bc[3], float(p.dy), afy, has_bal, sly,
                        jy is not None, jry, jmy, P, Fya, DyL, DyR)
            fut.result()
            loops.assemble(Wp, float(p.dx), float(p.dy), True, True, afx, afy, jx is not None,
                           jy is not None, R, Fxa, Fya, DxL, DxR, DyL, DyR, dsrc)
        else:
            loops.flux(Uc, alpha, self.Wp, g, float(p.dx), float(p.dy), lim, bc, far, bool(ax),
                       bool(ay), afx, afy, has_bal, slx, sly, jx is not None, jrx, jmx,
                       jy is not None, jry, jmy, R, Fxa, Fya, DxL, DxR, DyL, DyR, dsrc)
        Dx = (DxL, DxR) if jx is not None else None
        Dy = (DyL, DyR) if jy is not None else None
        return R, Fx, Fy, Dx, Dy, (dsrc if has_j else None)

    def _flux_numpy(self, U, slopes):
        """The flux part of :meth:`rhs` (numpy, the oracle): ghosts, face states, alpha-weighted HLLC
        fluxes, the well-balanced flux divergence R and the steady-jump source.

        Returns (R, Fx, Fy, Dx, Dy, dsrc): Fx (4, nx + 1, ny), Fy (4, nx, ny + 1) or None for an
        inactive axis; Dx, Dy the (left, right) jump corrections or None; ``dsrc`` (2, nx, ny) or None.
        """
        p = self.params
        g = p.gamma
        Wp = self.Wp
        fill_ghosts(Wp, p.bc, self.far, g, self.active)
        R = np.zeros_like(U)
        P = Wp[3, 2:-2, 2:-2]
        Fx = Fy = None
        Dx = Dy = None
        dsrc = None
        if self.active[0]:
            WL, WR = muscl_faces(Wp[:, :, 2:-2], 0, p.limiter)
            if slopes is not None:
                self._balanced_pressure(WL, WR, 0, Wp[3, :, 2:-2],
                                        np.broadcast_to(slopes[0], self.shape))
            if self._jumps[0] is not None:
                Dx = self._jump_correction(WL, WR, 0, P)
            Fx = hllc_flux(WL, WR, g, 0)
            Fx *= self.afx
        if self.active[1]:
            WL, WR = muscl_faces(Wp[:, 2:-2, :], 1, p.limiter)
            if slopes is not None:
                self._balanced_pressure(WL, WR, 1, Wp[3, 2:-2, :],
                                        np.broadcast_to(slopes[1], self.shape))
            if self._jumps[1] is not None:
                Dy = self._jump_correction(WL, WR, 1, P)
            Fy = hllc_flux(WL, WR, g, 1)
            Fy *= self.afy
        if Fx is not None and Fy is not None:
            close_faces(Fx, Fy, p.bc)
        elif Fx is not None:
            close_faces(Fx, np.zeros((4, 1, 1)), p.bc[:2] + ("open", "open"))
        elif Fy is not None:
            close_faces(np.zeros((4, 1, 1)), Fy, ("open", "open") + p.bc[2:])
        if Fx is not None:
            idx = 1.0 / p.dx
            for k in (0, 2, 3):
                R[k] = Fx[k, :-1] - Fx[k, 1:]
            # well-balanced normal momentum: -[a+ (F+ - P_i) - a- (F- - P_i)]/dx
            R[1] = (Fx[1, :-1] - self.afx[:-1] * P) - (Fx[1, 1:] - self.afx[1:] * P)
            if Dx is not None:
                dsrc = np.zeros((2,) + self.shape)
                dsrc[0] = idx * (Dx[0][1:] - Dx[1][:-1])
            R *= idx
            if Dx is not None:
                R[1] += dsrc[0]
        if Fy is not None:
            idy = 1.0 / p.dy
            for k in (0, 1, 3):
                R[k] += idy * (Fy[k, :, :-1] - Fy[k, :, 1:])
            R[2] += idy * ((Fy[2, :, :-1] - self.afy[:, :-1] * P) - (Fy[2, :, 1:] - self.afy[:, 1:] * P))
            if Dy is not None:
                if Dx is None:
                    dsrc = np.zeros((2,) + self.shape)
                dsrc[1] = idy * (Dy[0][:, 1:] - Dy[1][:, :-1])
                R[2] += dsrc[1]
        return R, Fx, Fy, Dx, Dy, dsrc

    def _solid_side(self, Dx, Dy, loops=None):
        r"""The steady-jump momentum source reassigned to the solid side of each face, (2, nx, ny)
        [N/m^3].

        The correction of a face (D_L into its left cell, -D_R into its right cell, see
        :meth:`_jump_correction`) is the force of the alpha_g jump, i.e. of the particles at the face,
        on the gas.  Its total T = D_L - D_R is shared between the two cells in proportion to their
        solid fractions 1 - alpha (a face with a jump has alpha_L != alpha_R, so at least one is
        > 0), so that the particles of those cells can take -T back (momentum exchange exact to
        round-off) whatever the deposited alpha of the neighbour.  The sum over the cells equals
        that of ``D_rhs`` to round-off.  ``loops``: the kernels of :meth:`_loops` (None: numpy).
        """
        p = self.params
        E = np.zeros((2,) + self.shape)
        if loops is not None:
            d2 = np.zeros((1, 1))
            DxL, DxR = (d2, d2) if Dx is None else Dx
            DyL, DyR = (d2, d2) if Dy is None else Dy
            loops.solid_side(np.ascontiguousarray(self.alpha), DxL, DxR, DyL, DyR, Dx is not None,
                     Dy is not None, p.bc[0] == "periodic", p.bc[2] == "periodic", float(p.dx),
                     float(p.dy), E)
            return E
        s = 1.0 - self.alpha
        for axis, D in ((0, Dx), (1, Dy)):
            if D is None:
                continue
            DL, DR = (D[0], D[1]) if axis == 0 else (D[0].T, D[1].T)
            sa = s if axis == 0 else s.T
            e = np.zeros(sa.shape)
            periodic = p.bc[2 * axis] == "periodic"

            def share(T, sL, sR, fL, fR):
                tot = sL + sR
                ok = tot > 0
                safe = np.where(ok, tot, 1.0)
                return np.where(ok, T * sL / safe, fL), np.where(ok, T * sR / safe, fR)

            T = DL[1:-1] - DR[1:-1]
            aL, aR = share(T, sa[:-1], sa[1:], DL[1:-1], -DR[1:-1])
            e[:-1] += aL
            e[1:] += aR
            if periodic:
                aL, aR = share(DL[-1] - DR[0], sa[-1], sa[0], DL[-1], -DR[0])
                e[-1] += aL
                e[0] += aR
            else:
                e[0] -= DR[0]
                e[-1] += DL[-1]
            h = p.dx if axis == 0 else p.dy
            E[axis] = (e if axis == 0 else e.T) / h
        return E

    def _balanced_pressure(self, WL, WR, axis, Pp, s):
        """Drag-balanced pressure face values (in place) on the faces of cells with drag.

        ``Pp`` is the pressure with ghosts along ``axis`` (n + 4, m), ``s`` (n, m) the pressure slope
        [Pa/m] that balances the cell's drag, -beta (u - u_p)/alpha.  The reconstructed variable is
        q = P - (the integral of s): its differences dq = dP - (s_i + s_{i+1}) h/2 get the minmod
        slope, and P_face = P_i +- (s_i h + dq-slope)/2, clipped between the two cells' pressures
        (TVD).  A steady drag-balanced profile is then reconstructed to second order across a kink
        (an alpha_g or drag edge), where minmod of P itself halves the slope.

        The ghost cells carry the slopes of their images: wrapped across periodic sides (so that
        the two copies of a periodic face get the same states and fluxes), negated at walls and
        symmetry planes (the mirror state has the normal slip negated), 0 at open sides.
        """
        h = self.params.dx if axis == 0 else self.params.dy
        if axis == 1:
            Pp, s = Pp.T, s.T
        sp = np.zeros_like(Pp)
        sp[2:-2] = s * h
        bc = self.params.bc
        lo, hi = bc[2 * axis], bc[2 * axis + 1]
        if lo == "periodic":
            sp[0:2] = sp[-4:-2]
            sp[-2:] = sp[2:4]
        else:
            if lo in REFLECTING:
                sp[1], sp[0] = -sp[2], -sp[3]
            if hi in REFLECTING:
                sp[-2], sp[-1] = -sp[-3], -sp[-4]
        d = Pp[1:] - Pp[:-1]
        dq = d - 0.5 * (sp[1:] + sp[:-1])
        a, c = dq[:-1], dq[1:]                     # left/right differences of padded cells 1..n+2
        sig = np.where(a * c > 0, np.sign(a) * np.minimum(np.abs(a), np.abs(c)), 0.0)
        Pc = Pp[1:-1]
        slope = sp[1:-1] + sig                     # per padded cell 1..n+2
        PLf = Pc[:-1] + 0.5 * slope[:-1]           # faces 0..n from the left cells (padded 1..n+1)
        PRf = Pc[1:] - 0.5 * slope[1:]
        lo = np.minimum(Pc[:-1], Pc[1:])
        hi = np.maximum(Pc[:-1], Pc[1:])
        PLf = np.clip(PLf, lo, hi)
        PRf = np.clip(PRf, lo, hi)
        m = (sp[1:-2] != 0) | (sp[2:-1] != 0)
        if axis == 1:
            PLf, PRf, m = PLf.T, PRf.T, m.T
        WL[3] = np.where(m, PLf, WL[3])
        WR[3] = np.where(m, PRf, WR[3])

    def _face_drag(self, R, U, b, up, Fx, Fy):
        """Explicit drag correction -beta (u_f - u), |u_f - u| <= |u - u_p|/2: the slip velocity from the
        face mass fluxes (u_f the mean face mass flux over alpha rho).  Returns the energy source
        sum(f . u_p) over the cells [W/m^2 per cell area]."""
        ex = 0.0
        for k, F in ((0, Fx), (1, Fy)):
            if F is None:
                continue
            if k == 0:
                g = 0.5 * (F[0, :-1] + F[0, 1:])
            else:
                g = 0.5 * (F[0, :, :-1] + F[0, :, 1:])
            # bounded by half the slip: the correction never drives the slip (stiff drag, where
            # the point-implicit update sends u -> u_p - delta, then contracts by 1/2 at least)
            slip = np.abs(U[1 + k] / U[0] - up[k])
            delta = np.clip((g - U[1 + k]) / U[0], -0.5 * slip, 0.5 * slip)
            f = -b * delta
            R[1 + k] += f
            fu = f * up[k]
            R[3] += fu
            ex += float(np.sum(fu))
        return ex

    def _implicit_drag(self, U, W_old, dt, weight):
        """Point-implicit drag over ``dt`` on the momentum/energy of ``U`` (in place); ``weight`` the
        share of this stage's change in the step's result (budget)."""
        if self.beta is None:
            return
        up = np.zeros((2,) + self.shape) if self.u_p is None else self.u_p
        beta = self.beta(W_old, self.alpha, up) if callable(self.beta) else self.beta
        bdt = beta * dt
        m = U[0]
        fd_dt = np.empty((2,) + self.shape)
        for k in (0, 1):
            new = (U[1 + k] + bdt * up[k]) / (1.0 + bdt / m)
            fd_dt[k] = new - U[1 + k]
            U[1 + k] = new
        de = fd_dt[0] * up[0] + fd_dt[1] * up[1]
        U[3] += de
        self._post[2] += weight * float(np.sum(de))

    def _floors(self, U, weight):
        p = self.params
        loops = self._loops()
        if loops is not None and U.flags.c_contiguous and U.dtype == np.float64:
            out = np.zeros(4)
            loops.floors(U, np.ascontiguousarray(self.alpha), float(p.rho_floor), float(p.p_floor),
                     float(p.gamma), out)
            self._post[0] += weight * out[1]
            self._post[1] += weight * out[3]
            self.n_floor_rho += int(out[0])
            self.n_floor_p += int(out[2])
            return
        lo = U[0] < self.alpha * p.rho_floor
        n = int(np.count_nonzero(lo))
        if n:
            new = self.alpha[lo] * p.rho_floor
            self._post[0] += weight * float(np.sum(new - U[0][lo]))
            U[0][lo] = new
            self.n_floor_rho += n
        ke = 0.5 * (U[1] ** 2 + U[2] ** 2) / U[0]
        eint = U[3] - ke
        lowp = eint < self.alpha * p.p_floor / (p.gamma - 1.0)
        n = int(np.count_nonzero(lowp))
        if n:
            new = ke[lowp] + self.alpha[lowp] * p.p_floor / (p.gamma - 1.0)
            self._post[1] += weight * float(np.sum(new - U[3][lowp]))
            U[3][lowp] = new
            self.n_floor_p += n

    def step(self, U, dt, t):
        """Advance conserved ``U`` by ``dt`` from time ``t`` with SSP-RK; returns the new state.

        The injection is on for the whole step when ``t < t_inj``: cut steps at t_inj (as
        :func:`solve` does) for the injected mass and energy to be exact.

        After the step ``self.P_step`` (nx, ny) [Pa] holds the pressure averaged over the stages with
        the Runge-Kutta weights of the step (1/2, 1/2 for RK2; 1/6, 1/6, 2/3 for RK3): the nozzling
        term of the step is exactly P_step grad(alpha), so a parcel force -V grad(P_step) is its
        discrete counterpart (total momentum of gas and parcels conserved to round-off).

        With ``porosity_jump = "steady"`` the momentum source of the steady-jump states, averaged
        the same way, is ``self.D_step`` (2, nx, ny) [N/m^3] (None when no cell's alpha differs from
        a face's): the gas's nozzling of the step is then P_step grad(alpha) + D_step, and an exact
        exchange gives -D_step (times the cell volume) back to the particles of the cell (with
        ``solid_jump_force``: ``self.E_step``, the same source reassigned to the solid side of each
        face, :meth:`_solid_side`).

        The budget counters (:attr:`boundary_out`, :attr:`budget`) accumulate what the step applies,
        with the same stage weights: the boundary fluxes and sources of each stage with its weight
        (1/2, 1/2; 1/6, 1/6, 2/3), the changes made after a stage (floors, point-implicit drag) with
        the share of that stage's state in the result (1/2, 1; 1/6, 2/3, 1).
        """
        inj = t < self.params.t_inj
        need_W = self.beta is not None and callable(self.beta)
        W0 = self.primitive(U) if need_W else None
        P_in = self.Wp[3, 2:-2, 2:-2]
        acc = self._rhs_acc
        bud = self._bud
        U1 = U + dt * self.rhs(U, t, inj)
        P0 = P_in.copy()
        D0, E0 = self.D_rhs, self.E_rhs
        if self.params.rk_order == 2:
            bud += (0.5 * dt) * acc
            self._implicit_drag(U1, W0, dt, 0.5)
            self._floors(U1, 0.5)
            W1 = self.primitive(U1) if need_W else None
            U2 = U1 + dt * self.rhs(U1, t + dt, inj)
            bud += (0.5 * dt) * acc
            self.P_step = 0.5 * (P0 + P_in)
            self.D_step = None if D0 is None else 0.5 * (D0 + self.D_rhs)
            self.E_step = None if E0 is None else 0.5 * (E0 + self.E_rhs)
            U2 += U
            U2 *= 0.5
            self._implicit_drag(U2, W1, 0.5 * dt, 1.0)
            self._floors(U2, 1.0)
            return U2
        bud += (dt / 6.0) * acc
        self._implicit_drag(U1, W0, dt, 1.0 / 6.0)
        self._floors(U1, 1.0 / 6.0)
        W1 = self.primitive(U1) if need_W else None
        U2 = 0.75 * U + 0.25 * (U1 + dt * self.rhs(U1, t + dt, inj))
        bud += (dt / 6.0) * acc
        P1 = P_in.copy()
        D1, E1 = self.D_rhs, self.E_rhs
        self._implicit_drag(U2, W1, 0.25 * dt, 2.0 / 3.0)
        self._floors(U2, 2.0 / 3.0)
        W2 = self.primitive(U2) if need_W else None
        U3 = (1.0 / 3.0) * U + (2.0 / 3.0) * (U2 + dt * self.rhs(U2, t + 0.5 * dt, inj))
        bud += (2.0 * dt / 3.0) * acc
        self.P_step = (P0 + P1) / 6.0 + (2.0 / 3.0) * P_in
        self.D_step = None if D0 is None else (D0 + D1) / 6.0 + (2.0 / 3.0) * self.D_rhs
        self.E_step = None if E0 is None else (E0 + E1) / 6.0 + (2.0 / 3.0) * self.E_rhs
        self._implicit_drag(U3, W2, (2.0 / 3.0) * dt, 1.0)
        self._floors(U3, 1.0)
        return U3

    # ------------------------------------------------------------------ budget
    def reset_budget(self):
        """Zero the budget counters (:attr:`boundary_out`, :attr:`budget`)."""
        self._rhs_acc = np.zeros(11)
        self._bud = np.zeros(11)
        self._post = np.zeros(3)

    @property
    def boundary_out(self):
        """What has left through the sides since the start (or :meth:`reset_budget`), per unit depth,
        exactly as the scheme applied it (Runge-Kutta stage weights included).

        Returns a dict of floats: ``mass`` [kg/m] and ``energy`` [J/m] (total energy alpha rho E;
        negative = net inflow) over all sides, and ``mass_<side>``, ``energy_<side>`` for each side
        xlo, xhi, ylo, yhi (exactly 0 through walls and symmetry planes; through a periodic pair
        the two sides cancel).
        """
        b = self._bud
        out = {"mass": float(np.sum(b[0:4])), "energy": float(np.sum(b[4:8]))}
        for k, side in enumerate(("xlo", "xhi", "ylo", "yhi")):
            out[f"mass_{side}"] = float(b[k])
            out[f"energy_{side}"] = float(b[4 + k])
        return out

    @property
    def budget(self):
        """All counters since the start, per unit depth (dict of floats).

        ``injected_mass`` [kg/m], ``injected_energy`` [J/m] (the source as applied), ``outflow_mass``,
        ``outflow_energy`` (= :attr:`boundary_out`), ``floor_mass``, ``floor_energy`` (added by the
        positivity floors), ``exchange_energy`` [J/m] (given to the gas by the particle phase: the
        nozzling work P grad(alpha) . u_p, the drag sources q_d and f_d . u_p, the steady-jump term
        E . u_p).  Then mass(t) = mass(0) + injected - outflow + floor and
        energy(t) = energy(0) + injected - outflow + floor + exchange to round-off (a telescoping
        sum of the same numbers).
        """
        b, a = self._bud, self.params.dx * self.params.dy
        o = self.boundary_out
        return {"injected_mass": float(b[8]), "injected_energy": float(b[9]),
                "outflow_mass": o["mass"], "outflow_energy": o["energy"],
                "floor_mass": float(self._post[0]) * a, "floor_energy": float(self._post[1]) * a,
                "exchange_energy": float(b[10]) + float(self._post[2]) * a}

    def totals(self, U):
        """(mass [kg/m], energy [J/m]) of state U: sums of alpha rho and alpha rho E times dx dy."""
        a = self.params.dx * self.params.dy
        return float(np.sum(U[0]) * a), float(np.sum(U[3]) * a)


def solve(params, W0, t_end, *, alpha_g=None, u_p=None, f_d=None, q_d=None, beta=None,
          t_eval=None, callback=None, alpha_faces=None, max_dt=math.inf, progress=None):
    """Integrate the gas equations (2.1)-(2.3) from ``W0`` to ``t_end`` on :func:`cavitypde.pic.driver.march`.

    Parameters
    ----------
    params : GasParams
    W0 : ndarray (4, nx, ny)
        Initial primitive state (rho [kg/m^3], u [m/s], v [m/s], P [Pa]).
    t_end : float
        Final time [s].
    alpha_g, u_p, f_d, q_d, beta, alpha_faces
        Coupling fields, see :class:`GasStepper`.
    t_eval : sequence of float, optional
        Times [s] at which to store the fields (hit exactly); ``t_end`` is always stored.
    callback : callable, optional
        ``callback(stepper, t, U) -> bool`` after every step; True stops the run (status 1).
    max_dt : float
        Upper bound of the step [s].
    progress : cavitypde.progress.Progress, optional
        Updated with the simulated time [s].

    Returns
    -------
    GasResult
        ``status`` 0 (t_end reached), 1 (callback), -1 (step budget exhausted, or a non-finite state:
        the message says in which step and at what time; the last good state is kept and recorded).

    Raises
    ------
    CavityInputError
        Bad shapes or non-positive initial density/pressure.
    """
    from cavitypde.pic.driver import march

    nx, ny = params.nx, params.ny
    W0 = np.asarray(W0, dtype=float)
    if W0.shape != (4, nx, ny):
        raise CavityInputError(f"W0 has shape {W0.shape}: accepted (4, {nx}, {ny})")
    if not (np.all(W0[0] > 0) and np.all(W0[3] > 0)):
        raise CavityInputError("W0 is out of range: accepted density > 0 and pressure > 0")
    require(t_end >= 0 and math.isfinite(t_end), "t_end", "a finite time >= 0 [s]", t_end)
    st = GasStepper(params, alpha_g=alpha_g, u_p=u_p, f_d=f_d, q_d=q_d, beta=beta,
                    alpha_faces=alpha_faces)
    state = {"U": conserved(W0, st.alpha, params.gamma)}
    out_t, out_W, out_m, out_e = [], [], [], []

    def record(t):
        U = state["U"]
        out_t.append(t)
        out_W.append(st.primitive(U))
        m, e = st.totals(U)
        out_m.append(m)
        out_e.append(e)

    def advance(dt, t):
        Un = st.step(state["U"], dt, t)
        if not np.all(np.isfinite(Un)):
            bad = np.argwhere(~np.all(np.isfinite(Un), axis=0))[0]
            return f"gas cell ({bad[0]}, {bad[1]})"
        state["U"] = Un
        return None

    cb = None if callback is None else (lambda t: callback(st, t, state["U"]))
    cuts = (params.t_inj,) if params.Q_E > 0 else ()
    out = march(lambda t: st.max_dt(state["U"]), advance, record, t_end, t_eval=t_eval, cuts=cuts,
                max_steps=params.max_steps, dt_cap=max_dt, callback=cb, progress=progress,
                where="pic.gas.solve")
    msg = out.message
    if out.status == 0 and (st.n_floor_rho or st.n_floor_p):
        msg += f" (floors hit: rho {st.n_floor_rho}, p {st.n_floor_p})"
    return GasResult(t=np.array(out_t), W=np.array(out_W).reshape(-1, 4, nx, ny), alpha_g=st.alpha,
                     x=params.x_centres(), y=params.y_centres(), mass=np.array(out_m),
                     energy=np.array(out_e), U=state["U"], n_steps=out.n_steps,
                     n_floor_rho=st.n_floor_rho, n_floor_p=st.n_floor_p, status=out.status,
                     message=msg, params=params)


def solve_steps(params, W0, n_steps, dt, **coupling):
    """Take exactly ``n_steps`` steps of fixed size ``dt`` [s]; returns (U, stepper)."""
    st = GasStepper(params, **coupling)
    U = conserved(np.asarray(W0, float), st.alpha, params.gamma)
    t = 0.0
    for _ in range(n_steps):
        U = st.step(U, dt, t)
        t += dt
    return U, st
