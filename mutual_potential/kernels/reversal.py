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


@njit(cache=True, inline="always")
def body_cap(h_next, h, ep, o_k, o_tau, o_iz, mem, im, r0, v0, w0, r1, v1, w1):
    """swing_cap of one body from (R, V, w) at both ends of the step (3-tuples, one common frame).
    ``mem[im:im + 4]``: (valid, u) carried from the previous accepted step, whose end is this step's
    start (the same function of the same state: identical to recomputing it), updated to u1."""
    if mem[im] != 0.0:
        u0x, u0y, u0z = mem[im + 1], mem[im + 2], mem[im + 3]
    else:
        u0x, u0y, u0z = _td.perp_spin_s(r0[0], r0[1], r0[2], v0[0], v0[1], v0[2], w0[0], w0[1], w0[2])
    u1x, u1y, u1z = _td.perp_spin_s(r1[0], r1[1], r1[2], v1[0], v1[1], v1[2], w1[0], w1[1], w1[2])
    mem[im] = 1.0
    mem[im + 1], mem[im + 2], mem[im + 3] = u1x, u1y, u1z
    delta = 0.0
    if int(ep[_td.TIDE_BLOCK + _td.TP_BAND]) != _td.BAND_NONE:
        delta = _td.band_halfwidth_s(r1[0], r1[1], r1[2], ep[_td.TIDE_BLOCK + o_k],
                                     ep[_td.TIDE_BLOCK + o_tau], ep[_td.TIDE_BLOCK + o_iz])
    return swing_cap(h_next, h, u0x, u0y, u0z, u1x, u1y, u1z, delta)


@njit(cache=True, inline="always")
def _spin_n(y, iq, iw):
    """Body rate of the common state (quaternion at y[iq:iq+4], body rate at y[iw:iw+3]) in N."""
    n = 1.0 / math.sqrt(y[iq] * y[iq] + y[iq + 1] * y[iq + 1] + y[iq + 2] * y[iq + 2] + y[iq + 3] * y[iq + 3])
    R = dcm_from_quat_s(y[iq] * n, y[iq + 1] * n, y[iq + 2] * n, y[iq + 3] * n)
    return mv_s(R, y[iw], y[iw + 1], y[iw + 2])


@njit(cache=True)
def common_cap(h_next, h, y0, y1, args, mem):
    """Cap of the common 20-element state (mutual_potential/state.py; every model that integrates it:
    the simple model's inertial form and the hifi model). ``args[1]``: the packed effect array;
    ``mem`` (MEM_SIZE,): the carried relative spins (body_cap)."""
    ep = args[1]
    if ep[_td.TIDE_BLOCK + _td.TP_ON_B] != 0.0:
        w0 = (0.0, 0.0, 0.0) if mem[0] != 0.0 else _spin_n(y0, 13, 17)
        h_next = body_cap(h_next, h, ep, _td.TP_K_B, _td.TP_TAU_B, _td.TP_IZ_B, mem, 0,
                          (y0[0], y0[1], y0[2]), (y0[3], y0[4], y0[5]), w0,
                          (y1[0], y1[1], y1[2]), (y1[3], y1[4], y1[5]), _spin_n(y1, 13, 17))
    if ep[_td.TIDE_BLOCK + _td.TP_ON_A] != 0.0:
        w0 = (0.0, 0.0, 0.0) if mem[4] != 0.0 else _spin_n(y0, 6, 10)
        h_next = body_cap(h_next, h, ep, _td.TP_K_A, _td.TP_TAU_A, _td.TP_IZ_A, mem, 4,
                          (y0[0], y0[1], y0[2]), (y0[3], y0[4], y0[5]), w0,
                          (y1[0], y1[1], y1[2]), (y1[3], y1[4], y1[5]), _spin_n(y1, 6, 10))
    return h_next
