"""The porous verification problems for ``cavitypde verify``: they pass on the solvers and fail when the
tolerance is out of reach (so the checks can fail).  Kept short: the full-size numbers are asserted in
test_radial.py and test_bed2d.py."""

from cavitypde.porous import verification as v


def test_radial_order_check():
    c = v.radial_order("ergun-ambient")
    assert c.passed and c.success and c.kind == "order" and 1.9 < c.value < 2.1, c
    strict = v.radial_order("ergun-ambient", cells=(25, 50), tolerance=2.5)
    assert not strict.passed and "< 2.5" in strict.message


def test_flux_uniformity_and_bipolar_checks():
    f = v.flux_uniformity(cells=50)
    assert f.passed and f.value < 1e-6
    # a coarse pair (resolution 16, 32; error 1.25e-2 at 32) against a 2% bound passes, against 1% fails
    b = v.bipolar_2d(resolutions=(16, 32), tolerance=2e-2)
    assert b.passed and b.value < 2e-2 and b.details["order"] > 0.6, b
    assert {"name", "value", "tolerance", "passed", "metric"} <= set(vars(b))
    tight = v.bipolar_2d(resolutions=(16, 32), tolerance=1e-2)
    assert not tight.passed and "> 0.01" in tight.message
