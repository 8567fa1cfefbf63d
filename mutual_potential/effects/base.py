"""What an effect is (:class:`Effect`) and the packed set of a model's effects (:class:`EffectSet`).

An effect is a dissipative (or conservative) interaction added to the mutual gravity of both models:
its ``[dissipation]`` keys, its spec (validated once, in the spec's ``__post_init__``), its parameter
packing, its compiled kernel (torques, orbit acceleration and power: kernels/effect_chain.py
protocol), whether it conserves energy, and its power column. DESIGN.md "Adding an effect".

This module imports no numba: the declarations are read by the scenario parser (fidelity.config),
which must stay light; compiled kernels are named as ``"module:attribute"`` and resolved on first use.
"""
from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import SpecError


def _resolve(ref):
    """A compiled kernel given directly or as ``"package.module:attribute"``."""
    if not isinstance(ref, str):
        return ref
    mod, _, attr = ref.partition(":")
    return getattr(importlib.import_module(mod), attr)


@dataclass(frozen=True)
class Effect:
    """One effect (module docstring).

    name : identifier; also the SystemSpec field of a built-in effect's spec (``system.tides``) or
        the key of ``SystemSpec.effects`` for an effect registered from outside the package.
    spec : the spec class (frozen dataclass; validates its fields in ``__post_init__``, raising
        :class:`~mutual_potential.errors.SpecError` with ``field`` set; has an ``enabled`` property;
        ``spec()`` is the effect switched off).
    pack : ``pack(spec, system) -> float64 array``: the kernel's parameters for one system.
    n_params : their number (fixed: the compiled sum addresses the blocks at constant offsets).
    kernel : the compiled kernel (numba dispatcher, kernels/effect_chain.py protocol) or its
        ``"module:attribute"`` name.
    conservative : True if the effect conserves the total mechanical energy (then its power column
        is zero up to rounding); False for dissipation.
    power_column, power_description : output column of the effect's power dE/dt [W].
    config : frozen dataclass of the effect's ``[dissipation]`` keys with their defaults, its first
        field the effect's on/off switch (None: the effect has no scenario keys; it is then switched
        on through ``SystemSpec.effects``).
    from_config : ``from_config(dissipation, on) -> spec`` (``on``: the run's global dissipation
        switch); reads the keys of ``config`` from the composed ``[dissipation]`` section.
    config_keys : spec field -> ``[dissipation]`` key, for error messages (``"tides.band"`` ->
        ``"tide_band"``).
    """

    name: str
    spec: type
    pack: Callable[[Any, Any], np.ndarray] = field(repr=False)
    n_params: int
    kernel: Any = field(repr=False)
    conservative: bool
    power_column: str
    power_description: str
    config: type | None = None
    from_config: Callable | None = field(default=None, repr=False)
    config_keys: Mapping[str, str] = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if not self.name.isidentifier():
            raise SpecError(f"effect name must be an identifier, got {self.name!r}")
        if (self.config is None) != (self.from_config is None):
            raise SpecError(f"effect {self.name!r}: config and from_config go together")
        if not self.power_column.endswith("_W"):
            raise SpecError(f"effect {self.name!r}: power column {self.power_column!r} must end in _W")

    def compiled_kernel(self):
        return _resolve(self.kernel)

    def config_fields(self) -> tuple:
        """The ``dataclasses.Field`` s of the effect's ``[dissipation]`` keys (none without config)."""
        return dataclasses.fields(self.config) if self.config is not None else ()


def declare_config(name: str, spec: type, switches: Mapping[str, bool], keys: Mapping[str, str], doc: str):
    """An effect's ``[dissipation]`` keys from its spec: ``(config dataclass, config_keys)``.

    ``switches``: on/off keys (bool) with their defaults, the first being the effect's switch;
    ``keys``: ``[dissipation]`` key -> spec field, whose type and default are the spec's (one source
    of every default). ``config_keys`` maps ``"<name>.<spec field>"`` to the key (error messages)."""
    sf = {f.name: f for f in dataclasses.fields(spec)}
    fields = [(k, "bool", field(default=bool(v))) for k, v in switches.items()]
    fields += [(k, sf[f].type, field(default=sf[f].default)) for k, f in keys.items()]
    cls = dataclasses.make_dataclass(f"{spec.__name__.removesuffix('Spec')}Config", fields, frozen=True,
                                     namespace={"__doc__": doc, "__module__": spec.__module__})
    return cls, {f"{name}.{f}": k for k, f in keys.items()}


def spec_values(d, keys: Mapping[str, str]) -> dict:
    """``{spec field: value of its [dissipation] key in d}`` for the ``keys`` of :func:`declare_config`."""
    return {f: getattr(d, k) for k, f in keys.items()}


def _typed(where: str, f, v):
    """``v`` checked against the annotation of spec field ``f`` (bool, int, float, str; other
    annotations are left to the spec's own validation); an int is accepted for a float."""
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
    t = t.split("|")[0].strip()
    if t == "bool" and not isinstance(v, bool):
        raise SpecError(f"{where} must be true or false, got {v!r}", where)
    if t in ("float", "int") and (isinstance(v, bool) or not isinstance(v, (int, float))):
        raise SpecError(f"{where} must be a number, got {v!r}", where)
    if t == "int" and isinstance(v, float):
        if not v.is_integer():
            raise SpecError(f"{where} must be an integer, got {v!r}", where)
        v = int(v)
    if t == "float":
        v = float(v)
    if t == "str" and not isinstance(v, str):
        raise SpecError(f"{where} must be a string, got {v!r}", where)
    return v


def spec_from_table(effect: Effect, table: Mapping):
    """The spec of ``effect`` from a table of its spec's fields (a scenario's
    ``[dissipation.<effect name>]`` sub-table, fidelity.effect_tables): each key must be a field of
    ``effect.spec``, its value of the field's type (bool, int, float, str; an int for a float), and
    the spec validates the values (``__post_init__``). Fields not given take the spec's defaults.
    Raises SpecError with ``field`` = ``"<effect name>.<key>"``."""
    fields = {f.name: f for f in dataclasses.fields(effect.spec)}
    kw = {}
    for k, v in table.items():
        where = f"{effect.name}.{k}"
        if k not in fields:
            raise SpecError(f"{where}: unknown key; the fields of {effect.spec.__name__} are {', '.join(fields)}", where)
        kw[k] = _typed(where, fields[k], v)
    return effect.spec(**kw)


def spec_of(system, effect: Effect):
    """The spec of ``effect`` in ``system``: a built-in's field, else ``system.effects[name]``, else
    the effect switched off (``effect.spec()``)."""
    if hasattr(system, effect.name):
        return getattr(system, effect.name)
    s = dict(getattr(system, "effects", {}) or {}).get(effect.name)
    if s is None:
        return effect.spec()
    if not isinstance(s, effect.spec):
        raise SpecError(f"system.effects[{effect.name!r}] must be a {effect.spec.__name__}, got {type(s).__name__}")
    return s


@dataclass(frozen=True)
class EffectSet:
    """The effects of one model, their specs and the packed parameter array of the chain.

    ``params``: ``[n_1, p_1..., n_2, p_2...]`` in effect order (kernels/effect_chain.py);
    ``chain``: the compiled kernels in the same order; ``builtin``: True when the chain is exactly
    kernels.effect_chain.BUILTIN_KERNELS, i.e. the cached right-hand sides and drivers apply.
    """

    effects: tuple
    specs: tuple
    params: np.ndarray = field(repr=False)
    chain: tuple = field(repr=False)
    builtin: bool
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def pack(cls, effects, system, builtin_kernels) -> "EffectSet":
        specs = tuple(spec_of(system, e) for e in effects)
        blocks = []
        for e, s in zip(effects, specs):
            p = np.ascontiguousarray(e.pack(s, system), dtype=np.float64).reshape(-1)
            if p.size != e.n_params:
                raise SpecError(f"effect {e.name!r}: pack gave {p.size} parameters, n_params is {e.n_params}")
            if not np.all(np.isfinite(p)):
                raise SpecError(f"effect {e.name!r}: non-finite parameters {p}")
            blocks.append(np.concatenate([[float(p.size)], p]))
        params = np.concatenate(blocks) if blocks else np.zeros(1)
        chain = tuple(e.compiled_kernel() for e in effects)
        builtin = len(chain) == len(builtin_kernels) and all(a is b for a, b in zip(chain, builtin_kernels))
        return cls(effects=tuple(effects), specs=specs, params=params, chain=chain, builtin=builtin)

    @property
    def names(self) -> tuple:
        return tuple(e.name for e in self.effects)

    @property
    def sizes(self) -> tuple:
        return tuple(e.n_params for e in self.effects)

    @property
    def power_columns(self) -> tuple:
        return tuple(e.power_column for e in self.effects)

    def offset(self, name: str) -> int:
        """Index in ``params`` of the first parameter of effect ``name``."""
        o = 0
        for e in self.effects:
            n = int(self.params[o])
            if e.name == name:
                return o + 1
            o += n + 1
        raise KeyError(f"no effect {name!r} in {self.names}")

    def block(self, params: np.ndarray, name: str) -> np.ndarray:
        """The parameter block of effect ``name`` inside ``params`` (a view)."""
        o = self.offset(name)
        return params[o:o + int(params[o - 1])]

    def spec(self, name: str):
        return self.specs[self.names.index(name)]

    def enabled(self) -> tuple:
        """Names of the effects switched on."""
        return tuple(e.name for e, s in zip(self.effects, self.specs) if s.enabled)

    def dissipative(self) -> bool:
        """True if an enabled effect is not conservative."""
        return any(s.enabled and not e.conservative for e, s in zip(self.effects, self.specs))
