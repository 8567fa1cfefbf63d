"""File and terminal helpers shared by fidelity and comparisons: atomic writes, the guard against
reusing an output directory, and a progress line.

Atomic writes (developers' guide: "output files are written atomically"): the data go to a fresh
temporary file in the target's own directory (so the rename never crosses a file system), are
flushed and fsync'ed, and the file is renamed onto the target with ``os.replace`` (atomic on
POSIX). A reader therefore sees either the previous complete file or the new complete one, and a
killed process leaves at most a hidden ``.<name>.*.tmp`` file, never a truncated target. On an
exception the temporary file is removed and the target is untouched.

Everything here is plain Python (no numpy arrays in the writers except through ``json_default``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

__all__ = [
    "temporary_sibling",
    "atomic_path",
    "atomic_write_text",
    "atomic_write_json",
    "json_default",
    "ensure_new_output_dir",
    "ProgressLine",
    "WRITE_PIECE",
    "write_pieces",
    "write_bytes_atomic",
    "read_json",
]


def _umask() -> int:
    """The process umask (read by setting and restoring it; there is no read-only call)."""
    m = os.umask(0o022)
    os.umask(m)
    return m


def env_switch(name: str, default: bool = True) -> bool:
    """An on/off switch read from the environment variable ``name``: off for 0/false/no/off, on for
    any other value, ``default`` when unset (FIDELITY_PIPELINE, FIDELITY_WARMUP)."""
    raw = os.environ.get(name)
    if raw is None:
        return default
    return raw.strip().lower() not in ("0", "false", "no", "off")


def temporary_sibling(path: str | os.PathLike) -> Path:
    """A fresh, empty temporary file ``.<name>.<random>.tmp`` next to ``path``, with the permissions a
    plain ``open`` would give (0666 & ~umask: group-readable on a shared cluster with umask 002/022),
    not mkstemp's 0600."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if hasattr(os, "fchmod"):
            os.fchmod(fd, 0o666 & ~_umask())
    finally:
        os.close(fd)
    return Path(name)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, mkdir: bool = True) -> Iterator[Path]:
    """Context manager yielding a temporary path next to ``path``; write the file there. On a normal
    exit it is renamed onto ``path`` (``os.replace``); on an exception it is deleted and ``path`` is
    left as it was. ``mkdir``: create the parent directories first."""
    path = Path(path)
    if mkdir:
        path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(path)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_text(path: str | os.PathLike, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (temporary file, fsync, ``os.replace``); returns the path."""
    return write_bytes_atomic(path, text.encode(encoding), fsync=True)


def json_default(o: Any) -> Any:
    """``json.dump`` fallback: numpy arrays -> lists, numpy scalars -> Python numbers, paths -> str,
    dataclasses -> dicts (anything else: TypeError, as json itself would raise)."""
    if hasattr(o, "tolist") and hasattr(o, "dtype"):       # numpy array or scalar (no numpy import)
        return o.tolist() if getattr(o, "ndim", 0) else o.item()
    if isinstance(o, Path):
        return str(o)
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        return dataclasses.asdict(o)
    raise TypeError(f"Object of type {type(o).__name__} is not JSON serializable")


def atomic_write_json(path: str | os.PathLike, obj: Any, *, indent: int | None = 2,
                      default: Callable[[Any], Any] | None = json_default) -> Path:
    """Write ``obj`` as JSON (``indent``, keys in insertion order, a final newline) atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=indent, default=default) + "\n")


def ensure_new_output_dir(path: str | os.PathLike, files: Iterable[str], *, what: str = "a run",
                          hint: str = "choose another directory", option: str = "out") -> Path:
    """Refuse an output directory that would overwrite earlier results, before any work starts.

    Raises :class:`fidelity.config.ConfigError` (field ``option``; exit code 2 on the command line)
    when ``path`` exists and is not a directory, or when it is a directory holding any of ``files``
    (names relative to it, or their ``.partial`` siblings of an interrupted write). ``what`` names
    what such a directory holds ("a comparison"), ``hint`` what to do instead. An absent or empty
    directory is fine (it is not created here). Returns ``path`` as a Path."""
    from fidelity.config import ConfigError

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ConfigError(option, f"'{out}' exists and is not a directory")
    if out.is_dir():
        busy = [n for n in files if (out / n).exists() or (out / (n + ".partial")).exists()]
        if busy:
            raise ConfigError(option, f"'{out}' already holds {what} ({', '.join(busy)}); {hint}")
    return out


class ProgressLine:
    """A status line on a stream (stderr by default): redrawn in place on a TTY (at most every 0.2 s),
    otherwise one line at most every ``interval`` seconds (default 5 s) so that logs stay short.

    Subclasses (or callers) make the text; :meth:`show` decides whether to write it now,
    :meth:`message` prints a separate line without breaking the status line, :meth:`end` finishes
    the line. ``enabled=False`` makes every call a no-op.
    """

    def __init__(self, stream=None, interval: float | None = None, *, enabled: bool = True):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = (0.2 if self.tty else 5.0) if interval is None else float(interval)
        self.t0 = time.monotonic()
        self.last = -math.inf
        self._width = 0          # length of the line currently drawn in place (TTY), 0 if none

    def elapsed(self) -> float:
        """Wall seconds since the line was created."""
        return time.monotonic() - self.t0

    def due(self, force: bool = False) -> bool:
        """Whether a line may be written now (always when ``force``); marks the time if so."""
        if not self.enabled:
            return False
        now = time.monotonic()
        if not force and now - self.last < self.interval:
            return False
        self.last = now
        return True

    def write(self, text: str) -> None:
        """Write the status line now: in place (padded over a longer previous one) on a TTY, else a
        new line."""
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + text + " " * max(0, self._width - len(text)))
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def show(self, text: str, force: bool = False) -> bool:
        """:meth:`write` ``text`` if :meth:`due`; returns whether it was written."""
        if self.due(force):
            self.write(text)
            return True
        return False

    def message(self, text: str) -> None:
        """A separate line (a warning, a failure), below the status line."""
        if not self.enabled:
            return
        self.end()
        self.stream.write(text + "\n")
        self.stream.flush()

    def end(self) -> None:
        """Finish a line drawn in place (TTY): move to the next line."""
        if self.enabled and self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0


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


def read_json(path: str | os.PathLike) -> Any:
    """The JSON document in ``path``."""
    with open(path) as fh:
        return json.load(fh)

