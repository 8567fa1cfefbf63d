"""The specification error of mutual_potential and the two field checks every spec uses."""
from __future__ import annotations

import functools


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
    """SpecError naming ``name`` unless ``value`` is a finite number > 0 (the check of
    mutual_potential.bodies, raised as a SpecError with ``field`` = name)."""
    from .bodies import _positive

    _positive(name, value, functools.partial(SpecError, field=name))
