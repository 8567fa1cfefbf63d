"""Lie-group variational integrator (LGVI) of the full two-rigid-body problem, conservative only
(note §D.10; Lee, Leok & McClamroch 2007, "Lie group variational integrators for the full body
problem", Comput. Methods Appl. Mech. Engrg. 196; GUBAS ``LGVI_integ``).

Fixed step ``h`` [s]. Variables (DESIGN.md state): ``x = R``, ``v = V`` (N components), attitudes
``R_A = R(QA)``, ``R_B = R(QB)`` (body -> N) and body angular momenta ``Pi_i = I_i w_i`` (body
components, principal inertias ``I_i``). The potential ``V(x, R_A, R_B)`` enters through the force on
B ``F = -dV/dx`` (N components) and the torques ``M_A``, ``M_B`` (each in its own body components),
all supplied by the model's ``grav`` function. One step n -> n+1 (note §D.10 steps 1–6, written in
inertial/body components instead of GUBAS's A-frame ones):

1. ``g_i = Pi_i,n + h/2 M_i,n`` (i = A, B); solve the discrete rigid-body equation
   ``h [g_i]^x = F_i J_d,i - J_d,i F_i^T``, ``J_d = 1/2 tr(I) 1 - I``, for the body-frame rotation
   increment ``F_i`` (:func:`cayley_solve`);
2. ``x_{n+1} = x_n + h v_n + h^2/(2m) F_n``; ``R_i,n+1 = R_i,n F_i`` (quaternions:
   ``q_i,n+1 = q_i,n (x) q(F_i)``);
3. evaluate ``F_{n+1}``, ``M_i,n+1`` at the new configuration — the only potential evaluation per step;
4. ``v_{n+1} = v_n + h/(2m) (F_n + F_{n+1})``; ``Pi_i,n+1 = F_i^T g_i + h/2 M_i,n+1``.

This is the same map as GUBAS's A-frame form: that one is obtained by expressing every vector in the
A axes of step n (``r = R_A^T x``, ``F_AB = C F_B C^T``, ``J_B = C I_B C^T``), and the discrete
rigid-body equation is covariant under that change of basis. Properties (Lee et al. 2007): second
order, symplectic, attitudes exactly on SO(3) (unit quaternions to round-off), total angular
momentum conserved to round-off (it is the Noether invariant of the discrete Lagrangian, given
``M_A + M_B + x x F = 0``, which kernels.mutual guarantees); the energy error stays bounded.

There is no tidal or NPA term: the variational structure holds only for conservative forces
(mutual_potential.integrate refuses dissipative models).

Cayley form of step 1 (note §D.10; Lee et al. 2007): with ``F = (1 + [f]^x)(1 - [f]^x)^-1`` the
equation becomes ``G(f) = h g + h g x f + (h g . f) f - 2 I f = 0``, solved by Newton with Jacobian
``[h g]^x + (h g . f) 1 + f (h g)^T - 2 I``. ``f = tan(theta/2) axis`` is the Gibbs vector of ``F``,
so ``q(F) = (1, f) / sqrt(1 + |f|^2)`` exactly.

``grav(y, args, F_N, MA_body, MB_body) -> V`` and ``guard(t, y, args) -> int`` are numba dispatchers
passed as arguments (as for kernels.dop853). Status codes: 0 done, 2 non-finite, 3 max steps,
4 rotation solve failed, >= 10 from the guard.
"""
import math

import numpy as np
from numba import njit

from .dop853 import _EPS, ST_DONE, ST_MAX_STEPS, ST_NONFINITE  # one set of integrator status codes
from .dop853 import _copy
from .frames import dcm_from_quat_s, mtv_s, quat_mult

ST_NO_CONVERGENCE = 4   # LGVI only: the Cayley iteration did not converge

CAYLEY_MAX_ITER = 50


@njit(cache=True)
def cayley_solve(h, gx, gy, gz, J1, J2, J3):
    """Gibbs vector ``f`` of the rotation increment solving ``G(f) = 0`` (module docstring).

    ``h`` [s]; ``g`` body components [kg m^2/s]; ``J1..J3`` principal moments [kg m^2].
    Newton from the linearised solution ``f_i = h g_i / (2 J_i)``; stops when the Newton correction
    is below 4 eps |f| (round-off; quadratic convergence makes that 3–5 iterations for the steps
    used here). Returns ``(fx, fy, fz, iterations)``; ``iterations = -1`` if not converged in
    ``CAYLEY_MAX_ITER``.
    """
    ax, ay, az = h * gx, h * gy, h * gz
    fx, fy, fz = ax / (2.0 * J1), ay / (2.0 * J2), az / (2.0 * J3)
    for it in range(CAYLEY_MAX_ITER):
        s = ax * fx + ay * fy + az * fz
        Gx = ax + (ay * fz - az * fy) + s * fx - 2.0 * J1 * fx
        Gy = ay + (az * fx - ax * fz) + s * fy - 2.0 * J2 * fy
        Gz = az + (ax * fy - ay * fx) + s * fz - 2.0 * J3 * fz
        # Jacobian [a]^x + s 1 + f a^T - 2 J
        a11 = s + fx * ax - 2.0 * J1
        a12 = -az + fx * ay
        a13 = ay + fx * az
        a21 = az + fy * ax
        a22 = s + fy * ay - 2.0 * J2
        a23 = -ax + fy * az
        a31 = -ay + fz * ax
        a32 = ax + fz * ay
        a33 = s + fz * az - 2.0 * J3
        c11 = a22 * a33 - a23 * a32
        c12 = a23 * a31 - a21 * a33
        c13 = a21 * a32 - a22 * a31
        det = a11 * c11 + a12 * c12 + a13 * c13
        if det == 0.0 or not math.isfinite(det):
            return fx, fy, fz, -1
        # d = -A^-1 G (adjugate / det)
        c21 = a13 * a32 - a12 * a33
        c22 = a11 * a33 - a13 * a31
        c23 = a12 * a31 - a11 * a32
        c31 = a12 * a23 - a13 * a22
        c32 = a13 * a21 - a11 * a23
        c33 = a11 * a22 - a12 * a21
        dx = -(c11 * Gx + c21 * Gy + c31 * Gz) / det
        dy = -(c12 * Gx + c22 * Gy + c32 * Gz) / det
        dz = -(c13 * Gx + c23 * Gy + c33 * Gz) / det
        fx += dx
        fy += dy
        fz += dz
        dn = math.sqrt(dx * dx + dy * dy + dz * dz)
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        if dn <= 4.0 * _EPS * fn or dn == 0.0:
            return fx, fy, fz, it + 1
    return fx, fy, fz, -1


@njit(cache=True)
def _rotate_body(h, q, w, Mn, I, qnew, g):
    """Steps 1–2 for one body: ``g = I w + h/2 M_n`` (into ``g``), ``q_new = q (x) q(F)`` (into
    ``qnew``, renormalised). Returns ``(q(F) (4,), converged)``."""
    for i in range(3):
        g[i] = I[i] * w[i] + 0.5 * h * Mn[i]
    fx, fy, fz, it = cayley_solve(h, g[0], g[1], g[2], I[0], I[1], I[2])
    n = 1.0 / math.sqrt(1.0 + fx * fx + fy * fy + fz * fz)
    qF = np.empty(4)
    qF[0] = n
    qF[1] = fx * n
    qF[2] = fy * n
    qF[3] = fz * n
    p = quat_mult(q, qF)
    pn = 1.0 / math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3])
    for i in range(4):
        qnew[i] = p[i] * pn
    return qF, it >= 0


@njit(cache=True, nogil=True)
def lgvi_chunk(grav, guard, args, IA, IB, m, t, y, h, n_steps, max_steps, Y_out, y_end):
    """Advance the state ``y`` (20,) at time ``t`` [s] with fixed step ``h`` [s].

    Parameters
    ----------
    grav, guard : numba dispatchers (module docstring), ``args`` their arguments.
    IA, IB : (3,) principal moments of A and B [kg m^2]; ``m`` reduced mass [kg].
    n_steps : int64 (k,)
        Number of steps from ``(t, y)`` to each output sample (non-decreasing, >= 0).
    max_steps : int
        Limit on the steps of this call.
    Y_out : (k, 20)
        Receives the samples (the state after ``n_steps[i]`` steps).
    y_end : (20,)
        Receives the final state.

    Returns
    -------
    (status, n_samples_written, steps_taken)
    """
    ns = n_steps.size
    yc = y.copy()
    yn = np.empty(20)
    F0 = np.empty(3)
    MA0 = np.empty(3)
    MB0 = np.empty(3)
    F1 = np.empty(3)
    MA1 = np.empty(3)
    MB1 = np.empty(3)
    gA = np.empty(3)
    gB = np.empty(3)
    qA = np.empty(4)
    qB = np.empty(4)
    grav(yc, args, F0, MA0, MB0)
    status = ST_DONE
    isamp = 0
    k = 0
    hm = 0.5 * h / m
    while isamp < ns:
        while isamp < ns and n_steps[isamp] == k:
            _copy(Y_out[isamp], yc)
            isamp += 1
        if isamp >= ns:
            break
        if k >= max_steps:
            status = ST_MAX_STEPS
            break
        qFA, okA = _rotate_body(h, yc[6:10], yc[10:13], MA0, IA, qA, gA)
        qFB, okB = _rotate_body(h, yc[13:17], yc[17:20], MB0, IB, qB, gB)
        if not (okA and okB):
            status = ST_NO_CONVERGENCE
            break
        for i in range(3):
            yn[i] = yc[i] + h * yc[3 + i] + h * hm * F0[i]
        for i in range(4):
            yn[6 + i] = qA[i]
            yn[13 + i] = qB[i]
        grav(yn, args, F1, MA1, MB1)
        for i in range(3):
            yn[3 + i] = yc[3 + i] + hm * (F0[i] + F1[i])
        RFA = dcm_from_quat_s(qFA[0], qFA[1], qFA[2], qFA[3])
        RFB = dcm_from_quat_s(qFB[0], qFB[1], qFB[2], qFB[3])
        pa = mtv_s(RFA, gA[0], gA[1], gA[2])
        pb = mtv_s(RFB, gB[0], gB[1], gB[2])
        for i in range(3):
            yn[10 + i] = (pa[i] + 0.5 * h * MA1[i]) / IA[i]
            yn[17 + i] = (pb[i] + 0.5 * h * MB1[i]) / IB[i]
        k += 1
        code = guard(t + k * h, yn, args)
        if code == ST_NONFINITE:
            status = ST_NONFINITE
            break
        _copy(yc, yn)
        for i in range(3):
            F0[i] = F1[i]
            MA0[i] = MA1[i]
            MB0[i] = MB1[i]
        if code != 0:
            status = code
            while isamp < ns and n_steps[isamp] == k:
                _copy(Y_out[isamp], yc)
                isamp += 1
            break
    _copy(y_end, yc)
    return status, isamp, k
