"""Run driver: chunked, checkpointed, resumable integration of a scenario with any registered model.

In-process API (used by ``fidelity run`` and by comparisons/studies)::

    from fidelity.config import load_scenario
    from fidelity.run import run_scenario
    res = run_scenario(load_scenario("didymos-stable").with_overrides({"run.days": 3}), model="simple")
    res.table["e"], res.summary["conservation"], res.status

Chunking (DESIGN.md "Integration API"): the output samples are ``t_k = k * output_cadence_s``
(k = 0..n, plus the end time if it is not on the grid); chunk ``i`` holds samples
``[i C, (i+1) C)`` with ``C = run.chunk_samples``, independent of where a run was interrupted. Whole
chunks are buffered and written as ``DIR/parts/part-NNNNNN.parquet`` (NNNNNN = first chunk of the
part; :data:`PART_ROWS` samples or :data:`PART_FLUSH_S` of wall time per part), each followed by
its manifest entry ``DIR/parts/part-NNNNNN.json`` (chunk range, rows, times, SHA-256, the state after
its last chunk; fidelity.integrity) and ``DIR/checkpoint.json`` (all atomically; floats of the
integrator state as ``float.hex``). Every part is encoded once: a run integrated from chunk 0
appends the part's encoded bytes, as it is written, to ``DIR/timeseries.parquet`` (one row group per
part, fidelity.pqcat) and feeds its table to ``DIR/envelope.parquet`` (``run.output``) and the
statistics of ``DIR/summary.json`` (no read-back, no second encoding); a resumed run assembles
timeseries.parquet from the parts' encoded row groups and decodes them once for the statistics. No step holds the whole run in memory (memory is
independent of the run length). At the end — also after a failure, a callback exception or Ctrl-C —
the buffer is written and the parts are verified against their manifest (they must tile the chunks
``[0, next_chunk)`` of the checkpoint) before the outputs are finished. :func:`resume_run` verifies
the inputs, the checkpoint and the parts before integrating, continues from the checkpoint and
produces a result bit-identical to an uninterrupted run.

Data flow (DESIGN.md): set-up (fidelity.setup.build_setup) -> chunks (:func:`iter_chunks`) ->
sinks (fidelity.sinks: one ``open``/``write``/``close`` interface for the output directory
(fidelity.runfiles.RunFiles) or the in-memory table, recorders, progress, callbacks and reducers)
-> summary (fidelity.runsummary). :func:`run_scenario` and :func:`resume_run` only wire these.

Everything model-specific goes through ``mutual_potential.models.build_model`` and
``mutual_potential.integrate.integrate_chunk``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from fidelity import integrity, preflight
from fidelity.config import ConfigError, Scenario, parse_scenario
from fidelity.io_util import read_json, atomic_write_json
from fidelity.output import ParquetColumns, decode_value, empty_table, encode_value, table_from_samples  # noqa: F401
from fidelity.runfiles import RunFiles, check_out_dir, drop_stale_parts
from fidelity.runsummary import build_summary, git_hash  # noqa: F401 (git_hash: public helper)
from fidelity.setup import Setup, build_setup
from fidelity.sinks import (CallbackSink, Chunk, ChunkInfo, MemorySink, ProgressBar, ProgressSink, RecorderSink,
                            RunEnd, RunInfo, RunSink, RunStopped, drive)
from fidelity import __version__

__all__ = [
    "RunResult",
    "ChunkInfo",
    "RunStopped",
    "ProgressBar",
    "RunSink",
    "sample_times",
    "run_scenario",
    "resume_run",
    "iter_chunks",
    "run_chunks",
    "body_meshes",
    "EXIT_OK",
    "EXIT_BAD_INPUT",
    "EXIT_INTEGRATION_FAILURE",
    "EXIT_INTERRUPTED",
]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_INTEGRATION_FAILURE = 3
EXIT_INTERRUPTED = 130

CHECKPOINT_VERSION = 3  # 2: part manifest (parts/part-NNNNNN.json) and input hashes in run.json;
                        # 3: a part holds several chunks (manifest: first and last chunk)

#: Part files: the driver buffers whole chunks and writes them as one part file (then the
#: checkpoint) when the buffer holds >= PART_ROWS samples or PART_FLUSH_S seconds of wall time have
#: passed since the last write, and always when the run ends, fails or is stopped. A few large
#: parts instead of one per 2048-sample chunk: ~5 ms of fixed cost per Parquet file and per fsynced
#: checkpoint would otherwise dominate a 10^7-sample run (bench/bench_long_run.py). Memory: at most
#: one buffer (65 536 rows x 41 columns x 8 B = 21 MB). A kill loses at most the buffered chunks,
#: which a resume recomputes bit-identically (the checkpoint is the state after the last part).
PART_ROWS = 65536
PART_FLUSH_S = 10.0




@dataclass
class RunResult:
    """Outcome of a run.

    table : Mapping[str, ndarray]
        Every output column (DESIGN.md Output contract), all samples produced. With an output
        directory a :class:`ParquetColumns` view of timeseries.parquet (a column is read when
        accessed; empty with ``run.output = "envelope"``), else the arrays in memory.
    summary : dict
        The content of summary.json.
    status : str
        ``"completed"``, ``"failed"`` (integration stopped: collision, NaN, step collapse, ...),
        ``"stopped"`` (a callback raised RunStopped) or ``"interrupted"`` (KeyboardInterrupt).
    message : str
        Stop reason.
    integrator_status : int
        Status code of mutual_potential.integrate (0 done, 1 step collapse, 2 non-finite, 3 max
        steps, 10 collision, 11 expansion limit).
    out_dir : Path or None
    setup : Setup
    envelope : dict[str, ndarray] or None
        The run's envelope (fidelity.envelope columns; also envelope.parquet unless ``run.output =
        "timeseries"``), windows of ``run.envelope_window_s`` from t = 0.
    """

    table: Mapping
    summary: dict
    status: str
    message: str
    integrator_status: int
    out_dir: Path | None
    setup: Setup
    envelope: dict | None = None

    @property
    def ok(self) -> bool:
        return self.status == "completed"

    @property
    def exit_code(self) -> int:
        return {"completed": EXIT_OK, "failed": EXIT_INTEGRATION_FAILURE}.get(self.status, EXIT_INTERRUPTED)


# --------------------------------------------------------------------------------------------
# Sample grid and chunk loop
# --------------------------------------------------------------------------------------------


def sample_times(duration_s: float, cadence_s: float) -> np.ndarray:
    """Output times [s]: ``k * cadence`` for k = 0..floor(T/cadence), plus T if off the grid.

    Each time is computed from its integer index, so chunked and resumed runs use identical times.
    """
    n = int(math.floor(duration_s / cadence_s * (1.0 + 1e-12)))
    t = np.arange(n + 1, dtype=np.float64) * cadence_s
    if duration_s - t[-1] > 1e-9 * cadence_s:
        t = np.append(t, duration_s)
    return t


def _n_chunks(scenario: Scenario) -> int:
    ts = sample_times(scenario.run.duration_s, scenario.run.output_cadence_s)
    return int(math.ceil(ts.size / scenario.run.chunk_samples))


def iter_chunks(setup: Setup, mdl, state, first_chunk: int = 0):
    """The run's chunk loop, shared by :func:`run_scenario`/:func:`resume_run` and by streaming
    consumers (comparisons.studies): yields ``(index, n_chunks, ChunkResult, table)`` for chunk
    ``index`` = first_chunk, first_chunk + 1, ... of the fixed sample grid (:func:`sample_times`,
    ``run.chunk_samples`` samples per chunk), each integrated from the previous chunk's final
    integrator state (``state`` for the first), ``table`` = its output columns. It stops after the
    last chunk or after a chunk whose integration failed (``ChunkResult.status != 0``).

    Because the grid and the chunking depend only on the scenario, every consumer gets bit-identical
    samples."""
    from mutual_potential.integrate import integrate_chunk

    sc = setup.scenario
    it, run = sc.integrator, sc.run
    ts = sample_times(run.duration_s, run.output_cadence_s)
    C = run.chunk_samples
    n_chunks = int(math.ceil(ts.size / C))
    from fidelity import signals
    from fidelity.output import columns_for

    columns = columns_for(mdl)   # the catalogue + one power column per effect registered from outside

    for i in range(first_chunk, n_chunks):
        signals.check()  # [integrity] a SIGTERM/SIGHUP whose exception was swallowed stops the run here
        res = integrate_chunk(mdl, state, ts[i * C:(i + 1) * C], method=it.method, rtol=it.rtol, atol=it.atol,
                              max_steps=it.max_steps, tide_events=it.tide_events,
                              reversal_steps=it.reversal_steps)
        state = res.state
        yield i, n_chunks, res, table_from_samples(mdl, res.t, res.Y, columns)
        if res.status != 0:
            return


def run_chunks(setup: Setup, mdl, state, first_chunk: int = 0, pipeline: bool | None = None):
    """:func:`iter_chunks` as fidelity.sinks.Chunk objects (what :func:`fidelity.sinks.drive` feeds to sinks).

    ``pipeline`` (default: on unless ``FIDELITY_PIPELINE=0``, fidelity.pipeline.enabled): integrate
    the next chunks on a background thread while the sinks handle this one (fidelity.pipeline;
    same chunks, bit for bit)."""
    from fidelity import pipeline as _pl
    from fidelity.output import columns_for

    def chunks():
        for i, n, res, tb in iter_chunks(setup, mdl, state, first_chunk):
            yield Chunk(index=i, n_chunks=n, t=res.t, table=tb, status=res.status, message=res.message,
                        state=res.state)

    if not (_pl.enabled() if pipeline is None else pipeline):
        return chunks()
    depth = _pl.depth_for(setup.scenario.run.chunk_samples, len(columns_for(mdl)))
    return _pl.prefetch(chunks(), depth)


# --------------------------------------------------------------------------------------------
# Runs: wiring of set-up, sinks and summary
# --------------------------------------------------------------------------------------------


def run_scenario(scenario: Scenario, model: str = "simple", out_dir: str | os.PathLike | None = None,
                 progress: Callable[[float, float], None] | None = None,
                 callback: Callable[[ChunkInfo], None] | None = None, *,
                 model_options: dict | None = None, recorder=None, record_as: str | None = None,
                 y0=None, y_pre_impact=None, sinks: Sequence[RunSink] = (), setup=None) -> RunResult:
    """Integrate ``scenario`` with the registered ``model`` and return a :class:`RunResult`.

    Parameters
    ----------
    scenario : Scenario
        Validated scenario; ``run.years`` or ``run.days`` must be set.
    model : str
        Registered model name (``"simple"``, ``"hifi"``).
    out_dir : path, optional
        Write parts, checkpoint, timeseries.parquet and/or envelope.parquet (``run.output``) and
        summary.json there (must not hold a run); memory then stays bounded by one part
        (:data:`PART_ROWS` samples) whatever the run length. Without it everything stays in memory.
    progress : callable(t_done_s, t_total_s), optional
        E.g. a :class:`ProgressBar`.
    callback : callable(ChunkInfo), optional
        Called after every chunk (its samples are buffered for the next part file, which is written
        at the latest when the run ends, fails or stops). Raising :class:`RunStopped`
        stops the run cleanly; any other exception stops it too (files are finalised) and is
        re-raised.
    model_options : dict, optional
        Extra ``build_model`` options (merged over the scenario's ``[options]``).
    recorder : fidelity.record.Recorder, optional
        An *open* recorder (e.g. a ``MultiRecorder`` of MCAP and Rerun sinks, used as a context
        manager by the caller, who closes it). The driver logs both body meshes once
        (:func:`body_meshes`) and streams every chunk's samples to it with
        ``write_batch(record_as or model, t, table)`` right after the chunk's part file — also the
        samples of a chunk that ended in an integration failure — so an interrupted run leaves
        every sample in the recording.
    record_as : str, optional
        Model name used in the recording (default ``model``; e.g. ``"simple"``/``"hifi"`` subtrees).
    y0 : array (20,), optional
        Explicit initial state (after the impact) replacing the set-up's (cross-model comparisons
        start every model from one state). ``y_pre_impact`` (20,) optionally replaces the
        recorded pre-impact state. Both are stored in run.json, so ``resume_run`` uses them too.
    sinks : sequence of fidelity.sinks.RunSink, optional
        More consumers of the run (``open(RunInfo)``, ``write(Chunk)`` after every chunk, ``close(RunEnd)``
        always), fed after the run's files (or memory table) and the recorder, before ``progress``
        and ``callback`` (which are themselves wrapped as sinks: ProgressSink, CallbackSink).
    setup : (Setup, Model), optional
        The set-up of ``scenario`` and ``model`` already built by the caller (fidelity.setup.build_setup
        with these ``model_options``), used instead of building it again (one set-up per model in a
        comparison).

    Raises
    ------
    ConfigError
        Bad input, before any integration.
    """
    if scenario.run.duration_s is None:
        raise ConfigError("run.years", "the run length is not set (run.years or run.days, or --years/--days)")
    # [integrity] size estimate before any allocation; resolve and hash every input file and build
    # with exactly these sources (issue 10)
    preflight.check_output_size(scenario, out_dir)
    inputs = integrity.resolve_inputs(scenario)
    with integrity.pinned_inputs(inputs):
        return _run_scenario_pinned(scenario, model, out_dir, progress, callback, model_options=model_options,
                                    recorder=recorder, record_as=record_as, y0=y0, y_pre_impact=y_pre_impact,
                                    inputs=inputs, setup=setup, sinks=sinks)


def _run_scenario_pinned(scenario: Scenario, model: str, out_dir, progress, callback, *, model_options,
                         recorder, record_as, y0, y_pre_impact, inputs, setup=None, sinks=()) -> RunResult:
    if setup is None:
        setup, mdl = build_setup(scenario, model, model_options=model_options)
    else:   # a set-up built by the caller (comparisons.compare: one set-up per model and comparison)
        setup, mdl = setup
        if setup.scenario.fingerprint() != scenario.fingerprint() or setup.model_name != model:
            raise ConfigError("setup", f"the set-up passed is for model {setup.model_name!r} of another "
                              f"scenario, not model {model!r} of '{scenario.name}'")
    preflight.warn_implausible(setup)  # [integrity] e.g. a mesh in km
    setup = _with_initial_state(setup, y0, y_pre_impact)
    out = None
    if out_dir is not None:
        out = Path(out_dir)
        check_out_dir(out)
        out.mkdir(parents=True, exist_ok=True)
        fit = setup.density_fit.density if setup.density_fit is not None else None
        atomic_write_json(out / "run.json", {
            "checkpoint_version": CHECKPOINT_VERSION, "model": model, "model_options": model_options or {},
            "scenario": scenario.to_dict(), "scenario_source": scenario.source, "base_dir": scenario.base_dir,
            "fingerprint": _fingerprint(scenario, model, model_options),
            "fitted_density": encode_value(fit), "version": __version__,
            "inputs": inputs,  # [integrity] resolved path + SHA-256 of every input file
            **_extra_columns_entry(mdl),  # effects registered from outside: their columns (resume checks)
            "y0": encode_value(None if y0 is None else setup.y0),
            "y_pre_impact": encode_value(None if y_pre_impact is None else setup.y_pre_impact)})
    from mutual_potential.integrate import initial_state

    it = scenario.integrator
    state = initial_state(mdl, setup.y0, 0.0, rtol=it.rtol, atol=it.atol)
    extra = [RecorderSink(recorder, record_as or model)] if recorder is not None else []
    return _drive(setup, mdl, model, model_options, out, state, first_chunk=0, wall_before=0.0,
                  progress=progress, callback=callback, extra=extra + list(sinks), label=record_as or model)


def _drive(setup: Setup, mdl, model: str, model_options, out: Path | None, state, *, first_chunk: int,
           wall_before: float, progress, callback, extra: Sequence[RunSink] = (), label: str | None = None) -> RunResult:
    """Wire the sinks (the run's files or memory first, then recorders and other ``extra`` sinks,
    progress, callback), drive the chunks through them (fidelity.sinks.drive), finalise."""
    import time

    sc = setup.scenario
    ts = sample_times(sc.run.duration_s, sc.run.output_cadence_s)
    store = (RunFiles(out, _fingerprint(sc, model, model_options), state, part_rows=PART_ROWS,
                      part_flush_s=PART_FLUSH_S, wall_before=wall_before, version=CHECKPOINT_VERSION)
             if out is not None else MemorySink())
    sinks = [store, *extra]
    if progress is not None:
        sinks.append(ProgressSink(progress))
    if callback is not None:
        sinks.append(CallbackSink(callback))
    info = RunInfo(setup=setup, model=mdl, model_name=model, label=label or model, n_chunks=_n_chunks(sc),
                   first_chunk=first_chunk, t_end_s=float(ts[-1]))
    t0 = time.monotonic()
    end = drive(run_chunks(setup, mdl, state, first_chunk), sinks, info, state)
    wall = store.wall if out is not None else wall_before + time.monotonic() - t0
    result = _finalise(setup, mdl, out, store, end, wall)
    if end.error is not None:
        raise end.error
    return result


def _finalise(setup: Setup, mdl, out: Path | None, store, end: RunEnd, wall: float) -> RunResult:
    """summary.json and the RunResult of a run whose sinks are closed (``store``: the RunFiles or
    MemorySink that holds the samples, their statistics and envelope). With ``run.output =
    "envelope"`` the parts of a completed run are deleted (they are needed only to resume)."""
    sc = setup.scenario
    ts = sample_times(sc.run.duration_s, sc.run.output_cadence_s)
    want_ts, want_env = sc.run.output in ("both", "timeseries"), sc.run.output in ("both", "envelope")
    red = store.reductions
    envelope = store.envelope if out is not None else red.envelope()
    summary = build_summary(setup, mdl, status=end.status, message=end.message, istatus=end.integrator_status,
                            state=end.state, stats=red.stats, envelope=envelope, chunks_done=end.chunks_done,
                            n_chunks=_n_chunks(sc), wall=wall, times=ts)
    if out is None:
        table = store.table
    else:
        table = ParquetColumns(out / "timeseries.parquet") if want_ts else empty_table(_column_names(mdl))
        summary["files"] = {"timeseries": str(out / "timeseries.parquet") if want_ts else None,
                            "envelope": str(out / "envelope.parquet") if want_env else None,
                            "summary": str(out / "summary.json"),
                            "checkpoint": str(out / "checkpoint.json"), "parts": str(out / "parts")}
        atomic_write_json(out / "summary.json", summary)
        if not want_ts and end.status == "completed":
            # the checkpoint says so first, so a resume never looks for the parts' manifest
            ck = read_json(out / "checkpoint.json")
            ck["parts_removed"] = True
            atomic_write_json(out / "checkpoint.json", ck)
            drop_stale_parts(out, 0)
    return RunResult(table=table, summary=summary, status=end.status, message=end.message,
                     integrator_status=end.integrator_status, out_dir=out, setup=setup, envelope=envelope)


def _with_initial_state(setup: Setup, y0, y_pre_impact) -> Setup:
    """``setup`` with an explicit initial state (validated: shape (20,), finite)."""
    if y0 is None and y_pre_impact is None:
        return setup
    from mutual_potential.state import N_STATE

    repl = {}
    for name, y in (("y0", y0), ("y_pre_impact", y_pre_impact)):
        if y is None:
            continue
        y = np.array(y, dtype=np.float64).reshape(-1)
        if y.shape != (N_STATE,) or not np.all(np.isfinite(y)):
            raise ConfigError("initial_state", f"{name} must be a finite state vector of {N_STATE} numbers")
        repl[name] = y
    return dataclasses.replace(setup, **repl)


def body_meshes(system, subdivisions: int = 3) -> tuple:
    """Triangle meshes of both bodies for recordings: ``((V_A, F_A), (V_B, F_B))``, body frames [m].

    A polyhedron is its own mesh; an ellipsoid (a sphere: a = b = c = R) is an icosphere of
    ``subdivisions`` levels scaled by its semiaxes (``polyhedra.shapes.ellipsoid_mesh``, inscribed,
    1280 faces at level 3). For display only (the dynamics never use these meshes).
    """
    from polyhedra.shapes import ellipsoid_mesh

    out = []
    for b in (system.primary, system.secondary):
        if b.polyhedron is not None:
            out.append((np.asarray(b.polyhedron.vertices, float), np.asarray(b.polyhedron.faces)))
        else:
            m = ellipsoid_mesh(*(float(x) for x in b.semiaxes), subdivisions)
            out.append((np.asarray(m.vertices, float), np.asarray(m.faces)))
    return tuple(out)


def _fingerprint(scenario: Scenario, model: str, model_options) -> str:
    import hashlib
    import json

    blob = json.dumps({"scenario": scenario.fingerprint(), "model": model, "options": model_options or {}},
                      sort_keys=True, default=repr)
    return hashlib.sha256(blob.encode()).hexdigest()


def resume_run(out_dir: str | os.PathLike, progress=None, callback=None, repair: bool = False) -> RunResult:
    """Continue the run stored in ``out_dir`` from its checkpoint (bit-identical continuation).

    A finished or failed run is not integrated further; its files are re-finalised. Before anything
    is integrated or written, run.json, the input files (hashes), the checkpoint and every part are
    verified (fidelity.integrity); a problem raises a ConfigError naming the file and the recovery.
    ``repair=True`` first rewinds the run to its last verified part (integrity.repair_run).
    """
    out = Path(out_dir)
    meta = integrity.read_run_json(out)  # [integrity] a corrupt run.json is exit code 2
    _check_columns(meta, out)            # [integrity] the same effects registered, so the same columns
    scenario = parse_scenario(meta["scenario"], source=meta.get("scenario_source", "<resume>"),
                              base_dir=meta.get("base_dir", "."))
    model, opts = meta["model"], meta.get("model_options") or None
    if _fingerprint(scenario, model, opts) != meta["fingerprint"]:
        raise ConfigError("resume", "scenario fingerprint mismatch: run.json was modified or the "
                          "scenario schema changed; cannot resume bit-identically")
    # [integrity] inputs unchanged, checkpoint and parts verified (or repaired) before any integration
    integrity.check_inputs(meta.get("inputs"))
    ts = sample_times(scenario.run.duration_s, scenario.run.output_cadence_s)
    n_chunks = _n_chunks(scenario)
    if repair:
        msg = integrity.repair_run(out, meta["fingerprint"], n_chunks, CHECKPOINT_VERSION, ts,
                                   scenario.run.chunk_samples)
        print(f"fidelity: repair: {msg}", file=sys.stderr)
    ck = None
    if (out / "checkpoint.json").is_file():
        ck = integrity.load_checkpoint(out, meta["fingerprint"], n_chunks, CHECKPOINT_VERSION)
    if not (ck and ck[0].get("parts_removed")):  # else: an envelope-only run, parts deleted at completion
        integrity.verify_parts(out, ck[0]["next_chunk"] if ck else 0, ts, scenario.run.chunk_samples)
    with integrity.pinned_inputs(meta.get("inputs")):
        return _resume_pinned(out, meta, scenario, model, opts, ck, progress, callback)


def _extra_columns_entry(mdl) -> dict:
    """run.json's ``extra_columns``: the power columns of the effects registered from outside the
    package, ``[{"column", "effect"}]`` (fidelity.output.extra_columns); no entry without such an
    effect, so run.json of a run with the built-in effects is what it was before extensions."""
    from fidelity.output import columns_for, extra_columns

    extra = extra_columns(columns_for(mdl))
    return {"extra_columns": extra} if extra else {}


def _column_names(mdl) -> tuple:
    from fidelity.output import columns_for

    return tuple(c.name for c in columns_for(mdl))


def _check_columns(meta: dict, out: Path) -> None:
    """[integrity] The run's column set is part of what a resume checks: the effects registered now
    must give the columns run.json records (``extra_columns``; none recorded = the built-in effects
    only), else the parts written before and after would differ (ConfigError, nothing changed)."""
    from fidelity.output import columns_for, extra_columns

    def fmt(ex):
        return ", ".join(f"{e['column']} ({e['effect']})" for e in ex) or "none"

    recorded = [{"column": e.get("column"), "effect": e.get("effect")} for e in meta.get("extra_columns") or []]
    now = extra_columns(columns_for(None))
    if recorded != now:
        raise ConfigError("resume", f"the run in '{out}' was written with the extra effect columns [{fmt(recorded)}], "
                          f"but the effects registered now give [{fmt(now)}]; register the same effects "
                          "(mutual_potential.effects.register_effect) and nothing else before resuming")


def _resume_pinned(out: Path, meta: dict, scenario: Scenario, model: str, opts, ck, progress, callback) -> RunResult:
    setup, mdl = build_setup(scenario, model, model_options=opts, fitted_density=decode_value(meta["fitted_density"]))
    setup = _with_initial_state(setup, decode_value(meta.get("y0", {"none": True})),
                                decode_value(meta.get("y_pre_impact", {"none": True})))
    from mutual_potential.integrate import initial_state

    if ck is not None:
        ck, state = ck  # validated by integrity.load_checkpoint
        first = int(ck["next_chunk"])
        wall = float.fromhex(ck["wall_time_s"])
        if ck.get("status") in ("completed", "failed"):
            if ck.get("parts_removed"):       # envelope-only run: parts deleted after completion
                if not (out / "summary.json").is_file():
                    raise ConfigError("resume", f"the parts of the completed envelope-only run in '{out}' were "
                                      "deleted at its end, and its summary.json is missing; nothing can be "
                                      "re-finalised. Start the run again in a new directory")
                return _result_from_files(setup, out)
            # re-finalise: no chunk to integrate, the files are rebuilt from the parts
            files = RunFiles(out, meta["fingerprint"], state, part_rows=PART_ROWS, part_flush_s=PART_FLUSH_S,
                             wall_before=wall, version=CHECKPOINT_VERSION)
            ts = sample_times(scenario.run.duration_s, scenario.run.output_cadence_s)
            files.open(RunInfo(setup=setup, model=mdl, model_name=model, label=model, n_chunks=_n_chunks(scenario),
                               first_chunk=first, t_end_s=float(ts[-1])))
            files.finish_outputs()
            end = RunEnd(status=ck["status"], integrator_status=int(ck["integrator_status"]), message=ck["message"],
                         chunks_done=first, state=state)
            return _finalise(setup, mdl, out, files, end, wall)
    else:  # killed before the first chunk finished
        it = scenario.integrator
        state, first, wall = initial_state(mdl, setup.y0, 0.0, rtol=it.rtol, atol=it.atol), 0, 0.0
    drop_stale_parts(out, first)
    return _drive(setup, mdl, model, opts, out, state, first_chunk=first, wall_before=wall,
                  progress=progress, callback=callback)


def _result_from_files(setup: Setup, out: Path) -> RunResult:
    """RunResult of a finished envelope-only run whose parts were deleted (nothing to re-finalise)."""
    from fidelity.envelope import read_envelope

    summary = read_json(out / "summary.json")
    env = read_envelope(out / "envelope.parquet")[0] if (out / "envelope.parquet").is_file() else None
    st = summary["status"]
    return RunResult(table=empty_table(_column_names(None)), summary=summary, status=st, message=summary["stop_reason"],
                     integrator_status=int(summary["integrator_status"]), out_dir=out, setup=setup, envelope=env)
