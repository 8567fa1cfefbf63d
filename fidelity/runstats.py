"""Streaming run statistics of summary.json: conservation errors, tidal bookkeeping, final metrics.

``fidelity.run`` feeds every part (or chunk) of a run, in time order, to one :class:`RunStats`, so the
summary never needs the whole table in memory. The quantities and their definitions are those of
``fidelity.output.conservation_errors`` (note §G, §E.9) and of the tidal bookkeeping (note §B.4):

* conservation: ``max |E - E0| / |E0|``, ``max |H - H0| / |H0|``, the final changes, and the same
  errors over ``|E_free(0)|`` and the orbital angular momentum ``m |R0 x V0|``; maxima over chunks
  are the maxima over all samples, so the numbers are bit-identical to the one-shot computation;
* tidal work: trapezoid quadrature ``sum 1/2 (P_k + P_(k+1)) (t_(k+1) - t_k)`` of the sampled tidal
  power ``P = -sum_i |Gamma_i| |phidot_i,perp|`` (the compiled output column ``power_tides_W``,
  mutual_potential/effects); the trapezoid between two chunks is added from the
  carried last sample. The sum is accumulated exactly (non-overlapping partials, as math.fsum) and
  rounded once, so it is bit-identical however the samples are chunked;
* final metrics: last a, e, separation and the libration amplitude max |libration| over the samples
  with ``t >= t_end - 1 yr`` (``t_end`` = time of the last sample): the accumulator keeps the time
  and |libration| of the latest year of samples (blocks older than that are dropped), so its memory
  depends on the cadence (0.8 MB at 600 s), not on the run length.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from numba import njit

from fidelity.units import YEAR_S

__all__ = ["RunStats", "tidal_power_series"]


@njit(cache=True)
def _drift_kernel(E, Hx, Hy, Hz, E0, H0x, H0y, H0z):
    """(max |E - E0|, max |H - H0|, |H - H0| of the last sample) over the samples (J, kg m^2/s)."""
    mE, mH, d = 0.0, 0.0, 0.0
    for k in range(E.size):
        e = abs(E[k] - E0)
        if e > mE:
            mE = e
        dx, dy, dz = Hx[k] - H0x, Hy[k] - H0y, Hz[k] - H0z
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d > mH:
            mH = d
    return mE, mH, d


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


#: The tides' compiled power column (mutual_potential/effects: Model.diagnostics, one column per effect).
TIDAL_POWER_COLUMN = "power_tides_W"


#: Room for the non-overlapping partial sums of the exact accumulator (a double sum needs at most
#: ~40: the exponent range over the 53-bit mantissa).
N_PARTIALS = 64


@njit(cache=True)
def _add_trapezoids(partials, n, t, P, t_prev, P_prev, has_prev):
    """Add the trapezoids 1/2 (P_k + P_(k+1)) (t_(k+1) - t_k) of samples (t, P) (and, with
    ``has_prev``, the one joining the carried sample (t_prev, P_prev)) to the exact sum held in
    ``partials[:n]`` (Shewchuk's non-overlapping partials, as Python's math.fsum); returns the new n.
    The sum is exact, so its rounding (math.fsum of the partials) does not depend on how the samples
    were split into chunks."""
    for k in range(-1 if has_prev else 0, t.size - 1):
        if k < 0:
            x = 0.5 * (P[0] + P_prev) * (t[0] - t_prev)
        else:
            x = 0.5 * (P[k + 1] + P[k]) * (t[k + 1] - t[k])
        i = 0
        for j in range(n):
            y = partials[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        partials[i] = x
        n = i + 1
    return n


def tidal_power_series(table: Mapping[str, np.ndarray]) -> np.ndarray:
    """Tidal power P [W] at every sample of ``table`` (output columns): the compiled column
    ``power_tides_W`` (the tides effect's kernel, evaluated per sample by Model.diagnostics;
    mutual_potential/effects)."""
    return _f64(table[TIDAL_POWER_COLUMN])


class RunStats:
    """Accumulates the summary statistics over time-ordered tables (module docstring).

    Parameters
    ----------
    reduced_mass : m = M_A M_B / (M_A + M_B) [kg] for the error over the orbital angular momentum.
    tides : whether the tides are on (then the tidal work is integrated from ``power_tides_W``).
    """

    def __init__(self, reduced_mass: float | None = None, tides: bool = False):
        self.reduced_mass = reduced_mass
        self.tides = bool(tides)
        self.n = 0
        self.n_drift = 0
        self.E_last = None
        self.E0 = self.H0 = self.Efree0 = self.R0 = self.V0 = None
        self.t0 = None
        self.max_dE = 0.0
        self.max_dH = 0.0
        self.last = None          # last row: dict of floats
        self.last_dH = 0.0
        self._work = np.zeros(N_PARTIALS)   # exact running sum of the tidal work (_add_trapezoids)
        self._n_work = 0
        self.P_last = None
        self.tail: list[tuple[np.ndarray, np.ndarray]] = []   # (t, |libration|) of the latest year

    def update_drift(self, table: Mapping[str, np.ndarray]) -> None:
        """Only the energy / angular-momentum drift (what :meth:`conservation` reports): needs the
        columns ``energy_total_J, energy_free_J, Hx, Hy, Hz`` and, with ``reduced_mass``, the first
        sample's ``rx_m.. vz_m_s``. :meth:`update` calls it; call one of the two, not both."""
        E = _f64(table["energy_total_J"])
        if E.size == 0:
            return
        if self.n_drift == 0:
            self.E0 = E[0]
            self.H0 = np.array([table["Hx"][0], table["Hy"][0], table["Hz"][0]], dtype=np.float64)
            self.Efree0 = table["energy_free_J"][0]
            if self.reduced_mass is not None:
                self.R0 = np.array([table["rx_m"][0], table["ry_m"][0], table["rz_m"][0]])
                self.V0 = np.array([table["vx_m_s"][0], table["vy_m_s"][0], table["vz_m_s"][0]])
        mE, mH, self.last_dH = _drift_kernel(E, _f64(table["Hx"]), _f64(table["Hy"]), _f64(table["Hz"]),
                                             float(self.E0), float(self.H0[0]), float(self.H0[1]), float(self.H0[2]))
        self.max_dE = max(self.max_dE, mE)
        self.max_dH = max(self.max_dH, mH)
        self.E_last = E[-1]
        self.n_drift += int(E.size)

    def update(self, table: Mapping[str, np.ndarray]) -> None:
        t = np.asarray(table["t_s"])
        if t.size == 0:
            return
        E = _f64(table["energy_total_J"])
        if self.n == 0:
            self.t0 = float(t[0])
        self.update_drift(table)
        self.last = {"t_s": float(t[-1]), "E": E[-1], "a_m": float(table["a_m"][-1]), "e": float(table["e"][-1]),
                     "separation_m": float(table["separation_m"][-1])}
        if self.tides:
            P = tidal_power_series(table)
            prev = self.P_last if self.P_last is not None else (0.0, 0.0)
            self._n_work = _add_trapezoids(self._work, self._n_work, _f64(t), P, prev[0], prev[1],
                                           self.P_last is not None)
            self.P_last = (float(t[-1]), float(P[-1]))
        self.tail.append((np.array(t, dtype=np.float64), np.abs(np.asarray(table["libration_rad"], dtype=np.float64))))
        t_from = float(t[-1]) - YEAR_S
        while len(self.tail) > 1 and self.tail[0][0][-1] < t_from:
            self.tail.pop(0)
        self.n += int(t.size)

    # ------------------------------------------------------------------------------ results

    def conservation(self) -> dict:
        """The dict of ``fidelity.output.conservation_errors`` for the samples seen."""
        keys = ("max_rel_energy_error", "max_rel_H_error", "final_rel_energy_change", "final_rel_H_change",
                "max_energy_error_over_free", "max_H_error_over_orbital")
        if self.n_drift == 0:
            return dict.fromkeys(keys)
        nH0 = np.linalg.norm(self.H0)
        out = {
            "max_rel_energy_error": float(self.max_dE / abs(self.E0)),
            "max_rel_H_error": float(self.max_dH / nH0),
            "final_rel_energy_change": float((self.E_last - self.E0) / abs(self.E0)),
            "final_rel_H_change": float(self.last_dH / nH0),
            "max_energy_error_over_free": float(self.max_dE / abs(self.Efree0)),
            "max_H_error_over_orbital": None,
        }
        if self.reduced_mass is not None:
            out["max_H_error_over_orbital"] = float(self.max_dH / (self.reduced_mass
                                                                    * np.linalg.norm(np.cross(self.R0, self.V0))))
        return out

    @property
    def work(self) -> float:
        """Tidal work so far [J]: the trapezoid sum, correctly rounded (math.fsum of the partials)."""
        return math.fsum(self._work[:self._n_work])

    def tidal_bookkeeping(self) -> dict | None:
        """Tidal work vs energy change (note §B.4), None without tides or with fewer than 2 samples."""
        if not self.tides or self.n < 2:
            return None
        dE = float(self.last["E"] - self.E0)
        return {"tidal_work_J": self.work, "energy_change_J": dE, "residual_J": dE - self.work,
                "mean_tidal_power_W": self.work / (self.last["t_s"] - self.t0),
                "method": "trapezoid quadrature of sampled tidal power"}

    def final_metrics(self) -> dict:
        """Last a, e, separation; libration amplitude over the last year and that window's length."""
        if self.n == 0:
            return {}
        t_end = self.last["t_s"]
        t = np.concatenate([b[0] for b in self.tail])
        lib = np.concatenate([b[1] for b in self.tail])
        m = t >= t_end - YEAR_S
        return {"t_end_s": t_end, "a_m": self.last["a_m"], "e": self.last["e"],
                "separation_m": self.last["separation_m"], "libration_amplitude_rad": float(np.max(lib[m])),
                "libration_window_s": float(t_end - t[m][0])}
