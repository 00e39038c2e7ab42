"""The explicit time driver shared by the gas and the coupled solvers."""

import io
import math

import numpy as np
import pytest

from cavitypde.pic.driver import march
from cavitypde.pic.gas import solve
from cavitypde.pic.params import GasParams
from cavitypde.progress import Progress


class Decay:
    """dy/dt = -y by explicit Euler: a model with a known step count."""

    def __init__(self, dt=0.1, bad_at=None):
        self.y, self.dt, self.bad_at, self.rec, self.steps = 1.0, dt, bad_at, [], []

    def max_dt(self, t):
        return self.dt

    def advance(self, dt, t):
        self.steps.append((t, dt))
        if self.bad_at is not None and t >= self.bad_at:
            return "cell (3, 4)"
        self.y *= 1 - dt
        return None

    def record(self, t):
        self.rec.append((t, self.y))


def test_output_times_cuts_and_end_are_hit_exactly():
    m = Decay(0.1)
    out = march(m.max_dt, m.advance, m.record, 1.0, t_eval=[0.0, 0.25, 0.5], cuts=[0.33])
    assert out.status == 0 and out.success and out.message == "reached t_end"
    assert [t for t, _ in m.rec] == [0.0, 0.25, 0.5, 1.0]          # the cut is not recorded
    ends = [t + dt for t, dt in m.steps]
    assert any(e == pytest.approx(0.33, abs=1e-15) for e in ends)
    assert out.t == 1.0 and out.n_steps == len(m.steps)


def test_budget_and_non_finite_guard_say_where_and_when():
    m = Decay(0.1)
    out = march(m.max_dt, m.advance, m.record, 1.0, max_steps=3, where="test")
    assert out.status == -1 and not out.success and out.n_steps == 3
    assert "max_steps = 3" in out.message and "t = 0.3" in out.message
    m = Decay(0.1, bad_at=0.45)
    out = march(m.max_dt, m.advance, m.record, 1.0, where="test")
    assert out.status == -1 and "cell (3, 4)" in out.message and "t = 0.5" in out.message
    assert m.rec[-1][0] == pytest.approx(0.5)                      # last good state recorded
    m = Decay(float("nan"))
    out = march(m.max_dt, m.advance, m.record, 1.0)
    assert out.status == -1 and "time step" in out.message


def test_callback_progress_checkpoint():
    m = Decay(0.1)
    buf = io.StringIO()
    calls = []
    bar = Progress(1.0, "decay", "s", stream=buf, min_interval=0.0)
    out = march(m.max_dt, m.advance, m.record, 1.0, callback=lambda t: t > 0.55, progress=bar,
                checkpoint=lambda t, n: calls.append(n), checkpoint_every=2)
    assert out.status == 1 and out.success and m.rec[-1][0] == pytest.approx(0.6)
    assert calls == [2, 4, 6]
    assert "decay:" in buf.getvalue() and "\r" not in buf.getvalue()


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_gas_non_finite_state_is_a_failed_result():
    """A gas state that turns non-finite ends with status -1 and keeps the last good state."""
    pr = GasParams(nx=4, ny=4, lx=1.0, ly=1.0, bc="wall", p_far=1.0, rho_far=1.0)
    W = np.ones((4, 4, 4))
    W[1:3] = 0.0
    f_d = np.zeros((2, 4, 4))
    f_d[0, 1, 2] = math.inf
    res = solve(pr, W, 0.5, f_d=f_d)
    assert res.status == -1 and not res.success
    assert "non-finite" in res.message and "step 1" in res.message and "t = 0 s" in res.message
    assert np.all(np.isfinite(res.W[-1]))
