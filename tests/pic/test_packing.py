"""Bed preparation: settled solid fraction, bit-for-bit reproducibility, cache, clipping."""

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.pic.mapping import Grid, gas_fraction
from cavitypde.pic.packing import PackingParams, cache_dir, clip_bed, clip_disk, prepare_bed, settle

PP = PackingParams(nx=12, ny=7, r=1e-3, spread=0.2, seed=3)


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


def test_solid_fraction_after_rescaling(beds):
    """0.60 +- 0.02, measured independently of the rescaling's own window: the kernel-deposited
    solid fraction on a grid of 2 mm cells, averaged over the cells whose kernel support lies
    inside the walls less r_max and whose centres lie between r_max + h/2 from the bottom and 3 r_max
    below the top."""
    bed = beds[0]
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
    sf = a_s[np.ix_(ix, iy)].mean()
    assert sf == pytest.approx(0.60, abs=0.02)
    assert bed.solid_fraction == pytest.approx(0.60, abs=1e-12)   # the window of the rescaling


def test_reproducible_bit_for_bit_and_cached(beds):
    first, again, cached, files = beds
    for a in (again, cached):
        assert np.array_equal(first.x, a.x) and np.array_equal(first.r, a.r)
        assert np.array_equal(first.V, a.V) and first.n_substeps == a.n_substeps
    assert files == [f"bed-{PP.key()}.npz"]
    other = PackingParams(nx=12, ny=7, r=1e-3, spread=0.2, seed=4)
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


@pytest.mark.parametrize("kw, name", [({"nx": 0}, "nx"), ({"spread": 0.7}, "spread"),
                                      ({"r": -1.0}, "r"), ({"alpha_cp": 2.0}, "alpha_cp"),
                                      ({"ny": 10**6}, "ny")])
def test_bad_packing_parameters(kw, name):
    with pytest.raises(CavityInputError, match=f"^{name} = "):
        PackingParams(**kw)
