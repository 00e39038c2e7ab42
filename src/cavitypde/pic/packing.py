r"""Bed preparation (paper section 6.2): lattice, gravitational settling, radius rescaling, clipping.

1. **Lattice.**  ``nx x ny`` parcels on a lattice of pitch 2.1 r_max (no contacts; rows shifted by
   +-1/4 pitch alternately, a seeded horizontal jitter within the free gap), radii drawn uniformly in
   [r (1 - spread), r (1 + spread)] from ``numpy.random.default_rng(seed)``: unequal radii prevent
   hexagonal crystallisation.
2. **Settling.**  Pure DEM (no gas) in a box with walls left, right and bottom under gravity g, with
   the contact stiffness of a 10 % overlap at the free-fall speed sqrt(2 g H) over the lattice height H
   (:meth:`cavitypde.pic.dem.DEMParams.for_parcels`), restitution 0.1 and friction 0.3 (strong damping
   to settle quickly; the template's contact law is not the one of the later runs).  **Rest
   criterion**: the kinetic energy (translation + rotation) is below ``ke_tol`` times sum(M g r)
   (default 1e-5: a mean speed of about sqrt(2e-5 g r), 0.44 mm/s for r = 1 mm), checked every
   ``check_every`` sub-steps; a budget of ``max_substeps`` ends the run with status -1 otherwise.
   Optionally (``damping`` = alpha > 0; the buried set-ups use 0.3) a local non-viscous damping
   -alpha |F| sign(v) per component acts while the template settles (Cundall's local damping, as in
   PFC and YADE; never in a run): it vanishes at rest, so the settled state is an equilibrium of
   the undamped contacts.  ``damping = 0`` (default) is the undamped algorithm, bit for bit.
3. **Rescaling.**  The settled disks fill the area fraction phi (measured in the bed interior, one
   r_max from the walls and 3 r_max below the top).  The collision radii stay (the contact network
   is that of the settled disks) and each parcel gets the volume of eq. 6.1,
   V = pi d R_c^2 alpha_d/alpha_cp, so the solid fraction becomes phi alpha_d/alpha_cp.  The paper
   takes alpha_cp = 0.9069 for monodisperse disks and advises estimating it by simulation for
   polydisperse ones: ``alpha_cp=None`` (default) uses the measured phi of the template, so that the
   solid fraction of the bed is alpha_d = 0.60.
4. **Clipping**: :func:`clip_disk` (symmetric runs) and :func:`clip_bed` (buried runs).

The template is cached in ``$CAVITYPDE_CACHE`` or else ``$XDG_CACHE_HOME/cavitypde`` or else
``~/.cache/cavitypde`` (never the source tree), as ``bed-<hash>.npz`` keyed by the SHA-256 of the
parameters; a cached template is the same bit for bit as a fresh one (same seed, same arithmetic).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cavitypde.checks import is_int, is_real, positive, python_numbers, require
from cavitypde.constants import PAPER
from cavitypde.pic.dem import DEM, DEMParams
from cavitypde.pic.parcels import ALPHA_CP, ALPHA_D, Parcels, parcel_volume
from cavitypde.result import SolverResult

__all__ = ["PackingParams", "Bed", "settle", "prepare_bed", "clip_disk", "clip_bed", "disk_mask",
           "bed_mask", "cache_dir"]

#: version of the settling algorithm, part of the cache key
ALGORITHM = 3


@dataclass(frozen=True, kw_only=True)
class PackingParams:
    """Parameters of a bed template (SI).

    Attributes
    ----------
    nx, ny : int
        Lattice columns and rows (1..2000 each, at most 1e6 parcels).
    r : float
        Mean collision radius [m].
    spread : float
        Relative half-width of the uniform radius distribution, in [0, 0.5).
    depth : float
        Hele-Shaw width d [m].
    rho_p : float
        Grain material density [kg/m^3].
    g : float
        Settling acceleration [m/s^2].
    seed : int
        Seed of the radii.
    ke_tol : float
        Rest criterion, KE < ke_tol sum(M g r).
    alpha_d : float
        Target solid fraction (0.60).
    alpha_cp : float or None
        Packing of the settled disks used in eq. 6.1; None: the measured one.
    max_substeps : int
        DEM budget of the settling.
    check_every : int
        Sub-steps between two checks of the rest criterion.
    damping : float
        Local non-viscous damping coefficient alpha in [0, 1) of the settling only
        (:func:`_local_damping`); 0 (default) is the undamped settling of algorithm 3, bit for bit.
    """

    nx: int = 10
    ny: int = 10
    r: float = 1e-3
    spread: float = 0.2
    depth: float = 0.01
    rho_p: float = PAPER.rho_grain
    g: float = 9.81
    seed: int = 0
    ke_tol: float = 1e-5
    alpha_d: float = ALPHA_D
    alpha_cp: float | None = None
    max_substeps: int = 2_000_000
    check_every: int = 200
    damping: float = 0.0

    def __post_init__(self):
        # the cache key (key()) is the JSON of the fields: a NumPy scalar is stored as the Python number
        # (json.dumps refuses NumPy ints and float32), so equal values give the same key
        python_numbers(self)
        for name in ("nx", "ny"):
            v = getattr(self, name)
            require(is_int(v) and 1 <= v <= 2000, name, "an integer in [1, 2000]", v)
        for name in ("r", "depth", "rho_p", "g", "ke_tol"):
            positive(name, getattr(self, name), "a finite number > 0")
        require(is_real(self.spread) and 0.0 <= self.spread < 0.5, "spread", "0 <= spread < 0.5", self.spread)
        require(0.0 < self.alpha_d < 1.0, "alpha_d", "0 < alpha_d < 1", self.alpha_d)
        require(self.alpha_cp is None or 0.0 < self.alpha_cp <= 1.0, "alpha_cp", "None or 0 < alpha_cp <= 1",
                self.alpha_cp)
        require(is_int(self.seed) and self.seed >= 0, "seed", "an integer >= 0", self.seed)
        require(is_real(self.damping) and 0.0 <= self.damping < 1.0, "damping", "0 <= damping < 1", self.damping)
        require(is_int(self.max_substeps) and 1 <= self.max_substeps <= 10**9, "max_substeps",
                "an integer in [1, 1e9]", self.max_substeps)

    def key(self) -> str:
        """SHA-256 of the parameters, the algorithm version and the kernels that settle it (the cache
        key): the compiled and the numpy DEM give templates that differ at round-off (~1e-15 m), and
        the cavity runs are sensitive at that level, so each keeps its own template (the thread count
        does not enter: the kernels give the same bits on any)."""
        from cavitypde.pic import _compiled

        d = dataclasses.asdict(self)
        d["algorithm"] = ALGORITHM
        d["kernels"] = "compiled" if _compiled.use_compiled() else "numpy"
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:32]

    @property
    def width(self) -> float:
        """Box width [m]: the lattice pitch 2.1 r_max times nx."""
        return self.nx * self.pitch

    @property
    def pitch(self) -> float:
        return 2.1 * self.r * (1.0 + self.spread)


@dataclass
class Bed(SolverResult):
    """A settled bed template.

    Attributes
    ----------
    x : ndarray (N, 2)
        Parcel centres [m], box [0, width] x [0, ...).
    r : ndarray (N,)
        Collision radii [m].
    V : ndarray (N,)
        Parcel volumes [m^3] after the rescaling (eq. 6.1 with ``alpha_cp``).
    width, height : float
        Box width and bed height (top of the highest parcel) [m].
    phi_settled : float
        Area fraction of the settled disks in the interior window [-].
    alpha_cp : float
        The packing used for the rescaling [-].
    solid_fraction : float
        sum(V)/(A d) in the interior window after the rescaling [-].
    n_substeps : int
        DEM sub-steps of the settling.
    kinetic_energy : float
        Final kinetic energy [J]; the rest criterion is ``ke_tol sum(M g r)``.
    status, message
        0 settled; -1 budget exhausted (message says when).
    pairs, xi, xi_wall : ndarray
        Contact histories at the end of the settling: candidate pairs (P, 2), their tangential
        springs (P,) [m], and the springs against the box walls (N, 3) [m] (see
        :meth:`restore_contacts`).
    kn : float
        Contact stiffness of the settling scaled by the mass ratio of the rescaling,
        k_settle alpha_d/alpha_cp [N/m]: with it the rescaled (lighter) parcels keep the settled
        overlaps as their static equilibrium, so a run that starts from the template starts at rest.
    """

    x: np.ndarray
    r: np.ndarray
    V: np.ndarray
    width: float
    height: float
    phi_settled: float
    alpha_cp: float
    solid_fraction: float
    n_substeps: int
    kinetic_energy: float
    status: int = 0
    message: str = ""
    depth: float = 0.01
    rho_p: float = PAPER.rho_grain
    kn: float = 0.0
    pairs: np.ndarray = None
    xi: np.ndarray = None
    xi_wall: np.ndarray = None

    #: the settling box's walls, (axis, position, inward sign) per column of ``xi_wall``
    def walls(self):
        return [(0, 0.0, 1.0), (0, float(self.width), -1.0), (1, 0.0, 1.0)]

    def restore_contacts(self, dem, keep=None):
        """Give a :class:`cavitypde.pic.dem.DEM` built on :meth:`parcels` the template's contact
        histories (candidate pairs, tangential springs of pairs and of the walls the DEM shares with
        the settling box), so that friction holds the packing from the first step.

        ``keep`` (bool (N,)) is the mask of the template parcels the DEM holds, in order (e.g.
        :func:`disk_mask` or :func:`bed_mask` of a clipped bed); pairs with a dropped parcel go.
        """
        if self.pairs is None:
            return
        pairs = np.asarray(self.pairs, dtype=np.intp).reshape(-1, 2)
        xi = np.asarray(self.xi, float)
        xi_w = np.asarray(self.xi_wall, float)
        if keep is not None:
            keep = np.asarray(keep, bool)
            new = np.cumsum(keep) - 1
            both = keep[pairs[:, 0]] & keep[pairs[:, 1]]
            pairs, xi = new[pairs[both]], xi[both]
            xi_w = xi_w[keep]
        if len(xi_w) != dem.p.n:
            raise ValueError("restore_contacts: the DEM does not hold the (kept) template parcels")
        dem.nlist.pairs = pairs
        dem.nlist.x_ref = dem.p.x.copy()
        dem.xi = xi.copy()
        dem._eta = dem._pair_damping(pairs) if len(pairs) else np.zeros(0)
        for k, w in enumerate(dem.walls):
            for m, wb in enumerate(self.walls()):
                if w[0] == wb[0] and w[2] == wb[2] and abs(w[1] - wb[1]) <= 1e-12 * max(1.0, abs(wb[1])):
                    dem.xi_wall[:, k] = xi_w[:, m]
        dem._fresh = False

    def parcels(self) -> Parcels:
        """The template as parcels at rest."""
        n = len(self.x)
        return Parcels(x=self.x.copy(), v=np.zeros((n, 2)), w=np.zeros(n), V=self.V.copy(),
                       r=self.r.copy(), rho_p=self.rho_p)


def _window_fraction(x, r, width, top, rmax, samples=300):
    """Fraction of the interior window [rmax, width - rmax] x [rmax, top - 3 rmax] covered by the
    disks (x, r), from a ``samples`` x ``samples`` grid of points (unbiased at the window edges, which
    cut through disks; resolution error ~ perimeter/area x spacing/2 averages out)."""
    from scipy.spatial import cKDTree

    lo_x, hi_x, lo_y, hi_y = rmax, width - rmax, rmax, top - 3 * rmax
    if hi_x <= lo_x or hi_y <= lo_y:
        return float("nan")
    sx = lo_x + (np.arange(samples) + 0.5) * (hi_x - lo_x) / samples
    sy = lo_y + (np.arange(samples) + 0.5) * (hi_y - lo_y) / samples
    pts = np.column_stack([np.repeat(sx, samples), np.tile(sy, samples)])
    tree = cKDTree(pts)
    covered = np.zeros(len(pts), bool)
    for k in range(len(x)):
        covered[tree.query_ball_point(x[k], r[k])] = True
    return float(covered.mean())


def _local_damping(dem, p, g, alpha):
    """Local non-viscous damping force [N] (N, 2) of the settling (Cundall 1987; PFC's local damping,
    YADE's ``NewtonIntegrator.damping``): -alpha |F_i| sign(v_i) per parcel and component, F the net
    force at the start of the sub-step (the contact force kept by the previous sub-step, plus
    gravity), v the velocity then; held constant over the sub-step (DEM ``force=``).  It always
    opposes the motion and vanishes at rest (v = 0) and in equilibrium (F = 0), so the settled state
    is an equilibrium of the undamped contacts; it is used only while a template settles."""
    gM = p.M[:, None] * np.asarray(g, float)[None, :]
    F = dem.F + gM if len(dem.F) == p.n else gM
    return -alpha * np.abs(F) * np.sign(p.v)


def settle(pp: PackingParams) -> Bed:
    """Settle a lattice under gravity (steps 1-3 of the module docstring); no cache."""
    rng = np.random.default_rng(pp.seed)
    n = pp.nx * pp.ny
    r = pp.r * (1.0 + pp.spread * rng.uniform(-1.0, 1.0, n))
    a = pp.pitch
    i, j = np.meshgrid(np.arange(pp.nx), np.arange(pp.ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    # odd rows shifted by a quarter pitch, and a horizontal jitter within the free gap: no stacked
    # columns (which friction would hold up at the square-lattice packing)
    gap = 0.5 * a - r
    jitter = gap * rng.uniform(-0.9, 0.9, n)
    x = np.column_stack([(i + 0.5 + 0.25 * (j % 2 * 2 - 1)) * a + jitter, (j + 0.5) * a])
    x[:, 0] = np.clip(x[:, 0], r * 1.01, pp.nx * a - r * 1.01)
    p = Parcels.from_radii(x, r, pp.depth, rho_p=pp.rho_p, alpha_cp=1.0, alpha_d=1.0)  # true disks
    H = pp.ny * a
    dp = DEMParams.for_parcels(float(p.M.min()), float(r.min()), math.sqrt(2 * pp.g * H), overlap=0.1,
                               restitution=0.1, mu=0.3)
    width = pp.width
    dem = DEM(dp, p, walls=[(0, 0.0, 1.0), (0, width, -1.0), (1, 0.0, 1.0)])
    h = dem.dt_max()
    ke_ref = pp.ke_tol * float(np.sum(p.M * pp.g * p.r))
    steps, status, msg = 0, -1, ""
    g = (0.0, -pp.g)
    # at least the free-fall time of the lattice height before checking the criterion
    t_min = math.sqrt(2 * H / pp.g)
    while steps < pp.max_substeps:
        if pp.damping > 0.0:
            for _ in range(pp.check_every):
                dem.substep(h, force=_local_damping(dem, p, g, pp.damping), accel=g)
        else:
            for _ in range(pp.check_every):
                dem.substep(h, accel=g)
        steps += pp.check_every
        if steps * h >= t_min and p.kinetic_energy() < ke_ref:
            status, msg = 0, f"settled after {steps} DEM sub-steps ({steps * h:.4g} s)"
            break
    else:
        msg = (f"packing: not at rest after the budget of {pp.max_substeps} DEM sub-steps "
               f"(t = {steps * h:.4g} s, KE = {p.kinetic_energy():.3g} J > {ke_ref:.3g} J)")
    top = float(np.max(p.x[:, 1] + p.r))
    rmax = float(r.max())
    phi = _window_fraction(p.x, p.r, width, top, rmax)
    alpha_cp = phi if pp.alpha_cp is None else pp.alpha_cp
    V = parcel_volume(p.r, pp.depth, alpha_cp, pp.alpha_d)
    sf = phi * pp.alpha_d / alpha_cp          # every parcel's V/d is alpha_d/alpha_cp of its disk
    return Bed(x=p.x.copy(), r=p.r.copy(), V=V, width=width, height=top, phi_settled=phi,
               alpha_cp=alpha_cp, solid_fraction=sf, n_substeps=steps,
               kinetic_energy=p.kinetic_energy(), status=status, message=msg, depth=pp.depth,
               rho_p=pp.rho_p, kn=dp.kn * pp.alpha_d / alpha_cp, pairs=dem.nlist.pairs.copy(),
               xi=np.asarray(dem.xi, float).copy(), xi_wall=dem.xi_wall.copy())


def cache_dir() -> Path:
    """``$CAVITYPDE_CACHE``, else ``$XDG_CACHE_HOME/cavitypde``, else ``~/.cache/cavitypde``."""
    env = os.environ.get("CAVITYPDE_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return Path(xdg) / "cavitypde" if xdg else Path.home() / ".cache" / "cavitypde"


_FIELDS = ("x", "r", "V", "width", "height", "phi_settled", "alpha_cp", "solid_fraction",
           "n_substeps", "kinetic_energy", "status", "depth", "rho_p", "kn", "pairs", "xi", "xi_wall")


def prepare_bed(pp: PackingParams, cache: bool = True) -> Bed:
    """The settled template of ``pp``, from the cache when present (written there after settling).

    Only a settled template (status 0) is cached.
    """
    path = cache_dir() / f"bed-{pp.key()}.npz"
    if cache and path.is_file():
        with np.load(path) as z:
            d = {k: z[k] for k in _FIELDS}
            msg = str(z["message"])
        kw = {k: (v if v.ndim else v.item()) for k, v in d.items()}
        return Bed(message=msg, **kw)
    bed = settle(pp)
    if cache and bed.status == 0:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
        np.savez(tmp, message=np.array(bed.message), **{k: np.asarray(getattr(bed, k)) for k in _FIELDS})
        os.replace(tmp, path)
    return bed


def disk_mask(x, centre, radius):
    """True for the centres ``x`` (N, 2) within ``radius`` [m] of ``centre``."""
    c = np.asarray(centre, float)
    return np.hypot(x[:, 0] - c[0], x[:, 1] - c[1]) <= radius


def bed_mask(x, r, height):
    """True for the parcels whose tops lie below ``height`` [m]."""
    return x[:, 1] + r <= height


def _clipped(parcels, keep):
    out = parcels.copy()
    out.keep(keep)
    out.removed_mass, out.n_removed = 0.0, 0
    return out


def clip_disk(parcels: Parcels, centre, radius) -> Parcels:
    """The parcels whose centres lie within ``radius`` [m] of ``centre`` (a symmetric-case disk)."""
    return _clipped(parcels, disk_mask(parcels.x, centre, radius))


def clip_bed(parcels: Parcels, height) -> Parcels:
    """The parcels whose tops lie below ``height`` [m] (a buried-case bed of height H)."""
    return _clipped(parcels, bed_mask(parcels.x, parcels.r, height))
