"""A recording session: what ``fidelity run --mcap/--rrd`` and ``fidelity compare`` record.

:class:`WindowedRecorder` sits between the run driver and the file sinks (a :class:`MultiRecorder`
of :class:`McapRecorder` / :class:`RerunRecorder`) and follows a :class:`RecordingPlan`:

* every sample goes through the compiled :class:`fidelity.envelope.EnvelopeReducer` (the one
  envelope implementation of the project); completed windows go to the sinks'
  ``write_envelope`` (MCAP ``/<model>/envelope``, Rerun ``/<model>/envelope/...``);
* samples inside the full-rate windows are forwarded with ``write_batch`` (all contract columns
  plus the derived columns of :data:`fidelity.record.columns.DERIVED_INFO`: angles in degrees,
  energy changes since t = 0);
* outside them, the first sample of every envelope window is forwarded as a body pose
  (``write_poses``: MCAP ``/<model>/tf``, Rerun transforms), so the 3-D views move over the whole run;
* differences (``log_differences``, e.g. hifi - simple in a comparison) get the same treatment
  (full-rate windows + envelope) under the name ``diff``.

The public recorder API is unchanged (``set_meshes``, ``write_batch(model, t, columns)``,
``log_differences``, context manager); any model name accepted by the sinks can be recorded
(e.g. a reference trajectory), and its envelope covers the :data:`ENVELOPE_BASE_COLUMNS` it has.

:func:`open_recording` builds the sinks, the wrapper and the Foxglove layout beside the MCAP file.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .base import MultiRecorder, RecorderContext
from .columns import ANGLE_COLUMNS, CHANGE_COLUMNS, RAD_TO_DEG, RecordError, derived_columns
from .plan import RecordingPlan

__all__ = ["WindowedRecorder", "open_recording", "POSE_COLUMNS"]

#: Columns of a body pose (``write_poses``).
POSE_COLUMNS = ("rx_m", "ry_m", "rz_m", "qA_w", "qA_x", "qA_y", "qA_z", "qB_w", "qB_x", "qB_y", "qB_z")


def _segments(mask: np.ndarray):
    """(start, stop, value) of the maximal runs of equal values of a boolean mask, in order."""
    if mask.size == 0:
        return
    cut = np.flatnonzero(mask[1:] != mask[:-1]) + 1
    bounds = np.concatenate([[0], cut, [mask.size]])
    for a, b in zip(bounds[:-1], bounds[1:]):
        yield int(a), int(b), bool(mask[a])


def _envelope_derived(env: Mapping[str, np.ndarray], ref: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Derived columns of an envelope table: degrees of the angles' min/max/mean, and the energy
    changes' ``<energy>_change_J_min|max|mean`` = ``<energy>_J_min|max|mean - ref[<energy>_J]``.

    Subtracting a constant is monotone in floating point, so min/max of the change equal the
    change of min/max exactly; the mean agrees to rounding (one reduction instead of two)."""
    out = {}
    for c in CHANGE_COLUMNS:
        if c in ref:
            for s in ("min", "max", "mean"):
                k = f"{c}_{s}"
                if k in env:
                    out[f"{c[:-2]}_change_J_{s}"] = np.asarray(env[k], dtype=np.float64) - ref[c]
    for c in ANGLE_COLUMNS:
        for s in ("min", "max", "mean"):
            k = f"{c}_{s}"
            if k in env:
                out[f"{c[:-4]}_deg_{s}"] = np.asarray(env[k], dtype=np.float64) * RAD_TO_DEG
    return out


class WindowedRecorder(RecorderContext):
    """Record envelope + full-rate windows (module docstring) through ``inner`` sinks.

    Parameters
    ----------
    inner : MultiRecorder (or one sink)
        The file sinks; they must provide ``write_envelope`` and ``write_poses`` besides the
        :class:`Recorder` protocol (both built-in sinks do).
    plan : RecordingPlan
    """

    #: Envelope windows and poses are buffered and handed to the sinks in blocks (every
    #: FLUSH_ROWS rows or FLUSH_S seconds, before full-rate samples of the same model, and at close):
    #: one sink call per ~3 envelope windows of a 2048-sample chunk would cost ~15 ms per chunk,
    #: more than the integration itself (bench/bench_record.py --run-years). A hard kill loses at
    #: most the last FLUSH_S seconds of envelope rows; any Python-level stop flushes them.
    FLUSH_ROWS = 2048
    FLUSH_S = 5.0

    def __init__(self, inner, plan: RecordingPlan):
        if not isinstance(plan, RecordingPlan):
            raise RecordError(f"plan must be a RecordingPlan, got {type(plan).__name__}")
        self.inner, self.plan = inner, plan
        self._ref: dict[str, dict[str, float]] = {}
        self._reducers: dict[str, Any] = {}
        self._pose_k: dict[str, int] = {}
        self._env_buf: dict[str, list] = {}
        self._pose_buf: dict[str, list] = {}
        self._buffered = 0
        self._last_flush = time.monotonic()
        self._open = False

    def _flush(self, model: str | None = None) -> None:
        """Hand buffered envelope rows and poses to the sinks (all, or only ``model``'s poses)."""
        if model is not None:
            buf = self._pose_buf.pop(model, None)
            if buf:
                self.inner.write_poses(model, np.concatenate([b[0] for b in buf]),
                                       {c: np.concatenate([b[1][c] for b in buf]) for c in POSE_COLUMNS})
            return
        for m in list(self._pose_buf):
            self._flush(m)
        for key, buf in self._env_buf.items():
            if buf:
                self.inner.write_envelope(key, {c: np.concatenate([b[c] for b in buf]) for c in buf[0]})
        self._env_buf = {}
        self._buffered = 0
        self._last_flush = time.monotonic()

    def _maybe_flush(self) -> None:
        if self._buffered >= self.FLUSH_ROWS or time.monotonic() - self._last_flush >= self.FLUSH_S:
            self._flush()

    # -- lifecycle -------------------------------------------------------------------------------
    def open(self) -> None:
        self.inner.open()
        self._open = True

    def close(self, status: str = "complete") -> None:
        """Write the last (partial) envelope window of every stream, then close the sinks."""
        if not self._open:
            return
        self._open = False
        try:
            for key, red in self._reducers.items():
                rows = red.finish()
                if rows["t_mid_s"].size:
                    self._env_buf.setdefault(key, []).append({**rows, **_envelope_derived(rows, self._ref.get(key, {}))})
            self._flush()
        finally:
            self.inner.close(status)

    # -- recording -------------------------------------------------------------------------------
    def set_meshes(self, model: str, primary, secondary) -> None:
        self.inner.set_meshes(model, primary, secondary)

    def _reduce(self, key: str, t: np.ndarray, cols: Mapping[str, np.ndarray]) -> None:
        from fidelity.envelope import ENVELOPE_BASE_COLUMNS, EnvelopeReducer

        red = self._reducers.get(key)
        if red is None:
            names = [c for c in ENVELOPE_BASE_COLUMNS if c in cols]
            if key == "diff":  # every difference column (degrees are derived from the radians)
                names += [c for c in cols if c not in names and not c.endswith("_deg")]
            if not names:
                return
            red = self._reducers[key] = EnvelopeReducer(self.plan.envelope_window_s, 0.0, names,
                                                        t_end_s=self.plan.duration_s)
        rows = red.update(t, cols)
        if rows["t_mid_s"].size:
            self._env_buf.setdefault(key, []).append({**rows, **_envelope_derived(rows, self._ref.get(key, {}))})
            self._buffered += int(rows["t_mid_s"].size)

    def write_batch(self, model: str, t, columns: Mapping[str, np.ndarray]) -> None:
        """Envelope of every sample; full-rate samples in the windows; one pose per envelope window
        elsewhere."""
        t = np.ascontiguousarray(t, dtype=np.float64)
        if t.ndim != 1 or t.size == 0:
            raise RecordError(f"write_batch({model!r}): t must be a non-empty 1-D array")
        if model not in self._ref:  # values at the first recorded sample (t = 0 of the run)
            self._ref[model] = {c: float(np.asarray(columns[c], float)[0]) for c in CHANGE_COLUMNS if c in columns}
        cols = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items() if k != "t_s"}
        self._reduce(model, t, cols)
        W = self.plan.envelope_window_s
        for a, b, full in _segments(self.plan.full_rate_mask(t)):
            if full:
                self._flush(model)  # poses before later full-rate samples (time order per channel)
                seg = {k: v[a:b] for k, v in cols.items()}
                seg.update(derived_columns(seg, self._ref[model]))
                self.inner.write_batch(model, t[a:b], seg)
                continue
            if not all(c in cols for c in POSE_COLUMNS):
                continue
            k = np.floor(t[a:b] / W).astype(np.int64)
            first = np.concatenate([[True], k[1:] != k[:-1]]) & (k > self._pose_k.get(model, -1))
            idx = np.flatnonzero(first) + a
            if idx.size:
                self._pose_buf.setdefault(model, []).append((t[idx], {c: cols[c][idx] for c in POSE_COLUMNS}))
                self._buffered += int(idx.size)
                self._pose_k[model] = int(k[idx[-1] - a])
        self._maybe_flush()

    def log_differences(self, t, columns: Mapping[str, np.ndarray]) -> None:
        """Differences: envelope of every sample, full rate inside the windows."""
        t = np.ascontiguousarray(t, dtype=np.float64)
        if t.ndim != 1 or t.size == 0:
            raise RecordError("log_differences: t must be a non-empty 1-D array")
        cols = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items() if k != "t_s"}
        cols.update({c[:-4] + "_deg": cols[c] * RAD_TO_DEG for c in ANGLE_COLUMNS if c in cols})
        self._reduce("diff", t, cols)
        mask = self.plan.full_rate_mask(t)
        for a, b, full in _segments(mask):
            if full:
                self.inner.log_differences(t[a:b], {k: v[a:b] for k, v in cols.items()})
        self._maybe_flush()


def open_recording(*, mcap: str | os.PathLike | None, rrd: str | os.PathLike | None, models: Sequence[str],
                   plan: RecordingPlan, metadata: Mapping[str, Any], compression: str | None = "zstd",
                   state_encoding: str = "protobuf", recording_name: str | None = None,
                   layout: bool = True) -> WindowedRecorder:
    """Sinks for ``mcap`` / ``rrd`` (either may be None) behind a :class:`WindowedRecorder` (not yet
    open; use it as a context manager), and the Foxglove layout ``<mcap stem>.foxglove.json``.

    ``models``: the model names the run records (blueprint and layout show them side by side);
    ``compression``: MCAP chunk compression ("zstd", "lz4" or None); ``recording_name``: the name the
    Rerun viewer lists (default from the metadata's scenario).
    """
    from .foxglove_layout import write_foxglove_layout
    from .mcap_sink import McapRecorder
    from .rerun_sink import RerunRecorder

    md = dict(metadata)
    md["recording_plan"] = plan.describe()
    md["envelope_window_s"] = plan.envelope_window_s
    md["epoch_ns"] = plan.epoch_ns
    recs = []
    if mcap is not None:
        recs.append(McapRecorder(mcap, md, state_encoding=state_encoding, compression=compression,
                                 epoch_ns=plan.epoch_ns, time_scale=plan.mcap_time_scale))
    if rrd is not None:
        name = recording_name or " ".join(str(md[k]) for k in ("kind", "scenario") if k in md) or None
        recs.append(RerunRecorder(rrd, md, models=tuple(models), plan=plan, recording_name=name))
    if not recs:
        raise RecordError("open_recording: give mcap and/or rrd")
    if mcap is not None and layout:
        write_foxglove_layout(Path(mcap).with_suffix(".foxglove.json"), tuple(models), plan)
    return WindowedRecorder(MultiRecorder(recs), plan)
