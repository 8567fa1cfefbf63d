"""Cross-model agreement: simple vs hifi where their physics coincide (note §D.6).

Registered by :mod:`fidelity.checks.catalogue` (systems, normalisations and bounds: its docstring and
``fidelity/thresholds.toml``)."""

from __future__ import annotations


import numpy as np

from fidelity.checks.core import register_check
from fidelity.checks._systems import (
    _sphere_primary, _poly_primary, _system, _model, _kicked, _integrate, _scaled_diff, _parts_text,
    _grid,
)


def _pair_sphere_order2():
    """simple and hifi (order 2) for the same sphere primary + ellipsoid secondary: identical
    physics (note §D.6: the order-2 expansion with a sphere primary is MacCullagh's potential)."""
    s = _system(_sphere_primary(), order=2)
    return _model("simple", s), _model("hifi", s)


@register_check("crossmodel.order2_sphere.rhs", "ci",
                "simple vs hifi (sphere primary, order 2) at 100 random states: potential and right-hand side "
                "(all components but the primary's quaternion rate), max relative difference")
def _x_rhs(ctx):
    from mutual_potential.state import pack_state

    ms, mh = _pair_sphere_order2()
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(100):
        u = rng.normal(size=3)
        R = u / np.linalg.norm(u) * rng.uniform(800.0, 3000.0)
        V = rng.normal(size=3) * 0.2
        y = pack_state(R, V, QA=rng.normal(size=4), WA=rng.normal(size=3) * 7e-4,
                       QB=rng.normal(size=4), WB=rng.normal(size=3) * 1.5e-4)
        Vs, Vh = ms.potential(y)[0], mh.potential(y)[0]
        fs, fh = ms.derivative(y), mh.derivative(y)
        worst = max(worst, abs(Vh - Vs) / abs(Vs))
        for sl in (slice(0, 3), slice(3, 6), slice(10, 13), slice(13, 17), slice(17, 20)):
            ref = np.linalg.norm(fs[sl])
            if ref > 0:   # wA' = 0 in both (sphere: no torque, no tides)
                worst = max(worst, np.linalg.norm(fh[sl] - fs[sl]) / ref)
            else:
                worst = max(worst, np.linalg.norm(fh[sl]) / np.linalg.norm(fs[0:3]))
    return worst


@register_check("crossmodel.order2_sphere.trajectory", "ci",
                "simple vs hifi (sphere primary, order 2), same beta=3 initial state, DOP853 default tolerances, "
                "10 d: max scaled state difference (all components but the primary's quaternion)")
def _x_traj(ctx):
    ms, mh = _pair_sphere_order2()
    y0 = _kicked(ms.system, "simple")
    t = _grid(10.0, 241)
    a, b = _integrate(ms, y0, t), _integrate(mh, y0, t)
    d = _scaled_diff(a.Y, b.Y, y0, per_component=True)
    d[6:10] = 0.0   # the simple model holds its isotropic primary's attitude fixed (kernels/simple_rhs.py)
    return float(np.max(d)), f"per part: {_parts_text(d)} (qA not compared)"


@register_check("crossmodel.order2_sphere.trajectory_30d", "full",
                "same comparison over 30 d at rtol = atol = 1e-13")
def _x_traj30(ctx):
    ms, mh = _pair_sphere_order2()
    y0 = _kicked(ms.system, "simple")
    t = _grid(30.0, 721)
    a, b = _integrate(ms, y0, t, rtol=1e-13, atol=1e-13), _integrate(mh, y0, t, rtol=1e-13, atol=1e-13)
    d = _scaled_diff(a.Y, b.Y, y0, per_component=True)
    d[6:10] = 0.0
    return float(np.max(d)), f"per part: {_parts_text(d)} (qA not compared)"


def _libration_pair(ctx, shape: str, days: float, n: int, order: int = 4):
    """Libration amplitudes [deg] of simple (sphere of the polyhedron's mass and R_eq) and hifi
    (the polyhedron, order N), each from its own synchronous equilibrium + the beta=3 kick."""
    def run():
        from fidelity.setup import sphere_equivalent

        P = _poly_primary(ctx, shape)
        ms = _model("simple", _system(sphere_equivalent(P)))
        mh = _model("hifi", _system(P, order=order))
        t = _grid(days, n)
        amp = {}
        for m in (ms, mh):
            res = _integrate(m, _kicked(m.system, m.name), t)
            amp[m.name] = float(np.degrees(np.max(m.diagnostics(res.t, res.Y)["libration_rad"])))
        return amp

    return ctx.shared(("libpair", shape, days, n, order), run)


@register_check("crossmodel.polyhedron.libration", "ci",
                "simple (equivalent sphere) vs hifi (generated polyhedral primary, order 4), beta=3, 10 d: "
                "difference of the libration amplitudes (max libration angle)")
def _x_lib(ctx):
    a = _libration_pair(ctx, "generated", 10.0, 1441)
    return abs(a["hifi"] - a["simple"]), f"simple {a['simple']:.4f} deg, hifi {a['hifi']:.4f} deg"


@register_check("crossmodel.polyhedron_radar.libration", "full",
                "same with the radar shape over 30 d")
def _x_lib_radar(ctx):
    a = _libration_pair(ctx, "radar", 30.0, 4321)
    return abs(a["hifi"] - a["simple"]), f"simple {a['simple']:.4f} deg, hifi {a['hifi']:.4f} deg"
