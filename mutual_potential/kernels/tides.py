"""Constant-Q tidal torques on both bodies and the equal-and-opposite torque on the orbit
(Meyer+23 §3.1; note §B.1–B.4). THE shared tidal kernel of every model.

All vectors in **N components** (any common frame works, note §B.2, but both models call it in N):
``R`` secondary relative to primary [m], ``V`` inertial relative velocity [m/s], ``wA``, ``wB``
inertial angular velocities [rad/s].

For body i in {A, B} (j its partner), with r = |R|:

* magnitude (note §B.1, paper Eq. "torque" with the 3/2 prefactor):
  ``Gamma0_i = K_i / r^6``, ``K_i = 1.5 (k_i/Q_i) G M_j^2 R_i^5`` [N m^7];
* relative spin (note §B.2): ``w_orb = R x V / r^2``, ``phidot_i = w_i - w_orb``,
  ``phidot_perp = phidot_i - (phidot_i . rhat) rhat``;
* direction (paper sign, note §B.3 item 2 — NOT GUBAS's): ``Gamma_i = -|Gamma_i| phidot_perp/|phidot_perp|``
  (zero if ``|phidot_perp| = 0``);
* band (note §B.3, Jacobson & Scheeres 2011 form as implemented in GUBAS; UNVERIFIED against J&S
  App. C): with ``delta_i = Gamma0_i tau_i / Iz_i``, ``|Gamma_i| = Gamma0_i`` if ``w > delta_i``,
  else ``Iz_i w / tau_i``; band mode 0 ("none") always uses ``Gamma0_i`` (pure sign law).
  The band variable ``w`` is a named option (``TP_MEASURE``): ``|phidot_i,perp|`` ("perpendicular",
  default) or the full ``|phidot_i|`` ("full", the GUBAS form quoted by note §B.3).
  Why the default departs from GUBAS: a relative spin about the line of centres does not move the
  tidal bulge (which is symmetric about that line) and so raises no lag; only phidot_perp does, and
  the torque's direction is built from it. With the full |phidot| a secondary whose residual relative
  spin is nearly radial (seen after a tumbling secondary re-synchronises: |phidot| = 2e-9 rad/s while
  |phidot_perp| = 4e-16 rad/s) keeps the full Gamma0 along a direction that flips every step, a
  discontinuous chatter that collapses the step size; on |phidot_perp| the torque goes continuously
  to zero. For planar libration phidot is perpendicular to rhat and both choices agree exactly;
* orbit (note §B.4): ``Gamma_orb = -(Gamma_A + Gamma_B)``, ``gamma_orb = Gamma_orb x R / (m r^2)`` [m s^-2].

Hence dH/dt = 0 exactly and dE/dt = -sum_i |Gamma_i| |phidot_i,perp| <= 0 (note §B.4).

Parameter array ``p`` (float64, length ``N_TIDE_PARAMS``), indices below. Inside the packed effect
array of a model (mutual_potential/effects) the block starts at ``TIDE_BLOCK``: the tides are the first
built-in effect (the secondary-frame band events, kernels/simple_bframe.py, read it there).
"""
import math

import numpy as np
from numba import njit

from .frames import cross_s

TP_K_A = 0       # 1.5 (k_A/Q_A) G M_B^2 R_A^5  [N m^7]
TP_TAU_A = 1     # band time tau_A [s]
TP_IZ_A = 2      # largest principal moment of A [kg m^2]
TP_K_B = 3       # 1.5 (k_B/Q_B) G M_A^2 R_B^5  [N m^7]
TP_TAU_B = 4     # band time tau_B [s]
TP_IZ_B = 5      # largest principal moment of B [kg m^2]
TP_BAND = 6      # 0 = "none" (pure sign), 1 = "jacobson-scheeres" linear band
TP_ON_A = 7      # 1.0 tide raised on A enabled, else 0.0
TP_ON_B = 8      # 1.0 tide raised on B enabled, else 0.0
TP_MRED = 9      # reduced mass m = M_A M_B/(M_A+M_B) [kg]
TP_MEASURE = 10  # band variable: 0 = |phidot_perp| ("perpendicular"), 1 = |phidot| ("full", GUBAS)
N_TIDE_PARAMS = 11
#: offset of the tidal parameters in a model's packed effect array (length prefix at 0)
TIDE_BLOCK = 1

MEASURE_PERPENDICULAR = 0
MEASURE_FULL = 1

BAND_NONE = 0
BAND_JACOBSON_SCHEERES = 1


@njit(cache=True, inline="always")
def orbit_rate_s(rx, ry, rz, vx, vy, vz):
    """(w_orb (3), 1/r^2): the orbit's angular velocity ``w_orb = R x V / r^2`` [rad/s] (note §B.2)
    and 1/r^2 [m^-2], in the frame of R [m] and V [m/s]."""
    ir2 = 1.0 / (rx * rx + ry * ry + rz * rz)
    hx, hy, hz = cross_s(rx, ry, rz, vx, vy, vz)
    return hx * ir2, hy * ir2, hz * ir2, ir2


@njit(cache=True, inline="always")
def perp_part_s(px, py, pz, rx, ry, rz, ir2):
    """The part of the relative spin phidot = (px, py, pz) normal to R (ir2 = 1/|R|^2): phidot_perp
    (note §B.2; a spin about the line of centres raises no bulge lag)."""
    pr = (px * rx + py * ry + pz * rz) * ir2
    return px - pr * rx, py - pr * ry, pz - pr * rz


@njit(cache=True, inline="always")
def perp_spin_s(rx, ry, rz, vx, vy, vz, wx, wy, wz):
    """phidot_perp (3-tuple) [rad/s] of a body with inertial spin w, in the frame of the inputs:
    ``phidot = w - w_orb`` (:func:`orbit_rate_s`) less its part along R (:func:`perp_part_s`). The
    torque (:func:`tidal_at`) is built from the same two pieces; this is the form for the callers that
    need only phidot_perp: the band events (kernels/simple_bframe.py) and the step placement at the
    reversals (kernels/reversal.py)."""
    ox, oy, oz, ir2 = orbit_rate_s(rx, ry, rz, vx, vy, vz)
    return perp_part_s(wx - ox, wy - oy, wz - oz, rx, ry, rz, ir2)


@njit(cache=True, inline="always")
def band_halfwidth_s(rx, ry, rz, K, tau, Iz):
    """Band half-width delta = Gamma0 tau / Iz = K tau / (Iz r^6) [rad/s] at separation R (note §B.3)."""
    r2 = rx * rx + ry * ry + rz * rz
    return K * tau / (Iz * r2 * r2 * r2)


@njit(cache=True, inline="always")
def _one_body(K, tau, Iz, band, measure, ir6, px, py, pz, qx, qy, qz):
    """Tidal torque vector on one body from its relative spin phidot = (px, py, pz) and its part
    normal to R, phidot_perp = (qx, qy, qz) [rad/s]."""
    nperp = math.sqrt(qx * qx + qy * qy + qz * qz)
    if nperp == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    g0 = K * ir6
    mag = g0
    if band == BAND_JACOBSON_SCHEERES:
        if measure == MEASURE_FULL:
            w = math.sqrt(px * px + py * py + pz * pz)
        else:
            w = nperp
        if w <= g0 * tau / Iz:
            mag = Iz * w / tau
    s = -mag / nperp
    return s * qx, s * qy, s * qz, mag * nperp


@njit(cache=True, inline="always")
def tidal_at(rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, p, o):
    """Scalar core, parameters at ``p[o:o + N_TIDE_PARAMS]``: returns (GAx, GAy, GAz, GBx, GBy, GBz,
    gx, gy, gz, power), vectors in the common frame of the inputs, power = dE/dt [W] <= 0."""
    ox, oy, oz, ir2 = orbit_rate_s(rx, ry, rz, vx, vy, vz)
    ir6 = ir2 * ir2 * ir2
    band = int(p[o + TP_BAND])
    measure = int(p[o + TP_MEASURE])
    GAx = GAy = GAz = 0.0
    GBx = GBy = GBz = 0.0
    power = 0.0
    if p[o + TP_ON_A] != 0.0:
        px, py, pz = wax - ox, way - oy, waz - oz
        qx, qy, qz = perp_part_s(px, py, pz, rx, ry, rz, ir2)
        GAx, GAy, GAz, pa = _one_body(p[o + TP_K_A], p[o + TP_TAU_A], p[o + TP_IZ_A], band, measure, ir6,
                                      px, py, pz, qx, qy, qz)
        power -= pa
    if p[o + TP_ON_B] != 0.0:
        px, py, pz = wbx - ox, wby - oy, wbz - oz
        qx, qy, qz = perp_part_s(px, py, pz, rx, ry, rz, ir2)
        GBx, GBy, GBz, pb = _one_body(p[o + TP_K_B], p[o + TP_TAU_B], p[o + TP_IZ_B], band, measure, ir6,
                                      px, py, pz, qx, qy, qz)
        power -= pb
    Gox, Goy, Goz = -(GAx + GBx), -(GAy + GBy), -(GAz + GBz)
    cx, cy, cz = cross_s(Gox, Goy, Goz, rx, ry, rz)
    f = ir2 / p[o + TP_MRED]
    return GAx, GAy, GAz, GBx, GBy, GBz, cx * f, cy * f, cz * f, power


@njit(cache=True, inline="always")
def tidal_s(rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, p):
    """:func:`tidal_at` with the parameters at the start of ``p``."""
    return tidal_at(rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, p, 0)


@njit(cache=True, inline="always")
def tide_effect(ep, o, rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, wbbx, wbby, wbbz, RB,
                IB1, IB2, IB3, m):
    """The tides as an effect (kernels/effect_chain.py protocol): every vector in the common frame C
    (the kernel is frame-covariant, note §B.2); torques on A and B in C, none in B body components,
    the orbit acceleration gamma_orb in C, power = dE/dt [W]."""
    GAx, GAy, GAz, GBx, GBy, GBz, gx, gy, gz, P = tidal_at(rx, ry, rz, vx, vy, vz, wax, way, waz,
                                                          wbx, wby, wbz, ep, o)
    return GAx, GAy, GAz, GBx, GBy, GBz, 0.0, 0.0, 0.0, gx, gy, gz, P


@njit(cache=True)
def tidal_torques(R_N, V_N, wA_N, wB_N, p):
    """Tidal torques (Gamma_A_N [N m], Gamma_B_N [N m], gamma_orb_N [m s^-2]), all in N (module docstring)."""
    o = tidal_s(R_N[0], R_N[1], R_N[2], V_N[0], V_N[1], V_N[2],
                wA_N[0], wA_N[1], wA_N[2], wB_N[0], wB_N[1], wB_N[2], p)
    return (np.array([o[0], o[1], o[2]]), np.array([o[3], o[4], o[5]]),
            np.array([o[6], o[7], o[8]]))


@njit(cache=True)
def tidal_power(R_N, V_N, wA_N, wB_N, p):
    """dE/dt of the tides [W] = -sum_i |Gamma_i| |phidot_i,perp| (note §B.4 identity, closed form)."""
    o = tidal_s(R_N[0], R_N[1], R_N[2], V_N[0], V_N[1], V_N[2],
                wA_N[0], wA_N[1], wA_N[2], wB_N[0], wB_N[1], wB_N[2], p)
    return o[9]


def tide_coefficient(qk: float, G: float, M_partner: float, R_body: float) -> float:
    """K_i = 1.5 (k_i/Q_i) G M_j^2 R_i^5 [N m^7], so that Gamma0_i = K_i / r^6 (note §B.1).

    qk: Q_i/k_i (dimensionless), G [m^3 kg^-1 s^-2], M_partner = M_j [kg], R_body = R_i [m]
    (volume-equivalent radius).
    """
    return 1.5 / qk * G * M_partner ** 2 * R_body ** 5


def band_time(G: float, density: float) -> float:
    """tau_i = sqrt(6 / (pi G rho_i)) [s] (note §B.3)."""
    return float(np.sqrt(6.0 / (np.pi * G * density)))
