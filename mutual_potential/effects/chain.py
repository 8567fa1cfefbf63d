"""Right-hand sides, drivers and power columns over an effect chain that is not the built-in one.

A model's compiled right-hand side is written once as ``body(esum, t, y, args, out)``
(``inline="always"``; e.g. kernels.simple_rhs.simple_rhs_with), ``esum`` being the compiled sum of
the effects (kernels.effect_chain.make_effects_sum). With the built-in effects the model uses its
cached wrapper, which passes kernels.effect_chain.builtin_sum. With an effect registered from
outside the package the chain is only known at model-build time, so this module binds its sum in a
closure (:func:`bind_rhs`) and drives the closure with the generic DOP853 kernels
(:func:`generic_drivers`). numba caches neither closures (nor functions generated at run time) nor
a function with a dispatcher in its signature, so these are compiled in every process (~20-50 s
per model form, measured under load by tests/test_effect_extension.py). Bound functions are
memoised per (body, chain, sizes) for the life of the process.
"""
from __future__ import annotations

from numba import njit

from ..kernels import dop853 as _dop
from ..kernels import effect_chain as _ec

_BOUND: dict = {}


def bind_rhs(body, chain, sizes):
    """``rhs(t, y, args, out) = body(esum, t, y, args, out)`` compiled with ``esum`` the effect sum
    of this chain (kernels.effect_chain.make_effects_sum)."""
    key = ("rhs", body, chain, tuple(sizes))
    if key not in _BOUND:
        esum = _ec.make_effects_sum(chain, sizes)

        @njit
        def rhs(t, y, args, out):
            body(esum, t, y, args, out)
        _BOUND[key] = rhs
    return _BOUND[key]


def power_rows(chain, sizes):
    """``f(ep, Y, IB, m) -> (n, len(chain))`` power [W] of every effect at every sample
    (kernels.effect_chain.make_power_rows) for this chain."""
    if chain == _ec.BUILTIN_KERNELS and tuple(sizes) == _ec.BUILTIN_SIZES:
        return _ec.builtin_power_rows
    key = ("power", chain, tuple(sizes))
    if key not in _BOUND:
        inner = _ec.make_power_rows(chain, sizes)

        @njit(nogil=True)
        def rows(ep, Y, IB, m):
            return inner(ep, Y, IB, m)
        _BOUND[key] = rows
    return _BOUND[key]


def generic_drivers(rhs, guard, event=None, cap=None):
    """(chunk_driver, step_driver) over the generic DOP853 kernels for a bound ``rhs`` (the
    arguments of kernels.dop853.dop853_chunk from ``args`` on; the chunk driver takes final
    ``events`` and ``use_cap`` flags: locate the roots of ``event``, when given, as
    kernels/bframe_driver.py does, and shorten the steps with ``cap`` (kernels/reversal.py); the
    common state's cap, kernels.reversal.common_cap, when None)."""
    from ..kernels import reversal as _rv

    cap = _rv.common_cap if cap is None else cap

    def chunk(args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
              pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end, events=False,
              use_cap=False):
        if events and event is not None:
            return _dop.dop853_chunk_events(rhs, guard, event, True, cap, use_cap, args, t, y, f, h, t_samples,
                                            rtol, atol_v, max_steps, h_min, pend_t_old, pend_h, pend_y_old,
                                            pend_F, Y_out, y_end, f_end, yold_end, F_end)
        return _dop.dop853_chunk(rhs, guard, cap, use_cap, args, t, y, f, h, t_samples, rtol, atol_v,
                                        max_steps, h_min, pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end,
                                        f_end, yold_end, F_end)

    def step(args, t0, y0, f0, rtol, atol_v):
        return _dop.initial_step(rhs, args, t0, y0, f0, rtol, atol_v)

    return chunk, step
