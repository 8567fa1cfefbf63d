"""The built-in ``didymos-post-dart`` scenario against the measurements it was built from
(../shared/docs/post-dart.md) and against independent physics (Kepler, the Gauss impulse formula).

Runs are 21 simulated days of the simple model (a fraction of a second after compilation)."""

import json
import math

import numpy as np
import pytest

from fidelity.cli import main
from fidelity.config import ConfigError, load_scenario
from fidelity.epoch import parse_epoch, seconds_between, to_iso
from fidelity.setup import build_setup, osculating_elements, separation_for_period, stroboscopic_period
from mutual_potential.integrate import initial_state, integrate_chunk
from mutual_potential.state import R, V

P_PRE_H = 11.921473          # pre-impact period (post-dart.md, 2°)
DP_MEAS_MIN = -33.25         # total period change, Naidu et al. 2024 (± 1.5 s)
DV_T, SIG_DV = -2.63e-3, 0.06e-3   # along-track Δv and its 1σ, Naidu et al. 2024 [m/s]
E_RANGE = (0.028 - 0.016, 0.028 + 0.016)  # post-impact e, Scheirich et al. 2024, 3σ
OBLATE = {"primary.shape": "ellipsoid", "primary.semiaxes_m": [394.0, 394.0, 290.0]}


def _run(sc, days=21.0, y0=None, model="simple"):
    setup, mdl = build_setup(sc, model)
    y = setup.y0 if y0 is None else y0
    it = sc.integrator
    st = initial_state(mdl, y, 0.0, rtol=it.rtol, atol=it.atol)
    ts = np.arange(0.0, days * 86400.0 + 1.0, 600.0)
    res = integrate_chunk(mdl, st, ts, rtol=it.rtol, atol=it.atol)
    assert res.status == 0
    return setup, res


def _period_h(res):
    # window from day 1: skip nothing physical, but keep whole revolutions of a settled orbit
    return stroboscopic_period(res.t, res.Y[:, R], res.Y[:, V]).mean / 3600.0


def test_scenario_values_and_epoch():
    sc = load_scenario("didymos-post-dart")
    assert sc.secondary.axis_ratios == (1.3, 1.23)
    assert sc.primary.density_kg_m3 == 2600.0 and sc.secondary.density_kg_m3 == 1540.0
    assert sc.impact.delta_v_rth_m_s == (0.0, DV_T, 0.0) and sc.impact.beta is None
    assert parse_epoch(sc.run.epoch).isoformat() == "2022-09-26T23:14:00+00:00"
    # calendar arithmetic: 2022-09-26T23:14Z + 1 day; 2022 -> 2026-11-15 is 1510 days + 46 min
    assert to_iso(sc.run.epoch, 86400.0) == "2022-09-27T23:14:00Z"
    assert seconds_between(sc.run.epoch, "2026-11-15T00:00:00Z") == 1510 * 86400.0 + 46 * 60.0


def test_bad_new_keys_are_rejected_with_the_key_named():
    sc = load_scenario("didymos-post-dart")
    with pytest.raises(ConfigError, match="run.epoch"):
        sc.with_overrides({"run.epoch": "26/09/2022"})
    with pytest.raises(ConfigError, match="impact.delta_v_rth_m_s"):
        sc.with_overrides({"impact.beta": 3.0})
    with pytest.raises(ConfigError, match="run.fit_separation"):
        sc.with_overrides({"run.fit_density": True})
    with pytest.raises(ConfigError, match=r"secondary_before_axis_ratios\[1\]"):
        sc.with_overrides({"impact.secondary_before_axis_ratios": [1.1, 0.9]})


def test_pre_impact_orbit_has_the_measured_period():
    """The solved separation gives the pre-impact period: integrate the pre-impact system (pre-impact
    oblate Dimorphos, no impact, no dissipation) and measure its stroboscopic period. The sphere–
    ellipsoid equilibrium is exactly circular and synchronous, so only the integrator (rtol 3e-13) and
    the Hermite crossing interpolation (~1e-10 of a period at 600 s) limit the match: 1e-8."""
    sc = load_scenario("didymos-post-dart")
    setup, _ = build_setup(sc, "simple")
    pre = sc.with_overrides({"impact.delta_v_rth_m_s": None, "impact.secondary_before_axis_ratios": None,
                             "secondary.axis_ratios": list(sc.impact.secondary_before_axis_ratios),
                             "dissipation.tides": False, "dissipation.npa": False})
    s2, res = _run(pre, days=5.0)
    assert s2.separation_m == pytest.approx(setup.separation_m, rel=1e-12)  # same bodies, same solve
    assert _period_h(res) == pytest.approx(P_PRE_H, rel=1e-8)
    # Kepler's third law with the figure term, solved independently by fixed-point iteration
    A, B = s2.system.primary, s2.system.secondary
    n = 2 * math.pi / (P_PRE_H * 3600.0)
    r = 1200.0
    for _ in range(60):
        Ix, Iy, Iz = B.inertia
        eps = 1.5 / r**2 * (Iz + Iy - 2 * Ix) / B.mass
        r = (s2.system.G * (A.mass + B.mass) * (1 + eps) / n**2) ** (1 / 3)
    assert s2.separation_m == pytest.approx(r, rel=1e-12)


def test_impact_is_the_measured_along_track_dv():
    sc = load_scenario("didymos-post-dart")
    setup, _ = build_setup(sc, "simple")
    y0, yp = setup.y0, setup.y_pre_impact
    dv = y0[V] - yp[V]
    et = yp[V] / np.linalg.norm(yp[V])  # circular pre-impact orbit: velocity is along-track
    assert np.dot(dv, et) == pytest.approx(DV_T, rel=1e-12)
    assert np.linalg.norm(dv - np.dot(dv, et) * et) < 1e-18
    assert setup.impact.beta is None and setup.impact.formula == "delta-v"
    # the reshaped secondary: post-impact 1.3 / 1.23 with the pre-impact mean radius (mass conserved)
    assert setup.system.secondary.mass == pytest.approx(setup.secondary_before.mass, rel=1e-12)


def test_post_impact_eccentricity_in_the_measured_range():
    """Mean osculating e over days 1–21 inside Scheirich et al.'s 0.028 ± 0.016 (3σ); for an
    along-track impulse on a circular orbit e ≈ 2|Δv|/v (Gauss), checked to 10 % (the quadrupole of
    the elongated secondary modulates the osculating e at ~e·ε_B/e ~ a few %)."""
    sc = load_scenario("didymos-post-dart").with_overrides({"dissipation.tides": False, "dissipation.npa": False})
    setup, res = _run(sc)
    mu = setup.system.mu
    e = np.array([osculating_elements(y, mu)["e"] for y in res.Y[144::36]])
    assert E_RANGE[0] < float(np.mean(e)) < E_RANGE[1]
    v = np.linalg.norm(setup.y_pre_impact[V])
    assert float(np.mean(e)) == pytest.approx(2 * abs(DV_T) / v, rel=0.10)


def _dP_min(overrides):
    sc = load_scenario("didymos-post-dart").with_overrides({"dissipation.tides": False,
                                                            "dissipation.npa": False, **overrides})
    setup, res = _run(sc)
    return (_period_h(res) - P_PRE_H) * 60.0, setup


def test_post_impact_period_oblate_primary_within_measured():
    """Oblate post-DART Didymos (394/394/290 m at 2600 kg/m^3): the period change agrees with the
    measured −33.25 min within the 3σ propagated from the measured Δv (σ_ΔP = |ΔP| σ_Δv/|Δv|,
    ΔP ∝ Δv to first order) — the measured ± 1.5 s itself is far below what the Δv error allows."""
    dP, _ = _dP_min(OBLATE)
    sig = abs(dP) * SIG_DV / abs(DV_T)
    assert abs(dP - DP_MEAS_MIN) < 3 * sig, (dP, sig)


def test_post_impact_period_radar_primary_offset_is_its_mass():
    """The default radar-mesh Didymos (R_eq 390 m, 2600 kg/m^3) is heavier than the oblate spheroid, so
    the orbit is wider and faster and the same Δv changes the period less (ΔP/P = 3Δv/v, v = a n ∝ M^{1/3}
    at fixed P). This is the documented reason why its ΔP misses the measured value (README "After
    DART"). Checked against that scaling: ΔP_radar/ΔP_oblate = (M_oblate/M_radar)^{1/3} to 1 % (the two
    share the reshaping term, ~1 % of ΔP, which does not follow the scaling exactly)."""
    dP_r, s_r = _dP_min({})
    dP_o, s_o = _dP_min(OBLATE)
    m_r = s_r.system.primary.mass + s_r.system.secondary.mass
    m_o = s_o.system.primary.mass + s_o.system.secondary.mass
    assert dP_r / dP_o == pytest.approx((m_o / m_r) ** (1 / 3), rel=0.01)
    assert abs(dP_r - DP_MEAS_MIN) > 2.0  # the known miss, minutes (not a tolerance on a pass)


def test_impulse_period_change_against_vis_viva():
    """Without reshaping, ΔP of the simulation against the two-body vis-viva law for the impulse
    (a' = 1/(2/r - v'^2/mu_eff), P' = 2 pi sqrt(a'^3/mu_eff), mu_eff = r^3 n^2 of the synchronous
    orbit, exact in Δv — the first-order 3Δv/v is off by 4 % at Δv/v = 1.4 %). Neglected: the
    secondary's quadrupole beyond the effective mu, eps_B ~ 1e-3 of P on an orbit with e = 0.03,
    i.e. ~eps_B/(ΔP/P) ~ 2.5 % of ΔP: tolerance 3 %."""
    before = list(load_scenario("didymos-post-dart").impact.secondary_before_axis_ratios)
    dP, setup = _dP_min({"impact.secondary_before_axis_ratios": None, "secondary.axis_ratios": before})
    r = np.linalg.norm(setup.y_pre_impact[R])
    v = np.linalg.norm(setup.y_pre_impact[V])
    mu_eff = r * v * v  # circular synchronous orbit: v^2 = mu_eff / r
    a1 = 1.0 / (2.0 / r - (v + DV_T) ** 2 / mu_eff)
    P1 = 2 * math.pi * math.sqrt(a1**3 / mu_eff)
    P0 = 2 * math.pi * r / v
    assert dP == pytest.approx((P1 - P0) / 60.0, rel=0.03)


def test_fidelity_run_records_the_epoch(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", "didymos-post-dart", "--days", "1", "--set", "run.output_cadence_s=3600", "--out", str(out),
               "--quiet"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["resolved"]["epoch_utc"] == "2022-09-26T23:14:00Z" == s["run"]["epoch_utc"]
    assert s["run"]["end_utc"] == "2022-09-27T23:14:00Z"
    assert 1100.0 < s["resolved"]["separation_m"] < 1300.0
    assert s["resolved"]["impact"]["formula"] == "delta-v"
    assert s["resolved"]["secondary_before_impact"]["kind"] == "ellipsoid"


def test_separation_for_period_rejects_contact():
    sc = load_scenario("didymos-post-dart")
    setup, _ = build_setup(sc, "simple")
    A, B = setup.system.primary, setup.system.secondary
    with pytest.raises(ConfigError, match="orbit_period_h"):
        separation_for_period(setup.system.G, A, B, 600.0)  # 10-min orbit: inside the primary
