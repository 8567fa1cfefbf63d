"""Convergence: expansion order (potential and trajectory), tolerance halving, dense output, LGVI order.

Registered by :mod:`fidelity.checks.catalogue` (systems, normalisations and bounds: its docstring and
``fidelity/thresholds.toml``)."""

from __future__ import annotations

import math

import numpy as np

from fidelity.checks.core import register_check
from fidelity.checks._systems import (
    G, RHO, R_B, SEP, DAY, _secondary, _sphere_primary, _poly_primary, _system, _model, _kicked,
    _integrate, _scaled_diff, _parts_text, _grid,
)


def _worst_per_order(errs) -> tuple:
    """errs (n_geometries, n_orders) -> (largest ratio e_{k+1}/e_k of the per-order maxima, maxima)."""
    e = np.max(np.asarray(errs), axis=0)
    return float(np.max(e[1:] / e[:-1])), e


@register_check("convergence.order.potential.ellipsoid", "ci",
                "V_N of a sphere primary and the 1.2/1.1 ellipsoid at r = 1200 m (note §D.6 geometry and 14 "
                "attitudes) vs the exact ellipsoid exterior potential: largest ratio e(N+2)/e(N), N = 2, 4 "
                "(e = max error over the attitudes)")
def _v_order_ell(ctx):
    from mutual_potential.expansion import MutualGravity
    from mutual_potential.kernels.frames import dcm_from_euler123, quat_to_dcm
    from polyhedra.gravity import ellipsoid_exterior_potential

    A, B = _sphere_primary(), _secondary()
    orders = (2, 4, 6)
    mgs = [MutualGravity(N, G, A.integrals(N), B.integrals(N)) for N in orders]
    Cs = [np.ascontiguousarray(dcm_from_euler123(*np.radians(a)).T) for a in ((10.0, 20.0, 30.0), (0.0, 0.0, 0.0))]
    rng = np.random.default_rng(42)
    Cs += [np.ascontiguousarray(quat_to_dcm(q / np.linalg.norm(q))) for q in rng.normal(size=(12, 4))]
    R = np.array([SEP, 0.0, 0.0])
    errs = []
    for C in Cs:                                                           # C: B -> A
        U, _ = ellipsoid_exterior_potential(*B.semiaxes, B.mass, G, -C.T @ R)
        errs.append([abs(mg.potential(R, C) + A.mass * U) for mg in mgs])
    worst, e = _worst_per_order(errs)
    return worst, "max errors N = 2, 4, 6: " + ", ".join(f"{x:.2e} J" for x in e)


def _poly_order_ratio(ctx, shape: str):
    from mutual_potential import bodies
    from mutual_potential.expansion import MutualGravity
    from polyhedra.gravity import polyhedron_potential

    Ab = _poly_primary(ctx, shape)
    Bs = bodies.sphere(R_B, RHO)                 # point mass: V_N = -M_B (degree-N field of A)
    orders = (2, 4, 6, 8)
    mgs = [MutualGravity(N, G, Ab.integrals(N), Bs.integrals(N)) for N in orders]
    errs = []
    for lon in np.radians(np.arange(0.0, 360.0, 30.0)):
        R = SEP * np.array([math.cos(lon), math.sin(lon), 0.0])        # the binary's orbit plane
        U, _ = polyhedron_potential(Ab.polyhedron.vertices, Ab.polyhedron.faces, RHO, G, R)
        errs.append([abs(mg.potential(R, np.eye(3)) + Bs.mass * U) for mg in mgs])
    worst, e = _worst_per_order(errs)
    return worst, ("max errors N = 2, 4, 6, 8: " + ", ".join(f"{x:.2e} J" for x in e)
                   + f"; (bounding radius / r)^2 = {(Ab.max_extent / SEP) ** 2:.3f}")


@register_check("convergence.order.potential.polyhedron", "ci",
                "V_N of the generated polyhedral primary and a point mass vs the exact polyhedron potential "
                "(Werner & Scheeres) at r = 1200 m, 12 in-plane directions: largest ratio err(N+2)/err(N), N = 2..6")
def _v_order_poly(ctx):
    return _poly_order_ratio(ctx, "generated")


@register_check("convergence.order.potential.polyhedron_radar", "full",
                "same with the radar shape")
def _v_order_poly_radar(ctx):
    return _poly_order_ratio(ctx, "radar")


def _order_trajectory(ctx, shape: str, days: float):
    """max |R_6 - R_4| / max |R_4 - R_2| of hifi runs at orders 2, 4, 6 from one initial state (the
    order-4 equilibrium + kick, so that only the truncation differs)."""
    t = _grid(days, int(days * 144) + 1)
    P = _poly_primary(ctx, shape)
    y0 = _kicked(_system(P, order=4), "hifi")
    Rs = {}
    for N in (2, 4, 6):
        Rs[N] = _integrate(_model("hifi", _system(P, order=N)), y0, t).Y[:, 0:3]
    d24 = np.max(np.linalg.norm(Rs[2] - Rs[4], axis=1))
    d46 = np.max(np.linalg.norm(Rs[4] - Rs[6], axis=1))
    return float(d46 / d24), f"max |R2-R4| = {d24:.3e} m, max |R4-R6| = {d46:.3e} m"


@register_check("convergence.order.trajectory", "ci",
                "hifi, generated polyhedral primary, beta=3, 3 d: max |R_6 - R_4| / max |R_4 - R_2| (orders 2, 4, 6)")
def _v_order_traj(ctx):
    return _order_trajectory(ctx, "generated", 3.0)


@register_check("convergence.order.trajectory_radar", "full", "same with the radar shape over 10 d")
def _v_order_traj_radar(ctx):
    return _order_trajectory(ctx, "radar", 10.0)


def _tol_halving(model, y0, days, n, rtol):
    t = _grid(days, n)
    a = _integrate(model, y0, t, rtol=rtol, atol=rtol)
    b = _integrate(model, y0, t, rtol=rtol / 2, atol=rtol / 2)
    d = _scaled_diff(a.Y, b.Y, y0, per_component=True)
    return float(np.max(d)), f"{a.state.naccept} steps; per part: {_parts_text(d)}"


@register_check("convergence.tolerance.simple", "ci",
                "simple model, beta=3, 30 d: scaled state change when the default tolerance (3e-13) is halved")
def _v_tol_simple(ctx):
    from mutual_potential.integrate import DEFAULT_RTOL

    m = _model("simple", _system(_sphere_primary()))
    return _tol_halving(m, _kicked(m.system, "simple"), 30.0, 721, DEFAULT_RTOL)


@register_check("convergence.tolerance.hifi", "ci",
                "hifi order 4, generated polyhedral primary, beta=3, 10 d: scaled state change when the default "
                "tolerance (3e-13) is halved")
def _v_tol_hifi(ctx):
    from mutual_potential.integrate import DEFAULT_RTOL

    m = _model("hifi", _system(_poly_primary(ctx, "generated"), order=4))
    return _tol_halving(m, _kicked(m.system, "hifi"), 10.0, 241, DEFAULT_RTOL)


def _dense_errors(ctx):
    """Max scaled error of dense-output samples (every 60 s over 1 d; ~40 samples per step) against a
    rtol = atol = 1e-14 reference, for tolerances 1e-8 ... 1e-11: dict tol -> (error/tol, steps)."""
    def run():
        m = _model("simple", _system(_sphere_primary()))
        y0 = _kicked(m.system, "simple")
        t = np.arange(0.0, DAY + 1.0, 60.0)
        ref = _integrate(m, y0, t, rtol=1e-14, atol=1e-14)
        out = {}
        for tol in (1e-8, 1e-9, 1e-10, 1e-11):
            a = _integrate(m, y0, t, rtol=tol, atol=tol)
            out[tol] = (_scaled_diff(a.Y, ref.Y, y0) / tol, a.state.naccept)
        return out

    return ctx.shared("dense", run)


@register_check("convergence.dense_output.error_per_tol", "ci",
                "simple model, beta=3, 1 d sampled every 60 s by dense output (mostly inside steps), rtol = atol = "
                "1e-8 ... 1e-11 vs a 1e-14 reference: largest max-scaled-error / tolerance")
def _v_dense_ratio(ctx):
    d = _dense_errors(ctx)
    return max(v[0] for v in d.values()), "; ".join(f"tol {k:.0e}: {v[0]:.2f} ({v[1]} steps)" for k, v in d.items())


@register_check("convergence.dense_output.proportionality", "ci",
                "same runs: spread (max/min) of error/tolerance over the four tolerances")
def _v_dense_prop(ctx):
    r = [v[0] for v in _dense_errors(ctx).values()]
    return max(r) / min(r)


@register_check("convergence.lgvi.order", "ci",
                "hifi order 4, generated polyhedral primary, beta=3, 1 d: LGVI at h = 120, 60, 30 s vs a DOP853 "
                "1e-13 reference; |observed order - 2| (the LGVI is second order)")
def _v_lgvi_order(ctx):
    m = _model("hifi", _system(_poly_primary(ctx, "generated"), order=4))
    y0 = _kicked(m.system, "hifi")
    t = _grid(1.0, 73)                                   # 20-min samples: on every step grid below
    ref = _integrate(m, y0, t, rtol=1e-13, atol=1e-13)
    errs = [_scaled_diff(_integrate(m, y0, t, "lgvi", step=h).Y, ref.Y, y0)
            for h in (120.0, 60.0, 30.0)]
    p = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    return float(max(abs(x - 2.0) for x in p)), \
        "errors " + ", ".join(f"{e:.2e}" for e in errs) + "; orders " + ", ".join(f"{x:.3f}" for x in p)
