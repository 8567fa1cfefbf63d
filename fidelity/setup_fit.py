"""Set-up, part 3: the stroboscopic orbit period and the density fit (note §E.4-E.5).

Holds :func:`stroboscopic_period` (Hermite interpolation of the unwrapped longitude with exact
node rates, crossings by Brent's method), :func:`fit_density_stroboscopic` (propagate, measure,
secant update of one bulk density) and ``_build_model`` (``build_model`` with the scenario's
``[options]``, bad input as ConfigError). Re-exported by :mod:`fidelity.setup` (import from there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from fidelity.capabilities import model_info
from fidelity.config import ConfigError, Scenario
from fidelity.setup_bodies import build_system, model_uses_primary_figure
from fidelity.setup_state import closed_form_density, equilibrium_state
from fidelity.units import DAY_S, HOUR_S



@dataclass(frozen=True)
class StroboscopicPeriod:
    """Result of :func:`stroboscopic_period`.

    crossing_times : ndarray
        t_k [s] with lambda(t_k) = lambda(t_0) + 2 pi k, k = 0..K (t_0 = first sample).
    periods : ndarray
        P_k = t_{k+1} - t_k [s].
    mean : float
        Window mean (t_K - t_0)/K [s].
    """

    crossing_times: np.ndarray
    periods: np.ndarray
    mean: float


def stroboscopic_period(t, R, V, last_only: bool = False) -> StroboscopicPeriod:
    """Stroboscopic orbit period from dense samples (note §E.4).

    The inertial longitude of the secondary, ``lambda = atan2(R_y, R_x)`` (N frame x-y plane), is
    unwrapped and interpolated by a cubic Hermite spline whose node derivatives are the exact rates
    ``lambda' = (R x V)_z / (R_x^2 + R_y^2)``; the crossing times of ``lambda_0 + 2 pi k`` are found
    by Brent's method on that interpolant (not on the raw samples).

    Parameters
    ----------
    t : array_like (n,)
        Sample times [s], strictly increasing; sample spacing must be well below half an orbit.
    R, V : array_like (n, 3)
        Relative position [m] and inertial relative velocity [m/s], N frame.
    last_only : bool
        Find only the last crossing t_K (the window mean ``(t_K - t_0)/K`` is the same; ``periods``
        then holds that mean once) — K times cheaper, for many short windows.
    """
    t = np.asarray(t, dtype=float)
    R = np.asarray(R, dtype=float)
    V = np.asarray(V, dtype=float)
    lam = np.unwrap(np.arctan2(R[:, 1], R[:, 0]))
    rho2 = R[:, 0] ** 2 + R[:, 1] ** 2
    dlam = (R[:, 0] * V[:, 1] - R[:, 1] * V[:, 0]) / rho2
    if np.any(np.diff(t) <= 0):
        raise ValueError("stroboscopic_period: sample times must be strictly increasing")
    spline = CubicHermiteSpline(t, lam, dlam)
    sgn = 1.0 if lam[-1] >= lam[0] else -1.0
    K = int(math.floor(sgn * (lam[-1] - lam[0]) / (2.0 * math.pi)))
    if K < 1:
        raise ValueError("stroboscopic_period: the samples cover less than one revolution")
    times = [t[0]]
    for k in (range(K, K + 1) if last_only else range(1, K + 1)):
        target = lam[0] + sgn * 2.0 * math.pi * k
        g = sgn * (lam - target)
        j = int(np.argmax(g >= 0.0))  # first sample at/after the crossing
        if g[j] == 0.0:
            times.append(t[j])
            continue
        tk = brentq(lambda s: float(spline(s)) - target, t[j - 1], t[j], xtol=1e-12, rtol=4 * np.finfo(float).eps)
        times.append(tk)
    ct = np.asarray(times)
    mean = float((ct[-1] - ct[0]) / K)
    return StroboscopicPeriod(crossing_times=ct, periods=np.array([mean]) if last_only else np.diff(ct), mean=mean)


# --------------------------------------------------------------------------------------------
# Density fit (note §E.5)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DensityFit:
    """Result of a density fit.

    density : float
        Fitted bulk density of both bodies [kg/m^3].
    method : str
        ``"closed-form"`` or ``"stroboscopic"``.
    target_period_s : float
    history : tuple of (density, mean stroboscopic period [s]) per propagation (empty for closed form).
    """

    density: float
    method: str
    target_period_s: float
    history: tuple = ()


def fit_density_stroboscopic(scenario: Scenario, model: str = "simple", *, start_density: float | None = None,
                             days: float | None = None, rtol_period: float | None = None,
                             max_iter: int = 12, model_options: dict | None = None) -> DensityFit:
    """Fit one bulk density for both bodies by propagation (note §E.5).

    Loop: density -> bodies -> equilibrium ICs (no impact, no dissipation) -> propagate ``days``
    (default ``run.fit_days``) -> mean stroboscopic period P (:func:`stroboscopic_period`) ->
    update. The first update is ``rho <- rho (P/P_target)^2`` (since P ~ (G rho)^-1/2), later ones
    use the secant on ``log P`` vs ``log rho``. Stops when ``|P/P_target - 1| < rtol_period``
    (default ``run.fit_rtol``). Works for any registered model (everything goes through
    ``build_model`` and ``integrate_chunk``). Start: ``start_density`` or the closed form.
    """
    from mutual_potential.integrate import initial_state, integrate_chunk

    P_target = scenario.run.orbit_period_h * HOUR_S
    days = scenario.run.fit_days if days is None else float(days)
    tol = scenario.run.fit_rtol if rtol_period is None else float(rtol_period)
    fig = model_uses_primary_figure(model)
    rho = closed_form_density(scenario, P_target, fig) if start_density is None else float(start_density)
    T = days * DAY_S
    n = int(math.ceil(T / (P_target / 200.0)))  # 200 samples per orbit for the Hermite interpolant
    ts = np.linspace(0.0, T, n + 1)
    it = scenario.integrator
    history = []

    def measure(rho_: float) -> float:
        system = build_system(scenario, rho_, rho_, dissipation=False, model=model)
        mdl = _build_model(model, system, scenario, model_options)
        y0 = equilibrium_state(system, scenario.run.separation_m, scenario.run.primary_period_h * HOUR_S, fig)
        st = initial_state(mdl, y0, 0.0, rtol=it.rtol, atol=it.atol)
        res = integrate_chunk(mdl, st, ts, method=it.method, rtol=it.rtol, atol=it.atol,
                              max_steps=it.max_steps)
        if res.status != 0:
            raise RuntimeError(f"density fit: integration failed at rho={rho_}: {res.message}")
        from mutual_potential.state import R, V
        P = stroboscopic_period(res.t, res.Y[:, R], res.Y[:, V]).mean
        history.append((rho_, P))
        return P

    P = measure(rho)
    prev = None
    for _ in range(max_iter):
        if abs(P / P_target - 1.0) < tol:
            break
        if prev is None:
            new = rho * (P / P_target) ** 2
        else:
            rho0, P0 = prev
            slope = (math.log(P) - math.log(P0)) / (math.log(rho) - math.log(rho0))
            new = rho * math.exp((math.log(P_target) - math.log(P)) / slope) if slope != 0 else rho * (P / P_target) ** 2
        prev = (rho, P)
        rho = new
        P = measure(rho)
    # converged when the period measured after the LAST update meets the tolerance (also when that
    # update was the last allowed iteration)
    if not abs(P / P_target - 1.0) < tol:
        raise RuntimeError(f"density fit did not converge in {max_iter} iterations: {history}")
    return DensityFit(density=rho, method="stroboscopic", target_period_s=P_target, history=tuple(history))


def _build_model(model: str, system, scenario: Scenario, model_options: dict | None = None):
    """``build_model`` with the scenario's ``[options]``; bad input becomes a ConfigError."""
    from mutual_potential import models

    model_info(model)  # ConfigError on field "model" for an unknown name
    opts = dict(scenario.options)
    if model_options:
        opts.update(model_options)
    try:
        return models.build_model(model, system, **opts)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        fld = "options" if "option" in msg else ("primary.shape" if "primary" in msg else
                                                 "secondary.shape" if "secondary" in msg else "model")
        raise ConfigError(fld, f"model '{model}': {msg}") from None

