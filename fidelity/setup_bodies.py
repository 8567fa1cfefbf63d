"""Set-up, part 1: the bodies and the :class:`~mutual_potential.models.SystemSpec` of a scenario.

Holds :func:`make_body` (one body section -> ``mutual_potential.bodies.Body``, meshes cached by
file identity), the Didymos default primary (radar model or generated shape, and its pinning on
resume), the volume-equivalent sphere that replaces a non-spherical primary for models that do not
see its figure (:func:`sphere_equivalent`, :func:`primary_approximation`), and
:func:`build_system` with the effects' specs from ``[dissipation]``. Re-exported by
:mod:`fidelity.setup` (import from there).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools

from fidelity.capabilities import model_info
from fidelity.config import DEFAULT_MESH, BodyConfig, ConfigError, Scenario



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


def model_uses_primary_figure(model_name: str) -> bool:
    """Whether the model's gravity includes the primary's figure (``ModelInfo.uses_primary_figure``;
    the sphere–ellipsoid model: no, note §A.3)."""
    return model_info(model_name).uses_primary_figure

