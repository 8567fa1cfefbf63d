"""Byte-level concatenation of Parquet files with one schema: every sample is encoded once.

A run writes each part (fidelity.run.PART_ROWS samples) as one Parquet file, the resumable log of
the run. ``timeseries.parquet`` holds the same samples, one row group per part. Encoding them
again (Arrow -> BYTE_STREAM_SPLIT -> snappy) would cost as much as the first write, so the
timeseries file is assembled from the parts' *encoded* bytes instead: a Parquet file is

    "PAR1" | column chunks of row group 0 | ... of row group k | footer | len(footer) (u32 LE) | "PAR1"

where the footer is the Thrift-compact-encoded ``FileMetaData`` (Apache Parquet format,
``parquet.thrift``). The column-chunk bytes (page headers and pages) hold no absolute file offsets,
so the row groups of several files can be copied one after the other unchanged; only the footer
changes: the row groups of every file, their byte offsets shifted by where their bytes now start,
their ``ordinal`` renumbered, ``num_rows`` summed, the schema and key-value metadata (the Arrow
schema with units and descriptions) of the first file. Nothing is decoded or re-encoded.

:class:`ParquetConcatWriter` does this incrementally (append one encoded file at a time, the footer
at :meth:`~ParquetConcatWriter.close`), to a temporary file renamed onto the target (atomic), so
the target is never a truncated file. The Thrift codec below is generic (every compact-protocol
type is decoded into a tree and written back byte for byte); it knows only the field ids of the
offsets it shifts.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

from fidelity.io_util import write_pieces

__all__ = ["ParquetConcatWriter", "split_parquet", "merge_footers", "ParquetFormatError"]

_MAGIC = b"PAR1"

# Thrift compact protocol type ids
_T_TRUE, _T_FALSE, _T_BYTE, _T_I16, _T_I32, _T_I64, _T_DOUBLE, _T_BINARY, _T_LIST, _T_SET, _T_MAP, _T_STRUCT = \
    1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12

# parquet.thrift field ids used here
_FMD_NUM_ROWS, _FMD_ROW_GROUPS = 3, 4                       # FileMetaData
_RG_COLUMNS, _RG_FILE_OFFSET, _RG_ORDINAL = 1, 5, 7          # RowGroup
_CC_FILE_OFFSET, _CC_META, _CC_OFFSET_INDEX, _CC_COLUMN_INDEX = 2, 3, 4, 6   # ColumnChunk
_CMD_OFFSETS = (9, 10, 11, 14)  # ColumnMetaData: data_page, index_page, dictionary_page, bloom_filter offsets


class ParquetFormatError(ValueError):
    """Bytes that are not a Parquet file this module can concatenate."""


# ------------------------------------------------------------------------ Thrift compact codec


def _read_varint(b: bytes, i: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        if i >= len(b):
            raise ParquetFormatError("truncated varint in the Parquet footer")
        c = b[i]
        i += 1
        result |= (c & 0x7F) << shift
        if not c & 0x80:
            return result, i
        shift += 7


def _write_varint(n: int, out: bytearray) -> None:
    while True:
        if n < 0x80:
            out.append(n)
            return
        out.append((n & 0x7F) | 0x80)
        n >>= 7


def _unzig(n: int) -> int:
    return (n >> 1) ^ -(n & 1)


def _zig(n: int) -> int:
    return (n << 1) ^ (n >> 63)


def _read_value(b: bytes, i: int, t: int):
    """One value of compact type ``t`` at ``b[i]``: (value, next index). Structs are lists of
    ``[field_id, type, value]``, lists/sets ``(elem_type, [values])``, maps
    ``(key_type, value_type, [(k, v)])``."""
    if t in (_T_TRUE, _T_FALSE):            # only inside lists/sets/maps: one byte
        return b[i] == 1, i + 1
    if t == _T_BYTE:
        return struct.unpack_from("<b", b, i)[0], i + 1
    if t in (_T_I16, _T_I32, _T_I64):
        v, i = _read_varint(b, i)
        return _unzig(v), i
    if t == _T_DOUBLE:
        return struct.unpack_from("<d", b, i)[0], i + 8
    if t == _T_BINARY:
        n, i = _read_varint(b, i)
        return bytes(b[i:i + n]), i + n
    if t in (_T_LIST, _T_SET):
        h = b[i]
        i += 1
        n, et = h >> 4, h & 0x0F
        if n == 15:
            n, i = _read_varint(b, i)
        vals = []
        for _ in range(n):
            v, i = _read_value(b, i, et)
            vals.append(v)
        return (et, vals), i
    if t == _T_MAP:
        n, i = _read_varint(b, i)
        if n == 0:
            return (0, 0, []), i
        kt, vt = b[i] >> 4, b[i] & 0x0F
        i += 1
        items = []
        for _ in range(n):
            k, i = _read_value(b, i, kt)
            v, i = _read_value(b, i, vt)
            items.append((k, v))
        return (kt, vt, items), i
    if t == _T_STRUCT:
        fields, last = [], 0
        while True:
            h = b[i]
            i += 1
            if h == 0:
                return fields, i
            ft, delta = h & 0x0F, h >> 4
            if delta:
                fid = last + delta
            else:
                v, i = _read_varint(b, i)
                fid = _unzig(v)
            if ft in (_T_TRUE, _T_FALSE):   # a struct's bool lives in its field header
                val = ft == _T_TRUE
            else:
                val, i = _read_value(b, i, ft)
            fields.append([fid, ft, val])
            last = fid
    raise ParquetFormatError(f"unknown Thrift compact type {t}")


def _write_value(v, t: int, out: bytearray) -> None:
    if t in (_T_TRUE, _T_FALSE):
        out.append(1 if v else 2)
    elif t == _T_BYTE:
        out += struct.pack("<b", v)
    elif t in (_T_I16, _T_I32, _T_I64):
        _write_varint(_zig(v), out)
    elif t == _T_DOUBLE:
        out += struct.pack("<d", v)
    elif t == _T_BINARY:
        _write_varint(len(v), out)
        out += v
    elif t in (_T_LIST, _T_SET):
        et, vals = v
        if len(vals) < 15:
            out.append((len(vals) << 4) | et)
        else:
            out.append(0xF0 | et)
            _write_varint(len(vals), out)
        for x in vals:
            _write_value(x, et, out)
    elif t == _T_MAP:
        kt, vt, items = v
        _write_varint(len(items), out)
        if items:
            out.append((kt << 4) | vt)
            for k, x in items:
                _write_value(k, kt, out)
                _write_value(x, vt, out)
    elif t == _T_STRUCT:
        last = 0
        for fid, ft, val in v:
            wt = (_T_TRUE if val else _T_FALSE) if ft in (_T_TRUE, _T_FALSE) else ft
            delta = fid - last
            if 0 < delta <= 15:
                out.append((delta << 4) | wt)
            else:
                out.append(wt)
                _write_varint(_zig(fid), out)
            if ft not in (_T_TRUE, _T_FALSE):
                _write_value(val, ft, out)
            last = fid
        out.append(0)
    else:
        raise ParquetFormatError(f"unknown Thrift compact type {t}")


def _field(fields: list, fid: int):
    for f in fields:
        if f[0] == fid:
            return f
    return None


# ------------------------------------------------------------------------ Parquet files


def split_parquet(data: bytes) -> tuple[memoryview, list]:
    """``(body, footer)`` of an encoded Parquet file: ``body`` = the bytes between the leading magic
    and the footer (column chunks, page indexes), ``footer`` = the decoded FileMetaData tree."""
    if len(data) < 12 or data[:4] != _MAGIC or data[-4:] != _MAGIC:
        raise ParquetFormatError("not a Parquet file (magic bytes missing)")
    n = struct.unpack_from("<I", data, len(data) - 8)[0]
    start = len(data) - 8 - n
    if start < 4:
        raise ParquetFormatError("Parquet footer length out of range")
    raw = bytes(memoryview(data)[start:len(data) - 8])   # indexing bytes is fast, a pyarrow Buffer is not
    footer, end = _read_value(raw, 0, _T_STRUCT)
    if end != len(raw):
        raise ParquetFormatError("Parquet footer does not end where its length says")
    return memoryview(data)[4:start], footer


def _shift_row_groups(footer: list, shift: int, first_ordinal: int) -> list:
    """The footer's row groups with every byte offset moved by ``shift`` and ordinals renumbered
    from ``first_ordinal`` (in place; returned)."""
    rgs = _field(footer, _FMD_ROW_GROUPS)
    groups = rgs[2][1] if rgs is not None else []
    for k, rg in enumerate(groups):
        for fid in (_RG_FILE_OFFSET,):
            f = _field(rg, fid)
            if f is not None:
                f[2] += shift
        f = _field(rg, _RG_ORDINAL)
        if f is not None:
            f[2] = first_ordinal + k
        for cc in _field(rg, _RG_COLUMNS)[2][1]:
            for fid in (_CC_FILE_OFFSET, _CC_OFFSET_INDEX, _CC_COLUMN_INDEX):
                f = _field(cc, fid)
                if f is not None and f[1] == _T_I64:
                    f[2] += shift
            meta = _field(cc, _CC_META)
            if meta is not None:
                for fid in _CMD_OFFSETS:
                    f = _field(meta[2], fid)
                    if f is not None:
                        f[2] += shift
    return groups


def merge_footers(first: list, groups: list, num_rows: int) -> bytes:
    """Encoded FileMetaData: ``first``'s fields (schema, key-value metadata, created_by, column
    orders) with the row groups ``groups`` and ``num_rows``."""
    fields = []
    for fid, ft, val in first:
        if fid == _FMD_NUM_ROWS:
            val = num_rows
        elif fid == _FMD_ROW_GROUPS:
            val = (_T_STRUCT, groups)
        fields.append([fid, ft, val])
    out = bytearray()
    _write_value(fields, _T_STRUCT, out)
    return bytes(out)


def _schema_of(footer: list) -> bytes:
    out = bytearray()
    f = _field(footer, 2)
    _write_value(f[2], f[1], out)
    return bytes(out)


class ParquetConcatWriter:
    """Write ``path`` as the concatenation of encoded Parquet files of one schema (module docstring).

    :meth:`append` takes the bytes of one complete Parquet file (e.g. a part just encoded) and
    copies its column chunks; :meth:`close` writes the merged footer and renames the temporary
    file onto ``path``; :meth:`abort` deletes it. Memory: the footers' row-group metadata only.
    """

    def __init__(self, path: str | os.PathLike):
        from fidelity.io_util import temporary_sibling

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = temporary_sibling(self.path)
        self._fh = open(self.tmp, "wb")
        self._fh.write(_MAGIC)
        self._pos = len(_MAGIC)
        self._first: list | None = None
        self._schema: bytes | None = None
        self._groups: list = []
        self.n_rows = 0

    def append(self, data: bytes) -> None:
        """Copy the row groups of the encoded Parquet file ``data`` (same schema as the first)."""
        body, footer = split_parquet(data)
        schema = _schema_of(footer)
        if self._first is None:
            self._first, self._schema = footer, schema
        elif schema != self._schema:
            raise ParquetFormatError("cannot concatenate Parquet files of different schemas")
        self._groups += _shift_row_groups(footer, self._pos - len(_MAGIC), len(self._groups))
        self.n_rows += int(_field(footer, _FMD_NUM_ROWS)[2])
        self._pos += write_pieces(self._fh, body)

    def close(self) -> Path:
        if self._first is None:
            raise ParquetFormatError(f"{self.path}: no file was appended (a Parquet file needs a schema)")
        footer = merge_footers(self._first, self._groups, self.n_rows)
        self._fh.write(footer + struct.pack("<I", len(footer)) + _MAGIC)
        self._fh.close()   # not fsynced (as the parts): the parts and their fsynced manifests are the durable log
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        try:
            self._fh.close()
        finally:
            if self.tmp.exists():
                self.tmp.unlink()
