"""Ensembles for chaotic (tumbling) secondaries: ``fidelity compare --ensemble M``.

A tumbling secondary is chaotic (Meyer+23 §6.3): two trajectories from states that differ by far
less than anything known about the real system separate exponentially, so after a few Lyapunov
times a single simple-vs-hifi pair compares two *samples* of the dynamics, not two models. The
ensemble compares the *distributions* instead.

Members
-------
``M`` members per model (M >= 4) start from the comparison's common initial state (equilibrium +
impact). Member 0 is that state unchanged (it reproduces the comparison's own run, checked and
recorded as ``member0_matches_main``). Member k >= 1 has the secondary's attitude rotated by a
small angle ``delta`` (default :data:`DEFAULT_PERTURBATION_RAD` = 1e-6 rad) about a random axis fixed
in the secondary's body frame, ``q_B' = q_B (x) (cos(delta/2), sin(delta/2) u_k)``; the body-frame
spin and everything else are unchanged. Member k of both models starts from the same perturbed
state (one common state per member). Why the attitude and why 1e-6 rad:

* the secondary's attitude at the impact is the least constrained part of the state and the one
  the chaos lives in (the attitude of an elongated body whose libration couples to the orbit);
* 1e-6 rad is far below any physical knowledge of Dimorphos' attitude, so every member is an
  equally valid realisation of "the" initial state;
* it is 1e6 times the integration tolerance (rtol = 3e-13, the per-step relative error), so the
  divergence measured is that of the dynamics, not of round-off, and it leaves
  ln(0.1 / 1e-6) = 11.5 e-folds of exponential growth before the 0.1-rad end of the linear regime,
  enough to fit a Lyapunov exponent.

The axes ``u_k`` come from ``numpy.random.default_rng(seed)`` (normal deviates normalised), drawn in
the parent before any member runs, so an ensemble is reproducible from ``(seed, M, delta)``,
recorded in report.json. The members run through the resumable sweep executor
(comparisons.sweep: a local process pool by default, a dask.distributed scheduler with
``--scheduler``); the store is ``<out>/ensemble/`` (rerunning the same command resumes it). With a
remote scheduler, the working directory (meshes) must be reachable by the workers.

Statistics (per metric; the verdict metrics of ``[compare.checks.*]`` and a few more)
-------------------------------------------------------------------------------------
* **median** of the members and its 95 % **percentile-bootstrap** interval (``n_boot`` = 10000
  resamples with replacement; seeded from the ensemble seed);
* the **difference of the medians** (hifi - simple) and its 95 % bootstrap interval (the two groups
  resampled independently) and bootstrap standard error;
* a **two-sample test**: Mann–Whitney U, two-sided (``scipy.stats.mannwhitneyu``; exact for
  small samples without ties). Chosen over Kolmogorov–Smirnov because the verdict is about a shift
  of the typical value (the median), which is what the rank-sum test is built for and most
  powerful against at M = 4..10; it needs no normality (metric distributions of chaotic runs are
  skewed). Its smallest attainable p-value is 2/C(2M, M) (0.0022 at M = 6).

Lyapunov time
-------------
For each model, the separation of member k >= 1 from member 0 in the secondary's phase space,

    d_k(t) = sqrt( angle(q_B,k, q_B,0)^2 + (|w_B,k - w_B,0|_N / n)^2 )   [rad],

(rotation angle between the two attitudes, 2 atan2(|vec(q_0* q_k)|, |w(q_0* q_k)|), plus the
difference of the inertial spin vectors in units of the synchronous rate n), starts at
``d_k(0) = delta``. :func:`lyapunov_fit` fits ``ln d`` (median over members at each sample) against
t over the exponential phase: from the first time the separation has grown by 30 % of the way (in
ln) from ``delta`` to ``d_hi = 0.1 rad`` (past the initial transient, when the perturbation has
aligned with the unstable direction) to the first time it reaches ``d_hi`` (end of the linear
regime; two unrelated attitudes are O(1) rad apart). The slope is the largest Lyapunov exponent
lambda, the Lyapunov time ``T_L = 1/lambda``. Regular (non-chaotic) motion separates only
polynomially (phase shear: linearly in t), so the fit is accepted as exponential only if the
log-log slope of the same window, p = d ln d / d ln t, exceeds 2 (an exponential phase of G
e-folds starting at t ~ 0 has p ~ 0.6 G ~ 5-7 here); otherwise ``lyapunov_time_s = None`` with the
reason. The predictability horizon ``t(d_hi)``, measured directly, says how long trajectory-level
comparison is meaningful: an initial uncertainty eps grows to 0.1 rad after ~ T_L ln(0.1/eps).

Verdict with an ensemble (a-priori rule)
----------------------------------------
For each ``[compare.checks.*]`` check (same metric, same thresholds): with ``D`` = median(hifi) -
median(simple), the check **passes** when ``|D| <= L``, ``L = max(rel |median(simple)|, abs,
sigma * s)`` (each term only where the check has it), ``s = max(bootstrap standard error of D,
combined fit standard error of the members' medians)`` — the same rule as the single-trajectory
verdict with the ensemble's own spread standing in for the fit error (the larger of the two, since
the member spread already contains the fit scatter). No check is "not assessed": the
``max_tumble_deg`` and ``min_years`` gates exist because a single trajectory cannot tell a
systematic damping from chaotic or short-run scatter; the ensemble measures that scatter. A
difference is **resolved** when the 95 % interval of ``D`` excludes 0 (and, with ``--budget``, also
exceeds 3x the combined numerical/truncation uncertainty). The overall verdict is "fail" if any
check fails, else "pass". Members whose integration fails are reported and left out; with fewer
than 4 completed members in a model every check fails (too few to form a distribution).

The statistics and the divergence measures are in :mod:`comparisons.ensemble_stats` (re-exported here).
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import budget as B
# statistics and divergence (re-exported: the public names of this module)
from .ensemble_stats import (D_HI_RAD, N_BOOT, attitude_angle, bootstrap_diff_medians,
                             bootstrap_median, libration_attitude_angle, lyapunov_fit, phase_separation,
                             two_sample_test)
from .ensemble_stats import LO_FRACTION, P_CRIT  # noqa: F401 - re-exported

__all__ = [
    "MIN_MEMBERS",
    "DEFAULT_SEED",
    "DEFAULT_PERTURBATION_RAD",
    "D_HI_RAD",
    "N_BOOT",
    "EXTRA_METRICS",
    "bootstrap_median",
    "bootstrap_diff_medians",
    "two_sample_test",
    "attitude_angle",
    "phase_separation",
    "libration_attitude_angle",
    "lyapunov_fit",
    "perturb_attitude",
    "member_axes",
    "kept_indices",
    "ensemble_member",
    "validate_options",
    "run_ensemble",
    "ensemble_verdict",
    "markdown_section",
]

#: Smallest ensemble: with fewer members per model there is no distribution to speak of (the
#: Mann–Whitney test at M = 3 cannot reach p < 0.1).
MIN_MEMBERS = 4
#: Default seed of the perturbation axes and of the bootstrap (recorded in report.json).
DEFAULT_SEED = 20230801
#: Default attitude perturbation [rad] (module docstring).
DEFAULT_PERTURBATION_RAD = 1.0e-6
#: Samples per member kept for the divergence (half log-spaced, half uniform in the index).
KEEP = 4000
#: Metrics reported in addition to the verdict checks (name -> "group:key" as in thresholds).
EXTRA_METRICS = {
    "theta1_first_year_max": ("angles.theta1:first_year_max_deg", "deg"),
    "theta2_first_year_max": ("angles.theta2:first_year_max_deg", "deg"),
    "theta3_last_year_max": ("angles.theta3:last_year_max_deg", "deg"),
    "free_energy_trend": ("energies.energy_free_J:slope_J_per_yr", "J/yr"),
}


# --------------------------------------------------------------------------------------------
# Members
# --------------------------------------------------------------------------------------------


def member_axes(seed: int, members: int) -> list:
    """Unit perturbation axes (secondary body frame) of members 1..M-1 (member 0: none), from
    ``numpy.random.default_rng(seed)`` normal deviates, normalised."""
    rng = np.random.default_rng(int(seed))
    g = rng.standard_normal((max(int(members) - 1, 0), 3))
    return [None] + [list(v / np.linalg.norm(v)) for v in g]


def perturb_attitude(y, angle_rad: float, axis_body) -> np.ndarray:
    """State ``y`` (20,) with the secondary's attitude rotated by ``angle_rad`` about the unit
    ``axis_body`` (secondary body frame): ``q_B' = q_B (x) (cos(a/2), sin(a/2) u)``, normalised."""
    from mutual_potential.kernels.frames import quat_mult
    from mutual_potential.state import QB

    y = np.array(y, dtype=np.float64)
    if axis_body is None or angle_rad == 0.0:
        return y
    u = np.asarray(axis_body, float)
    u = u / np.linalg.norm(u)
    h = 0.5 * float(angle_rad)
    dq = np.array([math.cos(h), *(math.sin(h) * u)])
    q = quat_mult(np.ascontiguousarray(y[QB]), dq)
    y[QB] = q / np.linalg.norm(q)
    return y


def kept_indices(n: int, keep: int = KEEP) -> np.ndarray:
    """Sample indices kept for the divergence of a run of ``n`` samples: index 0, ``keep/2``
    log-spaced and ``keep/2`` uniformly spaced indices (the early exponential phase is resolved
    finely and the whole run uniformly)."""
    n = int(n)
    if n <= keep:
        return np.arange(n)
    g = np.unique(np.round(np.geomspace(1, n - 1, keep // 2)).astype(np.int64))
    u = np.unique(np.round(np.linspace(0, n - 1, keep // 2)).astype(np.int64))
    return np.unique(np.concatenate([[0], g, u]))


_LOCAL = threading.local()   # per worker thread: .setup = (key, (Setup, Model))


def _cached_setup(point: Mapping):
    """(Setup, Model) of a member's scenario and model, built once per worker (process or thread)
    and reused by every member it runs (density, bodies, integrals, expansion tables).

    One per *thread*: a model's argument tuple holds scratch arrays that its compiled kernels write
    (mutual_potential/hifi.py), and those kernels release the GIL (fidelity/pipeline.py), so two
    threads integrating one Model at once would corrupt each other's scratch (measured: step-size
    collapses of members run on a thread pool before this was per thread)."""
    import json

    from fidelity.config import parse_scenario
    from fidelity.setup import build_setup

    key = (json.dumps(point["scenario"], sort_keys=True), point["model"],
           json.dumps(point.get("model_options") or {}, sort_keys=True))
    held = getattr(_LOCAL, "setup", None)
    if held is None or held[0] != key:   # one (scenario, model) at a time per worker is all an ensemble needs
        sc = parse_scenario(point["scenario"], source=point.get("source", "<ensemble>"),
                            base_dir=point.get("base_dir", "."))
        _LOCAL.setup = held = (key, build_setup(sc, point["model"], model_options=point.get("model_options") or None))
    return held[1]


def ensemble_member(point: dict) -> dict:
    """Sweep point function: integrate one member and return its metrics and kept samples.

    ``point``: ``scenario`` (Scenario.to_dict()), ``source``, ``base_dir``, ``model``,
    ``model_options``, ``member``, ``y0`` (20 floats, the common state), ``perturbation``
    ({"angle_rad", "axis_body"}), ``window_s``, ``duration_s``, ``thresholds_path``, ``keep``.
    """
    import dataclasses

    setup, mdl = _cached_setup(point)
    pert = point["perturbation"]
    y = perturb_attitude(point["y0"], float(pert["angle_rad"]), pert["axis_body"])
    setup = dataclasses.replace(setup, y0=y)
    table, status, message, wall = B.integrate_setup(setup, mdl)
    t = np.asarray(table["t_s"], float)
    from . import metrics as M

    thr = M.load_thresholds(point.get("thresholds_path"))
    vals, extra = None, None
    if t.size > 1:
        pm = B.per_model_metrics(t, table, point.get("window_s"), point.get("duration_s"))
        vals = B.check_values(pm, thr)
        extra = {k: B.metric_value(pm, m) for k, (m, _) in EXTRA_METRICS.items()}
    idx = kept_indices(t.size, int(point.get("keep", KEEP)))
    q = np.column_stack([table[f"qB_{c}"][idx] for c in "wxyz"])
    w = np.column_stack([table[f"wB_{c}"][idx] for c in "xyz"])
    r = np.column_stack([table[f"r{c}_m"][idx] for c in "xyz"])
    v = np.column_stack([table[f"v{c}_m_s"][idx] for c in "xyz"])
    return {"status": status, "message": message, "n_samples": int(t.size), "wall_s": wall,
            "checks": vals, "extra": extra, "y0": y.tolist(),
            "samples": {"index": idx.tolist(), "t_s": t[idx].tolist(), "qB": q.ravel().tolist(),
                        "wB": w.ravel().tolist(), "R": r.ravel().tolist(), "V": v.ravel().tolist()}}


# --------------------------------------------------------------------------------------------
# The ensemble
# --------------------------------------------------------------------------------------------


_OPTIONS = ("seed", "perturbation_rad", "workers", "scheduler", "executor", "progress", "n_boot")


def validate_options(members, options: Mapping | None) -> None:
    """Check ``--ensemble M`` and its options before any work starts (ConfigError naming the field)."""
    from fidelity.config import ConfigError

    if isinstance(members, bool) or not isinstance(members, int) or members < MIN_MEMBERS:
        raise ConfigError("ensemble", f"an ensemble needs at least {MIN_MEMBERS} members per model, got {members!r}")
    o = dict(options or {})
    bad = sorted(set(o) - set(_OPTIONS))
    if bad:
        raise ConfigError("ensemble", f"unknown ensemble option(s) {bad} (known: {list(_OPTIONS)})")
    d = o.get("perturbation_rad", DEFAULT_PERTURBATION_RAD)
    try:
        ok = 0.0 < float(d) < 1e-2
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError("ensemble_perturbation", f"the attitude perturbation must be a number in (0, 1e-2) rad, "
                          f"got {d!r}: small against any physical knowledge of the attitude, large against round-off")
    seed = o.get("seed", DEFAULT_SEED)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("ensemble_seed", f"the ensemble seed must be a non-negative int, got {seed!r}")
    w = o.get("workers")
    if w is not None and (isinstance(w, bool) or not isinstance(w, int) or w < 1):
        raise ConfigError("workers", f"must be a positive int, got {w!r}")


def run_ensemble(scenario, out_dir, models: Mapping[str, str], y0, *, members: int, seed: int = DEFAULT_SEED,
                 perturbation_rad: float = DEFAULT_PERTURBATION_RAD, thresholds_path=None,
                 window_s: float | None = None, duration_s: float | None = None, model_options: dict | None = None,
                 rate_scale_rad_s: float, workers: int | None = None, scheduler: str | None = None,
                 executor=None, progress: bool = True, main_values: Mapping | None = None,
                 n_boot: int = N_BOOT, figure: bool = False) -> dict:
    """Run ``members`` members per model through comparisons.sweep and summarise (module docstring).

    Parameters
    ----------
    scenario : the comparison's Scenario; out_dir : the comparison's directory (store in
        ``out_dir/ensemble``); models : {label: model}, baseline first; y0 : (20,) common state, or
        {label: (20,)} (``initial_from="each"``: every model from its own state).
    members : M >= :data:`MIN_MEMBERS`; seed : perturbation axes and bootstrap seed;
    perturbation_rad : attitude perturbation delta [rad] (0 < delta < 1e-2).
    rate_scale_rad_s : n, the spin-rate scale of the separation [rad/s] (the synchronous rate).
    workers / scheduler / executor : as comparisons.sweep.run_sweep.
    main_values : {label: check_values of the comparison's own run} (member-0 consistency check).
    figure : write ``out_dir/ensemble_divergence.png`` (:func:`write_divergence_figure`).

    Returns
    -------
    dict: the report.json ``ensemble`` section.
    """
    from . import metrics as M
    from .sweep import run_sweep

    validate_options(members, {"perturbation_rad": perturbation_rad, "seed": seed, "workers": workers,
                               "scheduler": scheduler, "executor": executor})
    thr = M.load_thresholds(thresholds_path)
    axes = member_axes(seed, members)
    sc_dict = scenario.to_dict()
    y0s = {lab: [float(v) for v in np.asarray(y0[lab] if isinstance(y0, Mapping) else y0, float)] for lab in models}
    points = []
    for lab, model in models.items():
        for k in range(members):
            points.append({"label": lab, "model": model, "model_options": model_options or {}, "member": k,
                           "scenario": sc_dict, "source": scenario.source, "base_dir": str(scenario.base_dir),
                           "y0": y0s[lab], "perturbation": {"kind": "attitude", "angle_rad": 0.0 if k == 0 else
                                                      float(perturbation_rad), "axis_body": axes[k]},
                           "window_s": window_s, "duration_s": duration_s,
                           "thresholds_path": None if thresholds_path is None else str(thresholds_path),
                           "keep": KEEP})
    store = Path(out_dir) / "ensemble"
    t0 = time.monotonic()
    sw = run_sweep(points, ensemble_member, store, workers=workers, scheduler=scheduler, executor=executor,
                   progress=progress)
    wall = time.monotonic() - t0
    recs = {(r.params["label"], r.params["member"]): r for r in sw.records}
    labels = list(models)
    out: dict[str, Any] = {
        "members": members, "seed": int(seed), "n_boot": int(n_boot),
        "perturbation": {"kind": "attitude of the secondary", "angle_rad": float(perturbation_rad),
                         "axes_body": axes, "rule": "q_B' = q_B (x) (cos(delta/2), sin(delta/2) u_k); member 0 "
                         "unperturbed; member k of every model starts from the same state"},
        "executor": "dask " + scheduler if scheduler else ("given executor" if executor is not None else
                                                           "local process pool"),
        "store": str(store), "wall_time_s": wall, "interrupted": sw.interrupted, "stop_reason": sw.stop_reason,
        "runs": {}, "lyapunov_time_s": {}, "lyapunov": {}, "metrics": {},
    }
    done = {}
    for lab in labels:
        ok, failed = [], []
        for k in range(members):
            r = recs[(lab, k)]
            if r.status == "done" and r.result["status"] == "completed":
                ok.append(k)
            else:
                why = (r.error or {}).get("message") if r.status != "done" else r.result.get("message")
                failed.append({"member": k, "status": r.status if r.status != "done" else r.result["status"],
                               "message": why})
        done[lab] = ok
        out["runs"][lab] = {"model": models[lab], "completed": ok, "failed": failed,
                            "wall_time_s": [recs[(lab, k)].duration_s for k in range(members)]}
    # member 0 must reproduce the comparison's own run (same state, grid and integrator)
    if main_values is not None:
        out["member0_matches_main"] = {
            lab: bool(0 in done[lab] and all(_same(recs[(lab, 0)].result["checks"][n]["value"],
                                                   main_values[lab][n]["value"]) for n in thr["checks"]))
            for lab in labels}
    # divergence: members k >= 1 against member 0 at the kept samples
    curves = {}
    for lab in labels:
        if 0 not in done[lab] or len(done[lab]) < 2:
            out["lyapunov"][lab] = {"status": "not-computed", "reason": "member 0 or all perturbed members failed"}
            out["lyapunov_time_s"][lab] = None
            continue
        s0 = recs[(lab, 0)].result["samples"]
        n = len(s0["index"])
        t = np.asarray(s0["t_s"], float)
        q0 = np.asarray(s0["qB"], float).reshape(n, 4)
        w0 = np.asarray(s0["wB"], float).reshape(n, 3)
        ds = []
        for k in done[lab]:
            if k == 0:
                continue
            s = recs[(lab, k)].result["samples"]
            if s["index"] != s0["index"]:
                continue
            ds.append(phase_separation(q0, w0, np.asarray(s["qB"], float).reshape(n, 4),
                                       np.asarray(s["wB"], float).reshape(n, 3), rate_scale_rad_s))
        if t.size < 3 or not ds:
            out["lyapunov"][lab] = {"status": "not-computed", "reason": "too few samples"}
            out["lyapunov_time_s"][lab] = None
            continue
        fit = lyapunov_fit(t, np.array(ds), d0=float(perturbation_rad))
        curves[lab] = (t, np.array(ds))
        out["lyapunov"][lab] = fit
        out["lyapunov_time_s"][lab] = fit["lyapunov_time_s"]
    out["separation_scale"] = {"rate_scale_rad_s": float(rate_scale_rad_s), "d_hi_rad": D_HI_RAD}
    out["model_separation"] = _model_separation(recs, labels, done, rate_scale_rad_s)
    # distributions
    rng = np.random.default_rng([int(seed), 1])
    a, b = labels
    names = [(n, c["metric"], c["unit"], True) for n, c in thr["checks"].items()] + \
            [(n, m, u, False) for n, (m, u) in EXTRA_METRICS.items()]
    for name, metric, unit, is_check in names:
        vals, ses = {}, {}
        for lab in labels:
            res = [recs[(lab, k)].result for k in done[lab]]
            if is_check:
                vals[lab] = [r["checks"][name]["value"] for r in res]
                ses[lab] = [r["checks"][name]["se"] for r in res if r["checks"][name]["se"] is not None]
            else:
                vals[lab] = [r["extra"][name] for r in res]
        entry: dict[str, Any] = {"metric": metric, "unit": unit, "verdict_check": is_check}
        fin = {lab: [v for v in vals[lab] if math.isfinite(v)] for lab in labels}
        if min(len(fin[lab]) for lab in labels) >= 1:
            for lab in labels:
                entry[lab] = bootstrap_median(fin[lab], n_boot=n_boot, rng=rng)
                if ses.get(lab):
                    entry[lab]["median_fit_se"] = float(np.median(ses[lab]))
            dm = bootstrap_diff_medians(fin[a], fin[b], n_boot=n_boot, rng=rng)
            entry["diff_median"] = dm["diff"]
            entry["diff_ci95"] = dm["ci95"]
            entry["diff_se"] = dm["se"]
            tt = two_sample_test(fin[a], fin[b])
            entry["p_value"] = tt["p_value"]
            entry["test"] = tt["test"]
            entry["U"] = tt["statistic"]
        else:
            entry.update({a: None, b: None, "diff_ci95": None, "p_value": None})
        entry["n"] = {lab: len(fin[lab]) for lab in labels}
        out["metrics"][name] = entry
    out["horizon"] = _horizon_text(out, labels)
    if figure and curves:
        out["figure"] = write_divergence_figure(Path(out_dir) / "ensemble_divergence.png", curves, out)
    return out


def write_divergence_figure(path: Path, curves: Mapping, ens: Mapping) -> str:
    """``ensemble_divergence.png``: separation of every perturbed member from member 0 [rad] vs
    time [d] (log scale), per model, with the fitted exponential over its window and d_hi."""
    from .plots import _name, pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 5))
    for i, (lab, (t, d)) in enumerate(curves.items()):
        col = ("tab:blue", "tab:orange")[i % 2]
        for k, dk in enumerate(d):
            ax.semilogy(t / 86400.0, np.where(dk > 0, dk, np.nan), color=col, lw=0.5, alpha=0.7,
                        label=f"{_name(lab)}: members" if k == 0 else None)
        f = ens["lyapunov"][lab]
        if f.get("status") == "exponential" and f.get("window_s"):
            tw = np.linspace(f["window_s"][0], f["window_s"][1], 50)
            sel = (t >= tw[0]) & (t <= tw[-1])
            with np.errstate(divide="ignore"):
                c = float(np.median(np.median(np.log(d[:, sel]), axis=0) - f["lambda_per_s"] * t[sel]))
            ax.semilogy(tw / 86400.0, np.exp(c + f["lambda_per_s"] * tw), color=col, lw=2.0, ls="--",
                        label=f"{lab}: fit, Lyapunov time {f['lyapunov_time_s'] / 86400:.3g} d")
    ax.axhline(D_HI_RAD, color="k", ls=":", lw=1, label=f"end of the linear regime ({D_HI_RAD:g} rad)")
    ax.set_xlabel("time [d]")
    ax.set_ylabel("separation from member 0 [rad] (attitude ⊕ spin / n)")
    ax.set_title(f"Ensemble divergence ({ens['members']} members per model, δ = {ens['perturbation']['angle_rad']:.2g} rad)")
    tmax = max(float(t[-1]) for t, _ in curves.values()) / 86400.0
    hz = [f.get("horizon_s") for f in ens["lyapunov"].values() if f.get("horizon_s")]
    if hz:  # show the exponential phase and a little beyond, not years of saturated separation
        ax.set_xlim(0, min(tmax, 3.0 * max(hz) / 86400.0))
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    return save_figure(fig, Path(path))


def _model_separation(recs, labels, done, rate_scale_rad_s: float = 0.0) -> dict | None:
    """Libration-attitude difference of the two models' member-0 trajectories (the comparison's own
    pair, one common state; :func:`libration_attitude_angle`): when it first reaches D_HI_RAD [s]
    and its value at a few times. The models differ from t = 0 (the primary's figure), so this is
    the horizon of sample-by-sample comparison of the two models' libration."""
    a, b = labels
    if 0 not in done[a] or 0 not in done[b]:
        return None
    sa, sb = recs[(a, 0)].result["samples"], recs[(b, 0)].result["samples"]
    n = min(len(sa["index"]), len(sb["index"]))
    if n < 2 or sa["index"][:n] != sb["index"][:n] or "R" not in sa or "R" not in sb:
        return None
    t = np.asarray(sa["t_s"][:n], float)

    def arr(s, k, w):
        return np.asarray(s[k], float).reshape(-1, w)[:n]

    d = libration_attitude_angle(arr(sa, "R", 3), arr(sa, "V", 3), arr(sa, "qB", 4),
                                 arr(sb, "R", 3), arr(sb, "V", 3), arr(sb, "qB", 4))
    hit = np.flatnonzero(d >= D_HI_RAD)
    marks = {}
    for days in (1.0, 10.0, 100.0):
        k = np.searchsorted(t, days * 86400.0)
        if k < t.size:
            marks[f"{days:g}d"] = float(d[k])
    return {"measure": "rotation angle between the secondaries' attitudes relative to their synchronous frames",
            "reaches_d_hi_s": float(t[hit[0]]) if hit.size else None, "d_hi_rad": D_HI_RAD,
            "max_rad": float(np.max(d)), "separation_rad_at": marks}


def _same(x: float, y: float) -> bool:
    """Bit-equal floats (NaN equals NaN)."""
    return x == y or (math.isnan(x) and math.isnan(y))


def _horizon_text(ens: Mapping, labels) -> str:
    parts = []
    for lab in labels:
        f = ens["lyapunov"].get(lab, {})
        st = f.get("status")
        if st == "exponential":
            hz = f.get("horizon_s")
            parts.append(f"{lab}: Lyapunov time {f['lyapunov_time_s'] / 86400:.3g} d; a {f['d0']:.1g} rad attitude "
                         f"perturbation reaches {f['d_hi']:g} rad after "
                         + (f"{hz / 86400:.3g} d" if hz is not None else "more than the run"))
        elif st == "not-detected":
            lb = f.get("lower_bound_s")
            parts.append(f"{lab}: no exponential divergence detected"
                         + (f" (Lyapunov time > {lb / 86400:.3g} d)" if lb else ""))
        else:
            parts.append(f"{lab}: {st}" + (f" ({f.get('reason')})" if f.get("reason") else ""))
    ms = ens.get("model_separation") or {}
    if ms.get("reaches_d_hi_s") is not None:
        parts.append(f"the {labels[0]} and {labels[1]} libration attitudes from the common state are "
                     f"{ms['d_hi_rad']:g} rad apart after {ms['reaches_d_hi_s'] / 86400:.3g} d")
    elif ms:
        parts.append(f"the {labels[0]} and {labels[1]} libration attitudes stay within {ms['max_rad']:.3g} rad")
    return ("; ".join(parts) + ". Trajectory-level (sample-by-sample) comparison is meaningful only well within "
            "these horizons; beyond them the ensemble distributions decide. An initial uncertainty eps grows to "
            "0.1 rad after about T_L ln(0.1 rad / eps).")


def ensemble_verdict(verdict: dict, ens: Mapping, thresholds: Mapping, labels: Sequence[str]) -> dict:
    """The verdict decided by the ensemble (module docstring rule); the single-trajectory checks are
    kept under ``deterministic``. Budget fields of the deterministic checks are carried over."""
    a, b = labels
    det = {c["name"]: c for c in verdict["checks"]}
    checks = []
    enough = all(len(ens["runs"][lab]["completed"]) >= MIN_MEMBERS for lab in labels)
    for name, c in thresholds["checks"].items():
        e = ens["metrics"][name]
        dc = det.get(name, {})
        if not enough or e.get(a) is None:
            ma = mb = D = value = limit = math.nan
            limits, s, passed = {}, math.nan, False
            why = f"fewer than {MIN_MEMBERS} completed members in a model: no distribution to compare"
        else:
            ma, mb = e[a]["median"], e[b]["median"]
            D = mb - ma
            value = abs(D)
            limits = {}
            if "rel" in c:
                limits["rel"] = float(c["rel"]) * abs(ma)
            if "abs" in c:
                limits["abs"] = float(c["abs"])
            fit_se = math.hypot(e[a].get("median_fit_se", 0.0), e[b].get("median_fit_se", 0.0))
            s = max(float(e["diff_se"]), fit_se)
            if "sigma" in c and math.isfinite(s):
                limits["sigma"] = float(c["sigma"]) * s
            limit = max(limits.values())
            passed = bool(value <= limit)
            why = None
        ci = e.get("diff_ci95")
        resolved = None if ci is None else bool(not (ci[0] <= 0.0 <= ci[1]))
        if resolved is not None and dc.get("combined_uncertainty") is not None:
            resolved = resolved and bool(abs(D) > B.RESOLVE_FACTOR * dc["combined_uncertainty"])
        checks.append({
            "name": name, "metric": c["metric"], "unit": c["unit"], a: ma, b: mb, "value": value, "limit": limit,
            "limits": limits, "combined_se": s, "passed": passed, "not_assessed_reason": None,
            "fail_reason": why, "reason": " ".join(str(c["reason"]).split()),
            "difference": D, "numerical_uncertainty": dc.get("numerical_uncertainty"),
            "truncation_uncertainty": dc.get("truncation_uncertainty"),
            "combined_uncertainty": dc.get("combined_uncertainty"), "resolved": resolved,
            "result": "pass" if passed else "fail",
            "ensemble": {"diff_ci95": ci, "p_value": e.get("p_value"), "diff_se": e.get("diff_se"),
                         "n": e.get("n")},
        })
    overall = "fail" if any(not c["passed"] for c in checks) else "pass"
    rule = ("ensemble of %d members per model: pass when |median(%s) - median(%s)| <= max(rel |median(%s)|, abs, "
            "sigma max(bootstrap se, fit se)) with the [compare] thresholds; resolved when the 95 %% bootstrap "
            "interval of the difference excludes 0" % (ens["members"], b, a, a))
    return {"overall": overall, "mode": "ensemble", "rule": rule, "thresholds_version": verdict["thresholds_version"],
            "thresholds_file": verdict.get("thresholds_file"), "checks": checks,
            "deterministic": {"overall": verdict["overall"], "checks": verdict["checks"]},
            "budget": verdict.get("budget"), "tumbling": verdict.get("tumbling")}


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------


def markdown_section(doc: Mapping) -> list[str]:
    """Markdown lines of the ensemble section of report.md."""
    ens = doc.get("ensemble")
    if not ens:
        return []
    labels = list(doc["models"])
    a, b = labels
    f = B._f
    p = ens["perturbation"]
    L = ["## Ensemble", ""]
    L.append(f"{ens['members']} members per model (member 0 = the common state; members 1..{ens['members'] - 1}: "
             f"secondary attitude rotated by {p['angle_rad']:.3g} rad about random body axes, seed {ens['seed']}); "
             f"{ens['executor']}, {ens['wall_time_s']:.1f} s. Store: `{Path(ens['store']).name}/`.")
    if ens.get("member0_matches_main") is not None:
        L.append(f"Member 0 reproduces the comparison's own run: {ens['member0_matches_main']}.")
    for lab in labels:
        r = ens["runs"][lab]
        if r["failed"]:
            L.append(f"* `{lab}`: {len(r['failed'])} member(s) failed: " +
                     "; ".join(f"#{x['member']} {x['status']} ({x['message']})" for x in r["failed"]))
    L.append("")
    L.append("### Lyapunov time (divergence of the members, secondary attitude + spin)")
    L.append("")
    L.append("| model | status | Lyapunov time [d] | λ [1/d] | fit window [d] | log-log slope | horizon (δ → 0.1 rad) [d] |")
    L.append("|---|---|---|---|---|---|---|")
    for lab in labels:
        fl = ens["lyapunov"][lab]
        lt = fl.get("lyapunov_time_s")
        lam = fl.get("lambda_per_s")
        win = fl.get("window_s")
        hz = fl.get("horizon_s")
        L.append(f"| {lab} | {fl.get('status')} | {f(None if lt is None else lt / 86400)} | "
                 f"{f(None if lam is None else lam * 86400)} | "
                 f"{'–' if not win else f'{win[0] / 86400:.3g}–{win[1] / 86400:.3g}'} | {f(fl.get('loglog_slope'), '.3g')} | "
                 f"{f(None if hz is None else hz / 86400)} |")
    L.append("")
    L.append(ens["horizon"])
    L.append("")
    if ens.get("figure"):
        L.append(f"![ensemble divergence]({Path(ens['figure']).name})")
        L.append("")
    L.append("### Distributions (median [95 % bootstrap interval])")
    L.append("")
    L.append(f"| metric | unit | {a} | {b} | median difference [95 % CI] | Mann–Whitney p |")
    L.append("|---|---|---|---|---|---|")
    for name, e in ens["metrics"].items():
        if e.get(a) is None:
            L.append(f"| {name} | {e['unit']} | – | – | – | – |")
            continue
        ci = e["diff_ci95"]
        L.append(f"| {name}{' (verdict)' if e['verdict_check'] else ''} | {e['unit']} | "
                 f"{f(e[a]['median'])} [{f(e[a]['ci95'][0])}, {f(e[a]['ci95'][1])}] | "
                 f"{f(e[b]['median'])} [{f(e[b]['ci95'][0])}, {f(e[b]['ci95'][1])}] | "
                 f"{f(e['diff_median'])} [{f(ci[0])}, {f(ci[1])}] | {f(e['p_value'], '.3g')} |")
    L.append("")
    return L
