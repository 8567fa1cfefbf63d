"""Dissipation effects: one module per effect, registered in one line (DESIGN.md "Adding an effect").

Built-in effects (the tides, note §B; NPA damping, note §C) are the modules of this package, registered
by their compiled kernel in the one line kernels.effect_chain.BUILTIN (:data:`BUILTIN_EFFECTS` is
derived from it and checked against the modules found here);
an effect defined elsewhere (a user's module, a test) is added with :func:`register_effect` and
removed with :func:`unregister_effect`. Every model built afterwards includes every registered
effect through one packed parameter array (:func:`effect_set`), so adding an effect changes no
model, driver or equation-of-motion signature.

Built-in effects run through cached, compiled right-hand sides (their kernels are the global tuple
kernels.effect_chain.BUILTIN_KERNELS); with an effect registered from outside, the models get
uncached closures over the longer chain (mutual_potential/effects/chain.py): correct, but compiled
anew in every process (tens of seconds).

An extra effect's power column is in the run's files after the catalogue's columns
(fidelity.output.columns_for); a scenario switches it on with a ``[dissipation.<name>]`` sub-table of
its spec's fields (:func:`spec_from_table`, fidelity/effect_tables.py).
"""
from __future__ import annotations

import importlib
import pkgutil

from ..errors import SpecError
from ..kernels import effect_chain as _ec
from .base import Effect, EffectSet, spec_from_table, spec_of

__all__ = ["BUILTIN_EFFECTS", "Effect", "EffectSet", "effect_set", "register_effect", "registered_effects",
           "unregister_effect", "spec_from_table", "spec_of", "extra_effects"]

#: Modules of this package that are not effects.
_NOT_EFFECTS = ("base", "chain")


def _builtin_effects() -> tuple:
    """The ``EFFECT`` of every effect module of this package, in the order of their kernels in
    kernels.effect_chain.BUILTIN (the one registration line of a built-in effect). An effect module
    whose kernel is not registered there, or a registered kernel without its module, is an error."""
    found = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_") or info.name in _NOT_EFFECTS:
            continue
        eff = getattr(importlib.import_module(f"{__name__}.{info.name}"), "EFFECT", None)
        if isinstance(eff, Effect):
            found[eff.compiled_kernel()] = eff
    out = []
    for kernel, n in _ec.BUILTIN:
        eff = found.pop(kernel, None)
        if eff is None:
            raise AssertionError(f"kernels.effect_chain.BUILTIN lists {kernel.__name__}, but no module of "
                                 "mutual_potential/effects defines an EFFECT with that kernel")
        if eff.n_params != n:
            raise AssertionError(f"effect {eff.name!r}: n_params = {eff.n_params}, but its kernel is registered "
                                 f"with {n} parameters in kernels.effect_chain.BUILTIN")
        out.append(eff)
    if found:
        names = sorted(e.name for e in found.values())
        raise AssertionError(f"effect module(s) {names} of mutual_potential/effects are not registered: add "
                             "their (kernel, n_params) to kernels.effect_chain.BUILTIN")
    return tuple(out)


#: The built-in effects, in chain order (derived from kernels.effect_chain.BUILTIN).
BUILTIN_EFFECTS = _builtin_effects()

_EXTRA: list = []



def extra_effects() -> tuple:
    """The effects registered from outside the package, in registration order."""
    return tuple(_EXTRA)


def registered_effects() -> tuple:
    """Every registered effect: the built-ins, then the extra ones in registration order."""
    return BUILTIN_EFFECTS + tuple(_EXTRA)


def register_effect(effect: Effect) -> Effect:
    """Add an effect defined outside this package; models built from now on include it."""
    if not isinstance(effect, Effect):
        raise SpecError(f"register_effect needs an Effect, got {type(effect).__name__}")
    taken = {e.name for e in registered_effects()} | {e.power_column for e in registered_effects()}
    if effect.name in taken or effect.power_column in taken:
        raise SpecError(f"effect {effect.name!r} (column {effect.power_column!r}) is already registered")
    _EXTRA.append(effect)
    return effect


def unregister_effect(name: str) -> None:
    """Remove an effect added with :func:`register_effect` (built-ins cannot be removed)."""
    for i, e in enumerate(_EXTRA):
        if e.name == name:
            del _EXTRA[i]
            return
    raise SpecError(f"no registered extra effect {name!r}")


def effect_set(system) -> EffectSet:
    """The packed effects of a model for ``system`` (every registered effect)."""
    from ..kernels import tides as _kt

    extra = dict(getattr(system, "effects", {}) or {})
    unknown = sorted(set(extra) - {e.name for e in _EXTRA})
    if unknown:
        raise SpecError(f"system.effects names unregistered effect(s) {unknown}")
    es = EffectSet.pack(registered_effects(), system, _ec.BUILTIN_KERNELS)
    if es.offset("tides") != _kt.TIDE_BLOCK:
        raise AssertionError("the tidal block must be first in the packed effect array")
    return es
