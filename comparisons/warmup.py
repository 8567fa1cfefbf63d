"""Compile one model's numba kernels in a second process while the comparison builds the other one
(first run on a fresh install only).

Why: a cold ``fidelity compare`` spends about half its time compiling, strictly one function after
the other in one process, and it first builds the high-fidelity set-up (mesh validation, integrals,
the mutual potential) before it runs the simple model. On a machine with >= 2 cores the simple
model's kernels can be compiled meanwhile: :func:`start` launches ``python -m comparisons.warmup``,
which runs the same scenario for two output samples through the same code path
(:func:`fidelity.run.run_scenario`, so the same type signatures are compiled) and lets numba write
them to its on-disk cache (``cache=True``; ``NUMBA_CACHE_DIR`` is inherited). :func:`finish` waits
for it just before the main process needs those kernels, which it then loads from the cache.

Nothing is started when the cache already holds the model's chunk driver (warm install), with one
core, or with ``FIDELITY_NO_WARMUP=1``. The warm-up writes no files other than numba's cache, and any
failure in it only means the main process compiles the kernels itself: results never depend on it.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

WARM_SAMPLES = 2


def _driver_cached(model: str, model_options: dict | None) -> bool:
    """True if numba's cache already has the model's chunk driver (best effort; numba internals)."""
    try:
        if model != "simple":
            return True                     # only the simple model is warmed (see module docstring)
        form = (model_options or {}).get("formulation", "secondary-frame")
        if form == "inertial":
            from mutual_potential.kernels import simple_driver as d
            disp = d.simple_chunk
        else:
            from mutual_potential.kernels import bframe_driver as d
            disp = d.bframe_chunk_plain
        return Path(disp._cache._cache_file._index_path).exists()
    except Exception:                       # unknown numba layout: do not warm up
        return True


def start(scenario, model: str, model_options: dict | None = None):
    """Start compiling ``model``'s kernels in a child process; returns the process or None."""
    if os.environ.get("FIDELITY_NO_WARMUP", "") not in ("", "0") or (os.cpu_count() or 1) < 2:
        return None
    if _driver_cached(model, model_options):
        return None
    payload = json.dumps({"scenario": scenario.to_dict(), "base_dir": str(scenario.base_dir),
                          "source": str(scenario.source), "model": model,
                          "model_options": model_options or {}})
    try:
        proc = subprocess.Popen([sys.executable, "-m", "comparisons.warmup"], stdin=subprocess.PIPE,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        proc.stdin.write(payload.encode())
        proc.stdin.close()
        return proc
    except OSError:
        return None


def finish(proc, timeout_s: float = 600.0) -> None:
    """Wait for the warm-up process (if any); a hung one is terminated (its work is only a cache)."""
    if proc is None:
        return
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _main() -> int:
    import dataclasses

    from fidelity.config import parse_scenario
    from fidelity.run import run_scenario

    d = json.loads(sys.stdin.read())
    sc = parse_scenario(d["scenario"], source=d["source"], base_dir=d["base_dir"])
    days = WARM_SAMPLES * sc.run.output_cadence_s / 86400.0
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, years=None, days=days))
    run_scenario(sc, d["model"], model_options=d["model_options"] or None)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
