"""Model-vs-model comparison (Meyer+23 §5 "Validation"): run the sphere–ellipsoid (``simple``) and the
polyhedron–ellipsoid (``hifi``) models from ONE initial state, record both, align the samples, and
write figures, metrics and a verdict.

One system, one state
---------------------
The scenario's primary is the Didymos polyhedron (``mesh = "default"``). The ``hifi`` model uses it
as is (order ``hifi.order``). The ``simple`` model needs a sphere: ``fidelity.setup`` replaces the
polyhedron by the sphere of the **same mass and density**, radius = the polyhedron's
**volume-equivalent radius** R_eq (390.04 m for the radar shape). Mass is what the orbit feels (a
sphere's exterior field is exactly G M / r); R_eq at the same density keeps the mass and the tidal
band time tau = sqrt(6/(pi G rho)) (note §B.3), and R_eq is the tidal reference radius the hifi model
uses for a polyhedral primary (note §B.1), so both models get the same tidal torque magnitudes. What
the simple model drops is the primary's figure (its J2: eps_A = 2.3e-3 in the synchronous rate,
note §E.3).

One initial state is computed (default: the ``hifi`` model's synchronous equilibrium — the
equilibrium of the real, non-spherical system — followed by the impact, or the explicit
``[initial_state]``; ``initial_from="simple"`` takes the sphere–ellipsoid equilibrium instead) and
both models are integrated from it with the same integrator settings and output grid, through
:func:`fidelity.run.run_scenario` (``y0=``), so the samples align by construction (asserted).

Files in ``out_dir``
--------------------
``compare.mcap`` (Foxglove: ``/simple/*``, ``/hifi/*`` state/envelope/tf/scene, ``/diff/state|envelope``)
with its layout ``compare.foxglove.json``,
``compare.rrd`` (Rerun: subtrees ``/simple``, ``/hifi``, ``/diff``, ``/world``; blueprint inside and
``compare.rbl``), ``simple/`` and ``hifi/`` (each model's ``timeseries.parquet`` + ``summary.json``),
``energy.png``, ``euler.png``, ``differences.png``, ``libration_envelope.png``, ``report.md``,
``report.json``. Recording is streamed per chunk inside the recorders' context manager, so a
Ctrl-C or a failure leaves complete, readable .mcap/.rrd files with every sample produced so far.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from fidelity.config import ConfigError, Scenario
from fidelity.output import table_from_samples
from fidelity.run import RunResult, run_scenario
from fidelity.setup import build_setup

from . import metrics as M

__all__ = ["DIFF_COLUMNS", "CompareResult", "common_initial_state", "reference_energies", "run_compare",
           "align", "difference_columns", "FILES"]

#: Columns whose differences (second - first model) are recorded on /diff (angles wrapped).
DIFF_COLUMNS = ("roll_rad", "pitch_rad", "yaw_rad", "libration_rad", "separation_m", "a_m", "e",
                "energy_orbit_J", "energy_secondary_J", "energy_free_J", "energy_total_J")
_WRAPPED = ("roll_rad", "pitch_rad", "yaw_rad")
FILES = ("compare.mcap", "compare.rrd", "report.md", "report.json")


@dataclass
class CompareResult:
    """Outcome of :func:`run_compare`.

    labels : the two model labels (recording subtrees); results : {label: RunResult};
    t : aligned sample times [s]; tables : {label: columns} (full, unaligned); metrics, verdict :
    from comparisons.metrics; files : {name: path}; status : "completed" | "failed" |
    "interrupted" | "stopped"; wall_time_s; record_time_s : time spent in the recorders.
    """

    labels: tuple
    results: dict
    t: np.ndarray
    tables: dict
    metrics: dict | None
    verdict: dict | None
    files: dict
    status: str
    wall_time_s: float
    initial_state: dict = field(default_factory=dict)
    record_time_s: float = 0.0
    reference: dict | None = None  # comparisons.reference.reference_section (--reference)
    budget: dict | None = None
    ensemble: dict | None = None

    @property
    def exit_code(self) -> int:
        return {"completed": 0, "failed": 3}.get(self.status, 130)


def common_initial_state(scenario: Scenario, initial_from: str = "hifi", *, model_options: dict | None = None,
                         built: tuple | None = None):
    """The one initial state of a comparison: ``(y_pre_impact, y0, setup)`` of model ``initial_from``.

    ``y_pre_impact``: the synchronous equilibrium of that model's system (note §E.3) with the
    ``[initial_state]`` replacements; ``y0``: after the impact (note §E.2). Both (20,), DESIGN.md layout.
    ``built``: that model's ``(Setup, Model)`` if already built (fidelity.setup.build_setup).
    """
    setup, _ = built if built is not None else build_setup(scenario, initial_from, model_options=model_options)
    return setup.y_pre_impact.copy(), setup.y0.copy(), setup


def reference_energies(scenario: Scenario, model: str, y_pre: np.ndarray, *, model_options=None,
                       built: tuple | None = None) -> dict:
    """Each energy column of ``model`` at the pre-impact state [J] (plot normalisation, note §E.9);
    ``built``: the model's ``(Setup, Model)`` if already built."""
    _, mdl = built if built is not None else build_setup(scenario, model, model_options=model_options)
    tb = table_from_samples(mdl, np.zeros(1), np.asarray(y_pre, float).reshape(1, -1))
    return {c: float(tb[c][0]) for c in tb if c.startswith("energy_")}


class _DiffSink:
    """A fidelity.sinks.RunSink of the second model's run: differences (this chunk - the first
    model's samples at the same times, :func:`difference_columns`) to ``recorder.log_differences``
    for every chunk, the failed last one included (asserting that the sample times agree)."""

    def __init__(self, first_table, recorder):
        self.a, self.rec, self.k0 = first_table, recorder, 0

    def open(self, info) -> None:
        pass

    def write(self, chunk) -> None:
        n, k0 = chunk.n_samples, self.k0
        self.k0 += n
        m = min(n, self.a["t_s"].size - k0)
        if m <= 0:
            return
        if not np.array_equal(self.a["t_s"][k0:k0 + m], chunk.table["t_s"][:m]):
            raise AssertionError("sample times differ between the models: the runs are not aligned")
        self.rec.log_differences(chunk.table["t_s"][:m], difference_columns(self.a, chunk.table, k0, m))

    def close(self, end) -> None:
        pass


def build_setups(scenario: Scenario, models: Sequence[str], model_options: dict | None = None) -> dict:
    """``{model: (Setup, Model)}``: the one set-up of each distinct model of a comparison, built once
    (fidelity.setup.build_setup) and used for the initial state, the reference energies, the
    reference check and the runs."""
    return {m: build_setup(scenario, m, model_options=model_options) for m in dict.fromkeys(models)}


def align(tables: dict) -> np.ndarray:
    """Common sample times of the runs: the shortest run's times, asserted identical in the others
    (same output grid by construction: t_k = k * cadence, DESIGN.md chunking)."""
    ts = [np.asarray(tb["t_s"], float) for tb in tables.values()]
    n = min(t.size for t in ts)
    t0 = ts[0][:n]
    for lab, t in zip(tables, ts):
        if not np.array_equal(t[:n], t0):
            raise AssertionError(f"sample times of '{lab}' differ from the others: the runs are not aligned")
    return t0.copy()


def _labels(models: Sequence[str]) -> tuple:
    labs = []
    for m in models:
        lab = m
        while lab in labs:
            lab = lab + "_b"
        labs.append(lab)
    return tuple(labs)


def _check_out(out: Path) -> None:
    from fidelity import preflight
    from fidelity.io_util import ensure_new_output_dir

    preflight.check_output_dir(out)  # not a file, not under a file, writable
    ensure_new_output_dir(out, FILES, what="a comparison", hint="choose another --out")


def run_compare(scenario: Scenario, out_dir: str | os.PathLike, *, models: Sequence[str] = ("simple", "hifi"),
                initial_from: str = "hifi", mcap: bool = True, rrd: bool = True, figures: bool = True,
                progress_factory: Callable[[str], Any] | None = None, window_s: float | None = None,
                thresholds_path=None, model_options: dict | None = None,
                mcap_state_encoding: str = "protobuf", mcap_compression: str | None = "zstd",
                record_plan=None, chunk_hook: Callable[[str, Any], None] | None = None,
                write_parquet: bool = True, reference=None, budget: bool = False, ensemble: int | None = None,
                ensemble_options: dict | None = None) -> CompareResult:
    """Run ``models`` (two) on ``scenario`` from one initial state and write the comparison.

    Parameters
    ----------
    scenario : Scenario
        Validated scenario with its run length set (``run.years`` / ``run.days``).
    out_dir : path
        Output directory (created; must not already hold a comparison).
    models : two registered model names, baseline first (default ``("simple", "hifi")``; the same name
        twice is allowed, e.g. for tests — the second label gets a ``_b`` suffix).
    initial_from : model whose set-up gives the common initial state (default ``"hifi"``), or
        ``"each"``: every model from its own equilibrium followed by the impact (not one state; the
        paper's set-up), to separate the direct model difference from the initial-state mismatch.
    mcap, rrd : write ``compare.mcap`` / ``compare.rrd``.
    figures : write the PNG figures.
    progress_factory : ``label -> progress callable(t_done_s, t_total_s)`` (e.g. a ProgressBar per model).
    window_s : envelope window [s] (comparisons.metrics).
    thresholds_path : thresholds file (default: [compare] of the packaged fidelity/thresholds.toml).
    model_options : extra ``build_model`` options for both models.
    mcap_state_encoding : ``"protobuf"`` (default; bit-exact, ~2x cheaper than ``"json"``, see
        bench/bench_compare.py) or ``"json"``.
    mcap_compression : MCAP chunk compression, ``"zstd"`` (default), ``"lz4"`` or None. The recordings
        hold the envelope of the whole run plus full-rate windows (``record_plan``), so compression
        costs little (bench/bench_compare.py).
    record_plan : fidelity.record.RecordingPlan, optional
        What the recordings hold (default: envelope per ``run.envelope_window_s`` over the whole run,
        full rate in the first and last 10 days, epoch = the DART impact; fidelity/record/plan.py).
    chunk_hook : ``hook(label, ChunkInfo)`` after every chunk (tests: interruption).
    write_parquet : also write each model's ``timeseries.parquet`` + ``summary.json`` into
        ``out_dir/<label>/``.
    reference : fidelity.reference.Reference, optional
        An external reference trajectory (``fidelity compare --reference``): ``scenario`` must be its
        ``ref.scenario`` (possibly with overrides); it is recorded as a third trajectory
        (``/reference``), compared with each model at its sample times (report ``reference``) and
        drawn in the figures (comparisons/reference.py).
    budget : also compute the error budget of every verdict check (comparisons.budget: reruns at a
        10x tighter tolerance and, for hifi, at order N+2).
    ensemble : M >= 4: also run M perturbed members per model and let their distributions decide
        the verdict (comparisons.ensemble); ``ensemble_options``: ``seed``, ``perturbation_rad``,
        ``workers``, ``scheduler``, ``executor``, ``progress`` (see ensemble.run_ensemble).

    Returns
    -------
    CompareResult
        A KeyboardInterrupt is re-raised after the files are closed (the recordings then hold every
        sample produced); an integration failure of a model gives ``status = "failed"`` and the
        metrics of the aligned samples.
    """
    models = tuple(models)
    if len(models) != 2:
        raise ConfigError("models", f"a comparison needs exactly two models, got {list(models)}")
    if scenario.run.duration_s is None:
        raise ConfigError("run.years", "the run length is not set (run.years or run.days, or --years/--days)")
    labels = _labels(models)
    if ensemble is not None:
        from .ensemble import validate_options

        validate_options(ensemble, ensemble_options)  # bad input before any work
    out = Path(out_dir)
    _check_out(out)
    out.mkdir(parents=True, exist_ok=True)
    thresholds = M.load_thresholds(thresholds_path)
    t_wall0 = time.monotonic()
    if initial_from not in ("each",) + models:
        raise ConfigError("initial_from", f"must be one of the compared models {list(models)} or 'each', "
                          f"got {initial_from!r}")
    # one set-up per model for the whole comparison (initial state, energies, reference check, runs)
    built = build_setups(scenario, models + ((initial_from,) if initial_from != "each" else ()), model_options)
    # on a cold numba cache the later models' kernels compile in a second process while the first
    # model runs (fidelity.warmup; skipped when they are cached)
    from fidelity import warmup

    warm = {m: warmup.start(built[m], scenario, m, model_options) for m in dict.fromkeys(models[1:])
            if m != models[0]}
    ref_check = None
    if reference is not None:  # conventions checked on the reference's own states before any work
        from fidelity.reference import consistency

        hifi = built["hifi"] if "hifi" in built else build_setup(scenario, "hifi", model_options=model_options)
        ref_check = consistency(reference, hifi[1])

    # "each": every model from its own equilibrium + the same impact (the paper's set-up, Meyer+23 §5),
    # which isolates the direct effect of the primary's figure from the initial-state mismatch
    first = models[-1] if initial_from == "each" else initial_from
    y_pre, y0, ref_setup = common_initial_state(scenario, first, built=built[first])
    run_y0 = (None, None) if initial_from == "each" else (y0, y_pre)
    ref_E = {lab: reference_energies(scenario, m, y_pre if initial_from != "each" else built[m][0].y_pre_impact,
                                     built=built[m])
             for lab, m in zip(labels, models)}
    meta = {"kind": "fidelity compare", "scenario": scenario.name, "fingerprint": scenario.fingerprint(),
            "source": scenario.source, "models": dict(zip(labels, models)), "hifi_order": scenario.hifi.order,
            "initial_from": initial_from, "duration_s": scenario.run.duration_s,
            "run_id": f"compare-{scenario.name}-{scenario.fingerprint()[:12]}"}

    files: dict[str, str] = {}
    from fidelity.record import RecordingPlan, open_recording, parse_epoch

    if record_plan is None:
        from fidelity.envelope import DEFAULT_ENVELOPE_WINDOW_S

        record_plan = RecordingPlan.for_run(scenario.run.duration_s, getattr(scenario.run, "envelope_window_s", None)
                                            or DEFAULT_ENVELOPE_WINDOW_S, epoch_ns=parse_epoch(scenario.run.epoch))
    multi = None
    if mcap or rrd:
        files.update({"mcap": str(out / "compare.mcap"), "mcap_layout": str(out / "compare.foxglove.json")}
                     if mcap else {})
        if rrd:
            files["rrd"] = str(out / "compare.rrd")
        multi = open_recording(mcap=out / "compare.mcap" if mcap else None, rrd=out / "compare.rrd" if rrd else None,
                               models=labels + (("reference",) if reference is not None else ()),
                               plan=record_plan, metadata=meta, compression=mcap_compression,
                               state_encoding=mcap_state_encoding,
                               recording_name=f"compare {scenario.name} {labels[0]} vs {labels[1]} "
                                              f"{scenario.run.duration_s / 31557600.0:.3g} yr")
    results: dict[str, RunResult] = {}
    status = "completed"
    interrupted: BaseException | None = None
    from fidelity.record import TimedRecorder

    rec = TimedRecorder(multi) if multi is not None else None   # recording overhead in the report
    with (multi if multi is not None else contextlib.nullcontext()):
        try:
            if reference is not None and rec is not None:
                from .reference import record_reference

                record_reference(rec, reference, ref_setup.system)
            for i, (lab, model) in enumerate(zip(labels, models)):
                # differences (second - first model) go to both files: Rerun /diff, MCAP /diff/state
                # (full-rate windows) and the /diff envelope over the whole run
                sinks = [_DiffSink(results[labels[0]].table, rec)] if i == 1 and rec is not None else []
                cb = (lambda info, lab=lab: chunk_hook(lab, info)) if chunk_hook is not None else None
                prog = progress_factory(lab) if progress_factory is not None else None
                if model in warm:
                    warm.pop(model).wait()   # its kernels are then loaded from the cache
                try:
                    res = run_scenario(scenario, model, out_dir=(out / lab) if write_parquet else None,
                                       progress=prog, callback=cb, model_options=model_options,
                                       recorder=rec, record_as=lab, y0=run_y0[0], y_pre_impact=run_y0[1],
                                       sinks=sinks, setup=built[model])
                finally:
                    if prog is not None and hasattr(prog, "close"):
                        prog.close()
                results[lab] = res
                if res.status == "failed":
                    status = "failed"
                elif res.status != "completed":
                    status = res.status
                    break
        except KeyboardInterrupt as exc:
            status, interrupted = "interrupted", exc
            if multi is not None:
                multi.close(f"interrupted: {type(exc).__name__}")  # run_end records the interruption
        finally:
            for w in warm.values():   # a model that was not reached: its warm-up child is not needed
                w.kill()
    record_time = rec.seconds if rec is not None else 0.0

    wall = time.monotonic() - t_wall0
    init = {"initial_from": initial_from, "y_pre_impact": y_pre.tolist(), "y0": y0.tolist(),
            "primary_approximation": {lab: r.setup.primary_approximation for lab, r in results.items()}}
    tables = {lab: r.table for lab, r in results.items()}
    if interrupted is not None or len(results) < 2:
        res = CompareResult(labels=labels, results=results, t=np.empty(0), tables=tables, metrics=None,
                            verdict=None, files=files, status=status, wall_time_s=wall, initial_state=init,
                            record_time_s=record_time)
        if interrupted is not None:
            raise interrupted
        return res

    t = align(tables)
    met = M.compare_metrics(t, tables, ref_E, window_s=window_s)
    ver = M.verdict(met, thresholds)
    from . import budget as _budget  # error budget and ensemble: hooks only, the code is in their modules

    bud = (_budget.compute_budget(scenario, results, dict(zip(labels, models)), thresholds, met["duration_s"],
                                  window_s=window_s, model_options=model_options, progress_factory=progress_factory)
           if budget and status == "completed" else None)
    _budget.annotate_verdict(ver, bud, labels)
    _budget.tumbling_note(ver, met, thresholds, ensemble)
    ens = None
    if ensemble is not None and status == "completed":
        from . import ensemble as _ens

        eo = dict(ensemble_options or {})
        ens = _ens.run_ensemble(
            scenario, out, dict(zip(labels, models)), {lab: r.setup.y0 for lab, r in results.items()},
            members=ensemble, thresholds_path=thresholds_path, window_s=window_s, duration_s=met["duration_s"],
            model_options=model_options, rate_scale_rad_s=results[labels[-1]].setup.sync_rate,
            main_values={lab: _budget.check_values(_budget.per_model_metrics(r.table["t_s"], r.table, window_s,
                                                                              met["duration_s"]), thresholds)
                         for lab, r in results.items()}, figure=figures, **eo)
        if ens.get("figure"):
            files["ensemble_divergence_png"] = ens["figure"]
        ver = _ens.ensemble_verdict(ver, ens, thresholds, labels)
    result = CompareResult(labels=labels, results=results, t=t, tables=tables, metrics=met, verdict=ver,
                           files=files, status=status, wall_time_s=wall, initial_state=init,
                           record_time_s=record_time, budget=bud, ensemble=ens)
    extra = None
    if reference is not None:
        from . import reference as RF

        result.reference = RF.reference_section(reference, tables, dict(zip(labels, models)), ref_check)
        result.verdict = RF.reference_verdict(result.verdict, result.reference)
        extra = {RF.LABEL: (RF.reference_table(reference), RF.reference_energies_J(reference))}
    if figures:
        from . import plots

        files.update(plots.write_figures(out, t, tables, labels, ref_E, met, extra=extra))
        if reference is not None:
            files["reference_png"] = RF.write_reference_figure(out, reference, tables, result.reference)
    from . import report

    files["report_md"] = str(out / "report.md")
    files["report_json"] = str(out / "report.json")
    for lab in labels:
        if write_parquet:
            files[f"{lab}_dir"] = str(out / lab)
    result.wall_time_s = time.monotonic() - t_wall0
    report.write_reports(out, scenario, result, models=dict(zip(labels, models)), reference_energies=ref_E,
                         ref_setup=ref_setup)
    return result


def difference_columns(tb_a: dict, tb_b: dict, k0: int, m: int, from_full: bool = False) -> dict:
    """``b - a`` of :data:`DIFF_COLUMNS` for rows ``k0 .. k0+m`` of run a's full table against the
    first ``m`` rows of run b's chunk table (or rows ``k0..`` of b's full table when ``from_full``).
    Euler angles are wrapped to [-pi, pi); SI units."""
    sl_a = slice(k0, k0 + m)
    sl_b = slice(k0, k0 + m) if from_full else slice(0, m)
    out = {}
    for c in DIFF_COLUMNS:
        d = np.asarray(tb_b[c][sl_b], float) - np.asarray(tb_a[c][sl_a], float)
        if c in _WRAPPED:
            d = np.mod(d + math.pi, 2 * math.pi) - math.pi
        out[c] = d
    return out
