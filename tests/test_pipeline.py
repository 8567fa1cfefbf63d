"""The background integration of a run (fidelity.pipeline): same samples bit for bit, the chunk
iterator on its own thread, errors and stops on the calling thread, no thread left behind."""

import threading
import time

import numpy as np
import pytest

import fidelity.run as fr
from fidelity.config import load_scenario
from fidelity.pipeline import depth_for, enabled, prefetch
from fidelity.sinks import RunStopped

# 3 days at a 15-min cadence in chunks of 16 samples: 289 samples, 19 chunks (many queue hand-overs)
SHORT = {"run.days": 3.0, "run.output_cadence_s": 900.0, "run.chunk_samples": 16}


def _alive():
    return [t for t in threading.enumerate() if t.name == "fidelity-integrate"]


def test_prefetch_yields_in_order_from_another_thread():
    main = threading.get_ident()
    made_on = []

    def gen():
        for k in range(50):
            made_on.append(threading.get_ident())
            yield k

    assert list(prefetch(gen(), depth=3)) == list(range(50))
    assert made_on and all(t != main for t in made_on)   # produced on the background thread
    assert not _alive()


def test_prefetch_stays_at_most_depth_ahead():
    """With a consumer that does not read, the producer makes at most depth + 1 items (depth in the
    queue, one blocked in put): bounded memory whatever the run length."""
    made = []

    def gen():
        for k in range(1000):
            made.append(k)
            yield k

    it = prefetch(gen(), depth=4)
    assert next(it) == 0
    time.sleep(0.5)                      # plenty of time for an unbounded producer to run far ahead
    assert len(made) <= 1 + 4 + 1        # the one consumed, 4 queued, 1 waiting to be queued
    it.close()
    assert not _alive()


def test_producer_exception_reaches_the_consumer_with_its_traceback():
    def gen():
        yield 1
        yield 2
        raise ValueError("integrator exploded at item 3")

    got = []
    with pytest.raises(ValueError, match="exploded") as ei:
        for x in prefetch(gen(), depth=2):
            got.append(x)
    assert got == [1, 2]
    assert any(fr.f_code.co_name == "gen" for fr, _ in __import__("traceback").walk_tb(ei.value.__traceback__))
    assert not _alive()


def test_closing_early_stops_and_closes_the_source_on_its_thread():
    closed = []

    def gen():
        try:
            for k in range(10_000):
                yield k
        finally:
            closed.append(threading.get_ident())

    it = prefetch(gen(), depth=2)
    assert [next(it) for _ in range(3)] == [0, 1, 2]
    it.close()
    assert closed and closed[0] != threading.get_ident()
    assert not _alive()


def test_depth_bounds_and_switch(monkeypatch):
    assert depth_for(2048, 43) == 65   # 64 MiB / (2048 rows x (43 + 20) float64 columns)
    assert depth_for(10 ** 9, 43) == 2 and depth_for(1, 1) == 256
    monkeypatch.setenv("FIDELITY_PIPELINE", "0")
    assert not enabled()
    monkeypatch.setenv("FIDELITY_PIPELINE", "1")
    assert enabled()
    with pytest.raises(ValueError):
        next(prefetch(iter(()), depth=0))


@pytest.mark.parametrize("model,days", [("simple", 3.0), ("hifi", 0.5)])
def test_run_with_and_without_pipeline_is_bit_identical(tmp_path, monkeypatch, model, days):
    """Every column of timeseries.parquet (the last sample included) is the same bits whether
    the chunks are integrated on the calling thread or ahead of the sinks on a second thread."""
    sc = load_scenario("didymos-post-dart").with_overrides({**SHORT, "run.days": days})
    out = {}
    for flag in ("0", "1"):
        monkeypatch.setenv("FIDELITY_PIPELINE", flag)
        res = fr.run_scenario(sc, model, out_dir=tmp_path / f"p{flag}")
        out[flag] = res.table
    ta, tb = out["0"], out["1"]
    assert set(ta) == set(tb) and np.asarray(ta["t_s"]).size == int(days * 96) + 1
    for c in ta:
        assert np.array_equal(np.asarray(ta[c]), np.asarray(tb[c]), equal_nan=True), c
    assert not _alive()


def test_stop_from_a_callback_keeps_the_checkpoint_of_the_last_chunk_the_sinks_saw(tmp_path):
    """The producer has integrated chunks beyond the stop; they are discarded: the checkpoint and
    the summary are those of the chunk the callback stopped at, and resuming continues from it to
    the same samples as an uninterrupted run."""
    sc = load_scenario("didymos-post-dart").with_overrides(SHORT)
    seen = []

    def stop_at_5(info):
        seen.append(info.index)
        if info.index == 5:
            raise RunStopped("enough")

    res = fr.run_scenario(sc, "simple", out_dir=tmp_path / "stopped", callback=stop_at_5)
    assert res.status == "stopped" and seen[-1] == 5
    assert res.table["t_s"].size == 6 * 16
    assert not _alive()
    full = fr.run_scenario(sc, "simple")
    resumed = fr.resume_run(tmp_path / "stopped")
    assert np.array_equal(resumed.table["t_s"], full.table["t_s"])
    for c in ("yaw_rad", "a_m", "energy_total_J"):
        assert np.array_equal(resumed.table[c], full.table[c]), c
