"""Column catalogue, names, colours and the input checks shared by every sink."""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from mutual_potential.columns import catalogue as _catalogue, registered_column as _registered_column


class RecordError(ValueError):
    """Invalid input to a recorder (bad column, shape, time order, model name, state)."""


# ---------------------------------------------------------------------------------------------
# Column catalogue (mutual_potential.columns, DESIGN.md "Output contract")
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ColumnInfo:
    """Unit, description and Rerun sub-path (relative to ``/<model>``; None = not a series)."""

    unit: str
    description: str
    rerun_path: str | None


#: Every output-contract column: unit (SI), description, Rerun series sub-path — all from the one
#: catalogue (mutual_potential.columns; its ``series`` is the Rerun sub-path).
COLUMN_INFO: dict[str, ColumnInfo] = {c.name: ColumnInfo(c.unit, c.description, c.series) for c in _catalogue()}
#: Derived presentation columns the recording session (:mod:`fidelity.record.session`) adds to
#: every batch, so viewers plot readable quantities without formulas: angles in degrees and energy
#: changes since the first recorded sample (t = 0), which show the dissipation that the absolute
#: totals (dominated by the primary's spin energy, ~1e8 J) hide. Not physics: unit changes and
#: differences of recorded columns only.
ANGLE_COLUMNS = ("roll_rad", "pitch_rad", "yaw_rad", "libration_rad", "libration_signed_rad")
CHANGE_COLUMNS = ("energy_orbit_J", "energy_secondary_J", "energy_free_J", "energy_total_J")
DERIVED_INFO: dict[str, ColumnInfo] = {
    **{c[:-4] + "_deg": ColumnInfo("deg", f"{COLUMN_INFO[c].description}, in degrees", None)
       for c in ANGLE_COLUMNS},
    **{c[:-2] + "_change_J": ColumnInfo("J", f"{COLUMN_INFO[c].description}, change since t = 0",
                                        "energy_change/" + COLUMN_INFO[c].rerun_path.split("/")[-1])
       for c in CHANGE_COLUMNS},
}
RAD_TO_DEG = 180.0 / math.pi


def column_info(name: str, derived: bool = True) -> ColumnInfo | None:
    """Unit, description and Rerun sub-path of a recorded column: an output-contract column
    (:data:`COLUMN_INFO`), a derived one (:data:`DERIVED_INFO`; not with ``derived=False``), or the
    power column of an effect registered from outside the package
    (mutual_potential.effects.register_effect: unit W, the effect's ``power_description``, series
    ``power/<effect>``, like the built-in effects' columns); None for any other name."""
    info = COLUMN_INFO.get(name) or (DERIVED_INFO.get(name) if derived else None)
    if info is None:
        c = _registered_column(name)
        if c is not None:
            info = ColumnInfo(c.unit, c.description, c.series)
    return info


def derived_columns(cols: Mapping[str, np.ndarray], ref: Mapping[str, float]) -> dict[str, np.ndarray]:
    """The :data:`DERIVED_INFO` columns of a batch: ``<angle>_deg`` = degrees of each angle
    column present, ``<energy>_change_J`` = value - ``ref[<energy>]`` (the value at t = 0) [J]."""
    out = {}
    for c in ANGLE_COLUMNS:
        if c in cols:
            out[c[:-4] + "_deg"] = np.asarray(cols[c], dtype=np.float64) * RAD_TO_DEG
    for c in CHANGE_COLUMNS:
        if c in cols and c in ref:
            out[c[:-2] + "_change_J"] = np.asarray(cols[c], dtype=np.float64) - ref[c]
    return out


_POSE_COLUMNS = ("rx_m", "ry_m", "rz_m", "qA_w", "qA_x", "qA_y", "qA_z",
                 "qB_w", "qB_x", "qB_y", "qB_z")
_MODEL_RE = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
_RESERVED_MODELS = ("diff", "world")
_COLORS = {"simple": (31, 119, 180), "hifi": (255, 127, 14), "diff": (90, 90, 90)}
_FALLBACK_COLORS = [(44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75)]


def _unit_of(key: str) -> str:
    info = column_info(key)
    if info is not None:
        return info.unit
    for suffix, unit in (("_m_s", "m/s"), ("_rad", "rad"), ("_deg", "deg"), ("_J", "J"), ("_m", "m"), ("_s", "s")):
        if key.endswith(suffix):
            return unit
    return "1"


def _color(model: str) -> tuple[int, int, int]:
    if model in _COLORS:
        return _COLORS[model]
    return _FALLBACK_COLORS[sum(model.encode()) % len(_FALLBACK_COLORS)]


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """Reorder scalar-first quaternions ``(w, x, y, z)`` to scalar-last ``(x, y, z, w)``.

    Foxglove and Rerun use Hamilton quaternions stored ``xyzw``; ours are scalar-first
    (DESIGN.md). The rotation is unchanged (same Hamilton algebra, same body -> parent sense);
    only the storage order changes.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Scalar-first quaternions [1].

    Returns
    -------
    ndarray, shape (..., 4), float64, C-contiguous.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise RecordError(f"quaternion array must have last dimension 4, got shape {q.shape}")
    return np.ascontiguousarray(q[..., [1, 2, 3, 0]])


# ---------------------------------------------------------------------------------------------
# Input validation shared by the sinks
# ---------------------------------------------------------------------------------------------


def _check_model(model: str) -> str:
    if not isinstance(model, str) or not _MODEL_RE.match(model) or model in _RESERVED_MODELS:
        raise RecordError(f"model name {model!r} must match {_MODEL_RE.pattern} and not be one "
                          f"of {_RESERVED_MODELS}")
    return model


def _check_batch(t: Any, columns: Mapping[str, Any], *, what: str, strict_names: bool,
                 last_t: float | None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Validate a batch; return float64 contiguous copies-or-views of t and the columns."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise RecordError(f"{what}: t must be a non-empty 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or t[0] < 0.0:
        raise RecordError(f"{what}: t must be finite and >= 0 s")
    if t.size > 1 and not np.all(np.diff(t) > 0.0):
        raise RecordError(f"{what}: t must be strictly increasing within a batch")
    if last_t is not None and not t[0] > last_t:
        raise RecordError(f"{what}: batch starts at t={t[0]!r} s, not after the previous batch "
                          f"(last t={last_t!r} s)")
    if not isinstance(columns, Mapping) or not columns:
        raise RecordError(f"{what}: columns must be a non-empty mapping of name -> array")
    out: dict[str, np.ndarray] = {}
    for name, arr in columns.items():
        if not isinstance(name, str) or not _KEY_RE.match(name):
            raise RecordError(f"{what}: column name {name!r} is not an identifier")
        if strict_names and column_info(name) is None:
            raise RecordError(f"{what}: column {name!r} is not an output-contract column "
                              f"(DESIGN.md 'Output contract')")
        a = np.ascontiguousarray(arr, dtype=np.float64)
        if a.shape != t.shape:
            raise RecordError(f"{what}: column {name!r} has shape {a.shape}, expected {t.shape}")
        out[name] = a
    if "t_s" in out and not np.array_equal(out["t_s"], t):
        raise RecordError(f"{what}: column 't_s' differs from t")
    out.pop("t_s", None)
    return t, out


def _check_mesh(mesh: Any, which: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        vertices, faces = mesh
    except (TypeError, ValueError):
        raise RecordError(f"mesh {which!r} must be a (vertices, faces) pair") from None
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
        raise RecordError(f"mesh {which!r}: vertices must be a finite (n>=3, 3) array [m], "
                          f"got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1 or not np.issubdtype(f.dtype, np.integer):
        raise RecordError(f"mesh {which!r}: faces must be an integer (m>=1, 3) array, "
                          f"got shape {f.shape} dtype {f.dtype}")
    if f.min() < 0 or f.max() >= v.shape[0]:
        raise RecordError(f"mesh {which!r}: face indices must lie in [0, {v.shape[0]})")
    return v, np.ascontiguousarray(f, dtype=np.uint32)


def _metadata_strings(metadata: Mapping[str, Any] | None) -> dict[str, str]:
    from fidelity import __version__

    md = {
        "units": "SI",
        "package": "binary-dissipation-harness",
        "package_version": __version__,
        "quaternion_convention": "scalar-first (w,x,y,z) in columns; R(q) maps body to N "
                                 "components; xyzw in Foxglove/Rerun transforms",
        "time_convention": "log_time = publish_time = epoch_ns + round(1e9 * t_s / "
                           "log_time_scale_s_per_s) [ns] (MCAP); field t_s = simulation time [s] since "
                           "t = 0 (right after the impact)",
    }
    if metadata is None:
        metadata = {}
    if not isinstance(metadata, Mapping):
        raise RecordError(f"metadata must be a mapping, got {type(metadata).__name__}")
    for k, v in metadata.items():
        if not isinstance(k, str) or not k:
            raise RecordError(f"metadata key {k!r} must be a non-empty string")
        md[k] = v if isinstance(v, str) else json.dumps(v, sort_keys=True, default=str)
    return md


def _partial_path(path: str | os.PathLike) -> tuple[Path, Path]:
    final = Path(path)
    if final.name == "" or final.is_dir():
        raise RecordError(f"recording path {str(path)!r} must name a file")
    if not final.parent.is_dir():
        raise RecordError(f"directory of recording path {str(path)!r} does not exist")
    return final, final.with_name(final.name + ".partial")

