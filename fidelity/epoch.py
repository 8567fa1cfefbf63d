"""Calendar time base of a run: ``run.epoch`` = the UTC instant of t = 0.

The integrator works in seconds since t = 0 (SI inside); a scenario with ``run.epoch`` (ISO 8601,
UTC, e.g. ``"2022-09-26T23:14:00Z"``, DART's impact) lets outputs, figures and recordings show dates.
Conversions live only here (edges of the program):

* :func:`parse_epoch` — ISO 8601 text -> timezone-aware ``datetime`` in UTC (a naive time is read as
  UTC; any other offset is converted to UTC).
* :func:`to_utc` / :func:`to_iso` — seconds since the epoch -> ``datetime`` / ISO text.
* :func:`seconds_between` — seconds from the epoch to another calendar time.
* :func:`decimal_year` — a ``datetime`` as a decimal year (for plot axes).

Time scale: UTC calendar with 86 400-s days; leap seconds are ignored (one since 2016, none
between 2022 and 2026, so the dates of a post-DART run are exact to the second).
"""

from __future__ import annotations

import datetime as _dt

__all__ = ["parse_epoch", "to_utc", "to_iso", "seconds_between", "decimal_year"]


def parse_epoch(text: str) -> _dt.datetime:
    """Parse an ISO 8601 date or date-time (``2022-09-26``, ``2022-09-26T23:14:00Z``,
    ``2022-09-26T23:14:00+00:00``) into an aware UTC ``datetime``. Raises ValueError naming the text."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"expected an ISO 8601 UTC time such as '2022-09-26T23:14:00Z', got {text!r}")
    s = text.strip()
    if s.endswith(("Z", "z")):
        s = s[:-1] + "+00:00"
    try:
        t = _dt.datetime.fromisoformat(s)
    except ValueError:
        raise ValueError(f"not an ISO 8601 time: {text!r} (expected e.g. '2022-09-26T23:14:00Z')") from None
    if t.tzinfo is None:
        t = t.replace(tzinfo=_dt.timezone.utc)
    return t.astimezone(_dt.timezone.utc)


def to_utc(epoch: str | _dt.datetime, t_s: float) -> _dt.datetime:
    """UTC time of ``t_s`` seconds after ``epoch``."""
    e = parse_epoch(epoch) if isinstance(epoch, str) else epoch
    return e + _dt.timedelta(seconds=float(t_s))


def to_iso(epoch: str | _dt.datetime, t_s: float) -> str:
    """``to_utc`` as ISO 8601 text with a ``Z`` suffix, to the second."""
    return to_utc(epoch, t_s).replace(microsecond=0).isoformat().replace("+00:00", "Z")


def seconds_between(epoch: str | _dt.datetime, when: str | _dt.datetime) -> float:
    """Seconds from ``epoch`` to ``when`` (negative if ``when`` is earlier)."""
    e = parse_epoch(epoch) if isinstance(epoch, str) else epoch
    w = parse_epoch(when) if isinstance(when, str) else when
    return (w - e).total_seconds()


def decimal_year(t: _dt.datetime) -> float:
    """``t`` as a decimal year (fraction of its calendar year elapsed), for plot axes."""
    y0 = _dt.datetime(t.year, 1, 1, tzinfo=_dt.timezone.utc)
    y1 = _dt.datetime(t.year + 1, 1, 1, tzinfo=_dt.timezone.utc)
    return t.year + (t - y0).total_seconds() / (y1 - y0).total_seconds()
