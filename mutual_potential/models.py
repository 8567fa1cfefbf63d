"""Physical system specification, dissipation options, the `Model` object and the model registry.

A model is a pair of numba dispatchers ``rhs(t, y, args, out)`` / ``guard(t, y, args)`` plus its
argument arrays, the mutual-potential evaluator ``V(Y)`` and the inertias; energies, angular momentum
and every output column come from the shared kernels (kernels.diagnostics), so a new model (the "hifi"
one in mutual_potential/hifi.py, the "simple" one in mutual_potential/simple.py) only supplies its
rhs, guard, potential and what it is (:class:`ModelInfo`: capabilities as fields, available
without building through :func:`model_info`):

    INFO = ModelInfo(name="hifi", summary=..., uses_primary_figure=True, methods=("dop853", ...))

    @register_model("hifi", INFO)
    def _build_hifi(system, **options) -> Model: ...

The shared tidal and NPA parameter arrays are built by :func:`tide_params` and :func:`npa_params`.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Mapping

import numpy as np

from .bodies import Body
from .kernels import npa as _npa
from .kernels import tides as _tides
from .kernels.diagnostics import DIAG_COLUMNS, N_DIAG, diagnostics_kernel, total_energy
from .state import N_STATE


class SpecError(ValueError):
    """Invalid system / dissipation / model specification (the message names the field)."""


TIDE_BANDS = ("jacobson-scheeres", "none")
TIDE_BAND_MEASURES = ("perpendicular", "full")
NPA_RATE_MODELS = ("sharma-relaxation", "prescribed")
NPA_DIRECTIONS = ("paper", "perpendicular")
MUQ_RELATIONS = ("paper", "murray-dermott")
SYNC_X_AXES = ("to-primary", "from-primary")


def _choice(name, value, allowed):
    if value not in allowed:
        raise SpecError(f"{name} must be one of {allowed}, got {value!r}")


def _pos(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise SpecError(f"{name} must be finite and > 0, got {value!r}")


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
        _pos("tides.qk_primary", self.qk_primary)
        _choice("tides.band_measure", self.band_measure, TIDE_BAND_MEASURES)
        _pos("tides.qk_secondary", self.qk_secondary)
        _choice("tides.band", self.band, TIDE_BANDS)
        if self.band_tau_s is not None:
            _pos("tides.band_tau_s", self.band_tau_s)

    @property
    def enabled(self) -> bool:
        return bool(self.enabled_primary or self.enabled_secondary)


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
        _choice("npa.rate_model", self.rate_model, NPA_RATE_MODELS)
        _choice("npa.muq_relation", self.muq_relation, MUQ_RELATIONS)
        _choice("npa.direction", self.direction, NPA_DIRECTIONS)
        _pos("npa.shape_factor_D", self.shape_factor_D)
        if self.qk is not None:
            _pos("npa.qk", self.qk)
        e = float(self.edot_W)
        if not math.isfinite(e) or e > 0.0:
            raise SpecError(f"npa.edot_W must be finite and <= 0 (dissipation), got {self.edot_W!r}")
        _pos("npa.switch_ratio", self.switch_ratio)
        if self.switch_ratio <= 1.0:
            raise SpecError(f"npa.switch_ratio must be > 1, got {self.switch_ratio!r}")


@dataclass(frozen=True)
class SystemSpec:
    """Resolved physical system: G [m^3 kg^-1 s^-2], the two bodies, dissipation, expansion order
    (hifi only; the simple model is degree 2 by construction)."""

    G: float
    primary: Body
    secondary: Body
    tides: TideSpec = field(default_factory=TideSpec)
    npa: NPASpec = field(default_factory=NPASpec)
    order: int = 2

    def __post_init__(self):
        _pos("system.G", self.G)
        if not isinstance(self.primary, Body):
            raise SpecError("system.primary must be a bodies.Body")
        if not isinstance(self.secondary, Body):
            raise SpecError("system.secondary must be a bodies.Body")
        if not isinstance(self.tides, TideSpec):
            raise SpecError("system.tides must be a TideSpec")
        if not isinstance(self.npa, NPASpec):
            raise SpecError("system.npa must be a NPASpec")
        if int(self.order) != self.order or self.order < 0:
            raise SpecError(f"system.order must be a non-negative integer, got {self.order!r}")

    @property
    def reduced_mass(self) -> float:
        return self.primary.mass * self.secondary.mass / (self.primary.mass + self.secondary.mass)

    @property
    def mu(self) -> float:
        """G (M_A + M_B) [m^3 s^-2]."""
        return self.G * (self.primary.mass + self.secondary.mass)


def muq(system: SystemSpec) -> float:
    """muQ [Pa] of the secondary from Q/k (Meyer+23 §3.2; note §C.3): f G (Q/k) rho^2 R^2."""
    s = system.secondary
    qk = system.npa.qk if system.npa.qk is not None else system.tides.qk_secondary
    f = 1.0 if system.npa.muq_relation == "paper" else 4.0 * math.pi / 19.0
    return f * system.G * qk * s.density ** 2 * s.radius_eq ** 2


def tide_params(system: SystemSpec) -> np.ndarray:
    """Parameter array of kernels.tides (layout TP_*) for this system."""
    A, B, t = system.primary, system.secondary, system.tides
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


def npa_params(system: SystemSpec) -> np.ndarray:
    """Parameter array of kernels.npa (layout NP_*) for this system's secondary."""
    n, s = system.npa, system.secondary
    p = np.zeros(_npa.N_NPA_PARAMS)
    p[_npa.NP_ON] = 1.0 if n.enabled else 0.0
    p[_npa.NP_RATE] = _npa.RATE_SHARMA if n.rate_model == "sharma-relaxation" else _npa.RATE_PRESCRIBED
    p[_npa.NP_EDOT] = float(n.edot_W)
    a_long = s.semiaxes[0] if s.semiaxes is not None else s.max_extent
    p[_npa.NP_COEF] = s.density * a_long ** 2 / (n.shape_factor_D * muq(system))
    p[_npa.NP_DIR] = _npa.DIR_PAPER if n.direction == "paper" else _npa.DIR_PERPENDICULAR
    p[_npa.NP_SWITCH] = float(n.switch_ratio)
    return p


def _rows(Y) -> np.ndarray:
    Y = np.ascontiguousarray(np.atleast_2d(np.asarray(Y, dtype=np.float64)))
    if Y.shape[1] != N_STATE:
        raise SpecError(f"state samples must have {N_STATE} columns, got shape {Y.shape}")
    return Y


@dataclass(frozen=True)
class InternalForm:
    """The variables a model is integrated in when they differ from the common 20-element state
    (e.g. the simple model's secondary-frame form, kernels/simple_bframe.py). Everything outside
    mutual_potential.integrate sees only the common state: integrate.py converts at sample and chunk
    boundaries and carries the internal state in ``IntegratorState.z`` (exact continuation).

    name : label of the form; n : its length; rhs, guard : numba dispatchers over the internal state
    (same signatures as Model.rhs/guard, same ``args``); chunk_driver, step_driver : cached DOP853
    drivers bound to them (chunk_driver takes kernels.dop853.dop853_chunk's arguments without rhs and
    guard, plus a final bool ``events``: locate the form's event function's roots); to_internal(y (20,)) -> z (n,); from_internal(Z (k, n), y_ref (20,)) -> Y
    (k, 20), y_ref supplying what the internal form holds constant (the simple model: QA);
    scale(sc (20,)) -> (n,): the dimensionless-atol scale of the internal components.
    """

    name: str
    n: int
    rhs: Any = field(repr=False)
    guard: Any = field(repr=False)
    chunk_driver: Any = field(repr=False)
    step_driver: Any = field(repr=False)
    to_internal: Callable = field(repr=False)
    from_internal: Callable = field(repr=False)
    scale: Callable = field(repr=False)


@dataclass(frozen=True)
class Model:
    """A compiled dynamical model (DESIGN.md "Models").

    rhs(t, y, args, out), guard(t, y, args) -> int : numba dispatchers.
    args : tuple of float64 arrays passed to both.
    system : the resolved SystemSpec.
    potential_fn : (Y (n,20)) -> V (n,) [J], the model's mutual potential energy.
    tide_p, npa_p : the shared tidal / NPA parameter arrays (also inside args).
    options : the model options actually used (e.g. sync_x_axis).
    chunk_driver, step_driver : optional cached numba wrappers of kernels.dop853.dop853_chunk /
        initial_step with this model's rhs/guard bound (same arguments minus rhs, guard; see
        kernels/simple_driver.py). None: integrate.py calls the generic kernels with the dispatchers
        (correct, but recompiled in every process).
    """

    name: str
    rhs: Any
    guard: Any
    args: tuple
    system: SystemSpec
    potential_fn: Callable = field(repr=False)
    tide_p: np.ndarray = field(repr=False)
    npa_p: np.ndarray = field(repr=False)
    options: Mapping = field(default_factory=dict)
    chunk_driver: Any = field(default=None, repr=False)
    step_driver: Any = field(default=None, repr=False)
    # --- hifi hook: fixed-step LGVI driver (kernels.lgvi.lgvi_chunk with the model's gravity and guard
    # bound, arguments (args, IA, IB, m, t, y, h, n_steps, max_steps, Y_out, y_end)); required when
    # the model's ModelInfo.methods lists "lgvi" (integrate.METHODS["lgvi"].model_field). Set by
    # mutual_potential/hifi.py.
    lgvi_driver: Any = field(default=None, repr=False)
    # --- optional internal integration form (InternalForm) used by method "dop853"; None: the
    # common state is integrated with rhs/guard.
    internal: Any = field(default=None, repr=False)
    # --- what the model is (ModelInfo of its registration; set by the registered builder).
    info: "ModelInfo | None" = field(default=None, repr=False)

    @property
    def sync_sign(self) -> float:
        return 1.0 if self.options.get("sync_x_axis", "to-primary") == "to-primary" else -1.0

    def potential(self, Y) -> np.ndarray:
        """Mutual potential energy V [J] of each sample row (n, 20) -> (n,)."""
        return np.asarray(self.potential_fn(_rows(Y)), dtype=np.float64)

    def diagnostics(self, t, Y) -> Dict[str, np.ndarray]:
        """All output columns of DESIGN.md "Output contract" (t_s first), SI, for samples Y (n, 20)."""
        Y = _rows(Y)
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        if t.shape[0] != Y.shape[0]:
            raise SpecError(f"t has {t.shape[0]} entries but Y has {Y.shape[0]} rows")
        s = self.system
        out = np.empty((Y.shape[0], N_DIAG))
        diagnostics_kernel(Y, self.potential(Y), s.G, s.primary.mass, s.secondary.mass,
                           np.array(s.primary.inertia, float), np.array(s.secondary.inertia, float),
                           self.sync_sign, out)
        cols = {"t_s": t.copy()}
        for i, name in enumerate(DIAG_COLUMNS):
            cols[name] = out[:, i].copy()
        return cols

    def energy(self, y) -> float:
        """Total mechanical energy [J] (orbit + both rotations + V) of one state."""
        Y = _rows(y)
        s = self.system
        return float(total_energy(Y, self.potential(Y), s.primary.mass, s.secondary.mass,
                                  np.array(s.primary.inertia, float),
                                  np.array(s.secondary.inertia, float))[0])

    def energies(self, Y) -> np.ndarray:
        """Total mechanical energy [J] of each sample row."""
        Y = _rows(Y)
        s = self.system
        return total_energy(Y, self.potential(Y), s.primary.mass, s.secondary.mass,
                            np.array(s.primary.inertia, float), np.array(s.secondary.inertia, float))

    def angular_momentum(self, y) -> np.ndarray:
        """Total angular momentum about the barycentre [kg m^2/s], N components, of one state."""
        d = self.diagnostics([0.0], y)
        return np.array([d["Hx"][0], d["Hy"][0], d["Hz"][0]])

    def derivative(self, y, t: float = 0.0) -> np.ndarray:
        """rhs evaluated once (convenience for tests and diagnostics)."""
        out = np.empty(N_STATE)
        self.rhs(float(t), np.ascontiguousarray(y, dtype=np.float64), self.args, out)
        return out


@dataclass(frozen=True)
class ModelInfo:
    """What a registered model is, declared with its registration and available without building it
    (fidelity.setup needs it before it builds the system: :func:`model_info`).

    name : registry name. summary : one line for the CLI / README listings.
    uses_primary_figure : whether the model's gravity sees the primary's figure (False: the primary
        acts as a point mass, the set-up replaces a non-spherical primary by its volume-equivalent
        sphere and the equilibrium omits the primary's J2 term, note §E.3).
    methods : the integration methods it supports (keys of mutual_potential.integrate.METHODS; a
        method's ``conservative_only`` flag says whether it refuses tides and NPA).
    formulations : values of the model option ``formulation`` (the variables method "dop853"
        integrates), default first; () = no such option (the common 20-element state only).
    event_formulations : the formulations whose internal form locates the tidal band's edges
        (``integrator.tide_events``).
    expansion_orders : values of the model option ``order`` (degree of the mutual-potential
        expansion); () = fixed degree 2 (MacCullagh), no such option.
    """

    name: str
    summary: str
    uses_primary_figure: bool
    methods: tuple
    formulations: tuple = ()
    event_formulations: tuple = ()
    expansion_orders: tuple = ()

    def __post_init__(self):
        from .integrate import METHODS

        bad = [m for m in self.methods if m not in METHODS]
        if not self.methods or bad:
            raise SpecError(f"model {self.name!r}: methods must be a non-empty subset of {tuple(METHODS)}, "
                            f"got {self.methods!r}")
        if not set(self.event_formulations) <= set(self.formulations):
            raise SpecError(f"model {self.name!r}: event_formulations {self.event_formulations!r} are not "
                            f"among its formulations {self.formulations!r}")

    @property
    def conservative_only_methods(self) -> tuple:
        """The supported methods that refuse tides and NPA (e.g. "lgvi")."""
        from .integrate import METHODS

        return tuple(m for m in self.methods if METHODS[m].conservative_only)


@dataclass(frozen=True)
class _Entry:
    builder: Callable[..., Model]
    info: ModelInfo


_REGISTRY: Dict[str, _Entry] = {}
# Built-in models live in their own modules, imported on first use (build_model, model_info).
_LAZY = {"simple": "mutual_potential.simple", "hifi": "mutual_potential.hifi"}


def register_model(name: str, info: ModelInfo):
    """Decorator registering ``builder(system, **options) -> Model`` under ``name`` with its
    :class:`ModelInfo`. The decorated builder returns its Model with ``info`` attached, and
    :func:`build_model` checks that the model sets the compiled driver of every method it declares."""
    if not isinstance(info, ModelInfo) or info.name != name:
        raise SpecError(f"model {name!r} must be registered with ModelInfo(name={name!r}, ...)")

    def deco(fn):
        old = _REGISTRY.get(name)
        if old is not None and old.builder.__wrapped__ is not fn:
            raise SpecError(f"model {name!r} is already registered")

        @functools.wraps(fn)
        def build(system, **options):
            m = fn(system, **options)
            return m if m.info is info else dataclasses.replace(m, info=info)

        _REGISTRY[name] = _Entry(build, info)
        return build
    return deco


def available_models() -> tuple:
    return tuple(sorted(set(_REGISTRY) | set(_LAZY)))


def _entry(name: str) -> _Entry:
    if name not in _REGISTRY and name in _LAZY:
        importlib.import_module(_LAZY[name])
    if name not in _REGISTRY:
        raise SpecError(f"unknown model {name!r}; available: {available_models()}")
    return _REGISTRY[name]


def model_info(name: str) -> ModelInfo:
    """The :class:`ModelInfo` of the registered model ``name`` (without building it)."""
    return _entry(name).info


def build_model(name: str, system: SystemSpec, **options) -> Model:
    """Build the registered model ``name`` for ``system`` (models in _LAZY are imported on demand)."""
    from .integrate import METHODS

    entry = _entry(name)
    if not isinstance(system, SystemSpec):
        raise SpecError("system must be a SystemSpec")
    m = entry.builder(system, **options)
    for meth in entry.info.methods:
        fld = METHODS[meth].model_field
        if fld is not None and getattr(m, fld) is None:
            raise SpecError(f"model {name!r} declares method {meth!r} but sets no Model.{fld}")
    return m


def _check_sync(options: dict):
    opts = dict(options)
    sync = opts.pop("sync_x_axis", "to-primary")
    _choice("options.sync_x_axis", sync, SYNC_X_AXES)
    return {"sync_x_axis": sync}, opts
