"""Study ``hera-constraint``: what Hera's measurements say about Q_B/k_B — the inverse of hera-forecast.

Input: ``--observations FILE`` (TOML or CSV, :func:`load_observations`) and a finished ``hera-forecast``
study (``--forecast DIR``, default ``OUT/hera-forecast``). Output: the posterior over log10(Q_B/k_B)
(and the nuisance inputs), its credible intervals and a plot, and a detectability curve — the measurement
precision (and survey length) needed to tell Q_B/k_B = 10², 10³, 10⁴, 10⁵ apart.

Scheme (documented; no sampling library needed — the forecast already *is* a sample of the prior):

1. The dissipative forecast members are independent draws θ_i from the prior (log-uniform Q_B/k_B and
   Q_A/k_A, the measured Δv, shape, densities, NPA on/off, hera_forecast module docstring).
2. Each member predicts every observable at every observation epoch t_k: the libration amplitude (max
   libration angle over [t_k, t_k + 14 d]), mean e, mean stroboscopic period, max |roll|, |pitch| (from
   its 7-day bins; :func:`predict`).
3. Importance weights = likelihood (the proposal *is* the prior): ``w_i = Π_k N(y_k; ŷ_ik, σ_k²)``
   (Gaussian measurement errors) × ``Π 1[max(|roll|,|pitch|)_ik <= bound_k]`` (bounds).
4. Posterior density of x = log10 Q_B/k_B on a grid: the weighted Gaussian kernel density of the x_i
   with bandwidth h (default :data:`KDE_H` = 0.1 dex), reflected at the prior's edges; credible
   intervals are equal-tailed, from its cumulative. Nuisance inputs: weighted quantiles.
5. Ensemble resolution: the effective sample size ESS = (Σw)²/Σw² must reach :data:`MIN_ESS`; when
   the stated errors are finer than the ensemble resolves (few members within σ of the data), the
   errors are inflated by the smallest λ = 1.25^j that restores it (an adaptive ABC tolerance). The
   posterior is then conservative (wider, never narrower than the data justify); λ is reported, and a
   detectability result at λ > 1 means "at least this well with a larger ensemble".

Calibration (tests/test_hera_constraint.py): injections drawn from the prior, observed with noise and
inverted with the same :func:`posterior` must have their true x inside the p-credible interval at rate p
within the binomial tolerance; run there on an analytic damping-law surrogate (fast), and here
(``calibration`` in the summary) leave-one-out on the real ensemble.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fidelity.config import ConfigError
from fidelity.epoch import seconds_between
from fidelity.units import DAY_S, HOUR_S

from ._common import StudyOptions, finish_study, fmt, pyplot, save_figure, write_json

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

NAME = "hera-constraint"
#: Kernel bandwidth of the posterior density [dex]: well below the decade spacing the study must
#: resolve (10^2 ... 10^5), and above the ~0.02 dex mean spacing of 256 members over 5 decades.
KDE_H = 0.1
#: Below this effective sample size the posterior rests on too few members (flagged).
MIN_ESS = 10.0
GRID = np.linspace(1.0, 6.0, 501)
LEVELS = (0.68, 0.9, 0.95)
OBS_FIELDS = ("epoch", "libration_deg", "libration_sigma_deg", "e", "e_sigma", "period_h", "period_sigma_s",
              "rollpitch_max_deg")
NUISANCE = ("qk_A", "dv_t_m_s", "tilt_deg", "a_over_b", "a_over_c", "rho_A", "rho_B", "mean_radius_m", "npa")


# --------------------------------------------------------------------------------------------
# Observations
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Observation:
    """One observation epoch (UTC) with optional measured values (None: not measured).

    libration_deg ± libration_sigma_deg : libration amplitude (max over 14 days from the epoch) [deg];
    e ± e_sigma; period_h ± period_sigma_s : orbit period [h] and its error [s];
    rollpitch_max_deg : upper bound on max |roll|, |pitch| over the window [deg] (planar secondary).
    """

    epoch: str
    libration_deg: float | None = None
    libration_sigma_deg: float | None = None
    e: float | None = None
    e_sigma: float | None = None
    period_h: float | None = None
    period_sigma_s: float | None = None
    rollpitch_max_deg: float | None = None


def _obs_from_mapping(d: dict, where: str) -> Observation:
    unknown = set(d) - set(OBS_FIELDS)
    if unknown:
        raise ConfigError(where, f"unknown field(s) {sorted(unknown)} (known: {', '.join(OBS_FIELDS)})")
    if "epoch" not in d or d["epoch"] in (None, ""):
        raise ConfigError(f"{where}.epoch", "every observation needs an epoch (ISO 8601 UTC)")
    kw = {"epoch": str(d["epoch"])}
    for k in OBS_FIELDS[1:]:
        v = d.get(k)
        if v is None or v == "":
            continue
        try:
            kw[k] = float(v)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}.{k}", f"expected a number, got {v!r}") from None
        if not math.isfinite(kw[k]):
            raise ConfigError(f"{where}.{k}", f"must be finite, got {v!r}")
    for val, sig in (("libration_deg", "libration_sigma_deg"), ("e", "e_sigma"), ("period_h", "period_sigma_s")):
        if (val in kw) != (sig in kw):
            raise ConfigError(f"{where}.{sig}", f"'{val}' and '{sig}' go together")
        if sig in kw and not kw[sig] > 0:
            raise ConfigError(f"{where}.{sig}", f"must be > 0, got {kw[sig]}")
    if "rollpitch_max_deg" in kw and not kw["rollpitch_max_deg"] > 0:
        raise ConfigError(f"{where}.rollpitch_max_deg", "must be > 0")
    if len(kw) == 1:
        raise ConfigError(where, "an observation needs at least one measured value")
    return Observation(**kw)


def load_observations(path) -> list[Observation]:
    """Read observations from a TOML file (``[[observation]]`` tables) or a CSV file (one row per
    epoch, header = field names, empty cell = not measured). Raises ConfigError naming the entry."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("observations", f"file not found: '{path}'")
    if p.suffix.lower() == ".toml":
        try:
            doc = tomllib.loads(p.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("observations", f"{path}: invalid TOML: {exc}") from None
        extra = set(doc) - {"observation", "description"}
        if extra:
            raise ConfigError("observations", f"unknown top-level key(s) {sorted(extra)}; use [[observation]]")
        rows = doc.get("observation", [])
        obs = [_obs_from_mapping(dict(r), f"observation[{i}]") for i, r in enumerate(rows)]
    elif p.suffix.lower() == ".csv":
        with open(p, newline="", encoding="utf-8") as fh:
            obs = [_obs_from_mapping({k.strip(): (v.strip() if isinstance(v, str) else v) for k, v in r.items()},
                                     f"row {i + 2}") for i, r in enumerate(csv.DictReader(fh))]
    else:
        raise ConfigError("observations", f"expected a .toml or .csv file, got '{p.name}'")
    if not obs:
        raise ConfigError("observations", f"{path}: no observations")
    return obs


# --------------------------------------------------------------------------------------------
# Forward predictions and the posterior
# --------------------------------------------------------------------------------------------


def predict(rec: dict, t_s: float) -> dict:
    """A forecast member's observables for the 14-day window from ``t_s`` [s after the impact]."""
    from .hera_forecast import AMP_WINDOW_DAYS, window_value

    a, b = t_s, t_s + AMP_WINDOW_DAYS * DAY_S
    return {"libration_deg": math.degrees(window_value(rec, "lib_max", a, b)),
            "e": window_value(rec, "e_mean", a, b, "mean"),
            "period_h": window_value(rec, "period_s", a, b, "mean") / HOUR_S,
            "rollpitch_deg": math.degrees(max(window_value(rec, "roll_max", a, b),
                                              window_value(rec, "pitch_max", a, b)))}


@dataclass
class Data:
    """Observed values as arrays over the K observation slots of one kind.

    ``values``/``sigmas`` per kind (``libration_deg``, ``e``, ``period_h``; sigma in the value's unit),
    ``bounds``: rollpitch upper bounds [deg]; ``slots``: index of the epoch of each entry.
    """

    values: dict = field(default_factory=dict)
    sigmas: dict = field(default_factory=dict)
    slots: dict = field(default_factory=dict)
    bounds: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound_slots: np.ndarray = field(default_factory=lambda: np.zeros(0, int))


def data_from_observations(obs: list[Observation]) -> Data:
    d = Data()
    for kind, sig, scale in (("libration_deg", "libration_sigma_deg", 1.0), ("e", "e_sigma", 1.0),
                             ("period_h", "period_sigma_s", 1.0 / 3600.0)):
        idx = [k for k, o in enumerate(obs) if getattr(o, kind) is not None]
        if idx:
            d.values[kind] = np.array([getattr(obs[k], kind) for k in idx])
            d.sigmas[kind] = np.array([getattr(obs[k], sig) * scale for k in idx])
            d.slots[kind] = np.array(idx)
    bi = [k for k, o in enumerate(obs) if o.rollpitch_max_deg is not None]
    d.bounds = np.array([obs[k].rollpitch_max_deg for k in bi], float)
    d.bound_slots = np.array(bi, int)
    return d


def log_likelihood(pred: dict, data: Data, scale: float = 1.0) -> np.ndarray:
    """ln L_i of every member: Gaussian terms of the measured values (errors ``scale`` × σ) plus the
    roll/pitch bounds.

    ``pred[kind]``: (M, K) predictions at the K observation epochs. Members whose prediction is NaN for
    a measured quantity (e.g. no period in a bin) get ln L = -inf.
    """
    M = next(iter(pred.values())).shape[0]
    ll = np.zeros(M)
    for kind, v in data.values.items():
        P = pred[kind][:, data.slots[kind]]
        s = data.sigmas[kind] * scale
        r = (P - v[None, :]) / s[None, :]
        ll += -0.5 * np.sum(r * r, axis=1)
    if data.bounds.size:
        rp = pred["rollpitch_deg"][:, data.bound_slots]
        ll[np.any(~(rp <= data.bounds[None, :]), axis=1)] = -np.inf
    ll[~np.isfinite(ll)] = -np.inf
    return ll


def _weights(ll: np.ndarray) -> np.ndarray:
    if not np.any(np.isfinite(ll)):
        return np.zeros_like(ll)
    w = np.exp(ll - np.max(ll[np.isfinite(ll)]))
    w[~np.isfinite(w)] = 0.0
    return w / w.sum()


def _ess(w: np.ndarray) -> float:
    return float(1.0 / np.sum(w * w)) if w.sum() > 0 else 0.0


def kde_reflected(x: np.ndarray, w: np.ndarray, grid: np.ndarray, h: float) -> np.ndarray:
    """Weighted Gaussian kernel density of ``x`` (weights ``w``, bandwidth ``h``) on the uniform
    ``grid``, reflected at the grid's ends (which must be the prior's bounds). Linear binning onto the
    grid (spacing <= h/10: binning error < 1 % of the kernel width) and one convolution."""
    dg = float(grid[1] - grid[0])
    n = grid.size
    pad = int(math.ceil(5 * h / dg))
    ext = np.zeros(n + 2 * pad)
    u = (np.clip(x, grid[0], grid[-1]) - grid[0]) / dg + pad
    i0 = np.floor(u).astype(int)
    f = u - i0
    np.add.at(ext, i0, w * (1 - f))
    np.add.at(ext, np.minimum(i0 + 1, ext.size - 1), w * f)
    k = np.exp(-0.5 * (np.arange(-pad, pad + 1) * dg / h) ** 2)
    conv = np.convolve(ext, k, mode="same")
    dens = conv[pad:pad + n].copy()
    # mass that spilled beyond an end comes back mirrored (reflection at the prior's bounds)
    # (density at lo + m dg, m >= 0, gains the unreflected density at lo - m dg; the same at hi)
    m = np.arange(0, min(pad, n - 1) + 1)
    dens[m] += conv[pad - m]
    dens[n - 1 - m] += conv[pad + n - 1 + m]
    area = np.trapezoid(dens, grid)
    return dens / area if area > 0 else dens


def posterior(x: np.ndarray, pred: dict, data: Data, grid: np.ndarray = GRID, h: float = KDE_H,
              levels=LEVELS, min_ess: float = MIN_ESS) -> dict:
    """Posterior of x (= log10 Q_B/k_B) from prior draws ``x`` with predictions ``pred`` and data.

    Importance weights w_i ∝ L_i; when the ensemble is too sparse for the stated precision (ESS <
    ``min_ess``) the errors are inflated by the smallest factor λ = 1.25^j that restores the ESS (an
    adaptive ABC tolerance: the posterior becomes conservative, never over-confident; λ is reported).
    Density: :func:`kde_reflected` on ``grid`` (= the prior's range); equal-tailed credible intervals at
    ``levels``. Returns ``density``, ``cdf``, ``median``, ``intervals`` {level: (lo, hi)}, ``ess``,
    ``inflation`` (λ), ``weights``.
    """
    x = np.asarray(x, float)
    lam = 1.0
    w = _weights(log_likelihood(pred, data, lam))
    while _ess(w) < min(min_ess, 0.5 * x.size) and lam < 1e4 and w.sum() > 0:
        lam *= 1.25
        w = _weights(log_likelihood(pred, data, lam))
    ess = _ess(w)
    dens = kde_reflected(x, w, grid, h) if ess > 0 else np.zeros_like(grid)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(grid))])
    if cdf[-1] > 0:
        cdf /= cdf[-1]

    def q(p):
        return float(np.interp(p, cdf, grid)) if cdf[-1] > 0 else math.nan

    ints = {lv: (q(0.5 - lv / 2), q(0.5 + lv / 2)) for lv in levels}
    return {"grid": grid, "density": dens, "cdf": cdf, "median": q(0.5), "intervals": ints, "ess": ess,
            "inflation": lam, "weights": w}


def weighted_quantiles(v, w, qs=(0.16, 0.5, 0.84)):
    v, w = np.asarray(v, float), np.asarray(w, float)
    o = np.argsort(v)
    c = np.cumsum(w[o])
    if c[-1] <= 0:
        return [math.nan] * len(qs)
    c /= c[-1]
    return [float(np.interp(q, c, v[o])) for q in qs]


# --------------------------------------------------------------------------------------------
# Ensemble I/O
# --------------------------------------------------------------------------------------------


def load_ensemble(forecast_dir: Path):
    """Dissipative, completed members of a hera-forecast study: (params list, records list, meta)."""
    from comparisons.sweep import load_sweep

    fj = Path(forecast_dir) / "forecast.json"
    if not fj.is_file():
        raise ConfigError("forecast", f"no hera-forecast results in '{forecast_dir}' (forecast.json missing); "
                          "run `fidelity study hera-forecast` first or give --forecast DIR")
    import json

    meta = json.loads(fj.read_text())
    sw = load_sweep(Path(forecast_dir) / "sweep")
    params, recs = [], []
    for r in sw.records:
        if r.status == "done" and r.result.get("status") == "completed" and not r.params["control"]:
            params.append(r.params)
            recs.append(r.result)
    if len(params) < 20:
        raise ConfigError("forecast", f"only {len(params)} usable dissipative members in '{forecast_dir}'; "
                          "need at least 20")
    return params, recs, meta


def predictions(recs: list[dict], times_s: list[float]) -> dict:
    """(M, K) arrays of every observable at the K epochs."""
    out = {k: np.full((len(recs), len(times_s)), np.nan) for k in ("libration_deg", "e", "period_h", "rollpitch_deg")}
    for i, rec in enumerate(recs):
        for k, t in enumerate(times_s):
            for name, v in predict(rec, t).items():
                out[name][i, k] = v
    return out


# --------------------------------------------------------------------------------------------
# Detectability and leave-one-out calibration on the real ensemble
# --------------------------------------------------------------------------------------------


SIGMAS_DEG = (0.003, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0)
SURVEY_LENGTHS_D = (0.0, 30.0, 91.0, 182.0)
TARGETS = (2, 3, 4, 5)


#: Amplitude at arrival below which a member counts as damped [deg]: its relative amplitude change
#: is undefined (0/0), and a measured, clearly non-zero amplitude excludes it anyway.
RATE_MIN_AMP_DEG = 0.5


def _rate(A1, A2):
    """Relative amplitude change over the survey, (A(arrival) − A(arrival + L)) / A(arrival)."""
    A1 = np.asarray(A1, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(A1 > RATE_MIN_AMP_DEG, (A1 - np.asarray(A2, float)) / A1, np.nan)


#: Bayes factor for "told apart" (Jeffreys' "strong evidence").
BF_STRONG = 10.0


def detectability(x, pred_by_len: dict, rng, sigmas=SIGMAS_DEG, targets=TARGETS, near: float = 0.25,
                  repeats: int = 4, tumble_deg: float = 10.0) -> dict:
    """Fraction of injections from members with |x_j − k| < ``near`` for which the data tell
    Q_B/k_B = 10^k from both 10^(k−1) and 10^(k+1): Bayes factors p(k)/p(k∓1) >= :data:`BF_STRONG`
    (with the flat prior in x, the ratio of posterior densities is the ratio of marginal likelihoods),
    per σ and survey length L (leave-one-out: the injected member is removed from the ensemble). Also
    the median width of the 68 % credible interval [dex].

    Observable: L = 0 — the libration amplitude at arrival, error σ; L > 0 — the relative amplitude
    change over the survey, c = (A_1 − A_2)/A_1 from two amplitudes each with error σ
    (σ_c = σ sqrt(1/A_1² + A_2²/A_1⁴)): a damping rate, nearly free of the initial amplitude that the
    nuisance inputs set, and one-dimensional, so the 256-member ensemble resolves it (the joint
    two-amplitude likelihood needs far more members at small σ). Both with a roll/pitch bound of
    ``tumble_deg`` (Hera sees whether Dimorphos tumbles); planar injected members only, and for L > 0
    members librating at arrival (A_1 > :data:`RATE_MIN_AMP_DEG`).
    """
    out = {}
    for L, pred in pred_by_len.items():
        lib = pred["libration_deg"]
        rp = pred["rollpitch_deg"]
        planar = np.all(rp <= tumble_deg, axis=1) & np.all(np.isfinite(lib), axis=1)
        if L == 0:
            P = {"obs": lib[:, :1], "rollpitch_deg": rp}
        else:
            P = {"obs": _rate(lib[:, 0], lib[:, 1])[:, None], "rollpitch_deg": rp}
            planar &= lib[:, 0] > RATE_MIN_AMP_DEG
        for k in targets:
            js = np.flatnonzero((np.abs(x - k) < near) & planar)
            for s in sigmas:
                hits, n, widths = 0, 0, []
                for j in js:
                    keep = np.ones(x.size, bool)
                    keep[j] = False
                    for _ in range(repeats):
                        a_obs = lib[j] + rng.normal(0, s, lib.shape[1])
                        if L == 0:
                            v, sig = a_obs[:1], np.array([s])
                        else:
                            A1, A2 = max(a_obs[0], 1e-9), a_obs[1]
                            v = np.array([(A1 - A2) / A1])
                            sig = np.array([s * math.sqrt(1 / A1**2 + A2**2 / A1**4)])
                        d = Data(values={"obs": v}, sigmas={"obs": sig}, slots={"obs": np.array([0])},
                                 bounds=np.full(rp.shape[1], tumble_deg), bound_slots=np.arange(rp.shape[1]))
                        po = posterior(x[keep], {kk: vv[keep] for kk, vv in P.items()}, d)
                        n += 1
                        if po["ess"] <= 0:
                            continue
                        dk = [float(np.interp(g, po["grid"], po["density"])) for g in (k - 1, k, k + 1)]
                        tiny = 1e-300
                        hits += int(dk[1] >= BF_STRONG * max(dk[0], tiny) and dk[1] >= BF_STRONG * max(dk[2], tiny))
                        a, b = po["intervals"][0.68]
                        widths.append(b - a)
                out[f"L{L:g}_k{k}_s{s:g}"] = {"L_days": L, "k": k, "sigma_deg": s, "n": n,
                                              "fraction": hits / n if n else math.nan,
                                              "width68_median_dex": float(np.median(widths)) if widths else math.nan}
    return out


def loo_calibration(x, pred, rng, sigma_deg: float = 1.0, levels=(0.68, 0.9), tumble_deg: float = 10.0) -> dict:
    """Leave-one-out coverage on the real ensemble: every planar member in turn is the truth (observed
    at the epochs of ``pred`` with noise ``sigma_deg``); the fraction of its x inside each interval."""
    lib, rp = pred["libration_deg"], pred["rollpitch_deg"]
    planar = np.all(rp <= tumble_deg, axis=1) & np.all(np.isfinite(lib), axis=1)
    js = np.flatnonzero(planar)
    cover = {lv: 0 for lv in levels}
    for j in js:
        keep = np.ones(x.size, bool)
        keep[j] = False
        d = Data(values={"libration_deg": lib[j] + rng.normal(0, sigma_deg, lib.shape[1])},
                 sigmas={"libration_deg": np.full(lib.shape[1], sigma_deg)},
                 slots={"libration_deg": np.arange(lib.shape[1])},
                 bounds=np.full(lib.shape[1], tumble_deg), bound_slots=np.arange(lib.shape[1]))
        po = posterior(x[keep], {k: v[keep] for k, v in pred.items()}, d)
        for lv in levels:
            a, b = po["intervals"][lv]
            cover[lv] += int(a <= x[j] <= b)
    n = js.size
    return {"n": int(n), "sigma_deg": sigma_deg,
            "coverage": {str(lv): cover[lv] / n if n else math.nan for lv in levels},
            "binomial_3sigma": {str(lv): 3 * math.sqrt(lv * (1 - lv) / n) if n else math.nan for lv in levels}}


# --------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------


def plot_posterior(po: dict, x, params, d: Path, obs_name: str) -> str:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    ax.plot(po["grid"], po["density"], color="C0", lw=2, label="posterior")
    ax.axhline(1.0 / 5.0, color="0.5", ls="--", lw=1, label="prior (log-uniform 10–10⁶)")
    for lv, c in zip(LEVELS, ("C1", "C2", "C3")):
        a, b = po["intervals"][lv]
        ax.axvspan(a, b, color=c, alpha=0.12, label=f"{int(lv * 100)} %: 10^{a:.2f} – 10^{b:.2f}")
    ax.axvline(po["median"], color="k", lw=1)
    ax.set_xlabel("log10 Q_B/k_B")
    ax.set_ylabel("density")
    ax.set_title(f"posterior from {obs_name} (ESS {po['ess']:.1f})", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax = axes[1]
    qa = np.log10([p["qk_A"] for p in params])
    w = po["weights"]
    sc = ax.scatter(x, qa, c=w / max(w.max(), 1e-300), s=10, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="normalised weight")
    ax.set_xlabel("log10 Q_B/k_B")
    ax.set_ylabel("log10 Q_A/k_A (nuisance)")
    ax.set_title("members weighted by the likelihood", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p = d / "hera_posterior.png"
    save_figure(fig, p, dpi=120)
    return str(p)


def plot_detectability(det: dict, d: Path) -> str:
    """Top: fraction of injections told apart from 10^(k±1); bottom: median 68 % interval width."""
    plt = pyplot()
    fig, axes = plt.subplots(2, len(TARGETS), figsize=(13, 6.5), sharey="row", sharex=True)
    for c, k in enumerate(TARGETS):
        for i, L in enumerate(SURVEY_LENGTHS_D):
            pts = sorted((v["sigma_deg"], v["fraction"], v["width68_median_dex"], v["n"]) for v in det.values()
                         if v["k"] == k and v["L_days"] == L and v["n"] > 0)
            if not pts:
                continue
            s, f, wd, n = zip(*pts)
            lab = "amplitude at arrival" if L == 0 else f"amplitude change over {L:g} d"
            axes[0, c].plot(s, f, marker="o", color=f"C{i}", label=f"{lab} (n={n[0]})")
            axes[1, c].plot(s, wd, marker="o", color=f"C{i}")
        axes[0, c].axhline(0.9, color="k", lw=0.6, ls=":")
        axes[1, c].axhline(1.0, color="k", lw=0.6, ls=":")
        axes[0, c].set_title(f"Q_B/k_B = 10^{k}", fontsize=9)
        axes[1, c].set_xlabel("libration amplitude error σ [deg]")
        if axes[0, c].get_legend_handles_labels()[0]:
            axes[0, c].legend(fontsize=6)
        for r in (0, 1):
            axes[r, c].set_xscale("log")
            axes[r, c].grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel("fraction told apart from 10^(k±1)\n(Bayes factors >= 10)")
    axes[1, 0].set_ylabel("median width of the 68 %\ncredible interval [dex]")
    fig.suptitle("Detectability of Q_B/k_B with Hera (256-member forecast, leave-one-out injections)", fontsize=10)
    fig.tight_layout()
    p = d / "hera_detectability.png"
    save_figure(fig, p, dpi=120)
    return str(p)


# --------------------------------------------------------------------------------------------
# Study entry
# --------------------------------------------------------------------------------------------


def run(opts: StudyOptions) -> dict:
    ex = dict(opts.extra)
    if "observations" not in ex:
        raise ConfigError("observations", "hera-constraint needs --observations FILE (.toml or .csv)")
    obs = load_observations(ex["observations"])
    fdir = Path(ex.get("forecast", Path(opts.out) / "hera-forecast"))
    params, recs, meta = load_ensemble(fdir)
    epoch = meta["epoch_utc"]
    try:
        times = [seconds_between(epoch, o.epoch) for o in obs]
    except ValueError as exc:
        raise ConfigError("observations.epoch", str(exc)) from None
    t_max = float(recs[0]["bins"]["edges_s"][-1])
    for o, t in zip(obs, times):
        if not 0.0 <= t <= t_max - 1.0:
            raise ConfigError("observations.epoch", f"epoch {o.epoch} lies outside the forecast "
                              f"({epoch} + {t_max / DAY_S:.1f} days)")
    d = opts.study_dir(NAME)
    x = np.log10([p["qk_B"] for p in params])
    pred = predictions(recs, times)
    data = data_from_observations(obs)
    po = posterior(x, pred, data)
    w = po["weights"]
    nuis = {}
    for k in NUISANCE:
        v = np.array([float(p[k]) for p in params])
        if k == "qk_A":
            v = np.log10(v)
        nuis["log10_qk_A" if k == "qk_A" else k] = weighted_quantiles(v, w) if w.sum() > 0 else [math.nan] * 3
    files = [plot_posterior(po, x, params, d, Path(ex["observations"]).name)]
    # detectability: observations of the libration amplitude at arrival (+ L)
    rng = np.random.default_rng(int(ex.get("seed", 13)))
    t_arr = seconds_between(epoch, meta["arrival_utc"])
    survey_s = float(meta["survey_days"]) * DAY_S
    from .hera_forecast import AMP_WINDOW_DAYS

    pred_by_len = {}
    for L in SURVEY_LENGTHS_D:
        tt = [t_arr] if L == 0 else [t_arr, min(t_arr + L * DAY_S, t_arr + survey_s - AMP_WINDOW_DAYS * DAY_S)]
        pred_by_len[L] = predictions(recs, tt)
    det = detectability(x, pred_by_len, rng)
    files.append(plot_detectability(det, d))
    cal = loo_calibration(x, pred_by_len[182.0], rng)
    needed = {}
    for k in TARGETS:
        for L in SURVEY_LENGTHS_D:
            ok = sorted(v["sigma_deg"] for v in det.values() if v["k"] == k and v["L_days"] == L
                        and v["fraction"] >= 0.9)
            needed[f"1e{k}_L{L:g}"] = max(ok) if ok else None
    summary = {"study": NAME, "observations": [o.__dict__ for o in obs], "forecast_dir": str(fdir),
               "members": len(params), "kde_h_dex": KDE_H, "ess": po["ess"], "ess_ok": po["ess"] >= MIN_ESS,
               "log10_qk_B_median": po["median"],
               "log10_qk_B_intervals": {str(k): list(v) for k, v in po["intervals"].items()},
               "nuisance_16_50_84": nuis, "detectability": det, "sigma_needed_deg": needed,
               "loo_calibration": cal}
    files.append(str(write_json(d / "constraint.json", summary)))
    rows = []
    for k in TARGETS:
        rows.append(f"| 10^{k} | " + " | ".join(fmt(needed[f'1e{k}_L{L:g}'], '.3g') if needed[f'1e{k}_L{L:g}']
                                                   else "not reached" for L in SURVEY_LENGTHS_D) + " |")
    i68, i90 = po["intervals"][0.68], po["intervals"][0.9]
    md = f"""# Study hera-constraint — Q_B/k_B from Hera's observations

Observations `{ex['observations']}` ({len(obs)} epochs); forecast `{fdir}` ({len(params)} dissipative members).

Posterior of log10 Q_B/k_B: median {po['median']:.2f}; 68 % [{i68[0]:.2f}, {i68[1]:.2f}]; 90 % [{i90[0]:.2f}, {i90[1]:.2f}];
ESS {po['ess']:.1f}{'' if po['ess'] >= MIN_ESS else f' (< {MIN_ESS:g}: too few members carry the posterior; run a larger forecast)'}.
Kernel bandwidth {KDE_H} dex. Nuisance (16/50/84 %): log10 Q_A/k_A {', '.join(fmt(v, '.2f') for v in nuis['log10_qk_A'])}.

Detectability: largest libration-amplitude error σ [deg] (of {', '.join(str(s) for s in SIGMAS_DEG)}) at which ≥ 90 % of
injections tell Q_B/k_B = 10^k from both 10^(k±1) (Bayes factors >= 10; observable: the amplitude at arrival,
or its relative change over a survey of L days):

| Q_B/k_B | arrival only | + 30 d | + 91 d | + 182 d |
|---|---|---|---|---|
{chr(10).join(rows)}

Leave-one-out calibration on this ensemble (σ = {cal['sigma_deg']}°, {cal['n']} planar members): coverage
{', '.join(f'{k}: {v:.3f} (± {cal["binomial_3sigma"][k]:.3f} at 3σ)' for k, v in cal['coverage'].items())}.

Figures: `hera_posterior.png`, `hera_detectability.png`; data: `constraint.json`.
"""
    return finish_study(d, md, files, ok=True, summary=summary)
