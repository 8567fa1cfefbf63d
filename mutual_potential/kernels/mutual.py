"""Compiled evaluation of the truncated mutual potential of Hou, Scheeres & Xin (2017).

Everything here is expressed in the **primary's body frame A**:

* ``R_A`` (m): position of B's centre of mass relative to A's, A components;
* ``TA``: primary's inertia integrals ``T_A[l,m,n] = int x^l y^m z^n dm`` (kg m^(l+m+n)), A axes
  (note §D.1);
* ``TBp``: secondary's integrals rotated into A axes, ``T_B' = rotate(T_B, C)`` with ``C`` mapping B
  components to A components (note §D.4).

Both integral arrays have shape ``(N+1, N+1, N+1)`` (``N`` = table order, C-contiguous) and are read
through flat indices.  The term table ``(coef, packed)`` comes from
:func:`mutual_potential.expansion.build_tables` and is sorted by degree (the kernels read ``N`` from
its last row).

Conventions: ``V`` is the potential **energy** (negative, J); the force on B is ``-dV/dR`` (N); the
torques (N m) are the physical torques on each body about its centre of mass, with
``delta V = -M . delta theta`` for an infinitesimal rotation ``delta theta`` of that body (note §0).

Only numpy, numba and math are imported (DESIGN.md layering rule for ``kernels/``).
"""

import math

import numba


@numba.njit(cache=True)
def _check_shapes(TA, TBp, coef, packed, work):
    """Validate array shapes against the table; return the table order N."""
    K = coef.shape[0]
    if K == 0 or packed.shape[0] != K or packed.shape[1] != 6:
        raise ValueError("mutual potential: term table must be coef[K] and packed[K, 6]")
    N = packed[K - 1, 0]
    n1 = N + 1
    if TA.shape[0] != n1 or TA.shape[1] != n1 or TA.shape[2] != n1:
        raise ValueError("mutual potential: TA must have shape (N+1, N+1, N+1) of the table order")
    if TBp.shape[0] != n1 or TBp.shape[1] != n1 or TBp.shape[2] != n1:
        raise ValueError("mutual potential: TBp must have shape (N+1, N+1, N+1) of the table order")
    if work.shape[0] < n1 * n1 * n1 + 7 * n1 + 1:
        raise ValueError("mutual potential: work array too short (use tables.work_size)")
    return N


@numba.njit(cache=True)
def _layout(off, n1):
    """Starts of the tables in ``work`` (after the ``off`` = (N+1)^3 accumulator, ``n1`` = N+1):
    px, py, pz (e-powers), dpx, dpy, dpz (their derivatives), rinv (R^-k); see :func:`_powers`."""
    return off, off + n1, off + 2 * n1, off + 3 * n1, off + 4 * n1, off + 5 * n1, off + 6 * n1


@numba.njit(cache=True)
def _powers(R_A, N, work, off):
    """Fill e-power tables and 1/R^k; return (R, ex, ey, ez).

    Layout from ``off``: px[N+1], py[N+1], pz[N+1], dpx[N+1], dpy[N+1], dpz[N+1], rinv[N+2],
    where ``dpx[p] = p ex^(p-1)`` (0 for p = 0) and ``rinv[k] = R^-k``.
    """
    R = math.sqrt(R_A[0] * R_A[0] + R_A[1] * R_A[1] + R_A[2] * R_A[2])
    if not (R > 0.0):
        raise ValueError("mutual potential: |R| must be positive and finite")
    ex = R_A[0] / R
    ey = R_A[1] / R
    ez = R_A[2] / R
    n1 = N + 1
    px, py, pz, dx, dy, dz, ri = _layout(off, n1)
    work[px] = 1.0
    work[py] = 1.0
    work[pz] = 1.0
    work[dx] = 0.0
    work[dy] = 0.0
    work[dz] = 0.0
    for p in range(1, n1):
        work[dx + p] = p * work[px + p - 1]
        work[dy + p] = p * work[py + p - 1]
        work[dz + p] = p * work[pz + p - 1]
        work[px + p] = work[px + p - 1] * ex
        work[py + p] = work[py + p - 1] * ey
        work[pz + p] = work[pz + p - 1] * ez
    rinv = 1.0 / R
    work[ri] = 1.0
    for k in range(1, n1 + 1):
        work[ri + k] = work[ri + k - 1] * rinv
    return R, ex, ey, ez


@numba.njit(cache=True)
def mutual_potential(R_A, TA, TBp, G, coef, packed, work):
    """Truncated mutual potential energy ``V_N`` (note §D.6).

    ``V_N = -G sum_{n=0}^{N} U~_n(e) / R^{n+1}`` with ``U~_n`` the table sum.

    Parameters
    ----------
    R_A : float64[3]
        Position of B's centre of mass relative to A's, A components (m).
    TA, TBp : float64[N+1, N+1, N+1], C-contiguous
        Inertia integrals of A and of B along A's axes (kg m^k), at the table order ``N``.
    G : float
        Gravitational constant (m^3 kg^-1 s^-2).
    coef, packed : arrays
        Term table (``ExpansionTables.args``): ``coef[K]`` and ``packed[K, 6]`` =
        ``(n, e_x exponent, e_y exponent, e_z exponent, flat A index, flat B index)``, flat
        indices ``(l (N+1) + m)(N+1) + n``.
    work : float64[>= ExpansionTables.work_size]
        Scratch (overwritten).

    Returns
    -------
    float
        ``V_N`` (J), negative.
    """
    K = coef.shape[0]
    N = _check_shapes(TA, TBp, coef, packed, work)
    n1 = N + 1
    off = n1 * n1 * n1
    _powers(R_A, N, work, off)
    ta = TA.reshape(off)
    tb = TBp.reshape(off)
    px, py, pz, _, _, _, ri = _layout(off, n1)
    V = 0.0
    for t in range(K):
        em = work[px + packed[t, 1]] * work[py + packed[t, 2]] * work[pz + packed[t, 3]]
        V += coef[t] * work[ri + packed[t, 0] + 1] * em * ta[packed[t, 4]] * tb[packed[t, 5]]
    return -G * V


@numba.njit(cache=True)
def mutual_force_torque(R_A, TA, TBp, G, coef, packed, out_dVdR, out_MB, out_MA, work):
    """Truncated potential, its gradient and both torques in one pass (note §D.6–D.8).

    Gradient (note §D.7), with ``e = R/R`` and ``grad_e`` differentiating the e-monomials as if
    the components were independent::

        dV/dR = -G sum_n [ -(n+1) e U~_n / R^{n+2} + (1 - e e^T) grad_e U~_n / R^{n+2} ]

    Torque on B (note §D.8, rotational-generator form): ``V`` is linear in each ``T_B'`` entry, so
    ``dV/dT'^{lmn}`` is accumulated in the same pass, and under ``delta x = delta theta x x``::

        dT'^{lmn}/dtheta_x = n T'^{l,m+1,n-1} - m T'^{l,m-1,n+1}
        dT'^{lmn}/dtheta_y = l T'^{l-1,m,n+1} - n T'^{l+1,m,n-1}
        dT'^{lmn}/dtheta_z = m T'^{l+1,m-1,n} - l T'^{l-1,m+1,n}
        M_B = - sum_{lmn} dV/dT'^{lmn} dT'^{lmn}/dtheta

    Torque on A from total angular-momentum conservation: ``M_A = R x dV/dR - M_B``.

    Parameters
    ----------
    R_A, TA, TBp, G, coef, packed :
        As in :func:`mutual_potential` (m; kg m^k; m^3 kg^-1 s^-2; the term table).
    out_dVdR : float64[3]
        Output: ``dV/dR`` (N), A components.  The force on B is ``-out_dVdR``.
    out_MB, out_MA : float64[3]
        Output: torques on B and on A about their centres of mass (N m), A components.
    work : float64[>= ExpansionTables.work_size]
        Scratch (overwritten); on return ``work[:(N+1)**3]`` holds ``dV/dT_B'`` flattened with
        stride ``N+1`` (J per integral unit).

    Returns
    -------
    float
        ``V_N`` (J).
    """
    K = coef.shape[0]
    N = _check_shapes(TA, TBp, coef, packed, work)
    n1 = N + 1
    off = n1 * n1 * n1
    R, ex, ey, ez = _powers(R_A, N, work, off)
    ta = TA.reshape(off)
    tb = TBp.reshape(off)
    px, py, pz, dx, dy, dz, ri = _layout(off, n1)
    for q in range(off):
        work[q] = 0.0

    V = 0.0
    S = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for t in range(K):
        n = packed[t, 0]
        a = packed[t, 1]
        b = packed[t, 2]
        c = packed[t, 3]
        jb = packed[t, 5]
        wa = coef[t] * work[ri + n + 1] * ta[packed[t, 4]]
        xa = work[px + a]
        yb = work[py + b]
        zc = work[pz + c]
        yz = yb * zc
        em = xa * yz
        work[jb] += wa * em
        u = wa * tb[jb]
        ue = u * em
        V += ue
        S += (n + 1) * ue
        gx += u * work[dx + a] * yz
        gy += u * xa * work[dy + b] * zc
        gz += u * xa * yb * work[dz + c]

    # dV/dR = -(G/R) [ -S e + g - e (e.g) ]
    eg = ex * gx + ey * gy + ez * gz
    f = -G / R
    out_dVdR[0] = f * (-S * ex + gx - ex * eg)
    out_dVdR[1] = f * (-S * ey + gy - ey * eg)
    out_dVdR[2] = f * (-S * ez + gz - ez * eg)

    # M_B = -sum dV/dT' dT'/dtheta, with dV/dT' = -G * accumulated
    mx = 0.0
    my = 0.0
    mz = 0.0
    for l in range(n1):
        for m in range(n1 - l):
            for k in range(n1 - l - m):
                w = work[(l * n1 + m) * n1 + k]
                if w == 0.0:
                    continue
                tx = 0.0
                ty = 0.0
                tz = 0.0
                if k > 0:
                    tx += k * TBp[l, m + 1, k - 1]
                    ty -= k * TBp[l + 1, m, k - 1]
                if m > 0:
                    tx -= m * TBp[l, m - 1, k + 1]
                    tz += m * TBp[l + 1, m - 1, k]
                if l > 0:
                    ty += l * TBp[l - 1, m, k + 1]
                    tz -= l * TBp[l - 1, m + 1, k]
                mx += w * tx
                my += w * ty
                mz += w * tz
    # dV/dT' = -G w  =>  M_B = +G sum w dT'/dtheta
    for q in range(off):
        work[q] *= -G
    out_MB[0] = G * mx
    out_MB[1] = G * my
    out_MB[2] = G * mz

    # M_A = R x dV/dR - M_B
    out_MA[0] = R_A[1] * out_dVdR[2] - R_A[2] * out_dVdR[1] - out_MB[0]
    out_MA[1] = R_A[2] * out_dVdR[0] - R_A[0] * out_dVdR[2] - out_MB[1]
    out_MA[2] = R_A[0] * out_dVdR[1] - R_A[1] * out_dVdR[0] - out_MB[2]
    return -G * V
