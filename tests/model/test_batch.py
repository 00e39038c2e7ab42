"""The vectorised Rosenbrock batch integrator against the scalar symmetric model.

Tolerances.  The reference is :func:`cavitypde.model.symmetric.solve` (LSODA, dimensionless
formulation) at rtol 1e-10, atol 1e-14, whose own error is ~1e-10 and negligible here.  The batch
integrator controls the local error per step at ``rtol``; its global error at t* <= 1 was measured at
0.4-1.6 rtol on S1-S7 and on random cases (all options) for rtol 1e-4 ... 1e-8, so the assertion is
``10 rtol``: a margin of ~6 over what is seen, while an integrator whose error control or Jacobian is
broken misses it by orders of magnitude.  Asserting it at two rtol values also checks that the
error is proportional to the tolerance.
"""

import math

import numpy as np
import pytest

from cavitypde.cases import load_case
from cavitypde.model import symmetric
from cavitypde.model.batch import ORDER, BatchInputs, rhs, rhs_jac, solve_batch
from cavitypde.params import Params

OPTIONS = [dict(thermo=t, leak=l, re_density=r) for t in ("adiabatic", "isothermal")
           for l in ("none", "darcy", "ergun") for r in ("ambient", "local")]


def reference(p):
    return symmetric.solve(p.replace(rtol=1e-10, atol=1e-14), formulation="dimensionless")


def random_params(n, seed):
    """Cases within the ranges of Tables 2-3 (Q_E 5.6e4-4.48e6 J/m/s, R_m0 30-96 mm, d_p 50-1000 um),
    every physics option in turn."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        Q = math.exp(rng.uniform(math.log(5.6e4), math.log(4.48e6)))
        L = rng.uniform(0.030, 0.096)
        d = math.exp(rng.uniform(math.log(50e-6), math.log(1e-3)))
        out.append(Params(Q_E=Q, R_m0=L, d_p=d, n_out=9, **OPTIONS[i % len(OPTIONS)]))
    return out


def max_rel_errors(res, refs):
    eR = max(np.max(np.abs(res.R_star[i] / r.R_star - 1.0)) for i, r in enumerate(refs))
    eP = max(np.max(np.abs(res.P_star[i] / r.P_star - 1.0)) for i, r in enumerate(refs))
    return eR, eP


@pytest.fixture(scope="module")
def s_cases():
    ps = [load_case(f"S{i}", n_out=9).params for i in range(1, 8)]
    # S1 with a short injection (t_inj = t_c/2) run to t* = 2 exercises the switch of q at t_inj*
    ps.append(load_case("S1", n_out=9, t_inj=0.5 * 0.1, t_end_star=2.0).params)
    return ps, [reference(p) for p in ps]


def test_rhs_equals_scaled_dimensional_rhs():
    """The batch's dimensionless right-hand side (arrays of cases, Pi numbers) is the SI one of
    ``symmetric.rhs_dimensional`` (floats, SI coefficients) in the scalings of eq. 3.20."""
    ps = random_params(24, seed=3)
    c = BatchInputs.from_params(ps)
    rng = np.random.default_rng(4)
    R = rng.uniform(0.05, 2.0, c.n)
    V = rng.uniform(-2, 5, c.n)
    P = rng.uniform(0.3, 30, c.n)
    for q in (1.0, 0.0):
        f = np.array(rhs(R, V, P, q, c))
        for i, p in enumerate(ps):
            L, tc = p.L, p.t_c
            dim = symmetric.rhs_dimensional(0.0, (R[i] * L, V[i] * L / tc, P[i] * p.P0), p, q * p.Q_E)
            ref = np.array(dim) * np.array([tc / L, tc * tc / L, tc / p.P0])
            np.testing.assert_allclose(f[:, i], ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())


def test_analytic_jacobian_equals_finite_differences():
    ps = random_params(48, seed=5)
    c = BatchInputs.from_params(ps)
    rng = np.random.default_rng(6)
    y = [rng.uniform(0.05, 2.0, c.n), rng.uniform(-2, 5, c.n), rng.uniform(0.3, 30, c.n)]
    for q in (1.0, 0.0):
        _, J = rhs_jac(*y, q, c)
        J = np.array(J).reshape(2, 3, -1)             # rows (V', P'), columns (R, V, P)
        for col in range(3):
            hstep = 1e-6 * np.abs(y[col]) + 1e-9
            yp = [a.copy() for a in y]
            ym = [a.copy() for a in y]
            yp[col] += hstep
            ym[col] -= hstep
            fd = (np.array(rhs(*yp, q, c))[1:] - np.array(rhs(*ym, q, c))[1:]) / (2 * hstep)
            scale = np.abs(np.array(rhs(*y, q, c))[1:]) / np.abs(y[col]) + np.abs(fd)
            assert np.max(np.abs(J[:, col] - fd) / (scale + 1e-300)) < 1e-6


def test_from_arrays_equals_from_params():
    ps = random_params(12, seed=8)
    a = BatchInputs.from_params([p.replace(thermo="adiabatic", leak="ergun", re_density="ambient") for p in ps])
    b = BatchInputs.from_arrays([p.Q_E for p in ps], [p.R_m0 for p in ps], [p.d_p for p in ps])
    for name in a.__dataclass_fields__:
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-14, err_msg=name)


@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_agrees_with_symmetric_solve_on_S_cases(s_cases, rtol):
    ps, refs = s_cases
    groups = {}
    for i, p in enumerate(ps):   # cases sharing output times run as one batch
        groups.setdefault(tuple(refs[i].t_star), []).append(i)
    for t_star, ix in groups.items():
        res = solve_batch([ps[i] for i in ix], t_star, rtol)
        assert res.success, res.message
        np.testing.assert_allclose(res.t_star, t_star)
        eR, eP = max_rel_errors(res, [refs[i] for i in ix])
        assert eR < 10 * rtol and eP < 10 * rtol, (ix, eR, eP)


def test_agrees_with_symmetric_solve_on_random_cases():
    ps = random_params(24, seed=11)          # 2 of each of the 12 option combinations
    refs = [reference(p) for p in ps]
    rtol = 1e-6
    res = solve_batch(ps, refs[0].t_star, rtol)
    assert res.success, res.message
    eR, eP = max_rel_errors(res, refs)
    assert eR < 10 * rtol and eP < 10 * rtol, (eR, eP)
    # dR*/dt* too, relative to its largest value along each trajectory
    for i, r in enumerate(refs):
        Vref = r.Rdot * r.params.t_c / r.params.L
        assert np.max(np.abs(res.V_star[i] - Vref)) < 10 * rtol * np.max(np.abs(Vref))


def test_observed_order_under_step_refinement():
    """Fixed steps h = 1/n on S4: the error at t* = 1 falls as h^4 (the method's order)."""
    p = load_case("S4", n_out=3).params
    ref = symmetric.solve(p.replace(rtol=1e-12, atol=1e-16), formulation="dimensionless")
    ns = np.array([400, 800, 1600, 3200])
    err = []
    for n in ns:
        b = solve_batch([p], [0.25, 1.0], fixed_steps=n)
        assert b.success and np.all(b.n_rejected == 0) and b.n_steps[0] == n
        err.append(max(abs(b.R_star[0, -1] / ref.R_star[-1] - 1), abs(b.P_star[0, -1] / ref.P_star[-1] - 1)))
    err = np.array(err)
    assert err[-1] > 1e-10          # > 100x the reference's own error (~1e-12)
    slope = -np.polyfit(np.log(ns), np.log(err), 1)[0]
    assert abs(slope - ORDER) < 0.3, (slope, err)


def test_failure_is_reported_per_case():
    ps = [load_case("S4", n_out=9).params, load_case("S1", n_out=9).params]
    res = solve_batch(ps, [0.5, 1.0], 1e-6, max_steps=250)   # S4 needs ~190 step attempts, S1 ~320
    assert res.status.tolist() == [0, -1] and not res.success
    assert np.isfinite(res.R_star[0]).all() and np.isnan(res.R_star[1, -1])
    assert 0 < res.t_fail[1] < 1 and np.isnan(res.t_fail[0])
    assert "1 of 2 cases failed" in res.message


def test_bad_input():
    with pytest.raises(Exception, match="leak"):
        solve_batch([load_case("S1", leak="transient").params], [1.0])
    with pytest.raises(Exception, match="t_star_out"):
        solve_batch([load_case("S1").params], [-1.0])
