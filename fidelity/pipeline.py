"""Integrate the next chunks on a second thread while the sinks write the current one.

A run alternates two kinds of work: the compiled integration of a chunk (kernels.dop853 drivers,
the diagnostics and power kernels) and the sinks' work on the chunk before it (Parquet encoding,
SHA-256 of the part files, the envelope, recorders). The compiled drivers and the diagnostics
kernels are compiled with ``nogil=True``, and pyarrow, hashlib and file writes release the GIL too,
so on a machine with two cores the two kinds of work overlap: :func:`prefetch` runs the chunk
iterator (fidelity.run.iter_chunks) on a background thread, at most ``depth`` chunks ahead of the
consumer (fidelity.sinks.drive).

Nothing about the result changes: the chunks are the same objects computed by the same code in the
same order (bit-identical samples, tested), the sinks still see them one at a time in time order
on the calling thread, and every rule of the driver holds (a failed chunk is the last one; a
:class:`~fidelity.sinks.RunStopped`, Ctrl-C or a sink's exception stops the run with the checkpoint
of the last chunk the sinks received; chunks integrated ahead of that point are discarded). An
exception raised while integrating is re-raised on the calling thread, with its traceback, when the
consumer reaches that chunk. Closing the iterator (the driver does it when it stops) stops the
background thread after the chunk it is integrating (a compiled chunk cannot be interrupted; chunks
take about a second) and waits for it, so no thread outlives the run.

Memory: at most ``depth`` + 2 chunks exist at once (queued, being integrated, being written):
:func:`depth_for` sizes ``depth`` so that the queue holds about :data:`QUEUE_BYTES` of samples, which
covers the time one part file (fidelity.run.PART_ROWS samples) takes to write.

Switch it off with the environment variable ``FIDELITY_PIPELINE=0`` (everything then runs on the
calling thread, as before; useful when profiling or when a run shares its core with others).
"""

from __future__ import annotations

import queue
import threading
from typing import Iterable, Iterator, TypeVar

from fidelity.io_util import env_switch

__all__ = ["prefetch", "enabled", "depth_for", "QUEUE_BYTES"]

T = TypeVar("T")

#: Samples queued ahead of the sinks [bytes of float64 columns] (about two part files of the
#: default 43-column table: the consumer's longest pause is one part's encoding, hashing and write).
QUEUE_BYTES = 64 << 20

_PUT_POLL_S = 0.1   # how often a producer blocked on a full queue looks at the stop flag [s]


def enabled() -> bool:
    """True unless the environment sets ``FIDELITY_PIPELINE`` to 0/false/no/off."""
    return env_switch("FIDELITY_PIPELINE")


def depth_for(chunk_samples: int, n_columns: int) -> int:
    """Queue depth [chunks] holding about :data:`QUEUE_BYTES` of ``chunk_samples`` rows of
    ``n_columns`` float64 columns plus the 20-element states: at least 2, at most 256."""
    per_chunk = max(1, int(chunk_samples)) * (int(n_columns) + 20) * 8
    return int(max(2, min(256, QUEUE_BYTES // per_chunk)))


def prefetch(items: Iterable[T], depth: int) -> Iterator[T]:
    """Yield the items of ``items`` in order, producing them on a background thread at most
    ``depth`` items ahead (module docstring). ``items`` is iterated and closed only on that thread."""
    if depth < 1:
        raise ValueError(f"depth must be >= 1, got {depth!r}")
    q: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(entry) -> bool:
        while not stop.is_set():
            try:
                q.put(entry, timeout=_PUT_POLL_S)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        it = iter(items)
        try:
            for item in it:
                if not put((0, item)):
                    return
            put((1, None))
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer, re-raised there
            put((2, exc))
        finally:
            close = getattr(it, "close", None)
            if close is not None:
                close()

    th = threading.Thread(target=work, name="fidelity-integrate", daemon=True)
    th.start()
    try:
        while True:
            kind, item = q.get()
            if kind == 0:
                yield item
            elif kind == 1:
                return
            else:
                raise item
    finally:
        stop.set()
        th.join()
