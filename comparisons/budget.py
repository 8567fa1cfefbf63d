"""Error budget of the verdict of ``fidelity compare`` (``--budget``): how well is each verdict metric
determined numerically, and is the simple–hifi difference larger than that?

For every check of the ``[compare]`` thresholds (fidelity/thresholds.toml) the verdict compares one
metric ``m`` of the two models, ``difference = m_hifi - m_simple``. The budget reruns, from the SAME
common initial state and on the same output grid:

* **numerical** — every model at a tolerance ``tighten`` (default 10) times smaller (``rtol`` and
  ``atol`` both divided). DOP853 is an 8th-order method whose global error scales like the
  tolerance, so the rerun's error is ~10x smaller than the base run's and
  ``u_num,model = |m(tol/10) - m(tol)|`` estimates the base run's numerical error (to ~10 %). The
  difference's numerical uncertainty is ``u_num = sqrt(u_num,simple^2 + u_num,hifi^2)`` (the two
  models' integration errors are independent).
* **truncation** (models with an expansion order: ``hifi``) — the same model at order ``N + 2``
  (default; ``order_step``) at the base tolerance: ``u_trunc = |m_hifi(N+2) - m_hifi(N)|``. ``N + 2``
  rather than ``N + 1`` because for a near-symmetric secondary the odd-degree terms are small and
  ``N + 1`` would underestimate the neglected part; the next even degree is the leading neglected
  term of the series (note §D.5-D.6). (It also contains the rerun's own numerical error, so it is
  conservative by ~u_num,hifi.) The simple model has no truncation parameter: dropping the
  primary's figure and the higher degrees is what the comparison measures, not an uncertainty.
* **combined** ``u = sqrt(u_num^2 + u_trunc^2)`` (independent error sources added in quadrature);
  the difference is **resolved** when ``|difference| > 3 u`` (3 u: a difference that large is not
  plausibly an artefact of the integration or the truncation, whatever the sign of the errors).

Set-up reuse: the reruns take the :class:`~fidelity.setup.Setup` of the comparison's own runs
(density, bodies, system, the common initial state) and build each model once from its system
(``fidelity.setup._build_model``); the tight-tolerance rerun uses that model object (integrals and
the merged expansion tables), the order-``N+2`` rerun builds the only new thing it needs, the
integrals and tables of order ``N+2`` (the tables are cached per order by
``mutual_potential.expansion``). Nothing is recorded (no .mcap/.rrd/parquet): only the metrics.

Without ``--budget`` every check carries ``numerical_uncertainty = truncation_uncertainty =
resolved = None`` and ``verdict.budget = {"computed": false, "note": ...}`` says so.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Mapping

import numpy as np

from . import metrics as M

__all__ = [
    "RESOLVE_FACTOR",
    "per_model_metrics",
    "metric_value",
    "check_values",
    "integrate_setup",
    "compute_budget",
    "annotate_verdict",
    "tumbling_note",
    "verdict_table_md",
    "check_line",
]

#: A difference is resolved when larger than RESOLVE_FACTOR x the combined uncertainty.
RESOLVE_FACTOR = 3.0

_NOT_COMPUTED = ("error budget not computed (run `fidelity compare --budget` to rerun each model at a 10x "
                 "tighter tolerance and the hifi model at order N+2)")


# --------------------------------------------------------------------------------------------
# Metrics of one model (the same definitions as comparisons.metrics.compare_metrics)
# --------------------------------------------------------------------------------------------


def per_model_metrics(t: np.ndarray, table: Mapping[str, np.ndarray], window_s: float | None = None,
                      duration_s: float | None = None) -> dict:
    """Metrics of ONE run, in the layout of one model's entries of
    :func:`comparisons.metrics.compare_metrics`: ``{"angles": {sym: angle_metrics},
    "energies": {col: energy_trend}}``.

    Parameters
    ----------
    t : (n,) sample times [s] (the first n rows of ``table`` are used).
    table : output columns (DESIGN.md output contract, SI).
    window_s : envelope window [s] (default as compare_metrics: 5 d, capped at T/8).
    duration_s : the duration that sets the capped window (default ``t[-1] - t[0]``); pass the
        comparison's duration so that a shorter (failed) rerun uses the same window.
    """
    t = np.asarray(t, float)
    n = t.size
    dur = float(t[-1] - t[0]) if n else 0.0
    W = M.envelope_window(dur if duration_s is None else float(duration_s), window_s)
    ang = M.angles_deg({c: np.asarray(table[c][:n]) for c, _, _ in M.ANGLES})
    out = {"angles": {}, "energies": {}}
    for col, sym, _ in M.ANGLES:
        out["angles"][sym] = M.angle_metrics(t, ang[col], W)
    for col in M.ENERGIES:
        out["energies"][col] = M.energy_trend(t, np.asarray(table[col][:n], float))
    return out


def metric_value(pm: Mapping, metric: str, key: str | None = None) -> float:
    """Value of a thresholds ``metric`` ("<group>:<key>", e.g. ``angles.theta3:first_year_max_deg``)
    in one model's metrics ``pm`` (:func:`per_model_metrics`); ``key`` replaces the part after the
    colon (e.g. the check's ``se_metric``)."""
    group, k = metric.split(":", 1)
    d = pm
    for part in group.split(".") + (key or k).split("."):
        d = d[part]
    return float(d)


def check_values(pm: Mapping, thresholds: Mapping) -> dict:
    """``{check name: {"value": metric, "se": fit standard error or None}}`` of one model's metrics."""
    out = {}
    for name, c in thresholds["checks"].items():
        se = metric_value(pm, c["metric"], c["se_metric"]) if "se_metric" in c else None
        out[name] = {"value": metric_value(pm, c["metric"]), "se": se}
    return out


# --------------------------------------------------------------------------------------------
# Reruns
# --------------------------------------------------------------------------------------------


def integrate_setup(setup, mdl, progress: Callable[[float, float], None] | None = None):
    """Integrate ``setup.y0`` with the built model ``mdl`` on the scenario's output grid, in memory.

    Uses :func:`fidelity.run.iter_chunks` (the run driver's own chunk loop: same grid, same chunking,
    so the samples are those ``fidelity run`` would produce) with ``setup.scenario.integrator``.

    Returns
    -------
    (table, status, message, wall_s)
        ``table``: every output column of the samples produced; ``status``: "completed" or
        "failed" (integration stopped; the samples so far are kept).
    """
    from fidelity.output import concat_tables
    from fidelity.run import iter_chunks, sample_times
    from mutual_potential.integrate import initial_state

    it = setup.scenario.integrator
    t0 = time.monotonic()
    state = initial_state(mdl, setup.y0, 0.0, rtol=it.rtol, atol=it.atol)
    t_end = float(sample_times(setup.scenario.run.duration_s, setup.scenario.run.output_cadence_s)[-1])
    tables, status, message = [], "completed", "done"
    for _, _, res, tb in iter_chunks(setup, mdl, state):
        tables.append(tb)
        if progress is not None:
            progress(float(res.t[-1]) if res.t.size else float(res.state.t), t_end)
        if res.status != 0:
            status, message = "failed", res.message
    return concat_tables(tables), status, message, time.monotonic() - t0


def _close(prog) -> None:
    if prog is not None and hasattr(prog, "close"):
        prog.close()


def _rerun_change(reruns: Mapping, base_vals: Mapping, lab: str, kind: str, name: str, problems: list) -> float:
    """|value of check ``name`` in the ``kind`` rerun of model ``lab`` - its baseline value| (the
    check's unit); NaN, with the reason appended to ``problems``, when that rerun did not complete."""
    st, vals = reruns[(lab, kind)]
    if st != "completed" or vals is None:
        problems.append(f"{lab} {kind} rerun {st}")
        return math.nan
    return abs(vals[name]["value"] - base_vals[lab][name]["value"])


def compute_budget(scenario, results: Mapping[str, Any], models: Mapping[str, str], thresholds: Mapping,
                   duration_s: float, *, window_s: float | None = None, model_options: dict | None = None,
                   tighten: float = 10.0, order_step: int = 2,
                   progress_factory: Callable[[str], Any] | None = None) -> dict:
    """Rerun what the error budget needs and return it (module docstring).

    Parameters
    ----------
    scenario : the comparison's Scenario.
    results : {label: fidelity.run.RunResult} of the comparison (their ``setup`` holds the common
        initial state and the resolved system; their ``table`` the base samples).
    models : {label: model name}, baseline first.
    thresholds : the ``[compare]`` thresholds (comparisons.metrics.load_thresholds).
    duration_s : the comparison's aligned duration [s] (sets the envelope window, as in the verdict).
    tighten : factor by which rtol and atol are divided for the numerical rerun (> 1).
    order_step : order increment of the truncation rerun (>= 1; default 2).
    progress_factory : ``name -> progress callable`` for each rerun (e.g. a ProgressBar).

    Returns
    -------
    dict with ``computed: True``, the method, ``tolerances``, ``runs`` (per rerun: model, label,
    kind, rtol, atol, order, status, wall_time_s, nfev-free summary), and ``checks``
    {name: {difference, numerical_uncertainty, numerical_uncertainty_by_model,
    truncation_uncertainty, combined_uncertainty, resolved, values}}.
    """
    from fidelity.setup import _build_model

    if not (tighten > 1.0):
        raise ValueError(f"tighten must be > 1, got {tighten!r}")
    if int(order_step) < 1:
        raise ValueError(f"order_step must be >= 1, got {order_step!r}")
    it = scenario.integrator
    tight = scenario.with_overrides({"integrator.rtol": it.rtol / tighten, "integrator.atol": it.atol / tighten})
    labels = list(models)
    base_vals, runs, reruns = {}, [], {}
    t_wall0 = time.monotonic()
    for lab in labels:
        res = results[lab]
        t = np.asarray(res.table["t_s"], float)
        base_vals[lab] = check_values(per_model_metrics(t, res.table, window_s, duration_s), thresholds)

    def rerun(lab: str, kind: str, setup, mdl, rtol: float, atol: float, order):
        name = f"{lab} {kind}"
        prog = progress_factory(name) if progress_factory is not None else None
        try:
            table, status, message, wall = integrate_setup(setup, mdl, prog)
        finally:
            _close(prog)
        t = np.asarray(table["t_s"], float)
        vals = check_values(per_model_metrics(t, table, window_s, duration_s), thresholds) if t.size > 1 else None
        runs.append({"label": lab, "model": models[lab], "kind": kind, "rtol": rtol, "atol": atol, "order": order,
                     "status": status, "message": message, "n_samples": int(t.size), "wall_time_s": wall})
        reruns[(lab, kind)] = (status, vals)

    for lab in labels:
        model = models[lab]
        setup = results[lab].setup
        mdl = _build_model(model, setup.system, scenario, model_options)   # once per model, reused below
        # a model with an expansion order (ModelInfo.expansion_orders): truncation uncertainty by a
        # rerun at order N + order_step
        truncated = bool(mdl.info.expansion_orders)
        order = mdl.options.get("order") if truncated else None
        rerun(lab, "numerical", dataclasses.replace(setup, scenario=tight), mdl, tight.integrator.rtol,
              tight.integrator.atol, order)
        if truncated:
            opts = dict(model_options or {})
            opts["order"] = int(order) + int(order_step)
            mdl_hi = _build_model(model, setup.system, scenario, opts)
            rerun(lab, "truncation", setup, mdl_hi, it.rtol, it.atol, opts["order"])

    a, b = labels
    checks = {}
    for name in thresholds["checks"]:
        va, vb = base_vals[a][name]["value"], base_vals[b][name]["value"]
        num = {}
        trunc = {}
        problems = []
        for lab in labels:
            num[lab] = _rerun_change(reruns, base_vals, lab, "numerical", name, problems)
            if (lab, "truncation") in reruns:
                trunc[lab] = _rerun_change(reruns, base_vals, lab, "truncation", name, problems)
        u_num = math.sqrt(sum(v * v for v in num.values()))
        u_trunc = math.sqrt(sum(v * v for v in trunc.values())) if trunc else 0.0
        u = math.hypot(u_num, u_trunc)
        d = vb - va
        resolved = bool(abs(d) > RESOLVE_FACTOR * u) if (math.isfinite(u) and math.isfinite(d)) else None
        checks[name] = {
            "difference": d, "numerical_uncertainty": u_num, "numerical_uncertainty_by_model": num,
            "truncation_uncertainty": u_trunc, "truncation_uncertainty_by_model": trunc,
            "combined_uncertainty": u, "resolved": resolved,
            "problems": problems or None,
            "values": {"base": {lab: base_vals[lab][name]["value"] for lab in labels},
                       **{f"{lab} {kind}": (vals[name]["value"] if vals is not None else None)
                          for (lab, kind), (_, vals) in reruns.items()}},
        }
    return {
        "computed": True,
        "method": ("numerical: |m(tol/%g) - m(tol)| per model, combined in quadrature; truncation: "
                   "|m_hifi(N+%d) - m_hifi(N)|; combined u = sqrt(u_num^2 + u_trunc^2); resolved when "
                   "|difference| > %g u" % (tighten, int(order_step), RESOLVE_FACTOR)),
        "tighten": tighten, "order_step": int(order_step), "resolve_factor": RESOLVE_FACTOR,
        "tolerances": {"base": {"rtol": it.rtol, "atol": it.atol},
                       "tight": {"rtol": tight.integrator.rtol, "atol": tight.integrator.atol}},
        "runs": runs, "checks": checks, "wall_time_s": time.monotonic() - t_wall0,
    }


# --------------------------------------------------------------------------------------------
# Verdict annotation
# --------------------------------------------------------------------------------------------


def _result(passed) -> str:
    return {True: "pass", False: "fail", None: "not assessed"}[passed]


def annotate_verdict(verdict: dict, budget: Mapping | None, labels) -> dict:
    """Give every check of ``verdict`` (comparisons.metrics.verdict) the budget fields, in place.

    Each check gains ``difference`` (signed, second model - first, in the check's unit),
    ``numerical_uncertainty``, ``truncation_uncertainty``, ``combined_uncertainty``, ``resolved``
    (``|difference| > 3 u``) and ``result`` ("pass" | "fail" | "not assessed"); ``verdict.budget``
    says whether the budget was computed. Without a budget the uncertainty fields are None.
    ``labels``: the two model labels (first = baseline).
    """
    a, b = labels
    for c in verdict["checks"]:
        c["difference"] = float(c[b]) - float(c[a])
        c["result"] = _result(c["passed"])
        e = (budget or {}).get("checks", {}).get(c["name"]) if budget else None
        if e is None:
            c.update(numerical_uncertainty=None, truncation_uncertainty=None, combined_uncertainty=None,
                     resolved=None)
        else:
            c.update(numerical_uncertainty=e["numerical_uncertainty"],
                     truncation_uncertainty=e["truncation_uncertainty"],
                     combined_uncertainty=e["combined_uncertainty"], resolved=e["resolved"])
    if budget:
        n_res = sum(1 for c in verdict["checks"] if c["resolved"])
        verdict["budget"] = {"computed": True, "method": budget["method"],
                             "note": f"{n_res} of {len(verdict['checks'])} simple-hifi differences are resolved "
                                     f"(|difference| > {RESOLVE_FACTOR:g} x combined uncertainty)"}
    else:
        verdict["budget"] = {"computed": False, "note": _NOT_COMPUTED}
    return verdict


def tumbling_note(verdict: dict, metrics: Mapping, thresholds: Mapping, ensemble_members: int | None) -> dict:
    """When either model's secondary tumbles (first-year max |roll| or |pitch| above the smallest
    ``max_tumble_deg`` of the thresholds, 10 deg) and no ensemble was run, say so in the verdict and
    name the flag (``verdict.tumbling``, and in the reason of each check that was not assessed)."""
    lims = [float(c["max_tumble_deg"]) for c in thresholds["checks"].values() if "max_tumble_deg" in c]
    if not lims:
        return verdict
    lim = min(lims)
    tumble = M._tumble_deg(metrics)
    tumbles = bool(tumble > lim)
    verdict["tumbling"] = {"tumbles": tumbles, "max_roll_pitch_deg": tumble, "max_tumble_deg": lim,
                           "ensemble_members": ensemble_members}
    if tumbles and not ensemble_members:
        note = (f"the secondary tumbles (first-year max |roll|, |pitch| = {tumble:.3g} deg > {lim:g} deg): "
                "single trajectories of a chaotic secondary cannot decide the damping checks; run "
                "`fidelity compare --ensemble M` (M >= 4) to compare the distributions of the metrics over "
                "M perturbed members per model")
        verdict["tumbling"]["note"] = note
        for c in verdict["checks"]:
            if c["passed"] is None and c.get("not_assessed_reason") and "tumbles" in c["not_assessed_reason"]:
                c["not_assessed_reason"] += "; use --ensemble M (M >= 4)"
    return verdict


# --------------------------------------------------------------------------------------------
# Presentation
# --------------------------------------------------------------------------------------------


from .report import fmt_number as _f  # noqa: E402  (one number formatter for report.md and the CLI)


def verdict_table_md(ver: Mapping, a: str, b: str) -> list[str]:
    """Markdown lines of the verdict table: one row per check with the budget columns."""
    L = [f"| check | metric | {a} | {b} | difference ({b} − {a}) | numerical unc. | truncation unc. | "
         "resolved | limit | result |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    for c in ver["checks"]:
        res = {True: "pass", False: "**FAIL**", None: "not assessed"}[c["passed"]]
        if c.get("not_assessed_reason"):
            res += f" ({c['not_assessed_reason']})"
        rs = {True: "yes", False: "no", None: "–"}[c.get("resolved")]
        L.append(f"| {c['name']} | `{c['metric']}` [{c['unit']}] | {_f(c.get(a))} | {_f(c.get(b))} | "
                 f"{_f(c.get('difference'))} | {_f(c.get('numerical_uncertainty'), '.2g')} | "
                 f"{_f(c.get('truncation_uncertainty'), '.2g')} | {rs} | {_f(c['limit'])} | {res} |")
    L.append("")
    bud = ver.get("budget") or {}
    if bud.get("computed"):
        L.append(f"Error budget: {bud['method']}. {bud['note']}.")
    else:
        L.append(f"Error budget: {bud.get('note', _NOT_COMPUTED)}.")
    tum = ver.get("tumbling") or {}
    if tum.get("note"):
        L.append("")
        L.append(f"**Tumbling secondary**: {tum['note']}.")
    return L


def check_line(c: Mapping) -> str:
    """One line of the CLI verdict for a check (with the budget when computed)."""
    tag = {True: "pass", False: "FAIL", None: "n/a "}[c["passed"]]
    s = f"  [{tag}] {c['name']:<28s} |diff| = {c['value']:.4g} {c['unit']} (limit {c['limit']:.4g})"
    if c.get("combined_uncertainty") is not None:
        rs = {True: "resolved", False: "NOT resolved", None: "resolution unknown"}[c.get("resolved")]
        s += (f"; u_num = {_f(c['numerical_uncertainty'], '.2g')}, u_trunc = {_f(c['truncation_uncertainty'], '.2g')}"
              f" -> {rs}")
    return s
