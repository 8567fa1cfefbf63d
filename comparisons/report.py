"""Report of a model comparison: ``report.json`` (every metric, the verdict, inputs, files) and
``report.md`` (the same, readable: verdict table, per-angle amplitude and damping of each model and
their difference, energy trends, max/RMS differences, figures). Written atomically."""

from __future__ import annotations

import math
from pathlib import Path

from fidelity.io_util import atomic_write_json
from fidelity.setup import model_info

__all__ = ["write_reports", "markdown", "fmt_number"]


def fmt_number(x, spec: str = ".4g", missing: str = "–") -> str:
    """A number for report.md, the study summaries and the CLI: ``format(x, spec)``; ``missing`` for
    None and NaN, ∞/−∞ for infinities, ``str(x)`` for anything that is not a number."""
    if x is None:
        return missing
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(xf):
        return missing if math.isnan(xf) else ("∞" if xf > 0 else "−∞")
    return format(xf, spec)


_f = fmt_number


def write_reports(out_dir, scenario, result, *, models: dict, reference_energies: dict, ref_setup) -> dict:
    """Write report.json and report.md into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    runs = {}
    for lab, r in result.results.items():
        s = r.summary
        runs[lab] = {"model": models[lab], "status": r.status, "message": r.message,
                     "n_samples": s["run"]["n_samples"], "wall_time_s": s["run"]["wall_time_s"],
                     "counters": s["counters"], "conservation": s["conservation"],
                     "primary": s["resolved"]["primary"], "primary_approximation": s["resolved"]["primary_approximation"],
                     "primary_shape_source": s["resolved"]["primary_shape_source"], "order": s["resolved"]["order"]}
    doc = {
        "kind": "fidelity compare",
        "status": result.status,
        "scenario": {"name": scenario.name, "source": scenario.source, "fingerprint": scenario.fingerprint(),
                     "inputs": scenario.to_dict()},
        "models": models,
        "initial_state": result.initial_state,
        "reference_energies_J": reference_energies,
        "runs": runs,
        "wall_time_s": result.wall_time_s,
        "record_time_s": result.record_time_s,
        "verdict": result.verdict,
        "budget": getattr(result, "budget", None),
        "ensemble": getattr(result, "ensemble", None),
        "metrics": result.metrics,
        "files": dict(result.files),
    }
    if getattr(result, "reference", None) is not None:  # fidelity compare --reference
        doc["reference"] = result.reference
    atomic_write_json(out / "report.json", doc)
    md = markdown(doc)
    tmp = out / ".report.md.partial"
    tmp.write_text(md)
    tmp.replace(out / "report.md")
    return {"report_json": str(out / "report.json"), "report_md": str(out / "report.md")}


def markdown(doc: dict) -> str:
    """The Markdown report of a ``report.json`` document."""
    met, ver = doc["metrics"], doc["verdict"]
    a, b = met["models"]
    L = []
    sc = doc["scenario"]
    L.append(f"# Model comparison: {sc['name']} — {b} vs {a}")
    L.append("")
    L.append(f"**Verdict: {ver['overall'].upper()}** (thresholds version {ver['thresholds_version']}, "
             f"`{Path(ver['thresholds_file']).name}`); run status: {doc['status']}.")
    L.append("")
    L.append(f"Duration {met['duration_yr']:.4g} yr ({met['n_samples']} aligned samples), envelope window "
             f"{met['envelope_window_s'] / 86400:.3g} d; common initial state from the `{doc['initial_state']['initial_from']}` "
             f"set-up (equilibrium + impact). Wall time {doc['wall_time_s']:.1f} s, of which recording "
             f"{doc['record_time_s']:.1f} s.")
    L.append("")
    for lab, r in doc["runs"].items():
        ap = r["primary_approximation"]
        prim = (f"sphere R_eq = {ap['radius_eq_m']:.3f} m, M = {ap['mass_kg']:.6g} kg (replaces the {ap['replaced_kind']} "
                f"`{ap['mesh']}`)" if ap else f"{r['primary']['kind']} `{r['primary_shape_source']}`, "
                f"M = {r['primary']['mass_kg']:.6g} kg")
        order = f", order {r['order']}" if model_info(r["model"]).expansion_orders else ""
        L.append(f"* `{lab}` ({r['model']}{order}): {r['status']}, {r['n_samples']} samples, "
                 f"{r['wall_time_s']:.1f} s; primary: {prim}.")
    L.append("")
    L.append("## Verdict")
    L.append("")
    from .budget import verdict_table_md
    from .ensemble import markdown_section

    if ver.get("mode") == "ensemble":
        L.append(f"Decided by the ensemble ({ver['rule']}); single-trajectory verdict: "
                 f"{ver['deterministic']['overall']}.")
        L.append("")
    L.extend(verdict_table_md(ver, a, b))
    L.append("")
    for c in ver["checks"]:
        L.append(f"* **{c['name']}**: {c['reason']}")
    L.append("")
    L.extend(markdown_section(doc))
    L.append("## 1-2-3 Euler angles (note §E.6)")
    L.append("")
    L.append("Amplitude = max |θ| over the first / last year (note §E.7); damping = fits of the windowed "
             "max |θ| envelope (linear slope, exponential rate; ± standard error).")
    L.append("")
    L.append("| angle | model | first-year max [deg] | last-year max [deg] | change [deg] | slope [deg/yr] | "
             "exp. rate [1/yr] | mean [deg] |")
    L.append("|---|---|---|---|---|---|---|---|")
    for sym, g in met["angles"].items():
        for lab in (a, b):
            m = g[lab]
            L.append(f"| {sym} ({g['name']}) | {lab} | {_f(m['first_year_max_deg'])} | {_f(m['last_year_max_deg'])} | "
                     f"{_f(m['change_deg'])} | {_f(m['linear']['slope_deg_per_yr'])} ± "
                     f"{_f(m['linear']['se_slope_deg_per_yr'], '.2g')} | {_f(m['exponential']['rate_per_yr'])} ± "
                     f"{_f(m['exponential']['se_rate_per_yr'], '.2g')} | {_f(m['mean_deg'])} |")
        d = g["difference"]
        L.append(f"| {sym} | {b} − {a} | {_f(d['first_year_max_deg'])} ({_f(100 * d['first_year_max_rel'], '.3g')} %) | "
                 f"| {_f(d['change_deg'])} | {_f(d['slope_deg_per_yr'])} ({_f(100 * d['slope_rel'], '.3g')} %) | "
                 f"{_f(d['exp_rate_per_yr'])} ({_f(100 * d['exp_rate_rel'], '.3g')} %) | |")
    L.append("")
    L.append("Series differences (wrapped): " + "; ".join(
        f"{sym}: max {_f(g['difference']['series_max_abs_deg'])} deg, RMS {_f(g['difference']['series_rms_deg'])} deg"
        for sym, g in met["angles"].items()) + ".")
    L.append("")
    L.append("## Energies (note §E.9)")
    L.append("")
    L.append(f"| energy | {a} slope [J/yr] | {b} slope [J/yr] | relative difference | max abs. difference [J] | "
             "RMS difference [J] |")
    L.append("|---|---|---|---|---|---|")
    for col, g in met["energies"].items():
        d = g["difference"]
        L.append(f"| {col} | {_f(g[a]['slope_J_per_yr'])} ± {_f(g[a]['se_slope_J_per_yr'], '.2g')} | "
                 f"{_f(g[b]['slope_J_per_yr'])} ± {_f(g[b]['se_slope_J_per_yr'], '.2g')} | "
                 f"{_f(100 * d['slope_rel'], '.3g')} % | {_f(d['series_max_abs_J'])} | {_f(d['series_rms_J'])} |")
    L.append("")
    L.append("Other differences: " + "; ".join(f"{k}: max {_f(v['max_abs'])}, RMS {_f(v['rms'])}"
                                               for k, v in met["differences"].items()) + " (SI).")
    L.append("")
    L.append("## Files")
    L.append("")
    for k, v in doc["files"].items():
        L.append(f"* {k}: `{v}`")
    L.append("")
    L.append("Open the recordings with `rerun compare.rrd` (subtrees /simple, /hifi, /diff, /world) or in "
             "Foxglove (open compare.mcap).")
    L.append("")
    for k in ("energy_png", "euler_png", "differences_png", "libration_envelope_png"):
        if k in doc["files"]:
            L.append(f"![{k}]({Path(doc['files'][k]).name})")
    L.append("")
    if doc.get("reference"):
        from .reference import markdown_section

        L.append(markdown_section(doc["reference"]))
    return "\n".join(L)
