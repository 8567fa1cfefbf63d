"""Long runs at scale: peak memory and wall time of ``fidelity run`` vs run length and cadence.

Runs ``fidelity run didymos-stable --model simple --years Y --out TMP --quiet`` in a subprocess at
the default 600-s cadence and at ``--set run.output_cadence_s=86400`` (same integration, 144x fewer
samples), interleaved, ``--repeats`` times each, and prints for every run the wall time, the
chunk-loop time from summary.json, the peak resident memory of the subprocess (``os.wait4``
rusage of that child), the samples written, the throughput in samples/s and the sizes of
timeseries.parquet and envelope.parquet; then the medians and the ratio
wall(600 s) / wall(86400 s). Issue 9 targets: peak RSS <= 1.5 GB and ratio <= 2.5 for 200 yr.

Every subprocess runs under an address-space limit (``--limit-gb``, default 8, ``RLIMIT_AS``) so
a regression that holds the whole run in memory fails with MemoryError instead of exhausting the
machine. The files of each run are deleted after it is measured.

Usage::

    python bench/bench_long_run.py [--years 200] [--repeats 3] [--output both] [--limit-gb 8]
    python bench/bench_long_run.py --sample-path 1000000   # the sample path alone, no integration
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]   # the source tree measured (put first on PYTHONPATH)


def _limit(gb: float):
    def f():
        lim = int(gb * 1e9)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    return f


def run_once(years: float, cadence: float | None, output: str, limit_gb: float, workdir: Path) -> dict:
    out = workdir / f"run-{cadence or 600:g}"
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "fidelity.cli", "run", "didymos-stable", "--model", "simple", "--years", f"{years:g}",
           "--out", str(out), "--quiet", "--set", f'run.output="{output}"']
    if cadence is not None:
        cmd += ["--set", f"run.output_cadence_s={cadence}"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, preexec_fn=_limit(limit_gb), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    stdout, stderr = proc.stdout.read().decode(), proc.stderr.read().decode()
    proc.stdout.close()
    proc.stderr.close()
    rc = os.waitstatus_to_exitcode(status)
    if rc != 0:
        raise RuntimeError(f"{' '.join(cmd)} -> exit {rc}\n{stdout}\n{stderr[-3000:]}")
    s = json.loads((out / "summary.json").read_text())
    size = lambda p: (out / p).stat().st_size if (out / p).is_file() else 0  # noqa: E731
    rec = {"cadence_s": cadence or 600.0, "wall_s": wall, "loop_s": s["run"]["wall_time_s"],
           "peak_rss_mb": ru.ru_maxrss / 1024.0, "n_samples": s["run"]["n_samples"],
           "samples_per_s": s["run"]["n_samples"] / wall, "timeseries_mb": size("timeseries.parquet") / 1e6,
           "envelope_mb": size("envelope.parquet") / 1e6, "n_windows": s["run"]["n_envelope_windows"]}
    shutil.rmtree(out, ignore_errors=True)
    return rec


def sample_path(n_samples: int) -> dict:
    """Throughput of the driver's sample path alone (no integration): chunk tables of the 41
    output columns (values from a real 1-day run, tiled, on the 600-s grid of a run of
    ``n_samples`` samples) through the output-directory sink the driver uses
    (fidelity.runfiles.RunFiles: part files, manifest, checkpoints, timeseries.parquet, envelope,
    summary statistics, final verification)."""
    import numpy as np

    from fidelity import run as fr
    from fidelity.config import load_scenario
    from fidelity.runfiles import RunFiles
    from fidelity.setup import build_setup
    from fidelity.sinks import Chunk, RunEnd, RunInfo
    from mutual_potential.integrate import initial_state

    base_sc = load_scenario("didymos-stable")
    res = fr.run_scenario(base_sc.with_overrides({"run.days": 1.0}))
    base = {c: np.asarray(v) for c, v in res.table.items()}
    m = base["t_s"].size
    sc = base_sc.with_overrides({"run.days": (n_samples - 1) * 600.0 / 86400.0, "run.output_cadence_s": 600.0})
    setup, mdl = build_setup(sc, "simple")
    state = initial_state(mdl, setup.y0, 0.0, rtol=sc.integrator.rtol, atol=sc.integrator.atol)
    chunk = sc.run.chunk_samples
    n_chunks = fr._n_chunks(sc)
    with tempfile.TemporaryDirectory(prefix="bench-sample-path-") as d:
        out = Path(d)
        files = RunFiles(out, "bench", state, part_rows=fr.PART_ROWS, part_flush_s=fr.PART_FLUSH_S,
                         version=fr.CHECKPOINT_VERSION)
        c0 = time.process_time()
        t0 = time.perf_counter()
        files.open(RunInfo(setup=setup, model=mdl, model_name="simple", label="simple", n_chunks=n_chunks,
                           first_chunk=0, t_end_s=(n_samples - 1) * 600.0))
        for i, k in enumerate(range(0, n_samples, chunk)):
            idx = np.arange(k, min(k + chunk, n_samples))
            tb = {c: v[idx % m] for c, v in base.items()}
            tb["t_s"] = idx * 600.0
            files.write(Chunk(index=i, n_chunks=n_chunks, t=tb["t_s"], table=tb, status=0, message="ok", state=state))
        files.close(RunEnd(status="completed", integrator_status=0, message="done", chunks_done=n_chunks, state=state))
        dt = time.perf_counter() - t0
        cpu = time.process_time() - c0
    return {"n_samples": n_samples, "wall_s": dt, "cpu_s": cpu, "samples_per_s": n_samples / dt}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--years", type=float, default=200.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--output", default="both", choices=("both", "timeseries", "envelope"))
    ap.add_argument("--limit-gb", type=float, default=8.0, help="RLIMIT_AS of each run [GB]")
    ap.add_argument("--workdir", help="directory for the runs' files (default: a temporary directory)")
    ap.add_argument("--json", help="also write the records to this JSON file")
    ap.add_argument("--sample-path", type=int, metavar="N",
                    help="only time the sample path (parts, timeseries, envelope, statistics) for N synthetic samples")
    a = ap.parse_args()
    if a.sample_path:
        sys.path.insert(0, str(ROOT))
        r = sample_path(a.sample_path)
        print(f"sample path alone: {r['n_samples']} samples in {r['wall_s']:.2f} s wall = {r['samples_per_s']:.3g} "
              f"samples/s, {r['cpu_s']:.2f} s CPU = {r['n_samples'] / r['cpu_s']:.3g} samples/CPU-s "
              f"(200 yr at 600 s, 10.5 M samples: {10.519e6 / r['samples_per_s']:.0f} s wall, "
              f"{10.519e6 * r['cpu_s'] / r['n_samples']:.0f} s CPU)")
        return
    work = Path(a.workdir) if a.workdir else Path(tempfile.mkdtemp(prefix="bench-long-run-"))
    work.mkdir(parents=True, exist_ok=True)
    recs = {600.0: [], 86400.0: []}
    print(f"fidelity run didymos-stable --model simple --years {a.years:g}, run.output = {a.output}, "
          f"{a.repeats} repeats, RLIMIT_AS {a.limit_gb:g} GB")
    print(f"{'cadence':>8} {'wall s':>8} {'loop s':>8} {'peak MB':>8} {'samples':>10} {'samples/s':>10} "
          f"{'ts MB':>8} {'env MB':>7}")
    for _ in range(a.repeats):
        for cad in (None, 86400.0):  # interleaved: both cadences see the same machine load
            r = run_once(a.years, cad, a.output, a.limit_gb, work)
            recs[r["cadence_s"]].append(r)
            print(f"{r['cadence_s']:>8g} {r['wall_s']:>8.1f} {r['loop_s']:>8.1f} {r['peak_rss_mb']:>8.0f} "
                  f"{r['n_samples']:>10d} {r['samples_per_s']:>10.3g} {r['timeseries_mb']:>8.1f} "
                  f"{r['envelope_mb']:>7.2f}", flush=True)
    med = {c: {k: statistics.median(r[k] for r in v) for k in ("wall_s", "loop_s", "peak_rss_mb", "samples_per_s")}
           for c, v in recs.items()}
    ratio = med[600.0]["wall_s"] / med[86400.0]["wall_s"]
    print(f"median wall: {med[600.0]['wall_s']:.1f} s (600 s cadence) vs {med[86400.0]['wall_s']:.1f} s "
          f"(86400 s): ratio {ratio:.2f} (target <= 2.5)")
    print(f"median peak RSS: {med[600.0]['peak_rss_mb']:.0f} MB (600 s) / {med[86400.0]['peak_rss_mb']:.0f} MB "
          f"(86400 s) (target <= 1500 MB); throughput {med[600.0]['samples_per_s']:.3g} samples/s")
    if a.json:
        Path(a.json).write_text(json.dumps({"records": recs, "median": med, "ratio": ratio}, indent=2, default=str))
    if not a.workdir:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
