"""Compare two shape-grid maps point by point: which secondary shapes change class between models.

Reads the sweep stores of two ``fidelity study shape-grid`` runs (typically ``--model simple`` and
``--model hifi``; a map may be partial, e.g. a sweep still running) and, for every (a/b, b/c) done
in the second map, the same point of the first map (computed here with ``--compute-missing``, into
the first map's store, so a later full run of that map resumes them). Two classes per shape:

* **stability**: tumbling if max(|roll|, |pitch|) over the run exceeds
  :data:`comparisons.studies.shape_grid.TUMBLE_DEG` (the outline drawn on the maps), else planar;
* **damping**: the sign of the change of the libration amplitude between the first and the last
  window (``lib_change_rad``; negative = damped) — for planar shapes, where the paper finds a
  systematic decrease; the sign of the change of the excess energy is counted alongside.

Outputs in ``--out``: ``shape_grid_compare.md`` (counts, the shapes that change, where in the map)
and ``shape_grid_compare.png`` (the compared points coloured by stability and damping class); with
``--maps`` also the second map's figures on its finest complete sub-grid (``maps/``), for a sweep
that has not finished.

    python -m comparisons.studies.shape_grid_compare --first OUT_SIMPLE/shape-grid \\
        --second OUT_HIFI/shape-grid --out DIR [--compute-missing] [--workers 2] [--maps]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ._common import model_geometry
from .shape_grid import DEFAULT_GRID, TUMBLE_DEG, grid_axes, grid_point, plot_maps


def _rows(study_dir: Path) -> dict:
    from comparisons.sweep import load_sweep

    store = Path(study_dir) / "sweep"
    if not (store / "sweep.json").exists():
        return {}
    out = {}
    for r in load_sweep(store).table():
        if r["status"] == "done":
            out[(round(float(r["a_over_b"]), 10), round(float(r["b_over_c"]), 10))] = r
    return out


def tumbling(r: dict) -> bool:
    """max(|roll|, |pitch|) > TUMBLE_DEG over the run."""
    return max(math.degrees(r["roll_amp_rad"]), math.degrees(r["pitch_amp_rad"])) > TUMBLE_DEG


def damped(r: dict) -> bool:
    """The libration amplitude of the last window is below that of the first."""
    return r["lib_change_rad"] < 0.0


def _compute_missing(first_dir: Path, keys, template: dict, workers: int | None) -> None:
    from comparisons.sweep import run_sweep

    pts = [{"a_over_b": ab, "b_over_c": bc, "years": template["years"], "model": template["model"],
            "order": template["order"], "mesh": template["mesh"], "overrides": template["overrides"],
            "cadence_s": template["cadence_s"]} for ab, bc in keys]
    run_sweep(pts, grid_point, Path(first_dir) / "sweep", workers=workers, progress=True)


def compare(first_dir, second_dir, out_dir, compute_missing: bool = False, workers: int | None = None,
            first_model: str = "simple") -> dict:
    """Compare the maps in ``first_dir`` and ``second_dir`` (study output dirs); returns the counts."""
    second = _rows(second_dir)
    if not second:
        raise SystemExit(f"no finished points in {second_dir}/sweep")
    first = _rows(first_dir)
    missing = sorted(k for k in second if k not in first)
    if missing and compute_missing:
        r0 = next(iter(second.values()))
        tmpl = {"years": float(r0["years"]), "model": first_model, "order": model_geometry(first_model, 4)[1],
                "mesh": None, "overrides": {}, "cadence_s": None}
        _compute_missing(first_dir, missing, tmpl, workers)
        first = _rows(first_dir)
    keys = sorted(k for k in second if k in first)
    if not keys:
        raise SystemExit("no point is done in both maps")
    n1 = {"tumbling": 0, "damped": 0}
    n2 = {"tumbling": 0, "damped": 0}
    stab, damp, exc = [], [], []
    for k in keys:
        a, b = first[k], second[k]
        n1["tumbling"] += tumbling(a)
        n2["tumbling"] += tumbling(b)
        if tumbling(a) != tumbling(b):
            stab.append((k, tumbling(a), tumbling(b)))
        if not tumbling(a) and not tumbling(b):
            n1["damped"] += damped(a)
            n2["damped"] += damped(b)
            if damped(a) != damped(b):
                damp.append((k, damped(a), damped(b), a["lib_change_rad"], b["lib_change_rad"]))
            if (a["excess_rel_change"] < 0) != (b["excess_rel_change"] < 0):
                exc.append(k)
    both_planar = sum(1 for k in keys if not tumbling(first[k]) and not tumbling(second[k]))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    m1 = first[keys[0]].get("model", first_model)
    m2 = second[keys[0]].get("model", "hifi")
    lines = [f"# Shape-grid maps compared: `{m1}` vs `{m2}`", "",
             f"{len(keys)} shapes done in both maps ({len(second)} in the `{m2}` map, {len(first)} in the "
             f"`{m1}` map); {float(second[keys[0]]['years']):g}-yr runs, beta = 3; tumbling = max(|roll|, |pitch|) > {TUMBLE_DEG:g} deg; damped = "
             "libration amplitude of the last window below that of the first.", "",
             "| | `%s` | `%s` |" % (m1, m2), "|---|---|---|",
             f"| tumbling | {n1['tumbling']} | {n2['tumbling']} |",
             f"| planar and damped (of the {both_planar} planar in both) | {n1['damped']} | {n2['damped']} |", "",
             f"**Stability class changes: {len(stab)}**" + (":" if stab else "."), ""]
    for (ab, bc), t1, t2 in stab:
        lines.append(f"- a/b = {ab:.4g}, b/c = {bc:.4g}: {'tumbling' if t1 else 'planar'} -> "
                     f"{'tumbling' if t2 else 'planar'}")
    lines += ["", f"**Damping class changes (planar in both): {len(damp)}**" + (":" if damp else "."), ""]
    for (ab, bc), d1, d2, c1, c2 in damp:
        lines.append(f"- a/b = {ab:.4g}, b/c = {bc:.4g}: {'damped' if d1 else 'growing'} ({math.degrees(c1):+.3f} deg)"
                     f" -> {'damped' if d2 else 'growing'} ({math.degrees(c2):+.3f} deg)")
    lines += ["", f"Sign of the excess-energy change differs (planar in both): {len(exc)} shapes."]
    (out / "shape_grid_compare.md").write_text("\n".join(lines) + "\n")
    _plot(first, second, keys, stab, damp, out / "shape_grid_compare.png", m1, m2)
    return {"n": len(keys), "tumbling": (n1["tumbling"], n2["tumbling"]), "damped": (n1["damped"], n2["damped"]),
            "both_planar": both_planar, "stability_changes": stab, "damping_changes": damp,
            "excess_sign_changes": exc}


def _plot(first, second, keys, stab, damp, path, m1, m2):
    from matplotlib.lines import Line2D

    from ._common import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.6))
    ch_s = {k for k, _, _ in stab}
    ch_d = {d[0] for d in damp}

    def dot(ax, k, c, changed):
        ax.scatter(*k, c=c, s=46 if changed else 20, marker="D" if changed else "o", edgecolors="k",
                   linewidths=0.4, zorder=3)

    for k in keys:
        t1, t2 = tumbling(first[k]), tumbling(second[k])
        dot(axes[0], k, "tab:red" if (t1 and t2) else ("tab:blue" if not (t1 or t2) else "tab:orange"), k in ch_s)
        if t1 or t2:
            axes[1].scatter(*k, c="lightgrey", s=14, zorder=2)
            continue
        d1, d2 = damped(first[k]), damped(second[k])
        dot(axes[1], k, "tab:green" if (d1 and d2) else ("tab:purple" if not (d1 or d2) else "tab:orange"),
            k in ch_d)

    def handle(c, lab, m="o"):
        return Line2D([], [], ls="", marker=m, mfc=c, mec="k", mew=0.4, label=lab)

    axes[0].legend(handles=[handle("tab:blue", "planar in both"), handle("tab:red", "tumbling in both"),
                            handle("tab:orange", f"differs ({len(stab)})", "D")], fontsize=7, loc="upper left",
                   bbox_to_anchor=(1.01, 1.0))
    axes[1].legend(handles=[handle("tab:green", "damped in both"), handle("tab:purple", "growing in both"),
                            handle("tab:orange", f"differs ({len(damp)})", "D"),
                            handle("lightgrey", "tumbling in a model")], fontsize=7, loc="upper left",
                   bbox_to_anchor=(1.01, 1.0))
    axes[0].set_title(f"stability (tumbling: max(|roll|, |pitch|) > {TUMBLE_DEG:g} deg)", fontsize=9)
    axes[1].set_title("libration amplitude, last vs first window (planar shapes)", fontsize=9)
    for ax in axes:
        ax.set_xlabel("a/b")
        ax.set_ylabel("b/c")
        ax.set_xlim(1.03, 1.52)
        ax.set_ylim(0.98, 1.52)
    fig.suptitle(f"shape-grid classes, {m1} vs {m2} ({len(keys)} shapes)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=150)


def render_complete_subgrid(study_dir, out_dir, n: int = DEFAULT_GRID, title: str = "") -> tuple[int, list]:
    """Maps (``shape_grid.plot_maps``) of the finest complete sub-grid of a possibly unfinished n x n
    sweep in ``study_dir``: stride s in 1, 2, 4, ... such that every point with both indices
    divisible by s is done, s a divisor of n - 1 (the points run coarse to fine, so this grows while
    the sweep runs; s = 5 is the 5 x 5 grid of bench_shape_grid).
    Returns ``(stride, files)``; stride 0 and no files if not even the corners are done."""
    rows = _rows(study_dir)
    ab, bc = grid_axes(n)
    for s in [d for d in range(1, n) if (n - 1) % d == 0]:
        sab, sbc = ab[::s], bc[::s]
        keys = [(round(float(x), 10), round(float(y), 10)) for y in sbc for x in sab]
        if all(k in rows for k in keys):
            sub = [rows[k] for k in keys]
            out = Path(out_dir)
            out.mkdir(parents=True, exist_ok=True)
            return s, plot_maps(sub, sab, sbc, out, title or f"\n{sab.size}x{sbc.size} of the {n}x{n} grid")
    return 0, []


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first", required=True, help="study dir of the first map (e.g. OUT/shape-grid, simple)")
    ap.add_argument("--second", required=True, help="study dir of the second map (e.g. the hifi one)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--compute-missing", action="store_true",
                    help="run the first map's model at the second map's finished points it lacks")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--maps", action="store_true",
                    help="also draw the second map's figures on its finest complete sub-grid into OUT/maps/")
    a = ap.parse_args(argv)
    res = compare(a.first, a.second, a.out, compute_missing=a.compute_missing, workers=a.workers)
    print((Path(a.out) / "shape_grid_compare.md").read_text())
    if a.maps:
        s, files = render_complete_subgrid(a.second, Path(a.out) / "maps")
        print(f"maps of the stride-{s} sub-grid: {', '.join(str(f) for f in files)}" if s else
              "no complete sub-grid yet (not even the corners)")
    return 0 if res["n"] else 1


if __name__ == "__main__":
    sys.exit(main())
