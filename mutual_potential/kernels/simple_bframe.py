"""Secondary-frame ("paper") form of the simple model: the internal integration variables of the
fast path (Meyer+23 §3.4 integrate the relative position/velocity and the secondary's spin in the
secondary's body frame B; note §A.2). Same physics as kernels/simple_rhs.py, fewer operations: the
MacCullagh gravity of the ellipsoid is evaluated where it is natural (B), only the primary's spin is
rotated inside the right-hand side.

Internal state ``z`` (16,), vectors in **B components** except the primary's spin:

====  =====================================================================================
0-2   ``r`` = R, the secondary's position relative to the primary [m]
3-5   ``v`` = V, the *inertial* relative velocity [m/s] (not the velocity seen in B)
6-8   ``wA``, the primary's inertial angular velocity [rad/s], **N components**
9-11  ``wB``, the secondary's angular velocity [rad/s] (same as the common state's WB)
12-15 ``qB``, the secondary's attitude quaternion (B -> N), as in the common state
====  =====================================================================================

Why the primary's spin stays in N: it is ~4x faster than the orbit and holds ~125x the free energy
(E_free, note §E.9). Seen in B it would rotate at the secondary's rate, and every rotation-phase
error of the integrator would change |wA|, i.e. the energy, ~250x more than the same relative error
of the orbit; in N it changes only by the tidal torque (constant without tides).

Why ``qB`` is still integrated although no force depends on it: the common 20-element state
(state.py) is in N, and ``R_N = R(qB) r`` needs the attitude. It also removes the only weakness of the
paper's 9-state form for tumbling secondaries: without an attitude the inertial orientation (and so
every N-frame output) is lost. Nothing in the form is singular: the quaternion kinematics hold for
any rotation, and a fast or tumbling ``wB`` only shortens the steps (r and v then rotate quickly in B).

Conversions (exact up to rounding; done only at sample and chunk boundaries, kernels below):
``r = R(qB)^T R``, ``v = R(qB)^T V``, ``wA = R(QA) WA``; back: ``R = R(qB) r`` etc., with the
primary's attitude ``QA`` constant (the simple model's non-rotating principal frame of the isotropic
primary, kernels/simple_rhs.py) so ``WA = R(QA)^T wA``.

The right-hand side hands MacCullagh's gravity (kernels.maccullagh at ``d = -r``: ``g = dV/dd`` is the
force on B in B components, ``M_B = d x g``) to eom.assemble_bframe_rhs_s, which adds the shared tidal
and NPA kernels (kernels.tides, kernels.npa: every registered effect, kernels/effect_chain.py) and
the rigid-body terms.

``args = (sys_p, effect_p)``, the same arrays as kernels/simple_rhs.py.
"""
import math

import numpy as np
from numba import njit

from . import effect_chain as _ec
from .eom import assemble_bframe_rhs_s
from .frames import dcm_from_quat_s, mtv_s, mv_s
from . import dop853 as _dop
from . import reversal as _rv
from . import tides as _td
from .maccullagh import maccullagh_s
from .simple_rhs import SP_IA, SP_IB, SP_MB, SP_MRED, SP_MUA, simple_guard

N_INTERNAL = 16


@njit(cache=True, inline="always")
def bframe_rhs_with(esum, t, z, args, out):
    """dz/dt (16,) of the secondary-frame form into out with the compiled effect sum ``esum`` (kernels.effect_chain.make_effects_sum)
    (kernels/effect_chain.py). t [s] (unused: autonomous)."""
    sp = args[0]
    rx, ry, rz = z[0], z[1], z[2]
    _, gx, gy, gz, Mx, My, Mz = maccullagh_s(-rx, -ry, -rz, sp[SP_MUA], sp[SP_MB],
                                             sp[SP_IB], sp[SP_IB + 1], sp[SP_IB + 2])
    assemble_bframe_rhs_s(z, (gx, gy, gz), (Mx, My, Mz), sp[SP_MRED], sp[SP_IA],
                          (sp[SP_IB], sp[SP_IB + 1], sp[SP_IB + 2]), args[1], esum, out)


@njit(cache=True)
def bframe_rhs(t, z, args, out):
    """dz/dt (16,) of the secondary-frame form with the built-in effects (cached)."""
    bframe_rhs_with(_ec.builtin_sum, t, z, args, out)


#: Stop code of the secondary-frame form: simple_rhs.simple_guard itself (0 ok, 2 non-finite,
#: 10 collision): it tests every component for finiteness and the norm of the first three, and
#: ``|r| = |R|`` (z[0:3] is R in B components).
bframe_guard = simple_guard


@njit(cache=True)
def to_bframe(y, z):
    """Common state y (20,) -> secondary-frame state z (16,) (module docstring)."""
    na = 1.0 / math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    RA = dcm_from_quat_s(y[6] * na, y[7] * na, y[8] * na, y[9] * na)
    nb = 1.0 / math.sqrt(y[13] * y[13] + y[14] * y[14] + y[15] * y[15] + y[16] * y[16])
    RB = dcm_from_quat_s(y[13] * nb, y[14] * nb, y[15] * nb, y[16] * nb)
    z[0], z[1], z[2] = mtv_s(RB, y[0], y[1], y[2])
    z[3], z[4], z[5] = mtv_s(RB, y[3], y[4], y[5])
    z[6], z[7], z[8] = mv_s(RA, y[10], y[11], y[12])
    z[9], z[10], z[11] = y[17], y[18], y[19]
    z[12], z[13], z[14], z[15] = y[13], y[14], y[15], y[16]


@njit(cache=True, nogil=True)
def from_bframe(Z, qa, Y):
    """Secondary-frame states Z (k, 16) -> common states Y (k, 20); qa (4,): the constant QA."""
    na = 1.0 / math.sqrt(qa[0] * qa[0] + qa[1] * qa[1] + qa[2] * qa[2] + qa[3] * qa[3])
    RA = dcm_from_quat_s(qa[0] * na, qa[1] * na, qa[2] * na, qa[3] * na)
    for k in range(Z.shape[0]):
        z = Z[k]
        y = Y[k]
        nb = 1.0 / math.sqrt(z[12] * z[12] + z[13] * z[13] + z[14] * z[14] + z[15] * z[15])
        RB = dcm_from_quat_s(z[12] * nb, z[13] * nb, z[14] * nb, z[15] * nb)
        y[0], y[1], y[2] = mv_s(RB, z[0], z[1], z[2])
        y[3], y[4], y[5] = mv_s(RB, z[3], z[4], z[5])
        y[6], y[7], y[8], y[9] = qa[0], qa[1], qa[2], qa[3]
        y[10], y[11], y[12] = mtv_s(RA, z[6], z[7], z[8])
        y[13], y[14], y[15], y[16] = z[12], z[13], z[14], z[15]
        y[17], y[18], y[19] = z[9], z[10], z[11]


@njit(cache=True)
def bframe_scale(sc, out):
    """atol scale (16,) of the internal state from the common state's scale sc (20,) (integrate.atol_scale)."""
    for i in range(3):
        out[i] = sc[0]
        out[3 + i] = sc[3]
        out[6 + i] = sc[10]
        out[9 + i] = sc[17]
    for i in range(12, 16):
        out[i] = 1.0


@njit(cache=True, inline="always")
def _perp_and_band(z, wx, wy, wz, K, tau, Iz):
    """(phidot_perp (3), delta) of one body with inertial spin w (B components) at state z
    (kernels.tides.perp_spin_s and band_halfwidth_s, note §B.2-B.3)."""
    px, py, pz = _td.perp_spin_s(z[0], z[1], z[2], z[3], z[4], z[5], wx, wy, wz)
    return px, py, pz, _td.band_halfwidth_s(z[0], z[1], z[2], K, tau, Iz)


@njit(cache=True)
def _band_gap(z, body, ep):
    """|phidot_perp|^2 - delta^2 [rad^2 s^-2] of body 0 (A) or 1 (B) at state z (< 0: inside the band)."""
    o = _td.TIDE_BLOCK
    if body == 1:
        wx, wy, wz = z[9], z[10], z[11]
        K, tau, Iz = ep[o + _td.TP_K_B], ep[o + _td.TP_TAU_B], ep[o + _td.TP_IZ_B]
    else:
        wx, wy, wz = _wa_in_b(z)
        K, tau, Iz = ep[o + _td.TP_K_A], ep[o + _td.TP_TAU_A], ep[o + _td.TP_IZ_A]
    px, py, pz, d = _perp_and_band(z, wx, wy, wz, K, tau, Iz)
    if int(ep[o + _td.TP_BAND]) == _td.BAND_NONE:
        d = 0.0
    return px * px + py * py + pz * pz - d * d, px, py, pz


@njit(cache=True)
def _root(body, ep, sign, a, b, fb, h, z0, f0, z1, f1, work):
    """Fraction in (a, b] where sign * band_gap changes from > 0 (at a) to <= 0 (at b, value fb) on
    the trial's Hermite interpolant (Illinois regula falsi); returns the end *past* the root, so
    the cut step ends just beyond the band edge."""
    if a == 0.0:
        fa = sign * _band_gap(z0, body, ep)[0]
    else:
        _dop.hermite(a, h, z0, f0, z1, f1, work)
        fa = sign * _band_gap(work, body, ep)[0]
    side = 0
    for _ in range(80):
        if b - a <= 1e-12 * b:
            break
        c = (a * fb - b * fa) / (fb - fa)
        if not (a < c < b):
            c = 0.5 * (a + b)
        _dop.hermite(c, h, z0, f0, z1, f1, work)
        fc = sign * _band_gap(work, body, ep)[0]
        if fc > 0.0:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
        else:
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
    return b


@njit(cache=True)
def _body_theta(body, ep, h, z0, f0, z1, f1, work):
    """First band edge of one body's tide inside the trial step, as a fraction (>= 1: none)."""
    g0, p0x, p0y, p0z = _band_gap(z0, body, ep)
    g1, p1x, p1y, p1z = _band_gap(z1, body, ep)
    if g0 <= 0.0:
        # inside the band (just past its entry): the exit
        if g1 <= 0.0:
            return 1.0
        return _root(body, ep, -1.0, 0.0, 1.0, -g1, h, z0, f0, z1, f1, work)
    if g1 <= 0.0:
        return _root(body, ep, 1.0, 0.0, 1.0, g1, h, z0, f0, z1, f1, work)
    # both ends outside: did the relative spin pass through the band in between (a reversal within
    # the step)? Closest approach of phidot_perp to zero on the chord, checked on the interpolant.
    dx, dy, dz = p1x - p0x, p1y - p0y, p1z - p0z
    dd = dx * dx + dy * dy + dz * dz
    if dd == 0.0:
        return 1.0
    s = -(p0x * dx + p0y * dy + p0z * dz) / dd
    if not (0.0 < s < 1.0):
        return 1.0
    _dop.hermite(s, h, z0, f0, z1, f1, work)
    gs = _band_gap(work, body, ep)[0]
    if gs > 0.0:
        return 1.0
    return _root(body, ep, 1.0, 0.0, s, gs, h, z0, f0, z1, f1, work)


@njit(cache=True)
def bframe_tide_event(h, z0, f0, z1, f1, args, work):
    """Event function of the tidal torques' band edges for kernels.dop853.dop853_chunk_events.

    The constant-Q torque on body i is ``-Gamma0 phidot_perp/|phidot_perp|`` outside the band
    ``|phidot_perp| <= delta`` and ``-Iz phidot_perp / tau`` inside (kernels/tides.py, note §B.3):
    continuous, but its derivative jumps at the band's edges, and as the relative spin reverses
    (libration) the torque swings from +Gamma0 to -Gamma0 within ``2 delta / |d phidot/dt|``
    (seconds for Dimorphos, delta ~ 3e-10 rad/s): for a step of ~15 min a jump, which the error
    control otherwise resolves by rejected and short steps. Switching function: the band gap
    ``|phidot_perp|^2 - delta^2``; a step that starts outside and enters (or passes through: the
    closest approach of phidot_perp to zero, on the chord between the step's ends, lies inside the
    band) is cut at the entry; one that starts inside is cut at the exit. Returns the fraction of the
    trial step (h [s], from (z0, f0) to (z1, f1); work: scratch (16,)), >= 1 for no event.
    Band "none": delta = 0 (the reversal itself, where the torque jumps). For band measure "full" the
    same surfaces are used (identical for planar libration; elsewhere only the step placement is less
    favourable, the model is the same).
    """
    ep = args[1]     # the packed effect array; the tidal block at kernels.tides.TIDE_BLOCK
    theta = 1.0
    if ep[_td.TIDE_BLOCK + _td.TP_ON_B] != 0.0:
        theta = min(theta, _body_theta(1, ep, h, z0, f0, z1, f1, work))
    if ep[_td.TIDE_BLOCK + _td.TP_ON_A] != 0.0:
        theta = min(theta, _body_theta(0, ep, h, z0, f0, z1, f1, work))
    return theta


@njit(cache=True, inline="always")
def _wa_in_b(z):
    """The primary's spin (z[6:9], N components) in B components."""
    nb = 1.0 / math.sqrt(z[12] * z[12] + z[13] * z[13] + z[14] * z[14] + z[15] * z[15])
    RB = dcm_from_quat_s(z[12] * nb, z[13] * nb, z[14] * nb, z[15] * nb)
    return mtv_s(RB, z[6], z[7], z[8])


@njit(cache=True, inline="always")
def _bframe_spin(z, body):
    """Inertial spin of body 0 (A: z[6:9] rotated into B) or 1 (B: z[9:12]) in B components."""
    if body == 1:
        return z[9], z[10], z[11]
    return _wa_in_b(z)


@njit(cache=True)
def bframe_cap(h_next, h, z0, z1, args, mem):
    """Step cap ahead of the tidal torques' direction reversals (kernels/reversal.py) for the
    secondary-frame state: z[0:6] are r, v and :func:`_bframe_spin` the spins, all in B components."""
    return _rv.layout_cap(h_next, h, z0, z1, args, mem, _bframe_spin)
