"""Atomic file writing, the one implementation used by every output of the package.

Every file a run or a recording produces is written under a temporary name in the target's
directory and renamed onto the target with ``os.replace`` (atomic on POSIX), so a killed process
leaves either the previous complete file or the new complete one, never a truncated file.
Temporary names are ``.<name>.<random>.tmp`` with the permissions a plain ``open`` would give
(``0666 & ~umask``), not ``mkstemp``'s 0600.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

__all__ = ["tmp_name", "atomic_path", "write_pieces", "write_bytes_atomic", "write_text_atomic", "write_json_atomic", "read_json"]


def _umask() -> int:
    """The process umask (read by setting and restoring it; there is no read-only call)."""
    m = os.umask(0o022)
    os.umask(m)
    return m


def tmp_name(path: Path) -> Path:
    """A fresh temporary file next to ``path`` (created empty, permissions ``0666 & ~umask``)."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if hasattr(os, "fchmod"):
            os.fchmod(fd, 0o666 & ~_umask())
    finally:
        os.close(fd)
    return Path(name)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """``with atomic_path(p) as tmp:`` write ``tmp``; on success it is renamed onto ``p``, on an
    exception deleted (``p`` unchanged). The parent directory is created."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = tmp_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


#: Large buffers are written in pieces of this size: on the development machine one 18-MB
#: ``write()`` to a new file took 90-320 ms, the same bytes in 64-KiB pieces 5-11 ms (and 1-MiB
#: pieces were as slow as one write); the pieces cost nothing elsewhere.
WRITE_PIECE = 1 << 16


def write_pieces(fh, data) -> int:
    """Write the bytes-like ``data`` to the binary file ``fh`` in :data:`WRITE_PIECE` pieces; returns
    the number of bytes."""
    mv = memoryview(data).cast("B")
    for i in range(0, len(mv), WRITE_PIECE):
        fh.write(mv[i:i + WRITE_PIECE])
    return len(mv)


def write_bytes_atomic(path: str | os.PathLike, data, fsync: bool = False) -> Path:
    """Write ``data`` (bytes-like) atomically; ``fsync`` flushes it to the device before the rename."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            write_pieces(fh, data)
            if fsync:
                fh.flush()
                os.fsync(fh.fileno())
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) atomically."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """Write JSON (indented; numpy scalars/arrays, paths and dataclasses converted) atomically and
    fsynced (checkpoints and manifests must survive a power cut in the order they were written)."""
    text = json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n"
    return write_bytes_atomic(path, text.encode("utf-8"), fsync=True)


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
