"""External reference trajectories (fidelity/reference.py, `fidelity compare --reference`).

* a reference written by the converter from one of our own runs replays to round-off (same model,
  same state: the only difference is the quaternion -> matrix -> quaternion round trip);
* every kind of bad reference file is refused before any work with a specific message (rc 2 on
  the command line);
* the GUBAS runs of ../shared/data/gubas (when present): the mesh's file frame is the model's
  frame (stated inertia integrals reproduced to round-off), our diagnostics of GUBAS's own states
  reproduce its Euler angles and its order-N potential, and the replay meets the a-priori limits of
  fidelity/thresholds.toml (data marker).
"""

import copy
import gzip
import json
import shutil

import numpy as np
import pytest

from fidelity.cli import main
from fidelity.reference import (REFERENCE_COLUMNS, ReferenceError, consistency, convert_trajectory, load_reference,
                                reference_differences, run_reference, shared_gubas_path, state_from_reference)

INPUTS = {"scenario": "own-simple-1d", "G_m3_kg_s2": 6.674e-11, "expansion_order": 2,
          "primary": {"shape": "sphere", "semiaxes_m": [390.0, 390.0, 390.0], "density_g_cm3": 2.2},
          "secondary": {"shape": "ellipsoid", "semiaxes_m": [95.58701760532387, 79.65584800443656, 72.4144072767605],
                        "density_g_cm3": 2.2}}


@pytest.fixture(scope="module")
def own_reference(tmp_path_factory):
    """A 1-d simple-model run (beta=3 kick, no dissipation, 1800-s cadence) converted to a reference."""
    from fidelity.config import parse_scenario
    from fidelity.run import run_scenario

    d = tmp_path_factory.mktemp("ref")
    sc = parse_scenario({"primary": {"shape": "sphere", "radius_m": 390.0},
                         "secondary": {"shape": "ellipsoid", "semiaxes_m": INPUTS["secondary"]["semiaxes_m"]},
                         "dissipation": {"tides": False, "npa": False}, "impact": {"beta": 3.0},
                         "run": {"days": 1.0, "output_cadence_s": 1800.0}})
    res = run_scenario(sc, "simple", out_dir=d / "run")
    (d / "inputs.json").write_text(json.dumps(INPUTS))
    j, _ = convert_trajectory(d / "run" / "timeseries.parquet", d / "inputs.json", d / "own.json")
    return j, res


def test_converter_round_trip(own_reference):
    """Replaying our own run from its converted reference reproduces it: same model, same state."""
    j, res = own_reference
    ref = load_reference(j)
    assert ref.t.size == res.table["t_s"].size == 49
    rerun = run_reference(ref, "simple")
    d = reference_differences(ref, rerun.table)
    # same ODE from the same state up to the ~1e-16 round trip of the attitudes: differences at
    # round-off grown over 1 d (~1e-12 relative), far below any physical effect
    assert d["max_abs_diff"]["yaw_rad"] < 1e-10
    assert d["max_abs_diff"]["position_m"] < 1e-7
    assert d["max_rel_diff"]["energy_total"] < 1e-13
    # and against the original run's table directly (the reference's columns are its samples)
    d0 = reference_differences(ref, res.table)
    assert d0["max_abs_diff"]["position_m"] < 1e-9
    # the energies the converter computed (hifi diagnostics, order 2) are the simple model's (MacCullagh)
    assert np.max(np.abs(ref.columns["E_J"] - res.table["energy_total_J"])) < 1e-12 * abs(res.table["energy_total_J"][0])


def _copy(own_reference, tmp_path, edit_json=None, edit_rows=None, drop_col=None, rename_col=None):
    """A modified copy of the converted reference (JSON edited by ``edit_json(doc)``, data rows by
    ``edit_rows(M)`` on the (n, 53) array)."""
    j, _ = own_reference
    doc = json.loads(j.read_text())
    with gzip.open(j.with_name(doc["data_file"]), "rt") as fh:
        header = fh.readline().strip().split(",")
        M = np.loadtxt(fh, delimiter=",")
    if edit_json:
        edit_json(doc)
    if edit_rows:
        edit_rows(M)
    if drop_col:
        k = header.index(drop_col)
        header.pop(k)
        M = np.delete(M, k, axis=1)
    if rename_col:
        header[header.index(rename_col[0])] = rename_col[1]
    out = tmp_path / "bad.json"
    (tmp_path / "bad.csv.gz").write_bytes(b"")
    with gzip.open(tmp_path / "bad.csv.gz", "wt") as fh:
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, M, delimiter=",", fmt="%.17g")
    doc["data_file"] = "bad.csv.gz"
    out.write_text(json.dumps(doc))
    return out


def _col(name):
    return REFERENCE_COLUMNS.index(name)


BAD = {
    "missing key": (dict(edit_json=lambda d: d.pop("G_m3_kg_s2")), "required key 'G_m3_kg_s2'"),
    "unknown key": (dict(edit_json=lambda d: d.update(expansion_ordr=2)), "unknown key 'expansion_ordr'"),
    "unknown body key": (dict(edit_json=lambda d: d["secondary"].update(densty=2.2)), "unknown key 'densty'"),
    "unknown state key": (dict(edit_json=lambda d: d["initial_state"].update(r_in_N_m=[1, 0, 0])),
                          "unknown key 'r_in_N_m'"),
    "missing state key": (dict(edit_json=lambda d: d["initial_state"].pop("C_AN")), "required key 'C_AN'"),
    "bad order": (dict(edit_json=lambda d: d.update(expansion_order=1)), "expansion_order"),
    "two densities": (dict(edit_json=lambda d: d["primary"].update(density_kg_m3=2200.0)), "exactly one"),
    "unequal sphere axes": (dict(edit_json=lambda d: d["primary"].update(semiaxes_m=[390, 390, 389])),
                            "three equal semiaxes"),
    "missing mesh": (dict(edit_json=lambda d: d.update(primary={"shape": "polyhedron", "mesh": "nowhere.obj",
                                                                 "density_g_cm3": 2.2})), "mesh file not found"),
    "wrong mass": (dict(edit_json=lambda d: d["secondary"].update(mass_kg=5.0e9)), "mass_kg"),
    "non-orthonormal C_BA": (dict(edit_json=lambda d: d["initial_state"].update(C_BA=[[-1.001, 0, 0], [0, -1, 0], [0, 0, 1]])),
                             "not a rotation matrix"),
    "reflection C_AN": (dict(edit_json=lambda d: d["initial_state"].update(C_AN=[[1, 0, 0], [0, 1, 0], [0, 0, -1]])),
                        "not a proper rotation"),
    "wrong column count": (dict(drop_col="lib_3d_deg"), "has 52 columns, expected 53"),
    "wrong column name": (dict(rename_col=("yaw_deg", "yaw")), "is 'yaw', expected 'yaw_deg'"),
    "non-monotonic time": (dict(edit_rows=lambda M: M.__setitem__((5, 0), M[3, 0])), "not strictly increasing"),
    "off-grid time": (dict(edit_rows=lambda M: M.__setitem__((5, 0), M[5, 0] + 1.0)), "not on the grid"),
    "first row not the initial state": (dict(edit_rows=lambda M: M.__setitem__((0, _col("wB_B_z")), 1.5e-4)),
                                        "first row has wB_B_z"),
    "non-orthonormal sample": (dict(edit_rows=lambda M: M.__setitem__((7, _col("C_BA_11")), M[7, _col("C_BA_11")] * 1.01)),
                               "is not a proper rotation"),
    "sep not |r|": (dict(edit_rows=lambda M: M.__setitem__((4, _col("sep_m")), M[4, _col("sep_m")] + 0.01)),
                    "sep_m is not |rN|"),
    "tides without model": (dict(edit_json=lambda d: d.update(tides={"tt_toggle": 1})), "tides on"),
    "bad dissipation key": (dict(edit_json=lambda d: d.update(dissipation={"tide": True})), "dissipation.tide"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_reference_files(own_reference, tmp_path, case):
    kw, msg = BAD[case]
    p = _copy(own_reference, tmp_path, **kw)
    with pytest.raises(ReferenceError) as ei:
        load_reference(p)
    assert msg in str(ei.value), str(ei.value)


def test_wrong_convention_is_refused(own_reference, tmp_path):
    """A yaw column in another convention (sign flipped) is refused before any integration."""
    p = _copy(own_reference, tmp_path, edit_rows=lambda M: M.__setitem__((slice(1, None), _col("yaw_deg")),
                                                                         -M[1:, _col("yaw_deg")]))
    ref = load_reference(p)
    from fidelity.setup import build_setup

    with pytest.raises(ReferenceError, match="yaw_deg differs"):
        consistency(ref, build_setup(ref.scenario, "hifi")[1])


def test_cli_bad_reference_rc2(own_reference, tmp_path, capsys):
    p = _copy(own_reference, tmp_path, drop_col="e")
    rc = main(["compare", "--reference", str(p), "--out", str(tmp_path / "out"), "--quiet"])
    assert rc == 2
    assert "expected 53" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # refused before any work
    j, _ = own_reference
    assert main(["compare", "didymos-stable", "--reference", str(j), "--out", str(tmp_path / "o2")]) == 2
    assert main(["compare", "--reference", str(j), "--order", "4", "--out", str(tmp_path / "o3")]) == 2
    assert main(["compare", "--reference", str(j), "--days", "2", "--out", str(tmp_path / "o4")]) == 2


def test_converter_rejects_non_unit_quaternions(own_reference, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    _, res = own_reference
    tb = dict(res.table)
    tb["qB_w"] = tb["qB_w"] * 1.001
    pq.write_table(pa.table({k: np.asarray(v) for k, v in tb.items()}), tmp_path / "t.parquet")
    with pytest.raises(ReferenceError, match=r"quaternion qB of row \d+ has norm"):
        convert_trajectory(tmp_path / "t.parquet", INPUTS, tmp_path / "x.json")
    tb.pop("wA_x")
    pq.write_table(pa.table({k: np.asarray(v) for k, v in tb.items()}), tmp_path / "t2.parquet")
    with pytest.raises(ReferenceError, match="lacks column 'wA_x'"):
        convert_trajectory(tmp_path / "t2.parquet", INPUTS, tmp_path / "y.json")


def test_compare_with_reference_writes_third_trajectory(own_reference, tmp_path):
    """`fidelity compare --reference`: report.json reference block, /reference in both recordings."""
    from fidelity.record import read_mcap_table

    j, _ = own_reference
    out = tmp_path / "cmp"
    assert main(["compare", "--reference", str(j), "--out", str(out), "--quiet", "--days", "0.5"]) == 0
    doc = json.loads((out / "report.json").read_text())
    sec = doc["reference"]
    assert sec["name"] == "own-simple-1d"
    for lab in ("simple", "hifi"):
        m = sec["models"][lab]
        assert set(m["max_abs_diff"]) >= {"roll_rad", "pitch_rad", "yaw_rad", "separation_m", "a_m", "e"}
        assert "energy_total" in m["max_rel_diff"]
        assert m["n_samples"] == 25  # the 0.5-d prefix
        # sphere + ellipsoid at order 2: both models are the reference's model (MacCullagh)
        assert m["max_abs_diff"]["position_m"] < 1e-6
    assert len(read_mcap_table(out / "compare.mcap", "/reference/state")["t_s"]) == 49
    assert "External reference" in (out / "report.md").read_text()
    # no limits for this reference in thresholds.toml; the simple-vs-hifi checks (set for the paper's
    # impact set-up) are reported but not assessed
    assert doc["verdict"]["overall"] == "not assessed"
    assert all(c["passed"] is None for c in doc["verdict"]["checks"])
    assert (out / "reference.png").is_file()


# ------------------------------------------------------------------------------ the GUBAS data

def _gubas(name):
    p = shared_gubas_path(name)
    if p is None:
        pytest.skip(f"../shared/data/gubas/{name}.json not present")
    return load_reference(p)


@pytest.mark.data
@pytest.mark.parametrize("name", ["didymos-poly-ell-order4", "sphere-ell-order2-kick"])
def test_gubas_inputs_and_conventions(name):
    from fidelity.setup import build_setup

    ref = _gubas(name)
    # the mesh's file axes are the model's frame: GUBAS's inertia integrals reproduced to round-off
    assert max(ref.info["integrals_max_rel_diff"].values()) < 1e-14
    setup, mdl = build_setup(ref.scenario, "hifi")
    assert np.max(np.abs(setup.y0 - state_from_reference(ref, rows=slice(0, 1))[0])) < 1e-15
    c = consistency(ref, mdl)
    # same 1-2-3 convention (angles from GUBAS's own, not re-orthonormalised, matrices: ~1e-11)
    assert max(c["roll_rad_max_abs"], c["pitch_rad_max_abs"], c["yaw_rad_max_abs"]) < 1e-10
    # same order-N mutual potential at identical states (GUBAS evaluates it in its A frame)
    assert c["potential_max_rel_diff"] < 1e-11


def test_gubas_check_skips_without_data(monkeypatch):
    """Without ../shared the GUBAS checks are skipped with a reason (CI without the shared data)."""
    from fidelity.checks import CheckSkipped, registered_checks
    from fidelity.checks.core import CheckContext
    import fidelity.reference as R

    monkeypatch.setattr(R, "shared_gubas_path", lambda name: None)
    chk = registered_checks()["reference.gubas.sphere-ell-order2-kick.hifi.yaw_rad"]
    with pytest.raises(CheckSkipped, match="not found"):
        chk.func(CheckContext("ci"))


def _rot(axis, ang):
    c, s = np.cos(ang), np.sin(ang)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    M = np.eye(3)
    M[i, i], M[i, j], M[j, i], M[j, j] = c, -s, s, c
    return M


def test_mesh_file_frame_is_not_principal(tmp_path):
    """A mesh whose file axes are NOT principal (the generated primary turned by a proper rotation):
    the reference's A frame is the file frame, the reader maps it onto the model's principal frame,
    stated file-frame inertia integrals (computed here directly from the turned vertices) are
    reproduced, the same integrals stated in the principal frame are refused, and a hifi run written
    in file-frame attitudes and spins replays to round-off."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from fidelity.config import parse_scenario
    from fidelity.run import run_scenario
    from mutual_potential.kernels.frames import dcm_to_quat, quat_to_dcm
    from polyhedra import mesh as pmesh
    from polyhedra import shapes
    from polyhedra.integrals import polyhedron_integrals

    P = shapes.didymos_like_primary()
    Q = _rot(2, 0.7) @ _rot(0, 2.0) @ _rot(1, -0.4)      # file <- principal, proper
    Vf = np.asarray(P.vertices, float) @ Q.T
    F = np.asarray(P.faces, int)
    obj = tmp_path / "turned.obj"
    obj.write_text("\n".join([f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in Vf]
                             + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F]) + "\n")
    rot = np.asarray(pmesh.to_principal_frame(pmesh.load_mesh(obj)).rotation, float)
    assert np.max(np.abs(rot - np.eye(3))) > 0.1  # the file axes are not the principal axes
    wA_file = np.array([0.0, 0.0, 2 * np.pi / (2.26 * 3600.0)])  # spin about the file z (not principal)
    sc = parse_scenario({"primary": {"shape": "polyhedron", "mesh": str(obj)},
                         "secondary": {"shape": "ellipsoid", "semiaxes_m": INPUTS["secondary"]["semiaxes_m"]},
                         "dissipation": {"tides": False, "npa": False}, "system": {"G": 6.674e-11},
                         "run": {"days": 0.5, "output_cadence_s": 1800.0}, "hifi": {"order": 4},
                         "initial_state": {"r_m": [1200.0, 0.0, 0.0], "v_m_s": [0.0, 0.1754, 0.0],
                                           "R_primary": np.eye(3).tolist(), "omega_primary_rad_s": (rot.T @ wA_file).tolist(),
                                           "R_secondary": np.diag([-1.0, -1.0, 1.0]).tolist(),
                                           "omega_secondary_rad_s": [0.0, 0.0, 1.4628e-4]}})
    res = run_scenario(sc, "hifi")
    tb = {k: np.asarray(res.table[k], float).copy() for k in res.table}
    for i in range(tb["t_s"].size):  # principal-frame attitude and spin -> file frame
        RA = quat_to_dcm(np.array([tb[f"qA_{k}"][i] for k in "wxyz"])) @ rot.T
        q = dcm_to_quat(np.ascontiguousarray(RA))
        for j, k in enumerate("wxyz"):
            tb[f"qA_{k}"][i] = q[j]
        w = rot @ np.array([tb["wA_x"][i], tb["wA_y"][i], tb["wA_z"][i]])
        tb["wA_x"][i], tb["wA_y"][i], tb["wA_z"][i] = w
    pq.write_table(pa.table(tb), tmp_path / "traj.parquet")
    T_file = polyhedron_integrals(Vf, F, 2200.0, 4)
    stated = {f"{l}{m}{n}": float(T_file[l, m, n]) for l in range(5) for m in range(5) for n in range(5) if l + m + n <= 4}
    inputs = {**INPUTS, "scenario": "turned-mesh", "expansion_order": 4,
              "primary": {"shape": "polyhedron", "mesh": "turned.obj", "density_kg_m3": 2200.0},
              "inertia_integrals": {"primary": {"T_SI": stated}}}
    (tmp_path / "inputs.json").write_text(json.dumps(inputs))
    j, _ = convert_trajectory(tmp_path / "traj.parquet", tmp_path / "inputs.json", tmp_path / "out" / "turned.json")
    ref = load_reference(j)
    assert ref.info["integrals_max_rel_diff"]["primary"] < 1e-13
    assert np.max(np.abs(ref.rotations[0] - rot)) == 0.0
    d = reference_differences(ref, run_reference(ref, "hifi").table)
    # same model and state up to the attitude round trips (~1e-16), over 0.5 d
    assert d["max_abs_diff"]["position_m"] < 1e-7 and d["max_abs_diff"]["yaw_rad"] < 1e-10
    # the same integrals stated in the principal frame: a frame mix-up, refused
    T_pr = polyhedron_integrals(np.asarray(P.vertices, float), F, 2200.0, 4)
    doc = json.loads(j.read_text())
    doc["inertia_integrals"] = {"primary": {"T_SI": {k: float(T_pr[int(k[0]), int(k[1]), int(k[2])]) for k in stated}}}
    (tmp_path / "out" / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ReferenceError, match="not the mesh's axes"):
        load_reference(tmp_path / "out" / "bad.json")
