"""Inertia integrals of homogeneous bodies (note §D.1-§D.4).

Array convention (DESIGN.md, note §D.1)::

    T[l, m, n] = ∫ x**l * y**m * z**n dm        [kg m^(l+m+n)]

stored as a dense float64 array of shape ``(N+1, N+1, N+1)`` for truncation order ``N``; entries with
``l + m + n > N`` are zero. The integrals are mass weighted and **not** normalised by the mass (GUBAS
convention, note §D.1). Coordinates are those of the frame in which the vertices / semiaxes are given
(for the mutual potential: the body principal frame, origin at the centre of mass).

Contents
--------
ellipsoid_integrals
    Closed form for a homogeneous ellipsoid in its principal frame (note §D.3), any order.
polyhedron_integrals
    Signed tetrahedral decomposition from the origin (note §D.2), exact for any closed, consistently
    outward-oriented triangulated surface (star-shaped or not).
rotate_integrals, rotation_tables, rotate_integrals_kernel
    Re-expression of an integral set along rotated axes (note §D.4).
shift_integrals
    Moments about another point (note §D.2, "shift first").
mass_from_integrals, center_of_mass, inertia_tensor
    Low-order quantities read from ``T`` (note §D.1).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba
import numpy as np

__all__ = [
    "IntegralsError",
    "ellipsoid_integrals",
    "polyhedron_integrals",
    "polyhedron_integrals_kernel",
    "rotation_tables",
    "rotate_integrals",
    "rotate_integrals_kernel",
    "shift_integrals",
    "shift_integrals_kernel",
    "mass_from_integrals",
    "center_of_mass",
    "inertia_tensor",
    "n_integrals",
]


class IntegralsError(ValueError):
    """Invalid argument to an inertia-integral function (the message names the argument)."""


# ----------------------------------------------------------------------------------------------
# argument checks (Python layer only)
# ----------------------------------------------------------------------------------------------

def _check_order(order) -> int:
    if isinstance(order, (bool, np.bool_)) or not isinstance(order, (int, np.integer)):
        raise IntegralsError(f"order must be a non-negative integer, got {order!r}")
    order = int(order)
    if order < 0:
        raise IntegralsError(f"order must be >= 0, got {order}")
    return order


def _check_T(T, order: int, name: str = "T") -> np.ndarray:
    # always a fresh writable C-contiguous copy: read-only inputs would compile a second numba
    # specialisation of every kernel
    T = np.array(T, dtype=np.float64, order="C", copy=True)
    if T.ndim != 3 or T.shape[0] != T.shape[1] or T.shape[1] != T.shape[2]:
        raise IntegralsError(f"{name} must be a cubic (N+1, N+1, N+1) array, got shape {T.shape}")
    if T.shape[0] < order + 1:
        raise IntegralsError(
            f"{name} has order {T.shape[0] - 1} but order {order} was requested")
    if not np.all(np.isfinite(T)):
        raise IntegralsError(f"{name} contains non-finite values")
    return T


def _check_positive(value, name: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise IntegralsError(f"{name} must be finite and > 0, got {value!r}")
    return value


def n_integrals(order: int) -> int:
    """Number of independent integrals with ``l+m+n <= order``: ``C(order+3, 3)`` (35 for order 4)."""
    order = _check_order(order)
    return math.comb(order + 3, 3)


# ----------------------------------------------------------------------------------------------
# ellipsoid (note §D.3)
# ----------------------------------------------------------------------------------------------

def ellipsoid_integrals(a: float, b: float, c: float, mass: float, order: int) -> np.ndarray:
    """Inertia integrals of a homogeneous ellipsoid in its principal frame (note §D.3).

    .. math::
        T^{2p,2q,2s} = M a^{2p} b^{2q} c^{2s} \\frac{3}{4\\pi}
        \\frac{\\Gamma(p+\\tfrac12)\\Gamma(q+\\tfrac12)\\Gamma(s+\\tfrac12)}{\\Gamma(p+q+s+\\tfrac52)},

    derived from the unit-ball integral of even monomials; every entry with an odd index vanishes by
    symmetry. Low orders: ``T200 = M a^2/5``, ``T400 = 3 M a^4/35``, ``T220 = M a^2 b^2/35``.

    Parameters
    ----------
    a, b, c : float
        Semiaxes along the body x, y, z axes [m] (any ordering is accepted).
    mass : float
        Total mass [kg].
    order : int
        Truncation order N >= 0 (any order; Gamma functions are evaluated in log form).

    Returns
    -------
    ndarray, shape (N+1, N+1, N+1)
        ``T[l, m, n]`` [kg m^(l+m+n)], body principal frame, about the centre.
    """
    a = _check_positive(a, "a")
    b = _check_positive(b, "b")
    c = _check_positive(c, "c")
    mass = _check_positive(mass, "mass")
    order = _check_order(order)
    T = np.zeros((order + 1,) * 3)
    lg_half = [math.lgamma(p + 0.5) for p in range(order // 2 + 1)]
    log_norm = math.log(3.0 / (4.0 * math.pi))
    for p in range(order // 2 + 1):
        for q in range((order - 2 * p) // 2 + 1):
            for s in range((order - 2 * p - 2 * q) // 2 + 1):
                logv = (log_norm + lg_half[p] + lg_half[q] + lg_half[s]
                        - math.lgamma(p + q + s + 2.5))
                T[2 * p, 2 * q, 2 * s] = (mass * a ** (2 * p) * b ** (2 * q) * c ** (2 * s)
                                          * math.exp(logv))
    return T


# ----------------------------------------------------------------------------------------------
# polyhedron (note §D.2)
# ----------------------------------------------------------------------------------------------

@numba.njit(cache=True)
def polyhedron_integrals_kernel(vertices, faces, order, out):
    """Volume integrals ``∫ x^l y^m z^n dV`` of a closed triangulated surface (unit density).

    Signed tetrahedral decomposition from the origin (note §D.2; Hou et al. 2017). For a facet with
    vertices v1, v2, v3 (rows) and ``D = det[v1; v2; v3]`` (signed, outward facets), the tetrahedron
    (0, v1, v2, v3) is mapped from the unit simplex by ``x = u1 v1 + u2 v2 + u3 v3`` and

        ∫_tet x^l y^m z^n dV = D Σ_{p,q,s} c_{pqs} Q(p, q, s),   Q = p! q! s! / (p+q+s+3)!,

    where ``c_{pqs}`` is the coefficient of ``u1^p u2^q u3^s`` in ``x(u)^l y(u)^m z(u)^n``. The
    coefficients are built recursively, ``x^l y^m z^n = x * x^(l-1) y^m z^n`` (multiplication by a
    linear form in u), which is algebraically the multinomial sum of note §D.2 without the
    combinatorial redundancy. Contributions of facets that face the origin are negative (D < 0), which
    makes the sum exact for non-star-shaped bodies.

    Parameters
    ----------
    vertices : float64 (n, 3) [m];  faces : int64 (m, 3), outward counter-clockwise;
    order : int;  out : float64 (order+1,)*3, overwritten with the unit-density integrals [m^(3+l+m+n)].
    """
    N = order
    # Dirichlet integral table Q(p,q,s) = p! q! s! / (p+q+s+3)!
    fact = np.ones(N + 4)
    for i in range(1, N + 4):
        fact[i] = fact[i - 1] * i
    Q = np.zeros((N + 1, N + 1, N + 1))
    for p in range(N + 1):
        for q in range(N + 1 - p):
            for s in range(N + 1 - p - q):
                Q[p, q, s] = fact[p] * fact[q] * fact[s] / fact[p + q + s + 3]
    # P[l, m, n, p, q]: coefficient of u1^p u2^q u3^(k-p-q) in x^l y^m z^n, k = l+m+n
    P = np.zeros((N + 1, N + 1, N + 1, N + 1, N + 1))
    P[0, 0, 0, 0, 0] = 1.0
    for l in range(N + 1):
        for m in range(N + 1):
            for n in range(N + 1):
                out[l, m, n] = 0.0
    for f in range(faces.shape[0]):
        i0 = faces[f, 0]
        i1 = faces[f, 1]
        i2 = faces[f, 2]
        x1, y1, z1 = vertices[i0, 0], vertices[i0, 1], vertices[i0, 2]
        x2, y2, z2 = vertices[i1, 0], vertices[i1, 1], vertices[i1, 2]
        x3, y3, z3 = vertices[i2, 0], vertices[i2, 1], vertices[i2, 2]
        D = (x1 * (y2 * z3 - z2 * y3) - y1 * (x2 * z3 - z2 * x3) + z1 * (x2 * y3 - y2 * x3))
        out[0, 0, 0] += D * Q[0, 0, 0]
        for k in range(1, N + 1):
            for l in range(k, -1, -1):
                for m in range(k - l, -1, -1):
                    n = k - l - m
                    # predecessor and the linear form (a1 u1 + a2 u2 + a3 u3) it is multiplied by
                    if l > 0:
                        pl, pm, pn = l - 1, m, n
                        a1, a2, a3 = x1, x2, x3
                    elif m > 0:
                        pl, pm, pn = l, m - 1, n
                        a1, a2, a3 = y1, y2, y3
                    else:
                        pl, pm, pn = l, m, n - 1
                        a1, a2, a3 = z1, z2, z3
                    for p in range(k + 1):
                        for q in range(k + 1 - p):
                            P[l, m, n, p, q] = 0.0
                    for p in range(k):
                        for q in range(k - p):
                            cval = P[pl, pm, pn, p, q]
                            P[l, m, n, p + 1, q] += a1 * cval
                            P[l, m, n, p, q + 1] += a2 * cval
                            P[l, m, n, p, q] += a3 * cval
                    acc = 0.0
                    for p in range(k + 1):
                        for q in range(k + 1 - p):
                            acc += P[l, m, n, p, q] * Q[p, q, k - p - q]
                    out[l, m, n] += D * acc


def polyhedron_integrals(vertices, faces, density: float, order: int) -> np.ndarray:
    """Inertia integrals of a homogeneous closed polyhedron (note §D.2, signed tetrahedra).

    ``T[l,m,n] = density * Σ_facets ∫_tet(0, v1, v2, v3) x^l y^m z^n dV`` with the signed determinant
    ``D = det[v1; v2; v3]``. Exact (to round-off) for any closed, consistently outward-oriented
    triangulated surface, including bodies that are not star-shaped about the origin; GUBAS uses
    ``|D|``, which is correct only for star-shaped bodies (note §D.2, §I item 10).

    The moments are about the origin of the vertex coordinates and along its axes; to get the body
    integrals of DESIGN.md, pass vertices in the principal frame about the centre of mass (see
    :func:`polyhedra.mesh.to_principal_frame`) or use :func:`shift_integrals` / :func:`rotate_integrals`.
    The mesh itself is not validated here (see :func:`polyhedra.mesh.validate`).

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
        Vertex positions [m], in the frame in which the integrals are wanted.
    faces : array_like of int, shape (m, 3)
        Vertex indices of each triangle, counter-clockwise seen from outside.
    density : float
        Uniform density [kg m^-3] (> 0).
    order : int
        Truncation order N >= 0 (tested to 8; cost grows like N^5 per facet).

    Returns
    -------
    ndarray, shape (N+1, N+1, N+1)
        ``T[l, m, n]`` [kg m^(l+m+n)]; zero where ``l+m+n > N``.
    """
    order = _check_order(order)
    density = _check_positive(density, "density")
    V = np.array(vertices, dtype=np.float64, order="C", copy=True)  # writable: one numba specialisation
    F = np.asarray(faces)
    if V.ndim != 2 or V.shape[1] != 3:
        raise IntegralsError(f"vertices must have shape (n, 3), got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3:
        raise IntegralsError(f"faces must have shape (m, 3), got {F.shape}")
    if F.size and not np.issubdtype(F.dtype, np.integer):
        raise IntegralsError(f"faces must be integer vertex indices, got dtype {F.dtype}")
    F = np.array(F, dtype=np.int64, order="C", copy=True)
    if F.size and (F.min() < 0 or F.max() >= V.shape[0]):
        raise IntegralsError("faces reference vertex indices outside [0, n_vertices)")
    if not np.all(np.isfinite(V)):
        raise IntegralsError("vertices contain non-finite values")
    out = np.zeros((order + 1,) * 3)
    polyhedron_integrals_kernel(V, F, order, out)
    out *= density
    return out


# ----------------------------------------------------------------------------------------------
# rotation (note §D.4)
# ----------------------------------------------------------------------------------------------

@lru_cache(maxsize=None)
def _rotation_tables_cached(order: int):
    # monomials e = (e0, e1, e2), |e| <= order, sorted by degree (so the monomials of degree <= d are the
    # first C(d+3, 3) entries), with multinomial coefficient |e|! / (e0! e1! e2!) and an index lookup
    exps = []
    for k in range(order + 1):
        for e0 in range(k, -1, -1):
            for e1 in range(k - e0, -1, -1):
                exps.append((e0, e1, k - e0 - e1))
    mono_exp = np.array(exps, dtype=np.int64).reshape(-1, 3)
    mono_coef = np.array([math.factorial(sum(e)) / (math.factorial(e[0]) * math.factorial(e[1])
                                                    * math.factorial(e[2])) for e in exps])
    mono_index = np.full((order + 1,) * 3, -1, dtype=np.int64)
    for i, e in enumerate(exps):
        mono_index[e] = i
    return mono_exp, mono_coef, mono_index


def rotation_tables(order: int):
    """Index/coefficient tables for :func:`rotate_integrals_kernel` at truncation order ``order``.

    Returns
    -------
    mono_exp : int64 (K, 3)
        Exponents ``(e1, e2, e3)`` of every monomial with ``|e| <= order``, sorted by degree;
        ``K = C(order+3, 3)``.
    mono_coef : float64 (K,)
        Multinomial coefficients ``|e|! / (e1! e2! e3!)``.
    mono_index : int64 (order+1,)*3
        Position of monomial ``(e1, e2, e3)`` in ``mono_exp`` (-1 where ``|e| > order``).

    The arrays are cached per order and shared between callers: do not modify them.
    """
    return _rotation_tables_cached(_check_order(order))


@numba.njit(cache=True)
def rotate_integrals_kernel(T, C, mono_exp, mono_coef, mono_index, out):
    """Integrals along rotated axes, ``x' = C x`` (note §D.4; Hou et al. 2017), compiled kernel.

    .. math::
        T'^{lmn} = \\sum_{|\\alpha|=l,|\\beta|=m,|\\gamma|=n}
        \\binom{l}{\\alpha}\\binom{m}{\\beta}\\binom{n}{\\gamma}
        \\prod_j C_{1j}^{\\alpha_j} C_{2j}^{\\beta_j} C_{3j}^{\\gamma_j}\\,
        T^{\\alpha+\\beta+\\gamma},

    i.e. ``T'^{lmn} = ∫ (C_1·x)^l (C_2·x)^m (C_3·x)^n dm`` with ``C_i`` the rows of ``C``. For the
    mutual potential ``C`` maps body-B components to A components (``C = R(QA)^T R(QB)``), giving T_B'.

    The triple multinomial sum is evaluated in three nested stages (the same sum, factored):
    ``S1[l; β] = ∫ (C_1·x)^l x^β dm``, ``S2[l, m; γ] = ∫ (C_1·x)^l (C_2·x)^m x^γ dm``, ``T'[l,m,n]``,
    each stage expanding one factor with the multinomial theorem; ~700 multiply-adds at order 4 for a
    dense ``T``. Stages 1 and 2 are written as scatters from their sources (``T[s]`` goes to every
    ``S1[|a|, s - a]`` with ``a <= s``; ``S1[l, q]`` to every ``S2[l, |b|, q - b]`` with ``b <= q``) so
    that zero sources are skipped: for a centrally symmetric body (ellipsoid: only even-even-even
    entries) this halves the work.

    Parameters
    ----------
    T : float64 (>= N+1,)*3     source integrals (only entries with l+m+n <= N are read)
    C : float64 (3, 3)          maps source-frame components to target-frame components
    mono_exp, mono_coef, mono_index   tables from :func:`rotation_tables` (N)
    out : float64 (N+1,)*3      result; entries with l+m+n > N are set to zero
    """
    N = out.shape[0] - 1
    K = mono_exp.shape[0]
    # powers of the entries of C
    pw = np.empty((3, 3, N + 1))
    for i in range(3):
        for j in range(3):
            pw[i, j, 0] = 1.0
            for e in range(1, N + 1):
                pw[i, j, e] = pw[i, j, e - 1] * C[i, j]
    # R[i, k] = multinomial(e_k) * prod_j C[i, j]^e_kj  (multinomial expansion of (C_i . x)^|e_k|)
    R = np.empty((3, K))
    for k in range(K):
        e0 = mono_exp[k, 0]
        e1 = mono_exp[k, 1]
        e2 = mono_exp[k, 2]
        ck = mono_coef[k]
        for i in range(3):
            R[i, k] = ck * pw[i, 0, e0] * pw[i, 1, e1] * pw[i, 2, e2]
    # stage 1: S1[l, b] = sum_{|a|=l} R[0,a] T[a+b],  |b| <= N-l  (scatter from the non-zero T[s])
    S1 = np.zeros((N + 1, K))
    for s in range(K):
        s0 = mono_exp[s, 0]
        s1 = mono_exp[s, 1]
        s2 = mono_exp[s, 2]
        ts = T[s0, s1, s2]
        if ts == 0.0:
            continue
        for a0 in range(s0 + 1):
            for a1 in range(s1 + 1):
                for a2 in range(s2 + 1):
                    S1[a0 + a1 + a2, mono_index[s0 - a0, s1 - a1, s2 - a2]] += (
                        R[0, mono_index[a0, a1, a2]] * ts)
    # stage 2: S2[l, m, g] = sum_{|b|=m} R[1,b] S1[l, b+g],  |g| <= N-l-m  (scatter from S1 != 0)
    S2 = np.zeros((N + 1, N + 1, K))
    for l in range(N + 1):
        for q in range((N - l + 1) * (N - l + 2) * (N - l + 3) // 6):
            v = S1[l, q]
            if v == 0.0:
                continue
            q0 = mono_exp[q, 0]
            q1 = mono_exp[q, 1]
            q2 = mono_exp[q, 2]
            for b0 in range(q0 + 1):
                for b1 in range(q1 + 1):
                    for b2 in range(q2 + 1):
                        S2[l, b0 + b1 + b2, mono_index[q0 - b0, q1 - b1, q2 - b2]] += (
                            R[1, mono_index[b0, b1, b2]] * v)
    # stage 3: T'[l, m, n] = sum_{|g|=n} R[2,g] S2[l, m, g]
    for l in range(N + 1):
        for m in range(N + 1):
            for n in range(N + 1):
                if l + m + n <= N:
                    acc = 0.0
                    for g in range(n * (n + 1) * (n + 2) // 6, (n + 1) * (n + 2) * (n + 3) // 6):
                        acc += R[2, g] * S2[l, m, g]
                    out[l, m, n] = acc
                else:
                    out[l, m, n] = 0.0


def rotate_integrals(T, C, order: int) -> np.ndarray:
    """Inertia integrals expressed along rotated axes (note §D.4).

    Parameters
    ----------
    T : array_like (>= order+1,)*3
        Integrals in the source frame [kg m^(l+m+n)].
    C : array_like (3, 3)
        Direction-cosine matrix mapping source-frame components to target-frame components,
        ``x_target = C x_source`` (for T_B' in the A frame: ``C = R(QA)^T R(QB)``). The identity holds
        for any linear map; a proper rotation is expected for physical integral sets.
    order : int
        Truncation order N; rotation mixes integrals of the same total order only, so the result
        is exact to order N.

    Returns
    -------
    ndarray (N+1,)*3
        Integrals along the target axes (same origin).

    Notes
    -----
    Performance-critical callers (right-hand side of the hifi model) should call
    :func:`rotate_integrals_kernel` directly with the tables of :func:`rotation_tables`.
    """
    order = _check_order(order)
    T = _check_T(T, order)
    C = np.array(C, dtype=np.float64, order="C", copy=True)
    if C.shape != (3, 3) or not np.all(np.isfinite(C)):
        raise IntegralsError(f"C must be a finite 3x3 matrix, got shape {C.shape}")
    mono_exp, mono_coef, mono_index = _rotation_tables_cached(order)
    out = np.empty((order + 1,) * 3)
    rotate_integrals_kernel(T, C, mono_exp, mono_coef, mono_index, out)
    return out


# ----------------------------------------------------------------------------------------------
# shift (note §D.2)
# ----------------------------------------------------------------------------------------------

@numba.njit(cache=True)
def shift_integrals_kernel(T, offset, out):
    """Moments about the point ``offset``: ``out[l,m,n] = ∫ (x-ox)^l (y-oy)^m (z-oz)^n dm``.

    ``= Σ_{i<=l, j<=m, k<=n} C(l,i) C(m,j) C(n,k) (-ox)^(l-i) (-oy)^(m-j) (-oz)^(n-k) T[i,j,k]``
    (note §D.2). Only lower-or-equal orders enter, so the result is exact to order N = out.shape[0]-1.
    """
    N = out.shape[0] - 1
    binom = np.zeros((N + 1, N + 1))
    for n in range(N + 1):
        binom[n, 0] = 1.0
        for k in range(1, n + 1):
            binom[n, k] = binom[n - 1, k - 1] + (binom[n - 1, k] if k < n else 0.0)
    pw = np.empty((3, N + 1))
    for d in range(3):
        pw[d, 0] = 1.0
        for e in range(1, N + 1):
            pw[d, e] = pw[d, e - 1] * (-offset[d])
    for l in range(N + 1):
        for m in range(N + 1):
            for n in range(N + 1):
                acc = 0.0
                if l + m + n <= N:
                    for i in range(l + 1):
                        for j in range(m + 1):
                            for k in range(n + 1):
                                acc += (binom[l, i] * binom[m, j] * binom[n, k] * pw[0, l - i]
                                        * pw[1, m - j] * pw[2, n - k] * T[i, j, k])
                out[l, m, n] = acc


def shift_integrals(T, offset, order: int) -> np.ndarray:
    """Inertia integrals about a new origin (note §D.2, binomial shift).

    Parameters
    ----------
    T : array_like (>= order+1,)*3
        Integrals about the current origin [kg m^(l+m+n)].
    offset : array_like (3,)
        Position of the new origin in the current frame [m]. The result is
        ``∫ (x - offset)^l ... dm``; ``offset = center_of_mass(T)`` moves to the centre of mass.
    order : int
        Truncation order N of the result (exact: only orders <= N of ``T`` are used).

    Returns
    -------
    ndarray (N+1,)*3
    """
    order = _check_order(order)
    T = _check_T(T, order)
    offset = np.array(offset, dtype=np.float64, order="C", copy=True)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise IntegralsError(f"offset must be a finite 3-vector, got {offset!r}")
    out = np.empty((order + 1,) * 3)
    shift_integrals_kernel(T, offset, out)
    return out


# ----------------------------------------------------------------------------------------------
# low-order quantities (note §D.1)
# ----------------------------------------------------------------------------------------------

def mass_from_integrals(T) -> float:
    """Mass ``M = T[0,0,0]`` [kg] (note §D.1)."""
    T = _check_T(T, 0)
    return float(T[0, 0, 0])


def center_of_mass(T) -> np.ndarray:
    """Centre of mass ``(T100, T010, T001) / T000`` [m], in the frame of ``T`` (order >= 1)."""
    T = _check_T(T, 1)
    if T[0, 0, 0] <= 0.0:
        raise IntegralsError("T[0,0,0] (mass) must be > 0")
    return np.array([T[1, 0, 0], T[0, 1, 0], T[0, 0, 1]]) / T[0, 0, 0]


def inertia_tensor(T) -> np.ndarray:
    """Inertia tensor about the origin of ``T``'s frame [kg m^2] (note §D.1; order >= 2).

    ``I_xx = T020 + T002``, ``I_yy = T200 + T002``, ``I_zz = T200 + T020``, ``I_xy = -T110``,
    ``I_xz = -T101``, ``I_yz = -T011``. About the centre of mass only if ``T`` is (see
    :func:`shift_integrals`).
    """
    T = _check_T(T, 2)
    Ixx = T[0, 2, 0] + T[0, 0, 2]
    Iyy = T[2, 0, 0] + T[0, 0, 2]
    Izz = T[2, 0, 0] + T[0, 2, 0]
    Ixy = -T[1, 1, 0]
    Ixz = -T[1, 0, 1]
    Iyz = -T[0, 1, 1]
    return np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
