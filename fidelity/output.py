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
import os
from pathlib import Path
from collections.abc import Mapping as _MappingABC
from typing import Any, Iterator, Mapping

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from fidelity.io_util import atomic_path, read_json, write_pieces  # noqa: F401  (read_json: re-exported)
from mutual_potential.columns import Column, catalogue as _catalogue, columns_with_effects


__all__ = [
    "COLUMNS",
    "COLUMN_DOCS",
    "columns_for",
    "extra_columns",
    "schema_for",
    "table_from_samples",
    "empty_table",
    "concat_tables",
    "write_parquet_atomic",
    "encode_parquet",
    "read_parquet",
    "ParquetColumns",
    "read_json",
    "part_path",
    "list_parts",
    "consolidate_parts",
    "decode_parquet",
    "iter_parts",
    "TimeseriesWriter",
    "EncodedTable",
    "PART_WRITE_OPTIONS",
    "TIMESERIES_WRITE_OPTIONS",
    "encode_value",
    "decode_value",
    "encode_integrator_state",
    "decode_integrator_state",
    "conservation_errors",
]

#: Column -> (unit, meaning), from the one catalogue (mutual_potential.columns: also the frame and
#: the viewer series). Order = column order of the Parquet file (DESIGN.md Output contract). The
#: built-in set; a run with an effect registered from outside has one more column per such effect
#: (:func:`columns_for`).
COLUMN_DOCS: dict[str, tuple[str, str]] = {c.name: (c.unit, c.description) for c in _catalogue()}
COLUMNS: tuple[str, ...] = tuple(COLUMN_DOCS)

Columns = tuple  # of mutual_potential.columns.Column, in file order


def columns_for(model=None) -> Columns:
    """The output columns of a run of ``model``: the catalogue, then one power column per effect of
    the model registered from outside the package (``Effect.power_column``, unit W, frame "-",
    ``Effect.power_description``; mutual_potential.effects.register_effect), in chain order.
    ``model=None``: the effects registered now. With the built-in effects only this is the
    catalogue (:data:`COLUMNS`)."""
    if model is None:
        from mutual_potential.effects import registered_effects

        return columns_with_effects(registered_effects())
    es = getattr(model, "effects", None)
    return columns_with_effects(es.effects if es is not None else ())


def extra_columns(columns: Columns) -> list[dict]:
    """The columns of ``columns`` beyond the catalogue as ``{"column", "effect"}`` records (run.json:
    a resumed run must have the same; empty for a run with the built-in effects only)."""
    base = set(COLUMNS)
    return [{"column": c.name, "effect": c.source} for c in columns if c.name not in base]


def _names(columns: Columns | None) -> tuple[str, ...]:
    return COLUMNS if columns is None else tuple(c.name for c in columns)


def schema_for(columns: Columns | None = None) -> pa.Schema:
    """Parquet schema of ``columns`` (default the catalogue): float64 fields with their unit and
    description as field metadata."""
    cols = _catalogue() if columns is None else columns
    return pa.schema([pa.field(c.name, pa.float64(), metadata={"unit": c.unit, "description": c.description})
                      for c in cols],
                     metadata={"units": "SI", "contract": "fidelity output contract (DESIGN.md)"})


def _schema() -> pa.Schema:
    return schema_for(None)


def table_from_samples(model, t: np.ndarray, Y: np.ndarray, columns: Columns | None = None) -> dict[str, np.ndarray]:
    """Output columns for samples ``t`` (k,) [s] and states ``Y`` (k, 20) of ``model``.

    Uses ``model.diagnostics(t, Y)`` (the shared diagnostics kernel and every effect's power) for
    every column but ``t_s``; ``columns`` default :func:`columns_for` ``(model)``.
    """
    names = _names(columns_for(model) if columns is None else columns)
    t = np.asarray(t, dtype=np.float64)
    if t.size == 0:
        return empty_table(names)
    diag = model.diagnostics(t, np.asarray(Y, dtype=np.float64))
    out = {"t_s": t}
    for c in names[1:]:
        if c not in diag:
            raise KeyError(f"model '{model.name}' diagnostics lack output column '{c}'")
        out[c] = np.asarray(diag[c], dtype=np.float64)
    return out


def empty_table(names=COLUMNS) -> dict[str, np.ndarray]:
    """A table with every column (``names``, default :data:`COLUMNS`) and no rows."""
    return {c: np.empty(0) for c in names}


def concat_tables(tables, names=None) -> dict[str, np.ndarray]:
    """Row-wise concatenation of column dicts (columns ``names``: default those of the first
    table, :data:`COLUMNS` if there is none)."""
    tables = list(tables)
    if not tables:
        return empty_table(COLUMNS if names is None else names)
    return {c: np.concatenate([tb[c] for tb in tables]) for c in (tuple(tables[0]) if names is None else names)}


#: Parquet writer options: float columns BYTE_STREAM_SPLIT-encoded (a standard Parquet encoding that
#: groups the bytes of each float by significance) then snappy-compressed: 217 B/row against 328
#: uncompressed and 274 with snappy alone, for the same CPU time as writing uncompressed (measured on
#: a 600-s-cadence run, process CPU time; README "Benchmarks"). Dictionary encoding of float columns
#: (pyarrow's default) costs ~10x the write time and gains nothing on these columns.
#: timeseries.parquet has min/max statistics of ``t_s`` only (readers can skip row groups by time).
TIMESERIES_WRITE_OPTIONS = {"compression": "snappy", "use_dictionary": False, "use_byte_stream_split": True,
                            "write_statistics": ["t_s"]}
#: Parts are encoded with the timeseries options: their encoded row groups are copied into
#: timeseries.parquet as they are (fidelity.pqcat), so every sample is encoded once.
PART_WRITE_OPTIONS = TIMESERIES_WRITE_OPTIONS


def _arrow_table(table: Mapping[str, np.ndarray], columns: Columns | None = None) -> pa.Table:
    return pa.Table.from_arrays([pa.array(np.asarray(table[c], dtype=np.float64)) for c in _names(columns)],
                                schema=schema_for(columns))


class EncodedTable(dict):
    """A column dict together with its encoding as a complete Parquet file (``parquet``: bytes-like,
    written with ``parquet_options``, schema of ``columns``, default the catalogue):
    :func:`write_parquet_atomic` and :class:`TimeseriesWriter` write those bytes instead of encoding
    the columns again (every sample is encoded once)."""

    def __init__(self, table: Mapping[str, np.ndarray], columns: Columns | None = None, **options):
        super().__init__(table)
        self.parquet_options = dict(options or TIMESERIES_WRITE_OPTIONS)
        self.parquet = encode_parquet(table, columns, **self.parquet_options)


def _encoding_of(table, options: Mapping) -> Any:
    """The Parquet bytes of an :class:`EncodedTable` if they were written with ``options`` (or no
    options asked for), else None."""
    enc = getattr(table, "parquet", None)
    if enc is not None and (not options or dict(options) == table.parquet_options):
        return enc
    return None


def encode_parquet(table: Mapping[str, np.ndarray], columns: Columns | None = None, **options) -> "pa.Buffer":
    """The bytes of a complete Parquet file of a column dict (in memory; schema of ``columns``,
    default the catalogue; ``options`` for ``pyarrow.parquet.write_table``, default
    :data:`TIMESERIES_WRITE_OPTIONS`)."""
    sink = pa.BufferOutputStream()
    pq.write_table(_arrow_table(table, columns), sink, **(options or TIMESERIES_WRITE_OPTIONS))
    return sink.getvalue()


def write_parquet_atomic(path: str | os.PathLike, table: Mapping[str, np.ndarray], columns: Columns | None = None,
                         **options) -> Path:
    """Write a column dict as Parquet via a temporary file and ``os.replace``.

    Schema of ``columns`` (default the catalogue); ``options`` go to ``pyarrow.parquet.write_table`` (default :data:`TIMESERIES_WRITE_OPTIONS`); an
    :class:`EncodedTable` encoded with these options is written as its bytes.
    """
    enc = _encoding_of(table, options)
    with atomic_path(path) as tmp:
        if enc is not None:
            with open(tmp, "wb") as fh:
                write_pieces(fh, enc)
        else:
            pq.write_table(_arrow_table(table, columns), tmp, **(options or TIMESERIES_WRITE_OPTIONS))
    return Path(path)


class TimeseriesWriter:
    """Streaming, atomic writer of ``timeseries.parquet``: one row group per :meth:`write` call.

    Each table is encoded as a Parquet file in memory (an :class:`EncodedTable`, e.g. a part the
    run just wrote, is not encoded again) and its row group is appended to a temporary file in the
    target's directory (fidelity.pqcat: encoded bytes copied, offsets of the merged footer
    shifted); :meth:`close` writes the footer and renames the file onto ``path`` (``os.replace``),
    :meth:`abort` deletes it, so ``path`` is either the previous complete file or the new complete
    one. Memory: one row group, never the whole run. Also a context manager (aborts on an
    exception). ``columns``: the schema (default the catalogue; the run's :func:`columns_for`).
    """

    def __init__(self, path: str | os.PathLike, columns: Columns | None = None, **options):
        from fidelity.pqcat import ParquetConcatWriter

        self.path = Path(path)
        self.columns = columns
        self.options = dict(options or TIMESERIES_WRITE_OPTIONS)
        self._w = ParquetConcatWriter(self.path)
        self.tmp = self._w.tmp
        self.n_rows = 0

    def write(self, table: Mapping[str, np.ndarray]) -> None:
        n = int(np.asarray(table["t_s"]).size)
        if n:
            self.write_encoded(_encoding_of(table, self.options) or encode_parquet(table, self.columns, **self.options), n)

    def write_encoded(self, data, n_rows: int) -> None:
        """Append the row groups of ``data``, a complete encoded Parquet file of ``n_rows`` rows of
        this schema (e.g. a part file's bytes)."""
        self._w.append(data)
        self.n_rows += int(n_rows)

    def close(self) -> Path:
        if self.n_rows == 0:   # no samples: a valid file with the schema and no rows
            self._w.append(encode_parquet(empty_table(_names(self.columns)), self.columns, **self.options))
        return self._w.close()

    def abort(self) -> None:
        self._w.abort()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


class ParquetColumns(_MappingABC):
    """Read-only column mapping of a Parquet file: a column is read when first accessed (then cached).

    ``RunResult.table`` of a run with an output directory, so a 10^7-sample run is not loaded unless
    the caller asks for its columns (``res.table["e"]`` reads only ``e``)."""

    def __init__(self, path: Path):
        import pyarrow.parquet as pq

        self.path = Path(path)
        self._names = tuple(pq.read_schema(self.path).names)
        self._cache: dict[str, np.ndarray] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self._cache:
            if key not in self._names:
                raise KeyError(key)
            import pyarrow.parquet as pq

            self._cache[key] = pq.read_table(self.path, columns=[key]).column(key).to_numpy()
        return self._cache[key]

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def read_parquet(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a time-series Parquet file into a column dict of float64 arrays."""
    tb = pq.read_table(path)
    return {c: tb.column(c).to_numpy() for c in tb.column_names}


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


def consolidate_parts(out_dir: str | os.PathLike, n_parts: int | None = None, sinks=(), columns: Columns | None = None) -> int:
    """Assemble ``DIR/timeseries.parquet`` from the part files (all, or the first ``n_parts`` in chunk
    order) atomically, one row group per part, and return the number of rows.

    The parts' encoded row groups are copied as they are (:class:`TimeseriesWriter`,
    fidelity.pqcat: nothing is decoded or re-encoded for the file). Each part is decoded once only
    when ``sinks`` are given, and its table passed to every ``sink(table)`` (e.g. the summary
    statistics and the envelope reducer); one part is in memory at a time. ``columns``: the run's
    (:func:`columns_for`; the schema of the file when there is no part).
    """
    parts = list_parts(out_dir)
    if n_parts is not None:
        parts = parts[:n_parts]
    with TimeseriesWriter(Path(out_dir) / "timeseries.parquet", columns) as w:
        for p in parts:
            data = p.read_bytes()
            tb = decode_parquet(data) if sinks else None
            w.write_encoded(data, pq.read_metadata(pa.BufferReader(data)).num_rows if tb is None else tb["t_s"].size)
            for sink in sinks:
                sink(tb)
    return w.n_rows


def decode_parquet(data) -> dict[str, np.ndarray]:
    """Column dict (float64 arrays) of an encoded Parquet file held in memory."""
    tb = pq.read_table(pa.BufferReader(data))
    return {c: tb.column(c).to_numpy() for c in tb.column_names}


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
