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
integrator state as ``float.hex``). A run integrated from chunk 0 feeds every part, as it is written,
to ``DIR/timeseries.parquet`` (one row group per part) and/or ``DIR/envelope.parquet``
(``run.output``) and the statistics of ``DIR/summary.json`` (no read-back); a resumed run makes one
streaming pass over its parts at the end. No step holds the whole run in memory (memory is
independent of the run length). At the end — also after a failure, a callback exception or Ctrl-C —
the buffer is written and the parts are verified against their manifest (they must tile the chunks
``[0, next_chunk)`` of the checkpoint) before the outputs are finished. :func:`resume_run` verifies
the inputs, the checkpoint and the parts before integrating, continues from the checkpoint and
produces a result bit-identical to an uninterrupted run.

Everything model-specific goes through ``mutual_potential.models.build_model`` and
``mutual_potential.integrate.integrate_chunk``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Mapping
from typing import Callable

import numpy as np

from fidelity import __version__
from fidelity import integrity, preflight
from fidelity.config import ConfigError, Scenario, parse_scenario
from fidelity.envelope import EnvelopeReducer, concat_envelopes, write_envelope_atomic
from fidelity.output import (
    PART_WRITE_OPTIONS,
    TimeseriesWriter,
    concat_tables,
    consolidate_parts,
    empty_table,
    decode_value,
    encode_integrator_state,
    encode_value,
    iter_parts,
    list_parts,
    part_path,
    read_json,
    table_from_samples,
    write_json_atomic,
    write_parquet_atomic,
)
from fidelity.runstats import RunStats
from fidelity.setup import Setup, build_setup, osculating_elements
from fidelity.units import YEAR_S

__all__ = [
    "RunResult",
    "ChunkInfo",
    "RunStopped",
    "ProgressBar",
    "sample_times",
    "run_scenario",
    "resume_run",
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


class RunStopped(Exception):
    """Raise from a ``callback`` to stop a run cleanly (samples and checkpoint are kept)."""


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
# Progress bar (stderr; TTY: redrawn line; non-TTY: one line every ~5 s)
# --------------------------------------------------------------------------------------------


class ProgressBar:
    """Small progress reporter: simulated years done / total, rate (simulated yr per wall min), ETA.

    Call it as ``bar(t_done_s, t_total_s)``; ``bar.close()`` ends the line. On a TTY the line is
    redrawn (at most every 0.2 s); otherwise one line is printed at most every ``interval`` seconds
    (default 5 s), plus the final one.
    """

    def __init__(self, stream=None, interval: float | None = None, width: int = 28):
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = (0.2 if self.tty else 5.0) if interval is None else float(interval)
        self.width = width
        self.t0 = time.monotonic()
        self.t_first = None
        self.last = -math.inf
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
            eta_txt = _fmt_duration(eta)
        else:
            rate_txt, eta_txt = "-- yr/min", "--"
        return (f"[{bar}] {100 * frac:5.1f}% {done_y:.4g}/{total_y:.4g} yr  {rate_txt}  "
                f"elapsed {_fmt_duration(wall)}  ETA {eta_txt}")

    def __call__(self, t_done_s: float, t_total_s: float) -> None:
        self.done, self.total = float(t_done_s), float(t_total_s)
        if self.t_first is None:
            self.t_first = (time.monotonic(), self.done)
        now = time.monotonic()
        if now - self.last < self.interval and self.done < self.total:
            return
        self.last = now
        self._final_shown = self.done >= self.total
        if self.tty:
            self.stream.write("\r" + self._line())
        else:
            self.stream.write(self._line() + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self._final_shown:
            if self.tty:
                self.stream.write("\n")
                self.stream.flush()
            return
        line = self._line()
        self.stream.write(("\r" + line + "\n") if self.tty else (line + "\n"))
        self.stream.flush()


def _fmt_duration(s: float) -> str:
    if not math.isfinite(s):
        return "--"
    s = max(0.0, s)
    if s < 60:
        return f"{s:.0f}s"
    if s < 3600:
        return f"{int(s // 60)}m{int(s % 60):02d}s"
    return f"{int(s // 3600)}h{int((s % 3600) // 60):02d}m"


# --------------------------------------------------------------------------------------------
# Sample grid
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


# --------------------------------------------------------------------------------------------
# Provenance
# --------------------------------------------------------------------------------------------


def git_hash() -> str | None:
    """HEAD commit of the source tree this package runs from, or None (installed copy, no git)."""
    here = Path(__file__).resolve().parent.parent
    if not (here / ".git").exists():
        return None
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def _provenance() -> dict:
    import numba
    import scipy

    return {"package": "binary-dissipation-harness", "version": __version__, "git_hash": git_hash(),
            "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__, "platform": platform.platform()}


# --------------------------------------------------------------------------------------------
# Summary pieces
# --------------------------------------------------------------------------------------------


def _body_dict(b) -> dict:
    return {"kind": b.kind, "mass_kg": b.mass, "density_kg_m3": b.density, "inertia_kg_m2": list(b.inertia),
            "radius_eq_m": b.radius_eq, "semiaxes_m": list(b.semiaxes) if b.semiaxes is not None else None,
            "shape_parameter": b.shape_parameter, "max_extent_m": b.max_extent,
            "mesh": getattr(b.polyhedron, "source", None) if b.polyhedron is not None else None}


def _utc_of(epoch: str | None, t_s: float) -> str | None:
    """ISO UTC time of ``t_s`` after ``run.epoch`` (None without an epoch; fidelity.epoch)."""
    if epoch is None:
        return None
    from fidelity.epoch import to_iso

    return to_iso(epoch, t_s)


def _state_dict(y) -> dict:
    from mutual_potential.state import SLICES

    return {name: [float(v) for v in y[s]] for name, s in SLICES.items()}


def _shape_source(sc, sy) -> str:
    """Where the primary's shape came from: the mesh actually used (radar file or generated shape),
    or the analytic shape."""
    if sy.primary.polyhedron is not None:
        return str(getattr(sy.primary.polyhedron, "source", sc.primary.mesh))
    if sc.primary.shape == "polyhedron":
        from fidelity.setup import make_body

        return str(getattr(make_body(sc.primary, "primary").polyhedron, "source", sc.primary.mesh))
    return sc.primary.shape


def _resolved(setup: Setup, model) -> dict:
    sc, sy = setup.scenario, setup.system
    out = {
        "G": sy.G,
        "mu_m3_s2": sy.mu,
        "reduced_mass_kg": sy.reduced_mass,
        "primary": _body_dict(sy.primary),
        "secondary": _body_dict(sy.secondary),
        "tides": dataclasses.asdict(sy.tides),
        "npa": dataclasses.asdict(sy.npa),
        "order": sy.order,
        "model_options": dict(model.options),
        "integrator": dataclasses.asdict(sc.integrator),
        "separation_m": sc.run.separation_m if setup.separation_m is None else setup.separation_m,
        "epoch_utc": sc.run.epoch,  # calendar time of t = 0 (run.epoch, fidelity.epoch), or None
        "secondary_before_impact": None if setup.secondary_before is None else _body_dict(setup.secondary_before),
        "primary_period_s": sc.run.primary_period_h * 3600.0,
        "synchronous_rate_rad_s": setup.sync_rate,
        "density_fit": None if setup.density_fit is None else {
            "method": setup.density_fit.method, "density_kg_m3": setup.density_fit.density,
            "target_period_s": setup.density_fit.target_period_s,
            "history": [list(h) for h in setup.density_fit.history]},
        "primary_shape_source": _shape_source(sc, sy),
        "primary_approximation": setup.primary_approximation,
        "initial_state_pre_impact": _state_dict(setup.y_pre_impact),
        "initial_state": _state_dict(setup.y0),
        "osculating_pre_impact": osculating_elements(setup.y_pre_impact, sy.mu),
        "osculating_initial": osculating_elements(setup.y0, sy.mu),
        "impact": None,
    }
    if setup.impact is not None:
        im = setup.impact
        out["impact"] = {"beta": im.beta, "formula": im.formula, "dv_N_m_s": list(im.dv_N),
                         "dv_rth_m_s": list(im.dv_rth), "dv_magnitude_m_s": im.magnitude,
                         "u_N_m_s": list(im.u_N), "n_N": list(im.n_N),
                         "impact": dataclasses.asdict(sc.impact)}
    return out


# --------------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------------


def _check_out_dir(out_dir: Path) -> None:
    preflight.check_output_dir(out_dir)  # [integrity] not a file, not under a file, writable
    if out_dir.is_dir():
        busy = [p.name for p in (out_dir / "checkpoint.json", out_dir / "timeseries.parquet",
                                 out_dir / "summary.json") if p.exists()] + (["parts/"] if list_parts(out_dir) else [])
        if busy:
            raise ConfigError("out", f"'{out_dir}' already holds a run ({', '.join(busy)}); "
                              "use --resume DIR to continue it or choose another directory")


def run_scenario(scenario: Scenario, model: str = "simple", out_dir: str | os.PathLike | None = None,
                 progress: Callable[[float, float], None] | None = None,
                 callback: Callable[[ChunkInfo], None] | None = None, *,
                 model_options: dict | None = None, recorder=None, record_as: str | None = None,
                 y0=None, y_pre_impact=None) -> RunResult:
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
                                    inputs=inputs)


def _run_scenario_pinned(scenario: Scenario, model: str, out_dir, progress, callback, *, model_options,
                         recorder, record_as, y0, y_pre_impact, inputs) -> RunResult:
    setup, mdl = build_setup(scenario, model, model_options=model_options)
    preflight.warn_implausible(setup)  # [integrity] e.g. a mesh in km
    setup = _with_initial_state(setup, y0, y_pre_impact)
    out = None
    if out_dir is not None:
        out = Path(out_dir)
        _check_out_dir(out)
        out.mkdir(parents=True, exist_ok=True)
        fit = setup.density_fit.density if setup.density_fit is not None else None
        write_json_atomic(out / "run.json", {
            "checkpoint_version": CHECKPOINT_VERSION, "model": model, "model_options": model_options or {},
            "scenario": scenario.to_dict(), "scenario_source": scenario.source, "base_dir": scenario.base_dir,
            "fingerprint": _fingerprint(scenario, model, model_options),
            "fitted_density": encode_value(fit), "version": __version__,
            "inputs": inputs,  # [integrity] resolved path + SHA-256 of every input file
            "y0": encode_value(None if y0 is None else setup.y0),
            "y_pre_impact": encode_value(None if y_pre_impact is None else setup.y_pre_impact)})
    from mutual_potential.integrate import initial_state

    it = scenario.integrator
    state = initial_state(mdl, setup.y0, 0.0, rtol=it.rtol, atol=it.atol)
    if recorder is not None:
        recorder.set_meshes(record_as or model, *body_meshes(setup.system))
    return _drive(setup, mdl, model, model_options, out, state, first_chunk=0, wall_before=0.0,
                  progress=progress, callback=callback, recorder=recorder, record_as=record_as or model)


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
            return _finalise(setup, mdl, out, None, state, first, ck["status"], int(ck["integrator_status"]),
                             ck["message"], wall, _n_chunks(scenario))
    else:  # killed before the first chunk finished
        it = scenario.integrator
        state, first, wall = initial_state(mdl, setup.y0, 0.0, rtol=it.rtol, atol=it.atol), 0, 0.0
    _drop_stale_parts(out, first)
    return _drive(setup, mdl, model, opts, out, state, first_chunk=first, wall_before=wall,
                  progress=progress, callback=callback)


def _n_chunks(scenario: Scenario) -> int:
    ts = sample_times(scenario.run.duration_s, scenario.run.output_cadence_s)
    return int(math.ceil(ts.size / scenario.run.chunk_samples))


def _checkpoint(out: Path, fingerprint: str, state, next_chunk: int, status: str, istatus: int, message: str,
                wall: float) -> None:
    write_json_atomic(out / "checkpoint.json", {
        "checkpoint_version": CHECKPOINT_VERSION, "fingerprint": fingerprint, "next_chunk": next_chunk,
        "status": status, "integrator_status": istatus, "message": message, "wall_time_s": float(wall).hex(),
        "t_s": float(state.t).hex(), "state": encode_integrator_state(state)})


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

    for i in range(first_chunk, n_chunks):
        signals.check()  # [integrity] a SIGTERM/SIGHUP whose exception was swallowed stops the run here
        res = integrate_chunk(mdl, state, ts[i * C:(i + 1) * C], method=it.method, rtol=it.rtol, atol=it.atol,
                              max_steps=it.max_steps, tide_events=it.tide_events)
        state = res.state
        yield i, n_chunks, res, table_from_samples(mdl, res.t, res.Y)
        if res.status != 0:
            return


#: Part files: the driver buffers whole chunks and writes them as one part file (then the
#: checkpoint) when the buffer holds >= PART_ROWS samples or PART_FLUSH_S seconds of wall time have
#: passed since the last write, and always when the run ends, fails or is stopped. A few large
#: parts instead of one per 2048-sample chunk: ~5 ms of fixed cost per Parquet file and per fsynced
#: checkpoint would otherwise dominate a 10^7-sample run (bench/bench_long_run.py). Memory: at most
#: one buffer (65 536 rows x 41 columns x 8 B = 21 MB). A kill loses at most the buffered chunks,
#: which a resume recomputes bit-identically (the checkpoint is the state after the last part).
PART_ROWS = 65536
PART_FLUSH_S = 10.0


class _PartBuffer:
    """Whole chunks waiting to be written as one part ``parts/part-<first chunk>.parquet``. Each
    written part gets its manifest entry (fidelity.integrity.record_part: chunk range, rows, times,
    SHA-256, the integrator state after its last chunk) before the caller writes the checkpoint;
    the part table is then passed to ``sinks`` (the outputs of a run integrated from chunk 0)."""

    def __init__(self, out: Path, first_chunk: int, state, sinks=None):
        self.out = out
        self.sinks = sinks
        self.tables: list[dict] = []
        self.first: int | None = None
        self.last: int | None = None
        self.state = None
        self.rows = 0
        self.t_flush = time.monotonic()
        # the checkpoint after a flush: the next chunk after every buffered one and the state there
        self.next_chunk, self.next_state = first_chunk, state

    def add(self, index: int, table: dict, state) -> None:
        """Buffer chunk ``index`` (its table and the integrator state after it)."""
        self.tables.append(table)
        self.rows += int(table["t_s"].size)
        if self.first is None:
            self.first = index
        self.last, self.next_chunk = index, index + 1
        self.state = self.next_state = state

    def due(self) -> bool:
        return self.rows >= PART_ROWS or (self.tables and time.monotonic() - self.t_flush >= PART_FLUSH_S)

    def flush(self) -> None:
        tb = None
        if self.tables:
            tb = self.tables[0] if len(self.tables) == 1 else concat_tables(self.tables)
            write_parquet_atomic(part_path(self.out, self.first), tb, **PART_WRITE_OPTIONS)
            # [integrity] manifest entry of the part, before its checkpoint
            integrity.record_part(self.out, self.first, self.last, tb, self.state)
        self.tables, self.first, self.last, self.state, self.rows = [], None, None, None, 0
        self.t_flush = time.monotonic()
        if tb is not None and self.sinks is not None and not self.sinks.broken:
            try:
                self.sinks(tb)
            except BaseException:
                # e.g. disk full while writing timeseries.parquet: the parts are complete, so
                # _finalise falls back to consolidating them
                self.sinks.broken = True
                self.sinks.abort()
                raise


def _drop_stale_parts(out: Path, first_chunk: int) -> None:
    """Remove parts (and their manifest entries) starting at or after ``first_chunk``, written by a
    run killed between a part and its checkpoint: the resumed run writes those samples again."""
    d = out / "parts"
    if not d.is_dir():
        return
    for p in sorted(d.glob("part-*.parquet")) + sorted(d.glob("part-*.json")):
        if int(p.stem.split("-")[1]) >= first_chunk:
            p.unlink()


def _drive(setup: Setup, mdl, model: str, model_options, out: Path | None, state, *, first_chunk: int,
           wall_before: float, progress, callback, recorder=None, record_as: str | None = None) -> RunResult:
    """The chunk loop: integrate, buffer/write parts and checkpoints (``out``) or keep the tables
    (in memory), feed the recorder, progress and callback; then :func:`_finalise`."""
    sc = setup.scenario
    ts = sample_times(sc.run.duration_s, sc.run.output_cadence_s)
    n_chunks = _n_chunks(sc)
    fp = _fingerprint(sc, model, model_options)
    tables = []                                  # in-memory runs only
    # a run integrated from chunk 0 here feeds the outputs as it writes its parts (no read-back);
    # a resumed run consolidates its parts in _finalise
    sinks = None
    if out is not None and first_chunk == 0:
        _remove_temp_outputs(out)
        sinks = _SampleSinks(setup, mdl, out / "timeseries.parquet" if sc.run.output in ("both", "timeseries")
                             else None)
    buf = _PartBuffer(out, first_chunk, state, sinks) if out is not None else None
    status, istatus, message = "completed", 0, "done"
    ck_message = "done"
    t_wall0 = time.monotonic()
    reraise = None
    i = first_chunk
    try:
        for i, _, res, tb in iter_chunks(setup, mdl, state, first_chunk):
            state = res.state
            failed = res.status != 0
            ck_message = res.message
            if failed:
                status, istatus, message = "failed", res.status, res.message
            if out is not None:
                if res.t.size or not failed:
                    buf.add(i, tb, state)
                if not failed and buf.due():
                    buf.flush()   # part + manifest entry, then the checkpoint at the part's end
                    _checkpoint(out, fp, buf.next_state, buf.next_chunk, "running", res.status, res.message,
                                wall_before + time.monotonic() - t_wall0)
            else:
                tables.append(tb)
            i += 1                       # chunks done (the iterator restarts from its own index)
            if recorder is not None and res.t.size:
                recorder.write_batch(record_as or model, res.t, tb)
            if progress is not None:
                progress(float(res.t[-1]) if res.t.size else float(state.t), float(ts[-1]))
            if failed:
                break
            if callback is not None:
                callback(ChunkInfo(index=i - 1, n_chunks=n_chunks, t_s=float(state.t), n_samples=int(res.t.size),
                                   status=res.status, table=tb))
    except RunStopped as exc:
        status, message = "stopped", f"stopped by callback: {exc}" if str(exc) else "stopped by callback"
    except KeyboardInterrupt as exc:
        status, message, reraise = "interrupted", "interrupted (KeyboardInterrupt)", exc
    except BaseException as exc:  # callback or I/O error: finalise, then re-raise
        status, message, reraise = "stopped", f"stopped by exception: {type(exc).__name__}: {exc}", exc
    wall = wall_before + time.monotonic() - t_wall0
    if out is not None:
        try:
            buf.flush()              # every sample produced so far, then the matching checkpoint
        except BaseException:
            if sinks is not None:
                sinks.abort()
            raise
        if status == "completed":
            _checkpoint(out, fp, state, n_chunks, "completed", 0, "done", wall)
        elif status == "failed":   # the failed state (its counters go to the summary)
            _checkpoint(out, fp, state, buf.next_chunk, "failed", istatus, message, wall)
        elif buf.next_chunk > first_chunk:   # the state after the last part, as in its manifest entry
            _checkpoint(out, fp, buf.next_state, buf.next_chunk, "running", 0, ck_message, wall)
        # else: stopped before a chunk of this session finished; the checkpoint on disk (if any) holds
    result = _finalise(setup, mdl, out, tables if out is None else None, state, i, status, istatus, message,
                       wall, n_chunks, sinks=None if sinks is None or sinks.broken else sinks)
    if reraise is not None:
        raise reraise
    return result


class ParquetColumns(Mapping):
    """Read-only column mapping of a Parquet file: a column is read when first accessed (then cached).

    ``RunResult.table`` of a run with an output directory, so a 10^7-sample run is not loaded unless
    the caller asks for its columns (``res.table["e"]`` reads only ``e``)."""

    def __init__(self, path: Path):
        import pyarrow.parquet as pq

        self.path = Path(path)
        self._names = tuple(pq.read_schema(self.path).names)
        self._cache: dict[str, np.ndarray] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self._cache:
            if key not in self._names:
                raise KeyError(key)
            import pyarrow.parquet as pq

            self._cache[key] = pq.read_table(self.path, columns=[key]).column(key).to_numpy()
        return self._cache[key]

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


class _SampleSinks:
    """The consumers of a run's samples, fed whole tables in time order: the summary statistics
    (fidelity.runstats.RunStats), the envelope (fidelity.envelope.EnvelopeReducer, windows of
    ``run.envelope_window_s`` from t = 0, the last one closed at the planned end) and, with
    ``timeseries_path``, the streaming writer of timeseries.parquet (fidelity.output.TimeseriesWriter,
    atomic on :meth:`close`)."""

    def __init__(self, setup: Setup, mdl, timeseries_path: Path | None = None):
        sc = setup.scenario
        T = float(sample_times(sc.run.duration_s, sc.run.output_cadence_s)[-1])
        tide_p = mdl.tide_p if getattr(setup.system.tides, "enabled", False) else None
        self.stats = RunStats(reduced_mass=setup.system.reduced_mass, tide_p=tide_p)
        self.window_s = sc.run.envelope_window_s
        self._env = EnvelopeReducer(self.window_s, 0.0, t_end_s=T if T > 0 else None)
        self._env_rows: list[dict] = []
        self.writer = TimeseriesWriter(timeseries_path) if timeseries_path is not None else None
        self.broken = False

    def __call__(self, tb) -> None:
        if self.writer is not None:
            self.writer.write(tb)
        self.stats.update(tb)
        if tb["t_s"].size:
            self._env_rows.append(self._env.update(tb["t_s"], tb))

    def close(self) -> dict:
        """Finish the timeseries file (rename) and return the envelope table."""
        if self.writer is not None:
            self.writer.close()
        return concat_envelopes(self._env_rows + [self._env.finish()])

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.abort()
            self.writer = None


def _remove_temp_outputs(out: Path) -> None:
    """Temporary files of a killed run's streaming writers (``.timeseries.parquet.*.tmp``)."""
    for p in out.glob(".timeseries.parquet.*.tmp"):
        p.unlink()


def _finalise(setup: Setup, mdl, out: Path | None, tables, state, chunks_done: int, status: str, istatus: int,
              message: str, wall: float, n_chunks: int, sinks: _SampleSinks | None = None) -> RunResult:
    """Verify the parts, finish the sample outputs, compute the summary, write summary.json; return
    the RunResult.

    With an output directory the parts must first tile the chunks ``[0, next_chunk)`` of the
    checkpoint and match their manifest entries (fidelity.integrity.verify_parts; parts this
    process wrote and whose stat is unchanged are not hashed again, so for a fresh run this is a
    stat per part, no read-back); a bad part raises ``PartError`` before any output is finished.
    ``sinks`` already fed with every sample (a run integrated from chunk 0 in this process feeds
    them at every part write, from the tables just written): close them. Otherwise (a resumed run,
    or re-finalising) one streaming pass over the verified part files feeds fresh sinks —
    ``timeseries.parquet`` (one row group per part) and/or ``envelope.parquet`` (``run.output``)
    and the statistics; in memory, the tables. Only one part is in memory at a time; with
    ``run.output = "envelope"`` the parts of a completed run are deleted (they are needed only to
    resume)."""
    sc = setup.scenario
    ts = sample_times(sc.run.duration_s, sc.run.output_cadence_s)
    mode = sc.run.output
    want_ts, want_env = mode in ("both", "timeseries"), mode in ("both", "envelope")
    n_parts = 0
    if out is not None:
        try:  # [integrity] verify every part before finishing the outputs
            entries = integrity.verify_parts(out, integrity.parts_expected(out), ts, sc.run.chunk_samples,
                                             trust_own_writes=True)
        except BaseException:
            if sinks is not None:
                sinks.abort()
            raise
        n_parts = len(entries)
    dissipative = bool(setup.system.tides.enabled or setup.system.npa.enabled)
    if out is None:
        table = concat_tables(tables or [])
        sinks = _SampleSinks(setup, mdl)
        sinks(table)
    elif sinks is None:             # consolidation: one pass over the parts
        _remove_temp_outputs(out)
        sinks = _SampleSinks(setup, mdl)
        if want_ts:
            consolidate_parts(out, n_parts, sinks=(sinks,))
        else:
            for tb in iter_parts(list_parts(out)[:n_parts]):
                sinks(tb)
    envelope = sinks.close()
    stats = sinks.stats
    if out is not None and want_env:
        write_envelope_atomic(out / "envelope.parquet", envelope, window_s=sc.run.envelope_window_s)
    if out is not None:
        table = ParquetColumns(out / "timeseries.parquet") if want_ts else empty_table()
    conservation = stats.conservation()
    conservation["dissipation_on"] = dissipative
    conservation["note"] = ("dissipation on: energy change includes the physical dissipation; H is conserved "
                            "by the tidal and NPA torques" if dissipative else
                            "conservative run: both are integration errors")
    tb = stats.tidal_bookkeeping()
    if tb is not None:
        conservation["tidal_bookkeeping"] = tb
    summary = {
        "status": status,
        "stop_reason": message,
        "integrator_status": istatus,
        "model": setup.model_name,
        "scenario": {"name": sc.name, "description": sc.description, "source": sc.source,
                     "fingerprint": sc.fingerprint(), "inputs": sc.to_dict()},
        "resolved": _resolved(setup, mdl),
        "run": {"duration_s": float(ts[-1]), "output_cadence_s": sc.run.output_cadence_s,
                "n_samples_planned": int(ts.size), "n_samples": int(stats.n),
                "chunk_samples": sc.run.chunk_samples, "n_chunks": n_chunks, "chunks_done": int(chunks_done),
                "integration_time_s": float(state.t), "wall_time_s": wall, "output": mode,
                "envelope_window_s": sc.run.envelope_window_s, "n_envelope_windows": int(envelope["t_start_s"].size),
                "epoch_utc": sc.run.epoch, "end_utc": _utc_of(sc.run.epoch, stats.last["t_s"] if stats.n else 0.0)},
        "counters": {"nfev": int(state.nfev), "naccept": int(state.naccept), "nreject": int(state.nreject)},
        "conservation": conservation,
        "final": stats.final_metrics(),
        "provenance": _provenance(),
        "files": None,
    }
    if out is not None:
        summary["files"] = {"timeseries": str(out / "timeseries.parquet") if want_ts else None,
                            "envelope": str(out / "envelope.parquet") if want_env else None,
                            "summary": str(out / "summary.json"),
                            "checkpoint": str(out / "checkpoint.json"), "parts": str(out / "parts")}
        write_json_atomic(out / "summary.json", summary)
        if not want_ts and status == "completed":
            # the checkpoint says so first, so a resume never looks for the parts' manifest
            ck = read_json(out / "checkpoint.json")
            ck["parts_removed"] = True
            write_json_atomic(out / "checkpoint.json", ck)
            _drop_stale_parts(out, 0)
    return RunResult(table=table, summary=summary, status=status, message=message, integrator_status=istatus,
                     out_dir=out, setup=setup, envelope=envelope)


def _result_from_files(setup: Setup, out: Path) -> RunResult:
    """RunResult of a finished envelope-only run whose parts were deleted (nothing to re-finalise)."""
    from fidelity.envelope import read_envelope

    summary = read_json(out / "summary.json")
    env = read_envelope(out / "envelope.parquet")[0] if (out / "envelope.parquet").is_file() else None
    st = summary["status"]
    return RunResult(table=empty_table(), summary=summary, status=st, message=summary["stop_reason"],
                     integrator_status=int(summary["integrator_status"]), out_dir=out, setup=setup, envelope=env)
