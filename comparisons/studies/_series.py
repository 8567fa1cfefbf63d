"""Runs-as-sweep-points and plotting helpers of the long run-based studies
(long-term, integrator-check, other-shapes, qk).

Each run of a study is one point of :func:`comparisons.sweep.run_sweep` evaluated by
:func:`comparisons.studies._common.series_point` (the run reduced to binned min/max/mean series), so
the runs of a study execute in parallel (process pool or Dask), each is stored as soon as it
finishes, and a rerun resumes (an interrupted 200-yr run restarts from its beginning).
"""

from __future__ import annotations

import math

import numpy as np

from fidelity import analytic as an
from fidelity.units import YEAR_S

from ._common import (StudyOptions, default_mesh, last_time_above, model_geometry, run_points, save_figure,
                      secular_slope, series_point, write_json)

DEFAULT_YEARS = 200.0
N_BINS = 1000


def run_series(name: str, runs: list[dict], opts: StudyOptions, default_years: float = DEFAULT_YEARS,
               n_bins: int = N_BINS):
    """Run the study's ``runs`` (dicts with ``label``, ``a_over_b``, ``b_over_c``, optional ``overrides``).

    The study-defined overrides of a run are applied after the user's ``--set`` ones (they define the
    run). Writes ``OUT/<name>/series.json``; returns ``(results by label, SweepResult, years, the
    study directory OUT/<name>, [series.json path])`` (the last: the start of the study's file list).
    """
    d = opts.study_dir(name)
    years = default_years if opts.years is None else float(opts.years)
    figure, order = model_geometry(opts.model, opts.order)
    mesh = default_mesh() if figure else None
    points = []
    for r in runs:
        ov = dict(opts.overrides)
        ov.update(r.get("overrides", {}))
        points.append({"label": r["label"], "a_over_b": float(r["a_over_b"]), "b_over_c": float(r["b_over_c"]),
                       "years": years, "model": opts.model,
                       "order": order, "mesh": mesh,
                       "overrides": ov, "n_bins": n_bins, "cadence_s": opts.cadence_s})
    res = run_points(points, series_point, d / "sweep", opts)
    out = {}
    for rec in res.records:
        if rec.status == "done":
            out[rec.params["label"]] = rec.result
    write_json(d / "series.json", {"study": name, "years": years, "model": opts.model, "order": opts.order,
                                   "runs": out,
                                   "failed": {r.params["label"]: r.error for r in res.failures()},
                                   "pending": [r.params["label"] for r in res.records if r.status == "pending"]})
    return out, res, years, d, [str(d / "series.json")]


# --------------------------------------------------------------------------------------------
# Access and metrics
# --------------------------------------------------------------------------------------------


def t_years(res: dict) -> np.ndarray:
    return np.asarray(res["series"]["t_mid_s"], float) / YEAR_S


def col(res: dict, name: str, stat: str) -> np.ndarray:
    return np.asarray(res["series"]["columns"][name][stat], dtype=float)


def libration_metrics(res: dict) -> dict:
    """Envelope (bin max) of the libration angle: initial amplitude Phi0 = max over the first year
    (Meyer+23 §6.3 definition; first half of a shorter run), the settling times (last time the
    envelope exceeds Phi0/e and Phi0/10) [yr], and the final envelope (mean of the last 2 % of bins) [rad]."""
    t = t_years(res)
    env = col(res, "libration_rad", "max")
    phi0 = float(res["first_year"]["libration_max_rad"])
    te = last_time_above(t, env, phi0 / math.e)
    t10 = last_time_above(t, env, phi0 / 10.0)
    fin = env[np.isfinite(env)]
    return {"Phi0_rad": phi0, "t_1e_yr": te, "t_10pct_yr": t10,
            "final_rad": float(np.mean(fin[-max(1, fin.size // 50):]))}


def eccentricity_metrics(res: dict) -> dict:
    """Envelope (bin max) of e above its pre-impact equilibrium value e_eq (note §E.3): initial excess
    (first-year max e minus e_eq) and the settling time to 1/e of it [yr]."""
    t = t_years(res)
    env = col(res, "e", "max")
    e_eq = float(res["pre_impact"]["e"])
    e_max0 = float(res["first_year"]["e_max"])
    x0 = e_max0 - e_eq
    te = last_time_above(t, env - e_eq, x0 / math.e)
    return {"e_eq": e_eq, "e_max0": e_max0, "excess0": x0, "t_1e_yr": te}


def semimajor_metrics(res: dict) -> dict:
    """Secular da/dt [m/yr] of the bin-mean a over the second half of the run, with its standard error."""
    t = t_years(res)
    a = col(res, "a_m", "mean")
    slope, se = secular_slope(t, a, 0.5 * t[-1])
    return {"adot_m_yr": slope, "adot_se_m_yr": se, "a_mean0_m": float(a[np.isfinite(a)][0])}


def analytic_overlays(res: dict) -> dict:
    """Goldreich–Sari a(t), e(t) and Jacobson–Scheeres Phi(t) (fidelity.analytic) for one run.

    a0 = bin-mean a of the first bin; e0 = the first year's maximum e; Phi0 = the first year's maximum
    libration (capped below 90 deg, the formula's domain), both applied at t = 0; the orbit (a0, q) is held fixed in the
    libration law, as in the formula. Also the note §F constant-torque linear law
    dPhi/dt = -(2/pi) Gamma0_B / (C omega_l(0)).
    """
    from mutual_potential.kernels.tides import tide_coefficient

    s = res["system"]
    t = np.asarray(res["series"]["t_mid_s"], float)
    t_rel = t - t[0]
    a0 = float(col(res, "a_m", "mean")[0])
    e0 = float(res["first_year"]["e_max"])
    phi0 = min(float(res["first_year"]["libration_max_rad"]), math.radians(89.0))
    MA, MB, RA, RB, G = s["M_A_kg"], s["M_B_kg"], s["R_A_m"], s["R_B_m"], s["G"]
    qa, qb, rho = s["qk_primary"], s["qk_secondary"], s["density_kg_m3"]
    a_gs = an.gs_a_of_t(t_rel, a0, RA, MA, MB, qa, G)
    e_gs = an.gs_e_of_t(t_rel, e0, a0, RA, RB, MA, MB, qa, qb, G)
    q = MB / MA
    phi_js = an.libration_amplitude_evolution(t_rel, phi0, s["S"], s["C_dimless"], q, a0, RA, rho, qb, G)
    wl0 = float(an.libration_frequency(0.0, s["S"], s["C_dimless"], q, a0, RA, rho, G))
    gamma0 = tide_coefficient(qb, G, MA, RB) / a0**6
    lin_rate = an.libration_decay_rate_constant_torque(gamma0, s["inertia_B_kg_m2"][2], wl0)
    phi_lin = np.maximum(phi0 + lin_rate * t_rel, 0.0)
    return {"t_s": t, "a_gs": np.asarray(a_gs), "e_gs": np.asarray(e_gs), "phi_js": np.asarray(phi_js),
            "phi_lin": phi_lin, "adot_gs_m_yr": a0 * an.gs_adot_over_a(a0, RA, MA, MB, qa, G) * YEAR_S,
            "e_fold_gs_yr": 1.0 / abs(an.gs_edot_over_e(a0, RA, RB, MA, MB, qa, qb, G)) / YEAR_S,
            "js_t_1e_yr": last_time_above(t / YEAR_S, phi_js, phi0 / math.e),
            "lin_rate_deg_yr": math.degrees(lin_rate) * YEAR_S, "Phi0_rad": phi0, "e0": e0, "a0_m": a0}


def is_tumbling(res: dict, threshold_deg: float = 10.0) -> bool:
    """max(|roll|, |pitch|) over the first year above ``threshold_deg`` (the shape-grid criterion)."""
    fy = res["first_year"]
    return max(math.degrees(fy["roll_absmax_rad"]), math.degrees(fy["pitch_absmax_rad"])) > threshold_deg


def fmt_t(x, years: float) -> str:
    """A settling time [yr] for the summaries (None -> '> run length')."""
    return f"> {years:g}" if x is None else f"{x:.3g}"


# --------------------------------------------------------------------------------------------
# Plotting
# --------------------------------------------------------------------------------------------


def band(ax, res: dict, name: str, *, scale: float = 1.0, norm: float | None = None, color=None, label=None,
         line: str = "mean", fill: bool = True, alpha: float = 0.3):
    """Plot a binned column: min–max band and one statistic line (``mean`` / ``max`` / None)."""
    t = t_years(res)

    def f(v):
        v = np.asarray(v, float)
        if norm is not None:
            v = v / norm
        return v * scale

    lines = []
    if fill:
        ax.fill_between(t, f(col(res, name, "min")), f(col(res, name, "max")), color=color, alpha=alpha, lw=0,
                        label=None if line else label)
    if line:
        lines = ax.plot(t, f(col(res, name, line)), color=color, lw=1.0, label=label)
    return lines


def save(fig, path) -> str:
    """Lay out ``fig`` and write it (150 dpi, atomically; comparisons.plots.save_figure)."""
    fig.tight_layout()
    return save_figure(fig, path, dpi=150)
