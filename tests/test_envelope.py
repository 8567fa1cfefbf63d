"""fidelity.envelope: the shared windowed min/max/mean reducer.

Checked against an independent direct numpy computation on the same samples, against the analytic
envelope of a known signal, and for chunking invariance (bit-identical under any cut points).
"""

import math

import numpy as np
import pytest

from fidelity.envelope import (
    ENVELOPE_BASE_COLUMNS,
    EnvelopeReducer,
    concat_envelopes,
    envelope_column_names,
    envelope_of,
    read_envelope,
    write_envelope_atomic,
)


def _direct(t, v, w, t0=0.0, k_cap=None):
    """Independent reference: group by window index with a boolean mask per window (numpy)."""
    k = np.floor((t - t0) / w).astype(np.int64)
    if k_cap is not None:
        k = np.minimum(k, k_cap)
    rows = []
    for kk in np.unique(k):
        m = k == kk
        rows.append((kk, m.sum(), v[m].min(), v[m].max(), v[m].mean()))
    return rows


def test_envelope_matches_direct_numpy():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 1000.0, 20000))
    v = rng.normal(size=t.size)
    env = envelope_of(t, {"x": v}, 37.0, columns=("x",))
    ref = _direct(t, v, 37.0)
    assert env["t_start_s"].size == len(ref)
    for i, (kk, n, mn, mx, mean) in enumerate(ref):
        assert env["t_start_s"][i] == kk * 37.0 and env["t_end_s"][i] == (kk + 1) * 37.0
        assert env["n_samples"][i] == n
        # min/max are exact; the mean differs only by summation order (sequential vs numpy's
        # pairwise sum): a few ulp of the sum of ~700 O(1) values -> 1e-12 relative is generous
        assert env["x_min"][i] == mn and env["x_max"][i] == mx
        assert env["x_mean"][i] == pytest.approx(mean, rel=1e-12, abs=1e-14)
    assert set(env) == set(envelope_column_names(("x",)))


def test_envelope_of_known_signal():
    """x = A sin(2 pi t / P) sampled densely: per window of an integer number of periods the min and
    max are -A and +A to the sampling resolution, the mean is 0 to the quadrature error."""
    A, P = 2.5, 10.0
    dt = 0.01
    t = np.arange(0, 400000) * dt  # 4000 s = 400 periods
    x = A * np.sin(2 * np.pi * t / P)
    env = envelope_of(t, {"x": x}, 5 * P, columns=("x",))
    assert env["t_start_s"].size == 80
    # max |sin| error at a sample spacing of dt: 1 - cos(pi dt / P) ~ (pi dt/P)^2/2 = 5e-6
    assert np.all(np.abs(env["x_max"] - A) < A * 1e-5)
    assert np.all(np.abs(env["x_min"] + A) < A * 1e-5)
    # rectangle rule over whole periods of a sine is exact up to round-off (sum of ~5000 terms)
    assert np.all(np.abs(env["x_mean"]) < 1e-10)
    assert np.all(env["n_samples"] == 5000)


def test_chunking_invariance_bit_identical():
    rng = np.random.default_rng(7)
    t = np.sort(rng.uniform(0.0, 500.0, 6000))
    cols = {c: rng.normal(size=t.size) * (i + 1) for i, c in enumerate(ENVELOPE_BASE_COLUMNS)}
    whole = envelope_of(t, cols, 13.0, t_end_s=500.0)
    cuts = [0, 1, 2, 700, 701, 3333, 5999, 6000]  # includes cuts inside windows and empty-ish chunks
    r = EnvelopeReducer(13.0, 0.0, t_end_s=500.0)
    parts = []
    for i, j in zip(cuts[:-1], cuts[1:]):
        parts.append(r.update(t[i:j], {c: a[i:j] for c, a in cols.items()}))
        # snapshot/restore between chunks (what a resumed run does) must not change anything
        r = EnvelopeReducer.from_state(r.get_state())
    parts.append(r.finish())
    chunked = concat_envelopes(parts)
    assert set(chunked) == set(whole)
    for c in whole:
        np.testing.assert_array_equal(chunked[c], whole[c])


def test_last_window_closed_at_run_end_and_empty_windows_skipped():
    t = np.arange(0.0, 100.0 + 1e-9, 10.0)  # 0..100, run end 100 = 5 windows of 20
    x = t.copy()
    env = envelope_of(t, {"x": x}, 20.0, columns=("x",), t_end_s=100.0)
    assert env["t_start_s"].tolist() == [0, 20, 40, 60, 80]
    assert env["t_end_s"][-1] == 100.0 and env["x_max"][-1] == 100.0 and env["n_samples"][-1] == 3
    # without t_end_s the end sample is a window of its own
    env2 = envelope_of(t, {"x": x}, 20.0, columns=("x",))
    assert env2["t_start_s"].tolist() == [0, 20, 40, 60, 80, 100]
    # a gap longer than a window yields no row for the empty windows
    env3 = envelope_of(np.array([0.0, 1.0, 95.0]), {"x": np.array([1.0, 2.0, 3.0])}, 20.0, columns=("x",))
    assert env3["t_start_s"].tolist() == [0.0, 80.0] and env3["x_mean"].tolist() == [1.5, 3.0]


def test_nan_propagates_and_bad_input_rejected():
    env = envelope_of(np.array([0.0, 1.0, 2.0]), {"x": np.array([1.0, np.nan, 0.0])}, 10.0, columns=("x",))
    assert math.isnan(env["x_min"][0]) and math.isnan(env["x_max"][0]) and math.isnan(env["x_mean"][0])
    r = EnvelopeReducer(10.0, columns=("x",))
    r.update(np.array([5.0]), {"x": np.array([1.0])})
    with pytest.raises(ValueError, match="non-decreasing"):
        r.update(np.array([4.0]), {"x": np.array([1.0])})
    with pytest.raises(KeyError, match="missing"):
        r.update(np.array([6.0]), {"y": np.array([1.0])})
    with pytest.raises(ValueError, match="> 0"):
        EnvelopeReducer(0.0)
    with pytest.raises(ValueError, match="before the origin"):
        EnvelopeReducer(1.0, 10.0, ("x",)).update(np.array([5.0]), {"x": np.array([0.0])})


def test_envelope_parquet_roundtrip(tmp_path):
    t = np.linspace(0.0, 100.0, 101)
    cols = {c: np.cos(t + i) for i, c in enumerate(ENVELOPE_BASE_COLUMNS)}
    env = envelope_of(t, cols, 7.0, t_end_s=100.0)
    p = write_envelope_atomic(tmp_path / "envelope.parquet", env, window_s=7.0)
    back, meta = read_envelope(p)
    assert meta["window_s"] == 7.0 and meta["columns"] == list(ENVELOPE_BASE_COLUMNS)
    for c in env:
        np.testing.assert_array_equal(back[c], env[c])
    assert not list(tmp_path.glob(".*tmp"))
