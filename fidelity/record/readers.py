"""Readers of MCAP and .rrd recordings (tests, CLI); they also read ``.partial`` files."""

from __future__ import annotations

import json
import math
import os
import warnings

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from .columns import RecordError


def _iter_mcap(path, topic: str | None):
    """Yield (schema, channel, message) in file order; tolerate a missing summary/footer.

    The non-seeking reader needs no summary section. A file left by a hard kill
    (``.partial``) ends after its last flushed chunk; reaching end-of-file there is the end
    of the data, not an error (a record cut in half by the kill is dropped).
    """
    from mcap.exceptions import EndOfFile
    from mcap.reader import NonSeekingReader

    with open(path, "rb") as f:
        it = NonSeekingReader(f).iter_messages(topics=None if topic is None else [topic],
                                               log_time_order=False)
        while True:
            try:
                item = next(it)
            except (StopIteration, EndOfFile):
                return
            yield item


def read_mcap_table(path: str | os.PathLike, topic: str) -> dict[str, np.ndarray]:
    """Read a flat JSON or protobuf topic (``/<model>/state``, ``/diff/state``) into columns.

    Also reads ``.partial`` files. Returns a dict with every message field as a float64 array
    (JSON ``null`` -> NaN) plus
    ``log_time_ns`` and ``publish_time_ns`` (int64), in file order. Raises RecordError if the
    topic is absent or has another encoding.
    """
    fields: dict[str, list] = {}
    log_t: list[int] = []
    pub_t: list[int] = []
    found = False
    decode = None
    for schema, channel, message in _iter_mcap(path, topic):
        found = True
        if channel.message_encoding == "json":
            d = json.loads(message.data)
        elif channel.message_encoding == "protobuf" and schema is not None:
            if decode is None:
                try:
                    from mcap_protobuf.decoder import DecoderFactory
                except ImportError as exc:  # test/extra dependency
                    raise RecordError("reading protobuf topics needs mcap-protobuf-support") \
                        from exc
                decode = DecoderFactory().decoder_for("protobuf", schema)
            msg = decode(message.data)
            d = {f.name: getattr(msg, f.name) for f in msg.DESCRIPTOR.fields}
        else:
            raise RecordError(f"topic {topic!r} is {channel.message_encoding!r}, not json or "
                              f"protobuf")
        if not fields:
            fields = {k: [] for k in d}
        if d.keys() != fields.keys():
            raise RecordError(f"topic {topic!r}: message fields change between messages")
        for k, v in d.items():
            fields[k].append(math.nan if v is None else v)
        log_t.append(message.log_time)
        pub_t.append(message.publish_time)
    if not found:
        raise RecordError(f"topic {topic!r} not found in {str(path)!r}")
    out = {k: np.asarray(v, dtype=np.float64) for k, v in fields.items()}
    out["log_time_ns"] = np.asarray(log_t, dtype=np.int64)
    out["publish_time_ns"] = np.asarray(pub_t, dtype=np.int64)
    return out


def read_mcap_metadata(path: str | os.PathLike) -> dict[str, dict[str, str]]:
    """All MCAP Metadata records of a file: ``{name: {key: value}}`` (``.partial`` too)."""
    from mcap.exceptions import EndOfFile
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader

    out: dict[str, dict[str, str]] = {}
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Metadata):
                    out[rec.name] = dict(rec.metadata)
        except EndOfFile:
            pass
    return out


def read_rrd_scalars(path: str | os.PathLike,
                     entity_glob: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read scalar series from an ``.rrd`` file with rerun's own reader.

    Parameters
    ----------
    path : path-like
        ``.rrd`` file (complete, or a ``.partial`` file without footer).
    entity_glob : str
        Rerun content expression, e.g. ``"/hifi/euler/**"`` or ``"/diff/energy/free"``.

    Returns
    -------
    dict entity_path -> (t_s, values): ``sim_time`` in seconds (from int64 ns) and the
    float64 values, sorted by time. Entities without a ``Scalars`` column are skipped.
    """
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        # Footer-less (.partial) files fall back to a whole-file scan with a warning.
        warnings.simplefilter("ignore")
        chunks = RrdReader(path).stream().filter(content=entity_glob,
                                                 has_timeline="sim_time").to_chunks()
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for ch in chunks:
        rb = ch.to_record_batch()
        if "Scalars:scalars" not in rb.schema.names or "sim_time" not in rb.schema.names:
            continue
        ns = rb.column("sim_time").cast(pa.int64()).to_numpy(zero_copy_only=False)
        col = rb.column("Scalars:scalars")
        lens = pc.list_value_length(col).to_numpy(zero_copy_only=False)
        if not np.all(lens == 1):
            raise RecordError(f"entity {ch.entity_path}: expected one scalar per row")
        vals = pc.list_flatten(col).to_numpy(zero_copy_only=False).astype(np.float64)
        parts.setdefault(ch.entity_path, []).append((ns, vals))
    out = {}
    for ent, lst in parts.items():
        ns = np.concatenate([p[0] for p in lst])
        v = np.concatenate([p[1] for p in lst])
        order = np.argsort(ns, kind="stable")
        out[ent] = (ns[order] / 1e9, v[order])
    return out

