"""Study ``long-term``: 200-year runs of the stable (1.2/1.1) and unstable (1.4/1.3) secondaries
(Meyer+23 §4.1–4.3; Figs. energy_stable, elements_stable, energy_unstable, elements_unstable,
analytic_stable_orbit, analytic_unstable_orbit, analytic_stable_lib, analytic_unstable_lib).

Per shape: secondary, orbit and free energies normalised by their pre-impact equilibrium values
(note §E.9), osculating a and e and the libration angle (note §E.7–E.8), as 1000-bin min–max bands
with the bin mean (energies, a) or the bin maximum (libration, e: the envelope); overlays of the
Goldreich & Sari (2009) a(t), e(t) and of the Jacobson-et-al. libration law with the paper's 1/C
correction (``fidelity.analytic``; plus the note §F constant-torque linear law for reference).
Metrics: settling time of the libration envelope (last time above Phi0/e), of the e envelope above
its equilibrium value, the secular da/dt of the second half against Goldreich & Sari, and the
first-year roll/pitch amplitude (tumbling or planar).
"""

from __future__ import annotations

import math

import numpy as np


from . import _series as S
from ._common import (ENERGY_COLUMNS, STABLE_SHAPE, StudyOptions, UNSTABLE_SHAPE, finish_study, fmt,
                      model_text, overrides_text, pyplot, sweep_text, write_json)

NAME = "long-term"
RUNS = [{"label": "stable", "a_over_b": STABLE_SHAPE[0], "b_over_c": STABLE_SHAPE[1]},
        {"label": "unstable", "a_over_b": UNSTABLE_SHAPE[0], "b_over_c": UNSTABLE_SHAPE[1]}]


def plots(label: str, res: dict, ov: dict, d) -> list:
    plt = pyplot()
    sys_ = res["system"]
    spec = next(r for r in RUNS if r["label"] == label)
    tag = f"{label} ({spec['a_over_b']}/{spec['b_over_c']})"
    pre = res["pre_impact"]
    files = []
    t = S.t_years(res)
    # energies (Figs. energy_stable / energy_unstable)
    fig, axes = plt.subplots(3, 1, figsize=(5.5, 7), sharex=True)
    for ax, c, lab in zip(axes, ENERGY_COLUMNS[:3], ("secondary rotational", "orbit", "free")):
        S.band(ax, res, c, norm=pre[c], color="C0", label=lab)
        ax.set_ylabel(f"E_{c.split('_')[1]} / E_eq")
        ax.set_title(f"{lab} energy", fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [yr]")
    fig.suptitle(f"Energies, {tag} secondary (Q_A/k_A={sys_['qk_primary']:g}, Q_B/k_B={sys_['qk_secondary']:g})",
                 fontsize=9)
    files.append(S.save(fig, d / f"energy_{label}.png"))
    # elements (Figs. elements_*)
    fig, axes = plt.subplots(3, 1, figsize=(5.5, 7), sharex=True)
    S.band(axes[0], res, "a_m", color="C0")
    axes[0].set_ylabel("a [m]")
    S.band(axes[1], res, "e", color="C0", line="max")
    axes[1].axhline(pre["e"], color="k", ls=":", lw=0.8, label="pre-impact equilibrium e")
    axes[1].legend(fontsize=7)
    axes[1].set_ylabel("e")
    S.band(axes[2], res, "libration_rad", scale=180 / math.pi, color="C0", line="max")
    axes[2].set_ylabel("libration [deg]")
    axes[2].set_xlabel("time [yr]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"Semimajor axis, eccentricity, libration, {tag}", fontsize=9)
    files.append(S.save(fig, d / f"elements_{label}.png"))
    # analytic orbit (Figs. analytic_*_orbit)
    fig, axes = plt.subplots(2, 1, figsize=(5.5, 5.5), sharex=True)
    S.band(axes[0], res, "a_m", color="C0", label="numeric (bin mean, min–max band)")
    axes[0].plot(t, ov["a_gs"], "C3--", label="Goldreich & Sari (2009)")
    axes[0].set_ylabel("a [m]")
    S.band(axes[1], res, "e", color="C0", line="max", label="numeric (bin max)")
    axes[1].plot(t, ov["e_gs"], "C3--", label="Goldreich & Sari (2009)")
    axes[1].set_ylabel("e")
    axes[1].set_xlabel("time [yr]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Numeric vs analytic orbit, {tag}", fontsize=9)
    files.append(S.save(fig, d / f"analytic_{label}_orbit.png"))
    # analytic libration (Figs. analytic_*_lib)
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    S.band(ax, res, "libration_rad", scale=180 / math.pi, color="C0", line="max", label="numeric (bin max)")
    ax.plot(t, np.degrees(ov["phi_js"]), "C3--", label="Jacobson et al. (with 1/C)")
    ax.plot(t, np.degrees(ov["phi_lin"]), "C2:", label="constant-torque law (note §F)")
    ax.set_xlabel("time [yr]")
    ax.set_ylabel("libration amplitude [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"Numeric vs analytic libration damping, {tag}", fontsize=9)
    files.append(S.save(fig, d / f"analytic_{label}_lib.png"))
    return files


def run(opts: StudyOptions) -> dict:
    results, sweep, years, d, files = S.run_series(NAME, RUNS, opts)
    rows, summary = [], {}
    for r in RUNS:
        lab = r["label"]
        if lab not in results:
            continue
        res = results[lab]
        ov = S.analytic_overlays(res)
        files += plots(lab, res, ov, d)
        lm, em, am = S.libration_metrics(res), S.eccentricity_metrics(res), S.semimajor_metrics(res)
        fy = res["first_year"]
        summary[lab] = {"libration": lm, "eccentricity": em, "semimajor": am, "tumbling": S.is_tumbling(res),
                        "first_year": fy, "status": res["status"], "message": res["message"],
                        "conservation": res["conservation"], "wall_s": res["wall_s"],
                        "analytic": {k: ov[k] for k in ("adot_gs_m_yr", "e_fold_gs_yr", "js_t_1e_yr",
                                                        "lin_rate_deg_yr", "Phi0_rad", "e0", "a0_m")}}
        rows.append(
            f"| {lab} {r['a_over_b']}/{r['b_over_c']} | {res['status']} | "
            f"{'tumbling' if summary[lab]['tumbling'] else 'planar'} "
            f"({math.degrees(fy['roll_absmax_rad']):.1f}/{math.degrees(fy['pitch_absmax_rad']):.1f} deg) | "
            f"{math.degrees(lm['Phi0_rad']):.2f} | {S.fmt_t(lm['t_1e_yr'], years)} | "
            f"{S.fmt_t(ov['js_t_1e_yr'], years)} | {S.fmt_t(em['t_1e_yr'], years)} | {ov['e_fold_gs_yr']:.3g} | "
            f"{fmt(am['adot_m_yr'] * 1e3, '.3g')} ± {fmt(am['adot_se_m_yr'] * 1e3, '.1g')} | "
            f"{ov['adot_gs_m_yr'] * 1e3:.3g} |")
    files.append(str(write_json(d / "long_term_summary.json", summary)))
    verdict = []
    if "stable" in summary and "unstable" in summary:
        ts, tu = summary["stable"]["libration"]["t_1e_yr"], summary["unstable"]["libration"]["t_1e_yr"]
        if ts is not None and tu is not None:
            ratio = tu / ts
            verdict.append(f"- Libration settling time (1/e) unstable/stable = {ratio:.2f}: "
                           f"{'comparable timescales, as in the paper' if 1 / 3 <= ratio <= 3 else 'NOT comparable'}.")
        else:
            verdict.append("- One of the librations did not settle to 1/e within the run (longer --years needed).")
        for lab in ("stable", "unstable"):
            s = summary[lab]
            te, tg = s["eccentricity"]["t_1e_yr"], s["analytic"]["e_fold_gs_yr"]
            if te is not None:
                verdict.append(f"- {lab}: numeric e-excess settles in {te:.3g} yr vs Goldreich–Sari e-folding "
                               f"{tg:.3g} yr: the analytic e-damping is {tg / te:.2g}x slower "
                               f"({'as the paper finds' if tg > 3 * te else 'NOT as the paper finds'}).")
            ad, ag = s["semimajor"]["adot_m_yr"], s["analytic"]["adot_gs_m_yr"]
            if math.isfinite(ad):
                verdict.append(f"- {lab}: secular da/dt {ad * 1e3:.3g} mm/yr vs Goldreich–Sari {ag * 1e3:.3g} mm/yr "
                               f"(ratio {ad / ag:.2f}).")
        verdict.append(f"- Stable shape {'planar' if not summary['stable']['tumbling'] else 'TUMBLING'}, unstable "
                       f"shape {'tumbling' if summary['unstable']['tumbling'] else 'PLANAR'} in the first year.")
    md = f"""# Study long-term — {years:g}-year runs of the stable and unstable secondaries (Meyer+23 §4)

{model_text(opts)}; beta = 3, Q_A/k_A = 1e5,
Q_B/k_B = 2.5e4, tides + NPA; overrides {overrides_text(opts)}; sweep:
{sweep_text(sweep)}.

| run | status | first-year roll/pitch | Phi0 [deg] | libration t_1/e [yr] | J–S t_1/e [yr] | e-excess t_1/e [yr] | G–S e-fold [yr] | da/dt (2nd half) [mm/yr] | G–S da/dt [mm/yr] |
|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(rows)}

{chr(10).join(verdict)}

Settling time t_1/e = last time the bin-maximum envelope exceeds 1/e of its first-bin value (for e:
the envelope minus the pre-impact equilibrium e). Energies are normalised by their pre-impact
equilibrium values. Figures: `energy_<run>.png`, `elements_<run>.png`, `analytic_<run>_orbit.png`,
`analytic_<run>_lib.png`; data: `series.json` (binned series of every run), `long_term_summary.json`.
"""
    return finish_study(d, md, files, ok=sweep.complete and not sweep.interrupted, summary=summary)
