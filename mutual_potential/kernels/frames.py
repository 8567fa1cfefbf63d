"""Rotation kernels: quaternions, direction-cosine matrices, 1-2-3 Euler angles, synchronous frame.

Conventions (DESIGN.md "Units and conventions"): quaternions are scalar-first ``(w, x, y, z)``;
``R(q)`` maps body components to inertial (N) components, ``x_N = R(q) x_body``.
Euler angles follow note §E.6: passive axis rotations ``R1, R2, R3`` and
``D = [B <- O] = R3(t3) R2(t2) R1(t1)``.

The ``*_s`` functions take and return plain floats/tuples (no allocation) for use inside
right-hand sides; the array functions are thin wrappers for everything else.
"""
import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def dcm_from_quat_s(w, x, y, z):
    """DCM (body -> N) of the unit quaternion (w, x, y, z), row-major 9-tuple. Input must be unit."""
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


@njit(cache=True, inline="always")
def mv_s(M, x, y, z):
    """M @ (x, y, z) for a row-major 9-tuple M."""
    return (M[0] * x + M[1] * y + M[2] * z,
            M[3] * x + M[4] * y + M[5] * z,
            M[6] * x + M[7] * y + M[8] * z)


@njit(cache=True, inline="always")
def mtv_s(M, x, y, z):
    """M^T @ (x, y, z) for a row-major 9-tuple M."""
    return (M[0] * x + M[3] * y + M[6] * z,
            M[1] * x + M[4] * y + M[7] * z,
            M[2] * x + M[5] * y + M[8] * z)


@njit(cache=True, inline="always")
def cross_s(ax, ay, az, bx, by, bz):
    """a x b."""
    return (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)


@njit(cache=True, inline="always")
def quat_deriv_s(w, x, y, z, ox, oy, oz):
    """q' = 1/2 q (x) (0, omega_body) for body -> N quaternion q and body-frame rate omega [rad/s]."""
    return (0.5 * (-x * ox - y * oy - z * oz),
            0.5 * (w * ox + y * oz - z * oy),
            0.5 * (w * oy + z * ox - x * oz),
            0.5 * (w * oz + x * oy - y * ox))


@njit(cache=True)
def quat_to_dcm(q):
    """3x3 DCM R(q) (body -> N) of a quaternion (normalised first)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    M = dcm_from_quat_s(q[0] / n, q[1] / n, q[2] / n, q[3] / n)
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = M[3 * i + j]
    return out


@njit(cache=True)
def dcm_to_quat(R):
    """Unit quaternion (w >= 0) of a proper rotation matrix R (body -> N); Shepperd's method."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    q = np.empty(4)
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        for i in range(4):
            q[i] = -q[i]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] /= n
    return q


@njit(cache=True)
def quat_mult(p, q):
    """Hamilton product p (x) q of scalar-first quaternions; R(p (x) q) = R(p) R(q)."""
    out = np.empty(4)
    out[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3]
    out[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2]
    out[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1]
    out[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]
    return out


@njit(cache=True)
def quat_deriv(q, w, out):
    """Write q' = 1/2 q (x) (0, w) into out (4,). q: body -> N quaternion, w: body-frame rate [rad/s]."""
    d = quat_deriv_s(q[0], q[1], q[2], q[3], w[0], w[1], w[2])
    for i in range(4):
        out[i] = d[i]


@njit(cache=True)
def rot1(t):
    """Passive rotation about x by t [rad] (note §E.6)."""
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


@njit(cache=True)
def rot2(t):
    """Passive rotation about y by t [rad] (note §E.6)."""
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


@njit(cache=True)
def rot3(t):
    """Passive rotation about z by t [rad] (note §E.6)."""
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


@njit(cache=True)
def dcm_from_euler123(t1, t2, t3):
    """D = R3(t3) R2(t2) R1(t1) (passive, note §E.6): maps reference-frame components to body components."""
    return rot3(t3) @ (rot2(t2) @ rot1(t1))


@njit(cache=True, inline="always")
def euler123_from_dcm_s(D11, D21, D31, D32, D33):
    """(t1, t2, t3) from the needed entries of D = R3 R2 R1 (note §E.6); t2 clipped to [-pi/2, pi/2]."""
    s2 = D31
    if s2 > 1.0:
        s2 = 1.0
    elif s2 < -1.0:
        s2 = -1.0
    return (math.atan2(-D32, D33), math.asin(s2), math.atan2(-D21, D11))


@njit(cache=True)
def euler123_from_dcm(D):
    """1-2-3 angles (roll t1, pitch t2, yaw t3) [rad] of D = R3(t3) R2(t2) R1(t1) (note §E.6):
    t1 = atan2(-D32, D33), t2 = asin(D31), t3 = atan2(-D21, D11)."""
    a = euler123_from_dcm_s(D[0, 0], D[1, 0], D[2, 0], D[2, 1], D[2, 2])
    return np.array([a[0], a[1], a[2]])


@njit(cache=True)
def synchronous_frame(R_N, V_N, sign):
    """Synchronous (orbit) frame O as a 3x3 matrix whose rows are o1, o2, o3 in N components (note §E.6).

    o1 = sign * unit(-R) (sign=+1: from the secondary toward the primary, "to-primary"; sign=-1:
    "from-primary"), o3 = unit(R x V) (orbit normal), o2 = o3 x o1. R_N: secondary relative to
    primary [m], V_N: inertial relative velocity [m/s]. The matrix maps N components to O components.
    """
    r = math.sqrt(R_N[0] ** 2 + R_N[1] ** 2 + R_N[2] ** 2)
    o1x, o1y, o1z = -sign * R_N[0] / r, -sign * R_N[1] / r, -sign * R_N[2] / r
    hx, hy, hz = cross_s(R_N[0], R_N[1], R_N[2], V_N[0], V_N[1], V_N[2])
    h = math.sqrt(hx * hx + hy * hy + hz * hz)
    o3x, o3y, o3z = hx / h, hy / h, hz / h
    o2x, o2y, o2z = cross_s(o3x, o3y, o3z, o1x, o1y, o1z)
    return np.array([[o1x, o1y, o1z], [o2x, o2y, o2z], [o3x, o3y, o3z]])
