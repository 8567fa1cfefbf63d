"""Rigid, uniform-density bodies: spheres, triaxial ellipsoids and polyhedra (note §A.1, §D).

All quantities SI, body (principal) frame about the centre of mass: x = smallest moment (long axis),
z = largest moment.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np


class BodyError(ValueError):
    """Invalid body definition (the message names the field)."""


def _positive(name: str, x, error: type[Exception] = BodyError) -> float:
    """``float(x)`` if it is a finite number > 0, else ``error`` naming ``name`` (also the check of
    mutual_potential.models' specs, with their SpecError)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise error(f"{name} must be a number, got {x!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise error(f"{name} must be finite and > 0, got {x!r}")
    return v


@dataclass(frozen=True)
class Body:
    """A uniform rigid body.

    Attributes
    ----------
    kind : str
        "sphere", "ellipsoid" or "polyhedron".
    mass : float
        [kg].
    density : float
        [kg m^-3].
    inertia : tuple[float, float, float]
        Principal moments (I_x <= I_y <= I_z) about the centre of mass [kg m^2].
    radius_eq : float
        Volume-equivalent radius (3 V / 4 pi)^(1/3) [m].
    semiaxes : tuple[float, float, float] or None
        (a, b, c), a >= b >= c, along body x, y, z [m] (sphere: (R, R, R)).
    polyhedron : object or None
        The polyhedra.Polyhedron (principal frame about the COM) for kind "polyhedron".
    """

    kind: str
    mass: float
    density: float
    inertia: tuple
    radius_eq: float
    semiaxes: Optional[tuple] = None
    polyhedron: Any = None
    _integrals: dict = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    @property
    def shape_parameter(self) -> float:
        """S = (B - A) / C (Meyer+23 §3; note §A.1); (a^2 - b^2)/(a^2 + b^2) for an ellipsoid."""
        A, B, C = self.inertia
        return (B - A) / C

    @property
    def volume(self) -> float:
        """[m^3]."""
        return self.mass / self.density

    @property
    def max_extent(self) -> float:
        """Largest distance from the centre of mass to the surface [m] (collision guard)."""
        if self.semiaxes is not None:
            return float(max(self.semiaxes))
        v = np.asarray(self.polyhedron.vertices, dtype=float)
        return float(np.max(np.linalg.norm(v, axis=1)))

    def integrals(self, order: int) -> np.ndarray:
        """Mass-weighted inertia integrals T[l, m, n] = int x^l y^m z^n dm up to l+m+n <= order
        (note §D.1), shape (order+1,)*3.

        Sphere: point mass, T000 = M only — exact for a uniform sphere in the mutual potential
        (note §D.3). Ellipsoid: closed form (polyhedra.integrals.ellipsoid_integrals). Polyhedron:
        signed tetrahedra (polyhedra.integrals.polyhedron_integrals).
        """
        if int(order) != order or order < 0:
            raise BodyError(f"order must be a non-negative integer, got {order!r}")
        order = int(order)
        if self.kind == "sphere":
            T = np.zeros((order + 1,) * 3)
            T[0, 0, 0] = self.mass
            return T
        from polyhedra import integrals as _pi  # lazy: written by the polyhedra package
        if self.kind == "ellipsoid":
            a, b, c = self.semiaxes
            return _pi.ellipsoid_integrals(a, b, c, self.mass, order)
        # polyhedron: signed tetrahedra over every face, kept per order (the body is immutable; a
        # sweep re-uses one primary for every point); a copy is returned
        T = self._integrals.get(order)
        if T is None:
            p = self.polyhedron
            T = _pi.polyhedron_integrals(np.asarray(p.vertices, float), np.asarray(p.faces),
                                         self.density, order)
            self._integrals[order] = T
        return T.copy()


def sphere(radius: float, density: float) -> Body:
    """Uniform sphere: M = 4/3 pi rho R^3, I = 2/5 M R^2 (note §A.1). radius [m], density [kg m^-3]."""
    R = _positive("radius", radius)
    rho = _positive("density", density)
    M = 4.0 / 3.0 * math.pi * rho * R ** 3
    I = 0.4 * M * R * R
    return Body("sphere", M, rho, (I, I, I), R, (R, R, R), None)


def ellipsoid(a: float, b: float, c: float, density: float) -> Body:
    """Uniform triaxial ellipsoid with semiaxes a >= b >= c > 0 [m] along body x, y, z (note §A.1):
    M = 4/3 pi rho a b c, A = M (b^2 + c^2)/5, B = M (a^2 + c^2)/5, C = M (a^2 + b^2)/5."""
    a = _positive("a", a)
    b = _positive("b", b)
    c = _positive("c", c)
    rho = _positive("density", density)
    if not (a >= b >= c):
        raise BodyError(f"ellipsoid semiaxes must satisfy a >= b >= c (x = long axis), got "
                        f"a={a}, b={b}, c={c}")
    M = 4.0 / 3.0 * math.pi * rho * a * b * c
    inertia = (M * (b * b + c * c) / 5.0, M * (a * a + c * c) / 5.0, M * (a * a + b * b) / 5.0)
    return Body("ellipsoid", M, rho, inertia, (a * b * c) ** (1.0 / 3.0), (a, b, c), None)


def ellipsoid_semiaxes_from_ratios(a_over_b: float, b_over_c: float, mean_radius: float):
    """(a, b, c) [m] with a/b = alpha, b/c = beta and abc = R^3: b = R (beta/alpha)^(1/3) (note §A.1)."""
    al = _positive("a_over_b", a_over_b)
    be = _positive("b_over_c", b_over_c)
    R = _positive("mean_radius", mean_radius)
    if al < 1.0:
        raise BodyError(f"a_over_b must be >= 1, got {a_over_b!r}")
    if be < 1.0:
        raise BodyError(f"b_over_c must be >= 1, got {b_over_c!r}")
    b = R * (be / al) ** (1.0 / 3.0)
    return al * b, b, b / be


def ellipsoid_from_ratios(a_over_b: float, b_over_c: float, mean_radius: float,
                          density: float) -> Body:
    """Ellipsoid from axis ratios and the volume-equivalent ("mean") radius [m] (note §A.1;
    reproduces Meyer+23 Table 2)."""
    a, b, c = ellipsoid_semiaxes_from_ratios(a_over_b, b_over_c, mean_radius)
    return ellipsoid(a, b, c, density)


def _polyhedron_second_moments(vertices: np.ndarray, faces: np.ndarray, density: float):
    """Fallback only if polyhedra.integrals is unavailable: mass, first and second moments from signed
    tetrahedra (note §D.2 closed forms): M = rho sum D/6, int x dm = rho sum D s/24,
    int x x^T dm = rho sum D/120 (sum_k v_k v_k^T + s s^T), s = v1 + v2 + v3."""
    v1, v2, v3 = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    Dt = np.einsum("ij,ij->i", v1, np.cross(v2, v3))
    s = v1 + v2 + v3
    M = density * Dt.sum() / 6.0
    first = density * (Dt[:, None] * s).sum(axis=0) / 24.0
    S = density / 120.0 * (np.einsum("i,ij,ik->jk", Dt, v1, v1) + np.einsum("i,ij,ik->jk", Dt, v2, v2)
                           + np.einsum("i,ij,ik->jk", Dt, v3, v3) + np.einsum("i,ij,ik->jk", Dt, s, s))
    return M, first, S


def polyhedron_body(poly, density: float, *, frame_tol: float = 1e-6) -> Body:
    """Uniform polyhedron (``poly``: vertices (n,3) [m], faces (m,3) outward-oriented, already in its
    principal frame about its centre of mass). Inertia from the second-order integrals
    (I_xx = T020 + T002, etc.; note §D.1). Fails if the shape is not centred/principal to ``frame_tol``
    (relative)."""
    rho = _positive("density", density)
    try:
        V = np.asarray(poly.vertices, dtype=np.float64)
        F = np.asarray(poly.faces)
    except AttributeError:
        raise BodyError("poly must have attributes 'vertices' (n,3) and 'faces' (m,3)") from None
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise BodyError(f"poly.vertices must be (n,3) and poly.faces (m,3); got {V.shape}, {F.shape}")
    try:
        from polyhedra import integrals as _pi
        T = _pi.polyhedron_integrals(V, F, rho, 2)
        M = float(T[0, 0, 0])
        first = np.array([T[1, 0, 0], T[0, 1, 0], T[0, 0, 1]])
        S = np.array([[T[2, 0, 0], T[1, 1, 0], T[1, 0, 1]],
                      [T[1, 1, 0], T[0, 2, 0], T[0, 1, 1]],
                      [T[1, 0, 1], T[0, 1, 1], T[0, 0, 2]]])
    except ImportError:
        M, first, S = _polyhedron_second_moments(V, F.astype(np.int64), rho)
    if not M > 0.0:
        raise BodyError(f"poly has non-positive volume (faces not outward-oriented?): mass {M}")
    Lc = (M / rho) ** (1.0 / 3.0)
    if np.linalg.norm(first) / M > frame_tol * Lc:
        raise BodyError(f"poly is not centred on its centre of mass (offset {first / M} m)")
    I = np.trace(S) * np.eye(3) - S
    off = max(abs(I[0, 1]), abs(I[0, 2]), abs(I[1, 2]))
    if off > frame_tol * np.trace(I):
        raise BodyError(f"poly is not in its principal frame (products of inertia {off:.3e} kg m^2)")
    d = (float(I[0, 0]), float(I[1, 1]), float(I[2, 2]))
    if not (d[0] <= d[1] * (1 + frame_tol) and d[1] <= d[2] * (1 + frame_tol)):
        raise BodyError(f"poly principal moments must be ordered I_x <= I_y <= I_z, got {d}")
    Req = (3.0 * M / rho / (4.0 * math.pi)) ** (1.0 / 3.0)
    return Body("polyhedron", M, rho, d, Req, None, poly)
