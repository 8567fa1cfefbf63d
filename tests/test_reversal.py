"""The step cap ahead of the tidal torque's direction reversals (kernels/reversal.py): the prediction
against closed-form values, its guarantees (never longer than the proposal, never Zeno at an exact
reversal), no effect at all without tides, and an unchanged accuracy promise with tides."""
import math

import numpy as np
import pytest

from mutual_potential import bodies, integrate, models
from mutual_potential.kernels import reversal as rv
from mutual_potential.state import pack_state

G = 6.674e-11
DAY = 86400.0


def _cap(h_next, h, u0, u1, delta=0.0):
    return rv.swing_cap(h_next, h, u0[0], u0[1], u0[2], u1[0], u1[1], u1[2], delta)


@pytest.mark.parametrize("a, b, delta", [
    ((3e-8, -2e-8, 1e-8), (-1e-9, 2e-9, 0.5e-9), 0.0),     # 3-D miss, closest approach ahead
    ((1e-7, 0.0, 0.0), (-1e-10, 1e-11, 0.0), 3.4e-10),     # nearly planar, band half-width counts
])
def test_cap_is_the_closed_form_of_a_linear_spin(a, b, delta):
    """u(t) = a + b t is extrapolated exactly from two points, so the cap must equal the closed
    form: s* = -a.b/|b|^2, tau = sqrt(|a + b s*|^2 + delta^2)/|b| (module docstring)."""
    a, b = np.array(a), np.array(b)
    h = 900.0
    u0, u1 = a - b * h, a                    # the accepted step ends at t = 0
    s = -a @ b / (b @ b)
    assert s > 0.0
    tau = math.sqrt(np.sum((a + b * s) ** 2) + delta ** 2) / np.linalg.norm(b)
    for h_next in (1e3, 1e4, 1e5, 1e6):
        want = min(h_next, max(rv.BETA * s, rv.GAMMA * tau, rv.MIN_SHRINK * h_next))
        # rounding of the finite difference (u1 - u0)/h only: a few ulp of each term
        assert _cap(h_next, h, u0, u1, delta) == pytest.approx(want, rel=1e-12)


def test_no_cap_when_the_closest_approach_is_behind_or_the_spin_constant():
    u = (1e-7, 2e-8, -3e-8)
    assert _cap(2000.0, 900.0, u, u) == 2000.0                                # constant: no prediction
    assert _cap(2000.0, 900.0, (1e-8, 0, 0), (2e-8, 0, 0)) == 2000.0          # moving away from zero


def test_cap_never_lengthens_a_step_and_never_shrinks_it_more_than_a_rejection():
    rng = np.random.default_rng(11)
    for _ in range(2000):
        u0, u1 = rng.normal(size=3) * 1e-7, rng.normal(size=3) * 1e-7
        h_next, h = 10 ** rng.uniform(0, 4), 10 ** rng.uniform(0, 4)
        c = _cap(h_next, h, u0, u1, abs(rng.normal()) * 1e-9)
        assert rv.MIN_SHRINK * h_next <= c <= h_next


def test_an_exact_reversal_is_crossed_in_a_bounded_number_of_steps():
    """Planar reversal with no band (tau = 0): the cap would shrink geometrically forever (Zeno)
    without its MIN_SHRINK floor. With a constant proposal h_p it must cross the reversal at T within
    T/h_p steps at full length plus the geometric approach from 3.3 h_p (log(3.3/0.33)/log(2.5) ~ 3
    steps) plus 0.2 h_p steps over the last h_p/3 (2 steps): 10 extra steps is a safe bound."""
    T, h_p, b = 1e5, 2000.0, np.array([0.0, 0.0, 1e-9])
    t, h, n = 0.0, h_p, 0
    while t <= T:
        u0, u1 = b * (t - h - T), b * (t - T)
        h = _cap(h_p, h, u0, u1)
        t += h
        n += 1
        assert n <= T / h_p + 10
    assert t > T


def _system(tides, npa=True):
    A = bodies.sphere(390.0, 2200.0)
    B = bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, 2200.0)
    return models.SystemSpec(G, A, B, models.TideSpec(enabled_primary=tides, enabled_secondary=tides),
                             models.NPASpec(enabled=npa))


def _kicked(s, r=1200.0):
    """A synchronous orbit with the beta = 3 DART-like kick of bench/bench_simple.py (3-D: the
    relative spin misses zero at its reversals, the case the cap is for)."""
    Ib = np.array(s.secondary.inertia) / s.secondary.mass
    th = math.sqrt(s.mu / r ** 3 * (1 + 1.5 / r ** 2 * (Ib[2] + Ib[1] - 2 * Ib[0])))
    y = pack_state([-r, 0, 0], [0, -r * th, 0], WA=[0, 0, 2 * math.pi / (2.26 * 3600)], WB=[0, 0, th])
    y[3:6] += np.array([1.108e-4, 1.885e-3, 1.125e-4])
    return y


def _run(m, y0, t, tol, cap):
    st = integrate.initial_state(m, y0, rtol=tol, atol=tol)
    res = integrate.integrate_chunk(m, st, t, rtol=tol, atol=tol, reversal_steps=cap)
    assert res.status == 0, res.message
    return res


@pytest.mark.parametrize("form", ["inertial", "secondary-frame"])
def test_without_tides_the_cap_changes_nothing(form):
    """Every tide off: the cap returns the proposal itself, so the runs are bit-identical."""
    s = _system(False, npa=True)
    m = models.build_model("simple", s, formulation=form)
    t = np.arange(0.0, 3 * DAY + 1.0, 3600.0)
    a, b = _run(m, _kicked(s), t, 3e-13, False), _run(m, _kicked(s), t, 3e-13, True)
    assert np.array_equal(a.Y, b.Y)
    assert (a.state.naccept, a.state.nreject) == (b.state.naccept, b.state.nreject)


@pytest.mark.parametrize("form", ["inertial", "secondary-frame"])
def test_with_tides_the_cap_removes_rejections_and_keeps_the_error_within_the_tolerance(form):
    """4 days of the dissipative kicked run at the default tolerance (about 16 reversals).

    Rejections: bench/bench_tide_steps.py found 71 % of the rejected steps at the reversals, so a cap
    that pre-empts them must remove at least half of all rejections (measured over 1 yr: 86 % in the
    secondary-frame form, 99 % in the inertial one).
    Accuracy: the cap only shortens steps, so the error control's promise holds: the max scaled
    error of the samples against a rtol = atol = 3e-15 reference stays below the sum of the local
    error bounds, (accepted steps) x tol, the worst case without any cancellation.
    """
    s = _system(True)
    m = models.build_model("simple", s, formulation=form)
    y0 = _kicked(s)
    t = np.arange(0.0, 4 * DAY + 1.0, 1800.0)
    tol = 3e-13
    off, on = _run(m, y0, t, tol, False), _run(m, y0, t, tol, True)
    ref = _run(m, y0, t, 3e-15, False)
    assert on.state.nreject <= 0.5 * off.state.nreject, (on.state.nreject, off.state.nreject)
    scale = integrate.atol_scale(y0)
    err = np.max(np.abs(on.Y - ref.Y) / scale)
    assert err <= on.state.naccept * tol, (err, on.state.naccept)


@pytest.mark.parametrize("form", ["inertial", "secondary-frame"])
def test_chunked_run_with_the_cap_is_bit_identical_to_the_whole_run(form):
    """The cap carries the relative spins between the steps of a chunk and recomputes them at a
    chunk start from the same state: a run cut into 7 chunks takes exactly the same steps."""
    s = _system(True)
    m = models.build_model("simple", s, formulation=form)
    y0 = _kicked(s)
    t = np.arange(0.0, 3 * DAY + 1.0, 900.0)
    st = integrate.initial_state(m, y0)
    whole = integrate.integrate_chunk(m, st, t, reversal_steps=True)
    parts, state = [], st
    for chunk in np.array_split(t, 7):
        rc = integrate.integrate_chunk(m, state, chunk, reversal_steps=True)
        parts.append(rc.Y)
        state = rc.state
    assert np.array_equal(np.vstack(parts), whole.Y)
    assert (state.naccept, state.nreject) == (whole.state.naccept, whole.state.nreject)
    # and the cap did act in this span (else the test would show nothing)
    off = integrate.integrate_chunk(m, st, t, reversal_steps=False)
    assert off.state.nreject > whole.state.nreject
