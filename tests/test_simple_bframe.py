"""The simple model's secondary-frame integration form (kernels/simple_bframe.py) against its
inertial form (kernels/simple_rhs.py): exact conversions, the same vector field (checked by
differentiating the conversion along the inertial flow), the same trajectories, exact chunking."""
import math

import numpy as np
import pytest

from mutual_potential import bodies, integrate, models
from mutual_potential.kernels.frames import quat_to_dcm
from mutual_potential.state import pack_state

G = 6.674e-11
DAY = 86400.0


def _system(tides=True, npa=True):
    A = bodies.sphere(390.0, 2200.0)
    B = bodies.ellipsoid_from_ratios(1.4, 1.1, 82.0, 2200.0)
    return models.SystemSpec(G, A, B, models.TideSpec(enabled_primary=tides, enabled_secondary=tides),
                             models.NPASpec(enabled=npa))


def _tumbling_state(s, r=1200.0):
    """Generic 3-D state: inclined eccentric orbit, tilted primary spin, off-axis secondary spin
    (non-principal rotation, so NPA is active) and a non-trivial attitude of both bodies."""
    n = math.sqrt(s.mu / r ** 3)
    qa = np.array([0.9, 0.1, -0.3, 0.2])
    qb = np.array([0.5, -0.4, 0.6, 0.3])
    return pack_state([-r, 150.0, 60.0], [2e-5, -r * n * 1.05, 1.5e-4], QA=qa / np.linalg.norm(qa),
                      WA=[3e-5, -2e-5, 7.7e-4], QB=qb / np.linalg.norm(qb), WB=[4e-5, 2.5e-5, 1.3 * n])


def test_conversion_round_trip():
    s = _system()
    m = models.build_model("simple", s, formulation="secondary-frame")
    y = _tumbling_state(s)
    back = m.internal.from_internal(m.internal.to_internal(y), y)[0]
    # two rotations by the same orthonormal matrix: rounding only (a few ulp of each component)
    scale = np.r_[[1200.0] * 3, [0.2] * 3, [1.0] * 4, [8e-4] * 3, [1.0] * 4, [2e-4] * 3]
    assert np.max(np.abs(back - y) / scale) < 1e-14


def test_same_vector_field_as_inertial_form():
    """dz/dt of the secondary-frame rhs equals d/dt z(y(t)) along the inertial rhs, by central
    differences of the conversion (an independent route: it never calls the secondary-frame rhs'
    rotation terms). Tides on both bodies and NPA on, tumbling secondary: every term is exercised."""
    s = _system()
    mi = models.build_model("simple", s, formulation="inertial")
    mb = models.build_model("simple", s, formulation="secondary-frame")
    fm = mb.internal
    y = _tumbling_state(s)
    f = mi.derivative(y)
    dz = np.empty(fm.n)
    fm.rhs(0.0, fm.to_internal(y), mb.args, dz)
    eps = 20.0      # [s]: central-difference truncation ~ (eps w)^2 / 6 ~ 1e-6 relative for w ~ 2e-4;
    fd = (fm.to_internal(y + eps * f) - fm.to_internal(y - eps * f)) / (2 * eps)
    # compare per block against the block's rate scale; the tidal and NPA parts of d(wA)/dt are
    # themselves ~1e-12 rad/s^2, so wA is checked absolutely at a level far below them
    blocks = [(slice(0, 3), 0.2), (slice(3, 6), 0.2 * 2e-4), (slice(9, 12), 2e-4 * 2e-4), (slice(12, 16), 2e-4)]
    for sl, sc in blocks:
        # the linearised map is exact to O(eps^2): relative residual <= ~1e-6 (above); 1e-5 bound
        assert np.max(np.abs(dz[sl] - fd[sl])) / sc < 1e-5, sl
    # primary spin (N components): dwA/dt = Gamma_A / I_A exactly in both forms (no rotation term)
    wA_dot_N = quat_to_dcm(y[6:10]) @ f[10:13]
    assert np.allclose(dz[6:9], wA_dot_N, rtol=1e-12, atol=1e-30)
    assert np.linalg.norm(wA_dot_N) > 0       # the tide on A is really on


@pytest.mark.parametrize("dissipative", [False, True])
def test_same_trajectory_as_inertial_form(dissipative):
    s = _system(tides=dissipative, npa=dissipative)
    y0 = _tumbling_state(s)
    t = np.linspace(0, 2 * DAY, 17)
    out = {}
    for form in ("inertial", "secondary-frame"):
        m = models.build_model("simple", s, formulation=form)
        res = integrate.integrate_chunk(m, integrate.initial_state(m, y0, rtol=1e-13, atol=1e-13), t,
                                        rtol=1e-13, atol=1e-13)
        assert res.status == 0, res.message
        out[form] = res.Y
    d = out["secondary-frame"] - out["inertial"]
    # two integrations of one ODE at rtol 1e-13 over ~4 orbits of a tumbling secondary: each is within
    # ~1e-11 relative of the truth (global error ~ steps x local error); 1e-9 of |R| leaves margin for
    # the divergence of the chaotic attitude, while an error in any term of the rhs (e.g. a sign in the
    # rotating-frame derivative, or a torque in the wrong frame) shows up at >= 1e-6
    assert np.max(np.abs(d[:, 0:3])) < 1e-9 * 1200.0
    assert np.max(np.abs(d[:, 17:20])) < 1e-9 * 2e-4
    assert np.max(np.abs(d[:, 13:17])) < 1e-9
    assert np.max(np.abs(d[:, 10:13])) < 1e-9 * 7.7e-4


def test_chunked_equals_continuous():
    s = _system()
    m = models.build_model("simple", s, formulation="secondary-frame")
    y0 = _tumbling_state(s)
    t = np.linspace(0, 2 * DAY, 97)
    whole = integrate.integrate_chunk(m, integrate.initial_state(m, y0), t)
    st = integrate.initial_state(m, y0)
    parts = []
    for sl in (slice(0, 10), slice(10, 11), slice(11, 60), slice(60, 97)):
        r = integrate.integrate_chunk(m, st, t[sl])
        parts.append(r.Y)
        st = r.state
    assert np.array_equal(np.vstack(parts), whole.Y)
    assert np.array_equal(st.z, whole.state.z) and st.naccept == whole.state.naccept


def test_unknown_formulation_is_refused():
    with pytest.raises(models.SpecError, match="formulation"):
        models.build_model("simple", _system(), formulation="rotating")


def _planar_librating(s, r=1200.0):
    """Planar kick (radial + along-track) of the synchronous state: the relative spin phidot is along
    the orbit normal and reverses twice per libration cycle, so the tidal band is crossed exactly."""
    Ib = np.array(s.secondary.inertia) / s.secondary.mass
    th = math.sqrt(s.mu / r ** 3 * (1 + 1.5 / r ** 2 * (Ib[2] + Ib[1] - 2 * Ib[0])))
    return pack_state([-r, 0, 0], [1.1e-4, -r * th - 1.9e-3, 0], WA=[0, 0, 7.7e-4], WB=[0, 0, th])


def test_tide_events_do_not_change_the_model():
    s = _system(tides=True, npa=False)
    m = models.build_model("simple", s, formulation="secondary-frame")
    y0 = _planar_librating(s)
    t = np.linspace(0, 3 * DAY, 25)
    out = {}
    for ev in (False, True):
        st = integrate.initial_state(m, y0)
        res = integrate.integrate_chunk(m, st, t, tide_events=ev)
        assert res.status == 0, res.message
        out[ev] = res
    # the same ODE with the steps placed differently, each at rtol 3e-13 over ~6 orbits: within
    # ~1e-11 relative of each other; 1e-9 of |R| and of n leaves margin for the chaotic libration
    # phase. A changed torque (e.g. the band dropped at a cut) would shift the spin by the tidal
    # impulse ~1e-13 rad/s^2 x 1e4 s = 1e-9 rad/s = 7e-6 of n: far outside.
    d = out[True].Y - out[False].Y
    assert np.max(np.abs(d[:, 0:3])) < 1e-9 * 1200.0
    assert np.max(np.abs(d[:, 17:20])) < 1e-9 * 1.5e-4
    # the events did cut steps (rejected counts include the cut trials)
    assert out[True].state.naccept != out[False].state.naccept


def test_tide_events_chunked_equals_continuous():
    s = _system(tides=True, npa=False)
    m = models.build_model("simple", s, formulation="secondary-frame")
    y0 = _planar_librating(s)
    t = np.linspace(0, 2 * DAY, 49)
    whole = integrate.integrate_chunk(m, integrate.initial_state(m, y0), t, tide_events=True)
    st = integrate.initial_state(m, y0)
    parts = []
    for sl in (slice(0, 7), slice(7, 30), slice(30, 49)):
        r = integrate.integrate_chunk(m, st, t[sl], tide_events=True)
        parts.append(r.Y)
        st = r.state
    assert np.array_equal(np.vstack(parts), whole.Y)
    assert st.naccept == whole.state.naccept and st.nreject == whole.state.nreject


def test_tide_events_refused_where_they_do_not_exist(tmp_path):
    """Event location exists only in the secondary-frame form: asking for it elsewhere is an error
    before any work, never a silently ignored option."""
    from fidelity.config import ConfigError, load_scenario
    from fidelity.run import run_scenario

    s = _system(tides=True, npa=False)
    m = models.build_model("simple", s, formulation="inertial")
    y0 = _planar_librating(s)
    with pytest.raises(integrate.IntegrationError, match="tide_events"):
        integrate.integrate_chunk(m, integrate.initial_state(m, y0), np.linspace(0, DAY, 5), tide_events=True)
    sc = load_scenario("didymos-stable-short").with_overrides({"integrator.tide_events": True})
    with pytest.raises(ConfigError, match="integrator.tide_events"):
        run_scenario(sc, "simple", out_dir=tmp_path / "r")
    assert not (tmp_path / "r").exists()
