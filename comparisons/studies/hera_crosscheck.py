"""Study ``hera-crosscheck``: do the forecast's conclusions hold in the hifi model?

A few members of a finished ``hera-forecast`` (``--forecast DIR``, default ``OUT/hera-forecast``) are
rerun with both models through the harness's own comparison, :func:`comparisons.compare.run_compare`
(simple = sphere–ellipsoid; hifi = the figure of Didymos to order ``--order``, the primary the forecast
used: the oblate spheroid, or the radar mesh with ``--primary radar``), each model from its own
pre-impact equilibrium at the measured period followed by the same measured Δv
(``initial_from="each"``: the forecast's question is what each model predicts from the measurements).
Members are integrated at the forecast's tolerance (hera_forecast.FORECAST_RTOL).

* Planar members (max |roll|, |pitch| <= 10° over the whole run), the ones nearest to
  Q_B/k_B = 10², 10⁴, 10⁶: trajectory verdict — libration amplitude at arrival (max over 14 days) within
  :data:`REL_AMPLITUDE` of the simple model's (or both below :data:`ABS_DAMPED_DEG`: "damped" in both),
  tumbling classification equal; plus the harness's own verdict (report.json of each comparison).
* A tumbling member: ensemble verdict — the member and :data:`N_PERTURBED` copies with the orbit tilt
  changed by ±:data:`PERTURB_DEG` (far below the 1° prior range) in both models; the models agree when
  both ensembles are mostly tumbling at arrival (or both mostly planar). Trajectories of a chaotic
  secondary diverge exponentially, so only such statistics can be compared (Meyer+23 §6.3; the
  [compare] thresholds v3 mark damping checks "not assessed" for tumbling secondaries for the same reason).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fidelity.config import ConfigError
from fidelity.units import DAY_S

from ._common import StudyOptions, finish_study, fmt, write_json

NAME = "hera-crosscheck"
#: Libration-amplitude agreement of a planar member, set before the runs: the harness's theta3
#: amplitude threshold ([compare.checks.theta3_amplitude] rel = 0.20, thresholds.toml v3).
REL_AMPLITUDE = 0.20
#: Below this amplitude [deg] a member counts as "damped" (the forecast's fully damped members sit at
#: < 0.1 deg, the undamped ones at tens of degrees), so relative differences of tiny residuals are not judged.
ABS_DAMPED_DEG = 0.5
N_PERTURBED = 2
PERTURB_DEG = 1e-3
TARGETS = (2.0, 4.0, 6.0)


def _metrics_from_table(table, t_arr: float, t_end: float) -> dict:
    from .hera_forecast import EpochBins, bin_edges, member_metrics

    eb = EpochBins(bin_edges(t_arr, t_end))
    eb.add(table)
    rec = {"bins": eb.finish()}
    m = member_metrics(rec, t_arr, t_end)
    return {k: m[k] for k in ("lib_arrival_deg", "lib_end_deg", "rollpitch_arrival_deg", "rollpitch_max_deg",
                              "e_arrival", "P_arrival_h", "tumbling_arrival")}


def _compare_member(m: dict, t_arr: float, survey_s: float, primary: str, order: int, out: Path) -> dict:
    from comparisons.compare import run_compare

    from .hera_forecast import FORECAST_RTOL, member_scenario

    T = t_arr + survey_s
    sc = member_scenario(m, T / DAY_S, primary, None, {"hifi.order": int(order)}, FORECAST_RTOL)
    if out.exists():
        import json

        prev = out / "crosscheck_member.json"
        if prev.is_file():
            return json.loads(prev.read_text())
        raise ConfigError("out", f"{out} exists without a finished cross-check; remove it to rerun")
    res = run_compare(sc, out, initial_from="each", mcap=False, rrd=False, figures=True, write_parquet=False)
    row = {"member": m["member"], "qk_B": m["qk_B"], "tilt_deg": m["tilt_deg"], "status": res.status,
           "wall_s": res.wall_time_s,
           "harness_verdict": None if res.verdict is None else res.verdict.get("overall", res.verdict)}
    for lab in res.labels:
        row[lab] = _metrics_from_table(res.tables[lab], t_arr, T)
    write_json(out / "crosscheck_member.json", row)
    return row


def run(opts: StudyOptions) -> dict:
    import json

    from .hera_forecast import TUMBLE_DEG, draw_members

    ex = dict(opts.extra)
    fdir = Path(ex.get("forecast", Path(opts.out) / "hera-forecast"))
    fj = fdir / "forecast.json"
    if not fj.is_file():
        raise ConfigError("forecast", f"no hera-forecast results in '{fdir}' (forecast.json missing)")
    meta = json.loads(fj.read_text())
    from fidelity.epoch import seconds_between

    t_arr = seconds_between(meta["epoch_utc"], meta["arrival_utc"])
    survey_s = float(meta["survey_days"]) * DAY_S
    primary = ex.get("primary", meta["primary"])
    rows = [r for r in meta["members_table"] if not r["control"]]
    members = {m["member"]: m for m in draw_members(meta["members"], meta["seed"])}
    planar = [r for r in rows if r["rollpitch_max_deg"] <= TUMBLE_DEG]
    tumbling = [r for r in rows if r["tumbling_arrival"]]
    picks = []
    for k in TARGETS:
        if planar:
            picks.append(min(planar, key=lambda r: abs(math.log10(r["qk_B"]) - k))["member"])
    d = opts.study_dir(NAME)
    order = int(opts.order)
    results = {"planar": [], "tumbling": []}
    for i in dict.fromkeys(picks):
        results["planar"].append(_compare_member(members[i], t_arr, survey_s, primary, order, d / f"member{i}"))
    if tumbling:
        t0 = min(tumbling, key=lambda r: abs(math.log10(r["qk_B"]) - 4.0))["member"]
        base = members[t0]
        ens = [base] + [dict(base, tilt_deg=base["tilt_deg"] + s * PERTURB_DEG * (j + 1))
                        for j in range(N_PERTURBED // 2) for s in (1.0, -1.0)][:N_PERTURBED]
        for j, m in enumerate(ens):
            results["tumbling"].append(_compare_member(m, t_arr, survey_s, primary, order, d / f"member{t0}_p{j}"))
    verdicts = []
    for r in results["planar"]:
        s, h = r["simple"], r["hifi"]
        damped = s["lib_arrival_deg"] < ABS_DAMPED_DEG and h["lib_arrival_deg"] < ABS_DAMPED_DEG
        rel = abs(h["lib_arrival_deg"] - s["lib_arrival_deg"]) / max(s["lib_arrival_deg"], 1e-12)
        ok = (damped or rel <= REL_AMPLITUDE) and (s["tumbling_arrival"] == h["tumbling_arrival"])
        r["verdict"] = {"pass": bool(ok), "rel_diff_lib_arrival": rel, "both_damped": bool(damped)}
        verdicts.append(ok)
    ens_verdict = None
    if results["tumbling"]:
        fs = np.mean([r["simple"]["tumbling_arrival"] for r in results["tumbling"]])
        fh = np.mean([r["hifi"]["tumbling_arrival"] for r in results["tumbling"]])
        agree = (fs > 0.5) == (fh > 0.5)
        ens_verdict = {"tumbling_fraction_simple": float(fs), "tumbling_fraction_hifi": float(fh),
                       "pass": bool(agree), "n": len(results["tumbling"]),
                       "rollpitch_arrival_deg_simple": [r["simple"]["rollpitch_arrival_deg"] for r in results["tumbling"]],
                       "rollpitch_arrival_deg_hifi": [r["hifi"]["rollpitch_arrival_deg"] for r in results["tumbling"]]}
        verdicts.append(agree)
    summary = {"study": NAME, "forecast": str(fdir), "primary": primary, "order": order,
               "rel_amplitude": REL_AMPLITUDE, "abs_damped_deg": ABS_DAMPED_DEG, "results": results,
               "ensemble_verdict": ens_verdict, "pass": bool(all(verdicts)) if verdicts else None}
    files = [str(write_json(d / "crosscheck.json", summary))]
    lines = []
    for r in results["planar"]:
        s, h = r["simple"], r["hifi"]
        lines.append(f"| {r['member']} | {r['qk_B']:.3g} | {s['lib_arrival_deg']:.3f} | {h['lib_arrival_deg']:.3f} | "
                     f"{s['e_arrival']:.4f} | {h['e_arrival']:.4f} | {s['rollpitch_arrival_deg']:.2f} / "
                     f"{h['rollpitch_arrival_deg']:.2f} | {'pass' if r['verdict']['pass'] else 'FAIL'} | "
                     f"{r['harness_verdict']} | {r['wall_s']:.0f} |")
    ev = ens_verdict
    md = f"""# Study hera-crosscheck — forecast members in simple and hifi (order {order}, primary {primary})

Each model from its own pre-impact equilibrium at the measured period + the same Δv (`run_compare`,
initial_from = "each"); arrival {meta['arrival_utc']}; threshold on the arrival libration amplitude
{REL_AMPLITUDE:.0%} (the harness's θ3 threshold) unless both < {ABS_DAMPED_DEG} deg.

| member | Q_B/k_B | libration at arrival simple [deg] | hifi [deg] | e simple | e hifi | roll/pitch at arrival s / h [deg] | verdict | harness verdict | wall [s] |
|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(lines)}

Tumbling member, ensemble of {ev['n'] if ev else 0} (tilt ± {PERTURB_DEG}°): tumbling fraction at arrival simple
{fmt(ev['tumbling_fraction_simple'] if ev else None, '.2f')}, hifi {fmt(ev['tumbling_fraction_hifi'] if ev else None, '.2f')} ->
{'agree' if ev and ev['pass'] else 'n/a' if not ev else 'DISAGREE'}.

Overall: {'the forecast conclusions hold in hifi' if summary['pass'] else 'see the failing rows'}.
"""
    return finish_study(d, md, files, ok=summary["pass"], summary=summary)
