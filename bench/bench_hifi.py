"""Benchmark of the hifi model (issue 3): RHS cost at orders 2, 4, 6 and a 5-year order-4 Didymos run.

Run: ``PYTHONPATH=. python bench/bench_hifi.py [--years 5] [--skip-accuracy] [--rtol 1e-12]``

1. Cost of one right-hand-side evaluation (mutual_potential.hifi.hifi_rhs: frames, T_B rotation,
   order-N potential/force/torques, tides, NPA, Euler equations) for the Didymos polyhedral primary
   (radar shape if ../shared/data/didymos/didymos_primary.obj exists, else the generated one) and
   the 1.2/1.1 ellipsoidal secondary, at orders 2, 4, 6, tides and NPA on. Timed inside a compiled
   loop (no Python overhead), best of 5 repetitions, microseconds per call.
2. The 5-year order-4 run of scenario "didymos-stable" (with and without the reversal step cap,
   kernels/reversal.py) (polyhedral primary, stable shape 1.2/1.1,
   beta = 3 kick, tides + NPA on), DOP853 at the scenario tolerances (rtol = atol = 1e-12), 600-s
   samples in 2048-sample chunks (as ``fidelity run``), integration only (diagnostics and parquet
   writing are timed separately). Reports wall and CPU time (the machine is shared: CPU time is the
   better "one core" figure when other jobs run), steps, RHS evaluations.
3. Accuracy of that run: (a) the energy error of the matching non-dissipative control (same run with
   tides and NPA off) normalised by |E_free(0)|; (b) the change of the result when the tolerance is
   tightened 10x (max position difference over the run, change of the final semimajor axis and of
   the last-year libration amplitude).

Both gravity kernels of the hifi model are timed (option ``gravity_kernel``: "general" merged table,
"fused" body-specific tables, the default; mutual_potential/fused.py). Targets: issue 3, 5 years in
<= 30 s on one core; issue 11, order-4 RHS <= 1.5 us and 5 years in <= 8 s. For scale: GUBAS needs ~16 s of CPU per simulated
day at order 4 on this machine.
"""
from __future__ import annotations

import argparse
import math
import os
import time

import numba
import numpy as np

from fidelity.config import load_scenario
from fidelity.setup import build_setup
from mutual_potential import fused
from mutual_potential import hifi as hf
from mutual_potential import integrate
from mutual_potential.integrate import DEFAULT_RTOL
from mutual_potential.state import pack_state

YEAR = 365.25 * 86400.0


def _make_rhs_loop(rhs):
    """A compiled loop of ``n`` calls of the compiled ``rhs(t, y, args, out)`` (the call inlined as
    in the integrator; not cached: numba does not cache closures over other compiled functions)."""
    @numba.njit
    def loop(n, y, args, out):
        acc = 0.0
        for i in range(n):
            y[0] += 1e-9  # defeat hoisting
            rhs(0.0, y, args, out)
            acc += out[3]
        return acc

    return loop


_rhs_loop = _make_rhs_loop(hf.hifi_rhs)
_rhs_loop_general = _make_rhs_loop(hf.hifi_rhs_general)


def rhs_cost(orders=(2, 4, 6), calls=20000, reps=7):
    """Median (and min) CPU time per RHS call [us] of both gravity kernels, per order."""
    y = pack_state([1150.0, 220.0, -90.0], [0.01, 0.17, 0.004], QA=[0.9, 0.2, -0.3, 0.25],
                   WA=[1e-5, -2e-5, 7.7e-4], QB=[0.4, -0.1, 0.2, 0.85], WB=[3e-6, -1e-6, 1.5e-4])
    res = {}
    for N in orders:
        sc = load_scenario("didymos-stable").with_overrides({"hifi.order": N, "run.days": 1.0})
        row = {}
        for kernel, loop in (("general", _rhs_loop_general), ("fused", _rhs_loop)):
            _, m = build_setup(sc, "hifi", model_options={"gravity_kernel": kernel})
            out = np.empty(20)
            loop(10, y.copy(), m.args, out)
            ts = []
            for _ in range(reps):
                t0 = time.process_time()
                loop(calls, y.copy(), m.args, out)
                ts.append((time.process_time() - t0) / calls * 1e6)
            row[kernel] = (float(np.median(ts)), float(np.min(ts)))
        ft = fused.build_fused_tables(*(b.integrals(N) for b in (_sys(sc).primary, _sys(sc).secondary)), N)
        res[N] = row
        print(f"  order {N}: general {row['general'][0]:6.2f} us (min {row['general'][1]:.2f}; "
              f"{ft.n_general} merged terms) | fused {row['fused'][0]:6.2f} us (min {row['fused'][1]:.2f}; "
              f"{ft.n_pure_a} pure-A + {ft.n_pure_b} pure-B + {ft.n_mixed} mixed terms, "
              f"{ft.n_rotation_ops} rotation ops) | speed-up x{row['general'][0] / row['fused'][0]:.2f}")
    return res


def _sys(sc):
    from fidelity.setup import build_system
    return build_system(sc, model="hifi")


def long_run(years, rtol, tides=True, keep=False, kernel="fused", reversal=True):
    """Integrate the scenario; returns dict with timings, counters and (optionally) samples."""
    over = {"hifi.order": 4, "run.years": years, "integrator.rtol": rtol, "integrator.atol": rtol}
    if not tides:
        over.update({"dissipation.tides": False, "dissipation.npa": False})
    sc = load_scenario("didymos-stable").with_overrides(over)
    setup, m = build_setup(sc, "hifi", model_options={"gravity_kernel": kernel})
    ts = np.arange(0.0, years * YEAR + 1.0, sc.run.output_cadence_s)
    st = integrate.initial_state(m, setup.y0, rtol=rtol, atol=rtol)
    integrate.integrate_chunk(m, st, ts[:2], rtol=rtol, atol=rtol, reversal_steps=reversal)  # compile / load
    n = sc.run.chunk_samples
    Ys = []
    w0, c0 = time.perf_counter(), time.process_time()
    for i in range(0, ts.size, n):
        r = integrate.integrate_chunk(m, st, ts[i:i + n], rtol=rtol, atol=rtol, reversal_steps=reversal)
        if r.status != 0:
            raise RuntimeError(r.message)
        st = r.state
        Ys.append(r.Y)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    Y = np.vstack(Ys)
    w1 = time.perf_counter()
    d = m.diagnostics(ts, Y)
    diag = time.perf_counter() - w1
    out = {"wall": wall, "cpu": cpu, "diag": diag, "nfev": st.nfev, "naccept": st.naccept,
           "nreject": st.nreject, "t": ts}
    E = d["energy_total_J"]
    out["dE_rel_free"] = float(np.max(np.abs(E - E[0])) / abs(d["energy_free_J"][0]))
    out["a_final"] = float(d["a_m"][-1])
    last = ts >= ts[-1] - YEAR
    out["lib_amp_last_year"] = float(np.max(np.abs(d["libration_rad"][last])))
    if keep:
        out["R"] = Y[:, 0:3].copy()
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--years", type=float, default=5.0)
    p.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help="rtol = atol of the timed run (default: the integrator default)")
    p.add_argument("--runs", type=int, default=3, help="timed runs of the fused kernel (median reported)")
    p.add_argument("--skip-general", action="store_true", help="no timed run of the general kernel")
    p.add_argument("--skip-accuracy", action="store_true", help="only the RHS costs and the timed run")
    a = p.parse_args(argv)
    print(f"RHS cost (Didymos polyhedron + 1.2/1.1 ellipsoid, tides + NPA on; CPU time per call, median "
          f"of 7 x 20000 calls; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores):")
    rhs_cost()
    print(f"\n{a.years:g}-year order-4 run, tides + NPA on, rtol = atol = {a.rtol:g}:")
    runs = [long_run(a.years, a.rtol, tides=True, keep=(i == 0)) for i in range(max(1, a.runs))]
    r = runs[0]
    wall = float(np.median([x["wall"] for x in runs]))
    cpu = float(np.median([x["cpu"] for x in runs]))
    walls = ", ".join(f"{x['wall']:.1f}" for x in runs)
    print(f"  fused kernel: wall {wall:.1f} s, CPU {cpu:.1f} s (median of {len(runs)}: walls {walls} s) "
          f"({r['naccept']} steps, {r['nreject']} rejected, {r['nfev']} RHS evaluations, "
          f"{1e6 * cpu / r['nfev']:.2f} us CPU per evaluation incl. the integrator)")
    print(f"  diagnostics of {r['t'].size} samples: {r['diag']:.1f} s")
    o = [long_run(a.years, a.rtol, tides=True, keep=(i == 0), reversal=False) for i in range(max(1, a.runs))]
    wo = float(np.median([x["wall"] for x in o]))
    dRo = float(np.max(np.linalg.norm(o[0]["R"] - r["R"], axis=1)))
    print(f"  without the reversal step cap (integrator.reversal_steps = false): wall {wo:.1f} s (median of "
          f"{len(o)}), {o[0]['naccept']} steps, {o[0]['nreject']} rejected, {o[0]['nfev']} RHS evaluations "
          f"-> cap on/off: nfev x{r['nfev'] / o[0]['nfev']:.3f}, wall x{wall / wo:.3f}; max |dR| between them {dRo:.2e} m")
    print(f"  target <= 8 s wall for 5 years (issue 11): {'met' if wall * 5.0 / a.years <= 8.0 else 'MISSED'} "
          f"(scaled to 5 years: wall {wall * 5.0 / a.years:.1f} s, CPU {cpu * 5.0 / a.years:.1f} s)")
    if not a.skip_general:
        g = long_run(a.years, a.rtol, tides=True, keep=True, kernel="general")
        dR = float(np.max(np.linalg.norm(g["R"] - r["R"], axis=1)))
        print(f"  general kernel (1 run): wall {g['wall']:.1f} s, CPU {g['cpu']:.1f} s ({g['naccept']} steps, "
              f"{g['nreject']} rejected) -> fused/general wall ratio {wall / g['wall']:.2f}; "
              f"max |dR| between the two kernels over the run {dR:.2e} m")
    if a.skip_accuracy:
        return
    print("\nAccuracy:")
    c = long_run(a.years, a.rtol, tides=False)
    print(f"  non-dissipative control (same tolerance): max |E - E0| / |E_free0| = {c['dE_rel_free']:.2e} "
          f"(CPU {c['cpu']:.1f} s)")
    t10 = long_run(a.years, a.rtol / 10.0, tides=True, keep=True)
    dR = float(np.max(np.linalg.norm(t10["R"] - r["R"], axis=1)))
    print(f"  tolerance / 10 (CPU {t10['cpu']:.1f} s): max |dR| over the run = {dR:.3e} m; "
          f"final a: {r['a_final']:.6f} -> {t10['a_final']:.6f} m (change {t10['a_final'] - r['a_final']:.2e} m); "
          f"last-year libration amplitude: {math.degrees(r['lib_amp_last_year']):.6f} -> "
          f"{math.degrees(t10['lib_amp_last_year']):.6f} deg")


if __name__ == "__main__":
    main()
