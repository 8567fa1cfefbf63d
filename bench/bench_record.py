"""Recording overhead of fidelity.record: synthetic sinks, and real long runs with --mcap --rrd.

Two modes.

``--run-years Y`` (issue 9, item 3): ``fidelity run didymos-stable --model simple --years Y --out TMP``
with and without ``--mcap --rrd`` (the defaults: envelope of the whole run + full-rate first/last
10 days, zstd MCAP), interleaved, ``--repeats`` times, each in a fresh subprocess. It prints per run
the wall time, the time spent inside the recorder calls (open, set_meshes, write_batch, close), the
peak RSS and the recording sizes, then medians and the overhead = recorder time / rest of the run
(robust on a shared machine) and the wall-time ratio. Budgets: overhead <= 20 %, 200-yr recordings
<= 200 MB.

Default mode (synthetic, below):

A 5-year run sampled every ~17.5 min gives ~1.5e5 samples per model; the driver records two
models (41 contract columns each) in batches. The issue's budget: recording must add <= 20 %
to the run's wall time. This script times each sink separately (and the fan-out of both)
on the synthetic Kepler + libration run of tests/test_record.py and prints seconds, MB and
seconds per 1e5 samples per model.

Usage::

    PYTHONPATH=. python bench/bench_record.py [--samples 150000] [--batch 5000]
    PYTHONPATH=. python bench/bench_record.py --run-years 200 [--repeats 3] [--compression zstd]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import tempfile
import time
from pathlib import Path

from fidelity.record import McapRecorder, MultiRecorder, RerunRecorder


def _load_synthetic():
    path = Path(__file__).resolve().parents[1] / "tests" / "test_record.py"
    spec = importlib.util.spec_from_file_location("_test_record_data", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(rec, t, models, meshes, batch):
    t0 = time.perf_counter()
    with rec:
        for m in models:
            rec.set_meshes(m, *meshes)
        for k in range(0, t.size, batch):
            sl = slice(k, k + batch)
            for m, cols in models.items():
                rec.write_batch(m, t[sl], {c: v[sl] for c, v in cols.items()})
            rec.log_differences(t[sl], {"yaw_rad": models["hifi"]["yaw_rad"][sl]
                                        - models["simple"]["yaw_rad"][sl]})
    return time.perf_counter() - t0


def _Timed(inner):
    """The recorder ``inner`` with the time spent in its calls in ``.seconds`` (fidelity.record.TimedRecorder)."""
    from fidelity.record import TimedRecorder

    return TimedRecorder(inner)


def _child(years: float, record: bool, compression: str, work: Path) -> dict:
    """One run in this process (called in a subprocess by :func:`_long_runs`); returns its record."""
    import resource

    from fidelity.config import load_scenario
    from fidelity.record import RecordingPlan, open_recording, parse_epoch
    from fidelity.run import run_scenario

    sc = load_scenario("didymos-stable").with_overrides({"run.years": years})
    out = work / "out"
    t0 = time.perf_counter()
    rec = None
    if record:
        plan = RecordingPlan.for_run(sc.run.duration_s, sc.run.envelope_window_s, epoch_ns=parse_epoch(None))
        rec = _Timed(open_recording(mcap=work / "r.mcap", rrd=work / "r.rrd", models=("simple",), plan=plan,
                                    metadata={"kind": "bench", "scenario": sc.name},
                                    compression=None if compression == "none" else compression))
        rec.open()
    try:
        res = run_scenario(sc, "simple", out_dir=out, recorder=rec)
    finally:
        if rec is not None:
            rec.close("complete")
    wall = time.perf_counter() - t0
    assert res.status == "completed", res.status
    size = lambda p: p.stat().st_size / 1e6 if p.is_file() else 0.0  # noqa: E731
    return {"record": record, "wall_s": wall, "recorder_s": rec.seconds if rec else 0.0,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "mcap_mb": size(work / "r.mcap"), "rrd_mb": size(work / "r.rrd"),
            "n_samples": res.summary["run"]["n_samples"]}


def _long_runs(args) -> None:
    import json
    import shutil
    import statistics
    import subprocess
    import sys

    print(f"fidelity run didymos-stable --model simple --years {args.run_years:g} --out TMP "
          f"[--mcap --rrd, compression {args.compression}], {args.repeats} repeats, interleaved")
    print(f"{'record':>6} {'wall s':>8} {'rec s':>7} {'peak MB':>8} {'mcap MB':>8} {'rrd MB':>7} {'samples':>10}")
    recs = {True: [], False: []}
    for _ in range(args.repeats):
        for record in (False, True):
            work = Path(tempfile.mkdtemp(prefix="bench-record-"))
            try:
                cmd = [sys.executable, __file__, "--child", str(work), "--run-years", str(args.run_years),
                       "--compression", args.compression] + (["--record"] if record else [])
                out = subprocess.run(cmd, capture_output=True, text=True, check=True)
                r = json.loads(out.stdout.strip().splitlines()[-1])
            finally:
                shutil.rmtree(work, ignore_errors=True)
            recs[record].append(r)
            print(f"{'yes' if record else 'no':>6} {r['wall_s']:8.1f} {r['recorder_s']:7.2f} {r['peak_rss_mb']:8.0f} "
                  f"{r['mcap_mb']:8.2f} {r['rrd_mb']:7.2f} {r['n_samples']:10d}", flush=True)
    med = lambda rs, k: statistics.median(r[k] for r in rs)  # noqa: E731
    w_on, w_off, rec = med(recs[True], "wall_s"), med(recs[False], "wall_s"), med(recs[True], "recorder_s")
    print(f"median wall: {w_off:.1f} s without, {w_on:.1f} s with recording (ratio {w_on / w_off:.3f}); "
          f"median recorder time {rec:.2f} s")
    print(f"overhead (timed): {100 * rec / (w_on - rec):.1f} % of the rest of the run (target <= 20 %)")
    print(f"recordings: MCAP {med(recs[True], 'mcap_mb'):.1f} MB + .rrd {med(recs[True], 'rrd_mb'):.1f} MB "
          f"(target <= 200 MB); peak RSS {med(recs[True], 'peak_rss_mb'):.0f} MB with, "
          f"{med(recs[False], 'peak_rss_mb'):.0f} MB without")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=150_000, help="samples per model")
    ap.add_argument("--batch", type=int, default=5_000, help="samples per write_batch call")
    ap.add_argument("--run-years", type=float, help="measure real runs of this length instead (see above)")
    ap.add_argument("--repeats", type=int, default=3, help="--run-years: runs with and without recording")
    ap.add_argument("--compression", default="zstd", choices=("zstd", "lz4", "none"), help="--run-years: MCAP")
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--record", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        import json

        print(json.dumps(_child(args.run_years, args.record, args.compression, args.child)))
        return
    if args.run_years is not None:
        _long_runs(args)
        return
    data = _load_synthetic()
    t_end = 5 * 365.25 * 86400.0
    t, simple = data.synthetic_run(args.samples, t_end=t_end)
    _, hifi = data.synthetic_run(args.samples, t_end=t_end, a=1.19e3 + 1.0,
                                 lib_amp=math.radians(2.0) * 1.001)
    models = {"simple": simple, "hifi": hifi}
    meshes = (data.MESH_A, data.MESH_B)
    ncol = len(simple)
    print(f"{args.samples} samples x {ncol} columns x {len(models)} models, "
          f"batches of {args.batch}")
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        # warm-up: numba compilation/cache load and lazy imports are one-off costs
        _run(MultiRecorder([McapRecorder(d / "w.mcap"), RerunRecorder(d / "w.rrd")]),
             t[:2000], {m: {c: v[:2000] for c, v in cols.items()} for m, cols in models.items()},
             meshes, 1000)
        sinks = {
            "mcap (zstd)": lambda: [McapRecorder(d / "a.mcap", {"scenario": "bench"})],
            "mcap (lz4)": lambda: [McapRecorder(d / "b.mcap", {"scenario": "bench"},
                                                compression="lz4")],
            "mcap (pb)": lambda: [McapRecorder(d / "p.mcap", {"scenario": "bench"},
                                               state_encoding="protobuf")],
            "rerun": lambda: [RerunRecorder(d / "a.rrd", {"scenario": "bench"},
                                            write_rbl=False)],
            "mcap+rerun": lambda: [McapRecorder(d / "c.mcap"), RerunRecorder(d / "c.rrd")],
            "mcap(pb)+rerun": lambda: [McapRecorder(d / "q.mcap", state_encoding="protobuf"),
                                       RerunRecorder(d / "q.rrd")],
        }
        for name, make in sinks.items():
            recs = make()
            dt = _run(MultiRecorder(recs), t, models, meshes, args.batch)
            mb = sum(r.path.stat().st_size for r in recs) / 1e6
            per = dt / (args.samples / 1e5) / len(models)
            print(f"{name:14s} {dt:7.2f} s  {mb:8.1f} MB  "
                  f"{per:5.2f} s per 1e5 samples per model")


if __name__ == "__main__":
    main()
