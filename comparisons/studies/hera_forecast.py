"""Study ``hera-forecast``: what Hera will find — a Monte Carlo from DART's impact to Hera's survey.

Meyer+23 §1, §6 and conclusions: the window between DART's impact (2022-09-26) and Hera's rendezvous
decides how much libration, eccentricity and excess energy dissipation removes before Hera arrives,
and whether Hera can measure the damping. Each member is the built-in ``didymos-post-dart`` scenario
(measured values, ../shared/docs/post-dart.md) with the uncertain inputs drawn from the priors below,
integrated from the impact through the arrival epoch (default :data:`HERA_ARRIVAL`) and a survey
window (default :data:`SURVEY_DAYS`), and reduced to 7-day bins aligned on the arrival epoch.

Priors (one draw per member, :func:`draw_members`; seed ``--seed``):

=========================  ==================================================================================
input                      prior (source)
=========================  ==================================================================================
along-track Δv             normal, −2.63 ± 0.06 mm/s (Naidu et al. 2024; Cheng et al. 2023: −2.70 ± 0.10)
orbit tilt by the impact   uniform 0–1° with random sign, as an orbit-normal Δv = v_orb tan(tilt) ("boulder
                           ejecta may have tilted the orbit by up to ~1°", Richardson et al. 2024)
Dimorphos a/b, a/c         uniform 1.2–1.4 and 1.4–1.8 (a/b ≈ 1.3, a/c ≈ 1.6, Raducan et al. 2024; the
                           ± 0.1 / ± 0.2 ranges are our reading of "≈", documented, not a stated σ)
Dimorphos mean radius      normal 75.5 ± 2.5 m (D_eq = 151 ± 5 m, Daly et al. 2023)
densities                  normal 2600 ± 140 (Didymos), 1540 ± 220 kg/m³ (Dimorphos) (Makadia et al. 2026),
                           truncated at ± 3 σ
Didymos shape (oblate)     equatorial / polar radius normal 394 ± 11 / 290 ± 16 m (Naidu et al. 2024)
Q_B/k_B, Q_A/k_A           log-uniform 10–10⁶ each (no observational constraint; the issue's wide prior)
NPA damping                on or off with probability ½ (note §C: the rate model is a substitute)
=========================  ==================================================================================

plus :data:`CONTROL_FRACTION` of the members (at least :data:`MIN_CONTROL`) drawn the same way with all
dissipation off (the "without dissipation" band). The pre-impact orbit of every member is solved from the
pre-impact period 11.921473 h with its own masses (``run.fit_separation``).

Observables per member and bin (:class:`EpochBins`): max libration angle (arccos(x_B · r̂), note §E.7), max
|roll|, |pitch| (1-2-3 Euler angles in the synchronous frame, note §E.6), mean and max osculating e, mean
excess energy E_exc = |E_B − E_min| (Meyer+23 §6.1), and the stroboscopic orbit period over the whole
revolutions inside the bin (note §E.4). "At arrival" = the 14 days from the arrival epoch (two bins),
"at survey end" = the last 14 days of the survey. A member *tumbles* when max(|roll|, |pitch|) over the
window exceeds :data:`TUMBLE_DEG`; its libration angle is then not a libration amplitude (it is reported,
and flagged).

Primary: ``--primary oblate`` (default) uses the post-DART oblate spheroid, ``--primary radar`` the radar
mesh (Naidu et al. 2020). The simple model sees only the primary's mass; the oblate spheroid's mass with
the measured density reproduces the measured period change (README "After DART"), the radar mesh's
(larger volume) does not, hence the default.

Runs through :func:`comparisons.sweep.run_sweep` (process pool ``--workers``, Dask ``--scheduler``),
stores each member as it finishes, resumes on rerun, shows a progress line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fidelity.config import ConfigError, load_scenario
from fidelity.epoch import decimal_year, parse_epoch, seconds_between, to_utc
from fidelity.units import DAY_S, DEG, HOUR_S, YEAR_S

from ._common import StudyOptions, finish_study, fmt, pyplot, run_points, save_figure, stream_run, write_json

NAME = "hera-forecast"
SCENARIO = "didymos-post-dart"
#: Hera's planned arrival: ESA's operations pages give October–December 2026 (../shared/docs/post-dart.md);
#: the default is the middle of that window.
HERA_ARRIVAL = "2026-11-15T00:00:00Z"
#: About six months of proximity operations (post-dart.md).
SURVEY_DAYS = 182.6
BIN_DAYS = 7.0
#: Length of the window over which an amplitude "at an epoch" is taken [days]: two bins, longer than the
#: ~2-day beat of forced and free libration and the 11.4-h orbit, short against the damping times.
AMP_WINDOW_DAYS = 14.0
DEFAULT_MEMBERS = 256
DEFAULT_SEED = 2022
CONTROL_FRACTION = 0.125
MIN_CONTROL = 8
QK_RANGE = (1.0e1, 1.0e6)
#: Tumbling flag: max(|roll|, |pitch|) above this [deg] (the shape-grid study's criterion: planar librators
#: stay at the orbit tilt, ≤ 1°, tumblers reach tens of degrees).
TUMBLE_DEG = 10.0
#: Window of the early check against the measured post-impact period and e [days after the impact]
#: (the 7-day bins overlapping it: the first ~3 weeks).
EARLY_DAYS = 21.0
#: Measured post-impact values the members are checked against (post-dart.md).
MEASURED = {"P_pre_h": 11.921473, "dP_min": -33.25, "dP_min_sigma": 0.025, "dP_immediate_min": -32.7,
            "dP_immediate_sigma_min": 16.0 / 60.0, "e_post": 0.028, "e_post_3sigma": 0.016}
#: Integrator tolerance of the members (rtol = atol, DESIGN.md). The scenario's 3e-13 is set for 200-yr
#: energy control; over 4.6 yr the observables (libration amplitude to 0.01 deg, period to 0.1 s) are
#: converged at 1e-10 (checked against 3e-13 on members of each kind, README "After DART"), at ~half the steps.
FORECAST_RTOL = 1e-10
#: Excess energies below this [J] are the numerical floor of a fully damped member (E_exc of a
#: 20-deg libration is ~1e5 J); their relative change is not plotted.
EXCESS_FLOOR_J = 1.0
BIN_COLUMNS = ("lib_max", "roll_max", "pitch_max", "e_mean", "e_max", "excess_mean", "period_s")


# --------------------------------------------------------------------------------------------
# Ensemble
# --------------------------------------------------------------------------------------------


def _trunc_normal(rng, mu, sigma, n, k=3.0):
    x = rng.normal(mu, sigma, n)
    bad = np.abs(x - mu) > k * sigma
    while bad.any():
        x[bad] = rng.normal(mu, sigma, int(bad.sum()))
        bad = np.abs(x - mu) > k * sigma
    return x


def draw_members(n: int, seed: int = DEFAULT_SEED, n_control: int | None = None) -> list[dict]:
    """The ensemble's inputs (plain JSON dicts), ``n`` dissipative members then the control members.

    Deterministic for a given ``(n, seed)``. Keys: ``member``, ``control`` (bool), ``dv_t_m_s``,
    ``tilt_deg`` (signed), ``a_over_b``, ``a_over_c``, ``mean_radius_m``, ``rho_A``, ``rho_B``,
    ``a_eq_m``, ``c_pol_m``, ``qk_B``, ``qk_A``, ``npa``.
    """
    if n < 1:
        raise ConfigError("members", f"need at least 1 member, got {n}")
    nc = max(MIN_CONTROL, int(round(CONTROL_FRACTION * n))) if n_control is None else int(n_control)
    rng = np.random.default_rng(seed)
    N = n + nc
    lo, hi = np.log10(QK_RANGE[0]), np.log10(QK_RANGE[1])
    cols = {
        "dv_t_m_s": _trunc_normal(rng, -2.63e-3, 0.06e-3, N),
        "tilt_deg": rng.uniform(0.0, 1.0, N) * rng.choice([-1.0, 1.0], N),
        "a_over_b": rng.uniform(1.2, 1.4, N),
        "a_over_c": rng.uniform(1.4, 1.8, N),
        "mean_radius_m": _trunc_normal(rng, 75.5, 2.5, N),
        "rho_A": _trunc_normal(rng, 2600.0, 140.0, N),
        "rho_B": _trunc_normal(rng, 1540.0, 220.0, N),
        "a_eq_m": _trunc_normal(rng, 394.0, 11.0, N),
        "c_pol_m": _trunc_normal(rng, 290.0, 16.0, N),
        "qk_B": 10.0 ** rng.uniform(lo, hi, N),
        "qk_A": 10.0 ** rng.uniform(lo, hi, N),
        "npa": rng.uniform(0.0, 1.0, N) < 0.5,
    }
    out = []
    for i in range(N):
        d = {k: (bool(v[i]) if k == "npa" else float(round(float(v[i]), 12))) for k, v in cols.items()}
        d["a_over_c"] = max(d["a_over_c"], d["a_over_b"])  # b/c >= 1
        d["member"] = i
        d["control"] = i >= n
        out.append(d)
    return out


def member_scenario(m: dict, days: float, primary: str = "oblate", cadence_s: float | None = None,
                    overrides: dict | None = None, rtol: float | None = FORECAST_RTOL):
    """The ``didymos-post-dart`` scenario of member ``m`` (see :func:`draw_members`), ``days`` long.

    The orbit-normal Δv of the tilt is ``v_pre tan(tilt)`` with ``v_pre`` the member's pre-impact
    orbital speed (its own solved separation), so the scenario is built twice (cheap: no integration).
    """
    from fidelity.setup import build_setup

    ov = {"run.days": float(days),
          "secondary.axis_ratios": [m["a_over_b"], m["a_over_c"] / m["a_over_b"]],
          "secondary.mean_radius_m": m["mean_radius_m"],
          "secondary.density_kg_m3": m["rho_B"], "primary.density_kg_m3": m["rho_A"],
          "dissipation.qk_secondary": m["qk_B"], "dissipation.qk_primary": m["qk_A"],
          "dissipation.npa": bool(m["npa"]) and not m["control"],
          "dissipation.tides": not m["control"],
          "impact.delta_v_rth_m_s": [0.0, m["dv_t_m_s"], 0.0]}
    if primary == "oblate":
        ov["primary.shape"] = "ellipsoid"
        ov["primary.semiaxes_m"] = [m["a_eq_m"], m["a_eq_m"], m["c_pol_m"]]
    elif primary != "radar":
        raise ConfigError("primary", f"unknown primary '{primary}' (oblate or radar)")
    if cadence_s is not None:
        ov["run.output_cadence_s"] = float(cadence_s)
    if rtol is not None:
        ov["integrator.rtol"] = ov["integrator.atol"] = float(rtol)
    if overrides:
        ov.update(overrides)
    sc = load_scenario(SCENARIO).with_overrides(ov)
    setup, _ = build_setup(sc, "simple")
    from mutual_potential.state import V

    v_pre = float(np.linalg.norm(setup.y_pre_impact[V]))
    dv_h = v_pre * math.tan(m["tilt_deg"] * DEG)
    return sc.with_overrides({"impact.delta_v_rth_m_s": [0.0, m["dv_t_m_s"], dv_h]})


# --------------------------------------------------------------------------------------------
# Reducer
# --------------------------------------------------------------------------------------------


def fold_half_turn(angle_rad):
    """``min(|a|, pi - |a|)``: an angle of the secondary's attitude modulo the half-turn symmetry of an
    ellipsoid (a rotation by pi about a principal axis maps it onto itself and leaves its gravity and
    inertia unchanged), so a secondary that settles long-axis-away (libration pi) or upside down
    (roll pi) is synchronous, not tumbling or librating by 180 deg. Input in [-pi, pi]."""
    a = np.abs(np.asarray(angle_rad, float))
    return np.minimum(a, np.pi - a)


class EpochBins:
    """Per-bin observables on fixed bin edges [s] (the bins of the forecast).

    For each bin: max libration angle, max |roll|, max |pitch| [rad] (each folded by
    :func:`fold_half_turn`), mean and max e, mean excess energy
    [J], and the stroboscopic orbit period [s] over the whole revolutions inside the bin
    (fidelity.setup.stroboscopic_period; NaN when the bin holds < 2 revolutions). Samples of the bin in
    progress are buffered (one bin: ~1000 samples at the 600-s cadence), all others reduced at once.
    """

    def __init__(self, edges: np.ndarray):
        self.edges = np.asarray(edges, float)
        n = self.edges.size - 1
        self.out = {c: np.full(n, np.nan) for c in BIN_COLUMNS}
        self.count = np.zeros(n, dtype=np.int64)
        self._buf: list[dict] = []
        self._cur = -1

    def _flush(self) -> None:
        if self._cur < 0 or not self._buf:
            self._buf = []
            return
        cat = {k: np.concatenate([b[k] for b in self._buf]) for k in self._buf[0]}
        j = self._cur
        self.count[j] = cat["t_s"].size
        o = self.out
        o["lib_max"][j] = np.max(fold_half_turn(cat["libration_rad"]))
        o["roll_max"][j] = np.max(fold_half_turn(cat["roll_rad"]))
        o["pitch_max"][j] = np.max(fold_half_turn(cat["pitch_rad"]))
        o["e_mean"][j] = np.mean(cat["e"])
        o["e_max"][j] = np.max(cat["e"])
        o["excess_mean"][j] = np.mean(cat["energy_excess_J"])
        if cat["t_s"].size > 3:
            from fidelity.setup import stroboscopic_period

            Rm = np.column_stack([cat["rx_m"], cat["ry_m"], cat["rz_m"]])
            Vm = np.column_stack([cat["vx_m_s"], cat["vy_m_s"], cat["vz_m_s"]])
            try:
                sp = stroboscopic_period(cat["t_s"], Rm, Vm, last_only=True)
                if sp.crossing_times[-1] - sp.crossing_times[0] >= 1.5 * sp.mean:  # >= 2 revolutions
                    o["period_s"][j] = sp.mean
            except ValueError:
                pass
        self._buf = []

    KEEP = ("t_s", "libration_rad", "roll_rad", "pitch_rad", "e", "energy_excess_J", "rx_m", "ry_m", "rz_m",
            "vx_m_s", "vy_m_s", "vz_m_s")

    def add(self, table) -> None:
        t = np.asarray(table["t_s"])
        inside = np.flatnonzero((t >= self.edges[0]) & (t <= self.edges[-1]))  # samples outside: ignored
        if inside.size == 0:
            return
        lo, hi = int(inside[0]), int(inside[-1]) + 1  # samples are time-ordered
        t = t[lo:hi]
        # bin j = [edges[j], edges[j+1]); the end time itself belongs to the last bin
        idx = np.minimum(np.searchsorted(self.edges, t, side="right") - 1, self.edges.size - 2)
        starts = np.flatnonzero(np.r_[True, idx[1:] != idx[:-1]])
        ends = np.r_[starts[1:], t.size]
        for s, e in zip(starts, ends):
            j = int(idx[s])
            if j != self._cur:
                self._flush()
                self._cur = j
            self._buf.append({k: np.asarray(table[k])[lo + s:lo + e] for k in self.KEEP})

    def finish(self) -> dict:
        self._flush()
        return {"edges_s": self.edges.tolist(), "count": self.count.tolist(),
                **{c: self.out[c].tolist() for c in BIN_COLUMNS}}


def bin_edges(t_arrival_s: float, t_end_s: float, bin_s: float = BIN_DAYS * DAY_S) -> np.ndarray:
    """Bin edges [s] from 0 to ``t_end_s`` with an edge at the arrival epoch (7-day bins; the first
    bin after the impact is shorter)."""
    k0 = int(math.floor(t_arrival_s / bin_s))
    first = t_arrival_s - k0 * bin_s
    back = [0.0] + ([first] if first > 1.0 else []) + [first + i * bin_s for i in range(1, k0 + 1)]
    fwd = []
    t = t_arrival_s + bin_s
    while t < t_end_s - 1.0:
        fwd.append(t)
        t += bin_s
    edges = np.array(sorted(set(round(x, 6) for x in back + fwd)) + [t_end_s])
    return edges


def forecast_member(point: dict) -> dict:
    """Sweep point function: one member integrated from the impact to the end of the survey.

    ``point``: the member's inputs (:func:`draw_members`) plus ``arrival_s``, ``survey_s``, ``primary``,
    ``cadence_s``, ``overrides``. Returns the member's bins (:class:`EpochBins`), the run status and
    wall time. A failed integration is returned
    with the bins reached so far.
    """
    t_arr, t_sur = float(point["arrival_s"]), float(point["survey_s"])
    T = t_arr + t_sur
    sc = member_scenario(point, T / DAY_S, point.get("primary", "oblate"), point.get("cadence_s"),
                         point.get("overrides"), point.get("rtol", FORECAST_RTOL))
    bins = EpochBins(bin_edges(t_arr, T))
    res = stream_run(sc, "simple", (bins,))
    b = bins.finish()
    setup = res.setup
    return {"status": res.status, "message": res.message, "t_end_s": res.t_end_s, "wall_s": res.wall_s,
            "counters": res.counters, "bins": b,
            "separation_m": setup.separation_m, "M_A_kg": setup.system.primary.mass,
            "M_B_kg": setup.system.secondary.mass, "e0": res.initial["e"],
            "dv_rth_m_s": [float(x) for x in setup.impact.dv_rth]}


# --------------------------------------------------------------------------------------------
# Analysis
# --------------------------------------------------------------------------------------------


def window_value(rec: dict, col: str, t0: float, t1: float, how: str = "max") -> float:
    """Reduce bin column ``col`` over the bins that overlap [t0, t1] [s] (max, mean or min)."""
    e = np.asarray(rec["bins"]["edges_s"])
    v = np.asarray(rec["bins"][col], float)
    m = (e[1:] > t0 + 1.0) & (e[:-1] < t1 - 1.0)
    v = v[m]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan
    return float({"max": np.max, "mean": np.mean, "min": np.min}[how](v))


def member_metrics(rec: dict, t_arr: float, t_end: float) -> dict:
    """The member's observables at arrival and at the end of the survey (see the module docstring)."""
    W = AMP_WINDOW_DAYS * DAY_S
    out = {}
    for tag, (a, b) in {"arrival": (t_arr, t_arr + W), "end": (t_end - W, t_end)}.items():
        out[f"lib_{tag}_deg"] = math.degrees(window_value(rec, "lib_max", a, b))
        out[f"rollpitch_{tag}_deg"] = math.degrees(max(window_value(rec, "roll_max", a, b),
                                                       window_value(rec, "pitch_max", a, b)))
        out[f"e_{tag}"] = window_value(rec, "e_mean", a, b, "mean")
        out[f"P_{tag}_h"] = window_value(rec, "period_s", a, b, "mean") / HOUR_S
        out[f"excess_{tag}_J"] = window_value(rec, "excess_mean", a, b, "mean")
    rp_all = max(np.nanmax(np.asarray(rec["bins"]["roll_max"], float)),
                 np.nanmax(np.asarray(rec["bins"]["pitch_max"], float)))
    out["rollpitch_max_deg"] = math.degrees(float(rp_all))
    out["tumbling_arrival"] = out["rollpitch_arrival_deg"] > TUMBLE_DEG
    # early check: the bins overlapping the first EARLY_DAYS after the impact
    out["dP_early_min"] = (window_value(rec, "period_s", 0.0, EARLY_DAYS * DAY_S, "mean") / HOUR_S
                           - MEASURED["P_pre_h"]) * 60.0
    out["e_early"] = window_value(rec, "e_mean", 0.0, EARLY_DAYS * DAY_S, "mean")
    return out


def collect(sweep, t_arr: float, t_end: float) -> list[dict]:
    """Done members with their inputs and metrics (one flat dict each)."""
    rows = []
    for r in sweep.records:
        if r.status != "done" or r.result.get("status") != "completed":
            continue
        row = {k: v for k, v in r.params.items() if k not in ("overrides",)}
        row.update(member_metrics(r.result, t_arr, t_end))
        row["wall_s"] = r.result["wall_s"]
        row["bins"] = r.result["bins"]
        rows.append(row)
    return rows


def _pct(x, q):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return [float(v) for v in np.percentile(x, q)] if x.size else [math.nan] * len(q)


def headline(rows: list[dict], decades=(2, 3, 4, 5, 6), half_width: float = 0.5) -> dict:
    """Libration amplitude (and e, tumbling fraction) at arrival for Q_B/k_B near 10^k: members with
    |log10 Q_B/k_B − k| <= ``half_width`` (clipped at the prior's edge); median and 16/84 percentiles."""
    out = {}
    diss = [r for r in rows if not r["control"]]
    for k in decades:
        sel = [r for r in diss if abs(math.log10(r["qk_B"]) - k) <= half_width]
        pl = [r for r in sel if not r["tumbling_arrival"]]
        lib = _pct([r["lib_arrival_deg"] for r in pl], [50, 16, 84, 2.5, 97.5])
        out[f"1e{k}"] = {"n": len(sel), "n_planar": len(pl),
                         "tumbling_fraction": (len(sel) - len(pl)) / len(sel) if sel else math.nan,
                         "lib_arrival_deg_median": lib[0], "lib_arrival_deg_16_84": lib[1:3],
                         "lib_arrival_deg_2.5_97.5": lib[3:5],
                         "e_arrival_median": _pct([r["e_arrival"] for r in pl], [50])[0],
                         "lib_change_survey_deg_median": _pct([r["lib_end_deg"] - r["lib_arrival_deg"] for r in pl],
                                                              [50])[0]}
    ctrl = [r for r in rows if r["control"] and not r["tumbling_arrival"]]
    lib = _pct([r["lib_arrival_deg"] for r in ctrl], [50, 16, 84])
    out["no_dissipation"] = {"n": len([r for r in rows if r["control"]]), "n_planar": len(ctrl),
                             "lib_arrival_deg_median": lib[0], "lib_arrival_deg_16_84": lib[1:3]}
    return out


# --------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------


def _binned_bands(x, y, edges):
    mid, med, p16, p84, p2, p97 = [], [], [], [], [], []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (x >= a) & (x < b) & np.isfinite(y)
        if np.count_nonzero(m) < 3:
            continue
        q = np.percentile(y[m], [50, 16, 84, 2.5, 97.5])
        mid.append(0.5 * (a + b))
        med.append(q[0]); p16.append(q[1]); p84.append(q[2]); p2.append(q[3]); p97.append(q[4])
    return [np.array(v) for v in (mid, med, p16, p84, p2, p97)]


def plot_key(rows, d: Path, arrival: str) -> str:
    """Libration amplitude at arrival vs Q_B/k_B, with bands, and the no-dissipation band."""
    plt = pyplot()
    diss = [r for r in rows if not r["control"]]
    ctrl = [r for r in rows if r["control"]]
    x = np.log10([r["qk_B"] for r in diss])
    y = np.array([r["lib_arrival_deg"] for r in diss])
    tum = np.array([r["tumbling_arrival"] for r in diss], bool)
    fig, ax = plt.subplots(figsize=(8, 5))
    mid, med, p16, p84, p2, p97 = _binned_bands(x[~tum], y[~tum], np.linspace(1, 6, 11))
    if mid.size:
        ax.fill_between(10 ** mid, p2, p97, color="C0", alpha=0.15, label="with dissipation: 2.5–97.5 %")
        ax.fill_between(10 ** mid, p16, p84, color="C0", alpha=0.35, label="with dissipation: 16–84 %")
        ax.plot(10 ** mid, med, color="C0", lw=2, label="with dissipation: median")
    ax.scatter(10 ** x[~tum], y[~tum], s=8, color="C0", alpha=0.6, lw=0)
    if tum.any():
        ax.scatter(10 ** x[tum], np.minimum(y[tum], 90), s=14, marker="x", color="C3",
                   label=f"tumbling at arrival ({tum.sum()} of {tum.size})")
    cy = np.array([r["lib_arrival_deg"] for r in ctrl if not r["tumbling_arrival"]])
    if cy.size:
        lo, md, hi = np.percentile(cy, [16, 50, 84])
        ax.axhspan(lo, hi, color="0.5", alpha=0.25, label=f"no dissipation: 16–84 % ({cy.size} members)")
        ax.axhline(md, color="0.3", ls="--", lw=1, label="no dissipation: median")
    ax.set_xscale("log")
    ax.set_xlabel("Q_B / k_B of Dimorphos")
    ax.set_ylabel("libration amplitude at arrival [deg]\n(max over the first 14 days)")
    ax.set_title(f"Dimorphos libration at Hera's arrival ({arrival[:10]}), post-DART Monte Carlo", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left")
    top = np.nanmax(np.r_[y[~tum], cy if cy.size else [0]]) if (~tum).any() else 10
    ax.set_ylim(0, 1.15 * top)
    p = d / "hera_libration_vs_qk.png"
    fig.tight_layout()
    save_figure(fig, p, dpi=130)
    return str(p)


def plot_distributions(rows, d: Path, arrival: str) -> str:
    """Histograms at arrival: libration amplitude, roll/pitch, e, period, excess energy."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(11, 6))
    diss = [r for r in rows if not r["control"]]
    ctrl = [r for r in rows if r["control"]]
    specs = [("lib_arrival_deg", "libration amplitude [deg]", False),
             ("rollpitch_arrival_deg", "max |roll|, |pitch| [deg]", True),
             ("e_arrival", "eccentricity", False),
             ("P_arrival_h", "orbit period [h]", False),
             ("excess_arrival_J", "excess energy E_exc [J]", True)]
    for ax, (k, lab, logx) in zip(axes.ravel(), specs):
        for grp, c, name in ((diss, "C0", "with dissipation"), (ctrl, "0.4", "no dissipation")):
            v = np.array([r[k] for r in grp], float)
            v = v[np.isfinite(v)]
            if logx:
                v = v[v > 0]
            if not v.size:
                continue
            bins = np.logspace(np.log10(v.min()), np.log10(v.max()) + 1e-9, 25) if logx else 25
            ax.hist(v, bins=bins, color=c, alpha=0.6, label=f"{name} ({v.size})")
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(lab)
        ax.set_ylabel("members")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if any(k == "rollpitch_arrival_deg" for k, _, _ in specs):
        axes.ravel()[1].axvline(TUMBLE_DEG, color="C3", ls="--", lw=1)
    ax = axes.ravel()[5]
    x = np.log10([r["qk_B"] for r in diss])
    ax.scatter(x, [r["e_arrival"] for r in diss], s=6, color="C0", alpha=0.6)
    ax.set_xlabel("log10 Q_B/k_B")
    ax.set_ylabel("e at arrival")
    ax.grid(alpha=0.3)
    ntum = sum(r["tumbling_arrival"] for r in rows)
    fig.suptitle(f"At Hera's arrival ({arrival[:10]}): {len(rows)} members, tumbling fraction "
                 f"{ntum / max(1, len(rows)):.2f} (max |roll|,|pitch| > {TUMBLE_DEG:g} deg)", fontsize=10)
    fig.tight_layout()
    p = d / "hera_arrival_distributions.png"
    save_figure(fig, p, dpi=120)
    return str(p)


def plot_survey_change(rows, d: Path, survey_days: float) -> str:
    """Change during the survey window vs Q_B/k_B: libration amplitude, e, period, excess energy."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True, constrained_layout=True)
    diss = [r for r in rows if not r["control"] and not r["tumbling_arrival"]]
    ctrl = [r for r in rows if r["control"] and not r["tumbling_arrival"]]
    x = np.log10([r["qk_B"] for r in diss])
    specs = [(lambda r: r["lib_end_deg"] - r["lib_arrival_deg"], "Δ libration amplitude [deg]"),
             (lambda r: r["e_end"] - r["e_arrival"], "Δ e"),
             (lambda r: (r["P_end_h"] - r["P_arrival_h"]) * 3600.0, "Δ period [s]"),
             (lambda r: (r["excess_end_J"] - r["excess_arrival_J"]) / r["excess_arrival_J"]
              if r["excess_arrival_J"] > EXCESS_FLOOR_J else math.nan,
              f"relative Δ E_exc (E_exc > {EXCESS_FLOOR_J:g} J)")]
    qa = np.log10([r["qk_A"] for r in diss])
    for ax, (f, lab) in zip(axes.ravel(), specs):
        y = np.array([f(r) for r in diss], float)
        sc = ax.scatter(10 ** x, y, s=8, c=qa, cmap="viridis", vmin=1, vmax=6, alpha=0.8,
                        label="with dissipation (colour: log10 Q_A/k_A)")
        mid, med, p16, p84, _, _ = _binned_bands(x, y, np.linspace(1, 6, 11))
        if mid.size:
            ax.fill_between(10 ** mid, p16, p84, color="C0", alpha=0.3)
            ax.plot(10 ** mid, med, color="C0")
        cy = np.array([f(r) for r in ctrl], float)
        cy = cy[np.isfinite(cy)]
        if cy.size:
            lo, hi = np.percentile(cy, [16, 84])
            ax.axhspan(lo, hi, color="0.5", alpha=0.3, label="no dissipation 16–84 %")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xscale("log")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=7)
    fig.colorbar(sc, ax=axes[:, 1], label="log10 Q_A/k_A", shrink=0.8)
    for ax in axes[1]:
        ax.set_xlabel("Q_B / k_B")
    fig.suptitle(f"Change during the {survey_days:g}-day survey (end − arrival, 14-day windows), planar members",
                 fontsize=10)
    p = d / "hera_survey_change.png"
    save_figure(fig, p, dpi=120)
    return str(p)


def plot_timeline(rows, d: Path, epoch: str, t_arr: float, t_end: float) -> str:
    """Libration envelope (bin max) against the calendar date, ensemble bands per Q_B/k_B decade."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(9, 5))
    e0 = parse_epoch(epoch)
    groups = [("Q_B/k_B 10–10²", 1, 2), ("10²–10³", 2, 3), ("10³–10⁴", 3, 4), ("10⁴–10⁵", 4, 5),
              ("10⁵–10⁶", 5, 6)]
    for i, (lab, lo, hi) in enumerate(groups + [("no dissipation", None, None)]):
        if lo is None:
            sel = [r for r in rows if r["control"]]
        else:
            sel = [r for r in rows if not r["control"] and lo <= math.log10(r["qk_B"]) < hi]
        sel = [r for r in sel if r["rollpitch_max_deg"] <= TUMBLE_DEG]
        if len(sel) < 3:
            continue
        edges = np.asarray(sel[0]["bins"]["edges_s"])
        full = np.diff(edges) > 0.5 * BIN_DAYS * DAY_S  # a short first/last bin has a biased max
        mids = (0.5 * (edges[:-1] + edges[1:]))[full]
        Y = np.array([np.degrees(np.asarray(r["bins"]["lib_max"], float))[full] for r in sel])
        med = np.nanmedian(Y, axis=0)
        lo_, hi_ = np.nanpercentile(Y, [16, 84], axis=0)
        yrs = np.array([decimal_year(to_utc(e0, t)) for t in mids])
        c = "0.3" if lo is None else f"C{i}"
        ax.fill_between(yrs, lo_, hi_, color=c, alpha=0.2)
        ax.plot(yrs, med, color=c, lw=1.5, ls="--" if lo is None else "-", label=f"{lab} ({len(sel)})")
    for t, lab in ((t_arr, "arrival"), (t_end, "survey end")):
        ax.axvline(decimal_year(to_utc(e0, t)), color="k", lw=0.8, ls=":")
        ax.text(decimal_year(to_utc(e0, t)), 0.5, lab + " ", fontsize=7, va="bottom", ha="right", rotation=90)
    ax.set_xlabel("year (UTC; t = 0 at DART's impact 2022-09-26)")
    ax.set_ylabel("libration envelope, max per 7-day bin [deg]")
    ax.set_title("Dimorphos libration from DART to Hera (planar members; median and 16–84 %)", fontsize=10)
    ax.grid(alpha=0.3)
    if ax.get_lines():
        ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    fig.subplots_adjust(left=0.07, right=0.98, top=0.93, bottom=0.22)
    p = d / "hera_libration_timeline.png"
    save_figure(fig, p, dpi=120)
    return str(p)


# --------------------------------------------------------------------------------------------
# Study entry
# --------------------------------------------------------------------------------------------


def make_points(opts: StudyOptions):
    ex = dict(opts.extra)
    n = int(ex.get("members", DEFAULT_MEMBERS))
    seed = int(ex.get("seed", DEFAULT_SEED))
    sc = load_scenario(SCENARIO)
    epoch = sc.run.epoch
    arrival = ex.get("arrival", HERA_ARRIVAL)
    try:
        t_arr = seconds_between(epoch, arrival)
    except ValueError as exc:
        raise ConfigError("arrival", str(exc)) from None
    if opts.years is not None:  # --years: arrival this many years after the impact
        t_arr = float(opts.years) * YEAR_S
    if not t_arr > AMP_WINDOW_DAYS * DAY_S:
        raise ConfigError("arrival", f"arrival must be > {AMP_WINDOW_DAYS:g} days after the impact ({epoch})")
    survey = float(ex.get("survey_days", SURVEY_DAYS))
    if not survey >= AMP_WINDOW_DAYS:
        raise ConfigError("survey_days", f"survey window must be >= {AMP_WINDOW_DAYS:g} days, got {survey}")
    primary = ex.get("primary", "oblate")
    if opts.model != "simple":
        raise ConfigError("model", "hera-forecast runs the simple model (the hifi cross-check is "
                          "comparisons.studies.hera_forecast.crosscheck / fidelity compare)")
    pts = []
    for m in draw_members(n, seed):
        p = dict(m)
        p.update({"arrival_s": round(t_arr, 3), "survey_s": round(survey * DAY_S, 3), "primary": primary,
                  "rtol": FORECAST_RTOL,
                  "cadence_s": opts.cadence_s, "overrides": dict(opts.overrides)})
        pts.append(p)
    return pts, epoch, t_arr, survey, seed, n, primary


def run(opts: StudyOptions) -> dict:
    import time

    t0 = time.monotonic()
    points, epoch, t_arr, survey, seed, n, primary = make_points(opts)
    d = opts.study_dir(NAME)
    sweep = run_points(points, forecast_member, d / "sweep", opts)
    t_end = t_arr + survey * DAY_S
    rows = collect(sweep, t_arr, t_end)
    arrival_iso = to_utc(epoch, t_arr).isoformat().replace("+00:00", "Z")
    files = []
    if rows:
        files += [plot_key(rows, d, arrival_iso), plot_distributions(rows, d, arrival_iso),
                  plot_survey_change(rows, d, survey), plot_timeline(rows, d, epoch, t_arr, t_end)]
    head = headline(rows)
    planar = [r for r in rows if not r["tumbling_arrival"]]
    dP = np.array([r["dP_early_min"] for r in rows])
    e_early = np.array([r["e_early"] for r in rows])
    summary = {
        "study": NAME, "epoch_utc": epoch, "arrival_utc": arrival_iso, "survey_days": survey,
        "members": n, "control_members": sum(p["control"] for p in points), "seed": seed, "primary": primary,
        "done": len(rows), "failed": sweep.n_failed, "pending": sweep.n_pending,
        "tumbling_fraction_arrival": (len(rows) - len(planar)) / len(rows) if rows else math.nan,
        "headline": head,
        "early_period_change_min_median_16_84": _pct(dP, [50, 16, 84]),
        "early_e_median_16_84": _pct(e_early, [50, 16, 84]),
        "measured": MEASURED,
        "member_wall_s_median": _pct([r["wall_s"] for r in rows], [50])[0],
        "member_wall_s_total": float(sum(r["wall_s"] for r in rows)),
        "study_wall_s": time.monotonic() - t0,
        "members_table": [{k: v for k, v in r.items() if k != "bins"} for r in rows],
    }
    files.append(str(write_json(d / "forecast.json", summary)))
    lines = []
    for k in (2, 3, 4, 5, 6):
        h = head.get(f"1e{k}", {})
        lines.append(f"| 10^{k} ± 0.5 dex | {h.get('n', 0)} | {fmt(h.get('tumbling_fraction'), '.2f')} | "
                     f"{fmt(h.get('lib_arrival_deg_median'), '.2f')} | "
                     f"{fmt((h.get('lib_arrival_deg_16_84') or [math.nan])[0], '.2f')}–"
                     f"{fmt((h.get('lib_arrival_deg_16_84') or [math.nan, math.nan])[1], '.2f')} | "
                     f"{fmt(h.get('e_arrival_median'), '.4f')} | {fmt(h.get('lib_change_survey_deg_median'), '+.3f')} |")
    nd = head["no_dissipation"]
    md = f"""# Study hera-forecast — Dimorphos at Hera's arrival

Scenario `{SCENARIO}` (measured post-DART values), primary `{primary}`, simple model; impact {epoch},
arrival {arrival_iso}, survey {survey:g} days; {n} members + {summary['control_members']} without
dissipation (seed {seed}); {len(rows)} done, {sweep.n_failed} failed, {sweep.n_pending} pending.
This invocation {summary['study_wall_s']:.0f} s wall (a resumed study only re-plots); members: median
{fmt(summary['member_wall_s_median'], '.3g')} s, total {summary['member_wall_s_total']:.0f} s of worker time.

| Q_B/k_B | members | tumbling fraction | libration at arrival, median [deg] | 16–84 % [deg] | e at arrival | Δ libration over survey [deg] |
|---|---|---|---|---|---|---|
{chr(10).join(lines)}
| no dissipation | {nd['n']} | | {fmt(nd['lib_arrival_deg_median'], '.2f')} | {fmt(nd['lib_arrival_deg_16_84'][0], '.2f')}–{fmt(nd['lib_arrival_deg_16_84'][1], '.2f')} | | |

Tumbling fraction at arrival (all members): {fmt(summary['tumbling_fraction_arrival'], '.3f')}.
Early check (bins of the first {EARLY_DAYS:g} days after the impact): period change {fmt(summary['early_period_change_min_median_16_84'][0], '.2f')} min
(16–84 %: {fmt(summary['early_period_change_min_median_16_84'][1], '.2f')} to {fmt(summary['early_period_change_min_median_16_84'][2], '.2f')});
measured −33.25 min ± 1.5 s (Naidu et al. 2024; −32.7 min ± 16 s at once). Mean e
{fmt(summary['early_e_median_16_84'][0], '.4f')} (measured 0.028 ± 0.016, 3σ, Scheirich et al. 2024).

Figures: `hera_libration_vs_qk.png` (key figure), `hera_arrival_distributions.png`, `hera_survey_change.png`,
`hera_libration_timeline.png`; data: `forecast.json` (per-member table), `sweep/` (per-member bins, resumable).
"""
    return finish_study(d, md, files, ok=sweep.complete and not sweep.interrupted, summary=summary)
