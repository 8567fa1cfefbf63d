"""Study ``qk``: effect of the tidal parameters (Meyer+23 §8; Figs. QKprim_stable, QKsec_stable,
QKprim_unstable, QKsec_unstable).

For the stable (1.2/1.1) and unstable (1.4/1.3) shapes: Q_A/k_A in {1e4, 1e5, 1e6} with Q_B/k_B = 1e5,
and Q_B/k_B in {1e4, 1e5, 1e6} with Q_A/k_A = 1e5 (the shared (1e5, 1e5) run is computed once):
10 runs of 200 years (``--years``). Four 2 x 2 figures (libration envelope, free energy normalised by
its pre-impact value, a, e envelope).

Checks of the paper's conclusions, from the runs: the libration and eccentricity settling times depend
on Q_B/k_B and hardly on Q_A/k_A; the secular da/dt (second half of the run) depends on Q_A/k_A and
hardly on Q_B/k_B. Spreads are ratios max/min over the three values of the varied parameter; a settling
time that is not reached within the run counts as the run length (the spread is then a lower bound).
"""

from __future__ import annotations

import math

from . import _series as S
from ._common import (STABLE_SHAPE, StudyOptions, UNSTABLE_SHAPE, finish_study, model_text, overrides_text,
                      pyplot, sweep_text, write_json)

NAME = "qk"
VALUES = (1e4, 1e5, 1e6)
FIXED = 1e5
SHAPES = {"stable": STABLE_SHAPE, "unstable": UNSTABLE_SHAPE}


def _label(shape: str, qa: float, qb: float) -> str:
    return f"{shape} QA={qa:.0e} QB={qb:.0e}"


def runs() -> list[dict]:
    out, seen = [], set()
    for shape, (ab, bc) in SHAPES.items():
        combos = [(v, FIXED) for v in VALUES] + [(FIXED, v) for v in VALUES]
        for qa, qb in combos:
            lab = _label(shape, qa, qb)
            if lab in seen:
                continue
            seen.add(lab)
            out.append({"label": lab, "a_over_b": ab, "b_over_c": bc,
                        "overrides": {"dissipation.qk_primary": qa, "dissipation.qk_secondary": qb}})
    return out


def _figure(results, shape, vary, d):
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for i, v in enumerate(VALUES):
        qa, qb = (v, FIXED) if vary == "primary" else (FIXED, v)
        res = results.get(_label(shape, qa, qb))
        if res is None:
            continue
        c = f"C{i}"
        lab = f"Q_{'A' if vary == 'primary' else 'B'}/k = {v:.0e}"
        S.band(axes[0, 0], res, "libration_rad", scale=180 / math.pi, color=c, line="max", fill=False, label=lab)
        S.band(axes[0, 1], res, "energy_free_J", norm=res["pre_impact"]["energy_free_J"], color=c, fill=True,
               alpha=0.15, label=lab)
        S.band(axes[1, 0], res, "a_m", color=c, fill=True, alpha=0.15, label=lab)
        S.band(axes[1, 1], res, "e", color=c, line="max", fill=False, label=lab)
    for ax, yl in zip(axes.ravel(), ("libration amplitude [deg]", "E_free / E_free,eq", "a [m]", "max e per bin")):
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("time [yr]")
    other = "Q_B/k_B" if vary == "primary" else "Q_A/k_A"
    ab, bc = SHAPES[shape]
    fig.suptitle(f"{shape} system {ab}/{bc}: varying Q_{'A/k_A' if vary == 'primary' else 'B/k_B'}, "
                 f"{other} = {FIXED:.0e} (Meyer+23 Fig. QK{'prim' if vary == 'primary' else 'sec'}_{shape})", fontsize=10)
    return S.save(fig, d / f"qk_{shape}_{vary}.png")


def run(opts: StudyOptions) -> dict:
    results, sweep, years, d, files = S.run_series(NAME, runs(), opts)
    for shape in SHAPES:
        for vary in ("primary", "secondary"):
            files.append(_figure(results, shape, vary, d))
    summary, rows, verdict = {}, [], []
    for lab, res in results.items():
        lm, em, am = S.libration_metrics(res), S.eccentricity_metrics(res), S.semimajor_metrics(res)
        summary[lab] = {"libration": lm, "eccentricity": em, "semimajor": am, "status": res["status"]}
    for shape in SHAPES:
        spreads = {}
        for vary in ("primary", "secondary"):
            labs = [_label(shape, *((v, FIXED) if vary == "primary" else (FIXED, v))) for v in VALUES]
            if not all(x in summary for x in labs):
                continue
            tl = [summary[x]["libration"]["t_1e_yr"] or years for x in labs]
            te = [summary[x]["eccentricity"]["t_1e_yr"] or years for x in labs]
            ad = [summary[x]["semimajor"]["adot_m_yr"] for x in labs]
            spreads[vary] = {"lib": max(tl) / min(tl), "ecc": max(te) / min(te),
                             "adot_range_m_yr": max(ad) - min(ad), "adot_values": ad,
                             "lib_values": tl, "ecc_values": te}
            for x, v in zip(labs, VALUES):
                s = summary[x]
                rows.append(f"| {shape} | {vary[0].upper()} = {v:.0e} | {S.fmt_t(s['libration']['t_1e_yr'], years)} | "
                            f"{S.fmt_t(s['eccentricity']['t_1e_yr'], years)} | {s['semimajor']['adot_m_yr'] * 1e3:.3g} ± "
                            f"{s['semimajor']['adot_se_m_yr'] * 1e3:.1g} |")
        summary[f"{shape}_spreads"] = spreads
        if "primary" in spreads and "secondary" in spreads:
            p, s = spreads["primary"], spreads["secondary"]
            lib_ok = s["lib"] > 2 * p["lib"]
            ecc_ok = s["ecc"] > 2 * p["ecc"]
            ad_ok = p["adot_range_m_yr"] > 2 * s["adot_range_m_yr"]
            verdict.append(
                f"- {shape}: libration settling spread (max/min) over Q_B/k_B {s['lib']:.2g}x vs over Q_A/k_A "
                f"{p['lib']:.2g}x; e settling {s['ecc']:.2g}x vs {p['ecc']:.2g}x; secular da/dt range over Q_A/k_A "
                f"{p['adot_range_m_yr'] * 1e3:.3g} mm/yr vs over Q_B/k_B {s['adot_range_m_yr'] * 1e3:.3g} mm/yr "
                f"-> libration/e damping set by Q_B/k_B: "
                f"{'yes' if lib_ok and ecc_ok else 'NO'}; secular da/dt set by Q_A/k_A: {'yes' if ad_ok else 'NO'}.")
    files.append(str(write_json(d / "qk_summary.json", summary)))
    md = f"""# Study qk — effect of the tidal parameters (Meyer+23 §8)

{model_text(opts)}; {years:g} yr; beta = 3; overrides
{overrides_text(opts)}; sweep: {sweep_text(sweep)}.

| shape | varied (other = 1e5) | libration t_1/e [yr] | e-excess t_1/e [yr] | da/dt, 2nd half [mm/yr] |
|---|---|---|---|---|
{chr(10).join(rows)}

{chr(10).join(verdict)}

Paper: "the libration amplitude, eccentricity, and oscillations in the semimajor axis mostly depend on
Q_B/k_B, while the secular trend of the orbit, i.e. semimajor axis expansion, is driven by Q_A/k_A".
Figures: `qk_<shape>_primary.png` (vary Q_A/k_A), `qk_<shape>_secondary.png` (vary Q_B/k_B); data:
`series.json`, `qk_summary.json`.
"""
    return finish_study(d, md, files, ok=sweep.complete and not sweep.interrupted, summary=summary)
