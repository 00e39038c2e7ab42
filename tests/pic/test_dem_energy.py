"""Energy account of the DEM: ``DEM.dissipated`` and ``DEM.elastic_energy()`` close the balance
KE + elastic + dissipated = const to the order of the velocity-Verlet sub-step."""

import math

import numpy as np
import pytest

from cavitypde.pic.dem import DEM, DEMParams
from cavitypde.pic.parcels import Parcels

R, KN = 1e-3, 1e4


def _head_on(e, spc, shift, mu=0.0):
    """Two equal parcels meeting head-on at 1 m/s, first touching ``shift`` of a sub-step late;
    returns (DEM, KE before, list of KE + elastic along the run, sub-step)."""
    p = Parcels.from_radii([[0.0, 0.0], [2 * R, 0.0]], R, 1.0, v=[[0.5, 0.0], [-0.5, 0.0]])
    d = DEM(DEMParams(kn=KN, restitution=e, mu=mu, steps_per_contact=spc), p)
    h = d.dt_max()
    p.x[1, 0] += (shift + 1e-3) * h
    ke0 = p.kinetic_energy()
    tot = []
    for _ in range(4 * spc):
        d.substep(h)
        tot.append(p.kinetic_energy() + d.elastic_energy())
    return d, ke0, np.array(tot), h


@pytest.mark.parametrize("e", [0.1, 0.5, 0.9])
def test_head_on_collision_closes_the_energy_balance(e):
    """KE_before = KE_after + dissipated up to the work of the springs, whose error is that of the
    step: the residual falls with the second power of the sub-step (asserted order >= 1.8 over
    t_c/20..t_c/80; measured 2.00), and is within (omega h)^2/2 of KE, twice the energy error
    (omega h)^2/4 of velocity Verlet on the contact oscillator, omega h = pi/spc (measured at t_c/20:
    0.93, 0.48, 0.12 % for e = 0.1, 0.5, 0.9 against 1.2 %); and the loss tends to the exact
    (1 - e^2) KE."""
    res = []
    for spc in (20, 40, 80):
        d, ke0, _, _ = _head_on(e, spc, 0.8)
        ke1 = d.p.kinetic_energy()
        assert d.elastic_energy() == 0.0                       # contact over
        res.append(abs(ke0 - ke1 - d.dissipated) / ke0)
        assert d.dissipated > 0
    order = math.log(res[0] / res[2], 2) / 2
    assert order >= 1.8, res
    assert res[0] < 0.5 * (math.pi / 20) ** 2, res
    # against the exact loss of the linear spring-dashpot: the restitution error of t_c/80
    # (second order, 5 % at t_c/20 for e = 0.1 -> 0.3 %) bounds it
    assert d.dissipated / ke0 == pytest.approx(1 - e * e, rel=0.01)


def test_elastic_frictionless_collision_dissipates_nothing():
    """e = 1, mu = 0: no dashpot and no sliding, so ``dissipated`` is exactly zero; KE + elastic
    energy is conserved along the whole run to second order in the sub-step (max deviation over
    every sub-step, asserted order >= 1.8; within 1.1 (omega h)^2/4, the amplitude of the energy
    oscillation of velocity Verlet on a harmonic oscillator, omega h = pi/spc: measured 0.62 % at
    t_c/20 against 0.617 %)."""
    dev = []
    for spc in (20, 40, 80):
        worst = 0.0
        for shift in (0.0, 0.3, 0.8):
            d, ke0, tot, _ = _head_on(1.0, spc, shift, mu=0.0)
            assert d.dissipated == 0.0
            worst = max(worst, float(np.max(np.abs(tot / ke0 - 1))))
        dev.append(worst)
    order = math.log(dev[0] / dev[2], 2) / 2
    assert order >= 1.8, dev
    assert dev[0] < 1.1 * 0.25 * (math.pi / 20) ** 2, dev


def test_elastic_bounce_on_a_wall_dissipates_nothing():
    """The same for a parcel on a wall, obliquely and spinning, with friction off: dissipated == 0
    exactly, KE + elastic conserved to second order."""
    dev = []
    for spc in (20, 40, 80):
        p = Parcels.from_radii([[0.0, R + 1e-9]], R, 1.0, v=[[0.7, -1.0]])
        p.w[:] = 300.0
        d = DEM(DEMParams(kn=KN, restitution=1.0, mu=0.0, steps_per_contact=spc), p,
                walls=[(1, 0.0, 1.0)])
        h = d.params.dt(p.M[0])
        ke0 = p.kinetic_energy()
        worst = 0.0
        for _ in range(3 * spc):
            d.substep(h)
            worst = max(worst, abs((p.kinetic_energy() + d.elastic_energy()) / ke0 - 1))
        assert d.dissipated == 0.0
        assert p.v[0, 1] > 0.99                                  # it did bounce
        dev.append(worst)
    order = math.log(dev[0] / dev[2], 2) / 2
    assert order >= 1.8, dev


def test_sliding_disk_dissipates_mu_n_times_the_slip():
    """A disk set down at its static overlap on a floor with speed v0 and no spin slides (friction
    decelerates it at mu g and spins it up at 2 mu g/r) until it rolls at 2 v0/3: the slip distance is
    v0^2/(6 mu g) and the friction work mu M g v0^2/(6 mu g) = M v0^2/6.  ``dissipated`` equals
    mu N times the slip distance integrated from the run (trapezoid of |v_contact| over the kink at
    the end of sliding, an error of about h v0/t_slide: 1e-4; measured 1.1e-5), and the analytic
    M v0^2/6 within 1e-5 (the final state rolls at exactly 2 v0/3, so this is the closure of the
    balance; measured 6e-9)."""
    g, mu, v0 = 9.81, 0.3, 0.5
    p = Parcels.from_radii([[0.0, R]], R, 1.0, v=[[v0, 0.0]])
    M = p.M[0]
    kn = M * (math.pi / 2.5e-4) ** 2
    p.x[0, 1] = R - M * g / kn
    d = DEM(DEMParams(kn=kn, restitution=0.5, mu=mu, steps_per_contact=40), p, walls=[(1, 0.0, 1.0)])
    h = d.params.dt(M)
    t_slide = v0 / (3 * mu * g)
    slip, vc_prev = 0.0, abs(v0)
    for _ in range(int(1.5 * t_slide / h)):
        d.substep(h, accel=(0.0, -g))
        vc = abs(p.v[0, 0] + p.w[0] * R)                # contact-point speed (bottom of the disk)
        slip += 0.5 * h * (vc + vc_prev)
        vc_prev = vc
    assert p.v[0, 0] == pytest.approx(2 * v0 / 3, rel=1e-3)         # rolling
    assert slip == pytest.approx(v0**2 / (6 * mu * g), rel=1e-4)
    assert d.dissipated == pytest.approx(mu * M * g * slip, rel=1e-4)
    assert d.dissipated == pytest.approx(M * v0**2 / 6, rel=1e-5)
    # and the balance closes: KE + elastic + dissipated (no work of gravity: no vertical motion)
    ke0 = 0.5 * M * v0**2
    e_el0 = 0.5 * kn * (M * g / kn) ** 2
    total = p.kinetic_energy() + d.elastic_energy() + d.dissipated
    assert total == pytest.approx(ke0 + e_el0, rel=1e-4)


@pytest.mark.parametrize("mu, kt_ratio", [(0.4, 0.0), (0.0, 1.0 / 3.0), (10.0, 1.0 / 3.0)])
def test_many_body_balance_closes_to_the_step_order(mu, kt_ratio, random_parcels):
    """80 parcels (e = 0.7) released with random velocities, spins and overlaps: contacts open and
    close many times and the neighbour list is rebuilt; KE + elastic + dissipated stays at its
    initial value with an error that falls with the sub-step: normal dashpots only (k_t = 0), a
    tangential dashpot without friction (every contact slides), sticking tangential springs.
    Measured orders over t_c/20..t_c/80: 1.95, 2.5, 1.72; asserted >= 1.5, because the tangential
    force, unlike the normal one, gets no opening/closing correction in the Verlet step, which
    leaves first-order terms of small size at those events; and the residual at t_c/20 is within
    (omega h)^2/2 as for the head-on collision (measured 0.71, 0.56, 0.79 %)."""
    box = np.array([0.5, 0.4])
    res = []
    for spc in (20, 40, 80):
        p = random_parcels(80, 5, box)
        p.x = 0.25 * box + 0.5 * p.x
        d = DEM(DEMParams(kn=50.0, restitution=0.7, mu=mu, kt_ratio=kt_ratio, skin=0.005,
                          steps_per_contact=spc), p)
        e0 = p.kinetic_energy() + d.elastic_energy()
        d.run(0.5)
        assert d.dissipated > 0.05 * e0 and d.nlist.n_builds >= 2
        res.append(abs(p.kinetic_energy() + d.elastic_energy() + d.dissipated - e0) / e0)
    order = math.log(res[0] / res[2], 2) / 2
    assert order >= 1.5, res
    assert res[0] < 0.5 * (math.pi / 20) ** 2, res


def test_removing_parcels_keeps_the_account():
    """Dropping a parcel (as the coupled stepper does at an open side) resets the tangential springs
    of the remaining pairs; their energy goes to ``dissipated``, so KE + elastic + dissipated changes
    exactly by what leaves with the dropped parcel (its kinetic energy, it touches nothing)."""
    p = Parcels.from_radii([[0.0, 0.0], [2 * R - 1e-5, 0.0], [0.5, 0.5]], R, 1.0,
                           v=[[0.0, 0.3], [0.0, -0.3], [1.0, 0.0]])
    d = DEM(DEMParams(kn=KN, restitution=0.5, mu=0.5, steps_per_contact=50), p)
    h = d.dt_max()
    for _ in range(5):
        d.substep(h)
    assert abs(d.xi[0]) > 0                        # the pair sticks with a loaded spring
    total = p.kinetic_energy() + d.elastic_energy() + d.dissipated
    gone = 0.5 * p.M[2] * float(np.dot(p.v[2], p.v[2])) + 0.5 * p.I[2] * p.w[2] ** 2
    keep = np.array([True, True, False])
    p.keep(keep)
    d.remove(keep)
    after = p.kinetic_energy() + d.elastic_energy() + d.dissipated
    assert after == pytest.approx(total - gone, rel=1e-12)
