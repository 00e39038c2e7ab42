"""The 2-D solver on gmsh meshes (issue "FiPy 2-D porous-flow solver"): exact bipolar Darcy flow under a
free surface, conservation, the ring against the radial solver and the exact radial solutions, bad geometry.

Orders.  On the bed's unstructured triangles the two-point flux with the deferred non-orthogonal
correction converges at first order (measured total-flux errors 1.25e-2, 4.7e-3, 2.8e-3 at resolution 32,
64, 128: orders 1.42, 0.72, mean 1.07); the mesh irregularity makes single face fluxes noisy, so the local
flux is compared per direction bin (16 bins: 1.8e-2, 7.6e-3, 4.3e-3).  On the structured (orthogonal)
polar ring the scheme is second order like the radial solver (orders 1.71-1.93 measured for 32-128).
"""

import math

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.porous import bed2d, meshes, radial
from cavitypde.porous import exact as ex
from cavitypde.porous.problem import GasFlowProblem

MED = ex.Medium(d_p=1e-4)
A, H, PC = 0.01, 0.02, 3e5  # circle radius, centre depth (h/a = 2), cavity pressure
NB = 16


@pytest.fixture(scope="module")
def bipolar():
    return ex.bipolar_darcy(A, H, PC, MED)


@pytest.fixture(scope="module")
def farfield_runs(bipolar):
    """Bed 10 h deep, 20 h wide, walls held at the exact half-plane pressure: only the mesh error is left."""
    g = meshes.BedGeometry(width=20 * H, height=10 * H, depth=H, radius=A)
    return {n: bed2d.solve_steady(g, PC, MED, "darcy", resolution=n, far_field=bipolar["pressure"], tol=1e-9)
            for n in (32, 64, 128)}


def test_bipolar_total_leakoff_first_order(farfield_runs, bipolar):
    err = np.array([abs(s.mdot_cavity / bipolar["m_dot"] - 1) for s in farfield_runs.values()])
    orders = np.log2(err[:-1] / err[1:])
    assert all(s.success for s in farfield_runs.values())
    assert err[-1] < 5e-3 and np.all(np.diff(err) < 0), err
    assert np.all(orders > 0.6) and math.log2(err[0] / err[-1]) / 2 > 0.9, (err, orders)


def test_bipolar_local_flux_per_direction(farfield_runs, bipolar):
    """u_l(theta) from the conservative face fluxes, averaged over 16 direction bins, against the exact
    bin average of j(theta) R_g T0 / P_c."""
    th = 2 * np.pi * np.arange(NB) / NB
    tt = np.linspace(-np.pi / NB, np.pi / NB, 401)
    u = lambda t: bipolar["local_flux"](A * np.sin(t), -H - A * np.cos(t)) * MED.RgT / PC  # noqa: E731
    exact_bins = np.array([np.trapezoid(u(c + tt), tt) / (2 * np.pi / NB) for c in th])
    assert exact_bins[NB // 2] > 2.5 * exact_bins[0]  # towards the surface (theta = pi): (h+a)/(h-a) = 3 at the poles
    err = [float(np.max(np.abs(s.leakoff_profile(th) / exact_bins - 1))) for s in farfield_runs.values()]
    assert err[1] < 1e-2 and err[2] < 0.6 * err[1] and err[1] < 0.6 * err[0], err


def test_bed_with_walls_within_one_percent_and_conservative(bipolar):
    """The default bed (40 h x 20 h, no-flux walls and bottom) reproduces the half-plane leak-off within 1%
    (measured -0.72% at resolution 64, of which ~0.2% is the truncation of the bed), and the flux
    through the cavity equals the flux through the free surface to 1e-6 (measured 7e-12)."""
    g = bed2d.circle_geometry(A, H)
    assert (g.width, g.height) == (40 * H, 20 * H)
    s = bed2d.solve_steady(g, PC, MED, "darcy", resolution=64, tol=1e-9)
    assert abs(s.mdot_cavity / bipolar["m_dot"] - 1) < 1e-2
    assert abs(s.mdot_surface / s.mdot_cavity - 1) < 1e-6 and s.mdot_walls == 0.0


def test_ergun_conservation_and_inertia():
    """Ergun (local density), P_c = 5 P0, d_p = 1 mm: Picard converges on the solution, cavity flux =
    surface flux to 1e-6, and inertia cuts the leak-off well below Darcy's."""
    med = ex.Medium(d_p=1e-3)
    g = bed2d.circle_geometry(A, H)
    s = bed2d.solve_steady(g, 5e5, med, "ergun-local", resolution=32, tol=1e-10)
    d = bed2d.solve_steady(g, 5e5, med, "darcy", resolution=32, tol=1e-10)
    assert s.success and s.change < 1e-10
    assert abs(s.mdot_surface / s.mdot_cavity - 1) < 1e-6
    assert s.mdot_cavity < 0.5 * d.mdot_cavity


def _ring_flux(law, n, med, R, Rm, Pc):
    md = meshes.read_mesh(meshes.ring_mesh_file(meshes.RingGeometry(R, Rm), n))
    pb = GasFlowProblem(md.mesh, med, law, {"cavity": (md.groups["cavity"], Pc), "outer": (md.groups["outer"], med.P0)},
                        med.P0)
    rep = pb.picard(1e-10, 300)
    assert rep.success
    m_c, m_o = -pb.boundary_flux("cavity") / (2 * np.pi), pb.boundary_flux("outer") / (2 * np.pi)
    assert abs(m_o / m_c - 1) < 1e-6
    return m_c


@pytest.mark.parametrize("law", ["darcy", "ergun-local", "ergun-ambient"])
def test_ring_mesh_reproduces_radial_solutions(law):
    """Structured polar ring: the flux per radian converges to the exact radial flux at second order
    (like radial.solve_steady), and agrees with the radial solver on the same radial cells."""
    med = ex.Medium(d_p=4e-4)
    R, Rm, Pc = 0.01, 0.05, 5e5
    m_ex = float(ex.steady_flux(R, Rm, Pc, med, law, reference=True))
    ms = [_ring_flux(law, n, med, R, Rm, Pc) for n in (32, 64, 128)]
    err = np.abs(np.array(ms) / m_ex - 1)
    orders = np.log2(err[:-1] / err[1:])
    assert np.all(orders > 1.65) and orders[-1] > 1.8 and err[-1] < 1.5e-3, (err, orders)
    n_r = math.ceil(math.log(Rm / R) * 128 / (2 * math.pi))
    rad = radial.solve_steady(R, Rm, Pc, med, law, cells=n_r, grading="log")
    assert abs(rad.m / m_ex - 1) < 1.5e-3 and abs(ms[-1] / rad.m - 1) < 2.5e-3


def test_cavitypde_cache_reused(_cavitypde_cache):
    g = meshes.BedGeometry(width=0.4, height=0.2, depth=0.02, radius=0.01)
    p1 = meshes.bed_mesh_file(g, 16)
    t1 = p1.stat().st_mtime_ns
    p2 = meshes.bed_mesh_file(g, 16)
    assert p1 == p2 and p2.stat().st_mtime_ns == t1 and str(p1).startswith(str(_cavitypde_cache))
    assert meshes.bed_mesh_file(g, 24) != p1  # the resolution is part of the key
    md = meshes.read_mesh(p1)
    assert set(md.groups) == {"cavity", "surface", "walls"}
    ext = np.asarray(md.mesh.exteriorFaces)
    allb = md.groups["cavity"] | md.groups["surface"] | md.groups["walls"]
    assert np.array_equal(ext, allb)  # every exterior face belongs to exactly one named part
    assert md.groups["cavity"].sum() == 16


def test_outline_cavity_and_profile():
    """An outline R(theta) from the per-direction model's convention (theta = 0 at the bottom): the face
    directions span the circle, and a finer outline of a circle gives the circle's leak-off."""
    th = 2 * np.pi * np.arange(64) / 64
    pts = meshes.polar_outline(th, np.full(64, A))
    assert np.allclose(pts[0], [0.0, -A]) and np.allclose(pts[32], [0.0, A], atol=1e-15)
    W, Hh = bed2d.default_bed(H, A)
    g = meshes.outline_geometry(pts, H, W, Hh)
    s = bed2d.solve_steady(g, PC, MED, "darcy", resolution=32, tol=1e-9)
    c = bed2d.solve_steady(bed2d.circle_geometry(A, H), PC, MED, "darcy", resolution=32, tol=1e-9)
    assert abs(s.mdot_cavity / c.mdot_cavity - 1) < 1e-2
    assert s.theta.min() < 0.2 and s.theta.max() > 2 * np.pi - 0.2


@pytest.mark.parametrize("kw, match", [
    (dict(radius=0.021, depth=0.02), "free surface"),
    (dict(radius=0.01, depth=0.195), "bottom"),
    (dict(radius=0.0, depth=0.02), "radius"),
    (dict(radius=-1.0, depth=0.02), "radius"),
    (dict(radius=0.01, depth=0.02, width=0.015), "side wall"),
])
def test_bad_circle_geometry(kw, match):
    kw = {"width": 0.4, "height": 0.2, **kw}
    with pytest.raises(CavityInputError, match=match) as e:
        meshes.BedGeometry(**kw)
    assert "\n" not in str(e.value)


def test_bad_outline():
    bow = np.array([[0, 0], [1, 1], [1, 0], [0, 1]] * 1, float) * 0.01
    bow = np.concatenate([bow, bow[:, ::-1] * 0.5 + 0.003])  # 8 points, crossing edges
    with pytest.raises(CavityInputError, match="intersects itself"):
        meshes.outline_geometry(bow, 0.05, 0.4, 0.2)
    with pytest.raises(CavityInputError, match="R > 0"):
        meshes.polar_outline(np.linspace(0, 6, 10), np.r_[np.ones(9), 0.0])
    with pytest.raises(CavityInputError, match="points"):
        meshes.outline_geometry(np.zeros((3, 2)), 0.05, 0.4, 0.2)
    with pytest.raises(CavityInputError, match="resolution"):
        meshes.bed_mesh_file(bed2d.circle_geometry(A, H), 10**6)
    with pytest.raises(CavityInputError, match="cells"):
        bed2d.mesh_for(bed2d.circle_geometry(A, H), 4000)


@pytest.mark.parametrize("name, groups", [("bed_circle.geo", {"cavity", "surface", "walls", "bed"}),
                                          ("ring.geo", {"cavity", "outer", "ring"})])
def test_geo_sources_build(name, groups, tmp_path):
    """The .geo twins in meshes/ mesh with gmsh and carry the physical groups the solver expects."""
    from pathlib import Path

    import meshio

    geo = Path(__file__).resolve().parents[2] / "meshes" / name
    gm = meshes._gmsh_session()
    try:
        gm.open(str(geo))
        if name == "bed_circle.geo":
            gm.option.setNumber("Mesh.MeshSizeMax", 0.05)
        gm.model.mesh.generate(2)
        out = tmp_path / (geo.stem + ".msh")
        gm.write(str(out))
    finally:
        gm.clear()
    m = meshio.read(out)
    assert set(m.field_data) == groups
    assert sum(len(c.data) for c in m.cells if c.type in ("triangle", "quad")) > 100


def test_damaged_cache_file_is_rebuilt_and_unwritable_cache_is_one_line(tmp_path, monkeypatch):
    g = bed2d.circle_geometry(A, H)
    p = meshes.bed_mesh_file(g, 12)
    n = meshes.read_mesh(p).n_cells
    p.write_text("$MeshFormat\ngarbage\n")
    assert bed2d.mesh_for(g, 12).n_cells == n  # rebuilt, same mesh
    ro = tmp_path / "ro"
    ro.write_text("a file, not a folder")
    monkeypatch.setenv("CAVITYPDE_CACHE", str(ro))
    with pytest.raises(CavityInputError, match="CAVITYPDE_CACHE") as e:
        meshes.bed_mesh_file(g, 12)
    assert "\n" not in str(e.value)


def test_transient_filling_storage_and_steady_limit():
    """Bed filling from P0 with the cavity held at P_c (implicit Euler): the gas stored in the bed equals the
    time integral of (cavity flux - surface flux) to the Picard tolerance, and the fluxes tend to the steady
    solution on the same mesh."""
    med = ex.Medium(d_p=1e-4)
    g = bed2d.circle_geometry(A, H, 0.2, 0.1)
    md = bed2d.mesh_for(g, 16)
    steady = bed2d.solve_steady(g, PC, med, "darcy", mesh=md, tol=1e-10)
    tau = med.alpha_g * med.mu * (0.1) ** 2 / (med.K * PC)  # diffusive time over the bed depth
    hist, fin = bed2d.solve_transient(g, PC, med, "darcy", t_end=6 * tau, dt0=1e-4 * tau, growth=1.3,
                                      dt_max=tau / 8, mesh=md, tol=1e-11)
    assert fin.success and hist["t_s"][-1] == pytest.approx(6 * tau)
    through = np.sum(np.diff(hist["t_s"]) * (hist["mdot_cavity_kg_m_s"][1:] - hist["mdot_surface_kg_m_s"][1:]))
    assert abs(hist["bed_gas_kg_m"][-1] / through - 1) < 1e-8
    assert hist["mdot_cavity_kg_m_s"][1] > 2 * hist["mdot_surface_kg_m_s"][1]  # filling: far from steady
    # measured 1.7e-3 at 3 tau (still relaxing), 1e-3 asserted at 6 tau
    assert abs(hist["mdot_surface_kg_m_s"][-1] / steady.mdot_cavity - 1) < 1e-3
    assert abs(hist["mdot_cavity_kg_m_s"][-1] / steady.mdot_cavity - 1) < 1e-3
