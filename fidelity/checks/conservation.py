"""Conservation of energy and angular momentum (simple and hifi; DOP853, VODE Adams, LGVI).

Registered by :mod:`fidelity.checks.catalogue` (systems, normalisations and bounds: its docstring and
``fidelity/thresholds.toml``)."""

from __future__ import annotations


import numpy as np

from fidelity.checks.core import register_check
from fidelity.checks._systems import (
    DAY, YEAR, _sphere_primary, _poly_primary, _system, _model, _kicked, _integrate, _energy_error,
    _angmom_error, _grid,
)


def _simple_conservative(ctx, years: float, n: int, method="dop853", rtol=None, atol=None):
    def run():
        m = _model("simple", _system(_sphere_primary()))
        return m, _integrate(m, _kicked(m.system, "simple"), np.linspace(0, years * YEAR, n), method, rtol, atol)

    return ctx.shared(("simple_cons", years, n, method, rtol, atol), run)


@register_check("conservation.simple.dop853.energy", "ci",
                "simple model, DOP853 at the default tolerances, beta=3 kick, no dissipation, 1 yr: energy error")
def _c_simple_dop_E(ctx):
    m, res = _simple_conservative(ctx, 1.0, 4001)
    return _energy_error(m, res)


@register_check("conservation.simple.dop853.angmom", "ci",
                "same run: angular-momentum error")
def _c_simple_dop_H(ctx):
    m, res = _simple_conservative(ctx, 1.0, 4001)
    return _angmom_error(m, res)


@register_check("conservation.simple.dop853.energy_200yr", "ci",
                "simple model, DOP853 default tolerances, beta=3 kick, 200 yr: energy error (paper's criterion)")
def _c_simple_dop_E200(ctx):
    m, res = _simple_conservative(ctx, 200.0, 20001)
    return _energy_error(m, res)


ADAMS_DAYS = 120.0
ADAMS_TOL = 1e-14       # VODE Adams needs this to meet the paper's accuracy (thresholds.toml)


@register_check("conservation.simple.adams.energy", "ci",
                "simple model, VODE Adams (rtol = atol = 1e-14), beta=3 kick, 120 d: energy error")
def _c_simple_adams_E(ctx):
    m, res = _simple_conservative(ctx, ADAMS_DAYS * DAY / YEAR, 2881, "adams", ADAMS_TOL, ADAMS_TOL)
    return _energy_error(m, res)


@register_check("conservation.simple.adams.angmom", "ci", "same run: angular-momentum error")
def _c_simple_adams_H(ctx):
    m, res = _simple_conservative(ctx, ADAMS_DAYS * DAY / YEAR, 2881, "adams", ADAMS_TOL, ADAMS_TOL)
    return _angmom_error(m, res)


def _hifi_conservative(ctx, shape: str, order: int, days: float, n: int, rtol=None, atol=None):
    def run():
        m = _model("hifi", _system(_poly_primary(ctx, shape), order=order))
        return m, _integrate(m, _kicked(m.system, "hifi"), _grid(days, n), "dop853", rtol, atol)

    return ctx.shared(("hifi_cons", shape, order, days, n, rtol, atol), run)


for _order in (2, 4):
    def _make(order):
        @register_check(f"conservation.hifi.dop853.order{order}.energy", "ci",
                        f"hifi, generated polyhedral primary, order {order}, DOP853 default tolerances, "
                        "beta=3, 30 d: energy error")
        def _e(ctx):
            m, res = _hifi_conservative(ctx, "generated", order, 30.0, 4321)
            return _energy_error(m, res)

        @register_check(f"conservation.hifi.dop853.order{order}.angmom", "ci", "same run: angular-momentum error")
        def _h(ctx):
            m, res = _hifi_conservative(ctx, "generated", order, 30.0, 4321)
            return _angmom_error(m, res)

    _make(_order)


@register_check("conservation.hifi.dop853.order4.radar.energy", "full",
                "hifi, radar shape, order 4, DOP853 rtol = atol = 1e-13, beta=3, 1 yr: energy error")
def _c_hifi_radar_E(ctx):
    m, res = _hifi_conservative(ctx, "radar", 4, 365.25, 8767, 1e-13, 1e-13)
    return _energy_error(m, res)


@register_check("conservation.hifi.dop853.order4.radar.angmom", "full", "same run: angular-momentum error")
def _c_hifi_radar_H(ctx):
    m, res = _hifi_conservative(ctx, "radar", 4, 365.25, 8767, 1e-13, 1e-13)
    return _angmom_error(m, res)


@register_check("conservation.hifi.dop853.order4.energy_5yr", "full",
                "hifi, generated polyhedral primary, order 4, DOP853 default tolerances, beta=3, 5 yr: energy error")
def _c_hifi_E5(ctx):
    m, res = _hifi_conservative(ctx, "generated", 4, 5 * 365.25, 14611)
    return _energy_error(m, res)


def _lgvi_run(ctx, shape: str, order: int, days: float, n: int, h: float):
    def run():
        m = _model("hifi", _system(_poly_primary(ctx, shape), order=order))
        return m, _integrate(m, _kicked(m.system, "hifi"), _grid(days, n), "lgvi", step=h)

    return ctx.shared(("lgvi", shape, order, days, n, h), run)


# LGVI step: 60 s = 1/136 of the primary's 2.26-h spin, 1/715 of the orbit (the fastest motion
# is the primary's rotation, which the fixed-step map must resolve).
LGVI_STEP_S = 60.0


@register_check("conservation.hifi.lgvi.energy", "ci",
                "hifi, generated polyhedral primary, order 4, LGVI h = 60 s, beta=3, 10 d: energy error")
def _c_lgvi_E(ctx):
    m, res = _lgvi_run(ctx, "generated", 4, 10.0, 1441, LGVI_STEP_S)
    return _energy_error(m, res)


@register_check("conservation.hifi.lgvi.angmom", "ci", "same run: angular-momentum error")
def _c_lgvi_H(ctx):
    m, res = _lgvi_run(ctx, "generated", 4, 10.0, 1441, LGVI_STEP_S)
    return _angmom_error(m, res)


@register_check("conservation.hifi.lgvi.energy_drift", "ci",
                "hifi LGVI h = 60 s, order 4, 1 yr: max energy error in the last month / in the first month")
def _c_lgvi_drift(ctx):
    m, res = _lgvi_run(ctx, "generated", 4, 365.25, 8767, LGVI_STEP_S)
    d = m.diagnostics(res.t, res.Y)
    dE = np.abs(d["energy_total_J"] - d["energy_total_J"][0])
    month = 30.0 * DAY
    first = np.max(dE[res.t <= month])
    last = np.max(dE[res.t >= res.t[-1] - month])
    return float(last / first), f"first month {first / abs(d['energy_free_J'][0]):.3e}, last month " \
                                f"{last / abs(d['energy_free_J'][0]):.3e} of |E_free|"
