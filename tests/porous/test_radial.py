"""Tiers 2-3: the FiPy ring solver converges to the exact solutions at second order.

Observed orders are asserted with the floor 1.8 of the issue; the flux uniformity follows from the
Picard tolerance 1e-10 (a pressure residual delta gives a flux defect ~ n delta ~ 1e-8 at 100 cells).
"""

import math

import numpy as np
import pytest

from cavitypde.errors import CavityInputError, SolverFailure
from cavitypde.model import leakoff
from cavitypde.porous import exact as ex
from cavitypde.porous import radial

MED = ex.Medium(d_p=4e-4)  # Re* ~ 10-100: inertia matters
RING = (0.01, 0.05, 5e5)
SUCTION = (0.01, 0.05, 0.6e5)


def _orders(law, cells, grading0=1.0, ring=RING, med=MED):
    R, Rm, Pc = ring
    u_ex = float(ex.steady_velocity(R, Rm, Pc, med, law, reference=True))
    err = []
    for n in cells:
        g = grading0 ** (cells[0] / n)  # the same graded mesh family under refinement
        s = radial.solve_steady(R, Rm, Pc, med, law, cells=n, grading=g)
        assert s.sweeps > 0 and s.change < 1e-10
        err.append(abs(s.u_l / u_ex - 1))
    err = np.array(err)
    return err, np.log2(err[:-1] / err[1:])


@pytest.mark.parametrize("law, ring", [("darcy", RING), ("ergun-local", RING), ("ergun-ambient", RING),
                                        ("ergun-local", SUCTION), ("ergun-ambient", SUCTION)])
def test_second_order_convergence_uniform(law, ring):
    """Blowing (P_c = 5 P0) and suction (P_c = 0.6 P0, u < 0: the sign handling of k(G))."""
    err, orders = _orders(law, (25, 50, 100), ring=ring)
    assert np.all(orders >= 1.8), (err, orders)
    assert err[-1] < (2e-4 if ring is RING else 1e-3)  # suction: steeper profile near R, larger constant


@pytest.mark.parametrize("law", ["darcy", "ergun-local", "ergun-ambient"])
def test_second_order_convergence_graded(law):
    """Cells graded towards the cavity (ratio 1.06 at 25 cells) keep second order."""
    err, orders = _orders(law, (25, 50, 100), grading0=1.06)
    assert np.all(orders >= 1.8), (err, orders)


@pytest.mark.parametrize("law", ["ergun-local", "ergun-ambient"])
def test_second_order_convergence_cos(law):
    """grading="cos" (the map's and the CLI's mesh) in the map's corner: d_p = 1 mm, P/P0 = 20, R_m/R = 50
    (measured orders 1.993, 1.998, 2.000 over 24-192 cells)."""
    R, Rm, Pc = 0.00128, 0.064, 2e6
    med = ex.Medium(d_p=1e-3)
    u_ex = float(ex.steady_velocity(R, Rm, Pc, med, law, reference=True))
    err = np.array([abs(radial.solve_steady(R, Rm, Pc, med, law, cells=n, grading="cos").u_l / u_ex - 1)
                    for n in (24, 48, 96)])
    orders = np.log2(err[:-1] / err[1:])
    assert np.all(orders >= 1.8) and err[-1] < 1e-3, (err, orders)


def test_darcy_converges_to_eq_313_at_high_pressure():
    """Strongly compressible Darcy flow (P/P0 = 20, R_m/R = 50): FiPy -> eq. 3.13 at second order."""
    ring = (0.002, 0.1, 2e6)
    err, orders = _orders("darcy", (40, 80, 160), ring=ring, med=ex.Medium(d_p=9e-5))
    u313 = float(leakoff.darcy_313(*ring, MED.P0, ex.Medium(d_p=9e-5).K, MED.mu))
    assert float(ex.steady_velocity(*ring, ex.Medium(d_p=9e-5), "darcy")) == pytest.approx(u313, rel=1e-13)
    assert np.all(orders >= 1.8), (err, orders)


@pytest.mark.parametrize("law", ["ergun-local", "ergun-ambient"])
def test_mass_flux_uniform(law):
    """Steady state: m = r rho u is the same on every face to 1e-6 (measured ~1e-9)."""
    s = radial.solve_steady(*RING, MED, law, cells=100)
    assert s.imbalance < 1e-6
    m = s.r_faces * s.rho_faces * s.u_faces
    assert np.max(np.abs(m / m[0] - 1)) < 1e-6
    # and the field matches the exact profile at second order in the cell size
    P_ex = ex.steady_profile(s.r, *RING, MED, law)
    assert np.max(np.abs(s.P - P_ex)) / (RING[2] - MED.P0) < 1e-3


def test_linear_in_overpressure_fipy():
    """P -> P0: the resolved leak-off is linear in P - P0 (FiPy, ergun-local)."""
    R, Rm = 0.01, 0.05
    lim = MED.K / (MED.mu * R * math.log(Rm / R))
    ratios = []
    for eps in (1e-2, 1e-3):
        s = radial.solve_steady(R, Rm, MED.P0 * (1 + eps), MED, "ergun-local", cells=100)
        ratios.append(s.u_l / (eps * MED.P0) / lim)
    assert abs(ratios[1] - 1) < 0.02 and abs(ratios[0] - 1) > abs(ratios[1] - 1)


def test_low_reynolds_fipy_ergun_equals_darcy():
    """d_p = 2 um: FiPy Ergun (both densities) equals FiPy Darcy and eq. 3.13 to the mesh error."""
    med = ex.Medium(d_p=2e-6)
    u313 = float(leakoff.darcy_313(*RING, med.P0, med.K, med.mu))
    for law in ex.LAWS:
        s = radial.solve_steady(*RING, med, law, cells=100)
        assert abs(s.u_l / u313 - 1) < 2e-4, law


def _slowest_decay_rate(R, Rm, Pc, med, n=400):
    """Slowest eigenvalue w [1/s] of isothermal Darcy storage linearised about the exact steady profile.

    With q = P^2 - P_s^2 the linearised equation is (alpha_g mu/(K P_s)) r dq/dt = (r q')', q = 0 at both
    faces; second-order finite differences on n intervals (w converged to 1e-6 at n = 400)."""
    from scipy.linalg import eigh

    r = np.linspace(R, Rm, n + 1)
    h, ri = r[1] - r[0], r[1:-1]
    Ps = ex.steady_profile(ri, R, Rm, Pc, med, "darcy")
    rp, rm = ri + h / 2, ri - h / 2
    A = np.diag((rp + rm) / h**2) - np.diag(rp[:-1] / h**2, 1) - np.diag(rm[1:] / h**2, -1)
    B = np.diag(ri * med.alpha_g * med.mu / (med.K * Ps))
    return float(eigh(A, B, eigvals_only=True, subset_by_index=[0, 0])[0])


def test_transient_relaxes_to_steady():
    """Fixed boundary values: the transient tends to the same-mesh steady solution, and the late decay
    rate is the slowest eigenmode of the linearised problem (1/w = 0.1766 alpha_g mu (R_m - R)^2/(K P)).

    Implicit Euler with the constant step dt of the fit window damps a mode by 1/(1 + w dt) per step, so
    the discrete rate is ln(1 + w dt)/dt.  What remains is the 30-cell spatial error of the eigenvalue,
    O(h^2): measured 2.3e-3 at 30 cells, 6e-4 at 60 -- hence the 1e-2 bound.  The storage equation is
    checked exactly: the gas added to the ring equals the time integral of the implicit face fluxes."""
    med = ex.Medium(d_p=9e-5)
    R, Rm, Pc = 0.01, 0.05, 3e5
    tau = radial.relaxation_time_estimate(R, Rm, Pc, med)
    assert tau == pytest.approx(med.alpha_g * med.mu * (Rm - R) ** 2 / (med.K * Pc), rel=1e-14)
    m_ss = radial.solve_steady(R, Rm, Pc, med, "darcy", cells=30).m
    run = radial.solve_transient(R, Rm, Pc, med, "darcy", t_end=2.9 * tau, cells=30, dt_max=tau / 50,
                                 growth=1.3, tol=1e-10)
    err_out = np.abs(run.m_outer / m_ss - 1)
    err_cav = np.abs(run.m_cavity / m_ss - 1)
    assert err_cav[1] > 1.0 and err_out[1] > 0.99  # it starts far from steady
    assert err_cav[-1] < 1e-6 and err_out[-1] < 1e-6  # ... and ends at it
    sel = (err_out < 1e-3) & (err_out > 1e-6)
    dt = np.diff(run.t)[sel[1:]]
    assert sel.sum() > 40 and np.ptp(dt) < 1e-9 * dt[0]  # the window lies at dt = dt_max
    rate = -np.polyfit(run.t[sel], np.log(err_out[sel]), 1)[0]
    w = _slowest_decay_rate(R, Rm, Pc, med)
    assert 1.0 / (w * tau) == pytest.approx(0.1766, abs=1e-4)  # the 1/pi^2-like factor of the slowest mode
    w_ie = math.log1p(w * dt[0]) / dt[0]
    assert abs(rate / w_ie - 1) < 1e-2, (rate / w_ie, rate / w)
    # storage: sum alpha_g (P - P0)/(R_g T0) r dr == sum dt (m_cavity - m_outer), to the Picard tolerance
    fin = run.final
    stored = np.sum(med.alpha_g * (fin.P - med.P0) / med.RgT * fin.r * np.diff(fin.r_faces))
    through = np.sum(np.diff(run.t) * (run.m_cavity[1:] - run.m_outer[1:]))
    assert abs(stored / through - 1) < 1e-10
    # the flux through the outer face grows monotonically to the steady value (no overshoot)
    assert np.all(np.diff(run.m_outer) >= -1e-12 * m_ss)


def test_bad_input_fipy():
    with pytest.raises(CavityInputError):
        radial.solve_steady(0.05, 0.05, 2e5, MED, "darcy")
    with pytest.raises(CavityInputError):
        radial.solve_steady(0.01, 0.05, 2e5, MED, "nope")
    with pytest.raises(CavityInputError):
        radial.solve_steady(0.01, 0.05, 2e5, MED, "darcy", cells=1)


def test_sweep_limit_reports_failure():
    """Too few sweeps: status -1, a message saying where, and the last iterate kept (no exception)."""
    s = radial.solve_steady(*RING, MED, "ergun-local", cells=50, max_sweeps=2)
    assert s.status == -1 and not s.success
    assert "radial.solve_steady" in s.message and "2 sweeps" in s.message
    assert s.P.size == 50 and np.all(np.isfinite(s.P)) and s.change > 1e-10
    with pytest.raises(SolverFailure):
        s.raise_for_status()
    ok = radial.solve_steady(*RING, MED, "ergun-local", cells=50)
    assert ok.status == 0 and ok.success


def test_explicit_solver_argument():
    """Another SciPy backend passed as solver= gives the same answer."""
    from fipy.solvers.scipy import LinearGMRESSolver

    a = radial.solve_steady(*RING, MED, "ergun-local", cells=50)
    b = radial.solve_steady(*RING, MED, "ergun-local", cells=50,
                            solver=LinearGMRESSolver(tolerance=1e-13, criterion="RHS", iterations=2000))
    assert abs(a.u_l / b.u_l - 1) < 1e-8


def test_gradient_route_is_wrong_on_cylindrical_mesh():
    """Why the leak-off comes from the conservative face flux: FiPy's cell gradient ``var.grad`` on a
    CylindricalGrid1D is the Gauss sum (1/V) sum_f P_f A_f n_f = dP/dr + P/r, so the velocity built from
    it (or from its face interpolation) does not converge; the conservative flux converges at 2nd order."""
    med = ex.Medium(d_p=9e-5)
    R, Rm, Pc = 0.01, 0.05, 3e5
    u_ex = float(ex.steady_velocity(R, Rm, Pc, med, "darcy"))
    bad, good = [], []
    for n in (25, 50, 100):
        ring = radial._Ring(R, Rm, Pc, med, "darcy", n, 1.0, None)
        sweeps, change, *_ = ring.picard(1e-11, 100)
        grad0 = ring.var.grad.value[0][0]
        bad.append(abs(-med.K / med.mu * grad0 / u_ex - 1))
        good.append(abs(ring.solution(sweeps, change).u_l / u_ex - 1))
    assert min(bad) > 1.0 and bad[-1] >= bad[0]  # O(1) error that does not decrease
    assert good[-1] < 1e-4 and good[0] / good[-1] > 12
