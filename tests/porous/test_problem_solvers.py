"""The linear solvers of the Picard sweeps (issue 12, performance): our solve of the matrix FiPy builds
(:class:`cavitypde.porous.problem.SparseSolver`: ``lu``, ``lu-reuse``, ``ilu``) against FiPy's own SciPy LU
(:func:`cavitypde.porous.problem.fipy_lu_solver`, the reference path).

The fixed point of the Picard sweeps does not depend on the linear solver; every solver solves each
linear system to a relative accuracy of 1e-13, far below the Picard tolerance.  So on one 5e3-cell bed
(resolution 44: 4988 cells) the converged pressures of every path must agree with FiPy's LU to the
Picard tolerance (1e-10 of the scale max(P_c, P0)), for the three momentum laws, with the same mass
rate through the cavity (to 1e-8 relative: the tolerance times the condition of the flux sum).
"""

import numpy as np
import pytest
import scipy.sparse as sp

from cavitypde.errors import CavityInputError
from cavitypde.porous import bed2d, meshes
from cavitypde.porous import exact as ex
from cavitypde.porous.problem import (LAWS, FaceOperators, SparseSolver, default_solver, fipy_lu_solver,
                                     forchheimer_conductance, forchheimer_conductance_derivatives)

TOL = 1e-10
PC = 5e5


@pytest.fixture(scope="module")
def bed():
    g = bed2d.circle_geometry(0.01, 0.02)
    md = meshes.read_mesh(meshes.bed_mesh_file(g, 44))
    assert 4000 < md.n_cells < 6000
    return g, md


@pytest.mark.parametrize("law", LAWS)
def test_new_paths_agree_with_fipy_lu(bed, law):
    g, md = bed
    med = ex.Medium(d_p=4e-4)
    ref = bed2d.solve_steady(g, PC, med, law, mesh=md, tol=TOL, solver=fipy_lu_solver())
    assert ref.success and "linear_solver" not in ref.extra
    for method in ("lu", "lu-reuse", "ilu"):
        s = bed2d.solve_steady(g, PC, med, law, mesh=md, tol=TOL, solver=SparseSolver(method))
        assert s.success, (method, s.message)
        assert np.max(np.abs(s.P - ref.P)) / PC < TOL, method
        assert abs(s.mdot_cavity / ref.mdot_cavity - 1) < 1e-8, method
        assert abs(s.mdot_surface / s.mdot_cavity - 1) < 1e-6, method
        lin = s.extra["linear_solver"]
        assert lin["solves"] == s.sweeps and lin["fallbacks"] == 0, (method, lin)
        if method == "lu-reuse":  # the point of the reuse: fewer factorisations than sweeps
            assert lin["factorizations"] < s.sweeps / 2, lin


def test_default_solver_is_the_reuse_path():
    s = default_solver()
    assert isinstance(s, SparseSolver) and s.method == "lu-reuse"


def _laplacian(n, shift=0.0):
    main = np.full(n, 2.0 + shift)
    return sp.diags([-np.ones(n - 1), main, -np.ones(n - 1)], [-1, 0, 1], format="csr")


def test_reuse_follows_a_changing_matrix_and_counts():
    """A reused factorisation of a nearby matrix converges by refinement; a far matrix is refactorised
    (counted), and every answer is the exact solution to the linear tolerance."""
    n = 200
    rng = np.random.default_rng(1)
    b = rng.random(n)
    s = SparseSolver("lu-reuse")
    A0 = _laplacian(n, 0.1)
    x0 = s.solve(A0, b)
    assert s.stats["factorizations"] == 1
    A1 = _laplacian(n, 0.101)  # 1% change of the diagonal shift: reuse converges
    x1 = s.solve(A1, b, x0=x0)
    assert s.stats["factorizations"] == 1 and s.stats["inner_iterations"] >= 2
    assert np.max(np.abs(A1 @ x1 - b)) < 1e-10 * np.max(np.abs(b)) * 1e3
    assert np.max(np.abs(x1 - sp.linalg.spsolve(A1.tocsc(), b))) < 1e-11 * np.max(np.abs(x1))
    A2 = _laplacian(n, 10.0)  # far away: contraction too slow, refactorised
    x2 = s.solve(A2, b, x0=x1)
    assert s.stats["refactorizations"] == 1 and s.stats["factorizations"] == 2
    assert np.max(np.abs(x2 - sp.linalg.spsolve(A2.tocsc(), b))) < 1e-11 * np.max(np.abs(x2))
    assert "2 LU factorisations" in s.note() and "1 after a slow reuse" in s.note()


def test_ilu_falls_back_to_lu_counted():
    """GMRES with a too small iteration budget does not converge: the LU answer, counted as a fallback."""
    n = 400
    A = _laplacian(n, 1e-4)
    b = np.ones(n)
    s = SparseSolver("ilu", iterations=1, drop_tol=0.5, fill_factor=1.0)
    x = s.solve(A, b)
    assert s.stats["fallbacks"] == 1
    assert np.max(np.abs(x - sp.linalg.spsolve(A.tocsc(), b))) < 1e-11 * np.max(np.abs(x))
    assert "1 fallbacks to LU" in s.note()


@pytest.mark.parametrize("kw, match", [(dict(method="cg"), "method"), (dict(tolerance=1e-3), "tolerance"),
                                       (dict(iterations=0), "iterations"), (dict(max_contraction=1.5),
                                                                            "max_contraction")])
def test_bad_solver_options(kw, match):
    with pytest.raises(CavityInputError, match=match) as e:
        SparseSolver(**kw)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("law", LAWS)
def test_newton_agrees_with_picard(bed, law):
    """Newton (exact Jacobian of the face-flux balance) converges to Picard's fixed point to the Picard
    tolerance, in a handful of steps (quadratic convergence: darcy and ergun 5-6 on this bed, against 11-21
    Picard sweeps), with no Picard replacement step and no operator mismatch."""
    g, md = bed
    med = ex.Medium(d_p=4e-4)
    ref = bed2d.solve_steady(g, PC, med, law, mesh=md, tol=TOL)
    s = bed2d.solve_steady(g, PC, med, law, mesh=md, tol=TOL, method="newton")
    assert ref.success and s.success, (ref.message, s.message)
    assert "Newton converged" in s.message and "Picard" not in s.message, s.message
    assert np.max(np.abs(s.P - ref.P)) / PC < TOL
    assert abs(s.mdot_cavity / ref.mdot_cavity - 1) < 1e-8
    assert abs(s.mdot_surface / s.mdot_cavity - 1) < 1e-6
    assert s.sweeps <= 8 < ref.sweeps, (s.sweeps, ref.sweeps)


def test_face_operators_match_fipy(bed):
    """The sparse operators of the Newton Jacobian reproduce FiPy's face value, face gradient and
    least-squares cell gradient of a non-trivial field to rounding."""
    from cavitypde.porous.problem import import_fipy

    fipy = import_fipy()
    g, md = bed
    mesh = md.mesh
    cav = np.asarray(md.groups["cavity"], bool)
    x, y = (np.asarray(c, float) for c in mesh.cellCenters)
    v = fipy.CellVariable(mesh=mesh, value=np.sin(7 * x) * np.cos(5 * y) + x * y)
    v.constrain(3.0, cav)
    ops = FaceOperators(mesh, cav, np.full(mesh.numberOfFaces, 3.0))
    P = np.asarray(v.value, float)
    grad = np.asarray(v.faceGrad.value, float)
    N, T = ops.face_gradient(P)
    ref = np.max(np.abs(grad))
    assert np.max(np.abs(N - np.sum(grad * ops.n, axis=0))) < 1e-12 * ref
    assert np.max(np.abs(T - np.sum(grad * ops.t, axis=0))) < 1e-12 * ref
    assert np.max(np.abs(ops.Af @ P + ops.af - np.asarray(v.arithmeticFaceValue.value))) < 1e-12 * np.max(np.abs(P))
    lsq = np.asarray(v.leastSquaresGrad.value, float)
    for k in range(2):
        assert np.max(np.abs(ops.lsq[k] @ P - lsq[k])) < 1e-11 * np.max(np.abs(lsq))


def test_conductance_derivatives_by_differences():
    """dk/dG and dk/drho_F of the Forchheimer conductance against central differences (relative step
    1e-6: truncation ~1e-12, rounding ~1e-10 of the derivative)."""
    med = ex.Medium(d_p=4e-4)
    G = np.array([1e2, 1e5, 1e7, 3e8])
    rho = np.array([0.5, 1.2, 3.0, 6.0])
    _, kG, kr = forchheimer_conductance_derivatives(G, rho, med.mu, med.K, med.c_F)
    h = 1e-6
    dG = (forchheimer_conductance(G * (1 + h), rho, med.mu, med.K, med.c_F)
          - forchheimer_conductance(G * (1 - h), rho, med.mu, med.K, med.c_F)) / (2 * h * G)
    dr = (forchheimer_conductance(G, rho * (1 + h), med.mu, med.K, med.c_F)
          - forchheimer_conductance(G, rho * (1 - h), med.mu, med.K, med.c_F)) / (2 * h * rho)
    assert np.allclose(kG, dG, rtol=1e-6, atol=0) and np.allclose(kr, dr, rtol=1e-6, atol=0)


def test_newton_outside_its_scope_uses_picard_with_a_note():
    """On a 1-D mesh Newton is not defined: the solve is Picard's, and the message says so."""
    from cavitypde.porous.problem import GasFlowProblem, import_fipy

    fipy = import_fipy()
    med = ex.Medium(d_p=4e-4)
    mesh = fipy.Grid1D(nx=40, dx=1e-3)
    faces = np.asarray(mesh.faceCenters[0], float)
    dirichlet = {"in": (faces < 1e-9, 3 * med.P0), "out": (faces > 0.04 - 1e-9, med.P0)}
    pb = GasFlowProblem(mesh, med, "ergun-local", dirichlet, med.P0)
    rep = pb.newton(1e-10, 100)
    assert rep.success and "newton needs a steady 2-D problem: Picard used" in rep.message, rep.message
