r"""gmsh meshes of the 2-D porous problems, built on demand and cached (the Python twin of ``meshes/*.geo``).

Two geometries (all lengths in m; the plane is (x, y), y up, the free surface at y = 0):

``bed``
    the rectangle -W/2 <= x <= W/2, -H <= y <= 0 (walls left, right and bottom, free surface on top)
    with a hole, the cavity: a circle of radius ``a`` centred at (0, -depth), or a closed outline given
    as points.  Physical groups: ``cavity``, ``surface``, ``walls`` (curves), ``bed`` (surface).
``ring``
    the annulus R <= r <= R_m centred at the origin; physical groups ``cavity``, ``outer``, ``ring``.

Mesh size is graded towards the cavity: ``h(d) = h0 (1 + g d / L)`` with ``d`` the distance to the cavity
boundary, ``h0 = perimeter / resolution`` and ``L`` the cavity's equivalent radius (``g = grading``,
default 0.5), capped at ``h_max = 40 h0``; refining ``resolution`` scales every size by the same
factor, so a family of meshes refines uniformly (a convergence study sees one mesh family).  Triangles
(Frontal-Delaunay).

Cache.  A mesh is written once as ``<cache>/meshes/<kind>-<sha1 of geometry, resolution, builder
version>.msh`` (gmsh 2.2 format, which FiPy's ``Gmsh2D`` reads) and re-read afterwards; the cache folder
is ``$CAVITYPDE_CACHE``, else ``$XDG_CACHE_HOME/cavitypde``, else ``~/.cache/cavitypde``.  Meshes are
never committed.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from cavitypde.checks import integer, is_real, positive, require
from cavitypde.errors import CavityInputError

#: Bumped when the builder changes, so that old cached meshes are not reused.
BUILDER_VERSION = 3
#: Largest cavity resolution accepted (segments on the cavity boundary); ~1e6 cells at the default grading.
MAX_RESOLUTION = 4096
MAX_OUTLINE_POINTS = 20000


def cache_dir() -> Path:
    """The user cache folder of cavitypde (see module docstring)."""
    env = os.environ.get("CAVITYPDE_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "cavitypde"
    return Path.home() / ".cache" / "cavitypde"


def _finite_pos(name, v):
    positive(name, v, "> 0 (finite) [m]")


def _check_resolution(resolution, grading):
    integer("resolution", resolution, 8, MAX_RESOLUTION, accepted=f"an integer 8..{MAX_RESOLUTION}")
    require(is_real(grading) and 0.0 <= grading <= 4.0, "grading",
            "0 <= grading <= 4", grading)


def _segments_intersect(P: np.ndarray) -> bool:
    """True if the closed polygon P (n, 2) has two non-adjacent edges that cross (O(n^2), vectorised)."""
    A = P
    B = np.roll(P, -1, axis=0)
    n = len(P)

    def cross(o, a, b):
        return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])

    for i in range(n):
        j = np.arange(i + 2, n)
        if i == 0:
            j = j[j != n - 1]
        if j.size == 0:
            continue
        d1 = cross(A[i], B[i], A[j])
        d2 = cross(A[i], B[i], B[j])
        d3 = cross(A[j], B[j], A[i][None])
        d4 = cross(A[j], B[j], B[i][None])
        if np.any((d1 * d2 < 0) & (d3 * d4 < 0)):
            return True
    return False


@dataclass(frozen=True)
class BedGeometry:
    """A bed W x H with a cavity (circle of radius ``radius`` or a closed ``outline``), centre at depth ``depth``.

    Attributes
    ----------
    width, height : float
        Bed width W and height H [m] (free surface y = 0, bottom y = -H, walls x = +-W/2).
    depth : float
        Depth of the cavity centre below the free surface [m] (centre at (0, -depth)).
    radius : float or None
        Circle radius [m].
    outline : tuple of (x, y) or None
        Closed outline relative to the centre [m], counter-clockwise or not, first point not repeated.
    """

    width: float
    height: float
    depth: float
    radius: float | None = None
    outline: tuple | None = field(default=None, repr=False)

    def __post_init__(self):
        for name in ("width", "height", "depth"):
            _finite_pos(name, getattr(self, name))
        if (self.radius is None) == (self.outline is None):
            raise CavityInputError("cavity: accepted exactly one of a circle radius or an outline")
        if self.radius is not None:
            _finite_pos("radius", self.radius)
        pts = self.points()
        x, y = pts[:, 0], pts[:, 1] - self.depth
        if np.max(y) >= 0.0:
            raise CavityInputError(f"cavity crosses the free surface: its top is at y = {np.max(y):.4g} m, accepted < 0 "
                                   f"(depth {self.depth:g} m)")
        if np.min(y) <= -self.height:
            raise CavityInputError(f"cavity crosses the bottom wall: its lowest point is at y = {np.min(y):.4g} m, "
                                   f"accepted > -height = {-self.height:g} m")
        if np.max(np.abs(x)) >= 0.5 * self.width:
            raise CavityInputError(f"cavity crosses a side wall: |x| reaches {np.max(np.abs(x)):.4g} m, accepted < "
                                   f"width/2 = {0.5 * self.width:g} m")

    def points(self) -> np.ndarray:
        """Outline points relative to the centre [m], shape (n, 2) (a 256-gon for a circle)."""
        if self.radius is not None:
            th = np.linspace(0.0, 2 * np.pi, 256, endpoint=False)
            return self.radius * np.stack([np.cos(th), np.sin(th)], axis=1)
        return np.asarray(self.outline, float)

    def equivalent_radius(self) -> float:
        """sqrt(area/pi) of the cavity [m]."""
        if self.radius is not None:
            return float(self.radius)
        p = self.points()
        area = 0.5 * abs(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
        return math.sqrt(area / math.pi)

    def perimeter(self) -> float:
        if self.radius is not None:
            return 2 * math.pi * self.radius
        p = self.points()
        return float(np.sum(np.hypot(*(np.roll(p, -1, axis=0) - p).T)))


def outline_geometry(points, depth, width, height) -> BedGeometry:
    """A :class:`BedGeometry` from outline points (n, 2) relative to the centre, validated (one-line errors)."""
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2 or not 8 <= P.shape[0] <= MAX_OUTLINE_POINTS:
        raise CavityInputError(f"outline: accepted 8..{MAX_OUTLINE_POINTS} points (x, y) [m], got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise CavityInputError("outline: accepted finite coordinates [m]")
    if np.allclose(P[0], P[-1]):
        P = P[:-1]
    seg = np.hypot(*(np.roll(P, -1, axis=0) - P).T)
    if np.min(seg) <= 1e-9 * np.max(seg):
        raise CavityInputError("outline: two consecutive points coincide; accepted distinct points")
    area = 0.5 * np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1])
    if not abs(area) > 0:
        raise CavityInputError("outline: encloses no area; accepted a closed outline")
    if _segments_intersect(P):
        raise CavityInputError("outline: the outline intersects itself; accepted a simple closed curve")
    if area < 0:
        P = P[::-1]
    return BedGeometry(width=float(width), height=float(height), depth=float(depth),
                       outline=tuple(map(tuple, P.tolist())))


def polar_outline(theta, R) -> np.ndarray:
    """Outline points (x, y) [m] relative to the centre from R(theta) of the per-direction model.

    theta = 0 is the bottom of the cavity and theta = pi the direction of the free surface (the model's
    convention): (x, y) = R (sin theta, -cos theta).
    """
    theta = np.asarray(theta, float)
    R = np.asarray(R, float)
    if theta.shape != R.shape or theta.ndim != 1:
        raise CavityInputError("outline: theta and R must be 1-D arrays of the same length")
    if not (np.all(np.isfinite(R)) and np.all(R > 0)):
        raise CavityInputError(f"outline: R(theta) = {np.min(R):g} m somewhere; accepted R > 0 [m]")
    order = np.argsort(np.mod(theta, 2 * np.pi))
    th, RR = np.mod(theta, 2 * np.pi)[order], R[order]
    return np.stack([RR * np.sin(th), -RR * np.cos(th)], axis=1)


@dataclass(frozen=True)
class RingGeometry:
    """The annulus R <= r <= R_m [m] centred at the origin."""

    R: float
    R_m: float

    def __post_init__(self):
        _finite_pos("R", self.R)
        _finite_pos("R_m", self.R_m)
        require(self.R_m > self.R, "R_m", f"R_m > R = {self.R!r} [m]", self.R_m)


def _key(kind: str, geom, resolution: int, grading: float) -> str:
    blob = json.dumps({"kind": kind, "geom": asdict(geom), "resolution": int(resolution), "grading": float(grading),
                       "version": BUILDER_VERSION}, sort_keys=True, default=float)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def _gmsh_session():
    import gmsh

    if not gmsh.isInitialized():
        try:
            gmsh.initialize(readConfigFiles=False, interruptible=False)
        except TypeError:  # pragma: no cover - gmsh < 4.11
            gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.Verbosity", 1)
    return gmsh


def _size_field(gmsh, curves, h0, L, grading):
    f = gmsh.model.mesh.field
    d = f.add("Distance")
    f.setNumbers(d, "CurvesList", curves)
    f.setNumber(d, "Sampling", 400)
    m = f.add("MathEval")
    hmax = 40.0 * h0
    f.setString(m, "F", f"Min({h0!r}*(1+{float(grading)!r}*F{d}/{L!r}), {hmax!r})")  # float: a NumPy repr is no gmsh
    f.setAsBackgroundMesh(m)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)


def _write(gmsh, path: Path):
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
    gmsh.model.mesh.generate(2)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".msh", dir=path.parent)
    except OSError as exc:
        raise CavityInputError(f"mesh cache {path.parent} is not writable ({exc.strerror}); set CAVITYPDE_CACHE "
                               "to a writable folder") from None
    os.close(fd)
    try:
        gmsh.write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _cavity_curves(gmsh, geom: BedGeometry, cy: float, h0: float):
    geo = gmsh.model.geo
    if geom.radius is not None:
        a = geom.radius
        c = geo.addPoint(0.0, cy, 0.0)
        pts = [geo.addPoint(a * math.cos(t), cy + a * math.sin(t), 0.0) for t in (0, 0.5 * math.pi, math.pi, 1.5 * math.pi)]
        return [geo.addCircleArc(pts[i], c, pts[(i + 1) % 4]) for i in range(4)]
    P = geom.points()
    tags = [geo.addPoint(float(x), float(y) + cy, 0.0) for x, y in P]
    return [geo.addSpline(tags + [tags[0]])]


def bed_mesh_file(geom: BedGeometry, resolution: int = 64, grading: float = 0.5, *, cache: Path | None = None) -> Path:
    """The cached ``.msh`` of a bed (built with the gmsh API on the first call)."""
    _check_resolution(resolution, grading)
    path = (cache or cache_dir()) / "meshes" / f"bed-{_key('bed', geom, resolution, grading)}.msh"
    if path.exists():
        return path
    gmsh = _gmsh_session()
    gmsh.model.add("bed")
    try:
        geo = gmsh.model.geo
        W, H = geom.width, geom.height
        h0 = geom.perimeter() / resolution
        corners = [geo.addPoint(x, y, 0.0) for x, y in ((-W / 2, -H), (W / 2, -H), (W / 2, 0.0), (-W / 2, 0.0))]
        bottom, right, top, left = (geo.addLine(corners[i], corners[(i + 1) % 4]) for i in range(4))
        outer = geo.addCurveLoop([bottom, right, top, left])
        cav = _cavity_curves(gmsh, geom, -geom.depth, h0)
        hole = geo.addCurveLoop(cav)
        surf = geo.addPlaneSurface([outer, hole])
        geo.synchronize()
        gmsh.model.addPhysicalGroup(1, cav, name="cavity")
        gmsh.model.addPhysicalGroup(1, [top], name="surface")
        gmsh.model.addPhysicalGroup(1, [bottom, right, left], name="walls")
        gmsh.model.addPhysicalGroup(2, [surf], name="bed")
        _size_field(gmsh, cav, h0, geom.equivalent_radius(), grading)
        _write(gmsh, path)
    finally:
        gmsh.model.remove()
    return path


def ring_mesh_file(geom: RingGeometry, resolution: int = 64, grading: float = 0.5, *, cache: Path | None = None) -> Path:
    """The cached ``.msh`` of an annulus: a structured polar grid of quadrilaterals (gmsh transfinite).

    ``resolution`` cells around the circumference and n_r = ceil(ln(R_m/R) resolution/(2 pi)) cells
    across, uniform in ln r (cells about square).  The grid is orthogonal: the line between two
    neighbouring cell centres is normal to their face, so the two-point flux is consistent and the
    scheme is second order, as on the radial mesh.  (``grading`` is accepted for a uniform interface
    and enters only the cache key.)
    """
    _check_resolution(resolution, grading)
    if resolution % 4:
        raise CavityInputError(f"resolution = {resolution} for a ring: accepted a multiple of 4")
    path = (cache or cache_dir()) / "meshes" / f"ring-{_key('ring', geom, resolution, grading)}.msh"
    if path.exists():
        return path
    n_r = max(2, math.ceil(math.log(geom.R_m / geom.R) * resolution / (2 * math.pi)))
    gmsh = _gmsh_session()
    gmsh.model.add("ring")
    try:
        geo = gmsh.model.geo
        c = geo.addPoint(0.0, 0.0, 0.0)
        ang = (0, 0.5 * math.pi, math.pi, 1.5 * math.pi)
        pi_ = [geo.addPoint(geom.R * math.cos(t), geom.R * math.sin(t), 0.0) for t in ang]
        po = [geo.addPoint(geom.R_m * math.cos(t), geom.R_m * math.sin(t), 0.0) for t in ang]
        inner = [geo.addCircleArc(pi_[i], c, pi_[(i + 1) % 4]) for i in range(4)]
        outer = [geo.addCircleArc(po[i], c, po[(i + 1) % 4]) for i in range(4)]
        rad = [geo.addLine(pi_[i], po[i]) for i in range(4)]
        q = (geom.R_m / geom.R) ** (1.0 / n_r)
        surfs = []
        for i in range(4):
            loop = geo.addCurveLoop([inner[i], rad[(i + 1) % 4], -outer[i], -rad[i]])
            surfs.append(geo.addPlaneSurface([loop]))
        geo.synchronize()
        for cv in inner + outer:
            gmsh.model.mesh.setTransfiniteCurve(cv, resolution // 4 + 1)
        for cv in rad:
            gmsh.model.mesh.setTransfiniteCurve(cv, n_r + 1, "Progression", q)
        for sf in surfs:
            gmsh.model.mesh.setTransfiniteSurface(sf)
            gmsh.model.mesh.setRecombine(2, sf)
        gmsh.model.addPhysicalGroup(1, inner, name="cavity")
        gmsh.model.addPhysicalGroup(1, outer, name="outer")
        gmsh.model.addPhysicalGroup(2, surfs, name="ring")
        _write(gmsh, path)
    finally:
        gmsh.model.remove()
    return path


@dataclass
class MeshData:
    """A triangle mesh read from a cached ``.msh`` file, as FiPy needs it.

    Attributes
    ----------
    mesh : fipy.meshes.mesh2D.Mesh2D
        The FiPy mesh (cells = triangles).
    groups : dict name -> ndarray of bool over the FiPy faces
        Boundary parts (``cavity``, ``surface``, ``walls`` or ``outer``).
    points : ndarray (nV, 2)
        Vertex coordinates [m].
    triangles : ndarray (nC, 3 or 4)
        Vertex ids of each cell (FiPy cell i; -1 pads the triangles of a mixed triangle/quad mesh).
    edges : ndarray (nF, 2)
        Vertex ids of each FiPy face.
    path : Path
        The ``.msh`` file.
    """

    mesh: object
    groups: dict
    points: np.ndarray
    triangles: np.ndarray
    edges: np.ndarray
    path: Path

    @property
    def n_cells(self) -> int:
        return int(self.triangles.shape[0])

    def cell_blocks(self):
        """meshio cell blocks [("triangle", ids), ("quad", ids)] and the FiPy cell order of each block."""
        nv = np.sum(self.triangles >= 0, axis=1)
        blocks, order = [], []
        for n, name in ((3, "triangle"), (4, "quad")):
            sel = np.flatnonzero(nv == n)
            if sel.size:
                blocks.append((name, self.triangles[sel, :n]))
                order.append(sel)
        return blocks, order


def read_mesh(path: Path) -> MeshData:
    """Read a ``.msh`` written by this module (meshio) and build the FiPy ``Mesh2D`` from its arrays.

    FiPy's ``Gmsh2D`` reader needs a ``gmsh`` executable on the PATH; building the mesh from the arrays
    does not, and the physical groups are mapped to face masks here.
    """
    import meshio

    from cavitypde.porous.problem import import_fipy

    import_fipy()
    from fipy.meshes.mesh2D import Mesh2D

    m = meshio.read(str(path))
    pts = np.asarray(m.points[:, :2], float)
    phys = m.cell_data_dict["gmsh:physical"]
    names = {int(v[0]): k for k, v in m.field_data.items() if int(v[1]) == 1}
    polys = [np.asarray(c.data, np.int64) for c in m.cells if c.type in ("triangle", "quad")]
    if not polys:
        raise CavityInputError(f"mesh {path}: no triangles or quadrilaterals; rebuild it (delete the cached file)")
    nmax = max(p.shape[1] for p in polys)
    cells = np.full((sum(p.shape[0] for p in polys), nmax), -1, np.int64)
    nv = np.empty(cells.shape[0], np.int64)
    i0 = 0
    for p in polys:
        cells[i0:i0 + p.shape[0], :p.shape[1]] = p
        nv[i0:i0 + p.shape[0]] = p.shape[1]
        i0 += p.shape[0]
    # orient every cell counter-clockwise (shoelace sign)
    area2 = np.zeros(cells.shape[0])
    for k in range(nmax):
        a_ = cells[:, k]
        b_ = np.where(k + 1 < nv, cells[:, (k + 1) % nmax], cells[:, 0])
        use = k < nv
        area2 += np.where(use, pts[a_, 0] * pts[b_, 1] - pts[b_, 0] * pts[a_, 1], 0.0)
    for n in np.unique(nv):
        sel = (area2 < 0) & (nv == n)
        cells[sel, :n] = cells[sel, :n][:, ::-1]
    # unique edges
    ek, owner, slot = [], [], []
    for k in range(nmax):
        use = k < nv
        a_ = cells[use, k]
        b_ = np.where(k + 1 < nv[use], cells[use, (k + 1) % nmax], cells[use, 0])
        ek.append(np.stack([a_, b_], axis=1))
        owner.append(np.flatnonzero(use))
        slot.append(np.full(use.sum(), k))
    all_e = np.concatenate(ek)
    edges, inv = np.unique(np.sort(all_e, axis=1), axis=0, return_inverse=True)
    inv = inv.ravel()
    cf = np.full((nmax, cells.shape[0]), -1, np.int64)
    cf[np.concatenate(slot), np.concatenate(owner)] = inv
    cell_faces = np.ma.masked_less(cf, 0) if np.any(cf < 0) else cf
    mesh = Mesh2D(vertexCoords=pts.T.copy(), faceVertexIDs=edges.T.copy(), cellFaceIDs=cell_faces)
    tri = cells
    # boundary groups: line elements of each physical curve group -> face ids
    lookup = {tuple(e): i for i, e in enumerate(edges.tolist())}
    groups = {}
    lines = [(cb.data, phys[cb.type]) for cb in m.cells if cb.type == "line"] if "line" in phys else []
    for data, tags in lines:
        for tag in np.unique(tags):
            name = names.get(int(tag), str(int(tag)))
            mask = groups.setdefault(name, np.zeros(edges.shape[0], dtype=bool))
            for e in np.sort(data[tags == tag], axis=1).tolist():
                mask[lookup[tuple(e)]] = True
    return MeshData(mesh=mesh, groups=groups, points=pts, triangles=tri, edges=edges, path=Path(path))
