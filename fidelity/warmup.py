"""Compile the next model's kernels in a second process while this one runs the first model.

On a cold numba cache (the first command after ``pip install .``) most of a comparison's wall time
is compilation, and the two models' kernels are compiled one after the other on one core:
``fidelity compare`` runs the simple model, then the high-fidelity one, whose chunk driver,
right-hand side and first-step kernels take about 20 s to compile. :func:`start` launches
``python -m fidelity.warmup`` on the other core: it builds the same scenario and model (same
options, so the same argument types and therefore the same cache entries) and integrates a few
samples, which compiles those kernels and writes them to the numba cache. Before its own run of
that model the caller :meth:`Warmup.wait` s for the child; the run then loads the kernels from the
cache (numba looks the cache up when a dispatcher first meets a signature) instead of compiling
them.

It changes no result: the child writes nothing but numba's cache files (numba writes each through
a temporary file and a rename, so two processes compiling the same kernel are safe), and a kernel
loaded from the cache is the one that would have been compiled. It is skipped when the model's
chunk driver is already in the cache for this machine (a warm cache: nothing to gain), when JIT
compilation or caching is off, and when ``FIDELITY_WARMUP=0``. A child that fails or is slow costs
nothing but its CPU time: :meth:`Warmup.wait` gives up after ``timeout`` seconds and the run compiles
what it needs itself; the child is killed when the caller stops (Ctrl-C, error).
"""

from __future__ import annotations

import atexit
import json
import os
import subprocess
import sys
from typing import Any

from fidelity.io_util import env_switch

__all__ = ["Warmup", "start", "enabled", "is_cached"]

WAIT_TIMEOUT_S = 300.0   # longest wait for a child before the run compiles on its own [s]


def enabled() -> bool:
    """True unless the environment sets ``FIDELITY_WARMUP`` to 0/false/no/off, or numba's JIT is
    disabled (``NUMBA_DISABLE_JIT``)."""
    if not env_switch("FIDELITY_WARMUP"):
        return False
    try:
        from numba.core import config
        return not config.DISABLE_JIT
    except Exception:  # noqa: BLE001 - no numba config: nothing to warm
        return False


def is_cached(dispatcher) -> bool | None:
    """Whether numba's on-disk cache holds a compiled version of ``dispatcher`` (a numba
    dispatcher) for this machine's CPU and the current source; None when that cannot be told (not a
    caching dispatcher)."""
    cache = getattr(dispatcher, "_cache", None)
    cache_file = getattr(cache, "_cache_file", None)
    if cache_file is None:
        return None
    try:
        index = cache_file._load_index()            # {} when missing or stale for this source
        magic = dispatcher.targetctx.codegen().magic_tuple()
    except Exception:  # noqa: BLE001 - numba internals moved: treat as unknown
        return None
    return any(isinstance(k, tuple) and len(k) > 1 and k[1] == magic for k in index)


class Warmup:
    """A warm-up child started by :func:`start` (``proc`` None when none was started)."""

    def __init__(self, proc: subprocess.Popen | None = None):
        self.proc = proc

    @property
    def started(self) -> bool:
        return self.proc is not None

    def wait(self, timeout: float = WAIT_TIMEOUT_S) -> bool:
        """Wait for the child (at most ``timeout`` s); True if it finished successfully. A child
        still running after the timeout is killed (the run then compiles on its own)."""
        if self.proc is None:
            return False
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            return False
        return rc == 0

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def start(setup_and_model, scenario, model: str, model_options: dict | None = None) -> Warmup:
    """Launch the warm-up child for ``model`` on ``scenario`` (module docstring) unless it would
    gain nothing; ``setup_and_model``: the caller's (Setup, Model) of that model, whose chunk driver
    is looked up in the cache."""
    if not enabled():
        return Warmup()
    drv = getattr(setup_and_model[1], "chunk_driver", None)
    if drv is None or is_cached(drv) is not False:
        return Warmup()   # warm, or not a cached dispatcher: nothing to gain
    payload = payload_for(scenario, model, model_options)
    env = dict(os.environ, FIDELITY_PIPELINE="0", FIDELITY_WARMUP="0")
    try:
        proc = subprocess.Popen([sys.executable, "-m", "fidelity.warmup"], stdin=subprocess.PIPE,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        proc.stdin.write(payload.encode())
        proc.stdin.close()
    except OSError:
        return Warmup()
    w = Warmup(proc)
    atexit.register(w.kill)   # never outlives the caller, whatever path it leaves by
    return w


def payload_for(scenario, model: str, model_options: dict | None = None) -> str:
    """What the child reads on stdin (JSON): the scenario, its source and base directory, the model
    and its options."""
    return json.dumps({"scenario": scenario.to_dict(), "source": scenario.source, "base_dir": scenario.base_dir,
                       "model": model, "options": model_options or {}}, default=repr)


def child_run(payload: str):
    """(scenario, model, options) the child runs for ``payload``: the caller's scenario shortened to
    three output samples (run in memory; same types, so the same compiled kernels)."""
    from fidelity.config import parse_scenario

    d: dict[str, Any] = json.loads(payload)
    sc = parse_scenario(d["scenario"], source=d.get("source", "<warmup>"), base_dir=d.get("base_dir", "."))
    short = sc.with_overrides({"run.days": 3.0 * sc.run.output_cadence_s / 86400.0})
    return short, d["model"], d.get("options") or None


if __name__ == "__main__":
    from fidelity.run import run_scenario

    _sc, _model, _opts = child_run(sys.stdin.read())
    run_scenario(_sc, _model, model_options=_opts)
