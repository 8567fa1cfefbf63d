"""Benchmark: the full default shape grid (21 x 21 over a/b in [1.05, 1.5], b/c in [1.0, 1.5], 5 years,
beta = 3, simple model) on the local process pool; reports wall time and points per minute.

Targets: issue 5, <= 10 minutes for the 441 points on a 2-core machine with the simple model;
issue 11, a 5 x 5 hifi grid (``--model hifi --grid 5``, order 4, polyhedral primary) in <= 100 s on
2 workers, the per-sweep set-up done once (comparisons.studies.shape_grid.warm_up). Besides the wall
time the report gives the points' summed CPU time divided by the workers ("cpu_bound_wall_s"): the
wall time the sweep needs when its workers get full cores, i.e. on an otherwise idle machine.

    PYTHONPATH=. python bench/bench_shape_grid.py [--out DIR] [--grid 21] [--years 5] [--workers 2]
                                                 [--model simple|hifi] [--order 4]

The study's outputs (maps, parquet, summary.md) are written to OUT/shape-grid/ as with
``fidelity study shape-grid``; OUT must not already hold computed points of the same grid (they would
be resumed, not timed). The timing is also written to OUT/bench_shape_grid.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 600.0
TARGET_POINTS = 441
TARGET_HIFI_5X5_S = 100.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="output directory (default: a new temporary directory)")
    ap.add_argument("--grid", type=int, default=21)
    ap.add_argument("--years", type=float, default=5.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--model", default="simple", choices=("simple", "hifi"))
    ap.add_argument("--order", type=int, default=4)
    args = ap.parse_args(argv)
    from comparisons.studies import StudyOptions, run_study
    from fidelity.setup import model_info

    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_shape_grid_"))
    store = out / "shape-grid" / "sweep" / "points"
    if store.is_dir() and any(store.iterdir()):
        print(f"bench: {store} already holds points; use a fresh --out to time the full grid", file=sys.stderr)
        return 2
    opts = StudyOptions(out=out, years=args.years, grid=args.grid, workers=args.workers, model=args.model,
                        order=args.order, progress=True)
    t0 = time.perf_counter()
    res = run_study("shape-grid", opts)
    total = time.perf_counter() - t0
    sw = res["sweep"]
    n = sw.n_computed
    durations = [r.duration_s for r in sw.records if r.duration_s is not None]
    cpus = [r.result["cpu_s"] for r in sw.records if r.result and r.result.get("cpu_s") is not None]
    report = {
        "grid": f"{args.grid}x{args.grid}", "points": len(sw.records), "computed": n, "failed": sw.n_failed,
        "years": args.years, "model": args.model, "order": args.order if model_info(args.model).expansion_orders else None,
        "workers": args.workers, "cpu_count": os.cpu_count(), "platform": platform.platform(),
        "sweep_wall_s": sw.elapsed_s, "total_wall_s_incl_plots": total,
        "points_per_minute": 60.0 * n / sw.elapsed_s if sw.elapsed_s > 0 else None,
        "mean_point_s": sum(durations) / len(durations) if durations else None,
        "max_point_s": max(durations) if durations else None,
        "mean_point_cpu_s": sum(cpus) / len(cpus) if cpus else None,
        "cpu_bound_wall_s": sum(cpus) / args.workers if cpus else None,
        "load_average_1min_at_end": os.getloadavg()[0],
        "target": f"<= {TARGET_S:.0f} s for {TARGET_POINTS} points (simple model)",
    }
    if args.model == "simple" and args.grid == 21 and args.years == 5.0:
        report["target_met"] = sw.elapsed_s <= TARGET_S
    if args.model == "hifi" and args.grid == 5 and args.years == 5.0 and args.workers == 2:
        report["target"] = f"<= {TARGET_HIFI_5X5_S:.0f} s for the 5x5 hifi grid on 2 workers (issue 11)"
        report["target_met_wall"] = sw.elapsed_s <= TARGET_HIFI_5X5_S
        if report["cpu_bound_wall_s"] is not None:
            report["target_met_cpu_bound"] = report["cpu_bound_wall_s"] <= TARGET_HIFI_5X5_S
    (out / "bench_shape_grid.json").write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report, indent=1))
    print(f"outputs: {out / 'shape-grid'}")
    return 0 if sw.n_failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
