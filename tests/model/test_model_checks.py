"""The closed model's verification problems (registered by ``cavitypde verify``): they pass, they
report what they measure, and they fail when an equation is broken."""

import math

import pytest

from cavitypde.model import kernels, verification


@pytest.mark.parametrize("name", list(verification.PROBLEMS))
def test_problem_passes_with_a_stated_metric(name):
    c = verification.PROBLEMS[name]()
    assert isinstance(c, verification.Check)
    assert c.name == f"model.{name}" and c.metric and c.detail
    assert math.isfinite(c.value) and 0 <= c.value <= c.tolerance and c.passed


def test_energy_check_fails_on_a_broken_pressure_equation(monkeypatch):
    """A 1e-4 error in the source term of 3.7 breaks the energy invariant far beyond its tolerance."""
    orig = kernels.pressure_rate
    monkeypatch.setattr(kernels, "pressure_rate",
                        lambda P, A, F, s, g, k: orig(P, A, F, s * (1 + 1e-4), g, k))
    c = verification.energy_symmetric()
    assert not c.passed and c.value > 100 * c.tolerance


def test_mass_check_fails_on_a_broken_isothermal_factor(monkeypatch):
    orig = kernels.pressure_rate
    monkeypatch.setattr(kernels, "pressure_rate", lambda P, A, F, s, g, k: orig(P, A, F, s, g, k * (1 + 1e-4)))
    c = verification.mass_isothermal()
    assert not c.passed

