"""Tests of fidelity.record: files are read back with the official readers, never snapshotted.

The synthetic run is a physically consistent two-body configuration: a Kepler ellipse for the
mutual orbit (Kepler's equation solved by Newton iteration), a primary spinning uniformly about
z, and a secondary locked to the synchronous frame plus a sinusoidal libration in yaw. The
"hifi" model differs from "simple" by a slightly larger libration amplitude and semimajor axis,
so cross-model mix-ups are detected.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fidelity import record as R
from fidelity.record import (COLUMN_INFO, McapRecorder, MultiRecorder, RecordError, Recorder,
                             RerunRecorder, quat_wxyz_to_xyzw, read_mcap_metadata,
                             read_mcap_table, read_rrd_scalars)

G = 6.674e-11  # m^3 kg^-1 s^-2
M_A, M_B = 5.2e11, 4.9e9  # kg, Didymos-like (Meyer+23 Table 1 order of magnitude)
MU = G * (M_A + M_B)
M_RED = M_A * M_B / (M_A + M_B)
I_A = np.array([2.3e17, 2.4e17, 2.7e17])  # kg m^2, principal
I_B = np.array([7.0e12, 9.5e12, 1.1e13])  # kg m^2, principal

N_SAMPLES = 10_000
N_BATCH = 10


def synthetic_run(n: int = N_SAMPLES, *, a: float = 1.19e3, e: float = 0.02,
                  lib_amp: float = math.radians(2.0), t_end: float = 30 * 86400.0,
                  spin_period_a: float = 2.26 * 3600.0) -> tuple[np.ndarray, dict]:
    """Output-contract columns (SI) of a Kepler orbit with a librating synchronous secondary."""
    t = np.linspace(0.0, t_end, n)
    nmean = math.sqrt(MU / a**3)
    M = nmean * t
    E = M.copy()
    for _ in range(30):  # Newton on Kepler's equation E - e sin E = M (converges quadratically)
        E -= (E - e * np.sin(E) - M) / (1.0 - e * np.cos(E))
    f = 2.0 * np.arctan2(math.sqrt(1 + e) * np.sin(E / 2), math.sqrt(1 - e) * np.cos(E / 2))
    r = a * (1.0 - e * np.cos(E))
    p = a * (1 - e * e)
    R_N = np.column_stack([r * np.cos(f), r * np.sin(f), np.zeros(n)])
    vr = np.sqrt(MU / p) * e * np.sin(f)
    vt = np.sqrt(MU / p) * (1 + e * np.cos(f))
    V_N = np.column_stack([vr * np.cos(f) - vt * np.sin(f), vr * np.sin(f) + vt * np.cos(f),
                           np.zeros(n)])
    fdot = vt / r
    w_lib = 2.0 * math.pi / (0.7 * 86400.0)
    phi = lib_amp * np.sin(w_lib * t)
    phidot = lib_amp * w_lib * np.cos(w_lib * t)
    theta_b = f + math.pi + phi          # body x axis points from the secondary to the primary
    wbz = fdot + phidot
    wa = 2.0 * math.pi / spin_period_a
    theta_a = wa * t
    zeros = np.zeros(n)
    cols = {
        "t_s": t, "roll_rad": zeros, "pitch_rad": zeros, "yaw_rad": phi,
        "libration_rad": np.abs(phi), "libration_signed_rad": phi, "separation_m": r,
        "a_m": np.full(n, a), "e": np.full(n, e), "inc_rad": zeros,
    }
    pot = -G * M_A * M_B / r
    orbit = 0.5 * M_RED * np.einsum("ij,ij->i", V_N, V_N) + pot
    sec = 0.5 * I_B[2] * wbz**2
    prim = np.full(n, 0.5 * I_A[2] * wa**2)
    emin = 0.5 * I_B[2] * fdot**2
    cols.update({
        "energy_orbit_J": orbit, "energy_secondary_J": sec, "energy_primary_J": prim,
        "energy_free_J": orbit + sec, "energy_total_J": orbit + sec + prim,
        "energy_min_J": emin, "energy_excess_J": np.abs(sec - emin), "energy_potential_J": pot,
    })
    Hz = M_RED * r * vt + I_A[2] * wa + I_B[2] * wbz
    cols.update({"Hx": zeros, "Hy": zeros, "Hz": Hz})
    for j, c in enumerate("xyz"):
        cols[f"r{c}_m"] = R_N[:, j].copy()
        cols[f"v{c}_m_s"] = V_N[:, j].copy()
    for name, th, w in (("A", theta_a, wa + zeros), ("B", theta_b, wbz)):
        cols[f"q{name}_w"] = np.cos(th / 2)
        cols[f"q{name}_x"] = zeros
        cols[f"q{name}_y"] = zeros
        cols[f"q{name}_z"] = np.sin(th / 2)
        cols[f"w{name}_x"] = zeros
        cols[f"w{name}_y"] = zeros
        cols[f"w{name}_z"] = w
    cols.update({"power_tides_W": zeros, "power_npa_W": zeros})   # no dissipation in a Kepler orbit
    assert sorted(cols) == sorted(COLUMN_INFO)
    return t, cols


def ellipsoid_mesh(a: float, b: float, c: float, n_lat: int = 8, n_lon: int = 16):
    """Closed triangulated ellipsoid (UV sphere scaled), vertices [m], faces int."""
    verts = [(0.0, 0.0, c)]
    for i in range(1, n_lat):
        th = math.pi * i / n_lat
        for j in range(n_lon):
            ph = 2 * math.pi * j / n_lon
            verts.append((a * math.sin(th) * math.cos(ph), b * math.sin(th) * math.sin(ph),
                          c * math.cos(th)))
    verts.append((0.0, 0.0, -c))
    faces = []
    ring = lambda i, j: 1 + (i - 1) * n_lon + (j % n_lon)  # noqa: E731
    for j in range(n_lon):
        faces.append((0, ring(1, j), ring(1, j + 1)))
    for i in range(1, n_lat - 1):
        for j in range(n_lon):
            faces.append((ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)))
            faces.append((ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)))
    last = len(verts) - 1
    for j in range(n_lon):
        faces.append((last, ring(n_lat - 1, j + 1), ring(n_lat - 1, j)))
    return np.array(verts), np.array(faces, dtype=np.int64)


MESH_A = ellipsoid_mesh(409.5, 400.5, 302.5)
MESH_B = ellipsoid_mesh(103.0, 79.0, 66.0)
META = {"scenario": "didymos-test", "order": 4, "rtol": 1e-10, "atol": 1e-12,
        "model": "simple,hifi"}


@pytest.fixture(scope="module")
def runs():
    t, simple = synthetic_run()
    _, hifi = synthetic_run(a=1.19e3 + 1.0, lib_amp=math.radians(2.0) * 1.001)
    diff = {"yaw_rad": hifi["yaw_rad"] - simple["yaw_rad"],
            "energy_free_J": hifi["energy_free_J"] - simple["energy_free_J"]}
    return t, {"simple": simple, "hifi": hifi}, diff


def _batches(t, cols, k):
    edges = np.linspace(0, t.size, N_BATCH + 1).astype(int)
    for b in range(k):
        sl = slice(edges[b], edges[b + 1])
        yield t[sl], {name: v[sl] for name, v in cols.items()}


def _record(tmp_path, runs, n_batches=N_BATCH, fail_after=None, exc=RuntimeError):
    t, models, diff = runs
    mc, rr_ = tmp_path / "run.mcap", tmp_path / "run.rrd"
    rec = MultiRecorder([McapRecorder(mc, META),
                         RerunRecorder(rr_, META, recording_id="test-run-1")])
    written = 0

    def body():
        nonlocal written
        with rec:
            for m in models:
                rec.set_meshes(m, primary=MESH_A, secondary=MESH_B)
            for b, ((tb, sb), (_, hb)) in enumerate(zip(_batches(t, models["simple"], n_batches),
                                                        _batches(t, models["hifi"], n_batches))):
                if fail_after is not None and b == fail_after:
                    raise exc("simulated failure")
                rec.write_batch("simple", tb, sb)
                rec.write_batch("hifi", tb, hb)
                sl = slice(written, written + tb.size)
                rec.log_differences(tb, {k: v[sl] for k, v in diff.items()})
                written += tb.size

    if fail_after is None:
        body()
    else:
        with pytest.raises(exc):
            body()
    return mc, rr_, written


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, runs):
    return _record(tmp_path_factory.mktemp("full"), runs)


# ----------------------------------------------------------------------------------------------
# synthetic run sanity (so that the data we record is the physics we claim)
# ----------------------------------------------------------------------------------------------

def test_synthetic_run_is_keplerian(runs):
    t, models, _ = runs
    c = models["simple"]
    # Point-mass Kepler orbit: the orbit energy equals -mu m / (2a) (vis-viva); tolerance: the
    # Newton-solved anomaly is exact to ~1e-15 rad, so 1e-12 relative is a generous bound.
    e_expect = -G * M_A * M_B / (2 * 1.19e3)
    assert np.allclose(c["energy_orbit_J"], e_expect, rtol=1e-12, atol=0)
    # dR/dt by central differences agrees with V to O(h^2) ~ 1e-5 relative at this sampling
    h = t[1] - t[0]
    dR = (c["rx_m"][2:] - c["rx_m"][:-2]) / (2 * h)
    vmax = np.max(np.abs(c["vx_m_s"]))
    assert np.max(np.abs(dR - c["vx_m_s"][1:-1])) < 1e-3 * vmax
    # quaternions are unit (recorded as given; the recorder does not renormalise)
    qn = c["qB_w"]**2 + c["qB_x"]**2 + c["qB_y"]**2 + c["qB_z"]**2
    assert np.allclose(qn, 1.0, rtol=0, atol=4e-16)


# ----------------------------------------------------------------------------------------------
# MCAP read-back
# ----------------------------------------------------------------------------------------------

def _mcap_summary(path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_summary()


def test_mcap_channels_schemas_counts(recorded):
    mc, _, n = recorded
    s = _mcap_summary(mc)
    counts = s.statistics.channel_message_counts
    by_topic = {c.topic: (c, s.schemas.get(c.schema_id), counts.get(cid, 0))
                for cid, c in s.channels.items()}
    expect = {"/simple/state": ("fidelity.ModelState", "jsonschema", "json", n),
              "/hifi/state": ("fidelity.ModelState", "jsonschema", "json", n),
              "/simple/tf": ("foxglove.FrameTransform", "protobuf", "protobuf", 2 * n),
              "/hifi/tf": ("foxglove.FrameTransform", "protobuf", "protobuf", 2 * n),
              "/simple/scene": ("foxglove.SceneUpdate", "protobuf", "protobuf", 1),
              "/hifi/scene": ("foxglove.SceneUpdate", "protobuf", "protobuf", 1),
              "/diff/state": ("fidelity.ModelDifference", "jsonschema", "json", n)}
    assert set(by_topic) == set(expect)
    for topic, (name, senc, menc, count) in expect.items():
        ch, schema, got = by_topic[topic]
        assert schema is not None, f"{topic} has no schema"
        assert (schema.name, schema.encoding, ch.message_encoding, got) == (name, senc, menc,
                                                                             count), topic


def test_mcap_json_schema_lists_fields_with_units(recorded):
    mc, _, _ = recorded
    s = _mcap_summary(mc)
    ch = next(c for c in s.channels.values() if c.topic == "/hifi/state")
    schema = json.loads(s.schemas[ch.schema_id].data)
    props = schema["properties"]
    assert set(props) == set(COLUMN_INFO)
    for k, info in COLUMN_INFO.items():
        assert props[k]["description"].endswith(f"[{info.unit}]"), k


def test_mcap_state_values_exact(recorded, runs):
    mc, _, n = recorded
    t, models, diff = runs
    for m, cols in models.items():
        tab = read_mcap_table(mc, f"/{m}/state")
        for k, v in cols.items():
            # JSON numbers are written as shortest round-trip decimal strings: exact equality
            assert np.array_equal(tab[k], v), (m, k)
        ns = np.rint(t * 1e9).astype(np.int64)
        assert np.array_equal(tab["log_time_ns"], ns)
        assert np.array_equal(tab["publish_time_ns"], ns)
        assert np.all(np.diff(tab["log_time_ns"]) > 0)
    dt = read_mcap_table(mc, "/diff/state")
    for k, v in diff.items():
        assert np.array_equal(dt[k], v), k


def test_mcap_frame_transforms_and_scene(recorded, runs):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    mc, _, n = recorded
    t, models, _ = runs
    ns = np.rint(t * 1e9).astype(np.int64)
    got: dict = {}
    scenes = {}
    with open(mc, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, ch, msg, dec in reader.iter_decoded_messages(
                topics=["/simple/tf", "/hifi/tf", "/simple/scene", "/hifi/scene"],
                log_time_order=False):
            if ch.topic.endswith("/scene"):
                scenes[ch.topic] = (msg.log_time, dec)
                continue
            assert dec.parent_frame_id == "world"
            ts = dec.timestamp.seconds * 1_000_000_000 + dec.timestamp.nanos
            assert ts == msg.log_time == msg.publish_time
            got.setdefault(dec.child_frame_id, []).append(
                (msg.log_time, dec.translation.x, dec.translation.y, dec.translation.z,
                 dec.rotation.x, dec.rotation.y, dec.rotation.z, dec.rotation.w))
    assert set(got) == {f"{m}/{b}" for m in models for b in ("primary", "secondary")}
    for m, c in models.items():
        for body, trans in (("primary", (0 * c["rx_m"],) * 3),
                            ("secondary", (c["rx_m"], c["ry_m"], c["rz_m"]))):
            arr = np.array(got[f"{m}/{body}"])
            q = "qA_" if body == "primary" else "qB_"
            assert np.array_equal(arr[:, 0].astype(np.int64), ns)
            # doubles are copied bit-for-bit into the protobuf: exact
            for j in range(3):
                assert np.array_equal(arr[:, 1 + j], trans[j]), (m, body, j)
            xyzw = np.column_stack([c[q + "x"], c[q + "y"], c[q + "z"], c[q + "w"]])
            assert np.array_equal(arr[:, 4:], xyzw), (m, body)
    for m in models:
        log_time, scene = scenes[f"/{m}/scene"]
        assert log_time == 0
        ents = {e.id: e for e in scene.entities}
        assert set(ents) == {f"{m}/primary", f"{m}/secondary"}
        for body, (v, fc) in (("primary", MESH_A), ("secondary", MESH_B)):
            e = ents[f"{m}/{body}"]
            assert e.frame_id == f"{m}/{body}" and e.frame_locked
            tri = e.triangles[0]
            pts = np.array([(p.x, p.y, p.z) for p in tri.points])
            assert np.array_equal(pts, v)
            assert np.array_equal(np.array(tri.indices), fc.ravel())


def test_mcap_metadata(recorded):
    mc, _, n = recorded
    md = read_mcap_metadata(mc)
    run = md["run"]
    for k in ("scenario", "order", "rtol", "atol", "model", "package_version", "units"):
        assert k in run, k
    assert run["units"] == "SI" and run["scenario"] == "didymos-test" and run["order"] == "4"
    from fidelity import __version__
    assert run["package_version"] == __version__
    assert md["run_end"]["status"] == "complete"
    assert md["run_end"]["samples_hifi"] == str(n)


def test_own_protobuf_encoder_matches_foxglove_sdk():
    """The compiled FrameTransform encoder is byte-identical to foxglove-sdk's own encode()."""
    from foxglove.messages import FrameTransform, Quaternion, Timestamp, Vector3

    rng = np.random.default_rng(7)
    n = 200
    ns = rng.integers(0, 4_000_000_000 * 10**9, n)
    ns[:3] = [0, 999_999_999, 10**9]            # zero seconds / zero nanos edge cases
    tr = rng.standard_normal((n, 3)) * 1e3
    q = rng.standard_normal((n, 4))
    tr[0] = 0.0
    tr[1, 1] = -0.0                              # proto3 omits zero (and minus zero) doubles
    q[2, :3] = 0.0
    ours = R.McapRecorder._tf_bytes(ns, tr, q, "world", "hifi/secondary")
    for i in range(n):
        ref = FrameTransform(
            timestamp=Timestamp(sec=int(ns[i] // 10**9), nsec=int(ns[i] % 10**9)),
            parent_frame_id="world", child_frame_id="hifi/secondary",
            translation=Vector3(x=tr[i, 0], y=tr[i, 1], z=tr[i, 2]),
            rotation=Quaternion(x=q[i, 0], y=q[i, 1], z=q[i, 2], w=q[i, 3])).encode()
        assert ours[i] == ref, i


def test_json_rows_nonfinite_are_null_and_exact():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    v = np.array([np.nan, np.inf, -0.0, 5e-324])
    rows = R._json_rows(["e"], t, {"e": v})
    dec = [json.loads(r) for r in rows]   # strict JSON parser (NaN would be rejected below)
    assert [d["e"] for d in dec[:2]] == [None, None]
    assert math.copysign(1.0, dec[2]["e"]) == -1.0 and dec[3]["e"] == 5e-324
    for r in rows:
        json.loads(r, parse_constant=lambda s: pytest.fail(f"non-JSON constant {s}"))


# ----------------------------------------------------------------------------------------------
# Rerun read-back
# ----------------------------------------------------------------------------------------------

def _shown(key, values):
    """What the Rerun sink stores: angles (unit rad) in degrees, the rest in SI as given."""
    return values * R.RAD_TO_DEG if COLUMN_INFO[key].unit == "rad" else values


def test_rrd_series_values_and_timeline(recorded, runs):
    _, rrd, n = recorded
    t, models, diff = runs
    for m, c in models.items():
        got = read_rrd_scalars(rrd, f"/{m}/**")
        expect = {f"/{m}/{info.rerun_path}": k for k, info in COLUMN_INFO.items()
                  if info.rerun_path}
        assert set(got) == set(expect)
        for ent, k in expect.items():
            ts, v = got[ent]
            # float64 stored as-is (angles shown in degrees: the same product): exact
            assert np.array_equal(v, _shown(k, c[k])), ent
            # sim_time is int64 ns: the float seconds are quantised to 1 ns
            assert np.max(np.abs(ts - t)) <= 1.01e-9, ent
    got = read_rrd_scalars(rrd, "/diff/**")
    assert np.array_equal(got["/diff/euler/yaw"][1], _shown("yaw_rad", diff["yaw_rad"]))
    assert np.array_equal(got["/diff/energy/free"][1], diff["energy_free_J"])


def test_rrd_transforms_meshes_blueprint(recorded, runs):
    import pyarrow.compute as pc
    from rerun.chunk import RrdReader

    _, rrd, n = recorded
    t, models, _ = runs
    reader = RrdReader(rrd)
    recs, bps = reader.recordings(), reader.blueprints()
    assert [r.recording_id for r in recs] == ["test-run-1"]
    assert len(bps) == 1 and bps[0].application_id == "binary-dissipation-harness"
    ent_cols: dict = {}
    for ch in reader.stream().filter(content="/world/**").to_chunks():
        rb = ch.to_record_batch()
        for name in rb.schema.names:
            ent_cols.setdefault((ch.entity_path, ch.is_static), {}).setdefault(name, []).append(
                rb.column(name))
    for m, c in models.items():
        for body, q in (("primary", "qA_"), ("secondary", "qB_")):
            static = ent_cols[(f"/world/{m}/{body}", True)]
            assert "Mesh3D:vertex_positions" in static
            verts = np.array(static["Mesh3D:vertex_positions"][0].to_pylist()[0])
            mesh = MESH_A if body == "primary" else MESH_B
            assert np.allclose(verts, mesh[0], rtol=1e-7, atol=0)  # stored as float32
            dyn = ent_cols[(f"/world/{m}/{body}", False)]
            quat = np.concatenate([np.array(pc.list_flatten(a).to_pylist()).reshape(-1, 4)
                                   for a in dyn["Transform3D:quaternion"]])
            tr = np.concatenate([np.array(pc.list_flatten(a).to_pylist()).reshape(-1, 3)
                                 for a in dyn["Transform3D:translation"]])
            tt = np.concatenate([a.cast("int64").to_numpy() for a in dyn["sim_time"]])
            order = np.argsort(tt)
            xyzw = np.column_stack([c[q + "x"], c[q + "y"], c[q + "z"], c[q + "w"]])
            # rerun stores quaternions and translations as float32: relative 6e-8 rounding
            assert np.allclose(quat[order], xyzw, rtol=0, atol=1.2e-7)
            if body == "secondary":
                pos = np.column_stack([c["rx_m"], c["ry_m"], c["rz_m"]])
                assert np.allclose(tr[order], pos, rtol=1.2e-7, atol=1e-9)
            else:
                assert np.all(tr == 0.0)


@pytest.mark.skipif(shutil.which("rerun") is None and not (Path(sys.executable).parent
                                                            / "rerun").exists(),
                    reason="rerun CLI not installed")
def test_rrd_verify_cli(recorded, tmp_path):
    _, rrd, _ = recorded
    exe = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    out = subprocess.run([exe, "rrd", "verify", str(rrd)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    rbl = rrd.with_suffix(".rbl")
    assert rbl.exists()
    out = subprocess.run([exe, "rrd", "stats", str(rbl)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr


# ----------------------------------------------------------------------------------------------
# Interruption and crash safety
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_interrupted_run_keeps_exactly_k_batches(tmp_path, runs, exc):
    k = 3
    mc, rrd, written = _record(tmp_path, runs, fail_after=k, exc=exc)
    t, models, _ = runs
    assert written == k * (N_SAMPLES // N_BATCH)
    assert mc.exists() and rrd.exists()
    assert not (tmp_path / "run.mcap.partial").exists()
    assert not (tmp_path / "run.rrd.partial").exists()
    for m, c in models.items():
        tab = read_mcap_table(mc, f"/{m}/state")
        assert np.array_equal(tab["roll_rad"], c["roll_rad"][:written])
        assert np.array_equal(tab["yaw_rad"], c["yaw_rad"][:written])
        ts, v = read_rrd_scalars(rrd, f"/{m}/euler/yaw")[f"/{m}/euler/yaw"]
        assert np.array_equal(v, _shown("yaw_rad", c["yaw_rad"][:written]))
    assert read_mcap_metadata(mc)["run_end"]["status"] == f"interrupted: {exc.__name__}"
    # the closed MCAP has a summary (seekable reader works), i.e. it was finalised
    assert _mcap_summary(mc).statistics.channel_message_counts


_KILL_SCRIPT = r"""
import os, sys, numpy as np
sys.path.insert(0, sys.argv[1])
from fidelity.record import McapRecorder, RerunRecorder, COLUMN_INFO
d = sys.argv[2]
n = 500
t = np.arange(n, dtype=float)
cols = {k: np.sin(t * (i + 1)) for i, k in enumerate(COLUMN_INFO)}
cols["t_s"] = t
for p in ("qA_", "qB_"):
    cols[p + "w"] = np.ones(n); cols[p + "x"] = cols[p + "y"] = cols[p + "z"] = np.zeros(n)
m = McapRecorder(os.path.join(d, "k.mcap"), {"scenario": "kill"}); m.open()
r = RerunRecorder(os.path.join(d, "k.rrd"), {"scenario": "kill"}); r.open()
for b in range(2):
    sl = slice(b * 250, (b + 1) * 250)
    batch = {k: v[sl] for k, v in cols.items()}
    m.write_batch("hifi", t[sl], batch); r.write_batch("hifi", t[sl], batch)
os._exit(9)   # hard stop: no close(), no atexit, no destructors
"""


def test_hard_kill_leaves_only_readable_partial(tmp_path):
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", _KILL_SCRIPT, str(root), str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 9, out.stderr
    assert not (tmp_path / "k.mcap").exists() and not (tmp_path / "k.rrd").exists()
    t = np.arange(500, dtype=float)
    tab = read_mcap_table(tmp_path / "k.mcap.partial", "/hifi/state")
    assert np.array_equal(tab["t_s"], t)          # both flushed batches survived the kill
    ts, v = read_rrd_scalars(tmp_path / "k.rrd.partial", "/hifi/euler/roll")["/hifi/euler/roll"]
    assert np.array_equal(v, _shown("roll_rad", np.sin(t * 2)))
    assert read_mcap_metadata(tmp_path / "k.mcap.partial")["run"]["scenario"] == "kill"


# ----------------------------------------------------------------------------------------------
# Conventions and input validation
# ----------------------------------------------------------------------------------------------

def _hamilton_xyzw_rotate(q_xyzw, v):
    """v' = q v q* for a Hamilton quaternion stored (x, y, z, w) (Foxglove/Rerun convention)."""
    x, y, z, w = q_xyzw
    u = np.array([x, y, z])
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def test_quaternion_conversion_known_rotation():
    # 90 deg about z, scalar-first: body x axis -> N y axis (x_N = R(q) x_body)
    h = math.sqrt(0.5)
    q = quat_wxyz_to_xyzw([h, 0.0, 0.0, h])
    assert np.array_equal(q, [0.0, 0.0, h, h])
    assert np.allclose(_hamilton_xyzw_rotate(q, np.array([1.0, 0, 0])), [0, 1, 0], atol=1e-15)
    # 120 deg about (1,1,1)/sqrt3 cycles the axes x -> y -> z (independent, textbook result)
    q = quat_wxyz_to_xyzw([0.5, 0.5, 0.5, 0.5])
    assert np.allclose(_hamilton_xyzw_rotate(q, np.array([1.0, 0, 0])), [0, 1, 0], atol=1e-15)
    assert np.allclose(_hamilton_xyzw_rotate(q, np.array([0, 1.0, 0])), [0, 0, 1], atol=1e-15)
    # scipy (scalar-last) agrees with the explicit formula for random rotations
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(3)
    qs = rng.standard_normal((20, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    xyzw = quat_wxyz_to_xyzw(qs)
    mats = Rotation.from_quat(xyzw).as_matrix()
    for qq, M in zip(xyzw, mats):
        for e in np.eye(3):
            assert np.allclose(M @ e, _hamilton_xyzw_rotate(qq, e), atol=1e-14)


def test_bad_input_fails_fast(tmp_path, runs):
    t, models, _ = runs
    c = models["simple"]
    rec = McapRecorder(tmp_path / "b.mcap", META)
    with pytest.raises(RecordError, match="not open"):
        rec.write_batch("simple", t[:5], {k: v[:5] for k, v in c.items()})
    with rec:
        first = {k: v[:5] for k, v in c.items()}
        with pytest.raises(RecordError, match="'bogus'"):
            rec.write_batch("simple", t[:5], {**first, "bogus": t[:5]})
        with pytest.raises(RecordError, match="'roll_rad' has shape"):
            rec.write_batch("simple", t[:5], {**first, "roll_rad": t[:4]})
        with pytest.raises(RecordError, match="model name"):
            rec.write_batch("diff", t[:5], first)
        with pytest.raises(RecordError, match="missing column"):
            rec.write_batch("simple", t[:5], {k: v for k, v in first.items() if k != "qB_w"})
        rec.write_batch("simple", t[:5], first)
        with pytest.raises(RecordError, match="not after the previous batch"):
            rec.write_batch("simple", t[:5], first)
        with pytest.raises(RecordError, match="column set changed"):
            rec.write_batch("simple", t[5:9], {k: v[5:9] for k, v in c.items() if k != "Hx"})
        with pytest.raises(RecordError, match="face indices"):
            rec.set_meshes("simple", MESH_A, (MESH_B[0], MESH_B[1] + 10_000))
    with pytest.raises(RecordError, match="directory"):
        RerunRecorder(tmp_path / "nope" / "x.rrd", META)
    assert isinstance(rec, Recorder) and isinstance(RerunRecorder(tmp_path / "y.rrd"), Recorder)


def test_protobuf_state_encoding_roundtrip(tmp_path, runs):
    """state_encoding="protobuf": schema is a valid FileDescriptorSet, values bit-exact."""
    from google.protobuf import descriptor_pb2

    t, models, _ = runs
    c = dict(models["hifi"])
    c["e"] = c["e"].copy()
    c["e"][7] = np.nan                       # NaN survives protobuf doubles unchanged
    path = tmp_path / "p.mcap"
    with McapRecorder(path, META, state_encoding="protobuf") as rec:
        for tb, cb in _batches(t, c, N_BATCH):
            rec.write_batch("hifi", tb, cb)
    s = _mcap_summary(path)
    ch = next(x for x in s.channels.values() if x.topic == "/hifi/state")
    schema = s.schemas[ch.schema_id]
    assert (schema.name, schema.encoding, ch.message_encoding) == (
        "fidelity.ModelState", "protobuf", "protobuf")
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    fields = [(f.name, f.type) for f in fds.file[0].message_type[0].field]
    assert [f[0] for f in fields] == list(c)  # t_s first, then the batch's column order
    assert all(ft == descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE for _, ft in fields)
    tab = read_mcap_table(path, "/hifi/state")
    for k, v in c.items():
        assert np.array_equal(tab[k], v, equal_nan=True), k
    assert np.array_equal(tab["log_time_ns"], np.rint(t * 1e9).astype(np.int64))
