"""The loop head of the implicit porous marches (:class:`cavitypde.porous.problem.StepBudget`)."""

from __future__ import annotations

import numpy as np

from cavitypde.porous.exact import Medium
from cavitypde.porous.problem import StepBudget
from cavitypde.porous.radial import solve_transient


def test_budget_counts_steps_and_stops_at_t_end():
    b = StepBudget(1.0, 10, "demo")
    t, n = 0.0, 0
    while b.running(t):
        t += 0.25
        n += 1
    assert n == 4 and b.steps == 4 and b.status == 0 and b.message == "reached t_end"


def test_budget_exhausted_is_a_failure_saying_where_and_when():
    b = StepBudget(1.0, 3, "demo")
    t = 0.0
    while b.running(t):
        t += 0.1
    assert b.status == -1 and b.message == "demo: more than 3 steps at t = 0.3 s"


def test_fail_keeps_the_message():
    b = StepBudget(1.0, 3, "demo", message="success")
    assert b.message == "success"
    b.fail("demo failed at t = 0 s")
    assert (b.status, b.message) == (-1, "demo failed at t = 0 s")


def test_radial_transient_reports_the_exhausted_budget_with_the_history():
    med = Medium(d_p=1e-3)
    run = solve_transient(0.05, 0.5, 2e5, med, "darcy", t_end=1.0, cells=8, max_steps=3)
    assert run.status == -1 and not run.success
    assert run.message.startswith("porous ring transient (darcy): more than 3 steps at t = ")
    assert run.t.size == 4 and np.all(np.diff(run.t) > 0)      # the 3 steps taken are kept
