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
dissipation heats it (q_d = f_d . u_p of eq. 2.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cavitypde.checks import require
from cavitypde.errors import CavityInputError
from cavitypde.pic import drag as drag_law
from cavitypde.pic.dem import DEM
from cavitypde.pic.gas import GasHistory, GasStepper, conserved
from cavitypde.pic.mapping import (Grid, deposit, gas_fraction, interpolate,  # noqa: F401
                                   pressure_gradient, stencil)
from cavitypde.pic.parcels import ALPHA_D

__all__ = ["drag_exchange", "edge_beta", "CoupledStepper", "PicResult", "solve", "COUPLED_SCHEME",
           "EDGE_DRAGS"]

#: the coupled stepper's treatment of alpha_g edges (docs/pic.md, "Edges of a parcel bed")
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
        fields of ``gas``; default :data:`COUPLED_SCHEME` (``steady``, ``balanced``; docs/pic.md).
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

        pj = COUPLED_SCHEME["porosity_jump"] if porosity_jump is None else porosity_jump
        ds = COUPLED_SCHEME["drag_scheme"] if drag_scheme is None else drag_scheme
        ed = COUPLED_SCHEME["edge_drag"] if edge_drag is None else edge_drag
        require(ed in EDGE_DRAGS, "edge_drag", "one of " + ", ".join(EDGE_DRAGS), ed)
        require(isinstance(alpha_pack, (int, float)) and 0.0 < alpha_pack < 1.0, "alpha_pack",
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
        alpha, up = self._deposit()
        self.gas = GasStepper(gas, alpha_g=self._gas_alpha(alpha), u_p=up)
        self.gas.solid_jump_force = True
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
    def _deposit(self):
        p, g = self.p, self.grid
        st = stencil(p.x, g)
        alpha, a_s, n = gas_fraction(p.x, p.V, g, self.pp.alpha_g_min, st)
        self._a_s = a_s
        self.n_alpha_clip += n
        vol = deposit(p.x, p.V, g, st)
        mom = deposit(p.x, p.V[:, None] * p.v, g, st)
        up = np.where(vol > 0, mom / np.where(vol > 0, vol, 1.0), 0.0)
        self._st = st
        return alpha, up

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
        """Advance gas and parcels by ``dt`` [s]; returns None or a description of a non-finite state."""
        gp, pp, p, g = self.gp, self.pp, self.p, self.grid
        alpha, up = self._deposit()
        idx, wt = self._st
        if self.pp.two_way:
            self.gas.set_coupling(alpha_g=alpha, u_p=up)
        W = self.gas.primitive(self.U)
        n, nc = p.n, gp.nx * gp.ny
        Vc = g.cell_volume
        f_d = q_d = None
        J = np.zeros((n, 2))
        Jp = None
        a_s = self._a_s
        if n:
            # the cell drag law at the cell's alpha_g, density and slip against the mean solid
            # velocity u_p, shared among the parcels by their deposited volume
            slip = np.hypot(W[1] - up[0], W[2] - up[1])
            beta = drag_law.blended_beta(alpha, W[0], slip, pp.d_p, pp.mu_g)
            if self.edge_drag == "series":
                beta = edge_beta(beta, alpha, a_s, W[0], slip, pp.d_p, pp.mu_g, self.alpha_pack, gp.bc)
            per = np.where(a_s > 0, beta / np.where(a_s > 0, a_s, 1.0), 0.0).ravel()   # [kg m^-3 s^-1]
            k = wt * p.V[:, None] * per[idx]                    # pair drag per slip [kg/s]
            fl = idx.ravel()
            K_c = np.bincount(fl, k.ravel(), nc)
            rate_p = per[idx] / pp.rho_p                        # k/(S M) [1/s]
            m_c = (self.U[0] * Vc).ravel()
            if self.fixed:
                rate_p = np.zeros_like(rate_p)
            a_p = self.parcel_accel() if not self.fixed else np.zeros((n, 2))
            a_rel = np.moveaxis(self.a_gas[:, idx], 0, -1) - a_p[:, None, :]
            two_way = pp.two_way
            from cavitypde.pic import _compiled

            kern = _compiled.drag_exchange_loop if _compiled.use_compiled() else drag_exchange
            Jp = kern(k, rate_p, idx, W[1:3].reshape(2, -1), p.v, m_c, K_c, dt, a_rel, two_way)
            J = Jp.sum(axis=1)
            if two_way:
                f_d = np.empty((2, gp.nx, gp.ny))
                for c in (0, 1):
                    f_d[c] = -np.bincount(fl, Jp[:, :, c].ravel(), nc).reshape(gp.nx, gp.ny)
                f_d /= Vc * dt
                vbar = p.v if self.fixed else p.v + 0.5 * J / p.M[:, None]
                work = np.einsum("pkd,pd->pk", Jp, vbar)
                q_d = -np.bincount(fl, work.ravel(), nc).reshape(gp.nx, gp.ny) / (Vc * dt)
        self.gas.set_coupling(u_p=up if pp.two_way else None, f_d=f_d, q_d=q_d)
        Un = self.gas.step(self.U, dt, self.t)
        if not np.all(np.isfinite(Un)):
            bad = np.argwhere(~np.all(np.isfinite(Un), axis=0))[0]
            return f"gas cell ({bad[0]}, {bad[1]})"
        # non-drag gas acceleration of this step (for the next exchange)
        dm = (Un[1:3] - self.U[1:3]) / dt
        if f_d is not None:
            dm = dm - f_d
        self.a_gas = (dm / Un[0]).reshape(2, -1)
        u_mean = 0.5 * (W[1:3] + self.gas.primitive(Un)[1:3]).reshape(2, -1)
        self.U = Un
        v_step = p.v.copy()                          # mean parcel velocity over the step
        if n and not self.fixed:
            gradP = pressure_gradient(self.gas.P_step, g)
            Fp = -p.V[:, None] * interpolate(gradP, p.x, g, self._st) if pp.pressure_force else \
                np.zeros((n, 2))
            E = self.gas.E_step if pp.two_way else None
            if E is not None:
                # the steady-jump source of the gas, given back to the solids of the face's cells
                # by their deposited volume (gas._solid_side): sum over the parcels = -sum(E V_cell)
                perE = np.where(a_s > 0, 1.0 / np.where(a_s > 0, a_s, 1.0), 0.0)
                Fp = Fp - p.V[:, None] * interpolate(E * perE, p.x, g, self._st)
            force = Fp + J / dt
            h = self.dem.dt_max()
            ns = max(1, math.ceil(dt / h - 1e-9))
            vmax = float(np.max(np.abs(p.v), initial=0.0)) + float(np.max(np.abs(force), initial=0.0)
                                                                  / p.M.min()) * dt
            vmax += float(np.hypot(*pp.gravity)) * dt
            if ns > 1 and self.dem.contact_free(2.0 * vmax * dt):
                ns = 1                           # no contact possible: the constant forces are exact

            hs = dt / ns
            Fc = np.zeros((n, 2))
            vsum = np.zeros((n, 2))
            for _ in range(ns):
                v0 = p.v.copy()
                self.dem.substep(hs, force, pp.gravity)
                vsum += v0 + p.v
                Fc += self.dem.F
            # the trapezoidal mean velocity of the Verlet sub-steps: the work of a constant force F
            # over the step is exactly F . v_step dt
            v_step = vsum / (2.0 * ns)
            self.n_substeps += ns
            self.F_contact = Fc / ns
            self.F_pressure = Fp
            self._bud["pressure_work"] += float(np.sum(Fp * v_step)) * dt
            self._bud["gravity_work"] += float(np.sum(p.M[:, None] * np.asarray(pp.gravity) * v_step)) * dt
            if Jp is not None and pp.two_way:
                # exact energy exchange of the drag: the gas gave -J . v_bar with the predicted
                # mean velocity v + J/(2M); the parcels received J . v_step
                dv = v_step - vbar
                corr = -np.bincount(fl, np.einsum("pkd,pd->pk", Jp, dv).ravel(), nc)
                self.U[3] += corr.reshape(gp.nx, gp.ny) / Vc
                self._bud["drag_energy_correction"] += float(np.sum(corr))
            if not (np.all(np.isfinite(p.x)) and np.all(np.isfinite(p.v))):
                bad = ~np.all(np.isfinite(p.v), axis=1) | ~np.all(np.isfinite(p.x), axis=1)
                j = int(np.argwhere(bad)[0, 0])
                return f"parcel {j}"
        if Jp is not None:
            # drag dissipation (information): work of the gas on the pairs less that on the parcels
            rel = np.moveaxis(u_mean[:, idx], 0, -1) - v_step[:, None, :]
            self._bud["drag_heat"] += float(np.sum(Jp * rel))
        if n and not self.fixed:
            self._remove_outside()
        self.t += dt
        return None

    # ------------------------------------------------------------------ budget
    def _init_budget(self):
        self._bud = {k: 0.0 for k in ("pressure_work", "gravity_work", "drag_energy_correction",
                                      "drag_heat", "removed_parcel_energy")}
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

        The mass residuals are round-off; the energy residual is the discretisation error of the
        pressure coupling (docs/pic.md, "Budgets").
        """
        s0, s1 = self._start, self._state_totals()
        d = self.grid.depth
        gb = self.gas.budget
        b = {k: v * d for k, v in gb.items()}
        b["exchange_energy"] += self._bud["drag_energy_correction"]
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
    out = {k: [] for k in ("t", "W", "alpha", "x", "v", "mom", "mg", "mp")}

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
                     n_floor_p=st.gas.n_floor_p, status=res.status, message=msg, parcels=st.p)
