"""What a recording holds over time: the whole-run envelope plus full-rate windows (issue 9).

A 200-yr run at the 600-s cadence has 1.05e7 samples per model; recorded at full rate that is tens
of GB of MCAP/Rerun data, which no viewer opens comfortably. A :class:`RecordingPlan` therefore
splits the run into

* the **envelope** of the whole run: min / max / mean of the Euler angles, libration, energies,
  a, e and separation per window of ``envelope_window_s`` (default 5 d, the envelope definition of
  :mod:`fidelity.envelope`; longer than the 44-h beat of the forced and free libration, so each
  window's max is the libration amplitude), plus one body pose per window (the first sample), so
  the 3-D views move through the whole run;
* **full-rate windows**: every sample of the first ``first_s`` and of the last ``last_s`` of the
  planned run (default 10 d each: ~20 orbits, enough to see the forced and free libration and
  their 44-h beat at the output cadence).

A run not longer than ``first_s + last_s`` (or ``full_rate_all=True``) is recorded at full rate
throughout, with the envelope beside it. Times are seconds since t = 0 of the run; ``epoch_ns`` is
the calendar time of t = 0 (ns since 1970-01-01 UTC) used for MCAP log times.
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass

import numpy as np

from .columns import RecordError

__all__ = ["RecordingPlan", "DEFAULT_FULL_RATE_DAYS", "DEFAULT_EPOCH", "parse_epoch", "parse_full_rate_days"]

#: Longest run [s] whose MCAP log times are real simulated nanoseconds. Foxglove Studio 1.48 refuses
#: to preload (and so to plot) a file whose log times span more than 0.9 * 2**53 ns = 93.8 days
#: ("Time range is too long to be supported", its BlockLoader); longer runs are recorded with one
#: MCAP second per simulated day (:attr:`RecordingPlan.mcap_time_scale`).
FOXGLOVE_MAX_SPAN_S = 90 * 86400.0
#: Simulated seconds per MCAP second for runs longer than FOXGLOVE_MAX_SPAN_S: one day.
LONG_RUN_TIME_SCALE = 86400.0
#: Default length of each full-rate window [d] (first and last days of the run).
DEFAULT_FULL_RATE_DAYS = 10.0
#: Default calendar time of t = 0: the DART impact on Dimorphos, 2022-09-26 23:14:24 UTC (Daly et al.
#: 2023, Nature 616, 443), since the scenarios' t = 0 is right after the impact.
DEFAULT_EPOCH = "2022-09-26T23:14:24Z"
_DAY_S = 86400.0


def parse_epoch(text: str | None) -> int:
    """ISO-8601 date/time (``2022-09-26T23:14:24Z``, ``2022-09-26``; naive times are UTC) or ``unix``
    (1970-01-01, i.e. log time = simulation time) -> ns since 1970-01-01 UTC (>= 0)."""
    if text is None:
        text = DEFAULT_EPOCH
    s = str(text).strip()
    if s.lower() in ("unix", "1970", "0"):
        return 0
    from fidelity.epoch import parse_epoch as _parse_iso   # the one ISO-8601 parser (fidelity/epoch.py)

    try:
        d = _parse_iso(s)
    except ValueError:
        raise RecordError(f"epoch {text!r} is not an ISO-8601 date/time (e.g. {DEFAULT_EPOCH}) or 'unix'") from None
    delta = d - _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc)
    ns = (delta.days * 86400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000
    if ns < 0:
        raise RecordError(f"epoch {text!r} is before 1970-01-01 (MCAP log times are unsigned)")
    return ns


def parse_full_rate_days(text: str | None) -> tuple[float, float] | None:
    """``"10"`` -> (10, 10); ``"10,5"`` -> (first 10 d, last 5 d); ``"all"`` -> None (everything
    at full rate). Days must be finite and >= 0 (0: envelope only for that end)."""
    if text is None:
        return (DEFAULT_FULL_RATE_DAYS, DEFAULT_FULL_RATE_DAYS)
    s = str(text).strip().lower()
    if s == "all":
        return None
    parts = s.split(",")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) not in (1, 2) or not all(math.isfinite(v) and v >= 0.0 for v in vals):
        raise RecordError(f"full-rate days {text!r}: give D, FIRST,LAST (days >= 0) or 'all'")
    return (vals[0], vals[-1])


@dataclass(frozen=True)
class RecordingPlan:
    """Envelope + full-rate windows of one recording (module docstring). All times in s."""

    duration_s: float
    envelope_window_s: float
    first_s: float = DEFAULT_FULL_RATE_DAYS * _DAY_S
    last_s: float = DEFAULT_FULL_RATE_DAYS * _DAY_S
    full_rate_all: bool = False
    epoch_ns: int = 0

    def __post_init__(self):
        for name in ("duration_s", "envelope_window_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise RecordError(f"RecordingPlan.{name} must be a finite number > 0 s, got {v!r}")
        for name in ("first_s", "last_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise RecordError(f"RecordingPlan.{name} must be a finite number >= 0 s, got {v!r}")
        if not isinstance(self.epoch_ns, int) or self.epoch_ns < 0:
            raise RecordError(f"RecordingPlan.epoch_ns must be an int >= 0, got {self.epoch_ns!r}")

    @classmethod
    def for_run(cls, duration_s: float, envelope_window_s: float, full_rate_days: tuple[float, float] | None =
                (DEFAULT_FULL_RATE_DAYS, DEFAULT_FULL_RATE_DAYS), epoch_ns: int = 0) -> "RecordingPlan":
        """Plan from the run length, the envelope window and :func:`parse_full_rate_days`'s result."""
        if full_rate_days is None:
            return cls(float(duration_s), float(envelope_window_s), 0.0, 0.0, True, int(epoch_ns))
        return cls(float(duration_s), float(envelope_window_s), full_rate_days[0] * _DAY_S,
                   full_rate_days[1] * _DAY_S, False, int(epoch_ns))

    @property
    def windowed(self) -> bool:
        """True if only parts of the run are recorded at full rate."""
        return not self.full_rate_all and self.first_s + self.last_s < self.duration_s

    @property
    def windows(self) -> tuple[tuple[str, float, float], ...]:
        """Full-rate windows ``(name, start_s, end_s)``: the whole run, or the first / last days."""
        if not self.windowed:
            return (("whole run", 0.0, self.duration_s),)
        out = []
        if self.first_s > 0:
            out.append((f"first {self.first_s / _DAY_S:g} d", 0.0, self.first_s))
        if self.last_s > 0:
            out.append((f"last {self.last_s / _DAY_S:g} d", self.duration_s - self.last_s, self.duration_s))
        return tuple(out)

    @property
    def mcap_time_scale(self) -> float:
        """Simulated seconds per second of MCAP log time: 1 (log time = epoch + t) for runs up to
        :data:`FOXGLOVE_MAX_SPAN_S`, else :data:`LONG_RUN_TIME_SCALE` (one MCAP second = one
        simulated day; log time = epoch + t / 86400), so that Foxglove can plot the whole run."""
        return 1.0 if self.duration_s <= FOXGLOVE_MAX_SPAN_S else LONG_RUN_TIME_SCALE

    def full_rate_mask(self, t: np.ndarray) -> np.ndarray:
        """Boolean mask of the samples at times ``t`` [s] recorded at full rate."""
        t = np.asarray(t, dtype=np.float64)
        if not self.windowed:
            return np.ones(t.shape, dtype=bool)
        first = (t <= self.first_s) if self.first_s > 0 else np.zeros(t.shape, dtype=bool)
        last = (t >= self.duration_s - self.last_s) if self.last_s > 0 else np.zeros(t.shape, dtype=bool)
        return first | last

    def describe(self) -> str:
        """One line for metadata and printed summaries."""
        w = self.envelope_window_s / _DAY_S
        if not self.windowed:
            return f"full rate over the whole run; envelope per {w:g}-d window"
        return (f"envelope per {w:g}-d window over the whole run; full rate in "
                + " and ".join(n for n, _, _ in self.windows))
