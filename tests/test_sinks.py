"""The sink interface of a run (fidelity.sinks), the output-directory sink (fidelity.runfiles) and the
byte-level Parquet concatenation that encodes every sample once (fidelity.pqcat)."""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import fidelity.run as fr
from fidelity.config import load_scenario
from fidelity.output import COLUMNS, TimeseriesWriter, encode_parquet, read_parquet
from fidelity.pqcat import ParquetConcatWriter, ParquetFormatError, _read_value, _write_value, split_parquet
from fidelity.sinks import RunStopped

# 3 days at a 15-min cadence in chunks of 16 samples: 289 samples, 19 chunks
SHORT = {"run.days": 3.0, "run.output_cadence_s": 900.0, "run.chunk_samples": 16}


def _tables(sizes, seed=0):
    rng = np.random.default_rng(seed)
    out, t0 = [], 0.0
    for n in sizes:
        tb = {c: rng.normal(size=n) for c in COLUMNS}
        tb["t_s"] = t0 + np.arange(n, dtype=float)
        t0 += n
        out.append(tb)
    return out


def test_thrift_footer_round_trip_is_byte_exact():
    """Decoding and re-encoding a footer written by pyarrow gives the same bytes (every compact
    type the footer uses is kept: structs, lists, binary, i32/i64 varints, bools)."""
    data = encode_parquet(_tables([1000])[0]).to_pybytes()
    n = int.from_bytes(data[-8:-4], "little")
    raw = data[-8 - n:-8]
    tree, end = _read_value(raw, 0, 12)
    assert end == len(raw)
    out = bytearray()
    _write_value(tree, 12, out)
    assert bytes(out) == raw


def test_concatenated_file_equals_the_tables(tmp_path):
    """Row groups copied from separately encoded files read back (whole file, each row group, and
    with a time filter using the t_s statistics) exactly as the tables that were encoded."""
    tabs = _tables([5, 70_000, 1, 300])
    w = ParquetConcatWriter(tmp_path / "a.parquet")
    for tb in tabs:
        w.append(encode_parquet(tb).to_pybytes())
    w.close()
    f = pq.ParquetFile(tmp_path / "a.parquet")
    assert f.metadata.num_rows == sum(t["t_s"].size for t in tabs) and f.metadata.num_row_groups == len(tabs)
    whole = read_parquet(tmp_path / "a.parquet")
    for c in COLUMNS:
        assert np.array_equal(whole[c], np.concatenate([t[c] for t in tabs])), c
    for k, tb in enumerate(tabs):
        rg = f.read_row_group(k)
        assert np.array_equal(rg.column("e").to_numpy(), tb["e"])
        st = f.metadata.row_group(k).column(0).statistics   # t_s min/max of each row group
        assert st.min == tb["t_s"][0] and st.max == tb["t_s"][-1]
    # the same schema (units and descriptions) as a file written by pyarrow in one go
    assert f.schema_arrow.equals(pq.read_schema(_one_go(tmp_path, tabs)), check_metadata=True)
    sel = pq.read_table(tmp_path / "a.parquet", filters=[("t_s", ">=", 70_005.0)])
    assert sel.num_rows == 301


def _one_go(tmp_path, tabs):
    p = tmp_path / "b.parquet"
    with TimeseriesWriter(p) as w:
        for tb in tabs:
            w.write(tb)
    return p


def test_concat_refuses_other_schema_and_garbage(tmp_path):
    w = ParquetConcatWriter(tmp_path / "a.parquet")
    w.append(encode_parquet(_tables([10])[0]).to_pybytes())
    other = pa.table({"x": pa.array([1.0, 2.0])})
    buf = pa.BufferOutputStream()
    pq.write_table(other, buf)
    with pytest.raises(ParquetFormatError, match="different schemas"):
        w.append(buf.getvalue().to_pybytes())
    with pytest.raises(ParquetFormatError, match="not a Parquet file"):
        split_parquet(b"PAR1 not really")
    w.abort()
    assert not list(tmp_path.iterdir())   # nothing left behind


class _Log:
    def __init__(self, log, name, fail_at=None):
        self.log, self.name, self.fail_at = log, name, fail_at

    def open(self, info):
        self.log.append((self.name, "open", info.n_chunks))

    def write(self, chunk):
        self.log.append((self.name, "write", chunk.index))
        if chunk.index == self.fail_at:
            raise RunStopped("enough") if self.name == "stopper" else ValueError("boom")

    def close(self, end):
        self.log.append((self.name, "close", end.status))


def test_every_sink_sees_every_chunk_in_order_and_is_closed():
    sc = load_scenario("didymos-stable").with_overrides(SHORT)
    log = []
    res = fr.run_scenario(sc, sinks=[_Log(log, "a"), _Log(log, "b")])
    assert res.ok
    assert log[0] == ("a", "open", 19) and log[1] == ("b", "open", 19)
    writes = [(n, i) for n, k, i in log if k == "write"]
    assert writes == [(n, i) for i in range(19) for n in ("a", "b")]   # chunk order, sink order
    assert log[-2:] == [("a", "close", "completed"), ("b", "close", "completed")]
    assert res.table["t_s"].size == 289


def test_a_sink_stops_the_run_or_raises_after_closing_all(tmp_path):
    sc = load_scenario("didymos-stable").with_overrides(SHORT)
    log = []
    res = fr.run_scenario(sc, out_dir=tmp_path / "r", sinks=[_Log(log, "stopper", fail_at=3), _Log(log, "b")])
    assert res.status == "stopped" and res.summary["run"]["n_samples"] == 4 * 16   # chunks 0..3 kept on disk
    assert ("b", "close", "stopped") in log and ("b", "write", 3) not in log
    log.clear()
    with pytest.raises(ValueError, match="boom"):
        fr.run_scenario(sc, sinks=[_Log(log, "x", fail_at=2), _Log(log, "b")])
    assert log[-2:] == [("x", "close", "stopped"), ("b", "close", "stopped")]


def test_stopped_and_resumed_run_equals_the_in_memory_run(tmp_path, monkeypatch):
    """A run stopped half way and resumed holds in timeseries.parquet (its parts' encoded row
    groups, copied) exactly the in-memory run's samples, and the same conservation statistics."""
    monkeypatch.setattr(fr, "PART_ROWS", 40)
    sc = load_scenario("didymos-stable").with_overrides(SHORT)
    mem = fr.run_scenario(sc)

    def stop(info):
        if info.index == 9:
            raise RunStopped("half way")

    cut = fr.run_scenario(sc, out_dir=tmp_path / "r", callback=stop)
    assert cut.status == "stopped"
    res = fr.resume_run(tmp_path / "r")
    assert res.ok
    ts = read_parquet(tmp_path / "r" / "timeseries.parquet")
    for c in COLUMNS:
        assert np.array_equal(ts[c], mem.table[c]), c
    assert res.summary["conservation"]["max_rel_energy_error"] == mem.summary["conservation"]["max_rel_energy_error"]
