"""Kernels of the "hifi" model: full two-rigid-body problem (F2BP) with the order-N mutual potential
of Hou, Scheeres & Xin (2017), constant-Q tides and the NPA effective torque (note §D.6–D.9, §B, §C.4).

State (DESIGN.md, mutual_potential/state.py): ``R``, ``V`` in N; ``QA``, ``WA`` (A body); ``QB``,
``WB`` (B body). One right-hand-side evaluation is

1. :func:`hifi_frames` — normalise both quaternions, ``R_NA = R(QA)``, ``R_NB = R(QB)`` (body -> N),
   ``C = R_NA^T R_NB`` (B -> A components) and ``R_A = R_NA^T R`` (separation in A components);
2. the mutual gravity in A components, ``V, dV/dR_A, M_B, M_A`` (note §D.6–D.8): by default from the
   body-specific tables of kernels.mutual_fused (:func:`hifi_frames_ws` / :func:`hifi_assemble_ws_with`
   pass frames and outputs through its flat work array), or, with the general table,
   ``T_B' = rotate(T_B, C)`` (polyhedra.integrals, note §D.4) and kernels.mutual;
3. :func:`hifi_assemble_with` — everything else, through the shared equations of motion (kernels.eom):

   * force on B in N: ``F_N = -R_NA dV/dR_A``; ``dV/dt = F_N / m + a_eff`` (m = reduced mass;
     ``a_eff`` the effects' orbit acceleration, e.g. the tidal gamma_orb, kernels.tides, note §B.4);
   * torque on A in A: ``M_A + R_NA^T Gamma_A``; torque on B in B: ``C^T M_B + R_NB^T Gamma_B +
     Gamma_b`` (every registered effect through kernels/effect_chain.py: tidal torques in N
     components, NPA from kernels.npa in B);
   * Euler's equations with the principal inertias (kernels.rigid), ``q' = 1/2 q (x) (0, w)``.

Step 2 lives outside ``kernels/`` (mutual_potential/hifi.py composes the three steps) because the
rotation kernel belongs to the polyhedra package and kernels may import only numpy, numba and math
(DESIGN.md layering rule).

This is the inertial form of the F2BP; GUBAS integrates the same equations in the rotating A frame
(note §D.9). The primary's inertia is diagonal because both bodies are in their principal frames
(the model builder checks the products of inertia of T_A).

Parameter array ``sp`` (float64, length ``N_HIFI_PARAMS``), indices ``HP_*`` below.
"""
import math

from numba import njit

from .eom import assemble_rhs_s
from .frames import dcm_from_quat_s, mtv_s, mv_s
from .guard import GUARD_NONFINITE, GUARD_OK, separation_guard_s  # noqa: F401 (re-exported)
from .mutual_fused import W_C, W_DVDR, W_MA, W_MB, W_RA

HP_G = 0         # gravitational constant [m^3 kg^-1 s^-2]
HP_MRED = 1      # reduced mass m = M_A M_B / (M_A + M_B) [kg]
HP_IA = 2        # 2..4: principal moments of A (body x, y, z) [kg m^2]
HP_IB = 5        # 5..7: principal moments of B [kg m^2]
HP_RLIM = 8      # convergence limit of the expansion = bounding radius A + bounding radius B [m]
N_HIFI_PARAMS = 9

GUARD_CONVERGENCE = 11


@njit(cache=True, inline="always")
def _unit_quats(y):
    na = 1.0 / math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    nb = 1.0 / math.sqrt(y[13] * y[13] + y[14] * y[14] + y[15] * y[15] + y[16] * y[16])
    return (y[6] * na, y[7] * na, y[8] * na, y[9] * na,
            y[13] * nb, y[14] * nb, y[15] * nb, y[16] * nb)


@njit(cache=True)
def hifi_frames(y, C, R_A):
    """Fill ``C`` (3, 3) = R(QA)^T R(QB) (maps B components to A components) and ``R_A`` (3,) =
    R(QA)^T R (secondary relative to primary, A components [m]) from the state ``y`` (20,).

    Quaternions are normalised before use (DESIGN.md "Rigid bodies")."""
    aw, ax, ay, az, bw, bx, by, bz = _unit_quats(y)
    RA = dcm_from_quat_s(aw, ax, ay, az)
    RB = dcm_from_quat_s(bw, bx, by, bz)
    for i in range(3):
        for j in range(3):
            C[i, j] = RA[i] * RB[j] + RA[3 + i] * RB[3 + j] + RA[6 + i] * RB[6 + j]
    x, yy, z = mtv_s(RA, y[0], y[1], y[2])
    R_A[0] = x
    R_A[1] = yy
    R_A[2] = z


@njit(cache=True, inline="always")
def hifi_frames_ws(y, ws):
    """:func:`hifi_frames` into the flat array ``ws`` of kernels.mutual_fused: ``C`` row-major at
    ``W_C``, ``R_A`` [m] at ``W_RA``."""
    aw, ax, ay, az, bw, bx, by, bz = _unit_quats(y)
    RA = dcm_from_quat_s(aw, ax, ay, az)
    RB = dcm_from_quat_s(bw, bx, by, bz)
    for i in range(3):
        for j in range(3):
            ws[W_C + 3 * i + j] = RA[i] * RB[j] + RA[3 + i] * RB[3 + j] + RA[6 + i] * RB[6 + j]
    x, yy, z = mtv_s(RA, y[0], y[1], y[2])
    ws[W_RA] = x
    ws[W_RA + 1] = yy
    ws[W_RA + 2] = z


@njit(cache=True, inline="always")
def _state_frames_s(RA, RB, dx, dy, dz, mbx, mby, mbz, max_, may, maz):
    """Scalar core of :func:`gravity_state_frames_s`."""
    fx, fy, fz = mv_s(RA, -dx, -dy, -dz)
    nx, ny, nz = mv_s(RA, mbx, mby, mbz)
    bx, by, bz = mtv_s(RB, nx, ny, nz)
    return fx, fy, fz, max_, may, maz, bx, by, bz


@njit(cache=True, inline="always")
def gravity_state_frames_s(RA, RB, dVdR_A, MB_A, MA_A):
    """Convert the A-component gravity outputs to the state's frames.

    Returns ``(Fx, Fy, Fz, MAx, MAy, MAz, MBx, MBy, MBz)``: force on B ``F_N = -R_NA dV/dR_A`` [N]
    in N, torque on A [N m] in A body components (unchanged), torque on B [N m] in B body components
    ``C^T M_B = R_NB^T R_NA M_B``. ``RA``, ``RB``: row-major body -> N DCM 9-tuples."""
    return _state_frames_s(RA, RB, dVdR_A[0], dVdR_A[1], dVdR_A[2], MB_A[0], MB_A[1], MB_A[2],
                           MA_A[0], MA_A[1], MA_A[2])


@njit(cache=True)
def gravity_state_frames(y, dVdR_A, MB_A, MA_A, F_N, MA_body, MB_body):
    """Array form of :func:`gravity_state_frames_s` for state ``y``: writes ``F_N`` (3,) [N, N frame],
    ``MA_body`` (3,) [N m, A body], ``MB_body`` (3,) [N m, B body]."""
    aw, ax, ay, az, bw, bx, by, bz = _unit_quats(y)
    RA = dcm_from_quat_s(aw, ax, ay, az)
    RB = dcm_from_quat_s(bw, bx, by, bz)
    o = gravity_state_frames_s(RA, RB, dVdR_A, MB_A, MA_A)
    F_N[0] = o[0]
    F_N[1] = o[1]
    F_N[2] = o[2]
    MA_body[0] = o[3]
    MA_body[1] = o[4]
    MA_body[2] = o[5]
    MB_body[0] = o[6]
    MB_body[1] = o[7]
    MB_body[2] = o[8]


@njit(cache=True, inline="always")
def _to_eom(esum, y, q, RA, RB, g, sp, ep, out):
    """Hand the state-frame gravity ``g`` (the 9-tuple of :func:`gravity_state_frames_s`) and the unit
    quaternions ``q`` (8-tuple, A then B) to kernels.eom.assemble_rhs_s."""
    assemble_rhs_s(y, (q[0], q[1], q[2], q[3]), (q[4], q[5], q[6], q[7]), RA, RB, (g[0], g[1], g[2]),
                   (g[3], g[4], g[5]), (g[6], g[7], g[8]), sp[HP_MRED],
                   (sp[HP_IA], sp[HP_IA + 1], sp[HP_IA + 2]), (sp[HP_IB], sp[HP_IB + 1], sp[HP_IB + 2]),
                   ep, esum, out)


@njit(cache=True, inline="always")
def hifi_assemble_with(esum, y, dVdR_A, MB_A, MA_A, sp, ep, out):
    """dy/dt (20,) into ``out`` from the state ``y`` and the gravity outputs in A components
    (``dV/dR_A`` [N], ``M_B``, ``M_A`` [N m]; kernels.mutual conventions): the gravity is converted to
    the state's frames and handed to the shared equations of motion (kernels.eom), which add every
    effect (their compiled sum ``esum`` over the packed parameters ``ep``; kernels/effect_chain.py). See the module docstring."""
    q = _unit_quats(y)
    RA = dcm_from_quat_s(q[0], q[1], q[2], q[3])
    RB = dcm_from_quat_s(q[4], q[5], q[6], q[7])
    _to_eom(esum, y, q, RA, RB, gravity_state_frames_s(RA, RB, dVdR_A, MB_A, MA_A), sp, ep, out)


@njit(cache=True, inline="always")
def hifi_assemble_ws_with(esum, y, ws, sp, ep, out):
    """:func:`hifi_assemble_with` with the gravity outputs read from the flat array ``ws`` of
    kernels.mutual_fused (``W_DVDR``, ``W_MB``, ``W_MA``)."""
    q = _unit_quats(y)
    RA = dcm_from_quat_s(q[0], q[1], q[2], q[3])
    RB = dcm_from_quat_s(q[4], q[5], q[6], q[7])
    g = _state_frames_s(RA, RB, ws[W_DVDR], ws[W_DVDR + 1], ws[W_DVDR + 2], ws[W_MB], ws[W_MB + 1],
                        ws[W_MB + 2], ws[W_MA], ws[W_MA + 1], ws[W_MA + 2])
    _to_eom(esum, y, q, RA, RB, g, sp, ep, out)


@njit(cache=True)
def hifi_guard(t, y, args):
    """Stop code: 0 ok; 2 non-finite state; 11 ``|R| <= r_A + r_B`` (``args[0][HP_RLIM]``).

    ``r_A``, ``r_B`` are the bounding radii of the bodies (largest distance of their surfaces from
    their centres of mass). The series of ``1/|R + rho_B - rho_A|`` behind the mutual potential
    (note §D.5) converges for every pair of mass elements only while ``|R| > r_A + r_B``; below that
    the truncated potential is no longer guaranteed to approximate the true one. The same limit also
    catches contact and collision (bodies overlapping requires ``|R| < r_A + r_B``)."""
    return separation_guard_s(y, args[0][HP_RLIM], GUARD_CONVERGENCE)
