"""Shared pieces of :mod:`fidelity.analytic`: the input error, named constants (with sources),
argument validation and the small orbital helpers (SI)."""

from __future__ import annotations

import math

import numpy as np


class AnalyticInputError(ValueError):
    """Invalid argument to an analytic model; the message names the argument."""


# --------------------------------------------------------------------------------------------
# Named constants (with sources)
# --------------------------------------------------------------------------------------------

#: Gravitational constant used by the paper and the note [m^3 kg^-1 s^-2] (note §0; only G*rho
#: enters the dynamics, so a different G rescales the fitted density, not the motion).
G_PAPER = 6.674e-11
#: Astronomical unit [m], exact by definition (IAU 2012 Resolution B2).
AU_M = 149_597_870_700.0
#: Speed of light [m/s], exact by definition (SI).
SPEED_OF_LIGHT_M_S = 299_792_458.0
#: Total solar irradiance at 1 au [W m^-2] (IAU 2015 Resolution B3 nominal value 1361 W m^-2;
#: Kopp & Lean 2011 measured 1360.8 +/- 0.5 W m^-2).
SOLAR_CONSTANT_W_M2 = 1361.0
#: Solar radiation "flux constant" of the BYORP formula, F_s = (S_0 / c) (1 au)^2 [N]
#: (McMahon & Scheeres 2010 definition as read in note §F) = 1.015987e17 N.
SOLAR_FLUX_CONSTANT_N = SOLAR_CONSTANT_W_M2 / SPEED_OF_LIGHT_M_S * AU_M**2
#: The paper's rounded value "F_s ≈ 1e17" [N] (Meyer+23 §7). The note's H_sun = 1.7906e-6 N m^-2
#: and B Q_A/k_A = 540.5 (note §F, §H #18) are reproduced with this value together with the older
#: heliocentric elements a = 1.644 au, e = 0.384 (see tests/test_analytic.py).
SOLAR_FLUX_CONSTANT_PAPER_N = 1.0e17
#: Didymos heliocentric semimajor axis [au]: JPL SBDB, epoch JD 2459600.5, as quoted in note
#: §F / Sources 32 (not verified here against SBDB itself; older epochs give 1.644 au).
DIDYMOS_HELIO_A_AU = 1.6442
#: Didymos heliocentric eccentricity: same source as :data:`DIDYMOS_HELIO_A_AU` (older: 0.384).
DIDYMOS_HELIO_E = 0.38385
#: Q/k ≈ 300 R with R in metres (Nimmo & Matsuyama 2019 approximation, Meyer+23 §3.1) [m^-1].
NIMMO_Q_OVER_K_PER_M = 300.0

# 1-sigma error bars for the BYORP uncertainty envelope (Meyer+23 §7 "error bars on the size and
# density"; the paper does not list the values it used).
#: Didymos radius 1-sigma [m]: half of the volume-equivalent diameter error, D = 780 +/- 30 m
#: (Naidu et al. 2020, Icarus 348, 113777, abstract; checked against a public copy of the abstract).
DIDYMOS_RADIUS_SIGMA_M = 15.0
#: Dimorphos radius 1-sigma [m]: half of the diameter error, D = 150 +/- 30 m (Naidu et al. 2020
#: abstract, public copy checked). The paper's nominal R_B = 82 m comes from Naidu et al. 2020 with
#: Scheirich & Pravec 2009; the +/-15 m error is applied around whatever nominal R_B is passed.
DIMORPHOS_RADIUS_SIGMA_M = 15.0
#: System bulk density 1-sigma [kg m^-3]: 2170 +/- 350 kg m^-3 as quoted in Naidu et al. 2020;
#: NOT verified here (value from memory of the literature), applied around the nominal density.
SYSTEM_DENSITY_SIGMA_KG_M3 = 350.0
#: Mutual-orbit semimajor axis 1-sigma [m]: a = 1190 +/- 30 m (Naidu et al. 2020, as quoted in a
#: public 2022 DPS abstract). Not part of the paper's envelope ("sizes and densities"); used only
#: if passed explicitly as ``sigma_a``.
MUTUAL_ORBIT_A_SIGMA_M = 30.0


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------

def _positive(name: str, value) -> float:
    """Return ``value`` as float, or raise :class:`AnalyticInputError` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise AnalyticInputError(f"{name} must be a real number, got {value!r}") from exc
    if not (math.isfinite(v) and v > 0.0):
        raise AnalyticInputError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _nonnegative(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise AnalyticInputError(f"{name} must be a real number, got {value!r}") from exc
    if not (math.isfinite(v) and v >= 0.0):
        raise AnalyticInputError(f"{name} must be finite and >= 0, got {value!r}")
    return v


def _positive_array(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise AnalyticInputError(f"{name} must be finite and > 0 (all elements), got {value!r}")
    return arr


def _amplitude(name: str, value) -> np.ndarray:
    """Libration amplitude in [0, pi/2) [rad] (sin 2 Phi > 0 and K(sin^2 Phi) finite)."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0) or np.any(arr >= 0.5 * np.pi):
        raise AnalyticInputError(f"{name} must lie in [0, pi/2) rad, got {value!r}")
    return arr


def _as_output(arr: np.ndarray, like):
    """Return a Python float for scalar input, else the array."""
    return float(arr) if np.ndim(like) == 0 else arr


# --------------------------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------------------------

def mean_motion(a_orb, M_A, M_B, G=G_PAPER) -> float:
    """Keplerian mean motion ``n = sqrt(G (M_A + M_B) / a^3)`` [rad/s] (note §E.1).

    Parameters
    ----------
    a_orb : float
        Mutual-orbit semimajor axis [m].
    M_A, M_B : float
        Masses of primary and secondary [kg].
    G : float
        Gravitational constant [m^3 kg^-1 s^-2].
    """
    a = _positive("a_orb", a_orb)
    mu = _positive("G", G) * (_positive("M_A", M_A) + _positive("M_B", M_B))
    return math.sqrt(mu / a**3)


def kepler_period(a_orb, M_A, M_B, G=G_PAPER) -> float:
    """Keplerian orbit period ``P = 2 pi / n`` [s] (note §E.1: 11.956 h for Didymos at rho = 2200).

    Arguments as :func:`mean_motion`.
    """
    return 2.0 * math.pi / mean_motion(a_orb, M_A, M_B, G)


def spin_disruption_rate(density, G=G_PAPER) -> float:
    """Spin-disruption (surface-orbit) rate ``omega_d = sqrt(4 pi G rho / 3)`` [rad/s] (Meyer+23 §4.3, §7).

    Parameters
    ----------
    density : float
        Bulk density [kg m^-3].
    G : float
        Gravitational constant [m^3 kg^-1 s^-2].
    """
    return math.sqrt(4.0 * math.pi * _positive("G", G) * _positive("density", density) / 3.0)


def q_over_k_nimmo(radius):
    """Tidal dissipation ratio ``Q/k ≈ 300 R`` (R in metres) of Nimmo & Matsuyama (2019), Meyer+23 §3.1.

    Parameters
    ----------
    radius : float or array_like
        Body mean radius [m].

    Returns
    -------
    float or ndarray
        Q/k (dimensionless): 1.17e5 for R_A = 390 m, 2.46e4 for R_B = 82 m (note §F).
    """
    r = _positive_array("radius", radius)
    return _as_output(NIMMO_Q_OVER_K_PER_M * r, radius)
