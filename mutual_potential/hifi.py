"""The "hifi" model: full two-rigid-body problem with the order-N mutual potential (note §D).

Registered in :mod:`mutual_potential.models` as ``"hifi"``::

    m = build_model("hifi", system)              # order = system.order ([hifi] order, default 4)
    m = build_model("hifi", system, order=6)     # explicit order (2..12)

Bodies: any uniform :class:`~mutual_potential.bodies.Body` — polyhedron (the Didymos shape model),
ellipsoid or sphere — for either body, each in its principal frame about its centre of mass.
Gravity: Hou, Scheeres & Xin (2017) expansion truncated at degree N (note §D.6; mutual_potential
.expansion tables), evaluated by default from the body-specific tables of mutual_potential.fused
(kernels.mutual_fused: exact zero integrals pruned, T_A folded in, pure-B terms in B's frame, sparse
rotation of T_B for the mixed terms only); option ``gravity_kernel="general"`` evaluates the merged
table directly (kernels.mutual, polyhedra.integrals rotation), equal to rounding. Dissipation: the shared
constant-Q tidal kernel on both bodies and the orbit (note §B; tidal radius = volume-equivalent
radius, I_z = largest principal moment, note §B.3) and the NPA effective torque on B (note §C.4) —
the same kernels as the simple model. Equations: kernels/hifi_rhs.py (module docstring).

Same state vector, diagnostics and output columns as the simple model (DESIGN.md); the model supplies
its rhs, guard, potential and compiled drivers:

* ``chunk_driver`` / ``step_driver``: kernels.dop853 bound to :func:`hifi_rhs` / the guard;
* ``lgvi_driver``: kernels.lgvi bound to :func:`hifi_gravity` (conservative runs only, integrate.py
  method ``"lgvi"``).

Guard (kernels.hifi_rhs.hifi_guard): status 11 when ``|R| <= r_A + r_B`` (bounding radii; the
expansion's convergence limit, which also covers contact/collision), status 2 on a non-finite state.

The argument tuple holds preallocated scratch arrays (the fused kernel's ``ws``: ``C``, ``R_A``,
gravity outputs and workspace; for the general kernel ``C``, ``R_A``, ``T_B'``, outputs, workspace),
so one Model must not be evaluated from several threads at once: the compiled drivers release the
GIL (``nogil=True``, fidelity/pipeline.py), so nothing serialises such calls; build one Model per
thread (comparisons/ensemble.py does).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from polyhedra import integrals as _pi

from . import expansion as _exp
from . import fused as _fu
from .kernels import dop853 as _dop
from .kernels import hifi_rhs as _hk
from .kernels import lgvi as _lg
from .kernels import mutual as _mu
from .kernels import mutual_fused as _mf
from .kernels import reversal as _rv
from .effects import effect_set
from .effects.chain import bind_rhs
from .kernels import effect_chain as _ec
from .models import Model, ModelInfo, SpecError, SystemSpec, _check_sync, register_model, scalar_args

# The compiled drivers below pass hifi_rhs / hifi_gravity to the generic kernels as first-class
# function values. Referenced as plain globals of this module they count as "dynamic globals" and
# numba refuses to cache the drivers; referenced as attributes of a module object (as
# kernels/simple_driver.py does) they cache normally. Hence this self-reference (resolved by numba at
# compile time, when the module is fully initialised).
from mutual_potential import hifi as _self  # noqa: E402  (partially initialised here; see above)

__all__ = ["hifi_rhs", "hifi_gravity", "hifi_potential", "hifi_chunk", "hifi_initial_step",
           "hifi_lgvi_chunk", "hifi_rhs_general", "build_hifi", "convergence_limit", "PRINCIPAL_TOL",
           "GRAVITY_KERNELS", "INFO"]

#: Largest accepted product of inertia of a body's integrals, relative to the trace of its second
#: moments (polyhedra.to_principal_frame leaves ~1e-15; Euler's equations use the diagonal inertia).
PRINCIPAL_TOL = 1e-9

# Argument tuple of the default ("fused") gravity kernel: five arrays only, because every array in the
# tuple costs a reference-count round trip at each non-inlined call (kernels/mutual_fused.py).
# F_EP / A_EP: the packed parameters of every effect (mutual_potential/effects).
F_SP, F_EP, F_FI, F_FF, F_WS = range(5)
# Argument tuple of the "general" kernel (reference path).
A_SP, A_EP, A_TA, A_TB, A_R0, A_R1, A_R2, A_COEF, A_PACKED = range(9)
A_C, A_RA, A_TBP, A_DVDR, A_MB, A_MA, A_WORK = range(9, 16)

#: Gravity kernels of the hifi model (option ``gravity_kernel``): "fused" (default) evaluates the
#: body-specific tables of mutual_potential.fused (pruned by the bodies' exact zero integrals, T_A
#: folded in, pure-B terms in B's frame, sparse rotation for the mixed terms); "general" the merged
#: table of mutual_potential.expansion with the full rotation of T_B. Same truncated series, equal to
#: rounding (tests/test_fused.py); "general" is kept as the reference and for benchmarks.
GRAVITY_KERNELS = ("fused", "general")

#: What the hifi model is (models.ModelInfo): both figures are seen; DOP853, Adams, and the LGVI for
#: conservative runs; the common state only; expansion orders MIN_ORDER..MAX_ORDER (note §D.6).
INFO = ModelInfo(name="hifi", summary="full two-rigid-body problem, order-N mutual potential (note §D): "
                 "polyhedron, ellipsoid or sphere for either body", uses_primary_figure=True,
                 methods=("dop853", "adams", "lgvi"),
                 expansion_orders=tuple(range(_exp.MIN_ORDER, _exp.MAX_ORDER + 1)))


# ---- default path: fused tables ---------------------------------------------------------------

@njit(cache=True, inline="always")
def hifi_rhs_with(esum, t, y, args, out):
    """dy/dt (20,) of the hifi model into ``out`` with the compiled effect sum ``esum`` (kernels.effect_chain.make_effects_sum) (t [s] unused:
    autonomous). kernels/hifi_rhs.py gives the equations; gravity via
    kernels.mutual_fused.fused_force_torque."""
    ws = args[F_WS]
    sp = args[F_SP]
    _hk.hifi_frames_ws(y, ws)
    _mf.fused_force_torque(args[F_FI], args[F_FF], ws, sp[_hk.HP_G])
    _hk.hifi_assemble_ws_with(esum, y, ws, sp, args[F_EP], out)


@njit(cache=True)
def hifi_rhs(t, y, args, out):
    """:func:`hifi_rhs_with` with the built-in effects (cached)."""
    hifi_rhs_with(_ec.builtin_sum, t, y, args, out)


@njit(cache=True)
def hifi_gravity(y, args, F_N, MA_body, MB_body):
    """Mutual gravity of state ``y`` in the state's frames (for kernels.lgvi): force on B ``F_N``
    [N] (N components), torques ``MA_body`` (A body) and ``MB_body`` (B body) [N m]; returns V [J]."""
    ws = args[F_WS]
    _hk.hifi_frames_ws(y, ws)
    V = _mf.fused_force_torque(args[F_FI], args[F_FF], ws, args[F_SP][_hk.HP_G])
    _hk.gravity_state_frames(y, ws[_mf.W_DVDR:_mf.W_DVDR + 3], ws[_mf.W_MB:_mf.W_MB + 3],
                             ws[_mf.W_MA:_mf.W_MA + 3], F_N, MA_body, MB_body)
    return V


@njit(cache=True, nogil=True)
def hifi_potential(Y, args):
    """Mutual potential energy V_N [J] of every row of ``Y`` (n, 20) (note §D.6), with the kernel of
    the dynamics."""
    n = Y.shape[0]
    out = np.empty(n)
    ws = args[F_WS]
    G = args[F_SP][_hk.HP_G]
    for k in range(n):
        _hk.hifi_frames_ws(Y[k], ws)
        out[k] = _mf.fused_force_torque(args[F_FI], args[F_FF], ws, G)
    return out


@njit(cache=True, nogil=True)
def hifi_chunk(args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
               pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end, use_cap):
    """kernels.dop853.dop853_chunk with rhs = hifi_rhs, guard = hifi_guard (same arguments) and
    the reversal step cap of the common state (kernels.reversal.common_cap, used if ``use_cap``)."""
    return _dop.dop853_chunk(_self.hifi_rhs, _hk.hifi_guard, _rv.common_cap, use_cap, args, t, y,
                                    f, h, t_samples, rtol, atol_v, max_steps, h_min, pend_t_old, pend_h,
                                    pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end)


@njit(cache=True, nogil=True)
def hifi_initial_step(args, t0, y0, f0, rtol, atol_v):
    """kernels.dop853.initial_step with rhs = hifi_rhs."""
    return _dop.initial_step(_self.hifi_rhs, args, t0, y0, f0, rtol, atol_v)


@njit(cache=True, nogil=True)
def hifi_lgvi_chunk(args, IA, IB, m, t, y, h, n_steps, max_steps, Y_out, y_end):
    """kernels.lgvi.lgvi_chunk with grav = hifi_gravity, guard = hifi_guard (same arguments)."""
    return _lg.lgvi_chunk(_self.hifi_gravity, _hk.hifi_guard, args, IA, IB, m, t, y, h, n_steps, max_steps,
                          Y_out, y_end)


# ---- reference path: general merged table (option gravity_kernel = "general") ----------------

@njit(cache=True)
def _gravity_A_general(y, args):
    """Frames (C, R_A into args), T_B' and V, dV/dR_A, M_B, M_A (A components, into args); returns V [J]."""
    C = args[A_C]
    RA = args[A_RA]
    _hk.hifi_frames(y, C, RA)
    return _exp.mutual_force_torque_rotated(RA, args[A_TA], args[A_TB], C, args[A_SP][_hk.HP_G],
                                            args[A_R0], args[A_R1], args[A_R2], args[A_COEF],
                                            args[A_PACKED], args[A_TBP], args[A_DVDR], args[A_MB],
                                            args[A_MA], args[A_WORK])


@njit(cache=True, inline="always")
def hifi_rhs_general_with(esum, t, y, args, out):
    """:func:`hifi_rhs_with` with the general merged table (expansion.mutual_force_torque_rotated)."""
    _gravity_A_general(y, args)
    _hk.hifi_assemble_with(esum, y, args[A_DVDR], args[A_MB], args[A_MA], args[A_SP], args[A_EP], out)


@njit(cache=True)
def hifi_rhs_general(t, y, args, out):
    """:func:`hifi_rhs_general_with` with the built-in effects (cached)."""
    hifi_rhs_general_with(_ec.builtin_sum, t, y, args, out)


@njit(cache=True)
def hifi_gravity_general(y, args, F_N, MA_body, MB_body):
    """:func:`hifi_gravity` with the general merged table."""
    V = _gravity_A_general(y, args)
    _hk.gravity_state_frames(y, args[A_DVDR], args[A_MB], args[A_MA], F_N, MA_body, MB_body)
    return V


@njit(cache=True, nogil=True)
def hifi_potential_general(Y, args):
    """:func:`hifi_potential` with the general merged table."""
    n = Y.shape[0]
    out = np.empty(n)
    C = args[A_C]
    RA = args[A_RA]
    TBp = args[A_TBP]
    G = args[A_SP][_hk.HP_G]
    for k in range(n):
        _hk.hifi_frames(Y[k], C, RA)
        _pi.rotate_integrals_kernel(args[A_TB], C, args[A_R0], args[A_R1], args[A_R2], TBp)
        out[k] = _mu.mutual_potential(RA, args[A_TA], TBp, G, args[A_COEF], args[A_PACKED], args[A_WORK])
    return out


@njit(cache=True, nogil=True)
def hifi_chunk_general(args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
                       pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end, use_cap):
    """:func:`hifi_chunk` with rhs = hifi_rhs_general (and the same step cap)."""
    return _dop.dop853_chunk(_self.hifi_rhs_general, _hk.hifi_guard, _rv.common_cap, use_cap, args,
                                    t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min, pend_t_old, pend_h,
                                    pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end)


@njit(cache=True, nogil=True)
def hifi_initial_step_general(args, t0, y0, f0, rtol, atol_v):
    """:func:`hifi_initial_step` with rhs = hifi_rhs_general."""
    return _dop.initial_step(_self.hifi_rhs_general, args, t0, y0, f0, rtol, atol_v)


@njit(cache=True, nogil=True)
def hifi_lgvi_chunk_general(args, IA, IB, m, t, y, h, n_steps, max_steps, Y_out, y_end):
    """:func:`hifi_lgvi_chunk` with grav = hifi_gravity_general."""
    return _lg.lgvi_chunk(_self.hifi_gravity_general, _hk.hifi_guard, args, IA, IB, m, t, y, h, n_steps,
                          max_steps, Y_out, y_end)


def _check_principal(T: np.ndarray, body, name: str) -> None:
    """Products of inertia of ``T`` must vanish and its moments must equal ``body.inertia``
    (both relative to the trace of the second moments, PRINCIPAL_TOL)."""
    if body.kind == "sphere":
        return  # point-mass integral set, exact for a uniform sphere (note §D.3)
    tr = T[2, 0, 0] + T[0, 2, 0] + T[0, 0, 2]
    off = max(abs(T[1, 1, 0]), abs(T[1, 0, 1]), abs(T[0, 1, 1]))
    if not off <= PRINCIPAL_TOL * tr:
        raise SpecError(f"model 'hifi': {name} is not in its principal frame (largest product of "
                        f"inertia {off:.3e} kg m^2 vs trace {tr:.3e}); move the shape with "
                        "polyhedra.to_principal_frame")
    I_T = np.array([T[0, 2, 0] + T[0, 0, 2], T[2, 0, 0] + T[0, 0, 2], T[2, 0, 0] + T[0, 2, 0]])
    if np.max(np.abs(I_T - np.asarray(body.inertia, float))) > PRINCIPAL_TOL * tr:
        raise SpecError(f"model 'hifi': {name}.inertia {tuple(body.inertia)} disagrees with the moments "
                        f"of its shape {tuple(I_T)}")


def build_hifi(system: SystemSpec, order: int | None = None, sync_x_axis: str = "to-primary") -> Model:
    """Build the hifi Model (see module docstring); ``order`` defaults to ``system.order``."""
    return _build_hifi(system, order=order, sync_x_axis=sync_x_axis)


@register_model("hifi", INFO)
def _build_hifi(system: SystemSpec, **options) -> Model:
    """Full two-rigid-body model at expansion order N (note §D.6–D.9).

    Options: ``order`` (int 2..12; default ``system.order``), ``sync_x_axis`` ("to-primary" default |
    "from-primary", as for the simple model), ``gravity_kernel`` ("fused" default | "general", see
    :data:`GRAVITY_KERNELS`).
    """
    used, rest = _check_sync(options)
    order = rest.pop("order", None)
    kernel = rest.pop("gravity_kernel", "fused")
    if kernel not in GRAVITY_KERNELS:
        raise SpecError(f"option gravity_kernel must be one of {GRAVITY_KERNELS}, got {kernel!r}")
    if rest:
        raise SpecError(f"unknown option(s) for model 'hifi': {sorted(rest)}")
    N = _exp.validate_order(system.order if order is None else order)
    A, B = system.primary, system.secondary
    TA = A.integrals(N)
    TB = B.integrals(N)
    _check_principal(TA, A, "primary")
    _check_principal(TB, B, "secondary")
    mg = _exp.MutualGravity(N, system.G, TA, TB)   # validates shapes, finiteness, centring
    tables = mg.tables
    sp = np.zeros(_hk.N_HIFI_PARAMS)
    sp[_hk.HP_G] = system.G
    sp[_hk.HP_MRED] = system.reduced_mass
    sp[_hk.HP_IA:_hk.HP_IA + 3] = A.inertia
    sp[_hk.HP_IB:_hk.HP_IB + 3] = B.inertia
    sp[_hk.HP_RLIM] = A.max_extent + B.max_extent
    es = effect_set(system)
    sp, ep = scalar_args(sp), scalar_args(es.params)   # tuples of floats (models.scalar_args: why)
    used = dict(used)
    used["order"] = N
    used["gravity_kernel"] = kernel
    if kernel == "fused":
        ft = _fu.build_fused_tables(mg.TA, mg.TB, N)   # cached per body pair
        args = (sp, ep, ft.fi, ft.ff, ft.new_workspace())
        rhs, chunk, step = ((hifi_rhs, hifi_chunk, hifi_initial_step) if es.builtin
                            else (bind_rhs(hifi_rhs_with, es.chain, es.sizes), None, None))
        return Model(name="hifi", rhs=rhs, guard=_hk.hifi_guard, args=args, system=system,
                     potential_fn=lambda Y: hifi_potential(Y, args), effects=es,
                     options=used, chunk_driver=chunk, step_driver=step, lgvi_driver=hifi_lgvi_chunk)
    r0, r1, r2 = (np.array(a) for a in tables.rotation_args)
    n1 = N + 1
    args = (sp, ep, np.array(mg.TA), np.array(mg.TB), r0, r1, r2,
            np.array(tables.coef), np.array(tables.packed),
            np.zeros((3, 3)), np.zeros(3), np.zeros((n1, n1, n1)), np.zeros(3), np.zeros(3),
            np.zeros(3), tables.new_workspace())
    rhs, chunk, step = ((hifi_rhs_general, hifi_chunk_general, hifi_initial_step_general) if es.builtin
                        else (bind_rhs(hifi_rhs_general_with, es.chain, es.sizes), None, None))
    return Model(name="hifi", rhs=rhs, guard=_hk.hifi_guard, args=args, system=system,
                 potential_fn=lambda Y: hifi_potential_general(Y, args), effects=es,
                 options=used, chunk_driver=chunk, step_driver=step, lgvi_driver=hifi_lgvi_chunk_general)


def convergence_limit(system: SystemSpec) -> float:
    """``r_A + r_B`` [m]: sum of the bodies' bounding radii, below which the hifi run stops (status 11)."""
    return float(system.primary.max_extent + system.secondary.max_extent)
