"""Scenario set-up: bodies, synchronous equilibrium, density fit and the DART-like impact.

Implements Meyer+23 Section 2 / note §E for any registered model:

* bodies from the scenario (:func:`make_body`), the :class:`~mutual_potential.models.SystemSpec`
  (:func:`build_system`);
* the synchronous equilibrium (Scheeres 2009 rate, note §E.3) with the note's first-order term of a
  non-spherical primary (:func:`synchronous_rate`, :func:`equilibrium_state`);
* the bulk density that makes the stroboscopic orbit period equal to the target (11.92 h): closed
  form for the sphere–ellipsoid model (:func:`closed_form_density`, note §E.3) and the general
  propagate-and-measure iteration (:func:`fit_density_stroboscopic`, note §E.4–E.5) built on
  :func:`stroboscopic_period`;
* the kinetic impact (:func:`impact_delta_v`, note §E.2).

Frames and conventions (DESIGN.md): state ``R`` points from the primary A to the secondary B, N frame;
``N`` x-y plane = initial orbit plane, z along the initial orbit angular momentum. In the equilibrium
the secondary sits at ``R = (r, 0, 0)``, moves along +y, and its long axis (body x) points *toward the
primary* (``x_B = -x_N``, ``QB`` = 180 deg about z), so that the body axes coincide with the
synchronous frame O of note §E.6 (o1 from the secondary toward the primary).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from fidelity.capabilities import check_integrator, model_info
from fidelity.config import DEFAULT_MESH, BodyConfig, ConfigError, Scenario
from fidelity.units import DAY_S, DEG, HOUR_S

__all__ = [
    "Setup",
    "Impact",
    "StroboscopicPeriod",
    "DensityFit",
    "make_body",
    "default_primary_polyhedron",
    "pinned_default_primary",
    "sphere_equivalent",
    "primary_approximation",
    "describe_primary_shape",
    "build_system",
    "secondary_epsilon",
    "primary_epsilon",
    "synchronous_rate",
    "closed_form_density",
    "equilibrium_state",
    "impact_delta_v",
    "apply_impact",
    "osculating_elements",
    "stroboscopic_period",
    "fit_density_stroboscopic",
    "model_uses_primary_figure",
    "model_info",
    "check_integrator",
    "build_setup",
    "separation_for_period",
    "delta_v_impact",
]


# --------------------------------------------------------------------------------------------
# Bodies and system
# --------------------------------------------------------------------------------------------


def make_body(cfg: BodyConfig, field_name: str, density: float | None = None):
    """Build a :class:`mutual_potential.bodies.Body` from a body section.

    Parameters
    ----------
    cfg : BodyConfig
        Validated ``[primary]`` or ``[secondary]`` section (SI).
    field_name : str
        ``"primary"`` or ``"secondary"`` (used in error messages).
    density : float, optional
        Bulk density [kg/m^3] replacing ``cfg.density_kg_m3`` (density fit).
    """
    from mutual_potential import bodies

    rho = cfg.density_kg_m3 if density is None else float(density)
    try:
        if cfg.shape == "sphere":
            return bodies.sphere(cfg.radius_m, rho)
        if cfg.shape == "ellipsoid":
            if cfg.semiaxes_m is not None:
                return bodies.ellipsoid(*cfg.semiaxes_m, rho)
            return bodies.ellipsoid_from_ratios(cfg.axis_ratios[0], cfg.axis_ratios[1], cfg.mean_radius_m, rho)
    except ValueError as exc:
        raise ConfigError(f"{field_name}.shape", str(exc)) from None
    # polyhedron: the mesh loader raises on a missing/invalid file; name the field.
    try:
        key = _mesh_key(cfg.mesh)
    except OSError as exc:
        raise ConfigError(f"{field_name}.mesh", f"cannot load mesh '{cfg.mesh}': {exc}") from None
    return _polyhedron_body(key, rho, field_name)


def _mesh_key(mesh: str) -> tuple:
    """Identity of a mesh for the per-process cache: ("default", cwd) or (absolute path, mtime, size)
    (a file changed on disk is loaded again)."""
    import os

    if mesh == DEFAULT_MESH:
        return (DEFAULT_MESH, os.getcwd())
    st = os.stat(mesh)
    return (os.path.abspath(mesh), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=8)
def _polyhedron_body(key: tuple, rho: float, field_name: str):
    """The polyhedral Body of a mesh (loaded, validated, moved to its principal frame) at density
    ``rho`` [kg/m^3], cached per process: a sweep builds hundreds of scenarios on one primary, and
    loading plus validating the radar mesh takes ~0.1-0.3 s each time. The parent process of a sweep
    fills this cache before the workers fork (comparisons.studies.shape_grid), so they inherit it; a
    worker started otherwise (Dask) fills it on its first point. Bodies are treated as immutable."""
    from mutual_potential import bodies
    from polyhedra import mesh as pmesh

    try:
        if key[0] == DEFAULT_MESH:
            poly = default_primary_polyhedron()
        else:
            poly = pmesh.to_principal_frame(pmesh.load_mesh(key[0]))
    except Exception as exc:  # noqa: BLE001 - any loader failure is bad input here
        raise ConfigError(f"{field_name}.mesh", f"cannot load mesh '{key[0]}': {exc}") from None
    try:
        return bodies.polyhedron_body(poly, rho)
    except ValueError as exc:
        raise ConfigError(f"{field_name}.mesh", str(exc)) from None


@functools.lru_cache(maxsize=2)
def _default_primary(cwd: str):
    from polyhedra import shapes

    return shapes.load_default_primary()


#: Source that ``mesh = "default"`` is pinned to (see :func:`pinned_default_primary`), or None.
_DEFAULT_PIN: contextvars.ContextVar = contextvars.ContextVar("default_primary_pin", default=None)


@functools.lru_cache(maxsize=2)
def _pinned_primary(source: str):
    from polyhedra import mesh as pmesh
    from polyhedra import shapes

    if source.startswith("generated:"):
        return shapes.didymos_like_primary()
    return pmesh.to_principal_frame(pmesh.load_mesh(source))


@contextlib.contextmanager
def pinned_default_primary(source: str):
    """Inside this context ``mesh = "default"`` is ``source``: an absolute mesh path (loaded exactly as
    the radar default is) or ``"generated:didymos_like_primary"``, independent of the working
    directory. Used on resume, so a run continues with the primary it started with
    (fidelity.integrity.pinned_inputs)."""
    tok = _DEFAULT_PIN.set(str(source))
    try:
        yield
    finally:
        _DEFAULT_PIN.reset(tok)


def default_primary_polyhedron():
    """The polyhedron of ``mesh = "default"`` (in its principal frame, metres).

    The radar shape ``../shared/data/didymos/didymos_primary.obj`` (Naidu et al. 2020) when it is
    found relative to the working directory or the project root, else the generated
    ``polyhedra.shapes.didymos_like_primary()`` (R_eq = 390 m); its ``source`` attribute says which.
    Cached per working directory (loading and validating the radar mesh takes ~1 s). Inside
    :func:`pinned_default_primary` the pinned source is used instead.
    """
    import os

    pin = _DEFAULT_PIN.get()
    if pin is not None:
        return _pinned_primary(pin)
    return _default_primary(os.getcwd())


def sphere_equivalent(body):
    """The sphere that replaces a non-spherical primary in the sphere–ellipsoid model.

    Same mass and density, radius = the body's volume-equivalent radius R_eq = (3 V / 4 pi)^(1/3)
    (so M = 4/3 pi rho R_eq^3 is unchanged). Mass is what the orbit feels (the sphere's exterior
    field is exactly G M / r); keeping the density keeps the tidal band time tau = sqrt(6/(pi G rho))
    (note §B.3), and R_eq is the tidal reference radius of a polyhedral primary (note §B.1). This is
    a documented model approximation: the primary's figure (its J2, eps_A of note §E.3) is dropped.
    Returns ``body`` itself if it already is a sphere.
    """
    from mutual_potential import bodies

    if body.kind == "sphere":
        return body
    return bodies.sphere(body.radius_eq, body.density)


def describe_primary_shape(summary: dict) -> str:
    """One line telling which primary shape a run used, from its summary.json dict.

    ``mesh = "default"`` resolves at run time to the radar shape when
    ``../shared/data/didymos/didymos_primary.obj`` is found from the working directory or the
    project root, else to the generated Didymos-like polyhedron (:func:`default_primary_polyhedron`),
    so the same command can use different shapes on different machines; the printed summaries of
    ``fidelity run`` and ``fidelity compare`` show this line. Sizes in metres.
    """
    res = summary["resolved"]
    prim = res["primary"]
    src = str(res.get("primary_shape_source") or "")
    given = ((summary.get("scenario") or {}).get("inputs") or {}).get("primary") or {}

    def mesh_text(source: str) -> str:
        if source.startswith("didymos_like_primary"):
            txt = "generated Didymos-like polyhedron"
            if given.get("mesh") == "default":
                txt += ' (mesh = "default": the radar shape was not found from this working directory)'
            return txt
        if source.endswith("didymos_primary.obj"):
            return f"radar shape (Naidu et al. 2020) {source}"
        return f"mesh {source}"

    if prim["kind"] == "polyhedron":
        return f"polyhedron, {mesh_text(prim.get('mesh') or src)}"
    if prim["kind"] == "sphere":
        txt = f"sphere R = {prim['radius_eq_m']:.2f} m"
        approx = res.get("primary_approximation")
        if approx and approx.get("replaced_kind") == "polyhedron":
            txt += f", replacing the polyhedron {mesh_text(str(approx.get('mesh') or src))} (same mass, R_eq)"
        elif approx and approx.get("replaced_kind"):
            txt += f", replacing the {approx['replaced_kind']} (same mass, R_eq)"
        return txt
    ax = prim.get("semiaxes_m") or []
    return f"{prim['kind']} semiaxes {', '.join(f'{x:.2f}' for x in ax)} m"


def primary_approximation(scenario: Scenario, model: str, density: float | None = None) -> dict | None:
    """What :func:`build_system` replaced for ``model`` (None when the primary is used as given).

    Keys: ``replaced_kind``, ``mesh`` (source of the polyhedron, or None), ``radius_eq_m``,
    ``mass_kg``, ``reason``.
    """
    if model_uses_primary_figure(model) or scenario.primary.shape == "sphere":
        return None
    A = make_body(scenario.primary, "primary", density)
    return {"replaced_kind": A.kind,
            "mesh": getattr(A.polyhedron, "source", None) if A.polyhedron is not None else None,
            "radius_eq_m": A.radius_eq, "mass_kg": A.mass, "density_kg_m3": A.density,
            "reason": f"model '{model}' needs a spherical primary: replaced by the sphere of the same "
                      "mass and density with the volume-equivalent radius (the primary's figure is dropped)"}


def build_system(scenario: Scenario, density_primary: float | None = None,
                 density_secondary: float | None = None, *, dissipation: bool = True,
                 model: str | None = None):
    """The :class:`~mutual_potential.models.SystemSpec` of a scenario.

    ``dissipation=False`` switches tides and NPA off (used by the density fit, note §E.5).
    ``model``: for a model that ignores the primary's figure (``"simple"``, see
    :func:`model_uses_primary_figure`) a non-spherical primary is replaced by
    :func:`sphere_equivalent` (same mass, volume-equivalent radius).
    """
    from fidelity import effect_tables
    from mutual_potential import models

    A = make_body(scenario.primary, "primary", density_primary)
    if model is not None and not model_uses_primary_figure(model):
        A = sphere_equivalent(A)
    B = make_body(scenario.secondary, "secondary", density_secondary)
    return models.SystemSpec(G=scenario.system.G, primary=A, secondary=B, order=scenario.hifi.order,
                             effects=effect_tables.system_effects(scenario, on=dissipation),  # [dissipation.<effect>]
                             **_dissipation_specs(scenario, on=dissipation))


def _dissipation_specs(scenario: Scenario, on: bool = True) -> dict:
    """Map ``[dissipation]`` onto the spec of every built-in effect with scenario keys
    (mutual_potential/effects): ``{effect name: spec}``, the SystemSpec fields of those effects."""
    from mutual_potential.effects import BUILTIN_EFFECTS

    return {e.name: e.from_config(scenario.dissipation, on) for e in BUILTIN_EFFECTS
            if e.from_config is not None}


# --------------------------------------------------------------------------------------------
# Synchronous equilibrium (note §E.3)
# --------------------------------------------------------------------------------------------


def secondary_epsilon(body, r: float) -> float:
    """Secondary's figure term of the synchronous rate (Scheeres 2009; note §E.3).

    ``eps_B = 3/(2 r^2) (Ibar_z + Ibar_y - 2 Ibar_x)``, ``Ibar = I / M_B`` [m^2], principal moments
    along body x (long axis), y, z; for an ellipsoid ``= 3/(2r^2) (2a^2 - b^2 - c^2)/5``.
    ``r`` [m] separation. Dimensionless.
    """
    Ix, Iy, Iz = (float(v) for v in body.inertia)
    return 1.5 / r**2 * (Iz + Iy - 2.0 * Ix) / body.mass


def primary_epsilon(body, r: float) -> float:
    """First-order term of a fast-spinning, non-spherical primary (note §E.3, [derived], not from a source).

    ``eps_A = 3/(2 r^2) [Cbar_A - (Abar_A + Bbar_A)/2]`` after averaging the primary's degree-2 field
    over its spin (its J2 in the orbit plane). Zero for a sphere. ``r`` [m]; dimensionless.
    """
    A_, B_, C_ = (float(v) for v in body.inertia)
    return 1.5 / r**2 * (C_ - 0.5 * (A_ + B_)) / body.mass


def model_uses_primary_figure(model_name: str) -> bool:
    """Whether the model's gravity includes the primary's figure (``ModelInfo.uses_primary_figure``;
    the sphere–ellipsoid model: no, note §A.3)."""
    return model_info(model_name).uses_primary_figure


def synchronous_rate(G: float, primary, secondary, r: float, include_primary_figure: bool = False) -> float:
    """Synchronous orbit/spin rate [rad/s] at separation ``r`` [m] (Scheeres 2009; note §E.3).

    ``thetadot^2 = mu/r^3 [1 + eps_B + eps_A]``, ``mu = G (M_A + M_B)``; ``eps_A`` only when
    ``include_primary_figure`` (models whose potential sees the primary's shape).
    """
    mu = G * (primary.mass + secondary.mass)
    eps = secondary_epsilon(secondary, r)
    if include_primary_figure:
        eps += primary_epsilon(primary, r)
    return math.sqrt(mu / r**3 * (1.0 + eps))


def closed_form_density(scenario: Scenario, period_s: float | None = None,
                        include_primary_figure: bool = False) -> float:
    """Bulk density [kg/m^3] whose synchronous period equals ``period_s`` (note §E.3).

    ``rho = (2 pi / P)^2 r^3 / (G Vol_tot (1 + eps))``, Vol_tot = volume of both bodies [m^3],
    ``eps`` from :func:`secondary_epsilon` (+ :func:`primary_epsilon`), which is independent of the
    density. Exact for the sphere–ellipsoid model, where the equilibrium is exact and the
    stroboscopic period is ``2 pi / thetadot``; a starting guess otherwise. Default ``period_s`` is
    ``run.orbit_period_h``.
    """
    P = scenario.run.orbit_period_h * HOUR_S if period_s is None else float(period_s)
    r = scenario.run.separation_m
    A = make_body(scenario.primary, "primary", 1.0)
    B = make_body(scenario.secondary, "secondary", 1.0)
    vol = A.mass + B.mass  # mass at unit density = volume [m^3]
    eps = secondary_epsilon(B, r) + (primary_epsilon(A, r) if include_primary_figure else 0.0)
    return (2.0 * math.pi / P) ** 2 * r**3 / (scenario.system.G * vol * (1.0 + eps))


def separation_for_period(G: float, primary, secondary, period_s: float,
                          include_primary_figure: bool = False, r_min: float | None = None) -> float:
    """Separation [m] whose synchronous period equals ``period_s`` [s] for the given bodies (note §E.3).

    Solves ``synchronous_rate(G, A, B, r) = 2 pi / P`` (Kepler's third law with the figure terms
    eps_B(r) + eps_A(r)) by Brent's method; the bodies' masses are fixed (the measured densities).
    Exact for the sphere–ellipsoid model (circular synchronous equilibrium); first order in the
    primary's figure for the hifi model, as its equilibrium (note §E.3). ``r_min`` [m]: the
    smallest admissible separation (default: the bodies' extents, contact).
    """
    n = 2.0 * math.pi / float(period_s)
    mu = G * (primary.mass + secondary.mass)
    r_kepler = (mu / n**2) ** (1.0 / 3.0)
    lo = max(float(r_min) if r_min is not None else 0.0, primary.max_extent + secondary.max_extent, 0.3 * r_kepler)
    hi = 3.0 * r_kepler

    def f(r: float) -> float:
        return synchronous_rate(G, primary, secondary, r, include_primary_figure) - n

    if not f(lo) > 0.0 > f(hi):
        raise ConfigError("run.orbit_period_h", f"no separation in [{lo:.6g}, {hi:.6g}] m gives the synchronous "
                          f"period {period_s / HOUR_S:.8g} h (the bodies would touch)")
    return float(brentq(f, lo, hi, xtol=1e-9, rtol=4 * np.finfo(float).eps))


def _quat_z(angle: float) -> np.ndarray:
    return np.array([math.cos(0.5 * angle), 0.0, 0.0, math.sin(0.5 * angle)])


def equilibrium_state(system, r: float, primary_period_s: float, include_primary_figure: bool = False) -> np.ndarray:
    """Synchronous-equilibrium state vector (20,) (note §E.3, in the DESIGN.md inertial layout).

    ``R = (r, 0, 0)``, ``V = (0, r thetadot, 0)`` (N frame; circular at the synchronous rate),
    ``QA = 1``, ``WA = (0, 0, 2 pi / P_A)`` (A frame), ``QB`` = 180 deg about z (long axis toward the
    primary), ``WB = (0, 0, thetadot)`` (B frame; B's z = N's z).
    """
    from mutual_potential.state import pack_state

    w = synchronous_rate(system.G, system.primary, system.secondary, r, include_primary_figure)
    return pack_state(R=(r, 0.0, 0.0), V=(0.0, r * w, 0.0), QA=(1.0, 0.0, 0.0, 0.0),
                      WA=(0.0, 0.0, 2.0 * math.pi / primary_period_s), QB=_quat_z(math.pi),
                      WB=(0.0, 0.0, w))


def _apply_initial_overrides(scenario: Scenario, y: np.ndarray, system=None) -> np.ndarray:
    """Replace parts of ``y`` by the explicit ``[initial_state]`` values.

    For a polyhedral body ``R_primary`` / ``R_secondary`` is the attitude of the **mesh's own (file)
    axes** (maps mesh-axis components to N). The model uses the mesh's principal frame
    (polyhedra.to_principal_frame, ``x_file = rotation @ x_principal + offset``), so the state's
    attitude is ``R(Q) = R_given @ poly.rotation``.
    """
    from mutual_potential.kernels.frames import dcm_to_quat
    from mutual_potential.state import QA, QB, R, V, WA, WB

    ini = scenario.initial_state
    y = y.copy()
    if ini.r_m is not None:
        y[R] = ini.r_m
    if ini.v_m_s is not None:
        y[V] = ini.v_m_s
    if ini.omega_primary_rad_s is not None:
        y[WA] = ini.omega_primary_rad_s
    if ini.omega_secondary_rad_s is not None:
        y[WB] = ini.omega_secondary_rad_s
    def attitude(R_given, body):
        R_given = np.asarray(R_given, dtype=float)
        poly = getattr(body, "polyhedron", None) if body is not None else None
        if poly is not None:
            R_given = R_given @ np.asarray(poly.rotation, dtype=float)
        return dcm_to_quat(np.ascontiguousarray(R_given))

    if ini.R_primary is not None:
        y[QA] = attitude(ini.R_primary, None if system is None else system.primary)
    if ini.R_secondary is not None:
        y[QB] = attitude(ini.R_secondary, None if system is None else system.secondary)
    return y


# --------------------------------------------------------------------------------------------
# Impact (note §E.2)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Impact:
    """A kinetic impact on the secondary.

    Attributes
    ----------
    dv_N : ndarray (3,)
        Velocity change of the secondary [m/s], N frame (added to the state's V, since R points A->B).
    dv_rth : ndarray (3,)
        The same in the orbit frame (e_r radial away from the primary, e_t along the orbital
        velocity, e_h orbit normal) [m/s].
    u_N : ndarray (3,)
        Impactor velocity relative to the secondary [m/s], N frame.
    n_N : ndarray (3,)
        Surface normal used by the formula (= e_t), N frame.
    beta, formula : the inputs.
    """

    dv_N: np.ndarray
    dv_rth: np.ndarray
    u_N: np.ndarray
    n_N: np.ndarray
    beta: float
    formula: str

    @property
    def magnitude(self) -> float:
        """|dv| [m/s]."""
        return float(np.linalg.norm(self.dv_N))


def impact_delta_v(R_N, V_N, secondary_mass: float, beta: float, *, impactor_mass: float = 536.0,
                   impactor_speed: float = 6143.0, elevation: float = 10.0 * DEG, azimuth: float = 10.0 * DEG,
                   sign_radial: int = 1, sign_normal: int = 1, formula: str = "recommended") -> Impact:
    """Velocity change of the secondary by a kinetic impact (Meyer+23 §2, note §E.2).

    Orbit frame from the state: ``e_r = R/|R|`` (away from the primary), ``e_h = unit(R x V)``,
    ``e_t = e_h x e_r``. Impactor direction (note §E.2):
    ``u_hat = (s_r cos(el) sin(az), -cos(el) cos(az), s_h sin(el))`` in ``(e_r, e_t, e_h)``,
    ``u = |u| u_hat``, surface normal ``n_hat = e_t``.

    * ``formula="recommended"``: ``dv = (M_imp/M_B) [u + (beta - 1)(n_hat . u) n_hat]`` (ejecta recoil
      into the surface; the usual kinetic-impactor form, note §E.2 and §I item 4);
    * ``formula="as-printed"``: ``dv = (M_imp/M_B) [u + (beta - 1)(u_hat . u) n_hat]`` (paper's
      printed form; its ejecta term is prograde, see note §E.2).

    Parameters
    ----------
    R_N, V_N : array_like (3,)
        Secondary relative to primary [m] and inertial relative velocity [m/s], N frame.
    secondary_mass : float
        M_B [kg].
    beta : float
        Momentum-enhancement factor (dimensionless).
    impactor_mass : float
        M_imp [kg] (536 kg, DART).
    impactor_speed : float
        |u| [m/s] (6143 m/s).
    elevation, azimuth : float
        Out-of-plane and in-plane (radial) angles [rad] (10 deg each, paper).
    sign_radial, sign_normal : int
        s_r, s_h = +-1 (UNVERIFIED in the paper; note §E.2).
    formula : {"recommended", "as-printed"}

    Returns
    -------
    Impact
    """
    R = np.asarray(R_N, dtype=float)
    V = np.asarray(V_N, dtype=float)
    er = R / np.linalg.norm(R)
    h = np.cross(R, V)
    eh = h / np.linalg.norm(h)
    et = np.cross(eh, er)
    ce, se = math.cos(elevation), math.sin(elevation)
    ca, sa = math.cos(azimuth), math.sin(azimuth)
    u_rth = impactor_speed * np.array([sign_radial * ce * sa, -ce * ca, sign_normal * se])
    n_rth = np.array([0.0, 1.0, 0.0])
    if formula == "recommended":
        proj = float(n_rth @ u_rth)
    elif formula == "as-printed":
        proj = float(np.linalg.norm(u_rth))  # u_hat . u = |u|
    else:
        raise ConfigError("impact.formula", f"unknown formula '{formula}'")
    dv_rth = impactor_mass / secondary_mass * (u_rth + (beta - 1.0) * proj * n_rth)
    basis = np.column_stack([er, et, eh])  # orbit-frame components -> N components
    return Impact(dv_N=basis @ dv_rth, dv_rth=dv_rth, u_N=basis @ u_rth, n_N=et, beta=float(beta),
                  formula=formula)


def delta_v_impact(R_N, V_N, dv_rth) -> Impact:
    """An impact given by its measured velocity change of the secondary (``impact.delta_v_rth_m_s``).

    ``dv_rth`` [m/s] in the orbit frame of the state (``e_r = R/|R|``, ``e_h = unit(R x V)``,
    ``e_t = e_h x e_r``, as :func:`impact_delta_v`); DART: along-track ``(0, -2.63e-3, 0)``
    (Naidu et al. 2024) or ``(0, -2.70e-3, 0)`` (Cheng et al. 2023). The impactor itself is not
    modelled: ``beta`` is None, ``u_N`` = 0, ``formula = "delta-v"``.
    """
    R = np.asarray(R_N, dtype=float)
    V = np.asarray(V_N, dtype=float)
    er = R / np.linalg.norm(R)
    h = np.cross(R, V)
    eh = h / np.linalg.norm(h)
    et = np.cross(eh, er)
    dv = np.asarray(dv_rth, dtype=float)
    basis = np.column_stack([er, et, eh])
    return Impact(dv_N=basis @ dv, dv_rth=dv.copy(), u_N=np.zeros(3), n_N=et, beta=None, formula="delta-v")


def apply_impact(y: np.ndarray, impact: Impact) -> np.ndarray:
    """State after the impact: ``V += dv`` (R points A -> B, so the secondary's velocity change
    is the relative velocity change; the primary and both spins are unchanged, note §E.2)."""
    from mutual_potential.state import V

    y = y.copy()
    y[V] = y[V] + impact.dv_N
    return y


def osculating_elements(y: np.ndarray, mu: float) -> dict[str, float]:
    """Osculating a [m], e, i [rad] of the relative orbit of state ``y`` (note §E.8).

    Uses the shared diagnostics kernel of mutual_potential (one implementation of the elements).
    ``mu = G (M_A + M_B)`` [m^3 s^-2].
    """
    from mutual_potential.kernels import diagnostics as dg

    # The shared per-sample kernel computes the elements together with quantities that need the
    # potential and moments; only columns a, e, inc are used here (they depend on R, V, mu only).
    Y = np.ascontiguousarray(np.asarray(y, dtype=float).reshape(1, -1))
    out = np.empty((1, dg.N_DIAG))
    one = np.ones(3)
    dg.diagnostics_kernel(Y, np.zeros(1), float(mu), 0.0, 1.0, one, one, 1.0, out)  # G*(MA+MB) = mu
    cols = dg.DIAG_COLUMNS
    a, e, inc = out[0, cols.index("a_m")], out[0, cols.index("e")], out[0, cols.index("inc_rad")]
    return {"a_m": float(a), "e": float(e), "inc_rad": float(inc)}


# --------------------------------------------------------------------------------------------
# Stroboscopic period (note §E.4)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StroboscopicPeriod:
    """Result of :func:`stroboscopic_period`.

    crossing_times : ndarray
        t_k [s] with lambda(t_k) = lambda(t_0) + 2 pi k, k = 0..K (t_0 = first sample).
    periods : ndarray
        P_k = t_{k+1} - t_k [s].
    mean : float
        Window mean (t_K - t_0)/K [s].
    """

    crossing_times: np.ndarray
    periods: np.ndarray
    mean: float


def stroboscopic_period(t, R, V, last_only: bool = False) -> StroboscopicPeriod:
    """Stroboscopic orbit period from dense samples (note §E.4).

    The inertial longitude of the secondary, ``lambda = atan2(R_y, R_x)`` (N frame x-y plane), is
    unwrapped and interpolated by a cubic Hermite spline whose node derivatives are the exact rates
    ``lambda' = (R x V)_z / (R_x^2 + R_y^2)``; the crossing times of ``lambda_0 + 2 pi k`` are found
    by Brent's method on that interpolant (not on the raw samples).

    Parameters
    ----------
    t : array_like (n,)
        Sample times [s], strictly increasing; sample spacing must be well below half an orbit.
    R, V : array_like (n, 3)
        Relative position [m] and inertial relative velocity [m/s], N frame.
    last_only : bool
        Find only the last crossing t_K (the window mean ``(t_K - t_0)/K`` is the same; ``periods``
        then holds that mean once) — K times cheaper, for many short windows.
    """
    t = np.asarray(t, dtype=float)
    R = np.asarray(R, dtype=float)
    V = np.asarray(V, dtype=float)
    lam = np.unwrap(np.arctan2(R[:, 1], R[:, 0]))
    rho2 = R[:, 0] ** 2 + R[:, 1] ** 2
    dlam = (R[:, 0] * V[:, 1] - R[:, 1] * V[:, 0]) / rho2
    if np.any(np.diff(t) <= 0):
        raise ValueError("stroboscopic_period: sample times must be strictly increasing")
    spline = CubicHermiteSpline(t, lam, dlam)
    sgn = 1.0 if lam[-1] >= lam[0] else -1.0
    K = int(math.floor(sgn * (lam[-1] - lam[0]) / (2.0 * math.pi)))
    if K < 1:
        raise ValueError("stroboscopic_period: the samples cover less than one revolution")
    times = [t[0]]
    for k in (range(K, K + 1) if last_only else range(1, K + 1)):
        target = lam[0] + sgn * 2.0 * math.pi * k
        g = sgn * (lam - target)
        j = int(np.argmax(g >= 0.0))  # first sample at/after the crossing
        if g[j] == 0.0:
            times.append(t[j])
            continue
        tk = brentq(lambda s: float(spline(s)) - target, t[j - 1], t[j], xtol=1e-12, rtol=4 * np.finfo(float).eps)
        times.append(tk)
    ct = np.asarray(times)
    mean = float((ct[-1] - ct[0]) / K)
    return StroboscopicPeriod(crossing_times=ct, periods=np.array([mean]) if last_only else np.diff(ct), mean=mean)


# --------------------------------------------------------------------------------------------
# Density fit (note §E.5)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DensityFit:
    """Result of a density fit.

    density : float
        Fitted bulk density of both bodies [kg/m^3].
    method : str
        ``"closed-form"`` or ``"stroboscopic"``.
    target_period_s : float
    history : tuple of (density, mean stroboscopic period [s]) per propagation (empty for closed form).
    """

    density: float
    method: str
    target_period_s: float
    history: tuple = ()


def fit_density_stroboscopic(scenario: Scenario, model: str = "simple", *, start_density: float | None = None,
                             days: float | None = None, rtol_period: float | None = None,
                             max_iter: int = 12, model_options: dict | None = None) -> DensityFit:
    """Fit one bulk density for both bodies by propagation (note §E.5).

    Loop: density -> bodies -> equilibrium ICs (no impact, no dissipation) -> propagate ``days``
    (default ``run.fit_days``) -> mean stroboscopic period P (:func:`stroboscopic_period`) ->
    update. The first update is ``rho <- rho (P/P_target)^2`` (since P ~ (G rho)^-1/2), later ones
    use the secant on ``log P`` vs ``log rho``. Stops when ``|P/P_target - 1| < rtol_period``
    (default ``run.fit_rtol``). Works for any registered model (everything goes through
    ``build_model`` and ``integrate_chunk``). Start: ``start_density`` or the closed form.
    """
    from mutual_potential.integrate import initial_state, integrate_chunk

    P_target = scenario.run.orbit_period_h * HOUR_S
    days = scenario.run.fit_days if days is None else float(days)
    tol = scenario.run.fit_rtol if rtol_period is None else float(rtol_period)
    fig = model_uses_primary_figure(model)
    rho = closed_form_density(scenario, P_target, fig) if start_density is None else float(start_density)
    T = days * DAY_S
    n = int(math.ceil(T / (P_target / 200.0)))  # 200 samples per orbit for the Hermite interpolant
    ts = np.linspace(0.0, T, n + 1)
    it = scenario.integrator
    history = []

    def measure(rho_: float) -> float:
        system = build_system(scenario, rho_, rho_, dissipation=False, model=model)
        mdl = _build_model(model, system, scenario, model_options)
        y0 = equilibrium_state(system, scenario.run.separation_m, scenario.run.primary_period_h * HOUR_S, fig)
        st = initial_state(mdl, y0, 0.0, rtol=it.rtol, atol=it.atol)
        res = integrate_chunk(mdl, st, ts, method=it.method, rtol=it.rtol, atol=it.atol,
                              max_steps=it.max_steps)
        if res.status != 0:
            raise RuntimeError(f"density fit: integration failed at rho={rho_}: {res.message}")
        from mutual_potential.state import R, V
        P = stroboscopic_period(res.t, res.Y[:, R], res.Y[:, V]).mean
        history.append((rho_, P))
        return P

    P = measure(rho)
    prev = None
    for _ in range(max_iter):
        if abs(P / P_target - 1.0) < tol:
            break
        if prev is None:
            new = rho * (P / P_target) ** 2
        else:
            rho0, P0 = prev
            slope = (math.log(P) - math.log(P0)) / (math.log(rho) - math.log(rho0))
            new = rho * math.exp((math.log(P_target) - math.log(P)) / slope) if slope != 0 else rho * (P / P_target) ** 2
        prev = (rho, P)
        rho = new
        P = measure(rho)
    # converged when the period measured after the LAST update meets the tolerance (also when that
    # update was the last allowed iteration)
    if not abs(P / P_target - 1.0) < tol:
        raise RuntimeError(f"density fit did not converge in {max_iter} iterations: {history}")
    return DensityFit(density=rho, method="stroboscopic", target_period_s=P_target, history=tuple(history))


def _build_model(model: str, system, scenario: Scenario, model_options: dict | None = None):
    """``build_model`` with the scenario's ``[options]``; bad input becomes a ConfigError."""
    from mutual_potential import models

    model_info(model)  # ConfigError on field "model" for an unknown name
    opts = dict(scenario.options)
    if model_options:
        opts.update(model_options)
    try:
        return models.build_model(model, system, **opts)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        fld = "options" if "option" in msg else ("primary.shape" if "primary" in msg else
                                                 "secondary.shape" if "secondary" in msg else "model")
        raise ConfigError(fld, f"model '{model}': {msg}") from None


# --------------------------------------------------------------------------------------------
# Everything together
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Setup:
    """The resolved set-up of a run (everything the driver and the summary need).

    Attributes
    ----------
    scenario : Scenario
    model_name : str
    system : SystemSpec
    y0 : ndarray (20,)
        Initial state (after the impact, if any).
    y_pre_impact : ndarray (20,)
        Initial state before the impact.
    sync_rate : float
        Synchronous rate used for the equilibrium [rad/s].
    density_primary, density_secondary : float [kg/m^3]
    density_fit : DensityFit or None
    impact : Impact or None
    primary_approximation : dict or None
        Set when the model replaced a non-spherical primary by its volume-equivalent sphere
        (:func:`primary_approximation`).
    separation_m : float or None
        Pre-impact separation used [m] (``run.separation_m``, or the solved one with
        ``run.fit_separation``).
    secondary_before : Body or None
        The secondary before a reshaping impact (``impact.secondary_before_axis_ratios``).
    """

    scenario: Scenario
    model_name: str
    system: Any
    y0: np.ndarray
    y_pre_impact: np.ndarray
    sync_rate: float
    density_primary: float
    density_secondary: float
    density_fit: DensityFit | None = None
    impact: Impact | None = None
    primary_approximation: dict | None = None
    separation_m: float | None = None
    secondary_before: Any = None


def build_setup(scenario: Scenario, model: str = "simple", *, model_options: dict | None = None,
                fitted_density: float | None = None):
    """Resolve a scenario into a :class:`Setup` and the built model (validation before any work).

    Steps: density (as given, or fitted when ``run.fit_density``; ``fitted_density`` re-uses an
    earlier fit, e.g. on resume) -> bodies and system -> model -> equilibrium state with the
    ``[initial_state]`` replacements -> impact. Raises :class:`ConfigError` for bad input
    (including mesh problems, a secondary overlapping a polyhedral primary, or a non-finite state).

    Returns
    -------
    (Setup, Model)
    """
    from mutual_potential.state import R

    run = scenario.run
    fig = model_uses_primary_figure(model)
    fit = None
    rho_a, rho_b = scenario.primary.density_kg_m3, scenario.secondary.density_kg_m3
    if fitted_density is not None:
        rho_a = rho_b = float(fitted_density)
        fit = DensityFit(density=rho_a, method=run.fit_method, target_period_s=run.orbit_period_h * HOUR_S)
    elif run.fit_density:
        if run.fit_method == "closed-form":
            rho = closed_form_density(scenario, None, fig)
            fit = DensityFit(density=rho, method="closed-form", target_period_s=run.orbit_period_h * HOUR_S)
        else:
            fit = fit_density_stroboscopic(scenario, model, model_options=model_options)
        rho_a = rho_b = fit.density
    system = build_system(scenario, rho_a, rho_b, model=model)
    mdl = _build_model(model, system, scenario, model_options)
    check_integrator(scenario, model, mdl)
    # The pre-impact equilibrium: with the secondary's pre-impact shape when the impact reshapes it
    # (same mean radius and density: mass conserved), at the separation solved for the period when
    # run.fit_separation (the measured masses and pre-impact period fix it, Kepler + figure terms).
    eq_system, before = system, None
    if scenario.impact.secondary_before_axis_ratios is not None:
        import dataclasses as _dc

        from mutual_potential import bodies as _bodies

        ab, bc = scenario.impact.secondary_before_axis_ratios
        before = _bodies.ellipsoid_from_ratios(ab, bc, scenario.secondary.mean_radius_m, rho_b)
        eq_system = _dc.replace(system, secondary=before)
    sep = run.separation_m
    if run.fit_separation:
        sep = separation_for_period(system.G, eq_system.primary, eq_system.secondary,
                                    run.orbit_period_h * HOUR_S, fig)
    w = synchronous_rate(eq_system.G, eq_system.primary, eq_system.secondary, sep, fig)
    y = equilibrium_state(eq_system, sep, run.primary_period_h * HOUR_S, fig)
    y = _apply_initial_overrides(scenario, y, system)
    if not np.all(np.isfinite(y)):
        raise ConfigError("initial_state", "initial state is not finite")
    sep = float(np.linalg.norm(y[R]))
    reach = system.primary.max_extent + system.secondary.max_extent
    if sep <= reach:
        fld = "initial_state.r_m" if scenario.initial_state.r_m is not None else "run.separation_m"
        raise ConfigError(fld, f"secondary inside the primary: separation {sep:.6g} m <= "
                          f"primary extent + secondary extent = {reach:.6g} m")
    y_pre = y.copy()
    impact = None
    im = scenario.impact
    if im.delta_v_rth_m_s is not None:
        from mutual_potential.state import V
        impact = delta_v_impact(y[R], y[V], im.delta_v_rth_m_s)
        y = apply_impact(y, impact)
    elif im.beta is not None:
        from mutual_potential.state import V
        impact = impact_delta_v(y[R], y[V], system.secondary.mass, im.beta,
                                impactor_mass=im.impactor_mass_kg, impactor_speed=im.impactor_speed_m_s,
                                elevation=im.elevation_deg * DEG, azimuth=im.azimuth_deg * DEG,
                                sign_radial=im.sign_radial, sign_normal=im.sign_normal, formula=im.formula)
        y = apply_impact(y, impact)
    setup = Setup(scenario=scenario, model_name=model, system=system, y0=y, y_pre_impact=y_pre, sync_rate=w,
                  density_primary=rho_a, density_secondary=rho_b, density_fit=fit, impact=impact,
                  primary_approximation=primary_approximation(scenario, model, rho_a),
                  separation_m=sep, secondary_before=before)
    return setup, mdl
