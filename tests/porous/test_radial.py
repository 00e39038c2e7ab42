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


@pytest.mark.parametrize("law", ["darcy", "ergun-local", "ergun-ambient"])
def test_second_order_convergence_uniform(law):
    err, orders = _orders(law, (25, 50, 100))
    assert np.all(orders >= 1.8), (err, orders)
    assert err[-1] < 2e-4


@pytest.mark.parametrize("law", ["darcy", "ergun-local"])
def test_second_order_convergence_graded(law):
    """Cells graded towards the cavity (ratio 1.06 at 25 cells) keep second order."""
    err, orders = _orders(law, (25, 50, 100), grading0=1.06)
    assert np.all(orders >= 1.8), (err, orders)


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


def test_transient_relaxes_to_steady():
    """Fixed boundary values: the transient tends to the steady solution, with a relaxation time of the
    order of alpha_g mu (R_m - R)^2 / (K_KC P) (measured ratio ~0.2: the 1/pi^2 of the slowest mode)."""
    med = ex.Medium(d_p=9e-5)
    R, Rm, Pc = 0.01, 0.05, 3e5
    tau = radial.relaxation_time_estimate(R, Rm, Pc, med)
    m_ss = float(ex.steady_flux(R, Rm, Pc, med, "darcy"))
    run = radial.solve_transient(R, Rm, Pc, med, "darcy", t_end=1.5 * tau, cells=30, dt_max=tau / 100,
                                 growth=1.3, tol=1e-8)
    err_out = np.abs(run.m_outer / m_ss - 1)
    err_cav = np.abs(run.m_cavity / m_ss - 1)
    assert err_cav[1] > 1.0 and err_out[1] > 0.99  # it starts far from steady
    assert err_cav[-1] < 2e-3 and err_out[-1] < 5e-3  # ... and ends at it (mesh error ~1e-3)
    sel = (err_out < 1e-1) & (err_out > 1e-4)
    slope = np.polyfit(run.t[sel], np.log(err_out[sel]), 1)[0]
    ratio = -1.0 / slope / tau
    assert 0.05 < ratio < 1.0, ratio
    # the flux through the outer face grows monotonically to the steady value (no overshoot)
    assert np.all(np.diff(run.m_outer) >= -1e-12 * m_ss)


def test_bad_input_fipy():
    with pytest.raises(CavityInputError):
        radial.solve_steady(0.05, 0.05, 2e5, MED, "darcy")
    with pytest.raises(CavityInputError):
        radial.solve_steady(0.01, 0.05, 2e5, MED, "nope")
    with pytest.raises(CavityInputError):
        radial.solve_steady(0.01, 0.05, 2e5, MED, "darcy", cells=1)


def test_sweep_limit_raises_solver_failure():
    with pytest.raises(SolverFailure):
        radial.solve_steady(*RING, MED, "ergun-local", cells=50, max_sweeps=2)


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
        sweeps, change, _ = ring.picard(1e-11, 100)
        grad0 = ring.var.grad.value[0][0]
        bad.append(abs(-med.K / med.mu * grad0 / u_ex - 1))
        good.append(abs(ring.solution(sweeps, change).u_l / u_ex - 1))
    assert min(bad) > 1.0 and bad[-1] >= bad[0]  # O(1) error that does not decrease
    assert good[-1] < 1e-4 and good[0] / good[-1] > 12
