"""Scenario checks: coercion of raw TOML values and the semantic validation of a scenario.

:func:`coerce_section` turns one raw TOML table into its section dataclass (type checks, finite
numbers, unknown keys with a suggestion); :func:`validate_scenario` checks the values against each
other and against physics (sizes, tolerances, overlap of analytic bodies, rotation matrices, the
effects' own ``[dissipation]`` checks) and resolves mesh paths. Every failure is a
:class:`~fidelity.config_schema.ConfigError` naming ``section.key``. Used by
:func:`fidelity.config.parse_scenario`, before any work.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from fidelity.config_schema import (DEFAULT_MESH, FIT_METHODS, IMPACT_FORMULAS, MAX_ATOL, MAX_RTOL, MIN_ATOL,
                                    MIN_RTOL, ORTHOGONALITY_TOL, OUTPUT_MODES, SHAPES, BodyConfig, ConfigError,
                                    _SIZE_KEYS, _suggest)

if TYPE_CHECKING:
    from fidelity.config import Scenario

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


def coerce_section(section: str, cls: type, raw: Mapping) -> Any:
    """The section dataclass ``cls`` from the raw TOML table ``raw`` of ``[section]`` (types checked,
    unknown keys rejected with the closest valid one)."""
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


def validate_scenario(s: "Scenario") -> "Scenario":
    """Check a coerced scenario (values against each other and physics); returns it with the mesh
    paths resolved. Raises ConfigError naming the first offending ``section.key``."""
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
