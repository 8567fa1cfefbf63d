"""The cold-cache warm-up of a comparison (fidelity.warmup): cache detection, the child's work,
switches."""

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fidelity import warmup
from fidelity.config import load_scenario


def test_is_cached_tells_a_new_kernel_from_a_compiled_one(tmp_path, monkeypatch):
    """A cached dispatcher that was never compiled has no cache entry; after one call it has one
    for this CPU (the index numba itself reads)."""
    mod = tmp_path / "warm_probe_mod.py"
    mod.write_text("from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return 2.0 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    m = importlib.import_module("warm_probe_mod")
    assert warmup.is_cached(m.f) is False
    assert m.f(1.5) == 3.0
    assert warmup.is_cached(m.f) is True
    assert warmup.is_cached(len) is None            # not a numba dispatcher: unknown


def test_start_does_nothing_when_switched_off_or_warm(monkeypatch):
    from fidelity.setup import build_setup

    sc = load_scenario("didymos-stable").with_overrides({"run.days": 0.1})
    built = build_setup(sc, "simple")
    monkeypatch.setenv("FIDELITY_WARMUP", "0")
    assert not warmup.enabled()
    assert not warmup.start(built, sc, "simple").started
    monkeypatch.setenv("FIDELITY_WARMUP", "1")
    from fidelity.run import run_scenario

    run_scenario(sc, "simple", setup=built)         # compiles (or loads) the simple chunk driver
    assert warmup.is_cached(built[1].chunk_driver) is True
    w = warmup.start(built, sc, "simple")
    assert not w.started and w.wait() is False       # warm cache: no child


def test_child_runs_the_callers_scenario_shortened():
    """What the child rebuilds from start()'s payload is the caller's scenario and model: the same
    fingerprint once the run length is put back, the same options, and three output samples."""
    sc = load_scenario("didymos-post-dart").with_overrides({"dissipation.qk_secondary": 3.0e4,
                                                            "run.output_cadence_s": 900.0})
    short, model, opts = warmup.child_run(warmup.payload_for(sc, "hifi", {"gravity_kernel": "general"}))
    assert model == "hifi" and opts == {"gravity_kernel": "general"}
    assert short.run.duration_s == pytest.approx(3 * 900.0)
    assert sc.run.years is None   # the scenario's length is run.days (60 d)
    restored = short.with_overrides({"run.days": sc.run.days})
    assert restored.fingerprint() == sc.fingerprint()


@pytest.mark.slow
def test_child_fills_an_empty_cache(tmp_path):
    """``python -m fidelity.warmup`` on an empty NUMBA_CACHE_DIR leaves the model's chunk driver in
    that cache (slow: it compiles the simple model from scratch)."""
    payload = warmup.payload_for(load_scenario("didymos-stable"), "simple")
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), FIDELITY_WARMUP="0",
               PYTHONPATH=os.pathsep.join([str(root)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    proc = subprocess.run([sys.executable, "-m", "fidelity.warmup"], input=payload.encode(), env=env,
                          capture_output=True, timeout=600)
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]
    names = [p.name for p in tmp_path.rglob("*.nbi")]
    assert any(n.startswith("simple_driver.simple_chunk") for n in names), names
