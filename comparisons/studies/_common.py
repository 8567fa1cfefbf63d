"""Shared machinery of the paper studies (``fidelity study <name>``).

* :class:`StudyOptions` — the command-line options every study receives (SI inside).
* :func:`study_scenario` — the Didymos scenario of Meyer+23 (built-in ``didymos-stable``) with a given
  secondary shape (a/b, b/c), run length, model and user overrides; the primary is the paper's
  390-m sphere for the simple model and the default polyhedron for ``model="hifi"`` (radar shape if
  ``../shared/data/didymos/didymos_primary.obj`` is found, else the generated Didymos-like shape).
* :func:`stream_run` — integrates a scenario chunk by chunk with the project's integrator and
  diagnostics (``fidelity.setup.build_setup``, ``mutual_potential.integrate.integrate_chunk``,
  ``fidelity.output.table_from_samples``: the same calls, sample grid and chunking as
  ``fidelity.run.run_scenario``, hence bit-identical samples) and feeds every chunk to reducers
  instead of keeping the samples, so a 200-year run (10^7 samples at the 600 s cadence, ~3 GB of
  columns) needs only a few MB.
* reducers: :class:`BinnedSeries` (min / max / mean of columns in time bins — the envelopes plotted
  in the paper's 200-year figures; the shared reducer of fidelity.envelope) and :class:`WindowStats` (max / min / mean over given time
  windows — the year-1 / year-5 metrics of Meyer+23 §6, note §E.7, §E.9) and
  :class:`Conservation` (max relative drift of total energy and angular momentum).
* :func:`series_point` — the sweep point function of the run-based studies (long-term,
  integrator-check, other-shapes, qk): one run, returned as binned series (no big arrays).
* small helpers for output files (JSON, Markdown) and lazily imported matplotlib (Agg backend).

Everything is SI; years and degrees appear only in plots and summaries.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from fidelity.config import ConfigError, Scenario, load_scenario
from fidelity.io_util import atomic_write_json, atomic_write_text

from comparisons.plots import pyplot, save_figure  # noqa: F401 - the studies' figure helpers
from fidelity.units import YEAR_S

__all__ = [
    "StudyOptions",
    "BASE_SCENARIO",
    "STABLE_SHAPE",
    "UNSTABLE_SHAPE",
    "SERIES_COLUMNS",
    "default_mesh",
    "study_scenario",
    "BinnedSeries",
    "WindowStats",
    "Conservation",
    "StreamResult",
    "stream_run",
    "series_point",
    "system_summary",
    "run_points",
    "write_json",
    "write_text",
    "pyplot",
    "model_label",
    "model_text",
    "overrides_text",
    "sweep_text",
    "finish_study",
    "save_figure",
    "last_time_above",
    "secular_slope",
]

#: Built-in scenario every study starts from (Meyer+23 Table 1 system, beta = 3 impact, nominal Q/k).
BASE_SCENARIO = "didymos-stable"
#: The paper's stable and unstable secondary shapes (a/b, b/c) (Meyer+23 §2, Table 2).
STABLE_SHAPE = (1.2, 1.1)
UNSTABLE_SHAPE = (1.4, 1.3)
#: Columns reduced into binned series by the run-based studies.
SERIES_COLUMNS = ("libration_rad", "a_m", "e", "energy_secondary_J", "energy_orbit_J", "energy_free_J",
                  "energy_total_J", "energy_excess_J", "roll_rad", "pitch_rad", "yaw_rad")
#: Energies normalised by their pre-impact equilibrium values in the plots (Meyer+23 Figs. 5, 7).
ENERGY_COLUMNS = ("energy_secondary_J", "energy_orbit_J", "energy_free_J", "energy_total_J")


@dataclass(frozen=True)
class StudyOptions:
    """Options shared by every study (parsed from the command line or given in Python).

    out : Path
        Parent output directory; a study writes into ``out/<study>/``.
    years : float or None
        Run length [Julian years] (None: the study's default).
    model : str
        Registered model name ("simple" or "hifi").
    order : int
        Expansion order of the hifi model.
    workers : int or None
        Local process-pool size (None: ``os.cpu_count()``).
    scheduler : str or None
        Dask scheduler address (``tcp://host:8786``); excludes ``workers``.
    grid : int or None
        Points per axis of the shape grid (None: the study's default).
    overrides : dict
        Scenario overrides (``--set section.key=value``) applied to every run.
    cadence_s : float or None
        Output cadence [s] (None: the scenario's 600 s).
    progress : bool
        Progress line on stderr.
    retry_failed : bool
        Recompute sweep points stored as failed.
    extra : dict
        Study-specific options (hera-forecast: members, seed, arrival, survey_days, primary;
        hera-constraint: observations, forecast).
    """

    out: Path = Path("studies")
    years: float | None = None
    model: str = "simple"
    order: int = 4
    workers: int | None = None
    scheduler: str | None = None
    grid: int | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    cadence_s: float | None = None
    progress: bool = True
    retry_failed: bool = False
    extra: Mapping[str, Any] = field(default_factory=dict)

    def study_dir(self, name: str) -> Path:
        d = Path(self.out) / name
        d.mkdir(parents=True, exist_ok=True)
        return d


# --------------------------------------------------------------------------------------------
# Scenarios
# --------------------------------------------------------------------------------------------


def default_mesh() -> str:
    """The primary mesh used with ``--model hifi``, resolved once in the calling process.

    The radar shape (Naidu et al. 2020) ``../shared/data/didymos/didymos_primary.obj`` as an absolute
    path when it is found (``polyhedra.shapes.radar_primary_path``), else ``"default"``, which every
    process resolves to the same generated shape (``polyhedra.shapes.didymos_like_primary``). Resolving
    here, not in the workers, keeps all points of a sweep on one shape: a cluster worker that cannot
    read the radar file at that path fails the point with a clear message instead of silently using
    another shape.
    """
    from polyhedra import shapes

    p = shapes.radar_primary_path()
    return str(Path(p).resolve()) if p is not None else "default"


def model_geometry(model: str, order: int) -> tuple[bool, int | None]:
    """(whether a study run of ``model`` uses the polyhedral primary, its expansion order or None),
    from the model's declared capabilities (mutual_potential.models.ModelInfo): a model that sees the
    primary's figure gets the polyhedron, a model with an expansion order gets ``order``."""
    from fidelity.setup import model_info

    info = model_info(model)
    return info.uses_primary_figure, (int(order) if info.expansion_orders else None)


def study_scenario(a_over_b: float, b_over_c: float, years: float, *, model: str = "simple", order: int = 4,
                   mesh: str | None = None, overrides: Mapping[str, Any] | None = None,
                   cadence_s: float | None = None) -> Scenario:
    """The Meyer+23 Didymos scenario with secondary shape (a/b, b/c), ``years`` long.

    Starts from the built-in ``didymos-stable`` (Table 1 system, rho = 2200 kg/m^3, beta = 3 impact,
    Q_A/k_A = 1e5, Q_B/k_B = 2.5e4, tides and NPA on), sets ``secondary.axis_ratios`` (mean radius
    82 m kept, as the paper does), ``run.years`` and ``run.output_cadence_s``. The primary is the
    paper's sphere of R_A = 390 m for ``model="simple"`` (Meyer+23 Table 1), and the polyhedron
    ``mesh`` (default: :func:`default_mesh`) with ``hifi.order = order`` for ``model="hifi"``.
    User ``overrides`` (dotted keys) are applied last and win.
    """
    ov: dict[str, Any] = {"secondary.axis_ratios": [float(a_over_b), float(b_over_c)], "run.years": float(years)}
    if cadence_s is not None:
        ov["run.output_cadence_s"] = float(cadence_s)
    figure, order_ = model_geometry(model, order)
    if figure:
        ov["primary.shape"] = "polyhedron"
        ov["primary.mesh"] = mesh if mesh is not None else "default"
        if order_ is not None:
            ov["hifi.order"] = order_
    else:
        ov["primary.shape"] = "sphere"
        ov["primary.radius_m"] = 390.0
    if overrides:
        ov.update(dict(overrides))
    return load_scenario(BASE_SCENARIO).with_overrides(ov)


# --------------------------------------------------------------------------------------------
# Reducers
# --------------------------------------------------------------------------------------------


class BinnedSeries:
    """Min, max and mean of columns in ``n_bins`` equal time bins over [0, duration_s]: the shared
    envelope reducer (fidelity.envelope.EnvelopeReducer, windows of ``duration_s / n_bins`` from
    t = 0, the last one closed at the end time) in the JSON layout of the studies' ``series``.

    A sample at time t goes to bin ``floor(t / width)`` (the last bin is closed at the end time).
    Bins without samples hold NaN.
    """

    def __init__(self, duration_s: float, n_bins: int, columns: Sequence[str] = SERIES_COLUMNS):
        from fidelity.envelope import EnvelopeReducer

        if n_bins < 1:
            raise ValueError(f"n_bins must be >= 1, got {n_bins}")
        self.duration_s = float(duration_s)
        self.n_bins = int(n_bins)
        self.columns = tuple(columns)
        self.width = self.duration_s / self.n_bins
        self.edges = np.linspace(0.0, self.duration_s, self.n_bins + 1)
        self._red = EnvelopeReducer(self.width, 0.0, self.columns, t_end_s=self.duration_s)
        self._rows = []

    def add(self, table: Mapping[str, np.ndarray]) -> None:
        self._rows.append(self._red.update(table["t_s"], table))

    def to_dict(self) -> dict:
        from fidelity.envelope import concat_envelopes

        env = concat_envelopes(self._rows + [self._red.finish()], self.columns)
        self._rows = [env]
        k = np.clip(np.rint(env["t_start_s"] / self.width).astype(np.int64), 0, self.n_bins - 1)
        count = np.zeros(self.n_bins, dtype=np.int64)
        count[k] = env["n_samples"]
        out = {"t_mid_s": (0.5 * (self.edges[:-1] + self.edges[1:])).tolist(),
               "edges_s": self.edges.tolist(), "count": count.tolist(), "columns": {}}
        for c in self.columns:
            stats = {}
            for st in ("min", "max", "mean"):
                v = np.full(self.n_bins, np.nan)
                v[k] = env[f"{c}_{st}"]
                stats[st] = v.tolist()
            out["columns"][c] = stats
        return out


class WindowStats:
    """Max, min, mean and count of columns over named closed time windows ``{name: (t0, t1)}`` [s]."""

    def __init__(self, windows: Mapping[str, tuple[float, float]], columns: Sequence[str]):
        self.windows = {k: (float(a), float(b)) for k, a_b in windows.items() for a, b in [a_b]}
        self.columns = tuple(columns)
        self.stats = {w: {c: [-np.inf, np.inf, 0.0] for c in self.columns} for w in self.windows}
        self.count = {w: 0 for w in self.windows}

    def add(self, table: Mapping[str, np.ndarray]) -> None:
        t = np.asarray(table["t_s"])
        for w, (t0, t1) in self.windows.items():
            m = (t >= t0) & (t <= t1)
            n = int(np.count_nonzero(m))
            if n == 0:
                continue
            self.count[w] += n
            for c in self.columns:
                v = np.asarray(table[c])[m]
                s = self.stats[w][c]
                s[0] = max(s[0], float(np.max(v)))
                s[1] = min(s[1], float(np.min(v)))
                s[2] += float(np.sum(v))

    def max(self, window: str, column: str) -> float:
        return self.stats[window][column][0] if self.count[window] else math.nan

    def min(self, window: str, column: str) -> float:
        return self.stats[window][column][1] if self.count[window] else math.nan

    def mean(self, window: str, column: str) -> float:
        n = self.count[window]
        return self.stats[window][column][2] / n if n else math.nan

    def absmax(self, window: str, column: str) -> float:
        return max(abs(self.max(window, column)), abs(self.min(window, column)))


class Conservation:
    """Streaming energy / angular-momentum errors over all samples: the one implementation,
    :class:`fidelity.runstats.RunStats` (the errors of :func:`fidelity.output.conservation_errors`),
    fed chunk by chunk.

    Both normalisations: ``max_rel_energy_error`` = max |E - E0|/|E0| and ``max_rel_H_error`` =
    max |H - H0|/|H0| (totals, E = energy_total_J), and ``max_energy_error_over_free`` =
    max |E - E0| / |E_free(0)| (orbit + secondary, the catalogue's normalisation: the primary's ~125x
    larger spin energy cannot hide an error) with ``final_energy_change_over_free``.
    """

    def __init__(self):
        from fidelity.runstats import RunStats

        self._st = RunStats(None)

    def add(self, table: Mapping[str, np.ndarray]) -> None:
        self._st.update_drift(table)

    def _c(self, key: str) -> float:
        v = self._st.conservation()[key]
        return 0.0 if v is None else v

    E0 = property(lambda self: None if self._st.E0 is None else float(self._st.E0), doc="E_total(0) [J]")
    Efree0 = property(lambda self: None if self._st.Efree0 is None else float(self._st.Efree0),
                      doc="E_free(0) [J]")
    max_dE = property(lambda self: self._c("max_rel_energy_error"), doc="max |E - E0| / |E0|")
    max_dH = property(lambda self: self._c("max_rel_H_error"), doc="max |H - H0| / |H0|")
    final_dE = property(lambda self: self._c("final_rel_energy_change"), doc="(E_end - E0) / |E0|")
    max_dE_free = property(lambda self: self._c("max_energy_error_over_free"), doc="max |E - E0| / |E_free(0)|")

    @property
    def final_dE_free(self) -> float:
        """(E_end - E0) / |E_free(0)|."""
        st = self._st
        return 0.0 if st.E0 is None else float((st.E_last - st.E0) / abs(st.Efree0))

    def to_dict(self) -> dict:
        return {"max_rel_energy_error": self.max_dE, "final_rel_energy_change": self.final_dE,
                "max_rel_H_error": self.max_dH, "E0_J": self.E0,
                "max_energy_error_over_free": self.max_dE_free, "final_energy_change_over_free": self.final_dE_free,
                "E_free0_J": self.Efree0}


# --------------------------------------------------------------------------------------------
# Streaming run
# --------------------------------------------------------------------------------------------


@dataclass
class StreamResult:
    """Outcome of :func:`stream_run` (no samples: the reducers hold what was kept).

    status : "completed" or "failed"; integrator_status : 0 ok, else the integrate.py code;
    message : stop reason; t_end_s : last sample time [s]; n_samples : samples produced;
    wall_s : wall time [s]; counters : nfev / naccept / nreject; setup : fidelity.setup.Setup;
    pre_impact, initial : dict of every output column at the pre-impact equilibrium / at t = 0.
    """

    status: str
    integrator_status: int
    message: str
    t_end_s: float
    n_samples: int
    wall_s: float
    counters: dict
    setup: Any
    pre_impact: dict
    initial: dict


def stream_run(scenario: Scenario, model: str = "simple", reducers: Sequence[Any] = (),
               model_options: dict | None = None) -> StreamResult:
    """Integrate ``scenario`` with ``model`` and pass every chunk's output table to each reducer.

    The chunk loop is ``fidelity.run.iter_chunks``, the one used by ``run_scenario`` (so the samples
    are bit-identical to that driver's), here without writing files or keeping the samples.
    """
    from fidelity.output import table_from_samples
    from fidelity.run import _n_chunks, run_chunks, sample_times
    from fidelity.setup import build_setup
    from fidelity.sinks import ReducerSink, RunInfo, drive
    from mutual_potential.integrate import initial_state

    if scenario.run.duration_s is None:
        raise ConfigError("run.years", "the run length is not set")
    t_wall = time.monotonic()
    setup, mdl = build_setup(scenario, model, model_options=model_options)
    it = scenario.integrator
    state = initial_state(mdl, setup.y0, 0.0, rtol=it.rtol, atol=it.atol)
    # the reducers are a sink of the run (fidelity.sinks), fed by the driver's own chunk loop
    sink = ReducerSink(reducers)
    info = RunInfo(setup=setup, model=mdl, model_name=model, label=model, n_chunks=_n_chunks(scenario), first_chunk=0,
                   t_end_s=float(sample_times(scenario.run.duration_s, scenario.run.output_cadence_s)[-1]))
    end = drive(run_chunks(setup, mdl, state), [sink], info, state)
    if end.error is not None:
        raise end.error
    state = end.state
    status, istatus, message, t_end, n = end.status, end.integrator_status, end.message, sink.t_end_s, sink.n_samples
    pre = table_from_samples(mdl, np.zeros(1), setup.y_pre_impact[None, :])
    ini = table_from_samples(mdl, np.zeros(1), setup.y0[None, :])
    return StreamResult(status=status, integrator_status=istatus, message=message, t_end_s=t_end, n_samples=n,
                        wall_s=time.monotonic() - t_wall,
                        counters={"nfev": int(state.nfev), "naccept": int(state.naccept),
                                  "nreject": int(state.nreject)},
                        setup=setup, pre_impact={k: float(v[0]) for k, v in pre.items()},
                        initial={k: float(v[0]) for k, v in ini.items()})


def system_summary(setup) -> dict:
    """Plain numbers of the resolved system that the analytic overlays need (SI)."""
    sy = setup.system
    A, B = sy.primary, sy.secondary
    Ib = [float(x) for x in B.inertia]
    return {"M_A_kg": A.mass, "M_B_kg": B.mass, "R_A_m": A.radius_eq, "R_B_m": B.radius_eq,
            "density_kg_m3": setup.density_secondary, "G": sy.G, "inertia_B_kg_m2": Ib,
            "S": B.shape_parameter, "C_dimless": Ib[2] / (B.mass * B.radius_eq ** 2),
            "semiaxes_B_m": list(B.semiaxes) if B.semiaxes is not None else None,
            "qk_primary": sy.tides.qk_primary, "qk_secondary": sy.tides.qk_secondary,
            "tides_on": sy.tides.enabled, "npa_on": sy.npa.enabled, "primary_kind": A.kind,
            "order": sy.order, "separation_m": (setup.scenario.run.separation_m if setup.separation_m is None
                                            else setup.separation_m)}


def series_point(point: dict) -> dict:
    """Sweep point function of the run-based studies: one run, reduced to binned series.

    Parameters (plain JSON): ``label``, ``a_over_b``, ``b_over_c``, ``years``, ``model``, ``order``,
    ``mesh`` (hifi primary or None), ``overrides`` (dotted-key dict), ``n_bins``, ``cadence_s`` (or None).

    Returns a dict: ``label``, ``status``, ``message``, ``series`` (:meth:`BinnedSeries.to_dict`),
    ``pre_impact`` / ``initial`` (every output column at the pre-impact equilibrium and at t = 0),
    ``conservation`` (:class:`Conservation`), ``system`` (:func:`system_summary`), ``first_year``
    (max |roll|, |pitch|, libration and max e over the first year, or the first half of a shorter run),
    ``t_end_s``, ``wall_s``, ``counters``. A failed integration is returned (not raised), with the
    samples produced so far reduced, so the long run's data are kept.
    """
    sc = study_scenario(point["a_over_b"], point["b_over_c"], point["years"], model=point["model"],
                        order=point.get("order", 4), mesh=point.get("mesh"), overrides=point.get("overrides") or {},
                        cadence_s=point.get("cadence_s"))
    T = sc.run.duration_s
    n_samples = int(T / sc.run.output_cadence_s) + 1
    n_bins = max(1, min(int(point.get("n_bins", 1000)), n_samples // 2))
    series = BinnedSeries(T, n_bins)
    W = min(YEAR_S, 0.5 * T)
    win = WindowStats({"first": (0.0, W)}, ("roll_rad", "pitch_rad", "yaw_rad", "libration_rad", "e"))
    cons = Conservation()
    res = stream_run(sc, point["model"], (series, win, cons))
    return {"label": point["label"], "status": res.status, "message": res.message,
            "integrator_status": res.integrator_status, "t_end_s": res.t_end_s, "n_samples": res.n_samples,
            "wall_s": res.wall_s, "counters": res.counters, "series": series.to_dict(),
            "pre_impact": res.pre_impact, "initial": res.initial, "conservation": cons.to_dict(),
            "system": system_summary(res.setup),
            "first_year": {"window_s": W, "roll_absmax_rad": win.absmax("first", "roll_rad"),
                           "pitch_absmax_rad": win.absmax("first", "pitch_rad"),
                           "yaw_absmax_rad": win.absmax("first", "yaw_rad"),
                           "libration_max_rad": win.max("first", "libration_rad"),
                           "e_max": win.max("first", "e")}}


def run_points(points: list[dict], func, store: Path, opts: StudyOptions):
    """Run sweep ``points`` through ``comparisons.sweep.run_sweep`` with the study's executor options."""
    from comparisons.sweep import run_sweep

    if opts.scheduler is not None and opts.workers is not None:
        raise ConfigError("workers", "--workers applies to the local process pool; with --scheduler the "
                          "cluster decides")
    return run_sweep(points, func, store, workers=opts.workers, scheduler=opts.scheduler, progress=opts.progress,
                     retry_failed=opts.retry_failed)


# --------------------------------------------------------------------------------------------
# Analysis helpers
# --------------------------------------------------------------------------------------------


def last_time_above(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """Last time [s] at which ``y > level`` (the envelope's settling time); None if y never
    drops to ``level`` before the end (still above at the last finite point)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if y.size == 0:
        return None
    above = np.flatnonzero(y > level)
    if above.size == 0:
        return float(t[0])
    if above[-1] == y.size - 1:
        return None
    return float(t[above[-1]])


def secular_slope(t: np.ndarray, y: np.ndarray, t_from: float) -> tuple[float, float]:
    """Least-squares slope of ``y(t)`` over ``t >= t_from`` and its standard error (units of y per s)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    m = (t >= t_from) & np.isfinite(y)
    if np.count_nonzero(m) < 3:
        return math.nan, math.nan
    tt, yy = t[m], y[m]
    A = np.column_stack([tt - tt.mean(), np.ones_like(tt)])
    coef, res, *_ = np.linalg.lstsq(A, yy, rcond=None)
    dof = max(1, tt.size - 2)
    resid = yy - A @ coef
    se = math.sqrt(float(resid @ resid) / dof / float(((tt - tt.mean()) ** 2).sum()))
    return float(coef[0]), se


# --------------------------------------------------------------------------------------------
# Files and plotting
# --------------------------------------------------------------------------------------------


def write_json(path: Path, obj: Any) -> Path:
    """Write JSON atomically (fidelity.io_util.atomic_write_json: temporary file, fsync, os.replace)."""
    return atomic_write_json(path, obj)


def write_text(path: Path, text: str) -> Path:
    """Write text atomically (fidelity.io_util.atomic_write_text)."""
    return atomic_write_text(path, text)


def model_label(opts: StudyOptions) -> str:
    """The model of a study with its expansion order where it has one (:func:`model_geometry`):
    "simple" or "hifi order 4"."""
    order = model_geometry(opts.model, opts.order)[1]
    return opts.model + ("" if order is None else f" order {order}")


def model_text(opts: StudyOptions) -> str:
    """The summary.md phrase naming the model: "Model `simple`" or "Model `hifi` order 4"."""
    order = model_geometry(opts.model, opts.order)[1]
    return f"Model `{opts.model}`" + ("" if order is None else f" order {order}")


def overrides_text(opts: StudyOptions) -> str:
    """The ``--set`` overrides of a study for summary.md (``none`` without any)."""
    return str(dict(opts.overrides) or "none")


def sweep_text(sweep) -> str:
    """Point counts of a finished (or interrupted) sweep for summary.md."""
    return f"{sweep.n_done} done, {sweep.n_failed} failed, {sweep.n_pending} pending"


def finish_study(d: Path, md: str, files: Sequence, *, ok: bool, summary: Any, **extra) -> dict:
    """Write ``d/summary.md`` and return the study's result, the same keys for every study:
    ``ok`` (all points finished and the study's own criterion, if any, met), ``files`` (every file
    written, summary.md last, as str), ``summary`` (the study's summary data) and ``data`` (the same
    object, the name some studies used first), plus study-specific ``extra`` keys."""
    paths = [str(f) for f in files] + [str(write_text(Path(d) / "summary.md", md))]
    return {"ok": bool(ok), "files": paths, "summary": summary, "data": summary, **extra}


def fmt(x: float | None, spec: str = ".4g") -> str:
    """Format a number for the Markdown summaries (None/NaN -> 'n/a'; comparisons.report.fmt_number)."""
    from comparisons.report import fmt_number

    return fmt_number(x, spec, missing="n/a")