"""Libration damping of Jacobson et al. with Meyer+23's 1/C correction (Meyer+23 §4.3, note §F); SI."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import ellipk

from fidelity.analytic._base import (AnalyticInputError, G_PAPER, _positive, _amplitude, _as_output,
                                     spin_disruption_rate)


# --------------------------------------------------------------------------------------------
# Libration damping (Jacobson et al., with Meyer+23's 1/C correction)
# --------------------------------------------------------------------------------------------

def libration_s(C_dimless, q, a_orb, R_A) -> float:
    """Secondary perturbation term ``s = C q^(2/3) (1+q) (R_A/a)^2`` (Meyer+23 §4.3; note §F).

    ``s = I_B,z / (m a^2)`` is the ratio of the secondary's spin inertia to the orbit's inertia
    [derived, note §F], for equal densities.

    Parameters
    ----------
    C_dimless : float
        Secondary's largest principal moment normalised by ``M_B R_B^2`` (0.46050 for 1.2/1.1).
    q : float
        Mass ratio M_B/M_A.
    a_orb : float
        Mutual-orbit semimajor axis [m].
    R_A : float
        Primary mean radius [m].
    """
    C = _positive("C_dimless", C_dimless)
    qq = _positive("q", q)
    ratio = _positive("R_A", R_A) / _positive("a_orb", a_orb)
    return C * qq ** (2.0 / 3.0) * (1.0 + qq) * ratio**2


def libration_frequency(Phi, S, C_dimless, q, a_orb, R_A, density, G=G_PAPER):
    """Libration frequency at amplitude Phi (Meyer+23 §4.3; note §F reading):

    ``omega_l = pi omega_d sqrt(3 S (1+s)) / (2 K(sin^2 Phi)) (R_A/a)^(3/2)``,
    ``omega_d = sqrt(4 pi G rho/3)``, ``K(m)`` the complete elliptic integral of the first kind with
    parameter ``m`` (``scipy.special.ellipk``). This is the exact frequency of the pendulum
    ``psi'' = -Omega^2 sin psi`` (``psi = 2 phi``) of amplitude ``2 Phi`` with
    ``Omega = omega_d sqrt(3S(1+s)) (R_A/a)^(3/2) = sqrt(3S) n sqrt((1+s)/(1+q))``.

    Parameters
    ----------
    Phi : float or array_like
        Libration amplitude [rad], 0 <= Phi < pi/2.
    S : float
        Shape parameter (B - A)/C of the secondary (dimensionless; 0.18033 for 1.2/1.1).
    C_dimless, q, a_orb, R_A
        As :func:`libration_s`.
    density : float
        Bulk density of the system (both bodies) [kg m^-3].
    G : float
        Gravitational constant [m^3 kg^-1 s^-2].

    Returns
    -------
    float or ndarray
        omega_l [rad/s] (1.06988e-4 rad/s at Phi -> 0 for Didymos 1.2/1.1, note §H #17).
    """
    ph = _amplitude("Phi", Phi)
    SS = _positive("S", S)
    s = libration_s(C_dimless, q, a_orb, R_A)
    wd = spin_disruption_rate(density, G)
    ratio = R_A / a_orb
    w = np.pi * wd * np.sqrt(3.0 * SS * (1.0 + s)) / (2.0 * ellipk(np.sin(ph) ** 2)) * ratio**1.5
    return _as_output(w, Phi)


def _phi2_over_sin2phi(ph: np.ndarray) -> np.ndarray:
    """``Phi^2 / sin(2 Phi)`` with its limit ``Phi/2`` at Phi -> 0 (series error < 1e-16 below 1e-8)."""
    ph = np.asarray(ph, dtype=float)
    small = ph < 1e-8
    safe = np.where(small, 1.0, ph)
    return np.where(small, 0.5 * ph, safe**2 / np.sin(2.0 * safe))


def libration_damping_rate(Phi, S, C_dimless, q, a_orb, R_A, density, QB_over_kB, G=G_PAPER):
    """Tidal damping rate of the libration amplitude (Meyer+23 §4.3, with the footnoted 1/C):

    ``dPhi/dt = -(k_B/Q_B) omega_l Phi^2 / (S C sin 2Phi) (R_A/a)^3``

    (source: the paper's "jacobson2013formation", identity UNVERIFIED, note §F/§Sources 10;
    C dimensionless, note §F reading). At small Phi the decay is exponential with the time
    constant of :func:`libration_efolding_time`.

    Parameters
    ----------
    Phi : float or array_like
        Amplitude [rad], 0 <= Phi < pi/2.
    S, C_dimless, q, a_orb, R_A, density, G
        As :func:`libration_frequency`.
    QB_over_kB : float
        Secondary tidal dissipation ratio (dimensionless).

    Returns
    -------
    float or ndarray
        dPhi/dt [rad/s] (<= 0): -0.140, -0.283, -0.588, -0.944 deg/yr at 5, 10, 20, 30 deg for
        Didymos 1.2/1.1 (note §F).
    """
    ph = _amplitude("Phi", Phi)
    qk = _positive("QB_over_kB", QB_over_kB)
    SS = _positive("S", S)
    C = _positive("C_dimless", C_dimless)
    wl = np.asarray(libration_frequency(ph, SS, C, q, a_orb, R_A, density, G), dtype=float)
    ratio = R_A / a_orb
    rate = -wl * _phi2_over_sin2phi(ph) / (qk * SS * C) * ratio**3
    return _as_output(rate, Phi)


def libration_efolding_time(S, C_dimless, q, a_orb, R_A, density, QB_over_kB, G=G_PAPER) -> float:
    """Small-amplitude e-folding time of :func:`libration_damping_rate`:

    ``tau = 2 (Q_B/k_B) S C / (omega_l(0) (R_A/a)^3)`` [s] (Phi^2/sin 2Phi -> Phi/2; note §F: ≈ 36 yr).
    """
    wl0 = libration_frequency(0.0, S, C_dimless, q, a_orb, R_A, density, G)
    qk = _positive("QB_over_kB", QB_over_kB)
    return 2.0 * qk * S * C_dimless / (wl0 * (R_A / a_orb) ** 3)


def libration_amplitude_evolution(t, Phi0, S, C_dimless, q, a_orb, R_A, density, QB_over_kB,
                                  G=G_PAPER, rtol=1e-10, atol=1e-12):
    """Libration amplitude Phi(t) by integrating :func:`libration_damping_rate` (``solve_ivp``, DOP853).

    The ODE is integrated in ``y = ln Phi``, ``dy/dt = (dPhi/dt)/Phi``, which is finite at Phi -> 0
    (exponential tail) and keeps Phi > 0. The orbit (a, q) is held fixed, as in the formula.

    Parameters
    ----------
    t : array_like
        Output times [s], non-decreasing, t[0] >= 0; Phi(0) = Phi0.
    Phi0 : float
        Initial amplitude [rad], 0 <= Phi0 < pi/2 (Phi0 = 0 returns zeros).
    S, C_dimless, q, a_orb, R_A, density, QB_over_kB, G
        As :func:`libration_damping_rate`.
    rtol, atol : float
        solve_ivp tolerances on ln Phi (atol absolute in ln Phi, i.e. relative in Phi).

    Returns
    -------
    ndarray
        Phi at the requested times [rad].
    """
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    if tt.ndim != 1 or tt.size == 0 or not np.all(np.isfinite(tt)):
        raise AnalyticInputError("t must be a non-empty 1-D array of finite times [s]")
    if tt[0] < 0.0 or np.any(np.diff(tt) < 0.0):
        raise AnalyticInputError("t must be non-decreasing and start at t >= 0")
    ph0 = float(_amplitude("Phi0", Phi0))
    # validate the remaining inputs once (raises with the field name)
    libration_damping_rate(0.1, S, C_dimless, q, a_orb, R_A, density, QB_over_kB, G)
    if ph0 == 0.0:
        return np.zeros_like(tt)

    ratio3 = (R_A / a_orb) ** 3
    pref = 1.0 / (QB_over_kB * S * C_dimless) * ratio3

    def rhs(_t, y):
        ph = math.exp(y[0])
        wl = libration_frequency(ph, S, C_dimless, q, a_orb, R_A, density, G)
        # (dPhi/dt)/Phi = -pref * omega_l * Phi / sin(2 Phi)
        return [-pref * wl * float(_phi2_over_sin2phi(ph)) / ph]

    t_eval = tt if tt[0] == 0.0 else np.concatenate([[0.0], tt])
    if t_eval[-1] == 0.0:
        return np.full_like(tt, ph0)
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), [math.log(ph0)], method="DOP853", t_eval=t_eval,
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"libration_amplitude_evolution: solve_ivp failed: {sol.message}")
    phi = np.exp(sol.y[0])
    return phi if tt[0] == 0.0 else phi[1:]


def libration_decay_rate_constant_torque(gamma0_B, C_dim, omega_l) -> float:
    """Amplitude decay rate for a torque of constant magnitude opposing the libration rate (note §F):

    ``dPhi/dt ≈ -(2/pi) Gamma0_B / (C omega_l)``  [derived in note §F; interpretation, not a source].

    Work per cycle ``4 Phi Gamma0`` against the libration energy ``C omega_l^2 Phi^2 / 2``; exact for
    a linear oscillator with Coulomb friction (the amplitude drops by ``2 Gamma0/(C omega_l^2)`` per
    half period), independent of Phi: a *linear* decay, unlike the exponential J&S law.

    Parameters
    ----------
    gamma0_B : float
        Tidal torque magnitude on the secondary [N m] (note §B.1; 1.48569 N m for Didymos).
    C_dim : float
        **Dimensional** largest principal moment of the secondary [kg m^2] (1.5733e13 for 1.2/1.1).
    omega_l : float
        Libration frequency [rad/s].

    Returns
    -------
    float
        dPhi/dt [rad/s] (≈ -1.0 deg/yr for Didymos 1.2/1.1).
    """
    g = _positive("gamma0_B", gamma0_B)
    return -2.0 / math.pi * g / (_positive("C_dim", C_dim) * _positive("omega_l", omega_l))
