"""Tests of polyhedra.mesh and polyhedra.shapes: validation errors, principal frame, file I/O,
radar model numbers (note §D.2), generated Didymos-like primary."""

import dataclasses

import numpy as np
import pytest
import trimesh
from _helpers import random_rotation as _random_rotation

from polyhedra.mesh import (
    DegenerateFaceError,
    DuplicateFaceError,
    InconsistentWindingError,
    InsideOutError,
    MeshError,
    MeshShapeError,
    NonFiniteVertexError,
    NonManifoldEdgeError,
    OpenMeshError,
    Polyhedron,
    SelfIntersectionError,
    ZeroVolumeError,
    from_arrays,
    load_mesh,
    to_principal_frame,
    validate,
)
from polyhedra.shapes import (
    RADAR_PRIMARY_RELPATH,
    didymos_like_primary,
    ellipsoid_mesh,
    load_default_primary,
    radar_primary_path,
)

RADAR = radar_primary_path()
needs_radar = pytest.mark.skipif(RADAR is None, reason=f"{RADAR_PRIMARY_RELPATH} not present")


def _cube(shift=(0.0, 0.0, 0.0)):
    m = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return np.asarray(m.vertices, float) + np.asarray(shift), np.asarray(m.faces, np.int64)


# ------------------------------------------------------------------------------- validation


def test_valid_meshes_pass():
    V, F = _cube()
    assert validate(V, F) == pytest.approx(1.0, rel=1e-14)  # returns the signed volume
    e = ellipsoid_mesh(3.0, 2.0, 1.0, 2)
    validate(e.vertices, e.faces)  # convex, 320 faces
    p = didymos_like_primary()
    validate(p.vertices, p.faces)  # non-convex ridge, 1996 faces


def test_open_mesh():
    V, F = _cube()
    with pytest.raises(OpenMeshError, match="not watertight"):
        validate(V, F[1:])


def test_flipped_mesh_is_inside_out():
    V, F = _cube()
    with pytest.raises(InsideOutError, match="oriented inward; flip them"):
        validate(V, F[:, ::-1])


def test_inconsistent_winding():
    V, F = _cube()
    G = F.copy()
    G[3] = G[3][::-1]
    with pytest.raises(InconsistentWindingError, match="winding"):
        validate(V, G)


def test_zero_volume():
    # flat square covered on both sides with different diagonals: closed, consistent, no duplicate faces
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    with pytest.raises(ZeroVolumeError, match="volume is zero"):
        validate(V, F)


def test_degenerate_faces():
    V, F = _cube()
    G = F.copy()
    G[0] = [G[0, 0], G[0, 0], G[0, 2]]
    with pytest.raises(DegenerateFaceError, match="repeats a vertex"):
        validate(V, G)
    # a collinear (zero-area) sliver in an otherwise closed, consistently oriented surface: split the
    # edge (i, j) of face f at its midpoint k and close the gap with the sliver (i, j, k)
    f = 0
    i, j, c = F[f]
    W = np.vstack([V, 0.5 * (V[i] + V[j])])
    k = len(V)
    H = np.vstack([np.delete(F, f, axis=0), [[i, k, c], [k, j, c], [i, j, k]]])
    with pytest.raises(DegenerateFaceError, match="zero area"):
        validate(W, H)


def test_duplicate_face():
    V, F = _cube()
    with pytest.raises(DuplicateFaceError, match="same vertices"):
        validate(V, np.vstack([F, F[5:6]]))
    with pytest.raises(DuplicateFaceError):
        validate(V, np.vstack([F, F[5:6, ::-1]]))  # same triangle, opposite orientation


def test_non_manifold_edge():
    # two tetrahedra sharing only the edge (0, 1): that edge belongs to four faces
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.3, 0.3, 1], [0, -1, 0], [0.3, -0.3, -1]], float)
    t1 = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]
    t2 = [[0, 4, 1], [0, 1, 5], [1, 4, 5], [0, 5, 4]]
    F = np.array(t1 + t2)
    # orient each tetrahedron outward (the test is about topology, not orientation)
    for s in (slice(0, 4), slice(4, 8)):
        blk = F[s]
        vol = np.einsum("ij,ij->i", V[blk[:, 0]], np.cross(V[blk[:, 1]], V[blk[:, 2]])).sum()
        if vol < 0:
            F[s] = blk[:, ::-1]
    with pytest.raises(NonManifoldEdgeError, match="shared by 4 faces"):
        validate(V, F)


def test_self_intersecting_overlapping_cubes():
    # two interpenetrating closed cubes in one mesh: every edge check passes, the faces cross
    V1, F1 = _cube()
    V2, F2 = _cube(shift=(0.5, 0.3, 0.2))
    V, F = np.vstack([V1, V2]), np.vstack([F1, F2 + len(V1)])
    with pytest.raises(SelfIntersectionError, match="intersect"):
        validate(V, F)
    validate(V, F, check_intersections=False)  # topologically fine: only the geometric test catches it
    # disjoint cubes are a valid (two-component) body
    V3, F3 = _cube(shift=(2.0, 0.0, 0.0))
    validate(np.vstack([V1, V3]), np.vstack([F1, F3 + len(V1)]))


def test_self_intersecting_folded_vertex():
    # push one vertex of a refined ellipsoid through the opposite side: faces pierce each other
    e = ellipsoid_mesh(1.0, 1.0, 1.0, 2)
    V = e.vertices.copy()
    top = int(np.argmax(V[:, 2]))
    V[top] = [0.0, 0.0, -1.5]
    with pytest.raises(SelfIntersectionError):
        validate(V, e.faces)


def test_nan_and_shape_errors():
    V, F = _cube()
    W = V.copy()
    W[2, 1] = np.nan
    with pytest.raises(NonFiniteVertexError, match="vertex index 2"):
        validate(W, F)
    with pytest.raises(MeshShapeError, match="integer"):
        validate(V, F.astype(float))
    with pytest.raises(MeshShapeError, match="outside"):
        validate(V, np.vstack([F, [[0, 1, 99]]]))
    with pytest.raises(MeshShapeError, match=r"\(n, 3\)"):
        validate(V[:, :2], F)
    assert issubclass(MeshError, ValueError)


# ------------------------------------------------------------------------------- Polyhedron


def test_polyhedron_is_immutable_and_validated():
    V, F = _cube()
    p = from_arrays(V, F)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.vertices = V
    with pytest.raises(ValueError):
        p.vertices[0, 0] = 5.0  # read-only array
    with pytest.raises(InsideOutError):
        Polyhedron(V, F[:, ::-1])
    with pytest.raises(MeshShapeError, match="rotation"):
        Polyhedron(V, F, rotation=np.diag([1.0, 1.0, -1.0]))


def test_cube_properties():
    p = from_arrays(*_cube(shift=(1.0, 2.0, 3.0)))
    assert p.volume == pytest.approx(1.0, rel=1e-14)
    np.testing.assert_allclose(p.centroid, [1.0, 2.0, 3.0], atol=1e-14)
    np.testing.assert_allclose(p.inertia, np.eye(3) / 6.0, atol=1e-13)  # a²/6 per unit density & volume
    assert p.radius_eq == pytest.approx((3.0 / (4.0 * np.pi)) ** (1.0 / 3.0), rel=1e-14)
    assert p.bounding_radius == pytest.approx(np.sqrt(3.0) / 2.0, rel=1e-13)


def test_principal_frame_round_trip():
    base = didymos_like_primary(radius_eq=100.0, n_vertices=300, triaxiality=0.05)
    C = _random_rotation(4)
    off = np.array([12.0, -5.0, 33.0])
    V_file = base.vertices @ C.T + off  # a shape file in arbitrary orientation and position
    p = from_arrays(V_file, base.faces)
    q = to_principal_frame(p)
    # transform back reproduces the file vertices (round-off of a rotation of ~100 m coordinates)
    np.testing.assert_allclose(q.to_file_frame(q.vertices), V_file, rtol=0, atol=1e-10)
    np.testing.assert_allclose(q.centroid, 0.0, atol=1e-10)
    J = q.inertia
    assert np.max(np.abs(J - np.diag(np.diag(J)))) < 1e-12 * np.max(np.abs(J))  # principal axes
    assert J[0, 0] < J[1, 1] < J[2, 2]  # x smallest, z largest (DESIGN.md)
    assert np.linalg.det(q.rotation) == pytest.approx(1.0, abs=1e-13)  # right-handed
    np.testing.assert_allclose(np.diag(J), np.linalg.eigvalsh(p.inertia), rtol=1e-12)
    assert q.volume == pytest.approx(p.volume, rel=1e-13)
    # the recovered rotation undoes C up to the axis signs of the base shape (base is principal already)
    np.testing.assert_allclose(np.abs(q.rotation), np.abs(C), atol=1e-8)  # eigenvector precision
    # composing twice is idempotent
    r = to_principal_frame(q)
    np.testing.assert_allclose(r.rotation, q.rotation, atol=1e-10)
    np.testing.assert_allclose(r.offset, q.offset, atol=1e-9)


@pytest.mark.parametrize("ext", ["obj", "ply", "stl"])
def test_load_mesh_formats(tmp_path, ext):
    p = didymos_like_primary(radius_eq=390.0, n_vertices=400)
    path = tmp_path / f"shape.{ext}"
    trimesh.Trimesh(p.vertices, p.faces, process=False).export(path)
    q = load_mesh(path)
    assert q.n_faces == p.n_faces and q.n_vertices == p.n_vertices
    # OBJ writes decimal text (~1e-8 relative), PLY/STL binary float32 (~6e-8 relative per coordinate)
    assert q.volume == pytest.approx(p.volume, rel=1e-6)
    np.testing.assert_allclose(q.rotation, np.eye(3))
    assert q.source == str(path)


def test_load_mesh_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_mesh(tmp_path / "missing.obj")
    bad = tmp_path / "shape.xyz"
    bad.write_text("1 2 3\n")
    with pytest.raises(MeshShapeError, match="unsupported"):
        load_mesh(bad)
    # an open mesh on disk is rejected, not repaired
    V, F = _cube()
    path = tmp_path / "open.obj"
    trimesh.Trimesh(V, F[1:], process=False).export(path)
    with pytest.raises(OpenMeshError):
        load_mesh(path)


# ------------------------------------------------------------------------------- shapes


def test_ellipsoid_mesh():
    a, b, c = 103.0, 79.0, 66.0
    for n in (0, 1, 3):
        e = ellipsoid_mesh(a, b, c, n)
        assert e.n_faces == 20 * 4 ** n
        on_surface = (e.vertices[:, 0] / a) ** 2 + (e.vertices[:, 1] / b) ** 2 + (e.vertices[:, 2] / c) ** 2
        np.testing.assert_allclose(on_surface, 1.0, rtol=1e-14)
        assert e.volume < 4.0 / 3.0 * np.pi * a * b * c  # inscribed
    with pytest.raises(MeshShapeError, match="subdivisions"):
        ellipsoid_mesh(1.0, 1.0, 1.0, -1)


def test_didymos_like_primary():
    p = didymos_like_primary()
    validate(p.vertices, p.faces)  # watertight, outward, no self-intersection
    assert p.n_vertices == 1000 and p.n_faces == 1996
    assert p.radius_eq == pytest.approx(390.0, rel=1e-13)  # scaled exactly after building
    np.testing.assert_allclose(p.centroid, 0.0, atol=1e-9)
    I = np.diag(p.inertia) / p.volume
    J = p.inertia
    assert np.max(np.abs(J - np.diag(np.diag(J)))) < 1e-12 * J.max()
    radar = np.array([59946.3, 61039.8, 62703.8])  # note §D.2, I/M of the radar model [m²]
    # moment ratios A/C, B/C tuned to the radar model (0.1%); absolute I/M within 1%
    np.testing.assert_allclose(I[:2] / I[2], radar[:2] / radar[2], rtol=1e-3)
    np.testing.assert_allclose(I, radar, rtol=1e-2)
    # top shape: equatorial extent > polar extent; oblate
    ext = np.ptp(p.vertices, axis=0)
    assert ext[2] < 0.96 * ext[0] and ext[2] < 0.98 * ext[1]
    assert p.bounding_radius < 1.1 * 390.0


def test_default_primary_generated_when_radar_not_preferred():
    p = load_default_primary(prefer_radar=False)
    assert p.source.startswith("didymos_like_primary")
    assert p.radius_eq == pytest.approx(390.0, rel=1e-13)


# ------------------------------------------------------------------------------- radar model


@pytest.mark.data
@needs_radar
def test_radar_model_numbers_note_D2():
    p = load_mesh(RADAR)
    assert p.n_vertices == 1000 and p.n_faces == 1996
    assert p.volume == pytest.approx(2.48548e8, rel=5e-6)  # 6 significant digits quoted
    assert p.radius_eq == pytest.approx(390.04, abs=0.005)
    np.testing.assert_allclose(p.centroid, 0.0, atol=1e-9)  # note: origin at the COM to 1e-13 m
    q = to_principal_frame(p)
    np.testing.assert_allclose(np.diag(q.inertia) / q.volume, [59946.3, 61039.8, 62703.8], atol=0.05)
    np.testing.assert_allclose(q.rotation, np.eye(3), atol=1e-10)  # file axes are principal (note §D.2)
    d = load_default_primary()
    assert d.source == str(RADAR) and d.volume == pytest.approx(p.volume, rel=1e-14)
