"""Exact gravity of homogeneous bodies, for independent checks of the mutual-potential expansion.

Sign convention (both functions): the *positive* gravitational potential

    U(p) = G ∫ dm / |x - p|        [m^2 s^-2],   U > 0,

so the acceleration of a test particle is ``g = +∇U`` and the potential energy of a point mass ``m`` is
``-m U``. Away from the body ``U -> G M / r``. Poisson: ``∇²U = -4π G ρ`` inside, ``0`` outside.

* :func:`polyhedron_potential` — Werner & Scheeres (1997), closed form with edge and face terms.
* :func:`ellipsoid_potential` — homogeneous triaxial ellipsoid, exterior (and interior) closed form with
  Carlson's symmetric elliptic integrals.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.special import elliprd, elliprf

from .mesh import validate

__all__ = [
    "GravityError",
    "polyhedron_gravity_data",
    "polyhedron_field_kernel",
    "polyhedron_potential",
    "polyhedron_laplacian",
    "ellipsoid_potential",
    "ellipsoid_exterior_potential",
    "confocal_lambda",
]


class GravityError(ValueError):
    """Invalid argument to a gravity function (the message names the argument)."""


def _points(points) -> tuple[np.ndarray, bool]:
    P = np.asarray(points, dtype=np.float64)
    single = P.ndim == 1
    P = np.array(np.atleast_2d(P), dtype=np.float64, order="C", copy=True)
    if P.ndim != 2 or P.shape[1] != 3:
        raise GravityError(f"points must have shape (3,) or (n, 3), got {np.shape(points)}")
    if not np.all(np.isfinite(P)):
        raise GravityError("points contain non-finite values")
    return P, single


def _positive(v, name):
    v = float(v)
    if not (math.isfinite(v) and v > 0.0):
        raise GravityError(f"{name} must be finite and > 0, got {v!r}")
    return v


# ----------------------------------------------------------------------------------------------
# polyhedron (Werner & Scheeres 1997)
# ----------------------------------------------------------------------------------------------

def polyhedron_gravity_data(vertices, faces):
    """Per-edge and per-face geometry of Werner & Scheeres (1997) for a validated closed mesh.

    Returns
    -------
    V : float64 (n, 3)          vertices [m]
    F : int64 (m, 3)            faces (outward, CCW)
    face_normals : float64 (m, 3)   outward unit normals n_f
    edges : int64 (e, 2)        undirected edges (vertex indices)
    edge_dyads : float64 (e, 3, 3)  E_e = n_A n_e^A^T + n_B n_e^B^T, with n_e^f the unit edge normal in the
                                    plane of face f pointing out of f (``n_e^f = (v_j - v_i) x n_f / |v_j - v_i|``
                                    for the CCW edge i -> j of f)
    """
    validate(vertices, faces, check_intersections=False)
    V = np.array(vertices, dtype=np.float64, order="C", copy=True)
    F = np.array(faces, dtype=np.int64, order="C", copy=True)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    # half-edges i -> j of every face
    hi = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    hj = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    hf = np.concatenate([np.arange(len(F))] * 3)
    ev = V[hj] - V[hi]
    ne = np.cross(ev, n[hf])
    ne /= np.linalg.norm(ne, axis=1)[:, None]
    keys = np.sort(np.column_stack([hi, hj]), axis=1)
    edges, inv = np.unique(keys, axis=0, return_inverse=True)
    dyads = np.zeros((len(edges), 3, 3))
    np.add.at(dyads, inv.reshape(-1), n[hf][:, :, None] * ne[:, None, :])
    return V, F, np.ascontiguousarray(n), np.ascontiguousarray(edges), dyads


@numba.njit(cache=True, inline="always")
def _rel(V, i, px, py, pz):
    """Vertex ``i`` of ``V`` relative to the point (px, py, pz) [m], as three floats."""
    return V[i, 0] - px, V[i, 1] - py, V[i, 2] - pz


@numba.njit(cache=True)
def polyhedron_field_kernel(points, V, F, face_normals, edges, edge_dyads, G_rho, U, g, lap):
    """Werner & Scheeres (1997) potential, attraction and Laplacian at each field point.

    With ``r_e``, ``r_f`` the vectors from the field point to a vertex of edge e / face f,
    ``L_e = ln((r_1 + r_2 + e)/(r_1 + r_2 - e))`` (r_1, r_2 distances to the edge end points, e its
    length), ``ω_f`` the signed solid angle of face f seen from the point, ``F_f = n_f n_f^T``:

        U   =  ½Gρ Σ_e r_e·E_e·r_e L_e − ½Gρ Σ_f r_f·F_f·r_f ω_f
        ∇U  = −Gρ Σ_e E_e r_e L_e      +  Gρ Σ_f F_f r_f ω_f
        ∇²U = −Gρ Σ_f ω_f

    (WS97 Eqs. 10, 15, 16 with the solid angle of their Eq. 27 written as atan2). Invalid on the
    surface itself (L_e diverges on an edge).
    """
    for p in range(points.shape[0]):
        px = points[p, 0]
        py = points[p, 1]
        pz = points[p, 2]
        ue = gex = gey = gez = 0.0
        for e in range(edges.shape[0]):
            i, j = edges[e, 0], edges[e, 1]
            rx, ry, rz = _rel(V, i, px, py, pz)
            sx, sy, sz = _rel(V, j, px, py, pz)
            r1 = math.sqrt(rx * rx + ry * ry + rz * rz)
            r2 = math.sqrt(sx * sx + sy * sy + sz * sz)
            dx, dy, dz = _rel(V, j, V[i, 0], V[i, 1], V[i, 2])
            le = math.sqrt(dx * dx + dy * dy + dz * dz)
            L = math.log((r1 + r2 + le) / (r1 + r2 - le))
            E = edge_dyads[e]
            ex = E[0, 0] * rx + E[0, 1] * ry + E[0, 2] * rz
            ey = E[1, 0] * rx + E[1, 1] * ry + E[1, 2] * rz
            ez = E[2, 0] * rx + E[2, 1] * ry + E[2, 2] * rz
            ue += (rx * ex + ry * ey + rz * ez) * L
            gex += ex * L
            gey += ey * L
            gez += ez * L
        uf = gfx = gfy = gfz = wsum = 0.0
        for f in range(F.shape[0]):
            a, b, c = F[f, 0], F[f, 1], F[f, 2]
            ax, ay, az = _rel(V, a, px, py, pz)
            bx, by, bz = _rel(V, b, px, py, pz)
            cx, cy, cz = _rel(V, c, px, py, pz)
            ra = math.sqrt(ax * ax + ay * ay + az * az)
            rb = math.sqrt(bx * bx + by * by + bz * bz)
            rc = math.sqrt(cx * cx + cy * cy + cz * cz)
            trip = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
            den = (ra * rb * rc + ra * (bx * cx + by * cy + bz * cz) + rb * (cx * ax + cy * ay + cz * az)
                   + rc * (ax * bx + ay * by + az * bz))
            w = 2.0 * math.atan2(trip, den)
            nx = face_normals[f, 0]
            ny = face_normals[f, 1]
            nz = face_normals[f, 2]
            nr = nx * ax + ny * ay + nz * az
            uf += nr * nr * w
            gfx += nx * nr * w
            gfy += ny * nr * w
            gfz += nz * nr * w
            wsum += w
        U[p] = 0.5 * G_rho * (ue - uf)
        g[p, 0] = G_rho * (-gex + gfx)
        g[p, 1] = G_rho * (-gey + gfy)
        g[p, 2] = G_rho * (-gez + gfz)
        lap[p] = -G_rho * wsum


def _polyhedron_field(vertices, faces, density, G, points):
    density = _positive(density, "density")
    G = _positive(G, "G")
    P, single = _points(points)
    V, F, n, edges, dyads = polyhedron_gravity_data(vertices, faces)
    U = np.empty(P.shape[0])
    g = np.empty((P.shape[0], 3))
    lap = np.empty(P.shape[0])
    polyhedron_field_kernel(P, V, F, n, edges, dyads, G * density, U, g, lap)
    return U, g, lap, single


def polyhedron_potential(vertices, faces, density: float, G: float, points):
    """Exact potential and attraction of a homogeneous polyhedron (Werner & Scheeres 1997).

    Positive convention ``U = G ∫ dm/|x - p|`` (module docstring); valid inside and outside, not on the
    surface. Cost O((n_edges + n_faces) * n_points). Far from the body the edge and face sums cancel:
    the relative round-off grows like ``eps (r/L)^3`` (L = body size; ~3e-9 at r = 400 L), so beyond
    ~100 L use the point-mass/expansion form instead.

    Parameters
    ----------
    vertices : array_like (n, 3)
        Vertex positions [m] (any frame; ``points`` in the same frame).
    faces : array_like of int (m, 3)
        Closed, outward CCW triangles (validated).
    density : float
        Uniform density [kg m^-3].
    G : float
        Gravitational constant [m^3 kg^-1 s^-2].
    points : array_like (3,) or (k, 3)
        Field points [m], same frame as ``vertices``.

    Returns
    -------
    U : float or ndarray (k,)
        Potential [m^2 s^-2] (> 0).
    g : ndarray (3,) or (k, 3)
        Attraction ``∇U`` [m s^-2] (points towards the body from outside).
    """
    U, g, _, single = _polyhedron_field(vertices, faces, density, G, points)
    if single:
        return float(U[0]), g[0]
    return U, g


def polyhedron_laplacian(vertices, faces, density: float, G: float, points):
    """``∇²U = -Gρ Σ_f ω_f`` (Werner & Scheeres 1997) [s^-2]: ``-4πGρ`` inside, ``0`` outside."""
    _, _, lap, single = _polyhedron_field(vertices, faces, density, G, points)
    return float(lap[0]) if single else lap


# ----------------------------------------------------------------------------------------------
# ellipsoid (MacMillan 1930; Chandrasekhar 1969)
# ----------------------------------------------------------------------------------------------

def confocal_lambda(a: float, b: float, c: float, points) -> np.ndarray:
    """Ellipsoidal coordinate λ >= 0 of each point: largest root of Σ x_i²/(a_i² + λ) = 1; 0 inside.

    Solved by bracketed Newton/bisection on ``f(λ) = Σ x_i²/(a_i²+λ) - 1`` (monotone decreasing for
    λ > -min a_i²) on ``[0, |x|²]``, to relative precision ~1e-15.
    """
    a = _positive(a, "a")
    b = _positive(b, "b")
    c = _positive(c, "c")
    P, _ = _points(points)
    s2 = np.array([a * a, b * b, c * c])
    x2 = P * P
    lam = np.zeros(P.shape[0])
    for k in range(P.shape[0]):
        f0 = np.sum(x2[k] / s2) - 1.0
        if f0 <= 0.0:
            continue  # inside or on the surface
        lo, hi = 0.0, float(np.sum(x2[k]))  # f(|x|²) < 0
        lm = 0.5 * (lo + hi)
        for _ in range(200):
            f = np.sum(x2[k] / (s2 + lm)) - 1.0
            if f > 0.0:
                lo = lm
            else:
                hi = lm
            df = -np.sum(x2[k] / (s2 + lm) ** 2)
            nxt = lm - f / df
            if not (lo < nxt < hi):
                nxt = 0.5 * (lo + hi)
            if abs(nxt - lm) <= 1e-15 * max(nxt, s2.max()):
                lm = nxt
                break
            lm = nxt
        lam[k] = lm
    return lam


def ellipsoid_potential(a: float, b: float, c: float, mass: float, G: float, points):
    """Potential and attraction of a homogeneous triaxial ellipsoid, exterior and interior.

    MacMillan (1930, *The Theory of the Potential*, §§ on the homogeneous ellipsoid) / Chandrasekhar
    (1969, *Ellipsoidal Figures of Equilibrium*, ch. 3):

        U(x) = (3GM/4) ∫_λ^∞ [1 - x²/(a²+u) - y²/(b²+u) - z²/(c²+u)] du / Δ(u),
        Δ(u) = sqrt((a²+u)(b²+u)(c²+u)),

    with λ the confocal coordinate of the point (``Σ x_i²/(a_i²+λ) = 1``) outside, ``λ = 0`` inside. In
    Carlson's symmetric integrals (``∫_λ^∞ du/Δ = 2 R_F(a²+λ, b²+λ, c²+λ)``,
    ``∫_λ^∞ du/((a²+u)Δ) = (2/3) R_D(b²+λ, c²+λ, a²+λ)``, cyclic):

        U   = (3GM/2) [R_F − (x² R_D(b²+λ, c²+λ, a²+λ) + y² R_D(a²+λ, c²+λ, b²+λ)
                             + z² R_D(a²+λ, b²+λ, c²+λ)) / 3],
        ∂U/∂x = −G M x R_D(b²+λ, c²+λ, a²+λ)   (cyclic; the λ-derivative term vanishes because the
                                                 integrand is zero at u = λ).

    Sphere check: ``a = b = c = R`` gives ``GM/r`` outside.

    Parameters
    ----------
    a, b, c : float
        Semiaxes along x, y, z [m].
    mass : float
        Mass [kg].
    G : float
        Gravitational constant [m^3 kg^-1 s^-2].
    points : array_like (3,) or (k, 3)
        Field points in the ellipsoid's principal frame, origin at its centre [m].

    Returns
    -------
    U : float or ndarray (k,)
        Positive potential [m^2 s^-2].
    g : ndarray (3,) or (k, 3)
        Attraction ``∇U`` [m s^-2].
    """
    a = _positive(a, "a")
    b = _positive(b, "b")
    c = _positive(c, "c")
    mass = _positive(mass, "mass")
    G = _positive(G, "G")
    P, single = _points(points)
    lam = confocal_lambda(a, b, c, P)
    A2, B2, C2 = a * a + lam, b * b + lam, c * c + lam
    RF = elliprf(A2, B2, C2)
    Dx = elliprd(B2, C2, A2)
    Dy = elliprd(A2, C2, B2)
    Dz = elliprd(A2, B2, C2)
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    GM = G * mass
    U = 1.5 * GM * (RF - (x * x * Dx + y * y * Dy + z * z * Dz) / 3.0)
    g = -GM * np.column_stack([x * Dx, y * Dy, z * Dz])
    if single:
        return float(U[0]), g[0]
    return U, g


def ellipsoid_exterior_potential(a: float, b: float, c: float, mass: float, G: float, point):
    """Exterior potential and attraction of a homogeneous ellipsoid (see :func:`ellipsoid_potential`).

    Raises :class:`GravityError` if a point lies inside the ellipsoid (``x²/a²+y²/b²+z²/c² < 1``).
    """
    a = _positive(a, "a")
    b = _positive(b, "b")
    c = _positive(c, "c")
    P, _ = _points(point)
    inside = (P[:, 0] / a) ** 2 + (P[:, 1] / b) ** 2 + (P[:, 2] / c) ** 2 < 1.0
    if inside.any():
        raise GravityError(f"point {P[np.flatnonzero(inside)[0]].tolist()} lies inside the ellipsoid")
    return ellipsoid_potential(a, b, c, mass, G, point)
