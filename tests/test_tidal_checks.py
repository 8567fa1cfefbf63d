"""The independent tidal checks (fidelity/checks/external.py) catch a wrong tidal prefactor; the
energy identity of note §B.4 cannot (both of its sides use the same K).

The prefactor is corrupted as GUBAS's integer division does (3/2 -> 1, note §I item 2, i.e. K x 2/3)
by wrapping ``mutual_potential.kernels.tides.tide_coefficient``, which assembles K for both models.
"""

import pytest

from fidelity.checks import load_thresholds, registered_checks
from fidelity.checks.core import CheckContext


def _value(name):
    out = registered_checks()[name].func(CheckContext("ci"))
    return out[0] if isinstance(out, tuple) else out


@pytest.fixture
def wrong_prefactor(monkeypatch):
    import mutual_potential.kernels.tides as T

    orig = T.tide_coefficient
    monkeypatch.setattr(T, "tide_coefficient", lambda *a, **k: orig(*a, **k) * (2.0 / 3.0))


@pytest.mark.parametrize("name", ["tides.gamma0.note_b1", "tides.gamma0.test_vector", "tides.goldreich_sari.simple",
                                  "tides.goldreich_sari.hifi"])
def test_independent_checks_pass_and_catch_wrong_prefactor(name, monkeypatch):
    import mutual_potential.kernels.tides as T

    limit = load_thresholds()[name].value
    assert _value(name) <= limit
    orig = T.tide_coefficient
    monkeypatch.setattr(T, "tide_coefficient", lambda *a, **k: orig(*a, **k) * (2.0 / 3.0))
    bad = _value(name)
    assert bad > limit
    assert bad == pytest.approx(1.0 / 3.0, rel=1e-3)  # |2/3 - 1|: the measured torque / rate scales with K


def test_energy_identity_is_blind_to_the_prefactor(wrong_prefactor):
    """Documents why the independent checks exist: with K x 2/3 the identity still passes."""
    name = "tides.energy_identity.hifi"
    assert _value(name) <= load_thresholds()[name].value
