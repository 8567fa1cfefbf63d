"""Compiled DOP853 (kernels/dop853.py) and integrate.integrate_chunk: Kepler accuracy, agreement with
SciPy's DOP853, exact chunking, stop codes, the Adams alternative."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from mutual_potential import bodies, integrate, models
from mutual_potential.state import pack_state

G = 6.674e-11


def _two_spheres():
    s = models.SystemSpec(G, bodies.sphere(390.0, 2200.0), bodies.sphere(82.0, 2200.0))
    return s, models.build_model("simple", s)


def _kepler(mu, a, e, M):
    """Analytic Kepler position/velocity in the orbit plane (periapsis on +x) at mean anomaly M."""
    E = brentq(lambda E: E - e * math.sin(E) - M, M - 1.0 - e, M + 1.0 + e, xtol=1e-15, rtol=1e-15)
    r = a * (1 - e * math.cos(E))
    x, y = a * (math.cos(E) - e), a * math.sqrt(1 - e * e) * math.sin(E)
    n = math.sqrt(mu / a ** 3)
    Ed = n / (1 - e * math.cos(E))
    return np.array([x, y, 0.0]), np.array([-a * math.sin(E) * Ed, a * math.sqrt(1 - e * e) * math.cos(E) * Ed, 0.0]), r


def test_two_spheres_follow_kepler():
    s, m = _two_spheres()
    a, e = 1500.0, 0.3
    mu = s.mu
    n = math.sqrt(mu / a ** 3)
    P = 2 * math.pi / n
    r0, v0, _ = _kepler(mu, a, e, 0.0)
    y0 = pack_state(r0, v0, WA=[0, 0, 7.7e-4], WB=[0, 0, n])
    t = np.linspace(0, 10 * P, 201)
    res = integrate.integrate_chunk(m, integrate.initial_state(m, y0), t)
    assert res.status == 0
    err = max(np.linalg.norm(res.Y[k, 0:3] - _kepler(mu, a, e, n * t[k] % (2 * math.pi))[0]) for k in range(t.size))
    # 10 eccentric orbits at rtol=atol=1e-12: global error grows ~linearly to ~1e-9 relative;
    # 1e-5 m = 7e-9 of a. A wrong force law (e.g. missing reduced mass) misses by metres.
    assert err < 1e-5


@pytest.mark.parametrize("form", ["inertial", "secondary-frame"])
def test_agrees_with_scipy_dop853(form):
    s = models.SystemSpec(G, bodies.sphere(390.0, 2200.0), bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, 2200.0))
    m = models.build_model("simple", s, formulation=form)
    r = 1200.0
    n = math.sqrt(s.mu / r ** 3)
    y0 = pack_state([-r, 0, 0], [0.0, -r * n * 1.01, 1e-4], WA=[0, 0, 7.7e-4], WB=[1e-6, 0, n])
    sc = integrate.atol_scale(y0)
    rt = 1e-10
    T = 2 * 86400.0
    t = np.linspace(0, T, 9)
    res = integrate.integrate_chunk(m, integrate.initial_state(m, y0, rtol=rt, atol=rt), t, rtol=rt, atol=rt)
    # SciPy on the very rhs the compiled integrator steps: the common state's, or the internal form's
    # (then its atol vector and the conversion of the samples back to the common state)
    fm = m.internal
    rhs, n_y, x0 = (m.rhs, 20, y0) if fm is None else (fm.rhs, fm.n, fm.to_internal(y0))
    atol_v = rt * (sc if fm is None else fm.scale(sc))

    def f(tt, y):
        out = np.empty(n_y)
        rhs(tt, y, m.args, out)
        return out

    ref = solve_ivp(f, (0, T), x0, method="DOP853", rtol=rt, atol=atol_v, t_eval=t)
    Yref = ref.y.T if fm is None else fm.from_internal(ref.y.T, y0)
    # same algorithm (our summation order differs in the last bits): rhs counts within 5 %,
    # solutions within 100x the tolerance
    assert abs(res.state.nfev / ref.nfev - 1) < 0.05
    assert np.allclose(res.Y[:, 0:3], Yref[:, 0:3], rtol=0, atol=100 * rt * r)
    assert np.allclose(res.Y[:, 17:20], Yref[:, 17:20], rtol=0, atol=100 * rt * n)


def test_chunking_is_bit_identical():
    s, m = _two_spheres()
    r = 1200.0
    n = math.sqrt(s.mu / r ** 3)
    y0 = pack_state([r, 0, 0], [0, r * n * 1.05, 0], WA=[0, 0, 7.7e-4], WB=[0, 0, n])
    t = np.linspace(0, 3 * 86400.0, 301)
    st = integrate.initial_state(m, y0)
    whole = integrate.integrate_chunk(m, st, t)
    parts, state = [], st
    for chunk in np.array_split(t, 7):
        rc = integrate.integrate_chunk(m, state, chunk)
        parts.append(rc.Y)
        state = rc.state
    assert np.array_equal(np.vstack(parts), whole.Y)
    assert state.naccept == whole.state.naccept and state.t == whole.state.t


def test_collision_guard_and_max_steps():
    s, m = _two_spheres()
    y0 = pack_state([2000.0, 0, 0], [-0.05, 0.0, 0.0], WA=[0, 0, 7.7e-4], WB=[0, 0, 1e-4])  # radial infall
    t = np.linspace(0, 2 * 86400.0, 200)
    res = integrate.integrate_chunk(m, integrate.initial_state(m, y0), t)
    assert res.status == 10 and "collision" in res.message
    assert 0 < res.t.size < t.size
    assert np.all(np.linalg.norm(res.Y[:, 0:3], axis=1) > 390.0 + 82.0)   # samples before the contact
    assert np.linalg.norm(res.state.y[0:3]) <= 472.0
    res3 = integrate.integrate_chunk(m, integrate.initial_state(m, y0), t, max_steps=5)
    assert res3.status == 3


def test_adams_matches_dop853():
    s, m = _two_spheres()
    r = 1200.0
    n = math.sqrt(s.mu / r ** 3)
    y0 = pack_state([r, 0, 0], [0, r * n * 1.05, 0], WA=[0, 0, 7.7e-4], WB=[0, 0, n])
    t = np.linspace(0, 86400.0, 11)
    a = integrate.integrate_chunk(m, integrate.initial_state(m, y0), t, method="adams", rtol=1e-11, atol=1e-11)
    d = integrate.integrate_chunk(m, integrate.initial_state(m, y0), t)
    assert a.status == 0 and a.Y.shape == d.Y.shape
    # VODE Adams at 1e-11 over 2 orbits: ~1e-8 relative global error -> 1e-4 m
    assert np.max(np.abs(a.Y[:, 0:3] - d.Y[:, 0:3])) < 1e-4


def test_bad_inputs():
    s, m = _two_spheres()
    y0 = pack_state([1200.0, 0, 0], [0, 0.17, 0])
    st = integrate.initial_state(m, y0)
    with pytest.raises(integrate.IntegrationError, match="method"):
        integrate.integrate_chunk(m, st, [1.0], method="rk4")
    with pytest.raises(integrate.IntegrationError, match="increasing"):
        integrate.integrate_chunk(m, st, [2.0, 1.0])
    with pytest.raises(integrate.IntegrationError, match="rtol"):
        integrate.integrate_chunk(m, st, [1.0], rtol=0.0)
    with pytest.raises(integrate.IntegrationError, match="before"):
        integrate.integrate_chunk(m, st, [-1.0])


def test_generated_tableau_is_current_and_bit_identical_to_the_tableau_loops():
    """kernels/dop853_tableau.py is generated (mutual_potential/dop853_codegen.py): it must equal what the
    generator makes from the installed SciPy coefficients, and its straight-line sums must give, bit
    for bit, the one-pass-per-coefficient loops over the tableau arrays (same operations, same order).
    A reordered or mistyped term changes the last bits of some component."""
    from numba import njit

    from mutual_potential.kernels import dop853 as dop
    from mutual_potential import dop853_codegen
    from mutual_potential.kernels import dop853_tableau as tab

    assert dop853_codegen.TARGET.read_text() == dop853_codegen.source()

    @njit
    def rhs(t, y, args, out):          # nonlinear, so every stage differs
        for i in range(y.size):
            out[i] = math.sin(y[i] * (i + 1)) + 0.1 * t

    @njit
    def loops(t, h, y0, K, work, y_new, e5v, e3v):
        n = y0.size
        for s in range(1, dop.N_STAGES):
            for i in range(n):
                work[i] = y0[i]
            for j in range(s):
                if dop.A[s, j] != 0.0:
                    c = h * dop.A[s, j]
                    for i in range(n):
                        work[i] += c * K[j, i]
            rhs(t + dop.C[s] * h, work, (0.0,), K[s])
        for i in range(n):
            y_new[i] = y0[i]
        for j in range(dop.N_STAGES):
            if dop.B[j] != 0.0:
                c = h * dop.B[j]
                for i in range(n):
                    y_new[i] += c * K[j, i]
        for i in range(n):
            e5v[i] = 0.0
            e3v[i] = 0.0
        for j in range(dop.N_STAGES + 1):
            if dop.E5[j] != 0.0 or dop.E3[j] != 0.0:
                for i in range(n):
                    e5v[i] += dop.E5[j] * K[j, i]
                    e3v[i] += dop.E3[j] * K[j, i]

    @njit
    def generated(t, h, y0, K, work, y_new, e5v, e3v):
        tab.stages(rhs, (0.0,), t, h, y0, K, work)
        tab.solution(h, y0, K, y_new)
        tab.error_vectors(K, e5v, e3v)

    rng = np.random.default_rng(5)
    n = 7
    y0 = rng.normal(size=n)
    out = []
    for fn in (loops, generated):
        K = np.zeros((dop.N_STAGES_EXT, n))
        rhs(0.3, y0, (0.0,), K[0])
        K[dop.N_STAGES] = rng.normal(size=n) if fn is loops else out[0][0][dop.N_STAGES]
        bufs = [np.empty(n) for _ in range(4)]
        fn(0.3, 0.7, y0, K, *bufs)
        out.append((K, bufs))
    (K1, b1), (K2, b2) = out
    assert np.array_equal(K1, K2)
    for x, y in zip(b1[1:], b2[1:]):     # y_new, e5v, e3v
        assert np.array_equal(x, y)
