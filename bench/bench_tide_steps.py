"""Where the tides cost steps: step density of the simple model against the secondary's relative spin.

The dissipative didymos-stable run needs about twice the steps of its conservative control
(bench_simple.py: 37 926 + 9 462 rejected against 20 470 + 885 per year). This script integrates a
few days of the dissipative run (simple model, ``--form``) in windows of ``--window`` seconds,
counts the accepted and rejected steps in each window (the driver's chunking does not change the
steps: same sequence as one continuous run), and relates them to |phidot_perp,B|, the secondary's
spin relative to the orbit minus its radial part, whose direction sets the constant-Q torque's
direction (kernels/tides.py). It prints the step and rejection density in the windows of smallest
|phidot_perp,B| against the others, and the steps spent around each local minimum with its depth.

    PYTHONPATH=. python bench/bench_tide_steps.py [--skip-days 30] [--days 3] [--window 120]
        [--form secondary-frame|inertial] [--quantile 0.05]
"""

from __future__ import annotations

import argparse

import numpy as np

from fidelity.config import load_scenario
from fidelity.setup import build_setup
from mutual_potential.integrate import initial_state, integrate_chunk
from mutual_potential.kernels.frames import dcm_from_quat_s
from mutual_potential.state import QB, R, V, WB


def relative_spin_perp(Y: np.ndarray) -> np.ndarray:
    """|phidot_perp,B| [rad/s] of common states Y (k, 20): w_B (N) - R x V / r^2 without its
    component along R (kernels/tides.py, note §B.2)."""
    out = np.empty(Y.shape[0])
    for k, y in enumerate(Y):
        q = y[QB] / np.linalg.norm(y[QB])
        wb = np.array(dcm_from_quat_s(*q)).reshape(3, 3) @ y[WB]
        r, v = y[R], y[V]
        p = wb - np.cross(r, v) / (r @ r)
        rh = r / np.linalg.norm(r)
        out[k] = np.linalg.norm(p - (p @ rh) * rh)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-days", type=float, default=30.0, help="integrate this long first [d]")
    ap.add_argument("--days", type=float, default=3.0, help="span counted [d]")
    ap.add_argument("--window", type=float, default=120.0, help="counting window [s]")
    ap.add_argument("--form", default="secondary-frame", choices=("secondary-frame", "inertial"))
    ap.add_argument("--quantile", type=float, default=0.05, help="share of windows called 'near a minimum'")
    a = ap.parse_args()
    ov = {} if a.form == "inertial" else {"options.formulation": a.form}
    sc = load_scenario("didymos-stable").with_overrides(ov)
    setup, mdl = build_setup(sc, "simple")
    it = sc.integrator
    st = initial_state(mdl, setup.y0, 0.0, rtol=it.rtol, atol=it.atol)
    t0 = a.skip_days * 86400.0
    st = integrate_chunk(mdl, st, [t0], rtol=it.rtol, atol=it.atol).state
    n = int(round(a.days * 86400.0 / a.window))
    acc, rej, Y = np.zeros(n, int), np.zeros(n, int), np.empty((n, 20))
    for k in range(n):
        a0, r0 = st.naccept, st.nreject
        res = integrate_chunk(mdl, st, [t0 + (k + 1) * a.window], rtol=it.rtol, atol=it.atol)
        if res.status != 0:
            raise SystemExit(f"integration failed: {res.message}")
        st = res.state
        acc[k], rej[k], Y[k] = st.naccept - a0, st.nreject - r0, res.Y[0]
    w = relative_spin_perp(Y)
    low = w <= np.quantile(w, a.quantile)
    print(f"{a.form} form, days {a.skip_days:g}-{a.skip_days + a.days:g}, {n} windows of {a.window:g} s: "
          f"{acc.sum()} steps, {rej.sum()} rejected; |phidot_perp,B| min {w.min():.2e}, median {np.median(w):.2e}, "
          f"max {w.max():.2e} rad/s")
    print(f"  windows of the smallest {a.quantile:.0%} |phidot_perp,B|: {acc[low].mean():.3f} steps and "
          f"{rej[low].mean():.3f} rejections per window ({acc[low].sum() / acc.sum():.0%} of the steps, "
          f"{rej[low].sum() / max(1, rej.sum()):.0%} of the rejections)")
    print(f"  other windows: {acc[~low].mean():.3f} steps and {rej[~low].mean():.3f} rejections per window")
    mins = [i for i in range(1, n - 1) if w[i] < w[i - 1] and w[i] < w[i + 1] and low[i]]
    for i in mins:
        s = slice(max(0, i - 2), i + 3)
        print(f"  minimum at t = {(t0 + (i + 1) * a.window) / 86400.0:8.3f} d: |phidot_perp,B| = {w[i]:.2e} rad/s, "
              f"{acc[s].sum()} steps and {rej[s].sum()} rejections within +-2 windows")


if __name__ == "__main__":
    main()
