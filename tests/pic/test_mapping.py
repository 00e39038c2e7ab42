"""Grid <-> parcel mapping: exact totals everywhere, adjointness, accuracy, alpha_g clips."""

import numpy as np
import pytest

from cavitypde.pic.mapping import (Grid, deposit, gas_fraction, interpolate, pressure_gradient,
                                   stencil)
from cavitypde.pic.parcels import Parcels, collision_radius, parcel_volume, ALPHA_CP, ALPHA_D

BCS = {"walls": ("wall",) * 4, "periodic": ("periodic",) * 4,
       "mixed": ("open", "wall", "periodic", "periodic"), "symmetry-open": ("symmetry", "open") * 2}


def _grid(bc, depth=0.01):
    return Grid(nx=12, ny=7, dx=0.01, dy=0.015, x0=-0.02, y0=0.3, bc=bc, depth=depth)


def _near_edges(g, n, seed):
    """Parcels anywhere, half of them within one cell of a side (and a few on the corners)."""
    rng = np.random.default_rng(seed)
    lx, ly = g.nx * g.dx, g.ny * g.dy
    x = rng.uniform(0, 1, (n, 2)) * [lx, ly]
    k = n // 2
    x[:k, 0] = np.where(rng.random(k) < 0.5, rng.uniform(0, g.dx, k), lx - rng.uniform(0, g.dx, k))
    x[k // 2:k, 1] = np.where(rng.random(k - k // 2) < 0.5, rng.uniform(0, g.dy, k - k // 2),
                              ly - rng.uniform(0, g.dy, k - k // 2))
    x[:4] = [[0, 0], [lx * (1 - 1e-16), ly * (1 - 1e-16)], [0, ly * (1 - 1e-16)], [lx * (1 - 1e-16), 0]]
    return x + [g.x0, g.y0]


@pytest.mark.parametrize("bc", list(BCS))
def test_deposition_conserves_totals_everywhere(bc):
    g = _grid(BCS[bc])
    x = _near_edges(g, 400, 1)
    rng = np.random.default_rng(2)
    V = rng.uniform(1e-9, 3e-9, len(x))
    mom = rng.normal(0, 1, (len(x), 2)) * V[:, None]
    dV = deposit(x, V, g)
    dM = deposit(x, mom, g)
    assert dV.shape == (12, 7) and dM.shape == (2, 12, 7)
    assert np.all(dV >= 0)
    assert abs(dV.sum() - V.sum()) <= 1e-14 * V.sum()
    np.testing.assert_allclose(dM.sum(axis=(1, 2)), mom.sum(axis=0), rtol=0,
                               atol=1e-14 * np.abs(mom).sum())
    idx, w = stencil(x, g)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=4e-16)
    assert np.all(w >= 0)


def test_periodic_edge_wraps_and_wall_folds():
    """A parcel on a periodic side spreads over both ends; on a wall all its weight stays inside."""
    g = _grid(BCS["mixed"])                         # x: open | wall, y: periodic
    x = np.array([[g.x0 + 5.5 * g.dx, g.y0 + 1e-9]])   # at the ylo (periodic) edge, mid x-cell
    d = deposit(x, np.ones(1), g)
    assert d[5, 0] > 0 and d[5, -1] > 0 and d[5, 0] == pytest.approx(d[5, -1], rel=1e-6)
    assert d.sum() == pytest.approx(1.0, abs=1e-15)
    xw = np.array([[g.x0 + g.nx * g.dx - 1e-12, g.y0 + 3.5 * g.dy]])   # on the xhi wall
    dw = deposit(xw, np.ones(1), g)
    assert dw[-1].sum() == pytest.approx(1.0, abs=1e-12)          # folded into the last column


@pytest.mark.parametrize("bc", ["walls", "periodic", "mixed"])
def test_interpolation_is_the_adjoint_of_deposition(bc):
    """sum_c f_c deposit(q)_c = sum_j q_j f(x_j): what a parcel gives the gas, the gas gives it."""
    g = _grid(BCS[bc])
    x = _near_edges(g, 300, 3)
    rng = np.random.default_rng(4)
    f = rng.normal(size=(g.nx, g.ny))
    q = rng.normal(size=len(x))
    lhs = float(np.sum(f * deposit(x, q, g)))
    rhs = float(np.sum(q * interpolate(f, x, g)))
    assert lhs == pytest.approx(rhs, rel=1e-13)


def test_interpolation_is_second_order_and_exact_for_linear_fields():
    def err(n):
        g = Grid(nx=n, ny=n, dx=1.0 / n, dy=1.0 / n, bc=("periodic",) * 4)
        xc = (np.arange(n) + 0.5) / n
        X, Y = np.meshgrid(xc, xc, indexing="ij")
        f = np.sin(2 * np.pi * X) * np.cos(2 * np.pi * Y)
        xp = np.random.default_rng(5).uniform(0, 1, (500, 2))
        ex = np.sin(2 * np.pi * xp[:, 0]) * np.cos(2 * np.pi * xp[:, 1])
        return np.abs(interpolate(f, xp, g) - ex).max()

    e = [err(n) for n in (16, 32, 64)]
    order = np.log2(e[0] / e[2]) / 2
    assert order >= 1.9, e
    g = Grid(nx=10, ny=10, dx=0.1, dy=0.1, bc=("wall",) * 4)
    xc = (np.arange(10) + 0.5) / 10
    X, Y = np.meshgrid(xc, xc, indexing="ij")
    xp = np.random.default_rng(6).uniform(0.15, 0.85, (100, 2))   # stencils inside the grid
    np.testing.assert_allclose(interpolate(3 * X - 2 * Y + 1, xp, g), 3 * xp[:, 0] - 2 * xp[:, 1] + 1,
                               rtol=0, atol=1e-14)


def test_gas_fraction_floor_is_counted():
    g = Grid(nx=4, ny=4, dx=0.01, dy=0.01, bc=("wall",) * 4, depth=0.02)
    x = np.array([[0.015, 0.015]] * 3)
    V = np.full(3, 0.5 * g.cell_volume)              # 1.5 cell volumes spread over 9 cells
    a, a_s, n = gas_fraction(x, V, g, alpha_min=0.4)
    assert a_s.sum() * g.cell_volume == pytest.approx(V.sum(), rel=1e-14)
    assert n == int(np.count_nonzero(1 - a_s < 0.4)) >= 1
    assert np.all(a >= 0.4) and np.all(a[1 - a_s >= 0.4] == (1 - a_s)[1 - a_s >= 0.4])


def test_pressure_gradient_linear_and_walls():
    g = Grid(nx=6, ny=5, dx=0.1, dy=0.2, bc=("open", "open", "wall", "wall"))
    xc = (np.arange(6) + 0.5) * 0.1
    yc = (np.arange(5) + 0.5) * 0.2
    X, Y = np.meshgrid(xc, yc, indexing="ij")
    gp = pressure_gradient(1e5 + 300 * X + 50 * Y, g)
    np.testing.assert_allclose(gp[0, 1:-1], 300.0, rtol=1e-9)
    np.testing.assert_allclose(gp[1, :, 1:-1], 50.0, rtol=1e-9)
    np.testing.assert_allclose(gp[1, :, 0], 25.0, rtol=1e-9)       # mirror: dP/dn = 0 on the wall


def test_collision_radius_eq_6_1():
    V = np.array([1e-9, 4e-9])
    r = collision_radius(V, depth=0.01)
    np.testing.assert_allclose(r, np.sqrt(ALPHA_CP / ALPHA_D) * np.sqrt(V / (np.pi * 0.01)), rtol=1e-15)
    np.testing.assert_allclose(parcel_volume(r, 0.01), V, rtol=1e-14)
    assert ALPHA_CP == pytest.approx(0.9069, abs=1e-4)
    p = Parcels.from_radii([[0, 0], [1, 1]], r, 0.01)
    np.testing.assert_allclose(p.M, 2500.0 * V, rtol=1e-14)
    np.testing.assert_allclose(p.I, 0.5 * p.M * r**2, rtol=1e-15)


@pytest.mark.parametrize("bc", list(BCS))
def test_compiled_mapping_equals_the_numpy_oracle(monkeypatch, bc):
    """The loop kernels (numba-compiled when numba is installed, the plain-Python loops otherwise)
    give the numpy stencil (same cells, weights to 1e-12), deposition (scalar and vector, to 1e-12 of
    the totals) and interpolation (to 1e-12 of the field's scale), for parcels near every side and
    corner and outside the domain (mapped on the boundary row)."""
    from cavitypde.pic import _compiled

    if not _compiled.AVAILABLE:
        monkeypatch.setattr(_compiled, "AVAILABLE", True)
        for name in ("stencil_kernel", "deposit_kernel", "interpolate_kernel", "cell_pairs_kernel",
                     "pair_kernel", "predict_kernel", "correct_kernel", "exchange_kernel", "pair_damping_kernel"):
            monkeypatch.setattr(_compiled, "compiled_" + name, getattr(_compiled, name))
    g = _grid(BCS[bc])
    x = _near_edges(g, 400, 7)
    x[-10:] += [[0.3 * g.dx * (k - 5), -0.4 * g.dy * (k - 4)] for k in range(10)]   # some outside
    rng = np.random.default_rng(8)
    V = rng.uniform(1e-9, 3e-9, len(x))
    mom = rng.normal(0, 1, (len(x), 2)) * V[:, None]
    fields = rng.normal(0, 1, (2, g.nx, g.ny))
    out = []
    for off in ("1", "0"):
        monkeypatch.setenv("CAVITYPDE_NO_NUMBA", off)
        assert _compiled.use_compiled() == (off == "0")
        st = stencil(x, g)
        out.append((st, deposit(x, V, g, st), deposit(x, mom, g, st), interpolate(fields[0], x, g, st),
                    interpolate(fields, x, g, st), gas_fraction(x, V, g, 0.2, st)))
    (s0, v0, m0, f0, F0, a0), (s1, v1, m1, f1, F1, a1) = out
    np.testing.assert_array_equal(s1[0], s0[0])
    np.testing.assert_allclose(s1[1], s0[1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v1, v0, rtol=0, atol=1e-12 * V.sum())
    np.testing.assert_allclose(m1, m0, rtol=0, atol=1e-12 * np.abs(mom).sum())
    np.testing.assert_allclose(f1, f0, rtol=0, atol=1e-12 * np.abs(fields).max())
    np.testing.assert_allclose(F1, F0, rtol=0, atol=1e-12 * np.abs(fields).max())
    assert f1.shape == f0.shape and F1.shape == F0.shape == (len(x), 2)
    np.testing.assert_allclose(a1[0], a0[0], rtol=0, atol=1e-12)
    assert a1[2] == a0[2]
