r"""The paper's cavity set-ups on the particle solver (section 2.2) and the run object.

:func:`setup_case` turns a case's :class:`cavitypde.params.Params` into a frozen :class:`PicSetup`
(gas grid and injection, parcels, DEM, bed template, output times); :class:`CavityRun` builds the bed
and the :class:`cavitypde.pic.coupling.CoupledStepper`, advances it in resumable chunks
(:meth:`CavityRun.advance`), measures the cavity (:mod:`cavitypde.pic.measure`) and returns a
:class:`PicCavityResult` with the closed model's ``timeseries.csv`` / ``outline.csv`` columns.

Set-ups (section 2.2, SPEC.md)
------------------------------
* **symmetric**: a granular disk of radius R_m0 clipped from the settled template
  (:func:`cavitypde.pic.packing.clip_disk`), centred on the injection point in the middle of a square
  domain, all four sides open to the ambient (P0, rho_g0).
* **buried**: the injection point 0.3 m above the bottom in the paper preset (the paper's (0.8 m,
  0.3 m)), :func:`buried_depth` of the case in the default preset, the bed surface D_b above it (:func:`cavitypde.pic.packing.clip_bed` at height 0.3 m + D_b), walls left,
  right and bottom, the top open.  The template is as wide as the domain, so its walls are the
  domain's and their contact springs are restored too.

Both: gas at rest at (P0, rho_g0) everywhere, parcels at rest in the settled packing with their
contact histories (:meth:`CoupledStepper.restore_contacts`), Q_E injected for 0 <= t <= t_inj at the
ambient temperature (h_I = gamma/(gamma-1) R_g T0), spread by the cosine bell of radius
``GasParams.r_inj`` = 4 mm (the fixed-ring decision of issue 11, see ``docs/pic.md``), gravity off
unless ``gravity=True``.  Every numerical choice (cell size, parcel size, Hele-Shaw width, DEM
constants, domain margins) is a module constant below, with its source in ``docs/pic.md``.

Presets
-------
``paper``: the paper's 1.6 m x 1.6 m domain on 400 x 400 cells (4 mm), injection at (0.8, 0.8)
(symmetric) or (0.8, 0.3) (buried), parcels of the paper's 800 x 800 lattice (pitch 2 mm).
``default``: the domain sized from the closed model's ring at t_end (:func:`expected_ring`) plus a
margin (buried: the bed's depth below the injection point and its half-width from the model's cavity,
:func:`buried_depth` and :func:`buried_half_width`,
and the template settled with the local damping :data:`BURIED_SETTLE_DAMPING`), the paper's 4 mm cells coarsened to :data:`DEFAULT_CELL` so that S4 to t* = 1 runs in
minutes here, and parcels of :data:`DEFAULT_PARCELS_PER_CELL` per cell.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from cavitypde.checks import as_python, is_int, is_real, require
from cavitypde.errors import CavityInputError
from cavitypde.pic import measure
from cavitypde.pic.dem import DEMParams
from cavitypde.pic.packing import PackingParams
from cavitypde.pic.params import GasParams
from cavitypde.pic.parcels import ParcelParams
from cavitypde.result import STATUS_FAILED, STATUS_SUCCESS, SolverResult

__all__ = ["setup_case", "PicSetup", "CavityRun", "PicCavityResult", "PRESETS", "expected_ring", "buried_depth",
           "buried_half_width"]

#: the named presets of :func:`setup_case`
PRESETS = ("default", "paper")
#: paper (section 2.2): 1.6 m x 1.6 m on 400 x 400 cells; injection (0.8, 0.8) or (0.8, 0.3)
PAPER_DOMAIN = 1.6
PAPER_CELLS = 400
PAPER_PITCH = 1.6 / 800            #: the paper's 800 x 800 settling lattice on 1.6 m (section 6.2)
BURIED_BELOW = 0.3                 #: height of the injection point above the bottom [m] (section 2.2)
#: default preset, buried: the bed below the injection point is BURIED_BELOW_REL times the closed
#: model's deepest cavity extent below it, plus MARGIN_CELLS cells (:func:`buried_depth`)
BURIED_BELOW_REL = 2.0
#: default preset, buried: the side walls stand at most BURIED_SIDE_REL times the closed model's widest
#: cavity extent sideways from the injection point, plus MARGIN_CELLS cells (:func:`buried_half_width`)
BURIED_SIDE_REL = 4.0
#: local non-viscous damping of the buried templates' settling (PackingParams.damping; the symmetric
#: templates keep 0, today's algorithm, bit for bit)
BURIED_SETTLE_DAMPING = 0.3
#: default preset: cell edge [m] and parcels per cell (docs/pic.md: chosen for S4 in < 5 min)
DEFAULT_CELL = 4.0e-3
DEFAULT_PARCELS_PER_CELL = 1.0
#: domain margin of the default preset: 20 % of the ring's outer radius at t_end plus 4 cells
MARGIN_REL = 0.2
MARGIN_CELLS = 4
#: air above the bed surface of a buried case in the default preset: 2 D_b + 4 cells
BURIED_AIR = 2.0
#: Hele-Shaw width d [m]: enters only the conversion volume <-> area (docs/pic.md)
DEPTH = 0.01
#: DEM: overlap at the characteristic speed, restitution, friction, sub-steps per contact
DEM_OVERLAP = 0.01
DEM_RESTITUTION = 0.9
DEM_MU = 0.3
DEM_STEPS_PER_CONTACT = 20
#: template: radius spread, seed, rest criterion
SPREAD = 0.2
SEED = 0
#: settled area fraction used to size templates (measured 0.74-0.79; the upper bound keeps them tall enough)
PHI_SETTLED_MAX = 0.82
#: cells across the domain accepted through ``cells``
CELLS_RANGE = (8, 2000)
#: largest parcel count of a set-up (memory of the (N, 9) pair arrays and the settling time)
MAX_PARCELS = 400_000
#: number of output times by default (uniform in t, plus t_inj)
DEFAULT_N_OUT = 51
N_OUT_RANGE = (2, 100_000)


def expected_ring(params):
    """(R_outer(t_end) [m], peak dR/dt [m/s], ring's horizontal half-extent [m], ring's extent below
    the injection point [m], cavity's extent below the injection point [m], cavity's horizontal
    half-extent [m]) from the closed model: the symmetric model for a symmetric case (the extents:
    R_outer(t_end), R_outer, R(t) max, R(t) max), the per-direction model for a buried one (peak dR/dt
    from its per-direction radii; the extents are the maxima over t and theta of
    |R_m(theta) sin(theta)|, R_m(theta) cos(theta), R(theta) cos(theta) and |R(theta) sin(theta)|)."""
    from cavitypde.model import solve

    if params.geometry == "buried" or (params.geometry is None and params.D_b is not None):
        res = solve(params, "asymmetric")
        x = res.extra
        th = x["theta"]
        Rm = np.asarray(x["R_m_dir"])
        half = float(np.max(np.abs(Rm * np.sin(th)[None, :])))
        below = float(np.max(Rm * np.cos(th)[None, :]))
        R_dir = np.asarray(x["R_dir"])
        cavity_below = float(np.max(R_dir * np.cos(th)[None, :]))
        cavity_half = float(np.max(np.abs(R_dir * np.sin(th)[None, :])))
        vpk = float(np.nanmax(x["Rdot_dir"]))
        return float(np.max(Rm)), vpk, half, below, cavity_below, cavity_half
    res = solve(params, "symmetric")
    R_m = float(np.max(res.R_m))
    R = float(np.max(res.R))
    return R_m, float(np.max(res.Rdot)), R_m, R_m, R, R


def buried_depth(cavity_below, cell):
    """Default preset: height [m] of the injection point above the bottom wall of a buried case,
    :data:`BURIED_BELOW_REL` times the closed model's deepest cavity extent below the injection point
    plus :data:`MARGIN_CELLS` cells, at most the paper's :data:`BURIED_BELOW` (docs/pic.md "Buried
    cases (N1-N7)": on N3, with the packing around the cavity held fixed, R_eff* is 1.9 % lower on
    average for t* >= 0.3 than on the paper's 0.3 m)."""
    return min(BURIED_BELOW, BURIED_BELOW_REL * cavity_below + MARGIN_CELLS * cell)


#: output times closer than this fraction of t_end to t_inj are moved onto t_inj (one row, not two)
T_OUT_MERGE = 1e-9


def _output_times(t_end, n, t_inj):
    """Output times [s]: ``n`` uniform in [0, t_end] plus t_inj when 0 < t_inj < t_end.  A uniform
    time within :data:`T_OUT_MERGE` t_end of t_inj is replaced by t_inj rather than kept beside it:
    two rows ~1e-18 s apart would make the leak-off's differences (``measure.budget_leak_off``)
    a one-step difference over round-off."""
    t = np.linspace(0.0, t_end, n)
    if 0.0 < t_inj < t_end:
        k = int(np.argmin(np.abs(t - t_inj)))
        if abs(t[k] - t_inj) > T_OUT_MERGE * t_end:
            t = np.append(t, t_inj)
        elif 0 < k < n - 1:
            t[k] = t_inj                    # (0 and t_end stay the first and last rows)
    return sorted(set(t.tolist()))


def buried_half_width(ring_half, D_b, cavity_half, cell):
    """Default preset: half-width [m] of a buried case's domain (injection point to a side wall).

    The ring's rule, ``max(ring_half, 4 D_b) (1 + MARGIN_REL) + MARGIN_CELLS cell``, capped at
    :data:`BURIED_SIDE_REL` times the closed model's widest cavity extent sideways plus
    :data:`MARGIN_CELLS` cells.  The per-direction model's ring reaches 5.6 D_b sideways (its R_m0 of
    the side directions), so for the deeper charges N4-N7 the ring's rule alone gives domains 0.87-1.29 m
    wide; the particles' cavity stays within ~0.06 m of the injection point.  The cap leaves N1-N3 as
    they were (their ring's rule is the smaller, the walls at 3.9-3.5 cavity extents) and puts the walls
    of N4-N7 at 4 cavity extents (docs/pic.md "Buried cases (N1-N7)": the side-wall check on N3)."""
    ring_rule = max(ring_half, 4.0 * D_b) * (1.0 + MARGIN_REL) + MARGIN_CELLS * cell
    return min(ring_rule, BURIED_SIDE_REL * cavity_half + MARGIN_CELLS * cell)


def _relax_overlaps(parcels):
    """Scale the collision radii of ``parcels`` in place so that no pair overlaps; returns the factor."""
    from scipy.spatial import cKDTree

    if parcels.n < 2:
        return 1.0
    pairs = cKDTree(parcels.x).query_pairs(2.0 * float(parcels.r.max()), output_type="ndarray")
    if len(pairs) == 0:
        return 1.0
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.hypot(parcels.x[i, 0] - parcels.x[j, 0], parcels.x[i, 1] - parcels.x[j, 1])
    s = parcels.r[i] + parcels.r[j]
    eps = float(np.max((s - d) / s))
    if eps <= 0:
        return 1.0
    factor = 1.0 - eps * (1.0 + 1e-9)
    parcels.r = parcels.r * factor
    parcels._derive()
    return factor


def _geometry(params):
    if params.geometry is not None:
        return params.geometry
    return "buried" if params.D_b is not None else "symmetric"


@dataclass(frozen=True)
class PicSetup:
    """Everything one particle-solver cavity run needs (SI units), frozen.

    Attributes
    ----------
    params : Params
        The case.
    geometry : str
        ``symmetric`` or ``buried``.
    preset : str
    gas : GasParams
        Grid, boundaries and injection.
    parcel : ParcelParams
    dem : DEMParams
    packing : PackingParams
        The bed template (cached by :func:`cavitypde.pic.packing.prepare_bed`).
    t_end : float
        End of the run [s].
    t_out : tuple of float
        Output times [s] (0 ... t_end, and t_inj when inside).
    centre : (float, float)
        Injection point [m].
    clip : float
        Disk radius R_m0 (symmetric) or bed height above the bottom (buried) [m].
    template_centre : (float, float)
        Where the disk is cut from the template [m] (symmetric; the bed's own frame).
    n_dir : int
        Angular bins of the measurement (the case's n_dir).
    v_char : float
        Characteristic speed of the DEM stiffness [m/s] (closed model's peak dR/dt).
    R_outer_expected : float
        Outer ring radius of the closed model at t_end [m] (sizes the default domain).
    """

    params: object
    geometry: str
    preset: str
    gas: GasParams
    parcel: ParcelParams
    dem: DEMParams
    packing: PackingParams
    t_end: float
    t_out: tuple
    centre: tuple
    clip: float
    template_centre: tuple
    n_dir: int
    v_char: float
    R_outer_expected: float

    @property
    def L(self) -> float:
        """Characteristic length [m] (R_m0 or D_b)."""
        return self.params.L

    def to_dict(self) -> dict:
        """Plain data of the set-up (written beside every output)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["params"] = self.params.to_dict()
        for k in ("gas", "parcel", "dem", "packing"):
            d[k] = dataclasses.asdict(getattr(self, k))
        d["t_out"] = list(self.t_out)
        d["centre"] = list(self.centre)
        d["template_centre"] = list(self.template_centre)
        d["cell_m"] = self.gas.dx
        return d


def _pitch_radius(pitch):
    """Mean collision radius [m] of a lattice of ``pitch`` [m] (pitch = 2.1 r (1 + spread))."""
    return pitch / (2.1 * (1.0 + SPREAD))


def _radius_for(cell, per_cell):
    """Mean collision radius [m] with ``per_cell`` parcels per cell of edge ``cell`` in the settled
    bed: per_cell pi r^2 (1 + spread^2/3) = phi h^2, phi ~ 0.77 (measured 0.74-0.79)."""
    return cell * math.sqrt(0.77 / (math.pi * per_cell * (1.0 + SPREAD**2 / 3.0)))


def _rows_for(height, r):
    """Lattice rows whose settled bed is at least ``height`` [m] tall (area fraction of the lattice
    pi r^2 (1 + s^2/3)/pitch^2 compacting to at most PHI_SETTLED_MAX)."""
    pitch = 2.1 * r * (1.0 + SPREAD)
    phi_lat = math.pi * r * r * (1.0 + SPREAD**2 / 3.0) / pitch**2
    return int(math.ceil(height / (pitch * phi_lat / PHI_SETTLED_MAX))) + 2


def setup_case(params, *, preset="default", cells=None, gravity=False, t_end_star=None, n_out=None,
               parcels_per_cell=None, cell=None, below=None, half_width=None):
    """The particle-solver set-up of case ``params`` (see the module docstring).

    Parameters
    ----------
    params : Params
        Symmetric (R_m0) or buried (D_b) case.
    preset : {'default', 'paper'}
    cells : int, optional
        Cells across the domain (x), overriding the preset's; the parcels keep the preset's size.
    gravity : bool
        Gravity (0, -9.81 m/s^2) on the parcels (section 2.3 checks it does not matter).
    t_end_star : float, optional
        End of the run [t_c] (default the case's ``t_end_star``).
    n_out : int, optional
        Output times (default :data:`DEFAULT_N_OUT`), uniform in t, plus t_inj.
    parcels_per_cell, cell : float, optional
        Default preset only: parcels per cell and the cell edge [m] the parcels are sized from
        (defaults :data:`DEFAULT_PARCELS_PER_CELL`, :data:`DEFAULT_CELL`).
    below : float, optional
        Buried cases: height of the injection point above the bottom [m] (default the paper's 0.3 m;
        smaller values make test-sized beds).
    half_width : float, optional
        Buried cases, default preset: distance from the injection point to each side wall [m]
        (default :func:`buried_half_width`; the side-wall check of docs/pic.md).

    Raises
    ------
    CavityInputError
        One line naming the field and the accepted range.
    """
    from cavitypde.params import Params

    if not isinstance(params, Params):
        raise CavityInputError(f"params = {type(params).__name__} is not a Params: accepted cavitypde.params.Params")
    require(preset in PRESETS, "preset", " | ".join(PRESETS), preset)
    if cells is not None:
        require(is_int(cells) and CELLS_RANGE[0] <= cells <= CELLS_RANGE[1],
                "cells", f"an integer {CELLS_RANGE[0]} <= cells <= {CELLS_RANGE[1]}", cells)
    if t_end_star is not None:
        require(is_real(t_end_star) and 0 < t_end_star <= 1e3, "t_end_star", "0 < t_end_star <= 1e3 [t_c]", t_end_star)
    if n_out is not None:
        require(is_int(n_out) and N_OUT_RANGE[0] <= n_out <= N_OUT_RANGE[1],
                "n_out", f"an integer {N_OUT_RANGE[0]} <= n_out <= {N_OUT_RANGE[1]}", n_out)
    if parcels_per_cell is not None:
        require(is_real(parcels_per_cell) and 0.25 <= parcels_per_cell <= 16, "parcels_per_cell",
                "0.25 <= parcels_per_cell <= 16", parcels_per_cell)
    if cell is not None:
        require(is_real(cell) and 1e-4 <= cell <= 0.1, "cell", "1e-4 <= cell <= 0.1 [m]", cell)
    if below is not None:
        require(is_real(below) and 0.005 <= below <= 1.0, "below", "0.005 <= below <= 1 [m]", below)
    if half_width is not None:
        require(is_real(half_width) and 0.01 <= half_width <= 1.0, "half_width", "0.01 <= half_width <= 1 [m]",
                half_width)
    # NumPy scalars as Python numbers: cells and n_out become grid sizes and the set-up's JSON
    cells, n_out, t_end_star = as_python(cells), as_python(n_out), as_python(t_end_star)
    geometry = _geometry(params)
    if half_width is not None:
        require(geometry == "buried" and preset == "default", "half_width",
                "only for a buried case in the default preset", half_width)
    t_end = (params.t_end_star if t_end_star is None else float(t_end_star)) * params.t_c
    if t_end_star is not None and t_end_star != params.t_end_star:
        params = params.replace(t_end_star=float(t_end_star))
    R_out, v_pk, half, _, cavity_below, cavity_half = expected_ring(params)
    if below is not None:
        depth_below = float(below)
    elif preset == "paper":
        depth_below = BURIED_BELOW
    else:
        depth_below = buried_depth(cavity_below, DEFAULT_CELL if cell is None else float(cell))
    v_char = max(v_pk, 1e-3)
    if preset == "paper":
        n_cells = PAPER_CELLS if cells is None else cells
        lx = ly = PAPER_DOMAIN
        h = lx / n_cells
        r_mean = _pitch_radius(PAPER_PITCH)
        x_I = 0.5 * lx
        y_I = 0.5 * ly if geometry == "symmetric" else depth_below
        if geometry == "symmetric":
            require(params.R_m0 + 4 * r_mean <= 0.5 * lx, "R_m0", f"<= {0.5 * lx - 4 * r_mean:.4g} m (the disk must fit "
                    "the paper's 1.6 m domain)", params.R_m0)
        else:
            require(depth_below + params.D_b < ly, "D_b", f"< {ly - depth_below:.4g} m (the bed must fit the paper's "
                    "1.6 m domain)", params.D_b)
    else:
        h0 = DEFAULT_CELL if cell is None else float(cell)
        ppc = DEFAULT_PARCELS_PER_CELL if parcels_per_cell is None else float(parcels_per_cell)
        r_mean = _radius_for(h0, ppc)
        if geometry == "symmetric":
            half_dom = max(R_out, params.R_m0) * (1.0 + MARGIN_REL) + MARGIN_CELLS * h0
            n_cells = int(math.ceil(2 * half_dom / h0)) if cells is None else cells
            lx = ly = n_cells * h0 if cells is None else 2 * half_dom
            h = lx / n_cells
            x_I = y_I = 0.5 * lx
        else:
            half_dom = (buried_half_width(half, params.D_b, cavity_half, h0) if half_width is None
                        else float(half_width))
            n_cells = int(math.ceil(2 * half_dom / h0)) if cells is None else cells
            lx = n_cells * h0 if cells is None else 2 * half_dom
            h = lx / n_cells
            x_I, y_I = 0.5 * lx, depth_below
            ly = depth_below + params.D_b * (1.0 + BURIED_AIR) + MARGIN_CELLS * h
    nx = n_cells
    ny = n_cells if geometry == "symmetric" else max(1, int(math.ceil(ly / h)))
    ly = ny * h if geometry == "buried" else ly
    require(h < params.L, "cells", f"> {lx / params.L:.4g} (cell {h:.3g} m must be smaller than L = {params.L:.3g} m)",
            n_cells)
    # template of the bed
    pitch = 2.1 * r_mean * (1.0 + SPREAD)
    if geometry == "symmetric":
        require(params.R_m0 + 2 * r_mean < 0.5 * min(lx, ly), "R_m0",
                f"< {0.5 * min(lx, ly) - 2 * r_mean:.4g} m (the disk must fit the domain)", params.R_m0)
        rmax = r_mean * (1 + SPREAD)
        width_needed = 2 * params.R_m0 + 6 * rmax
        tnx = int(math.ceil(width_needed / pitch))
        tny = _rows_for(2 * params.R_m0 + 8 * rmax, r_mean)
        clip = params.R_m0
        tw = tnx * pitch
        tcentre = (0.5 * tw, 3 * rmax + params.R_m0)
    else:
        tnx = int(round(lx / pitch))
        # the template box must be the domain: adjust the radius so tnx pitches fill lx exactly
        r_mean = lx / tnx / (2.1 * (1.0 + SPREAD))
        rmax = r_mean * (1 + SPREAD)
        tny = _rows_for(depth_below + params.D_b + 4 * rmax, r_mean)
        clip = depth_below + params.D_b
        tcentre = (0.5 * lx, depth_below)
    require(1 <= tnx <= 2000 and 1 <= tny <= 2000 and tnx * tny <= MAX_PARCELS, "parcels",
            f"a template of at most {MAX_PARCELS} parcels (2000 x 2000 lattice); this set-up needs "
            f"{tnx} x {tny} (coarser parcels or a smaller case)", tnx * tny)
    packing = PackingParams(nx=tnx, ny=tny, r=float(r_mean), spread=SPREAD, depth=DEPTH, seed=SEED,
                            damping=0.0 if geometry == "symmetric" else BURIED_SETTLE_DAMPING)
    bc = ("open",) * 4 if geometry == "symmetric" else ("wall", "wall", "wall", "open")
    gas = GasParams(nx=nx, ny=ny, lx=float(lx), ly=float(ly), bc=bc, p_far=params.P0, rho_far=params.rho_g0,
                    gamma=params.gamma, Q_E=params.Q_E, x_I=float(x_I), y_I=float(y_I),
                    t_inj=params.t_injection, r_inj=4.0e-3)
    parcel = ParcelParams(d_p=params.d_p, mu_g=params.mu_g, depth=DEPTH,
                          gravity=(0.0, -9.81) if gravity else (0.0, 0.0))
    # DEM stiffness from the lightest parcel of the template radii (r_min = r (1 - spread))
    from cavitypde.pic.parcels import parcel_volume

    r_min = r_mean * (1.0 - SPREAD)
    M_min = packing.rho_p * float(parcel_volume(r_min, DEPTH, 0.77, 0.60))
    dem = DEMParams.for_parcels(M_min, r_min, v_char, overlap=DEM_OVERLAP, restitution=DEM_RESTITUTION,
                                mu=DEM_MU, steps_per_contact=DEM_STEPS_PER_CONTACT)
    n = DEFAULT_N_OUT if n_out is None else n_out
    t_out = _output_times(t_end, n, params.t_injection)
    return PicSetup(params=params, geometry=geometry, preset=preset, gas=gas, parcel=parcel, dem=dem,
                    packing=packing, t_end=float(t_end), t_out=tuple(float(t) for t in t_out),
                    centre=(float(x_I), float(y_I)), clip=float(clip), template_centre=tuple(map(float, tcentre)),
                    n_dir=params.n_dir, v_char=float(v_char), R_outer_expected=float(R_out))


# ---------------------------------------------------------------------------------------------- result
@dataclass
class PicCavityResult(SolverResult):
    """Cavity time series of a particle-solver run (SI units).

    Attributes
    ----------
    t : ndarray (n,)
        Output times [s].
    R : ndarray (n,)
        Effective cavity radius sqrt(A_c/pi) [m] (:mod:`cavitypde.pic.measure`).
    Rdot : ndarray (n,)
        dR/dt [m/s] from the nearest parcel of each sector.
    P : ndarray (n,)
        Mean cavity gas pressure [Pa].
    u_l : ndarray (n,)
        Leak-off velocity [m/s] of the closed model (eq. 3.8) from the cavity gas-mass budget on the
        output samples, (dM_leak/dt)/(rho_c 2 pi R) (:func:`cavitypde.pic.measure.budget_leak_off`).
    R_m : ndarray (n,)
        Effective outer radius of the granular ring [m].
    R_dir, R_m_dir : ndarray (n, n_dir)
        Per-sector cavity and outer radii [m].
    theta : ndarray (n_dir,)
        Directions [rad] (0 down).
    budget : dict of ndarray (n,)
        Mass and energy budget per unit depth, :meth:`cavitypde.pic.coupling.CoupledStepper.budget`
        divided by the Hele-Shaw width: names ending ``_kg_m`` [kg/m] (masses) and ``_J_m`` [J/m]
        (energies), among them ``mass_residual_kg_m`` and ``energy_residual_J_m``.
    extrema : dict
        ``P_max_Pa, t_P_max_s, P_min_Pa, t_P_min_s, R_max_m, t_R_max_s`` over every step.
    setup : PicSetup
    status, message
        0 reached t_end, 1 event, -1 failure (where and when).
    n_steps, n_substeps : int
        Gas steps and DEM sub-steps.
    n_empty : ndarray (n,) of int
        Sectors without granular material (filled by interpolation).
    M_c : ndarray (n,)
        Cavity gas mass rho_c A_c per unit depth [kg/m].
    M_leak : ndarray (n,)
        Gas leaked through the cavity wall since t = 0 per unit depth [kg/m]: injected - (M_c - M_c(0)).
    """

    t: np.ndarray
    R: np.ndarray
    Rdot: np.ndarray
    P: np.ndarray
    u_l: np.ndarray
    R_m: np.ndarray
    R_dir: np.ndarray
    R_m_dir: np.ndarray
    theta: np.ndarray
    budget: dict
    extrema: dict
    setup: PicSetup
    status: int = 0
    message: str = ""
    n_steps: int = 0
    n_substeps: int = 0
    n_empty: np.ndarray = None
    M_c: np.ndarray = None
    M_leak: np.ndarray = None
    model: str = "pic"

    @property
    def params(self):
        return self.setup.params

    @property
    def t_star(self):
        return self.t / self.params.t_c

    @property
    def R_star(self):
        return self.R / self.params.L

    @property
    def P_star(self):
        return self.P / self.params.P0

    @property
    def peak_P_star(self):
        return self.extrema.get("P_max_Pa", math.nan) / self.params.P0

    def columns(self) -> dict:
        """timeseries.csv columns, the closed model's names (docs/outputs.md), then the budget columns.

        symmetric: ``t_s, R_cavity_m, Rdot_cavity_m_s, P_cavity_Pa, u_leak_m_s, R_outer_m, t_star,
        R_star, P_star, u_star``; buried: the same plus ``R_eff_m``, ``R_eff_star`` (the effective
        radius, as the per-direction model writes it; R_cavity_m is the same number here); then
        ``cavity_gas_mass_kg_m`` (rho_c A_c) and ``leaked_mass_kg_m`` (the budget behind u_leak_m_s).
        """
        p = self.params
        cols = {"t_s": self.t, "R_cavity_m": self.R, "Rdot_cavity_m_s": self.Rdot, "P_cavity_Pa": self.P,
                "u_leak_m_s": self.u_l, "R_outer_m": self.R_m, "t_star": self.t / p.t_c,
                "R_star": self.R / p.L, "P_star": self.P / p.P0, "u_star": self.u_l * p.t_c / p.L}
        if self.setup.geometry == "buried":
            cols["R_eff_m"] = self.R
            cols["R_eff_star"] = self.R / p.L
        if self.M_c is not None:
            cols["cavity_gas_mass_kg_m"] = self.M_c
            cols["leaked_mass_kg_m"] = self.M_leak
        cols.update(self.budget)
        return cols

    def outline(self) -> dict:
        """outline.csv of the per-direction model: ``t_s, theta_rad, R_cavity_m, R_outer_m`` (long format)."""
        n = self.theta.size
        return {"t_s": np.repeat(self.t, n), "theta_rad": np.tile(self.theta, self.t.size),
                "R_cavity_m": self.R_dir.ravel(), "R_outer_m": self.R_m_dir.ravel()}


# ---------------------------------------------------------------------------------------------- run
class CavityRun:
    """A resumable particle-solver cavity run (see the module docstring).

    ``CavityRun(setup)`` builds the bed (cached template), the coupled stepper, and measures t = 0.
    :meth:`advance` takes coupled steps; the step sequence depends only on the state, so any chunking
    of :meth:`advance` gives the same bytes.  The object pickles (a checkpoint is ``pickle.dump(run)``);
    the optional ``progress`` attribute is not pickled.
    """

    def __init__(self, setup: PicSetup, progress=None):
        from cavitypde.pic.coupling import CoupledStepper
        from cavitypde.pic.packing import bed_mask, disk_mask, prepare_bed

        self.setup = setup
        self.progress = progress
        bed = prepare_bed(setup.packing)
        if bed.status != 0:
            raise CavityInputError(f"bed template {setup.packing.nx} x {setup.packing.ny} did not settle: "
                                   f"{bed.message}")
        s = setup
        if s.geometry == "symmetric":
            top = bed.height - 3 * float(np.max(bed.r))
            c = np.asarray(s.template_centre)
            if c[1] + s.clip > top or c[0] + s.clip > bed.width:
                raise CavityInputError(f"bed template {s.packing.nx} x {s.packing.ny} is {bed.height:.4g} m tall: "
                                       f"accepted a disk of R_m0 <= {0.5 * (top - c[1] + s.clip):.4g} m")
            keep = disk_mask(bed.x, c, s.clip)
            shift = np.asarray(s.centre) - c
        else:
            if bed.height < s.clip + 2 * float(np.max(bed.r)):
                raise CavityInputError(f"bed template is {bed.height:.4g} m tall: accepted D_b <= "
                                       f"{bed.height - s.centre[1]:.4g} m")
            keep = bed_mask(bed.x, bed.r, s.clip)
            shift = np.zeros(2)
        # the initial cavity of the closed model, R(0) = R0: parcels whose collision disk reaches
        # inside R0 of the injection point are not part of the bed
        xc = bed.x + shift[None, :]
        keep &= np.hypot(xc[:, 0] - s.centre[0], xc[:, 1] - s.centre[1]) - bed.r >= s.params.R0
        parcels = bed.parcels()
        parcels.keep(keep)
        parcels.removed_mass, parcels.n_removed = 0.0, 0
        parcels.x = parcels.x + shift[None, :]
        # the settled overlaps are the template's equilibrium under gravity at its soft settling
        # stiffness (Bed.kn); at the run's stiffness (~1e3 times more) they would be released as an
        # elastic explosion of the bed (measured: parcels at 1.5 m/s mean, 5.7 m/s max within 0.1 ms
        # for S4 without injection).  The equilibrium at the run's stiffness is (all but) no overlap:
        # the collision radii are scaled by (1 - eps), eps the largest overlap/(r_i + r_j) of the
        # clipped bed, so every contact starts just touching (volumes and masses unchanged).
        self.radius_scale = _relax_overlaps(parcels)
        self.n_parcels0 = parcels.n
        self._r_order = np.argsort(parcels.r, kind="stable")
        self._r_sorted = parcels.r[self._r_order]
        if np.any(np.diff(self._r_sorted) == 0):
            raise CavityInputError("bed template has parcels of equal radius: accepted spread > 0 (ids follow the radii)")
        g = s.gas
        W0 = np.zeros((4, g.nx, g.ny))
        W0[0], W0[3] = s.params.rho_g0, s.params.P0
        self.stepper = CoupledStepper(g, s.parcel, s.dem, parcels, W0)
        self.stepper.restore_contacts(bed, keep)
        self.t = 0.0
        self.n_steps = 0
        self.status = STATUS_SUCCESS
        self.message = ""
        self.done = False
        self._stops = sorted(set(s.t_out) | ({g.t_inj} if 0 < g.t_inj < s.t_end else set()) | {s.t_end})
        self._marks = set(s.t_out) | {s.t_end}
        self._k = 0
        self._rows = []
        self._ext = {"P_max_Pa": -math.inf, "t_P_max_s": 0.0, "P_min_Pa": math.inf, "t_P_min_s": 0.0,
                     "R_max_m": -math.inf, "t_R_max_s": 0.0}
        m = self._measure()
        self._extrema(m)
        if 0.0 in self._marks:
            self._record(m)

    # ------------------------------------------------------------------ pickling
    def __getstate__(self):
        d = self.__dict__.copy()
        d["progress"] = None
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)

    # ------------------------------------------------------------------ state
    def snapshot(self) -> dict:
        """The current state (SI): ``t``; gas ``x_c`` (nx,), ``y_c`` (ny,) cell centres [m], ``rho``
        [kg/m^3], ``u``, ``v`` [m/s], ``P`` [Pa], ``T`` [K], ``alpha_g`` [-] (nx, ny); parcels ``x_p``
        (N, 2) [m], ``v_p`` (N, 2) [m/s], ``r_p`` (N,) [m], ``id_p`` (N,) int (index in the clipped
        bed at t = 0; parcels that left are gone)."""
        st = self.stepper
        W = st.gas.primitive(st.U)
        g = self.setup.gas
        return {"t": self.t, "x_c": g.x_centres(), "y_c": g.y_centres(), "rho": W[0].copy(), "u": W[1].copy(),
                "v": W[2].copy(), "P": W[3].copy(), "T": W[3] / (W[0] * g.R_g), "alpha_g": st.gas.alpha.copy(),
                "x_p": st.p.x.copy(), "v_p": st.p.v.copy(), "r_p": st.p.r.copy(), "id_p": self._ids()}

    def _ids(self):
        """Ids of the current parcels: their index at t = 0, found from their collision radii (drawn
        at random, distinct: checked at the start) since removal keeps the order."""
        r = self.stepper.p.r
        if len(r) == self.n_parcels0:
            return np.arange(len(r))
        pos = np.searchsorted(self._r_sorted, r)
        return self._r_order[np.clip(pos, 0, len(self._r_order) - 1)]

    def _measure(self, full=True):
        st = self.stepper
        W = st.gas.primitive(st.U)
        g = self.setup.gas
        snap = {"x_c": g.x_centres(), "y_c": g.y_centres(), "rho": W[0], "u": W[1], "v": W[2], "P": W[3],
                "alpha_g": st.gas.alpha, "x_p": st.p.x, "v_p": st.p.v, "r_p": st.p.r}
        m = measure.measure(snap, self.setup.centre, self.setup.n_dir, full=full)
        m["t"] = self.t
        if not full:
            return m
        d = self.setup.parcel.depth
        if hasattr(st, "budget"):
            m["budget"] = {k: float(v) / d for k, v in st.budget().items()}
        else:  # a stepper without the budget counters: the masses it has
            _, mg, mp = st.totals()
            m["budget"] = {"gas_mass": mg / d, "parcel_mass": mp / d,
                           "removed_parcel_mass": st.p.removed_mass / d,
                           "injected_mass": g.Q_E / g.h_I * min(self.t, g.t_inj),
                           "injected_energy": g.Q_E * min(self.t, g.t_inj)}
        m["n_removed"] = st.p.n_removed
        return m

    def _extrema(self, m):
        e, t = self._ext, self.t
        if m["P_c"] > e["P_max_Pa"]:
            e["P_max_Pa"], e["t_P_max_s"] = m["P_c"], t
        if m["P_c"] < e["P_min_Pa"]:
            e["P_min_Pa"], e["t_P_min_s"] = m["P_c"], t
        if m["R_eff"] > e["R_max_m"]:
            e["R_max_m"], e["t_R_max_s"] = m["R_eff"], t

    def _record(self, m):
        self._rows.append(m)

    # ------------------------------------------------------------------ stepping
    def advance(self, max_steps=None) -> bool:
        """Coupled steps until the next output time, t_end, or ``max_steps`` steps (whichever first).

        Returns True if it stopped at an output time.  Sets ``done`` at t_end or on failure
        (``status`` -1, ``message`` where and when; what was computed is kept).
        """
        if self.done:
            return False
        st = self.stepper
        budget = self.setup.gas.max_steps
        taken = 0
        while not self.done and (max_steps is None or taken < max_steps):
            while self._k < len(self._stops) and self._stops[self._k] <= self.t:
                self._k += 1
            target = self._stops[self._k]
            dt = st.max_dt()
            if not (math.isfinite(dt) and dt > 0):
                return self._fail(f"pic.cavity: time step {dt!r} (non-finite state) at t = {self.t:.6g} s after "
                                  f"{self.n_steps} steps")
            last = self.t + dt >= target * (1 - 1e-14)
            if last:
                dt = target - self.t
            bad = st.step(dt)
            if bad is not None:
                return self._fail(f"pic.cavity: non-finite state ({bad}) in step {self.n_steps + 1} from "
                                  f"t = {self.t:.6g} s (dt = {dt:.3g} s); last good state kept")
            self.t = target if last else self.t + dt
            st.t = self.t
            self.n_steps += 1
            taken += 1
            at_mark = last and self.t in self._marks
            m = self._measure(full=at_mark)
            self._extrema(m)
            if self.progress is not None:
                self.progress.update(self.t)
            if at_mark:
                self._record(m)
                if self.t >= self.setup.t_end:
                    self.done = True
                    self.message = "reached t_end"
                return True
            if self.n_steps >= budget:
                return self._fail(f"pic.cavity: step budget max_steps = {budget} exhausted at t = {self.t:.6g} s")
        return False

    def _fail(self, message):
        """End the run as failed; the current (last good gas) state is measured and recorded."""
        self.status = STATUS_FAILED
        self.message = message
        self.done = True
        if not self._rows or self._rows[-1]["t"] != self.t:
            try:
                self._record(self._measure())
            except (ValueError, FloatingPointError, IndexError):  # a state that cannot be measured
                pass
        return False

    def run(self, on_output=None):
        """Advance to t_end; returns :meth:`result`.  ``on_output`` (a callable of no arguments), if
        given, is called once before the first step and again at each output time reached (e.g. to
        keep snapshots of the fields)."""
        if on_output is not None:
            on_output()
        while not self.done:
            if self.advance() and on_output is not None:
                on_output()
        return self.result()

    def result(self) -> PicCavityResult:
        """The cavity time series so far (:class:`PicCavityResult`)."""
        rows = self._rows
        col = lambda k: np.array([r[k] for r in rows], float)  # noqa: E731
        s = self.setup
        n = s.n_dir
        budget = {}
        for k in (rows[0]["budget"] if rows else {}):
            unit = "_kg_m" if "mass" in k else "_J_m"
            budget[k + unit] = np.array([r["budget"][k] for r in rows], float)
        ext = dict(self._ext)
        # leak-off from the cavity gas-mass budget on the output samples (eq. 3.8, pic/measure.py);
        # A_c = pi R_eff^2 exactly (also for rows of checkpoints written before A_c was recorded)
        R_eff, rho_c = col("R_eff"), col("rho_c")
        A_c = math.pi * R_eff**2
        u_l, M_leak = measure.budget_leak_off(col("t"), np.array([r["budget"]["injected_mass"] for r in rows], float),
                                              rho_c, A_c, R_eff)
        return PicCavityResult(
            t=col("t"), R=col("R_eff"), Rdot=col("Rdot_eff"), P=col("P_c"), u_l=u_l, R_m=col("R_outer"),
            R_dir=np.array([r["R_dir"] for r in rows]).reshape(-1, n),
            R_m_dir=np.array([r["R_outer_dir"] for r in rows]).reshape(-1, n),
            theta=measure.bin_centres(n), budget=budget, extrema=ext, setup=s,
            status=self.status, message=self.message or ("running" if not self.done else ""),
            n_steps=self.n_steps, n_substeps=self.stepper.n_substeps,
            n_empty=np.array([r["n_empty"] for r in rows], int), M_c=rho_c * A_c, M_leak=M_leak)
