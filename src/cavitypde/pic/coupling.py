r"""Two-way coupling of the gas and the parcels (paper eqs 2.1-2.4) and the coupled stepper.

One coupled step of size dt (the gas CFL step, also bounded so that no parcel crosses more than
``parcel_cfl`` cells):

1. **Deposit** the parcels (:mod:`cavitypde.pic.mapping`): alpha_g = max(1 - alpha_s, alpha_g_min)
   (clips counted), and the solid velocity u_p = sum(w V v)/sum(w V) of the nozzling term.
2. **Drag exchange** (:func:`drag_exchange`) over dt, exact for each parcel-cell pair.
3. **Gas step** (:class:`cavitypde.pic.gas.GasStepper`, SSP-RK) with the exchange as the constant
   sources f_d = -(deposited pair impulses)/(V_cell dt), q_d = f_d . u_p.
4. **DEM sub-cycle** (:class:`cavitypde.pic.dem.DEM`): ceil(dt/dt_DEM) velocity-Verlet sub-steps with
   the contact forces, the drag impulse of step 2 spread evenly (force J/dt), the pressure-gradient
   force -V grad P_step (P_step the stage-weighted pressure of the gas step, so that it is the exact
   counterpart of the gas's nozzling term) and gravity.
5. Parcels whose centre has left the domain through an open side are removed (count and mass kept).

Drag exchange
-------------
A parcel j (volume V_j, mass M_j) and the gas of cell c share the weight S_jc of the kernel.  The
drag coefficient is the cell's, beta_c from :mod:`cavitypde.pic.drag` at the cell's alpha_g, gas
density and slip |u_c - u_p,c| (u_p,c the deposited solid velocity), the coefficient of
f_d = -beta (u_g - u_p) in (2.2); it is shared among the parcels by their deposited volume: the pair
(j, c) has the drag per slip k_jc = S_jc V_j beta_c/alpha_s,c, so that sum_j k_jc = beta_c V_cell
exactly (the Eulerian drag of the cell, as in the fixed bed of the gas phase).  The pair is a two-body
problem: the parcel's share S_jc M_j, the gas share m_c k_jc/K_c (m_c the gas mass of the cell,
K_c = sum_j k_jc), coupled by k_jc.  Its slip w = u_c - v_j obeys

    dw/dt = -lambda w + (a_g,c - a_p,j),   lambda = K_c/m_c + beta_c/(alpha_s,c rho_p),

(a_g, a_p the non-drag accelerations of gas and parcel, taken from the previous step: gas from its
measured momentum change less the drag, parcel from gravity, the pressure and the mean contact force),
solved exactly over dt; the momentum the parcel gains is

    J_jc = k_jc [w_eq dt + (w_0 - w_eq) (1 - exp(-lambda dt))/lambda],   w_eq = (a_g - a_p)/lambda,

and the gas of cell c loses exactly the same J_jc (the same numbers, summed once per side: the
exchange is exact to round-off).  Each pair relaxes towards its equilibrium slip without overshoot for
any lambda dt, so small grains (tau_p << dt) and dense beds (gas relaxation << dt) are stable; for a
steady uniform state the impulse is exact, and a settling parcel falls at its terminal velocity
whatever dt.  With ``two_way=False`` the gas is an infinite reservoir (K_c/m_c -> 0, no source).

Energy: the gas gains -J_jc . v_bar_j with v_bar_j the parcel's mean velocity over the exchange
(v_j + J_j/(2 M_j)), so the work of the drag on the parcels is taken from the gas and the
dissipation heats it (q_d = f_d . u_p of eq. 2.3).  After the DEM sub-cycle the gas energy is
corrected by -J_jc . (v_step - v_bar), v_step the trapezoidal mean velocity of the Verlet sub-steps
(the contacts and the pressure force change the mean velocity), so that the gas gives exactly the
work J . v_step the parcels received.

Pressure work: the gas's energy source of the moving solids is the compression work
-P_step (alpha_new - alpha_old) of the parcels' move (eq. 2.3's P grad(alpha) . u_p is its advective
part; applied from the deposits it includes the solid phase's dilation and is exact at the edge of a
parcel's kernel, where u_p drops to 0), plus, per parcel, the grid-scale difference between that
and the work -F_j . v_step dt of its pressure (and steady-jump) force, deposited where the parcel
was: gas and parcels exchange the same energy to round-off.  docs/pic_gas.md, "Budgets".

Edges (docs/pic_gas.md, "Edges of a parcel bed"): by default the gas runs with
``porosity_jump = "steady"`` (the steady-jump momentum source given back to the parcels of each
face's cells), ``drag_scheme = "balanced"`` (drag-balanced pressure reconstruction around the
explicit f_d) and the series drag of the bed's edge cells (:func:`edge_beta`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cavitypde.checks import is_real, require
from cavitypde.errors import CavityInputError
from cavitypde.pic import drag as drag_law
from cavitypde.pic.dem import DEM
from cavitypde.pic.gas import GasHistory, GasStepper, conserved
from cavitypde.pic.mapping import (Grid, deposit, gas_fraction, interpolate,  # noqa: F401
                                   pressure_gradient, solid_to_gas_fraction, stencil)
from cavitypde.pic.parcels import ALPHA_D

__all__ = ["drag_exchange", "edge_beta", "CoupledStepper", "PicResult", "solve", "COUPLED_SCHEME",
           "EDGE_DRAGS"]

#: the coupled stepper's treatment of alpha_g edges (docs/pic_gas.md, "Edges of a parcel bed")
COUPLED_SCHEME = {"porosity_jump": "steady", "drag_scheme": "balanced", "edge_drag": "series"}
EDGE_DRAGS = ("series", "local")


def _neighbourhood(a, bc, fn):
    """``fn`` (np.maximum or np.minimum) of ``a`` (nx, ny) over each cell's 3 x 3 neighbourhood
    (periodic sides wrap, other sides see only the interior)."""
    out = a.copy()
    for axis in (0, 1):
        per = bc[2 * axis] == "periodic"
        src = out.copy()
        n = a.shape[axis]
        if n == 1:
            continue
        lo = np.take(src, np.r_[n - 1, 0:n - 1] if per else np.r_[0, 0:n - 1], axis=axis)
        hi = np.take(src, np.r_[1:n, 0] if per else np.r_[1:n, n - 1], axis=axis)
        out = fn(out, fn(lo, hi))
    return out


def edge_beta(beta, alpha, a_s, rho, slip, d_p, mu, alpha_pack, bc):
    r"""Drag coefficient [kg m^-3 s^-1] of the cells at the edge of a packed region (``series``).

    A parcel bed's sharp edge reaches the grid smeared by the kernel over ~3 cells (deposited solid
    fractions about a_p, 5/6 a_p, 1/6 a_p, 0 across a straight edge, a_p = 1 - alpha_pack), and the
    Ergun resistance per superficial velocity, beta/alpha^2 ~ a_s^2/(1 - a_s)^3, is convex in a_s:
    the smeared edge is too permeable (a cell at half the packed solid has ~1/10 of the resistance
    of the half cell of packed bed it stands for).  In an edge cell the solids are read as packed
    bed over the fraction f = a_s/a_p of the cell, in series with free gas (as the cut cells of the
    gas-only fixed ring, ``verify/fixed_ring.py``): the pressure gradient per superficial velocity
    U = alpha |u - u_p| is f times the packed bed's,

        beta_series = f (alpha/alpha_pack)^2 beta(alpha_pack, rho, U/alpha_pack),

    and the cell takes max(beta_local, beta_series).  A cell is an edge cell when 0 < a_s < a_p and
    its 3 x 3 neighbourhood straddles half the packed fraction (max >= a_p/2 > min): the noise of a
    packed interior (all >= a_p/2) and a dilute cloud of parcels (all < a_p/2) keep the local law,
    for which it is right.  ``beta`` (nx, ny) is the local law's value, returned unchanged elsewhere.
    """
    a_p = 1.0 - alpha_pack
    half = 0.5 * a_p
    edge = (a_s > 0) & (a_s < a_p)
    if not np.any(edge):
        return beta
    edge &= (_neighbourhood(a_s, bc, np.maximum) >= half) & (_neighbourhood(a_s, bc, np.minimum) < half)
    if not np.any(edge):
        return beta
    U = alpha[edge] * slip[edge]
    bp = drag_law.blended_beta(alpha_pack, rho[edge], U / alpha_pack, d_p, mu)
    out = beta.copy()
    out[edge] = np.maximum(beta[edge], (a_s[edge] / a_p) * (alpha[edge] / alpha_pack) ** 2 * bp)
    return out


def drag_exchange(k, rate_p, idx, u_cells, v, m_cells, K_cells, dt, a_rel=None, two_way=True):
    """Momentum [N s] each parcel-cell pair moves from the gas to the parcel over ``dt``.

    Parameters
    ----------
    k : ndarray (N, 9)
        Drag per slip of each pair [kg/s] (zero outside the kernel).
    rate_p : ndarray (N, 9)
        k over the parcel's share of the pair, k/(S M) [1/s].
    idx : ndarray (N, 9)
        Flat cell indices of the pairs (:func:`cavitypde.pic.mapping.stencil`).
    u_cells : ndarray (2, ncells)
        Gas velocity of each cell [m/s].
    v : ndarray (N, 2)
        Parcel velocities [m/s].
    m_cells, K_cells : ndarray (ncells,)
        Gas mass [kg] and total drag per slip sum of k [kg/s] of each cell.
    dt : float
        Step [s].
    a_rel : ndarray (N, 9, 2), optional
        Non-drag acceleration of the gas of the cell minus that of the parcel [m/s^2].
    two_way : bool
        False: the gas is an infinite reservoir.

    Returns
    -------
    Jp : ndarray (N, 9, 2)
        Pair impulses on the parcels; the gas of cell ``idx[j, k]`` receives ``-Jp[j, k]``.
    """
    w0 = np.moveaxis(u_cells[:, idx], 0, -1) - v[:, None, :]          # (N, 9, 2)
    lam = rate_p
    if two_way:
        lam = lam + K_cells[idx] / m_cells[idx]
    x = lam * dt
    # (1 - exp(-x))/x, = 1 at x = 0
    safe = np.where(x > 1e-12, x, 1.0)
    phi = np.where(x > 1e-12, -np.expm1(-x) / safe, 1.0 - 0.5 * x)
    coef = (k * dt)[:, :, None]
    if a_rel is None:
        return coef * (w0 * phi[:, :, None])
    w_eq = a_rel / np.where(lam > 0, lam, np.inf)[:, :, None]
    return coef * (w_eq + (w0 - w_eq) * phi[:, :, None])


def exchange_pairs(wt, idx, V, per, rho_p, m_c, u_cells, v, a_gas, a_p, dt, two_way, fixed):
    """The (N, 9) pair arrays of one coupled step (numpy; the oracle of
    :mod:`cavitypde.pic._compiled_coupling`).

    ``wt``, ``idx`` (N, 9) the kernel weights and flat cell indices, ``V`` (N,) [m^3], ``per`` (nc,)
    the cell drag per solid volume beta/alpha_s [kg m^-3 s^-1], ``m_c`` (nc,) gas mass [kg],
    ``u_cells`` (2, nc) [m/s], ``v`` (N, 2) [m/s], ``a_gas`` (2, nc) and ``a_p`` (N, 2) the non-drag
    accelerations [m/s^2].  The pair drag per slip is k = S V per[c], K_c its cell sums, the
    parcel rate k/(S M) = per/rho_p (0 when ``fixed``), a_rel = a_gas[c] - a_p.

    Returns (Jp (N, 9, 2) the pair impulses of :func:`drag_exchange` [N s], J (N, 2) their parcel
    sums, Fs (2, nc) their cell sums, Ws (nc,) the cell sums of Jp . v_bar [J],
    v_bar = v + J/(2 M), v when ``fixed``).
    """
    nc = len(per)
    k = wt * V[:, None] * per[idx]
    fl = idx.ravel()
    K_c = np.bincount(fl, k.ravel(), nc)
    rate_p = np.zeros_like(k) if fixed else per[idx] / rho_p
    a_rel = np.moveaxis(a_gas[:, idx], 0, -1) - a_p[:, None, :]
    Jp = drag_exchange(k, rate_p, idx, u_cells, v, m_c, K_c, dt, a_rel, two_way)
    J = Jp.sum(axis=1)
    Fs = np.stack([np.bincount(fl, Jp[:, :, c].ravel(), nc) for c in (0, 1)])
    vbar = v if fixed else v + 0.5 * J / (rho_p * V)[:, None]
    Ws = np.bincount(fl, np.einsum("pkd,pd->pk", Jp, vbar).ravel(), nc)
    return Jp, J, Fs, Ws


@dataclass
class PicResult(GasHistory):
    """What :func:`solve` returns (arrays in SI units).

    Attributes
    ----------
    t : ndarray (nt,)
        Output times [s].
    W : ndarray (nt, 4, nx, ny)
        Gas primitive fields (rho [kg/m^3], u [m/s], v [m/s], P [Pa]).
    alpha_g : ndarray (nt, nx, ny)
        Gas volume fraction [-] used by the gas at each output.
    x_p, v_p : list of ndarray (N_k, 2)
        Parcel positions [m] and velocities [m/s] at each output.
    momentum : ndarray (nt, 2)
        Total momentum of gas and parcels in the whole Hele-Shaw width [kg m/s].
    gas_mass, parcel_mass : ndarray (nt,)
        Gas mass and parcel mass in the domain [kg] (whole width).
    removed_mass : float
        Parcel mass that left through open sides [kg]; ``n_removed`` their count.
    n_alpha_clip : int
        Cell updates in which alpha_g was clipped at ``alpha_g_min``.
    n_steps, n_substeps : int
        Gas steps and DEM sub-steps.
    budget : list of dict
        :meth:`CoupledStepper.budget` at each output time (kg, J; mass and energy residuals).
    status : int
        0 reached t_end, 1 stopped by the callback, -1 failure (message: where and when).
    message : str
    """

    x_p: list
    v_p: list
    momentum: np.ndarray
    gas_mass: np.ndarray
    parcel_mass: np.ndarray
    removed_mass: float = 0.0
    n_removed: int = 0
    n_alpha_clip: int = 0
    n_substeps: int = 0
    parcels: object = field(default=None, repr=False)
    budget: list = field(default=None, repr=False)


def _NCHUNK():
    """:data:`cavitypde.pic._compiled.NCHUNK` (imported when the loop kernels are in use)."""
    if not _LAZY:
        _load_compiled()
    return _LAZY["NCHUNK"]


#: the compiled side, imported at the first use of the loop kernels (numba's import is slow)
_LAZY = {}


def _load_compiled():
    from cavitypde.pic import _compiled
    from cavitypde.pic._compiled_coupling import step_kernels

    _LAZY.update(NCHUNK=_compiled.NCHUNK, compiled=_compiled, step_kernels=step_kernels)


class CoupledStepper:
    """Gas + parcels, advanced together one gas step at a time (see the module docstring).

    Parameters
    ----------
    gas : GasParams
    parcel_params : ParcelParams
    dem_params : DEMParams
    parcels : Parcels
        Advanced in place.
    W0 : ndarray (4, nx, ny)
        Initial gas primitive state.
    parcel_cfl : float
        At most this fraction of a cell crossed by any parcel per gas step.
    fixed : bool
        Parcels held in place (a fixed bed: drag and contacts act on the gas only, no DEM).
    parcel_walls : list of (axis, position [m], sign), optional
        Further plane walls that only the parcels see (e.g. a gas distributor: the gas flows
        through, the parcels rest on it); the sides of kind ``wall``/``symmetry`` are walls anyway.
    porosity_jump, drag_scheme : str, optional
        The gas's treatment of alpha_g edges (:class:`cavitypde.pic.params.GasParams`), replacing the
        fields of ``gas``; default :data:`COUPLED_SCHEME` (``steady``, ``balanced``, ``series``;
        docs/pic_gas.md).
        With ``steady`` the steady-jump momentum source of the gas is given back to the parcels of
        the face's cells (momentum exact to round-off).
    edge_drag : str, optional
        Drag of the partly filled cells at the edge of a packed region: ``series`` (default) or
        ``local`` (the cell law at the deposited alpha_g everywhere); see :func:`edge_beta`.
    alpha_pack : float
        Gas fraction of the packed bed for ``edge_drag = "series"`` (default 1 - ALPHA_D = 0.4).

    With ``ParcelParams.two_way = False`` the gas sees neither the drag nor the parcels' volume
    (alpha_g = 1 for the gas); the drag law still uses the local deposited alpha_g.
    """

    def __init__(self, gas, parcel_params, dem_params, parcels, W0, parcel_cfl=0.25, fixed=False,
                 parcel_walls=(), *, porosity_jump=None, drag_scheme=None, edge_drag=None,
                 alpha_pack=1.0 - ALPHA_D):
        from dataclasses import replace

        from cavitypde.pic._compiled import particle_threads

        particle_threads()          # a bad CAVITYPDE_THREADS fails here, before anything is computed
        pj = COUPLED_SCHEME["porosity_jump"] if porosity_jump is None else porosity_jump
        ds = COUPLED_SCHEME["drag_scheme"] if drag_scheme is None else drag_scheme
        ed = COUPLED_SCHEME["edge_drag"] if edge_drag is None else edge_drag
        require(ed in EDGE_DRAGS, "edge_drag", "one of " + ", ".join(EDGE_DRAGS), ed)
        require(is_real(alpha_pack) and 0.0 < alpha_pack < 1.0, "alpha_pack",
                "0 < alpha_pack < 1", alpha_pack)
        gas = replace(gas, porosity_jump=pj, drag_scheme=ds)      # validated by GasParams
        self.edge_drag, self.alpha_pack = ed, float(alpha_pack)
        self.gp, self.pp, self.dp = gas, parcel_params, dem_params
        self.p = parcels
        if abs(parcels.rho_p - parcel_params.rho_p) > 1e-12 * parcel_params.rho_p:
            raise CavityInputError(f"parcels.rho_p = {parcels.rho_p!r} differs from ParcelParams.rho_p"
                                   f" = {parcel_params.rho_p!r}: accepted equal")
        require(0.0 < parcel_cfl <= 1.0, "parcel_cfl", "(0, 1]", parcel_cfl)
        self.parcel_cfl = parcel_cfl
        self.fixed = fixed
        self.grid = Grid.from_gas(gas, parcel_params.depth)
        bc = gas.bc
        walls = []
        for side, (axis, pos, sign) in enumerate(((0, gas.x0, 1.0), (0, gas.x0 + gas.lx, -1.0),
                                                  (1, gas.y0, 1.0), (1, gas.y0 + gas.ly, -1.0))):
            if bc[side] in ("wall", "symmetry"):
                walls.append((axis, pos, sign))
        walls.extend((int(a), float(q), float(sg)) for a, q, sg in parcel_walls)
        self.dem = DEM(dem_params, parcels, walls=walls, box=self.grid.box, origin=(gas.x0, gas.y0))
        W0 = np.asarray(W0, float)
        if W0.shape != (4, gas.nx, gas.ny):
            raise CavityInputError(f"W0 has shape {W0.shape}: accepted (4, {gas.nx}, {gas.ny})")
        self.n_alpha_clip = 0
        self._pre = None
        self._open_sides = np.array([b == "open" for b in bc])     # (x low, x high, y low, y high)
        #: the fused loop kernels of :mod:`cavitypde.pic._compiled_coupling` for the numpy work of
        #: :meth:`step`: None (default) when numba is in use (:func:`cavitypde.pic._compiled.use_compiled`),
        #: True always (their plain-Python form without numba), False never (the numpy oracle)
        self.loop_kernels = None
        alpha, up = self._deposit()
        self.gas = GasStepper(gas, alpha_g=self._gas_alpha(alpha), u_p=up)
        self.gas.solid_jump_force = True
        self.gas.nozzling_energy = False
        self.U = conserved(W0, self.gas.alpha, gas.gamma)
        nc = gas.nx * gas.ny
        self.a_gas = np.zeros((2, nc))                 # non-drag gas acceleration, previous step
        # mean contact force of the previous step [N] (at start: the contacts of the initial state)
        self.F_contact = self.dem.forces(0.0)[0] if parcels.n else np.zeros((0, 2))
        self.F_pressure = np.zeros((parcels.n, 2))     # pressure force, previous step [N]
        self.n_substeps = 0
        self.t = 0.0
        self._init_budget()

    # ------------------------------------------------------------------ pieces
    def _deposit(self, K=None):
        """alpha_g (clipped, counted), the deposited solid velocity u_p, and (kept) the stencil,
        alpha_s and the deposited volume; ``K`` the fused loop kernels or None (numpy)."""
        p, g = self.p, self.grid
        pre, self._pre = self._pre, None
        vol = up = None
        same_x = same_v = False
        if pre is not None and pre[0].shape == p.x.shape:
            if K is None:
                same_x = np.array_equal(pre[0], p.x)
            elif len(pre) == 9 and pre[5].shape == p.v.shape:
                same_x, same_v = K["same_kernel"](pre[0], p.x, pre[5], p.v)
            else:
                same_x = K["same_kernel"](pre[0], p.x, p.x[:0], p.x[:0])[0]
        if same_x:
            st, alpha, a_s, n = pre[1:5]
            if same_v:
                vol, mom, up = pre[6:]
        else:
            st = stencil(p.x, g)
            alpha = None
            if K is None:
                alpha, a_s, n = gas_fraction(p.x, p.V, g, self.pp.alpha_g_min, st)
        if K is None:
            vol = deposit(p.x, p.V, g, st)
            mom = deposit(p.x, p.V[:, None] * p.v, g, st)
        elif vol is None:
            nc = g.nx * g.ny
            vol, mom = np.empty(nc), np.empty((2, nc))
            K["deposit_vm_kernel"](st[0], st[1], p.V, p.v, self._scratch("acc3", (_NCHUNK(), nc, 3)), vol,
                                   mom[0], mom[1])
            vol, mom = vol.reshape(g.nx, g.ny), mom.reshape(2, g.nx, g.ny)
            if alpha is None:
                alpha, a_s, n = solid_to_gas_fraction(vol / g.cell_volume, self.pp.alpha_g_min)
        self._a_s = a_s
        self._vol = vol
        self.n_alpha_clip += n
        if up is None:
            up = np.where(vol > 0, mom / np.where(vol > 0, vol, 1.0), 0.0)
        self._st = st
        return alpha, up

    def _kernels(self):
        """The fused loop kernels of :mod:`cavitypde.pic._compiled_coupling` (a dict) or None for
        the numpy formulation, by :attr:`loop_kernels`."""
        if not _LAZY:
            _load_compiled()
        _compiled = _LAZY["compiled"]
        lk = getattr(self, "loop_kernels", None)          # (absent in steppers pickled before it)
        use = _compiled.use_compiled() if lk is None else bool(lk)
        if not use:
            return None
        return _LAZY["step_kernels"](compiled=_compiled.use_compiled())

    def _gas_alpha(self, alpha):
        return alpha if self.pp.two_way else np.ones_like(alpha)

    def restore_contacts(self, bed, keep=None):
        """Take the contact histories of a :class:`cavitypde.pic.packing.Bed` template whose parcels
        these are (same order; ``keep`` the clipping mask, see
        :meth:`cavitypde.pic.packing.Bed.restore_contacts`): friction holds the packing from the
        first step."""
        bed.restore_contacts(self.dem, keep)
        n = self.p.n
        self.F_contact = self.dem.forces(0.0, (np.zeros((n, 2)), np.zeros(n)))[0]
        if self.t == 0.0:
            self._start = self._state_totals()   # the budget starts with the restored springs

    def parcel_accel(self):
        """Non-drag acceleration of each parcel from the previous step [m/s^2], (N, 2)."""
        M = self.p.M[:, None]
        return np.asarray(self.pp.gravity)[None, :] + (self.F_contact + self.F_pressure) / M

    def max_dt(self):
        """Gas CFL step, bounded by ``parcel_cfl`` cells of parcel travel [s]."""
        dt = self.gas.max_dt(self.U)
        if self.p.n and not self.fixed:
            vmax = float(np.max(np.abs(self.p.v), initial=0.0))
            if vmax > 0:
                dt = min(dt, self.parcel_cfl * min(self.grid.dx, self.grid.dy) / vmax)
        return dt

    def totals(self):
        """(momentum (2,) [kg m/s], gas mass [kg], parcel mass [kg]) in the whole width."""
        a = self.grid.dx * self.grid.dy * self.grid.depth
        gas_mom = self.U[1:3].sum(axis=(1, 2)) * a
        return gas_mom + self.p.momentum(), float(self.U[0].sum() * a), float(self.p.M.sum())

    # ------------------------------------------------------------------ the step
    def step(self, dt):
        """Advance gas and parcels by ``dt`` [s]; returns None or a description of a non-finite state.

        The numpy work of the step (cell drag, pair arrays, forces, energy corrections, deposits)
        runs in the fused loop kernels of :mod:`cavitypde.pic._compiled_coupling` when numba is in
        use (:attr:`loop_kernels`), else in the numpy formulation below, their oracle."""
        gp, pp, p, g = self.gp, self.pp, self.p, self.grid
        K = self._kernels()
        if K is not None:
            _LAZY["compiled"].apply_threads()
        alpha, up = self._deposit(K)
        idx, wt = self._st
        if self.pp.two_way:
            self.gas.set_coupling(alpha_g=alpha, u_p=up)
        if K is None:
            W = self.gas.primitive(self.U)
        else:
            W = np.empty_like(self.U)
            K["primitive_kernel"](self.U, self.gas.alpha, float(gp.gamma), W)
        n = p.n
        Vc = g.cell_volume
        f_d = q_d = None
        J = np.zeros((n, 2)) if K is None or not n else None
        Jp = vbar = None
        a_s = self._a_s
        if n:
            if K is None:
                m_c = (self.U[0] * Vc).ravel()
                per = self._cell_drag(alpha, a_s, W, up)
                a_p = self.parcel_accel() if not self.fixed else np.zeros((n, 2))
                Jp, J, Fs, Ws = exchange_pairs(wt, idx, p.V, per, pp.rho_p, m_c, W[1:3].reshape(2, -1),
                                               p.v, self.a_gas, a_p, dt, pp.two_way, self.fixed)
                vbar = p.v if self.fixed else p.v + 0.5 * J / p.M[:, None]
            else:
                Jp, J, vbar, Fs, Ws, f_d, q_d = self._exchange_loops(K, alpha, a_s, W, up, dt)
            if pp.two_way and K is None:
                f_d = -Fs.reshape(2, gp.nx, gp.ny) / (Vc * dt)
                q_d = -Ws.reshape(gp.nx, gp.ny) / (Vc * dt)
        self.gas.set_coupling(u_p=up if pp.two_way else None, f_d=f_d, q_d=q_d)
        Un = self.gas.step(self.U, dt, self.t)
        if K is not None:
            a_gas, u_mean = np.empty((2, gp.nx * gp.ny)), np.empty((2, gp.nx * gp.ny))
            bad = K["after_gas_kernel"](self.U, Un, W, f_d if f_d is not None else np.zeros((2, 1, 1)),
                                        f_d is not None, float(dt), a_gas, u_mean)
            if bad >= 0:
                return f"gas cell ({bad // gp.ny}, {bad % gp.ny})"
            self.a_gas = a_gas
        else:
            if not np.all(np.isfinite(Un)):
                bad = np.argwhere(~np.all(np.isfinite(Un), axis=0))[0]
                return f"gas cell ({bad[0]}, {bad[1]})"
            # non-drag gas acceleration of this step (for the next exchange)
            dm = (Un[1:3] - self.U[1:3]) / dt
            if f_d is not None:
                dm = dm - f_d
            self.a_gas = (dm / Un[0]).reshape(2, -1)
            u_mean = 0.5 * (W[1:3] + Un[1:3] / Un[0]).reshape(2, -1)     # the velocities of primitive(Un)
        self.U = Un
        v_step = p.v                                 # mean parcel velocity over the step
        heat = None
        if n and not self.fixed:
            P_step = self.gas.P_step
            E = self.gas.E_step if pp.two_way else None
            x_old = p.x.copy() if K is None else None
            if K is None:
                Fp, force, P_old, fmax = self._forces_numpy(P_step, E, J, dt)
            else:
                Fp, force, P_old, fmax = self._forces_loops(K, P_step, E, J, dt)
            h = self.dem.dt_max()
            ns = max(1, math.ceil(dt / h - 1e-9))
            if ns > 1:
                fmax = float(np.max(np.abs(force), initial=0.0)) if fmax is None else fmax
                vmax = float(np.max(np.abs(p.v), initial=0.0)) + fmax / p.M.min() * dt
                vmax += float(np.hypot(*pp.gravity)) * dt
                if self.dem.contact_free(2.0 * vmax * dt):
                    ns = 1                       # no contact possible: the constant forces are exact

            hs = dt / ns
            v0 = None
            if ns == 1:                          # the loop below with one pass, without its sums
                v0 = p.v.copy()
                self.dem.substep(hs, force, pp.gravity)
                # (the loop kernels take (v0 + v)/2 in their pass)
                v_step = (v0 + p.v) / 2.0 if K is None else None
                self.F_contact = self.dem.F          # (the DEM makes a new array every sub-step)
            else:
                Fc = np.zeros((n, 2))
                vsum = np.zeros((n, 2))
                for _ in range(ns):
                    v0 = p.v.copy()
                    self.dem.substep(hs, force, pp.gravity)
                    vsum += v0 + p.v
                    Fc += self.dem.F
                # the trapezoidal mean velocity of the Verlet sub-steps: the work of a constant force
                # F over the step is exactly F . v_step dt
                v_step = vsum / (2.0 * ns)
                self.F_contact = Fc / ns
            self.n_substeps += ns
            self.F_pressure = Fp
            # (before the post-DEM pass: its stencil of a non-finite position has no cells)
            if K is not None:
                if getattr(self, "_open_sides", None) is None:      # (steppers pickled before it)
                    self._open_sides = np.array([b == "open" for b in gp.bc])
                j, n_out = K["check_parcels_kernel"](p.x, p.v, self._open_sides, float(gp.x0),
                                                     float(gp.x0 + gp.lx), float(gp.y0), float(gp.y0 + gp.ly))
                if j >= 0:
                    return f"parcel {j}"
            elif not (np.all(np.isfinite(p.x)) and np.all(np.isfinite(p.v))):
                bad = ~np.all(np.isfinite(p.v), axis=1) | ~np.all(np.isfinite(p.x), axis=1)
                j = int(np.argwhere(bad)[0, 0])
                return f"parcel {j}"
            if K is None:
                heat = self._post_numpy(Jp, vbar, v_step, Fp, P_step, P_old, x_old, u_mean, dt)
            else:
                heat = self._post_loops(K, Jp, vbar, v_step, Fp, P_step, P_old, u_mean, dt, v0)
        if Jp is not None:
            # drag dissipation (information): work of the gas on the pairs less that on the parcels
            if heat is None:
                rel = np.moveaxis(u_mean[:, idx], 0, -1) - v_step[:, None, :]
                heat = float(np.sum(Jp * rel))
            self._bud["drag_heat"] += heat
        if n and not self.fixed and (K is None or n_out):
            self._remove_outside()
        self.t += dt
        return None

    # -------------------------------------------------------- the step's numpy work (the oracle)
    def _cell_drag(self, alpha, a_s, W, up):
        """The cell drag per solid volume beta/alpha_s [kg m^-3 s^-1] (nc,): the cell drag law at
        the cell's alpha_g, density and slip against the mean solid velocity u_p (shared among the
        parcels by their deposited volume), with the series drag of the edge cells."""
        pp = self.pp
        slip = np.hypot(W[1] - up[0], W[2] - up[1])
        beta = drag_law.blended_beta(alpha, W[0], slip, pp.d_p, pp.mu_g)
        if self.edge_drag == "series":
            beta = edge_beta(beta, alpha, a_s, W[0], slip, pp.d_p, pp.mu_g, self.alpha_pack, self.gp.bc)
        return np.where(a_s > 0, beta / np.where(a_s > 0, a_s, 1.0), 0.0).ravel()

    def _forces_numpy(self, P_step, E, J, dt):
        """The pressure force -V grad P_step (and the steady-jump force) on the parcels, the DEM's
        constant force (with the drag impulse J spread over dt) and P~ at the parcels (numpy):
        (Fp, force, P_old, None)."""
        pp, p, g = self.pp, self.p, self.grid
        gradP = pressure_gradient(P_step, g)
        Fp = -p.V[:, None] * interpolate(gradP, p.x, g, self._st) if pp.pressure_force else \
            np.zeros((p.n, 2))
        if E is not None:
            # the steady-jump source of the gas, given back to the solids of the face's cells
            # by their deposited volume (gas._solid_side): sum over the parcels = -sum(E V_cell)
            a_s = self._a_s
            perE = np.where(a_s > 0, 1.0 / np.where(a_s > 0, a_s, 1.0), 0.0)
            FD = -p.V[:, None] * interpolate(E * perE, p.x, g, self._st)
            Fp = Fp + FD
        P_old = interpolate(P_step, p.x, g, self._st)
        return Fp, Fp + J / dt, P_old, None

    def _post_numpy(self, Jp, vbar, v_step, Fp, P_step, P_old, x_old, u_mean, dt):
        """The energy work after the DEM sub-cycle (numpy); returns the drag heat [J] of the step."""
        gp, pp, p, g = self.gp, self.pp, self.p, self.grid
        Vc, nc = g.cell_volume, gp.nx * gp.ny
        idx = self._st[0]
        fl = idx.ravel()
        self._bud["pressure_work"] += float(np.sum(Fp * v_step)) * dt
        self._bud["pressure_work_gross"] += float(np.sum(np.abs(np.einsum("pd,pd->p", Fp, v_step)))) * dt
        self._bud["gravity_work"] += float(np.sum(p.M[:, None] * np.asarray(pp.gravity) * v_step)) * dt
        if pp.two_way:
            # exact energy exchange of the drag: the gas gave -J . v_bar with the predicted
            # mean velocity v + J/(2M); the parcels received J . v_step
            dv = v_step - vbar
            corr = -np.bincount(fl, np.einsum("pkd,pd->pk", Jp, dv).ravel(), nc)
            self.U[3] += corr.reshape(gp.nx, gp.ny) / Vc
            self._bud["drag_energy_correction"] += float(np.sum(corr))
        # the compression work of the parcels' move on the gas, -P_step (alpha_new - alpha_old)
        # (eq. 2.3's P grad(alpha) . u_p is the advective part of -P d(alpha)/dt), made the exact
        # counterpart of the pressure work on each parcel, docs/pic_gas.md "Budgets"
        st_new = stencil(p.x, g)
        a_new, as_new, nclip = gas_fraction(p.x, p.V, g, pp.alpha_g_min, st_new)
        self._pre = (p.x.copy(), st_new, a_new, as_new, nclip)
        if pp.two_way:
            work = -P_step * (a_new - self.gas.alpha) * Vc            # [J] per cell
            # per parcel: the gas's compression work sum_c P_c (S_jc(x_new) - S_jc(x_old)) V_j
            # = V_j (P~(x_new) - P~(x_old)) (P~ the kernel interpolant) differs from the work
            # -F_j . v_step dt the parcel received by a grid-scale amount: put the difference
            # where the parcel was, so that the gas gives exactly what the parcel gains
            Wp = np.einsum("pd,pd->p", Fp, v_step) * dt
            c = -Wp - p.V * (interpolate(P_step, p.x, g, st_new) - P_old)
            work += deposit(x_old, c, g, self._st)
            self.U[3] += work / Vc
            self._bud["compression_work"] += float(np.sum(work))
            self._bud["compression_correction"] += float(np.sum(np.abs(c)))
            self._bud["compression_gross"] += float(np.sum(np.abs(work)))
        rel = np.moveaxis(u_mean[:, idx], 0, -1) - v_step[:, None, :]
        return float(np.sum(Jp * rel))

    # -------------------------------------------------------- the same by the fused loop kernels
    def __getstate__(self):
        """Pickled without the loop kernels' scratch arrays (a checkpoint does not carry them)."""
        d = self.__dict__.copy()
        d.pop("_scr", None)
        return d

    def _scratch(self, name, shape):
        """A float scratch array of ``shape`` kept between steps (its contents are not kept: every
        kernel that takes one writes it before it reads it)."""
        d = getattr(self, "_scr", None)                  # (absent in steppers pickled before it)
        if d is None:
            d = self._scr = {}
        a = d.get(name)
        if a is None or a.shape != shape:
            a = d[name] = np.empty(shape)
        return a

    def _flags(self):
        gp = self.gp
        return gp.nx, gp.ny, gp.bc[0] == "periodic", gp.bc[2] == "periodic"

    def _exchange_loops(self, K, alpha, a_s, W, up, dt):
        """:meth:`_cell_drag`, :meth:`parcel_accel` and :func:`exchange_pairs` by the loop kernels:
        (Jp, J, v_bar, Fs, Ws, f_d, q_d) (the gas's sources f_d (2, nx, ny), q_d (nx, ny) with
        ``two_way``, else None)."""
        pp, p = self.pp, self.p
        nx, ny, px, py = self._flags()
        nc, n = nx * ny, p.n
        c = np.ascontiguousarray
        per = np.empty(nc)
        upf = c(up).reshape(2, nc)
        K["cell_drag_kernel"](c(alpha).reshape(nc), c(a_s).reshape(nc), c(W[0]).reshape(nc),
                              c(W[1]).reshape(nc), c(W[2]).reshape(nc), upf[0], upf[1], float(pp.d_p),
                              float(pp.mu_g), self.edge_drag == "series", self.alpha_pack, nx, ny, px, py,
                              per)
        idx, wt = self._st
        # (used within the step only: kept between steps)
        Jp, J = self._scratch("Jp", (n, idx.shape[1], 2)), self._scratch("J", (n, 2))
        vbar, Fs, Ws = self._scratch("vbar", (n, 2)), self._scratch("Fs", (2, nc)), self._scratch("Ws", (nc,))
        g = pp.gravity
        ag = c(self.a_gas)
        # (new arrays: the gas keeps them; empty ones one-way, where the kernel writes none)
        f_d, q_d = (np.empty((2, nx, ny)), np.empty((nx, ny))) if pp.two_way else (np.empty((2, 0, 0)),
                                                                                  np.empty((0, 0)))
        K["exchange_step_kernel"](idx, wt, p.V, p.M, per, c(self._vol).reshape(nc), float(pp.rho_p),
                                  c(self.U[0]).reshape(nc), float(self.grid.cell_volume), c(W[1]).reshape(nc),
                                  c(W[2]).reshape(nc), p.v, ag[0], ag[1],
                                  c(self.F_contact, float), c(self.F_pressure, float), float(g[0]),
                                  float(g[1]), float(dt), bool(pp.two_way), bool(self.fixed),
                                  self._scratch("cells8", (nc, 8)), self._scratch("acc4", (_NCHUNK(), nc, 4)),
                                  Jp, J, vbar, Fs, Ws, f_d.reshape(2, -1), q_d.reshape(-1))
        if not pp.two_way:
            f_d = q_d = None
        return Jp, J, vbar, Fs, Ws, f_d, q_d

    def _forces_loops(self, K, P_step, E, J, dt):
        """:meth:`_forces_numpy` by the loop kernel: (Fp, force, P_old, max |force component|)."""
        pp, p, g = self.pp, self.p, self.grid
        nx, ny, px, py = self._flags()
        nc, n = nx * ny, p.n
        c = np.ascontiguousarray
        Pf = c(P_step, float).reshape(nc)
        Ef = c(E, float).reshape(2, nc) if E is not None else np.zeros((2, 1))
        Fp = np.empty((n, 2))                    # (kept as F_pressure)
        force, P_old = self._scratch("force", (n, 2)), self._scratch("P_old", (n,))
        idx, wt = self._st
        fmax = K["forces_kernel"](idx, wt, p.V, Pf, nx, ny, float(g.dx), float(g.dy), px, py, Ef[0], Ef[1],
                                  c(self._a_s).reshape(nc), J, float(dt), bool(pp.pressure_force),
                                  E is not None, self._scratch("gP", (2, nc)),
                                  self._scratch("cells8", (nc, 8)), Fp, force, P_old)
        return Fp, force, P_old, float(fmax)

    def _post_loops(self, K, Jp, vbar, v_step, Fp, P_step, P_old, u_mean, dt, v0=None):
        """:meth:`_post_numpy` by the loop kernel: one pass over the parcels (``v_step`` None: the
        mean velocity (v0 + v)/2 of one sub-step from ``v0``, made in the pass)."""
        gp, pp, p, g = self.gp, self.pp, self.p, self.grid
        nx, ny, px, py = self._flags()
        nc, n = nx * ny, p.n
        Vc = g.cell_volume
        c = np.ascontiguousarray
        idx, wt = self._st
        idx_new, wt_new = np.empty((n, idx.shape[1]), np.intp), np.empty((n, idx.shape[1]))
        vol_new, mom_new, dep_c, corr = np.empty(nc), np.empty((2, nc)), np.empty(nc), np.empty(nc)
        sums = np.zeros(9)
        x_keep, v_keep, up_new = np.empty((n, 2)), np.empty((n, 2)), np.empty((2, nc))
        a_new, as_new = np.empty((nx, ny)), np.empty((nx, ny))
        if not self.U.flags.c_contiguous:
            self.U = np.ascontiguousarray(self.U)
        gr = pp.gravity
        um = c(u_mean)
        K["post_kernel"](p.x, float(g.x0), float(g.y0), float(g.dx), float(g.dy), nx, ny, px, py, p.V, p.M,
                         p.v, c(P_step, float).reshape(nc), idx, wt, Jp, v0 if v_step is None else v_step,
                         vbar, um[0], um[1], Fp,
                         P_old, float(gr[0]), float(gr[1]), float(dt), bool(pp.two_way),
                         self._scratch("cells4", (nc, 4)), self._scratch("acc8", (_NCHUNK(), nc, 8)), idx_new,
                         wt_new, vol_new, mom_new, dep_c, corr, sums, x_keep, v_keep, v_step is None,
                         v0 if v_step is None else v_step, up_new, float(Vc), float(pp.alpha_g_min),
                         c(self.gas.alpha, float).reshape(nc), self.U[3].reshape(nc), a_new.reshape(nc),
                         as_new.reshape(nc))
        self._bud["pressure_work"] += float(sums[0]) * dt
        self._bud["pressure_work_gross"] += float(sums[1]) * dt
        self._bud["gravity_work"] += float(sums[2]) * dt
        # with the deposits of volume and momentum of the next step if nothing moves in between
        self._pre = (x_keep, (idx_new, wt_new), a_new, as_new, int(sums[8]), v_keep,
                     vol_new.reshape(nx, ny), mom_new.reshape(2, nx, ny), up_new.reshape(2, nx, ny))
        if pp.two_way:      # (the gas energy U[3] corrected in the kernel)
            self._bud["drag_energy_correction"] += float(sums[5])
            self._bud["compression_work"] += float(sums[6])
            self._bud["compression_correction"] += float(sums[4])
            self._bud["compression_gross"] += float(sums[7])
        return float(sums[3])

    # ------------------------------------------------------------------ budget
    def _init_budget(self):
        self._bud = {k: 0.0 for k in ("pressure_work", "gravity_work", "drag_energy_correction",
                                      "drag_heat", "removed_parcel_energy", "compression_work",
                                      "compression_correction", "compression_gross",
                                      "pressure_work_gross")}
        self._start = self._state_totals()

    def _state_totals(self):
        a = self.grid.dx * self.grid.dy * self.grid.depth
        elastic = self.dem.elastic_energy() if hasattr(self.dem, "elastic_energy") else math.nan
        dissipated = getattr(self.dem, "dissipated", math.nan)
        return {"gas_mass": float(self.U[0].sum() * a), "gas_energy": float(self.U[3].sum() * a),
                "parcel_kinetic": self.p.kinetic_energy(), "parcel_mass": float(self.p.M.sum()),
                "contact_elastic": float(elastic), "contact_dissipated": float(dissipated),
                "removed_parcel_mass": float(self.p.removed_mass)}

    def budget(self):
        """Mass and energy budget of the run since the stepper was built, in the whole Hele-Shaw
        width d (like :meth:`totals`): kg and J (dict of floats).

        State: ``gas_mass``, ``gas_energy`` (internal + kinetic), ``parcel_mass``,
        ``parcel_kinetic`` (translation + rotation), ``contact_elastic`` (stored spring energy,
        ``DEM.elastic_energy()``); counters since the start: ``injected_mass``,
        ``injected_energy``, ``outflow_mass``, ``outflow_energy`` (enthalpy + kinetic flux through
        the open sides: the work against P0 is in it), ``contact_dissipated`` (``DEM.dissipated``),
        ``removed_parcel_mass``, ``removed_parcel_energy`` (kinetic energy of the parcels removed at
        open sides), ``floor_mass``, ``floor_energy`` (added by the gas's positivity floors, 0
        unless counted in the result), ``gravity_work``; information: ``drag_heat`` (the drag
        dissipation, inside gas_energy), ``pressure_work`` (work of the pressure force on the
        parcels), ``exchange_energy`` (energy the gas received from the particle phase).
        Residuals (``*_0`` the values at the start):

            mass_residual = gas_mass - gas_mass_0 - injected_mass + outflow_mass - floor_mass
            parcel_mass_residual = parcel_mass + removed_parcel_mass - parcel_mass_0
            energy_residual = injected_energy + floor_energy + gravity_work
                - (delta gas_energy + delta parcel_kinetic + delta contact_elastic)
                - contact_dissipated - outflow_energy - removed_parcel_energy

        The mass residuals are round-off.  Every exchange of the coupling is exact in energy (drag,
        pressure force, steady-jump force: what the gas gives is what the parcels gain), so
        without contacts the energy residual is round-off too; with contacts it is the DEM's
        integration error of the spring work (second order in the sub-step), docs/pic_gas.md
        "Budgets".  With ``ParcelParams.two_way = False`` the gas is a reservoir: the work of the
        drag and pressure on the parcels is not taken from it and shows in the energy residual.
        """
        s0, s1 = self._start, self._state_totals()
        d = self.grid.depth
        gb = self.gas.budget
        b = {k: v * d for k, v in gb.items()}
        b["exchange_energy"] += self._bud["drag_energy_correction"] + self._bud["compression_work"]
        out = {"gas_mass": s1["gas_mass"], "gas_energy": s1["gas_energy"],
               "parcel_mass": s1["parcel_mass"], "parcel_kinetic": s1["parcel_kinetic"],
               "contact_elastic": s1["contact_elastic"],
               "contact_dissipated": s1["contact_dissipated"] - s0["contact_dissipated"],
               "removed_parcel_mass": s1["removed_parcel_mass"] - s0["removed_parcel_mass"],
               **b, **{k: v for k, v in self._bud.items() if k != "drag_energy_correction"}}
        out["mass_residual"] = (s1["gas_mass"] - s0["gas_mass"] - b["injected_mass"]
                                + b["outflow_mass"] - b["floor_mass"])
        out["parcel_mass_residual"] = (s1["parcel_mass"] + out["removed_parcel_mass"]
                                       - s0["parcel_mass"])
        out["energy_residual"] = (b["injected_energy"] + b["floor_energy"] + out["gravity_work"]
                                  - (s1["gas_energy"] - s0["gas_energy"])
                                  - (s1["parcel_kinetic"] - s0["parcel_kinetic"])
                                  - (s1["contact_elastic"] - s0["contact_elastic"])
                                  - out["contact_dissipated"] - b["outflow_energy"]
                                  - out["removed_parcel_energy"])
        return out

    def _remove_outside(self):
        gp, p = self.gp, self.p
        keep = np.ones(p.n, bool)
        for side, (axis, lo, hi) in enumerate(((0, gp.x0, None), (0, None, gp.x0 + gp.lx),
                                               (1, gp.y0, None), (1, None, gp.y0 + gp.ly))):
            if gp.bc[side] != "open":
                continue
            if lo is not None:
                keep &= p.x[:, axis] >= lo
            else:
                keep &= p.x[:, axis] <= hi
        if not np.all(keep):
            gone = ~keep
            self._bud["removed_parcel_energy"] += float(
                0.5 * np.sum(p.M[gone] * np.einsum("ij,ij->i", p.v[gone], p.v[gone]))
                + 0.5 * np.sum(p.I[gone] * p.w[gone] ** 2))
            p.keep(keep)
            self.dem.remove(keep)
            self.F_contact, self.F_pressure = self.F_contact[keep], self.F_pressure[keep]


def solve(stepper, t_end, *, t_eval=None, callback=None, progress=None, max_steps=None,
          max_dt=math.inf):
    """Advance a :class:`CoupledStepper` to ``t_end`` [s] on :func:`cavitypde.pic.driver.march`.

    ``callback(stepper, t) -> bool`` after every step (True stops, status 1).  The step budget is the
    gas parameters' ``max_steps`` unless given; ``max_dt`` [s] bounds every step.  Returns
    :class:`PicResult`.
    """
    from cavitypde.pic.driver import march

    require(t_end >= 0 and math.isfinite(t_end), "t_end", "a finite time >= 0 [s]", t_end)
    st = stepper
    out = {k: [] for k in ("t", "W", "alpha", "x", "v", "mom", "mg", "mp", "budget")}

    def record(t):
        out["t"].append(t)
        out["W"].append(st.gas.primitive(st.U))
        out["alpha"].append(st.gas.alpha.copy())
        out["x"].append(st.p.x.copy())
        out["v"].append(st.p.v.copy())
        mom, mg, mp = st.totals()
        out["mom"].append(mom)
        out["mg"].append(mg)
        out["mp"].append(mp)
        out["budget"].append(st.budget())

    cb = None if callback is None else (lambda t: callback(st, t))
    gp = st.gp
    cuts = (gp.t_inj,) if gp.Q_E > 0 else ()
    res = march(lambda t: st.max_dt(), lambda dt, t: st.step(dt), record, t_end, t_eval=t_eval,
                cuts=cuts, max_steps=gp.max_steps if max_steps is None else max_steps, callback=cb,
                dt_cap=max_dt,
                progress=progress, where="pic.coupling.solve", t0=st.t)
    nx, ny = gp.nx, gp.ny
    msg = res.message
    if res.status == 0 and st.n_alpha_clip:
        msg += f" (alpha_g clipped at {st.pp.alpha_g_min} in {st.n_alpha_clip} cell updates)"
    return PicResult(t=np.array(out["t"]), W=np.array(out["W"]).reshape(-1, 4, nx, ny),
                     alpha_g=np.array(out["alpha"]).reshape(-1, nx, ny), x_p=out["x"], v_p=out["v"],
                     momentum=np.array(out["mom"]).reshape(-1, 2), gas_mass=np.array(out["mg"]),
                     parcel_mass=np.array(out["mp"]), removed_mass=st.p.removed_mass,
                     n_removed=st.p.n_removed, n_alpha_clip=st.n_alpha_clip, n_steps=res.n_steps,
                     n_substeps=st.n_substeps, n_floor_rho=st.gas.n_floor_rho,
                     n_floor_p=st.gas.n_floor_p, status=res.status, message=msg, parcels=st.p,
                     budget=out["budget"])
