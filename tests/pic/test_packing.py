"""Bed preparation: settled solid fraction, bit-for-bit reproducibility, cache, clipping; the
settling-only local damping of the buried templates."""

import dataclasses
import math

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.pic.mapping import Grid, gas_fraction
from cavitypde.pic.packing import PackingParams, cache_dir, clip_bed, clip_disk, prepare_bed, settle

PP = PackingParams(nx=10, ny=7, r=1e-3, spread=0.2, seed=3)


@pytest.fixture(scope="module")
def beds(tmp_path_factory):
    """A template written to a fresh cache, the same seed settled again without the cache, and the
    cached copy read back."""
    folder = tmp_path_factory.mktemp("cache")
    mp = pytest.MonkeyPatch()
    mp.setenv("CAVITYPDE_CACHE", str(folder))
    try:
        first = prepare_bed(PP)
        again = settle(PP)
        cached = prepare_bed(PP)
        files = sorted(p.name for p in folder.iterdir())
    finally:
        mp.undo()
    return first, again, cached, files


def test_settles_to_rest(beds):
    bed = beds[0]
    assert bed.status == 0, bed.message
    M = bed.V * bed.rho_p * bed.alpha_cp / 0.6          # the settling ran with the true disk masses
    assert bed.kinetic_energy < PP.ke_tol * np.sum(M * PP.g * bed.r)
    # 2-D random packing of frictional polydisperse disks: between loose (0.74) and close (0.85)
    assert 0.72 < bed.phi_settled < 0.86


def _deposited_fraction(bed):
    """The kernel-deposited solid fraction on a grid of 2 mm cells, averaged over the cells whose
    kernel support lies inside the walls less r_max and whose centres lie between r_max + h/2 from
    the bottom and 3 r_max below the top."""
    h = 2e-3
    nx, ny = int(np.ceil(bed.width / h)), int(np.ceil(bed.height / h)) + 2
    g = Grid(nx=nx, ny=ny, dx=bed.width / nx, dy=h, bc=("wall",) * 4, depth=bed.depth)
    _, a_s, _ = gas_fraction(bed.x, bed.V, g, 0.01)
    xc = (np.arange(nx) + 0.5) * g.dx
    yc = (np.arange(ny) + 0.5) * g.dy
    rmax = bed.r.max()
    ix = (xc - 1.5 * g.dx > rmax) & (xc + 1.5 * g.dx < bed.width - rmax)
    iy = (yc - 0.5 * g.dy > rmax) & (yc < bed.height - 3 * rmax)
    assert ix.sum() >= 3 and iy.sum() >= 1
    return float(a_s[np.ix_(ix, iy)].mean())


def test_solid_fraction_after_rescaling(beds):
    """0.60 +- 0.02, measured independently of the rescaling's own window (:func:`_deposited_fraction`)."""
    bed = beds[0]
    assert _deposited_fraction(bed) == pytest.approx(0.60, abs=0.02)
    assert bed.solid_fraction == pytest.approx(0.60, abs=1e-12)   # the window of the rescaling


def test_reproducible_bit_for_bit_and_cached(beds):
    first, again, cached, files = beds
    for a in (again, cached):
        assert np.array_equal(first.x, a.x) and np.array_equal(first.r, a.r)
        assert np.array_equal(first.V, a.V) and first.n_substeps == a.n_substeps
    assert files == [f"bed-{PP.key()}.npz"]
    other = PackingParams(nx=10, ny=7, r=1e-3, spread=0.2, seed=4)
    assert other.key() != PP.key()


def test_cache_folder_rules(monkeypatch, tmp_path):
    monkeypatch.delenv("CAVITYPDE_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_dir() == tmp_path / "cavitypde"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_dir().parts[-2:] == (".cache", "cavitypde")
    monkeypatch.setenv("CAVITYPDE_CACHE", str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"


def test_clipping(beds):
    p = beds[0].parcels()
    c = (beds[0].width / 2, beds[0].height / 2)
    disk = clip_disk(p, c, 5e-3)
    assert 0 < disk.n < p.n and np.all(np.hypot(*(disk.x - c).T) <= 5e-3)
    bed = clip_bed(p, 0.01)
    assert 0 < bed.n < p.n and np.all(bed.x[:, 1] + bed.r <= 0.01)
    assert disk.removed_mass == 0.0
    # contact histories follow the clipping: the kept pairs, renumbered
    from cavitypde.pic.dem import DEM, DEMParams
    from cavitypde.pic.packing import bed_mask

    keep = bed_mask(p.x, p.r, 0.01)
    d = DEM(DEMParams(kn=beds[0].kn), bed, walls=beds[0].walls())
    beds[0].restore_contacts(d, keep)
    old = np.flatnonzero(keep)
    kept = {tuple(q) for q in np.asarray(beds[0].pairs) if keep[q[0]] and keep[q[1]]}
    assert {(old[i], old[j]) for i, j in d.nlist.pairs} == kept and len(kept) > 0
    np.testing.assert_array_equal(d.xi_wall, beds[0].xi_wall[keep])


@pytest.mark.parametrize("kw, name", [({"nx": 0}, "nx"), ({"spread": 0.7}, "spread"),
                                      ({"r": -1.0}, "r"), ({"alpha_cp": 2.0}, "alpha_cp"),
                                      ({"ny": 10**6}, "ny"), ({"damping": 1.0}, "damping"),
                                      ({"damping": -0.1}, "damping")])
def test_bad_packing_parameters(kw, name):
    with pytest.raises(CavityInputError, match=f"^{name} = "):
        PackingParams(**kw)


def _column(bed, dp_far, t_end, R_g=2.87, d_p=1e-4):
    """The template resting on a parcel-only wall (a distributor) 12 mm above the gas inlet of a
    column with side walls, gas entering from below through an open side at P0 + dp_far.

    The gas is an ideal gas with R_g = 2.87 J/kg/K (air's / 100) at 1e5 Pa, 295 K: sound speed
    34 m/s, density 118 kg/m^3, so the acoustic CFL step is 10 x air's and the bed's own time scale
    (sqrt(H/g) = 35 ms) is reached in ~2000 gas steps.  Mach < 1e-3: still the low-Mach regime of
    the Ergun law, whose inertial term (18 % here) the reference includes."""
    from cavitypde.pic.coupling import CoupledStepper, solve
    from cavitypde.pic.dem import DEMParams
    from cavitypde.pic.params import GasParams
    from cavitypde.pic.parcels import ParcelParams

    y_w, nx, ny = 12e-3, 8, 14
    rho = 1e5 / (R_g * 295.0)
    gp = GasParams(nx=nx, ny=ny, lx=bed.width, ly=ny * 3e-3, bc=("wall", "wall", "open", "open"),
                   R_g=R_g, p_far=(1e5, 1e5, 1e5 + dp_far, 1e5), rho_far=rho)
    p = bed.parcels()
    p.x[:, 1] += y_w
    W = np.zeros((4, nx, ny))
    W[0], W[3] = rho, 1e5
    pp = ParcelParams(d_p=d_p, depth=bed.depth, gravity=(0.0, -9.81))
    dem = DEMParams(kn=bed.kn, restitution=0.3, mu=0.3, skin=0.2 * bed.r.min())
    # the reference below is the cell balance of the first version of the coupling (local law in
    # every cell, plain faces, cell drag); the coupled defaults (steady, balanced, series edge
    # drag) change the edge cells on purpose: docs/pic_gas.md, "Edges of a parcel bed"
    st = CoupledStepper(gp, pp, dem, p, W, parcel_walls=[(1, y_w, 1.0)], porosity_jump="plain",
                        drag_scheme="cell", edge_drag="local")
    ts = np.linspace(0.6 * t_end, t_end, 9)
    res = solve(st, t_end, t_eval=ts)
    return st, res, gp


def test_bed_below_and_above_minimum_fluidisation(beds):
    """Gas flowing up through a bed of mobile parcels.

    Below minimum fluidisation (0.5 U_mf): the bed stays and the pressure drop across it equals the
    Ergun drop of the cells, mean over the columns of sum_j dy beta_E u/alpha (the local law at each
    cell's deposited alpha_g, measured gas velocity and density: the steady balance
    alpha dP/dy = -beta u) within 2 %, the discretisation error accepted for the fixed bed of the
    gas phase (``verify packed-bed``).  Measured: 62.67 Pa (mean over 18-30 ms, +-1 Pa of residual
    oscillation) against 61.62 Pa, +1.7 %; the Di Felice part of the blend adds 0.5 %.
    Above (about 2 U_mf): the drop plateaus at the bed weight per area sum(M) g/(W d) within 5 %."""
    from cavitypde.pic.drag import ergun_beta

    bed = beds[0]
    weight = float(np.sum(bed.V * bed.rho_p) * 9.81 / (bed.width * bed.depth))
    # below: the fixed-bed drop is half the weight
    st, res, gp = _column(bed, 0.5 * weight + 40.0, 0.03)
    assert res.status == 0, res.message
    a = res.alpha_g[-1]
    solid = np.nonzero(a.mean(axis=0) < 0.999)[0]
    j0, j1 = solid[0] - 1, solid[-1] + 1                       # gas-only rows either side
    P = res.W[:, 3].mean(axis=1)                                # (nt, ny) row means
    dP = float(np.mean(P[:, j0] - P[:, j1]))
    W = res.W[-1]
    rows = slice(j0 + 1, j1)
    cell = gp.dy * ergun_beta(a[:, rows], W[0][:, rows], np.abs(W[2][:, rows]), 1e-4, 1.81e-5) \
        * W[2][:, rows] / a[:, rows]
    ref = float(cell.sum(axis=1).mean())
    assert np.abs(np.array(res.v_p[-1])).max() < 1e-3          # the bed has not moved
    assert dP == pytest.approx(ref, rel=0.02), (dP, ref, weight)
    assert 0.3 * weight < dP < 0.7 * weight
    # above: drive for twice the weight through the fixed bed
    st, res, gp = _column(bed, 2.0 * weight + 150.0, 0.02)   # measured 1.008 ... 0.996 of it
    assert res.status == 0, res.message
    P = res.W[:, 3].mean(axis=1)
    dP = float(np.mean(P[:, 1] - P[:, -2]))
    assert dP == pytest.approx(weight, rel=0.05), (dP, weight)



def test_settled_bed_with_gas_at_rest_stays_at_rest(beds):
    """The template under gravity on its floor (with its contact histories), air at rest: contacts,
    drag, pressure force and nozzling add no motion.  The parcels start at rest in the settled
    overlaps; after 100 coupled steps they move slower than the speed scale of the rest criterion,
    sqrt(2 ke_tol g r), and so does the gas (the drag locks it to the parcels' residual motion: its
    relaxation time alpha rho_g/beta is ~1e-6 s), and no parcel has moved 1e-3 r.
    (Without the tangential histories friction is lost at the restart and the bed slumps at mm/s.)"""
    from cavitypde.pic.coupling import CoupledStepper, solve
    from cavitypde.pic.dem import DEMParams
    from cavitypde.pic.params import GasParams
    from cavitypde.pic.parcels import ParcelParams

    bed = beds[0]
    nx, ny = 8, 8
    gp = GasParams(nx=nx, ny=ny, lx=bed.width, ly=ny * 3e-3, bc=("wall", "wall", "wall", "open"))
    p = bed.parcels()
    W = np.zeros((4, nx, ny))
    W[0], W[3] = 1.18, 1e5
    st = CoupledStepper(gp, ParcelParams(d_p=1e-4, depth=bed.depth, gravity=(0.0, -9.81)),
                        DEMParams(kn=bed.kn, restitution=0.1, mu=0.3, skin=0.2 * bed.r.min()), p, W)
    st.restore_contacts(bed)
    v_scale = float(np.sqrt(2 * PP.ke_tol * 9.81 * bed.r.mean()))
    res = solve(st, 100 * st.max_dt(), t_eval=[0.0])
    assert res.status == 0 and st.dem.n_substeps >= 100
    assert np.abs(res.v_p[0]).max() == 0.0
    assert np.abs(p.v).max() < v_scale, (np.abs(p.v).max(), v_scale)
    assert np.abs(res.W[-1, 1:3]).max() < v_scale
    assert np.abs(p.x - bed.x).max() < 1e-3 * bed.r.min()


# ------------------------------------------------------------------ settling-only local damping
#: a smaller bed than PP (the settling costs ~ nx ny^2 sub-step-parcels)
PPD = dataclasses.replace(PP, nx=8, ny=6, damping=0.3)


@pytest.fixture(scope="module")
def damped():
    """The template of PPD settled with the local damping of the buried templates, and twice its
    first 600 sub-steps (a budget that ends before the rest: status -1, same trajectory)."""
    short = dataclasses.replace(PPD, max_substeps=600)
    return settle(PPD), (settle(short), settle(short))


def test_local_damping_force():
    """-alpha |F + M g| sign(v) per component: it opposes the motion (power <= 0 for every parcel),
    vanishes for a parcel at rest, and is alpha times the net force in size."""
    from cavitypde.pic.dem import DEM, DEMParams
    from cavitypde.pic.packing import _local_damping
    from cavitypde.pic.parcels import Parcels

    rng = np.random.default_rng(1)
    x = np.column_stack([np.arange(6) * 5e-3 + 3e-3, np.full(6, 3e-3)])
    p = Parcels.from_radii(x, np.full(6, 1e-3), 0.01, rho_p=2500.0, alpha_cp=1.0, alpha_d=1.0)
    p.v = rng.normal(size=(6, 2))
    p.v[2] = 0.0
    dem = DEM(DEMParams(kn=1e4), p)
    dem.F = rng.normal(size=(6, 2)) * 1e-4
    g = (0.0, -9.81)
    f = _local_damping(dem, p, g, 0.3)
    net = dem.F + p.M[:, None] * np.array(g)
    np.testing.assert_allclose(np.abs(f), 0.3 * np.abs(net) * (p.v != 0), rtol=1e-15)
    assert np.all(f * p.v <= 0.0) and np.all(f[2] == 0.0)


def test_damped_settling_rest_fraction_and_reproducibility(damped):
    """The damped settling meets the same rest criterion (KE < ke_tol sum(M g r) after at least the
    free-fall time of the lattice), reaches a 2-D random packing (0.72 < phi < 0.86), 0.60 +- 0.02
    deposited solid fraction after the rescaling, and is the same bit for bit from its seed (two runs
    of its first 600 sub-steps); a damped template has its own cache key."""
    bed, (a, b) = damped
    assert bed.status == 0, bed.message
    M = bed.V * bed.rho_p * bed.alpha_cp / 0.6
    assert bed.kinetic_energy < PPD.ke_tol * np.sum(M * PPD.g * bed.r)
    t_settled = float(bed.message.split("(")[1].split(" s)")[0])     # printed with 4 digits
    assert t_settled >= math.sqrt(2 * PPD.ny * PPD.pitch / PPD.g) * (1 - 1e-3)
    assert 0.72 < bed.phi_settled < 0.86
    assert _deposited_fraction(bed) == pytest.approx(0.60, abs=0.02)
    assert a.status == -1 and a.n_substeps == b.n_substeps == 600
    for k in ("x", "r", "V", "xi", "xi_wall", "pairs"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert np.array_equal(a.r, bed.r) and not np.array_equal(a.x, bed.x)
    undamped = dataclasses.replace(PPD, damping=0.0)
    assert undamped.key() != PPD.key()
    assert dataclasses.replace(PP, damping=0.0) == PP              # the default is today's algorithm


def test_damped_template_is_an_undamped_equilibrium(damped):
    """The settled damped template, continued WITHOUT damping at the settling's contact law (with its
    contact histories), stays at rest: over 1000 more sub-steps its kinetic energy stays below the
    rest criterion and decays to 10 % of it, and no parcel moves 5e-2 r_min, half the settling's 10 %
    impact overlap (a state held up by the damping would rearrange, by ~r, once it is off).
    Measured on PP's 10 x 7 bed: 1.2e-2 r_min within 500 sub-steps, then at rest (undamped
    template: 1e-3 r_min)."""
    from cavitypde.pic.dem import DEM, DEMParams
    from cavitypde.pic.parcels import Parcels

    bed = damped[0]
    p = Parcels.from_radii(bed.x.copy(), bed.r.copy(), PPD.depth, rho_p=PPD.rho_p, alpha_cp=1.0, alpha_d=1.0)
    H = PPD.ny * PPD.pitch
    dp = DEMParams.for_parcels(float(p.M.min()), float(p.r.min()), math.sqrt(2 * PPD.g * H), overlap=0.1,
                               restitution=0.1, mu=0.3)
    dem = DEM(dp, p, walls=bed.walls())
    bed.restore_contacts(dem)
    h = dem.dt_max()
    ke_ref = PPD.ke_tol * float(np.sum(p.M * PPD.g * p.r))
    for _ in range(10):
        for _ in range(100):
            dem.substep(h, accel=(0.0, -PPD.g))
        assert p.kinetic_energy() < ke_ref
    assert p.kinetic_energy() < 0.1 * ke_ref
    assert np.abs(p.x - bed.x).max() < 5e-2 * p.r.min()


def test_cache_key_names_the_kernels(monkeypatch):
    """Templates settled by the compiled and by the numpy DEM differ at round-off, so they are cached
    apart (an install with numba never reads a template of one without it, or the reverse)."""
    from cavitypde.pic import _compiled

    monkeypatch.setattr(_compiled, "use_compiled", lambda: True)
    k_compiled = PP.key()
    monkeypatch.setattr(_compiled, "use_compiled", lambda: False)
    assert PP.key() != k_compiled and PP.key() == PP.key()
