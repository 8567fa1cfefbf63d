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

The dissipation effects (tides, NPA and any registered one) come with the model's EffectSet
(mutual_potential/effects; one packed parameter array in ``args``); :func:`tide_params` and
:func:`npa_params` remain as the tides' / NPA's parameter packing for one system.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Mapping

import numpy as np

from . import effects as _effects
from .bodies import Body
from .effects.npa import MUQ_RELATIONS, NPA_DIRECTIONS, NPA_RATE_MODELS, NPASpec, muq  # noqa: F401
from .effects.tides import TIDE_BAND_MEASURES, TIDE_BANDS, TideSpec  # noqa: F401  (re-exports)
from .errors import SpecError, check_choice as _choice, check_positive as _pos  # noqa: F401
from .kernels.diagnostics import DIAG_COLUMNS, N_DIAG, diagnostics_kernel, total_energy
from .state import N_STATE

SYNC_X_AXES = ("to-primary", "from-primary")


@dataclass(frozen=True)
class SystemSpec:
    """Resolved physical system: G [m^3 kg^-1 s^-2], the two bodies, dissipation, expansion order
    (hifi only; the simple model is degree 2 by construction). ``tides``, ``npa``: the built-in
    effects' specs (mutual_potential/effects); ``effects``: specs of effects registered from outside
    the package, by effect name (absent: that effect off)."""

    G: float
    primary: Body
    secondary: Body
    tides: TideSpec = field(default_factory=TideSpec)
    npa: NPASpec = field(default_factory=NPASpec)
    order: int = 2
    effects: Mapping = field(default_factory=dict)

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
        if not isinstance(self.effects, Mapping):
            raise SpecError("system.effects must be a mapping of effect name -> spec")
        if int(self.order) != self.order or self.order < 0:
            raise SpecError(f"system.order must be a non-negative integer, got {self.order!r}")

    @property
    def reduced_mass(self) -> float:
        return self.primary.mass * self.secondary.mass / (self.primary.mass + self.secondary.mass)

    @property
    def mu(self) -> float:
        """G (M_A + M_B) [m^3 s^-2]."""
        return self.G * (self.primary.mass + self.secondary.mass)


def tide_params(system: SystemSpec) -> np.ndarray:
    """Parameter array of kernels.tides (layout TP_*) for this system (the tides effect's pack)."""
    return _effects.tides.pack(system.tides, system)


def npa_params(system: SystemSpec) -> np.ndarray:
    """Parameter array of kernels.npa (layout NP_*) for this system's secondary (the NPA effect's pack)."""
    return _effects.npa.pack(system.npa, system)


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
    drivers bound to them (chunk_driver takes kernels.dop853.dop853_chunk's arguments from ``args``
    on, plus final bools ``events``: locate the form's event function's roots, and ``use_cap``: the
    reversal step cap, kernels/reversal.py); to_internal(y (20,)) -> z (n,); from_internal(Z (k, n), y_ref (20,)) -> Y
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
    effects : the model's EffectSet (mutual_potential/effects: every registered effect, its spec and
        the packed parameter array ``effects.params``, which is also inside args).
    options : the model options actually used (e.g. sync_x_axis).
    chunk_driver, step_driver : optional cached numba wrappers of kernels.dop853.dop853_chunk /
        initial_step with this model's rhs/guard (and step cap) bound (dop853_chunk's arguments from
        ``args`` on, then a final bool ``use_cap``; initial_step's minus rhs; see
        kernels/simple_driver.py). None: integrate.py calls the generic kernels with the dispatchers
        (correct, but recompiled in every process).
    """

    name: str
    rhs: Any
    guard: Any
    args: tuple
    system: SystemSpec
    potential_fn: Callable = field(repr=False)
    effects: Any = field(repr=False)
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
    def effect_p(self) -> np.ndarray:
        """The packed parameter array of every effect (kernels/effect_chain.py layout)."""
        return self.effects.params

    @property
    def tide_p(self) -> np.ndarray:
        """The tidal parameter block (kernels.tides layout TP_*), a view into :attr:`effect_p`."""
        return self.effects.block(self.effects.params, "tides")

    @property
    def npa_p(self) -> np.ndarray:
        """The NPA parameter block (kernels.npa layout NP_*), a view into :attr:`effect_p`."""
        return self.effects.block(self.effects.params, "npa")

    def effect_power(self, Y) -> Dict[str, np.ndarray]:
        """Power dE/dt [W] of every effect at each sample row (n, 20): {power column: (n,)}
        (compiled: kernels.effect_chain.effects_power_rows over the model's chain)."""
        from .effects.chain import power_rows

        Y = _rows(Y)
        s = self.system
        P = power_rows(self.effects.chain, self.effects.sizes)(self.effects.params, Y, np.array(s.secondary.inertia, float),
                                           float(s.reduced_mass))
        return {c: P[:, j].copy() for j, c in enumerate(self.effects.power_columns)}

    @property
    def sync_sign(self) -> float:
        return 1.0 if self.options.get("sync_x_axis", "to-primary") == "to-primary" else -1.0

    def potential(self, Y) -> np.ndarray:
        """Mutual potential energy V [J] of each sample row (n, 20) -> (n,)."""
        return np.asarray(self.potential_fn(_rows(Y)), dtype=np.float64)

    def diagnostics(self, t, Y) -> Dict[str, np.ndarray]:
        """All output columns of DESIGN.md "Output contract" (t_s first), SI, for samples Y (n, 20),
        then one power column per effect (:meth:`effect_power`)."""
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
        cols.update(self.effect_power(Y))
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


def scalar_args(values) -> tuple:
    """``values`` (a 1-D array of parameters: a model's system parameters, an EffectSet's packed
    effect parameters) as a tuple of Python floats, the form both models put in ``Model.args``.

    Why not the array: an array taken out of the argument tuple costs an atomic reference-count
    increment and decrement in every call of a compiled right-hand side (16 per call of the simple
    model's, seen in its machine code); a tuple of floats has no reference count. Same values, same
    arithmetic, so the runs are bit-identical (issue 11: secondary-frame RHS ~100 -> 63-76 ns)."""
    return tuple(float(v) for v in values)


def _check_sync(options: dict):
    opts = dict(options)
    sync = opts.pop("sync_x_axis", "to-primary")
    _choice("options.sync_x_axis", sync, SYNC_X_AXES)
    return {"sync_x_axis": sync}, opts
