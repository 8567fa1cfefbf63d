"""Goldreich & Sari (2009) tidal evolution of a and e, e << 1 (Meyer+23 §4.3, note §F); SI."""

from __future__ import annotations

import math

import numpy as np

from fidelity.analytic._base import (AnalyticInputError, G_PAPER, _positive, _nonnegative, _as_output,
                                     mean_motion)


# --------------------------------------------------------------------------------------------
# Goldreich & Sari (2009)
# --------------------------------------------------------------------------------------------

def _gs_primary_coefficient(R_A, M_A, M_B, QA_over_kA, G):
    """``K = 3 (k_A/Q_A) q R_A^5 sqrt(G (M_A+M_B))`` so that ``adot/a = K a^(-13/2)`` [m^(13/2) s^-1]."""
    q = _positive("M_B", M_B) / _positive("M_A", M_A)
    mu = _positive("G", G) * (M_A + M_B)
    return 3.0 / _positive("QA_over_kA", QA_over_kA) * q * _positive("R_A", R_A) ** 5 * math.sqrt(mu)


def gs_adot_over_a(a_orb, R_A, M_A, M_B, QA_over_kA, G=G_PAPER) -> float:
    """Tidal expansion rate of the mutual orbit, Goldreich & Sari (2009), e ≪ 1.

    ``adot/a = 3 (k_A/Q_A) (M_B/M_A) (R_A/a)^5 n``  (Meyer+23 Eq. ``analytic_sma``; note §F),
    with ``n = sqrt(G (M_A+M_B)/a^3)`` the Kepler mean motion.

    Parameters
    ----------
    a_orb : float
        Mutual-orbit semimajor axis [m].
    R_A : float
        Primary mean (volume-equivalent) radius [m].
    M_A, M_B : float
        Masses [kg].
    QA_over_kA : float
        Primary tidal dissipation ratio Q_A/k_A (dimensionless).
    G : float
        Gravitational constant [m^3 kg^-1 s^-2].

    Returns
    -------
    float
        adot/a [s^-1] (1.476e-13 s^-1 for Didymos, note §H #15).
    """
    a = _positive("a_orb", a_orb)
    return _gs_primary_coefficient(R_A, M_A, M_B, QA_over_kA, G) * a ** (-6.5)


def gs_edot_over_e(a_orb, R_A, R_B, M_A, M_B, QA_over_kA, QB_over_kB, G=G_PAPER) -> float:
    """Tidal eccentricity rate, Goldreich & Sari (2009), e ≪ 1.

    ``edot/e = (57/8) (k_A/Q_A) (M_B/M_A) (R_A/a)^5 n - (21/2) (k_B/Q_B) (M_A/M_B) (R_B/a)^5 n``
    (Meyer+23 Eq. ``analytic_eccentricity``; same coefficients as Murray & Dermott 1999; note §F).
    The first term (tides on the primary) pumps e, the second (tides on the secondary) damps it.

    Parameters
    ----------
    a_orb, R_A, M_A, M_B, QA_over_kA, G
        As :func:`gs_adot_over_a` (SI).
    R_B : float
        Secondary mean radius [m].
    QB_over_kB : float
        Secondary tidal dissipation ratio Q_B/k_B (dimensionless).

    Returns
    -------
    float
        edot/e [s^-1] (-9.48e-12 s^-1 for Didymos, note §H #16).
    """
    a = _positive("a_orb", a_orb)
    n = mean_motion(a, M_A, M_B, G)
    q = M_B / M_A
    ra = _positive("R_A", R_A) / a
    rb = _positive("R_B", R_B) / a
    term_a = 57.0 / 8.0 / _positive("QA_over_kA", QA_over_kA) * q * ra**5 * n
    term_b = 21.0 / 2.0 / _positive("QB_over_kB", QB_over_kB) / q * rb**5 * n
    return term_a - term_b


def gs_a_of_t(t, a0, R_A, M_A, M_B, QA_over_kA, G=G_PAPER):
    """Closed-form semimajor axis under Goldreich & Sari tides: ``a(t) = a0 (1 + (13/2) (adot/a)_0 t)^(2/13)``.

    Derivation [derived here]: ``adot/a = K a^(-13/2)`` (n ∝ a^(-3/2)), so
    ``d(a^(13/2))/dt = (13/2) K`` and ``a^(13/2)`` grows linearly in time:
    ``a(t)^(13/2) = a0^(13/2) + (13/2) K t``, with ``K = a0^(13/2) (adot/a)_0``.
    Masses, radii and Q/k are held constant.

    Parameters
    ----------
    t : float or array_like
        Time since the epoch of ``a0`` [s] (negative values allowed while ``a^(13/2) > 0``).
    a0 : float
        Semimajor axis at t = 0 [m].
    R_A, M_A, M_B, QA_over_kA, G
        As :func:`gs_adot_over_a`.

    Returns
    -------
    float or ndarray
        a(t) [m].
    """
    a0 = _positive("a0", a0)
    tt = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(tt)):
        raise AnalyticInputError(f"t must be finite, got {t!r}")
    rate0 = gs_adot_over_a(a0, R_A, M_A, M_B, QA_over_kA, G)
    x = 1.0 + 6.5 * rate0 * tt
    if np.any(x <= 0.0):
        raise AnalyticInputError("t reaches back before a = 0 in the Goldreich & Sari solution")
    return _as_output(a0 * x ** (2.0 / 13.0), t)


def gs_e_of_t(t, e0, a0, R_A, R_B, M_A, M_B, QA_over_kA, QB_over_kB, G=G_PAPER):
    """Closed-form eccentricity under Goldreich & Sari tides: ``e(t) = e0 (a(t)/a0)^lambda``.

    Derivation [derived here]: both rates scale as ``a^(-13/2)``, so their ratio
    ``lambda = (edot/e)/(adot/a)`` is a constant and ``d ln e = lambda d ln a``. With
    :func:`gs_a_of_t` this gives e(t) exactly (for e ≪ 1, constant masses, radii and Q/k).
    ``lambda = 19/8 - (7/2) (Q_A/k_A)/(Q_B/k_B) q^-2 (R_B/R_A)^5`` (-64.2 for Didymos).

    Parameters
    ----------
    t : float or array_like
        Time [s].
    e0 : float
        Eccentricity at t = 0 (>= 0, ≪ 1).
    a0, R_A, R_B, M_A, M_B, QA_over_kA, QB_over_kB, G
        As :func:`gs_edot_over_e`.

    Returns
    -------
    float or ndarray
        e(t).
    """
    e0 = _nonnegative("e0", e0)
    lam = gs_edot_over_e(a0, R_A, R_B, M_A, M_B, QA_over_kA, QB_over_kB, G) / gs_adot_over_a(
        a0, R_A, M_A, M_B, QA_over_kA, G
    )
    a = np.asarray(gs_a_of_t(t, a0, R_A, M_A, M_B, QA_over_kA, G), dtype=float)
    return _as_output(e0 * (a / a0) ** lam, t)
