"""The particle solver's cavity set-ups and run object (pic/cavity.py) on a test-sized symmetric case."""

import pickle

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.params import Params
from cavitypde.pic.cavity import PRESETS, CavityRun, PicCavityResult, PicSetup, setup_case

#: test-sized symmetric case: a 2 cm disk with S3's Q_E and grains, the injection cut at 0.035 t_c
#: so that the pressure rise and fall both fit in a run of 0.08 t_c = 0.8 ms
CASE = Params(Q_E=5.6e5, R_m0=0.02, d_p=9e-5, geometry="symmetric", t_inj=3.5e-4, n_dir=32, t_end_star=0.08)
#: the default preset's 4 mm cells and one parcel per cell (~75 parcels: the settling of the template
#: costs ~ (bed size/parcel size)^3, so this is what fits the test budget)
KW = dict(cell=4e-3, parcels_per_cell=1.0, n_out=11)
#: steps before the pickled copy, and the step at which the copy and the run are compared
N_PICKLE, N_COMPARE = 35, 105


@pytest.fixture(scope="module")
def cache(_cavitypde_cache):
    """The session's cache folder (tests/conftest.py): the template is settled once for the run and
    shared with tests/cli/test_run_pic.py, which uses the same disk."""
    return _cavitypde_cache


@pytest.fixture(scope="module")
def setup(cache):
    return setup_case(CASE, **KW)


@pytest.fixture(scope="module")
def finished(setup):
    """The whole run, taken in chunks of at most 7 steps, pickled after N_PICKLE steps; its state
    after N_COMPARE steps is kept (pickled too) for the restart test."""
    run = CavityRun(setup)
    first = run.result()
    copy = at_compare = None
    while not run.done:
        for stop, _ in ((N_PICKLE, 0), (N_COMPARE, 1)):
            if run.n_steps < stop:
                run.advance(max_steps=min(7, stop - run.n_steps))
                break
        else:
            run.advance(max_steps=7)
        if copy is None and run.n_steps == N_PICKLE:
            copy = pickle.dumps(run)
        if at_compare is None and run.n_steps == N_COMPARE:
            at_compare = pickle.dumps(run)
    return run, first, (copy, at_compare)


def test_setup_contract(setup):
    s = setup
    assert isinstance(s, PicSetup) and "default" in PRESETS and "paper" in PRESETS
    g = s.gas
    assert g.bc == ("open",) * 4 and g.Q_E == CASE.Q_E and g.t_inj == CASE.t_inj
    assert g.r_inj == 4e-3 and g.T_I == pytest.approx(CASE.P0 / (CASE.rho_g0 * g.R_g))
    assert (g.x_I, g.y_I) == pytest.approx((0.5 * g.lx, 0.5 * g.ly)) and s.centre == (g.x_I, g.y_I)
    # domain: the closed model's outer ring radius at t_end plus 20 % and 4 cells, each side
    assert 0.5 * g.lx == pytest.approx(max(s.R_outer_expected, CASE.R_m0) * 1.2 + 4 * 4e-3, abs=4e-3)
    assert g.dx == pytest.approx(4e-3) and g.nx == g.ny
    assert s.parcel.gravity == (0.0, 0.0) and s.parcel.d_p == CASE.d_p
    assert s.t_end == pytest.approx(0.08 * CASE.t_c) and s.t_out[0] == 0.0 and s.t_out[-1] == s.t_end
    assert CASE.t_inj in s.t_out and len(s.t_out) == 12
    assert s.to_dict()["gas"]["nx"] == g.nx
    assert setup_case(CASE, gravity=True, **KW).parcel.gravity == (0.0, -9.81)


def test_bed_is_the_clipped_disk_with_an_initial_cavity(finished, setup):
    """At t = 0 every parcel centre lies within R_m0 of the injection point, no disk reaches inside
    R0, and the measured cavity starts between R0 and R0 + 2 r_max (the first layer's surfaces)."""
    run, first, _ = finished
    snap0 = first
    rmax = setup.packing.r * (1 + setup.packing.spread)
    assert first.t[0] == 0.0
    assert CASE.R0 <= first.R[0] <= CASE.R0 + 2 * rmax
    assert CASE.R_m0 - 2 * rmax <= first.R_m[0] <= CASE.R_m0 + rmax
    assert 50 <= run.n_parcels0 <= 1000
    assert snap0.P[0] == pytest.approx(CASE.P0)


def test_physics_of_the_test_cavity(finished, setup):
    """The cavity grows, the ring thins, R(theta) stays round, P rises during the injection and
    falls after it."""
    run, _, _ = finished
    res = run.result()
    assert res.status == 0 and res.success, res.message
    assert res.t[-1] == pytest.approx(setup.t_end)
    assert res.R[-1] > 1.5 * res.R[0]
    assert np.all(np.diff(res.R[3:]) > 0)
    thick = res.R_m - res.R
    assert thick[-1] < thick[0]
    # roundness: a sector's nearest parcel may sit one layer deeper than its neighbours' (granular
    # roughness ~ one parcel diameter 2 r_max) and the sectors are narrower than a parcel
    rmax = setup.packing.r * (1 + setup.packing.spread)
    for k in range(len(res.t)):
        assert np.max(np.abs(res.R_dir[k] - res.R[k])) <= 2 * rmax
    i_inj = int(np.flatnonzero(np.isclose(res.t, CASE.t_inj))[0])
    assert res.P[i_inj] > 1.5 * CASE.P0
    assert res.P[-1] < res.P[i_inj]
    assert res.extrema["P_max_Pa"] >= res.P.max()
    assert 0 < res.extrema["t_P_max_s"] <= CASE.t_inj * 1.5


def test_columns_are_the_closed_models(finished):
    run, _, _ = finished
    res = run.result()
    assert isinstance(res, PicCavityResult)
    cols = res.columns()
    names = ["t_s", "R_cavity_m", "Rdot_cavity_m_s", "P_cavity_Pa", "u_leak_m_s", "R_outer_m", "t_star",
             "R_star", "P_star", "u_star"]
    assert list(cols)[:10] == names
    assert all(np.asarray(v).shape == res.t.shape for v in cols.values())
    assert cols["t_star"] == pytest.approx(res.t / CASE.t_c)
    # the leak-off column is the cavity gas-mass budget of the same rows (eq. 3.8): the leaked mass
    # is injected - (cavity gas - its start), and u_l its second-order time difference over
    # rho_c 2 pi R, with rho_c A_c = the cavity gas and A_c = pi R^2, i.e. over 2 M_c/R
    leak, M_c, R = (np.asarray(cols[k]) for k in ("leaked_mass_kg_m", "cavity_gas_mass_kg_m", "R_cavity_m"))
    assert leak[0] == 0.0 and np.all(M_c > 0)
    inj = np.asarray(cols["injected_mass_kg_m"])
    assert np.max(np.abs(inj - (M_c - M_c[0]) - leak)) <= 1e-12 * max(M_c.max(), inj.max())
    u = np.gradient(leak, res.t, edge_order=2) * R / (2.0 * M_c)
    assert np.allclose(np.asarray(cols["u_leak_m_s"]), u, rtol=1e-9, atol=1e-12)
    out = res.outline()
    assert list(out) == ["t_s", "theta_rad", "R_cavity_m", "R_outer_m"]
    assert out["theta_rad"].size == res.t.size * CASE.n_dir
    # dR/dt from the parcels agrees with the slope of R(t) between outputs (the wall decelerates
    # smoothly; a central difference over 2 output intervals is within 30 %)
    k = len(res.t) // 2
    slope = (res.R[k + 1] - res.R[k - 1]) / (res.t[k + 1] - res.t[k - 1])
    assert res.Rdot[k] == pytest.approx(slope, rel=0.3)


def test_mass_budget(finished):
    """Gas in the domain = initial + injected - out through the open sides to 1e-10 of the gas mass;
    no parcel leaves in this short run, so the parcel mass is constant to round-off; the injected
    mass is Q_E/h_I min(t, t_inj)."""
    run, _, _ = finished
    res = run.result()
    b = res.budget
    gas = b["gas_mass_kg_m"]
    assert np.max(np.abs(b["mass_residual_kg_m"])) <= 1e-10 * gas.max()
    assert np.max(np.abs(gas - gas[0] - b["injected_mass_kg_m"] + b["outflow_mass_kg_m"])) <= 1e-10 * gas.max()
    assert b["outflow_mass_kg_m"][-1] > 0
    assert np.all(b["removed_parcel_mass_kg_m"] == 0.0)
    assert b["parcel_mass_kg_m"] == pytest.approx(np.full(res.t.size, b["parcel_mass_kg_m"][0]), rel=1e-13)
    h_I = CASE.h_I
    assert b["injected_mass_kg_m"] == pytest.approx(CASE.Q_E / h_I * np.minimum(res.t, CASE.t_inj), rel=1e-12)
    assert b["injected_energy_J_m"][-1] == pytest.approx(CASE.Q_E * CASE.t_inj, rel=1e-12)


def test_pickled_run_continues_identically(finished):
    """A run pickled after N_PICKLE steps and continued one step per call gives, at N_COMPARE steps,
    the same bytes as the run continued in chunks of 7 (state, time series so far, extrema)."""
    run, _, (blob, ref_blob) = finished
    assert blob is not None and ref_blob is not None
    copy, ref = pickle.loads(blob), pickle.loads(ref_blob)
    assert copy.progress is None
    while copy.n_steps < N_COMPARE:
        copy.advance(max_steps=1)
    assert copy.t == ref.t
    a, b = ref.result(), copy.result()
    for name in ("t", "R", "Rdot", "P", "u_l", "R_m", "R_dir"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert a.extrema == b.extrema
    sa, sb = ref.snapshot(), copy.snapshot()
    for k in sa:
        assert np.asarray(sa[k]).tobytes() == np.asarray(sb[k]).tobytes(), k
    assert pickle.dumps(copy.stepper.U) == pickle.dumps(ref.stepper.U)


def test_advance_stops_at_outputs(setup):
    run = CavityRun(setup)
    assert run.advance() is True and run.t == pytest.approx(setup.t_out[1])
    n = run.n_steps
    assert run.advance(max_steps=1) is False and run.n_steps == n + 1 and not run.done
    snap = run.snapshot()
    assert snap["rho"].shape == (setup.gas.nx, setup.gas.ny) and snap["x_p"].shape[1] == 2
    assert np.array_equal(snap["id_p"], np.arange(run.n_parcels0))
    run.progress = object()
    assert pickle.loads(pickle.dumps(run)).progress is None


def test_run_calls_on_output_at_the_start_and_at_each_output(setup, monkeypatch):
    """CavityRun.run(on_output=f): f once before the first step, then after every advance that
    stopped at an output time (not after one that stopped elsewhere), and the result at the end."""
    run = CavityRun(setup)
    stops = iter([True, False, True, True])
    calls = []

    def advance():
        hit = next(stops)
        calls.append(("advance", hit))
        if sum(c[0] == "advance" for c in calls) == 4:
            run.done = True
        return hit

    monkeypatch.setattr(run, "advance", advance)
    res = run.run(on_output=lambda: calls.append(("out", run.done)))
    assert [c[0] for c in calls] == ["out", "advance", "out", "advance", "advance", "out", "advance", "out"]
    assert calls[-1] == ("out", True) and res.t.shape == run.result().t.shape


@pytest.mark.parametrize("kw, field", [
    (dict(cells=3), "cells"), (dict(cells=5000), "cells"), (dict(cells=12.5), "cells"),
    (dict(preset="huge"), "preset"), (dict(t_end_star=-1.0), "t_end_star"), (dict(n_out=1), "n_out"),
])
def test_bad_setup_is_one_line(kw, field):
    with pytest.raises(CavityInputError) as e:
        setup_case(CASE, **kw)
    msg = str(e.value)
    assert "\n" not in msg and field in msg


def test_disk_too_large_for_the_paper_domain():
    big = CASE.replace(R_m0=0.85)
    with pytest.raises(CavityInputError) as e:
        setup_case(big, preset="paper")
    assert "\n" not in str(e.value) and "R_m0" in str(e.value)


def test_failure_keeps_what_was_computed(setup, monkeypatch):
    """A non-finite state from the stepper ends the run with status -1, a message with where and when,
    and the rows computed so far."""
    run = CavityRun(setup)
    run.advance()
    monkeypatch.setattr(run.stepper, "step", lambda dt: "gas cell (3, 4)")
    assert run.advance() is False
    res = run.result()
    assert res.status == -1 and not res.success and run.done
    assert "gas cell (3, 4)" in res.message and "t = " in res.message
    assert len(res.t) >= 2 and res.t[-1] == run.t


def test_bed_without_injection_stays_at_rest(setup):
    """The clipped template starts in equilibrium at the run's stiffness (overlaps relaxed): with no
    injection, gas and parcels stay at rest (without the relaxation the settled overlaps exploded the
    S4 bed at 1.5 m/s mean speed within 0.1 ms)."""
    import dataclasses

    quiet = dataclasses.replace(setup, gas=dataclasses.replace(setup.gas, Q_E=0.0))
    run = CavityRun(quiet)
    assert 0.99 < run.radius_scale <= 1.0
    run.advance(max_steps=40)
    snap = run.snapshot()
    assert np.max(np.abs(snap["v_p"])) < 1e-9
    assert np.max(np.abs(snap["u"])) < 1e-9 and np.max(np.abs(snap["P"] - CASE.P0)) < 1e-6 * CASE.P0


def test_buried_setup_and_a_few_steps(cache):
    """Buried bed (section 2.2): walls left/right/bottom, open top, injection `below` above the bottom
    at mid-width, bed surface D_b above it; the template is the domain's width so its walls are the
    domain's; the result carries the per-direction model's R_eff columns."""
    case = Params(Q_E=5.6e5, D_b=0.012, d_p=9e-5, geometry="buried", t_end_star=0.01, n_dir=32)
    s = setup_case(case, cell=8e-3, parcels_per_cell=1.0, below=0.012, n_out=3)
    g = s.gas
    assert g.bc == ("wall", "wall", "wall", "open")
    assert (g.x_I, g.y_I) == pytest.approx((0.5 * g.lx, 0.012))
    assert s.packing.width == pytest.approx(g.lx, rel=1e-12)
    assert s.clip == pytest.approx(0.012 + 0.012)
    assert g.ly >= 0.012 + 3 * 0.012
    run = CavityRun(s)
    snap = run.snapshot()
    x, r = snap["x_p"], snap["r_p"]
    assert np.all(x[:, 1] + r <= s.clip + 1e-12)
    assert np.all(x[:, 0] - r >= -0.02 * r) and np.all(x[:, 0] + r <= g.lx + 0.02 * r)
    assert len(run.stepper.dem.walls) == 3
    run.advance(max_steps=15)
    res = run.result()
    cols = res.columns()
    assert "R_eff_m" in cols and "R_eff_star" in cols
    assert cols["R_eff_star"] == pytest.approx(cols["R_eff_m"] / case.D_b)
    assert res.status == 0 and not run.done
    b = run._measure()["budget"]
    assert abs(b["mass_residual"]) <= 1e-10 * b["gas_mass"]


def test_paper_preset():
    """Section 2.2: 1.6 m x 1.6 m on 400 x 400 cells, injection at (0.8, 0.8) (symmetric) or (0.8, 0.3)
    (buried); parcels of the 800 x 800 settling lattice on 1.6 m (pitch 2 mm = 2.1 r (1 + spread))."""
    s = setup_case(CASE, preset="paper")
    g = s.gas
    assert (g.nx, g.ny, g.lx, g.ly) == (400, 400, 1.6, 1.6) and g.dx == pytest.approx(4e-3)
    assert s.centre == pytest.approx((0.8, 0.8))
    assert 2.1 * s.packing.r * (1 + s.packing.spread) == pytest.approx(1.6 / 800)
    b = setup_case(Params(Q_E=5.6e4, D_b=0.032, d_p=9e-5, geometry="buried"), preset="paper")
    assert b.centre == pytest.approx((0.8, 0.3)) and b.gas.bc == ("wall", "wall", "wall", "open")
    assert b.clip == pytest.approx(0.332) and b.packing.width == pytest.approx(1.6)
    assert setup_case(CASE, preset="paper", cells=200).gas.nx == 200


def test_buried_default_depth_is_sized_from_the_case():
    """Default preset: the injection point sits BURIED_BELOW_REL = 2 times the per-direction model's
    deepest cavity extent below it (max over t and theta of R(theta) cos(theta), computed here from
    the model's outline) plus 4 cells above the bottom wall, at most the paper's 0.3 m; the paper
    preset keeps 0.3 m and ``below=`` overrides both.  Buried templates settle with the local
    damping, symmetric ones without (today's algorithm, bit for bit)."""
    from cavitypde.model import solve
    from cavitypde.pic.cavity import BURIED_BELOW, buried_depth

    case = Params(Q_E=5.6e5, D_b=0.032, d_p=9e-5, geometry="buried", t_end_star=0.5, n_dir=32)
    x = solve(case, "asymmetric").extra
    down = float(np.max(np.asarray(x["R_dir"]) * np.cos(x["theta"])[None, :]))
    assert 0.01 < down < 0.05                        # the cavity, not the ring (R_m0(0) = 9 D_b = 0.29 m)
    s = setup_case(case, n_out=3)
    assert s.centre[1] == pytest.approx(2.0 * down + 4 * 4e-3, rel=1e-12)
    assert s.clip == pytest.approx(s.centre[1] + case.D_b, rel=1e-12)
    assert s.gas.ly >= s.clip + 2 * case.D_b and s.packing.damping == 0.3
    assert setup_case(case, cell=8e-3, n_out=3).centre[1] == pytest.approx(2.0 * down + 4 * 8e-3, rel=1e-12)
    assert setup_case(case, preset="paper", n_out=3).centre[1] == BURIED_BELOW == 0.3
    assert setup_case(case, below=0.05, n_out=3).centre[1] == 0.05
    assert buried_depth(0.2, 4e-3) == 0.3                      # capped at the paper's depth
    assert setup_case(CASE, **KW).packing.damping == 0.0


def test_buried_default_width_is_capped_by_the_cavity():
    """Default preset: each side wall stands at the smaller of the ring's rule (max(ring half-extent,
    4 D_b) x 1.2 + 4 cells, the ring's half-extent max |R_m(theta) sin(theta)| of the per-direction
    model) and BURIED_SIDE_REL = 4 times the model's widest cavity extent max |R(theta) sin(theta)|
    plus 4 cells (both computed here from the model's outline); ``half_width=`` overrides it, only for
    buried default set-ups."""
    from cavitypde.model import solve

    for D_b, capped in ((0.032, False), (0.096, True)):
        case = Params(Q_E=5.6e5, D_b=D_b, d_p=9e-5, geometry="buried", t_end_star=1.0, n_dir=32)
        x = solve(case, "asymmetric").extra
        s_th = np.abs(np.sin(x["theta"]))[None, :]
        ring = float(np.max(np.asarray(x["R_m_dir"]) * s_th))
        cav = float(np.max(np.asarray(x["R_dir"]) * s_th))
        assert 4.5 * D_b < ring < 6 * D_b and 0.01 < cav < 0.1
        expect = min(max(ring, 4 * D_b) * 1.2 + 4 * 4e-3, 4.0 * cav + 4 * 4e-3)
        assert (expect < max(ring, 4 * D_b) * 1.2 + 4 * 4e-3) is capped
        s = setup_case(case, n_out=3)
        h = s.gas.lx / s.gas.nx
        assert s.centre[0] == pytest.approx(0.5 * s.gas.lx, rel=1e-12)
        assert 2 * expect <= s.gas.lx < 2 * expect + h       # whole cells of 4 mm, rounded up
        assert s.packing.width == pytest.approx(s.gas.lx, rel=1e-12)
    s = setup_case(case, n_out=3, half_width=0.1)
    assert s.gas.lx == pytest.approx(0.2, rel=1e-12)
    for bad, kw in ((0.001, {}), (True, {}), (0.1, {"preset": "paper"})):
        with pytest.raises(CavityInputError, match="half_width"):
            setup_case(case, half_width=bad, n_out=3, **kw)
    with pytest.raises(CavityInputError, match="half_width"):
        setup_case(CASE, half_width=0.1, n_out=3)


def test_output_times_never_put_two_rows_next_to_each_other():
    """t_inj joins the uniform output times, unless one of them lies within 1e-9 t_end of it: that
    one becomes t_inj (a row 1e-18 s from another would make the leak-off's budget difference a
    difference over round-off).  S4's t_c = 0.01 s with t_inj = 0.009 s is such a case
    (linspace gives 0.009000000000000001)."""
    from cavitypde.pic.cavity import _output_times

    t_end = 0.01
    assert abs(np.linspace(0.0, t_end, 51)[45] - 0.009) > 0        # the near-miss of the bug
    t = _output_times(t_end, 51, 0.009)
    assert len(t) == 51 and 0.009 in t and np.min(np.diff(t)) > 1e-9 * t_end
    t = _output_times(t_end, 51, 0.0091)                           # a genuine extra row
    assert len(t) == 52 and 0.0091 in t and t[0] == 0.0 and t[-1] == t_end
    for t_inj in (0.02, t_end, t_end * (1 - 1e-12), 1e-15):          # outside, or at an end: no extra row
        t = _output_times(t_end, 51, t_inj)
        assert len(t) == 51 and t[0] == 0.0 and t[-1] == t_end and np.min(np.diff(t)) > 1e-9 * t_end
    s = setup_case(Params(Q_E=5.6e5, R_m0=0.064, d_p=9e-5, geometry="symmetric", t_inj=0.009), n_out=51)
    assert len(s.t_out) == 51 and 0.009 in s.t_out
