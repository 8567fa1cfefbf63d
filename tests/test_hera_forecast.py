"""hera-forecast: the ensemble's priors, the reducer (bins, periods, half-turn folding) and the studies
end to end from the CLI on a tiny ensemble (20 members, 29 simulated days each)."""

import json
import math

import numpy as np
import pytest

from comparisons.studies import hera_forecast as H
from comparisons.studies import main as study_main
from fidelity.config import ConfigError
from fidelity.units import DAY_S


def test_priors_ranges_and_determinism():
    a = H.draw_members(400, seed=3)
    b = H.draw_members(400, seed=3)
    assert a == b  # deterministic for (n, seed)
    diss = [m for m in a if not m["control"]]
    assert len(diss) == 400 and len(a) - 400 == 50  # 12.5 % control members
    x = np.log10([m["qk_B"] for m in diss])
    assert x.min() >= 1.0 and x.max() <= 6.0
    # log-uniform: each decade holds ~1/5 of the members (binomial 3 sigma of 80 is ±24)
    counts = np.histogram(x, bins=np.arange(1, 7))[0]
    assert np.all(np.abs(counts - 80) < 24)
    dv = np.array([m["dv_t_m_s"] for m in a])
    assert np.all(np.abs(dv + 2.63e-3) <= 3 * 0.06e-3)  # truncated at 3 sigma
    assert all(m["a_over_c"] >= m["a_over_b"] for m in a)  # b/c >= 1
    assert all(abs(m["tilt_deg"]) <= 1.0 for m in a)
    with pytest.raises(ConfigError, match="members"):
        H.draw_members(0)


def test_fold_half_turn():
    a = np.array([0.0, 0.1, -0.1, math.pi - 0.1, -math.pi + 0.1, math.pi])
    assert np.allclose(H.fold_half_turn(a), [0.0, 0.1, 0.1, 0.1, 0.1, 0.0])


def test_bin_edges_have_the_arrival_as_an_edge():
    t_arr, t_end = 100.3 * DAY_S, 140.0 * DAY_S
    e = H.bin_edges(t_arr, t_end)
    assert e[0] == 0.0 and e[-1] == t_end
    assert np.any(np.isclose(e, t_arr, rtol=0, atol=1e-6))
    assert np.all(np.diff(e) > 0) and np.all(np.diff(e) <= 7 * DAY_S + 1e-6)


def test_epoch_bins_period_of_a_circular_orbit():
    """Uniform circular motion at n: every full bin's stroboscopic period is 2 pi / n (the Hermite
    interpolant is exact to ~1e-12 of P for 600-s samples), and the angle columns are folded."""
    n = 2 * math.pi / (11.3674 * 3600.0)
    t = np.arange(0.0, 30 * DAY_S + 1, 600.0)
    r = 1189.0
    tb = {"t_s": t, "rx_m": r * np.cos(n * t), "ry_m": r * np.sin(n * t), "rz_m": 0 * t,
          "vx_m_s": -r * n * np.sin(n * t), "vy_m_s": r * n * np.cos(n * t), "vz_m_s": 0 * t,
          "libration_rad": np.full(t.size, math.pi - 0.2), "roll_rad": np.full(t.size, -math.pi + 0.05),
          "pitch_rad": np.full(t.size, 0.01), "e": np.full(t.size, 0.02), "energy_excess_J": np.ones(t.size)}
    eb = H.EpochBins(H.bin_edges(10 * DAY_S, 30 * DAY_S))
    for s in range(0, t.size, 500):  # chunked like the run driver
        eb.add({k: v[s:s + 500] for k, v in tb.items()})
    out = eb.finish()
    P = np.array(out["period_s"])
    full = np.diff(out["edges_s"]) > 6 * DAY_S
    assert np.allclose(P[full], 2 * math.pi / n, rtol=1e-10)
    assert np.allclose(out["lib_max"], 0.2) and np.allclose(out["roll_max"], 0.05)
    assert sum(out["count"]) == t.size


def test_epoch_bins_ignore_samples_outside_their_edges():
    """Bins [1 d, 3 d): samples before and after are not reduced (not folded into the edge bins)."""
    t = np.arange(0.0, 5 * DAY_S + 1, 600.0)
    lib = np.where((t >= DAY_S) & (t <= 3 * DAY_S), 0.1, 0.5)
    tb = {k: np.zeros(t.size) for k in H.EpochBins.KEEP}
    tb.update({"t_s": t, "libration_rad": lib})
    eb = H.EpochBins(np.array([DAY_S, 2 * DAY_S, 3 * DAY_S]))
    eb.add(tb)
    out = eb.finish()
    assert np.allclose(out["lib_max"], 0.1)
    assert sum(out["count"]) == np.count_nonzero((t >= DAY_S) & (t <= 3 * DAY_S))


def test_studies_from_the_cli(tmp_path):
    out = tmp_path / "st"
    rc = study_main(["hera-forecast", "--members", "20", "--years", "0.04", "--survey-days", "14",
                     "--workers", "1", "--out", str(out), "--quiet"])
    assert rc == 0
    f = json.loads((out / "hera-forecast" / "forecast.json").read_text())
    assert f["done"] == 28 and f["failed"] == 0
    assert (out / "hera-forecast" / "hera_libration_vs_qk.png").stat().st_size > 10_000
    # 2 weeks after the impact nothing has damped much unless Q_B/k_B is tiny: e stays near the
    # impact's ~0.03 for Q_B/k_B > 1e4 (e-folding time of years)
    hi = [r for r in f["members_table"] if r["qk_B"] > 1e4 and not r["control"]]
    assert all(0.01 < r["e_arrival"] < 0.05 for r in hi)
    obs = tmp_path / "obs.toml"
    obs.write_text('[[observation]]\nepoch = "2022-10-11T12:00:00Z"\nlibration_deg = 20.0\n'
                   'libration_sigma_deg = 5.0\n', encoding="utf-8")
    rc = study_main(["hera-constraint", "--observations", str(obs), "--forecast", str(out / "hera-forecast"),
                     "--out", str(out), "--quiet"])
    assert rc == 0
    c = json.loads((out / "hera-constraint" / "constraint.json").read_text())
    lo, hi_ = c["log10_qk_B_intervals"]["0.9"]
    assert 1.0 <= lo < hi_ <= 6.0
    bad = tmp_path / "late.toml"
    bad.write_text('[[observation]]\nepoch = "2030-01-01"\nlibration_deg = 1.0\nlibration_sigma_deg = 1.0\n',
                   encoding="utf-8")
    assert study_main(["hera-constraint", "--observations", str(bad), "--forecast", str(out / "hera-forecast"),
                       "--out", str(out), "--quiet"]) == 2  # outside the forecast: clear error, exit 2
