"""Rigid-body rotational kinematics and dynamics shared by all models (DESIGN.md "Rigid bodies").

Euler's equations in a principal body frame with diagonal inertia ``I = (I1, I2, I3)`` [kg m^2]:
``I w' = -w x (I w) + M`` (note §0 sign convention), ``w`` body-frame angular velocity [rad/s],
``M`` total external torque on the body about its centre of mass, body components [N m].
Attitude: ``q' = 1/2 q (x) (0, w)`` (see frames.quat_deriv_s).
"""
from numba import njit


@njit(cache=True, inline="always")
def euler_s(I1, I2, I3, wx, wy, wz, Mx, My, Mz):
    """Body-frame angular acceleration (w1', w2', w3') [rad s^-2] from Euler's equations."""
    return ((Mx + (I2 - I3) * wy * wz) / I1,
            (My + (I3 - I1) * wz * wx) / I2,
            (Mz + (I1 - I2) * wx * wy) / I3)
