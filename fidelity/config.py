"""Scenarios: TOML files and the typed, frozen Python API that mirrors them.

A scenario is a TOML document with the sections of DESIGN.md "Scenario"::

    name = "didymos-stable"            # optional top-level keys
    description = "..."
    [system] [primary] [secondary] [dissipation] [impact] [integrator] [run]
    [initial_state] [hifi] [options]

Each section maps onto one frozen dataclass (:class:`SystemConfig`, :class:`BodyConfig`, ...);
:class:`Scenario` holds them all. Every field, its unit and its default is listed in README.md
("Scenario reference"); the defaults below reproduce the paper's Didymos system (Meyer+23 Table 1,
note §E.1).

All validation that does not need a model or a mesh happens in :func:`parse_scenario` — before any
work — and raises :class:`ConfigError`, whose ``field`` attribute and message name the offending
``section.key``. Checks that need the resolved bodies (mesh loading, polyhedral extents) are done
by :func:`fidelity.setup.build_setup`, still before any integration.

Public API: :func:`load_scenario`, :func:`parse_scenario`, :func:`builtin_scenarios`,
:func:`parse_override`, :meth:`Scenario.with_overrides`, :meth:`Scenario.to_dict`,
:meth:`Scenario.fingerprint`.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

# The schema (section dataclasses, limits, ConfigError) and the checks live in their own modules;
# everything public is re-exported here, the one import path for scenarios.
from fidelity.config_schema import (ALL_TOP, DEFAULT_MESH, FIT_METHODS, IMPACT_FORMULAS, MAX_ATOL,  # noqa: F401
                                    MAX_RTOL, MIN_ATOL, MIN_RTOL, ORTHOGONALITY_TOL, OUTPUT_MODES, SECTIONS,
                                    SHAPES, TOP_LEVEL_KEYS, BodyConfig, ConfigError, DissipationConfig,
                                    HifiConfig, ImpactConfig, InitialStateConfig, IntegratorConfig, RunConfig,
                                    SystemConfig, _SIZE_GROUP, _SIZE_KEYS, _suggest)
from fidelity.config_validate import _as_str, body_extent_m, coerce_section, validate_scenario  # noqa: F401
from fidelity import effect_tables  # [dissipation.<effect>] sub-tables of effects registered from outside

__all__ = [
    "ConfigError",
    "SystemConfig",
    "BodyConfig",
    "DissipationConfig",
    "ImpactConfig",
    "IntegratorConfig",
    "RunConfig",
    "InitialStateConfig",
    "HifiConfig",
    "Scenario",
    "SECTIONS",
    "SHAPES",
    "DEFAULT_MESH",
    "IMPACT_FORMULAS",
    "ORTHOGONALITY_TOL",
    "MIN_RTOL",
    "MAX_RTOL",
    "MIN_ATOL",
    "MAX_ATOL",
    "load_scenario",
    "parse_scenario",
    "builtin_scenarios",
    "builtin_path",
    "parse_override",
]


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario (all sections resolved, SI units).

    Attributes
    ----------
    name, description : str
    system, primary, secondary, dissipation, impact, integrator, run, initial_state, hifi :
        the section dataclasses.
    options : dict
        Free-form ``[options]`` table, passed to ``mutual_potential.models.build_model`` as
        keyword options (the model validates them).
    source : str
        Where it came from (``builtin:NAME``, a file path, or ``<dict>``).
    base_dir : str
        Directory against which relative mesh paths were resolved.
    """

    name: str = "unnamed"
    description: str = ""
    system: SystemConfig = field(default_factory=SystemConfig)
    primary: BodyConfig = field(default_factory=lambda: BodyConfig(shape="sphere", radius_m=390.0))
    secondary: BodyConfig = field(
        default_factory=lambda: BodyConfig(shape="ellipsoid", axis_ratios=(1.2, 1.1), mean_radius_m=82.0)
    )
    dissipation: DissipationConfig = field(default_factory=DissipationConfig)
    impact: ImpactConfig = field(default_factory=ImpactConfig)
    integrator: IntegratorConfig = field(default_factory=IntegratorConfig)
    run: RunConfig = field(default_factory=RunConfig)
    initial_state: InitialStateConfig = field(default_factory=InitialStateConfig)
    hifi: HifiConfig = field(default_factory=HifiConfig)
    options: dict = field(default_factory=dict)
    source: str = "<dict>"
    base_dir: str = "."
    #: ``[dissipation.<effect>]`` sub-tables of effects registered from outside (fidelity.effect_tables)
    extra_effects: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ conversions
    def to_dict(self) -> dict:
        """Nested plain dict with only the fields that are set (TOML/JSON-serialisable)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for sec in SECTIONS:
            obj = getattr(self, sec)
            d = {}
            for f in dataclasses.fields(obj):
                v = getattr(obj, f.name)
                if v is None:
                    continue
                d[f.name] = _plain(v)
            out[sec] = d
        out["options"] = _plain(dict(self.options))
        if self.extra_effects:  # [dissipation.<effect>] sub-tables (none: the dict is as before)
            out["dissipation"].update(_plain(dict(self.extra_effects)))
        return out

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`to_dict` (identifies a run's inputs)."""
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(blob.encode()).hexdigest()

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Scenario":
        """Return a new, re-validated scenario with dotted-key overrides applied.

        ``{"run.years": 2, "secondary.axis_ratios": [1.4, 1.3]}``; a value of None removes the key
        (``{"impact.beta": None}``: no impact). Setting ``run.years`` clears
        ``run.days`` and vice versa (they are alternatives); setting a size key of a body clears
        the other size keys of that body (``radius_m`` / ``semiaxes_m`` / ``axis_ratios`` +
        ``mean_radius_m`` / ``mesh``). Unknown keys raise :class:`ConfigError`.
        """
        d = self.to_dict()
        given = set()
        for key, value in overrides.items():
            parts = key.split(".")
            if len(parts) == 1 and parts[0] in TOP_LEVEL_KEYS:
                d[parts[0]] = value
                continue
            if len(parts) < 2:
                raise ConfigError(key, "override keys must be 'section.key' (e.g. run.years)")
            sec, name = parts[0], ".".join(parts[1:])
            if sec not in SECTIONS and sec != "options":
                raise ConfigError(key, f"unknown section '{sec}'{_suggest(sec, ALL_TOP)}")
            if sec == "dissipation" and effect_tables.override(d, name, value):  # dissipation.<effect>.<key>
                continue
            if sec != "options":
                valid = [f.name for f in dataclasses.fields(SECTIONS[sec])]
                if name not in valid:
                    raise ConfigError(key, f"unknown key '{name}' in [{sec}]{_suggest(name, valid)}")
            table = d.setdefault(sec, {})
            if sec == "run" and name in ("years", "days") and (sec, name) not in given:
                table.pop("days" if name == "years" else "years", None)
            if sec in ("primary", "secondary") and name in _SIZE_KEYS:
                others = [k for k in _SIZE_KEYS if k not in _SIZE_GROUP[name]]
                if not any((sec, k) in given for k in others):
                    for k in others:
                        table.pop(k, None)
            if value is None:  # TOML has no null: None removes the key (default / absent)
                table.pop(name, None)
            else:
                table[name] = value
            given.add((sec, name))
        return parse_scenario(d, source=self.source, base_dir=self.base_dir)


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


def parse_scenario(data: Mapping, *, source: str = "<dict>", base_dir: str | os.PathLike = ".") -> Scenario:
    """Build and validate a :class:`Scenario` from a nested mapping (a parsed TOML document).

    Missing sections and keys take the dataclass defaults; unknown ones raise
    :class:`ConfigError` naming the key and suggesting the closest valid one.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("", f"scenario must be a table, got {type(data).__name__}")
    for key in data:
        if key not in ALL_TOP:
            raise ConfigError(key, f"unknown section '{key}'{_suggest(key, ALL_TOP)}")
    data, extra = effect_tables.split_dissipation(data)  # [dissipation.<effect>] sub-tables
    kwargs: dict[str, Any] = {"extra_effects": extra} if extra else {}
    for sec, cls in SECTIONS.items():
        if sec in data:
            kwargs[sec] = coerce_section(sec, cls, data[sec])
    for sec in ("primary", "secondary"):
        if sec not in kwargs:
            raise ConfigError(sec, f"section [{sec}] is required")
    for k in TOP_LEVEL_KEYS:
        if k in data:
            kwargs[k] = _as_str(k, data[k])
    opts = data.get("options", {})
    if not isinstance(opts, Mapping):
        raise ConfigError("options", f"[options] must be a table, got {opts!r}")
    kwargs["options"] = dict(opts)
    s = Scenario(source=source, base_dir=str(base_dir), **kwargs)
    return validate_scenario(s)


def builtin_scenarios() -> dict[str, str]:
    """Built-in scenario names -> one-line descriptions (package data ``fidelity/scenarios``)."""
    out = {}
    root = resources.files("fidelity") / "scenarios"
    for entry in sorted(root.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            with entry.open("rb") as fh:
                doc = tomllib.load(fh)
            lines = str(doc.get("description", "")).strip().splitlines()
            out[entry.name[:-5]] = lines[0] if lines else ""
    return out


def builtin_path(name: str):
    """Traversable of the built-in scenario ``name`` (raises ConfigError if unknown)."""
    root = resources.files("fidelity") / "scenarios"
    entry = root / f"{name}.toml"
    if not entry.is_file():
        names = list(builtin_scenarios())
        raise ConfigError("scenario", f"unknown scenario '{name}'{_suggest(name, names)}; "
                          "give a built-in name or a path to a .toml file")
    return entry


def load_scenario(name_or_path: str | os.PathLike) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path, and validate it.

    Relative mesh paths in a file are resolved against the file's directory first, then the
    current working directory. Built-in scenarios resolve them against the current directory
    (the project root, where ``../shared`` is found).
    """
    text = str(name_or_path)
    p = Path(text).expanduser()
    if p.suffix == ".toml" or p.is_file() or os.sep in text:
        if p.is_dir():
            raise ConfigError("scenario", f"cannot read scenario '{text}': it is a directory, not a TOML file")
        if not p.is_file():
            raise ConfigError("scenario", f"scenario file not found: '{text}'")
        try:
            with open(p, "rb") as fh:
                doc = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("scenario", f"{text}: invalid TOML: {exc}") from None
        except UnicodeDecodeError as exc:  # TOML is UTF-8 (TOML 1.0 spec)
            raise ConfigError("scenario", f"{text}: not a UTF-8 text file (byte 0x{exc.object[exc.start]:02x} at "
                              f"offset {exc.start}); TOML files must be UTF-8 — re-save it as UTF-8") from None
        except OSError as exc:
            raise ConfigError("scenario", f"cannot read scenario file '{text}': {exc.strerror or exc}") from None
        doc.setdefault("name", p.stem)
        return parse_scenario(doc, source=str(p.resolve()), base_dir=str(p.resolve().parent))
    entry = builtin_path(text)
    with entry.open("rb") as fh:
        doc = tomllib.load(fh)
    doc.setdefault("name", text)
    return parse_scenario(doc, source=f"builtin:{text}", base_dir=str(Path.cwd()))


def parse_override(item: str) -> tuple[str, Any]:
    """Parse one ``--set section.key=value`` item; the value is read as a TOML literal.

    ``run.years=2`` -> ("run.years", 2); ``secondary.axis_ratios=[1.4,1.3]`` -> list;
    ``primary.shape=ellipsoid`` (not valid TOML) falls back to the bare string; ``impact.beta=none``
    gives None, which removes the key (back to its default; for ``impact.beta``: no impact).
    """
    if "=" not in item:
        raise ConfigError(item, "expected section.key=value")
    key, _, value = item.partition("=")
    key, value = key.strip(), value.strip()
    if not key:
        raise ConfigError(item, "empty key in --set")
    if value.lower() in ("none", "null"):
        return key, None
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        if any(ch in value for ch in "[]{}\"'="):
            raise ConfigError(key, f"cannot parse value {value!r} as a TOML literal") from None
        parsed = value
    return key, parsed
