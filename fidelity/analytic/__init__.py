"""Analytic comparison models for tidally evolving synchronous binaries (Meyer+23 §4.3, §7; note §F).

Everything is SI (m, kg, s, rad). Conversions to years or degrees belong to the caller
(:mod:`fidelity.units`). ``a`` (or ``a_orb``) is always the **mutual-orbit semimajor axis**, never an
ellipsoid semiaxis (Meyer+23 §4.3 makes the same remark). Only numpy and scipy are used.

Contents
--------
* Helpers: :func:`mean_motion`, :func:`kepler_period`, :func:`spin_disruption_rate`,
  :func:`q_over_k_nimmo` (Q/k ≈ 300 R, Nimmo & Matsuyama 2019 as used in Meyer+23 §3.1).
* Goldreich & Sari (2009), e ≪ 1 (Meyer+23 Eqs. ``analytic_sma``/``analytic_eccentricity``, note §F):
  :func:`gs_adot_over_a`, :func:`gs_edot_over_e`, closed-form :func:`gs_a_of_t`, :func:`gs_e_of_t`.
* Libration damping of Jacobson et al. with the paper's footnoted 1/C correction (Meyer+23 §4.3,
  note §F reading): :func:`libration_s`, :func:`libration_frequency`, :func:`libration_damping_rate`,
  :func:`libration_efolding_time`, :func:`libration_amplitude_evolution`, and the note's
  constant-torque cross-check :func:`libration_decay_rate_constant_torque`.
* BYORP–tide equilibrium (Meyer+23 §7 Eq. ``byorp_equation``; Jacobson & Scheeres 2011 ApJL;
  McMahon & Scheeres 2010; note §F units reading): :func:`solar_byorp_parameter`,
  :func:`byorp_tide_product`, :func:`B_from_QA_over_kA`, :func:`QA_over_kA_from_B`,
  :func:`byorp_product_envelope`, :func:`B_envelope`, :func:`QA_over_kA_envelope`.

Notes on the readings (note §F, §I items 6–7)
---------------------------------------------
* In the libration formulas the moments ``C`` (and ``A``, ``B`` inside ``S``) are **dimensionless**,
  normalised by ``M_B R_B^2``; ``K(m)`` is the complete elliptic integral of the first kind with
  **parameter** ``m = sin^2 Phi`` (``scipy.special.ellipk``); the printed ``(R_A/ã)`` is the ratio
  ``R_A/a``.
* In the BYORP equation ``ã = a/R_A`` (orbit in primary radii), ``a_sun`` in metres and ``F_s`` in N,
  which makes ``B Q_A/k_A`` dimensionless.
* ``F_s``: the paper says only "F_s ≈ 1e17". Here the default is derived from named constants,
  ``F_s = (S_0/c) (1 au)^2 = 1.01599e17 N`` (:data:`SOLAR_FLUX_CONSTANT_N`); the paper's rounded
  value is :data:`SOLAR_FLUX_CONSTANT_PAPER_N`. The two differ by 1.6 % in ``H_sun`` and ``B``.

Modules: ``_base`` (constants, validation, helpers), ``orbit``, ``libration``, ``byorp``; everything
is importable from here.
"""

from fidelity.analytic._base import (AnalyticInputError, G_PAPER, AU_M, SPEED_OF_LIGHT_M_S,
                                     SOLAR_CONSTANT_W_M2, SOLAR_FLUX_CONSTANT_N, SOLAR_FLUX_CONSTANT_PAPER_N,
                                     DIDYMOS_HELIO_A_AU, DIDYMOS_HELIO_E, NIMMO_Q_OVER_K_PER_M,
                                     DIDYMOS_RADIUS_SIGMA_M, DIMORPHOS_RADIUS_SIGMA_M,
                                     SYSTEM_DENSITY_SIGMA_KG_M3, MUTUAL_ORBIT_A_SIGMA_M, mean_motion,
                                     kepler_period, spin_disruption_rate, q_over_k_nimmo)
from fidelity.analytic.orbit import gs_adot_over_a, gs_edot_over_e, gs_a_of_t, gs_e_of_t
from fidelity.analytic.libration import (libration_s, libration_frequency, libration_damping_rate,
                                         libration_efolding_time, libration_amplitude_evolution,
                                         libration_decay_rate_constant_torque)
from fidelity.analytic.byorp import (solar_byorp_parameter, byorp_tide_product, B_from_QA_over_kA,
                                     QA_over_kA_from_B, byorp_product_envelope, B_envelope,
                                     QA_over_kA_envelope)

__all__ = [
    "AnalyticInputError",
    "G_PAPER",
    "AU_M",
    "SPEED_OF_LIGHT_M_S",
    "SOLAR_CONSTANT_W_M2",
    "SOLAR_FLUX_CONSTANT_N",
    "SOLAR_FLUX_CONSTANT_PAPER_N",
    "DIDYMOS_HELIO_A_AU",
    "DIDYMOS_HELIO_E",
    "NIMMO_Q_OVER_K_PER_M",
    "DIDYMOS_RADIUS_SIGMA_M",
    "DIMORPHOS_RADIUS_SIGMA_M",
    "SYSTEM_DENSITY_SIGMA_KG_M3",
    "MUTUAL_ORBIT_A_SIGMA_M",
    "mean_motion",
    "kepler_period",
    "spin_disruption_rate",
    "q_over_k_nimmo",
    "gs_adot_over_a",
    "gs_edot_over_e",
    "gs_a_of_t",
    "gs_e_of_t",
    "libration_s",
    "libration_frequency",
    "libration_damping_rate",
    "libration_efolding_time",
    "libration_amplitude_evolution",
    "libration_decay_rate_constant_torque",
    "solar_byorp_parameter",
    "byorp_tide_product",
    "B_from_QA_over_kA",
    "QA_over_kA_from_B",
    "byorp_product_envelope",
    "B_envelope",
    "QA_over_kA_envelope",
]
