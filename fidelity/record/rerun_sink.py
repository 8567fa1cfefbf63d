"""Rerun (.rrd) sink."""

from __future__ import annotations

import os
import uuid
from typing import Any, Mapping, Sequence

import numpy as np

from .base import _FileRecorder, _poses
from .blueprint import rerun_blueprint
from .columns import COLUMN_INFO, RecordError, _check_mesh, _check_model, _color, _COLORS, _unit_of


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (for shading only)."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for c in range(3):
        np.add.at(n, f[:, c].astype(np.int64), fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0.0, norm, 1.0)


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
    """

    def __init__(self, path: str | os.PathLike, metadata: Mapping[str, Any] | None = None, *,
                 application_id: str = "binary-dissipation-harness",
                 recording_id: str | None = None, models: Sequence[str] = ("simple", "hifi"),
                 write_rbl: bool = True):
        super().__init__(path, metadata)
        if not isinstance(application_id, str) or not application_id:
            raise RecordError("application_id must be a non-empty string")
        self.application_id = application_id
        rid = recording_id if recording_id is not None else self.metadata.get("run_id")
        self.recording_id = str(rid) if rid else str(uuid.uuid4())
        self.models = tuple(_check_model(m) for m in models)
        self.write_rbl = bool(write_rbl)
        self.rbl_path = self.path.with_suffix(".rbl") if self.write_rbl else None
        self._styled: set[str] = set()

    def _open(self) -> None:
        import rerun as rr

        bp = rerun_blueprint(self.models)
        self._rec = rr.RecordingStream(self.application_id, recording_id=self.recording_id,
                                       send_properties=False)
        self._rec.save(self.partial_path, default_blueprint=bp)
        self._rec.send_property("run", rr.AnyValues(**self.metadata))
        self._rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if self.rbl_path is not None:
            tmp = self.rbl_path.with_name(self.rbl_path.name + ".partial")
            bp.save(self.application_id, tmp)
            os.replace(tmp, self.rbl_path)

    def _series(self, entity: str, label: str, color, t_col, values: np.ndarray) -> None:
        import rerun as rr

        if entity not in self._styled:
            self._rec.log(entity, rr.SeriesLines(names=label, colors=[color]), static=True)
            self._styled.add(entity)
        self._rec.send_columns(entity, indexes=t_col, columns=rr.Scalars.columns(scalars=values))

    def write_batch(self, model: str, t, columns) -> None:
        """Append one batch: scalar series and the two body transforms of ``model``."""
        import rerun as rr

        _check_model(model)
        t, cols, names = self._prepare(model, t, columns, strict=True,
                                       what=f"write_batch({model!r})")
        r, qa, qb = _poses(cols)
        idx = [rr.TimeColumn("sim_time", duration=t)]
        color = _color(model)
        for name in names:
            sub = COLUMN_INFO[name].rerun_path
            if sub is not None:
                self._series(f"/{model}/{sub}", f"{model} {sub.split('/')[-1]} "
                             f"[{COLUMN_INFO[name].unit}]", color, idx, cols[name])
        self._rec.send_columns(f"/world/{model}/primary", indexes=idx,
                               columns=rr.Transform3D.columns(translation=np.zeros_like(r),
                                                              quaternion=qa))
        self._rec.send_columns(f"/world/{model}/secondary", indexes=idx,
                               columns=rr.Transform3D.columns(translation=r, quaternion=qb))
        self._rec.flush()
        self._done(model, t)

    def set_meshes(self, model: str, primary, secondary) -> None:
        """Log both body meshes (body frame, m) as static ``Mesh3D`` on ``/world/<model>/*``."""
        import rerun as rr

        _check_model(model)
        self._require_open()
        if model in self._meshes_set:
            raise RecordError(f"set_meshes({model!r}) called twice (meshes are static)")
        rgb = _color(model)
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
        """Append differences as ``/diff/<group>/<name>`` series (``/diff/<key>`` otherwise)."""
        import rerun as rr

        t, cols, names = self._prepare("diff", t, columns, strict=False,
                                       what="log_differences")
        idx = [rr.TimeColumn("sim_time", duration=t)]
        for name in names:
            info = COLUMN_INFO.get(name)
            sub = info.rerun_path if info is not None and info.rerun_path else name
            self._series(f"/diff/{sub}", f"diff {sub.split('/')[-1]} [{_unit_of(name)}]",
                         _COLORS["diff"], idx, cols[name])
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
