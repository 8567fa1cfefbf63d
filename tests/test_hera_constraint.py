"""hera-constraint: observation files and the calibration of the posterior scheme.

The calibration test uses a cheap surrogate forward model instead of the integrated forecast (which
takes minutes): an analytic damping law for the libration amplitude,
``A(t) = A0 exp(-t / tau)``, ``tau = 40 yr * (Q_B/k_B) / 1e4`` (damping time proportional to Q/k, as
for tidal damping, Meyer+23 §6.3; the 40-yr scale is only a plausible surrogate value), with the
initial amplitude A0 ~ U(15, 35) deg as the nuisance parameter. The ensemble and the injected truths
are independent draws from the same prior, so a calibrated scheme puts the truth inside its
p-credible interval with probability p (simulation-based calibration). The calibration of the real
pipeline is the leave-one-out coverage reported by the study itself (constraint.json).
"""

import math

import numpy as np
import pytest

from comparisons.studies import hera_constraint as HC
from fidelity.config import ConfigError

YEAR = 365.25 * 86400.0
T_OBS = np.array([4.14, 4.64]) * YEAR  # Hera's arrival and six months later, years after the impact


def surrogate(x, A0, t=T_OBS):
    tau = 40.0 * YEAR * 10.0 ** (x - 4.0)
    return A0[:, None] * np.exp(-t[None, :] / tau[:, None])


def _prior(rng, n):
    return rng.uniform(1.0, 6.0, n), rng.uniform(15.0, 35.0, n)


def test_credible_intervals_cover_at_their_stated_rate():
    rng = np.random.default_rng(20260915)
    M, N, sigma = 4000, 300, 1.0
    x_ens, a_ens = _prior(rng, M)
    pred_lib = surrogate(x_ens, a_ens)
    pred = {"libration_deg": pred_lib, "rollpitch_deg": np.zeros_like(pred_lib)}
    x_true, a_true = _prior(rng, N)
    obs_true = surrogate(x_true, a_true)
    grid = np.linspace(1.0, 6.0, 301)
    hits = {0.68: 0, 0.9: 0}
    for j in range(N):
        y = obs_true[j] + rng.normal(0.0, sigma, T_OBS.size)
        d = HC.Data(values={"libration_deg": y}, sigmas={"libration_deg": np.full(2, sigma)},
                    slots={"libration_deg": np.arange(2)})
        po = HC.posterior(x_ens, pred, d, grid=grid, levels=(0.68, 0.9))
        for lv in hits:
            a, b = po["intervals"][lv]
            hits[lv] += int(a <= x_true[j] <= b)
    for lv, h in hits.items():
        # binomial tolerance: 3 sigma of the count, sqrt(N p (1-p)) (p = 0.9: ±15.6 of 300;
        # p = 0.68: ±24.2). The 0.1-dex kernel and the ESS inflation (rare at 4000 members and
        # sigma = 1 deg) widen posteriors slightly (over-coverage), well inside.
        tol = 3.0 * math.sqrt(N * lv * (1 - lv))
        assert abs(h - N * lv) <= tol, (lv, h, N * lv, tol)


def test_posterior_recovers_a_well_measured_case():
    """Precise amplitudes at two epochs fix tau (and so Q/k) without A0: the ratio A(t1)/A(t2) =
    exp((t2 - t1)/tau). x = 3 (tau = 4 yr, ratio 1.13) with sigma = 0.01 deg: the 90 % interval is
    narrower than 0.5 dex and contains 3."""
    rng = np.random.default_rng(5)
    x_ens, a_ens = _prior(rng, 20000)
    pred = {"libration_deg": surrogate(x_ens, a_ens), "rollpitch_deg": np.zeros((x_ens.size, 2))}
    y = surrogate(np.array([3.0]), np.array([25.0]))[0]
    d = HC.Data(values={"libration_deg": y}, sigmas={"libration_deg": np.full(2, 0.01)},
                slots={"libration_deg": np.arange(2)})
    po = HC.posterior(x_ens, pred, d)
    a, b = po["intervals"][0.9]
    assert a < 3.0 < b and b - a < 0.5
    assert po["ess"] >= HC.MIN_ESS  # reached, by inflating the errors if the ensemble is too sparse


def test_kde_matches_direct_sum_with_reflection():
    """The binned, convolved density equals the direct reflected Gaussian sum to 1e-3 of its peak
    (linear binning at h/10: second-order error (dg/h)^2/8 ~ 1e-3)."""
    rng = np.random.default_rng(1)
    x = rng.uniform(1.0, 6.0, 300)
    w = rng.uniform(0, 1, 300)
    w /= w.sum()
    g = HC.GRID
    h = HC.KDE_H
    direct = sum(np.exp(-0.5 * ((g[:, None] - xr[None, :]) / h) ** 2) @ w for xr in (x, 2 - x, 12 - x))
    direct /= np.trapezoid(direct, g)
    fast = HC.kde_reflected(x, w, g, h)
    assert np.max(np.abs(fast - direct)) < 1e-3 * direct.max()
    assert np.trapezoid(fast, g) == pytest.approx(1.0, rel=1e-12)


def test_rollpitch_bound_excludes_tumbling_members():
    x = np.array([2.0, 3.0, 4.0])
    pred = {"libration_deg": np.array([[1.0], [1.0], [1.0]]), "rollpitch_deg": np.array([[1.0], [50.0], [1.0]])}
    d = HC.Data(values={"libration_deg": np.array([1.0])}, sigmas={"libration_deg": np.array([1.0])},
                slots={"libration_deg": np.array([0])}, bounds=np.array([10.0]), bound_slots=np.array([0]))
    ll = HC.log_likelihood(pred, d)
    assert np.isneginf(ll[1]) and np.isfinite(ll[0]) and np.isfinite(ll[2])


def test_observation_files(tmp_path):
    t = tmp_path / "obs.toml"
    t.write_text('[[observation]]\nepoch = "2026-11-15T00:00:00Z"\nlibration_deg = 3.0\n'
                 'libration_sigma_deg = 0.5\nrollpitch_max_deg = 5.0\n'
                 '[[observation]]\nepoch = "2027-05-01"\ne = 0.01\ne_sigma = 0.002\n', encoding="utf-8")
    obs = HC.load_observations(t)
    assert len(obs) == 2 and obs[0].libration_deg == 3.0 and obs[1].e_sigma == 0.002
    c = tmp_path / "obs.csv"
    c.write_text("epoch,libration_deg,libration_sigma_deg,period_h,period_sigma_s\n"
                 "2026-11-15T00:00:00Z,3.0,0.5,,\n2027-05-01T00:00:00Z,,,11.37,2.0\n", encoding="utf-8")
    obs = HC.load_observations(c)
    assert obs[0].period_h is None and obs[1].period_sigma_s == 2.0
    d = HC.data_from_observations(obs)
    assert d.sigmas["period_h"][0] == pytest.approx(2.0 / 3600.0)  # seconds -> hours
    bad = tmp_path / "bad.toml"
    bad.write_text('[[observation]]\nepoch = "2026-11-15"\nlibration_deg = 3.0\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="libration_sigma_deg"):
        HC.load_observations(bad)
    bad.write_text('[[observation]]\nepoch = "2026-11-15"\nlibrationdeg = 3.0\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="unknown field"):
        HC.load_observations(bad)
