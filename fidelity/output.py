"""Output contract: time-series columns, crash-safe Parquet/JSON writing, checkpoints.

``DIR/timeseries.parquet``: one row per output sample, SI, columns :data:`COLUMNS` (all float64;
units and meaning in :data:`COLUMN_DOCS`, also stored as Parquet field metadata and documented in
README.md). ``DIR/summary.json``: resolved inputs and run statistics (see ``fidelity.run``).
While a run is going, ``DIR/parts/part-NNNNNN.parquet`` (one per chunk) and ``DIR/checkpoint.json``
are written; every write goes to a temporary name in the same directory followed by
``os.replace`` (atomic on POSIX), so a killed run never leaves a truncated file behind.

Checkpoints store every float as ``float.hex`` so that a resumed run restarts from bit-identical
numbers (DESIGN.md "Integration API").
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from fidelity.io_util import temporary_sibling
from mutual_potential.columns import catalogue as _catalogue

__all__ = [
    "COLUMNS",
    "COLUMN_DOCS",
    "table_from_samples",
    "empty_table",
    "concat_tables",
    "write_parquet_atomic",
    "read_parquet",
    "write_json_atomic",
    "read_json",
    "part_path",
    "list_parts",
    "consolidate_parts",
    "iter_parts",
    "TimeseriesWriter",
    "PART_WRITE_OPTIONS",
    "TIMESERIES_WRITE_OPTIONS",
    "encode_value",
    "decode_value",
    "encode_integrator_state",
    "decode_integrator_state",
    "conservation_errors",
]

#: Column -> (unit, meaning), from the one catalogue (mutual_potential.columns: also the frame and
#: the viewer series). Order = column order of the Parquet file (DESIGN.md Output contract).
COLUMN_DOCS: dict[str, tuple[str, str]] = {c.name: (c.unit, c.description) for c in _catalogue()}
COLUMNS: tuple[str, ...] = tuple(COLUMN_DOCS)


def _schema() -> pa.Schema:
    return pa.schema([pa.field(c, pa.float64(), metadata={"unit": u, "description": d})
                      for c, (u, d) in COLUMN_DOCS.items()],
                     metadata={"units": "SI", "contract": "fidelity output contract (DESIGN.md)"})


def table_from_samples(model, t: np.ndarray, Y: np.ndarray) -> dict[str, np.ndarray]:
    """Output columns for samples ``t`` (k,) [s] and states ``Y`` (k, 20) of ``model``.

    Uses ``model.diagnostics(t, Y)`` (the shared diagnostics kernel) for every column but ``t_s``.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.size == 0:
        return empty_table()
    diag = model.diagnostics(t, np.asarray(Y, dtype=np.float64))
    out = {"t_s": t}
    for c in COLUMNS[1:]:
        if c not in diag:
            raise KeyError(f"model '{model.name}' diagnostics lack output column '{c}'")
        out[c] = np.asarray(diag[c], dtype=np.float64)
    return out


def empty_table() -> dict[str, np.ndarray]:
    """A table with every column and no rows."""
    return {c: np.empty(0) for c in COLUMNS}


def concat_tables(tables) -> dict[str, np.ndarray]:
    """Row-wise concatenation of column dicts."""
    tables = list(tables)
    if not tables:
        return empty_table()
    return {c: np.concatenate([tb[c] for tb in tables]) for c in COLUMNS}


#: A fresh temporary file next to the target, with plain-open permissions (the one implementation,
#: fidelity.io_util.temporary_sibling).
_tmp_name = temporary_sibling


#: Parquet writer options: float columns BYTE_STREAM_SPLIT-encoded (a standard Parquet encoding that
#: groups the bytes of each float by significance) then snappy-compressed: 217 B/row against 328
#: uncompressed and 274 with snappy alone, for the same CPU time as writing uncompressed (measured on
#: a 600-s-cadence run, process CPU time; README "Benchmarks"). Dictionary encoding of float columns
#: (pyarrow's default) costs ~10x the write time and gains nothing on these columns. Parts carry no
#: statistics (temporary, read back only by a resume); timeseries.parquet has min/max statistics of
#: ``t_s`` only (readers can skip row groups by time).
PART_WRITE_OPTIONS = {"compression": "snappy", "use_dictionary": False, "use_byte_stream_split": True,
                      "write_statistics": False}
TIMESERIES_WRITE_OPTIONS = {"compression": "snappy", "use_dictionary": False, "use_byte_stream_split": True,
                            "write_statistics": ["t_s"]}


def _arrow_table(table: Mapping[str, np.ndarray]) -> pa.Table:
    return pa.Table.from_arrays([pa.array(np.asarray(table[c], dtype=np.float64)) for c in COLUMNS],
                                schema=_schema())


def write_parquet_atomic(path: str | os.PathLike, table: Mapping[str, np.ndarray], **options) -> Path:
    """Write a column dict as Parquet via a temporary file and ``os.replace``.

    ``options`` go to ``pyarrow.parquet.write_table`` (default :data:`TIMESERIES_WRITE_OPTIONS`).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrow = _arrow_table(table)
    tmp = _tmp_name(path)
    try:
        pq.write_table(arrow, tmp, **(options or TIMESERIES_WRITE_OPTIONS))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


class TimeseriesWriter:
    """Streaming, atomic writer of ``timeseries.parquet``: one row group per :meth:`write` call.

    Rows go to a temporary file in the target's directory (``pyarrow.parquet.ParquetWriter``);
    :meth:`close` finishes the file and renames it onto ``path`` (``os.replace``), :meth:`abort`
    deletes it, so ``path`` is either the previous complete file or the new complete one. Memory:
    one row group (the table passed to :meth:`write`), never the whole run. Also a context
    manager (aborts on an exception).
    """

    def __init__(self, path: str | os.PathLike, **options):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = _tmp_name(self.path)
        self.n_rows = 0
        self._w = pq.ParquetWriter(self.tmp, _schema(), **(options or TIMESERIES_WRITE_OPTIONS))

    def write(self, table: Mapping[str, np.ndarray]) -> None:
        n = int(np.asarray(table["t_s"]).size)
        if n:
            self._w.write_table(_arrow_table(table))
            self.n_rows += n

    def close(self) -> Path:
        self._w.close()
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        try:
            self._w.close()
        finally:
            if self.tmp.exists():
                self.tmp.unlink()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


def read_parquet(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a time-series Parquet file into a column dict of float64 arrays."""
    tb = pq.read_table(path)
    return {c: tb.column(c).to_numpy() for c in tb.column_names}


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """Write JSON (indented) via a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    try:
        with open(tmp, "w") as fh:
            json.dump(obj, fh, indent=2, sort_keys=False, default=_json_default)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def read_json(path: str | os.PathLike) -> Any:
    with open(path) as fh:
        return json.load(fh)


def part_path(out_dir: str | os.PathLike, index: int) -> Path:
    """``DIR/parts/part-NNNNNN.parquet`` of chunk ``index``."""
    return Path(out_dir) / "parts" / f"part-{index:06d}.parquet"


def list_parts(out_dir: str | os.PathLike) -> list[Path]:
    """Existing part files in chunk order."""
    d = Path(out_dir) / "parts"
    if not d.is_dir():
        return []
    return sorted(p for p in d.glob("part-*.parquet"))


def iter_parts(parts) -> "Iterator[dict[str, np.ndarray]]":
    """Read part files one at a time (column dicts), in the given order."""
    for p in parts:
        yield read_parquet(p)


def consolidate_parts(out_dir: str | os.PathLike, n_parts: int | None = None, sinks=()) -> int:
    """Stream the part files (all, or the first ``n_parts`` in chunk order) into
    ``DIR/timeseries.parquet`` (atomically, one row group per part) and return the number of rows.

    Only one part is in memory at a time; each part table is also passed to every ``sink(table)``
    (e.g. the summary statistics and the envelope reducer), so one read of the parts serves all.
    """
    parts = list_parts(out_dir)
    if n_parts is not None:
        parts = parts[:n_parts]
    with TimeseriesWriter(Path(out_dir) / "timeseries.parquet") as w:
        for tb in iter_parts(parts):
            w.write(tb)
            for sink in sinks:
                sink(tb)
    return w.n_rows


# ------------------------------------------------------------------------ exact serialisation


def encode_value(v: Any) -> Any:
    """JSON-safe, bit-exact encoding: floats as ``float.hex``, arrays as dtype/shape/flat data."""
    if isinstance(v, (bool, np.bool_)):
        return {"bool": bool(v)}
    if isinstance(v, (int, np.integer)):
        return {"int": int(v)}
    if isinstance(v, (float, np.floating)):
        return {"float": float(v).hex()}
    if isinstance(v, np.ndarray):
        if v.dtype.kind == "f":
            data = [float(x).hex() for x in v.ravel()]
        elif v.dtype.kind in "iub":
            data = [int(x) for x in v.ravel()]
        else:
            raise TypeError(f"cannot encode array of dtype {v.dtype}")
        return {"array": data, "dtype": v.dtype.str, "shape": list(v.shape)}
    if v is None:
        return {"none": True}
    if isinstance(v, str):
        return {"str": v}
    if isinstance(v, (list, tuple)):
        return {"list": [encode_value(x) for x in v]}
    raise TypeError(f"cannot encode {type(v).__name__}")


def decode_value(d: Mapping) -> Any:
    """Inverse of :func:`encode_value`."""
    if "bool" in d:
        return bool(d["bool"])
    if "int" in d:
        return int(d["int"])
    if "float" in d:
        return float.fromhex(d["float"])
    if "array" in d:
        dt = np.dtype(d["dtype"])
        if dt.kind == "f":
            flat = np.array([float.fromhex(x) for x in d["array"]], dtype=dt)
        else:
            flat = np.array(d["array"], dtype=dt)
        return flat.reshape(d["shape"])
    if "none" in d:
        return None
    if "str" in d:
        return d["str"]
    if "list" in d:
        return [decode_value(x) for x in d["list"]]
    raise ValueError(f"cannot decode {d!r}")


def encode_integrator_state(state) -> dict:
    """Every field of an ``IntegratorState`` dataclass, bit-exact."""
    return {f.name: encode_value(getattr(state, f.name)) for f in dataclasses.fields(state)}


def decode_integrator_state(d: Mapping, cls):
    """Rebuild an ``IntegratorState`` (class ``cls``) from :func:`encode_integrator_state` output."""
    names = {f.name for f in dataclasses.fields(cls)}
    missing = names - set(d)
    if missing:
        raise ValueError(f"checkpoint lacks integrator-state fields {sorted(missing)}")
    return cls(**{k: decode_value(v) for k, v in d.items() if k in names})


# ------------------------------------------------------------------------ conservation


def conservation_errors(table: Mapping[str, np.ndarray], reduced_mass: float | None = None) -> dict[str, float | None]:
    """Energy and angular-momentum errors over the samples (E = energy_total_J, H = (Hx, Hy, Hz)).

    Two normalisations are reported, because the primary's spin dominates the totals (for Didymos
    E_total ~ 125 |E_free| and |H| ~ 25 |H_orb|) and would hide an error of the orbit and secondary:

    * ``max_rel_energy_error`` = max |E - E0| / |E0| and ``max_rel_H_error`` = max |H - H0| / |H0|
      (relative to the totals, as the paper states its 5e-7 criterion, note §G);
    * ``max_energy_error_over_free`` = max |E - E0| / |E_free(0)| (E_free = orbit + secondary, note §E.9)
      and, when ``reduced_mass`` [kg] is given, ``max_H_error_over_orbital`` = max |H - H0| / (m |R0 x V0|).

    With dissipation on these measure the dissipated fraction plus integration error (H stays
    conserved by construction of the tidal torques, note §B.4; E does not).
    """
    from fidelity.runstats import RunStats  # the one implementation (streaming; here in one update)

    st = RunStats(reduced_mass)
    st.update_drift(table)
    return st.conservation()
