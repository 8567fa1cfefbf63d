"""Closed triangulated shape models: loading, validation, principal-frame transform.

A :class:`Polyhedron` holds vertices [m] and outward counter-clockwise triangles, together with the
rigid transform back to the frame of the file it came from::

    x_file = rotation @ x_poly + offset

Volume, centre of mass and inertia are read from the order-2 inertia integrals of
:func:`polyhedra.integrals.polyhedron_integrals` (signed tetrahedra, note §D.2) — one implementation.

Validation (:func:`validate`) checks, in this order, and raises a specific :class:`MeshError` subclass:

1. array shapes, integer face indices in range (:class:`MeshShapeError`);
2. finite vertex coordinates (:class:`NonFiniteVertexError`);
3. degenerate faces: a repeated vertex index or an area below ``1e-12 * L**2`` with ``L`` the bounding-box
   diagonal (:class:`DegenerateFaceError`);
4. duplicate faces: the same three vertices in any order (:class:`DuplicateFaceError`);
5. edges: every undirected edge used by exactly two faces — one face → :class:`OpenMeshError`
   (not watertight), more than two → :class:`NonManifoldEdgeError`; and traversed once in each direction,
   otherwise :class:`InconsistentWindingError`;
6. signed volume: ``|V| <= 1e-12 L**3`` → :class:`ZeroVolumeError`; ``V < 0`` → :class:`InsideOutError`;
7. (optional, default on) self-intersection: every pair of triangles whose bounding boxes overlap is
   tested (:class:`SelfIntersectionError`): faces without a common vertex must not meet at all (an edge
   of either touching or crossing the other closed triangle is reported), for faces sharing one vertex
   the edges opposite it must not meet the other face, and coplanar pairs (including faces sharing an
   edge and folded onto each other) must not overlap with positive area (2-D separating-axis test).
   Distances use the tolerance ``1e-10 L``. Two sheets meeting only at a shared vertex index
   (non-manifold vertex) and several disjoint components are accepted: the volume integrals are exact
   for them.

No repair is ever done. The only transformation applied when loading is the merging of bit-identical
vertex coordinates for STL files, whose format stores every triangle with its own copy of its vertices.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import cached_property

import numba
import numpy as np

from .integrals import center_of_mass, inertia_tensor, polyhedron_integrals, shift_integrals

__all__ = [
    "MeshError",
    "MeshShapeError",
    "NonFiniteVertexError",
    "DegenerateFaceError",
    "DuplicateFaceError",
    "OpenMeshError",
    "NonManifoldEdgeError",
    "InconsistentWindingError",
    "ZeroVolumeError",
    "InsideOutError",
    "SelfIntersectionError",
    "Polyhedron",
    "validate",
    "from_arrays",
    "load_mesh",
    "to_principal_frame",
]

# Relative tolerances of the validator (see module docstring). 1e-12 is ~1e4 machine epsilons: far below
# any physical facet of a shape model, far above round-off of an exactly degenerate configuration.
AREA_RTOL = 1e-12
VOLUME_RTOL = 1e-12
# distance tolerance of the intersection test (coplanarity, plane crossing), relative to L
INTERSECT_RTOL = 1e-10


class MeshError(ValueError):
    """Base class of all shape-model validation errors."""


class MeshShapeError(MeshError):
    """Vertex/face arrays of the wrong shape or type, or face indices out of range."""


class NonFiniteVertexError(MeshError):
    """A vertex coordinate is NaN or infinite."""


class DegenerateFaceError(MeshError):
    """A face has (numerically) zero area."""


class DuplicateFaceError(MeshError):
    """Two faces use the same three vertices."""


class OpenMeshError(MeshError):
    """The surface is not closed (an edge is used by a single face)."""


class NonManifoldEdgeError(MeshError):
    """An edge is shared by more than two faces (overlapping / non-manifold surface)."""


class InconsistentWindingError(MeshError):
    """Adjacent faces have inconsistent orientation (an edge is traversed twice in one direction)."""


class ZeroVolumeError(MeshError):
    """The enclosed signed volume is (numerically) zero."""


class InsideOutError(MeshError):
    """The signed volume is negative: the faces are oriented inward."""


class SelfIntersectionError(MeshError):
    """Two faces of the surface intersect or overlap."""


# ----------------------------------------------------------------------------------------------
# self-intersection kernel
# ----------------------------------------------------------------------------------------------

# Written with scalar arithmetic on vertex indices only (no array temporaries, row views,
# np.cross or np.argsort inside the compiled code): the same tests compile in a fraction of the
# time, which a first run on a fresh install pays (issue 11). The per-face boxes, unit normals
# and the sweep order are computed with numpy by :func:`find_self_intersection`.

@numba.njit(cache=True, inline="always")
def _sub(V, b, a):
    """Components of vertex b minus vertex a (indices into V) [m]."""
    return V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2]


@numba.njit(cache=True)
def _orient(V, a, b, c, d):
    """det[b-a; c-a; d-a] of vertices a, b, c, d (indices into V): six times the signed volume of
    tetrahedron abcd [m^3]."""
    bx, by, bz = _sub(V, b, a)
    cx, cy, cz = _sub(V, c, a)
    dx, dy, dz = _sub(V, d, a)
    return bx * (cy * dz - cz * dy) - by * (cx * dz - cz * dx) + bz * (cx * dy - cy * dx)


@numba.njit(cache=True)
def _segment_hits_triangle(V, p, q, a, b, c, ltol):
    """Segment pq meets the closed triangle abc (vertex indices; contact counts; a segment lying in
    the plane is excluded).

    Signed distances of p, q from the plane of abc are compared with ``ltol`` [m]; the crossing point's
    barycentric coordinates (ratios of orientations, dimensionless) must all be >= -1e-12.
    """
    ux, uy, uz = _sub(V, b, a)
    wx, wy, wz = _sub(V, c, a)
    nx = uy * wz - uz * wy
    ny = uz * wx - ux * wz
    nz = ux * wy - uy * wx
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    dp = _orient(V, a, b, c, p) / nn
    dq = _orient(V, a, b, c, q) / nn
    if (dp > ltol and dq > ltol) or (dp < -ltol and dq < -ltol):
        return False  # both end points strictly on one side
    if abs(dp) <= ltol and abs(dq) <= ltol:
        return False  # segment in the plane: left to the coplanar test / the other triangle's edges
    s1 = _orient(V, p, q, a, b)
    s2 = _orient(V, p, q, b, c)
    s3 = _orient(V, p, q, c, a)
    S = s1 + s2 + s3
    if S == 0.0:
        return False
    return s1 / S >= -1e-12 and s2 / S >= -1e-12 and s3 / S >= -1e-12


@numba.njit(cache=True)
def _separated_2d(V, F, s, o, u, v, ltol):
    """Some edge normal of triangle ``s`` (projected on axes u, v) separates it from triangle ``o``
    (2-D separating-axis test; touching counts as separated)."""
    for k in range(3):
        k1 = (k + 1) % 3
        ex = V[F[s, k1], u] - V[F[s, k], u]
        ey = V[F[s, k1], v] - V[F[s, k], v]
        nrm = math.sqrt(ex * ex + ey * ey)
        if nrm == 0.0:
            continue
        nx = -ey / nrm
        ny = ex / nrm
        lo1 = 1e300
        hi1 = -1e300
        lo2 = 1e300
        hi2 = -1e300
        for j in range(3):
            d1 = V[F[s, j], u] * nx + V[F[s, j], v] * ny
            d2 = V[F[o, j], u] * nx + V[F[o, j], v] * ny
            lo1 = min(lo1, d1)
            hi1 = max(hi1, d1)
            lo2 = min(lo2, d2)
            hi2 = max(hi2, d2)
        if hi1 <= lo2 + ltol or hi2 <= lo1 + ltol:
            return True
    return False


@numba.njit(cache=True)
def _coplanar_overlap(V, F, i, j, N, ltol):
    """Positive-area overlap of the coplanar faces i and j by the 2-D separating-axis test, in the
    plane that drops the dominant component of face i's unit normal N[i]."""
    ax = 0
    if abs(N[i, 1]) > abs(N[i, ax]):
        ax = 1
    if abs(N[i, 2]) > abs(N[i, ax]):
        ax = 2
    u = (ax + 1) % 3
    v = (ax + 2) % 3
    return not (_separated_2d(V, F, i, j, u, v, ltol) or _separated_2d(V, F, j, i, u, v, ltol))


@numba.njit(cache=True)
def _sweep_self_intersection(V, F, lo, hi, N, order, ltol):
    """First intersecting face pair (i, j) or (-1, -1): sweep-and-prune on x over the faces in
    ``order`` (sorted by lo[:, 0]); lo, hi (m, 3) face bounding boxes [m], N (m, 3) unit normals."""
    m = F.shape[0]
    for ii in range(m):
        i = order[ii]
        for jj in range(ii + 1, m):
            j = order[jj]
            if lo[j, 0] > hi[i, 0] + ltol:
                break
            if (lo[j, 1] > hi[i, 1] + ltol or lo[i, 1] > hi[j, 1] + ltol
                    or lo[j, 2] > hi[i, 2] + ltol or lo[i, 2] > hi[j, 2] + ltol):
                continue
            # shared vertices
            nshared = 0
            si = -1
            sj = -1
            for a in range(3):
                for b in range(3):
                    if F[i, a] == F[j, b]:
                        nshared += 1
                        si = a
                        sj = b
            # coplanarity: all vertices of j within ltol of the plane of i, and vice versa
            cop = True
            for k in range(3):
                di = 0.0
                dj = 0.0
                for d in range(3):
                    di += N[i, d] * (V[F[j, k], d] - V[F[i, 0], d])
                    dj += N[j, d] * (V[F[i, k], d] - V[F[j, 0], d])
                if abs(di) > ltol or abs(dj) > ltol:
                    cop = False
            if cop:
                if _coplanar_overlap(V, F, i, j, N, ltol):
                    return i, j
                continue
            if nshared >= 2:
                continue  # distinct planes through a common edge meet only on that edge
            i0, i1, i2 = F[i, 0], F[i, 1], F[i, 2]
            j0, j1, j2 = F[j, 0], F[j, 1], F[j, 2]
            if nshared == 1:
                # only the edges opposite the shared vertex can cross the other triangle
                if _segment_hits_triangle(V, F[i, (si + 1) % 3], F[i, (si + 2) % 3], j0, j1, j2, ltol):
                    return i, j
                if _segment_hits_triangle(V, F[j, (sj + 1) % 3], F[j, (sj + 2) % 3], i0, i1, i2, ltol):
                    return i, j
                continue
            for k in range(3):
                if _segment_hits_triangle(V, F[i, k], F[i, (k + 1) % 3], j0, j1, j2, ltol):
                    return i, j
                if _segment_hits_triangle(V, F[j, k], F[j, (k + 1) % 3], i0, i1, i2, ltol):
                    return i, j
    return -1, -1


def find_self_intersection(V, F, ltol: float) -> tuple[int, int]:
    """First pair of faces (i, j) of the triangle mesh (V (n, 3) vertices [m], F (m, 3) vertex
    indices) that intersect or overlap, or (-1, -1); ``ltol`` [m] is the contact tolerance.

    Broad phase: axis-aligned boxes swept along x (the faces in order of their lowest x, a stable
    sort). Narrow phase (compiled): coplanar pairs by the 2-D separating-axis test, others by
    segment-triangle crossings (pairs sharing an edge are skipped, pairs sharing one vertex test only
    the opposite edges)."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    T = V[F]                                              # (m, 3 corners, 3)
    lo = np.ascontiguousarray(T.min(axis=1))
    hi = np.ascontiguousarray(T.max(axis=1))
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    N = np.ascontiguousarray(n / np.sqrt(n[:, 0] ** 2 + n[:, 1] ** 2 + n[:, 2] ** 2)[:, None])
    order = np.argsort(lo[:, 0], kind="stable").astype(np.int64)
    i, j = _sweep_self_intersection(V, F, lo, hi, N, order, float(ltol))
    return int(i), int(j)


# ----------------------------------------------------------------------------------------------
# validation
# ----------------------------------------------------------------------------------------------

def _as_arrays(vertices, faces):
    V = np.asarray(vertices)
    F = np.asarray(faces)
    if V.ndim != 2 or V.shape[1] != 3:
        raise MeshShapeError(f"vertices must have shape (n, 3), got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3:
        raise MeshShapeError(f"faces must have shape (m, 3) (triangles), got {F.shape}")
    if V.shape[0] < 4 or F.shape[0] < 4:
        raise MeshShapeError(
            f"a closed polyhedron needs >= 4 vertices and >= 4 faces, got {V.shape[0]} and {F.shape[0]}")
    if not np.issubdtype(V.dtype, np.number) or np.iscomplexobj(V):
        raise MeshShapeError(f"vertices must be real numbers, got dtype {V.dtype}")
    if not np.issubdtype(F.dtype, np.integer):
        raise MeshShapeError(f"faces must be integer vertex indices, got dtype {F.dtype}")
    # fresh writable copies (read-only arrays would compile a second numba specialisation)
    V = np.array(V, dtype=np.float64, order="C", copy=True)
    F = np.array(F, dtype=np.int64, order="C", copy=True)
    if F.min() < 0 or F.max() >= V.shape[0]:
        raise MeshShapeError(
            f"faces reference vertex indices outside [0, {V.shape[0]}): min {F.min()}, max {F.max()}")
    return V, F


def validate(vertices, faces, *, check_intersections: bool = True) -> float:
    """Check that (vertices, faces) is a closed, outward-oriented, non-degenerate polyhedron.

    The checks and their order are listed in the module docstring. Nothing is modified.

    Parameters
    ----------
    vertices : array_like (n, 3)
        Vertex coordinates [m].
    faces : array_like of int (m, 3)
        Triangles, expected counter-clockwise seen from outside.
    check_intersections : bool
        Run the triangle-triangle intersection test (sweep-and-prune; ~ms for 2000 faces).

    Returns
    -------
    float
        The signed enclosed volume [m^3] (> 0).

    Raises
    ------
    MeshError
        A specific subclass naming the first failed check and the offending face/edge.
    """
    V, F = _as_arrays(vertices, faces)
    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        raise NonFiniteVertexError(
            f"vertices contain NaN/inf values (first bad vertex index {int(np.flatnonzero(bad)[0])})")
    L = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    if L == 0.0:
        raise ZeroVolumeError("all vertices coincide (bounding-box diagonal is zero)")
    # 3. degenerate faces
    rep = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])
    if rep.any():
        f = int(np.flatnonzero(rep)[0])
        raise DegenerateFaceError(f"face {f} {F[f].tolist()} repeats a vertex index (zero area)")
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    small = area2 <= 2.0 * AREA_RTOL * L * L
    if small.any():
        f = int(np.flatnonzero(small)[0])
        raise DegenerateFaceError(
            f"face {f} {F[f].tolist()} has zero area ({0.5 * area2[f]:.3e} m^2; "
            f"tolerance {AREA_RTOL:g} L^2 with L = {L:.6g} m)")
    # 4. duplicate faces
    sorted_faces = np.sort(F, axis=1)
    _, first, counts = np.unique(sorted_faces, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        key = sorted_faces[first[np.flatnonzero(counts > 1)[0]]]
        dup = np.flatnonzero((sorted_faces == key).all(axis=1))
        raise DuplicateFaceError(f"faces {dup.tolist()} use the same vertices {key.tolist()}")
    # 5. edges
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    uniq, inv, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    if (counts == 1).any():
        e = uniq[np.flatnonzero(counts == 1)[0]]
        n_open = int((counts == 1).sum())
        raise OpenMeshError(
            f"mesh is not watertight: {n_open} open edge(s), e.g. edge {e.tolist()} belongs to one face")
    if (counts > 2).any():
        k = int(np.flatnonzero(counts > 2)[0])
        raise NonManifoldEdgeError(
            f"edge {uniq[k].tolist()} is shared by {int(counts[k])} faces (non-manifold / overlapping "
            f"surface); every edge must belong to exactly two faces")
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    if (dcounts > 1).any():
        # find an edge traversed twice in the same direction
        d_uniq, d_counts = np.unique(directed, axis=0, return_counts=True)
        e = d_uniq[np.flatnonzero(d_counts > 1)[0]]
        raise InconsistentWindingError(
            f"inconsistent face winding: directed edge {e.tolist()} is used by two faces; adjacent faces "
            f"must traverse a shared edge in opposite directions")
    # 6. volume
    vol = float(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6.0)
    if abs(vol) <= VOLUME_RTOL * L ** 3:
        raise ZeroVolumeError(f"enclosed volume is zero ({vol:.3e} m^3, L = {L:.6g} m)")
    if vol < 0.0:
        raise InsideOutError(
            f"signed volume is negative ({vol:.6g} m^3): faces are oriented inward; flip them "
            f"(reverse the vertex order of every face)")
    # 7. self-intersection
    if check_intersections:
        i, j = find_self_intersection(V, F, INTERSECT_RTOL * L)
        if i >= 0:
            raise SelfIntersectionError(
                f"faces {int(i)} {F[i].tolist()} and {int(j)} {F[j].tolist()} intersect or overlap")
    return vol


# ----------------------------------------------------------------------------------------------
# Polyhedron
# ----------------------------------------------------------------------------------------------

def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Polyhedron:
    """Closed, outward-oriented triangulated surface of a homogeneous body.

    Attributes
    ----------
    vertices : ndarray float64 (n, 3)
        Vertex positions [m] in the polyhedron's own frame (after :func:`to_principal_frame`: principal
        axes, origin at the centre of mass, x = smallest moment, z = largest).
    faces : ndarray int64 (m, 3)
        Vertex indices, counter-clockwise seen from outside.
    rotation : ndarray float64 (3, 3)
        Maps own-frame components to the frame of the source file: ``x_file = rotation @ x + offset``.
    offset : ndarray float64 (3,)
        Position of this frame's origin in the file frame [m].
    source : str
        Where the shape came from (file path or generator), for provenance only.

    The constructor validates the mesh (all checks of :func:`validate` except the intersection test,
    which :func:`from_arrays` and :func:`load_mesh` run). Arrays are stored as read-only copies.
    """

    vertices: np.ndarray
    faces: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    source: str = ""

    def __post_init__(self):
        V, F = _as_arrays(self.vertices, self.faces)
        validate(V, F, check_intersections=False)
        R = np.asarray(self.rotation, dtype=np.float64)
        o = np.asarray(self.offset, dtype=np.float64)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise MeshShapeError(f"rotation must be a finite 3x3 matrix, got shape {R.shape}")
        if not (np.allclose(R @ R.T, np.eye(3), atol=1e-10) and np.linalg.det(R) > 0.0):
            # 1e-10: a rotation built from eigenvectors is orthonormal to ~1e-15
            raise MeshShapeError("rotation must be a proper rotation matrix (orthonormal, det = +1)")
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise MeshShapeError(f"offset must be a finite 3-vector, got {o!r}")
        object.__setattr__(self, "vertices", _readonly(V))
        object.__setattr__(self, "faces", _readonly(F))
        object.__setattr__(self, "rotation", _readonly(R))
        object.__setattr__(self, "offset", _readonly(o))
        object.__setattr__(self, "source", str(self.source))

    # --- mass properties (unit density), from the order-2 integrals of note §D.2 ---------------
    @cached_property
    def _T2(self) -> np.ndarray:
        return polyhedron_integrals(self.vertices, self.faces, 1.0, 2)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def volume(self) -> float:
        """Enclosed volume [m^3] (= T000 at unit density)."""
        return float(self._T2[0, 0, 0])

    @property
    def centroid(self) -> np.ndarray:
        """Centre of mass of the homogeneous body in the polyhedron's frame [m]."""
        return center_of_mass(self._T2)

    @property
    def inertia(self) -> np.ndarray:
        """Inertia tensor per unit density about the centre of mass, own frame axes [m^5].

        Multiply by the density [kg m^-3] for kg m^2; divide by :attr:`volume` for I/M [m^2].
        """
        return inertia_tensor(shift_integrals(self._T2, self.centroid, 2))

    @property
    def radius_eq(self) -> float:
        """Volume-equivalent radius ``(3 V / 4 pi)^(1/3)`` [m]."""
        return float((3.0 * self.volume / (4.0 * math.pi)) ** (1.0 / 3.0))

    @property
    def bounding_radius(self) -> float:
        """Largest distance of a vertex from the centre of mass [m]."""
        return float(np.max(np.linalg.norm(self.vertices - self.centroid, axis=1)))

    def integrals(self, density: float, order: int) -> np.ndarray:
        """Inertia integrals ``T[l,m,n]`` [kg m^(l+m+n)] about this frame's origin (note §D.2)."""
        return polyhedron_integrals(self.vertices, self.faces, density, order)

    def to_file_frame(self, points) -> np.ndarray:
        """Convert points (..., 3) from this frame to the source-file frame [m]."""
        return np.asarray(points, dtype=np.float64) @ self.rotation.T + self.offset


def from_arrays(vertices, faces, *, check_intersections: bool = True, source: str = "arrays") -> Polyhedron:
    """Validated :class:`Polyhedron` from vertex [m] and face arrays (kept exactly as given)."""
    V, F = _as_arrays(vertices, faces)
    validate(V, F, check_intersections=check_intersections)
    return Polyhedron(V, F, source=source)


def load_mesh(path, *, check_intersections: bool = True) -> Polyhedron:
    """Load a closed triangle mesh (OBJ, PLY, STL) with trimesh and validate it.

    Vertices are kept as given, in metres, in the file frame (``rotation = I``, ``offset = 0``); trimesh
    is called with ``force="mesh", process=False`` so nothing is merged, reordered or repaired, except
    that for STL bit-identical vertex coordinates are merged (STL stores no shared vertices).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    MeshError
        If the file holds no triangle mesh or the mesh fails :func:`validate`.
    """
    import trimesh

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"mesh file not found: {path}")
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".obj", ".ply", ".stl"):
        raise MeshShapeError(f"unsupported mesh format {ext!r} (use .obj, .ply or .stl): {path}")
    if ext == ".obj":
        bad = _obj_bad_vertex(path)
        if bad is not None:
            line, index, token = bad
            raise NonFiniteVertexError(f"{path}, line {line}: vertex {index} (0-based) has the coordinate "
                                       f"{token!r}, which is NaN, infinite or not a number; every vertex "
                                       "needs three finite coordinates in metres")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises assorted exception types for unreadable files
        raise MeshError(f"could not read mesh file {path}: {exc}") from exc
    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        raise MeshShapeError(f"no triangle faces found in {path}")
    V = np.asarray(mesh.vertices, dtype=np.float64)
    F = np.asarray(mesh.faces, dtype=np.int64)
    if ext == ".stl":
        V, inverse = np.unique(V, axis=0, return_inverse=True)
        F = inverse.reshape(-1)[F]
    return from_arrays(V, F, check_intersections=check_intersections, source=path)


def _obj_bad_vertex(path: str):
    """First OBJ vertex line (``v x y z``) with a coordinate that is not a finite number:
    ``(line number, 0-based vertex index, token)``, or None. Names the problem that trimesh reports
    only as "could not be read to its end due to unmatched data" (e.g. ``1.#QNAN``)."""
    index = 0
    with open(path, "rb") as fh:
        for lineno, raw in enumerate(fh, start=1):
            if not raw.startswith(b"v ") and not raw.startswith(b"v\t"):
                continue
            toks = raw.split()[1:4]
            for tok in toks:
                try:
                    x = float(tok)
                except ValueError:
                    return lineno, index, tok.decode("utf-8", "replace")
                if not np.isfinite(x):
                    return lineno, index, tok.decode("utf-8", "replace")
            if len(toks) < 3:
                return lineno, index, b" ".join(toks).decode("utf-8", "replace") + " (fewer than 3 coordinates)"
            index += 1
    return None


def to_principal_frame(poly: Polyhedron) -> Polyhedron:
    """Move a polyhedron to its centre of mass and principal axes (homogeneous density).

    Eigen-decomposition of the inertia tensor about the centre of mass (note §D.1/§D.2); axes ordered so
    that x has the smallest and z the largest moment (DESIGN.md). Sign convention: the largest
    component of the x and y axes (in the old frame) is positive, z = x × y (right-handed), so a shape
    that is already principal keeps its axes. The transform to the file frame is composed:
    ``rotation' = rotation @ E``, ``offset' = rotation @ c + offset`` where E has the new axes as columns
    and c is the centre of mass.

    For equal moments the axes within the degenerate subspace are arbitrary (any choice is principal).
    """
    c = poly.centroid
    J = poly.inertia
    w, E = np.linalg.eigh(0.5 * (J + J.T))
    for k in range(2):
        if E[np.argmax(np.abs(E[:, k])), k] < 0.0:
            E[:, k] = -E[:, k]
    E[:, 2] = np.cross(E[:, 0], E[:, 1])
    V = (poly.vertices - c) @ E
    return Polyhedron(V, poly.faces, rotation=poly.rotation @ E,
                      offset=poly.rotation @ c + poly.offset, source=poly.source)
