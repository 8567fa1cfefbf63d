"""Compiled adaptive Dormand–Prince 8(5,3) integrator with 7th-order dense output.

Coefficients: ``scipy.integrate._ivp.dop853_coefficients`` (Dormand & Prince 1980; Hairer, Nørsett &
Wanner, *Solving ODEs I*, §II.10), read at import time and held as module globals (compile-time
constants for numba). The algorithm mirrors SciPy's ``DOP853`` class step for step:

* error norm (Hairer's combined 5th/3rd-order estimator)
  ``err = |h| ||e5||^2 / sqrt(n (||e5||^2 + 0.01 ||e3||^2))`` with ``e_k = sum_s E_k[s] K_s / sc``,
  ``sc_i = atol_i + rtol max(|y_i|, |y_new,i|)``;
* controller ``h <- h min(10, 0.9 err^(-1/8))`` after acceptance (``<= 1`` right after a rejection),
  ``h <- h max(0.2, 0.9 err^(-1/8))`` after rejection;
* dense output: 3 extra stages and the 7-term interpolant, evaluated at every requested sample time
  that falls inside an accepted step (only for those steps, plus the last step of the chunk).

Samples are never forced onto step boundaries, and the final step of a chunk may overshoot the last
sample; its interpolant is returned ("pending dense step") so that the next chunk can serve samples
that fall inside it. A run cut into chunks therefore takes exactly the same steps as an uninterrupted
run (bit-identical).

``rhs(t, y, args, out)`` and ``guard(t, y, args) -> int`` are numba dispatchers passed as arguments.
Status codes: 0 done, 1 step-size collapse (h < h_min or 10 eps |t|), 2 non-finite state,
3 max steps, >= 10 from the guard.
"""
import math

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _c

from . import dop853_tableau as _tab

N_STAGES = _c.N_STAGES                       # 12
N_STAGES_EXT = _c.N_STAGES_EXTENDED          # 16
N_INTERP = _c.INTERPOLATOR_POWER             # 7
A = np.ascontiguousarray(_c.A, dtype=np.float64)
B = np.ascontiguousarray(_c.B, dtype=np.float64)
C = np.ascontiguousarray(_c.C, dtype=np.float64)
E3 = np.ascontiguousarray(_c.E3, dtype=np.float64)
E5 = np.ascontiguousarray(_c.E5, dtype=np.float64)
D = np.ascontiguousarray(_c.D, dtype=np.float64)
# nonzero pattern of A (row s: the j < s with A[s, j] != 0) and of D -- loops skip the zeros (the
# stage, solution and error sums of a step are straight-line code: kernels/dop853_tableau.py)
_nz = [[j for j in range(s) if A[s, j] != 0.0] for s in range(N_STAGES_EXT)]
A_NNZ = np.array([len(r) for r in _nz], dtype=np.int64)
A_IDX = np.zeros((N_STAGES_EXT, N_STAGES_EXT), dtype=np.int64)
for _s, _r in enumerate(_nz):
    A_IDX[_s, :len(_r)] = _r
D_IDX = np.array([j for j in range(N_STAGES_EXT) if np.any(D[:, j] != 0.0)], dtype=np.int64)
ERROR_ORDER = 7
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0

#: scratch a step cap keeps between the accepted steps of one chunk (kernels/reversal.py MEM_SIZE;
#: zeroed at every chunk start, so the cap recomputes what it carries: chunking stays exact)
CAP_MEM_SIZE = 8

ST_DONE = 0
ST_STEP_COLLAPSE = 1
ST_NONFINITE = 2
ST_MAX_STEPS = 3

_EPS = np.finfo(np.float64).eps


@njit(cache=True, inline="always")
def _copy(dst, src):
    """dst[:] = src for 1-D arrays of equal length, as a plain loop: numba's slice assignment
    compiles a broadcasting check with a formatted error message (several seconds of compile time on
    a cold cache, issue 11), which an explicit loop does not need."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@njit(cache=True, inline="always")
def _copy_rows(dst, src):
    """dst[:, :] = src for 2-D arrays of equal shape (see :func:`_copy`)."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True)
def dense_eval(t_old, h, y_old, F, t, out):
    """Evaluate the DOP853 interpolant of the step (t_old, t_old + h] at t into out (n,)."""
    x = (t - t_old) / h
    n = y_old.size
    for i in range(n):
        acc = 0.0
        for j in range(N_INTERP - 1, -1, -1):
            acc += F[j, i]
            if (N_INTERP - 1 - j) % 2 == 0:
                acc *= x
            else:
                acc *= 1.0 - x
        out[i] = acc + y_old[i]


@njit(cache=True)
def rms_norm(x):
    """Root mean square of x."""
    s = 0.0
    for i in range(x.size):
        s += x[i] * x[i]
    return math.sqrt(s / x.size)


@njit(cache=True, nogil=True)
def initial_step(rhs, args, t0, y0, f0, rtol, atol_v):
    """Starting step [s] by Hairer's algorithm (as scipy's select_initial_step, order 7).

    One extra rhs evaluation. atol_v: absolute tolerance per component (state units).
    """
    n = y0.size
    sc = np.empty(n)
    for i in range(n):
        sc[i] = atol_v[i] + abs(y0[i]) * rtol
    t1 = np.empty(n)
    for i in range(n):
        t1[i] = y0[i] / sc[i]
    d0 = rms_norm(t1)
    for i in range(n):
        t1[i] = f0[i] / sc[i]
    d1 = rms_norm(t1)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    y1 = np.empty(n)
    for i in range(n):
        y1[i] = y0[i] + h0 * f0[i]
    f1 = np.empty(n)
    rhs(t0 + h0, y1, args, f1)
    for i in range(n):
        t1[i] = (f1[i] - f0[i]) / sc[i]
    d2 = rms_norm(t1) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (ERROR_ORDER + 1))
    return min(100.0 * h0, h1)


@njit(cache=True, inline="always")
def _stage_arg(s, h, y0, K, work):
    """work = y0 + h sum_j A[s, j] K[j] over the nonzero A[s, j]."""
    n = y0.size
    _copy(work, y0)
    for jj in range(A_NNZ[s]):
        j = A_IDX[s, jj]
        c = h * A[s, j]
        for i in range(n):
            work[i] += c * K[j, i]


@njit(cache=True)
def _dense_coeffs(rhs, args, t_old, h, y_old, y_new, f_new, K, work, F):
    """3 extra stages and the interpolant coefficients F (7, n) of an accepted step (scipy form)."""
    n = y_old.size
    for s in range(N_STAGES + 1, N_STAGES_EXT):
        _stage_arg(s, h, y_old, K, work)
        rhs(t_old + C[s] * h, work, args, K[s])
    for i in range(n):
        dy = y_new[i] - y_old[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (f_new[i] + K[0, i])
    for r in range(N_INTERP - 3):
        for i in range(n):
            F[3 + r, i] = 0.0
        for jj in range(D_IDX.size):
            j = D_IDX[jj]
            c = h * D[r, j]
            for i in range(n):
                F[3 + r, i] += c * K[j, i]


_GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)


@njit(cache=True)
def _min_separation_time(t_old, h, y_old, F, work):
    """Time in [t_old, t_old + h] of the minimum of |R|^2 = y[0]^2 + y[1]^2 + y[2]^2 on the step's
    dense interpolant (golden-section search, 60 iterations: bracket 0.618^60 h ~ 3e-13 h)."""
    a = t_old
    b = t_old + h
    c = b - _GOLDEN * (b - a)
    d = a + _GOLDEN * (b - a)
    dense_eval(t_old, h, y_old, F, c, work)
    fc = work[0] * work[0] + work[1] * work[1] + work[2] * work[2]
    dense_eval(t_old, h, y_old, F, d, work)
    fd = work[0] * work[0] + work[1] * work[1] + work[2] * work[2]
    for _ in range(60):
        if fc < fd:
            b = d
            d = c
            fd = fc
            c = b - _GOLDEN * (b - a)
            dense_eval(t_old, h, y_old, F, c, work)
            fc = work[0] * work[0] + work[1] * work[1] + work[2] * work[2]
        else:
            a = c
            c = d
            fc = fd
            d = a + _GOLDEN * (b - a)
            dense_eval(t_old, h, y_old, F, d, work)
            fd = work[0] * work[0] + work[1] * work[1] + work[2] * work[2]
    return 0.5 * (a + b)


@njit(cache=True)
def hermite(s, h, y0, f0, y1, f1, out):
    """Cubic Hermite interpolant at fraction s in [0, 1] of a step of length h [s] from (y0, f0) to
    (y1, f1) into out (for locating events on a trial step, which has no dense output yet)."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = (s3 - 2.0 * s2 + s) * h
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = (s3 - s2) * h
    for i in range(y0.size):
        out[i] = h00 * y0[i] + h10 * f0[i] + h01 * y1[i] + h11 * f1[i]


@njit(cache=True, nogil=True)
def dop853_chunk(rhs, guard, cap, use_cap, args, t, y, f, h, t_samples, rtol, atol_v, max_steps, h_min,
                 pend_t_old, pend_h, pend_y_old, pend_F, Y_out, y_end, f_end, yold_end, F_end):
    """:func:`dop853_chunk_events` without events (the arguments are documented there), with the step
    cap ``cap`` (None: compiled without; used if ``use_cap``). Every model's cached chunk driver
    binds rhs, guard and cap and passes ``use_cap`` last (kernels/simple_driver.py)."""
    # event=None: numba prunes the event branch at compile time (no dispatcher value is referenced
    # here, which would make every driver built on this function uncacheable)
    return dop853_chunk_events(rhs, guard, None, False, cap, use_cap, args, t, y, f, h, t_samples, rtol,
                               atol_v, max_steps, h_min, pend_t_old, pend_h, pend_y_old, pend_F,
                               Y_out, y_end, f_end, yold_end, F_end)


@njit(cache=True, nogil=True)
def dop853_chunk_events(rhs, guard, event, use_events, cap, use_cap, args, t, y, f, h, t_samples, rtol,
                        atol_v, max_steps, h_min, pend_t_old, pend_h, pend_y_old, pend_F,
                        Y_out, y_end, f_end, yold_end, F_end):
    """Advance from (t, y, f=rhs(t,y), h) until the last of t_samples is covered.

    Events (``use_events``; ``event`` None: compiled without): ``event(h, y0, f0, y1, f1, args, work) -> theta`` inspects a trial step
    of length h from (y0, f0) to (y1, f1) (``work``: scratch (n,)) and returns the fraction theta
    in (0, 1) of the step at which the rhs stops being smooth (e.g. the tidal torque's band edges,
    simple_bframe.bframe_tide_event), or >= 1 for none. The trial is then discarded (counted as
    rejected) and retried cut to theta h, so that no step straddles the non-smooth point; the step
    after a cut starts again from the step size proposed before the cut. The equations are
    unchanged: only where the steps fall.

    Step cap (``use_cap``; ``cap`` None: compiled without): ``cap(h_next, h, y0, y1, args, mem) ->
    float`` may shorten the step proposed after an accepted step of length h from y0 to y1 (it must
    return a value in (0, h_next]; kernels/reversal.py: ahead of the tidal torque's direction
    reversals); ``mem`` (CAP_MEM_SIZE,) is its scratch between the steps of this chunk, zeroed here.
    It never lengthens a step, so the error control's accept/reject test is untouched; it depends
    only on the accepted step, so chunking stays exact.

    Parameters
    ----------
    t, y, f, h : float, (n,), (n,), float
        Current time [s], state, its derivative and the next trial step [s] (> 0).
    t_samples : (k,)
        Increasing output times [s]; each must be > pend_t_old (if a pending step exists) or >= t.
    rtol : float; atol_v : (n,)
        Relative tolerance and per-component absolute tolerance.
    max_steps : int
        Limit on step attempts (accepted + rejected) in this call.
    h_min : float
        Step-size floor [s] (the effective floor is max(h_min, 10 eps |t|)).
    pend_t_old, pend_h, pend_y_old, pend_F
        Interpolant of the last accepted step of the previous chunk (pend_h = 0: none).
    Y_out : (k, n)
        Receives the samples.
    y_end, f_end, yold_end, F_end
        Receive the final state, derivative, and the last accepted step's start state and interpolant.

    Returns
    -------
    (status, n_samples_written, t, h, nfev, naccept, nreject, t_old_last, h_last)
    """
    n = y.size
    ns = t_samples.size
    K = np.empty((N_STAGES_EXT, n))
    work = np.empty(n)
    e5v = np.empty(n)
    e3v = np.empty(n)
    y_new = np.empty(n)
    f_new = np.empty(n)
    y_min = np.empty(n)
    cap_mem = np.zeros(CAP_MEM_SIZE)
    yc = y.copy()
    fc = f.copy()
    _copy_rows(F_end, pend_F)
    _copy(yold_end, pend_y_old)
    t_old_last = pend_t_old
    h_last = pend_h
    isamp = 0
    # samples inside the pending step (or at the current time)
    while isamp < ns:
        ts = t_samples[isamp]
        if pend_h > 0.0 and ts <= t:
            if ts == t:
                _copy(Y_out[isamp], yc)
            else:
                dense_eval(pend_t_old, pend_h, pend_y_old, pend_F, ts, Y_out[isamp])
            isamp += 1
        elif ts == t:
            _copy(Y_out[isamp], yc)
            isamp += 1
        else:
            break
    status = ST_DONE
    nfev = 0
    naccept = 0
    nreject = 0
    attempts = 0
    expo = -1.0 / (ERROR_ORDER + 1)
    while isamp < ns:
        step_rejected = False
        accepted = False
        h_next = h
        cut = False
        h_before_cut = h
        while not accepted:
            if attempts >= max_steps:
                status = ST_MAX_STEPS
                break
            hmin_eff = max(h_min, 10.0 * _EPS * abs(t))
            if h < hmin_eff:
                status = ST_STEP_COLLAPSE
                break
            attempts += 1
            # stages 1..11 and the solution (straight-line tableau sums, kernels/dop853_tableau.py)
            _copy(K[0], fc)
            _tab.stages(rhs, args, t, h, yc, K, work)
            _tab.solution(h, yc, K, y_new)
            rhs(t + h, y_new, args, f_new)
            _copy(K[N_STAGES], f_new)
            nfev += N_STAGES
            if event is not None:
                if use_events and not cut:
                    theta = event(h, yc, fc, y_new, f_new, args, work)
                    if theta < 1.0 and theta * h >= max(h_min, 100.0 * _EPS * abs(t)):
                        cut = True
                        h_before_cut = h
                        h = theta * h
                        nreject += 1
                        continue
            # error estimate
            _tab.error_vectors(K, e5v, e3v)
            e5s = 0.0
            e3s = 0.0
            for i in range(n):
                sc = atol_v[i] + rtol * max(abs(yc[i]), abs(y_new[i]))
                a5 = e5v[i] / sc
                a3 = e3v[i] / sc
                e5s += a5 * a5
                e3s += a3 * a3
            if e5s == 0.0 and e3s == 0.0:
                err = 0.0
            else:
                err = h * e5s / math.sqrt((e5s + 0.01 * e3s) * n)
            if math.isfinite(err) and err < 1.0:
                if err == 0.0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * err ** expo)
                if step_rejected:
                    factor = min(1.0, factor)
                h_next = h * factor
                if cut and not step_rejected:
                    h_next = max(h_next, h_before_cut)
                accepted = True
            else:
                if math.isfinite(err):
                    h *= max(MIN_FACTOR, SAFETY * err ** expo)
                else:
                    h *= MIN_FACTOR
                step_rejected = True
                nreject += 1
        if not accepted:
            break
        if cap is not None:
            if use_cap:
                h_next = cap(h_next, h, yc, y_new, args, cap_mem)
        naccept += 1
        t_old = t
        h_used = h
        t_new = t + h_used
        code = guard(t_new, y_new, args)
        if code == ST_NONFINITE:
            status = ST_NONFINITE
            break
        # Guard inside the step, independent of the tolerance (issue 10): a step may be long enough
        # to pass through contact and out again. If R.V changes sign from - to + (R = y[0:3],
        # V = y[3:6] of the F2BP state), |R| has a minimum inside the step; locate it on the dense
        # interpolant by golden-section search and apply the guard to the state there.
        dense_done = False
        t_stop = t_new + 1.0 + abs(t_new)
        if code == 0 and n >= 6:
            rv0 = yc[0] * yc[3] + yc[1] * yc[4] + yc[2] * yc[5]
            rv1 = y_new[0] * y_new[3] + y_new[1] * y_new[4] + y_new[2] * y_new[5]
            if rv0 < 0.0 and rv1 > 0.0:
                _dense_coeffs(rhs, args, t_old, h_used, yc, y_new, f_new, K, work, F_end)
                nfev += N_STAGES_EXT - N_STAGES - 1
                dense_done = True
                t_min = _min_separation_time(t_old, h_used, yc, F_end, y_min)
                dense_eval(t_old, h_used, yc, F_end, t_min, y_min)
                gcode = guard(t_min, y_min, args)
                if gcode != 0:
                    code = gcode
                    t_stop = t_min
        # dense output if a sample lies in (t_old, t_new]
        if isamp < ns and t_samples[isamp] <= t_new:
            if not dense_done:
                _dense_coeffs(rhs, args, t_old, h_used, yc, y_new, f_new, K, work, F_end)
                nfev += N_STAGES_EXT - N_STAGES - 1
            _copy(yold_end, yc)
            t_old_last = t_old
            h_last = h_used
            while isamp < ns and t_samples[isamp] <= t_new and t_samples[isamp] < t_stop:
                if t_samples[isamp] == t_new:
                    _copy(Y_out[isamp], y_new)
                else:
                    dense_eval(t_old, h_used, yc, F_end, t_samples[isamp], Y_out[isamp])
                # every sample must be a valid state (outside contact, finite), whatever the step
                # size: a sample that fails the guard stops the run with the guard's code and is not
                # output, so no output row lies past the stop condition
                gcode = guard(t_samples[isamp], Y_out[isamp], args)
                if gcode != 0:
                    code = gcode
                    break
                isamp += 1
        else:
            h_last = 0.0
        _copy(yc, y_new)
        _copy(fc, f_new)
        t = t_new
        h = h_next
        if code != 0:
            status = code
            break
    _copy(y_end, yc)
    _copy(f_end, fc)
    return status, isamp, t, h, nfev, naccept, nreject, t_old_last, h_last
