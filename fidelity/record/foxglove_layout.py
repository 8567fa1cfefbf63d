"""A Foxglove Studio layout written beside every MCAP recording (``<name>.foxglove.json``).

Import it in Foxglove Studio (1.48: Layouts -> Import from file) after opening the MCAP file. It is
the JSON Foxglove stores layouts in (``configById`` + a mosaic ``layout`` tree), built here from
the recorded topic and field names (:mod:`fidelity.record.mcap_sink`, :mod:`fidelity.record.session`):

* tab **whole run: envelope** — Plot panels of roll, pitch and yaw (θ1..θ3, degrees) of every
  model side by side (min and max per envelope window, ``/<model>/envelope.<angle>_deg_min|max``),
  the libration [deg], and the free and total **energy changes** since t = 0 [J]
  (``energy_*_change_J``), which show the dissipation that the absolute totals hide;
* tab **full rate** — the same quantities from ``/<model>/state`` (every sample of the full-rate
  windows: the first and last days of the run, or the whole run);
* one 3-D panel per model (``/<model>/scene`` meshes on the ``/<model>/tf`` frames), so the
  two primaries are not drawn on top of each other, with a camera ~3.5 km out looking at the
  binary (separation ~1.2 km, primary radius ~400 m).

Time axis: the MCAP log times are ``epoch + t`` (:data:`fidelity.record.plan.DEFAULT_EPOCH`: the
DART impact, 2022-09-26 23:14:24 UTC), so Foxglove's clock shows calendar time since the impact;
for runs longer than 90 days ``epoch + t / 86400`` (one second of Foxglove time per simulated day,
so the plots' x axis reads in days; Foxglove 1.48 cannot plot a longer span of log time).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Sequence

from .columns import _check_model, _color

__all__ = ["foxglove_layout", "write_foxglove_layout", "layout_topic_paths"]

_COLOR_NAMES = {"simple": "blue", "hifi": "orange"}
_ANGLES = (("roll θ1 [deg]", "roll_deg"), ("pitch θ2 [deg]", "pitch_deg"), ("yaw θ3 [deg]", "yaw_deg"))
_OTHERS = (("libration [deg]", "libration_deg"), ("E_free(t) − E_free(0) [J]", "energy_free_change_J"),
           ("E_total(t) − E_total(0) [J]", "energy_total_change_J"))


def _hex(model: str, light: bool = False) -> str:
    r, g, b = _color(model)
    if light:  # the min line of an envelope: same hue, lighter
        r, g, b = (int(c + (255 - c) * 0.45) for c in (r, g, b))
    return f"#{r:02x}{g:02x}{b:02x}"


def _path(value: str, color: str, label: str) -> dict:
    return {"value": value, "enabled": True, "timestampMethod": "receiveTime", "color": color, "label": label}


def _plot(title: str, paths: list[dict]) -> dict:
    # no legends: in panels this small Foxglove's legend covers the data; the colours are named in
    # the first panel's title and in the 3-D panels' titles (simple blue, hifi orange; min lighter)
    return {"paths": paths, "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": False,
            "legendDisplay": "floating", "showPlotValuesInLegend": False, "isSynced": True, "xAxisVal": "timestamp",
            "sidebarDimension": 240, "foxglovePanelTitle": title}


def _three(model: str, models: Sequence[str]) -> dict:
    hidden = {f"frame:{m}/{b}": {"visible": False} for m in models if m != model for b in ("primary", "secondary")}
    return {
        "cameraState": {"distance": 3500.0, "perspective": True, "phi": 55.0, "thetaOffset": -65.0,
                        "target": [0.0, 0.0, 0.0], "targetOffset": [600.0, 0.0, 0.0],
                        "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 1.0, "far": 100000.0},
        "followMode": "follow-none", "followTf": "world",
        "scene": {"transforms": {"axisScale": 150.0, "labelSize": 60.0, "showLabel": True}},
        "transforms": hidden,
        "topics": {f"/{m}/scene": {"visible": m == model} for m in models},
        "layers": {f"grid-{model}": {"visible": True, "frameLocked": True, "label": "grid (200 m)",
                                     "instanceId": f"grid-{model}", "layerId": "foxglove.Grid", "size": 4000,
                                     "divisions": 20, "lineWidth": 1, "color": "#9aa0a6", "position": [0, 0, 0],
                                     "rotation": [0, 0, 0], "order": 1}},
        "publish": {"type": "point", "poseTopic": "/move_base_simple/goal", "pointTopic": "/clicked_point",
                    "poseEstimateTopic": "/initialpose", "poseEstimateXDeviation": 0.5,
                    "poseEstimateYDeviation": 0.5, "poseEstimateThetaDeviation": 0.26179939},
        "imageMode": {},
        "foxglovePanelTitle": f"{model}" + (f" ({_COLOR_NAMES[model]})" if model in _COLOR_NAMES else "")
                              + ": bodies (world frame, m)",
    }


def _split(direction: str, items: list, pct: list[float] | None = None):
    """Nested mosaic tree of ``items`` along ``direction`` ("row" | "column"), equal shares."""
    if len(items) == 1:
        return items[0]
    return {"direction": direction, "first": items[0], "second": _split(direction, items[1:]),
            "splitPercentage": 100.0 / len(items)}


def foxglove_layout(models: Sequence[str], plan=None) -> dict:
    """The layout (module docstring) for ``models`` as a JSON-ready dict.

    ``plan`` (a RecordingPlan) only changes the tab title of the full-rate tab (which windows)."""
    models = [_check_model(m) for m in models]
    config: dict = {}

    def plots(prefix: str, topic: str) -> dict:
        rows = []
        key = ", ".join(f"{m} {_COLOR_NAMES[m]}" for m in models if m in _COLOR_NAMES)
        for group in (_ANGLES, _OTHERS):
            ids = []
            for title, field in group:
                if field == "roll_deg" and key:
                    title = f"{title} · {key}" + ("; min lighter" if topic == "envelope" else "")
                pid = f"Plot!{prefix}-{field}"
                if topic == "envelope" and field == "libration_deg":  # |libration|: its min is ~0, the max is the amplitude
                    paths = [_path(f"/{m}/envelope.{field}_max", _hex(m), f"{m} max") for m in models]
                elif topic == "envelope":
                    paths = [p for m in models for p in (
                        _path(f"/{m}/envelope.{field}_max", _hex(m), f"{m} max"),
                        _path(f"/{m}/envelope.{field}_min", _hex(m, light=True), f"{m} min"))]
                else:
                    paths = [_path(f"/{m}/state.{field}", _hex(m), m) for m in models]
                config[pid] = _plot(title, paths)
                ids.append(pid)
            rows.append(_split("row", ids))
        return _split("column", rows)

    windows = "whole run" if plan is None or not plan.windowed else " + ".join(n for n, _, _ in plan.windows)
    w = "" if plan is None else f", {plan.envelope_window_s / 86400.0:g}-d min/max"
    config["Tab!timeseries"] = {"activeTabIdx": 0, "tabs": [
        {"title": f"whole run: envelope{w}", "layout": plots("env", "envelope")},
        {"title": f"full rate: {windows}", "layout": plots("full", "state")},
    ]}
    for m in models:
        config[f"3D!{m}"] = _three(m, models)
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {"direction": "row", "splitPercentage": 72, "first": "Tab!timeseries",
                   "second": _split("column", [f"3D!{m}" for m in models])},
    }


def layout_topic_paths(layout: dict) -> list[str]:
    """Every ``/topic.field`` path and every 3-D topic the layout references (for tests)."""
    out = []

    def walk(cfg: dict):
        for p in cfg.get("paths", []):
            out.append(p["value"])
        for topic in cfg.get("topics", {}):
            out.append(topic)
    for pid, cfg in layout["configById"].items():
        if pid.startswith("Tab!"):
            continue
        walk(cfg)
    return out


def write_foxglove_layout(path: str | os.PathLike, models: Sequence[str], plan=None) -> Path:
    """Write :func:`foxglove_layout` to ``path`` atomically (temporary name + rename)."""
    from fidelity.io_util import atomic_write_text

    return atomic_write_text(path, json.dumps(foxglove_layout(models, plan), indent=1, ensure_ascii=False))
