"""Rerun (.rrd) sink."""

from __future__ import annotations

import os
import uuid
from typing import Any, Mapping, Sequence

import numpy as np

from .base import _FileRecorder, _poses
from .blueprint import rerun_blueprint
from .columns import (RAD_TO_DEG, RecordError, _check_batch, _check_mesh, _check_model, _color, _COLORS, _unit_of,
                      column_info)


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (for shading only)."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for c in range(3):
        np.add.at(n, f[:, c].astype(np.int64), fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0.0, norm, 1.0)


def _target(name: str, diff: bool = False):
    """(Rerun sub-path, display unit, scale) of a column, or None if it is not a series.

    Angles are shown in degrees (as in report.md and the PNGs); everything else in SI. Unknown
    difference keys become ``/diff/<key>``."""
    info = column_info(name)
    if info is None:
        return (name, _unit_of(name), 1.0) if diff else None
    if info.rerun_path is None:
        return None
    if info.unit == "rad":
        return info.rerun_path, "deg", RAD_TO_DEG
    return info.rerun_path, info.unit, 1.0


class RerunRecorder(_FileRecorder):
    """Write one Rerun recording (``.rrd``) with the default blueprint stored in it.

    Parameters
    ----------
    path : path-like
        Final file name (``.rrd``); data goes to ``<path>.partial`` until :meth:`close`.
    metadata : mapping
        Run metadata, stored as the recording property ``run``.
    application_id : str
        Rerun application id (the blueprint is keyed by it).
    recording_id : str, optional
        Rerun recording id; default ``metadata["run_id"]`` if present, else a random UUID.
        Use the same id for files that should merge into one recording.
    models : sequence of str
        Model subtrees the blueprint shows (data for other models is still recorded).
    write_rbl : bool
        Also write the blueprint as ``<path without suffix>.rbl``.
    plan : RecordingPlan, optional
        Envelope + full-rate windows of the recording; the blueprint's time ranges follow it
        (without a plan: the whole run is full rate, length ``metadata["duration_s"]`` if given).
    recording_name : str, optional
        Name shown in the viewer's recording list (default: the application id and run id).
    """

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None = None, *,
                 application_id: str = "binary-dissipation-harness",
                 recording_id: str | None = None, models: Sequence[str] = ("simple", "hifi"),
                 write_rbl: bool = True, plan=None, recording_name: str | None = None):
        super().__init__(path, metadata)
        if not isinstance(application_id, str) or not application_id:
            raise RecordError("application_id must be a non-empty string")
        self.application_id = application_id
        rid = recording_id if recording_id is not None else self.metadata.get("run_id")
        self.recording_id = str(rid) if rid else str(uuid.uuid4())
        self.models = tuple(_check_model(m) for m in models)
        self.write_rbl = bool(write_rbl)
        self.rbl_path = self.path.with_suffix(".rbl") if self.write_rbl else None
        self.plan = plan
        self.recording_name = str(recording_name) if recording_name else f"{application_id} {self.recording_id}"
        self._styled: set[str] = set()

    def _duration(self) -> float | None:
        if self.plan is not None:
            return self.plan.duration_s
        try:
            d = float(self.metadata.get("duration_s", "nan"))
        except ValueError:
            return None
        return d if d > 0 else None

    def _open(self) -> None:
        import rerun as rr

        bp = rerun_blueprint(self.models, plan=self.plan, duration_s=self._duration())
        self._rec = rr.RecordingStream(self.application_id, recording_id=self.recording_id,
                                       send_properties=False)
        self._rec.save(self.partial_path, default_blueprint=bp)
        self._rec.send_recording_name(self.recording_name)
        self._rec.send_property("run", rr.AnyValues(**self.metadata))
        self._rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if self.rbl_path is not None:
            from fidelity.io_util import atomic_path

            with atomic_path(self.rbl_path) as tmp:
                bp.save(self.application_id, str(tmp))

    def _series(self, entity: str, labels, color, t_col, values: np.ndarray) -> None:
        """Scalars on ``entity``: ``values`` (n,) one series, or (n, k) k series per row."""
        import rerun as rr

        if entity not in self._styled:
            labels = [labels] if isinstance(labels, str) else list(labels)
            # MinMax: zoomed out, the viewer keeps each pixel column's extremes (the blueprint's
            # views default to it as well)
            self._rec.log(entity, rr.SeriesLines(names=labels, colors=[color] * len(labels),
                                                 aggregation_policy="MinMax"), static=True)
            self._styled.add(entity)
        if values.ndim == 1:
            cols = rr.Scalars.columns(scalars=values)
        else:
            cols = rr.Scalars.columns(scalars=values.ravel()).partition([values.shape[1]] * values.shape[0])
        self._rec.send_columns(entity, indexes=t_col, columns=cols)

    def _transforms(self, model: str, idx, r, qa, qb) -> None:
        import rerun as rr

        self._rec.send_columns(f"/world/{model}/primary", indexes=idx,
                               columns=rr.Transform3D.columns(translation=np.zeros_like(r),
                                                              quaternion=qa))
        self._rec.send_columns(f"/world/{model}/secondary", indexes=idx,
                               columns=rr.Transform3D.columns(translation=r, quaternion=qb))

    def write_batch(self, model: str, t, columns) -> None:
        """Append one batch: scalar series (angles in degrees) and the two body transforms."""
        import rerun as rr

        _check_model(model)
        t, cols, names = self._prepare(model, t, columns, strict=True,
                                       what=f"write_batch({model!r})")
        r, qa, qb = _poses(cols)
        idx = [rr.TimeColumn("sim_time", duration=t)]
        color = _color(model)
        for name in names:
            tg = _target(name)
            if tg is not None:
                sub, unit, scale = tg
                self._series(f"/{model}/{sub}", f"{model} {sub.split('/')[-1]} [{unit}]", color, idx,
                             cols[name] * scale if scale != 1.0 else cols[name])
        self._transforms(model, idx, r, qa, qb)
        self._rec.flush()
        self._done(model, t)

    def write_poses(self, model: str, t, columns) -> None:
        """Append body transforms only (columns rx_m .. qB_z)."""
        import rerun as rr

        _check_model(model)
        self._require_open()
        key = f"{model}:pose"
        t, cols = _check_batch(t, columns, what=f"write_poses({model!r})", strict_names=True,
                               last_t=self._last_t.get(key))
        r, qa, qb = _poses(cols)
        self._transforms(model, [rr.TimeColumn("sim_time", duration=t)], r, qa, qb)
        self._rec.flush()
        self._last_t[key] = float(t[-1])

    def write_envelope(self, model: str, envelope) -> None:
        """Append envelope windows: ``/<model>/envelope/<series>`` with two scalars per window
        (min, max; angles in degrees; the libration: max only) at the window middle ``t_mid_s``."""
        import rerun as rr

        key = model if model == "diff" else _check_model(model)
        t, cols = self._prepare_envelope(key, envelope)
        idx = [rr.TimeColumn("sim_time", duration=t)]
        color = _COLORS["diff"] if key == "diff" else _color(key)
        for name in cols:
            if not name.endswith("_min") or name[:-4] + "_max" not in cols:
                continue
            base = name[:-4]
            tg = _target(base, diff=key == "diff")
            if tg is None:
                continue
            sub, unit, scale = tg
            leaf = sub.split("/")[-1]
            if base == "libration_rad":  # |libration| >= 0: its min is ~0, the max is the amplitude
                self._series(f"/{key}/envelope/{sub}", f"{key} {leaf} max [{unit}]", color, idx,
                             cols[base + "_max"] * scale)
                continue
            vals = np.column_stack([cols[name], cols[base + "_max"]]) * scale
            self._series(f"/{key}/envelope/{sub}", [f"{key} {leaf} min [{unit}]", f"{key} {leaf} max [{unit}]"],
                         color, idx, vals)
        self._rec.flush()
        self._last_t[f"{key}:envelope"] = float(t[-1])
        self._count[f"{key}_envelope"] = self._count.get(f"{key}_envelope", 0) + int(t.size)

    def set_meshes(self, model: str, primary, secondary) -> None:
        """Log both body meshes (body frame, m) as static ``Mesh3D`` on ``/world/<model>/*``."""
        import rerun as rr

        _check_model(model)
        self._require_open()
        if model in self._meshes_set:
            raise RecordError(f"set_meshes({model!r}) called twice (meshes are static)")
        rgb = _color(model)
        self._rec.log(f"/world/{model}", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for which, mesh, col in (("primary", primary, (158, 153, 145)),
                                 ("secondary", secondary, rgb)):
            v, f = _check_mesh(mesh, f"{model}/{which}")
            self._rec.log(f"/world/{model}/{which}",
                          rr.Mesh3D(vertex_positions=v, triangle_indices=f,
                                    vertex_normals=_vertex_normals(v, f), albedo_factor=col),
                          static=True)
        self._rec.flush()
        self._meshes_set.add(model)

    def log_differences(self, t, columns) -> None:
        """Append differences as ``/diff/<group>/<name>`` series (``/diff/<key>`` otherwise;
        angles in degrees)."""
        import rerun as rr

        t, cols, names = self._prepare("diff", t, columns, strict=False,
                                       what="log_differences")
        idx = [rr.TimeColumn("sim_time", duration=t)]
        for name in names:
            tg = _target(name, diff=True)
            if tg is None:
                continue
            sub, unit, scale = tg
            self._series(f"/diff/{sub}", f"diff {sub.split('/')[-1]} [{unit}]",
                         _COLORS["diff"], idx, cols[name] * scale if scale != 1.0 else cols[name])
        self._rec.flush()
        self._done("diff", t)

    def _close(self, status: str) -> None:
        import rerun as rr

        try:
            end = {"status": status}
            end.update({f"samples_{k}": str(v) for k, v in sorted(self._count.items())})
            self._rec.send_property("run_end", rr.AnyValues(**end))
            self._rec.flush()
        finally:
            self._rec.disconnect()
