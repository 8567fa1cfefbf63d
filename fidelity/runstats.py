"""Streaming run statistics of summary.json: conservation errors, tidal bookkeeping, final metrics.

``fidelity.run`` feeds every part (or chunk) of a run, in time order, to one :class:`RunStats`, so the
summary never needs the whole table in memory. The quantities and their definitions are those of
``fidelity.output.conservation_errors`` (note §G, §E.9) and of the tidal bookkeeping (note §B.4):

* conservation: ``max |E - E0| / |E0|``, ``max |H - H0| / |H0|``, the final changes, and the same
  errors over ``|E_free(0)|`` and the orbital angular momentum ``m |R0 x V0|``; maxima over chunks
  are the maxima over all samples, so the numbers are bit-identical to the one-shot computation;
* tidal work: trapezoid quadrature ``sum 1/2 (P_k + P_(k+1)) (t_(k+1) - t_k)`` of the sampled tidal
  power ``P = -sum_i |Gamma_i| |phidot_i,perp|`` (mutual_potential.kernels.tides.tidal_power,
  evaluated per sample in a compiled loop); the trapezoid between two chunks is added from the
  carried last sample. Summing per chunk changes only the rounding of the sum (relative ~1e-15);
* final metrics: last a, e, separation and the libration amplitude max |libration| over the samples
  with ``t >= t_end - 1 yr`` (``t_end`` = time of the last sample, known before the pass).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from numba import njit

from fidelity.units import YEAR_S
from mutual_potential.kernels.tides import tidal_power

__all__ = ["RunStats", "tidal_power_series"]


@njit(cache=True)
def _tidal_power_loop(Rn, Vn, wa, wb, p):
    """P_k = tidal_power(R_k, V_k, wA_k, wB_k, p) [W] for every row k (all vectors N components)."""
    n = Rn.shape[0]
    out = np.empty(n)
    for k in range(n):
        out[k] = tidal_power(Rn[k], Vn[k], wa[k], wb[k], p)
    return out


def _to_n(table: Mapping[str, np.ndarray], b: str, w: str) -> np.ndarray:
    """Body-frame rates -> N components, v' = v + 2 q0 (q x v) + 2 q x (q x v) (unit quaternion q)."""
    q0 = table[f"q{b}_w"][:, None]
    q = np.column_stack([table[f"q{b}_{c}"] for c in "xyz"])
    v = np.column_stack([table[f"{w}_{c}"] for c in "xyz"])
    qv = np.cross(q, v)
    return v + 2.0 * q0 * qv + 2.0 * np.cross(q, qv)


def tidal_power_series(table: Mapping[str, np.ndarray], tide_p) -> np.ndarray:
    """Tidal power P [W] at every sample of ``table`` (output columns), ``tide_p`` = model.tide_p."""
    Rn = np.ascontiguousarray(np.column_stack([table["rx_m"], table["ry_m"], table["rz_m"]]))
    Vn = np.ascontiguousarray(np.column_stack([table["vx_m_s"], table["vy_m_s"], table["vz_m_s"]]))
    wa = np.ascontiguousarray(_to_n(table, "A", "wA"))
    wb = np.ascontiguousarray(_to_n(table, "B", "wB"))
    return _tidal_power_loop(Rn, Vn, wa, wb, tide_p)


class RunStats:
    """Accumulates the summary statistics over time-ordered tables (module docstring).

    Parameters
    ----------
    t_end_s : time of the run's last sample [s] (start of the final-metrics window ``t_end - 1 yr``).
    reduced_mass : m = M_A M_B / (M_A + M_B) [kg] for the error over the orbital angular momentum.
    tide_p : the model's tide parameters (``model.tide_p``) when the tides are on, else None.
    """

    def __init__(self, t_end_s: float | None, reduced_mass: float | None = None, tide_p=None):
        self.t_end_s = t_end_s
        self.reduced_mass = reduced_mass
        self.tide_p = tide_p
        self.n = 0
        self.E0 = self.H0 = self.Efree0 = self.R0 = self.V0 = None
        self.t0 = None
        self.max_dE = 0.0
        self.max_dH = 0.0
        self.last = None          # last row: dict of floats
        self.last_dH = 0.0
        self.work = 0.0
        self.P_last = None
        self.lib_max = -math.inf
        self.lib_t0 = None

    def update(self, table: Mapping[str, np.ndarray]) -> None:
        t = np.asarray(table["t_s"])
        if t.size == 0:
            return
        E = np.asarray(table["energy_total_J"])
        H = np.column_stack([table["Hx"], table["Hy"], table["Hz"]])
        if self.n == 0:
            self.t0 = float(t[0])
            self.E0, self.H0 = E[0], H[0].copy()
            self.Efree0 = table["energy_free_J"][0]
            self.R0 = np.array([table["rx_m"][0], table["ry_m"][0], table["rz_m"][0]])
            self.V0 = np.array([table["vx_m_s"][0], table["vy_m_s"][0], table["vz_m_s"][0]])
        dE = np.abs(E - self.E0)
        dH = np.linalg.norm(H - self.H0, axis=1)
        self.max_dE = max(self.max_dE, float(np.max(dE)))
        self.max_dH = max(self.max_dH, float(np.max(dH)))
        self.last_dH = dH[-1]
        self.last = {"t_s": float(t[-1]), "E": E[-1], "a_m": float(table["a_m"][-1]), "e": float(table["e"][-1]),
                     "separation_m": float(table["separation_m"][-1])}
        if self.tide_p is not None:
            P = tidal_power_series(table, self.tide_p)
            if self.P_last is not None:
                self.work += 0.5 * (P[0] + self.P_last[1]) * (t[0] - self.P_last[0])
            if t.size > 1:
                self.work += float(np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(t)))
            self.P_last = (float(t[-1]), float(P[-1]))
        if self.t_end_s is not None:
            m = t >= self.t_end_s - YEAR_S
            if np.any(m):
                self.lib_max = max(self.lib_max, float(np.max(np.abs(table["libration_rad"][m]))))
                if self.lib_t0 is None:
                    self.lib_t0 = float(t[m][0])
        self.n += int(t.size)

    # ------------------------------------------------------------------------------ results

    def conservation(self) -> dict:
        """The dict of ``fidelity.output.conservation_errors`` for the samples seen."""
        keys = ("max_rel_energy_error", "max_rel_H_error", "final_rel_energy_change", "final_rel_H_change",
                "max_energy_error_over_free", "max_H_error_over_orbital")
        if self.n == 0:
            return dict.fromkeys(keys)
        nH0 = np.linalg.norm(self.H0)
        out = {
            "max_rel_energy_error": float(self.max_dE / abs(self.E0)),
            "max_rel_H_error": float(self.max_dH / nH0),
            "final_rel_energy_change": float((self.last["E"] - self.E0) / abs(self.E0)),
            "final_rel_H_change": float(self.last_dH / nH0),
            "max_energy_error_over_free": float(self.max_dE / abs(self.Efree0)),
            "max_H_error_over_orbital": None,
        }
        if self.reduced_mass is not None:
            out["max_H_error_over_orbital"] = float(self.max_dH / (self.reduced_mass
                                                                    * np.linalg.norm(np.cross(self.R0, self.V0))))
        return out

    def tidal_bookkeeping(self) -> dict | None:
        """Tidal work vs energy change (note §B.4), None without tides or with fewer than 2 samples."""
        if self.tide_p is None or self.n < 2:
            return None
        dE = float(self.last["E"] - self.E0)
        return {"tidal_work_J": self.work, "energy_change_J": dE, "residual_J": dE - self.work,
                "mean_tidal_power_W": self.work / (self.last["t_s"] - self.t0),
                "method": "trapezoid quadrature of sampled tidal power"}

    def final_metrics(self) -> dict:
        """Last a, e, separation; libration amplitude over the last year and that window's length."""
        if self.n == 0:
            return {}
        return {"t_end_s": self.last["t_s"], "a_m": self.last["a_m"], "e": self.last["e"],
                "separation_m": self.last["separation_m"], "libration_amplitude_rad": self.lib_max,
                "libration_window_s": float(self.last["t_s"] - self.lib_t0)}
