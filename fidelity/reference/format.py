"""The reference format and its reader: columns, keys, validation (:func:`load_reference`).

Format, frames and checks: :mod:`fidelity.reference` (package docstring) and README.md ("External
reference trajectories").
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fidelity.config import ORTHOGONALITY_TOL, ConfigError, Scenario, parse_scenario
from fidelity.units import DAY_S

#: Columns of a reference data file, in this order (SI; angles in degrees as in the GUBAS files).
REFERENCE_COLUMNS = (
    "t_s", "rN_x_m", "rN_y_m", "rN_z_m", "vN_x_m_s", "vN_y_m_s", "vN_z_m_s", "sep_m",
    "roll_deg", "pitch_deg", "yaw_deg", "lib_inplane_deg", "lib_3d_deg", "a_m", "e",
    "T_orb_J", "U_J", "T_A_J", "T_B_J", "E_J", "HN_x", "HN_y", "HN_z",
    "rA_x_m", "rA_y_m", "rA_z_m", "vA_x_m_s", "vA_y_m_s", "vA_z_m_s",
    "wA_A_x", "wA_A_y", "wA_A_z", "wB_B_x", "wB_B_y", "wB_B_z",
    "C_BA_11", "C_BA_12", "C_BA_13", "C_BA_21", "C_BA_22", "C_BA_23", "C_BA_31", "C_BA_32", "C_BA_33",
    "C_AN_11", "C_AN_12", "C_AN_13", "C_AN_21", "C_AN_22", "C_AN_23", "C_AN_31", "C_AN_32", "C_AN_33",
)
#: Columns of a plain trajectory accepted by :func:`convert_trajectory` (the output-contract names of
#: fidelity.output: N-frame r and v, scalar-first quaternions body -> N, spins in the body frames).
PLAIN_COLUMNS = ("t_s", "rx_m", "ry_m", "rz_m", "vx_m_s", "vy_m_s", "vz_m_s",
                 "qA_w", "qA_x", "qA_y", "qA_z", "wA_x", "wA_y", "wA_z",
                 "qB_w", "qB_x", "qB_y", "qB_z", "wB_x", "wB_y", "wB_z")
#: Metrics of :func:`reference_differences`: max |model - reference| (angles wrapped) ...
METRICS = ("roll_rad", "pitch_rad", "yaw_rad", "separation_m", "a_m", "e", "position_m")
#: ... and max |E_model - E_ref| / |E_ref(0)| of the total energy.
REL_METRICS = ("energy_total",)

_TOP_REQUIRED = ("scenario", "G_m3_kg_s2", "expansion_order", "primary", "secondary", "initial_state",
                 "t0_s", "tf_s", "output_cadence_s", "data_file")
# informational keys (recorded, not used): GUBAS writes them; any code may
_TOP_OPTIONAL = ("description", "circular_rate", "integrator", "gubas_commit", "code", "code_version",
                 "sample_times_s", "tides", "dissipation", "inertia_integrals_by_gubas", "inertia_integrals",
                 "inertia_integrals_note", "accuracy_note")
_BODY_KEYS = ("shape", "semiaxes_m", "radius_m", "mesh", "density_g_cm3", "density_kg_m3", "mass_kg",
              "principal_moments_kg_m2")
_BODY_INFO = ("shape_flag", "vertex_file", "facet_file", "shape_source", "volume_m3", "volume_equivalent_radius_m",
              "inertia_integral_order", "note", "mesh_note", "semiaxes_definition", "S_shape_parameter_(B-A)/C")
_STATE_REQUIRED = ("r_in_A_m", "v_inertial_in_A_m_s", "omega_A_in_A_rad_s", "omega_B_in_B_rad_s", "C_BA", "C_AN")
_STATE_INFO = ("frames", "r_definition", "v_circular_before_kick_m_s", "kick_m_s", "primary_spin_period_h",
               "omega_B_definition", "C_BA_note", "C_AN_note")
#: Masses / principal moments stated in the file must match the bodies built from shape and density
#: to this relative tolerance (a code writing 7 significant digits passes; a different mesh, density
#: or semiaxis differs by far more).
MASS_RTOL = 1e-6
#: Stated inertia integrals vs ours (rotated to the file frame), max |dT| / (M R_eq^(l+m+n)): float64
#: round-off of the tetrahedron sums is ~1e-15 (GUBAS vs our independent sums: 2.5e-15); a frame
#: error (an axis flipped) changes odd-degree terms by 2 |T| ~ 1e-4.
INTEGRALS_TOL = 1e-9
#: Kinematic columns vs the same quantity recomputed from the file's raw state: sep_m, rA, a_m
#: relative 1e-8 (a written with 16 digits; a depends on mu = G (M_A + M_B) from the stated masses),
#: angles 1e-6 rad (GUBAS's rotation matrices are orthonormal only to ~1e-8).
KINEMATIC_RTOL = 1e-8
ANGLE_TOL_RAD = 1e-6


class ReferenceError(ConfigError):
    """A bad reference file (``field`` names the JSON key or the data column)."""


@dataclass(frozen=True)
class Reference:
    """A validated reference trajectory.

    name : the JSON ``scenario``; code : ``"gubas"`` (a ``gubas_commit`` is present), the JSON
    ``code``, or ``"external"``; path : the JSON file; doc : the parsed JSON; scenario : the
    :class:`~fidelity.config.Scenario` that replays it (inputs, initial state at t0, no dissipation
    unless the file says so, run length tf - t0, cadence); t : sample times from t0 [s];
    columns : the data file's columns (float64, file units); rotations : principal -> file frame of
    (primary, secondary) (identity for analytic bodies).
    """

    name: str
    code: str
    path: Path
    data_path: Path
    doc: dict
    scenario: Scenario
    t: np.ndarray
    columns: dict
    rotations: tuple
    masses: tuple
    info: dict = field(default_factory=dict)

    @property
    def order(self) -> int:
        return int(self.doc["expansion_order"])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])

    @property
    def y0(self) -> np.ndarray:
        from fidelity.reference.replay import state_from_reference

        return state_from_reference(self, rows=slice(0, 1))[0]


def _err(field_: str, msg: str, where: Path | str) -> ReferenceError:
    return ReferenceError(f"reference.{field_}" if field_ else "reference", f"{msg} (in {where})")


def _num(v, name, where, *, positive=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise _err(name, f"must be a finite number, got {v!r}", where)
    if positive and not v > 0:
        raise _err(name, f"must be > 0, got {v!r}", where)
    return float(v)


def _vec(v, name, where, n=3) -> np.ndarray:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise _err(name, f"must be a list of {n} numbers, got {v!r}", where)
    return np.array([_num(x, f"{name}[{i}]", where) for i, x in enumerate(v)])


def _mat(v, name, where) -> np.ndarray:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise _err(name, f"must be a 3x3 nested list, got {v!r}", where)
    M = np.array([_vec(row, f"{name}[{i}]", where) for i, row in enumerate(v)])
    _check_rotation(M, name, where)
    return M


def _check_rotation(M, name, where, tol=ORTHOGONALITY_TOL) -> None:
    err = float(np.max(np.abs(M.T @ M - np.eye(3))))
    if err > tol:
        raise _err(name, f"not a rotation matrix: max|C^T C - I| = {err:.3g} > {tol:g}", where)
    if np.linalg.det(M) < 0:
        raise _err(name, "not a proper rotation (det = -1, a reflection)", where)


def _keys(d, name, where, required, allowed) -> None:
    if not isinstance(d, Mapping):
        raise _err(name, f"must be a JSON object, got {type(d).__name__}", where)
    missing = [k for k in required if k not in d]
    if missing:
        raise _err(f"{name}.{missing[0]}" if name else missing[0], f"required key '{missing[0]}' is missing", where)
    unknown = [k for k in d if k not in tuple(required) + tuple(allowed)]
    if unknown:
        import difflib

        close = difflib.get_close_matches(unknown[0], list(required) + list(allowed), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise _err(f"{name}.{unknown[0]}" if name else unknown[0], f"unknown key '{unknown[0]}'{hint}", where)


def _body_section(b: Mapping, sec: str, base: Path, where) -> dict:
    """The scenario's [primary]/[secondary] table of a reference body (mesh resolved against ``base``)."""
    _keys(b, sec, where, ("shape",), tuple(k for k in _BODY_KEYS if k != "shape") + _BODY_INFO)
    dens = [k for k in ("density_g_cm3", "density_kg_m3") if k in b]
    if len(dens) != 1:
        raise _err(f"{sec}.density_g_cm3", "give exactly one of 'density_g_cm3' and 'density_kg_m3'", where)
    rho = _num(b[dens[0]], f"{sec}.{dens[0]}", where, positive=True) * (1000.0 if dens[0] == "density_g_cm3" else 1.0)
    shape = b["shape"]
    out: dict[str, Any] = {"shape": shape, "density_kg_m3": rho}
    if shape == "sphere":
        if "radius_m" in b:
            out["radius_m"] = _num(b["radius_m"], f"{sec}.radius_m", where, positive=True)
        elif "semiaxes_m" in b:
            ax = _vec(b["semiaxes_m"], f"{sec}.semiaxes_m", where)
            if not np.allclose(ax, ax[0], rtol=1e-12, atol=0.0):
                raise _err(f"{sec}.semiaxes_m", f"a sphere needs three equal semiaxes, got {ax.tolist()}", where)
            out["radius_m"] = float(ax[0])
        else:
            raise _err(f"{sec}.radius_m", "a sphere needs 'radius_m' or three equal 'semiaxes_m'", where)
    elif shape == "ellipsoid":
        if "semiaxes_m" not in b:
            raise _err(f"{sec}.semiaxes_m", "an ellipsoid needs 'semiaxes_m' [a, b, c] (body x, y, z)", where)
        out["semiaxes_m"] = _vec(b["semiaxes_m"], f"{sec}.semiaxes_m", where).tolist()
    elif shape == "polyhedron":
        if "mesh" not in b or not isinstance(b["mesh"], str) or not b["mesh"]:
            raise _err(f"{sec}.mesh", "a polyhedron needs 'mesh': a mesh file path relative to the JSON file", where)
        p = Path(b["mesh"]).expanduser()
        p = p if p.is_absolute() else base / p
        if not p.is_file():
            raise _err(f"{sec}.mesh", f"mesh file not found: '{b['mesh']}' (looked for {p})", where)
        out["mesh"] = str(p.resolve())
    else:
        raise _err(f"{sec}.shape", f"unknown shape '{shape}' (sphere, ellipsoid or polyhedron)", where)
    return out


def _read_table(path: Path, where) -> dict:
    """Columns of a CSV (.csv, .csv.gz) or Parquet data file, checked against REFERENCE_COLUMNS."""
    if not path.is_file():
        raise _err("data_file", f"data file not found: '{path}'", where)
    name = path.name.lower()
    try:
        if name.endswith(".parquet"):
            import pyarrow.parquet as pq

            tab = pq.read_table(path)
        elif name.endswith((".csv", ".csv.gz")):
            import pyarrow.csv as pcsv

            tab = pcsv.read_csv(path)
        else:
            raise _err("data_file", f"unknown data file type '{path.name}' (.csv, .csv.gz or .parquet)", where)
    except ReferenceError:
        raise
    except Exception as exc:  # noqa: BLE001 - any parse failure is bad input
        raise _err("data_file", f"cannot read '{path.name}': {exc}", where) from None
    names = list(tab.column_names)
    if len(names) != len(REFERENCE_COLUMNS):
        raise _err("data_file", f"'{path.name}' has {len(names)} columns, expected {len(REFERENCE_COLUMNS)} "
                   f"({', '.join(REFERENCE_COLUMNS[:4])}, ...; README 'External reference trajectories')", where)
    for i, (got, want) in enumerate(zip(names, REFERENCE_COLUMNS)):
        if got != want:
            raise _err(f"data_file.{want}", f"column {i + 1} of '{path.name}' is '{got}', expected '{want}'", where)
    cols = {}
    for c in REFERENCE_COLUMNS:
        try:
            a = np.asarray(tab.column(c).to_numpy(zero_copy_only=False), dtype=np.float64)
        except Exception:  # noqa: BLE001 - non-numeric column
            raise _err(f"data_file.{c}", f"column '{c}' is not numeric", where) from None
        if not np.all(np.isfinite(a)):
            k = int(np.argmin(np.isfinite(a)))
            raise _err(f"data_file.{c}", f"non-finite value in column '{c}' at row {k + 1}", where)
        cols[c] = a
    if cols["t_s"].size < 2:
        raise _err("data_file", f"'{path.name}' needs at least 2 samples, has {cols['t_s'].size}", where)
    return cols


def _matrices(cols: Mapping, prefix: str) -> np.ndarray:
    return np.stack([np.column_stack([cols[f"{prefix}_{i}{j}"] for j in (1, 2, 3)]) for i in (1, 2, 3)], axis=1)


def load_reference(path: str | os.PathLike) -> Reference:
    """Read and validate a reference (``NAME.json`` + its data file); no integration is done.

    Raises :class:`ReferenceError` naming the field for: a missing file or invalid JSON; a missing or
    unknown key (top level, bodies, initial state); a bad number, shape or density; a missing mesh;
    stated masses/moments/inertia integrals that do not match the bodies; non-orthonormal rotation
    matrices (initial state and every sample, tolerance ORTHOGONALITY_TOL); a data file with the wrong
    column count or names, non-finite values, non-monotonic times, times off the grid
    ``t0 + k * output_cadence_s`` or not ending at ``tf_s``; a first row that is not the initial state;
    derived columns (sep_m, rA, a_m) inconsistent with the raw state; tides switched on without a
    ``dissipation`` table.
    """
    p = Path(path).expanduser()
    where = p.name
    if not p.is_file():
        raise ReferenceError("reference", f"reference file not found: '{path}'")
    try:
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReferenceError("reference", f"{p.name}: not a JSON document: {exc}") from None
    _keys(doc, "", where, _TOP_REQUIRED, _TOP_OPTIONAL)
    base = p.resolve().parent
    name = doc["scenario"]
    if not isinstance(name, str) or not name.strip():
        raise _err("scenario", "must be a non-empty string (the reference's name)", where)
    G = _num(doc["G_m3_kg_s2"], "G_m3_kg_s2", where, positive=True)
    order = doc["expansion_order"]
    from mutual_potential.expansion import MAX_ORDER, MIN_ORDER

    if isinstance(order, bool) or not isinstance(order, int) or not MIN_ORDER <= order <= MAX_ORDER:
        raise _err("expansion_order", f"must be an integer in {MIN_ORDER}..{MAX_ORDER}, got {order!r}", where)
    t0 = _num(doc["t0_s"], "t0_s", where)
    tf = _num(doc["tf_s"], "tf_s", where)
    dt = _num(doc["output_cadence_s"], "output_cadence_s", where, positive=True)
    if not tf > t0:
        raise _err("tf_s", f"must be > t0_s = {t0:g}, got {tf:g}", where)
    prim = _body_section(doc["primary"], "primary", base, where)
    sec = _body_section(doc["secondary"], "secondary", base, where)
    ist = doc["initial_state"]
    _keys(ist, "initial_state", where, _STATE_REQUIRED, _STATE_INFO)
    r_A = _vec(ist["r_in_A_m"], "initial_state.r_in_A_m", where)
    v_A = _vec(ist["v_inertial_in_A_m_s"], "initial_state.v_inertial_in_A_m_s", where)
    wA = _vec(ist["omega_A_in_A_rad_s"], "initial_state.omega_A_in_A_rad_s", where)
    wB = _vec(ist["omega_B_in_B_rad_s"], "initial_state.omega_B_in_B_rad_s", where)
    C_BA = _mat(ist["C_BA"], "initial_state.C_BA", where)
    C_AN = _mat(ist["C_AN"], "initial_state.C_AN", where)

    # dissipation: none unless the file gives a [dissipation] table (scenario keys, note §B/§C)
    diss = {"tides": False, "npa": False}
    tides = doc.get("tides")
    if tides is not None:
        _keys(tides, "tides", where, (), ("tt_toggle",))
        if tides.get("tt_toggle", 0) not in (0, False) and "dissipation" not in doc:
            raise _err("tides.tt_toggle", "the reference has tides on, but no 'dissipation' table gives the tidal "
                       "model (GUBAS's tidal torque differs from the paper's in sign, prefactor and units, note §B.3 "
                       "items 1-3, so it cannot be inferred)", where)
    if "dissipation" in doc:
        if not isinstance(doc["dissipation"], Mapping):
            raise _err("dissipation", "must be a JSON object with [dissipation] scenario keys", where)
        diss = {"tides": False, "npa": False, **doc["dissipation"]}

    # the data file
    df = doc["data_file"]
    if not isinstance(df, str) or not df:
        raise _err("data_file", "must be a file name relative to the JSON file", where)
    dpath = Path(df).expanduser()
    dpath = dpath if dpath.is_absolute() else base / dpath
    cols = _read_table(dpath, where)
    t = cols["t_s"]
    d = np.diff(t)
    if not np.all(d > 0):
        k = int(np.argmax(~(d > 0)))
        raise _err("data_file.t_s", f"time is not strictly increasing: row {k + 2} t = {t[k + 1]!r} s after "
                   f"{t[k]!r} s", where)
    k = np.arange(t.size, dtype=float)
    off = np.abs(t - (t0 + k * dt))
    if np.max(off) > 1e-9 * max(dt, abs(t0) + abs(tf)):
        j = int(np.argmax(off))
        raise _err("data_file.t_s", f"sample {j + 1} is at t = {t[j]!r} s, not on the grid t0_s + k output_cadence_s "
                   f"= {t0 + j * dt!r} s (the models sample that grid)", where)
    if abs(t[-1] - tf) > 1e-9 * max(dt, abs(tf)):
        raise _err("data_file.t_s", f"last sample at t = {t[-1]!r} s, but tf_s = {tf!r} s", where)

    # rotation matrices of every sample, and the first row = the initial state
    CA, CB = _matrices(cols, "C_AN"), _matrices(cols, "C_BA")
    for M, nm in ((CA, "C_AN"), (CB, "C_BA")):
        err = np.max(np.abs(np.einsum("nki,nkj->nij", M, M) - np.eye(3)), axis=(1, 2))
        det = np.linalg.det(M)
        if np.max(err) > ORTHOGONALITY_TOL or np.any(det < 0):
            j = int(np.argmax(err)) if np.max(err) > ORTHOGONALITY_TOL else int(np.argmin(det))
            raise _err(f"data_file.{nm}_11", f"{nm} of row {j + 1} is not a proper rotation (max|C^T C - I| = "
                       f"{err[j]:.3g}, det = {det[j]:.6g}; tolerance {ORTHOGONALITY_TOL:g})", where)
    row0 = {"rA_x_m": r_A[0], "rA_y_m": r_A[1], "rA_z_m": r_A[2], "vA_x_m_s": v_A[0], "vA_y_m_s": v_A[1],
            "vA_z_m_s": v_A[2], "wA_A_x": wA[0], "wA_A_y": wA[1], "wA_A_z": wA[2], "wB_B_x": wB[0], "wB_B_y": wB[1],
            "wB_B_z": wB[2]}
    row0.update({f"C_BA_{i + 1}{j + 1}": C_BA[i, j] for i in range(3) for j in range(3)})
    row0.update({f"C_AN_{i + 1}{j + 1}": C_AN[i, j] for i in range(3) for j in range(3)})
    scale = {"r": np.linalg.norm(r_A), "v": np.linalg.norm(v_A), "w": max(np.linalg.norm(wA), np.linalg.norm(wB)),
             "C": 1.0}
    for c, x in row0.items():
        s = scale[c[0]] if c[0] in "rv" else (scale["w"] if c[0] == "w" else 1.0)
        if abs(cols[c][0] - x) > 1e-12 * s:
            raise _err(f"data_file.{c}", f"first row has {c} = {cols[c][0]!r}, but initial_state gives {x!r}", where)

    # kinematic consistency of the derived columns with the raw state
    rN = np.column_stack([cols["rN_x_m"], cols["rN_y_m"], cols["rN_z_m"]])
    rA = np.column_stack([cols["rA_x_m"], cols["rA_y_m"], cols["rA_z_m"]])
    sep = np.linalg.norm(rN, axis=1)
    if np.max(np.abs(sep - cols["sep_m"]) / sep) > KINEMATIC_RTOL:
        raise _err("data_file.sep_m", "sep_m is not |rN| (secondary relative to primary, N frame)", where)
    rA_from_N = np.einsum("nki,nk->ni", CA, rN)  # C_AN^T r_N
    if np.max(np.linalg.norm(rA_from_N - rA, axis=1) / sep) > KINEMATIC_RTOL:
        raise _err("data_file.rA_x_m", "rA is not C_AN^T rN: C_AN must map A components to N components", where)

    # the scenario that replays it, and the bodies' frames
    data = {"name": f"reference-{name}", "description": str(doc.get("description", "")),
            "system": {"G": G}, "primary": prim, "secondary": sec, "dissipation": diss,
            "run": {"days": (tf - t0) / DAY_S, "output_cadence_s": dt},
            "hifi": {"order": order}}
    try:
        sc0 = parse_scenario(data, source=str(p.resolve()), base_dir=str(base))
    except ConfigError as exc:
        raise ReferenceError(f"reference.{exc.field}" if exc.field else "reference", f"{exc} (in {where})") from None
    from fidelity.setup import make_body

    bodies = (make_body(sc0.primary, "primary"), make_body(sc0.secondary, "secondary"))
    rots = tuple(np.asarray(b.polyhedron.rotation, float) if b.polyhedron is not None else np.eye(3) for b in bodies)
    for b, secname in zip(bodies, ("primary", "secondary")):
        raw = doc[secname]
        if "mass_kg" in raw:
            m = _num(raw["mass_kg"], f"{secname}.mass_kg", where, positive=True)
            if abs(m / b.mass - 1.0) > MASS_RTOL:
                raise _err(f"{secname}.mass_kg", f"states {m!r} kg, but the body built from its shape and density has "
                           f"{b.mass!r} kg (relative difference {m / b.mass - 1:.3g} > {MASS_RTOL:g}): a different "
                           "mesh, density or size", where)
        if "principal_moments_kg_m2" in raw:
            Im = np.sort(_vec(raw["principal_moments_kg_m2"], f"{secname}.principal_moments_kg_m2", where))
            Io = np.sort(np.asarray(b.inertia, float))
            if np.max(np.abs(Im / Io - 1.0)) > MASS_RTOL:
                raise _err(f"{secname}.principal_moments_kg_m2", f"states {Im.tolist()} kg m^2, but the body has "
                           f"{Io.tolist()} (relative difference > {MASS_RTOL:g})", where)
    integ = _check_integrals(doc, bodies, rots, order, where)

    # the explicit initial state (N frame, principal body frames; fidelity.setup applies R @ rotation)
    ini = {"r_m": (C_AN @ r_A).tolist(), "v_m_s": (C_AN @ v_A).tolist(),
           "omega_primary_rad_s": (rots[0].T @ wA).tolist(), "omega_secondary_rad_s": (rots[1].T @ wB).tolist(),
           "R_primary": C_AN.tolist(), "R_secondary": (C_AN @ C_BA).tolist()}
    data["initial_state"] = ini
    try:
        sc = parse_scenario(data, source=str(p.resolve()), base_dir=str(base))
    except ConfigError as exc:
        raise ReferenceError(f"reference.{exc.field}" if exc.field else "reference", f"{exc} (in {where})") from None
    code = "gubas" if "gubas_commit" in doc else str(doc.get("code", "external")).lower()
    tt = t - t0
    info = {"integrals_max_rel_diff": integ, "n_samples": int(t.size), "t0_s": t0, "tf_s": tf,
            "output_cadence_s": dt, "data_file": str(dpath)}
    return Reference(name=name, code=code, path=p.resolve(), data_path=dpath.resolve(), doc=doc, scenario=sc,
                     t=tt, columns=cols, rotations=rots, masses=(bodies[0].mass, bodies[1].mass), info=info)


def _check_integrals(doc, bodies, rots, order, where) -> dict:
    """Stated inertia integrals (optional ``inertia_integrals[_by_gubas].<body>.T_gubas_SI`` / ``T_SI``,
    keys "lmn", file frame, SI) vs ours rotated to the file frame: max |dT| / (M R_eq^(l+m+n))."""
    from polyhedra.integrals import rotate_integrals

    blk = doc.get("inertia_integrals_by_gubas", doc.get("inertia_integrals"))
    out = {}
    if blk is None:
        return out
    if not isinstance(blk, Mapping):
        raise _err("inertia_integrals", "must be a JSON object {primary: {...}, secondary: {...}}", where)
    for b, rot, sec in zip(bodies, rots, ("primary", "secondary")):
        e = blk.get(sec)
        if e is None:
            continue
        T_stated = e.get("T_gubas_SI", e.get("T_SI")) if isinstance(e, Mapping) else None
        if not isinstance(T_stated, Mapping):
            raise _err(f"inertia_integrals.{sec}", "needs 'T_SI' (or 'T_gubas_SI'): {\"lmn\": value}", where)
        N = max(order, max((sum(int(ch) for ch in k) for k in T_stated), default=0))
        T_ours = rotate_integrals(b.integrals(N), rot, N)
        worst = 0.0
        for k, v in T_stated.items():
            if len(k) != 3 or not k.isdigit():
                raise _err(f"inertia_integrals.{sec}.{k}", "keys are three digits 'lmn'", where)
            l, m, n = (int(ch) for ch in k)
            v = _num(v, f"inertia_integrals.{sec}.{k}", where)
            rel = abs(v - T_ours[l, m, n]) / (b.mass * b.radius_eq ** (l + m + n))
            worst = max(worst, rel)
            if rel > INTEGRALS_TOL:
                raise _err(f"inertia_integrals.{sec}.{k}", f"stated T{k} = {v!r} but the body (mesh axes) has "
                           f"{T_ours[l, m, n]!r} (|dT|/(M R^{l + m + n}) = {rel:.3g} > {INTEGRALS_TOL:g}): a different "
                           "shape, or a body frame that is not the mesh's axes", where)
        out[sec] = worst
    return out
