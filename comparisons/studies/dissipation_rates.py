"""Study ``dissipation-rates``: tidal versus NPA dissipation power of the secondary (Meyer+23 §3.3,
Figs. dissipation_compare and dissipation_compare_oblq).

Both rates come from the shared kernels, evaluated on explicitly constructed states (no integration):

* tidal power of the tide raised on B: ``P_tide = |Gamma_B| |phidot_B,perp|`` =
  ``-kernels.tides.tidal_power`` with only the secondary's tide on (note §B.1–B.4; the primary's tide
  is a property of the primary and is excluded, as in the paper's "dissipation in the secondary");
* NPA power: ``P_NPA = -kernels.npa.npa_rate`` (the scenario's rate model, default the note §C.2
  Sharma-relaxation substitute ``|Edot| = (T - L^2/2C) rho a^2 Omega^3 / (D muQ)``; the Breiter et
  al. 2012 Psi is unavailable, note §C.2).

State (stated choice; the paper does not give its construction): circular orbit at separation r,
``R = (r, 0, 0)``, ``V = (0, r n(r), 0)`` (N frame), n = Kepler rate; the secondary spins at the fixed
nominal rate ``omega~`` = the synchronous rate at the 1200 m reference separation (Scheeres 2009,
note §E.3), about an axis tilted by delta from its maximum-moment axis z toward its long axis x:
``w_B = omega~ (sin delta, 0, cos delta)`` in B components, with the body oriented x_B = +y_N
(along-track), z_B = +z_N, so the tilt is perpendicular to the radius and fully seen by the tide
(``phidot = w_B - n z_N``). Tilting in the body x-z plane is where the SAM/LAM switch exists
(note §C.1): ``L^2 = 2 T B`` at ``tan^2 delta_s = C (C - B) / (A (B - A))``.
Figures: power against separation at delta = 32 deg (paper: "approximately 32 deg"), and against
delta at r = 1200 m.
"""

from __future__ import annotations

import math

import numpy as np

from fidelity.config import ConfigError
from fidelity.units import DEG

from ._common import (STABLE_SHAPE, StudyOptions, finish_study, fmt, pyplot, save_figure, study_scenario,
                      write_json)

NAME = "dissipation-rates"
DELTA_REF_DEG = 32.0
SEP_REF_M = 1200.0
SEP_RANGE_M = (1000.0, 20000.0)


def separatrix_angle(inertia) -> float:
    """Spin-axis offset delta_s [rad] (tilt in the body x-z plane) where L^2 = 2 T B (SAM/LAM switch, note §C.1)."""
    A, B, C = (float(x) for x in inertia)
    if B == A:
        return 0.5 * math.pi
    return math.atan(math.sqrt(C * (C - B) / (A * (B - A))))


def rates(system, r: float, delta: float, omega_spin: float) -> dict:
    """Tidal and NPA power [W] (both >= 0) of the secondary at separation ``r`` [m] and offset ``delta`` [rad].

    See the module docstring for the state. Returns also |phidot_perp| [rad/s], Gamma0_B [N m],
    the body rate and the SAM/LAM class of the spin.
    """
    from mutual_potential import models
    from mutual_potential.kernels import npa as npk
    from mutual_potential.kernels import tides as tk

    n = math.sqrt(system.mu / r**3)
    R = np.array([r, 0.0, 0.0])
    V = np.array([0.0, r * n, 0.0])
    s, c = math.sin(delta), math.cos(delta)
    w_body = omega_spin * np.array([s, 0.0, c])
    w_N = omega_spin * np.array([0.0, s, c])           # x_B = +y_N, y_B = -x_N, z_B = +z_N
    tp = models.tide_params(system)
    P_tide = -float(tk.tidal_power(R, V, np.zeros(3), w_N, tp))
    I = np.array(system.secondary.inertia, dtype=float)
    P_npa = -float(npk.npa_rate(w_body, I, models.npa_params(system)))
    phidot = w_N - np.array([0.0, 0.0, n])
    phidot_perp = phidot - phidot[0] * np.array([1.0, 0.0, 0.0])
    A_, B_, C_ = I
    H = I * w_body
    T = 0.5 * float(w_body @ H)
    L2 = float(H @ H)
    return {"P_tide_W": P_tide, "P_npa_W": P_npa, "phidot_perp_rad_s": float(np.linalg.norm(phidot_perp)),
            "Gamma0_B_N_m": tp[tk.TP_K_B] / r**6, "n_rad_s": n, "mode": "SAM" if L2 > 2 * T * B_ else "LAM"}


def compute(system, omega_spin: float, n_sep: int = 120, n_delta: int = 181) -> dict:
    seps = np.geomspace(SEP_RANGE_M[0], SEP_RANGE_M[1], n_sep)
    deltas = np.linspace(0.0, 90.0, n_delta)
    by_sep = [rates(system, float(r), DELTA_REF_DEG * DEG, omega_spin) for r in seps]
    by_delta = [rates(system, SEP_REF_M, float(d) * DEG, omega_spin) for d in deltas]
    pt = np.array([x["P_tide_W"] for x in by_sep])
    pn = np.array([x["P_npa_W"] for x in by_sep])
    cross = None
    d = np.log(pt) - np.log(pn)
    k = np.flatnonzero((d[:-1] > 0) & (d[1:] <= 0))
    if k.size:
        i = int(k[0])  # log-linear interpolation of the crossing
        f = d[i] / (d[i] - d[i + 1])
        cross = float(math.exp(math.log(seps[i]) + f * (math.log(seps[i + 1]) - math.log(seps[i]))))
    ref = rates(system, SEP_REF_M, DELTA_REF_DEG * DEG, omega_spin)
    return {"omega_spin_rad_s": omega_spin, "delta_ref_deg": DELTA_REF_DEG, "separation_ref_m": SEP_REF_M,
            "separatrix_deg": math.degrees(separatrix_angle(system.secondary.inertia)),
            "vs_separation": {"separation_m": seps.tolist(), "P_tide_W": pt.tolist(), "P_npa_W": pn.tolist()},
            "vs_delta": {"delta_deg": deltas.tolist(), "P_tide_W": [x["P_tide_W"] for x in by_delta],
                         "P_npa_W": [x["P_npa_W"] for x in by_delta], "mode": [x["mode"] for x in by_delta]},
            "reference": ref, "equal_power_separation_m": cross}


def _finish(fig, ax, path, xlabel: str, title: str):
    """Label a dissipation-rate plot (rate [W] against ``xlabel``), grid, legend; save it (150 dpi)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel("dissipation rate [W]")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=150)
    return path


def plot(data: dict, d) -> list:
    plt = pyplot()
    files = []
    s = data["vs_separation"]
    fig, ax = plt.subplots(figsize=(5.0, 3.8))
    ax.loglog(np.array(s["separation_m"]) / 1e3, s["P_tide_W"], label="tidal torque")
    ax.loglog(np.array(s["separation_m"]) / 1e3, s["P_npa_W"], label="NPA rotation")
    ax.axvline(SEP_REF_M / 1e3, color="0.6", ls=":", label="Didymos a = 1.2 km")
    files.append(_finish(fig, ax, d / "dissipation_vs_separation.png", "separation [km]",
                         f"Secondary dissipation, spin offset δ = {data['delta_ref_deg']:g}°"))
    o = data["vs_delta"]
    fig, ax = plt.subplots(figsize=(5.0, 3.8))
    dd = np.array(o["delta_deg"])
    pt, pn = np.array(o["P_tide_W"]), np.array(o["P_npa_W"])
    ax.semilogy(dd[pt > 0], pt[pt > 0], label="tidal torque")
    ax.semilogy(dd[pn > 0], pn[pn > 0], label="NPA rotation")
    ax.axvline(data["separatrix_deg"], color="k", ls="--", lw=0.8,
               label=f"SAM/LAM switch δ_s = {data['separatrix_deg']:.1f}°")
    files.append(_finish(fig, ax, d / "dissipation_vs_offset.png", "spin-axis offset δ [deg]",
                         f"Secondary dissipation at r = {SEP_REF_M / 1e3:g} km"))
    return files


def run(opts: StudyOptions) -> dict:
    for name, val in (("years", opts.years), ("grid", opts.grid), ("cadence", opts.cadence_s),
                      ("scheduler", opts.scheduler)):
        if val is not None:
            raise ConfigError(name, f"--{name} does not apply to study '{NAME}' (kernel evaluation, no runs)")
    from fidelity.setup import build_system, synchronous_rate

    ov = {"dissipation.tide_primary": False}
    ov.update(opts.overrides)
    sc = study_scenario(*STABLE_SHAPE, 1.0, overrides=ov)
    system = build_system(sc)
    if not system.tides.enabled_secondary:
        raise ConfigError("dissipation.tide_secondary", "the secondary's tide is off; nothing to compare")
    omega = synchronous_rate(system.G, system.primary, system.secondary, SEP_REF_M)
    data = compute(system, omega)
    data["shape"] = list(sc.secondary.axis_ratios)
    data["npa_rate_model"] = system.npa.rate_model
    data["qk_secondary"] = system.tides.qk_secondary
    d = opts.study_dir(NAME)
    files = [write_json(d / "dissipation_rates.json", data)] + plot(data, d)
    ref = data["reference"]
    o = data["vs_delta"]
    pn = np.array(o["P_npa_W"])
    i_max = int(np.argmax(pn))
    ratio = ref["P_tide_W"] / ref["P_npa_W"] if ref["P_npa_W"] > 0 else math.inf
    cross = data["equal_power_separation_m"]
    md = f"""# Study dissipation-rates — tidal vs NPA dissipation (Meyer+23 §3.3)

Secondary {data['shape'][0]}/{data['shape'][1]}, Q_B/k_B = {data['qk_secondary']:g}, NPA rate model
`{data['npa_rate_model']}`; spin rate fixed at omega~ = {omega:.6g} rad/s (synchronous at 1200 m), axis tilted by
delta from the body z axis toward the long axis; tilt perpendicular to the radius (see the module docstring).

| at r = 1200 m, delta = {DELTA_REF_DEG:g} deg | value |
|---|---|
| Gamma0_B (note §B.1: 1.486 N m) | {ref['Gamma0_B_N_m']:.5g} N m |
| magnitude of phidot_perp | {ref['phidot_perp_rad_s']:.4g} rad/s |
| tidal power | {ref['P_tide_W']:.4g} W |
| NPA power | {ref['P_npa_W']:.4g} W |
| tide / NPA | {fmt(ratio, '.3g')} |
| separation where NPA = tide (delta = {DELTA_REF_DEG:g} deg) | {fmt(cross, '.4g')} m |
| SAM/LAM switch delta_s | {data['separatrix_deg']:.2f} deg |
| NPA maximum over delta at 1200 m | {pn[i_max]:.3g} W at {o['delta_deg'][i_max]:.1f} deg |

Paper: tides dominate by "more than an order of magnitude" for Didymos; NPA becomes comparable and
then dominant at wide separations. Here the tide exceeds NPA by a factor {fmt(ratio, '.3g')} at 1200 m and the
two are equal at {fmt(cross, '.3g')} m ({'consistent' if ratio > 10 and cross is not None else 'NOT consistent'}
with the paper). The tidal power scales as r^-6 (Gamma0) times |phidot_perp|.

Differences from the paper's Fig. dissipation_compare_oblq (expected, documented): the NPA rate here
is the note §C.2 substitute (relaxation of the excess energy T - L^2/2C), which is continuous across
the SAM/LAM switch and grows monotonically with delta (∝ sin^2 delta at fixed |w|), instead of the
Breiter et al. (2012) rate that peaks at the switch and vanishes at 0 and 90 deg. The tidal power
here depends on delta through |phidot_perp| = 2 omega~ sin(delta/2) at 1200 m (zero at delta = 0 for a
synchronous spin), whereas the paper finds it "largely independent" of delta — its spin/orbit state
for this figure is not stated.

Files: `dissipation_rates.json`, `dissipation_vs_separation.png`, `dissipation_vs_offset.png`.
"""
    return finish_study(d, md, files, ok=True, summary=data)
