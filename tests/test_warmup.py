"""comparisons/warmup.py starts nothing when it cannot help (results never depend on it)."""
from comparisons import warmup
from fidelity.config import load_scenario


def test_disabled_by_environment(monkeypatch):
    monkeypatch.setenv("FIDELITY_NO_WARMUP", "1")
    assert warmup.start(load_scenario("didymos-stable"), "simple") is None


def test_only_the_simple_model_is_warmed(monkeypatch):
    monkeypatch.delenv("FIDELITY_NO_WARMUP", raising=False)
    assert warmup.start(load_scenario("didymos-stable"), "hifi") is None
    warmup.finish(None)            # no process: returns at once
