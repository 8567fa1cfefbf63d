"""The output-directory sink of a run: part files, manifest, checkpoints, timeseries.parquet,
envelope.parquet and the statistics of summary.json (a fidelity.sinks.RunSink).

Layout of ``DIR`` and the crash-safety contract: fidelity.run (module docstring) and
fidelity.integrity. What :class:`RunFiles` does with each chunk:

1. buffer it; when the buffer holds ``part_rows`` samples or ``part_flush_s`` seconds of wall time
   have passed (and always at the end), encode the buffered chunks **once** as a Parquet file in
   memory (fidelity.output.EncodedTable), write it as ``parts/part-NNNNNN.parquet`` (atomic), its
   manifest entry ``parts/part-NNNNNN.json`` (SHA-256 of exactly those bytes) and then
   ``checkpoint.json`` (the state after the part's last chunk);
2. for a run integrated from chunk 0 in this process, append the same encoded bytes as the next
   row group of ``timeseries.parquet`` (a temporary file until the end; fidelity.pqcat) and feed
   the part's table to the reductions (statistics, envelope) — no read-back, no second encoding;
3. at ``close``: write the buffer and the final checkpoint, verify that the parts tile the chunks
   ``[0, next_chunk)`` of the checkpoint (integrity.verify_parts; a part this process wrote and
   whose stat is unchanged is not hashed again), then finish timeseries.parquet (rename) — or, for
   a resumed run or after an error of the streaming writer, assemble it from the parts by copying
   their encoded row groups (one decoding pass for the reductions) — and write envelope.parquet.

Columns: fidelity.output.columns_for(model) (the catalogue, plus one power column per effect
registered from outside the package; run.json lists those, and a resume with other registered
effects is refused, fidelity.run.resume_run). Memory: one part buffer (``part_rows`` x 43 columns
x 8 B = 23 MB at 65 536 rows) and its encoding, whatever the run length.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

from fidelity import integrity
from fidelity import output as fo
from fidelity.config import ConfigError
from fidelity.io_util import atomic_write_json
from fidelity.sinks import Chunk, Reductions, RunEnd, RunInfo, _Sink

__all__ = ["RunFiles", "check_out_dir", "write_checkpoint", "drop_stale_parts", "remove_temp_outputs"]


def check_out_dir(out_dir: Path) -> None:
    """``out_dir`` can take a new run: not a file, writable, and not already holding a run."""
    from fidelity import preflight

    preflight.check_output_dir(out_dir)  # [integrity] not a file, not under a file, writable
    if out_dir.is_dir():
        busy = [p.name for p in (out_dir / "checkpoint.json", out_dir / "timeseries.parquet",
                                 out_dir / "summary.json") if p.exists()] + (["parts/"] if fo.list_parts(out_dir) else [])
        if busy:
            raise ConfigError("out", f"'{out_dir}' already holds a run ({', '.join(busy)}); "
                              "use --resume DIR to continue it or choose another directory")


def write_checkpoint(out: Path, fingerprint: str, state, next_chunk: int, status: str, istatus: int, message: str,
                     wall: float, version: int) -> None:
    """``DIR/checkpoint.json`` (atomic, fsynced): every float of the integrator state as ``float.hex``."""
    atomic_write_json(out / "checkpoint.json", {
        "checkpoint_version": version, "fingerprint": fingerprint, "next_chunk": next_chunk,
        "status": status, "integrator_status": istatus, "message": message, "wall_time_s": float(wall).hex(),
        "t_s": float(state.t).hex(), "state": fo.encode_integrator_state(state)})


def drop_stale_parts(out: Path, first_chunk: int) -> None:
    """Remove parts (and their manifest entries) starting at or after ``first_chunk``, written by a
    run killed between a part and its checkpoint: the resumed run writes those samples again."""
    d = out / "parts"
    if not d.is_dir():
        return
    for p in sorted(d.glob("part-*.parquet")) + sorted(d.glob("part-*.json")):
        if int(p.stem.split("-")[1]) >= first_chunk:
            p.unlink()


def remove_temp_outputs(out: Path) -> None:
    """Temporary files of a killed run's streaming writers (``.timeseries.parquet.*.tmp``)."""
    for p in out.glob(".timeseries.parquet.*.tmp"):
        p.unlink()


class RunFiles(_Sink):
    """The output directory ``out`` of a run as a sink (module docstring).

    Parameters
    ----------
    out : the run directory (run.json written, parts of a resumed run verified).
    fingerprint : run fingerprint (fidelity.run._fingerprint) stored in every checkpoint.
    state : integrator state before the first chunk of this session.
    part_rows, part_flush_s : part size / wall-time limits (fidelity.run.PART_ROWS, PART_FLUSH_S).
    wall_before : wall time of earlier sessions [s] (resume).
    version : checkpoint format version (fidelity.run.CHECKPOINT_VERSION).

    After :meth:`close`: ``reductions`` (fidelity.sinks.Reductions: statistics, envelope) of every
    sample in the parts, ``envelope`` (the envelope table), ``wall`` [s].
    """

    def __init__(self, out: Path, fingerprint: str, state, *, part_rows: int, part_flush_s: float,
                 wall_before: float = 0.0, version: int):
        self.out, self.fp, self.version = Path(out), fingerprint, version
        self.part_rows, self.part_flush_s = int(part_rows), float(part_flush_s)
        self.wall_before = float(wall_before)
        self.next_chunk, self.next_state = 0, state   # the checkpoint after a flush
        self.tables: list[dict] = []
        self.first = self.last = self.state = None
        self.rows = 0
        self.writer = None
        self.reductions: Reductions | None = None
        self.envelope = None
        self.broken = False
        self.ck_message = "done"
        self.wall = self.wall_before

    # -- RunSink ---------------------------------------------------------------------------------
    def open(self, info: RunInfo) -> None:
        sc = info.setup.scenario
        self.info = info
        self.first_chunk = self.next_chunk = info.first_chunk
        self.want_ts, self.want_env = sc.run.output in ("both", "timeseries"), sc.run.output in ("both", "envelope")
        # the run's columns: the catalogue + one per effect registered from outside (fidelity.output)
        self.columns = fo.columns_for(info.model)
        self.t0 = self.t_flush = time.monotonic()
        if info.first_chunk == 0:
            # integrated from chunk 0 here: the outputs are fed as the parts are written
            remove_temp_outputs(self.out)
            self.reductions = Reductions(info.setup, info.model, info.t_end_s)
            self.writer = fo.TimeseriesWriter(self.out / "timeseries.parquet", self.columns) if self.want_ts else None

    def write(self, chunk: Chunk) -> None:
        self.ck_message = chunk.message
        if chunk.n_samples or not chunk.failed:
            self._add(chunk.index, chunk.table, chunk.state)
        if not chunk.failed and self._due():
            # part + manifest entry, then the checkpoint at the part's end (written in that order)
            self._flush(checkpoint=(self.next_state, self.next_chunk, "running", chunk.status, chunk.message,
                                    self._wall_now("running")))

    def close(self, end: RunEnd) -> None:
        self.wall = self.wall_before + time.monotonic() - self.t0
        try:
            self._flush()              # every sample produced so far, then the matching checkpoint
        except BaseException:
            self._abort_outputs()
            raise
        self._finish_checkpoint(end)
        self.finish_outputs()

    def _finish_checkpoint(self, end: RunEnd) -> None:
        if end.status == "completed":
            self._checkpoint(end.state, self.info.n_chunks, "completed", 0, "done")
        elif end.status == "failed":   # the failed state (its counters go to the summary)
            self._checkpoint(end.state, self.next_chunk, "failed", end.integrator_status, end.message)
        elif self.next_chunk > self.first_chunk:   # the state after the last part, as in its manifest entry
            self._checkpoint(self.next_state, self.next_chunk, "running", 0, self.ck_message)
        # else: stopped before a chunk of this session finished; the checkpoint on disk (if any) holds

    # -- outputs ---------------------------------------------------------------------------------
    def finish_outputs(self) -> None:
        """Verify the parts, then finish timeseries.parquet and envelope.parquet (module docstring)."""
        setup = self.info.setup
        sc = setup.scenario
        from fidelity.run import sample_times

        ts = sample_times(sc.run.duration_s, sc.run.output_cadence_s)
        try:  # [integrity] verify every part before finishing the outputs
            entries = integrity.verify_parts(self.out, integrity.parts_expected(self.out), ts, sc.run.chunk_samples,
                                             trust_own_writes=True)
        except BaseException:
            self._abort_outputs()
            raise
        if self.reductions is None or self.broken:   # consolidation: one pass over the parts
            remove_temp_outputs(self.out)
            self.reductions = Reductions(setup, self.info.model, self.info.t_end_s)
            parts = fo.list_parts(self.out)[:len(entries)]
            if self.want_ts:
                fo.consolidate_parts(self.out, len(entries), sinks=(self.reductions,), columns=self.columns)
            else:
                for tb in fo.iter_parts(parts):
                    self.reductions(tb)
        elif self.writer is not None:
            self.writer.close()
        self.writer = None
        self.envelope = self.reductions.envelope()
        if self.want_env:
            from fidelity.envelope import write_envelope_atomic

            write_envelope_atomic(self.out / "envelope.parquet", self.envelope, window_s=sc.run.envelope_window_s)

    def _abort_outputs(self) -> None:
        if self.writer is not None:
            self.writer.abort()
            self.writer = None

    # -- part buffer -----------------------------------------------------------------------------
    def _add(self, index: int, table: dict, state) -> None:
        """Buffer chunk ``index`` (its table and the integrator state after it)."""
        self.tables.append(table)
        self.rows += int(table["t_s"].size)
        if self.first is None:
            self.first = index
        self.last, self.next_chunk = index, index + 1
        self.state = self.next_state = state

    def _due(self) -> bool:
        return self.rows >= self.part_rows or bool(self.tables and time.monotonic() - self.t_flush >= self.part_flush_s)

    def _flush(self, checkpoint: tuple | None = None) -> None:
        """Write the buffered chunks as one part, its manifest entry, then ``checkpoint`` (arguments
        of :meth:`_write_checkpoint`), then feed the outputs. On an error before the part and its
        manifest entry are complete the chunks stay in the buffer (written again by the next flush,
        e.g. at the end of the run)."""
        if not self.tables:
            if checkpoint is not None:
                self._write_checkpoint(*checkpoint)
            self.t_flush = time.monotonic()
            return
        names = tuple(c.name for c in self.columns)
        tb = fo.EncodedTable(self.tables[0] if len(self.tables) == 1 else fo.concat_tables(self.tables, names),
                             self.columns, **fo.PART_WRITE_OPTIONS)
        fo.write_parquet_atomic(fo.part_path(self.out, self.first), tb, **fo.PART_WRITE_OPTIONS)
        # [integrity] manifest entry of the part (SHA-256 of the bytes just written), before its checkpoint
        integrity.record_part(self.out, self.first, self.last, tb, self.state,
                              sha256=hashlib.sha256(tb.parquet).hexdigest())
        self.tables, self.first, self.last, self.state, self.rows = [], None, None, None, 0
        self.t_flush = time.monotonic()
        if checkpoint is not None:
            self._write_checkpoint(*checkpoint)
        if self.reductions is not None and not self.broken:
            try:
                if self.writer is not None:
                    self.writer.write(tb)   # the part's bytes, appended (not encoded again)
                self.reductions(tb)
            except BaseException:
                # e.g. disk full while writing timeseries.parquet: the parts are complete, so
                # finish_outputs falls back to consolidating them
                self.broken = True
                self._abort_outputs()
                raise

    def _checkpoint(self, state, next_chunk: int, status: str, istatus: int, message: str) -> None:
        self._write_checkpoint(state, next_chunk, status, istatus, message, self._wall_now(status))

    def _wall_now(self, status: str) -> float:
        return self.wall_before + time.monotonic() - self.t0 if status == "running" else self.wall

    def _write_checkpoint(self, state, next_chunk: int, status: str, istatus: int, message: str, wall: float) -> None:
        write_checkpoint(self.out, self.fp, state, next_chunk, status, istatus, message, wall, self.version)
