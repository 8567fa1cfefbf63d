"""Integrity of a run directory: input-file hashes, a manifest of the part files, checkpoint checks.

A resumed run must give the bit-identical result of an uninterrupted one, or refuse. Three things
can silently break that, and this module guards each of them (issue 10):

* **Inputs.** ``run.json`` stores, for every mesh the run reads, the requested value, the resolved
  source (absolute path, or ``generated:didymos_like_primary`` for the built-in generated shape)
  and the SHA-256 of its content (:func:`resolve_inputs`). :func:`check_inputs` verifies them on
  resume and :func:`pinned_inputs` makes the build use exactly the recorded sources, so that
  ``mesh = "default"`` cannot resolve to another file from another working directory.
* **Parts.** The driver gathers whole chunks into a part file ``parts/part-NNNNNN.parquet``
  (NNNNNN = its first chunk; fidelity.run.PART_ROWS) and after writing it, before the checkpoint,
  its manifest entry ``parts/part-NNNNNN.json`` (:func:`record_part`: first and last chunk, rows,
  first and last time as ``float.hex``, byte size, SHA-256 of the file and the exact integrator
  state after its last chunk). The checkpoint's ``next_chunk`` says which chunks the run holds;
  :func:`verify_parts` checks that the parts tile ``[0, next_chunk)`` without gaps or overlaps and
  every one of them (present, size and checksum, rows and times on the run's sample grid) before
  integrating on resume and before finishing a run, and raises :class:`PartError` naming the bad
  part and how to recover.
* **Checkpoint.** :func:`load_checkpoint` parses and validates ``checkpoint.json`` completely (JSON,
  keys, version, fingerprint, every float decodable and finite, state shape, chunk index in range,
  equal to the state stored with the part that ends at its chunk) before anything is written; a bad one is a
  :class:`CheckpointError` (exit code 2) and nothing on disk changes.

:func:`repair_run` (``fidelity run --resume DIR --repair``) rewinds a run to its last verified part:
it moves the bad part and everything after it into ``DIR/discarded/<UTC time>/`` and rewrites the checkpoint
from the state stored with the last good part; resuming then re-integrates from there, bit-identical.

All errors are :class:`fidelity.config.ConfigError` subclasses, so the CLI maps them to exit code 2.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import time
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from fidelity.config import DEFAULT_MESH, ConfigError, Scenario

__all__ = [
    "CheckpointError",
    "PartError",
    "InputChangedError",
    "GENERATED_DEFAULT",
    "file_sha256",
    "resolve_inputs",
    "check_inputs",
    "pinned_inputs",
    "sidecar_path",
    "record_part",
    "verify_parts",
    "parts_expected",
    "manifest",
    "load_checkpoint",
    "repair_run",
]

#: Resolved-source marker of the generated Didymos-like primary (``polyhedra.shapes.didymos_like_primary``).
GENERATED_DEFAULT = "generated:didymos_like_primary"
SIDECAR_VERSION = 2  # 2: a part holds several chunks (first_chunk, last_chunk)
_BUF = 1 << 20


class CheckpointError(ConfigError):
    """``checkpoint.json`` or ``run.json`` cannot be used (exit code 2; nothing was changed)."""

    def __init__(self, message: str):
        super().__init__("checkpoint", message)


class PartError(ConfigError):
    """A part file of the run is missing, truncated or altered (exit code 2)."""

    def __init__(self, message: str, index: int | None = None):
        self.index = index
        super().__init__("parts", message)


class InputChangedError(ConfigError):
    """An input file of the run is missing or its content changed since the run started."""


# --------------------------------------------------------------------------------------------
# Hashes
# --------------------------------------------------------------------------------------------


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of a file's content."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            b = fh.read(_BUF)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


def _arrays_sha256(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(a.dtype.str.encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# Inputs (meshes)
# --------------------------------------------------------------------------------------------


def _generated_hash() -> str:
    from polyhedra.shapes import didymos_like_primary

    p = didymos_like_primary()
    return _arrays_sha256(np.asarray(p.vertices, float), np.asarray(p.faces))


def _resolve_default() -> str:
    from polyhedra.shapes import radar_primary_path

    p = radar_primary_path()
    return str(Path(p).resolve()) if p is not None else GENERATED_DEFAULT


def _hash_source(src: str) -> str:
    return _generated_hash() if src == GENERATED_DEFAULT else file_sha256(src)


def resolve_inputs(scenario: Scenario) -> dict:
    """Every input file the run reads, resolved and hashed: ``{field: {requested, resolved, sha256}}``.

    ``field`` is ``"primary.mesh"`` / ``"secondary.mesh"``; ``resolved`` is the absolute path of the
    file, or :data:`GENERATED_DEFAULT` when ``mesh = "default"`` falls back to the generated shape (its
    hash is that of the generated vertex and face arrays). The scenario itself is stored in full in
    run.json, so it is no input of a resume; its source file's hash is recorded for provenance.
    """
    out: dict[str, Any] = {}
    for sec in ("primary", "secondary"):
        b = getattr(scenario, sec)
        if b.shape != "polyhedron" or b.mesh is None:
            continue
        src = _resolve_default() if b.mesh == DEFAULT_MESH else str(Path(b.mesh).resolve())
        out[f"{sec}.mesh"] = {"requested": b.mesh, "resolved": src, "sha256": _hash_source(src)}
    s = scenario.source
    if s and not s.startswith(("builtin:", "<")) and os.path.isfile(s):
        out["scenario_file"] = {"requested": s, "resolved": str(Path(s).resolve()), "sha256": file_sha256(s),
                                "provenance_only": True}
    return out


def check_inputs(recorded: Mapping | None) -> None:
    """Refuse a resume whose input files are gone or changed (``InputChangedError``, exit code 2)."""
    if recorded is None:
        raise CheckpointError("run.json records no input hashes (written by an older version); the run "
                              "cannot be resumed with a guarantee of the same inputs. Start it again in a "
                              "new directory")
    for field, rec in recorded.items():
        if rec.get("provenance_only"):
            continue
        src = rec["resolved"]
        if src != GENERATED_DEFAULT and not os.path.isfile(src):
            raise InputChangedError(field, f"input file '{src}' of this run (requested as '{rec['requested']}') "
                                    "no longer exists; restore it to resume (the result would otherwise "
                                    "not be the same run)")
        h = _hash_source(src)
        if h != rec["sha256"]:
            what = "the generated default shape" if src == GENERATED_DEFAULT else f"'{src}'"
            raise InputChangedError(field, f"{what} changed since the run started (SHA-256 {h[:12]}... "
                                    f"!= recorded {rec['sha256'][:12]}...); resuming would mix two different "
                                    "bodies. Restore the original file, or start a new run")


@contextlib.contextmanager
def pinned_inputs(recorded: Mapping | None) -> Iterator[None]:
    """Build inside this context to use exactly the recorded mesh sources: ``mesh = "default"``
    resolves to the recorded radar file or the generated shape, wherever the process runs."""
    from fidelity import setup as _setup

    src = (recorded or {}).get("primary.mesh", {})
    if src.get("requested") != DEFAULT_MESH:
        yield
        return
    with _setup.pinned_default_primary(src["resolved"]):
        yield


# --------------------------------------------------------------------------------------------
# Part manifest
# --------------------------------------------------------------------------------------------


def sidecar_path(out_dir: str | os.PathLike, index: int) -> Path:
    """``DIR/parts/part-NNNNNN.json``: the manifest entry of the part whose first chunk is ``index``."""
    return Path(out_dir) / "parts" / f"part-{index:06d}.json"


def _first_chunk_of(p: Path) -> int | None:
    """First chunk of a part or manifest file named ``part-NNNNNN.*`` (None for other names)."""
    try:
        return int(p.stem.split("-")[1])
    except (IndexError, ValueError):
        return None


#: Files this process wrote or verified: resolved path -> (st_size, st_mtime_ns, st_ino, sha256). A part
#: whose stat is unchanged is not hashed again (the final verification of a run that just wrote its
#: parts costs a stat per part); any deletion, truncation, rewrite or replacement changes the stat.
_VERIFIED: dict[str, tuple] = {}


def _stat_key(p: Path) -> tuple:
    st = p.stat()
    return st.st_size, st.st_mtime_ns, st.st_ino


def _sha_cached(p: Path, use_cache: bool = True) -> str:
    key = str(p.resolve())
    stat = _stat_key(p)
    hit = _VERIFIED.get(key)
    if use_cache and hit is not None and hit[:3] == stat:
        return hit[3]
    h = file_sha256(p)
    _VERIFIED[key] = (*stat, h)
    return h


def record_part(out_dir: str | os.PathLike, first_chunk: int, last_chunk: int, table: Mapping[str, np.ndarray],
                state, sha256: str | None = None) -> None:
    """Write the manifest entry of the part file just written for chunks ``first_chunk..last_chunk``.

    A part holds whole consecutive chunks (fidelity.run buffers them) and is named by its first
    chunk. Call right after the part file is in place and before the checkpoint: first and last
    chunk (inclusive), rows, first/last time (``float.hex``), byte size and SHA-256 of the part
    file, and the exact integrator state after its last chunk (used by :func:`repair_run` and to
    cross-check the checkpoint). ``sha256``: the hash of the bytes the caller has just written
    (computed from them in memory, so the file is not read back), else the file is hashed.
    """
    from fidelity.io_util import atomic_write_json
    from fidelity.output import encode_integrator_state, part_path

    if not 0 <= first_chunk <= last_chunk:
        raise ValueError(f"bad chunk range {first_chunk}..{last_chunk}")
    p = part_path(out_dir, first_chunk)
    t = np.asarray(table["t_s"])
    if sha256 is None:
        sha256 = _sha_cached(p, use_cache=False)
    else:  # the file as written by this process: its stat and hash (verify_parts trusts own writes)
        _VERIFIED[str(p.resolve())] = (*_stat_key(p), sha256)
    atomic_write_json(sidecar_path(out_dir, first_chunk), {
        "sidecar_version": SIDECAR_VERSION, "index": int(first_chunk), "first_chunk": int(first_chunk),
        "last_chunk": int(last_chunk), "file": p.name, "rows": int(t.size),
        "t_first_s": float(t[0]).hex() if t.size else None, "t_last_s": float(t[-1]).hex() if t.size else None,
        "bytes": p.stat().st_size, "sha256": sha256, "state": encode_integrator_state(state)})


def _read_sidecar(out: Path, i: int) -> dict:
    """Manifest entry of the part starting at chunk ``i`` (validated keys and chunk range)."""
    sp = sidecar_path(out, i)
    try:
        with open(sp) as fh:
            d = json.load(fh)
        if not isinstance(d, dict) or d.get("first_chunk") != i or d.get("index") != i:
            raise ValueError("not a manifest entry of this part")
        for k in ("last_chunk", "rows", "bytes", "sha256", "state"):
            if k not in d:
                raise ValueError(f"lacks '{k}'")
        last = d["last_chunk"]
        if not isinstance(last, int) or isinstance(last, bool) or last < i:
            raise ValueError(f"last_chunk = {last!r} is not a chunk index >= {i}")
        return d
    except FileNotFoundError:
        raise PartError(f"manifest entry {sp.name} of part-{i:06d} is missing; the part cannot be verified. "
                        + _recovery(out, i), i) from None
    except (OSError, ValueError) as exc:
        raise PartError(f"manifest entry {sp.name} is unreadable ({exc}). " + _recovery(out, i), i) from None


def _recovery(out: Path, i: int) -> str:
    if i == 0:
        return (f"Recover: restore it from a backup, or run 'fidelity run --resume {out} --repair' to discard "
                "every part and start the integration again from t = 0 (bit-identical)")
    return (f"Recover: restore it from a backup, or run 'fidelity run --resume {out} --repair' to move "
            f"part-{i:06d} and the later parts to {out / 'discarded'}/ and re-integrate from chunk {i}, the "
            "end of the previous part (bit-identical)")


def parts_expected(out_dir: str | os.PathLike) -> int:
    """End of the chunk range the run's parts must tile, ``[0, next_chunk)``, according to its
    checkpoint (0 without one). A part holds one or more whole chunks, so this is a chunk count,
    not the number of part files (:func:`manifest` gives those)."""
    ck = Path(out_dir) / "checkpoint.json"
    if not ck.is_file():
        return 0
    try:
        with open(ck) as fh:
            return int(json.load(fh)["next_chunk"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{ck} is unreadable ({type(exc).__name__}: {exc})") from None


def _part_starts(out: Path) -> set[int]:
    """First chunks of every part file and manifest entry present in ``DIR/parts``."""
    d = out / "parts"
    if not d.is_dir():
        return set()
    starts = {_first_chunk_of(p) for p in d.glob("part-*.parquet")} | {_first_chunk_of(p) for p in d.glob("part-*.json")}
    starts.discard(None)
    return starts


def manifest(out_dir: str | os.PathLike, next_chunk: int) -> list[dict]:
    """Manifest entries of the parts that tile the chunk range ``[0, next_chunk)``, in chunk order.

    Reads the manifest entries only (no part file): the first part must start at chunk 0, each
    next one at the chunk after the previous one's last, and the last one must end at
    ``next_chunk - 1``. A gap (no part starts where the previous one ended), an overlap (a part or
    manifest entry starting inside another part's range) or a part reaching past ``next_chunk`` is a
    :class:`PartError` naming the part. Files starting at or after ``next_chunk`` are ignored (parts
    of a killed run written after its last checkpoint; the resumed run replaces them).
    """
    out = Path(out_dir)
    starts = {k for k in _part_starts(out) if k < next_chunk}
    entries: list[dict] = []
    c = 0
    while c < next_chunk:
        if c not in starts:
            nxt = min([k for k in starts if k > c] + [next_chunk])
            raise PartError(f"part-{c:06d}.parquet is missing: no part holds chunks {c}..{nxt - 1} (neither the "
                            "part file nor its manifest entry exists); the run would have a gap. "
                            + _recovery(out, c), c)
        d = _read_sidecar(out, c)
        last = d["last_chunk"]
        if last >= next_chunk:
            raise PartError(f"part-{c:06d}.parquet claims chunks {c}..{last}, past the checkpoint's next chunk "
                            f"{next_chunk}. " + _recovery(out, c), c)
        inside = sorted(k for k in starts if c < k <= last)
        if inside:
            raise PartError(f"part-{inside[0]:06d} overlaps part-{c:06d}.parquet (chunks {c}..{last}): two parts "
                            f"hold chunk {inside[0]}. " + _recovery(out, c), c)
        entries.append(d)
        c = last + 1
    return entries


def _grid_ok(d: dict, times: np.ndarray, chunk_samples: int, last_part: bool) -> tuple[bool, np.ndarray]:
    """Rows and times of manifest entry ``d`` on the run's sample grid: exactly the samples of its
    chunks (the final part of a run that failed inside its last chunk may stop early, but holds at
    least one sample of that chunk)."""
    first, last = d["first_chunk"], d["last_chunk"]
    grid = times[first * chunk_samples:(last + 1) * chunk_samples]
    rows = d["rows"]
    least = min(grid.size, (last - first) * chunk_samples + 1)
    ok = isinstance(rows, int) and 0 < rows <= grid.size and (rows == grid.size or (last_part and rows >= least))
    if ok:
        ok = (d.get("t_first_s") is not None and float.fromhex(d["t_first_s"]) == grid[0]
              and float.fromhex(d["t_last_s"]) == grid[rows - 1])
    return ok, grid


def verify_parts(out_dir: str | os.PathLike, next_chunk: int, times: np.ndarray | None = None,
                 chunk_samples: int | None = None, trust_own_writes: bool = False) -> list[dict]:
    """Check the parts that hold chunks ``0..next_chunk-1`` of a run; return their manifest entries.

    The manifest entries must tile the chunk range without gaps or overlaps (:func:`manifest`);
    each part must exist, have the recorded byte size and SHA-256, and (with ``times`` = the run's
    sample grid and ``chunk_samples``) hold exactly the samples of its chunks: rows = their share of
    the grid (fewer only in the final part of a failed run), first and last time on the grid.
    Raises :class:`PartError` for the first bad part, naming it and the recovery.
    ``trust_own_writes``: a part this process wrote or hashed, whose size, mtime and inode are
    unchanged since, is not hashed again (used before finishing a run that just wrote its parts).
    """
    from fidelity.output import part_path

    out = Path(out_dir)
    entries = manifest(out, next_chunk)
    for j, d in enumerate(entries):
        i = d["first_chunk"]
        p = part_path(out, i)
        rec = f"recorded: chunks {i}..{d['last_chunk']}, {d['rows']} rows"
        if d.get("t_first_s") is not None:
            rec += f", t = {float.fromhex(d['t_first_s']):.9g} .. {float.fromhex(d['t_last_s']):.9g} s"
        if not p.is_file():
            raise PartError(f"{p.name} is missing ({rec}); the run would have a gap. " + _recovery(out, i), i)
        size = p.stat().st_size
        if size != d["bytes"]:
            raise PartError(f"{p.name} is truncated or altered: {size} bytes, {d['bytes']} recorded "
                            f"({rec}). " + _recovery(out, i), i)
        h = _sha_cached(p, use_cache=trust_own_writes)
        if h != d["sha256"]:
            raise PartError(f"{p.name} is altered: SHA-256 {h[:12]}... != recorded {d['sha256'][:12]}... "
                            f"({rec}). " + _recovery(out, i), i)
        if times is not None and chunk_samples is not None:
            ok, grid = _grid_ok(d, times, chunk_samples, last_part=j == len(entries) - 1)
            if not ok:
                raise PartError(f"{p.name} does not hold chunks {i}..{d['last_chunk']} of this run's sample grid "
                                f"({rec}; expected {grid.size} rows from t = {grid[0] if grid.size else math.nan:.9g} s). "
                                + _recovery(out, i), i)
    return entries


# --------------------------------------------------------------------------------------------
# Checkpoint
# --------------------------------------------------------------------------------------------

_STATUSES = ("running", "completed", "failed")


def read_run_json(out_dir: str | os.PathLike) -> dict:
    """``DIR/run.json`` as a dict; a missing or corrupt file is a :class:`ConfigError` (exit code 2)."""
    p = Path(out_dir) / "run.json"
    if not p.is_file():
        raise ConfigError("resume", f"'{out_dir}' holds no run (run.json missing)")
    try:
        with open(p, encoding="utf-8") as fh:
            meta = json.load(fh)
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{p} is unreadable ({type(exc).__name__}: {exc}); nothing was changed. "
                              "It cannot be rebuilt: start the run again in a new directory") from None
    for k in ("scenario", "model", "fingerprint", "fitted_density"):
        if not isinstance(meta, dict) or k not in meta:
            raise CheckpointError(f"{p} lacks '{k}'; nothing was changed. Start the run again in a new directory")
    return meta


def _decode_state(d: Any, where: str):
    """Decode and validate an encoded IntegratorState (finite numbers, shapes)."""
    from fidelity.output import decode_integrator_state
    from mutual_potential.integrate import IntegratorState
    from mutual_potential.kernels.dop853 import N_INTERP
    from mutual_potential.state import N_STATE

    if not isinstance(d, dict):
        raise ValueError(f"{where}: state is not a table")
    try:
        st = decode_integrator_state(d, IntegratorState)
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise ValueError(f"{where}: state does not decode ({type(exc).__name__}: {exc})") from None
    shapes = {"y": (N_STATE,), "f": (N_STATE,), "scale": (N_STATE,), "dense_y_old": (N_STATE,),
              "dense_F": (N_INTERP, N_STATE)}
    for name, shape in shapes.items():
        v = getattr(st, name)
        if v is None:
            if name in ("y",):
                raise ValueError(f"{where}: state.{name} is missing")
            continue
        if not isinstance(v, np.ndarray) or v.shape != shape:
            raise ValueError(f"{where}: state.{name} has shape {getattr(v, 'shape', None)}, expected {shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{where}: state.{name} holds NaN or infinite values")
    for name in ("t", "h", "dense_t_old", "dense_h"):
        v = getattr(st, name)
        if not isinstance(v, float) or not math.isfinite(v):
            raise ValueError(f"{where}: state.{name} = {v!r} is not a finite number")
    if st.t < 0 or st.h < 0 or st.dense_h < 0:
        raise ValueError(f"{where}: negative time or step in the state")
    for name in ("nfev", "naccept", "nreject"):
        if not isinstance(getattr(st, name), int) or getattr(st, name) < 0:
            raise ValueError(f"{where}: state.{name} is not a non-negative integer")
    return st


def load_checkpoint(out_dir: str | os.PathLike, fingerprint: str, n_chunks: int, version: int):
    """Parse and validate ``DIR/checkpoint.json``; return ``(checkpoint dict, IntegratorState)``.

    Raises :class:`CheckpointError` (exit code 2) for anything that is not a checkpoint of this run:
    unreadable JSON or binary data, missing keys, another version or fingerprint, undecodable hex,
    a short or non-finite state, a chunk index out of range, or a state that differs from the one
    stored with the last part. Nothing is written.
    """
    p = Path(out_dir) / "checkpoint.json"
    fix = (f"Nothing was changed. Recover: 'fidelity run --resume {out_dir} --repair' rebuilds the checkpoint "
           "from the last verified part (bit-identical continuation)")
    try:
        with open(p, encoding="utf-8") as fh:
            ck = json.load(fh)
    except (OSError, ValueError) as exc:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise CheckpointError(f"{p} is not a readable checkpoint ({type(exc).__name__}: {exc}). {fix}") from None
    try:
        if not isinstance(ck, dict):
            raise ValueError("not a JSON table")
        for k in ("checkpoint_version", "fingerprint", "next_chunk", "status", "integrator_status", "message",
                  "wall_time_s", "state"):
            if k not in ck:
                raise ValueError(f"lacks '{k}'")
        if ck["checkpoint_version"] != version:
            raise ValueError(f"checkpoint version {ck['checkpoint_version']!r}, this version reads {version}")
        if ck["fingerprint"] != fingerprint:
            raise ValueError("it belongs to a different run (fingerprint mismatch)")
        nxt = ck["next_chunk"]
        if not isinstance(nxt, int) or isinstance(nxt, bool) or not 0 <= nxt <= n_chunks:
            raise ValueError(f"next_chunk = {nxt!r} is not a chunk index in 0..{n_chunks}")
        if ck["status"] not in _STATUSES:
            raise ValueError(f"unknown status {ck['status']!r}")
        if not isinstance(ck["integrator_status"], int):
            raise ValueError("integrator_status is not an integer")
        wall = float.fromhex(ck["wall_time_s"]) if isinstance(ck["wall_time_s"], str) else None
        if wall is None or not math.isfinite(wall):
            raise ValueError(f"wall_time_s = {ck['wall_time_s']!r} is not a hex float")
        state = _decode_state(ck["state"], "checkpoint")
        if ck.get("parts_removed", False) not in (True, False) or (ck.get("parts_removed") and ck["status"] != "completed"):
            raise ValueError("parts_removed is set, but the run is not completed")
        if ck["status"] == "completed" and nxt != n_chunks:
            raise ValueError(f"status 'completed' but next_chunk = {nxt} of {n_chunks}")
    except (ValueError, TypeError, OverflowError) as exc:
        raise CheckpointError(f"{p} is corrupt: {exc}. {fix}") from None
    if ck["status"] in ("running", "completed") and nxt > 0 and not ck.get("parts_removed"):
        last = manifest(Path(out_dir), nxt)[-1]   # the part that ends with chunk nxt - 1
        if last["state"] != ck["state"]:
            raise CheckpointError(f"{p} is corrupt: its integrator state differs from the state stored with "
                                  f"part-{last['first_chunk']:06d} (chunks {last['first_chunk']}..{nxt - 1}). {fix}")
    return ck, state


# --------------------------------------------------------------------------------------------
# Repair
# --------------------------------------------------------------------------------------------


def repair_run(out_dir: str | os.PathLike, fingerprint: str, n_chunks: int, version: int,
               times: np.ndarray, chunk_samples: int) -> str:
    """Rewind a run to its last verified part; return a one-line description of what was done.

    Walks the parts in chunk order from chunk 0 (each part starts at the chunk after the previous
    one's last) and stops at the first one that is missing, fails the checks of :func:`verify_parts`
    or has no readable manifest entry; moves it and every other part file and manifest entry not in
    the verified chain (later, overlapping or stray ones), ``timeseries.parquet``,
    ``envelope.parquet`` and ``summary.json`` into ``DIR/discarded/<UTC time>/`` (nothing is
    deleted), and writes a checkpoint with the state stored with the last good part (status
    ``running``; wall time kept). The run's envelope and statistics are not part of the checkpoint:
    a resumed run recomputes them from the verified parts, so nothing else needs rewinding.
    ``--resume`` then re-integrates from there and reproduces the uninterrupted run bit-identically.
    """
    from fidelity.output import decode_integrator_state, list_parts

    out = Path(out_dir)
    wall = "0x0.0p+0"
    try:
        with open(out / "checkpoint.json", encoding="utf-8") as fh:
            old = json.load(fh)
        if isinstance(old, dict) and isinstance(old.get("wall_time_s"), str):
            float.fromhex(old["wall_time_s"])
            wall = old["wall_time_s"]
    except (OSError, ValueError, TypeError):
        pass
    chain: list[dict] = []
    good = 0                      # chunks 0..good-1 are held by verified parts
    while good < n_chunks:
        try:
            d = _verify_one(out, good, times, chunk_samples, n_chunks)
        except PartError:
            break
        chain.append(d)
        good = d["last_chunk"] + 1
    keep = {d["first_chunk"] for d in chain}
    files = [p for p in list_parts(out) if _first_chunk_of(p) not in keep]
    files += [p for p in sorted((out / "parts").glob("part-*.json")) if _first_chunk_of(p) not in keep]
    files += [p for p in (out / "timeseries.parquet", out / "envelope.parquet", out / "summary.json") if p.exists()]
    if good == 0 and (out / "checkpoint.json").exists():
        files.append(out / "checkpoint.json")
    # one folder per repair (UTC time stamp), so a second repair never overwrites the first one's files
    dest = out / "discarded" / time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    k = 1
    while dest.exists():
        dest = dest.with_name(f"{dest.name.split('.')[0]}.{k}")
        k += 1
    if files:
        dest.mkdir(parents=True)
        for f in files:
            shutil.move(str(f), str(dest / f.name))
    moved = len(files)
    if good == 0:
        return f"no verified part: {moved} file(s) moved to {dest}; the run restarts from t = 0"
    from mutual_potential.integrate import IntegratorState

    state = decode_integrator_state(chain[-1]["state"], IntegratorState)
    from fidelity.runfiles import write_checkpoint

    write_checkpoint(out, fingerprint, state, good, "running", 0, "rewound by --repair", float.fromhex(wall), version)
    return (f"kept {len(chain)} part(s) with chunks 0..{good - 1} (verified), moved {moved} file(s) to "
            f"{dest if moved else '(none)'}; the run continues from t = {state.t:.9g} s")


def _verify_one(out: Path, i: int, times, chunk_samples, n_chunks) -> dict:
    """Verify the single part starting at chunk ``i`` and return its manifest entry (grid check as
    for an intermediate part: all samples of its chunks; its state must decode)."""
    from fidelity.output import part_path

    d = _read_sidecar(out, i)
    p = part_path(out, i)
    if not p.is_file() or p.stat().st_size != d["bytes"] or file_sha256(p) != d["sha256"]:
        raise PartError(f"part {p.name} is bad", i)
    if d["last_chunk"] >= n_chunks or not _grid_ok(d, times, chunk_samples, last_part=False)[0]:
        raise PartError(f"part {p.name} is not chunks {i}..{d['last_chunk']} of this run", i)
    _decode_state(d["state"], p.name)
    return d
