"""BYORP–tide equilibrium (Meyer+23 §7, Jacobson & Scheeres 2011, note §F units reading); SI."""

from __future__ import annotations

import itertools
import math

import numpy as np

from fidelity.analytic._base import (AnalyticInputError, G_PAPER, SOLAR_FLUX_CONSTANT_N,
                                     DIDYMOS_RADIUS_SIGMA_M, DIMORPHOS_RADIUS_SIGMA_M,
                                     SYSTEM_DENSITY_SIGMA_KG_M3, _positive, _nonnegative, _positive_array,
                                     _as_output)


# --------------------------------------------------------------------------------------------
# BYORP–tide equilibrium
# --------------------------------------------------------------------------------------------

def solar_byorp_parameter(a_helio_m, e_helio, F_s=SOLAR_FLUX_CONSTANT_N) -> float:
    """Solar parameter ``H_sun = F_s / (a_sun^2 sqrt(1 - e_sun^2))`` [N m^-2] (Meyer+23 §7; McMahon & Scheeres 2010).

    Parameters
    ----------
    a_helio_m : float
        Heliocentric semimajor axis of the binary [m] (Didymos: ``DIDYMOS_HELIO_A_AU * AU_M``).
    e_helio : float
        Heliocentric eccentricity, 0 <= e < 1.
    F_s : float
        Solar flux constant [N]; default (S_0/c)(1 au)^2 = 1.016e17 N; the paper rounds to 1e17
        (:data:`SOLAR_FLUX_CONSTANT_PAPER_N`).

    Returns
    -------
    float
        H_sun [N m^-2]: 1.8186e-6 with the defaults and Didymos' 2022 elements; 1.7906e-6 with the
        paper's F_s = 1e17 and a = 1.644 au, e = 0.384 (note §H #18).
    """
    a = _positive("a_helio_m", a_helio_m)
    e = _nonnegative("e_helio", e_helio)
    if e >= 1.0:
        raise AnalyticInputError(f"e_helio must be < 1 (bound heliocentric orbit), got {e_helio!r}")
    return _positive("F_s", F_s) / (a * a * math.sqrt(1.0 - e * e))


def byorp_tide_product(R_A, R_B, a_orb, density, H_sun, G=G_PAPER):
    """Equilibrium product ``B Q_A/k_A`` of the BYORP–tide balance (Meyer+23 Eq. ``byorp_equation``):

    ``B Q_A/k_A = 2 pi omega_d^2 rho R_A^2 q^(4/3) / (H_sun ã^7)``, ``ã = a/R_A`` (note §F units reading),
    ``omega_d^2 = 4 pi G rho/3``, ``q = (R_B/R_A)^3`` (equal densities: mass ratio = volume ratio,
    Meyer+23 §7). Dimensionless: ``omega_d^2 rho R_A^2`` and ``H_sun`` are both in N m^-2.
    Scaling: ``∝ rho^2 R_A^5 R_B^4 / a^7`` (monotonic in each input).

    Parameters
    ----------
    R_A, R_B : float or array_like
        Mean radii of primary and secondary [m].
    a_orb : float or array_like
        Mutual-orbit semimajor axis [m].
    density : float or array_like
        System bulk density [kg m^-3].
    H_sun : float
        Solar parameter [N m^-2] (:func:`solar_byorp_parameter`).
    G : float
        Gravitational constant [m^3 kg^-1 s^-2].

    Returns
    -------
    float or ndarray
        B Q_A/k_A (dimensionless; 540.5 with the note's H_sun = 1.7906e-6, note §H #18).
    """
    ra = _positive_array("R_A", R_A)
    rb = _positive_array("R_B", R_B)
    a = _positive_array("a_orb", a_orb)
    rho = _positive_array("density", density)
    H = _positive("H_sun", H_sun)
    wd2 = 4.0 * np.pi * _positive("G", G) * rho / 3.0
    q = (rb / ra) ** 3
    atil = a / ra
    out = 2.0 * np.pi * wd2 * rho * ra**2 * q ** (4.0 / 3.0) / (H * atil**7)
    scalar = all(np.ndim(x) == 0 for x in (R_A, R_B, a_orb, density))
    return float(out) if scalar else out


def B_from_QA_over_kA(QA_over_kA, *, R_A, R_B, a_orb, density, H_sun, G=G_PAPER):
    """BYORP coefficient B in BYORP–tide equilibrium for a given Q_A/k_A (Meyer+23 §7).

    ``B = [B Q_A/k_A] / (Q_A/k_A)`` with the product of :func:`byorp_tide_product`.

    Parameters
    ----------
    QA_over_kA : float or array_like
        Primary tidal dissipation ratio (dimensionless, > 0).
    R_A, R_B, a_orb, density, H_sun, G
        As :func:`byorp_tide_product` (SI).

    Returns
    -------
    float or ndarray
        B (dimensionless).
    """
    qk = _positive_array("QA_over_kA", QA_over_kA)
    prod = byorp_tide_product(R_A, R_B, a_orb, density, H_sun, G)
    return _as_output(prod / qk, QA_over_kA)


def QA_over_kA_from_B(B, *, R_A, R_B, a_orb, density, H_sun, G=G_PAPER):
    """Primary Q_A/k_A required for BYORP–tide equilibrium with BYORP coefficient B (inverse of
    :func:`B_from_QA_over_kA`; Meyer+23 §7, Fig. ``BQk_plot``).

    Parameters
    ----------
    B : float or array_like
        BYORP coefficient magnitude (dimensionless, > 0).
    R_A, R_B, a_orb, density, H_sun, G
        As :func:`byorp_tide_product` (SI).
    """
    b = _positive_array("B", B)
    prod = byorp_tide_product(R_A, R_B, a_orb, density, H_sun, G)
    return _as_output(prod / b, B)


def byorp_product_envelope(*, R_A, R_B, a_orb, density, H_sun,
                           sigma_R_A=DIDYMOS_RADIUS_SIGMA_M,
                           sigma_R_B=DIMORPHOS_RADIUS_SIGMA_M,
                           sigma_density=SYSTEM_DENSITY_SIGMA_KG_M3,
                           sigma_a=0.0, G=G_PAPER):
    """Uncertainty envelope of ``B Q_A/k_A`` over the ±1σ box of (R_A, R_B, rho[, a]) (Meyer+23 §7).

    The product is evaluated at every corner of the box; masses follow from the radii and the
    (common) density, so q = (R_B/R_A)^3 at each corner. Because the product scales as
    ``rho^2 R_A^5 R_B^4 a^-7`` (monotonic in every input), its extrema over the box are at corners,
    so the corner min/max is the exact envelope of the box.

    Parameters
    ----------
    R_A, R_B, a_orb, density, H_sun, G
        Nominal values, as :func:`byorp_tide_product` (SI).
    sigma_R_A, sigma_R_B : float
        1-sigma radius errors [m] (defaults: Naidu et al. 2020, see module constants).
    sigma_density : float
        1-sigma density error [kg m^-3] (default 350, as quoted in Naidu et al. 2020; not verified).
    sigma_a : float
        1-sigma semimajor-axis error [m]; 0 (default) keeps a fixed, as the paper's "sizes and
        densities" envelope; :data:`MUTUAL_ORBIT_A_SIGMA_M` = 30 m to include it.

    Returns
    -------
    tuple of float
        (low, nominal, high) of B Q_A/k_A.
    """
    nominal = {"R_A": _positive("R_A", R_A), "R_B": _positive("R_B", R_B),
               "a_orb": _positive("a_orb", a_orb), "density": _positive("density", density)}
    sigmas = {"R_A": _nonnegative("sigma_R_A", sigma_R_A), "R_B": _nonnegative("sigma_R_B", sigma_R_B),
              "a_orb": _nonnegative("sigma_a", sigma_a),
              "density": _nonnegative("sigma_density", sigma_density)}
    for name, sig in sigmas.items():
        if sig >= nominal[name]:
            raise AnalyticInputError(f"sigma for {name} ({sig}) must be smaller than its nominal value")
    names = list(nominal)
    values = [(nominal[k] - sigmas[k], nominal[k] + sigmas[k]) if sigmas[k] > 0 else (nominal[k],)
              for k in names]
    corners = np.array(list(itertools.product(*values)), dtype=float)
    prods = byorp_tide_product(corners[:, 0], corners[:, 1], corners[:, 2], corners[:, 3], H_sun, G)
    prods = np.atleast_1d(prods)
    nom = byorp_tide_product(nominal["R_A"], nominal["R_B"], nominal["a_orb"], nominal["density"],
                             H_sun, G)
    return float(prods.min()), float(nom), float(prods.max())


def B_envelope(QA_over_kA, **kwargs):
    """(B_low, B_nominal, B_high) at given Q_A/k_A from :func:`byorp_product_envelope` (same kwargs).

    Returns
    -------
    tuple
        Three floats (or arrays, for array ``QA_over_kA``) of B (dimensionless).
    """
    qk = _positive_array("QA_over_kA", QA_over_kA)
    lo, nom, hi = byorp_product_envelope(**kwargs)
    return tuple(_as_output(v / qk, QA_over_kA) for v in (lo, nom, hi))


def QA_over_kA_envelope(B, **kwargs):
    """(Q/k_low, Q/k_nominal, Q/k_high) at given B — the cyan band of Meyer+23 Fig. ``BQk_plot``.

    Same keyword arguments as :func:`byorp_product_envelope`.
    """
    b = _positive_array("B", B)
    lo, nom, hi = byorp_product_envelope(**kwargs)
    return tuple(_as_output(v / b, B) for v in (lo, nom, hi))
