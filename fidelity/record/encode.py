"""Byte encoders of the MCAP messages: compiled JSON-row and protobuf assemblers, schemas.

No I/O here; :mod:`fidelity.record.mcap_sink` logs the bytes."""

from __future__ import annotations

import json
import sys
from typing import Any, Mapping, Sequence

import numba
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from .columns import RecordError, _unit_of, column_info


@numba.njit(cache=True)
def _assemble_rows(data, offs, keys, koffs, tail):
    """Concatenate per-row ``key_j + value_j`` byte strings, then ``tail``.

    data: uint8 bytes of all value strings; offs: (ncol, n+1) int64 absolute offsets into data;
    keys: uint8 bytes of all keys; koffs: (ncol+1,) int64. Returns (buffer, row offsets).
    """
    ncol = offs.shape[0]
    n = offs.shape[1] - 1
    total = n * ((koffs[ncol] - koffs[0]) + tail.size)
    for j in range(ncol):
        total += offs[j, n] - offs[j, 0]
    buf = np.empty(total, dtype=np.uint8)
    rows = np.empty(n + 1, dtype=np.int64)
    p = 0
    for i in range(n):
        rows[i] = p
        for j in range(ncol):
            for k in range(koffs[j], koffs[j + 1]):
                buf[p] = keys[k]
                p += 1
            for k in range(offs[j, i], offs[j, i + 1]):
                buf[p] = data[k]
                p += 1
        for k in range(tail.size):
            buf[p] = tail[k]
            p += 1
    rows[n] = p
    return buf, rows


@numba.njit(cache=True)
def _put_varint(buf, p, v):
    while v >= 128:
        buf[p] = (v & 127) | 128
        v >>= 7
        p += 1
    buf[p] = v
    return p + 1


@numba.njit(cache=True)
def _put_fixed64(buf, p, tag, bits):
    buf[p] = tag
    p += 1
    for s in range(8):
        buf[p] = (bits >> (8 * s)) & 255
        p += 1
    return p


@numba.njit(cache=True)
def _put_bytes(buf, p, tag, data):
    """Length-delimited field ``tag`` holding the bytes ``data`` (uint8, < 128 of them)."""
    buf[p] = tag
    buf[p + 1] = data.size
    p += 2
    for k in range(data.size):
        buf[p] = data[k]
        p += 1
    return p


@numba.njit(cache=True)
def _put_doubles(buf, p, tag, vals, bits):
    """Sub-message field ``tag`` of doubles 1..len(vals) as fixed64 (``bits``: their int64 views),
    zero values omitted; the length byte is filled in after the fields."""
    buf[p] = tag
    lp = p + 1
    p += 2
    for c in range(vals.size):
        if vals[c] != 0.0:
            p = _put_fixed64(buf, p, (c + 1) * 8 + 1, bits[c])
    buf[lp] = p - lp - 1
    return p


@numba.njit(cache=True)
def _encode_frame_transforms(ns, tr, trbits, qr, qrbits, parent, child):
    """Protobuf wire bytes of ``foxglove.FrameTransform`` for every row.

    Field numbers from foxglove's FileDescriptorSet: 1 timestamp{1 seconds, 2 nanos},
    2 parent_frame_id, 3 child_frame_id, 4 translation{1 x, 2 y, 3 z},
    5 rotation{1 x, 2 y, 3 z, 4 w}; doubles are wire type 1 (fixed64), zero values omitted
    (proto3 default, matching foxglove-sdk's own encoder), sub-messages always present.
    ns: (n,) int64 >= 0; tr: (n,3) float64 [m]; qr: (n,4) float64 xyzw; *bits: int64 views.
    """
    n = ns.size
    per = 2 + 16 + 2 + parent.size + 2 + child.size + 2 + 27 + 2 + 36
    buf = np.empty(n * per, dtype=np.uint8)
    rows = np.empty(n + 1, dtype=np.int64)
    p = 0
    for i in range(n):
        rows[i] = p
        sec = ns[i] // 1000000000
        nsec = ns[i] - sec * 1000000000
        buf[p] = 0x0A
        lp = p + 1
        p += 2
        if sec != 0:
            buf[p] = 0x08
            p = _put_varint(buf, p + 1, sec)
        if nsec != 0:
            buf[p] = 0x10
            p = _put_varint(buf, p + 1, nsec)
        buf[lp] = p - lp - 1
        p = _put_bytes(buf, p, 0x12, parent)
        p = _put_bytes(buf, p, 0x1A, child)
        p = _put_doubles(buf, p, 0x22, tr[i], trbits[i])
        p = _put_doubles(buf, p, 0x2A, qr[i], qrbits[i])
    rows[n] = p
    return buf, rows


def _float_strings(a: np.ndarray) -> pa.Array:
    """Shortest round-trip decimal strings of float64 values; non-finite -> ``null``.

    Arrow's float -> string cast produces the shortest representation that parses back to
    the same double (e.g. ``0.1``, ``1e+22``, ``5e-324``), all valid JSON numbers.
    """
    arr = pa.array(a, type=pa.float64())
    s = pc.cast(arr, pa.string())
    if not np.all(np.isfinite(a)):
        s = pc.if_else(pc.is_finite(arr), s, pa.scalar("null"))
    negzero = (a == 0.0) & np.signbit(a)
    if negzero.any():  # "-0" would decode as the integer 0 in Python; keep the sign
        s = pc.if_else(pa.array(negzero), pa.scalar("-0.0"), s)
    return s


def _json_rows(names: Sequence[str], t: np.ndarray, cols: Mapping[str, np.ndarray]) -> list[bytes]:
    """One compact JSON object per row: ``{"t_s":..,"name":..,...}`` (values exact)."""
    strings = [_float_strings(t)] + [_float_strings(cols[k]) for k in names]
    n = t.size
    datas, offs = [], np.empty((len(strings), n + 1), dtype=np.int64)
    base = 0
    for j, s in enumerate(strings):
        s = s.combine_chunks() if isinstance(s, pa.ChunkedArray) else s
        bufs = s.buffers()
        o = np.frombuffer(bufs[1], dtype=np.int32)[s.offset: s.offset + n + 1].astype(np.int64)
        d = np.frombuffer(bufs[2], dtype=np.uint8)[o[0]: o[-1]] if bufs[2] is not None \
            else np.empty(0, np.uint8)
        offs[j] = o - o[0] + base
        base += d.size
        datas.append(d)
    data = np.concatenate(datas)
    keyb = ['{"t_s":'] + [f',"{k}":' for k in names]
    enc = [k.encode() for k in keyb]
    keys = np.frombuffer(b"".join(enc), dtype=np.uint8)
    koffs = np.concatenate([[0], np.cumsum([len(e) for e in enc])]).astype(np.int64)
    buf, rows = _assemble_rows(data, offs, keys, koffs, np.frombuffer(b"}", dtype=np.uint8))
    return _split(buf, rows)


def _split(buf: np.ndarray, rows: np.ndarray) -> list[bytes]:
    b = buf[: rows[-1]].tobytes()
    r = rows.tolist()
    return [b[r[i]: r[i + 1]] for i in range(len(r) - 1)]


def _pb_key(field: int) -> bytes:
    """Protobuf tag of a fixed64 (double) field as varint bytes."""
    v, out = (field << 3) | 1, bytearray()
    while v >= 128:
        out.append((v & 127) | 128)
        v >>= 7
    out.append(v)
    return bytes(out)


def _pb_len(field: int, payload: bytes) -> bytes:
    """Length-delimited protobuf field (wire type 2)."""
    v, n = len(payload), bytearray()
    while v >= 128:
        n.append((v & 127) | 128)
        v >>= 7
    n.append(v)
    tag = bytearray()
    v = (field << 3) | 2
    while v >= 128:
        tag.append((v & 127) | 128)
        v >>= 7
    tag.append(v)
    return bytes(tag) + bytes(n) + payload


def _pb_varint_field(field: int, value: int) -> bytes:
    out = bytearray([(field << 3) | 0])
    while value >= 128:
        out.append((value & 127) | 128)
        value >>= 7
    out.append(value)
    return bytes(out)


def _proto_schema(message: str, names: Sequence[str]) -> bytes:
    """FileDescriptorSet (google/protobuf/descriptor.proto field numbers) of the message
    ``fidelity.<message>`` with ``double t_s = 1`` and ``double <names[i]> = i + 2``.

    FileDescriptorSet.file = 1; FileDescriptorProto: name = 1, package = 2, message_type = 4,
    syntax = 12; DescriptorProto: name = 1, field = 2; FieldDescriptorProto: name = 1,
    number = 3, label = 4 (1 = optional), type = 5 (1 = double), json_name = 10.
    """
    fields = b"".join(
        _pb_len(2, _pb_len(1, k.encode()) + _pb_varint_field(3, i + 1)
                + _pb_varint_field(4, 1) + _pb_varint_field(5, 1) + _pb_len(10, k.encode()))
        for i, k in enumerate(["t_s", *names]))
    desc = _pb_len(1, message.encode()) + fields
    fdp = (_pb_len(1, f"fidelity/{message}.proto".encode()) + _pb_len(2, b"fidelity")
           + _pb_len(4, desc) + _pb_len(12, b"proto3"))
    return _pb_len(1, fdp)


def _proto_rows(names: Sequence[str], t: np.ndarray, cols: Mapping[str, np.ndarray]) -> list[bytes]:
    """Protobuf messages of :func:`_proto_schema` with every field present (fixed layout).

    Each double is written as tag + 8 little-endian bytes (wire type 1) copied bit-for-bit,
    so values (NaN included) are exact; explicit zeros are valid proto3 input.
    """
    if sys.byteorder != "little":  # pragma: no cover - all supported platforms are LE
        raise RecordError("protobuf state encoding needs a little-endian machine")
    arrays = [t, *(cols[k] for k in names)]
    keys = [_pb_key(i + 1) for i in range(len(arrays))]
    width = sum(len(k) + 8 for k in keys)
    n = t.size
    out = np.empty((n, width), dtype=np.uint8)
    p = 0
    for k, a in zip(keys, arrays):
        out[:, p: p + len(k)] = np.frombuffer(k, dtype=np.uint8)
        p += len(k)
        out[:, p: p + 8] = np.ascontiguousarray(a, dtype="<f8").view(np.uint8).reshape(n, 8)
        p += 8
    b = out.tobytes()
    return [b[i * width: (i + 1) * width] for i in range(n)]


def _time_ns(t: np.ndarray) -> np.ndarray:
    return np.rint(t * 1e9).astype(np.int64)


def _json_schema(title: str, names: Sequence[str], diff: bool) -> bytes:
    """JSON schema of a state/difference message; ``null`` stands for a non-finite value."""
    typ: Any = ["number", "null"]
    props: dict[str, Any] = {"t_s": {"type": "number", "description": "simulation time [s]"}}
    for k in names:
        info = column_info(k, derived=False)   # derived fields are described by their name (as before)
        desc = info.description if info is not None else k
        if diff:
            desc = f"difference of {desc} between models (caller's sign convention)"
        props[k] = {"type": typ, "description": f"{desc} [{_unit_of(k)}]"}
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
              "type": "object", "properties": props, "required": ["t_s", *names],
              "additionalProperties": False}
    return json.dumps(schema, sort_keys=False).encode()
