"""Readers of MCAP and .rrd recordings (tests, CLI); they also read ``.partial`` files."""

from __future__ import annotations

import json
import math
import os
import warnings
from typing import Any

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
    float64 values, sorted by time: shape (n,) for one series, (n, k) for k series per row (the
    envelopes' min, max). Entities without a ``Scalars`` column are skipped.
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
        if lens.size == 0 or not np.all(lens == lens[0]):
            raise RecordError(f"entity {ch.entity_path}: expected the same number of scalars per row")
        vals = pc.list_flatten(col).to_numpy(zero_copy_only=False).astype(np.float64)
        if lens[0] > 1:
            vals = vals.reshape(-1, int(lens[0]))
        parts.setdefault(ch.entity_path, []).append((ns, vals))
    out = {}
    for ent, lst in parts.items():
        ns = np.concatenate([p[0] for p in lst])
        v = np.concatenate([p[1] for p in lst])
        order = np.argsort(ns, kind="stable")
        out[ent] = (ns[order] / 1e9, v[order])
    return out



def read_rrd_blueprint(path: str | os.PathLike) -> dict:
    """The blueprint stored in an ``.rrd`` (or ``.rbl``) file, for checks of what a viewer opens.

    Returns ``{"views": {view_id: {"class": "TimeSeries" | "3D" | ..., "name", "origin",
    "contents": [entity query, ...], "view_range": None or (start_kind, start_s, end_kind, end_s),
    "aggregation": None or the default ``SeriesLines`` aggregation policy name ("MinMax", ...)}},
    "time_panel": {"timeline", "play_state" ("Paused" | "Playing" | "Following" | None)}}``.
    Kinds are Rerun's time-range boundary kinds ("Absolute", "CursorRelative", "Infinite").
    """
    import rerun as rr
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    stores = reader.blueprints()
    if not stores:
        raise RecordError(f"{str(path)!r} holds no blueprint")
    policies = {int(v.value): k for k, v in rr.components.AggregationPolicy.__members__.items()}
    play = {int(v.value): k for k, v in rr.blueprint.components.PlayState.__members__.items()} \
        if hasattr(rr.blueprint.components, "PlayState") else {}
    views: dict[str, dict] = {}
    panel: dict[str, Any] = {"timeline": None, "play_state": None}

    def first(rb, name):
        v = rb.column(name).to_pylist()[-1]
        return v[0] if isinstance(v, list) and v else v

    def boundary(u):
        s = u[0]
        names = {code: f.name for f, code in zip(u.type, u.type.type_codes)}
        return names[s.type_code], (None if s.value is None or not s.value.is_valid else s.value.as_py() / 1e9)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = reader.stream(store=stores[0]).to_chunks()
    for ch in chunks:
        rb = ch.to_record_batch()
        names = set(rb.schema.names)
        parts = ch.entity_path.strip("/").split("/")
        if parts[0] == "view" and len(parts) >= 2:
            v = views.setdefault(parts[1], {"class": None, "name": None, "origin": None, "contents": [],
                                            "view_range": None, "aggregation": None})
            if "ViewBlueprint:class_identifier" in names:
                v["class"] = first(rb, "ViewBlueprint:class_identifier")
                v["name"] = first(rb, "ViewBlueprint:display_name") if "ViewBlueprint:display_name" in names \
                    else None
                v["origin"] = first(rb, "ViewBlueprint:space_origin") \
                    if "ViewBlueprint:space_origin" in names else None
            if "ViewContents:query" in names:
                v["contents"] = list(rb.column("ViewContents:query").to_pylist()[-1])
            if "TimeAxis:view_range" in names:
                st = rb.column("TimeAxis:view_range").values
                if len(st):
                    (k0, s0), (k1, s1) = boundary(st.field("start")), boundary(st.field("end"))
                    v["view_range"] = (k0, s0, k1, s1)
            if "SeriesLines:aggregation_policy" in names:
                v["aggregation"] = policies.get(int(first(rb, "SeriesLines:aggregation_policy")))
        elif parts[0] == "time_panel":
            if "TimePanelBlueprint:timeline" in names:
                panel["timeline"] = first(rb, "TimePanelBlueprint:timeline")
            if "TimePanelBlueprint:play_state" in names:
                code = int(first(rb, "TimePanelBlueprint:play_state"))
                panel["play_state"] = play.get(code, code)
    return {"views": views, "time_panel": panel}
