"""NumPy scalars are accepted wherever the Python number is (the checks of cavitypde.checks), with the same
result and Python numbers in what is stored; bool, NaN, inf and out-of-range values are still refused in
one line naming the field.

The NumPy values are exact in float32 (0.0625, 1.5, 2**-30, ...), so that the two results must be equal.
"""

import json
import math

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.params import Params

NAN, INF = math.nan, math.inf
#: a cheap buried case (the set-up solves its per-direction model to 0.0625 t_c)
BURIED = Params(Q_E=5.6e5, D_b=0.032, d_p=9e-5, geometry="buried", t_end_star=0.125, n_dir=16)


def _refused(call, field, *bad):
    for v in bad:
        with pytest.raises(CavityInputError, match=field) as e:
            call(v)
        assert "\n" not in str(e.value), v


def _python_numbers(d):
    """True if every number in the (nested) plain data ``d`` is a Python int, float or bool."""
    if isinstance(d, dict):
        return all(_python_numbers(v) for v in d.values())
    if isinstance(d, (list, tuple)):
        return all(_python_numbers(v) for v in d)
    return not isinstance(d, np.generic)


def test_params_fields():
    P = Params
    py = P(Q_E=56000, d_p=2.0**-13, R_m0=0.03125, n_dir=16, n_out=50, t_end_star=0.5)
    nps = P(Q_E=np.int64(56000), d_p=np.float32(2.0**-13), R_m0=np.float64(0.03125), n_dir=np.int64(16),
            n_out=np.int32(50), t_end_star=np.float32(0.5))
    assert nps == py and nps.to_dict() == py.to_dict() and _python_numbers(nps.to_dict())
    assert json.dumps(nps.to_dict()) == json.dumps(py.to_dict())
    base = dict(Q_E=56000.0, d_p=9e-5, R_m0=0.032)
    _refused(lambda v: P(**base, n_dir=v), "n_dir", True, np.float32(16.0), 4)
    _refused(lambda v: P(**{**base, "d_p": v}), "d_p", True, np.float32(NAN), NAN, INF, -1.0)


def test_setup_case_cells_t_end_star_half_width():
    from cavitypde.pic.cavity import setup_case

    py = setup_case(BURIED, cells=40, t_end_star=0.0625, half_width=0.0625, n_out=3)
    nps = setup_case(BURIED, cells=np.int64(40), t_end_star=np.float32(0.0625), half_width=np.float32(0.0625),
                     n_out=np.int64(3))
    assert nps.to_dict() == py.to_dict() and _python_numbers(nps.to_dict())
    assert json.dumps(nps.to_dict()) == json.dumps(py.to_dict())
    assert type(nps.gas.nx) is int and nps.packing.key() == py.packing.key()
    _refused(lambda v: setup_case(BURIED, cells=v), "cells", True, 7, 2001, 12.5, np.float64(40.0))
    _refused(lambda v: setup_case(BURIED, t_end_star=v), "t_end_star", True, NAN, INF, 0.0, 1e4, np.float32(NAN))
    _refused(lambda v: setup_case(BURIED, half_width=v), "half_width", True, NAN, INF, 0.001, np.float32(2.0))
    _refused(lambda v: setup_case(BURIED, n_out=v), "n_out", True, 1, 3.0)
    _refused(lambda v: setup_case(BURIED, parcels_per_cell=v), "parcels_per_cell", True, NAN, 32.0)
    _refused(lambda v: setup_case(BURIED, cell=v), "cell", True, NAN, 1.0)
    _refused(lambda v: setup_case(BURIED, below=v), "below", True, NAN, 2.0)


def test_gas_params():
    from cavitypde.pic.params import GasParams

    kw = dict(nx=8, ny=4, lx=0.5, ly=0.25, cfl=0.25, gamma=1.5, Q_E=2.0, r_inj=0.0625, max_steps=100, p_far=1e5)
    nkw = dict(nx=np.int64(8), ny=np.int32(4), lx=np.float32(0.5), ly=np.float64(0.25), cfl=np.float32(0.25),
               gamma=np.float32(1.5), Q_E=np.float32(2.0), r_inj=np.float32(0.0625), max_steps=np.int64(100),
               p_far=np.float32(1e5))
    py, nps = GasParams(**kw), GasParams(**nkw)
    assert nps == py and nps.to_dict() == py.to_dict() and _python_numbers(nps.to_dict())
    assert py.t_inj == INF  # the default: the injection never stops
    _refused(lambda v: GasParams(**{**kw, "nx": v}), "nx", True, 0, np.float32(8.0))
    _refused(lambda v: GasParams(**{**kw, "cfl": v}), "cfl", True, NAN, np.float32(1.5))
    _refused(lambda v: GasParams(**{**kw, "lx": v}), "lx", True, NAN, INF, 0.0)
    _refused(lambda v: GasParams(**{**kw, "gamma": v}), "gamma", True, NAN, INF, 1.0)
    _refused(lambda v: GasParams(**{**kw, "r_inj": v}), "r_inj", True, NAN, 1.0)
    _refused(lambda v: GasParams(**{**kw, "max_steps": v}), "max_steps", True, 0, 10.0)
    _refused(lambda v: GasParams(**{**kw, "p_far": v}), "p_far", True, NAN, np.float32(-1.0))


def test_parcel_params_alpha_g_min():
    from cavitypde.pic.parcels import ParcelParams

    py = ParcelParams(d_p=2.0**-12, depth=0.0078125, alpha_g_min=0.25)
    nps = ParcelParams(d_p=np.float32(2.0**-12), depth=np.float32(0.0078125), alpha_g_min=np.float32(0.25))
    assert nps == py and all(type(getattr(nps, k)) is float for k in ("d_p", "depth", "alpha_g_min"))
    _refused(lambda v: ParcelParams(d_p=1e-3, alpha_g_min=v), "alpha_g_min", True, NAN, 0.0, 1.0, np.float32(1.5))


def test_packing_params_key(monkeypatch):
    """... and the key of Python values is the one of 432e3c9 (before the NumPy scalars), so that the
    templates cached on users' disks stay valid (it changes only with packing.ALGORITHM)."""
    from cavitypde.pic.packing import PackingParams

    monkeypatch.setenv("CAVITYPDE_NO_NUMBA", "1")           # (the key names the kernels)
    py = PackingParams(nx=10, ny=12, r=2.0**-10, seed=1, damping=0.25, spread=0.125)
    assert py.key() == "1402a5abbcf7f02d743e773b1a494182"
    assert PackingParams().key() == "9cc71aa9a5c5cddc89d723be4d6f2cbd"
    nps = PackingParams(nx=np.int64(10), ny=np.int32(12), r=np.float32(2.0**-10), seed=np.int64(1),
                        damping=np.float32(0.25), spread=np.float32(0.125))
    assert nps.key() == py.key() and type(nps.nx) is int and type(nps.r) is float
    _refused(lambda v: PackingParams(nx=v), "nx", True, 0, 2001, np.float64(10.0))
    _refused(lambda v: PackingParams(seed=v), "seed", True, -1, 1.0)
    _refused(lambda v: PackingParams(damping=v), "damping", True, NAN, 1.0)
    _refused(lambda v: PackingParams(spread=v), "spread", True, NAN, 0.5, 10**400)


def test_coupling_alpha_pack():
    from cavitypde.pic.coupling import CoupledStepper
    from cavitypde.pic.dem import DEMParams
    from cavitypde.pic.params import GasParams
    from cavitypde.pic.parcels import ParcelParams, Parcels

    gp = GasParams(nx=4, ny=4, lx=0.4, ly=0.4, bc="periodic")
    pp = ParcelParams(d_p=1e-3, depth=0.01)
    p = Parcels.from_radii([[0.2, 0.2]], 1e-3, 0.01)
    dp = DEMParams.for_parcels(p.M[0], 1e-3, 1.0)
    W = np.zeros((4, 4, 4))
    W[0], W[3] = 1.18, 1e5

    def make(a):
        return CoupledStepper(gp, pp, dp, p, W.copy(), alpha_pack=a)

    st = make(np.float32(0.375))
    assert st.alpha_pack == 0.375 and type(st.alpha_pack) is float
    _refused(make, "alpha_pack", True, NAN, 0.0, 1.0)


def test_porous_radial_tol_and_growth():
    from cavitypde.porous import exact, radial

    med = exact.Medium(d_p=9e-5, alpha_g=np.float32(0.375))
    assert med == exact.Medium(d_p=9e-5, alpha_g=0.375) and type(med.alpha_g) is float
    ring = (0.01, 0.05, 3e5, med, "darcy")
    a = radial.solve_steady(*ring, cells=10, tol=2.0**-30)
    b = radial.solve_steady(*ring, cells=10, tol=np.float32(2.0**-30))
    assert (a.sweeps, a.u_l) == (b.sweeps, b.u_l)
    kw = dict(t_end=5e-4, cells=10, dt0=1e-4, dt_max=5e-4)
    a = radial.solve_transient(*ring, growth=1.5, **kw)
    b = radial.solve_transient(*ring, growth=np.float32(1.5), **kw)
    assert np.array_equal(a.t, b.t) and np.array_equal(a.u_l, b.u_l) and a.t.dtype == np.float64
    _refused(lambda v: radial.solve_steady(*ring, cells=10, tol=v), "tol", True, NAN, INF, 1.0)
    _refused(lambda v: radial.solve_transient(*ring, growth=v, **kw), "growth", True, NAN, INF, 11.0)
    _refused(lambda v: exact.Medium(d_p=9e-5, alpha_g=v), "alpha_g", True, NAN, 1.0, 10**400)


def test_verify_cfl_and_cells():
    from cavitypde.verify import check_cells, check_cfl

    check_cfl(np.float32(0.5))
    check_cfl(np.float64(1.0))
    check_cells("sod-x", np.int64(100))
    _refused(check_cfl, "cfl", True, NAN, INF, 0.01, 2.0, np.float32(1.5), 10**400)
    _refused(lambda v: check_cells("sod-x", v), "cells", True, 0, 100.0)
