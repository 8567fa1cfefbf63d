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
import difflib
import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from fidelity.units import DAY_S, YEAR_S
from mutual_potential.defaults import DEFAULT_MAX_STEPS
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

#: Allowed body shapes.
SHAPES = ("sphere", "ellipsoid", "polyhedron")
#: ``mesh = "default"``: the Didymos primary shape — the radar model
#: ``../shared/data/didymos/didymos_primary.obj`` when present, else the generated
#: ``polyhedra.shapes.didymos_like_primary()`` (resolved by ``fidelity.setup.make_body``; the one
#: used is recorded in summary.json).
DEFAULT_MESH = "default"
#: Allowed Δv formulas of the DART-like impact (note §E.2).
IMPACT_FORMULAS = ("recommended", "as-printed")
#: Tolerance on max|R^T R - I| for rotation matrices given in [initial_state]. Matrices typed with
#: ~7 significant digits pass; the matrix is converted to a unit quaternion afterwards, which
#: removes the residual non-orthogonality.
ORTHOGONALITY_TOL = 1e-6
#: Smallest accepted relative tolerance: below ~1e-15 a float64 step cannot meet the error test
#: (machine epsilon 2.2e-16 times the ~5 stage sums of an RK step), so it is rejected as impossible.
MIN_RTOL = 1e-15
#: Largest accepted relative tolerance. Physics: the paper's accuracy criterion for a whole 200-yr
#: run is |dE/E| <= 5e-7 (Meyer+23 §3.4, note §G); a per-step relative error above ~1e-6 can break
#: it in a single step, so no looser tolerance can give a run this harness calls valid. Numerics:
#: DOP853's error estimate is asymptotic (error ~ h^8); at rtol ~1e-3 steps approach the 2.26-h
#: primary spin and the 11.9-h orbit, the estimate stops bounding the error, and runs ended with
#: |dE/E| ~ 1e81 and e > 1 while reporting success (issue 10).
MAX_RTOL = 1e-6
#: The dimensionless atol (scaled per component by |R0|, |V0|, 1, |w0|; mutual_potential.integrate)
#: has the same meaning as rtol for a component of its typical size, hence the same range: below
#: 1e-15 a component crossing zero could not meet the error test (round-off of the other stage
#: terms of that size), above 1e-6 the same accuracy argument as for MAX_RTOL applies.
MIN_ATOL = 1e-15
MAX_ATOL = 1e-6


class ConfigError(ValueError):
    """Invalid scenario or command-line input.

    Attributes
    ----------
    field : str
        Dotted name of the offending field (``"primary.density_kg_m3"``), or ``""`` when the
        error concerns the whole document.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}" if field else message)


# --------------------------------------------------------------------------------------------
# Section dataclasses (SI units; names carry the unit suffix where one applies)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SystemConfig:
    """``[system]``: physical constants.

    G : float
        Gravitational constant [m^3 kg^-1 s^-2]; the note's value (note §0). Only G*rho enters the
        dynamics, so a different G rescales a fitted density, not the motion.
    """

    G: float = 6.674e-11


@dataclass(frozen=True)
class BodyConfig:
    """``[primary]`` / ``[secondary]``: one uniform-density body.

    Exactly one size specification per shape: ``sphere`` -> ``radius_m``; ``ellipsoid`` ->
    ``semiaxes_m`` (a >= b >= c, body x, y, z) or ``axis_ratios`` (a/b, b/c) with
    ``mean_radius_m`` (volume-equivalent radius, note §A.1); ``polyhedron`` -> ``mesh`` (path).
    """

    shape: str = "sphere"
    radius_m: float | None = None
    semiaxes_m: tuple[float, float, float] | None = None
    axis_ratios: tuple[float, float] | None = None
    mean_radius_m: float | None = None
    mesh: str | None = None
    density_kg_m3: float = 2200.0


def _compose_dissipation() -> type:
    """``[dissipation]``: the keys every built-in effect declares (mutual_potential/effects: each
    effect's ``config`` dataclass), in effect order, with the effects' defaults."""
    from mutual_potential.effects import BUILTIN_EFFECTS

    fields, seen, docs = [], {}, []
    for e in BUILTIN_EFFECTS:
        for f in e.config_fields():
            if f.name in seen:
                raise AssertionError(f"[dissipation] key {f.name!r} declared by effects {seen[f.name]!r} "
                                     f"and {e.name!r}")
            seen[f.name] = e.name
            fields.append((f.name, f.type, field(default=f.default)))
        docs.append(f"* {e.name} (``{e.spec.__name__}``): {' '.join((e.config.__doc__ or '').split())}")
    doc = ("``[dissipation]``: the keys of the built-in effects (mutual_potential/effects), composed "
           "from their declarations; each maps onto the effect's spec, which validates it (once).\n\n"
           + "\n".join(docs))
    return dataclasses.make_dataclass("DissipationConfig", fields, frozen=True,
                                      namespace={"__doc__": doc, "__module__": __name__})


DissipationConfig = _compose_dissipation()


@dataclass(frozen=True)
class ImpactConfig:
    """``[impact]``: DART-like kinetic impact on the secondary at t = 0 (note §E.2).

    ``beta`` absent (None) means no impact. Angles in degrees (edge units), mass in kg, speed in
    m/s. ``sign_radial`` and ``sign_normal`` are s_r and s_h of note §E.2 (UNVERIFIED signs).

    ``delta_v_rth_m_s`` (alternative to ``beta``): the measured velocity change of the secondary
    given directly in the orbit frame (e_r radial away from the primary, e_t along the orbital
    velocity, e_h orbit normal) [m/s], e.g. DART's along-track (0, -2.63e-3, 0) (Naidu et al. 2024).
    ``secondary_before_axis_ratios``: the secondary's shape (a/b, b/c) *before* the impact, same mean
    radius and density as ``[secondary]`` (mass conserved); the pre-impact equilibrium is built with
    it and the impact reshapes the body into ``[secondary]`` (DART's global reshaping, Raducan et al.
    2024). Needs ``[secondary]`` given by ``axis_ratios`` + ``mean_radius_m``.
    """

    beta: float | None = None
    impactor_mass_kg: float = 536.0
    impactor_speed_m_s: float = 6143.0
    elevation_deg: float = 10.0
    azimuth_deg: float = 10.0
    sign_radial: int = 1
    sign_normal: int = 1
    formula: str = "recommended"
    delta_v_rth_m_s: tuple[float, float, float] | None = None
    secondary_before_axis_ratios: tuple[float, float] | None = None


@dataclass(frozen=True)
class IntegratorConfig:
    """``[integrator]``: method name and tolerances (atol dimensionless, DESIGN.md).

    ``tide_events``: method "dop853" with the simple model's secondary-frame form only: cut the steps
    at the edges of the tidal band (kernels/simple_bframe.py ``bframe_tide_event``) instead of leaving
    them to the error control. Same equations; off by default because for the Didymos scenarios the
    band is never entered (bench/bench_simple.py measures it).
    """

    method: str = "dop853"
    rtol: float = 3e-13
    atol: float = 3e-13
    max_steps: int = DEFAULT_MAX_STEPS
    tide_events: bool = False


@dataclass(frozen=True)
class RunConfig:
    """``[run]``: duration, sampling, the set-up geometry and the density fit.

    Exactly one of ``years`` / ``days``. ``separation_m``, ``primary_period_h`` and
    ``orbit_period_h`` are Meyer+23 Table 1 values; ``orbit_period_h`` is the target of the
    stroboscopic density fit (note §E.5), done only when ``fit_density`` is true.
    ``fit_separation`` (alternative to ``fit_density``): keep the densities and solve the
    separation whose synchronous period equals ``orbit_period_h`` (fidelity.setup.separation_for_period);
    ``separation_m`` is then only the solver's starting scale.
    ``epoch``: calendar time of t = 0 (ISO 8601 UTC, e.g. ``"2022-09-26T23:14:00Z"``, DART's impact);
    outputs then carry UTC dates (fidelity.epoch). Absent: no calendar time base.
    ``output`` (:data:`OUTPUT_MODES`, default ``"both"``) chooses the sample files of a run with an
    output directory: ``timeseries.parquet`` (every sample), ``envelope.parquet`` (min/max/mean per
    window of ``envelope_window_s`` seconds, fidelity.envelope; default 5 d, several beat periods
    of the forced and free libration) or both.
    """

    years: float | None = None
    days: float | None = None
    output_cadence_s: float = 600.0
    chunk_samples: int = 2048
    output: str = "both"
    envelope_window_s: float = 432000.0
    separation_m: float = 1200.0
    primary_period_h: float = 2.26
    orbit_period_h: float = 11.92
    fit_density: bool = False
    fit_method: str = "closed-form"
    fit_days: float = 5.0
    fit_rtol: float = 1e-10
    fit_separation: bool = False
    epoch: str | None = None

    @property
    def duration_s(self) -> float | None:
        """Run length [s], or None when neither years nor days is set."""
        if self.years is not None:
            return self.years * YEAR_S
        if self.days is not None:
            return self.days * DAY_S
        return None


@dataclass(frozen=True)
class InitialStateConfig:
    """``[initial_state]``: explicit initial conditions (each replaces the equilibrium value).

    r_m, v_m_s : position/velocity of the secondary relative to the primary, N frame [m, m/s].
    omega_primary_rad_s, omega_secondary_rad_s : spin rates, each in its own body frame [rad/s].
    R_primary, R_secondary : 3x3 rotation matrices body -> N (rows as nested lists).
    """

    r_m: tuple[float, float, float] | None = None
    v_m_s: tuple[float, float, float] | None = None
    omega_primary_rad_s: tuple[float, float, float] | None = None
    omega_secondary_rad_s: tuple[float, float, float] | None = None
    R_primary: tuple[tuple[float, float, float], ...] | None = None
    R_secondary: tuple[tuple[float, float, float], ...] | None = None

    @property
    def is_empty(self) -> bool:
        return all(getattr(self, f.name) is None for f in dataclasses.fields(self))


@dataclass(frozen=True)
class HifiConfig:
    """``[hifi]``: options of the polyhedron–ellipsoid F2BP model (note §D)."""

    order: int = 4


SECTIONS: dict[str, type] = {
    "system": SystemConfig,
    "primary": BodyConfig,
    "secondary": BodyConfig,
    "dissipation": DissipationConfig,
    "impact": ImpactConfig,
    "integrator": IntegratorConfig,
    "run": RunConfig,
    "initial_state": InitialStateConfig,
    "hifi": HifiConfig,
}
TOP_LEVEL_KEYS = ("name", "description")
ALL_TOP = tuple(SECTIONS) + ("options",) + TOP_LEVEL_KEYS

FIT_METHODS = ("closed-form", "stroboscopic")
#: ``run.output``: which sample files a run writes (timeseries.parquet, envelope.parquet or both).
OUTPUT_MODES = ("both", "timeseries", "envelope")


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


_SIZE_KEYS = ("radius_m", "semiaxes_m", "axis_ratios", "mean_radius_m", "mesh")
_SIZE_GROUP = {
    "radius_m": ("radius_m",),
    "semiaxes_m": ("semiaxes_m",),
    "axis_ratios": ("axis_ratios", "mean_radius_m"),
    "mean_radius_m": ("axis_ratios", "mean_radius_m"),
    "mesh": ("mesh",),
}


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else f" (valid: {', '.join(choices)})"


# --------------------------------------------------------------------------------------------
# Field coercion
# --------------------------------------------------------------------------------------------


def _finite(name: str, x: float) -> float:
    if not math.isfinite(x):
        raise ConfigError(name, f"must be finite, got {x!r}")
    return x


def _as_float(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(name, f"expected a number, got {v!r}")
    return _finite(name, float(v))


def _as_int(name: str, v) -> int:
    if isinstance(v, bool):
        raise ConfigError(name, f"expected an integer, got {v!r}")
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if not isinstance(v, int):
        raise ConfigError(name, f"expected an integer, got {v!r}")
    return v


def _as_bool(name: str, v) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(name, f"expected true or false, got {v!r}")
    return v


def _as_str(name: str, v) -> str:
    if not isinstance(v, str):
        raise ConfigError(name, f"expected a string, got {v!r}")
    return v


def _as_vec(name: str, v, n: int) -> tuple:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise ConfigError(name, f"expected a list of {n} numbers, got {v!r}")
    return tuple(_as_float(f"{name}[{i}]", x) for i, x in enumerate(v))


def _as_mat3(name: str, v) -> tuple:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ConfigError(name, f"expected a 3x3 matrix (three rows of three numbers), got {v!r}")
    return tuple(_as_vec(f"{name}[{i}]", row, 3) for i, row in enumerate(v))


def _coerce(section: str, cls: type, raw: Mapping) -> Any:
    if not isinstance(raw, Mapping):
        raise ConfigError(section, f"[{section}] must be a table, got {raw!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, v in raw.items():
        name = f"{section}.{key}"
        if key not in fields:
            raise ConfigError(name, f"unknown key '{key}' in [{section}]{_suggest(key, list(fields))}")
        kwargs[key] = _convert(name, fields[key].type, v)
    return cls(**kwargs)


def _convert(name: str, typ: str, v):
    typ = str(typ)
    if typ.startswith("tuple[tuple"):
        return _as_mat3(name, v)
    if typ.startswith("tuple[float, float, float]"):
        return _as_vec(name, v, 3)
    if typ.startswith("tuple[float, float]"):
        return _as_vec(name, v, 2)
    if typ.startswith("float"):
        return _as_float(name, v)
    if typ.startswith("int"):
        return _as_int(name, v)
    if typ.startswith("bool"):
        return _as_bool(name, v)
    if typ.startswith("str"):
        return _as_str(name, v)
    raise AssertionError(f"unhandled field type {typ} for {name}")  # programming error


# --------------------------------------------------------------------------------------------
# Semantic validation
# --------------------------------------------------------------------------------------------


def _positive(name: str, x: float | None):
    if x is not None and not x > 0:
        raise ConfigError(name, f"must be > 0, got {x!r}")


def _choice(name: str, x: str, choices):
    if x not in choices:
        raise ConfigError(name, f"unknown value '{x}'{_suggest(x, choices)}")


def _resolve_mesh(name: str, mesh: str, base_dir: str) -> str:
    p = Path(mesh).expanduser()
    candidates = [p] if p.is_absolute() else [Path(base_dir) / p, Path.cwd() / p]
    for c in candidates:
        if c.is_file():
            return str(c.resolve())
    looked = ", ".join(str(c) for c in candidates)
    raise ConfigError(name, f"mesh file not found: '{mesh}' (looked in: {looked})")


def _validate_body(sec: str, b: BodyConfig, base_dir: str) -> BodyConfig:
    _choice(f"{sec}.shape", b.shape, SHAPES)
    _positive(f"{sec}.density_kg_m3", b.density_kg_m3)
    given = {k for k in _SIZE_KEYS if getattr(b, k) is not None}
    if b.shape == "sphere":
        if given != {"radius_m"}:
            raise ConfigError(f"{sec}.radius_m", "a sphere needs exactly 'radius_m' "
                              f"(got {sorted(given) or 'none'})")
        _positive(f"{sec}.radius_m", b.radius_m)
    elif b.shape == "ellipsoid":
        if given == {"semiaxes_m"}:
            a, bb, c = b.semiaxes_m
            for i, x in enumerate(b.semiaxes_m):
                _positive(f"{sec}.semiaxes_m[{i}]", x)
            if bb > a or c > bb:
                raise ConfigError(f"{sec}.semiaxes_m", f"semiaxes must be sorted a >= b >= c "
                                  f"(body x = long axis, z = short axis), got {list(b.semiaxes_m)}")
        elif given == {"axis_ratios", "mean_radius_m"}:
            for i, x in enumerate(b.axis_ratios):
                if not x >= 1.0:
                    which = ("a/b", "b/c")[i]
                    raise ConfigError(f"{sec}.axis_ratios[{i}]", f"axis ratio {which} must be >= 1, got {x!r}")
            _positive(f"{sec}.mean_radius_m", b.mean_radius_m)
        else:
            raise ConfigError(f"{sec}.semiaxes_m", "an ellipsoid needs either 'semiaxes_m' or "
                              f"'axis_ratios' together with 'mean_radius_m' (got {sorted(given) or 'none'})")
    else:  # polyhedron
        if given != {"mesh"}:
            raise ConfigError(f"{sec}.mesh", f"a polyhedron needs exactly 'mesh' (got {sorted(given) or 'none'})")
        if b.mesh == DEFAULT_MESH:
            # keyword: the Didymos primary shape, resolved by fidelity.setup (radar model from
            # ../shared when present, else polyhedra.shapes.didymos_like_primary())
            if sec != "primary":
                raise ConfigError(f"{sec}.mesh", f"mesh = '{DEFAULT_MESH}' (the Didymos primary shape) "
                                  "is only valid in [primary]; give a mesh file for the secondary")
            return b
        b = dataclasses.replace(b, mesh=_resolve_mesh(f"{sec}.mesh", b.mesh, base_dir))
    return b


def body_extent_m(b: BodyConfig) -> float | None:
    """Largest centre-to-surface distance of an analytic body [m] (None for a mesh)."""
    if b.shape == "sphere":
        return b.radius_m
    if b.shape == "ellipsoid":
        if b.semiaxes_m is not None:
            return b.semiaxes_m[0]
        ab, bc = b.axis_ratios
        bsemi = b.mean_radius_m * (bc / ab) ** (1.0 / 3.0)  # note §A.1
        return ab * bsemi
    return None


def _check_rotation(name: str, R) -> None:
    import numpy as np

    M = np.asarray(R, dtype=float)
    err = float(np.max(np.abs(M.T @ M - np.eye(3))))
    if err > ORTHOGONALITY_TOL:
        raise ConfigError(name, f"not a rotation matrix: max|R^T R - I| = {err:.3g} > {ORTHOGONALITY_TOL:g}")
    if np.linalg.det(M) < 0:
        raise ConfigError(name, "not a proper rotation (det R = -1, a reflection)")


def _validate_dissipation(d) -> None:
    """Each built-in effect's spec validates its own ``[dissipation]`` keys (the one place those
    checks are written); a SpecError becomes a ConfigError naming ``dissipation.<key>``."""
    from mutual_potential.effects import BUILTIN_EFFECTS
    from mutual_potential.errors import SpecError

    for e in BUILTIN_EFFECTS:
        try:
            e.from_config(d, True)
        except SpecError as err:
            key = e.config_keys.get(err.field or "")
            if key is None:
                raise ConfigError("dissipation", str(err)) from None
            msg = str(err)
            if msg.startswith(err.field):
                msg = msg[len(err.field):].lstrip()
            raise ConfigError(f"dissipation.{key}", msg) from None


def _validate(s: Scenario) -> Scenario:
    _positive("system.G", s.system.G)
    primary = _validate_body("primary", s.primary, s.base_dir)
    secondary = _validate_body("secondary", s.secondary, s.base_dir)

    _validate_dissipation(s.dissipation)

    im = s.impact
    if im.beta is not None and not im.beta >= 0:
        raise ConfigError("impact.beta", f"momentum-enhancement factor must be >= 0, got {im.beta!r}")
    _positive("impact.impactor_mass_kg", im.impactor_mass_kg)
    _positive("impact.impactor_speed_m_s", im.impactor_speed_m_s)
    for k in ("sign_radial", "sign_normal"):
        if getattr(im, k) not in (1, -1):
            raise ConfigError(f"impact.{k}", f"must be +1 or -1, got {getattr(im, k)!r}")
    _choice("impact.formula", im.formula, IMPACT_FORMULAS)
    if im.delta_v_rth_m_s is not None and im.beta is not None:
        raise ConfigError("impact.delta_v_rth_m_s", "give either impact.beta (impact geometry of note §E.2) "
                          "or impact.delta_v_rth_m_s (measured velocity change), not both")
    if im.secondary_before_axis_ratios is not None:
        for i, x in enumerate(im.secondary_before_axis_ratios):
            if not x >= 1.0:
                raise ConfigError(f"impact.secondary_before_axis_ratios[{i}]",
                                  f"axis ratio {('a/b', 'b/c')[i]} must be >= 1, got {x!r}")
        if secondary.shape != "ellipsoid" or secondary.axis_ratios is None:
            raise ConfigError("impact.secondary_before_axis_ratios", "the reshaping impact needs [secondary] "
                              "given by axis_ratios + mean_radius_m (the mean radius is kept)")

    it = s.integrator
    from mutual_potential.integrate import METHODS

    _choice("integrator.method", it.method, tuple(METHODS))
    for k in ("rtol", "atol"):
        _positive(f"integrator.{k}", getattr(it, k))
    for k, lo, hi in (("rtol", MIN_RTOL, MAX_RTOL), ("atol", MIN_ATOL, MAX_ATOL)):
        v = getattr(it, k)
        if v < lo:
            raise ConfigError(f"integrator.{k}", f"impossible tolerance {v:g} < {lo:g} "
                              "(below float64 round-off of an integration step)")
        if v > hi:
            raise ConfigError(f"integrator.{k}", f"tolerance {v:g} is too loose: allowed {lo:g} .. {hi:g} "
                              "(above 1e-6 one step can exceed the paper's whole-run energy criterion of 5e-7 "
                              "and the error estimate fails; README 'Scenario reference')")
    if it.max_steps < 1:
        raise ConfigError("integrator.max_steps", f"must be >= 1, got {it.max_steps}")

    r = s.run
    if r.years is not None and r.days is not None:
        raise ConfigError("run.years", "give either run.years or run.days, not both")
    _positive("run.years", r.years)
    _positive("run.days", r.days)
    for k in ("output_cadence_s", "separation_m", "primary_period_h", "orbit_period_h", "fit_days", "fit_rtol"):
        _positive(f"run.{k}", getattr(r, k))
    if r.chunk_samples < 1:
        raise ConfigError("run.chunk_samples", f"must be >= 1, got {r.chunk_samples}")
    _choice("run.fit_method", r.fit_method, FIT_METHODS)
    if r.fit_separation and r.fit_density:
        raise ConfigError("run.fit_separation", "run.fit_separation (solve the separation for the period) and "
                          "run.fit_density (solve the density for the period) exclude each other")
    if r.epoch is not None:
        from fidelity.epoch import parse_epoch

        try:
            parse_epoch(r.epoch)
        except ValueError as exc:
            raise ConfigError("run.epoch", str(exc)) from None
    _choice("run.output", r.output, OUTPUT_MODES)
    _positive("run.envelope_window_s", r.envelope_window_s)

    ini = s.initial_state
    ext_a, ext_b = body_extent_m(primary), body_extent_m(secondary)
    if ini.r_m is not None:
        sep, sep_name = math.sqrt(sum(x * x for x in ini.r_m)), "initial_state.r_m"
    else:
        sep, sep_name = r.separation_m, "run.separation_m"
    if ext_a is not None and ext_b is not None and sep <= ext_a + ext_b:
        raise ConfigError(sep_name, f"secondary inside the primary: separation {sep:.6g} m <= "
                          f"R_A + max semiaxis of B = {ext_a + ext_b:.6g} m")
    for k in ("R_primary", "R_secondary"):
        if getattr(ini, k) is not None:
            _check_rotation(f"initial_state.{k}", getattr(ini, k))

    from mutual_potential.expansion import MAX_ORDER, MIN_ORDER

    if not MIN_ORDER <= s.hifi.order <= MAX_ORDER:
        raise ConfigError("hifi.order", f"expansion order must be in {MIN_ORDER}..{MAX_ORDER}, got {s.hifi.order}")
    return dataclasses.replace(s, primary=primary, secondary=secondary)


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
            kwargs[sec] = _coerce(sec, cls, data[sec])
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
    return _validate(s)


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
