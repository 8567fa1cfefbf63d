"""MCAP (Foxglove) sink."""

from __future__ import annotations

import os
from typing import Any, Mapping

import numpy as np

from .base import _FileRecorder, _poses
from .columns import RecordError, _check_mesh, _check_model, _color
from .encode import (_encode_frame_transforms, _json_rows, _json_schema, _proto_rows, _proto_schema, _split,
                     _time_ns)


class McapRecorder(_FileRecorder):
    """Write an MCAP file for Foxglove (layout in the module docstring).

    Parameters
    ----------
    path : path-like
        Final file name (``.mcap``); data goes to ``<path>.partial`` until :meth:`close`.
    metadata : mapping
        Run metadata (scenario, model(s), order, tolerances, ...). Non-string values are
        JSON-encoded. Written as the MCAP Metadata record ``run``.
    compression : {"zstd", "lz4", None}
        Chunk compression (default zstd, level 1, single-threaded).
    epoch_ns : int
        Calendar time of t = 0 [ns since 1970-01-01 UTC]; every message's log/publish time is
        ``epoch_ns + round(t_s * 1e9)`` (default 0: the file "starts" on 1970-01-01). The
        ``t_s`` field of every message stays the simulation time.
    time_scale : float
        Simulated seconds per second of log time (default 1): log time =
        ``epoch_ns + round(t_s * 1e9 / time_scale)``; 86400 maps one simulated day to one second,
        which keeps a long run within what Foxglove can plot (fidelity/record/plan.py).
    state_encoding : {"json", "protobuf"}
        ``/<model>/state`` encoding. "json" (default): jsonschema/json, human-readable, units
        in the schema descriptions, values as shortest round-trip decimals (exact); costs
        ~1 us per value for the float formatting. "protobuf": schema ``fidelity.ModelState``
        as a FileDescriptorSet (one ``double`` per column, units in the field names; the JSON
        schema with units is kept in the channel metadata ``json_schema``), bit-exact, ~3x
        faster. Foxglove plots either.
    """

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None = None, *,
                 compression: str | None = "zstd", state_encoding: str = "json", epoch_ns: int = 0,
                 time_scale: float = 1.0):
        super().__init__(path, metadata)
        if compression not in ("zstd", "lz4", None):
            raise RecordError(f"compression must be 'zstd', 'lz4' or None, got {compression!r}")
        if state_encoding not in ("json", "protobuf"):
            raise RecordError(f"state_encoding must be 'json' or 'protobuf', got "
                              f"{state_encoding!r}")
        self.compression = compression
        if not isinstance(epoch_ns, (int, np.integer)) or epoch_ns < 0:
            raise RecordError(f"epoch_ns must be an integer >= 0, got {epoch_ns!r}")
        self.epoch_ns = int(epoch_ns)
        self.metadata["epoch_ns"] = str(self.epoch_ns)
        if not (isinstance(time_scale, (int, float)) and np.isfinite(time_scale) and time_scale > 0):
            raise RecordError(f"time_scale must be a finite number > 0, got {time_scale!r}")
        self.time_scale = float(time_scale)
        self.metadata["log_time_scale_s_per_s"] = repr(self.time_scale)
        self.state_encoding = state_encoding
        self._channels: dict[str, Any] = {}

    def _open(self) -> None:
        import foxglove
        from foxglove.channels import FrameTransformChannel
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        comp = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, None: None}
        self._ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(
            self.partial_path, allow_overwrite=True, context=self._ctx,
            # zstd level 1, compressed in the logging thread: same size as the default level
            # on this data (measured, bench/bench_record.py) at ~60 % of the time, and it does
            # not compete with the integrator for the cores.
            writer_options=MCAPWriteOptions(compression=comp[self.compression],
                                            compression_level=1, compression_threads=0))
        self._writer.write_metadata("run", self.metadata)
        # The built-in schema (a FileDescriptorSet) straight from foxglove-sdk.
        probe = FrameTransformChannel("/__fidelity_schema_probe", context=foxglove.Context())
        self._tf_schema = probe.schema()
        probe.close()

    def _channel(self, topic: str, factory):
        ch = self._channels.get(topic)
        if ch is None:
            ch = self._channels[topic] = factory()
        return ch

    def _json_channel(self, topic: str, title: str, names, diff: bool, model):
        import foxglove

        return foxglove.Channel(
            topic, schema=foxglove.Schema(name=title, encoding="jsonschema",
                                          data=_json_schema(title, names, diff)),
            message_encoding="json", context=self._ctx,
            metadata={"model": model, "units": "SI"})

    def _state_channel(self, topic: str, names, model: str, message: str = "ModelState",
                       diff: bool = False):
        import foxglove

        title = f"fidelity.{message}"
        if self.state_encoding == "json":
            return self._json_channel(topic, title, names, diff, model)
        return foxglove.Channel(
            topic, schema=foxglove.Schema(name=title, encoding="protobuf",
                                          data=_proto_schema(message, names)),
            message_encoding="protobuf", context=self._ctx,
            metadata={"model": model, "units": "SI",
                      "json_schema": _json_schema(title, names, diff).decode()})

    def _rows(self, names, t, cols) -> list[bytes]:
        return (_json_rows(names, t, cols) if self.state_encoding == "json"
                else _proto_rows(names, t, cols))

    def _ns(self, t: np.ndarray) -> np.ndarray:
        return _time_ns(t if self.time_scale == 1.0 else t / self.time_scale) + self.epoch_ns

    def write_batch(self, model: str, t, columns) -> None:
        """Append one batch of samples of ``model`` (contract columns, SI, times in s) to
        ``/<model>/state`` and the two body frames to ``/<model>/tf``."""
        _check_model(model)
        t, cols, names = self._prepare(model, t, columns, strict=True,
                                       what=f"write_batch({model!r})")
        r, qa, qb = _poses(cols)
        topic = f"/{model}/state"
        state = self._channel(topic, lambda: self._state_channel(topic, names, model))
        ns = self._ns(t)
        nsl = ns.tolist()
        log = state.log
        for i, row in enumerate(self._rows(names, t, cols)):
            log(row, log_time=nsl[i])
        self._log_tf(model, ns, r, qa, qb)
        self._writer.flush()
        self._done(model, t)

    def _log_tf(self, model: str, ns: np.ndarray, r, qa, qb) -> None:
        import foxglove

        tf = self._channel(f"/{model}/tf", lambda: foxglove.Channel(
            f"/{model}/tf", schema=self._tf_schema, message_encoding="protobuf",
            context=self._ctx, metadata={"model": model, "units": "SI"}))
        pa_msgs = self._tf_bytes(ns, np.zeros_like(r), qa, "world", f"{model}/primary")
        pb_msgs = self._tf_bytes(ns, r, qb, "world", f"{model}/secondary")
        log = tf.log
        for i, n in enumerate(ns.tolist()):
            log(pa_msgs[i], log_time=n)
            log(pb_msgs[i], log_time=n)

    def write_poses(self, model: str, t, columns) -> None:
        """Append body poses only (``/<model>/tf``; columns rx_m.. qB_z), e.g. one per envelope
        window outside the full-rate windows (:mod:`fidelity.record.session`)."""
        _check_model(model)
        key = f"{model}:pose"
        self._require_open()
        from .columns import _check_batch

        t, cols = _check_batch(t, columns, what=f"write_poses({model!r})", strict_names=True,
                               last_t=self._last_t.get(key))
        r, qa, qb = _poses(cols)
        self._log_tf(model, self._ns(t), r, qa, qb)
        self._writer.flush()
        self._last_t[key] = float(t[-1])

    def write_envelope(self, model: str, envelope) -> None:
        """Append envelope windows (``t_mid_s`` + ``<c>_min/_max/_mean`` ...) to
        ``/<model>/envelope`` (schema ``fidelity.Envelope``; log time = window middle)."""
        key = model if model == "diff" else _check_model(model)
        t, cols = self._prepare_envelope(key, envelope)
        names = tuple(cols)
        topic = f"/{key}/envelope"
        ch = self._channel(topic, lambda: self._state_channel(topic, names, key, "Envelope",
                                                              diff=key == "diff"))
        nsl = self._ns(t).tolist()
        log = ch.log
        for i, row in enumerate(self._rows(names, t, cols)):
            log(row, log_time=nsl[i])
        self._writer.flush()
        self._last_t[f"{key}:envelope"] = float(t[-1])
        self._count[f"{key}_envelope"] = self._count.get(f"{key}_envelope", 0) + int(t.size)

    @staticmethod
    def _tf_bytes(ns, tr, q, parent: str, child: str) -> list[bytes]:
        tr = np.ascontiguousarray(tr)
        q = np.ascontiguousarray(q)
        buf, rows = _encode_frame_transforms(
            ns, tr, tr.view(np.int64), q, q.view(np.int64),
            np.frombuffer(parent.encode(), np.uint8), np.frombuffer(child.encode(), np.uint8))
        return _split(buf, rows)

    def set_meshes(self, model: str, primary, secondary) -> None:
        """Log the two body meshes (vertices [m] in the body frame, triangle indices) once,
        as a ``foxglove.SceneUpdate`` on ``/<model>/scene`` at t = 0."""
        from foxglove.channels import SceneUpdateChannel
        from foxglove.messages import (Color, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
                                       Timestamp, TriangleListPrimitive, Vector3)

        _check_model(model)
        self._require_open()
        if model in self._meshes_set:
            raise RecordError(f"set_meshes({model!r}) called twice (meshes are static)")
        entities = []
        rgb = _color(model)
        for which, mesh, col in (("primary", primary, (0.62, 0.60, 0.57, 1.0)),
                                 ("secondary", secondary,
                                  (rgb[0] / 255, rgb[1] / 255, rgb[2] / 255, 1.0))):
            v, f = _check_mesh(mesh, f"{model}/{which}")
            prim = TriangleListPrimitive(
                pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0),
                          orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                points=[Point3(x=x, y=y, z=z) for x, y, z in v.tolist()],
                color=Color(r=col[0], g=col[1], b=col[2], a=col[3]),
                indices=f.ravel().tolist())
            entities.append(SceneEntity(
                timestamp=Timestamp(sec=0, nsec=0), frame_id=f"{model}/{which}",
                id=f"{model}/{which}", frame_locked=True, triangles=[prim]))
        ch = self._channel(f"/{model}/scene", lambda: SceneUpdateChannel(
            f"/{model}/scene", context=self._ctx, metadata={"model": model, "units": "SI"}))
        ch.log(SceneUpdate(entities=entities), log_time=self.epoch_ns)
        self._writer.flush()
        self._meshes_set.add(model)

    def log_differences(self, t, columns) -> None:
        """Append model differences (keys: contract column names or other identifiers) to
        ``/diff/state``."""
        t, cols, names = self._prepare("diff", t, columns, strict=False,
                                       what="log_differences")
        ch = self._channel("/diff/state", lambda: self._state_channel(
            "/diff/state", names, "diff", "ModelDifference", diff=True))
        nsl = self._ns(t).tolist()
        for i, row in enumerate(self._rows(names, t, cols)):
            ch.log(row, log_time=nsl[i])
        self._writer.flush()
        self._done("diff", t)

    def _close(self, status: str) -> None:
        try:
            end = {"status": status}
            end.update({f"samples_{k}": str(v) for k, v in sorted(self._count.items())})
            self._writer.write_metadata("run_end", end)
        finally:
            self._writer.close()
