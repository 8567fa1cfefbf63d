"""Error budget of the verdict (comparisons.budget, `fidelity compare --budget`).

* the numerical uncertainty (rerun at tol/10) estimates the base run's integration error: at a
  loose base tolerance, where the error is far above round-off, it agrees with the error measured
  against a run at tol/100;
* the truncation uncertainty (order N -> N+2) shrinks with N (a convergent series: the secondary's
  and the primary's fields fall off like (R/r)^n, note §D.5);
* in the spherical-primary order-2 limit the two models integrate the same ODE (note §D.3): the
  budget must not call their difference resolved;
* report.json / report.md carry the budget columns; without --budget the fields are null and the
  verdict says the budget was not computed; the CLI.
"""

import json
import math

import numpy as np
import pytest

from comparisons import budget as B
from comparisons import metrics as M
from comparisons.compare import run_compare
from fidelity.cli import main
from fidelity.config import load_scenario

SHORT = {"run.days": 3.0, "run.output_cadence_s": 3600.0, "run.chunk_samples": 24}
CHECK_FIELDS = ("name", "difference", "numerical_uncertainty", "truncation_uncertainty", "resolved", "result")


@pytest.fixture(scope="module")
def stable_budget(tmp_path_factory):
    out = tmp_path_factory.mktemp("bud") / "b"
    sc = load_scenario("didymos-stable").with_overrides(SHORT)
    return run_compare(sc, out, mcap=False, rrd=False, figures=False, budget=True), out


def test_budget_report_entries(stable_budget):
    res, out = stable_budget
    rep = json.loads((out / "report.json").read_text())
    v = rep["verdict"]
    assert v["budget"]["computed"] is True
    for c in v["checks"]:
        assert all(k in c for k in CHECK_FIELDS)
        assert c["difference"] == pytest.approx(c["hifi"] - c["simple"], rel=1e-15)
        u = math.hypot(c["numerical_uncertainty"], c["truncation_uncertainty"])
        assert c["combined_uncertainty"] == pytest.approx(u, rel=1e-12)
        assert c["resolved"] is (abs(c["difference"]) > 3.0 * u)
        assert c["result"] == {True: "pass", False: "fail", None: "not assessed"}[c["passed"]]
    runs = {(r["label"], r["kind"]): r for r in rep["budget"]["runs"]}
    sc = load_scenario("didymos-stable")
    assert runs[("simple", "numerical")]["rtol"] == pytest.approx(sc.integrator.rtol / 10, rel=1e-15)
    assert runs[("hifi", "truncation")]["order"] == sc.hifi.order + 2
    assert ("simple", "truncation") not in runs  # the sphere-ellipsoid model has no expansion order
    # the libration amplitude difference is the primary's figure (eps_A, ~1.5 deg here): far above
    # the integration error (rtol 3e-13) and the order-6 terms, so it must be resolved
    amp = next(c for c in v["checks"] if c["name"] == "theta3_amplitude")
    assert amp["resolved"] is True and amp["numerical_uncertainty"] < 1e-6
    md = (out / "report.md").read_text()
    assert "| numerical unc. | truncation unc. | resolved |" in md


def test_numerical_uncertainty_estimates_the_integration_error(tmp_path):
    """At rtol = atol = 1e-9 (error ~1e4 x round-off) the tol/10 rerun's estimate of the base error,
    |m(tol/10) - m(tol)|, must agree with the error against a tol/100 run, |m(tol/100) - m(tol)|.
    DOP853's global error scales ~ tol (tol^(8/9) for per-step control): the tol/10 run keeps
    ~13 % of the base error and the tol/100 run ~2 %, so the two estimates agree to within
    [0.85, 1.15] when the errors have the same sign; [0.6, 1.6] allows for step-sequence
    discreteness. Checked for the amplitude and total-energy metrics of the simple model."""
    sc = load_scenario("didymos-stable").with_overrides(
        {**SHORT, "integrator.rtol": 1e-9, "integrator.atol": 1e-9})
    res = run_compare(sc, tmp_path / "n", mcap=False, rrd=False, figures=False)
    thr = M.load_thresholds()
    models = {"simple": "simple", "hifi": "hifi"}
    dur = res.metrics["duration_s"]
    b10 = B.compute_budget(sc, res.results, models, thr, dur, tighten=10.0)
    b100 = B.compute_budget(sc, res.results, models, thr, dur, tighten=100.0)
    for name in ("theta3_amplitude", "total_energy_trend"):
        u10 = b10["checks"][name]["numerical_uncertainty_by_model"]["simple"]
        u100 = b100["checks"][name]["numerical_uncertainty_by_model"]["simple"]
        assert u100 > 0
        assert 0.6 <= u10 / u100 <= 1.6, (name, u10, u100)


def test_truncation_uncertainty_shrinks_with_order(tmp_path):
    """hifi at order 2 -> 4 vs 4 -> 6: the neglected terms of a convergent series (R_A/r = 0.33,
    note §D.5) must shrink: the 2->4 change of the libration amplitude exceeds the 4->6 change."""
    out = {}
    for N in (2, 4):
        sc = load_scenario("didymos-stable").with_overrides({**SHORT, "hifi.order": N})
        res = run_compare(sc, tmp_path / f"o{N}", mcap=False, rrd=False, figures=False, budget=True)
        out[N] = {c["name"]: c["truncation_uncertainty"] for c in res.verdict["checks"]}
    assert out[2]["theta3_amplitude"] > out[4]["theta3_amplitude"] > 0


def test_sphere_limit_difference_not_resolved(tmp_path):
    """Spherical primary, order 2: both models integrate the same equations (note §D.3); their
    difference is integration noise and must not be reported as resolved."""
    sc = load_scenario("didymos-stable").with_overrides(
        {**SHORT, "primary.shape": "sphere", "primary.radius_m": 390.0, "hifi.order": 2})
    res = run_compare(sc, tmp_path / "s", mcap=False, rrd=False, figures=False, budget=True)
    for c in res.verdict["checks"]:
        assert c["resolved"] is False, c["name"]


def test_without_budget_fields_are_null_and_stated(tmp_path):
    sc = load_scenario("didymos-stable").with_overrides({**SHORT, "run.days": 1.0, "hifi.order": 2})
    res = run_compare(sc, tmp_path / "x", mcap=False, rrd=False, figures=False)
    v = res.verdict
    assert v["budget"]["computed"] is False and "--budget" in v["budget"]["note"]
    for c in v["checks"]:
        assert c["numerical_uncertainty"] is None and c["truncation_uncertainty"] is None and c["resolved"] is None
        assert c["result"] in ("pass", "fail", "not assessed")
    assert "not computed" in (tmp_path / "x" / "report.md").read_text()


def test_annotate_resolution_rule():
    """Hand-made budget: resolved iff |difference| > 3 sqrt(u_num^2 + u_trunc^2)."""
    ver = {"checks": [{"name": "a", "simple": 1.0, "hifi": 1.5, "passed": True},
                      {"name": "b", "simple": 1.0, "hifi": 1.5, "passed": False}]}
    bud = {"method": "m", "checks": {
        "a": {"numerical_uncertainty": 0.09, "truncation_uncertainty": 0.12, "combined_uncertainty": 0.15,
              "resolved": 0.5 > 3 * 0.15},
        "b": {"numerical_uncertainty": 0.1, "truncation_uncertainty": 0.15,
              "combined_uncertainty": math.hypot(0.1, 0.15), "resolved": 0.5 > 3 * math.hypot(0.1, 0.15)}}}
    B.annotate_verdict(ver, bud, ("simple", "hifi"))
    a, b = ver["checks"]
    assert a["resolved"] is True and b["resolved"] is False
    assert a["difference"] == 0.5 and a["result"] == "pass" and b["result"] == "fail"


def test_cli_budget(tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["compare", "didymos-stable", "--days", "1", "--order", "2", "--budget", "--no-mcap", "--no-rrd",
                 "--quiet", "--set", "run.output_cadence_s=3600", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "u_num" in printed and "resolved" in printed
    rep = json.loads((out / "report.json").read_text())
    assert rep["budget"]["computed"] and len(rep["budget"]["runs"]) == 3
    assert all(np.isfinite(c["numerical_uncertainty"]) for c in rep["verdict"]["checks"])
