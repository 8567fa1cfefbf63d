"""Throughput of hera-forecast members (simple model, impact -> Hera's arrival + 6-month survey).

Runs ``--members`` members of the default ensemble one after another in this process (after one
warm-up member for numba's cache), ``--repeat`` times, and prints the wall time per member (median of
the repeats) and the projected wall time of a 256 + 32-member forecast on ``--workers`` processes.

    python bench/bench_hera_forecast.py --members 4 --repeat 3
"""

from __future__ import annotations

import argparse
import statistics
import time

from comparisons.studies import hera_forecast as H
from fidelity.epoch import seconds_between
from fidelity.units import DAY_S


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    t_arr = seconds_between("2022-09-26T23:14:00Z", H.HERA_ARRIVAL)
    ms = H.draw_members(a.members + 1, H.DEFAULT_SEED, n_control=0)

    def point(m):
        p = dict(m)
        p.update(arrival_s=t_arr, survey_s=H.SURVEY_DAYS * DAY_S, primary="oblate", rtol=H.FORECAST_RTOL,
                 cadence_s=None, overrides={})
        return p

    H.forecast_member(point(ms[0]))  # warm-up (numba cache load)
    per = []
    for r in range(a.repeat):
        t0 = time.perf_counter()
        steps = 0
        for m in ms[1:]:
            steps += H.forecast_member(point(m))["counters"]["naccept"]
        dt = (time.perf_counter() - t0) / a.members
        per.append(dt)
        print(f"repeat {r + 1}: {dt:.2f} s per member ({steps / a.members:.0f} steps per member)")
    med = statistics.median(per)
    n = 256 + 32
    print(f"median {med:.2f} s per member; projected {n} members on {a.workers} workers: "
          f"{n * med / a.workers / 60:.1f} min")


if __name__ == "__main__":
    main()
