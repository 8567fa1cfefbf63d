"""Constant-Q tides as an effect (Meyer+23 §3.1; note §B): spec, ``[dissipation]`` keys, packing.

The compiled physics is kernels/tides.py (``tide_effect``: torques on both bodies, the orbit's
reaction gamma_orb and the power dE/dt = -sum_i |Gamma_i| |phidot_i,perp|, note §B.4). The tides
conserve the total angular momentum exactly and dissipate energy (``conservative = False``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import check_choice, check_positive
from .base import Effect, declare_config, spec_values

TIDE_BANDS = ("jacobson-scheeres", "none")
TIDE_BAND_MEASURES = ("perpendicular", "full")


@dataclass(frozen=True)
class TideSpec:
    """Constant-Q tides (Meyer+23 §3.1; note §B).

    enabled_primary, enabled_secondary : bool
        Tide raised on A / on B.
    qk_primary, qk_secondary : float
        Q/k of A and B (nominal, rounded 300 R: 1e5 and 2.5e4; Meyer+23 §3.1).
    band : "jacobson-scheeres" | "none"
        Near-synchronous linearisation (note §B.3: tau = sqrt(6/(pi G rho)), delta = Gamma0 tau / I_z,
        torque I_z |phidot| / tau inside the band) or the pure sign law.
    band_tau_s : float or None
        Override tau [s] for both bodies (None: the density formula).
    band_measure : "perpendicular" | "full"
        Relative-spin magnitude tested against the band: |phidot_perp| (default; the part of the
        relative spin that moves the bulge, continuous torque) or the full |phidot| (GUBAS form,
        note §B.3). Identical for planar libration. See kernels/tides.py for the reasoning.
    """

    enabled_primary: bool = False
    enabled_secondary: bool = False
    qk_primary: float = 1.0e5
    qk_secondary: float = 2.5e4
    band: str = "jacobson-scheeres"
    band_tau_s: float | None = None
    band_measure: str = "perpendicular"

    def __post_init__(self):
        check_positive("tides.qk_primary", self.qk_primary)
        check_choice("tides.band_measure", self.band_measure, TIDE_BAND_MEASURES)
        check_positive("tides.qk_secondary", self.qk_secondary)
        check_choice("tides.band", self.band, TIDE_BANDS)
        if self.band_tau_s is not None:
            check_positive("tides.band_tau_s", self.band_tau_s)

    @property
    def enabled(self) -> bool:
        return bool(self.enabled_primary or self.enabled_secondary)


#: ``[dissipation]`` key -> TideSpec field (types and defaults are TideSpec's).
_KEYS = {"qk_primary": "qk_primary", "qk_secondary": "qk_secondary", "tide_band": "band",
         "tide_band_tau_s": "band_tau_s", "tide_band_measure": "band_measure"}
TideConfig, _CONFIG_KEYS = declare_config(
    "tides", TideSpec, {"tides": True, "tide_primary": True, "tide_secondary": True}, _KEYS,
    """The tides' ``[dissipation]`` keys (README "Scenario fields"): ``tides`` (master switch),
    ``tide_primary`` / ``tide_secondary`` (tide raised on A / B), ``qk_primary``, ``qk_secondary``
    (Q/k, nominal rounded 300 R values 1e5 / 2.5e4, Meyer+23 §3.1, note §B.1), ``tide_band``
    (``"jacobson-scheeres"`` note §B.3 linear band, or ``"none"``: pure sign law),
    ``tide_band_tau_s`` (override of the band time tau [s]), ``tide_band_measure``
    (``"perpendicular"`` | ``"full"``, kernels/tides.py).""")


def from_config(d, on: bool = True) -> TideSpec:
    """TideSpec from the ``[dissipation]`` keys of :data:`TideConfig` (``on``: global switch)."""
    return TideSpec(enabled_primary=bool(on and d.tides and d.tide_primary),
                    enabled_secondary=bool(on and d.tides and d.tide_secondary), **spec_values(d, _KEYS))


def pack(t: TideSpec, system) -> np.ndarray:
    """Parameter array of kernels.tides (layout TP_*) for this system."""
    from ..kernels import tides as _tides

    A, B = system.primary, system.secondary
    p = np.zeros(_tides.N_TIDE_PARAMS)
    p[_tides.TP_K_A] = _tides.tide_coefficient(t.qk_primary, system.G, B.mass, A.radius_eq)
    p[_tides.TP_K_B] = _tides.tide_coefficient(t.qk_secondary, system.G, A.mass, B.radius_eq)
    p[_tides.TP_TAU_A] = t.band_tau_s if t.band_tau_s is not None else _tides.band_time(system.G, A.density)
    p[_tides.TP_TAU_B] = t.band_tau_s if t.band_tau_s is not None else _tides.band_time(system.G, B.density)
    p[_tides.TP_IZ_A] = max(A.inertia)
    p[_tides.TP_IZ_B] = max(B.inertia)
    p[_tides.TP_MEASURE] = (_tides.MEASURE_FULL if t.band_measure == "full" else _tides.MEASURE_PERPENDICULAR)
    p[_tides.TP_BAND] = (_tides.BAND_JACOBSON_SCHEERES if t.band == "jacobson-scheeres"
                         else _tides.BAND_NONE)
    p[_tides.TP_ON_A] = 1.0 if t.enabled_primary else 0.0
    p[_tides.TP_ON_B] = 1.0 if t.enabled_secondary else 0.0
    p[_tides.TP_MRED] = system.reduced_mass
    return p


#: The tides: dissipative (energy), torque-free on the system as a whole (H exact, note §B.4).
EFFECT = Effect(name="tides", spec=TideSpec, pack=pack, n_params=11, kernel="mutual_potential.kernels.tides:tide_effect",
                conservative=False, config=TideConfig, from_config=from_config, config_keys=_CONFIG_KEYS,
                power_column="power_tides_W",
                power_description="tidal power dE/dt = -sum_i |Gamma_i| |phidot_i,perp| (<= 0; note §B.4)")
