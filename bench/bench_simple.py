"""Benchmark of the simple (sphere–ellipsoid) model: 200-yr runs, energy error, step statistics, and
the integration forms side by side.

Run:  PYTHONPATH=. python bench/bench_simple.py [--years 200] [--cadence-h 24] [--repeats 3]

Prints, for the nominal Didymos "stable" system (1.2/1.1, rho 2200, beta = 3 kick of note §E.2), in
one run:
1. the dissipative run (tides on both bodies with Q/k = 1e5 / 2.5e4, NPA on, sharma-relaxation) in
   the old inertial 20-state form (kernels/simple_rhs.py), the new secondary-frame form
   (kernels/simple_bframe.py; option ``formulation``), each without and with the reversal step cap
   (kernels/reversal.py; ``integrator.reversal_steps``, the default), and the new form with tidal
   band events: median wall time of --repeats runs (excluding the first-call compile/cache load; min-max in brackets), steps,
   rejected steps, nfev, ns per rhs evaluation, and the ratio to the old form; plus the largest
   difference of E_free(t) and a(t) between the forms (the same model: bound stated below);
2. the non-dissipative control in both forms: max |Delta E| / |E_free| and |Delta |H|| / |H_orb + H_B|;
3. step statistics of the tides over 1 yr (tides off / on / band "none"; events off / on; reversal
   step cap off / on);
4. SciPy ``solve_ivp(DOP853)`` driving the same jitted rhs (each form) over 2 days, extrapolated to
   the run length, as a ratio to the compiled integrator on the same rhs.
Integration is chunked by year exactly as a run driver would.
"""
import argparse
import math
import statistics
import time

import numpy as np

from mutual_potential import bodies, integrate, models
from mutual_potential.state import pack_state

G = 6.674e-11
YEAR = 365.25 * 86400.0
DAY = 86400.0
# (label, formulation, tide events, reversal step cap of kernels/reversal.py)
FORMS = (("old: inertial 20-state", "inertial", False, False),
         ("inertial + reversal steps", "inertial", False, True),
         ("new: secondary frame", "secondary-frame", False, False),
         ("sec. frame + reversal", "secondary-frame", False, True),
         ("sec. frame + rev. + events", "secondary-frame", True, True))
CONTROL_FORMS = (FORMS[0], FORMS[2])
# Same model, different integration variables (and step placement): the E_free(t) curves must agree
# to 1e-5 of |E_free(0)|, i.e. to < 1 % of what the tides remove in 200 yr (~1e-3 of E_free); the
# libration phase of the two integrations may drift apart (the integration errors differ at the
# 1e-13 level and the libration is only weakly damped), but the secular damping may not.
MODEL_AGREEMENT = 1e-5


def system(tides, npa, band="jacobson-scheeres"):
    A = bodies.sphere(390.0, 2200.0)
    B = bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, 2200.0)
    return models.SystemSpec(G, A, B,
                             models.TideSpec(enabled_primary=tides, enabled_secondary=tides, band=band),
                             models.NPASpec(enabled=npa))


def kicked_state(s, r=1200.0):
    Ib = np.array(s.secondary.inertia) / s.secondary.mass
    th = math.sqrt(s.mu / r ** 3 * (1 + 1.5 / r ** 2 * (Ib[2] + Ib[1] - 2 * Ib[0])))
    y = pack_state([-r, 0, 0], [0, -r * th, 0], WA=[0, 0, 2 * math.pi / (2.26 * 3600)], WB=[0, 0, th])
    er = y[0:3] / r
    eh = np.array([0, 0, 1.0]) if np.cross(y[0:3], y[3:6])[2] > 0 else np.array([0, 0, -1.0])
    et = np.cross(eh, er)
    dv = np.array([1.108e-4, -1.885e-3, 1.125e-4])
    y[3:6] += dv[0] * er + dv[1] * et + dv[2] * eh
    return y


def run(model, y0, years, cadence_s, rtol, atol, events=False, reversal=True):
    st = integrate.initial_state(model, y0, rtol=rtol, atol=atol)
    # warm-up (compile or cache load) outside the timing
    integrate.integrate_chunk(model, st, [cadence_s], rtol=rtol, atol=atol, tide_events=events,
                              reversal_steps=reversal)
    t_all = np.arange(0.0, years * YEAR + 0.5 * cadence_s, cadence_s)
    Ys = []
    t0 = time.perf_counter()
    for k in range(int(math.ceil(years))):
        sel = t_all[(t_all >= k * YEAR) & (t_all < (k + 1) * YEAR)] if k + 1 < years else t_all[t_all >= k * YEAR]
        res = integrate.integrate_chunk(model, st, sel, rtol=rtol, atol=atol, tide_events=events,
                                        reversal_steps=reversal)
        if res.status != 0:
            raise RuntimeError(res.message)
        st = res.state
        Ys.append(res.Y)
    wall = time.perf_counter() - t0
    return t_all, np.vstack(Ys), st, wall


def _wall(walls):
    return f"{statistics.median(walls):6.2f} s [{min(walls):.2f}-{max(walls):.2f}]"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--years", type=float, default=200.0)
    ap.add_argument("--cadence-h", type=float, default=24.0)
    ap.add_argument("--rtol", type=float, default=integrate.DEFAULT_RTOL)
    ap.add_argument("--atol", type=float, default=integrate.DEFAULT_ATOL)
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per form (median reported)")
    ap.add_argument("--skip-control", action="store_true")
    a = ap.parse_args()
    cad = a.cadence_h * 3600.0
    print(f"rtol={a.rtol:g} atol={a.atol:g} (scaled) cadence={a.cadence_h:g} h years={a.years:g} "
          f"repeats={a.repeats}")

    s = system(True, True)
    y0 = kicked_state(s)
    ref = None
    walls0 = None
    for label, form, ev, rev in FORMS:
        m = models.build_model("simple", s, formulation=form)
        walls = []
        for _ in range(a.repeats):
            t, Y, st, wall = run(m, y0, a.years, cad, a.rtol, a.atol, events=ev, reversal=rev)
            walls.append(wall)
        d = m.diagnostics(t, Y)
        w = statistics.median(walls)
        walls0 = walls0 or w
        print(f"[dissipative] {label:24s} wall {_wall(walls)}  x{walls0 / w:5.2f}  steps {st.naccept}  "
              f"rejected {st.nreject}  nfev {st.nfev}  ({w / st.nfev * 1e9:.0f} ns/fev)")
        if ref is None:
            ref = d
            print(f"[dissipative] E_free: {d['energy_free_J'][0]:.6e} -> {d['energy_free_J'][-1]:.6e} J; "
                  f"a: {d['a_m'][0]:.4f} -> {d['a_m'][-1]:.4f} m; max libration first/last year "
                  f"{np.degrees(d['libration_rad'][t < YEAR].max()):.2f} / "
                  f"{np.degrees(d['libration_rad'][t > t[-1] - YEAR].max()):.2f} deg")
            H = np.c_[d["Hx"], d["Hy"], d["Hz"]]
            print(f"[dissipative] max |Delta H|/|H| = "
                  f"{np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0]):.2e}")
        else:
            dE = np.max(np.abs(d["energy_free_J"] - ref["energy_free_J"])) / abs(ref["energy_free_J"][0])
            da = np.max(np.abs(d["a_m"] - ref["a_m"]))
            verdict = "ok" if dE <= MODEL_AGREEMENT else "EXCEEDS"
            print(f"[dissipative] {'':24s} vs old: max |dE_free|/|E_free0| = {dE:.2e} (bound "
                  f"{MODEL_AGREEMENT:g}: {verdict}), max |da| = {da:.2e} m")

    if not a.skip_control:
        s0 = system(False, False)
        y00 = kicked_state(s0)
        for label, form, _, _ in CONTROL_FORMS:
            m0 = models.build_model("simple", s0, formulation=form)
            t, Y, st0, wall0 = run(m0, y00, a.years, cad, a.rtol, a.atol)
            d0 = m0.diagnostics(t, Y)
            Ef, Et = d0["energy_free_J"], d0["energy_total_J"]
            H = np.c_[d0["Hx"], d0["Hy"], d0["Hz"]]
            HA = s0.primary.inertia[2] * y00[12]
            Hn = np.linalg.norm(H, axis=1)
            print(f"[control]     {label:24s} wall {wall0:6.2f} s  steps {st0.naccept}  rejected {st0.nreject}  "
                  f"max|dE|/|E_free| = {np.max(np.abs(Et - Et[0])) / abs(Ef[0]):.2e}  "
                  f"max|d|H||/|H - H_A| = {np.max(np.abs(Hn - Hn[0])) / (Hn[0] - HA):.2e}")

    # tidal-band statistics over 1 yr (new form)
    for label, sys_ in (("tides off", system(False, False)), ("tides on (J&S band)", system(True, False)),
                        ("tides on (band none)", system(True, False, band="none"))):
        mm = models.build_model("simple", sys_, formulation="secondary-frame")   # events need this form
        for ev, rev in ((False, False), (True, False), (False, True)):
            _, _, s1, w1 = run(mm, kicked_state(sys_), 1.0, cad, a.rtol, a.atol, events=ev, reversal=rev)
            print(f"[1 yr] {label:22s} events {'on ' if ev else 'off'} reversal steps {'on ' if rev else 'off'} "
                  f"steps {s1.naccept:6d} rejected {s1.nreject:6d} nfev {s1.nfev:7d} wall {w1:.3f} s")

    # SciPy solve_ivp(DOP853) with the same jitted rhs, each form
    from scipy.integrate import solve_ivp
    sc = integrate.atol_scale(y0)
    span = 2 * DAY
    for label, form, _, _ in CONTROL_FORMS:
        m = models.build_model("simple", s, formulation=form)
        fm = m.internal
        rhs, n, x0, atol_v = ((m.rhs, 20, y0, a.atol * sc) if fm is None
                              else (fm.rhs, fm.n, fm.to_internal(y0), a.atol * fm.scale(sc)))

        def f(tt, y, rhs=rhs, n=n, args=m.args):
            out = np.empty(n)
            rhs(tt, y, args, out)
            return out

        f(0.0, x0)
        t0 = time.perf_counter()
        sol = solve_ivp(f, (0, span), x0, method="DOP853", rtol=a.rtol, atol=atol_v,
                        t_eval=np.arange(0, span, cad))
        ws = time.perf_counter() - t0
        w2 = statistics.median([run(m, y0, span / YEAR, cad, a.rtol, a.atol)[3] for _ in range(a.repeats)])
        print(f"[scipy]  {label:24s} solve_ivp DOP853 {span / DAY:.0f} d: {ws:.2f} s (nfev {sol.nfev}) -> "
              f"extrapolated {ws * a.years * YEAR / span / 3600:.1f} h for {a.years:g} yr; compiled: "
              f"{w2:.4f} s; ratio scipy/compiled {ws / max(w2, 1e-9):.0f}x")


if __name__ == "__main__":
    main()
