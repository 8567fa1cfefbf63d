"""Cached DOP853 drivers of the simple model (rhs = simple_rhs, guard = simple_guard).

Why wrappers: numba 0.68 cannot reuse an on-disk cache entry for a function whose *signature*
contains a dispatcher type (the generic ``dop853_chunk(rhs, guard, ...)`` recompiles in every process,
~30 s), and a wrapper that binds the rhs through a name imported with ``from m import f`` emits a
"dynamic global" and is not cached either. Binding through module attributes (``_sr.simple_rhs``), as
below, caches normally (measured: 30 s first compile, ~1 s load afterwards). Another model does the
same in its own driver module and sets ``Model.chunk_driver`` / ``Model.step_driver``.
"""
from numba import njit

from . import dop853 as _dop
from . import reversal as _rv
from . import simple_rhs as _sr


@njit(cache=True, nogil=True)
def simple_chunk(args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
                 pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end, use_cap):
    """kernels.dop853.dop853_chunk with rhs = simple_rhs, guard = simple_guard and the
    reversal step cap of the common state (kernels.reversal.common_cap, used if ``use_cap``)."""
    return _dop.dop853_chunk(_sr.simple_rhs, _sr.simple_guard, _rv.common_cap, use_cap, args, t, y, f,
                                    h, t_samples, rtol, atol_v, max_steps, h_min, pend_t_old, pend_h,
                                    pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end)


@njit(cache=True, nogil=True)
def simple_initial_step(args, t0, y0, f0, rtol, atol_v):
    """kernels.dop853.initial_step with rhs = simple_rhs."""
    return _dop.initial_step(_sr.simple_rhs, args, t0, y0, f0, rtol, atol_v)
