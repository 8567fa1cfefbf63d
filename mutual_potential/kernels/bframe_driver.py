"""Cached DOP853 drivers of the simple model's secondary-frame form (rhs = simple_bframe.bframe_rhs,
guard = simple_bframe.bframe_guard, step cap = simple_bframe.bframe_cap). Same construction as
kernels/simple_driver.py (module-attribute binding so that numba caches them on disk)."""
from numba import njit

from . import dop853 as _dop
from . import simple_bframe as _sb


@njit(cache=True, nogil=True)
def bframe_chunk_plain(args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
                       pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end, use_cap):
    """kernels.dop853.dop853_chunk with rhs = bframe_rhs, guard = bframe_guard (no events) and
    the reversal step cap bframe_cap (used if ``use_cap``)."""
    return _dop.dop853_chunk(_sb.bframe_rhs, _sb.bframe_guard, _sb.bframe_cap, use_cap, args, t, y, f,
                                    h, t_samples, rtol, atol_v, max_steps, h_min, pend_t_old, pend_h,
                                    pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end)


@njit(cache=True, nogil=True)
def bframe_chunk_events(args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
                        pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end, use_cap):
    """kernels.dop853.dop853_chunk_events with rhs = bframe_rhs, guard = bframe_guard, event =
    bframe_tide_event (tidal band events on) and the step cap bframe_cap (used if ``use_cap``)."""
    return _dop.dop853_chunk_events(_sb.bframe_rhs, _sb.bframe_guard, _sb.bframe_tide_event, True,
                                    _sb.bframe_cap, use_cap, args, t, y, f, h, t_samples, rtol, atol_v,
                                    max_steps, h_min, pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end,
                                    f_end, yold_end, F_end)


def bframe_chunk(args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
                 pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end, events, use_cap):
    """The chunk driver of the secondary-frame form (kernels.dop853.dop853_chunk's arguments from
    ``args`` on, plus ``events`` and ``use_cap``). Two compiled variants, so that a run without
    events never compiles the event code (numba compiles a driver on first use):
    :func:`bframe_chunk_plain` and :func:`bframe_chunk_events`."""
    drv = bframe_chunk_events if events else bframe_chunk_plain
    return drv(args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
               pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end, use_cap)


@njit(cache=True, nogil=True)
def bframe_initial_step(args, t0, y0, f0, rtol, atol_v):
    """kernels.dop853.initial_step with rhs = bframe_rhs."""
    return _dop.initial_step(_sb.bframe_rhs, args, t0, y0, f0, rtol, atol_v)
