"""What a person gets in the viewers (issue 9 items 3-6): recordings of a long run hold the envelope of
the whole run plus full-rate windows, the stored Rerun blueprint spans the run and keeps the extremes,
and the Foxglove layout only references topics and fields that exist in the MCAP.

The recordings are read back with the official readers (mcap, rerun.chunk); expected values are
recomputed here independently (numpy min/max per window, the synthetic run's analytic libration
amplitude), never taken from the recorder's own output.
"""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fidelity.record import (RAD_TO_DEG, RecordError, RecordingPlan, foxglove_layout, open_recording,
                             parse_epoch, parse_full_rate_days, read_mcap_metadata, read_mcap_table,
                             read_rrd_blueprint, read_rrd_scalars)
from fidelity.record.foxglove_layout import layout_topic_paths

DAY = 86400.0
T_RUN = 60 * DAY          # > first + last windows (20 d): recorded as envelope + windows
CADENCE = 600.0
WINDOW = 5 * DAY          # fidelity.envelope.DEFAULT_ENVELOPE_WINDOW_S
LIB_AMP = math.radians(2.0)
EPOCH = "2022-09-26T23:14:24Z"


def _synthetic():
    path = Path(__file__).resolve().parent / "test_record.py"
    spec = importlib.util.spec_from_file_location("_test_record_data_v", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """Two models + differences of a 60-day synthetic Kepler + libration run, recorded in chunks of
    2048 samples (the driver's default chunk) through open_recording, as `fidelity compare` does."""
    syn = _synthetic()
    n = int(T_RUN / CADENCE) + 1
    t, simple = syn.synthetic_run(n, t_end=T_RUN, lib_amp=LIB_AMP)
    _, hifi = syn.synthetic_run(n, t_end=T_RUN, lib_amp=LIB_AMP * 1.01, a=1.19e3 + 1.0)
    assert np.allclose(np.diff(t), CADENCE)
    models = {"simple": simple, "hifi": hifi}
    from comparisons.compare import DIFF_COLUMNS

    diff = {c: hifi[c] - simple[c] for c in DIFF_COLUMNS}
    d = tmp_path_factory.mktemp("viewer")
    plan = RecordingPlan.for_run(T_RUN, WINDOW, parse_full_rate_days("10"), parse_epoch(EPOCH))
    rec = open_recording(mcap=d / "c.mcap", rrd=d / "c.rrd", models=("simple", "hifi"), plan=plan,
                         metadata={"kind": "test", "scenario": "synthetic", "duration_s": T_RUN},
                         recording_name="synthetic 60 d")
    with rec:
        for m, c in models.items():
            rec.set_meshes(m, syn.MESH_A, syn.MESH_B)
            for k in range(0, n, 2048):
                sl = slice(k, k + 2048)
                rec.write_batch(m, t[sl], {key: v[sl] for key, v in c.items()})
                if m == "hifi":
                    rec.log_differences(t[sl], {key: v[sl] for key, v in diff.items()})
    return d, plan, t, models, diff


def _windows_of(t):
    """Independent grouping: window index floor(t / W), the end sample folded into the last window."""
    k = np.floor(t / WINDOW).astype(int)
    return np.minimum(k, int(math.ceil(T_RUN / WINDOW)) - 1)


def test_plan_and_parsing():
    assert parse_epoch(EPOCH) == 1664234064 * 10**9      # date -u -d 2022-09-26T23:14:24Z +%s
    assert parse_epoch("unix") == 0 and parse_epoch("2022-09-26") == 1664150400 * 10**9
    with pytest.raises(RecordError, match="ISO-8601"):
        parse_epoch("yesterday")
    with pytest.raises(RecordError, match="before 1970"):
        parse_epoch("1969-12-31T23:59:59Z")
    assert parse_full_rate_days("10,5") == (10.0, 5.0) and parse_full_rate_days("all") is None
    for bad in ("-1", "x", "1,2,3", "nan"):
        with pytest.raises(RecordError):
            parse_full_rate_days(bad)
    p = RecordingPlan.for_run(200 * 365.25 * DAY, WINDOW)
    assert p.windowed and [w[1:] for w in p.windows] == [(0.0, 10 * DAY), (p.duration_s - 10 * DAY, p.duration_s)]
    # Foxglove 1.48 cannot preload a log-time span over 0.9 * 2**53 ns: a 200-yr run is recorded with
    # one MCAP second per simulated day, a 60-d one in real time
    assert p.mcap_time_scale == DAY and p.duration_s / p.mcap_time_scale * 1e9 < 0.9 * 2**53
    assert RecordingPlan.for_run(T_RUN, WINDOW).mcap_time_scale == 1.0
    env_only = RecordingPlan.for_run(T_RUN, WINDOW, parse_full_rate_days("0"))
    assert env_only.windows == () and not env_only.full_rate_mask(np.array([0.0, T_RUN / 2, T_RUN])).any()
    short = RecordingPlan.for_run(15 * DAY, WINDOW)
    assert not short.windowed and short.windows == (("whole run", 0.0, 15 * DAY),)


def test_full_rate_windows_exact_and_derived_fields(recording):
    d, plan, t, models, diff = recording
    full = (t <= 10 * DAY) | (t >= T_RUN - 10 * DAY)
    epoch = parse_epoch(EPOCH)
    for m, c in models.items():
        st = read_mcap_table(d / "c.mcap", f"/{m}/state")
        assert np.array_equal(st["t_s"], t[full])                       # only the windows, every sample
        assert np.array_equal(st["yaw_rad"], c["yaw_rad"][full])        # protobuf doubles: bit-exact
        assert np.array_equal(st["log_time_ns"], epoch + np.rint(t[full] * 1e9).astype(np.int64))
        # derived presentation fields: degrees and the energy change since t = 0
        assert np.allclose(st["yaw_deg"], np.degrees(c["yaw_rad"][full]), rtol=1e-15, atol=1e-300)
        assert np.array_equal(st["energy_total_change_J"], c["energy_total_J"][full] - c["energy_total_J"][0])
        ys = read_rrd_scalars(d / "c.rrd", f"/{m}/euler/yaw")[f"/{m}/euler/yaw"]
        assert np.array_equal(ys[1], c["yaw_rad"][full] * RAD_TO_DEG)  # Rerun: degrees
    dst = read_mcap_table(d / "c.mcap", "/diff/state")                   # /diff/state exists in the MCAP
    assert np.array_equal(dst["t_s"], t[full]) and np.array_equal(dst["yaw_rad"], diff["yaw_rad"][full])


def test_envelope_covers_whole_run_with_extremes(recording):
    d, plan, t, models, diff = recording
    k = _windows_of(t)
    nwin = k.max() + 1
    assert nwin == 12
    for m, c in models.items():
        env = read_mcap_table(d / "c.mcap", f"/{m}/envelope")
        assert env["t_s"].size == nwin
        assert env["t_start_s"][0] == 0.0 and env["t_end_s"][-1] == T_RUN   # the whole run
        mx = np.array([c["yaw_rad"][k == i].max() for i in range(nwin)])
        mn = np.array([c["yaw_rad"][k == i].min() for i in range(nwin)])
        assert np.array_equal(env["yaw_rad_max"], mx) and np.array_equal(env["yaw_rad_min"], mn)
        # physics of the synthetic run: every 5-d window holds > 7 libration periods (0.7 d), so its max
        # is the amplitude up to the sampling phase: >= A cos(pi * 600 s / 0.7 d) = A (1 - 4.9e-4)
        amp = LIB_AMP * (1.01 if m == "hifi" else 1.0)
        assert np.all(env["yaw_deg_max"] <= math.degrees(amp) * (1 + 1e-12))
        assert np.all(env["yaw_deg_max"] >= math.degrees(amp) * (1 - 5e-4))
        # Rerun: one entity, two series (min, max) per window, in degrees, at the window middles
        ts, v = read_rrd_scalars(d / "c.rrd", f"/{m}/envelope/euler/yaw")[f"/{m}/envelope/euler/yaw"]
        assert v.shape == (nwin, 2) and np.array_equal(ts, env["t_s"])
        assert np.array_equal(v[:, 1], mx * RAD_TO_DEG) and np.array_equal(v[:, 0], mn * RAD_TO_DEG)
    from mcap.reader import make_reader

    with open(d / "c.mcap", "rb") as f:
        counts = make_reader(f).get_summary().statistics.channel_message_counts
        f.seek(0)
        chans = {c.id: c.topic for c in make_reader(f).get_summary().channels.values()}
    by_topic = {chans[i]: n for i, n in counts.items()}
    # poses: every full-rate sample plus the first sample of each envelope window outside the windows
    full = (t <= 10 * DAY) | (t >= T_RUN - 10 * DAY)
    n_pose = np.unique(k[~full]).size
    assert by_topic["/simple/tf"] == 2 * (full.sum() + n_pose)
    denv = read_mcap_table(d / "c.mcap", "/diff/envelope")
    assert np.array_equal(denv["yaw_rad_max"], np.array([diff["yaw_rad"][k == i].max() for i in range(nwin)]))


def test_recording_metadata_and_name(recording):
    from rerun.chunk import RrdReader

    d, plan, *_ = recording
    md = read_mcap_metadata(d / "c.mcap")
    assert md["run"]["epoch_ns"] == str(parse_epoch(EPOCH)) and "envelope" in md["run"]["recording_plan"]
    names = []
    for ch in RrdReader(d / "c.rrd").stream().filter(content="/__properties").to_chunks():
        rb = ch.to_record_batch()
        if "RecordingInfo:name" in rb.schema.names:
            names += rb.column("RecordingInfo:name").to_pylist()
    assert ["synthetic 60 d"] in names


# ------------------------------------------------------------------ the stored blueprint

def blueprint_problems(bp: dict, plan: RecordingPlan) -> list[str]:
    """Why a stored blueprint would not show a person the run: a time-series view without an absolute
    x range, one that spans less than what it shows (the whole run for envelope/difference views, its
    full-rate window otherwise), or an aggregation that averages the extremes away; playback not paused."""
    out = []
    windows = {(a, b) for _, a, b in plan.windows}
    full_views = set()
    n_ts = 0
    for vid, v in bp["views"].items():
        if v["class"] != "TimeSeries":
            continue
        n_ts += 1
        name = v["name"]
        r = v["view_range"]
        if r is None or r[0] != "Absolute" or r[2] != "Absolute":
            out.append(f"{name}: no absolute time range ({r})")
            continue
        span = (r[1], r[3])
        if all("/envelope/" in c for c in v["contents"]):
            if not (span[0] <= 0.0 and span[1] >= plan.duration_s):
                out.append(f"{name}: spans {span}, less than the run [0, {plan.duration_s}]")
        elif span not in windows:
            out.append(f"{name}: spans {span}, not a full-rate window {sorted(windows)}")
        else:
            full_views.add(span)
        if v["aggregation"] not in ("MinMax", "MinMaxAverage"):
            out.append(f"{name}: aggregation {v['aggregation']} averages the extremes away")
    if n_ts == 0:
        out.append("no time-series view")
    if full_views != windows:
        out.append(f"full-rate windows without views: {sorted(windows - full_views)}")
    if bp["time_panel"]["play_state"] != "Paused":
        out.append(f"playback starts {bp['time_panel']['play_state']}, not paused")
    return out


def test_stored_blueprint_spans_run_and_keeps_extremes(recording):
    d, plan, *_ = recording
    for f in (d / "c.rrd", d / "c.rbl"):
        bp = read_rrd_blueprint(f)
        assert blueprint_problems(bp, plan) == [], f
        views = bp["views"].values()
        # the two models' bodies in separate 3-D views
        assert sorted(v["origin"] for v in views if v["class"] == "3D") == ["/world/hifi", "/world/simple"]
        # an envelope view for the whole run exists for the libration (the quantity a person looks for)
        assert any(v["contents"] == ["/simple/envelope/libration", "/hifi/envelope/libration"] for v in views)
        # every series a time-series view shows was recorded
        shown = {c for v in views if v["class"] == "TimeSeries" for c in v["contents"]}
        recorded = set(read_rrd_scalars(d / "c.rrd", "/**"))
        assert shown <= recorded, sorted(shown - recorded)


def test_blueprint_check_catches_the_old_defaults(tmp_path, recording):
    """The check above fails on a blueprint like the one before issue 9 (no x range, default aggregation,
    playback not set), so a regression cannot land silently."""
    import rerun.blueprint as rrb

    _, plan, *_ = recording
    old = rrb.Blueprint(rrb.TimeSeriesView(name="yaw", origin="/", contents=["/simple/envelope/euler/yaw"]))
    old.save("binary-dissipation-harness", tmp_path / "old.rbl")
    problems = blueprint_problems(read_rrd_blueprint(tmp_path / "old.rbl"), plan)
    assert any("no absolute time range" in p for p in problems)
    assert any("not paused" in p for p in problems)
    short = rrb.Blueprint(rrb.TimeSeriesView(
        name="yaw", origin="/", contents=["/simple/envelope/euler/yaw"],
        axis_x=rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=0),
                                                     end=rrb.TimeRangeBoundary.absolute(seconds=30)))))
    short.save("binary-dissipation-harness", tmp_path / "short.rbl")
    problems = blueprint_problems(read_rrd_blueprint(tmp_path / "short.rbl"), plan)
    assert any("less than the run" in p for p in problems) and any("averages" in p for p in problems)


# ------------------------------------------------------------------ the Foxglove layout

def test_foxglove_layout_references_recorded_topics(recording):
    d, plan, *_ = recording
    lay = json.loads((d / "c.foxglove.json").read_text())
    assert lay == json.loads(json.dumps(foxglove_layout(("simple", "hifi"), plan)))
    from mcap.reader import make_reader

    with open(d / "c.mcap", "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    fields = {}
    paths = layout_topic_paths(lay)
    assert len(paths) > 20
    for p in paths:
        topic, _, field = p.partition(".")
        assert topic in topics, p
        if field:
            if topic not in fields:
                fields[topic] = set(read_mcap_table(d / "c.mcap", topic))
            assert field in fields[topic], p
    # Euler angles of both models in degrees, energy changes (not totals), one 3-D panel per model
    assert {"/simple/envelope.yaw_deg_max", "/hifi/envelope.yaw_deg_max", "/hifi/state.roll_deg"} <= set(paths)
    assert not any(p.endswith(".energy_total_J") for p in paths)
    three = [c for k, c in lay["configById"].items() if k.startswith("3D!")]
    assert len(three) == 2 and all(sum(t["visible"] for t in c["topics"].values()) == 1 for c in three)
    # the camera frames the binary: 1.2 km separation, ~400 m primary; the near plane does not clip it
    for c in three:
        cam = c["cameraState"]
        assert 2000.0 <= cam["distance"] <= 10000.0 and cam["near"] < 100.0 < 10000.0 < cam["far"]


def test_cli_rejects_bad_recording_options(tmp_path, capsys):
    from fidelity.cli import main

    base = ["run", "didymos-stable-short", "--mcap", str(tmp_path / "x.mcap"), "--quiet"]
    assert main(base + ["--epoch", "not-a-date"]) == 2
    assert "epoch" in capsys.readouterr().err
    assert main(base + ["--full-rate-days", "-3"]) == 2
    assert "full-rate-days" in capsys.readouterr().err
    assert not (tmp_path / "x.mcap").exists()
