"""Non-principal-axis (NPA) dissipation of the secondary as an effective torque (Meyer+23 §3.2; note §C).

All vectors in **B body components**; ``w`` = secondary angular velocity [rad/s], ``I = (A, B, C)``
principal moments [kg m^2], ``H = I w``, ``L = |H|``, ``T = 1/2 w . I w`` [J].

Rate models (``p[NP_RATE]``):

* 0 "sharma-relaxation" (note §C.2 substitute; the Breiter et al. 2012 Psi was not retrievable):
  ``Edot = -(T - L^2/(2C)) / T_d``, ``T_d = D muQ / (rho a^2 Omega^3)``, ``Omega = |w|``.
  The constant ``p[NP_COEF] = rho a^2 / (D muQ)`` [s] is precomputed, so
  ``Edot = -(T - L^2/2C) * coef * Omega^3`` [W].
* 1 "prescribed": ``Edot = p[NP_EDOT]`` [W] (<= 0), for tests.

Directions (``p[NP_DIR]``):

* 0 "paper" (note §C.4): ``kappa = H x z``, ``G_hat = unit(H x kappa)`` (= unit(Hz H - L^2 z)),
  ``Gamma = Edot / (w . G_hat) * G_hat``. It preserves ``|H|`` and gives ``w . Gamma = Edot``.
  Regularisation (ours; the paper's handling is UNVERIFIED): ``w . G_hat`` vanishes when ``Hz = 0``
  (periodically in long-axis mode). Since ``|w . G_hat| <= |w_perp|`` (``w_perp`` = part of ``w``
  normal to ``H``), we switch to the perpendicular form whenever
  ``|w . G_hat| < |w_perp| / p[NP_SWITCH]``. Both forms give the same ``Edot`` and keep ``|H|``, so
  the switch only changes the direction in which ``H`` is turned inside the body; the torque magnitude
  is bounded by ``p[NP_SWITCH] * |Edot| / |w_perp|``.
* 1 "perpendicular": ``Gamma = Edot * w_perp / |w_perp|^2`` (non-singular; departs from the paper).

Zero torque when ``Edot = 0``, ``|w_perp| = 0`` (rotation about a principal axis) or ``H || z``.
"""
import math

import numpy as np
from numba import njit

NP_ON = 0        # 1.0 enabled
NP_RATE = 1      # 0 sharma-relaxation, 1 prescribed
NP_EDOT = 2      # prescribed Edot [W] (<= 0)
NP_COEF = 3      # rho a^2 / (D muQ) [s]
NP_DIR = 4       # 0 paper, 1 perpendicular
NP_SWITCH = 5    # paper -> perpendicular switch ratio (> 1)
N_NPA_PARAMS = 6

RATE_SHARMA = 0
RATE_PRESCRIBED = 1
DIR_PAPER = 0
DIR_PERPENDICULAR = 1


@njit(cache=True, inline="always")
def npa_rate_at(wx, wy, wz, A, B, C, p, o):
    """Edot [W] (<= 0) of the chosen rate model for body rate w [rad/s] and moments (A, B, C);
    parameters at ``p[o:o + N_NPA_PARAMS]``."""
    if p[o + NP_ON] == 0.0:
        return 0.0
    if int(p[o + NP_RATE]) == RATE_PRESCRIBED:
        return p[o + NP_EDOT]
    Hx, Hy, Hz = A * wx, B * wy, C * wz
    L2 = Hx * Hx + Hy * Hy + Hz * Hz
    T = 0.5 * (Hx * wx + Hy * wy + Hz * wz)
    exc = T - 0.5 * L2 / C
    if exc <= 0.0:
        return 0.0
    om = math.sqrt(wx * wx + wy * wy + wz * wz)
    return -exc * p[o + NP_COEF] * om * om * om


@njit(cache=True, inline="always")
def npa_rate_s(wx, wy, wz, A, B, C, p):
    """:func:`npa_rate_at` with the parameters at the start of ``p``."""
    return npa_rate_at(wx, wy, wz, A, B, C, p, 0)


@njit(cache=True, inline="always")
def npa_torque_power_at(wx, wy, wz, A, B, C, p, o):
    """Effective NPA torque (Gx, Gy, Gz) [N m] in B components (module docstring) and its power
    w . Gamma [W]: Edot wherever the torque is applied, 0 where it vanishes (principal-axis
    rotation, H || z, L = 0). Parameters at ``p[o:o + N_NPA_PARAMS]``."""
    edot = npa_rate_at(wx, wy, wz, A, B, C, p, o)
    if edot == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    Hx, Hy, Hz = A * wx, B * wy, C * wz
    L2 = Hx * Hx + Hy * Hy + Hz * Hz
    if L2 == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    wH = (wx * Hx + wy * Hy + wz * Hz) / L2
    px, py, pz = wx - wH * Hx, wy - wH * Hy, wz - wH * Hz        # w_perp (normal to H)
    np2 = px * px + py * py + pz * pz
    if np2 == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if int(p[o + NP_DIR]) == DIR_PAPER:
        Hp2 = Hx * Hx + Hy * Hy
        if Hp2 == 0.0:
            return 0.0, 0.0, 0.0, 0.0
        gn = math.sqrt(Hp2 * L2)                                   # |H x (H x z)| = |H_perp_z| L
        gx, gy, gz = Hz * Hx / gn, Hz * Hy / gn, -Hp2 / gn         # unit(Hz H - L^2 z)
        s = wx * gx + wy * gy + wz * gz
        if abs(s) * p[o + NP_SWITCH] >= math.sqrt(np2):
            f = edot / s
            return f * gx, f * gy, f * gz, edot
    f = edot / np2
    return f * px, f * py, f * pz, edot


@njit(cache=True, inline="always")
def npa_torque_s(wx, wy, wz, A, B, C, p):
    """Effective NPA torque (Gx, Gy, Gz) [N m] in B components (module docstring)."""
    gx, gy, gz, _ = npa_torque_power_at(wx, wy, wz, A, B, C, p, 0)
    return gx, gy, gz


@njit(cache=True, inline="always")
def npa_effect(ep, o, rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, wbbx, wbby, wbbz, RB,
               IB1, IB2, IB3, m):
    """NPA damping as an effect (kernels/effect_chain.py protocol): a torque on B in B body components
    from the body rate (wbbx, wbby, wbbz) and the principal moments IB*; power = w . Gamma [W]."""
    gx, gy, gz, P = npa_torque_power_at(wbbx, wbby, wbbz, IB1, IB2, IB3, ep, o)
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, gx, gy, gz, 0.0, 0.0, 0.0, P


@njit(cache=True)
def npa_torque(w, I, p):
    """Effective NPA torque [N m], B components, for body rate w [rad/s] and moments I (3,) [kg m^2]."""
    o = npa_torque_s(w[0], w[1], w[2], I[0], I[1], I[2], p)
    return np.array([o[0], o[1], o[2]])


@njit(cache=True)
def npa_rate(w, I, p):
    """Edot [W] (<= 0) of the NPA rate model."""
    return npa_rate_s(w[0], w[1], w[2], I[0], I[1], I[2], p)
