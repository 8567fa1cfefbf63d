"""Model comparison (comparisons.compare / metrics / report / cli, `fidelity compare`).

* metrics on synthetic librations with known amplitude and damping (the fits recover them);
* verdict logic against a hand-made threshold table;
* the order-2, spherical-primary limit, where the two models coincide analytically (note §D.3:
  a uniform sphere is a point mass; the order-2 expansion of the ellipsoid is MacCullagh's);
* end to end: a short simple-vs-hifi comparison whose .rrd/.mcap are read back with the readers
  of fidelity.record, the CLI, and an interrupted comparison that still leaves readable files.
Runs are a few days at a 1 h cadence (numba compilation counts against the time budget).
"""

import json
import math

import numpy as np
import pytest

from comparisons import metrics as M
from comparisons.cli import DEFAULT_SCENARIO
from comparisons.compare import align, run_compare
from fidelity.cli import main
from fidelity.config import load_scenario
from fidelity.record import RAD_TO_DEG, read_mcap_metadata, read_mcap_table, read_rrd_scalars
from fidelity.units import DAY_S, YEAR_S

W_LIB = 2 * math.pi / (16.31 * 3600.0)  # small-amplitude libration frequency (note §F) [rad/s]
SHORT = {"run.days": 3.0, "run.output_cadence_s": 3600.0, "run.chunk_samples": 24}


# ------------------------------------------------------------------ synthetic metrics


def synthetic(amplitude, t_end=2 * YEAR_S, dt=600.0):
    t = np.arange(0.0, t_end, dt)
    return t, amplitude(t) * np.sin(W_LIB * t + 0.3)


def test_exponential_damping_recovered():
    """A0 exp(-lambda t) sin(w t): the fit of the windowed max |theta| returns lambda.

    Errors: within a 5-day window the max sits at the first |sin| peak (every 8.2 h) after the
    window start, so ln A_k carries a jitter <= lambda * 8.2 h = 3e-4 and the sampled maximum a bias
    <= 1 - cos(pi * 600 s / 16.3 h) = 5e-4: the rate over 2 yr is good to ~1e-3 relative; 1 % margin.
    The amplitude at t = 0 (first-year max) is A0 up to the same sampling bias."""
    lam, A0 = 0.3, 12.0  # 1/yr, deg
    t, th = synthetic(lambda t: A0 * np.exp(-lam * t / YEAR_S))
    m = M.angle_metrics(t, th, M.DEFAULT_WINDOW_S)
    assert m["exponential"]["rate_per_yr"] == pytest.approx(lam, rel=0.01)
    assert m["exponential"]["se_rate_per_yr"] < 0.01 * lam  # the residual scatter is small
    assert m["first_year_max_deg"] == pytest.approx(A0, rel=1e-3)
    # last-year max = amplitude at the start of year 2 (first peak): A0 e^-lambda, same bias
    assert m["last_year_max_deg"] == pytest.approx(A0 * math.exp(-lam), rel=2e-3)
    # the linear fit of an exponential decay has slope ~ -lambda A (mean amplitude over the run)
    assert -m["linear"]["slope_deg_per_yr"] == pytest.approx(lam * A0 * (1 - math.exp(-2 * lam)) / (2 * lam), rel=0.05)


def test_linear_damping_recovered():
    """(A0 - s t) sin(w t): slope -s recovered (jitter s * 8.2 h per window, negligible); 1 %."""
    s, A0 = 1.0, 10.0  # deg/yr, deg (the note's band-limited decay is ~1 deg/yr, §F)
    t, th = synthetic(lambda t: A0 - s * t / YEAR_S)
    m = M.angle_metrics(t, th, M.DEFAULT_WINDOW_S)
    assert m["linear"]["slope_deg_per_yr"] == pytest.approx(-s, rel=0.01)
    assert m["change_deg"] == pytest.approx(-s * 1.0, rel=0.01)  # max year 2 - max year 1
    # the exponential rate of a linear decay is ~ s / mean amplitude
    assert m["exponential"]["rate_per_yr"] == pytest.approx(s / (A0 - s), rel=0.05)


def test_undamped_libration_has_zero_rate_within_error():
    t, th = synthetic(lambda t: 5.0 + 0 * t)
    m = M.angle_metrics(t, th, M.DEFAULT_WINDOW_S)
    # only the sampling jitter (<= 5e-4 relative) remains: |slope| <= 3 se and tiny
    assert abs(m["linear"]["slope_deg_per_yr"]) < 1e-2
    assert abs(m["exponential"]["rate_per_yr"]) < 1e-3


def test_envelope_windows_and_wrap():
    t = np.arange(0.0, 10.5 * DAY_S, 3600.0)
    x = np.where(t < 5 * DAY_S, 2.0, -3.0)
    mids, amps = M.envelope(t, x, 5 * DAY_S)
    # two full windows; the last 0.5 d is shorter than W/2 and dropped
    assert mids.tolist() == [2.5 * DAY_S, 7.5 * DAY_S] and amps.tolist() == [2.0, 3.0]
    assert M.wrap_deg(np.array([190.0, -190.0, 180.0, -180.0, 540.0])).tolist() == [-170.0, 170.0, 180.0, 180.0, 180.0]
    # unwrapping removes 2 pi jumps of the stored angles (note §E.6: unwrap before maxima)
    th = np.linspace(0, 4 * math.pi, 200)
    stored = np.mod(th + math.pi, 2 * math.pi) - math.pi
    u = M.angles_deg({"roll_rad": stored, "pitch_rad": stored, "yaw_rad": stored})["yaw_rad"]
    assert np.allclose(u, np.degrees(th), atol=1e-9)
    assert M.envelope_window(0.1 * YEAR_S) == pytest.approx(0.1 * YEAR_S / 8)  # short runs: T/8


def test_fit_linear_standard_errors():
    """OLS standard error against the textbook formula on noisy data (independent evaluation
    with numpy.polyfit's covariance, which uses the same estimator s^2 = RSS/(n-2))."""
    rng = np.random.default_rng(1)
    t = np.linspace(0, 5, 60)
    y = 3.0 - 0.7 * t + rng.normal(0, 0.1, t.size)
    f = M.fit_linear(t, y)
    p, cov = np.polyfit(t, y, 1, cov="unscaled")
    s2 = np.sum((y - np.polyval(p, t)) ** 2) / (t.size - 2)
    assert f.slope == pytest.approx(p[0], rel=1e-12) and f.intercept == pytest.approx(p[1], rel=1e-12)
    assert f.se_slope == pytest.approx(math.sqrt(cov[0, 0] * s2), rel=1e-10)
    assert f.se_intercept == pytest.approx(math.sqrt(cov[1, 1] * s2), rel=1e-10)


# ------------------------------------------------------------------ verdict


def _metrics(a_amp, b_amp, a_rate, b_rate, se, years):
    def model(amp, rate):
        return {"first_year_max_deg": amp, "exponential": {"rate_per_yr": rate, "se_rate_per_yr": se}}

    return {"models": ["simple", "hifi"], "duration_yr": years,
            "angles": {"theta3": {"simple": model(a_amp, a_rate), "hifi": model(b_amp, b_rate)}}}


THR = {"version": 7, "checks": {
    "amp": {"metric": "angles.theta3:first_year_max_deg", "unit": "deg", "rel": 0.1, "abs": 0.5, "reason": "r"},
    "rate": {"metric": "angles.theta3:exponential.rate_per_yr", "se_metric": "exponential.se_rate_per_yr",
             "unit": "1/yr", "rel": 0.2, "sigma": 3.0, "min_years": 1.0, "reason": "r"}}}


def test_verdict_logic():
    v = M.verdict(_metrics(10.0, 10.9, 0.10, 0.11, 0.001, 2.0), THR)
    assert v["overall"] == "pass" and v["thresholds_version"] == 7
    amp = v["checks"][0]
    assert amp["value"] == pytest.approx(0.9) and amp["limit"] == pytest.approx(1.0)  # max(0.1*10, 0.5)
    # amplitude beyond 10 %: fail
    assert M.verdict(_metrics(10.0, 11.2, 0.10, 0.11, 0.001, 2.0), THR)["overall"] == "fail"
    # small amplitudes: the absolute floor applies
    assert M.verdict(_metrics(1.0, 1.4, 0.10, 0.11, 0.001, 2.0), THR)["checks"][0]["passed"] is True
    # rate off by 50 % but with a large fit error: 3 sigma = 3 * hypot(se, se) covers it
    v = M.verdict(_metrics(10.0, 10.0, 0.10, 0.15, 0.02, 2.0), THR)
    assert v["checks"][1]["passed"] is True and v["checks"][1]["limit"] == pytest.approx(3 * math.hypot(0.02, 0.02))
    assert M.verdict(_metrics(10.0, 10.0, 0.10, 0.15, 0.001, 2.0), THR)["checks"][1]["passed"] is False
    # too short for damping: not assessed, the others decide
    v = M.verdict(_metrics(10.0, 10.0, 0.10, 0.50, 0.001, 0.5), THR)
    assert v["checks"][1]["passed"] is None and "min_years" in v["checks"][1]["not_assessed_reason"]
    assert v["overall"] == "pass"


def test_thresholds_file_complete():
    thr = M.load_thresholds()
    assert thr["version"] >= 1
    assert {"theta3_amplitude", "theta3_damping_exponential", "total_energy_trend"} <= set(thr["checks"])
    for name, c in thr["checks"].items():
        assert len(c["reason"].split()) > 20, f"{name}: the reason must explain the physics"
        assert any(k in c for k in ("rel", "abs", "sigma")), name


# ------------------------------------------------------------------ runs


@pytest.fixture(scope="module")
def short_compare(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "c"
    sc = load_scenario(DEFAULT_SCENARIO).with_overrides({**SHORT, "hifi.order": 2})
    return run_compare(sc, out), out


def test_short_compare_files(short_compare):
    res, out = short_compare
    assert res.status == "completed" and res.labels == ("simple", "hifi")
    n = res.t.size
    assert n == 73 and res.t[-1] == 3 * DAY_S
    for f in ("compare.mcap", "compare.rrd", "report.md", "report.json", "energy.png", "euler.png",
              "differences.png", "libration_envelope.png", "simple/timeseries.parquet", "hifi/summary.json"):
        assert (out / f).is_file(), f
    assert not list(out.glob("*.partial"))
    # Rerun: both model subtrees and the differences, every sample, values as in the tables (angles in deg)
    for lab in ("simple", "hifi"):
        yaw = read_rrd_scalars(out / "compare.rrd", f"/{lab}/euler/yaw")[f"/{lab}/euler/yaw"]
        assert np.array_equal(yaw[0], res.t) and np.array_equal(yaw[1], res.tables[lab]["yaw_rad"] * RAD_TO_DEG)
    d = read_rrd_scalars(out / "compare.rrd", "/diff/**")
    assert "/diff/euler/yaw" in d and d["/diff/euler/yaw"][0].size == n
    # MCAP: both models' state channels and the diff channel, every sample, bit-exact (protobuf)
    for lab in ("simple", "hifi"):
        st = read_mcap_table(out / "compare.mcap", f"/{lab}/state")
        assert np.array_equal(st["t_s"], res.t) and np.array_equal(st["e"], res.tables[lab]["e"])
    da = read_rrd_scalars(out / "compare.rrd", "/diff/elements/a")["/diff/elements/a"][1]
    assert np.allclose(da, res.tables["hifi"]["a_m"] - res.tables["simple"]["a_m"], rtol=0, atol=1e-12)
    assert {f"/diff/{p}" for p in ("euler/roll", "euler/pitch", "euler/yaw", "energy/total", "energy/free",
                                   "libration", "separation", "elements/e")} <= set(d)
    md = read_mcap_metadata(out / "compare.mcap")
    assert md["run_end"]["status"] == "complete" and json.loads(md["run"]["models"]) == {"simple": "simple", "hifi": "hifi"}
    rep = json.loads((out / "report.json").read_text())
    # the report's amplitude metric is the max |theta3| of each model's own samples (independent recomputation)
    for lab in ("simple", "hifi"):
        amp = math.degrees(np.max(np.abs(res.tables[lab]["yaw_rad"])))
        assert rep["metrics"]["angles"]["theta3"][lab]["first_year_max_deg"] == pytest.approx(amp, rel=1e-12)
    assert rep["metrics"]["angles"]["theta3"]["simple"]["first_year_max_deg"] > 1.0  # the beta = 3 libration
    # a 3-day run: the amplitude check is assessed, the damping checks (min_years = 1) are not
    checks = {c["name"]: c for c in rep["verdict"]["checks"]}
    amp_check = checks["theta3_amplitude"]
    # the check's value and limit recomputed from the samples and the thresholds file ...
    c = M.load_thresholds()["checks"]["theta3_amplitude"]
    amps = {lab: math.degrees(np.max(np.abs(res.tables[lab]["yaw_rad"]))) for lab in ("simple", "hifi")}
    assert amp_check["value"] == pytest.approx(abs(amps["hifi"] - amps["simple"]), rel=1e-12)
    assert amp_check["limit"] == pytest.approx(max(c["rel"] * amps["simple"], c["abs"]), rel=1e-12)
    # ... and the physics: from one state the models differ by the primary's figure only (the
    # eps_A/e ~ 0.12 mismatch of the eccentricity-forced libration plus the free libration it
    # excites, thresholds.toml), within the 20 % limit; a wrong kick, torque or set-up in either
    # model moves the ~11 deg amplitude by degrees and fails here
    assert amp_check["passed"] is True
    assert 0.0 < amp_check["value"] < 0.2 * amps["simple"]
    assert checks["theta3_damping_linear"]["passed"] is None
    # one initial state for both models
    assert rep["initial_state"]["initial_from"] == "hifi"
    for lab in ("simple", "hifi"):
        s = json.loads((out / lab / "summary.json").read_text())
        assert s["resolved"]["initial_state"] == json.loads((out / "simple" / "summary.json").read_text())["resolved"]["initial_state"]
    # the simple model's sphere carries the polyhedron's mass (volume-equivalent radius)
    ap = rep["runs"]["simple"]["primary_approximation"]
    assert ap["mass_kg"] == pytest.approx(rep["runs"]["hifi"]["primary"]["mass_kg"], rel=1e-13)
    assert "rerun" in (out / "report.md").read_text()


def test_sphere_limit_models_coincide(tmp_path):
    """Order 2 with a spherical primary: the hifi potential, force and torques reduce to the
    sphere-ellipsoid ones (note §D.3, §A.3), so the two models integrate the same ODE. What remains is
    integration error: both use DOP853 at rtol = atol = 1e-12 with different round-off in the RHS, so
    the step sequences and the trajectories differ at ~1e-12 relative per step, growing slowly over
    3 days (~6 orbits). Bounds: 1e-7 deg in the angles (~2e-9 rad, a thousand times the tolerance
    times the number of orbits) and, from it, 1e-8 relative in the energies (a libration-angle error
    dtheta changes the spin rate by w_l dtheta, so dE_B/E_B ~ 2 (w_l/n) dtheta = 3e-9)."""
    sc = load_scenario(DEFAULT_SCENARIO).with_overrides(
        {**SHORT, "primary.shape": "sphere", "primary.radius_m": 390.0, "hifi.order": 2})
    res = run_compare(sc, tmp_path / "s", mcap=False, rrd=False, figures=False)
    assert res.status == "completed"
    for sym, g in res.metrics["angles"].items():
        assert g["difference"]["series_max_abs_deg"] < 1e-7, sym
    for col in ("energy_orbit_J", "energy_secondary_J", "energy_total_J"):
        ref = abs(res.tables["simple"][col][0])
        assert res.metrics["energies"][col]["difference"]["series_max_abs_J"] < 1e-8 * ref, col
    # 1e-7 m = 1e-10 of the 1200 m separation: ~100 x the tolerance-level trajectory error over 3 days
    # (measured 2e-8 m), and 100 x tighter than the hifi model's own 30-day acceptance (1e-8 relative)
    assert res.metrics["differences"]["separation_m"]["max_abs"] < 1e-7
    assert res.verdict["checks"][0]["passed"] is True


def test_interrupted_compare_leaves_readable_files(tmp_path):
    """Ctrl-C during the second model: both recordings are closed and complete, with every sample
    produced (simple: all 73; hifi: the 2 chunks of 24 done before the interrupt)."""
    sc = load_scenario(DEFAULT_SCENARIO).with_overrides({**SHORT, "hifi.order": 2})

    def hook(label, info):
        if label == "hifi" and info.index == 1:
            raise KeyboardInterrupt

    out = tmp_path / "k"
    with pytest.raises(KeyboardInterrupt):
        run_compare(sc, out, chunk_hook=hook)
    assert not list(out.glob("*.partial"))
    assert read_mcap_table(out / "compare.mcap", "/simple/state")["t_s"].size == 73
    assert read_mcap_table(out / "compare.mcap", "/hifi/state")["t_s"].size == 48
    assert read_rrd_scalars(out / "compare.rrd", "/diff/euler/yaw")["/diff/euler/yaw"][0].size == 48
    assert read_mcap_metadata(out / "compare.mcap")["run_end"]["status"] == "interrupted: KeyboardInterrupt"
    yaw = read_rrd_scalars(out / "compare.rrd", "/hifi/euler/yaw")["/hifi/euler/yaw"]
    assert yaw[0].size == 48 and yaw[0][-1] == 47 * 3600.0


def test_cli_compare(tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["compare", "didymos-stable", "--days", "1", "--order", "2", "--out", str(out), "--quiet",
            "--set", "run.output_cadence_s=3600", "--no-mcap"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "verdict" in printed and f"rerun {out / 'compare.rrd'}" in printed
    # which primary each model used (issue 9 item 7): the sphere of the simple model replaces hifi's polyhedron
    assert "primary simple: sphere R = " in printed and "primary hifi  : polyhedron, " in printed
    assert (out / "compare.rrd").is_file() and not (out / "compare.mcap").exists()
    assert main(args) == 2  # the directory now holds a comparison: bad input, named
    assert "already holds a comparison" in capsys.readouterr().err


def test_align_rejects_mismatched_grids():
    a = {"t_s": np.array([0.0, 1.0, 2.0])}
    b = {"t_s": np.array([0.0, 1.0, 2.5, 3.0])}
    with pytest.raises(AssertionError):
        align({"x": a, "y": b})
    assert align({"x": a, "y": {"t_s": np.array([0.0, 1.0])}}).tolist() == [0.0, 1.0]


def test_run_cli_records_failed_run_completely(tmp_path, capsys):
    """`fidelity run --mcap --rrd` on a run that ends in a collision (exit 3): both recordings are
    closed, readable and hold every sample of timeseries.parquet, including the failed chunk's."""
    from fidelity.output import read_parquet

    out = tmp_path / "crash"
    rc = main(["run", "didymos-stable", "--days", "1", "--out", str(out), "--quiet",
               "--mcap", str(tmp_path / "r.mcap"), "--rrd", str(tmp_path / "r.rrd"),
               "--set", "run.separation_m=600", "--set", "initial_state.v_m_s=[-0.25, 0.05, 0.0]",
               "--set", "run.output_cadence_s=60", "--set", "run.chunk_samples=3"])
    assert rc == 3
    d = read_parquet(out / "timeseries.parquet")
    st = read_mcap_table(tmp_path / "r.mcap", "/simple/state")
    assert np.array_equal(st["t_s"], d["t_s"]) and np.array_equal(st["separation_m"], d["separation_m"])
    sep = read_rrd_scalars(tmp_path / "r.rrd", "/simple/separation")["/simple/separation"]
    assert np.array_equal(sep[0], d["t_s"]) and np.array_equal(sep[1], d["separation_m"])
    assert d["t_s"].size >= 4  # several chunks before the collision (test_run_cli.py)
    assert read_mcap_metadata(tmp_path / "r.mcap")["run_end"]["status"] == "complete"
    assert main(["run", "--resume", str(out), "--mcap", str(tmp_path / "x.mcap")]) == 2


def test_compare_each_own_equilibrium(tmp_path):
    """--initial-from each: every model starts from its own equilibrium + impact (the paper's set-up):
    the pre-impact states differ by the eps_A term of the synchronous rate (note §E.3) only."""
    sc = load_scenario(DEFAULT_SCENARIO).with_overrides({**SHORT, "run.days": 1.0, "hifi.order": 2})
    res = run_compare(sc, tmp_path / "e", initial_from="each", mcap=False, rrd=False, figures=False)
    ys, yh = (np.array(res.results[l].summary["resolved"]["initial_state_pre_impact"]["V"]) for l in ("simple", "hifi"))
    # |V| = r thetadot; thetadot^2 ratio = (1 + eps_B + eps_A)/(1 + eps_B) with eps_A ~ 2.3e-3: 0.1 % in |V|
    ratio = np.linalg.norm(yh) / np.linalg.norm(ys)
    assert 1.0005 < ratio < 1.002
    with pytest.raises(Exception):
        run_compare(sc, tmp_path / "bad", initial_from="nonsense")


def test_verdict_damping_not_assessed_for_tumbling_secondary():
    """A damping check with max_tumble_deg is not assessed when either model's secondary tumbles
    (first-year max |roll| or |pitch| above it); planar runs are still judged."""
    thr = {"version": 1, "checks": {"rate": dict(THR["checks"]["rate"], max_tumble_deg=10.0)}}

    def with_roll(m, roll_simple, roll_hifi):
        m["angles"]["theta1"] = {"simple": {"first_year_max_deg": roll_simple}, "hifi": {"first_year_max_deg": roll_hifi}}
        m["angles"]["theta2"] = {"simple": {"first_year_max_deg": 0.02}, "hifi": {"first_year_max_deg": 0.03}}
        return m

    bad_rate = _metrics(10.0, 10.0, 0.10, 0.30, 0.001, 5.0)          # rates differ by a factor 3
    v = M.verdict(with_roll(bad_rate, 0.04, 0.05), thr)              # planar: judged, fails
    assert v["checks"][0]["passed"] is False and v["overall"] == "fail"
    v = M.verdict(with_roll(_metrics(10.0, 10.0, 0.10, 0.30, 0.001, 5.0), 0.04, 180.0), thr)  # hifi tumbles
    assert v["checks"][0]["passed"] is None and "tumbles" in v["checks"][0]["not_assessed_reason"]
    assert v["overall"] == "not assessed"
