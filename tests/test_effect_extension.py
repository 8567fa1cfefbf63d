"""An effect added from outside the package (tests/_extra_effect.py: spin drag on the primary,
Gamma_A = -c wA, P = -c |wA|^2) runs in both models without touching any package file
(DESIGN.md "Adding an effect").

Checks, for the simple model (inertial form) and the hifi model, with the tides on and NPA off:

* energy: E(t) - E(0) = int_0^t sum_j P_j dt over the compiled power columns of every effect;
* angular momentum: the tides conserve H exactly (note §B.4) and the drag is an external torque on
  A, so H(t) - H(0) = int_0^t Gamma_A dt with Gamma_A = -c R(QA) wA (N components);
* the other effects' power columns are untouched: power_tides_W is the tidal kernel's power at the
  sampled states, power_npa_W is exactly 0 (NPA off);
* with the effect registered but switched off, the run is bit-identical to a run without it.

Tolerances (set before looking at the results). The integrals are trapezoid sums over the samples;
their quadrature error is estimated by Richardson's rule from the same sum over every second sample
(trapezoid error ~ h^2, so err_h ~ |W_h - W_2h| / 3; we allow 3x that estimate). The integration
error is measured, not guessed: the same model and tolerances with every effect off conserve E and
H up to dE_cons, dH_cons (the integrator's error over this trajectory length); we allow 10x that.
Rounding of E (a sum of terms up to ~1e10 J) adds 1e-13 |E| at most, the same for H.
"""
import math

import numpy as np
import pytest

from fidelity.setup import equilibrium_state
from mutual_potential import bodies, effects, integrate, models
from mutual_potential.kernels import tides as ktd
from mutual_potential.kernels.frames import quat_to_dcm

from _extra_effect import EFFECT, SpinDragSpec

G = 6.674e-11
DAY = 86400.0
# 5-min samples over two days (576 intervals, even). The fastest variation of the powers is the hifi
# primary's spin-orbit exchange through its figure (half the 2.8-h synodic period of its 2.26-h spin):
# ~17 samples per period, so the trapezoid sums are in their h^2 regime at h and at 2h (Richardson).
T = np.linspace(0.0, 2 * DAY, 577)
RTOL = ATOL = 1e-12


@pytest.fixture
def drag_registered():
    effects.register_effect(EFFECT)
    try:
        yield EFFECT
    finally:
        effects.unregister_effect(EFFECT.name)


def _system(model, tides=True, drag=None):
    A = bodies.sphere(390.0, 2200.0) if model == "simple" else bodies.ellipsoid_from_ratios(1.1, 1.05, 390.0, 2200.0)
    B = bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, 2200.0)
    extra = {} if drag is None else {"spin_drag": drag}
    return models.SystemSpec(G, A, B, models.TideSpec(tides, tides), models.NPASpec(False), order=2,
                             effects=extra)


def _run(model, system):
    m = models.build_model(model, system)
    y0 = equilibrium_state(system, 1200.0, 2.26 * 3600.0)
    y0[3:6] *= 1.001                     # off equilibrium: libration, so the tides do work
    res = integrate.integrate_chunk(m, integrate.initial_state(m, y0, rtol=RTOL, atol=ATOL), T,
                                    rtol=RTOL, atol=ATOL)
    assert res.status == 0, res.message
    return m, res.Y, m.diagnostics(T, res.Y)


def _cumtrapz(t, f):
    dt = np.diff(t).reshape((-1,) + (1,) * (f.ndim - 1))
    return np.concatenate([np.zeros((1,) + f.shape[1:]), np.cumsum(0.5 * (f[1:] + f[:-1]) * dt, axis=0)])


def _trapz(t, f):
    """Cumulative trapezoid integral of f (n, ...) over t at the even samples t[::2], and Richardson's
    error estimate |W_h - W_2h| / 3 there (the same sum over every second sample)."""
    W = _cumtrapz(t, f)[::2]
    return W, np.abs(W - _cumtrapz(t[::2], f[::2])) / 3.0


def _check_energy(label, t, d, dE_cons):
    """E(t) - E(0) = int (P_tides + P_npa + P_spin_drag) dt at the even samples, within 10 dE_cons +
    3 x the quadrature estimate + rounding of E (module docstring); the drag's work is resolved."""
    E = d["energy_total_J"]
    W, qerr = _trapz(t, d["power_tides_W"] + d["power_npa_W"] + d["power_spin_drag_W"])
    tol_E = 10 * dE_cons + 3 * qerr + 1e-13 * np.max(np.abs(E))
    resid_E = np.abs((E[::2] - E[0]) - W)
    k = int(np.argmax(resid_E / tol_E))
    print(f"{label}: dE = {E[-1] - E[0]:.6e} J, int P = {W[-1]:.6e} J, worst residual {resid_E[k]:.3e} J "
          f"vs tolerance {tol_E[k]:.3e} J (dE_cons {dE_cons:.3e}, quadrature {qerr[k]:.3e})")
    assert np.all(resid_E <= tol_E)
    assert abs(E[-1] - E[0]) > 1e4 * np.max(tol_E)    # the drag's work is resolved, not noise


def _H(d):
    return np.column_stack([d["Hx"], d["Hy"], d["Hz"]])


@pytest.mark.parametrize("model", ["simple", "hifi"])
def test_extra_effect_energy_momentum_and_bit_identity(model, drag_registered):
    # conservative reference (every effect off): the integrator's own E and H error on this trajectory
    effects.unregister_effect(EFFECT.name)
    try:
        _, _, dc = _run(model, _system(model, tides=False))
        _, Y_plain, _ = _run(model, _system(model))                  # tides on, drag not registered
    finally:
        effects.register_effect(EFFECT)
    dE_cons = np.max(np.abs(dc["energy_total_J"] - dc["energy_total_J"][0]))
    dH_cons = np.max(np.linalg.norm(_H(dc) - _H(dc)[0], axis=1))

    # registered, switched off: bit-identical to the run without it
    m_off, Y_off, d_off = _run(model, _system(model, drag=SpinDragSpec(enabled=False, c=1e9)))
    assert np.array_equal(Y_off, Y_plain)
    assert np.all(d_off["power_spin_drag_W"] == 0.0)

    # registered and on: spin-down time I_A / c = 100 days (4 % of the primary's spin energy in 2 days)
    IA = max(_system(model).primary.inertia)
    c = IA / (100 * DAY)
    m, Y, d = _run(model, _system(model, drag=SpinDragSpec(enabled=True, c=c)))
    assert m.effects.names == ("tides", "npa", "spin_drag") and not m.effects.builtin

    # power columns: the drag's is -c |wA|^2; the tides' is the tidal kernel's at these states; NPA off
    wA = np.column_stack([d["wA_x"], d["wA_y"], d["wA_z"]])
    assert np.allclose(d["power_spin_drag_W"], -c * np.sum(wA ** 2, axis=1), rtol=1e-14, atol=0.0)
    RA = [quat_to_dcm(Y[k, 6:10]) for k in range(T.size)]
    RB = [quat_to_dcm(Y[k, 13:17]) for k in range(T.size)]
    P_tide = np.array([ktd.tidal_power(Y[k, 0:3], Y[k, 3:6], RA[k] @ Y[k, 10:13], RB[k] @ Y[k, 17:20], m.tide_p)
                       for k in range(T.size)])
    # same kernel at the same states; the rotation of the spins to N is done in another order (1e-14)
    assert np.allclose(d["power_tides_W"], P_tide, rtol=1e-12, atol=0.0) and np.any(P_tide < 0.0)
    assert np.all(d["power_npa_W"] == 0.0)

    # energy: E(t) - E(0) = int sum_j P_j dt
    _check_energy(model, T, d, dE_cons)

    # angular momentum: H(t) - H(0) = int Gamma_A dt, Gamma_A = -c wA (N components)
    GA = np.array([-c * (RA[k] @ Y[k, 10:13]) for k in range(T.size)])
    WH, qH = _trapz(T, GA)
    H = _H(d)
    tol_H = 10 * dH_cons + 3 * np.linalg.norm(qH, axis=1) + 1e-13 * np.max(np.linalg.norm(H, axis=1))
    resid_H = np.linalg.norm((H[::2] - H[0]) - WH, axis=1)
    k = int(np.argmax(resid_H / tol_H))
    print(f"{model}: |dH| = {np.linalg.norm(H[-1] - H[0]):.6e} kg m^2/s, worst residual {resid_H[k]:.3e} "
          f"vs tolerance {tol_H[k]:.3e} (dH_cons {dH_cons:.3e})")
    assert np.all(resid_H <= tol_H)
    assert np.linalg.norm(H[-1] - H[0]) > 1e4 * np.max(tol_H)


def test_registry_rejects_duplicates_and_unknown_specs(drag_registered):
    with pytest.raises(models.SpecError):
        effects.register_effect(EFFECT)
    s = _system("simple", drag=SpinDragSpec(True, 1.0))
    effects.unregister_effect(EFFECT.name)
    try:
        with pytest.raises(models.SpecError, match="unregistered"):
            models.build_model("simple", s)
    finally:
        effects.register_effect(EFFECT)
    with pytest.raises(models.SpecError, match="spin_drag.c"):
        SpinDragSpec(True, -1.0)


@pytest.mark.slow   # ~50 s under load, nearly all of it compiling the uncached closures and event driver
def test_extra_effect_in_the_secondary_frame_form(drag_registered):
    """The simple model's secondary-frame form (kernels/simple_bframe.py, C = B in the kernel
    protocol) with the drag on, band events on (generic event driver): the same trajectory as the
    inertial form. Both integrate one ODE at rtol 1e-12 over two days (each within ~1e-10 of the
    truth); 1e-8 of each scale leaves margin, while a torque in the wrong frame or a missing
    term shows up at the drag's size (|wA| changes by 2 % in two days)."""
    s = _system("simple", drag=SpinDragSpec(enabled=True, c=max(_system("simple").primary.inertia) / (100 * DAY)))
    y0 = equilibrium_state(s, 1200.0, 2.26 * 3600.0)
    y0[3:6] *= 1.001
    t = np.linspace(0.0, 2 * DAY, 9)
    out = {}
    for form, events in (("inertial", False), ("secondary-frame", True)):
        m = models.build_model("simple", s, formulation=form)
        res = integrate.integrate_chunk(m, integrate.initial_state(m, y0, rtol=RTOL, atol=ATOL), t,
                                        rtol=RTOL, atol=ATOL, tide_events=events)
        assert res.status == 0, res.message
        out[form] = res.Y
    d = out["secondary-frame"] - out["inertial"]
    assert np.max(np.abs(d[:, 0:3])) < 1e-8 * 1200.0
    assert np.max(np.abs(d[:, 10:13])) < 1e-8 * 7.7e-4
    assert np.max(np.abs(d[:, 17:20])) < 1e-8 * 2e-4
    wA = np.linalg.norm(out["secondary-frame"][:, 10:13], axis=1)
    # isotropic primary without gravitational torque: I_A dwA/dt = -c wA + Gamma_tide,A. The tidal
    # torque on A (K_A / r^6 ~ 0.08 N m) beside the drag (c |wA| ~ 3e6 N m) changes |wA| by ~5e-10
    # of itself in two days, so |wA| follows exp(-t c / I_A) = exp(-t / 100 d) to well within 1e-8
    assert np.allclose(wA / wA[0], np.exp(-t / (100 * DAY)), rtol=1e-8, atol=0.0)


def test_builtin_registration_is_the_one_line_in_the_chain(monkeypatch):
    """BUILTIN_EFFECTS is derived from kernels.effect_chain.BUILTIN: dropping a kernel from that line
    leaves its effect module unregistered, and a wrong parameter count is caught, both at import."""
    import mutual_potential.effects as fx
    from mutual_potential.kernels import effect_chain as ec

    assert tuple(e.compiled_kernel() for e in fx.BUILTIN_EFFECTS) == ec.BUILTIN_KERNELS
    monkeypatch.setattr(ec, "BUILTIN", ec.BUILTIN[:1])
    with pytest.raises(AssertionError, match="not registered"):
        fx._builtin_effects()
    (k0, n0), = ec.BUILTIN
    monkeypatch.setattr(ec, "BUILTIN", ((k0, n0 + 1),) + ((ec.BUILTIN_KERNELS[1], ec.BUILTIN_SIZES[1]),))
    with pytest.raises(AssertionError, match="n_params"):
        fx._builtin_effects()


# ------------------------------------------------------------------------------------------------
# The run's files (fidelity.output.columns_for): an extra effect's power column is in
# timeseries.parquet and the recordings like the built-in effects' columns, and resume checks it.

RUN_DAYS, RUN_CADENCE = 2.0, 300.0     # the grid of T above: 577 samples, the same quadrature regime


def _run_scenario(overrides, out=None, recorder=None):
    from fidelity.config import load_scenario
    from fidelity.run import run_scenario

    sc = load_scenario("didymos-post-dart").with_overrides(
        {"run.days": RUN_DAYS, "run.output_cadence_s": RUN_CADENCE, **overrides})
    return run_scenario(sc, model="simple", out_dir=out, recorder=recorder)


def test_extra_effect_power_column_in_the_run_files_and_resume_checks_it(drag_registered, tmp_path):
    import json

    import pyarrow.parquet as pq

    from fidelity.config import ConfigError
    from fidelity.output import COLUMNS, read_parquet
    from fidelity.record import McapRecorder, MultiRecorder, RerunRecorder, read_mcap_table, read_rrd_scalars
    from fidelity.run import resume_run

    # conservative reference (every effect off, drag off): the integrator's E error on this trajectory
    cons = _run_scenario({"dissipation.tides": False, "dissipation.npa": False})
    assert cons.status == "completed"
    Ec = np.asarray(cons.table["energy_total_J"])
    dE_cons = np.max(np.abs(Ec - Ec[0]))
    assert np.all(np.asarray(cons.table["power_spin_drag_W"]) == 0.0)   # registered, off: a zero column

    # drag on through the scenario ([dissipation.spin_drag]), spin-down time I_A / c = 100 days
    IA = max(cons.setup.system.primary.inertia)
    c = IA / (100 * DAY)
    out = tmp_path / "run"
    rec = MultiRecorder([McapRecorder(tmp_path / "r.mcap"), RerunRecorder(tmp_path / "r.rrd", write_rbl=False,
                                                                         models=("simple",))])
    with rec:
        res = _run_scenario({"dissipation.spin_drag.enabled": True, "dissipation.spin_drag.c": c}, out, rec)
    assert res.status == "completed"
    assert res.setup.system.effects["spin_drag"] == SpinDragSpec(True, c)

    # the column and its metadata, after the catalogue's (which keep their order and metadata)
    ts = out / "timeseries.parquet"
    schema = pq.read_schema(ts)
    assert tuple(schema.names) == COLUMNS + ("power_spin_drag_W",)
    f = schema.field("power_spin_drag_W")
    assert str(f.type) == "double"
    assert f.metadata == {b"unit": b"W", b"description": EFFECT.power_description.encode()}
    assert json.loads((out / "run.json").read_text())["extra_columns"] == [
        {"column": "power_spin_drag_W", "effect": "spin_drag"}]
    d = read_parquet(ts)
    wA = np.column_stack([d["wA_x"], d["wA_y"], d["wA_z"]])
    assert np.allclose(d["power_spin_drag_W"], -c * np.sum(wA ** 2, axis=1), rtol=1e-14, atol=0.0)

    # energy: E(t) - E(0) = int sum_j P_j dt over every effect's column in the file (tolerance as above)
    t = d["t_s"]
    assert np.array_equal(t, T)
    _check_energy("run files", t, d, dE_cons)

    # the recordings: an MCAP state field described by the effect, a Rerun series power/spin_drag
    mc = read_mcap_table(tmp_path / "r.mcap", "/simple/state")
    assert np.array_equal(mc["power_spin_drag_W"], d["power_spin_drag_W"])
    from mcap.reader import make_reader

    with open(tmp_path / "r.mcap", "rb") as fh:
        sch = [s for s in make_reader(fh).get_summary().schemas.values() if s.name == "fidelity.ModelState"]
    prop = json.loads(sch[0].data)["properties"]["power_spin_drag_W"]
    assert prop["description"] == f"{EFFECT.power_description} [W]"
    rt, rv = read_rrd_scalars(tmp_path / "r.rrd", "/simple/power/spin_drag")["/simple/power/spin_drag"]
    assert np.array_equal(rt, t) and np.array_equal(rv, d["power_spin_drag_W"])

    # resume refuses when the registered effects differ (the column set is part of what it checks)
    effects.unregister_effect(EFFECT.name)
    try:
        with pytest.raises(ConfigError, match="extra effect columns"):
            resume_run(out)
        plain = tmp_path / "plain"           # a run with the built-in effects only ...
        _run_scenario({"run.days": 0.25}, plain)
        assert "extra_columns" not in json.loads((plain / "run.json").read_text())
        assert pq.read_schema(plain / "timeseries.parquet").names == list(COLUMNS)
    finally:
        effects.register_effect(EFFECT)
    with pytest.raises(ConfigError, match="extra effect columns"):    # ... resumed with the drag registered
        resume_run(plain)
    assert resume_run(out).status == "completed"                      # the same effects: re-finalised


def test_dissipation_subtable_is_validated_by_the_effect_spec(drag_registered):
    from fidelity.config import ConfigError, load_scenario, parse_scenario

    sc = load_scenario("didymos-post-dart")
    on = sc.with_overrides({"dissipation.spin_drag.enabled": True, "dissipation.spin_drag.c": 2})
    assert on.extra_effects == {"spin_drag": {"enabled": True, "c": 2}}
    assert parse_scenario(on.to_dict()).fingerprint() == on.fingerprint() != sc.fingerprint()
    assert "spin_drag" not in sc.to_dict()["dissipation"]                  # none: the scenario as before
    for key, value, match in (("dissipation.spin_drag.cc", 1.0, "dissipation.spin_drag.cc"),
                              ("dissipation.spin_drag.c", -1.0, "dissipation.spin_drag.c"),
                              ("dissipation.spin_drag.enabled", 1, "dissipation.spin_drag.enabled"),
                              ("dissipation.no_such_effect.c", 1.0, "no registered effect")):
        with pytest.raises(ConfigError, match=match):
            sc.with_overrides({key: value})
    effects.unregister_effect(EFFECT.name)
    try:
        with pytest.raises(ConfigError, match="no registered effect"):
            parse_scenario(on.to_dict())
    finally:
        effects.register_effect(EFFECT)
