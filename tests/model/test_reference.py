"""An independent re-implementation of the symmetric model, written from the paper's equations.

Nothing here imports the package's physics: the right-hand side below is the paper's 3.4, 3.7/3.9,
3.13 and 3.14/3.15 typed afresh (with a different but equivalent root formula), integrated with a
different method (Radau) and compared with ``symmetric.solve`` over every option and past t_inj.
"""

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cavitypde.cases import load_case
from cavitypde.model import symmetric


def reference_rhs(t, y, c):
    R, V, P = y
    Rm = math.sqrt(R * R + c["Rm0"] ** 2 - c["R0"] ** 2)
    a = Rm / R - 1.0
    if c["leak"] == "none":
        u = 0.0
    else:
        K = c["ag"] ** 3 * c["dp"] ** 2 / (150.0 * (1.0 - c["ag"]) ** 2)
        S = K / c["mu"] * (P * P - c["P0"] ** 2) / (2.0 * R * P * math.log(1.0 + a))
        if c["leak"] == "darcy":
            u = S
        else:
            rho = c["rho0"] * (P / c["P0"] if c["local"] else 1.0)
            b = (1.75 / 150.0) * rho * c["dp"] / (c["mu"] * (1.0 - c["ag"])) * (2.0 + a) / (2.0 + 2.0 * a)
            u = math.copysign((math.sqrt(1.0 + 4.0 * b * abs(S)) - 1.0) / (2.0 * b), S)
    Q = c["Q"] if t <= c["tinj"] else 0.0
    lhs = (P - c["P0"]) / c["rhos"] - 0.5 * V * V * (1.0 / (1.0 + a) ** 2 - 1.0)
    Rdd = (lhs / math.log(1.0 + a) - V * V) / R
    k = 1.0 if c["adiabatic"] else c["gamma"]
    Pd = (-2.0 * math.pi * c["gamma"] * R * P * u + (c["gamma"] - 1.0) * Q - 2.0 * math.pi * c["gamma"] * P * R * V) / (k * math.pi * R * R)
    return [V, Rdd, Pd]


def reference_solve(p, t_out):
    c = dict(Rm0=p.R_m0, R0=p.R0, leak=p.leak, ag=p.alpha_g, dp=p.d_p, mu=p.mu_g, P0=p.P0, rho0=p.rho_g0,
             local=p.re_density == "local", Q=p.Q_E, tinj=p.t_injection, rhos=p.rho_s, gamma=p.gamma,
             adiabatic=p.thermo == "adiabatic")
    scale = np.array([p.R_m0, p.R_m0 / p.t_c, p.P0])
    out = []
    y = [p.R0, 0.0, p.P0]
    for a, b in ((0.0, p.t_injection), (p.t_injection, t_out[-1])):
        sel = t_out[(t_out >= a) & (t_out <= b)]
        s = solve_ivp(reference_rhs, (a, b), y, method="Radau", t_eval=sel, rtol=1e-11, atol=1e-13 * scale, args=(c,))
        assert s.success
        out.append(s.y if not out else s.y[:, sel > a])
        y = s.y[:, -1] if sel[-1] == b else s.sol(b) if s.sol else s.y[:, -1]
    return np.concatenate(out, axis=1)


@pytest.mark.parametrize("thermo, leak, dens", [o for o in itertools.product(
    ("adiabatic", "isothermal"), ("none", "darcy", "ergun"), ("ambient", "local")) if not (o[1] != "ergun" and o[2] == "local")])
@pytest.mark.parametrize("cid", ["S2", "S7"])
def test_symmetric_model_matches_independent_reference(cid, thermo, leak, dens):
    p = load_case(cid, thermo=thermo, leak=leak, re_density=dens, t_end_star=1.6, rtol=1e-11, atol=1e-14).params
    r = symmetric.solve(p)
    assert r.success
    t_out = r.t
    assert np.any(t_out > p.t_injection * 1.1)  # the switch-off is inside the compared window
    Y = reference_solve(p, t_out)
    # both integrators run at rtol 1e-11: 1e-7 leaves room for error growth over the run, and is far
    # below any modelling change (dropping the 3.15 factor moves R*(1) of S7 by ~10%)
    np.testing.assert_allclose(r.R, Y[0], rtol=1e-7)
    np.testing.assert_allclose(r.P, Y[2], rtol=1e-7)
    np.testing.assert_allclose(r.Rdot, Y[1], rtol=1e-6, atol=1e-7 * np.abs(Y[1]).max())
