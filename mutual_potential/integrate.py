"""Chunked integration of a `Model` (DESIGN.md "Integration API").

Methods
-------
One table, :data:`METHODS` (below); a model lists the ones it supports in ``Model.info.methods``.

"dop853" (default)
    The compiled DOP853 of kernels/dop853.py; the step loop never returns to Python inside a chunk.
    Chunking is exact: the state carries the last step's interpolant, so a run cut into chunks takes
    bit-identical steps and samples to an uninterrupted one.
"adams"
    Variable-order (1-12) Adams–Moulton of VODE (``scipy.integrate.ode('vode', method='adams')``),
    the closest SciPy relative of the paper's variable-step, variable-order Adams–Bashforth–Moulton
    code (note §G). The jitted rhs is called from Python every evaluation, so it is ~2 orders of
    magnitude slower; meant for short comparison runs. Samples are VODE's own interpolant at t_samples.
    Each chunk restarts the multistep history (not bit-identical under re-chunking); the guard is
    checked at the samples only.
"lgvi"
    Fixed-step Lie-group variational integrator (kernels/lgvi.py, note §D.10) for **conservative**
    runs of models that declare it (they set ``Model.lgvi_driver``: the hifi model); refuses tides and NPA. See
    the "method lgvi" section at the end of this module (step choice, sample grid).

Tolerances: ``rtol`` relative; ``atol`` **dimensionless**, the absolute tolerance of component i is
``atol * scale_i`` with scale = |R0| for the position, |V0| for the velocity, 1 for quaternions and
|w0| of each body for its rates (|V0|/|R0| if that body starts at rest) — fixed at the run's initial
state (:func:`atol_scale`) and carried in the IntegratorState.

Defaults DEFAULT_RTOL = DEFAULT_ATOL = 3e-13 were chosen with bench/bench_simple.py: the conservative
β=3 run (1.2/1.1) drifts about linearly in energy; over 200 yr |ΔE|/|E_free| is 2.7e-8 at 1e-12,
9.7e-9 at 4e-13 and below 1e-8 with margin at 3e-13 (the issue's goal for the control run), at about
35 000 steps per simulated year (~0.065 s/yr compiled, tides off). The step count grows only as
tol^(-1/8), so the tighter default costs ~18 % over 1e-12.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .kernels import dop853 as _dop
from .kernels import reversal as _rv
from .state import N_STATE, check_state

DEFAULT_RTOL = 3e-13
DEFAULT_ATOL = 3e-13
from .defaults import DEFAULT_MAX_STEPS  # noqa: E402  (one value for the API and [integrator])


@dataclass(frozen=True)
class Method:
    """One integration method (an entry of :data:`METHODS`, like scipy.integrate's ``METHODS``).

    name : the ``method`` argument of :func:`integrate_chunk` (TOML ``integrator.method``).
    label : short name of the scheme (messages). summary : one line for the CLI and README listings.
    engine : "compiled" (the step loop runs in numba, never returning to Python inside a chunk) or
        "python" (the model's jitted rhs is called from Python at every evaluation).
    adaptive : error-controlled step size (rtol/atol apply) vs a fixed step (``step``).
    dense_output : samples come from an interpolant at any requested time (False: every sample time
        must lie on the fixed step grid).
    exact_chunking : a run cut into chunks is bit-identical to an uninterrupted one (resume).
    conservative_only : refuses every enabled effect (mutual_potential/effects: a variational integrator
        of the conservative gravity only).
    tide_events : can locate the tidal band's edges (``tide_events=True``) in a model's internal form.
    model_field : the :class:`~mutual_potential.models.Model` field holding the compiled driver the
        method needs (None: the model's rhs/guard suffice). A model that declares the method in its
        ``ModelInfo.methods`` must set it (checked by build_model).
    """

    name: str
    label: str
    summary: str
    engine: str
    adaptive: bool
    dense_output: bool
    exact_chunking: bool
    conservative_only: bool
    tide_events: bool = False
    model_field: Optional[str] = None


#: Every integration method, by name (the module docstring describes each).
METHODS: "dict[str, Method]" = {m.name: m for m in (
    Method("dop853", "DOP853", "compiled adaptive Dormand–Prince 8(5,3) with dense output, exact chunking",
           engine="compiled", adaptive=True, dense_output=True, exact_chunking=True,
           conservative_only=False, tide_events=True),
    Method("adams", "Adams (VODE)", "variable-order Adams (SciPy VODE), like the paper's integrator; Python-level, slow",
           engine="python", adaptive=True, dense_output=True, exact_chunking=False,
           conservative_only=False),
    Method("lgvi", "LGVI", "fixed-step Lie-group variational integrator (note §D.10), 200 steps per shortest "
           "period dividing the output cadence; conservative runs only",
           engine="compiled", adaptive=False, dense_output=False, exact_chunking=True,
           conservative_only=True, model_field="lgvi_driver"),
)}

STATUS_MESSAGES = {
    0: "done",
    1: "step-size collapse",
    2: "non-finite state",
    3: "maximum number of steps reached",
    4: "LGVI implicit rotation solve did not converge",
    10: "collision (separation <= R_A + largest extent of B)",
    11: ("mutual-potential expansion convergence limit (separation <= sum of the bodies' bounding "
         "radii: the series may diverge; contact or collision possible)"),
}


class IntegrationError(ValueError):
    """Bad integrator input (the message names the argument)."""


@dataclass
class IntegratorState:
    """Integrator checkpoint.

    t [s], y (20,), h next trial step [s], counters (cumulative over the run), plus what exact
    continuation needs: ``f`` = rhs(t, y) (or None), the atol scale vector, and the last accepted
    step's interpolant (``dense_t_old`` [s], ``dense_h`` [s] (0: none), ``dense_y_old``, ``dense_F``).

    ``z``: the model's internal state (``Model.internal``, e.g. the simple model's secondary-frame
    form) when the run integrates one, else None. With ``z`` set, ``f``, ``dense_y_old`` and
    ``dense_F`` are in the internal variables and ``y`` is ``z`` converted to the common state; the
    next chunk continues from ``z`` (bit-identical to an uninterrupted run), never from ``y``.
    """

    t: float
    y: np.ndarray
    h: float
    nfev: int = 0
    naccept: int = 0
    nreject: int = 0
    f: Optional[np.ndarray] = None
    scale: Optional[np.ndarray] = None
    dense_t_old: float = 0.0
    dense_h: float = 0.0
    dense_y_old: Optional[np.ndarray] = field(default=None, repr=False)
    dense_F: Optional[np.ndarray] = field(default=None, repr=False)
    z: Optional[np.ndarray] = field(default=None, repr=False)


@dataclass
class ChunkResult:
    """Samples (t (k,), Y (k, 20)), the state after the chunk's last accepted step, status and message.

    On a stop (status != 0) t and Y hold only the samples produced before the stop.
    """

    t: np.ndarray
    Y: np.ndarray
    state: IntegratorState
    status: int
    message: str


def atol_scale(y0) -> np.ndarray:
    """Per-component scale of the dimensionless atol (module docstring) from the initial state y0."""
    y0 = check_state(y0)
    r = float(np.linalg.norm(y0[0:3]))
    v = float(np.linalg.norm(y0[3:6]))
    if r == 0.0 or v == 0.0:
        raise IntegrationError("atol scale needs a non-zero initial position and velocity")
    n_orb = v / r
    s = np.ones(N_STATE)
    s[0:3] = r
    s[3:6] = v
    wa = float(np.linalg.norm(y0[10:13]))
    wb = float(np.linalg.norm(y0[17:20]))
    s[10:13] = wa if wa > 0 else n_orb
    s[17:20] = wb if wb > 0 else n_orb
    return s


def _check_tols(rtol, atol):
    if not (np.isfinite(rtol) and 0.0 < rtol < 1.0):
        raise IntegrationError(f"rtol must be in (0, 1), got {rtol!r}")
    if not (np.isfinite(atol) and atol > 0.0):
        raise IntegrationError(f"atol must be > 0, got {atol!r}")


def initial_step(model, t0: float, y0, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                 scale=None) -> float:
    """Hairer's starting step [s] for DOP853 (kernels.dop853.initial_step)."""
    _check_tols(rtol, atol)
    y0 = check_state(y0)
    sc = atol_scale(y0) if scale is None else np.asarray(scale, float)
    f0 = np.empty(N_STATE)
    model.rhs(float(t0), y0, model.args, f0)
    return _first_step(model, float(t0), y0, f0, rtol, atol * sc)


def _first_step(model, t0, y0, f0, rtol, atol_v) -> float:
    drv = model.step_driver
    if drv is not None:
        return float(drv(model.args, float(t0), y0, f0, float(rtol), np.ascontiguousarray(atol_v)))
    return float(_dop.initial_step(model.rhs, model.args, float(t0), y0, f0, float(rtol),
                                   np.ascontiguousarray(atol_v)))


def _start_f_h(rhs, first_step, t, x, args, f, h):
    """Start values of a DOP853 chunk in the integrated variables ``x``: the derivative ``f`` at
    (t, x) (evaluated with ``rhs`` when None, i.e. not carried over from the previous chunk) and the
    step ``h`` (``first_step(f)``, Hairer's initial step, when not > 0). Returns (f, h, number of rhs
    evaluations spent)."""
    nfev = 0
    if f is None:
        f = np.empty(x.size)
        rhs(t, x, args, f)
        nfev = 1
    if not (h > 0.0):
        h = first_step(f)
        nfev += 1
    return f, h, nfev


def initial_state(model, y0, t0: float = 0.0, rtol: float = DEFAULT_RTOL,
                  atol: float = DEFAULT_ATOL) -> IntegratorState:
    """IntegratorState at (t0, y0) with the atol scale of y0 and Hairer's first step."""
    y0 = check_state(y0).copy()
    sc = atol_scale(y0)
    form = model.internal
    if form is not None:
        z0 = form.to_internal(y0)
        f0 = np.empty(form.n)
        form.rhs(float(t0), z0, model.args, f0)
        h0 = float(form.step_driver(model.args, float(t0), z0, f0, float(rtol),
                                    np.ascontiguousarray(atol * form.scale(sc))))
        return IntegratorState(t=float(t0), y=y0, h=h0, nfev=2, f=f0, scale=sc, z=z0)
    f0 = np.empty(N_STATE)
    model.rhs(float(t0), y0, model.args, f0)
    h0 = _first_step(model, float(t0), y0, f0, rtol, atol * sc)
    return IntegratorState(t=float(t0), y=y0, h=h0, nfev=2, f=f0, scale=sc)


def _dense_buffers(state: IntegratorState, has_pend: bool, n: int, k: int):
    """Buffers of one DOP853 chunk over ``n`` variables and ``k`` samples: the pending interpolant
    (coefficients F, start point y_old) carried from the previous chunk (zeros when there is none),
    the sample array (k, n), and the outputs y_end, f_end, y_old_end (n,) and F_end (N_INTERP, n)."""
    if has_pend:
        pF, pY = np.ascontiguousarray(state.dense_F), np.ascontiguousarray(state.dense_y_old)
    else:
        pF, pY = np.zeros((_dop.N_INTERP, n)), np.zeros(n)
    return (pF, pY, np.empty((k, n)), np.empty(n), np.empty(n), np.empty(n), np.empty((_dop.N_INTERP, n)))


def check_method(model, method: str) -> "Method":
    """The :data:`METHODS` entry of ``method`` after checking that ``model`` can be integrated with it:
    the model declares the method (``Model.info.methods``, its compiled driver is set) and, for a
    conservative-only method, its tides and NPA are off. IntegrationError names what is wrong."""
    meth = METHODS.get(method)
    if meth is None:
        raise IntegrationError(f"method must be one of {tuple(METHODS)}, got {method!r}")
    info = model.info
    if info is not None and method not in info.methods:
        raise IntegrationError(f"model {model.name!r} provides no {meth.label} (method {method!r}; it "
                               f"supports {', '.join(info.methods)})")
    if meth.model_field is not None and getattr(model, meth.model_field) is None:
        raise IntegrationError(f"model {model.name!r} provides no Model.{meth.model_field} "
                               f"(needed by method {method!r})")
    on = model.effects.enabled() if meth.conservative_only else ()   # it integrates the gravity only
    if on:
        keys = [f"{e.config_fields()[0].name} = false" for e in model.effects.effects
                if e.name in on and e.config is not None]
        how = f" ([dissipation] {', '.join(keys)})" if keys else ""
        raise IntegrationError(f"method {method!r} is for conservative runs only (variational integrator, "
                               f"note §D.10): switch off {', '.join(on)}{how} or use method 'dop853'")
    return meth


def integrate_chunk(model, state: IntegratorState, t_samples, method: str = "dop853",
                    rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                    max_steps: int = DEFAULT_MAX_STEPS, h_min: float = 0.0,
                    step: Optional[float] = None, tide_events: bool = False,
                    reversal_steps: bool = True) -> ChunkResult:
    """Integrate ``model`` from ``state`` and return dense-output samples at ``t_samples`` [s].

    t_samples must be increasing and not before the current time (samples inside the last step of
    the previous chunk are allowed: they come from its stored interpolant). max_steps limits step
    attempts in this chunk; h_min [s] is the step floor (status 1 below it). ``step`` [s]: fixed
    step of method "lgvi" only (see :func:`lgvi_step`); rtol/atol/h_min do not apply to it.
    ``tide_events``: method "dop853" of a model with an internal form that has event location
    (the simple model's secondary-frame form): cut the steps at the tidal torques' non-smooth points
    (kernels.simple_bframe.bframe_tide_event) instead of letting the error control find them. Same
    equations. Refused (IntegrationError) for any other model or method: never silently ignored.
    ``reversal_steps`` (method "dop853"; default on): shorten the step ahead of a predicted reversal of
    a tidal torque's direction (kernels/reversal.py) instead of letting a rejected step find it. It
    only shortens steps (the error test is unchanged) and does nothing with every tide off. Methods
    "adams" and "lgvi" choose their steps themselves (VODE's; a fixed grid): it does not apply to them.
    """
    check_method(model, method)
    _check_tols(rtol, atol)
    ts = np.ascontiguousarray(np.asarray(t_samples, dtype=np.float64).reshape(-1))
    if ts.size == 0:
        raise IntegrationError("t_samples is empty")
    if not np.all(np.isfinite(ts)) or np.any(np.diff(ts) <= 0):
        raise IntegrationError("t_samples must be finite and strictly increasing")
    if int(max_steps) < 1:
        raise IntegrationError(f"max_steps must be >= 1, got {max_steps!r}")
    if not (h_min >= 0.0):
        raise IntegrationError(f"h_min must be >= 0, got {h_min!r}")
    has_pend = state.dense_h > 0.0 and state.dense_F is not None
    t_first_ok = state.dense_t_old if has_pend else state.t
    if ts[0] < t_first_ok or (has_pend and ts[0] == t_first_ok):
        raise IntegrationError(f"t_samples start at {ts[0]!r}, before the state time {state.t!r}")
    if tide_events and not (METHODS[method].tide_events and model.internal is not None):
        raise IntegrationError("tide_events needs method 'dop853' and a model with an internal form "
                               "(the simple model's formulation 'secondary-frame')")
    if method == "lgvi":
        return _lgvi_chunk(model, state, ts, int(max_steps), step)
    if method == "adams":
        if has_pend and ts[0] < state.t:
            raise IntegrationError("method 'adams' cannot sample before the state time")
        return _adams_chunk(model, state, ts, rtol, atol, int(max_steps), h_min)
    form = model.internal
    if form is not None:
        return _internal_chunk(model, form, state, ts, rtol, atol, int(max_steps), h_min, has_pend,
                               bool(tide_events), bool(reversal_steps))
    y = np.ascontiguousarray(state.y, dtype=np.float64)
    sc = atol_scale(y) if state.scale is None else np.asarray(state.scale, float)
    f = state.f
    if state.z is not None:
        # the state comes from an internal-form run: its f and interpolant are not in these variables
        f, has_pend = None, False
        if ts[0] < state.t:
            raise IntegrationError(f"t_samples start at {ts[0]!r}, before the state time {state.t!r}")
    f, h, nfev0 = _start_f_h(model.rhs, lambda f_: _first_step(model, float(state.t), y, f_, rtol, atol * sc),
                             state.t, y, model.args, f, state.h)
    pF, pY, Y, y_end, f_end, yold_end, F_end = _dense_buffers(state, has_pend, N_STATE, ts.size)
    drv = model.chunk_driver
    if drv is None:   # an effect registered from outside: the generic kernel with the dispatchers
        def drv(*a):
            return _dop.dop853_chunk(model.rhs, model.guard, _rv.common_cap, a[-1], *a[:-1])
    (status, nw, t_end, h_end, nfev, nacc, nrej, t_old, h_last) = drv(
        model.args, float(state.t), y, np.ascontiguousarray(f), float(h), ts,
        float(rtol), np.ascontiguousarray(atol * sc), int(max_steps), float(h_min),
        float(state.dense_t_old if has_pend else 0.0), float(state.dense_h if has_pend else 0.0),
        pY, pF, Y, y_end, f_end, yold_end, F_end, bool(reversal_steps))
    new = IntegratorState(t=float(t_end), y=y_end, h=float(h_end), nfev=state.nfev + nfev0 + int(nfev),
                          naccept=state.naccept + int(nacc), nreject=state.nreject + int(nrej),
                          f=f_end, scale=sc, dense_t_old=float(t_old), dense_h=float(h_last),
                          dense_y_old=yold_end if h_last > 0 else None,
                          dense_F=F_end if h_last > 0 else None)
    status = int(status)
    msg = STATUS_MESSAGES.get(status, f"model guard stop code {status}")
    if status != 0:
        msg += f" at t = {t_end:.9g} s"
    return ChunkResult(t=ts[:nw].copy(), Y=Y[:nw].copy(), state=new, status=status, message=msg)


def _internal_chunk(model, form, state, ts, rtol, atol, max_steps, h_min, has_pend, events, use_cap):
    """Method "dop853" in the model's internal variables (Model.internal): integrate z, convert the
    samples and the final state to the common state."""
    sc = atol_scale(state.y) if state.scale is None else np.asarray(state.scale, float)
    y_ref = np.ascontiguousarray(state.y, dtype=np.float64)
    n = form.n
    if state.z is not None:
        z = np.ascontiguousarray(state.z, dtype=np.float64)
        f = state.f
    else:
        # a common state only (a fresh state, or one from another method): start the internal form here
        z = form.to_internal(y_ref)
        f, has_pend = None, False
        if ts[0] < state.t:
            raise IntegrationError(f"t_samples start at {ts[0]!r}, before the state time {state.t!r}")
    atol_v = np.ascontiguousarray(atol * form.scale(sc))
    f, h, nfev0 = _start_f_h(form.rhs, lambda f_: float(form.step_driver(model.args, float(state.t), z, f_,
                                                                         float(rtol), atol_v)),
                             state.t, z, model.args, f, state.h)
    pF, pY, Z, z_end, f_end, zold_end, F_end = _dense_buffers(state, has_pend, n, ts.size)
    (status, nw, t_end, h_end, nfev, nacc, nrej, t_old, h_last) = form.chunk_driver(
        model.args, float(state.t), z, np.ascontiguousarray(f), float(h), ts,
        float(rtol), atol_v, int(max_steps), float(h_min),
        float(state.dense_t_old if has_pend else 0.0), float(state.dense_h if has_pend else 0.0),
        pY, pF, Z, z_end, f_end, zold_end, F_end, events, use_cap)
    y_end = form.from_internal(z_end, y_ref)[0]
    new = IntegratorState(t=float(t_end), y=y_end, h=float(h_end), nfev=state.nfev + nfev0 + int(nfev),
                          naccept=state.naccept + int(nacc), nreject=state.nreject + int(nrej),
                          f=f_end, scale=sc, dense_t_old=float(t_old), dense_h=float(h_last),
                          dense_y_old=zold_end if h_last > 0 else None,
                          dense_F=F_end if h_last > 0 else None, z=z_end)
    status = int(status)
    msg = STATUS_MESSAGES.get(status, f"model guard stop code {status}")
    if status != 0:
        msg += f" at t = {t_end:.9g} s"
    Y = form.from_internal(Z[:nw], y_ref) if nw else np.empty((0, N_STATE))
    return ChunkResult(t=ts[:nw].copy(), Y=Y, state=new, status=status, message=msg)


def _adams_chunk(model, state, ts, rtol, atol, max_steps, h_min):
    from scipy.integrate import ode

    y0 = np.ascontiguousarray(state.y, dtype=np.float64)
    sc = atol_scale(y0) if state.scale is None else np.asarray(state.scale, float)
    buf = np.empty(N_STATE)
    count = [0]
    rhs, args = model.rhs, model.args

    def f(t, y):
        count[0] += 1
        rhs(t, y, args, buf)
        return buf.copy()

    solver = ode(f)
    solver.set_integrator("vode", method="adams", rtol=rtol, atol=atol * sc, nsteps=max_steps,
                          order=12, min_step=h_min)
    solver.set_initial_value(y0, state.t)
    Y = np.empty((ts.size, N_STATE))
    status, nw = 0, 0
    for i, tt in enumerate(ts):
        if tt == state.t:
            Y[i] = y0
            nw = i + 1
            continue
        yi = solver.integrate(tt)
        if not solver.successful():
            rc = solver.get_return_code()
            status = 3 if rc == -1 else (2 if rc in (-3, -6) else 1)
            break
        code = int(model.guard(float(tt), np.ascontiguousarray(yi), args))
        Y[i] = yi
        nw = i + 1
        if code != 0:
            status = code
            break
    iw = solver._integrator.iwork
    nst = int(iw[10])
    t_end = float(solver.t)
    y_end = np.array(solver.y, dtype=np.float64)
    new = IntegratorState(t=t_end, y=y_end, h=state.h, nfev=state.nfev + count[0],
                          naccept=state.naccept + nst, nreject=state.nreject, f=None, scale=sc)
    msg = STATUS_MESSAGES.get(status, f"model guard stop code {status}")
    if status != 0:
        msg += f" at t = {t_end:.9g} s (vode return code {solver.get_return_code()})"
    return ChunkResult(t=ts[:nw].copy(), Y=Y[:nw].copy(), state=new, status=status, message=msg)


# ------------------------------------------------------------------------------------------------
# method "lgvi" (added for the hifi model; kernels/lgvi.py)
#
# Fixed step h. The LGVI has no interpolant, so every sample time must lie on the step grid
# t_state + k h (checked; the samples are exact LGVI states, not interpolated). Default step:
# LGVI_STEPS_PER_PERIOD steps per shortest period at the run's initial state (primary spin, secondary
# spin, orbit; from the carried atol scale, so every chunk of a run picks the same h), shrunk so that
# it divides the sample spacing. The IntegratorState returned carries h = the step used.
# ------------------------------------------------------------------------------------------------

LGVI_STEPS_PER_PERIOD = 200


def lgvi_step(state: IntegratorState, t_samples, step: Optional[float] = None) -> float:
    """Fixed LGVI step [s]: ``step`` if given, else the default of the section comment above."""
    if step is not None:
        h = float(step)
        if not (np.isfinite(h) and h > 0.0):
            raise IntegrationError(f"step must be a finite positive time step [s], got {step!r}")
        return h
    sc = atol_scale(state.y) if state.scale is None else np.asarray(state.scale, float)
    periods = (2.0 * np.pi / sc[10], 2.0 * np.pi / sc[17], 2.0 * np.pi * sc[0] / sc[3])
    h0 = min(periods) / LGVI_STEPS_PER_PERIOD
    ts = np.asarray(t_samples, dtype=np.float64)
    gap = float(ts[1] - ts[0]) if ts.size > 1 else float(ts[0] - state.t)
    if gap > 0.0:
        return gap / math.ceil(gap / h0 - 1e-9)
    return h0


def _lgvi_chunk(model, state, ts, max_steps, step):
    drv = model.lgvi_driver
    sy = model.system
    if ts[0] < state.t:
        raise IntegrationError(f"t_samples start at {ts[0]!r}, before the state time {state.t!r}")
    h = lgvi_step(state, ts, step)
    k = (ts - state.t) / h
    n_steps = np.rint(k).astype(np.int64)
    off = np.abs(k - n_steps)
    if np.any(off > 1e-6):
        bad = float(ts[int(np.argmax(off))])
        raise IntegrationError(f"method 'lgvi' takes fixed steps of {h!r} s: sample time {bad!r} is not "
                               f"on the grid t = {state.t!r} + k h; choose a step that divides the "
                               "sample spacing")
    y = np.ascontiguousarray(state.y, dtype=np.float64)
    sc = atol_scale(y) if state.scale is None else np.asarray(state.scale, float)
    Y = np.empty((ts.size, N_STATE))
    y_end = np.empty(N_STATE)
    IA = np.array(sy.primary.inertia, dtype=np.float64)
    IB = np.array(sy.secondary.inertia, dtype=np.float64)
    status, nw, nst = drv(model.args, IA, IB, float(sy.reduced_mass), float(state.t), y, float(h),
                          n_steps, int(max_steps), Y, y_end)
    status, nw, nst = int(status), int(nw), int(nst)
    # exact sample times where the state sits on a sample, else t + k h
    t_end = float(ts[nw - 1]) if nw > 0 and n_steps[nw - 1] == nst else float(state.t + nst * h)
    new = IntegratorState(t=t_end, y=y_end, h=float(h), nfev=state.nfev + nst + 1,
                          naccept=state.naccept + nst, nreject=state.nreject, f=None, scale=sc)
    msg = STATUS_MESSAGES.get(status, f"model guard stop code {status}")
    if status != 0:
        msg += f" at t = {t_end:.9g} s"
    return ChunkResult(t=ts[:nw].copy(), Y=Y[:nw].copy(), state=new, status=status, message=msg)
