"""Study ``other-shapes``: libration damping of six more secondary shapes (Meyer+23 Appendix, Fig.
other_shapes; §4.3 last paragraph).

Six (a/b, b/c) pairs spanning the shape-grid range, three from the planar region and three from the
tumbling region of the beta = 3 map (classified from our own shape-grid run, Fig. 1 analogue:
max(|roll|, |pitch|) > 10 deg):

* planar: 1.1/1.0 (near the a/b ≈ 1.1 resonance), 1.3/1.1, 1.5/1.05;
* tumbling: 1.3/1.4, 1.45/1.25, 1.5/1.5.

The paper's two shapes (1.2/1.1, 1.4/1.3) are run too as references, so the statement "across all 8
shapes the damping timescale is on the same order of magnitude" can be checked from one study. The
class of every run is re-derived from its own first-year roll/pitch amplitude and reported.
Default 200 years (``--years``).
"""

from __future__ import annotations

import math


from . import _series as S
from ._common import (STABLE_SHAPE, StudyOptions, UNSTABLE_SHAPE, finish_study, model_text, overrides_text,
                      pyplot, sweep_text, write_json)

NAME = "other-shapes"
SHAPES = [(1.1, 1.0), (1.3, 1.1), (1.5, 1.05), (1.3, 1.4), (1.45, 1.25), (1.5, 1.5)]
REFERENCE = [STABLE_SHAPE, UNSTABLE_SHAPE]
RUNS = ([{"label": f"{a:g}/{b:g}", "a_over_b": a, "b_over_c": b} for a, b in SHAPES]
        + [{"label": f"{a:g}/{b:g} (paper)", "a_over_b": a, "b_over_c": b} for a, b in REFERENCE])


def run(opts: StudyOptions) -> dict:
    results, sweep, years, d, files = S.run_series(NAME, RUNS, opts)
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(11, 6), sharex=True)
    rows, summary = [], {}
    for ax, r in zip(axes.ravel(), RUNS[:6]):
        lab = r["label"]
        if lab not in results:
            ax.set_title(f"{lab}: not computed", fontsize=9)
            continue
        res = results[lab]
        S.band(ax, res, "libration_rad", scale=180 / math.pi, color="C1" if S.is_tumbling(res) else "C0", line="max")
        ax.set_title(f"a/b = {r['a_over_b']:g}, b/c = {r['b_over_c']:g} "
                     f"({'tumbling' if S.is_tumbling(res) else 'planar'})", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [yr]")
    for ax in axes[:, 0]:
        ax.set_ylabel("libration [deg]")
    fig.suptitle("Libration damping of six more secondary shapes (Meyer+23 Fig. other_shapes)", fontsize=10)
    files.append(S.save(fig, d / "other_shapes.png"))
    times = []
    for r in RUNS:
        lab = r["label"]
        if lab not in results:
            rows.append(f"| {lab} | not computed | | | | |")
            continue
        res = results[lab]
        lm, fy = S.libration_metrics(res), res["first_year"]
        summary[lab] = {"libration": lm, "tumbling": S.is_tumbling(res), "first_year": fy, "status": res["status"],
                        "S": res["system"]["S"]}
        t_eff = lm["t_1e_yr"] if lm["t_1e_yr"] is not None else years
        times.append(t_eff)
        rows.append(f"| {lab} | {res['system']['S']:.3f} | {'tumbling' if S.is_tumbling(res) else 'planar'} "
                    f"({math.degrees(fy['roll_absmax_rad']):.1f}/{math.degrees(fy['pitch_absmax_rad']):.1f}) | "
                    f"{math.degrees(lm['Phi0_rad']):.2f} | {S.fmt_t(lm['t_1e_yr'], years)} | "
                    f"{math.degrees(lm['final_rad']):.2f} |")
    files.append(str(write_json(d / "other_shapes_summary.json", summary)))
    verdict = ""
    if times:
        spread = max(times) / min(times)
        verdict = (f"Libration settling times (1/e) span {min(times):.3g}–{max(times):.3g} yr over "
                   f"{len(times)} shapes, a factor {spread:.2g} "
                   f"({'same order of magnitude, as in the paper' if spread < 10 else 'NOT within one order of magnitude'}"
                   f"{'; some did not settle within the run: lower bounds' if any(summary[k]['libration']['t_1e_yr'] is None for k in summary) else ''}).")
    md = f"""# Study other-shapes — libration damping of more secondary shapes (Meyer+23 Appendix)

{model_text(opts)}; {years:g} yr; beta = 3; nominal Q/k;
overrides {overrides_text(opts)}; sweep: {sweep_text(sweep)}.

| shape a/b/b/c | S | class (first-year max roll/pitch, deg) | Phi0 [deg] | t_1/e [yr] | final envelope [deg] |
|---|---|---|---|---|---|
{chr(10).join(rows)}

{verdict}

Files: `other_shapes.png` (the six shapes), `other_shapes_summary.json`, `series.json` (all eight runs).
"""
    return finish_study(d, md, files, ok=sweep.complete and not sweep.interrupted, summary=summary)
