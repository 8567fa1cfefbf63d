"""Per-sample output diagnostics shared by every model (DESIGN.md "Output contract"; note §E.3, E.6–E.9).

Inputs: samples ``Y`` (n, 20) in the state layout of mutual_potential/state.py, the model's mutual
potential energy ``Vpot`` (n,) [J], ``G`` [m^3 kg^-1 s^-2], masses ``MA, MB`` [kg], principal moments
``IA, IB`` (3,) [kg m^2] (body frames are principal), and ``sync_sign`` (+1: synchronous x axis from
the secondary toward the primary, "to-primary"; -1: "from-primary").

Columns (``DIAG_COLUMNS`` order; quaternions are renormalised first):

* roll, pitch, yaw [rad]: 1-2-3 angles of D = [B <- O] = R(QB)^T O^T, O the synchronous frame
  (kernels.frames.synchronous_frame; note §E.6).
* libration [rad]: arccos(x_B . rhat_{B->A}) (note §E.7; independent of sync_sign);
  libration_signed [rad]: -atan2(y, x) with (x, y, z) = d = -R(QB)^T R (B components).
* separation |R| [m]; osculating a [m], e, inc [rad] w.r.t. the N x-y plane with mu = G (MA+MB)
  (note §E.8; a = 1/(2/r - v^2/mu)).
* energies [J] (note §E.9): orbit = 1/2 m |V|^2 + V; secondary = 1/2 wB.IB wB; primary = 1/2 wA.IA wA;
  free = orbit + secondary; total = free + primary;
  min = 1/2 C_B thetadot^2(r), thetadot^2 = mu/r^3 [1 + 3/(2 r^2) (Ibz + Iby - 2 Ibx)], Ib = IB/MB
  (Scheeres 2009; Meyer+23 §6.1; note §E.3); excess = |secondary - min|; potential = V.
* H = m R x V + R(QA) IA wA + R(QB) IB wB [kg m^2 s^-1], N components.
* the state itself (R, V, QA, WA, QB, WB), quaternions normalised.
"""
import math

import numpy as np
from numba import njit

from .frames import cross_s, dcm_from_quat_s, euler123_from_dcm_s, mtv_s, mv_s

DIAG_COLUMNS = (
    "roll_rad", "pitch_rad", "yaw_rad", "libration_rad", "libration_signed_rad", "separation_m",
    "a_m", "e", "inc_rad", "energy_orbit_J", "energy_secondary_J", "energy_primary_J",
    "energy_free_J", "energy_total_J", "energy_min_J", "energy_excess_J", "energy_potential_J",
    "Hx", "Hy", "Hz", "rx_m", "ry_m", "rz_m", "vx_m_s", "vy_m_s", "vz_m_s",
    "qA_w", "qA_x", "qA_y", "qA_z", "wA_x", "wA_y", "wA_z",
    "qB_w", "qB_x", "qB_y", "qB_z", "wB_x", "wB_y", "wB_z",
)
N_DIAG = len(DIAG_COLUMNS)


@njit(cache=True, inline="always")
def _acos_clamped(c):
    """acos(c) [rad] with c clamped to [-1, 1] (a cosine from a ratio of norms can exceed 1 by rounding)."""
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    return math.acos(c)


@njit(cache=True, nogil=True)
def diagnostics_kernel(Y, Vpot, G, MA, MB, IA, IB, sync_sign, out):
    """Fill out (n, N_DIAG) with the DIAG_COLUMNS of every sample (see module docstring)."""
    n = Y.shape[0]
    mu = G * (MA + MB)
    m = MA * MB / (MA + MB)
    Ibx, Iby, Ibz = IB[0] / MB, IB[1] / MB, IB[2] / MB
    for k in range(n):
        y = Y[k]
        rx, ry, rz = y[0], y[1], y[2]
        vx, vy, vz = y[3], y[4], y[5]
        na = math.sqrt(y[6] ** 2 + y[7] ** 2 + y[8] ** 2 + y[9] ** 2)
        aw, ax, ay, az = y[6] / na, y[7] / na, y[8] / na, y[9] / na
        nb = math.sqrt(y[13] ** 2 + y[14] ** 2 + y[15] ** 2 + y[16] ** 2)
        bw, bx, by, bz = y[13] / nb, y[14] / nb, y[15] / nb, y[16] / nb
        wax, way, waz = y[10], y[11], y[12]
        wbx, wby, wbz = y[17], y[18], y[19]
        RA = dcm_from_quat_s(aw, ax, ay, az)
        RB = dcm_from_quat_s(bw, bx, by, bz)
        r2 = rx * rx + ry * ry + rz * rz
        r = math.sqrt(r2)
        v2 = vx * vx + vy * vy + vz * vz
        hx, hy, hz = cross_s(rx, ry, rz, vx, vy, vz)
        hn = math.sqrt(hx * hx + hy * hy + hz * hz)
        # synchronous frame rows (N components)
        o1x, o1y, o1z = -sync_sign * rx / r, -sync_sign * ry / r, -sync_sign * rz / r
        o3x, o3y, o3z = hx / hn, hy / hn, hz / hn
        o2x, o2y, o2z = cross_s(o3x, o3y, o3z, o1x, o1y, o1z)
        # D = RB^T O^T: D[i, j] = (B axis i) . (O axis j); B axis i (N comps) = column i of RB
        D11 = RB[0] * o1x + RB[3] * o1y + RB[6] * o1z
        D21 = RB[1] * o1x + RB[4] * o1y + RB[7] * o1z
        D31 = RB[2] * o1x + RB[5] * o1y + RB[8] * o1z
        D32 = RB[2] * o2x + RB[5] * o2y + RB[8] * o2z
        D33 = RB[2] * o3x + RB[5] * o3y + RB[8] * o3z
        t1, t2, t3 = euler123_from_dcm_s(D11, D21, D31, D32, D33)
        out[k, 0] = t1
        out[k, 1] = t2
        out[k, 2] = t3
        # libration (B components of d = primary relative to secondary)
        dx, dy, dz = mtv_s(RB, -rx, -ry, -rz)
        out[k, 3] = _acos_clamped(dx / r)
        out[k, 4] = -math.atan2(dy, dx)
        out[k, 5] = r
        # osculating elements
        a = 1.0 / (2.0 / r - v2 / mu)
        cx, cy, cz = cross_s(vx, vy, vz, hx, hy, hz)
        ex, ey, ez = cx / mu - rx / r, cy / mu - ry / r, cz / mu - rz / r
        out[k, 6] = a
        out[k, 7] = math.sqrt(ex * ex + ey * ey + ez * ez)
        out[k, 8] = _acos_clamped(hz / hn)
        # energies
        V = Vpot[k]
        Eorb = 0.5 * m * v2 + V
        EB = 0.5 * (IB[0] * wbx * wbx + IB[1] * wby * wby + IB[2] * wbz * wbz)
        EA = 0.5 * (IA[0] * wax * wax + IA[1] * way * way + IA[2] * waz * waz)
        th2 = mu / (r2 * r) * (1.0 + 1.5 / r2 * (Ibz + Iby - 2.0 * Ibx))
        Emin = 0.5 * IB[2] * th2
        out[k, 9] = Eorb
        out[k, 10] = EB
        out[k, 11] = EA
        out[k, 12] = Eorb + EB
        out[k, 13] = Eorb + EB + EA
        out[k, 14] = Emin
        out[k, 15] = abs(EB - Emin)
        out[k, 16] = V
        # angular momentum in N
        HAx, HAy, HAz = mv_s(RA, IA[0] * wax, IA[1] * way, IA[2] * waz)
        HBx, HBy, HBz = mv_s(RB, IB[0] * wbx, IB[1] * wby, IB[2] * wbz)
        out[k, 17] = m * hx + HAx + HBx
        out[k, 18] = m * hy + HAy + HBy
        out[k, 19] = m * hz + HAz + HBz
        for i in range(6):
            out[k, 20 + i] = y[i]
        out[k, 26] = aw
        out[k, 27] = ax
        out[k, 28] = ay
        out[k, 29] = az
        out[k, 30] = wax
        out[k, 31] = way
        out[k, 32] = waz
        out[k, 33] = bw
        out[k, 34] = bx
        out[k, 35] = by
        out[k, 36] = bz
        out[k, 37] = wbx
        out[k, 38] = wby
        out[k, 39] = wbz


@njit(cache=True, nogil=True)
def total_energy(Y, Vpot, MA, MB, IA, IB):
    """Total mechanical energy [J] of each sample: 1/2 m V^2 + V + 1/2 wA.IA wA + 1/2 wB.IB wB."""
    n = Y.shape[0]
    m = MA * MB / (MA + MB)
    out = np.empty(n)
    for k in range(n):
        y = Y[k]
        out[k] = (0.5 * m * (y[3] ** 2 + y[4] ** 2 + y[5] ** 2) + Vpot[k]
                  + 0.5 * (IA[0] * y[10] ** 2 + IA[1] * y[11] ** 2 + IA[2] * y[12] ** 2)
                  + 0.5 * (IB[0] * y[17] ** 2 + IB[1] * y[18] ** 2 + IB[2] * y[19] ** 2))
    return out
