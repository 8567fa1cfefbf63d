"""Study ``integrator-check``: total energy over 200 years, dissipative versus conservative
(Meyer+23 §3.4, Fig. integrator_check).

Two runs of the stable secondary (1.2/1.1, beta = 3) with the scenario's integrator (DOP853,
rtol = atol = 3e-13 by default): tides + NPA on, and the control with both off. The control's
max |E(t) - E(0)| / |E_free(0)| over all samples (E = total mechanical energy, E_free = orbit +
secondary rotation, note §E.9; the normalisation of the fidelity-check catalogue, computed by
fidelity.output.conservation_errors, so that the primary's ~125x larger spin energy cannot hide an
error) is the integration error; the acceptance value is the paper's 5e-5 % = 5e-7 over 200 yr
(note §G), applied to this stricter normalisation as in conservation.simple.dop853.energy_200yr. The
dissipative run's energy change must exceed the control's error by orders of magnitude for the
dissipation to be "a real effect and not caused by numerical error" (paper). The control's angular
momentum drift is reported too.
"""

from __future__ import annotations


from . import _series as S
from ._common import (STABLE_SHAPE, StudyOptions, finish_study, model_text, overrides_text, pyplot,
                      sweep_text, write_json)

NAME = "integrator-check"
#: Paper: energy conserved "to within 5e-5 %" over 200 yr (Meyer+23 §3.4; note §G acceptance).
ACCEPT_REL_ENERGY = 5e-7
RUNS = [{"label": "dissipative", "a_over_b": STABLE_SHAPE[0], "b_over_c": STABLE_SHAPE[1]},
        {"label": "conservative", "a_over_b": STABLE_SHAPE[0], "b_over_c": STABLE_SHAPE[1],
         "overrides": {"dissipation.tides": False, "dissipation.npa": False}}]


def run(opts: StudyOptions) -> dict:
    results, sweep, years, d, files = S.run_series(NAME, RUNS, opts)
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(5.5, 5.5), sharex=True)
    out = {"acceptance_max_rel_energy_error": ACCEPT_REL_ENERGY, "normalisation": "|E_free(0)|", "years": years}
    for lab, color in (("dissipative", "C3"), ("conservative", "C0")):
        if lab not in results:
            continue
        res = results[lab]
        E0, Ef = res["conservation"]["E0_J"], abs(res["conservation"]["E_free0_J"])
        t = S.t_years(res)
        mean = (S.col(res, "energy_total_J", "mean") - E0) / Ef
        axes[0].plot(t, mean, color=color, label=lab)
        axes[1].fill_between(t, (S.col(res, "energy_total_J", "min") - E0) / Ef,
                             (S.col(res, "energy_total_J", "max") - E0) / Ef, color=color, alpha=0.3, lw=0)
        axes[1].plot(t, mean, color=color, lw=0.8, label=lab)
        out[lab] = {"status": res["status"], **res["conservation"], "wall_s": res["wall_s"],
                    "counters": res["counters"]}
    axes[0].set_ylabel("(E_total - E_total(0)) / |E_free(0)|")
    axes[0].legend(fontsize=8)
    axes[1].set_yscale("symlog", linthresh=1e-10)
    axes[1].axhline(ACCEPT_REL_ENERGY, color="k", ls=":", lw=0.8)
    axes[1].axhline(-ACCEPT_REL_ENERGY, color="k", ls=":", lw=0.8, label="±5e-7 (paper)")
    axes[1].set_ylabel("ΔE_total / |E_free(0)|")
    axes[1].set_xlabel("time [yr]")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("Total energy, stable system 1.2/1.1 (Meyer+23 Fig. integrator_check)", fontsize=9)
    files.append(S.save(fig, d / "integrator_check.png"))
    passed = None
    lines = []
    if "conservative" in out:
        c = out["conservative"]
        passed = c["status"] == "completed" and c["max_energy_error_over_free"] <= ACCEPT_REL_ENERGY
        lines.append(f"- Control (tides and NPA off): max |ΔE|/|E_free(0)| = {c['max_energy_error_over_free']:.3e} "
                     f"over {years:g} yr, acceptance {ACCEPT_REL_ENERGY:g} -> {'PASS' if passed else 'FAIL'} "
                     f"(over the total |E(0)|: {c['max_rel_energy_error']:.3e}); max |ΔH|/|H0| = "
                     f"{c['max_rel_H_error']:.3e}.")
    if "dissipative" in out and "conservative" in out:
        dd, c = out["dissipative"], out["conservative"]
        ratio = abs(dd["final_energy_change_over_free"]) / max(c["max_energy_error_over_free"], 1e-300)
        lines.append(f"- Dissipative run: final ΔE/|E_free(0)| = {dd['final_energy_change_over_free']:+.3e} "
                     f"({ratio:.2g}x the control's error): the dissipation is "
                     f"{'a real effect, far above the integration error' if ratio > 100 else 'NOT clearly above the error'}.")
    out["passed"] = passed
    files.append(str(write_json(d / "integrator_check.json", out)))
    md = f"""# Study integrator-check — energy over {years:g} years (Meyer+23 §3.4)

{model_text(opts)}; stable secondary 1.2/1.1, beta = 3;
overrides {overrides_text(opts)}; sweep: {sweep_text(sweep)}.

{chr(10).join(lines)}

Paper: the non-dissipative energy is conserved to 5e-5 % (5e-7) over 200 yr with its Adams–Bashforth–Moulton
integrator. Errors here are relative to |E_free(0)| (orbit + secondary), as in the fidelity-check catalogue. Files: `integrator_check.png`, `integrator_check.json`, `series.json`.
"""
    return finish_study(d, md, files, ok=bool(passed) and sweep.complete, summary=out)
