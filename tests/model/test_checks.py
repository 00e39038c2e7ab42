"""The one validator (:mod:`cavitypde.checks`): message format, bounds, types."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cavitypde import checks
from cavitypde.errors import CavityInputError


def _msg(fn, *a, **k):
    with pytest.raises(CavityInputError) as e:
        fn(*a, **k)
    return str(e.value)


def test_message_is_one_line_with_name_value_and_range():
    assert _msg(checks.positive, "d_p", -1.0) == "d_p = -1.0 is out of range: accepted > 0 (finite)"
    assert _msg(checks.choice, "law", "x", ("darcy", "ergun"), what="is unknown") == \
        "law = 'x' is unknown: accepted darcy | ergun"
    assert _msg(checks.in_range, "alpha_g", 1.0, 0.0, 1.0, lo_open=True, hi_open=True) == \
        "alpha_g = 1.0 is out of range: accepted 0 < alpha_g < 1"
    assert _msg(checks.integer, "n", 0, 1, 9) == "n = 0 is out of range: accepted 1 <= n <= 9"


@pytest.mark.parametrize("v", [0.0, -1e-300, math.nan, math.inf, True, "1", None])
def test_positive_rejects(v):
    with pytest.raises(CavityInputError):
        checks.positive("x", v)


@pytest.mark.parametrize("v", [1, 1e-300, np.float64(2.0), np.float32(2.0), np.int64(3)])
def test_positive_accepts_python_and_numpy_numbers(v):
    checks.positive("x", v)


def test_bounds_open_and_closed():
    checks.in_range("e", 1.0, 0.0, 1.0, lo_open=True)          # 0 < e <= 1: 1 accepted
    checks.in_range("mu", 0.0, 0.0, 1e3)                       # closed at 0
    with pytest.raises(CavityInputError):
        checks.in_range("e", 0.0, 0.0, 1.0, lo_open=True)
    with pytest.raises(CavityInputError):
        checks.in_range("a", 1.0, 0.0, 1.0, hi_open=True)
    checks.in_range("x", -5.0, hi=0.0)                         # one-sided


@pytest.mark.parametrize("v", [2.0, True, np.float64(3.0)])
def test_integer_rejects_floats_and_bools(v):
    with pytest.raises(CavityInputError):
        checks.integer("n", v, 1)


def test_integer_accepts_numpy_integers():
    checks.integer("n", np.int32(4), 1, 4)


def test_require_and_fail():
    checks.require(True, "x", "anything", 1)
    assert _msg(checks.require, False, "x", "1 <= x", 0) == "x = 0 is out of range: accepted 1 <= x"
    assert _msg(checks.fail, "g", "up", "a ratio") == "g = 'up' is out of range: accepted a ratio"


def test_constants_and_params_use_it():
    from cavitypde.constants import Medium
    from cavitypde.params import Params
    assert _msg(Medium, gamma=1.0) == "gamma = 1.0 is out of range: accepted 1 < gamma <= 5/3"
    assert _msg(Params, Q_E=1.0, d_p=1e-3, R_m0=1.0, thermo="hot") == \
        "thermo = 'hot' is out of range: accepted adiabatic | isothermal"
