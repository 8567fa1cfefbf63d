"""Fault injection (issue 10): every fault a clear message with its documented exit code, and a
resume that cannot change the answer.

Runs are short (the simple model, 2 simulated days at a 1-h cadence in chunks of 8 samples: 49
samples, 7 chunks). In-process runs write parts of two chunks (``fidelity.run.PART_ROWS`` = 16, the
autouse fixture ``two_chunks_per_part``), so every check runs on the multi-chunk part layout: parts
``part-000000`` (chunks 0-1), ``part-000002`` (2-3), ``part-000004`` (4-5), ``part-000006`` (6).
Subprocess runs keep the default PART_ROWS (one part for the whole short run), so a resume there
also changes the layout, which must not change a sample. Exit codes are checked through the real command line in a subprocess where the
process boundary matters (signals, disk full, corrupt files), otherwise through ``fidelity.cli.main``.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fidelity import integrity
from fidelity.cli import main
from fidelity.config import MAX_RTOL, load_scenario
from fidelity.output import COLUMNS, read_parquet
from fidelity.run import RunStopped, resume_run, run_scenario

SHORT = {"run.days": 2.0, "run.output_cadence_s": 3600.0, "run.chunk_samples": 8}
SHORT_ARGS = ["--days", "2", "--set", "run.output_cadence_s=3600", "--set", "run.chunk_samples=8"]
ROOT = Path(__file__).resolve().parent.parent


def short(**extra):
    return load_scenario("didymos-stable").with_overrides({**SHORT, **extra})


def cli(*args, cwd=None, timeout=300, env=None):
    """``fidelity ARGS`` in a fresh interpreter: (returncode, stdout, stderr)."""
    e = dict(os.environ, **(env or {}))
    p = subprocess.run([sys.executable, "-m", "fidelity.cli", *map(str, args)], capture_output=True, text=True,
                       cwd=cwd or ROOT, timeout=timeout, env=e)
    return p.returncode, p.stdout, p.stderr


def stop_after(k):
    def cb(info):
        if info.index == k - 1:
            raise RunStopped(f"after {k} chunks")
    return cb


def snapshot(d: Path) -> dict:
    """Every file under d with its bytes (what 'changes nothing on disk' is checked against)."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def assert_tables_equal(a, b):
    for c in COLUMNS:
        assert np.array_equal(a[c], b[c]), c


@pytest.fixture(autouse=True)
def two_chunks_per_part(monkeypatch):
    import fidelity.run as fr

    monkeypatch.setattr(fr, "PART_ROWS", 16)     # 2 chunks of 8 samples per part file


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the short scenario: the bit-identical target of every resume (module
    scope: written with the default PART_ROWS, i.e. one part)."""
    d = tmp_path_factory.mktemp("ref") / "run"
    return run_scenario(short(), out_dir=d).table


@pytest.fixture
def stopped(tmp_path):
    """A run stopped after 5 of its 7 chunks (checkpoint next_chunk = 5): parts part-000000 (chunks
    0-1), part-000002 (2-3) and part-000004 (chunk 4, written when the run stopped)."""
    d = tmp_path / "run"
    r = run_scenario(short(), out_dir=d, callback=stop_after(5))
    assert r.status == "stopped"
    assert [p.name for p in sorted((d / "parts").glob("part-*.parquet"))] == \
        ["part-000000.parquet", "part-000002.parquet", "part-000004.parquet"]
    return d


def write_obj(path: Path, V, F):
    path.write_text("".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in V)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F))
    return path


def ellipsoid_obj(path: Path, scale: float = 1.0):
    from polyhedra.shapes import ellipsoid_mesh

    m = ellipsoid_mesh(400.0, 390.0, 380.0, 2)
    return write_obj(path, np.asarray(m.vertices) * scale, np.asarray(m.faces))


def mesh_scenario(tmp_path: Path, mesh: Path, **extra) -> Path:
    sc = tmp_path / "mesh.toml"
    lines = ['name = "mesh-test"', "[primary]", 'shape = "polyhedron"', f'mesh = "{mesh.name}"',
             "[secondary]", 'shape = "ellipsoid"', "axis_ratios = [1.2, 1.1]", "mean_radius_m = 82.0",
             "[run]", "days = 2.0", "output_cadence_s = 3600.0", "chunk_samples = 8"]
    sc.write_text("\n".join(lines) + "\n")
    return sc


# ------------------------------------------------------------------------------------- item 1


def test_resume_refuses_changed_or_missing_mesh(tmp_path, capsys):
    mesh = ellipsoid_obj(tmp_path / "prim.obj")
    sc_file = mesh_scenario(tmp_path, mesh)
    d = tmp_path / "run"
    r = run_scenario(load_scenario(sc_file), out_dir=d, callback=stop_after(2))
    meta = json.loads((d / "run.json").read_text())
    rec = meta["inputs"]["primary.mesh"]
    assert rec["resolved"] == str(mesh.resolve()) and rec["sha256"] == integrity.file_sha256(mesh)
    assert meta["inputs"]["scenario_file"]["provenance_only"]
    assert r.status == "stopped"
    before = snapshot(d)
    # the same file name, other content (a 1 % larger body): refused, nothing changed
    ellipsoid_obj(mesh, scale=1.01)
    assert main(["run", "--resume", str(d), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "primary.mesh" in err and "changed since the run started" in err and "Traceback" not in err
    assert snapshot(d) == before
    mesh.unlink()
    assert main(["run", "--resume", str(d), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no longer exists" in err or "mesh file not found" in err
    assert snapshot(d) == before


def test_default_mesh_is_pinned_on_resume(tmp_path, monkeypatch, reference):
    """Issue 10 item 1: a run that started with the generated default primary (no radar file found)
    resumes with the generated primary even where the radar file is found, bit-identically."""
    from polyhedra import shapes

    sc = short()
    monkeypatch.setattr(shapes, "radar_primary_path", lambda: None)
    monkeypatch.chdir(tmp_path)                              # a fresh cache key of the default shape
    full = run_scenario(sc, out_dir=tmp_path / "full")
    cut = tmp_path / "cut"
    run_scenario(sc, out_dir=cut, callback=stop_after(2))
    rec = json.loads((cut / "run.json").read_text())["inputs"]["primary.mesh"]
    assert rec["resolved"] == integrity.GENERATED_DEFAULT
    monkeypatch.undo()                                       # the radar shape is found again ...
    other = tmp_path / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)                                 # ... from another folder
    res = resume_run(cut)
    assert res.ok
    assert_tables_equal(res.table, full.table)
    assert res.summary["resolved"]["primary_shape_source"].startswith("didymos_like_primary")
    # and it is a different body from the radar run (so the test can fail): masses differ
    if shapes.radar_primary_path() is not None:
        assert not np.array_equal(full.table["energy_total_J"], reference["energy_total_J"])


# ------------------------------------------------------------------------------------- item 2


def test_missing_part_refused_before_integrating_then_repair(stopped, reference):
    (stopped / "parts" / "part-000002.parquet").unlink()
    before = snapshot(stopped)
    rc, out, err = cli("run", "--resume", stopped, "--quiet")
    assert rc == 2, err
    assert "part-000002.parquet is missing" in err and "--repair" in err and "Traceback" not in err
    assert snapshot(stopped) == before                      # nothing integrated, nothing consolidated
    rc, out, err = cli("run", "--resume", stopped, "--repair", "--quiet")
    assert rc == 0, err
    assert "repair" in err and len(list((stopped / "discarded").glob("*/part-000004.parquet"))) == 1
    assert_tables_equal(read_parquet(stopped / "timeseries.parquet"), reference)


@pytest.mark.parametrize("fault", ["truncate", "flip-byte", "swap"])
def test_bad_part_named_before_integrating(stopped, fault, capsys):
    p = stopped / "parts" / "part-000002.parquet"
    b = p.read_bytes()
    if fault == "truncate":
        p.write_bytes(b[: len(b) // 2])
        want = "truncated"
    elif fault == "flip-byte":
        k = len(b) // 2
        p.write_bytes(b[:k] + bytes([b[k] ^ 0xFF]) + b[k + 1:])
        want = "altered"
    else:  # a valid part file of other chunks (as many rows) in its place: size or checksum differs
        p.write_bytes((stopped / "parts" / "part-000000.parquet").read_bytes())
        want = "altered"
    before = snapshot(stopped)
    assert main(["run", "--resume", str(stopped), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "part-000002.parquet" in err and want in err and "--repair" in err
    assert snapshot(stopped) == before


def test_part_lost_during_run_detected_before_consolidating(tmp_path):
    d = tmp_path / "run"

    def lose_part(info):
        if info.index == 3:                 # part-000002 (chunks 2-3) was just written
            (d / "parts" / "part-000000.parquet").unlink()

    with pytest.raises(integrity.PartError, match="part-000000.parquet is missing"):
        run_scenario(short(), out_dir=d, callback=lose_part)
    assert not (d / "timeseries.parquet").exists()           # no consolidated file with a gap


def test_manifest_tiles_the_chunks(tmp_path, reference):
    """Each manifest entry records its chunk range, rows, times and the state after its last chunk;
    together they tile [0, n_chunks) and hold exactly the run's samples."""
    d = tmp_path / "run"
    run_scenario(short(), out_dir=d)
    entries = integrity.verify_parts(d, 7)
    assert [(e["first_chunk"], e["last_chunk"], e["rows"]) for e in entries] == \
        [(0, 1, 16), (2, 3, 16), (4, 5, 16), (6, 6, 1)]
    t = reference["t_s"]
    assert [float.fromhex(e["t_first_s"]) for e in entries] == [t[0], t[16], t[32], t[48]]
    assert [float.fromhex(e["t_last_s"]) for e in entries] == [t[15], t[31], t[47], t[48]]
    ck = json.loads((d / "checkpoint.json").read_text())
    assert entries[-1]["state"] == ck["state"]              # the final state is the last part's


def test_gap_in_the_parts_refused_then_repair(stopped, reference):
    """A part and its manifest entry both gone: chunks 2-3 are held by no part."""
    (stopped / "parts" / "part-000002.parquet").unlink()
    (stopped / "parts" / "part-000002.json").unlink()
    before = snapshot(stopped)
    rc, out, err = cli("run", "--resume", stopped, "--quiet")
    assert rc == 2, err
    assert "part-000002.parquet is missing" in err and "chunks 2..3" in err and "gap" in err and "--repair" in err
    assert snapshot(stopped) == before
    rc, out, err = cli("run", "--resume", stopped, "--repair", "--quiet")
    assert rc == 0, err
    assert len(list((stopped / "discarded").glob("*/part-000004.parquet"))) == 1
    assert_tables_equal(read_parquet(stopped / "timeseries.parquet"), reference)


def test_part_after_the_checkpoint_is_replaced(stopped, reference):
    """A run killed between a part (and its manifest entry) and the checkpoint: the part starts at
    the checkpoint's next chunk, is not part of the run, and the resume writes those chunks again."""
    src = stopped / "parts"
    (src / "part-000005.parquet").write_bytes(b"not a part of this run")
    side = json.loads((src / "part-000004.json").read_text())
    side.update(index=5, first_chunk=5, last_chunk=6, file="part-000005.parquet")
    (src / "part-000005.json").write_text(json.dumps(side))
    assert main(["run", "--resume", str(stopped), "--quiet"]) == 0
    assert_tables_equal(read_parquet(stopped / "timeseries.parquet"), reference)
    assert [(e["first_chunk"], e["last_chunk"]) for e in integrity.verify_parts(stopped, 7)] == \
        [(0, 1), (2, 3), (4, 4), (5, 6)]


def test_overlapping_parts_refused(stopped, capsys):
    """A stray part starting inside another part's chunk range (two parts would hold chunk 3)."""
    src = stopped / "parts"
    import shutil

    shutil.copy(src / "part-000002.parquet", src / "part-000003.parquet")
    side = json.loads((src / "part-000002.json").read_text())
    side.update(index=3, first_chunk=3, last_chunk=3, file="part-000003.parquet")
    (src / "part-000003.json").write_text(json.dumps(side))
    before = snapshot(stopped)
    assert main(["run", "--resume", str(stopped), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "part-000003 overlaps part-000002.parquet" in err and "--repair" in err
    assert snapshot(stopped) == before


# ------------------------------------------------------------------------------------- item 3

_CORRUPT = {
    "truncated": lambda b: b[: len(b) // 3],
    "binary": lambda b: bytes(range(256)) * 4,
    "empty": lambda b: b"",
    "bad-hex": lambda b: b.replace(b'"0x', b'"0xZZ', 1),
    "bad-hex-state": None,
    "short-state": None,
    "nan-state": None,
    "other-run": None,
}


@pytest.mark.parametrize("kind", list(_CORRUPT))
def test_corrupt_checkpoint_is_exit_2_and_changes_nothing(stopped, kind):
    p = stopped / "checkpoint.json"
    b = p.read_bytes()
    if _CORRUPT[kind] is not None:
        p.write_bytes(_CORRUPT[kind](b))
    else:
        ck = json.loads(b)
        if kind == "bad-hex-state":
            ck["state"]["y"]["array"][0] = "0xZZ.8p+10"
        elif kind == "short-state":
            ck["state"]["y"]["array"] = ck["state"]["y"]["array"][:7]
            ck["state"]["y"]["shape"] = [7]
        elif kind == "nan-state":
            ck["state"]["y"]["array"][3] = float("nan").hex()
        else:
            ck["fingerprint"] = "0" * 64
        p.write_text(json.dumps(ck))
    before = snapshot(stopped)
    rc, out, err = cli("run", "--resume", stopped, "--quiet")
    assert rc == 2, err
    assert "checkpoint" in err and "Traceback" not in err and "Nothing was changed" in err
    if kind == "nan-state":
        assert "NaN" in err
    assert snapshot(stopped) == before                      # in particular summary.json is untouched


def test_corrupt_checkpoint_repaired_bit_identical(stopped, reference):
    ck = json.loads((stopped / "checkpoint.json").read_text())
    ck["state"]["y"]["array"][0] = float(1.0).hex()         # finite but wrong: differs from part-000004's state
    (stopped / "checkpoint.json").write_text(json.dumps(ck))
    assert main(["run", "--resume", str(stopped), "--quiet"]) == 2
    assert main(["run", "--resume", str(stopped), "--repair", "--quiet"]) == 0
    assert_tables_equal(read_parquet(stopped / "timeseries.parquet"), reference)


def test_corrupt_run_json_is_exit_2(stopped, capsys):
    (stopped / "run.json").write_bytes(b"\x00\x01garbage")
    before = snapshot(stopped)
    assert main(["run", "--resume", str(stopped), "--quiet"]) == 2
    assert "run.json is unreadable" in capsys.readouterr().err
    assert snapshot(stopped) == before


# ------------------------------------------------------------------------------------- item 4


@pytest.mark.parametrize("setting", ["integrator.rtol=1", "integrator.rtol=0.5", "integrator.atol=1e3",
                                     "integrator.atol=1e-17"])
def test_tolerances_bounded(setting, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "didymos-stable", "--days", "1", "--set", setting, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert setting.split("=")[0] in err and ("too loose" in err or "impossible" in err)
    assert not out.exists()                                  # refused before any file was written
    # the bound itself is accepted
    load_scenario("didymos-stable").with_overrides({setting.split("=")[0]: MAX_RTOL})


def _flyby(b_m: float):
    """A fast flyby (50 m/s, ~100x the escape speed) with impact parameter b past the primary:
    nearly a straight line, so the integrator takes steps far longer than the ~15 s spent inside
    contact (R_A + a_B = 485.587 m). Closest approach ~ b at t ~ 400 s."""
    return load_scenario("didymos-stable").with_overrides({
        "run.days": 1.0, "primary.shape": "sphere", "primary.radius_m": 390.0, "impact.beta": None,
        "initial_state.r_m": [-20000.0, b_m, 0.0], "initial_state.v_m_s": [50.0, 0.0, 0.0]})


@pytest.mark.parametrize("tol", [1e-12, 1e-9, 1e-6])
def test_collision_guard_does_not_depend_on_tolerance(tol):
    """A grazing flyby (b = 480 m < 485.587 m) collides at every allowed tolerance, a near miss
    (b = 490 m) at none. At 1e-6 the step that passes closest approach starts and ends outside
    contact, so only the guard inside the step (minimum of |R| on the dense interpolant) sees it."""
    from fidelity.setup import build_setup
    from mutual_potential.integrate import initial_state, integrate_chunk

    ts = np.arange(0.0, 3000.0, 600.0)
    for b, hit in ((480.0, True), (490.0, False)):
        setup, m = build_setup(_flyby(b), "simple")
        r_c = setup.system.primary.max_extent + setup.system.secondary.max_extent
        res = integrate_chunk(m, initial_state(m, setup.y0, 0.0, rtol=tol, atol=tol), ts, rtol=tol, atol=tol)
        assert (res.status == 10) == hit, (b, tol, res.message)
        assert np.all(np.linalg.norm(res.Y[:, :3], axis=1) > r_c)  # no sample inside contact
        if hit:
            # straight-line contact time (b=480: x = -sqrt(485.587^2 - 480^2) = -73.5 m, t = (20000 - 73.5)/50
            # = 398.5 s); the stop is reported at the end of the detecting step, at most one step later
            assert 398.0 < float(res.message.split("t = ")[1].split()[0]) < 600.0


def test_collision_inside_a_step_via_cli_exit_3(tmp_path, capsys):
    out = tmp_path / "fly"
    rc = main(["run", "didymos-stable", "--days", "1", "--out", str(out), "--quiet",
               "--set", "primary.shape=sphere", "--set", "primary.radius_m=390", "--set", "impact.beta=none",
               "--set", "initial_state.r_m=[-20000.0, 480.0, 0.0]", "--set", "initial_state.v_m_s=[50.0, 0.0, 0.0]",
               "--set", "integrator.rtol=1e-6", "--set", "integrator.atol=1e-6"])
    assert rc == 3
    assert "collision" in capsys.readouterr().err
    d = read_parquet(out / "timeseries.parquet")
    assert d["t_s"].tolist() == [0.0] and np.all(d["separation_m"] > 485.587)


# ------------------------------------------------------------------------------------- item 5


def _os_case(kind, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    base = ["run", "didymos-stable", "--days", "0.1", "--quiet"]
    if kind == "out-proc":
        if not Path("/proc").is_dir():
            pytest.skip("no /proc")
        return base + ["--out", "/proc/fidelity-x"], "out", "cannot write"
    if kind == "out-under-file":
        return base + ["--out", str(f / "sub")], "out", "is a file"
    if kind == "out-is-file":
        return base + ["--out", str(f)], "out", "not a directory"
    if kind == "mcap-dir":
        return base + ["--mcap", str(tmp_path)], "mcap", "is a directory"
    if kind == "mcap-eq-rrd":
        return base + ["--mcap", str(tmp_path / "r.x"), "--rrd", str(tmp_path / "r.x")], "rrd", "same file"
    if kind == "mcap-under-file":
        return base + ["--mcap", str(f / "r.mcap")], "mcap", "is a file"
    if kind == "non-utf8":
        s = tmp_path / "latin1.toml"
        s.write_bytes('description = "Dimorphos \u00e9t\u00e9"\n'.encode("latin-1"))
        return ["run", str(s), "--quiet"], "scenario", "not a UTF-8"
    if kind == "scenario-is-dir":
        d = tmp_path / "dir.toml"
        d.mkdir()
        return ["run", str(d), "--quiet"], "scenario", "cannot read"
    if kind == "junit-proc":
        return ["check", "--junit", "/proc/fidelity-x/j.xml", "--quiet"], "junit", "directory of"
    if kind == "junit-dir":
        return ["check", "--junit", str(tmp_path), "--quiet"], "junit", "is a directory"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["out-proc", "out-under-file", "out-is-file", "mcap-dir", "mcap-eq-rrd",
                                  "mcap-under-file", "non-utf8", "scenario-is-dir", "junit-proc", "junit-dir"])
def test_os_errors_are_exit_2_before_any_work(kind, tmp_path, capsys):
    argv, field, words = _os_case(kind, tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    t0 = time.monotonic()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert field in err and words in err and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing created (no recording, no run)
    if kind.startswith("junit"):
        assert time.monotonic() - t0 < 10.0                  # refused before the checks ran (they take minutes)


def test_mcap_equal_rrd_through_symlink(tmp_path, capsys):
    (tmp_path / "real.mcap").write_bytes(b"")
    os.symlink(tmp_path / "real.mcap", tmp_path / "link.rrd")
    assert main(["run", "didymos-stable", "--days", "0.1", "--quiet", "--mcap", str(tmp_path / "real.mcap"),
                 "--rrd", str(tmp_path / "link.rrd")]) == 2
    assert "same file" in capsys.readouterr().err


def test_output_size_estimated_and_limited(tmp_path, capsys):
    # 0.5 yr at 1 ms: 1.6e10 samples, 5e12 bytes -- refused before any allocation
    t0 = time.monotonic()
    assert main(["run", "didymos-stable", "--years", "0.5", "--set", "run.output_cadence_s=0.001", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "GB" in err and "--max-output-gb" in err and "run.output_cadence_s" in err
    assert time.monotonic() - t0 < 10.0
    # the limit is the user's: 0.2 d at 10 s = 1729 samples = 0.57 MB
    args = ["run", "didymos-stable", "--days", "0.2", "--set", "run.output_cadence_s=10", "--quiet"]
    assert main(args + ["--max-output-gb", "0.0005"]) == 2
    assert "above the limit of 0.0005 GB" in capsys.readouterr().err
    assert main(args + ["--max-output-gb", "0.001", "--out", str(tmp_path / "ok")]) == 0
    assert read_parquet(tmp_path / "ok" / "timeseries.parquet")["t_s"].size == 1729


_ENOSPC_WRAPPER = r"""
import errno, os, sys
import fidelity.output as o, fidelity.run as r
from fidelity.cli import main
r.PART_ROWS = 16   # parts of 2 chunks, as in-process here
n = {"left": int(os.environ["FAIL_AFTER"])}
real = o.write_parquet_atomic
def full(path, table, **options):
    if n["left"] <= 0:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    n["left"] -= 1
    return real(path, table, **options)
o.write_parquet_atomic = r.write_parquet_atomic = full
sys.exit(main(sys.argv[1:]))
"""


def test_disk_full_exit_3_parts_valid_then_resume(tmp_path, reference):
    """ENOSPC from the part writer after 3 parts (chunks 0-5; the disk stays full, so writing the
    buffered last chunk at the end fails too, and timeseries.parquet is not finished)."""
    d = tmp_path / "run"
    w = tmp_path / "enospc.py"
    w.write_text(_ENOSPC_WRAPPER)
    p = subprocess.run([sys.executable, str(w), "run", "didymos-stable", *SHORT_ARGS, "--out", str(d), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT, env=dict(os.environ, FAIL_AFTER="3"), timeout=300)
    assert p.returncode == 3, p.stderr
    assert "disk full" in p.stderr and "3 part(s)" in p.stderr and "valid (verified)" in p.stderr
    assert not (d / "timeseries.parquet").exists()
    assert "--resume" in p.stderr and "Traceback" not in p.stderr
    rc, out, err = cli("run", "--resume", d, "--quiet")
    assert rc == 0, err
    assert_tables_equal(read_parquet(d / "timeseries.parquet"), reference)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="mounting a tmpfs needs root")
def test_disk_full_on_a_real_small_filesystem(tmp_path):
    """A real 2 MB tmpfs, 1.6 MB of it taken by a filler file: the run (parts + timeseries ~ 1.3 MB)
    hits ENOSPC; after the filler is removed --resume completes it."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        (mnt / "filler").write_bytes(b"\0" * 1_600_000)
        d = mnt / "run"
        args = ["run", "didymos-stable", "--days", "5", "--set", "run.output_cadence_s=240",
                "--set", "run.chunk_samples=256", "--out", d, "--quiet"]
        rc, out, err = cli(*args)
        assert rc == 3, err
        assert "disk full" in err and "--resume" in err and "Traceback" not in err
        (mnt / "filler").unlink()
        rc, out, err = cli("run", "--resume", d, "--quiet")
        assert rc == 0, err
        assert read_parquet(d / "timeseries.parquet")["t_s"].size == 1801
    finally:
        if subprocess.run(["umount", str(mnt)], capture_output=True).returncode:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True)  # busy: detach lazily


# ------------------------------------------------------------------------------------- item 6


def _start_and_signal(args, d: Path, sig, tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "fidelity.cli", *map(str, args)], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not (d / "checkpoint.json").exists():
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < 120, "no checkpoint after 120 s"
        time.sleep(0.05)
    time.sleep(0.3)
    p.send_signal(sig)
    out, err = p.communicate(timeout=120)
    return p.returncode, out, err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_sighup_like_ctrl_c(sig, tmp_path):
    from mcap.reader import make_reader

    d = tmp_path / "run"
    mcap, rrd = tmp_path / "rec.mcap", tmp_path / "rec.rrd"
    # 20 yr in chunks of 16 samples: 65 000 chunks and 16 parts of fidelity.run.PART_ROWS samples. The
    # first checkpoint is written with the first part (1.25 yr of samples), so the signal, sent 0.3 s
    # after it, arrives mid-run (a 1-yr run fits in one part and wrote its first checkpoint at its end)
    args = ["run", "didymos-stable", "--years", "20", "--set", "run.chunk_samples=16", "--out", d,
            "--mcap", mcap, "--rrd", rrd, "--quiet"]
    rc, out, err = _start_and_signal(args, d, sig, tmp_path)
    assert rc == 130, err
    assert signal.Signals(sig).name in err and "--resume" in err and "Traceback" not in err
    s = json.loads((d / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["run"]["n_samples"] > 0
    assert mcap.is_file() and rrd.is_file()
    assert not Path(str(mcap) + ".partial").exists() and not Path(str(rrd) + ".partial").exists()
    with open(mcap, "rb") as fh:
        assert make_reader(fh).get_summary() is not None    # closed: summary and footer written
    n = s["run"]["n_samples"]
    assert read_parquet(d / "timeseries.parquet")["t_s"].size == n


def test_study_interrupted_exits_130(tmp_path):
    d = tmp_path / "st"
    p = subprocess.Popen([sys.executable, "-m", "fidelity.cli", "study", "qk", "--years", "0.02", "--workers", "1",
                          "--out", str(d), "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    t0 = time.monotonic()
    while not (d.exists() and any(d.rglob("sweep.json"))):   # the sweep has started
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < 120
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=180)
    assert p.returncode == 130, (out, err)


# ------------------------------------------------------------------------------------- item 7


def test_mesh_in_km_warns(tmp_path, capsys):
    mesh = ellipsoid_obj(tmp_path / "km.obj", scale=1e-3)   # 0.4 x 0.39 x 0.38 "m": a mesh in km
    sc = mesh_scenario(tmp_path, mesh)
    assert main(["run", str(sc), "--days", "0.1", "--quiet", "--set", "run.separation_m=1200"]) == 0
    err = capsys.readouterr().err
    assert "mesh in km" in err and "lighter than the secondary" in err


def test_nan_vertex_named(tmp_path, capsys):
    mesh = ellipsoid_obj(tmp_path / "nan.obj")
    lines = mesh.read_text().splitlines()
    lines[4] = "v 1.#QNAN 0.0 0.0"
    mesh.write_text("\n".join(lines) + "\n")
    assert main(["run", str(mesh_scenario(tmp_path, mesh)), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "primary.mesh" in err and "line 5" in err and "NaN" in err


def test_order_with_simple_model_rejected(capsys):
    assert main(["run", "didymos-stable", "--days", "0.1", "--order", "6", "--quiet"]) == 2
    assert "--order" in capsys.readouterr().err


def test_interrupt_before_first_chunk_claims_no_checkpoint(tmp_path, monkeypatch, capsys):
    import fidelity.run as fr

    def ctrl_c(*a, **k):
        raise KeyboardInterrupt
        yield  # pragma: no cover

    monkeypatch.setattr(fr, "iter_chunks", ctrl_c)
    d = tmp_path / "run"
    assert main(["run", "didymos-stable", *SHORT_ARGS, "--out", str(d), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "no samples and no checkpoint" in err and "checkpoint kept" not in err
    assert not (d / "checkpoint.json").exists()
    assert main(["run", "didymos-stable", "--days", "0.1", "--quiet"]) == 130
    assert "nothing was kept" in capsys.readouterr().err


@pytest.mark.parametrize("mask", [0o022, 0o002])
def test_output_files_honour_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        d = tmp_path / "run"
        run_scenario(short(), out_dir=d)
    finally:
        os.umask(old)
    want = 0o666 & ~mask
    files = [d / "timeseries.parquet", d / "summary.json", d / "checkpoint.json", d / "run.json",
             d / "parts" / "part-000000.parquet", d / "parts" / "part-000000.json"]
    for f in files:
        assert (f.stat().st_mode & 0o777) == want, (f, oct(f.stat().st_mode))
