"""Streaming sample path of fidelity.run (issue 9): parts -> timeseries.parquet / envelope.parquet /
summary statistics in one pass, memory independent of the run length, ``run.output`` modes."""

import json
import math
import tracemalloc

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import fidelity.output as fo
import fidelity.run as fr
from fidelity.cli import main
from fidelity.config import load_scenario
from fidelity.envelope import ENVELOPE_BASE_COLUMNS, envelope_of, read_envelope
from fidelity.output import COLUMNS, consolidate_parts, list_parts, read_parquet, write_parquet_atomic
from fidelity.run import RunStopped, resume_run, run_scenario
from fidelity.units import DAY_S

# 3 days at a 15-min cadence in chunks of 16 samples: 289 samples, 19 chunks
SHORT = {"run.days": 3.0, "run.output_cadence_s": 900.0, "run.chunk_samples": 16, "run.envelope_window_s": 0.5 * DAY_S}


def short(**extra):
    return load_scenario("didymos-stable").with_overrides({**SHORT, **extra})


@pytest.fixture
def small_parts(monkeypatch):
    """Parts of >= 40 rows, so a short run has several part files of several chunks each."""
    monkeypatch.setattr(fr, "PART_ROWS", 40)


def test_streamed_outputs_equal_in_memory_run(tmp_path, small_parts):
    """timeseries.parquet (streamed from several parts) equals, row for row, the in-memory run's table
    (np.concatenate of the chunk tables, the pre-streaming consolidation); the summary statistics
    equal the one-shot numpy computation on the whole table."""
    sc = short()
    mem = run_scenario(sc)                       # in memory: chunks concatenated
    disk = run_scenario(sc, out_dir=tmp_path / "r")
    parts = list_parts(tmp_path / "r")
    assert len(parts) >= 4                       # the consolidation really streamed several parts
    ts = read_parquet(tmp_path / "r" / "timeseries.parquet")
    assert pq.ParquetFile(tmp_path / "r" / "timeseries.parquet").num_row_groups == len(parts)
    for c in COLUMNS:
        assert np.array_equal(ts[c], mem.table[c]), c
        assert np.array_equal(disk.table[c], mem.table[c]), c   # the lazy view reads the same
    # the old consolidation: all parts concatenated
    old = fo.concat_tables(read_parquet(p) for p in parts)
    for c in COLUMNS:
        assert np.array_equal(ts[c], old[c]), c
    # conservation: exactly the one-shot numpy definitions (maxima are exact under chunking)
    T = mem.table
    E = T["energy_total_J"]
    H = np.column_stack([T["Hx"], T["Hy"], T["Hz"]])
    dH = np.linalg.norm(H - H[0], axis=1)
    c = disk.summary["conservation"]
    assert c["max_rel_energy_error"] == np.max(np.abs(E - E[0])) / abs(E[0])
    assert c["max_rel_H_error"] == np.max(dH) / np.linalg.norm(H[0])
    assert c["final_rel_H_change"] == dH[-1] / np.linalg.norm(H[0])
    assert c == {k: v for k, v in mem.summary["conservation"].items()}
    # tidal work: trapezoid of the per-sample tidal power, computed here sample by sample
    from mutual_potential.kernels.tides import tidal_power

    def to_n(b, w, k):
        q0, q = T[f"q{b}_w"][k], np.array([T[f"q{b}_{x}"][k] for x in "xyz"])
        v = np.array([T[f"{w}_{x}"][k] for x in "xyz"])
        qv = np.cross(q, v)
        return v + 2 * q0 * qv + 2 * np.cross(q, qv)

    t = T["t_s"]
    tide_p = fr.build_setup(sc, "simple")[1].tide_p
    P = np.array([tidal_power(np.array([T["rx_m"][k], T["ry_m"][k], T["rz_m"][k]]),
                              np.array([T["vx_m_s"][k], T["vy_m_s"][k], T["vz_m_s"][k]]),
                              to_n("A", "wA", k), to_n("B", "wB", k), tide_p) for k in range(t.size)])
    W = float(np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(t)))
    # only the order of the summation differs (per part vs whole): round-off ~ n eps |W|
    assert c["tidal_bookkeeping"]["tidal_work_J"] == pytest.approx(W, rel=1e-12)
    # final metrics: libration max over the last year (here the whole 3-d run) and the last a, e
    f = disk.summary["final"]
    assert f["libration_amplitude_rad"] == np.max(np.abs(T["libration_rad"]))
    assert f["a_m"] == T["a_m"][-1] and f["e"] == T["e"][-1] and f["t_end_s"] == t[-1]


def test_envelope_file_matches_direct_numpy_and_survives_resume(tmp_path, small_parts):
    sc = short()
    full = run_scenario(sc, out_dir=tmp_path / "full")
    env, meta = read_envelope(tmp_path / "full" / "envelope.parquet")
    assert meta["window_s"] == 0.5 * DAY_S
    T = full.table
    t = T["t_s"]
    # direct numpy: window k = floor(t / W), the end sample (t = 3 d = 6 W) joins the last window
    k = np.minimum(np.floor(t / (0.5 * DAY_S)).astype(int), 5)
    assert env["t_start_s"].size == 6 and env["t_end_s"][-1] == 3 * DAY_S
    for kk in range(6):
        m = k == kk
        assert env["n_samples"][kk] == m.sum()
        for c in ENVELOPE_BASE_COLUMNS:
            assert env[f"{c}_min"][kk] == T[c][m].min() and env[f"{c}_max"][kk] == T[c][m].max()
            # mean: sequential vs pairwise summation of <= 49 samples -> a few ulp
            assert env[f"{c}_mean"][kk] == pytest.approx(T[c][m].mean(), rel=1e-13, abs=1e-300)

    def stop(info):
        if info.index == 6:
            raise RunStopped("test")

    cut = run_scenario(sc, out_dir=tmp_path / "cut", callback=stop)
    assert cut.status == "stopped"
    part_env = read_envelope(tmp_path / "cut" / "envelope.parquet")[0]
    assert part_env["t_start_s"].size < 6       # the samples so far, reduced
    res = resume_run(tmp_path / "cut")
    assert res.ok
    env2 = read_envelope(tmp_path / "cut" / "envelope.parquet")[0]
    for c in env:
        assert np.array_equal(env[c], env2[c]), c


def test_consolidation_never_materialises_the_table(tmp_path, monkeypatch):
    """60 synthetic parts of 10 000 rows (197 MB of columns): consolidating them must hold about one
    part at a time. numpy allocations are traced by tracemalloc (peak over the whole call); Arrow's
    buffers are counted by its memory pool at every part. Bound: 4 parts (one being read, one being
    written, slack for temporaries), 13 MB, against 197 MB for the whole table."""
    rng = np.random.default_rng(0)
    n, n_parts = 10_000, 60
    for i in range(n_parts):
        tb = {c: rng.normal(size=n) for c in COLUMNS}
        tb["t_s"] = np.arange(i * n, (i + 1) * n, dtype=float)
        write_parquet_atomic(fo.part_path(tmp_path, i), tb, **fo.PART_WRITE_OPTIONS)
    part_bytes = n * len(COLUMNS) * 8

    def forbidden(*a, **k):
        raise AssertionError("consolidation concatenated tables")

    monkeypatch.setattr(fo, "concat_tables", forbidden)
    arrow_now = []
    rows = [0]

    def sink(tb):
        rows[0] += tb["t_s"].size
        arrow_now.append(pa.total_allocated_bytes())

    tracemalloc.start()
    try:
        n_rows = consolidate_parts(tmp_path, sinks=(sink,))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert n_rows == rows[0] == n * n_parts
    assert peak < 4 * part_bytes, f"numpy peak {peak / 1e6:.1f} MB"
    assert max(arrow_now) < 4 * part_bytes, f"arrow {max(arrow_now) / 1e6:.1f} MB"
    t = pq.read_table(tmp_path / "timeseries.parquet", columns=["t_s"]).column("t_s").to_numpy()
    assert np.array_equal(t, np.arange(n * n_parts, dtype=float))


def test_envelope_only_output(tmp_path, small_parts):
    both = run_scenario(short(), out_dir=tmp_path / "both")
    env_only = run_scenario(short(**{"run.output": "envelope"}), out_dir=tmp_path / "env")
    d = tmp_path / "env"
    assert not (d / "timeseries.parquet").exists() and (d / "envelope.parquet").is_file()
    assert not list_parts(d)                     # parts of a completed envelope-only run are removed
    assert len(env_only.table["t_s"]) == 0 and env_only.summary["files"]["timeseries"] is None
    a, b = read_envelope(tmp_path / "both" / "envelope.parquet")[0], read_envelope(d / "envelope.parquet")[0]
    for c in a:
        assert np.array_equal(a[c], b[c]), c
    for k in ("max_rel_energy_error", "max_rel_H_error", "max_energy_error_over_free"):
        assert env_only.summary["conservation"][k] == both.summary["conservation"][k]
    assert env_only.summary["run"]["n_samples"] == 289
    # resuming the finished run changes nothing (its parts are gone; the files are the result)
    again = resume_run(d)
    assert again.ok and again.summary["run"]["n_samples"] == 289
    # timeseries only: no envelope file
    ts_only = run_scenario(short(**{"run.output": "timeseries"}), out_dir=tmp_path / "ts")
    assert (tmp_path / "ts" / "timeseries.parquet").is_file() and not (tmp_path / "ts" / "envelope.parquet").exists()
    assert ts_only.envelope is not None  # still computed for the caller (cheap)


def test_bad_output_mode_rejected_before_work(tmp_path, capsys):
    rc = main(["run", "didymos-stable", "--days", "1", "--set", 'run.output="envelop"', "--out", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "run.output" in err and "envelope" in err
    assert not (tmp_path / "x").exists()
    rc = main(["run", "didymos-stable", "--days", "1", "--set", "run.envelope_window_s=0"])
    assert rc == 2 and "run.envelope_window_s" in capsys.readouterr().err


def test_envelope_of_in_memory_run_matches_reducer():
    r = run_scenario(short())
    ref = envelope_of(r.table["t_s"], r.table, 0.5 * DAY_S, t_end_s=3 * DAY_S)
    for c in ref:
        assert np.array_equal(ref[c], r.envelope[c]), c


def test_printed_summary_names_the_primary_shape(tmp_path, capsys):
    """`fidelity run` prints which primary shape it used (issue 9 item 7)."""
    rc = main(["run", "didymos-stable", "--days", "0.05", "--set", 'primary.shape="sphere"',
               "--set", "primary.radius_m=390"])
    assert rc == 0
    assert "primary shape : sphere R = 390.00 m" in capsys.readouterr().out
    rc = main(["run", "didymos-stable", "--days", "0.05", "--model", "hifi", "--order", "2",
               "--set", "run.output_cadence_s=3600"])
    assert rc == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("primary shape")][0]
    # mesh = "default": the radar shape if found, else the generated polyhedron; either is named
    assert "polyhedron, " in line and ("radar shape" in line or "generated Didymos-like" in line)


def test_describe_primary_shape_generated_default():
    from fidelity.setup import describe_primary_shape

    summ = {"scenario": {"inputs": {"primary": {"shape": "polyhedron", "mesh": "default"}}},
            "resolved": {"primary": {"kind": "sphere", "radius_eq_m": 390.0, "mesh": None},
                         "primary_shape_source": "didymos_like_primary(radius_eq=390.0, n_vertices=1000)",
                         "primary_approximation": {"replaced_kind": "polyhedron",
                                                   "mesh": "didymos_like_primary(radius_eq=390.0)"}}}
    txt = describe_primary_shape(summ)
    assert txt.startswith("sphere R = 390.00 m, replacing the polyhedron generated Didymos-like polyhedron")
    assert 'mesh = "default"' in txt and "not found" in txt


def test_failing_timeseries_writer_falls_back_to_the_parts(tmp_path, small_parts, monkeypatch):
    """An I/O error of the streaming timeseries writer (e.g. disk full) stops the run with the error,
    and every sample written to the parts so far still ends up in timeseries.parquet (consolidated)."""
    calls = [0]
    orig = fo.TimeseriesWriter.write

    def flaky(self, tb):
        calls[0] += 1
        if calls[0] == 3:
            raise OSError(28, "No space left on device (test)")
        return orig(self, tb)

    monkeypatch.setattr(fo.TimeseriesWriter, "write", flaky)
    with pytest.raises(OSError, match="No space left"):
        run_scenario(short(), out_dir=tmp_path / "r")
    d = tmp_path / "r"
    s = json.loads((d / "summary.json").read_text())
    assert s["status"] == "stopped" and "No space left" in s["stop_reason"]
    parts = fo.concat_tables(read_parquet(p) for p in list_parts(d))
    ts = read_parquet(d / "timeseries.parquet")
    assert ts["t_s"].size == parts["t_s"].size == s["run"]["n_samples"] > 0
    assert np.array_equal(ts["energy_total_J"], parts["energy_total_J"])
    assert not list(d.glob(".timeseries.parquet.*.tmp"))
    monkeypatch.setattr(fo.TimeseriesWriter, "write", orig)
    res = resume_run(d)                          # and the run can be finished
    assert res.ok and res.summary["run"]["n_samples"] == 289
