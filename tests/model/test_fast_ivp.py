"""The performance shims of the symmetric model are held to what they replace.

``symmetric._fast_rhs`` must equal the generic right-hand sides (which carry the physics the other
tests check), and ``_fast_ivp.lean_solve_ivp`` must reproduce ``scipy.integrate.solve_ivp``, with and
without its LSODA shortcut.
"""

import itertools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cavitypde.cases import load_case
from cavitypde.model import _fast_ivp, symmetric

OPTIONS = list(itertools.product(("adiabatic", "isothermal"), ("none", "darcy", "ergun"), ("ambient", "local")))


@pytest.mark.parametrize("thermo, leak, dens", OPTIONS)
@pytest.mark.parametrize("formulation", ["dimensional", "dimensionless"])
def test_fast_rhs_equals_generic(thermo, leak, dens, formulation):
    rng = np.random.default_rng(7)
    for cid in ("S1", "S7"):
        p = load_case(cid, thermo=thermo, leak=leak, re_density=dens).params
        L, tc, P0 = p.L, p.t_c, p.P0
        consts = (p.pis["Pi1"], p.pis["Pi2"], (p.R_m0**2 - p.R0**2) / L**2)
        for q in (1.0, 0.0):
            fast = symmetric._fast_rhs(p, formulation, q)
            for _ in range(20):
                Rs, Vs, Ps = rng.uniform(0.05, 3.0), rng.uniform(-5, 20), rng.uniform(0.2, 8.0)
                if formulation == "dimensional":
                    y = (Rs * L, Vs * L / tc, Ps * P0)
                    ref = symmetric.rhs_dimensional(0.0, y, p, q * p.Q_E)
                else:
                    y = (Rs, Vs, Ps)
                    ref = symmetric.rhs_dimensionless(0.0, y, p, q, consts)
                np.testing.assert_allclose(fast(0.0, y), ref, rtol=1e-13, atol=0)


def _events(P0):
    ev = symmetric._event_pressure(P0)
    return (ev, symmetric._nonphysical)


@pytest.mark.parametrize("method", ["LSODA", "Radau"])
@pytest.mark.parametrize("shortcut", [True, False])
def test_lean_solve_ivp_reproduces_solve_ivp(method, shortcut, monkeypatch):
    if not shortcut:
        monkeypatch.setattr(_fast_ivp._LsodaSteps, "for_solver", classmethod(lambda cls, s: []))
    p = load_case("S2").params
    fun = lambda t, y: symmetric.rhs_dimensional(t, y, p, p.Q_E)
    t_eval = np.geomspace(1e-6, p.t_c, 200)
    scale = np.array([p.L, p.L / p.t_c, p.P0])
    kw = dict(method=method, t_eval=t_eval, rtol=1e-7, atol=1e-12 * scale, events=_events(p.P0))
    ref = solve_ivp(fun, (0.0, p.t_c), [p.R0, 0.0, p.P0], dense_output=True, **kw)
    new = _fast_ivp.lean_solve_ivp(fun, (0.0, p.t_c), [p.R0, 0.0, p.P0], **kw)
    assert new.status == ref.status == 0
    np.testing.assert_allclose(new.t, ref.t, rtol=0, atol=0)
    np.testing.assert_allclose(new.y, ref.y, rtol=1e-12)
    assert len(ref.t_events[0]) >= 1  # S2's pressure falls below P0 before t_c
    np.testing.assert_allclose(new.t_events[0], ref.t_events[0], rtol=1e-12)
    tt = np.linspace(0, p.t_c, 333)
    np.testing.assert_allclose(_fast_ivp.evaluate(new.sol, tt), ref.sol(tt), rtol=1e-12)


def test_lean_solve_ivp_terminal_event():
    p = load_case("S1").params
    fun = lambda t, y: symmetric.rhs_dimensional(t, y, p, p.Q_E)

    def stop(t, y):
        return y[0] - 2 * p.R0
    stop.terminal, stop.direction = True, 1
    kw = dict(method="LSODA", t_eval=np.linspace(0, p.t_c, 50), rtol=1e-8, atol=1e-12, events=(stop,))
    ref = solve_ivp(fun, (0.0, p.t_c), [p.R0, 0.0, p.P0], **kw)
    new = _fast_ivp.lean_solve_ivp(fun, (0.0, p.t_c), [p.R0, 0.0, p.P0], **kw)
    assert ref.status == new.status == 1
    np.testing.assert_allclose(new.t_events[0], ref.t_events[0], rtol=1e-12)
    np.testing.assert_allclose(new.y, ref.y, rtol=1e-12)
