"""Ensembles for chaotic secondaries (comparisons.ensemble, `fidelity compare --ensemble M`).

* the Lyapunov estimator on systems with analytic exponents: Arnold's cat map
  (lambda = ln((3 + sqrt 5)/2) per iteration) and a saturating linear saddle flow sampled on an
  irregular grid; on a regular shear map (linear separation, exponent 0) it must refuse;
* coverage of the bootstrap intervals on synthetic samples with known medians;
* the exact Mann–Whitney p-value of two completely separated samples;
* the separation measure (rotation angle of two attitudes) and the member perturbation;
* end to end: a short didymos-unstable ensemble (threads instead of processes, to keep it fast)
  whose report.json holds the entries of the issue, with member 0 reproducing the comparison's run.
"""

import json
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from comparisons import ensemble as E
from comparisons.compare import run_compare
from fidelity.cli import main
from fidelity.config import ConfigError, load_scenario

CAT_LAMBDA = math.log((3.0 + math.sqrt(5.0)) / 2.0)  # largest eigenvalue of [[2, 1], [1, 1]]


# ------------------------------------------------------------------ Lyapunov estimator


def _torus_sep(a, b):
    d = np.mod(a - b + 0.5, 1.0) - 0.5  # minimum image on the unit torus
    return np.linalg.norm(d, axis=-1)


def test_lyapunov_cat_map():
    """Cat map x' = A x mod 1: the separation of two orbits grows exactly like Lambda^n along the
    unstable eigenvector once the stable component (Lambda^-n) has died (2-3 steps), until it nears
    the torus size. The fit window starts after 30 % of the ln growth from d0 = 1e-10 to d_hi = 1e-3
    (far below the torus scale 0.5: no folding), so only the exponential phase is fitted. Errors:
    round-off of x mod 1 (~1e-16 absolute, 1e-6 of the initial separation) and the residual stable
    component (< Lambda^-6 = 3e-3 of the separation at the window start) -> 1e-3 relative; the
    per-step time dt = 0.5 s checks the unit handling (lambda per second = ln Lambda / dt)."""
    rng = np.random.default_rng(1)
    A = np.array([[2.0, 1.0], [1.0, 1.0]])
    K, n, dt, d0 = 6, 40, 0.5, 1e-10
    x0 = rng.random(2)
    dirs = rng.standard_normal((K, 2))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    ref = np.empty((n, 2))
    pert = np.empty((K, n, 2))
    ref[0] = x0
    pert[:, 0] = x0 + d0 * dirs
    for i in range(1, n):
        ref[i] = np.mod(A @ ref[i - 1], 1.0)
        pert[:, i] = np.mod(pert[:, i - 1] @ A.T, 1.0)
    d = np.array([_torus_sep(pert[k], ref) for k in range(K)])
    t = np.arange(n) * dt
    fit = E.lyapunov_fit(t, d, d0=d0, d_hi=1e-3)
    assert fit["status"] == "exponential"
    assert fit["lambda_per_s"] == pytest.approx(CAT_LAMBDA / dt, rel=1e-3)
    assert fit["lyapunov_time_s"] == pytest.approx(dt / CAT_LAMBDA, rel=1e-3)
    # the horizon is when the median separation first exceeds 1e-3: ln(1e7)/ln(Lambda) = 16.7 steps
    # plus the O(1) offset of the projection on the unstable direction
    assert 14 * dt <= fit["horizon_s"] <= 20 * dt


def test_lyapunov_saturating_flow_irregular_grid():
    """Linear saddle flow with lambda = 2e-5 /s: d(t) = d0 exp(lambda t) (1 + small oscillation),
    saturating at 1 (min), on an irregular time grid. The oscillation (5 % amplitude, period 11.9 h,
    like the orbital forcing of a libration) averages out of the least-squares slope over a window of
    several periods to < 1 %; the fit must stop at d_hi = 0.1 and ignore the saturated part."""
    lam = 2e-5
    rng = np.random.default_rng(7)
    t = np.sort(np.concatenate([[0.0], rng.uniform(0.0, 1.2e6, 3000)]))
    K = 5
    phases = rng.uniform(0, 2 * np.pi, K)
    d = np.array([np.minimum(1e-6 * np.exp(lam * t) * (1 + 0.05 * np.sin(2 * np.pi * t / 42912.0 + p)), 1.0)
                  for p in phases])
    fit = E.lyapunov_fit(t, d, d0=1e-6)
    assert fit["status"] == "exponential"
    assert fit["lambda_per_s"] == pytest.approx(lam, rel=0.01)
    assert fit["window_s"][1] <= math.log(0.1 / 1e-6) / lam * 1.01  # stops at d_hi, before saturation


def test_lyapunov_refuses_regular_shear():
    """Shear map (theta, I) -> (theta + I, I) on the torus (integrable, Lyapunov exponent 0): the
    separation of nearby orbits grows linearly (d_n ~ n dI). The estimator must not report a
    Lyapunov time: the log-log slope of the window is ~1 (<= 2)."""
    n = 200000
    dI = 1e-9
    t = np.arange(n, dtype=float)
    # closed form: theta_n = theta_0 + n I; separation from a dI-shifted orbit = n dI (well below 0.5)
    d = np.array([np.hypot(t * dI * s, dI * s) for s in (1.0, 0.7, 1.3)])
    fit = E.lyapunov_fit(t, d, d0=1e-9, d_hi=1e-4)
    assert fit["status"] == "polynomial" and fit["lyapunov_time_s"] is None
    assert fit["loglog_slope"] == pytest.approx(1.0, abs=0.05)


def test_lyapunov_not_detected_gives_lower_bound():
    """No growth beyond 30 % of the way to d_hi: status not-detected, with the lower bound
    T / ln(max d / d0) on the Lyapunov time of a pure exponential."""
    t = np.linspace(0, 100.0, 101)
    d = 1e-6 * np.exp(0.01 * t)[None, :]  # e^1 growth only
    fit = E.lyapunov_fit(t, d, d0=1e-6)
    assert fit["status"] == "not-detected" and fit["lyapunov_time_s"] is None
    assert fit["lower_bound_s"] == pytest.approx(100.0, rel=1e-9)


# ------------------------------------------------------------------ bootstrap and test


def _coverage(draw, true_value, stat, trials=400, n=25):
    rng = np.random.default_rng(12345)
    hits = 0
    for _ in range(trials):
        lo, hi = stat(draw(rng, n), rng)
        hits += lo <= true_value <= hi
    return hits / trials


# Acceptance band of the 95 % coverage: 400 trials give a Monte-Carlo standard error of
# sqrt(0.95 * 0.05 / 400) = 0.011 (3 sigma = 0.033); percentile intervals of a median from n = 25
# points undercover slightly (the bootstrap distribution of a median is discrete: resampled medians
# take only the sample's values), by ~0.01-0.02 in the literature (Efron & Tibshirani 1993 §13),
# hence [0.95 - 0.033 - 0.02, 0.95 + 0.033]. An interval of the wrong width (e.g. the standard error
# of the mean instead of the quantiles, or one resampled at the wrong size) leaves this band.
COV_LO, COV_HI = 0.897, 0.983


def test_bootstrap_median_coverage():
    """Normal and (skewed) exponential samples with known medians (0 and ln 2)."""
    def ci(x, rng):
        return E.bootstrap_median(x, n_boot=2000, rng=rng)["ci95"]

    c_norm = _coverage(lambda r, n: r.standard_normal(n), 0.0, ci)
    c_exp = _coverage(lambda r, n: r.exponential(1.0, n), math.log(2.0), ci)
    assert COV_LO <= c_norm <= COV_HI, c_norm
    assert COV_LO <= c_exp <= COV_HI, c_exp


def test_bootstrap_difference_of_medians_coverage():
    """Two independent samples with medians 0 (normal) and 1 + ln 2 (shifted exponential)."""
    def ci(xy, rng):
        return E.bootstrap_diff_medians(xy[0], xy[1], n_boot=2000, rng=rng)["ci95"]

    c = _coverage(lambda r, n: (r.standard_normal(n), 1.0 + r.exponential(1.0, n)), 1.0 + math.log(2.0), ci)
    assert COV_LO <= c <= COV_HI, c


def test_mann_whitney_exact_and_bootstrap_reproducible():
    """Completely separated samples of 6: exact two-sided p = 2 / C(12, 6) = 2/924; identical
    constants: p = 1. The bootstrap with a fixed seed is reproducible."""
    a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    b = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0]
    assert E.two_sample_test(a, b)["p_value"] == pytest.approx(2.0 / 924.0, rel=1e-12)
    assert E.two_sample_test([2.0] * 4, [2.0] * 4)["p_value"] == 1.0
    r1 = E.bootstrap_diff_medians(a, b, rng=np.random.default_rng(3))
    r2 = E.bootstrap_diff_medians(a, b, rng=np.random.default_rng(3))
    assert r1 == r2 and r1["diff"] == 9.0
    with pytest.raises(ValueError):
        E.bootstrap_median([1.0, math.nan])


# ------------------------------------------------------------------ separation and perturbation


def _axis_angle(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(ang / 2), *(math.sin(ang / 2) * axis)])


@pytest.mark.parametrize("ang", [1e-9, 1e-6, 0.3, 2.9])
def test_attitude_angle_of_known_rotation(ang):
    """q1 = q0 (x) rot(axis, ang): the rotation angle between them is ang (relative 1e-12; for tiny
    angles the atan2 form keeps full precision where arccos would lose it: ~1e-8 rad floor)."""
    from mutual_potential.kernels.frames import quat_mult

    q0 = _axis_angle([0.3, -1.0, 0.4], 1.1)
    q1 = quat_mult(q0, _axis_angle([1.0, 2.0, -0.5], ang))
    assert E.attitude_angle(q0[None], q1[None])[0] == pytest.approx(ang, rel=1e-9)
    assert E.attitude_angle(q0[None], -q1[None])[0] == pytest.approx(ang, rel=1e-9)  # q and -q: same attitude


def test_phase_separation_rate_part():
    """Same attitude, spin differing by dw along body z: separation = dw / n."""
    q = _axis_angle([0.0, 0.0, 1.0], 0.7)[None]
    n = 1.46e-4
    d = E.phase_separation(q, np.array([[0.0, 0.0, n]]), q, np.array([[0.0, 0.0, 1.01 * n]]), n)
    assert d[0] == pytest.approx(0.01, rel=1e-10)


def test_member_perturbation_and_axes():
    """Members: reproducible unit axes from the seed; the perturbed state differs only in q_B, by
    the stated angle."""
    from mutual_potential.state import QB

    ax1, ax2 = E.member_axes(5, 6), E.member_axes(5, 6)
    assert ax1 == ax2 and ax1[0] is None and len(ax1) == 6
    assert all(abs(np.linalg.norm(a) - 1.0) < 1e-15 for a in ax1[1:])
    assert E.member_axes(6, 6) != ax1
    y = np.arange(20, dtype=float) * 0.01
    y[QB] = _axis_angle([0.1, 0.2, 1.0], 3.0)
    yp = E.perturb_attitude(y, 1e-6, ax1[1])
    mask = np.ones(20, bool)
    mask[QB] = False
    assert np.array_equal(yp[mask], y[mask])
    assert E.attitude_angle(y[QB][None], yp[QB][None])[0] == pytest.approx(1e-6, rel=1e-8)


def test_kept_indices():
    idx = E.kept_indices(262981)
    assert idx[0] == 0 and idx[-1] == 262980 and np.all(np.diff(idx) > 0)
    assert idx.size <= E.KEEP + 1 and np.all(np.arange(30) == idx[:30])  # the first samples all kept
    assert np.array_equal(E.kept_indices(50), np.arange(50))


# ------------------------------------------------------------------ end to end


UNSTABLE_SHORT = {"run.days": 8.0, "run.output_cadence_s": 1800.0, "run.chunk_samples": 96}


@pytest.fixture(scope="module")
def unstable_ensemble(tmp_path_factory):
    out = tmp_path_factory.mktemp("ens") / "u"
    sc = load_scenario("didymos-unstable").with_overrides(UNSTABLE_SHORT)
    with ThreadPoolExecutor(2) as ex:
        res = run_compare(sc, out, mcap=False, rrd=False, figures=False, ensemble=4,
                          ensemble_options={"executor": ex, "progress": False, "seed": 11})
    return res, out


def test_ensemble_report_entries(unstable_ensemble):
    res, out = unstable_ensemble
    rep = json.loads((out / "report.json").read_text())
    ens = rep["ensemble"]
    assert ens["members"] == 4 and ens["seed"] == 11
    assert ens["perturbation"]["axes_body"] == json.loads(json.dumps(E.member_axes(11, 4)))
    assert set(ens["lyapunov_time_s"]) == {"simple", "hifi"}
    for name in ("theta3_amplitude", "theta3_damping_exponential", "theta3_damping_linear", "total_energy_trend"):
        m = ens["metrics"][name]
        assert set(("simple", "hifi", "diff_ci95", "p_value")) <= set(m)
        for lab in ("simple", "hifi"):
            lo, hi = m[lab]["ci95"]
            assert lo <= m[lab]["median"] <= hi and len(m[lab]["values"]) == 4
        assert m["diff_ci95"][0] <= m["diff_median"] <= m["diff_ci95"][1]
        assert 2.0 / 70.0 - 1e-12 <= m["p_value"] <= 1.0  # smallest exact two-sided p at 4 vs 4
    # member 0 is the comparison's own state: bit-identical metrics
    assert ens["member0_matches_main"] == {"simple": True, "hifi": True}
    assert ens["model_separation"]["max_rad"] > 0  # the models differ (primary figure) from t = 0
    v = rep["verdict"]
    assert v["mode"] == "ensemble" and v["overall"] in ("pass", "fail")
    assert all(c["result"] in ("pass", "fail") for c in v["checks"])  # nothing "not assessed"
    # the single-trajectory verdict is kept: the tumbling secondary left its damping checks open
    assert any(c["passed"] is None for c in v["deterministic"]["checks"])
    for c in v["checks"]:
        assert c["value"] == pytest.approx(abs(c["hifi"] - c["simple"]))
        assert c["passed"] is (c["value"] <= c["limit"])
        assert c["limit"] >= max(c["limits"].values()) - 1e-300
    md = (out / "report.md").read_text()
    assert "## Ensemble" in md and "Lyapunov time" in md and "Mann–Whitney" in md


def test_ensemble_lyapunov_of_tumbling_secondary(unstable_ensemble):
    """Within 8 days the members of the tumbling secondary separate exponentially (Meyer+23 §6.3:
    chaotic); the Lyapunov time must be shorter than the run and longer than an orbit (11.9 h): the
    chaos is driven by the spin-orbit coupling, which acts on orbital time scales."""
    res, _ = unstable_ensemble
    for lab in ("simple", "hifi"):
        f = res.ensemble["lyapunov"][lab]
        assert f["status"] == "exponential", f
        assert 11.92 * 3600.0 < f["lyapunov_time_s"] < 8 * 86400.0


def test_tumbling_without_ensemble_names_the_flag(tmp_path):
    sc = load_scenario("didymos-unstable").with_overrides(UNSTABLE_SHORT)  # tumbles (roll > 10 deg) within 8 d
    res = run_compare(sc, tmp_path / "t", mcap=False, rrd=False, figures=False)
    tum = res.verdict["tumbling"]
    assert tum["tumbles"] and "--ensemble M" in tum["note"]
    assert "Tumbling secondary" in (tmp_path / "t" / "report.md").read_text()


def test_ensemble_bad_input_before_work(tmp_path, capsys):
    sc = load_scenario("didymos-unstable").with_overrides(UNSTABLE_SHORT)
    with pytest.raises(ConfigError, match="at least 4"):
        run_compare(sc, tmp_path / "a", ensemble=3)
    with pytest.raises(ConfigError, match="perturbation"):
        run_compare(sc, tmp_path / "b", ensemble=4, ensemble_options={"perturbation_rad": 0.5})
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    assert main(["compare", "didymos-unstable", "--days", "1", "--workers", "2", "--out", str(tmp_path / "c")]) == 2
    assert "need --ensemble" in capsys.readouterr().err


def test_libration_attitude_angle_ignores_orbital_phase():
    """Two secondaries locked to their orbits at different orbital phases (same libration): angle 0;
    a 0.2 rad extra yaw of one of them: angle 0.2 (the synchronous frame removes the orbit phase)."""
    from mutual_potential.kernels.frames import dcm_to_quat

    def state(phase, yaw):
        R = 1200.0 * np.array([math.cos(phase), math.sin(phase), 0.0])
        V = 0.17 * np.array([-math.sin(phase), math.cos(phase), 0.0])
        ang = phase + math.pi + yaw  # body x toward the primary, plus the libration yaw
        C = np.array([[math.cos(ang), -math.sin(ang), 0.0], [math.sin(ang), math.cos(ang), 0.0], [0, 0, 1.0]])
        return R, V, dcm_to_quat(C)

    Ra, Va, qa = state(0.3, 0.05)
    Rb, Vb, qb = state(2.1, 0.05)
    Rc, Vc, qc = state(2.1, 0.25)
    d = E.libration_attitude_angle([Ra, Ra], [Va, Va], [qa, qa], [Rb, Rc], [Vb, Vc], [qb, qc])
    assert d[0] == pytest.approx(0.0, abs=2e-8)   # arccos form: sqrt(eps) floor
    assert d[1] == pytest.approx(0.2, rel=1e-9)
