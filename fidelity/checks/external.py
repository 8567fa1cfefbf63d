"""Checks against sources outside the models' shared kernels (``fidelity check``, ci tier).

* ``reference.gubas.<run>.<model>.<metric>``: the two GUBAS RK7(8) runs of ``../shared/data/gubas``
  (an independent code, README there) replayed through :mod:`fidelity.reference` — the path of
  ``fidelity compare --reference`` — over their full 30 d: each model from the reference's t = 0 state
  (hifi at the reference's order), max |model - reference| at the 1441 sample times. The order-4
  polyhedron run checks hifi only (the simple model has no primary figure); the order-2 sphere run
  (= MacCullagh) both models. Skipped, with the reason, when the shared data is absent.
* ``tides.gamma0.*``: the shared tidal kernel's torque magnitudes on a configuration outside the
  linear band against note §B.1 evaluated here independently (the density form of the equation,
  which the kernel does not use) and against the note's test vector (note §H #9).
* ``tides.goldreich_sari.*``: the tidal expansion rate da/dt of a circular two-sphere orbit with a
  spinning primary (tide on the primary only), measured from each model's trajectory, against the
  Goldreich & Sari (2009) rate of fidelity.analytic (note §F), an independent implementation.

These are the checks that see a wrong tidal prefactor (e.g. GUBAS's integer-division 3/2 -> 1, note
§I item 2), which the energy identity of note §B.4 cannot (both of its sides use the same K).
Bounds and reasons: ``fidelity/thresholds.toml``.
"""

from __future__ import annotations

import math

import numpy as np

from fidelity.checks._systems import P_A, R_A, R_B, RHO, SEP, G, _run_completed
from fidelity.checks.core import CheckSkipped, register_check

#: The shared GUBAS runs and the models each one checks.
GUBAS_RUNS = {"didymos-poly-ell-order4": ("hifi",), "sphere-ell-order2-kick": ("simple", "hifi")}

# paper / note values of the tidal checks (note §B.1, §H #9; Meyer+23 Table 1); G, RHO, R_A, R_B,
# SEP, P_A: the check systems of fidelity.checks._systems
QK_A, QK_B = 1.0e5, 2.5e4
NOTE_GAMMA0 = {"A": 0.07809, "B": 1.48569}  # N m at r = 1200 m (note §H #9)
#: exaggerated primary Q/k of the Goldreich-Sari run (100x stronger than nominal, so that 10 d give a
#: 15 mm change of a, 1e5 times the integration error of a)
QK_A_GS = 1.0e3
GS_DAYS = 10.0


# --------------------------------------------------------------------------------------------
# GUBAS replays
# --------------------------------------------------------------------------------------------


def _gubas_ref(ctx, name):
    def load():
        from fidelity.reference import load_reference, shared_gubas_path

        p = shared_gubas_path(name)
        if p is None:
            raise CheckSkipped(f"GUBAS reference ../shared/data/gubas/{name}.json not found (shared data absent)")
        return load_reference(p)

    return ctx.shared(("gubas_ref", name), load)


def _gubas_diff(ctx, name, model):
    def run():
        from fidelity.reference import consistency, reference_differences, run_reference
        from fidelity.setup import build_setup

        ref = _gubas_ref(ctx, name)
        consistency(ref, build_setup(ref.scenario, "hifi")[1])  # conventions, before integrating
        res = run_reference(ref, model)
        if res.status != "completed":
            raise RuntimeError(f"{model} run {res.status}: {res.message}")
        return reference_differences(ref, res.table)

    return ctx.shared(("gubas_diff", name, model), run)


def _make_gubas(name, model, metric):
    what = ("max |E_total - E_ref| / |E_ref(0)|" if metric == "energy_total"
            else f"max |{metric} - reference|" + (" (wrapped)" if metric.endswith("_rad") else ""))

    @register_check(f"reference.gubas.{name}.{model}.{metric}", "ci",
                    f"GUBAS {name} (../shared/data/gubas), {model} from its t=0 state, 30 d at its 1441 sample "
                    f"times: {what}")
    def _c(ctx):
        d = _gubas_diff(ctx, name, model)
        if metric == "energy_total":
            return d["max_rel_diff"]["energy_total"], f"{d['n_samples']} samples"
        return d["max_abs_diff"][metric], f"at t = {d['t_of_max_s'][metric] / 86400.0:.4g} d of {d['n_samples']} samples"

    return _c


def _register_gubas():
    from fidelity.reference import METRICS, REL_METRICS

    order = ("yaw_rad", "roll_rad", "pitch_rad", "separation_m", "position_m", "a_m", "e")
    assert set(order) == set(METRICS)
    for name, models in GUBAS_RUNS.items():
        for model in models:
            for metric in order + REL_METRICS:
                _make_gubas(name, model, metric)


_register_gubas()


# --------------------------------------------------------------------------------------------
# Tidal torque magnitude (note §B.1) and Goldreich-Sari expansion (note §F)
# --------------------------------------------------------------------------------------------


def _gamma0_note_b1(rho_i: float, R_i: float, M_A: float, M_B: float, qk: float, r: float) -> float:
    """Note §B.1, density form: Gamma0_i = 3/2 (3/(4 pi rho_i))^2 G M_A^2 M_B^2 / (R_i r^6) k_i/Q_i [N m]."""
    return 1.5 * (3.0 / (4.0 * math.pi * rho_i)) ** 2 * G * M_A ** 2 * M_B ** 2 / (R_i * r ** 6) / qk


def _kernel_gamma0(ctx):
    """|Gamma_A|, |Gamma_B| of the shared kernel (through the models' tide parameters) at r = 1200 m,
    primary spinning at 2 pi/P_A, secondary 1e-5 rad/s faster than the orbit (both far outside the
    band, note §B.3: delta_B = 3.4e-10 rad/s), plus the masses used."""
    def run():
        from mutual_potential import bodies, models
        from mutual_potential.kernels.tides import tidal_torques

        A = bodies.sphere(R_A, RHO)
        B = bodies.ellipsoid_from_ratios(1.2, 1.1, R_B, RHO)
        system = models.SystemSpec(G, A, B, models.TideSpec(enabled_primary=True, enabled_secondary=True,
                                                            qk_primary=QK_A, qk_secondary=QK_B),
                                   models.NPASpec(enabled=False), 2)
        p = models.tide_params(system)
        n = math.sqrt(G * (A.mass + B.mass) / SEP ** 3)
        R = np.array([SEP, 0.0, 0.0])
        V = np.array([0.0, SEP * n, 0.0])
        gA, gB, _ = tidal_torques(R, V, np.array([0.0, 0.0, 2 * math.pi / P_A]), np.array([0.0, 0.0, n + 1e-5]), p)
        return float(np.linalg.norm(gA)), float(np.linalg.norm(gB)), A.mass, B.mass

    return ctx.shared("kernel_gamma0", run)


@register_check("tides.gamma0.note_b1", "ci",
                "shared tidal kernel, r = 1200 m, Q/k = 1e5 / 2.5e4, outside the band: max relative difference of "
                "|Gamma_A|, |Gamma_B| from note §B.1's density form evaluated independently")
def _t_gamma0_formula(ctx):
    gA, gB, MA, MB = _kernel_gamma0(ctx)
    eA = _gamma0_note_b1(RHO, R_A, MA, MB, QK_A, SEP)
    eB = _gamma0_note_b1(RHO, R_B, MA, MB, QK_B, SEP)
    return max(abs(gA / eA - 1.0), abs(gB / eB - 1.0)), f"Gamma_A {gA:.6g} N m, Gamma_B {gB:.6g} N m"


@register_check("tides.gamma0.test_vector", "ci",
                "the same torques against the note's test vector (note §H #9: 0.07809, 1.48569 N m): max relative "
                "difference")
def _t_gamma0_vector(ctx):
    gA, gB, _, _ = _kernel_gamma0(ctx)
    return max(abs(gA / NOTE_GAMMA0["A"] - 1.0), abs(gB / NOTE_GAMMA0["B"] - 1.0)), \
        f"Gamma_A {gA:.6g} N m, Gamma_B {gB:.6g} N m"


def _gs_run(ctx, model: str):
    def run():
        from fidelity.config import parse_scenario

        sc = parse_scenario({
            "name": f"goldreich-sari-{model}", "system": {"G": G},
            "primary": {"shape": "sphere", "radius_m": R_A, "density_kg_m3": RHO},
            "secondary": {"shape": "sphere", "radius_m": R_B, "density_kg_m3": RHO},
            "dissipation": {"tides": True, "tide_primary": True, "tide_secondary": False, "npa": False,
                            "qk_primary": QK_A_GS},
            "run": {"days": GS_DAYS, "output_cadence_s": 600.0, "separation_m": SEP, "primary_period_h": 2.26},
            "hifi": {"order": 2}})
        return _run_completed(sc, model)

    return ctx.shared(("gs_run", model), run)


def _gs_adot_error(ctx, model: str):
    from fidelity.analytic import gs_adot_over_a

    res = _gs_run(ctx, model)
    t, a = res.table["t_s"], res.table["a_m"]
    slope = float(np.polyfit(t, a, 1)[0])  # [m/s]
    A, B = res.setup.system.primary, res.setup.system.secondary
    a_mid = float(np.mean(a))
    expect = gs_adot_over_a(a_mid, A.radius_eq, A.mass, B.mass, QK_A_GS, G) * a_mid
    return abs(slope / expect - 1.0), (f"da/dt = {slope * 3.15576e7 * 1e3:.6g} mm/yr vs Goldreich-Sari "
                                       f"{expect * 3.15576e7 * 1e3:.6g} mm/yr (Q_A/k_A = {QK_A_GS:g})")


for _model, _what in (("simple", "simple model, two spheres (390 m, 82 m), circular, tide on the spinning primary "
                                 "only (Q_A/k_A = 1e3), 10 d: |da/dt (linear fit of the osculating a) / "
                                 "Goldreich-Sari da/dt - 1|"),
                      ("hifi", "the same with the hifi model (order 2, two spheres)")):
    register_check(f"tides.goldreich_sari.{_model}", "ci", _what)(
        lambda ctx, model=_model: _gs_adot_error(ctx, model))
