"""Building blocks of the fidelity checks: the explicit check systems (constants of
:mod:`fidelity.checks.catalogue`), models, integrations and the error normalisations.

All of them call the library (models, integrators, set-up); none re-implements physics.
"""

from __future__ import annotations

import math

import numpy as np

from fidelity.checks.core import CheckSkipped

G = 6.674e-11            # m^3 kg^-1 s^-2 (note §0)
RHO = 2200.0             # kg m^-3 (Meyer+23 Table 1, rounded)
R_A = 390.0              # m, primary radius (simple model)
R_B = 82.0               # m, secondary volume-equivalent radius
RATIOS = (1.2, 1.1)      # a/b, b/c of the stable secondary (Meyer+23 Table 2)
SEP = 1200.0             # m, initial separation
P_A = 2.26 * 3600.0      # s, primary spin period
BETA = 3.0               # momentum enhancement of the kick (note §E.2)
DAY = 86400.0
YEAR = 365.25 * DAY


def _secondary():
    from mutual_potential import bodies

    return bodies.ellipsoid_from_ratios(RATIOS[0], RATIOS[1], R_B, RHO)


def _sphere_primary():
    from mutual_potential import bodies

    return bodies.sphere(R_A, RHO)


def _poly(shape: str):
    """The primary polyhedron: "generated" (polyhedra.shapes.didymos_like_primary) or "radar"."""
    from polyhedra import mesh as pmesh
    from polyhedra import shapes

    if shape == "generated":
        return shapes.didymos_like_primary()
    p = shapes.radar_primary_path()
    if p is None:
        raise CheckSkipped(f"radar shape {shapes.RADAR_PRIMARY_RELPATH} not found (full-tier check)")
    return pmesh.to_principal_frame(pmesh.load_mesh(p))


def _poly_primary(ctx, shape: str):
    from mutual_potential import bodies

    return ctx.shared(("poly_body", shape), lambda: bodies.polyhedron_body(_poly(shape), RHO))


def _system(primary, secondary=None, *, tides=False, npa=False, order=2):
    from mutual_potential import models

    t = models.TideSpec(enabled_primary=tides, enabled_secondary=tides)
    n = models.NPASpec(enabled=npa)
    return models.SystemSpec(G, primary, _secondary() if secondary is None else secondary, t, n, order)


def _model(name, system, **opts):
    from mutual_potential import models

    return models.build_model(name, system, **opts)


def _kicked(system, model_name: str):
    """Synchronous equilibrium (note §E.3; primary-figure term for models that see it) + beta=3 kick."""
    from fidelity.setup import apply_impact, equilibrium_state, impact_delta_v, model_uses_primary_figure
    from mutual_potential.state import R, V

    y = equilibrium_state(system, SEP, P_A, model_uses_primary_figure(model_name))
    imp = impact_delta_v(y[R], y[V], system.secondary.mass, BETA)
    return apply_impact(y, imp)


def _equilibrium(system, model_name: str):
    from fidelity.setup import equilibrium_state, model_uses_primary_figure

    return equilibrium_state(system, SEP, P_A, model_uses_primary_figure(model_name))


def _integrate(model, y0, t, method="dop853", rtol=None, atol=None, **kw):
    """integrate_chunk from t=0; raises if the integrator stops early."""
    from mutual_potential import integrate as it

    rtol = it.DEFAULT_RTOL if rtol is None else rtol
    atol = it.DEFAULT_ATOL if atol is None else atol
    st = it.initial_state(model, y0, 0.0, rtol=rtol, atol=atol)
    res = it.integrate_chunk(model, st, np.asarray(t, float), method=method, rtol=rtol, atol=atol, **kw)
    if res.status != 0:
        raise RuntimeError(f"integration stopped: {res.message}")
    return res


def _energy_error(model, res) -> float:
    """max |E(t) - E(0)| / |E_free(0)| of the samples (fidelity.output.conservation_errors, the one
    implementation of the run summary and the studies)."""
    from fidelity.output import conservation_errors

    return conservation_errors(model.diagnostics(res.t, res.Y))["max_energy_error_over_free"]


def _orbital_L(model, y0) -> float:
    return model.system.reduced_mass * float(np.linalg.norm(np.cross(y0[0:3], y0[3:6])))


def _angmom_error(model, res) -> float:
    d = model.diagnostics(res.t, res.Y)
    H = np.column_stack([d["Hx"], d["Hy"], d["Hz"]])
    return float(np.max(np.linalg.norm(H - H[0], axis=1)) / _orbital_L(model, res.Y[0]))


def _unit_q(Y):
    """Copy of samples Y (n, 20) with both quaternions normalised (the attitudes they represent)."""
    Y = np.array(Y, dtype=float)
    for s in (slice(6, 10), slice(13, 17)):
        Y[:, s] /= np.linalg.norm(Y[:, s], axis=1)[:, None]
    return Y


def _scaled_diff(Y1, Y2, y0, cols=slice(None), per_component=False):
    """max |Y1 - Y2| / atol_scale over the selected state components and all samples (quaternions
    normalised first, so the attitudes are compared, not the free norm drift of the integrated q)."""
    from mutual_potential.integrate import atol_scale

    s = atol_scale(y0)
    d = np.max(np.abs(_unit_q(Y1)[:, cols] - _unit_q(Y2)[:, cols]) / s[cols], axis=0)
    return d if per_component else float(np.max(d))


_PARTS = (("R", slice(0, 3)), ("V", slice(3, 6)), ("qA", slice(6, 10)), ("wA", slice(10, 13)),
          ("qB", slice(13, 17)), ("wB", slice(17, 20)))


def _parts_text(d) -> str:
    return ", ".join(f"{n} {np.max(d[s]):.1e}" for n, s in _PARTS)


def _bit_differences(a, b) -> float:
    """Number of entries that are not bit-identical (inf if the shapes differ)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return math.inf
    return float(np.count_nonzero(a.view(np.uint64) != b.view(np.uint64)))


def _grid(days: float, n: int) -> np.ndarray:
    return np.linspace(0.0, days * DAY, n)


def _mesh_file(ctx, shape: str) -> str:
    """An OBJ file of the generated primary (temporary, for scenarios that need a mesh path), or the
    radar shape's path."""
    if shape == "radar":
        from polyhedra import shapes

        p = shapes.radar_primary_path()
        if p is None:
            raise CheckSkipped("radar shape not found")
        return str(p)

    def write():
        P = _poly_primary(ctx, "generated").polyhedron
        f = ctx.tmpdir() / "generated_primary.obj"
        # 17 significant digits: the float64 vertices round-trip exactly
        lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(P.vertices, float)]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(P.faces, int)]
        f.write_text("\n".join(lines) + "\n")
        return str(f)

    return ctx.shared(("mesh_file", shape), write)


def _scenario(primary: dict, *, days: float, cadence: float, chunk: int, tides=True, npa=True, order=4,
              name="fidelity-check"):
    from fidelity.config import parse_scenario

    return parse_scenario({
        "name": name,
        "system": {"G": G},
        "primary": {**primary, "density_kg_m3": RHO},
        "secondary": {"shape": "ellipsoid", "axis_ratios": list(RATIOS), "mean_radius_m": R_B,
                      "density_kg_m3": RHO},
        "dissipation": {"tides": tides, "npa": npa},
        "impact": {"beta": BETA},
        "integrator": {"method": "dop853"},
        "run": {"days": days, "output_cadence_s": cadence, "chunk_samples": chunk, "separation_m": SEP,
                "primary_period_h": P_A / 3600.0},
        "hifi": {"order": order},
    }, source="fidelity.checks")


def _run_completed(sc, model: str, **kw):
    """``fidelity.run.run_scenario(sc, model=model, **kw)``; raises unless the run completed."""
    from fidelity.run import run_scenario

    res = run_scenario(sc, model=model, **kw)
    if res.status != "completed":
        raise RuntimeError(f"run {res.status}: {res.message}")
    return res
