"""Physics of the "hifi" model (full two-rigid-body problem, order-N mutual potential; note §D.6–D.10):
conservation laws, the order-2 sphere limit against the simple model, finite differences of the
potential, tidal energy identity (note §B.4), the Lie-group variational integrator (note §D.10),
guards, bad input, and the CLI end to end.

Didymos cases use the built-in scenario "didymos-stable" (polyhedral primary: the radar shape
../shared/data/didymos/didymos_primary.obj when present, else polyhedra.shapes.didymos_like_primary();
secondary ellipsoid 1.2/1.1; beta = 3 kick) through fidelity.setup.build_setup, the production path.

Energy errors are normalised by |E_free(0)| = |orbit + secondary| energy (~8e7 J), not by the total
(~1e10 J, dominated by the primary's spin, which would hide errors 100x).
"""
import math

import numpy as np
import pytest

from fidelity.config import load_scenario
from fidelity.setup import apply_impact, build_setup, equilibrium_state, impact_delta_v
from mutual_potential import bodies, integrate, models
from mutual_potential.expansion import ExpansionOrderError
from mutual_potential.kernels import lgvi as klg
from mutual_potential.kernels import npa as knpa
from mutual_potential.kernels import tides as ktd
from mutual_potential.kernels.frames import quat_mult, quat_to_dcm
from mutual_potential.state import pack_state

G = 6.674e-11
DAY = 86400.0
YEAR = 365.25 * DAY


def didymos(order=4, tides=False, npa=False, **over):
    sc = load_scenario("didymos-stable").with_overrides(
        {"hifi.order": order, "dissipation.tides": tides, "dissipation.npa": npa, "run.days": 30.0, **over})
    return build_setup(sc, "hifi")


def run(m, y0, t, **kw):
    res = integrate.integrate_chunk(m, integrate.initial_state(m, y0, **{k: kw[k] for k in ("rtol", "atol") if k in kw}),
                                    t, **kw)
    assert res.status == 0, res.message
    return res


def H_of(d):
    return np.column_stack([d["Hx"], d["Hy"], d["Hz"]])


def test_didymos_primary_is_polyhedron_in_principal_frame():
    setup, m = didymos()
    A = m.system.primary
    assert A.kind == "polyhedron" and m.options["order"] == 4
    T = A.integrals(2)
    tr = T[2, 0, 0] + T[0, 2, 0] + T[0, 0, 2]
    # to_principal_frame leaves products of inertia at round-off (~1e-15 of the trace)
    assert max(abs(T[1, 1, 0]), abs(T[1, 0, 1]), abs(T[0, 1, 1])) < 1e-12 * tr


def test_conservative_order4_conserves_energy_and_momentum_30_days():
    setup, m = didymos()
    t = np.linspace(0.0, 30 * DAY, 721)
    res = run(m, setup.y0, t, rtol=1e-13, atol=1e-13)
    d = m.diagnostics(res.t, res.Y)
    E = d["energy_total_J"]
    Ef0 = abs(d["energy_free_J"][0])
    # issue 3 requirement: <= 1e-10 relative over 30 days at tight tolerance (measured 2.3e-11 at
    # rtol = atol = 1e-13, normalised by the free energy, i.e. 1e-10 of the total would be 100x looser)
    assert np.max(np.abs(E - E[0])) / Ef0 <= 1e-10
    # the orbit really exchanges energy with the primary's spin (non-spherical primary), so the
    # total-energy test is not trivially satisfied by a decoupled primary: E_primary varies by far more
    assert np.ptp(d["energy_primary_J"]) / Ef0 > 1e-6
    H = H_of(d)
    dH = np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0])
    # measured 1.3e-12 (DOP853 does not conserve H exactly; error ~ tolerance). Discriminating: the
    # gravitational torque on A alone would change H by |M_A| t, checked to be > 1e-8 |H| here, i.e.
    # 1000x the bound (above 1e-5 with the radar shape, 8e-7 with the more axisymmetric
    # generated primary used when ../shared is absent).
    assert dH <= 1e-11
    der = m.derivative(setup.y0)
    IA = np.array(m.system.primary.inertia)
    wA = setup.y0[10:13]
    MA = IA * der[10:13] + np.cross(wA, IA * wA)           # Euler: torque on A (A body)
    assert np.linalg.norm(MA) * 30 * DAY / np.linalg.norm(H[0]) > 1e-8


def test_order2_sphere_primary_reproduces_simple_model():
    A = bodies.sphere(390.0, 2200.0)
    B = bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, 2200.0)
    s = models.SystemSpec(G, A, B, models.TideSpec(True, True), models.NPASpec(True), order=2)
    ms, mh = models.build_model("simple", s), models.build_model("hifi", s)
    y = equilibrium_state(s, 1200.0, 2.26 * 3600.0)
    y0 = apply_impact(y, impact_delta_v(y[0:3], y[3:6], B.mass, 3.0))
    t = np.linspace(0.0, 30 * DAY, 721)
    rs = run(ms, y0, t, rtol=1e-12, atol=1e-12)
    rh = run(mh, y0, t, rtol=1e-12, atol=1e-12)
    Ys, Yh = rs.Y, rh.Y
    # Degree 2 with a point-mass (sphere) primary is MacCullagh exactly (note §D.6), and the tides/NPA
    # are the same kernels, so the two models integrate the same ODE; the difference is the
    # integration error of the two step sequences (the hifi state also carries the primary's 2.26-h
    # attitude rotation, which the simple model holds fixed). Requirement: <= 1e-8 relative.
    rel = lambda a, b, s_: np.max(np.linalg.norm(a - b, axis=1)) / s_  # noqa: E731
    assert rel(Yh[:, 0:3], Ys[:, 0:3], np.linalg.norm(y0[0:3])) <= 1e-8
    assert rel(Yh[:, 3:6], Ys[:, 3:6], np.linalg.norm(y0[3:6])) <= 1e-8
    qd = np.minimum(np.linalg.norm(Yh[:, 13:17] - Ys[:, 13:17], axis=1),
                    np.linalg.norm(Yh[:, 13:17] + Ys[:, 13:17], axis=1))
    assert np.max(qd) <= 1e-8
    assert rel(Yh[:, 17:20], Ys[:, 17:20], np.linalg.norm(y0[17:20])) <= 1e-8
    # primary spin as an inertial vector (frame-independent comparison)
    wAh = np.array([quat_to_dcm(q) @ w for q, w in zip(Yh[:, 6:10], Yh[:, 10:13])])
    wAs = np.array([quat_to_dcm(q) @ w for q, w in zip(Ys[:, 6:10], Ys[:, 10:13])])
    assert rel(wAh, wAs, np.linalg.norm(y0[10:13])) <= 1e-8
    # the libration is real (otherwise the comparison would be trivial): > 5 deg
    assert np.max(np.abs(mh.diagnostics(rh.t, rh.Y)["libration_rad"])) > math.radians(5.0)


def _rotated_body(q, k, ang):
    """q (x) exp(ang/2 e_k): rotation of a body by ang about its own axis k."""
    d = np.zeros(4)
    d[0] = math.cos(0.5 * ang)
    d[1 + k] = math.sin(0.5 * ang)
    return quat_mult(q, d)


def test_rhs_gravity_agrees_with_finite_differences_of_the_potential():
    setup, m = didymos(order=4)
    y = pack_state([1150.0, 220.0, -90.0], [0.01, 0.17, 0.004], QA=[0.9, 0.2, -0.3, 0.25],
                   WA=[1e-5, -2e-5, 7.7e-4], QB=[0.4, -0.1, 0.2, 0.85], WB=[3e-6, -1e-6, 1.5e-4])
    f = m.derivative(y)
    sysm = m.system
    mred = sysm.reduced_mass
    V = lambda yy: float(m.potential(yy[None])[0])  # noqa: E731
    # force: m dV/dt = -dV/dR (N components). Central differences, step 0.05 m: round-off
    # |V| eps / h ~ 1e-6 N, truncation |V| (h/r)^2 / r ~ 1e-4 N, vs |F| ~ 1.3e5 N.
    F = mred * f[3:6]
    Ffd = np.empty(3)
    for i in range(3):
        yp, ym = y.copy(), y.copy()
        yp[i] += 0.05
        ym[i] -= 0.05
        Ffd[i] = -(V(yp) - V(ym)) / 0.1
    assert np.allclose(F, Ffd, rtol=0, atol=1e-8 * np.linalg.norm(F))
    # torques from Euler's equations, M = I w' + w x I w (body components), against
    # -dV/dtheta_k for a rotation of that body about its own axis k (note §0 sign convention).
    # Step 1e-4 rad: round-off |V| eps / 1e-4 ~ 3e-4 N m, truncation |M| 1e-8, vs |M_B| ~ 1e5 N m.
    for qs, ws, I in ((slice(6, 10), slice(10, 13), sysm.primary.inertia),
                      (slice(13, 17), slice(17, 20), sysm.secondary.inertia)):
        I = np.array(I)
        w = y[ws]
        M = I * f[ws] + np.cross(w, I * w)
        Mfd = np.empty(3)
        for k in range(3):
            yp, ym = y.copy(), y.copy()
            yp[qs] = _rotated_body(y[qs], k, 1e-4)
            ym[qs] = _rotated_body(y[qs], k, -1e-4)
            Mfd[k] = -(V(yp) - V(ym)) / 2e-4
        assert np.linalg.norm(M) > 1e3  # both torques are substantial (polyhedral A, ellipsoidal B)
        assert np.allclose(M, Mfd, rtol=0, atol=1e-7 * np.linalg.norm(M))
    # kinematics: R' = V, q' = 1/2 q (x) (0, w)
    assert np.array_equal(f[0:3], y[3:6])
    for qs, ws in ((slice(6, 10), slice(10, 13)), (slice(13, 17), slice(17, 20))):
        q = y[qs] / np.linalg.norm(y[qs])
        assert np.allclose(f[qs], 0.5 * quat_mult(q, np.r_[0.0, y[ws]]), rtol=0, atol=1e-18)


def test_tides_conserve_momentum_and_dissipate_energy():
    setup, m = didymos(order=4, tides=True, npa=True)
    T = 2 * DAY
    t = np.arange(0.0, T + 1.0, 60.0)
    # rtol 3e-14, not the 1e-13 of the other tests: the energy identity below is checked to 3e-5 of
    # the ~12 J dissipated, i.e. ~4e-4 J, while E_total ~ 1e10 J (the primary's spin), so at 1e-13 the
    # integration error of E_total alone is of the size of the bound (measured 1.8e-5 and 3.3e-5 of W
    # without and with the reversal step cap, kernels/reversal.py, whose steps sit closer to the
    # tolerance); at 3e-14 it is 1.6e-6 ... 2.8e-6 of W, and the test measures the identity.
    res = run(m, setup.y0, t, rtol=3e-14, atol=3e-14)
    d = m.diagnostics(res.t, res.Y)
    H = H_of(d)
    H0 = np.linalg.norm(H[0])
    # tidal torques on A, B and the orbit cancel exactly (note §B.4) and NPA only redistributes B's
    # spin; bound as in the conservative test.
    assert np.max(np.linalg.norm(H - H[0], axis=1)) / H0 <= 1e-11
    Y = res.Y

    def to_n(q, w):
        return np.array([quat_to_dcm(qq) @ ww for qq, ww in zip(q, w)])

    wa, wb = to_n(Y[:, 6:10], Y[:, 10:13]), to_n(Y[:, 13:17], Y[:, 17:20])
    # Discriminating: without the orbit torque the model's own tidal torques would change H by
    # |Gamma_A + Gamma_B| T, which must exceed the bound above by far (100x) for the test to mean anything
    GA, GB, _ = ktd.tidal_torques(Y[0, 0:3], Y[0, 3:6], wa[0], wb[0], m.tide_p)
    assert np.linalg.norm(GA + GB) * T / H0 > 100 * 1e-11
    # energy identity (note §B.4): dE/dt = -sum_i Gamma_i |phidot_i,perp| + Edot_NPA (w_B . Gamma_NPA)
    IB = np.array(m.system.secondary.inertia)
    P = np.array([ktd.tidal_power(Y[k, 0:3], Y[k, 3:6], wa[k], wb[k], m.tide_p)
                  + knpa.npa_rate(Y[k, 17:20], IB, m.npa_p) for k in range(t.size)])
    assert np.all(P <= 0.0)
    W = np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(t))
    E = d["energy_total_J"]
    dE = E[-1] - E[0]
    assert dE < 0.0 and W < -1.0   # a few J per day are dissipated (tidal work ~ -6 J/day)
    # tolerance: trapezoid error of a power with kinks at the tidal direction reversals (P is
    # continuous, -Gamma |phidot_perp|, but its slope jumps; O(dt^2) per kink, 60-s samples) plus the
    # integration error (rtol 3e-14, above); measured 1.6e-6 (step cap on) and 2.8e-6 (off) relative.
    assert abs(dE - W) <= 3e-5 * abs(W)
    # monotone decrease, up to the integration error between samples
    assert np.all(np.diff(E) <= 1e-11 * abs(d["energy_free_J"][0]))


# ------------------------------------------------------------------------------------------ LGVI


def test_cayley_solve_satisfies_discrete_rigid_body_equation():
    rng = np.random.default_rng(3)
    for _ in range(5):
        I = np.sort(rng.uniform(1.0, 3.0, 3)) * 1e16
        g = rng.normal(size=3) * 1e13
        h = 50.0
        fx, fy, fz, it = klg.cayley_solve(h, g[0], g[1], g[2], I[0], I[1], I[2])
        assert it > 0
        f = np.array([fx, fy, fz])
        S = lambda v: np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])  # noqa: E731
        F = (np.eye(3) + S(f)) @ np.linalg.inv(np.eye(3) - S(f))
        Jd = 0.5 * np.trace(np.diag(I)) * np.eye(3) - np.diag(I)
        lhs = F @ Jd - Jd @ F.T
        # the defining equation h [g]^x = F J_d - J_d F^T (note §D.10), to round-off of |J| |f|
        assert np.allclose(lhs, h * S(g), rtol=0, atol=1e-13 * np.linalg.norm(h * g))
        # Gibbs vector <-> quaternion (1, f)/sqrt(1+f^2) gives the same rotation
        q = np.r_[1.0, f] / math.sqrt(1 + f @ f)
        assert np.allclose(quat_to_dcm(q), F, rtol=0, atol=1e-14)
    # spin about a principal axis: sin(theta) = h w (exact solution of the discrete equation)
    w, h = 7.7e-4, 60.0
    fx, fy, fz, _ = klg.cayley_solve(h, 0.0, 0.0, 3e16 * w, 2e16, 2.5e16, 3e16)
    assert abs(math.sin(2 * math.atan(fz)) - h * w) < 1e-15 and fx == 0.0 and fy == 0.0


def test_lgvi_bounded_energy_momentum_and_so3_over_one_year():
    setup, m = didymos(order=4)
    t = np.arange(0.0, YEAR + 1.0, 600.0)
    res = integrate.integrate_chunk(m, integrate.initial_state(m, setup.y0), t, method="lgvi", step=150.0)
    assert res.status == 0, res.message
    assert res.state.h == 150.0 and res.t[-1] == t[-1]
    d = m.diagnostics(res.t, res.Y)
    E = d["energy_total_J"]
    err = np.abs(E - E[0]) / abs(d["energy_free_J"][0])
    month = 30 * DAY
    first, last = err[res.t <= month], err[res.t >= res.t[-1] - month]
    # bounded, no secular drift: the largest error of the last month is not larger than that of the
    # first beyond the month-to-month variation of a quasi-periodic error (measured ratio ~1.0; a
    # linear drift would give ~12)
    assert np.max(last) <= 2.0 * np.max(first)
    # second order: ~1e-5 |E_free| at h = 150 s (6.4e-7 measured at 30 s times (150/30)^2)
    assert np.max(err) < 1e-4
    H = H_of(d)
    # total angular momentum is the discrete Noether invariant: conserved to round-off
    # (~1e-16 per step, random walk over 2.1e5 steps and the diagnostics' own rounding)
    assert np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0]) <= 1e-12
    for qs in (slice(6, 10), slice(13, 17)):
        assert np.max(np.abs(np.linalg.norm(res.Y[:, qs], axis=1) - 1.0)) <= 4 * np.finfo(float).eps


def test_lgvi_converges_at_second_order_against_dop853():
    setup, m = didymos(order=4)
    t = np.arange(0.0, 2 * DAY + 1.0, 1200.0)
    ref = run(m, setup.y0, t, rtol=1e-13, atol=1e-13).Y
    errs = []
    for h in (120.0, 60.0, 30.0):
        r = integrate.integrate_chunk(m, integrate.initial_state(m, setup.y0), t, method="lgvi", step=h)
        assert r.status == 0
        errs.append(np.max(np.linalg.norm(r.Y[:, 0:3] - ref[:, 0:3], axis=1)))
    p = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    # second order (Lee et al. 2007): error ratio 4 per halving; DOP853 reference error ~1e-6 m is
    # far below the LGVI errors (0.1-1 m)
    assert np.all((p > 1.9) & (p < 2.1)), (errs, p)


def test_lgvi_refuses_dissipation_and_off_grid_samples():
    setup, m = didymos(order=4, tides=True)
    st = integrate.initial_state(m, setup.y0)
    with pytest.raises(integrate.IntegrationError, match="conservative"):
        integrate.integrate_chunk(m, st, [0.0, 600.0], method="lgvi", step=60.0)
    setup, m = didymos(order=2)
    st = integrate.initial_state(m, setup.y0)
    with pytest.raises(integrate.IntegrationError, match="grid"):
        integrate.integrate_chunk(m, st, [0.0, 100.0], method="lgvi", step=60.0)
    simple = models.build_model("simple", models.SystemSpec(G, bodies.sphere(390.0, 2200.0),
                                                            bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, 2200.0)))
    with pytest.raises(integrate.IntegrationError, match="no LGVI"):
        integrate.integrate_chunk(simple, integrate.initial_state(simple, setup.y0), [0.0, 60.0],
                                  method="lgvi", step=60.0)


def test_lgvi_chunking_is_bit_identical():
    setup, m = didymos(order=2)
    t = np.arange(0.0, 6 * 3600.0 + 1.0, 600.0)
    one = integrate.integrate_chunk(m, integrate.initial_state(m, setup.y0), t, method="lgvi")
    st = integrate.initial_state(m, setup.y0)
    parts = []
    for chunk in (t[:7], t[7:20], t[20:]):
        r = integrate.integrate_chunk(m, st, chunk, method="lgvi")
        st = r.state
        parts.append(r.Y)
    assert np.array_equal(one.Y, np.vstack(parts))
    # default step: 200 per primary spin period (2.26 h -> 40.7 s), shrunk to divide 600 s
    assert one.state.h == 40.0


# -------------------------------------------------------------------------- guards and bad input


def test_convergence_limit_stops_run_and_keeps_samples(tmp_path):
    from fidelity.run import run_scenario

    sc = load_scenario("didymos-stable").with_overrides(
        {"run.days": 1.0, "run.separation_m": 700.0, "initial_state.v_m_s": [-0.25, 0.05, 0.0],
         "run.output_cadence_s": 60.0, "run.chunk_samples": 3, "impact.beta": None})
    res = run_scenario(sc, model="hifi", out_dir=tmp_path / "crash")
    limit = res.setup.system.primary.max_extent + res.setup.system.secondary.max_extent
    assert res.status == "failed" and res.integrator_status == 11
    assert "convergence limit" in res.message and "bounding radii" in res.message
    sep = res.table["separation_m"]
    # ~ (700 - 525)/0.25 s = 700 s: several chunks written, all samples but the last outside the limit
    assert sep.size >= 6 and res.table["t_s"][-1] < 1000.0
    assert np.all(sep[:-1] > limit) and sep[-1] > limit - 0.3 * 60.0
    assert (tmp_path / "crash" / "timeseries.parquet").is_file()
    assert res.summary["run"]["n_samples"] == sep.size


def test_bad_orders_and_options_fail_clearly():
    A = bodies.sphere(390.0, 2200.0)
    B = bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, 2200.0)
    s = models.SystemSpec(G, A, B, order=4)
    for bad in (0, 1, 13, 100):
        with pytest.raises(ExpansionOrderError, match="order"):
            models.build_model("hifi", s, order=bad)
    with pytest.raises(models.SpecError, match="unknown option"):
        models.build_model("hifi", s, lumpy=True)
    from polyhedra import shapes
    from polyhedra.mesh import Polyhedron
    from scipy.spatial.transform import Rotation

    ell = shapes.ellipsoid_mesh(120.0, 90.0, 70.0, 2)
    Q = Rotation.from_euler("xyz", [0.3, 0.2, 0.1]).as_matrix()
    tilted = Polyhedron(ell.vertices @ Q.T, ell.faces)
    good = bodies.polyhedron_body(ell, 2200.0)
    bad_body = bodies.Body("polyhedron", good.mass, good.density, good.inertia, good.radius_eq, None, tilted)
    with pytest.raises(models.SpecError, match="principal frame"):
        models.build_model("hifi", models.SystemSpec(G, bad_body, B, order=4))


def test_cli_hifi_run_end_to_end(tmp_path, capsys):
    import json

    from fidelity.cli import main
    from fidelity.output import COLUMNS, read_parquet

    out = tmp_path / "hifi"
    rc = main(["run", "didymos-stable", "--model", "hifi", "--order", "4", "--days", "2", "--out", str(out),
               "--quiet"])
    assert rc == 0
    d = read_parquet(out / "timeseries.parquet")
    assert tuple(d) == COLUMNS and d["t_s"].size == 289 and d["t_s"][-1] == 2 * DAY
    s = json.loads((out / "summary.json").read_text())
    assert s["model"] == "hifi" and s["resolved"]["order"] == 4 and s["status"] == "completed"
    assert s["resolved"]["primary"]["kind"] == "polyhedron"
    assert np.all((d["separation_m"] > 1100) & (d["separation_m"] < 1300))
    # order out of range: clear error, exit code 2
    assert main(["run", "didymos-stable", "--model", "hifi", "--order", "1", "--days", "1"]) == 2
    assert "order" in capsys.readouterr().err
    # the LGVI is refused before any work for a dissipative scenario (and for the simple model)
    assert main(["run", "didymos-stable", "--model", "hifi", "--days", "1", "--set", "integrator.method=lgvi"]) == 2
    assert "conservative" in capsys.readouterr().err
    assert main(["run", "didymos-stable", "--days", "1", "--set", "integrator.method=lgvi"]) == 2
    # ... and runs end to end for a conservative one (fixed step dividing the 600-s cadence)
    out2 = tmp_path / "lgvi"
    assert main(["run", "didymos-stable", "--model", "hifi", "--days", "0.5", "--out", str(out2), "--quiet",
                 "--set", "integrator.method=lgvi", "--set", "dissipation.tides=false",
                 "--set", "dissipation.npa=false"]) == 0
    d2 = read_parquet(out2 / "timeseries.parquet")
    assert tuple(d2) == COLUMNS and d2["t_s"].size == 73


def test_explicit_R_primary_is_the_attitude_of_the_mesh_axes(tmp_path):
    """[initial_state] R_primary for a polyhedron refers to the mesh file's axes (issue 3)."""
    import trimesh
    from scipy.spatial.transform import Rotation

    from polyhedra import shapes

    ell = shapes.ellipsoid_mesh(430.0, 400.0, 370.0, 3)
    Q = Rotation.from_euler("zyx", [0.7, -0.4, 0.25]).as_matrix()
    path = tmp_path / "tilted.obj"
    trimesh.Trimesh(ell.vertices @ Q.T + np.array([5.0, -3.0, 2.0]), ell.faces, process=False).export(path)
    R_given = Rotation.from_euler("xyz", [0.1, 0.2, -0.3]).as_matrix()
    sc = load_scenario("didymos-stable").with_overrides(
        {"primary.mesh": str(path), "initial_state.R_primary": R_given.tolist(), "run.days": 1.0})
    setup, m = build_setup(sc, "hifi")
    poly = m.system.primary.polyhedron
    # a vertex in principal coordinates, mapped to N by the state's attitude, equals the same vertex
    # given in the file, mapped to N by R_primary (positions relative to the centre of mass)
    v_file = poly.to_file_frame(poly.vertices) - poly.offset
    RA = quat_to_dcm(setup.y0[6:10])
    assert np.allclose(poly.vertices @ RA.T, v_file @ R_given.T, rtol=0, atol=1e-9)
    assert not np.allclose(RA, R_given, atol=1e-3)   # the principal axes differ from the file axes
