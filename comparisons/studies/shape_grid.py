"""Study ``shape-grid``: 5-year maps over the secondary's axis ratios (Meyer+23 §6 and Fig. 1).

For every (a/b, b/c) of an N x N grid (default 21 x 21, a/b in [1.05, 1.5], b/c in [1.0, 1.5] — the
range of the paper's Fig. 1, which the text does not state numerically; pass ``--set`` only for
scenario keys, the range is :data:`AB_RANGE` / :data:`BC_RANGE`), one beta = 3 run of ``--years``
(default 5) with the paper's Didymos system and nominal Q/k, reduced to the paper's metrics
(windows: W = 1 yr, or half the run when it is shorter than 2 yr; "first" = [0, W], "last" = [T - W, T]):

==========================  =========================================================================
metric                      definition (paper section)
==========================  =========================================================================
``lib_initial_rad``         max libration angle over the first window (§6.3, Fig. Lib_max; note §E.7)
``lib_change_rad``          max over the last window minus max over the first (§6.3, Fig. Lib_delta)
``excess_rel_change``       (mean E_exc last - mean E_exc first) / |mean E_exc first| (§6.1, Fig. EB_delta;
                            E_exc = |E_B - E_min|, note §E.9)
``free_rel_change``         the same for the free energy E_F = E_orb + E_B (§6.2, Fig. EF_delta). E_F < 0,
                            so the denominator is |mean|: positive = the free energy increases.
``e_initial``               max osculating e over the first window (§6.4, Fig. ecc_max)
``e_change``                max e over the last window minus max over the first (§6.4, Fig. ecc_delta)
``roll/pitch/yaw_amp_rad``  max |1-2-3 Euler angle| over the whole run (Fig. 1, beta = 3; note §E.6)
==========================  =========================================================================

The tumbling outline drawn on every map is the contour max(|roll|, |pitch|) = :data:`TUMBLE_DEG` (our
choice; like the paper's dashed line it is not a formal boundary).

Points run through :func:`comparisons.sweep.run_sweep` (process pool, or Dask with ``--scheduler``);
each point function builds its scenario from plain parameters (:func:`grid_point`) and returns the
metrics only. ``--model hifi`` uses the polyhedral primary (radar shape if present, else the
generated one) at ``--order`` (default 4).
"""

from __future__ import annotations

import math
import time

import numpy as np

from fidelity.config import ConfigError
from fidelity.units import YEAR_S

from ._common import (StudyOptions, WindowStats, default_mesh, finish_study, fmt, model_geometry, model_label,
                      model_text, overrides_text, pyplot, run_points, save_figure, stream_run, study_scenario,
                      write_json)

NAME = "shape-grid"
DEFAULT_YEARS = 5.0
DEFAULT_GRID = 21
AB_RANGE = (1.05, 1.5)
BC_RANGE = (1.0, 1.5)
#: Tumbling outline: max(|roll|, |pitch|) over the run [deg]. Stable planar librators stay below
#: ~1 deg at beta = 3 (the impact's 10-deg out-of-plane component tilts the orbit by only ~0.04 deg),
#: tumbling shapes reach tens of degrees, so the contour is insensitive to the exact value.
TUMBLE_DEG = 10.0
WINDOW_COLUMNS = ("libration_rad", "energy_excess_J", "energy_free_J", "e", "roll_rad", "pitch_rad", "yaw_rad")

METRICS = ("lib_initial_rad", "lib_change_rad", "excess_rel_change", "free_rel_change", "e_initial", "e_change",
           "roll_amp_rad", "pitch_amp_rad", "yaw_amp_rad")


def grid_axes(n: int, ab_range=AB_RANGE, bc_range=BC_RANGE) -> tuple[np.ndarray, np.ndarray]:
    """The a/b and b/c values of an n x n grid (rounded to 1e-10 so that sweep keys are stable)."""
    if n < 1:
        raise ConfigError("grid", f"must be >= 1, got {n}")
    ab = np.round(np.linspace(*ab_range, n), 10) if n > 1 else np.array([ab_range[0]])
    bc = np.round(np.linspace(*bc_range, n), 10) if n > 1 else np.array([bc_range[0]])
    return ab, bc


def windows_for(duration_s: float) -> dict:
    """The first/last/all windows [s] of a run of ``duration_s`` (W = min(1 yr, T/2))."""
    W = min(YEAR_S, 0.5 * duration_s)
    return {"first": (0.0, W), "last": (duration_s - W, duration_s), "all": (0.0, duration_s)}


def metrics_from_windows(ws: WindowStats) -> dict:
    """The paper's shape-grid metrics (module docstring) from window statistics."""
    ex1, ex5 = ws.mean("first", "energy_excess_J"), ws.mean("last", "energy_excess_J")
    f1, f5 = ws.mean("first", "energy_free_J"), ws.mean("last", "energy_free_J")
    return {
        "lib_initial_rad": ws.max("first", "libration_rad"),
        "lib_change_rad": ws.max("last", "libration_rad") - ws.max("first", "libration_rad"),
        "excess_rel_change": (ex5 - ex1) / abs(ex1),
        "free_rel_change": (f5 - f1) / abs(f1),
        "e_initial": ws.max("first", "e"),
        "e_change": ws.max("last", "e") - ws.max("first", "e"),
        "roll_amp_rad": ws.absmax("all", "roll_rad"),
        "pitch_amp_rad": ws.absmax("all", "pitch_rad"),
        "yaw_amp_rad": ws.absmax("all", "yaw_rad"),
        "excess_mean_first_J": ex1, "excess_mean_last_J": ex5, "free_mean_first_J": f1, "free_mean_last_J": f5,
    }


def grid_point(point: dict) -> dict:
    """Sweep point: one shape-grid run, returned as metrics (plain numbers, no arrays).

    Parameters: ``a_over_b``, ``b_over_c``, ``years``, ``model``, ``order``, ``mesh`` (hifi primary or
    None), ``overrides`` (dotted-key dict), ``cadence_s`` (or None). Raises RuntimeError if the
    integration does not complete (the sweep records the point as failed with the message).
    """
    sc = study_scenario(point["a_over_b"], point["b_over_c"], point["years"], model=point["model"],
                        order=point.get("order") or 4, mesh=point.get("mesh"),
                        overrides=point.get("overrides") or {}, cadence_s=point.get("cadence_s"))
    T = sc.run.duration_s
    ws = WindowStats(windows_for(T), WINDOW_COLUMNS)
    cpu0 = time.process_time()
    res = stream_run(sc, point["model"], (ws,))
    cpu = time.process_time() - cpu0
    if res.status != "completed":
        raise RuntimeError(f"integration stopped at t = {res.t_end_s / YEAR_S:.4g} yr: {res.message} "
                           f"(status {res.integrator_status})")
    out = metrics_from_windows(ws)
    out.update({"S": res.setup.system.secondary.shape_parameter, "wall_s": res.wall_s, "cpu_s": cpu,
                "n_samples": res.n_samples,
                "nfev": res.counters["nfev"], "naccept": res.counters["naccept"]})
    return out


def refinement_order(n: int) -> list[int]:
    """Execution order of the n x n points of :func:`make_points` (index ``j n + i``, i along a/b):
    coarse to fine, so that an interrupted or still-running sweep already covers the whole map.

    A point's level is the largest power of two dividing both its grid indices (index 0 counts as
    divisible by every power): the points of stride 16, then 8, 4, 2, 1 (for n = 21: 4, 9, 36, 121,
    441 points cumulatively), each level in the original order. Results do not depend on the order
    (every point is independent and stored under its parameters)."""
    top = max(1, (n - 1).bit_length())

    def level(k):
        return min(_v2(k % n, top), _v2(k // n, top))

    return sorted(range(n * n), key=lambda k: (-level(k), k))


def _v2(i: int, top: int) -> int:
    if i == 0:
        return top
    v = 0
    while i % 2 == 0 and v < top:
        i //= 2
        v += 1
    return v


def warm_up(point: dict) -> None:
    """Do the per-sweep set-up once, in the parent, before the local workers fork (they inherit it).

    Builds the first point's scenario and model: the primary mesh is loaded, validated and moved to
    its principal frame, its integrals and the term tables (general and fused) are computed — all kept
    in per-process caches (fidelity.setup, mutual_potential.bodies / expansion / fused; every point of
    the grid shares the primary, and every ellipsoid the fused tables' structure) — and the compiled
    integrator and diagnostics are loaded by a one-step integration. Only the secondary's closed-form integrals and
    the equilibrium remain per point. With ``--scheduler`` each Dask worker fills the same caches on
    its first point instead.
    """
    from fidelity.setup import build_setup
    from mutual_potential import integrate

    sc = study_scenario(point["a_over_b"], point["b_over_c"], min(point["years"], 1e-3), model=point["model"],
                        order=point.get("order") or 4, mesh=point.get("mesh"),
                        overrides=point.get("overrides") or {}, cadence_s=point.get("cadence_s"))
    setup, m = build_setup(sc, point["model"])
    rtol, atol = sc.integrator.rtol, sc.integrator.atol
    from fidelity.output import table_from_samples

    st = integrate.initial_state(m, setup.y0, rtol=rtol, atol=atol)
    r = integrate.integrate_chunk(m, st, np.array([0.0, 60.0]), rtol=rtol, atol=atol)
    table_from_samples(m, np.array([0.0, 60.0]), r.Y)


def make_points(opts: StudyOptions, n: int, years: float, ab_range=AB_RANGE, bc_range=BC_RANGE) -> list[dict]:
    ab, bc = grid_axes(n, ab_range, bc_range)
    figure, order = model_geometry(opts.model, opts.order)
    mesh = default_mesh() if figure else None
    return [{"a_over_b": float(x), "b_over_c": float(y), "years": float(years), "model": opts.model,
             "order": order, "mesh": mesh,
             "overrides": dict(opts.overrides), "cadence_s": opts.cadence_s}
            for y in bc for x in ab]


def _grid_array(rows, ab, bc, key):
    Z = np.full((bc.size, ab.size), np.nan)
    ia = {float(v): i for i, v in enumerate(ab)}
    ib = {float(v): i for i, v in enumerate(bc)}
    for r in rows:
        v = r.get(key)
        if r["status"] == "done" and v is not None:
            Z[ib[float(r["b_over_c"])], ia[float(r["a_over_b"])]] = v
    return Z


def plot_maps(rows, ab, bc, d, title_suffix: str) -> list:
    plt = pyplot()
    from matplotlib.colors import SymLogNorm, TwoSlopeNorm

    files = []
    tumble = np.degrees(np.fmax(_grid_array(rows, ab, bc, "roll_amp_rad"), _grid_array(rows, ab, bc, "pitch_amp_rad")))

    def outline(ax):
        if ab.size > 1 and bc.size > 1 and np.nanmax(tumble) > TUMBLE_DEG and np.nanmin(tumble) < TUMBLE_DEG:
            ax.contour(ab, bc, tumble, levels=[TUMBLE_DEG], colors="yellow", linestyles="--", linewidths=1.5)

    def one(key, fname, label, scale=1.0, cmap="viridis", norm=None, title=""):
        Z = _grid_array(rows, ab, bc, key) * scale
        fig, ax = plt.subplots(figsize=(5.2, 4.2))
        if norm == "diverging":
            # colour limits at the 98th percentile of |Z| so that one resonant outlier does not wash
            # out the map (the colour bar is extended; values are in the parquet file)
            lim = float(np.nanpercentile(np.abs(Z), 98)) if np.isfinite(Z).any() else 1.0
            lim = lim if lim > 0 else 1.0
            nrm = TwoSlopeNorm(vcenter=0.0, vmin=-lim, vmax=lim)
        elif norm == "symlog":
            lim = np.nanmax(np.abs(Z)) if np.isfinite(Z).any() else 1.0
            nz = np.abs(Z[np.isfinite(Z) & (Z != 0)])
            lt = float(np.nanpercentile(nz, 10)) if nz.size else 1e-6
            nrm = SymLogNorm(linthresh=max(lt, 1e-12), vmin=-lim, vmax=lim)
        else:
            nrm = None
        m = ax.pcolormesh(ab, bc, Z, shading="nearest", cmap=cmap, norm=nrm)
        fig.colorbar(m, ax=ax, label=label, extend="both" if norm == "diverging" else "neither")
        outline(ax)
        ax.set_xlabel("a/b")
        ax.set_ylabel("b/c")
        ax.set_title(title + title_suffix, fontsize=9)
        fig.tight_layout()
        p = d / fname
        save_figure(fig, p, dpi=150)
        files.append(p)

    one("lib_initial_rad", "lib_max.png", "libration amplitude, first year [deg]", 180 / math.pi,
        title="Initial libration amplitude (Fig. Lib_max)")
    one("lib_change_rad", "lib_delta.png", "Δ libration amplitude [deg]", 180 / math.pi, cmap="RdBu_r",
        norm="diverging", title="Change of libration amplitude (Fig. Lib_delta)")
    one("excess_rel_change", "EB_delta.png", "relative change of E_exc", cmap="RdBu_r", norm="diverging",
        title="Secondary excess energy (Fig. EB_delta)")
    one("free_rel_change", "EF_delta.png", "relative change of E_free", cmap="RdBu_r", norm="diverging",
        title="Free energy (Fig. EF_delta)")
    one("e_initial", "ecc_max.png", "max e, first year", title="Initial eccentricity (Fig. ecc_max)")
    one("e_change", "ecc_delta.png", "Δ max e", cmap="RdBu_r", norm="symlog",
        title="Change of eccentricity (Fig. ecc_delta)")
    # Fig. 1: the three Euler-angle amplitudes side by side
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, key, lab in zip(axes, ("roll_amp_rad", "pitch_amp_rad", "yaw_amp_rad"),
                            ("roll θ1", "pitch θ2", "yaw θ3")):
        Z = np.degrees(_grid_array(rows, ab, bc, key))
        m = ax.pcolormesh(ab, bc, Z, shading="nearest", cmap="magma", vmin=0, vmax=max(1.0, float(np.nanmax(Z))))
        fig.colorbar(m, ax=ax, label=f"max |{lab}| [deg]")
        outline(ax)
        ax.set_xlabel("a/b")
        ax.set_ylabel("b/c")
        ax.set_title(f"{lab} amplitude" + title_suffix, fontsize=9)
    fig.tight_layout()
    p = d / "euler_amplitudes.png"
    save_figure(fig, p, dpi=150)
    files.append(p)
    return files


def _nearest(rows, ab, bc):
    best, dist = None, math.inf
    for r in rows:
        dd = math.hypot(r["a_over_b"] - ab, r["b_over_c"] - bc)
        if dd < dist and r["status"] == "done":
            best, dist = r, dd
    return best


def run(opts: StudyOptions) -> dict:
    n = DEFAULT_GRID if opts.grid is None else int(opts.grid)
    if n < 2:
        raise ConfigError("grid", f"a map needs at least 2 x 2 points, got --grid {n}")
    years = DEFAULT_YEARS if opts.years is None else float(opts.years)
    d = opts.study_dir(NAME)
    points = make_points(opts, n, years)
    points = [points[k] for k in refinement_order(n)]
    if opts.model == "hifi" and opts.scheduler is None:
        warm_up(points[0])
    res = run_points(points, grid_point, d / "sweep", opts)
    rows = res.table()
    ab, bc = grid_axes(n)
    files = []
    import pyarrow as pa
    import pyarrow.parquet as pq

    tbl = pa.Table.from_pylist([{k: (v if not isinstance(v, (dict, list)) else str(v)) for k, v in r.items()}
                                for r in rows])
    pq.write_table(tbl, d / "shape_grid.parquet")
    files.append(d / "shape_grid.parquet")
    suffix = f"\n{model_label(opts)}, {years:g} yr, {n}x{n}"
    files += plot_maps(rows, ab, bc, d, suffix)
    done = [r for r in rows if r["status"] == "done"]
    wall = [r["duration_s"] for r in done if r.get("duration_s") is not None]
    st, un = _nearest(rows, 1.2, 1.1), _nearest(rows, 1.4, 1.3)

    def tumbling(r):
        return None if r is None else max(math.degrees(r["roll_amp_rad"]), math.degrees(r["pitch_amp_rad"])) > TUMBLE_DEG

    def row_txt(r, lab):
        if r is None:
            return f"| {lab} | n/a |"
        return (f"| {lab}: nearest grid point {r['a_over_b']:.4g}/{r['b_over_c']:.4g} | "
                f"{math.degrees(r['roll_amp_rad']):.2f} | {math.degrees(r['pitch_amp_rad']):.2f} | "
                f"{math.degrees(r['yaw_amp_rad']):.2f} | {math.degrees(r['lib_initial_rad']):.2f} | "
                f"{math.degrees(r['lib_change_rad']):+.3f} | {r['e_initial']:.4f} | {r['e_change']:+.2e} | "
                f"{'tumbling' if tumbling(r) else 'planar'} |")

    tum = [r for r in done if tumbling(r)]
    pla = [r for r in done if not tumbling(r)]

    def frac(rs, key, sign):
        v = [r[key] for r in rs if r.get(key) is not None and math.isfinite(r[key])]
        return (sum(1 for x in v if x * sign > 0) / len(v)) if v else math.nan

    verdict = []
    if st is not None and un is not None:
        ok = (not tumbling(st)) and tumbling(un)
        verdict.append(f"- 1.2/1.1 {'stays planar' if not tumbling(st) else 'TUMBLES'} and 1.4/1.3 "
                       f"{'tumbles' if tumbling(un) else 'STAYS PLANAR'} at beta = 3 "
                       f"({'as in the paper' if ok else 'NOT as in the paper'}).")
    verdict.append(f"- Tumbling region (max(|roll|,|pitch|) > {TUMBLE_DEG:g} deg): {len(tum)} of {len(done)} shapes.")
    if pla:
        verdict.append(f"- Outside it, the libration amplitude decreases over the run for "
                       f"{100 * frac(pla, 'lib_change_rad', -1):.0f}% of the shapes (paper: systematic decrease), "
                       f"the excess energy decreases for {100 * frac(pla, 'excess_rel_change', -1):.0f}%.")
    if tum:
        verdict.append(f"- Inside it, the libration change is positive for {100 * frac(tum, 'lib_change_rad', +1):.0f}% "
                       f"and negative for {100 * frac(tum, 'lib_change_rad', -1):.0f}% (paper: no systematic trend).")
    md = f"""# Study shape-grid — {years:g}-year maps over a/b x b/c (Meyer+23 §6, Fig. 1)

{model_text(opts)}; {n} x {n} grid, a/b in
[{ab[0]:g}, {ab[-1]:g}], b/c in [{bc[0]:g}, {bc[-1]:g}]; {years:g} yr per point; beta = 3; overrides
{overrides_text(opts)}. Points: {res.n_done} done, {res.n_failed} failed, {res.n_pending} pending
(this session computed {res.n_computed} in {res.elapsed_s:.1f} s wall;
mean point wall time {fmt(float(np.mean(wall)) if wall else None, '.3g')} s).

| shape | max roll [deg] | max pitch [deg] | max yaw [deg] | lib. initial [deg] | Δ lib [deg] | e initial | Δe | class |
|---|---|---|---|---|---|---|---|---|
{row_txt(st, '1.2/1.1 (stable in the paper)')}
{row_txt(un, '1.4/1.3 (unstable in the paper)')}

{chr(10).join(verdict)}

Windows: first/last {min(1.0, years / 2):g} yr. Relative energy changes use |mean of the first window| as
denominator (positive = increase). Files: `shape_grid.parquet` (one row per point: parameters, metrics
in SI/radians, status, errors), `lib_max.png`, `lib_delta.png`, `EB_delta.png`, `EF_delta.png`,
`ecc_max.png`, `ecc_delta.png`, `euler_amplitudes.png`; the sweep store `sweep/` (resumable).
"""
    if res.n_failed:
        md += "\nFailed points:\n" + "\n".join(
            f"- {r.params['a_over_b']}/{r.params['b_over_c']}: {r.error['message'] if r.error else ''}"
            for r in res.failures()) + "\n"
    files.append(write_json(d / "shape_grid_summary.json", {
        "grid": n, "years": years, "model": opts.model, "order": opts.order, "a_over_b": ab, "b_over_c": bc,
        "n_done": res.n_done, "n_failed": res.n_failed, "n_pending": res.n_pending, "elapsed_s": res.elapsed_s,
        "n_computed": res.n_computed, "tumble_threshold_deg": TUMBLE_DEG,
        "stable_point": st, "unstable_point": un, "interrupted": res.interrupted}))
    return finish_study(d, md, files, ok=res.complete and not res.interrupted, summary=rows, sweep=res,
                        rows=rows, a_over_b=ab, b_over_c=bc)
