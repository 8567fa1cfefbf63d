"""Resumable parameter-sweep engine behind the standard ``concurrent.futures.Executor`` interface.

One call, :func:`run_sweep`, evaluates ``func(point)`` for every point (a dict of JSON-serialisable
parameters) on

* a local :class:`concurrent.futures.ProcessPoolExecutor` (default, ``workers`` processes),
* a dask.distributed cluster, ``scheduler="tcp://host:8786"`` (``Client(scheduler).get_executor()``;
  dask is imported lazily, only here — DESIGN.md layering), or
* any ``concurrent.futures.Executor`` passed as ``executor`` (e.g. a dask ``LocalCluster`` client's
  executor); the caller keeps ownership of it.

Store layout (``store_dir``)::

    sweep.json            manifest: format, function, points (index, key, params), status counts
    points/<key>.json     one record per finished point, written atomically (tmp file + os.replace)

The key of a point is the first 20 hex digits of the SHA-256 of its canonical JSON (sorted keys,
no whitespace; numpy scalars and arrays converted to Python numbers and lists), so it does not
depend on dict order or on numpy-vs-Python number types. A record holds ``status`` ("done" or
"failed"), ``result`` (the dict returned by ``func``, JSON-converted; floats round-trip exactly,
non-finite floats are written as the JSON extensions NaN/Infinity), or ``error`` (type, message,
traceback), plus timing, host, pid, session id and attempt number.

Behaviour
---------
* Resume: points with a stored "done" record are never recomputed; "failed" ones only with
  ``retry_failed=True``.
* A point whose function raises is recorded as failed; the sweep completes the others.
* Ctrl-C (KeyboardInterrupt): pending points are cancelled, points still running are waited for
  and stored (a second Ctrl-C abandons them), everything stored is kept, and :func:`run_sweep`
  returns normally with ``SweepResult.interrupted = True`` (rerun to resume). A broken executor
  (a worker process died) stops the sweep the same way, with ``SweepResult.stop_reason`` set.
* Progress on stderr: points done/total, failures, elapsed time and estimated time left (from the
  mean wall time per point finished in this session); rewritten in place on a TTY, otherwise one
  line every ``progress_interval`` seconds (default 5 s) and a final line.

``func`` must be a picklable module-level function ``func(point: dict) -> dict``.
"""

from __future__ import annotations

import concurrent.futures as cf
import datetime as _dt
import hashlib
import json
import math
import os
import pickle
import socket
import sys
import time
import traceback
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "SWEEP_FORMAT",
    "SweepInputError",
    "SweepStoreError",
    "PointRecord",
    "SweepResult",
    "point_key",
    "canonical_json",
    "run_sweep",
    "load_sweep",
]

#: Format tag written into the manifest and every point record.
SWEEP_FORMAT = "fidelity-sweep/1"
_KEY_HEX_DIGITS = 20
_MANIFEST = "sweep.json"
_POINTS_DIR = "points"
_RESERVED_COLUMNS = ("index", "key", "status", "error_type", "error_message", "duration_s")


class SweepInputError(ValueError):
    """Invalid argument to :func:`run_sweep`; the message names the argument."""


class SweepStoreError(RuntimeError):
    """The store directory is inconsistent with the requested sweep (names the file)."""


# ----------------------------------------------------------------------------- JSON helpers

def _jsonable(obj: Any, where: str) -> Any:
    """Convert ``obj`` to plain JSON types (dict/list/str/int/float/bool/None).

    numpy scalars -> Python numbers, numpy arrays and tuples -> lists. Raises TypeError naming the
    location ``where`` for anything else.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return float(obj)
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{where}: dict keys must be str, got {k!r}")
            out[k] = _jsonable(v, f"{where}.{k}")
        return out
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    # numpy without importing it here (the engine itself needs only the stdlib)
    tolist = getattr(obj, "tolist", None)
    if callable(tolist) and type(obj).__module__ == "numpy":
        return _jsonable(tolist(), where)
    raise TypeError(f"{where}: value of type {type(obj).__name__} is not JSON-serialisable")


def canonical_json(point: Mapping) -> str:
    """Canonical JSON of a point: sorted keys, no whitespace, numpy converted, NaN/inf refused."""
    return json.dumps(_jsonable(point, "point"), sort_keys=True, separators=(",", ":"),
                      allow_nan=False)


def point_key(point: Mapping) -> str:
    """Stable key of a point: first 20 hex digits of SHA-256 of :func:`canonical_json`."""
    return hashlib.sha256(canonical_json(point).encode("utf-8")).hexdigest()[:_KEY_HEX_DIGITS]


def _utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def _atomic_write_json(path: Path, obj: Any) -> None:
    """Write JSON to ``path`` atomically: temporary file in the same directory, fsync, os.replace."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(obj, fh, indent=1)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise


# ----------------------------------------------------------------------------- worker side

def _execute_point(func: Callable[[dict], Mapping], params: dict) -> dict:
    """Run one point in the worker. Never raises for errors of ``func``: they become a record."""
    started = _utc_now()
    t0 = time.perf_counter()
    try:
        out = func(dict(params))
        if not isinstance(out, Mapping):
            raise TypeError(f"point function must return a dict, got {type(out).__name__}")
        result = _jsonable(out, "result")
        json.dumps(result)  # proves serialisability here, in the worker, with a traceback
        status, error = "done", None
    except Exception as exc:  # KeyboardInterrupt/SystemExit propagate: not a point failure
        status, result = "failed", None
        error = {"type": f"{type(exc).__module__}.{type(exc).__qualname__}",
                 "message": str(exc), "traceback": traceback.format_exc()}
    return {"status": status, "result": result, "error": error,
            "duration_s": time.perf_counter() - t0, "started_utc": started,
            "finished_utc": _utc_now(), "host": socket.gethostname(), "pid": os.getpid()}


# ----------------------------------------------------------------------------- results

@dataclass(frozen=True)
class PointRecord:
    """One point of a sweep, in the state found in (or written to) the store.

    ``status`` is "done", "failed" or "pending" (never finished). ``result`` is the JSON-converted
    dict returned by the point function (None unless done); ``error`` is a dict with keys
    ``type``, ``message``, ``traceback`` (None unless failed). ``duration_s`` is the function's wall
    time [s] in the worker; ``session`` identifies the :func:`run_sweep` call that computed it.
    """

    index: int
    key: str
    params: dict
    status: str
    result: dict | None = None
    error: dict | None = None
    duration_s: float | None = None
    finished_utc: str | None = None
    session: str | None = None
    attempt: int = 0


@dataclass(frozen=True)
class SweepResult:
    """Outcome of :func:`run_sweep` or :func:`load_sweep` (records in the original point order)."""

    store_dir: Path
    records: tuple[PointRecord, ...]
    session: str
    n_computed: int = 0
    elapsed_s: float = 0.0
    interrupted: bool = False
    stop_reason: str | None = None

    @property
    def n_done(self) -> int:
        return sum(r.status == "done" for r in self.records)

    @property
    def n_failed(self) -> int:
        return sum(r.status == "failed" for r in self.records)

    @property
    def n_pending(self) -> int:
        return sum(r.status == "pending" for r in self.records)

    @property
    def complete(self) -> bool:
        """True when no point is pending (failed points count as finished)."""
        return self.n_pending == 0

    def failures(self) -> list[PointRecord]:
        """Records of the failed points."""
        return [r for r in self.records if r.status == "failed"]

    def table(self, format: str = "rows"):
        """One row per point, in the original point order.

        Columns: ``index, key, status``, the point's parameters, the result's entries (a result
        entry whose name collides with a parameter or a reserved column is renamed
        ``result.<name>``), ``error_type, error_message, duration_s``. Missing values are None.

        Parameters
        ----------
        format : {"rows", "arrow"}
            "rows": list of dicts; "arrow": a ``pyarrow.Table`` (pyarrow imported lazily).
        """
        if format not in ("rows", "arrow"):
            raise SweepInputError(f"format must be 'rows' or 'arrow', got {format!r}")
        rows = []
        for r in self.records:
            row: dict[str, Any] = {"index": r.index, "key": r.key, "status": r.status}
            row.update(r.params)
            for k, v in (r.result or {}).items():
                name = k if (k not in r.params and k not in _RESERVED_COLUMNS) else f"result.{k}"
                row[name] = v
            row["error_type"] = r.error["type"] if r.error else None
            row["error_message"] = r.error["message"] if r.error else None
            row["duration_s"] = r.duration_s
            rows.append(row)
        columns: dict[str, None] = {}
        for row in rows:
            for k in row:
                columns.setdefault(k, None)
        # error/duration columns last, whatever order the rows introduced them in
        tail = ("error_type", "error_message", "duration_s")
        order = [c for c in columns if c not in tail] + list(tail)
        rows = [{c: row.get(c) for c in order} for row in rows]
        if format == "rows":
            return rows
        import pyarrow as pa

        return pa.Table.from_pylist(rows)


# ----------------------------------------------------------------------------- progress

def _hms(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    return f"{s // 3600:d}:{(s // 60) % 60:02d}:{s % 60:02d}"


class _Progress:
    """Sweep progress line (fidelity.sinks.ProgressLine: in place on a TTY, else one line every
    ``interval`` s)."""

    def __init__(self, total: int, enabled: bool, interval: float | None, stream=None):
        from fidelity.sinks import ProgressLine

        self.total = total
        self.enabled = enabled
        self.out = ProgressLine(stream, interval)
        self.interval = self.out.interval
        self.t0 = time.monotonic()

    def line(self, done: int, failed: int, n_session: int) -> str:
        elapsed = time.monotonic() - self.t0
        remaining = self.total - done - failed
        eta = remaining * elapsed / n_session if n_session else (0.0 if remaining == 0 else None)
        return (f"sweep {done + failed}/{self.total} finished ({failed} failed) | "
                f"elapsed {_hms(elapsed)} | left {_hms(eta)}")

    def update(self, done: int, failed: int, n_session: int, force: bool = False) -> None:
        if self.enabled and (force or self.out.due()):
            self.out.show(self.line(done, failed, n_session))

    def message(self, text: str) -> None:
        if not self.enabled:
            return
        self.out.end()
        self.out.width = 0
        self.out.stream.write(text + "\n")
        self.out.stream.flush()

    def close(self, done: int, failed: int, n_session: int) -> None:
        if not self.enabled:
            return
        self.update(done, failed, n_session, force=True)
        self.out.end()


# ----------------------------------------------------------------------------- store

def _func_name(func: Callable) -> str:
    return f"{getattr(func, '__module__', '?')}:{getattr(func, '__qualname__', repr(func))}"


def _read_record(path: Path) -> dict | None:
    """Stored record, or None if absent or unreadable (a torn file cannot occur with atomic
    writes, but a hand-edited or foreign file is treated as not finished)."""
    try:
        with open(path, encoding="utf-8") as fh:
            rec = json.load(fh)
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        print(f"sweep: ignoring unreadable record {path}", file=sys.stderr)
        return None
    if not isinstance(rec, dict) or rec.get("format") != SWEEP_FORMAT:
        print(f"sweep: ignoring record with unknown format {path}", file=sys.stderr)
        return None
    return rec


def _record_from_stored(index: int, key: str, params: dict, rec: dict | None) -> PointRecord:
    if rec is None:
        return PointRecord(index=index, key=key, params=params, status="pending")
    return PointRecord(index=index, key=key, params=params, status=rec["status"],
                       result=rec.get("result"), error=rec.get("error"),
                       duration_s=rec.get("duration_s"), finished_utc=rec.get("finished_utc"),
                       session=rec.get("session"), attempt=int(rec.get("attempt", 1)))


def _validate_points(points) -> list[tuple[int, str, dict]]:
    if isinstance(points, (str, bytes, Mapping)) or not isinstance(points, Sequence):
        raise SweepInputError("points must be a list of dicts")
    out = []
    seen: dict[str, int] = {}
    for i, p in enumerate(points):
        if not isinstance(p, Mapping):
            raise SweepInputError(f"points[{i}] must be a dict, got {type(p).__name__}")
        try:
            params = json.loads(canonical_json(p))
        except (TypeError, ValueError) as exc:
            raise SweepInputError(f"points[{i}] is not JSON-serialisable (finite numbers, str, "
                                  f"bool, None, lists, dicts): {exc}") from exc
        key = point_key(params)
        if key in seen:
            raise SweepInputError(f"points[{i}] duplicates points[{seen[key]}] ({params})")
        seen[key] = i
        out.append((i, key, params))
    return out


def _write_manifest(store: Path, func_name: str, items, records: dict[str, PointRecord],
                    created: str | None) -> None:
    counts = {"done": 0, "failed": 0, "pending": 0}
    for _, key, _ in items:
        counts[records[key].status] += 1
    manifest = {"format": SWEEP_FORMAT, "func": func_name, "created_utc": created or _utc_now(),
                "updated_utc": _utc_now(), "n_points": len(items), "status": counts,
                "points": [{"index": i, "key": k, "params": p} for i, k, p in items]}
    _atomic_write_json(store / _MANIFEST, manifest)


def _read_manifest(store: Path) -> dict | None:
    path = store / _MANIFEST
    try:
        with open(path, encoding="utf-8") as fh:
            manifest = json.load(fh)
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise SweepStoreError(f"cannot read manifest {path}: {exc}") from exc
    if manifest.get("format") != SWEEP_FORMAT:
        raise SweepStoreError(f"{path} has format {manifest.get('format')!r}, expected {SWEEP_FORMAT!r}")
    return manifest


def load_sweep(store_dir) -> SweepResult:
    """Read a sweep store (manifest + point records) without computing anything."""
    store = Path(store_dir)
    manifest = _read_manifest(store)
    if manifest is None:
        raise SweepStoreError(f"no {_MANIFEST} in {store}")
    records = []
    for entry in manifest["points"]:
        rec = _read_record(store / _POINTS_DIR / f"{entry['key']}.json")
        records.append(_record_from_stored(entry["index"], entry["key"], entry["params"], rec))
    return SweepResult(store_dir=store, records=tuple(records), session="")


# ----------------------------------------------------------------------------- the engine

def run_sweep(points: list[dict], func: Callable[[dict], dict], store_dir, executor=None,
              workers: int | None = None, scheduler: str | None = None, progress: bool = True,
              retry_failed: bool = False, progress_interval: float | None = None) -> SweepResult:
    """Evaluate ``func(point)`` for every point, storing each result as soon as it finishes.

    Parameters
    ----------
    points : list of dict
        Parameter sets (str keys; finite numbers, str, bool, None, lists, dicts; numpy scalars and
        arrays are accepted and converted). Must be distinct.
    func : callable
        Picklable module-level function ``func(point) -> dict``; the dict may hold numbers,
        strings, lists and (small) numpy arrays, stored as JSON lists.
    store_dir : path-like
        Directory of the store (created if needed); see the module docstring for the layout.
    executor : concurrent.futures.Executor, optional
        Executor to use (not shut down here). Excludes ``workers`` and ``scheduler``.
    workers : int, optional
        Processes of the default local ProcessPoolExecutor (default ``os.cpu_count()``).
    scheduler : str, optional
        Address of a dask.distributed scheduler, e.g. ``"tcp://host:8786"``; a Client is opened and
        closed here.
    progress : bool
        Show the progress line on stderr.
    retry_failed : bool
        Recompute points whose stored record is "failed" (default: keep the failure).
    progress_interval : float, optional
        Seconds between progress lines (default 0.2 on a TTY, 5 otherwise).

    Returns
    -------
    SweepResult
        Records of all points in the original order; ``interrupted``/``stop_reason`` tell whether
        the sweep stopped early (Ctrl-C or broken executor). Rerunning resumes.

    Raises
    ------
    SweepInputError
        Bad arguments (names the argument).
    SweepStoreError
        ``store_dir`` holds a sweep of a different function.
    """
    items = _validate_points(points)
    if not callable(func):
        raise SweepInputError("func must be callable")
    try:
        pickle.dumps(func)
    except Exception as exc:
        raise SweepInputError(f"func must be a picklable module-level function, got {func!r}: {exc}") from exc
    if executor is not None and not isinstance(executor, cf.Executor):
        raise SweepInputError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    if executor is not None and (scheduler is not None or workers is not None):
        raise SweepInputError("executor excludes workers and scheduler")
    if scheduler is not None and workers is not None:
        raise SweepInputError("workers applies only to the local ProcessPoolExecutor, not to scheduler")
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise SweepInputError(f"workers must be a positive int, got {workers!r}")
    if scheduler is not None and not isinstance(scheduler, str):
        raise SweepInputError(f"scheduler must be an address string like 'tcp://host:8786', got {scheduler!r}")
    if progress_interval is not None and not (progress_interval > 0):
        raise SweepInputError(f"progress_interval must be > 0, got {progress_interval!r}")

    store = Path(store_dir)
    (store / _POINTS_DIR).mkdir(parents=True, exist_ok=True)
    fname = _func_name(func)
    manifest = _read_manifest(store)
    if manifest is not None and manifest.get("func") != fname:
        raise SweepStoreError(f"{store / _MANIFEST} belongs to function {manifest.get('func')!r}, not "
                              f"{fname!r}; use another store_dir")
    created = manifest.get("created_utc") if manifest else None

    session = f"{_dt.datetime.now(_dt.timezone.utc):%Y%m%dT%H%M%S}-{uuid.uuid4().hex[:8]}"
    records: dict[str, PointRecord] = {}
    todo: list[tuple[int, str, dict, int]] = []
    for i, key, params in items:
        rec = _read_record(store / _POINTS_DIR / f"{key}.json")
        if rec is not None and rec.get("params") != params:
            raise SweepStoreError(f"{store / _POINTS_DIR / (key + '.json')} holds other parameters "
                                  f"than points[{i}]")
        record = _record_from_stored(i, key, params, rec)
        records[key] = record
        if record.status == "pending" or (record.status == "failed" and retry_failed):
            todo.append((i, key, params, record.attempt + 1))
    _write_manifest(store, fname, items, records, created)

    n_done = sum(r.status == "done" for r in records.values())
    n_failed = sum(r.status == "failed" for r in records.values())
    n_failed -= sum(1 for _, key, _, _ in todo if records[key].status == "failed")
    bar = _Progress(len(items), progress, progress_interval)
    t_start = time.monotonic()
    n_session = 0
    interrupted = False
    stop_reason = None

    def store_outcome(fut, meta) -> bool:
        """Store a finished future; False if it did not produce a record (cancelled/interrupted)."""
        nonlocal n_done, n_failed, n_session, stop_reason
        i, key, params, attempt = meta
        if fut.cancelled():
            return False
        exc = fut.exception()
        if isinstance(exc, (KeyboardInterrupt, SystemExit, cf.CancelledError)):
            return False
        if isinstance(exc, cf.BrokenExecutor):
            stop_reason = stop_reason or f"executor broke ({type(exc).__name__}: {exc})"
            return False
        if exc is not None:  # the executor could not run or return the task (e.g. pickling)
            out = {"status": "failed", "result": None, "duration_s": None, "started_utc": None,
                   "finished_utc": _utc_now(), "host": None, "pid": None,
                   "error": {"type": f"{type(exc).__module__}.{type(exc).__qualname__}",
                             "message": str(exc),
                             "traceback": "".join(traceback.format_exception(exc))}}
        else:
            out = fut.result()
        rec = {"format": SWEEP_FORMAT, "key": key, "index": i, "params": params,
               "func": fname, "session": session, "attempt": attempt, **out}
        _atomic_write_json(store / _POINTS_DIR / f"{key}.json", rec)
        records[key] = _record_from_stored(i, key, params, rec)
        n_session += 1
        if out["status"] == "done":
            n_done += 1
        else:
            n_failed += 1
        return True

    own_executor = None
    client = None
    futures: dict[cf.Future, tuple] = {}
    pending: set = set()
    try:
        if todo:
            if executor is None:
                if scheduler is not None:
                    from dask.distributed import Client  # lazy: dask only here (DESIGN.md)

                    client = Client(scheduler)
                    executor = client.get_executor(pure=False)
                else:
                    own_executor = cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1)
                    executor = own_executor
            for meta in todo:
                fut = executor.submit(_execute_point, func, meta[2])
                futures[fut] = meta
                pending.add(fut)
        bar.update(n_done, n_failed, n_session, force=True)
        while pending and stop_reason is None:
            done, pending = cf.wait(pending, timeout=min(bar.interval, 1.0),
                                    return_when=cf.FIRST_COMPLETED)
            for fut in done:
                store_outcome(fut, futures[fut])
            bar.update(n_done, n_failed, n_session)
    except KeyboardInterrupt:
        interrupted = True
        stop_reason = "interrupted (KeyboardInterrupt)"
    except BaseException as exc:  # an error of the engine itself: clean up, then re-raise
        stop_reason = f"error ({type(exc).__name__}: {exc})"
        raise
    finally:
        if pending:
            for fut in pending:
                fut.cancel()
            running = {f for f in pending if not f.cancelled()}
            if running and stop_reason is not None and not stop_reason.startswith("error"):
                bar.message(f"sweep: {stop_reason}; waiting for {len(running)} point(s) already "
                            f"handed to workers to finish (Ctrl-C again to abandon them)")
                try:
                    for fut in cf.as_completed(running):
                        store_outcome(fut, futures[fut])
                except KeyboardInterrupt:
                    pass
        if own_executor is not None:
            own_executor.shutdown(wait=not interrupted, cancel_futures=True)
        if client is not None:
            client.close()
        try:
            _write_manifest(store, fname, items, records, created)
        finally:
            bar.close(n_done, n_failed, n_session)

    result = SweepResult(store_dir=store, records=tuple(records[k] for _, k, _ in items),
                         session=session, n_computed=n_session,
                         elapsed_s=time.monotonic() - t_start,
                         interrupted=stop_reason is not None, stop_reason=stop_reason)
    if result.interrupted:
        bar.message(f"sweep: stopped early: {stop_reason}; {result.n_done} done, {result.n_failed} "
                    f"failed, {result.n_pending} pending are kept in {store}; rerun to resume")
    return result
