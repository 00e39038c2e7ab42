r"""``fixed-ring``: steady gas flow from a central injection through a fixed granular ring.

Set-up (issue 11): a ring of fixed particles R = 2 cm <= r <= R_m = 6 cm with alpha_g = 0.4 (alpha_g = 1
inside and outside), particles at rest, pure Ergun drag with the local gas density
(:func:`cavitypde.pic.drag.ergun_beta`, d_p = 0.2, 0.4 and 1 mm, mu_g = 1.81e-5 Pa s), air injected
at the ambient temperature T0 = P0/(rho_g0 R_g) at the constant rate Q_E/h_I into the centre, open
to P0 = 1e5 Pa outside.  Q_E is chosen so that the exact cavity pressure is P_c/P0 = 1.5 (0.2 mm),
1.5 (0.4 mm), 2.0 (1 mm): Q_E = 2 pi h_I m(P_c) with m the exact flux per radian.

Exact steady solution (isothermal ideal gas, mass flux per radian m = r rho U uniform, U the
superficial velocity, -dP/dr = (mu/K) U + c_F rho U|U|, K and c_F of :mod:`cavitypde.constants`):
multiplying by P separates it,

    (P_c^2 - P_out^2)/2 = R_g T0 [ (mu/K) m ln(R_m/R) + c_F m^2 (1/R - 1/R_m) ]      (:func:`cavity_pressure`)

the ``ergun-local`` law of :mod:`cavitypde.porous.exact` (compared with it in the tests).  The
solver's open sides are impedances, not reservoirs (:mod:`cavitypde.pic.boundary`): the gas outside the
ring sits ~ rho c u above P0, so the reference takes P_out measured just outside the ring.  Both
pressures are measured as the mean *stagnation* pressure P + rho |u|^2/2 over fixed annuli, the
cavity over R/4 <= r <= 3R/4 and the outside over R_m <= r <= R_m + 5 mm: the gas in the cavity and
outside is inviscid, so the stagnation pressure is uniform there, while the static pressure varies
by the dynamic pressure (100 Pa at r = 5 mm), more than the errors measured here.  What the Ergun
law leaves out, the gas inertia in the ring and the adiabatic temperature, is what
:func:`inertial_cavity_pressure` adds (up to 4.6e-3 of the overpressure at d_p = 1 mm).

Two forms of the same solver:

* **1-D radial** (as ``blast2d``'s reference): alpha = r alpha_g at cells and faces, drag r beta,
  injection spread by the cosine bell integrated over the annuli (exactly normalised); the ring
  faces sit on R and R_m (cells of h = R/N).  ``cells`` = N cells per cavity radius (default 6,
  h = 3.3 mm, about the paper's 4 mm cells), also run at N/2 for the convergence check.
* **2-D** Cartesian square of side 2 (R_m + 1 cm), open on all sides, 20N/3 cells a side (40 by
  default, h = 3.5 mm), alpha_g from the area fraction f of each cell inside the ring (cut cells:
  1 - 0.6 f) and the ring's resistance in series over f in a cut cell (see :func:`planar_run`);
  d_p = 1 mm (the case whose single-cell jets reached Mach 0.4-0.6), cosine-bell injection of
  radius 4 mm.

Both use the edge treatment of issue 11 (:data:`SCHEME`: ``porosity_jump = "steady"``,
``drag_scheme = "balanced"``, see ``docs/pic_gas.md``) and the inertial reference
(:func:`inertial_cavity_pressure`, the steady Euler equations with Ergun drag that the solver
discretises; the Ergun law of :func:`cavity_pressure` is below it by 2.6e-4, 9.6e-4 and 4.6e-3 of the
overpressure for the three d_p, reported as ``error_vs_ergun_law``).

The gas starts from the exact profile and runs for 3 relaxation times tau of the cavity (+ a third
of the ring's) storage through the ring's conductance (:func:`relaxation_time`); the steady limit is
extrapolated from the samples at t/3, 2t/3 and t (:func:`extrapolate`).

Checks (``passed``): 1-D, each d_p: |error| <= 2 % at N and converging from N/2 to N,
|e(N)| <= 2^-1 |e(N/2)| + 2e-3 (first order above a floor: the extrapolation correction, <= 1.1e-3
measured, plus the O(M^2) terms of the reference; the edges stay first order at worst: the TVD clip and
the face-velocity correction); 2-D: |error| <= 2 %, 4-fold symmetry of the pressure to round-off
(1e-9 relative; measured 5e-16), the max Mach number in the cavity below 1.5 times the source-flow
value m/(r_inj rho_c c_c) (:func:`mach_source`), no floor hit, status 0.  Default run ~40 s here.
"""

from __future__ import annotations

import math

import numpy as np

from cavitypde.constants import PAPER, R_G, forchheimer_coefficient, kozeny_carman
from cavitypde.errors import CavityInputError
from cavitypde.pic.drag import ergun_beta
from cavitypde.pic.gas import GasStepper, conserved
from cavitypde.pic.params import GasParams
from cavitypde.verify.common import observed_order, record

R, R_M, ALPHA = 0.02, 0.06, 0.4
MU, P0, RHO0, GAMMA = PAPER.mu_g, PAPER.P0, PAPER.rho_g0, PAPER.gamma
T0 = P0 / (RHO0 * R_G)
RGT = P0 / RHO0
H_I = GAMMA / (GAMMA - 1.0) * RGT
R_INJ = 4.0e-3
#: d_p [m] -> P_c/P0 of the exact solution
CASES = {2e-4: 1.5, 4e-4: 1.5, 1e-3: 2.0}
TOL = 0.02
ORDER_MIN = 1.0
#: error floor of the convergence check: the transient left after 3 tau (|raw - extrapolated| <= 1.1e-3
#: measured) plus the O(M^2) terms of the inertial reference (M <= 0.1 in the ring)
FLOOR = 2e-3
MACH_FACTOR = 1.5
SYM_TOL = 1e-9
N_TAU = 3.0
#: Courant number: the steady state does not depend on it (errors at 0.5 and 0.8 agree to 1e-6)
CFL = 0.8


def cavity_pressure(m, d_p, p_out=P0):
    """Exact cavity pressure [Pa] for the flux per radian ``m`` [kg m^-1 s^-1] (closed form above)."""
    a = MU / kozeny_carman(d_p, ALPHA)
    b = forchheimer_coefficient(d_p, ALPHA)
    return math.sqrt(p_out**2 + 2.0 * RGT * (a * m * math.log(R_M / R) + b * m * m * (1.0 / R - 1.0 / R_M)))


def flux_for(d_p, ratio):
    """Flux per radian [kg m^-1 s^-1] with P_c = ratio P0 (inverse of :func:`cavity_pressure`)."""
    a = RGT * MU / kozeny_carman(d_p, ALPHA) * math.log(R_M / R)
    b = RGT * forchheimer_coefficient(d_p, ALPHA) * (1.0 / R - 1.0 / R_M)
    D = ((ratio * P0) ** 2 - P0**2) / 2.0
    return 2.0 * D / (a + math.sqrt(a * a + 4.0 * b * D))


def exact_profile(r, m, d_p, p_out=P0):
    """Exact P(r) [Pa]: P_c inside R, the Ergun profile in the ring, p_out outside."""
    a = MU / kozeny_carman(d_p, ALPHA)
    b = forchheimer_coefficient(d_p, ALPHA)
    rc = np.clip(r, R, R_M)
    return np.sqrt(p_out**2 + 2.0 * RGT * (a * m * np.log(R_M / rc) + b * m * m * (1.0 / rc - 1.0 / R_M)))


def _ring_state(P, r, m, ag=ALPHA):
    """(rho, u) of the steady flow with flux per radian m at pressure P and radius r, interstitial
    u = m/(r alpha rho), total enthalpy h_I (T = T0 - u^2/(2 c_p)): the root of
    (G R_g/(2 c_p)) u^2 + P u - G R_g T0 = 0, G = m/(r alpha) = rho u."""
    cp = GAMMA / (GAMMA - 1.0) * R_G
    G = m / (r * ag)
    a = G * R_G / (2.0 * cp)
    u = 2.0 * G * R_G * T0 / (P + math.sqrt(P * P + 4.0 * a * G * R_G * T0))
    return G / u, u


def inertial_cavity_pressure(m, d_p, p_out_stag=P0, rtol=1e-11):
    """Cavity stagnation pressure [Pa] of the steady *Euler* flow through the ring with Ergun drag:
    the equations the solver discretises, with the gas inertia and the adiabatic temperature
    (T = T0 - u^2/(2 c_p)) that the Ergun law of :func:`cavity_pressure` leaves out.

    In the ring, dP/dr = -(beta/alpha) u + rho u^2/r / (1 - u^2/(R_g T)) ... exactly
    dP/dr = [-(beta/alpha) u + rho u^2/r]/(1 - u^2/(R_g T)) from rho u du/dr = u (d(rho u)/dr
    - u d(rho)/dr), d(rho u)/dr = -rho u/r and d(rho)/dr = (dP/dr)/(R_g T) (the temperature change
    along r is O(M^2) of an O(M^2) term); across the alpha_g edges (steady isentropic jumps) and in
    the free gas the stagnation pressure P + rho u^2/2 is kept to O(M^4).  Integrated inward from
    R_m (solve_ivp, DOP853)."""
    from scipy.integrate import solve_ivp

    P = p_out_stag
    for _ in range(50):                                   # P(R_m^-) + rho u^2/2 = p_out_stag
        rho, u = _ring_state(P, R_M, m)
        P_new = p_out_stag - 0.5 * rho * u * u
        if abs(P_new - P) <= 1e-13 * P:
            break
        P = P_new

    def rhs(r, y):
        rho, u = _ring_state(y[0], r, m)
        beta = ergun_beta(ALPHA, rho, u, d_p, MU)
        T = T0 - u * u / (2.0 * GAMMA / (GAMMA - 1.0) * R_G)
        return [(-beta / ALPHA * u + rho * u * u / r) / (1.0 - u * u / (R_G * T))]

    sol = solve_ivp(rhs, (R_M, R), [P], method="DOP853", rtol=rtol, atol=1e-9 * P)
    P_R = float(sol.y[0, -1])
    rho, u = _ring_state(P_R, R, m)
    return P_R + 0.5 * rho * u * u


def relaxation_time(d_p, ratio):
    """tau [s] = (storage of the cavity + a third of the ring's)/(2 pi dm/dP_c): the slowest relaxation
    of the cavity pressure (the ring's pressure perturbation falls from the cavity's to 0 at R_m,
    hence a third of its storage; measured on the 1-D form at 0.2 mm: 1.4 ms, this gives 1.8 ms)."""
    m = flux_for(d_p, ratio)
    dm = (flux_for(d_p, ratio * 1.001) - m) / (0.001 * P0)
    storage = (math.pi * R**2 + ALPHA * math.pi * (R_M**2 - R**2) / 3.0) / RGT
    return storage / (2.0 * math.pi * dm)


def mach_source(d_p, ratio, r_inj=R_INJ):
    """Mach number m/(r_inj rho_c c_c) of the radial source flow at r = r_inj in the cavity: the
    velocity of the smooth source peaks inside the bell near this value (for r_inj = 0 the one-cell
    source leaves as jets at ~ m_dot/(4 rho h), growing as the cell shrinks)."""
    rho_c = ratio * P0 / RGT
    c_c = math.sqrt(GAMMA * RGT)
    return flux_for(d_p, ratio) / (max(r_inj, 1e-300) * rho_c * c_c)


def bell_annulus(r_lo, r_hi, a):
    """Integral of the cosine bell (1 + cos(pi r/a))/2 times r over [r_lo, r_hi] (exact)."""
    def G(r):
        r = np.minimum(r, a)
        return r * r / 4.0 + a / (2 * np.pi) * r * np.sin(np.pi * r / a) + a * a / (2 * np.pi**2) * np.cos(np.pi * r / a)
    return G(np.asarray(r_hi, float)) - G(np.asarray(r_lo, float))


def _means(r, area, p_stag, lo, hi):
    sel = (r >= lo) & (r <= hi)
    return float(np.sum(p_stag[sel] * area[sel]) / np.sum(area[sel]))


def _march(st, U, t_end, probe):
    """Step to ``t_end``; ``probe(U)`` sampled at t_end/3, 2 t_end/3 and t_end (times hit exactly)."""
    t, n, samples = 0.0, 0, []
    for stop in (t_end / 3.0, 2.0 * t_end / 3.0, t_end):
        while t < stop:
            dt = min(st.max_dt(U), stop - t)
            if not (dt > 0 and math.isfinite(dt)):
                return U, n, samples, f"non-positive time step at t = {t:.3e} s"
            Un = st.step(U, dt, t)
            if not np.all(np.isfinite(Un)):
                return U, n, samples, f"non-finite state in step {n + 1} at t = {t:.3e} s"
            U, t, n = Un, t + dt, n + 1
        samples.append(probe(U))
    return U, n, samples, ""


def extrapolate(p1, p2, p3):
    """Steady limit of equally spaced samples of p0 + A q^k (Aitken's delta-squared): the slowest
    relaxation of the cavity is one exponential once the ring's diffusion modes (L^2/(pi^2 D) ~
    0.2 ms) and the acoustic ones have decayed.  Returns p3 unless the samples decay monotonically."""
    d1, d2 = p2 - p1, p3 - p2
    if d1 == 0 or d2 == 0 or d1 * d2 < 0 or abs(d2) >= abs(d1):
        return p3
    q = d2 / d1
    return p3 + d2 * q / (1.0 - q)


#: the treatment of alpha_g edges verified here (GasParams defaults are the first version)
SCHEME = {"porosity_jump": "steady", "drag_scheme": "balanced"}


def radial_run(cells, d_p, ratio, cfl=0.8, r_inj=R_INJ, t_end=None, **scheme):
    """1-D radial form with ``cells`` cells per R; returns a dict (error, pressures, profile...)."""
    h = R / cells
    n = 4 * cells                                 # domain [0, 4R] = [0, R_m + 2 cm]
    m = flux_for(d_p, ratio)
    Q_E = 2.0 * math.pi * m * H_I
    t_end = N_TAU * relaxation_time(d_p, ratio) if t_end is None else t_end
    scheme = {**SCHEME, **scheme}
    pr = GasParams(nx=n, ny=1, lx=n * h, ly=h, bc=("symmetry", "open", "symmetry", "symmetry"),
                   Q_E=Q_E * h / (2.0 * math.pi), x_I=0.5 * h, y_I=0.5 * h, r_inj=0.0, cfl=cfl,
                   **scheme)
    r = pr.x_centres()
    rf = np.arange(n + 1) * h
    ring = (r > R) & (r < R_M)
    ag = np.where(ring, ALPHA, 1.0)
    agf = np.ones(n + 1)
    agf[1:-1] = 0.5 * (ag[1:] + ag[:-1])
    alpha = (r * ag)[:, None]
    faces = ((rf * agf)[:, None], np.repeat(alpha, 2, axis=1))
    rr = r[:, None]
    mask = ring[:, None]

    def beta(W, a, up):
        return np.where(mask, rr * ergun_beta(ALPHA, W[0], W[1], d_p, MU), 0.0)

    st = GasStepper(pr, alpha_g=alpha, u_p=np.zeros((2, n, 1)), beta=beta, alpha_faces=faces)
    if r_inj > 0:
        st.set_injection_weights(bell_annulus(rf[:-1], rf[1:], r_inj)[:, None])
    W = np.zeros((4, n, 1))
    P = exact_profile(r, m, d_p)
    W[3, :, 0] = P
    W[0, :, 0] = P / RGT
    W[1, :, 0] = np.where(r > max(r_inj, 2 * h), m / (r * ag * W[0, :, 0]), 0.0)
    U = conserved(W, alpha, GAMMA)
    area = r * h

    def probe(U):
        Wn = st.primitive(U)[:, :, 0]
        p_stag = Wn[3] + 0.5 * Wn[0] * Wn[1] ** 2
        return _means(r, area, p_stag, 0.25 * R, 0.75 * R), _means(r, area, p_stag, R_M, R_M + 5e-3)

    U, steps, samples, msg = _march(st, U, t_end, probe)
    Wn = st.primitive(U)[:, :, 0]
    pc_raw, po = samples[-1] if samples else (math.nan, math.nan)
    pc = extrapolate(*(s[0] for s in samples)) if len(samples) == 3 else pc_raw
    pc_ex = inertial_cavity_pressure(m, d_p, po)
    pc_ergun = cavity_pressure(m, d_p, po)
    err = (pc - pc_ex) / (pc_ex - po)
    return dict(h=h, cells=cells, p_c_ergun=pc_ergun, error=err, p_c=pc, p_c_exact=pc_ex, p_out=po, steps=steps,
                p_c_unextrapolated=pc_raw, samples=samples,
                status=-1 if msg else 0, message=msg, floors=st.n_floor_rho + st.n_floor_p,
                r=r, p=Wn[3], p_exact=exact_profile(r, m, d_p, po), u=Wn[1], Q_E=Q_E)


def planar_run(n, d_p, ratio, cfl=0.8, r_inj=R_INJ, t_end=None, **scheme):
    """2-D run on n x n cells of the square of side 2 (R_m + 1 cm); returns a dict."""
    half = R_M + 0.01
    m = flux_for(d_p, ratio)
    Q_E = 2.0 * math.pi * m * H_I
    t_end = N_TAU * relaxation_time(d_p, ratio) if t_end is None else t_end
    scheme = {**SCHEME, **scheme}
    pr = GasParams(nx=n, ny=n, lx=2 * half, ly=2 * half, x0=-half, y0=-half, bc="open", Q_E=Q_E,
                   x_I=0.0, y_I=0.0, r_inj=r_inj, cfl=cfl, **scheme)
    x = pr.x_centres()
    h = pr.dx
    sub = (np.arange(8) + 0.5) / 8 * h - 0.5 * h
    xs = (x[:, None] + sub[None, :]).ravel()
    XS, YS = np.meshgrid(xs, xs, indexing="ij")
    rs = np.hypot(XS, YS)
    f = ((rs > R) & (rs < R_M)).reshape(n, 8, n, 8).mean(axis=(1, 3))
    f = 0.25 * (f + f[::-1] + f[:, ::-1] + f[::-1, ::-1])
    f = 0.5 * (f + f.T)
    ag = 1.0 - (1.0 - ALPHA) * f
    X, Y = np.meshgrid(x, x, indexing="ij")
    rc = np.hypot(X, Y)
    inring = f > 0

    # cut cells: the ring's drag in series over the fraction f of the cell, so that the pressure
    # gradient per superficial velocity is f times the ring's: beta = f (alpha/alpha_ring)^2
    # beta_ring(|U|/alpha_ring), U = alpha u (Ergun at the mixed alpha would be ~20x too permeable)
    wcut = f * (ag / ALPHA) ** 2
    ratio_s = ag / ALPHA

    def beta(W, a, up):
        b = ergun_beta(ALPHA, W[0], ratio_s * np.hypot(W[1], W[2]), d_p, MU)
        return np.where(inring, wcut * b, 0.0)

    st = GasStepper(pr, alpha_g=ag, u_p=np.zeros((2, n, n)), beta=beta)
    W = np.zeros((4, n, n))
    P = exact_profile(rc, m, d_p)
    W[3], W[0] = P, P / RGT
    U = conserved(W, ag, GAMMA)
    area = np.full_like(rc, h * h)

    def probe(U):
        Wn = st.primitive(U)
        p_stag = Wn[3] + 0.5 * Wn[0] * (Wn[1] ** 2 + Wn[2] ** 2)
        mach = np.hypot(Wn[1], Wn[2]) / np.sqrt(GAMMA * Wn[3] / Wn[0])
        return (_means(rc, area, p_stag, 0.25 * R, 0.75 * R),
                _means(rc, area, p_stag, R_M, R_M + 5e-3), float(mach[rc < R].max()))

    U, steps, samples, msg = _march(st, U, t_end, probe)
    Wn = st.primitive(U)
    pc_raw, po, _ = samples[-1] if samples else (math.nan, math.nan, math.nan)
    pc = extrapolate(*(s[0] for s in samples)) if len(samples) == 3 else pc_raw
    pc_ex = inertial_cavity_pressure(m, d_p, po)
    pc_ergun = cavity_pressure(m, d_p, po)
    err = (pc - pc_ex) / (pc_ex - po)
    p = Wn[3]
    sym = max(float(np.max(np.abs(p - q))) for q in (p[::-1], p[:, ::-1], p.T)) / float(p.max())
    return dict(h=h, cells=n, p_c_ergun=pc_ergun, error=err, p_c=pc, p_c_exact=pc_ex, p_out=po, steps=steps,
                status=-1 if msg else 0, message=msg, floors=st.n_floor_rho + st.n_floor_p,
                symmetry=sym, mach_max_cavity=max(q[2] for q in samples), W=Wn, x=x, Q_E=Q_E,
                p_c_unextrapolated=pc_raw, samples=samples, mach_source=mach_source(d_p, ratio, r_inj))


def source_mach(n, d_p, ratio, r_inj=R_INJ, t_end=1e-4, cfl=0.5):
    """Max Mach number within 1 cm of the injection after ``t_end`` [s]: the fixed ring's flux
    injected into free gas at P_c (a 4 cm open box of n x n cells, no ring), the near field of the
    source only."""
    m = flux_for(d_p, ratio)
    half = 0.02
    pr = GasParams(nx=n, ny=n, lx=2 * half, ly=2 * half, x0=-half, y0=-half, bc="open",
                   Q_E=2.0 * math.pi * m * H_I, x_I=0.0, y_I=0.0, r_inj=r_inj, cfl=cfl,
                   p_far=ratio * P0, rho_far=ratio * P0 / RGT)
    st = GasStepper(pr)
    W = np.zeros((4, n, n))
    W[3], W[0] = ratio * P0, ratio * P0 / RGT
    U, steps, samples, msg = _march(st, conserved(W, np.ones((n, n)), GAMMA), t_end, lambda U: 0.0)
    Wn = st.primitive(U)
    x = pr.x_centres()
    X, Y = np.meshgrid(x, x, indexing="ij")
    mach = np.hypot(Wn[1], Wn[2]) / np.sqrt(GAMMA * Wn[3] / Wn[0])
    return float(mach[np.hypot(X, Y) < 0.01].max()), msg


def run(cells=None, cfl=None):
    """Fixed ring; see the module docstring."""
    N = 6 if cells is None else int(cells)
    if N < 6:
        raise CavityInputError(f"--cells = {N} is out of range: accepted >= 6 for fixed-ring")
    cfl = CFL if cfl is None else cfl
    radial, ok = {}, True
    prof = None
    for d_p, ratio in CASES.items():
        fine = radial_run(N, d_p, ratio, cfl=cfl)
        coarse = radial_run(N // 2, d_p, ratio, cfl=cfl)
        order = observed_order([coarse["cells"], N], [abs(coarse["error"]), abs(fine["error"])])
        converging = abs(fine["error"]) <= 0.5**ORDER_MIN * abs(coarse["error"]) + FLOOR
        key = f"d_p={d_p * 1e3:g}mm"
        radial[key] = {"P_c_over_P0": ratio, "error": fine["error"], "error_coarse": coarse["error"],
                       "cells": [coarse["cells"], N], "h_m": [coarse["h"], fine["h"]], "order": order,
                       "converging": bool(converging), "error_vs_ergun_law": (fine["p_c"] - fine["p_c_ergun"])
                       / (fine["p_c_ergun"] - fine["p_out"]),
                       "p_c_Pa": fine["p_c"], "p_c_exact_Pa": fine["p_c_exact"],
                       "p_out_Pa": fine["p_out"], "steps": fine["steps"] + coarse["steps"]}
        ok &= (abs(fine["error"]) <= TOL and converging and fine["status"] == 0
               and coarse["status"] == 0 and fine["floors"] + coarse["floors"] == 0)
        if prof is None:
            prof = {"r_m": fine["r"], "p": fine["p"], "p_exact": fine["p_exact"], "u": fine["u"]}
    n2 = 20 * N // 3
    pl = planar_run(n2, 1e-3, CASES[1e-3], cfl=cfl)
    planar = {"cells": n2, "h_m": pl["h"], "error": pl["error"], "symmetry": pl["symmetry"],
              "error_vs_ergun_law": (pl["p_c"] - pl["p_c_ergun"]) / (pl["p_c_ergun"] - pl["p_out"]),
              "mach_max_cavity": pl["mach_max_cavity"], "mach_source": pl["mach_source"],
              "p_c_Pa": pl["p_c"], "p_c_exact_Pa": pl["p_c_exact"], "p_out_Pa": pl["p_out"],
              "steps": pl["steps"], "status": pl["status"]}
    ok &= (abs(pl["error"]) <= TOL and pl["symmetry"] <= SYM_TOL and pl["status"] == 0
           and pl["mach_max_cavity"] <= MACH_FACTOR * pl["mach_source"] and pl["floors"] == 0)
    err = max(max(abs(v["error"]) for v in radial.values()), abs(pl["error"]))
    plot = [("r_m", [("p", "o", "solver (1-D radial, 0.2 mm)"), ("p_exact", "-", "exact Ergun")],
             "pressure [Pa]")]
    return record("fixed-ring", err, TOL,
                  "max |P_c - P_c,exact|/(P_c,exact - P_out), 1-D radial (3 d_p) and 2-D (1 mm)",
                  prof, plot, passed=ok, radial=radial, planar=planar, order_min=ORDER_MIN,
                  mach_factor=MACH_FACTOR, symmetry_tolerance=SYM_TOL, error_floor=FLOOR)
