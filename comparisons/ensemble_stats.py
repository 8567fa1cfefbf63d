"""Statistics and divergence of an ensemble (:mod:`comparisons.ensemble`, whose docstring gives the
method): bootstrap intervals of medians and of their difference, the two-sample test, attitude and
phase-space separations, the Lyapunov fit. Plain numpy/scipy on arrays; no runs, no files."""

from __future__ import annotations

import math

import numpy as np

#: Upper end of the exponential (linear-regime) phase of the separation [rad].
D_HI_RAD = 0.1
#: Fraction (in ln) of the way from delta to D_HI_RAD at which the fit window starts.
LO_FRACTION = 0.3
#: Log-log slope above which the divergence is faster than any polynomial (regular) growth.
P_CRIT = 2.0
#: Bootstrap resamples.
N_BOOT = 10000


# --------------------------------------------------------------------------------------------
# Statistics
# --------------------------------------------------------------------------------------------


def _as_sample(x, name: str) -> np.ndarray:
    x = np.asarray(x, float).reshape(-1)
    if x.size < 1 or not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: need a non-empty sample of finite values, got {x!r}")
    return x


def bootstrap_median(x, *, n_boot: int = N_BOOT, rng=None, level: float = 0.95) -> dict:
    """Median of ``x`` and its percentile-bootstrap interval.

    ``n_boot`` resamples of size n with replacement; the interval is the ``(1-level)/2`` and
    ``(1+level)/2`` quantiles of the resampled medians (Efron & Tibshirani 1993, §13.3).

    Returns ``{"median", "ci95": [lo, hi], "se" (std of the bootstrap medians), "n", "values"}``.
    """
    x = _as_sample(x, "bootstrap_median")
    rng = np.random.default_rng(rng)
    bm = np.median(x[rng.integers(0, x.size, size=(int(n_boot), x.size))], axis=1)
    q = (1.0 - level) / 2.0
    lo, hi = np.quantile(bm, [q, 1.0 - q])
    return {"median": float(np.median(x)), "ci95": [float(lo), float(hi)], "se": float(np.std(bm, ddof=1)),
            "n": int(x.size), "values": [float(v) for v in x]}


def bootstrap_diff_medians(xa, xb, *, n_boot: int = N_BOOT, rng=None, level: float = 0.95) -> dict:
    """``median(xb) - median(xa)`` with its percentile-bootstrap interval and standard error (the
    two samples resampled independently, each with replacement at its own size)."""
    xa = _as_sample(xa, "bootstrap_diff_medians (first sample)")
    xb = _as_sample(xb, "bootstrap_diff_medians (second sample)")
    rng = np.random.default_rng(rng)
    ma = np.median(xa[rng.integers(0, xa.size, size=(int(n_boot), xa.size))], axis=1)
    mb = np.median(xb[rng.integers(0, xb.size, size=(int(n_boot), xb.size))], axis=1)
    d = mb - ma
    q = (1.0 - level) / 2.0
    lo, hi = np.quantile(d, [q, 1.0 - q])
    return {"diff": float(np.median(xb) - np.median(xa)), "ci95": [float(lo), float(hi)],
            "se": float(np.std(d, ddof=1))}


def two_sample_test(xa, xb) -> dict:
    """Two-sided Mann–Whitney U test of ``xa`` vs ``xb`` (scipy.stats.mannwhitneyu, method "auto":
    exact without ties for small samples). Two identical constant samples give p = 1."""
    from scipy import stats

    xa = _as_sample(xa, "two_sample_test (first sample)")
    xb = _as_sample(xb, "two_sample_test (second sample)")
    if np.all(xa == xa[0]) and np.all(xb == xa[0]):
        return {"test": "mann-whitney-u two-sided", "statistic": float(xa.size * xb.size / 2.0), "p_value": 1.0}
    r = stats.mannwhitneyu(xb, xa, alternative="two-sided", method="auto")
    return {"test": "mann-whitney-u two-sided", "statistic": float(r.statistic), "p_value": float(r.pvalue)}


# --------------------------------------------------------------------------------------------
# Divergence and Lyapunov time
# --------------------------------------------------------------------------------------------


def attitude_angle(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Rotation angle [rad] between attitudes q0 and q1 ((n, 4) scalar-first unit quaternions,
    body -> N): the angle of ``q0* (x) q1``, ``2 atan2(|vec|, |w|)`` (accurate for small angles,
    in [0, pi])."""
    q0 = np.asarray(q0, float).reshape(-1, 4)
    q1 = np.asarray(q1, float).reshape(-1, 4)
    w0, v0 = q0[:, 0], q0[:, 1:]
    w1, v1 = q1[:, 0], q1[:, 1:]
    # conj(q0) (x) q1 = (w0 w1 + v0.v1, w0 v1 - w1 v0 - v0 x v1)
    w = w0 * w1 + np.sum(v0 * v1, axis=1)
    v = w0[:, None] * v1 - w1[:, None] * v0 - np.cross(v0, v1)
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=1), np.abs(w))


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) v for rows (unit q): v + 2 w (u x v) + 2 u x (u x v)."""
    w, u = q[:, :1], q[:, 1:]
    uv = np.cross(u, v)
    return v + 2.0 * w * uv + 2.0 * np.cross(u, uv)


def phase_separation(qB0, wB0, qB1, wB1, rate_scale_rad_s: float) -> np.ndarray:
    """Separation [rad] of two secondary states (module docstring): attitude angle and the
    difference of the inertial spin vectors ``R(q) w_B`` over ``rate_scale_rad_s`` (the synchronous
    rate n), combined in quadrature. ``qB*``: (n, 4); ``wB*``: (n, 3) body-frame rates [rad/s]."""
    qB0, qB1 = np.asarray(qB0, float).reshape(-1, 4), np.asarray(qB1, float).reshape(-1, 4)
    dw = _rotate(qB1, np.asarray(wB1, float).reshape(-1, 3)) - _rotate(qB0, np.asarray(wB0, float).reshape(-1, 3))
    return np.hypot(attitude_angle(qB0, qB1), np.linalg.norm(dw, axis=1) / float(rate_scale_rad_s))


def lyapunov_fit(t, d, *, d0: float | None = None, d_hi: float = D_HI_RAD, lo_fraction: float = LO_FRACTION,
                 p_crit: float = P_CRIT) -> dict:
    """Largest Lyapunov exponent from the divergence of nearby trajectories (module docstring).

    Parameters
    ----------
    t : (n,) times [s], increasing, t[0] = 0 (the perturbation time).
    d : (K, n) separations of K perturbed trajectories from a reference (any consistent unit).
    d0 : initial separation (default: median of d[:, 0]).
    d_hi : separation at the end of the exponential (linear-regime) phase.
    lo_fraction : the fit starts once ln d has covered this fraction of ln(d_hi / d0).
    p_crit : minimum log-log slope for the growth to count as exponential.

    Returns
    -------
    dict: ``status`` ("exponential" | "polynomial" | "not-detected" | "too-few-points"),
    ``lambda_per_s`` and its standard error (spread of the per-member slopes / sqrt(K)),
    ``lyapunov_time_s`` (1/lambda, None unless exponential), ``window_s`` [t_lo, t_hi],
    ``loglog_slope`` p, ``horizon_s`` (first time the median separation reaches d_hi, None if never),
    ``lower_bound_s`` (when not detected: T_L >= T / ln(max d / d0) for pure exponential growth),
    ``d0``, ``d_hi``, ``n_members``, ``n_points``.
    """
    t = np.asarray(t, float).reshape(-1)
    d = np.atleast_2d(np.asarray(d, float))
    if d.shape[1] != t.size:
        raise ValueError(f"lyapunov_fit: d has {d.shape[1]} columns for {t.size} times")
    if t.size < 3 or not np.all(np.diff(t) > 0):
        raise ValueError("lyapunov_fit: need >= 3 increasing times")
    with np.errstate(divide="ignore", invalid="ignore"):
        L = np.median(np.log(np.where(d > 0, d, np.nan)), axis=0)
    ok = np.isfinite(L)
    ln0 = math.log(d0) if d0 is not None else float(L[0])
    lnhi = math.log(d_hi)
    out = {"d0": math.exp(ln0), "d_hi": d_hi, "n_members": int(d.shape[0]), "lambda_per_s": None,
           "se_lambda_per_s": None, "lyapunov_time_s": None, "window_s": None, "loglog_slope": None,
           "horizon_s": None, "lower_bound_s": None, "n_points": 0, "method":
           f"OLS of median ln d vs t from ln d0 + {lo_fraction:g} ln(d_hi/d0) to d_hi = {d_hi:g}"}
    if not lnhi > ln0:
        raise ValueError(f"lyapunov_fit: d_hi = {d_hi} must exceed the initial separation {math.exp(ln0)}")
    reach = np.flatnonzero(ok & (L >= lnhi))
    if reach.size:
        out["horizon_s"] = float(t[reach[0]])
    lnlo = ln0 + lo_fraction * (lnhi - ln0)
    start = np.flatnonzero(ok & (L >= lnlo))
    if start.size == 0:
        growth = float(np.nanmax(L) - ln0) if np.any(ok) else 0.0
        out["status"] = "not-detected"
        out["lower_bound_s"] = float(t[-1] / growth) if growth > 0 else None
        out["reason"] = (f"the median separation grew by {math.exp(max(growth, 0.0)):.3g}x in {t[-1]:.4g} s, "
                         f"less than to the start of the fit window ({math.exp(lnlo - ln0):.3g}x)")
        return out
    i0 = int(start[0])
    i1 = int(reach[0]) if reach.size and reach[0] > i0 else t.size - 1
    sel = np.arange(i0, i1 + 1)
    sel = sel[ok[sel]]
    out["n_points"] = int(sel.size)
    if sel.size < 5:
        out["status"] = "too-few-points"
        out["reason"] = f"only {sel.size} samples in the exponential window (need 5)"
        return out
    ts, Ls = t[sel], L[sel]
    lam, _ = np.polyfit(ts, Ls, 1)
    per = []
    for k in range(d.shape[0]):
        with np.errstate(divide="ignore", invalid="ignore"):
            lk = np.log(d[k, sel])
        m = np.isfinite(lk)
        if m.sum() >= 5:
            per.append(np.polyfit(ts[m], lk[m], 1)[0])
    se = float(np.std(per, ddof=1) / math.sqrt(len(per))) if len(per) > 1 else None
    out["window_s"] = [float(ts[0]), float(ts[-1])]
    out["lambda_per_s"] = float(lam)
    out["se_lambda_per_s"] = se
    out["per_member_lambda_per_s"] = [float(v) for v in per]
    pos = ts > 0
    p = float(np.polyfit(np.log(ts[pos]), Ls[pos], 1)[0]) if pos.sum() >= 5 else math.nan
    out["loglog_slope"] = p
    if lam > 0 and math.isfinite(p) and p > p_crit:
        out["status"] = "exponential"
        out["lyapunov_time_s"] = float(1.0 / lam)
        if not reach.size:
            out["note"] = "the separation had not reached d_hi by the end of the run (fit up to the end)"
    else:
        out["status"] = "polynomial"
        out["reason"] = (f"the separation grows like t^{p:.3g} (log-log slope <= {p_crit:g}): regular, "
                         "not exponential divergence")
    return out


def libration_attitude_angle(R_a, V_a, q_a, R_b, V_b, q_b) -> np.ndarray:
    """Rotation angle [rad] between two secondaries' attitudes, each taken relative to its own
    synchronous frame O (note §E.6; mutual_potential.kernels.frames.synchronous_frame): the angle of
    ``(O_a R(q_a))^T (O_b R(q_b))``. This is what the libration (Euler) angles compare, free of
    their gimbal singularity and of the drift of the orbital phase between two runs whose mean
    motions differ. Rows: R [m], V [m/s] (N), q (scalar-first, body -> N)."""
    from mutual_potential.kernels.frames import quat_to_dcm, synchronous_frame

    R_a, V_a, q_a, R_b, V_b, q_b = (np.ascontiguousarray(np.asarray(x, float)) for x in (R_a, V_a, q_a, R_b, V_b, q_b))
    out = np.empty(R_a.shape[0])
    for i in range(out.size):
        Ma = synchronous_frame(R_a[i], V_a[i], 1.0) @ quat_to_dcm(q_a[i])
        Mb = synchronous_frame(R_b[i], V_b[i], 1.0) @ quat_to_dcm(q_b[i])
        c = 0.5 * (np.trace(Ma.T @ Mb) - 1.0)
        out[i] = math.acos(min(1.0, max(-1.0, c)))
    return out
