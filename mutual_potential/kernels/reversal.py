"""Step placement ahead of the tidal torque's direction reversals (issue 11; DESIGN.md "Run driver").

Why. The constant-Q torque on body i points along ``-phidot_perp/|phidot_perp|`` (kernels/tides.py,
note §B.3). While the secondary librates, its relative spin ``phidot_perp`` (a 3-vector, N or B
components) passes close to zero twice per libration period; in 3-D it misses zero by
``|u_min|`` ~ 3e-8 ... 2e-7 rad/s (``didymos-stable``: far outside the band, delta ~ 3e-10 rad/s),
so the torque swings by ~180 deg within ``tau_swing = |u_min| / |du/dt|`` ~ 30 s. That is smooth,
but fast next to the ~2000-s steps: DOP853's error control finds each swing by rejecting the steps
that run into it (bench/bench_tide_steps.py: the 5 % of time nearest the swings hold 71 % of the
rejected steps; over a year 9 462 rejected against 37 926 accepted).

What. After every accepted step the driver (kernels.dop853.dop853_chunk_events, argument ``cap``)
asks the model's cap function for a limit on the next step. It extrapolates ``phidot_perp`` of each
body whose tide is on linearly from the step's two ends (``u(t) ~ u1 + (t - t1) (u1 - u0) / h``),
and if the closest approach to zero lies ahead, at ``s*`` seconds from the step's end with a miss
``m``, it caps the next step at ``max(BETA s*, GAMMA tau, MIN_SHRINK h_next)`` with
``tau = sqrt(|m|^2 + delta^2) / |du/dt|`` (delta: the band half-width, kernels/tides.py). So the
steps shrink geometrically on the way in (each covers a fraction BETA of the remaining distance),
never below the swing's own time scale, and a proposal is never cut by more than a rejection
would cut it (MIN_SHRINK = kernels.dop853.MIN_FACTOR; this also ends the approach to an exact
reversal, tau = 0, in a bounded number of steps).

What it does not do. It only *shortens* steps: the error control still accepts or rejects every
step against rtol/atol exactly as before, so the accuracy promise is unchanged; the equations are
unchanged. With every tide off the cap returns the proposal untouched (bit-identical runs).
BETA and GAMMA are performance constants, not physics: chosen by the RHS evaluations of 1 yr of
the dissipative kicked run of bench/bench_simple.py (secondary-frame form; no cap: 572 522):
BETA 0.5 / 0.6 / 0.7 / 0.8 with GAMMA 1 gave 489 500 / 468 414 / 486 105 / 528 429, and GAMMA
0.3 / 0.6 / 1 / 1.5 with BETA 0.6 gave 497 010 / 481 704 / 468 414 / 474 447; the inertial form has
the same optimum (599 828 against 685 361 without the cap). README "Benchmarks" has the 200-yr runs.
"""
import math

from numba import njit

from . import tides as _td
from .dop853 import CAP_MEM_SIZE, MIN_FACTOR
from .frames import dcm_from_quat_s, mv_s

#: fraction of the remaining distance to a predicted swing that the next step may cover
BETA = 0.6
#: the cap never goes below GAMMA swing times tau
GAMMA = 1.0
#: nor below this fraction of the controller's proposal (the DOP853 rejection shrink)
MIN_SHRINK = MIN_FACTOR


#: length of the scratch array a cap function keeps between steps (kernels.dop853: ``cap_mem``):
#: per body (B at 0, A at 4) a valid flag and phidot_perp at the end of the last accepted step
MEM_SIZE = CAP_MEM_SIZE


@njit(cache=True, inline="always")
def swing_cap(h_next, h, u0x, u0y, u0z, u1x, u1y, u1z, delta):
    """Cap [s] on the next step from one body's relative spin u (phidot_perp, rad/s, any frame) at
    the start (u0) and end (u1) of the accepted step of length h [s]; delta [rad/s] the band
    half-width. Returns h_next itself when no closest approach lies ahead (module docstring), or when
    the cap could not bind (BETA s* >= h_next: decided before the square root)."""
    dx, dy, dz = u1x - u0x, u1y - u0y, u1z - u0z          # du/dt h
    ud = u1x * dx + u1y * dy + u1z * dz
    if not (ud < 0.0):
        return h_next                                      # closest approach behind (or u constant)
    dd = dx * dx + dy * dy + dz * dz
    s = -ud / dd * h                                       # time to the closest approach [s]
    if BETA * s >= h_next:
        return h_next
    f = s / h
    mx, my, mz = u1x + dx * f, u1y + dy * f, u1z + dz * f
    tau = math.sqrt((mx * mx + my * my + mz * mz + delta * delta) / dd) * h
    cap = max(BETA * s, GAMMA * tau, MIN_SHRINK * h_next)
    return min(h_next, cap)


# the tidal block holds (K, tau, Iz) of each body at consecutive indices (kernels/tides.py)
assert (_td.TP_TAU_A, _td.TP_IZ_A, _td.TP_TAU_B, _td.TP_IZ_B) == (_td.TP_K_A + 1, _td.TP_K_A + 2,
                                                                  _td.TP_K_B + 1, _td.TP_K_B + 2)


@njit(cache=True, inline="always")
def _body_cap(h_next, h, ep, ok, mem, im, y0, y1, body, spin):
    """swing_cap of body ``body`` (0 = A, 1 = B; its K, tau, Iz at ep[ok:ok + 3]) between states y0
    and y1 of a layout whose y[0:3], y[3:6] are R, V and whose ``spin(y, body)`` is that body's
    inertial spin, all in one frame. ``mem[im:im + 4]``: (valid, u) carried from the previous
    accepted step, whose end is this step's start (the same function of the same state: identical to
    recomputing it, which happens only at a chunk's first step), updated to u1."""
    if mem[im] != 0.0:
        u0x, u0y, u0z = mem[im + 1], mem[im + 2], mem[im + 3]
    else:
        w0 = spin(y0, body)
        u0x, u0y, u0z = _td.perp_spin_s(y0[0], y0[1], y0[2], y0[3], y0[4], y0[5], w0[0], w0[1], w0[2])
    w1 = spin(y1, body)
    u1x, u1y, u1z = _td.perp_spin_s(y1[0], y1[1], y1[2], y1[3], y1[4], y1[5], w1[0], w1[1], w1[2])
    mem[im] = 1.0
    mem[im + 1], mem[im + 2], mem[im + 3] = u1x, u1y, u1z
    delta = 0.0
    if int(ep[_td.TIDE_BLOCK + _td.TP_BAND]) != _td.BAND_NONE:
        delta = _td.band_halfwidth_s(y1[0], y1[1], y1[2], ep[ok], ep[ok + 1], ep[ok + 2])
    return swing_cap(h_next, h, u0x, u0y, u0z, u1x, u1y, u1z, delta)


@njit(cache=True, inline="always")
def layout_cap(h_next, h, y0, y1, args, mem, spin):
    """The cap of every body whose tide is on (B first, then A), for a state layout given by
    ``spin`` (see :func:`_body_cap`); ``args[1]``: the packed effect array; ``mem`` (MEM_SIZE,): the
    carried relative spins, B at 0 and A at 4."""
    ep = args[1]
    o = _td.TIDE_BLOCK
    if ep[o + _td.TP_ON_B] != 0.0:
        h_next = _body_cap(h_next, h, ep, o + _td.TP_K_B, mem, 0, y0, y1, 1, spin)
    if ep[o + _td.TP_ON_A] != 0.0:
        h_next = _body_cap(h_next, h, ep, o + _td.TP_K_A, mem, 4, y0, y1, 0, spin)
    return h_next


@njit(cache=True, inline="always")
def _common_spin(y, body):
    """Inertial spin (N) of body 0 (A: QA at y[6:10], WA at y[10:13]) or 1 (B: y[13:17], y[17:20])
    of the common state."""
    iq, iw = (13, 17) if body == 1 else (6, 10)
    n = 1.0 / math.sqrt(y[iq] * y[iq] + y[iq + 1] * y[iq + 1] + y[iq + 2] * y[iq + 2] + y[iq + 3] * y[iq + 3])
    R = dcm_from_quat_s(y[iq] * n, y[iq + 1] * n, y[iq + 2] * n, y[iq + 3] * n)
    return mv_s(R, y[iw], y[iw + 1], y[iw + 2])


@njit(cache=True)
def common_cap(h_next, h, y0, y1, args, mem):
    """Cap of the common 20-element state (mutual_potential/state.py; every model that integrates it:
    the simple model's inertial form and the hifi model)."""
    return layout_cap(h_next, h, y0, y1, args, mem, _common_spin)
