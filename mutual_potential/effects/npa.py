"""NPA (wobble) damping of the secondary as an effect (Meyer+23 §3.2; note §C): spec,
``[dissipation]`` keys, packing.

The compiled physics is kernels/npa.py (``npa_effect``: the effective torque in B body components,
note §C.4, and its power w . Gamma = Edot <= 0). It keeps |H| in the body and dissipates energy
(``conservative = False``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SpecError, check_choice, check_positive
from .base import Effect, declare_config, spec_values

NPA_RATE_MODELS = ("sharma-relaxation", "prescribed")
NPA_DIRECTIONS = ("paper", "perpendicular")
MUQ_RELATIONS = ("paper", "murray-dermott")


@dataclass(frozen=True)
class NPASpec:
    """NPA (wobble) dissipation of the secondary as an effective torque (Meyer+23 §3.2; note §C).

    enabled : bool
    rate_model : "sharma-relaxation" | "prescribed"
        sharma-relaxation (default; note §C.2 substitute for Breiter et al. 2012, whose Psi is
        unavailable): Edot = -(T - L^2/2C)/T_d, T_d = D muQ/(rho a^2 Omega^3), Omega = |w_B|,
        a = longest semiaxis. prescribed: Edot = edot_W (tests).
    shape_factor_D : float
        D of Sharma, Burns & Hui (2005), "a few hundred"; default 200.
    muq_relation : "paper" | "murray-dermott"
        muQ = f G (Q/k) rho^2 R^2 with f = 1 (Meyer+23 §3.2, default) or 4 pi/19 (note §C.3).
    qk : float or None
        Q/k used for muQ (None: TideSpec.qk_secondary, as the paper uses the same Q).
    edot_W : float
        Prescribed rate [W], must be <= 0.
    direction : "paper" | "perpendicular"
        paper: note §C.4 torque, switched to the perpendicular form where |w.G_hat| < |w_perp|/switch_ratio
        (regularisation of the Hz = 0 singularity; kernels/npa.py); perpendicular: along -w_perp.
    switch_ratio : float
        > 1; see direction.
    """

    enabled: bool = False
    rate_model: str = "sharma-relaxation"
    shape_factor_D: float = 200.0
    muq_relation: str = "paper"
    qk: float | None = None
    edot_W: float = 0.0
    direction: str = "paper"
    switch_ratio: float = 10.0

    def __post_init__(self):
        check_choice("npa.rate_model", self.rate_model, NPA_RATE_MODELS)
        check_choice("npa.muq_relation", self.muq_relation, MUQ_RELATIONS)
        check_choice("npa.direction", self.direction, NPA_DIRECTIONS)
        check_positive("npa.shape_factor_D", self.shape_factor_D)
        if self.qk is not None:
            check_positive("npa.qk", self.qk)
        e = float(self.edot_W)
        if not math.isfinite(e) or e > 0.0:
            raise SpecError(f"npa.edot_W must be finite and <= 0 (dissipation), got {self.edot_W!r}",
                            "npa.edot_W")
        check_positive("npa.switch_ratio", self.switch_ratio)
        if self.switch_ratio <= 1.0:
            raise SpecError(f"npa.switch_ratio must be > 1, got {self.switch_ratio!r}", "npa.switch_ratio")


#: ``[dissipation]`` key -> NPASpec field (types and defaults are NPASpec's).
_KEYS = {"npa_rate_model": "rate_model", "npa_D": "shape_factor_D", "npa_muq_relation": "muq_relation",
         "npa_qk": "qk", "npa_edot_W": "edot_W", "npa_direction": "direction",
         "npa_switch_ratio": "switch_ratio"}
NPAConfig, _CONFIG_KEYS = declare_config(
    "npa", NPASpec, {"npa": True}, _KEYS,
    """The NPA ``[dissipation]`` keys (README "Scenario fields"): ``npa`` (switch),
    ``npa_rate_model`` (``"sharma-relaxation"`` substitute of note §C.2, or ``"prescribed"`` with
    ``npa_edot_W`` [W] <= 0), ``npa_D`` (Sharma et al. 2005 shape factor), ``npa_muq_relation``
    (``"paper"`` f = 1 or ``"murray-dermott"`` f = 4 pi/19, note §C.3), ``npa_qk`` (Q/k for muQ,
    default qk_secondary), ``npa_direction`` (``"paper"`` note §C.4 or ``"perpendicular"``),
    ``npa_switch_ratio`` (> 1, regularisation of the Hz = 0 singularity).""")


def from_config(d, on: bool = True) -> NPASpec:
    """NPASpec from the ``[dissipation]`` keys of :data:`NPAConfig` (``on``: global switch)."""
    return NPASpec(enabled=bool(on and d.npa), **spec_values(d, _KEYS))


def muq(system) -> float:
    """muQ [Pa] of the secondary from Q/k (Meyer+23 §3.2; note §C.3): f G (Q/k) rho^2 R^2."""
    s = system.secondary
    qk = system.npa.qk if system.npa.qk is not None else system.tides.qk_secondary
    f = 1.0 if system.npa.muq_relation == "paper" else 4.0 * math.pi / 19.0
    return f * system.G * qk * s.density ** 2 * s.radius_eq ** 2


def pack(n: NPASpec, system) -> np.ndarray:
    """Parameter array of kernels.npa (layout NP_*) for this system's secondary."""
    from ..kernels import npa as _npa

    s = system.secondary
    p = np.zeros(_npa.N_NPA_PARAMS)
    p[_npa.NP_ON] = 1.0 if n.enabled else 0.0
    p[_npa.NP_RATE] = _npa.RATE_SHARMA if n.rate_model == "sharma-relaxation" else _npa.RATE_PRESCRIBED
    p[_npa.NP_EDOT] = float(n.edot_W)
    a_long = s.semiaxes[0] if s.semiaxes is not None else s.max_extent
    p[_npa.NP_COEF] = s.density * a_long ** 2 / (n.shape_factor_D * muq(system))
    p[_npa.NP_DIR] = _npa.DIR_PAPER if n.direction == "paper" else _npa.DIR_PERPENDICULAR
    p[_npa.NP_SWITCH] = float(n.switch_ratio)
    return p


EFFECT = Effect(
    name="npa", spec=NPASpec, pack=pack, n_params=6, kernel="mutual_potential.kernels.npa:npa_effect",
    conservative=False, power_column="power_npa_W",
    power_description="NPA damping power dE/dt = w_B . Gamma_NPA (<= 0; note §C.4)",
    config=NPAConfig, from_config=from_config, config_keys=_CONFIG_KEYS)
