"""Models declare what they are (issue 12 point 2): every registered model's ModelInfo and the
integrate.METHODS table are checked against what the models actually do — each declared integrator
integrates a conservative run with bounded energy error, each undeclared one is refused before any
work, a declared "sees the primary's figure" shows up in the potential, and the set-up, the config
and the CLI take their choices from the declarations."""

import dataclasses

import numpy as np
import pytest

from fidelity.config import ConfigError, load_scenario
from fidelity.setup import build_setup, build_system, model_info
from mutual_potential import integrate, models
from mutual_potential.integrate import METHODS

MODELS = models.available_models()
DAY = 86400.0


def conservative(name, **over):
    """didymos-stable without tides and NPA (beta = 3 impact: a librating, exchanging system), order 2."""
    sc = load_scenario("didymos-stable").with_overrides(
        {"dissipation.tides": False, "dissipation.npa": False, "hifi.order": 2, "run.days": 1.0, **over})
    return build_setup(sc, name)


def test_both_builtin_models_registered_with_info():
    assert {"simple", "hifi"} <= set(MODELS)
    for n in MODELS:
        info = models.model_info(n)
        assert info.name == n and info.summary.strip()
        assert set(info.methods) <= set(METHODS) and "dop853" in info.methods
        assert set(info.event_formulations) <= set(info.formulations)


def test_registration_refuses_inconsistent_info():
    with pytest.raises(models.SpecError):
        models.ModelInfo(name="x", summary="s", uses_primary_figure=True, methods=("rk4",))
    with pytest.raises(models.SpecError):
        models.ModelInfo(name="x", summary="s", uses_primary_figure=True, methods=("dop853",),
                         formulations=("a",), event_formulations=("b",))
    with pytest.raises(models.SpecError):
        models.register_model("x", models.model_info("simple"))   # info of another name


@pytest.mark.parametrize("name", MODELS)
def test_built_model_carries_its_declared_info_and_drivers(name):
    setup, m = conservative(name)
    info = models.model_info(name)
    assert m.info is info
    for meth in METHODS.values():
        if meth.model_field is not None and meth.name in info.methods:
            assert getattr(m, meth.model_field) is not None
    if info.expansion_orders:
        assert m.options["order"] in info.expansion_orders
    if info.formulations:
        assert m.options["formulation"] == info.formulations[0]   # first = default


@pytest.mark.parametrize("name,method", [(n, k) for n in MODELS for k in models.model_info(n).methods])
def test_every_declared_method_integrates_a_conservative_run(name, method):
    """Energy of a conservative 1-day run (2 orbits) with every declared (model, method) pair."""
    setup, m = conservative(name)
    t = np.arange(0.0, DAY + 1.0, 600.0)
    kw = {} if method == "lgvi" else {"rtol": 1e-11, "atol": 1e-11}
    st = integrate.initial_state(m, setup.y0, **kw)
    res = integrate.integrate_chunk(m, st, t, method=method, **kw)
    assert res.status == 0, res.message
    d = m.diagnostics(res.t, res.Y)
    err = np.max(np.abs(d["energy_total_J"] - d["energy_total_J"][0])) / abs(d["energy_free_J"][0])
    if METHODS[method].adaptive:
        # local error 1e-11 per step over ~1e3 steps accumulates to at most ~1e-8 of E_free
        assert err < 1e-8, err
    else:
        # LGVI, second order: ~1e-6 |E_free| at the default ~40 s step (6.4e-7 measured at 30 s,
        # tests/test_hifi_dynamics.py); 1e-4 is that test's bound at 150 s
        assert err < 1e-4, err


@pytest.mark.parametrize("name,method", [(n, k) for n in MODELS for k in METHODS
                                         if k not in models.model_info(n).methods])
def test_undeclared_method_is_refused_before_work(name, method):
    setup, m = conservative(name)
    with pytest.raises(integrate.IntegrationError, match=name):
        integrate.integrate_chunk(m, integrate.initial_state(m, setup.y0), [0.0, 600.0], method=method)
    sc = load_scenario("didymos-stable").with_overrides({"integrator.method": method, "hifi.order": 2})
    with pytest.raises(ConfigError) as ei:
        build_setup(sc, name)
    assert ei.value.field == "integrator.method"


@pytest.mark.parametrize("name,method", [(n, k) for n in MODELS for k in models.model_info(n).conservative_only_methods])
def test_conservative_only_methods_refuse_dissipation(name, method):
    sc = load_scenario("didymos-stable").with_overrides({"hifi.order": 2})   # tides and NPA on
    setup, m = build_setup(sc, name)
    with pytest.raises(integrate.IntegrationError, match="conservative"):
        integrate.check_method(m, method)
    with pytest.raises(ConfigError, match="conservative"):
        build_setup(sc.with_overrides({"integrator.method": method}), name)


@pytest.mark.parametrize("name", MODELS)
def test_uses_primary_figure_is_what_the_potential_does(name):
    """With a polyhedral primary: a model that declares it sees the figure has a potential that
    differs from the one with the volume-equivalent sphere (the J2 of Didymos changes V at the
    1e-3 level at 3 primary radii, far above round-off); one that does not is given the sphere."""
    sc = load_scenario("didymos-stable").with_overrides({"hifi.order": 2})
    info = model_info(name)
    system = build_system(sc, model=name)
    assert (system.primary.kind == "polyhedron") == info.uses_primary_figure
    if info.uses_primary_figure:
        from fidelity.setup import sphere_equivalent

        setup, m = build_setup(sc, name)
        ms = models.build_model(name, dataclasses.replace(system, primary=sphere_equivalent(system.primary)),
                                order=2)
        V, Vs = m.potential(setup.y0)[0], ms.potential(setup.y0)[0]
        assert abs(V - Vs) > 1e-6 * abs(Vs)


def test_config_method_choices_are_the_table():
    for k in METHODS:
        load_scenario("didymos-stable").with_overrides({"integrator.method": k})   # accepted
    with pytest.raises(ConfigError) as ei:
        load_scenario("didymos-stable").with_overrides({"integrator.method": "rk45"})
    assert ei.value.field == "integrator.method"


def test_order_flag_needs_a_model_with_expansion_orders():
    from fidelity.cli import main

    plain = [n for n in MODELS if not model_info(n).expansion_orders]
    assert plain, "the simple model has no expansion order"
    for n in plain:
        assert main(["run", "didymos-stable", "--model", n, "--days", "0.01", "--order", "2", "--quiet"]) == 2
