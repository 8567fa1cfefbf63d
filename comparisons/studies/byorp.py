"""Study ``byorp``: B versus Q_A/k_A in BYORP–tide equilibrium (Meyer+23 §7, Fig. BQk_plot).

Equilibrium product (Meyer+23 Eq. byorp_equation; note §F units reading, ã = a/R_A):
``B Q_A/k_A = 2 pi omega_d^2 rho R_A^2 q^(4/3) / (H_sun ã^7)`` from :mod:`fidelity.analytic`, with the
uncertainty envelope over the ±1σ box of (R_A, R_B, rho) (``fidelity.analytic.byorp_product_envelope``:
R_A ± 15 m, R_B ± 15 m, rho ± 350 kg/m^3; the paper does not list its error bars).

Inputs come from the study scenario (``--set`` works): R_A = primary radius (390 m), R_B = secondary
mean radius (82 m), a = ``run.separation_m`` (1200 m), rho = secondary density (2200 kg/m^3).
H_sun uses the paper's rounded F_s = 1e17 N and Didymos' heliocentric a = 1.6442 au, e = 0.38385
(``fidelity.analytic`` constants). Nominal points: Q_A/k_A = 300 R_A = 1.17e5 (unrounded; the paper's
B ≈ 4.5e-3 corresponds to it, note §F) and the rounded 1e5 used in the runs.
"""

from __future__ import annotations

import numpy as np

from fidelity import analytic as an
from fidelity.config import ConfigError

from ._common import (STABLE_SHAPE, StudyOptions, finish_study, fmt, pyplot, save_figure, study_scenario,
                      write_json)

NAME = "byorp"
B_RANGE = (1e-4, 3e-2)
B_LIKELY = (1e-3, 1e-2)  # "most commonly reported" range (Meyer+23 §7)


def compute(R_A: float, R_B: float, a_orb: float, density: float, G: float = an.G_PAPER,
            n: int = 200) -> dict:
    """Curve, envelope and nominal points (SI inputs; returns plain lists/floats)."""
    H = an.solar_byorp_parameter(an.DIDYMOS_HELIO_A_AU * an.AU_M, an.DIDYMOS_HELIO_E,
                                 F_s=an.SOLAR_FLUX_CONSTANT_PAPER_N)
    kw = dict(R_A=R_A, R_B=R_B, a_orb=a_orb, density=density, H_sun=H, G=G)
    B = np.logspace(np.log10(B_RANGE[0]), np.log10(B_RANGE[1]), n)
    lo, nom, hi = an.QA_over_kA_envelope(B, **kw)
    prod_lo, prod, prod_hi = an.byorp_product_envelope(**kw)
    qk_unrounded = an.q_over_k_nimmo(R_A)
    qk_lik = an.QA_over_kA_from_B(np.array(B_LIKELY), **kw)
    return {"inputs": {"R_A_m": R_A, "R_B_m": R_B, "a_orb_m": a_orb, "density_kg_m3": density, "G": G,
                       "H_sun_N_m2": H, "F_s_N": an.SOLAR_FLUX_CONSTANT_PAPER_N,
                       "a_helio_au": an.DIDYMOS_HELIO_A_AU, "e_helio": an.DIDYMOS_HELIO_E,
                       "sigma_R_A_m": an.DIDYMOS_RADIUS_SIGMA_M, "sigma_R_B_m": an.DIMORPHOS_RADIUS_SIGMA_M,
                       "sigma_density_kg_m3": an.SYSTEM_DENSITY_SIGMA_KG_M3},
            "product": {"low": prod_lo, "nominal": prod, "high": prod_hi},
            "curve": {"B": B.tolist(), "QA_over_kA": np.asarray(nom).tolist(),
                      "QA_over_kA_low": np.asarray(lo).tolist(), "QA_over_kA_high": np.asarray(hi).tolist()},
            "nominal_points": [
                {"label": "Q_A/k_A = 300 R_A (unrounded)", "QA_over_kA": qk_unrounded, "B": prod / qk_unrounded},
                {"label": "Q_A/k_A = 1e5 (rounded, used in the runs)", "QA_over_kA": 1e5, "B": prod / 1e5}],
            "QA_over_kA_for_likely_B": {"B": list(B_LIKELY), "nominal": np.asarray(qk_lik).tolist()}}


def plot(data: dict, path) -> None:
    plt = pyplot()
    c = data["curve"]
    fig, ax = plt.subplots(figsize=(5.0, 4.0))
    ax.fill_between(c["B"], c["QA_over_kA_low"], c["QA_over_kA_high"], color="c", alpha=0.4,
                    label="±1σ size/density envelope")
    ax.plot(c["B"], c["QA_over_kA"], color="navy", lw=2, label="BYORP–tide equilibrium")
    ax.axvspan(*B_LIKELY, color="0.9", zorder=0, label="commonly reported B")
    p0, p1 = data["nominal_points"]
    ax.plot(p0["B"], p0["QA_over_kA"], "o", color="red", ms=7, label=f"300 R_A: B = {p0['B']:.2e}")
    ax.plot(p1["B"], p1["QA_over_kA"], "s", color="darkred", ms=5, mfc="none", label=f"1e5: B = {p1['B']:.2e}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("BYORP coefficient B")
    ax.set_ylabel("Q_A / k_A")
    ax.set_title("Didymos BYORP–tide equilibrium (Meyer+23 §7)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    save_figure(fig, path, dpi=150)


def run(opts: StudyOptions) -> dict:
    for name, val in (("years", opts.years), ("grid", opts.grid), ("cadence", opts.cadence_s),
                      ("scheduler", opts.scheduler)):
        if val is not None:
            raise ConfigError(name, f"--{name} does not apply to study '{NAME}' (analytic, no runs)")
    sc = study_scenario(*STABLE_SHAPE, 1.0, overrides=opts.overrides)
    if sc.primary.shape != "sphere" or sc.secondary.mean_radius_m is None:
        raise ConfigError("primary.radius_m", "study 'byorp' needs a spherical primary radius and a secondary "
                          "mean radius (the paper's R_A, R_B)")
    d = opts.study_dir(NAME)
    data = compute(sc.primary.radius_m, sc.secondary.mean_radius_m, sc.run.separation_m,
                   sc.secondary.density_kg_m3, sc.system.G)
    files = [write_json(d / "byorp.json", data)]
    plot(data, d / "byorp_B_vs_QAkA.png")
    files.append(d / "byorp_B_vs_QAkA.png")
    p0, p1 = data["nominal_points"]
    lik = data["QA_over_kA_for_likely_B"]["nominal"]
    inp, pr = data["inputs"], data["product"]
    below, above = 1e5 / (pr["low"] / B_LIKELY[1]), pr["high"] / B_LIKELY[0] / 1e5
    verdict = ("the paper's 'nearly an order of magnitude in either direction' holds" if min(below, above) > 3
               else "narrower than the paper's 'nearly an order of magnitude in either direction'")
    md = f"""# Study byorp — BYORP–tide equilibrium (Meyer+23 §7, Fig. BQk_plot)

Inputs: R_A = {inp['R_A_m']:g} m, R_B = {inp['R_B_m']:g} m, a = {inp['a_orb_m']:g} m, rho = {inp['density_kg_m3']:g} kg/m^3,
H_sun = {inp['H_sun_N_m2']:.5g} N/m^2 (F_s = 1e17 N, a_sun = {inp['a_helio_au']} au, e_sun = {inp['e_helio']}).

| quantity | value |
|---|---|
| B Q_A/k_A (nominal) | {fmt(pr['nominal'])} |
| B Q_A/k_A envelope (R_A±{inp['sigma_R_A_m']:g} m, R_B±{inp['sigma_R_B_m']:g} m, rho±{inp['sigma_density_kg_m3']:g}) | {fmt(pr['low'])} – {fmt(pr['high'])} |
| B at Q_A/k_A = 300 R_A = {p0['QA_over_kA']:.4g} | {p0['B']:.3e} |
| B at Q_A/k_A = 1e5 | {p1['B']:.3e} |
| Q_A/k_A for B = 1e-3 … 1e-2 | {lik[0]:.3g} … {lik[1]:.3g} |

Paper: B ≈ 4.5e-3 for its Q_A/k_A, inside the commonly reported 1e-3–1e-2; "for values of B within
1e-3–1e-2, Q_A/k_A could vary by nearly an order of magnitude in either direction". Here: B =
{p0['B']:.2e} at the unrounded 300 R_A (the paper's value, note §F) and {p1['B']:.2e} at the rounded 1e5;
B ∈ [1e-3, 1e-2] maps to Q_A/k_A ∈ [{lik[1]:.2g}, {lik[0]:.2g}] on the nominal curve and to
[{pr['low'] / B_LIKELY[1]:.2g}, {pr['high'] / B_LIKELY[0]:.2g}] including the envelope, i.e. down to a factor
{1e5 / (pr['low'] / B_LIKELY[1]):.2g} below and up to {pr['high'] / B_LIKELY[0] / 1e5:.2g} above the nominal 1e5
({verdict}).

Files: `byorp.json` (curve, envelope, nominal points), `byorp_B_vs_QAkA.png`.
"""
    return finish_study(d, md, files, ok=True, summary=data)
