"""The default Rerun blueprint: what a person sees on opening a recording (issue 9 item 4).

Layout (``models`` side by side in every view)::

    +-----------------------------------------------+--------------------+
    | tabs: [whole run: envelope] [first 10 d]       | 3-D: model 1       |
    |       [last 10 d] [differences]               |  (own view)        |
    |  Euler angles roll / pitch / yaw [deg]         +--------------------+
    |  libration [deg], energy changes [J], e, a [m] | 3-D: model 2       |
    +-----------------------------------------------+--------------------+
    time panel: timeline sim_time, paused at t = 0

* Every time-series view has an **absolute** x range: the envelope and difference views span the
  whole run [0, T], a full-rate window's views span that window (the whole run when the run is
  recorded at full rate). Without it Rerun opens on ~±30 s around the cursor (flat lines).
* Every time-series view defaults to the **MinMax** aggregation (the logged ``SeriesLines`` say
  so too): zoomed out, a ±0.2 rad libration stays ±0.2 rad instead of being averaged to ±0.02.
* Playback starts **paused** (a multi-year run at 1x would take years).
* Angles are in degrees (the sinks convert; report.md and the PNGs use degrees too); energies are
  changes since t = 0 (the totals are dominated by the primary's spin energy).
* Each model's bodies get their own 3-D view (the simple model's sphere would otherwise hide
  the hifi model's polyhedron), with the camera framing the ~1.2 km binary.

:func:`blueprint_time_ranges` reads the ranges and aggregation back from a stored blueprint
(tests/test_viewer.py uses it so that a regression cannot land silently).
"""

from __future__ import annotations

from typing import Sequence

from .columns import _check_model

__all__ = ["rerun_blueprint", "ENVELOPE_TAB", "DIFF_TAB"]

ENVELOPE_TAB = "whole run: envelope"
DIFF_TAB = "differences"
_DAY_S = 86400.0
#: Names of the model colours (fidelity.record.columns._COLORS), for the view titles (no legends:
#: they would cover the small plots).
_COLOR_NAMES = {"simple": "blue", "hifi": "orange"}

#: (title, entity sub-path) of the views of each tab; angles [deg], energies [J], a [m].
_EULER = (("roll (θ1) [deg]", "euler/roll"), ("pitch (θ2) [deg]", "euler/pitch"), ("yaw (θ3) [deg]", "euler/yaw"))
_OTHERS = (("libration [deg]", "libration"), ("ΔE_free since t=0 [J]", "energy_change/free"),
           ("ΔE_total since t=0 [J]", "energy_change/total"), ("eccentricity e", "elements/e"),
           ("semimajor axis a [m]", "elements/a"))
_DIFF = (("Δ roll [deg]", "euler/roll"), ("Δ pitch [deg]", "euler/pitch"), ("Δ yaw [deg]", "euler/yaw"),
         ("Δ libration [deg]", "libration"), ("Δ free energy [J]", "energy/free"), ("Δ separation [m]", "separation"))


def _ts_view(rrb, rr, name: str, contents: list[str], start_s: float, end_s: float | None):
    kw = {}
    if end_s is not None:
        kw["axis_x"] = rrb.TimeAxis(view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=float(start_s)),
            end=rrb.TimeRangeBoundary.absolute(seconds=float(end_s))))
    return rrb.TimeSeriesView(name=name, origin="/", contents=contents,
                              defaults=[rr.SeriesLines.from_fields(aggregation_policy="MinMax")],
                              plot_legend=rrb.PlotLegend(visible=False), **kw)


def _tab(rrb, rr, name: str, prefixes: Sequence[str], start_s: float, end_s: float | None, rows):
    """Two rows of views: ``rows[0]`` and ``rows[1]`` are (title, sub-path) lists."""
    out = []
    for row in rows:
        out.append(rrb.Horizontal(*[_ts_view(rrb, rr, title, [f"{p}/{sub}" for p in prefixes], start_s, end_s)
                                    for title, sub in row]))
    return rrb.Vertical(*out, name=name)


def rerun_blueprint(models: Sequence[str] = ("simple", "hifi"), *, plan=None, duration_s: float | None = None):
    """The default blueprint (module docstring) for ``models``.

    Parameters
    ----------
    models : model subtrees shown side by side.
    plan : fidelity.record.plan.RecordingPlan, optional
        Envelope + full-rate windows; without it the recording is taken as full rate over
        ``[0, duration_s]`` (no envelope tab).
    duration_s : run length [s] when there is no plan (None: no fixed x range).
    """
    import rerun as rr
    import rerun.blueprint as rrb

    models = [_check_model(m) for m in models]
    key = ", ".join(f"{m} {_COLOR_NAMES.get(m, '')}".strip() for m in models)
    T = plan.duration_s if plan is not None else duration_s
    tabs = []
    two = len(models) >= 2
    if plan is not None:
        w = plan.envelope_window_s / _DAY_S
        tabs.append(_tab(rrb, rr, f"{ENVELOPE_TAB} ({w:g}-d min/max; {key})", [f"/{m}/envelope" for m in models], 0.0, T,
                         (_EULER, _OTHERS)))
        windows = plan.windows
    else:
        windows = (("whole run", 0.0, T),)
    for wname, a, b in windows:
        tabs.append(_tab(rrb, rr, f"{wname} (full rate)", [f"/{m}" for m in models], a, b, (_EULER, _OTHERS)))
    if two:
        pre = ["/diff/envelope"] if plan is not None else ["/diff"]
        tabs.append(_tab(rrb, rr, f"{DIFF_TAB} {models[1]} − {models[0]} (whole run)", pre, 0.0, T,
                         (_DIFF[:3], _DIFF[3:])))
    eye = rrb.EyeControls3D(position=(-600.0, -2600.0, 1500.0), look_target=(300.0, 0.0, 0.0),
                            eye_up=(0.0, 0.0, 1.0))
    views3d = [rrb.Spatial3DView(name=f"{m} ({_COLOR_NAMES.get(m, 'own colour')}): bodies (N frame, m)", origin=f"/world/{m}", eye_controls=eye)
               for m in models]
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Tabs(*tabs, active_tab=0), rrb.Vertical(*views3d), column_shares=[3, 1]),
        rrb.TimePanel(timeline="sim_time", play_state="paused", state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        collapse_panels=False,
    )
