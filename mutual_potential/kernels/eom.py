"""Equations of motion shared by every model: the one place where gravity, tides and NPA are put
together into dy/dt (DESIGN.md "The one state vector"; Meyer+23 §3.4 for the simple model, note §D.9
for the F2BP). A model supplies only its mutual gravity; everything else here is common, so the
simple and the high-fidelity model cannot drift apart in their dissipation or rigid-body terms.

State (mutual_potential/state.py): ``R``, ``V`` in N; ``QA``, ``WA`` (A body); ``QB``, ``WB`` (B body).

* relative motion: ``dR/dt = V``, ``dV/dt = F_N / m + a_eff`` with ``F_N`` the gravitational force
  on B [N] (N components), ``m`` the reduced mass [kg] and ``a_eff`` the effects' orbit acceleration
  (the tidal gamma_orb, kernels.tides, note §B.4, which keeps the total angular momentum exact);
* primary: ``I_A dWA/dt = -WA x I_A WA + M_A + R(QA)^T Gamma_A`` (A body components);
* secondary: ``I_B dWB/dt = -WB x I_B WB + M_B + R(QB)^T Gamma_B + Gamma_b`` (B body components;
  Gamma_b the effects' body-frame torques, e.g. NPA from kernels.npa, note §C.4);
* attitudes: ``q' = 1/2 q (x) (0, w)`` for both bodies (quaternions normalised by the caller).

``Gamma_A``, ``Gamma_B``, ``Gamma_b`` and ``a_eff`` are the sums over every registered effect
(kernels/effect_chain.py: one packed parameter array ``ep``, one compiled sum ``esum``), summed
in the inertial frame and rotated once, so adding an effect changes nothing here.
"""
import math

from numba import njit


from .frames import cross_s, dcm_from_quat_s, mtv_s, mv_s, quat_deriv_s
from .rigid import euler_s


@njit(cache=True, inline="always")
def _put3(out, i, v):
    """out[i:i + 3] = v (a 3-tuple)."""
    out[i] = v[0]
    out[i + 1] = v[1]
    out[i + 2] = v[2]


@njit(cache=True, inline="always")
def _put_body_rates(out, iq, iw, q, w, I, M):
    """The rigid-body rows of one body into ``out``: ``q' = 1/2 q (x) (0, w)`` at ``out[iq:iq + 4]``
    and Euler's equations ``I dw/dt = -w x I w + M`` at ``out[iw:iw + 3]`` (q normalised (w, x, y, z),
    w [rad/s] and M [N m] in the body's principal frame, I its principal moments [kg m^2])."""
    qd = quat_deriv_s(q[0], q[1], q[2], q[3], w[0], w[1], w[2])
    out[iq] = qd[0]
    out[iq + 1] = qd[1]
    out[iq + 2] = qd[2]
    out[iq + 3] = qd[3]
    _put3(out, iw, euler_s(I[0], I[1], I[2], w[0], w[1], w[2], M[0], M[1], M[2]))


@njit(cache=True, inline="always")
def assemble_rhs_s(y, qa, qb, RA, RB, F, MA, MB, m, IA, IB, ep, esum, out):
    """Write dy/dt (20,) into ``out``.

    y: state (20,); qa, qb: the *normalised* quaternions (w, x, y, z) of A and B; RA, RB: their
    body -> N DCMs as row-major 9-tuples; F = (fx, fy, fz): gravitational force on B [N], N
    components; MA: gravitational torque on A [N m], A body components; MB: on B [N m], B body
    components; m: reduced mass [kg]; IA, IB: principal moments (3-tuples) [kg m^2]; ep: the packed
    effect parameters and esum: their compiled sum (kernels.effect_chain.make_effects_sum),
    evaluated with C = N.
    """
    fx, fy, fz = F
    MAx, MAy, MAz = MA
    MBx, MBy, MBz = MB
    IB1, IB2, IB3 = IB
    rx, ry, rz = y[0], y[1], y[2]
    vx, vy, vz = y[3], y[4], y[5]
    wax, way, waz = y[10], y[11], y[12]
    wbx, wby, wbz = y[17], y[18], y[19]
    # every registered effect, inertial components of every vector (C = N; note §B.2)
    waNx, waNy, waNz = mv_s(RA, wax, way, waz)
    wbNx, wbNy, wbNz = mv_s(RB, wbx, wby, wbz)
    GAx, GAy, GAz, GBx, GBy, GBz, Nx, Ny, Nz, tgx, tgy, tgz, _ = esum(
        ep, rx, ry, rz, vx, vy, vz, waNx, waNy, waNz, wbNx, wbNy, wbNz, wbx, wby, wbz, RB,
        IB1, IB2, IB3, m)
    GAbx, GAby, GAbz = mtv_s(RA, GAx, GAy, GAz)
    GBbx, GBby, GBbz = mtv_s(RB, GBx, GBy, GBz)
    _put3(out, 0, (vx, vy, vz))
    im = 1.0 / m
    _put3(out, 3, (fx * im + tgx, fy * im + tgy, fz * im + tgz))
    _put_body_rates(out, 6, 10, qa, (wax, way, waz), IA, (MAx + GAbx, MAy + GAby, MAz + GAbz))
    _put_body_rates(out, 13, 17, qb, (wbx, wby, wbz), IB, (MBx + GBbx + Nx, MBy + GBby + Ny, MBz + GBbz + Nz))


_IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@njit(cache=True, inline="always")
def assemble_bframe_rhs_s(z, F, MB, m, IA, IB, ep, esum, out):
    """dz/dt (16,) of the secondary-frame form of a model with an isotropic primary into ``out``.

    Secondary-frame state (kernels/simple_bframe.py; the paper's formulation, Meyer+23 §3.4, plus the
    secondary's attitude): ``z = (r, v, wA, wB, qB)`` with ``r`` = R and ``v`` = V (the *inertial*
    relative position and velocity) in B components, ``wA`` the primary's spin in **N** components,
    ``wB`` the secondary's spin (B components) and ``qB`` its attitude (B -> N).
    F = (fx, fy, fz): gravitational force on B [N], B components; MB: gravitational torque on B
    [N m], B components; m: reduced mass [kg]; IA: the primary's (isotropic) moment [kg m^2];
    IB: principal moments of B (3-tuple) [kg m^2]; ep, esum: the packed effect parameters and their
    compiled sum (kernels.effect_chain.make_effects_sum), evaluated with C = B.

    With the frame B rotating at wB, the inertial derivative of a vector x seen in B components is
    ``dx/dt|_B = dx/dt|_N - wB x x``. Hence (the same physics as :func:`assemble_rhs_s`):

    * ``dr/dt = v - wB x r``; ``dv/dt = F/m + a_eff - wB x v`` (a_eff: the effects' orbit
      acceleration, e.g. the tidal gamma_orb);
    * ``dwA/dt = R(qB) Gamma_A / IA`` (isotropic primary: I_A dw/dt = Gamma_A in an inertial frame; a
      sphere feels no gravitational torque);
    * Euler's equations for wB with ``M_B + Gamma_B + Gamma_b`` (Gamma_b: body-frame effect torques
      such as NPA); ``qB' = 1/2 qB (x) (0, wB)``.

    The effects are called with every vector in B components (``wA`` rotated into B with the
    normalised qB; frame-covariant kernels, note §B.2) and return torques and accelerations in B.
    """
    fx, fy, fz = F
    IB1, IB2, IB3 = IB
    rx, ry, rz = z[0], z[1], z[2]
    vx, vy, vz = z[3], z[4], z[5]
    wbx, wby, wbz = z[9], z[10], z[11]
    bw, bx, by, bz = z[12], z[13], z[14], z[15]
    nb = 1.0 / math.sqrt(bw * bw + bx * bx + by * by + bz * bz)
    RB = dcm_from_quat_s(bw * nb, bx * nb, by * nb, bz * nb)
    wax, way, waz = mtv_s(RB, z[6], z[7], z[8])
    GAx, GAy, GAz, GBx, GBy, GBz, Nx, Ny, Nz, tgx, tgy, tgz, _ = esum(
        ep, rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, wbx, wby, wbz, _IDENTITY,
        IB1, IB2, IB3, m)
    cx, cy, cz = cross_s(wbx, wby, wbz, rx, ry, rz)
    _put3(out, 0, (vx - cx, vy - cy, vz - cz))
    im = 1.0 / m
    cx, cy, cz = cross_s(wbx, wby, wbz, vx, vy, vz)
    _put3(out, 3, (fx * im + tgx - cx, fy * im + tgy - cy, fz * im + tgz - cz))
    iA = 1.0 / IA
    gx, gy, gz = mv_s(RB, GAx, GAy, GAz)
    _put3(out, 6, (gx * iA, gy * iA, gz * iA))
    _put_body_rates(out, 12, 9, (bw, bx, by, bz), (wbx, wby, wbz), IB,
                    (MB[0] + GBx + Nx, MB[1] + GBy + Ny, MB[2] + GBz + Nz))
