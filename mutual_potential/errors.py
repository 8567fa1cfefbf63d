"""The specification error of mutual_potential and the two field checks every spec uses."""
from __future__ import annotations

import math


class SpecError(ValueError):
    """Invalid system / dissipation / model specification.

    ``field``: the dotted spec field at fault (``"tides.qk_primary"``), when one is; the message
    starts with it."""

    def __init__(self, message: str, field: str | None = None):
        self.field = field
        super().__init__(message)


def check_choice(name: str, value, allowed) -> None:
    """SpecError naming ``name`` unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise SpecError(f"{name} must be one of {allowed}, got {value!r}", name)


def check_positive(name: str, value) -> None:
    """SpecError naming ``name`` unless ``value`` is a finite number > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(f"{name} must be a number, got {value!r}", name) from None
    if not math.isfinite(v) or v <= 0.0:
        raise SpecError(f"{name} must be finite and > 0, got {value!r}", name)
