"""Analytic limits: the order-2 MacCullagh kernel, Kepler orbits, the synchronous equilibrium.

Registered by :mod:`fidelity.checks.catalogue` (systems, normalisations and bounds: its docstring and
``fidelity/thresholds.toml``)."""

from __future__ import annotations

import math

import numpy as np

from fidelity.checks.core import register_check
from fidelity.checks._systems import (
    G, RHO, R_B, SEP, P_A, _secondary, _sphere_primary, _system, _model, _equilibrium, _integrate,
    _grid,
)


@register_check("analytic.order2_maccullagh", "ci",
                "order-2 expansion (sphere primary, ellipsoid secondary) vs the MacCullagh kernel: V, force, "
                "torque on B at 200 random separations/attitudes, max relative difference")
def _a_maccullagh(ctx):
    from mutual_potential.expansion import MutualGravity
    from mutual_potential.kernels.frames import quat_to_dcm
    from mutual_potential.kernels.maccullagh import maccullagh_gradient, maccullagh_potential, maccullagh_torque

    A, B = _sphere_primary(), _secondary()
    mg = MutualGravity(2, G, A.integrals(2), B.integrals(2))
    IB = np.array(B.inertia, float)
    rng = np.random.default_rng(20230514)
    worst = 0.0
    for _ in range(200):
        q = rng.normal(size=4)
        C = np.ascontiguousarray(quat_to_dcm(q / np.linalg.norm(q)))        # B -> A
        u = rng.normal(size=3)
        R_A = u / np.linalg.norm(u) * rng.uniform(600.0, 3000.0)           # B relative to A, A comps
        g = mg.evaluate(R_A, C)
        d = -C.T @ R_A                                                     # A relative to B, B comps
        V = maccullagh_potential(d, G * A.mass, B.mass, IB)
        dVdR = -C @ maccullagh_gradient(d, G * A.mass, B.mass, IB)         # chain rule d = -C^T R_A
        MB = C @ maccullagh_torque(d, G * A.mass, B.mass, IB)              # B comps -> A comps
        worst = max(worst, abs(g.V - V) / abs(V),
                    np.linalg.norm(g.dVdR - dVdR) / np.linalg.norm(dVdR),
                    np.linalg.norm(g.torque_B - MB) / np.linalg.norm(MB))
    return worst


def _kepler(ctx, model_name: str):
    """Two uniform spheres (exact point-mass gravity in both models, note §D.3) on an e = 0.3 orbit,
    20 revolutions with 400 samples each."""
    def run():
        from fidelity.analytic import kepler_period
        from fidelity.setup import osculating_elements
        from mutual_potential import bodies
        from mutual_potential.state import pack_state

        A, B = _sphere_primary(), bodies.sphere(R_B, RHO)
        m = _model(model_name, _system(A, B, order=4))
        a, e = SEP, 0.3
        mu = m.system.mu
        rp = a * (1 - e)
        y0 = pack_state([rp, 0, 0], [0, math.sqrt(mu * (1 + e) / rp), 0], WA=[0, 0, 2 * math.pi / P_A],
                        WB=[0, 0, 1.0e-4])
        P = kepler_period(a, A.mass, B.mass, G)
        res = _integrate(m, y0, np.linspace(0, 20 * P, 8001))
        el0 = osculating_elements(y0, mu)
        return m, res, P, el0

    return ctx.shared(("kepler", model_name), run)


def _kepler_period_err(ctx, model_name):
    from fidelity.setup import stroboscopic_period

    m, res, P, _ = _kepler(ctx, model_name)
    sp = stroboscopic_period(res.t, res.Y[:, 0:3], res.Y[:, 3:6])
    return float(np.max(np.abs(sp.periods / P - 1.0)))


def _kepler_elements_err(ctx, model_name):
    m, res, P, el0 = _kepler(ctx, model_name)
    d = m.diagnostics(res.t, res.Y)
    da = np.max(np.abs(d["a_m"] / el0["a_m"] - 1.0))
    de = np.max(np.abs(d["e"] - el0["e"]))
    return float(max(da, de)), f"max |da/a| = {da:.2e}, max |de| = {de:.2e}"


def _register_kepler(model_name: str, what: str):
    @register_check(f"analytic.kepler.{model_name}.period", "ci",
                    f"{what}, two spheres, e = 0.3, 20 revolutions: stroboscopic periods vs the Kepler period")
    def _period(ctx):
        return _kepler_period_err(ctx, model_name)

    @register_check(f"analytic.kepler.{model_name}.elements", "ci",
                    "same run: drift of the osculating a (relative) and e")
    def _elements(ctx):
        return _kepler_elements_err(ctx, model_name)


_register_kepler("simple", "simple model")
_register_kepler("hifi", "hifi (order 4)")


def _equilibrium_drift(model, days=10.0, n=241, tol=1e-13):
    """max |d(t) - d(0)| [m], d = -R(QB)^T R (primary seen from the secondary, B components), at
    rtol = atol = 1e-13 (the setting of note §A.5 #1 / §H #4)."""
    from mutual_potential.kernels.frames import quat_to_dcm

    y0 = _equilibrium(model.system, model.name)
    res = _integrate(model, y0, _grid(days, n), rtol=tol, atol=tol)
    d = np.array([-quat_to_dcm(y[13:17]).T @ y[0:3] for y in res.Y])
    return float(np.max(np.linalg.norm(d - d[0], axis=1)))


@register_check("analytic.equilibrium.simple", "ci",
                "simple model, synchronous equilibrium (note §E.3), 10 d, rtol = atol = 1e-13: drift of the "
                "primary's position in the secondary's frame")
def _a_eq_simple(ctx):
    return _equilibrium_drift(_model("simple", _system(_sphere_primary())))


@register_check("analytic.equilibrium.hifi_sphere_order2", "ci",
                "hifi, sphere primary, order 2, synchronous equilibrium, 10 d, rtol = atol = 1e-13: drift of the primary's position "
                "in the secondary's frame")
def _a_eq_hifi(ctx):
    return _equilibrium_drift(_model("hifi", _system(_sphere_primary(), order=2)))
