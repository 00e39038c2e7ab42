r"""Many symmetric cases at once: an adaptive Rosenbrock method vectorised across cases (numpy).

The equations are the dimensionless ones of :mod:`cavitypde.model.symmetric` (3.20 with the corrected
third equation), state ``y = (R*, R*', P*)`` per case::

    R*'  = V*
    V*'  = (Pi1 (P* - 1) - (1/2) V*^2 ((R*/R_m*)^2 - 1)) / (R* ln(R_m*/R*)) - V*^2/R*
    P*'  = (((gamma-1)/pi) Pi2 q(t*) - 2 gamma P* R* (V* + u*)) / (k R*^2)
    u*   = 2 S / (1 + sqrt(1 + 4 b |S|)),   S = (Pi3/2) (P* - 1/P*) / (R* ln(R_m*/R*)),
    b    = beta Pi4 c(R*)  (x P* for re_density = local),   c = (2 + alpha)/(2 + 2 alpha)

with ``R_m*^2 = R*^2 + (R_m0^2 - R0^2)/L^2``, ``k = 1`` (adiabatic) or ``gamma`` (isothermal), and
``q = 1`` for ``t* < t_inj/t_c``, else 0.  These are the kernels of :mod:`cavitypde.model.kernels`
(:func:`~cavitypde.model.kernels.symmetric_rhs` and its exact Jacobian
:func:`~cavitypde.model.kernels.symmetric_rhs_jac`, evaluated on arrays of cases; the root u* is the
overflow-safe :func:`~cavitypde.model.kernels.forchheimer_root`).  The leak-off laws are
coefficients, so options can differ from case to case: ``none`` sets Pi3 to 0, ``darcy`` sets b to 0
(then u* = S exactly).

Method
------
With large grains the leak-off relaxes P* on a time ~1e-3..1e-5 t_c (``dP*'/dP*`` reaches 1e5), so an
explicit method is step-limited by stability, not accuracy.  The integrator is the L-stable 4-stage
Rosenbrock method of order 4 with an embedded L-stable order-3 solution (Hairer & Wanner, *Solving
ODEs II*, section IV.7, "ROS4" L-stable coefficient set, in the ``K_i`` form of Sandu et al. 1997)::

    G = I/(h gamma_1) - J(y_n),   G K_i = f(y_n + sum_j a_ij K_j) + sum_j (c_ij/h) K_j,
    y_{n+1} = y_n + sum_i m_i K_i,   err = sum_i e_i K_i

three right-hand sides, one analytic 3x3 Jacobian and one factorisation of G per step; G is solved by
eliminating R* (its row of J is (0, 1, 0)) and Cramer's rule on the remaining 2x2 block, all as array
operations across cases.  Every case has its own time and step size (standard controller
``h <- h min(6, max(0.2, 0.9 err^(-1/4)))`` on the RMS norm of ``err/(atol + rtol max(|y_n|, |y_{n+1}|))``);
steps land exactly on the output times and on t_inj*.  Finished cases are compacted out of the arrays.
``fixed_steps=n`` disables the controller (h = t_end*/n, still landing on the stops) for order tests.

Vectorised, not parallelised: a step of all 10^4 cases is ~300 numpy operations on arrays of 10^4
(2-3 ms, i.e. ~0.25 us per case and step), against ~15 us of interpreter and solver overhead per step
and case for a scalar solve; the 10^4-case batch of ``benchmarks/ode.py`` (~390 steps for the slowest
case) then takes about 1 s of CPU on one core, ten times under the 10 s target, so a process pool
(which could at best halve it on 2 cores) is not used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Sequence

import numpy as np

from cavitypde.errors import CavityInputError
from cavitypde.constants import BETA, kozeny_carman
from cavitypde.model import kernels
from cavitypde.params import ATOL_RANGE, RTOL_RANGE, Params, dimensionless_numbers

# ROS4, L-stable set (Hairer & Wanner), K-form: A, C strictly lower triangular; stage 4 reuses f of stage 3.
_GAMMA1 = 0.57282
_A = {(1, 0): 2.0, (2, 0): 1.867943637803922, (2, 1): 0.2344449711399156,
      (3, 0): 1.867943637803922, (3, 1): 0.2344449711399156, (3, 2): 0.0}
_C = {(1, 0): -7.137615036412310, (2, 0): 2.580708087951457, (2, 1): 0.6515950076447975,
      (3, 0): -2.137148994382534, (3, 1): -0.3214669691237626, (3, 2): -0.6949742501781779}
_M = (2.255570073418735, 0.2870493262186792, 0.4353179431840180, 1.093502252409163)
_E = (-0.2815431932141155, -0.07276199124938920, -0.1082196201495311, -1.093502252409163)
#: Order of the method and of the embedded error estimate + 1 (the exponent of the controller).
ORDER = 4
_EPS = np.finfo(float).eps


@dataclass
class BatchInputs:
    """Per-case dimensionless inputs, arrays of shape (N,).

    ``Pi3`` is 0 for ``leak='none'`` and ``bcoef = beta Pi4`` is 0 for ``leak='darcy'``; ``local``
    is 1.0 where Re* uses the local density; ``k`` is 1 (adiabatic) or gamma (isothermal).
    """

    Pi1: np.ndarray
    Pi2: np.ndarray
    Pi3: np.ndarray
    bcoef: np.ndarray
    local: np.ndarray
    gamma: np.ndarray
    k: np.ndarray
    R0: np.ndarray
    ring2: np.ndarray
    t_inj: np.ndarray

    @property
    def n(self) -> int:
        return self.Pi1.size

    def take(self, idx) -> "BatchInputs":
        return BatchInputs(**{f: getattr(self, f)[idx] for f in self.__dataclass_fields__})

    def coefficients(self) -> kernels.SymmetricCoefficients:
        """The dimensionless coefficients of :func:`cavitypde.model.kernels.symmetric_rhs` (arrays)."""
        return kernels.SymmetricCoefficients(drive=self.Pi1, P0=1.0, ring2=self.ring2, mobility=self.Pi3,
                                             b0=self.bcoef, local=self.local, gamma=self.gamma, k=self.k,
                                             source=(self.gamma - 1.0) * self.Pi2)

    @classmethod
    def from_params(cls, params: Sequence[Params]) -> "BatchInputs":
        """From a list of :class:`~cavitypde.params.Params` (symmetric; leak none | darcy | ergun)."""
        rows = []
        for p in params:
            if p.R_m0 is None:
                raise CavityInputError("R_m0 is unset: the batch solver is the symmetric model")
            if p.leak not in ("none", "darcy", "ergun"):
                raise CavityInputError(f"leak = {p.leak!r}: the batch solver accepts none | darcy | ergun")
            pis = p.pis
            rows.append((pis["Pi1"], pis["Pi2"], 0.0 if p.leak == "none" else pis["Pi3"],
                         BETA * pis["Pi4"] if p.leak == "ergun" else 0.0,
                         1.0 if p.re_density == "local" else 0.0, p.gamma,
                         1.0 if p.thermo == "adiabatic" else p.gamma, p.R0 / p.L,
                         (p.R_m0**2 - p.R0**2) / p.L**2, p.t_injection / p.t_c))
        a = np.array(rows, dtype=float).reshape(-1, 10).T
        return cls(*[np.ascontiguousarray(x) for x in a])

    @classmethod
    def from_arrays(cls, Q_E, R_m0, d_p, *, thermo="adiabatic", leak="ergun", re_density="ambient",
                    **fields) -> "BatchInputs":
        """From arrays of Q_E [J/m/s], R_m0 [m], d_p [m]; other Params fields are scalars (defaults).

        The Pi numbers come from :func:`cavitypde.params.dimensionless_numbers`, as for one case.
        """
        base = Params(Q_E=1.0, d_p=1e-4, R_m0=1.0, thermo=thermo, leak=leak, re_density=re_density, **fields)
        if leak not in ("none", "darcy", "ergun"):
            raise CavityInputError(f"leak = {leak!r}: the batch solver accepts none | darcy | ergun")
        Q_E, R_m0, d_p = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (Q_E, R_m0, d_p)))
        if np.any(R_m0 <= base.R0) or np.any(Q_E <= 0) or np.any(d_p <= 0):
            raise CavityInputError("batch inputs: need Q_E > 0, d_p > 0 and R_m0 > R0")
        ns = SimpleNamespace(**{f: getattr(base, f) for f in ("P0", "E_T", "rho_s", "mu_g", "rho_g0", "alpha_g")})
        ns.Q_E, ns.d_p, ns.K_KC = Q_E, d_p, kozeny_carman(d_p, base.alpha_g)
        pis = dimensionless_numbers(ns, R_m0)
        n = Q_E.size
        one = np.ones(n)
        t_c = base.E_T / Q_E
        t_inj = (base.t_inj / t_c) if base.t_inj is not None else one
        return cls(Pi1=pis["Pi1"].ravel(), Pi2=pis["Pi2"].ravel(),
                   Pi3=(0.0 if leak == "none" else 1.0) * pis["Pi3"].ravel(),
                   bcoef=(BETA if leak == "ergun" else 0.0) * pis["Pi4"].ravel(),
                   local=(1.0 if re_density == "local" else 0.0) * one, gamma=base.gamma * one,
                   k=(1.0 if thermo == "adiabatic" else base.gamma) * one, R0=(base.R0 / R_m0).ravel(),
                   ring2=((R_m0**2 - base.R0**2) / R_m0**2).ravel(), t_inj=np.ravel(t_inj) * one)


@dataclass
class BatchResult:
    """Trajectories of N cases at the common output times.

    Attributes
    ----------
    t_star : ndarray (m,)
        Output times [t_c].
    R_star, V_star, P_star : ndarray (N, m)
        R/L, dR*/dt*, P/P0 at the output times (NaN after a failure).
    status : ndarray (N,) of int
        0 success, -1 failure (step size underflow, non-finite or non-positive R* or P*, step limit).
    t_fail : ndarray (N,)
        t* where a case failed (NaN otherwise).
    n_steps, n_rejected : ndarray (N,) of int
        Accepted and rejected steps per case.
    nfev : int
        Right-hand-side evaluations summed over cases (a Jacobian counts as one).
    """

    t_star: np.ndarray
    R_star: np.ndarray
    V_star: np.ndarray
    P_star: np.ndarray
    status: np.ndarray
    t_fail: np.ndarray
    n_steps: np.ndarray
    n_rejected: np.ndarray
    nfev: int = 0
    message: str = ""
    inputs: BatchInputs | None = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        return bool(np.all(self.status == 0))


# ------------------------------------------------------------------------------- right-hand side
def rhs(R, V, P, q, c):
    """dy*/dt* for arrays of cases (shape (n,) each); ``q`` is 1 or 0 per case.

    ``c``: :class:`BatchInputs` or its :meth:`BatchInputs.coefficients`; the equations are
    :func:`cavitypde.model.kernels.symmetric_rhs`.
    """
    return kernels.symmetric_rhs(R, V, P, q, _coef(c))


def rhs_jac(R, V, P, q, c):
    """dy*/dt* and the Jacobian rows 2, 3 (J21, J22, J23, J31, J32, J33); row 1 is (0, 1, 0)
    (:func:`cavitypde.model.kernels.symmetric_rhs_jac`)."""
    return kernels.symmetric_rhs_jac(R, V, P, q, _coef(c))


def _coef(c):
    return c.coefficients() if isinstance(c, BatchInputs) else c


# ------------------------------------------------------------------------------- integrator
def solve_batch(cases, t_star_out, rtol: float = 1e-6, *, atol: float = 1e-9, fixed_steps: int | None = None,
                h0: float | None = None, max_steps: int = 100_000) -> BatchResult:
    """Integrate many symmetric cases from t* = 0 to max(t_star_out), vectorised across cases.

    Parameters
    ----------
    cases : sequence of Params, or BatchInputs
        The cases (``BatchInputs.from_arrays(Q_E, R_m0, d_p, ...)`` builds them from arrays).
    t_star_out : array_like (m,)
        Output times [t_c], >= 0; the run ends at the largest.
    rtol, atol : float
        Tolerances of the local error estimate (atol on the dimensionless state).
    fixed_steps : int, optional
        Take steps of h = t_end*/fixed_steps (landing on output times and t_inj*), no error control.
    h0 : float, optional
        First step [t_c]; default from the initial derivative.
    max_steps : int
        Step attempts per case before it is marked failed.

    Returns
    -------
    BatchResult
    """
    c = cases if isinstance(cases, BatchInputs) else BatchInputs.from_params(list(cases))
    t_out = np.unique(np.asarray(t_star_out, dtype=float))
    if t_out.size == 0 or t_out[0] < 0 or not np.all(np.isfinite(t_out)):
        raise CavityInputError("t_star_out must be finite times >= 0")
    (r0, r1), (a0, a1) = RTOL_RANGE, ATOL_RANGE
    if not (r0 <= rtol <= r1) or not (a0 <= atol <= a1):
        raise CavityInputError(f"rtol = {rtol!r}, atol = {atol!r}: accepted {r0:g} <= rtol <= {r1:g}, "
                               f"{a0:g} <= atol <= {a1:g} (as Params)")
    return _solve(c, t_out, rtol, atol, fixed_steps, h0, max_steps)


def _solve(c: BatchInputs, t_out, rtol, atol, fixed_steps, h0, max_steps) -> BatchResult:
    N, m = c.n, t_out.size
    t_end = float(t_out[-1])
    out = np.full((3, N, m), np.nan)
    status = np.zeros(N, dtype=int)
    t_fail = np.full(N, np.nan)
    n_acc = np.zeros(N, dtype=int)
    n_rej = np.zeros(N, dtype=int)
    nfev = 0
    # active-set arrays (compacted as cases finish)
    idx = np.arange(N)
    c_act = c                             # inputs of the active cases
    cc = c.coefficients()
    R, V, P = c.R0.copy(), np.zeros(N), np.ones(N)
    t = np.zeros(N)
    cur = np.zeros(N, dtype=int)          # next output index
    if t_out[0] == 0.0:
        out[0, :, 0], out[1, :, 0], out[2, :, 0] = R, V, P
        cur[:] = 1
    tinj = np.where(c.t_inj < t_end, c.t_inj, np.inf)
    if fixed_steps:
        h = np.full(N, t_end / fixed_steps)
    elif h0 is not None:
        h = np.full(N, float(h0))
    else:
        f = rhs(R, V, P, 1.0, c)
        nfev += N
        y0 = np.array([R, V, P])
        sc = atol + rtol * np.abs(y0)
        d0 = np.sqrt(np.mean((y0 / sc) ** 2, axis=0))
        d1 = np.sqrt(np.mean((np.array(f) / sc) ** 2, axis=0))
        h = np.clip(0.01 * d0 / np.maximum(d1, 1e-300), 1e-10 * t_end, 1e-3 * t_end)  # Hairer's first guess
    facmax = np.full(N, 6.0)
    attempts = np.zeros(N, dtype=int)
    if m == 1 and t_end == 0.0:            # only the initial state was asked for
        idx = idx[:0]
    while idx.size:
        # next stop: output time or end of injection
        t_next_out = t_out[np.minimum(cur, m - 1)]
        stop = np.where(t < tinj, np.minimum(t_next_out, tinj), t_next_out)
        q = (t < tinj).astype(float)
        hs = np.minimum(h, stop - t)
        land = hs >= stop - t - 1e-12 * np.maximum(np.abs(stop), 1e-300)
        (f1, J) = rhs_jac(R, V, P, q, cc)
        J21, J22, J23, J31, J32, J33 = J
        a = 1.0 / (hs * _GAMMA1)
        # eliminate k1 = (b1 + k2)/a; 2x2 block for (k2, k3)
        m22 = a - J22 - J21 / a
        m23 = -J23
        m32 = -J32 - J31 / a
        m33 = a - J33
        det = m22 * m33 - m23 * m32

        def gsolve(b1, b2, b3):
            r2 = b2 + J21 * b1 / a
            r3 = b3 + J31 * b1 / a
            k2 = (r2 * m33 - m23 * r3) / det
            k3 = (m22 * r3 - m32 * r2) / det
            return (b1 + k2) / a, k2, k3

        K = []
        fR, fV, fP = f1
        for i in range(4):
            if i in (1, 2):
                YR = R + sum(_A[i, j] * K[j][0] for j in range(i))
                YV = V + sum(_A[i, j] * K[j][1] for j in range(i))
                YP = P + sum(_A[i, j] * K[j][2] for j in range(i))
                fR, fV, fP = rhs(YR, YV, YP, q, cc)
            bR, bV, bP = fR, fV, fP
            for j in range(i):
                cij = _C[i, j] / hs
                bR = bR + cij * K[j][0]
                bV = bV + cij * K[j][1]
                bP = bP + cij * K[j][2]
            K.append(gsolve(bR, bV, bP))
        nfev += 3 * idx.size
        Rn = R + sum(_M[i] * K[i][0] for i in range(4))
        Vn = V + sum(_M[i] * K[i][1] for i in range(4))
        Pn = P + sum(_M[i] * K[i][2] for i in range(4))
        ok = np.isfinite(Rn) & np.isfinite(Vn) & np.isfinite(Pn) & (Rn > 0) & (Pn > 0)
        if fixed_steps:
            err = np.where(ok, 0.0, np.inf)
            accept = ok
        else:
            e2 = np.zeros_like(R)
            for comp, y0, y1 in ((0, R, Rn), (1, V, Vn), (2, P, Pn)):
                e = sum(_E[i] * K[i][comp] for i in range(4))
                e2 += (e / (atol + rtol * np.maximum(np.abs(y0), np.abs(y1)))) ** 2
            err = np.sqrt(e2 / 3.0)
            err = np.where(ok, err, np.inf)
            accept = err <= 1.0
        attempts += 1
        # accepted cases advance; outputs where they landed on an output time
        t_new = np.where(land, stop, t + hs)
        R = np.where(accept, Rn, R)
        V = np.where(accept, Vn, V)
        P = np.where(accept, Pn, P)
        t = np.where(accept, t_new, t)
        hit = accept & land & (t_new == t_next_out) & (cur < m)
        if hit.any():
            gi = idx[hit]
            ci = cur[hit]
            out[0, gi, ci], out[1, gi, ci], out[2, gi, ci] = R[hit], V[hit], P[hit]
            cur = cur + hit
        n_acc[idx] += accept
        n_rej[idx] += ~accept
        if fixed_steps:
            h = np.full_like(h, t_end / fixed_steps)
        else:
            fac = np.where(np.isfinite(err), 0.9 * np.maximum(err, 1e-10) ** (-1.0 / ORDER), 0.2)
            fac = np.clip(fac, 0.2, facmax)
            h_new = hs * fac
            # a step shortened to land on a stop does not shrink the next one
            h_new = np.where(accept & land & (hs < h), np.maximum(h_new, h), h_new)
            facmax = np.where(accept, 6.0, 1.0)
            h = h_new
        done = cur >= m
        bad = (~done) & ((attempts >= max_steps) | (h < 16 * _EPS * np.maximum(t, 1e-8 * t_end)) | ~np.isfinite(h))
        if bad.any():
            gi = idx[bad]
            status[gi] = -1
            t_fail[gi] = t[bad]
        fin = done | bad
        if fin.any():
            keep = ~fin
            idx = idx[keep]
            c_act = c_act.take(keep)
            cc = c_act.coefficients()
            R, V, P, t, h, cur, tinj, facmax, attempts = (x[keep] for x in (R, V, P, t, h, cur, tinj, facmax, attempts))
    nf = int((status != 0).sum())
    msg = "success" if nf == 0 else f"{nf} of {N} cases failed (status -1; see t_fail)"
    return BatchResult(t_star=t_out, R_star=out[0], V_star=out[1], P_star=out[2], status=status, t_fail=t_fail,
                       n_steps=n_acc, n_rejected=n_rej, nfev=nfev, message=msg, inputs=c)
