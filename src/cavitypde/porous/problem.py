r"""One mesh-agnostic FiPy problem: isothermal compressible gas through a packed bed (Darcy/Forchheimer).

Equations (superficial velocity u; ideal gas rho = P/(R_g T0); SPEC.md, paper eq. 3.10)::

    alpha_g d(rho)/dt + div(rho u) = 0                                       gas storage + mass
    -grad P = (mu/K) u + c_F rho_F |u| u,   c_F = 1.75 (1-alpha_g)/(alpha_g^3 d_p)   Ergun / Forchheimer

``rho_F`` is the density in the inertial term: 0 (``darcy``), the local rho (``ergun-local``) or rho_g0
(``ergun-ambient``).  Inverting the Forchheimer law face by face with the root of
:func:`forchheimer_root` gives ``u = -k(|G|) grad P`` with ``G = -grad P`` and ::

    k(|G|) = u/G = (K/mu) * 2/(1 + sqrt(1 + 4 b |S|)),  S = |G| K/mu,  b = c_F rho_F K/mu   [m^2 Pa^-1 s^-1]

so the mass equation is the nonlinear diffusion equation ``(alpha_g/(R_g T0)) dP/dt = div(Gamma grad P)``
with ``Gamma = w rho_f k(s |grad P|_f)`` on the faces.  ``w`` and ``s`` are optional face arrays for a
mapped coordinate (the moving ring's s = r^2 - R^2 has s = 2 r, w = 4 r^2; default 1).

Numerics.  The mesh is any FiPy mesh (``CylindricalGrid1D``, ``Grid1D``, ``Gmsh2D``...).  The equation is
built once with an explicit ``FaceVariable`` coefficient; one Picard sweep evaluates the face law from
FiPy's face operators -- ``P.arithmeticFaceValue`` (the Dirichlet value on a constrained face) and
``P.faceGrad`` (two-point normal difference, which on a constrained face uses the half-cell to the face
value; on unstructured meshes a tangential part from the averaged cell gradients, used only in |grad P|)
-- sets the coefficient in place and solves the linear problem with the solver passed as ``solver=``
(default :class:`SparseSolver` ``"lu-reuse"``: FiPy assembles the matrix through its public term API and
SciPy solves it, one LU factorisation reused over the sweeps; FiPy's own LU is :func:`fipy_lu_solver`).  The sweeps are Anderson-accelerated (:func:`picard_iterate`; the fixed point is
Picard's) and stop when the *solution* change max|P_new - P_old|/scale < tol.  Transients: implicit
Euler, Picard sweeps inside each step.

Fluxes.  The conservative face mass flux is the one the discrete balance uses:
``F_f = -(Gamma_f (grad P . n)_f + c_f) A_f`` with the two-point normal difference and, on skewed 2-D
meshes, the deferred non-orthogonal correction c_f (:meth:`GasFlowProblem._setup_correction`), positive
along the face normal (outward on boundary faces) [kg s^-1 per unit depth in 2-D, per radian on cylindrical 1-D meshes,
whose face areas are r_f].

FiPy import.  FiPy parses ``sys.argv`` (``--petsc``, ``--trilinos``...) and reads ``FIPY_SOLVERS`` the
first time it is imported; :func:`import_fipy` imports it with a neutral argv and environment so a user's
command line or environment cannot select a solver suite, and every solve passes ``solver=`` explicitly.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

import numpy as np

from cavitypde.checks import choice, fail, integer, is_real, require
from cavitypde.model.kernels import forchheimer_root
from cavitypde.result import SolverResult

#: Momentum laws.
LAWS = ("darcy", "ergun-local", "ergun-ambient")

_FIPY = None


def import_fipy():
    """Import FiPy immune to ``sys.argv`` and ``FIPY_*`` environment variables (see module docstring)."""
    global _FIPY
    if _FIPY is not None:
        return _FIPY
    saved_argv = sys.argv
    saved_env = {k: os.environ[k] for k in list(os.environ) if k.startswith("FIPY_")}
    try:
        sys.argv = sys.argv[:1] if sys.argv else ["cavitypde"]
        for k in saved_env:
            del os.environ[k]
        os.environ["FIPY_SOLVERS"] = "scipy"
        import fipy
        import fipy.solvers.scipy  # noqa: F401  the suite our default_solver uses
    finally:
        sys.argv = saved_argv
        os.environ.pop("FIPY_SOLVERS", None)
        os.environ.update(saved_env)
    _FIPY = fipy
    return fipy


def fipy_lu_solver():
    """FiPy's SciPy LU (``fipy.solvers.scipy.LinearLUSolver``), the default before 2026-12-15, kept as the reference path.

    FiPy's default linear tolerance (1e-5 of the initial residual) would stop the Picard loop early
    with a zero change; the LU solve is asked for a residual of 1e-14 of the right-hand side.  Each solve
    factorises with FiPy's SuperLU settings (``diag_pivot_thresh`` = the largest diagonal, ``relax=1``,
    ``panel_size=10``), about twice as slow as SciPy's defaults on the 2-D bed matrices.
    """
    import_fipy()
    from fipy.solvers.scipy import LinearLUSolver

    return LinearLUSolver(tolerance=1e-14, criterion="RHS", iterations=10)


def default_solver():
    """The default linear solver: :class:`SparseSolver` ``"lu-reuse"`` (our solve of the matrix FiPy builds).

    It gives the same Picard iterates as :func:`fipy_lu_solver` to the linear tolerance (tested for the
    three laws on a 5e3-cell bed) and is 2-3x faster on the 2-D bed (``benchmarks/RESULTS.md``).
    """
    return SparseSolver("lu-reuse")


def iterative_solver(tolerance: float = 1e-12, iterations: int = 2000):
    """FiPy's preconditioned iterative solver: SciPy PCG with FiPy's ILU preconditioner (symmetric problem).

    Kept for comparison only: it did not finish a 2e4-cell Ergun bed solve in 10 min (2026-12-15);
    :class:`SparseSolver` ``"ilu"`` is the iterative solver that works.
    """
    import_fipy()
    from fipy.solvers.scipy import LinearPCGSolver

    try:
        from fipy.solvers.scipy.preconditioners import ILUPreconditioner

        pre = ILUPreconditioner()
    except ImportError:  # pragma: no cover - older FiPy
        pre = None
    return LinearPCGSolver(tolerance=tolerance, criterion="RHS", iterations=iterations, precon=pre)


#: Forcing term of the inexact Picard sweeps with a :class:`SparseSolver`: the linear system of a sweep is
#: solved to FORCING times the solution change of the previous sweep (relative).
FORCING = 1e-2

#: Methods of :class:`SparseSolver`.
SPARSE_METHODS = ("lu", "lu-reuse", "ilu")


class SparseSolver:
    r"""Our own solve, with ``scipy.sparse.linalg``, of the linear system FiPy assembles.

    :class:`GasFlowProblem` asks FiPy for the matrix and right-hand side of each sweep through FiPy's public
    term API (``eq.cacheMatrix()``, ``eq.cacheRHSvector()``, ``eq.justResidualVector(var, solver=...)`` with
    FiPy's ``DummySolver``, then ``eq.matrix`` / ``eq.RHSvector``) and hands them to :meth:`solve`.

    Methods
    -------
    ``"lu"``
        ``splu`` with SciPy's defaults (COLAMD column ordering, partial pivoting) for every system.
    ``"lu-reuse"``
        The factorisation of an earlier sweep's matrix preconditions the next systems (the Picard matrix
        changes little between sweeps): iterative refinement ``x <- x + LU^{-1} (b - L x)`` (preconditioned
        Richardson).  The iteration stops when the estimated error ``|dx|_inf q/(1-q)`` (q the observed
        contraction of successive corrections) is below ``tolerance |x|_inf``; if q > ``max_contraction``
        or the iteration count exceeds ``iterations``, the matrix is factorised anew and solved directly
        (counted in ``stats["refactorizations"]``: the normal way to follow a matrix that changed).
    ``"ilu"``
        ``spilu`` (``drop_tol``, ``fill_factor``) of each matrix as preconditioner of ``gmres`` with the
        initial guess x0, to a residual ``tolerance |b|`` (loosened solves: FORCING times the residual of
        x0, never looser than that, so each solve improves x0); when GMRES does not converge the system is
        solved by ``splu`` instead and counted in ``stats["fallbacks"]`` (reported by the Picard message,
        never silently).

    Every direct solve is followed by iterative refinement to a relative correction below ``tolerance``.
    ``stats`` counts ``solves``, ``factorizations``, ``refactorizations``, ``inner_iterations``,
    ``fallbacks`` and ``inaccurate`` (direct solves whose refinement did not reach ``tolerance``, an
    ill-conditioned matrix); :meth:`note` formats them for a result message.
    """

    def __init__(self, method: str = "lu-reuse", *, tolerance: float = 1e-13, iterations: int = 12,
                 max_contraction: float = 0.25, drop_tol: float = 1e-4, fill_factor: float = 10.0,
                 ordering: str = "colamd"):
        choice("method", method, SPARSE_METHODS, what="is unknown")
        choice("ordering", ordering, ("colamd", "symmetric"), what="is unknown")
        self.ordering = ordering
        require(is_real(tolerance) and 0 < tolerance < 1e-6, "tolerance", "0 < tolerance < 1e-6", tolerance)
        integer("iterations", iterations, 1, accepted="an integer >= 1")
        require(0 < max_contraction < 1, "max_contraction", "0 < max_contraction < 1", max_contraction)
        self.method, self.tolerance, self.iterations = method, float(tolerance), int(iterations)
        self.max_contraction, self.drop_tol, self.fill_factor = max_contraction, drop_tol, fill_factor
        self._lu = None
        self.stats = {}
        self.reset_stats()

    def reset_stats(self) -> None:
        self.stats = {"solves": 0, "factorizations": 0, "refactorizations": 0, "inner_iterations": 0, "fallbacks": 0,
                      "inaccurate": 0}

    def note(self) -> str:
        s = self.stats
        out = f"{self.method}: {s['solves']} solves, {s['factorizations']} LU factorisations"
        if self.method == "lu-reuse":
            out += f" ({s['refactorizations']} after a slow reuse), {s['inner_iterations']} reuse iterations"
        if self.method == "ilu":
            out += f", {s['inner_iterations']} GMRES iterations, {s['fallbacks']} fallbacks to LU"
        if s["inaccurate"]:
            out += f", {s['inaccurate']} LU solves not refined to {self.tolerance:g}"
        return out

    def _factor(self, L):
        from scipy.sparse.linalg import splu

        self.stats["factorizations"] += 1
        if self.ordering == "symmetric":  # minimum degree on A^T + A, diagonal pivots (refinement follows)
            self._lu = splu(L.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                            options=dict(SymmetricMode=True))
        else:
            self._lu = splu(L.tocsc())
        return self._lu

    def _refine(self, L, b, x, solve, max_steps, first_ok, target=None):
        """x <- x + solve(b - L x) until the estimated error |dx| q/(1-q) < tolerance |x|_inf.

        q = |dx_k|/|dx_(k-1)| is the observed contraction; the first correction is accepted alone when
        below ``first_ok`` tolerance |x| (1 after a direct solve, 1e-3 for a reused factorisation).
        Returns ``(x, converged, steps)``; not converged when q > max_contraction or after ``max_steps``.
        """
        target = self.tolerance if target is None else target
        d_prev = None
        for k in range(1, max_steps + 1):
            dx = solve(b - L @ x)
            x = x + dx
            d = float(np.max(np.abs(dx)))
            ref = target * float(np.max(np.abs(x)))
            if not np.isfinite(d):
                return x, False, k
            if d_prev is None:
                if d <= first_ok * ref:
                    return x, True, k
            else:
                q = d / d_prev if d_prev > 0 else 0.0
                if q < 1 and d * q / (1 - q) <= ref:
                    return x, True, k
                if q > self.max_contraction:
                    return x, False, k
            d_prev = d
        return x, False, max_steps

    def _direct(self, L, b):
        """splu of L, then iterative refinement (5 steps at most; an unrefined answer is counted)."""
        lu = self._factor(L)
        x, ok, _ = self._refine(L, b, lu.solve(b), lu.solve, 5, 1.0)
        if not ok:
            self.stats["inaccurate"] += 1
        return x

    def solve(self, L, b, x0=None, rtol: float | None = None) -> np.ndarray:
        """Solve ``L x = b`` (``L`` a SciPy sparse matrix, ``b`` an array; ``x0`` the current iterate).

        ``rtol`` (>= ``tolerance``) loosens the accuracy asked of the iterative methods for this solve
        (the Picard loop's forcing term); a direct solve is always refined to ``tolerance``.
        """
        self.stats["solves"] += 1
        self._target = self.tolerance if rtol is None else max(self.tolerance, float(rtol))
        b = np.asarray(b, float)
        x0 = np.zeros_like(b) if x0 is None else np.asarray(x0, float)
        # x0 already solves the system (FiPy's LU criterion: residual <= 1e-14 |b|): keep it exactly, so an
        # exact state (e.g. a uniform P0 field) is not perturbed by rounding
        if float(np.linalg.norm(b - L @ x0)) <= 1e-14 * float(np.linalg.norm(b)):
            return x0.copy()
        if self.method == "lu" or (self.method == "lu-reuse" and (self._lu is None or self._lu.shape != L.shape)):
            return self._direct(L, b)
        if self.method == "lu-reuse":
            x, ok, k = self._refine(L, b, x0.copy(), self._lu.solve, self.iterations, 1e-3, self._target)
            self.stats["inner_iterations"] += k
            if ok:
                return x
            self.stats["refactorizations"] += 1
            return self._direct(L, b)
        from scipy.sparse.linalg import LinearOperator, gmres, spilu

        A = L.tocsc()
        try:
            ilu = spilu(A, drop_tol=self.drop_tol, fill_factor=self.fill_factor)
        except RuntimeError:  # singular factor
            self.stats["fallbacks"] += 1
            return self._direct(L, b)
        M = LinearOperator(L.shape, ilu.solve, dtype=float)
        count = [0]

        def cb(_):
            count[0] += 1

        # residual target: tolerance |b|; a loosened solve (rtol > tolerance) only to FORCING |b - L x0| (an
        # inexact-Newton forcing on the current residual, so it always improves on x0)
        atol = self.tolerance * float(np.linalg.norm(b))
        if self._target > self.tolerance:
            atol = max(atol, FORCING * float(np.linalg.norm(b - A @ x0)))
        x, info = gmres(A, b, x0=x0, M=M, rtol=0.0, atol=atol, restart=50, maxiter=self.iterations,
                        callback=cb, callback_type="pr_norm")
        self.stats["inner_iterations"] += count[0]
        if info != 0 or not np.all(np.isfinite(x)):
            self.stats["fallbacks"] += 1
            return self._direct(L, b)
        return x


# ----------------------------------------------------------------------------- pure kernels


def forchheimer_conductance(G, rho_F, mu, K, c_F):
    """k = u/G [m^2 Pa^-1 s^-1] of the Forchheimer law G = (mu/K) u + c_F rho_F u|u| (G = -dP/dn [Pa/m]).

    From :func:`forchheimer_root` with S = G K/mu, b = c_F rho_F K/mu (k -> K/mu as G -> 0).
    """
    G = np.abs(np.asarray(G, dtype=float))
    a = K / mu
    b = c_F * np.asarray(rho_F, dtype=float) * a
    S = G * a
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(S > 0, a * forchheimer_root(S, b) / np.where(S > 0, S, 1.0), a)
    return k



# ----------------------------------------------------------------------------- Newton (2-D steady)


def forchheimer_conductance_derivatives(G, rho_F, mu, K, c_F):
    """k [m^2 Pa^-1 s^-1] and its derivatives dk/dG, dk/drho_F of :func:`forchheimer_conductance`.

    Implicit differentiation of G = (mu/K) u + c_F rho_F u^2 with u = k G:
    du/dG = 1/D, du/drho_F = -c_F u^2/D, D = mu/K + 2 c_F rho_F u; dk/dG = (du/dG - k)/G (0 at G = 0),
    dk/drho_F = (du/drho_F)/G.
    """
    G = np.abs(np.asarray(G, dtype=float))
    rho_F = np.broadcast_to(np.asarray(rho_F, dtype=float), G.shape)
    k = forchheimer_conductance(G, rho_F, mu, K, c_F)
    u = k * G
    D = mu / K + 2.0 * c_F * rho_F * u
    pos = G > 0
    Gs = np.where(pos, G, 1.0)
    dk_dG = np.where(pos, (1.0 / D - k) / Gs, 0.0)
    dk_drho = np.where(pos, -c_F * u * u / D / Gs, 0.0)
    return k, dk_dG, dk_drho


def face_cells(mesh):
    """The two cells of every face and the centres, from FiPy's public mesh geometry.

    Returns (A, B, interior, Bx, xc, xf): cell ids A (nf,) and B (nf,) (-1 on a boundary face),
    ``interior`` = B >= 0, Bx = B with A on boundary faces, cell centres xc (dim, nc) [m] and face
    centres xf (dim, nf) [m].
    """
    ids = np.ma.filled(mesh.faceCellIDs, -1)
    A, B = ids[0], ids[1]
    interior = B >= 0
    return A, B, interior, np.where(interior, B, A), np.asarray(mesh.cellCenters, float), \
        np.asarray(mesh.faceCenters, float)


class FaceOperators:
    r"""FiPy's face operators of a 2-D mesh as sparse matrices (affine in the cell values), for Newton.

    Built from the public mesh geometry (cell and face centres, face normals and areas, cell volumes,
    ``faceCellIDs``, ``cellFaceIDs``) with FiPy's definitions: the arithmetic face value
    ``P_A + alpha (P_B - P_A)`` (alpha = |x_f - x_A|/d_AB), the Gauss cell gradient from those face values,
    the face gradient ``n (P_B - P_A)/d + t (t.(g_A + g_B)/2)`` (d = |x_B - x_A|, or |x_f - x_A| on a
    boundary face whose "B" value is the face value) and FiPy's least-squares cell gradient (interior
    neighbours only).  :meth:`GasFlowProblem.newton` checks them against FiPy's own values of the
    current iterate before using them (a mismatch means Picard, with a note).
    Each operator is a pair ``(M, m)``: value = M @ P + m, m from the constrained face values.
    """

    def __init__(self, mesh, constrained, face_value):
        import scipy.sparse as sp

        nc, nf = mesh.numberOfCells, mesh.numberOfFaces
        A, B, inner, Bx, xc, xf = face_cells(mesh)
        n = np.asarray(mesh.faceNormals, float)
        area = np.asarray(mesh.scaledFaceAreas, float)
        vol = np.asarray(mesh.cellVolumes, float)
        dvec = np.where(inner[None], xc[:, Bx] - xc[:, A], xf - xc[:, A])
        dAP = np.sqrt(np.sum(dvec * dvec, axis=0))
        alpha = np.where(inner, np.sqrt(np.sum((xf - xc[:, A]) ** 2, axis=0)) / dAP, 0.0)
        f = np.arange(nf)
        c = np.asarray(constrained, bool) & ~inner
        fv = np.where(c, np.asarray(face_value, float), 0.0)
        # arithmetic face value
        rows = np.concatenate([f, f[inner]])
        cols = np.concatenate([A, B[inner]])
        vals = np.concatenate([np.where(inner, 1.0 - alpha, np.where(c, 0.0, 1.0)), alpha[inner]])
        self.Af = sp.csr_matrix((vals, (rows, cols)), shape=(nf, nc))
        self.af = fv
        # normal difference N = (P_B* - P_A)/d
        rows = np.concatenate([f, f[inner]])
        cols = np.concatenate([A, B[inner]])
        vals = np.concatenate([np.where(inner | c, -1.0, 0.0) / dAP, 1.0 / dAP[inner]])
        self.Nf = sp.csr_matrix((vals, (rows, cols)), shape=(nf, nc))
        self.nf = fv / dAP
        # oriented incidence (cell i, face f): +1 if i = A, -1 if i = B
        self.Div = sp.csr_matrix((np.concatenate([np.ones(nf), -np.ones(int(inner.sum()))]),
                                  (np.concatenate([A, B[inner]]), np.concatenate([f, f[inner]]))), shape=(nc, nf))
        # Gauss gradient, then the tangential face component T = t.(g_A + g_B)/2
        t = np.array([-n[1], n[0]])
        Avg = sp.csr_matrix((np.concatenate([0.5 * np.ones(nf), 0.5 * np.ones(nf)]),
                             (np.concatenate([f, f]), np.concatenate([A, Bx]))), shape=(nf, nc))
        Tm, tm = None, 0.0
        for k in range(2):
            Gk = sp.diags(1.0 / vol) @ self.Div @ sp.diags(area * n[k])
            Mk = sp.diags(t[k]) @ Avg @ Gk
            Tm = Mk @ self.Af if Tm is None else Tm + Mk @ self.Af
            tm = tm + Mk @ self.af
        self.Tf, self.tf = Tm.tocsr(), tm
        # least-squares cell gradient (FiPy's definition, weights d n)
        dn = dAP * n  # per face, outward from A
        # the matrix sums over all faces of the cell (boundary faces with the centre-to-face distance), the
        # right-hand side over the interior neighbours only (FiPy's masked neighbour values)
        m00 = np.bincount(A, dn[0] ** 2, nc) + np.bincount(B[inner], dn[0, inner] ** 2, nc)
        m11 = np.bincount(A, dn[1] ** 2, nc) + np.bincount(B[inner], dn[1, inner] ** 2, nc)
        m01 = np.bincount(A, dn[0] * dn[1], nc) + np.bincount(B[inner], dn[0, inner] * dn[1, inner], nc)
        det = m00 * m11 - m01 * m01
        self._lsq_inv = (m11 / det, -m01 / det, m00 / det)
        fi = f[inner]
        self._lsq_diff = sp.csr_matrix((np.concatenate([-np.ones(fi.size), np.ones(fi.size)]),
                                        (np.concatenate([fi, fi]), np.concatenate([A[inner], B[inner]]))), shape=(nf, nc))
        # vec_i = sum over interior faces of i of d n_out (P_other - P_i) = sum_f (d n_f)(P_B - P_A) for both cells
        inc = sp.csr_matrix((np.ones(2 * fi.size), (np.concatenate([A[inner], B[inner]]), np.concatenate([fi, fi]))),
                            shape=(nc, nf))
        i00, i01, i11 = self._lsq_inv
        V0 = inc @ sp.diags(dn[0]) @ self._lsq_diff
        V1 = inc @ sp.diags(dn[1]) @ self._lsq_diff
        self.lsq = ((sp.diags(i00) @ V0 + sp.diags(i01) @ V1).tocsr(), (sp.diags(i01) @ V0 + sp.diags(i11) @ V1).tocsr())
        self.A, self.B, self.Bx, self.inner = A, B, Bx, inner
        self.area, self.t, self.n = area, t, n

    def face_gradient(self, P):
        """(N, T): normal and tangential face-gradient components [Pa/m]."""
        return self.Nf @ P + self.nf, self.Tf @ P + self.tf


def inertial_density(law: str, P_f, med):
    """rho_F [kg/m^3] at faces for ``law`` (0, local rho = P/(R_g T0), or rho_g0)."""
    if law == "darcy":
        return 0.0
    if law == "ergun-local":
        return np.asarray(P_f) / med.RgT
    if law == "ergun-ambient":
        return med.rho_g0
    fail("law", law, " | ".join(LAWS), what="is unknown")


def picard_iterate(x, sweep, tol, max_sweeps, scale, depth=3, setter=None):
    """Fixed-point iteration x <- g(x) with Anderson mixing (type II, ``depth`` previous residuals).

    ``sweep(x)`` returns ``(g(x), aux)``.  The loop stops when max|g(x) - x|/scale < tol (a criterion on
    the solution change, not a sweep count), leaving g(x) as the solution.  Anderson mixing keeps the
    fixed point and cuts the number of sweeps about twofold; an accelerated iterate that is not
    positive falls back to the plain update.  Returns ``(sweeps, change, aux)``: sweeps negative when
    ``max_sweeps`` was reached, 0 with change = nan when a sweep gave a non-finite pressure.
    """
    X, F = [], []
    change, aux = float("inf"), None
    for k in range(1, max_sweeps + 1):
        gx, aux = sweep(x)
        if not np.all(np.isfinite(gx)):
            if setter is not None:
                setter(x)
            return 0, float("nan"), aux
        f = gx - x
        change = float(np.max(np.abs(f))) / scale
        if change < tol:
            return k, change, aux
        X.append(gx)
        F.append(f)
        if len(F) > depth + 1:
            X.pop(0)
            F.pop(0)
        x = gx
        if depth and len(F) > 1:
            dF = np.array([F[i + 1] - F[i] for i in range(len(F) - 1)]).T
            dX = np.array([X[i + 1] - X[i] for i in range(len(X) - 1)]).T
            coef, *_ = np.linalg.lstsq(dF / scale, f / scale, rcond=None)
            xa = gx - dX @ coef
            if np.all(xa > 0):
                x = xa
    if setter is not None:
        setter(x)
    return -max_sweeps, change, aux


def step_growth(growth) -> float:
    """The factor by which the implicit time marches grow their step, checked (1 <= growth <= 10) and as
    a Python float (a NumPy float32 would make the steps float32)."""
    require(is_real(growth) and 1.0 <= growth <= 10.0, "growth", "1 <= growth <= 10", growth)
    return float(growth)


class StepBudget:
    """Loop head of the implicit time marches: ``while budget.running(t):`` runs while t < t_end.

    Each call that returns True counts one step (retries included); beyond ``max_steps`` it returns
    False and sets ``status = -1`` and ``message = "{where}: more than {max_steps} steps at t = ... s"``
    (else ``status`` stays 0 with ``message``), which the march reports with the history so far.
    """

    def __init__(self, t_end: float, max_steps: int, where: str, message: str = "reached t_end"):
        self.t_end, self.max_steps, self.where = t_end, max_steps, where
        self.steps, self.status, self.message = 0, 0, message

    def running(self, t: float) -> bool:
        """True while ``t < t_end`` (relative 1e-12) and the step budget lasts."""
        if not t < self.t_end * (1 - 1e-12):
            return False
        self.steps += 1
        if self.steps > self.max_steps:
            self.status, self.message = -1, f"{self.where}: more than {self.max_steps} steps at t = {t:.6g} s"
            return False
        return True

    def fail(self, message: str) -> None:
        """Record a failure of the current step (``status = -1``); the march then breaks."""
        self.status, self.message = -1, message


@dataclass
class PicardReport(SolverResult):
    """Outcome of one Picard solve (steady, or one implicit step).

    Attributes
    ----------
    status : int
        0 converged, -1 failed (sweep limit or a non-finite pressure).
    message : str
        One line.
    sweeps : int
        Sweeps used.
    change : float
        Last relative solution change max|P_new - P_old|/scale [-].
    gamma : ndarray
        Face coefficient Gamma of the last linear solve [kg m^-1 Pa^-1 s^-1 ... per mesh metric].
    linear : dict or None
        Counters of a :class:`SparseSolver` over this solve (``solves``, ``factorizations``,
        ``refactorizations``, ``inner_iterations``, ``fallbacks``, ``inaccurate``); None for a FiPy solver.
    """

    status: int
    message: str
    sweeps: int
    change: float
    gamma: np.ndarray | None = None
    linear: dict | None = None


class GasFlowProblem:
    """The compressible Darcy/Forchheimer problem on one FiPy mesh, built once.

    Parameters
    ----------
    mesh : fipy mesh
        Any FiPy mesh.
    med : Medium
        Gas and packing constants (``mu``, ``K``, ``c_F``, ``P0``, ``rho_g0``, ``RgT``, ``alpha_g``).
    law : {'darcy', 'ergun-local', 'ergun-ambient'}
        Momentum law.
    dirichlet : dict name -> (face mask, value [Pa])
        Constrained boundary parts; other boundary faces carry no flux.  A value is a float (changeable
        with :meth:`set_value`) or an array over all faces.  A face mask is a boolean array over ``mesh.faces`` or a FiPy face selection.
    P_init : float or ndarray
        Initial pressure in the cells [Pa].
    transient : bool
        Build the storage term (alpha_g/(R_g T0)) dP/dt.
    solver : fipy solver, optional
        Linear solver instance (default :func:`default_solver`).
    grad_scale, coeff_scale : ndarray over faces, optional
        ``s`` and ``w`` of a mapped coordinate (module docstring).
    """

    def __init__(self, mesh, med, law: str, dirichlet: dict, P_init, *, transient: bool = False, solver=None,
                 grad_scale=None, coeff_scale=None):
        fipy = import_fipy()
        choice("law", law, LAWS, what="is unknown")
        self.mesh, self.med, self.law, self.transient = mesh, med, law, transient
        n = mesh.numberOfCells
        self.var = fipy.CellVariable(mesh=mesh, value=np.broadcast_to(np.asarray(P_init, float), (n,)).copy(),
                                     hasOld=transient)
        self.values, self.masks = {}, {}
        for name, (mask, value) in dirichlet.items():
            if np.ndim(value) == 0:
                v = fipy.Variable(value=float(value))
            else:  # a value per face (e.g. an exact far field)
                v = fipy.FaceVariable(mesh=mesh, value=np.asarray(value, float))
            self.var.constrain(v, mask)
            self.values[name] = v
            self.masks[name] = np.asarray(mask, dtype=bool)
        self.areas = np.asarray(mesh.scaledFaceAreas, float)  # r_f on cylindrical meshes
        self.normals = np.asarray(mesh.faceNormals, float)
        self.gamma = fipy.FaceVariable(mesh=mesh, value=1.0)
        self._setup_correction(fipy)
        diff = fipy.DiffusionTerm(coeff=self.gamma)
        if self.corrected:
            diff = diff + self.correction.divergence
        self.eq = (fipy.TransientTerm(coeff=med.alpha_g / med.RgT) == diff) if transient else (diff == 0.0)
        self.solver = solver if solver is not None else default_solver()
        if isinstance(self.solver, SparseSolver):  # our solve of FiPy's matrix: FiPy only assembles
            from fipy.solvers import DummySolver

            # FiPy assembles the implicit part (the same equation without the explicit correction term,
            # which would only add a zero matrix); the correction enters the right-hand side as FiPy's
            # divergence of the face field times the cell volumes, with the sign of its side
            plain = fipy.DiffusionTerm(coeff=self.gamma)
            self._eq_implicit = (fipy.TransientTerm(coeff=med.alpha_g / med.RgT) == plain) if transient else (plain == 0.0)
            self._eq_implicit.cacheMatrix()
            self._eq_implicit.cacheRHSvector()
            self._assembler = DummySolver()
            if self.corrected:
                self._source = self.correction.divergence
                self._source_factor = (1.0 if transient else -1.0) * np.asarray(mesh.cellVolumes, float)
        self.grad_scale = 1.0 if grad_scale is None else np.asarray(grad_scale, float)
        self.coeff_scale = 1.0 if coeff_scale is None else np.asarray(coeff_scale, float)
        self.last_gamma = None

    def _setup_correction(self, fipy):
        """Geometry of the non-orthogonal correction (2-D meshes whose centre-to-centre lines are skewed).

        FiPy's diffusion term takes the flux through a face as Gamma A (P_B - P_A)/|d| with d the vector
        between the cell centres (or from the centre to a boundary face), which is the normal flux only
        if d is normal to the face.  On triangles it is not, and the two-point flux is inconsistent (an
        O(1) error that does not vanish under refinement).  The deferred correction adds, explicitly
        from the current iterate, ``c_f = Gamma_f (grad P)_f . (n - d/|d|)`` with the face gradient
        interpolated from least-squares cell gradients, as the divergence of the face vector field
        ``c_f n`` -- so the flux is exact for linear P; Picard sweeps converge to the corrected scheme.
        """
        mesh = self.mesh
        self.corrected = False
        if mesh.dim < 2:
            return
        A, B, interior, Bx, xc, xf = face_cells(mesh)
        d = np.where(interior[None], xc[:, Bx] - xc[:, A], xf - xc[:, A])
        dA = np.sqrt(np.sum((xf - xc[:, A]) ** 2, axis=0))
        dB = np.sqrt(np.sum((xf - xc[:, Bx]) ** 2, axis=0))
        self._skew = self.normals - d / np.sqrt(np.sum(d * d, axis=0))
        if float(np.max(np.abs(self._skew))) < 1e-6:  # orthogonal up to the rounding of the mesh file
            return
        self.corrected = True
        self._A, self._B = A, Bx
        self._wA = np.where(interior, dB / (dA + dB), 1.0)
        constrained = np.zeros(A.size, dtype=bool)
        for m in self.masks.values():
            constrained |= m
        self._active = interior  # no-flux faces get no correction
        # constrained faces: the normal distance d.n replaces |d| (the boundary value is constant along
        # the face's neighbours, so the tangential part of grad P vanishes there to O(h))
        dn = np.abs(np.sum(d * self.normals, axis=0))
        dd = np.sqrt(np.sum(d * d, axis=0))
        self._bfac = np.where(constrained & ~interior, 1.0 / np.maximum(dn, 1e-3 * dd) - 1.0 / dd, 0.0)
        self.correction = fipy.FaceVariable(mesh=mesh, rank=1, value=0.0)

    def _correction_coefficient(self, gamma) -> np.ndarray:
        """c_f = Gamma_f (grad P)_f . (n - d/|d|) per face (0 without correction)."""
        if not self.corrected:
            return 0.0
        g = np.asarray(self.var.leastSquaresGrad.value, float)
        gf = self._wA * g[:, self._A] + (1.0 - self._wA) * g[:, self._B]
        P = np.asarray(self.var.value, float)
        Pf = np.asarray(self.var.arithmeticFaceValue.value, float)
        c_int = np.where(self._active, gamma * np.sum(gf * self._skew, axis=0), 0.0)
        return c_int + gamma * (Pf - P[self._A]) * self._bfac

    # -- state ----------------------------------------------------------------------------------
    def set_value(self, name: str, value: float) -> None:
        """Change the Dirichlet value of boundary part ``name`` [Pa]."""
        self.values[name].setValue(float(value))

    def scale(self) -> float:
        """Pressure scale of the convergence criterion: the largest boundary value [Pa]."""
        return max(float(np.max(np.asarray(v.value)[self.masks[k]] if np.ndim(v.value) else v.value))
                   for k, v in self.values.items())

    def face_state(self, P=None):
        """Face pressure [Pa], face gradient (vector, [Pa/m]), density [kg/m^3] and Gamma from FiPy's face operators."""
        if P is not None:
            self.var.setValue(P)
        med = self.med
        P_f = np.asarray(self.var.arithmeticFaceValue.value, float)
        grad = np.asarray(self.var.faceGrad.value, float)
        G = self.grad_scale * np.sqrt(np.sum(grad * grad, axis=0))
        rho_f = P_f / med.RgT
        k = forchheimer_conductance(G, inertial_density(self.law, P_f, med), med.mu, med.K, med.c_F)
        return P_f, grad, rho_f, self.coeff_scale * rho_f * k

    def normal_gradient(self) -> np.ndarray:
        """(grad P . n)_f [Pa/m]: the two-point normal difference the diffusion term uses."""
        grad = np.asarray(self.var.faceGrad.value, float)
        return np.sum(grad * self.normals, axis=0)

    def face_flux(self, gamma=None) -> np.ndarray:
        """Conservative face mass flux F_f = -Gamma_f (grad P . n)_f A_f along the face normal (module docstring)."""
        g = self.last_gamma if gamma is None else gamma
        if g is None:
            g = self.face_state()[3]
        return -(g * self.normal_gradient() + self._correction_coefficient(g)) * self.areas

    def boundary_flux(self, name: str, gamma=None) -> float:
        """Total outward mass flux through boundary part ``name`` (sum of F_f over its faces)."""
        F = self.face_flux(gamma)
        return float(np.sum(F[self.masks[name]]))

    # -- solves ---------------------------------------------------------------------------------
    def picard(self, tol: float, max_sweeps: int, dt: float | None = None, depth: int = 3, x0=None) -> PicardReport:
        """Picard sweeps (coefficient from the iterate, then one linear solve) to a solution change < tol."""
        own = isinstance(self.solver, SparseSolver)
        stats0 = dict(self.solver.stats) if own else None
        scale = self.scale()
        last = [float("inf")]  # the solution change of the previous sweep (relative to scale)

        def sweep(x):
            self.var.setValue(x)
            g = self.face_state()[3]
            self.gamma.setValue(g)
            if self.corrected:
                self.correction.setValue(self._correction_coefficient(g) * self.normals)
            if own:  # FiPy assembles L x = b (public term API), SciPy solves it
                eq = self._eq_implicit
                eq.justResidualVector(var=self.var, solver=self._assembler, dt=dt)
                L = eq.matrix.asformat("csr")
                b = np.asarray(eq.RHSvector, float)
                if self.corrected:
                    b = b + self._source_factor * np.asarray(self._source.value, float)
                # inexact sweeps: each linear system only to FORCING x the last change (never looser
                # than 1e-3 nor tighter than the solver's tolerance); the fixed point is unchanged
                rtol = min(1e-3, FORCING * last[0] * scale / max(float(np.max(np.abs(x))), 1e-300))
                self.var.setValue(self.solver.solve(L, b, x0=x, rtol=rtol))
            elif dt is None:
                self.eq.solve(var=self.var, solver=self.solver)
            else:
                self.eq.solve(var=self.var, dt=dt, solver=self.solver)
            new = np.asarray(self.var.value, float).copy()
            last[0] = float(np.max(np.abs(new - x))) / scale
            return new, g

        start = np.asarray(self.var.value if x0 is None else x0, float).copy()
        sweeps, change, g = picard_iterate(start, sweep, tol, max_sweeps, scale, depth,
                                           setter=self.var.setValue)
        self.last_gamma = g
        lin, note = None, ""
        if own:
            lin = {k: v - stats0[k] for k, v in self.solver.stats.items()}
            if lin["fallbacks"]:
                note = f"; {lin['fallbacks']} of {lin['solves']} {self.solver.method} solves fell back to LU"
            if lin["inaccurate"]:
                note += f"; {lin['inaccurate']} LU solves not refined to {self.solver.tolerance:g}"
        if sweeps == 0:
            return PicardReport(-1, f"{self.law}: non-finite pressure in a Picard sweep{note}", 0, change, g, lin)
        if sweeps < 0:
            return PicardReport(-1, f"{self.law}: Picard sweeps did not reach tol = {tol:g} in {max_sweeps} sweeps "
                                    f"(change {change:.3g}){note}", -sweeps, change, g, lin)
        if np.any(np.asarray(self.var.value) <= 0):
            return PicardReport(-1, f"{self.law}: non-positive pressure after {sweeps} sweeps{note}", sweeps, change, g,
                                lin)
        return PicardReport(0, f"{self.law}: converged in {sweeps} sweeps (change {change:.3g}){note}", sweeps, change,
                            g, lin)

    def _newton_setup(self):
        """Sparse face operators of this mesh and the correction operator S (c_f = Gamma_f (S P + s)_f)."""
        import scipy.sparse as sp

        constrained = np.zeros(self.mesh.numberOfFaces, dtype=bool)
        value = np.zeros(self.mesh.numberOfFaces)
        for k, m in self.masks.items():
            v = np.asarray(self.values[k].value, float)
            constrained |= m
            value = np.where(m, v, value)
        ops = FaceOperators(self.mesh, constrained, value)
        nf, nc = self.mesh.numberOfFaces, self.mesh.numberOfCells
        if self.corrected:
            f = np.arange(nf)
            W = sp.csr_matrix((np.concatenate([self._wA, 1.0 - self._wA]), (np.concatenate([f, f]),
                               np.concatenate([self._A, self._B]))), shape=(nf, nc))
            act = self._active.astype(float)
            EA = sp.csr_matrix((np.ones(nf), (f, self._A)), shape=(nf, nc))
            S = (sp.diags(act * self._skew[0]) @ W @ ops.lsq[0] + sp.diags(act * self._skew[1]) @ W @ ops.lsq[1]
                 + sp.diags(self._bfac) @ (ops.Af - EA))
            s = self._bfac * ops.af
        else:
            S, s = sp.csr_matrix((nf, nc)), np.zeros(nf)
        ops.S, ops.s = S.tocsr(), s
        return ops

    def _newton_check(self, ops) -> float:
        """Largest relative mismatch of the operators against FiPy's values at the current iterate."""
        P = np.asarray(self.var.value, float)
        grad = np.asarray(self.var.faceGrad.value, float)
        N, T = ops.face_gradient(P)
        gm = np.sqrt(np.sum(grad * grad, axis=0))
        ref = max(float(np.max(gm)), 1e-300)
        err = float(np.max(np.abs(N - np.sum(grad * ops.n, axis=0)))) / ref
        err = max(err, float(np.max(np.abs(T - np.sum(grad * ops.t, axis=0)))) / ref)
        Pf = np.asarray(self.var.arithmeticFaceValue.value, float)
        err = max(err, float(np.max(np.abs(ops.Af @ P + ops.af - Pf))) / float(np.max(np.abs(Pf))))
        if self.corrected:
            g = self.face_state()[3]
            c = self._correction_coefficient(g)
            cm = g * (ops.S @ P + ops.s)
            err = max(err, float(np.max(np.abs(c - cm))) / max(float(np.max(np.abs(g * gm))), 1e-300))
        return err

    def _newton_residual(self, ops, P):
        """Cell balance r_i = sum of the outward face fluxes F_f of cell i [kg m^-1 s^-1], and the face
        quantities its Jacobian needs."""
        med = self.med
        Pf = ops.Af @ P + ops.af
        N, T = ops.face_gradient(P)
        G = np.sqrt(N * N + T * T)
        rho_F = inertial_density(self.law, Pf, med)
        k, k_G, k_rho = forchheimer_conductance_derivatives(G, rho_F, med.mu, med.K, med.c_F)
        rho_f = Pf / med.RgT
        gam = rho_f * k
        Z = N + ops.S @ P + ops.s
        F = -gam * Z * ops.area
        r = ops.Div @ F
        return r, (Pf, N, T, G, k, k_G, k_rho, rho_f, gam, Z)

    def _newton_jacobian(self, ops, q):
        """dr/dP (sparse, cells x cells) at the state ``q`` of :meth:`_newton_residual`."""
        import scipy.sparse as sp

        Pf, N, T, G, k, k_G, k_rho, rho_f, gam, Z = q
        med = self.med
        drho_F = 1.0 / med.RgT if self.law == "ergun-local" else 0.0
        g_Pf = k / med.RgT + rho_f * k_rho * drho_F
        Gs = np.where(G > 0, G, 1.0)
        g_G = rho_f * k_G
        # compact (two-point) part: normal difference, face value; wide part: tangential gradient, correction
        compact = -(sp.diags(ops.area * gam) @ ops.Nf
                    + sp.diags(ops.area * Z) @ (sp.diags(g_Pf) @ ops.Af + sp.diags(g_G * N / Gs) @ ops.Nf))
        wide = -(sp.diags(ops.area * gam) @ ops.S + sp.diags(ops.area * Z * g_G * T / Gs) @ ops.Tf)
        return (ops.Div @ compact + ops.Div @ wide).tocsr()

    def newton(self, tol: float, max_steps: int, x0=None) -> PicardReport:
        """Steady Newton iteration on the discrete balance of the face fluxes (2-D meshes, no mapped coordinate).

        The residual is the divergence of the conservative face fluxes (:meth:`face_flux`: FiPy's
        two-point normal difference, its tangential face gradient in |grad P|, the deferred correction
        made implicit); its Jacobian is exact (:class:`FaceOperators`, checked against FiPy's face values
        first).  A Newton step that does not reduce max|r| is replaced by a Picard sweep (counted in the
        message); convergence is judged on the solution change, as in :meth:`picard`.  Falls back to
        :meth:`picard` (with a note) when the operators do not match FiPy's values.
        """
        if self.mesh.dim != 2 or np.ndim(self.grad_scale) or np.ndim(self.coeff_scale) or self.transient:
            rep = self.picard(tol, max_steps)
            rep.message += "; newton needs a steady 2-D problem: Picard used"
            return rep
        if x0 is not None:
            self.var.setValue(np.asarray(x0, float))
        ops = self._newton_setup()
        mismatch = self._newton_check(ops)
        if not mismatch < 1e-9:
            rep = self.picard(tol, max_steps)
            rep.message += f"; newton operators differ from FiPy's by {mismatch:.2g}: Picard used"
            return rep
        lin = SparseSolver("lu-reuse", ordering="symmetric", max_contraction=0.5, iterations=20)
        scale = self.scale()
        P = np.asarray(self.var.value, float).copy()
        r, q = self._newton_residual(ops, P)
        rn = float(np.max(np.abs(r)))
        picard_steps, change, steps = 0, float("inf"), 0
        for steps in range(1, max_steps + 1):
            J = self._newton_jacobian(ops, q)
            dP = lin.solve(J, -r, x0=np.zeros_like(P), rtol=min(1e-3, FORCING * change))
            Pn = P + dP
            ok = np.all(np.isfinite(Pn)) and np.all(Pn > 0)
            if ok:
                rN, qN = self._newton_residual(ops, Pn)
                rnN = float(np.max(np.abs(rN)))
                ok = rnN < rn or float(np.max(np.abs(dP))) / scale < tol
            if not ok:  # a Picard sweep instead
                picard_steps += 1
                rep = self.picard(0.5, 1, depth=0, x0=P)
                Pn = np.asarray(self.var.value, float).copy()
                if not np.all(np.isfinite(Pn)):
                    break
                rN, qN = self._newton_residual(ops, Pn)
                rnN = float(np.max(np.abs(rN)))
            change = float(np.max(np.abs(Pn - P))) / scale
            P, r, q, rn = Pn, rN, qN, rnN
            if change < tol:
                break
        self.var.setValue(P)
        g = self.face_state()[3]
        self.gamma.setValue(g)
        self.last_gamma = g
        stats = dict(lin.stats)
        note = f"; {picard_steps} Picard sweeps instead of a Newton step" if picard_steps else ""
        if stats["fallbacks"]:
            note += f"; {stats['fallbacks']} linear solves fell back to LU"
        if not np.all(np.isfinite(P)):
            return PicardReport(-1, f"{self.law}: non-finite pressure in a Newton step{note}", steps, change, g, stats)
        if not change < tol:
            return PicardReport(-1, f"{self.law}: Newton did not reach tol = {tol:g} in {max_steps} steps "
                                    f"(change {change:.3g}){note}", steps, change, g, stats)
        if np.any(P <= 0):
            return PicardReport(-1, f"{self.law}: non-positive pressure after {steps} Newton steps{note}", steps,
                                change, g, stats)
        return PicardReport(0, f"{self.law}: Newton converged in {steps} steps (change {change:.3g}){note}", steps,
                            change, g, stats)

    def update_old(self) -> None:
        """Accept the current state as the old one of the next implicit step."""
        self.var.updateOld()
