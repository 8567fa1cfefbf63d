"""Body-specific ("fused") term tables of the truncated mutual potential (note §D.6).

:func:`build_fused_tables` turns the general merged table of :mod:`mutual_potential.expansion`
(terms ``coef x e-monomial x T_A[i_A] x T_B'[i_B]``) into the tables of
:func:`mutual_potential.kernels.mutual_fused.fused_force_torque` for one pair of bodies, once per
model build. Every step is an exact identity of the truncated series; only the order of the
floating-point sums changes (results agree with the general path to rounding, tests/test_fused.py):

1. **Pruning by exact zeros.** A term whose ``T_A`` entry is exactly zero is dropped; so is a term
   whose ``T_B'`` entry has a degree at which every ``T_B`` entry is exactly zero (rotation only mixes
   entries of one degree, note §D.4, so ``T_B'`` is then exactly zero too). For an ellipsoid, whose odd
   moments vanish by symmetry (note §D.3), this removes every odd-degree ``T_B'`` term; for a sphere
   everything above degree 0. A polyhedron's integrals have no exact zeros (beyond the first moments
   the centred table already drops), so nothing is pruned for it.
2. **Folding the constant integrals.** ``T_A`` (primary's frame) never changes, so it is multiplied
   into the coefficients and terms that then share ``(n, e-exponents, i_B)`` are summed.
3. **Pure-B terms in B's frame** (the rotation fused with the contraction). The terms with
   ``i_A = 000`` sum, at each degree n, to ``M_A int_B |rho|^n P_n(-e . rho/|rho|) dm`` (note §D.5
   with ``rho_A = 0``), which is invariant under a common rotation of ``e`` and of B; they are
   evaluated with ``e_B = C^T e`` and the *unrotated* ``T_B`` (folded into the coefficients). The
   pure-A terms (``i_B = 000``) likewise have constant coefficients ``coef T_A M_B``. Only the mixed
   terms (both bodies at degree >= 2) still need ``T_B' = rotate(T_B, C)``, and only at their degrees
   (degree 2 at order 4, degrees 2..N-2 in general).
4. **Sparse rotation program.** ``T_B'`` at those degrees is computed with the three stages of
   :func:`polyhedra.integrals.rotate_integrals_kernel` (``S1 = sum R_1 T``, ``S2 = sum R_2 S1``,
   ``T' = sum R_3 S2``), listed at set-up as (destination, factor, source) triples that skip every
   structurally zero source.

Frames as in :mod:`mutual_potential.kernels.mutual`: ``T_A`` in A's principal axes, ``T_B`` in B's,
``C`` maps B components to A components, ``R_A`` is B's centre relative to A's in A components.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from polyhedra.integrals import rotation_tables

from .expansion import ExpansionTables, build_tables
from .kernels import mutual_fused as _kf

__all__ = ["FusedTables", "build_fused_tables"]


@dataclass(frozen=True)
class FusedTables:
    """Tables of the fused kernel for one body pair at order ``order`` (module docstring).

    Attributes
    ----------
    order : int
        Truncation degree N.
    n_general : int
        Terms of the general merged table (ExpansionTables.n_terms).
    n_pure_a, n_pure_b, n_mixed, n_groups : int
        Terms of the pure-A and pure-B polynomials, mixed terms and their (n, e-exponent) groups.
    n_rotation_ops : int
        Multiply-adds of the sparse rotation program per evaluation.
    rotated_degrees : tuple of int
        Degrees of ``T_B'`` that are computed (empty when no mixed term survives).
    fi, ff : int64[:], float64[:]
        What the kernel reads, as two flat arrays (header ``kernels.mutual_fused.H_*`` at the start of
        ``fi``, every 2-D block row-major): pure-A terms ``exp[K,4] = (n, a, b, c)`` and ``coef[K]``
        (table coefficient x T_A x M_B, kg^2 m^n); pure-B terms likewise
        (coefficient x M_A x T_B, kg^2 m^n, e in B components); mixed groups ``exp[G,4]``, ``start[G+1]`` and
        per term the T' slot and coefficient (table coefficient x T_A, kg m^|i_A|); torque program over the W
        slots with neighbour slots ``[J,6]`` and multipliers ``[J,6]`` (tx+, tx-, ty+, ty-, tz+, tz-);
        rotation: stage-1 ops ``[., 3]`` (buffer slot, factor index i*KR + monomial, T_B value index),
        the exactly non-zero T_B values, stage-2/3 ops ``[., 3]`` (buffer slot, factor, buffer slot),
        monomial exponents ``[KR, 3]`` and their multinomial coefficients.
    work_size : int
        Length of the float64 array ``ws`` (inputs, outputs and scratch, ``kernels.mutual_fused.W_*``).
    """

    order: int
    n_general: int
    n_pure_a: int
    n_pure_b: int
    n_mixed: int
    n_groups: int
    n_rotation_ops: int
    rotated_degrees: tuple
    fi: np.ndarray = field(repr=False)
    ff: np.ndarray = field(repr=False)
    work_size: int

    def evaluate(self, R_A, C, G: float, ws: np.ndarray | None = None):
        """``(V, dV/dR_A, M_B, M_A)`` at separation ``R_A`` (m, A components) and attitude ``C``
        (B -> A components); convenience wrapper of the kernel (allocates; not for hot loops)."""
        ws = self.new_workspace() if ws is None else ws
        ws[_kf.W_C:_kf.W_C + 9] = np.asarray(C, dtype=np.float64).reshape(9)
        ws[_kf.W_RA:_kf.W_RA + 3] = np.asarray(R_A, dtype=np.float64)
        V = _kf.fused_force_torque(self.fi, self.ff, ws, float(G))
        return (float(V), ws[_kf.W_DVDR:_kf.W_DVDR + 3].copy(), ws[_kf.W_MB:_kf.W_MB + 3].copy(),
                ws[_kf.W_MA:_kf.W_MA + 3].copy())

    def new_workspace(self) -> np.ndarray:
        """A fresh float64 scratch array of length ``work_size``."""
        return np.zeros(self.work_size)


def _deg(i) -> int:
    return int(i[0] + i[1] + i[2])


def _rotation_program(TB: np.ndarray, degrees: list[int]):
    """Sparse staged rotation for the entries of ``T_B'`` at ``degrees`` (module docstring, step 4).

    Returns ``(slots, n_buffer, op1, tbv, op23, KR, rmono, rcoef)`` with ``slots`` mapping every
    target ``(l, m, n)`` to its buffer slot (targets first, then the intermediate S1/S2 slots)."""
    dR = max(degrees)
    mono_exp, mono_coef, mono_index = rotation_tables(dR)
    KR = int(mono_exp.shape[0])
    mono = {tuple(int(v) for v in e): k for k, e in enumerate(mono_exp)}
    slots: dict = {}
    for d in degrees:
        for e in mono_exp:
            if _deg(e) == d:
                slots[("T",) + tuple(int(v) for v in e)] = len(slots)

    def slot(key):
        if key not in slots:
            slots[key] = len(slots)
        return slots[key]

    # sources: the exactly non-zero T_B entries at the needed degrees
    tbv, op1 = [], []
    for e in mono_exp:
        s = tuple(int(v) for v in e)
        if _deg(s) not in degrees or TB[s] == 0.0:
            continue
        si = len(tbv)
        tbv.append(float(TB[s]))
        for a0 in range(s[0] + 1):
            for a1 in range(s[1] + 1):
                for a2 in range(s[2] + 1):
                    q = (s[0] - a0, s[1] - a1, s[2] - a2)
                    op1.append((slot(("S1", a0 + a1 + a2) + q), 0 * KR + mono[(a0, a1, a2)], si))
    s1 = [k for k in list(slots) if k[0] == "S1"]
    op2 = []
    for k in s1:
        l, q = k[1], k[2:]
        for b0 in range(q[0] + 1):
            for b1 in range(q[1] + 1):
                for b2 in range(q[2] + 1):
                    g = (q[0] - b0, q[1] - b1, q[2] - b2)
                    op2.append((slot(("S2", l, b0 + b1 + b2) + g), 1 * KR + mono[(b0, b1, b2)], slots[k]))
    s2 = [k for k in list(slots) if k[0] == "S2"]
    op3 = []
    for k in s2:
        l, m, g = k[1], k[2], k[3:]
        op3.append((slots[("T", l, m, _deg(g))], 2 * KR + mono[g], slots[k]))
    op23 = np.array(op2 + op3, dtype=np.int64).reshape(-1, 3)
    return (slots, len(slots), np.array(op1, dtype=np.int64).reshape(-1, 3), np.array(tbv, dtype=np.float64),
            op23, KR, np.ascontiguousarray(mono_exp[:KR], dtype=np.int64),
            np.ascontiguousarray(mono_coef[:KR], dtype=np.float64))


def _sorted_poly(d: dict):
    keys = sorted(k for k, v in d.items() if v != 0.0)
    exp = np.array(keys, dtype=np.int64).reshape(-1, 4)
    coef = np.array([d[k] for k in keys], dtype=np.float64)
    return exp, coef


def build_fused_tables(TA, TB, order: int | None = None, tables: ExpansionTables | None = None) -> FusedTables:
    """Fused tables for integrals ``TA`` (A frame) and ``TB`` (B frame) about the centres of mass.

    Parameters
    ----------
    TA, TB : float64[N+1, N+1, N+1]
        Inertia integrals (kg m^k, note §D.1), already truncated to order N (entries with
        l+m+n > N are ignored), e.g. ``MutualGravity.TA`` / ``.TB``.
    order : int, optional
        N (default: from the array shape).
    tables : ExpansionTables, optional
        The general centred table at order N (default ``build_tables(N)``).

    Returns
    -------
    FusedTables
        Cached per (order, bytes of TA and TB): repeated builds for the same bodies return the same
        object, whose arrays are shared (the kernels only read them; do not modify).
    """
    TA = np.ascontiguousarray(TA, dtype=np.float64)
    TB = np.ascontiguousarray(TB, dtype=np.float64)
    N = TA.shape[0] - 1 if order is None else int(order)
    if TA.shape != (N + 1,) * 3 or TB.shape != (N + 1,) * 3:
        raise ValueError(f"TA and TB must have shape {(N + 1,) * 3}, got {TA.shape} and {TB.shape}")
    if not (np.all(np.isfinite(TA)) and np.all(np.isfinite(TB))):
        raise ValueError("TA and TB must be finite")
    if tables is not None and (tables.order != N or not tables.centred):
        raise ValueError("tables must be the centred expansion table of the same order")
    return _build_cached(N, TA.tobytes(), TB.tobytes())


def _pack_blocks(hdr: np.ndarray, dtype, start: int, blocks) -> list:
    """The arrays of ``blocks`` ((header index, array), ...) flattened as ``dtype``, in order; the offset
    of each in their concatenation (first one at ``start``) is written to ``hdr[header index]``."""
    parts, o = [], start
    for key, arr in blocks:
        arr = np.ascontiguousarray(arr, dtype=dtype).ravel()
        hdr[key] = o
        parts.append(arr)
        o += arr.size
    return parts


@lru_cache(maxsize=32)
def _build_cached(N: int, ta_bytes: bytes, tb_bytes: bytes) -> FusedTables:
    TA = np.frombuffer(ta_bytes, dtype=np.float64).reshape((N + 1,) * 3)
    TB = np.frombuffer(tb_bytes, dtype=np.float64).reshape((N + 1,) * 3)
    tab = build_tables(N)
    MA = float(TA[0, 0, 0])
    MB = float(TB[0, 0, 0])
    # degrees at which T_B (hence T_B') is not identically zero
    nz_deg = {d for d in range(N + 1)
              if any(TB[l, m, d - l - m] != 0.0 for l in range(d + 1) for m in range(d + 1 - l))}
    pure_a: dict = {}
    pure_b: dict = {}
    mixed: dict = {}
    for t in range(tab.n_terms):
        n = int(tab.deg[t])
        e = tuple(int(v) for v in tab.eexp[t])
        ia = tuple(int(v) for v in tab.ia[t])
        ib = tuple(int(v) for v in tab.ib[t])
        c = float(tab.coef[t])
        da, db = _deg(ia), _deg(ib)
        if db == 0:
            if TA[ia] != 0.0:
                pure_a[(n,) + e] = pure_a.get((n,) + e, 0.0) + c * TA[ia] * MB
        elif da == 0:
            if TB[ib] != 0.0:
                pure_b[(n,) + e] = pure_b.get((n,) + e, 0.0) + c * MA * TB[ib]
        elif db in nz_deg and TA[ia] != 0.0:
            k = (n,) + e + ib
            mixed[k] = mixed.get(k, 0.0) + c * TA[ia]
    pa_exp, pa_coef = _sorted_poly(pure_a)
    pb_exp, pb_coef = _sorted_poly(pure_b)
    mkeys = sorted(k for k, v in mixed.items() if v != 0.0)
    degrees = sorted({_deg(k[4:7]) for k in mkeys})
    if degrees:
        slots, n_rb, op1, tbv, op23, KR, rmono, rcoef = _rotation_program(TB, degrees)
        dR = max(degrees)
    else:
        slots, n_rb, KR, dR = {}, 0, 0, -1
        op1 = np.zeros((0, 3), np.int64)
        op23 = np.zeros((0, 3), np.int64)
        tbv = np.zeros(0)
        rmono = np.zeros((0, 3), np.int64)
        rcoef = np.zeros(0)
    nT = sum(1 for k in slots if k[0] == "T")
    gexp, gstart, mcoef, mslot = [], [0], [], []
    for k in mkeys:
        if not gexp or tuple(gexp[-1]) != k[:4]:
            if gexp:
                gstart.append(len(mcoef))
            gexp.append(k[:4])
        mcoef.append(mixed[k])
        mslot.append(slots[("T",) + k[4:7]])
    gstart.append(len(mcoef))
    if not gexp:
        gstart = [0]
    # torque program over the slots that carry W (targets of mixed terms)
    used = sorted({slots[("T",) + k[4:7]] for k in mkeys})
    inv = {v: k[1:] for k, v in slots.items() if k[0] == "T"}
    tq_slot, tq_nb, tq_mul = [], [], []
    for sl in used:
        l, m, k = inv[sl]

        def nb(ijk, w):
            return (slots[("T",) + ijk], float(w)) if w != 0 else (sl, 0.0)
        pairs = [nb((l, m + 1, k - 1), k), nb((l, m - 1, k + 1), -m),
                 nb((l - 1, m, k + 1), l), nb((l + 1, m, k - 1), -k),
                 nb((l + 1, m - 1, k), m), nb((l - 1, m + 1, k), -l)]
        tq_slot.append(sl)
        tq_nb.append([p[0] for p in pairs])
        tq_mul.append([p[1] for p in pairs])
    n1 = N + 1
    work = _kf.W_SCRATCH + 12 * n1 + n1 + 1
    if dR >= 0:
        work += 9 * (dR + 1) + 3 * KR + n_rb + nT
    hdr = np.zeros(_kf.N_HEADER, dtype=np.int64)
    hdr[_kf.H_N], hdr[_kf.H_DROT], hdr[_kf.H_KR] = N, dR, KR
    hdr[_kf.H_NT], hdr[_kf.H_NRB], hdr[_kf.H_WORK] = nT, n_rb, work
    for key, n in ((_kf.H_KA, pa_coef.size), (_kf.H_KB, pb_coef.size), (_kf.H_NG, len(gexp)),
                   (_kf.H_KM, len(mcoef)), (_kf.H_NJ, len(tq_slot)), (_kf.H_N1, op1.shape[0]),
                   (_kf.H_N23, op23.shape[0])):
        hdr[key] = n
    # the int blocks follow the header in fi (offsets from its start), the float blocks start ff
    ints = _pack_blocks(hdr, np.int64, _kf.N_HEADER, (
        (_kf.H_PA_EXP, pa_exp), (_kf.H_PB_EXP, pb_exp), (_kf.H_MG_EXP, np.array(gexp, dtype=np.int64).reshape(-1, 4)),
        (_kf.H_MG_START, gstart), (_kf.H_MT_SLOT, mslot), (_kf.H_TQ_SLOT, tq_slot),
        (_kf.H_TQ_NB, np.array(tq_nb, dtype=np.int64).reshape(-1, 6)), (_kf.H_OP1, op1), (_kf.H_OP23, op23),
        (_kf.H_RMONO, rmono)))
    floats = _pack_blocks(hdr, np.float64, 0, (
        (_kf.H_PA_COEF, pa_coef), (_kf.H_PB_COEF, pb_coef), (_kf.H_MT_COEF, mcoef),
        (_kf.H_TQ_MUL, np.array(tq_mul, dtype=np.float64).reshape(-1, 6)), (_kf.H_TBV, tbv), (_kf.H_RCOEF, rcoef)))
    fi = np.concatenate([hdr] + ints)
    ff = np.concatenate(floats + [np.zeros(1)])   # never empty
    return FusedTables(order=N, n_general=tab.n_terms, n_pure_a=int(pa_coef.size), n_pure_b=int(pb_coef.size),
                       n_mixed=len(mcoef), n_groups=len(gexp), n_rotation_ops=int(op1.shape[0] + op23.shape[0]),
                       rotated_degrees=tuple(degrees), fi=fi, ff=ff, work_size=int(work))
