"""Recording layer: write a run's samples to MCAP (Foxglove) and/or Rerun (.rrd) files.

This is the only module of the project that imports ``mcap``, ``foxglove`` or ``rerun``
(DESIGN.md, "Layering"). It is model-agnostic: the run driver hands it batches of the
output-contract columns (DESIGN.md, "Output contract"; SI units, scalar-first quaternions)
and it never recomputes any physics.

Recorders
---------
``McapRecorder(path, metadata)``
    One MCAP file laid out for Foxglove (topics listed below).
``RerunRecorder(path, metadata, application_id=..., recording_id=...)``
    One Rerun recording (``.rrd``) with a default blueprint stored inside the file and,
    optionally, the same blueprint beside it as ``<stem>.rbl``.
``MultiRecorder([...])``
    Fans every call out to several recorders.

All three follow the :class:`Recorder` protocol::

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
* ``/<model>/scene``: one ``foxglove.SceneUpdate`` at log time 0 with two frame-locked
  entities, each a ``TriangleListPrimitive`` (indexed) in its body frame.
* ``/diff/state``: JSON, schema ``fidelity.ModelDifference``, written by
  :meth:`Recorder.log_differences` (sign convention is the caller's, e.g. hifi - simple).
* Metadata records: ``run`` (caller's metadata + ``units="SI"``, package version,
  quaternion and time conventions) written at open, ``run_end`` (status and sample counts)
  written at close.
* Every message has ``log_time = publish_time = round(t_s * 1e9)`` ns (simulation time; the
  file therefore "starts" at the Unix epoch in Foxglove, which is harmless).

Rerun layout
------------
One recording, duration timeline ``sim_time`` (stored as int64 ns, i.e. ``round(t_s*1e9)``).
Values are stored in **SI units exactly as given** (angles in radians, energies in joules, not
normalised); each series carries a ``SeriesLines`` name stating the unit.

* ``/<model>/euler/{roll,pitch,yaw}``  [rad]   1-2-3 Euler angles (note §E.6)
* ``/<model>/libration``, ``/<model>/libration_signed``  [rad]
* ``/<model>/energy/{orbit,secondary,primary,free,total,min,excess,potential}``  [J]
* ``/<model>/elements/{a,e,inc}``  [m, 1, rad];  ``/<model>/separation`` [m]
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

from .base import MultiRecorder, Recorder, _FileRecorder, _poses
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
