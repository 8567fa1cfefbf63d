"""The :class:`Recorder` protocol, the file-recorder base (lifecycle, checks, atomic rename)
and the fan-out :class:`MultiRecorder`."""

from __future__ import annotations

import os
import time
from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from .columns import (_POSE_COLUMNS, RecordError, _check_batch, _metadata_strings, _partial_path)


@runtime_checkable
class Recorder(Protocol):
    """A sink for a run's samples. Usable as a context manager (``open`` / ``close``)."""

    def open(self) -> None: ...

    def write_batch(self, model: str, t: np.ndarray, columns: Mapping[str, np.ndarray]) -> None:
        ...

    def set_meshes(self, model: str, primary: tuple[np.ndarray, np.ndarray],
                   secondary: tuple[np.ndarray, np.ndarray]) -> None: ...

    def log_differences(self, t: np.ndarray, columns: Mapping[str, np.ndarray]) -> None: ...

    def close(self, status: str = "complete") -> None: ...

    def __enter__(self) -> "Recorder": ...

    def __exit__(self, exc_type, exc, tb) -> bool: ...


class _FileRecorder:
    """Common state handling: open/close, per-model bookkeeping, partial-file rename."""

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None):
        self.path, self.partial_path = _partial_path(path)
        self.metadata = _metadata_strings(metadata)
        self._state = "new"
        self._columns: dict[str, tuple[str, ...]] = {}
        self._last_t: dict[str, float] = {}
        self._count: dict[str, int] = {}
        self._meshes_set: set[str] = set()

    # -- lifecycle --------------------------------------------------------------------------
    def open(self) -> None:
        if self._state != "new":
            raise RecordError(f"{type(self).__name__}({self.path}) is already {self._state}")
        self._open()
        self._state = "open"

    def close(self, status: str = "complete") -> None:
        """Finish the file and rename ``<path>.partial`` -> ``<path>``. Idempotent."""
        if self._state != "open":
            return
        self._state = "closed"
        self._close(str(status))
        os.replace(self.partial_path, self.path)

    def __enter__(self):
        if self._state == "new":
            self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close("complete" if exc_type is None else f"interrupted: {exc_type.__name__}")
        return False

    def _require_open(self) -> None:
        if self._state != "open":
            raise RecordError(f"{type(self).__name__}({self.path}) is {self._state}, not open")

    # -- checks -----------------------------------------------------------------------------
    def _prepare(self, key: str, t, columns, *, strict: bool, what: str):
        self._require_open()
        t, cols = _check_batch(t, columns, what=what, strict_names=strict,
                               last_t=self._last_t.get(key))
        names = tuple(cols)
        known = self._columns.get(key)
        if known is None:
            if strict:
                missing = [c for c in _POSE_COLUMNS if c not in cols]
                if missing:
                    raise RecordError(f"{what}: missing column(s) {missing} needed for the "
                                      f"body poses")
            self._columns[key] = names
        elif set(names) != set(known):
            raise RecordError(f"{what}: column set changed; missing "
                              f"{sorted(set(known) - set(names))}, extra "
                              f"{sorted(set(names) - set(known))}")
        return t, cols, self._columns[key]

    def _prepare_envelope(self, model: str, env: Mapping[str, Any]) -> tuple[np.ndarray, dict]:
        """Validate an envelope table (``t_mid_s`` increasing, after the previous one; every column
        the same length); return (t_mid [s], float64 columns without t_mid_s)."""
        self._require_open()
        if not isinstance(env, Mapping) or "t_mid_s" not in env:
            raise RecordError(f"write_envelope({model!r}): envelope must be a mapping with 't_mid_s'")
        key = f"{model}:envelope"
        t, cols = _check_batch(env["t_mid_s"], {k: v for k, v in env.items() if k != "t_mid_s"},
                               what=f"write_envelope({model!r})", strict_names=False, last_t=self._last_t.get(key))
        known = self._columns.setdefault(key, tuple(cols))
        if set(known) != set(cols):
            raise RecordError(f"write_envelope({model!r}): column set changed")
        return t, {k: cols[k] for k in known}

    def _done(self, key: str, t: np.ndarray) -> None:
        self._last_t[key] = float(t[-1])
        self._count[key] = self._count.get(key, 0) + int(t.size)

    def _open(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _close(self, status: str) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


def _poses(cols: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R [m] (n,3), qA xyzw (n,4), qB xyzw (n,4)) from the contract columns."""
    r = np.column_stack([cols["rx_m"], cols["ry_m"], cols["rz_m"]])
    qa = np.column_stack([cols["qA_x"], cols["qA_y"], cols["qA_z"], cols["qA_w"]])
    qb = np.column_stack([cols["qB_x"], cols["qB_y"], cols["qB_z"], cols["qB_w"]])
    for name, a in (("rx_m/ry_m/rz_m", r), ("qA_*", qa), ("qB_*", qb)):
        if not np.all(np.isfinite(a)):
            raise RecordError(f"pose columns {name} contain non-finite values")
    return r, qa, qb


class RecorderContext:
    """``with rec:`` opens the recorder and closes it with status "complete", or "interrupted: <Exception>"."""

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close("complete" if exc_type is None else f"interrupted: {exc_type.__name__}")
        return False


class MultiRecorder(RecorderContext):
    """Forward every call to several recorders; ``close`` closes all even if one fails."""

    def __init__(self, recorders: Sequence[Recorder]):
        recorders = list(recorders)
        for i, r in enumerate(recorders):
            if not isinstance(r, Recorder):
                raise RecordError(f"recorders[{i}] ({type(r).__name__}) is not a Recorder")
        self.recorders = recorders

    def open(self) -> None:
        opened = []
        try:
            for r in self.recorders:
                r.open()
                opened.append(r)
        except BaseException:
            for r in opened:
                r.close("failed to open")
            raise

    def write_batch(self, model, t, columns) -> None:
        for r in self.recorders:
            r.write_batch(model, t, columns)

    def set_meshes(self, model, primary, secondary) -> None:
        for r in self.recorders:
            r.set_meshes(model, primary, secondary)

    def log_differences(self, t, columns) -> None:
        for r in self.recorders:
            r.log_differences(t, columns)

    def write_envelope(self, model, envelope) -> None:
        """Forward an envelope table to every sink that records envelopes."""
        for r in self.recorders:
            if hasattr(r, "write_envelope"):
                r.write_envelope(model, envelope)

    def write_poses(self, model, t, columns) -> None:
        """Forward body poses (no scalar series) to every sink that records poses."""
        for r in self.recorders:
            if hasattr(r, "write_poses"):
                r.write_poses(model, t, columns)

    def close(self, status: str = "complete") -> None:
        first: BaseException | None = None
        for r in self.recorders:
            try:
                r.close(status)
            except BaseException as exc:  # noqa: BLE001 - re-raised below after closing all
                first = first or exc
        if first is not None:
            raise first


class TimedRecorder:
    """Forward every call to the recorder ``inner``, adding the wall time spent in it to
    ``self.seconds`` (the recording overhead reported by ``fidelity compare`` and the benches)."""

    def __init__(self, inner):
        self.inner, self.seconds = inner, 0.0

    def __getattr__(self, name):
        fn = getattr(self.inner, name)
        if not callable(fn):
            return fn

        def call(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.seconds += time.perf_counter() - t0
        return call
