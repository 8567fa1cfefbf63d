"""The fidelity-check catalogue (``fidelity check``): what is measured, on which explicit system.

Every check calls the library — models (``mutual_potential.models.build_model``), integrators
(``mutual_potential.integrate``), the expansion (``mutual_potential.expansion``), exact gravity
(``polyhedra.gravity``), the set-up and run layer (``fidelity.setup``, ``fidelity.run``) — and
compares; none re-implements physics. Bounds, units and reasons: ``fidelity/thresholds.toml``.

Systems (explicit, independent of the built-in scenarios):

* primary: the sphere R_A = 390 m (Meyer+23 Table 1) for the simple model; for hifi the generated
  Didymos-like polyhedron ``polyhedra.shapes.didymos_like_primary()`` (ci tier; no data needed) or
  the radar shape ``../shared/data/didymos/didymos_primary.obj`` (full tier; skipped when absent);
* secondary: the ellipsoid a/b = 1.2, b/c = 1.1, R_B = 82 m (Meyer+23 Table 2);
* rho = 2200 kg m^-3, G = 6.674e-11, r = 1200 m, P_A = 2.26 h; initial state = the synchronous
  equilibrium of ``fidelity.setup.equilibrium_state`` (with the primary-figure term for hifi,
  note §E.3) plus the beta = 3 DART-like kick of ``fidelity.setup.impact_delta_v`` (note §E.2).

Normalisations used throughout (so that the numbers are comparable between models):

* energy error: ``max_t |E(t) - E(0)| / |E_free(0)|`` with E the total mechanical energy and
  E_free = orbit + secondary rotation (note §E.9) — the primary's spin energy (~100x larger, nearly
  constant) is left out of the denominator so that it cannot hide an error;
* angular-momentum error: ``max_t |H(t) - H(0)| / (m |R(0) x V(0)|)`` — relative to the orbital
  angular momentum (the part that exchanges with the spins), not to |H| which the primary's spin
  dominates (x25);
* scaled state difference: the integrator's own atol scale (``integrate.atol_scale``: |R0| for R,
  |V0| for V, 1 for quaternions, |w0| for the rates), max over components and samples.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from fidelity.checks.core import CheckSkipped, register_check

G = 6.674e-11            # m^3 kg^-1 s^-2 (note §0)
RHO = 2200.0             # kg m^-3 (Meyer+23 Table 1, rounded)
R_A = 390.0              # m, primary radius (simple model)
R_B = 82.0               # m, secondary volume-equivalent radius
RATIOS = (1.2, 1.1)      # a/b, b/c of the stable secondary (Meyer+23 Table 2)
SEP = 1200.0             # m, initial separation
P_A = 2.26 * 3600.0      # s, primary spin period
BETA = 3.0               # momentum enhancement of the kick (note §E.2)
DAY = 86400.0
YEAR = 365.25 * DAY


# --------------------------------------------------------------------------------------------
# Building blocks (all library calls)
# --------------------------------------------------------------------------------------------


def _secondary():
    from mutual_potential import bodies

    return bodies.ellipsoid_from_ratios(RATIOS[0], RATIOS[1], R_B, RHO)


def _sphere_primary():
    from mutual_potential import bodies

    return bodies.sphere(R_A, RHO)


def _poly(shape: str):
    """The primary polyhedron: "generated" (polyhedra.shapes.didymos_like_primary) or "radar"."""
    from polyhedra import mesh as pmesh
    from polyhedra import shapes

    if shape == "generated":
        return shapes.didymos_like_primary()
    p = shapes.radar_primary_path()
    if p is None:
        raise CheckSkipped(f"radar shape {shapes.RADAR_PRIMARY_RELPATH} not found (full-tier check)")
    return pmesh.to_principal_frame(pmesh.load_mesh(p))


def _poly_primary(ctx, shape: str):
    from mutual_potential import bodies

    return ctx.shared(("poly_body", shape), lambda: bodies.polyhedron_body(_poly(shape), RHO))


def _system(primary, secondary=None, *, tides=False, npa=False, order=2):
    from mutual_potential import models

    t = models.TideSpec(enabled_primary=tides, enabled_secondary=tides)
    n = models.NPASpec(enabled=npa)
    return models.SystemSpec(G, primary, _secondary() if secondary is None else secondary, t, n, order)


def _model(name, system, **opts):
    from mutual_potential import models

    return models.build_model(name, system, **opts)


def _kicked(system, model_name: str):
    """Synchronous equilibrium (note §E.3; primary-figure term for models that see it) + beta=3 kick."""
    from fidelity.setup import apply_impact, equilibrium_state, impact_delta_v, model_uses_primary_figure
    from mutual_potential.state import R, V

    y = equilibrium_state(system, SEP, P_A, model_uses_primary_figure(model_name))
    imp = impact_delta_v(y[R], y[V], system.secondary.mass, BETA)
    return apply_impact(y, imp)


def _equilibrium(system, model_name: str):
    from fidelity.setup import equilibrium_state, model_uses_primary_figure

    return equilibrium_state(system, SEP, P_A, model_uses_primary_figure(model_name))


def _integrate(model, y0, t, method="dop853", rtol=None, atol=None, **kw):
    """integrate_chunk from t=0; raises if the integrator stops early."""
    from mutual_potential import integrate as it

    rtol = it.DEFAULT_RTOL if rtol is None else rtol
    atol = it.DEFAULT_ATOL if atol is None else atol
    st = it.initial_state(model, y0, 0.0, rtol=rtol, atol=atol)
    res = it.integrate_chunk(model, st, np.asarray(t, float), method=method, rtol=rtol, atol=atol, **kw)
    if res.status != 0:
        raise RuntimeError(f"integration stopped: {res.message}")
    return res


def _energy_error(model, res) -> float:
    d = model.diagnostics(res.t, res.Y)
    E = d["energy_total_J"]
    return float(np.max(np.abs(E - E[0])) / abs(d["energy_free_J"][0]))


def _orbital_L(model, y0) -> float:
    return model.system.reduced_mass * float(np.linalg.norm(np.cross(y0[0:3], y0[3:6])))


def _angmom_error(model, res) -> float:
    d = model.diagnostics(res.t, res.Y)
    H = np.column_stack([d["Hx"], d["Hy"], d["Hz"]])
    return float(np.max(np.linalg.norm(H - H[0], axis=1)) / _orbital_L(model, res.Y[0]))


def _unit_q(Y):
    """Copy of samples Y (n, 20) with both quaternions normalised (the attitudes they represent)."""
    Y = np.array(Y, dtype=float)
    for s in (slice(6, 10), slice(13, 17)):
        Y[:, s] /= np.linalg.norm(Y[:, s], axis=1)[:, None]
    return Y


def _scaled_diff(Y1, Y2, y0, cols=slice(None), per_component=False):
    """max |Y1 - Y2| / atol_scale over the selected state components and all samples (quaternions
    normalised first, so the attitudes are compared, not the free norm drift of the integrated q)."""
    from mutual_potential.integrate import atol_scale

    s = atol_scale(y0)
    d = np.max(np.abs(_unit_q(Y1)[:, cols] - _unit_q(Y2)[:, cols]) / s[cols], axis=0)
    return d if per_component else float(np.max(d))


_PARTS = (("R", slice(0, 3)), ("V", slice(3, 6)), ("qA", slice(6, 10)), ("wA", slice(10, 13)),
          ("qB", slice(13, 17)), ("wB", slice(17, 20)))


def _parts_text(d) -> str:
    return ", ".join(f"{n} {np.max(d[s]):.1e}" for n, s in _PARTS)


def _bit_differences(a, b) -> float:
    """Number of entries that are not bit-identical (inf if the shapes differ)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return math.inf
    return float(np.count_nonzero(a.view(np.uint64) != b.view(np.uint64)))


def _grid(days: float, n: int) -> np.ndarray:
    return np.linspace(0.0, days * DAY, n)


# --------------------------------------------------------------------------------------------
# Conservation
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Analytic limits
# --------------------------------------------------------------------------------------------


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


@register_check("analytic.kepler.simple.period", "ci",
                "simple model, two spheres, e = 0.3, 20 revolutions: stroboscopic periods vs the Kepler period")
def _a_kep_s_p(ctx):
    return _kepler_period_err(ctx, "simple")


@register_check("analytic.kepler.simple.elements", "ci", "same run: drift of the osculating a (relative) and e")
def _a_kep_s_e(ctx):
    return _kepler_elements_err(ctx, "simple")


@register_check("analytic.kepler.hifi.period", "ci",
                "hifi (order 4), two spheres, e = 0.3, 20 revolutions: stroboscopic periods vs the Kepler period")
def _a_kep_h_p(ctx):
    return _kepler_period_err(ctx, "hifi")


@register_check("analytic.kepler.hifi.elements", "ci", "same run: drift of the osculating a (relative) and e")
def _a_kep_h_e(ctx):
    return _kepler_elements_err(ctx, "hifi")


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


# --------------------------------------------------------------------------------------------
# Convergence
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Cross-model agreement
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Exact restart
# --------------------------------------------------------------------------------------------


def _chunked_vs_continuous(model, y0, t, cuts):
    """Samples of one integrate_chunk call vs the same samples in pieces (state carried over):
    number of entries (samples and final integrator state) that are not bit-identical."""
    from mutual_potential import integrate as it

    st0 = it.initial_state(model, y0)
    whole = it.integrate_chunk(model, st0, t)
    st = it.initial_state(model, y0)
    pieces = []
    for a, b in zip((0,) + tuple(cuts), tuple(cuts) + (t.size,)):
        r = it.integrate_chunk(model, st, t[a:b])
        if r.status != 0:
            raise RuntimeError(r.message)
        pieces.append(r.Y)
        st = r.state
    Y = np.concatenate(pieces)
    nd = _bit_differences(whole.Y, Y) + _bit_differences(whole.state.y, st.y)
    nd += float(whole.state.t != st.t) + float(whole.state.naccept != st.naccept)
    return nd, f"{t.size} samples in {len(cuts) + 1} pieces, {st.naccept} steps"


_CUTS = (1, 2, 17, 100, 101, 250)      # includes 1-sample pieces and cuts inside one step


@register_check("restart.chunked.simple", "ci",
                "simple model with tides and NPA, beta=3, 5 d: samples in 7 uneven pieces vs one call, "
                "entries not bit-identical")
def _r_chunk_simple(ctx):
    m = _model("simple", _system(_sphere_primary(), tides=True, npa=True))
    return _chunked_vs_continuous(m, _kicked(m.system, "simple"), _grid(5.0, 361), _CUTS)


@register_check("restart.chunked.hifi", "ci",
                "hifi order 4, generated polyhedral primary, tides and NPA, beta=3, 5 d: samples in 7 uneven "
                "pieces vs one call, entries not bit-identical")
def _r_chunk_hifi(ctx):
    m = _model("hifi", _system(_poly_primary(ctx, "generated"), tides=True, npa=True, order=4))
    return _chunked_vs_continuous(m, _kicked(m.system, "hifi"), _grid(5.0, 361), _CUTS)


def _mesh_file(ctx, shape: str) -> str:
    """An OBJ file of the generated primary (temporary, for scenarios that need a mesh path), or the
    radar shape's path."""
    if shape == "radar":
        from polyhedra import shapes

        p = shapes.radar_primary_path()
        if p is None:
            raise CheckSkipped("radar shape not found")
        return str(p)

    def write():
        P = _poly_primary(ctx, "generated").polyhedron
        f = ctx.tmpdir() / "generated_primary.obj"
        # 17 significant digits: the float64 vertices round-trip exactly
        lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(P.vertices, float)]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(P.faces, int)]
        f.write_text("\n".join(lines) + "\n")
        return str(f)

    return ctx.shared(("mesh_file", shape), write)


def _scenario(primary: dict, *, days: float, cadence: float, chunk: int, tides=True, npa=True, order=4,
              name="fidelity-check"):
    from fidelity.config import parse_scenario

    return parse_scenario({
        "name": name,
        "system": {"G": G},
        "primary": {**primary, "density_kg_m3": RHO},
        "secondary": {"shape": "ellipsoid", "axis_ratios": list(RATIOS), "mean_radius_m": R_B,
                      "density_kg_m3": RHO},
        "dissipation": {"tides": tides, "npa": npa},
        "impact": {"beta": BETA},
        "integrator": {"method": "dop853"},
        "run": {"days": days, "output_cadence_s": cadence, "chunk_samples": chunk, "separation_m": SEP,
                "primary_period_h": P_A / 3600.0},
        "hifi": {"order": order},
    }, source="fidelity.checks")


def _resume_vs_continuous(sc, model: str):
    """run_scenario stopped after its 2nd chunk (RunStopped) + resume_run vs one uninterrupted run:
    table entries that are not bit-identical."""
    from fidelity.run import RunStopped, resume_run, run_scenario

    def stop(info):
        if info.index == 1:
            raise RunStopped("fidelity check: stop after chunk 1")

    with tempfile.TemporaryDirectory(prefix="fidelity-check-resume-") as tmp:
        out = Path(tmp) / "run"
        cut = run_scenario(sc, model=model, out_dir=out, callback=stop)
        if cut.status != "stopped":
            raise RuntimeError(f"the interrupted run did not stop: {cut.status}")
        res = resume_run(out)
        if res.status != "completed":
            raise RuntimeError(f"resumed run: {res.status} ({res.message})")
        ref = run_scenario(sc, model=model)
        nd = 0.0
        for col, v in ref.table.items():
            nd += _bit_differences(v, res.table[col]) if col in res.table else math.inf
        n = ref.table["t_s"].size
    return nd, f"{len(ref.table)} columns x {n} samples, {sc.run.chunk_samples} samples per chunk"


@register_check("restart.resume.simple", "ci",
                "fidelity.run: simple model with tides and NPA, beta=3, 2 d, stopped after chunk 2 and resumed from "
                "its checkpoint vs an uninterrupted run: output entries not bit-identical")
def _r_resume_simple(ctx):
    sc = _scenario({"shape": "sphere", "radius_m": R_A}, days=2.0, cadence=1800.0, chunk=16)
    return _resume_vs_continuous(sc, "simple")


@register_check("restart.resume.hifi", "ci",
                "fidelity.run: hifi order 4, generated polyhedral primary (mesh file), tides and NPA, beta=3, 2 d, "
                "stopped after chunk 2 and resumed vs uninterrupted: output entries not bit-identical")
def _r_resume_hifi(ctx):
    sc = _scenario({"shape": "polyhedron", "mesh": _mesh_file(ctx, "generated")}, days=2.0, cadence=1800.0,
                   chunk=16)
    return _resume_vs_continuous(sc, "hifi")


@register_check("restart.resume.hifi_radar", "full",
                "the same with the radar shape (mesh file ../shared/data/didymos/didymos_primary.obj)")
def _r_resume_hifi_radar(ctx):
    sc = _scenario({"shape": "polyhedron", "mesh": _mesh_file(ctx, "radar")}, days=2.0, cadence=1800.0,
                   chunk=16)
    return _resume_vs_continuous(sc, "hifi")


# --------------------------------------------------------------------------------------------
# Tidal energy identity (note §B.4)
# --------------------------------------------------------------------------------------------


def _tidal_run(ctx, model: str, primary_key: str, days: float):
    def run():
        from fidelity.run import run_scenario

        if primary_key == "sphere":
            prim = {"shape": "sphere", "radius_m": R_A}
        else:
            prim = {"shape": "polyhedron", "mesh": _mesh_file(ctx, primary_key)}
        sc = _scenario(prim, days=days, cadence=60.0, chunk=4096, tides=True, npa=False)
        res = run_scenario(sc, model=model)
        if res.status != "completed":
            raise RuntimeError(f"run {res.status}: {res.message}")
        return res

    return ctx.shared(("tidal", model, primary_key, days), run)


def _tidal_identity(res):
    tb = res.summary["conservation"]["tidal_bookkeeping"]
    return abs(tb["residual_J"]) / abs(tb["tidal_work_J"]), \
        f"tidal work {tb['tidal_work_J']:.6g} J, energy change {tb['energy_change_J']:.6g} J"


def _tidal_H(res):
    from mutual_potential.state import R as _R, V as _V

    t = res.table
    H = np.column_stack([t["Hx"], t["Hy"], t["Hz"]])
    y0 = res.setup.y0
    L = res.setup.system.reduced_mass * np.linalg.norm(np.cross(y0[_R], y0[_V]))
    return float(np.max(np.linalg.norm(H - H[0], axis=1)) / L)


@register_check("tides.energy_identity.simple", "ci",
                "fidelity.run, simple model, tides on (NPA off), beta=3, 10 d at a 60-s cadence: |E(T) - E(0) - "
                "int P_tide dt| / |int P_tide dt| (summary tidal bookkeeping)")
def _t_id_simple(ctx):
    return _tidal_identity(_tidal_run(ctx, "simple", "sphere", 10.0))


@register_check("tides.angmom.simple", "ci", "same run: angular-momentum error (tidal torques cancel exactly)")
def _t_h_simple(ctx):
    return _tidal_H(_tidal_run(ctx, "simple", "sphere", 10.0))


@register_check("tides.energy_identity.hifi", "ci",
                "fidelity.run, hifi order 4, generated polyhedral primary, tides on (NPA off), beta=3, 5 d at a "
                "60-s cadence: |E(T) - E(0) - int P_tide dt| / |int P_tide dt|")
def _t_id_hifi(ctx):
    return _tidal_identity(_tidal_run(ctx, "hifi", "generated", 5.0))


@register_check("tides.angmom.hifi", "ci", "same run: angular-momentum error")
def _t_h_hifi(ctx):
    return _tidal_H(_tidal_run(ctx, "hifi", "generated", 5.0))



# GUBAS replays and the independent tidal checks (fidelity/checks/external.py)
from fidelity.checks import external as _external  # noqa: E402,F401 - registers its checks
