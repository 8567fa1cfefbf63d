"""Envelope of a run: min / max / mean of selected output columns per fixed time window.

The paper's long-term figures (Meyer+23 Figs. 5-9: 200-yr histories of the libration, the Euler
angles, a, e and the energies) show the envelope of quantities that oscillate at the orbital
(11.9 h) and free-libration (16.3 h, note §F) periods; 10^7 samples of a 200-yr run at the 600-s
cadence reduce to ~10^4 windows of a few days without losing what those figures show.

Definition (one implementation, used by ``fidelity run`` for ``envelope.parquet``, by the studies
and by ``comparisons.metrics``): window ``k`` is ``[t0 + k W, t0 + (k+1) W)``; a sample at time t
belongs to window ``k = floor((t - t0) / W)``. With ``t_end_s`` given, the index is capped at the
last window ``K - 1``, ``K = ceil((t_end - t0) / W)`` (so a run whose length is a whole number of
windows does not end with a one-sample window holding only its end sample); that window then ends
at ``t_end_s``. For each window with at least one sample and each column c the reducer returns
``c_min, c_max`` (exact) and ``c_mean`` = (sum of the samples, added in time order) / n. Windows
without samples produce no row. A NaN sample makes that window's min, max and mean NaN.

Because every sample is added in time order into the open window's running min/max/sum, the result
is a pure function of the samples: splitting them into chunks (any cut points, also mid-window)
gives bit-identical output (tests/test_envelope.py). The per-sample loop is a compiled kernel
(:func:`_envelope_kernel`, numba).

Output columns (SI like the base columns): ``t_start_s, t_end_s, t_mid_s`` (window bounds and
middle), ``t_first_s, t_last_s`` (first and last sample in the window, useful for the possibly
partial first and last windows), ``n_samples``, then ``c_min, c_max, c_mean`` for each column c.

``DIR/envelope.parquet`` is written atomically (temporary name + ``os.replace``) by
:func:`write_envelope_atomic`; its schema metadata holds the window length and origin.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from numba import njit

__all__ = [
    "ENVELOPE_BASE_COLUMNS",
    "DEFAULT_ENVELOPE_WINDOW_S",
    "EnvelopeReducer",
    "envelope_column_names",
    "envelope_of",
    "concat_envelopes",
    "empty_envelope",
    "write_envelope_atomic",
    "read_envelope",
]

#: Output columns reduced per window: Euler angles (note §E.6), libration (§E.7), the energies
#: (§E.9), osculating a and e (§E.8) and the separation — the quantities of Meyer+23 Figs. 5-9.
ENVELOPE_BASE_COLUMNS: tuple[str, ...] = (
    "roll_rad", "pitch_rad", "yaw_rad", "libration_rad", "libration_signed_rad",
    "energy_orbit_J", "energy_secondary_J", "energy_primary_J", "energy_free_J", "energy_total_J",
    "energy_excess_J", "a_m", "e", "separation_m",
)

#: Default window [s]: 5 days. Longer than the beat period of the forced (orbital, 11.92 h) and free
#: (16.3 h, note §F) libration modes, 1/(1/11.92 h - 1/16.31 h) = 44 h, so every window sees the
#: full sum of both modes and its max is the libration amplitude (note §E.7); short against the
#: tidal damping (decades, Meyer+23 §6). 200 yr -> 14 610 windows, a few MB. Same value and reason
#: as the comparison envelope (comparisons.metrics.DEFAULT_WINDOW_S).
DEFAULT_ENVELOPE_WINDOW_S = 5.0 * 86400.0

_TIME_COLUMNS = ("t_start_s", "t_end_s", "t_mid_s", "t_first_s", "t_last_s")
_NO_CAP = np.iinfo(np.int64).max


def envelope_column_names(columns: Sequence[str] = ENVELOPE_BASE_COLUMNS) -> tuple[str, ...]:
    """Column names of an envelope table over base ``columns`` (module docstring)."""
    out = list(_TIME_COLUMNS) + ["n_samples"]
    for c in columns:
        out += [f"{c}_min", f"{c}_max", f"{c}_mean"]
    return tuple(out)


@njit(cache=True)
def _envelope_kernel(t, V, t0, w, k_cap, ck, cn, ct, cmin, cmax, csum, ok, on, ot, omin, omax, osum):
    """Add samples ``t`` (n,) [s], values ``V`` (m, n) to the open window; emit completed windows.

    Window index of a sample: ``k = min(floor((t - t0) / w), k_cap)``. The open window's state is
    carried in ``ck`` (index, -1 = none), ``cn`` (count), ``ct`` (first, last sample time) and
    ``cmin, cmax, csum`` (m,). Completed windows go to rows 0.. of ``ok, on, ot (r, 2), omin,
    omax, osum (r, m)``; returns the number of rows written. Samples must be time-ordered.
    """
    m = V.shape[0]
    n_out = 0
    for i in range(t.size):
        k = np.int64(math.floor((t[i] - t0) / w))
        if k > k_cap:
            k = k_cap
        if k != ck[0]:
            if cn[0] > 0:
                ok[n_out] = ck[0]
                on[n_out] = cn[0]
                ot[n_out, 0] = ct[0]
                ot[n_out, 1] = ct[1]
                for j in range(m):
                    omin[n_out, j] = cmin[j]
                    omax[n_out, j] = cmax[j]
                    osum[n_out, j] = csum[j]
                n_out += 1
            ck[0] = k
            cn[0] = 0
        if cn[0] == 0:
            ct[0] = t[i]
            for j in range(m):
                v = V[j, i]
                cmin[j] = v
                cmax[j] = v
                csum[j] = v
        else:
            for j in range(m):
                v = V[j, i]
                # NaN propagates: once cmin is NaN no comparison replaces it (v < NaN is False)
                if v < cmin[j] or v != v:
                    cmin[j] = v
                if v > cmax[j] or v != v:
                    cmax[j] = v
                csum[j] += v
        cn[0] += 1
        ct[1] = t[i]
    return n_out


class EnvelopeReducer:
    """Streaming min / max / mean of ``columns`` per window of ``window_s`` [s] from ``t0_s`` [s].

    ``update(t, cols)`` adds time-ordered samples (``cols[c]`` (n,) for every c of ``columns``) and
    returns the windows completed by them (possibly zero rows); ``finish()`` returns the last
    (open) window, after which the reducer is spent. ``t_end_s`` (optional, > t0) closes the last
    window at the run's end (module docstring). :meth:`get_state`/:meth:`from_state` give a
    bit-exact JSON-safe snapshot of the open window (floats as ``float.hex``), so a resumed run
    continues the same windows.
    """

    def __init__(self, window_s: float, t0_s: float = 0.0, columns: Sequence[str] = ENVELOPE_BASE_COLUMNS,
                 t_end_s: float | None = None):
        window_s, t0_s = float(window_s), float(t0_s)
        if not (math.isfinite(window_s) and window_s > 0.0):
            raise ValueError(f"envelope window must be a finite number > 0 s, got {window_s!r}")
        if not math.isfinite(t0_s):
            raise ValueError(f"envelope origin t0_s must be finite, got {t0_s!r}")
        self.window_s, self.t0_s = window_s, t0_s
        self.columns = tuple(columns)
        if not self.columns:
            raise ValueError("an envelope needs at least one column")
        self.t_end_s = None if t_end_s is None else float(t_end_s)
        if self.t_end_s is not None:
            if not self.t_end_s > t0_s:
                raise ValueError(f"t_end_s = {t_end_s!r} must be after t0_s = {t0_s!r}")
            # 1e-9: a duration that is a whole number of windows up to round-off counts as whole
            self.n_windows = max(1, int(math.ceil((self.t_end_s - t0_s) / window_s - 1e-9)))
            self._k_cap = self.n_windows - 1
        else:
            self.n_windows = None
            self._k_cap = _NO_CAP
        m = len(self.columns)
        self._ck = np.full(1, -1, dtype=np.int64)
        self._cn = np.zeros(1, dtype=np.int64)
        self._ct = np.zeros(2)
        self._cmin, self._cmax, self._csum = np.zeros(m), np.zeros(m), np.zeros(m)
        self._t_last = -math.inf
        self._done = False

    # ----------------------------------------------------------------------------- streaming

    def update(self, t: np.ndarray, cols: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Add samples; return the completed windows (dict of (r,) arrays, r >= 0)."""
        if self._done:
            raise RuntimeError("EnvelopeReducer.update after finish()")
        t = np.ascontiguousarray(t, dtype=np.float64).reshape(-1)
        missing = [c for c in self.columns if c not in cols]
        if missing:
            raise KeyError(f"envelope columns missing from the samples: {missing}")
        if t.size == 0:
            return empty_envelope(self.columns)
        if not np.all(np.isfinite(t)):
            raise ValueError("envelope: sample times must be finite")
        if t[0] < self._t_last or (t.size > 1 and np.any(np.diff(t) < 0.0)):
            raise ValueError("envelope: sample times must be non-decreasing (also across updates)")
        if t[0] < self.t0_s:
            raise ValueError(f"envelope: sample at t = {t[0]!r} s before the origin t0_s = {self.t0_s!r} s")
        V = np.empty((len(self.columns), t.size))
        for j, c in enumerate(self.columns):
            v = np.asarray(cols[c], dtype=np.float64).reshape(-1)
            if v.size != t.size:
                raise ValueError(f"envelope: column '{c}' has {v.size} values for {t.size} times")
            V[j] = v
        r = t.size
        ok, on = np.empty(r, np.int64), np.empty(r, np.int64)
        ot, omin, omax, osum = np.empty((r, 2)), np.empty((r, V.shape[0])), np.empty((r, V.shape[0])), \
            np.empty((r, V.shape[0]))
        n = _envelope_kernel(t, V, self.t0_s, self.window_s, self._k_cap, self._ck, self._cn, self._ct,
                             self._cmin, self._cmax, self._csum, ok, on, ot, omin, omax, osum)
        self._t_last = float(t[-1])
        return self._rows(ok[:n], on[:n], ot[:n], omin[:n], omax[:n], osum[:n])

    def finish(self) -> dict[str, np.ndarray]:
        """The last (open) window (zero or one row); the reducer accepts no more samples."""
        self._done = True
        if self._cn[0] == 0:
            return empty_envelope(self.columns)
        out = self._rows(self._ck.copy(), self._cn.copy(), self._ct[None, :].copy(), self._cmin[None, :].copy(),
                         self._cmax[None, :].copy(), self._csum[None, :].copy())
        self._cn[0] = 0
        return out

    def _rows(self, k, n, tt, mn, mx, sm) -> dict[str, np.ndarray]:
        start = self.t0_s + k * self.window_s
        end = self.t0_s + (k + 1) * self.window_s
        if self.t_end_s is not None:
            end = np.where(k == self._k_cap, self.t_end_s, end)
        out = {"t_start_s": start, "t_end_s": end, "t_mid_s": 0.5 * (start + end),
               "t_first_s": tt[:, 0].copy(), "t_last_s": tt[:, 1].copy(), "n_samples": n.astype(np.int64)}
        for j, c in enumerate(self.columns):
            out[f"{c}_min"] = mn[:, j].copy()
            out[f"{c}_max"] = mx[:, j].copy()
            out[f"{c}_mean"] = sm[:, j] / n
        return out

    # ----------------------------------------------------------------------------- snapshot

    def get_state(self) -> dict:
        """JSON-safe, bit-exact snapshot (configuration + the open window)."""
        hx = lambda a: [float(x).hex() for x in np.asarray(a, float).ravel()]  # noqa: E731
        return {"window_s": self.window_s.hex(), "t0_s": self.t0_s.hex(),
                "t_end_s": None if self.t_end_s is None else self.t_end_s.hex(), "columns": list(self.columns),
                "k": int(self._ck[0]), "n": int(self._cn[0]), "t": hx(self._ct), "min": hx(self._cmin),
                "max": hx(self._cmax), "sum": hx(self._csum),
                "t_last": None if not math.isfinite(self._t_last) else self._t_last.hex()}

    @classmethod
    def from_state(cls, state: Mapping) -> "EnvelopeReducer":
        """Inverse of :meth:`get_state`."""
        fh = float.fromhex
        r = cls(fh(state["window_s"]), fh(state["t0_s"]), state["columns"],
                None if state["t_end_s"] is None else fh(state["t_end_s"]))
        r._ck[0], r._cn[0] = int(state["k"]), int(state["n"])
        for name, arr in (("t", r._ct), ("min", r._cmin), ("max", r._cmax), ("sum", r._csum)):
            arr[:] = [fh(x) for x in state[name]]
        r._t_last = -math.inf if state["t_last"] is None else fh(state["t_last"])
        return r


def empty_envelope(columns: Sequence[str] = ENVELOPE_BASE_COLUMNS) -> dict[str, np.ndarray]:
    """An envelope table with no rows."""
    return {c: np.empty(0, dtype=np.int64 if c == "n_samples" else np.float64) for c in envelope_column_names(columns)}


def concat_envelopes(parts, columns: Sequence[str] = ENVELOPE_BASE_COLUMNS) -> dict[str, np.ndarray]:
    """Row-wise concatenation of envelope tables (e.g. every ``update`` result plus ``finish``)."""
    parts = [p for p in parts if p["t_start_s"].size]
    if not parts:
        return empty_envelope(columns)
    return {c: np.concatenate([p[c] for p in parts]) for c in envelope_column_names(columns)}


def envelope_of(t: np.ndarray, cols: Mapping[str, np.ndarray], window_s: float, t0_s: float = 0.0,
                columns: Sequence[str] = ENVELOPE_BASE_COLUMNS, t_end_s: float | None = None) -> dict[str, np.ndarray]:
    """Envelope of samples held in memory (one update + finish of :class:`EnvelopeReducer`)."""
    r = EnvelopeReducer(window_s, t0_s, columns, t_end_s)
    return concat_envelopes([r.update(t, cols), r.finish()], columns)


# --------------------------------------------------------------------------------------------- file


def write_envelope_atomic(path: str | os.PathLike, env: Mapping[str, np.ndarray], *, window_s: float,
                          t0_s: float = 0.0, columns: Sequence[str] = ENVELOPE_BASE_COLUMNS) -> Path:
    """Write an envelope table as Parquet via a temporary name and ``os.replace``.

    Field metadata give each column's unit (that of its base column: a catalogue column, or the
    power column of an effect registered from outside the package); the schema metadata give
    ``window_s``, ``t0_s`` and the base columns.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from fidelity.io_util import atomic_path
    from mutual_potential.columns import registered_column

    path = Path(path)
    fields, arrays = [], []
    for name in envelope_column_names(columns):
        if name == "n_samples":
            fields.append(pa.field(name, pa.int64(), metadata={"unit": "1", "description": "samples in the window"}))
            arrays.append(pa.array(np.asarray(env[name], dtype=np.int64)))
            continue
        if name in _TIME_COLUMNS:
            unit, desc = "s", name.replace("_s", "").replace("_", " ") + " of the window"
        else:
            base, stat = name.rsplit("_", 1)
            col = registered_column(base)   # a catalogue column or an extra effect's power column
            unit = col.unit if col is not None else ""
            desc = f"{stat} of {base} over the window"
        fields.append(pa.field(name, pa.float64(), metadata={"unit": unit, "description": desc}))
        arrays.append(pa.array(np.asarray(env[name], dtype=np.float64)))
    meta = {"units": "SI", "contract": "fidelity envelope (fidelity/envelope.py)",
            "envelope": json.dumps({"window_s": float(window_s), "t0_s": float(t0_s), "columns": list(columns)})}
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return path


def read_envelope(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict]:
    """Read ``envelope.parquet``: (columns as numpy arrays, {"window_s", "t0_s", "columns"})."""
    import pyarrow.parquet as pq

    tb = pq.read_table(path)
    meta = json.loads((tb.schema.metadata or {}).get(b"envelope", b"{}"))
    return {c: tb.column(c).to_numpy() for c in tb.column_names}, meta
