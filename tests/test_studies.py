"""Tests of the paper studies (comparisons/studies): tiny configurations that write their files, and
physics/independent-path checks of the numbers they produce."""

import json
import math

import numpy as np
import pytest

from comparisons import studies
from comparisons.studies import StudyOptions, run_study
from comparisons.studies import _common as C
from comparisons.studies import dissipation_rates as DR
from fidelity.config import ConfigError, load_scenario
from fidelity.units import DEG, YEAR_S

G = 6.674e-11
RHO = 2200.0


def _opts(tmp_path, **kw):
    kw.setdefault("workers", 1)
    kw.setdefault("progress", False)
    return StudyOptions(out=tmp_path, **kw)


def _files_exist(result):
    assert result["files"], "a study must report its files"
    for f in result["files"]:
        assert C.Path(f).is_file(), f


# ------------------------------------------------------------------------------- reducers


def test_binned_series_matches_direct_numpy_over_arbitrary_chunks():
    """Chunked streaming reduction == one-shot numpy reduction (independent implementation)."""
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.0, 100.0, 5000))
    t[0], t[-1] = 0.0, 100.0
    v = rng.normal(size=t.size)
    tb = {"t_s": t, "x": v}
    b = C.BinnedSeries(100.0, 7, ("x",))
    cuts = [0, 3, 900, 901, 2500, 4999, 5000]  # chunks that split bins
    for i, j in zip(cuts[:-1], cuts[1:]):
        b.add({k: a[i:j] for k, a in tb.items()})
    d = b.to_dict()["columns"]["x"]
    idx = np.minimum((t / 100.0 * 7).astype(int), 6)
    for k in range(7):
        m = idx == k
        # exact for min/max; mean differs only by summation order (rounding ~1e-16 * n)
        assert d["min"][k] == v[m].min() and d["max"][k] == v[m].max()
        assert d["mean"][k] == pytest.approx(v[m].mean(), rel=1e-12, abs=1e-15)


def test_window_stats_and_conservation_reducers():
    t = np.linspace(0.0, 10.0, 101)
    E = -1.0 - 1e-3 * np.sin(t)
    tb = {"t_s": t, "y": t ** 2, "energy_total_J": E, "energy_free_J": 0.01 + 0.0 * t, "Hx": np.zeros_like(t),
          "Hy": np.zeros_like(t), "Hz": 1.0 + 0.0 * t}
    w = C.WindowStats({"a": (0.0, 2.0), "b": (8.0, 10.0)}, ("y",))
    c = C.Conservation()
    for sl in (slice(0, 40), slice(40, 101)):
        part = {k: v[sl] for k, v in tb.items()}
        w.add(part)
        c.add(part)
    assert w.max("a", "y") == 4.0 and w.min("b", "y") == 64.0
    assert w.mean("a", "y") == pytest.approx(np.mean(t[t <= 2.0] ** 2), rel=1e-14)
    assert c.max_dE == pytest.approx(np.max(np.abs(E - E[0])), rel=1e-12)  # |E0| = 1
    assert c.max_dE_free == pytest.approx(np.max(np.abs(E - E[0])) / 0.01, rel=1e-12)  # over |E_free(0)|
    assert c.final_dE_free == pytest.approx((E[-1] - E[0]) / 0.01, rel=1e-12)
    assert c.max_dH == 0.0


# ------------------------------------------------------------------------------- analytic studies


def test_byorp_study_matches_the_equation(tmp_path):
    res = run_study("byorp", _opts(tmp_path))
    _files_exist(res)
    data = json.loads((tmp_path / "byorp" / "byorp.json").read_text())
    # independent evaluation of Meyer+23 Eq. byorp_equation with a~ = a/R_A (note §F)
    RA, RB, a = 390.0, 82.0, 1200.0
    H = 1e17 / ((1.6442 * 149_597_870_700.0) ** 2 * math.sqrt(1 - 0.38385 ** 2))
    wd2 = 4 * math.pi * G * RHO / 3
    prod = 2 * math.pi * wd2 * RHO * RA ** 2 * (RB / RA) ** 4 / (H * (a / RA) ** 7)
    assert data["product"]["nominal"] == pytest.approx(prod, rel=1e-12)  # same formula, round-off only
    # note §F: B Q_A/k_A = 540.5 with H_sun = 1.7906e-6; here H differs by the 2022 elements (<0.1 %)
    assert data["product"]["nominal"] == pytest.approx(540.5, rel=2e-3)
    p300 = data["nominal_points"][0]
    assert p300["QA_over_kA"] == pytest.approx(300 * RA)
    assert p300["B"] == pytest.approx(4.6e-3, rel=0.01)  # note §F: 4.6e-3 (paper: ~4.5e-3)
    lo, hi = data["product"]["low"], data["product"]["high"]
    assert lo < prod < hi


def test_dissipation_rates_match_kernels_and_note(tmp_path):
    res = run_study("dissipation-rates", _opts(tmp_path))
    _files_exist(res)
    data = res["data"]
    ref = data["reference"]
    # note §B.1 / §H #9: Gamma0_B = 1.48569 N m at 1200 m (Q_B/k_B = 2.5e4, rho = 2200)
    MA = 4 / 3 * math.pi * RHO * 390.0 ** 3
    g0 = 1.5 / 2.5e4 * (3 / (4 * math.pi * RHO)) ** 2 * G * MA ** 2 * (4 / 3 * math.pi * RHO * 82.0 ** 3) ** 2 \
        / (82.0 * 1200.0 ** 6)  # paper Eq. (torque) form, independent of tide_coefficient's form
    assert ref["Gamma0_B_N_m"] == pytest.approx(g0, rel=1e-12)
    assert ref["Gamma0_B_N_m"] == pytest.approx(1.48569, rel=1e-5)  # note's 6 digits
    # state of the module docstring: phidot = (0, w s, w c - n) in N; power = Gamma0 |phidot_perp|
    w = data["omega_spin_rad_s"]
    n = math.sqrt(G * (MA + 4 / 3 * math.pi * RHO * 82.0 ** 3) / 1200.0 ** 3)
    s, c = math.sin(32 * DEG), math.cos(32 * DEG)
    phi = math.hypot(w * s, w * c - n)
    assert ref["phidot_perp_rad_s"] == pytest.approx(phi, rel=1e-12)
    assert ref["P_tide_W"] == pytest.approx(g0 * phi, rel=1e-12)  # constant branch: |phidot| >> delta_B
    # note magnitudes: ~1e-5 W for |phidot| ~ 1e-5 rad/s (P/|phidot| = Gamma0 ~ 1.5 N m)
    sc = C.study_scenario(1.2, 1.1, 1.0, overrides={"dissipation.tide_primary": False})
    from fidelity.setup import build_system

    system = build_system(sc)
    small = DR.rates(system, 1200.0, 4.0 * DEG, w)
    assert 5e-6 < small["phidot_perp_rad_s"] < 2e-5
    assert small["P_tide_W"] / small["phidot_perp_rad_s"] == pytest.approx(1.486, rel=1e-3)
    # NPA: the note §C.2 substitute evaluated by hand, |Edot| = (T - L^2/2C) rho a^2 Omega^3 / (D muQ)
    B = system.secondary
    I = np.array(B.inertia)
    wb = w * np.array([s, 0.0, c])
    Hb = I * wb
    exc = 0.5 * wb @ Hb - 0.5 * (Hb @ Hb) / I[2]
    muq = G * 2.5e4 * RHO ** 2 * 82.0 ** 2  # paper's muQ ~ G (Q/k) rho^2 R^2 (note §C.3, f = 1)
    edot = exc * RHO * B.semiaxes[0] ** 2 * np.linalg.norm(wb) ** 3 / (200.0 * muq)
    assert ref["P_npa_W"] == pytest.approx(edot, rel=1e-10)
    # the paper's qualitative result: tides dominate by more than an order of magnitude at 1200 m,
    # and NPA wins at wide separations (Gamma0 ~ r^-6)
    assert ref["P_tide_W"] > 10 * ref["P_npa_W"]
    assert data["equal_power_separation_m"] is not None and data["equal_power_separation_m"] > 1200.0
    # SAM/LAM switch angle: L^2 = 2 T B exactly there (note §C.1)
    ds = DR.separatrix_angle(I)
    for dd, mode in ((ds - 1e-3, "SAM"), (ds + 1e-3, "LAM")):
        assert DR.rates(system, 1200.0, dd, w)["mode"] == mode


# ------------------------------------------------------------------------------- shape grid


def test_shape_grid_tiny_and_independent_point(tmp_path):
    years = 0.05
    res = run_study("shape-grid", _opts(tmp_path, grid=2, years=years))
    _files_exist(res)
    rows = res["rows"]
    assert len(rows) == 4 and all(r["status"] == "done" for r in rows)
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "shape-grid" / "shape_grid.parquet").num_rows == 4
    # independent path: the same point through fidelity.run.run_scenario (the project's driver,
    # full sample table) and metrics computed here with plain numpy
    from fidelity.run import run_scenario

    row = next(r for r in rows if r["a_over_b"] == 1.5 and r["b_over_c"] == 1.5)
    sc = load_scenario("didymos-stable").with_overrides({
        "secondary.axis_ratios": [1.5, 1.5], "run.years": years, "primary.shape": "sphere",
        "primary.radius_m": 390.0})
    tb = run_scenario(sc, model="simple").table
    t, T = tb["t_s"], years * YEAR_S
    W = 0.5 * T
    first, last = t <= W, t >= T - W
    lib, e, ex, fr = tb["libration_rad"], tb["e"], tb["energy_excess_J"], tb["energy_free_J"]
    expect = {
        "lib_initial_rad": lib[first].max(),
        "lib_change_rad": lib[last].max() - lib[first].max(),
        "excess_rel_change": (ex[last].mean() - ex[first].mean()) / abs(ex[first].mean()),
        "free_rel_change": (fr[last].mean() - fr[first].mean()) / abs(fr[first].mean()),
        "e_initial": e[first].max(),
        "e_change": e[last].max() - e[first].max(),
        "roll_amp_rad": np.abs(tb["roll_rad"]).max(),
        "pitch_amp_rad": np.abs(tb["pitch_rad"]).max(),
        "yaw_amp_rad": np.abs(tb["yaw_rad"]).max(),
    }
    for k, v in expect.items():
        # bit-identical samples (same integrator calls and chunking); the means differ only by
        # summation order (~1e-16 relative per term), the maxima not at all
        assert row[k] == pytest.approx(v, rel=1e-11, abs=1e-14), k


def test_shape_grid_resume_does_not_recompute(tmp_path):
    o = _opts(tmp_path, grid=2, years=0.01)
    run_study("shape-grid", o)
    again = run_study("shape-grid", o)
    assert again["sweep"].n_computed == 0 and again["sweep"].n_done == 4


def test_shape_grid_hifi_model(tmp_path):
    """--model hifi runs through the registry with the polyhedral primary (order 2 to stay fast)."""
    res = run_study("shape-grid", _opts(tmp_path, grid=2, years=0.003, model="hifi", order=2))
    rows = res["rows"]
    assert all(r["status"] == "done" for r in rows), [r["error_message"] for r in rows]
    assert all(r["model"] == "hifi" and r["order"] == 2 for r in rows)
    # the polyhedral primary's figure changes the motion only slightly over 1 day: initial libration
    # within 20 % of the simple model's (it is set by the impact, not by the primary's shape)
    simple = run_study("shape-grid", _opts(tmp_path / "s", grid=2, years=0.003))["rows"]
    for h, s in zip(rows, simple):
        assert h["lib_initial_rad"] == pytest.approx(s["lib_initial_rad"], rel=0.2)


# ------------------------------------------------------------------------------- run-based studies


def test_integrator_check_tiny(tmp_path):
    res = run_study("integrator-check", _opts(tmp_path, years=0.02))
    _files_exist(res)
    d = res["data"]
    # the paper's criterion |dE/E| <= 5e-7 over 200 yr (note §G), prorated to the 0.02-yr run: 5e-11,
    # applied (as in the catalogue) to the error over |E_free(0)|, which the primary's spin cannot mask
    assert d["normalisation"] == "|E_free(0)|"
    assert d["conservative"]["max_energy_error_over_free"] < 5e-7 * 0.02 / 200
    assert d["conservative"]["max_rel_H_error"] < 5e-7 * 0.02 / 200
    # tides dissipate: E decreases (note §B.4), by far more than the control's error
    assert d["dissipative"]["final_energy_change_over_free"] < -100 * d["conservative"]["max_energy_error_over_free"]
    assert res["ok"]


def test_long_term_tiny(tmp_path):
    res = run_study("long-term", _opts(tmp_path, years=0.02))
    _files_exist(res)
    s = res["summary"]
    assert set(s) == {"stable", "unstable"}
    # Goldreich & Sari da/dt: 5.589 mm/yr at a = 1200 m (note §F, §H #15); the overlay is evaluated at the
    # run's mean osculating a0 (~1176 m after the kick) and da/dt scales as a^(-11/2) (q, R_A, k/Q fixed)
    a0 = s["stable"]["analytic"]["a0_m"]
    assert 1150.0 < a0 < 1200.0
    # 2e-3: the note's 4 digits plus the density/mass rounding of its inputs
    assert s["stable"]["analytic"]["adot_gs_m_yr"] == pytest.approx(5.589e-3 * (1200.0 / a0) ** 5.5, rel=2e-3)
    series = json.loads((tmp_path / "long-term" / "series.json").read_text())
    pre = series["runs"]["stable"]["pre_impact"]
    # pre-impact equilibrium eccentricity eps = 1.393e-3 for 1.2/1.1 (note §E.3, §H #6)
    assert pre["e"] == pytest.approx(1.393e-3, rel=2e-3)


def test_qk_and_other_shapes_tiny(tmp_path):
    r1 = run_study("qk", _opts(tmp_path, years=0.01))
    _files_exist(r1)
    series = json.loads((tmp_path / "qk" / "series.json").read_text())["runs"]
    assert len(series) == 10  # 2 shapes x (3 + 3 - 1 shared) runs
    assert series["stable QA=1e+04 QB=1e+05"]["system"]["qk_primary"] == 1e4
    assert series["stable QA=1e+05 QB=1e+06"]["system"]["qk_secondary"] == 1e6
    r2 = run_study("other-shapes", _opts(tmp_path, years=0.01))
    _files_exist(r2)
    assert len(r2["summary"]) == 8


# ------------------------------------------------------------------------------- command line


def test_cli_register_and_bad_input(tmp_path, capsys):
    import argparse

    p = argparse.ArgumentParser()
    studies.register(p.add_subparsers())
    args = p.parse_args(["study", "shape-grid", "--grid", "3", "--set", "dissipation.npa=false", "--out", str(tmp_path)])
    o = studies.options_from_args(args)
    assert o.grid == 3 and o.overrides == {"dissipation.npa": False} and o.out == tmp_path
    assert studies.main(["shape-grid", "--grid", "1", "--out", str(tmp_path), "--quiet"]) == 2
    assert "grid" in capsys.readouterr().err
    assert studies.main(["byorp", "--years", "3", "--out", str(tmp_path)]) == 2
    with pytest.raises(ConfigError, match="secondary.axis_ratio"):
        C.study_scenario(1.2, 1.1, 1.0, overrides={"secondary.axis_ratio": [1, 1]})


def test_shape_grid_through_a_dask_scheduler(tmp_path):
    """--scheduler tcp://... : the same points through an existing dask.distributed cluster give the
    same metrics as the local process pool (in-process LocalCluster to stay fast)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        rd = run_study("shape-grid", StudyOptions(out=tmp_path / "dask", grid=2, years=0.005, progress=False,
                                                  scheduler=cluster.scheduler_address))["rows"]
    rl = run_study("shape-grid", _opts(tmp_path / "local", grid=2, years=0.005))["rows"]
    for a, b in zip(rd, rl):
        assert a["status"] == "done" and b["status"] == "done"
        assert a["lib_initial_rad"] == b["lib_initial_rad"]  # same code, same machine: bit-identical
        assert a["e_change"] == b["e_change"]
