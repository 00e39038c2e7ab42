"""The physics kernels: exactness of the Forchheimer root (also at overflow scale), float/array
equality, the exact Jacobians against central differences, and the layer rule of the model."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from cavitypde.cases import load_case
from cavitypde.model import kernels, symmetric
from cavitypde.model.kernels import forchheimer_root


def test_forchheimer_root_solves_its_equation_over_the_float_range():
    rng = np.random.default_rng(1)
    S = rng.choice([-1.0, 1.0], 4000) * 10.0 ** rng.uniform(-300, 300, 4000)
    b = 10.0 ** rng.uniform(-300, 300, 4000)
    u = forchheimer_root(S, b)
    assert np.all(np.isfinite(u)) and np.all(np.sign(u) == np.sign(S))
    # residual of u (1 + b|u|) = S, written so that it cannot overflow: u/S + (b|u|) u/S = 1
    bu = b * np.abs(u)
    res = u / S * (1.0 + bu) - 1.0
    assert np.max(np.abs(res)) < 1e-14


@pytest.mark.parametrize("S, b, expected", [
    (1e300, 1e300, 1.0),                   # b|S| = 1e600: sqrt(S/b) = 1 (the old form gave 0)
    (-1e300, 1e300, -1.0),
    (1e300, 1e-300, 1e300 / (0.5 + math.hypot(0.5, 1.0))),
    (4.0, 0.0, 4.0),                       # Darcy limit: u = S exactly
    (0.0, 1e300, 0.0),
    (2.0, 1.0, 1.0),                       # 1 (1 + 1) = 2
])
def test_forchheimer_root_exact_values(S, b, expected):
    u = forchheimer_root(S, b)
    assert isinstance(u, float)
    assert u == pytest.approx(expected, rel=4e-16, abs=0)


def test_forchheimer_root_array_equals_float():
    rng = np.random.default_rng(2)
    S = rng.normal(size=50) * 10.0 ** rng.uniform(-5, 5, 50)
    b = 10.0 ** rng.uniform(-5, 5, 50)
    arr = forchheimer_root(S, b)
    assert np.array_equal(arr, [forchheimer_root(float(s), float(bb)) for s, bb in zip(S, b)])


def test_forchheimer_root_against_the_textbook_root():
    """At moderate arguments the overflow-safe form is the textbook 2S/(1 + sqrt(1 + 4b|S|))."""
    rng = np.random.default_rng(3)
    S = rng.normal(size=1000) * 10.0 ** rng.uniform(-6, 6, 1000)
    b = 10.0 ** rng.uniform(-6, 6, 1000)
    np.testing.assert_allclose(forchheimer_root(S, b), 2 * S / (1 + np.sqrt(1 + 4 * b * np.abs(S))), rtol=4e-15)


def test_317_is_the_forchheimer_root_of_its_quadratic():
    rng = np.random.default_rng(4)
    R = rng.uniform(1e-3, 0.05, 200)
    R_m = R * rng.uniform(1.001, 30, 200)
    P = 1e5 * rng.uniform(0.5, 20, 200)
    mob, b0 = 1e-10 / 1.8e-5, 3.0
    lnr = np.log(R_m / R)
    u = kernels.ergun_317_velocity(R, R_m, lnr, P, 1e5, mob, b0)
    # (1/mobility) [u R ln + b0 u|u| R (1 - R/R_m)] = P - P0
    lhs = (u * R * lnr + b0 * u * np.abs(u) * R * (1 - R / R_m)) / mob
    np.testing.assert_allclose(lhs, P - 1e5, rtol=1e-12)


@pytest.mark.parametrize("opts", [{}, {"re_density": "local"}, {"leak": "darcy"}, {"leak": "none"},
                                  {"thermo": "isothermal"}])
@pytest.mark.parametrize("formulation", ["dimensional", "dimensionless"])
def test_symmetric_jacobian_equals_central_differences(opts, formulation):
    p = load_case("S4", **opts).params
    c = symmetric.coefficients(p, formulation)
    L, tc = (1.0, 1.0) if formulation == "dimensionless" else (p.L, p.t_c)
    y = np.array([0.4 * L, 0.3 * L / tc, 3.0 * (1.0 if formulation == "dimensionless" else p.P0)])
    for q in (1.0, 0.0):
        f, J = kernels.symmetric_rhs_jac(*map(float, y), q, c)
        assert np.allclose(f, kernels.symmetric_rhs(*map(float, y), q, c), rtol=1e-15)
        J = np.array(J).reshape(2, 3)
        for col in range(3):
            h = 1e-6 * abs(y[col])
            yp, ym = y.copy(), y.copy()
            yp[col] += h
            ym[col] -= h
            fd = (np.array(kernels.symmetric_rhs(*yp, q, c)) - np.array(kernels.symmetric_rhs(*ym, q, c)))[1:] / (2 * h)
            scale = np.abs(np.array(f[1:])) / abs(y[col]) + 1e-300
            assert np.all(np.abs(J[:, col] - fd) <= 1e-6 * np.maximum(np.abs(fd), scale)), (col, J[:, col], fd)


def test_model_imports_no_higher_layer():
    """Nothing under model/ imports porous, pic, drivers, io, plot, cli or FiPy (lazy imports included)."""
    root = Path(__file__).resolve().parents[2] / "src" / "cavitypde" / "model"
    banned = ("cavitypde.porous", "cavitypde.pic", "cavitypde.drivers", "cavitypde.io", "cavitypde.plot",
              "cavitypde.cli", "cavitypde.verify", "fipy", "matplotlib")
    for f in root.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for n in names:
                assert not n.startswith(banned), f"{f.name} imports {n}"
            assert not any(n.startswith("scipy") and "._" in n for n in names), f"{f.name} imports private {names}"
