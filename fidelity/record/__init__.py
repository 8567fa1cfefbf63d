"""Recording layer: write a run's samples to MCAP (Foxglove) and/or Rerun (.rrd) files.

This is the only package of the project that imports ``mcap``, ``foxglove`` or ``rerun``
(DESIGN.md, "Layering"). It is model-agnostic: the run driver hands it batches of the
output-contract columns (DESIGN.md, "Output contract"; SI units, scalar-first quaternions)
and it never recomputes any physics (derived fields are unit changes and differences).

Modules: ``columns`` (column catalogue, derived columns, input checks), ``encode`` (compiled
JSON/protobuf byte assemblers), ``base`` (:class:`Recorder` protocol, file-recorder base,
:class:`MultiRecorder`), ``mcap_sink``, ``rerun_sink``, ``blueprint`` (the Rerun blueprint),
``foxglove_layout`` (the Foxglove layout), ``plan`` (:class:`RecordingPlan`: envelope + full-rate
windows, epoch), ``session`` (:class:`WindowedRecorder`, :func:`open_recording`: what
``fidelity run --mcap/--rrd`` and ``fidelity compare`` record), ``readers``.

Recorders
---------
``McapRecorder(path, metadata)``
    One MCAP file laid out for Foxglove (topics listed below).
``RerunRecorder(path, metadata, application_id=..., recording_id=...)``
    One Rerun recording (``.rrd``) with a default blueprint stored inside the file and,
    optionally, the same blueprint beside it as ``<stem>.rbl``.
``MultiRecorder([...])``
    Fans every call out to several recorders.

All three follow the :class:`Recorder` protocol (the sinks also have ``write_envelope`` and
``write_poses``, used by :class:`WindowedRecorder`)::

    with MultiRecorder([McapRecorder("run.mcap", md), RerunRecorder("run.rrd", md)]) as rec:
        rec.set_meshes("hifi", primary=(V_A, F_A), secondary=(V_B, F_B))
        for t, cols in batches:                 # cols: {"t_s": ..., "roll_rad": ..., ...}
            rec.write_batch("hifi", t, cols)
        rec.log_differences(t, {"roll_rad": d_roll, "energy_free_J": d_E})

MCAP layout (Foxglove conventions)
----------------------------------
* ``/<model>/state``: JSON (schema encoding ``jsonschema``, message encoding ``json``),
  schema ``fidelity.ModelState``; one message per sample with every column of the batch as a
  number field (units in the schema descriptions). Non-finite values are written as ``null``
  (JSON has no NaN/Inf; the schema allows ``null``). With ``state_encoding="protobuf"`` the
  same fields are protobuf doubles (faster; see :class:`McapRecorder`).
* ``/<model>/tf``: ``foxglove.FrameTransform`` (protobuf, schema taken from foxglove-sdk),
  two messages per sample: ``world -> <model>/primary`` (translation 0, rotation qA) and
  ``world -> <model>/secondary`` (translation R = (rx_m, ry_m, rz_m) in metres, rotation qB).
  Foxglove's rotation maps child (body) components to parent (world) components, which is
  our ``x_N = R(q) x_body`` (DESIGN.md, "Units and conventions").
* ``/<model>/scene``: one ``foxglove.SceneUpdate`` at t = 0 with two frame-locked
  entities, each a ``TriangleListPrimitive`` (indexed) in its body frame.
* ``/diff/state``: schema ``fidelity.ModelDifference`` (the state encoding), written by
  :meth:`Recorder.log_differences` (sign convention is the caller's, e.g. hifi - simple).
* ``/<model>/envelope`` and ``/diff/envelope``: schema ``fidelity.Envelope``, one message per
  envelope window (``t_s`` = window middle, ``t_start_s``, ``t_end_s``, ``n_samples``,
  ``<column>_min|_max|_mean``; fidelity.envelope), written by ``write_envelope``.
* Through :class:`WindowedRecorder` the state messages also carry the derived fields of
  ``DERIVED_INFO``: ``<angle>_deg`` and ``energy_<kind>_change_J`` (change since t = 0), and the
  envelopes ``<angle>_deg_min`` ... and ``energy_<kind>_change_J_min`` ....
* Metadata records: ``run`` (caller's metadata + ``units="SI"``, package version,
  quaternion and time conventions) written at open, ``run_end`` (status and sample counts)
  written at close.
* Every message has ``log_time = publish_time = epoch_ns + round(t_s * 1e9)`` ns: simulation
  time after the calendar time of t = 0 (``epoch_ns``, default 0 = 1970-01-01 in the class; the
  CLI's default is the DART impact, fidelity/record/plan.py), recorded in the ``run`` metadata.

Rerun layout
------------
One recording (named: recording property ``RecordingInfo:name``), duration timeline
``sim_time`` (int64 ns, ``round(t_s*1e9)``, shown as elapsed time since t = 0). Values are
stored as given in SI, except angles, which are shown in **degrees** (radians x 180/pi, as in
report.md and the PNGs); each series carries a ``SeriesLines`` name stating the unit and the
MinMax aggregation.

* ``/<model>/euler/{roll,pitch,yaw}``  [deg]   1-2-3 Euler angles (note §E.6)
* ``/<model>/libration``, ``/<model>/libration_signed``  [deg]
* ``/<model>/energy_change/{orbit,secondary,free,total}`` [J] (derived, change since t = 0)
* ``/<model>/envelope/<series>``: two scalars (min, max) per envelope window at its middle
  (the libration: its max only), same sub-paths and units as above; ``/diff/envelope/...``
* ``/<model>/energy/{orbit,secondary,primary,free,total,min,excess,potential}``  [J]
* ``/<model>/elements/{a,e,inc}``  [m, 1, deg];  ``/<model>/separation`` [m]
* ``/diff/<group>/<name>`` for the differences (same grouping; other keys ``/diff/<key>``)
* ``/world`` (static ``ViewCoordinates`` right-handed, z up); ``/world/<model>/primary`` and
  ``/world/<model>/secondary``: static ``Mesh3D`` in the body frame plus a ``Transform3D``
  column (translation [m] and quaternion **xyzw**, converted from our scalar-first wxyz).
* Recording properties ``run`` (metadata) and ``run_end`` (status, sample counts).

Everything is sent with the columnar API (``send_columns``), one call per entity per batch.

Crash safety
------------
Both sinks write to ``<path>.partial`` and rename it to ``<path>`` (``os.replace``, atomic on
POSIX) in :meth:`close`. Each ``write_batch`` ends with a flush (MCAP: the current chunk is
finished and written; Rerun: the batcher is flushed to the file), so the ``.partial`` file
holds every completed batch. ``close`` is called by the context manager on normal exit, on
``KeyboardInterrupt`` and on any exception (status ``interrupted: <ExceptionName>`` in the
``run_end`` record), so after any Python-level stop the final file exists, is complete and
readable, and holds exactly the batches written. After a hard kill (SIGKILL, power loss) only
``<path>.partial`` exists; it has no summary/footer but every flushed chunk is readable
(:func:`read_mcap_table` and :func:`read_rrd_scalars` read such files), and the final name is
never a truncated file. An existing ``<path>.partial`` is overwritten when a new recording
opens; an existing ``<path>`` is replaced only when the new recording closes.
"""

from __future__ import annotations

from .base import MultiRecorder, Recorder, TimedRecorder, _FileRecorder, _poses
from .blueprint import rerun_blueprint
from .columns import COLUMN_INFO, DERIVED_INFO, RAD_TO_DEG, ColumnInfo, RecordError, quat_wxyz_to_xyzw
from .encode import _json_rows, _proto_rows, _proto_schema
from .mcap_sink import McapRecorder
from .readers import read_mcap_metadata, read_mcap_table, read_rrd_blueprint, read_rrd_scalars
from .rerun_sink import RerunRecorder
from .plan import RecordingPlan, parse_epoch, parse_full_rate_days
from .session import WindowedRecorder, open_recording
from .foxglove_layout import foxglove_layout, write_foxglove_layout

__all__ = [
    "COLUMN_INFO",
    "ColumnInfo",
    "McapRecorder",
    "MultiRecorder",
    "TimedRecorder",
    "RecordError",
    "Recorder",
    "RerunRecorder",
    "RecordingPlan",
    "WindowedRecorder",
    "foxglove_layout",
    "open_recording",
    "parse_epoch",
    "parse_full_rate_days",
    "write_foxglove_layout",
    "quat_wxyz_to_xyzw",
    "read_mcap_metadata",
    "read_mcap_table",
    "read_rrd_blueprint",
    "read_rrd_scalars",
    "rerun_blueprint",
]
