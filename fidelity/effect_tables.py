"""Scenario keys of effects registered from outside the package: ``[dissipation.<effect name>]``.

The built-in effects (tides, NPA damping) have flat ``[dissipation]`` keys, declared by each effect
(mutual_potential/effects, ``Effect.config``). An effect registered with
``mutual_potential.effects.register_effect`` (DESIGN.md "Adding an effect") is switched on and set
from a scenario by a sub-table named after it, whose keys are the fields of the effect's spec::

    [dissipation.spin_drag]      # tests/_extra_effect.py
    enabled = true
    c = 1.5e9

Each key must be a field of the spec, of its type (bool, int, float, str; an int for a float), and
the spec validates the values (mutual_potential.effects.spec_from_table); anything else is a
ConfigError naming ``dissipation.<effect>.<key>``. The effect must be registered before the
scenario is parsed (also before a run with such a table is resumed). Without a sub-table a registered
effect is off (its spec's defaults). ``--set dissipation.<effect>.<key>=VALUE`` sets one key. The
sub-tables are part of the scenario (``Scenario.extra_effects``, in ``to_dict`` and so in the
fingerprint of a run); the run's global dissipation switch (the density fit's conservative runs)
switches them off with the built-in effects.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping

__all__ = ["split_dissipation", "override", "system_effects"]


def _flat_keys() -> set:
    from fidelity.config import DissipationConfig

    return {f.name for f in dataclasses.fields(DissipationConfig)}


def split_dissipation(data: Mapping) -> tuple[Mapping, dict]:
    """``(data without the sub-tables, {effect name: validated sub-table})`` of a scenario mapping:
    the sub-tables are the table-valued entries of ``[dissipation]`` that are not built-in keys."""
    from fidelity.config import ConfigError
    from mutual_potential.effects import extra_effects, spec_from_table
    from mutual_potential.errors import SpecError

    raw = data.get("dissipation") if isinstance(data, Mapping) else None
    if not isinstance(raw, Mapping):
        return data, {}
    flat = _flat_keys()
    subs = {k: v for k, v in raw.items() if k not in flat and isinstance(v, Mapping)}
    if not subs:
        return data, {}
    known = {e.name: e for e in extra_effects()}
    out = {}
    for name, table in subs.items():
        e = known.get(name)
        if e is None:
            raise ConfigError(f"dissipation.{name}", f"[dissipation.{name}] names no registered effect (registered "
                              f"from outside the package: {', '.join(known) or 'none'}; register it with "
                              "mutual_potential.effects.register_effect before loading the scenario)")
        try:
            spec_from_table(e, table)
        except SpecError as err:
            msg = str(err)
            if err.field and msg.startswith(err.field):
                msg = msg[len(err.field):].lstrip(" :")
            raise ConfigError(f"dissipation.{err.field or name}", msg) from None
        out[name] = {k: table[k] for k in table}
    rest = dict(data)
    rest["dissipation"] = {k: v for k, v in raw.items() if k not in subs}
    return rest, out


def override(d: dict, name: str, value: Any) -> bool:
    """Apply the override ``dissipation.<name> = value`` to the scenario dict ``d`` if it addresses
    a sub-table (``<effect>.<key>``, or ``<effect>`` with a table value); False otherwise (a
    built-in key). Validated when the scenario is parsed again."""
    sub, _, key = name.partition(".")
    if sub in _flat_keys() or (not key and not isinstance(value, Mapping)):
        return False
    table = d.setdefault("dissipation", {})
    if not key:
        table[sub] = dict(value)
        return True
    t = dict(table.get(sub) or {})
    if value is None:
        t.pop(key, None)
    else:
        t[key] = value
    table[sub] = t
    return True


def system_effects(scenario, on: bool = True) -> dict:
    """``SystemSpec.effects`` of a scenario: ``{effect name: spec}`` from its sub-tables (none when
    ``on`` is False: every extra effect off, as the built-ins are)."""
    from mutual_potential.effects import extra_effects, spec_from_table

    tables = getattr(scenario, "extra_effects", None) or {}
    if not on or not tables:
        return {}
    known = {e.name: e for e in extra_effects()}
    missing = sorted(set(tables) - set(known))
    if missing:
        from fidelity.config import ConfigError

        raise ConfigError(f"dissipation.{missing[0]}", f"effect(s) {missing} of the scenario are no longer registered")
    return {name: spec_from_table(known[name], t) for name, t in tables.items()}
