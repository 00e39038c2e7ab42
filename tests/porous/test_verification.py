"""The porous verification problems for ``cavitypde verify``: they pass on the solvers and fail when the
tolerance is out of reach (so the checks can fail)."""

import pytest

from cavitypde.porous import verification as v


@pytest.mark.parametrize("law", ["darcy", "ergun-ambient"])
def test_radial_order_check(law):
    c = v.radial_order(law)
    assert c.passed and c.success and c.kind == "order" and 1.9 < c.value < 2.1, c
    strict = v.radial_order(law, tolerance=2.5)
    assert not strict.passed and "< 2.5" in strict.message


def test_flux_uniformity_and_bipolar_checks():
    f = v.flux_uniformity()
    assert f.passed and f.value < 1e-6
    b = v.bipolar_2d()
    assert b.passed and b.value < 1e-2 and b.details["order"] > 0.6, b
    assert {"name", "value", "tolerance", "passed", "metric"} <= set(vars(b))
