"""Converter (plain trajectory -> reference format) and the ``fidelity reference`` subcommand."""

from __future__ import annotations

import gzip
import json
import math
import os
from pathlib import Path
from typing import Mapping

import numpy as np

from fidelity.config import parse_scenario
from fidelity.io_util import atomic_path, atomic_write_text
from fidelity.reference.format import (PLAIN_COLUMNS, REFERENCE_COLUMNS, Reference, ReferenceError, _body_section,
                                       _keys, load_reference)
from fidelity.reference.replay import state_from_reference
from fidelity.units import DAY_S

_INPUT_KEYS = ("scenario", "G_m3_kg_s2", "expansion_order", "primary", "secondary")
_INPUT_OPTIONAL = ("description", "code", "code_version", "dissipation", "integrator", "accuracy_note",
                   "inertia_integrals", "inertia_integrals_note")


def _read_plain(path: Path) -> dict:
    name = path.name.lower()
    if not path.is_file():
        raise ReferenceError("trajectory", f"trajectory file not found: '{path}'")
    try:
        if name.endswith(".parquet"):
            import pyarrow.parquet as pq

            tab = pq.read_table(path)
        else:
            import pyarrow.csv as pcsv

            tab = pcsv.read_csv(path)
    except Exception as exc:  # noqa: BLE001
        raise ReferenceError("trajectory", f"cannot read '{path.name}': {exc}") from None
    missing = [c for c in PLAIN_COLUMNS if c not in tab.column_names]
    if missing:
        raise ReferenceError(f"trajectory.{missing[0]}", f"'{path.name}' lacks column '{missing[0]}' (needs "
                             f"{', '.join(PLAIN_COLUMNS)}; other columns are ignored)")
    cols = {}
    for c in PLAIN_COLUMNS:
        a = np.asarray(tab.column(c).to_numpy(zero_copy_only=False), dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise ReferenceError(f"trajectory.{c}", f"non-finite value in column '{c}' of '{path.name}'")
        cols[c] = a
    return cols


def convert_trajectory(trajectory: str | os.PathLike, inputs: str | os.PathLike | Mapping, out_json: str | os.PathLike,
                       *, qtol: float = 1e-6) -> tuple[Path, Path]:
    """Write a reference (``out_json`` + ``<stem>.csv.gz``) from a plain trajectory.

    trajectory : CSV/Parquet with :data:`PLAIN_COLUMNS` (t [s] on a uniform grid; r, v of the secondary
        relative to the primary, N frame [m, m/s]; attitude quaternions (w, x, y, z) body -> N; spins in
        the body frames [rad/s]; body frames as in the reference format: a mesh's file axes, else
        principal axes). Our own ``timeseries.parquet`` qualifies for analytic bodies.
    inputs : JSON file (or mapping) with the reference's input keys ``scenario, G_m3_kg_s2,
        expansion_order, primary, secondary`` (+ optional ``description, code, code_version,
        dissipation, integrator, accuracy_note, inertia_integrals, inertia_integrals_note``); mesh
        paths relative to that JSON file.
    Quaternions must be unit to ``qtol`` (else ReferenceError). The derived columns (sep, Euler angles,
    librations, a, e, energies with the order-N mutual potential of this project, H) are computed
    from the state with the hifi model's diagnostics.
    """
    from mutual_potential.kernels.frames import quat_to_dcm

    traj = Path(trajectory)
    if isinstance(inputs, Mapping):
        doc_in, base = dict(inputs), Path.cwd()
        where = "<inputs>"
    else:
        ip = Path(inputs)
        if not ip.is_file():
            raise ReferenceError("inputs", f"inputs file not found: '{inputs}'")
        try:
            doc_in = json.loads(ip.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ReferenceError("inputs", f"{ip.name}: not a JSON document: {exc}") from None
        base, where = ip.resolve().parent, ip.name
    _keys(doc_in, "", where, _INPUT_KEYS, _INPUT_OPTIONAL)
    cols = _read_plain(traj)
    t = cols["t_s"]
    if t.size < 2 or not np.all(np.diff(t) > 0):
        raise ReferenceError("trajectory.t_s", f"'{traj.name}': time must be strictly increasing (>= 2 samples)")
    dt = float(t[1] - t[0])
    if np.max(np.abs(t - (t[0] + np.arange(t.size) * dt))) > 1e-9 * dt:
        raise ReferenceError("trajectory.t_s", f"'{traj.name}': samples must be on a uniform grid")
    qa = np.column_stack([cols[f"qA_{k}"] for k in "wxyz"])
    qb = np.column_stack([cols[f"qB_{k}"] for k in "wxyz"])
    for q, nm in ((qa, "qA"), (qb, "qB")):
        nq = np.linalg.norm(q, axis=1)
        bad = np.abs(nq - 1.0)
        if np.max(bad) > qtol:
            j = int(np.argmax(bad))
            raise ReferenceError(f"trajectory.{nm}_w", f"'{traj.name}': quaternion {nm} of row {j + 1} has norm "
                                 f"{nq[j]:.9g}, not 1 (tolerance {qtol:g})")
    out_json = Path(out_json)
    out_json.parent.mkdir(parents=True, exist_ok=True)
    # mesh paths: relative to the new JSON file
    doc = {k: v for k, v in doc_in.items()}
    for sec in ("primary", "secondary"):
        b = dict(doc[sec]) if isinstance(doc[sec], Mapping) else doc[sec]
        if isinstance(b, dict) and isinstance(b.get("mesh"), str):
            mp = Path(b["mesh"]).expanduser()
            mp = mp if mp.is_absolute() else base / mp
            b["mesh"] = os.path.relpath(mp.resolve(), out_json.resolve().parent)
        doc[sec] = b
    n = t.size
    CA = np.array([quat_to_dcm(np.ascontiguousarray(q)) for q in qa])        # A -> N
    CBN = np.array([quat_to_dcm(np.ascontiguousarray(q)) for q in qb])       # B -> N
    CB = np.einsum("nki,nkj->nij", CA, CBN)                                    # C_BA = C_AN^T C_BN
    rN = np.column_stack([cols["rx_m"], cols["ry_m"], cols["rz_m"]])
    vN = np.column_stack([cols["vx_m_s"], cols["vy_m_s"], cols["vz_m_s"]])
    wA = np.column_stack([cols["wA_x"], cols["wA_y"], cols["wA_z"]])
    wB = np.column_stack([cols["wB_x"], cols["wB_y"], cols["wB_z"]])
    rA = np.einsum("nki,nk->ni", CA, rN)
    vA = np.einsum("nki,nk->ni", CA, vN)
    doc.update({"initial_state": {
        "frames": "N inertial; A primary body frame (mesh file axes or principal axes); B secondary body frame",
        "r_in_A_m": rA[0].tolist(), "v_inertial_in_A_m_s": vA[0].tolist(), "omega_A_in_A_rad_s": wA[0].tolist(),
        "omega_B_in_B_rad_s": wB[0].tolist(), "C_BA": CB[0].tolist(), "C_AN": CA[0].tolist()},
        "t0_s": float(t[0]), "tf_s": float(t[-1]), "output_cadence_s": dt})
    data_name = out_json.name[:-5] if out_json.name.endswith(".json") else out_json.name
    data_path = out_json.with_name(data_name + ".csv.gz")
    doc["data_file"] = data_path.name
    # derived columns from the state with this project's diagnostics (hifi model, order N)
    raw = {"t_s": t, "rN_x_m": rN[:, 0], "rN_y_m": rN[:, 1], "rN_z_m": rN[:, 2], "vN_x_m_s": vN[:, 0],
           "vN_y_m_s": vN[:, 1], "vN_z_m_s": vN[:, 2],
           "rA_x_m": rA[:, 0], "rA_y_m": rA[:, 1], "rA_z_m": rA[:, 2], "vA_x_m_s": vA[:, 0], "vA_y_m_s": vA[:, 1],
           "vA_z_m_s": vA[:, 2], "wA_A_x": wA[:, 0], "wA_A_y": wA[:, 1], "wA_A_z": wA[:, 2], "wB_B_x": wB[:, 0],
           "wB_B_y": wB[:, 1], "wB_B_z": wB[:, 2]}
    raw.update({f"C_BA_{i + 1}{j + 1}": CB[:, i, j] for i in range(3) for j in range(3)})
    raw.update({f"C_AN_{i + 1}{j + 1}": CA[:, i, j] for i in range(3) for j in range(3)})
    # a provisional Reference to reuse the state conversion and the model's diagnostics
    tmp = dict(doc)
    stub = _stub_reference(tmp, out_json, raw, t)
    from fidelity.setup import build_setup

    _, mdl = build_setup(stub.scenario, "hifi")
    d = mdl.diagnostics(t - t[0], state_from_reference(stub))
    dg = 180.0 / math.pi
    xB = np.einsum("nij,nj->ni", CBN, np.tile([1.0, 0.0, 0.0], (n, 1)))  # x_B in N
    xS = -rN / np.linalg.norm(rN, axis=1)[:, None]
    h = np.cross(rN, vN)
    zS = h / np.linalg.norm(h, axis=1)[:, None]
    yS = np.cross(zS, xS)
    raw.update({"sep_m": d["separation_m"], "roll_deg": d["roll_rad"] * dg, "pitch_deg": d["pitch_rad"] * dg,
                "yaw_deg": d["yaw_rad"] * dg,
                "lib_inplane_deg": np.degrees(np.arctan2(np.sum(xB * yS, 1), np.sum(xB * xS, 1))),
                "lib_3d_deg": np.degrees(np.arccos(np.clip(np.abs(np.sum(xB * xS, 1)), 0.0, 1.0))),
                "a_m": d["a_m"], "e": d["e"],
                "T_orb_J": d["energy_orbit_J"] - d["energy_potential_J"], "U_J": d["energy_potential_J"],
                "T_A_J": d["energy_primary_J"], "T_B_J": d["energy_secondary_J"], "E_J": d["energy_total_J"],
                "HN_x": d["Hx"], "HN_y": d["Hy"], "HN_z": d["Hz"]})
    _write_csv_gz(data_path, raw)
    atomic_write_text(out_json, json.dumps(doc, indent=1))
    load_reference(out_json)  # the written pair must read back
    return out_json, data_path


def _stub_reference(doc, json_path: Path, raw, t) -> Reference:
    """A Reference built in memory (inputs + state columns) for the converter's diagnostics."""
    base = json_path.resolve().parent
    prim = _body_section(doc["primary"], "primary", base, json_path.name)
    sec = _body_section(doc["secondary"], "secondary", base, json_path.name)
    diss = {"tides": False, "npa": False, **(doc.get("dissipation") or {})}
    data = {"name": f"reference-{doc['scenario']}", "system": {"G": float(doc["G_m3_kg_s2"])}, "primary": prim,
            "secondary": sec, "dissipation": diss, "run": {"days": max(float(t[-1] - t[0]), 1.0) / DAY_S},
            "hifi": {"order": int(doc["expansion_order"])}}
    sc = parse_scenario(data, source=str(json_path), base_dir=str(base))
    from fidelity.setup import make_body

    bodies = (make_body(sc.primary, "primary"), make_body(sc.secondary, "secondary"))
    rots = tuple(np.asarray(b.polyhedron.rotation, float) if b.polyhedron is not None else np.eye(3) for b in bodies)
    return Reference(name=str(doc["scenario"]), code="external", path=json_path, data_path=json_path, doc=doc,
                     scenario=sc, t=t - t[0], columns=raw, rotations=rots, masses=(bodies[0].mass, bodies[1].mass))


def _write_csv_gz(path: Path, cols: Mapping[str, np.ndarray]) -> None:
    """CSV with REFERENCE_COLUMNS in order, 17 significant digits (exact float64 round trip), gzip,
    written to a temporary name and renamed."""
    M = np.column_stack([np.asarray(cols[c], float) for c in REFERENCE_COLUMNS])
    with atomic_path(path) as tmp, gzip.open(tmp, "wt") as fh:
        fh.write(",".join(REFERENCE_COLUMNS) + "\n")
        np.savetxt(fh, M, delimiter=",", fmt="%.17g")


# --------------------------------------------------------------------------------------------
# CLI: fidelity reference convert | show
# --------------------------------------------------------------------------------------------


def register(subparsers) -> None:
    """Add ``fidelity reference {convert,show}`` (in-tree contributor of fidelity.cli)."""
    p = subparsers.add_parser("reference", help="external reference trajectories: convert, show",
                              description="External reference trajectories (README 'External reference "
                                          "trajectories'); compare with `fidelity compare --reference REF.json`.")
    sub = p.add_subparsers(dest="reference_command", metavar="ACTION")
    c = sub.add_parser("convert", help="write REF.json + REF.csv.gz from a plain CSV/Parquet trajectory")
    c.add_argument("trajectory", help=f"CSV or Parquet with columns {', '.join(PLAIN_COLUMNS)}")
    c.add_argument("--inputs", required=True, help="JSON with scenario, G_m3_kg_s2, expansion_order, primary, secondary")
    c.add_argument("--out", required=True, help="output REF.json (the data goes to REF.csv.gz beside it)")
    c.set_defaults(func=_cmd_convert)
    s = sub.add_parser("show", help="validate a reference and print its inputs")
    s.add_argument("reference", help="REF.json")
    s.set_defaults(func=_cmd_show)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _cmd_convert(args) -> int:
    j, d = convert_trajectory(args.trajectory, args.inputs, args.out)
    print(f"reference written: {j} (+ {d.name}); compare with: fidelity compare --reference {j}")
    return 0


def _cmd_show(args) -> int:
    ref = load_reference(args.reference)
    sc = ref.scenario
    print(f"reference     : {ref.name} ({ref.code}), {ref.path}")
    print(f"data          : {ref.data_path.name}, {ref.t.size} samples, every {ref.info['output_cadence_s']:g} s, "
          f"{ref.duration_s / DAY_S:.6g} d")
    print(f"G, order      : {sc.system.G:g} m^3 kg^-1 s^-2, expansion order {ref.order}")
    for nm, b, m in (("primary", sc.primary, ref.masses[0]), ("secondary", sc.secondary, ref.masses[1])):
        size = b.mesh or b.semiaxes_m or b.radius_m
        print(f"{nm:<14s}: {b.shape} {size}, rho = {b.density_kg_m3:g} kg/m^3, M = {m:.9g} kg")
    print(f"dissipation   : tides {sc.dissipation.tides}, NPA {sc.dissipation.npa}")
    if ref.info["integrals_max_rel_diff"]:
        print("integrals     : stated vs ours (file frame) " + ", ".join(
            f"{k} {v:.2g}" for k, v in ref.info["integrals_max_rel_diff"].items()))
    return 0
