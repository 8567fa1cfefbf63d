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

The pieces live in three modules, all re-exported here (the one import path):
:mod:`fidelity.setup_bodies` (bodies, system, default primary), :mod:`fidelity.setup_state`
(equilibrium, initial-state replacements, impact) and :mod:`fidelity.setup_fit` (stroboscopic
period, density fit); this module holds :class:`Setup` and :func:`build_setup`, which chains them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fidelity.capabilities import check_integrator, model_info  # noqa: F401
from fidelity.config import Scenario, ConfigError
from fidelity.setup_bodies import (build_system, default_primary_polyhedron, describe_primary_shape,  # noqa: F401
                                   make_body, model_uses_primary_figure, pinned_default_primary,
                                   primary_approximation, sphere_equivalent)
from fidelity.setup_fit import (DensityFit, StroboscopicPeriod, _build_model, fit_density_stroboscopic,  # noqa: F401
                                stroboscopic_period)
from fidelity.setup_state import (Impact, _apply_initial_overrides, apply_impact, closed_form_density,  # noqa: F401
                                  delta_v_impact, equilibrium_state, impact_delta_v, osculating_elements,
                                  primary_epsilon, secondary_epsilon, separation_for_period, synchronous_rate)
from fidelity.units import DEG, HOUR_S

__all__ = [
    "Setup", "Impact", "StroboscopicPeriod", "DensityFit", "make_body", "default_primary_polyhedron",
    "pinned_default_primary", "sphere_equivalent", "primary_approximation", "describe_primary_shape",
    "build_system", "secondary_epsilon", "primary_epsilon", "synchronous_rate", "closed_form_density",
    "equilibrium_state", "impact_delta_v", "apply_impact", "osculating_elements", "stroboscopic_period",
    "fit_density_stroboscopic", "model_uses_primary_figure", "model_info", "check_integrator",
    "build_setup", "separation_for_period", "delta_v_impact",
]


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
