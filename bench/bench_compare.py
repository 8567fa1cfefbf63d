"""Logging overhead of `fidelity compare`: a comparison run with and without recording.

The issue's budget: recording a 5-year run adds <= 20 % to its wall time, and the recordings stay
<= 200 MB. This script runs the same comparison (didymos-stable, simple vs hifi, order 4, from one
initial state) with ``compare.mcap`` + ``compare.rrd`` (the defaults: envelope of the whole run plus
the first and last 10 days at full rate, MCAP state as protobuf, zstd; fidelity/record/plan.py) and
without, ``--repeat`` pairs, and prints the wall times, the time spent inside the recorders, the
overhead (median) and each file's size. A warm-up comparison of one day loads/compiles the numba kernels
first, so compilation is not counted in either run. Figures and reports are written in both runs.

Usage::

    PYTHONPATH=. python bench/bench_compare.py [--years 5] [--order 4] [--scenario didymos-stable]
        [--repeat 3] [--compression zstd|lz4|none]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from comparisons.compare import run_compare
from fidelity.config import load_scenario


def _one(sc, out: Path, record: bool, compression) -> tuple[float, float, dict]:
    t0 = time.perf_counter()
    res = run_compare(sc, out, mcap=record, rrd=record, mcap_compression=compression)
    wall = time.perf_counter() - t0
    sizes = {p.name: p.stat().st_size / 1e6 for p in sorted(out.glob("compare.*"))}
    assert res.status == "completed", res.status
    return wall, res.record_time_s, sizes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="didymos-stable")
    ap.add_argument("--years", type=float, default=5.0)
    ap.add_argument("--order", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3, help="pairs of runs (medians are reported)")
    ap.add_argument("--compression", default="zstd", choices=("zstd", "lz4", "none"))
    args = ap.parse_args()
    comp = None if args.compression == "none" else args.compression
    base = load_scenario(args.scenario).with_overrides({"hifi.order": args.order})
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        _one(base.with_overrides({"run.days": 1.0}), d / "warm", True, comp)
        sc = base.with_overrides({"run.years": args.years})
        on, off = [], []
        print(f"{args.scenario}, {args.years:g} yr, hifi order {args.order}, MCAP {args.compression}")
        for k in range(args.repeat):
            off.append(_one(sc, d / f"off{k}", False, comp))
            on.append(_one(sc, d / f"on{k}", True, comp))
            print(f"  pair {k}: {off[-1][0]:.1f} s without, {on[-1][0]:.1f} s with (recorders {on[-1][1]:.2f} s)",
                  flush=True)
        w_off = statistics.median(w for w, _, _ in off)
        w_on = statistics.median(w for w, _, _ in on)
        rec = statistics.median(r for _, r, _ in on)
        sizes = on[-1][2]
    print(f"without recording : {w_off:7.2f} s (median)")
    print(f"with .mcap + .rrd : {w_on:7.2f} s  (time inside the recorders {rec:.2f} s)")
    print("files             : " + ", ".join(f"{n} {mb:.2f} MB" for n, mb in sizes.items()))
    print(f"overhead (wall)   : {100 * (w_on - w_off) / w_off:6.1f} %  (target <= 20 %)")
    # the wall-time difference is at the mercy of other load on a shared machine; the time spent
    # inside the recorders, relative to the rest of the same run, is not
    print(f"overhead (timed)  : {100 * rec / (w_on - rec):6.1f} %  (recorder time / rest of the run)")


if __name__ == "__main__":
    main()
