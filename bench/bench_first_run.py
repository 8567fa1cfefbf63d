"""Time to first result: ``fidelity compare`` with an empty numba cache, against a warm one.

A newcomer's first command after ``pip install .`` compiles every numba kernel the run uses;
later runs load them from the cache. This script runs the README's main job, ``fidelity compare``
(didymos-stable, 2 yr, simple vs hifi order 4, recordings and figures included), in a subprocess
with ``NUMBA_CACHE_DIR`` pointing at a new empty directory (``--repeats`` times, each with its own
empty cache), then once more on the last of those caches (warm), and prints the wall times, their
medians and the ratio. Issue 11 target: the cold run under 45 s.

``--breakdown`` instead runs one cold comparison in this process with a listener on numba's
compile events (``numba.core.event``) and prints the compile time of each dispatcher, longest
first (nested compiles overlap: a driver's time includes the kernels it inlines) and their total
(outermost events only).

Usage::

    python bench/bench_first_run.py [--repeats 3] [--days 730]
    python bench/bench_first_run.py --breakdown
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]   # the source tree measured (put first on PYTHONPATH)


def one(cache: Path, out: Path, days: float | None) -> float:
    cmd = [sys.executable, "-m", "fidelity.cli", "compare", "--out", str(out), "--quiet"]
    if days is not None:
        cmd += ["--days", f"{days:g}"]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache),
               PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=str(ROOT))
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} -> exit {proc.returncode}\n{proc.stdout}\n{proc.stderr[-3000:]}")
    shutil.rmtree(out, ignore_errors=True)
    return wall


def breakdown(days: float | None) -> None:
    """One cold comparison in this process, compile time per dispatcher."""
    cache = Path(tempfile.mkdtemp(prefix="bench-first-run-cache-"))
    os.environ["NUMBA_CACHE_DIR"] = str(cache)
    sys.path.insert(0, str(ROOT))
    from numba.core import event

    times: dict[str, float] = {}
    outer = [0.0]
    stack: list[str] = []
    tops: list[tuple[float, float, str]] = []     # outermost compiles: (start, duration, name)
    parents: dict[str, set] = {}
    t_start = time.perf_counter()

    def _name(ev) -> str:
        f = getattr(ev.data.get("dispatcher"), "py_func", None)
        return f"{f.__module__}.{f.__qualname__}" if f is not None else "?"

    class Listener(event.Listener):
        def on_start(self, ev):
            name = _name(ev)
            if stack:
                parents.setdefault(name, set()).add(stack[-1])
            stack.append(name)
            ev.data["t0"] = time.perf_counter()

        def on_end(self, ev):
            stack.pop()
            dt = time.perf_counter() - ev.data["t0"]
            name = _name(ev)
            times[name] = times.get(name, 0.0) + dt
            if not stack:
                outer[0] += dt
                tops.append((ev.data["t0"] - t_start, dt, name))

    event.register("numba:compile", Listener())
    from comparisons.compare import run_compare
    from fidelity.config import load_scenario

    sc = load_scenario("didymos-stable")
    if days is not None:
        sc = sc.with_overrides({"run.days": days})
    out = Path(tempfile.mkdtemp(prefix="bench-first-run-out-"))
    t0 = time.perf_counter()
    run_compare(sc, out)
    wall = time.perf_counter() - t0
    print(f"cold comparison in-process: {wall:.1f} s wall, {outer[0]:.1f} s in outermost numba compiles")
    print("by dispatcher (inclusive of nested compiles; called from):")
    for name, dt in sorted(times.items(), key=lambda kv: -kv[1])[:25]:
        via = sorted(parents.get(name, ()))
        print(f"  {dt:7.2f} s  {name}" + (f"   <- {', '.join(p.rsplit('.', 1)[-1] for p in via[:3])}" if via else ""))
    print("outermost compiles in time order (start after the comparison began, duration):")
    for t0, dt, name in tops:
        if dt >= 0.3:
            print(f"  at {t0:6.1f} s  {dt:6.2f} s  {name}")
    shutil.rmtree(out, ignore_errors=True)
    shutil.rmtree(cache, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="cold runs, each with a new empty cache")
    ap.add_argument("--days", type=float, default=None, help="run length (default: compare's 2 yr)")
    ap.add_argument("--breakdown", action="store_true", help="compile time per dispatcher instead")
    a = ap.parse_args()
    if a.breakdown:
        breakdown(a.days)
        return
    work = Path(tempfile.mkdtemp(prefix="bench-first-run-"))
    cold = []
    cache = None
    for k in range(a.repeats):
        if cache is not None:
            shutil.rmtree(cache, ignore_errors=True)
        cache = work / f"cache{k}"
        cache.mkdir()
        cold.append(one(cache, work / "out", a.days))
        print(f"cold run {k + 1}: {cold[-1]:.1f} s", flush=True)
    warm = one(cache, work / "out", a.days)
    print(f"warm run: {warm:.1f} s")
    med = statistics.median(cold)
    print(f"median cold: {med:.1f} s (target < 45 s); warm {warm:.1f} s; compilation ~{med - warm:.1f} s "
          f"(cold/warm {med / warm:.2f})")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
