"""The one interface through which a run feeds everything: files, recorders, progress, callbacks,
study reducers and envelopes.

A run is a sequence of chunks (fidelity.run.iter_chunks: fixed sample grid, ``run.chunk_samples``
samples per chunk). Every consumer of a run is a :class:`RunSink`::

    sink.open(info)      # once, before the first chunk: RunInfo (set-up, model, label, chunk count, end time)
    sink.write(chunk)    # after every chunk, in time order: Chunk (index, t, table, integrator status, state)
    sink.close(end)      # once, always: RunEnd (status, message, the exception that stopped the run, if any)

:func:`drive` is the loop: it opens the sinks, writes each chunk to every sink in the order given
(so the run's own files hold a chunk's samples before a recorder or a user callback sees it), and
closes every sink whatever happened — completion, integration failure, :class:`RunStopped` raised
by a sink, Ctrl-C, or any other exception — then reports the outcome. A sink raising
:class:`RunStopped` from ``write`` stops the run cleanly; any other exception stops it too and is
re-raised by the caller after the sinks are closed.

Built-in sinks: :class:`ProgressSink` (a progress callable, e.g. :class:`ProgressBar`),
:class:`CallbackSink` (a user ``callback(ChunkInfo)``), :class:`RecorderSink` (an open
fidelity.record recorder), :class:`ReducerSink` (objects with ``add(table)``: the study reducers),
:class:`MemorySink` (the run's table in memory, plus its statistics and envelope through
:class:`Reductions`) and fidelity.runfiles.RunFiles (part files, checkpoints, timeseries.parquet,
envelope and statistics of an output directory).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from fidelity.io_util import ProgressLine
from fidelity.units import YEAR_S

__all__ = ["RunInfo", "Chunk", "RunEnd", "RunSink", "RunStopped", "ChunkInfo", "drive", "ProgressLine",
           "ProgressBar", "ProgressSink", "CallbackSink", "RecorderSink", "ReducerSink", "MemorySink",
           "Reductions", "fmt_duration"]


class RunStopped(Exception):
    """Raise from a ``callback`` (or a sink's ``write``) to stop a run cleanly (samples and checkpoint
    are kept)."""


@dataclass(frozen=True)
class RunInfo:
    """What every sink gets at ``open``: ``setup`` (fidelity.setup.Setup), ``model`` (the built
    model), ``model_name``, ``label`` (name in recordings; default the model name), ``n_chunks``,
    ``first_chunk`` (> 0 for a resumed run), ``t_end_s`` (last planned sample time [s])."""

    setup: Any
    model: Any
    model_name: str
    label: str
    n_chunks: int
    first_chunk: int
    t_end_s: float


@dataclass(frozen=True)
class Chunk:
    """One integrated chunk: ``index`` (0-based), ``n_chunks``, ``t`` (its sample times [s]),
    ``table`` (its output columns, fidelity.output.columns_for(model)), ``status``/``message`` (integrator
    status of the chunk, 0 ok), ``state`` (integrator state after it). ``t_reached_s``: last sample
    time, or the integrator's time when the chunk produced no sample."""

    index: int
    n_chunks: int
    t: np.ndarray
    table: dict
    status: int
    message: str
    state: Any

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    @property
    def failed(self) -> bool:
        return self.status != 0

    @property
    def t_reached_s(self) -> float:
        return float(self.t[-1]) if self.t.size else float(self.state.t)


@dataclass(frozen=True)
class RunEnd:
    """What every sink gets at ``close``: ``status`` ("completed", "failed", "stopped",
    "interrupted"), ``integrator_status``, ``message``, ``chunks_done`` (chunks integrated, resumed
    ones included), ``state`` (integrator state at the end), ``error`` (the exception that stopped
    the run: KeyboardInterrupt, a sink's exception; None otherwise)."""

    status: str
    integrator_status: int
    message: str
    chunks_done: int
    state: Any
    error: BaseException | None = None


@runtime_checkable
class RunSink(Protocol):
    """A consumer of a run (module docstring)."""

    def open(self, info: RunInfo) -> None: ...

    def write(self, chunk: Chunk) -> None: ...

    def close(self, end: RunEnd) -> None: ...


def drive(chunks: Iterable[Chunk], sinks: Sequence[RunSink], info: RunInfo, state) -> RunEnd:
    """Feed ``chunks`` to ``sinks`` (module docstring) and close them; return the :class:`RunEnd`.

    ``state``: the integrator state before the first chunk. The chunk iterator stops after a failed
    chunk. Exceptions: :class:`RunStopped` -> "stopped"; KeyboardInterrupt -> "interrupted"; any
    other -> "stopped"; in the last two cases ``RunEnd.error`` holds the exception for the caller
    to re-raise. Every sink is closed even if another one's ``close`` raises (the first such error
    is raised after all are closed)."""
    status, istatus, message, error = "completed", 0, "done", None
    done = info.first_chunk
    for s in sinks:
        s.open(info)
    try:
        for ch in chunks:
            state = ch.state
            if ch.failed:
                status, istatus, message = "failed", ch.status, ch.message
            done = ch.index + 1
            for s in sinks:
                s.write(ch)
            if ch.failed:
                break
    except RunStopped as exc:
        status, message = "stopped", f"stopped by callback: {exc}" if str(exc) else "stopped by callback"
    except KeyboardInterrupt as exc:
        status, message, error = "interrupted", "interrupted (KeyboardInterrupt)", exc
    except BaseException as exc:  # a sink's or the integrator's error: close the sinks, then re-raise
        status, message, error = "stopped", f"stopped by exception: {type(exc).__name__}: {exc}", exc
    end = RunEnd(status=status, integrator_status=istatus, message=message, chunks_done=done, state=state,
                 error=error)
    first = None
    for s in sinks:
        try:
            s.close(end)
        except BaseException as exc:  # noqa: BLE001 - raised after every sink is closed
            first = first or exc
    # a background producer (fidelity.pipeline) is stopped and joined after the sinks are closed, so a
    # second Ctrl-C here loses nothing (after a completed or failed run it has already finished)
    _close_iter(chunks)
    if first is not None:
        raise first
    return end


def _close_iter(chunks) -> None:
    """Close ``chunks`` if it is a generator (idempotent): a prefetching producer thread
    (fidelity.pipeline) stops and is joined."""
    close = getattr(chunks, "close", None)
    if close is not None:
        close()


# --------------------------------------------------------------------------------------------
# Progress (stderr; TTY: redrawn line; non-TTY: one line every ~5 s)
# --------------------------------------------------------------------------------------------


def fmt_duration(s: float | None) -> str:
    """``42s``, ``3m07s``, ``2h05m``; ``--`` for None or a non-finite value."""
    if s is None or not math.isfinite(s):
        return "--"
    s = max(0.0, s)
    if s < 60:
        return f"{s:.0f}s"
    if s < 3600:
        return f"{int(s // 60)}m{int(s % 60):02d}s"
    return f"{int(s // 3600)}h{int((s % 3600) // 60):02d}m"


class ProgressBar:
    """Small progress reporter: simulated years done / total, rate (simulated yr per wall min), ETA.

    Call it as ``bar(t_done_s, t_total_s)``; ``bar.close()`` ends the line. On a TTY the line is
    redrawn (at most every 0.2 s); otherwise one line is printed at most every ``interval`` seconds
    (default 5 s), plus the final one.
    """

    def __init__(self, stream=None, interval: float | None = None, width: int = 28):
        self._line_out = ProgressLine(stream, interval)
        self.stream, self.tty, self.interval = self._line_out.stream, self._line_out.tty, self._line_out.interval
        self.width = width
        self.t0 = time.monotonic()
        self.t_first = None
        self.done = 0.0
        self.total = 0.0
        self._final_shown = False

    def _line(self) -> str:
        frac = 0.0 if self.total <= 0 else min(1.0, self.done / self.total)
        n = int(round(frac * self.width))
        bar = "#" * n + "-" * (self.width - n)
        wall = time.monotonic() - self.t0
        done_y, total_y = self.done / YEAR_S, self.total / YEAR_S
        if self.t_first is not None and self.done > self.t_first[1] and wall > 0:
            rate = (self.done - self.t_first[1]) / max(1e-9, time.monotonic() - self.t_first[0])  # sim s / wall s
            eta = (self.total - self.done) / rate if rate > 0 else math.inf
            rate_txt = f"{rate * 60.0 / YEAR_S:.3g} yr/min"
            eta_txt = fmt_duration(eta)
        else:
            rate_txt, eta_txt = "-- yr/min", "--"
        return (f"[{bar}] {100 * frac:5.1f}% {done_y:.4g}/{total_y:.4g} yr  {rate_txt}  "
                f"elapsed {fmt_duration(wall)}  ETA {eta_txt}")

    def __call__(self, t_done_s: float, t_total_s: float) -> None:
        self.done, self.total = float(t_done_s), float(t_total_s)
        if self.t_first is None:
            self.t_first = (time.monotonic(), self.done)
        if not self._line_out.due(force=self.done >= self.total):
            return
        self._final_shown = self.done >= self.total
        self._line_out.write(self._line())

    def close(self) -> None:
        if not self._final_shown:
            self._line_out.write(self._line())
        self._line_out.end()


# --------------------------------------------------------------------------------------------
# Sinks
# --------------------------------------------------------------------------------------------


class _Sink:
    """Default no-op ``open``/``write``/``close``."""

    def open(self, info: RunInfo) -> None:
        pass

    def write(self, chunk: Chunk) -> None:
        pass

    def close(self, end: RunEnd) -> None:
        pass


class ProgressSink(_Sink):
    """``progress(t_done_s, t_total_s)`` after every chunk (the failed last one too). The caller owns
    the progress object (closes it)."""

    def __init__(self, progress: Callable[[float, float], None]):
        self.progress = progress
        self.t_end = 0.0

    def open(self, info: RunInfo) -> None:
        self.t_end = info.t_end_s

    def write(self, chunk: Chunk) -> None:
        self.progress(chunk.t_reached_s, self.t_end)


@dataclass
class ChunkInfo:
    """What a ``callback`` receives after every chunk (the chunk's samples are buffered for its part).

    index : chunk number (0-based); n_chunks : total; t_s : time reached [s]; n_samples : samples
    in this chunk; status : integrator status of the chunk (0 ok); table : this chunk's columns.
    """

    index: int
    n_chunks: int
    t_s: float
    n_samples: int
    status: int
    table: dict


class CallbackSink(_Sink):
    """``callback(ChunkInfo)`` after every chunk that did not fail (raise RunStopped to stop)."""

    def __init__(self, callback: Callable[[ChunkInfo], None]):
        self.callback = callback

    def write(self, chunk: Chunk) -> None:
        if not chunk.failed:
            self.callback(ChunkInfo(index=chunk.index, n_chunks=chunk.n_chunks, t_s=float(chunk.state.t),
                                    n_samples=chunk.n_samples, status=chunk.status, table=chunk.table))


class RecorderSink(_Sink):
    """An *open* fidelity.record recorder (the caller opens and closes it): both body meshes at
    ``open`` (fidelity.run.body_meshes), then ``write_batch(label, t, table)`` for every chunk with
    samples, the failed last one included, so an interrupted run leaves every sample recorded."""

    def __init__(self, recorder, label: str | None = None):
        self.recorder, self.label = recorder, label

    def open(self, info: RunInfo) -> None:
        from fidelity.run import body_meshes

        self.label = self.label or info.label
        self.recorder.set_meshes(self.label, *body_meshes(info.setup.system))

    def write(self, chunk: Chunk) -> None:
        if chunk.n_samples:
            self.recorder.write_batch(self.label, chunk.t, chunk.table)


class ReducerSink(_Sink):
    """Objects with ``add(table)`` (comparisons.studies reducers: BinnedSeries, WindowStats, ...),
    fed every chunk with samples; ``n_samples`` and ``t_end_s`` (last sample time [s]) of the samples seen."""

    def __init__(self, reducers: Sequence[Any]):
        self.reducers = list(reducers)
        self.n_samples, self.t_end_s = 0, 0.0

    def write(self, chunk: Chunk) -> None:
        if chunk.n_samples:
            for r in self.reducers:
                r.add(chunk.table)
            self.n_samples += chunk.n_samples
            self.t_end_s = float(chunk.t[-1])


class Reductions:
    """The reductions of summary.json and envelope.parquet, fed whole tables in time order: the
    statistics (fidelity.runstats.RunStats) and the envelope (fidelity.envelope.EnvelopeReducer,
    windows of ``run.envelope_window_s`` from t = 0, the last one closed at the planned end)."""

    def __init__(self, setup, model, t_end_s: float):
        from fidelity.envelope import EnvelopeReducer
        from fidelity.runstats import RunStats

        self.stats = RunStats(reduced_mass=setup.system.reduced_mass,
                              tides=bool(getattr(setup.system.tides, "enabled", False)))
        self.window_s = setup.scenario.run.envelope_window_s
        self._env = EnvelopeReducer(self.window_s, 0.0, t_end_s=t_end_s if t_end_s > 0 else None)
        self._env_rows: list[dict] = []

    def __call__(self, tb: Mapping[str, np.ndarray]) -> None:
        self.stats.update(tb)
        if tb["t_s"].size:
            self._env_rows.append(self._env.update(tb["t_s"], tb))

    def envelope(self) -> dict:
        """The envelope table (the last, partial window closed); call once, at the end."""
        from fidelity.envelope import concat_envelopes

        return concat_envelopes(self._env_rows + [self._env.finish()])


class MemorySink(_Sink):
    """The run's table in memory: every chunk copied into columns preallocated for the planned
    samples (no list of chunk tables, no concatenation); at ``close`` the table of the samples
    produced and its :class:`Reductions` (one pass over the whole table)."""

    def __init__(self):
        self.table: dict | None = None
        self.reductions: Reductions | None = None
        self.n = 0

    def open(self, info: RunInfo) -> None:
        from fidelity.output import columns_for
        from fidelity.run import sample_times

        sc = info.setup.scenario
        n = sample_times(sc.run.duration_s, sc.run.output_cadence_s).size
        self._cols = {c.name: np.empty(n) for c in columns_for(info.model)}
        self._info = info

    def write(self, chunk: Chunk) -> None:
        m = chunk.n_samples
        for c, a in self._cols.items():
            a[self.n:self.n + m] = chunk.table[c]
        self.n += m

    def close(self, end: RunEnd) -> None:
        n = self.n
        self.table = {c: a if a.size == n else a[:n].copy() for c, a in self._cols.items()}
        self._cols = {}
        self.reductions = Reductions(self._info.setup, self._info.model, self._info.t_end_s)
        self.reductions(self.table)
