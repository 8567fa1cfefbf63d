"""Run driver and CLI (fidelity.run, fidelity.cli): output contract, bit-identical resume,
failure handling and exit codes. Runs are a few simulated days (numba compile time counts)."""

import io
import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from fidelity.cli import main
from fidelity.config import load_scenario
from fidelity.output import COLUMNS, read_parquet
from fidelity.run import ProgressBar, RunStopped, resume_run, run_scenario, sample_times

# 2 days at a 1 h cadence in chunks of 8 samples: 49 samples, 7 chunks
SHORT = {"run.days": 2.0, "run.output_cadence_s": 3600.0, "run.chunk_samples": 8}


def short_scenario(**extra):
    return load_scenario("didymos-stable").with_overrides({**SHORT, **extra})


SUMMARY_KEYS = {"status", "stop_reason", "integrator_status", "model", "scenario", "resolved", "run",
                "counters", "conservation", "final", "provenance", "files"}


def test_sample_grid():
    t = sample_times(10.0, 3.0)
    assert t.tolist() == [0.0, 3.0, 6.0, 9.0, 10.0]
    t2 = sample_times(7200.0, 3600.0)
    assert t2.tolist() == [0.0, 3600.0, 7200.0]


def test_cli_run_output_contract(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", "didymos-stable", "--days", "2", "--set", "run.output_cadence_s=3600",
               "--set", "run.chunk_samples=8", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr()
    assert "completed" in printed.out and "timeseries.parquet" in printed.out and "libration" in printed.out
    assert "yr" in printed.err  # progress bar on stderr
    tb = pq.read_table(out / "timeseries.parquet")
    assert tuple(tb.column_names) == COLUMNS
    assert all(str(tb.schema.field(c).type) == "double" for c in COLUMNS)
    assert tb.schema.field("separation_m").metadata[b"unit"] == b"m"
    d = read_parquet(out / "timeseries.parquet")
    t = d["t_s"]
    assert t.size == 49 and t[0] == 0.0 and t[-1] == 2 * 86400.0
    assert np.all(np.diff(t) == 3600.0)  # monotonic, on the requested grid (dense output, not steps)
    # SI sanity: ~1.2 km separation, ~0.17 m/s speed, unit quaternions, radians
    assert np.all((d["separation_m"] > 1100) & (d["separation_m"] < 1300))
    speed = np.sqrt(d["vx_m_s"] ** 2 + d["vy_m_s"] ** 2 + d["vz_m_s"] ** 2)
    assert np.all((speed > 0.15) & (speed < 0.2))
    for b in "AB":
        q = np.column_stack([d[f"q{b}_{c}"] for c in "wxyz"])
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.all(np.abs(d["libration_rad"]) < math.pi)
    assert np.all(d["energy_orbit_J"] < 0)  # bound orbit (the total is > 0: the primary spins fast)
    # energy columns are consistent with their definitions (DESIGN.md Output contract)
    assert np.allclose(d["energy_free_J"], d["energy_orbit_J"] + d["energy_secondary_J"], rtol=1e-14)
    assert np.allclose(d["energy_total_J"], d["energy_free_J"] + d["energy_primary_J"], rtol=1e-14)
    s = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s)
    assert s["status"] == "completed" and s["integrator_status"] == 0
    res = s["resolved"]
    assert res["secondary"]["semiaxes_m"] == pytest.approx([95.587, 79.656, 72.414], rel=1e-5)
    assert res["primary"]["density_kg_m3"] == 2200.0 and res["tides"]["qk_secondary"] == 2.5e4
    assert res["integrator"]["rtol"] == 3e-13   # the scenario file's value
    assert res["impact"]["dv_magnitude_m_s"] == pytest.approx(1.892e-3, abs=0.5e-6)
    assert s["run"]["n_samples"] == 49 and s["run"]["wall_time_s"] > 0
    assert s["counters"]["naccept"] > 0
    c = s["conservation"]
    assert c["dissipation_on"] is True
    # H is conserved by the tidal and NPA torques (note §B.4, §C.4): integration error only.
    # 1e-11 over 2 days at rtol 1e-12 (measured ~4e-14)
    assert c["max_rel_H_error"] < 1e-11
    # tidal bookkeeping: the energy change equals the tidal work up to NPA work and quadrature
    tb_ = c["tidal_bookkeeping"]
    assert tb_["tidal_work_J"] < 0 and tb_["energy_change_J"] < 0
    assert tb_["energy_change_J"] == pytest.approx(tb_["tidal_work_J"], rel=0.02)
    assert s["provenance"]["version"]
    # the parts (several chunks per part file, fidelity.run.PART_ROWS) hold exactly the 49 samples
    parts = sorted((out / "parts").glob("part-*.parquet"))
    assert parts and sum(read_parquet(p)["t_s"].size for p in parts) == 49
    assert (out / "envelope.parquet").is_file() and s["files"]["envelope"] == str(out / "envelope.parquet")


def test_conservative_run_conserves(tmp_path):
    # no dissipation: energy and H are integration errors. The note's CI proxy is <= 1e-9 of the
    # orbit + secondary energy per year (note §G); prorated to these 2 days: 5.5e-12 (measured 3e-12).
    # Normalise by |E_free| and the orbital angular momentum: the totals are dominated (x125, x25) by
    # the primary's spin, which would hide an error of the quantities that matter.
    r = run_scenario(short_scenario(**{"dissipation.tides": False, "dissipation.npa": False}))
    c = r.summary["conservation"]
    assert r.ok and c["dissipation_on"] is False and "tidal_bookkeeping" not in c
    tb = r.table
    E = tb["energy_total_J"]
    assert np.max(np.abs(E - E[0])) / abs(tb["energy_free_J"][0]) < 1e-9 * 2.0 / 365.25
    H = np.column_stack([tb["Hx"], tb["Hy"], tb["Hz"]])
    y0 = r.setup.y0
    H_orb = r.setup.system.reduced_mass * np.linalg.norm(np.cross(y0[0:3], y0[3:6]))
    assert np.max(np.linalg.norm(H - H[0], axis=1)) / H_orb < 1e-9 * 2.0 / 365.25   # measured 1.6e-12
    # the summary reports the same errors, relative to the totals and to E_free / H_orb
    assert c["max_rel_energy_error"] == np.max(np.abs(E - E[0])) / abs(E[0])
    assert c["max_energy_error_over_free"] == np.max(np.abs(E - E[0])) / abs(tb["energy_free_J"][0])
    assert c["max_H_error_over_orbital"] == pytest.approx(np.max(np.linalg.norm(H - H[0], axis=1)) / H_orb, rel=1e-12)


def test_resume_is_bit_identical(tmp_path):
    sc = short_scenario()
    full = run_scenario(sc, out_dir=tmp_path / "full")

    class Boom(Exception):
        pass

    def stop_after_3(info):
        if info.index == 2:
            raise Boom("test hook")

    with pytest.raises(Boom):
        run_scenario(sc, out_dir=tmp_path / "cut", callback=stop_after_3)
    ck = json.loads((tmp_path / "cut" / "checkpoint.json").read_text())
    assert ck["next_chunk"] == 3 and ck["status"] == "running"
    partial = read_parquet(tmp_path / "cut" / "timeseries.parquet")
    assert partial["t_s"].size == 24  # samples so far are kept and consolidated
    res = resume_run(tmp_path / "cut")
    assert res.ok
    a, b = full.table, read_parquet(tmp_path / "cut" / "timeseries.parquet")
    for c in COLUMNS:
        assert np.array_equal(a[c], b[c]), c
        assert np.array_equal(a[c], res.table[c]), c
    assert res.summary["counters"] == full.summary["counters"]
    # resuming a finished run integrates nothing more and reproduces the same table
    again = resume_run(tmp_path / "cut")
    assert np.array_equal(again.table["energy_total_J"], a["energy_total_J"])


def test_resume_via_cli_after_runstopped(tmp_path):
    sc = short_scenario()

    def stop(info):
        if info.index == 0:
            raise RunStopped("after one chunk")

    r = run_scenario(sc, out_dir=tmp_path / "d", callback=stop)
    assert r.status == "stopped" and r.table["t_s"].size == 8
    assert main(["run", "--resume", str(tmp_path / "d"), "--quiet"]) == 0
    s = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert s["status"] == "completed" and s["run"]["n_samples"] == 49


def test_keyboard_interrupt_keeps_samples(tmp_path):
    def ctrl_c(info):
        if info.index == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_scenario(short_scenario(), out_dir=tmp_path / "k", callback=ctrl_c)
    s = json.loads((tmp_path / "k" / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["run"]["n_samples"] == 16


def test_collision_fails_keeps_samples_exit_3(tmp_path, capsys):
    # 600 m separation (contact at R_A + a = 485.6 m) with an inward 0.25 m/s kick: the secondary
    # hits the primary after ~ (600 - 486)/0.25 = 460 s; 60 s cadence, 3 samples per chunk
    out = tmp_path / "crash"
    rc = main(["run", "didymos-stable", "--days", "1", "--out", str(out), "--quiet",
               "--set", "run.separation_m=600", "--set", "initial_state.v_m_s=[-0.25, 0.05, 0.0]",
               "--set", "run.output_cadence_s=60", "--set", "run.chunk_samples=3"])
    assert rc == 3
    err = capsys.readouterr().err
    assert "collision" in err and "Traceback" not in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["integrator_status"] == 10 and "collision" in s["stop_reason"]
    d = read_parquet(out / "timeseries.parquet")
    n = d["t_s"].size
    assert 4 <= n <= 12  # several chunks were written before the collision at ~460 s
    # every sample before contact is kept and none past it (the integrator drops dense samples of
    # the guard-triggering step that already fail the guard): all lie outside R_A + a = 485.587 m,
    # and the last is within one 60-s cadence of motion (at its own speed |V|) of contact
    assert np.all(d["separation_m"] > 485.587)
    speed = np.sqrt(d["vx_m_s"][-1] ** 2 + d["vy_m_s"][-1] ** 2 + d["vz_m_s"][-1] ** 2)
    assert d["separation_m"][-1] < 485.587 + speed * 60.0
    assert d["t_s"][-1] < 600.0
    assert s["run"]["n_samples"] == n


def test_set_override_and_errors(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["run", "didymos-stable", "--days", "0.5", "--quiet", "--out", str(out),
               "--set", "impact.beta=1", "--set", "run.output_cadence_s=7200"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario"]["inputs"]["impact"]["beta"] == 1.0
    assert s["run"]["n_samples"] == 7
    # beta = 1: dv = M_imp u / M_B, |dv| = 536 * 6143 / M_B
    assert s["resolved"]["impact"]["dv_magnitude_m_s"] == pytest.approx(536 * 6143 / 5.08104e9, rel=1e-5)
    capsys.readouterr()
    rc = main(["run", "didymos-stable", "--days", "1", "--set", "impact.bta=3"])
    err = capsys.readouterr().err
    assert rc == 2 and "impact.bta" in err and "beta" in err and "Traceback" not in err
    assert main(["run", "no-such-scenario", "--days", "1"]) == 2
    assert main(["run", "didymos-stable", "--days", "1", "--model", "nosuch"]) == 2
    assert main(["run", "didymos-stable", "--days", "1", "--set", "integrator.rtol=1e-17"]) == 2
    assert "impossible tolerance" in capsys.readouterr().err
    with pytest.raises(SystemExit) as ei:  # argparse: --years and --days are exclusive
        main(["run", "didymos-stable", "--days", "1", "--years", "1"])
    assert ei.value.code == 2


def test_scenarios_command_lists_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("didymos-stable", "didymos-unstable", "didymos-equilibrium"):
        assert name in out
    line = next(ln for ln in out.splitlines() if ln.startswith("didymos-unstable "))
    assert "1.4" in line and "1.3" in line


def test_missing_contributors_are_ignored(monkeypatch, capsys):
    import fidelity.cli as cli

    monkeypatch.setattr(cli, "_IN_TREE", (("no_such_module_xyz.cli", "register"),))
    parser = cli.build_parser()  # must not raise
    assert {"run", "scenarios"} <= set(parser._subparsers._group_actions[0].choices)


def test_progress_bar_non_tty_lines():
    buf = io.StringIO()  # not a TTY: one line per interval, plus the final one
    bar = ProgressBar(stream=buf, interval=3600.0)
    for k in range(1, 11):
        bar(k * 1e6, 1e7)
    bar.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2  # first update, then the final 100 % line; no \r stream
    assert "100.0%" in lines[-1] and "\r" not in buf.getvalue() and "yr" in lines[0]
