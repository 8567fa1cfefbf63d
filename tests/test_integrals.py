"""Physics tests of polyhedra.integrals (note §D.1-§D.4): exact values, independent quadrature,
mesh-refinement convergence, trimesh cross-check, exact rotation/shift identities."""

import math

import numba
import numpy as np
import pytest
import trimesh
from _helpers import random_rotation as _random_rotation

from polyhedra.integrals import (
    IntegralsError,
    center_of_mass,
    ellipsoid_integrals,
    inertia_tensor,
    mass_from_integrals,
    n_integrals,
    polyhedron_integrals,
    rotate_integrals,
    rotate_integrals_kernel,
    rotation_tables,
    shift_integrals,
)
from polyhedra.mesh import validate
from polyhedra.shapes import didymos_like_primary, ellipsoid_mesh


def _unit_cube():
    m = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    V, F = np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)
    validate(V, F)
    return V, F


def _abs_det_faces(V, F):
    """Faces re-oriented so that every tetrahedron has D > 0: emulates the |D| of GUBAS (note §D.2)."""
    D = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]]))
    G = F.copy()
    G[D < 0] = G[D < 0][:, ::-1]
    return G, D


def _per_order_close(A, B, order, rtol, length=0.0):
    """Compare two integral sets order by order, relative to the largest entry of each order (entries of
    one order share units m^k; a per-entry rtol would be meaningless for entries that vanish). For orders
    that vanish by symmetry the scale is M * length^k (``length`` = body size [m])."""
    for k in range(order + 1):
        mask = np.zeros(A.shape, bool)
        for l in range(k + 1):
            for m in range(k + 1 - l):
                mask[l, m, k - l - m] = True
        scale = max(np.max(np.abs(B[mask])), abs(B[0, 0, 0]) * length ** k, 1e-300)
        err = np.max(np.abs(A[mask] - B[mask])) / scale
        assert err < rtol, f"order {k}: relative error {err:.3e} >= {rtol:g}"


# ------------------------------------------------------------------------------------- cube


def test_unit_cube_values_note_D2():
    V, F = _unit_cube()
    T = polyhedron_integrals(V, F, 1.0, 4)
    # exact rational values of note §D.2 / §H #13; 1e-14: round-off of ~12 facet sums
    assert T[0, 0, 0] == pytest.approx(1.0, rel=1e-14)
    assert T[2, 0, 0] == pytest.approx(1 / 12, rel=1e-14)
    assert T[4, 0, 0] == pytest.approx(1 / 80, rel=1e-14)
    assert T[2, 2, 0] == pytest.approx(1 / 144, rel=1e-14)
    assert T[0, 0, 4] == pytest.approx(1 / 80, rel=1e-14)
    assert abs(T[1, 0, 0]) < 1e-15 and abs(T[1, 1, 0]) < 1e-15 and abs(T[3, 0, 0]) < 1e-15
    # entries above the truncation order are zero by contract
    assert T.shape == (5, 5, 5)
    assert T[4, 1, 0] == 0.0
    assert T[2, 2, 1] == 0.0 and T[3, 2, 0] == 0.0


def test_shifted_cube_signed_determinant_matters():
    """Cube shifted by +2 in x: origin outside the body; signed D gives 4 + 1/12, |D| a wrong 5.433."""
    V, F = _unit_cube()
    Vs = V + np.array([2.0, 0.0, 0.0])
    T = polyhedron_integrals(Vs, F, 1.0, 2)
    assert T[2, 0, 0] == pytest.approx(4.0 + 1.0 / 12.0, rel=1e-13)  # round-off of cancelling +/- tets
    assert T[0, 0, 0] == pytest.approx(1.0, rel=1e-13)
    assert T[1, 0, 0] == pytest.approx(2.0, rel=1e-13)
    Fabs, D = _abs_det_faces(Vs, F)
    assert (D < 0).any(), "some tetrahedra must be negative when the origin is outside"
    Tabs = polyhedron_integrals(Vs, Fabs, 1.0, 2)
    # note §D.2 quotes 5.433 (4 significant digits)
    assert Tabs[2, 0, 0] == pytest.approx(5.433, abs=5e-4)
    assert abs(Tabs[2, 0, 0] - T[2, 0, 0]) > 1.0


# ------------------------------------------------------------------------------- non-star body


def _frame_mesh(outer, hole, z):
    """Closed genus-1 'picture frame': outer rectangle minus a rectangular hole, extruded in z."""
    (x0, x1), (y0, y1) = outer
    (hx0, hx1), (hy0, hy1) = hole
    z0, z1 = z
    O = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    H = [(hx0, hy0), (hx1, hy0), (hx1, hy1), (hx0, hy1)]
    V = []
    for zz in (z0, z1):
        V += [(x, y, zz) for x, y in O] + [(x, y, zz) for x, y in H]
    V = np.array(V, float)
    ob, hb, ot, ht = 0, 4, 8, 12  # index offsets: outer/hole rings, bottom/top

    F = []
    for k in range(4):
        k1 = (k + 1) % 4
        # top annulus (normal +z), bottom (reversed)
        F += [(ot + k, ot + k1, ht + k1), (ot + k, ht + k1, ht + k)]
        F += [(ob + k, hb + k1, ob + k1), (ob + k, hb + k, hb + k1)]
        # outer wall (normal outward), inner wall (normal into the hole)
        F += [(ob + k, ob + k1, ot + k1), (ob + k, ot + k1, ot + k)]
        F += [(hb + k1, hb + k, ht + k), (hb + k1, ht + k, ht + k1)]
    return V, np.array(F, np.int64)


def _box_integrals(lo, hi, order):
    T = np.zeros((order + 1,) * 3)
    for l in range(order + 1):
        for m in range(order + 1 - l):
            for n in range(order + 1 - l - m):
                T[l, m, n] = np.prod([(hi[d] ** (e + 1) - lo[d] ** (e + 1)) / (e + 1)
                                      for d, e in enumerate((l, m, n))])
    return T


def test_non_star_shaped_frame_against_box_union():
    """Genus-1 frame around the origin (origin in the hole: not star-shaped) vs exact box integrals."""
    outer, hole, z = ((-2.0, 2.5), (-1.5, 2.0)), ((-1.0, 1.2), (-0.7, 1.1)), (-0.4, 0.6)
    V, F = _frame_mesh(outer, hole, z)
    validate(V, F)  # closed, outward, no self-intersection
    order = 6
    T = polyhedron_integrals(V, F, 1.0, order)
    (x0, x1), (y0, y1) = outer
    (hx0, hx1), (hy0, hy1) = hole
    boxes = [((x0, y0), (x1, hy0)), ((x0, hy1), (x1, y1)), ((x0, hy0), (hx0, hy1)), ((hx1, hy0), (x1, hy1))]
    exact = sum(_box_integrals((a[0], a[1], z[0]), (b[0], b[1], z[1]), order) for a, b in boxes)
    assert T[0, 0, 0] == pytest.approx((4.5 * 3.5 - 2.2 * 1.8) * 1.0, rel=1e-13)
    _per_order_close(T, exact, order, 1e-12)  # exact polynomial identity: round-off only
    # GUBAS-style |D| is wrong here by O(1)
    Fabs, D = _abs_det_faces(V, F)
    assert (D < 0).any()
    Tabs = polyhedron_integrals(V, Fabs, 1.0, 2)
    assert abs(Tabs[0, 0, 0] / T[0, 0, 0] - 1.0) > 0.1


# ----------------------------------------------------------------------------------- ellipsoid


def _ellipsoid_quadrature(a, b, c, mass, order, C=None, n=24):
    """∫ x'^l y'^m z'^n dm over the ellipsoid by tensor-product Gauss quadrature (x' = C x).

    x = (a r sinθ cosφ, b r sinθ sinφ, c r cosθ), dV = abc r² dr d(cosθ) dφ: Gauss-Legendre in r and
    cosθ, trapezoid in φ. The integrand is polynomial in r, cosθ, and a trigonometric polynomial in φ,
    so n = 24 nodes integrate every monomial of order <= 8 exactly (up to round-off)."""
    xr, wr = np.polynomial.legendre.leggauss(n)
    r, wr = 0.5 * (xr + 1.0), 0.5 * wr
    u, wu = np.polynomial.legendre.leggauss(n)
    phi = 2 * np.pi * np.arange(2 * n) / (2 * n)
    wphi = np.full(2 * n, 2 * np.pi / (2 * n))
    R, U, P = np.meshgrid(r, u, phi, indexing="ij")
    W = (wr[:, None, None] * wu[None, :, None] * wphi[None, None, :]) * R ** 2
    s = np.sqrt(1 - U ** 2)
    X = np.stack([a * R * s * np.cos(P), b * R * s * np.sin(P), c * R * U]).reshape(3, -1)
    if C is not None:
        X = C @ X
    W = W.reshape(-1) * mass / (4.0 / 3.0 * np.pi)  # dm = rho abc dV', rho abc = M / (4π/3)
    T = np.zeros((order + 1,) * 3)
    for l in range(order + 1):
        for m in range(order + 1 - l):
            for k in range(order + 1 - l - m):
                T[l, m, k] = np.sum(W * X[0] ** l * X[1] ** m * X[2] ** k)
    return T


def test_ellipsoid_closed_form_low_orders_and_quadrature():
    a, b, c, M = 103.0, 79.0, 66.0, 5.0e9
    T = ellipsoid_integrals(a, b, c, M, 8)
    # note §D.3 low-order forms; 1e-14: only exp/lgamma round-off
    assert T[0, 0, 0] == pytest.approx(M, rel=1e-14)
    assert T[2, 0, 0] == pytest.approx(M * a ** 2 / 5, rel=1e-14)
    assert T[0, 0, 2] == pytest.approx(M * c ** 2 / 5, rel=1e-14)
    assert T[4, 0, 0] == pytest.approx(3 * M * a ** 4 / 35, rel=1e-14)
    assert T[2, 2, 0] == pytest.approx(M * a ** 2 * b ** 2 / 35, rel=1e-14)
    # odd entries vanish identically
    for l in range(9):
        for m in range(9 - l):
            for n in range(9 - l - m):
                if l % 2 or m % 2 or n % 2:
                    assert T[l, m, n] == 0.0
    # independent tensor-product quadrature, all orders to 8 (exact quadrature: round-off only)
    _per_order_close(T, _ellipsoid_quadrature(a, b, c, M, 8), 8, 1e-12, length=a)


def test_sphere_radial_moments():
    """Uniform sphere: ∫ r² dm = 3MR²/5, ∫ r⁴ dm = 3MR⁴/7 (elementary radial integrals)."""
    R, M = 2.0, 3.0
    T = ellipsoid_integrals(R, R, R, M, 4)
    r2 = T[2, 0, 0] + T[0, 2, 0] + T[0, 0, 2]
    r4 = T[4, 0, 0] + T[0, 4, 0] + T[0, 0, 4] + 2 * (T[2, 2, 0] + T[2, 0, 2] + T[0, 2, 2])
    assert r2 == pytest.approx(3 * M * R ** 2 / 5, rel=1e-14)
    assert r4 == pytest.approx(3 * M * R ** 4 / 7, rel=1e-14)


def test_ellipsoid_mesh_converges_at_four_per_level():
    """Inscribed icosphere meshes: error of every order-2/4 integral falls ~4x per level (ecosystem §5)."""
    a, b, c, rho = 103.0, 79.0, 66.0, 1.0
    M = rho * 4.0 / 3.0 * np.pi * a * b * c
    exact = ellipsoid_integrals(a, b, c, M, 4)
    keys = [(0, 0, 0), (2, 0, 0), (0, 2, 0), (0, 0, 2), (4, 0, 0), (2, 2, 0), (0, 2, 2), (0, 0, 4)]
    errs = []
    for level in (2, 3, 4, 5):
        e = ellipsoid_mesh(a, b, c, level)
        T = polyhedron_integrals(e.vertices, e.faces, rho, 4)
        errs.append([T[k] / exact[k] - 1.0 for k in keys])
        assert all(T[k] < exact[k] for k in keys), "inscribed mesh must underestimate every even moment"
    errs = np.abs(np.array(errs))
    ratios = errs[:-1] / errs[1:]
    # second-order (in facet size h ~ 2^-level) chordal error: ratio -> 4 (measured 3.86-3.996; level
    # 1->2 is pre-asymptotic at 3.5 and excluded); the last ratio must be within 1% of 4
    assert np.all((ratios > 3.8) & (ratios < 4.2)), ratios
    assert np.all(np.abs(ratios[-1] - 4.0) < 0.04), ratios[-1]
    # level 5: ecosystem §5 table gives dV/V = 5.4e-4, dIxx/Ixx = 9.0e-4 (measured 5.4e-4, 9.0e-4, 1.26e-3
    # for the order-4 entries)
    assert errs[-1][0] == pytest.approx(5.4e-4, rel=0.02) and errs[-1][1] == pytest.approx(9.0e-4, rel=0.02)


def test_second_order_against_trimesh_mass_properties():
    """Volume, centre of mass and inertia tensor vs trimesh (independent implementation)."""
    e = ellipsoid_mesh(103.0, 79.0, 66.0, 3)
    C = _random_rotation(3)
    V = e.vertices @ C.T + np.array([30.0, -12.0, 7.0])
    T = polyhedron_integrals(V, e.faces, 1.0, 2)
    mp = trimesh.Trimesh(V, e.faces, process=False).mass_properties
    assert T[0, 0, 0] == pytest.approx(mp.volume, rel=1e-12)  # both exact: round-off only
    np.testing.assert_allclose(center_of_mass(T), mp.center_mass, rtol=0, atol=1e-10)  # [m], 1e-12 L
    J = inertia_tensor(shift_integrals(T, center_of_mass(T), 2))
    np.testing.assert_allclose(J, mp.inertia, rtol=0, atol=1e-10 * np.abs(mp.inertia).max())


# ------------------------------------------------------------------------------------ rotation


@pytest.fixture(scope="module")
def lumpy():
    """An asymmetric body off its centre of mass: every integral up to order 8 is non-zero."""
    p = didymos_like_primary(radius_eq=1.0, n_vertices=200, triaxiality=0.1)
    V = p.vertices + np.array([0.3, -0.2, 0.15])
    return V, p.faces


@pytest.mark.parametrize("order", [0, 1, 2, 4, 6, 8])
def test_rotation_equals_integrals_of_rotated_mesh(lumpy, order):
    """rotate_integrals(T, C) == integrals of the mesh whose vertices were rotated by C (exact identity)."""
    V, F = lumpy
    C = _random_rotation(10 + order)
    T = polyhedron_integrals(V, F, 1.7, order)
    direct = polyhedron_integrals(V @ C.T, F, 1.7, order)
    _per_order_close(rotate_integrals(T, C, order), direct, order, 1e-12)  # round-off only


def test_rotation_of_ellipsoid_against_quadrature_in_rotated_frame():
    a, b, c, M = 3.0, 2.0, 1.2, 2.0
    C = _random_rotation(7)
    T = ellipsoid_integrals(a, b, c, M, 6)
    _per_order_close(rotate_integrals(T, C, 6), _ellipsoid_quadrature(a, b, c, M, 6, C=C), 6, 1e-12, length=a)


def test_rotation_composition_identity_and_invariants(lumpy):
    V, F = lumpy
    order = 6
    T = polyhedron_integrals(V, F, 1.0, order)
    C1, C2 = _random_rotation(1), _random_rotation(2)
    two_step = rotate_integrals(rotate_integrals(T, C2, order), C1, order)
    _per_order_close(two_step, rotate_integrals(T, C1 @ C2, order), order, 1e-12)
    np.testing.assert_allclose(rotate_integrals(T, np.eye(3), order), T, rtol=1e-15, atol=0)
    Tr = rotate_integrals(T, C1, order)
    # rotation invariants: mass, ∫|x|² dm, ∫|x|⁴ dm
    assert Tr[0, 0, 0] == pytest.approx(T[0, 0, 0], rel=1e-15)

    def r2(X):
        return X[2, 0, 0] + X[0, 2, 0] + X[0, 0, 2]

    def r4(X):
        return X[4, 0, 0] + X[0, 4, 0] + X[0, 0, 4] + 2 * (X[2, 2, 0] + X[2, 0, 2] + X[0, 2, 2])

    assert r2(Tr) == pytest.approx(r2(T), rel=1e-13)
    assert r4(Tr) == pytest.approx(r4(T), rel=1e-13)
    # the inertia tensor transforms as a tensor: I' = C I C^T
    np.testing.assert_allclose(inertia_tensor(Tr), C1 @ inertia_tensor(T) @ C1.T,
                               atol=1e-13 * np.abs(inertia_tensor(T)).max())
    # a 90° rotation about z permutes indices exactly: x' = -y, y' = x  ->  T'[l,m,n] = (-1)^l T[m,l,n]
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    Tz = rotate_integrals(T, Rz, order)
    for l in range(order + 1):
        for m in range(order + 1 - l):
            for n in range(order + 1 - l - m):
                assert Tz[l, m, n] == pytest.approx((-1) ** l * T[m, l, n], rel=1e-14, abs=1e-15)


def test_rotation_preserves_order(lumpy):
    """Rotation mixes integrals of the same total order only; truncation above `order` is exact."""
    V, F = lumpy
    T = polyhedron_integrals(V, F, 1.0, 6)
    C = _random_rotation(5)
    only3 = np.zeros_like(T)
    for l in range(4):
        for m in range(4 - l):
            only3[l, m, 3 - l - m] = T[l, m, 3 - l - m]
    R3 = rotate_integrals(only3, C, 6)
    full = rotate_integrals(T, C, 6)
    for l in range(7):
        for m in range(7 - l):
            for n in range(7 - l - m):
                if l + m + n == 3:
                    assert R3[l, m, n] == pytest.approx(full[l, m, n], rel=1e-13, abs=1e-16)
                else:
                    assert R3[l, m, n] == 0.0
    # rotating at order 4 from an order-6 set equals the order-4 block of the order-6 result
    R4 = rotate_integrals(T, C, 4)
    assert R4.shape == (5, 5, 5)
    k = np.arange(5)
    low = (k[:, None, None] + k[None, :, None] + k[None, None, :]) <= 4
    np.testing.assert_allclose(R4[low], full[:5, :5, :5][low], rtol=1e-14, atol=1e-16)
    assert np.all(R4[~low] == 0.0)


def test_rotation_tables_size():
    for order in range(7):
        exp, coef, index = rotation_tables(order)
        assert coef.shape[0] == n_integrals(order) == math.comb(order + 3, 3)
        # multinomial coefficients sum to 3^k over the monomials of degree k: (1+1+1)^k
        for k in range(order + 1):
            assert coef[exp.sum(axis=1) == k].sum() == 3 ** k
        for i, e in enumerate(exp):
            assert index[tuple(e)] == i
    assert n_integrals(4) == 35  # note §D.1


@numba.njit(cache=True)
def _rotate_twice_in_numba(T, C, mono_exp, mono_coef, terms):
    tmp = np.empty_like(T)
    out = np.empty_like(T)
    rotate_integrals_kernel(T, C, mono_exp, mono_coef, terms, tmp)
    rotate_integrals_kernel(tmp, C.T.copy(), mono_exp, mono_coef, terms, out)
    return out


def test_rotation_kernel_callable_from_numba(lumpy):
    V, F = lumpy
    T = polyhedron_integrals(V, F, 1.0, 4)
    C = _random_rotation(9)
    back = _rotate_twice_in_numba(T, C, *rotation_tables(4))
    _per_order_close(back, T, 4, 1e-13)  # C^T C = I up to round-off


# ------------------------------------------------------------------------------- shift, helpers


def test_shift_equals_recomputed_shifted_mesh(lumpy):
    V, F = lumpy
    order = 6
    off = np.array([0.7, -1.1, 0.4])
    T = polyhedron_integrals(V, F, 2.0, order)
    _per_order_close(shift_integrals(T, off, order), polyhedron_integrals(V - off, F, 2.0, order), order, 1e-12)
    # to the centre of mass: first moments vanish, mass unchanged
    Tc = shift_integrals(T, center_of_mass(T), order)
    assert np.max(np.abs([Tc[1, 0, 0], Tc[0, 1, 0], Tc[0, 0, 1]])) < 1e-14 * Tc[0, 0, 0]
    assert Tc[0, 0, 0] == T[0, 0, 0]
    # shifting back restores T
    _per_order_close(shift_integrals(Tc, -center_of_mass(T), order), T, order, 1e-12)


def test_low_order_helpers_cube():
    V, F = _unit_cube()
    T = polyhedron_integrals(V, F, 3.0, 2)
    assert mass_from_integrals(T) == pytest.approx(3.0, rel=1e-14)
    np.testing.assert_allclose(inertia_tensor(T), 3.0 / 6.0 * np.eye(3), atol=1e-15)  # M a²/6 per axis
    np.testing.assert_allclose(center_of_mass(T), 0.0, atol=1e-15)


def test_bad_arguments_fail_fast():
    V, F = _unit_cube()
    with pytest.raises(IntegralsError, match="order"):
        polyhedron_integrals(V, F, 1.0, -1)
    with pytest.raises(IntegralsError, match="density"):
        polyhedron_integrals(V, F, 0.0, 2)
    with pytest.raises(IntegralsError, match="faces"):
        polyhedron_integrals(V, F.astype(float), 1.0, 2)
    with pytest.raises(IntegralsError, match="order"):
        rotate_integrals(np.zeros((3, 3, 3)), np.eye(3), 4)
    with pytest.raises(IntegralsError, match="C must"):
        rotate_integrals(np.zeros((3, 3, 3)), np.eye(2), 2)
    with pytest.raises(IntegralsError, match="offset"):
        shift_integrals(np.zeros((3, 3, 3)), [1.0, 2.0], 2)
    with pytest.raises(IntegralsError, match="a must"):
        ellipsoid_integrals(-1.0, 1.0, 1.0, 1.0, 2)
