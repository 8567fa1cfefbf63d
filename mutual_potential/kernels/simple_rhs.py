"""Right-hand side and guard of the "simple" model: spherical primary + ellipsoidal secondary with
second-degree (MacCullagh) gravity, and the registered effects (constant-Q tides, NPA effective torque; Meyer+23 §3; note §A.6).

Integrated in the inertial form of DESIGN.md (state layout: mutual_potential/state.py):

* ``d = -R(QB)^T R`` is the paper's B-frame vector from the secondary to the primary;
  ``g = dV/dd`` and ``M_B = d x g`` from kernels.maccullagh (note §A.3).
* ``m dV/dt = -dV/dR = R(QB) g`` plus the tidal orbit acceleration ``m gamma_orb`` (note §B.4).
* Secondary: Euler's equations in B with ``M_B + R(QB)^T Gamma_B + Gamma_NPA``.
* Primary (sphere, no gravitational torque): Euler's equations in A with ``R(QA)^T Gamma_A``.
  A uniform sphere is isotropic, so every frame is a principal frame of it. The simple model uses
  the *non-rotating* one: ``QA`` is held at its initial value (``dQA/dt = 0``) and ``WA`` holds the
  components of the primary's spin along those fixed axes. Euler's equation there is exactly
  ``I_A dWA/dt = R(QA)^T Gamma_A`` (the gyroscopic term ``w x I w`` vanishes for an isotropic body),
  so the dynamics are unchanged, while the integrator no longer has to follow the primary's 2.26-h
  attitude rotation, which does not enter the sphere–ellipsoid dynamics (note §A.2 recommends
  integrating the primary spin in N for the same reason). Integrating it anyway spends steps on an
  unobservable variable and, at loose tolerances, lets its under-resolved phase (errors of 1e-4 at
  rtol 1e-8 were measured) tilt the axes on which the tidal torque on A is projected. Consequence:
  the sampled ``qA`` of this model is constant; the primary's spin is in ``wA``.
* ``q' = 1/2 q (x) (0, w)`` for both; quaternions are normalised before use.

``args = (sys_p, effect_p)``: two tuples of floats (mutual_potential/simple.py builds them; arrays work too, at the
cost of reference counting in every call). ``sys_p`` layout: indices ``SP_*`` below;
``effect_p``: the packed parameters of every registered effect (kernels/effect_chain.py).
"""
import math

import numpy as np
from numba import njit

from . import effect_chain as _ec
from .eom import assemble_rhs_s
from .frames import dcm_from_quat_s, mv_s, mtv_s
from .guard import GUARD_NONFINITE, GUARD_OK, separation_guard_s  # noqa: F401 (re-exported)
from .maccullagh import maccullagh_s

SP_MUA = 0       # G M_A [m^3 s^-2]
SP_MB = 1        # M_B [kg]
SP_MRED = 2      # reduced mass m [kg]
SP_IA = 3        # 3..5: principal moments of A [kg m^2]
SP_IB = 6        # 6..8: principal moments of B (A <= B <= C) [kg m^2]
SP_RCOLL = 9     # collision distance R_A + largest semiaxis of B [m]
N_SYS_PARAMS = 10

GUARD_COLLISION = 10


@njit(cache=True, inline="always")
def simple_rhs_with(esum, t, y, args, out):
    """dy/dt of the simple model into out (20,) with the compiled effect sum ``esum`` (kernels.effect_chain.make_effects_sum)
    (kernels/effect_chain.py). t [s] (unused: autonomous), y: state (state.py)."""
    sp = args[0]
    muA = sp[SP_MUA]
    MB = sp[SP_MB]
    rx, ry, rz = y[0], y[1], y[2]
    na = 1.0 / math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    qa = (y[6] * na, y[7] * na, y[8] * na, y[9] * na)
    nb = 1.0 / math.sqrt(y[13] * y[13] + y[14] * y[14] + y[15] * y[15] + y[16] * y[16])
    qb = (y[13] * nb, y[14] * nb, y[15] * nb, y[16] * nb)
    RA = dcm_from_quat_s(qa[0], qa[1], qa[2], qa[3])
    RB = dcm_from_quat_s(qb[0], qb[1], qb[2], qb[3])
    IB = (sp[SP_IB], sp[SP_IB + 1], sp[SP_IB + 2])
    # gravity in the paper's B-frame form
    dx, dy, dz = mtv_s(RB, -rx, -ry, -rz)
    _, gx, gy, gz, Mx, My, Mz = maccullagh_s(dx, dy, dz, muA, MB, IB[0], IB[1], IB[2])
    F = mv_s(RB, gx, gy, gz)                                # -dV/dR in N
    # the sphere feels no gravitational torque; the effects and rigid-body terms are shared
    assemble_rhs_s(y, qa, qb, RA, RB, F, (0.0, 0.0, 0.0), (Mx, My, Mz), sp[SP_MRED],
                   (sp[SP_IA], sp[SP_IA + 1], sp[SP_IA + 2]), IB, args[1], esum, out)
    # isotropic primary in its non-rotating principal frame (module docstring): QA is constant
    out[6] = 0.0
    out[7] = 0.0
    out[8] = 0.0
    out[9] = 0.0


@njit(cache=True)
def simple_rhs(t, y, args, out):
    """dy/dt of the simple model into out (20,) with the built-in effects (cached)."""
    simple_rhs_with(_ec.builtin_sum, t, y, args, out)


@njit(cache=True)
def simple_guard(t, y, args):
    """Stop code: 0 ok, 2 non-finite state, 10 collision (|R| <= R_A + largest semiaxis of B)."""
    return separation_guard_s(y, args[0][SP_RCOLL], GUARD_COLLISION)


@njit(cache=True, nogil=True)
def simple_potential(Y, args):
    """Mutual potential energy V [J] for every row of Y (n, 20) (MacCullagh, note §A.3)."""
    sp = args[0]
    n = Y.shape[0]
    out = np.empty(n)
    for k in range(n):
        y = Y[k]
        nb = 1.0 / math.sqrt(y[13] ** 2 + y[14] ** 2 + y[15] ** 2 + y[16] ** 2)
        RB = dcm_from_quat_s(y[13] * nb, y[14] * nb, y[15] * nb, y[16] * nb)
        dx, dy, dz = mtv_s(RB, -y[0], -y[1], -y[2])
        out[k] = maccullagh_s(dx, dy, dz, sp[SP_MUA], sp[SP_MB],
                              sp[SP_IB], sp[SP_IB + 1], sp[SP_IB + 2])[0]
    return out

