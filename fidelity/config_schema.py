"""Scenario schema: the section dataclasses of a scenario TOML and their limits.

Holds the allowed values and ranges (:data:`SHAPES`, :data:`MIN_RTOL` ...), :class:`ConfigError`,
one frozen dataclass per section (``[system]`` -> :class:`SystemConfig`, ... ; ``[dissipation]``
composed from the registered effects' declarations) and the table :data:`SECTIONS` that maps
section names onto them. No parsing here: coercion and validation are in
:mod:`fidelity.config_validate`, loading and overrides in :mod:`fidelity.config` (which re-exports
everything below; import from there).
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field

from fidelity.units import DAY_S, YEAR_S
from mutual_potential.defaults import DEFAULT_MAX_STEPS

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

    ``reversal_steps``: method "dop853": shorten the step ahead of a predicted reversal of a tidal
    torque's direction (mutual_potential/kernels/reversal.py) instead of letting a rejected step find
    it. Same equations and the same error test (it only shortens steps); on by default because it
    saves step attempts on every dissipative Didymos run (README "Benchmarks"). Methods "adams" and
    "lgvi" choose their own steps: it does not apply to them.
    """

    method: str = "dop853"
    rtol: float = 3e-13
    atol: float = 3e-13
    max_steps: int = DEFAULT_MAX_STEPS
    tide_events: bool = False
    reversal_steps: bool = True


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

_SIZE_KEYS = ("radius_m", "semiaxes_m", "axis_ratios", "mean_radius_m", "mesh")
_SIZE_GROUP = {
    "radius_m": ("radius_m",),
    "semiaxes_m": ("semiaxes_m",),
    "axis_ratios": ("axis_ratios", "mean_radius_m"),
    "mean_radius_m": ("axis_ratios", "mean_radius_m"),
    "mesh": ("mesh",),
}


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else f" (valid: {', '.join(choices)})"
