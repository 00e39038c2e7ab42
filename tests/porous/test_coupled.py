"""The transient ring coupled to the ODE (leak = "transient")."""

import math

import numpy as np
import pytest

from cavitypde import drivers
from cavitypde.cases import load_case
from cavitypde.errors import CavityInputError
from cavitypde.model import symmetric
from cavitypde.porous import exact
from cavitypde.porous.coupled import MovingRing, solve_transient


@pytest.mark.parametrize("law", ["darcy", "ergun-local", "ergun-ambient"])
def test_lagrangian_ring_steady_limit_second_order(law):
    """The s = r^2 - R^2 formulation: a huge implicit step is the steady state, and its cavity-face flux
    converges to the exact steady flux at second order."""
    med = exact.Medium(d_p=4e-4)
    R, Rm, Pc = 0.01, 0.05, 5e5
    m_ex = float(exact.steady_flux(R, Rm, Pc, med, law, reference=True))
    err = []
    for n in (16, 32, 64):
        ring = MovingRing(Rm**2 - R**2, R, med, law, n, med.P0)
        ring.var.updateOld()
        m_c, m_o, sw = ring.step(Pc, R, dt=1e6, tol=1e-11, max_sweeps=200)
        assert abs(m_o / m_c - 1) < 1e-6  # steady: the outer flux equals the cavity flux
        err.append(abs(m_c / m_ex - 1))
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(orders >= 1.8), (err, orders)


@pytest.mark.parametrize("law", ["darcy", "ergun-local", "ergun-ambient"])
def test_moving_ring_mapping_at_twice_the_radius(law):
    """The s-mesh laid out at R0, stepped to steady state at R = 2 R0: r = sqrt(s + R^2) maps it onto the
    ring [2 R0, sqrt(S + 4 R0^2)], whose exact steady flux is ~60% above the one at R0 -- so a ring
    solved at the wrong radius is off by O(1), not by the mesh error (measured 3e-4 at 64 cells)."""
    med = exact.Medium(d_p=4e-4)
    R0, Rm0, Pc = 0.01, 0.05, 5e5
    S, R = Rm0**2 - R0**2, 2 * R0
    m_ex = float(exact.steady_flux(R, math.sqrt(S + R * R), Pc, med, law, reference=True))
    err = []
    for n in (16, 32, 64):
        ring = MovingRing(S, R0, med, law, n, med.P0)
        ring.var.updateOld()
        m_c, m_o, sw = ring.step(Pc, R, dt=1e6, tol=1e-11, max_sweeps=200)
        assert abs(m_o / m_c - 1) < 1e-6
        err.append(abs(m_c / m_ex - 1))
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(orders >= 1.8) and err[-1] < 1e-3, (err, orders)
    snap = ring.snapshot(1.0, R)
    assert snap.R_m == pytest.approx(math.sqrt(R * R + S), rel=1e-14)
    assert snap.r_faces[0] == pytest.approx(R, rel=1e-14) and snap.m == pytest.approx(m_c, rel=1e-14)


class _RecordingRing(MovingRing):
    """MovingRing that records the cavity radius of every step and of every accepted state."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.stepped, self.accepted = [], []

    def step(self, P_c, R, dt, **kw):
        self.stepped.append(R)
        return super().step(P_c, R, dt, **kw)

    def accept(self, R):
        self.accepted.append((R, self.stepped[-1]))
        super().accept(R)


@pytest.fixture(scope="module")
def short_run():
    import cavitypde.porous.coupled as coupled

    p = load_case("S3").params.replace(t_end_star=0.02, n_out=30, thermo="isothermal", leak="transient")
    rings = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(coupled, "MovingRing", lambda *a, **kw: rings.append(_RecordingRing(*a, **kw)) or rings[-1])
        res = solve_transient(p, cells=10, change=0.05)
    return p, res, rings[0]


def test_coupled_step_moves_the_ring(short_run):
    """Each accepted step was solved on the ring at its end-of-step cavity radius (the secant passes the
    previous iterate's R, which differs from the converged one by the secant tolerance's effect on R)."""
    p, res, ring = short_run
    R_acc, R_step = np.array(ring.accepted).T
    assert R_acc[-1] / p.R0 > 1.05  # the cavity really grew
    np.testing.assert_allclose(R_step, R_acc, rtol=1e-6)


def test_transient_gas_mass_conserved(short_run):
    """Isothermal: cavity gas + ring gas + outflow - injected gas is constant to the solver tolerances."""
    p, res, _ = short_run
    assert res.success and res.model == "transient"
    H = res.extra["steps"]
    bal = H["cavity_gas"] + H["ring_mass"] + H["outflow_gas"] - H["injected_gas"]
    assert np.max(np.abs(bal - bal[0])) < 1e-6 * H["injected_gas"][-1]
    # the ring really stores gas (the buffer): a sizeable share of the injected gas at the end
    assert H["ring_mass"][-1] - H["ring_mass"][0] > 0.05 * H["injected_gas"][-1]


def test_transient_result_shape_and_dispatch(short_run, monkeypatch):
    p, res, _ = short_run
    assert res.t[0] == 0 and res.t[-1] == pytest.approx(p.t_end_star * p.t_c)
    assert np.all(np.diff(res.R) >= 0) and np.all(res.P > 0)
    np.testing.assert_allclose(res.R_m, np.sqrt(res.R**2 + p.R_m0**2 - p.R0**2))
    # the closed model refuses leak=transient (a coupled solve, one-line error); the driver hands it over
    import cavitypde.porous.coupled as coupled

    with pytest.raises(CavityInputError, match="dispatched by cavitypde.drivers.solve_case"):
        symmetric.solve(p)
    monkeypatch.setattr(coupled, "solve_transient", lambda params, progress=None: ("handed over", params.leak))
    assert drivers.solve_case(p) == ("handed over", "transient")


def test_transient_buffers_the_pressure(short_run):
    """Early on the ring soaks up gas that the quasi-steady model lets through: the leak-off at the
    cavity face exceeds the quasi-steady one, so the cavity pressure is lower (section 4.1)."""
    p, res, _ = short_run
    qs = drivers.solve_case(p.replace(leak="resolved"))
    P_qs = np.interp(res.t, qs.t, qs.P)
    assert res.P.max() < P_qs.max()
    assert np.all(res.P[1:] <= P_qs[1:] * (1 + 1e-3))


def test_critical_time_helper():
    from cavitypde.porous.coupled import _critical_time

    t = np.array([0.0, 1.0, 2.0, 3.0])
    P = np.array([1.0, 1.5, 1.005, 1.0]) * 1e5
    # |P*-1| - 0.01 = 0.49 at t=1 and -0.005 at t=2: crossing at 1 + 0.49/0.495
    assert _critical_time(t, P, 1e5, 3.0) == pytest.approx(1 + 0.49 / 0.495)
    assert math.isnan(_critical_time(t, P * np.array([1, 1, 1, 1.5]), 1e5, 3.0))
    assert _critical_time(t, np.full(4, 1e5), 1e5, 3.0) == 0.0
