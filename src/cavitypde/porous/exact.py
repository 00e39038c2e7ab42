r"""Exact and semi-analytic steady solutions of isothermal radial gas flow through the ring R <= r <= R_m.

Problem (per radian, superficial velocity u, ideal gas rho = P/(R_g T0), R_g T0 = P0/rho_g0)::

    mass:      d(r rho u)/dr = 0            =>  m = r rho u  uniform          [kg m^-1 s^-1 rad^-1]
    momentum:  -dP/dr = (mu/K) u + c_F rho_F u|u|,   c_F = 1.75 (1 - alpha_g)/(alpha_g^3 d_p)   (3.10)
    P(R) = P_c,  P(R_m) = P0,   leak-off velocity  u_l = u(R) = m R_g T0 / (R P_c)

``K = K_KC = alpha_g^3 d_p^2 / (150 (1 - alpha_g)^2)``; (mu/K) beta Re* = c_F rho u with
beta = 1.75/150, so 3.10 is Ergun's law written with the modified Reynolds number Re*.

Three momentum laws, with ``A = mu R_g T0 / K`` [m^2 s^-2 ... per Pa: units Pa^2 m s kg^-1]:

``darcy``
    ``-P dP/dr = A m / r``  =>  ``(P_c^2 - P0^2)/2 = A m ln(R_m/R)``.  With u_l = m R_g T0/(R P_c) this
    is *exactly* eq. 3.13: ``u_l = K (P_c^2 - P0^2) / (2 mu R P_c ln(R_m/R))``.
``ergun-local`` (rho_F = rho = P/(R_g T0), the physical Ergun law)
    multiplying 3.10 by P separates it: ``-P dP/dr = A m/r + c_F R_g T0 m|m|/r^2``, hence ::

        (P_c^2 - P0^2)/2 = A m ln(R_m/R) + c_F R_g T0 m|m| (1/R - 1/R_m),

    a quadratic in m solved in closed form without cancellation: ``m = 2D/(a + sqrt(a^2 + 4 b |D|))``.
``ergun-ambient`` (rho_F = rho_g0, the density with which Pi4 and eq. 3.14 are built)
    ``-dP/dr = A m/(r P) + c_F rho_g0 (R_g T0)^2 m|m| / (r^2 P^2)`` is not separable.  The reference
    (:func:`ergun_ambient_reference`) integrates it inward from P(R_m) = P0 with ``solve_ivp``
    (DOP853, rtol 1e-12) and finds m by a bracketed root find (``brentq``) on P(R; m) = P_c, with the
    bracket ``[0, m_darcy]`` (|m| decreases when inertia is added).  The fast solver used inside the ODE
    (:func:`ergun_ambient_fast`) seeks the radius as a function of pressure, xi(p) = ln(r/R)::

        dxi/dp = -p^2 / (A m p + (B/R) m|m| e^{-xi}),  B = c_F rho_g0 (R_g T0)^2,  xi(P0) = ln(R_m/R), xi(P_c) = 0

    (smooth in p, unlike P(r), which has a square-root branch point near the outer face when inertia
    dominates) by Chebyshev collocation and Newton's method: it agrees with the reference to ~1e-11
    over the paper's range (``tests/porous/test_exact.py``).

For P_c < P0 (suction, which the closed model reaches after the critical time) the same formulas hold
with m < 0 (u|u| keeps the drag opposed to the flow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from cavitypde.checks import choice, integer, is_real, positive, python_numbers, require
from cavitypde.constants import ERGUN_B, PAPER, forchheimer_coefficient, kozeny_carman
from cavitypde.errors import SolverFailure
from cavitypde.porous.problem import LAWS, forchheimer_root

__all__ = ["LAWS", "ERGUN_B", "Medium", "medium_from_params", "check_ring", "darcy_flux", "ergun_local_flux",
           "ergun_ambient_reference", "ergun_ambient_fast", "steady_flux", "steady_velocity", "steady_profile",
           "flux_to_velocity", "MAX_PRESSURE", "MAX_LENGTH", "MAX_D_P"]

#: Largest cavity pressure accepted [Pa]: P^2 and the fluxes stay far from overflow.
MAX_PRESSURE = 1e12
#: Largest radius accepted [m].
MAX_LENGTH = 1e4
#: Largest grain diameter accepted [m] (K ~ d_p^2 stays finite; a grain is not a boulder).
MAX_D_P = 1.0


@dataclass(frozen=True, kw_only=True)
class Medium:
    """Gas and packing constants of the ring (SI).

    Attributes
    ----------
    d_p : float
        Particle diameter [m].
    alpha_g : float
        Gas volume fraction [-].
    mu : float
        Gas viscosity [Pa s].
    P0 : float
        Ambient (outer) pressure [Pa].
    rho_g0 : float
        Ambient gas density [kg/m^3].
    """

    d_p: float
    alpha_g: float = PAPER.alpha_g
    mu: float = PAPER.mu_g
    P0: float = PAPER.P0
    rho_g0: float = PAPER.rho_g0

    def __post_init__(self) -> None:
        for name in ("d_p", "mu", "P0", "rho_g0"):
            positive(name, getattr(self, name))
        require(self.d_p <= MAX_D_P, "d_p", f"0 < d_p <= {MAX_D_P:g} [m]", self.d_p)
        require(self.P0 <= MAX_PRESSURE, "P0", f"0 < P0 <= {MAX_PRESSURE:g} [Pa]", self.P0)
        require(is_real(self.alpha_g) and 0.0 < self.alpha_g < 1.0, "alpha_g", "0 < alpha_g < 1",
                self.alpha_g)
        python_numbers(self)

    @property
    def K(self) -> float:
        """Kozeny-Carman permeability [m^2] (:func:`cavitypde.constants.kozeny_carman`)."""
        return kozeny_carman(self.d_p, self.alpha_g)

    @property
    def c_F(self) -> float:
        """Forchheimer coefficient 1.75 (1 - alpha_g)/(alpha_g^3 d_p) [1/m] (:mod:`cavitypde.constants`)."""
        return forchheimer_coefficient(self.d_p, self.alpha_g)

    @property
    def RgT(self) -> float:
        """R_g T0 = P0/rho_g0 [J/kg]."""
        return self.P0 / self.rho_g0


def medium_from_params(p) -> Medium:
    """The :class:`Medium` of a :class:`cavitypde.params.Params`."""
    return Medium(d_p=p.d_p, alpha_g=p.alpha_g, mu=p.mu_g, P0=p.P0, rho_g0=p.rho_g0)


def check_ring(R, R_m, P, law: str | None = None) -> None:
    """Raise :class:`CavityInputError` unless 0 < R < R_m <= MAX_LENGTH, 0 < P <= MAX_PRESSURE, ``law`` known."""
    R_a, Rm_a, P_a = (np.asarray(x, dtype=float) for x in (R, R_m, P))
    require(np.all(np.isfinite(R_a)) and np.all(R_a > 0), "R", "0 < R < R_m [m]", R)
    require(np.all(np.isfinite(Rm_a)) and np.all(Rm_a > R_a) and np.all(Rm_a <= MAX_LENGTH), "R_m",
            f"R = {R!r} < R_m <= {MAX_LENGTH:g} [m]", R_m)
    require(np.all(np.isfinite(P_a)) and np.all(P_a > 0) and np.all(P_a <= MAX_PRESSURE), "P",
            f"0 < P <= {MAX_PRESSURE:g} [Pa]", P)
    if law is not None:
        choice("law", law, LAWS, what="is unknown")


def _signed_quadratic(D, a, b):
    """Root m of a m + b m|m| = D with the sign of D (a > 0, b >= 0): ``forchheimer_root(D/a, b/a)``."""
    return forchheimer_root(D / a, b / a)


def darcy_flux(R, R_m, P, med: Medium):
    """Mass flux per radian m = r rho u [kg m^-1 s^-1] of exact isothermal Darcy flow."""
    A = med.mu * med.RgT / med.K
    return (np.asarray(P, float) ** 2 - med.P0**2) / (2.0 * A * np.log(np.asarray(R_m, float) / R))


def ergun_local_flux(R, R_m, P, med: Medium):
    """Mass flux per radian [kg m^-1 s^-1] of the ``ergun-local`` law (closed form, see module doc)."""
    R = np.asarray(R, float)
    A = med.mu * med.RgT / med.K
    D = (np.asarray(P, float) ** 2 - med.P0**2) / 2.0
    a = A * np.log(np.asarray(R_m, float) / R)
    b = med.c_F * med.RgT * (1.0 / R - 1.0 / R_m)
    return _signed_quadratic(D, a, b)


def flux_to_velocity(m, R, P, med: Medium):
    """Leak-off (superficial) velocity u_l = m R_g T0/(R P) [m/s] at the cavity face."""
    return np.asarray(m, float) * med.RgT / (np.asarray(R, float) * np.asarray(P, float))


# ----------------------------------------------------------------------------- ergun-ambient
def _ambient_rhs(m, A, B):
    def f(r, y):
        P = y[0]
        return [-(A * m / (r * P) + B * m * abs(m) / (r * r * P * P))]
    return f


def ambient_profile(m, R, R_m, med: Medium, r_eval=None, rtol=1e-12):
    """P(r) [Pa] of the ergun-ambient law for a given flux m, integrated inward from P(R_m) = P0.

    Returns ``(r, P)``; P(R) is the last value.  If P reaches ~0 the integration stops there.
    """
    from scipy.integrate import solve_ivp

    A = med.mu * med.RgT / med.K
    B = med.c_F * med.rho_g0 * med.RgT**2
    floor = lambda r, y: y[0] - 1e-6 * med.P0  # noqa: E731
    floor.terminal = True
    sol = solve_ivp(_ambient_rhs(m, A, B), (R_m, R), [med.P0], method="DOP853", rtol=rtol,
                    atol=1e-14 * med.P0, t_eval=r_eval, events=floor)
    return sol.t, sol.y[0], sol.status


def ergun_ambient_reference(R, R_m, P, med: Medium, rtol=1e-12):
    """Mass flux per radian [kg m^-1 s^-1] of the ``ergun-ambient`` law: solve_ivp + brentq (scalar).

    The semi-analytic reference: the radial ODE is integrated to relative accuracy ``rtol`` and the
    flux m solving P(R; m) = P_c is bracketed in [0, m_darcy] and found by ``brentq`` to 1e-14.
    """
    from scipy.optimize import brentq

    R, R_m, P = float(R), float(R_m), float(P)
    check_ring(R, R_m, P)
    if P == med.P0:
        return 0.0
    m_d = float(darcy_flux(R, R_m, P, med))

    def g(m):
        r, prof, status = ambient_profile(m, R, R_m, med, rtol=rtol)
        if status == 1 or r[-1] != R:  # P hit the floor before reaching R
            return -P
        return prof[-1] - P

    lo, hi = sorted((0.0, m_d))
    return brentq(g, lo, hi, xtol=1e-300, rtol=4e-15, maxiter=200)


@lru_cache(maxsize=8)
def _cheb(n: int):
    """Chebyshev-Lobatto nodes x_j = cos(pi j/n) (from 1 down to -1) and the matrix of int_{-1}^{x_j}.

    Values at the nodes -> Chebyshev coefficients (DCT-I) -> antiderivative series -> values.
    """
    j = np.arange(n + 1)
    x = np.cos(np.pi * j / n)
    T = np.cos(np.pi * j[:, None] * j[None, :] / n)  # T_k(x_j), symmetric
    w = np.ones(n + 1)
    w[0] = w[-1] = 0.5
    C = (2.0 / n) * T * w[None, :] * w[:, None]  # a_k = sum_j C_kj f_j
    # int T_0 = T_1, int T_1 = T_2/4, int T_k = T_{k+1}/(2(k+1)) - T_{k-1}/(2(k-1))  (k >= 2)
    Ic = np.zeros((n + 2, n + 1))
    Ic[1, 0] = 1.0
    Ic[2, 1] = 0.25
    for k in range(2, n + 1):
        Ic[k + 1, k] += 1.0 / (2.0 * (k + 1))
        Ic[k - 1, k] -= 1.0 / (2.0 * (k - 1))
    Tx = np.cos(np.arange(n + 2)[None, :] * np.arccos(x)[:, None])
    F = Tx @ Ic @ C  # an antiderivative at the nodes
    return x, F - F[n][None, :]


def ergun_ambient_fast(R, R_m, P, med: Medium, *, nodes: int = 32, tol: float = 1e-13, maxiter: int = 50):
    """Mass flux per radian [kg m^-1 s^-1] of the ``ergun-ambient`` law, vectorised and fast.

    The radius is sought as a function of the pressure, xi(p) = ln(r/R), which is smooth (free of the
    square-root branch point P(xi) has near the outer face when inertia dominates)::

        dxi/dp = -p^2 / (A m p + (B/R) m|m| e^{-xi}),   xi(P0) = Lambda = ln(R_m/R),   xi(P_c) = 0

    Collocation on ``nodes + 1`` Chebyshev points of p in [P0, P_c] (spectral integration matrix),
    unknowns xi_j and m, solved by Newton's method from the linear-in-p^2 profile and the
    ergun-local flux.  Agrees with :func:`ergun_ambient_reference` to ~1e-12 over the paper's range; a
    scalar call takes ~0.3 ms.

    Parameters
    ----------
    R, R_m, P : array_like
        Cavity radius [m], outer radius [m] and cavity pressure [Pa] (broadcast together).
    med : Medium
        Gas and packing constants.

    Returns
    -------
    ndarray
        m, same shape as the broadcast inputs (0 where P = P0).

    Raises
    ------
    SolverFailure
        If Newton's method has not converged (relative flux step <= ``tol``) in ``maxiter`` iterations: an
        unconverged iterate is never returned (``maxiter = 1`` used to give a flux 61% off silently).
    """
    integer("maxiter", maxiter, 1, accepted="an integer >= 1")
    integer("nodes", nodes, 4, 512, accepted="an integer 4..512")
    R, R_m, P = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (R, R_m, P)))
    shape = R.shape
    R, R_m, P = R.ravel(), R_m.ravel(), P.ravel()
    out = np.zeros(R.size)
    act = P != med.P0
    if not np.any(act):
        return out.reshape(shape)
    R, R_m, P = R[act], R_m[act], P[act]
    x, M = _cheb(nodes)  # x_0 = 1 (p = P_c) ... x_n = -1 (p = P0); M f = int_{-1}^{x_j} f
    n1 = nodes + 1
    P0 = med.P0
    A = med.mu * med.RgT / med.K
    Bc = (med.c_F * med.rho_g0 * med.RgT**2 / R)[:, None]
    Lam = np.log(R_m / R)[:, None]
    half = (0.5 * (P - P0))[:, None]
    p = P0 + half * (1.0 + x)[None, :]
    m_s = ergun_local_flux(R, R_m, P, med)[:, None]  # flux scale; unknown mu = m/m_s
    xi = Lam * (P[:, None] ** 2 - p * p) / (P[:, None] ** 2 - P0 * P0)
    mu = np.ones((R.size, 1))
    eye = np.eye(n1)[None]
    converged = False
    last = float("nan")
    for _ in range(maxiter):
        m = mu * m_s
        ex = np.exp(-xi)
        D = A * m * p + Bc * m * np.abs(m) * ex
        h = p * p / D
        res = np.empty((R.size, n1 + 1))
        res[:, :n1] = xi - Lam + half * (h @ M.T)
        res[:, n1] = xi[:, 0]
        dh_dxi = h * h * Bc * m * np.abs(m) * ex / (p * p)
        dh_dmu = -h * h * (A * p + 2.0 * Bc * np.abs(m) * ex) / (p * p) * m_s
        J = np.zeros((R.size, n1 + 1, n1 + 1))
        J[:, :n1, :n1] = eye + half[:, :, None] * M[None] * dh_dxi[:, None, :]
        J[:, :n1, n1] = half * (dh_dmu @ M.T)
        J[:, n1, 0] = 1.0
        step = np.linalg.solve(J, res[:, :, None])[:, :, 0]
        xi = xi - step[:, :n1]
        mu_new = mu - step[:, n1:]
        mu = np.where(mu_new > 0, mu_new, 0.5 * mu)  # keep the sign of the flux
        rel = np.abs(step[:, n1]) / np.abs(mu[:, 0])
        last = float(np.max(rel)) if rel.size else 0.0
        if np.all(np.isfinite(rel)) and np.all(rel <= tol):
            converged = True
            break
    if not converged:
        raise SolverFailure(f"ergun-ambient flux: Newton did not converge in {maxiter} iterations (last relative step "
                            f"{last:.3g} > tol = {tol:g})", where="porous.exact.ergun_ambient_fast")
    out[act] = (mu * m_s)[:, 0]
    return out.reshape(shape)


def steady_flux(R, R_m, P, med: Medium, law: str, *, reference: bool = False):
    """Mass flux per radian m [kg m^-1 s^-1] of the exact steady solution of ``law``.

    ``reference=True`` uses the solve_ivp/brentq reference for ``ergun-ambient`` (scalar only).
    """
    check_ring(R, R_m, P, law)
    if law == "darcy":
        return darcy_flux(R, R_m, P, med)
    if law == "ergun-local":
        return ergun_local_flux(R, R_m, P, med)
    if reference:
        return ergun_ambient_reference(R, R_m, P, med)
    return ergun_ambient_fast(R, R_m, P, med)


def steady_velocity(R, R_m, P, med: Medium, law: str, *, reference: bool = False):
    """Leak-off velocity u_l [m/s] of the exact steady solution of ``law`` (see :func:`steady_flux`)."""
    return flux_to_velocity(steady_flux(R, R_m, P, med, law, reference=reference), R, P, med)


def steady_profile(r, R, R_m, P, med: Medium, law: str):
    """Exact pressure P(r) [Pa] at radii ``r`` (array, R <= r <= R_m) of the steady solution of ``law``."""
    from scipy.integrate import solve_ivp

    r = np.asarray(r, float)
    m = float(steady_flux(R, R_m, P, med, law, reference=(law == "ergun-ambient")))
    A = med.mu * med.RgT / med.K
    if law == "darcy":
        return np.sqrt(med.P0**2 + 2.0 * A * m * np.log(R_m / r))
    if law == "ergun-local":
        return np.sqrt(med.P0**2 + 2.0 * (A * m * np.log(R_m / r) + med.c_F * med.RgT * m * abs(m) * (1.0 / r - 1.0 / R_m)))
    B = med.c_F * med.rho_g0 * med.RgT**2
    sol = solve_ivp(_ambient_rhs(m, A, B), (R_m, R), [med.P0], method="DOP853",
                    rtol=1e-12, atol=1e-14 * med.P0, dense_output=True)
    return sol.sol(r)[0]


# ----------------------------------------------------------------------------- buried circle (2-D, Darcy)
def bipolar_darcy(a, h, P_c, med: Medium):
    r"""Exact steady Darcy flow around a circular cavity (radius a, centre at depth h > a) under a free surface.

    Isothermal Darcy gas: the mass flux is -(K/(2 mu R_g T0)) grad(P^2), so Phi = P^2 - P0^2 is harmonic,
    Phi = Phi_c on the circle and 0 on the surface y = 0 (half-plane, no other boundary).  In bipolar
    coordinates with foci (0, -+c), c = sqrt(h^2 - a^2) (the cavity centre is (0, -h))::

        Phi(x, y) = Phi_c ln(rho_2/rho_1) / arccosh(h/a),   rho_1,2 = |(x, y) - (0, -+c)|
        m_dot     = pi K (P_c^2 - P0^2) / (mu R_g T0 arccosh(h/a))          [kg m^-1 s^-1] per unit depth
        j(x, y)   = (K/(2 mu R_g T0)) Phi_c/arccosh(h/a) * 2c/(rho_1 rho_2)  local flux on the circle [kg m^-2 s^-1]

    Returns a dict with ``m_dot`` [kg m^-1 s^-1] and the callables ``pressure(x, y)`` [Pa] and
    ``local_flux(x, y)`` [kg m^-2 s^-1] (the latter valid on the cavity circle).
    """
    for name, v in (("a", a), ("h", h)):
        require(math.isfinite(v) and 0 < v <= MAX_LENGTH, name, f"0 < {name} <= {MAX_LENGTH:g} [m]", v)
    require(h > a, "h", f"h > a = {a!r} (the circle must lie below the surface)", h)
    check_ring(1.0, 2.0, P_c)
    c = math.sqrt(h * h - a * a)
    L = math.acosh(h / a)
    Phi_c = P_c * P_c - med.P0 * med.P0
    coef = med.K / (2.0 * med.mu * med.RgT)

    def _rho(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        return np.hypot(x, y + c), np.hypot(x, y - c)

    def pressure(x, y):
        r1, r2 = _rho(x, y)
        return np.sqrt(med.P0**2 + Phi_c * np.log(r2 / r1) / L)

    def local_flux(x, y):
        r1, r2 = _rho(x, y)
        return coef * Phi_c / L * 2.0 * c / (r1 * r2)

    return {"m_dot": math.pi * med.K * Phi_c / (med.mu * med.RgT * L), "pressure": pressure, "local_flux": local_flux}
