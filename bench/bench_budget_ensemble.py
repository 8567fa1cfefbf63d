"""Cost of ``fidelity compare --budget`` and ``--ensemble M`` relative to the plain comparison.

Runs ``comparisons.compare.run_compare`` in this process (numba warm after a first, untimed call)
``--repeat`` times per variant and prints the median wall time of each and its ratio to the plain
comparison:

* plain: ``run_compare`` as ``fidelity compare`` (recordings and figures on);
* budget: the same with ``budget=True`` (3 reruns: simple and hifi at tol/10, hifi at order N+2);
* ensemble: ``ensemble=M`` on the local process pool (the members; the plain pair is included).

Example::

    python bench/bench_budget_ensemble.py --scenario didymos-stable --years 0.3 --repeat 3
    python bench/bench_budget_ensemble.py --scenario didymos-unstable --years 0.3 --ensemble 6 --no-budget
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="didymos-stable")
    ap.add_argument("--years", type=float, default=0.3)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ensemble", type=int, default=0, help="also time --ensemble M (0: skip)")
    ap.add_argument("--no-budget", action="store_true", help="skip the --budget variant")
    args = ap.parse_args(argv)

    from comparisons.compare import run_compare
    from fidelity.config import load_scenario

    sc = load_scenario(args.scenario).with_overrides({"run.years": args.years})
    tmp = Path(tempfile.mkdtemp(prefix="bench-budget-"))
    try:
        def once(tag: str, **kw) -> tuple[float, object]:
            out = tmp / f"{tag}-{time.monotonic_ns()}"
            t0 = time.perf_counter()
            res = run_compare(sc, out, **kw)
            wall = time.perf_counter() - t0
            shutil.rmtree(out, ignore_errors=True)
            return wall, res

        once("warm", mcap=False, rrd=False, figures=False)  # numba caches loaded, mesh read
        variants = [("plain", {})]
        if not args.no_budget:
            variants.append(("budget", {"budget": True}))
        if args.ensemble:
            variants.append((f"ensemble {args.ensemble}", {"ensemble": args.ensemble,
                                                           "ensemble_options": {"progress": False}}))
        times = {}
        extra = {}
        for tag, kw in variants:
            ws = []
            for _ in range(args.repeat):
                w, res = once(tag.split()[0], **kw)
                ws.append(w)
                if tag == "budget":
                    extra[tag] = res.budget["wall_time_s"]
            times[tag] = ws
        base = statistics.median(times["plain"])
        print(f"{args.scenario}, {args.years:g} yr, median of {args.repeat} (machine load applies):")
        for tag, ws in times.items():
            med = statistics.median(ws)
            print(f"  {tag:<12s} {med:8.2f} s  (runs {', '.join(f'{w:.2f}' for w in ws)})  ratio {med / base:5.2f}")
        if "budget" in extra:
            print(f"  budget reruns alone (last run): {extra['budget']:.2f} s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
