"""Set-up physics (fidelity.setup) against the note's test vectors (note §H) and independent
computations: synchronous equilibrium, closed-form and iterative density, DART-like impact,
stroboscopic period."""

import math

import numpy as np
import pytest

from fidelity.config import load_scenario
from fidelity.setup import (
    build_setup,
    closed_form_density,
    fit_density_stroboscopic,
    impact_delta_v,
    make_body,
    osculating_elements,
    primary_epsilon,
    secondary_epsilon,
    stroboscopic_period,
    synchronous_rate,
)
from fidelity.units import DEG, HOUR_S


#: The paper's spherical primary, R_A = 390 m exactly (Meyer+23 Table 1): the note's test vectors
#: (§H) are computed for it. The built-in scenarios use the polyhedral primary ("default" mesh),
#: whose volume-equivalent sphere the simple model uses (R_eq = 390.04 m for the radar shape).
PAPER_SPHERE = {"primary.shape": "sphere", "primary.radius_m": 390.0}


def paper_scenario(name):
    return load_scenario(name).with_overrides(PAPER_SPHERE)


@pytest.fixture(scope="module")
def stable():
    return paper_scenario("didymos-stable")


@pytest.fixture(scope="module")
def unstable():
    return paper_scenario("didymos-unstable")


def e_direct(R, V, mu):
    """Eccentricity from the Laplace-Runge-Lenz vector, written independently here (note §E.8)."""
    R, V = np.asarray(R, float), np.asarray(V, float)
    h = np.cross(R, V)
    return float(np.linalg.norm(np.cross(V, h) / mu - R / np.linalg.norm(R)))


def test_bodies_from_scenario_match_note_A1(stable, unstable):
    # note §H #1-#3, quoted to 5-6 significant digits -> rel 1e-5
    B = make_body(stable.secondary, "secondary")
    assert B.semiaxes == pytest.approx((95.587, 79.656, 72.414), rel=1e-5)
    assert B.shape_parameter == pytest.approx(0.180328, rel=1e-5)
    assert make_body(unstable.secondary, "secondary").semiaxes == pytest.approx((111.999, 79.999, 61.538), rel=1e-5)
    A = make_body(stable.primary, "primary")
    assert A.mass == pytest.approx(5.46645e11, rel=1e-5)
    assert B.mass == pytest.approx(5.08104e9, rel=1e-5)


def test_synchronous_rate_note_H5(stable):
    setup, _ = build_setup(stable)
    # note §H #5: 1.46078e-4 rad/s, 6 significant digits -> |error| <= 0.5e-9 rad/s
    assert abs(setup.sync_rate - 1.46078e-4) <= 0.5e-9
    # independent: Kepler rate times sqrt(1 + eps) with eps = 3/(2 r^2) (2a^2 - b^2 - c^2)/5 (note §E.3)
    a, b, c = setup.system.secondary.semiaxes
    r = 1200.0
    eps = 1.5 / r**2 * (2 * a * a - b * b - c * c) / 5.0
    n_kep = math.sqrt(setup.system.mu / r**3)
    assert setup.sync_rate == pytest.approx(n_kep * math.sqrt(1 + eps), rel=1e-14)  # same formula, round-off
    assert secondary_epsilon(setup.system.secondary, r) == pytest.approx(eps, rel=1e-13)
    # a sphere primary adds nothing; the eps_A option only matters for a non-spherical primary
    assert primary_epsilon(setup.system.primary, r) == 0.0


def test_primary_epsilon_for_oblate_primary():
    from mutual_potential.bodies import ellipsoid

    A = ellipsoid(400.0, 400.0, 370.0, 2200.0)  # oblate, a = b: C - (A+B)/2 = M (2a^2 - a^2 - c^2)/5 = M (a^2 - c^2)/5
    r = 1200.0
    assert primary_epsilon(A, r) == pytest.approx(1.5 / r**2 * (400.0**2 - 370.0**2) / 5.0, rel=1e-12)
    B = ellipsoid(95.0, 80.0, 72.0, 2200.0)
    w0 = synchronous_rate(6.674e-11, A, B, r, include_primary_figure=False)
    w1 = synchronous_rate(6.674e-11, A, B, r, include_primary_figure=True)
    assert w1 > w0  # an oblate primary pulls harder in its equatorial plane -> faster synchronous rate


@pytest.mark.parametrize("name,eps", [("didymos-stable", 1.393e-3), ("didymos-unstable", 3.104e-3)])
def test_equilibrium_osculating_eccentricity_note_H6(name, eps):
    setup, _ = build_setup(paper_scenario(name))
    y = setup.y_pre_impact
    el = osculating_elements(y, setup.system.mu)
    # note §H #6, 4 significant digits -> |error| <= 0.5e-6
    assert abs(el["e"] - eps) <= 0.5e-6
    # exact identity e_osc = r v^2/mu - 1 = eps (secondary at periapsis), to round-off
    r, v = np.linalg.norm(y[0:3]), np.linalg.norm(y[3:6])
    assert el["e"] == pytest.approx(r * v * v / setup.system.mu - 1.0, abs=1e-13)
    assert el["e"] == pytest.approx(e_direct(y[0:3], y[3:6], setup.system.mu), abs=1e-13)
    assert el["a_m"] == pytest.approx(1200.0 / (1 - el["e"]), rel=1e-12)  # a_osc = r/(1-eps)


def test_equilibrium_state_layout(stable):
    setup, model = build_setup(stable)
    y = setup.y_pre_impact
    # secondary at +x, moving +y, orbit normal +z (N frame convention of DESIGN.md)
    assert np.allclose(y[0:3], [1200.0, 0, 0]) and y[4] > 0 and y[3] == 0 and y[5] == 0
    # long axis (body x) points from the secondary toward the primary: libration = 0 in equilibrium
    d = model.diagnostics([0.0], y)
    assert abs(d["libration_rad"][0]) < 1e-12 and abs(d["yaw_rad"][0]) < 1e-12
    assert y[12] == pytest.approx(2 * math.pi / (2.26 * HOUR_S), rel=1e-15)
    assert y[19] == pytest.approx(setup.sync_rate, rel=1e-15)


def test_equilibrium_is_a_fixed_point_of_the_model(stable):
    """The synchronous equilibrium of note §E.3 is exact for the sphere-ellipsoid model: in the
    rotating frame nothing moves, i.e. dV/dt = w x V and the spin rates are constant."""
    setup, model = build_setup(stable.with_overrides({"dissipation.tides": False, "dissipation.npa": False}))
    y = setup.y_pre_impact
    f = model.derivative(y)
    w = np.array([0.0, 0.0, setup.sync_rate])
    # centripetal balance: |dV/dt| = r w^2 to round-off of the force (rel 1e-12)
    assert np.allclose(f[3:6], np.cross(w, y[3:6]), rtol=0, atol=1e-12 * 1200 * setup.sync_rate**2)
    assert np.allclose(f[17:20], 0.0, atol=1e-12 * setup.sync_rate**2)  # no torque at alignment


@pytest.mark.parametrize("name,rho", [("didymos-stable", 2210.3), ("didymos-unstable", 2206.5)])
def test_closed_form_density_note_H7(name, rho):
    s = paper_scenario(name)
    # note §H #7, quoted to 0.1 kg/m^3 -> |error| <= 0.05
    assert abs(closed_form_density(s) - rho) <= 0.05
    # consistency: at the fitted density the synchronous period is exactly 11.92 h
    fitted = closed_form_density(s)
    setup, _ = build_setup(s.with_overrides({"primary.density_kg_m3": fitted, "secondary.density_kg_m3": fitted}))
    assert 2 * math.pi / setup.sync_rate == pytest.approx(11.92 * HOUR_S, rel=1e-13)
    # the run.fit_density switch uses the same closed form for the simple model
    setup2, _ = build_setup(s.with_overrides({"run.fit_density": True}))
    assert setup2.density_secondary == fitted and setup2.density_primary == fitted


def test_dart_delta_v_note_H8(stable):
    setup, _ = build_setup(stable)
    im = setup.impact
    # note §H #8, 4 significant digits -> rel 5e-4 per component
    assert im.dv_N == pytest.approx([1.108e-4, -1.885e-3, 1.125e-4], rel=5e-4)
    assert abs(im.magnitude - 1.892e-3) <= 0.5e-6
    # the orbit frame equals N at this epoch (secondary at +x moving +y)
    assert np.allclose(im.dv_rth, im.dv_N, atol=1e-18)
    # momentum balance of the recommended form: along-track (along n) momentum = beta M_imp u_t,
    # radial and normal momentum = M_imp u_r, M_imp u_h (ejecta recoil only along n)
    MB = setup.system.secondary.mass
    u = im.u_N
    assert MB * im.dv_N[1] == pytest.approx(3.0 * 536.0 * u[1], rel=1e-13)
    assert MB * im.dv_N[0] == pytest.approx(536.0 * u[0], rel=1e-13)
    assert np.linalg.norm(u) == pytest.approx(6143.0, rel=1e-15)
    # Delta v_t / v = -1.076 % (note §E.2), 4 digits
    v = np.linalg.norm(setup.y_pre_impact[3:6])
    assert im.dv_N[1] / v == pytest.approx(-1.076e-2, abs=0.5e-5)
    # applied to the secondary's velocity: V += dv (R points A -> B); R and spins unchanged
    assert np.array_equal(setup.y0[3:6], setup.y_pre_impact[3:6] + im.dv_N)
    assert np.array_equal(np.delete(setup.y0, [3, 4, 5]), np.delete(setup.y_pre_impact, [3, 4, 5]))


def test_delta_v_options():
    R, V = np.array([1200.0, 0, 0]), np.array([0, 0.175, 0])
    rec = impact_delta_v(R, V, 5.08104e9, 3.0)
    printed = impact_delta_v(R, V, 5.08104e9, 3.0, formula="as-printed")
    # as printed, the ejecta term (beta-1)|u| n is prograde (note §E.2 discrepancy): dv_t > 0
    assert printed.dv_rth[1] > 0 > rec.dv_rth[1]
    assert printed.dv_rth[1] == pytest.approx(536.0 / 5.08104e9 * (6143.0 * (2.0 - math.cos(10 * DEG) ** 2)), rel=1e-12)
    flipped = impact_delta_v(R, V, 5.08104e9, 3.0, sign_radial=-1, sign_normal=-1)
    assert flipped.dv_rth == pytest.approx(rec.dv_rth * np.array([-1, 1, -1]), rel=1e-15)
    one = impact_delta_v(R, V, 5.08104e9, 1.0)  # beta = 1: no ejecta, dv = M_imp u / M_B
    assert np.allclose(one.dv_N, 536.0 / 5.08104e9 * one.u_N, rtol=1e-15, atol=0)
    # geometry is relative to the orbit: rotating the state rotates dv
    c, s = math.cos(1.0), math.sin(1.0)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    rot = impact_delta_v(Rz @ R, Rz @ V, 5.08104e9, 3.0)
    assert np.allclose(rot.dv_N, Rz @ rec.dv_N, rtol=0, atol=1e-18)


def test_osculating_e_after_kick(stable):
    setup, _ = build_setup(stable)
    el = osculating_elements(setup.y0, setup.system.mu)
    # linear estimate e ~ 2|dv_t|/v = 0.022 (note §E.2), the paper says "around 0.02"; the
    # equilibrium offset eps = 1.4e-3 and the second-order terms move it by ~10 %: require 0.015-0.025
    assert 0.015 <= el["e"] <= 0.025
    # equal to the direct Laplace-Runge-Lenz computation (round-off)
    assert el["e"] == pytest.approx(e_direct(setup.y0[0:3], setup.y0[3:6], setup.system.mu), abs=1e-13)
    # and the inclination is the out-of-plane kick angle: tan i = dv_h / v_t
    v_t = setup.y0[4]
    assert el["inc_rad"] == pytest.approx(math.atan2(setup.impact.dv_N[2], v_t), rel=1e-10)


def _kepler_samples(e, n, t):
    """Keplerian relative orbit in the x-y plane (periapsis on +x), semimajor axis 1 m."""
    M = n * t
    E = M.copy()
    for _ in range(50):  # Newton on Kepler's equation, converged to round-off
        E -= (E - e * np.sin(E) - M) / (1 - e * np.cos(E))
    x, y = np.cos(E) - e, math.sqrt(1 - e * e) * np.sin(E)
    Edot = n / (1 - e * np.cos(E))
    vx, vy = -np.sin(E) * Edot, math.sqrt(1 - e * e) * np.cos(E) * Edot
    z = np.zeros_like(t)
    return np.column_stack([x, y, z]), np.column_stack([vx, vy, z])


@pytest.mark.parametrize("e", [0.0, 0.02, 0.3])
def test_stroboscopic_period_of_kepler_orbit(e):
    # For a Keplerian orbit the inertial longitude returns to its start every 2 pi/n exactly,
    # whatever e. 200 samples per orbit, sampling phase not aligned with the period.
    n = 2 * math.pi / 43000.0
    t = np.arange(0.0, 10.2 * 43000.0, 43000.0 / 200.0) + 0.0
    R, V = _kepler_samples(e, n, t + 1234.5)
    sp = stroboscopic_period(t, R, V)
    assert sp.periods.size == 10
    # cubic Hermite with exact derivatives: local error ~ (dt)^4 lambda''''/384 ~ 1e-9 of P at e=0.3
    assert np.allclose(sp.periods, 43000.0, rtol=1e-7)
    assert sp.mean == pytest.approx(43000.0, rel=1e-9)


def test_stroboscopic_period_needs_a_revolution():
    t = np.linspace(0, 1000.0, 20)
    R, V = _kepler_samples(0.0, 2 * math.pi / 43000.0, t)
    with pytest.raises(ValueError):
        stroboscopic_period(t, R, V)


def test_iterative_density_fit_agrees_with_closed_form(stable):
    """The general propagate-and-measure fit (note §E.5) recovers the closed form (note §E.3) for
    the simple model, whose equilibrium is exact, starting from 2200 kg/m^3.

    Tolerance: the fit stops at |P/P_target - 1| < 1e-10, i.e. |d rho/rho| < 2e-10 (rho ~ P^-2);
    the period measured over 2 days at rtol = 1e-12 carries an integration error ~1e-11 and the
    Hermite/Brent crossing error is ~1e-13 of P. 1e-8 relative leaves a 50x margin.
    """
    fit = fit_density_stroboscopic(stable, "simple", start_density=2200.0, days=2.0, rtol_period=1e-10)
    rho_cf = closed_form_density(stable)
    assert fit.density == pytest.approx(rho_cf, rel=1e-8)
    assert 2 <= len(fit.history) <= 6  # converges in a few steps (note §E.5)
    assert fit.history[0][0] == 2200.0
    # at 2200 kg/m^3 the period is 11.948 h (note §E.3): the first measurement shows it
    assert fit.history[0][1] / HOUR_S == pytest.approx(11.948, abs=5e-4)


def test_density_fit_converging_on_the_last_iteration(stable):
    """A fit whose last allowed update converges returns it (the period measured after the last
    update is checked), and one that has not converged still raises.

    For the simple model the equilibrium period is exactly P ~ rho^(-1/2) (note §E.3), so the first
    update rho (P/P_target)^2 lands on the closed form to the period's measurement error (~1e-11 over
    1 d): with max_iter = 1 the fit converges exactly on its last iteration. Tolerance 1e-8 on P
    (1000x that error) and 2e-8 on rho (rho ~ P^-2).
    """
    fit = fit_density_stroboscopic(stable, "simple", start_density=2000.0, days=1.0, rtol_period=1e-8, max_iter=1)
    assert len(fit.history) == 2  # the start and the one update
    assert fit.density == pytest.approx(closed_form_density(stable), rel=2e-8)
    with pytest.raises(RuntimeError, match="did not converge in 0 iterations"):
        fit_density_stroboscopic(stable, "simple", start_density=2000.0, days=1.0, rtol_period=1e-8, max_iter=0)


# ------------------------------------------------------------------ polyhedral Didymos primary


def test_default_mesh_is_radar_shape_or_generated():
    """``mesh = "default"``: the radar shape when ../shared is present, else the generated one."""
    from polyhedra import shapes

    s = load_scenario("didymos-stable")
    assert s.primary.shape == "polyhedron" and s.primary.mesh == "default"
    A = make_body(s.primary, "primary")
    assert A.kind == "polyhedron"
    radar = shapes.radar_primary_path()
    if radar is not None:
        assert A.polyhedron.source.endswith("didymos_primary.obj")
        # note §H #14: V = 2.48548e8 m^3, R_eq = 390.04 m (6 digits -> rel 5e-6; 5 digits -> 0.005 m)
        assert A.volume == pytest.approx(2.48548e8, rel=5e-6)
        assert A.radius_eq == pytest.approx(390.04, abs=0.005)
    else:
        assert A.polyhedron.source.startswith("didymos_like_primary")
        assert A.radius_eq == pytest.approx(390.0, rel=1e-12)  # scaled to R_eq exactly
    assert A.density == 2200.0


def test_default_mesh_only_for_primary():
    from fidelity.config import ConfigError

    with pytest.raises(ConfigError) as ei:
        load_scenario("didymos-stable").with_overrides({"secondary.shape": "polyhedron", "secondary.mesh": "default"})
    assert ei.value.field == "secondary.mesh"


def test_simple_model_uses_volume_equivalent_sphere():
    """The simple model replaces the polyhedral primary by the sphere of the same mass and density
    with the volume-equivalent radius; the set-up records it. Independent check: the mass is the mesh
    volume (signed tetrahedra, polyhedra.mesh.Polyhedron.volume) times the density."""
    s = load_scenario("didymos-stable")
    setup, mdl = build_setup(s, "simple")
    A = setup.system.primary
    poly = make_body(s.primary, "primary").polyhedron
    assert A.kind == "sphere"
    assert A.mass == pytest.approx(poly.volume * 2200.0, rel=1e-13)  # same mass (round-off of R_eq^3)
    assert A.radius_eq == pytest.approx((3 * poly.volume / (4 * math.pi)) ** (1 / 3), rel=1e-14)
    assert A.inertia[0] == pytest.approx(0.4 * A.mass * A.radius_eq ** 2, rel=1e-14)
    ap = setup.primary_approximation
    assert ap is not None and ap["replaced_kind"] == "polyhedron" and ap["mesh"] == poly.source
    assert ap["radius_eq_m"] == pytest.approx(A.radius_eq, rel=1e-14) and ap["mass_kg"] == pytest.approx(A.mass, rel=1e-13)
    # the equilibrium is the sphere-ellipsoid one (no eps_A): Scheeres (2009) rate with this mass
    B = setup.system.secondary
    r = s.run.separation_m
    a, b, c = B.semiaxes
    w = math.sqrt(6.674e-11 * (A.mass + B.mass) / r**3 * (1 + 1.5 / r**2 * (2 * a * a - b * b - c * c) / 5))
    assert setup.sync_rate == pytest.approx(w, rel=1e-14)
    # an explicit sphere is used as given (nothing recorded)
    setup2, _ = build_setup(s.with_overrides({"primary.shape": "sphere", "primary.radius_m": 390.0}), "simple")
    assert setup2.primary_approximation is None and setup2.system.primary.radius_eq == 390.0


def test_summary_records_primary_shape(tmp_path):
    from fidelity.run import run_scenario

    r = run_scenario(load_scenario("didymos-stable").with_overrides(
        {"run.days": 0.25, "run.output_cadence_s": 3600.0}), "simple")
    res = r.summary["resolved"]
    assert res["primary"]["kind"] == "sphere"
    assert res["primary_approximation"]["replaced_kind"] == "polyhedron"
    assert res["primary_shape_source"] == res["primary_approximation"]["mesh"]
