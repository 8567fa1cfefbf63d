"""Compiled evaluation of the truncated mutual potential with body-specific ("fused") term tables.

Same physics, conventions and outputs as :func:`mutual_potential.kernels.mutual.mutual_force_torque`
(Hou, Scheeres & Xin 2017; note §D.6–D.8), evaluated from tables that
:mod:`mutual_potential.fused` builds once for a given pair of bodies. The truncated potential is
split exactly into three parts (note §D.6, table terms ``coef x e-monomial x T_A[i_A] x T_B'[i_B]``):

* **pure-A** terms (``i_B = 000``, B enters only through its mass): ``T_A`` and ``M_B`` are folded
  into one coefficient per ``(n, e-exponents)``; a polynomial in ``e_A = R_A / R`` with constant
  coefficients (no rotation);
* **pure-B** terms (``i_A = 000``): for fixed ``n`` their sum is
  ``M_A int_B |rho|^n P_n(-e . rho_hat) dm``, invariant under a common rotation of ``e`` and of B, so
  it is evaluated in **B's frame** with ``e_B = C^T e_A`` and the *unrotated* ``T_B`` folded into the
  coefficients: the rotation of B's integrals is fused into the contraction (no rotation at all);
* **mixed** terms (both indices of degree >= 2): ``T_A`` folded in, grouped by ``(n, e-exponents)``;
  only these need ``T_B' = rotate(T_B, C)`` (note §D.4), and only at their degrees (degree 2 at
  order 4). The rotation runs as a precomputed sparse program (the three stages of
  :func:`polyhedra.integrals.rotate_integrals_kernel`, with every structurally zero path removed).

Terms that vanish because an integral is exactly zero (an ellipsoid's odd moments, a sphere's
moments above degree 0, both bodies' first moments about their centres of mass) are not in the
tables. Outputs (A components): ``V`` (J), ``dV/dR_A`` (N), torques on B and on A (N m) with
``delta V = -M . delta theta``.

Gradient of each part, with its own unit vector ``e`` (frame of the part; note §D.7)::

    dV/dR = -(G/R) [ -S e + g - e (e . g) ],  S = sum (n+1) u,  g = sum grad_e u  (u = term / R^{n+1})

Torques: pure-B part ``M_B = R_A x dV_B/dR_A`` (rotating B by ``delta theta`` moves ``R_B = C^T R_A``
by ``-C^T (delta theta x R_A)``), pure-A part none on B; mixed part the rotational-generator form of
note §D.8 ``M_B = G sum_i W[i] dT'^i/dtheta`` with ``W = -dV/dT'/G``; ``M_A = R_A x dV/dR_A - M_B``.

The tables are two flat arrays ``fi`` (int64) and ``ff`` (float64) produced by
:func:`mutual_potential.fused.build_fused_tables` (header layout ``H_*`` below; the module documents
every block). Inputs, outputs and scratch share one float64 array ``ws`` (layout ``W_*``): few arrays
cross the call boundary, because every array argument of a non-inlined numba function costs a
reference-count round trip per call (~10 ns each on the development machine, measured). Only numpy,
numba and math are imported (DESIGN.md layering rule for ``kernels/``).
"""

import math

import numba

# header of fi (entries are counts or offsets into fi / ff)
H_N = 0          # truncation order N
H_DROT = 1       # highest degree of T_B' needed by the mixed terms; -1 if none
H_KR = 2         # rotation monomials (degree <= H_DROT)
H_NT = 3         # T_B' slots (every entry of the needed degrees)
H_NRB = 4        # rotation buffer: T_B' slots + stage-1 and stage-2 slots
H_WORK = 5       # length of ws required
H_KA = 6         # pure-A terms; exps (n, a, b, c) at fi[H_PA_EXP], coefficients at ff[H_PA_COEF]
H_PA_EXP = 7
H_KB = 8         # pure-B terms (e in B components)
H_PB_EXP = 9
H_NG = 10        # mixed groups: exps (n, a, b, c) at fi[H_MG_EXP], starts (NG+1) at fi[H_MG_START]
H_MG_EXP = 11
H_MG_START = 12
H_KM = 13        # mixed terms: T' slot at fi[H_MT_SLOT], coefficient at ff[H_MT_COEF]
H_MT_SLOT = 14
H_NJ = 15        # torque program: W slot fi[H_TQ_SLOT], 6 neighbour slots fi[H_TQ_NB], 6 multipliers ff[H_TQ_MUL]
H_TQ_SLOT = 16
H_TQ_NB = 17
H_N1 = 18        # stage-1 rotation ops (buffer slot, factor index, T_B value index) at fi[H_OP1]
H_OP1 = 19
H_N23 = 20       # stage-2/3 ops (buffer slot, factor index, buffer slot) at fi[H_OP23]
H_OP23 = 21
H_RMONO = 22     # rotation monomial exponents (KR, 3)
H_PA_COEF = 23   # offsets into ff
H_PB_COEF = 24
H_MT_COEF = 25
H_TQ_MUL = 26
H_TBV = 27       # exactly non-zero T_B entries read by stage 1
H_RCOEF = 28     # multinomial coefficients of the rotation monomials
N_HEADER = 29

# layout of ws
W_C = 0          # 0..8: C (B -> A components), row-major (input)
W_RA = 9         # 9..11: R_A [m] (input)
W_DVDR = 12      # 12..14: dV/dR_A [N] (output)
W_MB = 15        # 15..17: torque on B [N m], A components (output)
W_MA = 18        # 18..20: torque on A [N m], A components (output)
W_SCRATCH = 21   # kernel scratch from here


@numba.njit(cache=True, inline="always")
def _fill_powers(ex, ey, ez, N, ws, off):
    """px, py, pz [N+1] and dpx, dpy, dpz [N+1] (``dpx[p] = p ex^(p-1)``) from ``off``."""
    n1 = N + 1
    ws[off] = 1.0
    ws[off + n1] = 1.0
    ws[off + 2 * n1] = 1.0
    ws[off + 3 * n1] = 0.0
    ws[off + 4 * n1] = 0.0
    ws[off + 5 * n1] = 0.0
    for p in range(1, n1):
        ws[off + 3 * n1 + p] = p * ws[off + p - 1]
        ws[off + 4 * n1 + p] = p * ws[off + n1 + p - 1]
        ws[off + 5 * n1 + p] = p * ws[off + 2 * n1 + p - 1]
        ws[off + p] = ws[off + p - 1] * ex
        ws[off + n1 + p] = ws[off + n1 + p - 1] * ey
        ws[off + 2 * n1 + p] = ws[off + 2 * n1 + p - 1] * ez


@numba.njit(cache=True, inline="always")
def _poly(fi, ff, K, oe, oc, N, ws, off, ri):
    """Constant-coefficient part: (U, S, gx, gy, gz) of ``sum_t c_t e^abc / R^(n+1)``."""
    n1 = N + 1
    U = 0.0
    S = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for t in range(K):
        q = oe + 4 * t
        n = fi[q]
        a = fi[q + 1]
        b = fi[q + 2]
        c = fi[q + 3]
        w = ff[oc + t] * ws[ri + n + 1]
        xa = ws[off + a]
        yb = ws[off + n1 + b]
        zc = ws[off + 2 * n1 + c]
        yz = yb * zc
        u = w * xa * yz
        U += u
        S += (n + 1) * u
        gx += w * ws[off + 3 * n1 + a] * yz
        gy += w * xa * ws[off + 4 * n1 + b] * zc
        gz += w * xa * yb * ws[off + 5 * n1 + c]
    return U, S, gx, gy, gz


@numba.njit(cache=True)
def fused_force_torque(fi, ff, ws, G):
    """Truncated potential ``V_N`` (J), ``dV/dR_A`` (N), torques on B and A (N m), A components.

    Parameters
    ----------
    fi, ff : int64[:], float64[:]
        ``FusedTables.fi`` / ``.ff`` (:mod:`mutual_potential.fused`).
    ws : float64[>= FusedTables.work_size]
        In: ``C`` (B -> A components, row-major) at ``W_C``, ``R_A`` (m, B's centre relative to A's,
        A components) at ``W_RA``. Out: ``dV/dR_A`` (N; force on B is ``-dV/dR``) at ``W_DVDR``, torque
        on B at ``W_MB``, torque on A at ``W_MA`` (N m, A components). Scratch beyond ``W_SCRATCH``.
    G : float
        Gravitational constant (m^3 kg^-1 s^-2).

    Returns
    -------
    float
        ``V_N`` (J), negative.
    """
    N = fi[H_N]
    if ws.shape[0] < fi[H_WORK]:
        raise ValueError("fused mutual potential: ws too short (use FusedTables.work_size)")
    n1 = N + 1
    rx = ws[W_RA]
    ry = ws[W_RA + 1]
    rz = ws[W_RA + 2]
    R = math.sqrt(rx * rx + ry * ry + rz * rz)
    if not (R > 0.0):
        raise ValueError("mutual potential: |R| must be positive and finite")
    ex = rx / R
    ey = ry / R
    ez = rz / R
    c00 = ws[W_C]
    c01 = ws[W_C + 1]
    c02 = ws[W_C + 2]
    c10 = ws[W_C + 3]
    c11 = ws[W_C + 4]
    c12 = ws[W_C + 5]
    c20 = ws[W_C + 6]
    c21 = ws[W_C + 7]
    c22 = ws[W_C + 8]
    # e in B components: e_B = C^T e_A
    bx = c00 * ex + c10 * ey + c20 * ez
    by = c01 * ex + c11 * ey + c21 * ez
    bz = c02 * ex + c12 * ey + c22 * ez
    offA = W_SCRATCH
    offB = offA + 6 * n1
    ri = offB + 6 * n1
    _fill_powers(ex, ey, ez, N, ws, offA)
    _fill_powers(bx, by, bz, N, ws, offB)
    rinv = 1.0 / R
    ws[ri] = 1.0
    for k in range(1, n1 + 1):
        ws[ri + k] = ws[ri + k - 1] * rinv

    # pure-A part (A frame) and pure-B part (B frame), constant coefficients
    U, S, gx, gy, gz = _poly(fi, ff, fi[H_KA], fi[H_PA_EXP], fi[H_PA_COEF], N, ws, offA, ri)
    UB, SB, gxb, gyb, gzb = _poly(fi, ff, fi[H_KB], fi[H_PB_EXP], fi[H_PB_COEF], N, ws, offB, ri)

    # mixed part: T_B' at the needed degrees by the sparse rotation program
    mxm = 0.0
    mym = 0.0
    mzm = 0.0
    dR = fi[H_DROT]
    if dR >= 0:
        KR = fi[H_KR]
        nT = fi[H_NT]
        nRB = fi[H_NRB]
        pw = ri + n1 + 1                 # powers of the entries of C: 9 (dR+1)
        rf = pw + 9 * (dR + 1)           # R_i[alpha] = multinomial * prod_j C_ij^alpha_j: 3 KR
        rb = rf + 3 * KR                 # rotation buffer: T' slots, S1, S2
        wv = rb + nRB                    # W[slot] = -dV/dT' / G: nT
        d1 = dR + 1
        for ij in range(9):
            o = pw + ij * d1
            ws[o] = 1.0
            cij = ws[W_C + ij]
            for e in range(1, d1):
                ws[o + e] = ws[o + e - 1] * cij
        om = fi[H_RMONO]
        oc = fi[H_RCOEF]
        for k in range(KR):
            e0 = fi[om + 3 * k]
            e1 = fi[om + 3 * k + 1]
            e2 = fi[om + 3 * k + 2]
            ck = ff[oc + k]
            for i in range(3):
                o = pw + 3 * i * d1
                ws[rf + i * KR + k] = ck * ws[o + e0] * ws[o + d1 + e1] * ws[o + 2 * d1 + e2]
        for q in range(nRB + nT):
            ws[rb + q] = 0.0
        o1 = fi[H_OP1]
        otb = fi[H_TBV]
        for q in range(fi[H_N1]):
            p = o1 + 3 * q
            ws[rb + fi[p]] += ws[rf + fi[p + 1]] * ff[otb + fi[p + 2]]
        o2 = fi[H_OP23]
        for q in range(fi[H_N23]):
            p = o2 + 3 * q
            ws[rb + fi[p]] += ws[rf + fi[p + 1]] * ws[rb + fi[p + 2]]
        # grouped by (n, e-exponents): s_g = sum c T'[slot], W[slot] += c e^abc / R^(n+1)
        og = fi[H_MG_EXP]
        ost = fi[H_MG_START]
        osl = fi[H_MT_SLOT]
        ocf = fi[H_MT_COEF]
        for g in range(fi[H_NG]):
            n = fi[og + 4 * g]
            a = fi[og + 4 * g + 1]
            b = fi[og + 4 * g + 2]
            c = fi[og + 4 * g + 3]
            f = ws[ri + n + 1]
            xa = ws[offA + a]
            yb = ws[offA + n1 + b]
            zc = ws[offA + 2 * n1 + c]
            yz = yb * zc
            em = f * xa * yz
            s = 0.0
            for t in range(fi[ost + g], fi[ost + g + 1]):
                sl = fi[osl + t]
                ct = ff[ocf + t]
                s += ct * ws[rb + sl]
                ws[wv + sl] += ct * em
            u = em * s
            fs = f * s
            U += u
            S += (n + 1) * u
            gx += fs * ws[offA + 3 * n1 + a] * yz
            gy += fs * xa * ws[offA + 4 * n1 + b] * zc
            gz += fs * xa * yb * ws[offA + 5 * n1 + c]
        # rotational generator: dT'^{lmn}/dtheta from the same-degree neighbours (note §D.8)
        ots = fi[H_TQ_SLOT]
        otn = fi[H_TQ_NB]
        otm = fi[H_TQ_MUL]
        for j in range(fi[H_NJ]):
            w = ws[wv + fi[ots + j]]
            p = otn + 6 * j
            m = otm + 6 * j
            tx = ff[m] * ws[rb + fi[p]] + ff[m + 1] * ws[rb + fi[p + 1]]
            ty = ff[m + 2] * ws[rb + fi[p + 2]] + ff[m + 3] * ws[rb + fi[p + 3]]
            tz = ff[m + 4] * ws[rb + fi[p + 4]] + ff[m + 5] * ws[rb + fi[p + 5]]
            mxm += w * tx
            mym += w * ty
            mzm += w * tz

    f = -G / R
    # A-frame parts (pure-A + mixed)
    eg = ex * gx + ey * gy + ez * gz
    dax = f * (-S * ex + gx - ex * eg)
    day = f * (-S * ey + gy - ey * eg)
    daz = f * (-S * ez + gz - ez * eg)
    # pure-B part in B components, then to A: dV/dR_A = C dV/dR_B
    egb = bx * gxb + by * gyb + bz * gzb
    dbx = f * (-SB * bx + gxb - bx * egb)
    dby = f * (-SB * by + gyb - by * egb)
    dbz = f * (-SB * bz + gzb - bz * egb)
    pbx = c00 * dbx + c01 * dby + c02 * dbz
    pby = c10 * dbx + c11 * dby + c12 * dbz
    pbz = c20 * dbx + c21 * dby + c22 * dbz
    dx = dax + pbx
    dy = day + pby
    dz = daz + pbz
    ws[W_DVDR] = dx
    ws[W_DVDR + 1] = dy
    ws[W_DVDR + 2] = dz
    # torque on B: pure-B part R_A x dV_B/dR_A, mixed part G sum W dT'/dtheta
    mbx = ry * pbz - rz * pby + G * mxm
    mby = rz * pbx - rx * pbz + G * mym
    mbz = rx * pby - ry * pbx + G * mzm
    ws[W_MB] = mbx
    ws[W_MB + 1] = mby
    ws[W_MB + 2] = mbz
    # M_A = R x dV/dR - M_B
    ws[W_MA] = ry * dz - rz * dy - mbx
    ws[W_MA + 1] = rz * dx - rx * dz - mby
    ws[W_MA + 2] = rx * dy - ry * dx - mbz
    return -G * (U + UB)
