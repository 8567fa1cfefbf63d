"""Metrics of a model-vs-model comparison: libration envelopes, damping rates, energy trends,
differences, and the verdict against the versioned thresholds (the ``[compare]`` table of the
project's one thresholds file, fidelity/thresholds.toml).

Definitions (Meyer+23 §5 compares the two models through the 1-2-3 Euler angles and the energies;
note §E.6, §E.7, §E.9, §F):

* **Angles** are the output columns ``roll_rad, pitch_rad, yaw_rad`` (theta1..theta3 of the
  secondary w.r.t. the synchronous frame, note §E.6), unwrapped (``numpy.unwrap``) and converted to
  degrees at this edge.
* **Envelope** of an angle: ``A_k = max |theta(t)|`` over consecutive windows
  ``[t0 + k W, t0 + (k+1) W)`` of length ``W`` (partial last windows shorter than ``W/2`` are
  dropped). With ``W`` longer than the beat period of the forced (orbital, 11.9 h) and free
  (16.3 h, note §F) libration modes, 1/(1/11.92 h - 1/16.31 h) = 44 h, every window sees the full
  sum of the modes, so ``A_k`` is the libration amplitude (note §E.7 "amplitude = maximum").
  Default ``W`` = 5 days (:data:`DEFAULT_WINDOW_S`), shortened to ``T/8`` for short runs.
* **Amplitude** (paper metric, note §E.7): the maximum of ``|theta|`` over the first year (the whole
  run if shorter) and over the last year; the change = last-year max - first-year max.
* **Damping rate**: least-squares fits of the envelope, linear ``A = A0 + s t`` (s in deg/yr; the
  linear decay the narrow tidal band predicts, note §F) and exponential ``ln A = ln A0 - lambda t``
  (lambda in 1/yr; the J&S small-amplitude law, note §F), each with its standard error from the
  residual scatter (ordinary least squares; the envelope points are treated as independent, so
  the errors are indicative).
* **Energy trend**: least-squares secular slope [J/yr] of the total and free energy (note §E.9).
* **Differences**: second model minus first (``hifi - simple``); angles wrapped to (-180, 180] deg;
  maximum |d| and RMS over the aligned samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fidelity.units import DAY_S, YEAR_S

__all__ = [
    "ANGLES",
    "ENERGIES",
    "DEFAULT_WINDOW_S",
    "Fit",
    "angles_deg",
    "wrap_deg",
    "envelope",
    "envelope_window",
    "fit_linear",
    "fit_exponential",
    "angle_metrics",
    "energy_trend",
    "difference_stats",
    "compare_metrics",
    "load_thresholds",
    "verdict",
    "THRESHOLDS_PATH",
]

#: (column, symbol, paper name) of the 1-2-3 Euler angles (note §E.6).
ANGLES = (("roll_rad", "theta1", "roll"), ("pitch_rad", "theta2", "pitch"), ("yaw_rad", "theta3", "yaw"))
#: Energy columns compared (note §E.9), in the paper's panel order (secondary, orbit, total) + free.
ENERGIES = ("energy_secondary_J", "energy_orbit_J", "energy_total_J", "energy_free_J")
#: Envelope window [s]: longer than the 44 h beat of the forced and free libration modes.
DEFAULT_WINDOW_S = 5.0 * DAY_S
THRESHOLDS_PATH = None  # default: the packaged fidelity/thresholds.toml, table [compare]


@dataclass(frozen=True)
class Fit:
    """A least-squares fit ``value(t) = intercept + slope * t`` (t in years) with standard errors."""

    intercept: float
    slope: float
    se_intercept: float
    se_slope: float
    n: int

    def as_dict(self) -> dict:
        return {"intercept": self.intercept, "slope": self.slope, "se_intercept": self.se_intercept,
                "se_slope": self.se_slope, "n": self.n}


def wrap_deg(x: np.ndarray) -> np.ndarray:
    """Wrap angles [deg] into (-180, 180]."""
    y = np.mod(np.asarray(x, float) + 180.0, 360.0) - 180.0
    return np.where(y == -180.0, 180.0, y)


def angles_deg(table: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """theta1..theta3 [deg], unwrapped, keyed by column name (note §E.6: unwrap before maxima).

    The unwrapped series is shifted by a multiple of 360 deg so that its first sample lies in
    (-180, 180]."""
    out = {}
    for col, _, _ in ANGLES:
        u = np.degrees(np.unwrap(np.asarray(table[col], float)))
        if u.size:
            u = u - 360.0 * np.round((u[0] - wrap_deg(u[:1])[0]) / 360.0)
        out[col] = u
    return out


def envelope_window(duration_s: float, window_s: float | None = None) -> float:
    """Envelope window [s]: ``window_s`` or :data:`DEFAULT_WINDOW_S`, at most a eighth of the run."""
    w = DEFAULT_WINDOW_S if window_s is None else float(window_s)
    if not w > 0:
        raise ValueError(f"envelope window must be > 0 s, got {window_s!r}")
    return min(w, duration_s / 8.0) if duration_s > 0 else w


def envelope(t: np.ndarray, x: np.ndarray, window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Windowed maximum of ``|x|``: (window mid-times [s], maxima) (module docstring).

    Parameters
    ----------
    t : (n,) sample times [s], increasing; x : (n,) values (any unit).
    window_s : window length W [s] (> 0).
    """
    from fidelity.envelope import envelope_of  # the shared windowed reducer (one implementation)

    t = np.asarray(t, float)
    x = np.abs(np.asarray(x, float))
    if t.size == 0:
        return np.empty(0), np.empty(0)
    env = envelope_of(t, {"x": x}, window_s, t0_s=float(t[0]), columns=("x",))
    ids = np.rint((env["t_start_s"] - t[0]) / window_s)   # window index k of each row
    amps = env["x_max"]
    mids = t[0] + (ids + 0.5) * window_s
    if ids.size > 1 and env["t_last_s"][-1] - env["t_start_s"][-1] < 0.5 * window_s:
        mids, amps = mids[:-1], amps[:-1]  # partial last window: too short to contain a full beat
    return np.asarray(mids, float), np.asarray(amps, float)


def fit_linear(t_yr: np.ndarray, y: np.ndarray) -> Fit:
    """Ordinary least squares ``y = a + b t`` with standard errors from the residual variance.

    ``se_b = sqrt(s^2 / Sxx)``, ``se_a = sqrt(s^2 (1/n + tbar^2/Sxx))``, ``s^2 = RSS/(n-2)``.
    Fewer than 3 points: errors are NaN (2 points) or everything NaN (< 2).
    """
    t = np.asarray(t_yr, float)
    y = np.asarray(y, float)
    n = int(t.size)
    if n < 2:
        return Fit(math.nan, math.nan, math.nan, math.nan, n)
    tb, yb = t.mean(), y.mean()
    sxx = float(np.sum((t - tb) ** 2))
    if sxx == 0.0:
        return Fit(float(yb), math.nan, math.nan, math.nan, n)
    b = float(np.sum((t - tb) * (y - yb)) / sxx)
    a = float(yb - b * tb)
    if n < 3:
        return Fit(a, b, math.nan, math.nan, n)
    s2 = float(np.sum((y - a - b * t) ** 2) / (n - 2))
    return Fit(a, b, math.sqrt(s2 * (1.0 / n + tb * tb / sxx)), math.sqrt(s2 / sxx), n)


def fit_exponential(t_yr: np.ndarray, amp: np.ndarray) -> dict:
    """Exponential damping ``A = A0 exp(-lambda t)`` by a linear fit of ``ln A`` (A > 0 only).

    Returns ``{"A0", "rate_per_yr" (lambda), "se_rate_per_yr", "e_folding_yr", "n"}``; lambda > 0
    means damping.
    """
    t = np.asarray(t_yr, float)
    a = np.asarray(amp, float)
    ok = a > 0
    f = fit_linear(t[ok], np.log(a[ok]))
    lam = -f.slope
    return {"A0": math.exp(f.intercept) if math.isfinite(f.intercept) else math.nan,
            "rate_per_yr": lam, "se_rate_per_yr": f.se_slope,
            "e_folding_yr": (1.0 / lam) if (math.isfinite(lam) and lam != 0.0) else math.inf,
            "n": f.n}


def _year_max(t: np.ndarray, x_abs: np.ndarray, first: bool) -> tuple[float, float]:
    """Max of |x| over the first (or last) year [and the window length used, s]."""
    if t.size == 0:
        return math.nan, 0.0
    span = min(YEAR_S, float(t[-1] - t[0]))
    sel = (t <= t[0] + YEAR_S) if first else (t >= t[-1] - YEAR_S)
    return float(np.max(x_abs[sel])), span


def angle_metrics(t: np.ndarray, theta_deg: np.ndarray, window_s: float) -> dict:
    """Amplitude, envelope and damping of one angle [deg] sampled at ``t`` [s] (module docstring)."""
    t = np.asarray(t, float)
    th = np.asarray(theta_deg, float)
    ax = np.abs(th)
    first, span = _year_max(t, ax, True)
    last, _ = _year_max(t, ax, False)
    mids, amps = envelope(t, th, window_s)
    ty = (mids - (t[0] if t.size else 0.0)) / YEAR_S
    lin = fit_linear(ty, amps)
    expo = fit_exponential(ty, amps)
    return {
        "first_year_max_deg": first, "last_year_max_deg": last, "change_deg": last - first,
        "year_window_s": span, "max_abs_deg": float(ax.max()) if ax.size else math.nan,
        "mean_deg": float(th.mean()) if th.size else math.nan,
        "envelope": {"window_s": float(window_s), "t_s": mids.tolist(), "amplitude_deg": amps.tolist()},
        "linear": {"A0_deg": lin.intercept, "slope_deg_per_yr": lin.slope, "se_slope_deg_per_yr": lin.se_slope,
                   "n": lin.n},
        "exponential": expo,
    }


def energy_trend(t: np.ndarray, E: np.ndarray) -> dict:
    """Secular slope [J/yr] of an energy series (least squares over all samples) and its error."""
    t = np.asarray(t, float)
    f = fit_linear((t - (t[0] if t.size else 0.0)) / YEAR_S, np.asarray(E, float))
    return {"slope_J_per_yr": f.slope, "se_slope_J_per_yr": f.se_slope, "E0_fit_J": f.intercept, "n": f.n}


def difference_stats(d: np.ndarray) -> dict:
    """max |d| and RMS of a difference series."""
    d = np.asarray(d, float)
    if d.size == 0:
        return {"max_abs": math.nan, "rms": math.nan}
    return {"max_abs": float(np.max(np.abs(d))), "rms": float(np.sqrt(np.mean(d * d)))}


def compare_metrics(t: np.ndarray, tables: Mapping[str, Mapping[str, np.ndarray]],
                    reference_energies: Mapping[str, Mapping[str, float]] | None = None,
                    window_s: float | None = None) -> dict:
    """All metrics of two aligned runs.

    Parameters
    ----------
    t : (n,) common sample times [s].
    tables : {label: columns} of exactly two models, first = baseline (``simple``), second =
        the model compared with it (``hifi``); columns hold at least the n aligned samples.
    reference_energies : {label: {energy column: value [J]}}, the pre-impact equilibrium values
        used to normalise energies (note §E.9); optional.
    window_s : envelope window [s] (default :data:`DEFAULT_WINDOW_S`, capped at T/8).
    """
    labels = list(tables)
    if len(labels) != 2:
        raise ValueError(f"compare_metrics needs exactly two models, got {labels}")
    t = np.asarray(t, float)
    n = t.size
    dur = float(t[-1] - t[0]) if n else 0.0
    W = envelope_window(dur, window_s)
    a, b = labels
    ang = {lab: angles_deg({c: np.asarray(tables[lab][c][:n]) for c, _, _ in ANGLES}) for lab in labels}
    out: dict[str, Any] = {"models": labels, "n_samples": int(n), "duration_s": dur,
                           "duration_yr": dur / YEAR_S, "envelope_window_s": W, "angles": {}, "energies": {},
                           "differences": {}}
    for col, sym, name in ANGLES:
        per = {lab: angle_metrics(t, ang[lab][col], W) for lab in labels}
        ma, mb = per[a], per[b]
        diff = {
            "first_year_max_deg": mb["first_year_max_deg"] - ma["first_year_max_deg"],
            "first_year_max_rel": _rel(mb["first_year_max_deg"], ma["first_year_max_deg"]),
            "change_deg": mb["change_deg"] - ma["change_deg"],
            "slope_deg_per_yr": mb["linear"]["slope_deg_per_yr"] - ma["linear"]["slope_deg_per_yr"],
            "slope_rel": _rel(mb["linear"]["slope_deg_per_yr"], ma["linear"]["slope_deg_per_yr"]),
            "se_slope_deg_per_yr": _hyp(mb["linear"]["se_slope_deg_per_yr"], ma["linear"]["se_slope_deg_per_yr"]),
            "exp_rate_per_yr": mb["exponential"]["rate_per_yr"] - ma["exponential"]["rate_per_yr"],
            "exp_rate_rel": _rel(mb["exponential"]["rate_per_yr"], ma["exponential"]["rate_per_yr"]),
            "se_exp_rate_per_yr": _hyp(mb["exponential"]["se_rate_per_yr"], ma["exponential"]["se_rate_per_yr"]),
            **{f"series_{k}_deg": v for k, v in difference_stats(wrap_deg(ang[b][col] - ang[a][col])).items()},
        }
        out["angles"][sym] = {"column": col, "name": name, a: per[a], b: per[b], "difference": diff}
    for col in ENERGIES:
        per = {}
        for lab in labels:
            E = np.asarray(tables[lab][col][:n], float)
            m = energy_trend(t, E)
            ref = None if reference_energies is None else reference_energies.get(lab, {}).get(col)
            m["reference_J"] = ref
            if ref:
                m["normalised_slope_per_yr"] = m["slope_J_per_yr"] / abs(ref)
            per[lab] = m
        dE = np.asarray(tables[b][col][:n], float) - np.asarray(tables[a][col][:n], float)
        out["energies"][col] = {a: per[a], b: per[b], "difference": {
            "slope_J_per_yr": per[b]["slope_J_per_yr"] - per[a]["slope_J_per_yr"],
            "slope_rel": _rel(per[b]["slope_J_per_yr"], per[a]["slope_J_per_yr"]),
            "se_slope_J_per_yr": _hyp(per[b]["se_slope_J_per_yr"], per[a]["se_slope_J_per_yr"]),
            **{f"series_{k}_J": v for k, v in difference_stats(dE).items()}}}
    for col in ("libration_rad", "separation_m", "a_m", "e"):
        d = np.asarray(tables[b][col][:n], float) - np.asarray(tables[a][col][:n], float)
        out["differences"][col] = difference_stats(d)
    return out


def _rel(x: float, ref: float) -> float:
    return (x - ref) / abs(ref) if ref not in (0.0,) and math.isfinite(ref) else math.nan


def _hyp(x: float, y: float) -> float:
    return math.hypot(x, y) if math.isfinite(x) and math.isfinite(y) else math.nan


# --------------------------------------------------------------------------------------------
# Thresholds and verdict
# --------------------------------------------------------------------------------------------


def load_thresholds(path: str | Path | None = None) -> dict:
    """Read the comparison thresholds: the ``[compare]`` table of the versioned thresholds file
    (default: the packaged fidelity/thresholds.toml, shared with the fidelity-check catalogue).

    The table has its own ``version`` and ``[compare.checks.<name>]`` entries; each must have
    ``metric``, ``unit`` and a non-empty ``reason``. A file given by ``path`` may hold either that
    layout or a bare ``version`` + ``[checks.*]`` layout.
    """
    from fidelity.checks.core import read_thresholds_file  # the one reader of the thresholds file

    doc, src = read_thresholds_file(path)
    doc = dict(doc.get("compare", doc))
    if "version" not in doc or "checks" not in doc:
        raise ValueError(f"{src}: thresholds need 'version' and [compare.checks.*] tables")
    for name, c in doc["checks"].items():
        for k in ("metric", "unit", "reason"):
            if not c.get(k):
                raise ValueError(f"{src}: [compare.checks.{name}] lacks '{k}'")
    doc["path"] = src
    return doc


def _get(d: Mapping, dotted: str):
    for part in dotted.split("."):
        d = d[part]
    return d


def _tumble_deg(metrics: Mapping) -> float:
    """Largest first-year max |roll| or |pitch| [deg] of either model (tumbling indicator)."""
    ang = metrics["angles"]
    return max(float(ang[th][m]["first_year_max_deg"]) for th in ("theta1", "theta2") for m in metrics["models"])


def verdict(metrics: Mapping, thresholds: Mapping) -> dict:
    """Apply every ``[checks.*]`` threshold to ``metrics`` (from :func:`compare_metrics`).

    A check compares the second model's metric with the first's: ``value`` = |b - a|; it passes when
    ``value <= max(rel * |a|, abs, sigma * se)`` (each term only if given; ``se`` = the combined
    standard error of the two fits, from ``se_metric``). It is *not assessed* (``passed = None``)
    when the run is shorter than ``min_years``, when the check has ``max_tumble_deg`` and either
    model's secondary tumbles beyond it (first-year max |θ1| or |θ2|), or when the metric is not
    finite. The overall verdict is
    "pass" if every assessed check passes and at least one was assessed, "fail" if any fails,
    otherwise "not assessed".
    """
    a, b = metrics["models"]
    results = []
    for name, c in thresholds["checks"].items():
        group, key = c["metric"].split(":", 1)  # e.g. "angles.theta3:first_year_max_deg"
        src = _get(metrics, group)
        try:
            va, vb = float(_get(src[a], key)), float(_get(src[b], key))
        except (KeyError, TypeError):
            raise ValueError(f"threshold {name}: unknown metric {c['metric']!r}") from None
        value = abs(vb - va)
        limits = {}
        if "rel" in c:
            limits["rel"] = float(c["rel"]) * abs(va)
        if "abs" in c:
            limits["abs"] = float(c["abs"])
        se = math.nan
        if "sigma" in c and "se_metric" in c:
            ga, gb = _get(src[a], c["se_metric"]), _get(src[b], c["se_metric"])
            se = _hyp(float(ga), float(gb))
            if math.isfinite(se):
                limits["sigma"] = float(c["sigma"]) * se
        limit = max(limits.values()) if limits else math.nan
        reason_na = None
        if metrics["duration_yr"] < float(c.get("min_years", 0.0)):
            reason_na = f"run of {metrics['duration_yr']:.3g} yr is shorter than min_years = {c['min_years']}"
        elif "max_tumble_deg" in c and _tumble_deg(metrics) > float(c["max_tumble_deg"]):
            reason_na = (f"the secondary tumbles (first-year max |roll|, |pitch| = {_tumble_deg(metrics):.3g} deg > "
                         f"max_tumble_deg = {c['max_tumble_deg']}): in this chaotic regime the short-term damping "
                         "is not a systematic quantity that two models can be expected to share (Meyer+23 §6.3)")
        elif not (math.isfinite(value) and math.isfinite(limit)):
            reason_na = "metric not finite"
        passed = None if reason_na else bool(value <= limit)
        results.append({"name": name, "metric": c["metric"], "unit": c["unit"], a: va, b: vb, "value": value,
                        "limit": limit, "limits": limits, "combined_se": se, "passed": passed,
                        "not_assessed_reason": reason_na, "reason": " ".join(str(c["reason"]).split())})
    assessed = [r for r in results if r["passed"] is not None]
    overall = ("fail" if any(r["passed"] is False for r in assessed) else
               "pass" if assessed else "not assessed")
    return {"overall": overall, "thresholds_version": thresholds["version"],
            "thresholds_file": thresholds.get("path"), "checks": results}
