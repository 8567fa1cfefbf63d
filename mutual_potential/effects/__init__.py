"""Dissipation effects: one module per effect, registered in one line (DESIGN.md "Adding an effect").

Built-in effects (the tides, note §B; NPA damping, note §C) are listed in :data:`BUILTIN_EFFECTS`;
an effect defined elsewhere (a user's module, a test) is added with :func:`register_effect` and
removed with :func:`unregister_effect`. Every model built afterwards includes every registered
effect through one packed parameter array (:func:`effect_set`), so adding an effect changes no
model, driver or equation-of-motion signature.

Built-in effects run through cached, compiled right-hand sides (their kernels are the global tuple
kernels.effect_chain.BUILTIN_KERNELS); with an effect registered from outside, the models get
uncached closures over the longer chain (mutual_potential/effects/chain.py): correct, but compiled
anew in every process (tens of seconds).
"""
from __future__ import annotations

from ..errors import SpecError
from . import npa, tides
from .base import Effect, EffectSet, spec_of

__all__ = ["BUILTIN_EFFECTS", "Effect", "EffectSet", "effect_set", "register_effect", "registered_effects",
           "unregister_effect", "spec_of"]

#: The built-in effects, in chain order (the one registration line; kernels.effect_chain.BUILTIN_KERNELS
#: is its compiled mirror, checked by :func:`effect_set`).
BUILTIN_EFFECTS = (tides.EFFECT, npa.EFFECT)

_EXTRA: list = []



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
    from ..kernels import effect_chain as _ec
    from ..kernels import tides as _kt

    if (tuple(e.compiled_kernel() for e in BUILTIN_EFFECTS) != _ec.BUILTIN_KERNELS
            or tuple(e.n_params for e in BUILTIN_EFFECTS) != _ec.BUILTIN_SIZES):
        raise AssertionError("mutual_potential.effects.BUILTIN_EFFECTS and "
                             "kernels.effect_chain.BUILTIN_KERNELS disagree")
    extra = dict(getattr(system, "effects", {}) or {})
    unknown = sorted(set(extra) - {e.name for e in _EXTRA})
    if unknown:
        raise SpecError(f"system.effects names unregistered effect(s) {unknown}")
    es = EffectSet.pack(registered_effects(), system, _ec.BUILTIN_KERNELS)
    if es.offset("tides") != _kt.TIDE_BLOCK:
        raise AssertionError("the tidal block must be first in the packed effect array")
    return es
