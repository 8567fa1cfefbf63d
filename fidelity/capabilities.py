"""What a registered model can do, asked by the run layer (issue 12 "models declare what they are").

The declarations live with the models (mutual_potential.models.ModelInfo, mutual_potential.integrate
.METHODS); these helpers turn them into the run layer's answers and errors: :func:`model_info` (a
ConfigError on field ``model`` for an unknown name) and :func:`check_integrator` (``[integrator]``
against the built model, ConfigError on the field at fault, before any work).
"""
from __future__ import annotations

from fidelity.config import ConfigError, Scenario

__all__ = ["model_info", "check_integrator"]


def model_info(model_name: str):
    """The registered model's :class:`~mutual_potential.models.ModelInfo` (without building it);
    an unknown name is a ConfigError on field ``model``."""
    from mutual_potential import models

    if model_name not in models.available_models():
        raise ConfigError("model", f"unknown model '{model_name}' (available: "
                          f"{', '.join(models.available_models())})")
    return models.model_info(model_name)


def check_integrator(scenario: Scenario, model_name: str, mdl) -> None:
    """``[integrator]`` against what the built model declares (``Model.info``, integrate.METHODS):
    the method is one it supports, a conservative-only method has tides and NPA off, and
    ``tide_events`` needs a method and a formulation that locate the events. ConfigError otherwise."""
    from mutual_potential import integrate, models

    it = scenario.integrator
    try:
        meth = integrate.check_method(mdl, it.method)
    except integrate.IntegrationError as exc:
        users = [n for n in models.available_models() if it.method in models.model_info(n).methods]
        hint = "" if model_name in users else f" (models with method '{it.method}': {', '.join(users)})"
        raise ConfigError("integrator.method", f"{exc}{hint}") from None
    if it.tide_events:
        info = mdl.info
        if not (meth.tide_events and mdl.options.get("formulation") in info.event_formulations):
            where = [f"model '{n}' with options.formulation={f}" for n in models.available_models()
                     for f in models.model_info(n).event_formulations]
            raise ConfigError("integrator.tide_events", "tidal-band event location exists only for "
                              f"method(s) {', '.join(k for k, m in integrate.METHODS.items() if m.tide_events)} "
                              f"with {'; '.join(where)}; this run uses model {model_name!r} with method "
                              f"{it.method!r}")
